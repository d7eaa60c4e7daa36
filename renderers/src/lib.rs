//! Meshes and scenes (mesh helper).
