//! The direct table build's kernel (issue 10, goal 2): `analytic` on every segment between
//! two grid scalars, for many thicknesses, one *diagonal* `d = j − i` of the `(Sf, Sb)`
//! grid at a time.
//!
//! A segment from `s_i` to `s_j` is split at the knots between them: a front piece (from
//! `s_i` to the first knot), the *interior* cells (knot to knot) and a back piece (from the
//! last knot to `s_j`). An interior piece's depths are `ρ(knot)·(knot width)·l/(s_j − s_i)`,
//! so its weights depend only on the cell, the thickness and `s_j − s_i`, which is the same
//! along a diagonal of a uniform grid. [`Analytic::grid_diagonals`] therefore computes the
//! weights of every interior cell and thickness once per diagonal (with the diagonal's first
//! `s_j − s_i`), and per entry only the two end pieces' weights (the staged batch's
//! vectorised stage 2, over the end pieces of up to [`LB`] thicknesses) and the
//! composition, which runs across thicknesses ([`LB`] lanes of structure-of-arrays
//! accumulators, vectorised four f64 wide under AVX2 + FMA). It takes a band of adjacent
//! diagonals and writes their entries row by row, so that the entries a task writes into a
//! row of a slice are adjacent (one diagonal at a time wrote one entry per cache line and
//! row, and the lines were written again by the neighbouring diagonals' tasks).
//!
//! Per lane the operations are [`Analytic::integrate`]'s, in its order (`Acc::add`'s, then
//! `Acc::finish` and `clamp_colour` themselves on the lane's sums; a piece that `integrate` drops is added as the
//! identity, which changes no bit): where an entry's own `s_j − s_i` equals the diagonal's
//! bit for bit (most of them), the entry *is* `integrate`'s; elsewhere its interior pieces'
//! lengths differ from `integrate`'s by the rounding of `s_j − s_i` (≤ 1e-15 relative;
//! test `direct_is_the_quadrature_to_rounding_on_hard_tfs` bounds the whole build against
//! the quadrature at 1e-13). Thicknesses that are not positive and finite, and the
//! `Sf = Sb` diagonal, are `integrate` itself.

use super::{Acc, Analytic, PIECES, Pieces, Scratch, clamp_colour, stage2};
use crate::segment::{Rgba, SegmentMethod};
use crate::special::PieceWeights;

/// Thicknesses per block of the composition (two end pieces each fit a block of pieces).
pub const LB: usize = 64;
const _: () = assert!(2 * LB <= PIECES);

/// The interior weights of one diagonal.
#[derive(Default)]
struct Interior {
    /// `s_j − s_i` of the diagonal's first entry.
    ds: f64,
    /// `[cell − 1][thickness]`: front, back, transmittance, `τ` of the cell's piece.
    wf: Vec<f64>,
    wb: Vec<f64>,
    zeta: Vec<f64>,
    tau: Vec<f64>,
    /// Per interior cell (`cell − 1`), its `κ` at the piece's front and back knots.
    kf: Vec<[f64; 3]>,
    kb: Vec<[f64; 3]>,
    /// Whether a thickness has a regular scale on this diagonal.
    regular: Vec<bool>,
    /// Per cell, whether it is interior to some entry of the diagonal.
    needed: Vec<bool>,
}

/// Diagonals and accumulators of a band, allocated once per thread of a table build.
pub struct GridScratch {
    pc: Box<Pieces>,
    sc: Box<Scratch>,
    band: Vec<Interior>,
    acc: Lanes,
    slots: Box<[usize; PIECES]>,
}

impl Default for GridScratch {
    fn default() -> Self {
        GridScratch {
            pc: Pieces::boxed(),
            sc: Scratch::boxed(),
            band: Vec::new(),
            acc: Lanes::default(),
            slots: Box::new([0; PIECES]),
        }
    }
}

/// `Acc` for [`LB`] thicknesses, structure of arrays.
struct Lanes {
    c: [[f64; LB]; 3],
    trans: [f64; LB],
    tau: [f64; LB],
}

impl Default for Lanes {
    fn default() -> Self {
        Lanes {
            c: [[0.0; LB]; 3],
            trans: [1.0; LB],
            tau: [0.0; LB],
        }
    }
}

impl Lanes {
    #[inline(always)]
    fn reset(&mut self) {
        *self = Lanes::default();
    }

    /// `Acc::add` on lanes `0..nb`: the piece with colours `kf`, `kb` at its ends and, per
    /// lane, weights `(front, back, transmittance)` and depth `tau`.
    #[inline(always)]
    fn add(
        &mut self,
        nb: usize,
        kf: [f64; 3],
        kb: [f64; 3],
        w: (&[f64], &[f64], &[f64]),
        tau: &[f64],
    ) {
        let (front, back, zeta) = (&w.0[..nb], &w.1[..nb], &w.2[..nb]);
        let tau = &tau[..nb];
        for ch in 0..3 {
            let c = &mut self.c[ch][..nb];
            for k in 0..nb {
                c[k] += self.trans[k] * (kf[ch] * front[k] + kb[ch] * back[k]);
            }
        }
        for k in 0..nb {
            self.trans[k] *= zeta[k];
            self.tau[k] += tau[k];
        }
    }
}

/// A piece of one entry: its cell, ends and `ρ` at the ends.
#[derive(Clone, Copy, Default)]
struct End {
    cell: usize,
    s0: f64,
    s1: f64,
    r0: f64,
    r1: f64,
}

/// True where `integrate` splits a segment of length `l` with `l/(Sb − Sf) = scale`
/// (its other cases are `integrate` itself here).
#[inline(always)]
fn regular(l: f64, scale: f64) -> bool {
    !(l.is_nan() || l <= 0.0 || !scale.is_finite() || scale == 0.0)
}

impl Analytic {
    /// Entries `(k, i, j)` of the diagonals `j − i ∈ band` of the grid of scalars `s`, for
    /// every thickness `ls[k]`: `put(k, i, j, v)` with `v` the segment from `s[i]` to
    /// `s[j]` of length `ls[k]`, row `j` by row (see the module documentation; the
    /// `Sf = Sb` diagonal and irregular thicknesses are [`Analytic::integrate`]). Run
    /// inside [`crate::simd::dispatch_fn`] so that its loops are compiled for AVX2 + FMA
    /// where the CPU has them (same bits).
    #[inline(always)]
    pub fn grid_diagonals(
        &self,
        s: &[f64],
        band: std::ops::RangeInclusive<isize>,
        ls: &[f64],
        sc: &mut GridScratch,
        mut put: impl FnMut(usize, usize, usize, Rgba),
    ) {
        let n = s.len() as isize;
        let (d0, d1) = (*band.start(), *band.end());
        if d1 < d0 {
            return;
        }
        let width = (d1 - d0 + 1) as usize;
        if sc.band.len() < width {
            sc.band.resize_with(width, Interior::default);
        }
        for (slot, d) in band.clone().enumerate() {
            self.prepare(
                s,
                d,
                ls,
                &mut sc.band[slot],
                (&mut sc.pc, &mut sc.sc, &mut sc.slots),
            );
        }
        // Row by row; within a row, `i = j − d` ascending.
        let GridScratch {
            pc,
            sc: st,
            band: interiors,
            acc,
            ..
        } = sc;
        for j in 0..n {
            for d in band.clone().rev() {
                let i = j - d;
                if !(0..n).contains(&i) {
                    continue;
                }
                let it = &interiors[(d - d0) as usize];
                self.entry(s, (i as usize, j as usize), ls, it, (pc, st, acc), &mut put);
            }
        }
    }

    /// One diagonal's [`Interior`]: the cells interior to some entry, and their weights for
    /// every regular thickness (with the diagonal's first `s_j − s_i`).
    #[inline(always)]
    fn prepare(
        &self,
        s: &[f64],
        d: isize,
        ls: &[f64],
        it: &mut Interior,
        (pc, sc, slots): (&mut Pieces, &mut Scratch, &mut [usize; PIECES]),
    ) {
        let n = s.len();
        let nl = ls.len();
        let cells = self.knots.len().saturating_sub(1);
        let i0 = (-d).max(0) as usize;
        let len = n.saturating_sub(d.unsigned_abs());
        it.ds = if d == 0 || len == 0 {
            0.0
        } else {
            s[(i0 as isize + d) as usize] - s[i0]
        };
        for v in [&mut it.wf, &mut it.wb, &mut it.zeta, &mut it.tau] {
            v.clear();
            v.resize(cells * nl, 0.0);
        }
        it.kf.clear();
        it.kb.clear();
        it.regular.clear();
        it.regular.extend(ls.iter().map(|&l| regular(l, l / it.ds)));
        it.needed.clear();
        it.needed.resize(self.cells.len(), false);
        if it.ds == 0.0 {
            return;
        }
        for t in 0..len {
            let (a, b) = (s[i0 + t], s[(i0 as isize + t as isize + d) as usize]);
            let (a, b) = if a < b { (a, b) } else { (b, a) };
            let (start, end) = (self.count_le(a), self.count_lt(b));
            for c in start + 1..end {
                it.needed[c] = true;
            }
        }
        let k = &self.knots[..];
        let up = it.ds > 0.0;
        let mut m = 0;
        let flush =
            |m: usize, slots: &[usize], pc: &mut Pieces, sc: &mut Scratch, it: &mut Interior| {
                stage2(pc, sc, m);
                for (x, &slot) in slots[..m].iter().enumerate() {
                    let w = pc.w[x];
                    it.wf[slot] = w.front;
                    it.wb[slot] = w.back;
                    it.zeta[slot] = w.transmittance;
                    it.tau[slot] = pc.tau[x];
                }
            };
        for c in 1..=cells {
            let cell = &self.cells[c];
            let (s0, s1, r0, r1) = if up {
                (k[c - 1], k[c], self.ends[c][0], self.ends[c][1])
            } else {
                (k[c], k[c - 1], self.ends[c][1], self.ends[c][0])
            };
            it.kf.push(cell.kappa(s0));
            it.kb.push(cell.kappa(s1));
            if !it.needed[c] {
                continue;
            }
            for (kk, &l) in ls.iter().enumerate() {
                if !it.regular[kk] {
                    continue;
                }
                let dt = (s1 - s0) * (l / it.ds);
                let slot = (c - 1) * nl + kk;
                if dt.is_nan() || dt <= 0.0 {
                    // Dropped by `integrate`: the identity.
                    it.zeta[slot] = 1.0;
                    continue;
                }
                pc.p[m] = r0 * dt;
                pc.q[m] = r1 * dt;
                slots[m] = slot;
                m += 1;
                if m == PIECES {
                    flush(m, slots, pc, sc, it);
                    m = 0;
                }
            }
        }
        flush(m, slots, pc, sc, it);
    }

    /// Entry `(i, j)` for every thickness, with its diagonal's interior weights `it`.
    #[inline(always)]
    fn entry(
        &self,
        s: &[f64],
        (i, j): (usize, usize),
        ls: &[f64],
        it: &Interior,
        (pc, st, acc): (&mut Pieces, &mut Scratch, &mut Lanes),
        put: &mut impl FnMut(usize, usize, usize, Rgba),
    ) {
        let (sf, sb) = (s[i], s[j]);
        if i == j {
            for (kk, &l) in ls.iter().enumerate() {
                put(kk, i, j, self.integrate(sf, sb, l));
            }
            return;
        }
        let nl = ls.len();
        let ds = sb - sf;
        let k = &self.knots[..];
        // The end pieces and the interior cells, in ray order (`split_pieces`).
        let mut ends = [End::default(); 2];
        let (m, lo, hi);
        let (start, end, rf, rb) = if sf < sb {
            let (start, end) = (self.count_le(sf), self.count_lt(sb));
            (
                start,
                end,
                self.cells[start].rho(sf),
                self.cells[end].rho(sb),
            )
        } else {
            let (start, end) = (self.count_le(sb), self.count_lt(sf));
            (
                start,
                end,
                self.cells[end].rho(sf),
                self.cells[start].rho(sb),
            )
        };
        if start == end {
            ends[0] = End {
                cell: start,
                s0: sf,
                s1: sb,
                r0: rf,
                r1: rb,
            };
            (m, lo, hi) = (1, 0, 0);
        } else if sf < sb {
            ends[0] = End {
                cell: start,
                s0: sf,
                s1: k[start],
                r0: rf,
                r1: self.ends[start][1],
            };
            ends[1] = End {
                cell: end,
                s0: k[end - 1],
                s1: sb,
                r0: self.ends[end][0],
                r1: rb,
            };
            (m, lo, hi) = (2, start + 1, end);
        } else {
            ends[0] = End {
                cell: end,
                s0: sf,
                s1: k[end - 1],
                r0: rf,
                r1: self.ends[end][0],
            };
            ends[1] = End {
                cell: start,
                s0: k[start],
                s1: sb,
                r0: self.ends[start][1],
                r1: rb,
            };
            (m, lo, hi) = (2, start + 1, end);
        }
        let kap: [([f64; 3], [f64; 3]); 2] = ends.map(|e| {
            let c = &self.cells[e.cell];
            (c.kappa(e.s0), c.kappa(e.s1))
        });
        let mut k0 = 0;
        while k0 < nl {
            let nb = (nl - k0).min(LB);
            // Stages 1 and 2 for the end pieces of the block's thicknesses; a piece that
            // `integrate` drops (`dt ≤ 0` or NaN) is the identity.
            let mut dropped = [[false; LB]; 2];
            for (e, end) in ends[..m].iter().enumerate() {
                for b in 0..nb {
                    let dt = (end.s1 - end.s0) * (ls[k0 + b] / ds);
                    pc.p[e * nb + b] = end.r0 * dt;
                    pc.q[e * nb + b] = end.r1 * dt;
                    dropped[e][b] = dt.is_nan() || dt <= 0.0;
                }
            }
            stage2(pc, st, m * nb);
            for (e, dropped) in dropped[..m].iter().enumerate() {
                for b in (0..nb).filter(|&b| dropped[b]) {
                    pc.w[e * nb + b] = PieceWeights {
                        front: 0.0,
                        back: 0.0,
                        transmittance: 1.0,
                    };
                    pc.tau[e * nb + b] = 0.0;
                }
            }
            // Stage 3 across the block's thicknesses.
            acc.reset();
            let (mut wf, mut wb, mut wz) = ([0.0; LB], [0.0; LB], [0.0; LB]);
            let mut add_end = |acc: &mut Lanes, e: usize| {
                for b in 0..nb {
                    let w = pc.w[e * nb + b];
                    (wf[b], wb[b], wz[b]) = (w.front, w.back, w.transmittance);
                }
                let tau = &pc.tau[e * nb..e * nb + nb];
                acc.add(nb, kap[e].0, kap[e].1, (&wf, &wb, &wz), tau);
            };
            add_end(acc, 0);
            // Interior cells in ray order: ascending for `Sf < Sb`.
            let mut interior = |c: usize| {
                let slot = (c - 1) * nl + k0;
                let r = slot..slot + nb;
                acc.add(
                    nb,
                    it.kf[c - 1],
                    it.kb[c - 1],
                    (&it.wf[r.clone()], &it.wb[r.clone()], &it.zeta[r.clone()]),
                    &it.tau[r],
                );
            };
            if sf < sb {
                (lo..hi).for_each(&mut interior);
            } else {
                (lo..hi).rev().for_each(&mut interior);
            }
            if m == 2 {
                add_end(acc, 1);
            }
            for b in 0..nb {
                let kk = k0 + b;
                let l = ls[kk];
                let v = if !regular(l, l / ds) || !it.regular[kk] {
                    self.integrate(sf, sb, l)
                } else {
                    let lane = Acc {
                        trans: acc.trans[b],
                        tau: acc.tau[b],
                        c: [acc.c[0][b], acc.c[1][b], acc.c[2][b]],
                        // Not composed here (`finish` reads `tau` and `trans`).
                        a: 0.0,
                    };
                    clamp_colour(lane.finish())
                };
                put(kk, i, j, v);
            }
            k0 += nb;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analytic::tests::bit_test_tfs;

    /// Largest difference of a grid entry from `integrate` on the same segment where the
    /// entry's `Sb − Sf` differs from its diagonal's (the interior pieces' lengths then
    /// differ by its rounding): measured 3.2e-15 on these TFs, grids and thicknesses
    /// (1,263,776 of 1,295,028 entries bit-identical); bound ×3, far below the build's
    /// 1e-13 bound against the quadrature and any real defect (a wrong cell or weight moves
    /// entries by 1e-3 and more).
    const GRID_VS_INTEGRATE_MAX: f64 = 1e-14;

    /// Every entry of every diagonal against `integrate`: bit for bit where the entry's
    /// `Sb − Sf` is its diagonal's, within [`GRID_VS_INTEGRATE_MAX`] elsewhere; thicknesses
    /// 0, tiny, ordinary, huge and infinite, more than a block's worth (and the irregular:
    /// NaN, negative), through the dispatched (AVX2) and the baseline compilation.
    #[test]
    fn grid_entries_are_integrates() {
        let mut ls: Vec<f64> = (0..70).map(|k| 2.0 * k as f64 / 69.0).collect();
        ls.extend([
            1e-300,
            1e-12,
            1e-9,
            0.37,
            50.0,
            1e6,
            1e30,
            f64::INFINITY,
            f64::MAX,
        ]);
        ls.extend([f64::NAN, -1.0]);
        let (mut same, mut total, mut worst) = (0usize, 0usize, 0f64);
        for tf in bit_test_tfs() {
            let a = Analytic::new(&tf);
            let (lo, hi) = tf.domain();
            for n in [2usize, 7, 33] {
                let s: Vec<f64> = (0..n)
                    .map(|i| crate::tables::slices::grid_scalar(lo, hi, n, i))
                    .collect();
                let mut sc = GridScratch::default();
                for (d, dispatched) in
                    (-(n as isize - 1)..=(n as isize - 1)).flat_map(|d| [(d, true), (d, false)])
                {
                    let i0 = (-d).max(0) as usize;
                    let ds_rep = s[(i0 as isize + d) as usize] - s[i0];
                    let mut check = |k: usize, i: usize, j: usize, v: Rgba| {
                        assert_eq!(j as isize - i as isize, d);
                        let want = a.integrate(s[i], s[j], ls[k]);
                        let (g, w) = (v.to_array(), want.to_array());
                        let bits = g
                            .iter()
                            .zip(&w)
                            .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()));
                        total += 1;
                        same += bits as usize;
                        if d == 0 || (s[j] - s[i]).to_bits() == ds_rep.to_bits() {
                            assert!(
                                bits,
                                "{} n {n} ({i}, {j}) l {}: {g:?} vs {w:?}",
                                tf.name, ls[k]
                            );
                        } else {
                            for (x, y) in g.iter().zip(&w) {
                                worst = worst.max((x - y).abs());
                            }
                        }
                    };
                    if dispatched {
                        crate::simd::dispatch_fn(|| {
                            a.grid_diagonals(&s, d..=d, &ls, &mut sc, &mut check)
                        });
                    } else {
                        a.grid_diagonals(&s, d..=d, &ls, &mut sc, &mut check);
                    }
                }
            }
        }
        eprintln!("grid vs integrate: {same} of {total} bit-identical; elsewhere max {worst:.2e}");
        assert!(worst <= GRID_VS_INTEGRATE_MAX, "{worst:e}");
        assert!(same > total / 2);
    }
}
