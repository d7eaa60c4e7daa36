//! Table-build throughput (issue 10, goal 2): every `--build` of the 3D table at VTK's size
//! (128² × 256, `l_max = 2`) on a hard TF, cold (the slice cache bypassed, as a TF change
//! costs it), on all threads; and the 2D tables of a TF change (`ρ̄` at 256², a whole
//! `poly2` build at 256²).
//!
//! `cargo bench -p fits --bench builds`. `RAYON_NUM_THREADS=1` for one core.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use fits::tables::slices::{build_slices, recycle_shared};
use fits::tables::{PolyMethod, RhoBarTable, cold, slice_thickness};
use fits::{Build, LAxis, Precision, TableSpec, tf};

fn bench(c: &mut Criterion) {
    let (n, nl) = (128, 256);
    let ls: Vec<f64> = (0..nl)
        .map(|k| slice_thickness(LAxis::Linear, k, nl, 2.0))
        .collect();
    let mut g = c.benchmark_group("builds");
    g.sample_size(10);
    for name in ["spiky", "bluntfin", "steps"] {
        let tf = tf::builtin(name).expect("built-in");
        g.throughput(Throughput::Elements((n * n * nl) as u64));
        for build in [Build::Direct, Build::Incremental, Build::Doubling] {
            g.bench_function(BenchmarkId::new(format!("{build}-128x256"), name), |b| {
                b.iter(|| {
                    let ((s, _), _) = cold(|| build_slices(&tf, n, &ls, build, 0).expect("builds"));
                    // As `preint3d` does once it has its texels.
                    recycle_shared(s);
                })
            });
        }
        g.throughput(Throughput::Elements(256 * 256));
        g.bench_function(BenchmarkId::new("rhobar-256", name), |b| {
            b.iter(|| RhoBarTable::build(&tf, 256, Precision::F32).expect("builds"))
        });
        let spec = TableSpec {
            l_max: 2.0,
            ..TableSpec::default()
        };
        g.bench_function(BenchmarkId::new("poly2-256", name), |b| {
            b.iter(|| cold(|| PolyMethod::build(&tf, 2, &spec).expect("builds")).0)
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
