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
    /// Worker threads: meshes processed at once, pairs inferred at once (default: all cores).
    #[arg(short, long)]
    pub jobs: Option<usize>,
    /// Do not weld mesh vertices with identical coordinates.
    #[arg(long)]
    pub no_weld: bool,
    /// No progress bar and no warnings on stderr (errors are still printed).
    #[arg(short, long)]
    pub quiet: bool,
}

impl Common {
    /// How the union commands read meshes: the model's recipe, welding as asked.
    pub fn mesh_options(&self) -> crate::parts::MeshOptions {
        crate::parts::MeshOptions {
            clean: spectrum::CleanOptions {
                weld: !self.no_weld,
                ..Default::default()
            },
            quiet: self.quiet,
            ..Default::default()
        }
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
