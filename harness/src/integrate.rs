//! `ptbench integrate`: RGBA of given segments by one or more methods, CSV in, CSV out.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, bail, ensure};
use clap::Args;
use fits::{Fit, Method, Precision, SegmentMethod, TableSpec, method_desc};

use crate::options::{TableArgs, TfArgs, parse_enum};

/// Options of `ptbench integrate`.
#[derive(Args, Clone, Debug)]
pub struct IntegrateArgs {
    #[command(flatten)]
    /// Transfer function.
    pub tf: TfArgs,
    /// Method(s), comma-separated (`exact,analytic,poly2`); see `ptbench list`.
    #[arg(long, value_delimiter = ',', required = true)]
    pub method: Vec<String>,
    /// Polynomial fit for poly* methods: slice | lsq | cheb.
    #[arg(long, default_value = "slice", value_parser = parse_enum::<Fit>)]
    pub fit: Fit,
    /// Table precision: f32 | f16 | u16 | u12 | u8.
    #[arg(long, default_value = "f32", value_parser = parse_enum::<Precision>)]
    pub precision: Precision,
    #[command(flatten)]
    /// Table options.
    pub table: TableArgs,
    /// Input CSV with header `sf,sb,l` (lines starting with `#` are comments).
    #[arg(long, value_name = "IN.csv")]
    pub segments: PathBuf,
    /// Output CSV: `sf,sb,l,r,g,b,a`, or `sf,sb,l,<method>_r,...` for several methods.
    #[arg(long, value_name = "OUT.csv")]
    pub out: PathBuf,
    /// Also time the integration alone (not the CSV reading or writing) and print each
    /// method's throughput, on one core and on all cores, to stderr: the render path
    /// (`integrate_batch` on the segments rounded to f32), best of several runs.
    #[arg(long)]
    pub timing: bool,
    /// Write what the render path gives (`integrate_batch` on the segments rounded to
    /// f32: what `--timing` times) instead of each method's f64 `integrate`. The two
    /// differ by f32 rounding, and for `stein` by its 1D table (its f64 `integrate` is the
    /// definition): give this flag where an error should belong to the timed code.
    #[arg(long)]
    pub render_path: bool,
    #[command(flatten)]
    /// Memory budget.
    pub memory: crate::memory::MemoryArgs,
}

/// Throughput of one method on the segments of `ptbench integrate --timing`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Throughput {
    /// Segments per second on one thread.
    pub one_core: f64,
    /// Segments per second on every thread of the global pool.
    pub all_cores: f64,
    /// Threads of the all-core figure.
    pub threads: usize,
    /// Runs of each figure (the best is reported).
    pub runs: usize,
}

/// Segments per task of the all-core timing: large enough that scheduling costs nothing,
/// small enough to balance across cores.
const TIMING_CHUNK: usize = 4096;

/// Runs of each timing: at least [`TIMING_MIN_RUNS`], until [`TIMING_MIN_SECS`] have
/// passed (at most [`TIMING_MAX_RUNS`]).
const TIMING_MIN_RUNS: usize = 3;
const TIMING_MAX_RUNS: usize = 50;
const TIMING_MIN_SECS: f64 = 0.5;

/// The shortest of the calls of `f` (wall clock, seconds, at least 1e-9) and their count:
/// at least `min_runs` calls, then more until `min_secs` have passed, at most `max_runs`.
/// The best call counts, so that one slowed by another process does not (`integrate
/// --timing`, and the segment sweep's throughput).
pub fn best_call(
    min_secs: f64,
    min_runs: usize,
    max_runs: usize,
    mut f: impl FnMut(),
) -> (f64, usize) {
    let t_all = std::time::Instant::now();
    let (mut best, mut runs) = (f64::INFINITY, 0);
    while runs < min_runs || (runs < max_runs && t_all.elapsed().as_secs_f64() < min_secs) {
        let t0 = std::time::Instant::now();
        f();
        best = best.min(t0.elapsed().as_secs_f64());
        runs += 1;
    }
    (best.max(1e-9), runs)
}

/// Times `m.integrate_batch` on `segs`: on the calling thread alone, then split into
/// chunks over the global rayon pool; best of several runs each (wall clock).
pub fn time_method(m: &Method, segs: &[fits::Segment]) -> Throughput {
    use rayon::prelude::*;
    let mut out = vec![[0f32; 4]; segs.len()];
    let best = |f: &mut dyn FnMut()| {
        let (secs, runs) = best_call(TIMING_MIN_SECS, TIMING_MIN_RUNS, TIMING_MAX_RUNS, f);
        (segs.len() as f64 / secs, runs)
    };
    let (one_core, runs) = best(&mut || {
        m.integrate_batch(std::hint::black_box(segs), &mut out);
    });
    let (all_cores, _) = best(&mut || {
        out.par_chunks_mut(TIMING_CHUNK)
            .zip(segs.par_chunks(TIMING_CHUNK))
            .for_each(|(o, s)| m.integrate_batch(std::hint::black_box(s), o));
    });
    std::hint::black_box(&out);
    Throughput {
        one_core,
        all_cores,
        threads: rayon::current_num_threads(),
        runs,
    }
}

/// Where `stein` is given a 1D table other than the default but the output is its f64
/// `integrate` (the definition from the TF itself, no table): a note that the table options
/// change only the render path, and the flag that writes it. `None` otherwise.
pub fn stein_table_note(
    desc: &fits::MethodDesc,
    spec: &TableSpec,
    render_path: bool,
) -> Option<String> {
    if render_path || !matches!(desc.kind, fits::MethodKind::Stein) {
        return None;
    }
    let opts = crate::options::stein_table_options(spec);
    (!opts.is_empty()).then(|| {
        format!(
            "note: {} change only stein's 1D table, which the output does not read: stein's f64 \
             integrate is its formula on the TF itself; give --render-path to write what the \
             table gives (what --timing times and the renderers use)",
            opts.join(" and ")
        )
    })
}

/// The segments `(Sf, Sb, l)` rounded to f32: what `--timing` times and `--render-path`
/// writes.
pub fn f32_segments(rows: &[[f64; 3]]) -> Vec<fits::Segment> {
    rows.iter()
        .map(|r| fits::Segment {
            sf: r[0] as f32,
            sb: r[1] as f32,
            l: r[2] as f32,
        })
        .collect()
}

/// A CSV field without its surrounding whitespace and one pair of surrounding quotes.
fn unquote(f: &str) -> &str {
    let f = f.trim();
    f.strip_prefix('"')
        .and_then(|g| g.strip_suffix('"'))
        .map_or(f, str::trim)
}

/// Reads `sf,sb,l` rows (fields may be quoted, as spreadsheets write them); every malformed
/// row is an error naming the file and line.
pub fn read_segments(path: &Path) -> anyhow::Result<Vec<[f64; 3]>> {
    let f = std::fs::File::open(path)
        .with_context(|| format!("{}: cannot open segments file", path.display()))?;
    let mut rows = Vec::new();
    let mut header_seen = false;
    for (i, line) in BufReader::new(f).lines().enumerate() {
        let n = i + 1;
        let line = line.with_context(|| format!("{}:{n}: cannot read line", path.display()))?;
        // A UTF-8 byte-order mark (spreadsheets write one) is not part of the header.
        let t = if n == 1 {
            line.trim_start_matches('\u{feff}').trim()
        } else {
            line.trim()
        };
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        // A spreadsheet's CSV may quote every field (`"0.1","0.2","1"`): one pair of
        // quotes around a field is CSV quoting, not part of it (numbers hold no commas).
        let fields: Vec<&str> = t.split(',').map(unquote).collect();
        if !header_seen {
            ensure!(
                fields == ["sf", "sb", "l"],
                "{}:{n}: expected the header `sf,sb,l`, found `{t}`",
                path.display()
            );
            header_seen = true;
            continue;
        }
        ensure!(
            fields.len() == 3,
            "{}:{n}: expected 3 fields `sf,sb,l`, found {} in `{t}`",
            path.display(),
            fields.len()
        );
        let mut v = [0.0; 3];
        for (k, (name, s)) in ["sf", "sb", "l"].iter().zip(&fields).enumerate() {
            v[k] = s.parse::<f64>().map_err(|_| {
                anyhow::anyhow!("{}:{n}: {name} = `{s}` is not a number", path.display())
            })?;
            ensure!(
                v[k].is_finite(),
                "{}:{n}: {name} = {s} is not finite",
                path.display()
            );
        }
        ensure!(
            v[2] >= 0.0,
            "{}:{n}: l = {} is negative; a segment length is ≥ 0",
            path.display(),
            v[2]
        );
        rows.push(v);
    }
    if !header_seen {
        bail!(
            "{}: empty file; expected the header `sf,sb,l` and rows",
            path.display()
        );
    }
    Ok(rows)
}

/// Appends `,v`: the shortest string that round-trips exactly (`{}`), in exponent form
/// (`{:e}`, which also round-trips) where `{}` would print more than a few zeros.
pub fn push_num(out: &mut String, v: f64) {
    use std::fmt::Write as _;
    let a = v.abs();
    if a == 0.0 || (1e-5..1e16).contains(&a) || !a.is_finite() {
        let _ = write!(out, ",{v}");
    } else {
        let _ = write!(out, ",{v:e}");
    }
}

/// Runs `ptbench integrate`.
pub fn run(a: &IntegrateArgs) -> anyhow::Result<()> {
    let mut inputs = vec![("--segments", a.segments.as_path())];
    if let Some(p) = crate::outputs::existing_file(&a.tf.tf) {
        inputs.push(("--tf", p));
    }
    crate::outputs::check_distinct(&inputs, &[("--out", &a.out)])?;
    crate::outputs::check_data_extension("--out", &a.out, "csv", "CSV")?;
    crate::outputs::check_folder("--out", &a.out, false)?;
    // Method names first (cheap), and once each: the output's columns are named by method.
    for (i, name) in a.method.iter().enumerate() {
        method_desc(name)?;
        anyhow::ensure!(
            !a.method[..i].contains(name),
            "--method lists '{name}' twice; its output columns would repeat ({name}_r, …)"
        );
    }
    let tf = a.tf.load()?;
    let rows = read_segments(&a.segments)?;
    if rows.is_empty() {
        crate::errln!(
            "note: {}: the header and no rows; {} gets only its header{}",
            a.segments.display(),
            a.out.display(),
            if a.timing {
                ", and --timing has nothing to time"
            } else {
                ""
            }
        );
    }
    let mut methods = Vec::new();
    // Each table method's thickness, for the provenance line.
    let mut tables = Vec::new();
    for name in &a.method {
        let desc = method_desc(name)?;
        let mut spec = a.table.spec(a.fit, a.precision)?;
        if let Some(n) = crate::options::unused_options_note(desc, &spec) {
            crate::errln!("{n}");
        }
        if let Some(n) = stein_table_note(desc, &spec, a.render_path) {
            crate::errln!("{n}");
        }
        if desc.uses_tables() {
            // Cover the input's thickest segment unless --l-max was chosen (then say so where
            // the input has thicker segments: an explicit value is kept, even the default's 1).
            let thickest = rows.iter().map(|r| r[2]).fold(0.0, f64::max);
            match a.table.l_max {
                None if thickest > spec.l_max => {
                    spec.l_max = thickest;
                    crate::errln!(
                        "note: {name}: tables built to l_max = {} (the thickest input segment)",
                        crate::options::num(thickest)
                    );
                }
                None => {}
                Some(l) => {
                    let note = "the thickest input segment";
                    if let Some(n) = crate::options::beyond_l_max_note(desc, l, thickest, note) {
                        crate::errln!("{n}");
                    }
                }
            }
        }
        crate::memory::check_table(name, &spec, a.memory.budget()?)?;
        let m =
            Method::build(name, &tf, &spec).with_context(|| format!("building method {name}"))?;
        methods.push((name.clone(), m));
        if desc.uses_tables() {
            tables.push(format!("{name}:l_max={}", crate::options::num(spec.l_max)));
        }
    }
    let segs = f32_segments(&rows);
    // Under --render-path, each method's batch output, written below.
    let batch: Vec<Vec<[f32; 4]>> = if a.render_path {
        methods
            .iter()
            .map(|(_, m)| {
                let mut out = vec![[0f32; 4]; segs.len()];
                m.integrate_batch(&segs, &mut out);
                out
            })
            .collect()
    } else {
        Vec::new()
    };
    if a.timing && !segs.is_empty() {
        for (name, m) in &methods {
            let t = time_method(m, &segs);
            crate::errln!(
                "timing: {name}: {:.2} M segments/s on 1 core, {:.2} M/s on {} threads \
                 ({} segments, integrate_batch on f32 inputs, best of {} runs; CSV I/O not \
                 included)",
                t.one_core / 1e6,
                t.all_cores / 1e6,
                t.threads,
                segs.len(),
                t.runs
            );
        }
    }
    // (data row, error estimate) of every row on which `exact` did not converge.
    let mut unconverged: Vec<(usize, f64)> = Vec::new();
    // How the file was made, as `#` lines before the header (what `read_segments` and
    // `bench/peer/rmse.py` skip), as every other result CSV of ptbench says it.
    let options = format!(
        "tf={} methods={} fit={} precision={} tables={} render_path={} segments={}",
        tf.name,
        a.method.join(","),
        a.fit.name(),
        a.precision.name(),
        if tables.is_empty() {
            "none".into()
        } else {
            tables.join(";")
        },
        a.render_path,
        a.segments.display()
    );
    let prov = crate::provenance::Provenance::capture();
    renderers::output::write_file(&a.out, |w| {
        prov.write_header(w, &options)?;
        write!(w, "sf,sb,l")?;
        for (name, _) in &methods {
            if methods.len() == 1 {
                write!(w, ",r,g,b,a")?;
            } else {
                write!(w, ",{name}_r,{name}_g,{name}_b,{name}_a")?;
            }
        }
        writeln!(w)?;
        let mut line = String::new();
        for (i, r) in rows.iter().enumerate() {
            line.clear();
            for v in r {
                push_num(&mut line, *v);
            }
            for (k, (_, m)) in methods.iter().enumerate() {
                if let Some(out) = batch.get(k) {
                    for v in out[i] {
                        push_num(&mut line, v as f64);
                    }
                    continue;
                }
                let c = if let Method::Exact(e) = m {
                    let (c, conv) = e.integrate_checked(r[0], r[1], r[2]);
                    if !conv.converged() && unconverged.last().is_none_or(|u| u.0 != i) {
                        unconverged.push((i, conv.max_error_estimate));
                    }
                    c
                } else {
                    m.integrate(r[0], r[1], r[2])
                };
                for v in c.to_array() {
                    push_num(&mut line, v);
                }
            }
            writeln!(w, "{}", &line[1..])?;
        }
        Ok(())
    })?;
    if !unconverged.is_empty() {
        crate::errln!(
            "warning: exact did not reach its tolerance on {} of {} rows (its estimate was \
             kept; error estimate per row):",
            unconverged.len(),
            rows.len()
        );
        for (i, e) in unconverged.iter().take(20) {
            let r = rows[*i];
            crate::errln!(
                "  row {} (sf={}, sb={}, l={}): error estimate {e:e}",
                i + 1,
                r[0],
                r[1],
                r[2]
            );
        }
        if unconverged.len() > 20 {
            crate::errln!("  … and {} more", unconverged.len() - 20);
        }
    }
    crate::errln!(
        "wrote {} segments × {} method(s) to {}",
        rows.len(),
        methods.len(),
        a.out.display()
    );
    Ok(())
}
