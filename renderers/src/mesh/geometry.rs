//! Tetrahedron geometry: orientation, the face convention, and the thickness `l_max`.

/// The faces of a positively oriented tetrahedron `[v0, v1, v2, v3]`: face `i` is the
/// triangle opposite vertex `i`, listed counter-clockwise seen from outside (its normal
/// `(b − a) × (c − a)` points out of the tetrahedron).
pub const FACES: [[usize; 3]; 4] = [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]];

/// The six edges as vertex-slot pairs.
pub const EDGES: [[usize; 2]; 6] = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]];

/// A tetrahedron counts as zero-volume when `|6V| ≤ ZERO_VOLUME_REL · L³`, `L` its longest
/// edge. Rounding error of the f64 determinant is a few ulps of `L³` (≈1e-15 relative), and
/// the thinnest tetrahedra that the generators make on purpose (the `slivers` preset) have
/// `6V/L³ ≈ 1e-7`; 1e-12 sits far from both. The blunt fin's collapsed tetrahedra have
/// exactly coincident points, so their determinant is exactly 0.
pub const ZERO_VOLUME_REL: f64 = 1e-12;

#[inline]
pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
fn norm2(a: [f64; 3]) -> f64 {
    dot(a, a)
}

/// Six times the signed volume, `(b − a) × (c − a) · (d − a)`: positive for VTK's vertex
/// order (vertex 3 on the side that the counter-clockwise triangle 0-1-2 faces).
#[inline]
pub fn signed_volume6(p: &[[f64; 3]], t: [u32; 4]) -> f64 {
    let a = p[t[0] as usize];
    let b = p[t[1] as usize];
    let c = p[t[2] as usize];
    let d = p[t[3] as usize];
    dot(cross(sub(b, a), sub(c, a)), sub(d, a))
}

/// The longest edge length of the tetrahedron.
#[inline]
pub fn longest_edge(p: &[[f64; 3]], t: [u32; 4]) -> f64 {
    let mut m = 0.0_f64;
    for [i, j] in EDGES {
        m = m.max(norm2(sub(p[t[i] as usize], p[t[j] as usize])));
    }
    m.sqrt()
}

/// The tetrahedron's thickness `l_max`: the largest distance a straight ray can travel
/// inside it, i.e. the supremum of its chord lengths.
///
/// A chord's length is a convex function of its two end points, so over the convex
/// tetrahedron it is largest at a pair of vertices: `l_max` is exactly the **longest edge**.
/// (Every vertex-to-opposite-face height is at most the distance from that vertex to a
/// vertex of the face, i.e. at most an edge, so "max over heights and edges" is the same
/// number.) This is the `l` the segment tables must cover for this tetrahedron under any
/// view, orthographic or perspective.
#[inline]
pub fn thickness(p: &[[f64; 3]], t: [u32; 4]) -> f64 {
    longest_edge(p, t)
}

/// The smallest vertex-to-opposite-face height, `6V / (2 · largest face area)`: how thin a
/// tetrahedron is (slivers and flat tetrahedra have a tiny value against their edges).
pub fn min_height(p: &[[f64; 3]], t: [u32; 4]) -> f64 {
    let v6 = signed_volume6(p, t).abs();
    let mut amax2 = 0.0_f64;
    for f in FACES {
        let a = p[t[f[0]] as usize];
        let n = cross(sub(p[t[f[1]] as usize], a), sub(p[t[f[2]] as usize], a));
        amax2 = amax2.max(norm2(n));
    }
    if amax2 == 0.0 { 0.0 } else { v6 / amax2.sqrt() }
}

/// Axis-aligned bounding box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Smallest corner.
    pub min: [f64; 3],
    /// Largest corner.
    pub max: [f64; 3],
}

impl Aabb {
    /// The empty box (min = +∞, max = −∞).
    pub const EMPTY: Aabb = Aabb {
        min: [f64::INFINITY; 3],
        max: [f64::NEG_INFINITY; 3],
    };

    /// Grows the box to hold `p`.
    #[inline]
    pub fn include(&mut self, p: [f64; 3]) {
        for (a, &x) in p.iter().enumerate() {
            self.min[a] = self.min[a].min(x);
            self.max[a] = self.max[a].max(x);
        }
    }

    /// Edge lengths.
    pub fn size(&self) -> [f64; 3] {
        sub(self.max, self.min)
    }

    /// Centre.
    pub fn center(&self) -> [f64; 3] {
        [
            0.5 * (self.min[0] + self.max[0]),
            0.5 * (self.min[1] + self.max[1]),
            0.5 * (self.min[2] + self.max[2]),
        ]
    }

    /// Length of the diagonal.
    pub fn diagonal(&self) -> f64 {
        norm2(self.size()).sqrt()
    }
}
