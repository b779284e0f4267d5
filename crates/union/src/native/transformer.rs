//! The transformer variants' forward pass (`transformer`, formerly `default`, and `faithful`; the
//! network is `python_train/specunion_train/model.py`'s).
//!
//! For one pair of spectra λA, λB (k values each, f32):
//! - `transformer` variant: s = max(λA_k, λB_k, 1e-12) / input_gain (`model_config`; 1 when absent),
//!   both divided by s; `faithful`: s = 1, none.
//! - offsets off_1 = λ_1, off_i = λ_i − λ_{i−1}; token i is
//!   ([θ_i ‖ w off_i + b ‖ off_i] + PE_i) · √d.
//! - z = T_A(x1, x2) + T_A(x2, x1), h = T_B(z, z), where T(src, tgt) is torch.nn.Transformer:
//!   post-LN encoder layers x ← LN(x + SA(x)), x ← LN(x + FF(x)) and a final LN give the memory;
//!   decoder layers y ← LN(y + SA(y)), y ← LN(y + MHA(y, memory)), y ← LN(y + FF(y)) and a final
//!   LN give the output; FF(x) = W₂ relu(W₁ x + b₁) + b₂; attention has `n_heads` heads, no mask.
//! - out_i = Σ_{j≤i} softplus(ρ(h_j)) · s (`default`), Σ_{j≤i} ρ(h_j) (`faithful`).
//!
//! Weights: the state_dict keys of `UnionTransformer` and `embed.pe`; the head count and layer
//! counts come from `model_config`. Cost: 7.0 M multiply-adds and 144 000 exponentials per pair,
//! in buffers allocated once per batch chunk.

use super::kernels::{
    attention, dot, heads_minor_inputs, heads_minor_outputs, layer_norm, linear, softplus,
    AttentionScratch, Epilogue, Linear,
};
use super::{Architecture, Forward, Weights};
use crate::error::WeightsError;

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

/// The loaded transformer: every weight in the layout the kernels take (Linear weights in
/// column panels).
pub(super) struct TransformerNet {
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

impl std::fmt::Debug for TransformerNet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TransformerNet")
            .field("k", &self.k)
            .field("d", &self.d)
            .field("heads", &self.heads)
            .field("ff", &self.ff)
            .field("layers", &(self.t_a.encoder.len(), self.t_b.encoder.len()))
            .field("scaled", &self.scaled)
            .finish_non_exhaustive()
    }
}

impl Weights<'_> {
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
        let qkv = Linear::from_transposed(
            &self.transposed(&format!("{prefix}.in_proj_weight"), 3 * d, d)?,
            self.tensor(&format!("{prefix}.in_proj_bias"), &[3 * d])?,
            d,
            3 * d,
        );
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
        let wt = qkv.transposed();
        let columns = |from: usize, to: usize| {
            let part: Vec<f32> = wt
                .chunks_exact(3 * d)
                .flat_map(|row| &row[from..to])
                .copied()
                .collect();
            Linear::from_transposed(&part, qkv.b[from..to].to_vec(), d, to - from)
        };
        Ok(CrossAttention {
            q: columns(0, d),
            kv: columns(d, 3 * d),
            out,
        })
    }

    /// The nn.Transformer `prefix`: `layers` encoder and decoder layers of width d, `heads`
    /// heads and feed-forward width ff. Refuses a file with more layers than `model_config` says
    /// (`prefix.{encoder,decoder}.layers.{layers}.*`).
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
        self.nothing_under(&format!("{prefix}.encoder.layers.{layers}."))?;
        self.nothing_under(&format!("{prefix}.decoder.layers.{layers}."))?;
        Ok(Transformer {
            encoder,
            encoder_norm: self.norm(&format!("{prefix}.encoder.norm"), d)?,
            decoder,
            decoder_norm: self.norm(&format!("{prefix}.decoder.norm"), d)?,
        })
    }
}

impl TransformerNet {
    /// The `default` (`scaled`) or `faithful` network of `a` from the file's weights.
    pub(super) fn load(w: &Weights, a: &Architecture, scaled: bool) -> Result<Self, WeightsError> {
        let (k, d) = (a.k, a.d_model);
        if a.n_heads == 0 || d % a.n_heads != 0 || a.n_index + 1 >= d {
            return Err(WeightsError::Config(format!(
                "has d_model {d}, n_heads {}, n_index {}: not an architecture this engine runs",
                a.n_heads, a.n_index
            )));
        }
        let n_value = d - a.n_index - 1;
        Ok(TransformerNet {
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
        linear(x, d, k, &a.qkv, &mut w.qkv, 3 * d, Epilogue::Store);
        self.attend(&a.out, x, w);
    }

    /// y ← y + MHA(y, mem, mem).
    fn cross_attention(&self, a: &CrossAttention, y: &mut [f32], mem: &[f32], w: &mut Work) {
        let (k, d) = (self.k, self.d);
        linear(y, d, k, &a.q, &mut w.qkv, 3 * d, Epilogue::Store);
        linear(mem, d, k, &a.kv, &mut w.qkv[d..], 3 * d, Epilogue::Store);
        self.attend(&a.out, y, w);
    }

    /// x ← x + out(attention(Q, K, V)) with the queries, keys and values in `w.qkv`, (k × 3d):
    /// columns [0, d), [d, 2d), [2d, 3d).
    fn attend(&self, out: &Linear, x: &mut [f32], w: &mut Work) {
        let (k, d, qkv) = (self.k, self.d, &w.qkv);
        let (q, kk, v) = (&qkv[..], &qkv[d..], &qkv[2 * d..]);
        attention(q, kk, v, 3 * d, k, d, self.heads, &mut w.attn);
        linear(&w.attn.o, d, k, out, x, d, Epilogue::Add);
    }

    /// x ← x + W₂ relu(W₁ x + b₁) + b₂.
    fn feed_forward(&self, f: &FeedForward, x: &mut [f32], w: &mut Work) {
        let (k, d, ff) = (self.k, self.d, f.l1.n_out);
        linear(x, d, k, &f.l1, &mut w.hidden, ff, Epilogue::Relu);
        linear(&w.hidden, ff, k, &f.l2, x, d, Epilogue::Add);
    }
}

impl Forward for TransformerNet {
    type Scratch = Scratch;

    fn scratch(&self) -> Scratch {
        Scratch::new(self)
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
}

/// The activations of one pair, reused across the pairs of a chunk.
pub(super) struct Scratch {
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
    fn new(net: &TransformerNet) -> Self {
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
