"""The retrieval protocol's bookkeeping (the run itself needs anny, the data and the binary)."""

from specunion_train.retrieval import accuracy, choose_bodies


def test_bodies_unknown_identities_first_and_test_poses_first():
    chosen = choose_bodies(n_total=60, n_poses_total=15, n_unknown=12, n_test_poses=3, identities=44, poses=10)
    assert len(chosen) == 440 and len(set(chosen)) == 440
    identities = [i for i, _ in chosen]
    assert identities[:120] == [i for i in range(48, 60) for _ in range(10)]  # the 12 unknown, all poses 0..9
    assert chosen[120:123] == [(0, 12), (0, 13), (0, 14)]  # a known identity: its unseen poses first
    assert len(set(identities)) == 44


def test_accuracy_counts_the_right_identity_among_the_first_k():
    ranked = [["a", "b", "c"], ["b", "a", "a"], ["c", "c", "b"]]
    acc = accuracy(ranked, ["a", "a", "a"])
    assert acc["top1"] == 1 / 3 and acc["top5"] == 2 / 3 and acc["top10"] == 2 / 3
