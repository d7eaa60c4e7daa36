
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
        "30000",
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
    // 2 f64 paths, analytic and stein once, 5 poly + preint3d + partial at 2 precisions.
    assert_eq!(rows.len(), 2 + 2 + 7 * 2, "{rows:#?}");
    for r in &rows {
        assert_eq!(r.failures, [0; 4], "{}: NaN, inf, alpha, colour: {r:?}", r.label);
        assert!(r.segments > 0, "{r:?}");
        assert_eq!(r.unconverged, 0, "{r:?}");
    }
    let f64s: Vec<_> = rows.iter().filter(|r| r.label.ends_with("-f64")).collect();
    for r in f64s {
        let m = r.max_vs_analytic.max(r.max_vs_exact);
        assert!(m <= STRESS_ANALYTIC_VS_EXACT_F64, "{}: {m:e}", r.label);
    }
    let md = std::fs::read_to_string(&summary).unwrap();
    assert!(md.contains("| poly2-u8 |") && md.contains("| exact-f64 |"), "{md}");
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
    let rows_out = std::fs::read_to_string(&replay).unwrap().lines().count();
    assert!(rows_out > 1, "nothing replayed");
}

/// `analytic` against `exact` on the stress draw's f64 inputs (lengths to 1e-300 and
/// subnormals, depths to 1e303, scalars far outside the knots), absolute per channel.
/// Measured worst in this test: 6.7e-16 (30 000 segments, one in 20 to `exact`); ×100.
const STRESS_ANALYTIC_VS_EXACT_F64: f64 = 1e-13;
