//! `ptbench run`: the main job. In order, each step writing CSV first and drawing its plots
//! from the CSV afterwards:
//!
//! 1. the segment sweep on every built-in TF (`results/segments/<tf>/`),
//! 2. the claims' targeted measurements (`results/claims/measurements.csv` and plots),
//! 3. the image sweep `default` (`results/sweeps/default.csv`: every method on the generated
//!    Prototype scene, orthographic and perspective with the error budget, and the real blunt
//!    fin when the data folder has it), with image panels and Pareto plots,
//! 4. the timing sweep over the paper's five mesh sizes at 1280×960 (`paper-sizes.csv`),
//! 5. `results/SUMMARY.md` and `results/CLAIMS.md` (and, with `--curate`, their copies with
//!    the plots they link under `results/curated/`).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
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
    /// Samples per TF of the segment sweep [default: 50000; with --quick, 2000].
    #[arg(long, allow_hyphen_values = true, value_parser = crate::options::parse_count::<usize>)]
    pub samples: Option<usize>,
    /// Built-in TFs of the segment sweep, comma-separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub tfs: Vec<String>,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
    /// Image size of the image sweep `default`, `WxH` [default: 320x240; with --quick, 48x36].
    #[arg(long, value_parser = crate::camera_args::parse_size, conflicts_with = "no_images", value_name = "WxH")]
    pub image_size: Option<(u32, u32)>,
    /// Skip the image sweeps (segments and claims measurements only).
    #[arg(long)]
    pub no_images: bool,
    /// Skip the timing sweep over the paper's five mesh sizes.
    #[arg(long)]
    pub no_sizes: bool,
    /// Folder of the real data sets (default $PTBENCH_DATA_DIR, else ../shared/data).
    #[arg(long, value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
    /// Smaller measurements (seconds instead of minutes), for tests and quick looks; an
    /// explicit --samples or --image-size is kept.
    #[arg(long)]
    pub quick: bool,
    /// Also copy SUMMARY.md, CLAIMS.md and the plots they link into `<out-dir>/curated/`.
    #[arg(long)]
    pub curate: bool,
}

/// Runs the main job.
pub fn run(a: &RunArgs) -> anyhow::Result<()> {
    let t_start = Instant::now();
    // Before any sweep: a file in the folder's way failed only at the first CSV.
    crate::outputs::check_dir("--out-dir", &a.out_dir)?;
    if let Some(d) = &a.data_dir {
        anyhow::ensure!(
            d.is_dir(),
            "--data-dir {}: no such folder; give the folder that holds bluntfin/ (the project's ../shared/data)",
            d.display()
        );
    }
    let tfs: Vec<String> = if a.tfs.is_empty() {
        fits::tf::builtin_names()
            .into_iter()
            .map(String::from)
            .collect()
    } else {
        a.tfs.clone()
    };
    // Before any sweep: an unknown or repeated TF, or a sample count the segment sweep
    // refuses, failed only at that TF's turn (after minutes of the others), and the job went
    // on through the claims measurements and the image sweeps to fail at the end.
    crate::options::check_no_repeats("--tfs", &tfs, |t| t.clone())?;
    for name in &tfs {
        fits::tf::builtin(name).with_context(|| format!("--tfs {name}"))?;
    }
    // --quick chose its own samples and image size over the ones given, silently.
    let samples = a.samples.unwrap_or(if a.quick { 2_000 } else { 50_000 });
    anyhow::ensure!(
        (16..=100_000_000).contains(&samples),
        "--samples {samples} is out of range; use 16..=100000000"
    );
    let image_size = a
        .image_size
        .unwrap_or(if a.quick { (48, 36) } else { (320, 240) });
    let mut failed = Vec::new();
    let prov = crate::provenance::Provenance::capture();
    let mut summary = Vec::new();
    writeln!(
        summary,
        "# ptbench run: summary\n\nCommand `{}`, commit {}, machine {}, date {}.\n",
        prov.command, prov.commit, prov.machine, prov.date
    )?;
    // 1. Segments.
    writeln!(
        summary,
        "## Segments: error against exact and throughput\n\nRGBA RMSE, p99 and max over stratified (Sf, Sb, l) samples, α max error; \
         throughput on one core and on all; cold build (slice cache bypassed) and table memory.\n"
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
            table: if a.quick {
                TableArgs {
                    table_size: 32,
                    l_slices: 16,
                    ..default_table_args()
                }
            } else {
                default_table_args()
            },
            samples,
            seed: 1,
            timing_seconds: if a.quick { 0.01 } else { 0.2 },
            out_dir: a.out_dir.join("segments"),
            no_plots: false,
            quiet: a.quiet,
        };
        match crate::sweep::run_for_tf(&args, &tf) {
            Ok((p, rows)) => {
                writeln!(
                    summary,
                    "### TF {name} ([csv]({}))\n\n```\n{}```\n",
                    rel(&p, &a.out_dir),
                    crate::sweep::summary(&rows)
                )?;
            }
            Err(e) => {
                crate::errln!("segments {name}: {e:#}");
                failed.push(format!("segments {name}"));
            }
        }
    }
    // 2. Claims measurements.
    let claims_dir = a.out_dir.join("claims");
    let mcsv = claims_dir.join("measurements.csv");
    let opts = if a.quick {
        crate::claims::MeasureOptions::QUICK
    } else {
        crate::claims::MeasureOptions::FULL
    };
    let t0 = Instant::now();
    let measurements = crate::claims::measure(&opts, a.quiet)?;
    crate::claims::write_measurements(&measurements, &mcsv, &format!("{opts:?}"))?;
    crate::errln!(
        "claims measurements: {} rows in {:.1} s -> {}",
        measurements.len(),
        t0.elapsed().as_secs_f64(),
        mcsv.display()
    );
    let measurements = crate::claims::read_measurements(&mcsv)?;
    crate::claims::plots(&measurements, &claims_dir, &mcsv)?;
    // 3–4. Image sweeps.
    if !a.no_images {
        let mut jobs = vec!["default"];
        if !a.no_sizes {
            jobs.push("paper-sizes");
        }
        for job in jobs {
            let mut file = crate::sweep_presets::preset(job, None)?;
            if a.quick {
                shrink_for_quick(&mut file, job);
            }
            if job == "default" {
                file.axes.sizes = vec![format!("{}x{}", image_size.0, image_size.1)];
            }
            let (mut args, file) = crate::sweep_run::SweepArgs::for_file(file);
            args.out = Some(a.out_dir.join("sweeps").join(format!("{job}.csv")));
            args.cache_dir = a.out_dir.join("cache");
            args.data_dir = a.data_dir.clone();
            args.quiet = a.quiet;
            args.no_images = job != "default";
            match crate::sweep_run::run_sweep(&args, Some(file)) {
                Ok(out) => {
                    let dir = out.csv.with_extension("");
                    crate::figures::sweep_plots(&out.csv, &out.rows, &dir)?;
                    writeln!(
                        summary,
                        "## Image sweep `{job}` ([csv]({}))\n{}",
                        rel(&out.csv, &a.out_dir),
                        crate::sweep_run::summary_text(&out.rows, &out.reuse)
                    )?;
                    for (c, e) in &out.reuse.failed {
                        failed.push(format!("{job}: {c}: {e}"));
                    }
                }
                Err(e) => {
                    crate::errln!("sweep {job}: {e:#}");
                    failed.push(format!("sweep {job}: {e:#}"));
                }
            }
        }
    }
    // 5. Reports, from the files just written.
    let claims_path = a.out_dir.join("CLAIMS.md");
    let verdicts = crate::claims::write_report(
        &a.out_dir,
        &crate::claims::Thresholds::default(),
        &claims_path,
    )?;
    writeln!(summary, "## Claims\n\nSee [CLAIMS.md](CLAIMS.md):\n")?;
    for v in &verdicts {
        writeln!(
            summary,
            "- {}. {} — **{}**",
            v.claim,
            v.text,
            v.verdict.text()
        )?;
    }
    writeln!(
        summary,
        "\nThe whole job took {:.0} s.",
        t_start.elapsed().as_secs_f64()
    )?;
    if !failed.is_empty() {
        writeln!(summary, "\n## Failures\n")?;
        for f in &failed {
            writeln!(summary, "- {f}")?;
        }
    }
    let summary_path = a.out_dir.join("SUMMARY.md");
    std::fs::write(&summary_path, &summary)?;
    crate::outln!(
        "ptbench run: {} and {} written in {:.0} s",
        summary_path.display(),
        claims_path.display(),
        t_start.elapsed().as_secs_f64()
    );
    for v in &verdicts {
        crate::outln!(
            "  claim {:>2}: {:<22} {}",
            v.claim,
            v.verdict.text(),
            v.text
        );
    }
    if a.curate {
        curate(&a.out_dir, &[&summary_path, &claims_path])?;
    }
    anyhow::ensure!(
        failed.is_empty(),
        "{} part(s) failed: {}",
        failed.len(),
        failed.join("; ")
    );
    Ok(())
}

/// The quick variant of a built-in sweep (tests): a small mesh, two or three methods (the
/// `default` sweep's image size is `run`'s, 48x36 under --quick unless --image-size).
fn shrink_for_quick(file: &mut crate::sweep_spec::SweepFile, job: &str) {
    file.runs = Some(1);
    if job == "default" {
        file.scenes
            .retain(|s| s.name.as_deref() == Some("prototype"));
        for s in &mut file.scenes {
            s.mesh = "prototype:1500".into();
        }
        file.axes.methods = ["vertex-linear", "stein", "poly2", "preint3d"]
            .map(String::from)
            .to_vec();
    } else {
        for s in &mut file.scenes {
            s.mesh = format!("{}:800", s.mesh);
        }
        file.scenes.truncate(2);
        file.axes.sizes = vec!["64x48".into()];
    }
}

/// `p` relative to `base` (for links in the reports), with `/` separators.
pub fn rel(p: &Path, base: &Path) -> String {
    p.strip_prefix(base)
        .unwrap_or(p)
        .to_string_lossy()
        .replace('\\', "/")
}

/// Copies the reports, every local file they link (relative links, so they resolve in
/// the repository) and the CSVs the claims report was computed from (its "Inputs") into
/// `<out_dir>/curated/`, so that `ptbench claims --results <out_dir>/curated` gives its
/// verdicts again (without `claims/measurements.csv`, which no report links, claims 2, 5
/// and 8–10 came out "not measured").
pub fn curate(out_dir: &Path, reports: &[&Path]) -> anyhow::Result<()> {
    let dst = out_dir.join("curated");
    std::fs::create_dir_all(&dst)?;
    let (_, inputs) = crate::claims::inputs_from_dir(out_dir)?;
    for link in &inputs {
        let to = dst.join(link);
        if let Some(d) = to.parent() {
            std::fs::create_dir_all(d)?;
        }
        std::fs::copy(out_dir.join(link), &to)
            .with_context(|| format!("{}: cannot copy into {}", link, dst.display()))?;
    }
    for r in reports {
        let text = std::fs::read_to_string(r)?;
        for link in text.split("](").skip(1).filter_map(|s| s.split(')').next()) {
            if link.contains("://") || link.starts_with('#') {
                continue;
            }
            let src = out_dir.join(link);
            if src.is_file() {
                let to = dst.join(link);
                if let Some(d) = to.parent() {
                    std::fs::create_dir_all(d)?;
                }
                std::fs::copy(&src, &to)?;
                let mut cap = src.as_os_str().to_owned();
                cap.push(".txt");
                let cap = PathBuf::from(cap);
                if cap.is_file() {
                    let mut to_cap = to.as_os_str().to_owned();
                    to_cap.push(".txt");
                    std::fs::copy(&cap, PathBuf::from(to_cap))?;
                }
            }
        }
        let name = r.file_name().expect("report file name");
        std::fs::copy(r, dst.join(name))?;
    }
    crate::outln!("curated copies in {}", dst.display());
    Ok(())
}

/// The table options' command-line defaults.
pub fn default_table_args() -> TableArgs {
    let d = fits::TableSpec::default();
    TableArgs {
        l_max: None,
        table_size: d.n_scalar,
        l_slices: d.n_thickness,
        l_axis: d.l_axis,
        build: d.build,
        blend_steps: d.blend_steps,
        no_normalize: !d.normalize,
        stein_texels: d.stein_texels,
        stein_filter: d.stein_filter,
    }
}
