"""Partial regions as face masks on the template, their unions, the left/right symmetry, augmentation.

A region is a boolean mask over the template's faces; it selects the same surface patch on every body.
The union of two regions is their OR. Generators (each aims at a target area fraction in 15–85 %):
geodesic region growing from a seed face, a plane cut, removal of body parts (by skinning weights),
and holes (geodesic disks removed). Every region is reduced to its largest edge-connected piece.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .bodies import Template, face_areas

AREA_RANGE = (0.15, 0.85)

BODY_PARTS: dict[str, tuple[str, ...]] = {
    "head": ("head", "neck"),
    "arm.L": ("clavicle", "shoulder01", "upperarm", "lowerarm", "wrist", "finger", "metacarpal"),
    "leg.L": ("upperleg", "lowerleg", "foot", "toe"),
    "torso": ("spine", "root", "pelvis"),
}


@dataclass
class Geometry:
    """Template quantities the generators need, computed once."""

    faces: np.ndarray
    areas: np.ndarray  # (F,)
    centroids: np.ndarray  # (F, 3)
    adj: sp.csr_matrix  # face adjacency (shared edge), weighted by centroid distance
    vertex_sym: np.ndarray  # (n,) left/right symmetric vertex
    face_sym: np.ndarray  # (F,) left/right symmetric face
    left: np.ndarray  # (F,) face centroid on the anatomical left (x > 0)
    right: np.ndarray  # (F,) x < 0 (faces on the plane x = 0 are neither)
    part: np.ndarray  # (F,) index into PART_NAMES of the face's dominant body part
    part_names: list[str]

    @property
    def total_area(self) -> float:
        return float(self.areas.sum())

    def area(self, mask: np.ndarray) -> float:
        return float(self.areas[mask].sum()) / self.total_area


def face_adjacency(faces: np.ndarray, centroids: np.ndarray) -> sp.csr_matrix:
    nf = len(faces)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e.sort(axis=1)
    fid = np.tile(np.arange(nf), 3)
    order = np.lexsort((e[:, 1], e[:, 0]))
    e, fid = e[order], fid[order]
    same = (e[1:] == e[:-1]).all(axis=1)
    a, b = fid[:-1][same], fid[1:][same]
    w = np.linalg.norm(centroids[a] - centroids[b], axis=1) + 1e-12
    m = sp.coo_matrix((w, (a, b)), shape=(nf, nf))
    return (m + m.T).tocsr()


def symmetry_map(rest: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Vertex and face maps of the mirror x → −x (anny's rest mesh is left/right symmetric), and the
    largest distance between a mirrored vertex and its image (0 for an exactly symmetric mesh).

    A face maps to the face on the mirrored vertices; where the quad was split along the other diagonal
    on the other side (a few dozen faces) there is none, and the face maps to the face whose centroid is
    nearest its mirrored centroid, made an involution by pairing such faces up."""
    flip = np.array([-1.0, 1.0, 1.0])
    dist, vsym = cKDTree(rest).query(rest * flip)
    key = {tuple(sorted(f)): i for i, f in enumerate(faces.tolist())}
    fsym = np.array([key.get(tuple(sorted(vsym[f])), -1) for f in faces.tolist()])
    miss = np.flatnonzero(fsym < 0)
    if len(miss):
        cent = rest[faces[miss]].mean(axis=1)
        _, j = cKDTree(cent).query(cent * flip)
        fsym[miss] = miss[j]
        bad = fsym[fsym] != np.arange(len(faces))
        fsym[bad] = np.flatnonzero(bad)  # unpaired leftovers map to themselves
    return vsym, fsym, float(dist.max())


def build_geometry(t: Template) -> Geometry:
    areas = face_areas(t.rest, t.faces)
    cent = t.rest[t.faces].mean(axis=1)
    vsym, fsym, _ = symmetry_map(t.rest, t.faces)
    names = []
    groups = []
    for part, prefixes in BODY_PARTS.items():
        sides = ("L", "R") if part.endswith(".L") else ("",)
        for side in sides:
            name = part[:-1] + side if side else part
            names.append(name)
            idx = [i for i, b in enumerate(t.bone_labels)
                   if b.startswith(prefixes) and (not side or b.endswith("." + side))
                   and not b.startswith("eye")]
            groups.append(idx)
    w = np.stack([t.bone_weights[:, g].sum(axis=1) for g in groups], axis=1)
    vpart = w.argmax(axis=1)
    fpart = np.array([np.bincount(vpart[f], minlength=len(names)).argmax() for f in t.faces])
    return Geometry(faces=t.faces, areas=areas, centroids=cent, adj=face_adjacency(t.faces, cent),
                    vertex_sym=vsym, face_sym=fsym, left=cent[:, 0] > 0, right=cent[:, 0] < 0, part=fpart, part_names=names)


def largest_piece(g: Geometry, mask: np.ndarray) -> np.ndarray:
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        return mask
    sub = g.adj[idx][:, idx]
    n, lab = sp.csgraph.connected_components(sub, directed=False)
    if n == 1:
        return mask
    best = np.bincount(lab, weights=g.areas[idx]).argmax()
    out = np.zeros_like(mask)
    out[idx[lab == best]] = True
    return out


def geodesic_order(g: Geometry, seeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Faces sorted by (dual-graph) geodesic distance from the seed faces, and those distances."""
    d = sp.csgraph.dijkstra(g.adj, indices=seeds, min_only=True)
    order = np.argsort(d)
    return order, d


def grow(g: Geometry, seed: int, frac: float) -> np.ndarray:
    """Geodesic region growing: the faces nearest the seed, until they hold `frac` of the area."""
    order, _ = geodesic_order(g, np.array([seed]))
    cum = np.cumsum(g.areas[order]) / g.total_area
    mask = np.zeros(len(g.areas), dtype=bool)
    mask[order[: int(np.searchsorted(cum, frac)) + 1]] = True
    return mask


def plane_cut(g: Geometry, normal: np.ndarray, frac: float) -> np.ndarray:
    """The faces on one side of a plane with the given normal, placed so they hold `frac` of the area."""
    h = g.centroids @ (normal / np.linalg.norm(normal))
    order = np.argsort(h)
    cum = np.cumsum(g.areas[order]) / g.total_area
    mask = np.zeros(len(g.areas), dtype=bool)
    mask[order[: int(np.searchsorted(cum, frac)) + 1]] = True
    return largest_piece(g, mask)


def remove_parts(g: Geometry, parts: list[str]) -> np.ndarray:
    drop = np.isin(g.part, [g.part_names.index(p) for p in parts])
    return largest_piece(g, ~drop)


def holes(g: Geometry, base: np.ndarray, seeds: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """`base` with geodesic disks (centre face, radius in metres) removed."""
    mask = base.copy()
    for s, r in zip(seeds, radii):
        _, d = geodesic_order(g, np.array([s]))
        mask &= d > r
    return largest_piece(g, mask)


def dilate(g: Geometry, mask: np.ndarray, radius: float) -> np.ndarray:
    """Faces within geodesic distance `radius` of the mask."""
    d = sp.csgraph.dijkstra(g.adj, indices=np.flatnonzero(mask), min_only=True, limit=radius)
    return np.isfinite(d)


def random_region(g: Geometry, rng: np.random.Generator) -> tuple[str, np.ndarray]:
    """One region from a random generator, with area in AREA_RANGE (retries until it is)."""
    while True:
        kind = rng.choice(["geodesic", "plane", "parts", "holes"], p=[0.4, 0.25, 0.15, 0.2])
        frac = rng.uniform(*AREA_RANGE)
        if kind == "geodesic":
            m = grow(g, int(rng.integers(len(g.areas))), frac)
        elif kind == "plane":
            m = plane_cut(g, rng.normal(size=3), frac)
        elif kind == "parts":
            k = int(rng.integers(1, 4))
            m = remove_parts(g, list(rng.choice(g.part_names, size=k, replace=False)))
        else:
            base = grow(g, int(rng.integers(len(g.areas))), rng.uniform(0.5, 1.0))
            n = int(rng.integers(1, 5))
            m = holes(g, base, rng.integers(len(g.areas), size=n), rng.uniform(0.05, 0.2, size=n))
        a = g.area(m)
        if AREA_RANGE[0] <= a <= AREA_RANGE[1]:
            return str(kind), m


def union(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a | b


def mirror(g: Geometry, mask: np.ndarray) -> np.ndarray:
    out = np.zeros_like(mask)
    out[g.face_sym[mask]] = True
    return out


def canonical_pair(g: Geometry, a: np.ndarray, b: np.ndarray,
                   mirror_b: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Remove the left/right ambiguity as the paper did: λ(B) = λ(mirror B), so of (A, B) and
    (A, mirror B) keep the one with the smaller union (the tie goes to the more left-sided union); then
    mirror both if the union lies mostly on the right (a mirrored pair has a mirrored, isospectral union).
    `mirror_b=False` skips the first step (scenario 1, whose union is by definition the whole body)."""
    if not mirror_b:
        u = a | b
        if g.areas[u & g.left].sum() < g.areas[u & g.right].sum():
            a, b = mirror(g, a), mirror(g, b)
        return a, b
    mb = mirror(g, b)
    ua, um = g.area(a | b), g.area(a | mb)
    left_a = g.areas[(a | b) & g.left].sum()
    left_m = g.areas[(a | mb) & g.left].sum()
    if um < ua - 1e-9 or (abs(um - ua) <= 1e-9 and left_m > left_a):
        b = mb
    u = a | b
    if g.areas[u & g.left].sum() < g.areas[u & g.right].sum():
        a, b = mirror(g, a), mirror(g, b)
    return a, b


def smooth(g: Geometry, mask: np.ndarray, basis: np.ndarray, mass: np.ndarray, tau: float) -> np.ndarray:
    """The paper's augmentation: project the mask's vertex indicator onto the first template
    eigenfunctions (M-orthonormal columns of `basis`), threshold at `tau`; a face is kept when all its
    vertices are. Returns the largest piece."""
    x = np.zeros(len(mass))
    x[g.faces[mask].ravel()] = 1.0
    xs = basis @ (basis.T @ (mass * x))
    vm = xs > tau
    return largest_piece(g, vm[g.faces].all(axis=1))


def iou(a: np.ndarray, b: np.ndarray, areas: np.ndarray) -> float:
    """Area-weighted intersection over union of two face masks."""
    return float(areas[a & b].sum() / max(areas[a | b].sum(), 1e-30))


def iou_matrix(masks: np.ndarray, areas: np.ndarray, others: np.ndarray | None = None) -> np.ndarray:
    """iou(masks[s], others[t], areas) for every row s of a (n, faces) boolean array and every row t
    of `others` (default: `masks` itself), as one product: |s ∩ t| = s·diag(w)·tᵀ and
    |s ∪ t| = |s| + |t| − |s ∩ t|."""
    a = masks.astype(np.float64)
    if others is None:
        inter = (a * areas) @ a.T
        size_a = size_b = np.diag(inter)
    else:
        b = others.astype(np.float64)
        inter = (a * areas) @ b.T
        size_a, size_b = a @ areas, b @ areas
    return inter / np.maximum(size_a[:, None] + size_b[None, :] - inter, 1e-30)


def with_mirrors(g: Geometry, masks: np.ndarray) -> np.ndarray:
    """The masks, then their mirror images (a mirrored region has the same spectrum)."""
    return np.concatenate([masks, np.stack([mirror(g, m) for m in masks])])


def unseen(candidates: np.ndarray, held_out: np.ndarray, areas: np.ndarray, limit: float = 0.7) -> np.ndarray:
    """Per candidate mask: whether its area-weighted IoU with every held-out mask is at most `limit`
    (TEST B's rule for a region never seen; pass the held-out masks through `with_mirrors`)."""
    return iou_matrix(candidates, areas, held_out).max(axis=1) <= limit
