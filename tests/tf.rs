//! Transfer functions: parsing (native and ParaView), evaluation, and every error case with
//! its message (file, key, index, fix).

use fits::SegmentMethod;
use fits::tf::{self, TfSource, TransferFunction};

fn parse(text: &str) -> Result<TransferFunction, String> {
    TransferFunction::from_json_str(text, &TfSource::File("t.json".into()), None)
        .map_err(|e| e.to_string())
}

fn parse_pv(text: &str, k: Option<f64>) -> Result<TransferFunction, String> {
    TransferFunction::from_json_str(text, &TfSource::File("pv.json".into()), k)
        .map_err(|e| e.to_string())
}

fn err_contains(r: Result<TransferFunction, String>, parts: &[&str]) {
    let e = r.expect_err("expected an error");
    for p in parts {
        assert!(e.contains(p), "error message {e:?} lacks {p:?}");
    }
}

const GOOD: &str = r#"{"name": "t", "color_points": [[0, 1, 0, 0], [1, 0, 0, 1]], "extinction_points": [[0, 1], [0.5, 3], [0.5, 0], [1, 2]]}"#;

#[test]
fn native_reads_exactly_as_written() {
    let t = parse(GOOD).unwrap();
    assert_eq!(t.name, "t");
    assert_eq!(
        t.color_points(),
        &[(0.0, [1.0, 0.0, 0.0]), (1.0, [0.0, 0.0, 1.0])]
    );
    assert_eq!(
        t.extinction_points(),
        &[(0.0, 1.0), (0.5, 3.0), (0.5, 0.0), (1.0, 2.0)]
    );
    assert_eq!(t.knots(), &[0.0, 0.5, 1.0]);
    // Interpolation, clamping, right-continuous step.
    assert_eq!(t.extinction_at(0.25), 2.0);
    assert_eq!(t.extinction_at(0.5), 0.0);
    assert_eq!(t.extinction_at(-3.0), 1.0);
    assert_eq!(t.extinction_at(7.0), 2.0);
    assert_eq!(t.color_at(0.5), [0.5, 0.0, 0.5]);
    // A piece just left of the step takes the left side's values.
    let p = t.piece(0.25, 0.5);
    assert_eq!(p.rho, [2.0, 3.0]);
    let q = t.piece(0.5, 0.75);
    assert_eq!(q.rho, [0.0, 1.0]);
}

#[test]
fn golden_tf_files_parse() {
    for f in ["golden/tf_golden.json", "golden/tf_cylinder.json"] {
        let Some(p) = ptbench_tests::shared_path(f) else {
            return;
        };
        let t = TransferFunction::from_path(&p, None).unwrap();
        assert!(t.knots().len() >= 4, "{f}");
    }
}

#[test]
fn mean_extinction_is_exact_and_stable_near_equal_scalars() {
    let t = parse(GOOD).unwrap();
    // ∫ over [0, 0.5] of 1→3 is 1.0; over [0.5, 1] of 0→2 is 0.5.
    assert!((t.mean_extinction(0.0, 1.0) - 1.5).abs() < 1e-15);
    assert!((t.mean_extinction(1.0, 0.0) - 1.5).abs() < 1e-15);
    // As Sb → Sf the average tends to ρ(Sf) with no cancellation.
    for d in [1e-3, 1e-8, 1e-14, 0.0] {
        let m = t.mean_extinction(0.2, 0.2 + d);
        assert!(
            (m - t.extinction_at(0.2 + d / 2.0)).abs() < 1e-12,
            "d={d}: {m}"
        );
    }
    // R(s) agrees with the trapezoid sums.
    let r = |s| t.extinction_integral(s);
    assert!(((r(0.9) - r(0.1)) / 0.8 - t.mean_extinction(0.1, 0.9)).abs() < 1e-14);
}

/// The grid sweeps of the 2D tables (`mean_extinction_grid`, `chromaticity_limit_grid`)
/// are the per-entry functions bit for bit: on every built-in TF (steps, spikes, zero
/// gaps), on the tables' grid and on one whose points fall on and beside knots, and
/// entry by entry where the scalars are not ascending.
#[test]
fn grid_sweeps_equal_the_per_entry_sums_bit_for_bit() {
    use fits::tables::{chromaticity_limit, chromaticity_limit_grid};
    for name in tf::builtin_names() {
        let t = tf::builtin(name).unwrap();
        let (lo, hi) = t.domain();
        let even: Vec<f64> = (0..37)
            .map(|i| lo + (hi - lo) * (i as f64 / 36.0))
            .collect();
        // Knots themselves, points just beside them, repeats and the domain's outside.
        let mut odd: Vec<f64> = t
            .knots()
            .iter()
            .flat_map(|&k| [k - 1e-9, k, k, k + 1e-12])
            .chain([lo - 0.5, hi + 0.5])
            .collect();
        odd.sort_by(f64::total_cmp);
        let shuffled: Vec<f64> = even.iter().rev().copied().collect();
        for s in [&even, &odd, &shuffled] {
            let n = s.len();
            let rho = t.mean_extinction_grid(s);
            let chroma = chromaticity_limit_grid(&t, s);
            for j in 0..n {
                for i in 0..n {
                    let want = t.mean_extinction(s[i], s[j]);
                    assert_eq!(
                        rho[j * n + i].to_bits(),
                        want.to_bits(),
                        "{name} ρ̄ ({i}, {j})"
                    );
                    let want = chromaticity_limit(&t, s[i], s[j]).map(f64::to_bits);
                    assert_eq!(
                        chroma[j * n + i].map(f64::to_bits),
                        want,
                        "{name} g0 ({i}, {j})"
                    );
                }
            }
        }
    }
}

#[test]
fn builtins_all_load() {
    for name in tf::builtin_names() {
        let t = tf::builtin(name).unwrap();
        assert!(t.max_extinction() > 0.0, "{name}");
    }
    let t = tf::builtin("bluntfin").unwrap();
    let (lo, hi) = t.domain();
    assert!(
        lo <= 0.1926 && hi >= 4.9775,
        "bluntfin TF covers the density range"
    );
    let e = tf::builtin("nope").unwrap_err().to_string();
    assert!(
        e.contains("nope") && e.contains("smooth") && e.contains("spiky"),
        "{e}"
    );
}

#[test]
fn empty_arrays() {
    err_contains(
        parse(r#"{"color_points": [], "extinction_points": [[0, 1]]}"#),
        &["t.json", "color_points", "empty"],
    );
    err_contains(
        parse(r#"{"color_points": [[0,1,1,1]], "extinction_points": []}"#),
        &["t.json", "extinction_points", "empty"],
    );
}

/// Every knot at one scalar (a constant TF, or one step) gets a knot beside them with the
/// end values: the same function, and a range for the tables to span (the `poly*` build
/// panicked with an index out of bounds: found trying a one-knot TF as a user would).
#[test]
fn knots_at_a_single_scalar() {
    let t = parse(r#"{"color_points": [[0.5,1,0,0]], "extinction_points": [[0.5, 3]]}"#).unwrap();
    assert_eq!(t.domain(), (0.5, 1.5));
    for s in [-1.0, 0.5, 0.7, 9.0] {
        assert_eq!((t.color_at(s), t.extinction_at(s)), ([1.0, 0.0, 0.0], 3.0));
    }
    // Constant everywhere, so scalars beyond its knots get no note (which had named the
    // added knot: "knots [0.5, 1.5]").
    assert!(t.is_constant());
    assert_eq!(
        harness::options::scalar_range_note(&t, "the mesh's", -4.0, 4.0),
        None
    );
    // A step at one scalar keeps its two sides.
    let t = parse(
        r#"{"color_points": [[0.5,1,0,0], [0.5,0,1,0]], "extinction_points": [[0.5, 1], [0.5, 2]]}"#,
    )
    .unwrap();
    assert!(!t.is_constant());
    assert!(harness::options::scalar_range_note(&t, "the mesh's", -4.0, 4.0).is_some());
    assert_eq!(
        (t.color_at(0.4), t.extinction_at(0.4)),
        ([1.0, 0.0, 0.0], 1.0)
    );
    assert_eq!(
        (t.color_at(0.6), t.extinction_at(0.6)),
        ([0.0, 1.0, 0.0], 2.0)
    );
    // At the top of f64 the knot goes below.
    let t = parse(r#"{"color_points": [[1.7e308,1,0,0]], "extinction_points": [[1.7e308, 1]]}"#)
        .unwrap();
    assert_eq!(t.domain(), (0.0, 1.7e308));
    // Every table method builds on it and agrees with `analytic` (a constant TF: each is
    // exact up to its f32 lookup; `preint3d`'s α ramps between its thickness slices).
    let t = parse(r#"{"color_points": [[0.5,1,0,0]], "extinction_points": [[0.5, 3]]}"#).unwrap();
    let spec = fits::TableSpec {
        n_scalar: 32,
        n_thickness: 16,
        ..fits::TableSpec::default()
    };
    let an = fits::analytic::Analytic::new(&t);
    for name in ["stein", "poly0", "poly2", "preint3d", "partial", "adaptive"] {
        let m = fits::Method::build(name, &t, &spec).unwrap();
        for (sf, sb, l) in [(0.2, 0.9, 0.3), (0.5, 0.5, 1.0), (2.0, -1.0, 0.05)] {
            let d = m.integrate(sf, sb, l).max_abs_diff(an.integrate(sf, sb, l));
            eprintln!("{name} ({sf}, {sb}, {l}): {d:e}");
            assert!(d <= SINGLE_SCALAR_TOL, "{name} ({sf}, {sb}, {l}): {d:e}");
        }
    }
}

/// Largest difference of a table method from `analytic` on the constant TF of
/// `knots_at_a_single_scalar`: `preint3d`'s linear interpolation of α = 1 − e^(−3l)
/// between slices 1/15 apart bounds it, (1/15)²/8 · 9 = 5.0e-3.
const SINGLE_SCALAR_TOL: f64 = 5.0e-3;

/// A file of several ParaView colour maps (a preset library) is refused with their names:
/// the first was taken without a word.
#[test]
fn several_paraview_maps_are_refused() {
    let two = format!(
        "[{}, {}]",
        &PV[1..PV.len() - 1],
        r#"{"Name": "b", "RGBPoints": [0, 1, 0, 0, 1, 0, 1, 0], "Points": [0, 0, 0.5, 0, 1, 1, 0.5, 0]}"#
    );
    err_contains(
        parse_pv(&two, Some(1.0)),
        &[
            "pv.json",
            "2 ParaView colour maps ('pv', 'b')",
            "a file of its own",
        ],
    );
    parse_pv(PV, Some(1.0)).unwrap();
}

#[test]
fn unsorted_knots() {
    err_contains(
        parse(
            r#"{"color_points": [[0,1,1,1]], "extinction_points": [[0, 1], [0.6, 1], [0.5, 2]]}"#,
        ),
        &["t.json", "extinction_points", "[2]", "sorted"],
    );
    err_contains(
        parse(r#"{"color_points": [[0.5,1,1,1], [0.1,1,1,1]], "extinction_points": [[0, 1]]}"#),
        &["t.json", "color_points", "[1]", "sorted"],
    );
}

#[test]
fn nan_and_inf() {
    // JSON has no NaN literal: serde_json refuses it with a line and column.
    err_contains(
        parse(r#"{"color_points": [[0,NaN,1,1]], "extinction_points": [[0, 1]]}"#),
        &["t.json", "line 1", "column"],
    );
    // Values too large for f64 overflow to inf in the parser's eyes.
    err_contains(
        parse(r#"{"color_points": [[0,1,1,1]], "extinction_points": [[0, 1e999]]}"#),
        &["t.json"],
    );
    // Through the API (generators, ParaView import), non-finite values are refused with the index.
    let src = TfSource::Code;
    let e = TransferFunction::new(
        "x",
        vec![(0.0, [1.0; 3])],
        vec![(0.0, 1.0), (f64::NAN, 2.0)],
        &src,
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("extinction_points\"[1]") && e.to_string().contains("not finite"),
        "{e}"
    );
    let e = TransferFunction::new(
        "x",
        vec![(0.0, [1.0, f64::INFINITY, 0.0])],
        vec![(0.0, 1.0)],
        &src,
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("color_points\"[0]") && e.to_string().contains("g = inf"),
        "{e}"
    );
}

#[test]
fn negative_extinction() {
    err_contains(
        parse(r#"{"color_points": [[0,1,1,1]], "extinction_points": [[0, 1], [1, -0.5]]}"#),
        &["t.json", "extinction_points", "[1]", "negative"],
    );
}

#[test]
fn colour_outside_unit_range() {
    err_contains(
        parse(r#"{"color_points": [[0,1,1.5,1]], "extinction_points": [[0, 1]]}"#),
        &["t.json", "color_points", "[0]", "g = 1.5", "[0, 1]"],
    );
}

#[test]
fn unknown_keys_and_bad_shapes() {
    err_contains(
        parse(r#"{"name": "x", "colour_points": [[0,1,1,1]], "extinction_points": [[0, 1]]}"#),
        &["t.json", "unknown key", "colour_points"],
    );
    err_contains(
        parse(r#"{"color_points": [[0,1,1]], "extinction_points": [[0, 1]]}"#),
        &["t.json", "color_points", "[0]", "4 numbers"],
    );
    err_contains(
        parse(r#"{"color_points": [[0,1,1,1]]}"#),
        &["t.json", "missing", "extinction_points"],
    );
    err_contains(
        parse("{\"color_points\": [[0,1,1,1]],\n \"extinction_points\": [[0, 1]"),
        &["t.json", "line 2"],
    );
}

const PV: &str = r#"[{"ColorSpace": "RGB", "Name": "pv", "RGBPoints": [0, 0, 0, 1, 10, 1, 0, 0], "Points": [0, 0, 0.5, 0, 10, 0.5, 0.5, 0]}]"#;

#[test]
fn paraview_import() {
    let t = parse_pv(PV, Some(4.0)).unwrap();
    assert_eq!(t.name, "pv");
    assert_eq!(t.extinction_points(), &[(0.0, 0.0), (10.0, 2.0)]);
    assert_eq!(t.color_at(5.0), [0.5, 0.0, 0.5]);
    err_contains(parse_pv(PV, None), &["pv.json", "--extinction-scale"]);
    err_contains(parse_pv(PV, Some(-1.0)), &["pv.json", "positive"]);
    let curved = PV.replace("10, 0.5, 0.5, 0]", "10, 0.5, 0.3, 0]");
    err_contains(
        parse_pv(&curved, Some(1.0)),
        &["pv.json", "Points", "[1]", "midpoint", "linear default"],
    );
    let sharp = PV.replace("10, 0.5, 0.5, 0]", "10, 0.5, 0.5, 0.2]");
    err_contains(parse_pv(&sharp, Some(1.0)), &["pv.json", "sharpness"]);
    err_contains(
        parse(GOOD).map(|_| ()).and(parse_pv(GOOD, Some(2.0))),
        &["only to ParaView"],
    );
}

#[test]
fn load_by_name_or_path() {
    assert_eq!(tf::load("spiky", None).unwrap().name, "spiky");
    let e = tf::load("missing/file.json", None).unwrap_err().to_string();
    assert!(e.contains("missing/file.json"), "{e}");
}
