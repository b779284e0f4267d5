"""The wide world's identities and rows, on synthetic shards (no anny, no binary)."""

import json

import numpy as np

from specunion_train import bodies as B
from specunion_train import world as W


def test_world_identities_cover_every_phenotype_and_keep_test_c_apart():
    rng = np.random.default_rng(0)
    labels = ["l-upperarm-fat-incr", "l-eye-bag-out", "torso-vshape-incr", "nose-hump-incr"]
    local = B.body_local_changes(labels)
    assert local == ["l-upperarm-fat-incr", "torso-vshape-incr"]
    train = [B.sample_world_phenotype(rng, local, test_c=False) for _ in range(400)]
    test_c = [B.sample_world_phenotype(rng, local, test_c=True) for _ in range(100)]
    assert not any(B.in_test_c_region(p) for p in train)
    assert all(B.in_test_c_region(p) for p in test_c)
    for name, (lo, hi) in B.WORLD_RANGES.items():
        values = np.array([p[name] for p in train])
        assert lo <= values.min() and values.max() <= hi
    races = np.array([[p["african"], p["asian"], p["caucasian"]] for p in train])
    assert np.allclose(races.sum(axis=1), 1.0)
    # Every body local change is drawn for some identity, no face detail ever.
    drawn = {name for p in train for name in p["local_changes"]}
    assert drawn == set(local)
    share = np.mean([len(p["local_changes"]) / len(local) for p in train])
    assert abs(share - B.LOCAL_CHANGE_SHARE) < 0.05


def test_identities_are_drawn_from_their_own_streams():
    cfg = W.WorldConfig(seed=3)
    local = ["a", "b", "c"]
    first = W.identity_phenotype(cfg, "train", 7, local)
    assert W.identity_phenotype(cfg, "train", 7, local) == first
    assert W.identity_phenotype(W.WorldConfig(seed=3, n_train=5000), "train", 7, local) == first
    assert W.identity_phenotype(cfg, "val", 7, local) != first


def synthetic_shard(rng: np.random.Generator, k: int = 4) -> dict:
    """Two poses: per pose the full body (mesh 0 / 9), a cover pair, a views pair, a cut triple."""
    lam = np.sort(rng.uniform(1, 10, size=(18, k)), axis=1)
    area = rng.uniform(0.2, 0.9, size=18)
    area[[0, 9]] = 1.0
    parts_mesh = [1, 2, 3, 4, 5, 6, 10, 11, 12, 13, 14, 15]
    pairs, triples = [], []
    for p, base in ((0, 0), (1, 9)):
        pairs.append((p, 6 * p + 0, 6 * p + 1, W.KINDS.index("cover"), base))
        pairs.append((p, 6 * p + 2, 6 * p + 3, W.KINDS.index("views"), base + 7))
        triples.append((p, 6 * p + 3, 6 * p + 4, 6 * p + 5, W.KINDS.index("chain_abc"), base + 7, base + 8))
    return {"lam": lam, "area": area, "full": np.array([0, 9]), "part/mesh": np.array(parts_mesh),
            "part/remeshed": np.array([True, False] * 6), "part/pieces": np.array([1, 3] * 6),
            "pairs": np.array(pairs), "triples": np.array(triples), "phenotype": np.array(json.dumps({}))}


def test_rows_carry_parts_unions_and_the_complete_body():
    z = synthetic_shard(np.random.default_rng(1))
    rows = W.rows_of([(5, z)], identity_offset=100)
    # Per pose: 2 pairs + 2 chain rows.
    assert rows["meta"].shape == (8, 7)
    assert (rows["meta"][:, 0] == 105).all()
    lam, mesh, full = z["lam"], z["part/mesh"], z["full"]
    cover = rows["meta"][:, 2] == W.KINDS.index("cover")
    assert (rows["meta"][cover, 3] == 1).all() and (rows["meta"][~cover, 3] == 2).all()
    assert np.allclose(rows["lam_u"][cover], rows["lam_full"][cover])
    assert np.allclose(rows["coverage"][cover], 1.0)
    # The second fold of the chain starts from the true a ∪ b and ends at a ∪ b ∪ c.
    fold2 = np.flatnonzero(rows["meta"][:, 2] == W.KINDS.index("chain_abc"))
    assert np.allclose(rows["lam_a"][fold2[0]], lam[7]) and np.allclose(rows["lam_b"][fold2[0]], lam[mesh[5]])
    assert np.allclose(rows["lam_u"][fold2[0]], lam[8]) and np.allclose(rows["lam_full"][fold2[1]], lam[full[1]])
    assert rows["meta"][cover, 5].tolist() == [1, 1]  # one of the two parts re-meshed
    complete = W.select(rows, rows["coverage"] >= 0.0, complete=True)
    assert np.allclose(complete["lam_u"], rows["lam_full"])


def test_cloud_rows_are_the_pairs_of_parts_with_cloud_spectra():
    z = synthetic_shard(np.random.default_rng(3))
    clouds = z["lam"][z["part/mesh"]] * 1.1
    clouds[4] = np.nan  # a cloud whose spectrum failed: the rows it is in are left out
    z["points/lam"] = clouds
    without = synthetic_shard(np.random.default_rng(4))  # a shard with no clouds gives no cloud rows
    rows = W.rows_of([(0, z), (1, without)], 0, clouds=True)
    mesh = W.rows_of([(0, z)], 0)
    # The cover and views pairs of both poses, then the chains' first folds but pose 0's, which holds
    # part 4; no second fold (a union as input) is a cloud row.
    assert rows["meta"][:, 2].tolist() == [W.KINDS.index(k) for k in ("cover", "views", "cover", "views", "chain_ab")]
    assert (rows["meta"][:, 0] == 0).all()
    keep = [0, 1, 2, 3, 6]
    assert np.allclose(rows["lam_a"], 1.1 * mesh["lam_a"][keep]) and np.allclose(rows["lam_u"], mesh["lam_u"][keep])
    assert np.allclose(rows["area_a"], mesh["area_a"][keep])
    assert np.allclose(mesh["area_a"][0], z["area"][z["part/mesh"][0]])


def test_evaluation_rows_split_by_what_they_test():
    z = synthetic_shard(np.random.default_rng(2))
    rows = W.rows_of([(0, z)], 0)
    ev = W.evaluation_rows(rows, "test_c")
    kinds = lambda name: set(ev[name]["meta"][:, 2].tolist())  # noqa: E731
    assert kinds("test_c/cuts") == {W.KINDS.index("cover"), W.KINDS.index("chain_ab")}
    assert kinds("test_c/views") == {W.KINDS.index("views")}
    wide = ev["test_c/complete"]
    assert (wide["coverage"] >= W.COMPLETE_COVERAGE).all()
    assert np.allclose(wide["lam_u"], wide["lam_full"])


def test_a_failing_identity_is_reported_and_writes_no_shard(tmp_path, monkeypatch):
    def broken(cfg, group, index):
        raise RuntimeError("specunion failed on 1 meshes")

    monkeypatch.setattr(W, "build_shard", broken)
    (tmp_path / "shards").mkdir()
    group, index, result = W._run_shard((W.WorldConfig(out=str(tmp_path)), "parts", "train", 3))
    assert (group, index) == ("train", 3)
    assert isinstance(result, str) and "specunion failed" in result
    assert not W.shard_path(tmp_path, "train", 3).exists()


def test_coincident_vertices_are_told_from_close_ones():
    v = np.random.default_rng(0).uniform(size=(200, 3))
    assert not W.coincident_vertices(v)
    assert not W.coincident_vertices(np.concatenate([v, v[:1] + 1e-6]))
    assert W.coincident_vertices(np.concatenate([v, v[:1]]))
