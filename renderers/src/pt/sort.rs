//! Visibility orders: `centroid` (approximate) and `mpvo` (Williams 1992: exact for convex
//! acyclic meshes), both back to front.

use std::collections::BinaryHeap;
use std::time::Instant;

use glam::DVec3;
use rayon::prelude::*;

use super::Order;
use crate::camera::{Camera, Projection};
use crate::mesh::{BOUNDARY, FACES, Mesh};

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
/// by emitting the farthest remaining cell and counted in [`Order::cycles`].
pub fn mpvo_order(mesh: &Mesh, cam: &Camera) -> Order {
    let t0 = Instant::now();
    let n = mesh.tets().len();
    let pos = mesh.positions();
    let nb = mesh.neighbors();
    // behind[t] = number of neighbours that must be drawn before t.
    let behind: Vec<u8> = (0..n)
        .into_par_iter()
        .map(|t| {
            let tet = mesh.tets()[t];
            let mut c = 0u8;
            for (f, face) in FACES.iter().enumerate() {
                if nb[t][f] == BOUNDARY {
                    continue;
                }
                if neighbour_is_behind(cam, pos, tet, face) {
                    c += 1;
                }
            }
            c
        })
        .collect();
    let mut behind = behind;
    let keys: Vec<u64> = (0..n)
        .into_par_iter()
        .map(|t| order_key(depth(cam, centroid(mesh, t))))
        .collect();
    let mut heap: BinaryHeap<(u64, u32)> = (0..n)
        .filter(|&t| behind[t] == 0)
        .map(|t| (keys[t], t as u32))
        .collect();
    let mut done = vec![false; n];
    let mut out = Vec::with_capacity(n);
    let mut cycles = 0usize;
    // Remaining cells by depth, for breaking cycles.
    let mut by_depth: Vec<u32> = Vec::new();
    let mut cursor = 0usize;
    while out.len() < n {
        let t = match heap.pop() {
            Some((_, t)) => t as usize,
            None => {
                // A cycle (or a cell whose behind-count cannot drop): emit the farthest
                // remaining cell.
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
        let tet = mesh.tets()[t];
        for (f, face) in FACES.iter().enumerate() {
            let u = nb[t][f];
            if u == BOUNDARY || done[u as usize] {
                continue;
            }
            // t is behind u when u is in front of the face seen from t.
            if !neighbour_is_behind(cam, pos, tet, face) {
                let u = u as usize;
                behind[u] = behind[u].saturating_sub(1);
                if behind[u] == 0 {
                    heap.push((keys[u], u as u32));
                }
            }
        }
    }
    Order {
        tets: out,
        time: t0.elapsed(),
        cycles,
    }
}

/// True when the neighbour across `face` of `tet` lies behind `tet` as seen from the camera:
/// the view ray crosses the face from `tet` into the neighbour.
fn neighbour_is_behind(cam: &Camera, pos: &[[f64; 3]], tet: [u32; 4], face: &[usize; 3]) -> bool {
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
    n.dot(view) > 0.0
}
