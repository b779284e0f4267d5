//! `specunion localize`: where on the template body the given parts lie, from their spectra alone.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use serde::Serialize;

use pipeline::InputRecord;

use crate::common::{thread_pool, Common};
use crate::flags::{warn_on_placeholders, EngineArg, OrderArg};
use crate::output::{describe_model, warn_novel, Sink};

#[derive(Args)]
pub struct LocalizeArgs {
    /// One or more parts: meshes or spectrum JSON files
    ///
    /// One or more parts, each a mesh or a spectrum JSON file; several are localized as their
    /// union (folded left by the union model, as `chain`).
    #[arg(num_args = 1.., required = true, value_name = "PART", verbatim_doc_comment)]
    parts: Vec<PathBuf>,
    /// What to write [default: mesh with -o FILE.ply or .glb, text without -o]
    ///
    /// What to write: a text summary, the template coloured by mask probability (PLY or GLB, by
    /// the extension of -o, which is then required), or JSON (probabilities, covered area, the
    /// spectrum used). Default: the coloured template with -o (which must then name a .ply or
    /// .glb file; for the summary or the numbers in a file, --format text or json), the summary
    /// without.
    #[arg(long, value_enum, verbatim_doc_comment)]
    format: Option<Format>,
    /// A localization model file instead of the embedded one
    ///
    /// A localization model (with its template) from `python -m specunion_train.localize --export`
    /// instead of the embedded one.
    #[arg(long, value_name = "FILE", verbatim_doc_comment)]
    model: Option<PathBuf>,
    /// An ONNX union model instead of the embedded one (several parts)
    ///
    /// An ONNX union model instead of the embedded one (for two or more parts). Localization
    /// takes the general model's union, with no gate: the localization model was trained on its
    /// outputs.
    #[arg(long, value_name = "FILE", verbatim_doc_comment)]
    union_model: Option<PathBuf>,
    /// What runs the union network.
    #[arg(long, value_enum, default_value_t = EngineArg::Native)]
    engine: EngineArg,
    /// Folding order of several parts
    ///
    /// Folding order of several parts (for their union spectrum): as given, or the largest part first.
    #[arg(long, value_enum, default_value_t = OrderArg::Given, verbatim_doc_comment)]
    order: OrderArg,
    /// How several parts are localized
    ///
    /// How several parts are localized: `union`, the mask of their union spectrum (the paper);
    /// `parts`, the pointwise maximum of each part's own mask; `blend`, the mean of the two; `auto`,
    /// `blend` where the two masks agree (IoU > 0.7) and `parts` where they do not.
    #[arg(long, value_enum, default_value_t = CombineArg::Auto, verbatim_doc_comment)]
    combine: CombineArg,
    #[command(flatten)]
    common: Common,
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
enum Format {
    Text,
    Mesh,
    Json,
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
enum CombineArg {
    Auto,
    Blend,
    Union,
    Parts,
}

#[derive(Clone, Copy)]
enum MeshFormat {
    Ply,
    Glb,
}

fn mesh_format(path: &Path) -> Result<MeshFormat> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("ply") => Ok(MeshFormat::Ply),
        Some("glb") => Ok(MeshFormat::Glb),
        _ => crate::usage!(
            "{}: the template is written as .ply or .glb (by the extension); for the numbers use \
             --format json, for a summary --format text",
            path.display()
        ),
    }
}

#[derive(Serialize)]
struct Record<'a> {
    /// The spectrum localized: the part's own, or the union model's for several parts.
    spectrum: String,
    eigenvalues: &'a [f64],
    inputs: Vec<&'a InputRecord>,
    /// How several parts were combined (absent for one part): the method asked for, the one used
    /// (`auto` resolves to `blend` or `parts`), and the IoU of the union's and the parts' masks.
    #[serde(skip_serializing_if = "Option::is_none")]
    combine: Option<CombineRecord<'a>>,
    /// Area fraction of the template with probability ≥ 0.5.
    covered_area_fraction: f64,
    /// The mask's expected IoU under its own probabilities (`localize::Template::confidence`).
    confidence: f64,
    /// The union spectrum's 90 % interval (several parts), as `union` writes it.
    #[serde(skip_serializing_if = "Option::is_none")]
    union_interval: Option<union::IntervalRecord>,
    template: TemplateRecord,
    model: &'a localize::ModelInfo,
    #[serde(skip_serializing_if = "Option::is_none")]
    union_model: Option<&'a union::ModelInfo>,
    /// One per template vertex, in the template's vertex order.
    probabilities: &'a [f32],
}

#[derive(Serialize)]
struct CombineRecord<'a> {
    method: localize::Combine,
    #[serde(flatten)]
    result: &'a localize::Combined,
}

/// " (how the parts were combined)" for the text summary.
fn describe_combined(c: &localize::Combined) -> String {
    let agreement = c
        .agreement
        .map(|a| format!("; union and parts masks agree at IoU {a:.2}"))
        .unwrap_or_default();
    match c.used {
        localize::Combine::Union => " (the union spectrum's mask)".to_string(),
        localize::Combine::Parts => format!(" (the parts' masks, maximum{agreement})"),
        _ => format!(" (mean of the union's and the parts' masks{agreement})"),
    }
}

#[derive(Serialize)]
struct TemplateRecord {
    vertices: usize,
    faces: usize,
    area_m2: f64,
}

pub fn run(args: LocalizeArgs) -> Result<ExitCode> {
    let format = args.format.unwrap_or(match args.common.output.as_deref() {
        Some(_) => Format::Mesh,
        None => Format::Text,
    });
    let target = match (format, args.common.output.as_deref()) {
        (Format::Mesh, None) => crate::usage!(
            "--format mesh: give -o FILE.ply or -o FILE.glb for the coloured template (or \
             --format json for the numbers)"
        ),
        (Format::Mesh, Some(p)) => Some(mesh_format(p)?),
        (Format::Json | Format::Text, _) => None,
    };
    if let Some(p) = args.common.output.as_deref() {
        crate::output::refuse_existing(p, args.common.force)?;
    }
    let model = match &args.model {
        Some(p) => localize::LocalizationModel::from_file(p)?,
        None => localize::LocalizationModel::embedded()?,
    };
    let recipe = model.info().recipe;
    let pool = thread_pool(args.common.jobs)?;
    let options = args.common.part_options();
    let (spectra, records) = pipeline::parts::load_all(&pool, &args.parts, &recipe, &options)?;
    // A spectrum of more eigenvalues (an index's k = 50) is taken by its first k.
    let spectra: Vec<union::TracedSpectrum> = spectra
        .into_iter()
        .map(|s| s.leading(&recipe).unwrap_or(s))
        .collect();
    let union_model = if spectra.len() > 1 {
        let u = pipeline::models::union_model(args.union_model.as_deref(), args.engine.into())?;
        warn_on_placeholders(&u, args.common.quiet);
        if u.contract().recipe != recipe {
            bail!(
                "the union model's recipe ({:?}) is not the localization model's ({recipe:?})",
                u.contract().recipe
            );
        }
        Some(u)
    } else {
        None
    };
    for s in &spectra {
        union::check_recipe(&recipe, &s.recipe)
            .map_err(|e| anyhow::anyhow!("{}: {e} (the localization model's recipe)", s.label()))?;
    }
    let spectrum = match &union_model {
        None => spectra[0].clone(),
        Some(u) => {
            let order = union::Order::from(args.order);
            pool.install(|| union::chain(u, &spectra, order))?.union
        }
    };
    let label = spectrum.label();
    warn_novel(spectrum.interval.as_ref(), &label, args.common.quiet);
    let t = model.template();
    let mut loc = model.localize(&spectrum.eigenvalues, &label)?;
    let method = match args.combine {
        CombineArg::Auto => localize::Combine::Auto,
        CombineArg::Blend => localize::Combine::Blend,
        CombineArg::Union => localize::Combine::Union,
        CombineArg::Parts => localize::Combine::Parts,
    };
    let mut combined = None;
    if spectra.len() > 1 {
        // The parts' own masks, unless only the union's is wanted.
        let masks = match method {
            localize::Combine::Union => Vec::new(),
            _ => spectra
                .iter()
                .map(|s| Ok(model.localize(&s.eigenvalues, &s.label())?.probabilities))
                .collect::<Result<Vec<_>>>()?,
        };
        let mut c = localize::combine(t, &loc.probabilities, &masks, method);
        loc.probabilities = std::mem::take(&mut c.probabilities);
        loc.covered_area_fraction = t.covered_fraction(&loc.probabilities);
        loc.confidence = t.confidence(&loc.probabilities);
        combined = Some(c);
    }
    let mut sink = Sink::open(args.common.output.as_deref(), args.common.force)?;
    let summary = |what: &str| {
        format!(
            "{what}: {label}{} covers {:.1} % of the template ({} vertices, {:.3} m²), \
             confidence {:.2} (expected IoU)\n  model: {} ({} parameters){}\n",
            combined.as_ref().map(describe_combined).unwrap_or_default(),
            100.0 * loc.covered_area_fraction,
            t.vertices.len(),
            t.area(),
            loc.confidence,
            model.info().source,
            model.info().parameters,
            union_model
                .as_ref()
                .map(|u| format!("\n  union model: {}", describe_model(u.info())))
                .unwrap_or_default()
        )
    };
    match target {
        Some(kind) => {
            let bytes = match kind {
                MeshFormat::Ply => localize::write::ply(t, &loc.probabilities),
                MeshFormat::Glb => localize::write::glb(t, &loc.probabilities),
            };
            sink.write_bytes(&bytes)?;
            sink.finish()?;
            if !args.common.quiet {
                let out = args.common.output.as_deref().expect("checked above");
                println!(
                    "{}  colour = viridis(probability)",
                    summary(&out.display().to_string())
                );
            }
        }
        None if format == Format::Text => {
            sink.write(&format!(
                "{}  the coloured template: -o mask.ply (or .glb); the probabilities: --format json\n",
                summary("mask")
            ))?;
            sink.finish()?;
        }
        None => {
            let record = Record {
                spectrum: label.clone(),
                eigenvalues: &spectrum.eigenvalues,
                inputs: records.iter().collect(),
                combine: combined
                    .as_ref()
                    .map(|c| CombineRecord { method, result: c }),
                covered_area_fraction: loc.covered_area_fraction,
                confidence: loc.confidence,
                union_interval: spectrum
                    .interval
                    .as_ref()
                    .map(|x| x.record(&spectrum.eigenvalues)),
                template: TemplateRecord {
                    vertices: t.vertices.len(),
                    faces: t.faces.len(),
                    area_m2: t.area(),
                },
                model: model.info(),
                union_model: union_model.as_ref().map(|u| u.info()),
                probabilities: &loc.probabilities,
            };
            sink.write(&(serde_json::to_string(&record)? + "\n"))?;
            sink.finish()?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
