//! Analytic scalar fields on the cube `[-1, 1]³`.

use std::f64::consts::PI;

/// The golden ratio φ.
const PHI: f64 = 1.618_033_988_749_895;

/// An analytic field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// Marschner & Lobb 1994, `f_M = 6`, `α = 0.25`, range `[0, 1]`.
    MarschnerLobb,
    /// A C60-like molecule: a sum of Gaussians (σ = [`BUCKY_SIGMA`]) on the 60 vertices of a
    /// truncated icosahedron scaled to circumradius [`BUCKY_RADIUS`].
    Buckyball,
    /// A smooth, low-frequency field with a few lobes ("prototype"), range ≈ `[0, 1]`.
    Prototype,
}

/// Circumradius of the buckyball's atom shell in the unit cube.
pub const BUCKY_RADIUS: f64 = 0.7;
/// Width of each atom's Gaussian.
pub const BUCKY_SIGMA: f64 = 0.08;

/// The 60 vertices of the truncated icosahedron with edge length 2: the even permutations
/// of `(0, ±1, ±3φ)`, `(±1, ±(2 + φ), ±2φ)` and `(±φ, ±2, ±φ³)`.
pub fn truncated_icosahedron() -> Vec<[f64; 3]> {
    let bases = [
        [0.0, 1.0, 3.0 * PHI],
        [1.0, 2.0 + PHI, 2.0 * PHI],
        [PHI, 2.0, PHI * PHI * PHI],
    ];
    let mut out = Vec::with_capacity(60);
    for b in bases {
        for signs in 0..8u32 {
            let v = [
                if signs & 1 != 0 { -b[0] } else { b[0] },
                if signs & 2 != 0 { -b[1] } else { b[1] },
                if signs & 4 != 0 { -b[2] } else { b[2] },
            ];
            // Skip sign flips of a zero coordinate (they repeat a point).
            if (0..3).any(|a| b[a] == 0.0 && signs & (1 << a) != 0) {
                continue;
            }
            for r in 0..3 {
                out.push([v[r % 3], v[(r + 1) % 3], v[(r + 2) % 3]]);
            }
        }
    }
    out
}

impl Field {
    /// The value at `p` (in `[-1, 1]³`).
    pub fn eval(&self, p: [f64; 3], atoms: &[[f64; 3]]) -> f64 {
        let [x, y, z] = p;
        match self {
            Field::MarschnerLobb => {
                let (fm, a) = (6.0, 0.25);
                let r = (x * x + y * y).sqrt();
                let rho_r = (2.0 * PI * fm * (PI * r / 2.0).cos()).cos();
                (1.0 - (PI * z / 2.0).sin() + a * (1.0 + rho_r)) / (2.0 * (1.0 + a))
            }
            Field::Buckyball => {
                let s2 = 2.0 * BUCKY_SIGMA * BUCKY_SIGMA;
                atoms
                    .iter()
                    .map(|c| {
                        let d2 = (x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2);
                        (-d2 / s2).exp()
                    })
                    .sum()
            }
            Field::Prototype => {
                let blob = |cx: f64, cy: f64, cz: f64, w: f64| {
                    (-((x - cx).powi(2) + (y - cy).powi(2) + (z - cz).powi(2)) / w).exp()
                };
                0.15 + 0.6 * blob(0.3, -0.2, 0.1, 0.3)
                    + 0.35 * blob(-0.4, 0.4, -0.3, 0.15)
                    + 0.1 * (2.0 * x + 0.5).sin() * (1.5 * y).cos()
            }
        }
    }

    /// The atom centres that [`Field::eval`] needs (empty unless `Buckyball`).
    pub fn atoms(&self) -> Vec<[f64; 3]> {
        match self {
            Field::Buckyball => {
                let v = truncated_icosahedron();
                let r = (1.0 + 9.0 * PHI * PHI).sqrt();
                v.into_iter()
                    .map(|p| p.map(|c| c * BUCKY_RADIUS / r))
                    .collect()
            }
            _ => Vec::new(),
        }
    }

    /// The field's point-scalar name.
    pub fn name(&self) -> &'static str {
        match self {
            Field::MarschnerLobb => "marschner-lobb",
            Field::Buckyball => "buckyball",
            Field::Prototype => "prototype",
        }
    }
}
