//! `analytic` against `exact` (random and extreme segments) and against the golden values.

use fits::analytic::Analytic;
use fits::exact::Exact;
use fits::tf::{BUILTINS, TfSource};
use fits::{Rgba, SegmentMethod, TransferFunction};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// `analytic` vs `exact`, relative per channel. Measured worst here: 1.33e-13 (`bluntfin`,
/// extreme set; 6.8e-14 on the other TFs) and 5.4e-14 (random set), printed by
/// `analytic_matches_exact_* -- --nocapture`; set by the closed form's cancellation just
/// above `SERIES_DEPTH` (≈ 1e-14/τ) and by `exact`'s own 1e-14-per-sub-piece tolerance.
/// Bound: the measured worst × 10 (issue 9: it was 1e-10, 750× the measurement).
pub const ANALYTIC_VS_EXACT_REL: f64 = 1.4e-12;

/// Below this magnitude a channel is compared absolutely: the error is divided by
/// `max(|exact|, ANALYTIC_REL_FLOOR)` (issue 2: "absolute where the value is below 1e-12").
pub const ANALYTIC_REL_FLOOR: f64 = 1e-12;

/// `analytic` vs the golden values (mpmath, 30 digits), absolute per channel. The golden
/// README gives 1.2e-15 between its two evaluations; measured worst here 1.1e-15. 1e-13
/// is `exact`'s own golden bound, kept so that the two tests state the same contract.
pub const ANALYTIC_VS_GOLDEN_ABS: f64 = 1e-13;

/// Relative error of `got` against `want`, worst channel, with the absolute floor.
fn rel_err(got: Rgba, want: Rgba) -> f64 {
    let (g, w) = (got.to_array(), want.to_array());
    (0..4)
        .map(|c| (g[c] - w[c]).abs() / w[c].abs().max(ANALYTIC_REL_FLOOR))
        .fold(0.0, f64::max)
}

/// Compares both methods on every segment; returns the worst relative error and the case.
fn worst_vs_exact(tf: &TransferFunction, segs: &[(f64, f64, f64)]) -> (f64, (f64, f64, f64)) {
    let (a, e) = (Analytic::new(tf), Exact::new(tf));
    let mut worst = (0.0, (0.0, 0.0, 0.0));
    for &(sf, sb, l) in segs {
        let (ga, ge) = (a.integrate(sf, sb, l), e.integrate(sf, sb, l));
        assert!(
            ga.is_finite(),
            "{}: non-finite {ga:?} at {sf},{sb},{l}",
            tf.name
        );
        let err = rel_err(ga, ge);
        if err > worst.0 || err.is_nan() {
            worst = (err, (sf, sb, l));
        }
    }
    worst
}

fn check(tf: &TransferFunction, what: &str, segs: &[(f64, f64, f64)]) {
    let (err, case) = worst_vs_exact(tf, segs);
    eprintln!(
        "analytic vs exact [{} / {what}]: worst rel {err:.3e} at {case:?} ({} segments)",
        tf.name,
        segs.len()
    );
    let (a, e) = (Analytic::new(tf), Exact::new(tf));
    assert!(
        err <= ANALYTIC_VS_EXACT_REL,
        "{} / {what}: rel error {err:.3e} at {case:?}: analytic {:?} exact {:?}",
        tf.name,
        a.integrate(case.0, case.1, case.2),
        e.integrate(case.0, case.1, case.2)
    );
}

fn tf(name: &str, color: &[(f64, [f64; 3])], ext: &[(f64, f64)]) -> TransferFunction {
    TransferFunction::new(name, color.to_vec(), ext.to_vec(), &TfSource::Code).unwrap()
}

/// The golden TF's knots, built in code so the step cases run without `shared/`.
fn steps_tf() -> TransferFunction {
    ptbench_tests::golden_knots_tf("steps")
}

/// Zero extinction over most of the domain and one narrow, very high spike.
fn spike_tf() -> TransferFunction {
    tf(
        "spike",
        &[
            (0.0, [0.1, 0.2, 0.9]),
            (0.5, [1.0, 1.0, 0.2]),
            (1.0, [0.9, 0.1, 0.1]),
        ],
        &[
            (0.0, 0.0),
            (0.49, 0.0),
            (0.5, 5000.0),
            (0.51, 0.0),
            (1.0, 0.0),
        ],
    )
}

/// Every TF the comparisons run on: the built-ins, the step TF, the spike TF.
fn all_tfs() -> Vec<TransferFunction> {
    let mut v: Vec<TransferFunction> = BUILTINS
        .iter()
        .map(|b| fits::tf::builtin(b.name).unwrap())
        .collect();
    v.push(steps_tf());
    v.push(spike_tf());
    if let Some((g, _)) = ptbench_tests::golden() {
        v.push(g);
    }
    v
}

/// Random segments: scalars over the domain widened by 20 % on each side (so some lie
/// outside the knots), `l` log-uniform over [1e-12, 1e3].
fn random_segments(tf: &TransferFunction, n: usize, seed: u64) -> Vec<(f64, f64, f64)> {
    let (lo, hi) = tf.domain();
    let w = hi - lo;
    let mut r = Pcg64::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let sf = lo - 0.2 * w + 1.4 * w * r.random::<f64>();
            let sb = lo - 0.2 * w + 1.4 * w * r.random::<f64>();
            let l = 10f64.powf(r.random_range(-12.0..3.0));
            (sf, sb, l)
        })
        .collect()
}

/// Extreme segments: `Sb = Sf` exactly and within 1e-14, on and beside every knot, both
/// ends outside the knots, every length decade from 1e-12 to 1e3, and lengths chosen so
/// that `τ = l·ρ̄` spans 1e-8 … 1e4 (including the series/closed-form switch at 1/16), and
/// segments from far away to 1e-14 on either side of every knot. (Issue 9: this product used
/// to stop at τ = 60 and leave out the far-to-knot segments, because `exact` needed 0.1–40 s
/// for each; since its deep-tail fix it takes ≤ 8 ms, measured, and nothing is left out.)
/// [`deep_segments`] covers τ to 1e4 from outside the domain.
fn extreme_segments(tf: &TransferFunction) -> Vec<(f64, f64, f64)> {
    let (lo, hi) = tf.domain();
    let w = hi - lo;
    let mut scalars: Vec<f64> = vec![lo - 0.3 * w, lo - 1e-9, hi + 1e-9, hi + 0.3 * w];
    scalars.extend_from_slice(tf.knots());
    for i in 0..=8 {
        scalars.push(lo + w * i as f64 / 8.0 + 1e-3);
    }
    let lengths: Vec<f64> = (-12..=3).map(|e| 10f64.powi(e)).collect();
    let mut pairs = Vec::new();
    for &a in &scalars {
        for &b in &scalars {
            pairs.push((a, b));
        }
        for d in [0.0, 1e-14, -1e-14, 3e-15, 1e-12, 1e-9] {
            pairs.push((a, a + d));
        }
    }
    // Segments across a knot by 1e-14 and 1e-7 on either side, and from far away (outside
    // the domain, its ends, its middle) to 1e-14 on either side of the knot, both ways.
    for &k in tf.knots() {
        for d in [1e-14, 1e-7] {
            pairs.extend([(k - d, k + d), (k + d, k - d), (k - d, k + 2.0 * d)]);
        }
        for far in [lo - 0.3 * w, lo, lo + 0.37 * w, hi, hi + 0.3 * w] {
            for d in [1e-14, -1e-14] {
                pairs.extend([(far, k + d), (k + d, far)]);
            }
        }
    }
    let mut out = Vec::new();
    for &(a, b) in &pairs {
        let rho = tf.mean_extinction(a, b);
        let mut ls = lengths.clone();
        if rho > 0.0 {
            for t in [
                1e-8, 1e-3, 0.03, 0.0625, 0.07, 0.5, 3.0, 40.0, 100.0, 1e3, 1e4,
            ] {
                ls.push(t / rho);
            }
        }
        out.extend(ls.into_iter().map(|l| (a, b, l)));
    }
    out
}

/// Deep segments, τ = l·ρ̄ from 100 to 1e4 and `l = 1e3`, across the domain, from outside
/// it, and with `Sb = Sf` (exactly and within 1e-14).
fn deep_segments(tf: &TransferFunction) -> Vec<(f64, f64, f64)> {
    let (lo, hi) = tf.domain();
    let w = hi - lo;
    let m = lo + 0.55 * w;
    let pairs = [
        (lo - 0.3 * w, hi + 0.3 * w),
        (hi + 0.3 * w, lo + 0.1 * w),
        (lo + 0.2 * w, hi - 0.2 * w),
        (m, m),
        (m, m + 1e-14),
        (hi + 0.3 * w, hi + 0.3 * w),
    ];
    let mut out = Vec::new();
    for (a, b) in pairs {
        let rho = tf.mean_extinction(a, b);
        out.push((a, b, 1e3));
        if rho > 0.0 {
            out.extend([100.0, 1e4].map(|t| (a, b, t / rho)));
        }
    }
    out
}

#[test]
fn analytic_matches_exact_random() {
    for (i, t) in all_tfs().iter().enumerate() {
        check(t, "random", &random_segments(t, 4000, 17 + i as u64));
    }
}

#[test]
fn analytic_matches_exact_extreme() {
    for t in all_tfs() {
        check(&t, "extreme", &extreme_segments(&t));
        check(&t, "deep", &deep_segments(&t));
    }
}

/// A segment from a zero-extinction region into the spike and out again, and ending in it,
/// at many lengths: the closed form must handle `ρ = 0` pieces (`Ψ = 1`) and pieces whose
/// depth jumps by decades.
#[test]
fn analytic_zero_extinction_into_spike() {
    let t = spike_tf();
    let mut segs = Vec::new();
    for e in -12..=3 {
        let l = 10f64.powi(e);
        for &(sf, sb) in &[
            (0.1, 0.9),
            (0.9, 0.1),
            (0.2, 0.5),
            (0.5, 0.2),
            (0.3, 0.495),
            (0.495, 0.3),
            (0.49, 0.51),
            (0.1, 0.3),
        ] {
            segs.push((sf, sb, l));
        }
    }
    check(&t, "zero extinction into spike", &segs);
    // Zero-extinction pieces really are transparent.
    let a = Analytic::new(&t).integrate(0.1, 0.3, 1e3);
    assert_eq!(a, Rgba::ZERO);
}

/// Opacity-only knots must split the segment. VTK 9's linear integrator splits only at the
/// knots of its colour function, so here it would see ρ = 0 at both colour knots and return
/// a transparent segment; the real integral is nearly opaque.
#[test]
fn opacity_only_knot_splits() {
    let colour = [(0.0, [1.0, 0.0, 0.0]), (1.0, [0.0, 0.0, 1.0])];
    let with_knot = tf(
        "opacity-knot",
        &colour,
        &[(0.0, 0.0), (0.5, 40.0), (1.0, 0.0)],
    );
    // What a colour-knot-only integrator sees: ρ linear between the colour knots.
    let dropped = tf("dropped", &colour, &[(0.0, 0.0), (1.0, 0.0)]);
    let segs: Vec<_> = [(0.1, 0.9, 1.0), (0.9, 0.2, 0.3), (0.0, 1.0, 2.0)]
        .into_iter()
        .collect();
    check(&with_knot, "opacity-only knot", &segs);
    let (a, d) = (Analytic::new(&with_knot), Exact::new(&dropped));
    for &(sf, sb, l) in &segs {
        let got = a.integrate(sf, sb, l);
        let wrong = d.integrate(sf, sb, l);
        assert!(
            got.a > 0.9 && (got.a - wrong.a).abs() > 0.9,
            "the case does not discriminate: {got:?} vs {wrong:?}"
        );
    }
}

/// Colour-only knots must split the segment too: a colour spike between two extinction
/// knots.
#[test]
fn colour_only_knot_splits() {
    let with_knot = tf(
        "colour-knot",
        &[
            (0.0, [0.0, 0.0, 0.0]),
            (0.5, [1.0, 1.0, 1.0]),
            (1.0, [0.0, 0.0, 0.0]),
        ],
        &[(0.0, 2.0), (1.0, 2.0)],
    );
    let dropped = tf(
        "dropped",
        &[(0.0, [0.0, 0.0, 0.0]), (1.0, [0.0, 0.0, 0.0])],
        &[(0.0, 2.0), (1.0, 2.0)],
    );
    let segs = [(0.1, 0.9, 1.0), (0.9, 0.2, 0.3), (0.0, 1.0, 2.0)];
    check(&with_knot, "colour-only knot", &segs);
    let (a, d) = (Analytic::new(&with_knot), Exact::new(&dropped));
    for &(sf, sb, l) in &segs {
        let (got, wrong) = (a.integrate(sf, sb, l), d.integrate(sf, sb, l));
        assert!(
            (got.r - wrong.r).abs() > 0.1 * got.a,
            "the case does not discriminate: {got:?} vs {wrong:?}"
        );
    }
}

#[test]
fn analytic_matches_golden() {
    let Some((t, rows)) = ptbench_tests::golden() else {
        return;
    };
    let m = Analytic::new(&t);
    let worst = ptbench_tests::worst_golden_error(&m, &rows);
    eprintln!(
        "analytic vs golden: worst abs error {:.3e} at row {} ({:?}) of {}",
        worst.0,
        worst.1 + 2,
        rows[worst.1],
        rows.len()
    );
    assert!(
        worst.0 <= ANALYTIC_VS_GOLDEN_ABS,
        "worst {:.3e} > {ANALYTIC_VS_GOLDEN_ABS:e}",
        worst.0
    );
}

/// The f32 path is the f64 result rounded (analytic computes in f64 throughout).
#[test]
fn analytic_f32_is_rounded_f64() {
    let t = steps_tf();
    let m = Analytic::new(&t);
    for (sf, sb, l) in random_segments(&t, 500, 3) {
        let (sf, sb, l) = (sf as f32, sb as f32, l as f32);
        let want = m.integrate(sf as f64, sb as f64, l as f64).to_f32();
        assert_eq!(m.integrate_f32(sf, sb, l), want);
        let mut out = [[0f32; 4]; 1];
        m.integrate_batch(&[fits::Segment { sf, sb, l }], &mut out);
        assert_eq!(out[0], want);
    }
}
