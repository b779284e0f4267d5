"""The template route's bookkeeping (specunion_train.template_union): the size scale and the hybrid rule."""

import numpy as np

from specunion_train.template_union import VIEWED_EVERY, held_out, hybrid, log_scale


def test_log_scale_recovers_a_uniform_scale_and_skips_zero_eigenvalues():
    rng = np.random.default_rng(0)
    ref = np.sort(rng.uniform(1.0, 50.0, size=(3, 20)), axis=1)
    ref[1, 0] = 0.0  # a closed region: λ1 = 0 in both, left out
    s = np.array([0.5, 2.0, 1e-3])
    lam = s[:, None] * ref
    assert np.allclose(log_scale(lam, ref), np.log(s), rtol=0, atol=1e-12)
    lam[0, 5] *= 1.1  # one eigenvalue off by 10 %: the mean over 20 moves by log(1.1) / 20
    assert np.isclose(log_scale(lam, ref)[0], np.log(0.5) + np.log(1.1) / 20)


def test_hybrid_blends_the_model_with_the_whole_template_where_its_union_is_closed():
    model = np.array([[0.0, 2.0, 3.0], [1.0, 2.0, 3.0], [0.15, 2.0, 3.0], [0.3, 2.0, 3.0]])
    template = np.full((4, 3), 9.0)
    whole = np.array([[0.0, 8.0, 12.0]] * 4)
    out = hybrid(model, template, whole)
    assert np.allclose(out[0], [0.0, 4.0, 6.0])  # λ1 = 0: the whole body, √(model · whole)
    assert np.array_equal(out[1], template[1])  # open
    assert np.allclose(out[2], np.sqrt(model[2] * whole[2]))  # λ1 / λ2 = 0.075: closed up to the model's error
    assert np.array_equal(out[3], template[3])  # 0.15: open


def test_held_out_rows_are_exactly_those_the_hybrid_rule_was_not_chosen_on():
    rows = held_out(10)
    assert not rows[0] and not rows[VIEWED_EVERY] and not rows[2 * VIEWED_EVERY]  # looked at
    assert rows.sum() == 10 - len(range(0, 10, VIEWED_EVERY))
    assert np.array_equal(np.flatnonzero(~rows), np.arange(0, 10, VIEWED_EVERY))


def test_refreshed_vectors_keep_the_new_models_closed_rows_with_their_blend():
    from specunion_train.template_union import refresh_closed_vectors

    rng = np.random.default_rng(0)
    rows = [{"a": list(np.sort(rng.uniform(1, 9, 20))), "b": list(np.sort(rng.uniform(1, 9, 20))),
             "whole": list(np.sort(rng.uniform(0.5, 9, 20))), "model": [0.0] * 20, "hybrid": [0.0] * 20,
             "scale": 1.0} for _ in range(3)]

    def union(a, b):  # closed for the first two rows only
        u = np.sort(np.maximum(a, b), axis=1)
        u[:2, 0] = 1e-3
        return u

    out = refresh_closed_vectors({"source": "test", "closed": rows}, union)
    assert len(out["closed"]) == 2
    for r in out["closed"]:
        m, w, h = (np.array(r[k]) for k in ("model", "whole", "hybrid"))
        assert m[0] == 1e-3 and np.allclose(h, np.sqrt(m * w))
    assert "refreshed" in out["source"]
