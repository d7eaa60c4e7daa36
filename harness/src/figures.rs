//! Figures of image sweeps, drawn from the sweep CSV's rows (never while measuring), each
//! with a caption file beside it (`<plot>.png.txt`: what it shows, the CSV it came from,
//! the command and commit that drew it):
//!
//! - `pareto_<view>.png`: error vs frame time, log-log, one point per configuration, the
//!   Pareto front drawn and its points labelled;
//! - `fps_vs_tets.png`: frames per second vs tetrahedron count, with the paper's five
//!   figures of SPEC §5 beside; `phases.png`: the time per phase, stacked;
//! - `error_vs_table_size.png`, `error_vs_precision.png` where the sweep varies them;
//! - image panels (reference | method | diff with a colour bar), written per case by the
//!   sweep after its timed frames ([`image_panel`]).

use std::path::{Path, PathBuf};

use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;

use crate::plot::ensure_font;
use crate::provenance::Provenance;
use crate::sweep_run::SweepRow;

/// The paper's frame rates (SPEC §5): mesh, tetrahedra, fps at 1280×960 on a 2002 GPU.
pub const PAPER_FPS: &[(&str, usize, f64)] = &[
    ("Prototype", 12_936, 89.45),
    ("Buckyball", 176_856, 2.46),
    ("Blunt fin", 187_395, 3.18),
    ("Bonsai", 538_937, 1.20),
    ("Trumpet", 1_567_755, 0.48),
];

/// Indices of the Pareto-optimal points of `(cost, error)` (no other point is at most as
/// costly and as wrong, and better in one), sorted by cost.
pub fn pareto_front(pts: &[(f64, f64)]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..pts.len())
        .filter(|&i| pts[i].0.is_finite() && pts[i].1.is_finite())
        .collect();
    idx.sort_by(|&a, &b| {
        pts[a]
            .0
            .total_cmp(&pts[b].0)
            .then(pts[a].1.total_cmp(&pts[b].1))
    });
    let mut front = Vec::new();
    let mut best = f64::INFINITY;
    for i in idx {
        if pts[i].1 < best {
            best = pts[i].1;
            front.push(i);
        }
    }
    front
}

/// Writes the caption file of a plot.
pub fn write_caption(png: &Path, what: &str, source: &Path) -> anyhow::Result<()> {
    let prov = Provenance::capture();
    let text = format!(
        "{}\n\n{what}\n\nDrawn from: {}\nCommand: {}\nCommit: {}\nMachine: {}\nDate: {}\n",
        png.file_name()
            .map(|s| s.to_string_lossy())
            .unwrap_or_default(),
        source.display(),
        prov.command,
        prov.commit,
        prov.machine,
        prov.date
    );
    let mut p = png.as_os_str().to_owned();
    p.push(".txt");
    std::fs::write(PathBuf::from(p), text)?;
    Ok(())
}

fn log_bounds(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite() && *x > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
    if !lo.is_finite() {
        return (1e-3, 1.0);
    }
    let l = lo.log10().floor();
    let h = hi.log10().ceil().max(l + 1.0);
    (10f64.powf(l), 10f64.powf(h))
}

/// Draws named line series, each with markers and a legend entry, then the legend at
/// `position`: what every line plot here shares.
pub fn draw_lines<'a, X, Y>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<X, Y>>,
    series: &[(String, Vec<(f64, f64)>)],
    position: SeriesLabelPosition,
) -> anyhow::Result<()>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    for (i, (name, pts)) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))?
            .label(name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
            });
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(position)
        .draw()?;
    Ok(())
}

/// Error floor on log axes (an error of 0 is drawn here).
const FLOOR: f64 = 1e-9;

/// Draws every figure the rows support into `dir`; returns the paths.
pub fn sweep_plots(csv: &Path, rows: &[SweepRow], dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    ensure_font();
    std::fs::create_dir_all(dir)?;
    let ok: Vec<&SweepRow> = rows.iter().filter(|r| r.status == "ok").collect();
    let mut written = Vec::new();
    // One Pareto plot per view with errors.
    let views = crate::sweep::distinct(ok.iter().filter(|r| r.rmse.is_finite()).map(|r| r.view()));
    for v in &views {
        let rs: Vec<&SweepRow> = ok
            .iter()
            .copied()
            .filter(|r| r.view() == *v)
            .filter(|r| r.rmse.is_finite() && r.frame_ms.is_finite())
            .collect();
        if rs.len() < 2 {
            continue;
        }
        let name = crate::sweep::sanitize(&format!("{}_{}_{}_{}", v.0, v.1, v.2, v.3));
        let path = dir.join(format!("pareto_{name}.png"));
        pareto_plot(
            &path,
            &format!(
                "error vs frame time: {} ({}), {} tets, {}, TF {}",
                v.0, v.1, rs[0].tets, v.2, v.3
            ),
            &rs,
        )?;
        write_caption(
            &path,
            "Image RMSE over covered pixels against the ray-cast reference vs the median frame \
             time (projection + binning + raster; sort excluded), one point per configuration \
             (label/sort/interp/framebuffer). The line joins the Pareto front: no other \
             configuration is both faster and more accurate; its points are labelled.",
            csv,
        )?;
        written.push(path);
    }
    if let Some(p) = fps_plot(&ok, dir)? {
        write_caption(
            &p,
            "Frames per second (1000 / median frame ms, this machine's CPU cores) vs tetrahedron \
             count, one line per configuration, and the paper's 2002 GPU figures (SPEC §5) as \
             black squares. CPU and 2002 GPU figures are not the same hardware.",
            csv,
        )?;
        written.push(p);
    }
    if let Some(p) = phases_plot(&ok, dir)? {
        write_caption(
            &p,
            "Median time per phase of one frame (sort, projection+classification, binning, \
             raster+integration+blending) per scene, stacked, for the configuration shown.",
            csv,
        )?;
        written.push(p);
    }
    for (axis, file) in [
        ("table_size", "error_vs_table_size.png"),
        ("precision", "error_vs_precision.png"),
        ("fit", "error_vs_fit.png"),
        ("l_axis", "error_vs_l_axis.png"),
    ] {
        if let Some(p) = option_plot(&ok, axis, &dir.join(file))? {
            write_caption(
                &p,
                &format!(
                    "Image RMSE against the reference vs {axis}, one line per method/fit \
                     (other options at their first value in the sweep)."
                ),
                csv,
            )?;
            written.push(p);
        }
    }
    Ok(written)
}

fn pareto_plot(path: &Path, title: &str, rs: &[&SweepRow]) -> anyhow::Result<()> {
    let pts: Vec<(f64, f64)> = rs.iter().map(|r| (r.frame_ms, r.rmse.max(FLOOR))).collect();
    let front = pareto_front(&pts);
    let root = BitMapBackend::new(path, (1200, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let (x0, x1) = log_bounds(pts.iter().map(|p| p.0));
    let (y0, y1) = log_bounds(pts.iter().map(|p| p.1));
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(75)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("frame time, ms (median)")
        .y_desc("image RMSE vs reference")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()?;
    let methods = crate::sweep::distinct(rs.iter().map(|r| r.method.as_str()));
    for (mi, m) in methods.iter().enumerate() {
        let color = Palette99::pick(mi).to_rgba();
        chart
            .draw_series(
                rs.iter()
                    .zip(&pts)
                    .filter(|(r, _)| r.method == *m)
                    .map(|(_, &p)| Circle::new(p, 5, color.filled())),
            )?
            .label(m.to_string())
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, color.filled()));
    }
    chart
        .draw_series(LineSeries::new(
            front.iter().map(|&i| pts[i]),
            BLACK.stroke_width(2),
        ))?
        .label("Pareto front")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    chart.draw_series(front.iter().map(|&i| {
        Text::new(
            rs[i].config(),
            pts[i],
            ("sans-serif", 13).into_font().color(&BLACK),
        )
    }))?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    root.present()?;
    Ok(())
}

fn fps_plot(ok: &[&SweepRow], dir: &Path) -> anyhow::Result<Option<PathBuf>> {
    // Configurations measured on at least two mesh sizes.
    let configs = crate::sweep::distinct(ok.iter().map(|r| format!("{} {}", r.config(), r.size)));
    let series: Vec<(String, Vec<(f64, f64)>)> = configs
        .into_iter()
        .filter_map(|c| {
            let mut pts: Vec<(f64, f64)> = ok
                .iter()
                .filter(|r| format!("{} {}", r.config(), r.size) == c && r.camera == "default")
                .map(|r| (r.tets as f64, r.fps()))
                .filter(|p| p.1.is_finite())
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            pts.dedup_by(|a, b| a.0 == b.0);
            (pts.len() >= 2).then_some((c, pts))
        })
        .collect();
    if series.is_empty() {
        return Ok(None);
    }
    let path = dir.join("fps_vs_tets.png");
    let root = BitMapBackend::new(path.as_path(), (1200, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let paper: Vec<(f64, f64)> = PAPER_FPS.iter().map(|p| (p.1 as f64, p.2)).collect();
    let (x0, x1) = log_bounds(
        series
            .iter()
            .flat_map(|s| s.1.iter().map(|p| p.0))
            .chain(paper.iter().map(|p| p.0)),
    );
    let (y0, y1) = log_bounds(
        series
            .iter()
            .flat_map(|s| s.1.iter().map(|p| p.1))
            .chain(paper.iter().map(|p| p.1)),
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "frames per second vs tetrahedra (this CPU) and the paper's 2002 GPU figures",
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("tetrahedra")
        .y_desc("frames per second")
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .draw()?;
    chart
        .draw_series(
            paper
                .iter()
                .map(|&p| Rectangle::new([p, p], BLACK.filled())),
        )?
        .label("paper, 2002 GPU (SPEC §5)")
        .legend(|(x, y)| Rectangle::new([(x + 5, y - 5), (x + 15, y + 5)], BLACK.filled()));
    // Squares of a fixed pixel size at the paper's points, with the mesh names.
    chart.draw_series(PAPER_FPS.iter().map(|p| {
        EmptyElement::at((p.1 as f64, p.2))
            + Rectangle::new([(-5, -5), (5, 5)], BLACK.filled())
            + Text::new(p.0.to_string(), (8, -6), ("sans-serif", 13).into_font())
    }))?;
    draw_lines(&mut chart, &series, SeriesLabelPosition::UpperRight)?;
    root.present()?;
    Ok(Some(dir.join("fps_vs_tets.png")))
}

/// A phase's name and its median time in a row.
type Phase = (&'static str, fn(&SweepRow) -> f64);

fn phases_plot(ok: &[&SweepRow], dir: &Path) -> anyhow::Result<Option<PathBuf>> {
    // The configuration with the most scenes (poly2 first when tied).
    let mut best: Option<(String, usize)> = None;
    let mut labels: Vec<String> = ok.iter().map(|r| r.config()).collect();
    labels.sort();
    labels.dedup();
    for l in labels {
        let n = ok
            .iter()
            .filter(|r| r.config() == l && r.camera == "default")
            .count();
        let better = match &best {
            None => true,
            Some((bl, bn)) => {
                n > *bn || (n == *bn && l.starts_with("poly2") && !bl.starts_with("poly2"))
            }
        };
        if better {
            best = Some((l, n));
        }
    }
    let Some((label, n)) = best else {
        return Ok(None);
    };
    if n < 2 {
        return Ok(None);
    }
    let mut rs: Vec<&SweepRow> = Vec::new();
    for r in ok
        .iter()
        .filter(|r| r.config() == label && r.camera == "default")
    {
        if !rs.iter().any(|x| x.scene == r.scene && x.size == r.size) {
            rs.push(r);
        }
    }
    rs.sort_by_key(|r| r.tets);
    let path = dir.join("phases.png");
    let root = BitMapBackend::new(path.as_path(), (1200, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let total = |r: &SweepRow| r.sort_ms + r.projection_ms + r.binning_ms + r.raster_ms;
    let ymax = rs.iter().map(|r| total(r)).fold(0.0, f64::max) * 1.15;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("time per phase, {label}"), ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(60)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..rs.len() as f64, 0.0..ymax.max(1e-3))?;
    let names: Vec<String> = rs
        .iter()
        .map(|r| format!("{} ({} tets, {})", r.scene, r.tets, r.size))
        .collect();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(rs.len() * 2 + 1)
        .x_label_formatter(&|x| {
            let i = x.floor() as usize;
            if (x - i as f64 - 0.5).abs() < 0.26 && i < names.len() {
                names[i].clone()
            } else {
                String::new()
            }
        })
        .y_desc("ms per frame (median)")
        .draw()?;
    let phases: [Phase; 4] = [
        ("sort", |r| r.sort_ms),
        ("projection", |r| r.projection_ms),
        ("binning", |r| r.binning_ms),
        ("raster + integration", |r| r.raster_ms),
    ];
    for (pi, (pname, f)) in phases.iter().enumerate() {
        let color = Palette99::pick(pi).to_rgba();
        chart
            .draw_series(rs.iter().enumerate().map(|(i, r)| {
                let below: f64 = phases[..pi].iter().map(|(_, g)| g(r)).sum();
                Rectangle::new(
                    [(i as f64 + 0.15, below), (i as f64 + 0.85, below + f(r))],
                    color.filled(),
                )
            }))?
            .label(pname.to_string())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], color.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    root.present()?;
    Ok(Some(dir.join("phases.png")))
}

fn option_plot(ok: &[&SweepRow], axis: &str, path: &Path) -> anyhow::Result<Option<PathBuf>> {
    let get = |r: &SweepRow| -> String {
        match axis {
            "table_size" => r.table_size.clone(),
            "fit" => r.fit.clone(),
            "l_axis" => r.l_axis.clone(),
            _ => r.precision.clone(),
        }
    };
    // Categories in a meaningful order (numbers by value).
    let order = [
        "u8", "u12", "u16", "f16", "f32", "slice", "cheb", "lsq", "linear", "log",
    ];
    let mut values: Vec<String> = ok
        .iter()
        .filter(|r| r.rmse.is_finite())
        .map(|r| get(r))
        .filter(|v| v != "-")
        .collect();
    values.sort_by_key(|v| {
        v.parse::<usize>()
            .unwrap_or_else(|_| order.iter().position(|o| o == v).unwrap_or(99))
    });
    values.dedup();
    if values.len() < 2 {
        return Ok(None);
    }
    let Some(v0) = ok.first().map(|r| r.view()) else {
        return Ok(None);
    };
    let mut series: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    let key = |r: &SweepRow| -> String {
        if axis == "fit" {
            format!("{} {}", r.method, r.precision)
        } else {
            format!("{} {}", r.method, r.fit)
        }
    };
    let keys = crate::sweep::distinct(ok.iter().filter(|r| get(r) != "-").map(|r| key(r)));
    for k in keys {
        let pts: Vec<(f64, f64)> = values
            .iter()
            .enumerate()
            .filter_map(|(i, v)| {
                ok.iter()
                    .find(|r| key(r) == k && get(r) == *v && r.view() == v0)
                    .map(|r| (i as f64, r.rmse.max(FLOOR)))
            })
            .collect();
        if pts.len() >= 2 {
            series.push((k, pts));
        }
    }
    if series.is_empty() {
        return Ok(None);
    }
    let root = BitMapBackend::new(path, (1100, 750)).into_drawing_area();
    root.fill(&WHITE)?;
    let (y0, y1) = log_bounds(series.iter().flat_map(|s| s.1.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "image error vs {axis}: {} ({}), {}, TF {}",
                v0.0, v0.1, v0.2, v0.3
            ),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(75)
        .build_cartesian_2d(-0.5..values.len() as f64 - 0.5, (y0..y1).log_scale())?;
    chart
        .configure_mesh()
        .x_labels(values.len())
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                values.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .x_desc(axis)
        .y_desc("image RMSE vs reference")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()?;
    draw_lines(&mut chart, &series, SeriesLabelPosition::UpperRight)?;
    root.present()?;
    Ok(Some(path.to_path_buf()))
}

/// Reference | method | diff, the diff coloured by the largest absolute RGBA difference
/// per pixel (viridis, 0 to the image's maximum) with a colour bar and its scale. Images
/// are drawn over white.
pub fn image_panel(
    reference: &renderers::image::Image,
    image: &renderers::image::Image,
    title: &str,
    path: &Path,
) -> anyhow::Result<()> {
    ensure_font();
    anyhow::ensure!(
        reference.width == image.width && reference.height == image.height,
        "image panel: sizes differ ({}x{} vs {}x{})",
        reference.width,
        reference.height,
        image.width,
        image.height
    );
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d)?;
    }
    let (w, h) = (image.width, image.height);
    let diff: Vec<f32> = (0..w * h)
        .map(|p| {
            let (i, j) = (p % w, p / w);
            let (a, b) = (image.at(i, j), reference.at(i, j));
            (0..4).map(|c| (a[c] - b[c]).abs()).fold(0.0, f32::max)
        })
        .collect();
    let dmax = diff
        .iter()
        .copied()
        .filter(|d| d.is_finite())
        .fold(0.0, f32::max);
    let gap = 10usize;
    let bar = 90usize;
    let top = 34usize;
    let bottom = 24usize;
    let width = 3 * w + 4 * gap + bar;
    let height = h + top + bottom;
    let root = BitMapBackend::new(path, (width as u32, height as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    root.draw_text(
        title,
        &("sans-serif", 16).into_font().color(&BLACK),
        (gap as i32, 8),
    )?;
    let over_white = |px: [f32; 4]| -> RGBColor {
        let c = |x: f32, a: f32| ((x + (1.0 - a)).clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
        RGBColor(c(px[0], px[3]), c(px[1], px[3]), c(px[2], px[3]))
    };
    for j in 0..h {
        for i in 0..w {
            let y = (top + j) as i32;
            root.draw_pixel(((gap + i) as i32, y), &over_white(reference.at(i, j)))?;
            root.draw_pixel(((2 * gap + w + i) as i32, y), &over_white(image.at(i, j)))?;
            let t = if dmax > 0.0 {
                diff[j * w + i] / dmax
            } else {
                0.0
            };
            root.draw_pixel(
                ((3 * gap + 2 * w + i) as i32, y),
                &ViridisRGB::get_color(t.clamp(0.0, 1.0)),
            )?;
        }
    }
    let label = ("sans-serif", 13).into_font().color(&BLACK);
    for (k, name) in [
        "reference (ray caster)",
        "method",
        "|difference|, max over RGBA",
    ]
    .iter()
    .enumerate()
    {
        root.draw_text(
            name,
            &label,
            ((gap + k * (w + gap)) as i32, (top + h + 4) as i32),
        )?;
    }
    // Colour bar: 0 at the bottom, dmax at the top.
    let bx = (4 * gap + 3 * w) as i32;
    for y in 0..h {
        let t = 1.0 - y as f32 / (h.max(2) - 1) as f32;
        let c = ViridisRGB::get_color(t);
        for x in 0..14 {
            root.draw_pixel((bx + x, (top + y) as i32), &c)?;
        }
    }
    for (t, v) in [(0.0f32, 0.0f32), (0.5, dmax / 2.0), (1.0, dmax)] {
        let y = top as i32 + ((1.0 - t) * (h as f32 - 1.0)) as i32 - 6;
        root.draw_text(
            &format!("{v:.2e}"),
            &label,
            (bx + 18, y.max(top as i32 - 6)),
        )?;
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pareto_front_keeps_only_undominated_points() {
        let pts = [
            (1.0, 5.0),
            (2.0, 3.0),
            (3.0, 4.0),
            (4.0, 1.0),
            (0.5, 9.0),
            (4.0, 2.0),
        ];
        assert_eq!(pareto_front(&pts), vec![4, 0, 1, 3]);
    }
}
