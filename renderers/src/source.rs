//! How every command names a mesh: `--mesh PATH` (format from the content) or
//! `--mesh PRESET[:TETS]`, with `--q PATH` for PLOT3D and `--scalar NAME`.

use crate::generate::{PresetSpec, preset_names};
use crate::io;
use crate::mesh::{Mesh, MeshError};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A mesh named on the command line.
#[derive(Clone, Debug)]
pub enum MeshSource {
    /// A file (and PLOT3D solution).
    File {
        /// The mesh file.
        mesh: PathBuf,
        /// The PLOT3D solution file.
        q: Option<PathBuf>,
    },
    /// A generated preset.
    Preset(PresetSpec),
}

impl MeshSource {
    /// Resolves `spec`: an existing file (tried as given, then under `data_dir`), else a
    /// preset name. `q` is resolved the same way.
    pub fn parse(
        spec: &str,
        q: Option<&Path>,
        data_dir: Option<&Path>,
    ) -> Result<MeshSource, MeshError> {
        let resolve = |p: &Path| -> Option<PathBuf> {
            if p.as_os_str().is_empty() {
                None // not the data folder itself (`--mesh ''`)
            } else if p.exists() {
                Some(p.to_path_buf())
            } else {
                data_dir.map(|d| d.join(p)).filter(|x| x.exists())
            }
        };
        if let Some(m) = resolve(Path::new(spec)) {
            if m.is_dir() {
                return Err(MeshError::Io {
                    file: m.display().to_string(),
                    err: std::io::Error::other(folder_hint(&m)),
                });
            }
            let q = q.map(|qp| resolve(qp).unwrap_or_else(|| qp.to_path_buf()));
            return Ok(MeshSource::File { mesh: m, q });
        }
        match PresetSpec::parse(spec) {
            Some(r) => {
                if q.is_some() {
                    return Err(MeshError::BadPreset {
                        name: spec.into(),
                        msg: "--q belongs to a PLOT3D grid file, not to a preset".into(),
                    });
                }
                Ok(MeshSource::Preset(r?))
            }
            None => Err(MeshError::UnknownPreset {
                name: spec.into(),
                known: preset_names(),
            }),
        }
    }
}

/// What to say about a folder given as a mesh: the mesh files in it, if any.
fn folder_hint(dir: &Path) -> String {
    const MESH_EXT: &[&str] = &["vtk", "bin", "xyz", "x", "g", "ex2", "exo", "e"];
    let mut files: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.is_file()
                && p.extension()
                    .and_then(|e| e.to_str())
                    .is_some_and(|e| MESH_EXT.contains(&e.to_ascii_lowercase().as_str()))
        })
        .map(|p| p.display().to_string())
        .collect();
    files.sort();
    if files.is_empty() {
        "is a folder; give a mesh file (legacy VTK, PLOT3D, Exodus II) or a preset".into()
    } else {
        format!(
            "is a folder; give one of its mesh files: {}",
            files.join(", ")
        )
    }
}

/// Wall-clock times of [`load_timed`].
#[derive(Clone, Copy, Debug, Default)]
pub struct LoadTimes {
    /// Reading and parsing the file(s), or generating the preset.
    pub read: Duration,
    /// Validation and indexing ([`Mesh::build`]).
    pub index: Duration,
}

/// Loads (or generates) and indexes the mesh with scalar `scalar`.
pub fn load(src: &MeshSource, scalar: Option<&str>, seed: u64) -> Result<Mesh, MeshError> {
    load_timed(src, scalar, seed).map(|x| x.0)
}

/// [`load`], also returning how long reading and indexing took.
pub fn load_timed(
    src: &MeshSource,
    scalar: Option<&str>,
    seed: u64,
) -> Result<(Mesh, LoadTimes), MeshError> {
    let t0 = Instant::now();
    let raw = match src {
        MeshSource::File { mesh, q } => io::read_path(mesh, q.as_deref())?,
        MeshSource::Preset(p) => p.generate(seed),
    };
    let t1 = Instant::now();
    let mesh = Mesh::build(raw, scalar)?;
    let times = LoadTimes {
        read: t1 - t0,
        index: t1.elapsed(),
    };
    Ok((mesh, times))
}
