//! `exact` against `shared/golden/` (mpmath, 30 digits).

use fits::SegmentMethod;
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
    let mut worst = (0.0_f64, 0usize);
    for (i, r) in rows.iter().enumerate() {
        let got = m.integrate(r.sf, r.sb, r.l).to_array();
        for (g, want) in got.iter().zip(r.rgba) {
            let e = (g - want).abs();
            if e > worst.0 {
                worst = (e, i);
            }
        }
    }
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
