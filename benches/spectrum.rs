//! Criterion benchmarks of the spectrum engine: assembly plus solve, k = 20, Dirichlet, lumped mass,
//! single thread, on hemispheres of about 7k, 30k and 120k vertices. The peer comparison (scipy,
//! CHOLMOD, LaPy) is `benches/compare.py`; its table is in `benches/RESULTS.md`; the memoized
//! symbolic analysis on registered meshes is `crates/spectrum/examples/registered_batch.rs`.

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

criterion_group!(benches, spectrum_by_size, assembly_only);
criterion_main!(benches);
