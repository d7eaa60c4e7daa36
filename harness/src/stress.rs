//! `ptbench stress`: every segment method at every precision on segments drawn from the
//! hard corners of the input space (issue 9), counting what must never happen (NaN, ±∞,
//! `α ∉ [0, 1]`, colour above `α`) and measuring the error against `analytic` (every
//! segment) and `exact` (a subsample), with the worst inputs written as CSV files that
//! `ptbench integrate` replays and a summary table in `results/STRESS.md`.
//!
//! **The draw.** Segments are drawn per TF (the built-ins and four made for this:
//! triple knots, extinction up to 1e300, a spike narrower than a table cell, extinction
//! near the subnormals), each from a category: lengths log-uniform over 1e-300…1e3 or
//! subnormal; `Sb = Sf` exactly or within 1e-15…1e-6 of it (relative to the domain);
//! scalars at a knot, a hair beside one, far outside the knots, or uniform. The table
//! methods run on the f32-rounded inputs through `integrate_batch` (the render path), and
//! are compared with `analytic` and `exact` at those same inputs; `analytic` and `exact`
//! also run on the f64 inputs themselves (the whole f64 range), which is where lengths
//! below f32's range and optical depths to 1e300 reach them.
//!
//! **Determinism.** Chunk `c` of TF `t` is drawn from a generator seeded by `(seed, t, c)`,
//! so a run is the same for every thread count.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Mutex;

use anyhow::Context;
use clap::Args;
use fits::tf::{TfSource, TransferFunction};
use fits::{METHODS, Method, Precision, Rgba, Segment, SegmentMethod};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rayon::prelude::*;

use crate::options::TableArgs;

/// Options of `ptbench stress`.
#[derive(Args, Clone, Debug)]
pub struct StressArgs {
    /// Segments in all (shared equally by the TFs).
    #[arg(
        long,
        allow_hyphen_values = true,
        default_value_t = 100_000_000,
        value_name = "N",
        value_parser = crate::options::parse_count::<u64>
    )]
    pub segments: u64,
    /// Methods (default: every segment method but `exact`, which is the subsample's
    /// reference).
    #[arg(long, value_delimiter = ',')]
    pub methods: Vec<String>,
    /// Precisions of the table methods.
    #[arg(long, value_delimiter = ',', default_value = "f32,f16,u16,u12,u8",
          value_parser = crate::options::parse_enum::<Precision>)]
    pub precision: Vec<Precision>,
    /// One segment in K is also integrated by `exact` (1: every segment).
    #[arg(
        long,
        allow_hyphen_values = true,
        default_value_t = 1000,
        value_name = "K",
        value_parser = crate::options::parse_count::<u64>
    )]
    pub exact_every: u64,
    /// Seed of the draw.
    #[arg(long, allow_hyphen_values = true, default_value_t = 9)]
    pub seed: u64,
    /// Worst inputs kept per method and precision.
    #[arg(
        long,
        allow_hyphen_values = true,
        default_value_t = 5,
        value_name = "K"
    )]
    pub worst: usize,
    #[command(flatten)]
    /// Table options.
    pub table: TableArgs,
    /// Folder for the worst-input CSV files and the TFs as JSON.
    #[arg(long, default_value = "results/stress")]
    pub out: PathBuf,
    /// The summary table (Markdown).
    #[arg(long, default_value = "results/STRESS.md")]
    pub summary: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    /// Memory budget (for the tables of one TF at a time).
    pub memory: crate::memory::MemoryArgs,
}

/// Inputs kept per kind of failure and configuration.
const FAILURES_KEPT: usize = 3;

/// Segments per chunk of the draw (one rayon task).
const CHUNK: usize = 1 << 14;

/// Histogram bins per decade of error, and the decades covered (1e-30 … 10).
const BINS_PER_DECADE: usize = 20;
const DECADES: (i32, i32) = (-30, 1);
const NBINS: usize = ((DECADES.1 - DECADES.0) as usize) * BINS_PER_DECADE + 2;

/// An error distribution: max with its input, and a log histogram for percentiles.
#[derive(Clone, Debug)]
struct ErrStats {
    n: u64,
    max: f64,
    at: [f64; 3],
    hist: Vec<u64>,
    /// The worst inputs (error, input), largest first.
    worst: Vec<(f64, [f64; 3])>,
}

impl ErrStats {
    fn new() -> Self {
        ErrStats {
            n: 0,
            max: 0.0,
            at: [0.0; 3],
            hist: vec![0; NBINS],
            worst: Vec::new(),
        }
    }

    fn bin(e: f64) -> usize {
        if e <= 0.0 {
            return 0;
        }
        let x = (e.log10() - DECADES.0 as f64) * BINS_PER_DECADE as f64;
        (x.floor().max(0.0) as usize + 1).min(NBINS - 1)
    }

    fn add(&mut self, e: f64, input: [f64; 3], keep: usize) {
        self.n += 1;
        self.hist[Self::bin(e)] += 1;
        if e > self.max || self.n == 1 {
            self.max = e;
            self.at = input;
        }
        if keep > 0 && (self.worst.len() < keep || e > self.worst[self.worst.len() - 1].0) {
            let i = self.worst.partition_point(|w| w.0 >= e);
            self.worst.insert(i, (e, input));
            self.worst.truncate(keep);
        }
    }

    fn merge(&mut self, o: &ErrStats, keep: usize) {
        if o.n == 0 {
            return;
        }
        if o.max > self.max || self.n == 0 {
            self.max = o.max;
            self.at = o.at;
        }
        self.n += o.n;
        for (a, b) in self.hist.iter_mut().zip(&o.hist) {
            *a += b;
        }
        for w in &o.worst {
            if self.worst.len() < keep || w.0 > self.worst[self.worst.len() - 1].0 {
                let i = self.worst.partition_point(|x| x.0 >= w.0);
                self.worst.insert(i, *w);
                self.worst.truncate(keep);
            }
        }
    }

    /// Upper edge of the bin holding quantile `q` (so within 12 % above the true value).
    fn quantile(&self, q: f64) -> f64 {
        if self.n == 0 {
            return f64::NAN;
        }
        let want = (q * self.n as f64).ceil() as u64;
        let mut acc = 0;
        for (i, &c) in self.hist.iter().enumerate() {
            acc += c;
            if acc >= want {
                if i == 0 {
                    return 0.0;
                }
                let edge = DECADES.0 as f64 + i as f64 / BINS_PER_DECADE as f64;
                return 10f64.powf(edge).min(self.max);
            }
        }
        self.max
    }
}

/// What one configuration (method × precision, or an f64 path) did.
#[derive(Clone, Debug)]
struct Tally {
    n: u64,
    nan: u64,
    inf: u64,
    alpha_out: u64,
    color_above: u64,
    /// Largest `C − α` seen (0 when none above).
    max_excess: f64,
    /// The first few inputs of each kind of failure (NaN, ∞, α or colour out of range).
    failures: Vec<(&'static str, [f64; 3])>,
    vs_analytic: ErrStats,
    vs_exact: ErrStats,
    /// `exact` only: sub-integrals that missed the tolerance, and on how many segments.
    unconverged: u64,
}

impl Tally {
    fn new() -> Self {
        Tally {
            n: 0,
            nan: 0,
            inf: 0,
            alpha_out: 0,
            color_above: 0,
            max_excess: 0.0,
            failures: Vec::new(),
            vs_analytic: ErrStats::new(),
            vs_exact: ErrStats::new(),
            unconverged: 0,
        }
    }

    /// Checks one output; true when it is finite (so its error can be measured).
    fn check(&mut self, c: [f64; 4], input: [f64; 3]) -> bool {
        self.n += 1;
        let kind = if c.iter().any(|v| v.is_nan()) {
            self.nan += 1;
            Some("NaN")
        } else if c.iter().any(|v| v.is_infinite()) {
            self.inf += 1;
            Some("infinite")
        } else if !(0.0..=1.0).contains(&c[3]) {
            self.alpha_out += 1;
            Some("alpha outside [0, 1]")
        } else {
            let excess = c[0].max(c[1]).max(c[2]) - c[3];
            if excess > 0.0 || c[..3].iter().any(|&v| v < 0.0) {
                self.color_above += 1;
                self.max_excess = self.max_excess.max(excess);
                Some("colour above alpha (or negative)")
            } else {
                None
            }
        };
        if let Some(k) = kind {
            self.note_failure(k, input);
        }
        c.iter().all(|v| v.is_finite())
    }

    /// Keeps the first [`FAILURES_KEPT`] inputs of each kind.
    fn note_failure(&mut self, kind: &'static str, input: [f64; 3]) {
        if self.failures.iter().filter(|f| f.0 == kind).count() < FAILURES_KEPT {
            self.failures.push((kind, input));
        }
    }

    fn merge(&mut self, o: &Tally, keep: usize) {
        self.n += o.n;
        self.nan += o.nan;
        self.inf += o.inf;
        self.alpha_out += o.alpha_out;
        self.color_above += o.color_above;
        self.max_excess = self.max_excess.max(o.max_excess);
        for f in &o.failures {
            self.note_failure(f.0, f.1);
        }
        self.vs_analytic.merge(&o.vs_analytic, keep);
        self.vs_exact.merge(&o.vs_exact, keep);
        self.unconverged += o.unconverged;
    }

    fn failed(&self) -> u64 {
        self.nan + self.inf + self.alpha_out + self.color_above
    }
}

fn max_abs(a: [f64; 4], b: [f64; 4]) -> f64 {
    a.iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The TFs made for the stress run, beside the built-ins.
pub fn stress_tfs() -> Vec<TransferFunction> {
    let src = TfSource::Code;
    let mk = |name: &str, c: Vec<(f64, [f64; 3])>, e: Vec<(f64, f64)>| {
        TransferFunction::new(name, c, e, &src).expect("the stress TFs are valid")
    };
    vec![
        // Triple knots (three at one scalar) in both functions, steps, zero gaps.
        mk(
            "stress-triple",
            vec![
                (0.0, [0.1, 0.2, 0.9]),
                (0.4, [1.0, 0.0, 0.0]),
                (0.4, [0.0, 1.0, 0.0]),
                (0.4, [0.0, 0.0, 1.0]),
                (1.0, [1.0, 1.0, 1.0]),
            ],
            vec![
                (0.0, 0.0),
                (0.25, 0.0),
                (0.25, 5.0),
                (0.6, 5.0),
                (0.6, 0.0),
                (0.6, 30.0),
                (1.0, 0.5),
            ],
        ),
        // Extinction from 0 to 1e300.
        mk(
            "stress-huge",
            vec![(0.0, [0.9, 0.1, 0.1]), (1.0, [0.1, 0.1, 0.9])],
            vec![
                (0.0, 0.0),
                (0.3, 1e300),
                (0.5, 1e-300),
                (0.7, 1e150),
                (1.0, 0.0),
            ],
        ),
        // A spike far narrower than a table cell (1e-5 of the domain).
        mk(
            "stress-needle",
            vec![(0.0, [0.2, 0.8, 0.2]), (1.0, [0.8, 0.2, 0.8])],
            vec![
                (0.0, 0.5),
                (0.499995, 0.5),
                (0.5, 2e4),
                (0.500005, 0.5),
                (1.0, 0.5),
            ],
        ),
        // Extinction near the subnormals, on a domain far from [0, 1].
        mk(
            "stress-tiny",
            vec![(-1e6, [0.3, 0.3, 0.3]), (1e6, [0.7, 0.6, 0.5])],
            vec![(-1e6, 1e-310), (0.0, 1e-300), (1e6, 4.9e-324)],
        ),
    ]
}

/// The TF as native JSON (so a worst-input file replays with `--tf FILE.json`).
pub fn tf_json(tf: &TransferFunction) -> String {
    let mut s = format!("{{\"name\": {:?},\n \"color_points\": [", tf.name);
    for (i, (x, c)) in tf.color_points().iter().enumerate() {
        let _ = write!(
            s,
            "{}[{x:e}, {:e}, {:e}, {:e}]",
            if i > 0 { ", " } else { "" },
            c[0],
            c[1],
            c[2]
        );
    }
    s.push_str("],\n \"extinction_points\": [");
    for (i, (x, r)) in tf.extinction_points().iter().enumerate() {
        let _ = write!(s, "{}[{x:e}, {r:e}]", if i > 0 { ", " } else { "" });
    }
    s.push_str("]}\n");
    s
}

/// One segment from the hard corners of `tf`'s input space.
fn draw(rng: &mut Pcg64, tf: &TransferFunction) -> [f64; 3] {
    let (lo, hi) = tf.domain();
    let span = if hi > lo { hi - lo } else { 1.0 };
    let knots = tf.knots();
    let scalar = |rng: &mut Pcg64| -> f64 {
        match rng.random_range(0..6) {
            0 => knots[rng.random_range(0..knots.len())],
            1 => {
                let k = knots[rng.random_range(0..knots.len())];
                let d = span * 10f64.powf(rng.random_range(-15.0..-6.0));
                if rng.random::<bool>() { k + d } else { k - d }
            }
            2 => {
                // Far outside the knots, on either side.
                let d = span * 10f64.powf(rng.random_range(-3.0..6.0));
                if rng.random::<bool>() { lo - d } else { hi + d }
            }
            _ => lo + span * rng.random::<f64>(),
        }
    };
    let sf = scalar(rng);
    let sb = match rng.random_range(0..5) {
        0 => sf,
        1 => {
            let d = span * 10f64.powf(rng.random_range(-15.0..-6.0));
            if rng.random::<bool>() { sf + d } else { sf - d }
        }
        _ => scalar(rng),
    };
    let l = match rng.random_range(0..8) {
        0 => f64::from_bits(rng.random_range(1..(1u64 << 52))), // subnormal
        1 => 10f64.powf(rng.random_range(-45.0..-30.0)),        // near f32's subnormals
        _ => 10f64.powf(rng.random_range(-300.0..3.0)),
    };
    [sf, sb, l]
}

/// A configuration to stress: a built method and its label.
struct Config {
    label: String,
    method: Method,
}

/// Every configuration of `names` × `precisions` for `tf`.
fn configs(
    tf: &TransferFunction,
    names: &[String],
    precisions: &[Precision],
    table: &TableArgs,
    budget: Option<u64>,
) -> anyhow::Result<Vec<Config>> {
    let mut v = Vec::new();
    // Every configuration of one TF is held at once.
    let mut total = 0u128;
    for name in names {
        let desc = fits::method_desc(name)?;
        let n = if desc.uses_tables() {
            precisions.len()
        } else {
            1
        };
        let spec = table.spec(table_fit(), Precision::F32)?;
        total += crate::memory::table_bytes(desc, &spec) * n as u128;
    }
    crate::memory::check("the tables of one TF at every precision", total, budget)?;
    for name in names {
        let desc = fits::method_desc(name)?;
        let ps: &[Precision] = if desc.uses_tables() {
            precisions
        } else {
            &[Precision::F32]
        };
        for &p in ps {
            let spec = table.spec(table_fit(), p)?;
            let method = Method::build(name, tf, &spec)
                .with_context(|| format!("building {name} at {} for TF {}", p.name(), tf.name))?;
            let label = if desc.uses_tables() {
                format!("{name}-{}", p.name())
            } else {
                name.clone()
            };
            v.push(Config { label, method });
        }
    }
    Ok(v)
}

/// The fit of the poly methods under stress (the paper's).
fn table_fit() -> fits::Fit {
    fits::Fit::Slice
}

/// The per-TF result: tallies per label (configurations, then `analytic-f64`,
/// `exact-f64`).
type Tallies = Vec<(String, Tally)>;

/// Runs chunk `c` of `tf`: `n` segments through every configuration.
fn run_chunk(
    tf: &TransferFunction,
    cfgs: &[Config],
    analytic: &fits::analytic::Analytic,
    seed: u64,
    (t, c, n): (u64, u64, usize),
    a: &StressArgs,
) -> Tallies {
    let mut rng = Pcg64::seed_from_u64(seed ^ (t << 48) ^ c.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let inputs: Vec<[f64; 3]> = (0..n).map(|_| draw(&mut rng, tf)).collect();
    let segs = crate::integrate::f32_segments(&inputs);
    let widened = |s: &Segment| [s.sf as f64, s.sb as f64, s.l as f64];
    let keep = a.worst;
    // References at the f32 inputs.
    let refs: Vec<[f64; 4]> = segs
        .iter()
        .map(|s| {
            let w = widened(s);
            analytic.integrate(w[0], w[1], w[2]).to_array()
        })
        .collect();
    let every = a.exact_every;
    let base = c * CHUNK as u64;
    let sub: Vec<usize> = (0..n)
        .filter(|&i| (base + i as u64).is_multiple_of(every))
        .collect();
    let exact_refs: Vec<(usize, [f64; 4])> = sub
        .iter()
        .map(|&i| {
            let w = widened(&segs[i]);
            (i, fits::exact::integrate(tf, w[0], w[1], w[2]).to_array())
        })
        .collect();
    let mut out = vec![[0f32; 4]; n];
    let mut tallies: Tallies = Vec::with_capacity(cfgs.len() + 2);
    for cfg in cfgs {
        cfg.method.integrate_batch(&segs, &mut out);
        let mut t = Tally::new();
        for (i, o) in out.iter().enumerate() {
            let v = Rgba::from_f32(*o).to_array();
            let w = widened(&segs[i]);
            if t.check(v, w) && refs[i].iter().all(|x| x.is_finite()) {
                t.vs_analytic.add(max_abs(v, refs[i]), w, keep);
            }
        }
        for (i, e) in &exact_refs {
            let v = Rgba::from_f32(out[*i]).to_array();
            if v.iter().all(|x| x.is_finite()) && e.iter().all(|x| x.is_finite()) {
                t.vs_exact.add(max_abs(v, *e), widened(&segs[*i]), keep);
            }
        }
        tallies.push((cfg.label.clone(), t));
    }
    // The f64 paths on the f64 inputs themselves.
    let mut ta = Tally::new();
    let mut te = Tally::new();
    let mut an: Vec<[f64; 4]> = Vec::with_capacity(n);
    for v in &inputs {
        let r = analytic.integrate(v[0], v[1], v[2]).to_array();
        ta.check(r, *v);
        an.push(r);
    }
    for &i in &sub {
        let v = inputs[i];
        let (e, conv) = fits::exact::integrate_checked(tf, v[0], v[1], v[2]);
        let e = e.to_array();
        if !conv.converged() {
            te.unconverged += 1;
        }
        if te.check(e, v) && an[i].iter().all(|x| x.is_finite()) {
            let d = max_abs(an[i], e);
            ta.vs_exact.add(d, v, keep);
            te.vs_analytic.add(d, v, keep);
        }
    }
    tallies.push(("analytic-f64".into(), ta));
    tallies.push(("exact-f64".into(), te));
    tallies
}

/// One configuration's totals over every TF, as [`stress`] returns them.
#[derive(Clone, Debug)]
pub struct StressRow {
    /// `poly2-u8`, `analytic-f64`, …
    pub label: String,
    /// Segments evaluated.
    pub segments: u64,
    /// NaN, ∞, α outside [0, 1], colour above α (or negative).
    pub failures: [u64; 4],
    /// Largest error against `analytic` at the same inputs (0 if none measured).
    pub max_vs_analytic: f64,
    /// Largest error against `exact` on the subsample.
    pub max_vs_exact: f64,
    /// `exact-f64` only: subsampled segments on which `exact` missed its tolerance.
    pub unconverged: u64,
}

/// Runs `ptbench stress`.
pub fn run(a: &StressArgs) -> anyhow::Result<()> {
    stress(a).map(|_| ())
}

/// Runs the stress test, writes its files, and returns one row per configuration.
pub fn stress(a: &StressArgs) -> anyhow::Result<Vec<StressRow>> {
    // Captured at the start: the commit and date the run began with.
    let prov = crate::provenance::Provenance::capture();
    anyhow::ensure!(a.segments > 0, "--segments {}: give at least 1", a.segments);
    // 0 was taken as 1 (every segment) while STRESS.md said "one in 0".
    anyhow::ensure!(
        a.exact_every > 0,
        "--exact-every 0: give K >= 1 (one segment in K is also integrated by `exact`; 1: \
         every segment)"
    );
    crate::options::check_no_repeats("--methods", &a.methods, |m| m.clone())?;
    crate::options::check_no_repeats("--precision", &a.precision, |p| p.name().to_string())?;
    crate::outputs::check_dir("--out", &a.out)?;
    let names: Vec<String> = if a.methods.is_empty() {
        METHODS
            .iter()
            .filter(|d| d.is_segment_method() && d.name != "exact")
            .map(|d| d.name.to_string())
            .collect()
    } else {
        a.methods.clone()
    };
    let mut tfs: Vec<TransferFunction> = fits::tf::builtin_names()
        .into_iter()
        .map(|n| fits::tf::builtin(n).expect("built-in"))
        .collect();
    tfs.extend(stress_tfs());
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create folder", a.out.display()))?;
    let per_tf = a.segments.div_ceil(tfs.len() as u64);
    let total = per_tf * tfs.len() as u64;
    let pb = crate::progress::bar(total, "stress", a.quiet);
    let mut report: Vec<(String, Tallies)> = Vec::new();
    for (t, tf) in tfs.iter().enumerate() {
        pb.set_message(format!("{}: building tables", tf.name));
        let cfgs = configs(tf, &names, &a.precision, &a.table, a.memory.budget()?)?;
        let analytic = fits::analytic::Analytic::new(tf);
        pb.set_message(tf.name.clone());
        let chunks = per_tf.div_ceil(CHUNK as u64);
        let acc: Mutex<Option<Tallies>> = Mutex::new(None);
        (0..chunks).into_par_iter().for_each(|c| {
            let n = (per_tf - c * CHUNK as u64).min(CHUNK as u64) as usize;
            let r = run_chunk(tf, &cfgs, &analytic, a.seed, (t as u64, c, n), a);
            let mut g = acc.lock().expect("no panics while held");
            match g.as_mut() {
                None => *g = Some(r),
                Some(s) => {
                    for ((_, x), (_, y)) in s.iter_mut().zip(&r) {
                        x.merge(y, a.worst);
                    }
                }
            }
            pb.inc(n as u64);
        });
        let tallies = acc.into_inner().expect("no panics").unwrap_or_default();
        write_worst(a, tf, &tallies)?;
        report.push((tf.name.clone(), tallies));
    }
    pb.finish_and_clear();
    let md = summary(a, &prov, total, &report);
    if let Some(d) = a.summary.parent() {
        std::fs::create_dir_all(d).ok();
    }
    renderers::output::write_bytes(&a.summary, md.as_bytes())?;
    let failed: u64 = report
        .iter()
        .flat_map(|(_, t)| t.iter().map(|x| x.1.failed()))
        .sum();
    crate::errln!(
        "stress: {total} segments × {} configurations over {} TFs; {failed} failures (NaN, ∞, α or colour out of range); summary {}, worst inputs under {}",
        report.first().map_or(0, |r| r.1.len()),
        report.len(),
        a.summary.display(),
        a.out.display()
    );
    Ok(totals(a, &report))
}

/// Per configuration, the totals over every TF.
fn totals(a: &StressArgs, report: &[(String, Tallies)]) -> Vec<StressRow> {
    let n = report.first().map_or(0, |r| r.1.len());
    (0..n)
        .map(|k| {
            let mut all = Tally::new();
            for (_, t) in report {
                all.merge(&t[k].1, a.worst);
            }
            StressRow {
                label: report[0].1[k].0.clone(),
                segments: all.n,
                failures: [all.nan, all.inf, all.alpha_out, all.color_above],
                max_vs_analytic: all.vs_analytic.max,
                max_vs_exact: all.vs_exact.max,
                unconverged: all.unconverged,
            }
        })
        .collect()
}

/// `<out>/worst-<tf>.csv` (and the TF as JSON): per configuration, its worst inputs and
/// its failures, as `sf,sb,l` rows with a `#` line naming the configuration.
fn write_worst(a: &StressArgs, tf: &TransferFunction, tallies: &Tallies) -> anyhow::Result<()> {
    let json = a.out.join(format!("{}.json", tf.name));
    renderers::output::write_bytes(&json, tf_json(tf).as_bytes())?;
    let csv = a.out.join(format!("worst-{}.csv", tf.name));
    let mut s = format!(
        "# ptbench stress: worst inputs per configuration for TF {}; replay with\n# ptbench integrate --tf {} --method analytic,exact,<method> [--precision P] {} --render-path --segments {} --out OUT.csv\nsf,sb,l\n",
        tf.name,
        json.display(),
        // The tables stress built, and its f32 batch path: without them the replay built
        // its tables to the thickest input (l_max 256, not 1) and integrated in f64, and
        // gave 4e-3 for a worst input stress had measured at 0.83.
        a.table.flags(),
        csv.display()
    );
    for (label, t) in tallies {
        let mut rows = |what: &str, v: &[(f64, [f64; 3])]| {
            for (e, x) in v {
                let _ = writeln!(s, "# {label}: {what} {e:.3e}");
                let mut line = String::new();
                for c in x {
                    crate::integrate::push_num(&mut line, *c);
                }
                let _ = writeln!(s, "{}", &line[1..]);
            }
        };
        rows("error vs analytic", &t.vs_analytic.worst);
        rows("error vs exact", &t.vs_exact.worst);
        for (kind, x) in &t.failures {
            let _ = writeln!(s, "# {label}: failure: {kind}");
            let mut line = String::new();
            for c in x {
                crate::integrate::push_num(&mut line, *c);
            }
            let _ = writeln!(s, "{}", &line[1..]);
        }
    }
    renderers::output::write_bytes(&csv, s.as_bytes())?;
    Ok(())
}

/// The Markdown summary: one row per configuration over all TFs, and the worst TF.
fn summary(
    a: &StressArgs,
    prov: &crate::provenance::Provenance,
    total: u64,
    report: &[(String, Tallies)],
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# ptbench stress\n");
    let _ = writeln!(
        s,
        "Command `{}`, commit {}, {}, {}.\n",
        prov.command, prov.commit, prov.machine, prov.date
    );
    let _ = writeln!(
        s,
        "{total} segments over {} TFs ({}), drawn from the hard corners (see `ptbench stress --help`); \
         table methods on f32 inputs through `integrate_batch`, compared with `analytic` at the \
         same inputs (every segment) and `exact` (one in {}); `analytic-f64` and `exact-f64` run \
         on the f64 inputs themselves. Tables: {}² scalar texels, {} slices, l_max {}, fit slice. \
         Errors are the largest absolute channel difference of premultiplied RGBA; p99.99 is a \
         histogram bin's upper edge (≤ 12 % above).\n",
        report.len(),
        report
            .iter()
            .map(|r| r.0.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        a.exact_every,
        a.table.table_size,
        a.table.l_slices,
        a.table.l_max_or_default()
    );
    let _ = writeln!(
        s,
        "| configuration | segments | NaN | ∞ | α∉[0,1] | C>α | max C−α | max vs analytic | p99.99 vs analytic | max vs exact | p99.99 vs exact | worst TF (vs analytic) | exact unconverged |"
    );
    let _ = writeln!(
        s,
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|"
    );
    let labels: Vec<String> = report
        .first()
        .map(|r| r.1.iter().map(|x| x.0.clone()).collect())
        .unwrap_or_default();
    for (k, label) in labels.iter().enumerate() {
        let mut all = Tally::new();
        let mut worst_tf = ("", -1.0);
        for (tf, t) in report {
            let x = &t[k].1;
            if x.vs_analytic.n > 0 && x.vs_analytic.max > worst_tf.1 {
                worst_tf = (tf, x.vs_analytic.max);
            }
            all.merge(x, a.worst);
        }
        let e = |v: f64| {
            if v.is_nan() {
                "–".to_string()
            } else {
                format!("{v:.2e}")
            }
        };
        let (va, ve) = (&all.vs_analytic, &all.vs_exact);
        let _ = writeln!(
            s,
            "| {label} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            all.n,
            all.nan,
            all.inf,
            all.alpha_out,
            all.color_above,
            if all.color_above > 0 {
                e(all.max_excess)
            } else {
                "0".into()
            },
            if va.n > 0 { e(va.max) } else { "–".into() },
            e(va.quantile(0.9999)),
            if ve.n > 0 { e(ve.max) } else { "–".into() },
            e(ve.quantile(0.9999)),
            worst_tf.0,
            all.unconverged
        );
    }
    let _ = writeln!(
        s,
        "\nThe worst inputs of every configuration are in `{}/worst-<TF>.csv` (replay: `ptbench integrate --tf {}/<TF>.json --method analytic,exact,<method> --segments {}/worst-<TF>.csv --out OUT.csv`).",
        a.out.display(),
        a.out.display(),
        a.out.display()
    );
    s
}
