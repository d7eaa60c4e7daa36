//! The command tree of `ptbench`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// ptbench — measure the approximations of the volume-rendering ray integral used by
/// projected-tetrahedra renderers: how wrong each one is, where it breaks, what it costs.
#[derive(Parser, Debug)]
#[command(
    name = "ptbench",
    version,
    about = "ptbench: how wrong and how fast is each approximation of the volume-rendering ray integral used by projected-tetrahedra renderers",
    propagate_version = true
)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// The main job: segment sweeps on every built-in TF, the claims measurements, the
    /// default image sweep and the paper-size timing sweep; CSV, plots, image panels,
    /// SUMMARY.md and CLAIMS.md under results/.
    Run(crate::run::RunArgs),
    /// List methods, fits, precisions, builds and built-in TFs, one per line.
    List,
    /// RGBA of the segments of a CSV file (`sf,sb,l`) by one or more methods.
    Integrate(crate::integrate::IntegrateArgs),
    /// The segment-level sweep: error vs exact, by optical depth, and throughput.
    Segments(crate::sweep::SegmentsArgs),
    /// The image-level sweep of a TOML file (or --preset): every case rendered, compared
    /// with the cached ray-cast reference, timed per phase; one CSV row per case; plots.
    Sweep(Box<crate::sweep_run::SweepArgs>),
    /// Which configuration to use: the fastest within an error bound, or the most accurate
    /// above a speed, from a quick segment sweep (or --from CSV), with the options to paste.
    Advise(Box<crate::advise::AdviseArgs>),
    /// The claims report again from the CSVs of a results folder, with thresholds changed
    /// by --set NAME=VALUE.
    Claims(crate::claims::ClaimsArgs),
    /// Joins the CSVs of a sharded sweep (`--shard K/N`) into what one run gives.
    Merge(crate::sweep_run::MergeArgs),
    /// Error of image A against reference B (EXR): RMSE, mean, max, p99, PSNR; diff PNG.
    Compare(crate::compare::CompareArgs),
    /// Counts, bounds, scalar range, thickness statistics and validation report of a mesh.
    MeshInfo(crate::mesh_cmd::MeshInfoArgs),
    /// Writes a mesh (file or generated preset) as legacy VTK, e.g. to open it in ParaView.
    Export(crate::mesh_cmd::ExportArgs),
    /// Ray-cast reference image (one ray per pixel centre, exact segments), cached on disk.
    Reference(Box<crate::reference_cmd::ReferenceArgs>),
    /// Projected tetrahedra with any segment method (or vertex-linear): image, skipped
    /// counts, phase times, and the error against a reference with --against.
    Render(Box<crate::render_cmd::RenderArgs>),
    /// Every method at every precision on segments from the hard corners (huge and tiny
    /// depths and lengths, scalars outside the knots, steps, subnormals): counts of NaN,
    /// inf, alpha and colour out of range, error vs analytic and exact; results/STRESS.md.
    Stress(crate::stress::StressArgs),
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Run(a) => crate::run::run(&a)?,
        Command::List => crate::out!("{}", crate::list::list_text()),
        Command::Integrate(a) => crate::integrate::run(&a)?,
        Command::Compare(a) => crate::compare::run(&a)?,
        Command::MeshInfo(a) => crate::mesh_cmd::run_mesh_info(&a)?,
        Command::Export(a) => crate::mesh_cmd::run_export(&a)?,
        Command::Reference(a) => crate::reference_cmd::run(&a)?,
        Command::Render(a) => crate::render_cmd::run(&a)?,
        Command::Sweep(a) => crate::sweep_run::run(&a)?,
        Command::Advise(a) => crate::advise::run(&a)?,
        Command::Claims(a) => crate::claims::run(&a)?,
        Command::Merge(a) => crate::sweep_run::run_merge(&a)?,
        Command::Stress(a) => crate::stress::run(&a)?,
        Command::Segments(a) => {
            crate::sweep::run(&a)?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
