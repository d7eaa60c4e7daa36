//! The `ptbench` command's library: `integrate` CSV in/out, the segment sweep's CSV and plots,
//! `list`, and option errors.

use clap::Parser;
use harness::cli::{Cli, Command};

/// Largest error of a value in [0, 1] rounded to f32: half an ulp of 1.0, 2^-24.
const F32_OUTPUT_ROUNDING: f64 = 5.960464477539063e-8;

fn tmp(name: &str) -> ptbench_tests::TempDir {
    ptbench_tests::TempDir::new("test", name)
}

/// `ptbench segments ARGS` parsed into its options.
fn segments_args(args: &[&str]) -> harness::sweep::SegmentsArgs {
    let cli = Cli::try_parse_from(["ptbench", "segments"].iter().chain(args).copied()).unwrap();
    match cli.command {
        Command::Segments(a) => a,
        other => panic!("parsed as {other:?}"),
    }
}

fn run(args: &[&str]) -> anyhow::Result<()> {
    let cli = Cli::try_parse_from(std::iter::once("ptbench").chain(args.iter().copied()))?;
    harness::cli::run(cli).map(|_| ())
}

#[test]
fn integrate_writes_round_trip_values() {
    let d = tmp("integrate");
    let inp = d.join("in.csv");
    std::fs::write(
        &inp,
        "sf,sb,l\n0.1,0.9,0.5\n# a comment\n0.3,0.3,2\n0.7,0.2,1e-9\n",
    )
    .unwrap();
    let out = d.join("out.csv");
    run(&[
        "integrate",
        "--tf",
        "smooth",
        "--method",
        "exact",
        "--segments",
        inp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    // How it was made first, as `#` lines (command, commit, machine, date, options).
    for key in [
        "# command: ",
        "# commit: ",
        "# machine: ",
        "# date: ",
        "# options: tf=smooth",
    ] {
        assert!(text.lines().any(|l| l.starts_with(key)), "{key} in {text}");
    }
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    assert_eq!(lines.next(), Some("sf,sb,l,r,g,b,a"));
    let tf = fits::tf::builtin("smooth").unwrap();
    for line in lines {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let e = fits::exact::integrate(&tf, v[0], v[1], v[2]).to_array();
        // Printed with round-trip precision: bit-identical after parsing.
        assert_eq!(&v[3..], &e[..], "{line}");
    }
}

/// An explicit `--l-max` is kept, even at the default's value 1: `render` and `integrate`
/// took `--l-max 1` for "not given" and replaced it with the scene's thickest segment
/// without a word (found trying `--l-max` as a user would). Left out, the tables cover the
/// input's thickest segment; given below it, a note says what the method does beyond it.
#[test]
fn explicit_l_max_is_kept_even_at_the_default_value() {
    let d = tmp("integrate-l-max");
    let inp = d.join("in.csv");
    std::fs::write(&inp, "sf,sb,l\n0.2,0.7,0.5\n0.6,0.1,2\n").unwrap();
    let rows = |name: &str, extra: &[&str]| -> Vec<String> {
        let o = d.join(name);
        let mut args = vec![
            "integrate",
            "--tf",
            "smooth",
            "--method",
            "poly2",
            "--segments",
            inp.to_str().unwrap(),
            "--out",
            o.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        run(&args).unwrap();
        // The data (the `#` lines say how each file was made, its date among them).
        std::fs::read_to_string(&o)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(String::from)
            .collect()
    };
    let left_out = rows("default.csv", &[]);
    let one = rows("one.csv", &["--l-max", "1"]);
    let two = rows("two.csv", &["--l-max", "2"]);
    assert_eq!(left_out, two, "left out, the tables cover l = 2");
    assert_ne!(one, two, "--l-max 1 is kept: the tables stop at l = 1");
    let options = std::fs::read_to_string(d.join("one.csv")).unwrap();
    assert!(options.contains("tables=poly2:l_max=1 "), "{options}");
    let desc = |m| fits::method_desc(m).unwrap();
    let note = |m, l| harness::options::beyond_l_max_note(desc(m), l, 2.0, "the thickest one");
    let n = note("poly2", 1.0).expect("a note for poly2 below the thickest segment");
    assert!(
        n.contains("--l-max 1 is below the thickest one (2)") && n.contains("extrapolated"),
        "{n}"
    );
    assert!(note("preint3d", 1.0).is_some_and(|n| n.contains("composed")));
    assert_eq!(note("poly2", 2.0), None, "nothing is beyond l_max");
    assert_eq!(
        note("stein", 1.0),
        None,
        "stein's table has no thickness range"
    );
}

/// `integrate --timing` times the integration alone: the CSV it writes is the one written
/// without it, and `time_method` gives positive, finite throughputs on one and on all
/// cores (no figure is asserted: speed is never a test).
#[test]
fn integrate_timing_reports_throughput_and_keeps_the_output() {
    let d = tmp("integrate-timing");
    let inp = d.join("in.csv");
    let rows: String = (0..500)
        .map(|i| {
            let u = (i as f64 * 0.618_033_988_75).fract();
            let v = (i as f64 * 0.414_213_562_37).fract();
            format!("{u},{v},{}\n", 2.0 * (i as f64 * 0.302_775_637_73).fract())
        })
        .collect();
    std::fs::write(&inp, format!("sf,sb,l\n{rows}")).unwrap();
    let (plain, timed) = (d.join("plain.csv"), d.join("timed.csv"));
    for (out, extra) in [(&plain, None), (&timed, Some("--timing"))] {
        let mut args = vec![
            "integrate",
            "--tf",
            "spiky",
            "--method",
            "stein,analytic",
            "--segments",
            inp.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        run(&args).unwrap();
    }
    // All but the `# date:` line, which may fall in another second.
    let undated = |p: &std::path::Path| -> Vec<String> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with("# date: "))
            .map(String::from)
            .collect()
    };
    assert_eq!(undated(&plain), undated(&timed));
    let tf = fits::tf::builtin("spiky").unwrap();
    let m = fits::Method::build("analytic", &tf, &fits::TableSpec::default()).unwrap();
    let segs: Vec<fits::Segment> = (0..300)
        .map(|i| fits::Segment {
            sf: (i as f32 * 0.618).fract(),
            sb: (i as f32 * 0.414).fract(),
            l: 0.01 * i as f32,
        })
        .collect();
    let t = harness::integrate::time_method(&m, &segs);
    assert!(t.one_core.is_finite() && t.one_core > 0.0, "{t:?}");
    assert!(t.all_cores.is_finite() && t.all_cores > 0.0, "{t:?}");
    assert!(t.runs >= 3 && t.threads >= 1, "{t:?}");
}

/// `integrate --render-path` writes the timed code's output: each method's
/// `integrate_batch` on the segments rounded to f32, bit for bit (f32 values, which the
/// f64 `integrate` of these segments is not).
#[test]
fn integrate_render_path_writes_the_batch_output() {
    use fits::SegmentMethod;
    let d = tmp("integrate-render-path");
    let inp = d.join("in.csv");
    let rows: Vec<[f64; 3]> = (0..200)
        .map(|i| {
            let u = (i as f64 * 0.618_033_988_75).fract();
            let v = (i as f64 * 0.414_213_562_37).fract();
            [u, v, 0.9 * (i as f64 * 0.302_775_637_73).fract()]
        })
        .collect();
    let text: String = rows
        .iter()
        .map(|r| format!("{},{},{}\n", r[0], r[1], r[2]))
        .collect();
    std::fs::write(&inp, format!("sf,sb,l\n{text}")).unwrap();
    let out = d.join("out.csv");
    let methods = ["stein", "poly2", "analytic"];
    run(&[
        "integrate",
        "--tf",
        "spiky",
        "--method",
        &methods.join(","),
        "--render-path",
        "--segments",
        inp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    let tf = fits::tf::builtin("spiky").unwrap();
    let segs = harness::integrate::f32_segments(&rows);
    let written = ptbench_tests::integrate_rows(&out);
    assert_eq!(written.len(), rows.len());
    let mut f64_path_differs = false;
    for (k, name) in methods.iter().enumerate() {
        // The default tables, as `integrate` builds them for segments no thicker than 1.
        let m = fits::Method::build(name, &tf, &fits::TableSpec::default()).unwrap();
        let mut want = vec![[0f32; 4]; segs.len()];
        m.integrate_batch(&segs, &mut want);
        for (i, w) in want.iter().enumerate() {
            let got = &written[i][3 + 4 * k..7 + 4 * k];
            let w: Vec<f64> = w.iter().map(|&x| x as f64).collect();
            assert_eq!(got, &w[..], "{name} row {i}");
            let r = rows[i];
            f64_path_differs |= m.integrate(r[0], r[1], r[2]).to_array()[..] != w[..];
        }
    }
    assert!(
        f64_path_differs,
        "the f64 path gave the batch's values: the test shows nothing"
    );
}

#[test]
fn integrate_several_methods_names_columns() {
    let d = tmp("integrate-multi");
    let inp = d.join("in.csv");
    std::fs::write(&inp, "sf,sb,l\n0.1,0.9,0.5\n").unwrap();
    let out = d.join("out.csv");
    run(&[
        "integrate",
        "--method",
        "exact,stein",
        "--segments",
        inp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(
        text.lines().find(|l| !l.starts_with('#')),
        Some("sf,sb,l,exact_r,exact_g,exact_b,exact_a,stein_r,stein_g,stein_b,stein_a")
    );
}

#[test]
fn integrate_malformed_rows_name_the_line() {
    let d = tmp("integrate-bad");
    let out = d.join("out.csv");
    let cases = [
        ("sf,sb,l\n0.1,0.2,0.3\n0.1,zz,0.3\n", ":3:", "sb = `zz`"),
        ("sf,sb,l\n0.1,0.2\n", ":2:", "3 fields"),
        ("sf,sb,x\n", ":1:", "header"),
        ("sf,sb,l\n0.1,0.2,-1\n", ":2:", "negative"),
        ("sf,sb,l\n0.1,inf,1\n", ":2:", "not finite"),
        ("", "empty", "header"),
    ];
    for (i, (text, line, what)) in cases.iter().enumerate() {
        let inp = d.join(format!("bad{i}.csv"));
        std::fs::write(&inp, text).unwrap();
        let e = run(&[
            "integrate",
            "--method",
            "exact",
            "--segments",
            inp.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains(&format!("bad{i}.csv")) && msg.contains(line) && msg.contains(what),
            "case {i}: {msg}"
        );
    }
    let e = run(&[
        "integrate",
        "--method",
        "stein",
        "--segments",
        "x.csv",
        "--out",
        "y.csv",
    ])
    .unwrap_err();
    assert!(format!("{e:#}").contains("x.csv"), "{e:#}");
    let inp = d.join("ok.csv");
    std::fs::write(&inp, "sf,sb,l\n0.1,0.2,0.3\n").unwrap();
    let e = run(&[
        "integrate",
        "--method",
        "nosuch",
        "--segments",
        inp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap_err();
    let msg = format!("{e:#}");
    assert!(msg.contains("nosuch") && msg.contains("analytic"), "{msg}");
    let e = run(&[
        "integrate",
        "--method",
        "vertex-linear",
        "--segments",
        inp.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap_err();
    assert!(format!("{e:#}").contains("ptbench render"), "{e:#}");
}

#[test]
fn absurd_options_are_refused() {
    for (args, what) in [
        (vec!["segments", "--l-max", "-1"], "--l-max"),
        (vec!["segments", "--table-size", "1"], "--table-size"),
        (vec!["segments", "--samples", "0"], "--samples"),
        (vec!["segments", "--precision", "u7"], "u7"),
        (vec!["segments", "--tf", "no-such-tf"], "no-such-tf"),
    ] {
        let e = run(&args).unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains(what), "{args:?}: {msg}");
    }
}

#[test]
fn segment_sweep_writes_csv_and_plots() {
    let d = tmp("sweep");
    let a = segments_args(&[
        "--tf",
        "spiky",
        "--methods",
        "exact,stein",
        "--samples",
        "400",
        "--timing-seconds",
        "0.01",
        "--quiet",
        "--out-dir",
        d.to_str().unwrap(),
    ]);
    let csv = harness::sweep::run(&a).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    for key in [
        "# command:",
        "# commit:",
        "# machine:",
        "# date:",
        "# options:",
    ] {
        assert!(text.contains(key), "provenance line {key} missing");
    }
    let rows = harness::sweep::read_csv(&csv).unwrap();
    let get = |label: &str, metric: &str| {
        rows.iter()
            .find(|r| {
                r.label == label && r.metric == metric && r.channel == "rgba" && r.tau_bin == "all"
            })
            .unwrap()
            .value
    };
    // The sweep measures the f32 render path: exact against itself differs only by the
    // rounding of its output to f32 (half an ulp of 1 is 2^-24 ≈ 6e-8).
    assert!(
        get("exact", "max_abs") <= F32_OUTPUT_ROUNDING,
        "exact against itself"
    );
    assert!(get("stein", "rmse") > 0.0);
    assert!(
        rows.iter()
            .any(|r| r.metric == "throughput_1core" && r.value > 0.0)
    );
    assert!(
        rows.iter().any(|r| r.tau_bin.starts_with('[')),
        "per-τ bins present"
    );
    for png in ["pareto.png", "error_vs_tau.png"] {
        let p = csv.parent().unwrap().join(png);
        let bytes = std::fs::read(&p).unwrap();
        assert!(
            bytes.starts_with(b"\x89PNG") && bytes.len() > 10_000,
            "{png}"
        );
    }
}

#[test]
fn list_names_everything() {
    let t = harness::list::list_text();
    for m in fits::METHODS {
        assert!(t.contains(m.name), "{}", m.name);
    }
    for n in fits::tf::builtin_names() {
        assert!(t.contains(n), "{n}");
    }
    for w in [
        "slice", "lsq", "cheb", "f16", "u12", "hw-u8", "doubling", "log", "MiB",
    ] {
        assert!(t.contains(w), "{w}");
    }
}

#[test]
fn compare_reports_metrics_and_writes_diff() {
    let Some(g) = ptbench_tests::shared_path("golden/cylinder_reference.exr") else {
        return;
    };
    let d = tmp("compare");
    let mut img = renderers::image::Image::read_exr(&g).unwrap();
    let k = img
        .coverage
        .as_ref()
        .unwrap()
        .iter()
        .position(|&c| c > 0.0)
        .unwrap();
    img.data[k][0] += 0.25;
    let a = d.join("a.exr");
    img.write_exr(&a, "perturbed").unwrap();
    let (m, diff) = harness::compare::compare_files(&a, &g, None, None).unwrap();
    assert!((m.max_abs - 0.25).abs() < 1e-6, "{m:?}");
    assert!(m.covered_pixels > 1000);
    assert!(std::fs::read(diff).unwrap().starts_with(b"\x89PNG"));
    run(&["compare", a.to_str().unwrap(), g.to_str().unwrap(), "--csv"]).unwrap();
    let e = run(&["compare", "nope.exr", g.to_str().unwrap()]).unwrap_err();
    assert!(format!("{e:#}").contains("nope.exr"), "{e:#}");
}

/// `ptbench compare`'s metrics cannot see −0 against +0; its bits line does.
#[test]
fn compare_counts_bit_differences_signed_zeros_apart() {
    use renderers::image::BitDiff;
    let a = renderers::image::Image::new(4, 3);
    assert_eq!(BitDiff::of(&a, &a.clone()), BitDiff::default());
    assert!(BitDiff::of(&a, &a).describe().contains("identical"));
    let mut b = a.clone();
    b.data[1][2] = -0.0;
    b.data[5][0] = 1e-30;
    let d = BitDiff::of(&a, &b);
    assert_eq!(
        (d.pixels, d.signed_zero_only, d.coverage),
        (2, 1, 0),
        "{d:?}"
    );
    let mut c = a.clone();
    c.coverage = Some(vec![1.0; 12]);
    assert_eq!(
        BitDiff::of(&a, &c).coverage,
        12,
        "coverage only in one image"
    );
    assert!(BitDiff::of(&a, &b).describe().contains("2 pixels differ"));
}

#[test]
fn sweep_reports_build_error_against_direct() {
    let d = tmp("sweep-build");
    let a = segments_args(&[
        "--tf",
        "smooth",
        "--methods",
        "poly2,preint3d",
        "--build",
        "doubling",
        "--table-size",
        "17",
        "--l-slices",
        "8",
        "--samples",
        "300",
        "--timing-seconds",
        "0.01",
        "--quiet",
        "--no-plots",
        "--out-dir",
        d.to_str().unwrap(),
    ]);
    let rows = harness::sweep::read_csv(&harness::sweep::run(&a).unwrap()).unwrap();
    for label in ["poly2-slice-f32-doubling", "preint3d-f32-doubling"] {
        let e = rows
            .iter()
            .find(|r| r.label == label && r.metric == "build_error_max_vs_direct")
            .unwrap_or_else(|| panic!("{label}"));
        // Doubling composes slices exactly where midpoints fall on the grid and interpolates
        // elsewhere: a small but non-zero error (tests/tables_build.rs bounds it).
        assert!(e.value > 0.0 && e.value < 0.05, "{label}: {}", e.value);
    }
}

#[test]
fn render_command_writes_image_stats_and_compares() {
    let d = tmp("render");
    let r = d.join("ref.exr");
    let o = d.join("pt.exr");
    let common = ["--mesh", "prototype", "--tf", "smooth", "--size", "64x48"];
    let mut args = vec!["reference"];
    args.extend(common);
    args.extend(["--out", r.to_str().unwrap(), "--no-cache"]);
    run(&args).unwrap();
    let mut args = vec!["render"];
    args.extend(common);
    args.extend([
        "--method",
        "poly2",
        "--sort",
        "mpvo",
        "--out",
        o.to_str().unwrap(),
        "--against",
        r.to_str().unwrap(),
    ]);
    let png = d.join("pt.png");
    args.extend([
        "--csv",
        "--compare-sorts",
        "--timing",
        "1",
        "--png",
        png.to_str().unwrap(),
    ]);
    run(&args).unwrap();
    let img = renderers::image::Image::read_exr(&o).unwrap();
    assert_eq!((img.width, img.height), (64, 48));
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("pt.json")).unwrap()).unwrap();
    for key in [
        "skipped_invisible",
        "skipped_offscreen",
        "fragments",
        "sort_ms",
        "raster_integration_ms",
        "camera",
        "commit",
    ] {
        assert!(
            stats.get(key).is_some(),
            "{key} missing from the render record"
        );
    }
    assert!(stats["fragments"].as_u64().unwrap() > 0);
    assert!(d.join("pt.diff.png").exists() && d.join("pt.png").exists());
    let e = run(&[
        "render",
        "--mesh",
        "prototype",
        "--method",
        "nosuch",
        "--out",
        o.to_str().unwrap(),
    ])
    .unwrap_err();
    assert!(format!("{e:#}").contains("nosuch"), "{e:#}");
    let e = run(&[
        "render",
        "--mesh",
        "prototype",
        "--size",
        "0x10",
        "--out",
        o.to_str().unwrap(),
    ])
    .unwrap_err();
    assert!(format!("{e:#}").contains("0x10"), "{e:#}");
}

/// Result files name the commit that the binary was built from, wherever ptbench runs: it
/// ran `git` in the working folder, which gave `unknown` outside the checkout and another
/// repository's commit inside one.
#[test]
fn provenance_names_the_commit_the_binary_was_built_from() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap();
    let head = std::process::Command::new("git")
        .arg("-C")
        .arg(root)
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    let Some(head) = head else {
        eprintln!(
            "SKIPPED: {} is not a git checkout (or no git)",
            root.display()
        );
        return;
    };
    let c = harness::provenance::Provenance::capture().commit;
    assert!(
        c == head || c == format!("{head}-dirty"),
        "{c} against HEAD {head}"
    );
}

/// The RGB8 pixels of a PNG that ptbench wrote, with its width.
fn png_pixels(path: &std::path::Path) -> (usize, Vec<[u8; 3]>) {
    let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    let px = buf[..info.buffer_size()]
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (info.width as usize, px)
}

/// `render --png` and `reference --png` of one scene composite over the same background
/// (white by default, as `run`'s PNGs and the sweeps' panels): `reference` drew over black
/// and `render` over white, so the two PNGs looked unlike side by side. A corner pixel is
/// off the mesh; the covered pixels agree to within the method's error.
#[test]
fn render_and_reference_pngs_share_their_background() {
    let d = tmp("png_background");
    let common = [
        "--mesh",
        "prototype:400",
        "--tf",
        "smooth",
        "--size",
        "40x30",
    ];
    let (r, rp, o, op) = (
        d.join("ref.exr"),
        d.join("ref.png"),
        d.join("pt.exr"),
        d.join("pt.png"),
    );
    let mut args = vec!["reference", "--no-cache", "--out", r.to_str().unwrap()];
    args.extend(common);
    args.extend(["--png", rp.to_str().unwrap()]);
    run(&args).unwrap();
    let mut args = vec!["render", "--out", o.to_str().unwrap()];
    args.extend(common);
    args.extend(["--png", op.to_str().unwrap()]);
    run(&args).unwrap();
    let ((w, ref_px), (_, pt_px)) = (png_pixels(&rp), png_pixels(&op));
    assert_eq!(ref_px[0], [255, 255, 255], "reference's corner");
    assert_eq!(pt_px[0], [255, 255, 255], "render's corner");
    let centre = (30 / 2) * w + 40 / 2;
    assert_ne!(
        ref_px[centre],
        [255, 255, 255],
        "the mesh covers the centre"
    );
    let worst = ref_px
        .iter()
        .zip(&pt_px)
        .flat_map(|(a, b)| (0..3).map(move |c| a[c].abs_diff(b[c])))
        .max()
        .unwrap();
    // poly2 against the ray caster on the default tables: well under 1 % a channel
    // (RMSE 5e-5, max 2e-3 at 160x120), so a PNG level or two where edges round apart.
    assert!(
        worst <= 3,
        "render and reference PNGs differ by {worst} levels"
    );
    // An explicit --background is honoured by both.
    let rp2 = d.join("ref_black.png");
    let mut args = vec!["reference", "--no-cache", "--out", r.to_str().unwrap()];
    args.extend(common);
    args.extend(["--png", rp2.to_str().unwrap(), "--background", "0,0,0"]);
    run(&args).unwrap();
    assert_eq!(png_pixels(&rp2).1[0], [0, 0, 0]);
}

/// `run --quick` kept its own 2000 samples and 48x36 images over an explicit `--samples`
/// or `--image-size`, silently; they are now kept (and `--image-size` with `--no-images`,
/// where it has no image sweep to size, is refused: `docs/BAD_INPUT.md`).
#[test]
fn run_quick_keeps_explicit_samples_and_image_size() {
    let d = tmp("run_quick_options");
    run(&[
        "run",
        "--quick",
        "--quiet",
        "--tfs",
        "smooth",
        "--samples",
        "100",
        "--no-sizes",
        "--image-size",
        "40x30",
        "--out-dir",
        d.to_str().unwrap(),
    ])
    .unwrap();
    let rows = harness::sweep::read_csv(&d.join("segments/smooth/segments.csv")).unwrap();
    assert!(!rows.is_empty());
    for r in rows.iter().filter(|r| r.tau_bin == "all") {
        assert_eq!(r.samples, 100, "{}", r.label);
    }
    let images = harness::sweep_run::read_rows(&d.join("sweeps/default.csv")).unwrap();
    assert!(!images.is_empty());
    for r in &images {
        assert_eq!(r.size, "40x30", "{}", r.label);
    }
}

/// An orthographic eye far away, but within `MAX_EYE_DISTANCE_RADII` of the mesh, gives the
/// image of a near one (from 10¹⁶ radii both renderers gave an empty image; that is now
/// refused: `docs/BAD_INPUT.md`).
#[test]
fn a_far_orthographic_eye_within_the_limit_sees_the_mesh() {
    let d = tmp("far_eye");
    let radius = 3f64.sqrt(); // prototype's bounds are [-1, 1]³
    let render = |k: f64, name: &str| {
        let (o, e) = (d.join(name), format!("{k},{k},{k}"));
        run(&[
            "render",
            "--mesh",
            "prototype:400",
            "--size",
            "40x30",
            "--eye",
            &e,
            "--look",
            "0,0,0",
            "--ortho-height",
            "4",
            "--out",
            o.to_str().unwrap(),
        ])
        .unwrap();
        renderers::image::Image::read_exr(&o).unwrap()
    };
    let near = render(1e3, "near.exr");
    let far_k = 0.5 * harness::camera_args::MAX_EYE_DISTANCE_RADII * radius / 3f64.sqrt();
    let far = render(far_k, "far.exr");
    let m = renderers::image::compare(&far, &near, ("far", "near"), None).unwrap();
    assert!(m.covered_pixels > 100, "{} covered", m.covered_pixels);
    // Measured 2.35e-6 RMSE for both eyes against the ray caster; between themselves the
    // rounding of the eye's position moves edges by far less than a pixel.
    assert!(
        m.rmse < 1e-4,
        "far eye RMSE {} against the near one",
        m.rmse
    );
}

/// `run --curate` copies what the claims report was computed from, so the curated folder
/// gives the same verdicts again: it lacked `claims/measurements.csv` (listed under the
/// report's Inputs, linked by no report), and `claims --results results/curated` turned
/// claims 2, 5 and 8–10 into "not measured".
#[test]
fn curated_results_give_the_same_claims_again() {
    let d = tmp("curate");
    run(&[
        "run",
        "--quick",
        "--quiet",
        "--tfs",
        "smooth",
        "--no-sizes",
        "--curate",
        "--out-dir",
        d.to_str().unwrap(),
    ])
    .unwrap();
    let again = d.join("again.md");
    run(&[
        "claims",
        "--results",
        d.join("curated").to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ])
    .unwrap();
    let verdicts = |p: &std::path::Path| -> Vec<String> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .filter(|l| l.starts_with("- **Verdict:"))
            .map(String::from)
            .collect()
    };
    let (first, second) = (verdicts(&d.join("curated/CLAIMS.md")), verdicts(&again));
    assert_eq!(first.len(), 11);
    assert_eq!(first, second);
    assert!(d.join("curated/claims/measurements.csv").is_file());
}

/// `ptbench claims` without `--out` wrote `<results>/CLAIMS.md`, the tracked curated report
/// of `results/curated/` too (`claims --results results/curated --set …` replaced it with
/// other thresholds' verdicts). A curated (folder `curated`) or git-tracked report is now
/// replaced only with `--force`; a plain results folder's report still is by default.
#[test]
fn claims_never_replaces_a_curated_report_without_force() {
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let tracked = repo.join("results/curated/CLAIMS.md");
    let before = std::fs::read(&tracked).unwrap();
    let curated = repo.join("results/curated");
    let err = run(&["claims", "--results", curated.to_str().unwrap()]).unwrap_err();
    let msg = format!("{err:#}");
    assert!(msg.contains("CLAIMS.md is the curated report"), "{msg}");
    assert!(
        msg.contains("--out FILE.md") && msg.contains("--force"),
        "{msg}"
    );
    assert_eq!(
        std::fs::read(&tracked).unwrap(),
        before,
        "the tracked report changed"
    );

    let d = tmp("claims_curated");
    let measurements = repo.join("results/curated/claims/measurements.csv");
    for folder in ["curated", "plain"] {
        std::fs::create_dir_all(d.join(folder).join("claims")).unwrap();
        std::fs::copy(
            &measurements,
            d.join(folder).join("claims/measurements.csv"),
        )
        .unwrap();
        std::fs::write(d.join(folder).join("CLAIMS.md"), "old report\n").unwrap();
    }
    let cur = d.join("curated");
    // `ptbench claims --results <cur>` with `extra`.
    let claims = |extra: &[&str]| {
        let mut a = vec!["claims", "--results", cur.to_str().unwrap()];
        a.extend(extra);
        run(&a)
    };
    let curated_refused = |err: anyhow::Error| {
        assert!(
            format!("{err:#}").contains("is the curated report"),
            "{err:#}"
        )
    };
    curated_refused(claims(&[]).unwrap_err());
    // Named explicitly with --out, still refused: --force is the one way to replace it.
    let out = cur.join("CLAIMS.md");
    curated_refused(claims(&["--out", out.to_str().unwrap()]).unwrap_err());
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "old report\n");
    // Elsewhere, and with --force.
    let beside = d.join("beside.md");
    claims(&["--out", beside.to_str().unwrap()]).unwrap();
    let is_report = |p: &std::path::Path| {
        assert!(
            std::fs::read_to_string(p).unwrap().starts_with("# Claims"),
            "{}",
            p.display()
        )
    };
    is_report(&beside);
    claims(&["--force"]).unwrap();
    is_report(&out);
    // A plain results folder (what `ptbench run` writes) keeps the default.
    let plain = d.join("plain");
    run(&["claims", "--results", plain.to_str().unwrap()]).unwrap();
    is_report(&plain.join("CLAIMS.md"));
}

/// A cached reference whose header declares 100000×100000 pixels (a damaged cache file) was
/// read in full, and the read aborted allocating 40 GB a channel; it is now ray-cast again
/// (its header is read first and does not declare the camera's size).
#[test]
fn a_damaged_cached_reference_is_ray_cast_again() {
    let d = tmp("cache_huge");
    let cache = d.join("cache");
    let out = d.join("r.exr");
    let args = |o: &std::path::Path| {
        vec![
            "reference".to_string(),
            "--mesh".into(),
            "prototype:400".into(),
            "--size".into(),
            "40x30".into(),
            "--cache-dir".into(),
            cache.to_str().unwrap().into(),
            "--out".into(),
            o.to_str().unwrap().into(),
        ]
    };
    let run_s = |a: Vec<String>| {
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        run(&a)
    };
    run_s(args(&out)).unwrap();
    let first = renderers::image::Image::read_exr(&out).unwrap();
    let cached: Vec<_> = std::fs::read_dir(&cache)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "exr"))
        .collect();
    assert_eq!(cached.len(), 1);
    let mut b = std::fs::read(&cached[0]).unwrap();
    let mut patch = |key: &[u8], v: &[i32]| {
        let i = b.windows(key.len()).position(|w| w == key).unwrap() + key.len() + 4;
        let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
        b[i..i + bytes.len()].copy_from_slice(&bytes);
    };
    patch(b"tiles\0tiledesc\0", &[100000, 100000]);
    patch(b"dataWindow\0box2i\0", &[0, 0, 99999, 99999]);
    std::fs::write(&cached[0], b).unwrap();
    let again = d.join("again.exr");
    run_s(args(&again)).unwrap();
    assert_eq!(renderers::image::Image::read_exr(&again).unwrap(), first);
}

/// Each word of the `# command:` line reads back in a shell as it was typed: a path with a
/// space was written unquoted (`--out o ü.exr`), a line break ended the `#` line inside a
/// CSV's header, and an argument that is not UTF-8 (`--out $'\\xff.csv'`) panicked
/// (`std::env::args`).
#[test]
fn command_words_read_back_as_typed() {
    use harness::provenance::shell_word;
    use std::ffi::OsStr;
    let w = |s: &str| shell_word(OsStr::new(s));
    assert_eq!(w("--out"), "--out");
    assert_eq!(w("results/x.csv"), "results/x.csv");
    assert_eq!(w("--eye=-13.5,24"), "--eye=-13.5,24");
    assert_eq!(w("ünï.exr"), "ünï.exr");
    assert_eq!(w("o ü.exr"), "'o ü.exr'");
    assert_eq!(w("it's"), "'it'\\''s'");
    assert_eq!(w(""), "''");
    assert_eq!(w("$HOME"), "'$HOME'");
    assert_eq!(w("a\nb.csv"), "$'a\\nb.csv'");
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        assert_eq!(shell_word(OsStr::from_bytes(b"\xff.csv")), "$'\\xff.csv'");
    }
}

/// Characters beyond ASCII were dropped from an image's header comment (`--out ünï.exr`
/// recorded as `--out n.exr`); they are escaped, and ASCII stays as it is.
#[test]
fn image_header_comments_keep_every_character() {
    let d = tmp("exr_comment");
    let p = d.join("c.exr");
    let img = renderers::image::Image::new(2, 1);
    img.write_exr(&p, "--out a b.exr --out ünï.exr\n").unwrap();
    assert_eq!(
        renderers::image::Image::read_exr_comment(&p)
            .unwrap()
            .unwrap(),
        "--out a b.exr --out \\u{fc}n\\u{ef}.exr\\u{a}"
    );
}

/// `render --method vertex-linear --interp perspective` was taken without a word (and
/// recorded in the image's header); vertex-linear does not interpolate fragments (the two
/// images are identical), and a note now says so.
#[test]
fn vertex_linear_names_the_interpolation_it_ignores() {
    use harness::render_cmd::{InterpArg, interp_note};
    let vl = fits::method_desc("vertex-linear").unwrap();
    let n = interp_note(vl, InterpArg::Perspective).unwrap();
    assert!(
        n.contains("vertex-linear does not use --interp perspective"),
        "{n}"
    );
    assert_eq!(interp_note(vl, InterpArg::Screen), None);
    let poly2 = fits::method_desc("poly2").unwrap();
    assert_eq!(interp_note(poly2, InterpArg::Perspective), None);
}
