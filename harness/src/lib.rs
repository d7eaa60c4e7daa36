//! # harness — the `ptbench` command's library: scenes, sweeps, metrics, CSV and plots.
