//! `preint3d` (SPEC §2): the 3D table reproduces `exact` at its grid points up to its
//! precision, interpolates between them within a measured error, keeps SPEC §1's
//! invariants, and — on a TF with a narrow extinction spike — is reported as wrong as it is.

use fits::tables::{Preint3dMethod, slice_thickness};
use fits::tf::TfSource;
use fits::{Build, LAxis, Precision, SegmentMethod, TableSpec, TransferFunction, tf};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

fn smooth() -> TransferFunction {
    tf::builtin("smooth").expect("built-in")
}

/// A small table (33² × 9) so that the direct build stays fast in the test profile.
fn small_spec(axis: LAxis, precision: Precision) -> TableSpec {
    TableSpec {
        n_scalar: 33,
        n_thickness: 9,
        l_max: 1.0,
        l_axis: axis,
        precision,
        ..TableSpec::default()
    }
}

/// At a grid point the lookup is the texel: f32 storage of the exact value, with the f32
/// texture coordinate a few ulps off the texel centre. Measured 3e-8 at f32; the bound is
/// about 4 ulps of 1.0 because the unorm checks add it to their half step, and the
/// dequantisation's own f32 arithmetic (`bias + scale·q`) costs a few ulps there (u8
/// measured at 1.000 of that sum).
const GRID_F32_ABS: f64 = 5e-7;

/// Quantisation bound at a grid point for a unorm format: half a step of the channel's
/// scale (`scale/(2·levels)`) plus the f32 bound.
fn grid_tol(m: &Preint3dMethod, p: Precision, ch: usize) -> f64 {
    match fits::tables::precision::unorm_levels(p) {
        Some(levels) => 0.5 * m.scale_bias()[ch].scale as f64 / levels as f64 + GRID_F32_ABS,
        None if p == Precision::F16 => 2f64.powi(-11) + GRID_F32_ABS,
        None => GRID_F32_ABS,
    }
}

#[test]
fn preint3d_reproduces_exact_at_grid_points() {
    let tf = smooth();
    let (lo, hi) = tf.domain();
    for axis in [LAxis::Linear, LAxis::Log] {
        for p in [
            Precision::F32,
            Precision::F16,
            Precision::U16,
            Precision::U12,
            Precision::U8,
        ] {
            let spec = small_spec(axis, p);
            let m = Preint3dMethod::build(&tf, &spec).expect("builds");
            let n = spec.n_scalar;
            let mut worst = 0.0_f64;
            for k in 0..spec.n_thickness {
                let l = slice_thickness(axis, k, spec.n_thickness, spec.l_max);
                assert_eq!(l, m.thicknesses()[k]);
                for j in (0..n).step_by(4) {
                    for i in (0..n).step_by(3) {
                        let sf = lo + (hi - lo) * i as f64 / (n - 1) as f64;
                        let sb = lo + (hi - lo) * j as f64 / (n - 1) as f64;
                        let got = m.integrate(sf, sb, l).to_array();
                        let want = fits::exact::integrate(&tf, sf, sb, l).to_array();
                        for ch in 0..4 {
                            let e = (got[ch] - want[ch]).abs();
                            worst = worst.max(e / grid_tol(&m, p, ch));
                            assert!(
                                e <= grid_tol(&m, p, ch),
                                "{axis} {p}: ({sf}, {sb}, {l}) ch {ch}: {} vs {}",
                                got[ch],
                                want[ch]
                            );
                        }
                    }
                }
            }
            eprintln!("{axis} {p}: worst grid-point error / tolerance = {worst:.3}");
        }
    }
}

/// RMS and max error of RGBA against `exact` over `segs`: `(rms_rgb, max_rgb, rms_a, max_a)`.
fn errors(m: &impl SegmentMethod, tf: &TransferFunction, segs: &[(f64, f64, f64)]) -> [f64; 4] {
    let (mut s, mut mx) = ([0.0_f64; 2], [0.0_f64; 2]);
    for &(sf, sb, l) in segs {
        let a = m.integrate(sf, sb, l).to_array();
        let e = fits::exact::integrate(tf, sf, sb, l).to_array();
        for ch in 0..4 {
            let d = (a[ch] - e[ch]).abs();
            let c = usize::from(ch == 3);
            s[c] += d * d;
            mx[c] = mx[c].max(d);
        }
    }
    let k = segs.len() as f64;
    [(s[0] / (3.0 * k)).sqrt(), mx[0], (s[1] / k).sqrt(), mx[1]]
}

/// Uniform random segments over the domain and `l ∈ [0, l_top]`.
fn random_segments(tf: &TransferFunction, n: usize, l_top: f64, seed: u64) -> Vec<(f64, f64, f64)> {
    let (lo, hi) = tf.domain();
    let mut r = Pcg64::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            (
                r.random_range(lo..=hi),
                r.random_range(lo..=hi),
                r.random_range(0.0..=l_top),
            )
        })
        .collect()
}

/// Interpolation error of the 64² × 16 linear-axis table on the smooth TF, random segments
/// in `[0, l_max]` (4000 of them, seeded): measured RMS colour 5.0e-4, max 5.1e-3; RMS α
/// 9.7e-4, max 6.0e-3 (direct build; 20 000 segments in the example gave max 6.1e-3 and
/// 6.9e-3). Bounds with 1.5× margin over the larger figures.
const INTERP_RMS_RGB: f64 = 7.7e-4;
/// See [`INTERP_RMS_RGB`].
const INTERP_MAX_RGB: f64 = 9.2e-3;
/// See [`INTERP_RMS_RGB`].
const INTERP_RMS_A: f64 = 1.5e-3;
/// See [`INTERP_RMS_RGB`].
const INTERP_MAX_A: f64 = 1.04e-2;

#[test]
fn preint3d_between_grid_points_and_axes_on_thin_segments() {
    let tf = smooth();
    let all = random_segments(&tf, 4000, 1.0, 1);
    let thin = random_segments(&tf, 4000, 0.03, 2);
    let mut thin_err = Vec::new();
    for axis in [LAxis::Linear, LAxis::Log] {
        let spec = TableSpec {
            n_scalar: 64,
            n_thickness: 16,
            l_axis: axis,
            ..TableSpec::default()
        };
        let m = Preint3dMethod::build(&tf, &spec).expect("builds");
        let e = errors(&m, &tf, &all);
        let t = errors(&m, &tf, &thin);
        eprintln!(
            "preint3d 64²×16 {axis}: all l: rms rgb {:.3e} max {:.3e} rms a {:.3e} max {:.3e}; thin (l ≤ 0.03): rms rgb {:.3e} rms a {:.3e} max a {:.3e}",
            e[0], e[1], e[2], e[3], t[0], t[2], t[3]
        );
        if axis == LAxis::Linear {
            assert!(
                e[0] <= INTERP_RMS_RGB && e[1] <= INTERP_MAX_RGB,
                "colour {e:?}"
            );
            assert!(e[2] <= INTERP_RMS_A && e[3] <= INTERP_MAX_A, "alpha {e:?}");
        }
        thin_err.push(t);
    }
    // Measured: the log axis has 4.7× lower α RMS on thin segments (4.4e-4 vs 2.0e-3) and
    // 4.7× lower colour RMS (2.2e-4 vs 1.0e-3).
    assert!(
        thin_err[1][2] < thin_err[0][2] && thin_err[1][0] < thin_err[0][0],
        "log axis not better on thin segments: linear {:?} log {:?}",
        thin_err[0],
        thin_err[1]
    );
}

/// Segments thicker than `l_max` are composed from parts ≤ `l_max`: on the smooth TF with
/// the 64² × 16 table at 1.5, 3 and 10 × l_max the measured max error is 7.9e-3 (the parts'
/// interpolation errors, composed); 1.5× margin. A clamped lookup would be off by far more
/// (α(l_max) vs α(10·l_max)).
const COMPOSE_LONG_MAX: f64 = 1.2e-2;

#[test]
fn preint3d_composes_segments_thicker_than_l_max() {
    let tf = smooth();
    let spec = TableSpec {
        n_scalar: 64,
        n_thickness: 16,
        ..TableSpec::default()
    };
    let m = Preint3dMethod::build(&tf, &spec).expect("builds");
    let mut worst = 0.0_f64;
    for factor in [1.5, 3.0, 10.0] {
        for (sf, sb) in [(0.1, 0.9), (0.8, 0.2), (0.5, 0.5), (0.0, 1.0)] {
            let l = factor * spec.l_max;
            let e = m
                .integrate(sf, sb, l)
                .max_abs_diff(fits::exact::integrate(&tf, sf, sb, l));
            worst = worst.max(e);
        }
    }
    eprintln!("preint3d l > l_max: worst error {worst:.3e}");
    assert!(worst <= COMPOSE_LONG_MAX, "worst {worst:.3e}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, failure_persistence: None, ..ProptestConfig::default() })]
    /// SPEC §1 invariants for every precision: α ∈ [0, 1], colour ≥ 0, no NaN/inf, for any
    /// input (scalars outside the domain, l = 0, l > l_max, negative, huge); colour ≤ α per
    /// channel at f32 (the table's texels satisfy it and trilinear weights are convex; the
    /// unorm formats' per-channel scale/bias does not preserve it exactly).
    #[test]
    fn preint3d_invariants(sf in -0.5f64..1.5, sb in -0.5f64..1.5, l in prop_oneof![Just(0.0), -1.0f64..0.0, 0.0f64..1.0, 1.0f64..50.0, Just(1e30)]) {
        for m in tables() {
            let v = m.0.integrate_f32(sf as f32, sb as f32, l as f32);
            prop_assert!(v.iter().all(|x| x.is_finite()), "{:?}", v);
            prop_assert!((0.0..=1.0).contains(&v[3]), "alpha {}", v[3]);
            prop_assert!(v[..3].iter().all(|&c| c >= 0.0), "{:?}", v);
            if m.1 == Precision::F32 {
                prop_assert!(v[..3].iter().all(|&c| c <= v[3] + 1e-6), "{:?}", v);
            }
            if l <= 0.0 {
                prop_assert_eq!(v, [0.0; 4]);
            }
        }
    }
}

/// One small table per precision for the invariants (built once).
fn tables() -> &'static [(Preint3dMethod, Precision)] {
    static T: std::sync::OnceLock<Vec<(Preint3dMethod, Precision)>> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let tf = smooth();
        Precision::ALL
            .iter()
            .map(|&p| {
                let spec = TableSpec {
                    build: Build::Doubling,
                    ..small_spec(LAxis::Log, p)
                };
                (Preint3dMethod::build(&tf, &spec).expect("builds"), p)
            })
            .collect()
    })
}

#[test]
fn preint3d_nan_and_bad_options() {
    let (m, _) = &tables()[0];
    assert_eq!(m.integrate_f32(0.5, 0.5, f32::NAN), [0.0; 4]);
    assert!(
        m.integrate_f32(f32::NAN, 0.5, 0.5)
            .iter()
            .all(|x| x.is_finite())
    );
    let tf = smooth();
    let err = |spec: TableSpec| {
        Preint3dMethod::build(&tf, &spec)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    assert!(
        err(TableSpec {
            n_thickness: 1,
            ..small_spec(LAxis::Linear, Precision::F32)
        })
        .contains("n_thickness 1")
    );
    assert!(
        err(TableSpec {
            l_max: 0.0,
            ..small_spec(LAxis::Linear, Precision::F32)
        })
        .contains("l_max 0")
    );
    assert!(
        err(TableSpec {
            n_scalar: 1,
            ..small_spec(LAxis::Linear, Precision::F32)
        })
        .contains("too small")
    );
    assert!(
        err(TableSpec {
            build: Build::HwU12,
            blend_steps: 0,
            ..small_spec(LAxis::Linear, Precision::F32)
        })
        .contains("blend-steps")
    );
    // Memory as texture storage: 33² × 9 texels × 4 channels × bytes per channel.
    assert_eq!(m.memory_bytes(), 33 * 33 * 9 * 4 * 4);
}

/// A TF like the built-in spiky one: a narrow (scalar width 0.02) extinction peak of
/// ρ = 400 on a 0.1 background, the case that tables get wrong.
fn spiky() -> TransferFunction {
    TransferFunction::new(
        "spiky-test",
        vec![
            (0.0, [0.1, 0.2, 0.9]),
            (0.5, [1.0, 0.9, 0.2]),
            (1.0, [0.9, 0.3, 0.1]),
        ],
        vec![
            (0.0, 0.1),
            (0.49, 0.1),
            (0.5, 400.0),
            (0.51, 0.1),
            (1.0, 0.1),
        ],
        &TfSource::Code,
    )
    .expect("valid TF")
}

/// Loose sanity bound on `preint3d`'s α RMS on the spiky TF: the table is expected to be
/// badly wrong there (issue 2: VTK's 128²×256 preint, α RMS 0.076 built incrementally, 0.011
/// directly); measured here 0.046 (direct) to 0.092 (incremental, log axis) at 64² × 32,
/// α max 0.65–0.79 (see the printed figures). This only catches a broken table.
const SPIKY_ALPHA_RMS_SANITY: f64 = 0.2;

#[test]
fn preint3d_on_a_spiky_tf_reports_its_error() {
    let tf = spiky();
    let segs = random_segments(&tf, 4000, 1.0, 3);
    for build in [Build::Direct, Build::Incremental, Build::Doubling] {
        for axis in [LAxis::Linear, LAxis::Log] {
            let spec = TableSpec {
                n_scalar: 64,
                n_thickness: 32,
                build,
                l_axis: axis,
                ..TableSpec::default()
            };
            let m = Preint3dMethod::build(&tf, &spec).expect("builds");
            let e = errors(&m, &tf, &segs);
            eprintln!(
                "SPIKY preint3d 64²×32 {build} {axis}: α rms {:.3} max {:.3}; colour rms {:.3} max {:.3}; build {:?}",
                e[2],
                e[3],
                e[0],
                e[1],
                m.build_report().time
            );
            assert!(e.iter().all(|x| x.is_finite()));
            assert!(
                e[2] <= SPIKY_ALPHA_RMS_SANITY,
                "{build} {axis}: α rms {:.3}",
                e[2]
            );
        }
    }
}

/// Split-at-midpoint composition (SPEC §1) for `preint3d`: the whole segment against its two
/// halves looked up and composed, on the 64² × 16 smooth table over random segments in
/// `[0, l_max]` (log axis). Both sides carry the table's interpolation error (see
/// [`INTERP_MAX_RGB`]): measured max 2.0e-3; 1.5× margin.
const SPLIT_MAX: f64 = 3e-3;

/// Largest allowed fall of α when `l` grows by 1 %: measured exactly 0 (trilinear weights
/// are monotone and so is f32 rounding of a lerp); one f32 ulp of 1 for safety.
const ALPHA_DROP_MAX: f64 = 1.2e-7;

#[test]
fn preint3d_split_composition_and_monotone_alpha() {
    let tf = smooth();
    let spec = TableSpec {
        n_scalar: 64,
        n_thickness: 16,
        l_axis: LAxis::Log,
        ..TableSpec::default()
    };
    let m = Preint3dMethod::build(&tf, &spec).expect("builds");
    let mut worst = 0.0_f64;
    let mut worst_drop = 0.0_f64;
    for (sf, sb, l) in random_segments(&tf, 2000, 1.0, 4) {
        let whole = m.integrate(sf, sb, l);
        let sm = 0.5 * (sf + sb);
        let halves = m
            .integrate(sf, sm, 0.5 * l)
            .over(m.integrate(sm, sb, 0.5 * l));
        worst = worst.max(whole.max_abs_diff(halves));
        // α is monotone in l within the table (trilinear weights along a monotone axis of
        // slices whose α grows with l, and rounding is monotone).
        let thicker = m.integrate(sf, sb, (l * 1.01).min(spec.l_max));
        worst_drop = worst_drop.max(whole.a - thicker.a);
    }
    eprintln!(
        "preint3d split composition: worst {worst:.3e}; worst α drop with l {worst_drop:.3e}"
    );
    assert!(
        worst <= SPLIT_MAX,
        "split composition {worst:.3e} > {SPLIT_MAX:e}"
    );
    assert!(
        worst_drop <= ALPHA_DROP_MAX,
        "α fell with growing l by {worst_drop:.3e}"
    );
}
