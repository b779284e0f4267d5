//! `specunion chain`: the union of two or more parts, folded left (the paper's eq. 5).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;
use serde::Serialize;

use pipeline::method::{interval_of, model_of, predict};
use pipeline::{InputRecord, Method, Route};

use crate::common::{thread_pool, Common};
use crate::flags::{check_route, Format, MethodArg, ModelArgs, OrderArg, PlotArgs};
use crate::output::{describe_model, interval_lines, numbers, warn_novel, Gate, Sink};

#[derive(Args)]
pub struct ChainArgs {
    /// Two or more parts: meshes or spectrum JSON files
    ///
    /// Two or more parts, each a mesh or a spectrum JSON file (`specunion spectrum --format json`;
    /// a file holding an array of spectra gives each of them).
    #[arg(num_args = 1.., required = true, value_name = "PART", verbatim_doc_comment)]
    parts: Vec<PathBuf>,
    /// Folding order: as given, or the largest part first
    ///
    /// Folding order: as given, or the largest part first (area from Weyl's law on its spectrum).
    #[arg(long, value_enum, default_value_t = OrderArg::Given, verbatim_doc_comment)]
    order: OrderArg,
    /// Print every intermediate union (text); JSON always has them under `steps`.
    #[arg(short, long)]
    verbose: bool,
    #[command(flatten)]
    model: ModelArgs,
    /// How the union is predicted
    ///
    /// How the union is predicted, as `union --method`: `model` folds the parts with the union
    /// model; `template` takes the union of all the parts' regions on the template at once (no
    /// folding); `hybrid` blends the model's fold with the whole template where the fold is closed.
    #[arg(long, value_enum, default_value_t = MethodArg::Model, verbatim_doc_comment)]
    method: MethodArg,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
    #[command(flatten)]
    plot: PlotArgs,
    /// With --plot: the true union (a mesh or a spectrum JSON file) beside the prediction
    #[arg(long, value_name = "FILE", requires = "plot")]
    truth: Option<PathBuf>,
    #[command(flatten)]
    common: Common,
}

#[derive(Serialize)]
struct Step<'a> {
    /// The parts folded so far, in order.
    parts: Vec<&'a str>,
    eigenvalues: &'a [f64],
    /// The source of the model that gave this fold (behind the gate, the one it chose).
    model: Option<&'a str>,
    /// The fold's spread (mean log half-width over λ2..λk, its inputs' carried in quadrature).
    #[serde(skip_serializing_if = "Option::is_none")]
    spread: Option<f64>,
}

#[derive(Serialize)]
struct Record<'a> {
    eigenvalues: &'a [f64],
    k: usize,
    /// What gave the eigenvalues (`model`, `template` or `hybrid`, as in `union`); `steps` are
    /// always the model's folds.
    method: Method,
    order: union::Order,
    /// The parts' paths in folding order.
    folded: Vec<&'a str>,
    /// Weyl-law area estimate of each input, as given.
    weyl_areas: Vec<Option<f64>>,
    inputs: Vec<&'a InputRecord>,
    steps: Vec<Step<'a>>,
    /// The model that gave the last fold (behind the gate, the one it chose).
    model: &'a union::ModelInfo,
    #[serde(skip_serializing_if = "Option::is_none")]
    gate: Option<Gate<'a>>,
    /// The last fold's 90 % interval, every fold's carried in (as in `union`).
    #[serde(flatten)]
    interval: Option<union::IntervalRecord>,
}

pub fn run(args: ChainArgs) -> Result<ExitCode> {
    let method = Method::from(args.method);
    check_route(method, &args.model)?;
    args.plot.check(args.common.force)?;
    let pool = thread_pool(args.common.jobs)?;
    let model = method.model_for(args.model.load(Route::Gate, args.common.quiet)?);
    let options = args.common.part_options();
    let recipe = model.contract().recipe;
    let (spectra, records) = pipeline::parts::load_all(&pool, &args.parts, &recipe, &options)?;
    // A spectrum of more eigenvalues of the same operator is taken by its first k.
    let spectra: Vec<union::TracedSpectrum> =
        spectra.into_iter().map(|s| model.conform(s)).collect();
    if spectra.len() < 2 {
        crate::usage!(
            "chain takes two or more parts, got {} spectrum",
            spectra.len()
        );
    }
    let order = union::Order::from(args.order);
    let chain = pool.install(|| union::chain(&model, &spectra, order))?;
    let template = method.template(&model)?;
    // In folding order: each part's region is mirrored to overlap the ones before it.
    let all: Vec<&union::TracedSpectrum> = chain.order.iter().map(|&i| &spectra[i]).collect();
    let (eigenvalues, method) = predict(
        method,
        template.as_ref(),
        &all,
        chain.union.eigenvalues.clone(),
    )?;
    let interval = interval_of(&chain.union, method);
    warn_novel(interval, &chain.union.label(), args.common.quiet);
    let paths: Vec<&str> = records.iter().map(|r| r.path.as_str()).collect();
    let folded: Vec<&str> = chain.order.iter().map(|&i| paths[i]).collect();
    let mut sink = Sink::open(args.common.output.as_deref(), args.common.force)?;
    let text = match args.format {
        Format::Json => {
            let record = Record {
                eigenvalues: &eigenvalues,
                k: recipe.k,
                method,
                order,
                folded: folded.clone(),
                weyl_areas: spectra.iter().map(|s| s.weyl_area()).collect(),
                inputs: records.iter().collect(),
                steps: chain
                    .steps
                    .iter()
                    .enumerate()
                    .map(|(i, s)| Step {
                        parts: folded[..i + 2].to_vec(),
                        eigenvalues: &s.eigenvalues,
                        model: s.model().map(|m| m.source.as_str()),
                        spread: s.interval.as_ref().map(|x| x.spread()),
                    })
                    .collect(),
                model: model_of(&chain.union, &model),
                gate: Gate::of(&model),
                interval: interval.map(|x| x.record(&eigenvalues)),
            };
            serde_json::to_string_pretty(&record)? + "\n"
        }
        Format::Text => {
            let mut out = format!(
                "{}\n  model: {}\n{}  method: {}\n",
                chain.union.label(),
                describe_model(model_of(&chain.union, &model)),
                Gate::line(&model, &chain.union),
                method.name()
            );
            if args.verbose {
                for (i, s) in chain.steps.iter().enumerate() {
                    out.push_str(&format!(
                        "  step {}: {}{}\n",
                        i + 1,
                        s.label(),
                        numbers(&s.eigenvalues, None)
                    ));
                }
            }
            out.push_str(&format!(
                "  λ (k = {}, {}, {}, {}):{}{}\n",
                recipe.k,
                recipe.bc.name(),
                recipe.mass.name(),
                recipe.laplacian.name(),
                numbers(&eigenvalues, None),
                interval.map(interval_lines).unwrap_or_default()
            ));
            out
        }
    };
    sink.write(&text)?;
    sink.finish()?;
    if args.plot.plot.is_some() {
        // The inputs in folding order, as the legend reads them.
        let inputs: Vec<InputRecord> = chain.order.iter().map(|&i| records[i].clone()).collect();
        let curves = crate::plot::union_curves(
            &inputs,
            &chain.union.label(),
            &eigenvalues,
            interval,
            args.truth.as_deref(),
            &model,
            &options,
        )?;
        args.plot.draw(
            &format!("chain of {} parts ({})", inputs.len(), method.name()),
            &curves,
        )?;
    }
    Ok(ExitCode::SUCCESS)
}
