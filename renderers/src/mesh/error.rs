//! The one error type of the mesh layer: every variant names the file (or preset), the
//! record or byte offset, and says how to fix the input.

use std::path::PathBuf;

/// Why a mesh could not be loaded, generated or indexed.
///
/// `file` is the path as given (or `preset:NAME` for a generated mesh); `record` strings
/// are the loader's own description of a cell ("cell 17", "hexahedron (i,j,k) = (3,4,5),
/// tetrahedron 2 of 5", ...).
#[derive(thiserror::Error, Debug)]
#[non_exhaustive]
pub enum MeshError {
    /// The file could not be read at all.
    #[error("{file}: cannot read: {err}")]
    Io {
        /// The path.
        file: String,
        /// The operating-system error (in the message; not a `source`, which error chains
        /// would print a second time: "Is a directory (os error 21): Is a directory …").
        err: std::io::Error,
    },
    /// A header line or token is not what the format requires.
    #[error("{file}: {at}: expected {expected}, found {found:?}; {fix}")]
    Syntax {
        /// The path.
        file: String,
        /// Where: "line L (byte B)" for text, "byte B" for binary.
        at: String,
        /// What the format requires here.
        expected: String,
        /// What the file holds there (shortened).
        found: String,
        /// How to repair the input.
        fix: String,
    },
    /// The file ends before the data its header announces.
    #[error(
        "{file}: truncated: {what} needs {needed} bytes from byte {offset}, but the file has \
         {len} bytes; the file was cut short, or its header counts are wrong"
    )]
    Truncated {
        /// The path.
        file: String,
        /// What was being read.
        what: String,
        /// Byte offset where that read starts.
        offset: u64,
        /// Bytes it needs.
        needed: u64,
        /// The file's length.
        len: u64,
    },
    /// Two parts of the input disagree (e.g. grid and solution dimensions).
    #[error("{file}: {what}; {fix}")]
    Inconsistent {
        /// The path.
        file: String,
        /// What disagrees.
        what: String,
        /// How to repair the input.
        fix: String,
    },
    /// A 3D cell type this loader neither renders nor splits.
    #[error(
        "{file}: cell {cell} has VTK cell type {cell_type} ({name}); only tetrahedra (10) are \
         used, and voxels (11), hexahedra (12), wedges (13) and pyramids (14) are split; \
         tetrahedralise the mesh first (e.g. ParaView's Tetrahedralize filter)"
    )]
    UnsupportedCell {
        /// The path.
        file: String,
        /// 0-based cell index.
        cell: usize,
        /// The VTK cell type number.
        cell_type: i64,
        /// Its VTK name.
        name: &'static str,
    },
    /// A cell refers to a point that does not exist.
    #[error(
        "{file}: {record} refers to point {index}, but there are {n_points} points \
         (0-based indices 0..{n_points}); fix the connectivity or the point count"
    )]
    IndexOutOfRange {
        /// The path.
        file: String,
        /// The cell.
        record: String,
        /// The offending index as stored.
        index: i64,
        /// Number of points.
        n_points: usize,
    },
    /// A NaN or infinite coordinate or scalar on a vertex that a tetrahedron uses.
    #[error(
        "{file}: {what} of point {vertex} is {value} ({count} such values); every used \
         vertex needs finite values: repair or remove those points"
    )]
    NonFinite {
        /// The path.
        file: String,
        /// "coordinate" or "scalar 'NAME'".
        what: String,
        /// The first such vertex.
        vertex: usize,
        /// Its value.
        value: f64,
        /// How many values are non-finite.
        count: usize,
    },
    /// More than two tetrahedra share one triangle.
    #[error(
        "{file}: non-manifold: the face with points {face:?} is shared by {n} tetrahedra \
         ({records}); {count} faces are shared by more than two; a tetrahedral mesh has at most \
         two cells per face: remove overlapping cells"
    )]
    NonManifold {
        /// The path.
        file: String,
        /// The face's three point indices (sorted).
        face: [u32; 3],
        /// How many tetrahedra share it.
        n: usize,
        /// The sharing cells.
        records: String,
        /// How many faces are non-manifold.
        count: usize,
    },
    /// Two tetrahedra have the same four points.
    #[error(
        "{file}: duplicate tetrahedron: {first} and {second} have the same points {points:?} \
         ({count} duplicates); remove the repeated cells"
    )]
    DuplicateTet {
        /// The path.
        file: String,
        /// The earlier cell.
        first: String,
        /// The later cell.
        second: String,
        /// The shared points (sorted).
        points: [u32; 4],
        /// How many duplicates there are.
        count: usize,
    },
    /// The requested scalar does not exist.
    #[error("{file}: no point scalar named '{name}'; available: {available}")]
    UnknownScalar {
        /// The path.
        file: String,
        /// The requested name.
        name: String,
        /// The names that exist.
        available: String,
    },
    /// The requested scalar is named by the format but not carried by this file.
    #[error("{file}: point scalar '{name}' is not offered: {reason}; available: {available}")]
    WithheldScalar {
        /// The path.
        file: String,
        /// The requested name.
        name: String,
        /// Why the file does not carry it.
        reason: String,
        /// The names that exist.
        available: String,
    },
    /// The mesh carries no point scalar at all.
    #[error("{file}: no point scalar to render; {fix}")]
    NoScalar {
        /// The path.
        file: String,
        /// How to get one.
        fix: String,
    },
    /// Nothing renderable is left.
    #[error("{file}: no tetrahedra to render ({why})")]
    NoTets {
        /// The path.
        file: String,
        /// Why none are left.
        why: String,
    },
    /// More points or cells than the `u32` indices hold.
    #[error("{file}: {what} = {n} exceeds the u32 index limit; split the mesh")]
    TooLarge {
        /// The path.
        file: String,
        /// What is too large.
        what: String,
        /// How many.
        n: u64,
    },
    /// `--mesh NAME` names neither a file nor a preset.
    #[error("'{name}' is neither an existing file nor a preset; presets: {known}")]
    UnknownPreset {
        /// The name given.
        name: String,
        /// The preset names.
        known: String,
    },
    /// A preset's parameter is out of range.
    #[error("preset '{name}': {msg}")]
    BadPreset {
        /// The preset.
        name: String,
        /// What is wrong.
        msg: String,
    },
    /// A named scene needs real data that is not there.
    #[error("scene '{scene}' needs {path}: {fix}")]
    MissingData {
        /// The scene.
        scene: String,
        /// The file it needs.
        path: String,
        /// How to provide it.
        fix: String,
    },
    /// Writing a file failed.
    #[error("{}: cannot write: {msg}", file.display())]
    Write {
        /// The path.
        file: PathBuf,
        /// What went wrong (in the message; not a `source`, as for [`MeshError::Io`]).
        msg: String,
    },
}
