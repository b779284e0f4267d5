//! The inputs of `union` and `chain`: a mesh (its spectrum computed with the model's recipe) or a
//! spectrum JSON file written by `specunion spectrum --format json`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use serde::{Deserialize, Serialize};
use spectrum::{
    BoundaryCondition, CleanOptions, EigenOptions, LaplacianKind, MassKind, PointCloudOptions,
    Recipe,
};

use crate::spectrum_cmd::{compute, Robust};

/// How mesh inputs are turned into spectra.
#[derive(Default)]
pub struct MeshOptions {
    pub clean: CleanOptions,
    pub eigen: EigenOptions,
    /// No warnings on stderr.
    pub quiet: bool,
}

/// One input as reported in JSON `inputs`.
#[derive(Debug, Clone, Serialize)]
pub struct InputRecord {
    pub path: String,
    /// `mesh` (computed here) or `spectrum-json` (read).
    pub source: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vertices: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub faces: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub area: Option<f64>,
    pub eigenvalues: Vec<f64>,
}

/// The fields of a `specunion spectrum --format json` record that a union needs.
#[derive(Deserialize)]
struct SpectrumJson {
    k: usize,
    bc: BoundaryCondition,
    mass: MassKind,
    #[serde(default)]
    laplacian: LaplacianKind,
    eigenvalues: Vec<f64>,
    vertices: Option<usize>,
    faces: Option<usize>,
    area: Option<f64>,
    #[serde(default)]
    truncated: bool,
    error: Option<String>,
}

/// True for a path read as a spectrum JSON rather than a mesh.
pub fn is_spectrum_json(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
}

/// Whether `path` is a spectrum JSON file holding an array of several spectra (false for anything
/// else, unreadable files included: loading it reports those).
pub fn holds_several(path: &Path) -> bool {
    is_spectrum_json(path)
        && std::fs::read_to_string(path)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .is_some_and(|v| v.as_array().is_some_and(|a| a.len() > 1))
}

/// Reads or computes one input's spectrum; a mesh gets `recipe` (the model's). A spectrum JSON
/// file must hold one spectrum here ([`load_all`] takes arrays of several).
pub fn load(
    path: &Path,
    recipe: &Recipe,
    options: &MeshOptions,
) -> Result<(union::Spectrum, InputRecord)> {
    let mut loaded = load_each(path, recipe, options)?;
    if loaded.len() != 1 {
        bail!(
            "{}: holds {} spectra; give a file with one (specunion spectrum --format json MESH)",
            path.display(),
            loaded.len()
        );
    }
    Ok(loaded.remove(0))
}

/// Every spectrum of one input: a mesh's (computed with `recipe`), or each record of a spectrum
/// JSON file (one object, or an array of them as `specunion spectrum --format json A B` writes;
/// an array's records are labelled `FILE[i]`).
pub fn load_each(
    path: &Path,
    recipe: &Recipe,
    options: &MeshOptions,
) -> Result<Vec<(union::Spectrum, InputRecord)>> {
    let label = path.display().to_string();
    if is_spectrum_json(path) {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("{label}: cannot read"))?;
        let value: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("{label}: not JSON"))?;
        return match value {
            serde_json::Value::Array(items) if items.is_empty() => {
                bail!("{label}: an empty array, no spectrum")
            }
            serde_json::Value::Array(mut items) if items.len() == 1 => {
                Ok(vec![from_json(label, items.remove(0), recipe, options)?])
            }
            serde_json::Value::Array(items) => items
                .into_iter()
                .enumerate()
                .map(|(i, v)| from_json(format!("{label}[{i}]"), v, recipe, options))
                .collect(),
            other => Ok(vec![from_json(label, other, recipe, options)?]),
        };
    }
    Ok(vec![from_mesh(path, recipe, options)?])
}

/// One record of a spectrum JSON file, called `label`.
fn from_json(
    label: String,
    value: serde_json::Value,
    recipe: &Recipe,
    options: &MeshOptions,
) -> Result<(union::Spectrum, InputRecord)> {
    if let Some(error) = value.get("error").and_then(|e| e.as_str()) {
        bail!("{label}: records a failed spectrum: {error}");
    }
    let record: SpectrumJson = serde_json::from_value(value).with_context(|| {
        format!("{label}: not a spectrum written by `specunion spectrum --format json`")
    })?;
    if let Some(error) = record.error {
        bail!("{label}: records a failed spectrum: {error}");
    }
    if record.truncated {
        bail!(
            "{label}: a truncated spectrum ({} of {} eigenvalues: the mesh has too few \
             unknowns); the model needs all of them",
            record.eigenvalues.len(),
            record.k
        );
    }
    let found = Recipe {
        k: record.k,
        bc: record.bc,
        mass: record.mass,
        laplacian: record.laplacian,
    };
    note_discretization(&label, recipe, &found, options);
    let spectrum = union::Spectrum {
        eigenvalues: record.eigenvalues.clone(),
        recipe: found,
        provenance: union::Provenance::Shape {
            label: label.clone(),
            vertices: record.vertices,
            faces: record.faces,
            area: record.area,
        },
        interval: None,
    };
    Ok((
        spectrum,
        InputRecord {
            path: label,
            source: "spectrum-json",
            vertices: record.vertices,
            faces: record.faces,
            area: record.area,
            eigenvalues: record.eigenvalues,
        },
    ))
}

/// A mesh's or point cloud's spectrum by `recipe`.
fn from_mesh(
    path: &Path,
    recipe: &Recipe,
    options: &MeshOptions,
) -> Result<(union::Spectrum, InputRecord)> {
    let label = path.display().to_string();
    let robust = Robust {
        force_points: recipe.laplacian == LaplacianKind::PointCloud,
        cloud: PointCloudOptions::default(),
    };
    let computed = compute(path, recipe, &robust, &options.clean, &options.eigen, false)?;
    if !options.quiet {
        for m in computed.notes() {
            eprintln!("{}", m.line(&label));
        }
    }
    let s = computed.spectrum;
    if s.is_truncated() {
        bail!(
            "{label}: only {} of the {} eigenvalues exist (too few unknowns); the model needs all \
             of them: use a finer mesh",
            s.eigenvalues.len(),
            recipe.k
        );
    }
    note_discretization(&label, recipe, &s.recipe, options);
    let record = InputRecord {
        path: label.clone(),
        source: "mesh",
        vertices: Some(s.vertices),
        faces: Some(s.faces),
        area: Some(s.area),
        eigenvalues: s.eigenvalues.clone(),
    };
    Ok((union::Spectrum::from_computed(&s, label), record))
}

/// Warns (unless quiet) when `found` discretizes the Laplacian otherwise than the model's training
/// spectra ([`union::discretization_note`]).
fn note_discretization(label: &str, want: &Recipe, found: &Recipe, options: &MeshOptions) {
    if let Some(note) = union::discretization_note(want, found).filter(|_| !options.quiet) {
        eprintln!("warning: {label}: {note}");
    }
}

/// Reads or computes every input's spectra on `pool`, in order (a JSON array gives each of its
/// records, [`load_each`]); the first failure is the error.
pub fn load_all(
    pool: &rayon::ThreadPool,
    paths: &[PathBuf],
    recipe: &Recipe,
    options: &MeshOptions,
) -> Result<(Vec<union::Spectrum>, Vec<InputRecord>)> {
    use rayon::prelude::*;
    let loaded: Vec<_> = pool.install(|| {
        paths
            .par_iter()
            .map(|p| load_each(p, recipe, options))
            .collect::<Result<Vec<_>>>()
    })?;
    Ok(loaded.into_iter().flatten().unzip())
}

/// Folding order of several parts (`chain`, `retrieve`, `localize`).
#[derive(Clone, Copy, PartialEq, ValueEnum)]
pub enum OrderArg {
    /// As given.
    Given,
    /// The largest part first (area from Weyl's law on its spectrum).
    Area,
}

impl From<OrderArg> for union::Order {
    fn from(o: OrderArg) -> Self {
        match o {
            OrderArg::Given => union::Order::Given,
            OrderArg::Area => union::Order::Area,
        }
    }
}

/// Which union model, and what runs it (`union`, `chain`, `retrieve`).
#[derive(Args)]
pub struct ModelArgs {
    /// An ONNX union model instead of the embedded one
    ///
    /// An ONNX union model instead of the embedded one (then no gate, unless --route gate or
    /// --whole-body-model asks for one).
    #[arg(long, value_name = "FILE", verbatim_doc_comment)]
    model: Option<PathBuf>,
    /// Which model predicts each union [default: by command and --model, see --help]
    ///
    /// Which model predicts each union: `gate` (the general model, and where its union is closed,
    /// λ1 < 0.1 λ2, i.e. the parts cover a whole body, the whole-body model), `general` (the general
    /// model for every union), `whole-body` (the whole-body model for every pair: the embedded one is
    /// a completion model, which predicts the complete body the parts came from, trained on parts
    /// covering at least 60 % of a body). Accuracy: python_train/RESULTS_world.md.
    /// Default: `gate` for union and chain, `whole-body` for retrieve (its database holds whole
    /// shapes), `general` with --model.
    #[arg(long, value_enum, value_name = "ROUTE", verbatim_doc_comment)]
    route: Option<RouteArg>,
    /// An ONNX whole-body model for the gate instead of the embedded one
    ///
    /// An ONNX whole-body model (exported from a `train.py --split complete_train` or
    /// `--closed-only true` run: metadata `unions` = `whole-body`) for the gate instead of the
    /// embedded one.
    #[arg(long, value_name = "FILE", verbatim_doc_comment)]
    whole_body_model: Option<PathBuf>,
    /// What runs the network
    ///
    /// What runs the network: the native forward pass on the file's weights, or tract on its
    /// ONNX graph (for files the native engine cannot read, and for checking; for the shipped
    /// MLP tract is about 1.2x faster in large batches, the native pass 1.5x one pair at a time).
    #[arg(long, value_enum, default_value_t = EngineArg::Native, verbatim_doc_comment)]
    engine: EngineArg,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug, ValueEnum)]
pub enum RouteArg {
    Gate,
    General,
    WholeBody,
}

impl RouteArg {
    /// The flag's value.
    pub fn name(self) -> &'static str {
        match self {
            RouteArg::Gate => "gate",
            RouteArg::General => "general",
            RouteArg::WholeBody => "whole-body",
        }
    }
}

impl ModelArgs {
    /// `--route`, if given.
    pub fn route(&self) -> Option<RouteArg> {
        self.route
    }
}

#[derive(Clone, Copy, PartialEq, ValueEnum)]
pub enum EngineArg {
    Native,
    Tract,
}

impl From<EngineArg> for union::Engine {
    fn from(e: EngineArg) -> Self {
        match e {
            EngineArg::Native => union::Engine::Native,
            EngineArg::Tract => union::Engine::Tract,
        }
    }
}

/// The union model the flags ask for: `--model` or the embedded one, behind the gate with
/// `--whole-body-model` or the embedded whole-body model, or the whole-body model alone, by
/// `--route` (default `default_route`; `general` when --model names a file and no whole-body
/// model is given); warns on stderr (unless `quiet`) when a model is a placeholder.
pub fn model(args: &ModelArgs, default_route: RouteArg, quiet: bool) -> Result<union::UnionModel> {
    let route = args
        .route
        .unwrap_or(if args.model.is_some() && args.whole_body_model.is_none() {
            RouteArg::General
        } else {
            default_route
        });
    let engine = union::Engine::from(args.engine);
    let whole_body = || -> Result<union::UnionModel> {
        Ok(match &args.whole_body_model {
            Some(p) => union::UnionModel::from_file_with(p, engine)?,
            None => union::UnionModel::embedded_whole_body_with(engine)?,
        })
    };
    let model = match route {
        RouteArg::General => union_model(args.model.as_deref(), args.engine)?,
        RouteArg::Gate => {
            union_model(args.model.as_deref(), args.engine)?.with_whole_body(whole_body()?)?
        }
        RouteArg::WholeBody => {
            let w = whole_body()?;
            anyhow::ensure!(
                w.contract().unions == union::Unions::WholeBody,
                "--route whole-body: {} is not a whole-body model (metadata_props `unions`)",
                w.info().source
            );
            w
        }
    };
    warn_on_placeholders(&model, quiet);
    Ok(model)
}

/// Warns on stderr (unless `quiet`) for each of `model`'s networks that is a placeholder.
/// The completion model for a query of several parts (several paths, or one JSON file of several
/// spectra): `args`'s, by default the whole-body route, as `retrieve` and `reconstruct` fold them;
/// None for one shape.
pub fn completion_model(
    inputs: &[PathBuf],
    args: &ModelArgs,
    quiet: bool,
) -> Result<Option<union::UnionModel>> {
    let several = inputs.len() > 1 || inputs.first().is_some_and(|p| holds_several(p));
    several
        .then(|| model(args, RouteArg::WholeBody, quiet))
        .transpose()
}

pub fn warn_on_placeholders(model: &union::UnionModel, quiet: bool) {
    if quiet {
        return;
    }
    for m in std::iter::once(model).chain(model.whole_body()) {
        if let Some(reason) = &m.info().placeholder {
            eprintln!(
                "warning: the union model ({}) is a placeholder, its outputs are meaningless: \
                 {reason}",
                m.info().source
            );
        }
    }
}

/// The union model in `path`, or the embedded one, alone (no gate), on `engine`.
pub fn union_model(path: Option<&Path>, engine: EngineArg) -> Result<union::UnionModel> {
    let engine = union::Engine::from(engine);
    Ok(match path {
        Some(p) => union::UnionModel::from_file_with(p, engine)?,
        None => union::UnionModel::embedded_with(engine)?,
    })
}
