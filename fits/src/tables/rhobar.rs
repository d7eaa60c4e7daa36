//! Opacity from two lookups (SPEC §1, slides' claim 7): the 2D table of the average
//! extinction `ρ̄(Sf, Sb)` and the 1D table of `1 − exp(−x)`, so that
//! `α(Sf, Sb, l) = 1 − exp(−l·ρ̄(Sf, Sb))` needs no integral per segment.
//!
//! **ρ̄ table.** `n × n` texels over the TF domain on the grid of [`super::slices`]
//! (`s_i = lo + i·(hi − lo)/(n − 1)`, ends included), texel `(i, j)` at `Sf = s_i`,
//! `Sb = s_j`, stored at `j·n + i` (row-major, `Sf` fastest). Every texel is
//! [`TransferFunction::mean_extinction`], a sum of exact trapezoids over the knot pieces
//! between the two scalars divided by their distance, which never forms the cancelling
//! quotient `(R(Sb) − R(Sf)) / (Sb − Sf)` and equals `ρ(s)` on the diagonal; so the table
//! is exact at its texels including `Sb = Sf`, and between texels only bilinear
//! interpolation error enters (the `rhobar_*` tests measure it).
//!
//! **`1 − exp` table.** [`EXP_TABLE_SIZE`] entries of `1 − exp(−x)` uniformly over
//! `x ∈ [0, EXP_X_MAX]`, linear interpolation, clamped at the end. `EXP_X_MAX = 24·ln 2`,
//! the optical depth beyond which `1 − exp(−x)` rounds to 1 in f32: the table then covers
//! every optical depth of every TF and `l` (no dependence on `l_max`, no wrong clamping),
//! at a linear-interpolation error of at most `h²/8 = 2.1e-6` (`h = EXP_X_MAX / 4095`, at
//! `x = 0` where `|d²/dx² (1 − e^{−x})| = 1` is largest). That is below the half step of
//! u16 storage (7.6e-6) and of every coarser format, so at every limited precision the
//! quantisation, not the table's range, limits the opacity; at f32 the poly methods
//! compute `1 − exp(−x)` directly instead ([`one_minus_exp_f32`], error 4.6e-8).

use super::precision::{ScaleBias, hw_u8_cell, lerp_u8, quantize_channel, round_value};
use super::slices::grid_scalar;
use super::{EXP_TABLE_SIZE, Precision, TableError};
use crate::tf::TransferFunction;

/// Upper end of the `1 − exp(−x)` table: `24·ln 2`, where `exp(−x) = 2⁻²⁴` and so
/// `1 − exp(−x)` is 1 to f32 precision.
pub const EXP_X_MAX: f64 = 24.0 * std::f64::consts::LN_2;

/// The 2D average-extinction table `ρ̄(Sf, Sb)`.
#[derive(Clone, Debug)]
pub struct RhoBarTable {
    n: usize,
    s_lo: f64,
    s_hi: f64,
    /// Exact `ρ̄` at texel `(i, j)`: `exact[j·n + i]`.
    exact: Vec<f64>,
    /// What a texture of the chosen precision holds (dequantised), same layout.
    stored: Vec<f32>,
    /// Scale/bias of the stored channel (identity for float formats).
    scale_bias: ScaleBias,
    precision: Precision,
    s0: f32,
    inv_ds: f32,
}

impl RhoBarTable {
    /// Builds the `n × n` table of `tf` over its domain, stored at `precision`. The channel
    /// is always normalised with its own scale and bias (its range is the TF's extinction
    /// range, not [0, 1]), so a unorm texture keeps what it can.
    pub fn build(
        tf: &TransferFunction,
        n: usize,
        precision: Precision,
    ) -> Result<Self, TableError> {
        if n < 2 {
            return Err(TableError::BadOption(format!(
                "table size {n} is too small; use at least 2 texels per axis"
            )));
        }
        let (s_lo, s_hi) = tf.domain();
        // One sweep per lower end, in parallel (each texel by one thread: the same values
        // whatever the thread count, and `mean_extinction`'s bits).
        let grid: Vec<f64> = (0..n).map(|i| grid_scalar(s_lo, s_hi, n, i)).collect();
        let exact = tf.mean_extinction_grid(&grid);
        Ok(Self::from_exact(n, s_lo, s_hi, exact, precision))
    }

    fn from_exact(n: usize, s_lo: f64, s_hi: f64, exact: Vec<f64>, precision: Precision) -> Self {
        // Finite texels: a mean extinction beyond f32's range (a TF with ρ up to 1e300 is
        // valid; `exact` takes it in f64) is stored as f32::MAX, not ∞, so the bilinear
        // lookup's `0·∞` and `∞ − ∞` cannot make a NaN of an opaque segment (they did: α 0
        // for α 1); `l·f32::MAX` still saturates `1 − exp` to 1 for any `l > 1e-36`.
        let mut stored: Vec<f32> = exact.iter().map(|&v| (v as f32).min(f32::MAX)).collect();
        let scale_bias = quantize_channel(&mut stored, precision, true);
        let (s0, inv_ds) = axis_map(s_lo, s_hi, n);
        RhoBarTable {
            n,
            s_lo,
            s_hi,
            exact,
            stored,
            scale_bias,
            precision,
            s0,
            inv_ds,
        }
    }

    /// The same exact table stored at another precision.
    pub fn requantized(&self, precision: Precision) -> Self {
        Self::from_exact(self.n, self.s_lo, self.s_hi, self.exact.clone(), precision)
    }

    /// Texels per axis.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The scalar range the table spans.
    pub fn domain(&self) -> (f64, f64) {
        (self.s_lo, self.s_hi)
    }

    /// Storage precision.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Scale and bias of the stored channel.
    pub fn scale_bias(&self) -> ScaleBias {
        self.scale_bias
    }

    /// The exact `ρ̄` at texel `(i, j)` (`Sf = s_i`, `Sb = s_j`).
    pub fn exact_at(&self, i: usize, j: usize) -> f64 {
        self.exact[j * self.n + i]
    }

    /// The stored (quantised) texels, `j·n + i`.
    pub fn stored(&self) -> &[f32] {
        &self.stored
    }

    /// Bilinear lookup of the stored table, as a texture unit would do it (clamped to the
    /// domain).
    #[inline]
    pub fn lookup(&self, sf: f32, sb: f32) -> f32 {
        let c = bilinear_coords(sf, sb, self.s0, self.inv_ds, self.n);
        let t = &self.stored;
        let base = c.base as usize;
        c.w[0] * t[base]
            + c.w[1] * t[base + 1]
            + c.w[2] * t[base + self.n]
            + c.w[3] * t[base + self.n + 1]
    }

    /// Bytes of texture memory at the stored precision.
    pub fn memory_bytes(&self) -> usize {
        self.n * self.n * precision_bytes(self.precision)
    }
}

/// The 1D table of `1 − exp(−x)` over `[0, EXP_X_MAX]` (see the module documentation).
#[derive(Clone, Debug)]
pub struct ExpTable {
    data: Vec<f32>,
    inv_dx: f32,
    last: f32,
    precision: Precision,
}

impl ExpTable {
    /// [`EXP_TABLE_SIZE`] entries at `precision`. The values lie in `[0, 1]`, the natural
    /// range of a unorm texture, so no scale or bias is needed.
    pub fn build(precision: Precision) -> Self {
        let n = EXP_TABLE_SIZE;
        let dx = EXP_X_MAX / (n - 1) as f64;
        let data: Vec<f32> = (0..n)
            .map(|k| round_value((-(-(k as f64 * dx)).exp_m1()) as f32, precision))
            .collect();
        ExpTable {
            data,
            inv_dx: (1.0 / dx) as f32,
            last: (n - 1) as f32,
            precision,
        }
    }

    /// `1 − exp(−x)` by linear interpolation, clamped to the table's range (`x ≤ 0` and NaN
    /// give entry 0, which is 0).
    #[inline(always)]
    pub fn lookup(&self, x: f32) -> f32 {
        let t = (x * self.inv_dx).max(0.0).min(self.last);
        let k = (t as usize).min(self.data.len() - 2);
        let f = t - k as f32;
        let a = self.data[k];
        let b = self.data[k + 1];
        a + (b - a) * f
    }

    /// [`ExpTable::lookup`] as a sampler filters the table held in an R8Unorm `len × 1`
    /// texture, sampled at `((t + ½)/len, ½)` for the lookup's texel coordinate `t`: the
    /// cell and 8-bit weight of lavapipe's rule ([`hw_u8_cell`]), one lerp of the stored
    /// levels rounded to 8 bits ([`lerp_u8`]; the second axis lerps a level with itself,
    /// which gives it back). For a u8 table (the GPU renderer's `--gpu-filter hardware`).
    #[allow(clippy::manual_clamp)] // max/min map NaN to 0; clamp would keep it
    pub fn lookup_hw_u8(&self, x: f32) -> f32 {
        let t = (x * self.inv_dx).max(0.0).min(self.last);
        let (k, w) = hw_u8_cell(t, self.data.len());
        let level = |v: f32| (v * 255.0).round() as i64;
        let r = lerp_u8(level(self.data[k]), level(self.data[k + 1]), w);
        r as f32 / 255.0
    }

    /// Storage precision.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// The stored entries (dequantised), entry `k` at `x = k / inv_dx`.
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// `1/Δx` of the entries.
    pub fn inv_dx(&self) -> f32 {
        self.inv_dx
    }

    /// Bytes of texture memory at the stored precision.
    pub fn memory_bytes(&self) -> usize {
        self.data.len() * precision_bytes(self.precision)
    }
}

pub use crate::fastmath::one_minus_exp_f32;

/// Bytes per channel of a texel at `p` (12-bit values live in 16-bit storage).
pub(crate) const fn precision_bytes(p: Precision) -> usize {
    crate::methods::precision_bytes(p)
}

/// `(s0, 1/Δs)` of an `n`-texel axis over `[lo, hi]` (a zero-width domain maps to texel 0).
pub(crate) fn axis_map(lo: f64, hi: f64, n: usize) -> (f32, f32) {
    let span = hi - lo;
    let inv = if span > 0.0 {
        (n - 1) as f64 / span
    } else {
        0.0
    };
    (lo as f32, inv as f32)
}

/// The four texels and weights of a bilinear fetch on an `n × n` grid.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Bilinear {
    /// Index `j·n + i` of the lower-left texel (u32, so that the coordinate stage of a
    /// batch vectorises 8 wide).
    pub base: u32,
    /// Weights of `(i, j)`, `(i+1, j)`, `(i, j+1)`, `(i+1, j+1)`.
    pub w: [f32; 4],
}

/// `⌊x⌋` (or `x − 1` at an exact integer `x ≥ 1`, which a bilinear fetch treats the same,
/// with weight 1 on the upper texel) for `0 ≤ x < 2²²`, without the range checks of a
/// saturating `as` cast: `x − ½ + 1.5·2²³` rounds to nearest and leaves the integer in
/// the low mantissa bits. Texture sizes are far below 2²².
#[inline(always)]
pub(crate) fn floor_index(x: f32) -> u32 {
    const MAGIC: f32 = 12_582_912.0;
    (x - 0.5 + MAGIC).to_bits() & 0x003f_ffff
}

/// Texel coordinates of `(sf, sb)`, clamped to the grid (NaN clamps to texel 0).
#[inline(always)]
pub(crate) fn bilinear_coords(sf: f32, sb: f32, s0: f32, inv_ds: f32, n: usize) -> Bilinear {
    let top = (n - 1) as f32;
    let x = ((sf - s0) * inv_ds).max(0.0).min(top);
    let y = ((sb - s0) * inv_ds).max(0.0).min(top);
    let last = n as u32 - 2;
    let i = floor_index(x).min(last);
    let j = floor_index(y).min(last);
    // Through i32: exact (indices < 2²²) and one instruction, where u32 → f32 is several.
    let fx = x - i as i32 as f32;
    let fy = y - j as i32 as f32;
    let gx = 1.0 - fx;
    let gy = 1.0 - fy;
    Bilinear {
        base: j * n as u32 + i,
        w: [gx * gy, fx * gy, gx * fy, fx * fy],
    }
}
