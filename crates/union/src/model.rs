//! The ONNX union model: loading, its contract, and inference by the native forward pass or tract.
//!
//! The network runs in f32 on (batch, k) inputs `lambda_a`, `lambda_b` and returns `lambda_union`;
//! everything outside it is f64. Cost per pair: 1.1 M multiply-adds for the shipped MLP (its
//! spread head adds 51 k), 7.0 M for the paper's transformer (two T_A passes and one T_B over 20
//! tokens of width 32). Measured throughput: `benches/RESULTS.md` (*Union model: native and tract
//! against onnxruntime*).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, OnceLock};

use rayon::prelude::*;
use tract_onnx::prelude::*;

use crate::contract::{Contract, Normalization, Unions};
use crate::error::UnionError;
use crate::native::NativeNet;
use crate::spectra::{Provenance, TracedSpectrum};
use crate::uncertainty::Interval;

/// λ1 / λ2 below this: the spectrum of a closed surface ([`looks_closed`]), the gate's rule. A fact
/// about the training set, not about the FEM: python_train's `evaluate.CLOSED` is the same number
/// (`python_train/tests` checks that they agree).
pub const CLOSED_RATIO: f64 = 0.1;

/// Whether ascending eigenvalues look like a closed surface's, λ1 < [`CLOSED_RATIO`] · λ2: its λ1
/// is 0 up to an estimate's error, where a Dirichlet spectrum's λ1 is a sizeable fraction of λ2
/// (λ1 / λ2 ≥ 0.13 for every open union of python_train's 11,520 training pairs).
pub fn looks_closed(eigenvalues: &[f64]) -> bool {
    eigenvalues.len() >= 2 && eigenvalues[0] < CLOSED_RATIO * eigenvalues[1]
}

/// The model compiled into the binary (`crates/union/models/union.onnx`; see the README there).
pub static EMBEDDED_ONNX: &[u8] = include_bytes!("../models/union.onnx");

/// The whole-body model compiled into the binary, the embedded gate's specialist
/// (`crates/union/models/whole_body.onnx`).
pub static EMBEDDED_WHOLE_BODY_ONNX: &[u8] = include_bytes!("../models/whole_body.onnx");

/// Pairs per network call in [`UnionModel::union_batch`]; chunks run in parallel on rayon's pool.
pub const CHUNK: usize = 256;

/// What runs the network. Both read the same ONNX file and agree to 1e-5 (tests/contract.rs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Engine {
    /// The forward pass of the exported architectures written out in Rust ([`crate::native`]),
    /// on the file's named weights; loads in milliseconds, since it builds no graph. Pairs per
    /// second against tract and onnxruntime: `benches/RESULTS.md` (*Union model: native and
    /// tract against onnxruntime*).
    #[default]
    Native,
    /// tract-onnx on the graph as exported: any graph with these inputs and outputs; kept to
    /// check the native pass against. Loading optimizes the graph, which takes seconds on the
    /// transformer's graph (load times: `benches/RESULTS.md`).
    Tract,
}

enum Backend {
    Native(NativeNet),
    Tract(Arc<TypedRunnableModel>),
}

/// A loaded union model: its network and its contract, and optionally a whole-body model behind
/// a gate ([`UnionModel::with_whole_body`]). Cheap to clone and share across threads.
#[derive(Clone)]
pub struct UnionModel {
    backend: Arc<Backend>,
    contract: Arc<Contract>,
    info: Arc<ModelInfo>,
    whole_body: Option<Box<UnionModel>>,
}

/// What identifies a model in provenance and output.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModelInfo {
    /// `embedded` or the file's path.
    pub source: String,
    pub version: String,
    pub variant: String,
    pub train_hash: String,
    /// Which unions it was trained for.
    pub unions: Unions,
    /// The recipe its inputs must have.
    pub recipe: spectrum::Recipe,
    pub normalization: Normalization,
    pub engine: Engine,
    /// Set when the file says it is an untrained placeholder: its outputs are meaningless.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placeholder: Option<String>,
}

impl std::fmt::Debug for UnionModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("UnionModel")
            .field("info", &self.info)
            .field("whole_body", &self.whole_body.as_ref().map(|w| w.info()))
            .finish()
    }
}

impl UnionModel {
    /// The model compiled into the binary, on the native engine; loaded once per process.
    pub fn embedded() -> Result<Self, UnionError> {
        Self::embedded_with(Engine::Native)
    }

    /// The model compiled into the binary on `engine`, alone (no gate); loaded once per process
    /// and engine.
    pub fn embedded_with(engine: Engine) -> Result<Self, UnionError> {
        static CELLS: [OnceLock<Result<UnionModel, String>>; 2] =
            [OnceLock::new(), OnceLock::new()];
        Self::embedded_once(&CELLS, EMBEDDED_ONNX, "embedded", engine)
    }

    /// The whole-body model compiled into the binary on `engine` (every union it predicts is
    /// that of a whole, closed shape); loaded once per process and engine.
    pub fn embedded_whole_body_with(engine: Engine) -> Result<Self, UnionError> {
        static CELLS: [OnceLock<Result<UnionModel, String>>; 2] =
            [OnceLock::new(), OnceLock::new()];
        Self::embedded_once(
            &CELLS,
            EMBEDDED_WHOLE_BODY_ONNX,
            "embedded whole-body",
            engine,
        )
    }

    /// The embedded gate on `engine`: the embedded model, and the embedded whole-body model where
    /// its union is closed ([`UnionModel::with_whole_body`]).
    pub fn embedded_gated_with(engine: Engine) -> Result<Self, UnionError> {
        Self::embedded_with(engine)?.with_whole_body(Self::embedded_whole_body_with(engine)?)
    }

    /// `bytes` loaded on `engine` once per process, in `cells[engine]`.
    fn embedded_once(
        cells: &'static [OnceLock<Result<UnionModel, String>>; 2],
        bytes: &[u8],
        source: &str,
        engine: Engine,
    ) -> Result<Self, UnionError> {
        let cell = &cells[match engine {
            Engine::Native => 0,
            Engine::Tract => 1,
        }];
        cell.get_or_init(|| Self::from_bytes_with(bytes, source, engine).map_err(|e| e.to_string()))
            .clone()
            .map_err(|message| UnionError::Load {
                model: source.into(),
                message,
            })
    }

    /// This model behind a gate with `whole_body`: a union this model predicts closed
    /// ([`looks_closed`], λ1 < 0.1 λ2: the parts cover a whole shape) is predicted
    /// again by `whole_body`, a model of the whole shape (trained on whole-body unions, or to
    /// complete the body from parts that cover most of it, as the embedded one); every other union is
    /// this model's. Parts given as point clouds take the same road as meshes: the embedded models
    /// learned clouds beside meshes, and through the gate the wide world's cloud pairs come out as
    /// close as by the general model alone, and the old dataset's TEST A clouds closer
    /// (`python_train/RESULTS_world.md` and `RESULTS.md`, rows `*_points`).
    /// The gate reads only the two spectra, as the models do.
    /// Refused unless `whole_body` says it is a whole-body model (metadata `unions`) and takes
    /// the same inputs.
    pub fn with_whole_body(self, whole_body: UnionModel) -> Result<Self, UnionError> {
        let refuse = |reason: String| UnionError::Gate {
            general: self.info.source.clone(),
            whole_body: whole_body.info.source.clone(),
            reason,
        };
        let (want, have) = (&self.contract, &whole_body.contract);
        if have.unions != Unions::WholeBody {
            return Err(refuse(
                "it is not a whole-body model (its metadata_props `unions` is not `whole-body`; \
                 export one trained with train.py --closed-only true)"
                    .into(),
            ));
        }
        if (have.recipe, have.normalization) != (want.recipe, want.normalization) {
            return Err(refuse(format!(
                "it takes {:?} spectra under {:?} normalization, the general model {:?} under {:?}",
                have.recipe, have.normalization, want.recipe, want.normalization
            )));
        }
        Ok(UnionModel {
            whole_body: Some(Box::new(whole_body.general())),
            ..self
        })
    }

    /// The whole-body model behind this model's gate, if it has one.
    pub fn whole_body(&self) -> Option<&UnionModel> {
        self.whole_body.as_deref()
    }

    /// This model without its gate: every union its own.
    pub fn general(&self) -> UnionModel {
        UnionModel {
            whole_body: None,
            ..self.clone()
        }
    }

    /// A model from an ONNX file written by `python_train`'s export, on the native engine.
    pub fn from_file(path: &Path) -> Result<Self, UnionError> {
        Self::from_file_with(path, Engine::Native)
    }

    /// A model from an ONNX file on `engine`.
    pub fn from_file_with(path: &Path, engine: Engine) -> Result<Self, UnionError> {
        let bytes = std::fs::read(path).map_err(|source| UnionError::Read {
            path: path.to_owned(),
            source,
        })?;
        Self::from_bytes_with(&bytes, &path.display().to_string(), engine)
    }

    /// A model from ONNX bytes on the native engine; `source` names it in messages and provenance.
    pub fn from_bytes(bytes: &[u8], source: &str) -> Result<Self, UnionError> {
        Self::from_bytes_with(bytes, source, Engine::Native)
    }

    /// A model from ONNX bytes on `engine`.
    pub fn from_bytes_with(bytes: &[u8], source: &str, engine: Engine) -> Result<Self, UnionError> {
        let load = |e: TractError| UnionError::Load {
            model: source.to_owned(),
            message: format!("{e:#}"),
        };
        let onnx = tract_onnx::onnx();
        let proto = onnx.proto_model_for_read(&mut &bytes[..]).map_err(load)?;
        let metadata: BTreeMap<String, String> = proto
            .metadata_props
            .iter()
            .map(|e| (e.key.clone(), e.value.clone()))
            .collect();
        let contract =
            Contract::from_metadata(metadata).map_err(|source_error| UnionError::Contract {
                model: source.to_owned(),
                source: source_error,
            })?;
        let backend = match engine {
            Engine::Native => Backend::Native(NativeNet::from_proto(&proto, &contract).map_err(
                |source_error| UnionError::Weights {
                    model: source.to_owned(),
                    source: source_error,
                },
            )?),
            Engine::Tract => {
                let k = contract.recipe.k;
                let mut model = onnx.model_for_proto_model(&proto).map_err(load)?;
                let batch = model.symbols.sym("batch");
                for input in 0..2 {
                    model
                        .set_input_fact(input, f32::fact([batch.to_dim(), k.to_dim()]).into())
                        .map_err(load)?;
                }
                let plan = model
                    .into_optimized()
                    .and_then(|m| m.into_runnable())
                    .map_err(load)?;
                Backend::Tract(plan)
            }
        };
        let info = ModelInfo {
            source: source.to_owned(),
            version: contract.version.clone(),
            variant: contract.variant.clone(),
            train_hash: contract.train_hash.clone(),
            unions: contract.unions,
            recipe: contract.recipe,
            normalization: contract.normalization,
            engine,
            placeholder: contract.placeholder.clone(),
        };
        Ok(UnionModel {
            backend: Arc::new(backend),
            contract: Arc::new(contract),
            info: Arc::new(info),
            whole_body: None,
        })
    }

    pub fn contract(&self) -> &Contract {
        &self.contract
    }

    pub fn info(&self) -> &ModelInfo {
        &self.info
    }

    pub fn engine(&self) -> Engine {
        self.info.engine
    }

    /// The network itself on `n` pairs: `a` and `b` are row-major (n, k) f32, exactly as the ONNX
    /// graph takes them (no checks, no rescaling). Returns (n, k) row-major.
    pub fn run_f32(&self, a: &[f32], b: &[f32], n: usize) -> Result<Vec<f32>, UnionError> {
        Ok(self.run_network(a, b, n, false)?.0)
    }

    /// [`UnionModel::run_f32`] and, when the file has a spread head, its output `log_sd` (n, k):
    /// ln σᵢ of ln(λᵢ / λ̂ᵢ) ([`crate::uncertainty`]).
    pub fn run_f32_with_spread(
        &self,
        a: &[f32],
        b: &[f32],
        n: usize,
    ) -> Result<(Vec<f32>, Option<Vec<f32>>), UnionError> {
        self.run_network(a, b, n, true)
    }

    /// The union network, and the spread head when `spread` and the file has one (the native
    /// engine runs it only then; tract's graph computes both outputs anyway).
    fn run_network(
        &self,
        a: &[f32],
        b: &[f32],
        n: usize,
        spread: bool,
    ) -> Result<(Vec<f32>, Option<Vec<f32>>), UnionError> {
        let k = self.contract.recipe.k;
        if a.len() != n * k || b.len() != n * k {
            return Err(UnionError::Inference(format!(
                "inputs of {} and {} values for {n} pairs of {k}",
                a.len(),
                b.len()
            )));
        }
        let plan = match &*self.backend {
            Backend::Native(net) => {
                let mut out = vec![0.0; n * k];
                net.run(a, b, &mut out);
                let mut log_sd = vec![0.0; n * k];
                let spread = (spread && net.run_log_sd(a, b, &out, &mut log_sd)).then_some(log_sd);
                return Ok((out, spread));
            }
            Backend::Tract(plan) => plan,
        };
        let fail = |e: TractError| UnionError::Inference(format!("{e:#}"));
        let ta = Tensor::from_shape(&[n, k], a).map_err(fail)?;
        let tb = Tensor::from_shape(&[n, k], b).map_err(fail)?;
        let out = plan.run(tvec!(ta.into(), tb.into())).map_err(fail)?;
        let mut outputs = Vec::with_capacity(2);
        for (i, tensor) in out.iter().enumerate().take(2) {
            let view = tensor.to_plain_array_view::<f32>().map_err(fail)?;
            if view.len() != n * k {
                return Err(UnionError::Inference(format!(
                    "the model's output {i} has shape {:?}, expected [{n}, {k}]",
                    view.shape()
                )));
            }
            outputs.push(view.iter().copied().collect::<Vec<f32>>());
        }
        let spread = (spread && self.contract.spread.is_some() && outputs.len() == 2)
            .then(|| outputs.remove(1));
        Ok((outputs.remove(0), spread))
    }

    /// `s` as this model takes it: cut to its first k eigenvalues when it holds more of the same
    /// operator ([`TracedSpectrum::leading`]: an index's k = 50 row, a `spectrum -k 30` file), otherwise
    /// as it is ([`UnionModel::check`] then refuses what does not fit).
    pub fn conform(&self, s: TracedSpectrum) -> TracedSpectrum {
        s.leading(&self.contract.recipe).unwrap_or(s)
    }

    /// Checks that `s` is something the model can take: its recipe, k eigenvalues, finite, ascending.
    pub fn check(&self, s: &TracedSpectrum) -> Result<(), UnionError> {
        let label = || s.label();
        self.contract
            .check(&s.recipe)
            .map_err(|source| UnionError::Recipe {
                label: label(),
                source,
            })?;
        let k = self.contract.recipe.k;
        if s.eigenvalues.len() != k {
            return Err(UnionError::Length {
                label: label(),
                expected: k,
                found: s.eigenvalues.len(),
                hint: if s.eigenvalues.len() < k {
                    " (the mesh has fewer unknowns than k: use a finer mesh)"
                } else {
                    ""
                },
            });
        }
        for (i, &v) in s.eigenvalues.iter().enumerate() {
            if !v.is_finite() {
                return Err(UnionError::NonFinite {
                    label: label(),
                    index: i + 1,
                    value: v,
                });
            }
            if i > 0 && v < s.eigenvalues[i - 1] {
                return Err(UnionError::NotAscending {
                    label: label(),
                    index: i,
                    previous: s.eigenvalues[i - 1],
                    value: v,
                });
            }
        }
        Ok(())
    }

    /// U(a, b): the spectrum of the union of the two shapes, with provenance (both inputs, this
    /// model). Exactly commutative: `union(a, b)` and `union(b, a)` are bitwise equal.
    pub fn union(
        &self,
        a: &TracedSpectrum,
        b: &TracedSpectrum,
    ) -> Result<TracedSpectrum, UnionError> {
        let mut out = self.union_batch(&[(a, b)])?;
        Ok(out.remove(0))
    }

    /// Many unions at once: chunks of [`CHUNK`] pairs, run in parallel on the current rayon pool;
    /// behind a gate, the closed ones again by the whole-body model (each result's provenance
    /// names the model that gave it). Every pair is checked first; the first bad one is the error.
    /// A pair's result does not depend on the batch it is in (checked in the tests).
    pub fn union_batch(
        &self,
        pairs: &[(&TracedSpectrum, &TracedSpectrum)],
    ) -> Result<Vec<TracedSpectrum>, UnionError> {
        for (a, b) in pairs {
            self.check(a)?;
            self.check(b)?;
        }
        let mut rows = self.predict(pairs)?;
        let mut by = vec![self; pairs.len()];
        if let Some(whole_body) = &self.whole_body {
            let closed: Vec<usize> = (0..rows.len())
                .filter(|&i| looks_closed(&rows[i].0))
                .collect();
            let again: Vec<_> = closed.iter().map(|&i| pairs[i]).collect();
            for (&i, row) in closed.iter().zip(whole_body.predict(&again)?) {
                rows[i] = row;
                by[i] = &**whole_body;
            }
        }
        Ok(rows
            .into_iter()
            .zip(pairs)
            .zip(by)
            .map(|(((eigenvalues, log_sd), (a, b)), model)| {
                let interval = model
                    .contract
                    .spread
                    .as_ref()
                    .zip(log_sd)
                    .map(|(c, log_sd)| {
                        let own = c.half_widths(&log_sd, !meshes_only((a, b)));
                        Interval::new(own, [a.interval.as_ref(), b.interval.as_ref()], c)
                    });
                TracedSpectrum {
                    eigenvalues,
                    recipe: union_recipe(self.contract.recipe, (a, b)),
                    provenance: Provenance::Union {
                        model: Box::new((*model.info).clone()),
                        inputs: Box::new([a.provenance.clone(), b.provenance.clone()]),
                    },
                    interval,
                }
            })
            .collect())
    }

    /// This network's unions of checked pairs, in f64: the inputs divided by their shared scale,
    /// run in f32 chunks of [`CHUNK`] in parallel, the outputs scaled back; with each, the spread
    /// head's ln σ when the file has one (scale-free: nothing to scale back).
    fn predict(
        &self,
        pairs: &[(&TracedSpectrum, &TracedSpectrum)],
    ) -> Result<Vec<Prediction>, UnionError> {
        let k = self.contract.recipe.k;
        let scales = pairs
            .iter()
            .map(|(a, b)| self.scale(a, b))
            .collect::<Result<Vec<f64>, UnionError>>()?;
        let indices: Vec<usize> = (0..pairs.len()).collect();
        let chunks: Vec<Vec<Prediction>> = indices
            .par_chunks(CHUNK)
            .map(|chunk| {
                let n = chunk.len();
                let mut a = Vec::with_capacity(n * k);
                let mut b = Vec::with_capacity(n * k);
                for &i in chunk {
                    let s = scales[i];
                    a.extend(pairs[i].0.eigenvalues.iter().map(|&v| (v / s) as f32));
                    b.extend(pairs[i].1.eigenvalues.iter().map(|&v| (v / s) as f32));
                }
                let (out, log_sd) = self.run_f32_with_spread(&a, &b, n)?;
                Ok(out
                    .chunks(k)
                    .zip(chunk)
                    .enumerate()
                    .map(|(p, (row, &i))| {
                        let eigenvalues = row.iter().map(|&v| v as f64 * scales[i]).collect();
                        (
                            eigenvalues,
                            log_sd.as_ref().map(|l| l[p * k..][..k].to_vec()),
                        )
                    })
                    .collect())
            })
            .collect::<Result<_, UnionError>>()?;
        Ok(chunks.into_iter().flatten().collect())
    }

    /// The f64 factor taken out before the f32 network and put back after: the larger λ_k under
    /// shared-scale normalization (so the network sees numbers in [0, 1] whatever the units), 1
    /// for a model that takes raw eigenvalues.
    fn scale(&self, a: &TracedSpectrum, b: &TracedSpectrum) -> Result<f64, UnionError> {
        if self.contract.normalization == Normalization::None {
            return Ok(1.0);
        }
        let k = self.contract.recipe.k;
        let s = a.eigenvalues[k - 1].max(b.eigenvalues[k - 1]);
        if s > 0.0 {
            Ok(s)
        } else {
            Err(UnionError::ZeroScale {
                a: a.label(),
                b: b.label(),
                scale: s,
            })
        }
    }
}

/// A network's union of one pair (f64) and its spread head's ln σ (f32, when it has one).
type Prediction = (Vec<f64>, Option<Vec<f32>>);

/// Whether neither spectrum of a pair is a point cloud's.
fn meshes_only((a, b): (&TracedSpectrum, &TracedSpectrum)) -> bool {
    [a, b]
        .iter()
        .all(|s| s.recipe.laplacian != spectrum::LaplacianKind::PointCloud)
}

/// The recipe a union is reported with: the model's, marked a point cloud's when a part was one
/// (what the union was made from, carried through a chain's later steps).
fn union_recipe(
    model: spectrum::Recipe,
    pair: (&TracedSpectrum, &TracedSpectrum),
) -> spectrum::Recipe {
    spectrum::Recipe {
        laplacian: if meshes_only(pair) {
            model.laplacian
        } else {
            spectrum::LaplacianKind::PointCloud
        },
        ..model
    }
}

#[cfg(test)]
mod tests {
    /// The gate's (and the hybrid method's) rule: λ1 < 0.1 λ2 is closed (moved with the rule from
    /// the localize crate, where the hybrid method asked it as `prefer_model`).
    #[test]
    fn only_closed_model_unions_are_kept() {
        let prefer_model = super::looks_closed;
        assert!(prefer_model(&[0.0, 2.0, 3.0]));
        assert!(prefer_model(&[0.15, 2.0, 3.0]));
        assert!(!prefer_model(&[0.3, 2.0, 3.0]));
        assert!(!prefer_model(&[1.0, 2.0, 3.0]));
    }
}
