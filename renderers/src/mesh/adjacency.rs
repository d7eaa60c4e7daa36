//! Face adjacency by sorting face keys (a counting sort on each key's smallest point
//! index, then each short bucket sorted, buckets in parallel: [`sorted_keys`]), duplicate
//! detection the same way, folded faces, and coincident points.

use super::MeshError;
use super::geometry::FACES;
use rayon::prelude::*;

/// The neighbour entry of a face on the boundary.
pub const BOUNDARY: u32 = u32::MAX;

/// One boundary face: face `face` (opposite vertex `face`, see [`FACES`]) of tetrahedron
/// `tet`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct BoundaryFace {
    /// The tetrahedron.
    pub tet: u32,
    /// Which of its faces.
    pub face: u8,
}

pub(crate) struct Adjacency {
    pub neighbors: Vec<[u32; 4]>,
    pub boundary: Vec<BoundaryFace>,
}

#[inline]
fn sorted3(a: u32, b: u32, c: u32) -> [u32; 3] {
    let (a, b) = if a < b { (a, b) } else { (b, a) };
    let (b, c) = if b < c { (b, c) } else { (c, b) };
    let (a, b) = if a < b { (a, b) } else { (b, a) };
    [a, b, c]
}

#[inline]
fn face_key(t: [u32; 4], f: usize) -> [u32; 3] {
    let [a, b, c] = FACES[f];
    sorted3(t[a], t[b], t[c])
}

/// A face key and its owner packed in one `u128`: the sorted point indices in the top 96
/// bits, `tet << 2 | face` in the low 32, so that one plain integer sort groups equal faces.
#[inline]
fn pack_face(k: [u32; 3], id: u32) -> u128 {
    (k[0] as u128) << 96 | (k[1] as u128) << 64 | (k[2] as u128) << 32 | id as u128
}

#[inline]
fn unpack_key(x: u128) -> [u32; 3] {
    [(x >> 96) as u32, (x >> 64) as u32, (x >> 32) as u32]
}

#[inline]
fn pack_tet(t: [u32; 4]) -> u128 {
    let mut k = t;
    k.sort_unstable();
    (k[0] as u128) << 96 | (k[1] as u128) << 64 | (k[2] as u128) << 32 | k[3] as u128
}

/// The `K` keys of every tetrahedron (`key(index, points)`), sorted ascending: the same
/// order as one sort of them all, made by a counting sort on the top 32 bits (the smallest
/// point index, below `n_points`) and then a sort of each bucket (a few dozen keys), the
/// buckets in parallel. Replaced `par_sort_unstable` of the face keys, about 260 → 70 M
/// instructions for the blunt fin's 749,272 faces (callgrind, one thread).
fn sorted_keys<const K: usize>(
    n_points: usize,
    tets: &[[u32; 4]],
    key: impl Fn(usize, [u32; 4]) -> [u128; K] + Sync,
) -> Vec<u128> {
    let keys: Vec<[u128; K]> = tets
        .par_iter()
        .enumerate()
        .map(|(i, &t)| key(i, t))
        .collect();
    let top = |k: u128| (k >> 96) as usize;
    // start[b]: where bucket b begins (after the prefix sum below).
    let mut start = vec![0u32; n_points + 1];
    for ks in &keys {
        for &k in ks {
            start[top(k) + 1] += 1;
        }
    }
    for b in 1..start.len() {
        start[b] += start[b - 1];
    }
    let mut out = vec![0u128; keys.len() * K];
    let mut fill = start.clone();
    for ks in &keys {
        for &k in ks {
            let slot = &mut fill[top(k)];
            out[*slot as usize] = k;
            *slot += 1;
        }
    }
    drop(keys);
    // Whole buckets to each task: ~64 groups of consecutive points.
    let per = n_points.div_ceil(64).max(1);
    let mut groups: Vec<(usize, usize, &mut [u128])> = Vec::with_capacity(65);
    let mut rest: &mut [u128] = &mut out;
    let mut b = 0;
    while b < n_points {
        let e = (b + per).min(n_points);
        let (g, r) = rest.split_at_mut((start[e] - start[b]) as usize);
        groups.push((b, e, g));
        rest = r;
        b = e;
    }
    groups.into_par_iter().for_each(|(b, e, g)| {
        let base = start[b];
        for w in start[b..=e].windows(2) {
            g[(w[0] - base) as usize..(w[1] - base) as usize].sort_unstable();
        }
    });
    out
}

/// Errors on the first pair of tetrahedra with the same point set.
pub(crate) fn check_duplicates(
    n_points: usize,
    tets: &[[u32; 4]],
    describe: impl Fn(usize) -> String,
    src: &str,
) -> Result<(), MeshError> {
    let keys = sorted_keys(n_points, tets, |_, t| [pack_tet(t)]);
    let count = keys.windows(2).filter(|w| w[0] == w[1]).count();
    if count == 0 {
        return Ok(());
    }
    // Rare path: find the first repeated set and the two cells that hold it.
    let dup = keys.windows(2).find(|w| w[0] == w[1]).map_or(0, |w| w[0]);
    let mut owners = tets
        .iter()
        .enumerate()
        .filter(|(_, t)| pack_tet(**t) == dup)
        .map(|(i, _)| i);
    let (a, b) = (owners.next().unwrap_or(0), owners.next().unwrap_or(0));
    let points = [
        (dup >> 96) as u32,
        (dup >> 64) as u32,
        (dup >> 32) as u32,
        dup as u32,
    ];
    Err(MeshError::DuplicateTet {
        file: src.into(),
        first: describe(a),
        second: describe(b),
        points,
        count,
    })
}

/// Builds neighbours and boundary faces; errors on a face shared by more than two.
pub(crate) fn build(
    n_points: usize,
    tets: &[[u32; 4]],
    describe: impl Fn(usize) -> String,
    src: &str,
) -> Result<Adjacency, MeshError> {
    let faces = sorted_keys::<4>(n_points, tets, |i, t| {
        std::array::from_fn(|f| pack_face(face_key(t, f), (i as u32) << 2 | f as u32))
    });
    let mut neighbors = vec![[BOUNDARY; 4]; tets.len()];
    let mut boundary = Vec::new();
    let mut bad: Option<(usize, usize)> = None;
    let mut bad_count = 0;
    let mut i = 0;
    while i < faces.len() {
        let key = faces[i] >> 32;
        let mut j = i + 1;
        while j < faces.len() && faces[j] >> 32 == key {
            j += 1;
        }
        match j - i {
            1 => {
                let id = faces[i] as u32;
                boundary.push(BoundaryFace {
                    tet: id >> 2,
                    face: (id & 3) as u8,
                });
            }
            2 => {
                let (a, b) = (faces[i] as u32, faces[i + 1] as u32);
                neighbors[(a >> 2) as usize][(a & 3) as usize] = b >> 2;
                neighbors[(b >> 2) as usize][(b & 3) as usize] = a >> 2;
            }
            _ => {
                bad_count += 1;
                bad.get_or_insert((i, j));
            }
        }
        i = j;
    }
    if let Some((i, j)) = bad {
        let records = faces[i..j]
            .iter()
            .map(|&x| describe((x as u32 >> 2) as usize))
            .collect::<Vec<_>>()
            .join(", ");
        return Err(MeshError::NonManifold {
            file: src.into(),
            face: unpack_key(faces[i]),
            n: j - i,
            records,
            count: bad_count,
        });
    }
    boundary.sort_unstable_by_key(|b| (b.tet, b.face));
    Ok(Adjacency {
        neighbors,
        boundary,
    })
}

/// How many boundary faces of `tets` are also faces of the `excluded` tetrahedra.
pub(crate) fn faces_matching(
    tets: &[[u32; 4]],
    boundary: &[BoundaryFace],
    excluded: &[[u32; 4]],
) -> usize {
    if excluded.is_empty() {
        return 0;
    }
    let mut keys: Vec<[u32; 3]> = excluded
        .iter()
        .flat_map(|&t| (0..4).map(move |f| face_key(t, f)))
        .collect();
    keys.sort_unstable();
    boundary
        .iter()
        .filter(|b| {
            keys.binary_search(&face_key(tets[b.tet as usize], b.face as usize))
                .is_ok()
        })
        .count()
}

/// How many points have the same position as another, earlier point.
pub(crate) fn coincident_points(p: &[[f64; 3]]) -> usize {
    let bits = |x: f64| if x == 0.0 { 0u64 } else { x.to_bits() };
    let mut keys: Vec<[u64; 3]> = p.par_iter().map(|q| q.map(bits)).collect();
    keys.par_sort_unstable();
    keys.windows(2).filter(|w| w[0] == w[1]).count()
}

/// One interior face whose two cells lie on the same side of it (a fold: the cells
/// overlap). `t < u`; `face` is the shared triangle's sorted point indices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Fold {
    pub t: u32,
    pub u: u32,
    pub face: [u32; 3],
}

/// Every interior face whose two opposite vertices lie on the same side of the face's
/// plane, in order of the first cell (see [`Mesh::build`](super::Mesh::build) for why the
/// side is decided without a tolerance of its own).
///
/// The side of each opposite vertex is the sign of the orientation determinant
/// `(b − a) × (c − a) · (d − a)` with the face's points `a, b, c` in one fixed order (the
/// first cell's outward winding) for both vertices.
pub(crate) fn folded_faces(p: &[[f64; 3]], tets: &[[u32; 4]], neighbors: &[[u32; 4]]) -> Vec<Fold> {
    use super::geometry::{cross, dot, sub};
    let orient = |f: [u32; 3], d: u32| {
        let a = p[f[0] as usize];
        dot(
            cross(sub(p[f[1] as usize], a), sub(p[f[2] as usize], a)),
            sub(p[d as usize], a),
        )
    };
    // Chunks of cells, each its own list, concatenated in order (a plain loop: the
    // `flat_map_iter` of `filter_map`s cost 2.5× the determinants).
    const CHUNK: usize = 4096;
    let parts: Vec<Vec<Fold>> = tets
        .par_chunks(CHUNK)
        .zip(neighbors.par_chunks(CHUNK))
        .enumerate()
        .map(|(c, (ts, ns))| {
            let mut out = Vec::new();
            for (k, (&tet, nb)) in ts.iter().zip(ns).enumerate() {
                let t = c * CHUNK + k;
                for f in 0..4 {
                    let u = nb[f];
                    if u == BOUNDARY || (u as usize) <= t {
                        continue;
                    }
                    let face = FACES[f].map(|i| tet[i]);
                    // The neighbour's point off the shared face: its four points are the
                    // face's three and that one (all distinct), so XOR leaves it.
                    let other = tets[u as usize];
                    let d_u =
                        other[0] ^ other[1] ^ other[2] ^ other[3] ^ face[0] ^ face[1] ^ face[2];
                    let (s_t, s_u) = (orient(face, tet[f]), orient(face, d_u));
                    if (s_t < 0.0) != (s_u < 0.0) {
                        continue;
                    }
                    out.push(Fold {
                        t: t as u32,
                        u,
                        face: sorted3(face[0], face[1], face[2]),
                    });
                }
            }
            out
        })
        .collect();
    parts.concat()
}
