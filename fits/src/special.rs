//! The closed-form weights of one linear piece (SPEC §2, `analytic` and `partial`).
//!
//! On a piece of length `l` where the extinction is linear, from `ρf` at the front to `ρb`
//! at the back, write `p = ρf·l` and `q = ρb·l` (the front and back optical depths of
//! Moreland & Angel 2004) and `x = t/l ∈ [0, 1]`. Then
//!
//! ```text
//! τ(x) = p·x + a·x²,   a = (q − p)/2,   τ(1) = (p + q)/2,   ζ = exp(−τ(1))
//! Ψ    = ∫₀¹ exp(−τ(x)) dx
//! ```
//!
//! and, because `ρ e^{−τ} = −d(e^{−τ})/dt`, integrating `∫ κ ρ e^{−τ} dt` by parts with a
//! linear `κ` gives the piece's premultiplied colour
//!
//! ```text
//! C = κf·(1 − Ψ) + κb·(Ψ − ζ),    α = 1 − ζ,
//! ```
//!
//! which is SPEC §2's formula (checked numerically against `exact` in the tests). With
//! `s = √|a|`, completing the square gives
//!
//! ```text
//! a > 0:  Ψ = (√π / 2s) · (erfcx(p/2s) − ζ·erfcx(q/2s))
//! a < 0:  Ψ = (1 / s)   · (D(p/2s)     − ζ·D(q/2s))          (D: Dawson's integral)
//! a = 0:  Ψ = (1 − ζ) / τ
//! ```
//!
//! Every argument is ≥ 0, so neither form overflows. Both functions are the `errorfunctions`
//! crate's (a port of the MIT Faddeeva package, ~1e-15 relative) evaluated from its own
//! coefficients held as a table ([`erfcx`], [`dawson`]; bitwise equal to the crate, a test
//! checks): the crate's 100-arm `match` per call was, with its `floor` call, half of
//! `analytic`'s time in the profile.
//!
//! **Where the closed form cancels.** The two terms of either difference agree to about
//! `1 − τ` when the piece is optically thin, so the relative error of `1 − Ψ` and `Ψ − ζ`
//! grows like `ε/τ`. Below [`SERIES_DEPTH`] the weights come from a power series instead:
//! with `u = x − x²/2 ≥ 0`, `w = x²/2 ≥ 0`, `τ(x) = p·u + q·w`, so
//! `1 − Ψ = Σₙ (−1)ⁿ⁺¹/n! ∫ (p u + q w)ⁿ dx` is a sum of positive monomials in `p, q`
//! within each order (no cancellation) and alternates with ratio below `τ/(n+1)`. The
//! back weight is then `(1 − ζ) − (1 − Ψ)`, both of order `τ`, computed with `expm1`.
//! When the slope term is negligible (`|a| ≤` [`LINEAR_SLOPE_REL`]`·τ`, including
//! `Sb = Sf` exactly) the `a = 0` form is used, which is where the erfcx/Dawson form would
//! divide by zero.
//!
//! **Evaluation for the batch kernel.** [`piece_weights`] is a sequence of branch-free steps
//! that `analytic`'s batch runs as loops over many pieces: [`closed_setup`] (`a`, `h`, the
//! arguments), [`exp_neg`] (an inlined `e^{−x}`: libm calls must not appear in the AVX2
//! kernels), [`cheb_coord`] and [`cheb_eval`] (the Chebyshev tables of `erfcx` and `w_im`
//! merged into one, `CHEB`, so both slope signs read one table with per-lane rows),
//! [`closed_psi`] and [`closed_weights`]; the thin pieces take [`series_weights`]. Where the
//! tables do not cover an argument (continued fractions above 50 / 45, Dawson's Taylor
//! branch below 0.031, `x = 0`, NaN) or the slope is negligible, [`psi_closed`], the
//! general form with every special case, is used instead. On the pieces both cover, the
//! table steps and [`erfcx`] / [`dawson`] do the same operations, so the split changes no
//! bit (unit test `cheb_path_equals_erfcx_and_w_im`).

mod faddeeva;

/// Optical depth `τ = (p+q)/2` of a piece below which the weights come from the series.
/// At this depth the closed form's cancellation costs a factor ≈ 3/τ ≈ 50 over rounding
/// (≈ 1e-14 relative), and the series truncated after [`SERIES_ORDER`] terms is below
/// 1e-17 relative (first omitted term ≤ 3·τ^N/(N+1)!).
pub const SERIES_DEPTH: f64 = 1.0 / 16.0;

/// Terms of the thin-piece series (see [`SERIES_DEPTH`]).
pub const SERIES_ORDER: usize = 9;

/// Relative slope `|a|/τ` below which a piece is treated as constant extinction. The
/// neglected term changes `Ψ` by at most `2·|a|/τ` relative, here 2e-15.
pub const LINEAR_SLOPE_REL: f64 = 1e-15;

const SQRT_PI: f64 = 1.772_453_850_905_516_027_298_167_483_341_145_2;

/// Depth below which [`one_minus_exp_neg`] sums its Taylor series instead of calling `exp`:
/// at 1/4, `1 − e^{−x}` computed from `exp` loses only a factor `e^{−x}/(1 − e^{−x}) ≈ 3.5`
/// over rounding, and 13 Taylor terms truncate below 1e-17 relative.
pub const EXPM1_SERIES_DEPTH: f64 = 0.25;

/// Terms of the Taylor series of [`one_minus_exp_neg`].
const EXPM1_TERMS: usize = 13;

/// `1 − e^{−x}` for `x ≥ 0`, accurate relatively for tiny `x` (what `−expm1(−x)` gives, at
/// a fraction of glibc `expm1`'s cost, which profiling showed to be 30 % of `partial`): the
/// Taylor series in nested form below [`EXPM1_SERIES_DEPTH`], `1 − exp(−x)` above.
#[inline(always)]
pub fn one_minus_exp_neg(x: f64) -> f64 {
    if x < EXPM1_SERIES_DEPTH {
        taylor_one_minus_exp_neg(x)
    } else {
        1.0 - exp_neg(x)
    }
}

/// `(α, ζ) = (1 − e^{−τ}, e^{−τ})` with one transcendental: the series for thin depths
/// (where `ζ = 1 − α` is exact enough, `ζ > 0.77`), `exp` otherwise.
#[inline(always)]
pub fn alpha_and_transmittance(tau: f64) -> (f64, f64) {
    if tau < EXPM1_SERIES_DEPTH {
        let a = taylor_one_minus_exp_neg(tau);
        (a, 1.0 - a)
    } else {
        let z = exp_neg(tau);
        (1.0 - z, z)
    }
}

/// `x·(1 − x/2·(1 − x/3·(1 − …)))`, [`EXPM1_TERMS`] terms.
#[inline(always)]
pub(crate) fn taylor_one_minus_exp_neg(x: f64) -> f64 {
    let mut h = 1.0;
    for n in (2..=EXPM1_TERMS).rev() {
        h = 1.0 - x * INV_INT[n] * h;
    }
    x * h
}

/// `1/n` for `n ≤` [`EXPM1_TERMS`].
const INV_INT: [f64; EXPM1_TERMS + 1] = {
    let mut v = [0.0; EXPM1_TERMS + 1];
    let mut n = 1;
    while n <= EXPM1_TERMS {
        v[n] = 1.0 / n as f64;
        n += 1;
    }
    v
};

/// 1.5·2^52: adding it to an f64 of magnitude below 2^51 rounds to an integer held in the
/// low mantissa bits (the vectorisable replacement of a saturating float-to-int cast).
pub(crate) const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// `⌊x⌋` for `|x| < 2^51` without a saturating float-to-int conversion (which does not
/// vectorise): the nearest integer, less one where that rounded up. NaN stays NaN.
#[inline(always)]
pub(crate) fn floor_small(x: f64) -> f64 {
    let r = (x + ROUND_MAGIC) - ROUND_MAGIC;
    if r > x { r - 1.0 } else { r }
}

/// `e^{−x}` for `x ≥ 0` without a library call (inlined, branch-free, so that loops of it
/// vectorise and the AVX2 kernels never call into libm): Cody–Waite reduction
/// `−x = k·ln 2 + r`, `|r| ≤ ln 2 / 2`, the Taylor polynomial of `e^r` to degree 13
/// (truncation below 6e-18 relative; Estrin's scheme) with `1 + r` and the reduction's
/// rounding error summed exactly (Fast2Sum), then `2ᵏ` applied as two exact powers of two,
/// so results in the subnormal range round once. Measured within 0.69 ulp of `e^{−x}`
/// (200 000 points against mpmath; glibc's `exp`: 0.50) and within 1 ulp of `f64::exp`
/// (the unit test `exp_neg_matches_std`). NaN gives NaN; `x > 746` (where `e^{−x}` rounds
/// to 0) gives 0, `x = ∞` too.
#[inline(always)]
pub fn exp_neg(x: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    // ln 2 = LN2_HI + LN2_LO, LN2_HI with 32 significant bits so that k·LN2_HI is exact
    // (fdlibm's split).
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    const MAGIC: f64 = ROUND_MAGIC;
    // Not `min`, which would turn NaN into 746.
    let x = if x > 746.0 { 746.0 } else { x };
    let k = (-x * LOG2E + MAGIC) - MAGIC; // round(−x·log₂e) ∈ [−1077, 0]
    // r = −x − k·ln 2 as r + c: the first difference is exact (Sterbenz), `c` is the
    // rounding error of the second (Fast2Sum); dropping it cost 0.35 ulp.
    let rh = -x - k * LN2_HI;
    let rl = k * LN2_LO;
    let r = rh - rl;
    let c = (rh - r) - rl;
    // e^{r+c} = 1 + r + c + r·c + r²·P(r) to well below an ulp, P(r) = Σ_{n≥2} r^{n−2}/n!.
    // Estrin's scheme: a quarter of Horner's dependency chain, which bounded scalar callers.
    let f = &INV_FACT;
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let q0 = (f[2] + f[3] * r) + (f[4] + f[5] * r) * r2;
    let q1 = (f[6] + f[7] * r) + (f[8] + f[9] * r) * r2;
    let q2 = (f[10] + f[11] * r) + (f[12] + f[13] * r) * r2;
    let poly = (q0 + q1 * r4) + q2 * r8;
    let hi = 1.0 + r;
    let lo = (1.0 - hi) + r; // exact: the rounding error of 1 + r (|r| < 1)
    let e = hi + (lo + (c + r * (c + r * poly)));
    // 2^k = 2^k1·2^k2 with k1 = round(k/2), both ≥ −539 (normal); the biased exponent
    // k1 + 1023 lands in the low mantissa bits of MAGIC + k1 + 1023, shifted into place.
    let k1 = (0.5 * k + MAGIC) - MAGIC;
    let k2 = k - k1;
    let s1 = f64::from_bits((k1 + (MAGIC + 1023.0)).to_bits() << 52);
    let s2 = f64::from_bits((k2 + (MAGIC + 1023.0)).to_bits() << 52);
    e * s1 * s2
}

/// `1/n!` for `n ≤ 13`.
const INV_FACT: [f64; 14] = {
    let mut v = [1.0; 14];
    let mut f: u64 = 1;
    let mut n = 1;
    while n < 14 {
        f *= n as u64;
        v[n] = 1.0 / f as f64;
        n += 1;
    }
    v
};

/// The weights of one linear piece: `C = κf·front + κb·back`, `α = front + back`, and the
/// transmittance `ζ = 1 − α` (computed as `exp(−τ)` so it stays exact relatively when
/// deep).
/// `repr(C)`: three f64 in this order, no padding, so that a run of them is a run of f64
/// (`partial`'s AVX2 stage 2 stores four pieces' weights as three 256-bit vectors).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct PieceWeights {
    /// `1 − Ψ`: the weight of the front colour.
    pub front: f64,
    /// `Ψ − ζ`: the weight of the back colour.
    pub back: f64,
    /// `ζ = exp(−τ)`, the piece's transmittance.
    pub transmittance: f64,
}

/// `Ψ(p, q) = ∫₀¹ exp(−p x − (q−p) x²/2) dx` for front and back optical depths `p, q ≥ 0`
/// (closed form or series as in the module documentation). `Ψ ∈ [ζ, 1]`; `Ψ → 0` as
/// either depth → ∞.
pub fn psi(p: f64, q: f64) -> f64 {
    let tau = 0.5 * (p + q);
    if tau < SERIES_DEPTH {
        1.0 - series_front(p, q)
    } else {
        psi_closed(p, q, tau, exp_neg(tau))
    }
}

/// The weights of a linear piece with front and back optical depths `p = ρf·l`,
/// `q = ρb·l` (both ≥ 0 and finite).
///
/// The sequence of the batch kernel's stages for one piece (`crate::analytic`): the series
/// below [`SERIES_DEPTH`]; otherwise the closed form through [`closed_setup`],
/// [`cheb_coord`], [`cheb_eval`] and [`closed_psi`] where those cover the piece
/// ([`ClosedSetup::fast`]), else [`psi_closed`] (constant slope, continued fractions,
/// Dawson's Taylor branch, NaN), which gives the same value wherever both apply.
#[inline(always)]
pub fn piece_weights(p: f64, q: f64) -> PieceWeights {
    let tau = 0.5 * (p + q);
    if tau < SERIES_DEPTH {
        series_weights(p, q, tau)
    } else {
        let zeta = exp_neg(tau);
        let c = closed_setup(p, q, tau);
        let (rp, tp, okp) = cheb_coord(c.xp, c.neg);
        let (rq, tq, okq) = cheb_coord(c.xq, c.neg);
        let psi = if c.fast && okp && okq {
            closed_psi(c.gh, c.m, zeta, cheb_eval(rp, tp), cheb_eval(rq, tq))
        } else {
            psi_closed(p, q, tau, zeta)
        };
        closed_weights(psi, zeta)
    }
}

/// The thin-piece weights (`τ = (p+q)/2 <` [`SERIES_DEPTH`]): front weight from the
/// series, clamped to `[0, α]`, `α` from the Taylor series of `1 − e^{−τ}`.
#[inline(always)]
pub fn series_weights(p: f64, q: f64, tau: f64) -> PieceWeights {
    let alpha = taylor_one_minus_exp_neg(tau);
    let front = clamp_keep_nan(series_front(p, q), 0.0, alpha);
    PieceWeights {
        front,
        back: alpha - front,
        transmittance: 1.0 - alpha,
    }
}

/// The weights from `Ψ` and `ζ = e^{−τ}` for a piece that is not thin: `Ψ` clamped to
/// `[ζ, 1]`, where it lies.
#[inline(always)]
pub fn closed_weights(psi: f64, zeta: f64) -> PieceWeights {
    let psi = clamp_keep_nan(psi, zeta, 1.0);
    PieceWeights {
        front: 1.0 - psi,
        back: psi - zeta,
        transmittance: zeta,
    }
}

/// `x` clamped to `[lo, hi]` as [`f64::clamp`] does, but without its panic when a bound is
/// NaN (a NaN `x` stays NaN; a NaN bound is ignored). Infinite or NaN depths (`l = ∞`
/// through a region of `ρ = 0`) panicked in `clamp` before.
#[inline(always)]
fn clamp_keep_nan(x: f64, lo: f64, hi: f64) -> f64 {
    let x = if x < lo { lo } else { x };
    if x > hi { hi } else { x }
}

/// What the closed form of a piece needs before its two special-function values, computed
/// branch-free (see [`closed_setup`]).
#[derive(Clone, Copy, Debug)]
pub struct ClosedSetup {
    /// The slope is negative: Dawson's integral (else `erfcx`).
    pub neg: bool,
    /// `g·h`: `√π·h` (erfcx) or `2·h` (Dawson), `h = 1/(2√|a|)`.
    pub gh: f64,
    /// `1` (erfcx) or `√π/2` (Dawson `= (√π/2)·w_im`).
    pub m: f64,
    /// The front argument `p·h`.
    pub xp: f64,
    /// The back argument `q·h`.
    pub xq: f64,
    /// The slope is not negligible (`|a| >` [`LINEAR_SLOPE_REL`]`·τ`; false for NaN), so
    /// the erfcx/Dawson form applies (if [`cheb_coord`] also covers both arguments).
    pub fast: bool,
}

/// The set-up of the closed form of `Ψ` (module documentation) for depths `p, q` with
/// `τ = (p+q)/2`: `a = (q−p)/2`, `h = 1/(2√|a|)`, the arguments `p·h`, `q·h`.
#[inline(always)]
pub fn closed_setup(p: f64, q: f64, tau: f64) -> ClosedSetup {
    const SPI2: f64 = 0.5 * SQRT_PI;
    let a = 0.5 * (q - p);
    let neg = a < 0.0;
    let sa = a.abs();
    let h = 0.5 / sa.sqrt();
    // As `psi_closed`: `√π·h·(…)` and `2·h·(…)`, with the Dawson scale `√π/2` on each value.
    let (g, m) = if neg { (2.0, SPI2) } else { (SQRT_PI, 1.0) };
    ClosedSetup {
        neg,
        gh: g * h,
        m,
        xp: p * h,
        xq: q * h,
        fast: sa > LINEAR_SLOPE_REL * tau,
    }
}

/// Row of `CHEB` and Chebyshev variable `t ∈ [−1, 1]` of `erfcx(x)` (`neg` false) or
/// `w_im(x)` (`neg` true), and whether that table covers `x` (`erfcx`: `0 < x ≤ 50`;
/// `w_im`: `0.0309 < x ≤ 45`; false for NaN). Branch-free (the row is clamped into the
/// table when not covered), so a loop of it vectorises.
#[inline(always)]
#[allow(clippy::manual_clamp)] // max/min map NaN to 0; clamp would keep it
pub fn cheb_coord(x: f64, neg: bool) -> (u32, f64, bool) {
    // erfcx: y100 = 400/(4+x) on 100 rows; w_im: y100 = 100/(1+x) on 97 rows, from 100.
    let (num, den, lim, rows, base) = if neg {
        (100.0, 1.0, 45.0, 97.0, 100)
    } else {
        (400.0, 4.0, 50.0, 100.0, 0)
    };
    let y100 = num / (den + x);
    let ok = x <= lim && y100 < rows;
    let y = y100.max(0.0).min(99.0);
    let fl = floor_small(y);
    let i = (fl + ROUND_MAGIC).to_bits() as u32; // the low mantissa bits hold ⌊y⌋
    let t = 2.0 * y100 - (2.0 * fl + 1.0); // (2i + 1) exactly
    (i + base, t, ok)
}

/// `c0 + (c1 + (c2 + …)·t)·t` of row `row` of `CHEB`: `erfcx` or `w_im` as the crate
/// evaluates them (its rows are padded with zeros at the top, which changes no rounding).
#[inline(always)]
pub fn cheb_eval(row: u32, t: f64) -> f64 {
    let c = &CHEB[row as usize & (CHEB_ROWS - 1)];
    c[0] + (c[1]
        + (c[2] + (c[3] + (c[4] + (c[5] + (c[6] + (c[7] + c[8] * t) * t) * t) * t) * t) * t) * t)
        * t
}

/// `Ψ` from the set-up's `gh` and `m` and the two function values (`erfcx` or `w_im` of
/// `p·h` and `q·h`): the operations of [`psi_closed`]'s two branches, hence its bits.
#[inline(always)]
pub fn closed_psi(gh: f64, m: f64, zeta: f64, fp: f64, fq: f64) -> f64 {
    gh * (m * fp - zeta * (m * fq))
}

/// Rows of `CHEB` (a power of two, so a masked row needs no bounds check).
const CHEB_ROWS: usize = 256;

/// The `erfcx` rows (0–99) and the `w_im` rows (100–196) of [`faddeeva`] in one table of
/// nine coefficients per row (`erfcx`'s seven padded with zeros), so that a piece of
/// either slope sign reads the same table.
static CHEB: [[f64; 9]; CHEB_ROWS] = {
    let mut t = [[0.0; 9]; CHEB_ROWS];
    let mut i = 0;
    while i < 100 {
        let mut j = 0;
        while j < 7 {
            t[i][j] = faddeeva::ERFCX[i][j];
            j += 1;
        }
        i += 1;
    }
    let mut i = 0;
    while i < 97 {
        t[100 + i] = faddeeva::W_IM[i];
        i += 1;
    }
    t
};

/// The closed form of `Ψ` (module documentation) with every special case (constant slope,
/// the functions' continued fractions and Taylor branch), for `τ` not small;
/// `zeta = exp(−τ)`.
#[inline(always)]
pub fn psi_closed(p: f64, q: f64, tau: f64, zeta: f64) -> f64 {
    let a = 0.5 * (q - p);
    if a.abs() <= LINEAR_SLOPE_REL * tau {
        return one_minus_exp_neg(tau) / tau;
    }
    if a > 0.0 {
        let h = 0.5 / a.sqrt();
        SQRT_PI * h * (erfcx(p * h) - zeta * erfcx(q * h))
    } else {
        let h = 0.5 / (-a).sqrt();
        2.0 * h * (dawson(p * h) - zeta * dawson(q * h))
    }
}

/// `erfcx(x) = e^{x²} erfc(x)` for `x ≥ 0` (NaN for NaN): the `errorfunctions` crate's
/// algorithm and coefficients (continued fraction above 50, Chebyshev in `y = 4/(4+x)` on 100
/// sub-intervals below), evaluated from a table.
#[inline(always)]
#[allow(clippy::excessive_precision)] // the crate's literals, verbatim
pub fn erfcx(x: f64) -> f64 {
    const ISPI: f64 = 0.564_189_583_547_756_286_948_079_451_56; // 1/√π
    if x > 50.0 {
        if x > 5.0e7 {
            return ISPI / x;
        }
        let x2 = x * x;
        return ISPI * (x2 * (x2 + 4.5) + 2.0) / (x * (x2 * (x2 + 5.0) + 3.75));
    }
    let y100 = 400.0 / (4.0 + x);
    // y100 ∈ (7.4, 100]; truncation is floor for non-negative values.
    let i = y100 as usize;
    if i >= 100 {
        return if x.is_nan() { f64::NAN } else { 1.0 };
    }
    let t = 2.0 * y100 - (2 * i + 1) as f64;
    let c = &faddeeva::ERFCX[i];
    c[0] + (c[1] + (c[2] + (c[3] + (c[4] + (c[5] + c[6] * t) * t) * t) * t) * t) * t
}

/// Dawson's integral `D(x) = e^{−x²} ∫₀ˣ e^{t²} dt` for `x ≥ 0`: `(√π/2)·w_im(x)` with the
/// `errorfunctions` crate's algorithm and coefficients (continued fraction above 45,
/// Chebyshev in `y = 1/(1+x)` on 97 sub-intervals, Taylor series below x ≈ 0.031), evaluated
/// from a table.
#[inline(always)]
pub fn dawson(x: f64) -> f64 {
    const SPI2: f64 = 0.886_226_925_452_758_013_649_083_741_670_572_6; // √π/2
    SPI2 * w_im(x)
}

#[inline(always)]
#[allow(clippy::excessive_precision, clippy::approx_constant)] // the crate's literals, verbatim
fn w_im(x: f64) -> f64 {
    const ISPI: f64 = 0.564_189_583_547_756_286_948_079_451_56;
    if x > 45.0 {
        if x > 5e7 {
            return ISPI / x;
        }
        let x2 = x * x;
        return ISPI * (x2 * (x2 - 4.5) + 2.0) / (x * (x2 * (x2 - 5.0) + 3.75));
    }
    let y100 = 100.0 / (1.0 + x);
    let i = y100 as usize;
    if i >= 97 {
        if x.is_nan() {
            return f64::NAN;
        }
        let x2 = x * x;
        return x
            * (1.128_379_167_095_512_573_9
                - x2 * (0.752_252_778_063_675_049_25
                    - x2 * (0.300_901_111_225_470_019_70
                        - x2 * (0.085_971_746_064_420_005_629
                            - x2 * 0.016_931_216_931_216_931_217))));
    }
    let t = 2.0 * y100 - (2 * i + 1) as f64;
    let c = &faddeeva::W_IM[i];
    c[0] + (c[1]
        + (c[2] + (c[3] + (c[4] + (c[5] + (c[6] + (c[7] + c[8] * t) * t) * t) * t) * t) * t) * t)
        * t
}

/// `1 − Ψ` by the series of the module documentation (for `τ <` [`SERIES_DEPTH`]): for
/// each power `q^k` Horner in `p` over its `N − k + 1` non-zero coefficients, then Horner in
/// `q`. (Horner over the zero-padded square of coefficients gives the same bits: the
/// padding only ever adds `0·p + 0`; the unit test `triangular_series_equals_padded`.)
/// Fixed trip counts, so the loops unroll, and a loop of it over pieces vectorises.
///
/// Written out power by power ([`series_row`] per power of `q`, each a loop of constant
/// trip count that unrolls): as nested loops, LLVM kept them rolled, so the loop over
/// pieces around it did not vectorise, and the series was 40 % of `analytic`'s
/// instructions on the spiky TF (callgrind). The same operations in the same order.
#[inline(always)]
fn series_front(p: f64, q: f64) -> f64 {
    const _: () = assert!(SERIES_ORDER == 9, "series_front is written out for order 9");
    let mut r = 0.0;
    r = r * q + series_row::<9>(p);
    r = r * q + series_row::<8>(p);
    r = r * q + series_row::<7>(p);
    r = r * q + series_row::<6>(p);
    r = r * q + series_row::<5>(p);
    r = r * q + series_row::<4>(p);
    r = r * q + series_row::<3>(p);
    r = r * q + series_row::<2>(p);
    r = r * q + series_row::<1>(p);
    r * q + series_row::<0>(p)
}

/// Horner in `p` over the non-zero coefficients of `q^K` in [`series_front`].
#[inline(always)]
fn series_row<const K: usize>(p: f64) -> f64 {
    const N: usize = SERIES_ORDER;
    let c = &SERIES_PQ[K];
    let mut acc = c[N - K];
    let mut j = N - K;
    while j > 0 {
        j -= 1;
        acc = acc * p + c[j];
    }
    acc
}

/// The constants of [`series_lanes`], each in four lanes, read from memory at run time (as
/// `partial`'s `LaneConsts`): as compile-time constants LLVM broadcast each of the 67 into a
/// register inside the vectorised loop of [`series_weights`] (`vbroadcastsd` from the
/// constant pool, one a constant a vector); read from here, each is a memory operand.
#[repr(C, align(32))]
pub(crate) struct SeriesLanes {
    /// `SERIES_PQ[k][j]` in four lanes.
    pq: [[[f64; 4]; SERIES_ORDER + 1]; SERIES_ORDER + 1],
    /// `1/n` for `n` in `2..=EXPM1_TERMS`, at `n − 2`.
    inv_int: [[f64; 4]; EXPM1_TERMS - 1],
    one: [f64; 4],
}

impl SeriesLanes {
    pub(crate) fn new() -> Self {
        let mut pq = [[[0.0; 4]; SERIES_ORDER + 1]; SERIES_ORDER + 1];
        for (row, c) in pq.iter_mut().zip(&SERIES_PQ) {
            for (lanes, &c) in row.iter_mut().zip(c) {
                *lanes = [c; 4];
            }
        }
        let mut inv_int = [[0.0; 4]; EXPM1_TERMS - 1];
        for (n, lanes) in (2..=EXPM1_TERMS).zip(&mut inv_int) {
            *lanes = [INV_INT[n]; 4];
        }
        SeriesLanes {
            pq,
            inv_int,
            one: [1.0; 4],
        }
    }
}

/// [`series_weights`] for the pieces `0..n4` of `p`, `q`, `tau` (`n4` a multiple of 4, at
/// most every slice's length), four a register: the weights' `front`, `back` and
/// `transmittance` into `front`, `back`, `trans`. Each lane [`taylor_one_minus_exp_neg`]'s,
/// [`series_front`]'s and the clamp's operations in their order (no fused multiply-add; the
/// clamp as `vmaxpd`/`vminpd` with the operands in the order that gives
/// [`clamp_keep_nan`]'s result for `−0` and NaN), so the same bits (test
/// `series_lanes_equal_series_weights`); the constants are [`SeriesLanes`]' memory operands.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
#[allow(clippy::too_many_arguments)]
pub(crate) fn series_lanes(
    c: &SeriesLanes,
    n4: usize,
    p: &[f64],
    q: &[f64],
    tau: &[f64],
    front: &mut [f64],
    back: &mut [f64],
    trans: &mut [f64],
) {
    use std::arch::x86_64::*;
    let n4 = n4
        .min(p.len())
        .min(q.len())
        .min(tau.len())
        .min(front.len())
        .min(back.len())
        .min(trans.len());
    // SAFETY (`ld`, `st`): this function is compiled for `avx2,fma` and runs only where
    // its caller checked the CPU has them, which covers `load4`/`store4`'s AVX contract.
    #[allow(unsafe_code)]
    let ld = |v: &[f64]| unsafe { crate::simd::load4(v.try_into().expect("4 lanes")) };
    // SAFETY: as for `ld`.
    #[allow(unsafe_code)]
    let st = |v: &mut [f64], x| unsafe { crate::simd::store4(v, x) };
    let (add, sub, mul) = (_mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd);
    const N: usize = SERIES_ORDER;
    let mut k = 0;
    while k + 4 <= n4 {
        // Opaque per vector: else LLVM loaded every constant before the loop and spilled
        // them to the stack (128 moves a call, for a loop of ~8 vectors in the f64 batch).
        let c = std::hint::black_box(c);
        let (pv, qv, x) = (ld(&p[k..k + 4]), ld(&q[k..k + 4]), ld(&tau[k..k + 4]));
        let one = ld(&c.one);
        // `taylor_one_minus_exp_neg`: `h = 1 − x·(1/n)·h` from `n = 13` down to 2 (the
        // first `·h` is by 1, exact), then `x·h`.
        let mut h = sub(one, mul(x, ld(&c.inv_int[EXPM1_TERMS - 2])));
        for m in (0..EXPM1_TERMS - 2).rev() {
            h = sub(one, mul(mul(x, ld(&c.inv_int[m])), h));
        }
        let alpha = mul(x, h);
        // `series_front`: `r = r·q + row_K(p)` from `K = N` down to 0, `r` from 0; each row
        // Horner in `p` from `SERIES_PQ[K][N − K]` down.
        // Written out row by row (as `series_front`): as a loop over rows, LLVM kept it
        // rolled.
        macro_rules! row {
            ($k:literal) => {{
                let row = &c.pq[$k];
                let mut acc = ld(&row[N - $k]);
                let mut j = N - $k;
                while j > 0 {
                    j -= 1;
                    acc = add(mul(acc, pv), ld(&row[j]));
                }
                acc
            }};
        }
        const _: () = assert!(SERIES_ORDER == 9, "series_lanes is written out for order 9");
        let mut r = _mm256_setzero_pd();
        r = add(mul(r, qv), row!(9));
        r = add(mul(r, qv), row!(8));
        r = add(mul(r, qv), row!(7));
        r = add(mul(r, qv), row!(6));
        r = add(mul(r, qv), row!(5));
        r = add(mul(r, qv), row!(4));
        r = add(mul(r, qv), row!(3));
        r = add(mul(r, qv), row!(2));
        r = add(mul(r, qv), row!(1));
        r = add(mul(r, qv), row!(0));
        // `clamp_keep_nan(r, 0, α)`: `vmaxpd(lo, x)` is `x < lo ? lo : x`, `vminpd(hi, x)`
        // `x > hi ? hi : x` (the second operand where unordered or equal).
        let f = _mm256_min_pd(alpha, _mm256_max_pd(_mm256_setzero_pd(), r));
        st(&mut front[k..k + 4], f);
        st(&mut back[k..k + 4], sub(alpha, f));
        st(&mut trans[k..k + 4], sub(one, alpha));
        k += 4;
    }
}

/// `SERIES_PQ[k][j]`: the coefficient of `p^j·q^k` in the series for `1 − Ψ`
/// (`SERIES_W[j+k][k]`, zero outside `1 ≤ j + k ≤ N`).
const SERIES_PQ: [[f64; SERIES_ORDER + 1]; SERIES_ORDER + 1] = {
    let mut c = [[0.0; SERIES_ORDER + 1]; SERIES_ORDER + 1];
    let mut k = 0;
    while k <= SERIES_ORDER {
        let mut j = 0;
        while j + k <= SERIES_ORDER {
            c[k][j] = SERIES_W[j + k][k];
            j += 1;
        }
        k += 1;
    }
    c
};

/// `W[n][k]`: the coefficient of `p^(n−k)·q^k` in the series for `1 − Ψ`:
/// `(−1)^(n+1)/n! · C(n,k) · ∫₀¹ (x − x²/2)^(n−k) (x²/2)^k dx`, computed exactly in
/// integers at compile time and rounded once.
const SERIES_W: [[f64; SERIES_ORDER + 1]; SERIES_ORDER + 1] = series_coefficients();

// D below must be divisible by every denominator 1/(j + 2k + i + 1) ≤ 1/(2N + 1).
const _: () = assert!(2 * SERIES_ORDER < 19);

const fn binom(n: usize, k: usize) -> i64 {
    let mut r: i64 = 1;
    let mut i = 0;
    while i < k {
        r = r * (n - i) as i64 / (i + 1) as i64;
        i += 1;
    }
    r
}

const fn series_coefficients() -> [[f64; SERIES_ORDER + 1]; SERIES_ORDER + 1] {
    const N: usize = SERIES_ORDER;
    // Common denominator of 1/(j + 2k + i + 1) ≤ 1/(2N + 1): lcm(1, …, 19).
    const D: i64 = 232_792_560;
    let mut w = [[0.0; N + 1]; N + 1];
    let mut fact: i64 = 1;
    let mut n = 1;
    while n <= N {
        fact *= n as i64;
        let mut k = 0;
        while k <= n {
            let j = n - k;
            // ∫ (x − x²/2)^j (x²/2)^k dx = 2^(−n) ∫ x^(j+2k) (2 − x)^j dx
            //   = 2^(−n) Σ_i C(j,i) 2^(j−i) (−1)^i / (j + 2k + i + 1).
            let mut num: i64 = 0;
            let mut i = 0;
            while i <= j {
                let t = binom(j, i) * (1i64 << (j - i)) * (D / (j + 2 * k + i + 1) as i64);
                if i % 2 == 0 {
                    num += t;
                } else {
                    num -= t;
                }
                i += 1;
            }
            let sign = if n % 2 == 1 { 1.0 } else { -1.0 };
            // binom·num < 2^53, so the numerator is exact; the denominator rounds once.
            w[n][k] =
                sign * (binom(n, k) * num) as f64 / (D as f64 * (1i64 << n) as f64 * fact as f64);
            k += 1;
        }
        n += 1;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`series_lanes`] gives [`series_weights`]' bits over thin pieces: zero, subnormal
    /// and tiny depths, equal and unequal ends, up to just below [`SERIES_DEPTH`].
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn series_lanes_equal_series_weights() {
        if !crate::simd::avx2_fma() {
            return;
        }
        let below = f64::from_bits(SERIES_DEPTH.to_bits() - 1);
        let mut pq = vec![(0.0, 0.0), (5e-324, 0.0), (0.0, 1e-300), (1e-9, 2e-9)];
        pq.extend([
            (0.0, 2.0 * below),
            (2.0 * below, 0.0),
            (below, below),
            (0.1, 0.0),
        ]);
        let mut state: u64 = 0x2545_F491_4F6C_DD1D;
        let mut rnd = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..4000 {
            let scale = 10f64.powf(-12.0 * rnd());
            let (p, q) = (0.125 * scale * rnd(), 0.125 * scale * rnd());
            pq.push((p, q));
        }
        pq.retain(|&(p, q)| 0.5 * (p + q) < SERIES_DEPTH);
        let n4 = pq.len().next_multiple_of(4);
        let mut p: Vec<f64> = pq.iter().map(|v| v.0).collect();
        let mut q: Vec<f64> = pq.iter().map(|v| v.1).collect();
        p.resize(n4, 0.0);
        q.resize(n4, 0.0);
        let tau: Vec<f64> = p.iter().zip(&q).map(|(p, q)| 0.5 * (p + q)).collect();
        let (mut f, mut b, mut t) = (vec![0.0; n4], vec![0.0; n4], vec![0.0; n4]);
        let c = SeriesLanes::new();
        // SAFETY: the CPU has AVX2 and FMA (checked above).
        #[allow(unsafe_code)]
        unsafe {
            series_lanes(&c, n4, &p, &q, &tau, &mut f, &mut b, &mut t)
        };
        for i in 0..pq.len() {
            let w = series_weights(p[i], q[i], tau[i]);
            let got = [f[i], b[i], t[i]].map(f64::to_bits);
            let want = [w.front, w.back, w.transmittance].map(f64::to_bits);
            assert_eq!(got, want, "p = {}, q = {}", p[i], q[i]);
        }
    }

    /// Ψ by composite Simpson on 20001 points (smooth, moderate cases only).
    fn psi_simpson(p: f64, q: f64) -> f64 {
        let n = 20_000;
        let a = 0.5 * (q - p);
        let f = |x: f64| (-(p * x + a * x * x)).exp();
        let h = 1.0 / n as f64;
        let mut s = f(0.0) + f(1.0);
        for i in 1..n {
            s += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    }

    /// Distance of `got` from `want` in units of `want`'s last place (subnormal spacing
    /// below the normal range).
    fn ulps(got: f64, want: f64) -> f64 {
        let w = want.abs();
        (got - want).abs() / (f64::from_bits(w.to_bits() + 1) - w)
    }

    #[test]
    fn exp_neg_matches_std() {
        let mut xs = vec![0.0, 745.0, 745.1, 745.13, 708.0, 708.4, 709.0, 746.0];
        let mut x = 1e-300_f64;
        while x < 1.0 {
            xs.push(x);
            x *= 1.01;
        }
        for i in 0..2_000_000 {
            xs.push(i as f64 * 3.73e-4); // [0, 746], every reduction interval many times
        }
        let mut worst = (0.0, 0.0);
        for x in xs {
            let u = ulps(exp_neg(x), (-x).exp());
            if u > worst.0 {
                worst = (u, x);
            }
        }
        eprintln!(
            "exp_neg vs f64::exp: worst {:.3} ulp at x = {}",
            worst.0, worst.1
        );
        // glibc's exp is within 0.51 ulp of e^{−x} and exp_neg within 0.69 (both measured
        // against mpmath, see its documentation): two floats less than 1.2 ulp apart differ
        // by one unit at most. (Measured here: 1.0.)
        assert!(worst.0 <= 1.0, "{worst:?}");
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(746.5), 0.0);
        assert_eq!(exp_neg(f64::INFINITY), 0.0);
        assert!(exp_neg(f64::NAN).is_nan());
    }

    #[test]
    fn one_minus_exp_neg_matches_expm1() {
        let mut x = 1e-300_f64;
        while x < 50.0 {
            let want = -(-x).exp_m1();
            let got = one_minus_exp_neg(x);
            assert!((got - want).abs() <= 4e-16 * want, "x={x}: {got} vs {want}");
            let (a, z) = alpha_and_transmittance(x);
            assert_eq!(a, got);
            assert!(
                (z - (-x).exp()).abs() <= 2e-16 * (-x).exp().max(0.7),
                "x={x}"
            );
            x *= 1.0137;
        }
    }

    /// The table evaluation reproduces the `errorfunctions` crate bit for bit.
    #[test]
    fn erfcx_and_dawson_equal_the_crate() {
        use errorfunctions::RealErrorFunctions;
        let mut x = 1e-20_f64;
        let mut xs = vec![0.0, 50.0, 45.0, 5e7, 1e300, f64::INFINITY];
        while x < 1e9 {
            xs.push(x);
            x *= 1.0007;
        }
        for i in 0..=20_000 {
            xs.push(i as f64 * 0.0025);
        }
        for x in xs {
            assert_eq!(erfcx(x).to_bits(), x.erfcx().to_bits(), "erfcx({x})");
            assert_eq!(dawson(x).to_bits(), x.dawson().to_bits(), "dawson({x})");
        }
        assert!(erfcx(f64::NAN).is_nan() && dawson(f64::NAN).is_nan());
    }

    /// The branch-free table path reproduces `erfcx` and `w_im` bit for bit wherever it
    /// says it covers the argument, and covers exactly their Chebyshev ranges.
    #[test]
    fn cheb_path_equals_erfcx_and_w_im() {
        let mut xs = vec![
            0.0,
            50.0,
            45.0,
            1.0,
            3.0,
            0.5,
            99.0,
            f64::NAN,
            f64::INFINITY,
        ];
        let mut x = 1e-20_f64;
        while x < 1e3 {
            xs.push(x);
            x *= 1.0007;
        }
        for i in 0..=40_000 {
            xs.push(i as f64 * 0.00125);
        }
        // Exact bin edges of both tables, and their neighbours.
        for i in 1..=100 {
            for (num, den) in [(400.0, 4.0), (100.0, 1.0)] {
                let e: f64 = num / i as f64 - den;
                xs.extend([e, e.next_up(), e.next_down()]);
            }
        }
        for x in xs {
            let (row, t, ok) = cheb_coord(x, false);
            let covered = x > 0.0 && x <= 50.0 && 400.0 / (4.0 + x) < 100.0;
            assert_eq!(ok, covered, "erfcx coverage at {x}");
            if ok {
                assert_eq!(
                    cheb_eval(row, t).to_bits(),
                    erfcx(x).to_bits(),
                    "erfcx({x})"
                );
            }
            let (row, t, ok) = cheb_coord(x, true);
            let covered = x <= 45.0 && 100.0 / (1.0 + x) < 97.0;
            assert_eq!(ok, covered, "w_im coverage at {x}");
            if ok {
                assert_eq!(cheb_eval(row, t).to_bits(), w_im(x).to_bits(), "w_im({x})");
            }
        }
    }

    #[test]
    fn triangular_series_equals_padded() {
        // The former evaluation: Horner in p over the zero-padded square, every row at once.
        fn padded(p: f64, q: f64) -> f64 {
            const N: usize = SERIES_ORDER;
            let mut acc = [0.0; N + 1];
            for j in (0..=N).rev() {
                for k in 0..=N {
                    acc[k] = acc[k] * p + SERIES_PQ[k][j];
                }
            }
            let mut r = 0.0;
            for k in (0..=N).rev() {
                r = r * q + acc[k];
            }
            r
        }
        let mut rnd = crate::streams::uniform01(5);
        for i in 0..100_000 {
            let (u, v) = (rnd(), rnd());
            let (p, q) = match i % 4 {
                0 => (0.125 * u, 0.125 * v),
                1 => (0.0, 0.125 * v),
                2 => (0.125 * u, 0.0),
                _ => (1e-12 * u, 1e-300 * v),
            };
            assert_eq!(
                series_front(p, q).to_bits(),
                padded(p, q).to_bits(),
                "{p} {q}"
            );
        }
    }

    #[test]
    fn first_series_coefficients() {
        // 1 − Ψ ≈ ∫ τ(x) dx = p ∫u + q ∫w = p/3 + q/6.
        assert!((SERIES_W[1][0] - 1.0 / 3.0).abs() < 1e-17);
        assert!((SERIES_W[1][1] - 1.0 / 6.0).abs() < 1e-17);
        // Order 2: −½ ∫ (p u + q w)² = −½ (p² ∫u² + 2pq ∫uw + q² ∫w²),
        // ∫u² = 2/15, ∫uw = 3/40, ∫w² = 1/20.
        assert!((SERIES_W[2][0] + 1.0 / 15.0).abs() < 1e-17);
        assert!((SERIES_W[2][1] + 3.0 / 40.0).abs() < 1e-17);
        assert!((SERIES_W[2][2] + 1.0 / 40.0).abs() < 1e-17);
    }

    #[test]
    fn series_meets_closed_form_at_threshold() {
        for &(p, q) in &[
            (0.125, 0.0),
            (0.0, 0.125),
            (0.1, 0.025),
            (0.0625, 0.0625),
            (0.12, 0.005),
        ] {
            let tau = 0.5 * (p + q);
            let closed = 1.0 - psi_closed(p, q, tau, (-tau).exp());
            let series = series_front(p, q);
            let rel = (closed - series).abs() / series;
            assert!(rel < 1e-13, "p={p} q={q}: closed {closed} series {series}");
        }
    }

    #[test]
    fn psi_matches_simpson() {
        for &(p, q) in &[(0.5, 2.0), (2.0, 0.5), (1e-3, 3e-3), (3.0, 3.0), (0.0, 4.0)] {
            let r = psi_simpson(p, q);
            assert!((psi(p, q) - r).abs() < 1e-12, "p={p} q={q}");
        }
    }
}
