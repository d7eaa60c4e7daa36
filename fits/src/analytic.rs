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
//!
//! **Structure: three stages, shared by every path.** (1) `Analytic::split`: validity, the
//! `Sb = Sf` case, the pieces with their depths `p = ρ(s0)·dt`, `q = ρ(s1)·dt`. (2) The
//! weights of each piece, [`crate::special::piece_weights`]. (3) Composition, `Acc` (and
//! `constant_rgba` for `Sb = Sf`; the f32 batches on AVX2 compose the three colour
//! channels in one register's lanes, `Analytic::compose_lanes`, the same operations per
//! channel). [`Analytic::eval`] (the f64 and f32 paths, and `partial`
//! with its table weights) streams each piece through the three in turn. The batch
//! (`integrate_batch`) runs them per block of up to 64 segments over a structure of arrays
//! of pieces (`Pieces`, written by stage 1 and read by stage 3 in `Analytic::batch_with`,
//! which `partial` shares with its own stage 2). Stage 2 (`stage2`) packs the thin pieces
//! into contiguous arrays for the series and, where at least one piece in 8 is thin, the
//! others apart for the closed form, whose loops then run over those alone (else over all
//! the block's pieces in place); each loop is one elementwise step of `piece_weights` (the
//! closed form's set-up with `e^{−τ}` and the Chebyshev coordinates; the Chebyshev sums;
//! `Ψ` and the weights), then the rare pieces the tables do not cover, from a list; these
//! loops are branch-free, so LLVM vectorises them four f64 wide in the AVX2 + FMA version
//! that [`crate::simd::dispatch`] selects at run time. The series is the exception:
//! vectorised by LLVM, its loop broadcast each of its 67 constants into a register every
//! vector, so on AVX2 + FMA it is [`crate::special::series_lanes`] (intrinsics, the
//! constants memory operands from a run-time `SeriesLanes` in the scratch), else the
//! portable loop. Nothing in stage 2 calls libm
//! (`e^{−x}` is [`crate::special::exp_neg`], inlined), and no path fuses a multiply-add, so
//! the batch gives `integrate_f32`'s bits (the `registry` test) and stage 2 needed no
//! change of the maths: it computes `piece_weights` piece by piece, only in another order.
//! Instructions per segment (callgrind, `REPS=1 segment_speed analytic`, 2 × 2²⁰ segments,
//! AVX2): `spiky` 1205, `bluntfin` 872, `steps` 703, `smooth` 518.
//!
//! **The f64 batch** ([`SegmentMethod::integrate_batch_f64`], the ray caster's segments
//! along a ray) runs the same three stages ([`Analytic::staged`], shared with the f32
//! batch) on f64 inputs and outputs, with `integrate`'s clamp of `C` to `α`. On the blunt
//! fin under VTK's camera 95 % of the pieces are thin: giving every piece the closed
//! form's loops before overwriting the thin ones took 1.25 G instructions there against the
//! per-segment path's 1.32 G (2.5 M segments), packing ~1.06 G (callgrind). Stage 3 takes
//! every segment's opacity in one branch-free loop (`alpha_from`: the Taylor sum four
//! wide), as the f32 batch of `analytic` does (`partial`'s finishes each segment at once).
//! Its knot counts step from the previous segment's count (`Hinted`, `count_from`:
//! consecutive segments of a ray share an end scalar, so a compare or two instead of two
//! scans of the knots); the f32 batches' unrelated segments scan (`Scan`).

use crate::segment::{Rgba, Segment, SegmentMethod};
use crate::special::{
    EXPM1_SERIES_DEPTH, PieceWeights, ROUND_MAGIC, SERIES_DEPTH, cheb_coord, cheb_eval, closed_psi,
    closed_setup, closed_weights, exp_neg, one_minus_exp_neg, piece_weights, psi_closed,
    series_weights, taylor_one_minus_exp_neg,
};
#[cfg(target_arch = "x86_64")]
use crate::special::{SeriesLanes, series_lanes};
use crate::tf::TransferFunction;

pub mod grid;

/// One interval between consecutive knots (or an outer clamped region): `ρ(s)` and `κ(s)`
/// as `v0 + dv·(s − s0)`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Cell {
    s0: f64,
    rho0: f64,
    drho: f64,
    k0: [f64; 3],
    dk: [f64; 3],
}

impl Cell {
    #[inline(always)]
    pub(crate) fn rho(&self, s: f64) -> f64 {
        self.rho_at(s - self.s0)
    }

    /// `ρ` at `d = s − s0`.
    #[inline(always)]
    fn rho_at(&self, d: f64) -> f64 {
        (self.rho0 + self.drho * d).max(0.0)
    }

    #[inline(always)]
    pub(crate) fn kappa(&self, s: f64) -> [f64; 3] {
        self.kappa_at(s - self.s0)
    }

    /// `κ` at `d = s − s0`.
    #[inline(always)]
    fn kappa_at(&self, d: f64) -> [f64; 3] {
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
    /// `ends[i] = [cells[i].rho(knots[i−1]), cells[i].rho(knots[i])]`: `ρ` at the cell's
    /// two knots (0 where the cell has no such knot).
    ends: Vec<[f64; 2]>,
    /// The knots padded with `+∞` to [`LINEAR_SCAN_KNOTS`] (where they fit), for the
    /// branch-free counts.
    scan: [f64; LINEAR_SCAN_KNOTS],
    /// The counts by bucket ([`Analytic::bucket_count`]), where the knots fit them.
    buckets: Option<Box<Buckets>>,
    /// `cells`' colour in four lanes, for the batch's AVX2 composition
    /// (`Analytic::compose_lanes`): the first [`LANE_CELLS`] cells (the batch runs only
    /// where all cells fit, `knots.len() < PIECES`), the rest zero, so that a cell index
    /// masked to 8 bits needs no bounds check.
    lanes: Box<[LaneCell; LANE_CELLS]>,
    /// Stage 1's flat split ([`Analytic::split_flat`]): the knots between `−∞` and `+∞`
    /// (`kpad[i + 1] = knots[i]`), so that a segment's end pieces read the knot beyond
    /// either end of the list without a branch.
    kpad: Vec<f64>,
    /// The interior cells' knot gaps and `ends`, for [`Analytic::split_flat`].
    flat: Box<FlatCells>,
}

/// The interior cells' knot gap `knots[i] − knots[i − 1]` and `ends[i]` (`0` for the outer
/// cells and the padding), cell `i` at `FLAT_PAD + i`, padded by [`FLAT_PAD`] on either
/// side: the [`FLAT_PAD`] cells after a segment's first interior cell, or before its last,
/// are one read of each.
/// Fixed-size (the cells of a TF that [`Analytic::split_flat`] runs on fit, the others
/// are not filled), so that an index clamped to `FLAT_LEN − 8` needs no bounds check.
#[derive(Clone, Debug)]
struct FlatCells {
    gap: [f64; FLAT_LEN],
    e0: [f64; FLAT_LEN],
    e1: [f64; FLAT_LEN],
}

/// The padding of [`FlatCells`], and the interior pieces [`Analytic::split_flat`] writes
/// at once (one chunk; more where a segment has more).
const FLAT_PAD: usize = 8;

/// Entries of [`FlatCells`]' arrays: `split_flat` runs where `knots.len() + 1 + FLAT_PAD
/// ≤ PIECES`, so it reads below `FLAT_PAD + knots.len() + 1 + FLAT_PAD ≤ PIECES + FLAT_PAD`.
const FLAT_LEN: usize = PIECES + 2 * FLAT_PAD;

/// Entries of [`Analytic::lanes`]: every cell index of the batch (`≤ knots.len() <
/// PIECES`) is below it, and an index as `u8` is too.
const LANE_CELLS: usize = 256;
const _: () = assert!(PIECES <= LANE_CELLS);

/// A [`Cell`]'s `κ` as `k0 + dk·(s − s0)` in four-lane rows, for
/// `Analytic::compose_lanes`: lanes 0–2 [`Cell::kappa`]'s operands, lane 3 the constant 1
/// (`k0` 1, `dk` 0), so that lane 3 composes the pieces' opacities `front + back` as the
/// others their colours ([`ALPHA_COMPOSED`]; read only there). 64 bytes.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
struct LaneCell {
    k0: [f64; 4],
    dk: [f64; 4],
}

/// Buckets of the scalar axis for [`Analytic::bucket_count`]: `f(s) = min(max((s − lo)·scale,
/// 0), B − 1)` rounded, `B =` [`COUNT_BUCKETS`]; `first[b]` the number of knots `k` with
/// `f(k) < b`; `knots` the knots padded with NaN (never `≤` or `<` anything).
#[derive(Clone, Debug)]
struct Buckets {
    lo: f64,
    scale: f64,
    first: [u8; COUNT_BUCKETS],
    knots: [f64; 2 * LINEAR_SCAN_KNOTS],
}

/// Buckets of [`Buckets`] (a power of two: the index is masked, no bounds check).
const COUNT_BUCKETS: usize = 128;

impl Buckets {
    /// The buckets of `knots` (sorted), if at most [`LINEAR_SCAN_KNOTS`] knots, none of
    /// them outside the f64 range, and at most two in any bucket.
    fn new(knots: &[f64]) -> Option<Box<Self>> {
        let n = knots.len();
        if n == 0 || n > LINEAR_SCAN_KNOTS || !knots.iter().all(|k| k.is_finite()) {
            return None;
        }
        let span = knots[n - 1] - knots[0];
        let scale = COUNT_BUCKETS as f64 / span;
        let scale = if span > 0.0 && scale.is_finite() {
            scale
        } else {
            0.0
        };
        let mut b = Buckets {
            lo: knots[0],
            scale,
            first: [0; COUNT_BUCKETS],
            knots: [f64::NAN; 2 * LINEAR_SCAN_KNOTS],
        };
        b.knots[..n].copy_from_slice(knots);
        let mut per = [0usize; COUNT_BUCKETS];
        for &k in knots {
            per[b.bucket(k)] += 1;
        }
        if per.iter().any(|&c| c > 2) {
            return None;
        }
        let mut below = 0;
        for (f, c) in b.first.iter_mut().zip(per) {
            *f = below as u8;
            below += c;
        }
        Some(Box::new(b))
    }

    /// `f(s)`: monotone in `s` (every step rounds monotonically), 0 for NaN. The index is
    /// `x` rounded to the nearest integer by the 1.5·2^52 trick (monotone too; `as usize`,
    /// a saturating conversion, took 15 instructions).
    #[inline(always)]
    fn bucket(&self, s: f64) -> usize {
        let x = ((s - self.lo) * self.scale)
            .max(0.0)
            .min((COUNT_BUCKETS - 1) as f64);
        ((x + ROUND_MAGIC).to_bits() - ROUND_MAGIC.to_bits()) as usize & (COUNT_BUCKETS - 1)
    }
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
        let ends: Vec<[f64; 2]> = (0..=n)
            .map(|i| {
                let c = &cells[i];
                [
                    if i > 0 { c.rho(knots[i - 1]) } else { 0.0 },
                    if i < n { c.rho(knots[i]) } else { 0.0 },
                ]
            })
            .collect();
        let mut scan = [f64::INFINITY; LINEAR_SCAN_KNOTS];
        if n <= LINEAR_SCAN_KNOTS {
            scan[..n].copy_from_slice(&knots);
        }
        let buckets = Buckets::new(&knots);
        let mut lanes = Box::new([LaneCell::default(); LANE_CELLS]);
        for (l, c) in lanes.iter_mut().zip(&cells) {
            *l = LaneCell {
                k0: [c.k0[0], c.k0[1], c.k0[2], 1.0],
                dk: [c.dk[0], c.dk[1], c.dk[2], 0.0],
            };
        }
        let mut kpad = Vec::with_capacity(n + 2);
        kpad.push(f64::NEG_INFINITY);
        kpad.extend_from_slice(&knots);
        kpad.push(f64::INFINITY);
        let mut flat = Box::new(FlatCells {
            gap: [0.0; FLAT_LEN],
            e0: [0.0; FLAT_LEN],
            e1: [0.0; FLAT_LEN],
        });
        for i in 1..n.min(FLAT_LEN - FLAT_PAD) {
            flat.gap[FLAT_PAD + i] = knots[i] - knots[i - 1];
            [flat.e0[FLAT_PAD + i], flat.e1[FLAT_PAD + i]] = ends[i];
        }
        Analytic {
            tf: tf.clone(),
            knots,
            cells,
            ends,
            scan,
            buckets,
            lanes,
            kpad,
            flat,
        }
    }

    /// The linear cells: `cells()[count_le(knots, s)]` holds scalar `s` (`adaptive`'s
    /// one-piece path reads them).
    pub(crate) fn cells(&self) -> &[Cell] {
        &self.cells
    }

    /// The transfer function.
    pub fn tf(&self) -> &TransferFunction {
        &self.tf
    }

    /// Calls `f(cell index, s0, s1)` for every piece of the segment in ray order, with the
    /// same split points as [`crate::exact::split_points`]. `sf != sb`.
    #[inline(always)]
    fn for_each_piece(&self, sf: f64, sb: f64, mut f: impl FnMut(usize, f64, f64)) {
        let k = &self.knots[..];
        if sf < sb {
            let start = self.count_le(sf);
            let end = self.count_lt(sb);
            let mut s0 = sf;
            for (i, &ki) in k.iter().enumerate().take(end).skip(start) {
                f(i, s0, ki);
                s0 = ki;
            }
            f(end, s0, sb);
        } else {
            let start = self.count_le(sb);
            let end = self.count_lt(sf);
            let mut s0 = sf;
            for i in (start..end).rev() {
                f(i + 1, s0, k[i]);
                s0 = k[i];
            }
            f(start, s0, sb);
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
    /// [`crate::partial`]. Splitting, cells and composition are shared, with the batch
    /// kernel too (`Analytic::split`, `Acc`).
    #[inline(always)]
    pub(crate) fn eval_with(
        &self,
        sf: f64,
        sb: f64,
        l: f64,
        weights: impl Fn(f64, f64) -> PieceWeights,
    ) -> Rgba {
        self.eval_with_alpha::<ALPHA_FINISH>(sf, sb, l, weights)
    }

    /// [`Analytic::eval_with`] with the opacity of `ALPHA` ([`ALPHA_FINISH`] or
    /// [`ALPHA_COMPOSED`]: what [`Analytic::batch_with`] gives with the same `ALPHA`).
    #[inline(always)]
    pub(crate) fn eval_with_alpha<const ALPHA: u8>(
        &self,
        sf: f64,
        sb: f64,
        l: f64,
        weights: impl Fn(f64, f64) -> PieceWeights,
    ) -> Rgba {
        let mut acc = Acc::new();
        let mut last = (PieceWeights::default(), 0, 0.0, 0.0);
        match self.split(sf, sb, l, &mut Scan, |cell, d0, d1, p, q| {
            let w = weights(p, q);
            acc.add(&self.cells[cell], d0, d1, 0.5 * (p + q), w);
            last = (w, cell, d0, p);
        }) {
            Kind::Zero => Rgba::ZERO,
            Kind::Constant if ALPHA == ALPHA_COMPOSED => {
                constant_composed(last.0, &self.cells[last.1], last.2)
            }
            Kind::Constant => constant_rgba(last.0, &self.cells[last.1], last.2, last.3),
            Kind::Pieces if ALPHA == ALPHA_COMPOSED => acc.finish_composed(),
            Kind::Pieces => acc.finish(),
        }
    }

    /// Stage 1 for one segment: validity, the `Sb = Sf` case, the split into pieces.
    /// Calls `piece(cell, d0, d1, p, q)` for each piece `s0 → s1` (in ray order) with its
    /// ends relative to the cell's `s0` (`d0 = s0 − cell.s0`, `d1 = s1 − cell.s0`, what
    /// `Cell::kappa` computes, so stage 3 need not) and its depths `p = ρ(s0)·dt`,
    /// `q = ρ(s1)·dt`; empty pieces (`dt ≤ 0` or NaN) are dropped. For
    /// [`Kind::Constant`], the one piece has `s0 = s1 = Sf` and `p = q = τ`.
    // `x − x` on purpose: the finiteness test below.
    #[allow(clippy::eq_op)]
    #[inline(always)]
    fn split(
        &self,
        sf: f64,
        sb: f64,
        l: f64,
        counts: &mut impl KnotCounts,
        mut piece: impl FnMut(usize, f64, f64, f64, f64),
    ) -> Kind {
        // `l.is_nan() || l <= 0.0 || !sf.is_finite() || !sb.is_finite()`: `x − x` is 0 for
        // finite `x`, NaN for ±∞ and NaN (the bit tests took ~14 instructions).
        if !(l > 0.0 && (sf - sf) + (sb - sb) == 0.0) {
            return Kind::Zero;
        }
        let ds = sb - sf;
        if ds == 0.0 {
            // One piece of constant ρ and κ (the right-continuous values, as `exact`).
            let i = counts.le(self, sf);
            let d = sf - self.cells[i].s0;
            let tau = self.cells[i].rho_at(d) * l;
            piece(i, d, d, tau, tau);
            return Kind::Constant;
        }
        let scale = l / ds;
        // `!scale.is_finite() || scale == 0.0`: `|scale|`'s bits less one wrap for ±0 and
        // are `≥ ∞ − 1` for ∞ and NaN, one compare (the two tests took 12 instructions).
        let inf = f64::INFINITY.to_bits();
        if (scale.to_bits() & (u64::MAX >> 1)).wrapping_sub(1) >= inf - 1 {
            self.split_extreme(sf, sb, l, piece);
            return Kind::Pieces;
        }
        self.split_pieces(sf, sb, scale, counts, piece);
        Kind::Pieces
    }

    /// The pieces of [`Analytic::split`]'s general case: [`Analytic::for_each_piece`]'s
    /// pieces with `dt = (s1 − s0)·scale` and depths `ρ(s0)·dt`, `ρ(s1)·dt`, where `ρ` at a
    /// knot comes from the table of the cells' end values ([`Analytic::ends`], the same
    /// bits as `Cell::rho` there) and only the segment's own ends are evaluated: two
    /// multiply-adds per segment instead of two per piece, and the loop over interior
    /// pieces is loads, two multiplies and stores. An interior cell `i` starts at knot
    /// `i − 1` (the outer cells at their one knot), so a piece end there is `d = +0` (knots
    /// are finite: `k − k = +0`) and the other end `d` the knot gap, the difference that
    /// `dt` takes.
    #[inline(always)]
    fn split_pieces<C: KnotCounts>(
        &self,
        sf: f64,
        sb: f64,
        scale: f64,
        counts: &mut C,
        mut piece: impl FnMut(usize, f64, f64, f64, f64),
    ) {
        let k = &self.knots[..];
        let ends = &self.ends[..];
        // `gap = s1 − s0` of the piece (`dt`'s difference).
        let mut emit = |i: usize, d0: f64, d1: f64, gap: f64, r0: f64, r1: f64| {
            let dt = gap * scale;
            if dt.is_nan() || dt <= 0.0 {
                return;
            }
            piece(i, d0, d1, r0 * dt, r1 * dt);
        };
        // The counts in ray order, front end first ([`Hinted`] steps from one to the next).
        if sf < sb {
            let start = counts.le(self, sf);
            let end = counts.lt(self, sb);
            let (cf, cb) = (&self.cells[start], &self.cells[end]);
            let (rf, rb) = (cf.rho(sf), cb.rho(sb));
            let (df, db) = (sf - cf.s0, sb - cb.s0);
            if start == end {
                emit(start, df, db, sb - sf, rf, rb);
                return;
            }
            // Cell i covers (k[i−1], k[i]). For `KnotCounts::MANY_PIECES`, `i < end ≤ len`
            // of both slices: one check per segment, none per piece.
            let (k, ends) = if C::MANY_PIECES {
                (&k[..end], &ends[..end])
            } else {
                (k, ends)
            };
            emit(
                start,
                df,
                k[start] - cf.s0,
                k[start] - sf,
                rf,
                ends[start][1],
            );
            for i in start + 1..end {
                let gap = k[i] - k[i - 1];
                emit(i, 0.0, gap, gap, ends[i][0], ends[i][1]);
            }
            emit(end, 0.0, db, sb - k[end - 1], self.ends[end][0], rb);
        } else {
            let end = counts.lt(self, sf);
            let start = counts.le(self, sb);
            let (cf, cb) = (&self.cells[end], &self.cells[start]);
            let (rf, rb) = (cf.rho(sf), cb.rho(sb));
            let (df, db) = (sf - cf.s0, sb - cb.s0);
            if start == end {
                emit(start, df, db, sb - sf, rf, rb);
                return;
            }
            emit(end, df, 0.0, k[end - 1] - sf, rf, ends[end][0]);
            let (k, ends) = if C::MANY_PIECES {
                (&k[..end], &ends[..end])
            } else {
                (k, ends)
            };
            for i in (start + 1..end).rev() {
                // `k[i − 1] − k[i]` is `−(k[i] − k[i − 1])` exactly.
                let gap = k[i] - k[i - 1];
                emit(i, gap, 0.0, -gap, ends[i][1], ends[i][0]);
            }
            emit(
                start,
                k[start] - cb.s0,
                db,
                sb - k[start],
                ends[start][1],
                rb,
            );
        }
    }
}

impl Analytic {
    /// [`Analytic::split`] of one segment into `sc` from piece `n` on, with the colour
    /// restart marks of [`ALPHA_COMPOSED`] (`keep`); returns the kind and the next free
    /// piece. The same pieces, bits and order as `split`, but for interior pieces whose
    /// `dt` rounds to 0 (kept here: an empty piece, weights `(0, 0, 1)`, leaves the
    /// composition's bits as they were), written without a branch on the segment's piece
    /// count, which a stream of unrelated segments mispredicts (the one-piece test and the
    /// exit of the loop over interior pieces, about 1.2 a segment on `spiky` by callgrind's
    /// `--branch-sim`): the front piece ends at the nearer of the next knot and `Sb`, the
    /// back piece starts at the nearer of the last knot and `Sf` (`kpad`'s `±∞` past the
    /// knots), each written and counted only where its `dt > 0` (the back piece only where
    /// there are two), and the interior pieces eight at a time from [`Analytic::flat`]
    /// (for a segment running down the scalar axis, the eight cells before its last, in
    /// reverse), those past the segment's count overwritten by the back piece or the next
    /// segment. At a knot, `ρ` is the cell's `rho_at` (as `ends` was built). The direction
    /// stays a branch (half a mispredict a segment).
    ///
    /// Needs `n + knots.len() + 1 + FLAT_PAD ≤ PIECES` (the caller's room per segment).
    // `x − x` on purpose: the finiteness test below.
    #[allow(clippy::eq_op)]
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn split_flat(&self, sf: f64, sb: f64, l: f64, sc: &mut Pieces, n: usize) -> (Kind, usize) {
        assert!(
            n + self.knots.len() + 1 + FLAT_PAD <= PIECES,
            "split_flat: no room"
        );
        // As `split`.
        if !(l > 0.0 && (sf - sf) + (sb - sb) == 0.0) {
            return (Kind::Zero, n);
        }
        let ds = sb - sf;
        let scale = l / ds;
        let inf = f64::INFINITY.to_bits();
        if ds == 0.0 || (scale.to_bits() & (u64::MAX >> 1)).wrapping_sub(1) >= inf - 1 {
            let mut m = n;
            let kind = self.split(sf, sb, l, &mut Scan, |c, d0, d1, p, q| {
                sc.put(m, c, d0, d1, p, q);
                m += 1;
            });
            sc.keep[n.min(PIECES - 1)] = 0;
            return (kind, m);
        }
        let end_n = if sf < sb {
            self.split_flat_dir::<true>(sf, sb, scale, sc, n)
        } else {
            self.split_flat_dir::<false>(sf, sb, scale, sc, n)
        };
        // The first piece restarts the composition (with none, the next segment's).
        sc.keep[n.min(PIECES - 1)] = 0;
        (Kind::Pieces, end_n)
    }

    /// [`Analytic::split_flat`]'s general case for a segment running up the scalar axis
    /// (`UP`: `Sf < Sb`) or down it, from piece `n` on; returns the next free piece. With
    /// `start`, `end` the counts of the lower and the upper end (as `split`'s): up, the
    /// front piece is in cell `start`, the back piece in `end` and the interior cells are
    /// read from `start + 1` on; down, the other way round, and the eight cells before
    /// each chunk's first are read and reversed, with `dt = (−gap)·scale` and the
    /// pieces' ends (`d0`, `d1`) and depths (`p`, `q`) in the order `split` gives them.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn split_flat_dir<const UP: bool>(
        &self,
        sf: f64,
        sb: f64,
        scale: f64,
        sc: &mut Pieces,
        n: usize,
    ) -> usize {
        use std::arch::x86_64::*;
        let kp = &self.kpad[..];
        let fl = &self.flat;
        let iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let ones = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
        let zero = _mm256_setzero_pd();
        let vscale = _mm256_set1_pd(scale);
        // Eight interior pieces at piece `m`: cells `ids`, `d0`, `d1`, `p`, `q` two
        // vectors each.
        let put8 = |sc: &mut Pieces, m: usize, ids: __m256i, v: [[__m256d; 2]; 4]| {
            // A no-op by the room `split_flat` asserts.
            let m = m.min(PIECES - FLAT_PAD);
            // SAFETY: `m + 8 ≤ PIECES`: eight writable elements of each per-piece array
            // from `m` on; unaligned stores allowed.
            #[allow(unsafe_code)]
            unsafe {
                _mm256_storeu_si256(sc.cell.as_mut_ptr().add(m).cast(), ids);
                for (h, o) in [0, 4].into_iter().enumerate() {
                    _mm256_storeu_pd(sc.d0.as_mut_ptr().add(m + o), v[0][h]);
                    _mm256_storeu_pd(sc.d1.as_mut_ptr().add(m + o), v[1][h]);
                    _mm256_storeu_pd(sc.p.as_mut_ptr().add(m + o), v[2][h]);
                    _mm256_storeu_pd(sc.q.as_mut_ptr().add(m + o), v[3][h]);
                    _mm256_storeu_pd(sc.keep.as_mut_ptr().add(m + o).cast(), ones);
                }
            }
        };
        // `gap`, `e0`, `e1` of the eight cells from entry `i` (a no-op clamp, as `put8`'s).
        let load8 = |i: usize| {
            let i = i.min(FLAT_LEN - FLAT_PAD);
            let ld = |a: &[f64; FLAT_LEN]| {
                let a: &[f64; 8] = a[i..i + 8].try_into().expect("8 cells");
                // SAFETY: `a` is 64 readable bytes; unaligned loads allowed.
                #[allow(unsafe_code)]
                unsafe {
                    [
                        _mm256_loadu_pd(a.as_ptr()),
                        _mm256_loadu_pd(a.as_ptr().add(4)),
                    ]
                }
            };
            (ld(&fl.gap), ld(&fl.e0), ld(&fl.e1))
        };
        // The nearer of a knot `k` and a scalar `s` below it (`s` on a tie), and above it.
        let below = |k: f64, s: f64| if k < s { k } else { s };
        let above = |k: f64, s: f64| if k > s { k } else { s };
        let (lo, hi) = if UP { (sf, sb) } else { (sb, sf) };
        let (start, end) = (self.count_le(lo), self.count_lt(hi));
        let (front, back) = if UP { (start, end) } else { (end, start) };
        let (cf, cb) = (&self.cells[front], &self.cells[back]);
        // Front: `Sf` to the nearer of the next knot towards `Sb` and `Sb`.
        let x = if UP {
            below(kp[start + 1], sb)
        } else {
            above(kp[end], sb)
        };
        let (d0, d1) = (sf - cf.s0, x - cf.s0);
        let dt = (x - sf) * scale;
        sc.put(n, front, d0, d1, cf.rho(sf) * dt, cf.rho_at(d1) * dt);
        let n1 = n + (dt > 0.0) as usize;
        // Interior: the cells between, eight at a time.
        let ni = end.saturating_sub(start + 1);
        let rev = |x: __m256d| _mm256_permute4x64_pd::<0b00_01_10_11>(x);
        let neg = _mm256_set1_pd(-0.0);
        let mut t = 0;
        loop {
            let (g, e0, e1, ids) = if UP {
                let c = start + 1 + t;
                let (g, e0, e1) = load8(FLAT_PAD + c);
                (
                    g,
                    e0,
                    e1,
                    _mm256_add_epi32(_mm256_set1_epi32(c as i32), iota),
                )
            } else {
                // The chunk's first cell `end − 1 − t` (`−1` where `end = 0`: one piece),
                // read from `FLAT_PAD + end − 8 − t ≥ 0` (`t < end`).
                let c = end as i32 - 1 - t as i32;
                let (g, e0, e1) = load8(FLAT_PAD + end - 8 - t);
                (
                    [rev(g[1]), rev(g[0])],
                    [rev(e0[1]), rev(e0[0])],
                    [rev(e1[1]), rev(e1[0])],
                    _mm256_sub_epi32(_mm256_set1_epi32(c), iota),
                )
            };
            // Down, `dt = (−gap)·scale`, as `split`'s `−gap`.
            let sg = if UP {
                g
            } else {
                [_mm256_xor_pd(g[0], neg), _mm256_xor_pd(g[1], neg)]
            };
            let dt = [_mm256_mul_pd(sg[0], vscale), _mm256_mul_pd(sg[1], vscale)];
            let (ep, eq) = if UP { (e0, e1) } else { (e1, e0) };
            let p = [_mm256_mul_pd(ep[0], dt[0]), _mm256_mul_pd(ep[1], dt[1])];
            let q = [_mm256_mul_pd(eq[0], dt[0]), _mm256_mul_pd(eq[1], dt[1])];
            let (d0, d1) = if UP { ([zero; 2], g) } else { (g, [zero; 2]) };
            put8(sc, n1 + t, ids, [d0, d1, p, q]);
            t += FLAT_PAD;
            if t >= ni {
                break;
            }
        }
        let n2 = n1 + ni;
        // Back: from the nearer of the last knot before `Sb` and `Sf`, to `Sb`.
        let y = if UP {
            above(kp[end], sf)
        } else {
            below(kp[start + 1], sf)
        };
        let (d0, d1) = (y - cb.s0, sb - cb.s0);
        let dt = (sb - y) * scale;
        sc.put(n2, back, d0, d1, cb.rho_at(d0) * dt, cb.rho(sb) * dt);
        n2 + ((dt > 0.0) & (end > start)) as usize
    }
}

impl Analytic {
    /// [`Analytic::split`] where `l / (Sb − Sf)` overflows or `Sb − Sf` does (scalars near
    /// ±f64::MAX, lengths near f64::MAX): piece lengths as fractions of `l` from the halved
    /// scalars, depths capped at [`EXTREME_DEPTH`] (beyond which every weight is already
    /// its limit) so that no depth is ∞ or `0·∞`.
    #[cold]
    #[inline(never)]
    fn split_extreme(
        &self,
        sf: f64,
        sb: f64,
        l: f64,
        mut piece: impl FnMut(usize, f64, f64, f64, f64),
    ) {
        let dsh = sb * 0.5 - sf * 0.5;
        let depth = |r: f64, dt: f64| {
            if r == 0.0 {
                0.0
            } else {
                (r * dt).min(EXTREME_DEPTH)
            }
        };
        self.for_each_piece(sf, sb, |i, s0, s1| {
            let dt = l * ((s1 * 0.5 - s0 * 0.5) / dsh);
            if dt.is_nan() || dt <= 0.0 {
                return;
            }
            let cell = &self.cells[i];
            let (d0, d1) = (s0 - cell.s0, s1 - cell.s0);
            piece(
                i,
                d0,
                d1,
                depth(cell.rho_at(d0), dt),
                depth(cell.rho_at(d1), dt),
            );
        });
    }
}

/// Largest optical depth [`Analytic::split_extreme`] passes on: `exp(−1e300)` is 0 and
/// every weight its limit long before.
const EXTREME_DEPTH: f64 = 1e300;

/// What [`Analytic::split`] made of a segment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// Non-finite scalars or `l ≤ 0` (or NaN): [`Rgba::ZERO`].
    Zero,
    /// `Sb = Sf`: one piece of constant `ρ` and `κ`.
    Constant,
    /// The general case: zero or more pieces.
    Pieces,
}

/// The RGBA of a [`Kind::Constant`] segment from its one piece (weights `w`, scalar
/// `cell.s0 + d` in `cell`, depth `tau`).
#[inline(always)]
fn constant_rgba(w: PieceWeights, cell: &Cell, d: f64, tau: f64) -> Rgba {
    let (c, _) = constant_colour(w, cell, d);
    Rgba::new(c[0], c[1], c[2], one_minus_exp_neg(tau))
}

/// The RGBA of a [`Kind::Constant`] segment under [`ALPHA_COMPOSED`]: its colour and the
/// `α` of its one piece's weights ([`constant_colour`]).
#[inline(always)]
fn constant_composed(w: PieceWeights, cell: &Cell, d: f64) -> Rgba {
    let (c, a) = constant_colour(w, cell, d);
    Rgba::new(c[0], c[1], c[2], a)
}

/// The colour of a [`Kind::Constant`] segment (and its `α` from the weights, unused).
#[inline(always)]
fn constant_colour(w: PieceWeights, cell: &Cell, d: f64) -> ([f64; 3], f64) {
    let kap = cell.kappa_at(d);
    let a = w.front + w.back;
    ([a * kap[0], a * kap[1], a * kap[2]], a)
}

/// A segment's opacity from its total depth `tau` and transmittance `trans`: the Taylor
/// sum of `1 − e^{−τ}` while thin (exact for tiny depths), else `1 − T` (which loses < 2
/// bits there): [`Acc::finish`]'s choice, and [`one_minus_exp_neg`]'s with `trans =
/// e^{−τ}`. Both sides are computed, so a loop of it vectorises.
#[inline(always)]
fn alpha_from(tau: f64, trans: f64) -> f64 {
    let thin = taylor_one_minus_exp_neg(tau);
    let deep = 1.0 - trans;
    if tau < EXPM1_SERIES_DEPTH { thin } else { deep }
}

/// Stage 3: front-to-back composition of a segment's pieces (`C += T·C_piece`,
/// `T *= ζ`, `Στ`), the one sequence of operations of every path.
struct Acc {
    trans: f64,
    tau: f64,
    c: [f64; 3],
    /// `Σ T·(front + back)`: the pieces' opacities composed front to back, as the colour
    /// ([`Acc::finish_composed`]).
    a: f64,
}

impl Acc {
    #[inline(always)]
    fn new() -> Self {
        Acc {
            trans: 1.0,
            tau: 0.0,
            c: [0.0; 3],
            a: 0.0,
        }
    }

    /// Adds the piece `s0 → s1` of `cell` (`d0 = s0 − cell.s0`, `d1 = s1 − cell.s0`) with
    /// depth `tau = (p+q)/2` and weights `w`.
    #[inline(always)]
    fn add(&mut self, cell: &Cell, d0: f64, d1: f64, tau: f64, w: PieceWeights) {
        let (kf, kb) = (cell.kappa_at(d0), cell.kappa_at(d1));
        for ch in 0..3 {
            self.c[ch] += self.trans * (kf[ch] * w.front + kb[ch] * w.back);
        }
        // `compose_lanes`' lane 3 (`κ = 1`: `1·front + 1·back` is this sum exactly).
        self.a += self.trans * (w.front + w.back);
        self.trans *= w.transmittance;
        self.tau += tau;
    }

    /// The RGBA of a [`Kind::Pieces`] segment.
    #[inline(always)]
    fn finish(&self) -> Rgba {
        // Thin: the series keeps tiny α exact; deeper, 1 − T loses < 2 bits.
        let alpha = if self.tau < EXPM1_SERIES_DEPTH {
            one_minus_exp_neg(self.tau)
        } else {
            1.0 - self.trans
        };
        Rgba::new(self.c[0], self.c[1], self.c[2], alpha)
    }

    /// The RGBA of a [`Kind::Pieces`] segment with the composed opacity `Σ T·α_piece`
    /// ([`ALPHA_COMPOSED`]): the colour's own sum with `κ = 1`, so `C ≤ α` holds by the
    /// monotonicity of rounding where `κ ≤ 1`.
    #[inline(always)]
    fn finish_composed(&self) -> Rgba {
        Rgba::new(self.c[0], self.c[1], self.c[2], self.a)
    }

    /// [`Acc::finish`]'s parts: colour, total depth and transmittance (its `α` is
    /// [`alpha_from`] of the last two).
    #[inline(always)]
    fn parts(&self) -> ([f64; 3], f64, f64) {
        (self.c, self.tau, self.trans)
    }
}

/// Knots below which a linear, branch-free count beats a binary search (whose branches a
/// stream of unrelated segments mispredicts).
const LINEAR_SCAN_KNOTS: usize = 16;

impl Analytic {
    /// Number of knots `≤ s`: `partition_point(|x| x <= s)`; by bucket
    /// ([`Analytic::bucket_count`]) where the knots fit the buckets, else over the
    /// fixed-size padded copy [`Analytic::scan`] (`+∞` beyond the knots, never `≤` a finite
    /// `s`) where the knots fit it, so the count is a few vector compares (as a loop over
    /// the slice of unknown length it stayed scalar: about 60 instructions per segment on
    /// `spiky`).
    #[inline(always)]
    pub(crate) fn count_le(&self, s: f64) -> usize {
        if let Some(b) = &self.buckets {
            Self::bucket_count::<true>(b, s)
        } else if self.knots.len() <= LINEAR_SCAN_KNOTS {
            self.scan.iter().map(|&x| (x <= s) as usize).sum()
        } else {
            self.knots.partition_point(|&x| x <= s)
        }
    }

    /// Number of knots `< s`: `partition_point(|x| x < s)` (as [`Analytic::count_le`]).
    #[inline(always)]
    fn count_lt(&self, s: f64) -> usize {
        if let Some(b) = &self.buckets {
            Self::bucket_count::<false>(b, s)
        } else if self.knots.len() <= LINEAR_SCAN_KNOTS {
            self.scan.iter().map(|&x| (x < s) as usize).sum()
        } else {
            self.knots.partition_point(|&x| x < s)
        }
    }

    /// [`Analytic::count_le`] (`LE`) or [`Analytic::count_lt`] (`!LE`) of finite or NaN `s`
    /// by bucket: the knots in buckets before `f(s)` are `< s` and those in buckets after
    /// it `> s` ([`Buckets::bucket`] is monotone), so the count is the knots before `s`'s
    /// bucket plus those of its (at most two) that are `≤ s` (`< s`); the next two knots
    /// are compared whatever bucket they are in (those of a later bucket are `> s`, the
    /// padding NaN). A multiply, a load and two compares, no branch: about half the
    /// instructions of the vector scan.
    #[inline(always)]
    fn bucket_count<const LE: bool>(b: &Buckets, s: f64) -> usize {
        let i0 = b.first[b.bucket(s)] as usize;
        let below = |x: f64| (if LE { x <= s } else { x < s }) as usize;
        let k = &b.knots;
        i0 + below(k[i0 & (k.len() - 1)]) + below(k[(i0 + 1) & (k.len() - 1)])
    }

    /// For finite `s`, [`Analytic::count_le`] (`LE`) or [`Analytic::count_lt`] (`!LE`),
    /// found by stepping from `hint` (any value; clamped to the knot count): the knots are
    /// sorted, so the steps stop at the one index `c` with `knots[c − 1] ≤ s < knots[c]`
    /// (`<` and `≤` for `count_lt`), the partition point. Along a ray, `hint` is the
    /// previous segment's count, and this is a compare or two (NaN would stop at `hint`:
    /// callers pass finite scalars only).
    #[inline(always)]
    fn count_from<const LE: bool>(&self, s: f64, hint: usize) -> usize {
        let k = &self.knots[..];
        let below = |x: f64| if LE { x <= s } else { x < s };
        let mut c = hint.min(k.len());
        while c < k.len() && below(k[c]) {
            c += 1;
        }
        while c > 0 && !below(k[c - 1]) {
            c -= 1;
        }
        c
    }
}

/// How stage 1 ([`Analytic::split`]) finds a scalar's knot counts (`count_le`, `count_lt`):
/// every strategy gives the same numbers, so the same pieces and bits; only the cost
/// differs. [`Analytic::split`] asks for a segment's counts in ray order (front end first).
pub(crate) trait KnotCounts {
    /// The segments have many pieces (unrelated segments over the TF's range): stage 1
    /// re-slices the knots once per segment so that its loop over interior pieces has no
    /// bounds checks (`Scan`: callgrind `STREAM=peer segment_speed`, `analytic` spiky 1128.6
    /// → 1114.7 instructions a segment, `partial` 724.9 → 718.3); not along a ray
    /// (`Hinted`, about one piece a segment: `f64_batch` 342.2 M → 343.0 M).
    const MANY_PIECES: bool;
    /// [`Analytic::count_le`] of `s` (finite).
    fn le(&mut self, a: &Analytic, s: f64) -> usize;
    /// [`Analytic::count_lt`] of `s` (finite).
    fn lt(&mut self, a: &Analytic, s: f64) -> usize;
}

/// Each count from scratch (a few vector compares, or a binary search): for unrelated
/// segments, the f32 batches' streams and the per-segment paths.
pub(crate) struct Scan;

impl KnotCounts for Scan {
    const MANY_PIECES: bool = true;
    #[inline(always)]
    fn le(&mut self, a: &Analytic, s: f64) -> usize {
        a.count_le(s)
    }
    #[inline(always)]
    fn lt(&mut self, a: &Analytic, s: f64) -> usize {
        a.count_lt(s)
    }
}

/// Each count stepped from the previous one ([`Analytic::count_from`]): along a ray,
/// consecutive segments share an end scalar, so a compare or two instead of two scans of
/// the knots (the f64 batch, `integrate_batch_f64`).
pub(crate) struct Hinted(usize);

impl KnotCounts for Hinted {
    const MANY_PIECES: bool = false;
    #[inline(always)]
    fn le(&mut self, a: &Analytic, s: f64) -> usize {
        self.0 = a.count_from::<true>(s, self.0);
        self.0
    }
    #[inline(always)]
    fn lt(&mut self, a: &Analytic, s: f64) -> usize {
        self.0 = a.count_from::<false>(s, self.0);
        self.0
    }
}

impl SegmentMethod for Analytic {
    /// The f64 closed form, with `C ≤ α` restored where rounding broke it by an ulp (the
    /// clamp moves `C` only towards the true value).
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        clamp_colour(self.eval(sf, sb, l))
    }

    #[inline]
    fn integrate_f32(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        self.eval(sf as f64, sb as f64, l as f64).to_f32()
    }

    fn integrate_batch(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        self.staged_batch(&AnalyticKernel(self), segs, out, |s| {
            self.integrate_f32(s.sf, s.sb, s.l)
        })
    }

    /// The staged batch in f64 ([`Analytic::batch_f64`]), compiled for AVX2 + FMA where the
    /// CPU has them ([`crate::simd::dispatch_fn`]; no fused multiply-add, so the same bits),
    /// with its scratch held per thread (the ray caster calls this once or twice per ray).
    fn integrate_batch_f64(&self, segs: &[[f64; 3]], out: &mut [Rgba]) {
        assert_eq!(
            segs.len(),
            out.len(),
            "integrate_batch_f64: length mismatch"
        );
        if self.knots.len() >= PIECES {
            // A segment's pieces might not fit one block.
            for (s, o) in segs.iter().zip(out.iter_mut()) {
                *o = self.integrate(s[0], s[1], s[2]);
            }
            return;
        }
        F64_SCRATCH.with(|cell| {
            let taken = cell.borrow_mut().take();
            let (mut pc, mut sc) = taken.unwrap_or_else(|| (Pieces::boxed(), Scratch::boxed()));
            crate::simd::dispatch_fn(
                #[inline(always)]
                || self.batch_f64(segs, out, &mut pc, &mut sc),
            );
            *cell.borrow_mut() = Some((pc, sc));
        })
    }
}

/// `integrate`'s last step: `C ≤ α` restored where rounding broke it by an ulp (the clamp
/// moves `C` only towards the true value; not `f64::min`, which would turn a NaN into α).
#[inline(always)]
pub(crate) fn clamp_colour(c: Rgba) -> Rgba {
    let clamp = |v: f64| if v > c.a { c.a } else { v };
    Rgba::new(clamp(c.r), clamp(c.g), clamp(c.b), c.a)
}

thread_local! {
    /// The scratch of [`Analytic::integrate_batch_f64`], one per thread, allocated on the
    /// thread's first call (the ray caster calls it per ray: a fresh 30 KiB per call would
    /// be an allocation and a page of zeroing in its hot loop).
    static F64_SCRATCH: std::cell::RefCell<Option<(Box<Pieces>, Box<Scratch>)>> =
        const { std::cell::RefCell::new(None) };
}

/// Segments per block of the batch kernel.
const BLOCK: usize = 64;

/// Pieces per block of the batch kernel: a block ends early when the next segment's pieces
/// (at most one more than the knots) might not fit. About 25 KiB of scratch, in L1.
pub(crate) const PIECES: usize = 160;

/// The staged batch's opacity ([`Analytic::batch_with`]'s `ALPHA`): each segment's
/// `1 − e^{−Στ}` when finished ([`Acc::finish`]: the series while thin, else `1 − T`).
pub(crate) const ALPHA_FINISH: u8 = 0;
/// [`ALPHA_FINISH`]'s opacity, every segment's in one vector loop after the composition
/// ([`Analytic::stage3_vector_alpha`]; `analytic`'s batches).
pub(crate) const ALPHA_VECTOR: u8 = 1;
/// The pieces' opacities composed front to back as the colour, `Σ T·(front + back)`
/// ([`Acc::finish_composed`]; a constant segment's `front + back`): no `Στ`, no series;
/// `partial`'s f32 paths, whose pieces' `α` are f32-accurate anyway. Its results end with
/// [`clamp_colour`], as `integrate`'s do: the composed `α` is the colour's own sum with
/// `κ = 1`, so `C ≤ α` holds by the monotonicity of rounding wherever `κ ≤ 1`, but `κ`'s
/// interpolation in a cell can round an ulp above 1. (With the segment's exact
/// `1 − e^{−Στ}` beside the pieces' f32 `α`, `ptbench stress` had found 30 of 30,006
/// hard-corner segments with the colour one f32 ulp above `α`.) Clamped before the f32
/// rounding, which is monotone: the bits of a clamp after it.
pub(crate) const ALPHA_COMPOSED: u8 = 2;

// The padded loops (`stage2`'s series, `stage3_vector_alpha`'s opacities) run to whole
// vectors of 4.
const _: () = assert!(PIECES.is_multiple_of(4) && BLOCK.is_multiple_of(4));

/// The pieces of one block of segments, structure of arrays: what stage 1
/// ([`Analytic::split`]) writes, stage 2 (a method's weights) reads and completes, and
/// stage 3 (composition, [`Acc`]) reads. Shared by `analytic` and [`crate::partial`].
pub(crate) struct Pieces {
    // Stage 1: per segment.
    kind: [Kind; BLOCK],
    end: [u32; BLOCK],
    // Stage 3: per segment, colour, total depth, transmittance and opacity.
    rgb: [[f64; 3]; BLOCK],
    seg_tau: [f64; BLOCK],
    seg_trans: [f64; BLOCK],
    seg_alpha: [f64; BLOCK],
    // Stage 1: per piece.
    cell: [u32; PIECES],
    /// The piece's ends relative to its cell's `s0` (`Analytic::split`'s `d0`, `d1`).
    d0: [f64; PIECES],
    d1: [f64; PIECES],
    /// Front optical depth `p = ρ(s0)·dt` of each piece.
    pub(crate) p: [f64; PIECES],
    /// Back optical depth `q = ρ(s1)·dt` of each piece.
    pub(crate) q: [f64; PIECES],
    // Stage 2 writes these.
    /// `τ = (p + q)/2`.
    pub(crate) tau: [f64; PIECES],
    /// The piece's weights.
    pub(crate) w: [PieceWeights; PIECES],
    // Stage 1 writes these under [`ALPHA_COMPOSED`], for [`Analytic::compose_flat_lanes`].
    /// All ones, except 0 at the first piece of each segment (where composition restarts).
    keep: [u64; PIECES],
    /// The composed colour and opacity after each piece (at a segment's last piece, the
    /// segment's).
    acc: [[f64; 4]; PIECES],
}

impl Pieces {
    /// Piece `m` (clamped to the last: a no-op where the caller's room holds, and no
    /// bounds checks) with its restart mark "go on" ([`Analytic::split_flat`]'s scalar
    /// pieces).
    #[inline(always)]
    fn put(&mut self, m: usize, c: usize, d0: f64, d1: f64, p: f64, q: f64) {
        let m = m.min(PIECES - 1);
        self.cell[m] = c as u32;
        self.d0[m] = d0;
        self.d1[m] = d1;
        self.p[m] = p;
        self.q[m] = q;
        self.keep[m] = u64::MAX;
    }

    /// Zeroed, on the heap (about 11 KiB).
    pub(crate) fn boxed() -> Box<Self> {
        Box::new(Pieces {
            kind: [Kind::Zero; BLOCK],
            end: [0; BLOCK],
            rgb: [[0.0; 3]; BLOCK],
            seg_tau: [0.0; BLOCK],
            seg_trans: [0.0; BLOCK],
            seg_alpha: [0.0; BLOCK],
            cell: [0; PIECES],
            d0: [0.0; PIECES],
            d1: [0.0; PIECES],
            p: [0.0; PIECES],
            q: [0.0; PIECES],
            tau: [0.0; PIECES],
            w: [PieceWeights::default(); PIECES],
            keep: [0; PIECES],
            acc: [[0.0; 4]; PIECES],
        })
    }
}

/// Stage 2 scratch of `analytic`'s batch: the pieces' lists, packed, and the closed form's
/// intermediate values per piece ([`Closed`]).
pub(crate) struct Scratch {
    /// The thin pieces (their indices, depths, weights), packed for the series.
    series: [u32; PIECES],
    sp: [f64; PIECES],
    sq: [f64; PIECES],
    st: [f64; PIECES],
    /// The thin pieces' weights (`front`, `back`, `transmittance`), apart for the lanes.
    wf: [f64; PIECES],
    wb: [f64; PIECES],
    wt: [f64; PIECES],
    /// The series' constants in four lanes ([`series_lanes`]).
    #[cfg(target_arch = "x86_64")]
    lanes: SeriesLanes,
    /// The other pieces, packed for the closed form (when [`stage2`] packs them).
    closed: [u32; PIECES],
    cp: [f64; PIECES],
    cq: [f64; PIECES],
    ct: [f64; PIECES],
    cw: [PieceWeights; PIECES],
    cs: Closed,
}

/// The closed form's intermediate values per piece ([`closed_form`]).
struct Closed {
    zeta: [f64; PIECES],
    gh: [f64; PIECES],
    m: [f64; PIECES],
    rp: [u32; PIECES],
    rq: [u32; PIECES],
    tp: [f64; PIECES],
    tq: [f64; PIECES],
    fast: [bool; PIECES],
    fp: [f64; PIECES],
    fq: [f64; PIECES],
    other: [u32; PIECES],
}

impl Scratch {
    pub(crate) fn boxed() -> Box<Self> {
        Box::new(Scratch {
            series: [0; PIECES],
            sp: [0.0; PIECES],
            sq: [0.0; PIECES],
            st: [0.0; PIECES],
            wf: [0.0; PIECES],
            wb: [0.0; PIECES],
            wt: [0.0; PIECES],
            #[cfg(target_arch = "x86_64")]
            lanes: SeriesLanes::new(),
            closed: [0; PIECES],
            cp: [0.0; PIECES],
            cq: [0.0; PIECES],
            ct: [0.0; PIECES],
            cw: [PieceWeights::default(); PIECES],
            cs: Closed {
                zeta: [0.0; PIECES],
                gh: [0.0; PIECES],
                m: [0.0; PIECES],
                rp: [0; PIECES],
                rq: [0; PIECES],
                tp: [0.0; PIECES],
                tq: [0.0; PIECES],
                fast: [false; PIECES],
                fp: [0.0; PIECES],
                fq: [0.0; PIECES],
                other: [0; PIECES],
            },
        })
    }
}

impl Analytic {
    /// `integrate_batch` of a staged method on this TF's pieces: `kernel` (whose `run`
    /// calls [`Analytic::batch_with`]) through [`crate::simd::dispatch`], or, for a TF
    /// with more knots than a block has pieces, the method's `integrate_f32`, `single`,
    /// per segment.
    #[inline]
    pub(crate) fn staged_batch<K: crate::simd::BatchKernel>(
        &self,
        kernel: &K,
        segs: &[Segment],
        out: &mut [[f32; 4]],
        single: impl Fn(&Segment) -> [f32; 4],
    ) {
        if self.knots.len() < PIECES {
            crate::simd::dispatch(kernel, segs, out)
        } else {
            // A segment's pieces might not fit one block.
            assert_eq!(segs.len(), out.len(), "integrate_batch: length mismatch");
            for (s, o) in segs.iter().zip(out.iter_mut()) {
                *o = single(s);
            }
        }
    }

    /// The staged batch (for [`crate::simd::dispatch`]): per block of segments, stage 1
    /// splits them into pieces ([`Analytic::split`]); `stage2(pieces, n)` computes the
    /// first `n` pieces' `tau` and weights `w` (for `analytic`, [`stage2`]: loops over the
    /// block's pieces, each one elementwise step of [`piece_weights`]; for
    /// [`crate::partial`], the table lookup); stage 3 composes each segment ([`Acc`]),
    /// with the opacity `ALPHA` says: [`ALPHA_VECTOR`] every segment's in one vector loop
    /// ([`Analytic::stage3_vector_alpha`]), [`ALPHA_FINISH`] each at once and
    /// [`ALPHA_COMPOSED`] the pieces' composed ([`Analytic::stage3`]). The operations per
    /// piece and per segment are those of [`Analytic::eval_with_alpha`] with the same
    /// weights (`ALPHA_VECTOR`'s those of `ALPHA_FINISH`), hence its bits. Needs
    /// `knots.len() < PIECES`.
    #[inline(always)]
    pub(crate) fn batch_with<const ALPHA: u8>(
        &self,
        segs: &[Segment],
        out: &mut [[f32; 4]],
        stage2: impl FnMut(&mut Pieces, usize),
    ) {
        self.batch_with_lanes::<ALPHA>(segs, out, crate::simd::avx2_fma(), stage2)
    }

    /// [`Analytic::batch_with`], composing with [`Analytic::compose_lanes`] if `lanes`
    /// (which must be false where the CPU lacks AVX2 or FMA), else with [`Acc`] per piece
    /// (the tests run both).
    #[inline(always)]
    pub(crate) fn batch_with_lanes<const ALPHA: u8>(
        &self,
        segs: &[Segment],
        out: &mut [[f32; 4]],
        lanes: bool,
        stage2: impl FnMut(&mut Pieces, usize),
    ) {
        assert_eq!(segs.len(), out.len(), "integrate_batch: length mismatch");
        let lanes = lanes && crate::simd::avx2_fma();
        self.staged::<ALPHA>(
            &mut Pieces::boxed(),
            &mut Scan,
            lanes,
            segs.len(),
            #[inline(always)]
            |i| {
                let s = &segs[i];
                (s.sf as f64, s.sb as f64, s.l as f64)
            },
            #[inline(always)]
            |i, c| {
                let c = if ALPHA == ALPHA_COMPOSED {
                    clamp_colour(c)
                } else {
                    c
                };
                out[i] = c.to_f32()
            },
            stage2,
        )
    }

    /// The three stages over `len` segments, `input(i)` giving segment `i`'s `(Sf, Sb, l)`
    /// in f64 and `output(i, rgba)` taking its result (before any rounding), with the
    /// pieces in `sc` and the knot counts from `counts` ([`Scan`] or [`Hinted`]): the one
    /// loop of [`Analytic::batch_with`] (f32 in and out) and [`Analytic::batch_f64`] (the ray
    /// caster's f64 segments). Needs `knots.len() < PIECES`.
    // The stages' inputs and outputs are closures, and the knot counts and composition
    // two strategies: grouping them in a struct would only rename them.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn staged<const ALPHA: u8>(
        &self,
        sc: &mut Pieces,
        counts: &mut impl KnotCounts,
        lanes: bool,
        len: usize,
        input: impl Fn(usize) -> (f64, f64, f64),
        mut output: impl FnMut(usize, Rgba),
        mut stage2: impl FnMut(&mut Pieces, usize),
    ) {
        let max_pieces = self.knots.len() + 1;
        // A block must hold one segment's pieces, or the loop below never advances (the
        // callers take the per-segment path for such TFs; this keeps a new caller from
        // hanging instead).
        assert!(
            max_pieces <= PIECES,
            "staged: {} knots need more than the block's {PIECES} pieces",
            self.knots.len()
        );
        // `Analytic::split_flat` for the composed opacity on AVX2, with its room.
        let flat = cfg!(target_arch = "x86_64")
            && ALPHA == ALPHA_COMPOSED
            && lanes
            && max_pieces + FLAT_PAD <= PIECES;
        let room = if flat {
            max_pieces + FLAT_PAD
        } else {
            max_pieces
        };
        let mut done = 0;
        while done < len {
            // Stage 1.
            let mut n = 0usize;
            let mut nseg = 0;
            for idx in done..len.min(done + BLOCK) {
                if n + room > PIECES {
                    break;
                }
                let (sf, sb, l) = input(idx);
                let sc = &mut *sc;
                #[cfg(target_arch = "x86_64")]
                if flat {
                    // SAFETY: `flat` implies `lanes`, which the callers of `staged` set
                    // only where the CPU has AVX2 and FMA; `n + room ≤ PIECES` above.
                    #[allow(unsafe_code)]
                    let (kind, next) = unsafe { self.split_flat(sf, sb, l, sc, n) };
                    sc.kind[nseg] = kind;
                    n = next;
                    sc.end[nseg] = n as u32;
                    nseg += 1;
                    continue;
                }
                let first = n;
                sc.kind[nseg] = self.split(
                    sf,
                    sb,
                    l,
                    counts,
                    #[inline(always)]
                    |c, d0, d1, p, q| {
                        sc.cell[n] = c as u32;
                        sc.d0[n] = d0;
                        sc.d1[n] = d1;
                        sc.p[n] = p;
                        sc.q[n] = q;
                        if ALPHA == ALPHA_COMPOSED {
                            sc.keep[n] = u64::MAX;
                        }
                        n += 1;
                    },
                );
                if ALPHA == ALPHA_COMPOSED {
                    // The segment's first piece (or, with none, the next segment's, which
                    // that segment's pieces and this store write again): `first <
                    // PIECES − max_pieces` by the test above.
                    sc.keep[first] = 0;
                }
                sc.end[nseg] = n as u32;
                nseg += 1;
            }
            stage2(sc, n);
            match ALPHA {
                ALPHA_VECTOR => {
                    self.stage3_vector_alpha(sc, nseg, lanes, |j, c| output(done + j, c))
                }
                ALPHA_COMPOSED => {
                    self.stage3_composed(sc, n, nseg, lanes, |j, c| output(done + j, c))
                }
                _ => self.stage3::<false>(sc, nseg, lanes, |j, c| output(done + j, c)),
            }
            done += nseg;
        }
    }

    /// Stage 3 per segment: each segment's pieces composed ([`Acc`]) and finished at once
    /// (`Acc::finish`, [`constant_rgba`]: the opacity's branch is taken per segment).
    /// `partial` uses it: 1.2 % fewer instructions than [`Analytic::stage3_vector_alpha`]
    /// there, `analytic` 0.9 % more (callgrind, `REPS=1 segment_speed` on `spiky`).
    /// `COMPOSED`: the opacity of [`ALPHA_COMPOSED`].
    #[inline(always)]
    fn stage3<const COMPOSED: bool>(
        &self,
        sc: &Pieces,
        nseg: usize,
        lanes: bool,
        mut output: impl FnMut(usize, Rgba),
    ) {
        let mut i = 0usize;
        for j in 0..nseg {
            let end = sc.end[j] as usize;
            let c = match sc.kind[j] {
                Kind::Zero => Rgba::ZERO,
                Kind::Constant if COMPOSED => {
                    constant_composed(sc.w[i], &self.cells[sc.cell[i] as usize], sc.d0[i])
                }
                Kind::Constant => {
                    constant_rgba(sc.w[i], &self.cells[sc.cell[i] as usize], sc.d0[i], sc.p[i])
                }
                Kind::Pieces if COMPOSED => self.compose(sc, i, end, lanes).finish_composed(),
                Kind::Pieces => self.compose(sc, i, end, lanes).finish(),
            };
            output(j, c);
            i = end;
        }
    }

    /// Stage 3 under [`ALPHA_COMPOSED`] for the `n` pieces of `nseg` segments: where
    /// `lanes`, every piece composed in one loop over the block
    /// ([`Analytic::compose_flat_lanes`]: no loop per segment, whose exit a stream of
    /// segments with varying piece counts mispredicts about once a segment), then each
    /// segment's result read at its last piece; else [`Analytic::stage3`]. The same bits.
    #[inline(always)]
    fn stage3_composed(
        &self,
        sc: &mut Pieces,
        n: usize,
        nseg: usize,
        lanes: bool,
        mut output: impl FnMut(usize, Rgba),
    ) {
        #[cfg(target_arch = "x86_64")]
        if lanes {
            // SAFETY: `lanes` is `crate::simd::avx2_fma()` (the callers of `staged` pass
            // it), so the CPU has AVX2 and FMA, all that `compose_flat_lanes` requires.
            #[allow(unsafe_code)]
            unsafe {
                self.compose_flat_lanes(sc, n)
            };
            let mut i = 0usize;
            for j in 0..nseg {
                let end = (sc.end[j] as usize).min(PIECES);
                let c = match sc.kind[j] {
                    Kind::Zero => Rgba::ZERO,
                    Kind::Constant => {
                        constant_composed(sc.w[i], &self.cells[sc.cell[i] as usize], sc.d0[i])
                    }
                    // `Acc::new().finish_composed()` where no piece is left.
                    Kind::Pieces if end == i => Rgba::new(0.0, 0.0, 0.0, 0.0),
                    Kind::Pieces => {
                        let a = sc.acc[end - 1];
                        Rgba::new(a[0], a[1], a[2], a[3])
                    }
                };
                output(j, c);
                i = end;
            }
            return;
        }
        let _ = n;
        self.stage3::<true>(sc, nseg, lanes, output)
    }

    /// Stage 3 with the opacities apart: composition, then every segment's opacity in one
    /// branch-free loop (the Taylor sum of `1 − e^{−τ}` four wide, selected as
    /// `Acc::finish` and `constant_rgba` choose it), then the results; the same bits as
    /// [`Analytic::stage3`]. `analytic`'s f32 and f64 batches use it.
    #[inline(always)]
    fn stage3_vector_alpha(
        &self,
        sc: &mut Pieces,
        nseg: usize,
        lanes: bool,
        mut output: impl FnMut(usize, Rgba),
    ) {
        let mut i = 0usize;
        for j in 0..nseg {
            let end = sc.end[j] as usize;
            (sc.rgb[j], sc.seg_tau[j], sc.seg_trans[j]) = match sc.kind[j] {
                // α = 0 from τ = 0 (the Taylor sum of 0 is +0, as `Rgba::ZERO`'s).
                Kind::Zero => ([0.0; 3], 0.0, 1.0),
                Kind::Constant => {
                    let tau = sc.p[i];
                    let (rgb, _) =
                        constant_colour(sc.w[i], &self.cells[sc.cell[i] as usize], sc.d0[i]);
                    // `one_minus_exp_neg`'s deep branch is `1 − e^{−τ}`.
                    let trans = if tau < EXPM1_SERIES_DEPTH {
                        1.0
                    } else {
                        exp_neg(tau)
                    };
                    (rgb, tau, trans)
                }
                Kind::Pieces => self.compose(sc, i, end, lanes).parts(),
            };
            i = end;
        }
        // Whole vectors (`BLOCK` is a multiple of 4): the lanes past `nseg` hold stale
        // (finite or not, harmless) values and are never read.
        let n4 = nseg.next_multiple_of(4);
        let ins = sc.seg_tau[..n4].iter().zip(&sc.seg_trans[..n4]);
        for (a, (&tau, &trans)) in sc.seg_alpha[..n4].iter_mut().zip(ins) {
            *a = alpha_from(tau, trans);
        }
        for j in 0..nseg {
            let c = sc.rgb[j];
            output(j, Rgba::new(c[0], c[1], c[2], sc.seg_alpha[j]));
        }
    }

    /// Front-to-back composition of pieces `i..end` of `sc`: [`Analytic::compose_lanes`]
    /// if `lanes` (true only where the CPU has AVX2 and FMA), else [`Acc::add`] per piece;
    /// the same bits.
    #[inline(always)]
    fn compose(&self, sc: &Pieces, i: usize, end: usize, lanes: bool) -> Acc {
        #[cfg(target_arch = "x86_64")]
        if lanes {
            // SAFETY: `lanes` is `crate::simd::avx2_fma()` (the callers of `staged` pass
            // it), so the CPU has AVX2 and FMA, all that `compose_lanes` requires.
            #[allow(unsafe_code)]
            return unsafe { self.compose_lanes(sc, i, end) };
        }
        let _ = lanes;
        let mut acc = Acc::new();
        for k in i..end {
            acc.add(
                &self.cells[sc.cell[k] as usize],
                sc.d0[k],
                sc.d1[k],
                sc.tau[k],
                sc.w[k],
            );
        }
        acc
    }

    /// [`Analytic::compose`] with the three colour channels in the lanes of one AVX
    /// register: per piece `κ` at both ends from the cell's [`LaneCell`] rows (`k0 + dk·d`,
    /// `d = s − s0` as stage 1 stored it), the piece colour `κf·front + κb·back` and `C += T·colour`, each lane
    /// the operations of [`Cell::kappa`] and [`Acc::add`] in their order (no fused
    /// multiply-add), so the same bits; `T` and `Στ` stay scalar. LLVM kept `Acc`'s
    /// channels in scalar and two-lane registers (43 instructions a piece).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn compose_lanes(&self, sc: &Pieces, i: usize, end: usize) -> Acc {
        use std::arch::x86_64::*;
        // `k < end ≤ PIECES` below, so no access to the per-piece arrays is checked (slices
        // of five arrays cost two compares each per segment).
        let end = end.min(PIECES);
        let mut c = _mm256_setzero_pd();
        let (mut trans, mut tau) = (1.0f64, 0.0f64);
        for k in i..end {
            debug_assert!((sc.cell[k] as usize) < self.cells.len());
            // `as u8`: below `LANE_CELLS`, no bounds check (the index is, see `lanes`).
            let lc = &self.lanes[sc.cell[k] as u8 as usize];
            // SAFETY: `k0` and `dk` are 32 readable bytes each (`[f64; 4]`, aligned to 32).
            #[allow(unsafe_code)]
            let (k0, dk) = unsafe {
                (
                    _mm256_load_pd(lc.k0.as_ptr()),
                    _mm256_load_pd(lc.dk.as_ptr()),
                )
            };
            let w = &sc.w[k];
            let kf = _mm256_add_pd(k0, _mm256_mul_pd(dk, _mm256_set1_pd(sc.d0[k])));
            let kb = _mm256_add_pd(k0, _mm256_mul_pd(dk, _mm256_set1_pd(sc.d1[k])));
            let col = _mm256_add_pd(
                _mm256_mul_pd(kf, _mm256_set1_pd(w.front)),
                _mm256_mul_pd(kb, _mm256_set1_pd(w.back)),
            );
            c = _mm256_add_pd(c, _mm256_mul_pd(_mm256_set1_pd(trans), col));
            trans *= w.transmittance;
            tau += sc.tau[k];
        }
        let mut out = [0.0f64; 4];
        // SAFETY: `out` is 32 writable bytes; unaligned store allowed.
        #[allow(unsafe_code)]
        unsafe {
            _mm256_storeu_pd(out.as_mut_ptr(), c)
        };
        Acc {
            trans,
            tau,
            c: [out[0], out[1], out[2]],
            a: out[3],
        }
    }

    /// [`Analytic::compose_lanes`] over the first `n` pieces of the block at once, each
    /// segment's composition restarting at its first piece (`keep` 0 there: `C = +0`,
    /// `T = 1`, as [`Acc::new`]) and the composed colour and opacity stored after every
    /// piece (`acc`): per segment the operations of `compose_lanes`, hence its bits. `T`
    /// stays in all four lanes (multiplied by the broadcast `ζ`: the same product in each).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn compose_flat_lanes(&self, sc: &mut Pieces, n: usize) {
        use std::arch::x86_64::*;
        let n = n.min(PIECES);
        let one = _mm256_set1_pd(1.0);
        let mut c = _mm256_setzero_pd();
        let mut trans = one;
        for k in 0..n {
            debug_assert!((sc.cell[k] as usize) < self.cells.len());
            let lc = &self.lanes[sc.cell[k] as u8 as usize];
            // SAFETY: `k0` and `dk` are 32 readable bytes each (`[f64; 4]`, aligned to 32).
            #[allow(unsafe_code)]
            let (k0, dk) = unsafe {
                (
                    _mm256_load_pd(lc.k0.as_ptr()),
                    _mm256_load_pd(lc.dk.as_ptr()),
                )
            };
            // All ones to go on, 0 to restart.
            let keep = _mm256_castsi256_pd(_mm256_set1_epi64x(sc.keep[k] as i64));
            c = _mm256_and_pd(c, keep);
            trans = _mm256_blendv_pd(one, trans, keep);
            let w = &sc.w[k];
            let kf = _mm256_add_pd(k0, _mm256_mul_pd(dk, _mm256_set1_pd(sc.d0[k])));
            let kb = _mm256_add_pd(k0, _mm256_mul_pd(dk, _mm256_set1_pd(sc.d1[k])));
            let col = _mm256_add_pd(
                _mm256_mul_pd(kf, _mm256_set1_pd(w.front)),
                _mm256_mul_pd(kb, _mm256_set1_pd(w.back)),
            );
            c = _mm256_add_pd(c, _mm256_mul_pd(trans, col));
            trans = _mm256_mul_pd(trans, _mm256_set1_pd(w.transmittance));
            // SAFETY: `acc[k]` is 32 writable bytes; unaligned store allowed.
            #[allow(unsafe_code)]
            unsafe {
                _mm256_storeu_pd(sc.acc[k].as_mut_ptr(), c)
            };
        }
    }

    /// `out[k] = self.integrate(segs[k][0], segs[k][1], segs[k][2])`, bit for bit: the staged
    /// batch ([`Analytic::staged`], [`stage2`]) on f64 segments, with `integrate`'s clamp of
    /// `C` to `α`. The per-piece operations are `eval`'s (stage 2 computes
    /// [`piece_weights`] piece by piece, in another order), so only the speed differs.
    /// Stage 1 counts knots from the previous segment's count ([`Hinted`]).
    #[inline(always)]
    fn batch_f64(&self, segs: &[[f64; 3]], out: &mut [Rgba], pc: &mut Pieces, sc: &mut Scratch) {
        // The scalar composition: these segments have about one piece each, where the
        // lanes' set-up cost more than they saved (`f64_batch`: 342.2 M → 350.9 M).
        self.staged::<ALPHA_VECTOR>(
            pc,
            &mut Hinted(0),
            false,
            segs.len(),
            #[inline(always)]
            |i| (segs[i][0], segs[i][1], segs[i][2]),
            #[inline(always)]
            |i, c| out[i] = clamp_colour(c),
            #[inline(always)]
            |pc, n| stage2(pc, sc, n),
        )
    }

    /// `analytic`'s staged batch: [`Analytic::batch_with`] with [`stage2`].
    #[inline(always)]
    fn batch(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        let mut sc = Scratch::boxed();
        self.batch_with::<ALPHA_VECTOR>(
            segs,
            out,
            #[inline(always)]
            |pc, n| stage2(pc, &mut sc, n),
        )
    }
}

/// Stage 2 of `analytic`'s batch on the first `n` pieces of `pc`: `tau` and the weights
/// `w`. The thin pieces (`τ <` [`SERIES_DEPTH`]) are packed into contiguous arrays for the
/// series; the others get the closed form ([`closed_form`]), packed apart too when at least
/// one piece in [`PACK_WHEN_THIN`] is thin, else in place over all pieces (the thin ones'
/// closed-form values then overwritten by the series), which saves the packing and the
/// scatter where nearly every piece is thick. Each piece gets the operations of
/// [`piece_weights`], only in another order, hence its bits.
///
/// Callgrind (`REPS=1 segment_speed analytic`, 2 × 2²⁰ segments): packing the closed form's
/// pieces too (before, only the f64 batch did) took `spiky` from 2.89 G to 2.63 G
/// instructions, `bluntfin` 2.16 G → 1.89 G, `steps` 1.71 G → 1.52 G, but `smooth` (few
/// thin pieces) 1.07 G → 1.18 G, which the in-place choice keeps (1.09 G); the series loop
/// to whole vectors another 1.1–1.3 % (`spiky` 2.56 G → 2.53 G). Padding the closed form's
/// loops likewise cost 3.5 % (2.62 G), so they stop at `n`.
#[inline(always)]
fn stage2(pc: &mut Pieces, sc: &mut Scratch, n: usize) {
    let n = n.min(PIECES);
    let (mut ns, mut nc) = (0, 0);
    for i in 0..n {
        let (p, q) = (pc.p[i], pc.q[i]);
        let tau = 0.5 * (p + q);
        pc.tau[i] = tau;
        let thin = tau < SERIES_DEPTH;
        debug_assert!(ns <= i && nc <= i);
        // SAFETY: `ns ≤ i` and `nc ≤ i` (each counts some of the pieces before `i`) and
        // `i < n ≤ PIECES`, every array's length. Checked, the two indices cost four
        // instructions a piece (LLVM does not see the bound).
        #[allow(unsafe_code)]
        unsafe {
            *sc.series.get_unchecked_mut(ns) = i as u32;
            *sc.sp.get_unchecked_mut(ns) = p;
            *sc.sq.get_unchecked_mut(ns) = q;
            *sc.st.get_unchecked_mut(ns) = tau;
            *sc.closed.get_unchecked_mut(nc) = i as u32;
            *sc.cp.get_unchecked_mut(nc) = p;
            *sc.cq.get_unchecked_mut(nc) = q;
            *sc.ct.get_unchecked_mut(nc) = tau;
        }
        ns += thin as usize;
        nc += !thin as usize;
    }
    if ns * PACK_WHEN_THIN >= n {
        closed_form(
            &sc.cp[..nc],
            &sc.cq[..nc],
            &sc.ct[..nc],
            &mut sc.cs,
            &mut sc.cw[..nc],
        );
        for (&i, &w) in sc.closed[..nc].iter().zip(&sc.cw[..nc]) {
            let i = i as usize;
            debug_assert!(i < n);
            // SAFETY: the packing loop above wrote `closed[k] = i` with `i < n ≤ PIECES`.
            #[allow(unsafe_code)]
            unsafe {
                *pc.w.get_unchecked_mut(i) = w
            };
        }
    } else {
        closed_form(
            &pc.p[..n],
            &pc.q[..n],
            &pc.tau[..n],
            &mut sc.cs,
            &mut pc.w[..n],
        );
    }
    // Whole vectors (`PIECES` is a multiple of 4), so no piece takes the scalar remainder
    // (2.5 times a vector lane's instructions): the lanes past `ns` hold stale inputs
    // (harmless: arithmetic only) and are never scattered. Iterators over the slices:
    // indexed, the bounds check made LLVM keep a scalar epilogue.
    let n4 = ns.next_multiple_of(4);
    series(sc, n4);
    let ws = sc.wf[..ns].iter().zip(&sc.wb[..ns]).zip(&sc.wt[..ns]);
    for (&i, ((&front, &back), &transmittance)) in sc.series[..ns].iter().zip(ws) {
        let w = PieceWeights {
            front,
            back,
            transmittance,
        };
        let i = i as usize;
        debug_assert!(i < n);
        // SAFETY: the packing loop above wrote `series[k] = i` with `i < n ≤ PIECES`.
        #[allow(unsafe_code)]
        unsafe {
            *pc.w.get_unchecked_mut(i) = w
        };
    }
}

/// [`series_weights`] of the packed thin pieces `0..n4` of `sc` (`n4` a multiple of 4)
/// into `sc.wf`, `sc.wb`, `sc.wt`: [`series_lanes`] where the CPU has AVX2 and FMA (its
/// constants memory operands: as compile-time constants, LLVM's vectorised loop broadcast
/// each of them into a register, 67 a vector), else the portable loop (vectorised by LLVM).
/// The same operations per piece either way, so the same bits.
#[inline(always)]
fn series(sc: &mut Scratch, n4: usize) {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2_fma() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above).
        #[allow(unsafe_code)]
        unsafe {
            series_lanes(
                &sc.lanes, n4, &sc.sp, &sc.sq, &sc.st, &mut sc.wf, &mut sc.wb, &mut sc.wt,
            )
        };
        return;
    }
    series_portable(sc, n4);
}

/// [`series`]' portable loop.
#[inline(always)]
fn series_portable(sc: &mut Scratch, n4: usize) {
    let ins = sc.sp[..n4].iter().zip(&sc.sq[..n4]).zip(&sc.st[..n4]);
    let outs = sc.wf[..n4]
        .iter_mut()
        .zip(&mut sc.wb[..n4])
        .zip(&mut sc.wt[..n4]);
    for (((f, b), t), ((&p, &q), &tau)) in outs.zip(ins) {
        let w = series_weights(p, q, tau);
        (*f, *b, *t) = (w.front, w.back, w.transmittance);
    }
}

/// [`stage2`] packs the closed form's pieces apart when at least one piece in this many is
/// thin (the callgrind counts above: 1 in 8 kept `smooth` at its in-place count).
const PACK_WHEN_THIN: usize = 8;

/// The closed-form weights `w[k]` of the pieces with depths `p[k]`, `q[k]`, `τ = tau[k]`
/// (none thin, or their values unused): each loop one elementwise step of
/// [`piece_weights`] (the set-up with `e^{−τ}` and the Chebyshev coordinates; the
/// Chebyshev sums; `Ψ` and the weights), then the rare pieces the tables do not cover
/// (constant slope, continued fractions, Dawson's Taylor branch, NaN) from a list, each by
/// the same function as the per-segment path.
// Indexed loops on purpose: several arrays per piece index, each loop one vector step.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn closed_form(p: &[f64], q: &[f64], tau: &[f64], cs: &mut Closed, w: &mut [PieceWeights]) {
    let n = w.len();
    let (p, q, tau) = (&p[..n], &q[..n], &tau[..n]);
    for k in 0..n {
        let (p, q, tau) = (p[k], q[k], tau[k]);
        let c = closed_setup(p, q, tau);
        let (rp, tp, okp) = cheb_coord(c.xp, c.neg);
        let (rq, tq, okq) = cheb_coord(c.xq, c.neg);
        cs.zeta[k] = exp_neg(tau);
        cs.gh[k] = c.gh;
        cs.m[k] = c.m;
        (cs.rp[k], cs.tp[k]) = (rp, tp);
        (cs.rq[k], cs.tq[k]) = (rq, tq);
        cs.fast[k] = c.fast & okp & okq;
    }
    for k in 0..n {
        cs.fp[k] = cheb_eval(cs.rp[k], cs.tp[k]);
        cs.fq[k] = cheb_eval(cs.rq[k], cs.tq[k]);
    }
    for k in 0..n {
        let psi = closed_psi(cs.gh[k], cs.m[k], cs.zeta[k], cs.fp[k], cs.fq[k]);
        w[k] = closed_weights(psi, cs.zeta[k]);
    }
    let mut no = 0;
    for k in 0..n {
        cs.other[no] = k as u32;
        no += !cs.fast[k] as usize;
    }
    for &k in &cs.other[..no] {
        let k = k as usize;
        let (p, q, tau, zeta) = (p[k], q[k], tau[k], cs.zeta[k]);
        w[k] = closed_weights(psi_closed(p, q, tau, zeta), zeta);
    }
}

/// [`Analytic::batch`] for [`crate::simd::dispatch`].
struct AnalyticKernel<'a>(&'a Analytic);

impl crate::simd::BatchKernel for AnalyticKernel<'_> {
    #[inline(always)]
    fn run(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        self.0.batch(segs, out)
    }
}

#[cfg(test)]
pub(crate) mod tests {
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

    /// The TFs of the batch bit tests beyond the registry test's: zero extinction (table
    /// arguments 0: the fallback list), many knots (binary search, blocks that end early),
    /// more knots than a block holds (the per-segment loop), and four built-ins.
    pub(crate) fn bit_test_tfs() -> Vec<TransferFunction> {
        let huge = TransferFunction::new(
            "huge",
            vec![(0.0, [0.1, 0.5, 0.9]), (1.0, [0.9, 0.5, 0.1])],
            (0..=PIECES + 5)
                .map(|i| (i as f64 / (PIECES + 5) as f64, (i % 7) as f64))
                .collect(),
            &TfSource::Code,
        )
        .unwrap();
        let mut tfs = vec![golden_like(), many_knots(), huge];
        for name in ["bluntfin", "opaque", "spiky", "smooth"] {
            tfs.push(crate::tf::builtin(name).unwrap());
        }
        tfs
    }

    /// Asserts that `batch` gives `single`'s bits per segment on `tf`, for segments with
    /// thin, deep, infinite, NaN and zero lengths and equal ends; and, where `tf`'s
    /// segments fit a block, that `base` (the kernel as compiled for the baseline target,
    /// what CPUs without AVX2 run) gives the same bits as `batch`.
    pub(crate) fn assert_batch_bits(
        tf: &TransferFunction,
        batch: impl Fn(&[Segment], &mut [[f32; 4]]),
        base: impl Fn(&[Segment], &mut [[f32; 4]]),
        single: impl Fn(&Segment) -> [f32; 4],
    ) {
        let (lo, hi) = tf.domain();
        let w = hi - lo;
        let mut segs: Vec<Segment> = (0..3001)
            .map(|i| {
                let u = (i as f64 * 0.618_033_988_75).fract();
                let v = (i as f64 * 0.414_213_562_37).fract();
                let l = 10f64.powf(-9.0 + 12.0 * (i as f64 * 0.302_775_637_73).fract());
                Segment {
                    sf: (lo - 0.1 * w + 1.2 * w * u) as f32,
                    sb: (lo - 0.1 * w + 1.2 * w * v) as f32,
                    l: l as f32,
                }
            })
            .collect();
        for (k, l) in [f32::NAN, -1.0, f32::INFINITY, 0.0, 1e-30, 1e30, 1e3]
            .into_iter()
            .enumerate()
        {
            segs[11 * k + 3].l = l;
            segs[11 * k + 5].sf = f32::NAN;
            segs[11 * k + 7].sb = segs[11 * k + 7].sf;
            segs[11 * k + 7].l = l;
        }
        // Ends on the knots (exactly where a knot is an f32: the ties of the split's
        // nearer-knot choices), both ways, to the next knot and just past one.
        let ks: Vec<f32> = tf.knots().iter().map(|&k| k as f32).collect();
        for (i, &k) in ks.iter().enumerate() {
            let next = ks.get(i + 1).copied().unwrap_or(k + 0.25 * w as f32);
            let d = 1e-3 * w as f32;
            for (sf, sb) in [
                (k, next),
                (next, k),
                (k, k + d),
                (k + d, k),
                (k - d, k),
                (k, k - d),
                (k - d, next + d),
                (next + d, k - d),
            ] {
                segs.push(Segment { sf, sb, l: 0.5 });
            }
        }
        let mut out = vec![[0f32; 4]; segs.len()];
        batch(&segs, &mut out);
        let mut want = vec![[0f32; 4]; segs.len()];
        if tf.knots().len() < PIECES {
            base(&segs, &mut want);
            assert_eq!(
                want.iter()
                    .flatten()
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>(),
                out.iter()
                    .flatten()
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>(),
                "{}: baseline kernel vs dispatched",
                tf.name
            );
        }
        for (s, o) in segs.iter().zip(&out) {
            let want = single(s);
            assert_eq!(
                o.map(f32::to_bits),
                want.map(f32::to_bits),
                "{} at {s:?}: {o:?} vs {want:?}",
                tf.name
            );
        }
    }

    /// The batch gives `integrate_f32`'s bits on [`bit_test_tfs`].
    #[test]
    fn batch_equals_per_segment_bits_on_more_tfs() {
        for tf in bit_test_tfs() {
            let m = Analytic::new(&tf);
            assert_batch_bits(
                &tf,
                |s, o| m.integrate_batch(s, o),
                |s, o| m.batch(s, o),
                |s| m.integrate_f32(s.sf, s.sb, s.l),
            );
        }
    }

    /// The batch with the scalar composition (what CPUs without AVX2 run; where they have
    /// it, the tests above run `compose_lanes`) gives `integrate_f32`'s bits too.
    #[test]
    fn batch_with_scalar_composition_equals_per_segment_bits() {
        // The staged batch needs a segment's pieces to fit a block.
        for tf in bit_test_tfs()
            .into_iter()
            .filter(|t| t.knots().len() < PIECES)
        {
            let m = Analytic::new(&tf);
            let scalar = |s: &[Segment], o: &mut [[f32; 4]]| {
                let mut sc = Scratch::boxed();
                m.batch_with_lanes::<ALPHA_VECTOR>(s, o, false, |pc, n| stage2(pc, &mut sc, n))
            };
            assert_batch_bits(
                &tf,
                scalar,
                |s, o| m.batch(s, o),
                |s| m.integrate_f32(s.sf, s.sb, s.l),
            );
        }
    }

    /// `integrate_batch_f64` gives `integrate`'s bits (sign of zero included) on the
    /// bit-test TFs, for f64 segments with thin, deep, infinite, NaN, zero and negative
    /// lengths, equal ends, scalars outside the knots and NaN scalars, in batches of every
    /// length up to two blocks (so blocks that end early, and the scratch reused).
    #[test]
    fn batch_f64_equals_integrate_bits() {
        for tf in bit_test_tfs() {
            let m = Analytic::new(&tf);
            let (lo, hi) = tf.domain();
            let w = hi - lo;
            let mut segs: Vec<[f64; 3]> = (0..700)
                .map(|i| {
                    let u = (i as f64 * 0.618_033_988_75).fract();
                    let v = (i as f64 * 0.414_213_562_37).fract();
                    let l = 10f64.powf(-12.0 + 15.0 * (i as f64 * 0.302_775_637_73).fract());
                    [lo - 0.1 * w + 1.2 * w * u, lo - 0.1 * w + 1.2 * w * v, l]
                })
                .collect();
            for (k, l) in [f64::NAN, -1.0, f64::INFINITY, 0.0, 1e-300, 1e300, f64::MAX]
                .into_iter()
                .enumerate()
            {
                segs[11 * k + 3][2] = l;
                segs[11 * k + 5][0] = f64::NAN;
                segs[11 * k + 7][1] = segs[11 * k + 7][0];
                segs[11 * k + 7][2] = l;
            }
            for &k in tf.knots() {
                segs.push([k, k, 0.5]);
                segs.push([k, hi, 0.5]);
                segs.push([lo, k, 0.5]);
            }
            let want: Vec<_> = segs
                .iter()
                .map(|s| m.integrate(s[0], s[1], s[2]).to_array().map(f64::to_bits))
                .collect();
            let mut start = 0;
            for len in (0..=2 * BLOCK + 1).cycle() {
                if start >= segs.len() {
                    break;
                }
                let end = (start + len).min(segs.len());
                let mut out = vec![Rgba::ZERO; end - start];
                m.integrate_batch_f64(&segs[start..end], &mut out);
                for (k, o) in out.iter().enumerate() {
                    assert_eq!(
                        o.to_array().map(f64::to_bits),
                        want[start + k],
                        "{} at {:?}",
                        tf.name,
                        segs[start + k]
                    );
                }
                start = end;
            }
        }
    }

    /// The counts by bucket are the partition points, at the knots, one ulp either side,
    /// between and outside them and at random scalars, on every TF whose knots fit the
    /// buckets (the hard built-ins among them), and NaN counts 0 as the scan did.
    #[test]
    fn bucket_counts_are_partition_points() {
        let mut tfs = bit_test_tfs();
        for name in ["steps", "smooth", "opaque"] {
            tfs.push(crate::tf::builtin(name).unwrap());
        }
        let mut bucketed = 0;
        for tf in tfs {
            let m = Analytic::new(&tf);
            let Some(b) = &m.buckets else { continue };
            bucketed += 1;
            let k = &m.knots;
            let mut xs: Vec<f64> = Vec::new();
            for &x in k {
                xs.extend([x, x.next_up(), x.next_down()]);
            }
            for w in k.windows(2) {
                xs.push(0.5 * (w[0] + w[1]));
            }
            let (lo, hi) = (k[0], k[k.len() - 1]);
            let mut r = 1u64;
            for _ in 0..20000 {
                r = r.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                let u = (r >> 11) as f64 / (1u64 << 53) as f64;
                xs.push(lo - 0.1 + (hi - lo + 0.2) * u);
            }
            xs.extend([-1e300, 1e300, f64::MAX, f64::MIN, lo - 1.0, hi + 1.0]);
            for &x in &xs {
                let le = k.partition_point(|&y| y <= x);
                let lt = k.partition_point(|&y| y < x);
                assert_eq!(Analytic::bucket_count::<true>(b, x), le, "le {x}");
                assert_eq!(Analytic::bucket_count::<false>(b, x), lt, "lt {x}");
            }
            assert_eq!(Analytic::bucket_count::<true>(b, f64::NAN), 0);
        }
        // golden_like, bluntfin, opaque, spiky, smooth, steps at least.
        assert!(bucketed >= 6, "{bucketed} TFs bucketed");
        assert!(
            Analytic::new(&crate::tf::builtin("spiky").unwrap())
                .buckets
                .is_some()
        );
    }

    /// `count_from` from any hint is `count_le` / `count_lt`, at the knots themselves, between
    /// them and outside, on TFs of few and many knots.
    #[test]
    fn count_from_any_hint_is_the_count() {
        for tf in [golden_like(), many_knots()] {
            let m = Analytic::new(&tf);
            let n = m.knots.len();
            let mut xs: Vec<f64> = m.knots.clone();
            for w in m.knots.windows(2) {
                xs.push(0.5 * (w[0] + w[1]));
            }
            xs.extend([
                -1.0,
                2.0,
                m.knots[0] - 1e-17,
                m.knots[n - 1] + 1e-12,
                f64::MAX,
            ]);
            for &x in &xs {
                for hint in 0..=n + 2 {
                    assert_eq!(
                        m.count_from::<true>(x, hint),
                        m.count_le(x),
                        "le {x} {hint}"
                    );
                    assert_eq!(
                        m.count_from::<false>(x, hint),
                        m.count_lt(x),
                        "lt {x} {hint}"
                    );
                }
            }
        }
    }

    /// The f64 batch on chains of segments as a ray gives them (each segment's front scalar
    /// the previous one's back, so the knot-count hint carries over): ends exactly at knots,
    /// turning at a knot, zero-length and constant segments, a jump (a re-entry elsewhere),
    /// non-finite scalars in the chain; `integrate`'s bits, in every batch length.
    #[test]
    fn batch_f64_chains_equal_integrate_bits() {
        for tf in bit_test_tfs() {
            let m = Analytic::new(&tf);
            let k = tf.knots().to_vec();
            let (lo, hi) = tf.domain();
            // Scalars along a ray: through every knot up and down, on and between knots.
            let mut sc = vec![lo - 0.5];
            for w in k.windows(2) {
                sc.extend([w[0], 0.5 * (w[0] + w[1])]);
            }
            sc.extend([hi, hi, hi + 0.5]);
            for w in k.windows(2).rev() {
                sc.extend([w[1], w[0] + 0.25 * (w[1] - w[0]), w[0]]);
            }
            sc.extend([k[k.len() / 2], lo, hi, f64::NAN, lo, k[0], k[0]]);
            let mut segs: Vec<[f64; 3]> = sc
                .windows(2)
                .enumerate()
                .map(|(i, w)| [w[0], w[1], [0.01, 0.3, 1e-9, 4.0][i % 4]])
                .collect();
            // Zero and negative lengths inside the chain.
            segs[3][2] = 0.0;
            segs[7][2] = -1.0;
            let want: Vec<_> = segs
                .iter()
                .map(|s| m.integrate(s[0], s[1], s[2]).to_array().map(f64::to_bits))
                .collect();
            for len in [1, 2, 7, 8, 16, 63, 64, 65, segs.len()] {
                for (c, chunk) in segs.chunks(len).enumerate() {
                    let mut out = vec![Rgba::ZERO; chunk.len()];
                    m.integrate_batch_f64(chunk, &mut out);
                    for (j, o) in out.iter().enumerate() {
                        let i = c * len + j;
                        assert_eq!(
                            o.to_array().map(f64::to_bits),
                            want[i],
                            "{} at {:?} (batch {len})",
                            tf.name,
                            segs[i]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn pieces_match_split_points_and_piece_values() {
        assert!(many_knots().knots().len() > LINEAR_SCAN_KNOTS);
        assert!(golden_like().knots().len() <= LINEAR_SCAN_KNOTS);
        for tf in [golden_like(), many_knots()] {
            check_pieces(&tf);
        }
    }

    /// `split_flat`'s pieces are `split`'s, bit for bit and in order, on every bit-test
    /// TF (knots up to 21: several interior chunks), segments both ways, one piece and
    /// many, on the knots (the ties of its nearer-knot choices) and off the TF's range,
    /// lengths from 1e-300 (interior `dt` that round to 0, which it keeps as empty pieces
    /// and `split` drops) to 1e300 (`split_extreme`), `Sf = Sb`, NaN and `l ≤ 0`; its kind
    /// is `split`'s, its restart marks 0 at the segment's first piece and all ones after.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn split_flat_pieces_are_split_pieces() {
        if !crate::simd::avx2_fma() {
            eprintln!("split_flat_pieces_are_split_pieces: SKIPPED, the CPU lacks AVX2/FMA");
            return;
        }
        type Piece = (u32, u64, u64, u64, u64);
        // Segments, pieces, and empty pieces kept.
        let mut checked = (0usize, 0usize, 0usize);
        for tf in bit_test_tfs() {
            let m = Analytic::new(&tf);
            if m.knots.len() + 1 + FLAT_PAD > PIECES {
                continue;
            }
            let (lo, hi) = tf.domain();
            let w = hi - lo;
            let mut rnd = crate::streams::uniform01(7);
            let mut ends: Vec<f64> = (0..40).map(|_| lo - 0.1 * w + 1.2 * w * rnd()).collect();
            ends.extend(tf.knots());
            ends.extend(tf.knots().iter().map(|k| k + 1e-9 * w));
            let mut sc = Pieces::boxed();
            for &sf in &ends {
                for &sb in ends.iter().chain([&sf, &f64::NAN]) {
                    for l in [0.5, 1e-300, 5e-324, 1e300, 0.0, -1.0, f64::NAN] {
                        let mut want: Vec<Piece> = Vec::new();
                        let bits = |c: usize, d0: f64, d1: f64, p: f64, q: f64| -> Piece {
                            (
                                c as u32,
                                d0.to_bits(),
                                d1.to_bits(),
                                p.to_bits(),
                                q.to_bits(),
                            )
                        };
                        let kind = m.split(sf, sb, l, &mut Scan, |c, d0, d1, p, q| {
                            want.push(bits(c, d0, d1, p, q))
                        });
                        // From a piece index inside the block, as the batch writes.
                        let n0 = 3;
                        sc.keep[n0] = 7;
                        // SAFETY: the CPU has AVX2 and FMA (checked above).
                        #[allow(unsafe_code)]
                        let (k, n1) = unsafe { m.split_flat(sf, sb, l, &mut sc, n0) };
                        let at = format!("{}: sf={sf} sb={sb} l={l}", tf.name);
                        assert_eq!(k, kind, "kind, {at}");
                        // `split`'s pieces in order; between them only empty pieces
                        // (`p = q = +0`, an end at `d = +0`: interior pieces whose `dt`
                        // rounded to 0).
                        let mut next = want.iter().peekable();
                        for i in n0..n1 {
                            let got =
                                bits(sc.cell[i] as usize, sc.d0[i], sc.d1[i], sc.p[i], sc.q[i]);
                            if next.peek() == Some(&&got) {
                                next.next();
                            } else {
                                let (_, d0, d1, p, q) = got;
                                assert!(
                                    p == 0 && q == 0 && (d0 == 0 || d1 == 0),
                                    "piece {i}: {got:?}, {at}"
                                );
                                checked.2 += 1;
                            }
                        }
                        assert!(next.next().is_none(), "pieces missing, {at}");
                        if n1 > n0 {
                            assert_eq!(sc.keep[n0], 0, "{at}");
                            assert!(sc.keep[n0 + 1..n1].iter().all(|&k| k == u64::MAX), "{at}");
                        }
                        checked.0 += 1;
                        checked.1 += want.len();
                    }
                }
            }
        }
        assert!(
            checked.0 > 10_000 && checked.1 > 20_000 && checked.2 > 0,
            "{checked:?}"
        );
    }

    fn check_pieces(tf: &TransferFunction) {
        let tf = tf.clone();
        let m = Analytic::new(&tf);
        let mut pts = Vec::new();
        let mut rnd = crate::streams::uniform01(1);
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
            m.for_each_piece(sf, sb, |i, s0, s1| {
                let cell = &m.cells[i];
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
