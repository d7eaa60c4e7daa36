//! PNG plots drawn from result CSV rows (never while measuring), with plotters and an
//! embedded DejaVu font (no system fonts needed).

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::sweep::{Row, TAU_EDGES};

static FONT: Once = Once::new();

/// Registers the embedded font once (plotters fails with `FontUnavailable` without one).
pub fn ensure_font() {
    FONT.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

fn value(rows: &[Row], label: &str, metric: &str, channel: &str, bin: &str) -> Option<f64> {
    rows.iter()
        .find(|r| {
            r.label == label && r.metric == metric && r.channel == channel && r.tau_bin == bin
        })
        .map(|r| r.value)
}

/// Error floor for log axes (an error of exactly 0 is drawn here).
const FLOOR: f64 = 1e-17;

fn log_range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = vals
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (1e-3, 1.0);
    }
    (
        10f64.powf(lo.log10().floor()),
        10f64.powf(hi.log10().ceil().max(lo.log10().floor() + 1.0)),
    )
}

/// Draws `pareto.png` (RMSE vs ns per segment on one core, one line per method through its
/// configurations) and `error_vs_tau.png` (RMSE per optical-depth bin, one line per label)
/// into `dir`; returns the paths written.
pub fn segment_plots(rows: &[Row], dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    ensure_font();
    std::fs::create_dir_all(dir)?;
    let tf = rows.first().map(|r| r.tf.clone()).unwrap_or_default();
    let labels = crate::sweep::distinct(rows.iter().map(|r| r.label.clone()));
    let methods = crate::sweep::distinct(rows.iter().map(|r| r.method.clone()));
    let mut written = Vec::new();

    // Pareto: x = ns/segment (1 core), y = RMSE of RGBA.
    let pts: Vec<(String, String, f64, f64)> = labels
        .iter()
        .filter_map(|l| {
            let m = rows.iter().find(|r| &r.label == l)?.method.clone();
            let t = value(rows, l, "throughput_1core", "-", "all")?;
            let e = value(rows, l, "rmse", "rgba", "all")?;
            Some((m, l.clone(), 1e9 / t, e.max(FLOOR)))
        })
        .collect();
    let series: Vec<Series> = methods
        .iter()
        .map(|m| {
            let mut mp: Vec<(f64, f64, String)> = pts
                .iter()
                .filter(|p| &p.0 == m)
                .map(|p| (p.2, p.3, p.1.clone()))
                .collect();
            mp.sort_by(|a, b| a.0.total_cmp(&b.0));
            Series {
                name: m.clone(),
                pts: mp.iter().map(|p| (p.0, p.1)).collect(),
                point_labels: mp.into_iter().map(|p| p.2).collect(),
                radius: 4,
            }
        })
        .collect();
    // The Pareto front over every configuration: drawn, and its points labelled.
    let all: Vec<(f64, f64)> = pts.iter().map(|p| (p.2, p.3)).collect();
    let front = crate::figures::pareto_front(&all);
    let mut series = series;
    for s in &mut series {
        s.point_labels.clear();
    }
    series.push(Series {
        name: "Pareto front".into(),
        pts: front.iter().map(|&i| all[i]).collect(),
        point_labels: front.iter().map(|&i| pts[i].1.clone()).collect(),
        radius: 2,
    });
    let path = dir.join("pareto.png");
    log_log_plot(
        &path,
        &format!("error vs cost, TF '{tf}' (RMSE of premultiplied RGBA vs exact)"),
        ("ns per segment, one core (f32 path)", false),
        "RMSE",
        &series,
        SeriesLabelPosition::UpperRight,
    )?;
    written.push(path);

    // Error vs optical depth.
    let centre = |b: usize| {
        let (lo, hi) = (TAU_EDGES[b], TAU_EDGES[b + 1]);
        if lo == 0.0 {
            hi / 3.0
        } else if hi.is_infinite() {
            lo * 3.0
        } else {
            (lo * hi).sqrt()
        }
    };
    let series: Vec<Series> = labels
        .iter()
        .map(|l| Series {
            name: l.clone(),
            pts: (0..TAU_EDGES.len() - 1)
                .filter_map(|b| {
                    let name = format!("[{},{})", TAU_EDGES[b], TAU_EDGES[b + 1]);
                    value(rows, l, "rmse", "rgba", &name).map(|e| (centre(b), e.max(FLOOR)))
                })
                .collect(),
            point_labels: Vec::new(),
            radius: 3,
        })
        .collect();
    let path = dir.join("error_vs_tau.png");
    log_log_plot(
        &path,
        &format!("error vs optical depth, TF '{tf}'"),
        ("optical depth tau = l * mean extinction (bin centre)", true),
        "RMSE of RGBA in bin",
        &series,
        SeriesLabelPosition::LowerRight,
    )?;
    written.push(path);
    Ok(written)
}

/// One line of a plot: points, optional text at each point, marker radius.
struct Series {
    name: String,
    pts: Vec<(f64, f64)>,
    /// Empty, or one label per point.
    point_labels: Vec<String>,
    radius: i32,
}

/// A 1100×750 log–log chart of `series` (line, markers, optional point labels, legend):
/// the frame both segment plots share. `x` is the axis description and whether its tick
/// labels are written in scientific notation.
fn log_log_plot(
    path: &Path,
    caption: &str,
    x: (&str, bool),
    y_desc: &str,
    series: &[Series],
    legend: SeriesLabelPosition,
) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, (1100, 750)).into_drawing_area();
    root.fill(&WHITE)?;
    let (x0, x1) = log_range(series.iter().flat_map(|s| s.pts.iter().map(|p| p.0)));
    let (y0, y1) = log_range(series.iter().flat_map(|s| s.pts.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
    let sci = |v: &f64| format!("{v:.0e}");
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(x.0).y_desc(y_desc).y_label_formatter(&sci);
    if x.1 {
        mesh.x_label_formatter(&sci);
    }
    mesh.draw()?;
    for (i, s) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(
                s.pts.iter().copied(),
                color.stroke_width(2),
            ))?
            .label(s.name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
            });
        chart.draw_series(
            s.pts
                .iter()
                .map(|&p| Circle::new(p, s.radius, color.filled())),
        )?;
        chart.draw_series(s.point_labels.iter().zip(&s.pts).map(|(t, &p)| {
            Text::new(t.clone(), p, ("sans-serif", 12).into_font().color(&BLACK))
        }))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(legend)
        .draw()?;
    root.present()?;
    Ok(())
}
