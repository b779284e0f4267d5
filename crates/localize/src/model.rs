//! The localization network: spectrum features → per-vertex mask probabilities on the template.
//!
//! File format: safetensors written by `python -m specunion_train.localize --export`. Tensors:
//! `mean`, `std` (feature standardization, k); per hidden layer i `hidden.{i}.weight` (out × in),
//! `.bias`, `.ln_weight`, `.ln_bias`; `output.weight`, `output.bias`; for a compact model the fixed
//! upsampling map `upsample.index`, `upsample.weight` (n × 3: each template vertex's closest point
//! on the coarse template, barycentric); the template `template.vertices` (n × 3, metres),
//! `template.faces` (F × 3), `template.mirror` (n). Weights may be F16 or F32, indices U16, U32 or
//! I64. Metadata: `format` = `specunion-localize/1`, `recipe` (JSON of the spectrum recipe),
//! `scale_feature` (`true`/`false`: whether ln λ_k is an input, see [`crate::features`]), and
//! free-form training provenance, kept in [`ModelInfo`].
//!
//! Forward pass (f32, as PyTorch): x = (f − mean) / std; per hidden layer h ← ELU(LayerNorm(W h + b))
//! (LayerNorm ε = `layer_norm_eps`, default 1e-5); z = W_out h + b_out; for a compact model each
//! template vertex v gets `Σ_j w_vj z[idx_vj]`; p = σ(z).

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;
use spectrum::Recipe;

use crate::error::LocalizeError;
use crate::features::features;
use crate::template::Template;
use crate::tensors::{open, Dense, ModelFile, Reader};

/// The model compiled into the binary (`models/localize.safetensors`).
pub static EMBEDDED_MODEL: &[u8] = include_bytes!("../models/localize.safetensors");

/// The file's format tag.
pub const FORMAT: &str = "specunion-localize/1";

/// What a model file says about itself.
#[derive(Debug, Clone, Serialize)]
pub struct ModelInfo {
    /// `embedded` or the path it was read from.
    pub source: String,
    /// The spectrum recipe its inputs must have.
    pub recipe: Recipe,
    /// Hidden widths, then the number of outputs (coarse vertices for a compact model).
    pub layers: Vec<usize>,
    /// Coarse template vertices when the output is upsampled, else `None`.
    pub coarse_vertices: Option<usize>,
    /// Whether ln λ_k is an input (then the spectrum must be in 1/m², of a body of training size);
    /// without it the model sees only the spectrum's shape and any unit works.
    pub scale_feature: bool,
    pub template_vertices: usize,
    pub parameters: usize,
    pub bytes: usize,
    /// Every metadata entry of the file, as written (training command, seed, union model, ...).
    pub metadata: BTreeMap<String, String>,
}

struct Hidden {
    dense: Dense,
    ln_weight: Vec<f32>,
    ln_bias: Vec<f32>,
}

/// A loaded localization model with its template.
pub struct LocalizationModel {
    info: ModelInfo,
    mean: Vec<f32>,
    std: Vec<f32>,
    hidden: Vec<Hidden>,
    output: Dense,
    upsample: Option<(Vec<[u32; 3]>, Vec<[f32; 3]>)>,
    layer_norm_eps: f32,
    scale_feature: bool,
    template: Template,
    /// The whole template's spectrum (the model's recipe), computed on first use
    /// ([`crate::through_template`]).
    pub(crate) whole_spectrum: std::sync::OnceLock<Vec<f64>>,
}

/// One localization: a probability per template vertex.
#[derive(Debug, Clone, Serialize)]
pub struct Localization {
    pub probabilities: Vec<f32>,
    /// Area fraction of the template with probability ≥ 0.5.
    pub covered_area_fraction: f64,
    /// The mask's expected IoU under its own probabilities ([`Template::confidence`]).
    pub confidence: f64,
}

impl LocalizationModel {
    /// The model compiled into the binary.
    pub fn embedded() -> Result<Self, LocalizeError> {
        Self::from_bytes(EMBEDDED_MODEL, "embedded")
    }

    pub fn from_file(path: &Path) -> Result<Self, LocalizeError> {
        let bytes = std::fs::read(path).map_err(|source| LocalizeError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_bytes(&bytes, &path.display().to_string())
    }

    /// Parses a model file's bytes; `source` names it in errors and in [`ModelInfo`].
    pub fn from_bytes(bytes: &[u8], source: &str) -> Result<Self, LocalizeError> {
        let bad = |message: String| LocalizeError::Format {
            model: source.to_string(),
            message,
        };
        let ModelFile {
            tensors: st,
            metadata,
            recipe,
        } = open(bytes, FORMAT, &bad)?;
        let layer_norm_eps = match metadata.get("layer_norm_eps") {
            Some(s) => s
                .parse()
                .map_err(|_| bad(format!("bad layer_norm_eps {s:?}")))?,
            None => 1e-5,
        };
        let scale_feature = match metadata.get("scale_feature").map(String::as_str) {
            None | Some("true") => true,
            Some("false") => false,
            Some(other) => return Err(bad(format!("bad scale_feature {other:?}"))),
        };
        let read = Reader { st: &st, bad: &bad };
        let (mean, mean_shape) = read.floats("mean")?;
        let (std, _) = read.floats("std")?;
        let k = mean.len();
        let expected = recipe.k - usize::from(!scale_feature);
        if mean_shape != [k] || std.len() != k || k != expected {
            return Err(bad(format!(
                "mean/std have {k} and {} entries; the recipe's k = {} gives {expected} features",
                std.len(),
                recipe.k
            )));
        }
        let mut hidden = Vec::new();
        let mut width = k;
        while st
            .tensor(&format!("hidden.{}.weight", hidden.len()))
            .is_ok()
        {
            let i = hidden.len();
            let dense = read.dense(&format!("hidden.{i}"), width)?;
            let (ln_weight, _) = read.floats(&format!("hidden.{i}.ln_weight"))?;
            let (ln_bias, _) = read.floats(&format!("hidden.{i}.ln_bias"))?;
            if ln_weight.len() != dense.rows || ln_bias.len() != dense.rows {
                return Err(bad(format!("hidden.{i}: LayerNorm of the wrong width")));
            }
            width = dense.rows;
            hidden.push(Hidden {
                dense,
                ln_weight,
                ln_bias,
            });
        }
        let output = read.dense("output", width)?;
        let (vertices, vshape) = read.floats("template.vertices")?;
        let n = vertices.len() / 3;
        if vshape.len() != 2 || vshape[1] != 3 || n == 0 {
            return Err(bad(format!(
                "template.vertices has shape {vshape:?}, expected (n, 3)"
            )));
        }
        let index_check = |name: &str, idx: &[u32], bound: usize| match idx
            .iter()
            .find(|&&i| i as usize >= bound)
        {
            Some(i) => Err(bad(format!("{name}: index {i} out of range (< {bound})"))),
            None => Ok(()),
        };
        let (faces, fshape) = read.indices("template.faces")?;
        if fshape.len() != 2 || fshape[1] != 3 {
            return Err(bad(format!(
                "template.faces has shape {fshape:?}, expected (F, 3)"
            )));
        }
        index_check("template.faces", &faces, n)?;
        let (mirror, _) = read.indices("template.mirror")?;
        if mirror.len() != n {
            return Err(bad(format!(
                "template.mirror has {} entries for {n} vertices",
                mirror.len()
            )));
        }
        index_check("template.mirror", &mirror, n)?;
        let upsample = if st.tensor("upsample.index").is_ok() {
            let (idx, _) = read.indices("upsample.index")?;
            let (w, _) = read.floats("upsample.weight")?;
            if idx.len() != 3 * n || w.len() != 3 * n {
                return Err(bad(format!("upsample map is not ({n}, 3)")));
            }
            index_check("upsample.index", &idx, output.rows)?;
            Some((triples(&idx), triples(&w)))
        } else {
            if output.rows != n {
                return Err(bad(format!(
                    "{} outputs for {n} template vertices and no upsample map",
                    output.rows
                )));
            }
            None
        };
        let parameters = hidden
            .iter()
            .map(|h| h.dense.weight.len() + h.dense.bias.len() + 2 * h.ln_weight.len())
            .sum::<usize>()
            + output.weight.len()
            + output.bias.len();
        let mut layers: Vec<usize> = hidden.iter().map(|h| h.dense.rows).collect();
        layers.push(output.rows);
        let template = Template::new(
            vertices
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect(),
            triples(&faces),
            mirror,
        );
        Ok(Self {
            info: ModelInfo {
                source: source.to_string(),
                recipe,
                layers,
                coarse_vertices: upsample.as_ref().map(|_| output.rows),
                scale_feature,
                template_vertices: n,
                parameters,
                bytes: bytes.len(),
                metadata,
            },
            mean,
            std,
            hidden,
            output,
            upsample,
            layer_norm_eps,
            scale_feature,
            template,
            whole_spectrum: std::sync::OnceLock::new(),
        })
    }

    pub fn info(&self) -> &ModelInfo {
        &self.info
    }

    pub fn template(&self) -> &Template {
        &self.template
    }

    /// The mask of the region whose spectrum is `eigenvalues` (the model's recipe: k values in
    /// 1/m², ascending). `label` names the spectrum in errors.
    pub fn localize(
        &self,
        eigenvalues: &[f64],
        label: &str,
    ) -> Result<Localization, LocalizeError> {
        if eigenvalues.len() != self.info.recipe.k {
            return Err(LocalizeError::Length {
                label: label.to_string(),
                expected: self.info.recipe.k,
                found: eigenvalues.len(),
            });
        }
        let f = features(eigenvalues, self.scale_feature, label)?;
        let mut x: Vec<f32> = f
            .iter()
            .zip(&self.mean)
            .zip(&self.std)
            .map(|((v, m), s)| (v - m) / s)
            .collect();
        let mut y = Vec::new();
        for h in &self.hidden {
            h.dense.apply(&x, &mut y);
            layer_norm_elu(&mut y, &h.ln_weight, &h.ln_bias, self.layer_norm_eps);
            std::mem::swap(&mut x, &mut y);
        }
        self.output.apply(&x, &mut y);
        let logits: Vec<f32> = match &self.upsample {
            Some((idx, w)) => idx
                .iter()
                .zip(w)
                .map(|(i, w)| (0..3).map(|j| w[j] * y[i[j] as usize]).sum())
                .collect(),
            None => y,
        };
        let probabilities: Vec<f32> = logits.iter().map(|&z| 1.0 / (1.0 + (-z).exp())).collect();
        Ok(Localization {
            covered_area_fraction: self.template.covered_fraction(&probabilities),
            confidence: self.template.confidence(&probabilities),
            probabilities,
        })
    }
}

/// In place: LayerNorm over the vector (biased variance, as PyTorch), then ELU (α = 1).
fn layer_norm_elu(y: &mut [f32], gamma: &[f32], beta: &[f32], eps: f32) {
    let n = y.len() as f32;
    let mean = y.iter().sum::<f32>() / n;
    let var = y.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n;
    let inv = 1.0 / (var + eps).sqrt();
    for ((v, g), b) in y.iter_mut().zip(gamma).zip(beta) {
        let t = (*v - mean) * inv * g + b;
        *v = if t > 0.0 { t } else { t.exp_m1() };
    }
}

fn triples<T: Copy>(flat: &[T]) -> Vec<[T; 3]> {
    flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}
