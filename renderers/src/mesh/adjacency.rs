//! Face adjacency by sorting face keys (O(n log n)), duplicate detection, and coincident
//! points.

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

/// Errors on the first pair of tetrahedra with the same point set.
pub(crate) fn check_duplicates(
    tets: &[[u32; 4]],
    describe: impl Fn(usize) -> String,
    src: &str,
) -> Result<(), MeshError> {
    let mut keys: Vec<([u32; 4], u32)> = tets
        .par_iter()
        .enumerate()
        .map(|(i, t)| {
            let mut k = *t;
            k.sort_unstable();
            (k, i as u32)
        })
        .collect();
    keys.par_sort_unstable();
    let mut first: Option<(u32, u32, [u32; 4])> = None;
    let mut count = 0;
    for w in keys.windows(2) {
        if w[0].0 == w[1].0 {
            count += 1;
            first.get_or_insert((w[0].1, w[1].1, w[0].0));
        }
    }
    match first {
        None => Ok(()),
        Some((a, b, points)) => Err(MeshError::DuplicateTet {
            file: src.into(),
            first: describe(a as usize),
            second: describe(b as usize),
            points,
            count,
        }),
    }
}

/// Builds neighbours and boundary faces; errors on a face shared by more than two.
pub(crate) fn build(
    tets: &[[u32; 4]],
    describe: impl Fn(usize) -> String,
    src: &str,
) -> Result<Adjacency, MeshError> {
    let mut faces: Vec<([u32; 3], u32)> = tets
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, &t)| (0..4).map(move |f| (face_key(t, f), (i as u32) << 2 | f as u32)))
        .collect();
    faces.par_sort_unstable_by_key(|x| x.0);
    let mut neighbors = vec![[BOUNDARY; 4]; tets.len()];
    let mut boundary = Vec::new();
    let mut bad: Option<(usize, usize)> = None;
    let mut bad_count = 0;
    let mut i = 0;
    while i < faces.len() {
        let mut j = i + 1;
        while j < faces.len() && faces[j].0 == faces[i].0 {
            j += 1;
        }
        match j - i {
            1 => {
                let id = faces[i].1;
                boundary.push(BoundaryFace {
                    tet: id >> 2,
                    face: (id & 3) as u8,
                });
            }
            2 => {
                let (a, b) = (faces[i].1, faces[i + 1].1);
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
            .map(|x| describe((x.1 >> 2) as usize))
            .collect::<Vec<_>>()
            .join(", ");
        return Err(MeshError::NonManifold {
            file: src.into(),
            face: faces[i].0,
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
