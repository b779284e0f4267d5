//! `specunion retrieve`: the indexed shapes nearest to a query, where the query is one shape
//! (plain ShapeDNA) or the union of two or more partial views folded by the union model.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, ValueEnum};
use pipeline::method::model_of;
use pipeline::query::{answer, single_recipe, units_warning, Answer, Ask};
use pipeline::{InputRecord, PartOptions, Route};
use retrieve::{Match, ShapeIndex, Signature};
use serde::Serialize;
use spectrum::Recipe;

use crate::common::{progress_bar, thread_pool, Common};
use crate::flags::{Format, ModelArgs};
use crate::lists::{self, Arity};
use crate::output::{describe_model, Sink};

#[derive(Args)]
pub struct RetrieveArgs {
    /// The query: one shape, or two or more partial views of one
    ///
    /// The query. One part (a mesh or a spectrum JSON file): its own spectrum. Two or more
    /// (partial views of one shape): their union, U(...U(U(λ1, λ2), λ3)..., λm), by the model.
    #[arg(
        required_unless_present = "queries",
        conflicts_with = "queries",
        value_name = "PART",
        verbatim_doc_comment
    )]
    parts: Vec<PathBuf>,
    /// Many queries from a CSV or JSONL list, one JSON line each
    ///
    /// Many queries: a CSV file (one query per row: one or more part paths; a header row is
    /// skipped) or JSONL ({"parts": [PATH, ...]} per line). Relative paths are relative to the
    /// list's folder. Writes one JSON line per query, in the list's order (`--format` json's object,
    /// or {"parts", "error"} for a query that failed); the others still finish.
    #[arg(long, value_name = "FILE", verbatim_doc_comment)]
    queries: Option<PathBuf>,
    /// The index file (`specunion index add`).
    #[arg(long, value_name = "DB")]
    db: PathBuf,
    /// How many matches.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..))]
    top: u32,
    /// The signature that compares spectra
    ///
    /// The signature. auto is relative (the query in the index's units), the best on the Table 4
    /// evaluation for complete shapes and for unions (python_train/RESULTS_retrieval.md), and log
    /// where the query's eigenvalues are more than 4× off its best match's (other units).
    #[arg(long, value_enum, default_value_t = SignatureArg::Auto, verbatim_doc_comment)]
    signature: SignatureArg,
    /// Eigenvalues compared (default: 20, the model's k, or all of a spectrum JSON's).
    #[arg(long, value_name = "N",
          value_parser = clap::value_parser!(u32).range(1..=retrieve::MAX_EIGENVALUES as i64))]
    eigenvalues: Option<u32>,
    /// The union model (two or more parts). By default the completion model folds them
    /// (`--route whole-body`): the index holds whole shapes, so the query is the whole shape the
    /// parts are views of. How often that finds the right person: python_train/RESULTS_world.md
    /// (retrieval from two views) and RESULTS_retrieval.md (the paper's Table 4 protocol).
    #[command(flatten)]
    model: ModelArgs,
    /// Compare a union query's eigenvalues with equal weights
    ///
    /// Compare a union query's eigenvalues with equal weights. By default, where the model gives the
    /// union a 90 % interval, each term of the log and relative signatures is divided by that
    /// eigenvalue's log-sd (its half-width / 1.645), so that the eigenvalues the model is least sure
    /// of count least (python_train/RESULTS_uncertainty.md: top-1 and top-5 at least as good).
    #[arg(long, verbatim_doc_comment)]
    unweighted: bool,
    /// Output format (--queries always writes JSONL).
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
    #[command(flatten)]
    common: Common,
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
enum SignatureArg {
    /// relative: the best signature on the Table 4 evaluation, for one shape and for a union.
    Auto,
    /// ShapeDNA: λ_i·A / i, Euclidean (LaPy's normalize_ev + reweight_ev).
    Area,
    /// λ_i / i, Euclidean: no area normalization (the query and the index share units).
    Raw,
    /// Scale-robust: the spread of ln(λ_query / λ_shape) once the best common scale is removed.
    Log,
    /// The root mean square of ln(λ_query / λ_shape), the scale kept (one unit for both).
    Relative,
}

/// The spectrum a query searches with, as written in JSON.
#[derive(Serialize)]
struct QueryRecord<'a> {
    /// `shape` (one part) or `union` (folded by the model).
    source: &'static str,
    label: String,
    eigenvalues: &'a [f64],
    #[serde(flatten)]
    recipe: Recipe,
    area: Option<f64>,
    parts: &'a [InputRecord],
    #[serde(skip_serializing_if = "Option::is_none")]
    model: Option<&'a union::ModelInfo>,
    /// A union query's 90 % interval (as `union` writes it).
    #[serde(flatten)]
    interval: Option<union::IntervalRecord>,
}

#[derive(Serialize)]
struct Output<'a> {
    query: QueryRecord<'a>,
    signature: Signature,
    /// Whether each eigenvalue's term was weighted by the query's 1 / log-sd.
    weighted: bool,
    /// Eigenvalues compared.
    compared: usize,
    /// Shapes compared with (one per content, with enough eigenvalues).
    searched: usize,
    matches: &'a [Match],
}

/// A query's JSON output.
fn output<'a>(
    answer: &'a Answer,
    records: &'a [InputRecord],
    model: Option<&'a union::UnionModel>,
) -> Output<'a> {
    Output {
        query: QueryRecord {
            source: if model.is_some() { "union" } else { "shape" },
            label: answer.query.label(),
            eigenvalues: &answer.query.eigenvalues,
            recipe: answer.query.recipe,
            area: answer.area,
            parts: records,
            model: model.map(|m| model_of(&answer.query, m)),
            interval: answer
                .query
                .interval
                .as_ref()
                .map(|x| x.record(&answer.query.eigenvalues)),
        },
        signature: answer.found.signature,
        weighted: answer.weighted,
        compared: answer.compared,
        searched: answer.found.searched,
        matches: &answer.found.matches,
    }
}

pub fn run(args: RetrieveArgs) -> Result<ExitCode> {
    // The index first: a bad file fails before any spectrum is computed.
    let mut index = ShapeIndex::open(&args.db)?;
    let pool = thread_pool(args.common.jobs)?;
    let options = args.common.part_options();
    let wanted = args.eigenvalues.map(|n| n as usize);
    let signature = match args.signature {
        SignatureArg::Log => Signature::Log,
        SignatureArg::Area => Signature::Area,
        SignatureArg::Raw => Signature::Raw,
        SignatureArg::Auto | SignatureArg::Relative => Signature::Relative,
    };
    if let Some(list) = &args.queries {
        return run_queries(list, &mut index, &pool, &options, wanted, signature, &args);
    }

    let model = args.model.completion(&args.parts, args.common.quiet)?;
    let recipe = match &model {
        None => single_recipe(wanted),
        Some(m) => m.contract().recipe,
    };
    let (spectra, records) = pipeline::parts::load_all(&pool, &args.parts, &recipe, &options)?;
    let answered = pool.install(|| {
        answer(
            &mut index,
            model.as_ref(),
            &spectra,
            &records,
            &ask(&args, wanted, signature),
        )
    })?;
    if !args.common.quiet {
        for line in answered
            .notes
            .iter()
            .cloned()
            .chain(units_warning(&answered))
        {
            eprintln!("{line}");
        }
    }
    let found = &answered.found;
    let (query, n) = (&answered.query, answered.compared);

    let mut sink = Sink::open(args.common.output.as_deref(), args.common.force)?;
    let text = match args.format {
        Format::Json => {
            serde_json::to_string_pretty(&output(&answered, &records, model.as_ref()))? + "\n"
        }
        Format::Text => {
            let mut out = format!(
                "query: {}{}\n  {} eigenvalues compared, signature {}{}, {} shapes searched\n",
                query.label(),
                model
                    .as_ref()
                    .map(|m| format!("\n  model: {}", describe_model(model_of(&query, m))))
                    .unwrap_or_default(),
                n,
                found.signature.name(),
                if answered.weighted {
                    " (each eigenvalue by the query's 1 / log-sd)"
                } else {
                    ""
                },
                found.searched
            );
            out.push_str(&format!(
                "{:>5}  {:>12}  {:>8}  {:>6}  {:<16}  path\n",
                "rank", "distance", "margin", "id", "label"
            ));
            for m in &found.matches {
                out.push_str(&format!(
                    "{:>5}  {:>12.6e}  {:>8}  {:>6}  {:<16}  {}\n",
                    m.rank,
                    m.distance,
                    m.margin
                        .map(|x| format!("{:.1} %", 100.0 * x))
                        .unwrap_or_else(|| "-".into()),
                    m.shape.id,
                    m.shape.data.label.as_deref().unwrap_or("-"),
                    m.shape.data.path
                ));
            }
            out
        }
    };
    sink.write(&text)?;
    sink.finish()?;
    Ok(ExitCode::SUCCESS)
}

/// A failed query's line in `--queries` output.
#[derive(Serialize)]
struct FailedLine {
    parts: Vec<String>,
    error: String,
}

/// `--queries`: every distinct part loaded once (in parallel), then each query answered in the
/// list's order; a query whose part or search fails gets an error line and the rest go on.
fn run_queries(
    list: &Path,
    index: &mut ShapeIndex,
    pool: &rayon::ThreadPool,
    options: &PartOptions,
    wanted: Option<usize>,
    signature: Signature,
    args: &RetrieveArgs,
) -> Result<ExitCode> {
    let queries = lists::read_groups(list, "query list", Arity::AtLeast(1))?;
    let mut sink = Sink::open(args.common.output.as_deref(), args.common.force)?;
    let model = match queries.iter().any(|q| q.len() > 1) {
        true => Some(args.model.load(Route::WholeBody, args.common.quiet)?),
        false => None,
    };
    // A part's spectrum by the recipe of the queries it is in: one part alone, or the model's.
    let recipe_of = |q: &[PathBuf]| match (&model, q.len()) {
        (Some(m), n) if n > 1 => m.contract().recipe,
        _ => single_recipe(wanted),
    };
    let needed: Vec<(&PathBuf, Recipe)> = pipeline::batch::distinct(
        queries
            .iter()
            .flat_map(|q| q.iter().map(move |p| (p, recipe_of(q)))),
    );
    let bar = progress_bar(needed.len(), "spectra", args.common.quiet);
    let loaded: Vec<Result<(union::TracedSpectrum, InputRecord), String>> = pipeline::batch::each(
        pool,
        &needed,
        |(p, recipe)| pipeline::parts::load(p, recipe, options),
        |_, r| {
            if let Err(e) = r {
                bar.suspend(|| eprintln!("error: {}", crate::describe(e)));
            }
            bar.inc(1);
        },
    )
    .into_iter()
    .map(|r| r.map_err(|e| crate::describe(&e)))
    .collect();
    bar.finish_and_clear();
    let by_key: HashMap<(&PathBuf, Recipe), &Result<(union::TracedSpectrum, InputRecord), String>> =
        needed.iter().copied().zip(loaded.iter()).collect();

    let bar = progress_bar(queries.len(), "queries", args.common.quiet);
    let mut failed = 0;
    for q in &queries {
        let recipe = recipe_of(q);
        let parts: Result<Vec<&(union::TracedSpectrum, InputRecord)>, String> = q
            .iter()
            .map(|p| by_key[&(p, recipe)].as_ref().map_err(Clone::clone))
            .collect();
        // A part that failed to load was reported as it failed; the query's line repeats it.
        let reported = parts.is_err();
        let result = parts.and_then(|parts| {
            let spectra: Vec<union::TracedSpectrum> =
                parts.iter().map(|(s, _)| s.clone()).collect();
            let records: Vec<InputRecord> = parts.iter().map(|(_, r)| r.clone()).collect();
            let model = model.as_ref().filter(|_| q.len() > 1);
            pool.install(|| {
                answer(
                    index,
                    model,
                    &spectra,
                    &records,
                    &ask(args, wanted, signature),
                )
            })
            .and_then(|a| {
                if !args.common.quiet {
                    for line in &a.notes {
                        bar.suspend(|| eprintln!("{line}"));
                    }
                }
                Ok(serde_json::to_string(&output(&a, &records, model))?)
            })
            .map_err(|e| crate::describe(&e))
        });
        let line = match result {
            Ok(line) => line,
            Err(error) => {
                failed += 1;
                if !reported {
                    bar.suspend(|| eprintln!("error: {error}"));
                }
                serde_json::to_string(&FailedLine {
                    parts: q.iter().map(|p| p.display().to_string()).collect(),
                    error,
                })?
            }
        };
        bar.suspend(|| sink.write(&(line + "\n")))?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    sink.finish()?;
    if failed > 0 {
        eprintln!("{failed} of {} queries failed", queries.len());
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// How to search, by the flags.
fn ask(args: &RetrieveArgs, wanted: Option<usize>, signature: Signature) -> Ask {
    Ask {
        wanted,
        signature,
        auto: args.signature == SignatureArg::Auto,
        top: args.top as usize,
        weighted: !args.unweighted,
    }
}
