"""Human bodies with one connectivity, from anny (NAVER; MakeHuman's CC0 assets), in metres.

`Template` is anny's mesh restricted to its body component (anny's mesh has four closed components: the
body, two eyes and the tongue; we keep the body, 13,348 vertices, closed, genus 0). Every body, of any
identity and pose, is the template's faces with other vertex positions, so a face mask on the template
selects the same region on every body.

Frame of anny's bodies: x lateral (anatomical left is +x), y front-to-back (the face looks to −y), z up.
Pose rotations are rotation vectors in anny's "local-ref" parameterization, whose axes are these world
axes in the rest pose; limits are written for the left side and mirrored (ry, rz negated) for the right.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

# (rx, ry, rz) ranges in radians for the left side; the right side mirrors them.
JOINT_LIMITS: dict[str, tuple[tuple[float, float], ...]] = {
    "upperarm01": ((-1.3, 0.5), (-1.1, 0.15), (-0.5, 0.5)),  # shoulder: flexion/extension, abduction, twist
    "lowerarm01": ((-1.3, 0.0), (-0.1, 0.1), (-0.2, 0.2)),  # elbow: flexion only (LBS creases past ~75°)
    "wrist": ((-0.6, 0.6), (-0.3, 0.3), (-0.3, 0.3)),
    "upperleg01": ((-1.2, 0.3), (-0.6, 0.1), (-0.4, 0.4)),  # hip
    "lowerleg01": ((0.0, 1.5), (-0.05, 0.05), (-0.05, 0.05)),  # knee: flexion only
}
CENTRAL_LIMITS: dict[str, tuple[tuple[float, float], ...]] = {
    "spine04": ((-0.25, 0.15), (-0.15, 0.15), (-0.25, 0.25)),
    "spine02": ((-0.25, 0.15), (-0.15, 0.15), (-0.25, 0.25)),
    "neck01": ((-0.4, 0.4), (-0.3, 0.3), (-0.6, 0.6)),
}

# Adult phenotype ranges (anny's age anchors: newborn -1/3, baby 0, child 1/3, young 2/3, old 1).
PHENOTYPE_RANGES: dict[str, tuple[float, float]] = {
    "gender": (0.0, 1.0),
    "age": (0.62, 1.0),
    "muscle": (0.1, 0.9),
    "weight": (0.1, 0.75),
    "height": (0.0, 1.0),
    "proportions": (0.0, 1.0),
}


def connected_components(n: int, faces: np.ndarray) -> np.ndarray:
    """Vertex labels of the connected components of a triangle mesh."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    g = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    return sp.csgraph.connected_components(g, directed=False)[1]


def face_areas(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)


def lumped_mass(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Per vertex a third of the area of every incident triangle (the lumped FEM mass), units²."""
    return np.bincount(f.ravel(), weights=np.repeat(face_areas(v, f) / 3.0, 3), minlength=len(v))


@dataclass
class Template:
    """The body component of anny's mesh: `faces` index `rest` (default phenotype, rest pose)."""

    keep: np.ndarray  # (n,) indices of anny's vertices that form the body
    faces: np.ndarray  # (F, 3) int32, indexing the kept vertices
    rest: np.ndarray  # (n, 3) float64
    bone_weights: np.ndarray  # (n, n_bones) dense skinning weights (for body-part masks)
    bone_labels: list[str]

    @property
    def n_faces(self) -> int:
        return len(self.faces)


def body_template(anny_faces: np.ndarray, anny_rest: np.ndarray, vbi: np.ndarray, vbw: np.ndarray,
                  bone_labels: list[str]) -> Template:
    """Keep the largest connected component of anny's mesh (the body)."""
    labels = connected_components(len(anny_rest), anny_faces)
    body = np.bincount(labels).argmax()
    keep = np.flatnonzero(labels == body)
    remap = -np.ones(len(anny_rest), dtype=np.int64)
    remap[keep] = np.arange(len(keep))
    fmask = labels[anny_faces[:, 0]] == body
    faces = remap[anny_faces[fmask]].astype(np.int32)
    w = np.zeros((len(keep), len(bone_labels)))
    np.add.at(w, (np.repeat(np.arange(len(keep)), vbi.shape[1]), vbi[keep].ravel()), vbw[keep].ravel())
    return Template(keep=keep, faces=faces, rest=anny_rest[keep], bone_weights=w, bone_labels=bone_labels)


class AnnyBodies:
    """anny through its public API: `bodies(phenotypes, poses)` → (B, n, 3) body vertices in metres.

    `world=True` loads anny with all of its phenotype parameters (`WORLD_RANGES`: the six above plus
    cup size, firmness and the three ethnic weights) and its body-shape local changes (`local_changes`
    of a phenotype dict: label → value in [−1, 1]); the mesh, and so the template, is the same."""

    def __init__(self, world: bool = False) -> None:
        import anny  # the first load builds anny's caches (about two minutes)
        import torch

        self.torch = torch
        self.world = world
        self.model = anny.Anny(phenotypes="all", local_changes="default") if world else anny.Anny()
        self.labels: list[str] = list(self.model.bone_labels)
        f = self.model.get_triangular_faces().cpu().numpy()
        rest = self.model()["vertices"][0].cpu().numpy()
        self.template = body_template(f, rest, self.model.vertex_bone_indices.cpu().numpy(),
                                      self.model.vertex_bone_weights.cpu().numpy(), self.labels)

    def bodies(self, phenotypes: list[dict[str, float]], poses: list[dict[str, np.ndarray]]) -> np.ndarray:
        """One body per (phenotype, pose); a pose maps bone labels to rotation vectors (3,)."""
        import roma

        torch = self.torch
        b = len(phenotypes)
        names = WORLD_RANGES if self.world else PHENOTYPE_RANGES
        pk = {k: torch.tensor([p[k] for p in phenotypes], dtype=torch.float64) for k in names}
        local = sorted({name for p in phenotypes for name in p.get("local_changes", {})})
        lk = {name: torch.tensor([p.get("local_changes", {}).get(name, 0.0) for p in phenotypes],
                                 dtype=torch.float64) for name in local} if local else None
        bones = sorted({name for pose in poses for name in pose})
        pose_t = {}
        for name in bones:
            rv = torch.tensor(np.stack([pose.get(name, np.zeros(3)) for pose in poses]), dtype=torch.float64)
            m = torch.eye(4, dtype=torch.float64).repeat(b, 1, 1)
            m[:, :3, :3] = roma.rotvec_to_rotmat(rv)
            pose_t[name] = m
        with torch.no_grad():
            out = self.model(pose_parameters=pose_t if pose_t else None, phenotype_kwargs=pk,
                             **({"local_changes_kwargs": lk} if lk else {}))
        return out["vertices"].cpu().numpy()[:, self.template.keep]


def sample_phenotype(rng: np.random.Generator) -> dict[str, float]:
    return {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in PHENOTYPE_RANGES.items()}


# anny's whole phenotype space for adults (age from late teens, anny's 0.5, to old, 1.0); the three
# ethnic weights are drawn from a flat Dirichlet (anny normalizes them).
WORLD_RANGES: dict[str, tuple[float, float]] = {
    "gender": (0.0, 1.0), "age": (0.5, 1.0), "muscle": (0.0, 1.0), "weight": (0.0, 1.0),
    "height": (0.0, 1.0), "proportions": (0.0, 1.0), "cupsize": (0.0, 1.0), "firmness": (0.0, 1.0),
    "african": (0.0, 1.0), "asian": (0.0, 1.0), "caucasian": (0.0, 1.0),
}
# Local changes that move the face's details (eyes, ears, nose, mouth, ...) barely touch a body's
# spectrum; the others (limbs, torso, hips, neck, head size, the measure-* ones) are drawn.
FACE_DETAIL_PREFIXES = ("l-eye", "r-eye", "eye", "l-ear", "r-ear", "mouth", "chin", "l-cheek", "r-cheek",
                        "eyebrows", "forehead", "nose")
LOCAL_CHANGE_SHARE = 0.25  # of the body local changes, each is active with this probability
# TEST C's region of shape space, never drawn for training: the tallest and heaviest (height + weight
# at least 1.45, the top 15 % of the flat prior on the square).
TEST_C_SIZE = 1.45


def body_local_changes(labels: list[str]) -> list[str]:
    return [name for name in labels if not name.startswith(FACE_DETAIL_PREFIXES)]


def in_test_c_region(phenotype: dict) -> bool:
    return phenotype["height"] + phenotype["weight"] >= TEST_C_SIZE


def sample_world_phenotype(rng: np.random.Generator, local_labels: list[str], test_c: bool) -> dict:
    """One identity over anny's whole space: every phenotype parameter, a random share of the body local
    changes (values uniform in [−1, 1]); inside TEST C's region when `test_c`, outside it otherwise
    (rejection: the region holds 15 % of the prior)."""
    while True:
        p: dict = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in WORLD_RANGES.items()}
        w = rng.dirichlet(np.ones(3))
        p.update(african=float(w[0]), asian=float(w[1]), caucasian=float(w[2]))
        if in_test_c_region(p) == test_c:
            break
    active = [name for name in local_labels if rng.random() < LOCAL_CHANGE_SHARE]
    p["local_changes"] = {name: float(rng.uniform(-1.0, 1.0)) for name in active}
    return p


def sample_pose(rng: np.random.Generator, scale: float = 1.0) -> dict[str, np.ndarray]:
    """Random joint rotations within the limits above (both sides independently)."""
    pose: dict[str, np.ndarray] = {}
    for joint, lim in JOINT_LIMITS.items():
        for side, sign in (("L", 1.0), ("R", -1.0)):
            r = np.array([rng.uniform(lo, hi) for lo, hi in lim]) * scale
            r[1:] *= sign
            pose[f"{joint}.{side}"] = r
    for joint, lim in CENTRAL_LIMITS.items():
        pose[joint] = np.array([rng.uniform(lo, hi) for lo, hi in lim]) * scale
    return pose


# ---------------------------------------------------------------------------------------------------
# Self-intersection: some edge of the mesh crosses a triangle it does not touch.


def _segment_hits_triangle(p0: np.ndarray, p1: np.ndarray, a: np.ndarray, b: np.ndarray,
                           c: np.ndarray) -> np.ndarray:
    """Möller–Trumbore for segments p0→p1 against triangles abc, vectorized over rows."""
    d = p1 - p0
    e1, e2 = b - a, c - a
    h = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(det) > 1e-18
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p0 - a
    u = inv * np.einsum("ij,ij->i", s, h)
    q = np.cross(s, e1)
    w = inv * np.einsum("ij,ij->i", d, q)
    t = inv * np.einsum("ij,ij->i", e2, q)
    eps = 1e-9
    return ok & (u > eps) & (w > eps) & (u + w < 1 - eps) & (t > eps) & (t < 1 - eps)


QUANTILES = [0.3, 0.6, 0.85, 0.95, 0.99]


class IntersectionChecker:
    """Counts edge–triangle crossings between non-incident elements of one connectivity."""

    def __init__(self, faces: np.ndarray) -> None:
        self.faces = faces
        e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
        self.edges = np.unique(e, axis=0)
        self.vertex_face = np.zeros(faces.max() + 1, dtype=np.int64)
        self.vertex_face[faces.ravel()] = np.repeat(np.arange(len(faces)), 3)


    def crossings(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(edge index, face index) of every crossing. Broad phase: bounding spheres, bucketed by
        radius so that a few large triangles do not widen every query."""
        f, e = self.faces, self.edges
        cent = v[f].mean(axis=1)
        frad = np.linalg.norm(v[f] - cent[:, None], axis=2).max(axis=1)
        mid = 0.5 * (v[e[:, 0]] + v[e[:, 1]])
        erad = 0.5 * np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
        fcls = np.digitize(frad, np.quantile(frad, QUANTILES))
        ecls = np.digitize(erad, np.quantile(erad, QUANTILES))
        eis, fis = [], []
        for ce in range(len(QUANTILES) + 1):
            ie = np.flatnonzero(ecls == ce)
            if len(ie) == 0:
                continue
            te = cKDTree(mid[ie])
            for cf in range(len(QUANTILES) + 1):
                jf = np.flatnonzero(fcls == cf)
                if len(jf) == 0:
                    continue
                tf = cKDTree(cent[jf])
                m = te.sparse_distance_matrix(tf, erad[ie].max() + frad[jf].max(), output_type="coo_matrix")
                eis.append(ie[m.row])
                fis.append(jf[m.col])
        ei, fi = np.concatenate(eis), np.concatenate(fis)
        fe, ee = f[fi], e[ei]
        keep = ~((fe == ee[:, :1]) | (fe == ee[:, 1:])).any(axis=1)
        ei, fi = ei[keep], fi[keep]
        # Cheap filter: the segment's ends lie strictly on opposite sides of the triangle's plane.
        a = v[f[:, 0]]
        n = np.cross(v[f[:, 1]] - a, v[f[:, 2]] - a)
        s0 = np.einsum("ij,ij->i", n[fi], v[e[ei, 0]] - a[fi])
        s1 = np.einsum("ij,ij->i", n[fi], v[e[ei, 1]] - a[fi])
        keep = s0 * s1 < 0
        ei, fi = ei[keep], fi[keep]
        hit = _segment_hits_triangle(v[e[ei, 0]], v[e[ei, 1]], v[f[fi, 0]], v[f[fi, 1]], v[f[fi, 2]])
        return ei[hit], fi[hit]

    def count(self, v: np.ndarray, part: np.ndarray | None = None) -> tuple[int, int]:
        """(all crossings, crossings between different body parts) given a per-face part label."""
        ei, fi = self.crossings(v)
        if part is None:
            return len(ei), 0
        # The part of an edge: the part of a face that contains its first vertex.
        cross = part[self.vertex_face[self.edges[ei, 0]]] != part[fi]
        return len(ei), int(cross.sum())


def pose_ok(checker: IntersectionChecker, v: np.ndarray, part: np.ndarray, base: tuple[int, int],
            slack: int = 15) -> bool:
    """No new crossing between body parts (a limb through the torso, one leg through the other), and at
    most `slack` new crossings within a part (the crease that linear-blend skinning folds at a bent joint)."""
    total, cross = checker.count(v, part)
    return cross <= base[1] and total <= base[0] + slack
