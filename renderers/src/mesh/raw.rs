//! What a loader or generator hands to [`Mesh::build`](super::Mesh::build): points, named
//! point scalars, tetrahedra in any orientation, and how to name each tetrahedron's source
//! record in a message.

/// A named per-vertex scalar array.
#[derive(Clone, Debug, PartialEq)]
pub struct ScalarField {
    /// The name used by `--scalar NAME`.
    pub name: String,
    /// One value per vertex.
    pub values: Vec<f64>,
}

impl ScalarField {
    /// Builds a field.
    pub fn new(name: impl Into<String>, values: Vec<f64>) -> Self {
        ScalarField {
            name: name.into(),
            values,
        }
    }
}

/// A scalar that the file names but that has no meaning in it, kept out of the fields so
/// that `--scalar NAME` says why instead of rendering it (a PLOT3D solution whose
/// stagnation energy is not stored, all zeros: `energy`, and `pressure` derived from it).
#[derive(Clone, Debug, PartialEq)]
pub struct Withheld {
    /// The name `--scalar NAME` would use.
    pub name: String,
    /// Why it is not offered, for the error and `mesh-info`.
    pub reason: String,
}

/// How tetrahedron number `t` of a [`RawMesh`] maps back to the input, for messages.
#[derive(Clone, Debug, PartialEq)]
pub enum Records {
    /// Tetrahedron `t` came from the input cell `origin[t]` (VTK, generated meshes), split
    /// into `per_cell` pieces when `per_cell > 1`.
    Cells {
        /// The input cell of each tetrahedron.
        origin: Vec<u32>,
        /// What a cell is called ("cell", "element").
        noun: &'static str,
    },
    /// A structured grid: tetrahedron `t` is piece `origin[t] % per_hex` of the hexahedron
    /// whose linear index (i fastest, over `dims − 1` cells) is `origin[t] / per_hex`.
    Structured {
        /// Grid points per axis.
        dims: [usize; 3],
        /// Tetrahedra per hexahedron.
        per_hex: u32,
        /// `hex * per_hex + piece` of each tetrahedron.
        origin: Vec<u32>,
    },
    /// Tetrahedron `t` is record `t`.
    Identity,
}

impl Records {
    /// Describes tetrahedron `t` of the raw mesh.
    pub fn describe(&self, t: usize) -> String {
        match self {
            Records::Cells { origin, noun } => match origin.get(t) {
                Some(o) => format!("{noun} {o}"),
                None => format!("tetrahedron {t}"),
            },
            Records::Structured {
                dims,
                per_hex,
                origin,
            } => {
                let Some(&o) = origin.get(t) else {
                    return format!("tetrahedron {t}");
                };
                let per = (*per_hex as usize).max(1);
                let (h, piece) = (o as usize / per, o as usize % per);
                let (ci, cj) = (dims[0].max(2) - 1, dims[1].max(2) - 1);
                let (i, j, k) = (h % ci, (h / ci) % cj, h / (ci * cj));
                format!("hexahedron (i,j,k) = ({i},{j},{k}), tetrahedron {piece} of {per}")
            }
            Records::Identity => format!("tetrahedron {t}"),
        }
    }
}

/// Unvalidated mesh data as read or generated.
#[derive(Clone, Debug)]
pub struct RawMesh {
    /// The file (or `preset:NAME`) for messages.
    pub source: String,
    /// Point positions.
    pub positions: Vec<[f64; 3]>,
    /// Tetrahedra (indices already range-checked by the loader), any orientation.
    pub tets: Vec<[u32; 4]>,
    /// Named point scalars (each `positions.len()` long).
    pub fields: Vec<ScalarField>,
    /// The field used when `--scalar` is not given (index into `fields`).
    pub default_field: Option<usize>,
    /// Scalars the format names but this file does not carry meaningfully (not in `fields`).
    pub withheld: Vec<Withheld>,
    /// How to name each tetrahedron's input record.
    pub records: Records,
    /// Loader remarks that belong in the validation report (skipped cells, blanking, ...).
    pub notes: Vec<String>,
}

impl RawMesh {
    /// Range-checks one index against `n_points`, naming `record` on failure.
    pub fn check_index(
        source: &str,
        n_points: usize,
        index: i64,
        record: impl FnOnce() -> String,
    ) -> Result<u32, super::MeshError> {
        if index >= 0 && (index as u64) < n_points as u64 {
            Ok(index as u32)
        } else {
            Err(super::MeshError::IndexOutOfRange {
                file: source.to_string(),
                record: record(),
                index,
                n_points,
            })
        }
    }
}
