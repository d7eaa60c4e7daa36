//! # renderers — meshes, scenes, cameras, images (and, with issue 4, the renderers)
//!
//! The mesh layer: [`mesh::Mesh`] (validated, oriented, indexed tetrahedra with named
//! point scalars), loaders for legacy VTK, PLOT3D and Exodus II ([`io`]), generated
//! meshes at the paper's sizes ([`generate`]), how commands name a mesh ([`source`]), and
//! scenes ([`scene`]); cameras ([`camera`]) and images ([`image`]: EXR/PNG I/O and error
//! metrics); the reference ray caster ([`raycast`]); with the default feature `gpu`, the
//! wgpu projected-tetrahedra renderer (`gpu`).
//!
//! # Brief overview
//!
//! ```
//! use renderers::source::{MeshSource, load};
//! let src = MeshSource::parse("prototype", None, None).unwrap();
//! let mesh = load(&src, None, renderers::generate::DEFAULT_SEED).unwrap();
//! assert_eq!(mesh.tets().len(), 12_960); // 5 · 12 · 12 · 18, within 1 % of 12,936
//! assert!(mesh.report().is_clean());
//! ```

pub mod camera;
pub mod generate;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod image;
pub mod io;
pub mod mesh;
pub mod output;
pub mod pt;
pub mod raycast;
pub mod scene;
pub mod source;

pub use mesh::{Mesh, MeshError};

/// A number for a message: its shortest exact form where that is short (`0.25`, `1e-300` is
/// not: `{}` of an f64 writes every digit, 301 of them for `1e-300`), else exponent form.
pub fn num(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-4..1e6).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}
