//! `ptbench segments`: the segment-level sweep. Stratified samples of `(Sf, Sb, l)`; every
//! method × fit × precision asked is built once, evaluated on its f32 path (what a renderer
//! computes) and compared with `exact` at the same (f32-rounded) inputs; errors overall and
//! per optical-depth bin, throughput on one core and on all cores, build time and memory.
//! Results are long-format rows ([`Row`]), one measurement each; plots are drawn afterwards
//! from the CSV ([`crate::plot`]).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use fits::{Fit, Precision, method_desc};
use fits::{
    METHODS, Method, MethodDesc, Rgba, Segment, SegmentMethod, TableSpec, TransferFunction,
};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

use crate::options::{TableArgs, TfArgs, label, parse_enum};
use crate::provenance::Provenance;

/// Edges of the optical-depth bins `τ = l·ρ̄` (the last bin is open).
pub const TAU_EDGES: [f64; 9] = [0.0, 1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1e3, f64::INFINITY];

/// Options of `ptbench segments`.
#[derive(Args, Clone, Debug)]
pub struct SegmentsArgs {
    #[command(flatten)]
    /// Transfer function.
    pub tf: TfArgs,
    /// Methods to measure, comma-separated (default: every segment method).
    #[arg(long, value_delimiter = ',')]
    pub methods: Vec<String>,
    /// Fits for the poly* methods, comma-separated.
    #[arg(long = "fit", value_delimiter = ',', default_value = "slice", value_parser = parse_enum::<Fit>)]
    pub fits: Vec<Fit>,
    /// Precisions for the table methods, comma-separated.
    #[arg(long = "precision", value_delimiter = ',', default_value = "f32", value_parser = parse_enum::<Precision>)]
    pub precisions: Vec<Precision>,
    #[command(flatten)]
    /// Table options.
    pub table: TableArgs,
    /// Number of stratified samples.
    #[arg(long, allow_hyphen_values = true, default_value_t = 100_000, value_parser = crate::options::parse_count::<usize>)]
    pub samples: usize,
    /// Seed of the sampler (results are deterministic for a seed).
    #[arg(long, allow_hyphen_values = true, default_value_t = 1)]
    pub seed: u64,
    /// Least time spent per throughput measurement, seconds (the best pass made in it counts).
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.3)]
    pub timing_seconds: f64,
    /// Folder for `segments.csv` and the plots (a subfolder per TF is made).
    #[arg(long, default_value = "results/segments")]
    pub out_dir: PathBuf,
    /// Skip drawing the PNG plots.
    #[arg(long)]
    pub no_plots: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// One measurement.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct Row {
    /// Transfer function name.
    pub tf: String,
    /// Method name (registry).
    pub method: String,
    /// Configuration label (`poly2-slice-f32`).
    pub label: String,
    /// Fit (`-` where unused).
    pub fit: String,
    /// Precision (`-` where unused).
    pub precision: String,
    /// Build (`-` where unused).
    pub build: String,
    /// Thickness range of the tables and of the samples.
    pub l_max: f64,
    /// Texels per scalar axis (0 where unused).
    pub table_size: usize,
    /// Thickness axis of a 3D table (`linear`, `log`; `-` where unused). Absent from CSVs
    /// written before it existed, read as `-`.
    #[serde(default = "dash")]
    pub l_axis: String,
    /// Samples measured.
    pub samples: usize,
    /// `rmse`, `mean_abs`, `p99_abs`, `max_abs`, `nonfinite`, `reference_unconverged`
    /// (samples whose `exact` reference missed its tolerance), `throughput_1core`,
    /// `throughput_all`, `build_time` (cold: the slice cache bypassed), `build_time_warm`
    /// (the same build with its slices cached), `build_cache_hits` (slice-cache hits during
    /// the cold build: 0), `memory`, and for builds other than `direct`
    /// `build_error_rms_vs_direct`, `build_error_max_vs_direct` (of the table entries).
    pub metric: String,
    /// `rgba` (all four channels pooled), `rgb`, `a`, or `-`.
    pub channel: String,
    /// `all` or the optical-depth bin `[lo,hi)`.
    pub tau_bin: String,
    /// Samples in this bin (equal to `samples` for `all`).
    pub bin_count: usize,
    /// The value.
    pub value: f64,
    /// Unit of the value.
    pub unit: String,
}

/// `-`: the value of an unused option.
fn dash() -> String {
    "-".into()
}

/// The samples and their reference values.
pub struct Samples {
    /// Segments as the render path has them (f32).
    pub segs: Vec<Segment>,
    /// `exact` at the f32 inputs widened to f64.
    pub reference: Vec<Rgba>,
    /// Optical depth `l·ρ̄(Sf, Sb)` of each sample.
    pub tau: Vec<f64>,
    /// Samples whose reference did not meet `exact`'s tolerance (reported by every sweep).
    pub unconverged: usize,
}

/// Latin-hypercube stratified samples over the TF domain × the TF domain × `[0, l_max]`.
pub fn stratified_samples(tf: &TransferFunction, n: usize, l_max: f64, seed: u64) -> Vec<Segment> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let (lo, hi) = tf.domain();
    let mut axis = |lo: f64, hi: f64| -> Vec<f32> {
        let mut v: Vec<f32> = (0..n)
            .map(|i| (lo + (hi - lo) * ((i as f64 + rng.random::<f64>()) / n as f64)) as f32)
            .collect();
        // Fisher–Yates shuffle decorrelates the axes.
        for i in (1..n).rev() {
            let j = rng.random_range(0..=i);
            v.swap(i, j);
        }
        v
    };
    let sf = axis(lo, hi);
    let sb = axis(lo, hi);
    let l = axis(0.0, l_max);
    (0..n)
        .map(|i| Segment {
            sf: sf[i],
            sb: sb[i],
            l: l[i],
        })
        .collect()
}

impl Samples {
    /// Draws samples and computes the reference in parallel.
    pub fn new(tf: &TransferFunction, n: usize, l_max: f64, seed: u64) -> Self {
        let segs = stratified_samples(tf, n, l_max, seed);
        let checked: Vec<(Rgba, bool)> = segs
            .par_iter()
            .map(|s| {
                let (v, c) =
                    fits::exact::integrate_checked(tf, s.sf as f64, s.sb as f64, s.l as f64);
                (v, c.converged())
            })
            .collect();
        let unconverged = checked.iter().filter(|c| !c.1).count();
        let reference: Vec<Rgba> = checked.into_iter().map(|c| c.0).collect();
        let tau = segs
            .iter()
            .map(|s| s.l as f64 * tf.mean_extinction(s.sf as f64, s.sb as f64))
            .collect();
        Samples {
            segs,
            reference,
            tau,
            unconverged,
        }
    }
}

/// One configuration to measure.
#[derive(Clone, Debug)]
pub struct Case {
    /// Registry entry.
    pub desc: &'static MethodDesc,
    /// Table options.
    pub spec: TableSpec,
}

impl Case {
    /// `poly2-slice-f32` etc.
    pub fn label(&self) -> String {
        label(self.desc, &self.spec)
    }
}

/// Expands methods × fits × precisions, skipping combinations a method does not use.
pub fn expand_cases(
    methods: &[String],
    fits: &[Fit],
    precisions: &[Precision],
    table: &TableArgs,
) -> anyhow::Result<Vec<Case>> {
    let descs: Vec<&'static MethodDesc> = if methods.is_empty() {
        METHODS.iter().filter(|d| d.is_segment_method()).collect()
    } else {
        methods
            .iter()
            .map(|m| method_desc(m))
            .collect::<Result<_, _>>()?
    };
    let mut cases = Vec::new();
    for desc in descs {
        anyhow::ensure!(
            desc.is_segment_method(),
            "{}",
            fits::MethodError::NotSegmentMethod(desc.name)
        );
        let fs: &[Fit] = if desc.uses_fit() { fits } else { &fits[..1] };
        let ps: &[Precision] = if desc.uses_tables() {
            precisions
        } else {
            &precisions[..1]
        };
        for &f in fs {
            for &p in ps {
                cases.push(Case {
                    desc,
                    spec: table.spec(f, p)?,
                });
            }
        }
    }
    Ok(cases)
}

fn bin_name(i: usize) -> String {
    format!("[{},{})", TAU_EDGES[i], TAU_EDGES[i + 1])
}

/// Measures throughput (segments per second) of `m` on `segs`, on one core and then on all
/// cores (every thread making full passes): the best of the passes (calls) made in at
/// least `min_time` each, as `integrate --timing` takes, so that a pass slowed by another
/// process does not count. (It was the mean over `min_time`: on a machine loaded by a
/// build, `advise` then ranked `stein` at 48 M segments/s below `poly3` at 70 M/s, where
/// it runs at about 190 M/s against 70.)
fn throughput(m: &Method, segs: &[Segment], min_time: Duration) -> (f64, f64) {
    /// The shortest of the calls of `f` made in at least `min_time` (one at least).
    fn best(min_time: Duration, f: impl FnMut()) -> f64 {
        crate::integrate::best_call(min_time.as_secs_f64(), 1, usize::MAX, f).0
    }
    let mut out = vec![[0f32; 4]; segs.len()];
    let one = segs.len() as f64
        / best(min_time, || {
            m.integrate_batch(std::hint::black_box(segs), &mut out)
        });
    // Every thread makes `reps` full passes over the samples into its own output, in one
    // parallel call of about 20 ms: the access pattern of each thread is the one-core one
    // (so a table's cache behaviour is the same), and waking and joining the threads once
    // per call is amortised (per pass, it had made "all cores" slower than one core for
    // the fast table methods).
    let threads = rayon::current_num_threads();
    let pass = segs.len() as f64 / one.max(1.0);
    let reps = ((0.02 / pass.max(1e-9)).ceil() as usize).clamp(1, 10_000);
    let mut outs = vec![vec![[0f32; 4]; segs.len()]; threads];
    let call = best(min_time, || {
        outs.par_iter_mut().for_each(|o| {
            for _ in 0..reps {
                m.integrate_batch(std::hint::black_box(segs), o);
            }
        })
    });
    (one, (segs.len() * reps * threads) as f64 / call)
}

/// Absolute error of channel `ch` of an f32 result against the reference; a non-finite
/// output counts as an error of 1 (the range).
pub fn channel_error(out: &[f32; 4], reference: &Rgba, ch: usize) -> f64 {
    let e = (out[ch] as f64 - reference.to_array()[ch]).abs();
    if e.is_finite() { e } else { 1.0 }
}

/// Measures one case: builds it, evaluates the samples, returns its rows.
pub fn measure(
    tf: &TransferFunction,
    case: &Case,
    s: &Samples,
    min_time: Duration,
) -> anyhow::Result<Vec<Row>> {
    // The build is timed cold (the slice cache bypassed, as a TF change would cost it),
    // then again warm (the slices it just stored reused), so that cases sharing slices do
    // not hide the cost in whichever ran first.
    let (built, cold_counts) = fits::tables::cold(|| {
        let t0 = Instant::now();
        Method::build(case.desc.name, tf, &case.spec).map(|m| (m, t0.elapsed().as_secs_f64()))
    });
    let (m, build_time) = built.with_context(|| format!("building {}", case.label()))?;
    let t1 = Instant::now();
    drop(Method::build(case.desc.name, tf, &case.spec)?);
    let build_time_warm = t1.elapsed().as_secs_f64();
    let mut out = vec![[0f32; 4]; s.segs.len()];
    m.integrate_batch(&s.segs, &mut out);
    let desc = case.desc;
    let dash = |b: bool, v: &str| if b { v.to_string() } else { "-".to_string() };
    let base = Row {
        tf: tf.name.clone(),
        method: desc.name.to_string(),
        label: case.label(),
        fit: dash(desc.uses_fit(), case.spec.fit.name()),
        precision: dash(desc.uses_tables(), case.spec.precision.name()),
        build: dash(desc.uses_build(), case.spec.build.name()),
        l_max: case.spec.l_max,
        // Texels per scalar axis of the method's table: `stein`'s 1D table of the TF
        // counts (`--stein-texels`), so its rows say what was measured and `advise` can
        // paste it; 0 for the methods without a table.
        table_size: if desc.uses_tables() {
            case.spec.n_scalar
        } else if matches!(desc.kind, fits::MethodKind::Stein) {
            case.spec.stein_texels
        } else {
            0
        },
        l_axis: dash(
            matches!(desc.kind, fits::MethodKind::Preint3d),
            case.spec.l_axis.name(),
        ),
        samples: s.segs.len(),
        metric: String::new(),
        channel: "-".into(),
        tau_bin: "all".into(),
        bin_count: s.segs.len(),
        value: 0.0,
        unit: String::new(),
    };
    let row =
        |metric: &str, channel: &str, bin: String, count: usize, value: f64, unit: &str| Row {
            metric: metric.into(),
            channel: channel.into(),
            tau_bin: bin,
            bin_count: count,
            value,
            unit: unit.into(),
            ..base.clone()
        };
    let mut rows = Vec::new();
    let nonfinite = out
        .iter()
        .filter(|o| o.iter().any(|x| !x.is_finite()))
        .count();
    rows.push(row(
        "reference_unconverged",
        "-",
        "all".into(),
        s.segs.len(),
        s.unconverged as f64,
        "segments",
    ));
    rows.push(row(
        "nonfinite",
        "rgba",
        "all".into(),
        s.segs.len(),
        nonfinite as f64,
        "segments",
    ));
    let err = |i: usize, ch: usize| channel_error(&out[i], &s.reference[i], ch);
    let channels: [(&str, &[usize]); 3] =
        [("rgba", &[0, 1, 2, 3]), ("rgb", &[0, 1, 2]), ("a", &[3])];
    for b in 0..=TAU_EDGES.len() - 1 {
        // b == TAU_EDGES.len() - 1 stands for "all".
        let all = b == TAU_EDGES.len() - 1;
        let idx: Vec<usize> = (0..s.segs.len())
            .filter(|&i| all || (s.tau[i] >= TAU_EDGES[b] && s.tau[i] < TAU_EDGES[b + 1]))
            .collect();
        if idx.is_empty() {
            continue;
        }
        let bin = if all { "all".to_string() } else { bin_name(b) };
        for (cname, chs) in channels {
            if !all && cname == "rgb" {
                continue;
            }
            let mut e: Vec<f64> = idx
                .iter()
                .flat_map(|&i| chs.iter().map(move |&c| (i, c)))
                .map(|(i, c)| err(i, c))
                .collect();
            let [rmse, mean, p99, max] = renderers::image::error_stats(&mut e);
            for (name, v) in [
                ("rmse", rmse),
                ("mean_abs", mean),
                ("p99_abs", p99),
                ("max_abs", max),
            ] {
                rows.push(row(name, cname, bin.clone(), idx.len(), v, "abs"));
            }
        }
    }
    let (one, all) = throughput(&m, &s.segs, min_time);
    rows.push(row(
        "throughput_1core",
        "-",
        "all".into(),
        s.segs.len(),
        one,
        "segments/s",
    ));
    rows.push(row(
        "throughput_all",
        "-",
        "all".into(),
        s.segs.len(),
        all,
        "segments/s",
    ));
    rows.push(row(
        "build_time",
        "-",
        "all".into(),
        s.segs.len(),
        build_time,
        "s",
    ));
    rows.push(row(
        "build_time_warm",
        "-",
        "all".into(),
        s.segs.len(),
        build_time_warm,
        "s",
    ));
    rows.push(row(
        "build_cache_hits",
        "-",
        "all".into(),
        s.segs.len(),
        cold_counts.hits as f64,
        "lookups",
    ));
    rows.push(row(
        "memory",
        "-",
        "all".into(),
        s.segs.len(),
        m.memory_bytes() as f64,
        "bytes",
    ));
    // Builds other than `direct`: the error of the built slices against `direct` on the same
    // grid and thicknesses (the direct slices come from the in-memory cache when present).
    if desc.uses_build() && case.spec.build != fits::Build::Direct {
        let ls: Option<Vec<f64>> = match &m {
            Method::Poly(p) => Some(p.build_report().slice_ls.clone()),
            Method::Preint3d(p) => Some(p.thicknesses().to_vec()),
            _ => None,
        };
        if let Some(ls) = ls.filter(|l| !l.is_empty()) {
            let spec = &case.spec;
            let (slices, _) =
                fits::tables::build_slices(tf, spec.n_scalar, &ls, spec.build, spec.blend_steps)?;
            let e = fits::tables::compare_to_direct(tf, &slices)?;
            let rms = e.rms_rgba();
            let max = e.max.iter().copied().fold(0.0, f64::max);
            rows.push(row(
                "build_error_rms_vs_direct",
                "rgba",
                "all".into(),
                e.entries,
                rms,
                "abs",
            ));
            rows.push(row(
                "build_error_max_vs_direct",
                "rgba",
                "all".into(),
                e.entries,
                max,
                "abs",
            ));
        }
    }
    Ok(rows)
}

/// The sweep's outcome: its rows and the cases that failed (one bad case does not stop it).
pub struct SweepReport {
    /// Every measurement.
    pub rows: Vec<Row>,
    /// `(label, error)` of every case that could not be measured.
    pub failures: Vec<(String, anyhow::Error)>,
}

/// Measures every case on one set of samples, with a progress bar unless `quiet`.
pub fn sweep(
    tf: &TransferFunction,
    cases: &[Case],
    s: &Samples,
    min_time: Duration,
    quiet: bool,
) -> SweepReport {
    let pb = crate::progress::bar(cases.len() as u64, &format!("segments {}", tf.name), quiet);
    let mut rows = Vec::new();
    let mut failures = Vec::new();
    for c in cases {
        pb.set_message(c.label());
        match measure(tf, c, s, min_time) {
            Ok(r) => rows.extend(r),
            Err(e) => failures.push((c.label(), e)),
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    SweepReport { rows, failures }
}

/// Writes rows (any serialisable record) as CSV with the provenance header.
pub fn write_csv<T: serde::Serialize>(
    path: &Path,
    rows: &[T],
    prov: &Provenance,
    options: &str,
) -> anyhow::Result<()> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d)
            .with_context(|| format!("{}: cannot create folder", d.display()))?;
    }
    let mut f = std::fs::File::create(path)
        .with_context(|| format!("{}: cannot create", path.display()))?;
    prov.write_header(&mut f, options)?;
    let mut w = csv::Writer::from_writer(f);
    for r in rows {
        w.serialize(r)?;
    }
    w.flush()?;
    Ok(())
}

/// Reads rows written by [`write_csv`].
pub fn read_csv(path: &Path) -> anyhow::Result<Vec<Row>> {
    read_records(path)
}

/// Reads the records of a CSV with a `#` provenance header, naming the file and record of
/// any that does not parse.
pub fn read_records<T: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<Vec<T>> {
    read_records_with(path, None)
}

/// [`read_records`], refusing a file whose columns are not `columns` when given, with the
/// message's last clause `fix` (what to do, which depends on why the file is read).
pub fn read_records_with<T: serde::de::DeserializeOwned>(
    path: &Path,
    columns: Option<(&[String], &str)>,
) -> anyhow::Result<Vec<T>> {
    let mut r = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_path(path)
        .with_context(|| format!("{}: cannot open", path.display()))?;
    if let Some((want, fix)) = columns {
        let got = r
            .headers()
            .with_context(|| format!("{}: no header", path.display()))?;
        anyhow::ensure!(
            !(got.is_empty() || got.len() == 1 && got[0].is_empty()),
            "{}: no column header and no rows (the file is empty, or holds only `#` lines: \
             its writer was interrupted before it wrote a row?); {fix}",
            path.display()
        );
        if !got.iter().eq(want.iter().map(String::as_str)) {
            let short = |v: Vec<&str>| {
                let s = v.join(",");
                match s.char_indices().nth(60) {
                    Some((i, _)) => format!("{}…", &s[..i]),
                    None => s,
                }
            };
            anyhow::bail!(
                "{}: its columns are not those this ptbench writes (it has `{}`, this \
                 ptbench `{}`: written by another version, or another kind of file?); {fix}",
                path.display(),
                short(got.iter().collect()),
                short(want.iter().map(String::as_str).collect())
            );
        }
    }
    r.deserialize()
        .enumerate()
        .map(|(i, x)| {
            x.with_context(|| {
                let cut = if ends_cut_short(path) {
                    "; the file ends in a row cut short (no final newline: the command that \
                     wrote it was interrupted); run that command again (a sweep drops the row \
                     and runs its case again), or delete the last line"
                } else {
                    ""
                };
                format!("{}: record {}{cut}", path.display(), i + 1)
            })
        })
        .collect()
}

/// Whether the file at `path` is not empty and does not end in a newline: its last line was
/// cut short while it was written (a sweep appends and flushes row by row).
pub fn ends_cut_short(path: &Path) -> bool {
    use std::io::{Read, Seek, SeekFrom};
    let Ok(mut f) = std::fs::File::open(path) else {
        return false;
    };
    let mut last = [0u8; 1];
    f.seek(SeekFrom::End(-1)).is_ok() && f.read_exact(&mut last).is_ok() && last[0] != b'\n'
}

/// The one-line summary table printed after a sweep.
pub fn summary(rows: &[Row]) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "{:<26} {:>10} {:>10} {:>10} {:>10} {:>9} {:>9} {:>9} {:>10}",
        "label", "rmse", "p99", "max", "a_max", "M/s 1c", "M/s all", "build s", "MiB"
    );
    let mut labels: Vec<&str> = rows.iter().map(|r| r.label.as_str()).collect();
    labels.dedup();
    for l in labels {
        let get = |m: &str, ch: &str| {
            rows.iter()
                .find(|r| r.label == l && r.metric == m && r.channel == ch && r.tau_bin == "all")
                .map_or(f64::NAN, |r| r.value)
        };
        let _ = writeln!(
            o,
            "{:<26} {:>10.3e} {:>10.3e} {:>10.3e} {:>10.3e} {:>9.2} {:>9.2} {:>9.3} {:>10.2}",
            l,
            get("rmse", "rgba"),
            get("p99_abs", "rgba"),
            get("max_abs", "rgba"),
            get("max_abs", "a"),
            get("throughput_1core", "-") / 1e6,
            get("throughput_all", "-") / 1e6,
            get("build_time", "-"),
            get("memory", "-") / (1 << 20) as f64
        );
    }
    o
}

/// Runs `ptbench segments` for one TF; returns the CSV path.
pub fn run(a: &SegmentsArgs) -> anyhow::Result<PathBuf> {
    // Before the exact reference (minutes at large --samples), not at the CSV.
    crate::outputs::check_dir("--out-dir", &a.out_dir)?;
    let tf = a.tf.load()?;
    Ok(run_for_tf(a, &tf)?.0)
}

/// The sweep of `a` on `tf` (used by `segments` and by `run`): the CSV written and its rows.
pub fn run_for_tf(a: &SegmentsArgs, tf: &TransferFunction) -> anyhow::Result<(PathBuf, Vec<Row>)> {
    anyhow::ensure!(
        (16..=100_000_000).contains(&a.samples),
        "--samples {} is out of range; use 16..=100000000",
        a.samples
    );
    anyhow::ensure!(
        a.timing_seconds.is_finite() && a.timing_seconds > 0.0 && a.timing_seconds <= 600.0,
        "--timing-seconds {} must be in (0, 600]",
        crate::options::num(a.timing_seconds)
    );
    crate::options::check_no_repeats("--methods", &a.methods, |m| m.clone())?;
    crate::options::check_no_repeats("--fit", &a.fits, |f| f.name().to_string())?;
    crate::options::check_no_repeats("--precision", &a.precisions, |p| p.name().to_string())?;
    let cases = expand_cases(&a.methods, &a.fits, &a.precisions, &a.table)?;
    // The tables' l_max range, before the exact reference and the other methods' cases
    // (`--l-max 1e300` failed the table cases only after measuring the rest).
    // (`uses_build`: the poly* and preint3d tables, the ones built to l_max.)
    for c in &cases {
        if c.desc.uses_build() {
            fits::tables::outside::check_l_max(c.spec.l_max)
                .map_err(|e| anyhow::anyhow!("--l-max: {e} (method {})", c.desc.name))?;
        }
    }
    let prov = Provenance::capture();
    let t0 = Instant::now();
    let s = Samples::new(tf, a.samples, a.table.l_max_or_default(), a.seed);
    crate::errln!(
        "{}: {} stratified samples, exact reference in {:.2} s{}",
        tf.name,
        a.samples,
        t0.elapsed().as_secs_f64(),
        if s.unconverged > 0 {
            format!(
                "; WARNING: {} reference values did not meet exact's tolerance (rows `reference_unconverged`)",
                s.unconverged
            )
        } else {
            "; every reference value converged".to_string()
        }
    );
    let rep = sweep(
        tf,
        &cases,
        &s,
        Duration::from_secs_f64(a.timing_seconds),
        a.quiet,
    );
    let dir = a.out_dir.join(sanitize(&tf.name));
    let csv_path = dir.join("segments.csv");
    let options = format!(
        "tf={} samples={} seed={} l_max={} table_size={} l_slices={} l_axis={} build={} blend_steps={} normalize={} stein_texels={} stein_filter={} fits={:?} precisions={:?} methods={:?}",
        tf.name,
        a.samples,
        a.seed,
        a.table.l_max_or_default(),
        a.table.table_size,
        a.table.l_slices,
        a.table.l_axis,
        a.table.build,
        a.table.blend_steps,
        !a.table.no_normalize,
        a.table.stein_texels,
        a.table.stein_filter,
        a.fits.iter().map(|f| f.name()).collect::<Vec<_>>(),
        a.precisions.iter().map(|p| p.name()).collect::<Vec<_>>(),
        a.methods
    );
    write_csv(&csv_path, &rep.rows, &prov, &options)?;
    crate::out!("{}", summary(&rep.rows));
    crate::outln!("wrote {}", csv_path.display());
    if !a.no_plots {
        let rows = read_csv(&csv_path)?;
        for p in crate::plot::segment_plots(&rows, &dir)? {
            let what = if p.ends_with("pareto.png") {
                "Segment RMSE (premultiplied RGBA against exact, stratified samples) vs ns per \
                 segment on one core (the f32 batch path), one line per method through its \
                 configurations; the Pareto front drawn and its points labelled."
            } else {
                "Segment RMSE per optical-depth bin tau = l * mean extinction, one line per \
                 configuration."
            };
            crate::figures::write_caption(&p, what, &csv_path)?;
            crate::outln!("wrote {}", p.display());
        }
    }
    for (l, e) in &rep.failures {
        crate::errln!("FAILED {l}: {e:#}");
    }
    anyhow::ensure!(
        rep.failures.is_empty(),
        "{} case(s) failed (see above); the rows of the others were written",
        rep.failures.len()
    );
    Ok((csv_path, rep.rows))
}

/// The distinct items, each once, in the order of their first occurrence.
pub fn distinct<T: PartialEq>(items: impl IntoIterator<Item = T>) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for x in items {
        if !out.contains(&x) {
            out.push(x);
        }
    }
    out
}

/// A TF name as a file-name component.
pub fn sanitize(s: &str) -> String {
    if s.is_empty() {
        // Never the parent folder itself.
        return "unnamed".into();
    }
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}
