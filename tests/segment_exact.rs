//! `exact` against `shared/golden/` (mpmath, 30 digits).

use fits::exact::Exact;

/// Agreement of `exact` with the golden values, absolute per channel. The golden README
/// states its two independent evaluations agree to 1.2e-15; the quadrature tolerance is
/// 1e-14 relative per sub-piece, so 1e-13 absolute leaves a decade of headroom.
const EXACT_VS_GOLDEN_ABS: f64 = 1e-13;

#[test]
fn exact_matches_golden() {
    let Some((tf, rows)) = ptbench_tests::golden() else {
        return;
    };
    let m = Exact::new(&tf);
    let worst = ptbench_tests::worst_golden_error(&m, &rows);
    let r = rows[worst.1];
    eprintln!(
        "exact vs golden: worst abs error {:.3e} at row {} ({:?})",
        worst.0,
        worst.1 + 2,
        r
    );
    assert!(
        worst.0 <= EXACT_VS_GOLDEN_ABS,
        "worst {:.3e} > {EXACT_VS_GOLDEN_ABS:e}",
        worst.0
    );
}

/// Composition of split segments agrees with the whole to this (SPEC §1: exact up to the
/// quadrature tolerance and f64 rounding of the composition).
const EXACT_SPLIT_ABS: f64 = 1e-12;

/// A segment through a 200/unit spike with a deep tail once kept the adaptive quadrature
/// from converging (rounding in `τ(x) − τ0` at large depth, minutes per segment). It must
/// now be quick and still consistent under splitting.
#[test]
fn exact_converges_through_deep_spikes() {
    use fits::tf::{TfSource, TransferFunction};
    let tf = TransferFunction::new(
        "spike",
        vec![(0.0, [0.2, 0.3, 0.8]), (1.0, [0.9, 0.9, 0.9])],
        vec![
            (0.0, 0.0),
            (0.3, 0.0),
            (0.48, 0.5),
            (0.5, 200.0),
            (0.52, 0.5),
            (1.0, 3.0),
        ],
        &TfSource::Code,
    )
    .unwrap();
    for (sf, sb, l) in [
        (1.0 / 3.0, 1.0, 0.7938926261462365),
        (0.49, 0.51, 1e3),
        (0.0, 1.0, 50.0),
        (1.0, 0.0, 1e-9),
    ] {
        let whole = fits::exact::integrate(&tf, sf, sb, l);
        let sm = 0.5 * (sf + sb);
        let front = fits::exact::integrate(&tf, sf, sm, 0.5 * l);
        let back = fits::exact::integrate(&tf, sm, sb, 0.5 * l);
        let composed = front.over(back);
        assert!(
            whole.max_abs_diff(composed) <= EXACT_SPLIT_ABS,
            "({sf}, {sb}, {l}): {whole:?} vs {composed:?}"
        );
    }
}

/// `tf` with every extinction multiplied by `k` (colour unchanged).
fn scaled(tf: &fits::TransferFunction, k: f64) -> fits::TransferFunction {
    use fits::tf::{TfSource, TransferFunction};
    TransferFunction::new(
        format!("{}×{k:e}", tf.name),
        tf.color_points().to_vec(),
        tf.extinction_points()
            .iter()
            .map(|&(s, r)| (s, r * k))
            .collect(),
        &TfSource::Code,
    )
    .expect("a scaled valid TF is valid")
}

/// Agreement of `exact` and `analytic` (two independent evaluations: quadrature and closed
/// form) over the whole f64 range, absolute per channel: lengths 1e-300…1e3, extinctions
/// scaled by 1e-300…1e300 (optical depths to ~1e303), `Sb = Sf` and `Sb − Sf` down to
/// 1e-15, scalars outside the knots and near ±f64::MAX, lengths to f64::MAX. Measured
/// worst: 1.06e-14 (`opaque`, scalars near ±1e308, where both split from halved scalars;
/// 2.5e-15 without those rows) by `cargo test -p ptbench-tests
/// exact_agrees_with_analytic_over_the_f64_range -- --nocapture`; ×10.
const EXACT_VS_ANALYTIC_F64_RANGE_ABS: f64 = 1.1e-13;

/// Hard-corner segments: a deterministic grid over the f64 range.
fn hard_corner_segments() -> Vec<(f64, f64, f64)> {
    let mut v = Vec::new();
    let ls = [
        1e-300,
        1e-200,
        1e-100,
        1e-30,
        1e-8,
        1e-3,
        0.37,
        1.0,
        30.0,
        1e3,
        1e300,
        f64::MAX,
    ];
    let pairs = [
        (0.1, 0.9),
        (0.9, 0.1),
        (0.5, 0.5),
        (0.25, 0.25 + 1e-15),
        (0.7, 0.7 - 1e-9),
        (0.3, 0.3 + 1e-6),
        (0.0, 1.0),
        (-3.0, 4.0),
        (4.0, 0.5),
        (-2.0, -1.0),
        (1.5, 1.5),
        (-1e308, 1e308),
        (1e308, 1.7e308),
        (f64::MAX, -f64::MAX),
    ];
    for &l in &ls {
        for &(sf, sb) in &pairs {
            v.push((sf, sb, l));
        }
    }
    v
}

#[test]
fn exact_agrees_with_analytic_over_the_f64_range() {
    let mut worst = (0.0_f64, String::new());
    let mut n = 0;
    for name in fits::tf::builtin_names() {
        let base = fits::tf::builtin(name).unwrap();
        for k in [1e-300, 1e-150, 1e-20, 1.0, 1e20, 1e150, 1e300] {
            let tf = scaled(&base, k);
            let an = fits::analytic::Analytic::new(&tf);
            for (sf, sb, l) in hard_corner_segments() {
                let (e, conv) = fits::exact::integrate_checked(&tf, sf, sb, l);
                assert!(
                    conv.converged(),
                    "{name}×{k:e} ({sf}, {sb}, {l}): exact did not converge: {conv:?}"
                );
                let a = fits::SegmentMethod::integrate(&an, sf, sb, l);
                assert!(e.is_finite(), "{name}×{k:e} ({sf}, {sb}, {l}): {e:?}");
                let d = e.max_abs_diff(a);
                n += 1;
                if d > worst.0 || worst.1.is_empty() {
                    worst = (d, format!("{name}×{k:e} ({sf}, {sb}, {l}): {e:?} vs {a:?}"));
                }
            }
        }
    }
    eprintln!(
        "exact vs analytic over {n} hard-corner segments: worst {:.3e} at {}",
        worst.0, worst.1
    );
    assert!(
        worst.0 <= EXACT_VS_ANALYTIC_F64_RANGE_ABS,
        "worst {:.3e}: {}",
        worst.0,
        worst.1
    );
}

/// Limits with a closed form, independent of both integrators: an infinitely deep
/// segment shows its entry colour (when the entry's extinction is positive) at α = 1; a
/// vanishing one has `α = l·ρ` and `C = l·ρ·κ` at `Sb = Sf`. Bound: f64 rounding of a few
/// operations (measured ≤ 1.3e-15 relative), ×100.
const EXACT_LIMITS_REL: f64 = 1e-13;

#[test]
fn exact_reaches_the_closed_form_limits() {
    let tf = fits::tf::builtin("smooth").unwrap();
    for l in [1e200, 1e300, f64::MAX, f64::INFINITY] {
        for (sf, sb) in [
            (0.1, 0.9),
            (0.9, 0.1),
            (0.5, 0.5),
            (-1e308, 1e308),
            (1e308, -1e308),
        ] {
            let (e, conv) = fits::exact::integrate_checked(&tf, sf, sb, l);
            assert!(conv.converged(), "({sf}, {sb}, {l}): {conv:?}");
            let k = tf.color_at(sf);
            assert_eq!(e.a, 1.0, "({sf}, {sb}, {l}): α");
            for (ch, (got, want)) in [e.r, e.g, e.b].into_iter().zip(k).enumerate() {
                assert!(
                    (got - want).abs() <= EXACT_LIMITS_REL * want,
                    "({sf}, {sb}, {l}) channel {ch}: {got} vs the entry colour {want}"
                );
            }
        }
    }
    for l in [5e-324, 1e-310, 1e-300, 1e-200] {
        for s in [0.2, 0.5, 0.8, -4.0, 7.0] {
            let (e, conv) = fits::exact::integrate_checked(&tf, s, s, l);
            assert!(conv.converged(), "({s}, {s}, {l:e}): {conv:?}");
            let tau = l * tf.extinction_at(s);
            // Subnormal results are exact only to their spacing (5e-324).
            let tol = |v: f64| EXACT_LIMITS_REL * v.abs() + 1e-323;
            assert!(
                (e.a - tau).abs() <= tol(tau),
                "({s}, {l:e}): α {:e} vs {tau:e}",
                e.a
            );
            for (got, kc) in [e.r, e.g, e.b].into_iter().zip(tf.color_at(s)) {
                let want = tau * kc;
                assert!(
                    (got - want).abs() <= tol(want),
                    "({s}, {l:e}): {got:e} vs {want:e}"
                );
            }
        }
    }
}
