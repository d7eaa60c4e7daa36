//! `preint3d`: the RGBA 3D pre-integration table over `(Sf, Sb, l)` with trilinear lookup
//! (Röttger, Kraus & Ertl 2000; logarithmic thickness axis after Kraus, Qiao & Ebert 2004).
//!
//! # Layout
//! `n_scalar² × n_thickness` RGBA texels, `texels[(k·n + j)·n + i]` for `Sf = s_i`,
//! `Sb = s_j` (the scalar grid of [`super::slices`], end points included) and thickness
//! slice `k` — the layout of a 3D texture with `Sf` fastest. Slice 0 is `l = 0`
//! (all zero), slice `n_thickness − 1` is `l = l_max`.
//!
//! # Thickness axis
//! - [`LAxis::Linear`]: `l_k = k·l_max/(n_l − 1)`, texture coordinate `z = l·(n_l − 1)/l_max`.
//! - [`LAxis::Log`]: `z = (n_l − 1)·ln(1 + l/c)/ln(1 + l_max/c)` with the knee
//!   `c = LOG_AXIS_KNEE·l_max`, i.e. `l_k = c·((1 + l_max/c)^{k/(n_l − 1)} − 1)`. The
//!   mapping includes `l = 0` (at `z = 0`), is close to linear for `l ≪ c` and logarithmic
//!   for `l ≫ c`, so the thin end of the axis (where a dense TF changes fastest with `l`)
//!   gets slices `≈ (l_max/c)/ln(1 + l_max/c) ≈ 9×` closer than the linear axis, and the
//!   thick end `≈ 3.5×` wider (for the default knee and 64 slices).
//!
//! # Lookup (the f32 path, what a fragment program computes)
//! A segment with an end outside the TF domain is cut at the domain's ends, the constant
//! parts outside in closed form ([`super::outside`]); `l ≤ 0` (and NaN) gives
//! zero. Thicknesses above `l_max` are *composed*, not clamped: the segment is cut into
//! `m = ⌈l/l_max⌉` equal parts (at most [`MAX_COMPOSE_PARTS`]; beyond `l_max ·
//! MAX_COMPOSE_PARTS` each part's thickness is clamped to `l_max`), each is looked up and
//! they are composited front to back (SPEC §1). Texels are quantised at `spec.precision`
//! (per channel, scale/bias from the channel's range where `spec.normalize`) and stored
//! dequantised as f32, so the lookup is the same for every precision.
//!
//! # Speed
//! The batch ([`SegmentMethod::integrate_batch`]) is staged: coordinates of a block of
//! segments 8 wide, then the trilinear blends (8 RGBA fetches each, four lanes per
//! segment), so every address is known before the first fetch and many fetches are in
//! flight at once. At the default 256²×64 (64 MiB of f32 RGBA) one core does ≈ 60 M
//! lookups/s on the bench's `coherent` stream and ≈ 50 M/s `stratified` (criterion
//! medians); before the staging 38 and 35 M/s (`cargo bench -p fits --bench segments --
//! preint3d`; `cargo run --release -p fits --example segment_speed -- preint3d` for quick
//! runs). Bricked (4³) and padded layouts were tried
//! earlier and measured no faster; 2 MiB pages gave ≈ 10 %.

use super::outside::Outside;
use super::precision::{ScaleBias, hw_u8_cell, lerp_u8, quantize_channel};
use super::rhobar::floor_index;
use super::slices::{BuildReport, build_slices};
use super::{LAxis, Precision, TableError, TableSpec};
use crate::segment::{Rgba, Segment, SegmentMethod};
use crate::tf::TransferFunction;
use rayon::prelude::*;
use wide::f32x4;

/// Knee of the logarithmic thickness axis as a fraction of `l_max` (`c` in the module
/// documentation). `1/32` puts the first non-zero slice of a 64-slice table at
/// `1.8e-3·l_max` (the linear axis: `1.6e-2·l_max`) while the thickest slice spacing grows
/// only to `5.6e-2·l_max`.
pub const LOG_AXIS_KNEE: f64 = 1.0 / 32.0;

/// Most parts a segment thicker than `l_max` is cut into by the lookup.
pub const MAX_COMPOSE_PARTS: usize = 64;

/// `preint3d`: the built 3D table and its lookup.
#[derive(Clone, Debug)]
pub struct Preint3dMethod {
    n: usize,
    nl: usize,
    s_lo: f32,
    /// `(n − 1)/(hi − lo)`, or 0 for a one-point domain.
    inv_ds: f32,
    l_max: f32,
    axis: LAxis,
    /// Linear: `(n_l − 1)/l_max`; log: `(n_l − 1)/ln(1 + l_max/c)`.
    z_scale: f32,
    /// `1/c` (log axis only).
    inv_knee: f32,
    ls: Vec<f64>,
    precision: Precision,
    scale_bias: [ScaleBias; 4],
    texels: Vec<[f32; 4]>,
    /// The domain and the TF's values beyond it.
    outside: Outside,
    /// Emulate the sampler's trilinear filtering of u8 tables
    /// ([`Preint3dMethod::with_hardware_filter_u8`]).
    hw_u8: bool,
    report: BuildReport,
}

/// The coordinate mapping of a [`Preint3dMethod`] lookup: `x = (s − s_lo)·inv_ds` per
/// scalar axis, `z = l·z_scale` (linear) or `z = ln(1 + l·inv_knee)·z_scale` (log), each
/// clamped to the grid; `l > l_max` is composed from equal parts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Preint3dParams {
    /// Lower end of the scalar domain.
    pub s_lo: f32,
    /// `(n − 1)/(hi − lo)`, 0 for a one-point domain.
    pub inv_ds: f32,
    /// Thickest slice.
    pub l_max: f32,
    /// Thickness axis.
    pub axis: LAxis,
    /// Linear: `(n_l − 1)/l_max`; log: `(n_l − 1)/ln(1 + l_max/c)`.
    pub z_scale: f32,
    /// `1/c` of the log axis.
    pub inv_knee: f32,
}

/// The thickness of slice `k` of `nl` on `axis` over `[0, l_max]`.
pub fn slice_thickness(axis: LAxis, k: usize, nl: usize, l_max: f64) -> f64 {
    if k + 1 >= nl {
        return l_max;
    }
    let u = k as f64 / (nl - 1) as f64;
    match axis {
        LAxis::Linear => u * l_max,
        LAxis::Log => {
            let c = LOG_AXIS_KNEE * l_max;
            c * (u * (l_max / c).ln_1p()).exp_m1()
        }
    }
}

impl Preint3dMethod {
    /// Builds the 3D table for `tf` with `spec.n_scalar`, `spec.n_thickness`, `spec.l_max`,
    /// `spec.l_axis`, `spec.build` (and `spec.blend_steps`), `spec.precision` and
    /// `spec.normalize`.
    pub fn build(tf: &TransferFunction, spec: &TableSpec) -> Result<Self, TableError> {
        Self::build_with(tf, spec, &mut |tf, n, ls| {
            build_slices(tf, n, ls, spec.build, spec.blend_steps)
        })
    }

    /// [`Preint3dMethod::build`] with the slices from `slices` (the GPU build).
    pub fn build_with(
        tf: &TransferFunction,
        spec: &TableSpec,
        slices: &mut super::SliceSource,
    ) -> Result<Self, TableError> {
        let source = slices;
        if spec.n_thickness < 2 {
            return Err(TableError::BadOption(format!(
                "n_thickness {} is too small; use at least 2 slices (l = 0 and l = l_max)",
                spec.n_thickness
            )));
        }
        if !(spec.l_max.is_finite() && spec.l_max > 0.0) {
            return Err(TableError::BadOption(format!(
                "l_max {} must be finite and > 0",
                spec.l_max
            )));
        }
        super::outside::check_l_max(spec.l_max)?;
        let (n, nl) = (spec.n_scalar, spec.n_thickness);
        n.checked_mul(n)
            .and_then(|x| x.checked_mul(nl))
            .filter(|&x| x <= 1 << 30)
            .ok_or_else(|| {
                TableError::BadOption(format!(
                    "a {n}² × {nl} table has too many texels (at most 2^30)"
                ))
            })?;
        let ls: Vec<f64> = (0..nl)
            .map(|k| slice_thickness(spec.l_axis, k, nl, spec.l_max))
            .collect();
        let (slices, report) = source(tf, n, &ls)?;
        let mut texels: Vec<[f32; 4]> = slices.data.par_iter().map(|e| e.to_f32()).collect();
        super::slices::recycle_shared(slices);
        let mut scale_bias = [ScaleBias::IDENTITY; 4];
        if spec.precision != Precision::F32 {
            let mut chan = vec![0f32; texels.len()];
            for (ch, sb) in scale_bias.iter_mut().enumerate() {
                for (c, t) in chan.iter_mut().zip(&texels) {
                    *c = t[ch];
                }
                *sb = quantize_channel(&mut chan, spec.precision, spec.normalize);
                for (t, c) in texels.iter_mut().zip(&chan) {
                    t[ch] = *c;
                }
            }
        }
        let (lo, hi) = tf.domain();
        let inv_ds = if hi > lo {
            ((n - 1) as f64 / (hi - lo)) as f32
        } else {
            0.0
        };
        let c = LOG_AXIS_KNEE * spec.l_max;
        let z_scale = match spec.l_axis {
            LAxis::Linear => (nl - 1) as f64 / spec.l_max,
            LAxis::Log => (nl - 1) as f64 / (spec.l_max / c).ln_1p(),
        } as f32;
        Ok(Preint3dMethod {
            n,
            nl,
            s_lo: lo as f32,
            inv_ds,
            l_max: spec.l_max as f32,
            axis: spec.l_axis,
            z_scale,
            inv_knee: (1.0 / c) as f32,
            ls,
            precision: spec.precision,
            scale_bias,
            texels,
            outside: Outside::new(tf, lo, hi),
            hw_u8: false,
            report,
        })
    }

    /// Bytes of table memory as texture storage at the table's precision
    /// (`n² · n_l · 4` channels; 12-bit values count as 16-bit storage), the figure
    /// `ptbench list` prints ([`crate::methods::precision_bytes`]).
    pub fn memory_bytes(&self) -> usize {
        self.texels.len() * 4 * crate::methods::precision_bytes(self.precision)
    }

    /// Bytes this process holds for the table (dequantised f32 texels).
    pub fn host_bytes(&self) -> usize {
        self.texels.len() * std::mem::size_of::<[f32; 4]>()
    }

    /// What the build cost.
    pub fn build_report(&self) -> &BuildReport {
        &self.report
    }

    /// Thickness of every slice, `l_0 = 0 … l_{n_l−1} = l_max`.
    pub fn thicknesses(&self) -> &[f64] {
        &self.ls
    }

    /// Scale and bias of each channel's quantisation (identity for f32/f16, or without
    /// normalisation).
    pub fn scale_bias(&self) -> [ScaleBias; 4] {
        self.scale_bias
    }

    /// The stored texel of slice `k` at grid point `(Sf = s_i, Sb = s_j)`.
    pub fn texel(&self, k: usize, i: usize, j: usize) -> [f32; 4] {
        self.texels[(k * self.n + j) * self.n + i]
    }

    /// Texels per scalar axis and thickness slices: `(n_scalar, n_thickness)`.
    pub fn dims(&self) -> (usize, usize) {
        (self.n, self.nl)
    }

    /// The dequantised f32 RGBA texels in texture layout (see the module documentation):
    /// what a GPU backend uploads as a 3D texture.
    pub fn texels(&self) -> &[[f32; 4]] {
        &self.texels
    }

    /// The lookup's coordinate mapping, for a GPU twin of it.
    pub fn lookup_params(&self) -> Preint3dParams {
        Preint3dParams {
            s_lo: self.s_lo,
            inv_ds: self.inv_ds,
            l_max: self.l_max,
            axis: self.axis,
            z_scale: self.z_scale,
            inv_knee: self.inv_knee,
        }
    }

    /// The domain of the table and the TF's values beyond it (for a GPU twin).
    pub fn outside(&self) -> &Outside {
        &self.outside
    }

    /// Storage precision of the texels.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// With `true` at u8 precision, the lookup emulates a sampler's hardware trilinear
    /// filtering of the u8 table (the GPU renderer's `--gpu-filter hardware`) as lavapipe
    /// does it (`renderers::gpu::filter_probe`, test
    /// `lavapipe_filters_unorm8_in_8_bit_fixed_point`): the texel coordinate from the
    /// shader's texture coordinate `(x + ½)/n` per axis, weights rounded half to even to
    /// 1/256, each lerp of the stored 8-bit levels rounded to 8 bits (along `sf`, then `sb`,
    /// then `l`), then the channel's scale and bias. One segment at a time (no batch
    /// kernel); other precisions (filtered in f32 by the sampler) are unchanged.
    pub fn with_hardware_filter_u8(mut self, on: bool) -> Self {
        self.hw_u8 = on && self.precision == Precision::U8;
        self
    }

    /// True when the lookup emulates hardware u8 filtering.
    pub fn emulates_hardware_filter_u8(&self) -> bool {
        self.hw_u8
    }

    /// [`Preint3dMethod::lookup`] with the emulated hardware u8 filtering
    /// ([`Preint3dMethod::with_hardware_filter_u8`]); `preint3d.wgsl` with
    /// `preint3d_fetch_hardware.wgsl` otherwise.
    #[inline(never)]
    fn lookup_hw_u8(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        // The sampler's cells and 8-bit weights of `(c + ½)/size` on each axis.
        let (i, wx) = hw_u8_cell((sf - self.s_lo) * self.inv_ds, self.n);
        let (j, wy) = hw_u8_cell((sb - self.s_lo) * self.inv_ds, self.n);
        let (k, wz) = hw_u8_cell(self.z_of(l), self.nl);
        let mut v = [0f32; 4];
        for (c, vc) in v.iter_mut().enumerate() {
            let s = self.scale_bias[c];
            let q = |ii: usize, jj: usize, kk: usize| s.level_u8(self.texel(kk, ii, jj)[c]);
            let slice = |kk: usize| {
                lerp_u8(
                    lerp_u8(q(i, j, kk), q(i + 1, j, kk), wx),
                    lerp_u8(q(i, j + 1, kk), q(i + 1, j + 1, kk), wx),
                    wy,
                )
            };
            let r = lerp_u8(slice(k), slice(k + 1), wz);
            *vc = s.bias + s.scale * (r as f32 / 255.0);
        }
        let a = v[3];
        [v[0].min(a), v[1].min(a), v[2].min(a), a]
    }

    /// The texture coordinate along the thickness axis, in slices (unclamped).
    #[inline(always)]
    fn z_of(&self, l: f32) -> f32 {
        match self.axis {
            LAxis::Linear => l * self.z_scale,
            LAxis::Log => fast_ln(1.0 + l * self.inv_knee) * self.z_scale,
        }
    }

    /// Trilinear lookup for `0 < l ≤ l_max`: scalars clamped to the domain.
    #[inline(always)]
    fn lookup(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        if self.hw_u8 {
            return self.lookup_hw_u8(sf, sb, l);
        }
        let (base, f) = self.coords(sf, sb, l);
        self.blend(base, f)
    }

    /// Stage 1 of a lookup: index of the texel at the lower corner, and the fractions
    /// along `Sf`, `Sb`, `l` (clamp-to-edge; NaN maps to the lower edge).
    #[inline(always)]
    #[allow(clippy::manual_clamp)] // max/min (not clamp) so that NaN maps to the edge
    fn coords(&self, sf: f32, sb: f32, l: f32) -> (u32, [f32; 3]) {
        let n = self.n as u32;
        let top = (n - 1) as f32;
        let x = ((sf - self.s_lo) * self.inv_ds).max(0.0).min(top);
        let y = ((sb - self.s_lo) * self.inv_ds).max(0.0).min(top);
        let z = self.z_of(l).max(0.0).min((self.nl - 1) as f32);
        let i0 = floor_index(x).min(n - 2);
        let j0 = floor_index(y).min(n - 2);
        let k0 = floor_index(z).min(self.nl as u32 - 2);
        let f = [
            x - i0 as i32 as f32,
            y - j0 as i32 as f32,
            z - k0 as i32 as f32,
        ];
        ((k0 * n + j0) * n + i0, f)
    }

    /// Stage 2: the trilinear blend of the 8 texels around `base` on four lanes.
    #[inline(always)]
    fn blend(&self, base: u32, [fx, fy, fz]: [f32; 3]) -> [f32; 4] {
        let n = self.n;
        let n2 = n * n;
        let base = base as usize;
        let t = &self.texels[base..base + n2 + n + 2];
        let v = |i: usize| f32x4::from(t[i]);
        let lerp = |a: f32x4, b: f32x4, w: f32| a + (b - a) * f32x4::splat(w);
        let c00 = lerp(v(0), v(1), fx);
        let c10 = lerp(v(n), v(n + 1), fx);
        let c01 = lerp(v(n2), v(n2 + 1), fx);
        let c11 = lerp(v(n2 + n), v(n2 + n + 1), fx);
        let c0 = lerp(c00, c10, fy);
        let c1 = lerp(c01, c11, fy);
        let v = lerp(c0, c1, fz).to_array();
        // Texels quantised per channel can hold C above α (by up to a level: 5.9e-3 at u8,
        // found by `ptbench stress`); SPEC §1's C ≤ α is restored as a shader's min would.
        // (`minps(a, v)` keeps a NaN of `v`, so a broken texel still shows.)
        f32x4::splat(v[3]).fast_min(f32x4::from(v)).to_array()
    }

    /// The batch: coordinates 8 wide over a block of segments, then the blends on four
    /// lanes each, with every address known before the first fetch (so many fetches are in
    /// flight at once); segments outside `0 < l ≤ l_max` (composed, empty or NaN) then
    /// take the per-segment path. Same operations as `integrate_f32`, hence its bits.
    #[inline(always)]
    fn batch(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        let mut w = Scratch {
            base: [0; CHUNK],
            frac: [[0.0; CHUNK]; 3],
            other: [0; CHUNK],
        };
        crate::simd::for_blocks(
            segs,
            out,
            #[inline(always)]
            |s, o| self.block(s, o, &mut w),
            #[inline(always)]
            |s| self.integrate_f32(s.sf, s.sb, s.l),
        );
    }

    /// One block of [`CHUNK`] segments through the stages (fixed trip counts).
    // Indexed loops on purpose: several arrays per segment index, constant trip counts.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn block(&self, sc: &[Segment; CHUNK], oc: &mut [[f32; 4]; CHUNK], w: &mut Scratch) {
        for k in 0..CHUNK {
            let s = sc[k];
            let (base, f) = self.coords(s.sf, s.sb, s.l);
            w.base[k] = base;
            for (wq, fq) in w.frac.iter_mut().zip(f) {
                wq[k] = fq;
            }
            w.other[k] = u8::from(!(s.l > 0.0 && s.l <= self.l_max));
        }
        for k in 0..CHUNK {
            let f = [w.frac[0][k], w.frac[1][k], w.frac[2][k]];
            oc[k] = self.blend(w.base[k], f);
        }
        // Ends outside the domain: a separate OR reduction (inside stage 1 it kept that
        // loop from vectorising).
        let outside = self.outside.any_outside(sc);
        if outside || w.other.iter().any(|&x| x != 0) {
            for k in 0..CHUNK {
                if w.other[k] != 0 || (outside && self.outside.either_outside(sc[k].sf, sc[k].sb)) {
                    oc[k] = self.integrate_f32(sc[k].sf, sc[k].sb, sc[k].l);
                }
            }
        }
    }

    /// `l > l_max`: the segment cut into equal parts ≤ `l_max`, composed front to back.
    #[cold]
    fn compose_long(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        let parts = ((l / self.l_max).ceil() as usize).clamp(2, MAX_COMPOSE_PARTS);
        let lp = (l / parts as f32).min(self.l_max);
        let ds = (sb - sf) / parts as f32;
        let mut acc = [0f32; 4];
        for p in 0..parts {
            let a = sf + ds * p as f32;
            let b = if p + 1 == parts { sb } else { a + ds };
            let e = self.lookup(a, b, lp);
            let t = 1.0 - acc[3];
            for ch in 0..4 {
                acc[ch] += t * e[ch];
            }
        }
        acc
    }
}

/// `ln x` for finite `x ≥ 1` in f32 without a libm call (the log axis's per-lookup cost:
/// `f32::ln_1p` made the log-axis lookup 1.7× slower). `x = 2^e·m` with
/// `m ∈ [√½, √2)`, `ln m = 2·atanh(u)`, `u = (m − 1)/(m + 1)`, `|u| ≤ 0.172`, by its series
/// to `u⁷`: truncation below `2u⁹/9 ≈ 3e-8`, about f32 rounding.
#[inline(always)]
pub fn fast_ln(x: f32) -> f32 {
    const SQRT_HALF_BITS: u32 = 0x3f35_04f3;
    let bits = x.to_bits();
    let e = (bits.wrapping_sub(SQRT_HALF_BITS) as i32) >> 23;
    let m = f32::from_bits(bits.wrapping_sub((e as u32) << 23));
    let u = (m - 1.0) / (m + 1.0);
    let u2 = u * u;
    let p = u * (2.0 + u2 * (2.0 / 3.0 + u2 * (2.0 / 5.0 + u2 * (2.0 / 7.0))));
    e as f32 * std::f32::consts::LN_2 + p
}

impl SegmentMethod for Preint3dMethod {
    /// The f32 lookup, widened (scalars beyond f32's range cut first, in f64:
    /// [`Outside::integrate_f64`]).
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        Rgba::from_f32(
            self.outside
                .integrate_f64(sf, sb, l, |f, b, l| self.integrate_f32(f, b, l)),
        )
    }

    #[inline]
    fn integrate_f32(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        if self.outside.either_outside(sf, sb) {
            return self
                .outside
                .integrate(sf, sb, l, |f, b, l| self.integrate_inside(f, b, l));
        }
        self.integrate_inside(sf, sb, l)
    }

    fn integrate_batch(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        if self.hw_u8 {
            for (s, o) in segs.iter().zip(out.iter_mut()) {
                *o = self.integrate_f32(s.sf, s.sb, s.l);
            }
            return;
        }
        crate::simd::dispatch(&Preint3dKernel(self), segs, out)
    }
}

impl Preint3dMethod {
    /// [`SegmentMethod::integrate_f32`] for a segment inside the domain: the lookup, or
    /// the composition of parts for `l > l_max`.
    #[inline(always)]
    fn integrate_inside(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        if l <= self.l_max {
            if l > 0.0 {
                self.lookup(sf, sb, l)
            } else {
                [0.0; 4]
            }
        } else if l.is_finite() {
            self.compose_long(sf, sb, l)
        } else if l > 0.0 {
            // +inf: as thick as the lookup composes.
            self.compose_long(sf, sb, self.l_max * MAX_COMPOSE_PARTS as f32)
        } else {
            [0.0; 4] // NaN
        }
    }
}

/// Segments per block of the staged batch.
const CHUNK: usize = 64;

/// Per-block intermediate values of [`Preint3dMethod::batch`] (about 1.1 KiB, in L1).
struct Scratch {
    base: [u32; CHUNK],
    /// Fractions along `Sf`, `Sb`, `l`, one array each (SoA: stage 1 stores them 8 wide).
    frac: [[f32; CHUNK]; 3],
    /// 1 where the segment takes the per-segment path (`l` outside `(0, l_max]`, or NaN, or an
    /// end outside the domain).
    other: [u8; CHUNK],
}

/// [`Preint3dMethod::batch`] for [`crate::simd::dispatch`].
struct Preint3dKernel<'a>(&'a Preint3dMethod);

impl crate::simd::BatchKernel for Preint3dKernel<'_> {
    #[inline(always)]
    fn run(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        self.0.batch(segs, out)
    }
}
