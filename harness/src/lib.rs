//! # harness — the `ptbench` command's library: sweeps, metrics, CSV, plots
//!
//! Every subcommand is a module with a clap `Args` struct and a `run` function; `main.rs`
//! only parses and dispatches ([`cli::Cli`]). Results are long-format CSV rows
//! ([`sweep::Row`]) with a provenance header ([`provenance::Provenance`]); plots are drawn
//! from the CSV afterwards ([`plot`]).

pub mod advise;
pub mod camera_args;
pub mod claims;
pub mod cli;
pub mod compare;
pub mod figures;
pub mod images;
pub mod integrate;
pub mod list;
pub mod memory;
pub mod mesh_cmd;
pub mod options;
pub mod out;
pub mod outputs;
pub mod plot;
pub mod progress;
pub mod provenance;
pub mod reference_cmd;
pub mod render_cmd;
pub mod render_device;
pub mod run;
pub mod stress;
pub mod sweep;
pub mod sweep_presets;
pub mod sweep_run;
pub mod sweep_spec;
