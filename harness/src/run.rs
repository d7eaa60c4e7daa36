//! `ptbench run`: the main job. For now: the segment-level sweep on every built-in TF,
//! written under `results/`. Later issues add images.

use std::path::PathBuf;

use clap::Args;
use fits::{Fit, Precision};

use crate::options::TableArgs;
use crate::sweep::SegmentsArgs;

/// Options of `ptbench run`.
#[derive(Args, Clone, Debug)]
pub struct RunArgs {
    /// Results folder.
    #[arg(long, default_value = "results")]
    pub out_dir: PathBuf,
    /// Samples per TF of the segment sweep.
    #[arg(long, default_value_t = 50_000)]
    pub samples: usize,
    /// Built-in TFs to sweep, comma-separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub tfs: Vec<String>,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs the main job.
pub fn run(a: &RunArgs) -> anyhow::Result<()> {
    let tfs: Vec<String> = if a.tfs.is_empty() {
        fits::tf::builtin_names()
            .into_iter()
            .map(String::from)
            .collect()
    } else {
        a.tfs.clone()
    };
    let mut written = Vec::new();
    let mut failed = Vec::new();
    let prov = crate::provenance::Provenance::capture();
    let mut summary = Vec::new();
    prov.write_header(
        &mut summary,
        &format!("samples={} tfs={:?}", a.samples, tfs),
    )?;
    for name in &tfs {
        let tf = fits::tf::builtin(name)?;
        let args = SegmentsArgs {
            tf: crate::options::TfArgs {
                tf: name.clone(),
                extinction_scale: None,
            },
            methods: Vec::new(),
            fits: vec![Fit::Slice, Fit::Lsq],
            precisions: vec![Precision::F32, Precision::U8],
            table: default_table_args(),
            samples: a.samples,
            seed: 1,
            timing_seconds: 0.2,
            out_dir: a.out_dir.join("segments"),
            no_plots: false,
            quiet: a.quiet,
        };
        match crate::sweep::run_for_tf(&args, &tf) {
            Ok(p) => {
                let rows = crate::sweep::read_csv(&p)?;
                use std::io::Write;
                writeln!(
                    summary,
                    "\n## TF {name} ({})\n\n```\n{}```",
                    p.display(),
                    crate::sweep::summary(&rows)
                )?;
                written.push(p);
            }
            Err(e) => {
                eprintln!("{name}: {e:#}");
                failed.push(name.clone());
            }
        }
    }
    std::fs::create_dir_all(&a.out_dir)?;
    let summary_path = a.out_dir.join("summary.md");
    std::fs::write(&summary_path, summary)?;
    println!(
        "ptbench run: wrote {} sweep(s) under {}; summary table in {}",
        written.len(),
        a.out_dir.display(),
        summary_path.display()
    );
    for p in &written {
        println!("  {}", p.display());
    }
    anyhow::ensure!(
        failed.is_empty(),
        "the sweeps of {} failed",
        failed.join(", ")
    );
    Ok(())
}

/// The table options' command-line defaults.
pub fn default_table_args() -> TableArgs {
    let d = fits::TableSpec::default();
    TableArgs {
        l_max: d.l_max,
        table_size: d.n_scalar,
        l_slices: d.n_thickness,
        l_axis: d.l_axis,
        build: d.build,
        blend_steps: d.blend_steps,
        no_normalize: !d.normalize,
    }
}
