//! Quick single-core throughput of the segment methods on the bench streams, for profiling
//! and iterating (`cargo run --release -p fits --example segment_speed -- [METHOD...]`).
//! The criterion bench (`cargo bench -p fits --bench segments`) gives the reported figures;
//! this prints the best of 9 runs (wall clock) and a
//! speed-of-light row: a kernel that only reads each segment and writes four floats.
//! `N_SCALAR=64` changes the 2D/3D tables' size (to tell memory from arithmetic cost);
//! `STEIN_TEXELS=256` and `STEIN_FILTER=nearest` `stein`'s 1D table and its lookup;
//! `TF=spiky` (or `bluntfin`, `steps`) times a hard TF instead of `smooth`. `REPS=1` runs
//! each stream once instead of 9 times (for instruction counts: `valgrind --tool=callgrind
//! --toggle-collect='fits::simd::dispatch_avx2*'`). `STREAM=peer` times issue 10's peer stream
//! instead ([`fits::streams::peer`]: 46³ segments over the TF's range, `l ∈ [0, 2]`, the
//! segments of `hard_tf segments` and `bench/peer/run.sh`), for instructions per segment.

use std::time::Instant;

use fits::{METHODS, Method, Segment, SegmentMethod, TableSpec, streams, tf};

const N: usize = streams::STREAM_LEN;

/// Seconds since the first call (wall clock: this VM's scheduler statistics tick too
/// coarsely for 10 ms runs; the best of 9 discards preempted runs).
fn now() -> f64 {
    thread_local!(static T0: Instant = Instant::now());
    T0.with(|t| t.elapsed().as_secs_f64())
}

fn best_rate(n: usize, mut f: impl FnMut()) -> f64 {
    let reps: usize = std::env::var("REPS").map_or(9, |r| r.parse().expect("REPS: a count"));
    let mut best = f64::INFINITY;
    for _ in 0..reps.max(1) {
        let t0 = now();
        f();
        best = best.min(now() - t0);
    }
    n as f64 / best / 1e6
}

fn main() {
    let want: Vec<String> = std::env::args().skip(1).collect();
    let tf_name = std::env::var("TF").unwrap_or_else(|_| "smooth".to_string());
    let tf = tf::builtin(&tf_name).expect("built-in");
    let (lo, hi) = tf.domain();
    let mut spec = TableSpec::default();
    if let Ok(n) = std::env::var("N_SCALAR") {
        spec.n_scalar = n.parse().expect("N_SCALAR: a texel count");
    }
    if let Ok(n) = std::env::var("STEIN_TEXELS") {
        spec.stein_texels = n.parse().expect("STEIN_TEXELS: a power of two");
    }
    if let Ok(f) = std::env::var("STEIN_FILTER") {
        spec.stein_filter = f.parse().expect("STEIN_FILTER: linear or nearest");
    }
    let l_max = spec.l_max as f32;
    let streams = if std::env::var("STREAM").is_ok_and(|s| s == "peer") {
        vec![("peer", streams::peer(46, lo as f32, hi as f32, 2.0))]
    } else {
        vec![
            (
                "stratified",
                streams::stratified(N, lo as f32, hi as f32, l_max),
            ),
            (
                "coherent",
                streams::coherent(N, lo as f32, hi as f32, l_max),
            ),
        ]
    };
    let mut out = vec![[0f32; 4]; N];
    for (sname, segs) in &streams {
        let r = best_rate(segs.len(), || {
            let segs = std::hint::black_box(segs.as_slice());
            for (s, o) in segs.iter().zip(out.iter_mut()) {
                *o = [s.sf, s.sb, s.l, 1.0];
            }
            std::hint::black_box(out.as_mut_slice());
        });
        println!("{:<12} {sname:<10} {r:7.1} M/s", "copy");
    }
    for desc in METHODS.iter().filter(|d| {
        d.is_segment_method()
            && d.name != "exact"
            && (want.is_empty() || want.iter().any(|w| w == d.name))
    }) {
        let m = Method::build(desc.name, &tf, &spec).expect("builds");
        for (sname, segs) in &streams {
            let segs: &[Segment] = segs;
            let out = &mut out[..segs.len()];
            let r = best_rate(segs.len(), || {
                m.integrate_batch(std::hint::black_box(segs), out)
            });
            println!("{:<12} {sname:<10} {r:7.1} M/s", desc.name);
        }
    }
}
