//! The validation report that [`Mesh::build`](super::Mesh::build) returns with the mesh:
//! what was repaired, excluded or suspicious, with the first few records of each.

use std::fmt;

/// How many example records each report entry keeps.
pub const MAX_RECORDS: usize = 5;

/// A count with its first few example records.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Finding {
    /// How many.
    pub count: usize,
    /// The first [`MAX_RECORDS`] of them, as descriptions.
    pub examples: Vec<String>,
}

impl Finding {
    /// Counts one more, keeping its description if there is room.
    pub fn push(&mut self, describe: impl FnOnce() -> String) {
        if self.examples.len() < MAX_RECORDS {
            self.examples.push(describe());
        }
        self.count += 1;
    }

    fn fmt_line(&self, f: &mut fmt::Formatter<'_>, label: &str) -> fmt::Result {
        write!(f, "  {label}: {}", self.count)?;
        if !self.examples.is_empty() {
            let more = if self.count > self.examples.len() {
                ", ..."
            } else {
                ""
            };
            write!(f, " (e.g. {}{more})", self.examples.join("; "))?;
        }
        writeln!(f)
    }
}

/// What validation found and did. Errors are not here: they are [`MeshError`](super::MeshError)s.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ValidationReport {
    /// The file or preset.
    pub source: String,
    /// Tetrahedra delivered by the loader (before exclusions).
    pub input_tets: usize,
    /// Tetrahedra with negative volume, re-oriented (two vertices swapped).
    pub reoriented: Finding,
    /// Zero-volume tetrahedra (coincident or coplanar points, see
    /// [`ZERO_VOLUME_REL`](super::ZERO_VOLUME_REL)), excluded from rendering.
    pub zero_volume: Finding,
    /// Interior faces whose two cells lie on the same side of the face's plane: the cells
    /// overlap (a folded mesh, e.g. a grid inverted at a corner). Each example names the
    /// two cell records and the shared face. See
    /// [`Mesh::build`](super::Mesh::build) for the test and why it needs no tolerance of
    /// its own.
    pub folded_faces: Finding,
    /// The cells excluded to resolve the folds (of each folded pair, the one in more folds,
    /// else the flatter one by `|6V|/L³`), until no folded face is left.
    pub folded_excluded: Finding,
    /// Boundary faces that exist only because a zero-volume or folded neighbour was
    /// excluded.
    pub faces_opened_by_exclusion: usize,
    /// Points that no kept tetrahedron uses (blanked cells, stray points).
    pub unused_vertices: Finding,
    /// Points whose position equals another point's (seams, collapsed edges): they do not
    /// share index, so faces across them are boundary faces.
    pub coincident_vertices: usize,
    /// Non-finite values on points no tetrahedron uses (harmless, reported).
    pub non_finite_unused: usize,
    /// Remarks from the loader (skipped cells, blanking, scalar choice).
    pub notes: Vec<String>,
}

impl ValidationReport {
    /// The warning a command prints when it loads this mesh, or `None`: folded (overlapping)
    /// cells change the image, so they are never only in the report.
    pub fn warning(&self) -> Option<String> {
        (self.folded_faces.count > 0).then(|| {
            format!(
                "warning: {}: {} interior faces have both cells on the same side (the cells \
                 overlap: the mesh is folded there, e.g. {}); {} cells excluded from rendering \
                 ({}); repair the mesh there for an image of all cells",
                self.source,
                self.folded_faces.count,
                self.folded_faces
                    .examples
                    .first()
                    .map_or("", String::as_str),
                self.folded_excluded.count,
                self.folded_excluded.examples.join("; ")
            )
        })
    }

    /// The note a command prints when it loads this mesh with zero-volume cells, or `None`:
    /// they add nothing to an image, but the drawn count is short of the file's by them,
    /// which should not be a puzzle (`ptbench mesh-info` lists them).
    pub fn note(&self) -> Option<String> {
        (self.zero_volume.count > 0).then(|| {
            format!(
                "note: {}: {} of {} cells have zero volume (coincident or coplanar points, or a \
                 repeated index) and are not drawn, which leaves the image as it is; \
                 `ptbench mesh-info` lists them",
                self.source, self.zero_volume.count, self.input_tets
            )
        })
    }

    /// True when nothing was repaired, excluded or noted as suspicious.
    pub fn is_clean(&self) -> bool {
        self.reoriented.count == 0
            && self.zero_volume.count == 0
            && self.folded_faces.count == 0
            && self.unused_vertices.count == 0
            && self.non_finite_unused == 0
    }
}

impl fmt::Display for ValidationReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "validation of {}:", self.source)?;
        writeln!(f, "  input tetrahedra: {}", self.input_tets)?;
        self.reoriented.fmt_line(f, "re-oriented (were negative)")?;
        self.zero_volume
            .fmt_line(f, "zero-volume, excluded from rendering")?;
        self.folded_faces.fmt_line(
            f,
            "folded faces (both cells on one side: overlapping cells)",
        )?;
        if self.folded_faces.count > 0 {
            self.folded_excluded
                .fmt_line(f, "folded cells, excluded from rendering")?;
        }
        if self.faces_opened_by_exclusion > 0 {
            writeln!(
                f,
                "  boundary faces opened by that exclusion: {}",
                self.faces_opened_by_exclusion
            )?;
        }
        self.unused_vertices.fmt_line(f, "unused points")?;
        writeln!(
            f,
            "  points coinciding with another point: {}",
            self.coincident_vertices
        )?;
        if self.non_finite_unused > 0 {
            writeln!(
                f,
                "  non-finite values on unused points: {}",
                self.non_finite_unused
            )?;
        }
        for n in &self.notes {
            writeln!(f, "  note: {n}")?;
        }
        Ok(())
    }
}
