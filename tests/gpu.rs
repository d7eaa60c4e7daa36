//! The wgpu renderer against its CPU twin: per method, table precision, interpolation and
//! fan path on a small generated scene (mean and p99 of the difference; counts of culled,
//! classified and drawn cells, fragments), scalars beyond the TF's knots, the u8 and f16
//! framebuffers against the CPU's emulation, hardware filtering (`poly*`, and `preint3d`
//! against the CPU's emulation of it per precision), the f32 `analytic` (twin
//! against the f64 method; GPU against the ray-cast reference) and `partial` (twin against
//! the f64 method), `--build gpu` against the CPU `doubling` build, table reuse and the
//! uploads after a TF change, the eye plane cutting the mesh (GPU against CPU and the
//! ray-cast reference, both fan paths), the awkward single cells of `geometry` (eye
//! inside too), lavapipe's filtering rule and its CPU emulation, and errors as results.
//! Where no adapter exists each GPU test prints one line saying it skipped and why (CI
//! installs lavapipe, so they run there). Images are 128×96 (96×72 and 32×32 for the
//! near-plane and single-cell cases); the module takes about 70 s on lavapipe on 2 busy
//! cores.

use fits::{Fit, Method, Precision, TableSpec, TransferFunction};
use renderers::camera::{Camera, Projection};
use renderers::gpu::{FanPath, GpuError, GpuRenderer};
use renderers::image::{Image, compare, coverage_mismatch};
use renderers::mesh::Mesh;
use renderers::pt::{Framebuffer, Interp, Order, PtOptions, Shading, mpvo_order, render};
use renderers::source::{MeshSource, load};

/// A GPU renderer, or `None` after printing why the test is skipped.
fn gpu_or_skip(test: &str) -> Option<GpuRenderer> {
    match GpuRenderer::new() {
        Ok(g) => Some(g),
        Err(e @ GpuError::NoAdapter(_)) => {
            eprintln!("SKIPPED {test}: {e}");
            None
        }
        Err(e) => panic!("{test}: a GPU adapter exists but the renderer failed: {e}"),
    }
}

/// The prototype scene at 128×96 (orthographic framing), TF `smooth`, MPVO order.
fn scene() -> (Mesh, TransferFunction, Camera, Order) {
    let src = MeshSource::parse("prototype", None, None).unwrap();
    let mesh = load(&src, None, renderers::generate::DEFAULT_SEED).unwrap();
    let tf = fits::tf::builtin("smooth").unwrap();
    let b = mesh.bounds();
    let cam = Camera::framing(b.min.into(), b.max.into(), 128, 96).unwrap();
    let order = mpvo_order(&mesh, &cam);
    (mesh, tf, cam, order)
}

fn spec(mesh: &Mesh, precision: Precision) -> TableSpec {
    TableSpec {
        l_max: mesh.max_thickness(),
        precision,
        fit: Fit::Slice,
        ..TableSpec::default()
    }
}

/// `(mean, p99, max, coverage mismatches)` of GPU against CPU.
fn diff(gpu: &Image, cpu: &Image) -> (f64, f64, f64, usize) {
    let m = compare(gpu, cpu, ("gpu", "cpu"), None).unwrap();
    (
        m.mean_abs,
        m.p99_abs,
        m.max_abs,
        coverage_mismatch(gpu, cpu),
    )
}

/// One render of a configuration by both renderers.
struct Case {
    label: String,
    mean: f64,
    p99: f64,
    max: f64,
    coverage: usize,
    fragments: (u64, u64),
    triangles: (usize, usize),
    fans: FanPath,
}

#[allow(clippy::too_many_arguments)]
fn run_case(
    gpu: &mut GpuRenderer,
    label: &str,
    mesh: &Mesh,
    tf: &TransferFunction,
    cam: &Camera,
    order: &Order,
    name: &str,
    sp: &TableSpec,
    opts: &PtOptions,
) -> Case {
    let vl = name == "vertex-linear";
    let m = Method::build(if vl { "analytic" } else { name }, tf, sp).unwrap();
    let shading = if vl {
        Shading::VertexLinear(&m)
    } else {
        Shading::Segment(&m)
    };
    let (cpu, cs) = render(mesh, tf, cam, order, &shading, opts);
    let (img, gs) = gpu
        .render(mesh, tf, cam, order, &shading, opts)
        .unwrap_or_else(|e| panic!("{label}: {e}"));
    let (mean, p99, max, coverage) = diff(&img, &cpu);
    let c = Case {
        label: label.to_string(),
        mean,
        p99,
        max,
        coverage,
        fragments: (gs.pt.fragments, cs.fragments),
        triangles: (gs.pt.triangles, cs.triangles),
        fans: gs.fans,
    };
    eprintln!(
        "{:<22} GPU ({:?} fans) vs CPU: mean {:.3e} p99 {:.3e} max {:.3e}; coverage mismatch {}; fragments {} / {}; triangles {} / {}",
        c.label,
        c.fans,
        c.mean,
        c.p99,
        c.max,
        c.coverage,
        c.fragments.0,
        c.fragments.1,
        c.triangles.0,
        c.triangles.1
    );
    c
}

/// Fragments (and covered pixels) the two renderers may disagree on: both draw the same
/// triangles with the top-left rule at 1/256-pixel snapping, but the GPU snaps f32 clip
/// coordinates and the CPU f64 pixel positions, so a vertex within rounding of a snapping
/// boundary can move one sample across an edge. Measured: 0 of 125,231 fragments at
/// 128×96 (every case here), 1 of 12.5 M at 1280×960 (`ptbench render --mesh prototype`).
const FILL_RULE_OUTLIERS: u64 = 2;

/// Checks a case against mean/p99 bounds; the triangle count must be identical (the GPU
/// draws exactly the CPU's triangles), the fragment count (the GPU's from an occlusion
/// query) and the coverage within [`FILL_RULE_OUTLIERS`].
fn check(c: &Case, mean: f64, p99: f64, fails: &mut Vec<String>) {
    if c.mean > mean || c.p99 > p99 {
        fails.push(format!(
            "{}: mean {:e} (bound {mean:e}), p99 {:e} (bound {p99:e})",
            c.label, c.mean, c.p99
        ));
    }
    if c.coverage as u64 > FILL_RULE_OUTLIERS
        || c.fragments.0.abs_diff(c.fragments.1) > FILL_RULE_OUTLIERS
        || c.triangles.0 != c.triangles.1
    {
        fails.push(format!(
            "{}: coverage mismatch {}, fragments {:?}, triangles {:?}",
            c.label, c.coverage, c.fragments, c.triangles
        ));
    }
}

/// Mean GPU−CPU difference (premultiplied RGBA, pooled channels, covered pixels) of the
/// table methods under an orthographic camera, at every table precision. Both renderers
/// fetch the same texels (the GPU decodes the same quantised levels) and filter with the
/// same f32 operations; they differ in the fragment attributes: the GPU classifies in f32
/// (the compute pass; the CPU-written fans are f64 rounded to f32) and its rasteriser
/// interpolates `(Sf, Sb, l)` in f32 from the snapped vertex positions, the CPU from f64
/// plane equations of the unsnapped ones. Measured on lavapipe (llvmpipe, Mesa 22.3.6),
/// every method at f32 (`analytic` in f32 against the CPU's f64) and poly2 / preint3d at
/// f16/u16/u12/u8: compute-pass fans 2.12e-7 … 2.73e-7, CPU-written fans 1.81e-7 …
/// 2.19e-7, so 5e-7 is the largest with a 1.8× margin.
const PARITY_MEAN: f64 = 5e-7;
/// 99th percentile of the difference, see [`PARITY_MEAN`]. Measured 1.13e-6 … 1.25e-6
/// (compute pass), 1.03e-6 … 1.07e-6 (CPU fans); bound with a 2.4× margin.
const PARITY_P99: f64 = 3e-6;
/// `vertex-linear` interpolates RGBA, whose gradients are steeper than those of
/// `(Sf, Sb, l)`'s lookups, so the same attribute difference weighs more. Measured mean
/// 4.4e-7, p99 2.1e-6; bounds with a 2.3× margin.
const VERTEX_LINEAR_MEAN: f64 = 1e-6;
/// See [`VERTEX_LINEAR_MEAN`].
const VERTEX_LINEAR_P99: f64 = 5e-6;
/// A perspective camera (the prototype from 20° field of view): the attribute difference
/// grows with the depth range across a triangle. Measured `poly2` screen-linear mean 3.4e-7,
/// p99 2.1e-6; perspective-correct (the fragment divides by the interpolated 1/z, in f32 on
/// the GPU, f64 on the CPU) mean 4.8e-7, p99 2.7e-6 (compute-pass fans; CPU fans 2.2e-7 /
/// 1.9e-6 and 4.1e-7 / 2.3e-6); bounds with a 2× margin.
const PERSPECTIVE_MEAN: f64 = 1e-6;
/// See [`PERSPECTIVE_MEAN`].
const PERSPECTIVE_P99: f64 = 6e-6;
/// The GPU's real Rgba8Unorm blending against the CPU's 8-bit emulation (source and every
/// blend result rounded to 8 bits). Measured on lavapipe: mean 2.8e-5 (`poly2`), 2.7e-5
/// (`stein`), p99 0, max one level (1/255); with the source left unrounded the emulation
/// was 170× worse (mean 4.2e-3, max 10 levels), which is how the rounding of the source was
/// found. Bound: 3.5× the measured mean.
const FB_U8_MEAN: f64 = 1e-4;
/// At least 99 % of the channel values identical (p99 below half a level).
const FB_U8_P99: f64 = 0.5 / 255.0;
/// No value more than two levels apart (measured: one).
const FB_U8_MAX: f64 = 2.0 / 255.0 + 1e-6;

#[test]
fn gpu_matches_cpu_per_method_at_f32() {
    let Some(mut gpu) = gpu_or_skip("gpu_matches_cpu_per_method_at_f32") else {
        return;
    };
    let (mesh, tf, cam, order) = scene();
    let opts = PtOptions::default();
    let mut fails = Vec::new();
    let base = spec(&mesh, Precision::F32);
    let log = TableSpec {
        l_axis: fits::LAxis::Log,
        ..base.clone()
    };
    let lsq = TableSpec {
        fit: Fit::Lsq,
        ..base.clone()
    };
    // `--stein-texels 64`: the GPU's 1D texture is the CPU's table whatever its size (with
    // the default's 4096 texels instead the image would differ by the 64-texel table's own
    // change, measured below: mean 8.9e-6 on this scene, 18× the bound).
    let stein64 = TableSpec {
        stein_texels: 64,
        ..base.clone()
    };
    // `--stein-filter nearest` (`stein_fetch_nearest.wgsl`), at 64 texels so that the
    // lookup's change is large (checked below).
    let stein64n = TableSpec {
        stein_filter: fits::SteinFilter::Nearest,
        ..stein64.clone()
    };
    let cases: &[(&str, &str, &TableSpec)] = &[
        ("stein", "stein", &base),
        ("stein-64-texels", "stein", &stein64),
        ("stein-64-nearest", "stein", &stein64n),
        ("poly0", "poly0", &base),
        ("poly1", "poly1", &base),
        ("poly2", "poly2", &base),
        ("poly2-lsq", "poly2", &lsq),
        ("poly3", "poly3", &base),
        ("poly4", "poly4", &base),
        ("preint3d", "preint3d", &base),
        ("preint3d-log", "preint3d", &log),
        ("vertex-linear", "vertex-linear", &base),
        ("analytic-f32", "analytic", &base),
        ("partial-f32", "partial", &base),
    ];
    for &(label, name, sp) in cases {
        let c = run_case(&mut gpu, label, &mesh, &tf, &cam, &order, name, sp, &opts);
        if name == "vertex-linear" {
            check(&c, VERTEX_LINEAR_MEAN, VERTEX_LINEAR_P99, &mut fails);
        } else {
            check(&c, PARITY_MEAN, PARITY_P99, &mut fails);
        }
    }
    // The 64-texel case can fail: its table changes the image by far more than the bound.
    let cpu_image = |sp: &TableSpec| {
        let m = Method::build("stein", &tf, sp).unwrap();
        render(&mesh, &tf, &cam, &order, &Shading::Segment(&m), &opts).0
    };
    let (moved, ..) = diff(&cpu_image(&stein64), &cpu_image(&base));
    eprintln!("stein 64 texels against 4096 on the CPU: mean {moved:.3e}");
    assert!(
        moved > 10.0 * PARITY_MEAN,
        "64 texels moved the CPU image by only {moved:e}: the case shows nothing"
    );
    let (moved, ..) = diff(&cpu_image(&stein64n), &cpu_image(&stein64));
    eprintln!("stein 64 texels nearest against linear on the CPU: mean {moved:.3e}");
    assert!(
        moved > 10.0 * PARITY_MEAN,
        "the nearest lookup moved the CPU image by only {moved:e}: the case shows nothing"
    );
    // The CPU-written fans (f64 classification), the fallback path.
    gpu.set_fan_path(FanPath::Cpu);
    for &(label, name, sp) in cases.iter().filter(|c| c.0 == "poly2" || c.0 == "preint3d") {
        let label = format!("{label}-cpu-fans");
        let c = run_case(&mut gpu, &label, &mesh, &tf, &cam, &order, name, sp, &opts);
        assert_eq!(c.fans, FanPath::Cpu);
        if name == "vertex-linear" {
            check(&c, VERTEX_LINEAR_MEAN, VERTEX_LINEAR_P99, &mut fails);
        } else {
            check(&c, PARITY_MEAN, PARITY_P99, &mut fails);
        }
    }
    assert!(fails.is_empty(), "{fails:#?}");
}

#[test]
fn gpu_matches_cpu_at_limited_precision() {
    let Some(mut gpu) = gpu_or_skip("gpu_matches_cpu_at_limited_precision") else {
        return;
    };
    let (mesh, tf, cam, order) = scene();
    let opts = PtOptions::default();
    let mut fails = Vec::new();
    for p in [
        Precision::F16,
        Precision::U16,
        Precision::U12,
        Precision::U8,
    ] {
        // (`stein` has no table precision: its 1D table is f32.)
        for name in ["poly2", "poly4", "preint3d", "partial"] {
            let label = format!("{name}-{p}");
            let c = run_case(
                &mut gpu,
                &label,
                &mesh,
                &tf,
                &cam,
                &order,
                name,
                &spec(&mesh, p),
                &opts,
            );
            check(&c, PARITY_MEAN, PARITY_P99, &mut fails);
        }
    }
    assert!(fails.is_empty(), "{fails:#?}");
}

#[test]
fn gpu_matches_cpu_in_perspective() {
    let Some(mut gpu) = gpu_or_skip("gpu_matches_cpu_in_perspective") else {
        return;
    };
    let (mesh, tf, _, _) = scene();
    let b = mesh.bounds();
    let (lo, hi) = (glam::DVec3::from(b.min), glam::DVec3::from(b.max));
    let c = 0.5 * (lo + hi);
    let cam = Camera::look_at(
        c + glam::DVec3::new(0.3, -2.2, 1.1) * (hi - lo).length(),
        c,
        glam::DVec3::Z,
        Projection::Perspective { fov_deg: 20.0 },
        128,
        96,
    )
    .unwrap();
    let order = mpvo_order(&mesh, &cam);
    let mut fails = Vec::new();
    for interp in [Interp::Screen, Interp::Perspective] {
        let opts = PtOptions {
            interp,
            ..PtOptions::default()
        };
        let label = format!("poly2-{interp:?}");
        let c = run_case(
            &mut gpu,
            &label,
            &mesh,
            &tf,
            &cam,
            &order,
            "poly2",
            &spec(&mesh, Precision::F32),
            &opts,
        );
        check(&c, PERSPECTIVE_MEAN, PERSPECTIVE_P99, &mut fails);
    }
    assert!(fails.is_empty(), "{fails:#?}");
}

#[test]
fn gpu_u8_framebuffer_matches_the_cpu_emulation() {
    let Some(mut gpu) = gpu_or_skip("gpu_u8_framebuffer_matches_the_cpu_emulation") else {
        return;
    };
    let (mesh, tf, cam, order) = scene();
    let opts = PtOptions {
        framebuffer: Framebuffer::U8,
        ..PtOptions::default()
    };
    let mut fails = Vec::new();
    for name in ["poly2", "stein"] {
        let c = run_case(
            &mut gpu,
            &format!("{name}-fb-u8"),
            &mesh,
            &tf,
            &cam,
            &order,
            name,
            &spec(&mesh, Precision::F32),
            &opts,
        );
        check(&c, FB_U8_MEAN, FB_U8_P99, &mut fails);
        if c.max > FB_U8_MAX {
            fails.push(format!("{}: max {:e} above {FB_U8_MAX:e}", c.label, c.max));
        }
    }
    assert!(fails.is_empty(), "{fails:#?}");
}

#[test]
fn gpu_errors_are_results() {
    let Some(mut gpu) = gpu_or_skip("gpu_errors_are_results") else {
        return;
    };
    let (mesh, tf, cam, order) = scene();
    // A method without a GPU shader: a clear error naming it, no panic.
    let m = Method::build("exact", &tf, &TableSpec::default()).unwrap();
    let e = gpu
        .render(
            &mesh,
            &tf,
            &cam,
            &order,
            &Shading::Segment(&m),
            &PtOptions::default(),
        )
        .expect_err("exact has no GPU shader");
    assert!(matches!(e, GpuError::Unsupported(_)), "{e}");
    assert!(e.to_string().contains("exact"), "{e}");
    // Front to back is the CPU renderer's: refused, not drawn back to front.
    let poly2 = Method::build("poly2", &tf, &TableSpec::default()).unwrap();
    let e = gpu
        .render(
            &mesh,
            &tf,
            &cam,
            &order,
            &Shading::Segment(&poly2),
            &PtOptions {
                front_to_back: true,
                ..PtOptions::default()
            },
        )
        .expect_err("front to back is CPU only");
    assert!(matches!(e, GpuError::FrontToBack), "{e}");
    // An image beyond the 2D texture limit: refused naming the limit.
    let mut big = cam;
    big.width = 1 << 20;
    let e = gpu
        .render(
            &mesh,
            &tf,
            &big,
            &order,
            &Shading::Constant([0.1; 4]),
            &PtOptions::default(),
        )
        .expect_err("a 2^20-pixel-wide image exceeds every device's limit");
    assert!(e.to_string().contains("max_texture_dimension_2d"), "{e}");
    // A table beyond the 3D texture limit, through the same check the upload uses.
    let dev = renderers::gpu::device::Gpu::open().unwrap();
    let n = dev.limits.max_texture_dimension_3d + 1;
    let e = dev
        .check_texture(
            "preint3d 3D table",
            renderers::gpu::wgpu::TextureDimension::D3,
            [n, n, 2],
        )
        .expect_err("one texel beyond the limit");
    assert!(e.to_string().contains("max_texture_dimension_3d"), "{e}");
    // The renderer still works after the errors.
    let (img, _) = gpu
        .render(
            &mesh,
            &tf,
            &cam,
            &order,
            &Shading::Constant([0.1; 4]),
            &PtOptions::default(),
        )
        .unwrap();
    assert!(img.data.iter().any(|p| p[3] > 0.0));
}

/// Largest absolute error of the f32 `analytic` twin (premultiplied RGBA, any channel)
/// against the f64 `analytic` at the same f32 inputs, over a grid of segments of every
/// built-in TF (scalars 5 % beyond the domain on both sides, `l` from 1e-6 to 4.9).
/// Measured 1.7e-7 … 9.7e-7 (the largest on `spiky`); bound with a 2× margin. (The special
/// functions alone: `erfcx_f32` 3.8e-7, `dawson_f32` 6.6e-7 relative.)
const ANALYTIC_F32_MAX: f64 = 2e-6;

#[test]
fn analytic_f32_twin_against_f64() {
    use renderers::gpu::analytic::{AnalyticF32, dawson_f32, erfcx_f32};
    // The special functions against fits' f64 ones (relative).
    let mut worst = [0.0f64; 2];
    for k in 0..4000 {
        let x = 1e-3 * 1.004f64.powi(k) - 1e-3;
        let e =
            (erfcx_f32(x as f32) as f64 - fits::special::erfcx(x)).abs() / fits::special::erfcx(x);
        let d = if x > 0.0 {
            (dawson_f32(x as f32) as f64 - fits::special::dawson(x)).abs()
                / fits::special::dawson(x)
        } else {
            0.0
        };
        worst = [worst[0].max(e), worst[1].max(d)];
    }
    eprintln!(
        "erfcx_f32 worst relative error {:.3e}, dawson_f32 {:.3e}",
        worst[0], worst[1]
    );
    let mut worst_all = 0.0f64;
    for name in fits::tf::builtin_names() {
        let tf = fits::tf::builtin(name).unwrap();
        let twin = AnalyticF32::new(&tf);
        let exact = fits::analytic::Analytic::new(&tf);
        let (lo, hi) = tf.domain();
        let mut worst = 0.0f64;
        for i in 0..=24 {
            for j in 0..=24 {
                for k in 0..=24 {
                    let sf = (lo + (hi - lo) * (i as f64 / 24.0 * 1.1 - 0.05)) as f32;
                    let sb = (lo + (hi - lo) * (j as f64 / 24.0 * 1.1 - 0.05)) as f32;
                    let l = (1e-6 * 1.9f64.powi(k)) as f32;
                    let got = twin.integrate(sf, sb, l);
                    let want = exact.eval(sf as f64, sb as f64, l as f64).to_array();
                    for c in 0..4 {
                        worst = worst.max((got[c] as f64 - want[c]).abs());
                    }
                }
            }
        }
        eprintln!("analytic f32 twin vs f64 on '{name}': max abs error {worst:.3e}");
        worst_all = worst_all.max(worst);
    }
    assert!(worst_all <= ANALYTIC_F32_MAX, "{worst_all:e}");
}

/// Largest absolute error of the f32 `partial` twin (`PartialF32`, the arithmetic of
/// `partial.wgsl`) against the f64 `partial` with the same Ψ table, over the grid of
/// [`ANALYTIC_F32_MAX`] (every built-in TF, scalars 5 % beyond the domain, `l` from 1e-6
/// to 4.9), at f32 and u8 tables. Measured on this machine: 1.5e-7 … 9.4e-7 at f32 tables,
/// 6.2e-6 on `spiky` at u8 (the f32 rounding of the lookup's coordinates times the steep
/// slope of the 8-bit table), so 1.25e-5 is the largest with a 2× margin. The method's own
/// error on the same grid (f64 `partial` against f64 `analytic`) is 1.1e-5 … 2.6e-3 at a
/// 256² f32 table and up to 2.6e-3 at u8, 10 to 10,000 times the twin's.
const PARTIAL_F32_MAX: f64 = 1.25e-5;

#[test]
fn partial_f32_twin_against_f64() {
    use renderers::gpu::partial::PartialF32;
    let mut worst_all = 0.0f64;
    for name in fits::tf::builtin_names() {
        let tf = fits::tf::builtin(name).unwrap();
        for precision in [Precision::F32, Precision::U8] {
            let sp = TableSpec {
                precision,
                ..TableSpec::default()
            };
            let m = fits::partial::Partial::new(&tf, &sp).unwrap();
            let twin = PartialF32::new(&m);
            let exact = fits::analytic::Analytic::new(&tf);
            let (lo, hi) = tf.domain();
            let (mut worst, mut method) = (0.0f64, 0.0f64);
            for i in 0..=24 {
                for j in 0..=24 {
                    for k in 0..=24 {
                        let sf = (lo + (hi - lo) * (i as f64 / 24.0 * 1.1 - 0.05)) as f32;
                        let sb = (lo + (hi - lo) * (j as f64 / 24.0 * 1.1 - 0.05)) as f32;
                        let l = (1e-6 * 1.9f64.powi(k)) as f32;
                        let got = twin.integrate(sf, sb, l);
                        let (f, b, l) = (sf as f64, sb as f64, l as f64);
                        let want = fits::SegmentMethod::integrate(&m, f, b, l).to_array();
                        let truth = exact.eval(f, b, l).to_array();
                        for c in 0..4 {
                            worst = worst.max((got[c] as f64 - want[c]).abs());
                            method = method.max((want[c] - truth[c]).abs());
                        }
                    }
                }
            }
            eprintln!(
                "partial f32 twin vs f64 partial on '{name}' at {precision}: max abs {worst:.3e} (f64 partial vs analytic: {method:.3e})"
            );
            worst_all = worst_all.max(worst);
        }
    }
    assert!(worst_all <= PARTIAL_F32_MAX, "{worst_all:e}");
}

/// The GPU's f32 `analytic` on a convex mesh (the prototype box, MPVO: an exact order)
/// against the ray-cast reference (f64 `analytic`, front-to-back f64 compositing): f32
/// integration, f32 attributes and the f32 framebuffer together. Measured on lavapipe:
/// mean 4.5e-7, p99 1.6e-6 (the CPU renderer with f64 `analytic`: 2.7e-7, 4.2e-7; the max,
/// 2.9e-4 for both, is a pixel centre on a projected edge); bounds with a 2.2× margin, an
/// order of magnitude inside issue 4's PT-vs-reference bounds (1e-6, 1e-5).
const GPU_ANALYTIC_MEAN: f64 = 1e-6;
/// See [`GPU_ANALYTIC_MEAN`].
const GPU_ANALYTIC_P99: f64 = 4e-6;

#[test]
fn gpu_analytic_against_the_ray_cast_reference() {
    let Some(mut gpu) = gpu_or_skip("gpu_analytic_against_the_ray_cast_reference") else {
        return;
    };
    let (mesh, tf, cam, order) = scene();
    let m = Method::build("analytic", &tf, &TableSpec::default()).unwrap();
    let reference = renderers::raycast::render(&mesh, &cam, &m).image;
    let (img, _) = gpu
        .render(
            &mesh,
            &tf,
            &cam,
            &order,
            &Shading::Segment(&m),
            &PtOptions::default(),
        )
        .unwrap();
    let g = compare(&img, &reference, ("gpu", "reference"), None).unwrap();
    let (cpu, _) = render(
        &mesh,
        &tf,
        &cam,
        &order,
        &Shading::Segment(&m),
        &PtOptions::default(),
    );
    let c = compare(&cpu, &reference, ("cpu", "reference"), None).unwrap();
    eprintln!(
        "analytic vs ray-cast reference: GPU f32 mean {:.3e} p99 {:.3e} max {:.3e}; CPU f64 mean {:.3e} p99 {:.3e} max {:.3e}",
        g.mean_abs, g.p99_abs, g.max_abs, c.mean_abs, c.p99_abs, c.max_abs
    );
    assert!(g.mean_abs <= GPU_ANALYTIC_MEAN, "mean {:e}", g.mean_abs);
    assert!(g.p99_abs <= GPU_ANALYTIC_P99, "p99 {:e}", g.p99_abs);
}

/// Culling and classification of the compute pass against the CPU's: a TF with
/// zero-extinction gaps and steps (`steps`), and a camera zoomed in so that part of the mesh
/// is off-screen. The counts are decided by exact comparisons of the scalars with the
/// knots (identical in f32 here) and by the screen bounding box (a tetrahedron within f32
/// rounding of the image border could move), so they must agree exactly on this scene.
#[test]
fn gpu_culls_and_classifies_as_the_cpu() {
    let Some(mut gpu) = gpu_or_skip("gpu_culls_and_classifies_as_the_cpu") else {
        return;
    };
    let (mesh, _, _, _) = scene();
    let tf = fits::tf::builtin("steps").unwrap();
    let b = mesh.bounds();
    let (lo, hi) = (glam::DVec3::from(b.min), glam::DVec3::from(b.max));
    let c = 0.5 * (lo + hi);
    let cam = Camera::look_at(
        c + glam::DVec3::new(0.0, -3.0, 0.4) * (hi - lo).length(),
        c + 0.2 * (hi - lo),
        glam::DVec3::Z,
        Projection::Orthographic {
            height: 0.5 * (hi - lo).length(),
        },
        128,
        96,
    )
    .unwrap();
    let order = mpvo_order(&mesh, &cam);
    let m = Method::build("poly2", &tf, &spec(&mesh, Precision::F32)).unwrap();
    let sh = Shading::Segment(&m);
    let opts = PtOptions::default();
    let (cpu, cs) = render(&mesh, &tf, &cam, &order, &sh, &opts);
    let (img, gs) = gpu.render(&mesh, &tf, &cam, &order, &sh, &opts).unwrap();
    let g = &gs.pt;
    eprintln!("cpu {cs:?}\ngpu {g:?}");
    assert_eq!(gs.fans, FanPath::Compute);
    assert!(cs.culled_invisible > 0 && cs.culled_offscreen > 0, "{cs:?}");
    assert_eq!(
        (
            g.culled_invisible,
            g.culled_offscreen,
            g.class1,
            g.class2,
            g.degenerate,
            g.near_clipped,
            g.triangles
        ),
        (
            cs.culled_invisible,
            cs.culled_offscreen,
            cs.class1,
            cs.class2,
            cs.degenerate,
            cs.near_clipped,
            cs.triangles
        )
    );
    let (mean, p99, _, cov) = diff(&img, &cpu);
    eprintln!("steps, zoomed: mean {mean:.3e} p99 {p99:.3e}, coverage mismatch {cov}");
    assert!(
        mean <= PARITY_MEAN && p99 <= PARITY_P99,
        "mean {mean:e} p99 {p99:e}"
    );
}

#[test]
fn gpu_reuses_uploaded_tables_until_they_change() {
    let Some(mut gpu) = gpu_or_skip("gpu_reuses_uploaded_tables_until_they_change") else {
        return;
    };
    let (mesh, tf, cam, order) = scene();
    let opts = PtOptions::default();
    let sp = spec(&mesh, Precision::F32);
    let a = Method::build("poly2", &tf, &sp).unwrap();
    let (img_a, s1) = gpu
        .render(&mesh, &tf, &cam, &order, &Shading::Segment(&a), &opts)
        .unwrap();
    let (_, s2) = gpu
        .render(&mesh, &tf, &cam, &order, &Shading::Segment(&a), &opts)
        .unwrap();
    assert!(
        s1.table_upload.is_some() && s2.table_upload.is_none(),
        "{s1:?} {s2:?}"
    );
    // Another TF: new tables, uploaded again, and a different image.
    let tf2 = fits::tf::builtin("steps").unwrap();
    let b = Method::build("poly2", &tf2, &sp).unwrap();
    let (img_b, s3) = gpu
        .render(&mesh, &tf2, &cam, &order, &Shading::Segment(&b), &opts)
        .unwrap();
    assert!(s3.table_upload.is_some());
    assert!(renderers::image::pixels_differing(&img_a, &img_b, 1e-3) > 0);
}

/// The GPU's real Rgba16Float blending against the CPU's f16 emulation (source and every
/// blend result rounded to the nearest half). Measured on lavapipe: mean 1.27e-3, p99
/// 4.9e-3, the same as the GPU's f16 image against the f32 one: lavapipe converts blend
/// results to half by rounding toward zero, so its error drifts one way where the CPU's
/// round-to-nearest errors cancel. (An experiment with round-toward-zero in the CPU
/// emulation gave mean 6.2e-5, p99 4.9e-4, one half ulp below 1.) The CPU keeps
/// round-to-nearest, IEEE's default; bounds: the lavapipe figures with a 2× margin.
const FB_F16_MEAN: f64 = 2.5e-3;
/// See [`FB_F16_MEAN`].
const FB_F16_P99: f64 = 1e-2;

#[test]
fn gpu_f16_framebuffer_matches_the_cpu_emulation() {
    let Some(mut gpu) = gpu_or_skip("gpu_f16_framebuffer_matches_the_cpu_emulation") else {
        return;
    };
    let (mesh, tf, cam, order) = scene();
    let opts = PtOptions {
        framebuffer: Framebuffer::F16,
        ..PtOptions::default()
    };
    let mut fails = Vec::new();
    let c = run_case(
        &mut gpu,
        "poly2-fb-f16",
        &mesh,
        &tf,
        &cam,
        &order,
        "poly2",
        &spec(&mesh, Precision::F32),
        &opts,
    );
    check(&c, FB_F16_MEAN, FB_F16_P99, &mut fails);
    // Against the f32 framebuffer: what the half-float target costs.
    let m = Method::build("poly2", &tf, &spec(&mesh, Precision::F32)).unwrap();
    let (f32_img, _) = render(
        &mesh,
        &tf,
        &cam,
        &order,
        &Shading::Segment(&m),
        &PtOptions::default(),
    );
    let (f16_img, _) = gpu
        .render(&mesh, &tf, &cam, &order, &Shading::Segment(&m), &opts)
        .unwrap();
    let e = compare(&f16_img, &f32_img, ("f16", "f32"), None).unwrap();
    eprintln!(
        "f16 framebuffer vs f32: mean {:.3e} p99 {:.3e} max {:.3e}",
        e.mean_abs, e.p99_abs, e.max_abs
    );
    // Both images hold half-float values only, and the CPU's differs from its f32 image.
    let (cpu16, _) = render(&mesh, &tf, &cam, &order, &Shading::Segment(&m), &opts);
    let is_half = |img: &Image| {
        img.data
            .iter()
            .flatten()
            .all(|&v| half::f16::from_f32(v).to_f32() == v)
    };
    assert!(is_half(&cpu16) && is_half(&f16_img));
    assert!(renderers::image::pixels_differing(&cpu16, &f32_img, 0.0) > 0);
    assert!(fails.is_empty(), "{fails:#?}");
}

/// `poly*` at u8 tables with the sampler's hardware linear filtering against the CPU lookup
/// (f32 bilinear weights). Measured on lavapipe: mean 9.14e-4, p99 5.22e-3, max 1.09e-2
/// for poly2 and poly4 alike, thousands of times the shader-filtered path's difference
/// (with the coefficient tables alone sampled, before the `1 − exp` table was too: mean
/// 2.34e-4, p99 1.14e-3); with Rgba32Float tables the sampler matched the CPU as closely as
/// the shader does (mean 2.13e-7, so [`PARITY_MEAN`] bounds it). llvmpipe filters unorm8
/// textures in 8-bit fixed point: weights rounded to 1/256, each lerp rounded to 8 bits
/// ([`lavapipe_filters_unorm8_in_8_bit_fixed_point`]), which the CPU lookup emulates on
/// request ([`HW_FILTER_EMULATED_MEAN`]). Bounds: the measured values with a 2.1× margin.
const HW_FILTER_U8_MEAN: f64 = 2e-3;
/// See [`HW_FILTER_U8_MEAN`].
const HW_FILTER_U8_P99: f64 = 1.1e-2;

/// The GPU's hardware-filtered u8 `poly*` tables (the coefficients and the `1 − exp`
/// table) against the CPU lookup that emulates lavapipe's filtering
/// (`PolyMethod::with_hardware_filter_u8`, `ExpTable::lookup_hw_u8`). Measured on lavapipe:
/// mean 2.30e-6, p99 1.19e-7, max 2.32e-3 for poly2 and poly4 (against the plain CPU lookup:
/// 9.14e-4, 5.22e-3, [`HW_FILTER_U8_MEAN`]): 99 % of the fragments agree to f32 rounding;
/// the mean comes from the rare fragments where the sampler's 8-bit weight of the steep
/// `1 − exp` table rounds the other way (its texel coordinate is not exactly the
/// emulation's f32 one) and `α` moves by one 8-bit level (the max). Asserted on lavapipe
/// only (another adapter filters by its own rule); bounds 3×, and the emulation must remove
/// at least [`HW_FILTER_EMULATED_GAIN`] of the difference (measured 397×).
const HW_FILTER_EMULATED_MEAN: f64 = 7e-6;
/// See [`HW_FILTER_EMULATED_MEAN`].
const HW_FILTER_EMULATED_P99: f64 = 3.6e-7;
/// See [`HW_FILTER_EMULATED_MEAN`]: (GPU vs plain CPU mean) / (GPU vs emulation mean),
/// measured 397, bound a third of it.
const HW_FILTER_EMULATED_GAIN: f64 = 130.0;

#[test]
fn gpu_hardware_filtering_against_the_cpu_lookup() {
    let Some(mut gpu) = gpu_or_skip("gpu_hardware_filtering_against_the_cpu_lookup") else {
        return;
    };
    let (mesh, tf, cam, order) = scene();
    gpu.set_filter(renderers::gpu::Filter::Hardware);
    let mut fails = Vec::new();
    let mut plain_u8_mean = std::collections::HashMap::new();
    // `stein`'s f32 1D table (an n × 1 2D texture for the sampler): the sampler lerps it in
    // f32, so the plain CPU lookup is its twin within the shader path's parity bounds.
    let c = run_case(
        &mut gpu,
        "stein-hw-filter",
        &mesh,
        &tf,
        &cam,
        &order,
        "stein",
        &spec(&mesh, Precision::F32),
        &PtOptions::default(),
    );
    check(&c, PARITY_MEAN, PARITY_P99, &mut fails);
    for p in [Precision::F32, Precision::U8] {
        for name in ["poly2", "poly4"] {
            let label = format!("{name}-{p}-hw-filter");
            let c = run_case(
                &mut gpu,
                &label,
                &mesh,
                &tf,
                &cam,
                &order,
                name,
                &spec(&mesh, p),
                &PtOptions::default(),
            );
            if p == Precision::F32 {
                check(&c, PARITY_MEAN, PARITY_P99, &mut fails);
            } else {
                check(&c, HW_FILTER_U8_MEAN, HW_FILTER_U8_P99, &mut fails);
                plain_u8_mean.insert(name, c.mean);
            }
        }
    }
    assert!(fails.is_empty(), "{fails:#?}");
    // The CPU lookup emulating lavapipe's 8-bit filtering against the sampler itself.
    let lavapipe = gpu.adapter().contains("llvmpipe");
    for name in ["poly2", "poly4"] {
        let sp = spec(&mesh, Precision::U8);
        let Method::Poly(p) = Method::build(name, &tf, &sp).unwrap() else {
            unreachable!("{name} is a poly method")
        };
        let m = Method::Poly(p.with_hardware_filter_u8(true));
        let sh = Shading::Segment(&m);
        let opts = PtOptions::default();
        let (cpu, cs) = render(&mesh, &tf, &cam, &order, &sh, &opts);
        let (img, gs) = gpu.render(&mesh, &tf, &cam, &order, &sh, &opts).unwrap();
        let (mean, p99, max, cov) = diff(&img, &cpu);
        eprintln!(
            "{name}-u8-hw-filter vs the CPU's emulation of it: mean {mean:.3e} p99 {p99:.3e} max {max:.3e}; coverage mismatch {cov}; fragments {} / {}",
            gs.pt.fragments, cs.fragments
        );
        let gain = plain_u8_mean[name] / mean;
        eprintln!("{name}-u8: the emulation removes {gain:.0}x of the difference");
        if lavapipe
            && (mean > HW_FILTER_EMULATED_MEAN
                || p99 > HW_FILTER_EMULATED_P99
                || gain < HW_FILTER_EMULATED_GAIN)
        {
            fails.push(format!(
                "{name}-u8 emulated: mean {mean:e} p99 {p99:e} gain {gain:.0}"
            ));
        }
    }
    assert!(fails.is_empty(), "{fails:#?}");
}

/// One case of the hardware-filter emulation tests: the CPU render with `emulated` (the
/// lookup that emulates the sampler's filtering), the GPU's with it (`gpu` set to
/// `Filter::Hardware`: the sampler filters), and the CPU render with `plain` (the lookup
/// without emulation). Prints both differences; records a coverage mismatch, and on
/// lavapipe (`lavapipe`) a mean or p99 of |GPU − emulation| above `bounds`, in `fails`.
/// Returns the mean differences from the emulation and from the plain lookup.
#[allow(clippy::too_many_arguments)]
fn emulation_case(
    gpu: &mut GpuRenderer,
    (mesh, tf, cam, order): &(Mesh, TransferFunction, Camera, Order),
    label: &str,
    plain: &Method,
    emulated: &Method,
    (mean_max, p99_max): (f64, f64),
    lavapipe: bool,
    fails: &mut Vec<String>,
) -> (f64, f64) {
    let opts = PtOptions::default();
    let sh = Shading::Segment(emulated);
    let (cpu, cs) = render(mesh, tf, cam, order, &sh, &opts);
    let (img, gs) = gpu
        .render(mesh, tf, cam, order, &sh, &opts)
        .unwrap_or_else(|e| panic!("{label} hw-filter: {e}"));
    let (mean, p99, max, cov) = diff(&img, &cpu);
    let (cpu_plain, _) = render(mesh, tf, cam, order, &Shading::Segment(plain), &opts);
    let (pmean, pp99, pmax, _) = diff(&img, &cpu_plain);
    eprintln!(
        "{label} hw-filter vs the CPU's emulation: mean {mean:.3e} p99 {p99:.3e} max {max:.3e}; coverage mismatch {cov}; fragments {} / {} | vs the plain CPU lookup: mean {pmean:.3e} p99 {pp99:.3e} max {pmax:.3e}",
        gs.pt.fragments, cs.fragments
    );
    if cov != 0 {
        fails.push(format!("{label}: coverage mismatch {cov}"));
    }
    if lavapipe && (mean > mean_max || p99 > p99_max) {
        fails.push(format!(
            "{label}: mean {mean:e} (bound {mean_max:e}) p99 {p99:e} (bound {p99_max:e})"
        ));
    }
    (mean, pmean)
}

/// `preint3d` with the sampler's hardware trilinear filtering (`Filter::Hardware`) against
/// the CPU lookup that emulates lavapipe's filtering (`Preint3dMethod::with_hardware_filter_u8`;
/// above u8 the sampler filters in f32 and the emulation is the plain lookup), per
/// precision, linear and log thickness axes, and thicknesses above `l_max` (composed). The
/// GPU's difference from the plain CPU lookup (what the shader-filtered path computes) is
/// printed beside it: at u8 the emulation removes it. Bounds asserted on lavapipe only
/// (another adapter filters by its own rule). Measured on lavapipe: see
/// [`HW_PREINT3D_EMULATED`].
#[test]
fn gpu_hardware_filtered_preint3d_against_the_cpu_emulation() {
    let Some(mut gpu) = gpu_or_skip("gpu_hardware_filtered_preint3d_against_the_cpu_emulation")
    else {
        return;
    };
    let scene = scene();
    let (mesh, tf) = (&scene.0, &scene.1);
    gpu.set_filter(renderers::gpu::Filter::Hardware);
    let lavapipe = gpu.adapter().contains("llvmpipe");
    let mut fails = Vec::new();
    let mut u8_plain = Vec::new();
    for &(p, axis, l_frac, mean_max, p99_max) in HW_PREINT3D_EMULATED {
        let mut sp = spec(mesh, p);
        sp.l_axis = axis;
        sp.l_max *= l_frac;
        let Method::Preint3d(m) = Method::build("preint3d", tf, &sp).unwrap() else {
            unreachable!("preint3d")
        };
        let plain = Method::Preint3d(m.clone());
        let emulated = Method::Preint3d(m.with_hardware_filter_u8(true));
        let label = format!("preint3d-{p}-{axis:?}-lmax×{l_frac}");
        let (mean, pmean) = emulation_case(
            &mut gpu,
            &scene,
            &label,
            &plain,
            &emulated,
            (mean_max, p99_max),
            lavapipe,
            &mut fails,
        );
        if p == Precision::U8 {
            u8_plain.push((mean, pmean));
        }
    }
    // At u8 the emulation must be what brings CPU and GPU together.
    for (mean, pmean) in u8_plain {
        if lavapipe && mean * HW_PREINT3D_U8_GAIN > pmean {
            fails.push(format!(
                "u8: emulated mean {mean:e} not {HW_PREINT3D_U8_GAIN}× below the plain lookup's {pmean:e}"
            ));
        }
    }
    assert!(fails.is_empty(), "{fails:#?}");
}

/// Cases of [`gpu_hardware_filtered_preint3d_against_the_cpu_emulation`]: precision, thickness
/// axis, `l_max` as a fraction of the mesh's thickest cell (½: thicker segments composed),
/// and the bounds on mean and p99 of |GPU − CPU emulation|. Measured on lavapipe (mean, p99;
/// the plain lookup's beside): u8 linear 2.54e-6, 1.19e-7 (9.68e-4, 3.97e-3); u8 log
/// 2.57e-6, 1.19e-7 (8.21e-4, 3.33e-3); u8 composed 1.92e-6, 1.19e-7 (5.95e-4, 2.51e-3) —
/// the u8 max, 2.5e-3, and the mean above the p99 come from the rare fragments whose weight
/// rounds the other way (the sampler's texel coordinate is not exactly the emulation's f32
/// one); u16 2.13e-7, 1.13e-6; f16 2.13e-7, 1.13e-6; f32 2.12e-7, 1.15e-6; f32 log composed
/// 2.13e-7, 1.15e-6 (above u8 the same as the plain lookup's: the sampler filters them in
/// f32). Bounds: measured × 3.
const HW_PREINT3D_EMULATED: &[(Precision, fits::LAxis, f64, f64, f64)] = &[
    (Precision::U8, fits::LAxis::Linear, 1.0, 7.6e-6, 3.6e-7),
    (Precision::U8, fits::LAxis::Log, 1.0, 7.7e-6, 3.6e-7),
    (Precision::U8, fits::LAxis::Linear, 0.5, 5.8e-6, 3.6e-7),
    (Precision::U16, fits::LAxis::Linear, 1.0, 6.4e-7, 3.4e-6),
    (Precision::F16, fits::LAxis::Linear, 1.0, 6.4e-7, 3.4e-6),
    (Precision::F32, fits::LAxis::Linear, 1.0, 6.4e-7, 3.5e-6),
    (Precision::F32, fits::LAxis::Log, 0.5, 6.4e-7, 3.5e-6),
];

/// At u8 the GPU's mean difference from the plain CPU lookup over its difference from the
/// emulation: measured 310 (composed), 320 (log), 381 (linear); asserted at least this
/// (measured ÷ 3).
const HW_PREINT3D_U8_GAIN: f64 = 100.0;

/// `partial` with the sampler's hardware bilinear filtering of its Ψ table
/// (`Filter::Hardware`, `partial_fetch_hardware.wgsl`) against the CPU's `partial` with the
/// emulation of lavapipe's filtering (`Partial::with_hardware_filter_u8`; above u8 the
/// sampler filters in f32 and the emulation is the plain lookup), per precision. The GPU's
/// difference from the plain CPU lookup is printed beside it: at u8 the emulation must
/// remove most of it ([`HW_PARTIAL_U8_GAIN`]). Bounds asserted on lavapipe only (another
/// adapter filters by its own rule). Measured on lavapipe: see [`HW_PARTIAL_EMULATED`].
#[test]
fn gpu_hardware_filtered_partial_against_the_cpu_emulation() {
    let Some(mut gpu) = gpu_or_skip("gpu_hardware_filtered_partial_against_the_cpu_emulation")
    else {
        return;
    };
    let scene = scene();
    let (mesh, tf) = (&scene.0, &scene.1);
    gpu.set_filter(renderers::gpu::Filter::Hardware);
    let lavapipe = gpu.adapter().contains("llvmpipe");
    let mut fails = Vec::new();
    let mut u8_gain = None;
    for &(p, mean_max, p99_max) in HW_PARTIAL_EMULATED {
        let Method::Partial(m) = Method::build("partial", tf, &spec(mesh, p)).unwrap() else {
            unreachable!("partial")
        };
        let plain = Method::Partial(m.clone());
        let emulated = Method::Partial(m.with_hardware_filter_u8(true));
        let (mean, pmean) = emulation_case(
            &mut gpu,
            &scene,
            &format!("partial-{p}"),
            &plain,
            &emulated,
            (mean_max, p99_max),
            lavapipe,
            &mut fails,
        );
        if p == Precision::U8 {
            u8_gain = Some((mean, pmean));
        }
    }
    if let Some((mean, pmean)) = u8_gain
        && lavapipe
        && mean * HW_PARTIAL_U8_GAIN > pmean
    {
        fails.push(format!(
            "u8: emulated mean {mean:e} not {HW_PARTIAL_U8_GAIN}× below the plain lookup's {pmean:e}"
        ));
    }
    assert!(fails.is_empty(), "{fails:#?}");
}

/// Cases of [`gpu_hardware_filtered_partial_against_the_cpu_emulation`]: precision and the
/// bounds on mean and p99 of |GPU − CPU emulation|. Measured on lavapipe (mean, p99; the
/// plain lookup's beside): u8 2.35e-7, 1.19e-6 (1.29e-5, 1.29e-4; max 7.8e-5 against
/// 4.3e-4: the rare fragments whose weight rounds the other way, the sampler's texel
/// coordinate being the f32 shader's and the emulation's the f64 method's); u16, f16 and
/// f32 2.14e-7, 1.13e-6 … 1.15e-6 (the same as the plain lookup's: the sampler filters them
/// in f32, and what is left is the f32 `partial`'s arithmetic). Bounds: measured × 3.
const HW_PARTIAL_EMULATED: &[(Precision, f64, f64)] = &[
    (Precision::U8, 7.1e-7, 3.6e-6),
    (Precision::U16, 6.4e-7, 3.4e-6),
    (Precision::F16, 6.4e-7, 3.5e-6),
    (Precision::F32, 6.4e-7, 3.5e-6),
];

/// At u8 the GPU's mean difference from the plain CPU lookup over its difference from the
/// emulation: measured 55; asserted at least this (measured ÷ 3).
const HW_PARTIAL_U8_GAIN: f64 = 18.0;

/// Largest difference of a float (or 16-bit unorm) texture's hardware-filtered sample from
/// the f32 lerp with the exact fraction, on lavapipe: measured 4.2e-8 (under one f32 ulp
/// at 0.5 … 1, 6e-8); bound two ulps.
const FLOAT_FILTER_MAX: f64 = 1.2e-7;

/// What lavapipe's sampler does (`renderers::gpu::filter_probe`), the rule the CPU
/// emulation of its u8 filtering follows (`PolyMethod::with_hardware_filter_u8`,
/// `Preint3dMethod::with_hardware_filter_u8`): every Rgba8Unorm sample, 1D, 2D and 3D,
/// equals `lerp8` with `weight8`'s weights (x lerps first, then y, then z, each rounded to
/// 8 bits — a single rounding at the end matches only 82 % in 2D, and the y lerps carried
/// unrounded into z 83 % in 3D, so each intermediate rounding is seen), and float
/// and 16-bit unorm textures are filtered in f32. On another adapter it prints what it
/// found and asserts nothing (its rule is its own).
#[test]
fn lavapipe_filters_unorm8_in_8_bit_fixed_point() {
    let dev = match renderers::gpu::device::Gpu::open() {
        Ok(d) => d,
        Err(e @ GpuError::NoAdapter(_)) => {
            eprintln!("SKIPPED lavapipe_filters_unorm8_in_8_bit_fixed_point: {e}");
            return;
        }
        Err(e) => panic!("a GPU adapter exists but cannot be opened: {e}"),
    };
    let r = renderers::gpu::filter_probe::probe(&dev).unwrap();
    eprintln!("{}: {r:?}", dev.describe());
    if !(dev.is_emulated() && dev.info.name.contains("llvmpipe")) {
        eprintln!("not lavapipe: the rule is not asserted");
        return;
    }
    assert_eq!(r.unorm8_1d.0, r.unorm8_1d.1, "{r:?}");
    assert_eq!(r.unorm8_2d.0, r.unorm8_2d.1, "{r:?}");
    assert!(r.unorm8_2d_one_rounding < r.unorm8_2d.1, "{r:?}");
    assert_eq!(r.unorm8_3d.0, r.unorm8_3d.1, "{r:?}");
    assert!(r.unorm8_3d_z_once < r.unorm8_3d.1, "{r:?}");
    assert!(r.unorm8_3d_nearest_z < r.unorm8_3d.1, "{r:?}");
    assert!(r.float_max_err <= FLOAT_FILTER_MAX, "{r:?}");
    if let Some(e) = r.unorm16_max_err {
        assert!(e <= FLOAT_FILTER_MAX, "{r:?}");
    }
}

#[test]
fn no_adapter_error_names_what_to_install() {
    // Runs everywhere (no device needed): the message a machine without Vulkan gets.
    let e = GpuError::NoAdapter("No suitable graphics adapter found".into()).to_string();
    assert!(
        e.contains("mesa-vulkan-drivers") && e.contains("libvulkan1"),
        "{e}"
    );
}

/// `smooth`'s knots moved onto the middle 40 % of `[lo, hi]`: data whose scalars span
/// `[lo, hi]` reach beyond the TF's domain on both sides.
fn tf_on_subrange(lo: f64, hi: f64) -> TransferFunction {
    let base = fits::tf::builtin("smooth").unwrap();
    let (blo, bhi) = base.domain();
    let map = |s: f64| lo + (hi - lo) * (0.3 + 0.4 * (s - blo) / (bhi - blo));
    TransferFunction::new(
        "smooth-on-a-subrange",
        base.color_points()
            .iter()
            .map(|&(s, c)| (map(s), c))
            .collect(),
        base.extinction_points()
            .iter()
            .map(|&(s, r)| (map(s), r))
            .collect(),
        &fits::tf::TfSource::Code,
    )
    .unwrap()
}

/// GPU−CPU difference of the table methods on a scene whose scalars reach beyond the TF's
/// knots on both sides (the prototype, `smooth` moved onto the middle 40 % of its scalar
/// range), where both renderers cut each segment at the domain's ends
/// (`fits::tables::outside`, `shaders/outside.wgsl`). The GPU computes the parts' lengths
/// in f32 (the CPU in f64), on top of the attribute differences of [`PARITY_MEAN`].
/// Measured on lavapipe (llvmpipe, Mesa 22.3.6) over poly0/poly2/poly4/preint3d (linear
/// and log axis) at f32, poly2/preint3d at u8, stein and analytic (which need no cut):
/// mean 1.40e-7 … 1.58e-7, p99 8.3e-7 … 1.04e-6 (2578 of 3211 vertices outside the knots);
/// bounds with a 2.5× margin. With the shaders' cut removed (clamped lookups) the table
/// methods differed by mean 2.9e-4 … 2.2e-3, p99 4.7e-3 … 1.2e-2, so this test fails
/// without it.
const OUTSIDE_MEAN: f64 = 4e-7;
/// See [`OUTSIDE_MEAN`]; measured p99 up to 1.04e-6, bound with a 2.4× margin.
const OUTSIDE_P99: f64 = 2.5e-6;

#[test]
fn gpu_matches_cpu_outside_the_tf_domain() {
    let Some(mut gpu) = gpu_or_skip("gpu_matches_cpu_outside_the_tf_domain") else {
        return;
    };
    let (mesh, _, cam, order) = scene();
    let (lo, hi) = mesh.scalar_range();
    let tf = tf_on_subrange(lo, hi);
    let (tlo, thi) = tf.domain();
    let outside = mesh
        .scalar()
        .iter()
        .filter(|&&s| s < tlo || s > thi)
        .count();
    eprintln!(
        "scalars [{lo}, {hi}], TF knots [{tlo}, {thi}]: {outside} of {} vertices outside",
        mesh.scalar().len()
    );
    assert!(outside > mesh.scalar().len() / 4, "{outside}");
    let opts = PtOptions::default();
    let base = spec(&mesh, Precision::F32);
    let log = TableSpec {
        l_axis: fits::LAxis::Log,
        ..base.clone()
    };
    let u8s = spec(&mesh, Precision::U8);
    let cases: &[(&str, &str, &TableSpec)] = &[
        ("poly0-outside", "poly0", &base),
        ("poly2-outside", "poly2", &base),
        ("poly4-outside", "poly4", &base),
        ("preint3d-outside", "preint3d", &base),
        ("preint3d-log-outside", "preint3d", &log),
        ("poly2-u8-outside", "poly2", &u8s),
        ("preint3d-u8-outside", "preint3d", &u8s),
        ("stein-outside", "stein", &base),
        ("analytic-outside", "analytic", &base),
        ("partial-outside", "partial", &base),
    ];
    let mut fails = Vec::new();
    for &(label, name, sp) in cases {
        let c = run_case(&mut gpu, label, &mesh, &tf, &cam, &order, name, sp, &opts);
        check(&c, OUTSIDE_MEAN, OUTSIDE_P99, &mut fails);
    }
    assert!(fails.is_empty(), "{fails:#?}");
}

/// Largest and RMS absolute difference of two tables' texels.
fn texel_diff(a: &[[f32; 4]], b: &[[f32; 4]]) -> (f64, f64) {
    let (mut max, mut sum) = (0.0f64, 0.0f64);
    for (x, y) in a.iter().zip(b) {
        for c in 0..4 {
            let d = (x[c] as f64 - y[c] as f64).abs();
            max = max.max(d);
            sum += d * d;
        }
    }
    (max, (sum / (4 * a.len()) as f64).sqrt())
}

/// GPU build (`--build gpu`) against the CPU `doubling` build of the same `preint3d`
/// table (smooth, 64² × 16 slices, `l_max` 1, linear and log thickness axis) at each
/// precision: `(precision, largest, RMS)` texel difference. Both run the same recurrence;
/// they differ in the first slice (f32 `analytic` on the GPU, f64 quadrature on the CPU),
/// in f32 arithmetic, and in the rounding of every intermediate result to the render
/// target's format (the CPU composes in f64 and quantises once; u12 is composed at 16
/// bits). Measured on lavapipe (largest of the two axes, max / RMS): f32 2.4e-7 / 3.1e-8,
/// f16 1.95e-3 / 5.3e-4, u16 9.8e-4 / 4.5e-5, u12 1.13e-3 / 7.4e-5, u8 2.05e-1 / 2.06e-2
/// (the log axis, whose thin-fraction passes and longer chains of 8-bit roundings cost
/// most: the slides' "accuracy of 8 bits too low"); bounds: 2× each, f32 rounded up to
/// 5e-7.
const GPU_BUILD_MAX: &[(Precision, f64, f64)] = &[
    (Precision::F32, 5e-7, 6.2e-8),
    (Precision::F16, 3.9e-3, 1.1e-3),
    (Precision::U16, 2e-3, 9e-5),
    (Precision::U12, 2.3e-3, 1.5e-4),
    (Precision::U8, 4.1e-1, 4.1e-2),
];

#[test]
fn gpu_build_against_the_cpu_doubling_build() {
    let Some(mut gpu) = gpu_or_skip("gpu_build_against_the_cpu_doubling_build") else {
        return;
    };
    let tf = fits::tf::builtin("smooth").unwrap();
    let mut fails = Vec::new();
    for &(precision, bound, rms_bound) in GPU_BUILD_MAX {
        for axis in [fits::LAxis::Linear, fits::LAxis::Log] {
            let sp = TableSpec {
                n_scalar: 64,
                n_thickness: 16,
                precision,
                l_axis: axis,
                build: fits::Build::Gpu,
                ..TableSpec::default()
            };
            let g = gpu.build_method("preint3d", &tf, &sp).unwrap();
            let c = Method::build(
                "preint3d",
                &tf,
                &TableSpec {
                    build: fits::Build::Doubling,
                    ..sp.clone()
                },
            )
            .unwrap();
            let (Method::Preint3d(g), Method::Preint3d(c)) = (&g, &c) else {
                unreachable!("preint3d builds a Preint3dMethod")
            };
            let (max, rms) = texel_diff(g.texels(), c.texels());
            let stats = gpu.last_build().unwrap();
            eprintln!(
                "preint3d {precision} {axis}: GPU build vs CPU doubling max {max:.3e} rms {rms:.3e} ({} passes, {:?})",
                stats.passes, stats.format
            );
            if !(max <= bound && rms <= rms_bound) {
                fails.push(format!(
                    "{precision} {axis}: max {max:e} (bound {bound:e}), rms {rms:e} (bound {rms_bound:e})"
                ));
            }
        }
    }
    // poly2 fitted to GPU-built slices, against the same fit to CPU doubling slices.
    let sp = TableSpec {
        n_scalar: 64,
        build: fits::Build::Gpu,
        ..TableSpec::default()
    };
    let g = gpu.build_method("poly2", &tf, &sp).unwrap();
    let c = Method::build(
        "poly2",
        &tf,
        &TableSpec {
            build: fits::Build::Doubling,
            ..sp.clone()
        },
    )
    .unwrap();
    let mut worst = 0.0f64;
    for k in 0..400 {
        let u = (k as f32 * 0.618_034).fract();
        let w = (k as f32 * 0.414_213_56).fract();
        let l = (k as f32 * 0.732_050_8).fract();
        use fits::SegmentMethod;
        let (a, b) = (g.integrate_f32(u, w, l), c.integrate_f32(u, w, l));
        for ch in 0..4 {
            worst = worst.max((a[ch] - b[ch]).abs() as f64);
        }
    }
    eprintln!("poly2 f32 on GPU-built slices vs CPU doubling slices: max {worst:.3e}");
    if worst.is_nan() || worst > GPU_BUILD_MAX[0].1 {
        fails.push(format!("poly2: max {worst:e}"));
    }
    // Without a GPU, fits refuses the build, naming what to do.
    let e = Method::build("preint3d", &tf, &sp).unwrap_err().to_string();
    assert!(
        e.contains("needs the GPU") && e.contains("--device gpu"),
        "{e}"
    );
    assert!(fails.is_empty(), "{fails:#?}");
}

/// `smooth` with its colours rotated (r, g, b → b, r, g) and its extinction unchanged: a
/// TF change that culls the same cells.
fn recoloured_smooth() -> TransferFunction {
    let base = fits::tf::builtin("smooth").unwrap();
    TransferFunction::new(
        "smooth-recoloured",
        base.color_points()
            .iter()
            .map(|&(s, c)| (s, [c[2], c[0], c[1]]))
            .collect(),
        base.extinction_points().to_vec(),
        &fits::tf::TfSource::Code,
    )
    .unwrap()
}

#[test]
fn gpu_tf_change_uploads_only_what_changed() {
    use renderers::gpu::fans::{PROJECT_ORDER, PROJECT_POINTS, PROJECT_TETS};
    use renderers::gpu::{CPU_FANS, FRAME_PARAMS};
    let Some(mut gpu) = gpu_or_skip("gpu_tf_change_uploads_only_what_changed") else {
        return;
    };
    let (mesh, tf, cam, order) = scene();
    let tf2 = recoloured_smooth();
    let opts = PtOptions::default();
    let sp = spec(&mesh, Precision::F32);
    // Uploads that no TF change may repeat: the mesh, the order, the camera's uniforms and
    // the TF-independent tables (`1 − exp`, Ψ).
    let tf_independent = [
        PROJECT_POINTS,
        PROJECT_TETS,
        PROJECT_ORDER,
        FRAME_PARAMS,
        "poly 1 - exp table",
        "partial Ψ table",
        CPU_FANS,
    ];
    for (name, table) in [
        (
            "poly2",
            "poly coefficient tables (2D array, one layer per unit)",
        ),
        ("preint3d", "preint3d 3D table"),
        ("partial", renderers::gpu::tables::TF_CELLS),
    ] {
        for fans in [FanPath::Compute, FanPath::Cpu] {
            gpu.set_fan_path(fans);
            let a = Method::build(name, &tf, &sp).unwrap();
            let b = Method::build(name, &tf2, &sp).unwrap();
            let mut render = |tf: &TransferFunction, m: &Method| {
                let (img, st) = gpu
                    .render(&mesh, tf, &cam, &order, &Shading::Segment(m), &opts)
                    .unwrap();
                (img, st.uploads)
            };
            let (img_a, first) = render(&tf, &a);
            assert!(first.bytes > 0, "{name}: {first:?}");
            let (_, again) = render(&tf, &a);
            let (img_b, changed) = render(&tf2, &b);
            eprintln!(
                "{name} ({fans:?} fans): first render uploads {} bytes, the same render again {} bytes, after the TF change {} bytes: {:?}",
                first.bytes, again.bytes, changed.bytes, changed.items
            );
            assert_eq!(again.bytes, 0, "{name}: {again:?}");
            assert!(changed.uploaded(table), "{name}: {changed:?}");
            for what in tf_independent {
                assert!(
                    !changed.uploaded(what),
                    "{name}: {what} re-uploaded: {changed:?}"
                );
            }
            assert_eq!(
                changed.bytes,
                changed.items.iter().map(|i| i.1).sum::<u64>(),
                "{changed:?}"
            );
            // Only TF-dependent resources: the method's table and uniforms, the TF's knots
            // and cells (the method's and the compute pass's culling input).
            let tf_dependent = [
                table,
                renderers::gpu::tables::METHOD_PARAMS,
                renderers::gpu::tables::TF_KNOTS,
                renderers::gpu::tables::TF_CELLS,
                renderers::gpu::fans::PROJECT_PARAMS,
                renderers::gpu::fans::PROJECT_TF_KNOTS,
                renderers::gpu::fans::PROJECT_TF_CELLS,
            ];
            for (what, _) in &changed.items {
                assert!(tf_dependent.contains(what), "{name}: {what}: {changed:?}");
            }
            // And the new TF was used.
            assert!(renderers::image::pixels_differing(&img_a, &img_b, 1e-3) > 0);
        }
    }
}

/// Cameras whose eye plane cuts the mesh (`prototype:3000`, as the CPU's near-plane test in
/// `tests/pt.rs`): the eye inside it (perspective) and the eye plane through its centre
/// (orthographic).
fn near_plane_cameras(mesh: &Mesh) -> Vec<(&'static str, Camera)> {
    let b = mesh.bounds();
    let (lo, hi) = (glam::DVec3::from(b.min), glam::DVec3::from(b.max));
    let centre = 0.5 * (lo + hi);
    vec![
        (
            "perspective, eye inside",
            Camera::look_at(
                centre + glam::DVec3::new(0.013, -0.007, 0.011) * (hi - lo),
                centre + glam::DVec3::new(1.0, 0.3, 0.2) * (hi - lo),
                glam::DVec3::Z,
                Projection::Perspective { fov_deg: 70.0 },
                96,
                72,
            )
            .unwrap(),
        ),
        (
            "orthographic, eye plane through the centre",
            Camera::look_at(
                centre,
                centre + glam::DVec3::new(1.0, 0.4, 0.3),
                glam::DVec3::Z,
                Projection::Orthographic {
                    height: 1.2 * (hi - lo).length(),
                },
                96,
                72,
            )
            .unwrap(),
        ),
    ]
}

/// GPU against CPU with the eye plane cutting the mesh (`analytic`, perspective-correct
/// interpolation, both fan paths; `vertex-linear` on the CPU path, its only one): the cells
/// cut by the near plane (12 in perspective, 439 orthographic) are intersected per pixel in
/// f32 relative to the eye on the GPU, in f64 on the CPU. Measured on lavapipe (96×72),
/// worst of the six cases: mean 2.7e-7, p99 1.7e-6 (orthographic `vertex-linear`; the
/// perspective cases 5e-8, 2.4e-7 = two f32 ulps near 1); bounds 3×. With the near-plane
/// cells left undrawn (the GPU renderer before): mean 3.7e-2 … 6.5e-2.
const NEAR_GPU_CPU_MEAN: f64 = 8e-7;
/// See [`NEAR_GPU_CPU_MEAN`].
const NEAR_GPU_CPU_P99: f64 = 5e-6;
/// The GPU's f32 `analytic` with the eye plane cutting the mesh against the ray-cast
/// reference (whose rays start at the eye plane). Measured on lavapipe: mean 2.2e-7, p99
/// 1.3e-6 (orthographic), 4.6e-8, 1.8e-7 (perspective); the CPU's own bounds for this
/// scene are `tests/pt.rs`'s `NEAR_PLANE_*` (3e-7, 1.2e-6) for f64 `analytic`; these are
/// the GPU's measured figures × 3.
const NEAR_GPU_REFERENCE_MEAN: f64 = 7e-7;
/// See [`NEAR_GPU_REFERENCE_MEAN`].
const NEAR_GPU_REFERENCE_P99: f64 = 4e-6;

/// Fragments the renderers may disagree on with near-plane cells: besides the fill rule
/// ([`FILL_RULE_OUTLIERS`]), a pixel's ray that grazes a cut cell's face or edge can miss
/// it in f32 and hit it in f64 (or the reverse). Measured: 2 of 111,718 (perspective, both
/// fan paths), 0 of 16,723 (orthographic); bound 5×.
const NEAR_FRAGMENT_OUTLIERS: u64 = 10;

#[test]
fn gpu_clips_at_the_near_plane_as_the_cpu_and_the_reference() {
    let Some(mut gpu) = gpu_or_skip("gpu_clips_at_the_near_plane_as_the_cpu_and_the_reference")
    else {
        return;
    };
    let src = MeshSource::parse("prototype:3000", None, None).unwrap();
    let mesh = load(&src, None, renderers::generate::DEFAULT_SEED).unwrap();
    let tf = fits::tf::builtin("smooth").unwrap();
    let m = Method::build("analytic", &tf, &TableSpec::default()).unwrap();
    let opts = PtOptions {
        interp: Interp::Perspective,
        ..PtOptions::default()
    };
    let mut fails = Vec::new();
    for (name, cam) in near_plane_cameras(&mesh) {
        let reference = renderers::raycast::render(&mesh, &cam, &m).image;
        let order = mpvo_order(&mesh, &cam);
        for (shading, fans) in [
            (Shading::Segment(&m), FanPath::Compute),
            (Shading::Segment(&m), FanPath::Cpu),
            (Shading::VertexLinear(&m), FanPath::Cpu),
        ] {
            gpu.set_fan_path(fans);
            let (cpu, cs) = render(&mesh, &tf, &cam, &order, &shading, &opts);
            let (img, gs) = gpu
                .render(&mesh, &tf, &cam, &order, &shading, &opts)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            let vl = matches!(shading, Shading::VertexLinear(_));
            let label = format!(
                "{name}, {}, {fans:?} fans",
                if vl { "vertex-linear" } else { "analytic" }
            );
            let (mean, p99, max, cov) = diff(&img, &cpu);
            let r = compare(&img, &reference, ("gpu", "reference"), None).unwrap();
            let g = &gs.pt;
            eprintln!(
                "{label}: GPU vs CPU mean {mean:.3e} p99 {p99:.3e} max {max:.3e}, coverage mismatch {cov}; GPU vs reference mean {:.3e} p99 {:.3e}; near-plane cells {} / {}, off-screen or behind {} / {}, fragments {} / {}",
                r.mean_abs,
                r.p99_abs,
                g.near_clipped,
                cs.near_clipped,
                g.culled_offscreen,
                cs.culled_offscreen,
                g.fragments,
                cs.fragments
            );
            assert_eq!(gs.fans, fans, "{label}");
            if cs.near_clipped == 0 {
                fails.push(format!("{label}: the eye plane cuts no cell"));
            }
            if (
                g.near_clipped,
                g.culled_offscreen,
                g.class1,
                g.class2,
                g.culled_invisible,
            ) != (
                cs.near_clipped,
                cs.culled_offscreen,
                cs.class1,
                cs.class2,
                cs.culled_invisible,
            ) {
                fails.push(format!("{label}: counts\n gpu {g:?}\n cpu {cs:?}"));
            }
            if mean > NEAR_GPU_CPU_MEAN
                || p99 > NEAR_GPU_CPU_P99
                || cov as u64 > FILL_RULE_OUTLIERS
                || g.fragments.abs_diff(cs.fragments) > NEAR_FRAGMENT_OUTLIERS
            {
                fails.push(format!(
                    "{label}: GPU vs CPU mean {mean:e} p99 {p99:e} coverage {cov}, fragments {} / {}",
                    g.fragments, cs.fragments
                ));
            }
            if !vl && (r.mean_abs > NEAR_GPU_REFERENCE_MEAN || r.p99_abs > NEAR_GPU_REFERENCE_P99) {
                fails.push(format!(
                    "{label}: GPU vs reference mean {:e} p99 {:e}",
                    r.mean_abs, r.p99_abs
                ));
            }
        }
    }
    gpu.set_fan_path(FanPath::Compute);
    assert!(fails.is_empty(), "{fails:#?}");
}

/// The awkward single cells of `tests/geometry.rs` (slivers 1e-7 thin, needles, vertices
/// 1e-9 apart, faces along the view) on the GPU (compute fans) against the CPU, from
/// outside, with the eye inside the cell (the near-plane quad and its f32 intersection) and
/// with the cell behind the eye: no non-finite pixel, the same cells drawn and culled (but
/// where two vertices are 1e-9 apart: 3e-8 of f32 resolution at their distance from the eye
/// makes that cell of zero volume, culled on the GPU where the CPU's f64 draws it with
/// zero-length segments; and the split between classes 1 and 2, which rounding decides for
/// such a projection, is not compared). Measured on lavapipe over 208 renders, the largest
/// per-pixel difference: 1.2e-5 (the eye inside a near-coincident cell, drawn by the CPU
/// alone) and at most 8.1e-6 elsewhere, but for [`GPU_SLIVER_EYE_INSIDE_MAX`]. Bound 3×.
const GPU_CELL_MAX_DIFF: f64 = 4e-5;
/// See [`GPU_CELL_MAX_DIFF`]: the eye inside a 1e-7-thin sliver, 9.2e-4 (its edge matrix's
/// determinant is 1e-7 of its scale, so f32 barycentrics keep few digits there); bound 3×.
const GPU_SLIVER_EYE_INSIDE_MAX: f64 = 3e-3;

#[test]
fn gpu_draws_awkward_cells_as_the_cpu() {
    use rand::SeedableRng;
    let Some(mut gpu) = gpu_or_skip("gpu_draws_awkward_cells_as_the_cpu") else {
        return;
    };
    let tf = fits::tf::builtin("smooth").unwrap();
    let m = Method::build("analytic", &tf, &TableSpec::default()).unwrap();
    let mut r = rand_pcg::Pcg64::seed_from_u64(9);
    let opts = PtOptions {
        interp: Interp::Perspective,
        ..PtOptions::default()
    };
    let (mut worst, mut worst_at, mut cases, mut near) = (0.0f64, String::new(), 0, 0);
    let mut fails = Vec::new();
    let mut by_case = std::collections::BTreeMap::<String, f64>::new();
    for (kind, p) in crate::geometry::shapes(&mut r) {
        use rand::Rng;
        let s = [r.random(), r.random(), r.random(), r.random()];
        let Some(mesh) = crate::geometry::one_cell(p, s).filter(|m| !m.tets().is_empty()) else {
            continue;
        };
        let c = (p[0] + p[1] + p[2] + p[3]) / 4.0;
        let persp = Projection::Perspective { fov_deg: 60.0 };
        let mut cams = vec![("orthographic", crate::geometry::ortho())];
        for (what, eye, look, up) in [
            (
                "perspective",
                c + glam::DVec3::new(0.3, -2.0, 1.5),
                c,
                glam::DVec3::Z,
            ),
            (
                "eye inside",
                c,
                c + glam::DVec3::new(0.2, 1.0, 0.1),
                glam::DVec3::Z,
            ),
            (
                "cell behind the eye",
                c + glam::DVec3::new(0.0, 0.0, 2.0),
                c + glam::DVec3::new(0.0, 0.0, 4.0),
                glam::DVec3::Y,
            ),
        ] {
            cams.push((what, Camera::look_at(eye, look, up, persp, 32, 32).unwrap()));
        }
        for (what, cam) in cams {
            let order = mpvo_order(&mesh, &cam);
            let sh = Shading::Segment(&m);
            let (cpu, cs) = render(&mesh, &tf, &cam, &order, &sh, &opts);
            let (img, gs) = gpu.render(&mesh, &tf, &cam, &order, &sh, &opts).unwrap();
            let g = &gs.pt;
            let label = format!("{kind}, {what}");
            cases += 1;
            near += g.near_clipped;
            if !img.data.iter().flatten().all(|v| v.is_finite()) {
                fails.push(format!("{label}: a non-finite pixel"));
            }
            let counts = |st: &renderers::pt::PtStats| {
                (
                    st.near_clipped,
                    st.culled_offscreen,
                    st.class1 + st.class2 + st.degenerate,
                )
            };
            if kind != "near-coincident" && counts(g) != counts(&cs) {
                fails.push(format!("{label}: counts\n gpu {g:?}\n cpu {cs:?}"));
            }
            let max = img
                .data
                .iter()
                .zip(&cpu.data)
                .flat_map(|(a, b)| (0..4).map(move |k| (a[k] - b[k]).abs() as f64))
                .fold(0.0, f64::max);
            let e = by_case.entry(format!("{kind}, {what}")).or_default();
            *e = e.max(max);
            if max > worst {
                (worst, worst_at) = (max, label.clone());
            }
        }
    }
    eprintln!(
        "awkward cells on the GPU: {cases} renders ({near} near-plane cells drawn), worst GPU vs CPU {worst:.3e} ({worst_at})"
    );
    let per: Vec<String> = by_case
        .iter()
        .map(|(k, v)| format!("{k} {v:.1e}"))
        .collect();
    eprintln!("worst per kind and camera: {}", per.join("; "));
    assert!(near > 0, "the eye-inside cameras cut cells");
    for (case, &max) in &by_case {
        let bound = if case == "sliver, eye inside" {
            GPU_SLIVER_EYE_INSIDE_MAX
        } else {
            GPU_CELL_MAX_DIFF
        };
        if max > bound {
            fails.push(format!("{case}: GPU vs CPU {max:e} > {bound:e}"));
        }
    }
    assert!(fails.is_empty(), "{fails:#?}");
}

/// An extreme zoom, where the vertices project millions of pixels off the image (beyond
/// the raster's `MAX_COORD`): both renderers draw those tetrahedra per pixel as
/// near-plane cells (`PtStats::far_cells`), where they dropped their triangles (GPU
/// against the reference: RMSE 6.9e-2 at the CLI's `--ortho-height 1e-5` on
/// `prototype:400`). Both fan paths, against the ray caster and the CPU's counts.
#[test]
fn gpu_draws_far_cells_per_pixel_as_the_cpu() {
    let Some(mut gpu) = gpu_or_skip("gpu_draws_far_cells_per_pixel_as_the_cpu") else {
        return;
    };
    // Measured GPU against the reference, `analytic` on `smooth`, both fan paths: 9.5e-8
    // (orthographic), 7.9e-5 (perspective, 1e-4°) RMSE; ten times that.
    const FAR_GPU_REFERENCE_RMSE: [f64; 2] = [9.5e-7, 7.9e-4];
    let src = MeshSource::parse("prototype:400", None, None).unwrap();
    let mesh = load(&src, None, renderers::generate::DEFAULT_SEED).unwrap();
    let tf = fits::tf::builtin("smooth").unwrap();
    let m = Method::build("analytic", &tf, &TableSpec::default()).unwrap();
    let b = mesh.bounds();
    let (lo, hi) = (glam::DVec3::from(b.min), glam::DVec3::from(b.max));
    let centre = 0.5 * (lo + hi);
    let eye = centre + glam::DVec3::new(2.0, 1.0, 1.5) * (hi - lo);
    let mut fails = Vec::new();
    for (k, projection) in [
        Projection::Orthographic {
            height: 1e-6 * (hi - lo).length(),
        },
        Projection::Perspective { fov_deg: 1e-4 },
    ]
    .into_iter()
    .enumerate()
    {
        let cam = Camera::look_at(eye, centre, glam::DVec3::Z, projection, 40, 30).unwrap();
        let reference = renderers::raycast::render(&mesh, &cam, &m).image;
        let order = mpvo_order(&mesh, &cam);
        let opts = PtOptions::default();
        let (_, cs) = render(&mesh, &tf, &cam, &order, &Shading::Segment(&m), &opts);
        for fans in [FanPath::Compute, FanPath::Cpu] {
            gpu.set_fan_path(fans);
            let (img, gs) = gpu
                .render(&mesh, &tf, &cam, &order, &Shading::Segment(&m), &opts)
                .unwrap();
            let r = compare(&img, &reference, ("gpu", "reference"), None).unwrap();
            let label = format!("{projection:?}, {fans:?} fans");
            eprintln!(
                "{label}: GPU vs reference RMSE {:.3e}; far cells {} / {}",
                r.rmse, gs.pt.far_cells, cs.far_cells
            );
            if cs.far_cells == 0 || gs.pt.far_cells != cs.far_cells {
                fails.push(format!(
                    "{label}: far cells {} / {}",
                    gs.pt.far_cells, cs.far_cells
                ));
            }
            if r.rmse.is_nan() || r.rmse > FAR_GPU_REFERENCE_RMSE[k] {
                fails.push(format!("{label}: GPU vs reference {r:?}"));
            }
        }
    }
    assert!(fails.is_empty(), "{}", fails.join("\n"));
}
