//! `specunion index`: build and inspect a shape index (one SQLite file of complete shapes'
//! spectra, see the `retrieve` crate).

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Mutex};

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use rayon::prelude::*;
use retrieve::{Added, IndexError, PackKey, ShapeData, ShapeIndex, Target};
use spectrum::Recipe;

use crate::common::{progress_bar, thread_pool, Common};
use crate::flags::{Format, RecipeArgs};
use crate::inputs;
use crate::output::{significant, Sink};

#[derive(Args)]
pub struct IndexArgs {
    #[command(subcommand)]
    command: IndexCommand,
}

#[derive(Subcommand)]
enum IndexCommand {
    /// Add meshes to the index (created if absent)
    ///
    /// Add meshes (files, or directories searched recursively) to the index, creating it if
    /// needed. Spectra are computed in parallel; each shape is committed as soon as it is done.
    #[command(
        verbatim_doc_comment,
        after_help = "Examples:\n  specunion index add --db bodies.db --label alice scans/alice/\n  specunion index add --db bodies.db -k 30 scans/*.ply\n  specunion index add --db rough.db --laplacian tufted --bc neumann broken.off"
    )]
    Add(AddArgs),
    /// List the indexed shapes.
    #[command(
        after_help = "Examples:\n  specunion index list --db bodies.db\n  specunion index list --db bodies.db --format json > shapes.json"
    )]
    List(ListArgs),
    /// Counts per recipe, cached signatures and an integrity check
    ///
    /// Counts per recipe, cached signature matrices, schema version and an integrity check.
    #[command(
        verbatim_doc_comment,
        after_help = "Examples:\n  specunion index info --db bodies.db\n  specunion index info --db bodies.db --format json"
    )]
    Info(ListArgs),
    /// Remove shapes by id, by path, or every shape under a directory.
    #[command(
        after_help = "Examples:\n  specunion index remove --db bodies.db 12 17\n  specunion index remove --db bodies.db scans/old/"
    )]
    Remove(RemoveArgs),
}

#[derive(Args)]
struct AddArgs {
    /// The index file (created if absent).
    #[arg(long, value_name = "DB")]
    db: PathBuf,
    /// A label for every shape of this call (an identity or a class), reported with matches.
    #[arg(long, value_name = "L")]
    label: Option<String>,
    /// Eigenvalues per shape (more than the 20 a query compares)
    ///
    /// Eigenvalues per shape. More than the 20 a query compares, so that later signatures can
    /// use them.
    #[arg(short, default_value_t = retrieve::DEFAULT_K as u32,
          value_parser = clap::value_parser!(u32).range(1..=retrieve::MAX_EIGENVALUES as i64), verbatim_doc_comment)]
    k: u32,
    // The recipe, as `spectrum` takes it (default: Dirichlet, lumped mass, cotan: the union
    // model's); the index keeps each recipe's shapes apart, and a query searches its own.
    #[command(flatten)]
    recipe: RecipeArgs,
    /// Mesh files or directories (point clouds too)
    ///
    /// Mesh files (.obj .gltf .glb .ply .off .stl, point clouds .xyz .pts .asc) or directories.
    #[arg(required = true, value_name = "MESH or DIR", verbatim_doc_comment)]
    inputs: Vec<PathBuf>,
    /// `--output`: where the per-file report goes (default stdout).
    #[command(flatten)]
    common: Common,
}

#[derive(Args)]
struct ListArgs {
    /// The index file.
    #[arg(long, value_name = "DB")]
    db: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
}

#[derive(Args)]
struct RemoveArgs {
    /// The index file.
    #[arg(long, value_name = "DB")]
    db: PathBuf,
    /// Row ids, file paths, or directories (every shape under them).
    #[arg(required = true, value_name = "ID or PATH")]
    targets: Vec<String>,
}

pub fn run(args: IndexArgs) -> Result<ExitCode> {
    match args.command {
        IndexCommand::Add(a) => add(a),
        IndexCommand::List(a) => list(a),
        IndexCommand::Info(a) => info(a),
        IndexCommand::Remove(a) => remove(a),
    }
}

/// A file read and, unless its content is indexed already, its spectrum computed.
enum Prepared {
    Computed {
        path: String,
        hash: String,
        spectrum: spectrum::Spectrum,
        /// What cleaning did, for stderr.
        notes: Vec<spectrum::Note>,
    },
    /// The index holds this content with this recipe.
    Known { path: String, hash: String },
    /// Another file of this batch has the same content.
    Repeated { path: String },
}

fn prepare(
    file: &Path,
    options: &spectrum::SpectrumOptions,
    known: &HashSet<String>,
    claimed: &Mutex<HashSet<String>>,
) -> Result<Prepared> {
    let bytes = std::fs::read(file).with_context(|| format!("{}: cannot read", file.display()))?;
    let hash = retrieve::content_identity(&bytes, &options.clean);
    let path = std::fs::canonicalize(file)
        .with_context(|| format!("{}: cannot resolve the path", file.display()))?
        .display()
        .to_string();
    if known.contains(&hash) {
        return Ok(Prepared::Known { path, hash });
    }
    if !claimed
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .insert(hash.clone())
    {
        return Ok(Prepared::Repeated { path });
    }
    let computed = spectrum::compute(&spectrum::Source::File(file), options)?;
    Ok(Prepared::Computed {
        path,
        hash,
        notes: computed.notes(),
        spectrum: computed.spectrum,
    })
}

/// What happened to the files of one `index add`.
#[derive(Default)]
struct Tally {
    added: usize,
    replaced: usize,
    existing: usize,
    failed: usize,
}

fn add(args: AddArgs) -> Result<ExitCode> {
    let options = spectrum::SpectrumOptions {
        clean: args.common.clean_options(),
        ..args
            .recipe
            .plan(args.k as usize, args.common.fill_holes.is_some())?
    };
    let recipe = options.recipe;
    let files = inputs::expand(&args.inputs)?;
    let mut index = ShapeIndex::create(&args.db)?;
    let mut sink = Sink::open(args.common.output.as_deref(), args.common.force)?;
    let weld = options.clean.weld;
    let label = args.label.as_deref().filter(|l| !l.is_empty());
    let known = index.hashes(&recipe, weld)?;
    let claimed = Mutex::new(HashSet::new());
    let stop = AtomicBool::new(false);
    let pool = thread_pool(args.common.jobs)?;
    let bar = progress_bar(files.len(), "meshes", args.common.quiet);
    let mut tally = Tally::default();

    // Workers compute spectra; this thread commits each one as it arrives, so a kill loses only
    // the shapes still being computed.
    let (sender, receiver) = mpsc::sync_channel::<(&PathBuf, Result<Prepared>)>(64);
    let outcome = std::thread::scope(|scope| -> Result<()> {
        scope.spawn(|| {
            pool.install(|| {
                files.par_iter().for_each_with(sender, |sender, file| {
                    if stop.load(Ordering::Relaxed) {
                        return;
                    }
                    let prepared = prepare(file, &options, &known, &claimed);
                    let _ = sender.send((file, prepared));
                })
            })
        });
        let result = (|| {
            for (file, prepared) in receiver {
                let line = match prepared {
                    Err(error) => {
                        tally.failed += 1;
                        bar.suspend(|| eprintln!("error: {}", crate::describe(&error)));
                        None
                    }
                    Ok(p) => {
                        if let (Prepared::Computed { path, notes, .. }, false) =
                            (&p, args.common.quiet)
                        {
                            for m in notes {
                                bar.suspend(|| eprintln!("{}", m.line(path)));
                            }
                        }
                        commit(&mut index, p, &recipe, weld, label, file, &mut tally)?
                    }
                };
                if let Some(line) = line {
                    bar.suspend(|| sink.write(&line))?;
                }
                bar.inc(1);
            }
            Ok(())
        })();
        // On a database error the workers stop taking files.
        stop.store(true, Ordering::Relaxed);
        result
    });
    bar.finish_and_clear();
    outcome?;
    if tally.added + tally.replaced > 0 {
        index.refresh_packs(&PackKey::defaults(&recipe))?;
    }
    sink.finish()?;
    if !args.common.quiet || tally.failed > 0 {
        eprintln!(
            "{} files: {} added, {} replaced (edited files), {} already indexed, {} failed; {} \
             holds {} shapes",
            files.len(),
            tally.added,
            tally.replaced,
            tally.existing,
            tally.failed,
            args.db.display(),
            index.len()?
        );
    }
    Ok(if tally.failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// Commits one prepared file; returns its report line (none for a refused shape, reported on
/// stderr). Errors only for the index itself.
fn commit(
    index: &mut ShapeIndex,
    prepared: Prepared,
    recipe: &Recipe,
    weld: bool,
    label: Option<&str>,
    file: &Path,
    tally: &mut Tally,
) -> Result<Option<String>> {
    let (path, hash, s) = match prepared {
        Prepared::Known { path, hash } => {
            tally.existing += 1;
            return Ok(Some(match index.find(&hash, recipe, weld)? {
                Some((id, stored)) => existing_line(id, &path, &stored),
                None => format!("exists ? {path} (removed meanwhile)\n"),
            }));
        }
        Prepared::Repeated { path } => {
            tally.existing += 1;
            return Ok(Some(format!(
                "exists - {path} (the same content as another file of this call)\n"
            )));
        }
        Prepared::Computed {
            path,
            hash,
            spectrum,
            ..
        } => (path, hash, spectrum),
    };
    if s.is_truncated() {
        eprintln!(
            "warning: {}: only {} of the {} eigenvalues exist (the mesh has {} unknowns); queries \
             comparing more skip it",
            file.display(),
            s.eigenvalues.len(),
            recipe.k,
            s.eigenvalues.len()
        );
    }
    let data = ShapeData::of_spectrum(s, path, label.map(str::to_owned), hash, weld);
    let path = &data.path;
    let added = match index.add(&data) {
        Ok(added) => added,
        Err(error @ IndexError::InvalidShape { .. }) => {
            tally.failed += 1;
            eprintln!("error: {error}");
            return Ok(None);
        }
        Err(error) => return Err(error.into()),
    };
    Ok(Some(match added {
        Added::New { id } => {
            tally.added += 1;
            format!("added {id} {path}\n")
        }
        Added::Replaced { id, previous } => {
            tally.replaced += 1;
            format!(
                "replaced {id} {path} (was {previous}: the file, or the repairs asked, changed)\n"
            )
        }
        Added::Exists { id, path: stored } => {
            tally.existing += 1;
            existing_line(id, path, &stored)
        }
    }))
}

fn existing_line(id: i64, path: &str, stored: &str) -> String {
    if path == stored {
        format!("exists {id} {path}\n")
    } else {
        format!("exists {id} {path} (the same content as {stored})\n")
    }
}

fn list(args: ListArgs) -> Result<ExitCode> {
    let index = ShapeIndex::open(&args.db)?;
    let shapes = index.list()?;
    let mut sink = Sink::Stdout;
    match args.format {
        Format::Json => sink.write(&(serde_json::to_string_pretty(&shapes)? + "\n"))?,
        Format::Text if shapes.is_empty() => sink.write(&format!(
            "{}: an empty index, no shapes (add some with `specunion index add --db {} MESH...`)\n",
            args.db.display(),
            args.db.display()
        ))?,
        Format::Text => {
            let mut out = String::new();
            for s in &shapes {
                out.push_str(&format!(
                    "{:>6}  {:<16}  {:>8} vertices  area {:<12}  k = {:<3}  {}\n",
                    s.id,
                    s.data.label.as_deref().unwrap_or("-"),
                    s.data.vertices,
                    significant(s.data.area),
                    s.data.eigenvalues.len(),
                    s.data.path
                ));
            }
            sink.write(&out)?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn info(args: ListArgs) -> Result<ExitCode> {
    let index = ShapeIndex::open(&args.db)?;
    let info = index.info(true)?;
    let text = match args.format {
        Format::Json => serde_json::to_string_pretty(&info)? + "\n",
        Format::Text => {
            let mut out = format!(
                "{}: schema version {}, {} journal, {} bytes, generation {}\n\
                 {} shapes ({} distinct contents, {} labels)\n",
                info.path,
                info.schema_version,
                info.journal_mode,
                info.file_bytes,
                info.generation,
                info.shapes,
                info.distinct_contents,
                info.labels
            );
            for r in &info.recipes {
                out.push_str(&format!(
                    "  k = {}, {}, {}, {}{}: {} shapes ({} with fewer eigenvalues)\n",
                    r.recipe.k,
                    r.recipe.bc.name(),
                    r.recipe.mass.name(),
                    r.recipe.laplacian.name(),
                    if r.weld { "" } else { ", not welded" },
                    r.shapes,
                    r.truncated
                ));
            }
            for p in &info.packed {
                out.push_str(&format!(
                    "  cached signature: {} of {} eigenvalues, {}/{}/{}, {} rows, {}\n",
                    p.signature.name(),
                    p.width,
                    p.group.bc.name(),
                    p.group.mass.name(),
                    p.group.laplacian.name(),
                    p.rows,
                    if p.current {
                        "current"
                    } else {
                        "stale (the next query rebuilds it)"
                    }
                ));
            }
            out.push_str(&format!(
                "integrity: {}\n",
                info.integrity.as_deref().unwrap_or("not checked")
            ));
            out
        }
    };
    Sink::Stdout.write(&text)?;
    let sound = info.integrity.as_deref() == Some("ok");
    Ok(if sound {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn remove(args: RemoveArgs) -> Result<ExitCode> {
    let mut index = ShapeIndex::open(&args.db)?;
    let mut missed = 0;
    let mut out = String::new();
    for target in &args.targets {
        let removed = match target.parse::<i64>() {
            Ok(id) => index.remove(Target::Id(id))?,
            Err(_) => {
                // Stored paths are canonical; a deleted file can only be made absolute.
                let p = Path::new(target);
                let p = std::fs::canonicalize(p)
                    .or_else(|_| std::path::absolute(p))
                    .with_context(|| format!("{target}: not a usable path"))?;
                index.remove(Target::Path(&p.display().to_string()))?
            }
        };
        if removed.is_empty() {
            missed += 1;
            eprintln!("error: {target}: nothing in {} matches", args.db.display());
        }
        for (id, path) in removed {
            out.push_str(&format!("removed {id} {path}\n"));
        }
    }
    index.refresh_packs(&[])?;
    Sink::Stdout.write(&out)?;
    Ok(if missed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
