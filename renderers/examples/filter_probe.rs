//! How the adapter's sampler filters linearly ([`renderers::gpu::filter_probe`]): 2×1, 2×2
//! and 2×2×2 textures sampled by a compute shader between the texel centres, checked against the
//! 8-bit rule found on lavapipe and against the f32 lerp.
//!
//! `cargo run --release -p renderers --example filter_probe`
//!
//! On lavapipe (llvmpipe, Mesa 22.3.6) at 2026-12-15: Rgba8Unorm 20480 of 20480 (1D) and
//! 16384 of 16384 (2D) samples follow the rule (one rounding at the end: 13473), and 16384 of
//! 16384 3D samples follow it extended to z, the z lerp rounded to 8 bits too (y lerps
//! unrounded into z: 13536; nearest z slice: 673); Rgba32Float
//! and Rgba16Unorm within 4.3e-8 of the f32 lerp.

use renderers::gpu::device::Gpu;
use renderers::gpu::filter_probe::probe;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let gpu = Gpu::open()?;
    println!("{}", gpu.describe());
    let r = probe(&gpu)?;
    println!(
        "Rgba8Unorm: 8-bit rule (weights rounded half to even to 1/256, lerps rounded to 8 bits, x then y): 1D {} of {}, 2D {} of {} (one rounding at the end instead: {})",
        r.unorm8_1d.0, r.unorm8_1d.1, r.unorm8_2d.0, r.unorm8_2d.1, r.unorm8_2d_one_rounding
    );
    println!(
        "Rgba8Unorm 3D: the rule extended to z (each lerp rounded, x, y, then z): {} of {} (y lerps unrounded into z: {}; nearest z slice: {})",
        r.unorm8_3d.0, r.unorm8_3d.1, r.unorm8_3d_z_once, r.unorm8_3d_nearest_z
    );
    println!(
        "Rgba32Float: max |sample - f32 lerp| {:.3e}; Rgba16Unorm: {}",
        r.float_max_err,
        r.unorm16_max_err
            .map_or("not available".into(), |e| format!("{e:.3e}"))
    );
    Ok(())
}
