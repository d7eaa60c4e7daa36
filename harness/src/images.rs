//! The image-level sweep: a reference image by the ray caster, then projected tetrahedra
//! with every method asked, each compared with the reference (RMSE, mean, max, p99, PSNR
//! over covered pixels), timed, and written as PNG with its diff; one CSV row per method.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use fits::{Method, MethodDesc, MethodKind, TableSpec, TransferFunction};
use renderers::camera::Camera;
use renderers::image::{compare, diff_image, write_png_rgb};
use renderers::mesh::Mesh;
use renderers::pt::{Order, PtOptions, Shading, render};

use crate::provenance::Provenance;

/// One method configuration of the image sweep.
#[derive(Clone, Debug)]
pub struct ImageCase {
    /// Registry entry.
    pub desc: &'static MethodDesc,
    /// Table options.
    pub spec: TableSpec,
}

/// One row of `images.csv`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct ImageRow {
    /// Scene (mesh) name.
    pub scene: String,
    /// TF name.
    pub tf: String,
    /// Configuration label (`poly2-slice-f32`).
    pub label: String,
    /// Method name.
    pub method: String,
    /// Visibility order used (`mpvo` or `centroid`).
    pub sort: String,
    /// Image size `WxH`.
    pub size: String,
    /// RMSE against the reference over covered pixels.
    pub rmse: f64,
    /// Mean absolute error.
    pub mean_abs: f64,
    /// Largest absolute error.
    pub max_abs: f64,
    /// 99th percentile of the absolute error.
    pub p99_abs: f64,
    /// PSNR, dB.
    pub psnr: f64,
    /// Pixels compared.
    pub covered_pixels: usize,
    /// Table build time, seconds.
    pub build_s: f64,
    /// Frame time (projection + raster + integration; sort excluded), seconds.
    pub frame_s: f64,
    /// Fragments shaded.
    pub fragments: u64,
}

/// The result of one image sweep.
pub struct ImageSweep {
    /// Rows, one per case.
    pub rows: Vec<ImageRow>,
    /// Cases that failed, with their error.
    pub failures: Vec<(String, anyhow::Error)>,
}

/// Renders the reference and every case; writes PNGs into `dir` when given.
#[allow(clippy::too_many_arguments)]
pub fn image_sweep(
    scene: &str,
    mesh: &Mesh,
    tf: &TransferFunction,
    cam: &Camera,
    order: &Order,
    sort_name: &str,
    cases: &[ImageCase],
    dir: Option<&Path>,
) -> anyhow::Result<(renderers::image::Image, ImageSweep)> {
    let analytic = Method::build("analytic", tf, &TableSpec::default())?;
    let reference = renderers::raycast::render(mesh, cam, &analytic).image;
    if let Some(d) = dir {
        std::fs::create_dir_all(d)
            .with_context(|| format!("{}: cannot create folder", d.display()))?;
        reference.write_exr(
            &d.join("reference.exr"),
            &format!("reference ray caster (analytic); camera {}", cam.describe()),
        )?;
        reference.write_png(
            &d.join("reference.png"),
            crate::reference_cmd::PNG_BACKGROUND_RGB,
        )?;
    }
    let mut rows = Vec::new();
    let mut failures = Vec::new();
    for c in cases {
        let label = crate::options::label(c.desc, &c.spec);
        let res = (|| -> anyhow::Result<ImageRow> {
            let t0 = Instant::now();
            let m = match c.desc.kind {
                MethodKind::VertexLinear => Method::build("analytic", tf, &c.spec)?,
                _ => Method::build(c.desc.name, tf, &c.spec)?,
            };
            let build_s = t0.elapsed().as_secs_f64();
            let shading = match c.desc.kind {
                MethodKind::VertexLinear => Shading::VertexLinear(&m),
                _ => Shading::Segment(&m),
            };
            let t1 = Instant::now();
            let (img, st) = render(mesh, tf, cam, order, &shading, &PtOptions::default());
            let frame_s = t1.elapsed().as_secs_f64();
            let met = compare(&img, &reference, (&label, "reference"), None)?;
            if let Some(d) = dir {
                img.write_png(
                    &d.join(format!("{label}.png")),
                    crate::reference_cmd::PNG_BACKGROUND_RGB,
                )?;
                write_png_rgb(
                    &d.join(format!("{label}.diff.png")),
                    img.width,
                    img.height,
                    &diff_image(&img, &reference),
                )?;
            }
            Ok(ImageRow {
                scene: scene.to_string(),
                tf: tf.name.clone(),
                label: label.clone(),
                method: c.desc.name.to_string(),
                sort: sort_name.to_string(),
                size: format!("{}x{}", cam.width, cam.height),
                rmse: met.rmse,
                mean_abs: met.mean_abs,
                max_abs: met.max_abs,
                p99_abs: met.p99_abs,
                psnr: met.psnr,
                covered_pixels: met.covered_pixels,
                build_s,
                frame_s,
                fragments: st.fragments,
            })
        })();
        match res {
            Ok(r) => rows.push(r),
            Err(e) => failures.push((label, e)),
        }
    }
    Ok((reference, ImageSweep { rows, failures }))
}

/// Writes `images.csv` with the provenance header.
pub fn write_csv(
    path: &Path,
    rows: &[ImageRow],
    prov: &Provenance,
    options: &str,
) -> anyhow::Result<PathBuf> {
    crate::sweep::write_csv(path, rows, prov, options)?;
    Ok(path.to_path_buf())
}
