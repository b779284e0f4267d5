import json
from dataclasses import asdict

import numpy as np
import onnx
import torch

from specunion_train.export import export_onnx, named_tensor, native_tensors, onnx_outputs
from specunion_train.model import ModelConfig, UnionTransformer, build_model, count_parameters


def test_onnx_parity_and_metadata(tmp_path):
    torch.manual_seed(0)
    for variant in ("transformer", "faithful", "mlp"):
        cfg = ModelConfig(variant=variant)
        m = build_model(cfg).eval()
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


def test_every_native_tensor_is_named(tmp_path):
    """crates/union/src/native.rs reads each state_dict tensor (and `embed.pe`) by name, as `key` or
    `key.T`; an untrained model is the hard case (the exporter merges its equal LayerNorm weights)."""
    torch.manual_seed(0)
    m = UnionTransformer(ModelConfig()).eval()
    info = {"model_config": {"k": 20, "variant": "transformer"}, "recipe": {"bc": "dirichlet", "mass": "lumped"},
            "train_hash": "0" * 64, "parameters": count_parameters(m), "epochs": 0}
    path = tmp_path / "named.onnx"
    export_onnx(m, info, path, placeholder="untrained, for a test")
    g = onnx.load(str(path))
    tensors = native_tensors(m)
    assert set(tensors) == set(m.state_dict()) | {"embed.pe"}
    for key, want in tensors.items():
        got = named_tensor(g, key)
        assert got is not None, f"{key} is not in the file by name"
        np.testing.assert_array_equal(got, want, err_msg=key)
    names = [t.name for t in g.graph.initializer]
    assert not [n for n in names if n.startswith("onnx::")] and len(names) == len(set(names))
    assert not any(n.name or n.doc_string for n in g.graph.node) and not g.graph.value_info
    meta = {p.key: p.value for p in g.metadata_props}
    assert json.loads(meta["model_config"]) == asdict(m.cfg)
    assert meta["placeholder"] == "untrained, for a test"


def test_a_model_of_whole_body_sources_is_exported_as_one():
    from specunion_train.export import completes, predicts

    def run(split, closed_only=False):
        return {"train_config": {"split": split, "closed_only": closed_only}}

    joint = run("complete_train+complete_train_points+data/strat:train[whole]")
    assert completes(joint) and "completion" in predicts(joint)
    assert completes(run("complete_train")) and "completion" in predicts(run("complete_train"))
    covers = run("data/strat:train[whole]")
    assert completes(covers) and "completion" not in predicts(covers)
    assert completes(run("train", closed_only=True))
    for general in ("train", "train+train_points+data/strat:train", "complete_train+train"):
        assert not completes(run(general)) and "union of the two parts" in predicts(run(general))
