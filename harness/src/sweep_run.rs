//! `ptbench sweep`: runs the cases of a sweep ([`crate::sweep_spec`]) and appends one CSV
//! row per case ([`SweepRow`]): every option, the error against the cached ray-cast
//! reference, timings per phase (median of k runs, with min and max), the cold table build,
//! the speed of light, what was drawn and skipped, memory, and provenance.
//!
//! Resumable: a case whose key (a stable hash of its options and of its inputs' contents:
//! mesh file identity or preset, TF knots) is already in the CSV is skipped. Scale-out by
//! `--shard K/N` (a deterministic part of the cases) and `ptbench merge`.
//!
//! What is expensive and unchanged is computed once per sweep and reused, and the summary
//! says so: meshes, references (on disk, across runs), visibility orders, tables (one cold
//! build per table configuration), speed-of-light frames.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use fits::{Method, MethodKind, TransferFunction};
use renderers::camera::Camera;
use renderers::mesh::Mesh;
use renderers::pt::{Framebuffer, Interp, Order, PtOptions, Shading};
use renderers::source::MeshSource;

use crate::provenance::Provenance;
use crate::reference_cmd::{Integrator, Reference, fnv1a64};
use crate::sweep_spec::{CaseSpec, Shard, SweepFile, parse_shard};

/// Options of `ptbench sweep`.
#[derive(Args, Clone, Debug)]
#[command(after_long_help = crate::sweep_spec::FORMAT_HELP)]
pub struct SweepArgs {
    /// The sweep file (TOML); or use --preset.
    #[arg(value_name = "FILE.toml", required_unless_present = "preset")]
    pub file: Option<PathBuf>,
    /// A built-in sweep: `tiny` (seconds), `default` (the main job's), `paper-sizes` (the
    /// main job's frame rates over the paper's five mesh sizes at 1280x960, timing only),
    /// `paper` (the paper's five mesh sizes at 1280x960 with poly2, poly4, preint3d, against
    /// the reference), `full` (the whole grid).
    #[arg(long, value_parser = ["tiny", "default", "paper-sizes", "paper", "full"], conflicts_with = "file")]
    pub preset: Option<String>,
    /// Output CSV (default `results/sweeps/<name>.csv`, `<name>.shard-K-of-N.csv` with --shard).
    #[arg(long, value_name = "CSV")]
    pub out: Option<PathBuf>,
    /// Run the K-th of N deterministic parts of the cases (`ptbench merge` joins the CSVs).
    #[arg(long, value_parser = parse_shard, value_name = "K/N")]
    pub shard: Option<Shard>,
    /// Timed frames per case (median, min and max are recorded).
    #[arg(long, allow_hyphen_values = true, value_name = "K", value_parser = crate::options::parse_count::<usize>)]
    pub runs: Option<usize>,
    /// Override the TF axis (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub tfs: Vec<String>,
    /// Override the method axis.
    #[arg(long, value_delimiter = ',')]
    pub methods: Vec<String>,
    /// Override the fit axis.
    #[arg(long, value_delimiter = ',')]
    pub fits: Vec<String>,
    /// Override the precision axis.
    #[arg(long, value_delimiter = ',')]
    pub precisions: Vec<String>,
    /// Override the sort axis.
    #[arg(long, value_delimiter = ',')]
    pub sorts: Vec<String>,
    /// Override the interpolation axis.
    #[arg(long, value_delimiter = ',')]
    pub interps: Vec<String>,
    /// Override the framebuffer axis.
    #[arg(long, value_delimiter = ',')]
    pub framebuffers: Vec<String>,
    /// Override the image-size axis (`WxH`, comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub sizes: Vec<String>,
    /// Folder of cached reference images.
    #[arg(long, default_value = crate::reference_cmd::DEFAULT_CACHE_DIR, value_name = "DIR")]
    pub cache_dir: PathBuf,
    /// Folder of the real data sets (default $PTBENCH_DATA_DIR, else ../shared/data).
    #[arg(long, value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
    /// Run the cases recorded as failed again.
    #[arg(long)]
    pub retry_failed: bool,
    /// Resume from rows of any commit (by default rows written at another commit are set
    /// aside in `<name>.from-<commit>.csv` and their cases run again, so that a CSV never
    /// mixes the results of different code).
    #[arg(long)]
    pub any_commit: bool,
    /// No image panels (reference | method | diff) per case.
    #[arg(long)]
    pub no_images: bool,
    /// No plots after the sweep.
    #[arg(long)]
    pub no_plots: bool,
    /// Print the cases (and which are done) and exit.
    #[arg(long)]
    pub list: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl SweepArgs {
    /// Arguments for running `file` (everything else default).
    pub fn for_file(file: SweepFile) -> (SweepArgs, SweepFile) {
        (
            SweepArgs {
                file: None,
                preset: None,
                out: None,
                shard: None,
                runs: None,
                tfs: Vec::new(),
                methods: Vec::new(),
                fits: Vec::new(),
                precisions: Vec::new(),
                sorts: Vec::new(),
                interps: Vec::new(),
                framebuffers: Vec::new(),
                sizes: Vec::new(),
                cache_dir: PathBuf::from(crate::reference_cmd::DEFAULT_CACHE_DIR),
                data_dir: None,
                retry_failed: false,
                any_commit: false,
                no_images: false,
                no_plots: false,
                list: false,
                quiet: false,
            },
            file,
        )
    }
}

/// One row of a sweep CSV: one case.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct SweepRow {
    /// Stable hash of the case's options and inputs (hex).
    pub key: String,
    /// Position of the case in the sweep's expansion (merged shards sort by it).
    pub case_index: usize,
    /// Sweep name.
    pub sweep: String,
    /// `ok` or `failed`.
    pub status: String,
    /// Why it failed (empty when ok).
    pub error: String,
    /// Scene label.
    pub scene: String,
    /// Mesh source (file or preset).
    pub mesh: String,
    /// Tetrahedra in the mesh.
    pub tets: usize,
    /// Camera name (`default`, `orbit:k/n`, `eye=…`).
    pub camera: String,
    /// The exact camera, as `render`/`reference` options.
    pub camera_line: String,
    /// Image size `WxH`.
    pub size: String,
    /// TF.
    pub tf: String,
    /// Method.
    pub method: String,
    /// Configuration label (`poly2-slice-f32`).
    pub label: String,
    /// Fit (`-` where unused).
    pub fit: String,
    /// Precision.
    pub precision: String,
    /// Build.
    pub build: String,
    /// Texels per scalar axis.
    pub table_size: String,
    /// Thickness slices (preint3d).
    pub l_slices: String,
    /// Thickness axis (preint3d).
    pub l_axis: String,
    /// Largest thickness the tables cover (the mesh's largest tetrahedron).
    pub l_max: f64,
    /// Framebuffer.
    pub framebuffer: String,
    /// Visibility sort.
    pub sort: String,
    /// Interpolation.
    pub interp: String,
    /// Device.
    pub device: String,
    /// RMSE over covered pixels against the reference (NaN without a reference).
    pub rmse: f64,
    /// Mean absolute error.
    pub mean_abs: f64,
    /// 99th percentile of the absolute error.
    pub p99_abs: f64,
    /// Largest absolute error.
    pub max_abs: f64,
    /// PSNR, dB.
    pub psnr: f64,
    /// Pixels compared.
    pub covered_pixels: usize,
    /// Timed frames.
    pub runs: usize,
    /// Frame time (projection + binning + raster; sort excluded), median, ms.
    pub frame_ms: f64,
    /// Fastest frame, ms.
    pub frame_min_ms: f64,
    /// Slowest frame, ms.
    pub frame_max_ms: f64,
    /// Visibility sort, ms.
    pub sort_ms: f64,
    /// Projection and classification, median, ms.
    pub projection_ms: f64,
    /// Binning to tiles, median, ms.
    pub binning_ms: f64,
    /// Rasterisation + integration + blending, median, ms.
    pub raster_ms: f64,
    /// The same frame with a constant integrand, median, ms.
    pub speed_of_light_ms: f64,
    /// Table build from an empty slice cache, s.
    pub build_cold_s: f64,
    /// The same build again, with the slice cache warm, s.
    pub build_warm_s: f64,
    /// Slice-cache hits during the cold build (0 by construction; the cache's own count).
    pub build_cache_hits: u64,
    /// True when this case reused the table built for an earlier case of the sweep.
    pub table_reused: bool,
    /// Table memory, bytes.
    pub table_bytes: usize,
    /// Fragments shaded.
    pub fragments: u64,
    /// Tetrahedra drawn.
    pub tets_drawn: usize,
    /// Skipped: zero extinction over their scalar range.
    pub skipped_invisible: usize,
    /// Skipped: off-screen.
    pub skipped_offscreen: usize,
    /// Skipped: degenerate projection.
    pub skipped_degenerate: usize,
    /// MPVO visibility cycles broken.
    pub mpvo_cycles: usize,
    /// True when the reference image came from the disk cache.
    pub reference_cached: bool,
    /// Ray-cast time of the reference (of the original run when cached), s.
    pub reference_s: f64,
    /// Peak resident memory of the process during the case, bytes.
    pub peak_rss_bytes: u64,
    /// Machine.
    pub machine: String,
    /// Commit.
    pub commit: String,
    /// Date.
    pub date: String,
}

impl SweepRow {
    /// The view it renders: scene, camera, image size and TF (its reference image).
    pub fn view(&self) -> (&str, &str, &str, &str) {
        (&self.scene, &self.camera, &self.size, &self.tf)
    }

    /// Frames per second from the median frame.
    pub fn fps(&self) -> f64 {
        1e3 / self.frame_ms
    }

    /// The configuration as the plots name it: label, then the non-default render options.
    pub fn config(&self) -> String {
        let mut s = self.label.clone();
        for (v, d) in [
            (&self.sort, "centroid"),
            (&self.interp, "screen"),
            (&self.framebuffer, "f32"),
        ] {
            if v != d && v != "-" {
                s.push('/');
                s.push_str(v);
            }
        }
        s
    }
}

/// Reads a sweep CSV (`#` lines skipped), refusing one whose columns are not [`SweepRow`]'s
/// with the advice for a sweep's own CSV (resumed or appended to): another `--out`.
pub fn read_rows(path: &Path) -> anyhow::Result<Vec<SweepRow>> {
    read_rows_for(path, "give another --out or move the file away")
}

/// [`read_rows`] with `fix` as the refusal's advice, for a CSV read as an input (`merge`,
/// `claims`), where another `--out` would not help.
pub fn read_rows_for(path: &Path, fix: &str) -> anyhow::Result<Vec<SweepRow>> {
    crate::sweep::read_records_with(path, Some((&csv_header(), fix)))
}

/// The column names of [`SweepRow`].
pub fn csv_header() -> Vec<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.serialize(empty_row()).expect("in-memory CSV");
    let data = w.into_inner().expect("in-memory CSV");
    let text = String::from_utf8(data).expect("CSV is UTF-8");
    text.lines()
        .next()
        .unwrap_or_default()
        .split(',')
        .map(String::from)
        .collect()
}

fn empty_row() -> SweepRow {
    SweepRow {
        key: String::new(),
        case_index: 0,
        sweep: String::new(),
        status: String::new(),
        error: String::new(),
        scene: String::new(),
        mesh: String::new(),
        tets: 0,
        camera: String::new(),
        camera_line: String::new(),
        size: String::new(),
        tf: String::new(),
        method: String::new(),
        label: String::new(),
        fit: String::new(),
        precision: String::new(),
        build: String::new(),
        table_size: String::new(),
        l_slices: String::new(),
        l_axis: String::new(),
        l_max: f64::NAN,
        framebuffer: String::new(),
        sort: String::new(),
        interp: String::new(),
        device: String::new(),
        rmse: f64::NAN,
        mean_abs: f64::NAN,
        p99_abs: f64::NAN,
        max_abs: f64::NAN,
        psnr: f64::NAN,
        covered_pixels: 0,
        runs: 0,
        frame_ms: f64::NAN,
        frame_min_ms: f64::NAN,
        frame_max_ms: f64::NAN,
        sort_ms: f64::NAN,
        projection_ms: f64::NAN,
        binning_ms: f64::NAN,
        raster_ms: f64::NAN,
        speed_of_light_ms: f64::NAN,
        build_cold_s: f64::NAN,
        build_warm_s: f64::NAN,
        build_cache_hits: 0,
        table_reused: false,
        table_bytes: 0,
        fragments: 0,
        tets_drawn: 0,
        skipped_invisible: 0,
        skipped_offscreen: 0,
        skipped_degenerate: 0,
        mpvo_cycles: 0,
        reference_cached: false,
        reference_s: f64::NAN,
        peak_rss_bytes: 0,
        machine: String::new(),
        commit: String::new(),
        date: String::new(),
    }
}

/// Appends rows to a CSV, writing the provenance header and the column names when the file
/// is new.
pub struct RowWriter {
    w: csv::Writer<std::fs::File>,
}

impl RowWriter {
    /// Opens `path` for appending (creating it with a header when absent or empty).
    pub fn open(path: &Path, prov: &Provenance, options: &str) -> anyhow::Result<RowWriter> {
        if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(d)
                .with_context(|| format!("{}: cannot create folder", d.display()))?;
        }
        let fresh = std::fs::metadata(path)
            .map(|m| m.len() == 0)
            .unwrap_or(true);
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .with_context(|| format!("{}: cannot open for appending", path.display()))?;
        use std::io::Write;
        if fresh {
            prov.write_header(&mut f, options)
                .with_context(|| format!("{}: cannot write", path.display()))?;
            writeln!(f, "{}", csv_header().join(","))?;
        } else {
            writeln!(
                f,
                "# resumed: {} | {} | {} | {}",
                prov.command, prov.commit, prov.machine, prov.date
            )?;
        }
        let w = csv::WriterBuilder::new().has_headers(false).from_writer(f);
        Ok(RowWriter { w })
    }

    /// Appends one row and flushes (an interrupted sweep keeps every finished case).
    pub fn push(&mut self, row: &SweepRow) -> anyhow::Result<()> {
        self.w.serialize(row)?;
        self.w.flush()?;
        Ok(())
    }
}

/// Cuts a sweep CSV back to its last complete line when it does not end in a newline (the
/// sweep was killed, or the disk filled, while it appended a row): that row could not be
/// parsed, and it stopped the resume that README promises. Returns the bytes dropped.
pub fn drop_cut_short_row(path: &Path) -> anyhow::Result<u64> {
    if !crate::sweep::ends_cut_short(path) {
        return Ok(0);
    }
    let data = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let keep = data.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .and_then(|f| f.set_len(keep as u64))
        .with_context(|| format!("{}: cannot drop its cut-short last row", path.display()))?;
    Ok((data.len() - keep) as u64)
}

/// Whether the file holds nothing but `#` and blank lines: no column header, no rows (an
/// empty file, or a sweep killed while it wrote its provenance lines).
fn is_headerless(path: &Path) -> anyhow::Result<bool> {
    let text = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    Ok(text
        .split(|&b| b == b'\n')
        .all(|l| l.trim_ascii().is_empty() || l.starts_with(b"#")))
}

/// Empties a headerless sweep CSV ([`is_headerless`]) that is not empty, so that
/// [`RowWriter::open`] writes its provenance and header afresh (it wrote rows under the cut
/// provenance lines, without a header; an empty file was refused as "its columns are not
/// those this ptbench writes (it has ``"). Returns whether the file had content to drop.
fn drop_headerless(path: &Path) -> anyhow::Result<bool> {
    let len = std::fs::metadata(path)
        .with_context(|| format!("{}: cannot read", path.display()))?
        .len();
    if len == 0 || !is_headerless(path)? {
        return Ok(false);
    }
    std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .and_then(|f| f.set_len(0))
        .with_context(|| format!("{}: cannot empty it", path.display()))?;
    Ok(true)
}

/// The key of a case: FNV-1a of its options and of its inputs' identities.
pub fn case_key(case: &CaseSpec, mesh_id: &str, tf: &TransferFunction) -> String {
    case_key_of(case, mesh_id, &crate::reference_cmd::tf_key(tf))
}

/// [`case_key`] with the TF's key computed already (once per TF, not once per case).
fn case_key_of(case: &CaseSpec, mesh_id: &str, tf_key: &str) -> String {
    format!(
        "{:016x}",
        fnv1a64(&format!(
            "sweep-case v1 | {} | {mesh_id} | {tf_key}",
            case.options_text(),
        ))
    )
}

/// The identity of a mesh source before loading it (file path, size and mtime; or preset,
/// cells and seed) plus the scalar.
pub fn source_id(src: &MeshSource, scalar: Option<&str>, seed: u64) -> String {
    format!(
        "{} scalar={}",
        crate::reference_cmd::source_key(src, seed),
        scalar.unwrap_or("(natural)")
    )
}

/// Peak resident set of this process since the last [`reset_peak_rss`], bytes (0 where
/// `/proc` is absent).
pub fn peak_rss() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|k| k.parse::<u64>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

/// Resets the kernel's peak-RSS mark (Linux `clear_refs` 5); harmless where unsupported.
pub fn reset_peak_rss() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

struct Scene {
    mesh: Mesh,
    id: String,
    /// False for timing-only scenes.
    reference: bool,
}

/// Options of one PT render for a case.
fn pt_options(c: &CaseSpec) -> PtOptions {
    PtOptions {
        interp: if c.interp == "perspective" {
            Interp::Perspective
        } else {
            Interp::Screen
        },
        framebuffer: match c.framebuffer.as_str() {
            "u8" => Framebuffer::U8,
            "f16" => Framebuffer::F16,
            _ => Framebuffer::F32,
        },
        front_to_back: false,
    }
}

/// What the runner reused, for the summary.
#[derive(Default, Debug, Clone)]
pub struct Reuse {
    /// Cases skipped because their key was in the CSV already.
    pub skipped_done: usize,
    /// Cases run.
    pub ran: usize,
    /// Cases that failed.
    pub failed: Vec<(String, String)>,
    /// References read from the disk cache / ray-cast.
    pub references_cached: usize,
    /// References ray-cast.
    pub references_computed: usize,
    /// Tables reused from an earlier case.
    pub tables_reused: usize,
    /// Tables built (cold).
    pub tables_built: usize,
    /// Visibility orders reused.
    pub orders_reused: usize,
    /// Speed-of-light frames reused.
    pub sol_reused: usize,
    /// Warnings about the scenes' meshes (folded cells excluded: the images are of the
    /// remaining cells), one per scene load; printed when the scene loads and in the summary.
    pub warnings: Vec<String>,
}

/// The sweep's name and cases after the command-line overrides.
pub fn resolve(args: &SweepArgs, file: Option<SweepFile>) -> anyhow::Result<(String, SweepFile)> {
    let mut f = match (file, &args.file, &args.preset) {
        (Some(f), _, _) => f,
        (None, Some(p), _) => SweepFile::read(p)?,
        (None, None, Some(name)) => crate::sweep_presets::preset(name, args.data_dir.as_deref())?,
        (None, None, None) => anyhow::bail!("give a sweep file or --preset"),
    };
    let ov = |dst: &mut Vec<String>, src: &[String]| {
        if !src.is_empty() {
            *dst = src.to_vec();
        }
    };
    ov(&mut f.axes.tfs, &args.tfs);
    ov(&mut f.axes.methods, &args.methods);
    ov(&mut f.axes.fits, &args.fits);
    ov(&mut f.axes.precisions, &args.precisions);
    ov(&mut f.axes.sorts, &args.sorts);
    ov(&mut f.axes.interps, &args.interps);
    ov(&mut f.axes.framebuffers, &args.framebuffers);
    ov(&mut f.axes.sizes, &args.sizes);
    if let Some(r) = args.runs {
        f.runs = Some(r);
    }
    let name = f
        .name
        .clone()
        .or_else(|| {
            args.file
                .as_ref()
                .and_then(|p| p.file_stem())
                .map(|s| s.to_string_lossy().into_owned())
        })
        .or_else(|| args.preset.clone())
        .unwrap_or_else(|| "sweep".into());
    Ok((crate::sweep::sanitize(&name), f))
}

/// The warning for the rows of `csv` (`done`) whose case is not among this sweep's case keys
/// (`known`), the scenes skipped as optional (`skipped`, labels) aside; `None` when there are
/// none.
pub fn stale_rows_note(
    csv: &Path,
    done: &[SweepRow],
    known: &HashSet<String>,
    skipped: &[String],
) -> Option<String> {
    let stale: Vec<&SweepRow> = done
        .iter()
        .filter(|r| !known.contains(&r.key) && !skipped.contains(&r.scene))
        .collect();
    let r = stale.first()?;
    Some(format!(
        "warning: {}: {} row(s) are of cases that this sweep does not have (e.g. key {}: scene \
         {}, camera {}, size {}, TF {}, {}, sort {}): the sweep file, its axes, a TF or a mesh \
         changed since they were written; they stay in the CSV, its summary and plots; give \
         --out another CSV for this sweep's cases alone",
        csv.display(),
        stale.len(),
        r.key,
        r.scene,
        r.camera,
        r.size,
        r.tf,
        r.label,
        r.sort
    ))
}

/// The CSV path of a sweep.
pub fn out_path(args: &SweepArgs, name: &str) -> PathBuf {
    args.out.clone().unwrap_or_else(|| {
        let file = match args.shard {
            Some(s) => format!("{name}.shard-{}-of-{}.csv", s.k, s.n),
            None => format!("{name}.csv"),
        };
        Path::new("results").join("sweeps").join(file)
    })
}

/// The outcome of a sweep run.
pub struct SweepOutcome {
    /// The CSV.
    pub csv: PathBuf,
    /// Every row now in the CSV (earlier runs' too).
    pub rows: Vec<SweepRow>,
    /// What was reused and what failed.
    pub reuse: Reuse,
}

/// Runs `ptbench sweep`.
pub fn run(args: &SweepArgs) -> anyhow::Result<()> {
    let out = run_sweep(args, None)?;
    if args.list {
        return Ok(());
    }
    crate::outln!("{}", summary_text(&out.rows, &out.reuse));
    if !args.no_plots {
        let dir = out.csv.with_extension("");
        for p in crate::figures::sweep_plots(&out.csv, &out.rows, &dir)? {
            crate::outln!("wrote {}", p.display());
        }
    }
    crate::outln!("wrote {}", out.csv.display());
    anyhow::ensure!(
        out.reuse.failed.is_empty(),
        "{} case(s) failed; their rows (status failed) say why",
        out.reuse.failed.len()
    );
    Ok(())
}

/// Runs the sweep of `args` (or of `file`, when given); returns its CSV and rows.
pub fn run_sweep(args: &SweepArgs, file: Option<SweepFile>) -> anyhow::Result<SweepOutcome> {
    let (name, f) = resolve(args, file)?;
    let runs = f.runs.unwrap_or(3);
    anyhow::ensure!(
        (1..=1000).contains(&runs),
        "{}: give 1..=1000 timed frames per case",
        if args.runs.is_some() {
            format!("--runs {runs}")
        } else {
            format!("runs = {runs} (the sweep file's)")
        }
    );
    let cases = f.expand()?;
    let csv = out_path(args, &name);
    if !args.list {
        // Before the first case: the sweep makes these folders, unless a file is in the way.
        crate::outputs::check_folder("--out", &csv, true)?;
        crate::outputs::check_dir("--cache-dir", &args.cache_dir)?;
    }
    let prov = Provenance::capture();
    if csv.exists() && !args.list && drop_headerless(&csv)? {
        crate::errln!(
            "note: {}: no column header (the sweep that made it was interrupted before it \
             wrote one); starting it afresh",
            csv.display()
        );
    }
    if csv.exists() && !args.list {
        let dropped = drop_cut_short_row(&csv)?;
        // The cut line was the column header (the sweep stopped while writing it): the
        // rows were written under the provenance lines without a header, and the CSV was
        // refused from then on as "its columns are not those this ptbench writes".
        if dropped > 0 && drop_headerless(&csv)? {
            crate::errln!(
                "note: {}: its column header was cut short (the sweep that made it was \
                 interrupted while writing it) and it holds no rows; starting it afresh",
                csv.display()
            );
        } else if dropped > 0 {
            crate::errln!(
                "note: {}: its last row was cut short ({dropped} bytes without a final \
                 newline: the sweep was interrupted while writing it); dropped it, so its case \
                 runs again",
                csv.display()
            );
        }
    }
    let mut done: Vec<SweepRow> = if csv.exists() && !is_headerless(&csv)? {
        read_rows(&csv)?
    } else {
        Vec::new()
    };
    // Rows of other code: set aside (the file moved, this commit's rows written back), so
    // their cases run again and the CSV holds one commit's results.
    let mut kept_back = Vec::new();
    if !args.any_commit && !args.list && done.iter().any(|r| r.commit != prov.commit) {
        let other = done
            .iter()
            .find(|r| r.commit != prov.commit)
            .map(|r| crate::sweep::sanitize(&r.commit.chars().take(12).collect::<String>()))
            .unwrap_or_default();
        let aside = csv.with_extension(format!("from-{other}.csv"));
        std::fs::rename(&csv, &aside).with_context(|| {
            format!(
                "{}: cannot move aside to {}",
                csv.display(),
                aside.display()
            )
        })?;
        let (same, stale): (Vec<SweepRow>, Vec<SweepRow>) =
            done.into_iter().partition(|r| r.commit == prov.commit);
        crate::errln!(
            "sweep {name}: {} row(s) of {} were written at another commit ({other}…): moved \
             aside to {}, their cases run again (--any-commit resumes from them)",
            stale.len(),
            csv.display(),
            aside.display()
        );
        kept_back = same.clone();
        done = same;
    }
    let data_dir = crate::mesh_cmd::MeshOpts {
        data_dir: args.data_dir.clone(),
        ..Default::default()
    }
    .data_dir();
    // Scene sources and TFs first: keys need them, and bad names fail before any work.
    let mut sources: Vec<Option<MeshSource>> = Vec::new();
    for s in &f.scenes {
        match MeshSource::parse(&s.mesh, s.q.as_deref(), data_dir.as_deref()) {
            Ok(src) => sources.push(Some(src)),
            Err(e) if s.optional => {
                crate::errln!(
                    "sweep: scene '{}' skipped: {e} (it is optional; give --data-dir to include it)",
                    s.label()
                );
                sources.push(None);
            }
            Err(e) => {
                return Err(anyhow::Error::new(e).context(format!("scene '{}'", s.label())));
            }
        }
    }
    let mut tfs: HashMap<String, TransferFunction> = HashMap::new();
    for c in &cases {
        if !tfs.contains_key(&c.tf) {
            let tf =
                fits::tf::load(&c.tf, None).with_context(|| format!("axes.tfs: '{}'", c.tf))?;
            tfs.insert(c.tf.clone(), tf);
        }
    }
    let tf_keys: HashMap<&String, String> = tfs
        .iter()
        .map(|(name, tf)| (name, crate::reference_cmd::tf_key(tf)))
        .collect();
    let seed = renderers::generate::DEFAULT_SEED;
    let ids: Vec<Option<String>> = f
        .scenes
        .iter()
        .zip(&sources)
        .map(|(s, src)| {
            src.as_ref()
                .map(|src| source_id(src, s.scalar.as_deref(), seed))
        })
        .collect();
    let keyed: Vec<(usize, &CaseSpec, String)> = cases
        .iter()
        .enumerate()
        .filter(|(i, _)| args.shard.is_none_or(|s| s.owns(*i)))
        .filter_map(|(i, c)| {
            let id = ids[c.scene_index].as_ref()?;
            Some((i, c, case_key_of(c, id, &tf_keys[&c.tf])))
        })
        .collect();
    // Rows of cases that this sweep no longer has (the file's axes, a TF or a mesh changed
    // since they were written) stayed in the CSV and its summary without a word: `cases=2`
    // in the header, "2 of 2 cases already in" the CSV, and three rows in the summary.
    if !args.list {
        let known: HashSet<String> = cases
            .iter()
            .filter_map(|c| {
                Some(case_key_of(
                    c,
                    ids[c.scene_index].as_ref()?,
                    &tf_keys[&c.tf],
                ))
            })
            .collect();
        let skipped: Vec<String> = f
            .scenes
            .iter()
            .zip(&sources)
            .filter(|(_, src)| src.is_none())
            .map(|(s, _)| s.label())
            .collect();
        if let Some(w) = stale_rows_note(&csv, &done, &known, &skipped) {
            crate::errln!("{w}");
        }
    }
    let is_done = |k: &str| {
        done.iter()
            .any(|r| r.key == k && (r.status == "ok" || !args.retry_failed))
    };
    if args.list {
        for (i, c, k) in &keyed {
            crate::outln!(
                "{i:>5} {k} {} {}",
                if is_done(k) { "done" } else { "todo" },
                c.options_text()
            );
        }
        return Ok(SweepOutcome {
            csv,
            rows: done,
            reuse: Reuse::default(),
        });
    }
    let todo: Vec<&(usize, &CaseSpec, String)> =
        keyed.iter().filter(|(_, _, k)| !is_done(k)).collect();
    let mut reuse = Reuse {
        skipped_done: keyed.len() - todo.len(),
        ..Reuse::default()
    };
    if reuse.skipped_done > 0 {
        crate::errln!(
            "sweep {name}: {} of {} cases already in {} (skipped; --retry-failed reruns failed ones)",
            reuse.skipped_done,
            keyed.len(),
            csv.display()
        );
    }
    let mut writer = RowWriter::open(
        &csv,
        &prov,
        &format!(
            "sweep={name} runs={runs} shard={} cases={} file={}",
            args.shard
                .map_or("-".into(), |s| format!("{}/{}", s.k, s.n)),
            cases.len(),
            args.file
                .as_ref()
                .map_or("-".into(), |p| p.display().to_string())
        ),
    )?;
    for r in &kept_back {
        writer.push(r)?;
    }
    let pb = crate::progress::bar(todo.len() as u64, &format!("sweep {name}"), args.quiet);
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} {elapsed_precise} ETA {eta} {msg}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    let images_dir = csv.with_extension("").join("images");
    let mut scene: Option<(usize, anyhow::Result<Scene>)> = None;
    let mut refs: HashMap<String, std::sync::Arc<Reference>> = HashMap::new();
    let mut orders: HashMap<String, std::sync::Arc<Order>> = HashMap::new();
    let mut tables: HashMap<String, std::sync::Arc<(Method, f64, f64, u64)>> = HashMap::new();
    let mut sols: HashMap<String, f64> = HashMap::new();
    let mut gpu: Option<Result<crate::render_device::Device, String>> = None;
    for (i, c, key) in todo {
        pb.set_message(format!("{} {} {}", c.scene, c.method_label(), c.sort));
        if scene.as_ref().is_none_or(|(si, _)| *si != c.scene_index) {
            // A new scene: drop the previous one's caches (they hold its meshes' orders).
            orders.clear();
            tables.clear();
            sols.clear();
            let spec = &f.scenes[c.scene_index];
            let src = sources[c.scene_index].as_ref().expect("filtered above");
            let loaded = renderers::source::load(src, spec.scalar.as_deref(), seed)
                .map_err(anyhow::Error::from)
                .and_then(|mesh| {
                    crate::options::check_f32_scalars(&spec.mesh, &mesh)?;
                    Ok(mesh)
                })
                .with_context(|| format!("loading scene '{}' ({})", spec.label(), spec.mesh))
                .map(|mesh| Scene {
                    // References are keyed by the loaded content (a copy or a touched file
                    // finds its cached images); the cases by the source, known unloaded.
                    id: crate::reference_cmd::mesh_key(&mesh),
                    mesh,
                    reference: spec.reference.unwrap_or(true),
                });
            if let Ok(sc) = &loaded
                && let Some(w) = sc.mesh.report().warning()
            {
                let w = format!("scene '{}': {w}", spec.label());
                pb.suspend(|| crate::errln!("{w}"));
                if !reuse.warnings.contains(&w) {
                    reuse.warnings.push(w);
                }
            }
            scene = Some((c.scene_index, loaded));
        }
        let sc = scene.as_ref().map(|(_, s)| s).expect("set above");
        reset_peak_rss();
        let mut row = empty_row();
        row.key = key.clone();
        row.case_index = *i;
        row.sweep = name.clone();
        row.machine = prov.machine.clone();
        row.commit = prov.commit.clone();
        row.date = prov.date.clone();
        fill_options(&mut row, c);
        // The renderer: the CPU one, or the wgpu one opened once for the sweep.
        let mut cpu = crate::render_device::Device::Cpu;
        let dev: Result<&mut crate::render_device::Device, String> = if c.device == "gpu" {
            let g = gpu.get_or_insert_with(|| {
                crate::render_device::Device::open(
                    crate::render_device::DeviceArg::Gpu,
                    crate::render_device::GpuFilterArg::Shader,
                )
                .map_err(|e| format!("device gpu: {e:#}"))
            });
            g.as_mut().map_err(|e| e.clone())
        } else {
            Ok(&mut cpu)
        };
        let res = match (sc, dev) {
            (Err(e), _) => Err(anyhow::anyhow!("{e:#}")),
            (_, Err(e)) => Err(anyhow::anyhow!("{e}")),
            (Ok(sc), Ok(dev)) => run_case(
                c,
                sc,
                &tfs[&c.tf],
                runs,
                args,
                &mut row,
                &mut refs,
                &mut orders,
                &mut tables,
                &mut sols,
                &mut reuse,
                (!args.no_images).then_some(images_dir.as_path()),
                dev,
            ),
        };
        match res {
            Ok(()) => row.status = "ok".into(),
            Err(e) => {
                row.status = "failed".into();
                row.error = format!("{e:#}");
                reuse.failed.push((c.options_text(), row.error.clone()));
                // (`println` would print nothing where the bar is hidden: --quiet or a log.)
                pb.suspend(|| crate::errln!("FAILED {}: {}", c.options_text(), row.error));
            }
        }
        row.peak_rss_bytes = peak_rss();
        writer.push(&row)?;
        reuse.ran += 1;
        pb.inc(1);
    }
    pb.finish_and_clear();
    drop(writer);
    let rows = read_rows(&csv)?;
    Ok(SweepOutcome { csv, rows, reuse })
}

fn fill_options(row: &mut SweepRow, c: &CaseSpec) {
    row.scene = c.scene.clone();
    row.camera = c.camera.name();
    row.size = c.axis("size");
    row.tf = c.tf.clone();
    row.method = c.desc.name.into();
    row.label = c.method_label();
    row.fit = c.axis("fit");
    row.precision = c.axis("precision");
    row.build = c.axis("build");
    row.table_size = c.axis("table_size");
    row.l_slices = c.axis("l_slices");
    row.l_axis = c.axis("l_axis");
    row.framebuffer = c.framebuffer.clone();
    row.sort = c.sort.clone();
    row.interp = c.interp.clone();
    row.device = c.device.clone();
}

#[allow(clippy::too_many_arguments)]
fn run_case(
    c: &CaseSpec,
    sc: &Scene,
    tf: &TransferFunction,
    runs: usize,
    args: &SweepArgs,
    row: &mut SweepRow,
    refs: &mut HashMap<String, std::sync::Arc<Reference>>,
    orders: &mut HashMap<String, std::sync::Arc<Order>>,
    tables: &mut HashMap<String, std::sync::Arc<(Method, f64, f64, u64)>>,
    sols: &mut HashMap<String, f64>,
    reuse: &mut Reuse,
    images: Option<&Path>,
    dev: &mut crate::render_device::Device,
) -> anyhow::Result<()> {
    let mesh = &sc.mesh;
    row.mesh = mesh.source().to_string();
    row.tets = mesh.tets().len();
    let cam: Camera = c.camera.camera(mesh.bounds(), c.size)?;
    row.camera_line = cam.describe();
    // Reference (disk cache across runs, memory within one; keyed by the mesh's content
    // too: scenes of equal bounds have equal default cameras).
    let view = format!("{}|{}|{}", sc.id, row.camera_line, c.tf);
    let reference = if sc.reference {
        let r = match refs.get(&view) {
            Some(r) => r.clone(),
            None => {
                let r = std::sync::Arc::new(crate::reference_cmd::reference(
                    mesh,
                    &sc.id,
                    tf,
                    &cam,
                    Integrator::Analytic,
                    Some(&args.cache_dir),
                )?);
                if r.cached {
                    reuse.references_cached += 1;
                } else {
                    reuse.references_computed += 1;
                }
                refs.insert(view.clone(), r.clone());
                r
            }
        };
        row.reference_cached = r.cached;
        row.reference_s = r.seconds.0 + r.seconds.1;
        Some(r)
    } else {
        None
    };
    // Visibility order.
    let okey = format!("{}|{}", row.camera_line, c.sort);
    let order = match orders.get(&okey) {
        Some(o) => {
            reuse.orders_reused += 1;
            o.clone()
        }
        None => {
            let o = std::sync::Arc::new(
                renderers::pt::order_by_name(&c.sort, mesh, &cam)
                    .ok_or_else(|| anyhow::anyhow!("unknown sort '{}'", c.sort))?,
            );
            orders.insert(okey.clone(), o.clone());
            o
        }
    };
    row.sort_ms = order.time.as_secs_f64() * 1e3;
    row.mpvo_cycles = order.cycles;
    // Table: one cold build per configuration (the render path is f32 tables of the scene's
    // largest thickness), reused by the cases that differ only in how they render.
    let l_max = mesh.max_thickness();
    row.l_max = l_max;
    let spec = c.table_spec(l_max);
    let build_name = match c.desc.kind {
        MethodKind::VertexLinear => "analytic",
        _ => c.desc.name,
    };
    let tkey = format!(
        "{build_name} {} {} {l_max:e}",
        row.label,
        crate::reference_cmd::tf_key(tf)
    );
    let table = match tables.get(&tkey) {
        Some(t) => {
            reuse.tables_reused += 1;
            row.table_reused = true;
            t.clone()
        }
        None => {
            // Through the device: `build = gpu` is the GPU's own build (device = gpu).
            let (m, counters) = fits::tables::cold(|| {
                let t0 = Instant::now();
                dev.build_method(build_name, tf, &spec)
                    .map(|m| (m, t0.elapsed().as_secs_f64()))
            });
            let (m, cold_s) = m.with_context(|| format!("building {}", row.label))?;
            let t1 = Instant::now();
            drop(dev.build_method(build_name, tf, &spec)?);
            let warm_s = t1.elapsed().as_secs_f64();
            reuse.tables_built += 1;
            let t = std::sync::Arc::new((m, cold_s, warm_s, counters.hits));
            tables.insert(tkey, t.clone());
            t
        }
    };
    let (method, cold_s, warm_s, hits) = (&table.0, table.1, table.2, table.3);
    row.build_cold_s = cold_s;
    row.build_warm_s = warm_s;
    row.build_cache_hits = hits;
    row.table_bytes = method.memory_bytes();
    let shading = match c.desc.kind {
        MethodKind::VertexLinear => Shading::VertexLinear(method),
        _ => Shading::Segment(method),
    };
    let opts = pt_options(c);
    // Timed frames; the first one's image is the case's image (images do not depend on
    // the run or the thread count).
    let mut frames = Vec::with_capacity(runs);
    let (mut proj, mut bin, mut ras) = (Vec::new(), Vec::new(), Vec::new());
    let mut image = None;
    let mut stats = None;
    for _ in 0..runs {
        let t = Instant::now();
        let (img, st) = dev.render(mesh, tf, &cam, &order, &shading, &opts)?;
        frames.push(t.elapsed().as_secs_f64() * 1e3);
        proj.push(st.project.as_secs_f64() * 1e3);
        bin.push(st.bin.as_secs_f64() * 1e3);
        ras.push(st.raster.as_secs_f64() * 1e3);
        if image.is_none() {
            image = Some(img);
            stats = Some(st);
        }
    }
    let image = image.expect("runs >= 1");
    let st = stats.expect("runs >= 1");
    row.runs = runs;
    row.frame_min_ms = frames.iter().copied().fold(f64::INFINITY, f64::min);
    row.frame_max_ms = frames.iter().copied().fold(0.0, f64::max);
    row.frame_ms = median(&mut frames);
    row.projection_ms = median(&mut proj);
    row.binning_ms = median(&mut bin);
    row.raster_ms = median(&mut ras);
    row.fragments = st.fragments;
    row.tets_drawn = st.drawn();
    row.skipped_invisible = st.culled_invisible;
    row.skipped_offscreen = st.culled_offscreen;
    row.skipped_degenerate = st.degenerate;
    // Speed of light: same order, geometry and options with a constant integrand.
    let skey = format!(
        "{okey}|{:?}|{:?}|{}",
        opts.interp, opts.framebuffer, c.device
    );
    row.speed_of_light_ms = match sols.get(&skey) {
        Some(&v) => {
            reuse.sol_reused += 1;
            v
        }
        None => {
            let sol = Shading::Constant([0.01, 0.01, 0.01, 0.02]);
            let mut ts: Vec<f64> = Vec::with_capacity(runs);
            for _ in 0..runs {
                let t = Instant::now();
                dev.render(mesh, tf, &cam, &order, &sol, &opts)?;
                ts.push(t.elapsed().as_secs_f64() * 1e3);
            }
            let v = median(&mut ts);
            sols.insert(skey, v);
            v
        }
    };
    if let Some(r) = &reference {
        let m = renderers::image::compare(&image, &r.image, (&row.label, "reference"), None)?;
        row.rmse = m.rmse;
        row.mean_abs = m.mean_abs;
        row.p99_abs = m.p99_abs;
        row.max_abs = m.max_abs;
        row.psnr = m.psnr;
        row.covered_pixels = m.covered_pixels;
        if let Some(dir) = images {
            let d = dir.join(crate::sweep::sanitize(&c.scene));
            let p = d.join(format!(
                "{}_{}.png",
                crate::sweep::sanitize(&row.config()),
                &row.key[..8]
            ));
            crate::figures::image_panel(
                &r.image,
                &image,
                &format!("{} | {}", c.scene, row.config()),
                &p,
            )?;
        }
    }
    Ok(())
}

/// The summary printed after a sweep: per scene, one line per configuration; the error
/// budget (method vs sort vs interpolation) where the sweep has the cases for it; what was
/// reused; the failures.
pub fn summary_text(rows: &[SweepRow], reuse: &Reuse) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let ok = || rows.iter().filter(|r| r.status == "ok");
    for view in crate::sweep::distinct(ok().map(SweepRow::view)) {
        let (scene, cam, size, tf) = view;
        let rs: Vec<&SweepRow> = ok().filter(|r| r.view() == view).collect();
        let _ = writeln!(
            o,
            "\n## {scene}, camera {cam}, {size}, TF {tf} ({} tets)\n\n```\n{:<36} {:>10} {:>10} {:>10} {:>8} {:>9} {:>8} {:>8} {:>9}",
            rs[0].tets,
            "configuration",
            "rmse",
            "p99",
            "max",
            "psnr",
            "frame ms",
            "sol ms",
            "build s",
            "MiB"
        );
        for r in &rs {
            let _ = writeln!(
                o,
                "{:<36} {:>10.3e} {:>10.3e} {:>10.3e} {:>8.1} {:>9.1} {:>8.1} {:>8.3} {:>9.2}",
                r.config(),
                r.rmse,
                r.p99_abs,
                r.max_abs,
                r.psnr,
                r.frame_ms,
                r.speed_of_light_ms,
                r.build_cold_s,
                r.table_bytes as f64 / (1 << 20) as f64
            );
        }
        let _ = writeln!(o, "```");
        let budget = error_budget(&rs);
        if !budget.is_empty() {
            let _ = writeln!(
                o,
                "\nError budget (RMSE against the reference): the method alone is MPVO + perspective-correct \
                 interpolation; the sort adds the difference centroid − MPVO, screen-linear interpolation \
                 the difference screen − perspective.\n\n```\n{:<28} {:>10} {:>10} {:>10} {:>12} {:>12}",
                "label", "default", "mpvo", "mpvo+persp", "sort share", "interp share"
            );
            for b in budget {
                let _ = writeln!(
                    o,
                    "{:<28} {:>10.3e} {:>10.3e} {:>10.3e} {:>12.3e} {:>12.3e}",
                    b.label,
                    b.default,
                    b.mpvo_screen,
                    b.own,
                    b.default - b.mpvo_screen,
                    b.mpvo_screen - b.own
                );
            }
            let _ = writeln!(o, "```");
        }
    }
    let _ = writeln!(
        o,
        "\nRan {} case(s), skipped {} already in the CSV; references: {} from the disk cache, {} ray-cast; \
         tables: {} built cold, {} reused; visibility orders reused {} times; speed-of-light frames reused {} times.",
        reuse.ran,
        reuse.skipped_done,
        reuse.references_cached,
        reuse.references_computed,
        reuse.tables_built,
        reuse.tables_reused,
        reuse.orders_reused,
        reuse.sol_reused
    );
    if !reuse.warnings.is_empty() {
        let _ = writeln!(o, "\nWarnings ({}):", reuse.warnings.len());
        for w in &reuse.warnings {
            let _ = writeln!(o, "- {w}");
        }
    }
    let failed: Vec<&SweepRow> = rows.iter().filter(|r| r.status != "ok").collect();
    if !failed.is_empty() {
        let _ = writeln!(o, "\nFailed cases ({}):", failed.len());
        for r in failed {
            let _ = writeln!(
                o,
                "- {} {} {} {}: {}",
                r.scene,
                r.config(),
                r.camera,
                r.size,
                r.error
            );
        }
    }
    o
}

/// One line of the error budget.
#[derive(Clone, Debug, PartialEq)]
pub struct Budget {
    /// Method label.
    pub label: String,
    /// RMSE with centroid sort and screen interpolation (the defaults).
    pub default: f64,
    /// RMSE with MPVO and screen interpolation.
    pub mpvo_screen: f64,
    /// RMSE with MPVO and perspective-correct interpolation: the method's own error.
    pub own: f64,
}

/// The error budget of the rows of one view: for each label with the three cases
/// (centroid+screen, mpvo+screen, mpvo+perspective; f32 framebuffer).
pub fn error_budget(rows: &[&SweepRow]) -> Vec<Budget> {
    crate::sweep::distinct(rows.iter().map(|r| r.label.as_str()))
        .into_iter()
        .filter_map(|l| {
            let get = |sort: &str, interp: &str| {
                rows.iter()
                    .find(|r| {
                        r.label == l
                            && r.sort == sort
                            && r.interp == interp
                            && r.framebuffer == "f32"
                    })
                    .map(|r| r.rmse)
            };
            Some(Budget {
                label: l.to_string(),
                default: get("centroid", "screen")?,
                mpvo_screen: get("mpvo", "screen")?,
                own: get("mpvo", "perspective")?,
            })
        })
        .collect()
}

/// Options of `ptbench merge`.
#[derive(Args, Clone, Debug)]
pub struct MergeArgs {
    /// Shard CSVs of one sweep.
    #[arg(required = true, value_name = "CSV")]
    pub inputs: Vec<PathBuf>,
    /// The merged CSV.
    #[arg(long, value_name = "CSV")]
    pub out: PathBuf,
}

/// Joins rows of several CSVs into what one run gives: one row per key (an `ok` row wins
/// over a failed one, a later one over an earlier), in case order.
pub fn merge_rows(sets: Vec<Vec<SweepRow>>) -> anyhow::Result<Vec<SweepRow>> {
    let mut by_key: HashMap<String, SweepRow> = HashMap::new();
    let mut sweep: Option<String> = None;
    for r in sets.into_iter().flatten() {
        match &sweep {
            None => sweep = Some(r.sweep.clone()),
            Some(s) => anyhow::ensure!(
                *s == r.sweep,
                "the CSVs come from different sweeps ('{s}' and '{}'); merge the shards of one sweep",
                r.sweep
            ),
        }
        let keep_old = by_key
            .get(&r.key)
            .is_some_and(|old| old.status == "ok" && r.status != "ok");
        if !keep_old {
            by_key.insert(r.key.clone(), r);
        }
    }
    let mut rows: Vec<SweepRow> = by_key.into_values().collect();
    rows.sort_by(|a, b| a.case_index.cmp(&b.case_index).then(a.key.cmp(&b.key)));
    Ok(rows)
}

/// Writes `rows` to `path` as one file (provenance header, the columns, the rows), through
/// a temporary file and a rename.
pub fn write_rows(
    path: &Path,
    rows: &[SweepRow],
    prov: &Provenance,
    options: &str,
) -> anyhow::Result<()> {
    let mut bytes = Vec::new();
    prov.write_header(&mut bytes, options)?;
    use std::io::Write;
    writeln!(bytes, "{}", csv_header().join(","))?;
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(&mut bytes);
    for r in rows {
        w.serialize(r)?;
    }
    drop(w);
    renderers::output::write_bytes(path, &bytes)?;
    Ok(())
}

/// A sweep CSV's shard `(K, N)` (`None`: the whole sweep) and its sweep's case count.
pub type ShardHeader = (Option<(usize, usize)>, usize);

/// The `shard=K/N` and `cases=C` of a sweep CSV's `# options:` line (`None` where it has
/// none: a CSV of an older ptbench, or of `merge`).
pub fn shard_header(path: &Path) -> Option<ShardHeader> {
    let text = std::fs::read_to_string(path).ok()?;
    let opts = text
        .lines()
        .take_while(|l| l.starts_with('#'))
        .find_map(|l| l.strip_prefix("# options: "))?;
    let field = |k: &str| {
        opts.split(' ')
            .find_map(|f| f.strip_prefix(k).and_then(|v| v.strip_prefix('=')))
    };
    let cases = field("cases")?.parse().ok()?;
    let shard = field("shard")?
        .split_once('/')
        .and_then(|(k, n)| Some((k.parse().ok()?, n.parse().ok()?)));
    Some((shard, cases))
}

/// The warning for a merge of shards that leaves some out: `headers` are the inputs'
/// [`shard_header`]s, `merged` the rows merged. Merging `x.shard-1-of-2.csv` alone gave
/// half the sweep without a word, a CSV that looked whole. `None` when nothing is missing.
pub fn merge_gaps(headers: &[Option<ShardHeader>], merged: usize) -> Option<String> {
    let shards: Vec<(usize, usize)> = headers.iter().flatten().filter_map(|h| h.0).collect();
    let n = shards.first()?.1;
    let missing: Vec<String> = (1..=n)
        .filter(|k| !shards.contains(&(*k, n)))
        .map(|k| format!("{k}/{n}"))
        .collect();
    let cases = headers.iter().flatten().map(|h| h.1).max().unwrap_or(0);
    (!missing.is_empty()).then(|| {
        format!(
            "warning: the merged CSV holds {merged} of the sweep's {cases} cases: shard(s) {} \
             missing; give every <name>.shard-K-of-{n}.csv (or run the missing shards)",
            missing.join(", ")
        )
    })
}

/// Refuses a merge that names one file twice or two files of the same shard: the merged
/// CSV looked whole but for a "missing shard" warning (`merge x.shard-1-of-2.csv
/// x.shard-1-of-2.csv`), while the shard given twice hid that another was never given.
/// `headers` are the inputs' [`shard_header`]s.
pub fn check_merge_inputs(
    inputs: &[PathBuf],
    headers: &[Option<ShardHeader>],
) -> anyhow::Result<()> {
    for (j, b) in inputs.iter().enumerate() {
        for (i, a) in inputs[..j].iter().enumerate() {
            anyhow::ensure!(
                !crate::outputs::same_file(a, b),
                "{} and {} are the same file, given twice; give each shard's CSV once",
                a.display(),
                b.display()
            );
            if let (Some((Some((ka, na)), _)), Some((Some((kb, nb)), _))) =
                (&headers[i], &headers[j])
            {
                anyhow::ensure!(
                    (ka, na) != (kb, nb),
                    "{} and {} are both shard {ka}/{na} (their `# options:` lines say \
                     shard={ka}/{na}); give each shard's CSV once, shards 1..={na} of {na}",
                    a.display(),
                    b.display()
                );
            }
        }
    }
    Ok(())
}

/// Runs `ptbench merge`.
pub fn run_merge(a: &MergeArgs) -> anyhow::Result<()> {
    let inputs: Vec<(&str, &Path)> = a.inputs.iter().map(|p| ("CSV", p.as_path())).collect();
    crate::outputs::check_distinct(&inputs, &[("--out", &a.out)])?;
    crate::outputs::check_data_extension("--out", &a.out, "csv", "CSV")?;
    crate::outputs::check_folder("--out", &a.out, false)?;
    let headers: Vec<_> = a.inputs.iter().map(|p| shard_header(p)).collect();
    check_merge_inputs(&a.inputs, &headers)?;
    let sets = a
        .inputs
        .iter()
        .map(|p| {
            read_rows_for(
                p,
                "give the CSVs that `ptbench sweep` writes (results/sweeps/<name>.csv, or \
                 <name>.shard-K-of-N.csv with --shard) of this ptbench",
            )
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let rows = merge_rows(sets)?;
    let sources: Vec<String> = a.inputs.iter().map(|p| p.display().to_string()).collect();
    write_rows(
        &a.out,
        &rows,
        &Provenance::capture(),
        &format!("merged from {}", sources.join(" ")),
    )?;
    crate::outln!(
        "merged {} rows from {} file(s) into {}",
        rows.len(),
        a.inputs.len(),
        a.out.display()
    );
    if let Some(w) = merge_gaps(&headers, rows.len()) {
        crate::errln!("{w}");
    }
    Ok(())
}
