//! `ptbench compare A.exr B.exr`: error of image A against reference B over covered pixels
//! (RMSE, mean, max, p99 absolute error, PSNR on premultiplied RGBA), a false-colour diff
//! image, and with `--csv` one header line and one row for the sweeps.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use renderers::camera::Camera;
use renderers::image::{BitDiff, Image, ImageMetrics, compare, diff_image, write_png_rgb};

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
    /// Refuse images that differ in mesh, TF or camera (their headers say), instead of
    /// warning.
    #[arg(long)]
    pub strict: bool,
    /// Memory budget.
    #[command(flatten)]
    pub memory: crate::memory::MemoryArgs,
}

/// The start of the identity that `render` and `reference` write into an image's header:
/// what a comparison of two images must share to mean something.
pub const IDENTITY: &str = "identity:";

/// The identity of an image of `mesh` under `tf` through `cam`: the mesh's content hash and
/// scalar, the TF's name and a hash of its knots, the camera's options (size included).
pub fn identity(mesh: &renderers::Mesh, tf: &fits::TransferFunction, cam: &Camera) -> String {
    format!(
        "{IDENTITY} mesh={:016x} ; scalar={} ; tf={}#{:016x} ; camera={}",
        crate::reference_cmd::mesh_content_hash(mesh),
        mesh.scalar_name(),
        tf.name,
        crate::reference_cmd::fnv1a64(&crate::reference_cmd::tf_key(tf)),
        cam.describe()
    )
}

/// The `key=value` fields of the identity in a header comment.
fn identity_fields(comment: &str) -> Option<Vec<(String, String)>> {
    let at = comment.find(IDENTITY)?;
    Some(
        comment[at + IDENTITY.len()..]
            .split(" ; ")
            .filter_map(|f| f.trim().split_once('='))
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect(),
    )
}

/// What makes the comparison of image `a` (identity `ia`) with reference `b` (`ib`)
/// meaningless: each field that differs, or that one of them carries no identity (written by
/// another tool or an older ptbench). Empty when both agree.
pub fn identity_mismatches(a: &str, ia: Option<&str>, b: &str, ib: Option<&str>) -> Vec<String> {
    let (fa, fb) = (ia.and_then(identity_fields), ib.and_then(identity_fields));
    let (fa, fb) = match (fa, fb) {
        (Some(fa), Some(fb)) => (fa, fb),
        (fa, fb) => {
            let missing: Vec<&str> = [(a, fa.is_none()), (b, fb.is_none())]
                .into_iter()
                .filter(|x| x.1)
                .map(|x| x.0)
                .collect();
            return vec![format!(
                "{} carries no identity (mesh, TF, camera), so the comparison cannot be checked",
                missing.join(" and ")
            )];
        }
    };
    fa.iter()
        .filter_map(|(k, va)| {
            let vb = &fb.iter().find(|(kb, _)| kb == k)?.1;
            (va != vb).then(|| format!("{k} differs: {a} has {va}, {b} has {vb}"))
        })
        .collect()
}

/// Warns about (or under `strict` refuses) a comparison whose images differ in mesh, TF or
/// camera; `ia`, `ib` are their identities (`None`: read from the files).
pub fn check_identity(
    a: &std::path::Path,
    ia: Option<String>,
    b: &std::path::Path,
    strict: bool,
) -> anyhow::Result<()> {
    let ia = match ia {
        Some(i) => Some(i),
        None => Image::read_exr_comment(a)?,
    };
    let ib = Image::read_exr_comment(b)?;
    let (la, lb) = (a.display().to_string(), b.display().to_string());
    let bad = identity_mismatches(&la, ia.as_deref(), &lb, ib.as_deref());
    if bad.is_empty() {
        return Ok(());
    }
    let text = bad.join("; ");
    anyhow::ensure!(
        !strict,
        "--strict: comparing {la} with {lb} is not meaningful: {text}"
    );
    crate::errln!("warning: {text} (the metrics below compare unlike images; --strict refuses)");
    Ok(())
}

/// Compares two EXR files, writes the diff image, returns the metrics.
pub fn compare_files(
    a: &std::path::Path,
    b: &std::path::Path,
    diff: Option<&std::path::Path>,
    budget: Option<u64>,
) -> anyhow::Result<(ImageMetrics, PathBuf)> {
    let (m, diff, _) = compare_read(a, b, diff, budget)?;
    Ok((m, diff))
}

/// [`compare_files`], also giving the two images it read.
fn compare_read(
    a: &std::path::Path,
    b: &std::path::Path,
    diff: Option<&std::path::Path>,
    budget: Option<u64>,
) -> anyhow::Result<(ImageMetrics, PathBuf, [Image; 2])> {
    let diff_path = diff
        .map(PathBuf::from)
        .unwrap_or_else(|| a.with_extension("diff.png"));
    crate::outputs::check_image_extension("--diff", &diff_path, "png", "the diff image is a PNG")?;
    crate::outputs::check_distinct(&[("A", a), ("B", b)], &[("--diff", &diff_path)])?;
    crate::outputs::check_folder("--diff", &diff_path, false)?;
    // The errors of the covered pixels' channels (f64) and the diff image (RGB8).
    crate::memory::check_exr_reads(&[a, b], 4 * 8 + 3, budget)?;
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
    Ok((m, diff_path, [ia, ib]))
}

/// Runs `ptbench compare`.
pub fn run(a: &CompareArgs) -> anyhow::Result<()> {
    check_identity(&a.a, None, &a.b, a.strict)?;
    let (m, diff, [ia, ib]) = compare_read(&a.a, &a.b, a.diff.as_deref(), a.memory.budget()?)?;
    let bits = BitDiff::of(&ia, &ib);
    if a.csv {
        crate::outln!("{}", ImageMetrics::CSV_HEADER);
        crate::outln!("{}", m.csv_row());
    } else {
        crate::outln!(
            "{} against {} over {} covered pixels:",
            a.a.display(),
            a.b.display(),
            m.covered_pixels
        );
        crate::outln!(
            "  RMSE {:.4e}  mean {:.4e}  max {:.4e}  p99 {:.4e}  PSNR {:.2} dB",
            m.rmse,
            m.mean_abs,
            m.max_abs,
            m.p99_abs,
            m.psnr
        );
        crate::outln!("  {}", bits.describe());
    }
    crate::errln!("diff image: {}", diff.display());
    Ok(())
}
