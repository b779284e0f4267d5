"""Depth-camera views on synthetic spheres: visibility, occlusion, grazing faces, debris."""

import numpy as np

from specunion_train import masks as M
from specunion_train import views as V
from specunion_train.bodies import face_areas

from test_masks import icosphere


def test_a_sphere_seen_from_afar_shows_its_near_half_and_no_grazing_faces():
    v, f = icosphere(4)
    cam = V.Camera(eye=(0.0, -10.0, 0.0), target=(0.0, 0.0, 0.0), fov_deg=15.0, resolution=256)
    seen = V.visible_faces(v, f, cam) & V.facing(v, f, np.asarray(cam.eye))
    normal_y = v[f].mean(axis=1)[:, 1]  # outward normal of a unit sphere's face ~ its centroid
    area = face_areas(v, f)
    # From 10 radii away the visible cap is the near hemisphere less a thin rim; the incidence limit
    # (80°) removes the band |n_y| < cos 80° ≈ 0.17 around the silhouette.
    assert not seen[normal_y > 0.05].any()
    assert seen[normal_y < -0.3].all()
    assert not seen[(normal_y > -0.1) & (normal_y < 0.1)].any()
    # Analytically: a point at angle θ from the axis (n_y = −cos θ) is seen at incidence α with
    # cos α = (10 cos θ − 1) / √(101 − 20 cos θ); the cap cos α > cos 80° holds (1 − cos θ*) / 2 of the area.
    c = np.linspace(0, 1, 100_001)
    cos_alpha = (10 * c - 1) / np.sqrt(101 - 20 * c)
    c_star = c[np.argmax(cos_alpha > np.cos(np.radians(V.MAX_INCIDENCE_DEG)))]
    frac = area[seen].sum() / area.sum()
    assert abs(frac - (1 - c_star) / 2) < 0.015, (frac, (1 - c_star) / 2)


def test_a_sphere_behind_another_is_hidden_where_the_front_one_covers_it():
    v1, f1 = icosphere(3)
    v2 = v1 + np.array([0.0, 3.0, 0.0])  # the same sphere, behind the first along the view axis
    v = np.concatenate([v1, v2])
    f = np.concatenate([f1, f1 + len(v1)])
    cam = V.Camera(eye=(0.0, -10.0, 0.0), target=(0.0, 0.0, 0.0), fov_deg=40.0, resolution=640)
    seen = V.visible_faces(v, f, cam)
    front, back = seen[: len(f1)], seen[len(f1):]
    assert front.sum() > 0.4 * len(f1)
    # Seen from 10 away, the back sphere (13 away) subtends less than the front one: fully hidden.
    assert back.sum() == 0
    # Moved sideways by 3 radii it is clear of the front one: every face it turns to the camera is seen.
    v[len(v1):, 0] += 3.0
    facing = V.facing(v, f, np.asarray(cam.eye))[len(f1):]
    seen = V.visible_faces(v, f, cam)[len(f1):]
    assert (seen & facing).sum() >= 0.97 * facing.sum()


def test_debris_under_the_share_is_dropped_and_pieces_are_counted():
    v, f = icosphere(3)
    cent = v[f].mean(axis=1)
    g_adj = M.face_adjacency(f, cent)
    areas = face_areas(v, f)
    big = cent[:, 2] > 0.3  # a cap
    speck = np.zeros(len(f), dtype=bool)
    speck[np.argmin(cent[:, 2])] = True  # one face at the other pole
    mask = big | speck
    assert V.count_pieces(g_adj, mask) == 2
    kept = V.drop_small_pieces(g_adj, areas, mask, 0.02)
    assert (kept == big).all()
    assert V.count_pieces(g_adj, kept) == 1


def test_azimuths_step_by_the_gap_and_a_camera_frames_the_body():
    rng = np.random.default_rng(0)
    az = V.view_azimuths(rng, 3, (90.0, 200.0))
    steps = np.degrees((np.diff(az) + 2 * np.pi) % (2 * np.pi))
    assert ((steps >= 90) & (steps <= 200)).all()
    v, f = icosphere(3)
    body = v * np.array([0.2, 0.15, 0.9]) + np.array([0.0, 0.0, 0.9])  # a tall ellipsoid on the floor
    cam = V.camera_around(body, az[0], rng)
    px, depth = cam.project(body)
    assert (depth > 0).all()
    assert ((px >= 0) & (px <= cam.resolution)).all()  # every vertex in the image
