//! The body decoder: a spectrum's features → a code (an MLP) → a body (a PCA basis), on the
//! template's connectivity, in metres, in the rest pose.
//!
//! - Features: f = ln λ2..λk in 1/m² (a closed body's λ1 ≈ 0 is left out; eigenvalues scale as
//!   1/length², so size is in f), standardized by the training set's mean and sd.
//! - Code: c = MLP(f), Linear layers with the exact GELU between (PyTorch's x/2 · (1 + erf(x/√2))),
//!   run in f64 on the file's f32 weights. c is whitened: a priori c ~ N(0, I).
//! - Body: v = mean + Σ_j c_j · sd_j · basis_j, basis_j the j-th principal direction of the
//!   training bodies' rest-pose vertices (unit norm, stored in half precision), sd_j its standard
//!   deviation.
//!
//! File (`python -m specunion_train.reconstruct export`): safetensors with `mean` (n, 3), `basis`
//! (C, n, 3) F16, `sd` (C), `faces` (F, 3), `feature_mean`, `feature_sd` (k − 1), the layers
//! `net.{i}.weight` (out × in) and `net.{i}.bias`; metadata `format`, `recipe` (JSON), and the
//! provenance (`train_command`, `data_hash`, `training_bodies`).

use std::collections::BTreeMap;

use localize::tensors::{open, Dense, ModelFile, Reader};
use spectrum::{Mesh, Recipe};

use crate::error::ReconstructError;

/// The decoder compiled into the binary (`crates/reconstruct/models/body_decoder.safetensors`).
pub static EMBEDDED_DECODER: &[u8] = include_bytes!("../models/body_decoder.safetensors");

/// The file format this build reads (metadata `format`).
pub const FORMAT: &str = "specunion-body-decoder-1";

/// What identifies a decoder in output.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DecoderInfo {
    /// `embedded` or the file's path.
    pub source: String,
    /// The spectra it takes.
    pub recipe: Recipe,
    /// Principal components (the code's length).
    pub components: usize,
    pub vertices: usize,
    pub faces: usize,
    /// Bodies the basis and the network were fitted on.
    pub training_bodies: usize,
    /// SHA-256 of the training bodies and their spectra.
    pub data_hash: String,
    /// Every metadata entry, as written.
    #[serde(skip)]
    pub metadata: BTreeMap<String, String>,
}

/// A loaded decoder.
pub struct BodyDecoder {
    info: DecoderInfo,
    mean: Vec<f64>,
    /// C rows of 3n: sd_j · basis_j.
    directions: Vec<Vec<f64>>,
    faces: Vec<[usize; 3]>,
    feature_mean: Vec<f64>,
    feature_sd: Vec<f64>,
    layers: Vec<Dense>,
    /// The template mesh at the mean body (its edge table is reused for every body).
    base: Mesh,
}

impl std::fmt::Debug for BodyDecoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BodyDecoder")
            .field("info", &self.info)
            .finish_non_exhaustive()
    }
}

impl BodyDecoder {
    /// The decoder compiled into the binary.
    pub fn embedded() -> Result<Self, ReconstructError> {
        Self::from_bytes(EMBEDDED_DECODER, "embedded")
    }

    /// A decoder file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, ReconstructError> {
        let bytes = std::fs::read(path).map_err(|e| ReconstructError::Format {
            decoder: path.display().to_string(),
            message: format!("cannot read: {e}"),
        })?;
        Self::from_bytes(&bytes, &path.display().to_string())
    }

    /// Parses a decoder file's bytes; `source` names it in errors and in [`DecoderInfo`].
    pub fn from_bytes(bytes: &[u8], source: &str) -> Result<Self, ReconstructError> {
        let bad = |message: String| ReconstructError::Format {
            decoder: source.to_string(),
            message,
        };
        let ModelFile {
            tensors: st,
            metadata,
            recipe,
        } = open(bytes, FORMAT, &bad)?;
        let read = Reader { st: &st, bad: &bad };
        let wide = |v: Vec<f32>| v.into_iter().map(f64::from).collect::<Vec<f64>>();
        let (mean, mean_shape) = read.floats("mean")?;
        let n = mean.len() / 3;
        if mean_shape != [n, 3] || n == 0 {
            return Err(bad(format!(
                "mean has shape {mean_shape:?}, expected (n, 3)"
            )));
        }
        let (basis, basis_shape) = read.floats("basis")?;
        let (sd, _) = read.floats("sd")?;
        let c = sd.len();
        if basis_shape != [c, n, 3] || c == 0 {
            return Err(bad(format!(
                "basis has shape {basis_shape:?}, expected ({c}, {n}, 3) from sd and mean"
            )));
        }
        let directions: Vec<Vec<f64>> = basis
            .chunks_exact(3 * n)
            .zip(&sd)
            .map(|(row, &s)| row.iter().map(|&b| f64::from(b) * f64::from(s)).collect())
            .collect();
        let (faces, face_shape) = read.indices("faces")?;
        if face_shape.len() != 2 || face_shape[1] != 3 || faces.iter().any(|&i| i as usize >= n) {
            return Err(bad(format!(
                "faces has shape {face_shape:?} or an index past {n} vertices"
            )));
        }
        let faces: Vec<[usize; 3]> = faces
            .chunks_exact(3)
            .map(|t| [t[0] as usize, t[1] as usize, t[2] as usize])
            .collect();
        let (feature_mean, _) = read.floats("feature_mean")?;
        let (feature_sd, _) = read.floats("feature_sd")?;
        let features = recipe.k.saturating_sub(1);
        if feature_mean.len() != features || feature_sd.len() != features {
            return Err(bad(format!(
                "feature_mean / feature_sd have {} / {} entries; k = {} gives {features}",
                feature_mean.len(),
                feature_sd.len(),
                recipe.k
            )));
        }
        let mut layers = Vec::new();
        let mut width = features;
        while st
            .tensor(&format!("net.{}.weight", 2 * layers.len()))
            .is_ok()
        {
            let dense = read.dense(&format!("net.{}", 2 * layers.len()), width)?;
            width = dense.rows;
            layers.push(dense);
        }
        if layers.is_empty() || width != c {
            return Err(bad(format!(
                "the network ends with {width} outputs, the code has {c} components"
            )));
        }
        let positions: Vec<[f64; 3]> = mean
            .chunks_exact(3)
            .map(|p| [p[0], p[1], p[2]].map(f64::from))
            .collect();
        let base = Mesh::from_triangles(positions, &faces)
            .map_err(|e| bad(format!("the mean body is not a mesh: {e}")))?;
        if base.vertex_count() != n
            || base.face_count() != faces.len()
            || base
                .positions()
                .iter()
                .zip(mean.chunks_exact(3))
                .any(|(p, m)| (0..3).any(|i| p[i] != f64::from(m[i])))
        {
            return Err(bad(format!(
                "cleaning changed the mean body ({n} → {} vertices, {} → {} faces, or their order)",
                base.vertex_count(),
                faces.len(),
                base.face_count()
            )));
        }
        let number = |key: &str| metadata.get(key).and_then(|v| v.parse().ok()).unwrap_or(0);
        let info = DecoderInfo {
            source: source.to_string(),
            recipe,
            components: c,
            vertices: n,
            faces: faces.len(),
            training_bodies: number("training_bodies"),
            data_hash: metadata.get("data_hash").cloned().unwrap_or_default(),
            metadata,
        };
        Ok(BodyDecoder {
            info,
            mean: wide(mean),
            directions,
            faces,
            feature_mean: wide(feature_mean),
            feature_sd: wide(feature_sd),
            layers,
            base,
        })
    }

    pub fn info(&self) -> &DecoderInfo {
        &self.info
    }

    /// The template's triangles (indices into the body's vertices).
    pub fn faces(&self) -> &[[usize; 3]] {
        &self.faces
    }

    /// The code's length C.
    pub fn components(&self) -> usize {
        self.directions.len()
    }

    /// sd_j · basis_j, as 3n numbers (x, y, z per vertex): ∂v/∂c_j.
    pub fn direction(&self, j: usize) -> &[f64] {
        &self.directions[j]
    }

    /// The network's code for a spectrum of the decoder's recipe (k eigenvalues in 1/m², ascending;
    /// λ2..λk positive). `label` names the spectrum in errors.
    pub fn code(&self, eigenvalues: &[f64], label: &str) -> Result<Vec<f64>, ReconstructError> {
        let k = self.info.recipe.k;
        if eigenvalues.len() != k {
            return Err(ReconstructError::Length {
                label: label.to_string(),
                expected: k,
                found: eigenvalues.len(),
            });
        }
        if let Some((i, &v)) = eigenvalues
            .iter()
            .enumerate()
            .skip(1)
            .find(|(_, v)| !(v.is_finite() && **v > 0.0))
        {
            return Err(ReconstructError::Eigenvalue {
                label: label.to_string(),
                index: i + 1,
                value: v,
            });
        }
        let mut x: Vec<f64> = eigenvalues[1..]
            .iter()
            .zip(self.feature_mean.iter().zip(&self.feature_sd))
            .map(|(&l, (m, s))| (l.ln() - m) / s)
            .collect();
        for (i, layer) in self.layers.iter().enumerate() {
            let mut y: Vec<f64> = layer
                .weight
                .chunks_exact(layer.cols)
                .zip(&layer.bias)
                .map(|(row, &b)| {
                    row.iter()
                        .zip(&x)
                        .map(|(&w, &v)| f64::from(w) * v)
                        .sum::<f64>()
                        + f64::from(b)
                })
                .collect();
            if i + 1 < self.layers.len() {
                for v in &mut y {
                    *v = 0.5 * *v * (1.0 + libm::erf(*v / std::f64::consts::SQRT_2));
                }
            }
            x = y;
        }
        Ok(x)
    }

    /// The body of `code`: mean + Σ_j c_j · sd_j · basis_j, one position per template vertex.
    pub fn vertices(&self, code: &[f64]) -> Vec<[f64; 3]> {
        assert_eq!(code.len(), self.components(), "one number per component");
        let mut flat = self.mean.clone();
        for (&c, d) in code.iter().zip(&self.directions) {
            for (v, &x) in flat.iter_mut().zip(d) {
                *v += c * x;
            }
        }
        flat.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect()
    }

    /// The body of `code` as a mesh (the template's connectivity, its edge table reused).
    pub fn mesh(&self, code: &[f64]) -> Result<Mesh, ReconstructError> {
        self.base
            .with_positions(self.vertices(code))
            .map_err(|e| ReconstructError::Body(e.to_string()))
    }
}
