"""Mask and union logic on a synthetic, exactly left/right-symmetric surface (a subdivided icosahedron)."""

import numpy as np
import pytest

from specunion_train import masks as M
from specunion_train.bodies import Template, face_areas
from specunion_train.data import remesh
from specunion_train.spectra import submesh


def icosphere(levels: int = 3) -> tuple[np.ndarray, np.ndarray]:
    p = (1 + 5 ** 0.5) / 2
    v = [(-1, p, 0), (1, p, 0), (-1, -p, 0), (1, -p, 0), (0, -1, p), (0, 1, p), (0, -1, -p), (0, 1, -p),
         (p, 0, -1), (p, 0, 1), (-p, 0, -1), (-p, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
         (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11),
         (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    verts = [np.array(x, float) / np.linalg.norm(x) for x in v]
    faces = list(f)
    for _ in range(levels):
        cache: dict = {}

        def mid(i, j):
            key = (min(i, j), max(i, j))
            if key not in cache:
                m = verts[i] + verts[j]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return np.array(verts), np.array(faces, dtype=np.int32)


@pytest.fixture(scope="module")
def geom() -> M.Geometry:
    v, f = icosphere()
    labels = ["head", "upperarm.L", "upperarm.R", "upperleg.L", "upperleg.R", "spine01"]
    w = np.zeros((len(v), len(labels)))
    part = np.where(v[:, 2] > 0.6, 0, np.where(v[:, 2] < -0.5, np.where(v[:, 0] > 0, 3, 4),
                                               np.where(v[:, 0] > 0.7, 1, np.where(v[:, 0] < -0.7, 2, 5))))
    w[np.arange(len(v)), part] = 1.0
    t = Template(keep=np.arange(len(v)), faces=f, rest=v, bone_weights=w, bone_labels=labels)
    return M.build_geometry(t)


def test_symmetry_map_is_an_involution(geom):
    v = geom.centroids
    _, _, resid = M.symmetry_map(*icosphere())
    assert resid < 1e-12
    assert (geom.vertex_sym[geom.vertex_sym] == np.arange(len(geom.vertex_sym))).all()
    assert (geom.face_sym[geom.face_sym] == np.arange(len(geom.face_sym))).all()
    # It really is the mirror x → −x.
    np.testing.assert_allclose(v[geom.face_sym], v * [-1, 1, 1], atol=1e-12)
    rng = np.random.default_rng(0)
    _, m = M.random_region(geom, rng)
    assert (M.mirror(geom, M.mirror(geom, m)) == m).all()
    assert abs(geom.area(M.mirror(geom, m)) - geom.area(m)) < 1e-12


def test_union_is_or_and_canonical_pair(geom):
    rng = np.random.default_rng(1)
    for _ in range(10):
        _, a = M.random_region(geom, rng)
        _, b = M.random_region(geom, rng)
        u = M.union(a, b)
        assert (u == (a | b)).all()
        assert abs(geom.area(u) - (geom.area(a) + geom.area(b) - geom.area(a & b))) < 1e-12
        ca, cb = M.canonical_pair(geom, a, b)
        # The minimum-union rule: no mirror of the second part gives a smaller union...
        assert geom.area(ca | cb) <= geom.area(ca | M.mirror(geom, cb)) + 1e-12
        # ...and the union is on the left at least as much as on the right.
        cu = ca | cb
        assert geom.areas[cu & geom.left].sum() >= geom.areas[cu & geom.right].sum() - 1e-12
        # The parts are the inputs or their mirrors (isospectral), never something else.
        assert (ca == a).all() or (ca == M.mirror(geom, a)).all()


def test_generators_respect_the_area_range_and_connectivity(geom):
    rng = np.random.default_rng(2)
    for _ in range(20):
        kind, m = M.random_region(geom, rng)
        assert M.AREA_RANGE[0] <= geom.area(m) <= M.AREA_RANGE[1], kind
        assert (M.largest_piece(geom, m) == m).all(), kind


def test_remeshing_keeps_the_area_within_two_percent(geom):
    v, f = icosphere(4)
    cent = v[f].mean(axis=1)
    for mask in (cent[:, 2] > 0.2, cent[:, 0] < 0.5):
        pv, pf = submesh(v, f, mask)
        rv, rf = remesh(pv, pf, 0.7)
        assert 0.6 * len(pv) < len(rv) < 0.8 * len(pv)
        a0, a1 = face_areas(pv, pf).sum(), face_areas(rv, rf).sum()
        assert abs(a1 / a0 - 1) < 0.02, (a0, a1)


def test_a_region_mirroring_a_held_out_one_is_not_unseen(geom):
    # A plane cut on one side (x > 0.3): its mirror (x < −0.3) overlaps it nowhere, yet has the same
    # spectrum, so a held-out region hides its mirror image too; a disjoint region is unseen.
    x = geom.centroids[:, 0]
    right, left, top = x > 0.3, x < -0.3, geom.centroids[:, 2] > 0.5
    assert M.iou(right, left, geom.areas) == 0.0
    held = M.with_mirrors(geom, right[None])
    assert M.unseen(np.stack([right, left, top & (np.abs(x) < 0.2)]), held, geom.areas).tolist() == [
        False, False, True]
    # Without the mirrors the left cut would pass.
    assert M.unseen(left[None], right[None], geom.areas).tolist() == [True]


def test_extra_types_fill_union_area_bins_unseen_and_reproducibly(geom):
    from dataclasses import replace

    from specunion_train.data import DataConfig, PairType, make_extra_types

    x = geom.centroids[:, 0]
    held = PairType(2, "plane", "plane", x > 0.3, x > 0.5)
    cfg = replace(DataConfig(), n_extra_types=300, extra_area_bins=(0.2, 0.5, 0.9), extra_per_bin=6, jobs=2)
    kept = make_extra_types(cfg, geom, [held])
    areas = np.array([geom.area(t.u) for t in kept])
    counts = np.histogram(areas, bins=cfg.extra_area_bins)[0]
    assert len(kept) == counts.sum() and (counts <= 6).all() and counts.sum() >= 6, counts
    assert all(t.scenario == 2 for t in kept)
    assert M.unseen(np.stack([t.u for t in kept]), M.with_mirrors(geom, held.u[None]), geom.areas).all()
    # The same seed gives the same types, whatever the number of worker processes.
    again = make_extra_types(replace(cfg, jobs=1), geom, [held])
    assert len(again) == len(kept) and all((p.u == q.u).all() for p, q in zip(again, kept))


def test_fresh_closed_types_cover_the_body_and_avoid_held_out_ones(geom):
    from specunion_train.closed_pairs import fresh_types

    everything = fresh_types(geom, 12, seed=3, held_out=[], max_iou=0.9)
    assert len(everything) == 12 and all(t.scenario == 1 and t.u.all() for t in everything)
    # Held out: two of the same stream's types; they and anything as close are left out.
    kept = fresh_types(geom, 12, seed=3, held_out=everything[:2], max_iou=0.9)
    assert 0 < len(kept) <= 10
    ious = M.iou_matrix(np.stack([t.a for t in kept]), geom.areas, np.stack([t.a for t in everything[:2]]))
    iou_b = M.iou_matrix(np.stack([t.b for t in kept]), geom.areas, np.stack([t.b for t in everything[:2]]))
    assert (np.minimum(ious, iou_b) < 0.9).all()
