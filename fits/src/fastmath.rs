//! Branch-free f32 math that the compiler can vectorise across segments. The standard
//! library's `exp`/`exp_m1` are calls into libm, which stop the loop vectoriser; these are
//! plain arithmetic and bit casts. Written by hand because no maintained crate offers a
//! vectorisable, accuracy-documented `1 − exp(−x)` for f32.

/// `1 − exp(−x)` in f32 without a library call, for the f32 lookup paths (`stein`, `poly*`): Cody–Waite
/// reduction `−x = k·ln 2 + r`, `|r| ≤ ln 2 / 2`, the degree-7 Taylor polynomial of
/// `expm1(r)` (truncation below 6e-9), then `(1 − 2ᵏ) − 2ᵏ·expm1(r)`, which for `k = 0`
/// is `−expm1(−x)` itself and so keeps its relative accuracy as `x → 0`. Inlined and
/// branch-free; glibc's `expm1f` cost 40 % of the `poly2` lookup (perf, issue note).
/// Error against f64 measured 4.6e-8 absolute, 1.6e-7 relative for `x < 0.34`
/// (the `one_minus_exp_f32_accuracy` integration test and the unit test here);
/// `x ≤ 0` and NaN give 0, `x ≥ 87` gives 1 − e⁻⁸⁷ = 1 in f32.
#[inline(always)]
#[allow(clippy::manual_clamp)] // max/min map NaN to 0; clamp would keep it
pub fn one_minus_exp_f32(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // ln 2 split so that k·LN2_HI is exact for |k| < 2^9.
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    // 1.5·2^23: adding and subtracting rounds to the nearest integer (|v| < 2^22).
    const MAGIC: f32 = 12_582_912.0;
    let x = x.max(0.0).min(87.0);
    let km = -x * LOG2E + MAGIC; // k + 1.5·2²³: its low mantissa bits hold k + 2²²
    let k = km - MAGIC;
    let r = (-x - k * LN2_HI) - k * LN2_LO;
    // Estrin's scheme (shorter dependency chain than Horner, same terms).
    let r2 = r * r;
    let r4 = r2 * r2;
    let a = 1.0 + 0.5 * r;
    let b = 1.0 / 6.0 + (1.0 / 24.0) * r;
    let c = 1.0 / 120.0 + (1.0 / 720.0) * r;
    let p = r * ((a + r2 * b) + r4 * (c + (1.0 / 5040.0) * r2));
    // 2^k from the bits of km (k ∈ [−126, 0]): the same value as `(k as i32 + 127) << 23`
    // without a saturating float-to-int conversion, so the loop vectorises.
    let kb = (km.to_bits() & 0x007f_ffff).wrapping_sub(1 << 22);
    let s = f32::from_bits(kb.wrapping_add(127) << 23);
    (1.0 - s) - s * p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accuracy() {
        let mut worst_abs = 0.0f64;
        let mut worst_rel_small = 0.0f64;
        let mut x = 0.0f32;
        while x < 100.0 {
            let want = -(-(x as f64)).exp_m1();
            let got = one_minus_exp_f32(x) as f64;
            worst_abs = worst_abs.max((got - want).abs());
            if x < 0.25 && want > 0.0 {
                worst_rel_small = worst_rel_small.max(((got - want) / want).abs());
            }
            x = if x < 1e-3 {
                x + 1e-6
            } else {
                x * 1.0001 + 1e-5
            };
        }
        // One f32 ulp of 1 absolute, a few ulps relative (measured 6.0e-8 and 1.2e-7).
        assert!(worst_abs <= 1.2e-7, "abs {worst_abs:e}");
        assert!(worst_rel_small <= 3e-7, "rel {worst_rel_small:e}");
        assert_eq!(one_minus_exp_f32(f32::NAN), 0.0);
        assert_eq!(one_minus_exp_f32(-1.0), 0.0);
        assert_eq!(one_minus_exp_f32(f32::INFINITY), 1.0);
        assert_eq!(one_minus_exp_f32(0.0), 0.0);
    }
}
