//! Loaders (legacy VTK, PLOT3D, Exodus II) and the legacy VTK writer.
//!
//! The format is told from the content, not the name: a `# vtk DataFile` header is legacy
//! VTK, `CDF\x01` / `CDF\x02` is netCDF-3 (Exodus II), anything else is read as a PLOT3D
//! grid, whose solution comes separately (`--q PATH`).

mod cursor;
pub mod exodus;
pub mod plot3d;
pub mod vtk;
mod write;

pub use write::{VtkEncoding, to_vtk_bytes, write_vtk};

use crate::mesh::{Mesh, MeshError, RawMesh};
use std::path::Path;

/// The formats [`read_path`] understands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Legacy VTK unstructured grid.
    VtkLegacy,
    /// Exodus II in netCDF-3 classic or 64-bit-offset form.
    Exodus,
    /// PLOT3D whole grid (with a separate solution file).
    Plot3d,
}

/// Tells the format from the first bytes.
pub fn detect(bytes: &[u8]) -> Format {
    if bytes.starts_with(b"# vtk DataFile") {
        Format::VtkLegacy
    } else if bytes.starts_with(b"CDF\x01") || bytes.starts_with(b"CDF\x02") {
        Format::Exodus
    } else {
        Format::Plot3d
    }
}

fn read_file(p: &Path) -> Result<Vec<u8>, MeshError> {
    std::fs::read(p).map_err(|err| MeshError::Io {
        file: p.display().to_string(),
        err,
    })
}

/// Reads a mesh file (and, for PLOT3D, its solution `q`) without validating it.
pub fn read_path(mesh: &Path, q: Option<&Path>) -> Result<RawMesh, MeshError> {
    let name = mesh.display().to_string();
    let bytes = read_file(mesh)?;
    let fmt = detect(&bytes);
    if q.is_some() && fmt != Format::Plot3d {
        return Err(MeshError::Inconsistent {
            file: name,
            what: "--q is given, but this is not a PLOT3D grid".into(),
            fix: "use --q only with a PLOT3D .xyz grid".into(),
        });
    }
    match fmt {
        Format::VtkLegacy => vtk::read(&bytes, &name),
        Format::Exodus => exodus::read(&bytes, &name),
        Format::Plot3d => match q {
            Some(qp) => {
                let qb = read_file(qp)?;
                plot3d::read(&bytes, &name, Some((&qb, &qp.display().to_string())))
            }
            None => plot3d::read(&bytes, &name, None),
        },
    }
}

/// Reads, validates and indexes a mesh file with point scalar `scalar` (default: the
/// format's natural one).
pub fn load_path(mesh: &Path, q: Option<&Path>, scalar: Option<&str>) -> Result<Mesh, MeshError> {
    Mesh::build(read_path(mesh, q)?, scalar)
}
