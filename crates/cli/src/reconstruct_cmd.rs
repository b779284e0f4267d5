//! `specunion reconstruct`: a body back from a spectrum (one complete shape's, or the completion of
//! several parts by the whole-body model), on the template's connectivity, in the rest pose.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;
use serde::Serialize;

use crate::common::{thread_pool, Common};
use crate::flags::{Format, ModelArgs};
use crate::output::describe_model;
use crate::output::{warn_novel, Sink};
use pipeline::method::model_of;
use pipeline::InputRecord;

#[derive(Args)]
pub struct ReconstructArgs {
    /// One complete shape, or two or more parts of one
    ///
    /// The spectrum to reconstruct from. One input (a mesh, whose spectrum is computed with the
    /// decoder's recipe, or a spectrum JSON file): its spectrum, that of a complete body. Two or
    /// more (or one JSON file holding several): parts of one body, first completed by the
    /// whole-body model (the spectrum of the complete body they are views of, as `retrieve`
    /// folds them).
    #[arg(num_args = 1.., required = true, value_name = "INPUT", verbatim_doc_comment)]
    inputs: Vec<PathBuf>,
    /// Keep the network's body: no spectral refinement.
    #[arg(long)]
    no_refine: bool,
    /// Refinement steps at most.
    #[arg(long, default_value_t = reconstruct::RefineOptions::default().iterations)]
    iterations: usize,
    /// The prior's weight α
    ///
    /// α in E(c) = Σᵢ ((λᵢ(c) − tᵢ)/tᵢ)² + α‖c‖²: larger keeps the body nearer the training bodies'
    /// mean, smaller fits the spectrum more closely.
    #[arg(long, default_value_t = reconstruct::RefineOptions::default().prior, verbatim_doc_comment)]
    prior: f64,
    /// Weigh a completion's eigenvalues by the model's certainty
    ///
    /// Weigh each eigenvalue's misfit by the completion's 1 / log-sd (scaled to mean 1), where the
    /// parts' completion has a 90 % interval. Off by default: on held-out bodies it did no better
    /// than equal weights (python_train/experiments/reconstruct/weighted_parts.py).
    #[arg(long, verbatim_doc_comment)]
    weighted: bool,
    /// A body decoder file instead of the embedded one
    ///
    /// A body decoder (`python -m specunion_train.reconstruct export`) instead of the embedded one.
    #[arg(long, value_name = "FILE", verbatim_doc_comment)]
    decoder: Option<PathBuf>,
    /// The completion model, for two or more parts.
    #[command(flatten)]
    model: ModelArgs,
    /// Report format on stdout (the body goes to -o).
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
    #[command(flatten)]
    common: Common,
}

/// What `--format json` writes.
#[derive(Serialize)]
struct Record<'a> {
    /// The spectrum reconstructed from: the input's, or the parts' completion.
    source: &'static str,
    label: String,
    #[serde(flatten)]
    result: &'a reconstruct::Reconstruction,
    /// (λᵢ − tᵢ) / tᵢ per eigenvalue (λ1 of a closed body is its zero mode and is not fitted).
    residual: Vec<f64>,
    decoder: &'a reconstruct::DecoderInfo,
    #[serde(skip_serializing_if = "Option::is_none")]
    union_model: Option<&'a union::ModelInfo>,
    /// The completion's 90 % interval, when the parts were completed.
    #[serde(skip_serializing_if = "Option::is_none")]
    target_interval: Option<union::IntervalRecord>,
    inputs: &'a [InputRecord],
    /// Where the body was written (-o).
    #[serde(skip_serializing_if = "Option::is_none")]
    body: Option<String>,
}

pub fn run(args: ReconstructArgs) -> Result<ExitCode> {
    let body_format = match args.common.output.as_deref() {
        None => None,
        Some(p) => {
            let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
            match reconstruct::BodyFormat::from_extension(ext) {
                Some(f) => Some(f),
                None => crate::usage!(
                    "-o {}: the body is written as .ply, .obj or .glb (the report goes to stdout)",
                    p.display()
                ),
            }
        }
    };
    if let Some(p) = args.common.output.as_deref() {
        crate::output::refuse_existing(p, args.common.force)?;
    }
    if !(args.prior.is_finite() && args.prior > 0.0) {
        crate::usage!("--prior {}: a positive number", args.prior);
    }
    let decoder = match &args.decoder {
        Some(p) => reconstruct::BodyDecoder::from_file(p)?,
        None => reconstruct::BodyDecoder::embedded()?,
    };
    let recipe = decoder.info().recipe;
    let pool = thread_pool(args.common.jobs)?;
    let options = args.common.part_options();
    let model = args.model.completion(&args.inputs, args.common.quiet)?;
    let load_recipe = model.as_ref().map_or(recipe, |m| m.contract().recipe);
    let (spectra, records) =
        pipeline::parts::load_all(&pool, &args.inputs, &load_recipe, &options)?;
    let target = match &model {
        None => {
            let s = spectra.into_iter().next().expect("one spectrum");
            s.leading(&recipe).unwrap_or(s)
        }
        Some(m) => {
            let spectra: Vec<union::TracedSpectrum> =
                spectra.into_iter().map(|s| m.conform(s)).collect();
            pool.install(|| union::chain(m, &spectra, union::Order::Given))?
                .union
        }
    };
    let label = target.label();
    union::check_recipe(&recipe, &target.recipe)
        .map_err(|e| anyhow::anyhow!("{label}: {e} (the decoder's recipe)"))?;
    warn_novel(target.interval.as_ref(), &label, args.common.quiet);
    // With --weighted, a completion's misfit counts each eigenvalue by how sure the model is of it.
    let weights = target
        .interval
        .as_ref()
        .filter(|_| args.weighted)
        .map(|x| reconstruct::weights_from_log_sd(&x.log_sd()));
    let refine = reconstruct::RefineOptions {
        iterations: args.iterations,
        prior: args.prior,
        weights,
        ..Default::default()
    };
    let result = pool.install(|| {
        reconstruct::reconstruct(
            &decoder,
            &target.eigenvalues,
            &label,
            (!args.no_refine).then_some(&refine),
        )
    })?;
    if let Some(w) = result.warning(&label).filter(|_| !args.common.quiet) {
        eprintln!("warning: {w}");
    }
    if let (Some(format), Some(path)) = (body_format, args.common.output.as_deref()) {
        let mut sink = Sink::open(Some(path), args.common.force)?;
        sink.write_bytes(&reconstruct::write(&result.mesh, format))?;
        sink.finish()?;
    }
    let body = args.common.output.as_ref().map(|p| p.display().to_string());
    let text = match args.format {
        Format::Json => {
            let record = Record {
                source: if model.is_some() {
                    "completion"
                } else {
                    "input"
                },
                label: label.clone(),
                residual: result.residual(),
                result: &result,
                decoder: decoder.info(),
                union_model: model.as_ref().map(|m| model_of(&target, m)),
                target_interval: target
                    .interval
                    .as_ref()
                    .map(|x| x.record(&target.eigenvalues)),
                inputs: &records,
                body: body.clone(),
            };
            serde_json::to_string_pretty(&record)? + "\n"
        }
        Format::Text => format!(
            "body of {label}: {:.3} m tall, {:.3} m², its spectrum {:.2} % off the target (the \
             network's body: {:.2} %), {} steps, {:.2} s\n  decoder: {} ({} components, {} \
             training bodies)\n{}{}",
            result.height,
            result.area,
            100.0 * result.misfit,
            100.0 * result.start_misfit,
            result.iterations,
            result.seconds,
            decoder.info().source,
            decoder.info().components,
            decoder.info().training_bodies,
            model
                .as_ref()
                .map(|m| format!(
                    "  completion model: {}\n",
                    describe_model(model_of(&target, m))
                ))
                .unwrap_or_default(),
            match &body {
                Some(p) => format!("  written: {p} (rest pose, metres, z up)\n"),
                None => "  the body: -o body.ply (or .obj, .glb); the numbers: --format json\n"
                    .to_string(),
            }
        ),
    };
    let mut out = Sink::open(None, false)?;
    out.write(&text)?;
    out.finish()?;
    Ok(ExitCode::SUCCESS)
}
