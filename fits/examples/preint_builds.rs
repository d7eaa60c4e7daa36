//! Measures the table builds of `--build` and the `preint3d` table (issue 2, SPEC §2):
//! build time, error against `direct` (build × precision × blend steps) and `preint3d`'s
//! error against `exact` on random segments.
//!
//! `cargo run --release -p fits --example preint_builds -- [smooth|spiky] [n] [n_thickness] [max_blend_steps]`

use std::time::Instant;

use fits::tables::slices::{build_slices, compare_slices, hw_blend, hw_blend_grouped};
use fits::tables::{Preint3dMethod, Slices};
use fits::tf::{TfSource, TransferFunction};
use fits::{Build, LAxis, Precision, SegmentMethod, TableSpec};

/// A TF with one narrow high-extinction peak (ρ = 400 over a scalar width of 0.02).
fn spiky() -> TransferFunction {
    TransferFunction::new(
        "spiky-example",
        vec![
            (0.0, [0.1, 0.2, 0.9]),
            (0.5, [1.0, 0.9, 0.2]),
            (1.0, [0.9, 0.3, 0.1]),
        ],
        vec![
            (0.0, 0.1),
            (0.49, 0.1),
            (0.5, 400.0),
            (0.51, 0.1),
            (1.0, 0.1),
        ],
        &TfSource::Code,
    )
    .expect("valid")
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let tf_name = args.get(1).map(String::as_str).unwrap_or("smooth");
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(64);
    let nl: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(16);
    let max_steps: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(1024);
    let tf = match tf_name {
        "spiky" => spiky(),
        name => fits::tf::builtin(name).expect("built-in TF"),
    };
    println!(
        "# tf={tf_name} n={n} n_thickness={nl} threads={}",
        rayon::current_num_threads()
    );
    let ls: Vec<f64> = (0..nl).map(|k| k as f64 / (nl - 1) as f64).collect();
    let (direct, rep) = build_slices(&tf, n, &ls, Build::Direct, 0).unwrap();
    println!("build,precision,blend_steps,time_s,rms_rgb,max_rgb,rms_a,max_a");
    println!("direct,f64,0,{:.4},0,0,0,0", rep.time.as_secs_f64());
    let row = |name: &str, prec: &str, steps: usize, t: f64, s: &Slices| {
        let e = compare_slices(s, &direct).unwrap();
        println!(
            "{name},{prec},{steps},{t:.4},{:.3e},{:.3e},{:.3e},{:.3e}",
            e.rms_color(),
            e.max_color(),
            e.rms[3],
            e.max[3]
        );
    };
    for b in [Build::Incremental, Build::Doubling] {
        let (s, r) = build_slices(&tf, n, &ls, b, 0).unwrap();
        row(b.name(), "f64", 0, r.time.as_secs_f64(), &s);
    }
    for steps in [4usize, 8, 16, 32, 64, 256, 1024]
        .into_iter()
        .filter(|&s| s <= max_steps)
    {
        for p in [Precision::U8, Precision::U12, Precision::F32] {
            let t0 = Instant::now();
            let data = hw_blend(&tf, n, &ls, steps, p).unwrap();
            let t = t0.elapsed().as_secs_f64();
            let s = direct.with_data(data);
            row("hw", p.name(), steps, t, &s);
        }
        // The slides' 12-bit scheme: 4 blends per framebuffer write (claim 9).
        for p in [Precision::U8, Precision::U12] {
            let t0 = Instant::now();
            let data = hw_blend_grouped(&tf, n, &ls, steps, p, 4).unwrap();
            let t = t0.elapsed().as_secs_f64();
            let s = direct.with_data(data);
            row("hw-group4", p.name(), steps, t, &s);
        }
    }
    // preint3d against exact on random segments over [0, l_max] and on thin ones.
    let (lo, hi) = tf.domain();
    let mut rnd = fits::streams::uniform01(12345);
    let segs: Vec<(f64, f64, f64)> = (0..20000)
        .map(|_| (lo + (hi - lo) * rnd(), lo + (hi - lo) * rnd(), rnd()))
        .collect();
    let thin: Vec<(f64, f64, f64)> = (0..20000)
        .map(|_| (lo + (hi - lo) * rnd(), lo + (hi - lo) * rnd(), 0.03 * rnd()))
        .collect();
    println!("preint3d,axis,build,n,nl,time_s,set,rms_rgb,max_rgb,rms_a,max_a");
    for axis in [LAxis::Linear, LAxis::Log] {
        for b in [Build::Direct, Build::Incremental, Build::Doubling] {
            let spec = TableSpec {
                n_scalar: n,
                n_thickness: nl,
                l_axis: axis,
                build: b,
                ..TableSpec::default()
            };
            let m = Preint3dMethod::build(&tf, &spec).unwrap();
            for (set, v) in [("all", &segs), ("thin", &thin)] {
                let mut s = [0.0f64; 4];
                let mut mx = [0.0f64; 4];
                for &(sf, sb, l) in v.iter() {
                    let a = m.integrate(sf, sb, l).to_array();
                    let e = fits::exact::integrate(&tf, sf, sb, l).to_array();
                    for ch in 0..4 {
                        let d = (a[ch] - e[ch]).abs();
                        s[ch] += d * d;
                        mx[ch] = mx[ch].max(d);
                    }
                }
                let k = v.len() as f64;
                let rms_rgb = ((s[0] + s[1] + s[2]) / (3.0 * k)).sqrt();
                println!(
                    "preint3d,{axis},{b},{n},{nl},{:.4},{set},{rms_rgb:.3e},{:.3e},{:.3e},{:.3e}",
                    m.build_report().time.as_secs_f64(),
                    mx[0].max(mx[1]).max(mx[2]),
                    (s[3] / k).sqrt(),
                    mx[3]
                );
            }
        }
    }
}
