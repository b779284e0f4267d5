//! Times the library's assembly plus solve on one mesh, as `benches/compare.py` times its Python peers:
//! the mesh is read and cleaned once (not timed), then each repeat assembles the Dirichlet cotangent
//! Laplacian with lumped mass and computes k = 20 eigenvalues, the symbolic analysis included (the
//! thread's memo of `spectrum::symbolic` is emptied before each repeat).
//!
//! With `--arrays` each repeat is instead [`spectrum::compute`] on the mesh's arrays, cleaning
//! included: the work of the Python package's `spectrum(V, F)`, without the binding.
//!
//! `cargo run --release -p specunion-spectrum --example time_spectrum -- MESH [REPEATS] [--arrays]`
//! prints one JSON object: `{"path", "times" (seconds, one per repeat), "eigenvalues", "solves"}`.
use std::path::Path;
use std::time::Instant;

use spectrum::{
    compute_spectrum, CleanOptions, EigenOptions, Mesh, Recipe, Source, SpectrumOptions,
};

/// The binary's allocator (crates/cli), so that timings here are the binary's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        return Err("usage: time_spectrum MESH [REPEATS]".into());
    };
    let repeats: usize = args.get(2).map_or(Ok(5), |r| r.parse())?;
    let soup = spectrum::io::read_path(Path::new(path))?;
    let arrays = args.iter().any(|a| a == "--arrays");
    let mesh = Mesh::from_soup(&soup, &CleanOptions::default())?.0;
    let mut times = Vec::with_capacity(repeats);
    let mut last = None;
    for _ in 0..repeats.max(1) {
        spectrum::symbolic::forget_on_this_thread();
        let started = Instant::now();
        let result = if arrays {
            let source = Source::arrays("arrays", mesh.positions(), Some(mesh.triangles()));
            spectrum::compute(&source, &SpectrumOptions::default()).map(|c| c.spectrum)?
        } else {
            compute_spectrum(&mesh, &Recipe::default(), &EigenOptions::default(), false)?.0
        };
        times.push(started.elapsed().as_secs_f64());
        last = Some(result);
    }
    let spectrum = last.expect("at least one repeat");
    let report = serde_json::json!({
        "path": path,
        "times": times,
        "eigenvalues": spectrum.eigenvalues,
        "solves": spectrum.solver.solves,
    });
    println!("{report}");
    Ok(())
}
