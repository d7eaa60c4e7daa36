//! Instructions of `analytic`'s f64 batch (`SegmentMethod::integrate_batch_f64`, the ray
//! caster's segments) on ray-like chains, without the ray caster: each "ray" is a chain of
//! segments whose front scalar is the last back scalar, integrated as the ray caster does,
//! in batches of 32 and then 64 segments. `TF=bluntfin` (default) or another built-in;
//! `L=0.02` the largest segment length; `RAYS=20000`. For callgrind:
//! `valgrind --tool=callgrind --toggle-collect='*integrate_batch_f64*'
//! target/release/examples/f64_batch`.

use fits::analytic::Analytic;
use fits::{Rgba, SegmentMethod, tf};

fn main() {
    let tf_name = std::env::var("TF").unwrap_or_else(|_| "bluntfin".to_string());
    let l_max: f64 = std::env::var("L").map_or(0.02, |v| v.parse().expect("L: a length"));
    let rays: usize = std::env::var("RAYS").map_or(20000, |v| v.parse().expect("RAYS: a count"));
    let tf = tf::builtin(&tf_name).expect("built-in");
    let (lo, hi) = tf.domain();
    let m = Analytic::new(&tf);
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut rnd = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut segs = Vec::new();
    let mut out = vec![Rgba::ZERO; 64];
    let mut sum = 0.0;
    let mut total = 0usize;
    for _ in 0..rays {
        let len = 20 + (rnd() * 60.0) as usize;
        let mut s = lo + (hi - lo) * rnd();
        segs.clear();
        for _ in 0..len {
            let step = (hi - lo) * 0.03 * (rnd() - 0.5);
            let sb = (s + step).clamp(lo, hi);
            segs.push([s, sb, l_max * rnd()]);
            s = sb;
        }
        let mut done = 0;
        let mut batch = 32;
        while done < segs.len() {
            let n = batch.min(segs.len() - done);
            m.integrate_batch_f64(&segs[done..done + n], &mut out[..n]);
            sum += out[..n].iter().map(|c| c.a).sum::<f64>();
            done += n;
            batch = 64;
        }
        total += segs.len();
    }
    println!("{total} segments, mean alpha {:.6}", sum / total as f64);
}
