//! Legacy VTK writer (`export`): the renderable tetrahedra and every point scalar, so that
//! any mesh (generated presets included) opens in ParaView.

use crate::mesh::{Mesh, MeshError};
use std::io::Write;
use std::path::Path;

/// ASCII or big-endian binary legacy VTK.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VtkEncoding {
    /// Human-readable text.
    Ascii,
    /// Big-endian binary (smaller, exact doubles).
    Binary,
}

/// Serialises `mesh` as legacy VTK 3.0: POINTS double, CELLS/CELL_TYPES (all tetra), and
/// one `SCALARS name double 1` per point field (spaces in names become `_`), the active
/// scalar first, so that the file read back renders the same one (a reader's default is
/// its first array: `export` of the LOx post wrote density, constant 1 there, first, and
/// the file read back rendered that instead of velocity-magnitude or `--scalar`'s choice).
/// Zero-volume tetrahedra that validation excluded are not written.
pub fn to_vtk_bytes(mesh: &Mesh, enc: VtkEncoding) -> Vec<u8> {
    let mut o: Vec<u8> = Vec::new();
    let bin = enc == VtkEncoding::Binary;
    let n = mesh.positions().len();
    let m = mesh.tets().len();
    let head = |o: &mut Vec<u8>, s: String| {
        o.extend_from_slice(s.as_bytes());
    };
    head(
        &mut o,
        format!(
            "# vtk DataFile Version 3.0\nptbench export of {}\n{}\nDATASET UNSTRUCTURED_GRID\nPOINTS {n} double\n",
            mesh.source().replace('\n', " "),
            if bin { "BINARY" } else { "ASCII" }
        ),
    );
    let f64s = |o: &mut Vec<u8>, it: &mut dyn Iterator<Item = f64>| {
        if bin {
            for x in it {
                o.extend_from_slice(&x.to_be_bytes());
            }
        } else {
            for x in it {
                // `{:?}` prints the shortest string that reads back to the same f64.
                let _ = writeln!(o, "{x:?}");
            }
        }
        o.push(b'\n');
    };
    f64s(&mut o, &mut mesh.positions().iter().flatten().copied());
    head(&mut o, format!("CELLS {m} {}\n", 5 * m));
    for t in mesh.tets() {
        if bin {
            o.extend_from_slice(&4i32.to_be_bytes());
            for &v in t {
                o.extend_from_slice(&(v as i32).to_be_bytes());
            }
        } else {
            let _ = writeln!(o, "4 {} {} {} {}", t[0], t[1], t[2], t[3]);
        }
    }
    o.push(b'\n');
    head(&mut o, format!("CELL_TYPES {m}\n"));
    for _ in 0..m {
        if bin {
            o.extend_from_slice(&10i32.to_be_bytes());
        } else {
            o.extend_from_slice(b"10\n");
        }
    }
    o.push(b'\n');
    head(&mut o, format!("POINT_DATA {n}\n"));
    let (active, others): (Vec<_>, Vec<_>) = mesh
        .fields()
        .iter()
        .partition(|f| f.name == mesh.scalar_name());
    for f in active.into_iter().chain(others) {
        let name: String = f
            .name
            .chars()
            .map(|c| if c.is_whitespace() { '_' } else { c })
            .collect();
        head(
            &mut o,
            format!("SCALARS {name} double 1\nLOOKUP_TABLE default\n"),
        );
        f64s(&mut o, &mut f.values.iter().copied());
    }
    o
}

/// Writes `mesh` to `path` (see [`to_vtk_bytes`]).
pub fn write_vtk(mesh: &Mesh, path: &Path, enc: VtkEncoding) -> Result<(), MeshError> {
    crate::output::write_bytes(path, &to_vtk_bytes(mesh, enc)).map_err(|e| MeshError::Write {
        file: path.to_path_buf(),
        msg: e.msg,
    })
}
