//! Flags every subcommand shares: where results go, how many threads, mesh welding, quiet.

use std::path::PathBuf;

use std::io::IsTerminal;

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

#[derive(Args)]
pub struct Common {
    /// Write the results to this file instead of stdout.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
    /// Worker threads (default: all cores)
    ///
    /// Worker threads: meshes processed at once, pairs inferred at once (default: all cores).
    #[arg(short, long, verbatim_doc_comment)]
    pub jobs: Option<usize>,
    /// Do not weld mesh vertices with identical coordinates.
    #[arg(long)]
    pub no_weld: bool,
    /// Also weld vertices closer than REL × the bounding box's diagonal
    ///
    /// Also weld vertices closer than REL times the bounding box's diagonal (cracks between
    /// stitched scan views, coordinates rounded apart), e.g. 1e-6.
    #[arg(long, value_name = "REL", value_parser = non_negative, conflicts_with = "no_weld", verbatim_doc_comment)]
    pub weld_tolerance: Option<f64>,
    /// Drop components of less than FRACTION of the largest one's area
    ///
    /// Drop connected components whose area is below FRACTION of the largest one (scan debris:
    /// a closed speck adds an eigenvalue 0); 1 keeps only the largest.
    #[arg(long, value_name = "FRACTION", value_parser = non_negative, verbatim_doc_comment)]
    pub min_component: Option<f64>,
    /// Fill holes of perimeter at most RATIO · √(their component's area)
    ///
    /// Fill holes whose perimeter is at most RATIO · √(area of their component), unit-free: a
    /// 5 cm hole in a 0.5 m² scan is 0.2, a cut around a limb about 1, a disk's rim 3.5. Keep it
    /// well below 1 for partial views, whose cuts must stay open.
    #[arg(long, value_name = "RATIO", value_parser = non_negative, verbatim_doc_comment)]
    pub fill_holes: Option<f64>,
    /// Decimate meshes (thin point clouds) of more than N vertices to about N
    ///
    /// Decimate meshes of more than N vertices to about N before the spectrum (quadric edge
    /// collapse, the boundary kept in place, the topology never changed), and thin point clouds
    /// of more than N points to about N (one per voxel): the low eigenvalues converge as O(h²), so
    /// a million-point scan keeps them to a fraction of a percent at a small part of the cost.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(100..), verbatim_doc_comment)]
    pub simplify: Option<u32>,
    /// No progress bar, warnings or notes on stderr (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
}

impl Common {
    /// How meshes are cleaned and repaired: welding, small components, holes, as asked.
    pub fn clean_options(&self) -> spectrum::CleanOptions {
        spectrum::CleanOptions {
            weld: !self.no_weld,
            weld_tolerance: self.weld_tolerance.unwrap_or(0.0),
            min_component_fraction: self.min_component.unwrap_or(0.0),
            fill_holes_below: self.fill_holes.unwrap_or(0.0),
            simplify_to: self.simplify.unwrap_or(0) as usize,
            ..Default::default()
        }
    }

    /// How the commands that take parts read meshes: cleaning as asked, warnings and notes on
    /// stderr unless quiet.
    pub fn part_options(&self) -> pipeline::PartOptions {
        pipeline::PartOptions {
            clean: self.clean_options(),
            say: (!self.quiet).then(|| {
                std::sync::Arc::new(|line: &str| eprintln!("{line}")) as pipeline::parts::Say
            }),
            ..Default::default()
        }
    }
}

/// A finite number ≥ 0, for clap.
fn non_negative(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
        _ => Err(format!("expected a number ≥ 0, found {text:?}")),
    }
}

/// A rayon pool of `jobs` threads (default: all cores).
pub fn thread_pool(jobs: Option<usize>) -> Result<rayon::ThreadPool> {
    let jobs = jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .context("starting worker threads")
}

/// A progress bar on stderr for `len` items, hidden when `quiet` or stderr is not a terminal.
pub fn progress_bar(len: usize, what: &str, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len as u64);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{bar:40}} {{pos}}/{{len}} {what}, {{elapsed}} elapsed, {{eta}} left"
        ))
        .expect("a valid progress template"),
    );
    bar.set_draw_target(ProgressDrawTarget::stderr());
    bar
}

/// A spinner with `message` and the elapsed time on stderr, for one long piece of work (a single
/// big mesh: ~15 s at a million vertices); hidden when `quiet` or stderr is not a terminal.
pub fn spinner(message: &str, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let spinner = ProgressBar::new_spinner();
    spinner.set_style(
        ProgressStyle::with_template("{spinner} {msg}, {elapsed}")
            .expect("a valid spinner template"),
    );
    spinner.set_draw_target(ProgressDrawTarget::stderr());
    spinner.set_message(message.to_owned());
    spinner.enable_steady_tick(std::time::Duration::from_millis(120));
    spinner
}
