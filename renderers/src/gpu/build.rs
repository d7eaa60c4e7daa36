//! `--build gpu`: the paper's hardware table build on wgpu — thickness slices of the 3D
//! pre-integration function (what `preint3d` stores and the `poly*` fits are fitted to)
//! composed slice by slice by *rendering with blending into textures of the table's
//! precision* (f32 → Rgba32Float, f16 → Rgba16Float, u16 and u12 → Rgba16Unorm, u8 →
//! Rgba8Unorm), so every intermediate result is rounded as that render target rounds it.
//!
//! **Recurrence: the doubling build** of `fits::tables::slices` (its module documentation;
//! the same plan step for step, from its own `thinnest` and `split_multiple`):
//! - the first slice `δ` (the thinnest requested thickness, halved until at most
//!   `max(ls)/16`): one fragment per entry integrates `s_i → s_j` over `δ` with the f32
//!   `analytic` (`analytic.wgsl`; the CPU computes this slice by its f64 quadrature);
//! - powers `P_m = E(2^m δ)`: `P_{m+1}(sf, sb) = P_m(sf, sm) ⊕ P_m(sm, sb)`, `sm` the
//!   midpoint, each composition two draws of one full-target triangle (the back part, then
//!   the front part blended over it by the fixed-function premultiplied "over",
//!   `build_compose.wgsl`), the parts linearly interpolated at the off-grid split as the
//!   CPU's `compose` does;
//! - a requested `l = q·δ` composed from the powers of the binary digits of `q`, low bits
//!   at the back, by the generalised rule (unequal parts); a fractional remainder by
//!   `thin_fraction` (`fs_thin`).
//!
//! Differences from the CPU `doubling` build: the first slice by f32 `analytic` (errs
//! below 1e-6, `ANALYTIC_F32_MAX` in `tests/gpu.rs`), f32 arithmetic, every result rounded
//! to the target format (u12 tables are built at 16 bits, Rgba16Unorm being the nearest
//! renderable format, and quantised to 12 bits with the table as every build is). The
//! slices then go through the table method's own quantisation (`--precision`, with
//! normalisation), as the CPU builds' slices do.
//!
//! Timing: GPU timestamps from the beginning of the first pass to the end of the last
//! where the adapter has them ([`GpuBuildStats`]), wall clock otherwise; on lavapipe both
//! are CPU-emulated figures.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use bytemuck::{Pod, Zeroable};
use fits::tables::slices::{BuildReport, Slices, grid_scalar, split_multiple, thinnest};
use fits::{Build, Method, Precision, TableSpec, TransferFunction};
use wgpu::util::DeviceExt;

use super::device::Gpu;
use super::tables::{self, GpuTables, ShaderKind, rgba_format};
use super::{GpuError, GpuTimer};

/// Uniforms of `build_base.wgsl`. Must be kept in sync with `BaseParams` there.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct BaseParams {
    l: f32,
    pad: [f32; 3],
}

/// Uniforms of `build_compose.wgsl`. Must be kept in sync with `ComposeParams` there.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct ComposeParams {
    n: u32,
    frac: f32,
    f: f32,
    pad: f32,
}

/// What the last GPU table build did and took.
#[derive(Clone, Debug)]
pub struct GpuBuildStats {
    /// The passes, first to last, by GPU timestamps (`None` without timestamp queries).
    pub gpu: Option<Duration>,
    /// Submit to slices read back, wall clock (includes the readback and the wait).
    pub wall: Duration,
    /// Encoding, compiling pipelines on first use, uploading, submit and readback: the
    /// whole call, wall clock.
    pub total: Duration,
    /// Render passes drawn (the first slice, compositions, thin fractions).
    pub passes: usize,
    /// Entry compositions (`n²` per composition pass).
    pub blends: usize,
    /// The render target format the slices were composed in.
    pub format: wgpu::TextureFormat,
    /// How [`GpuBuildStats::gpu`] was measured, or why it is absent.
    pub timer: GpuTimer,
    /// True on a CPU-emulated adapter (lavapipe): its times are not GPU figures.
    pub emulated: bool,
}

/// A plane of the build: one of the powers `P_m`, or a scratch plane of a requested slice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Plane {
    Power(usize),
    Scratch(usize),
}

/// One step of the plan.
#[derive(Clone, Copy, Debug)]
enum Op {
    /// The first slice (`P_0`) by the f32 analytic.
    Base,
    /// `out = front ⊕ back` with the split at `frac`.
    Compose {
        front: Plane,
        back: Plane,
        frac: f32,
        out: Plane,
    },
    /// `out = thin_fraction(P_0, f)`.
    Thin { f: f32, out: Plane },
    /// Copy `src` into slice `k` of the readback.
    Copy { src: Plane, k: usize },
}

/// The plan of the doubling build for `ls` (see the module documentation): the ops, the
/// number of powers, and `δ` (`None`: no positive thickness, every slice zero).
fn plan(ls: &[f64]) -> Option<(Vec<Op>, usize, f64)> {
    let delta = thinnest(ls)?;
    let top_q = ls
        .iter()
        .map(|&l| split_multiple(l, delta).0)
        .max()
        .unwrap_or(1);
    let mut ops = vec![Op::Base];
    let mut powers = 1;
    while (1u64 << powers) <= top_q {
        ops.push(Op::Compose {
            front: Plane::Power(powers - 1),
            back: Plane::Power(powers - 1),
            frac: 0.5,
            out: Plane::Power(powers),
        });
        powers += 1;
    }
    for (k, &l) in ls.iter().enumerate() {
        if l <= 0.0 {
            continue;
        }
        let (q, f) = split_multiple(l, delta);
        // From the back (remainder, then low bits) to the front (high bits), as the CPU.
        let mut acc: Option<(Plane, f64)> = None;
        if f > 0.0 {
            ops.push(Op::Thin {
                f: f as f32,
                out: Plane::Scratch(0),
            });
            acc = Some((Plane::Scratch(0), f));
        }
        for m in 0..powers {
            if q & (1u64 << m) == 0 {
                continue;
            }
            let len = (1u64 << m) as f64;
            acc = Some(match acc {
                None => (Plane::Power(m), len),
                Some((back, blen)) => {
                    let out = if back == Plane::Scratch(0) {
                        Plane::Scratch(1)
                    } else {
                        Plane::Scratch(0)
                    };
                    ops.push(Op::Compose {
                        front: Plane::Power(m),
                        back,
                        frac: (len / (len + blen)) as f32,
                        out,
                    });
                    (out, len + blen)
                }
            });
        }
        if let Some((src, _)) = acc {
            ops.push(Op::Copy { src, k });
        }
    }
    Some((ops, powers, delta))
}

/// The build's pipelines for one target format.
struct Pipelines {
    base: wgpu::RenderPipeline,
    compose: wgpu::RenderPipeline,
    thin: wgpu::RenderPipeline,
}

/// Builds thickness slices on the GPU (see the module documentation); holds its
/// pipelines between builds.
pub struct TableBuilder {
    base_layout: wgpu::BindGroupLayout,
    analytic_layout: wgpu::BindGroupLayout,
    compose_layout: wgpu::BindGroupLayout,
    pipelines: HashMap<wgpu::TextureFormat, Pipelines>,
    timestamps: Option<(wgpu::QuerySet, wgpu::Buffer, wgpu::Buffer)>,
    last: Option<GpuBuildStats>,
}

/// The render target format of a build at precision `p`.
pub fn build_format(p: Precision) -> wgpu::TextureFormat {
    rgba_format(p)
}

impl TableBuilder {
    /// Creates the bind group layouts (pipelines are compiled per format on first use).
    pub fn new(gpu: &Gpu) -> Result<Self, GpuError> {
        gpu.scoped("creating the table builder", || {
            let d = &gpu.device;
            let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
                binding,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty,
                count: None,
            };
            let uniform = wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            };
            let texture = wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: false },
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            };
            let base_layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("ptbench build base"),
                entries: &[
                    entry(0, uniform),
                    entry(
                        1,
                        wgpu::BindingType::Buffer {
                            ty: wgpu::BufferBindingType::Storage { read_only: true },
                            has_dynamic_offset: false,
                            min_binding_size: None,
                        },
                    ),
                ],
            });
            let compose_layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("ptbench build compose"),
                entries: &[entry(0, uniform), entry(1, texture), entry(2, texture)],
            });
            let timestamps = gpu.has_timestamps().then(|| {
                (
                    d.create_query_set(&wgpu::QuerySetDescriptor {
                        label: Some("ptbench build timestamps"),
                        ty: wgpu::QueryType::Timestamp,
                        count: 2,
                    }),
                    d.create_buffer(&wgpu::BufferDescriptor {
                        label: Some("ptbench build timestamps resolve"),
                        size: 16,
                        usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                        mapped_at_creation: false,
                    }),
                    d.create_buffer(&wgpu::BufferDescriptor {
                        label: Some("ptbench build timestamps readback"),
                        size: 16,
                        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                        mapped_at_creation: false,
                    }),
                )
            });
            Ok(TableBuilder {
                base_layout,
                analytic_layout: ShaderKind::Analytic.layout(d),
                compose_layout,
                pipelines: HashMap::new(),
                timestamps,
                last: None,
            })
        })
    }

    /// What the last build did and took.
    pub fn last_stats(&self) -> Option<&GpuBuildStats> {
        self.last.as_ref()
    }

    fn make_pipelines(&self, gpu: &Gpu, format: wgpu::TextureFormat) -> Pipelines {
        let d = &gpu.device;
        let base_src = format!(
            "{}\n{}\n{}\n{}\n{}",
            include_str!("shaders/common.wgsl"),
            ShaderKind::Analytic.prelude(),
            ShaderKind::Analytic.source(),
            ShaderKind::Analytic.epilogue(),
            include_str!("shaders/build_base.wgsl")
        );
        let base_module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("ptbench build base"),
            source: wgpu::ShaderSource::Wgsl(base_src.into()),
        });
        let compose_module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("ptbench build compose"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shaders/build_compose.wgsl").into()),
        });
        let over = wgpu::BlendComponent {
            src_factor: wgpu::BlendFactor::One,
            dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
            operation: wgpu::BlendOperation::Add,
        };
        let pipeline = |label,
                        module: &wgpu::ShaderModule,
                        fs: &str,
                        layouts: &[Option<&wgpu::BindGroupLayout>],
                        blend: bool| {
            let layout = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(label),
                bind_group_layouts: layouts,
                immediate_size: 0,
            });
            d.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: wgpu::PrimitiveState::default(),
                depth_stencil: None,
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format,
                        blend: blend.then_some(wgpu::BlendState {
                            color: over,
                            alpha: over,
                        }),
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        Pipelines {
            base: pipeline(
                "ptbench build base",
                &base_module,
                "fs_base",
                &[Some(&self.base_layout), Some(&self.analytic_layout)],
                false,
            ),
            compose: pipeline(
                "ptbench build compose",
                &compose_module,
                "fs_compose",
                &[Some(&self.compose_layout)],
                true,
            ),
            thin: pipeline(
                "ptbench build thin fraction",
                &compose_module,
                "fs_thin",
                &[Some(&self.compose_layout)],
                false,
            ),
        }
    }

    /// The slices of thicknesses `ls` on the `n × n` grid over `tf`'s domain (the layout
    /// of [`Slices`]), composed in render targets of precision `precision`'s format.
    pub fn build_slices(
        &mut self,
        gpu: &Gpu,
        tf: &TransferFunction,
        n: usize,
        ls: &[f64],
        precision: Precision,
    ) -> Result<(Slices, BuildReport), GpuError> {
        let t_call = Instant::now();
        if n < 2 {
            return Err(GpuError::Table(format!(
                "table size {n} is too small; use at least 2 texels per axis"
            )));
        }
        if let Some((k, &l)) = ls
            .iter()
            .enumerate()
            .find(|(_, l)| !(l.is_finite() && **l >= 0.0))
        {
            return Err(GpuError::Table(format!(
                "slice thickness {l} (slice {k}) must be finite and ≥ 0"
            )));
        }
        let format = build_format(precision);
        if format == wgpu::TextureFormat::Rgba16Unorm
            && !gpu
                .features
                .contains(wgpu::Features::TEXTURE_FORMAT_16BIT_NORM)
        {
            return Err(GpuError::MissingFeature {
                adapter: gpu.info.name.clone(),
                feature: "TEXTURE_FORMAT_16BIT_NORM",
                why: "the u16 and u12 GPU table builds blend into Rgba16Unorm targets",
            });
        }
        let n32 = u32::try_from(n).map_err(|_| GpuError::Table(format!("table size {n}")))?;
        gpu.check_texture(
            "GPU table build plane",
            wgpu::TextureDimension::D2,
            [n32, n32, 1],
        )?;
        let (lo, hi) = tf.domain();
        let n2 = n * n;
        let mut data = vec![fits::Rgba::ZERO; n2 * ls.len()];
        let report = |time, blends| BuildReport {
            build: Build::Gpu,
            time,
            entries: n2 * ls.len(),
            exact_calls: 0,
            blends,
            blend_steps: 0,
            error_vs_direct: None,
            cached: false,
        };
        let Some((ops, powers, delta)) = plan(ls) else {
            self.last = None;
            let slices = Slices {
                n,
                s_lo: lo,
                s_hi: hi,
                ls: ls.to_vec(),
                data,
            };
            return Ok((slices, report(t_call.elapsed(), 0)));
        };
        let px = format.block_copy_size(None).unwrap_or(16);
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let row = (n32 * px).div_ceil(align) * align;
        let plane_bytes = row as u64 * n as u64;
        let read_bytes = plane_bytes * ls.len() as u64;
        gpu.check_buffer("GPU table build readback", read_bytes)?;
        if !self.pipelines.contains_key(&format) {
            let p = gpu.scoped("compiling the table build shaders", || {
                Ok(self.make_pipelines(gpu, format))
            })?;
            self.pipelines.insert(format, p);
        }
        let (encoder, readback, passes, blends) = gpu.scoped("encoding the table build", || {
            self.encode(
                gpu,
                tf,
                n32,
                ops.as_slice(),
                powers,
                delta,
                format,
                row,
                plane_bytes,
                read_bytes,
            )
        })?;
        let t_sub = Instant::now();
        let bytes = gpu.scoped("running the table build", || {
            gpu.queue.submit([encoder]);
            super::read_buffer(&gpu.device, &readback)
        })?;
        let gpu_ns = match &self.timestamps {
            Some((_, _, read)) => {
                let q = gpu.scoped("reading the build timestamps", || {
                    super::read_buffer(&gpu.device, read)
                })?;
                let q: &[u64] = bytemuck::cast_slice(&q);
                let period = gpu.queue.get_timestamp_period() as f64;
                Some((q[1].saturating_sub(q[0]) as f64 * period) as u64)
            }
            None => None,
        };
        let wall = t_sub.elapsed();
        for (k, plane) in data.chunks_mut(n2).enumerate() {
            let base = k * plane_bytes as usize;
            for j in 0..n {
                let r = &bytes[base + j * row as usize..];
                for i in 0..n {
                    plane[j * n + i] = decode_texel(format, r, i);
                }
            }
        }
        let gpu_time = gpu_ns.map(Duration::from_nanos);
        self.last = Some(GpuBuildStats {
            gpu: gpu_time,
            wall,
            total: t_call.elapsed(),
            passes,
            blends,
            format,
            timer: if gpu_time.is_some() {
                GpuTimer::Timestamps
            } else {
                GpuTimer::WallClock
            },
            emulated: gpu.is_emulated(),
        });
        let slices = Slices {
            n,
            s_lo: lo,
            s_hi: hi,
            ls: ls.to_vec(),
            data,
        };
        Ok((slices, report(gpu_time.unwrap_or(wall), blends)))
    }

    /// Records the plan's passes and copies; returns the command buffer, the readback
    /// buffer, the passes and the entry compositions.
    #[allow(clippy::too_many_arguments)]
    fn encode(
        &self,
        gpu: &Gpu,
        tf: &TransferFunction,
        n: u32,
        ops: &[Op],
        powers: usize,
        delta: f64,
        format: wgpu::TextureFormat,
        row: u32,
        plane_bytes: u64,
        read_bytes: u64,
    ) -> Result<(wgpu::CommandBuffer, wgpu::Buffer, usize, usize), GpuError> {
        let d = &gpu.device;
        let pipes = &self.pipelines[&format];
        let plane = |label| {
            d.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: n,
                    height: n,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                    | wgpu::TextureUsages::TEXTURE_BINDING
                    | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            })
        };
        let power_tex: Vec<wgpu::Texture> =
            (0..powers).map(|_| plane("ptbench build power")).collect();
        let scratch_tex = [
            plane("ptbench build scratch"),
            plane("ptbench build scratch"),
        ];
        let tex = |p: Plane| match p {
            Plane::Power(m) => &power_tex[m],
            Plane::Scratch(s) => &scratch_tex[s],
        };
        let views: Vec<wgpu::TextureView> = power_tex
            .iter()
            .chain(scratch_tex.iter())
            .map(|t| t.create_view(&Default::default()))
            .collect();
        let view = |p: Plane| match p {
            Plane::Power(m) => &views[m],
            Plane::Scratch(s) => &views[powers + s],
        };
        // The first slice's inputs: the grid scalars (the CPU's, in f64, rounded) and the
        // TF's cells for the analytic shader.
        let grid: Vec<f32> = (0..n as usize)
            .map(|i| grid_scalar(tf.domain().0, tf.domain().1, n as usize, i) as f32)
            .collect();
        let grid_buf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("ptbench build grid"),
            contents: bytemuck::cast_slice(&grid),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let analytic = Method::Analytic(fits::analytic::Analytic::new(tf));
        let cells: GpuTables = tables::upload(
            gpu,
            &self.analytic_layout,
            ShaderKind::Analytic,
            Some(&analytic),
            [0.0; 4],
            None,
            &mut super::uploads::Uploads::default(),
        )?;
        let base_buf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("ptbench build base params"),
            contents: bytemuck::bytes_of(&BaseParams {
                l: delta as f32,
                pad: [0.0; 3],
            }),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let base_bg = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ptbench build base"),
            layout: &self.base_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: base_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: grid_buf.as_entire_binding(),
                },
            ],
        });
        // One uniform block per composition / thin pass, at the device's offset alignment.
        let stride = (std::mem::size_of::<ComposeParams>() as u64)
            .max(gpu.limits.min_uniform_buffer_offset_alignment as u64);
        let mut params = vec![0u8; stride as usize * ops.len()];
        for (k, op) in ops.iter().enumerate() {
            let p = match *op {
                Op::Compose { frac, .. } => ComposeParams {
                    n,
                    frac,
                    f: 0.0,
                    pad: 0.0,
                },
                Op::Thin { f, .. } => ComposeParams {
                    n,
                    frac: 0.0,
                    f,
                    pad: 0.0,
                },
                _ => continue,
            };
            let at = k * stride as usize;
            params[at..at + std::mem::size_of::<ComposeParams>()]
                .copy_from_slice(bytemuck::bytes_of(&p));
        }
        let param_buf = d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("ptbench build compose params"),
            contents: &params,
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let readback = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("ptbench build readback"),
            size: read_bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let draws: Vec<usize> = ops
            .iter()
            .enumerate()
            .filter(|(_, o)| !matches!(o, Op::Copy { .. }))
            .map(|(k, _)| k)
            .collect();
        let (first, last) = (draws[0], *draws.last().expect("the base pass"));
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("ptbench table build"),
        });
        let (mut passes, mut blends) = (0, 0);
        for (k, op) in ops.iter().enumerate() {
            let (out, pipeline, bg, instances) = match *op {
                Op::Copy { src, k: slice } => {
                    enc.copy_texture_to_buffer(
                        tex(src).as_image_copy(),
                        wgpu::TexelCopyBufferInfo {
                            buffer: &readback,
                            layout: wgpu::TexelCopyBufferLayout {
                                offset: slice as u64 * plane_bytes,
                                bytes_per_row: Some(row),
                                rows_per_image: Some(n),
                            },
                        },
                        wgpu::Extent3d {
                            width: n,
                            height: n,
                            depth_or_array_layers: 1,
                        },
                    );
                    continue;
                }
                Op::Base => (Plane::Power(0), &pipes.base, None, 1),
                Op::Compose {
                    front, back, out, ..
                } => (out, &pipes.compose, Some((front, back)), 2),
                Op::Thin { out, .. } => (
                    out,
                    &pipes.thin,
                    Some((Plane::Power(0), Plane::Power(0))),
                    1,
                ),
            };
            let bg = bg.map(|(front, back)| {
                d.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("ptbench build compose"),
                    layout: &self.compose_layout,
                    entries: &[
                        wgpu::BindGroupEntry {
                            binding: 0,
                            resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                                buffer: &param_buf,
                                offset: k as u64 * stride,
                                size: wgpu::BufferSize::new(
                                    std::mem::size_of::<ComposeParams>() as u64
                                ),
                            }),
                        },
                        wgpu::BindGroupEntry {
                            binding: 1,
                            resource: wgpu::BindingResource::TextureView(view(front)),
                        },
                        wgpu::BindGroupEntry {
                            binding: 2,
                            resource: wgpu::BindingResource::TextureView(view(back)),
                        },
                    ],
                })
            });
            let ts = self.timestamps.as_ref().filter(|_| k == first || k == last);
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("ptbench build pass"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: view(out),
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: ts.map(|(q, _, _)| wgpu::RenderPassTimestampWrites {
                    query_set: q,
                    beginning_of_pass_write_index: (k == first).then_some(0),
                    end_of_pass_write_index: (k == last).then_some(1),
                }),
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(pipeline);
            match &bg {
                Some(bg) => pass.set_bind_group(0, bg, &[]),
                None => {
                    pass.set_bind_group(0, &base_bg, &[]);
                    pass.set_bind_group(1, &cells.bind_group, &[]);
                }
            }
            pass.draw(0..3, 0..instances);
            drop(pass);
            passes += 1;
            if instances == 2 {
                blends += (n * n) as usize;
            }
        }
        if let Some((q, resolve, read)) = &self.timestamps {
            enc.resolve_query_set(q, 0..2, resolve, 0);
            enc.copy_buffer_to_buffer(resolve, 0, read, 0, 16);
        }
        Ok((enc.finish(), readback, passes, blends))
    }
}

/// Texel `i` of a row of `format` as f64 RGBA.
fn decode_texel(format: wgpu::TextureFormat, row: &[u8], i: usize) -> fits::Rgba {
    let v: [f32; 4] = match format {
        wgpu::TextureFormat::Rgba8Unorm => {
            let p = &row[i * 4..i * 4 + 4];
            [p[0], p[1], p[2], p[3]].map(|v| v as f32 / 255.0)
        }
        wgpu::TextureFormat::Rgba16Unorm => {
            let p: &[u16] = bytemuck::cast_slice(&row[i * 8..i * 8 + 8]);
            [p[0], p[1], p[2], p[3]].map(|v| v as f32 / 65535.0)
        }
        wgpu::TextureFormat::Rgba16Float => {
            let p: &[u16] = bytemuck::cast_slice(&row[i * 8..i * 8 + 8]);
            [p[0], p[1], p[2], p[3]].map(|v| half::f16::from_bits(v).to_f32())
        }
        _ => {
            let p: &[f32] = bytemuck::cast_slice(&row[i * 16..i * 16 + 16]);
            [p[0], p[1], p[2], p[3]]
        }
    };
    fits::Rgba::from_f32(v)
}

/// Builds method `name` for `tf` under `spec` with its thickness slices from the GPU
/// ([`TableBuilder::build_slices`] at `spec.precision`): `--build gpu`. Methods without
/// built slices are built as by [`Method::build`].
pub fn build_method(
    builder: &mut TableBuilder,
    gpu: &Gpu,
    name: &str,
    tf: &TransferFunction,
    spec: &TableSpec,
) -> Result<Method, GpuError> {
    let mut failure = None;
    let built = Method::build_with_slices(name, tf, spec, &mut |tf, n, ls| {
        builder
            .build_slices(gpu, tf, n, ls, spec.precision)
            .map(|(s, r)| (std::sync::Arc::new(s), r))
            .map_err(|e| {
                let msg = e.to_string();
                failure = Some(e);
                fits::tables::TableError::Unsupported(msg)
            })
    });
    match (built, failure) {
        (_, Some(e)) => Err(e),
        (Ok(m), None) => Ok(m),
        (Err(e), None) => Err(GpuError::Table(e.to_string())),
    }
}
