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
//! **Speed.** The batch is staged per block of 64 segments (coordinates and opacity 8
//! wide, the fetch + Horner on four lanes per segment, or with AVX2 two segments a 256-bit
//! register, `PolyMethod::blend_pair`; see `crate::simd::dispatch`). One
//! core does ≈ 150 M `poly2` lookups/s on the bench's `coherent` stream at 256² and ≈ 70 M/s
//! on the `stratified` one (criterion medians). The stratified stream is bound by the L2's
//! capacity: the 256² table takes 3 MiB (48 B per texel) against a 2 MiB L2, and each block
//! of 64 stratified segments reads most of two full texel rows; by table size the same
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
    tf.piece_sum(sf, sb, &ChromaticityLimit(tf))
}

/// [`chromaticity_limit`] at every pair of the ascending scalars `s` (entry `j·n + i` for
/// `(s_i, s_j)`), the same bits ([`TransferFunction::piece_sum_grid`]).
pub fn chromaticity_limit_grid(tf: &TransferFunction, s: &[f64]) -> Vec<[f64; 3]> {
    tf.piece_sum_grid(s, &ChromaticityLimit(tf))
}

/// [`chromaticity_limit`]'s sums: `∫κρ` (Simpson per piece), `∫κ` and `∫ρ`.
struct ChromaticityLimit<'a>(&'a TransferFunction);

impl crate::tf::PieceSum for ChromaticityLimit<'_> {
    type Acc = ([f64; 3], [f64; 3], f64);
    type Out = [f64; 3];
    #[inline]
    fn add(&self, (kr, k, r): &mut Self::Acc, p: &crate::tf::Piece, a: f64, b: f64) {
        let w = b - a;
        let rm = 0.5 * (p.rho[0] + p.rho[1]);
        *r += w * rm;
        for ch in 0..3 {
            let km = 0.5 * (p.kappa[0][ch] + p.kappa[1][ch]);
            kr[ch] +=
                w / 6.0 * (p.kappa[0][ch] * p.rho[0] + 4.0 * km * rm + p.kappa[1][ch] * p.rho[1]);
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
    #[inline(always)]
    fn eval<const N: usize>(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        if self.outside.either_outside(sf, sb) {
            return self
                .outside
                .integrate(sf, sb, l, |f, b, l| self.eval_inside::<N>(f, b, l));
        }
        self.eval_inside::<N>(sf, sb, l)
    }

    /// [`PolyMethod::eval`] for a segment inside the domain: the three stages.
    #[inline(always)]
    fn eval_inside<const N: usize>(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        if self.hw_u8 {
            return self.eval_hw_u8(sf, sb, l);
        }
        let (c, l) = self.coords(sf, sb, l);
        let (p, tau) = self.blend::<N>(c.base, c.w, l);
        self.finish(p, tau)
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
    fn blend<const N: usize>(&self, base: u32, w: [f32; 4], l: f32) -> ([f32; 4], f32) {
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
            w0 * f32x4::from(r0[b].0)
                + w1 * f32x4::from(r0[k1 + b].0)
                + w2 * f32x4::from(r1[b].0)
                + w3 * f32x4::from(r1[k1 + b].0)
        };
        let v0 = fetch(0);
        let tau = l * v0.to_array()[3];
        let u = f32x4::splat(l * self.inv_lmax);
        let mut p = v0;
        for b in 1..k1 {
            p = p * u + fetch(b);
        }
        // fast_max/fast_min are maxps/minps: a NaN lane gives the second operand, as
        // f32::max(NaN, 0) does.
        let p = p.fast_max(f32x4::ZERO).fast_min(f32x4::ONE);
        (p.to_array(), tau)
    }

    /// [`PolyMethod::blend`] for two segments at once, one in each 128-bit half of a
    /// 256-bit register: the same operations per lane in the same order (products and sums,
    /// no fused multiply-add), hence the same bits, with half the arithmetic instructions
    /// (callgrind, `segment_speed poly2` on spiky: 77.5 → 70.6 instructions a segment; the
    /// PT raster's `poly2` shading 78.7 → 71.9 a fragment).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn blend_pair<const N: usize>(
        &self,
        base: [u32; 2],
        w: [[f32; 2]; 4],
        l: [f32; 2],
        (oa, ob): (&mut [f32; 4], &mut [f32; 4]),
    ) -> [f32; 2] {
        use std::arch::x86_64::*;
        let k1 = N + 1;
        let t = &self.texels;
        let row = self.n * k1;
        // One bounds check per quad, as in `blend`.
        let quad = |b: u32| {
            let b0 = b as usize * k1;
            &t[b0..b0 + row + 2 * k1]
        };
        let (qa, qb) = (quad(base[0]), quad(base[1]));
        let (a0, a1) = (&qa[..2 * k1], &qa[row..]);
        let (b0, b1) = (&qb[..2 * k1], &qb[row..]);
        // Segment a in the low half, b in the high half.
        // A pair of values to the two halves: one 8-byte load and a lane permutation.
        let lanes = _mm256_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1);
        let halves = |v: &[f32; 2]| {
            // SAFETY: `v` is 8 readable bytes; `_mm_load_sd` reads 8 bytes unaligned.
            #[allow(unsafe_code)]
            let x = unsafe { _mm_castpd_ps(_mm_load_sd(v.as_ptr().cast::<f64>())) };
            _mm256_permutevar8x32_ps(_mm256_castps128_ps256(x), lanes)
        };
        let wv: [__m256; 4] = std::array::from_fn(|q| halves(&w[q]));
        let ld = |x: &Texel, y: &Texel| {
            // SAFETY: both are 16 readable bytes (`[f32; 4]`); unaligned loads allowed.
            #[allow(unsafe_code)]
            unsafe {
                _mm256_loadu2_m128(y.0.as_ptr(), x.0.as_ptr())
            }
        };
        let fetch = |b: usize| {
            let s = _mm256_mul_ps(wv[0], ld(&a0[b], &b0[b]));
            let s = _mm256_add_ps(s, _mm256_mul_ps(wv[1], ld(&a0[k1 + b], &b0[k1 + b])));
            let s = _mm256_add_ps(s, _mm256_mul_ps(wv[2], ld(&a1[b], &b1[b])));
            _mm256_add_ps(s, _mm256_mul_ps(wv[3], ld(&a1[k1 + b], &b1[k1 + b])))
        };
        let v0 = fetch(0);
        let mut e = [0.0f32; 8];
        // SAFETY: `e` is 32 writable bytes; unaligned store allowed.
        #[allow(unsafe_code)]
        unsafe {
            _mm256_storeu_ps(e.as_mut_ptr(), v0)
        };
        let tau = [l[0] * e[3], l[1] * e[7]];
        let u = halves(&[l[0] * self.inv_lmax, l[1] * self.inv_lmax]);
        let mut p = v0;
        for b in 1..k1 {
            p = _mm256_add_ps(_mm256_mul_ps(p, u), fetch(b));
        }
        // maxps/minps with the bound second: a NaN lane gives the bound's operand, as
        // `f32x4::fast_max`/`fast_min` in `blend` do.
        let p = _mm256_min_ps(_mm256_max_ps(p, _mm256_setzero_ps()), _mm256_set1_ps(1.0));
        // SAFETY: `oa` and `ob` are 16 writable bytes each; unaligned stores allowed.
        #[allow(unsafe_code)]
        unsafe {
            _mm256_storeu2_m128(ob.as_mut_ptr(), oa.as_mut_ptr(), p)
        };
        tau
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
    #[inline(always)]
    fn batch<const N: usize>(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        // Stage 2 two segments a 256-bit register where the CPU has AVX2 (checked once per
        // batch: the checked flag is what makes `blend_pair`'s call sound).
        let pairs = crate::simd::avx2_fma();
        let mut w = Scratch {
            base: [0; CHUNK],
            w: [[0.0; CHUNK]; 4],
            len: [0.0; CHUNK],
            tau: [0.0; CHUNK],
        };
        crate::simd::for_blocks(
            segs,
            out,
            #[inline(always)]
            |s, o| self.block::<N>(s, o, &mut w, pairs),
            #[inline(always)]
            |s| self.eval::<N>(s.sf, s.sb, s.l),
        );
    }

    /// One block of [`CHUNK`] segments through the stages (fixed trip counts: no
    /// per-segment iterator bookkeeping, no scalar epilogue).
    // Indexed loops on purpose: several arrays per segment index, constant trip counts.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn block<const N: usize>(
        &self,
        sc: &[Segment; CHUNK],
        oc: &mut [[f32; 4]; CHUNK],
        w: &mut Scratch,
        pairs: bool,
    ) {
        for k in 0..CHUNK {
            let (c, l) = self.coords(sc[k].sf, sc[k].sb, sc[k].l);
            (w.base[k], w.len[k]) = (c.base, l);
            for (wq, cw) in w.w.iter_mut().zip(c.w) {
                wq[k] = cw;
            }
        }
        #[cfg(target_arch = "x86_64")]
        if pairs {
            for j in 0..CHUNK / 2 {
                let (a, b) = (2 * j, 2 * j + 1);
                // Each corner's weights of the two segments (adjacent in the SoA scratch).
                let wq = [
                    [w.w[0][a], w.w[0][b]],
                    [w.w[1][a], w.w[1][b]],
                    [w.w[2][a], w.w[2][b]],
                    [w.w[3][a], w.w[3][b]],
                ];
                let (oa, ob) = oc[a..=b].split_at_mut(1);
                // SAFETY: `pairs` is true only where the CPU supports AVX2 and FMA
                // (`batch` checked), which is all `blend_pair` requires.
                #[allow(unsafe_code)]
                let tau = unsafe {
                    self.blend_pair::<N>(
                        [w.base[a], w.base[b]],
                        wq,
                        [w.len[a], w.len[b]],
                        (&mut oa[0], &mut ob[0]),
                    )
                };
                (w.tau[a], w.tau[b]) = (tau[0], tau[1]);
            }
        }
        if !pairs {
            for k in 0..CHUNK {
                let wk = [w.w[0][k], w.w[1][k], w.w[2][k], w.w[3][k]];
                (oc[k], w.tau[k]) = self.blend::<N>(w.base[k], wk, w.len[k]);
            }
        }
        // Stage 3 as two loops, the first vectorised 8 wide (the branch hoisted out).
        if self.exp_table {
            w.tau.iter_mut().for_each(|t| *t = self.exp.lookup(*t));
        } else {
            w.tau.iter_mut().for_each(|t| *t = one_minus_exp_f32(*t));
        }
        for k in 0..CHUNK {
            oc[k] = premultiply(oc[k], w.tau[k]);
        }
        // Segments with an end outside the domain, redone by the per-segment path. The test
        // is a separate OR reduction: inside stage 1 it kept that loop from vectorising.
        if self.outside.any_outside(sc) {
            for s in sc.iter().zip(oc.iter_mut()) {
                if self.outside.either_outside(s.0.sf, s.0.sb) {
                    *s.1 = self.eval::<N>(s.0.sf, s.0.sb, s.0.l);
                }
            }
        }
    }
}

/// Per-block intermediate values of [`PolyMethod::batch`] (about 1.5 KiB, in L1).
struct Scratch {
    base: [u32; CHUNK],
    /// Bilinear weights, one array per corner (SoA: stage 1 stores them 8 wide).
    w: [[f32; CHUNK]; 4],
    len: [f32; CHUNK],
    tau: [f32; CHUNK],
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

/// Segments per block of the staged batch kernel.
const CHUNK: usize = 64;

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
