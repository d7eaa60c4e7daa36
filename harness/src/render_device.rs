//! `ptbench render --device cpu|gpu`: one interface over the CPU renderer
//! ([`renderers::pt::render`]) and the wgpu one (`renderers::gpu`, cargo feature `gpu`), so
//! the command's outputs (image, side-car JSON, metrics, timing) are the same for both.

use clap::ValueEnum;
use renderers::camera::Camera;
use renderers::image::Image;
use renderers::mesh::Mesh;
use renderers::pt::{Order, PtOptions, PtStats, Shading};

use fits::TransferFunction;

/// Which renderer draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DeviceArg {
    /// The CPU rasteriser (renderers::pt).
    Cpu,
    /// The wgpu renderer on the first Vulkan adapter (a GPU, or lavapipe's CPU emulation).
    Gpu,
}

/// How the GPU filters `stein`, `poly*`, `preint3d` and `partial` tables (`--gpu-filter`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum GpuFilterArg {
    /// In the shader, with the CPU's weights (the CPU lookup itself).
    Shader,
    /// The sampler's hardware linear filtering.
    Hardware,
}

/// What [`Device::build_slices_gpu`] gives.
pub struct GpuSlices {
    /// The slices, read back.
    pub slices: fits::tables::Slices,
    /// The whole call, wall clock, s.
    pub wall_s: f64,
    /// The passes by GPU timestamps, s (`None` without timestamp queries).
    pub gpu_s: Option<f64>,
    /// True on a CPU-emulated adapter (lavapipe).
    pub emulated: bool,
}

/// A renderer chosen by `--device`.
pub enum Device {
    /// The CPU renderer.
    Cpu,
    /// The wgpu renderer and the stats of its last frame.
    #[cfg(feature = "gpu")]
    Gpu(Box<GpuDevice>),
}

/// The wgpu renderer and the stats of its last frame.
#[cfg(feature = "gpu")]
pub struct GpuDevice {
    renderer: renderers::gpu::GpuRenderer,
    last: Option<renderers::gpu::GpuStats>,
}

impl Device {
    /// Opens the renderer `d` names (for `gpu`: a clear error where no adapter exists or
    /// the build lacks the `gpu` feature).
    pub fn open(d: DeviceArg, filter: GpuFilterArg) -> anyhow::Result<Device> {
        match d {
            DeviceArg::Cpu => Ok(Device::Cpu),
            #[cfg(feature = "gpu")]
            DeviceArg::Gpu => {
                let mut renderer = renderers::gpu::GpuRenderer::new()?;
                renderer.set_filter(match filter {
                    GpuFilterArg::Shader => renderers::gpu::Filter::Shader,
                    GpuFilterArg::Hardware => renderers::gpu::Filter::Hardware,
                });
                Ok(Device::Gpu(Box::new(GpuDevice {
                    renderer,
                    last: None,
                })))
            }
            #[cfg(not(feature = "gpu"))]
            DeviceArg::Gpu => {
                let _ = filter;
                anyhow::bail!(
                    "--device gpu: this ptbench was built without the `gpu` cargo feature; rebuild with default features"
                )
            }
        }
    }

    /// One render, as [`renderers::pt::render`].
    pub fn render(
        &mut self,
        mesh: &Mesh,
        tf: &TransferFunction,
        cam: &Camera,
        order: &Order,
        shading: &Shading,
        opts: &PtOptions,
    ) -> anyhow::Result<(Image, PtStats)> {
        match self {
            Device::Cpu => Ok(renderers::pt::render(mesh, tf, cam, order, shading, opts)),
            #[cfg(feature = "gpu")]
            Device::Gpu(g) => {
                let (img, st) = g.renderer.render(mesh, tf, cam, order, shading, opts)?;
                let pt = st.pt.clone();
                g.last = Some(st);
                Ok((img, pt))
            }
        }
    }

    /// Builds method `name` as [`fits::Method::build`] does, but with `--build gpu` tables
    /// made by the GPU (`renderers::gpu::build`) on the GPU device; on the CPU device a
    /// `--build gpu` is refused by `fits` with a message naming `--device gpu`.
    pub fn build_method(
        &mut self,
        name: &str,
        tf: &TransferFunction,
        spec: &fits::TableSpec,
    ) -> anyhow::Result<fits::Method> {
        match self {
            #[cfg(feature = "gpu")]
            Device::Gpu(g) if spec.build == fits::Build::Gpu => {
                Ok(g.renderer.build_method(name, tf, spec)?)
            }
            _ => Ok(fits::Method::build(name, tf, spec)?),
        }
    }

    /// The GPU's own build (`--build gpu`) of thickness slices `ls` on the `n × n` grid at
    /// `precision`'s render-target format: the slices, the whole call's wall time, the
    /// passes' GPU time where timestamped, and whether the adapter is CPU-emulated
    /// (lavapipe: not a GPU figure). `None` on the CPU device.
    pub fn build_slices_gpu(
        &mut self,
        tf: &TransferFunction,
        n: usize,
        ls: &[f64],
        precision: fits::Precision,
    ) -> Option<anyhow::Result<GpuSlices>> {
        match self {
            Device::Cpu => {
                let _ = (tf, n, ls, precision);
                None
            }
            #[cfg(feature = "gpu")]
            Device::Gpu(g) => Some((|| {
                let t = std::time::Instant::now();
                let (slices, _) = g.renderer.build_slices(tf, n, ls, precision)?;
                let wall_s = t.elapsed().as_secs_f64();
                let st = g.renderer.last_build();
                Ok(GpuSlices {
                    slices,
                    wall_s,
                    gpu_s: st.and_then(|s| s.gpu).map(|d| d.as_secs_f64()),
                    emulated: st.is_some_and(|s| s.emulated),
                })
            })()),
        }
    }

    /// After a `--build gpu` table build: its passes and times (GPU timestamps where the
    /// adapter has them, wall clock always; labelled CPU-emulated on lavapipe).
    pub fn build_note(&self) -> Option<String> {
        match self {
            Device::Cpu => None,
            #[cfg(feature = "gpu")]
            Device::Gpu(g) => g.renderer.last_build().map(|s| {
                let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
                format!(
                    "gpu table build (doubling by blending into {:?} targets): {} passes, {} entry compositions; {}, submit to readback {:.1} ms (wall), whole build {:.1} ms (wall){}",
                    s.format,
                    s.passes,
                    s.blends,
                    s.gpu.map_or("no timestamp queries".to_string(), |d| format!(
                        "passes {:.2} ms (GPU timestamps)",
                        ms(d)
                    )),
                    ms(s.wall),
                    ms(s.total),
                    if s.emulated {
                        "; CPU-emulated adapter (lavapipe): not a GPU figure"
                    } else {
                        ""
                    }
                )
            }),
        }
    }

    /// `cpu`, or the adapter's description.
    pub fn describe(&self) -> String {
        match self {
            Device::Cpu => "cpu".into(),
            #[cfg(feature = "gpu")]
            Device::Gpu(g) => format!("gpu: {}", g.renderer.adapter()),
        }
    }

    /// For `--timing` on the GPU: where the last frame's time went, and whether the figure
    /// is a GPU's at all.
    pub fn timing_note(&self) -> Option<String> {
        match self {
            Device::Cpu => None,
            #[cfg(feature = "gpu")]
            Device::Gpu(g) => g.last.as_ref().map(|s| {
                let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
                let fans = match s.fans {
                    // lavapipe's compute-pass timestamps read ~0 after the first frame
                    // (measured: 0.01–3 ms for a pass whose frames take 950 ms more than
                    // the CPU-written fans'); the wall clock outside the draw bounds it.
                    renderers::gpu::FanPath::Compute if s.emulated => format!(
                        "fans by the compute pass {:.2} ms (its timestamps are unreliable on this emulated adapter: submit to readback minus the draw pass, {:.1} ms, bounds the pass)",
                        ms(s.pt.project),
                        ms(s.submit_wall.saturating_sub(s.draw))
                    ),
                    renderers::gpu::FanPath::Compute => {
                        format!("fans by the compute pass {:.2} ms", ms(s.pt.project))
                    }
                    renderers::gpu::FanPath::Cpu => {
                        format!("fans written on the CPU {:.1} ms", ms(s.pt.project))
                    }
                };
                format!(
                    "gpu pass times (last frame, {}): {fans}, upload {:.1} ms ({} bytes uploaded: only what changed since the frame before), draw pass {:.2} ms ({}), submit to readback {:.1} ms{}{}",
                    g.renderer.adapter(),
                    ms(s.pt.bin),
                    s.uploads.bytes,
                    ms(s.draw),
                    match s.timer {
                        renderers::gpu::GpuTimer::Timestamps => "GPU timestamps",
                        renderers::gpu::GpuTimer::WallClock => "wall clock: no timestamp queries",
                    },
                    ms(s.submit_wall),
                    s.table_upload
                        .map(|d| format!(", table upload {:.1} ms ({} bytes)", ms(d), s.table_bytes))
                        .unwrap_or_default(),
                    if s.emulated {
                        "\nnote: this adapter is a CPU emulation (lavapipe/llvmpipe): its times are CPU-emulated, not a GPU figure"
                    } else {
                        ""
                    }
                )
            }),
        }
    }
}
