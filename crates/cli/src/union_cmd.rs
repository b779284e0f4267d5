//! `specunion union`: the spectrum of the union of two shapes, or of many pairs from a list.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, ValueEnum};
use rayon::prelude::*;
use serde::Serialize;

use crate::common::{progress_bar, thread_pool, Common};
use crate::lists::{self, Arity};
use crate::output::{interval_lines, numbers, warn_novel, Sink};
use crate::parts::{self, InputRecord, MeshOptions};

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
    model: parts::ModelArgs,
    /// How the union is predicted
    ///
    /// How the union is predicted: `model` (the union model, the paper's method), `template`
    /// (localize each part on the embedded template body, cut the union of their regions out of it,
    /// scale that region's spectrum to the parts' size: better on unions unlike the training set's,
    /// wrong on whole-body unions), or `hybrid` (where the model's union is closed, i.e. the whole
    /// body, the geometric mean of it and the whole template scaled to the parts' size; the template
    /// elsewhere). Errors on the union report's test rows: python_train/RESULTS_template.md.
    #[arg(long, value_enum, default_value_t = Method::Model, verbatim_doc_comment)]
    method: Method,
    /// Output format (--pairs always writes JSONL).
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
    #[command(flatten)]
    common: Common,
}

#[derive(Clone, Copy, PartialEq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    Model,
    Template,
    Hybrid,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Model => "model",
            Method::Template => "template",
            Method::Hybrid => "hybrid",
        }
    }
}

/// The union's eigenvalues by `method`, given the model's union `model_union` of `parts`, and the
/// method that gave them (`hybrid` gives `template` where the model's union is open).
pub fn predict(
    method: Method,
    template: Option<&localize::LocalizationModel>,
    parts: &[&union::Spectrum],
    model_union: Vec<f64>,
) -> Result<(Vec<f64>, Method)> {
    if method == Method::Model {
        return Ok((model_union, Method::Model));
    }
    let template = template.expect("loaded for template and hybrid");
    let placed = parts
        .iter()
        .map(|p| localize::place_part(template, &p.eigenvalues, &p.label()))
        .collect::<Result<Vec<_>, _>>()?;
    let placed: Vec<&localize::PlacedPart> = placed.iter().collect();
    Ok(through_template(method, template, &placed, model_union)?)
}

/// `template` or `hybrid` from the parts placed on the template: the union of their regions, or
/// (`hybrid`, where the model's union is closed) the blend of the model's union with the whole
/// template.
fn through_template(
    method: Method,
    template: &localize::LocalizationModel,
    placed: &[&localize::PlacedPart],
    model_union: Vec<f64>,
) -> Result<(Vec<f64>, Method), localize::LocalizeError> {
    if method == Method::Hybrid && localize::through_template::prefer_model(&model_union) {
        let whole = localize::whole_of_placed(template, placed)?;
        return Ok((
            localize::blend_closed(&model_union, &whole.eigenvalues),
            Method::Hybrid,
        ));
    }
    let union = localize::union_of_placed(template, placed)?;
    Ok((union.eigenvalues, Method::Template))
}

/// The embedded localization model when `method` needs it, checked against the union model's
/// recipe.
pub fn template_model(
    method: Method,
    model: &union::UnionModel,
) -> Result<Option<localize::LocalizationModel>> {
    if method == Method::Model {
        return Ok(None);
    }
    let t = localize::LocalizationModel::embedded()?;
    let (want, have) = (model.contract().recipe, t.info().recipe);
    anyhow::ensure!(
        want.k == have.k && want.bc == have.bc && want.mass == have.mass,
        "--method {}: the localization model's recipe (k = {}, {}, {}) is not the union model's \
         (k = {}, {}, {})",
        method.name(),
        have.k,
        have.bc.name(),
        have.mass.name(),
        want.k,
        want.bc.name(),
        want.mass.name()
    );
    Ok(Some(t))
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

/// The two models of a gate, as written in JSON.
#[derive(Serialize)]
pub struct Gate<'a> {
    /// The rule, in words.
    rule: String,
    general: &'a union::ModelInfo,
    whole_body: &'a union::ModelInfo,
}

/// When the gate takes the whole-body model's union (`UnionModel::with_whole_body`).
fn gate_rule() -> String {
    format!(
        "the general model's union is closed (λ1 < {} λ2)",
        spectrum::CLOSED_RATIO
    )
}

impl<'a> Gate<'a> {
    /// `model`'s gate, if it has one.
    pub fn of(model: &'a union::UnionModel) -> Option<Self> {
        model.whole_body().map(|w| Gate {
            rule: format!("the whole-body model where {}", gate_rule()),
            general: model.info(),
            whole_body: w.info(),
        })
    }

    /// The text output's line for `model`'s gate (empty without one): which of its two models
    /// gave `u`, and why.
    pub fn line(model: &'a union::UnionModel, u: &union::Spectrum) -> String {
        let Some(gate) = Self::of(model) else {
            return String::new();
        };
        let whole_body = u
            .model()
            .is_some_and(|m| m.unions == union::Unions::WholeBody);
        if whole_body {
            format!(
                "  gate: {} (the whole-body model) answered, as {}; the general model ({}) \
                 answers elsewhere\n",
                gate.whole_body.source,
                gate_rule(),
                gate.general.source
            )
        } else {
            format!(
                "  gate: {} (the general model) answered; the whole-body model ({}) answers where \
                 {}\n",
                gate.general.source,
                gate.whole_body.source,
                gate_rule()
            )
        }
    }
}

/// The model that gave `u` (behind a gate, the one it chose), or `model` itself for a spectrum
/// no model made.
pub fn model_of<'a>(u: &'a union::Spectrum, model: &'a union::UnionModel) -> &'a union::ModelInfo {
    u.model().unwrap_or(model.info())
}

/// Refuses `--route` with a method that does not take it: `template` uses no union model for the
/// union's eigenvalues, `hybrid` the general model alone ([`for_method`]).
pub fn check_route(method: Method, model: &parts::ModelArgs) -> Result<()> {
    match (method, model.route()) {
        (Method::Template, Some(route)) => crate::usage!(
            "--method template does not use the union model, so --route {} has no effect; drop \
             --route, or use --method model",
            route.name()
        ),
        (Method::Hybrid, Some(route)) if route != parts::RouteArg::General => crate::usage!(
            "--method hybrid blends the general model's union (as measured in its report), not \
             --route {}'s; drop --route, or use --method model",
            route.name()
        ),
        _ => Ok(()),
    }
}

/// The union model `method` takes: `model` for the model route; its general model alone for the
/// template and hybrid routes (their report, RESULTS_template.md, measured them on it).
pub fn for_method(model: union::UnionModel, method: Method) -> union::UnionModel {
    match method {
        Method::Model => model,
        Method::Template | Method::Hybrid => model.general(),
    }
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
    check_route(args.method, &args.model)?;
    let pool = thread_pool(args.common.jobs)?;
    let model = for_method(
        parts::model(&args.model, parts::RouteArg::Gate, args.common.quiet)?,
        args.method,
    );
    let options = args.common.mesh_options();
    if let Some(list) = &args.pairs {
        return pool.install(|| run_pairs(list, &model, &options, &args));
    }
    let recipe = model.contract().recipe;
    let (spectra, records) = parts::load_all(&pool, &args.inputs, &recipe, &options)?;
    // A spectrum of more eigenvalues of the same operator is taken by its first k.
    let spectra: Vec<union::Spectrum> = spectra.into_iter().map(|s| model.conform(s)).collect();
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
    let template = template_model(args.method, &model)?;
    let (eigenvalues, method) = predict(
        args.method,
        template.as_ref(),
        &[&a, &b],
        u.eigenvalues.clone(),
    )?;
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
    Ok(ExitCode::SUCCESS)
}

/// `u`'s interval where the reported eigenvalues are the model's own (`method` model): the
/// template and hybrid routes change them, and no interval was calibrated for that.
pub fn interval_of(u: &union::Spectrum, method: Method) -> Option<&union::Interval> {
    (method == Method::Model)
        .then_some(u.interval.as_ref())
        .flatten()
}

/// One line naming a model: source, version, variant, training hash, engine, and a placeholder
/// mark.
pub fn describe_model(info: &union::ModelInfo) -> String {
    let hash: String = info.train_hash.chars().take(12).collect();
    format!(
        "{} (version {}, variant {}, {}, {} engine){}",
        info.source,
        info.version,
        info.variant,
        match info.unions {
            union::Unions::Any => format!("trained on the unions of training data {hash}"),
            union::Unions::WholeBody => {
                format!("predicts the whole body of its parts; training data {hash}")
            }
        },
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
    model: &union::UnionModel,
    options: &MeshOptions,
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
    let mut unique: Vec<&PathBuf> = pairs.iter().flat_map(|(a, b)| [a, b]).collect();
    unique.sort();
    unique.dedup();
    let bar = progress_bar(unique.len(), "spectra", args.common.quiet);
    let loaded: HashMap<&PathBuf, Result<(union::Spectrum, InputRecord), String>> = unique
        .par_iter()
        .map(|&p| {
            let r = parts::load(p, &recipe, options).and_then(|(s, rec)| {
                let s = model.conform(s);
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
    let mut unions: Vec<union::Spectrum> = Vec::with_capacity(good.len());
    // Groups of 16 chunks: rayon runs a group's chunks in parallel, the bar moves between groups.
    for group in good.chunks(16 * union::CHUNK) {
        let batch: Vec<(&union::Spectrum, &union::Spectrum)> = group
            .iter()
            .map(|&i| (spectrum_of(&pairs[i].0), spectrum_of(&pairs[i].1)))
            .collect();
        unions.extend(model.union_batch(&batch)?);
        bar.inc(group.len() as u64);
    }
    bar.finish_and_clear();
    let template = template_model(args.method, model)?;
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
            through_template(args.method, template, &[a, b], u.eigenvalues.clone())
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
