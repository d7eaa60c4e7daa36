//! Segment-method throughput, single core, f32 tables (issue 2's speed targets).
//!
//! `cargo bench -p fits --bench segments -- <method>`. Two streams of 1M segments on the
//! built-in `smooth` TF with `l_max = 1`: `stratified` (independent stratified samples of
//! `(Sf, Sb, l)`, cache-hostile for big tables) and `coherent` (a render-like stream: the
//! scalars of neighbouring fragments differ little, as along a scanline).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use fits::{METHODS, Method, Segment, SegmentMethod, TableSpec, tf};

const N: usize = 1 << 20;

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

/// Stratified: segment k lies in stratum k of a 64×64×256 grid over (Sf, Sb, l), jittered.
fn stratified(lo: f32, hi: f32, l_max: f32) -> Vec<Segment> {
    let mut r = Lcg(7);
    let span = hi - lo;
    (0..N)
        .map(|k| {
            let (a, b, c) = (k % 64, (k / 64) % 64, k / 4096);
            Segment {
                sf: lo + span * (a as f32 + r.next()) / 64.0,
                sb: lo + span * (b as f32 + r.next()) / 64.0,
                l: l_max * (c as f32 + r.next()) / 256.0,
            }
        })
        .collect()
}

/// Coherent: a random walk in (Sf, Sb, l) with small steps, like fragments of a scanline.
fn coherent(lo: f32, hi: f32, l_max: f32) -> Vec<Segment> {
    let mut r = Lcg(11);
    let span = hi - lo;
    let (mut sf, mut sb, mut l) = (0.5f32, 0.5f32, 0.5f32);
    (0..N)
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

fn bench(c: &mut Criterion) {
    let tf = tf::builtin("smooth").expect("built-in");
    let (lo, hi) = tf.domain();
    let spec = TableSpec::default();
    let streams = [
        (
            "stratified",
            stratified(lo as f32, hi as f32, spec.l_max as f32),
        ),
        (
            "coherent",
            coherent(lo as f32, hi as f32, spec.l_max as f32),
        ),
    ];
    let mut out = vec![[0f32; 4]; N];
    let mut g = c.benchmark_group("segments");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(10);
    for desc in METHODS
        .iter()
        .filter(|d| d.is_segment_method() && d.name != "exact")
    {
        let m = Method::build(desc.name, &tf, &spec).expect("builds");
        for (sname, segs) in &streams {
            g.bench_function(BenchmarkId::new(desc.name, sname), |b| {
                b.iter(|| m.integrate_batch(std::hint::black_box(segs), &mut out))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
