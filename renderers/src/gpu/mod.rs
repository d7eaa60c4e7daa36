//! Projected tetrahedra on a real graphics API (wgpu, WGSL; issue 11), beside the CPU
//! renderer [`crate::pt`] and in lockstep with it: the same visibility order ([`Order`]),
//! the same culling and classification, the same triangles ([`fans`]), the same tables in
//! their own texel layout ([`tables`]) looked up with the CPU's coordinates and weights,
//! and fixed-function rasterisation with premultiplied "over" blending back to front.
//!
//! ```no_run
//! # use renderers::{camera::Camera, gpu::GpuRenderer, pt::{PtOptions, Shading, centroid_order}};
//! # fn demo(mesh: &renderers::mesh::Mesh, tf: &fits::TransferFunction, m: &fits::Method) -> Result<(), renderers::gpu::GpuError> {
//! let b = mesh.bounds();
//! let cam = Camera::framing(b.min.into(), b.max.into(), 128, 96).unwrap();
//! let order = centroid_order(mesh, &cam);
//! let mut gpu = GpuRenderer::new()?; // a clear error where no Vulkan adapter exists
//! let (img, stats) = gpu.render(mesh, tf, &cam, &order, &Shading::Segment(m), &PtOptions::default())?;
//! # let _ = (img, stats); Ok(()) }
//! ```
//!
//! Per frame: the fans are written into one vertex buffer in visibility order by a compute
//! pass (`shaders/project.wgsl`, twin of [`fans::write_fans`], which is the fallback), drawn in one render
//! pass into an RGBA target of the framebuffer's format (Rgba32Float, Rgba16Float for
//! `--framebuffer f16`, Rgba8Unorm for `u8`: rounded by the blending hardware) plus an
//! R8Unorm coverage target, with GPU timestamps around the pass where the adapter has
//! them and an occlusion query counting the fragments, then read back. The cells cut by
//! the near plane (the eye plane, where the reference's rays start) are drawn as on the
//! CPU (`pt::near`): in their place in the order, each a quad over its pixel
//! box whose fragments intersect the pixel's ray with the cell ([`fans`]); the cells
//! behind the eye plane are culled. [`PtStats::near_clipped`] counts them.
//!
//! Between frames only what changed is uploaded again ([`uploads`]: e.g. after a TF change
//! the TF-dependent tables and cells, not the Ψ / `1 − exp` tables, the mesh or the
//! order); [`GpuStats::uploads`] says what was. `--build gpu` tables are built on the
//! device by blending ([`build`], [`GpuRenderer::build_method`]).
//!
//! Every wgpu call runs inside error scopes ([`device::Gpu::scoped`]), so a validation or
//! out-of-memory error is a [`GpuError`], never a panic.

pub mod analytic;
pub mod build;
pub mod device;
pub mod fans;
pub mod filter_probe;
pub mod partial;
pub mod tables;
pub mod uploads;

/// The wgpu version this renderer is built against (for callers that inspect limits).
pub use wgpu;

use std::collections::HashMap;
use std::time::{Duration, Instant};

use bytemuck::{Pod, Zeroable};
use fits::{Method, TransferFunction};

use crate::camera::{Camera, Projection};
use crate::image::Image;
use crate::mesh::Mesh;
use crate::pt::{Framebuffer, Interp, Order, PtOptions, PtStats, Shading};
use device::Gpu;
use fans::{AttrKind, GpuVertex, NearCells, ProjectJob, Projector, VERTS_PER_TET, write_fans};
use tables::{GpuTables, ShaderKind};
use uploads::Uploads;

/// Why the GPU renderer could not run.
#[derive(thiserror::Error, Debug)]
#[non_exhaustive]
pub enum GpuError {
    /// No Vulkan adapter.
    #[error("no GPU adapter: {0}; {hint}", hint = device::INSTALL_HINT)]
    NoAdapter(String),
    /// The adapter lacks a feature the renderer needs.
    #[error("GPU adapter '{adapter}' lacks {feature}, needed because {why}")]
    MissingFeature {
        /// Adapter name.
        adapter: String,
        /// The wgpu feature.
        feature: &'static str,
        /// What needs it.
        why: &'static str,
    },
    /// The device could not be opened.
    #[error("cannot open a device on GPU adapter '{adapter}': {reason}")]
    Device {
        /// Adapter name.
        adapter: String,
        /// wgpu's reason.
        reason: String,
    },
    /// A resource beyond the device's limits.
    #[error(
        "{what}: {got} exceeds the device limit {limit} = {max}; use smaller tables (--n-scalar, --n-thickness) or a smaller image"
    )]
    TooLarge {
        /// The resource.
        what: String,
        /// The wgpu limit's name.
        limit: &'static str,
        /// Its value.
        max: u64,
        /// What was asked for.
        got: u64,
    },
    /// A method the GPU renderer has no shader for.
    #[error(
        "method '{0}' has no GPU shader yet; GPU methods: stein, poly0..poly4, preint3d, analytic (f32), partial (f32), vertex-linear (use --device cpu for it)"
    )]
    Unsupported(String),
    /// [`PtOptions::front_to_back`], which only the CPU renderer does.
    #[error(
        "front-to-back compositing is the CPU renderer's (the GPU blends back to front with fixed-function over); use --device cpu for it"
    )]
    FrontToBack,
    /// wgpu reported an error (validation, out of memory, internal) inside an operation.
    #[error("GPU error during {what}: {message}")]
    Api {
        /// The operation.
        what: String,
        /// wgpu's message.
        message: String,
    },
    /// The GPU table build (`--build gpu`) refused its inputs, or the table method built
    /// from its slices failed.
    #[error("GPU table build: {0}")]
    Table(String),
    /// Reading results back failed.
    #[error("GPU readback failed: {0}")]
    Readback(String),
    /// An inconsistency inside the renderer (a bug).
    #[error("GPU renderer internal error: {0}")]
    Internal(String),
}

/// How the GPU pass times were measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GpuTimer {
    /// GPU timestamp queries around the pass.
    Timestamps,
    /// Wall clock around submit and wait (the adapter has no timestamp queries).
    WallClock,
}

/// Where the fans (the vertex buffer) are written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FanPath {
    /// By the compute shader `project.wgsl` (f32), the default; `vertex-linear` and meshes
    /// whose vertex buffer exceeds `max_storage_buffer_binding_size` use [`FanPath::Cpu`].
    Compute,
    /// By the CPU ([`fans::write_fans`], f64 classification, then uploaded).
    Cpu,
}

/// How the table methods filter their textures (`stein`'s 1D table, `poly*`, `preint3d`
/// and `partial`'s Ψ table).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Filter {
    /// `textureLoad` and the CPU's weights in the shader: the CPU lookup itself (default).
    Shader,
    /// The sampler's hardware linear filtering (its weights' precision is the hardware's:
    /// measured against the CPU in `tests/gpu.rs`).
    Hardware,
}

/// What a GPU render did and what each part took.
#[derive(Clone, Debug)]
pub struct GpuStats {
    /// The counts of the CPU renderer (`project` = writing the fans: the compute pass by
    /// [`GpuStats::timer`], or the CPU's time; `bin` = uploading the fans or the compute
    /// pass's inputs; `raster` = the draw pass by [`GpuStats::timer`]; `fragments` from an
    /// occlusion query).
    pub pt: PtStats,
    /// Where the fans were written.
    pub fans: FanPath,
    /// The draw pass (rasterisation, shading, blending) by [`GpuStats::timer`].
    pub draw: Duration,
    /// Submit to results read back, wall clock (the draw, the copies, the wait).
    pub submit_wall: Duration,
    /// Uploading the method's tables, when this render did (`None`: cached from an earlier
    /// render with the same tables).
    pub table_upload: Option<Duration>,
    /// Bytes of the method's textures on the device.
    pub table_bytes: u64,
    /// What this render uploaded from the CPU (fans or the compute pass's inputs, tables,
    /// uniforms), only what changed since the last render ([`uploads`]).
    pub uploads: Uploads,
    /// How [`GpuStats::draw`] was measured.
    pub timer: GpuTimer,
    /// True on a CPU-emulated adapter (lavapipe): its times are not GPU figures.
    pub emulated: bool,
    /// The adapter, for reports.
    pub adapter: String,
}

/// Uniforms of `pt.wgsl`. Must be kept in sync with `Frame` there.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct FrameParams {
    width: f32,
    height: f32,
    half_tan: f32,
    aspect: f32,
    /// The camera's axes, for the rays of the near-plane cells (`Camera::ray_at`).
    forward: [f32; 4],
    right: [f32; 4],
    up: [f32; 4],
    /// tan(fov/2), or half the orthographic height.
    half: f32,
    perspective: u32,
    pad: [u32; 2],
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct PipelineKey {
    kind: ShaderKind,
    attr: AttrKind,
    format: wgpu::TextureFormat,
}

/// Render targets and readback buffers of one size and format.
struct Targets {
    size: (u32, u32),
    format: wgpu::TextureFormat,
    color: wgpu::Texture,
    cover: wgpu::Texture,
    color_read: wgpu::Buffer,
    cover_read: wgpu::Buffer,
    color_row: u32,
    cover_row: u32,
}

/// Identity of a method's tables, so that repeated renders with the same method do not
/// re-upload them: the method's address, its kind and sizes, and a sample of its texels.
#[derive(Clone, Debug, PartialEq)]
struct TableKey {
    addr: usize,
    kind: ShaderKind,
    fingerprint: Vec<u32>,
    color: [u32; 4],
}

/// The wgpu projected-tetrahedra renderer: a device and the state reused between frames
/// (pipelines, targets, the vertex buffer, the last method's tables).
pub struct GpuRenderer {
    gpu: Gpu,
    frame_layout: wgpu::BindGroupLayout,
    method_layouts: HashMap<ShaderKind, wgpu::BindGroupLayout>,
    pipelines: HashMap<PipelineKey, wgpu::RenderPipeline>,
    targets: Option<Targets>,
    tables: Option<(TableKey, GpuTables)>,
    vertex_buf: Option<wgpu::Buffer>,
    frame_buf: wgpu::Buffer,
    timestamps: Option<wgpu::QuerySet>,
    occlusion: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    resolve_read: wgpu::Buffer,
    verts: Vec<GpuVertex>,
    projector: Option<Projector>,
    fan_path: FanPath,
    filter: Filter,
    builder: Option<build::TableBuilder>,
    /// Hash of the frame uniforms on the device.
    frame_hash: Option<u64>,
    /// Hash of the CPU-written fans in the vertex buffer (`None` after the compute pass
    /// wrote it or after it was reallocated).
    vertex_hash: Option<u64>,
    /// The near-plane cells the CPU path found (points, tetrahedra), reused while unchanged.
    near: NearCells,
    near_slots: [uploads::BufferSlot; 2],
}

/// Label of the frame uniforms in [`Uploads`].
pub const FRAME_PARAMS: &str = "ptbench frame params";
/// Label of the CPU-written fans in [`Uploads`].
pub const CPU_FANS: &str = "ptbench fans (written by the CPU)";
/// Label of the CPU path's near-plane cells' points in [`Uploads`].
pub const CPU_NEAR_POINTS: &str = "ptbench near-plane cells' points (written by the CPU)";
/// Label of the CPU path's near-plane cells' tetrahedra in [`Uploads`].
pub const CPU_NEAR_TETS: &str = "ptbench near-plane cells' tetrahedra (written by the CPU)";

/// Offset of the occlusion result in the resolve buffer (query resolves need 256-byte
/// aligned offsets).
const OCCLUSION_OFFSET: u64 = 256;

impl GpuRenderer {
    /// Opens the first Vulkan adapter (see [`device::Gpu::open`]).
    pub fn new() -> Result<GpuRenderer, GpuError> {
        let gpu = Gpu::open()?;
        gpu.scoped("creating the renderer", || {
            let d = &gpu.device;
            let frame_layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("ptbench frame"),
                entries: &[
                    wgpu::BindGroupLayoutEntry {
                        binding: 0,
                        visibility: wgpu::ShaderStages::FRAGMENT,
                        ty: wgpu::BindingType::Buffer {
                            ty: wgpu::BufferBindingType::Uniform,
                            has_dynamic_offset: false,
                            min_binding_size: None,
                        },
                        count: None,
                    },
                    // The near-plane cells' points and tetrahedra.
                    near_entry(1),
                    near_entry(2),
                ],
            });
            let frame_buf = d.create_buffer(&wgpu::BufferDescriptor {
                label: Some("ptbench frame params"),
                size: std::mem::size_of::<FrameParams>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let timestamps = gpu.has_timestamps().then(|| {
                d.create_query_set(&wgpu::QuerySetDescriptor {
                    label: Some("ptbench timestamps"),
                    ty: wgpu::QueryType::Timestamp,
                    count: 4,
                })
            });
            let occlusion = d.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("ptbench fragments"),
                ty: wgpu::QueryType::Occlusion,
                count: 1,
            });
            let resolve = d.create_buffer(&wgpu::BufferDescriptor {
                label: Some("ptbench query resolve"),
                size: OCCLUSION_OFFSET + 8,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            let resolve_read = d.create_buffer(&wgpu::BufferDescriptor {
                label: Some("ptbench query readback"),
                size: OCCLUSION_OFFSET + 8,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            Ok((
                frame_layout,
                frame_buf,
                timestamps,
                occlusion,
                resolve,
                resolve_read,
            ))
        })
        .map(
            |(frame_layout, frame_buf, timestamps, occlusion, resolve, resolve_read)| GpuRenderer {
                gpu,
                frame_layout,
                method_layouts: HashMap::new(),
                pipelines: HashMap::new(),
                targets: None,
                tables: None,
                vertex_buf: None,
                frame_buf,
                timestamps,
                occlusion,
                resolve,
                resolve_read,
                verts: Vec::new(),
                projector: None,
                fan_path: FanPath::Compute,
                filter: Filter::Shader,
                builder: None,
                frame_hash: None,
                vertex_hash: None,
                near: NearCells::default(),
                near_slots: Default::default(),
            },
        )
    }

    /// The adapter, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) (Cpu, llvmpipe Mesa 22.3.6)`.
    pub fn adapter(&self) -> String {
        self.gpu.describe()
    }

    /// True on a CPU-emulated adapter (lavapipe): its frame times are not GPU figures.
    pub fn is_emulated(&self) -> bool {
        self.gpu.is_emulated()
    }

    /// Builds method `name` with `--build gpu` ([`build`]: the doubling build composed by
    /// blending into textures of `spec.precision`'s format); methods without built slices
    /// are built as by [`Method::build`].
    pub fn build_method(
        &mut self,
        name: &str,
        tf: &TransferFunction,
        spec: &fits::TableSpec,
    ) -> Result<Method, GpuError> {
        self.ensure_builder()?;
        let builder = self.builder.as_mut().expect("created above");
        build::build_method(builder, &self.gpu, name, tf, spec)
    }

    /// Thickness slices `ls` on the `n × n` grid over `tf`'s domain by the GPU build at
    /// `precision`'s format ([`build::TableBuilder::build_slices`]).
    pub fn build_slices(
        &mut self,
        tf: &TransferFunction,
        n: usize,
        ls: &[f64],
        precision: fits::Precision,
    ) -> Result<(fits::tables::Slices, fits::tables::BuildReport), GpuError> {
        self.ensure_builder()?;
        let builder = self.builder.as_mut().expect("created above");
        builder.build_slices(&self.gpu, tf, n, ls, precision)
    }

    /// What the last GPU table build did and took.
    pub fn last_build(&self) -> Option<&build::GpuBuildStats> {
        self.builder.as_ref().and_then(|b| b.last_stats())
    }

    fn ensure_builder(&mut self) -> Result<(), GpuError> {
        if self.builder.is_none() {
            self.builder = Some(build::TableBuilder::new(&self.gpu)?);
        }
        Ok(())
    }

    /// Chooses how `poly*` and `preint3d` tables are filtered ([`Filter::Shader`] by default).
    pub fn set_filter(&mut self, filter: Filter) {
        self.filter = filter;
    }

    /// Chooses where the fans are written ([`FanPath::Compute`] by default).
    pub fn set_fan_path(&mut self, path: FanPath) {
        self.fan_path = path;
    }

    /// Renders as [`crate::pt::render`] does: `mesh` with scalars `mesh.scalar()` through
    /// `cam`, the tetrahedra of `order` back to front, shaded by `shading` (`tf` for
    /// culling). Methods without a GPU shader (`exact`, `adaptive`) give
    /// [`GpuError::Unsupported`], and [`PtOptions::front_to_back`] [`GpuError::FrontToBack`].
    pub fn render(
        &mut self,
        mesh: &Mesh,
        tf: &TransferFunction,
        cam: &Camera,
        order: &Order,
        shading: &Shading,
        opts: &PtOptions,
    ) -> Result<(Image, GpuStats), GpuError> {
        if opts.front_to_back {
            return Err(GpuError::FrontToBack);
        }
        let (kind, method, color) = match shading {
            Shading::Segment(m) => (shader_of(m, self.filter)?, Some(*m), [0.0; 4]),
            // vertex-linear's colours are in the vertices; its method's shader (the f32
            // twin) shades the near-plane cells, as the CPU uses the method there.
            Shading::VertexLinear(m) => match shader_of(m, Filter::Shader) {
                Ok(k) => (k, Some(*m), [0.0; 4]),
                Err(_) => (ShaderKind::Constant, None, [0.0; 4]),
            },
            Shading::Constant(c) => (ShaderKind::Constant, None, *c),
        };
        let perspective = matches!(cam.projection, Projection::Perspective { .. });
        let attr = match shading {
            Shading::VertexLinear(_) => AttrKind::Rgba,
            _ if perspective && opts.interp == Interp::Perspective => AttrKind::Perspective,
            _ => AttrKind::Screen,
        };
        let format = match opts.framebuffer {
            Framebuffer::F32 => wgpu::TextureFormat::Rgba32Float,
            Framebuffer::F16 => wgpu::TextureFormat::Rgba16Float,
            Framebuffer::U8 => wgpu::TextureFormat::Rgba8Unorm,
        };
        let (w, h) = (cam.width, cam.height);
        for (what, v) in [("image width", w), ("image height", h)] {
            if v > self.gpu.limits.max_texture_dimension_2d {
                return Err(GpuError::TooLarge {
                    what: what.into(),
                    limit: "max_texture_dimension_2d",
                    max: self.gpu.limits.max_texture_dimension_2d as u64,
                    got: v as u64,
                });
            }
        }

        let mut pt = PtStats {
            tets: mesh.tets().len(),
            ..PtStats::default()
        };
        let n_tets = order.tets.len() as u64;
        let compute_bytes = n_tets * VERTS_PER_TET * std::mem::size_of::<GpuVertex>() as u64;
        let compute = self.fan_path == FanPath::Compute
            && attr != AttrKind::Rgba
            && compute_bytes <= self.gpu.limits.max_storage_buffer_binding_size
            && n_tets.div_ceil(64).div_ceil(65535)
                <= self.gpu.limits.max_compute_workgroups_per_dimension as u64;
        let mut verts = std::mem::take(&mut self.verts);
        let mut near = std::mem::take(&mut self.near);
        let input = if compute {
            FanInput::Compute {
                mesh,
                tf,
                order: &order.tets,
                n_verts: (n_tets * VERTS_PER_TET) as u32,
            }
        } else {
            let t0 = Instant::now();
            write_fans(
                mesh,
                tf,
                cam,
                &order.tets,
                attr,
                shading,
                &mut pt,
                &mut verts,
                &mut near,
            );
            pt.project = t0.elapsed();
            if let (Shading::VertexLinear(_), ShaderKind::Constant, false) =
                (shading, kind, near.tets.is_empty())
            {
                self.verts = verts;
                self.near = near;
                return Err(GpuError::Unsupported(
                    "vertex-linear's own method (it shades the cells cut by the near plane)".into(),
                ));
            }
            FanInput::Cpu(&verts, &near)
        };
        let result = self.frame(kind, attr, format, method, color, tf, cam, input, pt);
        self.verts = verts;
        self.near = near;
        result
    }

    #[allow(clippy::too_many_arguments)]
    fn frame(
        &mut self,
        kind: ShaderKind,
        attr: AttrKind,
        format: wgpu::TextureFormat,
        method: Option<&Method>,
        color: [f32; 4],
        tf: &TransferFunction,
        cam: &Camera,
        input: FanInput,
        mut pt: PtStats,
    ) -> Result<(Image, GpuStats), GpuError> {
        let vbytes = match input {
            FanInput::Cpu(v, _) => std::mem::size_of_val(v) as u64,
            FanInput::Compute { n_verts, .. } => {
                n_verts as u64 * std::mem::size_of::<GpuVertex>() as u64
            }
        };
        self.gpu.check_buffer("vertex buffer of the fans", vbytes)?;
        if matches!(input, FanInput::Compute { .. }) && self.projector.is_none() {
            let p = self.gpu.scoped("compiling the projection shader", || {
                Ok(Projector::new(&self.gpu.device))
            })?;
            self.projector = Some(p);
        }
        // Resources that persist between frames, each created inside its own scope.
        if !self.method_layouts.contains_key(&kind) {
            let l = self.gpu.scoped("creating a bind group layout", || {
                Ok(kind.layout(&self.gpu.device))
            })?;
            self.method_layouts.insert(kind, l);
        }
        let key = PipelineKey { kind, attr, format };
        if !self.pipelines.contains_key(&key) {
            let p = self
                .gpu
                .scoped("compiling the shaders", || Ok(self.make_pipeline(key)))?;
            self.pipelines.insert(key, p);
        }
        let tkey = table_key(kind, method, color, tf);
        let mut table_upload = None;
        let mut up = Uploads::default();
        if self.tables.as_ref().map(|t| &t.0) != Some(&tkey) {
            // The previous tables lend the resources whose contents are unchanged.
            let prev = self.tables.take().map(|t| t.1);
            let t0 = Instant::now();
            let layout = &self.method_layouts[&kind];
            let t = self.gpu.scoped("uploading the tables", || {
                tables::upload(
                    &self.gpu,
                    layout,
                    kind,
                    method,
                    color,
                    prev.as_ref(),
                    &mut up,
                )
            })?;
            table_upload = Some(t0.elapsed());
            self.tables = Some((tkey, t));
        }
        let (w, h) = (cam.width, cam.height);
        if self
            .targets
            .as_ref()
            .is_none_or(|t| t.size != (w, h) || t.format != format)
        {
            self.targets = None;
            let t = self.gpu.scoped("creating the render targets", || {
                Ok(self.make_targets(w, h, format))
            })?;
            self.targets = Some(t);
        }
        let t_up = Instant::now();
        if self.vertex_buf.as_ref().is_none_or(|b| b.size() < vbytes) {
            self.vertex_buf = None;
            let size = vbytes.max(1 << 16).next_power_of_two();
            self.gpu.check_buffer("vertex buffer of the fans", size)?;
            let b = self.gpu.scoped("allocating the vertex buffer", || {
                Ok(self.gpu.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("ptbench fans"),
                    size,
                    usage: wgpu::BufferUsages::VERTEX
                        | wgpu::BufferUsages::STORAGE
                        | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                }))
            })?;
            self.vertex_buf = Some(b);
            self.vertex_hash = None;
        }
        let (half, perspective) = match cam.projection {
            Projection::Perspective { fov_deg } => ((0.5 * fov_deg.to_radians()).tan(), 1),
            Projection::Orthographic { height } => (0.5 * height, 0),
        };
        let v4 = |v: glam::DVec3| [v.x as f32, v.y as f32, v.z as f32, 0.0];
        let frame = FrameParams {
            width: w as f32,
            height: h as f32,
            half_tan: if perspective == 1 { half as f32 } else { 0.0 },
            aspect: w as f32 / h as f32,
            forward: v4(cam.forward),
            right: v4(cam.right),
            up: v4(cam.up),
            half: half as f32,
            perspective,
            pad: [0; 2],
        };
        let vb = self.vertex_buf.as_ref().expect("allocated above");
        let (job, n_verts, near_bufs) = self.gpu.scoped("uploading the fans", || {
            let fp = bytemuck::bytes_of(&frame);
            let fh = uploads::content_hash(fp);
            if self.frame_hash != Some(fh) {
                self.gpu.queue.write_buffer(&self.frame_buf, 0, fp);
                up.add(FRAME_PARAMS, fp.len() as u64);
                self.frame_hash = Some(fh);
            }
            Ok(match input {
                FanInput::Cpu(verts, near) => {
                    // The same fans as the buffer holds (e.g. after a TF change that
                    // culls the same cells) are not written again.
                    let bytes: &[u8] = bytemuck::cast_slice(verts);
                    let h = uploads::content_hash(bytes);
                    if vbytes > 0 && self.vertex_hash != Some(h) {
                        self.gpu.queue.write_buffer(vb, 0, bytes);
                        up.add(CPU_FANS, vbytes);
                    }
                    self.vertex_hash = Some(h);
                    // Storage buffers may not be empty: one unused entry where no cell is cut.
                    let (pts, tets): (&[u8], &[u8]) = if near.tets.is_empty() {
                        (&[0; 16], &[0; 16])
                    } else {
                        (
                            bytemuck::cast_slice(&near.points),
                            bytemuck::cast_slice(&near.tets),
                        )
                    };
                    let st = wgpu::BufferUsages::STORAGE;
                    let [ps, ts] = &mut self.near_slots;
                    let d = &self.gpu.device;
                    let near_bufs = [
                        uploads::cached_buffer(d, ps, CPU_NEAR_POINTS, pts, st, &mut up),
                        uploads::cached_buffer(d, ts, CPU_NEAR_TETS, tets, st, &mut up),
                    ];
                    (None, verts.len() as u32, near_bufs)
                }
                FanInput::Compute {
                    mesh,
                    tf,
                    order,
                    n_verts,
                } => {
                    // The compute pass overwrites the vertex buffer.
                    self.vertex_hash = None;
                    let p = self.projector.as_mut().expect("compiled above");
                    let job = p.job(
                        &self.gpu.device,
                        &self.gpu.queue,
                        mesh,
                        tf,
                        cam,
                        order,
                        attr,
                        vb,
                        &mut up,
                    );
                    // The fragment shader reads the near-plane cells from the mesh itself.
                    let near_bufs = job.points_and_tets();
                    (Some(job), n_verts, near_bufs)
                }
            })
        })?;
        pt.bin = t_up.elapsed();

        let t_sub = Instant::now();
        let (img, fragments, gpu_ns, counts) = self.gpu.scoped("drawing", || {
            self.draw(key, n_verts, job.as_ref(), &near_bufs)
        })?;
        let submit_wall = t_sub.elapsed();
        pt.fragments = fragments;
        let (draw, timer) = match gpu_ns {
            Some((ns, _)) => (Duration::from_nanos(ns), GpuTimer::Timestamps),
            None => (submit_wall, GpuTimer::WallClock),
        };
        pt.raster = draw;
        let fans = if let Some(c) = counts {
            pt.culled_invisible = c[0] as usize;
            pt.culled_offscreen = c[1] as usize;
            pt.class1 = c[2] as usize;
            pt.class2 = c[3] as usize;
            pt.degenerate = c[4] as usize;
            pt.triangles = c[5] as usize;
            pt.near_clipped = c[6] as usize;
            pt.far_cells = c[7] as usize;
            pt.project = gpu_ns.map_or(Duration::ZERO, |(_, p)| Duration::from_nanos(p));
            FanPath::Compute
        } else {
            FanPath::Cpu
        };
        Ok((
            img,
            GpuStats {
                pt,
                fans,
                draw,
                submit_wall,
                table_upload,
                table_bytes: self.tables.as_ref().map_or(0, |t| t.1.bytes),
                uploads: up,
                timer,
                emulated: self.gpu.is_emulated(),
                adapter: self.gpu.describe(),
            },
        ))
    }

    fn make_pipeline(&self, key: PipelineKey) -> wgpu::RenderPipeline {
        let d = &self.gpu.device;
        let attr_code = match key.attr {
            AttrKind::Screen => 0,
            AttrKind::Perspective => 1,
            AttrKind::Rgba => 2,
        };
        let src = format!(
            "const ATTR: u32 = {attr_code}u;\n{}\n{}\n{}\n{}\n{}",
            include_str!("shaders/common.wgsl"),
            key.kind.prelude(),
            key.kind.source(),
            key.kind.epilogue(),
            include_str!("shaders/pt.wgsl")
        );
        let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("ptbench pt"),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        let layout = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("ptbench pt"),
            bind_group_layouts: &[
                Some(&self.frame_layout),
                Some(&self.method_layouts[&key.kind]),
            ],
            immediate_size: 0,
        });
        let over = wgpu::BlendComponent {
            src_factor: wgpu::BlendFactor::One,
            dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
            operation: wgpu::BlendOperation::Add,
        };
        let attrs = wgpu::vertex_attr_array![0 => Float32x2, 1 => Float32x4, 2 => Uint32];
        d.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("ptbench pt"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<GpuVertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &attrs,
                })],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[
                    Some(wgpu::ColorTargetState {
                        format: key.format,
                        blend: Some(wgpu::BlendState {
                            color: over,
                            alpha: over,
                        }),
                        write_mask: wgpu::ColorWrites::ALL,
                    }),
                    Some(wgpu::ColorTargetState {
                        format: wgpu::TextureFormat::R8Unorm,
                        blend: None,
                        write_mask: wgpu::ColorWrites::ALL,
                    }),
                ],
            }),
            multiview_mask: None,
            cache: None,
        })
    }

    fn make_targets(&self, w: u32, h: u32, format: wgpu::TextureFormat) -> Targets {
        let d = &self.gpu.device;
        let tex = |label, format| {
            d.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            })
        };
        let px = format.block_copy_size(None).unwrap_or(16);
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let color_row = (w * px).div_ceil(align) * align;
        let cover_row = w.div_ceil(align) * align;
        let buf = |label, size| {
            d.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        Targets {
            size: (w, h),
            format,
            color: tex("ptbench image", format),
            cover: tex("ptbench coverage", wgpu::TextureFormat::R8Unorm),
            color_read: buf("ptbench image readback", (color_row * h) as u64),
            cover_read: buf("ptbench coverage readback", (cover_row * h) as u64),
            color_row,
            cover_row,
        }
    }

    /// Encodes the pass, submits it, waits and reads the image, the fragment count and the
    /// pass time back.
    fn draw(
        &self,
        key: PipelineKey,
        n_verts: u32,
        job: Option<&ProjectJob>,
        near: &[wgpu::Buffer; 2],
    ) -> Result<Draw, GpuError> {
        let d = &self.gpu.device;
        let t = self.targets.as_ref().expect("targets created");
        let tables = &self.tables.as_ref().expect("tables uploaded").1;
        let frame_bg = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ptbench frame"),
            layout: &self.frame_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.frame_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: near[0].as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: near[1].as_entire_binding(),
                },
            ],
        });
        let cview = t.color.create_view(&Default::default());
        let vview = t.cover.create_view(&Default::default());
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("ptbench frame"),
        });
        let projector = self.projector.as_ref();
        if let (Some(job), Some(p)) = (job, projector) {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("ptbench project"),
                timestamp_writes: self.timestamps.as_ref().map(|q| {
                    wgpu::ComputePassTimestampWrites {
                        query_set: q,
                        beginning_of_pass_write_index: Some(2),
                        end_of_pass_write_index: Some(3),
                    }
                }),
            });
            pass.set_pipeline(p.pipeline());
            pass.set_bind_group(0, &job.bind_group, &[]);
            pass.dispatch_workgroups(job.workgroups.0, job.workgroups.1, 1);
        }
        {
            let clear = wgpu::Operations {
                load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                store: wgpu::StoreOp::Store,
            };
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("ptbench draw"),
                color_attachments: &[
                    Some(wgpu::RenderPassColorAttachment {
                        view: &cview,
                        depth_slice: None,
                        resolve_target: None,
                        ops: clear,
                    }),
                    Some(wgpu::RenderPassColorAttachment {
                        view: &vview,
                        depth_slice: None,
                        resolve_target: None,
                        ops: clear,
                    }),
                ],
                depth_stencil_attachment: None,
                timestamp_writes: self.timestamps.as_ref().map(|q| {
                    wgpu::RenderPassTimestampWrites {
                        query_set: q,
                        beginning_of_pass_write_index: Some(0),
                        end_of_pass_write_index: Some(1),
                    }
                }),
                occlusion_query_set: Some(&self.occlusion),
                multiview_mask: None,
            });
            pass.set_pipeline(&self.pipelines[&key]);
            pass.set_bind_group(0, &frame_bg, &[]);
            pass.set_bind_group(1, &tables.bind_group, &[]);
            pass.set_vertex_buffer(0, self.vertex_buf.as_ref().expect("allocated").slice(..));
            pass.begin_occlusion_query(0);
            if n_verts > 0 {
                pass.draw(0..n_verts, 0..1);
            }
            pass.end_occlusion_query();
        }
        if let Some(q) = &self.timestamps {
            let n = if job.is_some() { 4 } else { 2 };
            enc.resolve_query_set(q, 0..n, &self.resolve, 0);
        }
        if let (Some(_), Some(p)) = (job, projector) {
            enc.copy_buffer_to_buffer(&p.counts, 0, &p.counts_read, 0, 32);
        }
        enc.resolve_query_set(&self.occlusion, 0..1, &self.resolve, OCCLUSION_OFFSET);
        enc.copy_buffer_to_buffer(
            &self.resolve,
            0,
            &self.resolve_read,
            0,
            OCCLUSION_OFFSET + 8,
        );
        let (w, h) = t.size;
        let extent = wgpu::Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: 1,
        };
        for (tex, buf, row) in [
            (&t.color, &t.color_read, t.color_row),
            (&t.cover, &t.cover_read, t.cover_row),
        ] {
            enc.copy_texture_to_buffer(
                tex.as_image_copy(),
                wgpu::TexelCopyBufferInfo {
                    buffer: buf,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(row),
                        rows_per_image: Some(h),
                    },
                },
                extent,
            );
        }
        self.gpu.queue.submit([enc.finish()]);
        let color = read_buffer(d, &t.color_read)?;
        let cover = read_buffer(d, &t.cover_read)?;
        let queries = read_buffer(d, &self.resolve_read)?;
        let counts = match (job, projector) {
            (Some(_), Some(p)) => {
                let c = read_buffer(d, &p.counts_read)?;
                let c: &[u32] = bytemuck::cast_slice(&c);
                Some([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]])
            }
            _ => None,
        };
        let (w, h) = (w as usize, h as usize);
        let mut img = Image::new(w, h);
        for y in 0..h {
            let row = &color[y * t.color_row as usize..];
            for x in 0..w {
                img.data[y * w + x] = match t.format {
                    wgpu::TextureFormat::Rgba8Unorm => {
                        let p = &row[x * 4..x * 4 + 4];
                        [p[0], p[1], p[2], p[3]].map(|v| v as f32 / 255.0)
                    }
                    wgpu::TextureFormat::Rgba16Float => {
                        let p: &[u16] = bytemuck::cast_slice(&row[x * 8..x * 8 + 8]);
                        [p[0], p[1], p[2], p[3]].map(|v| half::f16::from_bits(v).to_f32())
                    }
                    _ => {
                        let p: &[f32] = bytemuck::cast_slice(&row[x * 16..x * 16 + 16]);
                        [p[0], p[1], p[2], p[3]]
                    }
                };
            }
        }
        let cov: Vec<f32> = (0..w * h)
            .map(|k| {
                let (y, x) = (k / w, k % w);
                if cover[y * t.cover_row as usize + x] > 0 {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        img.coverage = Some(cov);
        let q: &[u64] = bytemuck::cast_slice(&queries);
        let fragments = q[OCCLUSION_OFFSET as usize / 8];
        let ns = self.timestamps.as_ref().map(|_| {
            let period = self.gpu.queue.get_timestamp_period() as f64;
            let span = |a: usize, b: usize| (q[b].saturating_sub(q[a]) as f64 * period) as u64;
            (span(0, 1), if job.is_some() { span(2, 3) } else { 0 })
        });
        Ok((img, fragments, ns, counts))
    }
}

/// What [`GpuRenderer::draw`] reads back: the image, the fragment count, the draw and
/// projection pass times in ns (with timestamps), the projection's counts.
type Draw = (Image, u64, Option<(u64, u64)>, Option<[u32; 8]>);

/// Where a frame's fans come from.
#[derive(Clone, Copy)]
enum FanInput<'a> {
    /// Written by the CPU, with the near-plane cells its quads refer to.
    Cpu(&'a [GpuVertex], &'a NearCells),
    /// To be written by the compute shader.
    Compute {
        mesh: &'a Mesh,
        tf: &'a TransferFunction,
        order: &'a [u32],
        n_verts: u32,
    },
}

/// A read-only storage buffer of the fragment stage (the near-plane cells).
fn near_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: true },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// Maps `buf` for reading, waits, and copies its contents out.
fn read_buffer(device: &wgpu::Device, buf: &wgpu::Buffer) -> Result<Vec<u8>, GpuError> {
    let (tx, rx) = std::sync::mpsc::channel();
    buf.map_async(wgpu::MapMode::Read, .., move |r| {
        let _ = tx.send(r);
    });
    device
        .poll(wgpu::PollType::wait_indefinitely())
        .map_err(|e| GpuError::Readback(e.to_string()))?;
    rx.recv()
        .map_err(|e| GpuError::Readback(e.to_string()))?
        .map_err(|e| GpuError::Readback(e.to_string()))?;
    let out = buf
        .get_mapped_range(..)
        .map_err(|e| GpuError::Readback(e.to_string()))?
        .to_vec();
    buf.unmap();
    Ok(out)
}

fn shader_of(m: &Method, filter: Filter) -> Result<ShaderKind, GpuError> {
    Ok(match m {
        Method::Stein(m) if m.filter() == fits::SteinFilter::Nearest => ShaderKind::SteinNearest,
        Method::Stein(_) if filter == Filter::Hardware => ShaderKind::SteinHw,
        Method::Stein(_) => ShaderKind::Stein,
        Method::Poly(_) if filter == Filter::Hardware => ShaderKind::PolyHw,
        Method::Poly(_) => ShaderKind::Poly,
        Method::Preint3d(_) if filter == Filter::Hardware => ShaderKind::Preint3dHw,
        Method::Preint3d(_) => ShaderKind::Preint3d,
        Method::Exact(_) => return Err(GpuError::Unsupported("exact".into())),
        Method::Analytic(_) => ShaderKind::Analytic,
        Method::Partial(_) if filter == Filter::Hardware => ShaderKind::PartialHw,
        Method::Partial(_) => ShaderKind::Partial,
        Method::Adaptive(_) => return Err(GpuError::Unsupported("adaptive".into())),
    })
}

/// A fingerprint of the method's tables: its outputs on a fixed set of segments across its
/// domain (cheap, allocation-free, and any rebuild with other tables or another TF changes
/// it in practice), so repeated renders with the same method reuse the uploaded textures.
fn table_key(
    kind: ShaderKind,
    method: Option<&Method>,
    color: [f32; 4],
    tf: &TransferFunction,
) -> TableKey {
    use fits::SegmentMethod;
    let mut fingerprint = Vec::new();
    if let Some(m) = method {
        let (lo, hi) = tf.domain();
        for k in 0..24u32 {
            let f = |x: u32| lo + (hi - lo) * (x % 7) as f64 / 6.0;
            let l = 1e-3 * 2f64.powi(k as i32 % 12);
            let v = m.integrate_f32(f(k) as f32, f(k * 3 + 1) as f32, l as f32);
            fingerprint.extend(v.map(f32::to_bits));
        }
        if let Method::Poly(p) = m {
            fingerprint.extend([p.order() as u32, p.n_scalar() as u32, p.precision() as u32]);
        }
        if let Method::Preint3d(p) = m {
            let (n, nl) = p.dims();
            fingerprint.extend([n as u32, nl as u32, p.precision() as u32]);
        }
        if let Method::Partial(p) = m {
            let t = p.table();
            fingerprint.extend([t.size() as u32, t.precision() as u32]);
        }
    }
    TableKey {
        addr: method.map_or(0, |m| m as *const Method as usize),
        kind,
        fingerprint,
        color: color.map(f32::to_bits),
    }
}
