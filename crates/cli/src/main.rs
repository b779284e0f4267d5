//! `specunion`: Laplace–Beltrami spectra of meshes, and their unions, from the command line.
//!
//! A thin binary: it parses flags, builds a plan, hands the work to the library crates and prints.
//! Exit codes: 0 success, 1 some input failed (the others' results are still written), 2 bad usage.

mod chain_cmd;
mod common;
mod flags;
mod index_cmd;
mod inputs;
mod lists;
mod localize_cmd;
mod output;
mod plot;
mod reconstruct_cmd;
mod retrieve_cmd;
mod spectrum_cmd;
mod union_cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// mimalloc instead of the system allocator: the parallel stages allocate from several threads at
/// once, and with glibc's malloc two threads built a 100k point-cloud Laplacian only 1.43x faster
/// than one (1.64-1.85x with mimalloc in quiet runs; one-thread spectra 5 % faster too;
/// benches/RESULTS.md).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    name = "specunion",
    version,
    about = "Laplace–Beltrami spectra of 3D shapes, and their unions"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Compute the k smallest Laplace–Beltrami eigenvalues of meshes (linear FEM).
    #[command(
        after_help = "Examples:\n  specunion spectrum hemisphere.off                   # the 20 smallest Dirichlet eigenvalues\n  specunion spectrum -k 50 --format csv scans/ > spectra.csv\n  specunion spectrum --bc neumann --vectors phi.npy part.ply"
    )]
    Spectrum(spectrum_cmd::SpectrumArgs),
    /// The spectrum of the union of two shapes (meshes or spectrum JSON files), by the learned model.
    #[command(
        after_help = "Each union comes with a 90 % interval per eigenvalue, λᵢ·exp(±hᵢ), calibrated on identities\n\
                      no model trained on (JSON: lower, upper, log_sd, coverage, spread, novelty), and a\n\
                      warning on stderr where its spread is beyond the training world's (novelty > 1).\n\n\
                      Examples:\n  specunion union part_a.ply part_b.ply\n  specunion spectrum --format json a.ply b.ply > ab.json && specunion union ab.json\n  specunion union --pairs pairs.csv -o unions.jsonl"
    )]
    Union(union_cmd::UnionArgs),
    /// The union of two or more parts, folded left: U(...U(U(λ1, λ2), λ3)..., λm).
    #[command(
        after_help = "Each fold's 90 % interval is carried into the next (half-widths in quadrature); the\n\
                      result's is reported as `union`'s.\n\n\
                      Examples:\n  specunion chain hand.ply forearm.ply upper_arm.ply\n  specunion chain --order area --verbose parts/*.json"
    )]
    Chain(chain_cmd::ChainArgs),
    /// Build and inspect a shape index: complete shapes' spectra in one SQLite file.
    Index(index_cmd::IndexArgs),
    /// The indexed shapes nearest to a query: one shape, or the union of partial views.
    #[command(
        after_help = "Examples:\n  specunion retrieve --db bodies.db scan.ply\n  specunion retrieve --db bodies.db --top 3 part_a.ply part_b.ply\n  specunion retrieve --db bodies.db --queries queries.csv -o matches.jsonl"
    )]
    Retrieve(retrieve_cmd::RetrieveArgs),
    /// Where on the template body the parts lie: a mask from their spectra (or their union's).
    #[command(
        after_help = "Examples:\n  specunion localize part_a.ply part_b.ply            # a summary\n  specunion localize part_a.ply part_b.ply -o union.ply\n  specunion localize --format json part.ply > mask.json"
    )]
    Localize(localize_cmd::LocalizeArgs),
    /// A body back from a spectrum: one complete shape's, or the completion of several parts.
    #[command(
        after_help = "The body is on the template's connectivity (13,348 vertices), in metres, z up, in the rest\n\
                      pose: a spectrum carries no pose, and cannot tell a body from its mirror image.\n\n\
                      Examples:\n  specunion reconstruct scan.ply -o body.ply\n  specunion reconstruct front.ply back.ply -o body.glb --format json\n  specunion reconstruct --no-refine spectrum.json"
    )]
    Reconstruct(reconstruct_cmd::ReconstructArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Spectrum(args) => spectrum_cmd::run(args),
        Command::Union(args) => union_cmd::run(args),
        Command::Chain(args) => chain_cmd::run(args),
        Command::Index(args) => index_cmd::run(args),
        Command::Retrieve(args) => retrieve_cmd::run(args),
        Command::Localize(args) => localize_cmd::run(args),
        Command::Reconstruct(args) => reconstruct_cmd::run(args),
    };
    match result {
        Ok(code) => code,
        Err(error) => {
            eprintln!("error: {}", describe(&error));
            ExitCode::from(if error.downcast_ref::<Usage>().is_some() {
                2
            } else {
                1
            })
        }
    }
}

/// Bad usage: flags that contradict each other or a value out of range. The command exits 2, as
/// for clap's own usage errors, where a failed input exits 1.
#[derive(Debug)]
pub struct Usage(pub String);

impl std::fmt::Display for Usage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Usage {}

/// Returns early with a [`Usage`] error (exit 2), formatted as `format!`.
#[macro_export]
macro_rules! usage {
    ($($arg:tt)*) => {
        return Err($crate::Usage(format!($($arg)*)).into())
    };
}

/// The message for an error: the library's errors already name the file and the cause in one line;
/// other errors get their context chain.
pub fn describe(error: &anyhow::Error) -> String {
    if error.downcast_ref::<spectrum::Error>().is_some()
        || error.downcast_ref::<union::UnionError>().is_some()
        || error.downcast_ref::<retrieve::IndexError>().is_some()
        || error.downcast_ref::<localize::LocalizeError>().is_some()
        || error
            .downcast_ref::<reconstruct::ReconstructError>()
            .is_some()
    {
        error.to_string()
    } else {
        format!("{error:#}")
    }
}
