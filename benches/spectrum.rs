//! Criterion benchmarks of the spectrum engine: assembly plus solve, k = 20, Dirichlet, lumped mass,
//! single thread, on hemispheres of about 7k, 30k and 120k vertices, and a batch of registered
//! meshes with and without the memoized symbolic analysis. The peer comparison (scipy,
//! CHOLMOD, LaPy) is `benches/compare.py`; its table is in `benches/RESULTS.md`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use spectrum::{compute_spectrum, shapes, EigenOptions, Laplacian, Recipe};

/// The binary's allocator (crates/cli), so that timings here are the binary's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn spectrum_by_size(c: &mut Criterion) {
    let mut group = c.benchmark_group("spectrum k=20 dirichlet lumped");
    group.sample_size(10);
    for rings in [48, 100, 200] {
        let mesh = shapes::hemisphere(rings);
        let recipe = Recipe::default();
        group.bench_with_input(
            BenchmarkId::from_parameter(mesh.vertex_count()),
            &mesh,
            |b, mesh| {
                b.iter(|| compute_spectrum(mesh, &recipe, &EigenOptions::default(), false).unwrap())
            },
        );
    }
    group.finish();
}

fn assembly_only(c: &mut Criterion) {
    let mesh = shapes::hemisphere(200);
    let recipe = Recipe::default();
    c.bench_function("assemble S, M, Dirichlet at 120k vertices", |b| {
        b.iter(|| Laplacian::assemble(&mesh, recipe.mass, recipe.bc))
    });
}

/// A batch of registered shapes (one connectivity, ten geometries: a 7k hemisphere bent ten ways),
/// one thread: with the symbolic analysis memoized (`spectrum::symbolic`, the default) and with the
/// memo dropped before every mesh (each one ordered and analysed anew).
fn registered_batch(c: &mut Criterion) {
    let base = shapes::hemisphere(48);
    let batch: Vec<_> = (0..10)
        .map(|s| {
            let a = 0.05 * s as f64;
            base.map_positions(|p| {
                [
                    p[0] * (1.0 + a * p[2]),
                    p[1] + a * p[0] * p[0],
                    p[2] * (1.0 - 0.5 * a),
                ]
            })
        })
        .collect();
    let recipe = Recipe::default();
    let mut group = c.benchmark_group("10 registered 7k meshes, one thread");
    group.sample_size(10);
    for memo in [true, false] {
        group.bench_function(
            if memo {
                "analysis memoized"
            } else {
                "analysis each mesh"
            },
            |b| {
                b.iter(|| {
                    for mesh in &batch {
                        if !memo {
                            spectrum::symbolic::forget_on_this_thread();
                        }
                        compute_spectrum(mesh, &recipe, &EigenOptions::default(), false).unwrap();
                    }
                })
            },
        );
    }
    group.finish();
}

criterion_group!(benches, spectrum_by_size, assembly_only, registered_batch);
criterion_main!(benches);
