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
