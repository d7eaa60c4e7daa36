//! Issue 10's measurements on hard TFs (`spiky`, `bluntfin`, `steps`), one command per
//! table of the issue:
//!
//! - `cargo run --release -p fits --example hard_tf -- segments [CONFIG...]`: one-core
//!   throughput (best of 7, wall clock) and RGBA RMSE against `exact` of segment methods on
//!   the peer stream ([`fits::streams::peer`]: 46³ stratified `(Sf, Sb, l)` over the TF's
//!   range and `l ∈ [0, 2]`, random order, the 97,336 segments of the VTK table).
//!   A CONFIG is a method name, optionally with table options:
//!   `preint3d:128:256:f16` (n_scalar, n_thickness, precision), `poly2:128`, `poly0:128:lsq`
//!   (a fit), `preint3d:64:64:doubling` (a build).
//! - `cargo run --release -p fits --example hard_tf -- builds [N] [NL]`: every `--build`
//!   of the `N² × NL` 3D table (default 128² × 256, `l_max = 2`), cold, best of 3 on all
//!   threads, with its error against the quadrature's slices and the `preint3d` segment
//!   RMSE on the peer stream; then the 2D tables of a TF change (`ρ̄`, `poly2`).
//!
//! - `cargo run --release -p fits --example hard_tf -- poly [ORDER] [N] [FIT] [BUILD]`: a TF
//!   change of `poly<ORDER>` at `N²` (default poly2, 256², slice, direct), cold, best of 7,
//!   split into the slices, the `ρ̄` table, the fit and the quantisation.
//!
//! `TFS=spiky,steps` restricts the TFs; `RAYON_NUM_THREADS=1` gives one-core builds.

use std::time::Instant;

use fits::tables::slices::{build_slices, compare_slices, quadrature_slices};
use fits::tables::{PolyMethod, Preint3dMethod, RhoBarTable, cold, slice_thickness};
use fits::{Build, LAxis, Method, Precision, Segment, SegmentMethod, TableSpec, streams, tf};

/// `l_max` of the peer stream (the issue's `l ∈ [0, 2]`).
const L_MAX: f64 = 2.0;

fn tfs() -> Vec<fits::TransferFunction> {
    let names = std::env::var("TFS").unwrap_or_else(|_| "spiky,bluntfin,steps".to_string());
    names
        .split(',')
        .map(|n| tf::builtin(n).expect("built-in TF"))
        .collect()
}

fn best_secs(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t0 = Instant::now();
        f();
        best = best.min(t0.elapsed().as_secs_f64());
    }
    best
}

/// RGBA RMSE of `got` against the exact integral at the segments' (f32) inputs.
fn rmse(exact: &[[f64; 4]], got: &[[f32; 4]]) -> f64 {
    let s: f64 = exact
        .iter()
        .zip(got)
        .flat_map(|(e, g)| (0..4).map(move |c| (e[c] - g[c] as f64).powi(2)))
        .sum();
    (s / (4 * exact.len()) as f64).sqrt()
}

fn reference(tf: &fits::TransferFunction, segs: &[Segment]) -> Vec<[f64; 4]> {
    use rayon::prelude::*;
    segs.par_iter()
        .map(|s| fits::exact::integrate(tf, s.sf as f64, s.sb as f64, s.l as f64).to_array())
        .collect()
}

fn spec_of(config: &str) -> (String, TableSpec) {
    let mut parts = config.split(':');
    let name = parts.next().expect("name").to_string();
    let mut spec = TableSpec {
        l_max: L_MAX,
        ..TableSpec::default()
    };
    let rest: Vec<&str> = parts.collect();
    for (k, p) in rest.iter().enumerate() {
        if let Ok(v) = p.parse::<usize>() {
            match k {
                0 => spec.n_scalar = v,
                _ => spec.n_thickness = v,
            }
        } else if let Ok(pr) = p.parse::<Precision>() {
            spec.precision = pr;
        } else if let Ok(b) = p.parse::<Build>() {
            spec.build = b;
        } else if let Ok(f) = p.parse::<fits::Fit>() {
            spec.fit = f;
        } else if p == &"log" {
            spec.l_axis = LAxis::Log;
        } else {
            panic!("unknown option {p} in {config}");
        }
    }
    (name, spec)
}

fn segments(configs: &[String]) {
    let configs: Vec<String> = if configs.is_empty() {
        [
            "stein",
            "analytic",
            "partial",
            "preint3d:128:256",
            "preint3d:256:64",
            "poly2:256",
            "poly2:128",
        ]
        .map(String::from)
        .to_vec()
    } else {
        configs.to_vec()
    };
    println!("tf,config,M_per_s,rmse");
    for tf in tfs() {
        let (lo, hi) = tf.domain();
        let segs = streams::peer(46, lo as f32, hi as f32, L_MAX as f32);
        let exact = reference(&tf, &segs);
        let mut out = vec![[0f32; 4]; segs.len()];
        for c in &configs {
            let (name, spec) = spec_of(c);
            let m = Method::build(&name, &tf, &spec).expect("builds");
            let t = best_secs(7, || {
                m.integrate_batch(std::hint::black_box(&segs), &mut out)
            });
            println!(
                "{},{c},{:.1},{:.3e}",
                tf.name,
                segs.len() as f64 / t / 1e6,
                rmse(&exact, &out)
            );
        }
    }
}

fn builds(n: usize, nl: usize) {
    println!(
        "# {n}² × {nl}, l_max = {L_MAX}, {} threads",
        rayon::current_num_threads()
    );
    println!("tf,build,build_s,preint3d_build_s,slice_rms_rgba,slice_max,preint3d_rmse");
    for tf in tfs() {
        let ls: Vec<f64> = (0..nl)
            .map(|k| slice_thickness(LAxis::Linear, k, nl, L_MAX))
            .collect();
        let t0 = Instant::now();
        let exact = quadrature_slices(&tf, n, &ls);
        let t_quad = t0.elapsed().as_secs_f64();
        let (lo, hi) = tf.domain();
        let segs = streams::peer(46, lo as f32, hi as f32, L_MAX as f32);
        let reference = reference(&tf, &segs);
        let mut out = vec![[0f32; 4]; segs.len()];
        println!("{},quadrature,{t_quad:.4},,0,0,", tf.name);
        for build in [Build::Direct, Build::Incremental, Build::Doubling] {
            // The build alone (`BuildReport::time`, cold, best of 5; its buffer recycled as
            // `preint3d` recycles it), then the whole `preint3d` build as the sweep times
            // it (cold: build, copy into the slice cache, f32 texels; best of 3).
            let mut t = f64::INFINITY;
            let mut err = None;
            for _ in 0..5 {
                let ((s, r), counts) =
                    cold(|| build_slices(&tf, n, &ls, build, 0).expect("builds"));
                assert_eq!(counts.hits, 0);
                t = t.min(r.time.as_secs_f64());
                if err.is_none() {
                    err = Some(compare_slices(&s, &exact).expect("same grid"));
                }
                fits::tables::slices::recycle_shared(s);
            }
            let e = err.expect("measured");
            let spec = TableSpec {
                n_scalar: n,
                n_thickness: nl,
                l_max: L_MAX,
                build,
                ..TableSpec::default()
            };
            let mut m = None;
            let t_all = best_secs(3, || {
                m = Some(cold(|| Preint3dMethod::build(&tf, &spec).expect("builds")).0);
            });
            m.expect("built").integrate_batch(&segs, &mut out);
            println!(
                "{},{build},{t:.4},{t_all:.4},{:.3e},{:.3e},{:.3e}",
                tf.name,
                e.rms_rgba(),
                e.max_any(),
                rmse(&reference, &out)
            );
        }
        // A TF change of the 2D methods: the ρ̄ table alone and a whole poly2 build.
        let t = best_secs(3, || {
            std::hint::black_box(RhoBarTable::build(&tf, 256, Precision::F32).expect("builds"));
        });
        println!("{},rhobar-256,{t:.4},,,,", tf.name);
        for (order, size, fit, b) in [
            (2, 256, fits::Fit::Slice, Build::Direct),
            (2, 256, fits::Fit::Slice, Build::Doubling),
            (0, 128, fits::Fit::Lsq, Build::Direct),
            (1, 64, fits::Fit::Slice, Build::Direct),
        ] {
            let spec = TableSpec {
                n_scalar: size,
                l_max: L_MAX,
                build: b,
                fit,
                ..TableSpec::default()
            };
            let t = best_secs(5, || {
                let (m, _) = cold(|| PolyMethod::build(&tf, order, &spec).expect("builds"));
                std::hint::black_box(m);
            });
            println!("{},poly{order}-{size}-{fit}-{b},{t:.4},,,,", tf.name);
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("builds") => {
            let n = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(128);
            let nl = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(256);
            builds(n, nl)
        }
        Some("segments") => segments(&args[1..]),
        Some("poly") => {
            // `poly [ORDER] [N] [FIT] [BUILD]`: a TF change of `poly<ORDER>` (cold, best of 7
            // by total), split into its parts.
            let order: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(2);
            let spec = TableSpec {
                n_scalar: args.get(2).and_then(|s| s.parse().ok()).unwrap_or(256),
                l_max: L_MAX,
                fit: args
                    .get(3)
                    .map_or(fits::Fit::Slice, |s| s.parse().expect("a fit")),
                build: args
                    .get(4)
                    .map_or(Build::Direct, |s| s.parse().expect("a build")),
                ..TableSpec::default()
            };
            for tf in tfs() {
                let best = (0..7)
                    .map(|_| {
                        let (m, _) = cold(|| PolyMethod::build(&tf, order, &spec).expect("builds"));
                        m.build_report().clone()
                    })
                    .min_by_key(|r| r.total())
                    .expect("runs");
                let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
                println!(
                    "{} poly{order} {}² {} {}: total {:.2} ms = slices {:.2} + rho {:.2} + fit {:.2} + quantize {:.2}",
                    tf.name,
                    spec.n_scalar,
                    spec.fit,
                    spec.build,
                    ms(best.total()),
                    ms(best.slices_time()),
                    ms(best.rho_time),
                    ms(best.fit_time),
                    ms(best.quantize_time)
                );
            }
        }
        Some("time") => {
            // `time BUILD [N] [NL] [REPS]`: only the build, for profiling.
            let build: Build = args.get(1).expect("a build").parse().expect("a build");
            let n = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(128);
            let nl = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(256);
            let reps = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(5);
            let tf = tfs().remove(0);
            let ls: Vec<f64> = (0..nl)
                .map(|k| slice_thickness(LAxis::Linear, k, nl, L_MAX))
                .collect();
            for _ in 0..reps {
                let t0 = Instant::now();
                let (s, _) = cold(|| build_slices(&tf, n, &ls, build, 0).expect("builds"));
                let t = t0.elapsed().as_secs_f64();
                let inner = s.1.time.as_secs_f64();
                // As `preint3d` does once it has its texels.
                fits::tables::slices::recycle_shared(s.0);
                println!("{build}: {t:.4} s (report {inner:.4} s)");
            }
        }
        _ => eprintln!("usage: hard_tf segments [CONFIG...] | builds [N] [NL]"),
    }
}
