//! `poly0`…`poly4`: opacity from the 2D `ρ̄` table and `1 − exp` ([`super::rhobar`]),
//! colour as a polynomial in `l` with 2D coefficient tables (Guthe et al. 2002):
//!
//! ```text
//! α = 1 − exp(−l·ρ̄(Sf, Sb)),     C ≈ α · sat(Σᵢ₌₀ⁿ uⁱ d_i(Sf, Sb)),   u = l / l_max
//! ```
//!
//! (`d_i = l_maxⁱ · C_i` of the slides; fitting in `u` keeps the system's condition
//! independent of the length unit, see [`super::fit`]). `sat` clamps to `[0, 1]` as a
//! shader's saturate modifier would: the true chromaticity `C/α` is a weighted mean of `κ`
//! and so lies in `[0, 1]`, hence the clamp never adds error and it guarantees SPEC §1's
//! `0 ≤ C ≤ α`.
//!
//! **What is fitted.** Per texel `(Sf, Sb)` the chromaticity `g(l) = C(Sf, Sb, l) / α(Sf,
//! Sb, l)` of thickness slices from [`super::build_slices`] (`spec.build` decides how they
//! are computed). Its `l → 0` limit is the extinction-weighted mean colour
//! `g(0) = ∫₀¹ κρ dv / ∫₀¹ ρ dv` ([`chromaticity_limit`], exact for the piecewise-linear
//! TF); where `ρ ≡ 0` on the segment `α ≡ 0` and `C ≡ 0`, any `g` is exact and the plain
//! mean of `κ` is used. `g(l)` is an entire function of `l` for fixed `(Sf, Sb)`
//! (`C = l ∫₀¹ e^{−l T(v)} κρ dv`), so polynomial fits converge quickly where
//! `l_max·ρ̄` is moderate, and slowly where the segment is optically deep.
//!
//! **Fits** (`spec.fit`): `slice` interpolates at `u_j = j/n` (`l_j = j·l_max/n`, `j = 0..n`,
//! the `j = 0` node being the `l → 0` limit, so `n` slices are built; `poly0` uses only the
//! limit: the average-colour table, no slice at all); `cheb` interpolates at the `n + 1`
//! Chebyshev nodes of `[0, l_max]`; `lsq` minimises `∫₀^{l_max} α²(p − g)² dl`, which is
//! the squared error of `C` itself, by [`LSQ_NODES`]-point Gauss–Legendre quadrature in
//! `l` (the `lsq` slices are those nodes).
//!
//! **Storage.** One interleaved array of `n² × (order+1)` RGBA blocks: texel `(i, j)` holds
//! blocks `[d_n.rgb, ρ̄]`, `[d_{n−1}.rgb, 0]`, …, `[d_0.rgb, 0]` contiguously (the slides'
//! texture units 0…n, unit 0 with `ρ̄` in A), so a bilinear fetch reads two short runs of
//! memory per row; [`PolyMethod::texture`] splits it into per-unit textures for a GPU.
//! Every coefficient channel (order × RGB) is quantised at `spec.precision` with its own
//! scale and bias when `spec.normalize` (the slides' "normalise coefficients"); without,
//! unorm formats use a single scale/bias spanning all orders and channels, the least a
//! unorm texture needs to hold signed coefficients at all. `ρ̄` always has its own. Float
//! formats store values as they are (their precision is relative, so a scale would buy
//! nothing).
//!
//! **Opacity.** At `f32` the lookup computes `1 − exp(−x)` directly
//! ([`super::rhobar::one_minus_exp_f32`], inlined, error 4.6e-8 against 2.1e-6 for the
//! table; glibc's `expm1f` was a library call that cost 40 % of the `poly2` lookup); at
//! every limited precision it reads the quantised 1D table as the paper's hardware did.
//! [`PolyMethod::with_exp_table`] forces the table path.
//!
//! **Speed.** The batch is staged per block of 128 segments (coordinates and opacity 8
//! wide, the fetch + Horner on four lanes per segment; see `crate::simd::dispatch`). On a
//! CPU with AVX2 the stages are hand-written: stage 1 eight segments a register with the
//! outside-the-domain test on the same registers (`PolyMethod::coords_block_avx2`), stage
//! 2 two coefficient blocks of one segment a 256-bit register, loads folded into the
//! multiplies and the weights broadcast from the scratch (`PolyMethod::blend_block_avx2`),
//! stage 3 `1 − exp` eight lanes fused with the premultiply, two segments a register
//! (`PolyMethod::finish_block_avx2`), the last partial block padded to whole groups of
//! eight; callgrind `segment_speed` 49.7 → 35.8 (`poly0`), 61.2 → 39.8 (`poly1`), 70.6 →
//! 50.2 (`poly2`) instructions a segment, then (issue 10 goal 3, `STREAM=peer TF=spiky`)
//! `poly0` 36.6 → 32.1, `poly2` 50.8 → 45.3 (stage 2's saturate done in stage 3, two
//! segments a register). One
//! core does ≈ 150 M `poly2` lookups/s on the bench's `coherent` stream at 256² and ≈ 70 M/s
//! on the `stratified` one (criterion medians). The stratified stream is bound by the L2's
//! capacity: the 256² table takes 3 MiB (48 B per texel) against a 2 MiB L2, and each 64
//! stratified segments read most of two full texel rows; by table size the same
//! stream runs at 168 (128²), 138 (160²), 101 (192²), 79 (224²) and 76 M/s (256²)
//! (`N_SCALAR=192 cargo run --release -p fits --example segment_speed -- poly2`). A
//! software prefetch one stage ahead measured slower and was dropped.

use std::time::{Duration, Instant};

use rayon::prelude::*;
use wide::f32x4;

use super::fit::{Interpolator, WeightedLsq, cheb_nodes, gauss_legendre01, slice_nodes};
use super::outside::Outside;
use super::precision::{
    ScaleBias, channel_range, hw_u8_cell, lerp_u8, quantize_channel, quantize_with,
    range_scale_bias, unorm_levels,
};
use super::rhobar::{
    ExpTable, RhoBarTable, axis_map, bilinear_coords, one_minus_exp_f32, precision_bytes,
};
use super::slices::grid_scalar;
use super::{BuildReport, Fit, Precision, TableError, TableSpec, build_slices};
#[cfg(target_arch = "x86_64")]
use crate::fastmath::{ExpLanes, one_minus_exp_lanes};
use crate::segment::{Rgba, Segment, SegmentMethod};
use crate::tf::TransferFunction;

/// Highest polynomial order (the Radeon 8500 variant).
pub const MAX_ORDER: usize = 4;

/// Gauss–Legendre nodes in `l` of the `lsq` fit. The objective `∫ α²(p − g)² dl` is
/// analytic in `l`; 16 nodes integrate polynomials of degree 31 exactly, and doubling them
/// to 32 changed the `poly4`/`lsq` RMS error on `smooth` by less than 1e-9 (measured with
/// the `lsq_nodes_converged` test), so more slices would only cost build time.
pub const LSQ_NODES: usize = 16;

/// The extinction-weighted mean colour `∫₀¹ κρ dv / ∫₀¹ ρ dv` of the segment from `sf` to
/// `sb` (the `l → 0` limit of `C/α`), exact for piecewise-linear TFs (Simpson per knot
/// piece, exact for the quadratic `κρ`). Where `ρ ≡ 0` on the segment it is the plain mean
/// `∫₀¹ κ dv` (the limit as `ρ → 0` uniformly).
pub fn chromaticity_limit(tf: &TransferFunction, sf: f64, sb: f64) -> [f64; 3] {
    tf.piece_sum(sf, sb, &ChromaticityLimit::new(tf))
}

/// [`chromaticity_limit`] at every pair of the ascending scalars `s` (entry `j·n + i` for
/// `(s_i, s_j)`), the same bits ([`TransferFunction::piece_sum_grid`]).
pub fn chromaticity_limit_grid(tf: &TransferFunction, s: &[f64]) -> Vec<[f64; 3]> {
    tf.piece_sum_grid(s, &ChromaticityLimit::new(tf))
}

/// [`chromaticity_limit`]'s sums: `∫κρ` (Simpson per piece), `∫κ` and `∫ρ`, with `ρ`
/// multiplied by the second field (which leaves the ratio as it is).
struct ChromaticityLimit<'a>(&'a TransferFunction, f64);

impl<'a> ChromaticityLimit<'a> {
    /// Extinctions beyond 1e300 are scaled to at most 1 first: at 1e308 the sums overflowed
    /// to inf/inf, and every `poly*` returned black, opaque segments (found trying a TF of
    /// extinction 1e308 as a user would). Others are taken as they are, the same bits.
    fn new(tf: &'a TransferFunction) -> Self {
        let max = tf.max_extinction();
        ChromaticityLimit(tf, if max > 1e300 { 1.0 / max } else { 1.0 })
    }
}

impl crate::tf::PieceSum for ChromaticityLimit<'_> {
    type Acc = ([f64; 3], [f64; 3], f64);
    type Out = [f64; 3];
    #[inline]
    fn add(&self, (kr, k, r): &mut Self::Acc, p: &crate::tf::Piece, a: f64, b: f64) {
        let w = b - a;
        let rho = p.rho.map(|x| x * self.1);
        let rm = 0.5 * (rho[0] + rho[1]);
        *r += w * rm;
        for ch in 0..3 {
            let km = 0.5 * (p.kappa[0][ch] + p.kappa[1][ch]);
            kr[ch] += w / 6.0 * (p.kappa[0][ch] * rho[0] + 4.0 * km * rm + p.kappa[1][ch] * rho[1]);
            k[ch] += w * km;
        }
    }
    #[inline]
    fn finish(&self, (kr, k, r): &Self::Acc, lo: f64, hi: f64) -> [f64; 3] {
        if *r > 0.0 {
            kr.map(|v| (v / r).clamp(0.0, 1.0))
        } else {
            k.map(|v| (v / (hi - lo)).clamp(0.0, 1.0))
        }
    }
    fn point(&self, s: f64) -> [f64; 3] {
        self.0.color_at(s)
    }
}

/// What a `poly*` build cost, split so the sweep can report each part.
#[derive(Clone, Debug, PartialEq)]
pub struct PolyBuildReport {
    /// The thickness slices (`None` where the fit needs none: `poly0` with `slice`).
    pub slices: Option<BuildReport>,
    /// Thicknesses of the slices that were built.
    pub slice_ls: Vec<f64>,
    /// Building the exact 2D `ρ̄` table.
    pub rho_time: Duration,
    /// Fitting the coefficients (including the `l → 0` limits).
    pub fit_time: Duration,
    /// Quantising and laying out the tables.
    pub quantize_time: Duration,
}

impl PolyBuildReport {
    /// Wall time of the slices (zero where none were built).
    pub fn slices_time(&self) -> Duration {
        self.slices.as_ref().map_or(Duration::ZERO, |s| s.time)
    }

    /// Wall time of the whole build.
    pub fn total(&self) -> Duration {
        self.slices_time() + self.rho_time + self.fit_time + self.quantize_time
    }
}

/// The fitted, not yet quantised coefficients of `poly<order>` (f64), from which
/// [`PolyMethod::from_fit`] makes the tables at any precision without refitting.
#[derive(Clone, Debug)]
pub struct PolyFit {
    order: usize,
    fit: Fit,
    l_max: f64,
    rho: RhoBarTable,
    /// `coef[(j·n + i)·(order+1) + k]`: `d_k` (coefficient of `uᵏ`) at texel `(i, j)`.
    coef: Vec<[f64; 3]>,
    nodes_u: Vec<f64>,
    /// The domain and the TF's values beyond it.
    outside: Outside,
    report: PolyBuildReport,
}

impl PolyFit {
    /// Fits `poly<order>` for `tf` with the options of `spec` (sizes, `l_max`, fit, build).
    pub fn build(
        tf: &TransferFunction,
        order: usize,
        spec: &TableSpec,
    ) -> Result<Self, TableError> {
        Self::build_with_lsq_nodes(tf, order, spec, LSQ_NODES)
    }

    /// As [`PolyFit::build`] with `lsq_nodes` Gauss–Legendre nodes for `--fit lsq`
    /// (ignored by the other fits; at least `order + 2` are used): to measure the
    /// convergence of the least-squares objective.
    pub fn build_with_lsq_nodes(
        tf: &TransferFunction,
        order: usize,
        spec: &TableSpec,
        lsq_nodes: usize,
    ) -> Result<Self, TableError> {
        Self::build_with(tf, order, spec, lsq_nodes, &mut |tf, n, ls| {
            build_slices(tf, n, ls, spec.build, spec.blend_steps)
        })
    }

    /// [`PolyFit::build_with_lsq_nodes`] with the slices from `slices` (the GPU build).
    pub fn build_with(
        tf: &TransferFunction,
        order: usize,
        spec: &TableSpec,
        lsq_nodes: usize,
        slices: &mut super::SliceSource,
    ) -> Result<Self, TableError> {
        let source = slices;
        if order > MAX_ORDER {
            return Err(TableError::BadOption(format!(
                "polynomial order {order} is above the highest supported, {MAX_ORDER}"
            )));
        }
        if !(spec.l_max > 0.0 && spec.l_max.is_finite()) {
            return Err(TableError::BadOption(format!(
                "l_max must be a positive finite thickness, got {}",
                spec.l_max
            )));
        }
        super::outside::check_l_max(spec.l_max)?;
        let n = spec.n_scalar;
        let t_rho = Instant::now();
        let rho = RhoBarTable::build(tf, n, Precision::F32)?;
        let rho_time = t_rho.elapsed();

        let k1 = order + 1;
        let (nodes_u, lsq_weights) = match spec.fit {
            Fit::Slice => (slice_nodes(order), None),
            Fit::Cheb => (cheb_nodes(order), None),
            Fit::Lsq => {
                let (u, w) = gauss_legendre01(lsq_nodes.max(k1 + 1));
                (u, Some(w))
            }
        };
        // Slices at every node except u = 0, which is the l → 0 limit.
        let sliced: Vec<usize> = (0..nodes_u.len()).filter(|&m| nodes_u[m] > 0.0).collect();
        let ls: Vec<f64> = sliced.iter().map(|&m| nodes_u[m] * spec.l_max).collect();
        let slices = if ls.is_empty() {
            None
        } else {
            Some(source(tf, n, &ls)?)
        };

        let t_fit = Instant::now();
        let interp = match spec.fit {
            Fit::Slice | Fit::Cheb => Some(Interpolator::new(&nodes_u)?),
            Fit::Lsq => None,
        };
        let lsq = match spec.fit {
            Fit::Lsq => Some(WeightedLsq::new(&nodes_u, order)?),
            _ => None,
        };
        let (s_lo, s_hi) = tf.domain();
        let grid: Vec<f64> = (0..n).map(|i| grid_scalar(s_lo, s_hi, n, i)).collect();
        let limits = chromaticity_limit_grid(tf, &grid);
        let mut coef = vec![[0.0; 3]; n * n * k1];
        let m_nodes = nodes_u.len();
        coef.par_chunks_mut(n * k1)
            .enumerate()
            .for_each(|(j, row)| {
                let mut g = vec![[0.0; 3]; m_nodes];
                let mut w = vec![0.0; m_nodes];
                for i in 0..n {
                    let g0 = limits[j * n + i];
                    let mut slot = 0;
                    for m in 0..m_nodes {
                        if nodes_u[m] > 0.0 {
                            let e = slices
                                .as_ref()
                                .expect("sliced nodes have slices")
                                .0
                                .at(slot, i, j);
                            slot += 1;
                            g[m] = chroma(e, g0);
                            w[m] = lsq_weights.as_ref().map_or(0.0, |gw| gw[m] * e.a * e.a);
                        } else {
                            g[m] = g0;
                            w[m] = 0.0;
                        }
                    }
                    let out = &mut row[i * k1..(i + 1) * k1];
                    if let Some(ip) = &interp {
                        ip.coeffs(&g, out);
                    } else if let Some(ls) = &lsq
                        && !ls.solve(&w, &g, out)
                    {
                        // α ≡ 0 on this texel (ρ ≡ 0): C ≡ 0, any colour is exact.
                        out.fill([0.0; 3]);
                        out[0] = g0;
                    }
                }
            });
        let fit_time = t_fit.elapsed();
        Ok(PolyFit {
            order,
            fit: spec.fit,
            l_max: spec.l_max,
            rho,
            coef,
            nodes_u,
            outside: Outside::new(tf, s_lo, s_hi),
            report: PolyBuildReport {
                slices: slices.map(|s| s.1),
                slice_ls: ls,
                rho_time,
                fit_time,
                quantize_time: Duration::ZERO,
            },
        })
    }

    /// Polynomial order.
    pub fn order(&self) -> usize {
        self.order
    }

    /// The fit used.
    pub fn fit(&self) -> Fit {
        self.fit
    }

    /// The fit's nodes in `u = l / l_max` (`0` = the `l → 0` limit).
    pub fn nodes_u(&self) -> &[f64] {
        &self.nodes_u
    }

    /// The exact `ρ̄` table.
    pub fn rho(&self) -> &RhoBarTable {
        &self.rho
    }

    /// `d_k`, `k = 0..=order`, at texel `(i, j)`.
    pub fn coefficients(&self, i: usize, j: usize) -> &[[f64; 3]] {
        let k1 = self.order + 1;
        let t = j * self.rho.n() + i;
        &self.coef[t * k1..(t + 1) * k1]
    }

    /// What the fit cost.
    pub fn report(&self) -> &PolyBuildReport {
        &self.report
    }
}

/// `C/α` of a slice entry, clamped to `[0, 1]` (an approximate build may round it past);
/// the `l → 0` limit `g0` where `α` is 0.
#[inline]
fn chroma(e: Rgba, g0: [f64; 3]) -> [f64; 3] {
    if e.a > 0.0 && e.a.is_finite() {
        [e.r, e.g, e.b].map(|c| (c / e.a).clamp(0.0, 1.0))
    } else {
        g0
    }
}

/// `poly0`…`poly4`, built and quantised.
#[derive(Clone, Debug)]
pub struct PolyMethod {
    order: usize,
    n: usize,
    s0: f32,
    inv_ds: f32,
    inv_lmax: f32,
    l_max: f64,
    fit: Fit,
    precision: Precision,
    normalize: bool,
    exp_table: bool,
    /// Emulate the sampler's linear filtering of u8 tables ([`PolyMethod::with_hardware_filter_u8`]).
    hw_u8: bool,
    /// `n² × (order+1)` RGBA blocks, texel-major (see the module documentation).
    texels: Vec<Texel>,
    exp: ExpTable,
    /// Scale/bias of `d_k`'s RGB channels, index `k` (power of `u`).
    coef_sb: Vec<[ScaleBias; 3]>,
    rho_sb: ScaleBias,
    outside: Outside,
    report: PolyBuildReport,
}

impl PolyMethod {
    /// Builds the tables of `poly<order>` (fit, then quantise at `spec.precision`).
    pub fn build(
        tf: &TransferFunction,
        order: usize,
        spec: &TableSpec,
    ) -> Result<Self, TableError> {
        let fit = PolyFit::build(tf, order, spec)?;
        Ok(Self::from_fit(&fit, spec.precision, spec.normalize))
    }

    /// [`PolyMethod::build`] with the slices from `slices` (the GPU build).
    pub fn build_with(
        tf: &TransferFunction,
        order: usize,
        spec: &TableSpec,
        slices: &mut super::SliceSource,
    ) -> Result<Self, TableError> {
        let fit = PolyFit::build_with(tf, order, spec, LSQ_NODES, slices)?;
        Ok(Self::from_fit(&fit, spec.precision, spec.normalize))
    }

    /// Quantises a fit at `precision` (normalised per coefficient channel when
    /// `normalize`), and lays out the interleaved tables.
    pub fn from_fit(fit: &PolyFit, precision: Precision, normalize: bool) -> Self {
        let t0 = Instant::now();
        let k1 = fit.order + 1;
        let n = fit.rho.n();
        let n2 = n * n;
        // One channel per (power k, colour ch), quantised across all texels.
        let mut chans: Vec<Vec<f32>> = (0..k1 * 3)
            .into_par_iter()
            .map(|c| {
                let (k, ch) = (c / 3, c % 3);
                (0..n2).map(|t| fit.coef[t * k1 + k][ch] as f32).collect()
            })
            .collect();
        let mut coef_sb = vec![[ScaleBias::IDENTITY; 3]; k1];
        if normalize || unorm_levels(precision).is_none() {
            let sbs: Vec<ScaleBias> = chans
                .par_iter_mut()
                .map(|v| quantize_channel(v, precision, true))
                .collect();
            for (c, sb) in sbs.into_iter().enumerate() {
                coef_sb[c / 3][c % 3] = sb;
            }
        } else {
            // One range for every order and channel (see the module documentation).
            let (lo, hi) = chans
                .iter()
                .map(|v| channel_range(v))
                .fold((f32::INFINITY, f32::NEG_INFINITY), |a, b| {
                    (a.0.min(b.0), a.1.max(b.1))
                });
            let sb = range_scale_bias(lo, hi);
            for (c, v) in chans.iter_mut().enumerate() {
                quantize_with(v, precision, sb);
                coef_sb[c / 3][c % 3] = sb;
            }
        }
        let rho_q = fit.rho.requantized(precision);
        let mut texels = vec![Texel([0.0f32; 4]); n2 * k1];
        texels
            .par_chunks_mut(k1)
            .enumerate()
            .for_each(|(t, blocks)| {
                for (b, texel) in blocks.iter_mut().enumerate() {
                    // Block b holds d_{order − b}; block 0 carries ρ̄ in A.
                    let k = fit.order - b;
                    *texel = Texel([
                        chans[k * 3][t],
                        chans[k * 3 + 1][t],
                        chans[k * 3 + 2][t],
                        if b == 0 { rho_q.stored()[t] } else { 0.0 },
                    ]);
                }
            });
        // One zero block past the end: the AVX2 stage 2 reads an odd last block with the
        // next 16 bytes (unused), which for the last texel's last block are this one.
        texels.push(Texel([0.0f32; 4]));
        let (s0, inv_ds) = axis_map(fit.rho.domain().0, fit.rho.domain().1, n);
        let mut report = fit.report.clone();
        report.quantize_time = t0.elapsed();
        PolyMethod {
            order: fit.order,
            n,
            s0,
            inv_ds,
            inv_lmax: (1.0 / fit.l_max) as f32,
            l_max: fit.l_max,
            fit: fit.fit,
            precision,
            normalize,
            exp_table: precision != Precision::F32,
            hw_u8: false,
            texels,
            exp: ExpTable::build(precision),
            coef_sb,
            rho_sb: rho_q.scale_bias(),
            outside: fit.outside,
            report,
        }
    }

    /// Forces (`true`) or forbids (`false`) the `1 − exp` table lookup; by default only
    /// `f32` computes `1 − exp(−x)` directly.
    pub fn with_exp_table(mut self, table: bool) -> Self {
        self.exp_table = table;
        self
    }

    /// With `true` at u8 precision, the lookup emulates a sampler's hardware linear
    /// filtering of the u8 tables, the coefficients and the `1 − exp` table ([`ExpTable::lookup_hw_u8`]; the
    /// GPU renderer's `--gpu-filter hardware`), as lavapipe does it (`renderers::gpu::filter_probe`, test
    /// `lavapipe_filters_unorm8_in_8_bit_fixed_point`): the texel coordinate from the
    /// shader's texture coordinate, weights rounded half to even to 1/256, each lerp of the
    /// stored 8-bit levels rounded to 8 bits (along `sf` first), then the channel's scale and
    /// bias. One segment at a time (no batch kernel); other precisions are unchanged.
    pub fn with_hardware_filter_u8(mut self, on: bool) -> Self {
        self.hw_u8 = on && self.precision == Precision::U8;
        self
    }

    /// True when the lookup emulates hardware u8 filtering.
    pub fn emulates_hardware_filter_u8(&self) -> bool {
        self.hw_u8
    }

    /// True when opacity comes from the 1D `1 − exp` table.
    pub fn uses_exp_table(&self) -> bool {
        self.exp_table
    }

    /// Polynomial order `n`.
    pub fn order(&self) -> usize {
        self.order
    }

    /// Texels per scalar axis.
    pub fn n_scalar(&self) -> usize {
        self.n
    }

    /// Largest thickness the fit covers.
    pub fn l_max(&self) -> f64 {
        self.l_max
    }

    /// The fit used.
    pub fn fit(&self) -> Fit {
        self.fit
    }

    /// Table precision.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// True when coefficients were normalised per channel.
    pub fn normalized(&self) -> bool {
        self.normalize
    }

    /// Scale/bias of coefficient `d_k` (RGB) as stored.
    pub fn coefficient_scale_bias(&self, k: usize) -> [ScaleBias; 3] {
        self.coef_sb[k]
    }

    /// Scale/bias of the stored `ρ̄` channel.
    pub fn rho_scale_bias(&self) -> ScaleBias {
        self.rho_sb
    }

    /// Texture unit `unit` (`0..=order`) as the slides lay it out: RGB = `d_{order − unit}`,
    /// A = `ρ̄` for unit 0 and 0 otherwise; `n × n` texels, `Sf` fastest. Values are the
    /// dequantised ones the lookup uses.
    pub fn texture(&self, unit: usize) -> Vec<[f32; 4]> {
        let k1 = self.order + 1;
        (0..self.n * self.n)
            .map(|t| self.texels[t * k1 + unit].0)
            .collect()
    }

    /// `(s0, inv_ds, 1/l_max)` of the lookup: texel coordinate `x = (s − s0)·inv_ds`
    /// clamped to `[0, n − 1]`, and `u = l·(1/l_max)` (what a GPU lookup needs).
    pub fn axis(&self) -> (f32, f32, f32) {
        (self.s0, self.inv_ds, self.inv_lmax)
    }

    /// The 1D `1 − exp` table used at limited precision.
    pub fn exp_table(&self) -> &ExpTable {
        &self.exp
    }

    /// The stored `ρ̄` by bilinear lookup.
    pub fn rho_bar(&self, sf: f32, sb: f32) -> f32 {
        let c = bilinear_coords(sf, sb, self.s0, self.inv_ds, self.n);
        let k1 = self.order + 1;
        let t = &self.texels;
        let (n, base) = (self.n, c.base as usize);
        c.w[0] * t[base * k1].0[3]
            + c.w[1] * t[(base + 1) * k1].0[3]
            + c.w[2] * t[(base + n) * k1].0[3]
            + c.w[3] * t[(base + n + 1) * k1].0[3]
    }

    /// The domain of the tables and the TF's values beyond it (for a GPU twin).
    pub fn outside(&self) -> &Outside {
        &self.outside
    }

    /// Bytes of texture memory at the stored precision: `order + 1` RGBA 2D textures and
    /// the 1D `1 − exp` table (the GPU layout; the CPU copy holds the same texels as f32).
    pub fn memory_bytes(&self) -> usize {
        (self.order + 1) * self.n * self.n * 4 * precision_bytes(self.precision)
            + self.exp.memory_bytes()
    }

    /// What the build cost: slices, `ρ̄`, fit, quantisation.
    pub fn build_report(&self) -> &PolyBuildReport {
        &self.report
    }

    /// The lookup of `poly<N>` (`N == self.order`), one segment through the three stages
    /// of [`PolyMethod::batch`].
    /// Segments with an end outside the domain are cut there ([`Outside`]).
    /// Stage 2 multiplies and adds as `m` does (fused where the batch's AVX2 stages run:
    /// [`PolyMethod::eval`]).
    #[inline(always)]
    fn eval_with<const N: usize, M: MulAdd>(&self, sf: f32, sb: f32, l: f32, m: &M) -> [f32; 4] {
        if self.outside.either_outside(sf, sb) {
            return self
                .outside
                .integrate(sf, sb, l, |f, b, l| self.eval_inside::<N, M>(f, b, l, m));
        }
        self.eval_inside::<N, M>(sf, sb, l, m)
    }

    /// [`PolyMethod::eval_with`] for a segment inside the domain: the three stages.
    #[inline(always)]
    fn eval_inside<const N: usize, M: MulAdd>(&self, sf: f32, sb: f32, l: f32, m: &M) -> [f32; 4] {
        if self.hw_u8 {
            return self.eval_hw_u8(sf, sb, l);
        }
        let (c, l) = self.coords(sf, sb, l);
        let (p, tau) = self.blend::<N, M>(c.base, c.w, l, m);
        self.finish(p, tau)
    }

    /// The per-segment path with the batch's arithmetic: fused multiply-adds in stage 2
    /// where the batch takes its AVX2 stages ([`PolyMethod::fused`]), else unfused, so
    /// that a segment gets the same bits either way on any one machine.
    #[inline(always)]
    fn eval<const N: usize>(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        #[cfg(target_arch = "x86_64")]
        if let Some(f) = self.fused() {
            // SAFETY: a `Fused` exists only where the CPU has AVX2 and FMA.
            #[allow(unsafe_code)]
            return unsafe { self.eval_fused::<N>(sf, sb, l, &f) };
        }
        self.eval_with::<N, Unfused>(sf, sb, l, &Unfused)
    }

    /// [`PolyMethod::eval_with`] fused, compiled for AVX2 + FMA (so that the fused
    /// multiply-adds are instructions, not calls).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA (which a `Fused` proves).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline(never)]
    #[allow(unsafe_code)]
    unsafe fn eval_fused<const N: usize>(&self, sf: f32, sb: f32, l: f32, f: &Fused) -> [f32; 4] {
        self.eval_with::<N, Fused>(sf, sb, l, f)
    }

    /// Whether the batch takes its AVX2 stages (fused) for this table: the CPU has AVX2
    /// and FMA and the texels are addressable by u32 byte offsets (tables under 4 GiB).
    #[inline(always)]
    fn avx2_batch(&self) -> bool {
        crate::simd::avx2_fma() && self.texels.len() * 16 <= u32::MAX as usize
    }

    /// A [`Fused`] where the batch takes its AVX2 stages ([`PolyMethod::avx2_batch`]).
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn fused(&self) -> Option<Fused> {
        self.avx2_batch().then_some(Fused(()))
    }

    /// [`PolyMethod::eval_inside`] with the emulated hardware u8 filtering
    /// ([`PolyMethod::with_hardware_filter_u8`]); the GPU shader's operations
    /// (`poly.wgsl` with `poly_fetch_hardware.wgsl`) otherwise.
    #[inline(never)]
    #[allow(clippy::manual_clamp)] // max/min map NaN to 0; clamp would keep it
    fn eval_hw_u8(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        let n = self.n;
        // The sampler's cell and 8-bit weight of the shader's `uv = (x + ½)/n`.
        let axis = |s: f32| hw_u8_cell((s - self.s0) * self.inv_ds, n);
        let ((i, wx), (j, wy)) = (axis(sf), axis(sb));
        let k1 = self.order + 1;
        let fetch = |b: usize| {
            let t = |ii: usize, jj: usize| self.texels[(jj * n + ii) * k1 + b].0;
            let (t00, t10, t01, t11) = (t(i, j), t(i + 1, j), t(i, j + 1), t(i + 1, j + 1));
            let mut v = [0.0f32; 4];
            for c in 0..4 {
                let s = match c {
                    3 if b == 0 => self.rho_sb,
                    3 => ScaleBias::IDENTITY,
                    _ => self.coef_sb[self.order - b][c],
                };
                let q = |x: f32| s.level_u8(x);
                let r = lerp_u8(
                    lerp_u8(q(t00[c]), q(t10[c]), wx),
                    lerp_u8(q(t01[c]), q(t11[c]), wx),
                    wy,
                );
                v[c] = s.bias + s.scale * (r as f32 / 255.0);
            }
            v
        };
        let l = l.max(0.0);
        let v0 = fetch(0);
        let tau = l * v0[3];
        let u = l * self.inv_lmax;
        let mut p = v0;
        for b in 1..k1 {
            let f = fetch(b);
            for c in 0..4 {
                p[c] = p[c] * u + f[c];
            }
        }
        let p = p.map(|x| x.max(0.0).min(1.0));
        // The `1 − exp` table (an `n × 1` 2D texture on the GPU) filtered by the sampler too.
        let a = if self.exp_table {
            self.exp.lookup_hw_u8(tau)
        } else {
            one_minus_exp_f32(tau)
        };
        premultiply(p, a)
    }

    /// Stage 1: texel coordinates and bilinear weights; the length made non-negative (NaN
    /// and negative lengths are empty segments).
    #[inline(always)]
    #[allow(clippy::manual_clamp)] // max/min map NaN to 0; clamp would keep it
    fn coords(&self, sf: f32, sb: f32, l: f32) -> (super::rhobar::Bilinear, f32) {
        (
            bilinear_coords(sf, sb, self.s0, self.inv_ds, self.n),
            l.max(0.0),
        )
    }

    /// Stage 2: bilinear fetch of the `N + 1` blocks (one 4-lane register each), Horner in
    /// `u = l / l_max`, saturate. Returns the chromaticity (lane 3 unused) and `τ = l·ρ̄`.
    #[inline(always)]
    fn blend<const N: usize, M: MulAdd>(
        &self,
        base: u32,
        w: [f32; 4],
        l: f32,
        m: &M,
    ) -> ([f32; 4], f32) {
        let k1 = N + 1;
        let t = &self.texels;
        let b0 = base as usize * k1;
        let row = self.n * k1;
        // One bounds check for the four texels: the quad's length proves the rest.
        let quad = &t[b0..b0 + row + 2 * k1];
        let (r0, r1) = (&quad[..2 * k1], &quad[row..]);
        let (w0, w1) = (f32x4::splat(w[0]), f32x4::splat(w[1]));
        let (w2, w3) = (f32x4::splat(w[2]), f32x4::splat(w[3]));
        let fetch = |b: usize| {
            let s = w0 * f32x4::from(r0[b].0);
            let s = m.mul_add(w1, f32x4::from(r0[k1 + b].0), s);
            let s = m.mul_add(w2, f32x4::from(r1[b].0), s);
            m.mul_add(w3, f32x4::from(r1[k1 + b].0), s)
        };
        let v0 = fetch(0);
        let tau = l * v0.to_array()[3];
        let u = f32x4::splat(l * self.inv_lmax);
        let mut p = v0;
        for b in 1..k1 {
            p = m.mul_add(p, u, fetch(b));
        }
        // fast_max/fast_min are maxps/minps: a NaN lane gives the second operand, as
        // f32::max(NaN, 0) does.
        let p = p.fast_max(f32x4::ZERO).fast_min(f32x4::ONE);
        (p.to_array(), tau)
    }

    /// Stage 1 of the first `groups` groups of eight segments of a block on a CPU with
    /// AVX2, eight segments a register: [`PolyMethod::coords`] ([`bilinear_coords`]'s
    /// operations in the same order, the max/min operands as the compiler's vectorisation
    /// of it has them, so the same bits) and `u = l / l_max` into the scratch (the texel as
    /// the byte offset of its blocks, `stride` bytes a texel, for stage 2's addressing),
    /// and [`Outside::any_outside`]'s test on the same registers (which the compiler did
    /// not vectorise inside its stage 1 loop). Returns true when a segment of those groups
    /// has an end outside the domain. Every texel written has `i, j ≤ n − 2` (the clamp to
    /// `last`), what [`PolyMethod::blend_block_avx2`]'s safety requires. Two loops, so that
    /// each holds its constants in registers: the deinterleave, the domain test, `s − s0`
    /// (into the weights' first two rows, read back by the second loop before it writes
    /// them), `l` and `u`; then the texels and weights (in one loop its 17 constants were
    /// more than the registers: the compiler reloaded or broadcast 15 of them a group).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn coords_block_avx2(
        &self,
        sc: &[Segment; CHUNK],
        w: &mut Scratch,
        stride: u32,
        groups: usize,
    ) -> bool {
        use std::arch::x86_64::*;
        let groups = groups.min(CHUNK / 8);
        let n = self.n;
        let zero = _mm256_setzero_ps();
        let s0 = _mm256_set1_ps(self.s0);
        let inv_lmax = _mm256_set1_ps(self.inv_lmax);
        let (lo, hi) = self.outside.domain();
        let (lo, hi) = (_mm256_set1_ps(lo), _mm256_set1_ps(hi));
        // Stride-3 deinterleave of eight segments (three registers) by two blends and one
        // lane permutation per field. Float `8r + q` (lane `q` of register `r`) is field
        // `(2r + q) mod 3` of its segment: each field takes lanes 0, 3, 6 from one register,
        // 1, 4, 7 from another and 2, 5 from the third, and the permutation puts the
        // segments in order.
        let field = |a: __m256, b: __m256, c: __m256, order: __m256i| {
            let t = _mm256_blend_ps::<0b1001_0010>(a, b);
            _mm256_permutevar8x32_ps(_mm256_blend_ps::<0b0010_0100>(t, c), order)
        };
        let order_f = _mm256_setr_epi32(0, 3, 6, 1, 4, 7, 2, 5);
        let order_b = _mm256_setr_epi32(1, 4, 7, 2, 5, 0, 3, 6);
        let order_l = _mm256_setr_epi32(2, 5, 0, 3, 6, 1, 4, 7);
        let mut any = _mm256_setzero_ps();
        let src = sc.as_ptr().cast::<f32>();
        for g in 0..groups {
            // SAFETY: `Segment` is `#[repr(C)]` of three f32, so segments `8g..8g + 8` are
            // the 24 floats from `src + 24g`, within `sc` (`g < CHUNK / 8`); unaligned loads
            // are allowed; the CPU has AVX2 (the caller's contract).
            #[allow(unsafe_code)]
            let (v0, v1, v2) = unsafe {
                let p = src.add(24 * g);
                (
                    _mm256_loadu_ps(p),
                    _mm256_loadu_ps(p.add(8)),
                    _mm256_loadu_ps(p.add(16)),
                )
            };
            let sf = field(v0, v1, v2, order_f);
            let sb = field(v2, v0, v1, order_b);
            let l = field(v1, v2, v0, order_l);
            let out = _mm256_or_ps(
                _mm256_or_ps(
                    _mm256_cmp_ps::<_CMP_LT_OQ>(sf, lo),
                    _mm256_cmp_ps::<_CMP_GT_OQ>(sf, hi),
                ),
                _mm256_or_ps(
                    _mm256_cmp_ps::<_CMP_LT_OQ>(sb, lo),
                    _mm256_cmp_ps::<_CMP_GT_OQ>(sb, hi),
                ),
            );
            any = _mm256_or_ps(any, out);
            let l = _mm256_max_ps(l, zero);
            let k = 8 * g;
            // SAFETY: `k..k + 8` lies within every scratch array (`k + 8 ≤ CHUNK`);
            // unaligned stores are allowed.
            #[allow(unsafe_code)]
            unsafe {
                _mm256_storeu_ps(w.w[0].as_mut_ptr().add(k), _mm256_sub_ps(sf, s0));
                _mm256_storeu_ps(w.w[1].as_mut_ptr().add(k), _mm256_sub_ps(sb, s0));
                _mm256_storeu_ps(w.len.as_mut_ptr().add(k), l);
                _mm256_storeu_ps(w.u.as_mut_ptr().add(k), _mm256_mul_ps(l, inv_lmax));
            }
        }
        let one = _mm256_set1_ps(1.0);
        let half = _mm256_set1_ps(0.5);
        let magic = _mm256_set1_ps(12_582_912.0); // `floor_index`'s 1.5·2²³
        let mask = _mm256_set1_epi32(0x003f_ffff);
        let top = _mm256_set1_ps((n - 1) as f32);
        let last = _mm256_set1_epi32((n as u32 - 2) as i32);
        let nv = _mm256_set1_epi32(n as i32);
        let stride = _mm256_set1_epi32(stride as i32);
        let inv_ds = _mm256_set1_ps(self.inv_ds);
        for g in 0..groups {
            let k = 8 * g;
            // SAFETY: `k..k + 8` lies within every scratch array (`k + 8 ≤ CHUNK`);
            // unaligned loads are allowed.
            #[allow(unsafe_code)]
            let (df, db) = unsafe {
                (
                    _mm256_loadu_ps(w.w[0].as_ptr().add(k)),
                    _mm256_loadu_ps(w.w[1].as_ptr().add(k)),
                )
            };
            let axis = |d: __m256| {
                let x = _mm256_min_ps(top, _mm256_max_ps(_mm256_mul_ps(d, inv_ds), zero));
                let i = _mm256_and_si256(
                    _mm256_castps_si256(_mm256_add_ps(_mm256_sub_ps(x, half), magic)),
                    mask,
                );
                let i = _mm256_min_epu32(i, last);
                (i, _mm256_sub_ps(x, _mm256_cvtepi32_ps(i)))
            };
            let (i, fx) = axis(df);
            let (j, fy) = axis(db);
            let gx = _mm256_sub_ps(one, fx);
            let gy = _mm256_sub_ps(one, fy);
            // The byte offset of texel `j·n + i`'s blocks (below 2³², `batch` checked).
            let base = _mm256_mullo_epi32(_mm256_add_epi32(_mm256_mullo_epi32(j, nv), i), stride);
            // SAFETY: as above.
            #[allow(unsafe_code)]
            unsafe {
                _mm256_storeu_si256(w.base.as_mut_ptr().add(k).cast(), base);
                _mm256_storeu_ps(w.w[0].as_mut_ptr().add(k), _mm256_mul_ps(gx, gy));
                _mm256_storeu_ps(w.w[1].as_mut_ptr().add(k), _mm256_mul_ps(fx, gy));
                _mm256_storeu_ps(w.w[2].as_mut_ptr().add(k), _mm256_mul_ps(gx, fy));
                _mm256_storeu_ps(w.w[3].as_mut_ptr().add(k), _mm256_mul_ps(fx, fy));
            }
        }
        _mm256_movemask_ps(any) != 0
    }

    /// Stage 2 of the first `groups` groups of eight segments of a block on a CPU with
    /// AVX2: [`PolyMethod::blend`] per segment with two coefficient blocks a 256-bit
    /// register (blocks `2m` and `2m + 1` of a corner are adjacent in memory: one load,
    /// folded into the multiply; an odd last block is read with the 16 bytes after it,
    /// unused, which for the table's last texel are the padding block); the weights and `u`
    /// broadcast straight from the scratch; the corners of the lower row addressed from
    /// the texels' start, those of the upper row from a second pointer one row on (no
    /// address arithmetic per segment), four segments an iteration. The same products and
    /// sums per lane in the same order as [`PolyMethod::blend`] with [`Fused`] (the first
    /// corner's product, then a fused multiply-add a corner and a Horner step), hence the
    /// per-segment path's bits on this CPU ([`PolyMethod::eval`]). Writes
    /// the chromaticities, not yet clamped (stage 3 clamps them two segments a register:
    /// one max and one min a segment less), to `oc` and `ρ̄` (lane 3 of block 0) to `rho`;
    /// stage 3 forms `τ = l·ρ̄` in its place.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA; `w.base[..8·groups]` must be the byte offsets of
    /// texels `(i, j)` with `i, j ≤ n − 2` (what [`PolyMethod::coords_block_avx2`] writes
    /// for those groups); `self.texels` must hold `n²·(N + 1)` blocks and the padding block
    /// (what [`PolyMethod::from_fit`] lays out; `batch` asserts it).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    #[allow(unsafe_code)]
    unsafe fn blend_block_avx2<const N: usize>(
        &self,
        w: &Scratch,
        rho: &mut [f32; CHUNK],
        oc: &mut [[f32; 4]; CHUNK],
        groups: usize,
    ) {
        use std::arch::x86_64::*;
        let k1 = N + 1;
        let row = self.n * k1;
        let lower = self.texels.as_ptr().cast::<u8>();
        // SAFETY: `row < texels.len()` (n ≥ 2 rows of texels), so the offset stays in the
        // allocation.
        let upper = unsafe { lower.add(row * 16) };
        for k4 in (0..8 * groups.min(CHUNK / 8)).step_by(4) {
            for k in [k4, k4 + 1, k4 + 2, k4 + 3] {
                // SAFETY: with `b = base / 16` (`base = w.base[k]`, `k < 8·groups`) the four
                // corners' runs of `k1` blocks start at `b`, `b + k1` (from `lower`), `b +
                // row` and `b + row + k1` (from `upper`, `row` blocks on), and end by `b + row
                // + 2·k1`; every load below reads two blocks of one corner's run, or its last
                // block and the one after it, so it ends by `b + row + 2·k1 + 1`. By the
                // contract `b ≤ ((n − 2)·n + n − 2)·k1`, so that end is at most `n²·k1 + 1`,
                // within the texels. Unaligned loads are allowed; AVX2 by the contract.
                unsafe {
                    let base = w.base[k] as usize;
                    let c00 = lower.add(base).cast::<f32>();
                    let c10 = c00.add(k1 * 4);
                    let c01 = upper.add(base).cast::<f32>();
                    let c11 = c01.add(k1 * 4);
                    let wq = [
                        _mm256_broadcast_ss(&w.w[0][k]),
                        _mm256_broadcast_ss(&w.w[1][k]),
                        _mm256_broadcast_ss(&w.w[2][k]),
                        _mm256_broadcast_ss(&w.w[3][k]),
                    ];
                    // Blocks `b` (low half) and `b + 1` (high half), bilinearly blended (for the
                    // odd last block `b + 1` is the next texel's or the padding: unused).
                    let quad = |b: usize| {
                        let o = 4 * b;
                        let s = _mm256_mul_ps(wq[0], _mm256_loadu_ps(c00.add(o)));
                        let s = _mm256_fmadd_ps(wq[1], _mm256_loadu_ps(c10.add(o)), s);
                        let s = _mm256_fmadd_ps(wq[2], _mm256_loadu_ps(c01.add(o)), s);
                        _mm256_fmadd_ps(wq[3], _mm256_loadu_ps(c11.add(o)), s)
                    };
                    let mut pairs = [_mm256_setzero_ps(); (MAX_ORDER + 2) / 2];
                    for (m, v) in pairs.iter_mut().enumerate().take(k1.div_ceil(2)) {
                        *v = quad(2 * m);
                    }
                    let fetched = |b: usize| {
                        if b.is_multiple_of(2) {
                            _mm256_castps256_ps128(pairs[b / 2])
                        } else {
                            _mm256_extractf128_ps::<1>(pairs[b / 2])
                        }
                    };
                    let v0 = fetched(0);
                    _mm_store_ss(&mut rho[k], _mm_permute_ps::<0xff>(v0));
                    let mut p = v0;
                    if k1 > 1 {
                        let u = _mm_broadcast_ss(&w.u[k]);
                        for b in 1..k1 {
                            p = _mm_fmadd_ps(p, u, fetched(b));
                        }
                    }
                    // Unclamped: stage 3 clamps two segments a register.
                    _mm_storeu_ps(oc[k].as_mut_ptr(), p);
                }
            }
        }
    }

    /// The lane permutations that broadcast lane `2j` of eight opacities to the low half and
    /// lane `2j + 1` to the high half (two segments a 256-bit register), for `j = 0..4`:
    /// stage 3's premultiply in both [`PolyMethod::finish_block_avx2`] and
    /// [`PolyMethod::premultiply_block_avx2`]. Opaque to the compiler, which otherwise turns
    /// each constant permutation into a shuffle and a 64-bit permutation (two instructions
    /// for one; this saved 0.45 instructions a segment).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn pair_broadcast_idx() -> [std::arch::x86_64::__m256i; 4] {
        use std::arch::x86_64::*;
        std::hint::black_box([
            _mm256_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1),
            _mm256_setr_epi32(2, 2, 2, 2, 3, 3, 3, 3),
            _mm256_setr_epi32(4, 4, 4, 4, 5, 5, 5, 5),
            _mm256_setr_epi32(6, 6, 6, 6, 7, 7, 7, 7),
        ])
    }

    /// Stage 3 of the first `groups` groups of eight segments of a block on a CPU with AVX2,
    /// where the opacity is computed (the chromaticities clamped first, see
    /// [`PolyMethod::blend_block_avx2`]): per group `τ = l·ρ̄` and `1 − exp(−τ)` eight lanes
    /// ([`one_minus_exp_lanes`], its constants memory operands from an [`ExpLanes`] passed
    /// through [`crate::simd::opaque`] per group), then at once the premultiply ([`premultiply`]) two segments
    /// a 256-bit register, each opacity broadcast to its segment's half by one lane
    /// permutation of the eight. The same operations per lane as the scalar stage 3, hence
    /// the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn finish_block_avx2(
        oc: &mut [[f32; 4]; CHUNK],
        len: &[f32; CHUNK],
        rho: &[f32; CHUNK],
        groups: usize,
    ) {
        use std::arch::x86_64::*;
        static EXP: ExpLanes = ExpLanes::new();
        let idx = Self::pair_broadcast_idx();
        let out = oc.as_mut_ptr().cast::<f32>();
        for g in 0..groups.min(CHUNK / 8) {
            // SAFETY: `len[8g..8g + 8]`, `rho[8g..8g + 8]` and the eight outputs `oc[8g..8g +
            // 8]` (32 floats from `out + 32g`) lie within the arrays (`g < CHUNK / 8`);
            // unaligned loads and stores are allowed; the CPU has AVX2 (the caller's
            // contract).
            #[allow(unsafe_code)]
            unsafe {
                let tau = _mm256_mul_ps(
                    _mm256_loadu_ps(len.as_ptr().add(8 * g)),
                    _mm256_loadu_ps(rho.as_ptr().add(8 * g)),
                );
                let a8 = one_minus_exp_lanes(tau, crate::simd::opaque(&EXP));
                for (j, ix) in idx.iter().enumerate() {
                    let o = out.add(32 * g + 8 * j);
                    let a = _mm256_permutevar8x32_ps(a8, *ix);
                    let c = _mm256_mul_ps(clamp01(_mm256_loadu_ps(o)), a);
                    // Lanes 3 and 7 (α) from `a`, as `scale_rgb_with_alpha`'s blend.
                    _mm256_storeu_ps(o, _mm256_blend_ps::<0b1000_1000>(c, a));
                }
            }
        }
    }

    /// The premultiply of stage 3 ([`premultiply`]) on the first `groups` groups of eight
    /// segments of a block on a CPU with AVX2, after the `1 − exp` table (the
    /// chromaticities clamped first, see [`PolyMethod::blend_block_avx2`]): two segments a
    /// 256-bit register, each opacity broadcast to its segment's half by one lane
    /// permutation of eight opacities. The same multiply and blend per lane, hence the same
    /// bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn premultiply_block_avx2(oc: &mut [[f32; 4]; CHUNK], alpha: &[f32; CHUNK], groups: usize) {
        use std::arch::x86_64::*;
        let idx = Self::pair_broadcast_idx();
        let out = oc.as_mut_ptr().cast::<f32>();
        for g in 0..groups.min(CHUNK / 8) {
            // SAFETY: `alpha[8g..8g + 8]` and the eight outputs `oc[8g..8g + 8]` (32 floats
            // from `out + 32g`) lie within the arrays (`g < CHUNK / 8`); unaligned loads and
            // stores are allowed; the CPU has AVX2 (the caller's contract).
            #[allow(unsafe_code)]
            unsafe {
                let a8 = _mm256_loadu_ps(alpha.as_ptr().add(8 * g));
                for (j, ix) in idx.iter().enumerate() {
                    let o = out.add(32 * g + 8 * j);
                    let a = _mm256_permutevar8x32_ps(a8, *ix);
                    let c = _mm256_mul_ps(clamp01(_mm256_loadu_ps(o)), a);
                    // Lanes 3 and 7 (α) from `a`, as `scale_rgb_with_alpha`'s blend.
                    _mm256_storeu_ps(o, _mm256_blend_ps::<0b1000_1000>(c, a));
                }
            }
        }
    }

    /// Stage 3: opacity `1 − exp(−τ)` (computed, or read from the `1 − exp` table at limited
    /// precision) and the premultiplied colour.
    #[inline(always)]
    fn finish(&self, p: [f32; 4], tau: f32) -> [f32; 4] {
        premultiply(p, self.opacity(tau))
    }

    /// `1 − exp(−τ)`, computed, or read from the `1 − exp` table at limited precision.
    #[inline(always)]
    fn opacity(&self, tau: f32) -> f32 {
        if self.exp_table {
            self.exp.lookup(tau)
        } else {
            one_minus_exp_f32(tau)
        }
    }

    /// The batch lookup of `poly<N>`: the stages of [`PolyMethod::eval`], each a tight loop
    /// over a block of [`CHUNK`] segments, so that stages 1 and 3 vectorise across
    /// segments and stage 2 runs on four lanes per segment. Same operations in the same
    /// order as `eval`, hence the same bits (test `batch_equals_the_per_segment_f32_path_bit_for_bit`).
    /// On a CPU with AVX2 the last, partial block runs through the same stages too, padded
    /// to whole groups of eight with segments inside the domain whose results are dropped
    /// (one segment through the per-segment path cost three block segments' instructions;
    /// ~27 of a PT flush's ~1900 fragments were such a tail).
    #[inline(always)]
    fn batch<const N: usize>(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        // Stage 2 with two coefficient blocks a 256-bit register where the CPU has AVX2
        // (checked once per batch: the checked flag is what makes `blend_block_avx2`'s call
        // sound).
        // (The AVX2 stages address texels by u32 byte offsets: tables under 4 GiB.)
        let avx2 = self.avx2_batch();
        // What `blend_block_avx2`'s safety needs of the table (`from_fit`'s layout).
        assert!(
            self.n >= 2 && self.texels.len() > self.n * self.n * (N + 1),
            "poly: texel table smaller than its size"
        );
        // (`τ` apart from the rest: two zeroed locals, stored by vector loops, where at 64
        // segments a block one of 2304 bytes took `rep stosb`, ~2300 instructions a call.)
        let mut w = Scratch::zeroed();
        let mut tau = [0.0f32; CHUNK];
        let mut sc = segs.chunks_exact(CHUNK);
        let mut oc = out.chunks_exact_mut(CHUNK);
        for (s, o) in (&mut sc).zip(&mut oc) {
            self.block::<N>(
                s.try_into().expect("chunks_exact gives CHUNK"),
                o.try_into().expect("chunks_exact gives CHUNK"),
                &mut w,
                &mut tau,
                avx2,
                CHUNK / 8,
            );
        }
        let (rs, ro) = (sc.remainder(), oc.into_remainder());
        if avx2 && !rs.is_empty() {
            let lo = self.outside.domain().0;
            let mut ps = [Segment {
                sf: lo,
                sb: lo,
                l: 0.0,
            }; CHUNK];
            ps[..rs.len()].copy_from_slice(rs);
            let mut po = [[0f32; 4]; CHUNK];
            self.block::<N>(&ps, &mut po, &mut w, &mut tau, avx2, rs.len().div_ceil(8));
            ro.copy_from_slice(&po[..rs.len()]);
        } else {
            for (s, o) in rs.iter().zip(ro) {
                *o = self.eval_with::<N, Unfused>(s.sf, s.sb, s.l, &Unfused);
            }
        }
    }

    /// One block of [`CHUNK`] segments through the stages (fixed trip counts: no
    /// per-segment iterator bookkeeping, no scalar epilogue); on AVX2 only its first
    /// `groups` groups of eight (the rest of `oc` is left as it was), the portable stages
    /// take the whole block.
    // Indexed loops on purpose: several arrays per segment index, constant trip counts.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn block<const N: usize>(
        &self,
        sc: &[Segment; CHUNK],
        oc: &mut [[f32; 4]; CHUNK],
        w: &mut Scratch,
        tau: &mut [f32; CHUNK],
        avx2: bool,
        groups: usize,
    ) {
        debug_assert!(avx2 || groups == CHUNK / 8);
        let groups = groups.min(CHUNK / 8);
        let mut any_outside = false;
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            // SAFETY: `avx2` is true only where the CPU supports AVX2 and FMA (`batch`
            // checked), which is all `coords_block_avx2` requires.
            #[allow(unsafe_code)]
            {
                any_outside = unsafe { self.coords_block_avx2(sc, w, (N as u32 + 1) * 16, groups) };
            }
        }
        if !avx2 {
            for k in 0..CHUNK {
                let (c, l) = self.coords(sc[k].sf, sc[k].sb, sc[k].l);
                (w.base[k], w.len[k]) = (c.base, l);
                for (wq, cw) in w.w.iter_mut().zip(c.w) {
                    wq[k] = cw;
                }
            }
            // A separate OR reduction: inside the loop above it kept that loop from
            // vectorising.
            any_outside = self.outside.any_outside(sc);
        }
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            // SAFETY: `avx2` is true only where the CPU supports AVX2 and FMA (`batch`
            // checked); `coords_block_avx2` just wrote `w.base` for the same `groups`, texels
            // with `i, j ≤ n − 2`; `batch` asserted the table's size.
            #[allow(unsafe_code)]
            unsafe {
                self.blend_block_avx2::<N>(w, tau, oc, groups)
            };
        }
        if !avx2 {
            for k in 0..CHUNK {
                let wk = [w.w[0][k], w.w[1][k], w.w[2][k], w.w[3][k]];
                (oc[k], tau[k]) = self.blend::<N, Unfused>(w.base[k], wk, w.len[k], &Unfused);
            }
        }
        // Stage 3: on AVX2 `τ = l·ρ̄` first (`ρ̄` in `tau`'s place), then either the computed
        // opacity fused with the premultiply or the table's opacity and the premultiply;
        // elsewhere two loops, the first vectorised 8 wide (the branch hoisted out).
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            if self.exp_table {
                for k in 0..8 * groups {
                    tau[k] = self.exp.lookup(w.len[k] * tau[k]);
                }
                // SAFETY: as for `coords_block_avx2` above.
                #[allow(unsafe_code)]
                unsafe {
                    Self::premultiply_block_avx2(oc, tau, groups)
                };
            } else {
                // SAFETY: as for `coords_block_avx2` above.
                #[allow(unsafe_code)]
                unsafe {
                    Self::finish_block_avx2(oc, &w.len, tau, groups)
                };
            }
        }
        if !avx2 {
            if self.exp_table {
                tau.iter_mut().for_each(|t| *t = self.exp.lookup(*t));
            } else {
                tau.iter_mut().for_each(|t| *t = one_minus_exp_f32(*t));
            }
            for k in 0..CHUNK {
                oc[k] = premultiply(oc[k], tau[k]);
            }
        }
        // Segments with an end outside the domain, redone by the per-segment path.
        if any_outside {
            for s in sc.iter().zip(oc.iter_mut()).take(8 * groups) {
                if self.outside.either_outside(s.0.sf, s.0.sb) {
                    *s.1 = if avx2 {
                        self.eval::<N>(s.0.sf, s.0.sb, s.0.l)
                    } else {
                        self.eval_with::<N, Unfused>(s.0.sf, s.0.sb, s.0.l, &Unfused)
                    };
                }
            }
        }
    }
}

/// Stage 2's saturate on two segments' chromaticities (AVX2): maxps/minps with the bound
/// second, so a NaN lane gives the bound's operand, as `f32x4::fast_max`/`fast_min` in
/// [`PolyMethod::blend`] do (the same operations per lane, applied in stage 3).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn clamp01(p: std::arch::x86_64::__m256) -> std::arch::x86_64::__m256 {
    use std::arch::x86_64::*;
    _mm256_min_ps(_mm256_max_ps(p, _mm256_setzero_ps()), _mm256_set1_ps(1.0))
}

/// Per-block intermediate values of [`PolyMethod::batch`] (3.5 KiB, in L1; `τ`, and `ρ̄`
/// before it, in an array of their own).
struct Scratch {
    /// Texel `j·n + i` of the quad (the AVX2 stages: the byte offset of its blocks).
    base: [u32; CHUNK],
    /// Bilinear weights, one array per corner (SoA: stage 1 stores them 8 wide).
    w: [[f32; CHUNK]; 4],
    len: [f32; CHUNK],
    /// `u = l / l_max` (the AVX2 stage 2 broadcasts it from here).
    u: [f32; CHUNK],
}

impl Scratch {
    /// All zeros, the scratch of one batch call (and of the tests' single blocks).
    #[inline(always)]
    fn zeroed() -> Self {
        Scratch {
            base: [0; CHUNK],
            w: [[0.0; CHUNK]; 4],
            len: [0.0; CHUNK],
            u: [0.0; CHUNK],
        }
    }
}

/// `[α·r, α·g, α·b, α]` from a chromaticity and an opacity.
#[inline(always)]
fn premultiply(p: [f32; 4], alpha: f32) -> [f32; 4] {
    crate::simd::scale_rgb_with_alpha(f32x4::from(p), alpha, alpha)
}

/// `poly<N>`'s batch kernel, for [`crate::simd::dispatch`].
struct PolyKernel<'a, const N: usize>(&'a PolyMethod);

impl<const N: usize> crate::simd::BatchKernel for PolyKernel<'_, N> {
    #[inline(always)]
    fn run(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        self.0.batch::<N>(segs, out)
    }
}

/// Segments per block of the staged batch kernel (128: at 64 the per-block work, ~110
/// instructions, was 1.7 a segment; callgrind `segment_speed` `poly2` 46.5 → 45.8, PT
/// trumpet-size:100000 shading 46.85 → 46.29 a fragment).
const CHUNK: usize = 128;

/// `a·b + c` per lane as stage 2 computes it: [`Unfused`] (a product rounded, then a sum)
/// or [`Fused`] (one rounding, where the CPU has FMA). The AVX2 batch stages fuse (issue 10
/// goal 3: `poly2`'s bilinear fetch and Horner step, 5.0 instructions a fragment fewer on
/// the real blunt fin, callgrind); the per-segment path fuses exactly where the batch takes
/// those stages ([`PolyMethod::eval`]), so a segment has the same bits through either on
/// one machine, and machines without FMA (or other architectures) get the unfused bits
/// everywhere (results differ between the two kinds by about an ulp of a colour).
trait MulAdd {
    fn mul_add(&self, a: f32x4, b: f32x4, c: f32x4) -> f32x4;
}

/// [`MulAdd`] as a multiply and an add.
struct Unfused;

impl MulAdd for Unfused {
    #[inline(always)]
    fn mul_add(&self, a: f32x4, b: f32x4, c: f32x4) -> f32x4 {
        a * b + c
    }
}

/// [`MulAdd`] as one fused multiply-add; a value exists only where the CPU has AVX2 and
/// FMA ([`PolyMethod::fused`]).
#[cfg(target_arch = "x86_64")]
struct Fused(());

#[cfg(target_arch = "x86_64")]
impl MulAdd for Fused {
    #[inline(always)]
    fn mul_add(&self, a: f32x4, b: f32x4, c: f32x4) -> f32x4 {
        use std::arch::x86_64::{__m128, _mm_fmadd_ps};
        use std::mem::transmute;
        // SAFETY: `self` proves the CPU has FMA; `f32x4` and `__m128` are both four f32 in
        // 16 bytes.
        #[allow(unsafe_code)]
        unsafe {
            let (a, b, c) = (
                transmute::<f32x4, __m128>(a),
                transmute::<f32x4, __m128>(b),
                transmute::<f32x4, __m128>(c),
            );
            transmute::<__m128, f32x4>(_mm_fmadd_ps(a, b, c))
        }
    }
}

/// One RGBA texel block, aligned like a SIMD register so a fetch is one aligned load.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(16))]
struct Texel([f32; 4]);

impl SegmentMethod for PolyMethod {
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
        match self.order {
            0 => self.eval::<0>(sf, sb, l),
            1 => self.eval::<1>(sf, sb, l),
            2 => self.eval::<2>(sf, sb, l),
            3 => self.eval::<3>(sf, sb, l),
            _ => self.eval::<4>(sf, sb, l),
        }
    }

    fn integrate_batch(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        use crate::simd::dispatch;
        if self.hw_u8 {
            for (s, o) in segs.iter().zip(out.iter_mut()) {
                *o = self.integrate_f32(s.sf, s.sb, s.l);
            }
            return;
        }
        match self.order {
            0 => dispatch(&PolyKernel::<0>(self), segs, out),
            1 => dispatch(&PolyKernel::<1>(self), segs, out),
            2 => dispatch(&PolyKernel::<2>(self), segs, out),
            3 => dispatch(&PolyKernel::<3>(self), segs, out),
            _ => dispatch(&PolyKernel::<4>(self), segs, out),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Segments that mix everything a block's lanes can hold: scalars inside, at and beyond
    /// the domain's ends, NaN scalars and lengths, negative, zero, tiny, infinite and huge
    /// lengths, each lane of a group of eight different from its neighbours.
    fn awkward_segments(lo: f32, hi: f32, l_max: f32, n: usize) -> Vec<Segment> {
        let span = hi - lo;
        (0..n)
            .map(|i| {
                let u = (i as f64 * 0.618_033_988_75).fract() as f32;
                let v = (i as f64 * 0.414_213_562_37).fract() as f32;
                let mut s = Segment {
                    sf: lo - 0.05 * span + 1.1 * span * u,
                    sb: lo - 0.05 * span + 1.1 * span * v,
                    l: l_max * 1.3 * ((i % 89) as f32 / 88.0),
                };
                match i % 23 {
                    3 => s.l = f32::NAN,
                    5 => s.l = -1.0,
                    7 => s.l = 0.0,
                    9 => s.l = f32::INFINITY,
                    11 => s.l = 1e-30,
                    13 => s.sf = f32::NAN,
                    15 => s.sb = f32::NAN,
                    17 => (s.sf, s.sb) = (lo, hi),
                    19 => (s.sf, s.sb) = (hi, hi),
                    21 => s.l = 1e6,
                    _ => {}
                }
                // Some blocks wholly inside the domain, so the in-range path runs without
                // the redo of outside segments.
                if (i / 64) % 3 == 1 {
                    s.sf = s.sf.clamp(lo, hi);
                    s.sb = s.sb.clamp(lo, hi);
                }
                s
            })
            .collect()
    }

    #[test]
    fn batch_kernels_equal_the_per_segment_path_bit_for_bit() {
        // Lanes where the fused stage 2 and the unfused one differ (some must: else the
        // comparison below could not tell them apart).
        let mut fused_differs = 0usize;
        // The AVX2 stages (eight segments a register in stage 1, two coefficient blocks a
        // register in stage 2, two segments a register in the premultiply) and the
        // portable ones against `integrate_f32`, every order, f32 and u8, batch lengths
        // that are and are not multiples of 8 and 64.
        for tf_name in ["spiky", "smooth"] {
            let tf = crate::tf::builtin(tf_name).unwrap();
            let (lo, hi) = tf.domain();
            for precision in [Precision::F32, Precision::U8] {
                let spec = TableSpec {
                    n_scalar: 21,
                    n_thickness: 8,
                    l_max: 2.0,
                    precision,
                    ..TableSpec::default()
                };
                for order in 0..=MAX_ORDER {
                    let m = PolyMethod::build(&tf, order, &spec).unwrap();
                    let all = awkward_segments(lo as f32, hi as f32, 2.0, 64 * 7 + 5);
                    for len in [1, 7, 8, 9, 63, 64, 65, 127, 128, 129, 130, 260, all.len()] {
                        let segs = &all[..len];
                        let mut out = vec![[0f32; 4]; len];
                        m.integrate_batch(segs, &mut out);
                        for (s, o) in segs.iter().zip(&out) {
                            let want = m.integrate_f32(s.sf, s.sb, s.l);
                            assert_eq!(
                                o.map(f32::to_bits),
                                want.map(f32::to_bits),
                                "poly{order} {tf_name} {precision:?} at {s:?}: {o:?} vs {want:?}"
                            );
                        }
                    }
                    // Block by block: the AVX2 stages (fused) against the per-segment path
                    // (fused on this CPU), the portable stages against the per-segment path
                    // unfused (what a CPU without FMA runs).
                    if crate::simd::avx2_fma() {
                        for sc in all.chunks_exact(CHUNK) {
                            let sc: &[Segment; CHUNK] = sc.try_into().unwrap();
                            let (a, b) = (
                                m.block_with(order, sc, true),
                                m.block_with(order, sc, false),
                            );
                            for k in 0..CHUNK {
                                let s = sc[k];
                                let (fa, fb) = (
                                    m.integrate_f32(s.sf, s.sb, s.l),
                                    m.eval_unfused(order, s.sf, s.sb, s.l),
                                );
                                let what = format!("poly{order} {tf_name} {precision:?} at {s:?}");
                                assert_eq!(a[k].map(f32::to_bits), fa.map(f32::to_bits), "{what}");
                                assert_eq!(b[k].map(f32::to_bits), fb.map(f32::to_bits), "{what}");
                                fused_differs += (a[k] != b[k]) as usize;
                            }
                        }
                    }
                }
            }
        }
        if crate::simd::avx2_fma() {
            assert!(
                fused_differs > 100,
                "fused and unfused differ ({fused_differs} lanes)"
            );
        }
    }

    impl PolyMethod {
        /// The per-segment path unfused ([`Unfused`]), whatever the CPU.
        fn eval_unfused(&self, order: usize, sf: f32, sb: f32, l: f32) -> [f32; 4] {
            match order {
                0 => self.eval_with::<0, Unfused>(sf, sb, l, &Unfused),
                1 => self.eval_with::<1, Unfused>(sf, sb, l, &Unfused),
                2 => self.eval_with::<2, Unfused>(sf, sb, l, &Unfused),
                3 => self.eval_with::<3, Unfused>(sf, sb, l, &Unfused),
                _ => self.eval_with::<4, Unfused>(sf, sb, l, &Unfused),
            }
        }

        /// One block through [`PolyMethod::block`] with the AVX2 stages or without.
        fn block_with(&self, order: usize, sc: &[Segment; CHUNK], avx2: bool) -> [[f32; 4]; CHUNK] {
            let (mut w, mut tau) = (Scratch::zeroed(), [0f32; CHUNK]);
            let mut o = [[0f32; 4]; CHUNK];
            let g = CHUNK / 8;
            match order {
                0 => self.block::<0>(sc, &mut o, &mut w, &mut tau, avx2, g),
                1 => self.block::<1>(sc, &mut o, &mut w, &mut tau, avx2, g),
                2 => self.block::<2>(sc, &mut o, &mut w, &mut tau, avx2, g),
                3 => self.block::<3>(sc, &mut o, &mut w, &mut tau, avx2, g),
                _ => self.block::<4>(sc, &mut o, &mut w, &mut tau, avx2, g),
            }
            o
        }
    }
}
