//! `analytic`: the closed form for piecewise-linear TFs (Williams, Max & Stein 1998; SPEC §2).
//!
//! The segment is split at every knot of either function that `S(t)` crosses, exactly where
//! [`crate::exact::split_points`] splits it (a unit test checks that the two agree), so an
//! opacity-only knot splits the segment as well as a colour-only one (VTK 9's linear
//! integrator drops the former). On each piece `ρ` and `κ` are linear in `t`, and the piece's
//! colour and opacity come from [`crate::special::piece_weights`]:
//! `C = κf·(1 − Ψ) + κb·(Ψ − ζ)`, `α = 1 − ζ`, composed front to back
//! (`C += T·C_piece`, `T *= ζ`). The segment's opacity is `1 − e^{−Στ}` from
//! [`crate::special::one_minus_exp_neg`] (exact for tiny depths) or, once `Στ ≥ ¼`, `1 − T`.
//!
//! The TF is preprocessed once into one linear *cell* per interval between consecutive knots
//! (plus the two clamped outer regions), so a piece's end values cost two multiply-adds each;
//! the values equal [`TransferFunction::piece`]'s to rounding.
//!
//! Everything is computed in f64; the f32 path widens its inputs and rounds the result.

use crate::segment::{Rgba, Segment, SegmentMethod};
use crate::special::{EXPM1_SERIES_DEPTH, PieceWeights, one_minus_exp_neg, piece_weights};
use crate::tf::TransferFunction;

/// One interval between consecutive knots (or an outer clamped region): `ρ(s)` and `κ(s)`
/// as `v0 + dv·(s − s0)`.
#[derive(Clone, Copy, Debug)]
struct Cell {
    s0: f64,
    rho0: f64,
    drho: f64,
    k0: [f64; 3],
    dk: [f64; 3],
}

impl Cell {
    #[inline(always)]
    fn rho(&self, s: f64) -> f64 {
        (self.rho0 + self.drho * (s - self.s0)).max(0.0)
    }

    #[inline(always)]
    fn kappa(&self, s: f64) -> [f64; 3] {
        let d = s - self.s0;
        [
            self.k0[0] + self.dk[0] * d,
            self.k0[1] + self.dk[1] * d,
            self.k0[2] + self.dk[2] * d,
        ]
    }
}

/// The closed-form integrator for one transfer function.
#[derive(Clone, Debug)]
pub struct Analytic {
    tf: TransferFunction,
    /// All knots of either function, sorted, deduplicated (the TF's own list).
    knots: Vec<f64>,
    /// `cells[i]` covers `(knots[i−1], knots[i])`; `cells[0]` and `cells[n]` the clamped
    /// outer regions.
    cells: Vec<Cell>,
}

impl Analytic {
    /// Preprocesses `tf` into its linear cells.
    pub fn new(tf: &TransferFunction) -> Self {
        let knots = tf.knots().to_vec();
        let n = knots.len();
        let mut cells = Vec::with_capacity(n + 1);
        for i in 0..=n {
            let cell = if i == 0 || i == n {
                // Clamped: constant at the end knot's outer value.
                let s = if i == 0 { knots[0] } else { knots[n - 1] };
                let side = if i == 0 { s - 1.0 } else { s + 1.0 };
                let p = tf.piece(side, s);
                Cell {
                    s0: s,
                    rho0: p.rho[1],
                    drho: 0.0,
                    k0: p.kappa[1],
                    dk: [0.0; 3],
                }
            } else {
                let (a, b) = (knots[i - 1], knots[i]);
                let p = tf.piece(a, b);
                let w = b - a;
                Cell {
                    s0: a,
                    rho0: p.rho[0],
                    drho: (p.rho[1] - p.rho[0]) / w,
                    k0: p.kappa[0],
                    dk: [
                        (p.kappa[1][0] - p.kappa[0][0]) / w,
                        (p.kappa[1][1] - p.kappa[0][1]) / w,
                        (p.kappa[1][2] - p.kappa[0][2]) / w,
                    ],
                }
            };
            cells.push(cell);
        }
        Analytic {
            tf: tf.clone(),
            knots,
            cells,
        }
    }

    /// The transfer function.
    pub fn tf(&self) -> &TransferFunction {
        &self.tf
    }

    /// Calls `f(cell, s0, s1)` for every piece of the segment in ray order, with the same
    /// split points as [`crate::exact::split_points`]. `sf != sb`.
    #[inline(always)]
    fn for_each_piece(&self, sf: f64, sb: f64, mut f: impl FnMut(&Cell, f64, f64)) {
        let k = &self.knots[..];
        let c = &self.cells[..];
        if sf < sb {
            let start = count_le(k, sf);
            let end = count_lt(k, sb);
            let mut s0 = sf;
            for i in start..end {
                f(&c[i], s0, k[i]);
                s0 = k[i];
            }
            f(&c[end], s0, sb);
        } else {
            let start = count_le(k, sb);
            let end = count_lt(k, sf);
            let mut s0 = sf;
            for i in (start..end).rev() {
                f(&c[i + 1], s0, k[i]);
                s0 = k[i];
            }
            f(&c[start], s0, sb);
        }
    }

    /// The segment's RGBA (see the module documentation). Non-finite scalars and `l ≤ 0`
    /// (or NaN) give [`Rgba::ZERO`], as `exact` does.
    #[inline]
    pub fn eval(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        self.eval_with(sf, sb, l, piece_weights)
    }

    /// The segment's RGBA with the per-piece weights from `weights(p, q)` (front and back
    /// optical depths of a piece): [`piece_weights`] for `analytic`, a table lookup for
    /// [`crate::partial`]. Splitting, cells and composition are shared.
    #[inline(always)]
    pub(crate) fn eval_with(
        &self,
        sf: f64,
        sb: f64,
        l: f64,
        weights: impl Fn(f64, f64) -> PieceWeights,
    ) -> Rgba {
        if l.is_nan() || l <= 0.0 || !sf.is_finite() || !sb.is_finite() {
            return Rgba::ZERO;
        }
        let ds = sb - sf;
        if ds == 0.0 {
            // One piece of constant ρ and κ (the right-continuous values, as `exact`).
            let i = count_le(&self.knots, sf);
            let cell = &self.cells[i];
            let tau = cell.rho(sf) * l;
            let w = weights(tau, tau);
            let kap = cell.kappa(sf);
            let a = w.front + w.back;
            return Rgba::new(a * kap[0], a * kap[1], a * kap[2], one_minus_exp_neg(tau));
        }
        let scale = l / ds;
        let mut trans = 1.0_f64;
        let mut tau = 0.0_f64;
        let mut c = [0.0_f64; 3];
        self.for_each_piece(sf, sb, |cell, s0, s1| {
            let dt = (s1 - s0) * scale;
            if dt.is_nan() || dt <= 0.0 {
                return;
            }
            let (p, q) = (cell.rho(s0) * dt, cell.rho(s1) * dt);
            let w = weights(p, q);
            let (kf, kb) = (cell.kappa(s0), cell.kappa(s1));
            for ch in 0..3 {
                c[ch] += trans * (kf[ch] * w.front + kb[ch] * w.back);
            }
            trans *= w.transmittance;
            tau += 0.5 * (p + q);
        });
        // Thin: the series keeps tiny α exact; deeper, 1 − T loses < 2 bits.
        let alpha = if tau < EXPM1_SERIES_DEPTH {
            one_minus_exp_neg(tau)
        } else {
            1.0 - trans
        };
        Rgba::new(c[0], c[1], c[2], alpha)
    }
}

/// Knots below which a linear, branch-free count beats a binary search (whose branches a
/// stream of unrelated segments mispredicts).
const LINEAR_SCAN_KNOTS: usize = 16;

/// Number of knots `≤ s` (sorted `k`): `partition_point(|x| x <= s)`.
#[inline(always)]
fn count_le(k: &[f64], s: f64) -> usize {
    if k.len() <= LINEAR_SCAN_KNOTS {
        k.iter().map(|&x| (x <= s) as usize).sum()
    } else {
        k.partition_point(|&x| x <= s)
    }
}

/// Number of knots `< s` (sorted `k`): `partition_point(|x| x < s)`.
#[inline(always)]
fn count_lt(k: &[f64], s: f64) -> usize {
    if k.len() <= LINEAR_SCAN_KNOTS {
        k.iter().map(|&x| (x < s) as usize).sum()
    } else {
        k.partition_point(|&x| x < s)
    }
}

impl SegmentMethod for Analytic {
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        self.eval(sf, sb, l)
    }

    #[inline]
    fn integrate_f32(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        self.eval(sf as f64, sb as f64, l as f64).to_f32()
    }

    fn integrate_batch(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        assert_eq!(segs.len(), out.len(), "integrate_batch: length mismatch");
        for (s, o) in segs.iter().zip(out.iter_mut()) {
            *o = self.eval(s.sf as f64, s.sb as f64, s.l as f64).to_f32();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tf::TfSource;

    fn golden_like() -> TransferFunction {
        TransferFunction::new(
            "t",
            vec![
                (0.0, [1.0, 0.2, 0.1]),
                (0.25, [0.9, 0.9, 0.1]),
                (0.5, [0.1, 0.9, 0.3]),
                (0.5, [0.2, 0.3, 1.0]),
                (1.0, [0.8, 0.8, 0.8]),
            ],
            vec![
                (0.0, 0.5),
                (0.3, 0.5),
                (0.35, 25.0),
                (0.4, 0.5),
                (0.7, 3.0),
                (0.7, 0.0),
                (0.85, 0.0),
                (1.0, 12.0),
            ],
            &TfSource::Code,
        )
        .unwrap()
    }

    /// The pieces visited are exactly `exact::split_points`'s, with `TransferFunction::piece`'s
    /// values at their ends (to rounding).
    /// 21 extinction knots: more than `LINEAR_SCAN_KNOTS`, so the binary-search path.
    fn many_knots() -> TransferFunction {
        TransferFunction::new(
            "many",
            vec![(0.0, [0.1, 0.5, 0.9]), (1.0, [0.9, 0.5, 0.1])],
            (0..=20)
                .map(|i| (i as f64 / 20.0, if i % 3 == 0 { 0.0 } else { i as f64 }))
                .collect(),
            &TfSource::Code,
        )
        .unwrap()
    }

    #[test]
    fn pieces_match_split_points_and_piece_values() {
        assert!(many_knots().knots().len() > LINEAR_SCAN_KNOTS);
        assert!(golden_like().knots().len() <= LINEAR_SCAN_KNOTS);
        for tf in [golden_like(), many_knots()] {
            check_pieces(&tf);
        }
    }

    fn check_pieces(tf: &TransferFunction) {
        let tf = tf.clone();
        let m = Analytic::new(&tf);
        let mut pts = Vec::new();
        let mut seeds = 1u64;
        let mut rnd = || {
            seeds = seeds
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seeds >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut cases: Vec<(f64, f64)> = (0..2000)
            .map(|_| (rnd() * 1.4 - 0.2, rnd() * 1.4 - 0.2))
            .collect();
        // On knots, either side.
        for &a in tf.knots() {
            for &b in tf.knots() {
                cases.push((a, b));
            }
            cases.push((a, 0.6));
            cases.push((0.6, a));
        }
        for (sf, sb) in cases {
            if sf == sb {
                continue;
            }
            crate::exact::split_points(&tf, sf, sb, &mut pts);
            let mut mine = vec![sf];
            m.for_each_piece(sf, sb, |cell, s0, s1| {
                let p = tf.piece(s0, s1);
                assert!((cell.rho(s0) - p.rho[0]).abs() <= 1e-13 * (1.0 + p.rho[0]));
                assert!((cell.rho(s1) - p.rho[1]).abs() <= 1e-13 * (1.0 + p.rho[1]));
                for ch in 0..3 {
                    assert!((cell.kappa(s0)[ch] - p.kappa[0][ch]).abs() <= 1e-14);
                    assert!((cell.kappa(s1)[ch] - p.kappa[1][ch]).abs() <= 1e-14);
                }
                mine.push(s1);
            });
            assert_eq!(mine, pts, "sf={sf} sb={sb}");
        }
    }
}
