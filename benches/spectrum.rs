//! Criterion benchmarks of the spectrum engine: assembly plus solve, k = 20, Dirichlet, lumped mass,
//! single thread, on hemispheres of about 7k, 30k and 120k vertices. The peer comparison (scipy,
//! CHOLMOD, LaPy) is `benches/compare.py`; its table is in `benches/RESULTS.md`; the memoized
//! symbolic analysis on registered meshes is `crates/spectrum/examples/registered_batch.rs`. Also the
//! fill-reducing ordering at 120k vertices, AMD against the nested dissection.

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

/// The fill-reducing ordering of the 120k-vertex hemisphere's K: faer's AMD against
/// `spectrum::ordering`'s nested dissection into parts AMD orders (what the solver uses above
/// `PART_LIMIT` unknowns). This ring-structured mesh is where AMD does best (40 ms against 60,
/// and 12 % fewer factor entries); on the irregular benchmark caps the dissection is the faster
/// one (see `ordering.rs`).
fn ordering(c: &mut Criterion) {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::sparse::linalg::amd;
    let mesh = shapes::hemisphere(200);
    let recipe = Recipe::default();
    let laplacian = Laplacian::assemble(&mesh, recipe.mass, recipe.bc);
    let pattern = laplacian.stiffness.symbolic();
    let n = pattern.nrows();
    let mut group = c.benchmark_group("ordering at 120k vertices");
    group.sample_size(10);
    group.bench_function("faer AMD", |b| {
        b.iter(|| {
            let (mut forward, mut inverse) = (vec![0usize; n], vec![0usize; n]);
            let scratch = amd::order_scratch::<usize>(n, pattern.row_idx().len());
            let mut buffer = MemBuffer::new(scratch);
            let stack = MemStack::new(&mut buffer);
            amd::order(
                &mut forward,
                &mut inverse,
                pattern,
                Default::default(),
                stack,
            )
            .unwrap();
        })
    });
    group.bench_function("dissection + AMD", |b| {
        b.iter(|| spectrum::ordering::dissection_amd(pattern).unwrap())
    });
    group.finish();
}

criterion_group!(benches, spectrum_by_size, assembly_only, ordering);
criterion_main!(benches);
