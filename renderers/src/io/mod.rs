//! Loaders (legacy VTK, PLOT3D, Exodus II) and the legacy VTK writer.
//!
//! The format is told from the content, not the name: a `# vtk DataFile` header is legacy
//! VTK, `CDF\x01` / `CDF\x02` is netCDF-3 (Exodus II), anything else is read as a PLOT3D
//! grid, whose solution comes separately (`--q PATH`), except the formats ptbench does not
//! read that [`unsupported_format`] tells from their first bytes (HDF5, CDF-5, VTK XML,
//! text), which are refused with what they are and how to convert them.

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

/// A file that [`detect`] would read as PLOT3D but that is a format ptbench does not read,
/// told from its first bytes: what it is, and how to convert it. `None` for anything that
/// may be a binary PLOT3D grid (whose first bytes are a big-endian int32 dimension or a
/// Fortran record marker, never text).
pub fn unsupported_format(bytes: &[u8]) -> Option<(&'static str, &'static str)> {
    const CONVERT: &str = "convert it to legacy VTK (ParaView: File > Save Data, \
                           type \"Legacy VTK Files (*.vtk)\"), or give an Exodus II file in \
                           netCDF-3 form or a binary PLOT3D grid with --q";
    if bytes.starts_with(b"\x89HDF\r\n\x1a\n") {
        return Some((
            "this is an HDF5 file (netCDF-4, as newer Exodus II writers make), which \
             ptbench does not read; it reads Exodus II in netCDF-3 form (classic or \
             64-bit offset)",
            "convert it with `nccopy -k 64-bit-offset IN.exo OUT.exo` (netCDF tools), or \
             save it from ParaView as legacy VTK (File > Save Data, \
             \"Legacy VTK Files (*.vtk)\")",
        ));
    }
    if bytes.starts_with(b"CDF\x05") {
        return Some((
            "this is a netCDF-5 (CDF-5) file, which ptbench does not read; it reads \
             Exodus II in netCDF-3 form (classic or 64-bit offset)",
            "convert it with `nccopy -k 64-bit-offset IN.exo OUT.exo` (netCDF tools)",
        ));
    }
    // Text: every byte of the first 64 a printable character, a tab or a line break
    // (UTF-8, a character cut by the 64 allowed).
    let head = &bytes[..bytes.len().min(64)];
    let text = match std::str::from_utf8(head) {
        Ok(t) => t,
        Err(e) if e.error_len().is_none() => std::str::from_utf8(&head[..e.valid_up_to()]).ok()?,
        Err(_) => return None,
    };
    if text.is_empty()
        || text
            .chars()
            .any(|c| c.is_control() && !matches!(c, '\t' | '\n' | '\r'))
    {
        return None;
    }
    let body = text.trim_start_matches('\u{feff}').trim_start();
    if body.starts_with("<?xml") || body.starts_with("<VTKFile") {
        return Some((
            "this is a VTK XML file (.vtu, .vtk in XML), which ptbench does not read; it \
             reads legacy VTK, whose first line is `# vtk DataFile Version ...`",
            "save it from ParaView as legacy VTK (File > Save Data, \
             \"Legacy VTK Files (*.vtk)\")",
        ));
    }
    if body.to_ascii_lowercase().starts_with("# vtk datafile") {
        return Some((
            "this looks like legacy VTK, but its first line does not start, at byte 0, \
             with exactly `# vtk DataFile` (a byte-order mark, leading blanks or other \
             capitals)",
            "make the first line read `# vtk DataFile Version 3.0`",
        ));
    }
    Some((
        "this is a text file, not a mesh that ptbench reads (legacy VTK starts with \
         `# vtk DataFile`, Exodus II with `CDF`, and a PLOT3D grid is binary: a formatted, \
         ASCII PLOT3D grid is not read)",
        CONVERT,
    ))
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
    if fmt == Format::Plot3d
        && let Some((what, fix)) = unsupported_format(&bytes)
    {
        // Not PLOT3D either: say what the file is, not what its first bytes make as grid
        // dimensions (a .vtu file read as 1010792557×1814066789×1920166255 points).
        return Err(MeshError::Inconsistent {
            file: name,
            what: what.into(),
            fix: fix.into(),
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
