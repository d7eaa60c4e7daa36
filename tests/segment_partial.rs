//! `partial` (Moreland & Angel 2004) against `exact`, per Ψ-table size and precision.

use fits::exact::Exact;
use fits::partial::{Partial, PsiTable};
use fits::{Precision, Rgba, SegmentMethod, TableSpec, TransferFunction};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Worst absolute channel error of `partial` against `exact` allowed per table size and
/// precision, on the sample of [`samples`] over the smooth and step TFs. Each bound is the
/// worst error measured here (printed by `partial_vs_exact_per_table`; in brackets below)
/// rounded up to the next 1-2-5 step and doubled, as margin against a change of sample or
/// platform. At f32 the error falls like the bilinear interpolation error, ~1/n²
/// (5.1e-4 at 32² to 4.8e-7 at 1024²); the stored formats add about half a level of Ψ
/// (u8: 1/510 ≈ 2e-3, u12 1.2e-4, u16 7.6e-6; f16: 2^-11 relative ≈ 5e-4 near Ψ = 1).
const PARTIAL_TOL: &[(usize, Precision, f64)] = &[
    (32, Precision::F32, 2e-3),   // [5.07e-4]
    (32, Precision::U8, 4e-3),    // [1.50e-3]
    (64, Precision::F32, 4e-4),   // [1.24e-4]
    (128, Precision::F32, 1e-4),  // [2.97e-5]
    (256, Precision::F32, 2e-5),  // [6.75e-6]
    (256, Precision::F16, 4e-4),  // [1.51e-4]
    (256, Precision::U16, 2e-5),  // [9.05e-6]
    (256, Precision::U12, 2e-4),  // [8.92e-5]
    (256, Precision::U8, 4e-3),   // [1.28e-3]
    (1024, Precision::F32, 1e-6), // [4.76e-7]
    (1024, Precision::U8, 4e-3),  // [1.74e-3]
];

/// `partial`'s opacity is exact (`α` is computed, not looked up), so it agrees with
/// `exact`'s `α` (the same `−expm1(−Στ)` over the same pieces) to rounding; measured 2.2e-16.
const PARTIAL_ALPHA_ABS: f64 = 1e-14;

/// The TFs of the comparison: the built-in `smooth` and a TF with steps and a spike (the
/// golden TF's knots).
fn tfs() -> Vec<TransferFunction> {
    vec![
        fits::tf::builtin("smooth").unwrap(),
        ptbench_tests::golden_knots_tf("steps"),
    ]
}

/// Random segments over the TF domain, `l` uniform in [0, 2] (twice the default `l_max`) and
/// log-uniform down to 1e-6, so every optical depth from thin to opaque is represented.
fn samples(t: &TransferFunction, seed: u64) -> Vec<(f64, f64, f64)> {
    let (lo, hi) = t.domain();
    let mut r = Pcg64::seed_from_u64(seed);
    (0..3000)
        .map(|i| {
            let sf = r.random_range(lo..hi);
            let sb = r.random_range(lo..hi);
            let l = if i % 2 == 0 {
                r.random_range(0.0..2.0)
            } else {
                10f64.powf(r.random_range(-6.0..0.3))
            };
            (sf, sb, l)
        })
        .collect()
}

fn spec(n: usize, p: Precision) -> TableSpec {
    TableSpec {
        n_scalar: n,
        precision: p,
        ..TableSpec::default()
    }
}

/// A TF, its sample segments and `exact`'s values on them.
type Case = (TransferFunction, Vec<(f64, f64, f64)>, Vec<Rgba>);

#[test]
fn partial_vs_exact_per_table() {
    let cases: Vec<Case> = tfs()
        .into_iter()
        .enumerate()
        .map(|(i, t)| {
            let s = samples(&t, 40 + i as u64);
            let e = Exact::new(&t);
            let want = s.iter().map(|&(a, b, l)| e.integrate(a, b, l)).collect();
            (t, s, want)
        })
        .collect();
    let mut failures = Vec::new();
    for &(n, p, tol) in PARTIAL_TOL {
        let mut worst = (0.0_f64, String::new());
        let mut alpha_worst = 0.0_f64;
        for (t, segs, want) in &cases {
            let m = Partial::new(t, &spec(n, p)).unwrap();
            for (&(a, b, l), w) in segs.iter().zip(want) {
                let got = m.integrate(a, b, l);
                let e = got.max_abs_diff(*w);
                if e > worst.0 {
                    worst = (e, format!("{} ({a}, {b}, {l})", t.name));
                }
                alpha_worst = alpha_worst.max((got.a - w.a).abs());
            }
        }
        eprintln!(
            "partial {n}^2 {p}: worst abs error {:.3e} at {} (tolerance {tol:e}); alpha {alpha_worst:.1e}",
            worst.0, worst.1
        );
        if worst.0 > tol {
            failures.push(format!(
                "{n}^2 {p}: {:.3e} > {tol:e} at {}",
                worst.0, worst.1
            ));
        }
        assert!(
            alpha_worst <= PARTIAL_ALPHA_ABS,
            "{n}^2 {p}: alpha error {alpha_worst:e}"
        );
    }
    assert!(failures.is_empty(), "partial over tolerance: {failures:#?}");
}

/// At f32 the error must shrink as the table grows (bilinear interpolation converges).
#[test]
fn partial_converges_with_table_size() {
    let t = fits::tf::builtin("smooth").unwrap();
    let segs = samples(&t, 5);
    let e = Exact::new(&t);
    let want: Vec<Rgba> = segs.iter().map(|&(a, b, l)| e.integrate(a, b, l)).collect();
    let mut last = f64::INFINITY;
    for n in [16, 64, 256] {
        let m = Partial::new(&t, &spec(n, Precision::F32)).unwrap();
        let err = segs
            .iter()
            .zip(&want)
            .map(|(&(a, b, l), w)| m.integrate(a, b, l).max_abs_diff(*w))
            .fold(0.0, f64::max);
        eprintln!("partial {n}^2 f32 on smooth: {err:.3e}");
        assert!(err < 0.5 * last, "{n}: {err:e} did not improve on {last:e}");
        last = err;
    }
}

/// Worst absolute channel difference between `partial`'s f32 path (the batch, what the
/// renderers and `integrate --render-path` give: its pieces' opacity `1 − e^{−τ}` in f32)
/// and its f64 `integrate` on the same f32-rounded segments, over the TFs of [`tfs`] and
/// the built-in `spiky` and `steps`: measured 6.8e-8 (the f32 result's rounding, up to 6e-8
/// near 1, and the f32 opacity's, up to 6e-8, mostly not adding up); bound measured × 2.
/// The method's own error at 256² is 2e-5 ([`PARTIAL_TOL`]), 300 times the difference; a
/// wrong lane or constant in the f32 opacity gives 1e-3 and more.
const PARTIAL_F32_PATH_ABS: f64 = 1.4e-7;

#[test]
fn partial_f32_path_against_its_f64_integrate() {
    let mut all = tfs();
    all.extend(["spiky", "steps"].map(|n| fits::tf::builtin(n).unwrap()));
    for (i, t) in all.iter().enumerate() {
        let m = Partial::new(t, &spec(256, Precision::F32)).unwrap();
        let segs = ptbench_tests::f32_segments(&samples(t, 90 + i as u64));
        let mut out = vec![[0f32; 4]; segs.len()];
        m.integrate_batch(&segs, &mut out);
        let (mut worst, mut at) = (0.0_f64, (0.0, 0.0, 0.0));
        for (s, o) in segs.iter().zip(&out) {
            assert_eq!(*o, m.integrate_f32(s.sf, s.sb, s.l), "batch = per segment");
            let f64_path = m.integrate(s.sf as f64, s.sb as f64, s.l as f64);
            let e = Rgba::from_f32(*o).max_abs_diff(f64_path);
            if e > worst {
                (worst, at) = (e, (s.sf, s.sb, s.l));
            }
        }
        eprintln!(
            "partial f32 path on {}: worst abs difference to its f64 integrate {worst:.2e} at {at:?} (bound {PARTIAL_F32_PATH_ABS:e})",
            t.name
        );
        assert!(
            worst <= PARTIAL_F32_PATH_ABS,
            "{}: {worst:e} at {at:?}",
            t.name
        );
    }
}

/// The table's nodes are the closed form rounded to f32; the `γ = 1` edge is `Ψ = 0`.
#[test]
fn psi_table_nodes() {
    let n = 33;
    let t = PsiTable::build(n, Precision::F32, true).unwrap();
    let tx = t.texels();
    let depth = |i: usize| {
        let g = i as f64 / (n - 1) as f64;
        g / (1.0 - g)
    };
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let want = fits::special::psi(depth(i), depth(j)) as f32;
            assert_eq!(tx[j * n + i], want, "node ({i}, {j})");
            // A lookup exactly at a node returns the node.
            assert!((t.lookup(depth(i), depth(j)) - want as f64).abs() < 1e-6);
        }
        assert_eq!(tx[j * n + n - 1], 0.0);
        assert_eq!(tx[(n - 1) * n + j], 0.0);
    }
    assert_eq!(tx[0], 1.0);
}

#[test]
fn partial_memory_and_bad_size() {
    let t = fits::tf::builtin("smooth").unwrap();
    for (p, bytes) in [(Precision::F32, 4), (Precision::F16, 2), (Precision::U8, 1)] {
        let m = Partial::new(&t, &spec(256, p)).unwrap();
        assert_eq!(m.memory_bytes(), 256 * 256 * bytes);
        let desc = fits::method_desc("partial").unwrap();
        assert_eq!(desc.memory_bytes(&spec(256, p)), m.memory_bytes());
    }
    let err = Partial::new(&t, &spec(1, Precision::F32)).unwrap_err();
    assert!(err.to_string().contains("n_scalar = 1"), "{err}");
}

/// `adaptive` (256² f32 Ψ table) against `exact`, each segment its own primitive: its worst
/// absolute channel error is bounded by the larger of its thin path's proven bound
/// (`fits::adaptive::THIN_TAU`, 1e-4) and `partial`'s at the same table (2e-5 above), plus
/// the f32 rounding of inputs and results on the batch path (the inputs are rounded before
/// `exact` sees them). Measured: 1.2e-5 on `smooth`, 2.7e-5 on the step TF (thin segments,
/// where `stein`'s error approaches its bound).
const ADAPTIVE_TOL: f64 = fits::adaptive::THIN_TAU;

#[test]
fn adaptive_vs_exact_within_its_bound_on_every_path() {
    for (i, t) in tfs().into_iter().enumerate() {
        let e = Exact::new(&t);
        let m = fits::Method::build("adaptive", &t, &spec(256, Precision::F32)).unwrap();
        let fits::Method::Adaptive(a) = &m else {
            panic!("adaptive builds as Method::Adaptive")
        };
        let segs = ptbench_tests::f32_segments(&samples(&t, 70 + i as u64));
        let mut out = vec![[0f32; 4]; segs.len()];
        a.integrate_batch(&segs, &mut out);
        let mut worst = 0.0_f64;
        for (s, o) in segs.iter().zip(&out) {
            let want = e.integrate(s.sf as f64, s.sb as f64, s.l as f64);
            worst = worst.max(Rgba::from_f32(*o).max_abs_diff(want));
            let f64_path = a.integrate(s.sf as f64, s.sb as f64, s.l as f64);
            worst = worst.max(f64_path.max_abs_diff(want));
        }
        let paths = a.path_counts();
        eprintln!(
            "adaptive on {}: worst abs error {worst:.3e} (bound {ADAPTIVE_TOL:e}); segments per path {paths:?}",
            t.name
        );
        assert!(worst <= ADAPTIVE_TOL, "{}: {worst:e}", t.name);
        assert!(
            paths[1] > 0 && paths[2] > 0 && paths[3] > 0,
            "{}: the sample reaches the thin, linear and table paths: {paths:?}",
            t.name
        );
    }
}
