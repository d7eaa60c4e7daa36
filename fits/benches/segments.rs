//! Segment-method throughput, single core, f32 tables (issue 2's speed targets).
//!
//! `cargo bench -p fits --bench segments -- <method>`. Two streams of 1M segments on the
//! built-in `smooth` TF with `l_max = 1`: `stratified` (independent stratified samples of
//! `(Sf, Sb, l)`, cache-hostile for big tables) and `coherent` (a render-like stream: the
//! scalars of neighbouring fragments differ little, as along a scanline). `speed-of-light`
//! only reads each segment and writes four floats: the memory floor of the streams.
//! Group `segments-hard`: issue 10's hard TFs on the 97,336-segment peer stream.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use fits::{METHODS, Method, SegmentMethod, TableSpec, streams, tf};

const N: usize = streams::STREAM_LEN;

fn bench(c: &mut Criterion) {
    let tf = tf::builtin("smooth").expect("built-in");
    let (lo, hi) = tf.domain();
    let spec = TableSpec::default();
    let streams = [
        (
            "stratified",
            streams::stratified(N, lo as f32, hi as f32, spec.l_max as f32),
        ),
        (
            "coherent",
            streams::coherent(N, lo as f32, hi as f32, spec.l_max as f32),
        ),
    ];
    let mut out = vec![[0f32; 4]; N];
    let mut g = c.benchmark_group("segments");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(10);
    // Speed of light of the stream: read each segment, write four floats (no method).
    for (sname, segs) in &streams {
        g.bench_function(BenchmarkId::new("speed-of-light", sname), |b| {
            b.iter(|| {
                for (s, o) in std::hint::black_box(segs.as_slice()).iter().zip(&mut out) {
                    *o = [s.sf, s.sb, s.l, 1.0];
                }
                std::hint::black_box(out.as_mut_slice());
            })
        });
    }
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

/// The hard TFs of issue 10 (`spiky`, `bluntfin`, `steps`) on the peer stream
/// ([`streams::peer`]: 46³ stratified segments, `l ∈ [0, 2]`, shuffled; what VTK's
/// integrators were timed on), with the table configurations the issue compares.
fn bench_hard(c: &mut Criterion) {
    let configs: &[(&str, usize, usize)] = &[
        ("stein", 0, 0),
        ("analytic", 0, 0),
        ("partial", 256, 0),
        ("poly0", 128, 0),
        ("poly1", 64, 0),
        ("poly2", 128, 0),
        ("preint3d", 128, 256),
    ];
    let mut g = c.benchmark_group("segments-hard");
    g.sample_size(10);
    for name in ["spiky", "bluntfin", "steps"] {
        let tf = tf::builtin(name).expect("built-in");
        let (lo, hi) = tf.domain();
        let segs = streams::peer(46, lo as f32, hi as f32, 2.0);
        let mut out = vec![[0f32; 4]; segs.len()];
        g.throughput(Throughput::Elements(segs.len() as u64));
        for &(method, n, nl) in configs {
            let spec = TableSpec {
                l_max: 2.0,
                n_scalar: if n > 0 { n } else { 256 },
                n_thickness: if nl > 0 { nl } else { 64 },
                ..TableSpec::default()
            };
            let m = Method::build(method, &tf, &spec).expect("builds");
            let id = if n > 0 {
                format!("{method}-{n}")
            } else {
                method.to_string()
            };
            g.bench_function(BenchmarkId::new(id, name), |b| {
                b.iter(|| m.integrate_batch(std::hint::black_box(&segs), &mut out))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench, bench_hard);
criterion_main!(benches);
