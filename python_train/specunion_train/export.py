"""Export a trained union model to ONNX with its contract, and test vectors for the Rust side.

`python -m specunion_train.export --run runs/joint_general_do10_e100 --data data/world` (the shipped general
model's run, `configs/general.json`; `--name whole_body` for the completion model's, `configs/completion.json`) writes
`crates/union/models/union.onnx` (opset 17; inputs `lambda_a`, `lambda_b`: float32 (batch, k); output
`lambda_union`: float32 (batch, k); the batch dimension is dynamic) and
`crates/union/models/union_test_vectors.json` (about 50 input pairs and PyTorch's outputs), and checks
onnxruntime against PyTorch on them. metadata_props: k, bc, mass, normalization, variant, version,
train_hash, parameters, epochs, units, model_config (the ModelConfig as JSON), weights, and
`placeholder` when `--placeholder TEXT` marks an untrained model.

Initializer names (what `crates/union/src/native.rs` reads): every tensor of the model's state_dict,
and the positional-encoding table as `embed.pe` (k, d_model), is an initializer named by its
state_dict key when it holds the tensor as is, or `<key>.T` when it holds the transpose (a Linear
weight as MatMul takes it, (in, out)). The exporter leaves some anonymous (`onnx::MatMul_1234`: a
constant-folded W.T) and folds the table into Constant nodes; `name_tensors` finds each by exact
value and renames it, every reference with it. The exporter also merges tensors that are equal by
value (an untrained model's LayerNorm weights, all ones) into one initializer, the others being
Identity nodes named by their keys; these become initializers of their own (copies), and a key still
without one gets a copy read by no node. Exact duplicates are rare in a trained model. The graph is then compacted (no node names, doc strings
or value_info; intermediate tensors renamed v0, v1, ...), which halves the file.
"""

from __future__ import annotations

import argparse
import io
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import onnx
import torch
from onnx import numpy_helper

from .data import load_split
from .spectra import REPO_ROOT
from .train import load_model

MODEL_VERSION = "0.1.0"
NORMALIZATION = {
    "transformer": "shared-scale: inputs divided by s = max(lambda_a[k-1], lambda_b[k-1]) / input_gain, "
               "output multiplied by s",
    "faithful": "none (raw eigenvalues)",
    "mlp": "shared-scale: features ln(max(lambda / s, 1e-4)) with s = max(lambda_a[k-1], lambda_b[k-1]), "
           "output multiplied by s / input_gain",
}
BUFFERS = ("embed.pe",)  # tensors outside the state_dict, which the exporter folds into Constant nodes
WEIGHTS = "initializers named by state_dict key, <key>.T when transposed; embed.pe the positional table"


def native_tensors(model: torch.nn.Module) -> dict[str, np.ndarray]:
    """Every tensor a forward pass needs, by state_dict key, plus the positional table `embed.pe`."""
    tensors = {k: v.detach().cpu().numpy() for k, v in model.state_dict().items()}
    tensors.update({k: v.detach().cpu().numpy() for k, v in model.named_buffers() if k in BUFFERS})
    return tensors


def named_tensor(m: onnx.ModelProto, key: str) -> np.ndarray | None:
    """The tensor `key` as the naming scheme stores it (`key`, or `key.T` transposed back)."""
    for t in m.graph.initializer:
        if t.name == key:
            return numpy_helper.to_array(t)
        if t.name == key + ".T":
            return numpy_helper.to_array(t).T
    return None


def name_tensors(m: onnx.ModelProto, tensors: dict[str, np.ndarray]) -> int:
    """Gives every tensor in `tensors` an initializer named `key` or `key.T` (module docs); returns
    how many had to be added as copies. Raises if a named initializer holds other values."""
    g = m.graph
    by_value: dict[tuple, list[str]] = {}
    for key, arr in tensors.items():
        by_value.setdefault((arr.dtype.str, arr.shape, arr.tobytes()), []).append(key)
        if arr.ndim == 2:
            t = np.ascontiguousarray(arr.T)
            by_value.setdefault((t.dtype.str, t.shape, t.tobytes()), []).append(key + ".T")

    def base(name: str) -> str:
        return name[:-2] if name.endswith(".T") and name[:-2] in tensors else name

    # A tensor merged into another's initializer is an Identity node named by its key: make it an
    # initializer of its own, so that every key is one.
    inits = {t.name: t for t in g.initializer}
    merged = [n for n in g.node if n.op_type == "Identity" and n.input[0] in inits and base(n.output[0]) in tensors]
    for n in merged:
        g.initializer.append(numpy_helper.from_array(numpy_helper.to_array(inits[n.input[0]]), n.output[0]))
        g.node.remove(n)
    names = {t.name for t in g.initializer}
    done = {base(n) for n in names if base(n) in tensors}
    for t in g.initializer:
        if base(t.name) in tensors:
            want = tensors[base(t.name)]
            got = numpy_helper.to_array(t)
            if not np.array_equal(got.T if t.name.endswith(".T") else got, want):
                raise ValueError(f"initializer {t.name} does not hold the model's {base(t.name)}")
    renames: dict[str, str] = {}

    def claim(old: str, arr: np.ndarray) -> str | None:
        free = [c for c in by_value.get((arr.dtype.str, arr.shape, arr.tobytes()), []) if c not in names]
        free.sort(key=lambda c: base(c) in done)  # a key with no initializer yet first
        if not free:
            return None
        names.add(free[0])
        done.add(base(free[0]))
        renames[old] = free[0]
        return free[0]

    for t in g.initializer:
        if base(t.name) not in tensors:
            new = claim(t.name, numpy_helper.to_array(t))
            if new is not None:
                t.name = new
    keep = []
    for n in g.node:
        if n.op_type == "Constant" and len(n.attribute) == 1 and n.attribute[0].name == "value":
            arr = numpy_helper.to_array(n.attribute[0].t)
            hits = by_value.get((arr.dtype.str, arr.shape, arr.tobytes()), []) if arr.size > 1 else []
            hits = [h for h in hits if h in BUFFERS]
            if hits:
                if hits[0] not in names:
                    g.initializer.append(numpy_helper.from_array(arr, hits[0]))
                    names.add(hits[0])
                    done.add(hits[0])
                renames[n.output[0]] = hits[0]
                continue
        keep.append(n)
    del g.node[:]
    g.node.extend(keep)
    for n in g.node:
        n.input[:] = [renames.get(x, x) for x in n.input]
    copies = [k for k in tensors if k not in done]
    for k in copies:
        g.initializer.append(numpy_helper.from_array(np.ascontiguousarray(tensors[k]), k))
    return len(copies)


def compact(m: onnx.ModelProto) -> None:
    """Drops node names, doc strings and value_info and renames intermediate tensors v0, v1, ...
    (the graph's inputs, outputs and initializers keep their names): about half the file."""
    g = m.graph
    keep = {i.name for i in g.input} | {o.name for o in g.output} | {t.name for t in g.initializer}
    short: dict[str, str] = {}

    def rename(name: str) -> str:
        return name if name == "" or name in keep else short.setdefault(name, f"v{len(short)}")

    for n in g.node:
        n.name, n.doc_string = "", ""
        n.input[:] = [rename(x) for x in n.input]
        n.output[:] = [rename(x) for x in n.output]
    m.doc_string = ""
    del g.value_info[:]


def split_sources(info: dict) -> list[str]:
    """The split names of the run's `--split` sources (`train.training_rows`: `A+DIR:B[whole]`)."""
    return [name.split(":", 1)[-1] for name in info.get("train_config", {}).get("split", "train").split("+")]


def completion_source(name: str) -> bool:
    """world.py's completion rows (`complete_train`, `complete_train_points`): the complete body as target."""
    return name.startswith("complete_train")


def completes(info: dict) -> bool:
    """Whether the model predicts the whole body: trained on whole-body unions only (train.py
    --closed-only), or on sources that each hold the whole body as target (completion rows, or a
    source's `[whole]` rows)."""
    tc = info.get("train_config", {})
    return bool(tc.get("closed_only")) or all(completion_source(n) or n.endswith("[whole]") for n in split_sources(info))


def predicts(info: dict) -> str:
    """What the model's output is, in words (metadata `predicts`)."""
    if completes(info) and any(completion_source(n) for n in split_sources(info)):
        return "the complete body's spectrum from parts covering at least 60 % of it (completion)"
    if completes(info):
        return "the spectrum of the whole body, from parts that cover it"
    return "the spectrum of the union of the two parts"


class WithSpread(torch.nn.Module):
    """The union model and its spread head (`uncertainty.SpreadHead`) as one graph: (λA, λB) →
    (λ̂, ln σ), the head reading the union's output."""

    def __init__(self, union: torch.nn.Module, spread: torch.nn.Module) -> None:
        super().__init__()
        self.union, self.spread = union, spread

    def forward(self, a: torch.Tensor, b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        u = self.union(a, b)
        return u, self.spread(a, b, u)


def load_spread(path: Path, k: int) -> tuple[torch.nn.Module, dict]:
    """The spread head saved by `uncertainty.save_heads` (`spread.pt`), in eval mode, and its record."""
    from .uncertainty import SpreadConfig, SpreadHead

    ck = torch.load(path, map_location="cpu", weights_only=False)
    if ck["k"] != k:
        raise SystemExit(f"{path}: a head for k = {ck['k']}, the model has k = {k}")
    head = SpreadHead(k, SpreadConfig(**ck["spread_config"]))
    head.load_state_dict(ck["state_dict"])
    head.eval()
    return head, ck


def spread_metadata(ck: dict) -> dict[str, str]:
    """The metadata that tells the binary what `log_sd` is and how to turn it into an interval."""
    cfg = ck["spread_config"]
    return {
        "outputs": "lambda_union; log_sd: ln sigma_i of ln(lambda_i / lambda_union_i), (batch, k)",
        "spread_config": json.dumps({"width": cfg["width"], "depth": cfg["depth"],
                                     "features": "ln(max(x / s, 1e-4)) of lambda_a, lambda_b, lambda_union"}),
        "spread_weights": "spread.g.{3i}.weight/.bias, spread.rho.weight/.bias (named as the union's)",
        "spread_q": json.dumps(ck["q"]),
        "spread_coverage": repr(float(ck["coverage"])),
        "novelty_reference": repr(float(ck["novelty_reference"])),
        "spread_command": ck["command"],
    }


def export_onnx(model: torch.nn.Module, info: dict, path: Path, placeholder: str | None = None,
                spread: tuple[torch.nn.Module, dict] | None = None) -> None:
    """Writes `path`: the graph with named initializers (module docs), compacted, with its contract
    in metadata_props; `placeholder` (a reason) marks an untrained model; `spread` (a head and its
    record, `load_spread`) adds the output `log_sd` and its metadata."""
    k = info["model_config"]["k"]
    a = torch.linspace(1.0, 20.0, k)[None].repeat(2, 1)
    b = torch.linspace(2.0, 30.0, k)[None].repeat(2, 1)
    path.parent.mkdir(parents=True, exist_ok=True)
    fast = torch.backends.mha.get_fastpath_enabled()
    torch.backends.mha.set_fastpath_enabled(False)  # the fused encoder layer has no ONNX op
    buf = io.BytesIO()
    graph, outputs, tensors = model, ["lambda_union"], native_tensors(model)
    if spread is not None:
        graph, outputs = WithSpread(model, spread[0]).eval(), ["lambda_union", "log_sd"]  # export restores its mode
        tensors.update({f"spread.{k}": v.detach().cpu().numpy() for k, v in spread[0].state_dict().items()})
    try:
        with torch.no_grad():
            torch.onnx.export(
                graph, (a, b), buf, opset_version=17, dynamo=False,
                input_names=["lambda_a", "lambda_b"], output_names=outputs,
                dynamic_axes={"lambda_a": {0: "batch"}, "lambda_b": {0: "batch"}, **{o: {0: "batch"} for o in outputs}},
            )
    finally:
        torch.backends.mha.set_fastpath_enabled(fast)
    m = onnx.load_from_string(buf.getvalue())
    name_tensors(m, tensors)
    compact(m)
    recipe = info["recipe"]
    meta = {
        "k": str(k), "bc": recipe["bc"], "mass": recipe["mass"],
        "normalization": NORMALIZATION[info["model_config"]["variant"]],
        "variant": info["model_config"]["variant"], "version": MODEL_VERSION,
        "train_hash": info["train_hash"], "parameters": str(info["parameters"]), "epochs": str(info["epochs"]),
        "input_gain": repr(float(info["model_config"].get("input_gain", 1.0))),
        "units": "eigenvalues in (mesh units)^-2, ascending; inputs must be ascending",
        "model_config": json.dumps(asdict(model.cfg)), "weights": WEIGHTS,
        # Which unions it was trained for: every kind, or only whole-body ones (train.py --closed-only,
        # the specialist behind the binary's gate).
        # A completion model (world.py's `complete_train` rows) predicts the whole body too, from parts
        # that cover most of it, so the binary takes it where it takes a whole-body model.
        "unions": "whole-body" if completes(info) else "any",
        "predicts": predicts(info),
    }
    if placeholder:
        meta["placeholder"] = placeholder
    if spread is not None:
        meta.update(spread_metadata(spread[1]))
    del m.metadata_props[:]
    for key, value in meta.items():
        p = m.metadata_props.add()
        p.key, p.value = key, value
    onnx.checker.check_model(m)
    onnx.save(m, str(path))


class OnnxUnion:
    """An exported union model (`.onnx`, e.g. the embedded one) run by onnxruntime, called as the torch
    models are: (λA, λB) float32 tensors in, the union's tensor out."""

    def __init__(self, path: Path) -> None:
        import onnxruntime as ort

        self.session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        meta = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
        self.info = {"onnx": str(path), "parameters": int(meta["parameters"]), "epochs": int(meta["epochs"]),
                     "train_hash": meta["train_hash"], "variant": meta["variant"]}

    def __call__(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        out = self.session.run(["lambda_union"], {"lambda_a": a.numpy(), "lambda_b": b.numpy()})[0]
        return torch.from_numpy(out)


def onnx_outputs(path: Path, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The file's outputs for float32 copies of `a` and `b`, by onnxruntime."""
    return OnnxUnion(path)(torch.from_numpy(a.astype(np.float32)), torch.from_numpy(b.astype(np.float32))).numpy()


def onnx_log_sd(path: Path, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The file's `log_sd` output for float32 copies of `a` and `b`, by onnxruntime."""
    return OnnxUnion(path).session.run(["log_sd"], {"lambda_a": a.astype(np.float32), "lambda_b": b.astype(np.float32)})[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", default="runs/default")
    ap.add_argument("--data", default="data/full")
    ap.add_argument("--out", default=str(REPO_ROOT / "crates" / "union" / "models"))
    ap.add_argument("--name", default="union",
                    help="write NAME.onnx and NAME_test_vectors.json (whole_body for the gate's specialist)")
    ap.add_argument("--n-vectors", type=int, default=50)
    ap.add_argument("--closed-rows", action="store_true",
                    help="test vectors from rows whose true union is closed only (where a whole-body model runs)")
    ap.add_argument("--splits", default=None,
                    help="comma-separated splits of --data to draw the test vectors from (default: four TEST A/B "
                         "splits of data.py's dataset; world.py's data: e.g. test_c/complete,val/complete)")
    ap.add_argument("--placeholder", metavar="TEXT", default=None,
                    help="mark the model as an untrained placeholder (metadata `placeholder` = TEXT)")
    ap.add_argument("--spread", metavar="DIR", default=None,
                    help="the run's spread head (uncertainty.py's spread_general/ or spread_completion/): the "
                         "file gets the output log_sd and its calibration")
    args = ap.parse_args()
    from .evaluate import closed  # evaluate imports this module

    torch.set_num_threads(1)
    model, info = load_model(Path(args.run) / "model.pt")
    out = Path(args.out)
    onnx_path = out / f"{args.name}.onnx"
    spread = load_spread(Path(args.spread) / "spread.pt", info["model_config"]["k"]) if args.spread else None
    if spread is not None and spread[1]["central_train_hash"] != info["train_hash"]:
        raise SystemExit(f"{args.spread}: a head for the model trained on {spread[1]['central_train_hash'][:12]}, "
                         f"not this run's {info['train_hash'][:12]}")
    export_onnx(model, info, onnx_path, args.placeholder, spread)

    rng = np.random.default_rng(0)
    rows = []
    splits = ("test_a/unknown", "test_b/unknown", "test_a/known_remeshed", "test_b/known")
    # TEST B has no whole-body unions: with --closed-rows the draws come from TEST A's two splits.
    splits = tuple(s for s in splits if s.startswith("test_a")) if args.closed_rows else splits
    if args.splits:
        splits = tuple(args.splits.split(","))
    for split in splits:
        d = load_split(args.data, split)
        pool = np.flatnonzero(closed(d["lam_u"])) if args.closed_rows else np.arange(len(d["lam_a"]))
        idx = rng.choice(pool, size=min(len(pool), args.n_vectors // len(splits) + 1), replace=False)
        rows += [(split, d["lam_a"][i], d["lam_b"][i], d["lam_u"][i]) for i in idx]
    rows = rows[: args.n_vectors]
    a = np.stack([r[1] for r in rows]).astype(np.float32)
    b = np.stack([r[2] for r in rows]).astype(np.float32)
    with torch.no_grad():
        pt = model(torch.from_numpy(a), torch.from_numpy(b)).numpy()
    ox = onnx_outputs(onnx_path, a, b)
    # Relative to each eigenvalue, held to 1e-3 of its row's largest: a nearly closed union's λ_1 (~1e-5
    # of λ_k) differs between the two runtimes by float32 rounding of the terms that cancel to it.
    err = float(np.max(np.abs(ox - pt) / np.maximum(np.abs(pt), 1e-3 * np.abs(pt[:, -1:]))))
    vectors = {
        "model": onnx_path.name, "train_hash": info["train_hash"], "max_rel_diff_onnxruntime": err,
        "tolerance": 1e-4,
        "pairs": [{"split": r[0], "lambda_a": a[i].tolist(), "lambda_b": b[i].tolist(),
                   "lambda_union_pytorch": pt[i].tolist(), "lambda_union_true": r[3].tolist()}
                  for i, r in enumerate(rows)],
    }
    if spread is not None:
        with torch.no_grad():
            sd = spread[0](torch.from_numpy(a), torch.from_numpy(b), torch.from_numpy(pt)).numpy()
        sd_err = float(np.max(np.abs(onnx_log_sd(onnx_path, a, b) - sd)))
        vectors["max_abs_diff_log_sd_onnxruntime"] = sd_err
        for i, p in enumerate(vectors["pairs"]):
            p["log_sd_pytorch"] = sd[i].tolist()
        if sd_err > 1e-4:
            raise SystemExit(f"ONNX parity of log_sd failed: {sd_err:.2e} > 1e-4")
    (out / f"{args.name}_test_vectors.json").write_text(json.dumps(vectors, indent=1))
    print(f"wrote {onnx_path} ({onnx_path.stat().st_size} bytes) and {len(rows)} test vectors; "
          f"onnxruntime vs PyTorch max relative difference {err:.2e}")
    if err > 1e-5:
        raise SystemExit(f"ONNX parity failed: {err:.2e} > 1e-5")


if __name__ == "__main__":
    main()
