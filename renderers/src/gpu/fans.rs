//! The triangle fans of the visible tetrahedra, in visibility order, as the GPU's vertex
//! buffer, two ways:
//! - [`Projector`]: the compute pass `shaders/project.wgsl` (the default): projection,
//!   culling and classification in f32 on the device, four triangle slots per tetrahedron.
//! - [`write_fans`], its CPU twin (in parallel chunks, like the CPU renderer's projection):
//!   culling and classification are the CPU renderer's own ([`crate::pt::cull_and_classify`],
//!   SPEC §3, in f64) and the triangles exactly those the CPU rasterises
//!   ([`crate::pt::snap_tri`]). Used for `vertex-linear` (its vertex colours come from the
//!   f64 `analytic`) and where the compute pass's buffer would exceed the device's limits.
//!
//! A tetrahedron cut by the near plane (the eye plane; the CPU's `pt::near`) is
//! drawn by neither fan: both paths give it a quad over its pixel box whose vertices carry
//! the cell ([`GpuVertex::cell`]), and the fragment shader (`shaders/pt.wgsl`) intersects
//! each pixel's ray with it, from the near plane on, as the CPU does. Its place in the
//! vertex buffer is its place in the visibility order.

use bytemuck::{Pod, Zeroable};
use rayon::prelude::*;

use crate::camera::{Camera, Projection};
use crate::mesh::Mesh;
use crate::pt::near::{Near, near_cell};
use crate::pt::{Class, FanVertex, PtStats, Shading, cull_and_classify, invisible, snap_tri};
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
    /// [`NO_CELL`] for a fan triangle; for the quad of a tetrahedron cut by the near plane,
    /// the cell: an index into the near cells' tetrahedra (the mesh's own on the compute
    /// path, [`NearCells::tets`] on the CPU path).
    pub cell: u32,
}

/// [`GpuVertex::cell`] of a fan triangle.
pub const NO_CELL: u32 = u32::MAX;

/// The cells cut by the near plane that [`write_fans`] found: their vertices relative to
/// the eye (f32, scalar in `w`) and, per cell, the indices of its four vertices there.
/// Bound to `pt.wgsl` as its `near_points`, `near_tets` (the compute path binds the
/// mesh's own points and tetrahedra instead).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NearCells {
    /// Vertex positions minus the eye, and the scalar.
    pub points: Vec<[f32; 4]>,
    /// Four indices into [`NearCells::points`] per cell.
    pub tets: Vec<[u32; 4]>,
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

/// Writes the fans of `order` into `out` (cleared first), the cells cut by the near plane
/// into `near` (cleared first; drawn as quads over their pixel boxes, in order), and the
/// counts into `stats`.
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
    near: &mut NearCells,
) {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let perspective = matches!(cam.projection, Projection::Perspective { .. });
    type Part = ([usize; 7], Vec<GpuVertex>, NearCells, usize);
    let parts: Vec<Part> = order
        .par_chunks(CHUNK)
        .map(|chunk| {
            let mut counts = [0usize; 7];
            let mut verts = Vec::with_capacity(chunk.len() * 9);
            let mut cells = NearCells::default();
            let mut tris = 0;
            for &t in chunk {
                let code = match near_tet(mesh, tf, cam, t as usize, perspective, &mut cells) {
                    Some(Ok((quad, far))) => {
                        verts.extend_from_slice(&quad);
                        if far { 6 } else { 5 }
                    }
                    Some(Err(code)) => code,
                    None => match cull_and_classify(mesh, tf, cam, t as usize, perspective, w, h) {
                        Err(code) => code as usize,
                        Ok(fan) => {
                            for tri in fan.tris() {
                                if snap_tri(&tri, w, h).is_some() {
                                    for v in &tri {
                                        verts.push(vertex(v, kind, shading, w, h));
                                    }
                                    tris += 1;
                                }
                            }
                            match fan.class {
                                Class::One => 2,
                                Class::Two => 3,
                                Class::Degenerate => 4,
                            }
                        }
                    },
                };
                counts[code] += 1;
            }
            (counts, verts, cells, tris)
        })
        .collect();
    out.clear();
    out.reserve(parts.iter().map(|p| p.1.len()).sum());
    near.points.clear();
    near.tets.clear();
    stats.triangles = 0;
    for (c, v, cells, tris) in parts {
        stats.culled_invisible += c[0];
        stats.culled_offscreen += c[1];
        stats.class1 += c[2];
        stats.class2 += c[3];
        stats.degenerate += c[4];
        stats.near_clipped += c[5];
        stats.far_cells += c[6];
        stats.triangles += tris;
        // The chunk's cells after those of the chunks before it.
        let (first_cell, first_point) = (near.tets.len() as u32, near.points.len() as u32);
        out.extend(v.into_iter().map(|mut v| {
            if v.cell != NO_CELL {
                v.cell += first_cell;
            }
            v
        }));
        near.points.extend_from_slice(&cells.points);
        near.tets
            .extend(cells.tets.iter().map(|t| t.map(|i| i + first_point)));
    }
}

/// Tetrahedron `t` against the near plane, as the CPU renderer decides
/// (`pt::near::near_cell`, then the TF's culling): `None` where it is wholly in
/// front (the fan path draws it), `Some(Err(code))` where it is culled (0: invisible under
/// the TF, 1: behind the eye or its part in front misses the image), else the six
/// vertices of the quad over its pixel box, the cell appended to `cells`.
fn near_tet(
    mesh: &Mesh,
    tf: &TransferFunction,
    cam: &Camera,
    t: usize,
    perspective: bool,
    cells: &mut NearCells,
) -> Option<Result<([GpuVertex; 6], bool), usize>> {
    // In front with a vertex beyond `MAX_COORD`: per pixel too, as the CPU renderer draws it
    // (`PtStats::far_cells`).
    let pos = mesh.positions();
    let pj = mesh.tets()[t].map(|v| cam.project(glam::DVec3::from(pos[v as usize])));
    let far = pj
        .iter()
        .all(|q| q.is_some_and(|(_, _, d)| if perspective { d > 0.0 } else { d >= 0.0 }))
        && pj
            .iter()
            .flatten()
            .any(|&(x, y, _)| !crate::pt::beside_image(x, y));
    let bbox = match near_cell(mesh, cam, t, perspective, far) {
        Near::Front => return None,
        Near::Behind => return Some(Err(1)),
        Near::Cut(_, bbox) => bbox,
    };
    let tet = mesh.tets()[t];
    let sc = mesh.scalar();
    let (lo, hi) = tet
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(sc[v as usize]), b.max(sc[v as usize]))
        });
    if invisible(tf, lo, hi) {
        return Some(Err(0));
    }
    let Some([x0, y0, x1, y1]) = bbox else {
        return Some(Err(1));
    };
    let first = cells.points.len() as u32;
    for &v in &tet {
        let p = pos[v as usize];
        cells.points.push([
            (p[0] - cam.eye.x) as f32,
            (p[1] - cam.eye.y) as f32,
            (p[2] - cam.eye.z) as f32,
            sc[v as usize] as f32,
        ]);
    }
    cells.tets.push([first, first + 1, first + 2, first + 3]);
    Some(Ok((
        box_quad(
            [x0 as f32, y0 as f32, x1 as f32 + 1.0, y1 as f32 + 1.0],
            (cam.width as f32, cam.height as f32),
            cells.tets.len() as u32 - 1,
        ),
        far,
    )))
}

/// The two triangles covering `[x0, x1] × [y0, y1]` (continuous pixel coordinates; pixel
/// `i` has its centre at `i + ½`), carrying `cell`. Twin of `box_quad` in
/// `shaders/project.wgsl`.
fn box_quad(b: [f32; 4], (w, h): (f32, f32), cell: u32) -> [GpuVertex; 6] {
    let v = |x: f32, y: f32| GpuVertex {
        pos: [2.0 * x / w - 1.0, 1.0 - 2.0 * y / h],
        attr: [0.0; 4],
        cell,
    };
    let [x0, y0, x1, y1] = b;
    [
        v(x0, y0),
        v(x1, y0),
        v(x1, y1),
        v(x0, y0),
        v(x1, y1),
        v(x0, y1),
    ]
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
        cell: NO_CELL,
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

impl ProjectJob {
    /// The points (relative to the eye) and tetrahedra it reads, which `pt.wgsl` reads
    /// too for the cells cut by the near plane.
    pub fn points_and_tets(&self) -> [wgpu::Buffer; 2] {
        [self._buffers[1].clone(), self._buffers[2].clone()]
    }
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
