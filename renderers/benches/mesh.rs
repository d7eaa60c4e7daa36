//! Load + validate + index: the blunt fin (PLOT3D, 187,395 tets, when `shared/data` is
//! present) and the `trumpet-size` preset (1,567,755 tets, generation included).
//!
//! `cargo bench -p renderers --bench mesh`

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use renderers::Mesh;
use renderers::generate::PresetSpec;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

fn data_dir() -> Option<PathBuf> {
    let d = std::env::var_os("PTBENCH_DATA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"));
    d.is_dir().then_some(d)
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("mesh");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    match data_dir() {
        Some(d) => {
            let (x, q) = (
                d.join("bluntfin/bluntfinxyz.bin"),
                d.join("bluntfin/bluntfinq.bin"),
            );
            g.throughput(Throughput::Elements(187_395));
            g.bench_function(BenchmarkId::new("load+index", "bluntfin"), |b| {
                b.iter(|| black_box(renderers::io::load_path(&x, Some(&q), None).unwrap()))
            });
        }
        None => eprintln!("SKIP bluntfin: no shared/data (set PTBENCH_DATA_DIR)"),
    }
    let spec = PresetSpec::parse("trumpet-size")
        .expect("preset")
        .expect("size");
    g.throughput(Throughput::Elements(spec.tet_count() as u64));
    g.bench_function(BenchmarkId::new("generate+index", "trumpet-size"), |b| {
        b.iter(|| black_box(Mesh::build(spec.generate(1), None).unwrap()))
    });
    let raw = spec.generate(1);
    g.bench_function(BenchmarkId::new("index", "trumpet-size"), |b| {
        b.iter(|| black_box(Mesh::build(raw.clone(), None).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
