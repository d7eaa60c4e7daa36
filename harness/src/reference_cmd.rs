//! `ptbench reference`: the ray-cast reference image of a mesh (SPEC §4), cached on disk
//! so that a sweep computes each reference once.
//!
//! The cache key names everything the image depends on: the ray caster's version, the mesh
//! source (file path, size and modification time, or preset and seed), the scalar, the TF
//! (name and the bits of every knot), the camera ([`Camera::describe`]) and the integrator.
//! The image lives at `<cache-dir>/reference-<hash>.exr` beside a `.json` that holds the
//! full key (checked on every hit, so a hash collision recomputes) and the ray counts.

use crate::camera_args::{CameraArgs, PIXEL_CONVENTION_HELP};
use crate::mesh_cmd::MeshArgs;
use crate::options::TfArgs;
use anyhow::Context;
use fits::{Method, TableSpec, TransferFunction};
use renderers::Mesh;
use renderers::camera::Camera;
use renderers::image::Image;
use renderers::raycast::{self, RaycastStats, TERMINATION_TRANSMITTANCE};
use renderers::source::MeshSource;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Bump when the ray caster's output changes, so that cached references are recomputed.
pub const REFERENCE_VERSION: u32 = 1;

/// The default cache folder.
pub const DEFAULT_CACHE_DIR: &str = "results/cache";

/// The segment integrator of the reference.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Closed form for piecewise-linear TFs (fast, agrees with exact to ~1e-12).
    Analytic,
    /// Adaptive quadrature (the ground truth, slower).
    Exact,
}

impl Integrator {
    /// The method name in the registry.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Analytic => "analytic",
            Integrator::Exact => "exact",
        }
    }
}

/// Options of `ptbench reference`.
#[derive(clap::Args, Debug, Clone)]
#[command(after_help = PIXEL_CONVENTION_HELP)]
pub struct ReferenceArgs {
    /// The mesh.
    #[command(flatten)]
    pub mesh: MeshArgs,
    /// The transfer function (applied to the scalar's own values).
    #[command(flatten)]
    pub tf: TfArgs,
    /// Segment integrator.
    #[arg(long, value_enum, default_value = "analytic")]
    pub integrator: Integrator,
    /// Camera and image size.
    #[command(flatten)]
    pub camera: CameraArgs,
    /// Output OpenEXR (premultiplied R, G, B, A and coverage).
    #[arg(long, value_name = "IMG.exr")]
    pub out: PathBuf,
    /// Also write a PNG over --background.
    #[arg(long, value_name = "IMG.png")]
    pub png: Option<PathBuf>,
    /// Background colour of the PNG, linear R,G,B in [0, 1] (needs --png). White by default,
    /// as `render --png` and the PNGs of `run` and `sweep`, so that PNGs of one scene
    /// compare side by side.
    #[arg(long, allow_hyphen_values = true, default_value = PNG_BACKGROUND, requires = "png", value_parser = parse_rgb, value_name = "R,G,B")]
    pub background: [f32; 3],
    /// Compute even when a cached image exists (and do not write the cache).
    #[arg(long)]
    pub no_cache: bool,
    /// Folder of cached reference images (not with --no-cache, which uses none: it was
    /// taken and ignored).
    #[arg(long, default_value = DEFAULT_CACHE_DIR, value_name = "DIR", conflicts_with = "no_cache")]
    pub cache_dir: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long, allow_hyphen_values = true, value_name = "N", value_parser = crate::options::parse_count::<usize>)]
    pub threads: Option<usize>,
    #[command(flatten)]
    /// Memory budget.
    pub memory: crate::memory::MemoryArgs,
}

/// The default `--background` of every PNG that ptbench composites (`render --png`,
/// `reference --png`, the images of `run` and the sweeps' panels): white. `reference` drew
/// over black, `render` over white, so the two PNGs of one scene looked unlike.
pub const PNG_BACKGROUND: &str = "1,1,1";

/// [`PNG_BACKGROUND`] as linear R, G, B.
pub const PNG_BACKGROUND_RGB: [f32; 3] = [1.0, 1.0, 1.0];

/// Parses `R,G,B` in [0, 1].
pub fn parse_rgb(s: &str) -> Result<[f32; 3], String> {
    let v = crate::camera_args::parse_vec3(s)
        .map_err(|_| format!("'{s}' is not a colour; write R,G,B with values in [0, 1]"))?;
    let c = [v.x as f32, v.y as f32, v.z as f32];
    if c.iter().any(|x| !(0.0..=1.0).contains(x)) {
        return Err(format!("colour '{s}': each component must be in [0, 1]"));
    }
    Ok(c)
}

/// 64-bit FNV-1a: a stable hash (unlike `std`'s, fixed across Rust versions) for file names.
pub fn fnv1a64(s: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Names a file by its canonical path, length and modification time.
pub fn file_key(p: &Path) -> String {
    let canon = p.canonicalize().unwrap_or_else(|_| p.to_path_buf());
    let meta = std::fs::metadata(p).ok();
    let len = meta.as_ref().map(|m| m.len()).unwrap_or(0);
    let mtime = meta
        .and_then(|m| m.modified().ok())
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    format!("{}:{len}:{mtime}", canon.display())
}

/// The part of the cache key that names the mesh and its scalar: a hash of the loaded
/// content (positions, cells, scalar values), so a reference is found again whatever the
/// file's path or modification time, and a changed file is never served a stale image.
pub fn mesh_key(mesh: &Mesh) -> String {
    format!(
        "mesh content={:016x} scalar={} tets={} points={}",
        mesh_content_hash(mesh),
        mesh.scalar_name(),
        mesh.tets().len(),
        mesh.positions().len(),
    )
}

/// 64-bit FNV-1a over the mesh's positions, tetrahedra and scalar values (their bits, in
/// order), eight bytes a step: ≈ 20 ms for the 187,395-tet blunt fin.
pub fn mesh_content_hash(mesh: &Mesh) -> u64 {
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |w: u64| {
        h ^= w;
        h = h.wrapping_mul(PRIME);
    };
    for p in mesh.positions() {
        for c in p {
            eat(c.to_bits());
        }
    }
    for t in mesh.tets() {
        eat(t[0] as u64 | (t[1] as u64) << 32);
        eat(t[2] as u64 | (t[3] as u64) << 32);
    }
    for s in mesh.scalar() {
        eat(s.to_bits());
    }
    h
}

/// A mesh source before it is loaded: a file's path, size and modification time (with its
/// PLOT3D solution's), or a preset, its cells and the seed.
pub fn source_key(src: &MeshSource, seed: u64) -> String {
    match src {
        MeshSource::File { mesh: path, q } => match q {
            Some(q) => format!("file={} q={}", file_key(path), file_key(q)),
            None => format!("file={}", file_key(path)),
        },
        MeshSource::Preset(p) => {
            format!("preset={} cells={:?} seed={seed}", p.preset.name, p.cells)
        }
    }
}

/// The part of the cache key that names the TF: its name and the bits of every knot.
pub fn tf_key(tf: &TransferFunction) -> String {
    let mut s = format!("tf={} color=", tf.name);
    for (x, c) in tf.color_points() {
        s.push_str(&format!(
            "{:x}:{:x},{:x},{:x};",
            x.to_bits(),
            c[0].to_bits(),
            c[1].to_bits(),
            c[2].to_bits()
        ));
    }
    s.push_str(" extinction=");
    for (x, r) in tf.extinction_points() {
        s.push_str(&format!("{:x}:{:x};", x.to_bits(), r.to_bits()));
    }
    s
}

/// The full cache key.
pub fn cache_key(mesh_key: &str, tf: &TransferFunction, cam: &Camera, integ: Integrator) -> String {
    format!(
        "ptbench-reference v{REFERENCE_VERSION} | {mesh_key} | {} | camera {} | integrator={} | termination={TERMINATION_TRANSMITTANCE:e}",
        tf_key(tf),
        cam.describe(),
        integ.name()
    )
}

/// A reference image, computed or read from the cache.
#[derive(Clone, Debug)]
pub struct Reference {
    /// The image (premultiplied RGBA, coverage).
    pub image: Image,
    /// Ray counts (also kept for cached images).
    pub stats: RaycastStats,
    /// Where the cached copy is (read or written), if caching is on.
    pub cache_path: Option<PathBuf>,
    /// True when the image came from the cache.
    pub cached: bool,
    /// Setup and trace seconds of the computation (of the original run, when cached).
    pub seconds: (f64, f64),
}

fn stats_json(s: &RaycastStats) -> serde_json::Value {
    serde_json::json!({
        "rays": s.rays, "covered": s.covered, "terminated": s.terminated, "stuck": s.stuck,
        "reentries": s.reentries, "reentered_rays": s.reentered_rays, "steps": s.steps,
        "segments": s.segments, "recovered": s.recovered, "non_finite": s.non_finite,
        "face_tests": s.face_tests,
    })
}

fn stats_from_json(v: &serde_json::Value) -> Option<RaycastStats> {
    let g = |k: &str| v.get(k).and_then(|x| x.as_u64());
    Some(RaycastStats {
        rays: g("rays")?,
        covered: g("covered")?,
        terminated: g("terminated")?,
        stuck: g("stuck")?,
        reentries: g("reentries")?,
        reentered_rays: g("reentered_rays")?,
        steps: g("steps")?,
        segments: g("segments")?,
        recovered: g("recovered")?,
        non_finite: g("non_finite")?,
        face_tests: g("face_tests")?,
    })
}

/// Reads the cached image for `key` from `dir`, if present, its key matches and its header
/// declares `size` (a damaged cache file whose header declared 100000×100000 pixels was
/// read, and the read aborted allocating 40 GB a channel).
fn read_cache(
    dir: &Path,
    key: &str,
    size: (usize, usize),
) -> Option<(Image, RaycastStats, (f64, f64), PathBuf)> {
    let stem = format!("reference-{:016x}", fnv1a64(key));
    let exr = dir.join(format!("{stem}.exr"));
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join(format!("{stem}.json"))).ok()?)
            .ok()?;
    if meta.get("key")?.as_str()? != key {
        return None;
    }
    let stats = stats_from_json(meta.get("stats")?)?;
    let secs = (
        meta.get("setup_s")?.as_f64()?,
        meta.get("trace_s")?.as_f64()?,
    );
    let (w, h, _) = Image::exr_extent(&exr).ok()?;
    if (w, h) != size {
        return None;
    }
    let img = Image::read_exr(&exr).ok()?;
    Some((img, stats, secs, exr))
}

/// Writes `img` to `path` through a temporary file and a rename (concurrent sweeps never see
/// a half-written image).
fn write_atomic(path: &Path, img: &Image, comment: &str) -> anyhow::Result<()> {
    // Image::write_exr writes a temporary file beside `path` and renames it.
    Ok(img.write_exr(path, comment)?)
}

/// The reference image of `mesh` (named by `mesh_key`, see [`mesh_key`]) under `tf` and
/// `cam`: from `cache_dir` when it holds it, else ray-cast (and stored there).
pub fn reference(
    mesh: &Mesh,
    mesh_key: &str,
    tf: &TransferFunction,
    cam: &Camera,
    integ: Integrator,
    cache_dir: Option<&Path>,
) -> anyhow::Result<Reference> {
    let key = cache_key(mesh_key, tf, cam, integ);
    if let Some(dir) = cache_dir
        && let Some((image, stats, seconds, p)) =
            read_cache(dir, &key, (cam.width as usize, cam.height as usize))
        && image.width == cam.width as usize
        && image.height == cam.height as usize
    {
        return Ok(Reference {
            image,
            stats,
            cache_path: Some(p),
            cached: true,
            seconds,
        });
    }
    let method = Method::build(integ.name(), tf, &TableSpec::default())?;
    let out = raycast::render(mesh, cam, &method);
    let seconds = (out.setup.as_secs_f64(), out.trace.as_secs_f64());
    let mut cache_path = None;
    if let Some(dir) = cache_dir {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating the cache folder {}", dir.display()))?;
        let stem = format!("reference-{:016x}", fnv1a64(&key));
        let exr = dir.join(format!("{stem}.exr"));
        write_atomic(&exr, &out.image, &key)?;
        let meta = serde_json::json!({
            "key": key, "stats": stats_json(&out.stats),
            "setup_s": seconds.0, "trace_s": seconds.1,
        });
        renderers::output::write_bytes(
            &dir.join(format!("{stem}.json")),
            serde_json::to_string_pretty(&meta)?.as_bytes(),
        )
        .context("writing the cache key")?;
        cache_path = Some(exr);
    }
    Ok(Reference {
        image: out.image,
        stats: out.stats,
        cache_path,
        cached: false,
        seconds,
    })
}

/// The summary that `ptbench reference` prints.
pub fn summary(r: &Reference) -> String {
    let s = &r.stats;
    let pct = |n: u64| 100.0 * n as f64 / s.rays.max(1) as f64;
    let mut t = format!(
        "rays {}: covered {} ({:.1} %), re-entered {} ({} re-entries), terminated early {} \
         (transmittance < {TERMINATION_TRANSMITTANCE:e}), stuck {}, recovered steps {}, \
         non-finite segments {}\n",
        s.rays,
        s.covered,
        pct(s.covered),
        s.reentered_rays,
        s.reentries,
        s.terminated,
        s.stuck,
        s.recovered,
        s.non_finite
    );
    t.push_str(&format!(
        "cells crossed {} ({:.1} per covered ray), segments integrated {}, boundary-face tests {} ({:.1} per ray)\n",
        s.steps,
        s.steps as f64 / s.covered.max(1) as f64,
        s.segments,
        s.face_tests,
        s.face_tests as f64 / s.rays.max(1) as f64
    ));
    t
}

/// Most worker threads `--threads` takes (more than the cores is allowed: the image does
/// not depend on the count, and a test of that may want more threads than cores).
pub const MAX_THREADS: usize = 1024;

/// Runs `ptbench reference`.
pub fn run(args: &ReferenceArgs) -> anyhow::Result<()> {
    let pool = match args.threads {
        Some(n) => {
            anyhow::ensure!(n >= 1, "--threads {n}: give at least one thread");
            // An absurd count spawned that many OS threads: `--threads 100000` ran for
            // minutes on a 16x16 image before the first ray.
            let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
            anyhow::ensure!(
                n <= MAX_THREADS,
                "--threads {n} is more than {MAX_THREADS}; this machine has {cores} cores \
                 (leave --threads out to use them all)"
            );
            Some(rayon::ThreadPoolBuilder::new().num_threads(n).build()?)
        }
        None => None,
    };
    match pool {
        Some(p) => p.install(|| run_inner(args)),
        None => run_inner(args),
    }
}

fn run_inner(args: &ReferenceArgs) -> anyhow::Result<()> {
    crate::outputs::check_reference(args)?;
    // The TF first: a bad one is told before a large mesh loads.
    let tf = args.tf.load()?;
    let t0 = Instant::now();
    let (mesh, _) = args.mesh.opts.load(&args.mesh.mesh)?;
    let load_s = t0.elapsed().as_secs_f64();
    let cam = args.camera.camera(mesh.bounds())?;
    crate::memory::check(
        &format!("a {}x{} image", cam.width, cam.height),
        crate::memory::image_bytes(cam.width, cam.height),
        args.memory.budget()?,
    )?;
    let mkey = mesh_key(&mesh);
    let cache = (!args.no_cache).then_some(args.cache_dir.as_path());
    let r = reference(&mesh, &mkey, &tf, &cam, args.integrator, cache)?;
    crate::outln!(
        "reference: {} ({} tets), scalar {}, TF {}, integrator {}, {}x{}, {} threads",
        mesh.source(),
        mesh.tets().len(),
        mesh.scalar_name(),
        tf.name,
        args.integrator.name(),
        cam.width,
        cam.height,
        rayon::current_num_threads()
    );
    crate::outln!("camera: {}", cam.describe());
    crate::out!("{}", summary(&r));
    let t1 = Instant::now();
    // How it was made (the command, commit, machine and date), as `render`'s JSON beside
    // its image says: the reference's image said none of it. The identity stays last
    // (`compare` reads its fields to the end).
    let prov = crate::provenance::Provenance::capture();
    let comment = format!(
        "ptbench reference | mesh {} | scalar {} | TF {} | integrator {} | camera {} | \
         command {} | commit {} | machine {} | date {} | {}",
        mesh.source(),
        mesh.scalar_name(),
        tf.name,
        args.integrator.name(),
        cam.describe(),
        prov.command,
        prov.commit,
        prov.machine,
        prov.date,
        crate::compare::identity(&mesh, &tf, &cam)
    );
    r.image
        .write_exr(&args.out, &comment)
        .with_context(|| format!("writing {}", args.out.display()))?;
    if let Some(png) = &args.png {
        r.image.write_png(png, args.background)?;
    }
    let write_s = t1.elapsed().as_secs_f64();
    if r.cached {
        crate::outln!(
            "time: load {load_s:.3} s, image from the cache {} (computed earlier in setup {:.3} s + trace {:.3} s; --no-cache to recompute), write {write_s:.3} s",
            r.cache_path
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
            r.seconds.0,
            r.seconds.1
        );
    } else {
        crate::outln!(
            "time: load {load_s:.3} s, setup {:.3} s, trace {:.3} s, write {write_s:.3} s",
            r.seconds.0,
            r.seconds.1
        );
    }
    crate::outln!(
        "wrote {}{}",
        args.out.display(),
        args.png
            .as_ref()
            .map(|p| format!(" and {}", p.display()))
            .unwrap_or_default()
    );
    Ok(())
}
