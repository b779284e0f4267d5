"""Surface sampling for the point-cloud rows of the union report."""

import numpy as np

from specunion_train.points import sample_surface


def test_samples_lie_on_the_triangles_and_follow_their_areas():
    # Two triangles in the plane z = 0: areas 0.5 and 1.0 (a third and two thirds of the total).
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [3, 0, 0], [3, 1, 0]], dtype=np.float64)
    f = np.array([[0, 1, 2], [1, 3, 4]])
    big = 0.5 * np.linalg.norm(np.cross(v[3] - v[1], v[4] - v[1]))
    assert np.isclose(big, 1.0)
    pts = sample_surface(v, f, 40_000, np.random.default_rng(0))
    assert np.allclose(pts[:, 2], 0.0)
    in_first = (pts[:, 0] >= -1e-12) & (pts[:, 1] >= -1e-12) & (pts[:, 0] + pts[:, 1] <= 1 + 1e-12)
    # The rest must lie in the second triangle (1,0)-(3,0)-(3,1): y ≥ 0, x ≤ 3, y ≤ (x − 1) / 2.
    rest = pts[~in_first]
    assert (rest[:, 1] >= -1e-12).all() and (rest[:, 0] <= 3 + 1e-12).all()
    assert (rest[:, 1] <= (rest[:, 0] - 1) / 2 + 1e-12).all()
    assert abs(in_first.mean() - 0.5 / 1.5) < 0.01
    # Uniform within a triangle: the mean is the centroid.
    assert np.allclose(pts[in_first].mean(0)[:2], [1 / 3, 1 / 3], atol=0.01)
    # Seeded: the same generator state gives the same cloud.
    again = sample_surface(v, f, 40_000, np.random.default_rng(0))
    assert np.array_equal(pts, again)
