//! `ptbench compare A.exr B.exr`: error of image A against reference B over covered pixels
//! (RMSE, mean, max, p99 absolute error, PSNR on premultiplied RGBA), a false-colour diff
//! image, and with `--csv` one header line and one row for the sweeps.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use renderers::image::{Image, ImageMetrics, compare, diff_image, write_png_rgb};

/// Options of `ptbench compare`.
#[derive(Args, Clone, Debug)]
pub struct CompareArgs {
    /// The image to judge (OpenEXR, premultiplied RGBA).
    pub a: PathBuf,
    /// The reference image (OpenEXR, premultiplied RGBA, optional `coverage` channel).
    pub b: PathBuf,
    /// Print `rmse,mean_abs,max_abs,p99_abs,psnr,covered_pixels` as a header and one row.
    #[arg(long)]
    pub csv: bool,
    /// Where to write the false-colour diff PNG (default: beside A, `<A>.diff.png`).
    #[arg(long)]
    pub diff: Option<PathBuf>,
}

/// Compares two EXR files, writes the diff image, returns the metrics.
pub fn compare_files(
    a: &std::path::Path,
    b: &std::path::Path,
    diff: Option<&std::path::Path>,
) -> anyhow::Result<(ImageMetrics, PathBuf)> {
    let diff_path = diff
        .map(PathBuf::from)
        .unwrap_or_else(|| a.with_extension("diff.png"));
    crate::outputs::check_image_extension("--diff", &diff_path, "png", "the diff image is a PNG")?;
    crate::outputs::check_distinct(&[("A", a), ("B", b)], &[("--diff", &diff_path)])?;
    let ia = Image::read_exr(a)?;
    let ib = Image::read_exr(b)?;
    let m = compare(
        &ia,
        &ib,
        (&a.display().to_string(), &b.display().to_string()),
        None,
    )?;
    write_png_rgb(&diff_path, ia.width, ia.height, &diff_image(&ia, &ib))
        .context("writing the diff image")?;
    Ok((m, diff_path))
}

/// Runs `ptbench compare`.
pub fn run(a: &CompareArgs) -> anyhow::Result<()> {
    let (m, diff) = compare_files(&a.a, &a.b, a.diff.as_deref())?;
    if a.csv {
        println!("{}", ImageMetrics::CSV_HEADER);
        println!("{}", m.csv_row());
    } else {
        println!(
            "{} against {} over {} covered pixels:",
            a.a.display(),
            a.b.display(),
            m.covered_pixels
        );
        println!(
            "  RMSE {:.4e}  mean {:.4e}  max {:.4e}  p99 {:.4e}  PSNR {:.2} dB",
            m.rmse, m.mean_abs, m.max_abs, m.p99_abs, m.psnr
        );
    }
    eprintln!("diff image: {}", diff.display());
    Ok(())
}
