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
    let mut labels: Vec<String> = Vec::new();
    for r in rows {
        if !labels.contains(&r.label) {
            labels.push(r.label.clone());
        }
    }
    let mut methods: Vec<String> = Vec::new();
    for r in rows {
        if !methods.contains(&r.method) {
            methods.push(r.method.clone());
        }
    }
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
    let path = dir.join("pareto.png");
    {
        let root = BitMapBackend::new(&path, (1100, 750)).into_drawing_area();
        root.fill(&WHITE)?;
        let (x0, x1) = log_range(pts.iter().map(|p| p.2));
        let (y0, y1) = log_range(pts.iter().map(|p| p.3));
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("error vs cost, TF '{tf}' (RMSE of premultiplied RGBA vs exact)"),
                ("sans-serif", 22),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("ns per segment, one core (f32 path)")
            .y_desc("RMSE")
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        for (i, m) in methods.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            let mut mp: Vec<(f64, f64, String)> = pts
                .iter()
                .filter(|p| &p.0 == m)
                .map(|p| (p.2, p.3, p.1.clone()))
                .collect();
            mp.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart
                .draw_series(LineSeries::new(
                    mp.iter().map(|p| (p.0, p.1)),
                    color.stroke_width(2),
                ))?
                .label(m.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                });
            chart.draw_series(
                mp.iter()
                    .map(|p| Circle::new((p.0, p.1), 4, color.filled())),
            )?;
            chart.draw_series(mp.iter().map(|p| {
                Text::new(
                    p.2.clone(),
                    (p.0, p.1),
                    ("sans-serif", 12).into_font().color(&BLACK),
                )
            }))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
        root.present()?;
    }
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
    let series: Vec<(String, Vec<(f64, f64)>)> = labels
        .iter()
        .map(|l| {
            let v = (0..TAU_EDGES.len() - 1)
                .filter_map(|b| {
                    let name = format!("[{},{})", TAU_EDGES[b], TAU_EDGES[b + 1]);
                    value(rows, l, "rmse", "rgba", &name).map(|e| (centre(b), e.max(FLOOR)))
                })
                .collect();
            (l.clone(), v)
        })
        .collect();
    let path = dir.join("error_vs_tau.png");
    {
        let root = BitMapBackend::new(&path, (1100, 750)).into_drawing_area();
        root.fill(&WHITE)?;
        let (x0, x1) = log_range(series.iter().flat_map(|s| s.1.iter().map(|p| p.0)));
        let (y0, y1) = log_range(series.iter().flat_map(|s| s.1.iter().map(|p| p.1)));
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("error vs optical depth, TF '{tf}'"),
                ("sans-serif", 22),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("optical depth tau = l * mean extinction (bin centre)")
            .y_desc("RMSE of RGBA in bin")
            .x_label_formatter(&|v| format!("{v:.0e}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        for (i, (l, pts)) in series.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))?
                .label(l.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                });
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerRight)
            .draw()?;
        root.present()?;
    }
    written.push(path);
    Ok(written)
}
