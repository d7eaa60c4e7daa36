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
    /// Image size of the image sweep, `WxH`.
    #[arg(long, default_value = "320x240", value_parser = crate::camera_args::parse_size)]
    pub image_size: (u32, u32),
    /// Skip the image sweep.
    #[arg(long)]
    pub no_images: bool,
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
    if !a.no_images {
        match image_job(a, &prov) {
            Ok(text) => {
                use std::io::Write;
                writeln!(summary, "\n{text}")?;
            }
            Err(e) => {
                eprintln!("image sweep: {e:#}");
                failed.push("images".into());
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

/// The methods of the image sweep, in the order of the report.
pub const IMAGE_METHODS: &[(&str, fits::Fit)] = &[
    ("exact", Fit::Slice),
    ("analytic", Fit::Slice),
    ("vertex-linear", Fit::Slice),
    ("stein", Fit::Slice),
    ("poly0", Fit::Slice),
    ("poly1", Fit::Slice),
    ("poly2", Fit::Slice),
    ("poly2", Fit::Lsq),
    ("poly3", Fit::Slice),
    ("poly4", Fit::Slice),
    ("preint3d", Fit::Slice),
    ("partial", Fit::Slice),
];

/// The image sweep of the main job: the generated `prototype` scene (convex, so the MPVO
/// order is exact), TF `smooth`, reference by the ray caster, PT with every method.
fn image_job(a: &RunArgs, prov: &crate::provenance::Provenance) -> anyhow::Result<String> {
    let src = renderers::source::MeshSource::parse("prototype", None, None)?;
    let mesh = renderers::source::load(&src, None, renderers::generate::DEFAULT_SEED)?;
    let tf = fits::tf::builtin("smooth")?;
    let b = mesh.bounds();
    let cam = renderers::camera::Camera::framing(
        b.min.into(),
        b.max.into(),
        a.image_size.0,
        a.image_size.1,
    )?;
    let order = renderers::pt::mpvo_order(&mesh, &cam);
    let spec = fits::TableSpec {
        l_max: mesh.max_thickness(),
        ..fits::TableSpec::default()
    };
    let cases: Vec<crate::images::ImageCase> = IMAGE_METHODS
        .iter()
        .map(|&(m, fit)| {
            Ok(crate::images::ImageCase {
                desc: fits::method_desc(m)?,
                spec: fits::TableSpec {
                    fit,
                    ..spec.clone()
                },
            })
        })
        .collect::<anyhow::Result<_>>()?;
    let dir = a.out_dir.join("images").join("prototype");
    let (_, sw) = crate::images::image_sweep(
        "prototype",
        &mesh,
        &tf,
        &cam,
        &order,
        "mpvo",
        &cases,
        Some(&dir),
    )?;
    let csv = crate::images::write_csv(
        &dir.join("images.csv"),
        &sw.rows,
        prov,
        &format!(
            "scene=prototype tf=smooth size={}x{} sort=mpvo camera={}",
            a.image_size.0,
            a.image_size.1,
            cam.describe()
        ),
    )?;
    println!("wrote {} and the images beside it", csv.display());
    for (l, e) in &sw.failures {
        eprintln!("image sweep: {l} failed: {e:#}");
    }
    let mut t = format!(
        "## Images: prototype, TF smooth, {}x{}, MPVO order, against the ray caster ({})\n\n```\n{:<22} {:>10} {:>10} {:>10} {:>8} {:>9}\n",
        a.image_size.0,
        a.image_size.1,
        csv.display(),
        "label",
        "rmse",
        "p99",
        "max",
        "psnr",
        "frame ms"
    );
    for r in &sw.rows {
        t.push_str(&format!(
            "{:<22} {:>10.3e} {:>10.3e} {:>10.3e} {:>8.1} {:>9.1}\n",
            r.label,
            r.rmse,
            r.p99_abs,
            r.max_abs,
            r.psnr,
            r.frame_s * 1e3
        ));
    }
    t.push_str("```\n");
    print!("{t}");
    anyhow::ensure!(
        sw.failures.is_empty(),
        "{} image case(s) failed",
        sw.failures.len()
    );
    Ok(t)
}
