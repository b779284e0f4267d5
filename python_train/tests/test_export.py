import numpy as np
import onnx
import torch

from specunion_train.export import export_onnx, onnx_outputs
from specunion_train.model import ModelConfig, UnionTransformer, count_parameters


def test_onnx_parity_and_metadata(tmp_path):
    torch.manual_seed(0)
    for variant in ("default", "faithful"):
        cfg = ModelConfig(variant=variant)
        m = UnionTransformer(cfg).eval()
        info = {"model_config": {"k": 20, "variant": variant}, "recipe": {"bc": "dirichlet", "mass": "lumped"},
                "train_hash": "0" * 64, "parameters": count_parameters(m), "epochs": 0}
        path = tmp_path / f"{variant}.onnx"
        export_onnx(m, info, path)
        rng = np.random.default_rng(0)
        for n in (1, 7):  # the batch dimension is dynamic
            a = np.cumsum(rng.uniform(0, 10, size=(n, 20)), axis=1).astype(np.float32)
            b = np.cumsum(rng.uniform(0, 30, size=(n, 20)), axis=1).astype(np.float32)
            with torch.no_grad():
                pt = m(torch.from_numpy(a), torch.from_numpy(b)).numpy()
            ox = onnx_outputs(path, a, b)
            assert np.max(np.abs(ox - pt) / np.maximum(np.abs(pt), 1e-3)) < 1e-5
        meta = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
        assert meta["k"] == "20" and meta["bc"] == "dirichlet" and meta["mass"] == "lumped"
        assert {"normalization", "version", "train_hash"} <= meta.keys()
