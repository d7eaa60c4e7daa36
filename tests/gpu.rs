//! The wgpu renderer against its CPU twin: per method on a small generated scene (mean and
//! p99 of the difference), the u8 framebuffer against the CPU's emulation, and errors.
//! Where no adapter exists each test prints one line saying it skipped and why (CI installs
//! lavapipe, so they run there).

use fits::{Fit, Method, Precision, TableSpec, TransferFunction};
use renderers::camera::{Camera, Projection};
use renderers::gpu::{GpuError, GpuRenderer};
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
    };
    eprintln!(
        "{:<22} GPU vs CPU: mean {:.3e} p99 {:.3e} max {:.3e}; coverage mismatch {}; fragments {} / {}; triangles {} / {}",
        c.label,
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
/// same f32 operations; they differ in the fragment attributes: the rasteriser
/// interpolates `(Sf, Sb, l)` in f32 from the snapped vertex positions, the CPU from f64
/// plane equations of the unsnapped ones. Measured on lavapipe (llvmpipe, Mesa 22.3.6):
/// 1.81e-7 … 2.19e-7 (every method at f32; poly2 and preint3d at f16/u16/u12/u8), so
/// 5e-7 is that with a 2.3× margin.
const PARITY_MEAN: f64 = 5e-7;
/// 99th percentile of the difference, see [`PARITY_MEAN`]. Measured 1.03e-6 … 1.07e-6;
/// bound with a 2.8× margin.
const PARITY_P99: f64 = 3e-6;
/// `vertex-linear` interpolates RGBA, whose gradients are steeper than those of
/// `(Sf, Sb, l)`'s lookups, so the same attribute difference weighs more. Measured mean
/// 4.4e-7, p99 2.1e-6; bounds with a 2.3× margin.
const VERTEX_LINEAR_MEAN: f64 = 1e-6;
/// See [`VERTEX_LINEAR_MEAN`].
const VERTEX_LINEAR_P99: f64 = 5e-6;
/// A perspective camera (the prototype from 20° field of view): the attribute difference
/// grows with the depth range across a triangle. Measured `poly2` screen-linear mean 2.2e-7,
/// p99 1.9e-6; perspective-correct (the fragment divides by the interpolated 1/z, in f32 on
/// the GPU, f64 on the CPU) mean 4.1e-7, p99 2.3e-6; bounds with a 2.4× margin.
const PERSPECTIVE_MEAN: f64 = 1e-6;
/// See [`PERSPECTIVE_MEAN`].
const PERSPECTIVE_P99: f64 = 6e-6;
/// The GPU's real Rgba8Unorm blending against the CPU's 8-bit emulation (source and every
/// blend result rounded to 8 bits). Measured on lavapipe: mean 2.4e-5 (`poly2`), 2.5e-5
/// (`stein`), p99 0, max one level (1/255); with the source left unrounded the emulation
/// was 170× worse (mean 4.2e-3, max 10 levels), which is how the rounding of the source was
/// found. Bound: 4× the measured mean.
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
    let cases: &[(&str, &str, &TableSpec)] = &[
        ("stein", "stein", &base),
        ("poly0", "poly0", &base),
        ("poly1", "poly1", &base),
        ("poly2", "poly2", &base),
        ("poly2-lsq", "poly2", &lsq),
        ("poly3", "poly3", &base),
        ("poly4", "poly4", &base),
        ("preint3d", "preint3d", &base),
        ("preint3d-log", "preint3d", &log),
        ("vertex-linear", "vertex-linear", &base),
    ];
    for &(label, name, sp) in cases {
        let c = run_case(&mut gpu, label, &mesh, &tf, &cam, &order, name, sp, &opts);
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
        for name in ["poly2", "preint3d"] {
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
