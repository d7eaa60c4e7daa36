//! `adaptive`: per tetrahedron (or, called on lone segments, per segment) the cheapest path
//! whose error is bounded — skip what a scene does not need.
//!
//! A renderer asks [`Adaptive::primitive_tag`] once per tetrahedron, with the range
//! `[lo, hi]` of its vertex scalars and an upper bound `l_max` of the length of any segment
//! through it; every fragment of the tetrahedron then takes that path
//! ([`SegmentMethod::integrate_tagged`]). With `τmax = l_max · max ρ over [lo, hi]`, bounded
//! from above in O(1) by a range-maximum table over a 1024-cell scalar grid (ρ is piecewise
//! linear, so each cell's maximum is known exactly from the knot intervals it touches):
//!
//! 1. `τmax = 0` — no extinction anywhere on the range: the exact result is (0, 0, 0, 0)
//!    (the renderer culls such tetrahedra before they are drawn).
//! 2. `τmax ≤ ε` ([`THIN_TAU`]) — optically thin: `stein`. Both the exact integral and
//!    `stein` have every premultiplied component in `[0, 1 − e^{−τmax}] ⊂ [0, τmax]`, so
//!    their difference is at most `τmax ≤ ε`: a proven bound, not a measured one.
//! 3. no knot of either TF function strictly inside `(lo, hi)` — the TF is linear over the
//!    range, so every segment is one piece of one linear cell (the tag carries the cell's
//!    index): no split, no composition of pieces. The piece's weights come from `partial`'s
//!    Ψ table (exact α, colour within the table's ≈1e-6); the closed form of `analytic`
//!    would be exact but costs more than the whole rest of the path (erfcx/Dawson: its
//!    stage 2 takes ≈15 ns more per piece than the lookup, `segment_speed analytic partial`),
//!    so the path keeps the fallback's error bound and drops its split.
//! 4. otherwise — `partial` (Moreland & Angel) itself, split at the knots: its error is that
//!    of its TF-independent table (≈1e-6, measured in `tests/segment_partial.rs`), which is
//!    why it and not a TF table (whose error depends on the TF and cannot be bounded
//!    ahead) is the fallback.
//!
//! So the error of `adaptive` is at most `max(ε, partial's)`, and it is faster than `partial`
//! wherever cells are thin, invisible or inside one knot interval. Every path is exact or
//! bounded for *any* segment, so a fragment that strays a rounding error outside its
//! tetrahedron's range keeps the bound (up to that rounding). The batch path gathers each
//! path's segments of a block, runs that path's own (vectorised) batch kernel on them and
//! scatters the results back: no allocation, no per-segment dispatch inside a kernel.
//! [`Adaptive::path_counts`] tells how many segments took each path; called on lone segments
//! ([`SegmentMethod::integrate_batch`], the segment sweeps), each segment is its own
//! primitive (`lo, hi = Sf, Sb`, `l_max = l`).

use std::sync::atomic::{AtomicU64, Ordering};

use crate::analytic::Analytic;
use crate::partial::{Partial, alpha_and_transmittance_f32, finish_weights};
use crate::segment::{Rgba, Segment, SegmentMethod};
use crate::special::PieceWeights;
use crate::stein::Stein;
use crate::tables::{TableError, TableSpec};
use crate::tf::TransferFunction;

/// The optical depth below which a segment is integrated by `stein`: the bound on the
/// absolute error of that path (see the module documentation).
pub const THIN_TAU: f64 = 1e-4;

/// Segments classified and gathered at a time by the batch path.
const BLOCK: usize = 1024;

/// The paths, in the order of [`Adaptive::path_counts`] and of the tags
/// ([`Adaptive::primitive_tag`]).
pub const PATHS: [&str; 4] = [
    "zero extinction",
    "thin (stein)",
    "linear (analytic, one piece)",
    "table (partial)",
];

/// Path of a tag (its low two bits; an index into [`PATHS`]). A [`LINEAR`] tag carries the
/// index of its linear cell in the bits above ([`CELL_SHIFT`]).
const ZERO: u32 = 0;
const THIN: u32 = 1;
const LINEAR: u32 = 2;
const TABLE: u32 = 3;
const PATH_MASK: u32 = 3;
const CELL_SHIFT: u32 = 2;

/// A grid cell's knot count where the cell holds a knot (the count is then not one number).
const HAS_KNOT: u32 = u32::MAX;

/// The adaptive method.
#[derive(Debug)]
pub struct Adaptive {
    /// Sorted, distinct knot positions of both TF functions.
    knots: Vec<f64>,
    /// `interval_max[i]`: largest ρ on interval `i` (0: below the first knot, `i`: between
    /// knots `i−1` and `i`, last: above the last knot).
    interval_max: Vec<f64>,
    /// Range-maximum table over a uniform grid of [`GRID`] scalar cells spanning the knots:
    /// `sparse[k][i]` = largest ρ over cells `i .. i + 2^k` (an upper bound of ρ there).
    sparse: Vec<Vec<f64>>,
    /// Per grid cell, the number of knots below it, or [`HAS_KNOT`] where a knot lies in
    /// the closed cell: two cells with the same count have no knot between them.
    knots_below: Vec<u32>,
    /// Grid origin and cells per scalar unit.
    grid: (f64, f64),
    stein: Stein,
    analytic: Analytic,
    partial: Partial,
    counts: [AtomicU64; 4],
}

/// Cells of the range-maximum grid: the classifier's cost is two cell indices and two
/// table reads, whatever the number of knots.
const GRID: usize = 1024;

impl Adaptive {
    /// Builds the paths for `tf` (`spec` sizes `partial`'s Ψ table).
    pub fn new(tf: &TransferFunction, spec: &TableSpec) -> Result<Self, TableError> {
        let knots: Vec<f64> = tf.knots().to_vec();
        let n = knots.len();
        let mut interval_max = vec![0.0; n + 1];
        // Outside the knots ρ is constant (clamped).
        interval_max[0] = tf
            .extinction_at(knots[0] - 1.0)
            .max(tf.extinction_at(knots[0]));
        interval_max[n] = tf.extinction_at(knots[n - 1]);
        for i in 1..n {
            let (a, b) = (knots[i - 1], knots[i]);
            // On (a, b) ρ is linear: its supremum is at an end, approached from inside (steps
            // at a knot take the inner side through `piece`).
            let p = tf.piece(a, b);
            interval_max[i] = p.rho[0].max(p.rho[1]).max(0.0);
        }
        // Upper bound of ρ per grid cell (over every knot interval the cell touches), then
        // the sparse table of range maxima.
        let (lo, hi) = (knots[0], knots[n - 1]);
        let scale = if hi > lo {
            GRID as f64 / (hi - lo)
        } else {
            0.0
        };
        let exact_max = |a: f64, b: f64| {
            let ia = knots.partition_point(|&k| k < a);
            let ib = knots.partition_point(|&k| k <= b);
            interval_max[ia..=ib.min(n)]
                .iter()
                .copied()
                .fold(0.0, f64::max)
        };
        // The closed scalar range of grid cell `i`; the cells at the ends also stand for
        // everything beyond the knots.
        let cell_range = |i: usize| {
            if scale == 0.0 {
                return (f64::NEG_INFINITY, f64::INFINITY);
            }
            let a = lo + i as f64 / scale;
            let b = lo + (i + 1) as f64 / scale;
            let a = if i == 0 { f64::NEG_INFINITY } else { a };
            let b = if i + 1 == GRID { f64::INFINITY } else { b };
            (a, b)
        };
        let cells: Vec<f64> = (0..GRID)
            .map(|i| {
                let (a, b) = cell_range(i);
                exact_max(a, b)
            })
            .collect();
        let knots_below: Vec<u32> = (0..GRID)
            .map(|i| {
                let (a, b) = cell_range(i);
                let below = knots.partition_point(|&k| k < a);
                let through = knots.partition_point(|&k| k <= b);
                if through > below {
                    HAS_KNOT
                } else {
                    below as u32
                }
            })
            .collect();
        let mut sparse = vec![cells];
        let mut w = 1;
        while 2 * w <= GRID {
            let prev = sparse.last().expect("level 0 exists");
            let next: Vec<f64> = (0..=GRID - 2 * w)
                .map(|i| prev[i].max(prev[i + w]))
                .collect();
            sparse.push(next);
            w *= 2;
        }
        Ok(Adaptive {
            knots,
            interval_max,
            sparse,
            knots_below,
            grid: (lo, scale),
            stein: Stein::new(tf),
            analytic: Analytic::new(tf),
            partial: Partial::new(tf, spec)?,
            counts: Default::default(),
        })
    }

    /// The grid cell of a finite scalar (saturating: below the grid → 0, beyond it → the
    /// last cell).
    #[inline]
    fn cell(&self, s: f64) -> usize {
        let x = (s - self.grid.0) * self.grid.1;
        (x.max(0.0) as usize).min(GRID - 1)
    }

    /// An upper bound of the extinction over `[lo, hi]` (finite `lo ≤ hi`): the maximum
    /// over the grid cells the range touches, from the sparse table.
    #[inline]
    fn rho_bound(&self, lo: f64, hi: f64) -> f64 {
        let (a, b) = (self.cell(lo), self.cell(hi));
        let k = (usize::BITS - 1 - (b - a + 1).leading_zeros()) as usize;
        let row = &self.sparse[k];
        row[a].max(row[b + 1 - (1 << k)])
    }

    /// Largest extinction over `[lo, hi]`, exactly (by the knot intervals; checks
    /// [`Self::rho_bound`] in debug builds and tests).
    fn rho_max(&self, lo: f64, hi: f64) -> f64 {
        // Interval of a point: the number of knots at or below it (a point on a knot belongs
        // to both neighbours: take both sides).
        let ia = self.knots.partition_point(|&k| k < lo);
        let ib = self.knots.partition_point(|&k| k <= hi);
        self.interval_max[ia..=ib.min(self.knots.len())]
            .iter()
            .copied()
            .fold(0.0, f64::max)
    }

    /// The linear cell holding all of `[lo, hi]` (finite `lo ≤ hi`) when no knot lies
    /// strictly inside `(lo, hi)`, as `analytic` numbers its cells (the knots `≤ lo`): O(1)
    /// from the grid's knot counts, by binary search only where an end's cell holds a knot.
    #[inline]
    fn knot_free_cell(&self, lo: f64, hi: f64) -> Option<u32> {
        let (a, b) = (
            self.knots_below[self.cell(lo)],
            self.knots_below[self.cell(hi)],
        );
        if a != HAS_KNOT && b != HAS_KNOT {
            return (a == b).then_some(a);
        }
        let le = self.analytic.count_le(lo);
        (le >= self.knots.partition_point(|&k| k < hi)).then_some(le as u32)
    }

    /// The path of a primitive (tag, index into [`PATHS`]) whose segments have scalars in
    /// `[lo, hi]` (either order) and length at most `l_max`. NaN or infinite inputs go to
    /// the table path, which answers them as the other methods do.
    #[inline]
    pub fn primitive_tag(&self, lo: f64, hi: f64, l_max: f64) -> u32 {
        let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        if !(lo.is_finite() && hi.is_finite() && l_max.is_finite() && l_max >= 0.0) {
            return TABLE;
        }
        // An upper bound of the optical depth: a segment it calls empty or thin is so (a
        // thin one it misses only goes to a more accurate path).
        let bound = self.rho_bound(lo, hi);
        debug_assert!(
            bound >= self.rho_max(lo, hi),
            "grid bound below the maximum"
        );
        let tau = l_max * bound;
        if tau == 0.0 {
            ZERO
        } else if tau <= THIN_TAU {
            THIN
        } else if let Some(cell) = self.knot_free_cell(lo, hi) {
            LINEAR | cell << CELL_SHIFT
        } else {
            TABLE
        }
    }

    /// Segments that took each path of [`PATHS`] since the method was built (all threads).
    pub fn path_counts(&self) -> [u64; 4] {
        [0, 1, 2, 3].map(|i| self.counts[i].load(Ordering::Relaxed))
    }

    /// Table memory (partial's Ψ table and stein's 1D table).
    pub fn memory_bytes(&self) -> usize {
        self.stein.memory_bytes() + self.partial.memory_bytes()
    }

    /// One segment by the path `tag`.
    #[inline]
    fn by_path(&self, tag: u32, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        match tag & PATH_MASK {
            ZERO => [0.0; 4],
            THIN => self.stein.integrate_f32(sf, sb, l),
            LINEAR => self.one_piece(tag >> CELL_SHIFT, sf, sb, l),
            _ => self.partial.integrate_f32(sf, sb, l),
        }
    }

    /// The [`LINEAR`] path: the segment as one piece of linear cell `cell`, `partial`'s
    /// f32-path weights (its opacity by [`alpha_and_transmittance_f32`]) and composition of
    /// one piece (its bits: the piece's `α` is its weights' sum, `Sb = Sf` needs no case of
    /// its own). The batch runs the same steps in loops
    /// (`OnePieceKernel`).
    #[inline(always)]
    fn one_piece(&self, cell: u32, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        let c = &self.analytic.cells()[cell as usize];
        let (sf, sb, l) = (sf as f64, sb as f64, l as f64);
        let (p, q) = (c.rho(sf) * l, c.rho(sb) * l);
        let (alpha, zeta) = alpha_and_transmittance_f32(0.5 * (p + q));
        let table = self.partial.table();
        let (r0, fx, fy) = table.coord(p, q);
        let w = finish_weights(table.fetch(r0, fx, fy), alpha, zeta);
        one_piece_rgba(&c.kappa(sf), &c.kappa(sb), w, alpha)
    }

    /// The batch of one block: gathers each path's segments (`tag(i)` for segment `i`),
    /// runs the path's batch kernel and scatters back; adds the counts.
    #[inline]
    fn block(
        &self,
        segs: &[Segment],
        tag: impl Fn(usize) -> u32,
        out: &mut [[f32; 4]],
        scratch: &mut BlockScratch,
        counts: &mut [u64; 4],
    ) {
        let mut n = [0usize; 3];
        for (i, s) in segs.iter().enumerate() {
            let t = tag(i);
            match t & PATH_MASK {
                ZERO => {
                    out[i] = [0.0; 4];
                    counts[0] += 1;
                }
                p => {
                    let k = p as usize - 1;
                    scratch.gathered[k][n[k]] = *s;
                    scratch.index[k][n[k]] = i as u16;
                    if p == LINEAR {
                        scratch.cells[n[k]] = t >> CELL_SHIFT;
                    }
                    n[k] += 1;
                }
            }
        }
        for k in 0..3 {
            if n[k] == 0 {
                continue;
            }
            counts[k + 1] += n[k] as u64;
            let (g, r) = (&scratch.gathered[k][..n[k]], &mut scratch.results[..n[k]]);
            match k {
                0 => self.stein.integrate_batch(g, r),
                1 => crate::simd::dispatch(
                    &OnePieceKernel {
                        a: self,
                        cells: &scratch.cells[..n[k]],
                    },
                    g,
                    r,
                ),
                _ => self.partial.integrate_batch(g, r),
            }
            for (j, &i) in scratch.index[k][..n[k]].iter().enumerate() {
                out[i as usize] = r[j];
            }
        }
    }

    /// Runs `blocks` over [`BLOCK`]-sized chunks with one scratch and adds the counts.
    fn batched(
        &self,
        segs: &[Segment],
        out: &mut [[f32; 4]],
        mut each: impl FnMut(usize, &[Segment], &mut [[f32; 4]], &mut BlockScratch, &mut [u64; 4]),
    ) {
        assert_eq!(segs.len(), out.len(), "one output per segment");
        // The per-thread scratch, taken out for the call (a nested call, if any, makes its
        // own): no allocation or zeroing per call; its contents are written before read.
        let mut scratch = SCRATCH
            .with(|s| s.borrow_mut().take())
            .unwrap_or_else(BlockScratch::boxed);
        let mut counts = [0u64; 4];
        for (b, (sb, ob)) in segs.chunks(BLOCK).zip(out.chunks_mut(BLOCK)).enumerate() {
            each(b * BLOCK, sb, ob, &mut scratch, &mut counts);
        }
        SCRATCH.with(|s| *s.borrow_mut() = Some(scratch));
        for (c, v) in self.counts.iter().zip(counts) {
            c.fetch_add(v, Ordering::Relaxed);
        }
    }
}

thread_local! {
    /// The batch path's scratch, one per thread, allocated on the thread's first call.
    static SCRATCH: std::cell::RefCell<Option<Box<BlockScratch>>> =
        const { std::cell::RefCell::new(None) };
}

/// Scratch of the batch path (about 44 KiB; zeroing it per call cost 36 instructions per
/// segment on the blunt fin, hence [`SCRATCH`]).
struct BlockScratch {
    gathered: [[Segment; BLOCK]; 3],
    index: [[u16; BLOCK]; 3],
    /// The cells of the gathered [`LINEAR`] segments.
    cells: [u32; BLOCK],
    results: [[f32; 4]; BLOCK],
}

/// The [`LINEAR`] path's batch, compiled for the best instruction set by
/// [`crate::simd::dispatch`].
struct OnePieceKernel<'a> {
    a: &'a Adaptive,
    cells: &'a [u32],
}

impl crate::simd::BatchKernel for OnePieceKernel<'_> {
    /// [`Adaptive::one_piece`] staged over chunks of [`ONE_PIECE_CHUNK`] segments, each
    /// step one loop: the cells' values (a gather), then `τ`, `α`, `ζ` and the Ψ texel
    /// coordinates (branch-free, vectorised four wide under AVX2, as `partial`'s stage 2),
    /// the texel reads (scalar), the weights and colours. The operations per segment are
    /// `one_piece`'s, in its order, hence its bits.
    #[inline(always)]
    fn run(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        const N: usize = ONE_PIECE_CHUNK;
        let cells = self.a.analytic.cells();
        let table = self.a.partial.table();
        let mut p = [0.0f64; N];
        let mut q = [0.0f64; N];
        let mut kf = [[0.0f64; 3]; N];
        let mut kb = [[0.0f64; 3]; N];
        let mut alpha = [0.0f64; N];
        let mut zeta = [0.0f64; N];
        let mut r0 = [0usize; N];
        let mut fx = [0.0f64; N];
        let mut fy = [0.0f64; N];
        for ((sg, og), cg) in segs
            .chunks(N)
            .zip(out.chunks_mut(N))
            .zip(self.cells.chunks(N))
        {
            let n = sg.len();
            for i in 0..n {
                let c = &cells[cg[i] as usize];
                let (sf, sb, l) = (sg[i].sf as f64, sg[i].sb as f64, sg[i].l as f64);
                (p[i], q[i]) = (c.rho(sf) * l, c.rho(sb) * l);
                (kf[i], kb[i]) = (c.kappa(sf), c.kappa(sb));
            }
            for i in 0..n {
                (alpha[i], zeta[i]) = alpha_and_transmittance_f32(0.5 * (p[i] + q[i]));
                (r0[i], fx[i], fy[i]) = table.coord(p[i], q[i]);
            }
            // The fetch overwrites `fx` with Ψ.
            for i in 0..n {
                fx[i] = table.fetch(r0[i], fx[i], fy[i]);
            }
            for i in 0..n {
                let w = finish_weights(fx[i], alpha[i], zeta[i]);
                og[i] = one_piece_rgba(&kf[i], &kb[i], w, alpha[i]);
            }
        }
    }
}

/// Segments per chunk of the staged one-piece batch (its scratch, about 21 KiB, stays on
/// the stack).
const ONE_PIECE_CHUNK: usize = 256;

/// The colour and opacity of one piece from its end colours, weights and `α`
/// ([`Adaptive::one_piece`]'s last step), rounded to f32.
#[inline(always)]
fn one_piece_rgba(kf: &[f64; 3], kb: &[f64; 3], w: PieceWeights, alpha: f64) -> [f32; 4] {
    [
        (kf[0] * w.front + kb[0] * w.back) as f32,
        (kf[1] * w.front + kb[1] * w.back) as f32,
        (kf[2] * w.front + kb[2] * w.back) as f32,
        alpha as f32,
    ]
}

impl BlockScratch {
    fn boxed() -> Box<Self> {
        let zero = Segment {
            sf: 0.0,
            sb: 0.0,
            l: 0.0,
        };
        Box::new(BlockScratch {
            gathered: [[zero; BLOCK]; 3],
            index: [[0; BLOCK]; 3],
            cells: [0; BLOCK],
            results: [[0.0; 4]; BLOCK],
        })
    }
}

impl SegmentMethod for Adaptive {
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        let t = self.primitive_tag(sf, sb, l);
        match t & PATH_MASK {
            ZERO => Rgba::ZERO,
            THIN => self.stein.integrate(sf, sb, l),
            // One piece: what `partial` computes for it in f64, without the split's search.
            _ => self.partial.integrate(sf, sb, l),
        }
    }

    fn integrate_f32(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        self.by_path(
            self.primitive_tag(sf as f64, sb as f64, l as f64),
            sf,
            sb,
            l,
        )
    }

    /// Each segment its own primitive.
    fn integrate_batch(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        self.batched(segs, out, |_, sb, ob, scratch, counts| {
            self.block(
                sb,
                |i| {
                    let s = &sb[i];
                    self.primitive_tag(s.sf as f64, s.sb as f64, s.l as f64)
                },
                ob,
                scratch,
                counts,
            )
        })
    }

    const TAGGED: bool = true;

    #[inline]
    fn primitive_tag(&self, lo: f64, hi: f64, l_max: f64) -> u32 {
        Adaptive::primitive_tag(self, lo, hi, l_max)
    }

    fn integrate_tagged(&self, segs: &[Segment], tags: &[u32], out: &mut [[f32; 4]]) {
        assert_eq!(tags.len(), segs.len(), "one tag per segment");
        self.batched(segs, out, |start, sb, ob, scratch, counts| {
            let t = &tags[start..start + sb.len()];
            self.block(sb, |i| t[i], ob, scratch, counts)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_follow_extinction_and_thickness() {
        let tf = crate::tf::builtin("steps").unwrap();
        let a = Adaptive::new(&tf, &TableSpec::default()).unwrap();
        // Find a zero-extinction gap of `steps` and check the path there.
        // A zero-extinction gap at least 0.01 wide (ρ is piecewise linear: zero at 11
        // points 1e-3 apart with no knot between means zero on the whole stretch).
        let gap = (0..1000)
            .map(|i| i as f64 / 1000.0)
            .find(|&s| {
                (0..=10).all(|k| tf.extinction_at(s + k as f64 * 1e-3) == 0.0)
                    && !tf.knots().iter().any(|&k| k > s && k < s + 0.01)
            })
            .expect("steps has zero-extinction gaps");
        assert_eq!(a.primitive_tag(gap + 4e-3, gap + 6e-3, 1.0), ZERO);
        assert_eq!(a.primitive_tag(0.5, 0.6, 0.0), ZERO, "zero length");
        assert_eq!(a.primitive_tag(0.1, 0.9, 1e-9), THIN);
        assert_eq!(a.primitive_tag(0.1, 0.9, 1.0), TABLE);
        assert_eq!(a.primitive_tag(f64::NAN, 0.9, 1.0), TABLE);
        // Inside one knot interval with extinction: the closed form.
        let k = tf.knots();
        let (i, _) = k
            .windows(2)
            .enumerate()
            .find(|(_, w)| tf.extinction_at(0.5 * (w[0] + w[1])) > 0.1)
            .expect("steps has extinction between knots");
        let (k0, k1) = (k[i], k[i + 1]);
        let linear = LINEAR | ((i + 1) as u32) << CELL_SHIFT;
        assert_eq!(
            a.primitive_tag(k0, k1, 1.0),
            linear,
            "a whole interval, ends on knots"
        );
        assert_eq!(
            a.primitive_tag(0.75 * k0 + 0.25 * k1, 0.25 * k0 + 0.75 * k1, 1.0),
            linear
        );
        if let Some(&k2) = k.get(i + 2) {
            assert_eq!(a.primitive_tag(k0, k2, 1.0), TABLE, "knot {k1} inside");
        }
        // The O(1) knot test agrees with a count of the knots inside, on ranges inside,
        // across and beyond the knots, with ends on knots too.
        let (lo, hi) = tf.domain();
        for i in 0..4000 {
            let u = |m: u64| ((i as u64 * m) % 1009) as f64 / 1008.0;
            let mut x = lo - 0.2 * (hi - lo) + 1.4 * (hi - lo) * u(37);
            if i % 5 == 0 {
                x = k[i % k.len()];
            }
            let y = x + (hi - lo) * 0.05 * u(53) * u(17);
            let inside = k.iter().filter(|&&q| q > x && q < y).count();
            let cell = a.knot_free_cell(x, y);
            assert_eq!(cell.is_some(), inside == 0, "[{x}, {y}]");
            if let Some(c) = cell {
                assert_eq!(c as usize, k.partition_point(|&q| q <= x), "[{x}, {y}]");
            }
        }
        // The batch agrees with the per-segment path and counts every segment.
        let segs: Vec<Segment> = (0..1000)
            .map(|i| Segment {
                sf: (i % 37) as f32 / 37.0,
                sb: (i % 53) as f32 / 53.0,
                l: if i % 3 == 0 {
                    1e-7
                } else {
                    (i % 7) as f32 / 7.0
                },
            })
            .collect();
        let mut out = vec![[0f32; 4]; segs.len()];
        a.integrate_batch(&segs, &mut out);
        for (s, o) in segs.iter().zip(&out) {
            assert_eq!(*o, a.integrate_f32(s.sf, s.sb, s.l));
        }
        assert_eq!(a.path_counts().iter().sum::<u64>(), 1000);
        assert!(
            a.path_counts().iter().all(|&c| c > 0),
            "{:?}",
            a.path_counts()
        );
        // Tagged: each segment by the path given, whatever its own would be.
        let tags: Vec<u32> = segs
            .iter()
            .enumerate()
            .map(|(i, s)| match i % 4 {
                2 => {
                    let lo = s.sf.min(s.sb) as f64;
                    LINEAR | (a.analytic.count_le(lo) as u32) << CELL_SHIFT
                }
                p => p as u32,
            })
            .collect();
        a.integrate_tagged(&segs, &tags, &mut out);
        for ((s, o), &t) in segs.iter().zip(&out).zip(&tags) {
            assert_eq!(*o, a.by_path(t, s.sf, s.sb, s.l));
        }
        // The grid bound is never below the exact maximum (on every built-in TF, ranges
        // inside, across and beyond the knots).
        for name in crate::tf::builtin_names() {
            let tf = crate::tf::builtin(name).unwrap();
            let a = Adaptive::new(&tf, &TableSpec::default()).unwrap();
            let (lo, hi) = tf.domain();
            for i in 0..2000 {
                let u = |k: u64| ((i as u64 * k) % 1009) as f64 / 1008.0;
                let x = lo - 0.2 * (hi - lo) + 1.4 * (hi - lo) * u(37);
                let y = x + (hi - lo) * 0.3 * u(53) * u(17);
                assert!(a.rho_bound(x, y) >= a.rho_max(x, y), "{name}: [{x}, {y}]");
            }
        }
    }
}
