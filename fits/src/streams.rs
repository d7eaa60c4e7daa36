//! Reproducible segment streams for benchmarks and speed examples: the same 1M segments
//! every run, on every machine, so throughput figures compare.
//!
//! - [`stratified`]: segment `k` lies in stratum `k` of a 64×64×256 grid over `(Sf, Sb, l)`,
//!   jittered: independent samples, cache-hostile for big tables.
//! - [`coherent`]: a random walk in `(Sf, Sb, l)` with small steps, like the fragments of a
//!   scanline in a render.

use crate::segment::Segment;

/// Segments per stream of the speed figures (issue 2: "1M segments").
pub const STREAM_LEN: usize = 1 << 20;

/// Tiny deterministic generator (no dependency, reproducible streams).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
}

/// A reproducible stream of uniform f64 in `[0, 1)` (53 random bits per value) from
/// `seed`: the same generator as the segment streams, for tests and examples.
pub fn uniform01(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `n` stratified segments over scalars `[lo, hi]` and lengths `[0, l_max]`.
pub fn stratified(n: usize, lo: f32, hi: f32, l_max: f32) -> Vec<Segment> {
    let mut r = Lcg(7);
    let span = hi - lo;
    (0..n)
        .map(|k| {
            let (a, b, c) = (k % 64, (k / 64) % 64, (k / 4096) % 256);
            Segment {
                sf: lo + span * (a as f32 + r.next()) / 64.0,
                sb: lo + span * (b as f32 + r.next()) / 64.0,
                l: l_max * (c as f32 + r.next()) / 256.0,
            }
        })
        .collect()
}

/// The peer stream of issue 10: one jittered sample in each cell of an `m × m × m` grid over
/// scalars `[lo, hi]`² and lengths `[0, l_max]` (`m = 46`: the 97,336 segments that VTK's
/// integrators were timed on), in a random (reproducible) order, so that consecutive
/// segments are unrelated, as in the comparison's shuffled CSV.
pub fn peer(m: usize, lo: f32, hi: f32, l_max: f32) -> Vec<Segment> {
    let mut r = Lcg(13);
    let span = hi - lo;
    let mf = m as f32;
    let mut v: Vec<Segment> = (0..m * m * m)
        .map(|k| {
            let (a, b, c) = (k % m, (k / m) % m, k / (m * m));
            Segment {
                sf: lo + span * (a as f32 + r.next()) / mf,
                sb: lo + span * (b as f32 + r.next()) / mf,
                l: l_max * (c as f32 + r.next()) / mf,
            }
        })
        .collect();
    // Fisher–Yates with the same generator.
    for i in (1..v.len()).rev() {
        let j = ((r.next() as f64 * (i + 1) as f64) as usize).min(i);
        v.swap(i, j);
    }
    v
}

/// `n` segments of a random walk (steps of ±0.5 % of each range) over scalars `[lo, hi]`
/// and lengths `[0, l_max]`.
pub fn coherent(n: usize, lo: f32, hi: f32, l_max: f32) -> Vec<Segment> {
    let mut r = Lcg(11);
    let span = hi - lo;
    let (mut sf, mut sb, mut l) = (0.5f32, 0.5f32, 0.5f32);
    (0..n)
        .map(|_| {
            sf = (sf + (r.next() - 0.5) * 0.01).clamp(0.0, 1.0);
            sb = (sb + (r.next() - 0.5) * 0.01).clamp(0.0, 1.0);
            l = (l + (r.next() - 0.5) * 0.01).clamp(0.0, 1.0);
            Segment {
                sf: lo + span * sf,
                sb: lo + span * sb,
                l: l_max * l,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_stay_in_range() {
        for s in stratified(10_000, 0.2, 5.0, 2.0)
            .iter()
            .chain(&coherent(10_000, 0.2, 5.0, 2.0))
        {
            assert!((0.2..=5.0).contains(&s.sf) && (0.2..=5.0).contains(&s.sb));
            assert!((0.0..=2.0).contains(&s.l));
        }
    }
}
