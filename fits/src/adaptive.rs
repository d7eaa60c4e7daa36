//! `adaptive`: per segment, the cheapest path whose error is bounded — skip what a scene does
//! not need.
//!
//! With `lo, hi` the segment's scalar range and `τmax = l · max ρ over [lo, hi]`, bounded
//! from above in O(1) by a range-maximum table over a 1024-cell scalar grid (ρ is piecewise
//! linear, so each cell's maximum is known exactly from the knot intervals it touches):
//!
//! 1. `τmax = 0` — no extinction anywhere on the segment: the exact result is (0, 0, 0, 0).
//! 2. `τmax ≤ ε` ([`THIN_TAU`]) — optically thin: `stein`. Both the exact integral and
//!    `stein` have every premultiplied component in `[0, 1 − e^{−τmax}] ⊂ [0, τmax]`, so
//!    their difference is at most `τmax ≤ ε`: a proven bound, not a measured one.
//! 3. otherwise — `partial` (Moreland & Angel): exact α, colour within its Ψ table's error
//!    (≈1e-6, measured in `tests/segment_partial.rs`); the knot split is its own.
//!
//! So the error of `adaptive` is at most `max(ε, partial's)`, and it is faster than `partial`
//! wherever segments are thin or invisible. The batch path classifies a block of segments,
//! gathers each path's segments, runs that path's own (vectorised) batch kernel on them and
//! scatters the results back: no allocation, no per-segment dispatch inside a kernel.
//! [`Adaptive::path_counts`] tells how many segments took each path.

use std::sync::atomic::{AtomicU64, Ordering};

use crate::partial::Partial;
use crate::segment::{Rgba, Segment, SegmentMethod};
use crate::stein::Stein;
use crate::tables::{TableError, TableSpec};
use crate::tf::TransferFunction;

/// The optical depth below which a segment is integrated by `stein`: the bound on the
/// absolute error of that path (see the module documentation).
pub const THIN_TAU: f64 = 1e-4;

/// Segments classified and gathered at a time by the batch path.
const BLOCK: usize = 1024;

/// The paths, in the order of [`Adaptive::path_counts`].
pub const PATHS: [&str; 3] = ["zero extinction", "thin (stein)", "partial"];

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
    /// Grid origin and cells per scalar unit.
    grid: (f64, f64),
    stein: Stein,
    partial: Partial,
    counts: [AtomicU64; 3],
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
        let cells: Vec<f64> = (0..GRID)
            .map(|i| {
                if scale == 0.0 {
                    return exact_max(lo, hi);
                }
                let a = lo + i as f64 / scale;
                let b = lo + (i + 1) as f64 / scale;
                // Cells at the ends also stand for everything beyond the knots.
                let a = if i == 0 { f64::NEG_INFINITY } else { a };
                let b = if i + 1 == GRID { f64::INFINITY } else { b };
                exact_max(a, b)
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
            grid: (lo, scale),
            stein: Stein::new(tf),
            partial: Partial::new(tf, spec)?,
            counts: Default::default(),
        })
    }

    /// An upper bound of the extinction over `[lo, hi]` (finite `lo ≤ hi`): the maximum
    /// over the grid cells the range touches, from the sparse table.
    #[inline]
    fn rho_bound(&self, lo: f64, hi: f64) -> f64 {
        let cell = |s: f64| {
            let x = (s - self.grid.0) * self.grid.1;
            // Saturating casts: below the grid → 0, beyond it → the last cell.
            (x.max(0.0) as usize).min(GRID - 1)
        };
        let (a, b) = (cell(lo), cell(hi));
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

    /// The path of a segment: 0 zero, 1 thin, 2 partial (NaN or infinite inputs go to
    /// `partial`, which answers them as the other methods do).
    #[inline]
    fn path(&self, sf: f64, sb: f64, l: f64) -> usize {
        let (lo, hi) = if sf <= sb { (sf, sb) } else { (sb, sf) };
        if !(lo.is_finite() && hi.is_finite() && l.is_finite() && l >= 0.0) {
            return 2;
        }
        // An upper bound of the optical depth: a segment it calls empty or thin is so (a
        // thin one it misses only goes to `partial`, which is accurate too).
        let bound = self.rho_bound(lo, hi);
        debug_assert!(
            bound >= self.rho_max(lo, hi),
            "grid bound below the maximum"
        );
        let tau = l * bound;
        if tau == 0.0 {
            0
        } else if tau <= THIN_TAU {
            1
        } else {
            2
        }
    }

    /// Segments that took each path of [`PATHS`] since the method was built (all threads).
    pub fn path_counts(&self) -> [u64; 3] {
        [0, 1, 2].map(|i| self.counts[i].load(Ordering::Relaxed))
    }

    /// Table memory (partial's Ψ table and stein's 1D table).
    pub fn memory_bytes(&self) -> usize {
        self.stein.memory_bytes() + self.partial.memory_bytes()
    }
}

impl SegmentMethod for Adaptive {
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        match self.path(sf, sb, l) {
            0 => Rgba::from_f32([0.0; 4]),
            1 => self.stein.integrate(sf, sb, l),
            _ => self.partial.integrate(sf, sb, l),
        }
    }

    fn integrate_f32(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        match self.path(sf as f64, sb as f64, l as f64) {
            0 => [0.0; 4],
            1 => self.stein.integrate_f32(sf, sb, l),
            _ => self.partial.integrate_f32(sf, sb, l),
        }
    }

    fn integrate_batch(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        assert_eq!(segs.len(), out.len(), "one output per segment");
        let zero = Segment {
            sf: 0.0,
            sb: 0.0,
            l: 0.0,
        };
        let mut gathered = [[zero; BLOCK]; 2];
        let mut index = [[0u16; BLOCK]; 2];
        let mut results = [[0f32; 4]; BLOCK];
        let mut counts = [0u64; 3];
        for (sb, ob) in segs.chunks(BLOCK).zip(out.chunks_mut(BLOCK)) {
            let mut n = [0usize; 2];
            for (i, s) in sb.iter().enumerate() {
                match self.path(s.sf as f64, s.sb as f64, s.l as f64) {
                    0 => {
                        ob[i] = [0.0; 4];
                        counts[0] += 1;
                    }
                    p => {
                        let k = p - 1;
                        gathered[k][n[k]] = *s;
                        index[k][n[k]] = i as u16;
                        n[k] += 1;
                    }
                }
            }
            for k in 0..2 {
                if n[k] == 0 {
                    continue;
                }
                counts[k + 1] += n[k] as u64;
                let (g, r) = (&gathered[k][..n[k]], &mut results[..n[k]]);
                if k == 0 {
                    self.stein.integrate_batch(g, r);
                } else {
                    self.partial.integrate_batch(g, r);
                }
                for (j, &i) in index[k][..n[k]].iter().enumerate() {
                    ob[i as usize] = r[j];
                }
            }
        }
        for (c, v) in self.counts.iter().zip(counts) {
            c.fetch_add(v, Ordering::Relaxed);
        }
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
        assert_eq!(a.path(gap + 4e-3, gap + 6e-3, 1.0), 0);
        assert_eq!(a.path(0.5, 0.6, 0.0), 0, "zero length");
        assert_eq!(a.path(0.1, 0.9, 1e-9), 1);
        assert_eq!(a.path(0.1, 0.9, 1.0), 2);
        assert_eq!(a.path(f64::NAN, 0.9, 1.0), 2);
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
