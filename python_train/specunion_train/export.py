"""Export a trained union model to ONNX with its contract, and test vectors for the Rust side.

`python -m specunion_train.export --run runs/default --data data/full` writes
`crates/union/models/union.onnx` (opset 17; inputs `lambda_a`, `lambda_b`: float32 (batch, k); output
`lambda_union`: float32 (batch, k); the batch dimension is dynamic) and
`crates/union/models/union_test_vectors.json` (about 50 input pairs and PyTorch's outputs), and checks
onnxruntime against PyTorch on them. metadata_props: k, bc, mass, normalization, variant, version,
train_hash, parameters, epochs.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import onnx
import torch

from .data import load_split
from .spectra import REPO_ROOT
from .train import load_model

MODEL_VERSION = "0.1.0"
NORMALIZATION = {
    "default": "shared-scale: inputs divided by s = max(lambda_a[k-1], lambda_b[k-1]) / input_gain, "
               "output multiplied by s",
    "faithful": "none (raw eigenvalues)",
}


def export_onnx(model: torch.nn.Module, info: dict, path: Path) -> None:
    k = info["model_config"]["k"]
    a = torch.linspace(1.0, 20.0, k)[None].repeat(2, 1)
    b = torch.linspace(2.0, 30.0, k)[None].repeat(2, 1)
    path.parent.mkdir(parents=True, exist_ok=True)
    fast = torch.backends.mha.get_fastpath_enabled()
    torch.backends.mha.set_fastpath_enabled(False)  # the fused encoder layer has no ONNX op
    with torch.no_grad():
        torch.onnx.export(
            model, (a, b), str(path), opset_version=17, dynamo=False,
            input_names=["lambda_a", "lambda_b"], output_names=["lambda_union"],
            dynamic_axes={"lambda_a": {0: "batch"}, "lambda_b": {0: "batch"}, "lambda_union": {0: "batch"}},
        )
    torch.backends.mha.set_fastpath_enabled(fast)
    m = onnx.load(str(path))
    recipe = info["recipe"]
    meta = {
        "k": str(k), "bc": recipe["bc"], "mass": recipe["mass"],
        "normalization": NORMALIZATION[info["model_config"]["variant"]],
        "variant": info["model_config"]["variant"], "version": MODEL_VERSION,
        "train_hash": info["train_hash"], "parameters": str(info["parameters"]), "epochs": str(info["epochs"]),
        "input_gain": repr(float(info["model_config"].get("input_gain", 1.0))),
        "units": "eigenvalues in (mesh units)^-2, ascending; inputs must be ascending",
    }
    del m.metadata_props[:]
    for key, value in meta.items():
        p = m.metadata_props.add()
        p.key, p.value = key, value
    onnx.checker.check_model(m)
    onnx.save(m, str(path))


def onnx_outputs(path: Path, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return sess.run(["lambda_union"], {"lambda_a": a.astype(np.float32), "lambda_b": b.astype(np.float32)})[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", default="runs/default")
    ap.add_argument("--data", default="data/full")
    ap.add_argument("--out", default=str(REPO_ROOT / "crates" / "union" / "models"))
    ap.add_argument("--n-vectors", type=int, default=50)
    args = ap.parse_args()
    torch.set_num_threads(1)
    model, info = load_model(Path(args.run) / "model.pt")
    out = Path(args.out)
    onnx_path = out / "union.onnx"
    export_onnx(model, info, onnx_path)

    rng = np.random.default_rng(0)
    rows = []
    for split in ("test_a/unknown", "test_b/unknown", "test_a/known_remeshed", "test_b/known"):
        d = load_split(args.data, split)
        idx = rng.choice(len(d["lam_a"]), size=min(len(d["lam_a"]), args.n_vectors // 4 + 1), replace=False)
        rows += [(split, d["lam_a"][i], d["lam_b"][i], d["lam_u"][i]) for i in idx]
    rows = rows[: args.n_vectors]
    a = np.stack([r[1] for r in rows]).astype(np.float32)
    b = np.stack([r[2] for r in rows]).astype(np.float32)
    with torch.no_grad():
        pt = model(torch.from_numpy(a), torch.from_numpy(b)).numpy()
    ox = onnx_outputs(onnx_path, a, b)
    err = float(np.max(np.abs(ox - pt) / np.maximum(np.abs(pt), 1e-6)))
    vectors = {
        "model": "union.onnx", "train_hash": info["train_hash"], "max_rel_diff_onnxruntime": err,
        "tolerance": 1e-4,
        "pairs": [{"split": r[0], "lambda_a": a[i].tolist(), "lambda_b": b[i].tolist(),
                   "lambda_union_pytorch": pt[i].tolist(), "lambda_union_true": r[3].tolist()}
                  for i, r in enumerate(rows)],
    }
    (out / "union_test_vectors.json").write_text(json.dumps(vectors, indent=1))
    print(f"wrote {onnx_path} ({onnx_path.stat().st_size} bytes) and {len(rows)} test vectors; "
          f"onnxruntime vs PyTorch max relative difference {err:.2e}")
    if err > 1e-5:
        raise SystemExit(f"ONNX parity failed: {err:.2e} > 1e-5")


if __name__ == "__main__":
    main()
