//! Times one spectrum (k = 20, Dirichlet, lumped) with chosen solver settings, for tuning:
//! `cargo run --release --example profile -- MESH [BLOCK] [BASIS] [TOLERANCE] [REPEATS] [VERIFY]`, where
//! MESH is a hemisphere's ring count or a mesh file, 0 keeps a default and VERIFY = 1 counts the
//! eigenvalues by inertia ([`EigenOptions::verify`]). Prints the median of REPEATS (default 5) runs.
use std::path::Path;
use std::time::Instant;

use spectrum::{compute_spectrum, shapes, CleanOptions, EigenOptions, Laplacian, Mesh, Recipe};

/// The binary's allocator (crates/cli), so that timings here are the binary's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize| args.get(i).and_then(|s| s.parse::<f64>().ok());
    let t = Instant::now();
    let (mesh, read) = match args.get(1) {
        Some(a) if a.parse::<usize>().is_err() => {
            let soup = spectrum::io::read_path(Path::new(a)).unwrap();
            let read = t.elapsed().as_secs_f64();
            (
                Mesh::from_soup(&soup, &CleanOptions::default()).unwrap().0,
                read,
            )
        }
        _ => (shapes::hemisphere(arg(1).unwrap_or(100.0) as usize), 0.0),
    };
    let load = t.elapsed().as_secs_f64();
    let options = EigenOptions {
        block_size: arg(2).filter(|&b| b > 0.0).map(|b| b as usize),
        basis_size: arg(3).filter(|&m| m > 0.0).map(|m| m as usize),
        tolerance: arg(4).filter(|&t| t > 0.0),
        verify: arg(6).is_some_and(|v| v > 0.0),
        ..Default::default()
    };
    let repeats = arg(5).unwrap_or(5.0) as usize;
    let recipe = Recipe::default();
    let median = |mut t: Vec<f64>| {
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    let (mut assembly, mut total, mut cpu, mut last) = (Vec::new(), Vec::new(), Vec::new(), None);
    let mut dim = 0;
    for _ in 0..repeats {
        let t = Instant::now();
        dim = Laplacian::assemble(&mesh, recipe.mass, recipe.bc).dim();
        assembly.push(t.elapsed().as_secs_f64());
        let (t, c) = (Instant::now(), thread_cpu_seconds());
        last = Some(compute_spectrum(&mesh, &recipe, &options, false).unwrap().0);
        total.push(t.elapsed().as_secs_f64());
        cpu.push(thread_cpu_seconds() - c);
    }
    let s = last.unwrap();
    println!(
        "{dim} unknowns: read + clean (once) {read:.4} + {:.4} s, assembly {:.4} s, assembly + spectrum {:.4} s (cpu {:.4} s; medians of {repeats}), {:?}, \
         λ1 = {:.14e}, λ20 = {:.14e}",
        load - read,
        median(assembly),
        median(total),
        median(cpu),
        s.solver,
        s.eigenvalues[0],
        s.eigenvalues[19]
    );
}

/// CPU time of this thread (Linux: `/proc/thread-self/schedstat`; 0 elsewhere), less sensitive than
/// wall time to other processes on a shared machine.
fn thread_cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(0.0, |ns| ns * 1e-9)
}
