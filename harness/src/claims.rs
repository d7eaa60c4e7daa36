//! The claims report, `results/CLAIMS.md`: one row per claim of SPEC §6 with what was
//! measured, the figures, a verdict **computed** from them against a threshold the row
//! states, the command that reproduces it, and its plot.
//!
//! Inputs, all CSV files written before the report is drawn:
//! - the segment sweeps of `ptbench segments` (one `segments.csv` per TF),
//! - the image sweep of `ptbench sweep` (the main job's `default.csv`) and the timing sweep
//!   over the paper's five mesh sizes (`paper-sizes.csv`),
//! - the targeted measurements of this module ([`measure`] → `claims/measurements.csv`):
//!   `preint3d` error by thickness and table size (claim 2), normalisation at limited
//!   precision (5), the hardware blending build by blend steps and precision (8), grouped
//!   blends (9), hardware vs software builds (10).
//!
//! Verdicts come from [`evaluate`] with [`Thresholds`]; changing a threshold changes the
//! verdict (a test does so).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use fits::tables::{build_slices, compare_to_direct};
use fits::{Build, Method, Precision, SegmentMethod, TableSpec};
use plotters::prelude::*;

use crate::provenance::Provenance;
use crate::sweep::Row;
use crate::sweep_run::SweepRow;

/// One targeted measurement (long format).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct ClaimRow {
    /// Claim number (SPEC §6).
    pub claim: u32,
    /// What is measured (`rmse_by_l`, `build_error_max`, …).
    pub what: String,
    /// TF.
    pub tf: String,
    /// Configuration (`preint3d-n64`, `hw-u12`, …).
    pub config: String,
    /// The independent variable (thickness bin centre, table size, blend steps; 0 if none).
    pub x: f64,
    /// The value.
    pub value: f64,
    /// Unit.
    pub unit: String,
}

/// Options of the measurements: `quick` for the test suite (small tables, few samples).
#[derive(Clone, Copy, Debug)]
pub struct MeasureOptions {
    /// Stratified segment samples per TF.
    pub samples: usize,
    /// Table sizes of the claim-2 series.
    pub table_sizes: &'static [usize],
    /// Texels per axis of the build measurements (claims 8–10).
    pub build_n: usize,
    /// Thickness slices of the claim-10 build.
    pub build_slices: usize,
}

impl MeasureOptions {
    /// What `ptbench run` measures (about a minute on 2 cores).
    pub const FULL: MeasureOptions = MeasureOptions {
        samples: 20_000,
        table_sizes: &[32, 64, 128, 256],
        build_n: 64,
        build_slices: 64,
    };
    /// Seconds: for tests.
    pub const QUICK: MeasureOptions = MeasureOptions {
        samples: 2_000,
        table_sizes: &[16, 32],
        build_n: 16,
        build_slices: 8,
    };
}

/// Thickness bins of claim 2 (equal widths over `[0, l_max]`).
pub const L_BINS: usize = 8;

/// Blend steps of the claim-8 series.
pub const BLEND_STEPS: &[usize] = &[1, 2, 4, 8, 16, 32, 64];

fn rgba_sq_errors(m: &Method, s: &crate::sweep::Samples) -> Vec<f64> {
    let mut out = vec![[0f32; 4]; s.segs.len()];
    m.integrate_batch(&s.segs, &mut out);
    out.iter()
        .zip(&s.reference)
        .map(|(o, r)| {
            (0..4)
                .map(|c| crate::sweep::channel_error(o, r, c).powi(2))
                .sum::<f64>()
                / 4.0
        })
        .collect()
}

fn rmse(sq: &[f64]) -> f64 {
    (sq.iter().sum::<f64>() / sq.len().max(1) as f64).sqrt()
}

fn row(claim: u32, what: &str, tf: &str, config: &str, x: f64, value: f64, unit: &str) -> ClaimRow {
    ClaimRow {
        claim,
        what: what.into(),
        tf: tf.into(),
        config: config.into(),
        x,
        value,
        unit: unit.into(),
    }
}

/// Best of three wall times of `f` (its value from the first call).
fn timed<T>(mut f: impl FnMut() -> anyhow::Result<T>) -> anyhow::Result<(T, f64)> {
    let t0 = Instant::now();
    let v = f()?;
    let mut best = t0.elapsed().as_secs_f64();
    for _ in 0..2 {
        let t = Instant::now();
        let _ = f()?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok((v, best))
}

/// Runs the targeted measurements of claims 2, 5, 8, 9 and 10.
pub fn measure(o: &MeasureOptions, quiet: bool) -> anyhow::Result<Vec<ClaimRow>> {
    let mut rows = Vec::new();
    let l_max = 1.0;
    let pb = crate::progress::bar(4, "claims", quiet);
    // Claim 2: preint3d (and poly2 beside it) error by thickness, and vs table size.
    for tf_name in ["smooth", "spiky"] {
        let tf = fits::tf::builtin(tf_name)?;
        let s = crate::sweep::Samples::new(&tf, o.samples, l_max, 7);
        for &n in o.table_sizes {
            for method in ["preint3d", "poly2"] {
                let spec = TableSpec {
                    n_scalar: n,
                    l_max,
                    ..TableSpec::default()
                };
                let m = Method::build(method, &tf, &spec)?;
                let sq = rgba_sq_errors(&m, &s);
                let config = format!("{method}-n{n}");
                rows.push(row(
                    2,
                    "rmse_vs_table_size",
                    tf_name,
                    method,
                    n as f64,
                    rmse(&sq),
                    "abs",
                ));
                for b in 0..L_BINS {
                    let (lo, hi) = (b as f64 / L_BINS as f64, (b + 1) as f64 / L_BINS as f64);
                    let bin: Vec<f64> = s
                        .segs
                        .iter()
                        .zip(&sq)
                        .filter(|(g, _)| {
                            let l = g.l as f64 / l_max;
                            l >= lo && (l < hi || b + 1 == L_BINS)
                        })
                        .map(|(_, e)| *e)
                        .collect();
                    rows.push(row(
                        2,
                        "rmse_by_l",
                        tf_name,
                        &config,
                        (lo + hi) / 2.0 * l_max,
                        rmse(&bin),
                        "abs",
                    ));
                }
            }
        }
    }
    pb.inc(1);
    // Claim 5: normalised vs raw coefficients at limited precision.
    for tf_name in ["smooth", "spiky"] {
        let tf = fits::tf::builtin(tf_name)?;
        let s = crate::sweep::Samples::new(&tf, o.samples, l_max, 11);
        for method in ["poly2", "poly4"] {
            for p in [Precision::U8, Precision::U12, Precision::U16] {
                for normalize in [true, false] {
                    let spec = TableSpec {
                        n_scalar: *o.table_sizes.last().unwrap_or(&64),
                        l_max,
                        precision: p,
                        normalize,
                        ..TableSpec::default()
                    };
                    let m = Method::build(method, &tf, &spec)?;
                    let config = format!(
                        "{method}-{}-{}",
                        p.name(),
                        if normalize { "normalised" } else { "raw" }
                    );
                    rows.push(row(
                        5,
                        "rmse",
                        tf_name,
                        &config,
                        0.0,
                        rmse(&rgba_sq_errors(&m, &s)),
                        "abs",
                    ));
                }
            }
        }
    }
    pb.inc(1);
    // Claims 8 and 9: the hardware blending build of three slices (l_max/3, 2·l_max/3, l_max:
    // poly3's sliced thicknesses) by blend steps and precision, against direct; grouped
    // blends.
    let tf = fits::tf::builtin("smooth")?;
    let n = o.build_n;
    let ls = [l_max / 3.0, 2.0 * l_max / 3.0, l_max];
    let (direct, _) = build_slices(&tf, n, &ls, Build::Direct, 1)?;
    let err_of = |data: Vec<fits::Rgba>| -> anyhow::Result<fits::tables::SliceError> {
        let s = direct.with_data(data);
        Ok(fits::tables::slices::compare_slices(&s, &direct)?)
    };
    for &steps in BLEND_STEPS {
        for (name, p) in [
            ("hw-u8", Precision::U8),
            ("hw-u12", Precision::U12),
            ("hw-f32", Precision::F32),
        ] {
            let data = fits::tables::slices::hw_blend(&tf, n, &ls, steps, p)?;
            let e = err_of(data)?;
            rows.push(row(
                8,
                "build_error_max",
                "smooth",
                name,
                steps as f64,
                e.max_any(),
                "abs",
            ));
            rows.push(row(
                8,
                "build_error_rms",
                "smooth",
                name,
                steps as f64,
                e.rms_rgba(),
                "abs",
            ));
        }
    }
    // The GPU's blending build of the same three slices (the doubling plan, every
    // composition a fixed-function "over" into a render target of the precision), beside
    // the CPU's doubling of the same plan in f64: what the target's precision adds. On
    // lavapipe the blending is CPU-emulated, but its rounding is the Vulkan format's.
    let mut gpu = crate::render_device::Device::open(
        crate::render_device::DeviceArg::Gpu,
        crate::render_device::GpuFilterArg::Shader,
    )
    .ok();
    if let Some(dev) = gpu.as_mut() {
        let (dbl, _) = build_slices(&tf, n, &ls, Build::Doubling, 1)?;
        let e = compare_to_direct(&tf, &dbl)?;
        rows.push(row(
            8,
            "build_error_max",
            "smooth",
            "doubling",
            0.0,
            e.max_any(),
            "abs",
        ));
        for (name, p) in [
            ("gpu-u8", Precision::U8),
            ("gpu-u12", Precision::U12),
            ("gpu-f32", Precision::F32),
        ] {
            if let Some(Ok(g)) = dev.build_slices_gpu(&tf, n, &ls, p) {
                let e = compare_to_direct(&tf, &g.slices)?;
                rows.push(row(
                    8,
                    "build_error_max",
                    "smooth",
                    name,
                    0.0,
                    e.max_any(),
                    "abs",
                ));
            }
        }
    }
    let steps9 = 16;
    for group in [1usize, 4] {
        let (data, t) = timed(|| {
            Ok(fits::tables::slices::hw_blend_grouped(
                &tf,
                n,
                &ls,
                steps9,
                Precision::U12,
                group,
            )?)
        })?;
        let e = err_of(data)?;
        let config = format!("hw-u12-group{group}");
        rows.push(row(
            9,
            "build_time",
            "smooth",
            &config,
            steps9 as f64,
            t,
            "s",
        ));
        rows.push(row(
            9,
            "build_error_max",
            "smooth",
            &config,
            steps9 as f64,
            e.max_any(),
            "abs",
        ));
        rows.push(row(
            9,
            "framebuffer_writes",
            "smooth",
            &config,
            steps9 as f64,
            (steps9.div_ceil(group) * n * n * ls.len()) as f64,
            "writes",
        ));
    }
    pb.inc(1);
    // Claim 10: hardware (emulated) vs software builds of a preint3d-sized slice set, cold.
    let ls10: Vec<f64> = (1..=o.build_slices)
        .map(|k| l_max * k as f64 / o.build_slices as f64)
        .collect();
    for build in [
        Build::Direct,
        Build::Incremental,
        Build::Doubling,
        Build::HwU12,
        Build::HwU8,
    ] {
        let ((s, _), t) = timed(|| {
            let (r, _) = fits::tables::cold(|| build_slices(&tf, n, &ls10, build, 16));
            Ok(r?)
        })?;
        let e = compare_to_direct(&tf, &s)?;
        rows.push(row(10, "build_time", "smooth", build.name(), 0.0, t, "s"));
        rows.push(row(
            10,
            "build_error_max",
            "smooth",
            build.name(),
            0.0,
            e.max_any(),
            "abs",
        ));
    }
    // The GPU's own build of the same slices, where a Vulkan adapter exists: one warm-up
    // call (pipelines compile on first use), then the timed one; flagged when the adapter
    // is CPU-emulated (lavapipe), whose time is not a GPU figure.
    if let Some(dev) = gpu.as_mut() {
        let f32_ = Precision::F32;
        let warm = dev.build_slices_gpu(&tf, n, &ls10, f32_);
        if let (Some(Ok(_)), Some(Ok(g))) = (warm, dev.build_slices_gpu(&tf, n, &ls10, f32_)) {
            let e = compare_to_direct(&tf, &g.slices)?;
            rows.push(row(10, "build_time", "smooth", "gpu", 0.0, g.wall_s, "s"));
            if let Some(t) = g.gpu_s {
                rows.push(row(
                    10,
                    "build_time_gpu_passes",
                    "smooth",
                    "gpu",
                    0.0,
                    t,
                    "s",
                ));
            }
            rows.push(row(
                10,
                "build_error_max",
                "smooth",
                "gpu",
                0.0,
                e.max_any(),
                "abs",
            ));
            rows.push(row(
                10,
                "gpu_emulated",
                "smooth",
                "gpu",
                0.0,
                if g.emulated { 1.0 } else { 0.0 },
                "flag",
            ));
        }
    }
    pb.inc(1);
    pb.finish_and_clear();
    Ok(rows)
}

/// Writes the measurements with a provenance header; returns the path.
pub fn write_measurements(
    rows: &[ClaimRow],
    path: &Path,
    options: &str,
) -> anyhow::Result<PathBuf> {
    crate::sweep::write_csv(path, rows, &Provenance::capture(), options)?;
    Ok(path.to_path_buf())
}

/// Reads `claims/measurements.csv`.
pub fn read_measurements(path: &Path) -> anyhow::Result<Vec<ClaimRow>> {
    crate::sweep::read_records(path)
}

/// The thresholds of the verdicts. Each is a plain number a reader can argue with; the
/// report prints the ones it used.
#[derive(Clone, Debug, PartialEq)]
pub struct Thresholds {
    /// Claim 1: the table methods improve on vertex-linear if their image RMSE is at most
    /// this fraction of vertex-linear's.
    pub c1_max_ratio_to_vertex_linear: f64,
    /// Claim 2: "slow TF update" if preint3d's cold build takes at least this many times
    /// poly2's.
    pub c2_min_build_ratio: f64,
    /// Claim 2: "high memory" if preint3d's table is at least this many times poly2's.
    pub c2_min_memory_ratio: f64,
    /// Claim 2: "accurate only for small tetrahedra" if the thickest-bin RMSE is at least
    /// this many times the thinnest-bin RMSE.
    pub c2_min_thick_to_thin: f64,
    /// Claim 3: poly2's TF change is "faster" if its cold build is at least this many times
    /// faster than preint3d's.
    pub c3_min_update_speedup: f64,
    /// Claim 3: "high image quality" if poly2's image RMSE is at most this many times
    /// preint3d's.
    pub c3_max_error_ratio: f64,
    /// Claim 4: 4 slices suffice for a cubic if poly3-slice's RMSE is at most this many
    /// times the best cubic's (poly3-lsq).
    pub c4_max_slice_over_lsq: f64,
    /// Claim 5: normalisation helps at a precision if the raw RMSE is at least this many
    /// times the normalised one.
    pub c5_min_gain: f64,
    /// Claim 6: lsq is "optimal" if its RMSE is at most slice's times this (every order, TF).
    pub c6_max_lsq_over_slice: f64,
    /// Claim 7: opacity is "exact" if the α max error of every poly* table is at most this.
    pub c7_max_alpha_error: f64,
    /// Claim 8: "high error with few blends" if hw-u12's max error at 2 blends is at least
    /// this many times its best.
    pub c8_min_few_blend_factor: f64,
    /// Claim 8: "8 bits too low" if hw-u8's best max error is at least this.
    pub c8_min_u8_error: f64,
    /// Claim 8: "no problem with floating point" if the f32 blend build's best max error is
    /// at most this.
    pub c8_max_float_error: f64,
    /// Claim 9: grouping 4 blends gives "a speedup of approximately 2" if the speedup is at
    /// least this.
    pub c9_min_speedup: f64,
    /// Claim 10: "speedup of about 700 %" holds if hardware is at least this many times
    /// faster than software.
    pub c10_min_speedup: f64,
    /// Claim 10: "relatively low error" if hw-u12's max error vs direct is at most this.
    pub c10_max_error: f64,
    /// Claim 11: a float framebuffer "improves accuracy" if the u8 framebuffer's image RMSE
    /// is at least this many times the f32 one's.
    pub c11_min_fb_ratio: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            c1_max_ratio_to_vertex_linear: 0.5,
            c2_min_build_ratio: 2.0,
            c2_min_memory_ratio: 4.0,
            c2_min_thick_to_thin: 2.0,
            c3_min_update_speedup: 2.0,
            c3_max_error_ratio: 2.0,
            c4_max_slice_over_lsq: 2.0,
            c5_min_gain: 1.1,
            c6_max_lsq_over_slice: 1.0,
            c7_max_alpha_error: 1e-3,
            c8_min_few_blend_factor: 2.0,
            c8_min_u8_error: 2.0 / 255.0,
            c8_max_float_error: 1e-3,
            c9_min_speedup: 1.5,
            c10_min_speedup: 3.5,
            c10_max_error: 1e-2,
            c11_min_fb_ratio: 2.0,
        }
    }
}

/// A computed verdict.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Every measured part holds.
    Holds,
    /// Some parts hold, or it holds only in some cases.
    Caveat,
    /// No part holds.
    DoesNotHold,
    /// The inputs for it were not measured.
    NotMeasured,
}

impl Verdict {
    /// The report's word.
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::Caveat => "holds with a caveat",
            Verdict::DoesNotHold => "does not hold",
            Verdict::NotMeasured => "not measured",
        }
    }

    /// The verdict of parts that each hold or not.
    pub fn of(parts: &[bool]) -> Verdict {
        if parts.is_empty() {
            Verdict::NotMeasured
        } else if parts.iter().all(|&p| p) {
            Verdict::Holds
        } else if parts.iter().any(|&p| p) {
            Verdict::Caveat
        } else {
            Verdict::DoesNotHold
        }
    }
}

/// One row of the report.
#[derive(Clone, Debug)]
pub struct ClaimVerdict {
    /// Claim number.
    pub claim: u32,
    /// The claim in a few words.
    pub text: &'static str,
    /// What was measured.
    pub measured: String,
    /// The figures.
    pub figures: String,
    /// The threshold(s) the verdict applies.
    pub threshold: String,
    /// The verdict.
    pub verdict: Verdict,
    /// The command that reproduces it.
    pub command: &'static str,
    /// Plots (paths relative to the report).
    pub plots: Vec<String>,
}

/// Everything the report reads.
#[derive(Clone, Debug, Default)]
pub struct Inputs {
    /// Segment sweep rows, every TF.
    pub segments: Vec<Row>,
    /// Image sweep rows (main job).
    pub images: Vec<SweepRow>,
    /// Timing sweep rows over the paper's five sizes.
    pub sizes: Vec<SweepRow>,
    /// Targeted measurements.
    pub measurements: Vec<ClaimRow>,
    /// Plot paths relative to the report, by name (`pareto`, `claim2`, …).
    pub plots: Vec<(String, String)>,
}

impl Inputs {
    fn seg(&self, tf: &str, label: &str, metric: &str, channel: &str) -> Option<f64> {
        self.segments
            .iter()
            .find(|r| {
                r.tf == tf
                    && r.label == label
                    && r.metric == metric
                    && r.channel == channel
                    && r.tau_bin == "all"
            })
            .map(|r| r.value)
    }

    fn tfs(&self) -> Vec<String> {
        let mut v: Vec<String> = self.segments.iter().map(|r| r.tf.clone()).collect();
        v.sort();
        v.dedup();
        v
    }

    fn meas(&self, claim: u32, what: &str, tf: &str, config: &str, x: f64) -> Option<f64> {
        self.measurements
            .iter()
            .find(|r| {
                r.claim == claim && r.what == what && r.tf == tf && r.config == config && r.x == x
            })
            .map(|r| r.value)
    }

    /// Image rows of the main views (MPVO, screen, f32 framebuffer and tables), by label.
    fn image(&self, label: &str) -> Vec<&SweepRow> {
        self.images
            .iter()
            .filter(|r| {
                r.status == "ok"
                    && r.label == label
                    && r.sort == "mpvo"
                    && (r.interp == "screen" || r.interp == "-")
                    && r.framebuffer == "f32"
                    && r.rmse.is_finite()
            })
            .collect()
    }

    fn plot(&self, name: &str) -> Vec<String> {
        self.plots
            .iter()
            .filter(|(n, _)| n == name)
            .map(|(_, p)| p.clone())
            .collect()
    }
}

/// Seconds with a unit that keeps three significant digits.
fn secs(v: f64) -> String {
    if !v.is_finite() {
        "n/a".into()
    } else if v >= 1.0 {
        format!("{v:.2} s")
    } else if v >= 1e-3 {
        format!("{:.3} ms", v * 1e3)
    } else {
        format!("{:.1} µs", v * 1e6)
    }
}

fn e(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2e}")
    } else {
        "n/a".into()
    }
}

/// Computes every verdict.
pub fn evaluate(i: &Inputs, t: &Thresholds) -> Vec<ClaimVerdict> {
    let mut out = Vec::new();
    let views = |rows: &[&SweepRow]| -> Vec<(String, String)> {
        let mut v: Vec<(String, String)> = rows
            .iter()
            .map(|r| (r.scene.clone(), r.camera.clone()))
            .collect();
        v.sort();
        v.dedup();
        v
    };

    // 1. vertex-linear vs the table methods, per view.
    {
        let vl = i.image("vertex-linear");
        let mut parts = Vec::new();
        let mut figs = String::new();
        for (scene, cam) in views(&vl) {
            let base = vl
                .iter()
                .find(|r| r.scene == scene && r.camera == cam)
                .map(|r| r.rmse)
                .unwrap_or(f64::NAN);
            let _ = write!(figs, "{scene} ({cam}): vertex-linear {}", e(base));
            for label in [
                "stein",
                "poly2-slice-f32",
                "poly4-slice-f32",
                "preint3d-f32",
            ] {
                if let Some(r) = i
                    .image(label)
                    .into_iter()
                    .find(|r| r.scene == scene && r.camera == cam)
                {
                    let ratio = r.rmse / base;
                    if label != "stein" {
                        parts.push(ratio <= t.c1_max_ratio_to_vertex_linear);
                    }
                    let _ = write!(figs, ", {label} {} (×{:.3})", e(r.rmse), ratio);
                }
            }
            figs.push_str("; ");
        }
        out.push(ClaimVerdict {
            claim: 1,
            text: "Shirley–Tuchman vertex-linear PT is the baseline; slice/table lookups improve on it",
            measured: "image RMSE against the ray-cast reference (MPVO order), vertex-linear vs poly2, poly4, preint3d (stein shown, not judged)".into(),
            figures: figs,
            threshold: format!("each table method's RMSE ≤ {} × vertex-linear's, in every view", t.c1_max_ratio_to_vertex_linear),
            verdict: Verdict::of(&parts),
            command: "ptbench sweep --preset default",
            plots: i.plot("pareto"),
        });
    }

    // 2. preint3d: slow update, high memory, accurate only for small tetrahedra.
    {
        let mut parts = Vec::new();
        let mut figs = String::new();
        let tf = "smooth";
        if let (Some(bp), Some(bq)) = (
            i.seg(tf, "preint3d-f32", "build_time", "-"),
            i.seg(tf, "poly2-slice-f32", "build_time", "-"),
        ) {
            parts.push(bp >= t.c2_min_build_ratio * bq);
            let _ = write!(
                figs,
                "cold build on `{tf}`: preint3d {} vs poly2 {} (×{:.1}); ",
                secs(bp),
                secs(bq),
                bp / bq
            );
        }
        if let (Some(mp), Some(mq)) = (
            i.seg(tf, "preint3d-f32", "memory", "-"),
            i.seg(tf, "poly2-slice-f32", "memory", "-"),
        ) {
            parts.push(mp >= t.c2_min_memory_ratio * mq);
            let _ = write!(
                figs,
                "memory {:.1} MiB vs {:.1} MiB (×{:.1}); ",
                mp / 1048576.0,
                mq / 1048576.0,
                mp / mq
            );
        }
        for tfn in ["smooth", "spiky"] {
            let sizes: Vec<f64> = {
                let mut v: Vec<f64> = i
                    .measurements
                    .iter()
                    .filter(|r| {
                        r.claim == 2
                            && r.what == "rmse_vs_table_size"
                            && r.tf == tfn
                            && r.config == "preint3d"
                    })
                    .map(|r| r.x)
                    .collect();
                v.sort_by(f64::total_cmp);
                v
            };
            if let Some(&n) = sizes.last() {
                let cfg = format!("preint3d-n{n}");
                let bins: Vec<&ClaimRow> = i
                    .measurements
                    .iter()
                    .filter(|r| {
                        r.claim == 2 && r.what == "rmse_by_l" && r.tf == tfn && r.config == cfg
                    })
                    .collect();
                if let (Some(thin), Some(thick)) = (bins.first(), bins.last()) {
                    let ratio = thick.value / thin.value;
                    parts.push(ratio >= t.c2_min_thick_to_thin);
                    let _ = write!(
                        figs,
                        "`{tfn}` {n}²×64: RMSE {} in the thinnest eighth of l, {} in the thickest (×{ratio:.1}); ",
                        e(thin.value),
                        e(thick.value)
                    );
                }
                let by_size: Vec<String> = sizes
                    .iter()
                    .map(|&s| {
                        format!(
                            "{}: {}",
                            s,
                            e(i.meas(2, "rmse_vs_table_size", tfn, "preint3d", s)
                                .unwrap_or(f64::NAN))
                        )
                    })
                    .collect();
                let _ = write!(figs, "RMSE by table size {}; ", by_size.join(", "));
            }
        }
        out.push(ClaimVerdict {
            claim: 2,
            text: "3D pre-integration table: slow TF update, high memory, accurate only for small tetrahedra",
            measured: "cold build time and table bytes of preint3d vs poly2 (segment sweep); segment RMSE of preint3d by thickness bin and vs table size".into(),
            figures: figs,
            threshold: format!("build ≥ {}× poly2's, memory ≥ {}× poly2's, thickest-bin RMSE ≥ {}× thinnest (each TF)", t.c2_min_build_ratio, t.c2_min_memory_ratio, t.c2_min_thick_to_thin),
            verdict: Verdict::of(&parts),
            command: "ptbench run (claims measurements); ptbench segments --tf smooth --methods preint3d,poly2",
            plots: i.plot("claim2"),
        });
    }

    // 3. poly: faster TF update, high image quality.
    {
        let mut parts = Vec::new();
        let mut figs = String::new();
        for tf in i.tfs() {
            if let (Some(bp), Some(bq)) = (
                i.seg(&tf, "preint3d-f32", "build_time", "-"),
                i.seg(&tf, "poly2-slice-f32", "build_time", "-"),
            ) {
                parts.push(bp / bq >= t.c3_min_update_speedup);
                let _ = write!(
                    figs,
                    "`{tf}`: TF change poly2 {}, preint3d {} (×{:.1}); ",
                    secs(bq),
                    secs(bp),
                    bp / bq
                );
            }
        }
        let p3 = i.image("preint3d-f32");
        for (scene, cam) in views(&p3) {
            let a = p3
                .iter()
                .find(|r| r.scene == scene && r.camera == cam)
                .map(|r| r.rmse);
            let b = i
                .image("poly2-slice-f32")
                .into_iter()
                .find(|r| r.scene == scene && r.camera == cam)
                .map(|r| r.rmse);
            if let (Some(a), Some(b)) = (a, b) {
                parts.push(b <= t.c3_max_error_ratio * a);
                let _ = write!(
                    figs,
                    "image {scene} ({cam}): poly2 {} vs preint3d {}; ",
                    e(b),
                    e(a)
                );
            }
        }
        out.push(ClaimVerdict {
            claim: 3,
            text: "Polynomials in l with 2D tables: high image quality and a faster TF update",
            measured: "cold build (= the cost of a TF change) of poly2 vs preint3d per TF (segment sweep); image RMSE poly2 vs preint3d".into(),
            figures: figs,
            threshold: format!("preint3d build ≥ {}× poly2's; poly2 image RMSE ≤ {}× preint3d's", t.c3_min_update_speedup, t.c3_max_error_ratio),
            verdict: Verdict::of(&parts),
            command: "ptbench segments --tf smooth --methods poly2,preint3d; ptbench sweep --preset default",
            plots: i.plot("pareto"),
        });
    }

    // 4. Four slices for cubic polynomials.
    {
        let mut parts = Vec::new();
        let mut figs = String::new();
        for tf in i.tfs() {
            if let (Some(s), Some(l)) = (
                i.seg(&tf, "poly3-slice-f32", "rmse", "rgba"),
                i.seg(&tf, "poly3-lsq-f32", "rmse", "rgba"),
            ) {
                parts.push(s <= t.c4_max_slice_over_lsq * l);
                let p2 = i
                    .seg(&tf, "poly2-slice-f32", "rmse", "rgba")
                    .unwrap_or(f64::NAN);
                let p4 = i
                    .seg(&tf, "poly4-slice-f32", "rmse", "rgba")
                    .unwrap_or(f64::NAN);
                let _ = write!(
                    figs,
                    "`{tf}`: poly3 through 4 slices {} vs best cubic (lsq) {} (×{:.2}); poly2 {}, poly4 {}; ",
                    e(s),
                    e(l),
                    s / l,
                    e(p2),
                    e(p4)
                );
            }
        }
        out.push(ClaimVerdict {
            claim: 4,
            text: "Only 4 slices are needed for cubic polynomials (quadratic on GeForce 4, quartic on Radeon 8500)",
            measured: "segment RMSE of poly3 through 4 thickness slices against the least-squares cubic over many thicknesses".into(),
            figures: figs,
            threshold: format!("poly3-slice RMSE ≤ {}× poly3-lsq, every TF", t.c4_max_slice_over_lsq),
            verdict: Verdict::of(&parts),
            command: "ptbench segments --tf smooth --methods poly2,poly3,poly4 --fit slice,lsq",
            plots: i.plot("segments"),
        });
    }

    // 5. Normalisation at limited precision.
    {
        let mut parts = Vec::new();
        let mut figs = String::new();
        for tf in ["smooth", "spiky"] {
            for p in ["u8", "u12", "u16"] {
                for m in ["poly2", "poly4"] {
                    let a = i.meas(5, "rmse", tf, &format!("{m}-{p}-normalised"), 0.0);
                    let b = i.meas(5, "rmse", tf, &format!("{m}-{p}-raw"), 0.0);
                    if let (Some(a), Some(b)) = (a, b) {
                        let g = b / a;
                        parts.push(g >= t.c5_min_gain);
                        let _ = write!(figs, "`{tf}` {m} {p}: ×{g:.2}; ");
                    }
                }
            }
        }
        out.push(ClaimVerdict {
            claim: 5,
            text: "Limited texture precision could be a problem ⇒ normalise the coefficients",
            measured: "segment RMSE of poly2/poly4 with raw vs normalised (scale and bias per order) coefficients at u8, u12, u16; the figure is raw ÷ normalised".into(),
            figures: figs,
            threshold: format!("raw RMSE ≥ {}× normalised at each precision", t.c5_min_gain),
            verdict: Verdict::of(&parts),
            command: "ptbench segments --tf smooth --methods poly2,poly4 --precision u8,u12,u16 [--no-normalize]",
            plots: i.plot("claim5"),
        });
    }

    // 6. lsq vs slice.
    {
        let mut parts = Vec::new();
        let mut figs = String::new();
        for tf in i.tfs() {
            let mut ratios = Vec::new();
            for order in 1..=4 {
                let s = i.seg(&tf, &format!("poly{order}-slice-f32"), "rmse", "rgba");
                let l = i.seg(&tf, &format!("poly{order}-lsq-f32"), "rmse", "rgba");
                if let (Some(s), Some(l)) = (s, l) {
                    parts.push(l <= t.c6_max_lsq_over_slice * s);
                    ratios.push(format!("poly{order} ×{:.2}", l / s));
                }
            }
            let bs = i.seg(&tf, "poly4-slice-f32", "build_time", "-");
            let bl = i.seg(&tf, "poly4-lsq-f32", "build_time", "-");
            if !ratios.is_empty() {
                let _ = write!(figs, "`{tf}` lsq ÷ slice RMSE: {}", ratios.join(", "));
                if let (Some(bs), Some(bl)) = (bs, bl) {
                    let _ = write!(
                        figs,
                        "; poly4 cold build lsq {} vs slice {}",
                        secs(bl),
                        secs(bs)
                    );
                }
                figs.push_str("; ");
            }
        }
        out.push(ClaimVerdict {
            claim: 6,
            text: "The optimal approximation is a least-squares fit of the chromaticity, infeasible in 2002",
            measured: "segment RMSE of lsq vs slice fits at orders 1–4 per TF, and their cold build times (the cost 'infeasible' referred to)".into(),
            figures: figs,
            threshold: format!("lsq RMSE ≤ {}× slice's at every order and TF", t.c6_max_lsq_over_slice),
            verdict: Verdict::of(&parts),
            command: "ptbench segments --tf smooth --fit slice,lsq",
            plots: i.plot("segments"),
        });
    }

    // 7. Opacity exact from ∫ρ and 1−exp.
    {
        let mut parts = Vec::new();
        let mut figs = String::new();
        for tf in i.tfs() {
            let worst = (0..=4)
                .filter_map(|o| i.seg(&tf, &format!("poly{o}-slice-f32"), "max_abs", "a"))
                .fold(f64::NAN, f64::max);
            if worst.is_finite() {
                parts.push(worst <= t.c7_max_alpha_error);
                let _ = write!(figs, "`{tf}`: α max error {}; ", e(worst));
            }
        }
        out.push(ClaimVerdict {
            claim: 7,
            text: "Opacity is reconstructed exactly from ∫ρ and a 1−exp lookup",
            measured: "largest α error of the poly* tables (2D ρ̄ table, bilinear, + 1−exp) against exact, over stratified segments, per TF".into(),
            figures: figs,
            threshold: format!("α max error ≤ {} on every TF", e(t.c7_max_alpha_error)),
            verdict: Verdict::of(&parts),
            command: "ptbench segments --tf spiky --methods poly2",
            plots: i.plot("segments"),
        });
    }

    // 8. Hardware build by blending.
    {
        let mut parts = Vec::new();
        let mut figs = String::new();
        let series = |cfg: &str| -> Vec<(f64, f64)> {
            i.measurements
                .iter()
                .filter(|r| r.claim == 8 && r.what == "build_error_max" && r.config == cfg)
                .map(|r| (r.x, r.value))
                .collect()
        };
        let best = |s: &[(f64, f64)]| s.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let (u8s, u12s, f32s) = (series("hw-u8"), series("hw-u12"), series("hw-f32"));
        if !u12s.is_empty() {
            let at2 = u12s
                .iter()
                .find(|p| p.0 == 2.0)
                .map(|p| p.1)
                .unwrap_or(f64::NAN);
            let b = best(&u12s);
            parts.push(at2 >= t.c8_min_few_blend_factor * b);
            let _ = write!(
                figs,
                "hw-u12 max error {} at 2 blends, best {} (×{:.1}); ",
                e(at2),
                e(b),
                at2 / b
            );
        }
        if !u8s.is_empty() {
            let b = best(&u8s);
            parts.push(b >= t.c8_min_u8_error);
            let _ = write!(
                figs,
                "hw-u8 best max error {} ({:.1}/255); ",
                e(b),
                b * 255.0
            );
        }
        if !f32s.is_empty() {
            let b = best(&f32s);
            parts.push(b <= t.c8_max_float_error);
            let _ = write!(figs, "f32 blending best max error {}; ", e(b));
        }
        figs.push_str("CPU emulation of the blending by blend steps");
        // The GPU's own blending (doubling plan): u8 targets too coarse, float targets
        // adding nothing to the plan's own error (the CPU doubling in f64).
        let gm = |c: &str| i.meas(8, "build_error_max", "smooth", c, 0.0);
        if let (Some(g8), Some(g32), Some(dbl)) = (gm("gpu-u8"), gm("gpu-f32"), gm("doubling")) {
            parts.push(g8 >= t.c8_min_u8_error);
            parts.push((g32 - dbl).abs() <= t.c8_max_float_error);
            let _ = write!(
                figs,
                "; the GPU's blending build (doubling plan, fixed-function \"over\" into the \
                 target format): max error Rgba8Unorm {} ({:.1}/255){}, Rgba32Float {} against \
                 the same plan's {} in f64 (float blending adds {})",
                e(g8),
                g8 * 255.0,
                gm("gpu-u12").map_or(String::new(), |x| format!(
                    ", Rgba16Unorm at 12 bits {}",
                    e(x)
                )),
                e(g32),
                e(dbl),
                e((g32 - dbl).abs())
            );
        } else {
            figs.push_str("; no Vulkan adapter here: no GPU blending figure");
        }
        out.push(ClaimVerdict {
            claim: 8,
            text: "Hardware pre-integration by blending: high error with few blends, 8 bits too low, no problem in floating point",
            measured: "largest error of the slices built by blending (three thicknesses l_max/3, 2·l_max/3, l_max; 64² grid in `ptbench run`) against direct, by blend steps 1–64, with every blend rounded to u8, u12 or f32; and, where a Vulkan adapter exists, the GPU's own blending build of the same slices (doubling plan) into Rgba8Unorm, Rgba16Unorm and Rgba32Float targets, beside the same plan in f64".into(),
            figures: figs,
            threshold: format!("hw-u12 error at 2 blends ≥ {}× its best; hw-u8 best ≥ {}; f32 best ≤ {}; where a Vulkan adapter exists, the GPU build into Rgba8Unorm ≥ {} and into Rgba32Float within {} of the f64 doubling plan", t.c8_min_few_blend_factor, e(t.c8_min_u8_error), e(t.c8_max_float_error), e(t.c8_min_u8_error), e(t.c8_max_float_error)),
            verdict: Verdict::of(&parts),
            command: "ptbench segments --tf smooth --methods poly2 --build hw-u8,hw-u12 --blend-steps N",
            plots: i.plot("claim8"),
        });
    }

    // 9. 12 bits as two 8-bit values, 4 blends per step.
    {
        let mut parts = Vec::new();
        let mut figs = String::new();
        let t1 = i.meas(9, "build_time", "smooth", "hw-u12-group1", 16.0);
        let t4 = i.meas(9, "build_time", "smooth", "hw-u12-group4", 16.0);
        let e1 = i.meas(9, "build_error_max", "smooth", "hw-u12-group1", 16.0);
        let e4 = i.meas(9, "build_error_max", "smooth", "hw-u12-group4", 16.0);
        if let (Some(t1), Some(t4)) = (t1, t4) {
            let s = t1 / t4;
            parts.push(s >= t.c9_min_speedup);
            let _ = write!(
                figs,
                "CPU emulation, 16 blends per slice: one framebuffer write per blend {}, per 4 blends {} (speedup ×{s:.2}); ",
                secs(t1),
                secs(t4)
            );
        }
        if let (Some(e1), Some(e4)) = (e1, e4) {
            let _ = write!(figs, "max error vs direct {} and {}; ", e(e1), e(e4));
        }
        figs.push_str("no GPU figure (the pass count falls 4×; a GPU measures the real speedup)");
        out.push(ClaimVerdict {
            claim: 9,
            text: "12-bit values in the pixel shader, stored as two 8-bit values; 4 blends in one step ⇒ speedup ≈ 2",
            measured: "the hw-u12 build with the framebuffer rounded after every blend vs after every 4 blends (kept in f32 in between): time and error".into(),
            figures: figs,
            threshold: format!("speedup ≥ {} (CPU emulation)", t.c9_min_speedup),
            verdict: Verdict::of(&parts),
            command: "ptbench run (claims measurements)",
            plots: Vec::new(),
        });
    }

    // 10. Hardware vs software pre-integration.
    {
        let mut parts = Vec::new();
        let mut figs = String::new();
        let bt = |b: &str| i.meas(10, "build_time", "smooth", b, 0.0);
        let be = |b: &str| i.meas(10, "build_error_max", "smooth", b, 0.0);
        if let (Some(hw), Some(direct)) = (bt("hw-u12"), bt("direct")) {
            parts.push(direct / hw >= t.c10_min_speedup);
            let _ = write!(
                figs,
                "emulated hw-u12 {} vs direct {} (×{:.1}); ",
                secs(hw),
                secs(direct),
                direct / hw
            );
            let fastest = ["incremental", "doubling"]
                .iter()
                .filter_map(|b| bt(b).map(|t| (b, t)))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((b, tb)) = fastest {
                parts.push(tb / hw >= t.c10_min_speedup);
                let _ = write!(
                    figs,
                    "vs the fastest software build ({b}) {} (×{:.2}); ",
                    secs(tb),
                    tb / hw
                );
            }
        }
        if let Some(err) = be("hw-u12") {
            parts.push(err <= t.c10_max_error);
            let _ = write!(figs, "hw-u12 max error vs direct {}", e(err));
            for b in ["incremental", "doubling"] {
                if let Some(x) = be(b) {
                    let _ = write!(figs, ", {b} {}", e(x));
                }
            }
            figs.push_str("; ");
        }
        // The GPU's own build: it decides the verdict only on a real GPU.
        match (bt("gpu"), i.meas(10, "gpu_emulated", "smooth", "gpu", 0.0)) {
            (Some(g), Some(emulated)) => {
                let real = emulated == 0.0;
                if let Some(direct) = bt("direct") {
                    if real {
                        parts.push(direct / g >= t.c10_min_speedup);
                    }
                    let _ = write!(
                        figs,
                        "GPU build (doubling by blending, f32 targets) {} (×{:.1} vs direct){}",
                        secs(g),
                        direct / g,
                        if real {
                            ""
                        } else {
                            " on lavapipe, CPU-emulated: not a GPU figure"
                        }
                    );
                }
                if let Some(err) = be("gpu") {
                    if real {
                        parts.push(err <= t.c10_max_error);
                    }
                    let _ = write!(figs, ", max error vs direct {}", e(err));
                }
                if !real {
                    figs.push_str("; the verdict rests on the CPU emulation (no GPU figure)");
                }
            }
            _ => figs.push_str(
                "CPU emulation of the hardware build (no Vulkan adapter here: no GPU figure)",
            ),
        }
        out.push(ClaimVerdict {
            claim: 10,
            text: "Hardware vs software pre-integration: speedup of about 700 %, relatively low error",
            measured: "cold build of a 64-slice table set (64² grid) by the emulated hw-u12 blending build vs the software builds direct, incremental, doubling, and by the GPU's own blending build where an adapter exists; error vs direct".into(),
            figures: figs,
            threshold: format!("hw ≥ {}× faster than direct and than the fastest software build; hw-u12 max error ≤ {}", t.c10_min_speedup, e(t.c10_max_error)),
            verdict: Verdict::of(&parts),
            command: "ptbench run (claims measurements); fits/examples/preint_builds.rs",
            plots: Vec::new(),
        });
    }

    // 11. Frame rates of §5 and the float framebuffer.
    {
        let mut parts = Vec::new();
        let mut figs = String::new();
        for (name, tets, fps) in crate::figures::PAPER_FPS {
            let near = i
                .sizes
                .iter()
                .filter(|r| r.status == "ok" && r.label == "poly2-slice-f32")
                .min_by_key(|r| r.tets.abs_diff(*tets));
            if let Some(r) = near.filter(|r| r.tets.abs_diff(*tets) * 20 < *tets) {
                parts.push(r.fps() >= *fps);
                let _ = write!(
                    figs,
                    "{name} ({} tets): {:.2} fps here vs {fps} in 2002; ",
                    r.tets,
                    r.fps()
                );
            }
        }
        // The same view and method with another framebuffer.
        let twin = |u: &SweepRow, fb: &str| {
            i.images.iter().find(|f| {
                f.status == "ok"
                    && f.framebuffer == fb
                    && f.rmse.is_finite()
                    && f.label == u.label
                    && f.scene == u.scene
                    && f.camera == u.camera
                    && f.sort == u.sort
                    && f.interp == u.interp
                    && f.size == u.size
                    && f.device == u.device
            })
        };
        for u in i
            .images
            .iter()
            .filter(|r| r.status == "ok" && r.framebuffer == "u8" && r.rmse.is_finite())
        {
            // Float framebuffers, f32 and the f16 of 2002-era float hardware, each against
            // the u8 one.
            for fb in ["f32", "f16"] {
                let Some(f) = twin(u, fb) else { continue };
                parts.push(u.rmse >= t.c11_min_fb_ratio * f.rmse);
                let _ = write!(
                    figs,
                    "{} {} ({}): u8 framebuffer {} vs {fb} {} (×{:.1}); ",
                    u.scene,
                    u.label,
                    u.camera,
                    e(u.rmse),
                    e(f.rmse),
                    u.rmse / f.rmse
                );
            }
        }
        figs.push_str("frame rates are this machine's CPU cores (ptbench PT, poly2) against the paper's 2002 GPUs: no GPU figure yet");
        out.push(ClaimVerdict {
            claim: 11,
            text: "The frame rates of §5; a floating-point framebuffer improves accuracy",
            measured: "fps at 1280×960 with poly2 on generated meshes of the paper's five sizes (timing sweep); image RMSE with the u8 framebuffer (every blend rounded) vs the f32 and f16 ones".into(),
            figures: figs,
            threshold: format!("fps ≥ the paper's at each size; u8 framebuffer RMSE ≥ {}× the float one's (f32, f16)", t.c11_min_fb_ratio),
            verdict: Verdict::of(&parts),
            command: "ptbench sweep --preset paper-sizes; ptbench sweep --preset default",
            plots: i.plot("fps"),
        });
    }
    out
}

/// The report as Markdown.
pub fn markdown(
    verdicts: &[ClaimVerdict],
    t: &Thresholds,
    prov: &Provenance,
    sources: &[String],
) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "# Claims of the slides, measured\n");
    let _ = writeln!(
        o,
        "Generated by `{}` at commit {} on {} ({}). Every verdict is computed from the figures \
         against the threshold in its row (`harness/src/claims.rs`, `Thresholds`); none is typed.\n",
        prov.command, prov.commit, prov.machine, prov.date
    );
    let _ = writeln!(
        o,
        "| # | claim | verdict | figures | threshold |\n|---|---|---|---|---|"
    );
    for v in verdicts {
        let _ = writeln!(
            o,
            "| {} | {} | **{}** | {} | {} |",
            v.claim,
            v.text,
            v.verdict.text(),
            v.figures.replace('|', "/"),
            v.threshold
        );
    }
    let _ = writeln!(o, "\n## Details\n");
    for v in verdicts {
        let _ = writeln!(o, "### {}. {}\n", v.claim, v.text);
        let _ = writeln!(
            o,
            "- **Verdict: {}** (threshold: {})",
            v.verdict.text(),
            v.threshold
        );
        let _ = writeln!(o, "- Measured: {}", v.measured);
        let _ = writeln!(o, "- Figures: {}", v.figures);
        let _ = writeln!(o, "- Reproduce: `{}`", v.command);
        for p in &v.plots {
            let _ = writeln!(o, "- Plot: [{p}]({p})");
        }
        o.push('\n');
    }
    let _ = writeln!(o, "## Inputs\n");
    for s in sources {
        let _ = writeln!(o, "- `{s}`");
    }
    let _ = writeln!(o, "\nThresholds: `{t:?}`");
    o
}

/// Draws the plots of the measurements into `dir`; returns `(name, path)` pairs.
pub fn plots(
    rows: &[ClaimRow],
    dir: &Path,
    source: &Path,
) -> anyhow::Result<Vec<(String, PathBuf)>> {
    crate::plot::ensure_font();
    std::fs::create_dir_all(dir)?;
    let mut out = Vec::new();
    // Claim 2: RMSE by thickness, and vs table size, one line per config and TF.
    let by_l = claim_series(rows, 2, "rmse_by_l", true);
    if !by_l.is_empty() {
        let p = dir.join("claim2_error_vs_thickness.png");
        line_plot(
            &p,
            "claim 2: segment RMSE vs thickness l (preint3d and poly2, by table size)",
            "thickness l (bin centre, world units; l_max = 1)",
            "RMSE of RGBA vs exact",
            &by_l,
            false,
        )?;
        crate::figures::write_caption(
            &p,
            "Segment RMSE (premultiplied RGBA against exact) of preint3d (64 thickness slices, linear axis) and poly2 per eighth of the thickness range, for each table size n (n² scalar texels).",
            source,
        )?;
        out.push(("claim2".into(), p));
        let p = dir.join("claim2_error_vs_table_size.png");
        line_plot(
            &p,
            "claim 2: segment RMSE vs table size",
            "texels per scalar axis",
            "RMSE of RGBA vs exact",
            &claim_series(rows, 2, "rmse_vs_table_size", true),
            true,
        )?;
        crate::figures::write_caption(
            &p,
            "Segment RMSE of preint3d and poly2 against exact vs the texels per scalar axis.",
            source,
        )?;
        out.push(("claim2".into(), p));
    }
    // Claim 8: build error vs blend steps.
    let series = claim_series(rows, 8, "build_error_max", false);
    if !series.is_empty() {
        let p = dir.join("claim8_build_error_vs_blends.png");
        line_plot(
            &p,
            "claim 8: blending build, max error vs direct by blend steps",
            "blending operations per slice",
            "max abs error of the slices vs direct",
            &series,
            true,
        )?;
        crate::figures::write_caption(
            &p,
            "Largest error of the slices built by slice-by-slice blending (each blend rounded to u8, u12 or f32) against the direct build, vs blend steps per slice.",
            source,
        )?;
        out.push(("claim8".into(), p));
    }
    // Claim 5: raw / normalised RMSE by precision.
    let mut ks: Vec<(String, String)> = rows
        .iter()
        .filter(|r| r.claim == 5)
        .filter_map(|r| {
            let m = r.config.split('-').next()?.to_string();
            Some((r.tf.clone(), m))
        })
        .collect();
    ks.sort();
    ks.dedup();
    let precs = ["u8", "u12", "u16"];
    let series: Vec<(String, Vec<(f64, f64)>)> = ks
        .iter()
        .map(|(tf, m)| {
            let pts = precs
                .iter()
                .enumerate()
                .filter_map(|(k, p)| {
                    let g = |kind: &str| {
                        rows.iter()
                            .find(|r| {
                                r.claim == 5 && &r.tf == tf && r.config == format!("{m}-{p}-{kind}")
                            })
                            .map(|r| r.value)
                    };
                    Some(((k as f64) * 4.0 + 8.0, g("raw")? / g("normalised")?))
                })
                .collect();
            (format!("{m} {tf}"), pts)
        })
        .collect();
    if !series.is_empty() {
        let p = dir.join("claim5_normalisation_gain.png");
        line_plot(
            &p,
            "claim 5: RMSE without normalisation ÷ with, by texel bits",
            "texel bits (u8, u12, u16)",
            "raw RMSE / normalised RMSE",
            &series,
            false,
        )?;
        crate::figures::write_caption(
            &p,
            "Segment RMSE with raw coefficients divided by the RMSE with normalised ones (scale and bias per order), at 8, 12 and 16 bits per texel channel; above 1, normalisation helps.",
            source,
        )?;
        out.push(("claim5".into(), p));
    }
    Ok(out)
}

/// The measurements `what` of `claim` as one line per configuration (and TF, named in the
/// legend when `with_tf`), in the order measured; values floored at 1e-12 for log axes.
fn claim_series(
    rows: &[ClaimRow],
    claim: u32,
    what: &str,
    with_tf: bool,
) -> Vec<(String, Vec<(f64, f64)>)> {
    let of = |r: &&ClaimRow| r.claim == claim && r.what == what;
    crate::sweep::distinct(rows.iter().filter(of).map(|r| (&r.tf, &r.config)))
        .into_iter()
        .map(|(tf, c)| {
            let name = if with_tf {
                format!("{c} {tf}")
            } else {
                c.clone()
            };
            let pts = rows
                .iter()
                .filter(of)
                .filter(|r| &r.tf == tf && &r.config == c)
                .map(|r| (r.x, r.value.max(1e-12)))
                .collect();
            (name, pts)
        })
        .collect()
}

fn line_plot(
    path: &Path,
    title: &str,
    xd: &str,
    yd: &str,
    series: &[(String, Vec<(f64, f64)>)],
    log_x: bool,
) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, (1100, 750)).into_drawing_area();
    root.fill(&WHITE)?;
    let xs = series.iter().flat_map(|s| s.1.iter().map(|p| p.0));
    let ys: Vec<f64> = series
        .iter()
        .flat_map(|s| s.1.iter().map(|p| p.1))
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    let (y0, y1) = {
        let lo = ys.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = ys.iter().copied().fold(0.0, f64::max);
        if lo.is_finite() {
            (
                10f64.powf(lo.log10().floor()),
                10f64.powf(hi.log10().ceil().max(lo.log10().floor() + 1.0)),
            )
        } else {
            (1e-3, 1.0)
        }
    };
    let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let (x0, x1) = if x0 < x1 {
        (x0, x1)
    } else {
        (x0 - 1.0, x0 + 1.0)
    };
    let mut b = ChartBuilder::on(&root);
    b.caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(75);
    macro_rules! draw {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(xd)
                .y_desc(yd)
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .draw()?;
            crate::figures::draw_lines(&mut chart, series, SeriesLabelPosition::UpperRight)?;
        }};
    }
    if log_x {
        draw!(b.build_cartesian_2d((x0 * 0.8..x1 * 1.25).log_scale(), (y0..y1).log_scale())?);
    } else {
        let pad = 0.05 * (x1 - x0);
        draw!(b.build_cartesian_2d(x0 - pad..x1 + pad, (y0..y1).log_scale())?);
    }
    root.present()?;
    Ok(())
}

impl Thresholds {
    /// Sets the threshold `name` (a field name of [`Thresholds`]) to `value`.
    pub fn set(&mut self, name: &str, value: f64) -> anyhow::Result<()> {
        let f = match name {
            "c1_max_ratio_to_vertex_linear" => &mut self.c1_max_ratio_to_vertex_linear,
            "c2_min_build_ratio" => &mut self.c2_min_build_ratio,
            "c2_min_memory_ratio" => &mut self.c2_min_memory_ratio,
            "c2_min_thick_to_thin" => &mut self.c2_min_thick_to_thin,
            "c3_min_update_speedup" => &mut self.c3_min_update_speedup,
            "c3_max_error_ratio" => &mut self.c3_max_error_ratio,
            "c4_max_slice_over_lsq" => &mut self.c4_max_slice_over_lsq,
            "c5_min_gain" => &mut self.c5_min_gain,
            "c6_max_lsq_over_slice" => &mut self.c6_max_lsq_over_slice,
            "c7_max_alpha_error" => &mut self.c7_max_alpha_error,
            "c8_min_few_blend_factor" => &mut self.c8_min_few_blend_factor,
            "c8_min_u8_error" => &mut self.c8_min_u8_error,
            "c8_max_float_error" => &mut self.c8_max_float_error,
            "c9_min_speedup" => &mut self.c9_min_speedup,
            "c10_min_speedup" => &mut self.c10_min_speedup,
            "c10_max_error" => &mut self.c10_max_error,
            "c11_min_fb_ratio" => &mut self.c11_min_fb_ratio,
            _ => anyhow::bail!(
                "--set {name}: no such threshold; the thresholds are the fields of `Thresholds` \
                 printed at the end of CLAIMS.md (e.g. c7_max_alpha_error)"
            ),
        };
        anyhow::ensure!(
            value.is_finite(),
            "--set {name}={}: give a finite number",
            crate::options::num(value)
        );
        // Every threshold is a ratio of two times, errors or sizes, or an error itself.
        anyhow::ensure!(
            value >= 0.0,
            "--set {name}={}: every threshold is a ratio or an error, never negative; \
             give a number >= 0",
            crate::options::num(value)
        );
        *f = value;
        Ok(())
    }
}

/// Reads the inputs of the report from a results folder laid out by `ptbench run`
/// (`segments/*/segments.csv`, `claims/measurements.csv`, `sweeps/default.csv`,
/// `sweeps/paper-sizes.csv` and the plots beside them); returns them and the files read.
pub fn inputs_from_dir(dir: &Path) -> anyhow::Result<(Inputs, Vec<String>)> {
    let rel = |p: &Path| crate::run::rel(p, dir);
    let mut i = Inputs::default();
    let mut sources = Vec::new();
    let seg_dir = dir.join("segments");
    if seg_dir.is_dir() {
        let mut tfs: Vec<PathBuf> = std::fs::read_dir(&seg_dir)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("segments.csv").is_file())
            .collect();
        tfs.sort();
        for t in tfs {
            let csv = t.join("segments.csv");
            i.segments.extend(crate::sweep::read_csv(&csv)?);
            sources.push(rel(&csv));
            if t.join("pareto.png").is_file() {
                i.plots
                    .push(("segments".into(), rel(&t.join("pareto.png"))));
            }
        }
    }
    let m = dir.join("claims").join("measurements.csv");
    if m.is_file() {
        i.measurements = read_measurements(&m)?;
        sources.push(rel(&m));
    }
    for (name, target) in [("default", 0), ("paper-sizes", 1)] {
        let csv = dir.join("sweeps").join(format!("{name}.csv"));
        if csv.is_file() {
            let rows = crate::sweep_run::read_rows_for(
                &csv,
                "run the sweep again with this ptbench (`ptbench run`, or `ptbench sweep \
                 --preset NAME`), or move the file out of the results folder",
            )?;
            if target == 0 {
                i.images = rows;
            } else {
                i.sizes = rows;
            }
            sources.push(rel(&csv));
        }
    }
    let mut pngs: Vec<PathBuf> = Vec::new();
    for d in [
        dir.join("claims"),
        dir.join("sweeps/default"),
        dir.join("sweeps/paper-sizes"),
    ] {
        if d.is_dir() {
            pngs.extend(
                std::fs::read_dir(&d)?
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|x| x == "png")),
            );
        }
    }
    pngs.sort();
    for p in pngs {
        let f = p
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let name = if f.starts_with("claim2") {
            "claim2"
        } else if f.starts_with("claim5") {
            "claim5"
        } else if f.starts_with("claim8") {
            "claim8"
        } else if f.starts_with("pareto") {
            "pareto"
        } else if f.starts_with("fps") || f.starts_with("phases") {
            "fps"
        } else {
            "sweep"
        };
        i.plots.push((name.into(), rel(&p)));
    }
    // A folder that holds none of them gave a report of eleven "not measured" claims and
    // no error: a wrong --results (a typo, a sub-folder) looked like a run that measured
    // nothing.
    anyhow::ensure!(
        !sources.is_empty(),
        "{}: no results of `ptbench run` here (none of segments/<TF>/segments.csv, \
         claims/measurements.csv, sweeps/default.csv, sweeps/paper-sizes.csv); give --results \
         the folder that `ptbench run --out-dir` wrote (default results), or run it first",
        dir.display()
    );
    Ok((i, sources))
}

/// Options of `ptbench claims`.
#[derive(clap::Args, Clone, Debug)]
pub struct ClaimsArgs {
    /// The results folder of `ptbench run`.
    #[arg(long, default_value = "results")]
    pub results: PathBuf,
    /// Change a threshold, `NAME=VALUE` (repeatable), e.g. `--set c7_max_alpha_error=1e-2`.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Where to write the report (default `<results>/CLAIMS.md`). A curated report (a
    /// `CLAIMS.md` in a folder named `curated`, as `ptbench run --curate` writes it, or one
    /// tracked by git) is never replaced without `--force`: give `--out FILE.md` to write
    /// the new report elsewhere.
    #[arg(long, value_name = "FILE.md")]
    pub out: Option<PathBuf>,
    /// Replace a curated or git-tracked report (`--out` or `<results>/CLAIMS.md`).
    #[arg(long)]
    pub force: bool,
}

/// Why `out` is a report that `ptbench claims` must not replace without `--force`: an
/// existing file in a folder named `curated` (what `ptbench run --curate` writes, the
/// tracked `results/curated/CLAIMS.md`), or one tracked by git. `None` otherwise.
pub fn protected_report(out: &Path) -> Option<String> {
    if !out.is_file() {
        return None;
    }
    let dir = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let curated = std::fs::canonicalize(&dir)
        .unwrap_or_else(|_| dir.clone())
        .file_name()
        .is_some_and(|n| n == "curated");
    if curated {
        return Some("the curated report (written by `ptbench run --curate`)".into());
    }
    let name = out.file_name()?;
    // git is optional: where it is missing or the folder is no work tree, nothing is tracked.
    let tracked = std::process::Command::new("git")
        .arg("ls-files")
        .arg("--error-unmatch")
        .arg("--")
        .arg(name)
        .current_dir(&dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    tracked.then(|| "tracked by git".into())
}

/// Writes the report of `dir` with `t`; returns the verdicts and the path.
pub fn write_report(dir: &Path, t: &Thresholds, out: &Path) -> anyhow::Result<Vec<ClaimVerdict>> {
    let (inputs, sources) = inputs_from_dir(dir)?;
    let v = evaluate(&inputs, t);
    std::fs::write(out, markdown(&v, t, &Provenance::capture(), &sources))
        .with_context(|| format!("{}: cannot write", out.display()))?;
    Ok(v)
}

/// Runs `ptbench claims`: the report again from the CSVs of a results folder, with the
/// thresholds given.
pub fn run(a: &ClaimsArgs) -> anyhow::Result<()> {
    let mut t = Thresholds::default();
    // `--set X=1 --set X=2` took the last value without a word.
    for (j, s) in a.set.iter().enumerate() {
        let name = |s: &str| s.split_once('=').map(|(k, _)| k.trim().to_string());
        if let Some(k) = name(s)
            && let Some(first) = a.set[..j].iter().find(|p| name(p).as_ref() == Some(&k))
        {
            anyhow::bail!(
                "--set {first} and --set {s} set the threshold {k} twice; give each threshold once"
            );
        }
    }
    for s in &a.set {
        let (k, v) = s
            .split_once('=')
            .ok_or_else(|| anyhow::anyhow!("--set {s}: write NAME=VALUE"))?;
        let v: f64 = v
            .trim()
            .parse()
            .map_err(|_| anyhow::anyhow!("--set {s}: '{v}' is not a number"))?;
        t.set(k.trim(), v)?;
    }
    anyhow::ensure!(
        a.results.is_dir(),
        "{}: no such folder; run `ptbench run` first (or give --results)",
        a.results.display()
    );
    let out = a.out.clone().unwrap_or_else(|| a.results.join("CLAIMS.md"));
    crate::outputs::check_folder("--out", &out, false)?;
    if let (false, Some(why)) = (a.force, protected_report(&out)) {
        anyhow::bail!(
            "{} is {why}; `ptbench claims` would replace it{}. Give --out FILE.md to write \
             the report elsewhere, or --force to replace it",
            out.display(),
            if a.out.is_none() {
                " (the default --out is <results>/CLAIMS.md)"
            } else {
                ""
            }
        );
    }
    let v = write_report(&a.results, &t, &out)?;
    for c in &v {
        crate::outln!("claim {:>2}: {:<22} {}", c.claim, c.verdict.text(), c.text);
    }
    crate::outln!("wrote {}", out.display());
    Ok(())
}
