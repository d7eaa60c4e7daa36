//! A scene: a mesh, the point scalar it is rendered by, the transfer function and where the
//! scalar range maps onto the TF's domain. The camera(s) arrive with the renderers
//! (issue 4): see [`Scene::cameras`].

use crate::mesh::{Mesh, MeshError};
use crate::source::{MeshSource, load};
use std::path::Path;

/// A named, renderable scene.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Scene name (`--scene`).
    pub name: String,
    /// The mesh, with its active scalar set.
    pub mesh: Mesh,
    /// The built-in TF name or TF file that colours it (resolved by `fits::tf`).
    pub tf: String,
    /// The scalar interval mapped onto the TF's normalised domain `[0, 1]`.
    pub scalar_domain: (f64, f64),
    /// Camera placeholder: **issue 4 replaces this** with the renderer's camera type
    /// (view, projection, image size). Until then it stays empty and renderers must fit
    /// the view to [`Mesh::bounds`].
    pub cameras: Vec<()>,
}

/// A named scene recipe.
#[derive(Clone, Copy, Debug)]
pub struct SceneDesc {
    /// `--scene` name.
    pub name: &'static str,
    /// One line of description.
    pub about: &'static str,
    /// Mesh: a preset, or a path relative to the data directory (with `q` for PLOT3D).
    pub mesh: &'static str,
    /// PLOT3D solution path relative to the data directory.
    pub q: Option<&'static str>,
    /// Scalar name (`None`: the mesh's natural one).
    pub scalar: Option<&'static str>,
    /// TF name.
    pub tf: &'static str,
    /// Whether `mesh` is under the data directory (else it is a preset).
    pub needs_data: bool,
}

/// The named scenes. Real-data scenes need the data directory (`--data-dir` or
/// `PTBENCH_DATA_DIR`, default `../shared/data`).
pub const SCENES: &[SceneDesc] = &[
    SceneDesc {
        name: "prototype",
        about: "the Prototype-size generated scene",
        mesh: "prototype",
        q: None,
        scalar: None,
        tf: "smooth",
        needs_data: false,
    },
    SceneDesc {
        name: "buckyball",
        about: "the Buckyball-size generated scene",
        mesh: "buckyball",
        q: None,
        scalar: None,
        tf: "smooth",
        needs_data: false,
    },
    SceneDesc {
        name: "bluntfin",
        about: "NASA blunt fin (PLOT3D), density, TF over its density range",
        mesh: "bluntfin/bluntfinxyz.bin",
        q: Some("bluntfin/bluntfinq.bin"),
        scalar: Some("density"),
        tf: "smooth",
        needs_data: true,
    },
];

impl Scene {
    /// Builds scene `name`, reading real data from `data_dir` where the scene needs it.
    pub fn named(name: &str, data_dir: Option<&Path>, seed: u64) -> Result<Scene, MeshError> {
        let d = SCENES
            .iter()
            .find(|s| s.name == name)
            .ok_or_else(|| MeshError::UnknownPreset {
                name: name.into(),
                known: SCENES.iter().map(|s| s.name).collect::<Vec<_>>().join(", "),
            })?;
        let src = if d.needs_data {
            let fix = "give --data-dir DIR or set PTBENCH_DATA_DIR to the folder that holds it \
                       (the project's ../shared/data)";
            let dir = data_dir.ok_or_else(|| MeshError::MissingData {
                scene: name.into(),
                path: d.mesh.into(),
                fix: fix.into(),
            })?;
            let mesh = dir.join(d.mesh);
            if !mesh.exists() {
                return Err(MeshError::MissingData {
                    scene: name.into(),
                    path: mesh.display().to_string(),
                    fix: fix.into(),
                });
            }
            MeshSource::File {
                mesh,
                q: d.q.map(|q| dir.join(q)),
            }
        } else {
            MeshSource::parse(d.mesh, None, None)?
        };
        let mesh = load(&src, d.scalar, seed)?;
        let scalar_domain = mesh.scalar_range();
        Ok(Scene {
            name: name.into(),
            mesh,
            tf: d.tf.into(),
            scalar_domain,
            cameras: Vec::new(),
        })
    }
}
