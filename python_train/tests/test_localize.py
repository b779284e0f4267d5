"""The localization pieces that need no dataset: the symmetric loss and IoU, the features, and the
barycentric map onto a coarse mesh."""

import numpy as np
import torch

from specunion_train.localize import closest_on_mesh, features, iou_scores, symmetric_loss


def _mirror_setup():
    # Six vertices in mirrored pairs (0↔1, 2↔3, 4↔5); a mask on the "left" vertices 0, 2.
    vsym = np.array([1, 0, 3, 2, 5, 4])
    area = np.array([1.0, 1.0, 2.0, 2.0, 0.5, 0.5])
    target = np.array([[1.0, 0.0, 1.0, 0.0, 0.0, 0.0]], dtype=np.float32)
    return vsym, area, target


def test_a_mirrored_truth_costs_nothing():
    vsym, area, target = _mirror_setup()
    mirrored = target[:, vsym]
    assert not np.array_equal(mirrored, target)
    logits = torch.tensor(40.0 * (2 * mirrored - 1))  # sigmoid ≈ the mirrored mask exactly
    loss = symmetric_loss(logits, torch.tensor(target), torch.tensor(vsym), torch.tensor(area, dtype=torch.float32))
    assert float(loss) < 1e-12
    # Without the mirror the same prediction is wrong on four vertices.
    wrong = symmetric_loss(logits, torch.tensor(target), torch.arange(6), torch.tensor(area, dtype=torch.float32))
    assert float(wrong) > 0.5
    # And a prediction that is neither mask is not excused.
    other = torch.tensor(40.0 * (2 * np.array([[0, 0, 0, 0, 1, 1]], dtype=np.float32) - 1))
    assert float(symmetric_loss(other, torch.tensor(target), torch.tensor(vsym),
                                torch.tensor(area, dtype=torch.float32))) > 0.3


def test_iou_is_maximised_over_the_mirror_and_area_weighted():
    vsym, area, target = _mirror_setup()
    iou, acc = iou_scores(target[:, vsym], target, vsym, area)
    assert iou[0] == 1.0 and acc[0] == 1.0
    # Half of the region (by area: vertex 2 has area 2 of 3) found.
    pred = np.array([[0.0, 0.0, 0.9, 0.0, 0.0, 0.0]])
    iou, _ = iou_scores(pred, target, vsym, area)
    assert abs(iou[0] - 2.0 / 3.0) < 1e-12


def test_features_are_scale_free_but_the_last():
    lam = np.array([np.arange(1.0, 21.0)])
    a, b = features(lam), features(9.0 * lam)
    assert np.allclose(a[:, :-1], b[:, :-1], atol=1e-6)
    assert abs((b[0, -1] - a[0, -1]) - np.log(9.0)) < 1e-5
    closed = lam.copy()
    closed[0, 0] = 0.0
    assert np.isfinite(features(closed)).all()


def test_closest_point_weights_reproduce_points_on_the_mesh():
    rng = np.random.default_rng(0)
    # A folded strip of triangles, and points on it (random barycentric) plus a little off it.
    x = np.linspace(0, 1, 6)
    v = np.array([[xi, yi, 0.3 * np.sin(3 * xi)] for xi in x for yi in (0.0, 1.0)])
    f = np.array([[2 * i, 2 * i + 2, 2 * i + 1] for i in range(5)] + [[2 * i + 1, 2 * i + 2, 2 * i + 3] for i in range(5)])
    tri = rng.integers(len(f), size=50)
    w = rng.dirichlet(np.ones(3), size=50)
    pts = (v[f[tri]] * w[:, :, None]).sum(1)
    idx, bary = closest_on_mesh(pts, v, f, candidates=10)
    assert np.allclose((v[idx] * bary[:, :, None]).sum(1), pts, atol=1e-9)
    assert (bary >= -1e-12).all() and np.allclose(bary.sum(1), 1)
    # A point beyond a corner snaps to that corner.
    idx, bary = closest_on_mesh(np.array([[-1.0, -1.0, 0.0]]), v, f, candidates=10)
    assert np.allclose((v[idx] * bary[:, :, None]).sum(1), v[0])


def test_the_exported_model_loads_back_and_gives_its_test_vectors():
    import json
    from pathlib import Path

    from specunion_train.localize import load_exported, probabilities

    root = Path(__file__).resolve().parents[2] / "crates" / "localize" / "models"
    model, ck = load_exported(root / "localize.safetensors")
    assert ck["config"]["setting"] == "all"
    vectors = json.loads((root / "localize_test_vectors.json").read_text())
    lam = np.array([c["eigenvalues"] for c in vectors["cases"]])
    prob = probabilities(model, lam)[:, vectors["vertices"]]
    np.testing.assert_allclose(prob, np.array([c["probabilities"] for c in vectors["cases"]]), atol=1e-5)
