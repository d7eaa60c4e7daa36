//! The tetrahedral mesh that every renderer draws: f64 points, named point scalars,
//! positively oriented tetrahedra, face adjacency, boundary faces, bounding box, per-tet
//! thickness and the scalar range, built from a [`RawMesh`] by [`Mesh::build`], which
//! validates the input and returns a [`ValidationReport`] inside the mesh.
//!
//! **Invariants** of a built [`Mesh`]: every tetrahedron has positive volume above
//! [`ZERO_VOLUME_REL`] (zero-volume input cells are excluded and counted); no two
//! tetrahedra share four points; each face is shared by at most two tetrahedra and
//! `neighbors` is symmetric; the two cells of every interior face lie on opposite sides of
//! it (no fold); every used point has finite coordinates and a finite active scalar.
//!
//! # Folded (overlapping) cells
//!
//! Two tetrahedra that share a face but lie on the same side of it overlap: every renderer
//! draws that region wrongly (PT twice, the ray caster with recovered steps). A mesh with
//! folds is **not refused**: a real grid can be folded at a few cells (the VTK combustor's
//! grid is inverted at two hexahedron corners: 4 folded faces, 2 cells of 215,040), and
//! refusing it would leave no way to render the rest. Instead each folded pair is resolved
//! by excluding one of its cells (the one in more folds, else the flatter by `|6V|/L³`, which
//! in a grid is the inverted corner cell) until no fold is left; the report lists the faces
//! and the excluded cells ([`ValidationReport::folded_faces`],
//! [`ValidationReport::folded_excluded`]), and [`ValidationReport::warning`] is the line that
//! every command prints on loading, so the image is never silently of a different mesh.
//! Overlaps between cells that share no face (interpenetrating parts) are not searched for.
//!
//! The side test needs no tolerance of its own: the side of the opposite vertex `d` of each
//! cell is the sign of the orientation determinant of the face's points `a, b, c` (in one
//! order for both cells) and `d`, all four points of that one cell. Its rounding error is at
//! most about `4.7e-15·L³` (Shewchuk's bound for the 3×3 determinant, `(7 + 56ε)ε` times its
//! permanent `≤ 6L³`, `L` the cell's longest edge), and every cell that reaches the test has
//! `|6V| > ZERO_VOLUME_REL·L³ = 1e-12·L³`, 200× more (near-coplanar cells are excluded as
//! zero-volume before): the sign is exact for every kept cell.

mod adjacency;
mod error;
mod geometry;
mod raw;
mod report;

pub use adjacency::{BOUNDARY, BoundaryFace};
pub use error::MeshError;
pub use geometry::{
    Aabb, EDGES, FACES, ZERO_VOLUME_REL, longest_edge, min_height, signed_volume6, thickness,
};
pub use raw::{RawMesh, Records, ScalarField, Withheld};

use rayon::prelude::*;
pub use report::{Finding, MAX_RECORDS, ValidationReport};

/// A validated, indexed tetrahedral mesh.
#[derive(Clone, Debug)]
pub struct Mesh {
    source: String,
    positions: Vec<[f64; 3]>,
    tets: Vec<[u32; 4]>,
    neighbors: Vec<[u32; 4]>,
    boundary: Vec<BoundaryFace>,
    thickness: Vec<f64>,
    fields: Vec<ScalarField>,
    withheld: Vec<Withheld>,
    active: usize,
    scalar_range: (f64, f64),
    used: Vec<bool>,
    bounds: Aabb,
    origin: Vec<u32>,
    records: Records,
    report: ValidationReport,
}

/// The field called `name` (exact, then ASCII case-insensitive) among `fields`; a
/// withheld name is refused with its reason, an unknown one with the names that exist.
fn find_field(
    source: &str,
    fields: &[ScalarField],
    withheld: &[Withheld],
    name: &str,
) -> Result<usize, MeshError> {
    let available = || {
        if fields.is_empty() {
            "none".into()
        } else {
            fields
                .iter()
                .map(|f| f.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        }
    };
    if let Some(i) = fields.iter().position(|f| f.name == name).or_else(|| {
        fields
            .iter()
            .position(|f| f.name.eq_ignore_ascii_case(name))
    }) {
        return Ok(i);
    }
    if let Some(w) = withheld.iter().find(|w| w.name.eq_ignore_ascii_case(name)) {
        return Err(MeshError::WithheldScalar {
            file: source.to_string(),
            name: w.name.clone(),
            reason: w.reason.clone(),
            available: available(),
        });
    }
    Err(MeshError::UnknownScalar {
        file: source.to_string(),
        name: name.to_string(),
        available: available(),
    })
}

/// Picks the field called `name` ([`find_field`]), else the default.
fn choose_field(raw: &RawMesh, name: Option<&str>) -> Result<usize, MeshError> {
    match name {
        Some(n) => find_field(&raw.source, &raw.fields, &raw.withheld, n),
        None => raw
            .default_field
            .or(if raw.fields.is_empty() { None } else { Some(0) })
            .ok_or_else(|| MeshError::NoScalar {
                file: raw.source.clone(),
                fix: "the file has no point data; for PLOT3D give the solution file with --q"
                    .into(),
            }),
    }
}

impl Mesh {
    /// Validates and indexes `raw`, with the point scalar `scalar` active (`None`: the
    /// loader's natural default). Repairs what is safe to repair (orientation), excludes
    /// zero-volume tetrahedra and one cell of each folded pair (module docs), and returns an
    /// error for everything else that a renderer cannot draw correctly (see [`MeshError`]).
    /// O(n log n) in the number of tetrahedra.
    pub fn build(raw: RawMesh, scalar: Option<&str>) -> Result<Mesh, MeshError> {
        let src = raw.source.clone();
        let n = raw.positions.len();
        if n as u64 >= BOUNDARY as u64 {
            return Err(MeshError::TooLarge {
                file: src,
                what: "points".into(),
                n: n as u64,
            });
        }
        if raw.tets.len() as u64 >= (1u64 << 30) {
            return Err(MeshError::TooLarge {
                file: src,
                what: "tetrahedra".into(),
                n: raw.tets.len() as u64,
            });
        }
        for f in &raw.fields {
            if f.values.len() != n {
                return Err(MeshError::Inconsistent {
                    file: src,
                    what: format!(
                        "point scalar '{}' has {} values for {n} points",
                        f.name,
                        f.values.len()
                    ),
                    fix: "give one value per point".into(),
                });
            }
        }
        let active = choose_field(&raw, scalar)?;
        let mut report = ValidationReport {
            source: src.clone(),
            input_tets: raw.tets.len(),
            notes: raw.notes.clone(),
            ..Default::default()
        };
        let p = &raw.positions;

        // Orientation and degeneracy, in input order.
        let mut kept: Vec<[u32; 4]> = Vec::with_capacity(raw.tets.len());
        let mut origin: Vec<u32> = Vec::with_capacity(raw.tets.len());
        let mut excluded: Vec<[u32; 4]> = Vec::new();
        let mut used_in = vec![false; n];
        for (i, t) in raw.tets.iter().enumerate() {
            for &v in t {
                // Loaders range-check already; a hand-built RawMesh may not have.
                if v as usize >= n {
                    return Err(MeshError::IndexOutOfRange {
                        file: src,
                        record: raw.records.describe(i),
                        index: v as i64,
                        n_points: n,
                    });
                }
                used_in[v as usize] = true;
            }
        }
        // Non-finite coordinates on used points are errors; check before any geometry.
        let mut first_bad: Option<(usize, f64)> = None;
        let mut bad_used = 0;
        for (i, q) in p.iter().enumerate() {
            if let Some(&x) = q.iter().find(|x| !x.is_finite()) {
                if used_in[i] {
                    bad_used += 1;
                    first_bad.get_or_insert((i, x));
                } else {
                    report.non_finite_unused += 1;
                }
            }
        }
        if let Some((vertex, value)) = first_bad {
            return Err(MeshError::NonFinite {
                file: src,
                what: "coordinate".into(),
                vertex,
                value,
                count: bad_used,
            });
        }
        for (fi, f) in raw.fields.iter().enumerate() {
            let mut first: Option<(usize, f64)> = None;
            let mut count = 0;
            for (i, &x) in f.values.iter().enumerate() {
                if !x.is_finite() {
                    if used_in[i] {
                        count += 1;
                        first.get_or_insert((i, x));
                    } else {
                        report.non_finite_unused += 1;
                    }
                }
            }
            if let Some((vertex, value)) = first {
                if fi == active {
                    return Err(MeshError::NonFinite {
                        file: src,
                        what: format!("scalar '{}'", f.name),
                        vertex,
                        value,
                        count,
                    });
                }
                report.notes.push(format!(
                    "scalar '{}' is non-finite on {count} used points (first: point {vertex} = \
                     {value}); it cannot be rendered",
                    f.name
                ));
            }
        }
        // Classify in parallel (0: zero volume, 1: repeated point, -1: inverted, 2: fine),
        // then record sequentially so that reports list records in input order.
        // The longest edge is kept for the thickness (the same edges whatever the order).
        let class: Vec<(i8, f64)> = raw
            .tets
            .par_iter()
            .map(|&t| {
                let repeated = (0..4).any(|a| (a + 1..4).any(|b| t[a] == t[b]));
                if repeated {
                    return (1, 0.0);
                }
                let v6 = signed_volume6(p, t);
                let l = longest_edge(p, t);
                let c = if v6.abs() <= ZERO_VOLUME_REL * l * l * l {
                    0
                } else if v6 < 0.0 {
                    -1
                } else {
                    2
                };
                (c, l)
            })
            .collect();
        for (i, (&t, &(c, _))) in raw.tets.iter().zip(&class).enumerate() {
            let repeated = c == 1;
            if c == 0 || repeated {
                report.zero_volume.push(|| {
                    let why = if repeated {
                        "repeated point index"
                    } else {
                        "coincident or coplanar points"
                    };
                    format!("{} {t:?}: {why}", raw.records.describe(i))
                });
                excluded.push(t);
                continue;
            }
            let t = if c < 0 {
                report.reoriented.push(|| raw.records.describe(i));
                [t[0], t[1], t[3], t[2]]
            } else {
                t
            };
            kept.push(t);
            origin.push(i as u32);
        }
        if kept.is_empty() {
            return Err(MeshError::NoTets {
                file: src,
                why: if raw.tets.is_empty() {
                    "the input has no tetrahedra".into()
                } else {
                    format!("all {} tetrahedra have zero volume", raw.tets.len())
                },
            });
        }

        adjacency::check_duplicates(n, &kept, |t| raw.records.describe(origin[t] as usize), &src)?;
        let mut adj =
            adjacency::build(n, &kept, |t| raw.records.describe(origin[t] as usize), &src)?;
        // Folds: both cells of an interior face on one side of it. Excluding cells only
        // removes faces, so the rebuilt adjacency cannot fail; each round excludes at least
        // one cell, so the loop ends.
        loop {
            let folds = adjacency::folded_faces(p, &kept, &adj.neighbors);
            if folds.is_empty() {
                break;
            }
            let mut in_folds = vec![0u32; kept.len()];
            for fo in &folds {
                in_folds[fo.t as usize] += 1;
                in_folds[fo.u as usize] += 1;
            }
            let flatness =
                |t: usize| signed_volume6(p, kept[t]).abs() / longest_edge(p, kept[t]).powi(3);
            let mut drop = vec![false; kept.len()];
            for fo in &folds {
                let (t, u) = (fo.t as usize, fo.u as usize);
                report.folded_faces.push(|| {
                    format!(
                        "{} and {} across face {:?}",
                        raw.records.describe(origin[t] as usize),
                        raw.records.describe(origin[u] as usize),
                        fo.face
                    )
                });
                // The cell in more folds, else the flatter one (a fold is usually one
                // inverted, thin cell), else the later one.
                let pick = match in_folds[t].cmp(&in_folds[u]) {
                    std::cmp::Ordering::Greater => t,
                    std::cmp::Ordering::Less => u,
                    std::cmp::Ordering::Equal if flatness(t) < flatness(u) => t,
                    std::cmp::Ordering::Equal => u,
                };
                drop[pick] = true;
            }
            let mut i = 0;
            kept.retain(|&t| {
                let keep = !drop[i];
                if !keep {
                    report
                        .folded_excluded
                        .push(|| raw.records.describe(origin[i] as usize));
                    excluded.push(t);
                }
                i += 1;
                keep
            });
            let mut i = 0;
            origin.retain(|_| {
                i += 1;
                !drop[i - 1]
            });
            if kept.is_empty() {
                return Err(MeshError::NoTets {
                    file: src,
                    why: "every tetrahedron overlaps a neighbour across a folded face".into(),
                });
            }
            adj = adjacency::build(n, &kept, |t| raw.records.describe(origin[t] as usize), &src)?;
        }
        report.faces_opened_by_exclusion =
            adjacency::faces_matching(&kept, &adj.boundary, &excluded);

        let mut used = vec![false; n];
        for t in &kept {
            for &v in t {
                used[v as usize] = true;
            }
        }
        for (i, &u) in used.iter().enumerate() {
            if !u {
                report.unused_vertices.push(|| format!("point {i}"));
            }
        }
        report.coincident_vertices = adjacency::coincident_points(p);

        let mut bounds = Aabb::EMPTY;
        for (q, &u) in p.iter().zip(&used) {
            if u {
                bounds.include(*q);
            }
        }
        // = `thickness(p, t)` of each kept cell (its longest edge, found by the classification).
        let thick: Vec<f64> = origin.iter().map(|&o| class[o as usize].1).collect();
        let scalar_range = range_over(&raw.fields[active].values, &used);
        Ok(Mesh {
            source: src,
            positions: raw.positions,
            tets: kept,
            neighbors: adj.neighbors,
            boundary: adj.boundary,
            thickness: thick,
            fields: raw.fields,
            withheld: raw.withheld,
            active,
            scalar_range,
            used,
            bounds,
            origin,
            records: raw.records,
            report,
        })
    }

    /// The file or preset it came from.
    pub fn source(&self) -> &str {
        &self.source
    }
    /// Point positions (including unused points).
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.positions
    }
    /// f32 copies of the positions, for renderers that want them.
    pub fn positions_f32(&self) -> Vec<[f32; 3]> {
        self.positions
            .iter()
            .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
            .collect()
    }
    /// The renderable tetrahedra, positively oriented (see [`signed_volume6`]).
    pub fn tets(&self) -> &[[u32; 4]] {
        &self.tets
    }
    /// `neighbors()[t][i]`: the tetrahedron across face `i` of `t` (the face opposite
    /// vertex `i`, [`FACES`]), or [`BOUNDARY`].
    pub fn neighbors(&self) -> &[[u32; 4]] {
        &self.neighbors
    }
    /// Across face `f` of tetrahedron `t`: the neighbour and which of *its* faces is the
    /// shared one (the face opposite its only point not in `t`), or `None` on the boundary.
    pub fn across(&self, t: usize, f: usize) -> Option<(u32, u8)> {
        let o = self.neighbors[t][f];
        if o == BOUNDARY {
            return None;
        }
        let mine = self.tets[t];
        let theirs = self.tets[o as usize];
        let g = (0..4).find(|&g| !mine.contains(&theirs[g]))?;
        Some((o, g as u8))
    }
    /// The boundary faces (including those of internal cavities and seams).
    pub fn boundary_faces(&self) -> &[BoundaryFace] {
        &self.boundary
    }
    /// Per-tetrahedron thickness `l_max` (its longest edge; see [`thickness`]).
    pub fn thickness(&self) -> &[f64] {
        &self.thickness
    }
    /// The largest thickness over the mesh: the `l_max` a segment table must cover.
    pub fn max_thickness(&self) -> f64 {
        self.thickness.iter().copied().fold(0.0, f64::max)
    }
    /// Bounding box of the used points.
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }
    /// All point scalars.
    pub fn fields(&self) -> &[ScalarField] {
        &self.fields
    }
    /// The scalars the format names but this file does not carry meaningfully, and why.
    pub fn withheld(&self) -> &[Withheld] {
        &self.withheld
    }
    /// The active scalar's values, one per point.
    pub fn scalar(&self) -> &[f64] {
        &self.fields[self.active].values
    }
    /// The active scalar's name.
    pub fn scalar_name(&self) -> &str {
        &self.fields[self.active].name
    }
    /// `(min, max)` of the active scalar over the used points.
    pub fn scalar_range(&self) -> (f64, f64) {
        self.scalar_range
    }
    /// Makes another field active (validated like at build time).
    pub fn set_scalar(&mut self, name: &str) -> Result<(), MeshError> {
        let i = find_field(&self.source, &self.fields, &self.withheld, name)?;
        let f = &self.fields[i];
        if let Some(v) = (0..f.values.len()).find(|&v| self.used[v] && !f.values[v].is_finite()) {
            return Err(MeshError::NonFinite {
                file: self.source.clone(),
                what: format!("scalar '{}'", f.name),
                vertex: v,
                value: f.values[v],
                count: (0..f.values.len())
                    .filter(|&v| self.used[v] && !f.values[v].is_finite())
                    .count(),
            });
        }
        self.scalar_range = range_over(&f.values, &self.used);
        self.active = i;
        Ok(())
    }
    /// Whether point `v` is used by a tetrahedron.
    pub fn is_used(&self, v: usize) -> bool {
        self.used[v]
    }
    /// Number of used points.
    pub fn used_points(&self) -> usize {
        self.used.iter().filter(|&&u| u).count()
    }
    /// The input record (cell, hexahedron piece) that tetrahedron `t` came from.
    pub fn describe_tet(&self, t: usize) -> String {
        self.records.describe(self.origin[t] as usize)
    }
    /// What validation found.
    pub fn report(&self) -> &ValidationReport {
        &self.report
    }
    /// Six times the volume of tetrahedron `t` (positive).
    pub fn volume6(&self, t: usize) -> f64 {
        signed_volume6(&self.positions, self.tets[t])
    }
    /// The outward-ordered points of face `f` of tetrahedron `t`.
    pub fn face(&self, t: usize, f: usize) -> [u32; 3] {
        let tet = self.tets[t];
        FACES[f].map(|i| tet[i])
    }
}

fn range_over(values: &[f64], used: &[bool]) -> (f64, f64) {
    let mut r = (f64::INFINITY, f64::NEG_INFINITY);
    for (&v, &u) in values.iter().zip(used) {
        if u {
            r.0 = r.0.min(v);
            r.1 = r.1.max(v);
        }
    }
    r
}
