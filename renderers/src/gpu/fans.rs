//! The triangle fans of the visible tetrahedra, in visibility order, as the GPU's vertex
//! buffer: culling and classification are the CPU renderer's own
//! ([`crate::pt::cull_and_classify`], SPEC §3) and the triangles are exactly those the CPU
//! rasterises ([`crate::pt::snap_tri`]), so both renderers draw the same set.
//!
//! This runs on the CPU (in parallel chunks, like the CPU renderer's projection); a compute
//! shader doing the same is the next step of issue 11 and this module is its twin.

use bytemuck::{Pod, Zeroable};
use rayon::prelude::*;

use crate::camera::{Camera, Projection};
use crate::mesh::Mesh;
use crate::pt::{Class, FanVertex, PtStats, Shading, cull_and_classify, snap_tri};
use fits::{SegmentMethod, TransferFunction};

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
