"""The report's bookkeeping: carrying a previous report's column, refused on other test rows."""

import pytest

from specunion_train.evaluate import carry, targets


def report(test_hash: str, models: dict[str, float], n: int = 10) -> dict:
    rows = {"test_a/known": {**{m: {"rel": v, "mae": v, "mse": v} for m, v in models.items()}, "n": n}}
    for base, v in (("larger", 0.9), ("merge", 0.5), ("nearest", 0.2)):
        rows["test_a/known"][base] = {"rel": v, "mae": v, "mse": v}
    info = {m: {"parameters": 1, "epochs": 1, "wall_s": 60.0, "final_train_mse": 0.0, "final_val_mse": 0.0,
                "train_hash": "ab" * 32, "train_config": {}} for m in models}
    assoc = {m: {"left_vs_truth": {"rel": v}} for m, v in models.items()}
    assoc["merge"] = {"left_vs_truth": {"rel": 0.4}}
    return {"rows": rows, "associativity": assoc, "models": info, "test_hash": test_hash}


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
