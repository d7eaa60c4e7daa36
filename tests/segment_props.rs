//! Property tests of SPEC §1's invariants for `exact`, `analytic`, `partial` and `stein`:
//! `α ∈ [0, 1]`, colour in `[0, α]` per channel (every test TF has `κ ≤ 1`), no NaN/inf,
//! `α` monotone in `l`, split-at-midpoint composition for the exact methods and each
//! approximation against its own definition (`stein`'s formula and its f32 table path,
//! `partial`'s exact `α`); the `doubling` table build against `direct` on random TFs; and
//! PT classification (the fan of a projected tetrahedron covers exactly its projected hull).

use fits::{Method, Rgba, SegmentMethod, TableSpec, TransferFunction};
use proptest::prelude::*;

/// Composition of the two halves against the whole for the methods that integrate exactly
/// (`exact`, `analytic`), max channel difference (issue 2's bound). Measured worst here
/// (`midpoint_composition_worst_case`): exact 5.6e-16, analytic 2.6e-15, i.e. rounding.
const COMPOSE_EXACT_ABS: f64 = 1e-12;

/// Rounding slack of the range invariants (`0 ≤ C ≤ α ≤ 1`), relative to `α`: `C` and `α`
/// are accumulated by different sums (`Σ T·C_piece` and `−expm1(−Στ)`), which agree to a
/// few ulps, and `exact`'s colour carries its 1e-14 quadrature tolerance.
const RANGE_REL_SLACK: f64 = 1e-13;

/// Slack of `α(l1) ≤ α(l2)` for `l1 < l2`: a few ulps of `α ≤ 1`, since `Στ` over pieces
/// is rounded independently for each length.
const MONOTONE_ABS_SLACK: f64 = 1e-15;

/// Largest total optical depth sampled: the τ range (up to 1e4). (An earlier
/// `exact` needed ~0.1 s per segment past a piece depth of 60 and the runs were capped
/// there; its quadrature now converges through deep tails.)
const MAX_DEPTH: f64 = 1e4;

fn tfs() -> Vec<TransferFunction> {
    let mut v: Vec<TransferFunction> = fits::tf::BUILTINS
        .iter()
        .map(|b| fits::tf::builtin(b.name).unwrap())
        .collect();
    v.push(ptbench_tests::golden_knots_tf("steps-spike"));
    v
}

/// Every method under test, built once per TF.
fn methods(tf: &TransferFunction) -> Vec<(&'static str, Method)> {
    ["exact", "analytic", "partial", "stein"]
        .into_iter()
        .map(|n| (n, Method::build(n, tf, &TableSpec::default()).unwrap()))
        .collect()
}

struct Fixture {
    tf: TransferFunction,
    exact: Method,
    methods: Vec<(&'static str, Method)>,
}

fn fixtures() -> &'static [Fixture] {
    static F: std::sync::OnceLock<Vec<Fixture>> = std::sync::OnceLock::new();
    F.get_or_init(|| {
        tfs()
            .into_iter()
            .map(|tf| Fixture {
                exact: Method::build("exact", &tf, &TableSpec::default()).unwrap(),
                methods: methods(&tf),
                tf,
            })
            .collect()
    })
}

/// `(fixture index, sf, sb, l)`: scalars over the domain widened by 20 %, `Sb = Sf` in a
/// tenth of the cases, `l` log-uniform in [1e-9, 10], total depth ≤ [`MAX_DEPTH`].
fn segment() -> impl Strategy<Value = (usize, f64, f64, f64)> {
    let n = fixtures().len();
    (0..n, -0.2f64..1.2, -0.2f64..1.2, -9.0f64..1.0, 0u8..10).prop_filter_map(
        "optical depth above MAX_DEPTH",
        |(i, u, v, e, same)| {
            let tf = &fixtures()[i].tf;
            let (lo, hi) = tf.domain();
            let sf = lo + u * (hi - lo);
            let sb = if same == 0 { sf } else { lo + v * (hi - lo) };
            let l = 10f64.powf(e);
            (l * tf.mean_extinction(sf, sb) <= MAX_DEPTH).then_some((i, sf, sb, l))
        },
    )
}

fn method<'a>(fx: &'a Fixture, name: &str) -> &'a Method {
    &fx.methods
        .iter()
        .find(|(n, _)| *n == name)
        .expect("method under test")
        .1
}

/// `stein` f64 against the formula written in the test: `exp_m1` there, `1 − exp` here,
/// which differ by rounding of `α ≤ 1` (a few ulps).
const STEIN_FORMULA_ABS: f64 = 1e-15;

/// `stein`'s f32 table path against its f64 formula, largest channel difference, away from
/// knots. Measured worst over ~120 runs of 256 cases: 5.9e-6, on `spiky` (most runs below
/// 8e-7 elsewhere): the f32 texel coordinate (relative error 6e-8 of up to 4095 texels)
/// moves the lookup by ~6e-8 of the domain, along extinction slopes of ~1e4 per unit there;
/// the fast `1 − exp` adds at most 5e-8. 2.5× margin.
const STEIN_F32_ABS: f64 = 1.5e-5;

/// `partial`'s `α` against `exact`'s: the same `−expm1(−Στ)` over the same pieces
/// (`tests/segment_partial.rs` measured 2.2e-16 on its grid).
const PARTIAL_ALPHA_ABS: f64 = 1e-14;

static STEIN_F32_WORST: std::sync::Mutex<f64> = std::sync::Mutex::new(0.0);

fn record_worst(w: &std::sync::Mutex<f64>, e: f64) {
    let mut g = w.lock().unwrap_or_else(|p| p.into_inner());
    if e > *g {
        *g = e;
        eprintln!("new worst {e:e}");
    }
}

fn check_range(name: &str, c: Rgba) -> Result<(), TestCaseError> {
    prop_assert!(c.is_finite(), "{name}: non-finite {c:?}");
    prop_assert!((0.0..=1.0).contains(&c.a), "{name}: alpha {}", c.a);
    let slack = RANGE_REL_SLACK * c.a;
    for ch in [c.r, c.g, c.b] {
        prop_assert!(
            ch >= -slack && ch <= c.a + slack,
            "{name}: colour {ch} outside [0, {}]",
            c.a
        );
    }
    Ok(())
}

proptest! {
    // No regression files: the failing input is printed, and the cases are cheap to rerun.
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn range_and_finiteness((i, sf, sb, l) in segment()) {
        for (name, m) in &fixtures()[i].methods {
            check_range(name, m.integrate(sf, sb, l))?;
        }
    }

    /// Whole vs the two halves composed with `Rgba::over`, for the methods that integrate
    /// exactly (`exact`, `analytic`), to [`COMPOSE_EXACT_ABS`]. The approximations are not
    /// composition-consistent by design; a bound from their own error against `exact` on the
    /// three segments follows from the triangle inequality and cannot fail (issue 9), so
    /// each is tested against its own definition instead (`stein_*`, `partial_*` below).
    #[test]
    fn midpoint_composition((i, sf, sb, l) in segment()) {
        let fx = &fixtures()[i];
        let sm = 0.5 * (sf + sb);
        let h = 0.5 * l;
        for (name, m) in fx.methods.iter().filter(|(n, _)| matches!(*n, "exact" | "analytic")) {
            let whole = m.integrate(sf, sb, l);
            let (a, b) = (m.integrate(sf, sm, h), m.integrate(sm, sb, h));
            let diff = whole.max_abs_diff(a.over(b));
            prop_assert!(
                diff <= COMPOSE_EXACT_ABS,
                "{name}: |whole − halves| = {diff:e} ({whole:?} vs {:?})",
                a.over(b)
            );
        }
    }

    /// `stein`'s f64 path is its definition (SPEC §2), written again here:
    /// `α = 1 − exp(−l·(ρ(Sf) + ρ(Sb))/2)`, `C = α·(κ(Sf) + κ(Sb))/2`.
    #[test]
    fn stein_is_its_formula((i, sf, sb, l) in segment()) {
        let fx = &fixtures()[i];
        let got = method(fx, "stein").integrate(sf, sb, l);
        let (kf, kb) = (fx.tf.color_at(sf), fx.tf.color_at(sb));
        let a = 1.0 - (-l * 0.5 * (fx.tf.extinction_at(sf) + fx.tf.extinction_at(sb))).exp();
        let want = Rgba::new(a * 0.5 * (kf[0] + kb[0]), a * 0.5 * (kf[1] + kb[1]), a * 0.5 * (kf[2] + kb[2]), a);
        prop_assert!(got.max_abs_diff(want) <= STEIN_FORMULA_ABS, "{got:?} vs {want:?}");
    }

    /// `stein`'s f32 table path (1D table, fast `1 − exp`) against its own f64 formula at
    /// the same f32 inputs, for scalars at least two texels from every knot of the TF (within
    /// one texel the linear lookup blends across a knot: a step of the TF is smeared over one
    /// texel there, which is the table's resolution, not an error of the path).
    #[test]
    fn stein_f32_table_path_against_its_f64_formula((i, sf, sb, l) in segment()) {
        let fx = &fixtures()[i];
        let (sf, sb, l) = (sf as f32, sb as f32, l as f32);
        let (lo, hi) = fx.tf.domain();
        let texel = (hi - lo) / (fits::stein::STEIN_SAMPLES - 1) as f64;
        let near = |s: f32| fx.tf.knots().iter().any(|&k| (s as f64 - k).abs() < 2.0 * texel);
        prop_assume!(!near(sf) && !near(sb));
        let m = method(fx, "stein");
        let got = m.integrate_f32(sf, sb, l);
        let want = m.integrate(sf as f64, sb as f64, l as f64);
        let err = (0..4).map(|c| (got[c] as f64 - want.to_array()[c]).abs()).fold(0.0, f64::max);
        record_worst(&STEIN_F32_WORST, err);
        prop_assert!(
            err <= STEIN_F32_ABS,
            "stein f32 {got:?} vs f64 {want:?}: {err:e} at ({sf}, {sb}, {l}) on {}",
            fx.tf.name
        );
    }

    /// `partial`'s own definition: `analytic`'s pieces with `Ψ` from a table, so its
    /// opacity is exact (`α` is computed, never looked up) and equals `exact`'s.
    #[test]
    fn partial_alpha_is_exact((i, sf, sb, l) in segment()) {
        let fx = &fixtures()[i];
        let (got, want) = (method(fx, "partial").integrate(sf, sb, l).a, fx.exact.integrate(sf, sb, l).a);
        prop_assert!((got - want).abs() <= PARTIAL_ALPHA_ABS, "partial α {got} vs exact {want}");
    }

    #[test]
    fn alpha_monotone_in_length((i, sf, sb, l) in segment(), f in 0.0f64..1.0) {
        let l1 = l * f;
        for (name, m) in &fixtures()[i].methods {
            let (a1, a2) = (m.integrate(sf, sb, l1).a, m.integrate(sf, sb, l).a);
            prop_assert!(a1 <= a2 + MONOTONE_ABS_SLACK, "{name}: alpha({l1}) = {a1} > alpha({l}) = {a2}");
        }
    }
}

/// The measured figure behind [`COMPOSE_EXACT_ABS`]: the worst composition error of `exact`
/// and `analytic` over a fixed sample, printed, under the same bound.
#[test]
fn midpoint_composition_worst_case() {
    use rand::{Rng, SeedableRng};
    let mut r = rand_pcg::Pcg64::seed_from_u64(99);
    for fx in fixtures() {
        let (lo, hi) = fx.tf.domain();
        let w = hi - lo;
        let mut worst = [0.0_f64; 2];
        let mut n = 0;
        while n < 1500 {
            let sf = lo - 0.2 * w + 1.4 * w * r.random::<f64>();
            let sb = lo - 0.2 * w + 1.4 * w * r.random::<f64>();
            let l = 10f64.powf(r.random_range(-9.0..1.0));
            if l * fx.tf.mean_extinction(sf, sb) > MAX_DEPTH {
                continue;
            }
            n += 1;
            let (sm, h) = (0.5 * (sf + sb), 0.5 * l);
            for (k, (_, m)) in fx.methods.iter().take(2).enumerate() {
                let whole = m.integrate(sf, sb, l);
                let halves = m.integrate(sf, sm, h).over(m.integrate(sm, sb, h));
                worst[k] = worst[k].max(whole.max_abs_diff(halves));
            }
        }
        eprintln!(
            "composition [{}]: exact {:.2e}, analytic {:.2e}",
            fx.tf.name, worst[0], worst[1]
        );
        assert!(worst.iter().all(|&e| e <= COMPOSE_EXACT_ABS), "{worst:?}");
    }
}

// ---------------------------------------------------------------- table builds

/// Knots of the random TFs are at least two cells of the builds' 33-point grid apart. A
/// feature narrower than a grid cell is not resolved by any table, and `doubling`, which
/// looks the midpoint scalar up by interpolation, then errs without bound against `direct`
/// (found by this test: ρ = 0 up to 0.9932 and a ramp to 1 on the last 0.0068 of the domain
/// gave 0.385).
const MIN_KNOT_GAP: f64 = 2.0 / 32.0;

/// A random piecewise-linear TF on `[0, 1]`: 2 to 6 knots per function at random positions
/// (the ends included; see [`MIN_KNOT_GAP`]), `κ ∈ [0, 1]³`, `ρ ∈ [0, 4]` per unit (at most
/// depth 8 over the builds' longest slice `l = 2`).
fn random_tf() -> impl Strategy<Value = TransferFunction> {
    let knots = |n: usize| {
        proptest::collection::vec(0.0f64..1.0, n).prop_map(|mut v| {
            v.push(0.0);
            v.push(1.0);
            v.sort_by(f64::total_cmp);
            v.dedup_by(|a, b| (*a - *b).abs() < MIN_KNOT_GAP);
            v
        })
    };
    (
        (0usize..5).prop_flat_map(knots),
        (0usize..5).prop_flat_map(knots),
        proptest::collection::vec((0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0), 7),
        proptest::collection::vec(0.0f64..4.0, 7),
    )
        .prop_map(|(kc, kr, cols, rhos)| {
            let color = kc
                .iter()
                .zip(&cols)
                .map(|(&s, c)| (s, [c.0, c.1, c.2]))
                .collect();
            let rho = kr.iter().zip(&rhos).map(|(&s, &r)| (s, r)).collect();
            TransferFunction::new("random", color, rho, &fits::tf::TfSource::Code).unwrap()
        })
}

/// `doubling` against `direct` on random TFs, largest error of any channel, 33² scalars,
/// thicknesses `k/4`, `k = 0..=8` (optical depth up to 8). Measured worst over the 64
/// fixed-seed TFs: 0.102 (a ramp of ρ to 3.7 at the domain's end, thick slices: the
/// interpolated midpoints compound over the doublings), against 1.7e-3 on the smooth TF
/// (`tables_build.rs`); 1.5× margin.
const DOUBLING_RANDOM_MAX_ERR: f64 = 0.15;

proptest! {
    // A fixed seed: the bound is the measured worst of these 64 TFs (with margin), so the
    // same TFs must be drawn on every run.
    #![proptest_config(ProptestConfig {
        cases: 64,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(9),
        ..ProptestConfig::default()
    })]

    #[test]
    fn doubling_against_direct_on_random_tfs(tf in random_tf()) {
        use fits::tables::slices::{build_slices, compare_slices};
        let ls: Vec<f64> = (0..=8).map(|k| k as f64 / 4.0).collect();
        let (direct, _) = build_slices(&tf, 33, &ls, fits::Build::Direct, 0).unwrap();
        let (doubling, _) = build_slices(&tf, 33, &ls, fits::Build::Doubling, 0).unwrap();
        let e = compare_slices(&doubling, &direct).unwrap().max_any();
        record_worst(&DOUBLING_WORST, e);
        prop_assert!(e <= DOUBLING_RANDOM_MAX_ERR, "doubling vs direct {e:e} on {tf:?}");
    }
}

static DOUBLING_WORST: std::sync::Mutex<f64> = std::sync::Mutex::new(0.0);

// ---------------------------------------------------------------- PT classification

/// A random tetrahedron in `[-1, 1]³` (volume at least 1e-3 of the cube's, so that its
/// projection is not degenerate by construction) seen by a random orthographic camera.
fn random_tet_view() -> impl Strategy<Value = ([glam::DVec3; 4], glam::DVec3)> {
    let pt = || {
        (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0).prop_map(|(x, y, z)| glam::DVec3::new(x, y, z))
    };
    ([pt(), pt(), pt(), pt()], pt()).prop_filter(
        "a non-flat tetrahedron and a view direction",
        |(p, d)| {
            let v6 = (p[1] - p[0]).cross(p[2] - p[0]).dot(p[3] - p[0]).abs();
            v6 > 8.0 * 6.0 * 1e-3 / 6.0 && d.length() > 0.1
        },
    )
}

/// Pixel centres closer than this (in pixels) to a fan or hull edge are not judged: there
/// the inclusive inside tests below count a point on a shared edge for both triangles. The
/// coordinates are O(32 px), so f64 rounding of the edge functions is ~1e-14 px.
const EDGE_SKIP_PX: f64 = 1e-9;

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    /// SPEC §3: the fan of a projected tetrahedron covers exactly its projected hull: every
    /// pixel centre inside the hull (the union of the four triangles of three projected
    /// vertices) lies in exactly one fan triangle, and none outside lies in any.
    #[test]
    fn fan_covers_exactly_the_projected_hull((p, dir) in random_tet_view()) {
        use renderers::camera::{Camera, Projection};
        use renderers::pt::{Class, classify};
        let up = if dir.normalize().cross(glam::DVec3::Z).length() > 0.1 { glam::DVec3::Z } else { glam::DVec3::X };
        let cam = Camera::look_at(dir.normalize() * 5.0, glam::DVec3::ZERO, up, Projection::Orthographic { height: 4.0 }, 32, 32).unwrap();
        let sp = p.map(|q| cam.project(q).unwrap());
        let fan = classify(&cam, p, [0.0, 1.0, 2.0, 3.0], sp);
        prop_assert!(fan.class != Class::Degenerate, "{fan:?}");
        let q: Vec<(f64, f64)> = sp.iter().map(|v| (v.0, v.1)).collect();
        let hull: Vec<[(f64, f64); 3]> = [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]
            .iter()
            .map(|t| t.map(|k| q[k]))
            .collect();
        let tris: Vec<[(f64, f64); 3]> = fan
            .tris()
            .map(|t| t.map(|v| (v.x, v.y)))
            .collect();
        let cross = |a: (f64, f64), b: (f64, f64), c: (f64, f64)| (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
        let dist = |a: (f64, f64), b: (f64, f64), c: (f64, f64)| {
            cross(a, b, c).abs() / ((b.0 - a.0).hypot(b.1 - a.1)).max(1e-300)
        };
        let inside = |t: &[(f64, f64); 3], c: (f64, f64)| {
            let s = [cross(t[0], t[1], c), cross(t[1], t[2], c), cross(t[2], t[0], c)];
            s.iter().all(|&x| x >= 0.0) || s.iter().all(|&x| x <= 0.0)
        };
        let near_edge = |c: (f64, f64)| {
            tris.iter().chain(&hull).any(|t| (0..3).any(|e| dist(t[e], t[(e + 1) % 3], c) < EDGE_SKIP_PX))
        };
        let (mut judged, mut in_hull) = (0, 0);
        for j in 0..32 {
            for i in 0..32 {
                let c = (i as f64 + 0.5, j as f64 + 0.5);
                if near_edge(c) {
                    continue;
                }
                judged += 1;
                let covered = tris.iter().filter(|t| inside(t, c)).count();
                let h = hull.iter().any(|t| inside(t, c));
                in_hull += h as usize;
                prop_assert_eq!(covered, h as usize, "pixel ({}, {}): {} fan triangles, in hull {}; {:?}", i, j, covered, h, fan.class);
            }
        }
        // A projection thinner than the pixel spacing may hold no pixel centre: draw again.
        prop_assume!(judged > 0 && in_hull > 0);
    }
}

/// The measured figures behind [`STEIN_F32_ABS`] and [`DOUBLING_RANDOM_MAX_ERR`], printed
/// after the property tests of this binary have run (or 0 when run alone).
#[test]
fn worst_cases_seen() {
    eprintln!(
        "stein f32 vs f64 worst {:e}; doubling vs direct worst {:e}",
        STEIN_F32_WORST.lock().map(|g| *g).unwrap_or(0.0),
        DOUBLING_WORST.lock().map(|g| *g).unwrap_or(0.0)
    );
}
