//! Polynomial fits in the normalised thickness `u = l / l_max ∈ [0, 1]` (SPEC §2 `--fit`):
//! interpolation through `n + 1` nodes (a Vandermonde system, inverted once for all texels)
//! and weighted least squares over many nodes (normal equations per texel, Cholesky).
//!
//! Fitting in `u` rather than `l` keeps the Vandermonde matrix's condition independent of
//! the world's length unit (`l_max = 100` would otherwise put `100⁴` into a degree-4
//! system); a coefficient `d_i` of `uⁱ` is the slides' `C_i = d_i / l_maxⁱ`.

use nalgebra::DMatrix;

use super::TableError;

/// The slice positions of `--fit slice`: `u_j = j / n`, `j = 0..n` (so `l_j = j·l_max/n`,
/// where `u = 0` stands for the `l → 0` limit). `poly0` has the single node `u = 0`: its
/// one table is the average colour `∫κρ / ∫ρ` of the segment, independent of `l`.
pub fn slice_nodes(order: usize) -> Vec<f64> {
    if order == 0 {
        return vec![0.0];
    }
    (0..=order).map(|j| j as f64 / order as f64).collect()
}

/// The `n + 1` Chebyshev nodes (of the first kind) of `[0, 1]`, ascending:
/// `u_k = (1 − cos((2k + 1)π / (2n + 2))) / 2`. All lie strictly inside, so the `l → 0`
/// limit is never needed.
pub fn cheb_nodes(order: usize) -> Vec<f64> {
    let m = (order + 1) as f64;
    (0..=order)
        .map(|k| 0.5 * (1.0 - ((2 * k + 1) as f64 * std::f64::consts::PI / (2.0 * m)).cos()))
        .collect()
}

/// Gauss–Legendre nodes and weights on `[0, 1]` (`m ≥ 1` points, exact for polynomials of
/// degree `2m − 1`; the weights sum to 1). Newton iteration on `P_m` from the usual
/// asymptotic initial guesses, to f64 precision.
pub fn gauss_legendre01(m: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; m];
    let mut w = vec![0.0; m];
    for i in 0..m.div_ceil(2) {
        // Root i of P_m in (-1, 1), descending from near 1.
        let mut z = ((i as f64 + 0.75) / (m as f64 + 0.5) * std::f64::consts::PI).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (p, d) = legendre(m, z);
            dp = d;
            let dz = p / d;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        let (_, d) = legendre(m, z);
        if d.is_finite() {
            dp = d;
        }
        let wi = 2.0 / ((1.0 - z * z) * dp * dp);
        // Map [-1, 1] → [0, 1]: u = (1 − z)/2 ascending from the root nearest 1.
        x[i] = 0.5 * (1.0 - z);
        x[m - 1 - i] = 0.5 * (1.0 + z);
        w[i] = 0.5 * wi;
        w[m - 1 - i] = 0.5 * wi;
    }
    (x, w)
}

/// `(P_m(z), P_m'(z))` by the three-term recurrence.
fn legendre(m: usize, z: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, z);
    if m == 0 {
        return (1.0, 0.0);
    }
    for k in 2..=m {
        let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
        p0 = p1;
        p1 = p2;
    }
    (p1, m as f64 * (z * p1 - p0) / (z * z - 1.0))
}

/// Interpolation through `n + 1` nodes: the inverse of the Vandermonde matrix
/// `V_jk = u_jᵏ`, computed once (LU, f64) and applied to every texel's values.
#[derive(Clone, Debug)]
pub struct Interpolator {
    inv: DMatrix<f64>,
}

impl Interpolator {
    /// For distinct nodes `u` (the polynomial's degree is `u.len() − 1`).
    pub fn new(u: &[f64]) -> Result<Self, TableError> {
        let m = u.len();
        let v = DMatrix::from_fn(m, m, |j, k| u[j].powi(k as i32));
        let inv = v.try_inverse().ok_or_else(|| {
            TableError::BadOption(format!("interpolation nodes {u:?} are not distinct"))
        })?;
        Ok(Interpolator { inv })
    }

    /// Coefficients `d_k` (of `uᵏ`, `k = 0..n`) of the polynomial through `values[j]` at
    /// node `j`, per RGB channel.
    pub fn coeffs(&self, values: &[[f64; 3]], out: &mut [[f64; 3]]) {
        let m = self.inv.nrows();
        debug_assert!(values.len() == m && out.len() == m);
        for (k, o) in out.iter_mut().enumerate() {
            let mut acc = [0.0; 3];
            for (j, v) in values.iter().enumerate() {
                let a = self.inv[(k, j)];
                for ch in 0..3 {
                    acc[ch] += a * v[ch];
                }
            }
            *o = acc;
        }
    }
}

/// Weighted least squares of degree `order` over fixed nodes `u_m` with per-texel weights
/// `w_m`: minimises `Σ_m w_m (p(u_m) − g_m)²` per channel by the normal equations
/// `(Φᵀ W Φ) d = Φᵀ W g` in the monomial basis, solved by Cholesky. For `order ≤ 4` on
/// `[0, 1]` the Gram matrix is a weighted Hilbert-like matrix (the unweighted 5 × 5
/// Hilbert matrix has condition 4.8e5), so f64 keeps some 10 digits of the coefficients,
/// far more than any table stores; `lsq_not_worse_than_slice` checks the optimality.
#[derive(Clone, Debug)]
pub struct WeightedLsq {
    order: usize,
    /// `φ_k(u_m) = u_mᵏ`, `basis[m·(order+1) + k]`.
    basis: Vec<f64>,
    nodes: usize,
}

impl WeightedLsq {
    /// For the given nodes; needs more nodes than coefficients.
    pub fn new(u: &[f64], order: usize) -> Result<Self, TableError> {
        if u.len() <= order {
            return Err(TableError::BadOption(format!(
                "least squares of degree {order} needs more than {order} nodes, got {}",
                u.len()
            )));
        }
        let basis = u
            .iter()
            .flat_map(|&x| (0..=order).map(move |k| x.powi(k as i32)))
            .collect();
        Ok(WeightedLsq {
            order,
            basis,
            nodes: u.len(),
        })
    }

    /// Solves for one texel: `w[m] ≥ 0` weights and `g[m]` RGB values at the nodes; writes
    /// `d_k` (`k = 0..=order`) into `out`. Returns `false`, leaving `out` untouched, where
    /// the weighted Gram matrix is singular (fewer positively weighted nodes than
    /// coefficients); the caller then falls back to interpolation.
    pub fn solve(&self, w: &[f64], g: &[[f64; 3]], out: &mut [[f64; 3]]) -> bool {
        let k1 = self.order + 1;
        debug_assert!(w.len() == self.nodes && g.len() == self.nodes && out.len() == k1);
        // Normalise the weights by their largest so tiny-α texels do not underflow.
        let wmax = w.iter().copied().fold(0.0, f64::max);
        if !wmax.is_finite() || wmax <= 0.0 {
            return false;
        }
        let mut gram = DMatrix::<f64>::zeros(k1, k1);
        let mut rhs = DMatrix::<f64>::zeros(k1, 3);
        for m in 0..self.nodes {
            let wm = w[m] / wmax;
            if wm == 0.0 {
                continue;
            }
            let phi = &self.basis[m * k1..(m + 1) * k1];
            for a in 0..k1 {
                let wa = wm * phi[a];
                for b in a..k1 {
                    gram[(a, b)] += wa * phi[b];
                }
                for ch in 0..3 {
                    rhs[(a, ch)] += wa * g[m][ch];
                }
            }
        }
        for a in 0..k1 {
            for b in 0..a {
                gram[(a, b)] = gram[(b, a)];
            }
        }
        let Some(ch) = gram.cholesky() else {
            return false;
        };
        let d = ch.solve(&rhs);
        if d.iter().any(|v| !v.is_finite()) {
            return false;
        }
        for (k, o) in out.iter_mut().enumerate() {
            *o = [d[(k, 0)], d[(k, 1)], d[(k, 2)]];
        }
        true
    }
}

/// `Σ_k d_k uᵏ` per channel (Horner), in f64: the fitted chromaticity.
pub fn eval_poly(d: &[[f64; 3]], u: f64) -> [f64; 3] {
    let mut p = [0.0; 3];
    for c in d.iter().rev() {
        for ch in 0..3 {
            p[ch] = p[ch] * u + c[ch];
        }
    }
    p
}

/// Residual check helper: the weighted RMS of `p − g` over the nodes, per channel summed
/// (for tests of optimality).
pub fn weighted_rms(d: &[[f64; 3]], u: &[f64], w: &[f64], g: &[[f64; 3]]) -> f64 {
    let mut s = 0.0;
    let mut ws = 0.0;
    for ((&x, &wm), gm) in u.iter().zip(w).zip(g) {
        let p = eval_poly(d, x);
        for ch in 0..3 {
            s += wm * (p[ch] - gm[ch]).powi(2);
        }
        ws += wm;
    }
    if ws > 0.0 { (s / ws).sqrt() } else { 0.0 }
}
