//! Checks on a command's files before it does any work (issue 9, defect 4): no output may
//! be one of the inputs or another output (`render --out R.exr --against R.exr` once
//! overwrote the reference and reported PSNR inf), and an output's extension must be the
//! format written. Writing itself is safe by [`renderers::output::write_file`].

use std::path::{Path, PathBuf};

use anyhow::bail;

/// Where a path points, for comparison: the canonical path (of the file, or of its folder
/// joined with its name when it does not exist yet), and the file's identity where it
/// exists (so hard links and different spellings compare equal).
fn identity(p: &Path) -> (PathBuf, Option<(u64, u64)>) {
    let canon = std::fs::canonicalize(p).ok().or_else(|| {
        let name = p.file_name()?;
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        Some(std::fs::canonicalize(dir).ok()?.join(name))
    });
    let canon = canon.unwrap_or_else(|| std::path::absolute(p).unwrap_or_else(|_| p.into()));
    (canon, file_id(p))
}

#[cfg(unix)]
fn file_id(p: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    let m = std::fs::metadata(p).ok()?;
    m.is_file().then(|| (m.dev(), m.ino()))
}

#[cfg(not(unix))]
fn file_id(_: &Path) -> Option<(u64, u64)> {
    None
}

use renderers::output::is_special;

/// Whether `a` and `b` name one file (different spellings, symbolic or hard links).
pub fn same_file(a: &Path, b: &Path) -> bool {
    let (ca, ia) = identity(a);
    let (cb, ib) = identity(b);
    ca == cb || (ia.is_some() && ia == ib)
}

/// Refuses when an output (`(option, path)`) is one of the inputs or another output.
pub fn check_distinct(inputs: &[(&str, &Path)], outputs: &[(&str, &Path)]) -> anyhow::Result<()> {
    for (k, (oname, o)) in outputs.iter().enumerate() {
        if is_special(o) {
            continue;
        }
        for (iname, i) in inputs {
            if same_file(o, i) {
                bail!(
                    "{} is both the input {iname} and the output {oname}; writing it would \
                     destroy the input: give {oname} another file",
                    o.display()
                );
            }
        }
        for (pname, p) in &outputs[..k] {
            if same_file(o, p) {
                bail!(
                    "{} is both the output {pname} and the output {oname}; one would \
                     overwrite the other: give them different files",
                    o.display()
                );
            }
        }
    }
    Ok(())
}

/// Image extensions ptbench knows, with the format they mean.
const IMAGE_EXTENSIONS: &[(&str, &str)] = &[
    ("exr", "OpenEXR"),
    ("png", "PNG"),
    ("jpg", "JPEG"),
    ("jpeg", "JPEG"),
    ("tif", "TIFF"),
    ("tiff", "TIFF"),
    ("bmp", "BMP"),
    ("ppm", "PPM"),
    ("hdr", "Radiance HDR"),
];

/// Extensions of the data files ptbench writes or reads, with the format they mean.
const DATA_EXTENSIONS: &[(&str, &str)] = &[
    ("csv", "CSV"),
    ("vtk", "legacy VTK"),
    ("vtu", "VTK XML"),
    ("json", "JSON"),
    ("toml", "TOML"),
];

/// `path`'s extension, lower-cased, where it has one other than `ext` (lower case): what
/// the extension checks below judge.
fn other_extension(path: &Path, ext: &str) -> Option<String> {
    let got = path.extension()?.to_str()?.to_ascii_lowercase();
    (got != ext).then_some(got)
}

/// Refuses an output `path` (of option `option`) whose extension is not `ext` (the format
/// this option writes); where it names another image format, `hint` says where that format
/// goes. A name without an extension is accepted.
pub fn check_image_extension(
    option: &str,
    path: &Path,
    ext: &str,
    hint: &str,
) -> anyhow::Result<()> {
    let Some(got_l) = other_extension(path, ext) else {
        return Ok(());
    };
    let want = IMAGE_EXTENSIONS
        .iter()
        .find(|(e, _)| *e == ext)
        .map_or(ext, |(_, f)| f);
    if let Some((_, fmt)) = IMAGE_EXTENSIONS.iter().find(|(e, _)| *e == got_l) {
        bail!(
            "{option} {}: the name says {fmt}, but {option} writes {want} (.{ext}); {hint}",
            path.display()
        );
    }
    // Any other extension: the file would be an image under a name that says otherwise
    // (`--out x.txt` wrote OpenEXR into x.txt).
    bail!(
        "{option} {}: {option} writes {want}; give a name ending in .{ext} (e.g. {})",
        path.display(),
        path.with_extension(ext).display()
    )
}

/// Refuses an output `path` (of option `option`, which writes `format`, extension `ext`)
/// whose extension names another format ptbench knows: `export --out x.exr` wrote legacy
/// VTK under an image's name, `integrate --out x.png` a CSV. A name without an extension,
/// or with one ptbench does not know (`x.txt`, `x.dat`), is accepted.
pub fn check_data_extension(
    option: &str,
    path: &Path,
    ext: &str,
    format: &str,
) -> anyhow::Result<()> {
    let Some(got_l) = other_extension(path, ext) else {
        return Ok(());
    };
    if let Some((_, fmt)) = IMAGE_EXTENSIONS
        .iter()
        .chain(DATA_EXTENSIONS)
        .find(|(e, _)| *e == got_l)
    {
        bail!(
            "{option} {}: the name says {fmt}, but {option} writes {format}; give a name \
             ending in .{ext} (e.g. {})",
            path.display(),
            path.with_extension(ext).display()
        );
    }
    Ok(())
}

/// Refuses, before any work, an output `path` (of option `option`) that cannot be written
/// where it is named: a folder itself, a file in the way of its folder, or a folder that
/// does not exist where the command does not create it (`creates_folder` false). `render
/// --out notes.csv/o.exr` rendered and only then failed; `integrate --out nofolder/o.csv`
/// integrated every segment first.
pub fn check_folder(option: &str, path: &Path, creates_folder: bool) -> anyhow::Result<()> {
    if is_special(path) {
        return Ok(());
    }
    if path.is_dir() {
        bail!(
            "{option} {}: cannot write: is a folder; give a file name",
            path.display()
        );
    }
    let Some(parent) = path.parent().filter(|d| !d.as_os_str().is_empty()) else {
        return Ok(());
    };
    if parent.is_dir() {
        return Ok(());
    }
    if let Some(a) = file_in_the_way(parent) {
        bail!(
            "{option} {}: {} is a file, not a folder; give {option} a path in a folder",
            path.display(),
            a.display()
        );
    }
    anyhow::ensure!(
        creates_folder,
        "{option} {}: the folder {} does not exist; create it, or give {option} a file in \
         an existing folder",
        path.display(),
        parent.display()
    );
    Ok(())
}

/// The nearest part of `dir` that exists, where it is not a folder (so that `dir` cannot be
/// made).
fn file_in_the_way(dir: &Path) -> Option<&Path> {
    dir.ancestors()
        .take_while(|a| !a.as_os_str().is_empty())
        .find_map(|a| std::fs::metadata(a).ok().map(|m| (a, m)))
        .filter(|(_, m)| !m.is_dir())
        .map(|(a, _)| a)
}

/// Refuses, before any work, a folder option (`--cache-dir`) that ptbench makes when
/// absent but cannot, a file standing in its way: `reference --cache-dir notes.csv` ray
/// cast the image and only then failed.
pub fn check_dir(option: &str, dir: &Path) -> anyhow::Result<()> {
    if let Some(a) = file_in_the_way(dir) {
        bail!(
            "{option} {}: {} is a file, not a folder; give {option} a folder",
            dir.display(),
            a.display()
        );
    }
    Ok(())
}

/// `path` as an input to list for [`check_distinct`] when it names an existing file (a
/// mesh or TF argument may be a preset or built-in name instead).
pub fn existing_file(path: &str) -> Option<&Path> {
    let p = Path::new(path);
    p.is_file().then_some(p)
}

/// The inputs a mesh and TF option name, where they are files.
fn mesh_tf_inputs<'a>(
    mesh: &'a crate::mesh_cmd::MeshArgs,
    tf: &'a crate::options::TfArgs,
) -> Vec<(&'static str, &'a Path)> {
    let mut v = Vec::new();
    if let Some(p) = existing_file(&mesh.mesh) {
        v.push(("--mesh", p));
    }
    if let Some(q) = &mesh.opts.q {
        v.push(("--q", q.as_path()));
    }
    if let Some(p) = existing_file(&tf.tf) {
        v.push(("--tf", p));
    }
    v
}

/// `ptbench render`'s files, checked before rendering: `--out` is OpenEXR, `--png` PNG;
/// none of `--out`, its `.json` record, `--png` and the diff image beside `--out` (with
/// `--against`) is an input or another output; `--timing N` is in range; `--against` has
/// the render's size; `--out` can be written where it is named and `--png`'s folder exists.
pub fn check_render(a: &crate::render_cmd::RenderArgs) -> anyhow::Result<()> {
    check_image_extension(
        "--out",
        &a.out,
        "exr",
        "give --out X.exr and --png X.png for a PNG",
    )?;
    if let Some(p) = &a.png {
        check_image_extension("--png", p, "png", "--out takes the OpenEXR image")?;
    }
    if let Some(n) = a.timing {
        anyhow::ensure!(
            (1..=1000).contains(&n),
            "--timing {n}: give 1..=1000 frames"
        );
    }

    if let Some(r) = &a.against {
        // Before rendering, not after: the reference must exist and have this size.
        crate::memory::check_exr_reads(&[r], 0, a.memory.budget()?)?;
        let img = renderers::image::Image::read_exr(r)?;
        let (w, h) = a.camera.size;
        anyhow::ensure!(
            (img.width, img.height) == (w as usize, h as usize),
            "--against {} is {}x{}, this render {w}x{h}; render with --size {}x{}",
            r.display(),
            img.width,
            img.height,
            img.width,
            img.height
        );
    }
    // `render` makes --out's folder (after rendering); --png's must exist.
    check_folder("--out", &a.out, true)?;
    if let Some(p) = &a.png {
        check_folder("--png", p, false)?;
    }
    let side = a.out.with_extension("json");
    let diff = a.out.with_extension("diff.png");
    let mut inputs = mesh_tf_inputs(&a.mesh, &a.tf);
    if let Some(r) = &a.against {
        inputs.push(("--against", r.as_path()));
    }
    let mut outputs: Vec<(&str, &Path)> =
        vec![("--out", &a.out), ("the --out record (.json)", &side)];
    if let Some(p) = &a.png {
        outputs.push(("--png", p));
    }
    if a.against.is_some() {
        outputs.push(("the diff image (--out with .diff.png)", &diff));
    }
    check_distinct(&inputs, &outputs)
}

/// `ptbench reference`'s files, checked before ray casting (as [`check_render`]).
pub fn check_reference(a: &crate::reference_cmd::ReferenceArgs) -> anyhow::Result<()> {
    check_image_extension(
        "--out",
        &a.out,
        "exr",
        "give --out X.exr and --png X.png for a PNG",
    )?;
    if let Some(p) = &a.png {
        check_image_extension("--png", p, "png", "--out takes the OpenEXR image")?;
    }
    check_folder("--out", &a.out, false)?;
    if let Some(p) = &a.png {
        check_folder("--png", p, false)?;
    }
    if !a.no_cache {
        check_dir("--cache-dir", &a.cache_dir)?;
    }
    let inputs = mesh_tf_inputs(&a.mesh, &a.tf);
    let mut outputs: Vec<(&str, &Path)> = vec![("--out", &a.out)];
    if let Some(p) = &a.png {
        outputs.push(("--png", p));
    }
    check_distinct(&inputs, &outputs)
}
