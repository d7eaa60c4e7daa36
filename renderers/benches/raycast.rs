//! Reference ray caster throughput: `cargo bench -p renderers --bench raycast`.
//!
//! Generated meshes only (no data needed): the blunt fin's grid size with the
//! Marschner–Lobb field, and the prototype; one group per mesh, one id per integrator and
//! image size, throughput in rays.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use fits::{Method, TableSpec};
use glam::DVec3;
use renderers::camera::Camera;
use renderers::generate::DEFAULT_SEED;
use renderers::raycast;
use renderers::source::{MeshSource, load};

fn bench(c: &mut Criterion) {
    for (spec, tf_name, sizes) in [
        ("prototype", "smooth", &[(320u32, 240u32)][..]),
        ("bluntfin-size", "smooth", &[(320, 240), (640, 480)][..]),
    ] {
        let mesh = load(&MeshSource::parse(spec, None, None).unwrap(), None, DEFAULT_SEED).unwrap();
        let tf = fits::tf::builtin(tf_name).unwrap();
        let b = mesh.bounds();
        let mut g = c.benchmark_group(format!("raycast/{spec}"));
        g.sample_size(10);
        for integ in ["analytic", "exact"] {
            let m = Method::build(integ, &tf, &TableSpec::default()).unwrap();
            for &(w, h) in sizes {
                let cam = Camera::framing(DVec3::from_array(b.min), DVec3::from_array(b.max), w, h)
                    .unwrap();
                g.throughput(Throughput::Elements(w as u64 * h as u64));
                g.bench_with_input(BenchmarkId::new(integ, format!("{w}x{h}")), &cam, |bch, cam| {
                    bch.iter(|| raycast::render(&mesh, cam, &m))
                });
            }
        }
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
