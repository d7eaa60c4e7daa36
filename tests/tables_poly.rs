//! `poly0`…`poly4` (fits `slice|lsq|cheb`), the 2D `ρ̄` table and the `1 − exp` table
//! against `exact` (SPEC §2, issue 2). Errors are measured on premultiplied RGBA, over
//! stratified `(Sf, Sb, l)` samples of the TF domain × `[0, l_max]`; every test prints
//! what it measured (`cargo test -p ptbench-tests tables_poly -- --nocapture`).

use std::collections::HashMap;
use std::sync::OnceLock;

use fits::tables::{EXP_X_MAX, ExpTable, PolyFit, PolyMethod, RhoBarTable};
use fits::{Fit, Precision, Rgba, SegmentMethod, TableSpec, TransferFunction, tf};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Texels per axis of the test tables: the default (256) would make the suite's builds
/// take minutes on two cores; 64 keeps the bilinear error visible but small.
pub(crate) const N_TEST: usize = 64;
/// Strata per axis of the error samples (`K³` segments).
const K: usize = 14;
/// `l_max` of the tests (the default).
pub(crate) const L_MAX: f64 = 1.0;

/// The error of one method against `exact`.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Err {
    /// RMS over the samples and the four channels.
    pub rms: f64,
    /// Largest absolute channel error.
    pub max: f64,
    /// RMS of the α channel alone.
    pub rms_alpha: f64,
    /// RMS of the colour channels alone.
    pub rms_rgb: f64,
    /// Largest α error.
    pub max_alpha: f64,
}

pub(crate) fn smooth() -> &'static TransferFunction {
    static TF: OnceLock<TransferFunction> = OnceLock::new();
    TF.get_or_init(|| tf::builtin("smooth").expect("built-in"))
}

pub(crate) fn spec(order_fit: Fit) -> TableSpec {
    TableSpec {
        n_scalar: N_TEST,
        l_max: L_MAX,
        fit: order_fit,
        ..TableSpec::default()
    }
}

/// One error sample: `(Sf, Sb, l)` and its exact RGBA.
pub(crate) type Sample = ((f64, f64, f64), Rgba);

/// Stratified jittered samples of `(Sf, Sb, l)` over the domain × `[0, l_max]`, with the
/// exact RGBA of each.
pub(crate) fn samples() -> &'static [Sample] {
    static S: OnceLock<Vec<Sample>> = OnceLock::new();
    S.get_or_init(|| {
        let tf = smooth();
        let (lo, hi) = tf.domain();
        let mut r = Pcg64::seed_from_u64(2002);
        let mut v = Vec::with_capacity(K * K * K);
        for a in 0..K {
            for b in 0..K {
                for c in 0..K {
                    let sf = lo + (hi - lo) * (a as f64 + r.random::<f64>()) / K as f64;
                    let sb = lo + (hi - lo) * (b as f64 + r.random::<f64>()) / K as f64;
                    let l = L_MAX * (c as f64 + r.random::<f64>()) / K as f64;
                    v.push(((sf, sb, l), fits::exact::integrate(tf, sf, sb, l)));
                }
            }
        }
        v
    })
}

/// RMS and max of `m` against the exact samples.
pub(crate) fn error(m: &impl SegmentMethod) -> Err {
    let (mut s, mut sa, mut sc) = (0.0, 0.0, 0.0);
    let (mut mx, mut mxa): (f64, f64) = (0.0, 0.0);
    let set = samples();
    for &((sf, sb, l), e) in set {
        let g = m.integrate(sf, sb, l).to_array();
        for (x, y) in g.iter().zip(e.to_array()) {
            let d = x - y;
            s += d * d;
            mx = mx.max(d.abs());
        }
        let da = g[3] - e.a;
        sc += (0..3)
            .map(|c| (g[c] - e.to_array()[c]).powi(2))
            .sum::<f64>();
        sa += da * da;
        mxa = mxa.max(da.abs());
    }
    Err {
        rms: (s / (4 * set.len()) as f64).sqrt(),
        max: mx,
        rms_alpha: (sa / set.len() as f64).sqrt(),
        rms_rgb: (sc / (3 * set.len()) as f64).sqrt(),
        max_alpha: mxa,
    }
}

/// Every `(order, fit)` fitted once on `smooth` at [`N_TEST`] (shared by the tests).
pub(crate) fn fits_cache() -> &'static HashMap<(usize, Fit), PolyFit> {
    static F: OnceLock<HashMap<(usize, Fit), PolyFit>> = OnceLock::new();
    F.get_or_init(|| {
        let mut m = HashMap::new();
        for order in 0..=4 {
            for &fit in Fit::ALL {
                let f = PolyFit::build(smooth(), order, &spec(fit)).expect("builds");
                m.insert((order, fit), f);
            }
        }
        m
    })
}

pub(crate) fn method(order: usize, fit: Fit, p: Precision, normalize: bool) -> PolyMethod {
    PolyMethod::from_fit(&fits_cache()[&(order, fit)], p, normalize)
}

/// Index of a fit in [`Fit::ALL`] (`slice`, `lsq`, `cheb`).
pub(crate) fn fit_index(f: Fit) -> usize {
    Fit::ALL.iter().position(|&x| x == f).expect("listed")
}

/// RMS (over all four channels) error of `poly<n>` (row) with fit `slice|lsq|cheb`
/// (column) at f32 against `exact` on `smooth`, 64² tables, `l_max = 1`: the measured
/// values (printed by `poly_matches_exact_on_smooth`) times 1.5, rounded up. From `poly3`
/// on every fit sits at the floor set by bilinear interpolation of the tables across the
/// knot of both κ and ρ at s = 0.5 (4.7e-5 RMS, 1.93e-3 max, in the colour: α's own
/// error is 2.7e-6 RMS, 6.2e-5 max).
const POLY_F32_RMS: [[f64; 3]; 5] = [
    [3.5e-2, 1.1e-2, 1.3e-2],
    [1.6e-3, 5.0e-4, 7.6e-4],
    [1.5e-4, 8.3e-5, 1.1e-4],
    [7.2e-5, 7.2e-5, 7.2e-5],
    [7.1e-5, 7.1e-5, 7.1e-5],
];
/// Max companion of [`POLY_F32_RMS`] (measured max × 1.5, rounded up; measured: poly0
/// 0.149 / 0.045 / 0.067, poly1 7.1e-3 / 3.2e-3 / 4.0e-3, poly2+ 1.93e-3).
const POLY_F32_MAX: [[f64; 3]; 5] = [
    [0.23, 6.7e-2, 0.11],
    [1.1e-2, 4.8e-3, 6.0e-3],
    [2.9e-3, 2.9e-3, 2.9e-3],
    [2.9e-3, 2.9e-3, 2.9e-3],
    [2.9e-3, 2.9e-3, 2.9e-3],
];

#[test]
fn poly_matches_exact_on_smooth() {
    let mut fails = Vec::new();
    for order in 0..=4 {
        for &fit in Fit::ALL {
            let m = method(order, fit, Precision::F32, true);
            let e = error(&m);
            eprintln!(
                "poly{order}-{fit} f32 n={N_TEST}: rms {:.3e} max {:.3e} (alpha rms {:.3e} max {:.3e})",
                e.rms, e.max, e.rms_alpha, e.max_alpha
            );
            let k = fit_index(fit);
            if e.rms > POLY_F32_RMS[order][k] || e.max > POLY_F32_MAX[order][k] {
                fails.push(format!("poly{order}-{fit}: {e:?}"));
            }
        }
    }
    assert!(fails.is_empty(), "above tolerance: {fails:?}");
}

/// `slice` reproduces `exact` at its own slice thicknesses on the grid's texels (no
/// interpolation error), to f32 rounding of the coefficients, of the texel coordinates
/// and of `1 − exp` at f32: measured max 1.1e-7 over every order, `slice` and `cheb`; the
/// bound is 3e-7, five f32 ulps of 1.
const SLICE_AT_NODES_F32: f64 = 3e-7;

#[test]
fn slice_reproduces_exact_at_slices() {
    let tf = smooth();
    let (lo, hi) = tf.domain();
    let mut worst: f64 = 0.0;
    for order in 0..=4 {
        for &fit in &[Fit::Slice, Fit::Cheb] {
            let f = &fits_cache()[&(order, fit)];
            let m = PolyMethod::from_fit(f, Precision::F32, true);
            for &u in f.nodes_u() {
                let l = u * L_MAX;
                for j in (0..N_TEST).step_by(5) {
                    for i in (0..N_TEST).step_by(3) {
                        let sf = fits::tables::slices::grid_scalar(lo, hi, N_TEST, i);
                        let sb = fits::tables::slices::grid_scalar(lo, hi, N_TEST, j);
                        let e = fits::exact::integrate(tf, sf, sb, l);
                        let g = m.integrate(sf, sb, l);
                        worst = worst.max(g.max_abs_diff(e));
                    }
                }
            }
        }
    }
    eprintln!("slice/cheb at their nodes, on texels: max error {worst:.3e}");
    assert!(worst <= SLICE_AT_NODES_F32, "{worst:e}");
}

/// RMS over `l ∈ [0, l_max]` (midpoint rule, [`L_DENSE`] points) of the colour error
/// `α(p − g)` of f64 coefficients `d` against the exact slices at texel `(sf, sb)`.
fn colour_rms_at(tf: &TransferFunction, sf: f64, sb: f64, d: &[[f64; 3]]) -> f64 {
    let mut s = 0.0;
    for k in 0..L_DENSE {
        let l = L_MAX * (k as f64 + 0.5) / L_DENSE as f64;
        let e = fits::exact::integrate(tf, sf, sb, l);
        let p = fits::tables::fit::eval_poly(d, l / L_MAX);
        for (ch, c) in [e.r, e.g, e.b].into_iter().enumerate() {
            s += (e.a * p[ch] - c).powi(2);
        }
    }
    s / (3 * L_DENSE) as f64
}

/// Thickness samples of the `lsq`-vs-`slice` comparison.
const L_DENSE: usize = 64;

/// At texels the `lsq` fit minimises the Gauss–Legendre estimate of `∫ α²(p − g)² dl`, so
/// its colour RMS over a dense midpoint rule can exceed `slice`'s only by the difference of
/// the two quadratures of that integral: relative slack 1e-6 (the measured ratios are
/// printed; the closest, poly4, is 0.9999).
const LSQ_VS_SLICE_TEXEL_REL: f64 = 1e-6;

/// Off the texels both fits add the same bilinear interpolation error; from `poly3` on it
/// dominates and the fits agree to 1e-3 relative (measured: poly4 lsq/slice RMS ratio
/// 1.00003 at f32, the one place where `lsq` is not ahead). Relative slack 1e-3.
const LSQ_VS_SLICE_OFFGRID_REL: f64 = 1e-3;

#[test]
fn lsq_not_worse_than_slice() {
    let tf = smooth();
    let (lo, hi) = tf.domain();
    let g = |i| fits::tables::slices::grid_scalar(lo, hi, N_TEST, i);
    let mut fails = Vec::new();
    for order in 0..=4 {
        let (fl, fs) = (
            &fits_cache()[&(order, Fit::Lsq)],
            &fits_cache()[&(order, Fit::Slice)],
        );
        let (mut el, mut es) = (0.0, 0.0);
        for j in (0..N_TEST).step_by(7) {
            for i in (0..N_TEST).step_by(5) {
                el += colour_rms_at(tf, g(i), g(j), fl.coefficients(i, j));
                es += colour_rms_at(tf, g(i), g(j), fs.coefficients(i, j));
            }
        }
        let cnt = (N_TEST.div_ceil(7) * N_TEST.div_ceil(5)) as f64;
        let (el, es) = ((el / cnt).sqrt(), (es / cnt).sqrt());
        let off_l = error(&method(order, Fit::Lsq, Precision::F32, true)).rms;
        let off_s = error(&method(order, Fit::Slice, Precision::F32, true)).rms;
        eprintln!(
            "poly{order}: colour RMS at texels lsq {el:.4e} slice {es:.4e} (ratio {:.5}); \
             off-grid RGBA RMS lsq {off_l:.4e} slice {off_s:.4e} (ratio {:.5})",
            el / es,
            off_l / off_s
        );
        if el > es * (1.0 + LSQ_VS_SLICE_TEXEL_REL) {
            fails.push(format!("poly{order} at texels: lsq {el:e} > slice {es:e}"));
        }
        if off_l > off_s * (1.0 + LSQ_VS_SLICE_OFFGRID_REL) {
            fails.push(format!(
                "poly{order} off-grid: lsq {off_l:e} > slice {off_s:e}"
            ));
        }
    }
    assert!(fails.is_empty(), "{fails:?}");
}

#[test]
fn error_decreases_with_order() {
    let mut fails = Vec::new();
    for &fit in Fit::ALL {
        let e: Vec<f64> = (0..=4)
            .map(|n| error(&method(n, fit, Precision::F32, true)).rms)
            .collect();
        eprintln!(
            "{fit}: RMS by order {:?}",
            e.iter().map(|v| format!("{v:.4e}")).collect::<Vec<_>>()
        );
        for n in 1..=4 {
            if e[n] >= e[n - 1] {
                fails.push(format!(
                    "{fit}: poly{n} {:e} >= poly{} {:e}",
                    e[n],
                    n - 1,
                    e[n - 1]
                ));
            }
        }
    }
    assert!(fails.is_empty(), "{fails:?}");
}

/// The `lsq` objective is converged at `LSQ_NODES`: with twice the nodes the poly4/lsq
/// RGBA RMS on `smooth` changes by less than this (measured 0; the f32 tables are the
/// same to rounding).
const LSQ_NODES_CONVERGED: f64 = 1e-9;

#[test]
fn lsq_nodes_converged() {
    let f =
        PolyFit::build_with_lsq_nodes(smooth(), 4, &spec(Fit::Lsq), 2 * fits::tables::LSQ_NODES)
            .expect("builds");
    let a = error(&method(4, Fit::Lsq, Precision::F32, true)).rms;
    let b = error(&PolyMethod::from_fit(&f, Precision::F32, true)).rms;
    eprintln!(
        "poly4-lsq RMS: {} nodes {a:.6e}, {} nodes {b:.6e}",
        fits::tables::LSQ_NODES,
        2 * fits::tables::LSQ_NODES
    );
    assert!((a - b).abs() <= LSQ_NODES_CONVERGED, "{a:e} vs {b:e}");
}

/// Relative error of the f32 `ρ̄` table's bilinear lookup near the diagonal, away from the
/// extinction knot: on one linear piece of `ρ`, `ρ̄(a, b) = (ρ(a) + ρ(b))/2` is itself
/// bilinear, so only f32 rounding is left (measured 2.3e-7); bound 5e-7.
const RHO_NEAR_DIAGONAL_REL: f64 = 5e-7;

/// Within one texel of the knot at s = 0.5 the kink of `ρ̄` is interpolated bilinearly:
/// measured 5.9e-4 relative near the diagonal on 64² texels; bound 1.5e-3.
const RHO_AT_KNOT_REL: f64 = 1.5e-3;

#[test]
fn rhobar_accurate_as_sb_approaches_sf() {
    let tf = smooth();
    let (lo, hi) = tf.domain();
    let t = RhoBarTable::build(tf, N_TEST, Precision::F32).expect("builds");
    // The diagonal texels are ρ itself.
    for i in 0..N_TEST {
        let s = fits::tables::slices::grid_scalar(lo, hi, N_TEST, i);
        assert_eq!(t.exact_at(i, i), tf.extinction_at(s), "diagonal texel {i}");
    }
    let h = (hi - lo) / (N_TEST - 1) as f64;
    let mut r = Pcg64::seed_from_u64(5);
    let (mut worst_far, mut worst_knot, mut worst_naive): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for _ in 0..2000 {
        let s = lo + (hi - lo) * r.random::<f64>();
        for &d in &[0.0, 1e-15, 1e-12, 1e-9, 1e-6, 1e-4, -1e-4, -1e-9] {
            let sb = (s + d).clamp(lo, hi);
            let want = tf.mean_extinction(s, sb);
            let got = t.lookup(s as f32, sb as f32) as f64;
            let rel = (got - want).abs() / want;
            if (s - 0.5).abs() > 1.5 * h && (sb - 0.5).abs() > 1.5 * h {
                worst_far = worst_far.max(rel);
            } else {
                worst_knot = worst_knot.max(rel);
            }
            if d != 0.0 && sb != s {
                let naive = (tf.extinction_integral(sb) - tf.extinction_integral(s)) / (sb - s);
                worst_naive = worst_naive.max((naive - want).abs() / want);
            }
        }
    }
    eprintln!(
        "rho-bar near the diagonal: rel error {worst_far:.2e} away from the knot, \
         {worst_knot:.2e} within 1.5 texels of it; the cancelling quotient (R(Sb)-R(Sf))/(Sb-Sf) \
         in f64 would be off by {worst_naive:.2e}"
    );
    assert!(worst_far <= RHO_NEAR_DIAGONAL_REL, "{worst_far:e}");
    assert!(worst_knot <= RHO_AT_KNOT_REL, "{worst_knot:e}");
}

/// α of a homogeneous segment (`Sb = Sf`) from the poly tables against `exact`, f32, away
/// from the knot: measured 9.0e-8; bound 5e-7 (f32 rounding).
const ALPHA_DIAGONAL_F32: f64 = 5e-7;

#[test]
fn alpha_exact_on_homogeneous_segments() {
    let tf = smooth();
    let m = method(2, Fit::Slice, Precision::F32, true);
    let h = 1.0 / (N_TEST - 1) as f64;
    let mut worst: f64 = 0.0;
    for k in 0..500 {
        let s = (k as f64 + 0.5) / 500.0;
        if (s - 0.5).abs() < 1.5 * h {
            continue;
        }
        for &l in &[1e-6, 1e-3, 0.1, 0.5, 1.0] {
            let e = fits::exact::integrate(tf, s, s, l).a;
            worst = worst.max((m.integrate(s, s, l).a - e).abs());
        }
    }
    eprintln!("alpha at Sb = Sf: max error {worst:.2e}");
    assert!(worst <= ALPHA_DIAGONAL_F32, "{worst:e}");
}

/// The f32 `1 − exp` table's linear-interpolation error: at most `h²/8` with
/// `h = EXP_X_MAX/4095` (2.06e-6) plus f32 rounding; measured 2.06e-6, bound 2.2e-6.
const EXP_TABLE_F32_MAX: f64 = 2.2e-6;

#[test]
fn exp_table_accuracy() {
    let t = ExpTable::build(Precision::F32);
    let mut worst: f64 = 0.0;
    let mut prev = -1.0f32;
    for k in 0..200_000 {
        let x = (EXP_X_MAX + 4.0) * k as f64 / 200_000.0;
        let got = t.lookup(x as f32);
        assert!(got >= prev, "1-exp table not monotone at x = {x}");
        prev = got;
        worst = worst.max((got as f64 + (-x).exp_m1()).abs());
    }
    eprintln!("1-exp table f32: max error {worst:.3e}");
    assert!(worst <= EXP_TABLE_F32_MAX, "{worst:e}");
    assert_eq!(t.lookup(0.0), 0.0);
    assert_eq!(t.lookup(f32::NAN), 0.0);
    assert_eq!(t.lookup(-3.0), 0.0);
}

/// The u8 `1 − exp` table as a sampler filters it in 8-bit fixed point
/// (`ExpTable::lookup_hw_u8`, lavapipe's rule) against the plain lookup of the same
/// levels: at a texel centre the weight is 0 and both give the stored level; between, the
/// 8-bit weight (≤ 1/512 off) and the lerp's rounding to a level (≤ ½ level) keep it within
/// about half a level (measured max 1.97e-3, 0.50 level; bound one level of 1/255, 2×).
const EXP_TABLE_HW_U8_MAX: f64 = 1.0 / 255.0;

#[test]
fn exp_table_hardware_u8_filtering_emulation() {
    let t = ExpTable::build(Precision::U8);
    let inv_dx = t.inv_dx() as f64;
    let (mut worst, mut prev): (f64, f32) = (0.0, -1.0);
    for k in 0..200_000 {
        let x = ((EXP_X_MAX + 4.0) * k as f64 / 200_000.0) as f32;
        let (hw, plain) = (t.lookup_hw_u8(x), t.lookup(x));
        assert!(
            hw >= prev,
            "hardware-filtered 1-exp table not monotone at x = {x}"
        );
        prev = hw;
        // A stored 8-bit level.
        assert_eq!((hw * 255.0).round() / 255.0, hw, "x = {x}");
        worst = worst.max((hw as f64 - plain as f64).abs());
    }
    for k in [0usize, 1, 7, 1000, 4094, 4095] {
        let x = (k as f64 / inv_dx) as f32;
        let centre = t.data()[k];
        assert!((t.lookup_hw_u8(x) - centre).abs() < 1e-7, "texel {k}");
    }
    eprintln!("1-exp table u8, hardware filtering vs plain: max {worst:.3e}");
    assert!(worst <= EXP_TABLE_HW_U8_MAX + 1e-7, "{worst:e}");
    assert!(worst > 0.0, "the 8-bit filtering changed nothing");
    assert_eq!(t.lookup_hw_u8(0.0), 0.0);
    assert_eq!(t.lookup_hw_u8(f32::NAN), 0.0);
    assert_eq!(t.lookup_hw_u8(-3.0), 0.0);
}

/// A TF with a narrow, strong extinction spike and a zero-extinction region: optical
/// depths up to ~100 within `l_max`, and `ρ̄ = 0` texels (the `α → 0` fit fallback).
fn spiky() -> &'static TransferFunction {
    static TF: OnceLock<TransferFunction> = OnceLock::new();
    TF.get_or_init(|| {
        TransferFunction::new(
            "spiky-test",
            vec![
                (0.0, [0.0, 0.0, 1.0]),
                (0.5, [1.0, 1.0, 1.0]),
                (1.0, [1.0, 0.0, 0.0]),
            ],
            vec![
                (0.0, 0.0),
                (0.3, 0.0),
                (0.48, 0.5),
                (0.5, 200.0),
                (0.52, 0.5),
                (1.0, 3.0),
            ],
            &fits::tf::TfSource::Code,
        )
        .expect("valid TF")
    })
}

/// Every poly method (order × fit × precision × normalised or not) on `smooth` and on
/// the spiky TF, 16² tables (the invariants do not depend on the size). (Issue 9: these were
/// 15², because on the 16² grid the `cheb` poly4 slice at `l = 0.794` asks `exact` for the
/// spiky segment `(1/3, 1, 0.7938926261462365)`, which took over 100 s before `exact`'s
/// deep-tail fix; it takes 52 µs now, measured.)
fn invariant_methods() -> &'static Vec<(String, PolyMethod)> {
    static M: OnceLock<Vec<(String, PolyMethod)>> = OnceLock::new();
    M.get_or_init(|| {
        let mut v = Vec::new();
        for (name, tf) in [("smooth", smooth()), ("spiky", spiky())] {
            for order in 0..=4 {
                for &fit in Fit::ALL {
                    let s = TableSpec {
                        n_scalar: 16,
                        ..spec(fit)
                    };
                    let f = PolyFit::build(tf, order, &s).expect("builds");
                    for &p in Precision::ALL {
                        for norm in [true, false] {
                            v.push((
                                format!("{name} poly{order}-{fit} {p} norm={norm}"),
                                PolyMethod::from_fit(&f, p, norm),
                            ));
                        }
                    }
                }
            }
        }
        v
    })
}

mod invariants {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

        /// SPEC §1 for every poly method: α ∈ [0, 1], 0 ≤ C ≤ α per channel (κ ≤ 1), no
        /// NaN/inf, α non-decreasing in l; scalars beyond the domain and l beyond l_max
        /// (extrapolated) included.
        #[test]
        fn poly_invariants(
            k in 0usize..300,
            sf in -0.3f64..1.3,
            sb in -0.3f64..1.3,
            l in prop_oneof![Just(0.0), 0.0f64..1e-6, 0.0f64..3.0],
            dl in 0.0f64..1.0,
            same in proptest::bool::weighted(0.2),
        ) {
            let ms = invariant_methods();
            let (name, m) = &ms[k % ms.len()];
            let sb = if same { sf } else { sb };
            let a = m.integrate(sf, sb, l);
            prop_assert!(a.is_finite(), "{name}: {a:?}");
            prop_assert!((0.0..=1.0).contains(&a.a), "{name}: alpha {a:?}");
            for c in [a.r, a.g, a.b] {
                prop_assert!(c >= 0.0 && c <= a.a, "{name}: colour {a:?}");
            }
            let b = m.integrate(sf, sb, l + dl);
            prop_assert!(b.a >= a.a, "{name}: alpha decreases from l={l} to {}: {} > {}", l + dl, a.a, b.a);
        }
    }

    #[test]
    fn poly_invariants_on_bad_input() {
        for (name, m) in invariant_methods().iter().step_by(7) {
            for (sf, sb, l) in [
                (f64::NAN, 0.5, 0.5),
                (0.5, f64::NAN, 0.5),
                (0.5, 0.5, f64::NAN),
                (0.5, 0.5, -1.0),
                (f64::INFINITY, f64::NEG_INFINITY, 0.5),
            ] {
                let a = m.integrate(sf, sb, l);
                assert!(
                    a.is_finite() && (0.0..=1.0).contains(&a.a),
                    "{name} ({sf}, {sb}, {l}): {a:?}"
                );
            }
            assert_eq!(m.integrate(0.5, 0.5, 0.0), Rgba::ZERO, "{name}: l = 0");
        }
    }
}

/// Splitting a segment at its midpoint and composing the halves (SPEC §1), f32 tables on
/// `smooth`, 64²: the composed pair differs from the whole by the two approximations'
/// errors (the halves sit at other `(Sf, Sb, l)` than the whole). Measured max per order
/// 0.111 / 6.1e-3 / 7.4e-4 / 3.7e-4 / 3.7e-4 (printed); bound × 1.5.
const POLY_SPLIT_F32_MAX: [f64; 5] = [0.17, 9.3e-3, 1.2e-3, 5.5e-4, 5.5e-4];

#[test]
fn poly_midpoint_composition() {
    let mut fails = Vec::new();
    for (order, &bound) in POLY_SPLIT_F32_MAX.iter().enumerate() {
        let m = method(order, Fit::Slice, Precision::F32, true);
        let mut worst: f64 = 0.0;
        for &((sf, sb, l), _) in samples() {
            let sm = 0.5 * (sf + sb);
            let whole = m.integrate(sf, sb, l);
            let pair = m
                .integrate(sf, sm, 0.5 * l)
                .over(m.integrate(sm, sb, 0.5 * l));
            worst = worst.max(whole.max_abs_diff(pair));
        }
        eprintln!("poly{order}-slice midpoint split: max {worst:.3e}");
        if worst > bound {
            fails.push(format!("poly{order}: {worst:e}"));
        }
    }
    assert!(fails.is_empty(), "{fails:?}");
}

/// Error of the inlined f32 `1 − exp(−x)` against f64 (absolute, and relative below
/// x = 0.34 where it is `−expm1(−x)` itself): measured 6.0e-8 absolute, 1.2e-7 relative;
/// bounds 1.2e-7 and 3e-7 (one and five f32 ulps of 1 / of the value).
const ONE_MINUS_EXP_F32_ABS: f64 = 1.2e-7;
/// Relative companion of [`ONE_MINUS_EXP_F32_ABS`] for small `x`.
const ONE_MINUS_EXP_F32_REL: f64 = 3e-7;

#[test]
fn one_minus_exp_f32_accuracy() {
    let (mut abs, mut rel): (f64, f64) = (0.0, 0.0);
    let mut prev = 0.0f32;
    for k in 0..400_000 {
        let x = 100.0 * (k as f64 / 400_000.0).powi(3);
        let xf = x as f32;
        let got = fits::tables::one_minus_exp_f32(xf) as f64;
        let want = -(-(xf as f64)).exp_m1();
        abs = abs.max((got - want).abs());
        if xf > 0.0 && xf < 0.34 {
            rel = rel.max((got - want).abs() / want);
        }
        assert!(got as f32 >= prev, "not monotone at {x}");
        prev = got as f32;
    }
    eprintln!("one_minus_exp_f32: max abs {abs:.2e}, max rel (x < 0.34) {rel:.2e}");
    assert!(
        abs <= ONE_MINUS_EXP_F32_ABS && rel <= ONE_MINUS_EXP_F32_REL,
        "{abs:e} {rel:e}"
    );
    assert_eq!(fits::tables::one_minus_exp_f32(0.0), 0.0);
    assert_eq!(fits::tables::one_minus_exp_f32(f32::NAN), 0.0);
    assert_eq!(fits::tables::one_minus_exp_f32(1e30), 1.0);
}

#[test]
fn fit_nodes_are_right() {
    use fits::tables::fit::{cheb_nodes, gauss_legendre01, slice_nodes};
    for m in 1..=32 {
        let (x, w) = gauss_legendre01(m);
        assert!(x.windows(2).all(|p| p[0] < p[1]) && x[0] > 0.0 && x[m - 1] < 1.0);
        for k in 0..2 * m {
            let q: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(k as i32)).sum();
            assert!(
                (q - 1.0 / (k + 1) as f64).abs() < 1e-14,
                "GL m={m} x^{k}: {q}"
            );
        }
    }
    for n in 0..=4 {
        let c = cheb_nodes(n);
        assert_eq!(c.len(), n + 1);
        assert!(c.windows(2).all(|p| p[0] < p[1]) && c[0] > 0.0 && c[n] < 1.0);
        let s = slice_nodes(n);
        assert_eq!(s.len(), n + 1);
        assert_eq!(s[0], 0.0);
        assert_eq!(*s.last().unwrap(), if n == 0 { 0.0 } else { 1.0 });
    }
}

/// `C/α` of `exact` at `l = 1e-6` against the closed-form `l → 0` limit: they differ by
/// `l·g'(0) = O(l·ρ)`, measured 2.0e-6 on `smooth`; bound 1e-5.
const CHROMA_LIMIT_TOL: f64 = 1e-5;

#[test]
fn chromaticity_limit_matches_thin_segments() {
    let tf = smooth();
    let mut r = Pcg64::seed_from_u64(9);
    let mut worst: f64 = 0.0;
    for _ in 0..500 {
        let (sf, sb) = (r.random::<f64>(), r.random::<f64>());
        let e = fits::exact::integrate(tf, sf, sb, 1e-6);
        let g0 = fits::tables::chromaticity_limit(tf, sf, sb);
        for (c, g) in [e.r, e.g, e.b].into_iter().zip(g0) {
            worst = worst.max((c / e.a - g).abs());
        }
    }
    eprintln!("C/alpha at l = 1e-6 vs the l -> 0 limit: max {worst:.2e}");
    assert!(worst <= CHROMA_LIMIT_TOL, "{worst:e}");
}

/// Zero extinction on `[0, 0.3]`, then a ramp: the `ρ̄ = 0` texels of the `α → 0` fallback.
/// (Not the spiky TF: building its 32² tables asks `exact` for segments that take minutes,
/// see [`invariant_methods`].)
fn zero_region() -> TransferFunction {
    TransferFunction::new(
        "zero-region",
        vec![(0.0, [0.0, 0.0, 1.0]), (1.0, [1.0, 0.5, 0.0])],
        vec![(0.0, 0.0), (0.3, 0.0), (1.0, 3.0)],
        &fits::tf::TfSource::Code,
    )
    .expect("valid TF")
}

#[test]
fn zero_extinction_is_transparent() {
    let tf = &zero_region();
    for &fit in Fit::ALL {
        let f = PolyFit::build(
            tf,
            3,
            &TableSpec {
                n_scalar: 32,
                ..spec(fit)
            },
        )
        .expect("builds");
        for &p in Precision::ALL {
            let m = PolyMethod::from_fit(&f, p, true);
            for &(sf, sb) in &[(0.05, 0.1), (0.2, 0.0), (0.15, 0.15)] {
                assert_eq!(
                    m.integrate(sf, sb, 0.7),
                    Rgba::ZERO,
                    "{fit} {p} ({sf}, {sb})"
                );
            }
        }
    }
}

#[test]
fn build_report_counts_slices() {
    for order in 0..=4 {
        for &fit in Fit::ALL {
            let r = fits_cache()[&(order, fit)].report();
            let want = match fit {
                Fit::Slice => order,
                Fit::Cheb => order + 1,
                Fit::Lsq => fits::tables::LSQ_NODES,
            };
            assert_eq!(r.slice_ls.len(), want, "poly{order}-{fit}");
            assert_eq!(r.slices.is_some(), want > 0);
            assert!(r.slice_ls.iter().all(|&l| l > 0.0 && l <= L_MAX));
            let m = method(order, fit, Precision::U12, true);
            assert!(m.build_report().total() >= r.total());
            assert_eq!(
                m.memory_bytes(),
                (order + 1) * N_TEST * N_TEST * 4 * 2 + fits::tables::EXP_TABLE_SIZE * 2
            );
        }
    }
}
