//! ptbench integration tests: one binary, one module per area.

/// `exact` against the independent golden values.
mod segment_exact;

/// Meshes: real-data loaders, validation, adjacency, generated presets, bad input.
mod mesh;
