//! Visibility orders, all back to front: `centroid` (approximate), `mpvo` (Williams 1992:
//! exact for convex acyclic meshes; where faces give no order, as across the gaps of a
//! non-convex mesh, farthest centroid first, which can be wrong) and `mpvonc` (MPVO plus
//! the boundary-face relations along every pixel ray: exact for the image of any acyclic
//! mesh). [`SORTS`] names them for the command line and the sweeps.

use std::collections::BinaryHeap;
use std::time::Instant;

use glam::DVec3;
use rayon::prelude::*;

use super::Order;
use crate::camera::{Camera, Projection};
use crate::mesh::{BOUNDARY, FACES, Mesh};

/// The sorts by name, as `--sort` and a sweep's `sorts` spell them.
pub const SORTS: &[&str] = &["centroid", "mpvo", "mpvonc"];

/// The order called `name` (one of [`SORTS`]), or `None` for an unknown name.
pub fn order_by_name(name: &str, mesh: &Mesh, cam: &Camera) -> Option<Order> {
    match name {
        "centroid" => Some(centroid_order(mesh, cam)),
        "mpvo" => Some(mpvo_order(mesh, cam)),
        "mpvonc" => Some(mpvonc_order(mesh, cam)),
        _ => None,
    }
}

/// View depth key of a point: depth along forward (orthographic) or distance from the eye
/// (perspective).
fn depth(cam: &Camera, p: DVec3) -> f64 {
    match cam.projection {
        Projection::Orthographic { .. } => (p - cam.eye).dot(cam.forward),
        Projection::Perspective { .. } => (p - cam.eye).length(),
    }
}

fn centroid(mesh: &Mesh, t: usize) -> DVec3 {
    let pos = mesh.positions();
    mesh.tets()[t]
        .iter()
        .fold(DVec3::ZERO, |a, &v| a + DVec3::from(pos[v as usize]))
        * 0.25
}

/// Maps an f64 to a u64 whose unsigned order is the float's total order.
fn order_key(x: f64) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 1 { !b } else { b | (1 << 63) }
}

/// Centroid sort: farthest centroid first; ties by index (deterministic).
pub fn centroid_order(mesh: &Mesh, cam: &Camera) -> Order {
    let t0 = Instant::now();
    let mut keyed: Vec<(u64, u32)> = (0..mesh.tets().len())
        .into_par_iter()
        .map(|i| (order_key(-depth(cam, centroid(mesh, i))), i as u32))
        .collect();
    keyed.par_sort_unstable();
    Order {
        tets: keyed.into_iter().map(|(_, i)| i).collect(),
        time: t0.elapsed(),
        cycles: 0,
    }
}

/// MPVO (Williams 1992): every interior face orders its two cells (the one the view ray
/// leaves through the face is in front); cells are emitted once every cell behind them is,
/// farthest centroid first among those ready (which makes the order deterministic and is
/// the usual heuristic for non-convex meshes, where boundary gaps are not ordered by the
/// faces). Exact for convex meshes whose visibility relation is acyclic; a cycle is broken
/// by emitting the farthest remaining cell and counted in [`Order::cycles`]. A face parallel
/// to the view rays gives no relation ([`face_relation`]). For non-convex meshes use
/// [`mpvonc_order`].
pub fn mpvo_order(mesh: &Mesh, cam: &Camera) -> Order {
    let t0 = Instant::now();
    let (tets, cycles) = topological_order(mesh, cam, &[]);
    Order {
        tets,
        time: t0.elapsed(),
        cycles,
    }
}

/// The order that face `f` of cell `t` gives: `1` when the neighbour across it lies behind
/// `t` (the view rays cross the face from `t` into it), `-1` when in front, `0` on the
/// boundary or where the face is parallel to the view rays (no ray crosses it: no order).
/// Evaluated on the lower-numbered cell's copy of the face, so that the two cells of a face
/// always see opposite relations (a face parallel to the rays, e.g. a grid face seen along an
/// axis, once released both its cells without either having counted the other).
fn face_relation(mesh: &Mesh, cam: &Camera, t: usize, f: usize) -> i8 {
    let Some((u, g)) = mesh.across(t, f) else {
        return 0;
    };
    let (owner, face, sign) = if t < u as usize {
        (t, f, 1)
    } else {
        (u as usize, g as usize, -1)
    };
    let s = face_side(cam, mesh.positions(), mesh.tets()[owner], &FACES[face]);
    if s > 0.0 {
        sign
    } else if s < 0.0 {
        -sign
    } else {
        0
    }
}

/// `n · view` for the outward normal `n` of `face` of `tet`: positive when the view rays
/// cross the face from `tet` to its neighbour.
fn face_side(cam: &Camera, pos: &[[f64; 3]], tet: [u32; 4], face: &[usize; 3]) -> f64 {
    let p = |k: usize| DVec3::from(pos[tet[face[k]] as usize]);
    let (a, b, c) = (p(0), p(1), p(2));
    // Outward normal: orient against the opposite vertex.
    let opp = (0..4)
        .find(|k| !face.contains(k))
        .expect("a face has 3 of 4 vertices");
    let mut n = (b - a).cross(c - a);
    if n.dot(DVec3::from(pos[tet[opp] as usize]) - a) > 0.0 {
        n = -n;
    }
    let view = match cam.projection {
        Projection::Orthographic { .. } => cam.forward,
        Projection::Perspective { .. } => (a + b + c) / 3.0 - cam.eye,
    };
    n.dot(view)
}

/// One crossing of a pixel-centre ray with a boundary face: its depth along the ray, the
/// cell, and whether the ray leaves the mesh there (`exit`) or enters it.
#[derive(Clone, Copy)]
struct Crossing {
    depth: f64,
    tet: u32,
    exit: bool,
}

/// Rows of pixels per band of the boundary-face pass (bands are processed in parallel; a
/// face is binned to every band its projected bounding box touches).
const BAND_ROWS: usize = 16;

/// MPVONC, exact for the image: MPVO's relations across interior faces (Williams 1992),
/// plus the relations that non-convex meshes need and faces cannot give: along the ray
/// through every pixel centre of `cam`, the boundary faces it crosses are sorted by depth,
/// and every cell the ray *enters* after leaving the mesh through another cell's face is
/// ordered behind that cell (Williams' MPVONC orders such gaps by the boundary faces'
/// depths per ray; here the rays are exactly the pixels PT shades). The union is
/// topologically sorted back to front (farthest centroid first among the ready cells, which
/// only makes the order deterministic).
///
/// Why it is exact: along one pixel ray, consecutive cells either share a face (an MPVO
/// relation), meet at an edge or vertex (ordered through the cells around it, as in MPVO's
/// convex case), or are separated by a gap outside the mesh, which the boundary relation of
/// that pixel orders. Each relation is true on every ray, because two convex cells with
/// disjoint interiors are separated by a plane; so in an acyclic mesh the topological order
/// composites every pixel in ray order, and PT with `exact` matches the ray caster. A cycle
/// (possible in any cell complex, or from overlapping cells) is broken by emitting the
/// farthest remaining cell and counted in [`Order::cycles`]. Cost: one pass over the
/// boundary faces' pixels, O(pixels × boundary depth complexity), and a sort of the crossings
/// per pixel.
pub fn mpvonc_order(mesh: &Mesh, cam: &Camera) -> Order {
    let t0 = Instant::now();
    let extra = boundary_relations(mesh, cam);
    let (tets, cycles) = topological_order(mesh, cam, &extra);
    Order {
        tets,
        time: t0.elapsed(),
        cycles,
    }
}

/// The back-to-front topological order of MPVO's relations across interior faces plus the
/// `extra` `(behind, front)` pairs (sorted by `behind`; none for MPVO, the boundary relations
/// for MPVONC): farthest centroid first among the ready cells, a cycle broken by emitting the
/// farthest remaining cell. Returns the order and the number of cycles broken.
fn topological_order(mesh: &Mesh, cam: &Camera, extra: &[(u32, u32)]) -> (Vec<u32>, usize) {
    let n = mesh.tets().len();
    let nb = mesh.neighbors();
    // CSR of the extra relations: `front` cells of each `behind` cell.
    let mut first = vec![0u32; n + 1];
    for &(b, _) in extra {
        first[b as usize + 1] += 1;
    }
    for i in 0..n {
        first[i + 1] += first[i];
    }
    let fronts: Vec<u32> = extra.iter().map(|&(_, f)| f).collect();
    let mut waiting: Vec<u32> = (0..n)
        .into_par_iter()
        .map(|t| {
            (0..4)
                .filter(|&f| face_relation(mesh, cam, t, f) > 0)
                .count() as u32
        })
        .collect();
    for &(_, f) in extra {
        waiting[f as usize] += 1;
    }
    let keys: Vec<u64> = (0..n)
        .into_par_iter()
        .map(|t| order_key(depth(cam, centroid(mesh, t))))
        .collect();
    let mut heap: BinaryHeap<(u64, u32)> = (0..n)
        .filter(|&t| waiting[t] == 0)
        .map(|t| (keys[t], t as u32))
        .collect();
    let mut done = vec![false; n];
    let mut out = Vec::with_capacity(n);
    let mut cycles = 0usize;
    let mut by_depth: Vec<u32> = Vec::new();
    let mut cursor = 0usize;
    while out.len() < n {
        let t = match heap.pop() {
            Some((_, t)) => t as usize,
            None => {
                if by_depth.is_empty() {
                    by_depth = (0..n as u32).collect();
                    by_depth.sort_unstable_by_key(|&t| std::cmp::Reverse(keys[t as usize]));
                }
                while done[by_depth[cursor] as usize] {
                    cursor += 1;
                }
                cycles += 1;
                by_depth[cursor] as usize
            }
        };
        if done[t] {
            continue;
        }
        done[t] = true;
        out.push(t as u32);
        let mut release = |u: usize, heap: &mut BinaryHeap<(u64, u32)>| {
            if !done[u] {
                waiting[u] = waiting[u].saturating_sub(1);
                if waiting[u] == 0 {
                    heap.push((keys[u], u as u32));
                }
            }
        };
        for (f, &u) in nb[t].iter().enumerate() {
            if u != BOUNDARY && face_relation(mesh, cam, t, f) < 0 {
                release(u as usize, &mut heap);
            }
        }
        for &u in &fronts[first[t] as usize..first[t + 1] as usize] {
            release(u as usize, &mut heap);
        }
    }
    (out, cycles)
}

/// The `(behind, front)` cell pairs found along the pixel-centre rays of `cam` between
/// boundary faces (sorted, without repeats): `front` is left by the ray, `behind` is
/// entered by it later (at a depth not less than the exit's).
fn boundary_relations(mesh: &Mesh, cam: &Camera) -> Vec<(u32, u32)> {
    let (w, h) = (cam.width as usize, cam.height as usize);
    if w == 0 || h == 0 {
        return Vec::new();
    }
    let pos = mesh.positions();
    let bands = h.div_ceil(BAND_ROWS);
    // Each boundary face with its pixel bounding box (`None`: a point behind a perspective
    // eye, so the face is tested by every pixel).
    let faces: Vec<(u32, [DVec3; 3], [usize; 4])> = mesh
        .boundary_faces()
        .par_iter()
        .filter_map(|bf| {
            let v = mesh
                .face(bf.tet as usize, bf.face as usize)
                .map(|i| DVec3::from(pos[i as usize]));
            let proj: Option<Vec<(f64, f64, f64)>> = v.iter().map(|&p| cam.project(p)).collect();
            let bbox = match proj {
                Some(q) => {
                    let (x0, x1) = min_max(q.iter().map(|p| p.0));
                    let (y0, y1) = min_max(q.iter().map(|p| p.1));
                    // Pixel centres i + 0.5 within [x0, x1], with a margin for rounding
                    // (the exact test below decides).
                    let lo = |a: f64| ((a - 0.5 - 1e-6).ceil().max(0.0)) as usize;
                    let hi =
                        |a: f64, m: usize| ((a - 0.5 + 1e-6).floor().min(m as f64 - 1.0)) as i64;
                    let (i0, i1, j0, j1) = (lo(x0), hi(x1, w), lo(y0), hi(y1, h));
                    if !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite())
                        || i1 < i0 as i64
                        || j1 < j0 as i64
                    {
                        return None;
                    }
                    [i0, i1 as usize, j0, j1 as usize]
                }
                None => [0, w - 1, 0, h - 1],
            };
            Some((bf.tet, v, bbox))
        })
        .collect();
    let mut per_band: Vec<Vec<u32>> = vec![Vec::new(); bands];
    for (k, f) in faces.iter().enumerate() {
        for band in per_band
            .iter_mut()
            .take(f.2[3] / BAND_ROWS + 1)
            .skip(f.2[2] / BAND_ROWS)
        {
            band.push(k as u32);
        }
    }
    let ortho = matches!(cam.projection, Projection::Orthographic { .. });
    let mut rel: Vec<(u32, u32)> = per_band
        .par_iter()
        .enumerate()
        .flat_map_iter(|(band, list)| {
            let rows = band * BAND_ROWS..((band + 1) * BAND_ROWS).min(h);
            let mut hits: Vec<Vec<Crossing>> = vec![Vec::new(); rows.len() * w];
            for &k in list {
                let (tet, v, bb) = faces[k as usize];
                let n = (v[1] - v[0]).cross(v[2] - v[0]);
                for j in bb[2].max(rows.start)..=bb[3].min(rows.end - 1) {
                    for i in bb[0]..=bb[1] {
                        let ray = cam.pixel_ray(i as u32, j as u32);
                        let Some(t) = ray_triangle(ray.origin, ray.dir, v) else {
                            continue;
                        };
                        if !ortho && t <= 0.0 {
                            continue;
                        }
                        let dn = n.dot(ray.dir);
                        if dn == 0.0 {
                            continue;
                        }
                        hits[(j - rows.start) * w + i].push(Crossing {
                            depth: t,
                            tet,
                            exit: dn > 0.0,
                        });
                    }
                }
            }
            let mut out = Vec::new();
            let mut exits: Vec<u32> = Vec::new();
            for px in &mut hits {
                if px.len() < 2 {
                    continue;
                }
                // By depth; at equal depth exits first (a ray through a point where two
                // parts touch leaves one and enters the other there).
                px.sort_unstable_by(|a, b| a.depth.total_cmp(&b.depth).then(b.exit.cmp(&a.exit)));
                exits.clear();
                let mut after_entry = false;
                for c in px.iter() {
                    if c.exit {
                        if after_entry {
                            exits.clear();
                            after_entry = false;
                        }
                        exits.push(c.tet);
                    } else {
                        after_entry = true;
                        out.extend(exits.iter().filter(|&&a| a != c.tet).map(|&a| (c.tet, a)));
                    }
                }
            }
            out
        })
        .collect();
    rel.par_sort_unstable();
    rel.dedup();
    rel
}

/// Smallest and largest of the values.
fn min_max(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    })
}

/// The ray parameter where `o + t·d` meets the triangle `v` (edges included), or `None`
/// (Möller–Trumbore; a ray in the triangle's plane meets nothing).
fn ray_triangle(o: DVec3, d: DVec3, v: [DVec3; 3]) -> Option<f64> {
    let (e1, e2) = (v[1] - v[0], v[2] - v[0]);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - v[0];
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let w = d.dot(q) * inv;
    if w < 0.0 || u + w > 1.0 {
        return None;
    }
    Some(e2.dot(q) * inv)
}
