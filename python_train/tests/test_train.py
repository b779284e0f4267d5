"""Training: a resumed run ends where the uninterrupted one does."""

import json

import numpy as np
import pytest
import torch

from specunion_train.train import TrainConfig, train


def tiny_dataset(path, rows=64, k=20, seed=0):
    rng = np.random.default_rng(seed)
    a = np.sort(rng.uniform(1, 50, (rows, k)), axis=1)
    b = np.sort(rng.uniform(1, 50, (rows, k)), axis=1)
    u = np.minimum(a, b) * 0.9
    meta = np.stack([np.arange(rows) % 8, np.arange(rows) % 3], axis=1)
    np.savez(path / "dataset.npz", **{"train/lam_a": a, "train/lam_b": b, "train/lam_u": u, "train/meta": meta})
    summary = {"train_hash": "tiny", "config": {"recipe": {"k": k, "bc": "dirichlet", "mass": "lumped"}}}
    (path / "summary.json").write_text(json.dumps(summary))


def config(data, out, epochs, resume=""):
    return TrainConfig(data=str(data), out=str(out), epochs=epochs, t0=2, t_mult=1, batch_size=16,
                       dropout=0.0, both_orders=False, loss="rel_mse", input_gain=20.0, val_frac=0.25,
                       resume=resume)


def test_resume_matches_an_uninterrupted_run(tmp_path):
    tiny_dataset(tmp_path)
    train(config(tmp_path, tmp_path / "whole", 3))
    train(config(tmp_path, tmp_path / "first", 2))
    train(config(tmp_path, tmp_path / "rest", 3, resume=str(tmp_path / "first")))
    whole = torch.load(tmp_path / "whole" / "model.pt", weights_only=False)
    rest = torch.load(tmp_path / "rest" / "model.pt", weights_only=False)
    for name, w in whole["state_dict"].items():
        assert torch.equal(w, rest["state_dict"][name]), name
    history = json.loads((tmp_path / "rest" / "history.json").read_text())
    assert [h["epoch"] for h in history] == [1, 2, 3]


def test_resume_refuses_another_configuration(tmp_path):
    tiny_dataset(tmp_path)
    train(config(tmp_path, tmp_path / "first", 1))
    other = config(tmp_path, tmp_path / "rest", 2, resume=str(tmp_path / "first"))
    other.lr = 1e-3
    with pytest.raises(SystemExit, match="trained with"):
        train(other)


def test_one_cycle_runs_its_span_and_refuses_another(tmp_path):
    """The mlp variant's recipe: AdamW and one cycle stepped per batch, ending far below its peak; a resume that
    would stretch the cycle is refused."""
    tiny_dataset(tmp_path)
    cfg = config(tmp_path, tmp_path / "cycle", 3)
    cfg.variant, cfg.optimizer, cfg.schedule, cfg.lr, cfg.mlp_width = "mlp", "adamw", "onecycle", 1e-3, 32
    train(cfg)
    history = json.loads((tmp_path / "cycle" / "history.json").read_text())
    assert [h["epoch"] for h in history] == [1, 2, 3]
    peak = max(h["lr"] for h in history)
    assert peak <= 1e-3 and history[-1]["lr"] < 0.1 * peak
    more = config(tmp_path, tmp_path / "more", 5, resume=str(tmp_path / "cycle"))
    more.variant, more.optimizer, more.schedule, more.lr, more.mlp_width = "mlp", "adamw", "onecycle", 1e-3, 32
    with pytest.raises(SystemExit, match="one cycle spans 3 epochs"):
        train(more)


def test_absorption_rows_are_exact_unions_after_the_originals():
    from specunion_train.train import absorption

    a, b = torch.rand(6, 20).cumsum(1), torch.rand(6, 20).cumsum(1)
    u = torch.minimum(a, b) * 0.5
    tr = np.array([0, 2, 5])
    a2, b2, u2, tr2 = absorption(a, b, u, tr)
    assert torch.equal(a2[:6], a) and torch.equal(b2[:6], b) and torch.equal(u2[:6], u)
    assert list(tr2) == [0, 2, 5, 6, 7, 8, 9, 10, 11]
    for j, i in enumerate(tr):  # (A ∪ B, A) → A ∪ B, then (A ∪ B, B) → A ∪ B
        assert torch.equal(a2[6 + j], u[i]) and torch.equal(b2[6 + j], a[i]) and torch.equal(u2[6 + j], u[i])
        assert torch.equal(a2[9 + j], u[i]) and torch.equal(b2[9 + j], b[i]) and torch.equal(u2[9 + j], u[i])


def test_point_rows_are_the_training_pairs_clouds_with_the_mesh_truth(tmp_path):
    from specunion_train.train import absorption, with_points

    a, b = torch.rand(6, 20).cumsum(1), torch.rand(6, 20).cumsum(1)
    u = torch.minimum(a, b) * 0.5
    tr = np.array([0, 2, 5])  # 1, 3, 4 are validation pairs: never given as clouds
    pa, pb = np.random.rand(6, 20).cumsum(1), np.random.rand(6, 20).cumsum(1)
    ok = np.array([True, True, True, True, True, False])  # pair 5's clouds had no spectrum
    np.savez(tmp_path / "points_train.npz", **{"train/lam_a": pa, "train/lam_b": pb, "train/ok": ok})
    a2, b2, u2, tr2 = with_points(str(tmp_path), *absorption(a, b, u, tr))
    assert len(a2) == 6 + 2 * 3 + 2 and list(tr2[-2:]) == [12, 13]
    for row, i in zip((12, 13), (0, 2)):
        assert torch.equal(a2[row], torch.tensor(pa[i], dtype=torch.float32))
        assert torch.equal(b2[row], torch.tensor(pb[i], dtype=torch.float32))
        assert torch.equal(u2[row], u[i])
    with pytest.raises(SystemExit, match="points_train.npz"):
        with_points(str(tmp_path / "none"), a, b, u, tr)


def test_closed_rows_are_appended_as_training_rows_for_their_dataset_only(tmp_path):
    from specunion_train.train import with_closed

    a, b = torch.rand(4, 20).cumsum(1), torch.rand(4, 20).cumsum(1)
    u = torch.minimum(a, b) * 0.5
    tr = np.array([0, 3])
    ca, cb, cu = (np.random.rand(3, 20).cumsum(1) for _ in range(3))
    np.savez(tmp_path / "closed_train.npz", lam_a=ca, lam_b=cb, lam_u=cu, meta=np.zeros((3, 3), np.int64),
             train_hash=np.array("abc"))
    a2, b2, u2, tr2 = with_closed(str(tmp_path), "abc", a, b, u, tr)
    assert len(a2) == 7 and list(tr2) == [0, 3, 4, 5, 6]
    assert torch.equal(a2[:4], a) and torch.equal(u2[4:], torch.tensor(cu, dtype=torch.float32))
    assert torch.equal(b2[6], torch.tensor(cb[2], dtype=torch.float32))
    a3, _, u3, tr3 = with_closed(str(tmp_path), "abc", a, b, u, tr, every=2)
    assert len(a3) == 6 and list(tr3) == [0, 3, 4, 5]
    assert torch.equal(u3[5], torch.tensor(cu[2], dtype=torch.float32))
    with pytest.raises(SystemExit, match="another dataset"):
        with_closed(str(tmp_path), "def", a, b, u, tr)
    with pytest.raises(SystemExit, match="closed_train.npz"):
        with_closed(str(tmp_path / "none"), "abc", a, b, u, tr)


def test_a_closed_only_run_keeps_the_whole_body_rows_of_both_splits():
    from specunion_train.train import whole_body_rows

    meta = np.array([[0, 0, 5, 1, 0], [0, 1, 6, 2, 0], [1, 0, 7, 1, 1], [1, 1, 8, 2, 1], [2, 0, 9, 1, 0]])
    tr, va = whole_body_rows(meta, np.array([0, 1, 3, 4]), np.array([2, 3]))
    assert list(tr) == [0, 4] and list(va) == [2]


def test_a_type_fraction_keeps_every_row_of_the_chosen_types_and_none_of_the_others():
    from specunion_train.train import of_types

    types = np.repeat(np.arange(10), 3)  # ten pair types, three rows each
    meta = np.zeros((30, 5), dtype=np.int64)
    meta[:, 2] = types
    rows = np.arange(1, 30)  # row 0 (type 0) is not a training row
    kept = of_types(meta, rows, 0.4, np.random.default_rng(0))
    chosen = set(types[kept])
    assert len(chosen) == 4
    assert list(kept) == [r for r in rows if types[r] in chosen]
    again = of_types(meta, rows, 0.4, np.random.default_rng(0))
    assert list(again) == list(kept)
    assert list(of_types(meta, rows, 1.0, np.random.default_rng(1))) == list(rows)


def test_near_duplicates_counts_queries_whose_two_parts_both_have_a_close_copy():
    from types import SimpleNamespace

    from specunion_train.closed_pairs import near_duplicates

    geometry = SimpleNamespace(areas=np.ones(4))
    pair = lambda a, b: SimpleNamespace(a=np.array(a, bool), b=np.array(b, bool))  # noqa: E731
    queries = [pair([1, 1, 0, 0], [0, 0, 1, 1]), pair([1, 1, 0, 0], [0, 1, 1, 1])]
    reference = [pair([1, 1, 0, 0], [0, 0, 1, 1])]
    assert near_duplicates(geometry, queries, reference) == 1  # the second's B has IoU 2/3 only
    assert near_duplicates(geometry, queries, reference, iou=0.6) == 2


def test_joined_sources_keep_their_rows_and_their_bodies_apart(tmp_path):
    from specunion_train.train import training_rows

    def dataset(path, tag, rows):
        path.mkdir()
        lam = np.arange(rows * 2, dtype=float).reshape(rows, 2) + 1
        meta = np.stack([np.arange(rows), np.zeros(rows, int), np.zeros(rows, int), 1 + np.arange(rows) % 2,
                         np.full(rows, 9)], axis=1)
        arrays = {f"{s}/{k}": v for s in ("train", "more") for k, v in
                  (("lam_a", lam), ("lam_b", 2 * lam), ("lam_u", lam / 2), ("meta", meta))}
        np.savez(path / "dataset.npz", **arrays)
        (path / "summary.json").write_text(json.dumps({"train_hash": tag}))

    dataset(tmp_path / "world", "w", 4)
    dataset(tmp_path / "old", "o", 6)
    world, old = str(tmp_path / "world"), str(tmp_path / "old")
    alone, h = training_rows(world, "train")
    assert h == "w" and alone["meta"].shape == (4, 4)  # one split of the dataset: its own hash
    rows, h2 = training_rows(world, f"train+more+{old}:train[whole]")
    assert len(rows["lam_a"]) == 4 + 4 + 3
    assert (rows["meta"][8:, 3] == 1).all()  # [whole]: only scenario 1
    assert rows["source"].tolist() == [0] * 4 + [1] * 4 + [2] * 3  # each row's place in the split
    # The other dataset's identities are offset, so that no body is shared in the validation draw.
    assert rows["meta"][8:, 0].tolist() == [1_000_000, 1_000_002, 1_000_004]
    assert np.allclose(rows["lam_b"], 2 * rows["lam_a"])
    assert h2 not in ("w", "o") and training_rows(world, f"train+more+{old}:train[whole]")[1] == h2
    assert training_rows(world, f"train+{old}:train")[1] != h2
    with pytest.raises(SystemExit, match="no rows"):
        training_rows(world, "nothing")


def test_a_config_file_sets_the_run_and_flags_given_win(tmp_path):
    from pathlib import Path

    from specunion_train.train import config_from

    root = Path(__file__).resolve().parents[1]
    for name in ("general", "completion"):  # the shipped models' files are whole configurations
        shipped = config_from(["--config", str(root / "configs" / f"{name}.json")])
        assert shipped.variant == "mlp" and shipped.dropout == 0.1 and shipped.absorb is True
    f = tmp_path / "run.json"
    f.write_text(json.dumps({"epochs": 7, "dropout": 0.3, "absorb": True}))
    cfg = config_from(["--config", str(f), "--epochs", "9", "--absorb", "false"])
    assert (cfg.epochs, cfg.dropout, cfg.absorb) == (9, 0.3, False)
    assert config_from([]) == TrainConfig()
    f.write_text(json.dumps({"epochs": 7, "epoch": 3}))
    with pytest.raises(SystemExit, match="not training settings: epoch"):
        config_from(["--config", str(f)])
