"""Virtual depth-camera views of a posed body: what a scanner sees from one place.

A view is the set of faces that face the camera and are front-most along its rays. `visible_faces`
rasterizes every face of the mesh into a z-buffer (a pinhole camera, square image, depth = distance
along the optical axis, linear in screen space within a face: faces span a few pixels, so the error of
not interpolating 1/z is far below a pixel's depth step) and keeps the faces that win at least one
pixel; a face smaller than a pixel, which covers no pixel centre, is kept when its centroid is within
`SUBPIXEL_DEPTH_TOLERANCE` of the depth at its pixel. Faces seen at more than `MAX_INCIDENCE_DEG` from
their normal are dropped: a depth sensor returns nothing at grazing angles.

A view's boundary is its silhouette plus the rims of occluded areas (an armpit, the inner thighs); it
may come in several pieces, and, as scanner software does, pieces under `MIN_PIECE_FRACTION` of the
view's area are dropped (`clean_view`, on the template's face adjacency, which every body shares).

Frame: anny's (x lateral, y front-to-back with the face looking to −y, z up), metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

MAX_INCIDENCE_DEG = 80.0
MIN_PIECE_FRACTION = 0.02
SUBPIXEL_DEPTH_TOLERANCE = 0.005  # metres
RESOLUTION = 384  # pixels per side: ~7 mm per pixel on a body 2.5 m away, about a consumer depth camera


@dataclass(frozen=True)
class Camera:
    """A pinhole camera at `eye` looking at `target` (metres), `up` roughly vertical, square image of
    `resolution` pixels spanning the vertical field of view `fov_deg`."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    fov_deg: float
    resolution: int = RESOLUTION
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(right, down, forward): orthonormal axes of the image and the optical axis."""
        eye, target = np.asarray(self.eye, float), np.asarray(self.target, float)
        fwd = target - eye
        fwd /= np.linalg.norm(fwd)
        right = np.cross(fwd, np.asarray(self.up, float))
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        return right, down, fwd

    def project(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (n, 2) (column, row; pixel centres at +0.5) and depth (n,) along the axis."""
        right, down, fwd = self.frame()
        rel = x - np.asarray(self.eye, float)
        depth = rel @ fwd
        f = 0.5 * self.resolution / np.tan(np.radians(self.fov_deg) / 2)
        safe = np.maximum(depth, 1e-9)
        px = np.stack([rel @ right, rel @ down], axis=1) * (f / safe)[:, None] + 0.5 * self.resolution
        return px, depth


def facing(v: np.ndarray, f: np.ndarray, eye: np.ndarray, max_incidence_deg: float = MAX_INCIDENCE_DEG) -> np.ndarray:
    """Faces whose outward normal (counter-clockwise winding) is within `max_incidence_deg` of the
    direction to the camera."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(b - a, c - a)
    to_eye = np.asarray(eye, float) - (a + b + c) / 3.0
    cos = np.einsum("ij,ij->i", n, to_eye) / np.maximum(np.linalg.norm(n, axis=1) * np.linalg.norm(to_eye, axis=1), 1e-30)
    return cos > np.cos(np.radians(max_incidence_deg))


def visible_faces(v: np.ndarray, f: np.ndarray, cam: Camera) -> np.ndarray:
    """Faces that are front-most at one pixel at least (z-buffer over every face), as a boolean mask."""
    px, depth = cam.project(v)
    r = cam.resolution
    p = px[f]  # (F, 3, 2)
    z = depth[f]  # (F, 3)
    lo = np.floor(p.min(axis=1) - 0.5).astype(np.int64) + 1  # first pixel whose centre may be inside
    hi = np.floor(p.max(axis=1) - 0.5).astype(np.int64)  # last one
    ahead = (z > 1e-6).all(axis=1)
    lo = np.clip(lo, 0, r - 1)
    hi = np.clip(hi, -1, r - 1)
    span = np.where(ahead[:, None], hi - lo + 1, 0)  # pixels per axis (0: none)
    # Barycentric coordinates of pixel centres q: q = p0 + s (p1 - p0) + t (p2 - p0).
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    buf = np.full(r * r, np.inf)
    hits_face: list[np.ndarray] = []
    hits_pix: list[np.ndarray] = []
    hits_z: list[np.ndarray] = []
    for dx in range(int(span[:, 0].max(initial=0))):
        for dy in range(int(span[:, 1].max(initial=0))):
            fi = np.flatnonzero(ok & (span[:, 0] > dx) & (span[:, 1] > dy))
            if len(fi) == 0:
                continue
            cx, cy = lo[fi, 0] + dx, lo[fi, 1] + dy
            qx, qy = cx + 0.5 - p[fi, 0, 0], cy + 0.5 - p[fi, 0, 1]
            s = (qx * e2[fi, 1] - qy * e2[fi, 0]) * inv[fi]
            t = (e1[fi, 0] * qy - e1[fi, 1] * qx) * inv[fi]
            inside = (s >= 0) & (t >= 0) & (s + t <= 1)
            fi, cx, cy, s, t = fi[inside], cx[inside], cy[inside], s[inside], t[inside]
            zi = z[fi, 0] + s * (z[fi, 1] - z[fi, 0]) + t * (z[fi, 2] - z[fi, 0])
            pix = cy * r + cx
            np.minimum.at(buf, pix, zi)
            hits_face.append(fi)
            hits_pix.append(pix)
            hits_z.append(zi)
    seen = np.zeros(len(f), dtype=bool)
    if hits_face:
        fi, pix, zi = np.concatenate(hits_face), np.concatenate(hits_pix), np.concatenate(hits_z)
        seen[fi[zi <= buf[pix]]] = True
    covered = np.zeros(len(f), dtype=bool)
    if hits_face:
        covered[fi] = True
    # Faces that cover no pixel centre: their centroid against the buffer.
    small = np.flatnonzero(~covered & ahead)
    if len(small):
        cen = p[small].mean(axis=1)
        cz = z[small].mean(axis=1)
        cx, cy = np.floor(cen[:, 0]).astype(np.int64), np.floor(cen[:, 1]).astype(np.int64)
        inside = (cx >= 0) & (cx < r) & (cy >= 0) & (cy < r)
        small, cx, cy, cz = small[inside], cx[inside], cy[inside], cz[inside]
        seen[small[cz <= buf[cy * r + cx] + SUBPIXEL_DEPTH_TOLERANCE]] = True
    return seen


def pieces(adj: sp.csr_matrix, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(faces of the mask, the edge-connected piece of each) on a face adjacency matrix."""
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        return idx, idx
    _, lab = sp.csgraph.connected_components(adj[idx][:, idx], directed=False)
    return idx, lab


def drop_small_pieces(adj: sp.csr_matrix, areas: np.ndarray, mask: np.ndarray,
                      min_fraction: float = MIN_PIECE_FRACTION) -> np.ndarray:
    """The mask without its pieces of less than `min_fraction` of its area (scanner debris)."""
    idx, lab = pieces(adj, mask)
    if len(idx) == 0:
        return mask
    piece_area = np.bincount(lab, weights=areas[idx])
    keep = piece_area >= min_fraction * piece_area.sum()
    out = np.zeros_like(mask)
    out[idx[keep[lab]]] = True
    return out


def count_pieces(adj: sp.csr_matrix, mask: np.ndarray) -> int:
    idx, lab = pieces(adj, mask)
    return int(lab.max()) + 1 if len(idx) else 0


def view_mask(v: np.ndarray, f: np.ndarray, cam: Camera, adj: sp.csr_matrix, areas: np.ndarray) -> np.ndarray:
    """What the camera sees of the body: visible, facing it, debris dropped."""
    return drop_small_pieces(adj, areas, visible_faces(v, f, cam) & facing(v, f, np.asarray(cam.eye)))


def camera_around(v: np.ndarray, azimuth: float, rng: np.random.Generator) -> Camera:
    """A camera at `azimuth` (radians, 0 = in front of the body, on −y) around the body's vertical axis,
    1.4–3.2 m from it, 0.4–2.1 m above the floor (the body's lowest point), aimed at a point between
    its hips and chest, with a field of view that frames the whole body (a small random margin)."""
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = 0.5 * (lo + hi)
    height = hi[2] - lo[2]
    dist = rng.uniform(1.4, 3.2)
    eye = np.array([centre[0] - dist * np.sin(azimuth), centre[1] - dist * np.cos(azimuth),
                    lo[2] + rng.uniform(0.4, 2.1)])
    target = np.array([centre[0], centre[1], lo[2] + height * rng.uniform(0.4, 0.65)])
    rel = v - eye
    fwd = (target - eye) / np.linalg.norm(target - eye)
    depth = rel @ fwd
    off_axis = np.linalg.norm(rel - depth[:, None] * fwd, axis=1) / np.maximum(depth, 1e-6)
    fov = 2 * np.degrees(np.arctan(off_axis.max())) * rng.uniform(1.02, 1.15)
    return Camera(eye=tuple(eye), target=tuple(target), fov_deg=float(min(fov, 120.0)))


def view_azimuths(rng: np.random.Generator, n: int, gap: tuple[float, float] = (90.0, 200.0)) -> np.ndarray:
    """`n` camera azimuths (radians): a random first one, each next one `gap` degrees (uniform) on from
    the one before, turning one way round the body."""
    steps = np.radians(rng.uniform(*gap, size=n - 1))
    return (rng.uniform(0, 2 * np.pi) + np.concatenate([[0.0], np.cumsum(steps)])) % (2 * np.pi)
