"""Evaluate trained union models against baselines; writes results.json and RESULTS.md.

`python -m specunion_train.evaluate --data data/strat --ours ../crates/union/models/whole_body.onnx@../crates/union/models/union.onnx --faithful none`
(the full command behind RESULTS.md heads that report).

Rows: test_a/{known,unknown}[_remeshed], test_b/{known,unknown}[_remeshed]. Columns: `ours` (the model given by
`--ours`: in the report, the shipped `mlp` models behind the whole-body gate), `faithful` (the paper's network),
`--also` runs, and three baselines: `larger` (the spectrum of the larger input part; by Weyl's
law the one with the smaller λ_k), `merge` (the k smallest of both input spectra together, exact for
disjoint parts), `nearest` (the union spectrum of the training pair whose input spectra are closest in
log-eigenvalue distance, either order). Metrics: rel = mean over pairs of mean_i |pred_i − true_i| / true_i
(over true eigenvalues above 1e-6), mae and mse (the paper's Table 1). Associativity on triples:
U(U(a,b),c) and U(a,U(b,c)) against the truth λ(A ∪ B ∪ C) and against each other.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import numpy as np
import torch

from .data import load_split
from .export import OnnxUnion
from .points import load_points
from .train import load_model

# λ1 / λ2 below this: a (predicted) union is closed, the whole body: the gate's rule, which the binary
# applies as union::CLOSED_RATIO (crates/union/src/model.rs; tests/test_evaluate.py keeps them equal).
CLOSED = 0.1

ROWS = [f"{t}/{w}{r}" for t in ("test_a", "test_b") for w in ("known", "unknown") for r in ("", "_remeshed")]


def relative_errors(pred: np.ndarray, true: np.ndarray) -> np.ndarray:
    """Per pair, the mean over true eigenvalues above 1e-6 of |pred − true| / true."""
    ok = true > 1e-6
    return np.where(ok, np.abs(pred - true) / np.where(ok, true, 1.0), 0.0).sum(1) / ok.sum(1)


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation of two samples (ranks by order; the samples here have no ties)."""
    rx, ry = np.argsort(np.argsort(x)), np.argsort(np.argsort(y))
    return float(np.corrcoef(rx, ry)[0, 1])


def metrics(pred: np.ndarray, true: np.ndarray) -> dict[str, float]:
    return {"rel": float(relative_errors(pred, true).mean()), "mae": float(np.abs(pred - true).mean()),
            "mse": float(((pred - true) ** 2).mean())}


def predict(model: torch.nn.Module, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        out = [model(torch.tensor(a[i:i + 1024], dtype=torch.float32), torch.tensor(b[i:i + 1024], dtype=torch.float32))
               for i in range(0, len(a), 1024)]
    return torch.cat(out).double().numpy()


def larger(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.where((a[:, -1] <= b[:, -1])[:, None], a, b)


def merge(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sort(np.concatenate([a, b], axis=1), axis=1)[:, : a.shape[1]]


def nearest(train: dict[str, np.ndarray], a: np.ndarray, b: np.ndarray) -> np.ndarray:
    la, lb = np.log(train["lam_a"]), np.log(train["lam_b"])
    out = np.empty_like(a)
    for i in range(len(a)):
        qa, qb = np.log(a[i]), np.log(b[i])
        d1 = ((la - qa) ** 2).sum(1) + ((lb - qb) ** 2).sum(1)
        d2 = ((la - qb) ** 2).sum(1) + ((lb - qa) ** 2).sum(1)
        out[i] = train["lam_u"][np.argmin(np.minimum(d1, d2))]
    return out


class Ensemble:
    """The mean of its members' unions, called as the torch models are. It keeps their contract: a mean
    of commutative, scale-equivariant, ascending outputs is all three."""

    def __init__(self, members: list) -> None:
        self.members = members

    def __call__(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        return torch.stack([m(a, b).double() for m in self.members]).mean(0)


def closed(lam: np.ndarray, threshold: float = CLOSED) -> np.ndarray:
    """Per row, whether the spectrum is that of a closed surface (λ1 < threshold · λ2)."""
    return lam[:, 0] < threshold * lam[:, 1]


class Gated:
    """Two models told apart by the kind of union: the general model's union, and where that is closed
    (the whole body, [`closed`]) the specialist's. The gate reads only the two spectra, as the models do,
    and parts given as point clouds take the same road, as in the binary. (Until the models learned clouds
    (2026-12-24), clouds stayed the general model's: through the gate they came out worse, TEST A clouds
    54.7 / 56.4 % against 45.5 / 44.6 %; now the gate is as good a road for them or better: the wide
    world's cloud rows as close, TEST A's closer, TEST B's 0.4 points farther, `RESULTS_world.md`, `RESULTS.md`.)"""

    def __init__(self, specialist, general) -> None:
        self.specialist, self.general = specialist, general

    def __call__(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        u = self.general(a, b).double()
        whole = torch.as_tensor(closed(u.numpy()))
        if whole.any():  # the specialist on the closed rows only
            u[whole] = self.specialist(a[whole], b[whole]).double()
        return u


def available(spec: str) -> bool:
    """Whether every member of `spec` (as `load_union` takes it) is at hand."""
    return all((Path(q) / "model.pt").exists() or (q.endswith(".onnx") and Path(q).exists())
               for q in spec.replace("@", "+").split("+"))


def load_union(spec: str) -> tuple:
    """(model, info) of a run directory (its model.pt), an exported `.onnx` file, several of these
    joined by `+` (their [`Ensemble`]; its info lists the members'), or `SPECIALIST@GENERAL` ([`Gated`]:
    the general model, and the specialist where the general one's union is closed)."""
    if "@" in spec:
        names = spec.split("@", 1)
        (s, si), (g, gi) = load_union(names[0]), load_union(names[1])
        info = {"gated": {"closed": names[0], "general": names[1]},
                "parameters": si["parameters"] + gi["parameters"], "train_hash": gi["train_hash"],
                "epochs": [si.get("epochs"), gi.get("epochs")]}
        return Gated(s, g), info
    if "+" in spec:
        parts = spec.split("+")
        members = [load_union(q) for q in parts]
        first = members[0][1]
        info = {"ensemble": parts, "parameters": sum(i["parameters"] for _, i in members),
                "epochs": [i["epochs"] for _, i in members], "train_hash": first["train_hash"],
                "variant": first.get("variant", first.get("train_config", {}).get("variant", "?"))}
        return Ensemble([m for m, _ in members]), info
    if spec.endswith(".onnx"):
        m = OnnxUnion(Path(spec))
        return m, m.info
    return load_model(Path(spec) / "model.pt")


def evaluate(data: str, runs: dict[str, str]) -> dict:
    """Every row for every run: a run directory (its model.pt), an exported `.onnx` file, or an
    ensemble of them (`load_union`)."""
    models = {name: load_union(str(p)) for name, p in runs.items()}
    train = load_split(data, "train")
    rows: dict[str, dict] = {}
    for row in ROWS:
        d = load_split(data, row)
        if not d:
            continue
        a, b, u = d["lam_a"], d["lam_b"], d["lam_u"]
        r: dict = {name: metrics(predict(m, a, b), u) for name, (m, _) in models.items()}
        r["larger"] = metrics(larger(a, b), u)
        r["merge"] = metrics(merge(a, b), u)
        r["nearest"] = metrics(nearest(train, a, b), u)
        r["n"] = int(len(a))
        r["scenario1_fraction"] = float((d["meta"][:, 3] == 1).mean())
        rows[row] = r
    # The parts as point clouds (`specunion_train.points`), the truth still the mesh union's spectrum.
    for row in [r for r in ROWS if not r.endswith("_remeshed")]:
        pts = load_points(data, row)
        if pts is None:
            continue
        ok = pts["ok"]
        a, b, u = pts["lam_a"][ok], pts["lam_b"][ok], load_split(data, row)["lam_u"][ok]
        r = {name: metrics(predict(m, a, b), u) for name, (m, _) in models.items()}
        r["larger"], r["merge"], r["nearest"] = (metrics(larger(a, b), u), metrics(merge(a, b), u),
                                                 metrics(nearest(train, a, b), u))
        r["n"], r["left_out"] = int(ok.sum()), int((~ok).sum())
        rows[f"{row}_points"] = r
    assoc = {}
    with np.load(Path(data) / "dataset.npz") as z:
        tri = z["triples/lam"]  # (n, 6, k): A, B, C, A∪B, B∪C, A∪B∪C
    for name, (m, _) in models.items():
        a, b, c, truth = tri[:, 0], tri[:, 1], tri[:, 2], tri[:, 5]
        left = predict(m, predict(m, a, b), c)
        right = predict(m, a, predict(m, b, c))
        assoc[name] = {"left_vs_truth": metrics(left, truth), "right_vs_truth": metrics(right, truth),
                       "left_vs_right": metrics(left, right), "n": int(len(tri))}
    assoc["merge"] = {"left_vs_truth": metrics(merge(merge(tri[:, 0], tri[:, 1]), tri[:, 2]), tri[:, 5])}
    info = {name: ck if any(key in ck for key in ("onnx", "ensemble", "gated")) else
            {k: ck[k] for k in ("parameters", "epochs", "wall_s", "final_train_mse", "final_val_mse",
                                "train_hash", "train_config")}
            for name, (_, ck) in models.items()}
    summary = json.loads((Path(data) / "summary.json").read_text())
    return {"rows": rows, "associativity": assoc, "models": info, "test_hash": test_hash(data),
            "dataset": {k: summary[k] for k in ("counts", "pair_types", "near_isometry", "train_hash", "timings_s")}}


def test_hash(data: str) -> str:
    """SHA-256 of every array of dataset.npz but the training split's: equal hashes, equal test rows."""
    h = hashlib.sha256()
    with np.load(Path(data) / "dataset.npz") as z:
        for k in sorted(f for f in z.files if not f.startswith("train/")):
            h.update(k.encode())
            h.update(np.ascontiguousarray(z[k]).tobytes())
    return h.hexdigest()


SAME_ROWS_RTOL = 1e-4  # --same-rows-by: how closely a re-evaluated column must repeat its old numbers


def carry(res: dict, previous: dict, names: list[str], same_rows_by: str | None = None) -> None:
    """Add columns of a previous report (`OLD` or `OLD=NEW`) whose runs are not at hand. Refused when
    the previous report's test rows differ (its `test_hash`; a report without one is taken as is),
    unless `same_rows_by` = `NEW=OLD` names a model evaluated now (NEW, e.g. the embedded model as an
    .onnx) that was the previous report's OLD: a row where it repeats its rel, mae and mse to
    `SAME_ROWS_RTOL` holds the same pairs, their spectra moved only in the last bits (a rebuilt dataset
    after a change of the binary's rounding), and gets the carried columns; a row where it does not (its
    inputs were recomputed by a changed code path) is left without them, and both are recorded in
    `carried_across`. Refused when no row repeats."""
    skipped: dict[str, float] = {}
    if previous.get("test_hash", res["test_hash"]) != res["test_hash"]:
        if same_rows_by is None:
            raise SystemExit("--carry: the previous report was made on other test rows (test_hash differs; "
                             "--same-rows-by NEW=OLD can show they are the same pairs)")
        now, before = same_rows_by.split("=", 1)
        worst = 0.0
        for row, r in res["rows"].items():
            if now not in r or row not in previous["rows"] or before not in previous["rows"][row]:
                raise SystemExit(f"--same-rows-by: row {row} lacks {now!r} now or {before!r} before")
            diff = max(abs(r[now][m] - previous["rows"][row][before][m]) / max(abs(previous["rows"][row][before][m]), 1e-300)
                       for m in ("rel", "mae", "mse"))
            if diff > SAME_ROWS_RTOL:
                skipped[row] = diff
            else:
                worst = max(worst, diff)
        if len(skipped) == len(res["rows"]):
            raise SystemExit(f"--same-rows-by: {now} differs from the previous {before} on every row (by at least "
                             f"{min(skipped.values()):.2e} > {SAME_ROWS_RTOL:g}): other test rows")
        res["carried_across"] = {"previous_test_hash": previous["test_hash"], "checked_by": same_rows_by,
                                 "max_rel_diff": worst, "rows_not_carried": skipped}
    for spec in names:
        old, new = (spec.split("=", 1) + [spec])[:2]
        if old not in previous["models"]:
            raise SystemExit(f"--carry: no model {old!r} in the previous report")
        for row, r in res["rows"].items():
            if row in skipped:
                continue
            if row not in previous["rows"] or previous["rows"][row]["n"] != r["n"]:
                raise SystemExit(f"--carry: row {row} differs in the previous report")
            if old in previous["rows"][row]:  # a cell the previous report left empty stays empty
                r[new] = previous["rows"][row][old]
        res["associativity"][new] = previous["associativity"][old]
        res["models"][new] = {**previous["models"][old], "carried_from": old}
    # Keep the baselines' associativity row last.
    res["associativity"]["merge"] = res["associativity"].pop("merge")


def targets(res: dict) -> list[str]:
    """The report's accuracy targets for `ours`, each checked: a list of the ones missed.

    Per mesh row, mean relative error at most 3 % on TEST A and 5 % on TEST B, at most a quarter of the better
    of `larger` and `merge`, and below `nearest`; the point-cloud rows have none."""
    missed = []
    for row, r in res["rows"].items():
        if "ours" not in r or row.endswith("_points"):  # the point-cloud rows have no target
            continue
        o = r["ours"]["rel"]
        cap = 0.03 if row.startswith("test_a") else 0.05
        if o > cap:
            missed.append(f"{row}: ours rel {o:.3%} > {cap:.0%}")
        best = min(r["larger"]["rel"], r["merge"]["rel"])
        if o > best / 4:
            missed.append(f"{row}: ours rel {o:.3%} > a quarter of the better baseline ({best:.3%})")
        if o >= r["nearest"]["rel"]:
            missed.append(f"{row}: ours rel {o:.3%} ≥ nearest {r['nearest']['rel']:.3%}")
    return missed


def markdown(res: dict, cmd: str) -> str:
    cols = list(res["models"]) + ["larger", "merge", "nearest"]
    lines = ["# Union model results", "", f"Regenerate with `{cmd}`.", "",
             "Mean relative error per pair (mean_i |pred_i − true_i| / true_i over true eigenvalues > 1e-6), "
             "then mae / mse in 1/m² (the paper's Table 1 columns). Eigenvalues: Dirichlet, k = 20, lumped mass.", "",
             "| row | n | " + " | ".join(f"{c} rel" for c in cols) + " |",
             "|---|---:|" + "---:|" * len(cols)]
    for row, r in res["rows"].items():
        lines.append(f"| {row} | {r['n']} | " + " | ".join(f"{r[c]['rel']:.2%}" if c in r else "–" for c in cols)
                     + " |")
    lines += ["", "| row | " + " | ".join(f"{c} mae / mse" for c in cols) + " |", "|---|" + "---:|" * len(cols)]
    for row, r in res["rows"].items():
        lines.append(f"| {row} | " + " | ".join(f"{r[c]['mae']:.2f} / {r[c]['mse']:.1f}" if c in r else "–"
                                                for c in cols) + " |")
    lines += ["", "The paper's Table 1 (SMPL bodies, its own data and splits, not ours): mae 2.09–5.23 on TEST A "
              "and 2.59–6.78 on TEST B.", "",
              "`_points` rows: the same pairs with both parts given as point clouds (`python -m "
              "specunion_train.points`: as many points as the part's mesh has vertices, uniform by area; the "
              "robust point-cloud Laplacian, Dirichlet on the boundary its local fans detect), the truth the mesh "
              "union's spectrum; pairs whose cloud spectrum failed are left out (`left_out` in results.json). "
              "They have no target."]
    bridge = res.get("carried_across")
    if bridge:
        now, before = bridge["checked_by"].split("=", 1)
        not_carried = bridge.get("rows_not_carried", {})
        lines += ["", f"Carried columns come from the report on the rows hashed {bridge['previous_test_hash'][:12]}…, "
                  f"the same pairs before the dataset was rebuilt: `{now}`, evaluated now, repeats that report's "
                  f"`{before}` to {bridge['max_rel_diff']:.1e} on the rows that carry them"
                  + ("; it differs on " + ", ".join(f"{row} ({d:.1e})" for row, d in not_carried.items())
                     + ", whose inputs were recomputed since by changed code, so those cells are not carried (–)"
                     if not_carried else "") + "."]
    lines += ["", "## Associativity (triples A, B, C on test poses)", "",
              "| model | U(U(a,b),c) vs truth | U(a,U(b,c)) vs truth | left vs right |", "|---|---:|---:|---:|"]
    for name, r in res["associativity"].items():
        if "right_vs_truth" in r:
            lines.append(f"| {name} | {r['left_vs_truth']['rel']:.2%} | {r['right_vs_truth']['rel']:.2%} | "
                         f"{r['left_vs_right']['rel']:.2%} |")
        else:
            lines.append(f"| {name} | {r['left_vs_truth']['rel']:.2%} | | |")
    lines += ["", "## Models", ""]
    for name, m in res["models"].items():
        if "ensemble" in m:
            lines.append(f"- {name}: the mean of {len(m['ensemble'])} models' unions, "
                         + ", ".join(f"`{q}`" for q in m["ensemble"])
                         + f" ({m['parameters']:,} parameters in all, epochs {m['epochs']})")
            continue
        if "gated" in m:
            lines.append(f"- {name}: `{m['gated']['general']}`, and where its union is closed (λ1 < {CLOSED} λ2) "
                         f"`{m['gated']['closed']}` ({m['parameters']:,} parameters in all, epochs {m['epochs']})")
            continue
        if "onnx" in m:
            lines.append(f"- {name}: `{m['onnx']}` run by onnxruntime ({m['variant']} variant, "
                         f"{m['parameters']:,} parameters, {m['epochs']} epochs, trained on the set with hash "
                         f"{m['train_hash'][:12]}…)")
            continue
        carried = (f" (carried from the previous report's `{m['carried_from']}`: evaluated there on these test "
                   f"rows; trained on the set with hash {m['train_hash'][:12]}…)" if "carried_from" in m else "")
        lines.append(f"- {name}{carried}: {m['parameters']:,} parameters, {m['epochs']} epochs, "
                     f"{m['wall_s'] / 60:.1f} min, final training loss "
                     f"({m['train_config'].get('loss', 'mse')}) {m['final_train_mse']:.3f}, "
                     f"validation mse (1/m²) {m['final_val_mse']:.3f}; `{json.dumps(m['train_config'])}`")
    d = res["dataset"]
    lines += ["", "## Dataset", "", f"- counts: {d['counts']}", f"- pair types: {d['pair_types']}",
              f"- near-isometry of the whole body's spectrum (relative std): within an identity across poses "
              f"{d['near_isometry']['within_identity_rel_std']:.2%}, across identities "
              f"{d['near_isometry']['across_identities_rel_std']:.2%}",
              f"- training-set hash {d['train_hash']}", f"- build times (s): "
              + ", ".join(f"{k} {v:.0f}" for k, v in d["timings_s"].items())]
    missed = targets(res)
    lines += ["", "## Targets", ""]
    lines += [f"- missed: {m}" for m in missed] if missed else ["- all targets met"]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data/full")
    ap.add_argument("--ours", default="runs/default")
    ap.add_argument("--faithful", default="runs/faithful")
    ap.add_argument("--also", action="append", default=[], metavar="NAME=RUN",
                    help="another run (a run directory, or an exported .onnx file; several joined by + are "
                         "evaluated as their ensemble, the mean of their unions; SPECIALIST@GENERAL the general "
                         "model with the specialist where its union is closed) to report as a column")
    ap.add_argument("--carry", action="append", default=[], metavar="OLD[=NEW]",
                    help="a column of the previous report (--out's results.json) whose run is not at hand")
    ap.add_argument("--same-rows-by", default=None, metavar="NEW=OLD",
                    help="with --carry across a changed test_hash: a model evaluated now (NEW) that was the "
                         "previous report's OLD must repeat its numbers on every row")
    ap.add_argument("--out", default=".")
    args = ap.parse_args()
    torch.set_num_threads(1)
    named = [("ours", args.ours), ("faithful", args.faithful)] + [tuple(a.split("=", 1)) for a in args.also]
    runs = {n: p for n, p in named if available(p)}
    res = evaluate(args.data, runs)
    out = Path(args.out)
    if args.carry:
        carry(res, json.loads((out / "results.json").read_text()), args.carry, args.same_rows_by)
    (out / "results.json").write_text(json.dumps(res, indent=2))
    cmd = (f"python -m specunion_train.evaluate --data {args.data} --ours {args.ours} --faithful {args.faithful}"
           + "".join(f" --also {a}" for a in args.also) + "".join(f" --carry {c}" for c in args.carry)
           + (f" --same-rows-by {args.same_rows_by}" if args.same_rows_by else "")
           + (f" --out {args.out}" if args.out != "." else ""))
    (out / "RESULTS.md").write_text(markdown(res, cmd))
    print(markdown(res, cmd))


if __name__ == "__main__":
    main()
