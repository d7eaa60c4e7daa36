//! The triangle fans of the visible tetrahedra, in visibility order, as the GPU's vertex
//! buffer, two ways:
//! - [`Projector`]: the compute pass `shaders/project.wgsl` (the default): projection,
//!   culling and classification in f32 on the device, four triangle slots per tetrahedron.
//! - [`write_fans`], its CPU twin (in parallel chunks, like the CPU renderer's projection):
//!   culling and classification are the CPU renderer's own ([`crate::pt::cull_and_classify`],
//!   SPEC §3, in f64) and the triangles exactly those the CPU rasterises
//!   ([`crate::pt::snap_tri`]). Used for `vertex-linear` (its vertex colours come from the
//!   f64 `analytic`) and where the compute pass's buffer would exceed the device's limits.

use bytemuck::{Pod, Zeroable};
use rayon::prelude::*;

use crate::camera::{Camera, Projection};
use crate::mesh::Mesh;
use crate::pt::{Class, FanVertex, PtStats, Shading, cull_and_classify, snap_tri};
use fits::{SegmentMethod, TransferFunction};

use super::uploads::{BufferSlot, Uploads, cached_buffer};

/// One vertex of the vertex buffer. Must be kept in sync with `VertexIn` in
/// `shaders/pt.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuVertex {
    /// Clip-space position (`w = 1`): `x = 2·px/W − 1`, `y = 1 − 2·py/H` for the
    /// continuous pixel position `(px, py)`.
    pub pos: [f32; 2],
    /// The attributes, by [`AttrKind`].
    pub attr: [f32; 4],
}

/// What the four attributes of a vertex hold (the CPU renderer's `AttrMode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AttrKind {
    /// `[sf, sb, l, 0]`, screen-linear.
    Screen,
    /// `[1/zf, sf/zf, 1/zb, sb/zb]`, screen-linear; the fragment divides.
    Perspective,
    /// Premultiplied RGBA (vertex-linear).
    Rgba,
}

/// Tetrahedra per parallel chunk (the CPU renderer's chunk).
const CHUNK: usize = 4096;

/// Writes the fans of `order` into `out` (cleared first) and the counts into `stats`.
#[allow(clippy::too_many_arguments)]
pub fn write_fans(
    mesh: &Mesh,
    tf: &TransferFunction,
    cam: &Camera,
    order: &[u32],
    kind: AttrKind,
    shading: &Shading,
    stats: &mut PtStats,
    out: &mut Vec<GpuVertex>,
) {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let perspective = matches!(cam.projection, Projection::Perspective { .. });
    let parts: Vec<([usize; 5], Vec<GpuVertex>)> = order
        .par_chunks(CHUNK)
        .map(|chunk| {
            let mut counts = [0usize; 5];
            let mut verts = Vec::with_capacity(chunk.len() * 9);
            for &t in chunk {
                let code = match cull_and_classify(mesh, tf, cam, t as usize, perspective, w, h) {
                    Err(code) => code as usize,
                    Ok(fan) => {
                        for tri in &fan.tris[..fan.count] {
                            if snap_tri(tri, w, h).is_some() {
                                for v in tri {
                                    verts.push(vertex(v, kind, shading, w, h));
                                }
                            }
                        }
                        match fan.class {
                            Class::One => 2,
                            Class::Two => 3,
                            Class::Degenerate => 4,
                        }
                    }
                };
                counts[code] += 1;
            }
            (counts, verts)
        })
        .collect();
    out.clear();
    out.reserve(parts.iter().map(|p| p.1.len()).sum());
    for (c, v) in parts {
        stats.culled_invisible += c[0];
        stats.culled_offscreen += c[1];
        stats.class1 += c[2];
        stats.class2 += c[3];
        stats.degenerate += c[4];
        out.extend_from_slice(&v);
    }
    stats.triangles = out.len() / 3;
}

fn vertex(v: &FanVertex, kind: AttrKind, shading: &Shading, w: usize, h: usize) -> GpuVertex {
    let attr = match kind {
        AttrKind::Screen => [v.sf, v.sb, v.l, 0.0],
        AttrKind::Perspective => [1.0 / v.zf, v.sf / v.zf, 1.0 / v.zb, v.sb / v.zb],
        AttrKind::Rgba => match shading {
            Shading::VertexLinear(m) if v.l > 0.0 => m.integrate(v.sf, v.sb, v.l).to_array(),
            _ => [0.0; 4],
        },
    };
    GpuVertex {
        pos: [
            (2.0 * v.x / w as f64 - 1.0) as f32,
            (1.0 - 2.0 * v.y / h as f64) as f32,
        ],
        attr: attr.map(|a| a as f32),
    }
}

/// Uniforms of `shaders/project.wgsl`. Must be kept in sync with `Params` there.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
struct ProjectParams {
    forward: [f32; 4],
    right: [f32; 4],
    up: [f32; 4],
    width: f32,
    height: f32,
    half: f32,
    perspective: u32,
    n: u32,
    n_knots: u32,
    attr_mode: u32,
    pad: u32,
}

/// Vertices the compute shader writes per tetrahedron (four triangle slots).
pub const VERTS_PER_TET: u64 = 12;

/// Invocations per workgroup of `project.wgsl`.
const WORKGROUP: u32 = 64;

/// The compute-shader path of the fans (`shaders/project.wgsl`, the GPU twin of
/// [`write_fans`]): projection, culling and classification in f32 on the device, writing
/// the vertex buffer in visibility order.
pub struct Projector {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    /// The six counters (invisible, off-screen, class 1, class 2, degenerate, triangles).
    pub counts: wgpu::Buffer,
    /// Their readback copy.
    pub counts_read: wgpu::Buffer,
    /// The inputs of the last frame (params, points, tetrahedra, order, TF knots, TF
    /// cells), each re-uploaded only when its contents change ([`super::uploads`]).
    inputs: [BufferSlot; 6],
}

/// Labels of the compute pass's inputs (as [`Uploads`] records them).
pub const PROJECT_PARAMS: &str = "ptbench project params";
/// See [`PROJECT_PARAMS`]: the points relative to the eye (camera-dependent).
pub const PROJECT_POINTS: &str = "ptbench points";
/// See [`PROJECT_PARAMS`]: the mesh's tetrahedra.
pub const PROJECT_TETS: &str = "ptbench tets";
/// See [`PROJECT_PARAMS`]: the visibility order.
pub const PROJECT_ORDER: &str = "ptbench order";
/// See [`PROJECT_PARAMS`]: the TF's knots (culling).
pub const PROJECT_TF_KNOTS: &str = "ptbench tf knots (culling)";
/// See [`PROJECT_PARAMS`]: the TF's cells (culling).
pub const PROJECT_TF_CELLS: &str = "ptbench tf cells (culling)";

/// One frame's projection: its bind group and dispatch size.
pub struct ProjectJob {
    /// Group 0 of `project.wgsl`.
    pub bind_group: wgpu::BindGroup,
    /// Workgroups in x and y.
    pub workgroups: (u32, u32),
    _buffers: Vec<wgpu::Buffer>,
}

impl Projector {
    /// Compiles `project.wgsl`.
    pub fn new(device: &wgpu::Device) -> Projector {
        let storage = |binding, read_only| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let mut entries = vec![wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }];
        for b in 1..=5 {
            entries.push(storage(b, true));
        }
        entries.push(storage(6, false));
        entries.push(storage(7, false));
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("ptbench project"),
            entries: &entries,
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("ptbench project"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shaders/project.wgsl").into()),
        });
        let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("ptbench project"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("ptbench project"),
            layout: Some(&pl),
            module: &module,
            entry_point: Some("cs_main"),
            compilation_options: Default::default(),
            cache: None,
        });
        let buf = |label, usage| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: 32,
                usage,
                mapped_at_creation: false,
            })
        };
        Projector {
            pipeline,
            layout,
            counts: buf(
                "ptbench project counts",
                wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
            ),
            counts_read: buf(
                "ptbench project counts readback",
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
            inputs: Default::default(),
        }
    }

    /// The pipeline.
    pub fn pipeline(&self) -> &wgpu::ComputePipeline {
        &self.pipeline
    }

    /// Uploads the inputs of one frame (points relative to the eye in f32, tetrahedra,
    /// order, the TF's cells for culling), each only where it differs from the last
    /// frame's (recorded in `up`), and binds them with the vertex buffer `verts`.
    #[allow(clippy::too_many_arguments)]
    pub fn job(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        mesh: &Mesh,
        tf: &TransferFunction,
        cam: &Camera,
        order: &[u32],
        kind: AttrKind,
        verts: &wgpu::Buffer,
        up: &mut Uploads,
    ) -> ProjectJob {
        let sc = mesh.scalar();
        let points: Vec<[f32; 4]> = mesh
            .positions()
            .iter()
            .zip(sc)
            .map(|(p, &s)| {
                [
                    (p[0] - cam.eye.x) as f32,
                    (p[1] - cam.eye.y) as f32,
                    (p[2] - cam.eye.z) as f32,
                    s as f32,
                ]
            })
            .collect();
        let tets: &[[u32; 4]] = mesh.tets();
        let cells = super::analytic::AnalyticF32::new(tf);
        let (perspective, half) = match cam.projection {
            Projection::Orthographic { height } => (0, height as f32),
            Projection::Perspective { fov_deg } => (1, (0.5 * fov_deg.to_radians()).tan() as f32),
        };
        let v4 = |v: glam::DVec3| [v.x as f32, v.y as f32, v.z as f32, 0.0];
        let params = ProjectParams {
            forward: v4(cam.forward),
            right: v4(cam.right),
            up: v4(cam.up),
            width: cam.width as f32,
            height: cam.height as f32,
            half,
            perspective,
            n: order.len() as u32,
            n_knots: cells.knots.len() as u32,
            attr_mode: u32::from(kind == AttrKind::Perspective),
            pad: 0,
        };
        let st = wgpu::BufferUsages::STORAGE;
        // Storage buffers may not be empty: pad an empty order with one entry (n = 0
        // keeps every invocation idle).
        let order_bytes: &[u8] = if order.is_empty() {
            bytemuck::bytes_of(&0u32)
        } else {
            bytemuck::cast_slice(order)
        };
        let contents: [(&'static str, &[u8], wgpu::BufferUsages); 6] = [
            (
                PROJECT_PARAMS,
                bytemuck::bytes_of(&params),
                wgpu::BufferUsages::UNIFORM,
            ),
            (PROJECT_POINTS, bytemuck::cast_slice(&points), st),
            (PROJECT_TETS, bytemuck::cast_slice(tets), st),
            (PROJECT_ORDER, order_bytes, st),
            (PROJECT_TF_KNOTS, bytemuck::cast_slice(&cells.knots), st),
            (PROJECT_TF_CELLS, bytemuck::cast_slice(&cells.cells), st),
        ];
        let buffers: Vec<wgpu::Buffer> = contents
            .iter()
            .zip(self.inputs.iter_mut())
            .map(|(&(label, bytes, usage), slot)| {
                cached_buffer(device, slot, label, bytes, usage, up)
            })
            .collect();
        // Zeroing the counters is a device-side reset, not an input: not counted.
        queue.write_buffer(&self.counts, 0, &[0u8; 32]);
        let mut entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(k, b)| wgpu::BindGroupEntry {
                binding: k as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        entries.push(wgpu::BindGroupEntry {
            binding: 6,
            resource: verts.as_entire_binding(),
        });
        entries.push(wgpu::BindGroupEntry {
            binding: 7,
            resource: self.counts.as_entire_binding(),
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ptbench project"),
            layout: &self.layout,
            entries: &entries,
        });
        let groups = (order.len() as u32).div_ceil(WORKGROUP);
        ProjectJob {
            bind_group,
            workgroups: (groups.min(65535), groups.div_ceil(65535).max(1)),
            _buffers: buffers,
        }
    }
}
