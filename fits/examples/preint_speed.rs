//! Single-core `preint3d` lookup throughput on the bench's `coherent` stream at several table
//! sizes (to tell memory from arithmetic cost): `cargo run --release -p fits --example
//! preint_speed`. The criterion bench (`cargo bench -p fits --bench segments -- preint3d`)
//! is the reference figure; this only varies the table size.

use std::time::Instant;

use fits::{Build, LAxis, SegmentMethod, TableSpec, streams, tables::Preint3dMethod, tf};

const N: usize = streams::STREAM_LEN;

/// On-CPU time of this thread in seconds (Linux `/proc/thread-self/schedstat`), so that a
/// loaded machine's preemption does not count; `None` elsewhere.
fn cpu_time() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    Some(s.split_whitespace().next()?.parse::<f64>().ok()? * 1e-9)
}

fn main() {
    let tf = tf::builtin("smooth").expect("built-in");
    let (lo, hi) = tf.domain();
    let segs = streams::coherent(N, lo as f32, hi as f32, 1.0);
    let mut out = vec![[0f32; 4]; N];
    for (n, nl, axis) in [
        (16, 8, LAxis::Linear),
        (64, 16, LAxis::Linear),
        (128, 64, LAxis::Linear),
        (256, 32, LAxis::Linear),
        (256, 64, LAxis::Linear),
        (256, 64, LAxis::Log),
    ] {
        let spec = TableSpec {
            n_scalar: n,
            n_thickness: nl,
            l_axis: axis,
            build: Build::Doubling,
            ..TableSpec::default()
        };
        let m = Preint3dMethod::build(&tf, &spec).expect("builds");
        let (mut best, mut best_cpu) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..15 {
            let (t0, c0) = (Instant::now(), cpu_time());
            m.integrate_batch(std::hint::black_box(&segs), &mut out);
            best = best.min(t0.elapsed().as_secs_f64());
            if let (Some(a), Some(b)) = (c0, cpu_time()) {
                best_cpu = best_cpu.min(b - a);
            }
        }
        println!(
            "preint3d {n}x{n}x{nl} {axis}: best of 15: {:.1} M segments/s wall, {:.1} M/s on-CPU",
            N as f64 / best / 1e6,
            N as f64 / best_cpu / 1e6
        );
    }
}
