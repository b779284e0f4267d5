"""How far the union model's predictions for the retrieval queries are from the truth, from a work
folder kept by `python -m specunion_train.retrieval ... --keep DIR`:
`python -m specunion_train.retrieval_errors DIR`.

For each query pair (A, B) whose union is a whole body, the predicted U(λA, λB) against that body's
own spectrum (k = 20; the statistics leave out λ_1 = 0 of the closed body): per eigenvalue the mean
relative error and its mean (the bias); the error split into one scale factor per query (the mean of
ln(pred / true) over the eigenvalues) and what remains; and the top-k identity accuracy of two
signatures on the same queries, raw (λ_i / i, Euclidean) and log-Euclidean (ln λ_i, i ≥ 2: relative
differences, with the scale kept; `retrieve --signature relative`, the default, ranks as it does), to see
whether the distance or the predictions limit retrieval. With the folder's `pair_types.json` (written by
`retrieval.py` since 2026-12-22), also the error by the kind of the pair (how part A was cut; B is its
complement), the worst pair types with their parts' area fractions, and the accuracy on the queries
whose type the model gets within a bound. `error_scaled_by`: the accuracy were the model's errors s times
what they are (each query the truth times (pred / truth)^s), to see how small they must be for a target.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np

from .retrieval import TOPS, accuracy


def load(work: Path) -> tuple[list[str], np.ndarray, list[str], np.ndarray, list[str]]:
    """(database bodies, their spectra, each query's body, the predicted unions, each query's name
    `BODY_qN`), the queries sorted by (body, N)."""
    parts = work / "parts"
    full = {f.stem[: -len("_full")]: json.loads(f.read_text())["eigenvalues"] for f in parts.glob("*_full.json")}
    bodies = sorted(full)
    queries = []
    for f in parts.glob("*_union.json"):
        m = re.fullmatch(r"(id\d+_pose\d+)_q(\d+)_union", f.stem)
        queries.append((m.group(1), int(m.group(2)), json.loads(f.read_text())["eigenvalues"]))
    queries.sort()
    return (bodies, np.array([full[b] for b in bodies]), [q[0] for q in queries], np.array([q[2] for q in queries]),
            [f"{q[0]}_q{q[1]}" for q in queries])


def unions_by(spec: str, work: Path, names: list[str]) -> np.ndarray:
    """The unions of the queries `names` (`BODY_qN`) predicted again from their parts' spectra by another
    union model (`evaluate.load_union`'s SPEC: a run, an .onnx file, an ensemble or a gate)."""
    from .evaluate import load_union, predict

    model, _ = load_union(spec)
    side = lambda s: np.array([json.loads((work / "parts" / f"{n}{s}.json").read_text())["eigenvalues"]  # noqa: E731
                               for n in names])
    return predict(model, side("a"), side("b"))


def top_k(database: np.ndarray, bodies: list[str], query: np.ndarray, own: list[str]) -> dict[str, float]:
    """Identity accuracy (retrieval.py's), Euclidean, each query's own body left out (identity: the
    `idNN` prefix)."""
    d = ((query[:, None, :] - database[None]) ** 2).sum(-1)
    ranked = [[bodies[j][:4] for j in np.argsort(row, kind="stable") if bodies[j] != body][: max(TOPS)]
              for row, body in zip(d, own)]
    return accuracy(ranked, [body[:4] for body in own])


def by_pair_type(info: dict, bodies: list[str], database: np.ndarray, own: list[str], pred: np.ndarray) -> dict:
    """The mean relative error per query (λ_2..λ_k) grouped by how part A was cut, the ten worst pair
    types, and the log-Euclidean accuracy on the queries of the types whose mean error is within 3 / 10 %."""
    row = {b: i for i, b in enumerate(bodies)}
    truth = database[[row[b] for b in own]]
    err = np.abs(pred[:, 1:] / truth[:, 1:] - 1.0).mean(axis=1)
    # load() sorts the queries by (body, q): the same order here.
    names = sorted(info["pairs"], key=lambda n: (n.rsplit("_q", 1)[0], int(n.rsplit("_q", 1)[1])))
    types = np.array([info["pairs"][n] for n in names])
    meta = info["types"]
    per_type = {t: float(err[types == t].mean()) for t in np.unique(types)}
    kind = np.array([meta[t]["kind_a"] for t in types])
    out = {"by_kind_of_a": {k: {"queries": int((kind == k).sum()), "median": float(np.median(err[kind == k])),
                                "share_over_10pct": float((err[kind == k] > 0.1).mean())}
                            for k in sorted(set(kind))},
           "worst_types": [{"type": int(t), "mean_rel_error": e, **meta[t]}
                           for t, e in sorted(per_type.items(), key=lambda x: -x[1])[:10]]}
    x_db, x_q = np.log(database[:, 1:]), np.log(pred[:, 1:])
    for bound in (0.03, 0.10):
        good = np.array([per_type[t] <= bound for t in types])
        out[f"types_within_{bound:.0%}"] = {"share_of_queries": float(good.mean()),
                                            **top_k(x_db, bodies, x_q[good], [o for o, g in zip(own, good) if g])}
    return out


def scaled_errors(pred: np.ndarray, truth: np.ndarray, s: float) -> np.ndarray:
    """Each query as its own body's spectrum times (pred / truth)^s, λ1 kept at the truth's: the
    model's errors s× as large on the log scale (s = 0: the truth, 1: the predictions)."""
    out = truth.copy()
    out[:, 1:] = truth[:, 1:] * (np.maximum(pred[:, 1:], 1e-12) / truth[:, 1:]) ** s
    return out


def error_curve(bodies: list[str], database: np.ndarray, own: list[str], pred: np.ndarray, truth: np.ndarray,
                scales: tuple[float, ...] = (0.0, 0.25, 0.5, 0.55, 0.6, 0.65, 0.75, 1.0)) -> dict[str, dict]:
    """How retrieval's accuracy follows the union model's error: each query's own body's spectrum
    times (pred / truth)^s, the model's error vectors shrunk by s (s = 1: the predictions themselves,
    s = 0: the complete body, which is (a) less its pose change), ranked log-Euclidean as
    `retrieve --signature relative`; with each s the mean relative error over λ_2..λ_k it stands for."""
    x_db = np.log(database[:, 1:])
    out = {}
    for s in scales:
        query = scaled_errors(pred, truth, s)[:, 1:]
        out[f"{s:g}"] = {"mean_rel_error": float(np.abs(query / truth[:, 1:] - 1).mean()),
                         **top_k(x_db, bodies, np.log(query), own)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("work", help="the folder given to `retrieval --keep`")
    ap.add_argument("--union", default=None, metavar="SPEC",
                    help="predict the unions again with this model (a run, an .onnx file, A+B, SPECIALIST@GENERAL) "
                         "instead of reading the binary's")
    args = ap.parse_args()
    bodies, database, own, pred, names = load(Path(args.work))
    if args.union:
        pred = unions_by(args.union, Path(args.work), names)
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
        "error_scaled_by": error_curve(bodies, database, own, pred, truth),
    }
    kinds = Path(args.work) / "pair_types.json"
    if kinds.exists():
        report["by_pair_type"] = by_pair_type(json.loads(kinds.read_text()), bodies, database, own, pred)
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
