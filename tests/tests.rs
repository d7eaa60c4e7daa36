//! ptbench integration tests: one binary, one module per area.

/// The bad-input table of `docs/BAD_INPUT.md`, each row run as a test.
mod bad_input;
/// Geometry stress: awkward single cells by PT and the ray caster (no NaN, no lost segment).
mod geometry;
/// The wgpu renderer against its CPU twin (skips, saying why, where no adapter exists).
mod gpu;
/// The `ptbench` command's library: integrate, sweep CSV and plots, list, option errors.
mod harness;
/// Issue 9's defects as tests: notes, camera line, output safety, `ptbench stress`.
mod hostile;
/// Cameras and images: conventions, EXR/PNG I/O, error metrics.
mod images;
/// Projected tetrahedra: golden image, coverage, degenerate cells, determinism.
mod pt;
/// The reference ray caster: golden image, brute-force clip, degenerate cells, threads.
mod raycast;
/// Every registry method on every built-in TF: SPEC §1 invariants.
mod registry;
/// `exact` against the independent golden values.
mod segment_exact;
/// Transfer functions: parsing, evaluation, error messages.
mod tf;

/// Table builds (`--build`) against `direct`; the emulated hardware build.
mod tables_build;

/// Scalars outside the TF's knots: every table method against `exact`.
mod tables_outside;

/// `preint3d`: the 3D table against `exact` (grid points, interpolation, axes, spiky TF).
mod tables_preint3d;

/// Meshes: real-data loaders, validation, adjacency, generated presets, bad input.
mod mesh;

/// `poly0`…`poly4` (fits, the `ρ̄` and `1 − exp` tables) against `exact`; SPEC §1 invariants.
mod tables_poly;

/// Limited-precision tables: quantisation helpers, format ordering, coefficient normalisation.
mod precision;

/// `analytic` against `exact` and the golden values; knot-splitting cases.
mod segment_analytic;

/// `partial` against `exact` per Ψ-table size and precision; the table itself.
mod segment_partial;

/// Every method inside PT against the ray-cast reference; ordering vs the segment sweep.
mod pt_methods;
/// `stein`'s nearest-texel lookup (`--stein-filter nearest`).
mod stein_filter;
/// `stein`'s 1D table at other texel counts (`--stein-texels`).
mod stein_texels;

/// Property tests: SPEC §1's invariants for exact, analytic, partial and stein, each
/// approximation against its own definition, doubling vs direct, the PT fan's coverage.
mod segment_props;

/// Image sweeps (`ptbench sweep`, `merge`), cold table builds, the claims report's verdicts.
mod sweeps;
