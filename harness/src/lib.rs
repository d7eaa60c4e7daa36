//! # harness — the `ptbench` command's library: scenes, sweeps, metrics, CSV and plots.
pub mod mesh_cmd;
