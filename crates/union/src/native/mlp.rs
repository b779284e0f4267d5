//! The `mlp` variant's forward pass (`UnionMLP` in `python_train/specunion_train/model.py`): the
//! default variant's contract (shared scale, softplus offsets, exact commutativity) around an MLP.
//!
//! For one pair of spectra λA, λB (k values each, f32):
//! - s = max(λA_k, λB_k, 1e-12); features f(λ) = ln(max(λ / s, 1e-4)), one per eigenvalue;
//! - z = g([f(λA) ‖ f(λB)]) + g([f(λB) ‖ f(λA)]), where g is `mlp_depth` × (Linear, GELU) of
//!   width `mlp_width` on the 2k features, GELU(x) = x/2 · (1 + erf(x / √2)) (PyTorch's exact one,
//!   erf to 1e-7: [`super::kernels::gelu`]);
//! - out_i = Σ_{j≤i} softplus(ρ(z)_j) · s / input_gain, ρ a Linear (width → k).
//!
//! Weights: `g.{3i}.weight` and `g.{3i}.bias` (the Linear layers of the nn.Sequential, whose
//! GELU and Dropout take the indices between), `rho.weight`, `rho.bias`. Cost for the shipped
//! 3 × 512 network: 1.1 M multiply-adds and 3,072 erf per pair; the pairs of a chunk run as the
//! rows of one matrix product per layer, both orders at once.

use super::kernels::{gelu, linear, softplus, Epilogue, Linear};
use super::{Architecture, Forward, Weights, PAIRS_PER_TASK};
use crate::error::WeightsError;

/// The floor of λ / s under the logarithm (model.py's `LOG_FLOOR`).
const LOG_FLOOR: f32 = 1e-4;

/// The loaded MLP: every Linear weight in the kernels' panel layout.
pub(super) struct MlpNet {
    k: usize,
    hidden: Vec<Linear>,
    rho: Linear,
    input_gain: f32,
}

impl std::fmt::Debug for MlpNet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MlpNet")
            .field("k", &self.k)
            .field("width", &self.width())
            .field("depth", &self.hidden.len())
            .field("input_gain", &self.input_gain)
            .finish_non_exhaustive()
    }
}

impl MlpNet {
    /// The network of `a` (variant `mlp`) from the file's weights.
    pub(super) fn load(w: &Weights, a: &Architecture) -> Result<Self, WeightsError> {
        let (k, width, depth) = (a.k, a.mlp_width, a.mlp_depth);
        if width == 0 || depth == 0 {
            return Err(WeightsError::Config(format!(
                "has mlp_width {width}, mlp_depth {depth}: the mlp variant needs both positive"
            )));
        }
        let hidden = (0..depth)
            .map(|i| {
                let n_in = if i == 0 { 2 * k } else { width };
                w.linear(&format!("g.{}", 3 * i), n_in, width)
            })
            .collect::<Result<Vec<_>, _>>()?;
        w.nothing_under(&format!("g.{}.", 3 * depth))?;
        Ok(MlpNet {
            k,
            hidden,
            rho: w.linear("rho", width, k)?,
            input_gain: a.input_gain,
        })
    }

    fn width(&self) -> usize {
        self.rho.n_in
    }
}

impl Forward for MlpNet {
    type Scratch = Scratch;

    fn scratch(&self) -> Scratch {
        let rows = 2 * PAIRS_PER_TASK;
        Scratch {
            x: vec![0.0; rows * 2 * self.k],
            h: [
                vec![0.0; rows * self.width()],
                vec![0.0; rows * self.width()],
            ],
            offsets: vec![0.0; PAIRS_PER_TASK * self.k],
        }
    }

    fn pairs(&self, a: &[f32], b: &[f32], out: &mut [f32], s: &mut Scratch) {
        let (k, width) = (self.k, self.width());
        let n = out.len() / k;
        debug_assert!(
            n <= PAIRS_PER_TASK,
            "run_chunked hands out chunks of at most PAIRS_PER_TASK"
        );
        let rows = 2 * n;
        // Row 2p is [f(λA) ‖ f(λB)] of pair p, row 2p + 1 is [f(λB) ‖ f(λA)].
        let mut scales = [0.0f32; PAIRS_PER_TASK];
        for (p, (a, b)) in a.chunks_exact(k).zip(b.chunks_exact(k)).enumerate() {
            let scale = a[k - 1].max(b[k - 1]).max(1e-12);
            scales[p] = scale;
            let (ab, ba) = s.x[2 * p * 2 * k..][..4 * k].split_at_mut(2 * k);
            for i in 0..k {
                let fa = (a[i] / scale).max(LOG_FLOOR).ln();
                let fb = (b[i] / scale).max(LOG_FLOOR).ln();
                (ab[i], ab[k + i], ba[i], ba[k + i]) = (fa, fb, fb, fa);
            }
        }
        let [h, spare] = &mut s.h;
        let mut input: &[f32] = &s.x;
        for layer in &self.hidden {
            linear(
                input,
                layer.n_in,
                rows,
                layer,
                spare,
                width,
                Epilogue::Store,
            );
            gelu(&mut spare[..rows * width]);
            std::mem::swap(h, spare);
            input = h;
        }
        // z_p = g(a, b) + g(b, a): one addition of two numbers, so U(a, b) = U(b, a) bitwise.
        for p in 0..n {
            let (ab, ba) = h[2 * p * width..][..2 * width].split_at(width);
            for ((z, &x), &y) in spare[p * width..][..width].iter_mut().zip(ab).zip(ba) {
                *z = x + y;
            }
        }
        linear(
            spare,
            width,
            n,
            &self.rho,
            &mut s.offsets,
            k,
            Epilogue::Store,
        );
        for ((o, offsets), &scale) in out
            .chunks_exact_mut(k)
            .zip(s.offsets.chunks_exact(k))
            .zip(&scales)
        {
            let factor = scale / self.input_gain;
            let mut total = 0.0f32;
            for (o, &off) in o.iter_mut().zip(offsets) {
                total += softplus(off);
                *o = total * factor;
            }
        }
    }
}

/// The activations of one chunk: features (2 × pairs rows of 2k), two hidden buffers (rows of
/// `width`) used in turn, and the offsets ρ(z) (pairs × k).
pub(super) struct Scratch {
    x: Vec<f32>,
    h: [Vec<f32>; 2],
    offsets: Vec<f32>,
}
