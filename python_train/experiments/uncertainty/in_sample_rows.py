"""Ablation of `specunion_train.uncertainty`: add N of each run's own training rows (residuals the
model fitted, so smaller than on new pairs) to the heads' fit half, and measure on the calibration
(odd-identity) rows, as the choice would be made, and on the test rows.

    cd python_train && PYTHONPATH=. python experiments/uncertainty/in_sample_rows.py

Measured 2026-12-24 (N = 0 / 1000 / 3000 / 6000), on the calibration rows: Spearman (spread, error)
0.47 / 0.50 / 0.51 / 0.50, rows covered 85-95 %: 7 / 6 / 5 / 5 of 8. The ranking gains a little,
the coverage gets worse, so the shipped heads use none (N = 0). (On the test rows, looked at after:
11 / 11 / 12 / 11 of 18 covered 85-95 %, pooled Spearman 0.59 / 0.61 / 0.65 / 0.66.)
"""

import json
from pathlib import Path

import numpy as np
import torch

from specunion_train.uncertainty import (Gate, Rows, SpreadConfig, calibrate, calibration_rows, load_model,
                                         pair_errors, row_report, rows_of, spearman, split_train_val,
                                         spread_of, targets, test_rows, training_rows)

GENERAL, COMPLETION = "runs/joint_general_do10_e100", "runs/joint_complete_do10_e100"


def in_sample(gate: Gate, run: str, completion: bool, n: int, seed: int) -> Rows:
    """n of the run's training rows (not its held-out bodies), with even identities (the fit half)."""
    tc = json.loads((Path(run) / "info.json").read_text())["train_config"]
    d, _ = training_rows(tc["data"], tc["split"])
    tr, _ = split_train_val(d, tc["val_frac"], np.random.default_rng(tc["seed"]))
    pick = np.random.default_rng(seed).choice(tr, n, replace=False)
    clouds = np.array(["_points" in s for s in tc["split"].split("+")])
    return rows_of("in_sample", d["lam_a"][pick], d["lam_b"][pick], d["lam_u"][pick], d["meta"][pick, 0] * 2,
                   gate, completion, clouds[d["source"][pick]])


def main() -> None:
    torch.set_num_threads(1)
    gate = Gate(load_model(f"{GENERAL}/model.pt")[0], load_model(f"{COMPLETION}/model.pt")[0])
    cal = calibration_rows("data/world", gate, GENERAL, COMPLETION)
    test = test_rows("data/world", "data/strat", gate)
    for n in (0, 1000, 3000, 6000):
        extra = [in_sample(gate, GENERAL, False, n, 1), in_sample(gate, COMPLETION, True, n // 2, 2)] if n else []
        c, odd = calibrate(Rows.join([cal] + extra), SpreadConfig())
        cov = [v["coverage"] for v in row_report(odd, c).values()]
        test_cov = [v["coverage"] for v in row_report(test, c).values()]
        print(f"N = {n}: calibration rows: Spearman {spearman(spread_of(c.half_width(odd)), pair_errors(odd)):.2f}, "
              f"{sum(0.85 <= x <= 0.95 for x in cov)} of {len(cov)} rows covered 85-95 %; test rows: "
              f"{sum(0.85 <= x <= 0.95 for x in test_cov)} of {len(test_cov)}, Spearman "
              + ", ".join(f"{k} {v:.2f}" for k, v in targets(test, c)["spearman"].items()))


if __name__ == "__main__":
    main()
