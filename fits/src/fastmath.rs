//! Branch-free f32 math that the compiler can vectorise across segments. The standard
//! library's `exp`/`exp_m1` are calls into libm, which stop the loop vectoriser; these are
//! plain arithmetic and bit casts. Written by hand because no maintained crate offers a
//! vectorisable, accuracy-documented `1 − exp(−x)` for f32.

/// `1 − exp(−x)` for `x ≥ 0` (negative and NaN inputs give 0; `+inf` gives 1), absolute
/// error ≤ 1.5e-7 (measured over [0, 100] against f64 in the `fastmath` unit test), and
/// relative error ≤ 4e-7 for `x < 0.25`, where it uses the series of `expm1` instead of
/// cancelling `1 − e^−x`.
#[inline(always)]
pub fn one_minus_exp_neg(x: f32) -> f32 {
    // Clamp: NaN → 0 (max ignores NaN), beyond 88 e^−x underflows f32.
    #[allow(clippy::manual_clamp)] // max/min map NaN to 0; clamp would keep the NaN
    let x = x.max(0.0).min(88.0);
    // Small x: −expm1(−x) = x − x²/2 + x³/6 − x⁴/24 + x⁵/120 − x⁶/720 (Horner).
    let small = x
        * (1.0
            - x * (0.5
                - x * (1.0 / 6.0 - x * (1.0 / 24.0 - x * (1.0 / 120.0 - x * (1.0 / 720.0))))));
    let large = 1.0 - exp_neg(x);
    if x < 0.25 { small } else { large }
}

/// `exp(−x)` for `x ∈ [0, 88]`: Cody–Waite range reduction `x = n·ln2 + r`, `|r| ≤ ln2/2`,
/// degree-7 Taylor polynomial for `e^−r`, scaled by `2^−n` through the exponent bits.
#[inline(always)]
pub fn exp_neg(x: f32) -> f32 {
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    #[allow(clippy::manual_clamp)] // max/min map NaN to 0; clamp would keep the NaN
    let x = x.max(0.0).min(88.0);
    let n = (x * std::f32::consts::LOG2_E + 0.5).floor();
    let r = -((x - n * LN2_HI) - n * LN2_LO); // e^−x = 2^−n · e^r, r ∈ [−ln2/2, ln2/2]
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    // 2^−n for n ∈ [0, 127]: exponent field 127 − n (n = 127 gives the smallest normal).
    let scale = f32::from_bits(((127 - n as i32).max(1) as u32) << 23);
    p * scale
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
            let got = one_minus_exp_neg(x) as f64;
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
        assert!(worst_abs <= 1.5e-7, "abs {worst_abs:e}");
        assert!(worst_rel_small <= 4e-7, "rel {worst_rel_small:e}");
        assert_eq!(one_minus_exp_neg(f32::NAN), 0.0);
        assert_eq!(one_minus_exp_neg(-1.0), 0.0);
        assert_eq!(one_minus_exp_neg(f32::INFINITY), 1.0);
        assert_eq!(one_minus_exp_neg(0.0), 0.0);
    }
}
