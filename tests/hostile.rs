//! Issue 9: hostile input and the defects found by trying ptbench as a new user would;
//! each defect is a test here (the segment-level ones are in `segment_exact` and
//! `tables_outside`).

use clap::Parser;
use harness::cli::Cli;

fn tmp(name: &str) -> ptbench_tests::TempDir {
    ptbench_tests::TempDir::new("hostile", name)
}

fn run(args: &[&str]) -> anyhow::Result<()> {
    let cli = Cli::try_parse_from(std::iter::once("ptbench").chain(args.iter().copied()))?;
    harness::cli::run(cli).map(|_| ())
}

#[test]
fn data_beyond_the_tf_knots_gets_a_note() {
    let tf = fits::tf::builtin("smooth").unwrap(); // knots on [0, 1]
    let note = harness::options::scalar_range_note(&tf, "the mesh's", 0.0, 4.0)
        .expect("scalars 0–4 exceed [0, 1]");
    assert!(note.contains("[0, 4]") && note.contains("smooth"), "{note}");
    assert!(harness::options::scalar_range_note(&tf, "x", -0.5, 0.5).is_some());
    assert!(harness::options::scalar_range_note(&tf, "x", 0.0, 1.0).is_none());
    assert!(harness::options::scalar_range_note(&tf, "x", 0.2, 0.7).is_none());
}

/// `ptbench render ARGS` parsed into its options.
fn render_args(args: &[&str]) -> harness::render_cmd::RenderArgs {
    let cli = Cli::try_parse_from(["ptbench", "render"].iter().chain(args).copied())
        .unwrap_or_else(|e| panic!("{args:?}: {e}"));
    match cli.command {
        harness::cli::Command::Render(a) => *a,
        other => panic!("parsed as {other:?}"),
    }
}

#[test]
fn every_numeric_option_takes_negative_values_with_a_space() {
    let a = render_args(&[
        "--eye",
        "-13.5,-24,23",
        "--look",
        "-1,-2,-3",
        "--up",
        "-0.2,0,1",
        "--fov",
        "-3",
    ]);
    assert_eq!(a.camera.eye, Some(glam::DVec3::new(-13.5, -24.0, 23.0)));
    assert_eq!(a.camera.look, Some(glam::DVec3::new(-1.0, -2.0, -3.0)));
    assert_eq!(a.camera.up, Some(glam::DVec3::new(-0.2, 0.0, 1.0)));
    assert_eq!(a.camera.fov, Some(-3.0));
    let a = render_args(&[
        "--ortho-height",
        "-2",
        "--extinction-scale",
        "-1",
        "--l-max",
        "-1",
    ]);
    assert_eq!(a.camera.ortho_height, Some(-2.0));
    assert_eq!(a.tf.extinction_scale, Some(-1.0));
    assert_eq!(a.table.l_max, Some(-1.0));
    let a = render_args(&["--azimuth", "-60", "--elevation", "-5", "--distance", "-4"]);
    assert_eq!(
        (a.camera.azimuth, a.camera.elevation, a.camera.distance),
        (Some(-60.0), Some(-5.0), Some(-4.0))
    );
    // Parsed, then refused with a message that names the option (not "unexpected '-1'").
    let bounds = renderers::mesh::Aabb {
        min: [0.0; 3],
        max: [1.0; 3],
    };
    let e = render_args(&["--fov", "-3"])
        .camera
        .camera(bounds)
        .unwrap_err();
    assert!(format!("{e:#}").contains("--fov -3"), "{e:#}");
    let e = render_args(&["--distance", "-4"])
        .camera
        .camera(bounds)
        .unwrap_err();
    assert!(format!("{e:#}").contains("-4"), "{e:#}");
}

#[test]
fn the_printed_camera_line_pasted_back_gives_the_same_camera() {
    let bounds = renderers::mesh::Aabb {
        min: [-1.3, 0.2, -7.0],
        max: [2.9, 4.1, 0.5],
    };
    let cases: &[&[&str]] = &[
        &[],
        &[
            "--azimuth",
            "-37.3",
            "--elevation",
            "61",
            "--size",
            "320x200",
        ],
        &["--azimuth", "12", "--elevation", "90", "--fov", "40"],
        &[
            "--eye",
            "-13.5,-24,23",
            "--up",
            "-0.2,0.1,1",
            "--fov",
            "33.3",
        ],
        &[
            "--eye",
            "3,-4,5",
            "--look",
            "0.1,-0.2,0.3",
            "--ortho-height",
            "2.5",
        ],
        &["--look", "-1,-1,-1", "--distance", "7"],
    ];
    for args in cases {
        let cam = render_args(args).camera.camera(bounds).unwrap();
        let line = cam.describe();
        let pasted: Vec<&str> = line.split_whitespace().collect();
        let again = render_args(&pasted).camera.camera(bounds).unwrap();
        assert_eq!(cam, again, "{args:?} → `{line}`");
        // And the line names the point given, not eye + forward.
        if let Some(i) = args.iter().position(|a| *a == "--look") {
            assert!(line.contains(&format!("--look {}", args[i + 1])), "{line}");
        }
    }
}

/// The camera line that `render` prints, pasted, renders the same image bit for bit.
#[test]
fn the_pasted_camera_line_reproduces_the_image() {
    let d = tmp("camera-line");
    let (a, b) = (d.join("a.exr"), d.join("b.exr"));
    let first = [
        "render",
        "--mesh",
        "prototype:200",
        "--method",
        "stein",
        "--size",
        "40x30",
        "--azimuth",
        "-75",
        "--elevation",
        "-20",
        "--fov",
        "35",
    ];
    let mut args: Vec<&str> = first.to_vec();
    let a_s = a.to_str().unwrap();
    args.extend(["--out", a_s]);
    run(&args).unwrap();
    let parsed = render_args(&first[1..]);
    let bounds = parsed.mesh.load().unwrap().bounds();
    let cam = parsed.camera.camera(bounds).unwrap();
    let line = cam.describe();
    let mut args: Vec<&str> = vec!["render", "--mesh", "prototype:200", "--method", "stein"];
    args.extend(line.split_whitespace());
    let b_s = b.to_str().unwrap();
    args.extend(["--out", b_s]);
    run(&args).unwrap();
    let (ia, ib) = (
        renderers::image::Image::read_exr(&a).unwrap(),
        renderers::image::Image::read_exr(&b).unwrap(),
    );
    assert_eq!((ia.width, ia.height), (ib.width, ib.height));
    assert_eq!(ia.data.len(), ib.data.len());
    let same = ia.data.iter().zip(&ib.data).all(|(p, q)| {
        p.iter()
            .zip(q.iter())
            .all(|(x, y)| x.to_bits() == y.to_bits())
    });
    assert!(same, "`{line}` gives another image");
}

#[test]
fn a_failed_write_leaves_the_previous_file_and_no_temporary() {
    let d = tmp("failed-write");
    let p = d.join("out.csv");
    std::fs::write(&p, "old").unwrap();
    let e = renderers::output::write_file(&p, |w| {
        use std::io::Write;
        w.write_all(b"new, half written")?;
        Err("simulated failure (a full disk)".into())
    })
    .unwrap_err();
    assert!(
        e.to_string().contains("out.csv") && e.to_string().contains("simulated"),
        "{e}"
    );
    assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
    let left: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 1, "temporary files left: {left:?}");
    // A complete write replaces it.
    renderers::output::write_bytes(&p, b"new").unwrap();
    assert_eq!(std::fs::read_to_string(&p).unwrap(), "new");
    // A folder is refused by name.
    let e = renderers::output::write_bytes(&d, b"x").unwrap_err();
    assert!(e.to_string().contains("is a folder"), "{e}");
}

#[cfg(unix)]
#[test]
fn a_device_output_is_written_into_and_never_removed() {
    use std::os::unix::fs::FileTypeExt;
    let null = std::path::Path::new("/dev/null");
    if !null.exists() {
        eprintln!("skipped: no /dev/null");
        return;
    }
    let _ = renderers::output::write_file(null, |_| Err("simulated failure".into()));
    assert!(
        std::fs::metadata(null)
            .unwrap()
            .file_type()
            .is_char_device()
    );
    renderers::output::write_bytes(null, b"discarded").unwrap();
    assert!(
        std::fs::metadata(null)
            .unwrap()
            .file_type()
            .is_char_device()
    );
}

#[test]
fn an_output_that_is_an_input_or_another_output_is_refused() {
    let d = tmp("same-file");
    let r = d.join("R.exr");
    let rs = r.to_str().unwrap();
    let base = [
        "render",
        "--mesh",
        "prototype:200",
        "--method",
        "stein",
        "--size",
        "16x12",
    ];
    let with = |extra: &[&str]| {
        let mut v: Vec<&str> = base.to_vec();
        v.extend(extra);
        run(&v)
    };
    with(&["--out", rs]).unwrap();
    let before = std::fs::read(&r).unwrap();
    // The reference itself, spelled two ways.
    let dotted = format!("{}/./R.exr", d.display());
    for against in [rs, dotted.as_str()] {
        let e = with(&["--out", rs, "--against", against]).unwrap_err();
        assert!(format!("{e:#}").contains("--against"), "{e:#}");
    }
    assert_eq!(
        std::fs::read(&r).unwrap(),
        before,
        "the reference was rewritten"
    );
    // The sidecar record, the PNG and the extension.
    let js = d.join("R.json");
    // (Refused by its extension now: `--out` must end in .exr, so its record never is it.)
    let e = with(&["--out", js.to_str().unwrap()]).unwrap_err();
    assert!(
        format!("{e:#}").contains("give a name ending in .exr"),
        "{e:#}"
    );
    let e = with(&["--out", rs, "--png", rs]).unwrap_err();
    assert!(format!("{e:#}").contains("--png"), "{e:#}");
    let png = d.join("x.png");
    let e = with(&["--out", png.to_str().unwrap()]).unwrap_err();
    assert!(format!("{e:#}").contains("--png X.png"), "{e:#}");
    assert!(!png.exists());
    // integrate: --out over --segments.
    let csv = d.join("s.csv");
    std::fs::write(&csv, "sf,sb,l\n0.1,0.2,0.3\n").unwrap();
    let cs = csv.to_str().unwrap();
    let e = run(&[
        "integrate",
        "--method",
        "exact",
        "--segments",
        cs,
        "--out",
        cs,
    ])
    .unwrap_err();
    assert!(format!("{e:#}").contains("--segments"), "{e:#}");
    assert_eq!(
        std::fs::read_to_string(&csv).unwrap(),
        "sf,sb,l\n0.1,0.2,0.3\n"
    );
    // compare: the diff image over an input.
    let e = run(&["compare", rs, rs, "--diff", rs]).unwrap_err();
    assert!(format!("{e:#}").contains("--diff"), "{e:#}");
}

/// `analytic` against `exact` on the stress draw's f64 inputs (lengths to 1e-300 and
/// subnormals, depths to 1e303, scalars far outside the knots), absolute per channel.
/// Measured worst in this test: 5.6e-16 (30 000 segments, one in 20 to `exact`); ×100.
const STRESS_ANALYTIC_VS_EXACT_F64: f64 = 5.6e-14;

/// `ptbench stress` at a size for the test suite (seconds): every configuration on every
/// TF, no NaN, no ∞, no α outside [0, 1], no colour above α; `analytic` and `exact`
/// agree on the f64 inputs over the whole range; the worst inputs replay.
#[test]
fn stress_finds_no_failure_and_its_worst_inputs_replay() {
    let d = tmp("stress");
    let out = d.join("stress");
    let summary = d.join("STRESS.md");
    let cli = Cli::try_parse_from([
        "ptbench",
        "stress",
        "--segments",
        "3e4", // counts may be written in exponent notation (issue 9)
        "--exact-every",
        "20",
        "--table-size",
        "16",
        "--l-slices",
        "4",
        "--precision",
        "f32,u8",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--summary",
        summary.to_str().unwrap(),
    ])
    .unwrap();
    let harness::cli::Command::Stress(a) = cli.command else {
        panic!("parsed as another command")
    };
    let rows = harness::stress::stress(&a).unwrap();
    // 2 f64 paths, analytic and stein once, 5 poly + preint3d + partial + adaptive at 2
    // precisions.
    assert_eq!(rows.len(), 2 + 2 + 8 * 2, "{rows:#?}");
    for r in &rows {
        assert_eq!(
            r.failures, [0; 4],
            "{}: NaN, inf, alpha, colour: {r:?}",
            r.label
        );
        assert!(r.segments > 0, "{r:?}");
        assert_eq!(r.unconverged, 0, "{r:?}");
    }
    for r in rows.iter().filter(|r| r.label.ends_with("-f64")) {
        let m = r.max_vs_analytic.max(r.max_vs_exact);
        eprintln!("{}: analytic vs exact worst {m:.3e}", r.label);
        assert!(m <= STRESS_ANALYTIC_VS_EXACT_F64, "{}: {m:e}", r.label);
    }
    let md = std::fs::read_to_string(&summary).unwrap();
    assert!(
        md.contains("| poly2-u8 |") && md.contains("| exact-f64 |"),
        "{md}"
    );
    // The worst inputs of a TF replay through `integrate`.
    let csv = out.join("worst-stress-huge.csv");
    let json = out.join("stress-huge.json");
    let replay = d.join("replay.csv");
    run(&[
        "integrate",
        "--tf",
        json.to_str().unwrap(),
        "--method",
        "analytic,exact",
        "--segments",
        csv.to_str().unwrap(),
        "--out",
        replay.to_str().unwrap(),
    ])
    .unwrap();
    assert!(
        !ptbench_tests::integrate_rows(&replay).is_empty(),
        "nothing replayed"
    );
    // The replay line the file gives reproduces the errors it records: it names the tables
    // stress built (without `--l-max`, `integrate` built them to the thickest input, and a
    // worst error of 0.83 replayed as 4e-3).
    let text = std::fs::read_to_string(&csv).unwrap();
    let line = text.lines().nth(1).unwrap();
    assert!(
        line.contains("--l-max 1.0 --table-size 16 --l-slices 4 --render-path"),
        "{line}"
    );
    let cmd: Vec<String> = line
        .trim_start_matches("# ptbench ")
        .replace("<method>", "poly2")
        .replace("[--precision P]", "--precision f32")
        .replace("OUT.csv", replay.to_str().unwrap())
        .split(' ')
        .map(String::from)
        .collect();
    run(&cmd.iter().map(String::as_str).collect::<Vec<_>>()).unwrap();
    let replayed = ptbench_tests::integrate_rows(&replay);
    let (mut label, mut row, mut checked) = (String::new(), 0, 0);
    for l in text.lines().skip(3) {
        if let Some(c) = l.strip_prefix("# ") {
            label = c.to_string();
            continue;
        }
        if let Some(e) = label.strip_prefix("poly2-f32: error vs analytic ") {
            let want: f64 = e.parse().unwrap();
            let v = &replayed[row];
            let got = (0..4)
                .map(|c| (v[3 + c] - v[11 + c]).abs())
                .fold(0.0, f64::max);
            // The record's 4 digits, and the f32 rounding of both outputs (2 × 2^-24).
            assert!(
                (got - want).abs() <= 1e-3 * want + 1.2e-7,
                "row {row}: replayed error {got:e}, recorded {want:e}"
            );
            checked += 1;
        }
        row += 1;
    }
    assert!(checked > 0, "no poly2-f32 row in {text}");
}

#[test]
fn a_missing_data_dir_and_too_many_blend_steps_are_refused_by_name() {
    let e = run(&[
        "mesh-info",
        "prototype:100",
        "--data-dir",
        "/nonexistent-ptbench",
    ])
    .unwrap_err();
    assert!(
        format!("{e:#}").contains("--data-dir /nonexistent-ptbench"),
        "{e:#}"
    );
    // The CLI's limit is the builder's (it accepted 1e6 and the builder then refused).
    let max = fits::tables::slices::MAX_BLEND_STEPS;
    let over = (max + 1).to_string();
    let d = tmp("blend");
    let csv = d.join("s.csv");
    std::fs::write(&csv, "sf,sb,l\n0.1,0.2,0.3\n").unwrap();
    let out = d.join("o.csv");
    let e = run(&[
        "integrate",
        "--method",
        "poly2",
        "--build",
        "hw-u8",
        "--blend-steps",
        &over,
        "--segments",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap_err();
    assert!(format!("{e:#}").contains(&format!("1..={max}")), "{e:#}");
}

#[test]
fn allocations_are_checked_against_the_memory_budget_first() {
    use harness::memory::parse_bytes;
    assert_eq!(parse_bytes("512M").unwrap(), 512 << 20);
    assert_eq!(parse_bytes("8G").unwrap(), 8 << 30);
    assert_eq!(parse_bytes("1.5e9").unwrap(), 1_500_000_000);
    assert!(parse_bytes("-1").is_err() && parse_bytes("3Q").is_err());
    let d = tmp("memory");
    let out = d.join("big.exr");
    // A 4096² image takes about 1 GiB here: refused under a 100 MiB budget, before rendering.
    let e = run(&[
        "render",
        "--mesh",
        "prototype:200",
        "--size",
        "4096x4096",
        "--max-memory",
        "100M",
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap_err();
    let msg = format!("{e:#}");
    assert!(msg.contains("4096x4096") && msg.contains("bytes"), "{msg}");
    assert!(!out.exists());
    // The 1024² × 1024 3D table (64 GiB) that once aborted the process.
    let csv = d.join("s.csv");
    std::fs::write(&csv, "sf,sb,l\n0.1,0.2,0.3\n").unwrap();
    let o = d.join("o.csv");
    let e = run(&[
        "integrate",
        "--method",
        "preint3d",
        "--table-size",
        "1024",
        "--l-slices",
        "1024",
        "--max-memory",
        "8G",
        "--segments",
        csv.to_str().unwrap(),
        "--out",
        o.to_str().unwrap(),
    ])
    .unwrap_err();
    let msg = format!("{e:#}");
    assert!(
        msg.contains("preint3d") && msg.contains("68719476736"),
        "{msg}"
    );
}

#[test]
fn a_csv_with_a_byte_order_mark_and_a_wrong_size_reference_are_handled_up_front() {
    let d = tmp("bom");
    let csv = d.join("s.csv");
    std::fs::write(&csv, "\u{feff}sf,sb,l\n0.1,0.2,0.3\n").unwrap();
    let rows = harness::integrate::read_segments(&csv).unwrap();
    assert_eq!(rows, vec![[0.1, 0.2, 0.3]]);
    // A spreadsheet's CSV with every field quoted reads the same (it was "`\"0.1\"` is not
    // a number"); a quote inside a field is still no number.
    let quoted = d.join("q.csv");
    std::fs::write(&quoted, "\"sf\",\"sb\",\"l\"\n\"0.1\", \"0.2\",0.3\n").unwrap();
    assert_eq!(
        harness::integrate::read_segments(&quoted).unwrap(),
        vec![[0.1, 0.2, 0.3]]
    );
    std::fs::write(&quoted, "sf,sb,l\n0.1,0.\"2,0.3\n").unwrap();
    let e = harness::integrate::read_segments(&quoted).unwrap_err();
    assert!(format!("{e:#}").contains("is not a number"), "{e:#}");
    // --against of another size, and a --png folder that does not exist: refused before
    // rendering (no output written).
    let r = d.join("R.exr");
    let rs = r.to_str().unwrap();
    let base = ["render", "--mesh", "prototype:200", "--method", "stein"];
    let with = |extra: &[&str]| {
        let mut v: Vec<&str> = base.to_vec();
        v.extend(extra);
        run(&v)
    };
    with(&["--size", "16x12", "--out", rs]).unwrap();
    let o = d.join("O.exr");
    let e = with(&[
        "--size",
        "20x10",
        "--out",
        o.to_str().unwrap(),
        "--against",
        rs,
    ])
    .unwrap_err();
    assert!(format!("{e:#}").contains("--size 16x12"), "{e:#}");
    assert!(!o.exists());
    let png = d.join("no-such-folder/x.png");
    let e = with(&[
        "--size",
        "16x12",
        "--out",
        o.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
    ])
    .unwrap_err();
    assert!(format!("{e:#}").contains("does not exist"), "{e:#}");
    assert!(!o.exists());
}

/// Issue 9, smaller defects: a TF named `""` (or not named) is filed under its file's stem,
/// never written into the output folder itself; numbers in messages take exponent form
/// where `{}` would print hundreds of digits; table options a method does not use are named
/// in a note, with the reason.
#[test]
fn blank_tf_names_tiny_numbers_and_unused_options_are_handled() {
    let d = tmp("blank-name");
    let tf = d.join("my-ramp.json");
    std::fs::write(
        &tf,
        r#"{"name": "  ", "color_points": [[0, 1, 0, 0], [1, 0, 0, 1]], "extinction_points": [[0, 0.5], [1, 2]]}"#,
    )
    .unwrap();
    let out = d.join("out");
    run(&[
        "segments",
        "--tf",
        tf.to_str().unwrap(),
        "--methods",
        "stein",
        "--samples",
        "200",
        "--out-dir",
        out.to_str().unwrap(),
        "--quiet",
    ])
    .unwrap();
    assert!(
        out.join("my-ramp").join("segments.csv").exists(),
        "filed under the file's stem"
    );
    assert!(
        !out.join("segments.csv").exists(),
        "not in the folder itself"
    );
    assert_eq!(harness::sweep::sanitize(""), "unnamed");
    // Numbers.
    let num = harness::options::num;
    assert_eq!(num(1e-300), "1e-300");
    assert_eq!(num(0.25), "0.25");
    assert_eq!(num(4.3893511058911334e-43), "4.3893511058911334e-43");
    assert_eq!(num(0.0), "0");
    let smooth = fits::tf::builtin("smooth").unwrap();
    let note = harness::options::scalar_range_note(&smooth, "x", 4.4e-43, 1.001).unwrap();
    assert!(note.len() < 200, "{note}");
    // Unused options.
    let spec = fits::TableSpec {
        precision: fits::Precision::U8,
        ..fits::TableSpec::default()
    };
    let stein = fits::method_desc("stein").unwrap();
    let n = harness::options::unused_options_note(stein, &spec).expect("stein has no precision");
    assert!(
        n.contains("--precision u8") && n.contains("TF itself"),
        "{n}"
    );
    let poly2 = fits::method_desc("poly2").unwrap();
    assert!(harness::options::unused_options_note(poly2, &spec).is_none());
    let n = harness::options::unused_options_note(
        poly2,
        &fits::TableSpec {
            l_axis: fits::LAxis::Log,
            ..fits::TableSpec::default()
        },
    )
    .unwrap();
    assert!(n.contains("--l-axis log"), "{n}");
    // --blend-steps is the hw-* builds' alone: said for the others (it was taken silently).
    let blend = |build| fits::TableSpec {
        build,
        blend_steps: 4,
        ..fits::TableSpec::default()
    };
    let n = harness::options::unused_options_note(poly2, &blend(fits::Build::Direct)).unwrap();
    assert!(
        n.contains("--build direct does not use --blend-steps 4: only the hw-u8 and hw-u12"),
        "{n}"
    );
    assert!(harness::options::unused_options_note(poly2, &blend(fits::Build::HwU12)).is_none());
    let n = harness::options::unused_options_note(stein, &blend(fits::Build::Direct)).unwrap();
    assert!(n.contains("stein does not use --blend-steps 4"), "{n}");
}

/// Defect 5: `compare` and `render --against` check that both images are of the same mesh,
/// scalar, TF and camera (their headers' identity): they warn, and refuse under `--strict`
/// (`render` before it renders).
#[test]
fn comparisons_of_unlike_images_are_flagged_and_refused_under_strict() {
    let d = tmp("unlike");
    let (r, p1, p2) = (d.join("ref.exr"), d.join("a.exr"), d.join("b.exr"));
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let base = ["--mesh", "prototype:400", "--size", "40x30"];
    let with = |cmd: &str, extra: &[&str]| {
        let mut v = vec![cmd];
        v.extend_from_slice(&base);
        v.extend_from_slice(extra);
        v.into_iter().map(String::from).collect::<Vec<String>>()
    };
    let go = |v: Vec<String>| run(&v.iter().map(String::as_str).collect::<Vec<_>>());
    go(with("reference", &["--out", &s(&r), "--no-cache"])).unwrap();
    // The same scene: no objection, under --strict too.
    go(with(
        "render",
        &["--out", &s(&p1), "--against", &s(&r), "--strict"],
    ))
    .unwrap();
    go(vec!["compare".into(), s(&p1), s(&r), "--strict".into()]).unwrap();
    // Another TF: a warning by default, refused under --strict, before rendering.
    go(with(
        "render",
        &["--tf", "spiky", "--out", &s(&p2), "--against", &s(&r)],
    ))
    .unwrap();
    let e = go(vec!["compare".into(), s(&p2), s(&r), "--strict".into()]).unwrap_err();
    assert!(e.to_string().contains("tf differs"), "{e}");
    let p3 = d.join("c.exr");
    let e = go(with(
        "render",
        &[
            "--tf",
            "spiky",
            "--out",
            &s(&p3),
            "--against",
            &s(&r),
            "--strict",
        ],
    ))
    .unwrap_err();
    assert!(e.to_string().contains("tf differs"), "{e}");
    assert!(!p3.exists(), "refused before rendering");
    // Another camera.
    let p4 = d.join("e.exr");
    go(with("render", &["--azimuth", "40", "--out", &s(&p4)])).unwrap();
    let e = go(vec!["compare".into(), s(&p4), s(&r), "--strict".into()]).unwrap_err();
    assert!(e.to_string().contains("camera differs"), "{e}");
    // An image without an identity (another tool's) cannot be checked: said so.
    let bad = harness::compare::identity_mismatches("x.exr", None, "y.exr", Some("identity: tf=a"));
    assert!(bad[0].contains("x.exr carries no identity"), "{bad:?}");
    let bad = harness::compare::identity_mismatches(
        "x",
        Some("identity: mesh=1 ; tf=a"),
        "y",
        Some("identity: mesh=2 ; tf=a"),
    );
    assert_eq!(bad.len(), 1, "{bad:?}");
    assert!(bad[0].starts_with("mesh differs"), "{bad:?}");
}

/// Issue 9, PLOT3D: a grid and solution written by Fortran sequential I/O (each record
/// framed by its byte count) read as the plain files do, with a note; a header whose grid
/// does not fit the file says so (it said "each ≥ 2" of dimensions that were).
#[test]
fn plot3d_fortran_records_are_read_and_oversized_headers_named() {
    let d = tmp("plot3d");
    let dims = [3i32, 2, 2];
    let n = 12usize;
    let be_i = |v: &[i32]| v.iter().flat_map(|x| x.to_be_bytes()).collect::<Vec<u8>>();
    let be_f = |v: &[f32]| v.iter().flat_map(|x| x.to_be_bytes()).collect::<Vec<u8>>();
    let coords: Vec<f32> = (0..3 * n)
        .map(|k| {
            let (axis, p) = (k / n, k % n);
            let ijk = [p % 3, (p / 3) % 2, p / 6];
            ijk[axis] as f32 + 0.01 * (p as f32)
        })
        .collect();
    let q: Vec<f32> = (0..5 * n).map(|k| 1.0 + 0.1 * (k % 7) as f32).collect();
    let frame = |payload: Vec<u8>| {
        let len = (payload.len() as i32).to_be_bytes();
        [len.to_vec(), payload, len.to_vec()].concat()
    };
    let plain_xyz = [be_i(&dims), be_f(&coords)].concat();
    let plain_q = [be_i(&dims), be_f(&[0.5, 0.0, 1e6, 0.0]), be_f(&q)].concat();
    let framed_xyz = [frame(be_i(&dims)), frame(be_f(&coords))].concat();
    let framed_q = [
        frame(be_i(&dims)),
        frame(be_f(&[0.5, 0.0, 1e6, 0.0])),
        frame(be_f(&q)),
    ]
    .concat();
    let write = |name: &str, b: &[u8]| {
        let p = d.join(name);
        std::fs::write(&p, b).unwrap();
        p
    };
    let (px, pq) = (write("g.xyz", &plain_xyz), write("g.q", &plain_q));
    let (fx, fq) = (write("f.xyz", &framed_xyz), write("f.q", &framed_q));
    let plain = renderers::io::read_path(&px, Some(&pq)).unwrap();
    let framed = renderers::io::read_path(&fx, Some(&fq)).unwrap();
    assert_eq!(plain.positions, framed.positions);
    assert_eq!(plain.tets, framed.tets);
    assert_eq!(plain.fields.len(), framed.fields.len());
    for (a, b) in plain.fields.iter().zip(&framed.fields) {
        assert_eq!(a.values, b.values, "{}", a.name);
    }
    assert!(
        framed
            .notes
            .iter()
            .any(|n| n.contains("Fortran record markers")),
        "{:?}",
        framed.notes
    );
    assert!(!plain.notes.iter().any(|n| n.contains("Fortran")));
    // A header far larger than the file.
    let big = write(
        "big.xyz",
        &[be_i(&[1000, 1000, 1000]), be_f(&coords)].concat(),
    );
    let e = renderers::io::read_path(&big, None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("1000×1000×1000")
            && e.contains("holds at most 12 points")
            && !e.contains("each ≥ 2"),
        "{e}"
    );
}

/// Count options take whole numbers written plainly, with underscores, or in exponent
/// notation (`stress --segments 1e8` was "invalid digit found in string", though 1e8 is
/// the documented default); fractions, negatives and words are refused with an example.
#[test]
fn counts_take_exponent_notation_and_refuse_fractions() {
    use harness::options::parse_count;
    assert_eq!(parse_count::<u64>("100000000"), Ok(100_000_000));
    assert_eq!(parse_count::<u64>("100_000_000"), Ok(100_000_000));
    assert_eq!(parse_count::<u64>("1e8"), Ok(100_000_000));
    assert_eq!(parse_count::<usize>("2.5e6"), Ok(2_500_000));
    assert_eq!(parse_count::<usize>(" 0 "), Ok(0));
    for bad in ["-1", "2.5", "1e-3", "nan", "inf", "ten", "", "1e30x"] {
        let e = parse_count::<u64>(bad).unwrap_err();
        assert!(
            e.contains("is not a count") && e.contains("1e6"),
            "{bad}: {e}"
        );
    }
    assert!(
        parse_count::<u32>("1e10")
            .unwrap_err()
            .contains("too large")
    );
    // Preset sizes too: `prototype:2e4` is `prototype:20000`.
    let a = renderers::source::MeshSource::parse("prototype:2e4", None, None).unwrap();
    let b = renderers::source::MeshSource::parse("prototype:20000", None, None).unwrap();
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
}

/// Found trying ptbench as a new user (issue 9): an OS error was printed twice
/// ("cannot read: Is a directory (os error 21): Is a directory (os error 21)", "cannot
/// write: is a folder; give a file name: is a folder; give a file name"), because the
/// error kept it both in its message and as its source; `--mesh ''` read the data folder
/// itself; a folder given as the mesh said only "Is a directory".
#[test]
fn a_folder_or_an_empty_name_as_the_mesh_is_named_once() {
    let d = tmp("folder-mesh");
    std::fs::write(d.join("a.vtk"), "not a mesh").unwrap();
    let ds = d.to_str().unwrap();
    let e = format!("{:#}", run(&["mesh-info", ds]).unwrap_err());
    assert!(
        e.contains("is a folder; give one of its mesh files: ") && e.contains("a.vtk"),
        "{e}"
    );
    assert_eq!(e.matches("is a folder").count(), 1, "{e}");
    let e = format!(
        "{:#}",
        run(&["export", "prototype:400", "--out", ds]).unwrap_err()
    );
    assert_eq!(e.matches("is a folder; give a file name").count(), 1, "{e}");
    let e = format!(
        "{:#}",
        run(&["mesh-info", "", "--data-dir", ds]).unwrap_err()
    );
    assert!(
        e.contains("'' is neither an existing file nor a preset"),
        "{e}"
    );
    // A file that cannot be read: the OS error once.
    let e = format!(
        "{:#}",
        run(&["mesh-info", d.join("a.vtk/x.vtk").to_str().unwrap()]).unwrap_err()
    );
    assert!(e.matches("os error").count() <= 1, "{e}");
}

/// `--l-max` given to a method without thickness-spanning tables is noted as unused, like
/// `--precision` with `stein` (issue 9: `advise` pasted `--l-max` for `partial`, and the
/// render took it without a word).
#[test]
fn l_max_is_noted_where_the_method_does_not_use_it() {
    let spec = fits::TableSpec {
        l_max: 0.288,
        ..fits::TableSpec::default()
    };
    for (name, noted) in [
        ("stein", true),
        ("partial", true),
        ("adaptive", true),
        ("analytic", true),
        ("poly2", false),
        ("preint3d", false),
    ] {
        let note = harness::options::unused_options_note(fits::method_desc(name).unwrap(), &spec);
        assert_eq!(
            note.as_deref().is_some_and(|n| n.contains("--l-max 0.288")),
            noted,
            "{name}: {note:?}"
        );
    }
}

/// Long work shows progress in a log too (issue 9, found running `ptbench stress` under
/// `nohup`: indicatif draws nothing where stderr is not a terminal, so a 30-minute run
/// printed nothing until its end). The plain line says position, share, time and message.
#[test]
fn progress_has_a_plain_line_for_logs() {
    let pb = harness::progress::bar(40, "stress", true);
    pb.set_position(10);
    pb.set_message("poly2-u8");
    let l = harness::progress::log_line(&pb);
    assert!(
        l.starts_with("stress: 10/40 (25 %), ")
            && l.contains("elapsed, about ")
            && l.ends_with("; poly2-u8"),
        "{l}"
    );
}

/// `reference --threads` refuses 0 and absurd counts before any work, naming the limit and
/// the cores (found trying `--threads 100000` as a user would: it spawned that many OS
/// threads and ran for minutes on a 16x16 image).
#[test]
fn reference_threads_are_bounded() {
    let d = tmp("threads");
    let out = d.join("r.exr");
    let args = |n: &'static str| {
        vec![
            "reference",
            "--mesh",
            "prototype:400",
            "--size",
            "8x8",
            "--no-cache",
            "--threads",
            n,
            "--out",
            out.to_str().unwrap(),
        ]
    };
    let e = format!("{:#}", run(&args("0")).unwrap_err());
    assert!(e.contains("--threads 0: give at least one thread"), "{e}");
    let e = format!("{:#}", run(&args("100000")).unwrap_err());
    assert!(
        e.contains("--threads 100000 is more than 1024") && e.contains("cores"),
        "{e}"
    );
    assert!(!out.exists(), "nothing written");
    run(&args("3")).unwrap();
    assert!(out.exists());
}

/// `mesh-info` and `export` take the mesh as their first argument, and as `--mesh` as every
/// other command does (a new user's first try); one of the two, not both.
#[test]
fn mesh_info_and_export_take_the_mesh_either_way() {
    let dir = tmp("mesh-spelling");
    run(&["mesh-info", "prototype:2000"]).unwrap();
    run(&["mesh-info", "--mesh", "prototype:2000"]).unwrap();
    let out = dir.path().join("m.vtk");
    let out = out.to_str().unwrap();
    run(&["export", "--mesh", "prototype:2000", "--out", out]).unwrap();
    assert!(std::fs::metadata(out).unwrap().len() > 0);
    let both = run(&["mesh-info", "prototype", "--mesh", "lshape"]).unwrap_err();
    assert!(format!("{both}").contains("cannot be used with"), "{both}");
    let neither = run(&["mesh-info"]).unwrap_err();
    assert!(format!("{neither}").contains("required"), "{neither}");
}

/// A segments CSV with its header and no rows gives an output of the header alone (a note
/// says so) and `--timing` times nothing, where it had looped its 0.5 s to print
/// "0.00 M segments/s".
#[test]
fn a_segments_file_without_rows_gives_the_header_alone() {
    let d = tmp("no-rows");
    let csv = d.join("s.csv");
    std::fs::write(&csv, "sf,sb,l\n# nothing yet\n").unwrap();
    let out = d.join("o.csv");
    run(&[
        "integrate",
        "--tf",
        "spiky",
        "--method",
        "stein",
        "--segments",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--timing",
    ])
    .unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    let data: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(data, ["sf,sb,l,r,g,b,a"], "{text}");
}

/// Scalars near f32's limits: the PT renderer's f32 attribute planes (relative to the tile,
/// issue 10 goal 3) would overflow there, where the values at the pixels still fit; they
/// are scaled by powers of two instead. One tetrahedron with scalars ±3·10³⁸ under a TF on
/// ±3.4·10³⁸ renders as the same tetrahedron with scalars and knots divided by 10³⁸ does,
/// and both agree with the ray caster. With the f32 planes unscaled the huge one was off by
/// RMSE 5.8e-2 (max 0.26) against the reference.
#[test]
fn scalars_near_the_f32_limits_render_as_scaled_down_ones() {
    use renderers::image::{Image, compare};
    // Measured: `analytic` against the reference 5.6e-7 RMSE on both scales (max 7.6e-5
    // at the silhouette, the reference's edge); huge against small 0 (same bits, the
    // scalings being exact). Ten times the measured RMSE.
    const RMSE_MAX: f64 = 5.6e-6;
    let d = tmp("f32_limits");
    let mut imgs = Vec::new();
    for (tag, e) in [("small", "e0"), ("huge", "e38")] {
        let vtk = format!(
            "# vtk DataFile Version 3.0\nhuge\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 \
             double\n0 0 0\n1 0 0\n0 1 0\n0 0 1\nCELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\n\
             POINT_DATA 4\nSCALARS s double 1\nLOOKUP_TABLE default\n-3{e} 3{e} 1{e} -1{e}\n"
        );
        let tf = format!(
            r#"{{"extinction_points": [[-3.4{e}, 1.0], [3.4{e}, 1.0]],
                "color_points": [[-3.4{e}, 1, 0, 0], [3.4{e}, 0, 0, 1]]}}"#
        );
        let (m, t) = (
            d.join(format!("{tag}.vtk")),
            d.join(format!("{tag}_tf.json")),
        );
        std::fs::write(&m, vtk).unwrap();
        std::fs::write(&t, tf).unwrap();
        let (pt, rc) = (
            d.join(format!("{tag}.exr")),
            d.join(format!("{tag}_ref.exr")),
        );
        let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
        let common = ["--mesh", &s(&m), "--tf", &s(&t), "--size", "64x64"].map(String::from);
        let mut a: Vec<String> = ["render", "--method", "analytic", "--out", &s(&pt)]
            .map(String::from)
            .to_vec();
        a.extend(common.iter().cloned());
        run(&a.iter().map(String::as_str).collect::<Vec<_>>()).unwrap();
        let mut a: Vec<String> = ["reference", "--no-cache", "--out", &s(&rc)]
            .map(String::from)
            .to_vec();
        a.extend(common.iter().cloned());
        run(&a.iter().map(String::as_str).collect::<Vec<_>>()).unwrap();
        let (pt, rc) = (Image::read_exr(&pt).unwrap(), Image::read_exr(&rc).unwrap());
        let e = compare(&pt, &rc, ("pt", "reference"), None).unwrap();
        assert!(e.rmse <= RMSE_MAX, "{tag}: PT against the reference {e:?}");
        imgs.push(pt);
    }
    let e = compare(&imgs[0], &imgs[1], ("small", "huge"), None).unwrap();
    assert!(e.rmse <= RMSE_MAX, "huge against small scalars: {e:?}");
}

/// An extreme zoom puts the vertices millions of pixels off the image, beyond what the PT
/// raster's integer edge functions hold (`MAX_COORD`, 10⁶ pixels): those triangles were
/// dropped, an image of "off-screen" cells with no warning (RMSE 7e-2 at
/// `--ortho-height 1e-5`, 0.65 from 1e-6, 0.28 at `--fov 1e-4`, against the ray caster,
/// found by the QA pass of session 28). Such tetrahedra are drawn per pixel now, as the
/// near-plane cells are, counted in the output (`drawn_far_per_pixel`).
#[test]
fn an_extreme_zoom_draws_the_far_cells_per_pixel() {
    use renderers::image::{Image, compare};
    // Measured: 7.4e-6 (orthographic, both heights) and 9.7e-5 (`--fov 1e-4`) RMSE against
    // the ray caster, the default `poly2`; ten times that.
    for (view, value, rmse_max) in [
        ("--ortho-height", "1e-5", 7.4e-5),
        ("--ortho-height", "1e-6", 7.4e-5),
        ("--fov", "1e-4", 9.7e-4),
    ] {
        let d = tmp(&format!("zoom{value}"));
        let (pt, rc) = (d.join("pt.exr"), d.join("ref.exr"));
        let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
        let common = ["--mesh", "prototype:400", "--size", "40x30", view, value];
        let mut a = vec!["render", "--out"];
        let (ps, rs) = (s(&pt), s(&rc));
        a.push(&ps);
        a.extend(common);
        run(&a).unwrap();
        let mut a = vec!["reference", "--no-cache", "--out", &rs];
        a.extend(common);
        run(&a).unwrap();
        let e = compare(
            &Image::read_exr(&pt).unwrap(),
            &Image::read_exr(&rc).unwrap(),
            ("pt", "reference"),
            None,
        )
        .unwrap();
        assert!(e.rmse <= rmse_max, "{view} {value}: {e:?}");
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("pt.json")).unwrap()).unwrap();
        let far = json["drawn_far_per_pixel"].as_u64();
        assert!(
            far.is_some_and(|n| n > 0),
            "{view} {value}: far cells counted: {json}"
        );
    }
}
