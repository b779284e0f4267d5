"""Does the gate gain from more than the general model's λ1/λ2, from area in particular ?

`python experiments/world/gate_features.py --data data/world --general G.onnx --completion C.onnx`
(from python_train/). On the wide world's held-out cut and completion rows (`val/*`, `test_c/*`), a
logistic regression decides "the parts cover the whole body" from a set of features; it is fit on one
group's rows and measured on the other's (val → test_c, test_c → val), so no row decides its own
label. Feature sets:

- `rule`: the binary's rule, the general model's union closed (λ1 < 0.1 λ2), no fit.
- `ratio`: r = ln(λ1/λ2) of the general model's union (the rule's signal, its bound fitted).
- `spectra`: r and c = ln(mean λ2..λ20 of the completion / of the general model's union): how much
  the two models disagree (both from the spectra alone, scale-free).
- `spectra+area`: and the parts' areas in m² (each mesh's, as `specunion spectrum` reports it): the
  boundary lengths by the two-term Weyl law (n − ½ ≈ Aλ/4π − L√λ/4π, median over n = 5..20) as
  |ln(L_a/L_b)| (a cover's two parts share a boundary) and ΣL/√A, and the parts' area against the Weyl
  area of the general model's union, ln(ΣA / A_W) and ln(min A / A_W).

Writes the table to stdout: per row the share decided rightly and the mean relative error of the
gate's union (the completion model where it decides whole, the general model elsewhere), beside the
perfect gate's error.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from specunion_train.evaluate import load_union, metrics, predict  # noqa: E402
from specunion_train.world import WorldConfig, evaluation_rows, load_shards, rows_of  # noqa: E402

N = np.arange(1, 21)


def boundary_length(lam: np.ndarray, area: np.ndarray) -> np.ndarray:
    """The two-term Weyl law's boundary length: (Aλ_n − 4π(n − ½)) / √λ_n, median over n = 5..k."""
    n = np.arange(1, lam.shape[1] + 1)
    est = (area[:, None] * lam - 4 * np.pi * (n - 0.5)) / np.sqrt(np.maximum(lam, 1e-12))
    return np.median(est[:, 4:], axis=1)


def features(rows: dict, g: np.ndarray, c: np.ndarray) -> dict[str, np.ndarray]:
    la, lb = boundary_length(rows["lam_a"], rows["area_a"]), boundary_length(rows["lam_b"], rows["area_b"])
    n = np.arange(1, g.shape[1] + 1)
    weyl_area = (4 * np.pi * (n[5:] - 0.5) / g[:, 5:]).mean(axis=1)
    area = rows["area_a"] + rows["area_b"]
    return {
        "ratio": np.log(np.maximum(g[:, 0], 1e-6 * g[:, 1]) / g[:, 1]),
        "disagree": np.log(c[:, 1:].mean(axis=1) / g[:, 1:].mean(axis=1)),
        "boundary_ratio": np.abs(np.log(np.maximum(la, 1e-3) / np.maximum(lb, 1e-3))),
        "boundary": np.maximum(la, 0) / np.sqrt(rows["area_a"]) + np.maximum(lb, 0) / np.sqrt(rows["area_b"]),
        "area": np.log(area / weyl_area),
        "min_area": np.log(np.minimum(rows["area_a"], rows["area_b"]) / weyl_area),
    }


SETS = {"ratio": ["ratio"], "spectra": ["ratio", "disagree"],
        "spectra+area": ["ratio", "disagree", "boundary_ratio", "boundary", "area", "min_area"]}


def fit(X: np.ndarray, y: np.ndarray):
    """Logistic regression on standardized features (L-BFGS, a small ridge); returns the decision."""
    mu, sd = X.mean(axis=0), X.std(axis=0) + 1e-9
    xt, yt = torch.tensor((X - mu) / sd), torch.tensor(y, dtype=torch.float64)
    w = torch.zeros(X.shape[1], dtype=torch.float64, requires_grad=True)
    b = torch.zeros(1, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.LBFGS([w, b], max_iter=500)

    def closure():
        opt.zero_grad()
        loss = torch.nn.functional.binary_cross_entropy_with_logits(xt @ w + b, yt) + 1e-3 * (w ** 2).sum()
        loss.backward()
        return loss

    opt.step(closure)
    w_, b_ = w.detach().numpy(), b.item()
    return lambda Z: ((Z - mu) / sd) @ w_ + b_ > 0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data/world")
    ap.add_argument("--general", required=True)
    ap.add_argument("--completion", required=True)
    args = ap.parse_args()
    torch.set_num_threads(1)
    gen, com = load_union(args.general)[0], load_union(args.completion)[0]
    cfg = WorldConfig(out=args.data)
    rows = {}
    for grp, offset in (("val", 100_000), ("test_c", 200_000)):
        for name, sel in evaluation_rows(rows_of(load_shards(cfg, grp), offset), grp).items():
            if not name.endswith("/views"):  # every views pair is decided rightly by every set
                g, c = predict(gen, sel["lam_a"], sel["lam_b"]), predict(com, sel["lam_a"], sel["lam_b"])
                rows[name] = {"f": features(sel, g, c), "y": sel["meta"][:, 3] == 1, "g": g, "c": c, "u": sel["lam_u"]}
    print("| row | " + " | ".join(f"{s} right | {s} error" for s in ["rule", *SETS]) + " | perfect gate error |")
    print("|---|" + "---:|" * (2 * (len(SETS) + 1) + 1))
    for test, train in (("test_c", "val"), ("val", "test_c")):
        decide = {}
        for s, names in SETS.items():
            stack = lambda r, names=names: np.stack([r["f"][k] for k in names], axis=1)  # noqa: E731
            fitted = [rows[f"{train}/{x}"] for x in ("cuts", "complete")]
            decide[s] = (fit(np.concatenate([stack(r) for r in fitted]), np.concatenate([r["y"] for r in fitted])), stack)
        for x in ("cuts", "complete"):
            r = rows[f"{test}/{x}"]
            cells = []
            for s in ["rule", *SETS]:
                whole = r["g"][:, 0] < 0.1 * r["g"][:, 1] if s == "rule" else decide[s][0](decide[s][1](r))
                err = metrics(np.where(whole[:, None], r["c"], r["g"]), r["u"])["rel"]
                cells.append(f"{(whole == r['y']).mean():.1%} | {err:.2%}")
            best = metrics(np.where(r["y"][:, None], r["c"], r["g"]), r["u"])["rel"]
            print(f"| {test}/{x} (fit on {train}) | " + " | ".join(cells) + f" | {best:.2%} |")


if __name__ == "__main__":
    main()
