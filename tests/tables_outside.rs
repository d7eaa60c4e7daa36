//! Scalars outside the TF's knot range (issue 9, defect 1): the TF is constant there, and
//! every table method must give the answer of that constant extension, not of scalars
//! clamped to the table (`cargo test -p ptbench-tests tables_outside -- --nocapture`).

use fits::{Method, SegmentMethod, TableSpec, tf};

/// The table methods and options tested, with their worst error against `exact` on the
/// out-of-range segments below (`smooth`, 64² scalar texels, 32 thickness slices,
/// `l ≤ l_max = 1`), absolute per channel. Each is the measured worst × 2 (measured with
/// this test's `--nocapture` output). Before the fix the clamped lookup erred by 0.1–0.5
/// (α 0.871 against 0.970 on the segment 0 → 4).
const OUTSIDE_TOL: &[(&str, f64)] = &[
    ("poly0", 2.0 * 1.30e-1),
    ("poly1", 2.0 * 5.8e-3),
    ("poly2", 2.0 * 7.0e-4),
    ("poly3", 2.0 * 8.2e-5),
    ("poly4", 2.0 * 1.5e-4),
    ("preint3d", 2.0 * 8.0e-4),
    ("partial", 2.0 * 8.7e-5),
];

/// The worst error outside the knots against the same method's worst on as many segments
/// inside them (same lengths): the constant parts are exact, so cutting adds no error of
/// its own. Measured ratios 0.20 (poly3) to 1.12 (poly2, partial); bound 2.
const OUTSIDE_VS_INSIDE: f64 = 2.0;

/// Segments with at least one end outside `[0, 1]`, crossing it, or wholly beyond one end.
fn outside_segments() -> Vec<(f64, f64, f64)> {
    let mut v = vec![
        (0.0, 4.0, 1.0),
        (-2.0, 0.5, 1.0),
        (4.0, 5.0, 0.5),
        (-3.0, 4.0, 0.9),
        (4.0, -3.0, 0.9),
        (-1.0, -1.0, 0.7),
        (1.5, 1.5, 0.3),
        (0.5, 1.0 + 1e-6, 0.8),
    ];
    for i in 0..400 {
        let u = (i as f64 * 0.618_033_988_75).fract();
        let w = (i as f64 * 0.414_213_562_37).fract();
        let z = (i as f64 * 0.732_050_807_57).fract();
        let (sf, sb) = (-3.0 + 7.0 * u, -3.0 + 7.0 * w);
        if (0.0..=1.0).contains(&sf) && (0.0..=1.0).contains(&sb) {
            continue;
        }
        v.push((sf, sb, z));
    }
    // Inputs as the f32 paths see them.
    v.into_iter()
        .map(|(a, b, l)| (a as f32 as f64, b as f32 as f64, l as f32 as f64))
        .collect()
}

#[test]
fn table_methods_integrate_the_constant_extension_outside_the_knots() {
    let tf = tf::builtin("smooth").unwrap();
    let spec = TableSpec {
        n_scalar: 64,
        n_thickness: 32,
        ..TableSpec::default()
    };
    let segs = outside_segments();
    for &(name, tol) in OUTSIDE_TOL {
        let m = Method::build(name, &tf, &spec).unwrap();
        let mut worst = (0.0_f64, (0.0, 0.0, 0.0));
        for &(sf, sb, l) in &segs {
            let want = fits::exact::integrate(&tf, sf, sb, l);
            let got = fits::Rgba::from_f32(m.integrate_f32(sf as f32, sb as f32, l as f32));
            let d = got.max_abs_diff(want);
            if d > worst.0 {
                worst = (d, (sf, sb, l));
            }
        }
        eprintln!(
            "{name:<9} outside the knots: worst {:.2e} at {:?} ({} segments)",
            worst.0,
            worst.1,
            segs.len()
        );
        let mut inside = 0.0_f64;
        for i in 0..400 {
            let u = (i as f64 * 0.618_033_988_75).fract() as f32 as f64;
            let w = (i as f64 * 0.414_213_562_37).fract() as f32 as f64;
            let z = (i as f64 * 0.732_050_807_57).fract() as f32 as f64;
            let want = fits::exact::integrate(&tf, u, w, z);
            let got = fits::Rgba::from_f32(m.integrate_f32(u as f32, w as f32, z as f32));
            inside = inside.max(got.max_abs_diff(want));
        }
        eprintln!("{name:<9} inside: worst {inside:.2e}");
        assert!(
            worst.0 <= OUTSIDE_VS_INSIDE * inside,
            "{name}: worst outside {:.3e} > {OUTSIDE_VS_INSIDE} × worst inside {inside:.3e}",
            worst.0
        );
        assert!(
            worst.0 <= tol,
            "{name}: worst {:.3e} > {tol:.3e} at {:?}",
            worst.0,
            worst.1
        );
    }
}

#[test]
fn the_reported_defect_segment_is_right() {
    // Issue 9: the segment 0 → 4 under `smooth` (domain [0, 1]), l = 1: exact α 0.970;
    // the clamped lookup gave 0.871.
    let tf = tf::builtin("smooth").unwrap();
    let spec = TableSpec {
        n_scalar: 64,
        n_thickness: 32,
        ..TableSpec::default()
    };
    let want = fits::exact::integrate(&tf, 0.0, 4.0, 1.0).a;
    for name in ["poly0", "poly2", "poly4", "preint3d", "partial"] {
        let m = Method::build(name, &tf, &spec).unwrap();
        let a = m.integrate(0.0, 4.0, 1.0).a;
        assert!((a - want).abs() < 1e-4, "{name}: α {a} vs exact {want}");
    }
}

/// Scalars beyond f32's range through the f64 entry (`integrate`, what `ptbench integrate`
/// calls), against `analytic`, absolute per channel. Found trying `integrate` on the CSV
/// row `1e200,-1e200,1`: the scalars became ±inf in f32 and every table method returned
/// transparent black (α 0) against α 0.878. Measured worst 4.9e-8 (the constant parts'
/// f32 `1 − exp`, and the part within reach of f32 looked up); bound × 10.
const FAR_TOL: f64 = 4.9e-7;

#[test]
fn scalars_beyond_f32_range_are_cut_in_f64() {
    let tf = tf::builtin("smooth").unwrap();
    let spec = TableSpec {
        n_scalar: 64,
        n_thickness: 32,
        ..TableSpec::default()
    };
    let segs = [
        (1e308, -1e308, 1.0),
        (-1e308, 1e308, 0.4),
        (1e200, -1e200, 1.0),
        (-1e39, 0.5, 1.0),
        (0.5, 1e39, 0.7),
        (1e308, 1e308, 1.0),
        (-1e308, -1e308, 1.0),
        (3e38, -3e38, 0.5),
        (-1e300, 1e300, 1e-3),
        (-1e39, 1e39, 1e30), // the part within f32 reach is long enough to count
    ];
    let an = fits::analytic::Analytic::new(&tf);
    for name in ["poly0", "poly2", "poly4", "preint3d"] {
        let m = Method::build(name, &tf, &spec).unwrap();
        let mut worst = 0.0_f64;
        for &(sf, sb, l) in &segs {
            let want = an.integrate(sf, sb, l);
            let got = m.integrate(sf, sb, l);
            let d = got.max_abs_diff(want);
            assert!(
                d <= FAR_TOL,
                "{name}: ({sf:e}, {sb:e}, {l}) gives {got:?}, analytic {want:?}"
            );
            worst = worst.max(d);
        }
        eprintln!("{name:<9} beyond f32: worst {worst:.2e}");
    }
}

/// An `l_max` beyond f32's range is refused by the table methods that store thicknesses
/// (it made their slices infinite and their answers black), naming the limit and the fix.
#[test]
fn l_max_beyond_f32_range_is_refused() {
    let tf = tf::builtin("smooth").unwrap();
    for name in ["poly2", "preint3d"] {
        let spec = TableSpec {
            l_max: 1e308,
            ..TableSpec::default()
        };
        let e = Method::build(name, &tf, &spec).unwrap_err().to_string();
        assert!(
            e.contains("l_max 1e308 is beyond the f32 thicknesses") && e.contains("analytic"),
            "{name}: {e}"
        );
        let spec = TableSpec {
            l_max: 1e30,
            ..TableSpec::default()
        };
        assert!(Method::build(name, &tf, &spec).is_ok(), "{name} at 1e30");
    }
}

/// Largest error of an opaque segment's RGBA under an extinction beyond f32's range
/// (`opaque_beyond_f32`: α must be 1 and the colour the TF's red). Measured 5.96e-8 for
/// `poly*` (the colour's f32 rounding, 2^-24; α exactly 1) and 0 for `stein` and `partial`;
/// bound × 10.
const OPAQUE_TOL: f64 = 6e-7;

/// An extinction beyond f32's range (ρ = 1e300: a valid TF, which `exact` and `analytic`
/// take in f64) leaves every segment of `l > 0` opaque in the f32 table methods too. The ρ̄
/// table held ∞, and the bilinear lookup's `0·∞`/`∞ − ∞` made NaN of it where a weight
/// was 0: `poly2` gave transparent black (α 0) for α 1 on 2 of the 97,336 peer segments
/// (found trying an absurd TF as a user would). (`preint3d` is left out: between its
/// `l = 0` slice and the next its α ramps linearly, a real approximation error there.)
#[test]
fn opaque_beyond_f32() {
    let tf = fits::TransferFunction::new(
        "opaque-1e300",
        vec![(0.0, [1.0, 0.0, 0.0]), (1.0, [1.0, 0.0, 0.0])],
        vec![(0.0, 1e300), (1.0, 1e300)],
        &fits::tf::TfSource::Code,
    )
    .unwrap();
    let spec = TableSpec {
        n_scalar: 64,
        ..TableSpec::default()
    };
    // The two segments of the report, then a spread over the domain and thicknesses.
    let mut segs = vec![
        (0.05026857226166833, 0.6392156844513975, 0.07989497373298049),
        (0.9667504212353496, 0.3568627592697041, 0.5194026973316135),
    ];
    for i in 0..400 {
        let u = |k: f64| (i as f64 * k).fract();
        segs.push((
            u(0.618_033_988_75),
            u(0.414_213_562_37),
            1e-3 + u(0.302_775_637_73),
        ));
    }
    let want = fits::Rgba::new(1.0, 0.0, 0.0, 1.0);
    for name in ["poly0", "poly2", "poly4", "stein", "partial"] {
        let m = Method::build(name, &tf, &spec).unwrap();
        let f32_segs = ptbench_tests::f32_segments(&segs);
        let mut out = vec![[0.0f32; 4]; segs.len()];
        m.integrate_batch(&f32_segs, &mut out);
        let mut worst = 0.0_f64;
        for (&(sf, sb, l), o) in segs.iter().zip(&out) {
            let got = m.integrate(sf, sb, l);
            let batch = fits::Rgba::new(o[0] as f64, o[1] as f64, o[2] as f64, o[3] as f64);
            let d = got.max_abs_diff(want).max(batch.max_abs_diff(want));
            assert!(
                d <= OPAQUE_TOL,
                "{name}: ({sf}, {sb}, {l}) gives {got:?} (batch {o:?}), want opaque red"
            );
            worst = worst.max(d);
        }
        eprintln!("{name:<8} opaque beyond f32: worst {worst:.2e}");
    }
}

/// An extinction near f64's largest (1e308, a valid TF) gives the `poly*` colours of 1e300:
/// the segment is as opaque, and its colour the same weighted mean. The chromaticity
/// limit's sums overflowed to ∞/∞ = NaN, and every `poly*` returned black, opaque segments
/// (found trying `integrate` with a TF of extinction 1e308 as a user would).
#[test]
fn poly_colour_survives_extinction_near_f64_max() {
    let ramp = |rho: f64| {
        fits::TransferFunction::new(
            "ramp",
            vec![(0.0, [1.0, 0.0, 0.0]), (1.0, [0.0, 0.0, 1.0])],
            vec![(0.0, rho), (1.0, rho)],
            &fits::tf::TfSource::Code,
        )
        .unwrap()
    };
    let spec = TableSpec {
        n_scalar: 64,
        ..TableSpec::default()
    };
    for name in ["poly0", "poly2", "poly4"] {
        let near = Method::build(name, &ramp(1e300), &spec).unwrap();
        let max = Method::build(name, &ramp(1e308), &spec).unwrap();
        for (sf, sb, l) in [(0.1, 0.9, 1.0), (0.5, 0.5, 0.3), (0.9, 0.2, 1e-3)] {
            let (a, b) = (near.integrate(sf, sb, l), max.integrate(sf, sb, l));
            assert!(
                a.max_abs_diff(b) <= OPAQUE_TOL && b.r + b.b > 0.5,
                "{name}: ({sf}, {sb}, {l}): {b:?} at 1e308, {a:?} at 1e300"
            );
        }
    }
}
