//! Criterion benchmarks of `specunion reconstruct`'s library stages on one core: the network's
//! body (code and decoding), one eigensolve with vectors of a 13,348-vertex body, the eigenvalue
//! gradients and a whole refinement, on the bundled example body's spectrum
//! (`examples/reconstruct/truth_rest.ply`). Run with `RAYON_NUM_THREADS=1 cargo bench -p
//! specunion-reconstruct --bench reconstruct`; results in `benches/RESULTS.md`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use reconstruct::refine::eigenvalue_gradients;
use reconstruct::{refine, BodyDecoder, RefineOptions};
use spectrum::{compute_spectrum, load_mesh, CleanOptions, EigenOptions};

/// The binary's allocator (crates/cli), so that timings here are the binary's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn reconstruct_example(c: &mut Criterion) {
    let decoder = BodyDecoder::embedded().unwrap();
    let recipe = decoder.info().recipe;
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/reconstruct/truth_rest.ply"
    );
    let (truth, _) = load_mesh(path.as_ref(), &CleanOptions::default()).unwrap();
    let options = EigenOptions::default();
    let target = compute_spectrum(&truth, &recipe, &options, false)
        .unwrap()
        .0
        .eigenvalues;
    let start = decoder.code(&target, "example").unwrap();
    let mesh = decoder.mesh(&start).unwrap();
    let mut group = c.benchmark_group("reconstruct");
    group.sample_size(10);
    group.bench_function("network body (code + decode)", |b| {
        b.iter(|| {
            decoder
                .mesh(&decoder.code(black_box(&target), "example").unwrap())
                .unwrap()
        })
    });
    group.bench_function("eigensolve with vectors (13,348 vertices, k = 20)", |b| {
        b.iter(|| compute_spectrum(black_box(&mesh), &recipe, &options, true).unwrap())
    });
    let (s, phi) = compute_spectrum(&mesh, &recipe, &options, true).unwrap();
    let phi = phi.unwrap();
    group.bench_function("eigenvalue gradients (19 eigenvalues)", |b| {
        b.iter(|| eigenvalue_gradients(black_box(&mesh), &s.eigenvalues, &phi, 1..recipe.k))
    });
    group.bench_function("refinement (default options)", |b| {
        b.iter(|| {
            refine(
                &decoder,
                black_box(&target),
                &start,
                &RefineOptions::default(),
            )
            .unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, reconstruct_example);
criterion_main!(benches);
