"""Train the union model: `python -m specunion_train.train --config configs/general.json` (the shipped general model).

The shipped models are the `mlp` variant, trained by `configs/general.json` and `configs/completion.json`
(AdamW, one cycle, `rel_mse`; see below). Without a config the defaults are the paper's recipe, on the
`transformer` variant: loss = MSE between predicted and true eigenvalues (the network predicts offsets;
their cumulative sum is compared), averaged over both input orders; Adam (lr 2e-4, weight decay 1e-5);
CosineAnnealingWarmRestarts(T_0 = 10, T_mult = 2) stepped once per epoch; batch 32; gradient norm
clipped at 10. A random 5 % of the training pairs (by body) is held out for validation.
With `--resume RUN`, training continues RUN's model from its last epoch (same config and data; the
sampling stream is replayed, and the optimizer state restored when RUN saved it) up to `--epochs`.
With `--minutes`, training stops at a restart-cycle end (10, 30, 70, 150, ... epochs): at each one it goes
on to the next only if the mean epoch time so far says that one fits the budget; otherwise it runs
`--epochs`. `--config FILE` reads the settings from a JSON file (`configs/general.json` and
`configs/completion.json` are the shipped models' runs, whole); flags given beside it win.
`--optimizer adamw --schedule onecycle` (the `mlp` variant's recipe) replaces Adam and the
restarts by AdamW and one cycle over all `--epochs` to `--lr`, stepped per batch (`--minutes` then only
stops at `--epochs`).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from .data import load_split
from .model import ModelConfig, build_model, count_parameters


@dataclass
class TrainConfig:
    data: str = "data/full"
    out: str = "runs/default"
    variant: str = "transformer"  # ModelConfig.variant (the shipped models: "mlp", configs/*.json)
    seed: int = 0
    epochs: int = 70
    minutes: float | None = None
    batch_size: int = 32
    lr: float = 2e-4
    weight_decay: float = 1e-5
    t0: int = 10
    t_mult: int = 2
    clip: float = 10.0
    val_frac: float = 0.05
    threads: int = 1
    both_orders: bool = True
    loss: str = "mse"  # "mse" (the paper: raw eigenvalues), "rel_mse" or "log_mse" (see union_loss)
    input_gain: float = 1.0  # ModelConfig.input_gain (transformer variant)
    dropout: float = 0.1  # ModelConfig.dropout (the paper: 0.1)
    resume: str = ""  # a run directory to continue from (see the module doc)
    optimizer: str = "adam"  # "adam" (the paper) or "adamw"
    schedule: str = "cosine_restarts"  # "cosine_restarts" (the paper, per epoch) or "onecycle" (per batch)
    mlp_width: int = 512  # ModelConfig.mlp_width (mlp variant)
    mlp_depth: int = 3  # ModelConfig.mlp_depth (mlp variant)
    absorb: bool = False  # also train on (λ(A ∪ B), λA) → λ(A ∪ B) and (λ(A ∪ B), λB) → λ(A ∪ B) (see absorption)
    points: bool = False  # also train on the pairs' point-cloud spectra (points_train.npz; see with_points)
    closed: bool = False  # also train on more whole-body pairs (closed_train.npz; see with_closed)
    closed_every: int = 1  # of those, every n-th pair
    closed_only: bool = False  # only rows whose union is the whole body (scenario 1): a specialist for a gate
    type_fraction: float = 1.0  # train on the pairs of this random share of the pair types (see of_types)
    split: str = "train"  # the rows to train on, `+`-joined sources (see training_rows; world.py: `complete_train`)
    identities: int = 0  # train only on the rows of --data's identities 0..N-1 (0: all), for the identity curve


OTHER_DATASET = 1_000_000  # identity offset of the rows of another dataset than --data (training_rows)


def training_rows(data: str, split: str) -> tuple[dict[str, np.ndarray], str]:
    """The rows of `split` of the dataset `data`, or of several sources joined by `+`, each `SPLIT` (of
    `data`) or `DIR:SPLIT` (of the dataset in DIR), and `SPLIT[whole]` only its rows whose union is the
    whole body (scenario 1), e.g. `train+train_points+data/strat:train`: lam_a, lam_b, lam_u,
    meta's first four columns (identity, pose, kind, scenario), which every dataset writes alike, and
    `source`, each row's source by its place in `split` (0, 1, ...); the
    identities of the i-th other dataset offset by i·10⁶, so that bodies stay apart in the validation
    draw. Returns the rows and the training-set hash to stamp on the model: the dataset's own for one
    split of `data` (as before sources could be joined), else SHA-256 over each source's dataset hash
    and split."""
    sources = [(data, name) if ":" not in name else tuple(name.split(":", 1)) for name in split.split("+")]
    dirs = list(dict.fromkeys(d for d, _ in sources if d != data))
    parts, tags = [], []
    for d, name in sources:
        whole = name.endswith("[whole]")
        rows = load_split(d, name.removesuffix("[whole]"))
        if "meta" not in rows or len(rows["meta"]) == 0:
            raise SystemExit(f"--split {split}: {d}/dataset.npz has no rows {name!r}")
        if whole:
            rows = {k: v[rows["meta"][:, 3] == 1] for k, v in rows.items()}
        meta = rows["meta"][:, :4].copy()
        if d != data:
            meta[:, 0] += OTHER_DATASET * (1 + dirs.index(d))
        parts.append({**{k: rows[k] for k in ("lam_a", "lam_b", "lam_u")}, "meta": meta,
                      "source": np.full(len(meta), len(parts))})
        tags.append(f"{name}@{json.loads((Path(d) / 'summary.json').read_text())['train_hash']}")
    if len(parts) == 1 and sources[0][0] == data:
        return parts[0], tags[0].split("@")[1]
    joined = {k: np.concatenate([q[k] for q in parts]) for k in parts[0]}
    return joined, hashlib.sha256("+".join(tags).encode()).hexdigest()


def union_loss(model: torch.nn.Module, a: torch.Tensor, b: torch.Tensor, u: torch.Tensor,
               both_orders: bool = True, loss: str = "mse") -> torch.Tensor:
    """The training loss, averaged over both input orders (as the paper). The model is commutative by
    construction, so the two orders differ only in their dropout masks; `both_orders=False` computes
    one order, half the cost.

    - `mse` (the paper): mean (pred_i − true_i)² on raw eigenvalues; a pair weighs as s² where
      s = max(λA_k, λB_k), and within a pair the top eigenvalues dominate.
    - `rel_mse`: mean ((pred_i − true_i) / max(true_i, 1e-3 s))², the square of the relative error
      that the report measures, so that λ_2 counts as much as λ_20; an eigenvalue that is zero (a
      closed union) is held to 1e-3 s.
    - `log_mse`: mean (ln(pred_i / true_i))², both held to the same floor: a relative error that is
      symmetric in scale (rel_mse charges a prediction 1.25× too high 0.0625 and one 1.25× too low
      0.04, which leans an unsure prediction low).
    """
    def one(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        pred = model(x, y)
        if loss == "mse":
            return F.mse_loss(pred, u)
        floor = 1e-3 * torch.maximum(x[:, -1:], y[:, -1:])  # 1e-3 s: where a zero eigenvalue is held
        if loss == "rel_mse":
            return (((pred - u) / torch.maximum(u, floor)) ** 2).mean()
        if loss == "log_mse":
            return (torch.log(torch.maximum(pred, floor) / torch.maximum(u, floor)) ** 2).mean()
        raise ValueError(f"unknown loss {loss!r}; use 'mse', 'rel_mse' or 'log_mse'")

    if not both_orders:
        return one(a, b)
    return 0.5 * (one(a, b) + one(b, a))


def cycle_ends(t0: int, t_mult: int, upto: int = 100_000) -> list[int]:
    ends, length, total = [], t0, 0
    while total + length <= upto:
        total += length
        ends.append(total)
        length *= t_mult
    return ends


def next_stop(epoch: int, per_epoch_s: float, cfg: TrainConfig) -> int:
    """The next restart-cycle end if the mean epoch time so far says it fits the budget, else stop here
    (at epoch 1: the first cycle end, whatever it costs)."""
    ahead = [e for e in cycle_ends(cfg.t0, cfg.t_mult) if e > epoch]
    if epoch == 1:
        return ahead[0]
    return ahead[0] if ahead[0] * per_epoch_s <= cfg.minutes * 60 else epoch


def split_train_val(d: dict[str, np.ndarray], frac: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    bodies = d["meta"][:, 0] * 10_000 + d["meta"][:, 1]
    uniq = np.unique(bodies)
    val_bodies = rng.choice(uniq, size=max(1, int(round(frac * len(uniq)))), replace=False)
    val = np.isin(bodies, val_bodies)
    return np.flatnonzero(~val), np.flatnonzero(val)


@torch.no_grad()
def evaluate_loss(model: torch.nn.Module, a: torch.Tensor, b: torch.Tensor, u: torch.Tensor) -> tuple[float, float]:
    """(raw MSE over both orders, mean relative error over eigenvalues above 1e-6) in eval mode."""
    model.eval()
    mse, rel = 0.0, 0.0
    for i in range(0, len(a), 512):
        ai, bi, ui = a[i:i + 512], b[i:i + 512], u[i:i + 512]
        mse += union_loss(model, ai, bi, ui).item() * len(ai)
        ok = ui > 1e-6
        err = torch.where(ok, (model(ai, bi) - ui).abs() / torch.where(ok, ui, 1.0), 0.0)
        rel += (err.sum(1) / ok.sum(1)).sum().item()
    n = max(len(a), 1)
    return mse / n, rel / n


def train(cfg: TrainConfig) -> dict:
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    d, train_hash = training_rows(cfg.data, cfg.split)
    summary = {**json.loads((Path(cfg.data) / "summary.json").read_text()), "train_hash": train_hash}
    if cfg.identities:  # before the validation draw: each prefix validates on its own identities' bodies
        ident = d["meta"][:, 0]  # `data`'s own identities; another dataset's (offset by 10⁶) are kept
        d = {k: v[(ident < cfg.identities) | (ident >= OTHER_DATASET)] for k, v in d.items()}
    tr, va = split_train_val(d, cfg.val_frac, rng)
    if cfg.closed_only:  # after the split, which draws from rng: the validation bodies stay the same
        tr, va = whole_body_rows(d["meta"], tr, va)
    if cfg.type_fraction < 1.0:  # its own generator: the other runs' streams stay as they were
        tr = of_types(d["meta"], tr, cfg.type_fraction, np.random.default_rng([cfg.seed, 1]))
    a, b, u = (torch.tensor(d[k], dtype=torch.float32) for k in ("lam_a", "lam_b", "lam_u"))
    if cfg.absorb:
        a, b, u, tr = absorption(a, b, u, tr)
    if cfg.points:
        a, b, u, tr = with_points(cfg.data, a, b, u, tr)
    if cfg.closed:
        a, b, u, tr = with_closed(cfg.data, summary["train_hash"], a, b, u, tr, cfg.closed_every)

    mcfg = ModelConfig(variant=cfg.variant, k=a.shape[1], input_gain=cfg.input_gain,
                       dropout=cfg.dropout, mlp_width=cfg.mlp_width, mlp_depth=cfg.mlp_depth)
    model = build_model(mcfg)
    n_params = count_parameters(model)
    print(f"{cfg.variant}: {n_params:,} parameters; {len(tr)} training pairs, {len(va)} validation pairs")
    opt, sched = optimizer_and_schedule(model, cfg, batches=-(-len(tr) // cfg.batch_size))
    per_batch = cfg.schedule == "onecycle"

    history: list[dict] = []
    epochs = cfg.epochs
    epoch = 0
    if cfg.resume:
        history = resume_from(Path(cfg.resume), cfg, mcfg, summary, model, opt, sched, rng, tr)
        epoch = history[-1]["epoch"]
        print(f"resumed {cfg.resume} at epoch {epoch}")
    t_start = time.time() - (history[-1]["elapsed_s"] if history else 0.0)
    while epoch < epochs:
        model.train()
        perm = torch.from_numpy(rng.permutation(tr))
        tot, n = 0.0, 0
        for i in range(0, len(perm), cfg.batch_size):
            idx = perm[i:i + cfg.batch_size]
            loss = union_loss(model, a[idx], b[idx], u[idx], cfg.both_orders, cfg.loss)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.clip)
            opt.step()
            if per_batch:
                sched.step()
            tot += loss.item() * len(idx)
            n += len(idx)
        if not per_batch:
            sched.step()
        epoch += 1
        val, val_rel = evaluate_loss(model, a[va], b[va], u[va])
        elapsed = time.time() - t_start
        history.append({"epoch": epoch, "train_mse": tot / n, "val_mse": val, "val_rel": val_rel, "lr": opt.param_groups[0]["lr"],
                        "elapsed_s": elapsed})
        print(f"epoch {epoch:4d}/{epochs}  train {tot / n:10.4f}  val {val:10.4f}  val rel {val_rel:7.2%}  "
              f"{elapsed:7.0f} s", flush=True)
        if cfg.minutes is not None and not per_batch and (epoch == 1 or epoch in cycle_ends(cfg.t0, cfg.t_mult)):
            epochs = next_stop(epoch, elapsed / epoch, cfg)
            if epochs > epoch:
                print(f"  {elapsed / epoch:.1f} s per epoch: going on to epoch {epochs} (a restart-cycle end)")
        if epoch % 10 == 0 or epoch == epochs:
            save(out, model, opt, mcfg, cfg, history, summary, n_params)
    result = save(out, model, opt, mcfg, cfg, history, summary, n_params)
    print(json.dumps({k: result[k] for k in ("epochs", "wall_s", "final_train_mse", "final_val_mse")}))
    return result


def with_points(data: str, a: torch.Tensor, b: torch.Tensor, u: torch.Tensor, tr: np.ndarray
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, np.ndarray]:
    """The rows plus, for each training pair (not the validation ones) whose two clouds have a spectrum,
    the same pair given as point clouds (`python -m specunion_train.points --train`: the parts sampled
    as clouds, the robust point-cloud Laplacian), the truth still the mesh union's spectrum. So the model
    learns that a cloud's spectrum is a perturbed mesh spectrum (the test rows' clouds are 13 % off,
    and they decide whether a union is closed). Appended after every other row; the original rows come
    first in `a` (their indices i < n_pairs), as `absorption` leaves them."""
    from .points import load_points

    pts = load_points(data, "train")
    if pts is None:
        raise SystemExit(f"--points: {data}/points_train.npz is missing (python -m specunion_train.points "
                         f"--data {data} --train)")
    n_pairs = len(pts["ok"])
    pairs = tr[tr < n_pairs]
    pairs = pairs[pts["ok"][pairs]]
    cloud = lambda key: torch.tensor(pts[key][pairs], dtype=torch.float32)  # noqa: E731
    return appended(a, b, u, tr, cloud("lam_a"), cloud("lam_b"), u[torch.as_tensor(pairs)])


def whole_body_rows(meta: np.ndarray, *index: np.ndarray) -> tuple[np.ndarray, ...]:
    """Of each array of row indices, the rows whose union is the whole body (scenario 1: `meta`
    column 3, as dataset.npz has it)."""
    whole = meta[:, 3] == 1
    return tuple(i[whole[i]] for i in index)


def of_types(meta: np.ndarray, rows: np.ndarray, fraction: float, rng: np.random.Generator) -> np.ndarray:
    """The rows whose pair type (`meta` column 2) is among a random `fraction` of the types the rows
    hold (at least one): a training set with fewer distinct regions, for the curve of TEST B's error
    against the number of region types seen."""
    types = np.unique(meta[rows, 2])
    kept = rng.choice(types, size=max(1, int(round(fraction * len(types)))), replace=False)
    return rows[np.isin(meta[rows, 2], kept)]


def with_closed(data: str, train_hash: str, a: torch.Tensor, b: torch.Tensor, u: torch.Tensor, tr: np.ndarray,
                every: int = 1) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, np.ndarray]:
    """The rows plus every `every`-th pair of `closed_train.npz` (`python -m specunion_train.closed_pairs`:
    fresh pair types whose union is the whole body, on training bodies), as training rows."""
    from .closed_pairs import FILE, load_closed

    rows = load_closed(data)
    if rows is None:
        raise SystemExit(f"--closed: {data}/{FILE} is missing (python -m specunion_train.closed_pairs --data {data})")
    if str(rows["train_hash"]) != train_hash:
        raise SystemExit(f"--closed: {data}/{FILE} was made for another dataset; make it again")
    t = lambda key: torch.tensor(rows[key][::every], dtype=torch.float32)  # noqa: E731
    return appended(a, b, u, tr, t("lam_a"), t("lam_b"), t("lam_u"))


def absorption(a: torch.Tensor, b: torch.Tensor, u: torch.Tensor, tr: np.ndarray
               ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, np.ndarray]:
    """The training pairs plus, for each, two rows the absorption law gives exactly: (A ∪ B) ∪ A = A ∪ B
    and (A ∪ B) ∪ B = A ∪ B. So the model sees unions as inputs, closed bodies among them (λ_1 = 0), as
    a chain U(U(a, b), c) feeds it. Appended after the original rows (their indices, and so the
    validation rows, unchanged); returns the tensors and the training indices."""
    extra = torch.as_tensor(tr)
    return appended(a, b, u, tr, torch.cat([u[extra], u[extra]]), torch.cat([a[extra], b[extra]]),
                    torch.cat([u[extra], u[extra]]))


def appended(a: torch.Tensor, b: torch.Tensor, u: torch.Tensor, tr: np.ndarray, new_a: torch.Tensor,
             new_b: torch.Tensor, new_u: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, np.ndarray]:
    """The rows with (new_a, new_b) → new_u after them, as training rows: tr plus their indices."""
    n = len(a)
    return (torch.cat([a, new_a]), torch.cat([b, new_b]), torch.cat([u, new_u]),
            np.concatenate([tr, n + np.arange(len(new_a))]))


def optimizer_and_schedule(model: torch.nn.Module, cfg: TrainConfig, batches: int
                           ) -> tuple[torch.optim.Optimizer, torch.optim.lr_scheduler.LRScheduler]:
    """The paper's Adam with cosine warm restarts (stepped per epoch), or AdamW with one cycle over
    `cfg.epochs` × `batches` steps (stepped per batch)."""
    if cfg.optimizer not in ("adam", "adamw"):
        raise SystemExit(f"unknown optimizer {cfg.optimizer!r}; use 'adam' or 'adamw'")
    kind = torch.optim.Adam if cfg.optimizer == "adam" else torch.optim.AdamW
    opt = kind(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    if cfg.schedule == "cosine_restarts":
        return opt, torch.optim.lr_scheduler.CosineAnnealingWarmRestarts(opt, T_0=cfg.t0, T_mult=cfg.t_mult)
    if cfg.schedule == "onecycle":
        return opt, torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=cfg.epochs * batches)
    raise SystemExit(f"unknown schedule {cfg.schedule!r}; use 'cosine_restarts' or 'onecycle'")


def resume_from(run: Path, cfg: TrainConfig, mcfg: ModelConfig, summary: dict, model: torch.nn.Module,
                opt: torch.optim.Optimizer, sched: torch.optim.lr_scheduler.LRScheduler,
                rng: np.random.Generator, tr: np.ndarray) -> list[dict]:
    """Load `run`'s model (and optimizer state, when saved) and bring the schedule and the sampling
    stream to its last epoch; returns its history. Refuses a run of another model or dataset."""
    ck = torch.load(run / "model.pt", map_location="cpu", weights_only=False)
    if ck["model_config"] != asdict(mcfg):
        raise SystemExit(f"{run}: model config {ck['model_config']} differs from this one {asdict(mcfg)}")
    if ck["train_hash"] != summary["train_hash"]:
        raise SystemExit(f"{run}: trained on other data (train_hash {ck['train_hash']})")
    theirs = {k: v for k, v in ck["train_config"].items() if k not in ("out", "epochs", "minutes", "resume", "threads")}
    ours = {k: v for k, v in asdict(cfg).items() if k in theirs}
    if theirs != ours:
        raise SystemExit(f"{run}: trained with {theirs}, not {ours}")
    if cfg.schedule == "onecycle" and ck["train_config"]["epochs"] != cfg.epochs:
        raise SystemExit(f"{run}: its one cycle spans {ck['train_config']['epochs']} epochs; resume it with "
                         f"--epochs {ck['train_config']['epochs']}")
    model.load_state_dict(ck["state_dict"])
    if "optimizer" in ck:
        opt.load_state_dict(ck["optimizer"])
    history = json.loads((run / "history.json").read_text())
    steps = -(-len(tr) // cfg.batch_size) if cfg.schedule == "onecycle" else 1
    for _ in range(history[-1]["epoch"]):
        rng.permutation(tr)
        opt.step()  # no gradients yet: a no-op that keeps the scheduler's order check quiet
        for _ in range(steps):
            sched.step()
    return history


def save(out: Path, model: torch.nn.Module, opt: torch.optim.Optimizer, mcfg: ModelConfig, cfg: TrainConfig,
         history: list[dict], summary: dict, n_params: int) -> dict:
    info = {
        "model_config": asdict(mcfg),
        "train_config": asdict(cfg),
        "train_hash": summary["train_hash"],
        "recipe": summary["config"]["recipe"],
        "parameters": n_params,
        "epochs": history[-1]["epoch"],
        "wall_s": history[-1]["elapsed_s"],
        "final_train_mse": history[-1]["train_mse"],
        "final_val_mse": history[-1]["val_mse"],
        "torch": torch.__version__,
    }
    torch.save({"state_dict": model.state_dict(), "optimizer": opt.state_dict(), **info}, out / "model.pt")
    (out / "history.json").write_text(json.dumps(history))
    (out / "info.json").write_text(json.dumps(info, indent=2))
    return info


def load_model(path: str | Path) -> tuple[torch.nn.Module, dict]:
    ck = torch.load(Path(path), map_location="cpu", weights_only=False)
    model = build_model(ModelConfig(**ck["model_config"]))
    model.load_state_dict(ck["state_dict"])
    model.eval()
    return model, ck


def config_from(argv: list[str] | None = None) -> TrainConfig:
    """The run's configuration: TrainConfig's defaults, then `--config FILE` (a JSON object of
    TrainConfig fields, e.g. `configs/general.json`, the shipped general model's), then every flag
    given on the command line. A key that is not a field is refused."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=None, metavar="FILE",
                    help="a JSON file of these settings (configs/*.json: the shipped models'); flags given win")
    fields = asdict(TrainConfig())
    for f, v in fields.items():
        typ = float if f == "minutes" else type(v)
        if typ is bool:
            ap.add_argument(f"--{f.replace('_', '-')}", type=lambda x: x.lower() in ("1", "true", "yes"),
                            default=argparse.SUPPRESS)
        else:
            ap.add_argument(f"--{f.replace('_', '-')}", type=typ, default=argparse.SUPPRESS)
    args = vars(ap.parse_args(argv))
    path = args.pop("config")
    settings = dict(fields)
    if path:
        given = json.loads(Path(path).read_text())
        unknown = sorted(set(given) - set(fields))
        if unknown:
            raise SystemExit(f"{path}: not training settings: {', '.join(unknown)}")
        settings.update(given)
    settings.update(args)
    return TrainConfig(**settings)


def main() -> None:
    train(config_from())


if __name__ == "__main__":
    main()
