//! ptbench integration tests: one binary, one module per area.

/// `exact` against the independent golden values.
mod segment_exact;

/// Table builds (`--build`) against `direct`; the emulated hardware build.
mod tables_build;

/// `preint3d`: the 3D table against `exact` (grid points, interpolation, axes, spiky TF).
mod tables_preint3d;
