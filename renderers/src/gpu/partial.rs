//! `partial` in f32: the CPU twin of `shaders/partial.wgsl` (same operations in the same
//! order). The f64 method (`fits::partial`, Moreland & Angel 2004) splits each segment at
//! the TF's knots as `analytic` does and looks each piece's `Ψ(p, q)` up in a
//! TF-independent 2D table; the GPU does the same in f32: the split and composition of
//! [`AnalyticF32::integrate_with`] (`shaders/pieces.wgsl`), the same table texels (the
//! CPU's dequantised values, uploaded at the `--precision` format), and per piece
//! - `α = 1 − e^{−τ}`, `τ = (p + q)/2`, by `one_minus_exp_f32`, `ζ = e^{−τ}` (the f64
//!   method's `alpha_and_transmittance` in f32),
//! - the texel coordinates `x = γ(p)·(n − 1)`, `γ(p) = p/(1 + p)`, cell clamped to
//!   `n − 2`, and the bilinear interpolation in f32 (the f64 method's `coord`/`fetch`),
//! - the front weight `1 − Ψ` clamped to `[0, α]`, the back weight `α − front`.
//!
//! Where the f32 arithmetic differs from the f64 method: the coordinates of the lookup
//! (relative rounding 6e-8 of `x`, times the table's slope), `α`, `ζ` and the split's piece
//! depths, and the composition, each rounded to f32. Accuracy against the f64 `partial`:
//! the `partial_f32_twin_against_f64` test in `tests/gpu.rs`.

use fits::partial::Partial;
use fits::tables::one_minus_exp_f32;

use super::analytic::AnalyticF32;

/// The f32 partial pre-integration: `analytic`'s f32 split and the Ψ table.
#[derive(Clone, Debug)]
pub struct PartialF32 {
    /// The split into pieces (cells of the TF).
    pub pieces: AnalyticF32,
    /// Nodes per axis of the Ψ table.
    pub n: usize,
    /// The table's texels as the CPU holds them (dequantised f32, front depth fastest).
    pub texels: Vec<f32>,
}

impl PartialF32 {
    /// The twin of `m` (its TF's cells, its table's texels).
    pub fn new(m: &Partial) -> Self {
        PartialF32 {
            pieces: AnalyticF32::new(m.tf()),
            n: m.table().size(),
            texels: m.table().texels().to_vec(),
        }
    }

    /// Bilinear lookup of `Ψ(p, q)`, as `psi_lookup` in `partial.wgsl`.
    pub fn lookup(&self, p: f32, q: f32) -> f32 {
        let scale = (self.n - 1) as f32;
        let x = p / (1.0 + p) * scale;
        let y = q / (1.0 + q) * scale;
        let last = self.n - 2;
        let i = (x.floor() as usize).min(last);
        let j = (y.floor() as usize).min(last);
        let (fx, fy) = (x - i as f32, y - j as f32);
        let t = |i: usize, j: usize| self.texels[j * self.n + i];
        let (a, b) = (t(i, j), t(i + 1, j));
        let (c, d) = (t(i, j + 1), t(i + 1, j + 1));
        let lo = a + (b - a) * fx;
        let hi = c + (d - c) * fx;
        lo + (hi - lo) * fy
    }

    /// `[w_f, w_b, ζ]` of a piece with end depths `p`, `q`.
    pub fn weights(&self, p: f32, q: f32) -> [f32; 3] {
        let tau = 0.5 * (p + q);
        let alpha = one_minus_exp_f32(tau);
        let zeta = (-tau).exp();
        let front = (1.0 - self.lookup(p, q)).max(0.0).min(alpha);
        [front, alpha - front, zeta]
    }

    /// The segment's premultiplied RGBA in f32 (zero for `l ≤ 0`, NaN or non-finite
    /// scalars).
    pub fn integrate(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        self.pieces
            .integrate_with(sf, sb, l, |p, q| self.weights(p, q))
    }
}
