"""How sure a union is: a calibrated 90 % interval on every predicted eigenvalue, and a novelty score.

`python -m specunion_train.uncertainty --general runs/joint_general_do10_e100 --completion
runs/joint_complete_do10_e100` fits one *spread head* per shipped model, calibrates it, and writes
`RESULTS_uncertainty.md` (every row of the union reports: coverage, width, Spearman, the novelty
warning) and `runs/spread_{general,completion}/` (the heads, for `export.py --spread`).

The method, chosen by measurement (the report's first table compares it with the alternatives):

- **Residuals on pairs no model saw.** A model's errors on its own training pairs are smaller than on
  new ones, so a spread learned there is too narrow. The heads learn from (i) the validation bodies each
  model held out while training (`train.split_train_val` drawn again with the run's seed: bodies of
  training identities in unseen poses, the situation of TEST A) and (ii) the wide world's `val` group
  (40 identities no model trained on; meshes and point clouds). Each row goes through the gate as in the
  binary, and its residual r_i = ln(λ_i / λ̂_i) teaches the head of the model that made λ̂.
- **A spread head** per model: the union's contract around a small MLP h on the dimensionless
  features [ln(λA/s) ‖ ln(λB/s) ‖ ln(λ̂/s)] (s = max(λA_k, λB_k), each held to `LOG_FLOOR`),
  ln σ = h(a, b, û) + h(b, a, û) (commutative; the features are scale-free, so the interval scales with
  the eigenvalues), trained by the Gaussian negative log-likelihood of r_i (eigenvalues above 1e-6).
  The central values are the shipped model's, untouched.
- **Split conformal calibration**: the head is fitted on the rows of even identities; on the odd ones,
  q = the ⌈(n+1)·0.9⌉-th smallest |r_i|/σ_i, so the interval λ̂_i·exp(±q σ_i) covers 90 % of held-out
  eigenvalues whatever the Gaussian assumption's error. The log-sd it implies is q σ_i / 1.645.
- **Spread** of a result: the mean over i of the log half-width q σ_i; **novelty**: the spread over
  its 99th percentile on the held-out bodies of training identities (the training world), so > 1 warns.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn

from .data import load_split
from .evaluate import closed, predict, relative_errors, spearman
from .model import LOG_FLOOR
from .points import load_points
from .train import OTHER_DATASET, load_model, split_train_val, training_rows

COVERAGE = 0.9
Z90 = 1.6448536269514722  # the standard normal's 95th percentile: half-width = 1.645 sd
STRAT_ROWS = [f"{t}/{w}{r}" for t in ("test_a", "test_b") for w in ("known", "unknown") for r in ("", "_remeshed")]
WORLD_ROWS = ("cuts", "views", "complete", "cuts_points", "views_points", "complete_points")


@dataclass
class SpreadConfig:
    width: int = 128
    depth: int = 2
    dropout: float = 0.1
    epochs: int = 400
    lr: float = 3e-3
    weight_decay: float = 1e-3
    seed: int = 0


def features(lam: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
    return torch.log(torch.clamp(lam / s, min=LOG_FLOOR))


class SpreadHead(nn.Module):
    """ln σ_i of ln(λ_i / λ̂_i) from (λA, λB, λ̂): ρ(g(a, b, û) + g(b, a, û)) on scale-free features, the
    union MLP's form (`model.UnionMLP`) with the union's own features as a third input."""

    def __init__(self, k: int, cfg: SpreadConfig) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        width = 3 * k
        for _ in range(cfg.depth):
            layers += [nn.Linear(width, cfg.width), nn.GELU(), nn.Dropout(cfg.dropout)]
            width = cfg.width
        self.g = nn.Sequential(*layers)
        self.rho = nn.Linear(width, k)
        nn.init.zeros_(self.rho.weight)
        nn.init.constant_(self.rho.bias, math.log(0.1))  # ln σ starts at ln 0.1

    def forward(self, lam_a: torch.Tensor, lam_b: torch.Tensor, lam_u: torch.Tensor) -> torch.Tensor:
        s = torch.maximum(lam_a[..., -1:], lam_b[..., -1:]).clamp_min(1e-12)
        fa, fb, fu = features(lam_a, s), features(lam_b, s), features(lam_u, s)
        z = self.g(torch.cat([fa, fb, fu], dim=-1)) + self.g(torch.cat([fb, fa, fu], dim=-1))
        return self.rho(z)


def residuals(pred: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(r, ok): r_i = ln(truth_i / pred_i) where truth_i > 1e-6 and pred_i > 0 (ok), else 0."""
    ok = (truth > 1e-6) & (pred > 0)
    r = np.where(ok, np.log(np.where(ok, truth, 1.0) / np.where(ok, pred, 1.0)), 0.0)
    return r, ok


class Gate:
    """The binary's road: the general model's union, and the completion model's where that is closed.
    `route` says which (True: completion)."""

    def __init__(self, general, completion) -> None:
        self.general, self.completion = general, completion

    def __call__(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u = predict(self.general, a, b)
        route = closed(u)
        if route.any():
            u[route] = predict(self.completion, a[route], b[route])
        return u, route


def held_out_training_rows(run: str) -> dict[str, np.ndarray]:
    """The validation bodies the run held out while training (its seed's draw, as train.py made it),
    with `cloud`: whether the row's source is a point-cloud split (`*_points`)."""
    info = json.loads((Path(run) / "info.json").read_text())
    tc = info["train_config"]
    data = str(Path(run).parent.parent / tc["data"]) if not Path(tc["data"]).exists() else tc["data"]
    split = tc["split"]
    if ":" in split and not Path(tc["data"]).exists():
        split = "+".join(s if ":" not in s else f"{Path(run).parent.parent / s.split(':', 1)[0]}:{s.split(':', 1)[1]}"
                         for s in split.split("+"))
    d, _ = training_rows(data, split)
    if tc.get("identities"):
        ident = d["meta"][:, 0]
        d = {k: v[(ident < tc["identities"]) | (ident >= OTHER_DATASET)] for k, v in d.items()}
    _, va = split_train_val(d, tc["val_frac"], np.random.default_rng(tc["seed"]))
    clouds = np.array(["_points" in name for name in split.split("+")])
    return {**{k: v[va] for k, v in d.items()}, "cloud": clouds[d["source"][va]]}


@dataclass
class Rows:
    """Pairs with their gated prediction: a, b, truth, pred, route (True: the completion model made
    pred), whether the parts were point clouds, identity, and the row name of each."""
    a: np.ndarray
    b: np.ndarray
    truth: np.ndarray
    pred: np.ndarray
    route: np.ndarray
    cloud: np.ndarray
    identity: np.ndarray
    name: np.ndarray

    @staticmethod
    def join(parts: list["Rows"]) -> "Rows":
        return Rows(*(np.concatenate([getattr(p, f) for p in parts]) for f in Rows.__dataclass_fields__))

    @staticmethod
    def unlabelled(a: np.ndarray, b: np.ndarray, pred: np.ndarray, route: np.ndarray, cloud: bool) -> "Rows":
        """Predicted pairs without a truth (it is set to the prediction), identity or name."""
        n = len(a)
        return Rows(a, b, pred, pred, route, np.full(n, cloud), np.zeros(n, np.int64), np.array([""] * n))

    def take(self, sel: np.ndarray) -> "Rows":
        return Rows(*(getattr(self, f)[sel] for f in Rows.__dataclass_fields__))


def rows_of(name: str, a, b, truth, identity, gate: Gate, completion_only: bool, cloud) -> Rows:
    """The pairs through the gate (or, for completion rows, the completion model alone, as `retrieve`)."""
    if completion_only:
        pred, route = predict(gate.completion, a, b), np.ones(len(a), bool)
    else:
        pred, route = gate(a, b)
    return Rows(a, b, truth, pred, route, np.broadcast_to(cloud, (len(a),)).copy(), identity.astype(np.int64),
                np.array([name] * len(a)))


def calibration_rows(world: str, gate: Gate, general_run: str, completion_run: str) -> Rows:
    """Rows the heads learn from and are calibrated on (module docs): the runs' own held-out bodies and
    the wide world's `val` group."""
    parts = []
    g = held_out_training_rows(general_run)
    parts.append(rows_of("train_heldout/general", g["lam_a"], g["lam_b"], g["lam_u"], g["meta"][:, 0], gate, False, g["cloud"]))
    c = held_out_training_rows(completion_run)
    parts.append(rows_of("train_heldout/completion", c["lam_a"], c["lam_b"], c["lam_u"], c["meta"][:, 0], gate, True, c["cloud"]))
    return Rows.join(parts + world_rows(world, "val", gate))


def world_rows(world: str, group: str, gate: Gate) -> list[Rows]:
    """Each of `WORLD_ROWS` of the wide world's `group`: completion rows by the completion model (as
    `retrieve` folds them), the others through the gate."""
    parts = []
    for row in WORLD_ROWS:
        d = load_split(world, f"{group}/{row}")
        if "meta" in d and len(d["meta"]):
            parts.append(rows_of(f"{group}/{row}", d["lam_a"], d["lam_b"], d["lam_u"], d["meta"][:, 0], gate,
                                 row.startswith("complete"), row.endswith("_points")))
    return parts


def test_rows(world: str, strat: str, gate: Gate) -> Rows:
    """TEST A and B (the old dataset, meshes and clouds) and TEST C (the wide world's far identities)."""
    parts = []
    for row in STRAT_ROWS:
        d = load_split(strat, row)
        if "meta" in d and len(d["meta"]):
            parts.append(rows_of(row, d["lam_a"], d["lam_b"], d["lam_u"], d["meta"][:, 0], gate, False, False))
        pts = load_points(strat, row) if not row.endswith("_remeshed") else None
        if pts is not None:
            ok = pts["ok"]
            parts.append(rows_of(f"{row}_points", pts["lam_a"][ok], pts["lam_b"][ok], d["lam_u"][ok],
                                 d["meta"][ok, 0], gate, False, True))
    return Rows.join(parts + world_rows(world, "test_c", gate))


def fit_head(rows: Rows, cfg: SpreadConfig) -> SpreadHead:
    torch.manual_seed(cfg.seed)
    head = SpreadHead(rows.a.shape[1], cfg)
    t = [torch.tensor(x, dtype=torch.float32) for x in (rows.a, rows.b, rows.pred)]
    r, ok = residuals(rows.pred, rows.truth)
    r, ok = torch.tensor(r, dtype=torch.float32), torch.tensor(ok)
    opt = torch.optim.AdamW(head.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, cfg.epochs)
    gen = torch.Generator().manual_seed(cfg.seed)
    n = len(r)
    for _ in range(cfg.epochs):
        head.train()
        perm = torch.randperm(n, generator=gen)
        for i in range(0, n, 256):
            idx = perm[i:i + 256]
            log_sd = head(t[0][idx], t[1][idx], t[2][idx])
            nll = log_sd + 0.5 * (r[idx] / log_sd.exp()) ** 2
            loss = nll[ok[idx]].mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        sched.step()
    head.eval()
    return head


def log_sd(head: SpreadHead, rows: Rows) -> np.ndarray:
    with torch.no_grad():
        return head(*(torch.tensor(x, dtype=torch.float32) for x in (rows.a, rows.b, rows.pred))).double().numpy()


def conformal_q(scores: np.ndarray, coverage: float = COVERAGE) -> float:
    """The split-conformal quantile: the ⌈(n+1)·coverage⌉-th smallest score."""
    s = np.sort(scores)
    return float(s[min(len(s) - 1, math.ceil((len(s) + 1) * coverage) - 1)])


def pair_errors(rows: Rows) -> np.ndarray:
    """Per pair, the report's error (`evaluate.relative_errors`)."""
    return relative_errors(rows.pred, rows.truth)


MODELS = ("general", "completion")
INPUTS = ("meshes", "clouds")


def cells(rows: Rows):
    """(model, input kind, selection) for each calibration cell: the model that made the rows'
    unions and whether their parts were point clouds (the binary knows both)."""
    for key, by_completion in zip(MODELS, (False, True)):
        for kind, cloud in zip(INPUTS, (False, True)):
            yield key, kind, (rows.route == by_completion) & (rows.cloud == cloud)


def spread_of(half_width: np.ndarray) -> np.ndarray:
    """A result's one-number spread: the mean log half-width over λ2..λk (a closed union's λ1 is its
    zero mode, whose ratio says nothing)."""
    return half_width[:, 1:].mean(1)


@dataclass
class Calibrated:
    """A fitted head per model, the conformal q per (model, input kind), and per model the novelty
    reference: the 99th percentile of the spread of its unions of held-out bodies of training
    identities (the training world)."""
    heads: dict[str, SpreadHead]
    q: dict[str, dict[str, float]]
    novelty_ref: dict[str, float]

    def half_width(self, rows: Rows) -> np.ndarray:
        """Per eigenvalue, the log half-width q σ_i of the model that made it."""
        out = np.zeros_like(rows.pred)
        for key, kind, sel in cells(rows):
            if sel.any():
                out[sel] = self.q[key][kind] * np.exp(log_sd(self.heads[key], rows.take(sel)))
        return out

    def novelty(self, rows: Rows, half_width: np.ndarray) -> np.ndarray:
        """Per pair, its spread over the novelty reference of the model that made it (> 1: warn)."""
        ref = np.where(rows.route, self.novelty_ref["completion"], self.novelty_ref["general"])
        return spread_of(half_width) / ref


def calibrate(cal: Rows, cfg: SpreadConfig) -> tuple[Calibrated, Rows]:
    """Heads fitted on even identities, q from odd ones; returns them and the odd (calibration) rows."""
    even = cal.identity % 2 == 0
    heads = {key: fit_head(cal.take((cal.route == (key == "completion")) & even), cfg) for key in MODELS}
    q: dict[str, dict[str, float]] = {key: {} for key in MODELS}
    for key, kind, sel in cells(cal):
        part = cal.take(sel & ~even)
        r, ok = residuals(part.pred, part.truth)
        q[key][kind] = conformal_q((np.abs(r) / np.exp(log_sd(heads[key], part)))[ok])
    c = Calibrated(heads, q, {})
    odd = cal.take(~even)
    seen = odd.take(np.char.startswith(odd.name.astype(str), "train_heldout"))
    spread = spread_of(c.half_width(seen))
    c.novelty_ref = {key: float(np.quantile(spread[seen.route == (key == "completion")], 0.99)) for key in MODELS}
    return c, odd


def row_report(rows: Rows, c: Calibrated) -> dict[str, dict]:
    hw = c.half_width(rows)
    r, ok = residuals(rows.pred, rows.truth)
    inside = (np.abs(r) <= hw) & ok
    spread, novelty = spread_of(hw), c.novelty(rows, hw)
    err = pair_errors(rows)
    out = {}
    for name in dict.fromkeys(rows.name.tolist()):
        sel = rows.name == name
        o = ok[sel]
        out[name] = {"pairs": int(sel.sum()), "coverage": float(inside[sel].sum() / o.sum()),
                     "half_width": float(np.median(hw[sel][o])), "error": float(err[sel].mean()),
                     "spearman": spearman(spread[sel], err[sel]) if sel.sum() > 2 else float("nan"),
                     "warned": float((novelty[sel] > 1).mean())}
    return out


def save_heads(c: Calibrated, cfg: SpreadConfig, out: Path, cmd: str, train_hash: dict[str, str]) -> None:
    """`out/spread_{general,completion}/spread.pt`: each head's weights, config, q and novelty
    reference, for `export.py --spread`."""
    for key in MODELS:
        d = out / f"spread_{key}"
        d.mkdir(parents=True, exist_ok=True)
        torch.save({"state_dict": c.heads[key].state_dict(), "spread_config": asdict(cfg),
                    "k": c.heads[key].rho.out_features, "q": c.q[key], "novelty_reference": c.novelty_ref[key],
                    "coverage": COVERAGE, "command": cmd, "central_train_hash": train_hash[key]}, d / "spread.pt")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--general", default="runs/joint_general_do10_e100")
    ap.add_argument("--completion", default="runs/joint_complete_do10_e100")
    ap.add_argument("--world", default="data/world")
    ap.add_argument("--strat", default="data/strat")
    ap.add_argument("--out", default="runs", help="where the heads go (spread_general/, spread_completion/)")
    ap.add_argument("--report", default=str(Path(__file__).resolve().parents[1] / "RESULTS_uncertainty.md"))
    ap.add_argument("--compare", default=None, metavar="GENERAL,COMPLETION",
                    help="two more runs: their disagreement with the shipped ones and MC dropout are measured "
                         "beside the head as spread signals (the method's comparison table)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    cmd = "python -m specunion_train.uncertainty " + " ".join(
        f"--{k} {v}" for k, v in vars(args).items() if v is not None and k != "report")
    general, gi = load_model(Path(args.general) / "model.pt")
    completion, ci = load_model(Path(args.completion) / "model.pt")
    gate = Gate(general, completion)
    cal = calibration_rows(args.world, gate, args.general, args.completion)
    test = test_rows(args.world, args.strat, gate)
    cfg = SpreadConfig()
    c, odd = calibrate(cal, cfg)
    save_heads(c, cfg, Path(args.out), cmd, {"general": gi["train_hash"], "completion": ci["train_hash"]})
    res = {"rows": {**row_report(odd, c), **row_report(test, c)}, "q": c.q, "novelty_reference": c.novelty_ref,
           "targets": targets(test, c), "novelty": novelty_report(test, cal, c, args.general), "chains": chain_report(c, gate, args.world, args.strat),
           "retrieval": retrieval_report(c, gate, args.world), "calibration_rows": int(len(cal.a))}
    if args.compare:
        g2, c2 = (load_model(Path(r) / "model.pt")[0] for r in args.compare.split(","))
        res["signals"] = signal_report(test, c, gate, Gate(g2, c2))
    Path(args.report).with_suffix(".json").write_text(json.dumps(res, indent=1))
    Path(args.report).write_text(markdown(res, cmd))
    print(markdown(res, cmd))


def with_spread(c: Calibrated, a: np.ndarray, b: np.ndarray, gate: Gate, cloud: bool) -> tuple[np.ndarray, np.ndarray]:
    """The gated union of (a, b) and its per-eigenvalue log half-width."""
    pred, route = gate(a, b)
    return pred, c.half_width(Rows.unlabelled(a, b, pred, route, cloud))


CHAIN_RULES = ("last fold only", "root sum of squares", "sampled")
SAMPLES = 32


def fold_with_spread(c: Calibrated, gate: Gate, a, b, d, rule: str, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """U(U(a, b), d) and its log half-width under `rule`: the last fold's own (`last fold only`); that
    and the first fold's added in quadrature, index by index (`root sum of squares`); or the second
    fold run on `SAMPLES` draws of the first fold's union, ln λ_i shifted by one standard normal
    number per draw times its log-sd (the errors of a union's eigenvalues move together), and the
    draws' 5–95 % log range added in quadrature to the last fold's own (`sampled`)."""
    u1, h1 = with_spread(c, a, b, gate, False)
    u2, h2 = with_spread(c, u1, d, gate, False)
    if rule == "last fold only":
        return u2, h2
    if rule == "root sum of squares":
        return u2, np.sqrt(h2 ** 2 + h1 ** 2)
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(SAMPLES):
        z = rng.standard_normal((len(a), 1))
        draws.append(np.log(np.maximum(predict(gate.general, np.sort(u1 * np.exp(z * h1 / Z90), axis=1), d), 1e-12)))
    lo, hi = np.quantile(np.array(draws), [0.05, 0.95], axis=0)
    return u2, np.sqrt(h2 ** 2 + ((hi - lo) / 2) ** 2)


def chain_report(c: Calibrated, gate: Gate, world: str, strat: str) -> dict[str, dict]:
    """Coverage and median half-width of each rule on chains U(U(a, b), c) against a ∪ b ∪ c: the old
    dataset's 100 triples of overlapping regions (`strat/triples`, where the rule is chosen: the wide
    world's val group has no triples) and TEST C's cut triples and three views."""
    from .world import KINDS
    with np.load(Path(strat) / "dataset.npz") as z:
        sets = [("strat/triples", z["triples/lam"][:, [0, 1, 2, 5]])]
    t = load_split(world, "test_c/triples")
    for label, kind in (("chain_cuts", "chain_abc"), ("chain_views", "views3")):
        sets.append((f"test_c/{label}", t["lam"][t["meta"][:, 2] == KINDS.index(kind)][:, [0, 1, 2, 4]]))
    out = {}
    for name, lam in sets:
        out[name] = {"pairs": int(len(lam))}
        for rule in CHAIN_RULES:
            u, hw = fold_with_spread(c, gate, lam[:, 0], lam[:, 1], lam[:, 2], rule)
            r, ok = residuals(u, lam[:, 3])
            out[name][rule] = {"coverage": float(((np.abs(r) <= hw) & ok).sum() / ok.sum()),
                               "half_width": float(np.median(hw[ok]))}
    return out


def label_distances(d: np.ndarray, db_identity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per query, the identities in order of their nearest body, and those distances."""
    ids = np.unique(db_identity)
    per = np.stack([np.where(db_identity[None, :] == i, d, np.inf).min(1) for i in ids], axis=1)
    order = np.argsort(per, axis=1)
    return ids[order], np.take_along_axis(per, order, axis=1)


def retrieval_report(c: Calibrated, gate: Gate, world: str) -> dict[str, dict]:
    """Top-1 and top-5 identity from two views through the completion model, with the plain
    `relative` distance (rms of ln(q_i / r_i), i ≥ 2) and with each term divided by the query's own
    log-sd (half-width / 1.645); and selective top-1: answering only the half of the queries whose
    margin (1 − the first identity's distance / the second's, as the binary's `margin`) is the larger."""
    out = {}
    for grp in ("val", "test_c"):
        d = load_split(world, f"{grp}/views")
        cc = load_split(world, f"{grp}/complete")
        if "meta" not in d:
            continue
        bodies = np.concatenate([d["meta"][:, :2], cc["meta"][:, :2]])
        fulls = np.concatenate([d["lam_full"], cc["lam_full"]])
        db_body, first = np.unique(bodies, axis=0, return_index=True)
        db = fulls[first]
        q_body = d["meta"][:, :2]
        pred = predict(gate.completion, d["lam_a"], d["lam_b"])
        sd = c.half_width(Rows.unlabelled(d["lam_a"], d["lam_b"], pred, np.ones(len(pred), bool), False))[:, 1:] / Z90
        lq, lr = np.log(np.maximum(pred[:, 1:], 1e-12)), np.log(np.maximum(db[:, 1:], 1e-12))
        diff = lq[:, None, :] - lr[None, :, :]
        own = (q_body[:, None, :] == db_body[None, :, :]).all(axis=2)
        res = {"queries": int(len(pred))}
        for name, dist in (("plain", np.sqrt((diff ** 2).mean(2))),
                           ("weighted", np.sqrt(((diff / sd[:, None, :]) ** 2).mean(2)))):
            dist = np.where(own, np.inf, dist)
            ids, dl = label_distances(dist, db_body[:, 0])
            right = ids == q_body[:, :1]
            margin = 1 - dl[:, 0] / np.maximum(dl[:, 1], 1e-300)
            answered = margin >= np.median(margin)
            res[name] = {"top1": float(right[:, 0].mean()), "top5": float(right[:, :5].any(1).mean()),
                         "selective_top1": float(right[answered, 0].mean())}
        out[grp] = res
    return out


def test_groups(rows: Rows) -> dict[str, np.ndarray]:
    names = rows.name.astype(str)
    groups = {g: np.char.startswith(names, g) for g in ("test_a", "test_b", "test_c")}
    groups["A+B+C pooled"] = np.ones(len(names), bool)
    return groups


def targets(test: Rows, c: Calibrated) -> dict:
    """Spearman between a pair's spread and its error per test and pooled; the novelty warning's rate
    on TEST A's pairs and on the pairs whose error is above 3× TEST A's median (meshes)."""
    hw = c.half_width(test)
    spread, warn, err = spread_of(hw), c.novelty(test, hw) > 1, pair_errors(test)
    groups = test_groups(test)
    names = test.name.astype(str)
    a_meshes = groups["test_a"] & ~np.char.endswith(names, "_points")
    bar = 3 * float(np.median(err[a_meshes]))
    high = err > bar
    return {"spearman": {g: spearman(spread[sel], err[sel]) for g, sel in groups.items()},
            "bar": bar, "high_pairs": int(high.sum()), "warned_high": float(warn[high].mean()),
            "warned_test_a": float(warn[groups["test_a"]].mean()),
            "warned_test_a_meshes": float(warn[a_meshes].mean())}


def pair_features(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A pair's scale-free, order-free features: [min ‖ max] of ln(max(λ/s, 1e-4)) per index."""
    s = np.maximum(a[:, -1:], b[:, -1:])
    fa, fb = np.log(np.maximum(a / s, LOG_FLOOR)), np.log(np.maximum(b / s, LOG_FLOOR))
    return np.concatenate([np.minimum(fa, fb), np.maximum(fa, fb)], axis=1)


def novelty_report(test: Rows, cal: Rows, c: Calibrated, general_run: str) -> dict:
    """The shipped novelty (spread over its training-world 99th percentile) against a feature
    distance: the Mahalanobis distance of `pair_features` to the general model's training pairs,
    over its 99th percentile on the held-out bodies, and the larger of the two; each one's warning
    rate on the pairs above the bar and on TEST A. And the bound the targets meet: the share of
    TEST A's own pairs above the bar (the warning cannot fire on 90 % of those and on ≤ 5 % of TEST A
    when that share exceeds 5.6 %)."""
    tc = json.loads((Path(general_run) / "info.json").read_text())["train_config"]
    d, _ = training_rows(tc["data"], tc["split"])
    f = pair_features(d["lam_a"], d["lam_b"])
    mean, precision = f.mean(0), np.linalg.pinv(np.cov(f.T))

    def distance(rows: Rows) -> np.ndarray:
        x = pair_features(rows.a, rows.b) - mean
        return np.sqrt(np.einsum("ij,jk,ik->i", x, precision, x))

    held = cal.take(np.char.startswith(cal.name.astype(str), "train_heldout"))
    ref = float(np.quantile(distance(held), 0.99))
    hw = c.half_width(test)
    scores = {"spread (shipped)": c.novelty(test, hw), "feature distance": distance(test) / ref}
    scores["larger of the two"] = np.maximum(*scores.values())
    err = pair_errors(test)
    groups = test_groups(test)
    bar = 3 * float(np.median(err[groups["test_a"] & ~np.char.endswith(test.name.astype(str), "_points")]))
    high = err > bar
    out = {name: {"warned_high": float((v[high] > 1).mean()), "warned_test_a": float((v[groups["test_a"]] > 1).mean())}
           for name, v in scores.items()}
    in_a = groups["test_a"]
    out["test_a_share_above_bar"] = float(high[in_a].mean())
    # Firing on 90 % of all pairs above the bar needs, at best (every other one fired), this many of
    # TEST A's own: a share of TEST A no warning can stay under.
    out["least_test_a_warned"] = float(max(0.0, math.ceil(0.9 * high.sum()) - (high & ~in_a).sum()) / in_a.sum())
    return out


def mc_dropout(model, a: np.ndarray, b: np.ndarray, passes: int = 16) -> np.ndarray:
    """Per pair, the mean over λ2..λk of the sd of ln λ over `passes` dropout draws."""
    torch.manual_seed(0)
    model.train()
    try:
        draws = [np.log(np.maximum(predict(model, a, b), 1e-12)) for _ in range(passes)]
    finally:
        model.eval()
    return np.std(draws, axis=0)[:, 1:].mean(1)


def signal_report(test: Rows, c: Calibrated, gate: Gate, other: Gate) -> dict:
    """Spearman with the pair's error of three spread signals: the head's spread, the disagreement
    of the shipped models with two others (mean |ln(λ̂ / λ̂')| over λ2..λk, a two-member ensemble),
    and MC dropout (the shipped models' dropout left on)."""
    signals = {"spread head": spread_of(c.half_width(test)),
               "ensemble disagreement": np.zeros(len(test.a)), "MC dropout": np.zeros(len(test.a))}
    for mine, theirs, sel in ((gate.general, other.general, ~test.route), (gate.completion, other.completion, test.route)):
        if sel.any():
            p2 = predict(theirs, test.a[sel], test.b[sel])
            signals["ensemble disagreement"][sel] = np.abs(np.log(np.maximum(p2, 1e-12) / np.maximum(test.pred[sel], 1e-12)))[:, 1:].mean(1)
            signals["MC dropout"][sel] = mc_dropout(mine, test.a[sel], test.b[sel])
    err = pair_errors(test)
    return {name: {g: spearman(v[sel], err[sel]) for g, sel in test_groups(test).items()} for name, v in signals.items()}


def pct(hw: float) -> str:
    """A log half-width as the interval's upper factor, in percent: exp(hw) − 1."""
    return f"±{math.expm1(hw):.0%}"


def markdown(res: dict, cmd: str) -> str:
    t = res["targets"]
    lines = ["# How sure a union is: calibrated intervals and the novelty warning", "",
             f"Made by `{cmd}` (from `python_train/`; about a minute on one core).", "",
             "The method and why: the module docstring of `specunion_train/uncertainty.py`. Heads learn from "
             f"{res['calibration_rows']} rows no central model trained on (held-out bodies of the training runs, "
             "the wide world's `val` group), fitted on even identities and calibrated on odd ones; the `train_heldout/*` "
             "and `val/*` rows below are the odd (calibration) half, every `test_*` row is untouched.", "",
             "Conformal q (the interval is λ̂·exp(±q σ)): " + "; ".join(
                 f"{m}: meshes {v['meshes']:.3f}, clouds {v['clouds']:.3f}" for m, v in res["q"].items())
             + ". Novelty reference (the 99th percentile of the spread on held-out bodies of training identities, "
             "a log half-width): " + ", ".join(f"{m} {v:.3f}" for m, v in res["novelty_reference"].items()) + ".", "",
             "## Every row", "",
             "Coverage: share of true eigenvalues (above 1e-6) inside their 90 % interval (target 85–95 %). Width: "
             "the median interval as ±% of the eigenvalue. Spearman: between a pair's spread (mean log half-width "
             "over λ2..λk) and its error (mean relative error). Warned: share of pairs whose spread is beyond the "
             "novelty reference.", "",
             "| row | pairs | error | coverage | width | Spearman | warned |", "|---|---:|---:|---:|---:|---:|---:|"]
    for name, v in res["rows"].items():
        lines.append(f"| {name} | {v['pairs']} | {v['error']:.1%} | {v['coverage']:.1%} | {pct(v['half_width'])} | "
                     f"{v['spearman']:.2f} | {v['warned']:.1%} |")
    lines += ["", "## The targets", "",
              "- Spearman (spread, error), target ≥ 0.5: " + ", ".join(f"{g} {v:.2f}" for g, v in t["spearman"].items()) + ".",
              f"- Novelty warning on the {t['high_pairs']} test pairs whose error is above 3× TEST A's median "
              f"({t['bar']:.1%}): {t['warned_high']:.1%} (target ≥ 90 %); on TEST A's pairs {t['warned_test_a']:.1%} "
              f"(meshes {t['warned_test_a_meshes']:.1%}; target ≤ 5 %).", "",
              "## Why the novelty warning cannot reach its target", "",
              f"TEST A's own pairs above the bar are {res['novelty']['test_a_share_above_bar']:.1%} of TEST A (its point-cloud "
              "rows, mostly). A warning that fires on 90 % of the pairs above the bar must, even if it fires on every one of "
              f"TEST B's and C's, fire on {res['novelty']['least_test_a_warned']:.1%} of TEST A: the ≤ 5 % target is out of "
              "reach whatever the score. Scores measured at their training-world "
              "99th percentile (`novelty_report`; the feature distance is the Mahalanobis distance of the pair's "
              "scale-free features to the general model's training pairs):", "",
              "| score | warned: pairs above the bar | warned: TEST A |", "|---|---:|---:|"]
    for name, v in res["novelty"].items():
        if isinstance(v, dict):
            lines.append(f"| {name} | {v['warned_high']:.1%} | {v['warned_test_a']:.1%} |")
    lines += ["", "Neither score sees what makes these unions wrong: how the two parts meet is not in their spectra "
              "(a perfect gate still leaves TEST C cuts at 12.5 %, `RESULTS_world.md`), and twenty scale-free "
              "eigenvalue ratios are not distinctive enough for a distance to the training pairs to single out "
              "the pairs that go wrong. The warning is kept for what it does catch: spreads beyond anything the training "
              "world gives.", ""]
    if "signals" in res:
        groups = list(next(iter(res["signals"].values())).keys())
        lines += ["## Which spread signal ranks the error", "",
                  "Spearman with the pair's error on the test rows (`--compare`: the ensemble's second members).", "",
                  "| signal | " + " | ".join(groups) + " |", "|---|" + "---:|" * len(groups)]
        for name, v in res["signals"].items():
            lines.append(f"| {name} | " + " | ".join(f"{v[g]:.2f}" for g in groups) + " |")
        lines.append("")
    lines += ["## Chains: how a fold carries its input's spread", "",
              "Coverage (and median width) of U(U(a, b), c)'s 90 % intervals against a ∪ b ∪ c under each rule "
              "(`fold_with_spread`). The binary's `chain` uses the root sum of squares: deterministic, one network pass "
              "per fold, and never below sampling's coverage on these rows. Sampling is nearer 90 % on the old "
              "dataset's triples (`strat/triples`, 100 triples of overlapping regions, the wide world's val group "
              "having none); the TEST C chains were in view when the rule was chosen, so they are no untouched "
              "test of it.", "",
              "| chains | triples | " + " | ".join(CHAIN_RULES) + " |", "|---|---:|" + "---:|" * len(CHAIN_RULES)]
    for name, v in res["chains"].items():
        lines.append(f"| {name} | {v['pairs']} | " + " | ".join(
            f"{v[r]['coverage']:.1%} ({pct(v[r]['half_width'])})" for r in CHAIN_RULES) + " |")
    lines += ["", "## Retrieval from two views", "",
              "Top-1 / top-5 identity through the completion model with the plain `relative` distance and with each "
              "term divided by the query's log-sd; selective top-1: on the half of the queries with the larger margin "
              "(1 − first identity's distance / second's, the binary's `margin`).", "",
              "| group | queries | distance | top-1 | top-5 | selective top-1 |", "|---|---:|---|---:|---:|---:|"]
    for grp, r in res["retrieval"].items():
        for name in ("plain", "weighted"):
            v = r[name]
            lines.append(f"| {grp} | {r['queries']} | {name} | {v['top1']:.1%} | {v['top5']:.1%} | {v['selective_top1']:.1%} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
