//! Shared helpers of the integration tests: where `shared/` is, the golden fixtures.

use std::path::{Path, PathBuf};

/// Set (to anything but `0`) to make a missing `shared/` file fail the test instead of
/// skipping it (`.ci/run` sets it).
pub const REQUIRE_SHARED_ENV: &str = "PTBENCH_REQUIRE_SHARED";

/// Skips so far in this test process.
static SKIPS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Says that a test skips for want of `what`, on the real stderr (libtest hides what a
/// passing test prints with `eprintln!`, so skips were invisible), with a running count;
/// panics instead when [`REQUIRE_SHARED_ENV`] is set.
pub fn skip(what: &str) {
    if std::env::var_os(REQUIRE_SHARED_ENV).is_some_and(|v| v != "0") {
        panic!("{what} is missing and ${REQUIRE_SHARED_ENV} is set: the test cannot skip");
    }
    let n = SKIPS.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
    let thread = std::thread::current();
    let test = thread.name().unwrap_or("?");
    use std::io::Write as _;
    let _ = writeln!(
        std::io::stderr(),
        "ptbench-tests: SKIPPED {test}: {what} not found (set PTBENCH_SHARED to the shared \
         folder; ${REQUIRE_SHARED_ENV}=1 makes this fail) [{n} skipped so far]"
    );
}

/// The `shared/` folder beside the project (`../shared` from the repository root), or the
/// folder named by `PTBENCH_SHARED`. `None` when absent: tests that need it skip, saying so
/// ([`skip`]).
pub fn shared_dir() -> Option<PathBuf> {
    let p = std::env::var_os("PTBENCH_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared"));
    if p.is_dir() {
        Some(p)
    } else {
        skip("the shared folder (../shared)");
        None
    }
}

/// A path under `shared/`, or `None` (after [`skip`] says why the test skips).
pub fn shared_path(rel: &str) -> Option<PathBuf> {
    let d = shared_dir()?;
    let p = d.join(rel);
    if p.exists() {
        Some(p)
    } else {
        skip(&format!("{rel} under {}", d.display()));
        None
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

/// `(sf, sb, l)` in f64 as the render path carries them: [`fits::Segment`]s in f32.
pub fn f32_segments(segs: &[(f64, f64, f64)]) -> Vec<fits::Segment> {
    segs.iter()
        .map(|&(sf, sb, l)| fits::Segment {
            sf: sf as f32,
            sb: sb as f32,
            l: l as f32,
        })
        .collect()
}

/// The data rows of a CSV that `ptbench integrate` wrote: past its `#` provenance lines and
/// its header, each row's numbers.
pub fn integrate_rows(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|x| {
                    x.parse()
                        .unwrap_or_else(|_| panic!("{}: {l}", path.display()))
                })
                .collect()
        })
        .collect()
}

/// A fresh folder under the system's temporary folder, `ptbench-{kind}-{pid}-{name}`,
/// removed when dropped unless the test is failing (a panicking thread keeps it, and says
/// where, for a look at what the test wrote). Before, every test run left its folders
/// behind (about 20 a run).
pub struct TempDir(PathBuf);

impl TempDir {
    /// Made empty (an earlier run's leftover of the same name is removed first).
    pub fn new(kind: &str, name: &str) -> Self {
        let d = std::env::temp_dir().join(format!("ptbench-{kind}-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap_or_else(|e| panic!("creating {}: {e}", d.display()));
        TempDir(d)
    }

    /// Its path.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("ptbench-tests: kept {} (the test failed)", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}
