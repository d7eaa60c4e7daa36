//! `analytic` in f32: the CPU twin of `shaders/analytic.wgsl` (same operations in the same
//! order), and the TF's linear cells that the shader reads from storage buffers.
//!
//! The segment is split at the TF's knots exactly as `fits::analytic` splits it (same
//! cells, same walk), each piece composed front to back from its weights
//! `w_f = 1 − Ψ`, `w_b = Ψ − ζ` (`C_piece = κ_f·w_f + κ_b·w_b`, SPEC §2). The weights of a
//! piece with optical depths `p`, `q` at its ends:
//! - `max(p, q) ≤` [`QUADRATURE_DEPTH`]: Gauss–Legendre with [`GL_NODES`] nodes of
//!   `w_f = ∫₀¹ (1 − e^{−τ(u)}) du` and `w_b = ∫₀¹ e^{−τ(u)}(1 − e^{−(τ(1) − τ(u))}) du`,
//!   `τ(u) = p·u + (q − p)·u²/2`, both integrands through `one_minus_exp_f32`, so neither
//!   weight is a difference of nearly equal numbers (the closed form's `1 − Ψ` would lose
//!   all digits for thin pieces in f32). The integrand is entire; with `|τ'| ≤ 8` the
//!   8-node rule errs below 5e-9.
//! - deeper pieces: the closed form, `Ψ = √π/(2b)·(erfcx(p/2b) − ζ·erfcx(q/2b))` for
//!   increasing extinction and `Ψ = (D(p/2b) − ζ·D(q/2b))/b` for decreasing (`b² =
//!   |q − p|/2`, `D` Dawson's integral), where `ζ ≤ e^{−4}` keeps the difference
//!   well-conditioned; `erfcx` is Numerical Recipes' `erfcc` with the `e^{z²}` factor
//!   cancelled analytically (fractional error < 1.2e-7 for all `z ≥ 0`), `D` Rybicki's
//!   method (`h = 0.4`, 6 terms); a piece with `b ≤ 1e-4·max(p, q)` uses the mean depth.
//!
//! Opacity is `1 − e^{−Στ}` through `one_minus_exp_f32`. Accuracy against the f64
//! `analytic`: the `analytic_f32_*` tests in `tests/gpu.rs`.

use fits::TransferFunction;
use fits::tables::one_minus_exp_f32;

/// Pieces up to this optical depth (at either end) take the quadrature.
pub const QUADRATURE_DEPTH: f32 = 8.0;

/// Gauss–Legendre nodes of the quadrature branch.
pub const GL_NODES: usize = 8;

/// One linear cell of the TF, as the shader reads it. Must be kept in sync with `Cell` in
/// `shaders/analytic.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Cell {
    /// Left end of the cell (where `rho0`, `k0` hold).
    pub s0: f32,
    /// `ρ(s0)`.
    pub rho0: f32,
    /// `dρ/ds`.
    pub drho: f32,
    /// Padding to 16 bytes.
    pub pad: f32,
    /// `κ(s0)` (A unused).
    pub k0: [f32; 4],
    /// `dκ/ds` (A unused).
    pub dk: [f32; 4],
}

impl Cell {
    #[inline]
    fn rho(&self, s: f32) -> f32 {
        (self.rho0 + self.drho * (s - self.s0)).max(0.0)
    }

    #[inline]
    fn kappa(&self, s: f32) -> [f32; 3] {
        let d = s - self.s0;
        [0, 1, 2].map(|c| self.k0[c] + self.dk[c] * d)
    }
}

/// The f32 analytic integrator: the TF's knots and cells (as `fits::analytic` builds them,
/// rounded to f32) and the quadrature rule.
#[derive(Clone, Debug)]
pub struct AnalyticF32 {
    /// Every knot, sorted, deduplicated.
    pub knots: Vec<f32>,
    /// `cells[i]` covers `(knots[i−1], knots[i])`; the first and last are the clamped ends.
    pub cells: Vec<Cell>,
    /// Gauss–Legendre nodes on `[0, 1]`.
    pub gl_u: [f32; GL_NODES],
    /// Their weights (summing to 1).
    pub gl_w: [f32; GL_NODES],
}

impl AnalyticF32 {
    /// The cells of `tf` (the construction of `fits::analytic::Analytic::new`).
    pub fn new(tf: &TransferFunction) -> Self {
        let knots = tf.knots().to_vec();
        let n = knots.len();
        let mut cells = Vec::with_capacity(n + 1);
        for i in 0..=n {
            let (s0, rho0, drho, k0, dk) = if i == 0 || i == n {
                let s = if i == 0 { knots[0] } else { knots[n - 1] };
                let side = if i == 0 { s - 1.0 } else { s + 1.0 };
                let p = tf.piece(side, s);
                (s, p.rho[1], 0.0, p.kappa[1], [0.0; 3])
            } else {
                let (a, b) = (knots[i - 1], knots[i]);
                let p = tf.piece(a, b);
                let w = b - a;
                (
                    a,
                    p.rho[0],
                    (p.rho[1] - p.rho[0]) / w,
                    p.kappa[0],
                    [0, 1, 2].map(|c| (p.kappa[1][c] - p.kappa[0][c]) / w),
                )
            };
            let v4 = |v: [f64; 3]| [v[0] as f32, v[1] as f32, v[2] as f32, 0.0];
            cells.push(Cell {
                s0: s0 as f32,
                rho0: rho0 as f32,
                drho: drho as f32,
                pad: 0.0,
                k0: v4(k0),
                dk: v4(dk),
            });
        }
        let (u, w) = fits::tables::fit::gauss_legendre01(GL_NODES);
        AnalyticF32 {
            knots: knots.iter().map(|&k| k as f32).collect(),
            cells,
            gl_u: std::array::from_fn(|k| u[k] as f32),
            gl_w: std::array::from_fn(|k| w[k] as f32),
        }
    }

    fn count_le(&self, s: f32) -> usize {
        self.knots.partition_point(|&k| k <= s)
    }

    fn count_lt(&self, s: f32) -> usize {
        self.knots.partition_point(|&k| k < s)
    }

    /// `[w_f, w_b, ζ]` of a piece with end depths `p`, `q` (see the module documentation).
    pub fn weights(&self, p: f32, q: f32) -> [f32; 3] {
        let zeta = (-(0.5 * (p + q))).exp();
        let m = p.max(q);
        if m <= QUADRATURE_DEPTH {
            let d = q - p;
            let (mut wf, mut wb) = (0.0f32, 0.0f32);
            for k in 0..GL_NODES {
                let u = self.gl_u[k];
                let tau = p * u + 0.5 * d * (u * u);
                let rest = p * (1.0 - u) + 0.5 * d * (1.0 - u * u);
                wf += self.gl_w[k] * one_minus_exp_f32(tau);
                wb += self.gl_w[k] * ((-tau).exp() * one_minus_exp_f32(rest));
            }
            return [wf, wb, zeta];
        }
        let psi = closed_psi(p, q, zeta);
        [1.0 - psi, psi - zeta, zeta]
    }

    /// The segment's premultiplied RGBA in f32 (zero for `l ≤ 0`, NaN or non-finite
    /// scalars).
    pub fn integrate(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        self.integrate_with(sf, sb, l, |p, q| self.weights(p, q))
    }

    /// [`AnalyticF32::integrate`] with the per-piece weights `[w_f, w_b, ζ]` from
    /// `weights(p, q)`: the split and composition of `shaders/pieces.wgsl`, shared with
    /// `partial` ([`super::partial::PartialF32`]).
    pub fn integrate_with(
        &self,
        sf: f32,
        sb: f32,
        l: f32,
        weights: impl Fn(f32, f32) -> [f32; 3],
    ) -> [f32; 4] {
        if l.is_nan() || l <= 0.0 || !sf.is_finite() || !sb.is_finite() {
            return [0.0; 4];
        }
        let mut acc = Acc::default();
        if sf == sb {
            let c = &self.cells[self.count_le(sf)];
            let tau = c.rho(sf) * l;
            acc.add(c, sf, sf, tau, tau, weights(tau, tau));
            return acc.finish();
        }
        let scale = l / (sb - sf);
        let mut piece = |i: usize, s0: f32, s1: f32| {
            let dt = (s1 - s0) * scale;
            if dt > 0.0 {
                let c = &self.cells[i];
                let (p, q) = (c.rho(s0) * dt, c.rho(s1) * dt);
                acc.add(c, s0, s1, p, q, weights(p, q));
            }
        };
        if sf < sb {
            let (start, end) = (self.count_le(sf), self.count_lt(sb));
            let mut s0 = sf;
            for i in start..end {
                piece(i, s0, self.knots[i]);
                s0 = self.knots[i];
            }
            piece(end, s0, sb);
        } else {
            let (start, end) = (self.count_le(sb), self.count_lt(sf));
            let mut s0 = sf;
            for i in (start..end).rev() {
                piece(i + 1, s0, self.knots[i]);
                s0 = self.knots[i];
            }
            piece(start, s0, sb);
        }
        acc.finish()
    }
}

/// Front-to-back composition of pieces.
#[derive(Default)]
struct Acc {
    c: [f32; 3],
    t: f32,
    tau: f32,
    started: bool,
}

impl Acc {
    fn add(&mut self, cell: &Cell, s0: f32, s1: f32, p: f32, q: f32, w: [f32; 3]) {
        if !self.started {
            self.t = 1.0;
            self.started = true;
        }
        let [wf, wb, zeta] = w;
        let (kf, kb) = (cell.kappa(s0), cell.kappa(s1));
        for ch in 0..3 {
            self.c[ch] += self.t * (kf[ch] * wf + kb[ch] * wb);
        }
        self.t *= zeta;
        self.tau += 0.5 * (p + q);
    }

    fn finish(&self) -> [f32; 4] {
        [self.c[0], self.c[1], self.c[2], one_minus_exp_f32(self.tau)]
    }
}

/// `Ψ` in closed form for a piece deeper than [`QUADRATURE_DEPTH`].
fn closed_psi(p: f32, q: f32, zeta: f32) -> f32 {
    let m = p.max(q);
    let d = q - p;
    let b = (0.5 * d.abs()).sqrt();
    if b <= 1e-4 * m {
        let t = 0.5 * (p + q);
        return one_minus_exp_f32(t) / t;
    }
    let inv2b = 0.5 / b;
    if d > 0.0 {
        (0.886_226_9 / b) * (erfcx_f32(p * inv2b) - zeta * erfcx_f32(q * inv2b))
    } else {
        (dawson_f32(p * inv2b) - zeta * dawson_f32(q * inv2b)) / b
    }
}

/// `erfcx(z) = e^{z²}·erfc(z)` for `z ≥ 0`: Numerical Recipes' `erfcc` Chebyshev fit with
/// the `e^{−z²}` factor left out (fractional error < 1.2e-7).
pub fn erfcx_f32(z: f32) -> f32 {
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -1.265_512_2
        + t * (1.000_023_7
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_204
                                + t * (1.488_515_9 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    t * poly.exp()
}

/// Dawson's integral `D(x) = e^{−x²}∫₀ˣ e^{t²} dt` for `x ≥ 0` (Rybicki's method as in
/// Numerical Recipes, `h = 0.4`, 6 terms; the series to `x⁷` below 0.2).
pub fn dawson_f32(x: f32) -> f32 {
    const H: f32 = 0.4;
    if x < 0.2 {
        let x2 = x * x;
        return x * (1.0 - (2.0 / 3.0) * x2 * (1.0 - 0.4 * x2 * (1.0 - (2.0 / 7.0) * x2)));
    }
    let n0 = 2.0 * (0.5 * x / H + 0.5).floor();
    let xp = x - n0 * H;
    let mut e1 = (2.0 * xp * H).exp();
    let e2 = e1 * e1;
    let mut d1 = n0 + 1.0;
    let mut d2 = d1 - 2.0;
    let mut sum = 0.0f32;
    for i in 1..=6 {
        let c = (-((2.0 * i as f32 - 1.0) * H).powi(2)).exp();
        sum += c * (e1 / d1 + 1.0 / (d2 * e1));
        d1 += 2.0;
        d2 -= 2.0;
        e1 *= e2;
    }
    0.564_189_6 * (-xp * xp).exp() * sum
}
