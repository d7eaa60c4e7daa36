//! Reference ray caster throughput: `cargo bench -p renderers --bench raycast`.
//!
//! One group per mesh, one id per integrator and image size, throughput in rays. The
//! `constant` integrator returns a fixed colour: the cost of the walk alone (entry search,
//! cell-to-cell traversal, compositing), the "speed of light" beside the real integrators.
//! Generated meshes always; the blunt fin at the paper's 1280×960 when `../shared/data` is
//! present (or `PTBENCH_DATA_DIR` names the data folder), and under VTK's camera at the
//! image sweeps' 320×240 (issue 10's figure: `ptbench reference --mesh bluntfin… --tf
//! bluntfin --eye 20.29,16.55,32.34 --look 3.27,4.16,2.86 --up 0,1,0 --fov 30 --size
//! 320x240`), group `raycast/bluntfin-vtk`.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use fits::{Method, Rgba, SegmentMethod, TableSpec};
use glam::DVec3;
use renderers::Mesh;
use renderers::camera::{Camera, Projection};
use renderers::generate::DEFAULT_SEED;
use renderers::raycast;
use renderers::source::{MeshSource, load};
use std::path::PathBuf;

/// A segment "integral" that costs nothing: isolates the walk.
struct Constant;

impl SegmentMethod for Constant {
    #[inline]
    fn integrate(&self, _: f64, _: f64, l: f64) -> Rgba {
        let a = (l * 1e-3).min(1e-3);
        Rgba::new(0.5 * a, 0.5 * a, 0.5 * a, a)
    }
}

fn bench_mesh(c: &mut Criterion, name: &str, mesh: &Mesh, tf_name: &str, sizes: &[(u32, u32)]) {
    let b = mesh.bounds();
    bench_cameras(
        c,
        name,
        mesh,
        tf_name,
        sizes,
        &["constant", "analytic", "exact"],
        |w, h| Camera::framing(DVec3::from_array(b.min), DVec3::from_array(b.max), w, h).unwrap(),
    )
}

fn bench_cameras(
    c: &mut Criterion,
    name: &str,
    mesh: &Mesh,
    tf_name: &str,
    sizes: &[(u32, u32)],
    integrators: &[&str],
    camera: impl Fn(u32, u32) -> Camera,
) {
    let tf = fits::tf::builtin(tf_name).unwrap();
    let mut g = c.benchmark_group(format!("raycast/{name}"));
    g.sample_size(10);
    for &integ in integrators {
        let m = (integ != "constant")
            .then(|| Method::build(integ, &tf, &TableSpec::default()).unwrap());
        for &(w, h) in sizes {
            let cam = camera(w, h);
            g.throughput(Throughput::Elements(w as u64 * h as u64));
            g.bench_with_input(
                BenchmarkId::new(integ, format!("{w}x{h}")),
                &cam,
                |bch, cam| {
                    bch.iter(|| match &m {
                        Some(m) => raycast::render(mesh, cam, m),
                        None => raycast::render_with(mesh, cam, &Constant, &Default::default()),
                    })
                },
            );
        }
    }
    g.finish();
}

fn bench(c: &mut Criterion) {
    for (spec, sizes) in [
        ("prototype", &[(320u32, 240u32)][..]),
        ("bluntfin-size", &[(320, 240)][..]),
    ] {
        let mesh = load(
            &MeshSource::parse(spec, None, None).unwrap(),
            None,
            DEFAULT_SEED,
        )
        .unwrap();
        bench_mesh(c, spec, &mesh, "smooth", sizes);
    }
    let dir = std::env::var_os("PTBENCH_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"));
    let (xyz, q) = (
        dir.join("bluntfin/bluntfinxyz.bin"),
        dir.join("bluntfin/bluntfinq.bin"),
    );
    if xyz.exists() && q.exists() {
        let src = MeshSource::parse(xyz.to_str().unwrap(), Some(&q), None).unwrap();
        let mesh = load(&src, None, DEFAULT_SEED).unwrap();
        bench_mesh(c, "bluntfin", &mesh, "bluntfin", &[(1280, 960)]);
        // VTK's camera (bench/peer, the image sweeps' bluntfin scene).
        bench_cameras(
            c,
            "bluntfin-vtk",
            &mesh,
            "bluntfin",
            &[(320, 240)],
            &["constant", "analytic"],
            |w, h| {
                Camera::look_at(
                    DVec3::new(20.29, 16.55, 32.34),
                    DVec3::new(3.27, 4.16, 2.86),
                    DVec3::Y,
                    Projection::Perspective { fov_deg: 30.0 },
                    w,
                    h,
                )
                .unwrap()
            },
        );
    } else {
        eprintln!("SKIP: blunt fin data not found under {}", dir.display());
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
