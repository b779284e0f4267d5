//! The union network's forward pass, written out for the architectures `python_train` exports
//! and run on the weights of the ONNX file: the default [`crate::Engine`] (its speed against tract
//! and onnxruntime: `benches/RESULTS.md`, *Union model: native and tract against onnxruntime*).
//!
//! - variant `mlp`, the one that ships: an MLP under the transformer variant's contract (shared
//!   scale, softplus offsets, exact commutativity), `native/mlp.rs`;
//! - variants `transformer` (`default` in files exported before the rename) and `faithful`: the
//!   paper's transformer (`python_train/specunion_train/model.py`), `native/transformer.rs`.
//!
//! The weights are the file's initializers, by the names `python_train/specunion_train/export.py`
//! gives them: the PyTorch state_dict key, or `<key>.T` for a stored transpose, and `embed.pe`;
//! widths and layer counts come from the `model_config` metadata. Every tensor is checked for
//! presence and shape at load time, and a tensor past the stated layer count is refused
//! ([`WeightsError`]). Pairs run in parallel on rayon's pool in chunks of [`PAIRS_PER_TASK`].
//! Agreement with tract and PyTorch: `tests/contract.rs`.

mod kernels;
mod mlp;
mod simd;
mod transformer;

use std::collections::HashMap;

use rayon::prelude::*;
use tract_onnx::pb::{ModelProto, TensorProto};

use crate::contract::Contract;
use crate::error::WeightsError;
use kernels::Linear;
use mlp::MlpNet;
use transformer::TransformerNet;

/// Pairs per rayon task in [`NativeNet::run`]; a batch of at most this many runs on the caller's
/// thread.
pub const PAIRS_PER_TASK: usize = 8;

/// `model_config` as export.py writes it (the ModelConfig dataclass as JSON).
#[derive(Debug, Clone, serde::Deserialize)]
struct Architecture {
    k: usize,
    variant: String,
    d_model: usize,
    n_index: usize,
    n_heads: usize,
    a_layers: usize,
    a_ff: usize,
    b_layers: usize,
    b_ff: usize,
    /// `default`: s = max(λA_k, λB_k) / input_gain (absent in files exported before it existed: 1).
    #[serde(default = "unit_gain")]
    input_gain: f32,
    /// `mlp`: the hidden width and the number of hidden layers (absent in transformer files).
    #[serde(default)]
    mlp_width: usize,
    #[serde(default)]
    mlp_depth: usize,
}

fn unit_gain() -> f32 {
    1.0
}

/// One loaded network of either architecture.
enum Net {
    Transformer(Box<TransformerNet>),
    Mlp(MlpNet),
}

/// The loaded network: every weight in the layout the kernels take (Linear weights in column panels).
pub struct NativeNet {
    k: usize,
    net: Net,
    /// The spread head, when the file has one (metadata `spread_config`).
    spread: Option<MlpNet>,
}

/// The spread head's shape (metadata `spread_config`, written by export.py).
#[derive(Debug, Clone, serde::Deserialize)]
struct SpreadShape {
    width: usize,
    depth: usize,
}

impl std::fmt::Debug for NativeNet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.net {
            Net::Transformer(t) => t.fmt(f),
            Net::Mlp(m) => m.fmt(f),
        }
    }
}

/// A network's forward pass on a chunk of pairs, with buffers reused across chunks.
trait Forward: Sync {
    type Scratch: Send;

    fn scratch(&self) -> Self::Scratch;

    /// The pairs of one chunk: `a`, `b` and `out` are row-major (pairs × k).
    fn pairs(&self, a: &[f32], b: &[f32], out: &mut [f32], s: &mut Self::Scratch);
}

/// `f` on every pair: chunks of [`PAIRS_PER_TASK`] pairs in parallel on the current rayon pool,
/// a batch of at most one chunk on the caller's thread.
fn run_chunked<F: Forward>(f: &F, k: usize, a: &[f32], b: &[f32], out: &mut [f32]) {
    let step = PAIRS_PER_TASK * k;
    if out.len() <= step {
        return f.pairs(a, b, out, &mut f.scratch());
    }
    out.par_chunks_mut(step)
        .zip(a.par_chunks(step).zip(b.par_chunks(step)))
        .for_each_init(|| f.scratch(), |s, (o, (a, b))| f.pairs(a, b, o, s));
}

/// The initializers of one file, by name.
struct Weights<'a> {
    by_name: HashMap<&'a str, &'a TensorProto>,
}

impl<'a> Weights<'a> {
    fn new(proto: &'a ModelProto) -> Self {
        let by_name = proto
            .graph
            .iter()
            .flat_map(|g| &g.initializer)
            .map(|t| (t.name.as_str(), t))
            .collect();
        Weights { by_name }
    }

    fn values(name: &str, t: &TensorProto) -> Result<(Vec<usize>, Vec<f32>), WeightsError> {
        let data = |what: &str| WeightsError::Data {
            name: name.to_owned(),
            what: what.to_owned(),
        };
        if t.data_location == Some(1) {
            return Err(data("stored in an external file"));
        }
        if t.data_type != 1 {
            return Err(data(&format!("of ONNX data type {}", t.data_type)));
        }
        let shape = t
            .dims
            .iter()
            .map(|&n| usize::try_from(n).map_err(|_| data("of negative size")))
            .collect::<Result<Vec<_>, _>>()?;
        let len: usize = shape.iter().product();
        let values: Vec<f32> = if t.raw_data.is_empty() {
            t.float_data.clone()
        } else {
            t.raw_data
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect()
        };
        if values.len() != len || (!t.raw_data.is_empty() && t.raw_data.len() != 4 * len) {
            return Err(data(&format!(
                "{} values for shape {shape:?}",
                values.len()
            )));
        }
        Ok((shape, values))
    }

    /// The tensor `name` with exactly this shape.
    fn tensor(&self, name: &str, expected: &[usize]) -> Result<Vec<f32>, WeightsError> {
        let t = self
            .by_name
            .get(name)
            .ok_or_else(|| WeightsError::Missing(name.to_owned()))?;
        let (shape, values) = Self::values(name, t)?;
        if shape != expected {
            return Err(WeightsError::Shape {
                name: name.to_owned(),
                expected: expected.to_vec(),
                found: shape,
            });
        }
        Ok(values)
    }

    /// The transpose of the (rows × cols) tensor `name`, (cols × rows) row-major, from `name.T`
    /// as stored or from `name` transposed here.
    fn transposed(&self, name: &str, rows: usize, cols: usize) -> Result<Vec<f32>, WeightsError> {
        let stored_t = format!("{name}.T");
        if self.by_name.contains_key(stored_t.as_str()) {
            return self.tensor(&stored_t, &[cols, rows]);
        }
        let w = self.tensor(name, &[rows, cols])?;
        Ok((0..cols * rows)
            .map(|i| w[(i % rows) * cols + i / rows])
            .collect())
    }

    fn linear(&self, prefix: &str, n_in: usize, n_out: usize) -> Result<Linear, WeightsError> {
        Ok(Linear::from_transposed(
            &self.transposed(&format!("{prefix}.weight"), n_out, n_in)?,
            self.tensor(&format!("{prefix}.bias"), &[n_out])?,
            n_in,
            n_out,
        ))
    }

    /// Refuses a file with a tensor whose name starts with `prefix`: a layer past the count that
    /// `model_config` states.
    fn nothing_under(&self, prefix: &str) -> Result<(), WeightsError> {
        match self.by_name.keys().find(|name| name.starts_with(prefix)) {
            Some(name) => Err(WeightsError::Extra(name.to_string())),
            None => Ok(()),
        }
    }
}

impl NativeNet {
    /// Reads the network from a parsed ONNX file and its contract; checks every tensor's shape.
    pub fn from_proto(proto: &ModelProto, contract: &Contract) -> Result<Self, WeightsError> {
        let config = contract
            .metadata
            .get("model_config")
            .ok_or_else(|| WeightsError::Config("is missing".into()))?;
        let a: Architecture = serde_json::from_str(config)
            .map_err(|e| WeightsError::Config(format!("is not the ModelConfig JSON: {e}")))?;
        let k = contract.recipe.k;
        if a.k != k || a.variant != contract.variant {
            return Err(WeightsError::Config(format!(
                "says k = {}, variant {:?}; the contract says k = {k}, variant {:?}",
                a.k, a.variant, contract.variant
            )));
        }
        if !(a.input_gain.is_finite() && a.input_gain > 0.0) {
            return Err(WeightsError::Config(format!(
                "has input_gain {}: it must be a positive number",
                a.input_gain
            )));
        }
        let w = Weights::new(proto);
        let net = match a.variant.as_str() {
            // `default`: the transformer variant's name in files exported before the rename.
            "transformer" | "default" => {
                Net::Transformer(Box::new(TransformerNet::load(&w, &a, true)?))
            }
            "faithful" => Net::Transformer(Box::new(TransformerNet::load(&w, &a, false)?)),
            "mlp" => Net::Mlp(MlpNet::load(&w, &a)?),
            other => {
                return Err(WeightsError::Config(format!(
                    "has variant {other:?}; the native engine knows `transformer` (or `default`), \
                     `faithful` and `mlp`"
                )))
            }
        };
        let spread = match contract.metadata.get("spread_config") {
            None => None,
            Some(json) => {
                let shape: SpreadShape = serde_json::from_str(json).map_err(|e| {
                    WeightsError::Config(format!("spread_config is not the head's shape JSON: {e}"))
                })?;
                Some(MlpNet::load_spread(&w, k, shape.width, shape.depth)?)
            }
        };
        Ok(NativeNet { k, net, spread })
    }

    /// Whether the file has a spread head ([`NativeNet::run_log_sd`]).
    pub fn has_spread(&self) -> bool {
        self.spread.is_some()
    }

    /// The spread head's ln σ (n, k) for the pairs `a`, `b` (n, k) and the unions `u` this network
    /// gave them; false (and `out` untouched) when the file has no head.
    pub fn run_log_sd(&self, a: &[f32], b: &[f32], u: &[f32], out: &mut [f32]) -> bool {
        match &self.spread {
            Some(head) => {
                head.log_sd(a, b, u, out);
                true
            }
            None => false,
        }
    }

    /// The network on `n` pairs: `a`, `b` and `out` are row-major (n × k). Chunks of
    /// [`PAIRS_PER_TASK`] pairs run in parallel on the current rayon pool.
    pub fn run(&self, a: &[f32], b: &[f32], out: &mut [f32]) {
        match &self.net {
            Net::Transformer(t) => run_chunked(&**t, self.k, a, b, out),
            Net::Mlp(m) => run_chunked(m, self.k, a, b, out),
        }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use tract_onnx::prelude::*;

    use super::*;

    /// The transformer shipped before the MLP, kept for the tests of the transformer's code.
    static TRANSFORMER: &[u8] = include_bytes!("../tests/data/transformer.onnx");

    fn parsed(bytes: &[u8]) -> (ModelProto, Contract) {
        let proto = tract_onnx::onnx()
            .proto_model_for_read(&mut &bytes[..])
            .unwrap();
        let metadata: BTreeMap<String, String> = proto
            .metadata_props
            .iter()
            .map(|e| (e.key.clone(), e.value.clone()))
            .collect();
        (proto, Contract::from_metadata(metadata).unwrap())
    }

    fn edited(
        proto: &ModelProto,
        contract: &Contract,
        edit: impl FnOnce(&mut Vec<TensorProto>, &mut BTreeMap<String, String>),
    ) -> WeightsError {
        let mut p = proto.clone();
        let mut c = contract.clone();
        edit(&mut p.graph.as_mut().unwrap().initializer, &mut c.metadata);
        NativeNet::from_proto(&p, &c).unwrap_err()
    }

    /// A copy of tensor `from` named `to`.
    fn renamed(t: &[TensorProto], from: &str, to: &str) -> TensorProto {
        let mut extra = t.iter().find(|t| t.name == from).unwrap().clone();
        extra.name = to.into();
        extra
    }

    /// The portable kernels (the path of CPUs without AVX2 and FMA) reproduce PyTorch on the
    /// committed vectors of both architectures, as the AVX2 path does (tests/contract.rs), and
    /// agree with the AVX2 path to rounding. Chunks of at most PAIRS_PER_TASK pairs, so every
    /// pair runs on this thread, where the portable path is forced.
    #[test]
    fn portable_kernels_reproduce_pytorch() {
        static MLP_VECTORS: &str = include_str!("../models/union_test_vectors.json");
        static TRANSFORMER_VECTORS: &str =
            include_str!("../tests/data/transformer_test_vectors.json");
        for (bytes, vectors) in [
            (crate::EMBEDDED_ONNX, MLP_VECTORS),
            (TRANSFORMER, TRANSFORMER_VECTORS),
        ] {
            let (proto, contract) = parsed(bytes);
            let net = NativeNet::from_proto(&proto, &contract).unwrap();
            let v: serde_json::Value = serde_json::from_str(vectors).unwrap();
            let column = |key: &str| -> Vec<f32> {
                v["pairs"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .flat_map(|p| {
                        p[key]
                            .as_array()
                            .unwrap()
                            .iter()
                            .map(|x| x.as_f64().unwrap() as f32)
                    })
                    .collect()
            };
            let (a, b, want) = (
                column("lambda_a"),
                column("lambda_b"),
                column("lambda_union_pytorch"),
            );
            let run = |portable: bool| -> Vec<f32> {
                simd::FORCE_PORTABLE.with(|f| f.set(portable));
                let mut out = vec![0.0; want.len()];
                let step = PAIRS_PER_TASK * net.k;
                for ((o, a), b) in out.chunks_mut(step).zip(a.chunks(step)).zip(b.chunks(step)) {
                    net.run(a, b, o);
                }
                simd::FORCE_PORTABLE.with(|f| f.set(false));
                out
            };
            let (portable, detected) = (run(true), run(false));
            let scaled = |got: &[f32], want: &[f32]| -> f64 {
                got.iter()
                    .zip(want)
                    .map(|(&g, &w)| (g as f64 - w as f64).abs() / (w.abs() as f64).max(1.0))
                    .fold(0.0, f64::max)
            };
            let (vs_torch, vs_detected) = (scaled(&portable, &want), scaled(&portable, &detected));
            eprintln!("{net:?}: portable vs PyTorch {vs_torch:.3e}, vs the detected path {vs_detected:.3e}");
            assert!(
                vs_torch <= 1e-5 && vs_detected <= 1e-5,
                "{vs_torch:e} {vs_detected:e}"
            );
            // Where the CPU has AVX2 + FMA the two paths round differently (fused multiply-add),
            // so bitwise equality would mean the portable path was not taken.
            #[cfg(target_arch = "x86_64")]
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                assert!(vs_detected > 0.0, "the portable path was not taken");
            }
        }
    }

    #[test]
    fn every_transformer_tensor_and_the_architecture_are_checked() {
        let (proto, contract) = parsed(TRANSFORMER);
        let net = NativeNet::from_proto(&proto, &contract).unwrap();
        let shown = format!("{net:?}");
        assert!(
            shown.starts_with(
                "TransformerNet { k: 20, d: 32, heads: 8, ff: 64, layers: (6, 3), scaled: true"
            ),
            "{shown}"
        );

        let gone = "t_b.decoder.layers.2.norm3.bias";
        let e = edited(&proto, &contract, |t, _| t.retain(|t| t.name != gone));
        assert_eq!(e, WeightsError::Missing(gone.into()));
        assert!(e.to_string().contains("export.py"), "{e}");

        let e = edited(&proto, &contract, |t, _| {
            let w = t
                .iter_mut()
                .find(|t| t.name == "t_a.encoder.layers.0.linear1.weight.T")
                .unwrap();
            w.dims = vec![64, 32];
        });
        assert!(
            matches!(&e, WeightsError::Shape { name, expected, .. }
                if name == "t_a.encoder.layers.0.linear1.weight.T" && expected == &[32, 64]),
            "{e:?}"
        );

        let extra = "t_b.encoder.layers.3.norm1.bias";
        let e = edited(&proto, &contract, |t, _| {
            let copy = renamed(t, "t_b.encoder.norm.bias", extra);
            t.push(copy);
        });
        assert_eq!(e, WeightsError::Extra(extra.into()));

        let e = edited(&proto, &contract, |_, m| {
            m.remove("model_config");
        });
        assert!(matches!(e, WeightsError::Config(_)), "{e:?}");
        let e = edited(&proto, &contract, |_, m| {
            let c = m["model_config"].replace("\"n_heads\": 8", "\"n_heads\": 5");
            m.insert("model_config".into(), c);
        });
        assert!(e.to_string().contains("n_heads 5"), "{e}");
    }

    #[test]
    fn every_mlp_tensor_and_the_architecture_are_checked() {
        let (proto, contract) = parsed(crate::EMBEDDED_ONNX);
        assert_eq!(contract.variant, "mlp");
        let net = NativeNet::from_proto(&proto, &contract).unwrap();
        let shown = format!("{net:?}");
        assert!(
            shown.starts_with("MlpNet { k: 20, width: 512, depth: 3, input_gain: 20.0"),
            "{shown}"
        );

        let e = edited(&proto, &contract, |t, _| t.retain(|t| t.name != "g.6.bias"));
        assert_eq!(e, WeightsError::Missing("g.6.bias".into()));

        // The spread head's tensors are checked alike, and its shape must be the metadata's.
        assert!(net.has_spread());
        let e = edited(&proto, &contract, |t, _| {
            t.retain(|t| t.name != "spread.rho.bias")
        });
        assert_eq!(e, WeightsError::Missing("spread.rho.bias".into()));
        let e = edited(&proto, &contract, |_, m| {
            let c = m["spread_config"].replace("\"depth\": 2", "\"depth\": 1");
            m.insert("spread_config".into(), c);
        });
        assert!(
            matches!(&e, WeightsError::Extra(name) if name.starts_with("spread.g.3.")),
            "{e:?}"
        );

        let e = edited(&proto, &contract, |t, _| {
            t.iter_mut().find(|t| t.name == "g.0.weight").unwrap().dims = vec![40, 512];
        });
        assert!(
            matches!(&e, WeightsError::Shape { name, expected, .. }
                if name == "g.0.weight" && expected == &[512, 40]),
            "{e:?}"
        );

        let e = edited(&proto, &contract, |t, _| {
            let copy = renamed(t, "g.6.weight", "g.9.weight");
            t.push(copy);
        });
        assert_eq!(e, WeightsError::Extra("g.9.weight".into()));

        let e = edited(&proto, &contract, |_, m| {
            let c = m["model_config"].replace("\"mlp_depth\": 3", "\"mlp_depth\": 0");
            m.insert("model_config".into(), c);
        });
        assert!(e.to_string().contains("mlp_depth 0"), "{e}");
        let e = edited(&proto, &contract, |_, m| {
            let c = m["model_config"].replace("\"variant\": \"mlp\"", "\"variant\": \"rnn\"");
            m.insert("model_config".into(), c);
            m.insert("variant".into(), "rnn".into());
        });
        assert!(e.to_string().contains("\"rnn\""), "{e}");
    }
}
