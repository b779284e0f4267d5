//! The `mlp` variant's forward pass (`UnionMLP` in `python_train/specunion_train/model.py`), the
//! variant that ships: the `transformer` variant's contract (shared scale, softplus offsets, exact
//! commutativity) around an MLP.
//!
//! For one pair of spectra λA, λB (k values each, f32):
//! - s = max(λA_k, λB_k, 1e-12); features f(λ) = ln(max(λ / s, 1e-4)), one per eigenvalue;
//! - z = g([f(λA) ‖ f(λB)]) + g([f(λB) ‖ f(λA)]), where g is `mlp_depth` × (Linear, GELU) of
//!   width `mlp_width` on the 2k features, GELU(x) = x/2 · (1 + erf(x / √2)) (PyTorch's exact one,
//!   erf to 1e-7: [`super::kernels::gelu`]);
//! - out_i = Σ_{j≤i} softplus(ρ(z)_j) · s / input_gain, ρ a Linear (width → k).
//!
//! Weights: `g.{3i}.weight` and `g.{3i}.bias` (the Linear layers of the nn.Sequential, whose
//! GELU and Dropout take the indices between), `rho.weight`, `rho.bias`. A file with a spread
//! head holds it under `spread.` in the same layout (inputs [f(λA) ‖ f(λB) ‖ f(λ̂)], output ln σ as
//! it is; [`MlpNet::load_spread`]). Cost for the shipped
//! 3 × 512 network: 1.1 M multiply-adds and 3,072 erf per pair; the pairs of a chunk run as the
//! rows of one matrix product per layer, both orders at once.

use rayon::prelude::*;

use super::kernels::{gelu, linear, softplus, Epilogue, Linear};
use super::{Architecture, Forward, Weights, PAIRS_PER_TASK};
use crate::error::WeightsError;

/// The floor of λ / s under the logarithm (model.py's `LOG_FLOOR`).
const LOG_FLOOR: f32 = 1e-4;

/// What the last Linear layer's outputs become.
#[derive(Clone, Copy)]
enum Output {
    /// The union: out_i = Σ_{j≤i} softplus(ρ(z)_j) · s / input_gain.
    Offsets { input_gain: f32 },
    /// The spread head's ln σ_i = ρ(z)_i, as they are.
    LogSd,
}

/// The loaded MLP: every Linear weight in the kernels' panel layout.
pub(super) struct MlpNet {
    k: usize,
    /// Feature blocks of k per row: 2 (λA, λB) for the union, 3 (λA, λB, λ̂) for the spread head.
    blocks: usize,
    hidden: Vec<Linear>,
    rho: Linear,
    output: Output,
}

impl std::fmt::Debug for MlpNet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut d = f.debug_struct("MlpNet");
        d.field("k", &self.k)
            .field("width", &self.width())
            .field("depth", &self.hidden.len());
        match self.output {
            Output::Offsets { input_gain } => d.field("input_gain", &input_gain),
            Output::LogSd => d.field("output", &"ln σ"),
        };
        d.finish_non_exhaustive()
    }
}

impl MlpNet {
    /// The network of `a` (variant `mlp`) from the file's weights.
    pub(super) fn load(w: &Weights, a: &Architecture) -> Result<Self, WeightsError> {
        let output = Output::Offsets {
            input_gain: a.input_gain,
        };
        Self::load_under(w, "", a.k, a.mlp_width, a.mlp_depth, output)
    }

    /// The spread head (`SpreadHead` in `python_train/specunion_train/uncertainty.py`) of width ×
    /// depth under the names `spread.*`: ln σ = ρ(g([f(λA) ‖ f(λB) ‖ f(λ̂)]) + g([f(λB) ‖ f(λA) ‖
    /// f(λ̂)])), the same features and the same commutative sum as the union's.
    pub(super) fn load_spread(
        w: &Weights,
        k: usize,
        width: usize,
        depth: usize,
    ) -> Result<Self, WeightsError> {
        Self::load_under(w, "spread.", k, width, depth, Output::LogSd)
    }

    fn load_under(
        w: &Weights,
        prefix: &str,
        k: usize,
        width: usize,
        depth: usize,
        output: Output,
    ) -> Result<Self, WeightsError> {
        if width == 0 || depth == 0 {
            let names = match output {
                Output::Offsets { .. } => ("mlp_width", "mlp_depth"),
                Output::LogSd => ("spread width", "spread depth"),
            };
            return Err(WeightsError::Config(format!(
                "has {} {width}, {} {depth}: an MLP needs both positive",
                names.0, names.1
            )));
        }
        let blocks = match output {
            Output::Offsets { .. } => 2,
            Output::LogSd => 3,
        };
        let hidden = (0..depth)
            .map(|i| {
                let n_in = if i == 0 { blocks * k } else { width };
                w.linear(&format!("{prefix}g.{}", 3 * i), n_in, width)
            })
            .collect::<Result<Vec<_>, _>>()?;
        w.nothing_under(&format!("{prefix}g.{}.", 3 * depth))?;
        Ok(MlpNet {
            k,
            blocks,
            hidden,
            rho: w.linear(&format!("{prefix}rho"), width, k)?,
            output,
        })
    }

    fn width(&self) -> usize {
        self.rho.n_in
    }

    /// The spread head's ln σ for the pairs (a, b) and their unions `u`, in chunks in parallel.
    /// One chunk runs on the calling thread, as `run_chunked` runs the union's.
    pub(super) fn log_sd(&self, a: &[f32], b: &[f32], u: &[f32], out: &mut [f32]) {
        let step = PAIRS_PER_TASK * self.k;
        if out.len() <= step {
            return self.forward(a, b, Some(u), out, &mut self.scratch());
        }
        out.par_chunks_mut(step)
            .zip(
                a.par_chunks(step)
                    .zip(b.par_chunks(step))
                    .zip(u.par_chunks(step)),
            )
            .for_each_init(
                || self.scratch(),
                |s, (o, ((a, b), u))| self.forward(a, b, Some(u), o, s),
            );
    }

    /// One chunk: rows 2p and 2p + 1 are pair p's features in both orders (the union's `u`, for
    /// the spread head, after both), through g, summed, through ρ and the output's epilogue.
    fn forward(&self, a: &[f32], b: &[f32], u: Option<&[f32]>, out: &mut [f32], s: &mut Scratch) {
        let (k, width, n_in) = (self.k, self.width(), self.blocks * self.k);
        let n = out.len() / k;
        debug_assert!(
            n <= PAIRS_PER_TASK,
            "chunks hold at most PAIRS_PER_TASK pairs"
        );
        let rows = 2 * n;
        let mut scales = [0.0f32; PAIRS_PER_TASK];
        for (p, (a, b)) in a.chunks_exact(k).zip(b.chunks_exact(k)).enumerate() {
            let scale = a[k - 1].max(b[k - 1]).max(1e-12);
            scales[p] = scale;
            let (ab, ba) = s.x[2 * p * n_in..][..2 * n_in].split_at_mut(n_in);
            let f = |v: f32| (v / scale).max(LOG_FLOOR).ln();
            for i in 0..k {
                let (fa, fb) = (f(a[i]), f(b[i]));
                (ab[i], ab[k + i], ba[i], ba[k + i]) = (fa, fb, fb, fa);
            }
            if let Some(u) = u {
                for (i, &v) in u[p * k..][..k].iter().enumerate() {
                    (ab[2 * k + i], ba[2 * k + i]) = (f(v), f(v));
                }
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
        match self.output {
            Output::LogSd => out.copy_from_slice(&s.offsets[..n * k]),
            Output::Offsets { input_gain } => {
                for ((o, offsets), &scale) in out
                    .chunks_exact_mut(k)
                    .zip(s.offsets.chunks_exact(k))
                    .zip(&scales)
                {
                    let factor = scale / input_gain;
                    let mut total = 0.0f32;
                    for (o, &off) in o.iter_mut().zip(offsets) {
                        total += softplus(off);
                        *o = total * factor;
                    }
                }
            }
        }
    }
}

impl Forward for MlpNet {
    type Scratch = Scratch;

    fn scratch(&self) -> Scratch {
        let rows = 2 * PAIRS_PER_TASK;
        Scratch {
            x: vec![0.0; rows * self.blocks * self.k],
            h: [
                vec![0.0; rows * self.width()],
                vec![0.0; rows * self.width()],
            ],
            offsets: vec![0.0; PAIRS_PER_TASK * self.k],
        }
    }

    fn pairs(&self, a: &[f32], b: &[f32], out: &mut [f32], s: &mut Scratch) {
        self.forward(a, b, None, out, s)
    }
}

/// The activations of one chunk: features (2 × pairs rows of `blocks` × k), two hidden buffers
/// (rows of `width`) used in turn, and ρ(z) (pairs × k).
pub(super) struct Scratch {
    x: Vec<f32>,
    h: [Vec<f32>; 2],
    offsets: Vec<f32>,
}
