//! Times one hemisphere's spectrum with chosen solver settings, for tuning:
//! `cargo run --release --example profile -- RINGS [BLOCK] [BASIS] [TOLERANCE]`.
use std::time::Instant;

use spectrum::{compute_spectrum, shapes, EigenOptions, Laplacian, Recipe};

fn main() {
    let arg = |i: usize| std::env::args().nth(i).and_then(|s| s.parse::<f64>().ok());
    let rings = arg(1).unwrap_or(100.0) as usize;
    let options = EigenOptions {
        block_size: arg(2).map(|b| b as usize),
        basis_size: arg(3).map(|m| m as usize),
        tolerance: arg(4).unwrap_or(1e-10),
        ..Default::default()
    };
    let mesh = shapes::hemisphere(rings);
    let recipe = Recipe::default();
    let t = Instant::now();
    let laplacian = Laplacian::assemble(&mesh, recipe.mass, recipe.bc);
    let assembly = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let (s, _) = compute_spectrum(&mesh, &recipe, &options, false).unwrap();
    println!(
        "{} unknowns: assembly {assembly:.3} s, spectrum {:.3} s, {:?}, λ20 = {:.12}",
        laplacian.dim(),
        t.elapsed().as_secs_f64(),
        s.solver,
        s.eigenvalues[19]
    );
}
