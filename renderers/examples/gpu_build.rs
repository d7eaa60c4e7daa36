//! `--build gpu` beside the CPU builds: time and error against `direct` of one slice set
//! (claim 10's: TF `smooth`, `N` texels per axis, `K` slices `l_max·k/K`, `l_max` 1), every
//! CPU build timed cold, the GPU build at each precision's render target (first call:
//! pipelines compiled; then the best of three warm calls). On lavapipe every GPU figure is
//! CPU-emulated.
//!
//! `cargo run --release -p renderers --example gpu_build [N] [K]` (default 64 64).

use std::time::Instant;

use fits::tables::slices::{build_slices, cold, compare_slices};
use fits::{Build, Precision};
use renderers::gpu::GpuRenderer;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1).map(|a| a.parse::<usize>());
    let n = args.next().transpose()?.unwrap_or(64);
    let k = args.next().transpose()?.unwrap_or(64);
    let tf = fits::tf::builtin("smooth")?;
    let ls: Vec<f64> = (1..=k).map(|i| i as f64 / k as f64).collect();
    let (direct, _) = build_slices(&tf, n, &ls, Build::Direct, 16)?;
    println!("slices: smooth, {n}² texels, {k} thicknesses l_max·k/{k}, l_max 1");
    println!(
        "{:<22} {:>12} {:>12} {:>12} {:>12}",
        "build", "time ms", "(gpu ms)", "max err", "rms err"
    );
    for build in [
        Build::Direct,
        Build::Incremental,
        Build::Doubling,
        Build::HwU12,
        Build::HwU8,
    ] {
        let t0 = Instant::now();
        let (r, _) = cold(|| build_slices(&tf, n, &ls, build, 16));
        let t = t0.elapsed();
        let e = compare_slices(&r?.0, &direct)?;
        println!(
            "{:<22} {:>12.1} {:>12} {:>12.3e} {:>12.3e}",
            build.name(),
            t.as_secs_f64() * 1e3,
            "",
            e.max_any(),
            e.rms_rgba()
        );
    }
    let mut gpu = GpuRenderer::new()?;
    println!("GPU: {}", gpu.adapter());
    for p in [
        Precision::F32,
        Precision::F16,
        Precision::U16,
        Precision::U8,
    ] {
        let mut best: Option<(f64, f64)> = None;
        let mut first = 0.0;
        let mut err = None;
        for run in 0..4 {
            let t0 = Instant::now();
            let (s, _) = gpu.build_slices(&tf, n, &ls, p)?;
            let wall = t0.elapsed().as_secs_f64() * 1e3;
            let st = gpu.last_build().expect("a build ran");
            let g = st.gpu.map_or(f64::NAN, |d| d.as_secs_f64() * 1e3);
            if run == 0 {
                first = wall;
                err = Some(compare_slices(&s, &direct)?);
            } else if best.is_none_or(|b| wall < b.0) {
                best = Some((wall, g));
            }
        }
        let (wall, g) = best.expect("three warm runs");
        let e = err.expect("first run");
        println!(
            "{:<22} {:>12.1} {:>12.1} {:>12.3e} {:>12.3e}   (first call {first:.1} ms)",
            format!("gpu ({:?})", renderers::gpu::build::build_format(p)),
            wall,
            g,
            e.max_any(),
            e.rms_rgba()
        );
    }
    if gpu.is_emulated() {
        println!(
            "note: the GPU is lavapipe (llvmpipe), a CPU emulation: its times are CPU-emulated"
        );
    }
    Ok(())
}
