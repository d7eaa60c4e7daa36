//! Projection and classification of one tetrahedron (Shirley & Tuchman 1990, SPEC §3): the
//! fan of 3 (class 1) or 4 (class 2) triangles around the thick vertex, with the ray's entry
//! and exit points there.

use glam::DVec3;

use super::VertRec;
use crate::camera::{Camera, Projection, Ray};

/// One vertex of a fan triangle: continuous pixel position, and the front and back points
/// of the ray through it (scalar and view depth at each).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FanVertex {
    /// Continuous pixel x.
    pub x: f64,
    /// Continuous pixel y.
    pub y: f64,
    /// Scalar where the ray enters.
    pub sf: f64,
    /// Scalar where the ray leaves.
    pub sb: f64,
    /// Distance between entry and exit.
    pub l: f64,
    /// View depth (along the camera's forward axis) of the entry point.
    pub zf: f64,
    /// View depth of the exit point.
    pub zb: f64,
}

/// The classification of a projected tetrahedron.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Class {
    /// One vertex projects inside the triangle of the other three: 3 triangles.
    One,
    /// Two projected edges cross: 4 triangles.
    Two,
    /// Coincident or collinear projections: nothing to draw (zero projected area).
    Degenerate,
}

/// A projected tetrahedron: its class and up to four fan triangles around the thick
/// vertex, stored as the vertices they share: triangle `k` is
/// `(thick, ring[k], ring[(k + 1) % count])` ([`Fan::tri`]). (Each vertex once: 296 bytes
/// instead of the 688 of twelve triangle vertices, which `classify` wrote and returned
/// through memory for every tetrahedron.)
#[derive(Clone, Copy, Debug)]
pub struct Fan {
    /// Class.
    pub class: Class,
    /// The thick vertex, vertex 0 of every triangle.
    pub thick: FanVertex,
    /// The silhouette vertices around it, `count` of them valid.
    pub ring: [FanVertex; 4],
    /// Number of triangles (and of ring vertices).
    pub count: usize,
}

impl Fan {
    /// The ring vertex after `ring[k]`.
    #[inline(always)]
    pub fn next(&self, k: usize) -> usize {
        if k + 1 == self.count { 0 } else { k + 1 }
    }

    /// Fan triangle `k < count`: the thick vertex and ring vertices `k`, `k + 1`.
    #[inline(always)]
    pub fn tri(&self, k: usize) -> [FanVertex; 3] {
        [self.thick, self.ring[k], self.ring[self.next(k)]]
    }

    /// The fan's triangles, in order.
    pub fn tris(&self) -> impl Iterator<Item = [FanVertex; 3]> + '_ {
        (0..self.count).map(|k| self.tri(k))
    }
}

#[inline(always)]
fn cross2(a: (f64, f64), b: (f64, f64), c: (f64, f64)) -> f64 {
    (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0)
}

/// The other three vertices of each vertex.
const OTHERS: [[usize; 3]; 4] = [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]];

/// Relative size below which a projected area counts as zero (collinear projections).
const AREA_EPS: f64 = 1e-12;

/// A [`Fan`] as [`classify_core`] makes it: the class, the thick vertex, and the ring as
/// the tet's vertex indices (each ring vertex is that vertex's silhouette: its projection,
/// scalar and depth, `l = 0`), so that the hot path reads them from the vertex records it
/// has at hand instead of a 296-byte fan written and read back through memory per tet.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FanCore {
    /// Class.
    pub class: Class,
    /// The thick vertex, vertex 0 of every triangle.
    pub thick: FanVertex,
    /// The tet's vertices around it, `count` of them valid (the others 0).
    pub ring: [u8; 4],
    /// Number of triangles (and of ring vertices).
    pub count: usize,
    /// Class 1: the tet vertex whose projection the thick vertex is at (`thick.x`/`y` are
    /// its `x`/`y`); otherwise 4.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    pub thick_at: u8,
}

/// Projects and classifies tetrahedron `p` (positions) with scalars `s`; `sp` are the
/// projected `(x, y, depth)` of the four vertices.
///
/// Never inlined (a call per tetrahedron, the fan returned through memory): inlined into
/// `project_chunk`'s AVX2 build (`fits::simd::dispatch_fn`), rustc 1.95.0 / LLVM 22.1.2
/// miscompiled the class 1 fan, storing `y = 0` for the thick vertex of its second
/// triangle in some tets (all safe code; 2.4× the prototype's fragments at 320×240; issue
/// 10 step 0). Regression test: `pt::unit::project_chunk_equals_the_shared_path_*`, which
/// compares `project_chunk` (calling `classify_core_avx2`, a call of its own too) with this
/// baseline build.
#[inline(never)]
pub fn classify(cam: &Camera, p: [DVec3; 4], s: [f64; 4], sp: [(f64, f64, f64); 4]) -> Fan {
    let v: [VertRec; 4] = std::array::from_fn(|k| VertRec {
        p: p[k],
        xyds: [sp[k].0, sp[k].1, sp[k].2, s[k]],
        projected: true,
        lit: false,
    });
    let q = v.map(|r| (r.xyds[0], r.xyds[1]));
    let core = classify_body(
        &Rays::new(cam),
        [&v[0], &v[1], &v[2], &v[3]],
        extent_scale(&q),
        pick_scalar,
    );
    let silhouette = |k: u8| silhouette(&v[k as usize & 3]);
    Fan {
        class: core.class,
        thick: core.thick,
        ring: core.ring.map(silhouette),
        count: core.count,
    }
}

/// [`classify`]'s [`FanCore`] from the frame's vertex records (the same operations: the
/// same fan), compiled for AVX2 + FMA (Rust never contracts to a fused multiply-add, so
/// the same bits), for `project_chunk` on a CPU that has them (a call from code without
/// those features is `unsafe`: the caller checks the CPU). Never inlined: see [`classify`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
pub(crate) fn classify_core_avx2(rays: &Rays, v: [&VertRec; 4], ext: f64) -> FanCore {
    classify_body(rays, v, ext, |q, ext| pick_avx2(q, ext))
}

/// [`Camera::ray_at`] with what it derives from the camera alone made once (the
/// projection's half-height, under perspective `tan` of half the field of view: a libm
/// call, ~70 instructions a tet on the prototype in perspective): the same operations
/// on the same values, so the same rays (unit test `rays_equal_ray_at`).
pub(crate) struct Rays<'a> {
    cam: &'a Camera,
    half: f64,
    perspective: bool,
}

impl<'a> Rays<'a> {
    pub(crate) fn new(cam: &'a Camera) -> Rays<'a> {
        let (half, perspective) = match cam.projection {
            Projection::Orthographic { height } => (0.5 * height, false),
            Projection::Perspective { fov_deg } => ((0.5 * fov_deg.to_radians()).tan(), true),
        };
        Rays {
            cam,
            half,
            perspective,
        }
    }

    /// `cam.ray_at(x, y)`, bit for bit.
    #[inline(always)]
    pub(crate) fn at(&self, x: f64, y: f64) -> Ray {
        let c = self.cam;
        let (w, h) = (c.width as f64, c.height as f64);
        let (u, v) = (
            (x / w - 0.5) * 2.0 * self.half * (w / h),
            (0.5 - y / h) * 2.0 * self.half,
        );
        if self.perspective {
            Ray {
                origin: c.eye,
                dir: (c.forward + u * c.right + v * c.up).normalize(),
            }
        } else {
            Ray {
                origin: c.eye + u * c.right + v * c.up,
                dir: c.forward,
            }
        }
    }
}

/// The scale of [`classify`]'s degeneracy test: the squared extent of the projection
/// `q` (the hot path passes its screen test's extents: the same values, the projections
/// are never NaN and a signed zero's sign is lost in the squares).
#[inline(always)]
fn extent_scale(q: &[(f64, f64); 4]) -> f64 {
    let (mut lo, mut hi) = (
        (f64::INFINITY, f64::INFINITY),
        (f64::NEG_INFINITY, f64::NEG_INFINITY),
    );
    for v in q {
        lo = (lo.0.min(v.0), lo.1.min(v.1));
        hi = (hi.0.max(v.0), hi.1.max(v.1));
    }
    ((hi.0 - lo.0).powi(2) + (hi.1 - lo.1).powi(2)).max(1e-300)
}

/// Vertex `v` as a silhouette vertex of a fan: its projection, the ray entering and
/// leaving there (`l = 0`).
#[inline(always)]
fn silhouette(v: &VertRec) -> FanVertex {
    let [x, y, z, s] = v.xyds;
    FanVertex {
        x,
        y,
        sf: s,
        sb: s,
        l: 0.0,
        zf: z,
        zb: z,
    }
}

/// Which test of [`classify_body`] a tet passes first: class 1 with vertex `k` inside the
/// others' triangle, class 2 with the crossing pair at index `k` of [`PAIRS`], or neither.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Pick {
    One(usize),
    Two(usize),
    Neither,
}

/// The crossing pairs `(i, j, k, m)` (edges `ij` and `km`) that class 2 tests, in order.
const PAIRS: [(usize, usize, usize, usize); 3] = [(0, 1, 2, 3), (0, 2, 1, 3), (0, 3, 1, 2)];

/// [`classify_body`]'s tests, one candidate at a time, in order (the first that passes).
#[inline(always)]
pub(crate) fn pick_scalar(q: &[(f64, f64); 4], ext: f64) -> Pick {
    // Class 1: vertex k strictly inside (or on the boundary of) the triangle of the others.
    for (k, &[a, b, c]) in OTHERS.iter().enumerate() {
        let area = cross2(q[a], q[b], q[c]);
        if area.abs() <= AREA_EPS * ext {
            continue;
        }
        let sg = area.signum();
        let w0 = cross2(q[b], q[c], q[k]) * sg;
        let w1 = cross2(q[c], q[a], q[k]) * sg;
        let w2 = cross2(q[a], q[b], q[k]) * sg;
        if w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0 {
            return Pick::One(k);
        }
    }
    // Class 2: the crossing pair among (01,23), (02,13), (03,12).
    for (n, &(i, j, k, m)) in PAIRS.iter().enumerate() {
        let d1 = cross2(q[i], q[j], q[k]);
        let d2 = cross2(q[i], q[j], q[m]);
        let d3 = cross2(q[k], q[m], q[i]);
        let d4 = cross2(q[k], q[m], q[j]);
        if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
            return Pick::Two(n);
        }
    }
    Pick::Neither
}

/// [`pick_scalar`] with the candidates in the lanes of AVX2 vectors (the four class 1
/// vertices, then the three class 2 pairs; the same operations per lane, so the same
/// values, and the first lane that passes is the first candidate): ~100 instructions
/// where the branchy loops took ~150–250. The sign factor is `±1` from the area's sign
/// bit, and a NaN area fails as `signum`'s NaN fails there. Unit test
/// `pick_avx2_equals_pick_scalar`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) fn pick_avx2(q: &[(f64, f64); 4], ext: f64) -> Pick {
    use std::arch::x86_64::*;
    let x = _mm256_setr_pd(q[0].0, q[1].0, q[2].0, q[3].0);
    let y = _mm256_setr_pd(q[0].1, q[1].1, q[2].1, q[3].1);
    // `cross2(a, b, c)` per lane.
    let cross = |ax: __m256d, ay: __m256d, bx: __m256d, by: __m256d, cx: __m256d, cy: __m256d| {
        _mm256_sub_pd(
            _mm256_mul_pd(_mm256_sub_pd(bx, ax), _mm256_sub_pd(cy, ay)),
            _mm256_mul_pd(_mm256_sub_pd(by, ay), _mm256_sub_pd(cx, ax)),
        )
    };
    // Class 1, lane k: `OTHERS[k] = [a, b, c]`, a = (1, 0, 0, 0), b = (2, 2, 1, 1),
    // c = (3, 3, 3, 2) (`permute4x64`'s lane i takes source lane `imm >> 2i & 3`).
    let (ax, ay) = (
        _mm256_permute4x64_pd::<0x01>(x),
        _mm256_permute4x64_pd::<0x01>(y),
    );
    let (bx, by) = (
        _mm256_permute4x64_pd::<0x5A>(x),
        _mm256_permute4x64_pd::<0x5A>(y),
    );
    let (cx, cy) = (
        _mm256_permute4x64_pd::<0xBF>(x),
        _mm256_permute4x64_pd::<0xBF>(y),
    );
    let area = cross(ax, ay, bx, by, cx, cy);
    let sign = _mm256_and_pd(area, _mm256_set1_pd(-0.0));
    let sg = _mm256_or_pd(sign, _mm256_set1_pd(1.0));
    let zero = _mm256_setzero_pd();
    let w0 = _mm256_mul_pd(cross(bx, by, cx, cy, x, y), sg);
    let w1 = _mm256_mul_pd(cross(cx, cy, ax, ay, x, y), sg);
    let w2 = _mm256_mul_pd(cross(ax, ay, bx, by, x, y), sg);
    let big = _mm256_cmp_pd::<_CMP_GT_OQ>(
        _mm256_andnot_pd(_mm256_set1_pd(-0.0), area),
        _mm256_set1_pd(AREA_EPS * ext),
    );
    let inside = _mm256_and_pd(
        _mm256_and_pd(big, _mm256_cmp_pd::<_CMP_GE_OQ>(w0, zero)),
        _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_GE_OQ>(w1, zero),
            _mm256_cmp_pd::<_CMP_GE_OQ>(w2, zero),
        ),
    );
    let one = _mm256_movemask_pd(inside);
    if one != 0 {
        return Pick::One(one.trailing_zeros() as usize);
    }
    // Class 2, lane n: `PAIRS[n] = (i, j, k, m)`, i = (0, 0, 0), j = (1, 2, 3),
    // k = (2, 1, 1), m = (3, 3, 2); lane 3 all vertex 0 (zero areas: it fails).
    let (ix, iy) = (
        _mm256_permute4x64_pd::<0x00>(x),
        _mm256_permute4x64_pd::<0x00>(y),
    );
    let (jx, jy) = (
        _mm256_permute4x64_pd::<0x39>(x),
        _mm256_permute4x64_pd::<0x39>(y),
    );
    let (kx, ky) = (
        _mm256_permute4x64_pd::<0x16>(x),
        _mm256_permute4x64_pd::<0x16>(y),
    );
    let (mx, my) = (
        _mm256_permute4x64_pd::<0x2F>(x),
        _mm256_permute4x64_pd::<0x2F>(y),
    );
    let d1 = cross(ix, iy, jx, jy, kx, ky);
    let d2 = cross(ix, iy, jx, jy, mx, my);
    let d3 = cross(kx, ky, mx, my, ix, iy);
    let d4 = cross(kx, ky, mx, my, jx, jy);
    let crossing = _mm256_and_pd(
        _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_mul_pd(d1, d2), zero),
        _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_mul_pd(d3, d4), zero),
    );
    let two = _mm256_movemask_pd(crossing) & 7;
    if two != 0 {
        return Pick::Two(two.trailing_zeros() as usize);
    }
    Pick::Neither
}

#[inline(always)]
fn classify_body(
    rays: &Rays,
    v: [&VertRec; 4],
    ext: f64,
    pick: impl FnOnce(&[(f64, f64); 4], f64) -> Pick,
) -> FanCore {
    let cam = rays.cam;
    let p = v.map(|r| r.p);
    let s = v.map(|r| r.xyds[3]);
    let sp = v.map(|r| r.xyds[2]);
    let q: [(f64, f64); 4] = v.map(|r| (r.xyds[0], r.xyds[1]));
    let silhouette = |k: usize| silhouette(v[k]);
    match pick(&q, ext) {
        Pick::One(k) => {
            let [a, b, c] = OTHERS[k];
            // The ray through vertex k meets the plane of face (a, b, c) at Q.
            let ray = rays.at(q[k].0, q[k].1);
            let n = (p[b] - p[a]).cross(p[c] - p[a]);
            let den = ray.dir.dot(n);
            let thick = if den.abs() > 0.0 {
                // Parameter of p[k] and of Q along the ray (both from the ray origin).
                let tk = (p[k] - ray.origin).dot(ray.dir);
                let tq = (p[a] - ray.origin).dot(n) / den;
                let qpt = ray.origin + tq * ray.dir;
                // Scalar at Q: barycentric in the face, from the screen weights (exact under
                // orthographic projection; under perspective from 3D sub-areas).
                let sq = face_scalar(p[a], p[b], p[c], s[a], s[b], s[c], qpt);
                let (zk, zq) = (sp[k], (qpt - cam.eye).dot(cam.forward));
                let l = (tq - tk).abs();
                if tk <= tq {
                    FanVertex {
                        x: q[k].0,
                        y: q[k].1,
                        sf: s[k],
                        sb: sq,
                        l,
                        zf: zk,
                        zb: zq,
                    }
                } else {
                    FanVertex {
                        x: q[k].0,
                        y: q[k].1,
                        sf: sq,
                        sb: s[k],
                        l,
                        zf: zq,
                        zb: zk,
                    }
                }
            } else {
                silhouette(k)
            };
            // Triangles (thick, a, b), (thick, b, c), (thick, c, a); the fourth ring slot
            // is unused (a copy of `a`, so the fan is plain data).
            FanCore {
                class: Class::One,
                thick,
                ring: [a as u8, b as u8, c as u8, a as u8],
                count: 3,
                thick_at: k as u8,
            }
        }
        Pick::Two(n) => {
            let (i, j, k, m) = PAIRS[n];
            let d3 = cross2(q[k], q[m], q[i]);
            let d4 = cross2(q[k], q[m], q[j]);
            // Screen crossing point X at parameter t along i→j.
            let t = d3 / (d3 - d4);
            let x = (
                q[i].0 + t * (q[j].0 - q[i].0),
                q[i].1 + t * (q[j].1 - q[i].1),
            );
            let ray = rays.at(x.0, x.1);
            let (ta, a) = closest_on_segment(ray.origin, ray.dir, p[i], p[j]);
            let (tb, b) = closest_on_segment(ray.origin, ray.dir, p[k], p[m]);
            let sa = s[i] + ta * (s[j] - s[i]);
            let sb = s[k] + tb * (s[m] - s[k]);
            let (da, db) = ((a - ray.origin).dot(ray.dir), (b - ray.origin).dot(ray.dir));
            let (za, zb) = (
                (a - cam.eye).dot(cam.forward),
                (b - cam.eye).dot(cam.forward),
            );
            let l = (db - da).abs();
            let thick = if da <= db {
                FanVertex {
                    x: x.0,
                    y: x.1,
                    sf: sa,
                    sb,
                    l,
                    zf: za,
                    zb,
                }
            } else {
                FanVertex {
                    x: x.0,
                    y: x.1,
                    sf: sb,
                    sb: sa,
                    l,
                    zf: zb,
                    zb: za,
                }
            };
            // Fan around X through the silhouette quadrilateral i, k, j, m.
            FanCore {
                class: Class::Two,
                thick,
                ring: [i as u8, k as u8, j as u8, m as u8],
                count: 4,
                thick_at: 4,
            }
        }
        Pick::Neither => FanCore {
            class: Class::Degenerate,
            thick: silhouette(0),
            ring: [0; 4],
            count: 0,
            thick_at: 4,
        },
    }
}

/// The point of segment `a→b` closest to the ray `o + t·d` (unit `d`), as `(u, point)` with
/// `u ∈ [0, 1]` along the segment.
#[inline(always)]
fn closest_on_segment(o: DVec3, d: DVec3, a: DVec3, b: DVec3) -> (f64, DVec3) {
    let e = b - a;
    let w = a - o;
    let (ee, ed, we, wd) = (e.dot(e), e.dot(d), w.dot(e), w.dot(d));
    let den = ee - ed * ed; // |e|² sin² of the angle: > 0 unless the edge is along the ray
    let u = if den > 1e-300 {
        ((ed * wd - we) / den).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (u, a + u * e)
}

/// Linear scalar at point `x` of the plane of triangle `(a, b, c)` (barycentric by areas).
#[inline(always)]
fn face_scalar(a: DVec3, b: DVec3, c: DVec3, sa: f64, sb: f64, sc: f64, x: DVec3) -> f64 {
    let n = (b - a).cross(c - a);
    let nn = n.dot(n);
    if nn <= 0.0 {
        return (sa + sb + sc) / 3.0;
    }
    let wa = (c - b).cross(x - b).dot(n) / nn;
    let wb = (a - c).cross(x - c).dot(n) / nn;
    let wc = 1.0 - wa - wb;
    // The point lies inside the face (it is under the projected vertex inside the
    // triangle); clamping only absorbs rounding at the face's edges.
    let (wa, wb, wc) = (wa.max(0.0), wb.max(0.0), wc.max(0.0));
    let sum = wa + wb + wc;
    (wa * sa + wb * sb + wc * sc) / sum
}
