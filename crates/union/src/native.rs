//! The union network's forward pass, written out for its fixed architecture (DESIGN.md §2) and
//! run on the weights of the ONNX file: the default [`crate::Engine`], about 20× faster than
//! tract (crate docs, "Speed").
//!
//! For one pair of spectra λA, λB (k values each, f32):
//! - `default` variant: s = max(λA_k, λB_k, 1e-12) / input_gain (`model_config`; 1 when absent),
//!   both divided by s; `faithful`: s = 1, none.
//! - offsets off_1 = λ_1, off_i = λ_i − λ_{i−1}; token i is
//!   ([θ_i ‖ w off_i + b ‖ off_i] + PE_i) · √d.
//! - z = T_A(x1, x2) + T_A(x2, x1), h = T_B(z, z), where T(src, tgt) is torch.nn.Transformer:
//!   post-LN encoder layers x ← LN(x + SA(x)), x ← LN(x + FF(x)) and a final LN give the memory;
//!   decoder layers y ← LN(y + SA(y)), y ← LN(y + MHA(y, memory)), y ← LN(y + FF(y)) and a final
//!   LN give the output; FF(x) = W₂ relu(W₁ x + b₁) + b₂; attention has `n_heads` heads, no mask.
//! - out_i = Σ_{j≤i} softplus(ρ(h_j)) · s (`default`), Σ_{j≤i} ρ(h_j) (`faithful`).
//!
//! The weights are the file's initializers, by the names `python_train/specunion_train/export.py`
//! gives them: the PyTorch state_dict key, or `<key>.T` for a stored transpose, and `embed.pe`;
//! the head count and layer counts come from the `model_config` metadata. Every tensor is checked
//! for presence and shape at load time ([`WeightsError`]). Cost: 7.0 M multiply-adds and 144 000
//! exponentials per pair, in buffers allocated once per batch chunk; pairs run in parallel on
//! rayon's pool in chunks of [`PAIRS_PER_TASK`]. Agreement with tract: `tests/contract.rs`.

mod kernels;
mod simd;

use std::collections::HashMap;

use rayon::prelude::*;
use tract_onnx::pb::{ModelProto, TensorProto};

use crate::contract::Contract;
use crate::error::WeightsError;
use kernels::{
    attention, dot, heads_minor_inputs, heads_minor_outputs, layer_norm, linear, softplus,
    AttentionScratch, Epilogue, Linear,
};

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
}

fn unit_gain() -> f32 {
    1.0
}

#[derive(Debug, Clone)]
struct Norm {
    w: Vec<f32>,
    b: Vec<f32>,
}

/// nn.MultiheadAttention on one sequence: the (d → 3d) input projection gives query, key and
/// value, then the output projection; both permuted to the heads-minor feature order that
/// [`kernels::attention`] takes.
#[derive(Debug, Clone)]
struct SelfAttention {
    qkv: Linear,
    out: Linear,
}

/// nn.MultiheadAttention of a decoder sequence on the memory: the same input projection split
/// into its query rows (d → d) and its key and value rows (d → 2d).
#[derive(Debug, Clone)]
struct CrossAttention {
    q: Linear,
    kv: Linear,
    out: Linear,
}

/// FF(x) = W₂ relu(W₁ x + b₁) + b₂.
#[derive(Debug, Clone)]
struct FeedForward {
    l1: Linear,
    l2: Linear,
}

#[derive(Debug, Clone)]
struct EncoderLayer {
    attn: SelfAttention,
    norm1: Norm,
    ff: FeedForward,
    norm2: Norm,
}

#[derive(Debug, Clone)]
struct DecoderLayer {
    attn: SelfAttention,
    norm1: Norm,
    cross: CrossAttention,
    norm2: Norm,
    ff: FeedForward,
    norm3: Norm,
}

/// One torch.nn.Transformer.
#[derive(Debug, Clone)]
struct Transformer {
    encoder: Vec<EncoderLayer>,
    encoder_norm: Norm,
    decoder: Vec<DecoderLayer>,
    decoder_norm: Norm,
}

/// The loaded network: every weight in the layout the kernels take (Linear weights as Wᵀ).
pub struct NativeNet {
    k: usize,
    d: usize,
    heads: usize,
    ff: usize,
    /// `default`: shared-scale inputs and softplus offsets; `faithful`: neither.
    scaled: bool,
    /// `default`: the shared scale is max(λA_k, λB_k) / input_gain.
    input_gain: f32,
    /// θ: (k × n_index).
    index: Vec<f32>,
    /// Linear(1 → d − n_index − 1): weight and bias.
    value_w: Vec<f32>,
    value_b: Vec<f32>,
    /// The positional table (k × d).
    pe: Vec<f32>,
    t_a: Transformer,
    t_b: Transformer,
    rho_w: Vec<f32>,
    rho_b: f32,
}

impl std::fmt::Debug for NativeNet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NativeNet")
            .field("k", &self.k)
            .field("d", &self.d)
            .field("heads", &self.heads)
            .field("layers", &(self.t_a.encoder.len(), self.t_b.encoder.len()))
            .field("scaled", &self.scaled)
            .finish_non_exhaustive()
    }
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
        Ok(Linear {
            wt: self.transposed(&format!("{prefix}.weight"), n_out, n_in)?,
            b: self.tensor(&format!("{prefix}.bias"), &[n_out])?,
            n_in,
            n_out,
        })
    }

    /// A layer's `linear1` (d → ff) and `linear2` (ff → d).
    fn feed_forward(&self, layer: &str, d: usize, ff: usize) -> Result<FeedForward, WeightsError> {
        Ok(FeedForward {
            l1: self.linear(&format!("{layer}.linear1"), d, ff)?,
            l2: self.linear(&format!("{layer}.linear2"), ff, d)?,
        })
    }

    fn norm(&self, prefix: &str, d: usize) -> Result<Norm, WeightsError> {
        Ok(Norm {
            w: self.tensor(&format!("{prefix}.weight"), &[d])?,
            b: self.tensor(&format!("{prefix}.bias"), &[d])?,
        })
    }

    /// nn.MultiheadAttention `prefix` with `heads` heads: its input projection (d → 3d) and
    /// output projection, permuted to the heads-minor order.
    fn attention(
        &self,
        prefix: &str,
        d: usize,
        heads: usize,
    ) -> Result<SelfAttention, WeightsError> {
        let qkv = Linear {
            wt: self.transposed(&format!("{prefix}.in_proj_weight"), 3 * d, d)?,
            b: self.tensor(&format!("{prefix}.in_proj_bias"), &[3 * d])?,
            n_in: d,
            n_out: 3 * d,
        };
        let out = self.linear(&format!("{prefix}.out_proj"), d, d)?;
        Ok(SelfAttention {
            qkv: heads_minor_outputs(&qkv, heads),
            out: heads_minor_inputs(&out, heads),
        })
    }

    fn cross_attention(
        &self,
        prefix: &str,
        d: usize,
        heads: usize,
    ) -> Result<CrossAttention, WeightsError> {
        let SelfAttention { qkv, out } = self.attention(prefix, d, heads)?;
        let columns = |from: usize, to: usize| Linear {
            wt: qkv
                .wt
                .chunks_exact(3 * d)
                .flat_map(|row| &row[from..to])
                .copied()
                .collect(),
            b: qkv.b[from..to].to_vec(),
            n_in: d,
            n_out: to - from,
        };
        Ok(CrossAttention {
            q: columns(0, d),
            kv: columns(d, 3 * d),
            out,
        })
    }

    /// Refuses a file with more layers than `model_config` says (`prefix.layers.{n}.*`).
    fn no_layer(&self, prefix: &str, n: usize) -> Result<(), WeightsError> {
        let extra = format!("{prefix}.layers.{n}.");
        match self.by_name.keys().find(|name| name.starts_with(&extra)) {
            Some(name) => Err(WeightsError::Extra(name.to_string())),
            None => Ok(()),
        }
    }

    fn transformer(
        &self,
        prefix: &str,
        layers: usize,
        (d, heads, ff): (usize, usize, usize),
    ) -> Result<Transformer, WeightsError> {
        let encoder = (0..layers)
            .map(|i| {
                let p = format!("{prefix}.encoder.layers.{i}");
                Ok(EncoderLayer {
                    attn: self.attention(&format!("{p}.self_attn"), d, heads)?,
                    norm1: self.norm(&format!("{p}.norm1"), d)?,
                    ff: self.feed_forward(&p, d, ff)?,
                    norm2: self.norm(&format!("{p}.norm2"), d)?,
                })
            })
            .collect::<Result<Vec<_>, WeightsError>>()?;
        let decoder = (0..layers)
            .map(|i| {
                let p = format!("{prefix}.decoder.layers.{i}");
                Ok(DecoderLayer {
                    attn: self.attention(&format!("{p}.self_attn"), d, heads)?,
                    norm1: self.norm(&format!("{p}.norm1"), d)?,
                    cross: self.cross_attention(&format!("{p}.multihead_attn"), d, heads)?,
                    norm2: self.norm(&format!("{p}.norm2"), d)?,
                    ff: self.feed_forward(&p, d, ff)?,
                    norm3: self.norm(&format!("{p}.norm3"), d)?,
                })
            })
            .collect::<Result<Vec<_>, WeightsError>>()?;
        self.no_layer(&format!("{prefix}.encoder"), layers)?;
        self.no_layer(&format!("{prefix}.decoder"), layers)?;
        Ok(Transformer {
            encoder,
            encoder_norm: self.norm(&format!("{prefix}.encoder.norm"), d)?,
            decoder,
            decoder_norm: self.norm(&format!("{prefix}.decoder.norm"), d)?,
        })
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
        let (k, d) = (contract.recipe.k, a.d_model);
        if a.k != k || a.variant != contract.variant {
            return Err(WeightsError::Config(format!(
                "says k = {}, variant {:?}; the contract says k = {k}, variant {:?}",
                a.k, a.variant, contract.variant
            )));
        }
        let scaled = match a.variant.as_str() {
            "default" => true,
            "faithful" => false,
            other => {
                return Err(WeightsError::Config(format!(
                    "has variant {other:?}; the native engine knows `default` and `faithful`"
                )))
            }
        };
        if !(a.input_gain.is_finite() && a.input_gain > 0.0) {
            return Err(WeightsError::Config(format!(
                "has input_gain {}: it must be a positive number",
                a.input_gain
            )));
        }
        if a.n_heads == 0 || d % a.n_heads != 0 || a.n_index + 1 >= d {
            return Err(WeightsError::Config(format!(
                "has d_model {d}, n_heads {}, n_index {}: not an architecture this engine runs",
                a.n_heads, a.n_index
            )));
        }
        let w = Weights::new(proto);
        let n_value = d - a.n_index - 1;
        Ok(NativeNet {
            k,
            d,
            heads: a.n_heads,
            ff: a.a_ff.max(a.b_ff),
            scaled,
            input_gain: a.input_gain,
            index: w.tensor("embed.index", &[k, a.n_index])?,
            value_w: w.transposed("embed.value.weight", n_value, 1)?,
            value_b: w.tensor("embed.value.bias", &[n_value])?,
            pe: w.tensor("embed.pe", &[k, d])?,
            t_a: w.transformer("t_a", a.a_layers, (d, a.n_heads, a.a_ff))?,
            t_b: w.transformer("t_b", a.b_layers, (d, a.n_heads, a.b_ff))?,
            rho_w: w.transposed("rho.weight", 1, d)?,
            rho_b: w.tensor("rho.bias", &[1])?[0],
        })
    }

    /// The network on `n` pairs: `a`, `b` and `out` are row-major (n × k). Chunks of
    /// [`PAIRS_PER_TASK`] pairs run in parallel on the current rayon pool.
    pub fn run(&self, a: &[f32], b: &[f32], out: &mut [f32]) {
        let k = self.k;
        let step = PAIRS_PER_TASK * k;
        if out.len() <= step {
            return self.pairs(a, b, out, &mut Scratch::new(self));
        }
        out.par_chunks_mut(step)
            .zip(a.par_chunks(step).zip(b.par_chunks(step)))
            .for_each_init(
                || Scratch::new(self),
                |s, (o, (a, b))| self.pairs(a, b, o, s),
            );
    }

    fn pairs(&self, a: &[f32], b: &[f32], out: &mut [f32], s: &mut Scratch) {
        let k = self.k;
        for ((a, b), o) in a
            .chunks_exact(k)
            .zip(b.chunks_exact(k))
            .zip(out.chunks_exact_mut(k))
        {
            self.pair(a, b, o, s);
        }
    }

    /// One pair (module docs).
    fn pair(&self, a: &[f32], b: &[f32], out: &mut [f32], s: &mut Scratch) {
        let k = self.k;
        let scale = if self.scaled {
            a[k - 1].max(b[k - 1]).max(1e-12) / self.input_gain
        } else {
            1.0
        };
        self.embed(a, scale, &mut s.x1);
        self.embed(b, scale, &mut s.x2);
        self.transformer(&self.t_a, &s.x1, &s.x2, &mut s.z, &mut s.mem, &mut s.work);
        self.transformer(&self.t_a, &s.x2, &s.x1, &mut s.y, &mut s.mem, &mut s.work);
        for (z, &y) in s.z.iter_mut().zip(&s.y) {
            *z += y;
        }
        self.transformer(&self.t_b, &s.z, &s.z, &mut s.y, &mut s.mem, &mut s.work);
        let mut total = 0.0f32;
        for (o, h) in out.iter_mut().zip(s.y.chunks_exact(self.d)) {
            let off = dot(h, &self.rho_w) + self.rho_b;
            if self.scaled {
                total += softplus(off);
                *o = total * scale;
            } else {
                total += off;
                *o = total;
            }
        }
    }

    /// Tokens of one spectrum into `x` (k × d).
    fn embed(&self, lambda: &[f32], scale: f32, x: &mut [f32]) {
        let (d, n_index) = (self.d, self.index.len() / self.k);
        let root_d = (d as f64).sqrt() as f32;
        let mut previous = 0.0f32;
        for (i, row) in x.chunks_exact_mut(d).enumerate() {
            let lam = if self.scaled {
                lambda[i] / scale
            } else {
                lambda[i]
            };
            let off = if i == 0 { lam } else { lam - previous };
            previous = lam;
            row[..n_index].copy_from_slice(&self.index[i * n_index..][..n_index]);
            for ((r, &w), &b) in row[n_index..d - 1]
                .iter_mut()
                .zip(&self.value_w)
                .zip(&self.value_b)
            {
                *r = off * w + b;
            }
            row[d - 1] = off;
            for (r, &p) in row.iter_mut().zip(&self.pe[i * d..][..d]) {
                *r = (*r + p) * root_d;
            }
        }
    }

    /// T(src, tgt) into `out` (k × d); `mem` holds the encoder's output.
    fn transformer(
        &self,
        t: &Transformer,
        src: &[f32],
        tgt: &[f32],
        out: &mut [f32],
        mem: &mut [f32],
        w: &mut Work,
    ) {
        mem.copy_from_slice(src);
        for layer in &t.encoder {
            self.self_attention(&layer.attn, mem, w);
            layer_norm(mem, &layer.norm1.w, &layer.norm1.b);
            self.feed_forward(&layer.ff, mem, w);
            layer_norm(mem, &layer.norm2.w, &layer.norm2.b);
        }
        layer_norm(mem, &t.encoder_norm.w, &t.encoder_norm.b);
        out.copy_from_slice(tgt);
        for layer in &t.decoder {
            self.self_attention(&layer.attn, out, w);
            layer_norm(out, &layer.norm1.w, &layer.norm1.b);
            self.cross_attention(&layer.cross, out, mem, w);
            layer_norm(out, &layer.norm2.w, &layer.norm2.b);
            self.feed_forward(&layer.ff, out, w);
            layer_norm(out, &layer.norm3.w, &layer.norm3.b);
        }
        layer_norm(out, &t.decoder_norm.w, &t.decoder_norm.b);
    }

    /// x ← x + MHA(x, x, x).
    fn self_attention(&self, a: &SelfAttention, x: &mut [f32], w: &mut Work) {
        let (k, d) = (self.k, self.d);
        linear(x, d, 1, k, &a.qkv, &mut w.qkv, 3 * d, Epilogue::Store);
        self.attend(&a.out, x, w);
    }

    /// y ← y + MHA(y, mem, mem).
    fn cross_attention(&self, a: &CrossAttention, y: &mut [f32], mem: &[f32], w: &mut Work) {
        let (k, d) = (self.k, self.d);
        linear(y, d, 1, k, &a.q, &mut w.qkv, 3 * d, Epilogue::Store);
        linear(mem, d, 1, k, &a.kv, &mut w.qkv[d..], 3 * d, Epilogue::Store);
        self.attend(&a.out, y, w);
    }

    /// x ← x + out(attention(Q, K, V)) with the queries, keys and values in `w.qkv`, (k × 3d):
    /// columns [0, d), [d, 2d), [2d, 3d).
    fn attend(&self, out: &Linear, x: &mut [f32], w: &mut Work) {
        let (k, d, qkv) = (self.k, self.d, &w.qkv);
        let (q, kk, v) = (&qkv[..], &qkv[d..], &qkv[2 * d..]);
        attention(q, kk, v, 3 * d, k, d, self.heads, &mut w.attn);
        linear(&w.attn.o, d, 1, k, out, x, d, Epilogue::Add);
    }

    /// x ← x + W₂ relu(W₁ x + b₁) + b₂.
    fn feed_forward(&self, f: &FeedForward, x: &mut [f32], w: &mut Work) {
        let (k, d, ff) = (self.k, self.d, f.l1.n_out);
        linear(x, d, 1, k, &f.l1, &mut w.hidden, ff, Epilogue::Relu);
        linear(&w.hidden, ff, 1, k, &f.l2, x, d, Epilogue::Add);
    }
}

/// The activations of one pair, reused across the pairs of a chunk.
struct Scratch {
    x1: Vec<f32>,
    x2: Vec<f32>,
    z: Vec<f32>,
    y: Vec<f32>,
    mem: Vec<f32>,
    work: Work,
}

/// What one layer needs beyond its input.
struct Work {
    /// (k × 3d): query, key, value.
    qkv: Vec<f32>,
    /// (k × ff)
    hidden: Vec<f32>,
    attn: AttentionScratch,
}

impl Scratch {
    fn new(net: &NativeNet) -> Self {
        let kd = net.k * net.d;
        Scratch {
            x1: vec![0.0; kd],
            x2: vec![0.0; kd],
            z: vec![0.0; kd],
            y: vec![0.0; kd],
            mem: vec![0.0; kd],
            work: Work {
                qkv: vec![0.0; 3 * kd],
                hidden: vec![0.0; net.k * net.ff],
                attn: AttentionScratch::new(net.k, net.d, net.heads),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use tract_onnx::prelude::*;

    use super::*;

    fn embedded() -> (ModelProto, Contract) {
        let proto = tract_onnx::onnx()
            .proto_model_for_read(&mut &crate::EMBEDDED_ONNX[..])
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

    #[test]
    fn every_tensor_and_the_architecture_are_checked() {
        let (proto, contract) = embedded();
        let net = NativeNet::from_proto(&proto, &contract).unwrap();
        assert_eq!((net.k, net.d, net.heads, net.ff), (20, 32, 8, 64));
        assert_eq!((net.t_a.encoder.len(), net.t_b.decoder.len()), (6, 3));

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

        let e = edited(&proto, &contract, |t, _| {
            let mut extra = t
                .iter()
                .find(|t| t.name == "t_b.encoder.norm.bias")
                .unwrap()
                .clone();
            extra.name = "t_b.encoder.layers.3.norm1.bias".into();
            t.push(extra);
        });
        assert_eq!(
            e,
            WeightsError::Extra("t_b.encoder.layers.3.norm1.bias".into())
        );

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
}
