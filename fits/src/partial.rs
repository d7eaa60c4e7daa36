//! `partial`: partial pre-integration (Moreland & Angel 2004; SPEC §2).
//!
//! Per piece exactly as [`crate::analytic`] (same split at every knot, same linear cells,
//! same front-to-back composition), but `Ψ(p, q)` is looked up instead of evaluated: a
//! TF-independent 2D table over the piece's front and back optical depths `p = ρf·l`,
//! `q = ρb·l`, each axis mapped by `γ = x/(1+x) ∈ [0, 1)`, bilinear lookup. The table has
//! `spec.n_scalar` nodes per axis at `γ = i/(n−1)` (node `n−1` is `γ = 1`, infinite depth,
//! where `Ψ = 0`), is built with the closed form [`crate::special::psi`] in f64, rounded to
//! f32 and then quantised to `spec.precision` by
//! [`crate::tables::precision::quantize_channel`], as an `n × n` one-channel texture (front
//! depth fastest) would hold it.
//!
//! The piece's opacity `α = 1 − ζ = 1 − e^{−(p+q)/2}` is computed exactly, as Moreland &
//! Angel do; the front weight `1 − Ψ` from the table is clamped to `[0, α]` (where the true
//! value lies) and the back weight is `α − front` (`= Ψ − ζ`), so both stay non-negative and
//! `0 ≤ C ≤ α` holds under table and quantisation error. The opacity is therefore exact;
//! all of the method's error is in the colour. That holds for the f64 `integrate`; the f32
//! paths (`integrate_f32` and the batch, whose results are f32) take each piece's
//! `1 − e^{−τ}` in f32 ([`alpha_and_transmittance_f32`], within one f32 ulp of 1 of the
//! exact value, under the f32 result's own rounding) and the segment's as the pieces'
//! composed front to back, `Σ T·α_piece`, beside the colour (`ALPHA_COMPOSED` of
//! `analytic.rs`; no `Στ`, no series).
//!
//! **Structure.** `analytic`'s three stages with another stage 2: the split into pieces
//! and the composition are [`Analytic`]'s (`Analytic::eval_with` per segment,
//! `Analytic::batch_with` per block of the batch, over `analytic`'s structure of arrays
//! of pieces); stage 2 is [`PsiTable::weights`] (f64) or [`PsiTable::weights_f32`] (the
//! f32 paths): `α, ζ` from [`crate::special::alpha_and_transmittance`] or
//! [`alpha_and_transmittance_f32`], the texel coordinates
//! ([`PsiTable::coord`]), the bilinear fetch ([`PsiTable::fetch`]) and
//! [`finish_weights`]. Where the CPU has AVX2 and FMA the batch runs these steps as two
//! hand-written loops: `τ`, `α` and `ζ` eight pieces a register (`alpha_zeta_lanes`,
//! `fastmath::one_minus_exp_lanes`), then four a register the coordinates, the
//! fetch (each cell's four texels one 16-byte read, widened and transposed) and the
//! weights (`stage2_lanes`); elsewhere as four portable loops over all pieces of a block: `τ` and
//! the coordinates; `α` and `ζ`; both branch-free (⌊x⌋ by the 1.5·2^52 trick, the index
//! from the mantissa bits, no libm); the fetch, scalar (LLVM's cost model rejects gathers
//! there); the clamp and weights. The same functions in the same order per piece, and no
//! fused multiply-add, so the batch gives `integrate_f32`'s bits. Speed on one core (`segment_speed partial`, this project's 2-core Xeon VM):
//! 20.8 M segments/s with the per-segment loop, 40 M/s staged, on both bench
//! streams (`analytic`: 24.6 M/s).

use crate::analytic::{ALPHA_COMPOSED, Analytic, PIECES, Pieces, clamp_colour};
use crate::fastmath::one_minus_exp_f32;
#[cfg(target_arch = "x86_64")]
use crate::fastmath::{ExpLanes, one_minus_exp_lanes};
use crate::methods::precision_bytes;
use crate::segment::{Rgba, Segment, SegmentMethod};
use crate::special::{PieceWeights, ROUND_MAGIC, alpha_and_transmittance, floor_small, psi};
use crate::tables::precision::{hw_u8_cell, lerp_u8, quantize_channel};
use crate::tables::{Precision, TableError, TableSpec};
use crate::tf::TransferFunction;

/// The TF-independent `Ψ` table: `n × n` texels over `(γ(p), γ(q))`.
#[derive(Clone, Debug)]
pub struct PsiTable {
    n: usize,
    /// `n − 1` as f64: the scale from `γ` to texel coordinates.
    scale: f64,
    /// The texels; [`PsiTable::fetch`] reads its cell's `a, b` (row `j`) and `c, d` (row
    /// `j + 1`) here.
    texels: Vec<f32>,
    /// The texels by column, each with the one above it: `pairs[2k..2k + 2]` = texels `k`
    /// and `k + n` (0 past the last row), so a cell's four texels are one 16-byte read at
    /// `2·r0` (`[a, c, b, d]`), the batch's AVX2 fetch (`stage2_lanes`). 512 KiB at 256²;
    /// a table of each cell's `[a, b − a, c, d − c]` in f64 (one 32-byte read) took 2 MiB,
    /// four times L2, and reading `texels` (two 8-byte reads a cell, 1 KiB apart) touched
    /// two cache lines a cell.
    pairs: Vec<f32>,
    precision: Precision,
}

impl PsiTable {
    /// Builds the table with `n ≥ 2` nodes per axis, stored at `precision` (normalised
    /// per `normalize`, which for `Ψ ∈ [0, 1]` changes nothing but the rounding of the
    /// scale).
    pub fn build(n: usize, precision: Precision, normalize: bool) -> Result<Self, TableError> {
        if n < 2 {
            return Err(TableError::BadOption(format!(
                "partial: n_scalar = {n}; the Ψ table needs at least 2 nodes per axis"
            )));
        }
        let depth = |i: usize| -> f64 {
            let g = i as f64 / (n - 1) as f64;
            if i == n - 1 {
                f64::INFINITY
            } else {
                g / (1.0 - g)
            }
        };
        let mut texels = Vec::with_capacity(n * n);
        for j in 0..n {
            let q = depth(j);
            for i in 0..n {
                let p = depth(i);
                let v = if p.is_infinite() || q.is_infinite() {
                    0.0
                } else {
                    psi(p, q)
                };
                texels.push(v as f32);
            }
        }
        quantize_channel(&mut texels, precision, normalize);
        let pairs = (0..n * n)
            .flat_map(|k| [texels[k], texels.get(k + n).copied().unwrap_or(0.0)])
            .collect();
        Ok(PsiTable {
            n,
            scale: (n - 1) as f64,
            texels,
            pairs,
            precision,
        })
    }

    /// Nodes per axis.
    pub fn size(&self) -> usize {
        self.n
    }

    /// The storage precision of the texels.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// The stored texels, row-major with the front depth fastest.
    pub fn texels(&self) -> &[f32] {
        &self.texels
    }

    /// Bytes the table occupies as a one-channel texture of its precision.
    pub fn memory_bytes(&self) -> usize {
        self.n * self.n * precision_bytes(self.precision)
    }

    /// Bilinear lookup of `Ψ(p, q)` for depths `p, q ≥ 0` (NaN for an infinite or NaN
    /// depth): [`PsiTable::fetch`] at [`PsiTable::coord`].
    #[inline(always)]
    pub fn lookup(&self, p: f64, q: f64) -> f64 {
        let (r0, fx, fy) = self.coord(p, q);
        self.fetch(r0, fx, fy)
    }

    /// The texel coordinates of depths `p, q ≥ 0`: the index of the lower-left texel of
    /// the cell, and the fractions within the cell along the front and back depth axes.
    ///
    /// Branch-free, so that the batch's loop over pieces vectorises: `⌊x⌋` is taken with
    /// the 1.5·2^52 rounding trick rather than a saturating float-to-int conversion, and
    /// the index comes from the low mantissa bits. An infinite or NaN depth gives a NaN
    /// coordinate, which selects the last cell (so the index stays in range) and keeps
    /// the NaN in its fraction.
    #[inline(always)]
    pub fn coord(&self, p: f64, q: f64) -> (usize, f64, f64) {
        let x = p / (1.0 + p) * self.scale;
        let y = q / (1.0 + q) * self.scale;
        // ⌊x⌋ (x ≥ 0), clamped to the last cell, `n − 2`.
        let last = self.scale - 1.0;
        let cell = |x: f64| {
            let fl = floor_small(x);
            if fl < last { fl } else { last }
        };
        let (i, j) = (cell(x), cell(y));
        let r0 = (j * (self.scale + 1.0) + i + ROUND_MAGIC).to_bits() - ROUND_MAGIC.to_bits();
        (r0 as usize, x - i, y - j)
    }

    /// The bilinear interpolation in the cell whose lower-left texel is `r0`, at fractions
    /// `fx`, `fy` (from [`PsiTable::coord`]).
    #[inline(always)]
    pub fn fetch(&self, r0: usize, fx: f64, fy: f64) -> f64 {
        let n = self.n;
        // The cell's texels: `r0 ≤ (n − 2)·(n + 1)`, so `r0 + n + 1 < n²`.
        let t = &self.texels[r0..r0 + n + 2];
        let (a, b, c, d) = (t[0] as f64, t[1] as f64, t[n] as f64, t[n + 1] as f64);
        let lo = a + (b - a) * fx;
        let hi = c + (d - c) * fx;
        lo + (hi - lo) * fy
    }

    /// `Ψ` at texel coordinates `(x, y)` (`γ·(n − 1)` per axis, as [`PsiTable::coord`]
    /// computes them) filtered as a sampler filters an R8Unorm texture in hardware, by
    /// lavapipe's rule (`renderers::gpu::filter_probe`): the cell and the 8-bit weight of
    /// the shader's coordinate `(x + ½)/n` per axis ([`hw_u8_cell`]: clamped to the edge
    /// texels, weights rounded half to even to 1/256), each lerp of the stored 8-bit levels
    /// rounded to 8 bits, along the front depth first. The table's u8 texels are levels
    /// `q/255` (stored without scale or bias), so the level is `round(255·v)`. Meaningful
    /// for u8 tables only ([`Partial::with_hardware_filter_u8`]); `partial.wgsl` with
    /// `partial_fetch_hardware.wgsl` samples this way on the GPU.
    pub fn fetch_hw_u8(&self, x: f32, y: f32) -> f64 {
        let (i, wx) = hw_u8_cell(x, self.n);
        let (j, wy) = hw_u8_cell(y, self.n);
        let q = |i: usize, j: usize| (self.texels[j * self.n + i] * 255.0).round() as i64;
        let r = lerp_u8(
            lerp_u8(q(i, j), q(i + 1, j), wx),
            lerp_u8(q(i, j + 1), q(i + 1, j + 1), wx),
            wy,
        );
        r as f64 / 255.0
    }

    /// [`PsiTable::weights`] with `Ψ` from the emulated hardware filtering
    /// ([`PsiTable::fetch_hw_u8`]) at the f32 texel coordinates of `p`, `q`.
    #[inline]
    pub fn weights_hw_u8(&self, p: f64, q: f64) -> PieceWeights {
        let (alpha, zeta) = alpha_and_transmittance(0.5 * (p + q));
        let x = (p / (1.0 + p) * self.scale) as f32;
        let y = (q / (1.0 + q) * self.scale) as f32;
        finish_weights(self.fetch_hw_u8(x, y), alpha, zeta)
    }

    /// The piece weights with `Ψ` from the table (see the module documentation), the
    /// per-segment path's stage 2: [`alpha_and_transmittance`], [`PsiTable::lookup`],
    /// [`finish_weights`], as the batch runs them in its loops.
    #[inline(always)]
    pub fn weights(&self, p: f64, q: f64) -> PieceWeights {
        let (alpha, zeta) = alpha_and_transmittance(0.5 * (p + q));
        finish_weights(self.lookup(p, q), alpha, zeta)
    }

    /// [`PsiTable::weights`] with the f32 paths' opacity ([`alpha_and_transmittance_f32`]):
    /// the per-segment f32 path's stage 2, as the batch runs it in its loops.
    #[inline(always)]
    pub fn weights_f32(&self, p: f64, q: f64) -> PieceWeights {
        let (alpha, zeta) = alpha_and_transmittance_f32(0.5 * (p + q));
        finish_weights(self.lookup(p, q), alpha, zeta)
    }
}

/// A piece's `(α, ζ)` on the f32 paths (`integrate_f32` and the batch: what the renderers
/// and `integrate --render-path` give, whose results are f32): `α = 1 − e^{−τ}` by
/// [`one_minus_exp_f32`] of `τ` rounded to f32 (4.6e-8 absolute, 1.6e-7 relative for thin
/// pieces; NaN gives 0), widened, and `ζ = 1 − α` in f64. The f64 `integrate` keeps
/// [`alpha_and_transmittance`], exact to f64. Eight pieces a register on AVX2
/// (`alpha_zeta_lanes`) where the f64 pair took four, with a 13-term series and a 12-term
/// `exp` per lane: issue 10 goal 1, callgrind `STREAM=peer REPS=1 segment_speed partial`
/// (see ARCHITECTURE.md). The difference to the f64 path is under the f32 result's own
/// rounding (test `partial_f32_path_against_its_f64_integrate`).
#[inline(always)]
pub fn alpha_and_transmittance_f32(tau: f64) -> (f64, f64) {
    let a = one_minus_exp_f32(tau as f32) as f64;
    (a, 1.0 - a)
}

/// The weights from the looked-up `Ψ` and the exact `α`, `ζ`: the front weight `1 − Ψ`
/// clamped to `[0, α]` (with `f64::clamp`'s operations, but no panic on a NaN `α` from
/// NaN depths), the back weight `α − front`.
#[inline(always)]
pub fn finish_weights(psi: f64, alpha: f64, zeta: f64) -> PieceWeights {
    let front = 1.0 - psi;
    let front = if front < 0.0 { 0.0 } else { front };
    let front = if front > alpha { alpha } else { front };
    PieceWeights {
        front,
        back: alpha - front,
        transmittance: zeta,
    }
}

/// Partial pre-integration for one TF.
#[derive(Clone, Debug)]
pub struct Partial {
    pieces: Analytic,
    table: PsiTable,
    /// Emulate the sampler's 8-bit hardware filtering of a u8 Ψ table
    /// ([`Partial::with_hardware_filter_u8`]).
    hw_u8: bool,
}

impl Partial {
    /// For `tf`; the Ψ table's size (`spec.n_scalar` per axis) and precision
    /// (`spec.precision`, `spec.normalize`) come from `spec`.
    pub fn new(tf: &TransferFunction, spec: &TableSpec) -> Result<Self, TableError> {
        Ok(Partial {
            pieces: Analytic::new(tf),
            table: PsiTable::build(spec.n_scalar, spec.precision, spec.normalize)?,
            hw_u8: false,
        })
    }

    /// With `true` and a u8 Ψ table, each piece's `Ψ` is filtered as a sampler filters
    /// the R8Unorm texture in hardware (the GPU renderer's `--gpu-filter hardware`),
    /// by lavapipe's rule ([`PsiTable::fetch_hw_u8`]), instead of the f64 bilinear lookup.
    /// One segment at a time (no batch kernel); other precisions (which the sampler
    /// filters in f32, as the plain lookup does up to rounding) are unchanged.
    pub fn with_hardware_filter_u8(mut self, on: bool) -> Self {
        self.hw_u8 = on && self.table.precision == Precision::U8;
        self
    }

    /// True when the lookup emulates hardware u8 filtering.
    pub fn emulates_hardware_filter_u8(&self) -> bool {
        self.hw_u8
    }

    /// The Ψ table.
    pub fn table(&self) -> &PsiTable {
        &self.table
    }

    /// The transfer function.
    pub fn tf(&self) -> &TransferFunction {
        self.pieces.tf()
    }

    /// Bytes of table memory, as a texture of the table's precision (`n² ×` bytes per
    /// texel; 256 KiB at the default 256², f32).
    pub fn memory_bytes(&self) -> usize {
        self.table.memory_bytes()
    }

    #[inline(always)]
    fn eval(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        if self.hw_u8 {
            return self.eval_hw_u8(sf, sb, l);
        }
        self.pieces
            .eval_with(sf, sb, l, |p, q| self.table.weights(p, q))
    }

    #[inline(never)]
    fn eval_hw_u8(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        self.pieces
            .eval_with(sf, sb, l, |p, q| self.table.weights_hw_u8(p, q))
    }
}

impl SegmentMethod for Partial {
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        self.eval(sf, sb, l)
    }

    /// The f64 method's split, table and composition with the f32 paths' opacity
    /// ([`alpha_and_transmittance_f32`] per piece, the segment's composed from the pieces':
    /// `ALPHA_COMPOSED`), the colour at most `α` (`analytic`'s `clamp_colour`, as that
    /// mode's batch ends), rounded to f32; the emulated u8 filtering as
    /// [`SegmentMethod::integrate`], rounded.
    #[inline]
    fn integrate_f32(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        let (sf, sb, l) = (sf as f64, sb as f64, l as f64);
        if self.hw_u8 {
            return self.eval_hw_u8(sf, sb, l).to_f32();
        }
        clamp_colour(
            self.pieces
                .eval_with_alpha::<ALPHA_COMPOSED>(sf, sb, l, |p, q| self.table.weights_f32(p, q)),
        )
        .to_f32()
    }

    fn integrate_batch(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        if self.hw_u8 {
            for (s, o) in segs.iter().zip(out.iter_mut()) {
                *o = self.integrate_f32(s.sf, s.sb, s.l);
            }
            return;
        }
        self.pieces
            .staged_batch(&PartialKernel(self), segs, out, |s| {
                self.integrate_f32(s.sf, s.sb, s.l)
            })
    }
}

/// `partial`'s staged batch for [`crate::simd::dispatch`]: `analytic`'s split and
/// composition ([`Analytic::batch_with`]) with [`stage2`].
struct PartialKernel<'a>(&'a Partial);

impl crate::simd::BatchKernel for PartialKernel<'_> {
    #[inline(always)]
    fn run(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        let table = &self.0.table;
        let mut sc = Scratch::boxed();
        self.0.pieces.batch_with::<ALPHA_COMPOSED>(
            segs,
            out,
            #[inline(always)]
            |pc, n| stage2(table, pc, &mut sc, n, true),
        )
    }
}

/// The constants of [`stage2_lanes`] and [`alpha_zeta_lanes`], each in four lanes, read
/// from memory at run time: as compile-time constants LLVM broadcast each one into a
/// register before its use (more constants than registers: 25 broadcasts and 15 register
/// moves a vector of four pieces in the f64 `α`/`ζ` loop this crate had); read from here,
/// each is a memory operand of its multiply or add.
#[repr(C, align(32))]
struct LaneConsts {
    /// The 1.5·2^52 rounding constant of `floor_small`.
    magic: [f64; 4],
    one: [f64; 4],
    half: [f64; 4],
}

impl LaneConsts {
    fn new() -> Self {
        let splat = |x: f64| [x; 4];
        LaneConsts {
            magic: splat(ROUND_MAGIC),
            one: splat(1.0),
            half: splat(0.5),
        }
    }
}

/// `τ = (p + q)/2` and [`alpha_and_transmittance_f32`] for pieces `0..n8` (`n8` a multiple
/// of 8, `≤ PIECES`), eight a register: `τ` in f64 four lanes at a time (as the scalar
/// code), rounded to f32 (`vcvtpd2ps`, round to nearest as `as f32`), `1 − e^{−τ}` by
/// [`one_minus_exp_lanes`] (each lane [`one_minus_exp_f32`]'s operations), widened
/// (`vcvtps2pd`, exact) and `ζ = 1 − α` in f64: the scalar function's bits (test
/// `alpha_zeta_lanes_equal_alpha_and_transmittance_f32`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn alpha_zeta_lanes(pc: &mut Pieces, sc: &mut Scratch, n8: usize) {
    use std::arch::x86_64::*;
    static EXP: ExpLanes = ExpLanes::new();
    let n8 = n8.min(PIECES);
    let c = &*sc.consts;
    // SAFETY (`ld`, `st`): this function is compiled for `avx2,fma` and runs only where
    // its caller checked the CPU has them, which covers `load4`/`store4`'s AVX contract.
    #[allow(unsafe_code)]
    let ld = |v: &[f64]| unsafe { crate::simd::load4(v.try_into().expect("4 lanes")) };
    // SAFETY: as for `ld`.
    #[allow(unsafe_code)]
    let st = |v: &mut [f64], x| unsafe { crate::simd::store4(v, x) };
    let mut k = 0;
    while k + 8 <= n8 {
        let (h, m) = (k + 4, k + 8);
        let half = ld(&c.half);
        let t0 = _mm256_mul_pd(half, _mm256_add_pd(ld(&pc.p[k..h]), ld(&pc.q[k..h])));
        let t1 = _mm256_mul_pd(half, _mm256_add_pd(ld(&pc.p[h..m]), ld(&pc.q[h..m])));
        st(&mut pc.tau[k..h], t0);
        st(&mut pc.tau[h..m], t1);
        let x = _mm256_set_m128(_mm256_cvtpd_ps(t1), _mm256_cvtpd_ps(t0));
        let a = one_minus_exp_lanes(x, crate::simd::opaque(&EXP));
        let a0 = _mm256_cvtps_pd(_mm256_castps256_ps128(a));
        let a1 = _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(a));
        let one = ld(&c.one);
        st(&mut sc.alpha[k..h], a0);
        st(&mut sc.alpha[h..m], a1);
        st(&mut sc.zeta[k..h], _mm256_sub_pd(one, a0));
        st(&mut sc.zeta[h..m], _mm256_sub_pd(one, a1));
        k = m;
    }
}

/// Stage 2 scratch of the batch, per piece.
struct Scratch {
    alpha: [f64; PIECES],
    zeta: [f64; PIECES],
    r0: [usize; PIECES],
    fx: [f64; PIECES],
    fy: [f64; PIECES],
    psi: [f64; PIECES],
    consts: Box<LaneConsts>,
}

impl Scratch {
    fn boxed() -> Box<Self> {
        Box::new(Scratch {
            alpha: [0.0; PIECES],
            zeta: [0.0; PIECES],
            r0: [0; PIECES],
            fx: [0.0; PIECES],
            fy: [0.0; PIECES],
            psi: [0.0; PIECES],
            consts: Box::new(LaneConsts::new()),
        })
    }
}

/// Stage 2 of the batch on the first `n` pieces of `pc`: `τ` and [`PsiTable::weights_f32`]'s
/// steps. Where the CPU has AVX2 and FMA (`vector`, [`crate::simd::avx2_fma`]), two loops
/// to whole vectors (the lanes past `n` hold stale, harmless inputs and their results
/// are never read): `τ`, `α` and `ζ` eight pieces a register ([`alpha_zeta_lanes`]), then
/// [`stage2_lanes`], the coordinates, the fetch and the weights four pieces a register.
/// Else the portable loops:
/// `τ` and the texel coordinates; `α` and `ζ` (both branch-free; apart, because together
/// the loop held more constants than registers: callgrind `STREAM=peer segment_speed
/// partial`, spiky 729.7 → 724.9 instructions a segment, with the bound on `n`); the texel
/// reads and bilinear interpolation (scalar: LLVM's cost model rejects gathers here); the
/// weights. The same operations per piece either way, so the same bits.
#[inline(always)]
fn stage2(table: &PsiTable, pc: &mut Pieces, sc: &mut Scratch, n: usize, vector: bool) {
    // `i < n ≤ PIECES`: no access below is bounds-checked.
    let n = n.min(PIECES);
    #[cfg(target_arch = "x86_64")]
    if vector && crate::simd::avx2_fma() {
        // Whole vectors: `PIECES` is a multiple of 4.
        let n4 = n.next_multiple_of(4).min(PIECES);
        // SAFETY: the CPU has AVX2 and FMA (checked just above).
        #[allow(unsafe_code)]
        unsafe {
            alpha_zeta_lanes(pc, sc, n.next_multiple_of(8).min(PIECES));
            stage2_lanes(table, pc, sc, n4)
        };
        return;
    }
    let _ = vector;
    for i in 0..n {
        let (p, q) = (pc.p[i], pc.q[i]);
        pc.tau[i] = 0.5 * (p + q);
        (sc.r0[i], sc.fx[i], sc.fy[i]) = table.coord(p, q);
    }
    // Apart from the coordinates: together, the loop held more constants than registers
    // and reloaded them.
    for i in 0..n {
        (sc.alpha[i], sc.zeta[i]) = alpha_and_transmittance_f32(pc.tau[i]);
    }
    for i in 0..n {
        sc.psi[i] = table.fetch(sc.r0[i], sc.fx[i], sc.fy[i]);
    }
    for i in 0..n {
        pc.w[i] = finish_weights(sc.psi[i], sc.alpha[i], sc.zeta[i]);
    }
}

/// [`PsiTable::coord`], [`PsiTable::fetch`] and [`finish_weights`] for pieces `0..n4`
/// (`n4` a multiple of 4, `≤ PIECES`), four a register: the coordinates as `coord`
/// computes them per lane; each cell's texels `[a, c, b, d]` one 16-byte read from
/// `pairs`, widened to f64 (exact) and the four transposed (four unpacks, four lane
/// permutes), `b − a` and `d − c` and the bilinear interpolation per
/// lane as `fetch` computes them; the weights' clamps as `vmaxpd`/`vminpd` with the
/// operands in the order that gives `finish_weights`' result for `−0` and NaN; the
/// weights interleaved into `pc.w`.
/// The same operations per lane, no fused multiply-add, so the same bits. The scalar
/// fetch was 19 instructions a piece (a bounds check, the table's address reloaded).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn stage2_lanes(table: &PsiTable, pc: &mut Pieces, sc: &Scratch, n4: usize) {
    use std::arch::x86_64::*;
    let n4 = n4.min(PIECES);
    // The constants from `LaneConsts` (memory operands, as in `alpha_zeta_lanes`).
    let c = &*sc.consts;
    // SAFETY (`ld`, `st`): this function is compiled for `avx2,fma` and runs only where
    // its caller checked the CPU has them, which covers `load4`/`store4`'s AVX contract.
    #[allow(unsafe_code)]
    let ld = |v: &[f64; 4]| unsafe { crate::simd::load4(v) };
    let one = ld(&c.one);
    let zero = _mm256_setzero_pd();
    let scale = _mm256_set1_pd(table.scale);
    let row = _mm256_set1_pd(table.scale + 1.0);
    let last = _mm256_set1_pd(table.scale - 1.0);
    let magic = ld(&c.magic);
    let magic_bits = _mm256_castpd_si256(magic);
    // `floor_small` per lane: the nearest integer, less one where that rounded up.
    let floor = |x: __m256d| {
        let r = _mm256_sub_pd(_mm256_add_pd(x, magic), magic);
        let up = _mm256_cmp_pd::<_CMP_GT_OQ>(r, x);
        _mm256_blendv_pd(r, _mm256_sub_pd(r, one), up)
    };
    // `if fl < last { fl } else { last }`: `vminpd` returns its second operand unless the
    // first is less (NaN selects `last`).
    let cell = |x: __m256d| _mm256_min_pd(floor(x), last);
    // The largest lower-left index `r` whose four `pairs` values at `2r` are in the table
    // (`pairs` holds `2n² ≥ 8` values): the cells' indices are at most `(n − 2)·(n + 1)`,
    // below it; clamped to it in f64 (plus the rounding constant) so that the reads need
    // no bounds check (which took four instructions a piece).
    let pairs = &table.pairs[..];
    let lim = pairs.len() / 2 - 2;
    let lim_magic = _mm256_set1_pd(lim as f64 + ROUND_MAGIC);
    let base = pairs.as_ptr();
    let mut k = 0;
    while k + 4 <= n4 {
        let load = |a: &[f64; PIECES]| -> __m256d {
            let v: &[f64; 4] = a[k..k + 4].try_into().expect("4 lanes");
            // SAFETY: `v` is 32 readable bytes; unaligned load allowed.
            #[allow(unsafe_code)]
            unsafe {
                _mm256_loadu_pd(v.as_ptr())
            }
        };
        let (p, q) = (load(&pc.p), load(&pc.q));
        let x = _mm256_mul_pd(_mm256_div_pd(p, _mm256_add_pd(one, p)), scale);
        let y = _mm256_mul_pd(_mm256_div_pd(q, _mm256_add_pd(one, q)), scale);
        let (i, j) = (cell(x), cell(y));
        let r0 = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(j, row), i), magic);
        // Into `[0, lim]` (a no-op on the cells' indices; `vmaxpd` gives its second
        // operand for NaN, which `i`, `j` never are).
        let r0 = _mm256_min_pd(_mm256_max_pd(r0, magic), lim_magic);
        let r0 = _mm256_sub_epi64(_mm256_castpd_si256(r0), magic_bits);
        let (fx, fy) = (_mm256_sub_pd(x, i), _mm256_sub_pd(y, j));
        let mut idx = [0u64; 4];
        // SAFETY: `idx` is 32 writable bytes; unaligned store allowed.
        #[allow(unsafe_code)]
        unsafe {
            _mm256_storeu_si256(idx.as_mut_ptr().cast(), r0)
        };
        // Each cell's texels `[a, b, c, d]` in f64.
        let rows = idx.map(|r| {
            // SAFETY: `r ≤ lim` (the clamp above), so `pairs[2r..2r + 4]` is inside
            // `pairs`: 16 readable bytes; `vcvtps2pd` from memory needs no alignment.
            #[allow(unsafe_code)]
            unsafe {
                _mm256_cvtps_pd(_mm_loadu_ps(base.add(2 * r as usize)))
            }
        });
        // Transpose: lanes of `a`, `b`, `c`, `d` across the four pieces.
        let t0 = _mm256_unpacklo_pd(rows[0], rows[1]); // a0 a1 b0 b1
        let t1 = _mm256_unpackhi_pd(rows[0], rows[1]); // c0 c1 d0 d1
        let t2 = _mm256_unpacklo_pd(rows[2], rows[3]);
        let t3 = _mm256_unpackhi_pd(rows[2], rows[3]);
        let a = _mm256_permute2f128_pd::<0x20>(t0, t2);
        let c = _mm256_permute2f128_pd::<0x20>(t1, t3);
        let ba = _mm256_sub_pd(_mm256_permute2f128_pd::<0x31>(t0, t2), a);
        let dc = _mm256_sub_pd(_mm256_permute2f128_pd::<0x31>(t1, t3), c);
        let lo = _mm256_add_pd(a, _mm256_mul_pd(ba, fx));
        let hi = _mm256_add_pd(c, _mm256_mul_pd(dc, fx));
        let psi = _mm256_add_pd(lo, _mm256_mul_pd(_mm256_sub_pd(hi, lo), fy));
        // `finish_weights`: `front < 0 → 0` is `max(0, front)` (`vmaxpd` returns its second
        // operand unless the first is greater: −0 and NaN kept), `front > α → α` is
        // `min(α, front)` (NaN `α` keeps `front`).
        let (alpha, zeta) = (load(&sc.alpha), load(&sc.zeta));
        let front = _mm256_sub_pd(one, psi);
        let front = _mm256_max_pd(zero, front);
        let front = _mm256_min_pd(alpha, front);
        let back = _mm256_sub_pd(alpha, front);
        // Interleave into `w[k..k + 4]` (`front, back, transmittance` each): 12 f64,
        // [f0 b0 z0 f1] [b1 z1 f2 b2] [z2 f3 b3 z3].
        let fb = _mm256_unpacklo_pd(front, back); // f0 b0 | f2 b2
        let zf = _mm256_blend_pd::<0b1010>(zeta, front); // z0 f1 | z2 f3
        let bz = _mm256_unpackhi_pd(back, zeta); // b1 z1 | b3 z3
        let out = [
            _mm256_permute2f128_pd::<0x20>(fb, zf),
            _mm256_blend_pd::<0b1100>(bz, fb),
            _mm256_permute2f128_pd::<0x31>(zf, bz),
        ];
        // Straight into the weights (through a buffer and a copy per field: callgrind
        // `STREAM=peer segment_speed partial` spiky 511.0 → 507.8 a segment).
        let w: &mut [PieceWeights; 4] = (&mut pc.w[k..k + 4]).try_into().expect("4 lanes");
        let dst = w.as_mut_ptr().cast::<f64>();
        for (m, o) in out.into_iter().enumerate() {
            // SAFETY: `PieceWeights` is `repr(C)`, three f64 without padding, so `w` is 12
            // contiguous writable f64 and `dst + 4m` (`m < 3`) starts four of them;
            // unaligned stores allowed.
            #[allow(unsafe_code)]
            unsafe {
                _mm256_storeu_pd(dst.add(4 * m), o)
            };
        }
        k += 4;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Largest RGBA difference, over `analytic`'s bit-test segments, between `partial` with
    /// the emulated 8-bit hardware filtering of a 64² u8 Ψ table and its bilinear lookup:
    /// measured 2.47e-3 (under one 8-bit level, 3.9e-3); bound: measured × 2 (a swapped
    /// weight or axis in the emulation moves it by tens of levels).
    const HW_U8_SEGMENT_MAX: f64 = 5e-3;
    use crate::analytic::tests::{assert_batch_bits, bit_test_tfs};

    /// Worst absolute error of [`alpha_and_transmittance_f32`]'s `α` against the f64 one:
    /// measured 6.0e-8 (half an f32 ulp of 1 plus `one_minus_exp_f32`'s own 4.6e-8 at most);
    /// bound one f32 ulp of 1 (2⁻²³ ≈ 1.19e-7). A wrong constant or lane moves it by orders.
    const F32_ALPHA_ABS: f64 = 1.2e-7;
    /// Worst relative error of that `α` below `τ = ¼` (thin pieces, where an absolute bound
    /// says nothing): measured 1.6e-7; bound measured × 1.85 (`one_minus_exp_f32`'s own
    /// unit-test bound, 3e-7: what it promises, widened to f64 exactly).
    const F32_ALPHA_REL: f64 = 3e-7;
    use crate::simd::BatchKernel;

    /// The batch gives `integrate_f32`'s bits on `analytic`'s test TFs and segments, for
    /// tables of the smallest and the default size and of limited precision.
    #[test]
    fn batch_equals_per_segment_bits_on_more_tfs() {
        let tables = [
            (256, Precision::F32),
            (2, Precision::F32),
            (3, Precision::U8),
            (64, Precision::F16),
            (256, Precision::U12),
        ];
        for tf in bit_test_tfs() {
            for (n, precision) in tables {
                let spec = TableSpec {
                    n_scalar: n,
                    precision,
                    ..TableSpec::default()
                };
                let m = Partial::new(&tf, &spec).unwrap();
                assert_batch_bits(
                    &tf,
                    |s, o| m.integrate_batch(s, o),
                    |s, o| PartialKernel(&m).run(s, o),
                    |s| m.integrate_f32(s.sf, s.sb, s.l),
                );
            }
        }
    }

    /// [`alpha_zeta_lanes`] gives [`alpha_and_transmittance_f32`]'s bits from thin to
    /// overflowing depths, beside f32's rounding steps and subnormals, and for ∞ and NaN.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn alpha_zeta_lanes_equal_alpha_and_transmittance_f32() {
        if !crate::simd::avx2_fma() {
            return;
        }
        let mut depths = vec![0.0, 5e-324, 1e-300, 1e-46, 1e-45, 1e-40, 1e-9, 0.1, 0.25];
        depths.extend([
            0.3, 0.34657359, 1.0, 2.5, 37.0, 86.9, 87.0, 87.1, 700.0, 746.5,
        ]);
        depths.extend([3.4e38, 3.5e38, 1e300, f64::MAX, f64::INFINITY, f64::NAN]);
        depths.extend((0..2000).map(|i| 1e-6 * 1.013f64.powi(i)));
        // Halfway between two f32 values (`as f32` and `vcvtpd2ps` both round to even).
        depths.extend((0..50).map(|i| {
            let f = 0.01f32 + i as f32 * 0.37;
            0.5 * (f as f64 + f32::from_bits(f.to_bits() + 1) as f64)
        }));
        let mut pc = Pieces::boxed();
        let mut sc = Scratch::boxed();
        for chunk in depths.chunks(PIECES) {
            let n = chunk.len();
            for (i, &d) in chunk.iter().enumerate() {
                // `τ = (p + q)/2` with `p ≠ q` where that is exact.
                (pc.p[i], pc.q[i]) = (0.5 * d, 1.5 * d);
            }
            // SAFETY: the CPU has AVX2 and FMA (checked above).
            #[allow(unsafe_code)]
            unsafe {
                alpha_zeta_lanes(&mut pc, &mut sc, n.next_multiple_of(8).min(PIECES))
            };
            for i in 0..n {
                let tau = 0.5 * (pc.p[i] + pc.q[i]);
                let (a, z) = alpha_and_transmittance_f32(tau);
                let same = |x: f64, y: f64| x.to_bits() == y.to_bits() || x.is_nan() && y.is_nan();
                assert!(same(pc.tau[i], tau), "τ {tau}");
                assert!(
                    same(sc.alpha[i], a),
                    "α at τ = {tau}: {} vs {a}",
                    sc.alpha[i]
                );
                assert!(same(sc.zeta[i], z), "ζ at τ = {tau}: {} vs {z}", sc.zeta[i]);
            }
        }
    }

    /// The f32 paths' `(α, ζ)` against the f64 `alpha_and_transmittance` over thin to
    /// opaque depths: `α` within [`F32_ALPHA_ABS`] absolutely and, below `τ = ¼`, within
    /// [`F32_ALPHA_REL`] relatively; `α + ζ = 1` to f64 rounding; NaN gives a transparent
    /// piece.
    #[test]
    fn alpha_and_transmittance_f32_accuracy() {
        let (mut abs, mut rel) = (0.0f64, 0.0f64);
        let mut tau = 1e-30f64;
        while tau < 200.0 {
            let (a, z) = alpha_and_transmittance_f32(tau);
            let (a64, _) = alpha_and_transmittance(tau);
            abs = abs.max((a - a64).abs());
            if tau < 0.25 {
                rel = rel.max(((a - a64) / a64).abs());
            }
            assert!((a + z - 1.0).abs() <= 1e-16, "α + ζ at {tau}");
            assert!((0.0..=1.0).contains(&a), "α {a} at {tau}");
            tau *= 1.0009;
        }
        eprintln!("alpha_and_transmittance_f32: worst abs {abs:.2e}, rel (τ < 1/4) {rel:.2e}");
        assert!(abs <= F32_ALPHA_ABS, "abs {abs:e}");
        assert!(rel <= F32_ALPHA_REL, "rel {rel:e}");
        assert_eq!(alpha_and_transmittance_f32(f64::NAN), (0.0, 1.0));
        assert_eq!(alpha_and_transmittance_f32(f64::INFINITY), (1.0, 0.0));
        assert_eq!(alpha_and_transmittance_f32(0.0), (0.0, 1.0));
    }

    /// The batch with the scalar composition (what CPUs without AVX2 run; where they have
    /// it, the test above runs `Analytic::compose_lanes`) gives `integrate_f32`'s bits too.
    #[test]
    fn batch_with_scalar_composition_equals_per_segment_bits() {
        // The staged batch needs a segment's pieces to fit a block.
        for tf in bit_test_tfs()
            .into_iter()
            .filter(|t| t.knots().len() < PIECES)
        {
            let m = Partial::new(&tf, &TableSpec::default()).unwrap();
            let scalar = |s: &[Segment], o: &mut [[f32; 4]]| {
                let mut sc = Scratch::boxed();
                m.pieces
                    .batch_with_lanes::<ALPHA_COMPOSED>(s, o, false, |pc, n| {
                        stage2(&m.table, pc, &mut sc, n, false)
                    });
            };
            assert_batch_bits(
                &tf,
                scalar,
                |s, o| PartialKernel(&m).run(s, o),
                |s| m.integrate_f32(s.sf, s.sb, s.l),
            );
        }
    }

    /// The emulated 8-bit hardware filtering of the Ψ table: at texel centres it returns the
    /// texel; between two texels it is the 8-bit lerp (weights to 1/256, result rounded to a
    /// level); whole segments stay within the 8-bit rounding of the plain lookup (each
    /// piece's `Ψ` within two levels, measured largest colour difference below), the batch
    /// gives the per-segment bits, and at other precisions the option changes nothing.
    #[test]
    fn emulated_hardware_filtering_of_a_u8_table() {
        let spec = TableSpec {
            n_scalar: 64,
            precision: Precision::U8,
            ..TableSpec::default()
        };
        let tf = bit_test_tfs().remove(0);
        let m = Partial::new(&tf, &spec).unwrap();
        let t = m.table();
        let n = t.size();
        // The stored level of a texel, as the R8Unorm texture holds it (the f32 texel is
        // that level rounded to f32).
        let tex = |i: usize, j: usize| (t.texels()[j * n + i] as f64 * 255.0).round() / 255.0;
        for (i, j) in [(0, 0), (5, 7), (30, 2), (n - 1, n - 1), (n - 2, 0)] {
            assert_eq!(
                t.fetch_hw_u8(i as f32, j as f32),
                tex(i, j),
                "texel {i},{j}"
            );
        }
        // Halfway between texels 5 and 6 of row 7: weight 128/256, rounded to a level.
        let (a, b) = (tex(5, 7) * 255.0, tex(6, 7) * 255.0);
        let want = ((a as i64 * 128 + b as i64 * 128 + 128) >> 8) as f64 / 255.0;
        assert_eq!(t.fetch_hw_u8(5.5, 7.0), want);
        // Per piece: within two 8-bit levels of the bilinear lookup.
        for k in 0..2000 {
            let (p, q) = ((k % 50) as f64 * 0.37, (k / 50) as f64 * 0.41);
            let (x, y) = (p / (1.0 + p) * 63.0, q / (1.0 + q) * 63.0);
            let d = (t.fetch_hw_u8(x as f32, y as f32) - t.lookup(p, q)).abs();
            assert!(d <= 2.0 / 255.0, "Ψ({p}, {q}): {d}");
        }
        let hw = m.clone().with_hardware_filter_u8(true);
        assert!(hw.emulates_hardware_filter_u8());
        let (lo, hi) = tf.domain();
        let segs: Vec<Segment> = (0..3001)
            .map(|i| {
                let u = (i as f64 * 0.618_033_988_75).fract();
                let v = (i as f64 * 0.414_213_562_37).fract();
                let l = 3.0 * (i as f64 * 0.302_775_637_73).fract();
                Segment {
                    sf: (lo + (hi - lo) * u) as f32,
                    sb: (lo + (hi - lo) * v) as f32,
                    l: l as f32,
                }
            })
            .collect();
        let mut worst = 0f64;
        for s in &segs {
            let (a, b) = (
                hw.integrate_f32(s.sf, s.sb, s.l),
                m.integrate_f32(s.sf, s.sb, s.l),
            );
            for c in 0..4 {
                worst = worst.max((a[c] - b[c]).abs() as f64);
            }
        }
        eprintln!("emulated u8 filtering vs bilinear lookup: largest difference {worst:.3e}");
        assert!(worst > 0.0 && worst <= HW_U8_SEGMENT_MAX, "{worst}");
        let mut batch = vec![[0f32; 4]; segs.len()];
        hw.integrate_batch(&segs, &mut batch);
        for (s, o) in segs.iter().zip(&batch) {
            assert_eq!(*o, hw.integrate_f32(s.sf, s.sb, s.l));
        }
        // Only u8 tables are filtered in 8 bits.
        let f32m = Partial::new(&tf, &TableSpec::default()).unwrap();
        assert!(
            !f32m
                .with_hardware_filter_u8(true)
                .emulates_hardware_filter_u8()
        );
    }

    /// An infinite length through a region of zero extinction (NaN depths `0·∞`) gives
    /// what `analytic` gives (NaN colour); `f64::clamp` with the NaN `α` as its bound
    /// panicked here before.
    #[test]
    fn infinite_length_through_zero_extinction() {
        let tf = bit_test_tfs().remove(0); // zero extinction on [0.7, 0.85]
        let m = Partial::new(&tf, &TableSpec::default()).unwrap();
        let a = Analytic::new(&tf);
        for (sf, sb) in [(0.6, 0.9), (0.75, 0.8), (0.75, 0.75), (0.2, 0.1)] {
            let (mine, want) = (
                m.integrate(sf, sb, f64::INFINITY),
                a.integrate(sf, sb, f64::INFINITY),
            );
            for (x, y) in mine.to_array().into_iter().zip(want.to_array()) {
                assert!(
                    x == y || (x.is_nan() && y.is_nan()),
                    "{sf} {sb}: {mine:?} vs {want:?}"
                );
            }
        }
    }
}
