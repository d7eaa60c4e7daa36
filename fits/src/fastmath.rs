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

/// [`one_minus_exp_f32`]'s constants, eight lanes each, for [`one_minus_exp_lanes`]. Read
/// through a reference that the caller passes through [`crate::simd::opaque`] once per
/// vector, so that they are memory operands of the arithmetic: LLVM, seeing them as
/// constants, kept them in the constant pool and, short of registers, broadcast most of
/// them again on every vector of the compiler-vectorised loop (in `poly`'s stage 3 six
/// broadcasts and six register copies for 30 operations).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct ExpLanes([[f32; 8]; 13]);

impl ExpLanes {
    const ZERO: usize = 0;
    const X_MAX: usize = 1;
    const NEG_LOG2E: usize = 2;
    const MAGIC: usize = 3;
    const NEG_LN2_HI: usize = 4;
    const NEG_LN2_LO: usize = 5;
    const HALF: usize = 6;
    const ONE: usize = 7;
    const C6: usize = 8;
    const C24: usize = 9;
    const C120: usize = 10;
    const C720: usize = 11;
    const C5040: usize = 12;

    /// The constants of [`one_minus_exp_f32`], the same f32 values.
    pub const fn new() -> Self {
        ExpLanes([
            [0.0; 8],
            [87.0; 8],
            [-std::f32::consts::LOG2_E; 8],
            [12_582_912.0; 8],
            [-0.693_145_75; 8],
            [-1.428_606_8e-6; 8],
            [0.5; 8],
            [1.0; 8],
            [1.0 / 6.0; 8],
            [1.0 / 24.0; 8],
            [1.0 / 120.0; 8],
            [1.0 / 720.0; 8],
            [1.0 / 5040.0; 8],
        ])
    }
}

impl Default for ExpLanes {
    fn default() -> Self {
        Self::new()
    }
}

/// [`one_minus_exp_f32`] on eight lanes (AVX2): each lane the same operations in the same
/// order, so the same bits (`a − b·c` written `b·(−c) + a` where the compiler's
/// vectorisation of the scalar code has it so: negating a product's factor and adding the
/// negated value are exact; the exponent `(k + 127) << 23` from `km`'s bits as
/// `(km << 23) + (127 << 23)`, the same value modulo 2³², in which the mask and the `2²²`
/// vanish; test `one_minus_exp_lanes_equals_one_minus_exp_f32`). The constants are memory
/// operands from `c` (see [`ExpLanes`]).
///
/// # Safety
/// The CPU must support AVX2 and FMA (calls from outside an `avx2,fma` function are
/// `unsafe` for that).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub fn one_minus_exp_lanes(
    x: std::arch::x86_64::__m256,
    c: &ExpLanes,
) -> std::arch::x86_64::__m256 {
    use std::arch::x86_64::*;
    // SAFETY: each row of `c` is eight readable f32 (unaligned loads allowed); AVX by the
    // target feature.
    #[allow(unsafe_code)]
    let k = |i: usize| unsafe { _mm256_loadu_ps(c.0[i].as_ptr()) };
    // max/min with the bound second: NaN gives 0, as `f32::max` does.
    let x = _mm256_min_ps(_mm256_max_ps(x, k(ExpLanes::ZERO)), k(ExpLanes::X_MAX));
    let km = _mm256_add_ps(_mm256_mul_ps(x, k(ExpLanes::NEG_LOG2E)), k(ExpLanes::MAGIC));
    let kk = _mm256_sub_ps(km, k(ExpLanes::MAGIC));
    let r = _mm256_sub_ps(_mm256_mul_ps(kk, k(ExpLanes::NEG_LN2_HI)), x);
    let r = _mm256_add_ps(r, _mm256_mul_ps(kk, k(ExpLanes::NEG_LN2_LO)));
    let r2 = _mm256_mul_ps(r, r);
    let r4 = _mm256_mul_ps(r2, r2);
    let a = _mm256_add_ps(_mm256_mul_ps(r, k(ExpLanes::HALF)), k(ExpLanes::ONE));
    let b = _mm256_add_ps(_mm256_mul_ps(r, k(ExpLanes::C24)), k(ExpLanes::C6));
    let cc = _mm256_add_ps(_mm256_mul_ps(r, k(ExpLanes::C720)), k(ExpLanes::C120));
    let d = _mm256_add_ps(_mm256_mul_ps(r2, k(ExpLanes::C5040)), cc);
    let p = _mm256_mul_ps(
        r,
        _mm256_add_ps(_mm256_add_ps(a, _mm256_mul_ps(r2, b)), _mm256_mul_ps(r4, d)),
    );
    let one = k(ExpLanes::ONE);
    let s = _mm256_castsi256_ps(_mm256_add_epi32(
        _mm256_slli_epi32::<23>(_mm256_castps_si256(km)),
        _mm256_castps_si256(one),
    ));
    _mm256_sub_ps(_mm256_sub_ps(one, s), _mm256_mul_ps(s, p))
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

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn one_minus_exp_lanes_equals_one_minus_exp_f32() {
        if !crate::simd::avx2_fma() {
            return;
        }
        // Every lane against the scalar function, bit for bit: zeros of both signs, NaN,
        // negative, tiny, subnormal, near the reduction's steps, the clamp and beyond.
        let mut xs = vec![
            0.0f32,
            -0.0,
            f32::NAN,
            -f32::NAN,
            -1.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            1e-45,
            1e-38,
            1e-30,
            86.9,
            87.0,
            87.1,
            1e30,
            std::f32::consts::LN_2 / 2.0,
            std::f32::consts::LN_2,
        ];
        let mut x = 1e-7f32;
        while x < 120.0 {
            xs.push(x);
            xs.push(f32::from_bits(x.to_bits() + 1));
            x = x * 1.0007 + 1e-7;
        }
        while xs.len() % 8 != 0 {
            xs.push(0.5);
        }
        let c = ExpLanes::new();
        for v in xs.chunks_exact(8) {
            let mut got = [0f32; 8];
            // SAFETY: the CPU has AVX2 and FMA (checked above); `v` and `got` are eight f32.
            #[allow(unsafe_code)]
            unsafe {
                use std::arch::x86_64::*;
                let y = one_minus_exp_lanes(_mm256_loadu_ps(v.as_ptr()), &c);
                _mm256_storeu_ps(got.as_mut_ptr(), y);
            }
            for (x, g) in v.iter().zip(got) {
                assert_eq!(g.to_bits(), one_minus_exp_f32(*x).to_bits(), "x = {x:e}");
            }
        }
    }
}
