//! Criterion benchmarks of retrieval over 100,000 synthetic spectra (k = 50 stored, n = 20
//! compared): a whole query (open the file, read the cached signature matrix, scan, read the top
//! 10 rows) for the raw (the CLI's default), area and log signatures, and the in-memory scan
//! alone. The index is built once into `target/bench-retrieve-100k.db` and reused, with a query
//! beside it
//! (`target/bench-retrieve-query.json`), so that `specunion retrieve --db` can be timed end to end
//! on the same file (see `benches/RESULTS.md`).

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use retrieve::{content_hash, PackKey, Query, QuerySignature, ShapeData, ShapeIndex, Signature};
use spectrum::Recipe;

/// The binary's allocator (crates/cli), so that timings here are the binary's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

const ROWS: usize = 100_000;

/// A closed shape's Weyl-like spectrum: λ_1 = 0, λ_n ≈ 4π(n − 1)/A with a shape-specific wobble.
fn synthetic(j: usize, k: usize) -> (f64, Vec<f64>) {
    let mut state = (j as u64)
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut uniform = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let area = 1.5 + uniform();
    let phase = 6.0 * uniform();
    let mut l: Vec<f64> = (0..k)
        .map(|n| {
            let n = n as f64;
            4.0 * std::f64::consts::PI * n / area
                * (1.0 + 0.1 * (phase * (n + 1.0)).sin() + 0.02 * uniform())
        })
        .collect();
    l.sort_by(f64::total_cmp);
    l[0] = 0.0;
    (area, l)
}

fn recipe() -> Recipe {
    Recipe {
        k: 50,
        ..Recipe::default()
    }
}

/// The 100,000-row index, built on first use.
fn index_path() -> PathBuf {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/bench-retrieve-100k.db");
    if let Ok(mut index) = ShapeIndex::open(&path) {
        if index.len().ok() == Some(ROWS) {
            // A file from an older build may lack a default matrix.
            index
                .refresh_packs(&PackKey::defaults(&recipe()))
                .expect("signatures cached");
            return path;
        }
    }
    for suffix in ["", "-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{}{suffix}", path.display()));
    }
    let started = Instant::now();
    let mut index = ShapeIndex::create(&path).expect("a new index");
    for chunk in (0..ROWS).collect::<Vec<_>>().chunks(10_000) {
        let shapes: Vec<ShapeData> = chunk
            .iter()
            .map(|&j| {
                let (area, eigenvalues) = synthetic(j, 50);
                ShapeData {
                    path: format!("/synthetic/{j:06}.ply"),
                    label: Some(format!("identity{:04}", j % 1000)),
                    content_hash: content_hash(&j.to_le_bytes()),
                    recipe: recipe(),
                    weld: true,
                    vertices: 10_000,
                    faces: 19_996,
                    area,
                    boundary_vertices: 0,
                    components: 1,
                    eigenvalues,
                }
            })
            .collect();
        index.add_all(&shapes).expect("rows added");
    }
    let added = started.elapsed();
    let started = Instant::now();
    index
        .refresh_packs(&PackKey::defaults(&recipe()))
        .expect("signatures cached");
    eprintln!(
        "built {} ({ROWS} rows) in {:.1} s; cached the signature matrices in {:.2} s",
        path.display(),
        added.as_secs_f64(),
        started.elapsed().as_secs_f64()
    );
    path
}

fn query_over_100k(c: &mut Criterion) {
    let path = index_path();
    // Row 4242 (id 4243) as the query: as it is for raw and relative, which keep the size; at
    // another scale (λ / 2, area · 2) for area and log, which see through it.
    let (area, l) = synthetic(4242, 50);
    let l = &l[..20];
    let scaled: Vec<f64> = l.iter().map(|x| x * 0.5).collect();
    // The query as a spectrum JSON file, for timing `specunion retrieve --db` end to end.
    let numbers: Vec<String> = l.iter().map(|x| x.to_string()).collect();
    let _ = std::fs::write(
        path.with_file_name("bench-retrieve-query.json"),
        format!(
            "{{\"k\": 20, \"bc\": \"dirichlet\", \"mass\": \"lumped\", \"area\": {area}, \"eigenvalues\": [{}]}}\n",
            numbers.join(", ")
        ),
    );
    let mut group = c.benchmark_group("retrieve 100k shapes, n = 20, top 10");
    group.sample_size(30);
    for signature in Signature::ALL {
        let (eigenvalues, area) = match signature {
            Signature::Raw | Signature::Relative => (l, area),
            _ => (&scaled[..], area * 2.0),
        };
        group.bench_function(format!("open + query, {}", signature.name()), |b| {
            b.iter(|| {
                let mut index = ShapeIndex::open(&path).expect("the index opens");
                let found = index
                    .search(
                        &Query {
                            eigenvalues,
                            recipe: Recipe::default(),
                            area: Some(area),
                            signature,
                            weights: None,
                        },
                        10,
                    )
                    .expect("a search");
                assert!(!found.rebuilt, "the cached matrix is current");
                assert_eq!(found.matches[0].shape.id, 4243);
                black_box(found)
            })
        });
    }
    // The scan alone, on a matrix already in memory.
    let mut packed = retrieve::Packed::new(Signature::Log, 20);
    for j in 0..ROWS {
        let (a, l) = synthetic(j, 50);
        packed.push(j as i64, &l, a).expect("a row");
    }
    let q = QuerySignature::new(Signature::Log, &scaled, None).expect("a query");
    group.bench_function("scan only (in memory), log", |b| {
        b.iter(|| black_box(packed.nearest(&q, 10)))
    });
    group.finish();
}

criterion_group!(benches, query_over_100k);
criterion_main!(benches);
