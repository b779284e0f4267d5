"""The dataset build's layout cache (specunion_train.data.save_layout / load_layout / layout_key)."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np

from specunion_train.data import DataConfig, PairType, Sample, layout_key, load_layout, save_layout

N_FACES = 37  # not a multiple of 8: the bit packing must keep the count


def small_layout(rng: np.random.Generator) -> tuple:
    mask = lambda: rng.random(N_FACES) < 0.5  # noqa: E731
    types = [PairType(1 + i % 2, "geodesic", "plane", mask(), mask()) for i in range(5)]
    split = {"train": [0, 1, 2], "test_a": [3], "test_b": [4]}
    samples = [Sample(name, int(rng.integers(60)), int(rng.integers(15)), t, mask(), mask(), bool(t % 2))
               for t, name in enumerate(["train", "train", "train", "test_a", "test_b"])]
    triples = [(int(rng.integers(60)), 12, mask(), mask(), mask()) for _ in range(3)]
    return types, split, samples, triples


def test_a_saved_layout_loads_back_exactly(tmp_path: Path):
    layout = small_layout(np.random.default_rng(0))
    save_layout(tmp_path / "layout.npz", "k1", layout, N_FACES)
    types, split, samples, triples = load_layout(tmp_path / "layout.npz", "k1", N_FACES)
    want_types, want_split, want_samples, want_triples = layout
    assert split == want_split
    for got, want in zip(types + samples, want_types + want_samples, strict=True):
        for field in vars(want):
            g, w = getattr(got, field), getattr(want, field)
            assert (g.dtype == bool and np.array_equal(g, w)) if isinstance(w, np.ndarray) else g == w
    for got, want in zip(triples, want_triples, strict=True):
        assert got[:2] == want[:2] and all(np.array_equal(g, w) for g, w in zip(got[2:], want[2:]))


def test_another_key_or_face_count_or_no_file_gives_none(tmp_path: Path):
    path = tmp_path / "layout.npz"
    assert load_layout(path, "k1", N_FACES) is None
    save_layout(path, "k1", small_layout(np.random.default_rng(1)), N_FACES)
    assert load_layout(path, "k2", N_FACES) is None
    assert load_layout(path, "k1", N_FACES + 1) is None
    assert not list(tmp_path.glob("*.tmp*"))  # written atomically, nothing left behind


def test_the_key_follows_the_seed_and_template_but_not_the_output_folder_or_jobs():
    tpl = SimpleNamespace(faces=np.array([[0, 1, 2]]), rest=np.eye(3))
    base = layout_key(DataConfig(), tpl)
    assert layout_key(DataConfig(out="elsewhere", jobs=7), tpl) == base
    assert layout_key(DataConfig(seed=1), tpl) != base
    assert layout_key(DataConfig(), SimpleNamespace(faces=tpl.faces, rest=2 * tpl.rest)) != base
