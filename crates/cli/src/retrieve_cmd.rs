//! `specunion retrieve`: the indexed shapes nearest to a query, where the query is one shape
//! (plain ShapeDNA) or the union of two or more partial views folded by the union model.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use retrieve::{Match, Query, ShapeIndex, Signature};
use serde::Serialize;
use spectrum::Recipe;

use crate::common::{thread_pool, Common};
use crate::output::Sink;
use crate::parts::{self, InputRecord};
use crate::union_cmd::{describe_model, Format};

#[derive(Args)]
pub struct RetrieveArgs {
    /// The query. One part (a mesh or a spectrum JSON file): its own spectrum. Two or more
    /// (partial views of one shape): their union, U(...U(U(λ1, λ2), λ3)..., λm), by the model.
    #[arg(required = true, value_name = "PART")]
    parts: Vec<PathBuf>,
    /// The index file (`specunion index add`).
    #[arg(long, value_name = "DB")]
    db: PathBuf,
    /// How many matches.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..))]
    top: u32,
    /// The signature. auto is raw (the query in the index's units), the best of the three on the
    /// Table 4 evaluation for complete shapes and for unions (python_train/RESULTS_retrieval.md);
    /// area or log when the units differ.
    #[arg(long, value_enum, default_value_t = SignatureArg::Auto)]
    signature: SignatureArg,
    /// Eigenvalues compared (default: 20, the model's k, or all of a spectrum JSON's).
    #[arg(long, value_name = "N",
          value_parser = clap::value_parser!(u32).range(1..=retrieve::MAX_EIGENVALUES as i64))]
    eigenvalues: Option<u32>,
    /// The union model (two or more parts).
    #[command(flatten)]
    model: parts::ModelArgs,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
    #[command(flatten)]
    common: Common,
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
enum SignatureArg {
    /// raw: the best signature on the Table 4 evaluation, for one shape and for a union.
    Auto,
    /// ShapeDNA: λ_i·A / i, Euclidean (LaPy's normalize_ev + reweight_ev).
    Area,
    /// λ_i / i, Euclidean: no area normalization (the query and the index share units).
    Raw,
    /// Scale-robust: the spread of ln(λ_query / λ_shape) once the best common scale is removed.
    Log,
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
}

#[derive(Serialize)]
struct Output<'a> {
    query: QueryRecord<'a>,
    signature: Signature,
    /// Eigenvalues compared.
    compared: usize,
    /// Shapes compared with (one per content, with enough eigenvalues).
    searched: usize,
    matches: &'a [Match],
}

pub fn run(args: RetrieveArgs) -> Result<ExitCode> {
    // The index first: a bad file fails before any spectrum is computed.
    let mut index = ShapeIndex::open(&args.db)?;
    let pool = thread_pool(args.common.jobs)?;
    let options = args.common.mesh_options();
    let wanted = args.eigenvalues.map(|n| n as usize);

    let mut model = None;
    let recipe = if args.parts.len() == 1 {
        Recipe {
            k: wanted.unwrap_or(retrieve::DEFAULT_WIDTH),
            ..Recipe::default()
        }
    } else {
        let m = parts::model(&args.model, args.common.quiet)?;
        let r = m.contract().recipe;
        model = Some(m);
        r
    };
    let (spectra, records) = parts::load_all(&pool, &args.parts, &recipe, &options)?;
    let (query, area) = match &model {
        None => {
            let area = records[0].area;
            (spectra[0].clone(), area)
        }
        Some(m) => {
            let chain = pool.install(|| union::chain(m, &spectra, union::Order::Given))?;
            (chain.union, None)
        }
    };
    let n = wanted.unwrap_or(query.eigenvalues.len());
    if n > query.eigenvalues.len() {
        bail!(
            "--eigenvalues {n}: the query has only {} ({})",
            query.eigenvalues.len(),
            query.label()
        );
    }
    let signature = match args.signature {
        SignatureArg::Log => Signature::Log,
        SignatureArg::Area => Signature::Area,
        SignatureArg::Auto | SignatureArg::Raw => Signature::Raw,
    };
    let found = index.search(
        &Query {
            eigenvalues: &query.eigenvalues[..n],
            recipe: query.recipe,
            area,
            signature,
        },
        args.top as usize,
    )?;

    let mut sink = Sink::open(args.common.output.as_deref(), args.common.force)?;
    let text = match args.format {
        Format::Json => {
            let record = Output {
                query: QueryRecord {
                    source: if model.is_some() { "union" } else { "shape" },
                    label: query.label(),
                    eigenvalues: &query.eigenvalues,
                    recipe: query.recipe,
                    area,
                    parts: &records,
                    model: model.as_ref().map(|m| m.info()),
                },
                signature,
                compared: n,
                searched: found.searched,
                matches: &found.matches,
            };
            serde_json::to_string_pretty(&record)? + "\n"
        }
        Format::Text => {
            let mut out = format!(
                "query: {}{}\n  {} eigenvalues compared, signature {}, {} shapes searched\n",
                query.label(),
                model
                    .as_ref()
                    .map(|m| format!("\n  model: {}", describe_model(m.info())))
                    .unwrap_or_default(),
                n,
                signature.name(),
                found.searched
            );
            out.push_str(&format!(
                "{:>5}  {:>12}  {:>6}  {:<16}  path\n",
                "rank", "distance", "id", "label"
            ));
            for m in &found.matches {
                out.push_str(&format!(
                    "{:>5}  {:>12.6e}  {:>6}  {:<16}  {}\n",
                    m.rank,
                    m.distance,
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
