"""How well the gate of `evaluate.Gated` tells whole-body unions from partial ones:
`python -m specunion_train.gate_check --data data/strat --general ../crates/union/models/union.onnx --specialist runs/spec_e300`.

1. The rule λ1 < t λ2 on the general model's union, for thresholds t, on the training split's validation
   bodies (`train.split_train_val` with seed 0 and 5 %: the bodies every model here left out) and on
   `closed_train.npz` (fresh whole-body pair types): how many whole-body rows go to the general model and
   partial ones to the specialist.
2. Per test row: the mean relative error of the general model, the specialist and the gate on whole-body
   (scenario 1) and partial rows, the whole-body rows the gate sends to the general model with their errors
   under both, and the gate's error were it perfect (the specialist exactly on the whole-body rows).
"""

from __future__ import annotations

import argparse

import numpy as np

from .closed_pairs import load_closed
from .data import load_split
from .evaluate import CLOSED, ROWS, closed, load_union, predict, relative_errors
from .train import split_train_val

THRESHOLDS = (0.01, 0.03, 0.05, 0.1, 0.2, 0.3, 0.5)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data/strat")
    ap.add_argument("--general", default="../crates/union/models/union.onnx")
    ap.add_argument("--specialist", required=True)
    args = ap.parse_args()
    general, _ = load_union(args.general)
    specialist, _ = load_union(args.specialist)
    d = load_split(args.data, "train")
    _, va = split_train_val(d, 0.05, np.random.default_rng(0))
    u = predict(general, d["lam_a"][va], d["lam_b"][va])
    whole = d["meta"][va, 3] == 1
    fresh = load_closed(args.data)
    f = None if fresh is None else predict(general, fresh["lam_a"], fresh["lam_b"])
    print(f"validation rows: {whole.sum()} whole-body, {(~whole).sum()} partial"
          + (f"; closed_train.npz: {len(f)} whole-body" if f is not None else ""))
    for t in THRESHOLDS:
        to_s = closed(u, t)
        line = (f"  λ1 < {t} λ2: whole-body rows to the general model {np.mean(~to_s[whole]):.2%}, "
                f"partial rows to the specialist {np.mean(to_s[~whole]):.2%}")
        if f is not None:
            line += f"; closed_train rows to the general model {np.mean(~closed(f, t)):.2%}"
        print(line + ("  (the gate's rule)" if t == CLOSED else ""))
    for row in ROWS:
        t = load_split(args.data, row)
        whole = t["meta"][:, 3] == 1
        g, s = predict(general, t["lam_a"], t["lam_b"]), predict(specialist, t["lam_a"], t["lam_b"])
        to_s = closed(g)
        eg, es = relative_errors(g, t["lam_u"]), relative_errors(s, t["lam_u"])
        gate = np.where(to_s, es, eg)
        missed = whole & ~to_s
        part = lambda e, m: f"{e[m].mean():.2%}" if m.any() else "–"  # noqa: E731
        print(f"{row}: n {len(whole)}, whole-body {whole.mean():.0%}; general {part(eg, whole)} / "
              f"{part(eg, ~whole)} (whole / partial), specialist {part(es, whole)} / {part(es, ~whole)}, "
              f"gate {gate.mean():.2%}; whole-body rows to the general model {missed.sum()} "
              f"({', '.join(f'{x:.1%}' for x in eg[missed])}; by the specialist "
              f"{', '.join(f'{x:.1%}' for x in es[missed])}), partial rows to the specialist "
              f"{(~whole & to_s).sum()}; a perfect gate {np.where(whole, es, eg).mean():.2%}")


if __name__ == "__main__":
    main()
