//! How the adapter's sampler filters linearly, for the CPU emulation of hardware-filtered
//! lookups (`fits::tables::PolyMethod::with_hardware_filter_u8`,
//! `fits::tables::Preint3dMethod::with_hardware_filter_u8`) (issue 11: "including its 8-bit fixed-point weights, if you can establish them
//! on lavapipe"): [`sample_linear`] samples a small texture at given coordinates, and
//! [`weight8`] / [`lerp8`] are the rule that lavapipe's (llvmpipe's) Rgba8Unorm filtering
//! was found to follow exactly (`tests/gpu.rs`, `lavapipe_filters_unorm8_in_8_bit_fixed_point`;
//! `examples/filter_probe.rs` prints the figures on any adapter): the weight is the
//! texel-space coordinate's 8 fractional bits, rounded half to even; the two lerps along x
//! are each rounded to 8 bits, then the lerp along y; in a 3D texture the two slices' results
//! are then lerped along z, rounded to 8 bits as well ([`FilterReport::unorm8_3d`]). Rgba16Unorm and Rgba32Float are
//! filtered with the f32 fraction there (the f32 lerp).

use wgpu::util::DeviceExt;

use super::GpuError;
use super::device::Gpu;

/// The 8-bit weight of a texel-space coordinate `x` (texels from the first centre): its 8
/// fractional bits, rounded half to even from the f32 value.
pub fn weight8(x: f32) -> i64 {
    let v = (x * 256.0) as f64;
    let r = v.round();
    let even = if (v - v.trunc()).abs() == 0.5 && r % 2.0 != 0.0 {
        r - v.signum()
    } else {
        r
    };
    even as i64 - 256 * (x.floor() as i64)
}

/// An 8-bit lerp with weight `w` in 0..=256, rounded to nearest.
pub fn lerp8(p: i64, q: i64, w: i64) -> i64 {
    (p * (256 - w) + q * w + 128) >> 8
}

/// `textureSampleLevel` of a `w × h` texture of `format` holding `texels` (channel r) at
/// the texture coordinates `uv`.
pub fn sample_linear(
    gpu: &Gpu,
    format: wgpu::TextureFormat,
    (w, h): (u32, u32),
    texels: &[u8],
    uv: &[[f32; 2]],
) -> Result<Vec<f32>, GpuError> {
    let uvw: Vec<[f32; 3]> = uv.iter().map(|c| [c[0], c[1], 0.5]).collect();
    gpu.scoped("sampling a probe texture", || {
        sample_inner(gpu, format, (w, h, 1), texels, &uvw)
    })
}

/// [`sample_linear`] of a `w × h × d` 3D texture (texels x fastest, then y, then z) at the
/// texture coordinates `uvw`.
pub fn sample_linear_3d(
    gpu: &Gpu,
    format: wgpu::TextureFormat,
    size: (u32, u32, u32),
    texels: &[u8],
    uvw: &[[f32; 3]],
) -> Result<Vec<f32>, GpuError> {
    gpu.scoped("sampling a 3D probe texture", || {
        sample_inner(gpu, format, size, texels, uvw)
    })
}

/// Samples a 2D texture (`d == 1`; coordinates' z unused) or a 3D one.
fn sample_inner(
    gpu: &Gpu,
    format: wgpu::TextureFormat,
    (w, h, depth): (u32, u32, u32),
    texels: &[u8],
    uv: &[[f32; 3]],
) -> Result<Vec<f32>, GpuError> {
    let d3 = depth > 1;
    let d = &gpu.device;
    let bytes: Vec<u8> = texels
        .iter()
        .flat_map(|&t| match format {
            wgpu::TextureFormat::Rgba8Unorm => vec![t, 0, 0, 255],
            wgpu::TextureFormat::Rgba16Unorm => [t as u16 * 257, 0, 0, 65535]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect(),
            _ => [t as f32 / 255.0, 0.0, 0.0, 1.0]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect(),
        })
        .collect();
    let tex = d.create_texture_with_data(
        &gpu.queue,
        &wgpu::TextureDescriptor {
            label: None,
            size: wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: depth,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: if d3 {
                wgpu::TextureDimension::D3
            } else {
                wgpu::TextureDimension::D2
            },
            format,
            usage: wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        },
        wgpu::util::TextureDataOrder::LayerMajor,
        &bytes,
    );
    let samp = d.create_sampler(&wgpu::SamplerDescriptor {
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        ..Default::default()
    });
    let size = uv.len() as u64 * 4;
    // vec3 in a storage array has a 16-byte stride.
    let padded: Vec<[f32; 4]> = uv.iter().map(|c| [c[0], c[1], c[2], 0.0]).collect();
    let coords = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::cast_slice(&padded),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let out = d.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let read = d.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let m = d.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: None,
        source: wgpu::ShaderSource::Wgsl(
            format!(
                "@group(0) @binding(0) var t: texture_{dim}<f32>;
             @group(0) @binding(1) var s: sampler;
             @group(0) @binding(2) var<storage, read> c: array<vec4<f32>>;
             @group(0) @binding(3) var<storage, read_write> o: array<f32>;
             @compute @workgroup_size(64) fn main(@builtin(global_invocation_id) g: vec3<u32>) {{
               if g.x < arrayLength(&o) {{
                 o[g.x] = textureSampleLevel(t, s, c[g.x].{sw}, 0.0).x;
               }}
             }}",
                dim = if d3 { "3d" } else { "2d" },
                sw = if d3 { "xyz" } else { "xy" },
            )
            .into(),
        ),
    });
    let p = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: None,
        layout: None,
        module: &m,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    });
    let view = tex.create_view(&Default::default());
    let bg = d.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &p.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(&view),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: wgpu::BindingResource::Sampler(&samp),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: coords.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 3,
                resource: out.as_entire_binding(),
            },
        ],
    });
    let mut enc = d.create_command_encoder(&Default::default());
    {
        let mut pass = enc.begin_compute_pass(&Default::default());
        pass.set_pipeline(&p);
        pass.set_bind_group(0, &bg, &[]);
        pass.dispatch_workgroups((uv.len() as u32).div_ceil(64), 1, 1);
    }
    enc.copy_buffer_to_buffer(&out, 0, &read, 0, size);
    gpu.queue.submit([enc.finish()]);
    let bytes = super::read_buffer(d, &read)?;
    Ok(bytemuck::cast_slice(&bytes).to_vec())
}

/// What [`probe`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct FilterReport {
    /// Rgba8Unorm, 2×1 texels (five pairs), 4096 fractions each: samples that follow
    /// [`weight8`] and [`lerp8`], of all.
    pub unorm8_1d: (usize, usize),
    /// Rgba8Unorm, 2×2 texels (four sets), a 64×64 grid of fractions each: samples that
    /// follow the rule (x lerps rounded to 8 bits, then y), of all.
    pub unorm8_2d: (usize, usize),
    /// The same 2D samples against one rounding at the end (16-bit x lerps), to show that
    /// the intermediate rounding is observed.
    pub unorm8_2d_one_rounding: usize,
    /// Rgba8Unorm 3D, 2×2×2 texels (four sets), a 16×16×16 grid of fractions each: samples
    /// that follow the rule extended to z (x lerps, then y, then z, each rounded to 8
    /// bits), of all.
    pub unorm8_3d: (usize, usize),
    /// The same 3D samples against the rule with the y lerps unrounded (their 16-bit sums
    /// lerped along z, one rounding at the end): whether the z stage rounds as well.
    pub unorm8_3d_z_once: usize,
    /// The same 3D samples against the 2D rule of the nearest z slice (whether z is
    /// filtered at all).
    pub unorm8_3d_nearest_z: usize,
    /// Rgba32Float, 1D: the largest difference from the f32 lerp with the exact fraction.
    pub float_max_err: f64,
    /// Rgba16Unorm, likewise (`None` without TEXTURE_FORMAT_16BIT_NORM).
    pub unorm16_max_err: Option<f64>,
}

/// Samples the probe textures on `gpu` and checks them against the rule.
pub fn probe(gpu: &Gpu) -> Result<FilterReport, GpuError> {
    const N: u32 = 4096;
    let uv1: Vec<[f32; 2]> = (0..N)
        .map(|k| [(0.5 + k as f32 / N as f32) / 2.0, 0.5])
        .collect();
    let pairs = [(0u8, 255u8), (10, 250), (100, 101), (250, 3), (77, 200)];
    let mut r = FilterReport {
        unorm8_1d: (0, 0),
        unorm8_2d: (0, 0),
        unorm8_2d_one_rounding: 0,
        unorm8_3d: (0, 0),
        unorm8_3d_z_once: 0,
        unorm8_3d_nearest_z: 0,
        float_max_err: 0.0,
        unorm16_max_err: None,
    };
    let unorm16 = gpu
        .features
        .contains(wgpu::Features::TEXTURE_FORMAT_16BIT_NORM);
    for (a, b) in pairs {
        let v = sample_linear(gpu, wgpu::TextureFormat::Rgba8Unorm, (2, 1), &[a, b], &uv1)?;
        for (c, &x) in uv1.iter().zip(&v) {
            let q = x as f64 * 255.0;
            let want = lerp8(a as i64, b as i64, weight8(c[0] * 2.0 - 0.5));
            r.unorm8_1d.0 += usize::from((q - want as f64).abs() < 1e-3);
        }
        r.unorm8_1d.1 += v.len();
        let mut formats = vec![wgpu::TextureFormat::Rgba32Float];
        if unorm16 {
            formats.push(wgpu::TextureFormat::Rgba16Unorm);
        }
        for format in formats {
            let v = sample_linear(gpu, format, (2, 1), &[a, b], &uv1)?;
            let (fa, fb) = (a as f64 / 255.0, b as f64 / 255.0);
            let err = uv1.iter().zip(&v).fold(0f64, |e, (c, &x)| {
                let f = (c[0] * 2.0 - 0.5) as f64;
                e.max((x as f64 - (fa + (fb - fa) * f)).abs())
            });
            if format == wgpu::TextureFormat::Rgba32Float {
                r.float_max_err = r.float_max_err.max(err);
            } else {
                r.unorm16_max_err = Some(r.unorm16_max_err.unwrap_or(0.0).max(err));
            }
        }
    }
    let m = 64u32;
    let uv2: Vec<[f32; 2]> = (0..m * m)
        .map(|k| {
            let fx = ((k % m) as f32 + 0.37) / m as f32;
            let fy = ((k / m) as f32 + 0.61) / m as f32;
            [(0.5 + fx) / 2.0, (0.5 + fy) / 2.0]
        })
        .collect();
    for t in [
        [0u8, 255, 255, 0],
        [10, 250, 77, 3],
        [200, 13, 90, 255],
        [1, 2, 254, 3],
    ] {
        let v = sample_linear(gpu, wgpu::TextureFormat::Rgba8Unorm, (2, 2), &t, &uv2)?;
        let t = t.map(i64::from);
        for (c, &x) in uv2.iter().zip(&v) {
            let (wx, wy) = (weight8(c[0] * 2.0 - 0.5), weight8(c[1] * 2.0 - 0.5));
            let got = x as f64 * 255.0;
            let rule = lerp8(lerp8(t[0], t[1], wx), lerp8(t[2], t[3], wx), wy);
            let top = t[0] * (256 - wx) + t[1] * wx;
            let bottom = t[2] * (256 - wx) + t[3] * wx;
            let once = (top * (256 - wy) + bottom * wy + 32768) >> 16;
            r.unorm8_2d.0 += usize::from((got - rule as f64).abs() < 1e-3);
            r.unorm8_2d_one_rounding += usize::from((got - once as f64).abs() < 1e-3);
        }
        r.unorm8_2d.1 += v.len();
    }
    let m = 16u32;
    let uv3: Vec<[f32; 3]> = (0..m * m * m)
        .map(|k| {
            let f = |q: u32, o: f32| ((q % m) as f32 + o) / m as f32;
            let (fx, fy, fz) = (f(k, 0.37), f(k / m, 0.61), f(k / (m * m), 0.23));
            [(0.5 + fx) / 2.0, (0.5 + fy) / 2.0, (0.5 + fz) / 2.0]
        })
        .collect();
    for t in [
        [0u8, 255, 255, 0, 255, 0, 0, 255],
        [10, 250, 77, 3, 200, 13, 90, 255],
        [1, 2, 254, 3, 128, 129, 127, 0],
        [33, 66, 99, 132, 165, 198, 231, 7],
    ] {
        let v = sample_linear_3d(gpu, wgpu::TextureFormat::Rgba8Unorm, (2, 2, 2), &t, &uv3)?;
        let t = t.map(i64::from);
        for (c, &x) in uv3.iter().zip(&v) {
            let w = c.map(|u| weight8(u * 2.0 - 0.5));
            let got = x as f64 * 255.0;
            let slice = |z: usize| {
                let b = 4 * z;
                lerp8(
                    lerp8(t[b], t[b + 1], w[0]),
                    lerp8(t[b + 2], t[b + 3], w[0]),
                    w[1],
                )
            };
            let (c0, c1) = (slice(0), slice(1));
            let rule = lerp8(c0, c1, w[2]);
            // The y lerps' 16-bit sums kept for the z lerp, one rounding at the end.
            let wide = |z: usize| {
                let b = 4 * z;
                lerp8(t[b], t[b + 1], w[0]) * (256 - w[1]) + lerp8(t[b + 2], t[b + 3], w[0]) * w[1]
            };
            let once = (wide(0) * (256 - w[2]) + wide(1) * w[2] + 32768) >> 16;
            let nearest = if w[2] >= 128 { c1 } else { c0 };
            r.unorm8_3d.0 += usize::from((got - rule as f64).abs() < 1e-3);
            r.unorm8_3d_z_once += usize::from((got - once as f64).abs() < 1e-3);
            r.unorm8_3d_nearest_z += usize::from((got - nearest as f64).abs() < 1e-3);
        }
        r.unorm8_3d.1 += v.len();
    }
    Ok(r)
}
