//! The memoized symbolic analysis on a batch of registered meshes, measured so that the machine's
//! drift cancels: `cargo run --release -p specunion-spectrum --example registered_batch [ROUNDS]`.
//! Ten bent copies of a 7k-vertex hemisphere (one connectivity), one thread; each round solves the
//! batch twice, once with the analysis memoized (`spectrum::symbolic`) and once with the memo
//! dropped before every mesh, in alternating order. Prints the medians and best times of the rounds.
use std::time::Instant;

use spectrum::{compute_spectrum, shapes, EigenOptions, Recipe};

/// The binary's allocator (crates/cli), so that timings here are the binary's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let rounds: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(30);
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
    let (mut memoized, mut anew) = (Vec::new(), Vec::new());
    for round in 0..rounds.max(1) {
        for memo in [round % 2 == 0, round % 2 == 1] {
            let started = Instant::now();
            for mesh in &batch {
                if !memo {
                    spectrum::symbolic::forget_on_this_thread();
                }
                compute_spectrum(mesh, &recipe, &EigenOptions::default(), false).unwrap();
            }
            let seconds = started.elapsed().as_secs_f64();
            if memo {
                memoized.push(seconds)
            } else {
                anew.push(seconds)
            }
        }
    }
    for times in [&mut memoized, &mut anew] {
        times.sort_by(f64::total_cmp);
    }
    let median = |t: &[f64]| t[t.len() / 2];
    println!(
        "{} rounds: memoized median {:.4} s (best {:.4}), analysed anew {:.4} s (best {:.4}); ratio of medians {:.3}",
        memoized.len(),
        median(&memoized),
        memoized[0],
        median(&anew),
        anew[0],
        median(&anew) / median(&memoized)
    );
}
