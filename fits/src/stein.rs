//! `stein`: Stein, Becker & Max 1994 — the average of the end extinctions and colours:
//! `α = 1 − exp(−l·(ρ(Sf)+ρ(Sb))/2)`, `C = α·(κ(Sf)+κ(Sb))/2` (SPEC §2).
//!
//! The TF is sampled once into a 1D table of [`STEIN_SAMPLES`] texels by default (RGB + ρ,
//! the layout of a 1D RGBA texture; [`Stein::with_texels`] for another power of two,
//! `--stein-texels`) so the per-segment cost is two linear lookups and one `exp`; or two
//! reads of the nearest texels ([`Stein::with_filter`], `--stein-filter nearest`, as a
//! NEAREST sampler reads a texture): no fraction to compute, broadcast and multiply.

use wide::f32x4;

use crate::fastmath::one_minus_exp_f32;
use crate::segment::{Rgba, Segment, SegmentMethod};
use crate::tables::SteinFilter;
use crate::tables::rhobar::floor_index;
use crate::tf::TransferFunction;

/// Texels of Stein's 1D lookup table by default (a power of two, so a masked index needs no
/// bounds check). With linear interpolation the table is exact for a TF whose knots fall on
/// texels and otherwise errs only within one texel (1/4095 of the domain) of a knot.
pub const STEIN_SAMPLES: usize = 4096;

/// The texel counts [`Stein::with_texels`] accepts: powers of two in this range (16 texels,
/// 512 bytes, to 65,536, 2 MiB).
pub const STEIN_TEXELS: std::ops::RangeInclusive<usize> = 16..=65536;

/// Why a texel count is refused, or `None` where [`Stein::with_texels`] takes it: the
/// message names the range and the nearest powers of two.
pub fn stein_texels_problem(n: usize) -> Option<String> {
    if n.is_power_of_two() && STEIN_TEXELS.contains(&n) {
        return None;
    }
    let (lo, hi) = (*STEIN_TEXELS.start(), *STEIN_TEXELS.end());
    let near = n.clamp(lo, hi);
    let below = if near.is_power_of_two() {
        near
    } else {
        near.next_power_of_two() / 2
    };
    let above = near.next_power_of_two();
    let hint = if below == above {
        format!("{below}")
    } else {
        format!("{below} or {above}")
    };
    Some(format!(
        "{n} is not a power of two in {lo}..={hi} (stein's 1D table is indexed by a mask, \
         no bounds check); use {hint} texels"
    ))
}

/// One texel of the 1D table: half the values of r, g, b, ρ and half their differences to
/// the next texel (0 at the last), so a linear lookup is one 32-byte read and the sum of
/// two lookups is the ends' mean.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
struct Texel {
    v: [f32; 4],
    d: [f32; 4],
}

/// Stein's average-extinction method, tabulated.
#[derive(Clone, Debug)]
pub struct Stein {
    /// `mask + 1` texels (a power of two).
    lut: Box<[Texel]>,
    /// Texel count − 1: the index mask.
    mask: u32,
    tf: TransferFunction,
    s0: f32,
    inv_ds: f32,
    filter: SteinFilter,
}

impl Stein {
    /// Samples `tf` into the 1D table of [`STEIN_SAMPLES`] texels.
    pub fn new(tf: &TransferFunction) -> Self {
        Self::with_texels(tf, STEIN_SAMPLES)
    }

    /// Samples `tf` into a 1D table of `n` texels.
    ///
    /// # Panics
    /// Where `n` is not a power of two in [`STEIN_TEXELS`] (the callers check it first,
    /// with [`stein_texels_problem`]'s message).
    pub fn with_texels(tf: &TransferFunction, n: usize) -> Self {
        if let Some(why) = stein_texels_problem(n) {
            panic!("Stein::with_texels: {why}");
        }
        let (lo, hi) = tf.domain();
        let span = if hi > lo { hi - lo } else { 1.0 };
        let sample = |i: usize| {
            let s = lo + span * i as f64 / (n - 1) as f64;
            let c = tf.color_at(s);
            [
                c[0] as f32,
                c[1] as f32,
                c[2] as f32,
                // Finite, as `RhoBarTable`'s texels: ∞ made NaN differences to the next
                // texel.
                (tf.extinction_at(s) as f32).min(f32::MAX),
            ]
        };
        let v: Vec<[f32; 4]> = (0..n).map(sample).collect();
        // Stored halved (exactly: a power of two), so that the sum of the two ends' lookups
        // is already their mean and `l·ρ̄` needs no `l/2`: one multiply less per segment,
        // the same values (every intermediate is the former one halved, exactly, above
        // the subnormal range).
        let lut: Vec<Texel> = (0..n)
            .map(|i| Texel {
                v: v[i].map(|x| 0.5 * x),
                d: if i + 1 < n {
                    std::array::from_fn(|ch| 0.5 * (v[i + 1][ch] - v[i][ch]))
                } else {
                    [0.0; 4]
                },
            })
            .collect();
        Stein {
            lut: lut.into_boxed_slice(),
            mask: (n - 1) as u32,
            tf: tf.clone(),
            s0: lo as f32,
            inv_ds: ((n - 1) as f64 / span) as f32,
            filter: SteinFilter::Linear,
        }
    }

    /// With lookups by `filter` (the default [`SteinFilter::Linear`]): the same table,
    /// read at the nearest texel with [`SteinFilter::Nearest`]. `integrate` (f64, the
    /// definition from the TF itself) is the same either way.
    pub fn with_filter(mut self, filter: SteinFilter) -> Self {
        self.filter = filter;
        self
    }

    /// How the table is read.
    pub fn filter(&self) -> SteinFilter {
        self.filter
    }

    /// Texel offset ([`TexelOffset`]) and fraction of scalar `s` (clamped to the
    /// table; NaN gives texel 0).
    #[inline(always)]
    #[allow(clippy::manual_clamp)] // max/min map NaN to 0; clamp would keep it
    fn coord(&self, s: f32) -> (TexelOffset, f32) {
        let x = ((s - self.s0) * self.inv_ds).max(0.0).min(self.mask as f32);
        // ⌊x⌋ (or ⌊x⌋ − 1 with fraction 1 at an exact integer: the same value) without a
        // saturating float-to-int conversion, so the coordinate loop vectorises.
        let i = floor_index(x) & self.mask;
        (TexelOffset::new(i, self.mask), x - i as i32 as f32)
    }

    /// The offset of the texel nearest scalar `s` (coordinate as [`Stein::coord`]'s,
    /// rounded to the nearest integer, ties to even: `x + 1.5·2²³` rounds in the adder, its
    /// low mantissa bits are the integer; `x ≤ 65535 < 2²²`).
    #[inline(always)]
    #[allow(clippy::manual_clamp)] // max/min map NaN to 0; clamp would keep it
    fn coord_nearest(&self, s: f32) -> TexelOffset {
        const MAGIC: f32 = 12_582_912.0;
        let x = ((s - self.s0) * self.inv_ds).max(0.0).min(self.mask as f32);
        TexelOffset::new((x + MAGIC).to_bits() & 0x003f_ffff, self.mask)
    }

    /// Stage 2 of the nearest lookups: the sum of the two (halved) texels, their mean
    /// (lane 3: `ρ̄`), and `τ = l·ρ̄`.
    #[inline(always)]
    fn ends_nearest(lut: &[Texel], f: TexelOffset, b: TexelOffset, l: f32) -> (f32x4, f32) {
        let mean = f32x4::from(texel_at(lut, f).v) + f32x4::from(texel_at(lut, b).v);
        (mean, l * mean.to_array()[3])
    }

    /// r, g, b, ρ at the texel at byte offset `off` (see [`TexelOffset`]) plus
    /// fraction `f`, on four lanes.
    #[inline(always)]
    fn fetch(lut: &[Texel], off: TexelOffset, f: f32) -> f32x4 {
        let t = texel_at(lut, off);
        f32x4::from(t.v) + f32x4::splat(f) * f32x4::from(t.d)
    }

    /// Stage 2: the mean of the end values (the sum of the halved texels; lane 3:
    /// `ρ̄ = (ρ(Sf) + ρ(Sb))/2`) and `τ = l·ρ̄`.
    #[inline(always)]
    fn ends(lut: &[Texel], cf: (TexelOffset, f32), cb: (TexelOffset, f32), l: f32) -> (f32x4, f32) {
        let mean = Self::fetch(lut, cf.0, cf.1) + Self::fetch(lut, cb.0, cb.1);
        (mean, l * mean.to_array()[3])
    }

    /// The 1D table's values `[r, g, b, ρ]` per texel, texel `i` at scalar
    /// `s0 + i/inv_ds` (see [`Stein::axis`]): what a GPU uploads as a 1D texture (the
    /// lookup is `v_i + f·(v_{i+1} − v_i)`, the CPU's stored difference).
    pub fn texels(&self) -> Vec<[f32; 4]> {
        self.lut.iter().map(|t| t.v.map(|x| 2.0 * x)).collect()
    }

    /// `(s0, inv_ds)`: texel coordinate `x = (s − s0)·inv_ds`, clamped to `[0, n − 1]`.
    pub fn axis(&self) -> (f32, f32) {
        (self.s0, self.inv_ds)
    }

    /// Bytes of table memory.
    pub fn memory_bytes(&self) -> usize {
        std::mem::size_of_val(&*self.lut)
    }

    /// Texels of the 1D table.
    pub fn texel_count(&self) -> usize {
        self.lut.len()
    }

    /// The batch: texel coordinates 8 wide, the end values on four lanes per segment, the
    /// opacity 8 wide; the operations of [`SegmentMethod::integrate_f32`] in its order,
    /// hence its bits.
    #[inline(always)]
    fn batch(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        // The filter chosen once a batch: one loop per filter (a choice per block cost the
        // linear loop 0.4 instructions a segment, LLVM laying out both in one function).
        match self.filter {
            SteinFilter::Linear => self.batch_for::<false>(segs, out),
            SteinFilter::Nearest => self.batch_for::<true>(segs, out),
        }
    }

    /// [`Stein::batch`] for one filter.
    #[inline(always)]
    fn batch_for<const NEAREST: bool>(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        // Stage 4 two segments a 256-bit register where the CPU has AVX2 (checked once per
        // batch: the checked flag is what makes `finish_pair`'s call sound).
        let pairs = crate::simd::avx2_fma();
        let mut scratch = Scratch {
            i_f: [TexelOffset::default(); CHUNK],
            i_b: [TexelOffset::default(); CHUNK],
            f_f: [0.0; CHUNK],
            f_b: [0.0; CHUNK],
            tau: [0.0; CHUNK],
            sum: [f32x4::ZERO; CHUNK],
        };
        crate::simd::for_blocks(
            segs,
            out,
            #[inline(always)]
            |s, o| self.block::<NEAREST>(s, o, &mut scratch, pairs),
            #[inline(always)]
            |s| self.integrate_f32(s.sf, s.sb, s.l),
        );
    }

    /// One block of [`CHUNK`] segments through the stages (fixed trip counts, so the
    /// loops carry no per-segment iterator bookkeeping); `NEAREST`: stages 1 and 2 of the
    /// nearest lookups ([`Stein::coord_nearest`], [`Stein::ends_nearest`]).
    // Indexed loops on purpose: several arrays per segment index, constant trip counts.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn block<const NEAREST: bool>(
        &self,
        sc: &[Segment; CHUNK],
        oc: &mut [[f32; 4]; CHUNK],
        w: &mut Scratch,
        pairs: bool,
    ) {
        // Hoisted: the compiler reloaded the table pointer for every segment.
        let lut: &[Texel] = &self.lut;
        if NEAREST {
            for k in 0..CHUNK {
                w.i_f[k] = self.coord_nearest(sc[k].sf);
                w.i_b[k] = self.coord_nearest(sc[k].sb);
                w.tau[k] = sc[k].l;
            }
            for j in 0..CHUNK / 4 {
                for k in [4 * j, 4 * j + 1, 4 * j + 2, 4 * j + 3] {
                    (w.sum[k], w.tau[k]) = Self::ends_nearest(lut, w.i_f[k], w.i_b[k], w.tau[k]);
                }
            }
        } else {
            for k in 0..CHUNK {
                (w.i_f[k], w.f_f[k]) = self.coord(sc[k].sf);
                (w.i_b[k], w.f_b[k]) = self.coord(sc[k].sb);
                // Reading every field of the segment lets the loop vectorise without a
                // scalar epilogue (an interleaved group with a gap needs one).
                w.tau[k] = sc[k].l;
            }
            // Unrolled by four: the body is short enough that the loop counter was a tenth
            // of the instructions (a plain range: `step_by` kept a counter of its own).
            for j in 0..CHUNK / 4 {
                for k in [4 * j, 4 * j + 1, 4 * j + 2, 4 * j + 3] {
                    let (f, b) = ((w.i_f[k], w.f_f[k]), (w.i_b[k], w.f_b[k]));
                    (w.sum[k], w.tau[k]) = Self::ends(lut, f, b, w.tau[k]);
                }
            }
        }
        for t in w.tau.iter_mut() {
            *t = one_minus_exp_f32(*t);
        }
        #[cfg(target_arch = "x86_64")]
        if pairs {
            for j in 0..CHUNK / 2 {
                let (o, _) = oc[2 * j..].split_first_chunk_mut::<2>().expect("a pair");
                // SAFETY: `pairs` is true only where the CPU supports AVX2 and FMA
                // (`batch` checked), which is all `finish_pair` requires.
                #[allow(unsafe_code)]
                unsafe {
                    finish_pair(w, 2 * j, o)
                };
            }
        }
        if !pairs {
            for j in 0..CHUNK / 4 {
                for k in [4 * j, 4 * j + 1, 4 * j + 2, 4 * j + 3] {
                    oc[k] = finish(w.sum[k], w.tau[k]);
                }
            }
        }
    }
}

/// Stage 4 of [`Stein::block`] for segments `k` and `k + 1` on one 256-bit register: the
/// colour lanes times `α`, lane 3 replaced by `α` ([`finish`] per half, its bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn finish_pair(w: &Scratch, k: usize, out: &mut [[f32; 4]; 2]) {
    use std::arch::x86_64::*;
    let t = w.tau[k..].first_chunk::<2>().expect("a pair");
    let s = w.sum[k..].first_chunk::<2>().expect("a pair");
    // SAFETY: `t` is 8 readable bytes, `s` 32 and `out` 32 writable bytes; unaligned
    // loads and stores allowed.
    #[allow(unsafe_code)]
    unsafe {
        let x = _mm_castpd_ps(_mm_load_sd(t.as_ptr().cast::<f64>()));
        let a = _mm256_permutevar8x32_ps(
            _mm256_castps128_ps256(x),
            _mm256_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1),
        );
        let c = _mm256_mul_ps(_mm256_loadu_ps(s.as_ptr().cast::<f32>()), a);
        _mm256_storeu_ps(
            out.as_mut_ptr().cast::<f32>(),
            _mm256_blend_ps::<0x88>(c, a),
        );
    }
}

/// The byte offset of a texel in the table (`i·32`, `i ≤ mask`, the table's texel count
/// less one): what stage 1 stores, so that stage 2 addresses a texel with the offset alone
/// (`lut[i & mask]` cost a shift and an AND per lookup, a mask on the offset still the
/// AND). Its only constructor masks the index with the table's mask, so every value is a
/// texel's offset.
#[derive(Clone, Copy, Debug, Default)]
#[repr(transparent)]
struct TexelOffset(u32);

impl TexelOffset {
    /// Texel `i & mask` (`mask` = [`Stein::mask`], the texel count − 1).
    #[inline(always)]
    fn new(i: u32, mask: u32) -> Self {
        TexelOffset((i & mask) * std::mem::size_of::<Texel>() as u32)
    }
}

/// The texel at `off`.
#[inline(always)]
fn texel_at(lut: &[Texel], off: TexelOffset) -> &Texel {
    debug_assert!((off.0 as usize) < std::mem::size_of_val(lut));
    // SAFETY: `TexelOffset::new` is the only constructor, called with the `mask` of the
    // `Stein` whose `lut` this is (`Stein::coord`; `lut.len() == mask + 1`): `off.0` is
    // `i·32` with `i < lut.len()`, the start of one of the table's texels (32-byte aligned,
    // as the table is), which the shared borrow of `lut` keeps alive.
    #[allow(unsafe_code)]
    unsafe {
        &*lut.as_ptr().byte_add(off.0 as usize)
    }
}

/// Per-block intermediate values of [`Stein::batch`] (about 2.5 KiB, in L1).
struct Scratch {
    i_f: [TexelOffset; CHUNK],
    i_b: [TexelOffset; CHUNK],
    f_f: [f32; CHUNK],
    f_b: [f32; CHUNK],
    /// `l` after stage 1, `τ` after stage 2, `α` after stage 3.
    tau: [f32; CHUNK],
    sum: [f32x4; CHUNK],
}

/// Segments per block of the staged batch.
const CHUNK: usize = 64;

/// `[α·(r_f + r_b)/2, …, α]` from the end means and the opacity, as `mean·α` (the former
/// `(sum·½)·α` to the bit): the mean colour is at most 1, so the product never exceeds `α`
/// (`sum·(α/2)` did, by one subnormal ulp, where `α/2` rounded up).
#[inline(always)]
fn finish(sum: f32x4, a: f32) -> [f32; 4] {
    crate::simd::scale_rgb_with_alpha(sum, a, a)
}

/// [`Stein::batch`] for [`crate::simd::dispatch`].
struct SteinKernel<'a>(&'a Stein);

impl crate::simd::BatchKernel for SteinKernel<'_> {
    #[inline(always)]
    fn run(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        self.0.batch(segs, out)
    }
}

impl SegmentMethod for Stein {
    /// The definition in f64, straight from the TF (no table): what the f32 table path
    /// approximates.
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        let (cf, cb) = (self.tf.color_at(sf), self.tf.color_at(sb));
        let a = -(-(l * 0.5 * (self.tf.extinction_at(sf) + self.tf.extinction_at(sb)))).exp_m1();
        // (mean colour)·α, never above α (see `finish`).
        Rgba::new(
            (0.5 * (cf[0] + cb[0])) * a,
            (0.5 * (cf[1] + cb[1])) * a,
            (0.5 * (cf[2] + cb[2])) * a,
            a,
        )
    }

    #[inline(always)]
    fn integrate_f32(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        let (sum, tau) = match self.filter {
            SteinFilter::Linear => Self::ends(&self.lut, self.coord(sf), self.coord(sb), l),
            SteinFilter::Nearest => {
                Self::ends_nearest(&self.lut, self.coord_nearest(sf), self.coord_nearest(sb), l)
            }
        };
        finish(sum, one_minus_exp_f32(tau))
    }

    fn integrate_batch(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        crate::simd::dispatch(&SteinKernel(self), segs, out)
    }
}
