"""How far the union model's predictions for the retrieval queries are from the truth, from a work
folder kept by `python -m specunion_train.retrieval ... --keep DIR`:
`python -m specunion_train.retrieval_errors DIR`.

For each query pair (A, B) whose union is a whole body, the predicted U(λA, λB) against that body's
own spectrum (k = 20; the statistics leave out λ_1 = 0 of the closed body): per eigenvalue the mean
relative error and its mean (the bias); the error split into one scale factor per query (the mean of
ln(pred / true) over the eigenvalues) and what remains; and the top-k identity accuracy of two
signatures on the same queries, raw (λ_i / i, Euclidean; the `retrieve` default) and log-Euclidean
(ln λ_i, i ≥ 2: relative differences, with the scale kept), to see whether the distance or the
predictions limit retrieval.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np

from .retrieval import TOPS, accuracy


def load(work: Path) -> tuple[list[str], np.ndarray, list[str], np.ndarray]:
    """(database bodies, their spectra, each query's body, the predicted unions)."""
    parts = work / "parts"
    full = {f.stem[: -len("_full")]: json.loads(f.read_text())["eigenvalues"] for f in parts.glob("*_full.json")}
    bodies = sorted(full)
    queries = []
    for f in parts.glob("*_union.json"):
        m = re.fullmatch(r"(id\d+_pose\d+)_q(\d+)_union", f.stem)
        queries.append((m.group(1), int(m.group(2)), json.loads(f.read_text())["eigenvalues"]))
    queries.sort()
    return bodies, np.array([full[b] for b in bodies]), [q[0] for q in queries], np.array([q[2] for q in queries])


def top_k(database: np.ndarray, bodies: list[str], query: np.ndarray, own: list[str]) -> dict[str, float]:
    """Identity accuracy (retrieval.py's), Euclidean, each query's own body left out (identity: the
    `idNN` prefix)."""
    d = ((query[:, None, :] - database[None]) ** 2).sum(-1)
    ranked = [[bodies[j][:4] for j in np.argsort(row, kind="stable") if bodies[j] != body][: max(TOPS)]
              for row, body in zip(d, own)]
    return accuracy(ranked, [body[:4] for body in own])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("work", help="the folder given to `retrieval --keep`")
    args = ap.parse_args()
    bodies, database, own, pred = load(Path(args.work))
    row = {b: i for i, b in enumerate(bodies)}
    truth = database[[row[b] for b in own]]
    ratio = np.log(pred[:, 1:] / truth[:, 1:])
    scale = ratio.mean(axis=1)
    rel = pred[:, 1:] / truth[:, 1:] - 1.0
    index = np.arange(1, database.shape[1] + 1)
    report = {
        "queries": len(own), "bodies": len(bodies),
        "mean_abs_rel_error_by_index": np.round(100 * np.abs(rel).mean(0), 1).tolist(),
        "bias_by_index": np.round(100 * rel.mean(0), 1).tolist(),
        "scale_mean": float(scale.mean()), "scale_std": float(scale.std()),
        "residual_std_after_scale": float((ratio - scale[:, None]).std()),
        "raw": top_k(database / index, bodies, pred / index, own),
        "log_euclidean": top_k(np.log(database[:, 1:]), bodies, np.log(pred[:, 1:]), own),
    }
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
