//! The inputs of `union`, `chain`, `retrieve`, `localize` and `reconstruct`: a mesh or point cloud
//! (its spectrum computed with the model's recipe) or a spectrum JSON file written by
//! `specunion spectrum --format json` (one [`SpectrumRecord`], or an array of them).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use serde::Serialize;
use spectrum::{
    CleanOptions, EigenOptions, LaplacianKind, Recipe, SpectrumOptions, SpectrumRecord,
};

/// Where warnings and notes about the inputs go, one finished line each (`warning: PATH: ...`);
/// none: quiet.
pub type Say = Arc<dyn Fn(&str) + Send + Sync>;

/// How the parts' spectra are computed.
#[derive(Default, Clone)]
pub struct PartOptions {
    pub clean: CleanOptions,
    pub eigen: EigenOptions,
    /// Warnings and notes; None says nothing.
    pub say: Option<Say>,
}

impl PartOptions {
    fn say(&self, line: &str) {
        if let Some(say) = &self.say {
            say(line);
        }
    }
}

/// One input as reported in JSON `inputs`.
#[derive(Debug, Clone, PartialEq, Serialize)]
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

/// A part: its spectrum for the model, and how it is reported.
pub type Part = (union::TracedSpectrum, InputRecord);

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

/// Whether several parts are given: several paths, or one JSON file of several spectra.
pub fn several(inputs: &[PathBuf]) -> bool {
    inputs.len() > 1 || inputs.first().is_some_and(|p| holds_several(p))
}

/// Reads or computes one input's spectrum; a mesh gets `recipe` (the model's). A spectrum JSON
/// file must hold one spectrum here ([`load_all`] takes arrays of several).
pub fn load(path: &Path, recipe: &Recipe, options: &PartOptions) -> Result<Part> {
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
pub fn load_each(path: &Path, recipe: &Recipe, options: &PartOptions) -> Result<Vec<Part>> {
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
    options: &PartOptions,
) -> Result<Part> {
    if let Some(error) = value.get("error").and_then(|e| e.as_str()) {
        bail!("{label}: records a failed spectrum: {error}");
    }
    let record: SpectrumRecord = serde_json::from_value(value).with_context(|| {
        format!("{label}: not a spectrum written by `specunion spectrum --format json`")
    })?;
    if record.truncated {
        bail!(
            "{label}: a truncated spectrum ({} of {} eigenvalues: the mesh has too few \
             unknowns); the model needs all of them",
            record.eigenvalues.len(),
            record.k
        );
    }
    let found = record.recipe();
    note_discretization(&label, recipe, &found, options);
    let spectrum = union::TracedSpectrum {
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

/// A mesh's or point cloud's spectrum by `recipe` (a point cloud when `recipe` names the
/// point-cloud Laplacian or the file has no faces).
fn from_mesh(path: &Path, recipe: &Recipe, options: &PartOptions) -> Result<Part> {
    let label = path.display().to_string();
    let computed = spectrum::compute(
        &spectrum::Source::File(path),
        &SpectrumOptions {
            recipe: *recipe,
            points: recipe.laplacian == LaplacianKind::PointCloud,
            clean: options.clean,
            eigen: options.eigen,
            ..SpectrumOptions::default()
        },
    )?;
    for m in computed.notes() {
        options.say(&m.line(&label));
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
    Ok((union::TracedSpectrum::from_computed(&s, label), record))
}

/// Warns when `found` discretizes the Laplacian otherwise than the model's training spectra
/// ([`union::discretization_note`]).
fn note_discretization(label: &str, want: &Recipe, found: &Recipe, options: &PartOptions) {
    if let Some(note) = union::discretization_note(want, found) {
        options.say(&format!("warning: {label}: {note}"));
    }
}

/// Reads or computes every input's spectra on `pool`, in order (a JSON array gives each of its
/// records, [`load_each`]); the first failure is the error.
pub fn load_all(
    pool: &rayon::ThreadPool,
    paths: &[PathBuf],
    recipe: &Recipe,
    options: &PartOptions,
) -> Result<(Vec<union::TracedSpectrum>, Vec<InputRecord>)> {
    let loaded = crate::batch::each(pool, paths, |p| load_each(p, recipe, options), |_, _| {});
    let loaded = loaded.into_iter().collect::<Result<Vec<_>>>()?;
    Ok(loaded.into_iter().flatten().unzip())
}
