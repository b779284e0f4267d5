import numpy as np

from specunion_train.retrieval_errors import error_curve, top_k


def test_the_error_curve_runs_from_the_truth_to_the_predictions():
    # Four identities, two poses each, a tiny pose change; each body queried once by a
    # "prediction" whose error is large enough to confuse identities.
    rng = np.random.default_rng(0)
    base = np.cumsum(rng.uniform(1.0, 2.0, size=(4, 20)), axis=1)
    bodies, database = [], []
    for i in range(4):
        for p in range(2):
            bodies.append(f"id{i:02d}_pose{p:02d}")
            database.append(base[i] * (1 + 0.001 * p))
    database = np.array(database)
    own = list(bodies)
    truth = database.copy()
    pred = truth * np.exp(rng.normal(0.0, 0.5, size=truth.shape))
    curve = error_curve(bodies, database, own, pred, truth, scales=(0.0, 1.0))
    assert curve["0"]["mean_rel_error"] == 0.0 and curve["0"]["top1"] == 1.0
    as_ranked = top_k(np.log(database[:, 1:]), bodies, np.log(pred[:, 1:]), own)
    assert curve["1"]["top1"] == as_ranked["top1"] < 1.0
    assert curve["1"]["mean_rel_error"] > 0.1
