//! # renderers — meshes, scenes, cameras, images, and the renderers of ptbench
//!
//! (Mesh layer: issue 3. Cameras and images: the start of issue 4.)

pub mod camera;
pub mod image;
