//! `ptbench advise`: which configuration to use. From a quick segment sweep over methods,
//! fits, precisions, table sizes (32…512) and thickness axes (or a CSV of one, `--from`), it
//! names the fastest configuration whose segment RMSE (premultiplied RGBA against `exact`,
//! the measure of `ptbench segments`) is at most `--max-error`, or the most accurate one
//! running at `--min-throughput` segments/s or more on one core, with the options that
//! reproduce it and the runner-up. The answer is always a point of the Pareto front of the
//! same rows (error against ns per segment), which a test checks.

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;
use fits::{Fit, LAxis, MethodKind, Precision, TableSpec, method_desc};

use crate::options::TfArgs;
use crate::provenance::Provenance;
use crate::sweep::{Case, Row, Samples};

/// Options of `ptbench advise`.
#[derive(Args, Clone, Debug)]
pub struct AdviseArgs {
    #[command(flatten)]
    /// Transfer function.
    pub tf: TfArgs,
    /// A mesh (file or preset): its largest tetrahedron thickness is the tables' `l_max`.
    #[arg(long, value_name = "PATH|PRESET")]
    pub mesh: Option<String>,
    /// Options of --mesh.
    #[command(flatten)]
    pub mesh_opts: crate::mesh_cmd::MeshOpts,
    /// Largest segment length to serve (default: the mesh's largest thickness, else 1).
    #[arg(long, allow_hyphen_values = true, value_name = "L")]
    pub l_max: Option<f64>,
    /// The fastest configuration with segment RMSE at most E.
    #[arg(
        long,
        allow_hyphen_values = true,
        value_name = "E",
        conflicts_with = "min_throughput",
        required_unless_present = "min_throughput"
    )]
    pub max_error: Option<f64>,
    /// The most accurate configuration at S segments/s or more on one core.
    #[arg(long, allow_hyphen_values = true, value_name = "S")]
    pub min_throughput: Option<f64>,
    /// Use the rows of this CSV (written by `advise` or `segments`) instead of measuring:
    /// those of --tf (refused where there are none; with --l-max or --mesh, where they were
    /// measured at another l_max).
    #[arg(long, value_name = "CSV")]
    pub from: Option<PathBuf>,
    /// Samples of the quick sweep.
    #[arg(long, allow_hyphen_values = true, default_value_t = 20_000, value_parser = crate::options::parse_count::<usize>)]
    pub samples: usize,
    /// Fewer configurations (table sizes 32 and 64, f32 and u8): seconds, for a first look.
    #[arg(long)]
    pub quick: bool,
    /// Where the quick sweep's CSV goes.
    #[arg(long, default_value = "results/advise")]
    pub out_dir: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// One candidate: a configuration's error and speed.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// Label with table size and axis (`poly2-lsq-f32-n128`).
    pub label: String,
    /// Method.
    pub method: String,
    /// RGBA RMSE against exact.
    pub rmse: f64,
    /// Segments per second, one core.
    pub throughput: f64,
    /// Options that reproduce it in `integrate` and `render`.
    pub options: String,
}

/// The candidates of segment-sweep rows (one per label).
pub fn candidates(rows: &[Row]) -> Vec<Candidate> {
    crate::sweep::distinct(rows.iter().map(|r| r.label.as_str()))
        .into_iter()
        .filter_map(|l| {
            let get = |m: &str, ch: &str| {
                rows.iter().find(|r| {
                    r.label == l && r.metric == m && r.channel == ch && r.tau_bin == "all"
                })
            };
            let e = get("rmse", "rgba")?;
            let t = get("throughput_1core", "-")?;
            let nonfinite = get("nonfinite", "rgba").map_or(0.0, |r| r.value);
            (e.value.is_finite() && t.value > 0.0 && nonfinite == 0.0).then(|| Candidate {
                label: l.to_string(),
                method: e.method.clone(),
                rmse: e.value,
                throughput: t.value,
                options: options_of(e),
            })
        })
        .collect()
}

/// `--method … --fit … --precision … --table-size … --l-axis … --l-max …` of a row.
fn options_of(r: &Row) -> String {
    let mut s = format!("--method {}", r.method);
    if r.fit != "-" {
        s.push_str(&format!(" --fit {}", r.fit));
    }
    if r.precision != "-" {
        s.push_str(&format!(" --precision {}", r.precision));
    }
    if r.build != "-" && r.build != "direct" {
        s.push_str(&format!(" --build {}", r.build));
    }
    if r.method == "stein" {
        // Its table_size is its 1D table's texel count (0 in CSVs written before it was).
        if r.table_size > 0 && r.table_size != fits::stein::STEIN_SAMPLES {
            s.push_str(&format!(" --stein-texels {}", r.table_size));
        }
        // Its label names a filter other than the default (`stein-nearest`).
        for f in fits::SteinFilter::ALL {
            if *f != fits::SteinFilter::Linear && r.label.ends_with(&format!("-{}", f.name())) {
                s.push_str(&format!(" --stein-filter {}", f.name()));
            }
        }
    } else if r.table_size > 0 && r.method != "partial" && r.method != "adaptive" {
        s.push_str(&format!(" --table-size {}", r.table_size));
    }
    if r.l_axis != "-" && r.l_axis != LAxis::Linear.name() {
        s.push_str(&format!(" --l-axis {}", r.l_axis));
    }
    // Only the methods whose tables span thicknesses use --l-max (poly fits, preint3d).
    if fits::method_desc(&r.method).is_ok_and(|d| d.uses_build()) {
        s.push_str(&format!(" --l-max {}", r.l_max));
    }
    s
}

/// The answer and the runner-up.
pub fn choose(
    cands: &[Candidate],
    max_error: Option<f64>,
    min_throughput: Option<f64>,
) -> Vec<&Candidate> {
    let mut ok: Vec<&Candidate> = cands
        .iter()
        .filter(|c| max_error.is_none_or(|e| c.rmse <= e))
        .filter(|c| min_throughput.is_none_or(|s| c.throughput >= s))
        .collect();
    if max_error.is_some() {
        // Fastest first; equal speed: the more accurate.
        ok.sort_by(|a, b| {
            b.throughput
                .total_cmp(&a.throughput)
                .then(a.rmse.total_cmp(&b.rmse))
        });
    } else {
        ok.sort_by(|a, b| {
            a.rmse
                .total_cmp(&b.rmse)
                .then(b.throughput.total_cmp(&a.throughput))
        });
    }
    ok.truncate(2);
    ok
}

/// The quick sweep: every segment method but exact, at the table sizes, fits, precisions
/// and axes advise weighs; rows labelled with size and axis.
fn quick_sweep(
    a: &AdviseArgs,
    tf: &fits::TransferFunction,
    l_max: f64,
) -> anyhow::Result<Vec<Row>> {
    let sizes: &[usize] = if a.quick {
        &[32, 64]
    } else {
        &[32, 64, 128, 256, 512]
    };
    let precs: &[Precision] = if a.quick {
        &[Precision::F32, Precision::U8]
    } else {
        &[
            Precision::F32,
            Precision::F16,
            Precision::U12,
            Precision::U8,
        ]
    };
    let fits_: &[Fit] = if a.quick {
        &[Fit::Slice, Fit::Lsq]
    } else {
        &[Fit::Slice, Fit::Lsq, Fit::Cheb]
    };
    let mut cases: Vec<(Case, String)> = Vec::new();
    for name in [
        "stein", "poly0", "poly1", "poly2", "poly3", "poly4", "preint3d", "partial", "adaptive",
        "analytic",
    ] {
        let desc = method_desc(name)?;
        let base = TableSpec {
            l_max,
            ..TableSpec::default()
        };
        // One case, labelled with its table size and axis where those vary.
        let mut push = |spec: TableSpec, suffix: String| {
            let label = format!("{}{suffix}", crate::options::label(desc, &spec));
            cases.push((Case { desc, spec }, label));
        };
        match desc.kind {
            MethodKind::Analytic => push(base, String::new()),
            MethodKind::Stein => {
                for stein_filter in fits::SteinFilter::ALL.iter().copied() {
                    push(
                        TableSpec {
                            stein_filter,
                            ..base.clone()
                        },
                        String::new(),
                    );
                }
            }
            MethodKind::Partial | MethodKind::Adaptive => {
                for &precision in precs {
                    push(
                        TableSpec {
                            precision,
                            ..base.clone()
                        },
                        String::new(),
                    );
                }
            }
            MethodKind::Poly(_) => {
                for &n in sizes {
                    for &fit in fits_ {
                        for &precision in precs {
                            let spec = TableSpec {
                                n_scalar: n,
                                fit,
                                precision,
                                ..base.clone()
                            };
                            push(spec, format!("-n{n}"));
                        }
                    }
                }
            }
            MethodKind::Preint3d => {
                for &n in sizes.iter().filter(|&&n| n <= 256) {
                    for l_axis in [LAxis::Linear, LAxis::Log] {
                        for &precision in precs {
                            let spec = TableSpec {
                                n_scalar: n,
                                l_axis,
                                precision,
                                ..base.clone()
                            };
                            let log = if l_axis == LAxis::Log { "-log" } else { "" };
                            push(spec, format!("-n{n}{log}"));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    let s = Samples::new(tf, a.samples, l_max, 1);
    let pb = crate::progress::bar(cases.len() as u64, "advise", a.quiet);
    let mut rows = Vec::new();
    for (c, label) in &cases {
        pb.set_message(label.clone());
        // Speed and error only: builds here use the slice cache (advise times no build).
        let mut r = crate::sweep::measure(
            tf,
            c,
            &s,
            Duration::from_millis(if a.quick { 20 } else { 60 }),
        )?;
        for x in &mut r {
            x.label = label.clone();
        }
        rows.extend(r);
        pb.inc(1);
    }
    pb.finish_and_clear();
    Ok(rows)
}

/// The rows of `--from` that answer for `--tf` (and for `--l-max` or `--mesh`, where given).
/// Every row of the file was taken before, whatever its TF: `advise --tf smooth --from
/// spiky/segments.csv` advised on spiky's errors as smooth's, and `--l-max 7` was ignored.
fn from_rows(a: &AdviseArgs, p: &std::path::Path) -> anyhow::Result<Vec<Row>> {
    use anyhow::Context;
    let rows = crate::sweep::read_csv(p).with_context(|| {
        format!(
            "--from {}: not a CSV of `ptbench segments` or `ptbench advise` (e.g. \
             results/segments/<tf>/segments.csv)",
            p.display()
        )
    })?;
    let tf = a.tf.load()?;
    let (rows, others): (Vec<Row>, Vec<Row>) = rows.into_iter().partition(|r| r.tf == tf.name);
    if rows.is_empty() {
        let tfs = crate::sweep::distinct(others.iter().map(|r| r.tf.as_str()));
        anyhow::bail!(
            "--from {}: no rows for TF '{}' (its rows are of {}); give --tf {}, or a CSV \
             measured with this TF (`ptbench segments --tf {}`, or advise without --from)",
            p.display(),
            tf.name,
            if tfs.is_empty() {
                "no TF: it has no rows".to_string()
            } else {
                tfs.join(", ")
            },
            tfs.first().copied().unwrap_or("NAME"),
            a.tf.tf
        );
    }
    let asked = match (a.l_max, &a.mesh) {
        (Some(l), _) => Some((l, "--l-max")),
        (None, Some(m)) => Some((a.mesh_opts.load(m)?.0.max_thickness(), "--mesh")),
        (None, None) => None,
    };
    if let Some((l, option)) = asked {
        let measured = crate::sweep::distinct(rows.iter().map(|r| r.l_max.to_string()));
        anyhow::ensure!(
            rows.iter()
                .all(|r| (r.l_max - l).abs() <= 1e-9 * l.abs().max(r.l_max.abs())),
            "--from {}: its rows were measured with l_max {}, not the {l} that {option} \
             asks for; advise without --from to measure at {l}, or leave out {option}",
            p.display(),
            measured.join(", ")
        );
    }
    Ok(rows)
}

/// Runs `ptbench advise`.
pub fn run(a: &AdviseArgs) -> anyhow::Result<()> {
    for (v, name) in [
        (a.max_error, "--max-error"),
        (a.min_throughput, "--min-throughput"),
    ] {
        if let Some(v) = v {
            anyhow::ensure!(
                v.is_finite() && v > 0.0,
                "{name} {v}: give a positive number"
            );
        }
    }
    let rows = match &a.from {
        Some(p) => from_rows(a, p)?,
        None => {
            // Before the quick sweep (a minute or more), not at its CSV.
            crate::outputs::check_dir("--out-dir", &a.out_dir)?;
            let tf = a.tf.load()?;
            let l_max = match (a.l_max, &a.mesh) {
                (Some(l), _) => l,
                (None, Some(m)) => a.mesh_opts.load(m)?.0.max_thickness(),
                (None, None) => 1.0,
            };
            anyhow::ensure!(
                l_max.is_finite() && l_max > 0.0,
                "--l-max {}: give a positive length",
                crate::options::num(l_max)
            );
            let rows = quick_sweep(a, &tf, l_max)?;
            let path = a
                .out_dir
                .join(format!("{}.csv", crate::sweep::sanitize(&tf.name)));
            crate::sweep::write_csv(
                &path,
                &rows,
                &Provenance::capture(),
                &format!("advise tf={} l_max={l_max} quick={}", tf.name, a.quick),
            )?;
            crate::outln!(
                "measured {} configurations; rows in {} (reuse with --from)",
                candidates(&rows).len(),
                path.display()
            );
            rows
        }
    };
    let cands = candidates(&rows);
    anyhow::ensure!(
        !cands.is_empty(),
        "no configuration with an error and a throughput in the rows"
    );
    let best = choose(&cands, a.max_error, a.min_throughput);
    let Some(first) = best.first() else {
        let closest = if let Some(e) = a.max_error {
            let c = cands
                .iter()
                .min_by(|x, y| x.rmse.total_cmp(&y.rmse))
                .expect("non-empty");
            format!(
                "no configuration reaches RMSE {e:e}; the most accurate is {} at {:.3e}",
                c.label, c.rmse
            )
        } else {
            let c = cands
                .iter()
                .max_by(|x, y| x.throughput.total_cmp(&y.throughput))
                .expect("non-empty");
            format!(
                "no configuration reaches {:.3e} segments/s; the fastest is {} at {:.3e}",
                a.min_throughput.unwrap_or(0.0),
                c.label,
                c.throughput
            )
        };
        anyhow::bail!("{closest}");
    };
    let line = |c: &Candidate| {
        format!(
            "{}: RMSE {:.3e}, {:.1} M segments/s on one core\n    {}",
            c.label,
            c.rmse,
            c.throughput / 1e6,
            c.options
        )
    };
    crate::outln!("advice: {}", line(first));
    if let Some(r) = best.get(1) {
        crate::outln!("runner-up: {}", line(r));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cand(label: &str, rmse: f64, tp: f64) -> Candidate {
        Candidate {
            label: label.into(),
            method: label.into(),
            rmse,
            throughput: tp,
            options: String::new(),
        }
    }

    #[test]
    fn choose_takes_the_fastest_within_the_error_and_the_most_accurate_above_the_speed() {
        let c = [
            cand("a", 1e-2, 300e6),
            cand("b", 1e-4, 80e6),
            cand("c", 1e-6, 20e6),
            cand("d", 1e-4, 50e6),
        ];
        let best = choose(&c, Some(1e-3), None);
        assert_eq!(
            best.iter().map(|c| c.label.as_str()).collect::<Vec<_>>(),
            ["b", "d"]
        );
        let best = choose(&c, None, Some(30e6));
        assert_eq!(best[0].label, "b");
        assert!(choose(&c, Some(1e-9), None).is_empty());
    }
}
