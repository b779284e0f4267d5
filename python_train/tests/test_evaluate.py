"""The report's bookkeeping: carrying a previous report's column, refused on other test rows; exported models."""

import json

import numpy as np
import pytest

from specunion_train.evaluate import carry, markdown, targets


def report(test_hash: str, models: dict[str, float], n: int = 10) -> dict:
    rows = {"test_a/known": {**{m: {"rel": v, "mae": v, "mse": v} for m, v in models.items()}, "n": n}}
    for base, v in (("larger", 0.9), ("merge", 0.5), ("nearest", 0.2)):
        rows["test_a/known"][base] = {"rel": v, "mae": v, "mse": v}
    info = {m: {"parameters": 1, "epochs": 1, "wall_s": 60.0, "final_train_mse": 0.0, "final_val_mse": 0.0,
                "train_hash": "ab" * 32, "train_config": {}} for m in models}
    assoc = {m: {"left_vs_truth": {"rel": v}} for m, v in models.items()}
    assoc["merge"] = {"left_vs_truth": {"rel": 0.4}}
    return {"rows": rows, "associativity": assoc, "models": info, "test_hash": test_hash}


def markdown_row(res: dict, row: str) -> str:
    """The rel table's line of `row` in the report's markdown (with a stand-in dataset section)."""
    res = {**res, "dataset": {"counts": {}, "pair_types": {}, "train_hash": "h", "timings_s": {},
                              "near_isometry": {"within_identity_rel_std": 0.0, "across_identities_rel_std": 0.0}}}
    return next(line for line in markdown(res, "cmd").splitlines() if line.startswith(f"| {row} | "))


def test_carry_adds_the_column_under_its_new_name():
    new, old = report("h", {"ours": 0.02}), report("h", {"ours": 0.07, "faithful": 0.3})
    carry(new, old, ["faithful", "ours=previous"])
    assert new["rows"]["test_a/known"]["faithful"]["rel"] == 0.3
    assert new["rows"]["test_a/known"]["previous"]["rel"] == 0.07
    assert new["rows"]["test_a/known"]["ours"]["rel"] == 0.02
    assert new["models"]["previous"]["carried_from"] == "ours"
    assert list(new["associativity"]) == ["ours", "faithful", "previous", "merge"]
    assert targets(new) == []  # the targets are judged on `ours` alone


def test_carry_refuses_other_test_rows():
    with pytest.raises(SystemExit, match="test_hash"):
        carry(report("h", {"ours": 0.02}), report("other", {"faithful": 0.3}), ["faithful"])
    with pytest.raises(SystemExit, match="row"):
        carry(report("h", {"ours": 0.02}), report("h", {"faithful": 0.3}, n=11), ["faithful"])
    with pytest.raises(SystemExit, match="no model"):
        carry(report("h", {"ours": 0.02}), report("h", {"faithful": 0.3}), ["nope"])


def test_carry_across_a_changed_hash_needs_a_model_that_repeats_itself():
    before = report("old", {"ours": 0.0700, "faithful": 0.3})
    same = report("new", {"shipped": 0.0700 * (1 + 1e-6)})
    carry(same, before, ["faithful"], same_rows_by="shipped=ours")
    assert same["rows"]["test_a/known"]["faithful"]["rel"] == 0.3
    assert same["carried_across"]["previous_test_hash"] == "old"
    other = report("new", {"shipped": 0.0712})
    with pytest.raises(SystemExit, match="other test rows"):
        carry(other, before, ["faithful"], same_rows_by="shipped=ours")
    # A row whose numbers moved (its inputs recomputed) keeps its own columns and gets no carried one.
    before["rows"]["test_a/known_points"] = {**before["rows"]["test_a/known"], "ours": {"rel": 0.3, "mae": 0.3, "mse": 0.3}}
    both = report("new", {"shipped": 0.0700})
    both["rows"]["test_a/known_points"] = {**both["rows"]["test_a/known"], "shipped": {"rel": 0.31, "mae": 0.31, "mse": 0.31}}
    carry(both, before, ["faithful"], same_rows_by="shipped=ours")
    assert both["rows"]["test_a/known"]["faithful"]["rel"] == 0.3
    assert "faithful" not in both["rows"]["test_a/known_points"]
    assert list(both["carried_across"]["rows_not_carried"]) == ["test_a/known_points"]
    assert "–" in markdown_row(both, "test_a/known_points")
    with pytest.raises(SystemExit, match="lacks"):
        carry(report("new", {"mlp": 0.07}), before, ["faithful"], same_rows_by="shipped=ours")


def test_an_exported_model_is_evaluated_as_its_run(tmp_path):
    """`--also NAME=FILE.onnx` (the embedded model, whose run is not at hand) predicts what the torch
    model does and reports its metadata."""
    import torch

    from specunion_train.evaluate import predict
    from specunion_train.export import OnnxUnion, export_onnx
    from specunion_train.model import ModelConfig, build_model, count_parameters

    torch.manual_seed(0)
    m = build_model(ModelConfig(variant="mlp", input_gain=20.0)).eval()
    info = {"model_config": {"k": 20, "variant": "mlp"}, "recipe": {"bc": "dirichlet", "mass": "lumped"},
            "train_hash": "0" * 64, "parameters": count_parameters(m), "epochs": 0}
    export_onnx(m, info, tmp_path / "m.onnx")
    rng = np.random.default_rng(1)
    a = np.cumsum(rng.uniform(0, 10, size=(5, 20)), axis=1)
    b = np.cumsum(rng.uniform(0, 30, size=(5, 20)), axis=1)
    exported = OnnxUnion(tmp_path / "m.onnx")
    np.testing.assert_allclose(predict(exported, a, b), predict(m, a, b), rtol=1e-5)
    assert exported.info["variant"] == "mlp" and exported.info["parameters"] == count_parameters(m)


def test_the_localization_report_crosses_a_changed_hash_only_on_the_union_reports_bridge(tmp_path):
    from specunion_train.localize import same_rows_bridge

    union = tmp_path / "results.json"
    with pytest.raises(SystemExit, match="other test rows"):
        same_rows_bridge(union, "old", "new")  # no union report
    bridge = {"previous_test_hash": "old", "checked_by": "shipped=ours", "max_rel_diff": 1e-7}
    union.write_text(json.dumps({"test_hash": "new", "carried_across": bridge}))
    assert same_rows_bridge(union, "old", "new") == bridge
    with pytest.raises(SystemExit, match="--same-rows-by"):
        same_rows_bridge(union, "older", "new")  # the bridge is from other rows
    with pytest.raises(SystemExit):
        same_rows_bridge(union, "old", "newer")  # the union report is on other rows than these
    union.write_text(json.dumps({"test_hash": "new"}))
    with pytest.raises(SystemExit):
        same_rows_bridge(union, "old", "new")  # no bridge recorded


def test_an_ensemble_is_the_mean_of_its_members_and_keeps_their_contract():
    import torch

    from specunion_train.evaluate import Ensemble

    def member(scale: float):
        # commutative, scale-equivariant, ascending: the sorted mean of both inputs, scaled
        return lambda a, b: scale * torch.sort((a + b) / 2, dim=1).values

    ens = Ensemble([member(1.0), member(3.0)])
    a = torch.tensor([[1.0, 2.0, 4.0]])
    b = torch.tensor([[2.0, 3.0, 5.0]])
    out = ens(a, b)
    assert torch.allclose(out, 2.0 * torch.tensor([[1.5, 2.5, 4.5]], dtype=torch.float64))
    assert torch.equal(out, ens(b, a))
    assert torch.allclose(ens(10 * a, 10 * b), 10 * out)
    assert bool((out[:, 1:] >= out[:, :-1]).all())


def test_a_gate_takes_the_specialist_only_where_the_general_models_union_is_closed():
    import torch

    from specunion_train.evaluate import Gated

    general = lambda a, b: torch.minimum(a, b)  # noqa: E731
    specialist = lambda a, b: 10.0 * torch.maximum(a, b)  # noqa: E731
    gate = Gated(specialist, general)
    # the general model's unions: λ1 = 0 (closed), λ1 / λ2 = 0.5 (open), 0.05 (closed), 0.1 (open: the
    # rule is λ1 < 0.1 λ2)
    a = torch.tensor([[0.0, 1.0, 2.0], [1.0, 2.0, 3.0], [0.05, 1.0, 2.0], [0.1, 1.0, 2.0]])
    b = torch.tensor([[0.5, 1.0, 3.0], [2.0, 3.0, 4.0], [0.2, 1.0, 2.0], [0.3, 1.0, 2.0]])
    out = gate(a, b)
    closed = [True, False, True, False]
    for row, whole in enumerate(closed):
        want = (10.0 * torch.maximum(a[row], b[row])) if whole else torch.minimum(a[row], b[row])
        assert torch.equal(out[row], want.double()), row


def test_the_gate_rule_is_the_binarys():
    """evaluate.CLOSED and the binary's union::CLOSED_RATIO are one fact about the training set,
    written in two languages: the reports' gate must be the binary's."""
    import re
    from pathlib import Path

    from specunion_train.evaluate import CLOSED

    source = (Path(__file__).resolve().parents[2] / "crates/union/src/model.rs").read_text()
    found = re.search(r"pub const CLOSED_RATIO: f64 = ([0-9.eE+-]+);", source)
    assert found, "CLOSED_RATIO is no longer declared in crates/union/src/model.rs"
    assert float(found.group(1)) == CLOSED
