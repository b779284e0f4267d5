//! `specunion union`: the spectrum of the union of two shapes, or of many pairs from a list.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use rayon::prelude::*;
use serde::Serialize;

use crate::common::{progress_bar, thread_pool, Common};
use crate::output::Sink;
use crate::parts::{self, InputRecord, MeshOptions};

#[derive(Args)]
pub struct UnionArgs {
    /// Two inputs, each a mesh (its spectrum is computed with the model's recipe) or a spectrum
    /// JSON file written by `specunion spectrum --format json`.
    #[arg(num_args = 2, value_names = ["A", "B"], required_unless_present = "pairs", conflicts_with = "pairs")]
    inputs: Vec<PathBuf>,
    /// Many pairs: a CSV file (two columns of paths; a header row is skipped) or JSONL
    /// ({"a": PATH, "b": PATH} per line). Relative paths are relative to the list's folder.
    /// Writes one JSON line per pair, in the list's order.
    #[arg(long, value_name = "FILE")]
    pairs: Option<PathBuf>,
    #[command(flatten)]
    model: parts::ModelArgs,
    /// Output format (--pairs always writes JSONL).
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
    #[command(flatten)]
    common: Common,
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
pub enum Format {
    Text,
    Json,
}

/// One union as written in JSON.
#[derive(Serialize)]
struct Record<'a> {
    eigenvalues: &'a [f64],
    k: usize,
    inputs: [&'a InputRecord; 2],
    model: &'a union::ModelInfo,
}

pub fn run(args: UnionArgs) -> Result<ExitCode> {
    let pool = thread_pool(args.common.jobs)?;
    let model = parts::model(&args.model, args.common.quiet)?;
    let options = args.common.mesh_options();
    if let Some(list) = &args.pairs {
        return pool.install(|| run_pairs(list, &model, &options, &args));
    }
    let recipe = model.contract().recipe;
    let loaded: Vec<_> = pool.install(|| {
        args.inputs
            .par_iter()
            .map(|p| parts::load(p, &recipe, &options))
            .collect::<Result<Vec<_>>>()
    })?;
    let [(a, ra), (b, rb)] = <[_; 2]>::try_from(loaded).expect("clap requires two inputs");
    let u = model.union(&a, &b)?;
    let mut sink = Sink::open(args.common.output.as_deref(), args.common.force)?;
    let text = match args.format {
        Format::Json => {
            let record = Record {
                eigenvalues: &u.eigenvalues,
                k: u.recipe.k,
                inputs: [&ra, &rb],
                model: model.info(),
            };
            serde_json::to_string_pretty(&record)? + "\n"
        }
        Format::Text => format!(
            "{}\n  model: {}\n  λ (k = {}, {}, {}, {}):{}\n",
            u.label(),
            describe_model(model.info()),
            u.recipe.k,
            u.recipe.bc.name(),
            u.recipe.mass.name(),
            u.recipe.laplacian.name(),
            numbers(&u.eigenvalues)
        ),
    };
    sink.write(&text)?;
    sink.finish()?;
    Ok(ExitCode::SUCCESS)
}

/// The eigenvalues as ` 1.234567 ...`, as `specunion spectrum` prints them.
pub fn numbers(values: &[f64]) -> String {
    values.iter().map(|v| format!(" {v:.6}")).collect()
}

/// One line naming a model: source, version, variant, training hash, engine, and a placeholder
/// mark.
pub fn describe_model(info: &union::ModelInfo) -> String {
    let hash: String = info.train_hash.chars().take(12).collect();
    format!(
        "{} (version {}, variant {}, training data {hash}, {} engine){}",
        info.source,
        info.version,
        info.variant,
        match info.engine {
            union::Engine::Native => "native",
            union::Engine::Tract => "tract",
        },
        if info.placeholder.is_some() {
            " [UNTRAINED PLACEHOLDER: outputs are meaningless]"
        } else {
            ""
        }
    )
}

/// Reads a pairs list: CSV (two columns; a first row neither of whose fields is an existing file
/// is a header) or JSONL (`{"a": PATH, "b": PATH}`); paths relative to the list's folder.
fn read_pairs(list: &Path) -> Result<Vec<(PathBuf, PathBuf)>> {
    let text = std::fs::read_to_string(list)
        .with_context(|| format!("{}: cannot read the pairs list", list.display()))?;
    let base = list.parent().unwrap_or(Path::new("."));
    let resolve = |p: &str| {
        let p = Path::new(p.trim());
        if p.is_absolute() {
            p.to_owned()
        } else {
            base.join(p)
        }
    };
    let jsonl = list
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("jsonl"))
        || text.trim_start().starts_with('{');
    let mut pairs = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let at = || format!("{}:{}", list.display(), n + 1);
        if jsonl {
            let v: serde_json::Value =
                serde_json::from_str(line).with_context(|| format!("{}: not JSON", at()))?;
            let field = |k: &str| {
                v.get(k)
                    .and_then(|x| x.as_str())
                    .map(str::to_owned)
                    .with_context(|| format!("{}: needs a string field \"{k}\"", at()))
            };
            pairs.push((resolve(&field("a")?), resolve(&field("b")?)));
        } else {
            let fields: Vec<String> = csv_fields(line);
            if fields.len() != 2 {
                bail!("{}: {} fields, expected two paths", at(), fields.len());
            }
            let (a, b) = (resolve(&fields[0]), resolve(&fields[1]));
            if pairs.is_empty() && n == first_row(&text) && !a.exists() && !b.exists() {
                continue; // a header
            }
            pairs.push((a, b));
        }
    }
    if pairs.is_empty() {
        bail!("{}: no pairs in the list", list.display());
    }
    Ok(pairs)
}

fn first_row(text: &str) -> usize {
    text.lines()
        .position(|l| !l.trim().is_empty() && !l.trim().starts_with('#'))
        .unwrap_or(0)
}

/// Splits one CSV row (RFC 4180 quotes).
fn csv_fields(line: &str) -> Vec<String> {
    let mut fields = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                chars.next();
                fields.last_mut().unwrap().push('"');
            }
            '"' => quoted = !quoted,
            ',' if !quoted => fields.push(String::new()),
            c => fields.last_mut().unwrap().push(c),
        }
    }
    fields.into_iter().map(|f| f.trim().to_owned()).collect()
}

/// One pair's line in `--pairs` output.
#[derive(Serialize)]
#[serde(untagged)]
enum PairLine<'a> {
    Ok {
        a: String,
        b: String,
        eigenvalues: &'a [f64],
        inputs: [&'a InputRecord; 2],
        model: &'a union::ModelInfo,
    },
    Failed {
        a: String,
        b: String,
        error: String,
    },
}

fn run_pairs(
    list: &Path,
    model: &union::UnionModel,
    options: &MeshOptions,
    args: &UnionArgs,
) -> Result<ExitCode> {
    let pairs = read_pairs(list)?;
    let mut sink = Sink::open(args.common.output.as_deref(), args.common.force)?;
    let recipe = model.contract().recipe;
    // Each distinct input once, in parallel.
    let mut unique: Vec<&PathBuf> = pairs.iter().flat_map(|(a, b)| [a, b]).collect();
    unique.sort();
    unique.dedup();
    let bar = progress_bar(unique.len(), "spectra", args.common.quiet);
    let loaded: HashMap<&PathBuf, Result<(union::Spectrum, InputRecord), String>> = unique
        .par_iter()
        .map(|&p| {
            let r = parts::load(p, &recipe, options).and_then(|(s, rec)| {
                model.check(&s)?;
                Ok((s, rec))
            });
            if let Err(e) = &r {
                bar.suspend(|| eprintln!("error: {}", crate::describe(e)));
            }
            bar.inc(1);
            (p, r.map_err(|e| crate::describe(&e)))
        })
        .collect();
    bar.finish_and_clear();

    let good: Vec<usize> = (0..pairs.len())
        .filter(|&i| loaded[&pairs[i].0].is_ok() && loaded[&pairs[i].1].is_ok())
        .collect();
    let spectrum_of = |p: &PathBuf| &loaded[p].as_ref().expect("checked above").0;
    let bar = progress_bar(good.len(), "unions", args.common.quiet);
    let mut unions: Vec<Vec<f64>> = Vec::with_capacity(good.len());
    // Groups of 16 chunks: rayon runs a group's chunks in parallel, the bar moves between groups.
    for group in good.chunks(16 * union::CHUNK) {
        let batch: Vec<(&union::Spectrum, &union::Spectrum)> = group
            .iter()
            .map(|&i| (spectrum_of(&pairs[i].0), spectrum_of(&pairs[i].1)))
            .collect();
        unions.extend(
            model
                .union_batch(&batch)?
                .into_iter()
                .map(|s| s.eigenvalues),
        );
        bar.inc(group.len() as u64);
    }
    bar.finish_and_clear();

    let mut out = String::new();
    let mut result = good.iter().zip(&unions);
    let mut next = result.next();
    let mut failed = 0;
    for (i, (a, b)) in pairs.iter().enumerate() {
        let (sa, sb) = (a.display().to_string(), b.display().to_string());
        let line = match next {
            Some((&j, eigenvalues)) if j == i => {
                next = result.next();
                let record = |p: &PathBuf| &loaded[p].as_ref().expect("a good pair").1;
                PairLine::Ok {
                    a: sa,
                    b: sb,
                    eigenvalues,
                    inputs: [record(a), record(b)],
                    model: model.info(),
                }
            }
            _ => {
                failed += 1;
                let error = [a, b]
                    .iter()
                    .find_map(|p| loaded[p].as_ref().err().cloned())
                    .unwrap_or_default();
                PairLine::Failed {
                    a: sa,
                    b: sb,
                    error,
                }
            }
        };
        out.push_str(&serde_json::to_string(&line)?);
        out.push('\n');
    }
    sink.write(&out)?;
    sink.finish()?;
    if failed > 0 {
        eprintln!("{failed} of {} pairs failed", pairs.len());
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::csv_fields;

    #[test]
    fn csv_rows_split_with_quotes() {
        assert_eq!(csv_fields("a.obj, b.obj"), ["a.obj", "b.obj"]);
        assert_eq!(
            csv_fields("\"x,1.obj\",\"y\"\"2.obj\""),
            ["x,1.obj", "y\"2.obj"]
        );
    }
}
