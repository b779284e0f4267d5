"""world_eval's retrieval: the relative signature without λ1, the query's own body left out."""

import numpy as np

from specunion_train import world_eval as E


def test_relative_distance_ignores_the_zero_mode_and_is_the_rms_log_ratio():
    r = np.array([[0.0, 1.0, 2.0, 3.0]])
    q = np.array([[5.0, 1.1, 2.2, 3.3]])  # λ1 far off, the rest 10 % high
    assert np.allclose(E.relative_distance(q, r), np.log(1.1))


def test_top1_leaves_the_query_out_and_counts_identities():
    rng = np.random.default_rng(0)
    base = np.sort(rng.uniform(1, 10, size=(3, 6)), axis=1)
    base[:, 0] = 0.0
    # Two poses per identity, 1 % apart; identities far apart.
    db = np.concatenate([base, base * 1.01])
    body = np.array([[i, p] for p in (0, 1) for i in range(3)])
    assert E.top1(db, body, db, body) == 1.0  # each body finds its other pose
    # Queries that sit on another identity's bodies are wrong.
    wrong = np.roll(db, 1, axis=0)
    assert E.top1(wrong, body, db, body) < 0.5
