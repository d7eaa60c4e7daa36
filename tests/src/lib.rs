//! Shared helpers of the integration tests: where `shared/` is, the golden fixtures.

use std::path::PathBuf;

/// The `shared/` folder beside the project (`../shared` from the repository root), or the
/// folder named by `PTBENCH_SHARED`. `None` when absent: tests that need it skip, saying so.
pub fn shared_dir() -> Option<PathBuf> {
    let p = std::env::var_os("PTBENCH_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared"));
    p.is_dir().then_some(p)
}

/// A path under `shared/`, or `None` (after printing why the test skips).
pub fn shared_path(rel: &str) -> Option<PathBuf> {
    match shared_dir().map(|d| d.join(rel)) {
        Some(p) if p.exists() => Some(p),
        _ => {
            eprintln!("SKIP: {rel} not found under ../shared (set PTBENCH_SHARED to its folder)");
            None
        }
    }
}

/// One golden segment: `(sf, sb, l)` and its premultiplied RGBA.
#[derive(Clone, Copy, Debug)]
pub struct GoldenRow {
    /// Front scalar.
    pub sf: f64,
    /// Back scalar.
    pub sb: f64,
    /// Length.
    pub l: f64,
    /// Expected `[r, g, b, a]`.
    pub rgba: [f64; 4],
}

/// The golden TF and rows from `shared/golden/`, or `None` where absent.
pub fn golden() -> Option<(fits::TransferFunction, Vec<GoldenRow>)> {
    let tf_path = shared_path("golden/tf_golden.json")?;
    let csv_path = shared_path("golden/expected_golden.csv")?;
    let tf = fits::TransferFunction::from_path(&tf_path, None).expect("golden TF parses");
    let text = std::fs::read_to_string(csv_path).expect("golden CSV readable");
    let rows = text
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|line| {
            let v: Vec<f64> = line
                .split(',')
                .map(|x| x.trim().parse().expect("number"))
                .collect();
            GoldenRow {
                sf: v[0],
                sb: v[1],
                l: v[2],
                rgba: [v[3], v[4], v[5], v[6]],
            }
        })
        .collect();
    Some((tf, rows))
}

/// The golden TF's knots (`shared/golden/tf_golden.json`: steps in colour and extinction, a
/// narrow extinction peak, a zero-extinction gap), built in code so the step cases run
/// without `shared/`.
pub fn golden_knots_tf(name: &str) -> fits::TransferFunction {
    fits::TransferFunction::new(
        name,
        vec![
            (0.0, [1.0, 0.2, 0.1]),
            (0.25, [0.9, 0.9, 0.1]),
            (0.5, [0.1, 0.9, 0.3]),
            (0.5, [0.2, 0.3, 1.0]),
            (1.0, [0.8, 0.8, 0.8]),
        ],
        vec![
            (0.0, 0.5),
            (0.3, 0.5),
            (0.35, 25.0),
            (0.4, 0.5),
            (0.7, 3.0),
            (0.7, 0.0),
            (0.85, 0.0),
            (1.0, 12.0),
        ],
        &fits::tf::TfSource::Code,
    )
    .expect("valid knots")
}

/// The largest absolute channel error of `m` over the golden rows, and the row index where
/// it occurs.
pub fn worst_golden_error(m: &impl fits::SegmentMethod, rows: &[GoldenRow]) -> (f64, usize) {
    let mut worst = (0.0_f64, 0usize);
    for (i, r) in rows.iter().enumerate() {
        let got = m.integrate(r.sf, r.sb, r.l).to_array();
        for (g, want) in got.iter().zip(r.rgba) {
            let e = (g - want).abs();
            if e > worst.0 {
                worst = (e, i);
            }
        }
    }
    worst
}
