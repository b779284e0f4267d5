import json

import numpy as np
import onnx
import torch

from specunion_train.export import export_onnx, named_tensor, onnx_log_sd, onnx_outputs, spread_metadata
from specunion_train.model import ModelConfig, build_model, count_parameters
from specunion_train.uncertainty import (Rows, SpreadConfig, SpreadHead, conformal_q, fit_head, residuals,
                                         spread_of)


def spectra(n, scale, seed):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.uniform(0, scale, size=(n, 20)), axis=1).astype(np.float32)


def test_the_spread_head_is_commutative_and_scale_free():
    torch.manual_seed(0)
    head = SpreadHead(20, SpreadConfig()).eval()
    torch.nn.init.normal_(head.rho.weight, std=0.1)  # away from its zero start
    a, b = torch.from_numpy(spectra(5, 10, 0)), torch.from_numpy(spectra(5, 30, 1))
    u = torch.maximum(a, b)
    with torch.no_grad():
        ab, ba = head(a, b, u), head(b, a, u)
        scaled = head(a * 1e-6, b * 1e-6, u * 1e-6)
    assert torch.equal(ab, ba)
    assert torch.allclose(ab, scaled, atol=1e-5)
    assert not torch.allclose(ab[0], ab[0, :1].expand(20))  # one σ per eigenvalue


def test_the_conformal_quantile_covers_new_draws():
    rng = np.random.default_rng(0)
    q = conformal_q(np.abs(rng.standard_normal(2000)))
    assert abs(q - 1.645) < 0.1
    fresh = np.abs(rng.standard_normal(20000))
    assert 0.88 < (fresh <= q).mean() < 0.92


def test_a_fitted_head_follows_the_size_of_the_residuals():
    """Pairs whose residuals are 5× larger get a σ about 5× larger (the head learns heteroscedasticity
    from the inputs), and the residuals skip eigenvalues at or below 1e-6."""
    n = 600
    a, b = spectra(n, 10, 2), spectra(n, 10, 3)
    wide = np.arange(n) % 2 == 1
    a[wide] *= np.linspace(1.0, 3.0, 20).astype(np.float32)  # a visible mark on the wide pairs
    pred = np.maximum(a, b).astype(np.float64)
    noise = np.random.default_rng(4).standard_normal((n, 20)) * np.where(wide, 0.25, 0.05)[:, None]
    truth = pred * np.exp(noise)
    truth[:, 0] = 0.0
    r, ok = residuals(pred, truth)
    assert not ok[:, 0].any() and ok[:, 1:].all()
    rows = Rows(a, b, truth, pred, np.zeros(n, bool), np.zeros(n, bool), np.arange(n), np.array(["x"] * n))
    head = fit_head(rows, SpreadConfig(epochs=150))
    with torch.no_grad():
        sd = head(*(torch.tensor(x, dtype=torch.float32) for x in (a, b, pred))).exp().numpy()
    ratio = spread_of(sd[wide]).mean() / spread_of(sd[~wide]).mean()
    assert 3.0 < ratio < 7.0, ratio


def test_export_with_a_spread_head_adds_log_sd_and_its_calibration(tmp_path):
    torch.manual_seed(0)
    m = build_model(ModelConfig(variant="mlp", mlp_width=64, mlp_depth=2)).eval()
    head = SpreadHead(20, SpreadConfig(width=32)).eval()
    torch.nn.init.normal_(head.rho.weight, std=0.1)
    info = {"model_config": {"k": 20, "variant": "mlp"}, "recipe": {"bc": "dirichlet", "mass": "lumped"},
            "train_hash": "0" * 64, "parameters": count_parameters(m), "epochs": 0}
    record = {"spread_config": {"width": 32, "depth": 2}, "q": {"meshes": 1.5, "clouds": 2.0}, "coverage": 0.9,
              "novelty_reference": 0.7, "command": "a test"}
    path = tmp_path / "spread.onnx"
    export_onnx(m, info, path, spread=(head, record))
    a, b = spectra(7, 10, 5), spectra(7, 30, 6)
    with torch.no_grad():
        u = m(torch.from_numpy(a), torch.from_numpy(b))
        want = head(torch.from_numpy(a), torch.from_numpy(b), u).numpy()
    assert np.allclose(onnx_outputs(path, a, b), u.numpy(), rtol=1e-5)
    assert np.max(np.abs(onnx_log_sd(path, a, b) - want)) < 1e-5
    g = onnx.load(str(path))
    for key, v in head.state_dict().items():  # the native engine reads the head by these names
        np.testing.assert_array_equal(named_tensor(g, f"spread.{key}"), v.numpy(), err_msg=key)
    meta = {p.key: p.value for p in g.metadata_props}
    assert json.loads(meta["spread_q"]) == record["q"] and float(meta["spread_coverage"]) == 0.9
    assert {k: meta[k] for k in spread_metadata(record)} == spread_metadata(record)
