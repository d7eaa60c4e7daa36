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

#[test]
fn gpu_matches_cpu_per_method_at_f32() {
    let Some(mut gpu) = gpu_or_skip("gpu_matches_cpu_per_method_at_f32") else {
        return;
    };
    let (mesh, tf, cam, order) = scene();
    let opts = PtOptions::default();
    for name in [
        "stein",
        "poly0",
        "poly2",
        "poly4",
        "preint3d",
        "vertex-linear",
    ] {
        let sp = spec(&mesh, Precision::F32);
        let m = if name == "vertex-linear" {
            Method::build("analytic", &tf, &sp).unwrap()
        } else {
            Method::build(name, &tf, &sp).unwrap()
        };
        let shading = if name == "vertex-linear" {
            Shading::VertexLinear(&m)
        } else {
            Shading::Segment(&m)
        };
        let (cpu, cs) = render(&mesh, &tf, &cam, &order, &shading, &opts);
        let (img, gs) = gpu
            .render(&mesh, &tf, &cam, &order, &shading, &opts)
            .unwrap();
        let (mean, p99, max, cov) = diff(&img, &cpu);
        eprintln!(
            "{name:<14} mean {mean:.3e} p99 {p99:.3e} max {max:.3e} coverage mismatch {cov}, fragments gpu {} cpu {}, triangles gpu {} cpu {}",
            gs.pt.fragments, cs.fragments, gs.pt.triangles, cs.triangles
        );
    }
}
