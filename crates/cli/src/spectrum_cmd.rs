//! `specunion spectrum`: files in, eigenvalues out, many files in parallel.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Result;
use clap::{Args, ValueEnum};
use serde::Serialize;
use spectrum::{EigenOptions, Error, FailureRecord, Note, Source, SpectrumOptions, SpectrumRecord};

use crate::common::{progress_bar, spinner, thread_pool, Common};
use crate::flags::{PlotArgs, RecipeArgs};
use crate::inputs;
use crate::output::{numbers, refuse_existing, significant, write_npy, Sink};

#[derive(Args)]
pub struct SpectrumArgs {
    /// Mesh files, point clouds, or directories searched recursively
    ///
    /// Mesh files (.obj .gltf .glb .ply .off .stl), point clouds (.xyz .pts .txt .asc, or any mesh
    /// file with vertices and no faces), or directories searched recursively.
    #[arg(required = true, verbatim_doc_comment)]
    inputs: Vec<PathBuf>,
    /// Number of eigenvalues.
    #[arg(short, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    k: u32,
    #[command(flatten)]
    recipe: RecipeArgs,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
    /// Also write the eigenfunctions as a NumPy .npy file (one input only)
    ///
    /// Also write the eigenfunctions (vertices × k, M-orthonormal) as a NumPy .npy file; one input only.
    #[arg(long, value_name = "FILE", verbatim_doc_comment)]
    vectors: Option<PathBuf>,
    /// Eigensolver residual tolerance [default: 1e-7; 1e-8 with --vectors]
    ///
    /// Eigensolver residual tolerance (eigenvalue error ≈ tolerance², eigenvector error ≈
    /// tolerance) [default: 1e-7, 1e-8 with --vectors]
    #[arg(long, verbatim_doc_comment)]
    tolerance: Option<f64>,
    /// Certify every result with an inertia count
    ///
    /// Certify every result with an inertia count (Sylvester's law; one more factorization per mesh).
    #[arg(long, verbatim_doc_comment)]
    verify: bool,
    /// Seed of the eigensolver's random start
    ///
    /// Seed of the eigensolver's random start; results are deterministic given the seed.
    #[arg(long, default_value_t = 0x5eed_5eed, verbatim_doc_comment)]
    seed: u64,
    #[command(flatten)]
    plot: PlotArgs,
    #[command(flatten)]
    common: Common,
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
enum Format {
    Text,
    Json,
    Jsonl,
    Csv,
}

/// One input's outcome, as written in JSON: its record, or its failure.
#[derive(Serialize)]
#[serde(untagged)]
enum Outcome {
    Ok(SpectrumRecord),
    Failed(FailureRecord),
}

pub fn run(args: SpectrumArgs) -> Result<ExitCode> {
    let files = inputs::expand(&args.inputs)?;
    if args.vectors.is_some() && files.len() != 1 {
        crate::usage!(
            "--vectors takes exactly one input mesh, got {}",
            files.len()
        );
    }
    if let Some(v) = &args.vectors {
        refuse_existing(v, args.common.force)?;
    }
    args.plot.check(args.common.force)?;
    if let Some(t) = args.tolerance.filter(|t| !(*t > 0.0 && *t < 1e-2)) {
        crate::usage!("--tolerance must be in (0, 0.01), got {t}");
    }
    let options = SpectrumOptions {
        clean: args.common.clean_options(),
        eigen: EigenOptions {
            tolerance: args.tolerance,
            seed: args.seed,
            verify: args.verify,
            ..Default::default()
        },
        vectors: args.vectors.is_some(),
        ..args
            .recipe
            .plan(args.k as usize, args.common.fill_holes.is_some())?
    };
    let mut sink = Sink::open(args.common.output.as_deref(), args.common.force)?;

    let progress = match files.as_slice() {
        [one] => spinner(&one.display().to_string(), args.common.quiet),
        _ => progress_bar(files.len(), "meshes", args.common.quiet),
    };
    let pool = thread_pool(args.common.jobs)?;
    let vectors_path = args.vectors.as_deref();
    let results = pipeline::batch::each(
        &pool,
        &files,
        |path| process(path, &options, vectors_path),
        |_, result| {
            match result {
                Ok((record, notes)) if !args.common.quiet => {
                    for m in notes {
                        progress.suspend(|| eprintln!("{}", m.line(&record.path)));
                    }
                }
                Ok(_) => {}
                Err(error) => progress.suspend(|| eprintln!("error: {}", crate::describe(error))),
            }
            progress.inc(1);
        },
    );
    progress.finish_and_clear();
    let outcomes: Vec<Outcome> = files
        .iter()
        .zip(results)
        .map(|(path, result)| match result {
            Ok((record, _)) => Outcome::Ok(record),
            Err(error) => Outcome::Failed(FailureRecord {
                path: path.display().to_string(),
                error: root_message(&error),
            }),
        })
        .collect();

    sink.write(&render(&outcomes, args.format, options.recipe.k)?)?;
    sink.finish()?;
    let curves: Vec<crate::plot::Curve> = outcomes
        .iter()
        .filter_map(|o| match o {
            Outcome::Ok(r) => Some(crate::plot::Curve::new(
                r.path.clone(),
                &r.eigenvalues,
                r.area,
                crate::plot::Role::Input,
            )),
            Outcome::Failed(_) => None,
        })
        .collect();
    if !curves.is_empty() {
        let r = &options.recipe;
        let title = format!(
            "spectrum (k = {}, {}, {}, {})",
            r.k,
            r.bc.name(),
            r.mass.name(),
            r.laplacian.name()
        );
        args.plot.draw(&title, &curves)?;
    }
    let failed = outcomes
        .iter()
        .filter(|o| matches!(o, Outcome::Failed(_)))
        .count();
    if failed > 0 {
        eprintln!("{failed} of {} inputs failed", outcomes.len());
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// One file's record and the notes on it for stderr; writes its eigenfunctions to `vectors_path`.
fn process(
    path: &Path,
    options: &SpectrumOptions,
    vectors_path: Option<&Path>,
) -> Result<(SpectrumRecord, Vec<Note>)> {
    let started = Instant::now();
    let c = spectrum::compute(&Source::File(path), options)?;
    let mut notes = c.notes();
    if c.spectrum.is_truncated() {
        notes.push(Note::warning(format!(
            "only {} unknowns, so {} of the {} requested eigenvalues exist",
            c.spectrum.eigenvalues.len(),
            c.spectrum.eigenvalues.len(),
            c.spectrum.recipe.k
        )));
    }
    if let (Some(target), Some(v)) = (vectors_path, &c.vectors) {
        let (rows, cols) = (v.nrows(), v.ncols());
        write_npy(
            target,
            rows,
            cols,
            (0..rows)
                .flat_map(|i| (0..cols).map(move |j| (i, j)))
                .map(|(i, j)| v[(i, j)]),
        )?;
    }
    let record = SpectrumRecord::new(
        path.display().to_string(),
        &c,
        started.elapsed().as_secs_f64(),
    );
    Ok((record, notes))
}

/// The error's message without the path prefix, for the JSON `error` field (the path is its own
/// field there).
fn root_message(error: &anyhow::Error) -> String {
    match error.downcast_ref::<Error>() {
        Some(e) => e.problem(),
        None => format!("{error:#}"),
    }
}

fn render(outcomes: &[Outcome], format: Format, k: usize) -> Result<String> {
    let mut out = String::new();
    match format {
        Format::Json => {
            out = if let [single] = outcomes {
                serde_json::to_string_pretty(single)?
            } else {
                serde_json::to_string_pretty(outcomes)?
            };
            out.push('\n');
        }
        Format::Jsonl => {
            for o in outcomes {
                out.push_str(&serde_json::to_string(o)?);
                out.push('\n');
            }
        }
        Format::Csv => {
            out.push_str("path,vertices,faces,area,boundary_vertices,error");
            for i in 1..=k {
                out.push_str(&format!(",lambda_{i}"));
            }
            out.push('\n');
            for o in outcomes {
                match o {
                    Outcome::Ok(r) => {
                        out.push_str(&format!(
                            "{},{},{},{},{},",
                            csv_field(&r.path),
                            r.vertices.unwrap_or_default(),
                            r.faces.unwrap_or_default(),
                            r.area.unwrap_or_default(),
                            r.boundary_vertices
                        ));
                        for i in 0..k {
                            out.push(',');
                            // Exact and short: `-1.2767564783189e-14`, not 30 digits.
                            if let Some(v) = r.eigenvalues.get(i) {
                                out.push_str(&format!("{v:?}"));
                            }
                        }
                    }
                    Outcome::Failed(f) => {
                        out.push_str(&format!(
                            "{},,,,,{}",
                            csv_field(&f.path),
                            csv_field(&f.error)
                        ));
                        out.push_str(&",".repeat(k));
                    }
                }
                out.push('\n');
            }
        }
        Format::Text => {
            for o in outcomes {
                match o {
                    Outcome::Ok(r) => {
                        out.push_str(&format!(
                            "{}: {} vertices, {} faces, area {}, {} component(s), {} boundary vertices\n  \
                             λ (k = {}, {}, {}, {}):{}\n",
                            r.path,
                            r.vertices.unwrap_or_default(),
                            r.faces.unwrap_or_default(),
                            significant(r.area.unwrap_or_default()),
                            r.components,
                            r.boundary_vertices,
                            r.k,
                            r.bc.name(),
                            r.mass.name(),
                            r.laplacian.name(),
                            numbers(&r.eigenvalues, r.area)
                        ));
                    }
                    // Said once, on stderr, as it happened.
                    Outcome::Failed(_) => {}
                }
            }
        }
    }
    Ok(out)
}

/// Quotes a CSV field when it needs it (RFC 4180).
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}
