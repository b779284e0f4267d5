"""The spectral union operator U(λA, λB) → λ(A ∪ B): the network of the paper and two of ours.

Variants, named for their architecture (``ModelConfig.variant``):

- ``faithful``: the authors' UnionTransformerV6. Spectra become offsets (off_1 = λ_1, off_i = λ_i − λ_{i−1});
  token i = [learned 16-vector for i ‖ Linear(1→15)(off_i) ‖ off_i] + sinusoidal position, dropout, ×√32;
  z = T_A(x1, x2) + T_A(x2, x1) (exactly commutative); T_B(z, z); ρ = Linear(32→1) per token gives the
  predicted offsets, whose cumulative sum is the predicted spectrum. No sign constraint.
- ``transformer`` (called ``default`` in files written before the rename, still read): the same network
  plus (1) non-negative offsets (softplus on ρ), so the output ascends, and (2) exact scale
  equivariance: both inputs are divided by one shared scale s = max(λA_k, λB_k), the network runs on
  dimensionless numbers, the output is multiplied by s. Hence U(cλA, cλB) = c·U(λA, λB) for every
  c > 0 (a mesh scaled by t has eigenvalues divided by t²), up to float rounding.
- ``mlp``, the network of both shipped models (``configs/general.json``, ``configs/completion.json``;
  exported as ``crates/union/models/union.onnx`` and ``whole_body.onnx``): the transformer variant's
  contract (shared scale s, softplus offsets, exact commutativity) around a plain MLP g on
  [ln(λA/s) ‖ ln(λB/s)] (each held to ``LOG_FLOOR`` so that a zero eigenvalue stays finite),
  z = g(a, b) + g(b, a), offsets = softplus(W z) × s / input_gain. Its accuracy beside the transformer's: python_train/RESULTS.md.

All are exactly commutative in eval mode: the two passes are summed, and float addition commutes.
``build_model`` picks the class from ``ModelConfig.variant``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F


@dataclass
class ModelConfig:
    # "transformer" (shared scale), "faithful" (the paper's, raw eigenvalues) or "mlp" (the shipped models')
    variant: str = "transformer"
    k: int = 20
    d_model: int = 32
    n_index: int = 16  # width of the learned per-index vector θ_a^i
    n_heads: int = 8
    a_layers: int = 6  # T_A: this many encoder and this many decoder layers
    a_ff: int = 64
    b_layers: int = 3  # T_B
    b_ff: int = 32
    dropout: float = 0.1
    # transformer variant: the shared scale is s = max(λA_k, λB_k) / input_gain, so that the normalized
    # offsets are O(1) (with gain 1 they are ~1/k, and the value channel drowns under the positional code)
    input_gain: float = 1.0
    # mlp variant: hidden width and number of hidden layers
    mlp_width: int = 512
    mlp_depth: int = 3

    def __post_init__(self):
        # Checkpoints and ONNX files written before the variants were named for their architecture
        # call the shared-scale transformer "default".
        if self.variant == "default":
            self.variant = "transformer"


def offsets(lam: torch.Tensor) -> torch.Tensor:
    """off_1 = λ_1, off_i = λ_i − λ_{i−1}; lam is (batch, k)."""
    return torch.cat([lam[..., :1], lam[..., 1:] - lam[..., :-1]], dim=-1)  # (torch.diff has no ONNX op)


def sinusoidal_encoding(k: int, d: int) -> torch.Tensor:
    """The usual (Vaswani et al.) table: pe[i, 2j] = sin(i / 10000^(2j/d)), pe[i, 2j+1] = cos(...)."""
    pos = torch.arange(k, dtype=torch.float32)[:, None]
    div = torch.exp(torch.arange(0, d, 2, dtype=torch.float32) * (-math.log(10000.0) / d))
    pe = torch.zeros(k, d)
    pe[:, 0::2] = torch.sin(pos * div)
    pe[:, 1::2] = torch.cos(pos * div)
    return pe


class OffsetEmbedding(nn.Module):
    """off_i ↦ ([θ_a^i ‖ θ_b off_i + b ‖ off_i] + PE_i) → dropout → ×√d."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.index = nn.Parameter(torch.randn(cfg.k, cfg.n_index) * 0.02)
        self.value = nn.Linear(1, cfg.d_model - cfg.n_index - 1)
        self.register_buffer("pe", sinusoidal_encoding(cfg.k, cfg.d_model), persistent=False)
        self.drop = nn.Dropout(cfg.dropout)
        self.scale = math.sqrt(cfg.d_model)

    def forward(self, off: torch.Tensor) -> torch.Tensor:
        b, k = off.shape
        v = off[..., None]
        tok = torch.cat([self.index.expand(b, k, -1), self.value(v), v], dim=-1)
        return self.drop(tok + self.pe) * self.scale


class UnionTransformer(nn.Module):
    """U(λA, λB): two (batch, k) ascending spectra in, one (batch, k) spectrum out."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        if cfg.variant not in ("transformer", "faithful"):
            raise ValueError(f"unknown variant {cfg.variant!r}; use 'transformer' or 'faithful'")
        self.cfg = cfg
        self.embed = OffsetEmbedding(cfg)
        self.t_a = nn.Transformer(
            d_model=cfg.d_model, nhead=cfg.n_heads, num_encoder_layers=cfg.a_layers,
            num_decoder_layers=cfg.a_layers, dim_feedforward=cfg.a_ff, dropout=cfg.dropout,
            batch_first=True,
        )
        self.t_b = nn.Transformer(
            d_model=cfg.d_model, nhead=cfg.n_heads, num_encoder_layers=cfg.b_layers,
            num_decoder_layers=cfg.b_layers, dim_feedforward=cfg.b_ff, dropout=cfg.dropout,
            batch_first=True,
        )
        self.rho = nn.Linear(cfg.d_model, 1)
        if cfg.variant == "transformer":
            # softplus(−3.5) ≈ 0.03: a union's offsets are a few hundredths of the input scale.
            nn.init.constant_(self.rho.bias, -3.5)

    def forward(self, lam_a: torch.Tensor, lam_b: torch.Tensor) -> torch.Tensor:
        if self.cfg.variant == "transformer":
            # One shared positive scale from both inputs: the larger λ_k.
            s = torch.maximum(lam_a[..., -1:], lam_b[..., -1:]).clamp_min(1e-12) / self.cfg.input_gain
            lam_a, lam_b = lam_a / s, lam_b / s
        x1, x2 = self.embed(offsets(lam_a)), self.embed(offsets(lam_b))
        z = self.t_a(x1, x2) + self.t_a(x2, x1)
        h = self.t_b(z, z)
        off = self.rho(h)[..., 0]
        if self.cfg.variant == "transformer":
            return torch.cumsum(F.softplus(off), dim=-1) * s
        return torch.cumsum(off, dim=-1)


LOG_FLOOR = 1e-4  # mlp variant: λ/s is held to this before the logarithm (a closed part's λ_1 = 0)


class UnionMLP(nn.Module):
    """U(λA, λB) by an MLP (variant ``mlp``; see the module doc): same inputs, outputs and contract as
    the transformer variant."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        if cfg.variant != "mlp":
            raise ValueError(f"UnionMLP is the 'mlp' variant, not {cfg.variant!r}")
        self.cfg = cfg
        layers: list[nn.Module] = []
        width = 2 * cfg.k
        for _ in range(cfg.mlp_depth):
            layers += [nn.Linear(width, cfg.mlp_width), nn.GELU(), nn.Dropout(cfg.dropout)]
            width = cfg.mlp_width
        self.g = nn.Sequential(*layers)
        self.rho = nn.Linear(width, cfg.k)

    def forward(self, lam_a: torch.Tensor, lam_b: torch.Tensor) -> torch.Tensor:
        s = torch.maximum(lam_a[..., -1:], lam_b[..., -1:]).clamp_min(1e-12)
        fa = torch.log(torch.clamp(lam_a / s, min=LOG_FLOOR))
        fb = torch.log(torch.clamp(lam_b / s, min=LOG_FLOOR))
        z = self.g(torch.cat([fa, fb], dim=-1)) + self.g(torch.cat([fb, fa], dim=-1))
        return torch.cumsum(F.softplus(self.rho(z)), dim=-1) * (s / self.cfg.input_gain)


def build_model(cfg: ModelConfig) -> nn.Module:
    """The network of ``cfg.variant``: UnionTransformer (transformer, faithful) or UnionMLP (mlp)."""
    return UnionMLP(cfg) if cfg.variant == "mlp" else UnionTransformer(cfg)


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


if __name__ == "__main__":
    for variant in ("faithful", "transformer", "mlp"):
        m = build_model(ModelConfig(variant=variant))
        print(f"{variant}: {count_parameters(m):,} parameters")
