"""Union and completion models on the wide world's held-out rows (`world.py`): `python -m
specunion_train.world_eval --data data/world --model gate=M/whole_body.onnx@M/union.onnx ...`.

Rows: `val/*` (held-out identities from the training distribution) and `test_c/*` (TEST C: identities
from a region of shape space no training identity comes from, every part re-meshed): `cuts` (cover,
cut and chain-fold pairs), `views` (two depth-camera views), `complete` (views and cuts covering ≥ 60 %
of the body, against the complete body's spectrum), and each again as `*_points`, the same pairs with
both parts given as point clouds (`world.build_points`; the truth stays the meshes'). `strat_vectors/*`:
the old world, 100 test pairs of `data.py`'s dataset (`experiments/world/strat_pairs.json`: the shipped
models' test vectors before they were re-exported; `any` holds TEST A and TEST B pairs, `whole_body`
TEST A's whole-body unions; each split by test). Chains on the triples: U(U(a, b), c) against
a ∪ b ∪ c, for cut triples (`chain_cuts`) and three views (`chain_views`); `complete_views3`: the
completion of three views folded, C(U(a, b), c), against the complete body.

Columns: each `--model NAME=SPEC` (as `evaluate.load_union` takes it) and the baselines `larger` and
`merge`. Metric: the mean over pairs of the mean relative error over true eigenvalues above 1e-6
(`evaluate.metrics`'s rel). `gate`: how often the shipped gate's rule (the general model's union is
closed, λ1 < 0.1 λ2) agrees with the truth (the union is the whole body), per row.
Writes `RESULTS_world.md` and `results_world.json` beside this package (or `--out DIR`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from .data import load_split
from .evaluate import Gated, closed, larger, load_union, merge, metrics, predict
from .retrieval_errors import scaled_errors
from .world import KINDS

GROUPS = ("val", "test_c")
ROWS = ("cuts", "views", "complete", "cuts_points", "views_points", "complete_points")
# 100 test pairs of data.py's dataset (data/strat), the old world, kept when the models were re-exported:
# the check that a model trained on the wide world did not lose the template's world.
STRAT_PAIRS = Path(__file__).resolve().parents[1] / "experiments" / "world" / "strat_pairs.json"


def fold(model, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    return predict(model, predict(model, a, b), c)


def relative_distance(q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(n_query, n_shape) root mean square of ln(q_i / r_i) over i = 2..k: the binary's `relative`
    signature (its default), without λ_1 (the complete bodies' zero mode)."""
    lq, lr = np.log(np.maximum(q[:, 1:], 1e-12)), np.log(np.maximum(r[:, 1:], 1e-12))
    return np.sqrt(((lq[:, None, :] - lr[None, :, :]) ** 2).mean(axis=2))


def top1(queries: np.ndarray, q_body: np.ndarray, db: np.ndarray, db_body: np.ndarray) -> float:
    """Share of queries whose nearest complete body, their own body left out, is of their identity
    (bodies as (identity, pose) rows)."""
    d = relative_distance(queries, db)
    own = (q_body[:, None, :] == db_body[None, :, :]).all(axis=2)
    d[own] = np.inf
    return float((db_body[d.argmin(axis=1), 0] == q_body[:, 0]).mean())


ERROR_SCALES = (0.0, 0.1, 0.25, 0.5, 1.0)  # the retrieval curve's s


def retrieval(data: str, grp: str, loaded: dict, curve: list[str] = ()) -> dict[str, float]:
    """Top-1 identity from two views (every `views` pair of the group) against the group's complete
    bodies, the query's own body left out: through each model, by merging the two spectra, and (the
    reference) from the complete body itself. For each model in `curve`: top-1 were its errors s×
    as large (`scaled_errors`, s in `ERROR_SCALES`), and the median distance of its completions to
    their own bodies against the median distance of a body to the nearest body of another identity
    (`spacing`): how small the errors must get."""
    d = load_split(data, f"{grp}/views")
    c = load_split(data, f"{grp}/complete")
    if "meta" not in d or len(d["meta"]) == 0:
        return {}
    bodies = np.concatenate([d["meta"][:, :2], c["meta"][:, :2]])
    fulls = np.concatenate([d["lam_full"], c["lam_full"]])
    db_body, first = np.unique(bodies, axis=0, return_index=True)
    db = fulls[first]
    qb = d["meta"][:, :2]
    out = {"complete_body": top1(db, db_body, db, db_body), "merge": top1(merge(d["lam_a"], d["lam_b"]), qb, db, db_body)}
    for name, m in loaded.items():
        out[name] = top1(predict(m, d["lam_a"], d["lam_b"]), qb, db, db_body)
    out["queries"], out["bodies"] = int(len(qb)), int(len(db))
    if curve:
        dd = relative_distance(db, db)
        dd[db_body[:, None, 0] == db_body[None, :, 0]] = np.inf
        own = np.array([np.flatnonzero((db_body == q).all(axis=1))[0] for q in qb])
        out["spacing"] = {"nearest_other_identity": float(np.median(dd.min(axis=1)))}
        for name in curve:
            pred = predict(loaded[name], d["lam_a"], d["lam_b"])
            out["spacing"][name] = float(np.median(relative_distance(pred, db)[np.arange(len(qb)), own]))
            out[f"{name}_scaled"] = {str(x): top1(scaled_errors(pred, db[own], x), qb, db, db_body)
                                     for x in ERROR_SCALES}
    return out


def pair_cells(preds: dict[str, np.ndarray], a: np.ndarray, b: np.ndarray, u: np.ndarray) -> dict[str, float]:
    """Each model's mean relative error on the pairs (a, b) → u (`preds`: its unions of them), and the
    baselines'."""
    cells = {"larger": metrics(larger(a, b), u)["rel"], "merge": metrics(merge(a, b), u)["rel"]}
    cells.update({name: metrics(p, u)["rel"] for name, p in preds.items()})
    return cells


GATE_THRESHOLDS = (0.05, 0.1, 0.15, 0.2, 0.3)  # the rule's λ1/λ2 bound, swept (the binary's is 0.1)


def oracle_cells(loaded: dict, a: np.ndarray, b: np.ndarray, u: np.ndarray, whole: np.ndarray) -> dict[str, float]:
    """Each gated model (`S@G`) behind a perfect gate, `NAME_oracle`: the specialist exactly where the
    union is the whole body, the general model elsewhere; what no rule or classifier can beat."""
    cells = {}
    for name, m in loaded.items():
        if isinstance(m, Gated):
            best = np.where(whole[:, None], predict(m.specialist, a, b), predict(m.general, a, b))
            cells[f"{name}_oracle"] = metrics(best, u)["rel"]
    return cells


def gate_cells(preds: dict[str, np.ndarray], gates: list[str], whole: np.ndarray) -> dict[str, float]:
    """Per gate model, the share of pairs whose predicted union is closed exactly where `whole`."""
    return {g: float((closed(preds[g]) == whole).mean()) for g in gates}


def gate_sweep(u: np.ndarray, whole: np.ndarray) -> dict[str, float]:
    """The same share for the rule on the unions `u` at each of `GATE_THRESHOLDS`."""
    return {str(t): float((closed(u, t) == whole).mean()) for t in GATE_THRESHOLDS}


def row_cells(res: dict, name: str, loaded: dict, gates: list[str], a: np.ndarray, b: np.ndarray,
              u: np.ndarray, whole: np.ndarray) -> None:
    """Row `name`'s errors, perfect-gate errors, gate accuracies and sweep into `res`, each model's
    unions predicted once."""
    preds = {m: predict(model, a, b) for m, model in loaded.items()}
    res["rows"][name] = {**pair_cells(preds, a, b, u), **oracle_cells(loaded, a, b, u, whole)}
    res["gate"][name] = gate_cells(preds, gates, whole)
    if gates:
        res["gate_sweep"][name] = gate_sweep(preds[gates[0]], whole)
    res["counts"][name] = len(a)


def chain_cells(loaded: dict, a: np.ndarray, b: np.ndarray, c: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """U(U(a, b), c) of each model, and the spectra merged, against `truth`."""
    cells = {"merge": metrics(merge(merge(a, b), c), truth)["rel"]}
    cells.update({name: metrics(fold(m, a, b, c), truth)["rel"] for name, m in loaded.items()})
    return cells


def evaluate(data: str, models: dict[str, str], gates: list[str], curve: list[str] = ()) -> dict:
    """Every row, chain and retrieval for each model; `gates`: the models whose unions decide the
    gate (its rule: the union predicted closed) for the gate-accuracy columns; `curve`: the models
    of the retrieval curve (`retrieval`)."""
    loaded = {name: load_union(spec)[0] for name, spec in models.items()}
    res: dict = {"rows": {}, "chains": {}, "gate": {}, "gate_sweep": {}, "counts": {}, "retrieval": {}}
    # Chains: (label, triple kind, column of the truth in the triples' lam: 4 = a ∪ b ∪ c, 5 = the body).
    chains = (("chain_cuts", KINDS.index("chain_abc"), 4), ("chain_views", KINDS.index("views3"), 4),
              ("complete_views3", KINDS.index("views3"), 5))
    for grp in GROUPS:
        res["retrieval"][grp] = retrieval(data, grp, loaded, curve)
        for row in ROWS:
            name = f"{grp}/{row}"
            d = load_split(data, name)
            if "meta" not in d or len(d["meta"]) == 0:
                continue
            row_cells(res, name, loaded, gates, d["lam_a"], d["lam_b"], d["lam_u"], d["meta"][:, 3] == 1)
        t = load_split(data, f"{grp}/triples")
        if "lam" not in t or len(t["lam"]) == 0:
            continue
        for label, kind, truth in chains:
            lam = t["lam"][t["meta"][:, 2] == kind]
            if len(lam):
                res["chains"][f"{grp}/{label}"] = chain_cells(loaded, lam[:, 0], lam[:, 1], lam[:, 2], lam[:, truth])
                res["counts"][f"{grp}/{label}"] = len(lam)
    pairs = json.loads(STRAT_PAIRS.read_text())["pairs"]
    for q in pairs:  # by row and test: TEST A (region types the old training set held) or TEST B
        q["tag"] = f"{q['row']}/{q['split'].split('/')[0]}"
    for tag in sorted({q["tag"] for q in pairs}):
        sel = [q for q in pairs if q["tag"] == tag]
        a, b, u = (np.array([q[k] for q in sel]) for k in ("lambda_a", "lambda_b", "lambda_union_true"))
        row_cells(res, tag, loaded, gates, a, b, u, closed(u))
    summary = json.loads((Path(data) / "summary.json").read_text())
    res["data"] = {"identities": summary["identities"], "train_hash": summary["train_hash"]}
    res["models"] = models
    res["gates"] = gates
    return res


def markdown(res: dict, cmd: str) -> str:
    cols = sorted({c for cells in list(res["rows"].values()) + list(res["chains"].values()) for c in cells},
                  key=lambda c: (c in ("larger", "merge"), c))
    lines = ["# The wide world's held-out rows", "", f"Made by `{cmd}`.", "",
             f"Identities built: {res['data']['identities']} (training-set hash "
             f"{res['data']['train_hash'][:12]}…). Models: " +
             ", ".join(f"`{k}` = `{v}`" for k, v in res["models"].items()) + ".", "",
             "How each model was made: `python_train/README.md`, section *The wide world*, whose commands "
             "name every run (`previous_*`: the models embedded until 2026-12-24, `git show "
             "ee6492a:crates/union/models/union.onnx` and `whole_body.onnx`; `world_*`: the wide world's "
             "mesh rows only, shipped in stop 28; `joint_*`: the shipped sources without dropout; `*_i50`, "
             "`*_i250`: `world_*`'s commands on the first 50 and 250 training identities at equal optimizer "
             "steps, the identity curve; `NAME_oracle`: NAME behind a perfect gate). What each row is: the "
             "module docstring of `specunion_train/world_eval.py`.", "",
             "Mean relative error per pair (eigenvalues above 1e-6); `gate by M`: share of the rows where "
             "the gate's rule on M's union decides rightly whether the union is the whole body.", "",
             "| row | pairs | " + " | ".join(cols) + "".join(f" | gate by {g}" for g in res["gates"]) + " |",
             "|---|---:|" + "---:|" * (len(cols) + len(res["gates"]))]
    for name, cells in list(res["rows"].items()) + list(res["chains"].items()):
        g = res["gate"].get(name, {})
        lines.append(f"| {name} | {res['counts'][name]} | " + " | ".join(
            f"{cells[c]:.2%}" if c in cells else "" for c in cols)
            + "".join(f" | {g[x]:.1%}" if x in g else " | " for x in res["gates"]) + " |")
    if res.get("gate_sweep"):
        lines += ["", f"The gate's rule on `{res['gates'][0]}`'s union at other bounds of λ1/λ2 (share of rows "
                  "decided rightly; the binary's bound is 0.1):", "",
                  "| row | " + " | ".join(f"< {t}" for t in GATE_THRESHOLDS) + " |",
                  "|---|" + "---:|" * len(GATE_THRESHOLDS)]
        for name, sweep in res["gate_sweep"].items():
            lines.append(f"| {name} | " + " | ".join(f"{sweep[str(t)]:.1%}" for t in GATE_THRESHOLDS) + " |")
    lines += ["", "Retrieval from two views (every views pair; the group's complete bodies, the query's own body "
              "left out; the `relative` signature over λ2..λ20): top-1 identity.", ""]
    for grp, r in res["retrieval"].items():
        if r:
            lines.append(f"- {grp} ({r['queries']} queries, {r['bodies']} bodies): " + ", ".join(
                f"{k} {v:.1%}" for k, v in r.items() if isinstance(v, float)))
    curves = [(grp, k.removesuffix("_scaled"), v) for grp, r in res["retrieval"].items() for k, v in r.items()
              if k.endswith("_scaled")]
    if curves:
        lines += ["", "Top-1 were a model's errors s× as large (each query its own body's spectrum × "
                  "(pred / truth)^s), and the median distances (the same signature) of its predictions "
                  "to their own bodies and of a body to the nearest body of another identity:", "",
                  "| group | model | " + " | ".join(f"s = {x}" for x in ERROR_SCALES)
                  + " | to its own body | nearest other identity |",
                  "|---|---|" + "---:|" * (len(ERROR_SCALES) + 2)]
        for grp, name, v in curves:
            sp = res["retrieval"][grp]["spacing"]
            lines.append(f"| {grp} | {name} | " + " | ".join(f"{v[str(x)]:.1%}" for x in ERROR_SCALES)
                         + f" | {sp[name]:.3f} | {sp['nearest_other_identity']:.3f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data/world")
    ap.add_argument("--model", action="append", default=[], metavar="NAME=SPEC",
                    help="a model to evaluate (a run folder, an .onnx file, A+B, SPECIALIST@GENERAL)")
    ap.add_argument("--gate", action="append", default=[], metavar="NAME",
                    help="a --model whose unions decide a gate-accuracy column (the gate's rule on its union)")
    ap.add_argument("--retrieval-curve", action="append", default=[], metavar="NAME",
                    help="a --model whose retrieval is measured again with its errors scaled down")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1]))
    args = ap.parse_args()
    torch.set_num_threads(1)
    models = dict(m.split("=", 1) for m in args.model)
    res = evaluate(args.data, models, args.gate, args.retrieval_curve)
    out = Path(args.out)
    cmd = "python -m specunion_train.world_eval --data " + args.data + "".join(f" --model {m}" for m in args.model) + "".join(
        f" --gate {g}" for g in args.gate) + "".join(f" --retrieval-curve {c}" for c in args.retrieval_curve)
    (out / "results_world.json").write_text(json.dumps(res, indent=2))
    (out / "RESULTS_world.md").write_text(markdown(res, cmd))
    print(markdown(res, cmd))


if __name__ == "__main__":
    main()
