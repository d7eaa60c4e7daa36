//! Image sweeps (`ptbench sweep`, `ptbench merge`), cold table builds, and the claims
//! report's verdicts.

use std::path::{Path, PathBuf};

use clap::Parser;
use harness::cli::Cli;
use harness::sweep_run::{SweepRow, csv_header, read_rows};

fn tmp(name: &str) -> ptbench_tests::TempDir {
    ptbench_tests::TempDir::new("test", name)
}

fn run(args: &[&str]) -> anyhow::Result<()> {
    let cli = Cli::try_parse_from(std::iter::once("ptbench").chain(args.iter().copied()))?;
    harness::cli::run(cli).map(|_| ())
}

/// Two methods on a 1,960-tet scene at 64×48, both sorts: four cases.
const TINY: &str = r#"
name = "tiny-test"
runs = 1
[[scenes]]
mesh = "prototype:2000"
[axes]
methods = ["stein", "poly2"]
sizes = ["64x48"]
sorts = ["centroid", "mpvo"]
"#;

fn sweep(dir: &Path, extra: &[&str]) -> anyhow::Result<Vec<SweepRow>> {
    let file = dir.join("tiny.toml");
    std::fs::write(&file, TINY).unwrap();
    let out = extra
        .iter()
        .position(|a| *a == "--out")
        .map(|i| PathBuf::from(extra[i + 1]))
        .unwrap_or_else(|| dir.join("tiny.csv"));
    let cache = dir.join("cache");
    let mut args = vec![
        "sweep",
        file.to_str().unwrap(),
        "--cache-dir",
        cache.to_str().unwrap(),
        "--quiet",
        "--no-images",
        "--no-plots",
    ];
    let out_s = out.to_str().unwrap().to_string();
    if !extra.contains(&"--out") {
        args.extend(["--out", &out_s]);
    }
    args.extend_from_slice(extra);
    run(&args)?;
    read_rows(&out)
}

/// `ptbench sweep FILE --out OUT` with its reference cache in `dir`, quietly, without
/// plots or images.
/// Runs the one-case sweep `file` (into `dir/out.csv`): the sweep fails, its single row is
/// recorded, and the row's error contains `want`.
fn only_case_fails_with(dir: &Path, file: &Path, want: &str) {
    let out = dir.join("out.csv");
    let e = run_file(dir, file, &out).unwrap_err();
    assert!(format!("{e:#}").contains("1 case(s) failed"), "{e:#}");
    let rows = read_rows(&out).unwrap();
    assert_eq!(rows.len(), 1);
    assert!(rows[0].error.contains(want), "{}", rows[0].error);
}

fn run_file(dir: &Path, file: &Path, out: &Path) -> anyhow::Result<()> {
    run(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--cache-dir",
        dir.join("cache").to_str().unwrap(),
        "--quiet",
        "--no-plots",
        "--no-images",
    ])
}

/// The options and the deterministic measurements of a row (errors and counts; not the
/// timings, provenance or cache flags, which differ between runs).
fn deterministic(r: &SweepRow) -> String {
    format!(
        "{} {} {} {} {} {} {} {} {:e} {:e} {:e} {:e} {} {} {} {}",
        r.key,
        r.case_index,
        r.scene,
        r.camera,
        r.size,
        r.label,
        r.sort,
        r.interp,
        r.rmse,
        r.mean_abs,
        r.p99_abs,
        r.max_abs,
        r.covered_pixels,
        r.fragments,
        r.tets_drawn,
        r.skipped_invisible
    )
}

/// The rows' [`deterministic`] fields, sorted (the same rows in any order compare equal).
fn sorted(rows: &[SweepRow]) -> Vec<String> {
    let mut v: Vec<String> = rows.iter().map(deterministic).collect();
    v.sort();
    v
}

#[test]
fn tiny_sweep_writes_one_row_per_case_and_resumes() {
    let d = tmp("sweep-tiny");
    let rows = sweep(&d, &[]).unwrap();
    assert_eq!(rows.len(), 4, "stein and poly2 × centroid and mpvo");
    // The header is exactly the documented columns.
    let text = std::fs::read_to_string(d.join("tiny.csv")).unwrap();
    let header = text.lines().find(|l| !l.starts_with('#')).unwrap();
    assert_eq!(header, csv_header().join(","));
    assert!(text.starts_with("# ptbench"), "provenance header first");
    for r in &rows {
        assert_eq!(r.status, "ok", "{}: {}", r.label, r.error);
        assert!(r.rmse.is_finite() && r.rmse >= 0.0 && r.covered_pixels > 0);
        assert!(r.frame_ms > 0.0 && r.frame_min_ms <= r.frame_ms && r.frame_ms <= r.frame_max_ms);
        assert!(r.speed_of_light_ms > 0.0 && r.fragments > 0 && r.tets_drawn > 0);
        assert_eq!(r.build_cache_hits, 0, "builds are timed cold");
        assert!(!r.commit.is_empty() && !r.machine.is_empty() && !r.date.is_empty());
    }
    // MPVO is exact on this convex mesh: poly2 with it is closer to the reference.
    let get = |label: &str, sort: &str| {
        rows.iter()
            .find(|r| r.label == label && r.sort == sort)
            .unwrap()
            .rmse
    };
    assert!(get("poly2-slice-f32", "mpvo") < get("poly2-slice-f32", "centroid"));
    // A second run finds every case done and adds nothing.
    let again = sweep(&d, &[]).unwrap();
    assert_eq!(again.len(), 4);
    assert_eq!(
        again.iter().map(deterministic).collect::<Vec<_>>(),
        rows.iter().map(deterministic).collect::<Vec<_>>()
    );
    // The reference was cached on disk by the first run.
    assert!(std::fs::read_dir(d.join("cache")).unwrap().count() >= 2);
}

#[test]
fn interrupted_sweep_resumes_only_the_missing_cases() {
    let d = tmp("sweep-resume");
    let full = sweep(&d, &[]).unwrap();
    // Keep the header and the first two rows, as if the run had been killed.
    let path = d.join("tiny.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut kept: Vec<&str> = Vec::new();
    let mut data = 0;
    for l in text.lines() {
        if l.starts_with('#') || l.starts_with("key,") {
            kept.push(l);
        } else if data < 2 {
            kept.push(l);
            data += 1;
        }
    }
    std::fs::write(&path, kept.join("\n") + "\n").unwrap();
    let before = std::fs::read_to_string(&path).unwrap();
    let resumed = sweep(&d, &[]).unwrap();
    assert_eq!(resumed.len(), 4);
    let after = std::fs::read_to_string(&path).unwrap();
    assert!(
        after.starts_with(&before),
        "finished rows are kept as they were"
    );
    assert!(after.contains("# resumed:"));
    assert_eq!(sorted(&resumed), sorted(&full));
}

/// A sweep killed while it appended a row (or whose disk filled) leaves that row cut short,
/// without its newline: the resume failed on it ("found record with 27 fields, but the
/// previous record has 57 fields") instead of running that case again. It now drops the
/// cut row and runs its case; `merge` of such a CSV names the cut row and the fix.
#[test]
fn sweep_killed_mid_row_resumes() {
    let d = tmp("sweep-cut-row");
    let full = sweep(&d, &[]).unwrap();
    let path = d.join("tiny.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    // Cut the last row in its middle.
    let last = text.trim_end_matches('\n').rfind('\n').unwrap() + 1;
    let cut = &text[..last + (text.len() - last) / 2];
    assert!(!cut.ends_with('\n'));
    std::fs::write(&path, cut).unwrap();
    let m = d.join("m.csv");
    let e = run(&[
        "merge",
        path.to_str().unwrap(),
        "--out",
        m.to_str().unwrap(),
    ])
    .unwrap_err();
    let msg = format!("{e:#}");
    assert!(
        msg.contains("record 4") && msg.contains("ends in a row cut short"),
        "{msg}"
    );
    let resumed = sweep(&d, &[]).unwrap();
    assert_eq!(resumed.len(), 4);
    let after = std::fs::read_to_string(&path).unwrap();
    assert!(after.starts_with(&text[..last]), "finished rows are kept");
    assert_eq!(after.matches("# resumed:").count(), 1);
    assert_eq!(sorted(&resumed), sorted(&full));
}

/// A sweep's CSV with no column header: empty (the writer treats an empty file as new, but
/// the resume refused it: "its columns are not those this ptbench writes (it has ``"), or
/// its provenance lines alone, the last cut (rows were appended under them without a
/// header), or those and a cut column header. All start afresh, with the rows of a new run;
/// `merge` of an empty file says it is empty.
#[test]
fn sweep_into_a_headerless_csv_starts_afresh() {
    let d = tmp("sweep-headerless");
    let full = sweep(&d, &[]).unwrap();
    let b = sorted(&full);
    let path = d.join("tiny.csv");
    // The provenance lines and the column header cut short: its cut line was dropped as a
    // "row cut short", the rows written under the provenance without a header, and the CSV
    // refused from then on ("its columns are not those this ptbench writes").
    let cut_header = "# ptbench 0.1.0\n# command: ptbench sweep tiny.toml\nkey,case_index,swe";
    for start in [
        "",
        "# ptbench 0.1.0\n# command: ptbench sweep tiny.toml\n# comm",
        cut_header,
    ] {
        std::fs::write(&path, start).unwrap();
        let rows = sweep(&d, &[]).unwrap();
        assert_eq!(sorted(&rows), b, "from {start:?}");
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("# ptbench "), "{text}");
        assert_eq!(text.lines().filter(|l| l.starts_with("key,")).count(), 1);
        assert!(!text.contains("# resumed:"));
    }
    std::fs::write(&path, "").unwrap();
    let m = d.join("m.csv");
    let e = run(&[
        "merge",
        path.to_str().unwrap(),
        "--out",
        m.to_str().unwrap(),
    ])
    .unwrap_err();
    assert!(
        format!("{e:#}").contains("tiny.csv: no column header and no rows"),
        "{e:#}"
    );
}

#[test]
fn shards_merged_give_the_rows_of_one_run() {
    let d = tmp("sweep-shards");
    let one = sweep(&d, &[]).unwrap();
    let s1 = d.join("s1.csv");
    let s2 = d.join("s2.csv");
    let r1 = sweep(&d, &["--shard", "1/2", "--out", s1.to_str().unwrap()]).unwrap();
    let r2 = sweep(&d, &["--shard", "2/2", "--out", s2.to_str().unwrap()]).unwrap();
    assert_eq!(r1.len() + r2.len(), one.len());
    assert!(!r1.is_empty() && !r2.is_empty());
    let merged = d.join("merged.csv");
    // Merge in the "wrong" order: the result is in case order all the same.
    run(&[
        "merge",
        s2.to_str().unwrap(),
        s1.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ])
    .unwrap();
    let m = read_rows(&merged).unwrap();
    assert_eq!(
        m.iter().map(deterministic).collect::<Vec<_>>(),
        one.iter().map(deterministic).collect::<Vec<_>>()
    );
    // Merging a file into itself is refused.
    assert!(run(&["merge", s1.to_str().unwrap(), "--out", s1.to_str().unwrap()]).is_err());
    // Every shard given: no warning; one left out: it is named (merging shard 1 alone gave
    // half the sweep without a word).
    use harness::sweep_run::{merge_gaps, shard_header};
    let both = [shard_header(&s2), shard_header(&s1)];
    assert_eq!(merge_gaps(&both, one.len()), None);
    let w = merge_gaps(&[shard_header(&s1)], r1.len()).expect("a warning for shard 2");
    assert!(
        w.contains(&format!(
            "holds {} of the sweep's {} cases",
            r1.len(),
            one.len()
        )) && w.contains("shard(s) 2/2 missing"),
        "{w}"
    );
    // One shard given twice (the same file, or a copy of it: two CSVs of shard 1/2) only
    // warned that shard 2/2 was missing, and wrote the CSV; now refused, naming both paths.
    let copy = d.join("s1-again.csv");
    std::fs::copy(&s1, &copy).unwrap();
    let out = d.join("twice.csv");
    for (a, b, want) in [
        (&s1, &s1, "are the same file, given twice"),
        (&s1, &copy, "are both shard 1/2"),
    ] {
        let e = run(&[
            "merge",
            a.to_str().unwrap(),
            s2.to_str().unwrap(),
            b.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains(want)
                && msg.contains(a.to_str().unwrap())
                && msg.contains(b.to_str().unwrap()),
            "{msg}"
        );
        assert!(
            !out.exists(),
            "a merge of a shard twice wrote {}",
            out.display()
        );
    }
}

#[test]
fn a_failing_case_is_recorded_and_the_sweep_goes_on() {
    let d = tmp("sweep-fail");
    // The second scene's file exists when the sweep is planned but is no mesh: its case
    // fails when it runs, is recorded with the reason, and the other case still runs.
    let bad = d.join("broken.vtk");
    std::fs::write(&bad, "# vtk DataFile Version 3.0\ntruncated\n").unwrap();
    let file = d.join("f.toml");
    std::fs::write(
        &file,
        format!(
            r#"
            runs = 1
            [[scenes]]
            mesh = "prototype:800"
            [[scenes]]
            mesh = "{}"
            [axes]
            methods = ["stein"]
            sizes = ["32x24"]
            "#,
            bad.display()
        ),
    )
    .unwrap();
    let out = d.join("f.csv");
    let r = run(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--cache-dir",
        d.join("cache").to_str().unwrap(),
        "--quiet",
        "--no-plots",
    ]);
    let e = r.unwrap_err().to_string();
    assert!(e.contains("1 case(s) failed"), "{e}");
    let rows = read_rows(&out).unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows.iter().filter(|r| r.status == "ok").count(), 1);
    let failed = rows.iter().find(|r| r.status == "failed").unwrap();
    assert!(failed.error.contains("broken"), "{}", failed.error);
}

#[test]
fn bad_sweep_files_are_refused_with_the_reason() {
    let d = tmp("sweep-bad");
    for (text, want) in [
        (
            "[[scenes]]\nmesh = \"prototype\"\n[axes]\nmethod = [\"stein\"]\n",
            "unknown field `method`",
        ),
        ("[[scenes]]\nmesh = \"no-such-mesh\"\n", "no-such-mesh"),
        (
            "[[scenes]]\nmesh = \"prototype\"\n[axes]\nmethods = [\"nope\"]\n",
            "nope",
        ),
        (
            "[[scenes]]\nmesh = \"prototype\"\n[axes]\nsorts = [\"random\"]\n",
            "'random' is not one of",
        ),
        (
            "[[scenes]]\nmesh = \"prototype\"\n[[exclude]]\nmethod = \"poly2\"\n",
            "exclude every case",
        ),
        ("runs = 0\n[[scenes]]\nmesh = \"prototype\"\n", "runs = 0"),
    ] {
        let f = d.join("bad.toml");
        std::fs::write(&f, text).unwrap();
        let e = run(&[
            "sweep",
            f.to_str().unwrap(),
            "--out",
            d.join("x.csv").to_str().unwrap(),
        ])
        .unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains(want), "{text:?}: {msg}");
    }
}

#[test]
fn timed_builds_start_from_an_empty_slice_cache() {
    let tf = fits::tf::builtin("smooth").unwrap();
    let spec = fits::TableSpec {
        n_scalar: 24,
        ..fits::TableSpec::default()
    };
    // Warm the cache, then build the same table cold: the cache's own counters show no hit.
    let before = fits::tables::slice_cache_counters();
    let _ = fits::Method::build("poly2", &tf, &spec).unwrap();
    let (m, cold) = fits::tables::cold(|| fits::Method::build("poly2", &tf, &spec));
    m.unwrap();
    assert_eq!(cold.hits, 0);
    assert!(cold.misses >= 1 && cold.cold_misses == cold.misses);
    let _ = fits::Method::build("poly2", &tf, &spec).unwrap();
    let all = fits::tables::slice_cache_counters().since(before);
    assert!(all.hits >= 1, "outside `cold` the cache is used: {all:?}");
    // The segment sweep reports the counts of its cold builds: poly2 at f32 and at u8 share
    // their slices, yet neither build hit the cache.
    let d = tmp("cold-builds");
    let a = {
        let cli = Cli::try_parse_from([
            "ptbench",
            "segments",
            "--tf",
            "smooth",
            "--methods",
            "poly2,preint3d",
            "--precision",
            "f32,u8",
            "--table-size",
            "24",
            "--l-slices",
            "8",
            "--samples",
            "500",
            "--timing-seconds",
            "0.001",
            "--no-plots",
            "--quiet",
            "--out-dir",
            d.to_str().unwrap(),
        ])
        .unwrap();
        match cli.command {
            harness::cli::Command::Segments(a) => a,
            _ => unreachable!(),
        }
    };
    let csv = harness::sweep::run(&a).unwrap();
    let rows = harness::sweep::read_csv(&csv).unwrap();
    let hits: Vec<f64> = rows
        .iter()
        .filter(|r| r.metric == "build_cache_hits")
        .map(|r| r.value)
        .collect();
    assert_eq!(hits.len(), 4);
    assert!(hits.iter().all(|&h| h == 0.0), "{hits:?}");
    assert_eq!(
        rows.iter()
            .filter(|r| r.metric == "build_time_warm")
            .count(),
        4
    );
}

#[test]
fn claims_verdicts_follow_the_numbers_and_thresholds() {
    use harness::claims::{Inputs, MeasureOptions, Thresholds, Verdict, evaluate, measure};
    let measurements = measure(&MeasureOptions::QUICK, true).unwrap();
    let inputs = Inputs {
        measurements,
        ..Inputs::default()
    };
    let t = Thresholds::default();
    let v = evaluate(&inputs, &t);
    assert_eq!(v.len(), 11);
    let c8 = |v: &[harness::claims::ClaimVerdict]| v.iter().find(|x| x.claim == 8).unwrap().verdict;
    // Without segment or image sweeps, the claims that need them say so.
    assert_eq!(
        v.iter().find(|x| x.claim == 7).unwrap().verdict,
        Verdict::NotMeasured
    );
    // Claim 8 from the measurements: the f32 blending build is accurate, hw-u8 is not.
    let base = c8(&v);
    assert_eq!(
        base,
        Verdict::Holds,
        "{:?}",
        v.iter().find(|x| x.claim == 8)
    );
    // Where a Vulkan adapter exists, the GPU's own blending build is in the figures (and the
    // verdict): measured on lavapipe at the quick 16² grid, Rgba8Unorm 4e-2 against
    // Rgba32Float equal to the f64 doubling plan's error.
    let f8 = &v.iter().find(|x| x.claim == 8).unwrap().figures;
    eprintln!("claim 8: {f8}");
    let gpu8 = inputs
        .measurements
        .iter()
        .any(|r| r.claim == 8 && r.config == "gpu-u8");
    assert_eq!(f8.contains("the GPU's blending build"), gpu8, "{f8}");
    // Demanding an f32 build error of zero turns one part false: a caveat, computed.
    let strict = Thresholds {
        c8_max_float_error: 0.0,
        ..t.clone()
    };
    assert_eq!(c8(&evaluate(&inputs, &strict)), Verdict::Caveat);
    // And every part false: does not hold.
    let none = Thresholds {
        c8_max_float_error: 0.0,
        c8_min_u8_error: 1.0,
        c8_min_few_blend_factor: 1e9,
        ..t
    };
    assert_eq!(c8(&evaluate(&inputs, &none)), Verdict::DoesNotHold);
    // Claim 10's GPU build, where a Vulkan adapter exists: on lavapipe it is reported as
    // CPU-emulated and left out of the verdict; the same figures from a real GPU that is
    // 1000× slower than `direct` turn a part of the verdict false.
    let c10 =
        |v: &[harness::claims::ClaimVerdict]| v.iter().find(|x| x.claim == 10).unwrap().clone();
    let m = &inputs.measurements;
    if m.iter().any(|r| r.claim == 10 && r.config == "gpu") {
        let base = c10(&v);
        assert!(base.figures.contains("GPU build"), "{}", base.figures);
        let emulated = m.iter().any(|r| r.what == "gpu_emulated" && r.value == 1.0);
        assert_eq!(
            base.figures.contains("not a GPU figure"),
            emulated,
            "{}",
            base.figures
        );
        let direct = m
            .iter()
            .find(|r| r.claim == 10 && r.what == "build_time" && r.config == "direct")
            .unwrap()
            .value;
        let real_but_slow: Vec<_> = m
            .iter()
            .cloned()
            .map(|mut r| {
                if r.config == "gpu" && r.what == "gpu_emulated" {
                    r.value = 0.0;
                }
                if r.config == "gpu" && r.what == "build_time" {
                    r.value = 1e3 * direct;
                }
                r
            })
            .collect();
        let slow = c10(&evaluate(
            &Inputs {
                measurements: real_but_slow,
                ..Inputs::default()
            },
            &Thresholds::default(),
        ));
        assert!(
            !slow.figures.contains("not a GPU figure"),
            "{}",
            slow.figures
        );
        assert_ne!(slow.verdict, Verdict::Holds, "a slow real GPU build counts");
    } else {
        eprintln!("ptbench-tests: no Vulkan adapter here: claim 10's GPU build not measured");
    }
    let md = harness::claims::markdown(
        &v,
        &Thresholds::default(),
        &harness::provenance::Provenance::capture(),
        &[],
    );
    assert_eq!(
        md.matches("\n| ").count(),
        12,
        "header + 11 claim rows:\n{md}"
    );
}

#[test]
fn advise_answers_from_the_pareto_front_of_its_csv() {
    let d = tmp("advise");
    run(&[
        "advise",
        "--tf",
        "smooth",
        "--quick",
        "--max-error",
        "1e-3",
        "--samples",
        "1000",
        "--out-dir",
        d.to_str().unwrap(),
        "--quiet",
    ])
    .unwrap();
    let rows = harness::sweep::read_csv(&d.join("smooth.csv")).unwrap();
    let cands = harness::advise::candidates(&rows);
    assert!(
        cands.len() >= 20,
        "table sizes, fits, precisions, axes: {}",
        cands.len()
    );
    assert!(
        cands.iter().any(|c| c.label.ends_with("-log")),
        "log l axis considered"
    );
    // The options reproduce each configuration: the log axis from the row's own column,
    // and `adaptive` is among the candidates.
    for c in &cands {
        assert_eq!(
            c.options.contains("--l-axis log"),
            c.label.ends_with("-log"),
            "{}: {}",
            c.label,
            c.options
        );
    }
    assert!(
        cands.iter().any(|c| c.method == "adaptive"),
        "adaptive considered"
    );
    let pts: Vec<(f64, f64)> = cands.iter().map(|c| (1.0 / c.throughput, c.rmse)).collect();
    let front: Vec<&str> = harness::figures::pareto_front(&pts)
        .into_iter()
        .map(|i| cands[i].label.as_str())
        .collect();
    for e in [1e-2, 1e-3, 1e-4, 1e-5] {
        let best = harness::advise::choose(&cands, Some(e), None);
        let Some(b) = best.first() else { continue };
        assert!(
            front.contains(&b.label.as_str()),
            "{} not on the front {front:?}",
            b.label
        );
        // The cheapest front point within the bound.
        let want = front
            .iter()
            .map(|l| cands.iter().find(|c| c.label == *l).unwrap())
            .filter(|c| c.rmse <= e)
            .max_by(|a, b| a.throughput.total_cmp(&b.throughput))
            .unwrap();
        assert_eq!(b.label, want.label);
        // --l-max only for the methods whose tables span thicknesses (issue 9: the advice
        // for `partial` pasted an --l-max that `partial` does not use).
        let method = b.options.split_whitespace().nth(1).unwrap();
        let uses_l_max = fits::method_desc(method).unwrap().uses_build();
        assert!(b.options.starts_with("--method "), "{}", b.options);
        assert_eq!(b.options.contains("--l-max"), uses_l_max, "{}", b.options);
    }
    for s in [1e6, 3e7, 1e8] {
        if let Some(b) = harness::advise::choose(&cands, None, Some(s)).first() {
            assert!(
                front.contains(&b.label.as_str()),
                "{} not on the front",
                b.label
            );
        }
    }
    // An unreachable bound is an error naming the closest configuration.
    let e = run(&[
        "advise",
        "--from",
        d.join("smooth.csv").to_str().unwrap(),
        "--max-error",
        "1e-30",
    ])
    .unwrap_err();
    assert!(e.to_string().contains("the most accurate is"), "{e}");
}

/// How far the GPU case's image RMSE may sit from the CPU case's: the p99 of the per-pixel
/// GPU–CPU difference that `tests/gpu.rs` bounds (3e-6, from 1.25e-6 measured on lavapipe).
const GPU_SWEEP_RMSE_DIFF: f64 = 3e-6;

#[test]
fn the_device_axis_renders_on_the_gpu_or_says_why_not() {
    let d = tmp("sweep-gpu");
    let file = d.join("g.toml");
    std::fs::write(
        &file,
        r#"
        runs = 1
        [[scenes]]
        mesh = "prototype:800"
        [axes]
        methods = ["poly2"]
        sizes = ["48x36"]
        devices = ["cpu", "gpu"]
        builds = ["doubling", "gpu"]
        [[exclude]]
        device = "cpu"
        build = "gpu"
        "#,
    )
    .unwrap();
    let out = d.join("g.csv");
    // Its gpu case may fail (no adapter); the rows say how.
    let _ = run_file(&d, &file, &out);
    let rows = read_rows(&out).unwrap();
    assert_eq!(rows.len(), 3, "cpu doubling, gpu doubling, gpu gpu-build");
    let cpu = rows.iter().find(|r| r.device == "cpu").unwrap();
    let gpu = rows
        .iter()
        .find(|r| r.device == "gpu" && r.build == "doubling")
        .unwrap();
    // The GPU's own table build (`build = gpu`): the same doubling recurrence blended into
    // f32 targets, so the image is the CPU doubling build's within the same parity bound.
    let gpu_built = rows.iter().find(|r| r.build == "gpu").unwrap();
    if gpu_built.status == "ok" {
        assert!(
            (gpu_built.rmse - cpu.rmse).abs() <= GPU_SWEEP_RMSE_DIFF,
            "gpu-built {} vs cpu doubling {}",
            gpu_built.rmse,
            cpu.rmse
        );
        assert!(gpu_built.build_cold_s > 0.0);
    } else {
        assert!(
            gpu_built.error.contains("device gpu"),
            "{}",
            gpu_built.error
        );
    }
    assert_eq!(cpu.status, "ok", "{}", cpu.error);
    if gpu.status == "ok" {
        assert!(
            (gpu.rmse - cpu.rmse).abs() <= GPU_SWEEP_RMSE_DIFF,
            "gpu {} vs cpu {}",
            gpu.rmse,
            cpu.rmse
        );
        assert_eq!(gpu.tets_drawn, cpu.tets_drawn);
    } else {
        eprintln!(
            "ptbench-tests: no GPU adapter here; the gpu case says: {}",
            gpu.error
        );
        assert!(gpu.error.contains("device gpu"), "{}", gpu.error);
    }
}

/// The framebuffer axis renders into each target format: the rows of one view differ only
/// in their framebuffer, and the error grows as the format narrows (f32 < f16 < u8: an
/// 11-bit mantissa rounds each blend at about 5e-4 relative, 8 bits at 2e-3 absolute).
#[test]
fn the_framebuffer_axis_renders_each_format() {
    let d = tmp("sweep-framebuffers");
    let rows = sweep(
        &d,
        &[
            "--methods",
            "analytic",
            "--sorts",
            "mpvo",
            "--framebuffers",
            "f32,f16,u8",
        ],
    )
    .unwrap();
    assert_eq!(rows.len(), 3, "{rows:?}");
    let get = |fb: &str| {
        let r = rows.iter().find(|r| r.framebuffer == fb).unwrap();
        assert_eq!(r.status, "ok", "{fb}: {}", r.error);
        r.rmse
    };
    let (f32_, f16_, u8_) = (get("f32"), get("f16"), get("u8"));
    eprintln!("analytic image RMSE: f32 {f32_:e}, f16 {f16_:e}, u8 {u8_:e}");
    assert!(f32_ < f16_ && f16_ < u8_, "{f32_} {f16_} {u8_}");
}

/// Two scenes with the same bounds (so the same default camera) in one sweep: each case is
/// compared with its own scene's reference. (A reference cache keyed by the view alone gave
/// the second scene the first one's image: RMSE 0.2 for every method.) Bound: `analytic`
/// with MPVO, measured 5.1e-5 (prototype) and 3.6e-5 (buckyball) at 64×48, where a few
/// pixel centres on projected edges dominate, × 2.
const TWO_SCENES_RMSE: f64 = 1e-4;

#[test]
fn scenes_of_equal_bounds_each_get_their_own_reference() {
    let d = tmp("sweep-two-scenes");
    let file = d.join("two.toml");
    std::fs::write(
        &file,
        r#"
        runs = 1
        [[scenes]]
        mesh = "prototype:1500"
        [[scenes]]
        mesh = "buckyball:1500"
        [axes]
        methods = ["analytic"]
        sorts = ["mpvo"]
        sizes = ["64x48"]
        "#,
    )
    .unwrap();
    let out = d.join("two.csv");
    run_file(&d, &file, &out).unwrap();
    let rows = read_rows(&out).unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(
        rows[0].camera_line, rows[1].camera_line,
        "equal default cameras"
    );
    for r in &rows {
        eprintln!("{}: analytic/mpvo RMSE {:e}", r.scene, r.rmse);
        assert!(r.rmse <= TWO_SCENES_RMSE, "{}: RMSE {}", r.scene, r.rmse);
    }
}

/// A CSV whose rows were written at another commit is not resumed from: its rows are set
/// aside in `<name>.from-<commit>.csv` and the cases run again, so a CSV never mixes the
/// results of different code (`--any-commit` resumes from them).
#[test]
fn rows_of_another_commit_are_set_aside_and_run_again() {
    let d = tmp("sweep-other-commit");
    let rows = sweep(&d, &[]).unwrap();
    assert_eq!(rows.len(), 4);
    let csv = d.join("tiny.csv");
    let current = rows[0].commit.clone();
    let text = std::fs::read_to_string(&csv).unwrap();
    std::fs::write(
        &csv,
        text.replace(&format!(",{current},"), ",0123456789ab,"),
    )
    .unwrap();
    assert!(
        read_rows(&csv)
            .unwrap()
            .iter()
            .all(|r| r.commit == "0123456789ab")
    );
    // --any-commit resumes from them: nothing runs.
    let kept = sweep(&d, &["--any-commit"]).unwrap();
    assert!(kept.iter().all(|r| r.commit == "0123456789ab"), "resumed");
    // By default they are set aside and every case runs again at this commit.
    let again = sweep(&d, &[]).unwrap();
    assert_eq!(again.len(), 4);
    assert!(
        again.iter().all(|r| r.commit == current),
        "rerun at this commit"
    );
    let aside = d.join("tiny.from-0123456789ab.csv");
    assert_eq!(
        read_rows(&aside).unwrap().len(),
        4,
        "the old rows kept aside"
    );
}

/// Issue 9: a sweep over a folded mesh says so. `render` and `reference` print the mesh's
/// fold warning when they load it; the sweep loaded its scenes without a word, so its
/// images were of the remaining cells silently. Now the warning is printed when the scene
/// loads and listed under "Warnings" in the summary (and `ptbench run`'s SUMMARY.md).
#[test]
fn a_sweep_over_a_folded_mesh_warns() {
    let d = tmp("sweep-folded");
    // Two cells across face 1-2-3, both on the side of point 0: point 4 lies inside cell 0.
    let mesh = d.join("folded.vtk");
    std::fs::write(
        &mesh,
        "# vtk DataFile Version 3.0\nfolded\nASCII\nDATASET UNSTRUCTURED_GRID\n\
         POINTS 5 double\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n0.2 0.2 0.2\n\
         CELLS 2 10\n4 0 1 2 3\n4 1 2 3 4\nCELL_TYPES 2\n10\n10\n\
         POINT_DATA 5\nSCALARS rho double 1\nLOOKUP_TABLE default\n0\n0.25\n0.5\n0.75\n1\n",
    )
    .unwrap();
    let file = d.join("folded.toml");
    std::fs::write(
        &file,
        format!(
            "runs = 1\n[[scenes]]\nmesh = {:?}\n[axes]\nmethods = [\"stein\"]\nsorts = [\"mpvo\"]\n\
             sizes = [\"32x24\"]\n",
            mesh.to_str().unwrap()
        ),
    )
    .unwrap();
    let (mut args, f) = harness::sweep_run::SweepArgs::for_file(
        harness::sweep_spec::SweepFile::read(&file).unwrap(),
    );
    args.out = Some(d.join("folded.csv"));
    args.cache_dir = d.join("cache");
    args.quiet = true;
    args.no_images = true;
    let out = harness::sweep_run::run_sweep(&args, Some(f)).unwrap();
    assert_eq!(out.rows.len(), 1);
    assert_eq!(out.rows[0].status, "ok", "{}", out.rows[0].error);
    assert_eq!(out.rows[0].tets, 1, "the folded cell is excluded");
    assert_eq!(out.reuse.warnings.len(), 1, "{:?}", out.reuse.warnings);
    let w = &out.reuse.warnings[0];
    assert!(
        w.contains("folded.vtk") && w.contains("1 cells excluded") && w.contains("cell 1"),
        "{w}"
    );
    let text = harness::sweep_run::summary_text(&out.rows, &out.reuse);
    assert!(text.contains("Warnings (1):"), "{text}");
}

/// A sweep camera with its eye at 1e300 was refused before any case as "--up is parallel to
/// the view direction" (the view direction's length overflowed in the check against a unit
/// box); the check now sees the camera's direction, and the case fails, recorded, with the
/// distance check's reason (`render --eye 1e200,0,0` says the same).
#[test]
fn a_far_sweep_eye_is_refused_for_its_distance() {
    let d = tmp("sweep-far-eye");
    let file = d.join("far.toml");
    std::fs::write(
        &file,
        "runs = 1\n[[scenes]]\nmesh = \"prototype:400\"\n\
         cameras = [{ eye = [1e300, 0, 0], look = [0, 0, 0] }]\n\
         [axes]\nmethods = [\"stein\"]\nsizes = [\"16x12\"]\n",
    )
    .unwrap();
    only_case_fails_with(
        &d,
        &file,
        "puts the eye 1.00e300 world units from the mesh centre",
    );
    // The checks before any case still refuse what is wrong at any distance.
    std::fs::write(
        &file,
        "[[scenes]]\nmesh = \"prototype:400\"\n\
         cameras = [{ eye = [1e300, 0, 0], look = [0, 0, 0], up = [1, 0, 0] }]\n",
    )
    .unwrap();
    let e = run(&["sweep", file.to_str().unwrap(), "--list"]).unwrap_err();
    assert!(format!("{e:#}").contains("--up is parallel"), "{e:#}");
}

/// A sweep re-run after its file changed (a method replaced) kept the old method's rows in
/// the CSV and its summary without a word ("2 of 2 cases already in" a CSV of 3 rows);
/// the rows of cases the sweep no longer has are now named in a warning.
#[test]
fn rows_of_cases_a_sweep_no_longer_has_are_named() {
    let d = tmp("sweep-stale");
    let rows = sweep(&d, &[]).unwrap();
    assert_eq!(rows.len(), 4);
    // The same sweep with stein alone: its two cases are done; poly2's two rows are stale.
    run(&[
        "sweep",
        d.join("tiny.toml").to_str().unwrap(),
        "--methods",
        "stein",
        "--out",
        d.join("tiny.csv").to_str().unwrap(),
        "--cache-dir",
        d.join("cache").to_str().unwrap(),
        "--quiet",
        "--no-images",
        "--no-plots",
    ])
    .unwrap();
    let known: std::collections::HashSet<String> = rows
        .iter()
        .filter(|r| r.method == "stein")
        .map(|r| r.key.clone())
        .collect();
    let csv = d.join("tiny.csv");
    let w = harness::sweep_run::stale_rows_note(&csv, &rows, &known, &[]).unwrap();
    assert!(
        w.contains("2 row(s) are of cases that this sweep does not have") && w.contains("poly2"),
        "{w}"
    );
    // Rows of a scene skipped as optional are not stale.
    let scene = rows[0].scene.clone();
    assert_eq!(
        harness::sweep_run::stale_rows_note(&csv, &rows, &known, &[scene]),
        None
    );
    let all: std::collections::HashSet<String> = rows.iter().map(|r| r.key.clone()).collect();
    assert_eq!(
        harness::sweep_run::stale_rows_note(&csv, &rows, &all, &[]),
        None
    );
}

/// A sweep scene whose scalars lie beyond f32 (0 to 3e39) rendered wrong images silently
/// (the renderers' segments hold f32 scalars: RMSE 0.29 against the ray caster); its cases
/// now fail with `render`'s reason, before any work on the mesh.
#[test]
fn a_sweep_scene_with_scalars_beyond_f32_is_refused() {
    let d = tmp("sweep-f32-scalars");
    let mesh = d.join("bigs.vtk");
    std::fs::write(
        &mesh,
        "# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 double\n\
         0 0 0\n1 0 0\n0 1 0\n0 0 1\nCELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\nPOINT_DATA 4\n\
         SCALARS s double 1\nLOOKUP_TABLE default\n0\n1e39\n2e39\n3e39\n",
    )
    .unwrap();
    let file = d.join("bigs.toml");
    std::fs::write(
        &file,
        format!(
            "runs = 1\n[[scenes]]\nmesh = \"{}\"\nreference = false\n\
             [axes]\nmethods = [\"stein\"]\nsizes = [\"16x12\"]\n",
            mesh.to_str().unwrap()
        ),
    )
    .unwrap();
    only_case_fails_with(
        &d,
        &file,
        "beyond the f32 scalars that the renderers' segments hold",
    );
}
