//! `specunion union`: the spectrum of the union of two shapes, or of many pairs from a list.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;
use pipeline::method::{interval_of, model_of, predict, through_template};
use pipeline::{InputRecord, Method, PartOptions, Route};
use rayon::prelude::*;
use serde::Serialize;

use crate::common::{progress_bar, thread_pool, Common};
use crate::flags::{check_route, Format, MethodArg, ModelArgs, PlotArgs};
use crate::lists::{self, Arity};
use crate::output::{describe_model, interval_lines, numbers, warn_novel, Gate, Sink};

#[derive(Args)]
pub struct UnionArgs {
    /// Two inputs A B: meshes or spectrum JSON files (or one file of both)
    ///
    /// Two inputs A B, each a mesh (its spectrum is computed with the model's recipe) or a
    /// spectrum JSON file written by `specunion spectrum --format json`; or one JSON file holding
    /// both (`specunion spectrum --format json A B > ab.json`). Three or more parts: `chain`.
    #[arg(num_args = 1.., value_name = "A B", required_unless_present = "pairs", conflicts_with = "pairs", verbatim_doc_comment)]
    inputs: Vec<PathBuf>,
    /// Many pairs from a CSV or JSONL list, one JSON line each
    ///
    /// Many pairs: a CSV file (two columns of paths; a header row is skipped) or JSONL
    /// ({"a": PATH, "b": PATH} per line). Relative paths are relative to the list's folder.
    /// Writes one JSON line per pair, in the list's order.
    #[arg(long, value_name = "FILE", verbatim_doc_comment)]
    pairs: Option<PathBuf>,
    #[command(flatten)]
    model: ModelArgs,
    /// How the union is predicted
    ///
    /// How the union is predicted: `model` (the union model, the paper's method), `template`
    /// (localize each part on the embedded template body, cut the union of their regions out of it,
    /// scale that region's spectrum to the parts' size: better on unions unlike the training set's,
    /// wrong on whole-body unions), or `hybrid` (where the model's union is closed, i.e. the whole
    /// body, the geometric mean of it and the whole template scaled to the parts' size; the template
    /// elsewhere). Errors on the union report's test rows: python_train/RESULTS_template.md.
    #[arg(long, value_enum, default_value_t = MethodArg::Model, verbatim_doc_comment)]
    method: MethodArg,
    /// Output format (--pairs always writes JSONL).
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
    #[command(flatten)]
    plot: PlotArgs,
    /// With --plot: the true union (a mesh or a spectrum JSON file) beside the prediction
    #[arg(long, value_name = "FILE", requires = "plot", conflicts_with = "pairs")]
    truth: Option<PathBuf>,
    #[command(flatten)]
    common: Common,
}

/// One union as written in JSON.
#[derive(Serialize)]
struct Record<'a> {
    eigenvalues: &'a [f64],
    k: usize,
    /// What gave the eigenvalues (`model`, `template`, or `hybrid`: its blend of the model with the
    /// whole template, for a union the model predicts closed).
    method: Method,
    inputs: [&'a InputRecord; 2],
    /// The model that gave the union (behind the gate, the one it chose).
    model: &'a union::ModelInfo,
    #[serde(skip_serializing_if = "Option::is_none")]
    gate: Option<Gate<'a>>,
    /// The 90 % interval (`lower`, `upper`, `log_sd`, `coverage`, `spread`, `novelty`), when the
    /// model has a spread head and the method is `model`.
    #[serde(flatten)]
    interval: Option<union::IntervalRecord>,
}

pub fn run(args: UnionArgs) -> Result<ExitCode> {
    if args.inputs.len() > 2 {
        crate::usage!(
            "union takes two inputs, got {}; for the union of three or more parts use \
             `specunion chain {}`",
            args.inputs.len(),
            args.inputs
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    let method = Method::from(args.method);
    check_route(method, &args.model)?;
    if args.pairs.is_some() && args.plot.plot.is_some() {
        crate::usage!("--plot draws one union; drop it with --pairs");
    }
    args.plot.check(args.common.force)?;
    let pool = thread_pool(args.common.jobs)?;
    let model = method.model_for(args.model.load(Route::Gate, args.common.quiet)?);
    let options = args.common.part_options();
    if let Some(list) = &args.pairs {
        return pool.install(|| run_pairs(list, &pool, &model, method, &options, &args));
    }
    let recipe = model.contract().recipe;
    let (spectra, records) = pipeline::parts::load_all(&pool, &args.inputs, &recipe, &options)?;
    // A spectrum of more eigenvalues of the same operator is taken by its first k.
    let spectra: Vec<union::TracedSpectrum> =
        spectra.into_iter().map(|s| model.conform(s)).collect();
    if spectra.len() != 2 {
        crate::usage!(
            "union takes two spectra, {} gave {}{}",
            args.inputs
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" and "),
            spectra.len(),
            if spectra.len() > 2 {
                "; for three or more parts use `specunion chain`"
            } else {
                ""
            }
        );
    }
    let [a, b] = <[_; 2]>::try_from(spectra).expect("two spectra");
    let [ra, rb] = <[_; 2]>::try_from(records).expect("two records");
    let u = model.union(&a, &b)?;
    let template = method.template(&model)?;
    let (eigenvalues, method) =
        predict(method, template.as_ref(), &[&a, &b], u.eigenvalues.clone())?;
    let interval = interval_of(&u, method);
    warn_novel(interval, &u.label(), args.common.quiet);
    let mut sink = Sink::open(args.common.output.as_deref(), args.common.force)?;
    let text = match args.format {
        Format::Json => {
            let record = Record {
                eigenvalues: &eigenvalues,
                k: u.recipe.k,
                method,
                inputs: [&ra, &rb],
                model: model_of(&u, &model),
                gate: Gate::of(&model),
                interval: interval.map(|x| x.record(&eigenvalues)),
            };
            serde_json::to_string_pretty(&record)? + "\n"
        }
        Format::Text => format!(
            "{}\n  model: {}\n{}  method: {}\n  λ (k = {}, {}, {}, {}):{}{}\n",
            u.label(),
            describe_model(model_of(&u, &model)),
            Gate::line(&model, &u),
            method.name(),
            u.recipe.k,
            u.recipe.bc.name(),
            u.recipe.mass.name(),
            u.recipe.laplacian.name(),
            numbers(&eigenvalues, None),
            interval.map(interval_lines).unwrap_or_default()
        ),
    };
    sink.write(&text)?;
    sink.finish()?;
    if args.plot.plot.is_some() {
        let curves = crate::plot::union_curves(
            &[ra, rb],
            &u.label(),
            &eigenvalues,
            interval,
            args.truth.as_deref(),
            &model,
            &options,
        )?;
        args.plot
            .draw(&format!("union ({})", method.name()), &curves)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// One pair's line in `--pairs` output.
#[derive(Serialize)]
#[serde(untagged)]
enum PairLine<'a> {
    Ok {
        a: String,
        b: String,
        eigenvalues: &'a [f64],
        method: Method,
        inputs: [&'a InputRecord; 2],
        model: &'a union::ModelInfo,
        #[serde(flatten)]
        interval: Option<union::IntervalRecord>,
    },
    Failed {
        a: String,
        b: String,
        error: String,
    },
}

fn run_pairs(
    list: &Path,
    pool: &rayon::ThreadPool,
    model: &union::UnionModel,
    method: Method,
    options: &PartOptions,
    args: &UnionArgs,
) -> Result<ExitCode> {
    let pairs: Vec<(PathBuf, PathBuf)> = lists::read_groups(list, "pairs list", Arity::Exactly(2))?
        .into_iter()
        .map(|mut g| {
            let b = g.pop().expect("two paths");
            (g.pop().expect("two paths"), b)
        })
        .collect();
    let mut sink = Sink::open(args.common.output.as_deref(), args.common.force)?;
    let recipe = model.contract().recipe;
    // Each distinct input once, in parallel.
    let unique = pipeline::batch::distinct(pairs.iter().flat_map(|(a, b)| [a, b]));
    let bar = progress_bar(unique.len(), "spectra", args.common.quiet);
    let results = pipeline::batch::each(
        pool,
        &unique,
        |&p| {
            pipeline::parts::load(p, &recipe, options).and_then(|(s, rec)| {
                let s = model.conform(s);
                model.check(&s)?;
                Ok((s, rec))
            })
        },
        |_, r| {
            if let Err(e) = r {
                bar.suspend(|| eprintln!("error: {}", crate::describe(e)));
            }
            bar.inc(1);
        },
    );
    bar.finish_and_clear();
    let loaded: HashMap<&PathBuf, Result<(union::TracedSpectrum, InputRecord), String>> = unique
        .iter()
        .copied()
        .zip(
            results
                .into_iter()
                .map(|r| r.map_err(|e| crate::describe(&e))),
        )
        .collect();

    let good: Vec<usize> = (0..pairs.len())
        .filter(|&i| loaded[&pairs[i].0].is_ok() && loaded[&pairs[i].1].is_ok())
        .collect();
    let spectrum_of = |p: &PathBuf| &loaded[p].as_ref().expect("checked above").0;
    let bar = progress_bar(good.len(), "unions", args.common.quiet);
    let mut unions: Vec<union::TracedSpectrum> = Vec::with_capacity(good.len());
    // Groups of 16 chunks: rayon runs a group's chunks in parallel, the bar moves between groups.
    for group in good.chunks(16 * union::CHUNK) {
        let batch: Vec<(&union::TracedSpectrum, &union::TracedSpectrum)> = group
            .iter()
            .map(|&i| (spectrum_of(&pairs[i].0), spectrum_of(&pairs[i].1)))
            .collect();
        unions.extend(model.union_batch(&batch)?);
        bar.inc(group.len() as u64);
    }
    bar.finish_and_clear();
    let template = method.template(model)?;
    // The template route where the method asks for it, each part placed once; a failure fails its
    // pairs only.
    let placed: HashMap<&PathBuf, Result<localize::PlacedPart, String>> = match &template {
        Some(t) => {
            let mut needed: Vec<&PathBuf> = good
                .iter()
                .flat_map(|&i| [&pairs[i].0, &pairs[i].1])
                .collect();
            needed.sort();
            needed.dedup();
            needed
                .par_iter()
                .map(|&p| {
                    let s = spectrum_of(p);
                    let placed = localize::place_part(t, &s.eigenvalues, &s.label());
                    (p, placed.map_err(|e| e.to_string()))
                })
                .collect()
        }
        None => HashMap::new(),
    };
    let predicted: Vec<Result<(Vec<f64>, Method), String>> = good
        .par_iter()
        .zip(&unions)
        .map(|(&i, u)| {
            let Some(template) = &template else {
                return Ok((u.eigenvalues.clone(), Method::Model));
            };
            let a = placed[&pairs[i].0].as_ref().map_err(Clone::clone)?;
            let b = placed[&pairs[i].1].as_ref().map_err(Clone::clone)?;
            through_template(method, template, &[a, b], u.eigenvalues.clone())
                .map_err(|e| e.to_string())
        })
        .collect();

    let mut out = String::new();
    let mut result = good.iter().zip(predicted.iter().zip(&unions));
    let mut next = result.next();
    let (mut failed, mut novel) = (0, 0);
    for (i, (a, b)) in pairs.iter().enumerate() {
        let (sa, sb) = (a.display().to_string(), b.display().to_string());
        let line = match next {
            Some((&j, (Ok((eigenvalues, method)), u))) if j == i => {
                next = result.next();
                let record = |p: &PathBuf| &loaded[p].as_ref().expect("a good pair").1;
                let interval = interval_of(u, *method);
                novel += usize::from(interval.is_some_and(|x| x.beyond_training()));
                PairLine::Ok {
                    a: sa,
                    b: sb,
                    eigenvalues,
                    method: *method,
                    inputs: [record(a), record(b)],
                    model: model_of(u, model),
                    interval: interval.map(|x| x.record(eigenvalues)),
                }
            }
            Some((&j, (Err(e), _))) if j == i => {
                next = result.next();
                failed += 1;
                PairLine::Failed {
                    a: sa,
                    b: sb,
                    error: e.clone(),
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
    if novel > 0 && !args.common.quiet {
        eprintln!(
            "warning: {novel} of {} unions look like nothing the model was trained on (novelty \
             above 1: their lines' `novelty`); their intervals were calibrated on parts that did",
            pairs.len()
        );
    }
    if failed > 0 {
        eprintln!("{failed} of {} pairs failed", pairs.len());
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
