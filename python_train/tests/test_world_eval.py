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


def test_scaled_errors_run_from_the_truth_to_the_predictions():
    truth = np.array([[0.0, 2.0, 4.0]])
    pred = np.array([[0.3, 2.2, 3.6]])
    assert np.allclose(E.scaled_errors(pred, truth, 0.0), truth)
    assert np.allclose(E.scaled_errors(pred, truth, 1.0)[:, 1:], pred[:, 1:])
    half = E.scaled_errors(pred, truth, 0.5)
    assert half[0, 0] == 0.0 and np.allclose(half[0, 1:], np.sqrt(pred[0, 1:] * truth[0, 1:]))


def test_the_oracle_gate_takes_the_specialist_exactly_on_whole_body_rows():
    import torch

    from specunion_train.evaluate import Gated

    class Const(torch.nn.Module):
        def __init__(self, value):
            super().__init__()
            self.value = value

        def forward(self, a, b):
            return torch.full_like(a, self.value)

    a = b = np.ones((4, 3))
    u = np.full((4, 3), 2.0)
    whole = np.array([True, False, True, False])
    u[~whole] = 5.0
    cells = E.oracle_cells({"g": Gated(Const(2.0), Const(5.0)), "plain": Const(2.0)}, a, b, u, whole)
    assert cells == {"g_oracle": 0.0}
