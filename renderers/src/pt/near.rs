//! Tetrahedra cut by the near plane: the plane through the eye across the view axis (view
//! depth 0), where the reference ray caster's rays start (`renderers::raycast` integrates
//! only `t ≥ 0`). Projected tetrahedra cannot draw such a cell (under perspective its
//! vertices behind the eye have no projection; under an orthographic camera the part
//! behind the eye plane would be drawn though no ray sees it), so the renderer draws it as
//! the ray caster does: each pixel's ray is intersected with the cell, clipped to `t ≥ 0`,
//! and the segment `(Sf, Sb, l)` goes to the method like any fragment's. These are the few
//! cells around the eye plane; everything else takes the projected path.
//!
//! The intersection uses barycentric coordinates, so it needs no face orientation:
//! `λ(o + t·u) = a + t·b` per vertex, inside where all four are ≥ 0, the scalar `Σ λ_i s_i`.

use glam::{DMat3, DVec3};

use crate::camera::Camera;
use crate::mesh::Mesh;
use fits::Segment;

/// A tetrahedron cut by the near plane, ready for per-pixel intersection.
#[derive(Clone, Copy, Debug)]
pub(crate) struct NearCell {
    /// `λ_{1,2,3}(x) = m · (x − p0)`; `λ_0 = 1 − λ_1 − λ_2 − λ_3`.
    m: DMat3,
    p0: DVec3,
    /// Vertex scalars.
    s: [f64; 4],
}

/// What [`near_cell`] makes of a tetrahedron.
pub(crate) enum Near {
    /// Entirely in front of the near plane: the projected path draws it.
    Front,
    /// Entirely behind it: nothing to draw.
    Behind,
    /// Cut by it, with the inclusive pixel box of its part in front (clamped to the image),
    /// or `None` where that part misses the image.
    Cut(NearCell, Option<[i32; 4]>),
}

/// Depth below which a point counts as at the eye plane when the part of a cut cell in
/// front of it is bounded on screen (perspective only; relative to the cell's depth range):
/// points closer project beyond any image, so the box is the whole image there. The sliver
/// left out of the box is at most this thick, its optical depth below any f32 resolution.
const BOX_DEPTH_REL: f64 = 1e-12;

/// Classifies tetrahedron `t` against the near plane of `cam`.
pub(crate) fn near_cell(mesh: &Mesh, cam: &Camera, t: usize, perspective: bool, far: bool) -> Near {
    let pos = mesh.positions();
    let tet = mesh.tets()[t];
    let p = tet.map(|v| DVec3::from(pos[v as usize]));
    let depth = p.map(|q| (q - cam.eye).dot(cam.forward));
    let (dmin, dmax) = depth
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &d| {
            (a.min(d), b.max(d))
        });
    // Perspective: a vertex at depth 0 has no projection either.
    let front = if perspective { dmin > 0.0 } else { dmin >= 0.0 };
    if front && !far {
        return Near::Front;
    }
    if dmax <= 0.0 {
        return Near::Behind;
    }
    let e = [p[1] - p[0], p[2] - p[0], p[3] - p[0]];
    let Some(m) = finite_inverse(DMat3::from_cols(e[0], e[1], e[2])) else {
        // Zero volume: nothing a ray could cross.
        return Near::Behind;
    };
    let sc = mesh.scalar();
    let cell = NearCell {
        m,
        p0: p[0],
        s: tet.map(|v| sc[v as usize]),
    };
    // The part in front: the vertices at or beyond the box depth and the points where edges
    // cross it; its projection's box, clamped to the image.
    let cut = if perspective {
        BOX_DEPTH_REL * (dmax - dmin)
    } else {
        0.0
    };
    let (w, h) = (cam.width as f64, cam.height as f64);
    let mut bx = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    let mut add = |q: DVec3| {
        if let Some((x, y, _)) = cam.project(q) {
            bx = [bx[0].min(x), bx[1].min(y), bx[2].max(x), bx[3].max(y)];
        }
    };
    for k in 0..4 {
        if depth[k] >= cut {
            add(p[k]);
        }
        for j in k + 1..4 {
            let (a, b) = (depth[k] - cut, depth[j] - cut);
            if (a < 0.0) != (b < 0.0) {
                add(p[k] + (p[j] - p[k]) * (a / (a - b)));
            }
        }
    }
    // Pixels whose centre (i + ½) lies in the box; NaN-safe (a NaN box draws nothing).
    let lo = |v: f64| (v - 0.5).ceil().max(0.0);
    let hi = |v: f64, n: f64| (v - 0.5).floor().min(n - 1.0);
    let b = [lo(bx[0]), lo(bx[1]), hi(bx[2], w), hi(bx[3], h)];
    let pixels = (b[0] <= b[2] && b[1] <= b[3]).then(|| b.map(|v| v as i32));
    Near::Cut(cell, pixels)
}

impl NearCell {
    /// The segment of the ray `o + t·u` (`u` a unit vector) through the cell with `t ≥ 0`,
    /// if any.
    #[inline]
    pub(crate) fn segment(&self, o: DVec3, u: DVec3) -> Option<Segment> {
        let a3 = self.m * (o - self.p0);
        let b3 = self.m * u;
        let a = [1.0 - a3.x - a3.y - a3.z, a3.x, a3.y, a3.z];
        let b = [-b3.x - b3.y - b3.z, b3.x, b3.y, b3.z];
        let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
        for k in 0..4 {
            if b[k] > 0.0 {
                t0 = t0.max(-a[k] / b[k]);
            } else if b[k] < 0.0 {
                t1 = t1.min(-a[k] / b[k]);
            } else if a[k] < 0.0 {
                return None;
            }
        }
        // (`f64::max`/`min` skip NaN bounds, so `t0`, `t1` are never NaN.)
        if t1 <= t0 {
            return None;
        }
        let s = |t: f64| (0..4).map(|k| (a[k] + b[k] * t) * self.s[k]).sum::<f64>();
        Some(Segment {
            sf: s(t0) as f32,
            sb: s(t1) as f32,
            l: (t1 - t0) as f32,
        })
    }
}

/// The inverse of `m` where it is finite (`None` for a singular or overflowing matrix).
fn finite_inverse(m: DMat3) -> Option<DMat3> {
    let det = m.determinant();
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = m.inverse();
    inv.is_finite().then_some(inv)
}
