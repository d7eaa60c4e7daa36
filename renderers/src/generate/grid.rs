//! The five-tetrahedra split of a structured grid, alternating the two mirror patterns by
//! the parity of `i + j + k` so that the face diagonals of neighbouring hexahedra match.

/// Corner `c` of a hexahedron is at offset `(c & 1, (c >> 1) & 1, (c >> 2) & 1)` from its
/// lowest corner. In the "even" pattern the central tetrahedron joins the corners whose
/// offset sum is even (0, 3, 5, 6) and the four corner tetrahedra sit at the odd corners;
/// the "odd" pattern is its mirror image. Used with pattern = parity of `i + j + k`, every
/// face diagonal joins the two corners of that face whose global `i + j + k` is even, so the
/// split is conforming.
const PATTERNS: [[[usize; 4]; 5]; 2] = [
    [
        [0, 3, 5, 6],
        [1, 0, 3, 5],
        [2, 0, 3, 6],
        [4, 0, 5, 6],
        [7, 3, 5, 6],
    ],
    [
        [1, 2, 4, 7],
        [0, 1, 2, 4],
        [3, 1, 2, 7],
        [5, 1, 4, 7],
        [6, 2, 4, 7],
    ],
];

/// [`PATTERNS`] with each tetrahedron ordered to have positive volume in a right-handed
/// (i, j, k) grid, so that validation re-orients only what a left-handed or folded grid
/// inverts.
fn oriented_patterns() -> [[[usize; 4]; 5]; 2] {
    let corner = |c: usize| [(c & 1) as f64, ((c >> 1) & 1) as f64, ((c >> 2) & 1) as f64];
    let p: Vec<[f64; 3]> = (0..8).map(corner).collect();
    let mut out = PATTERNS;
    for pat in &mut out {
        for t in pat.iter_mut() {
            let v = crate::mesh::signed_volume6(&p, t.map(|x| x as u32));
            if v < 0.0 {
                t.swap(2, 3);
            }
        }
    }
    out
}

/// The linear point index of `(i, j, k)` with `i` fastest.
#[inline]
pub fn point_index(dims: [usize; 3], i: usize, j: usize, k: usize) -> usize {
    i + dims[0] * (j + dims[1] * k)
}

/// Tetrahedra of the parity five-split of a grid with `dims` points per axis, skipping the
/// hexahedra for which `keep(i, j, k)` is false. Returns the tetrahedra and, for each, its
/// origin `hex * 5 + piece` with `hex` the linear cell index (i fastest).
pub fn five_split(
    dims: [usize; 3],
    mut keep: impl FnMut(usize, usize, usize) -> bool,
) -> (Vec<[u32; 4]>, Vec<u32>) {
    let pats = oriented_patterns();
    let [ni, nj, nk] = dims.map(|d| d.saturating_sub(1));
    let mut tets = Vec::with_capacity(5 * ni * nj * nk);
    let mut origin = Vec::with_capacity(5 * ni * nj * nk);
    for k in 0..nk {
        for j in 0..nj {
            for i in 0..ni {
                if !keep(i, j, k) {
                    continue;
                }
                let hex = i + ni * (j + nj * k);
                let c: [u32; 8] = std::array::from_fn(|c| {
                    point_index(dims, i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1)) as u32
                });
                for (piece, t) in pats[(i + j + k) & 1].iter().enumerate() {
                    tets.push(t.map(|x| c[x]));
                    origin.push((hex * 5 + piece) as u32);
                }
            }
        }
    }
    (tets, origin)
}
