//! Projected-tetrahedra frame time (issue 4's speed targets), 1280×960, centroid sort,
//! f32 framebuffer: the blunt fin (from `../shared/data/bluntfin`, or the generated
//! `bluntfin-size` preset where the data are absent), per-fragment `poly2` and `stein`, and
//! the "speed of light" (the same projection and rasterisation with a constant integrand).
//!
//! `cargo bench -p renderers --bench pt`

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use renderers::camera::Camera;
use renderers::pt::{PtOptions, Shading, centroid_order, render};
use renderers::source::{MeshSource, load};

fn bench(c: &mut Criterion) {
    // criterion runs benches from the package folder: resolve `shared/` from the manifest,
    // or take `PTBENCH_DATA_DIR`.
    let data = std::env::var_os("PTBENCH_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"));
    let (xyz, q) = (
        data.join("bluntfin/bluntfinxyz.bin"),
        data.join("bluntfin/bluntfinq.bin"),
    );
    let q = q.as_path();
    let (mesh, tf) = if xyz.exists() && q.exists() {
        let src =
            MeshSource::parse(xyz.to_str().unwrap(), Some(q), None).expect("blunt fin source");
        (
            load(&src, None, 1).expect("blunt fin loads"),
            fits::tf::builtin("bluntfin").unwrap(),
        )
    } else {
        eprintln!(
            "{}/bluntfin absent: timing the generated bluntfin-size preset instead",
            data.display()
        );
        let src = MeshSource::parse("bluntfin-size", None, None).unwrap();
        (
            load(&src, None, 1).unwrap(),
            fits::tf::builtin("smooth").unwrap(),
        )
    };
    let b = mesh.bounds();
    let cam = Camera::framing(DVec3::from(b.min), DVec3::from(b.max), 1280, 960).unwrap();
    let spec = fits::TableSpec {
        l_max: mesh.max_thickness(),
        ..Default::default()
    };
    let poly2 = fits::Method::build("poly2", &tf, &spec).unwrap();
    let stein = fits::Method::build("stein", &tf, &spec).unwrap();
    let mut g = c.benchmark_group("pt-bluntfin-1280x960");
    g.sample_size(10);
    g.bench_function("centroid-sort", |bch| {
        bch.iter(|| centroid_order(&mesh, &cam))
    });
    let order = centroid_order(&mesh, &cam);
    let opts = PtOptions::default();
    for (name, sh) in [
        (
            "speed-of-light",
            Shading::Constant([0.01, 0.01, 0.01, 0.02]),
        ),
        ("stein", Shading::Segment(&stein)),
        ("poly2", Shading::Segment(&poly2)),
    ] {
        g.bench_function(name, |bch| {
            bch.iter(|| render(&mesh, &tf, &cam, &order, &sh, &opts))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
