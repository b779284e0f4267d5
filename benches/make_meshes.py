#!/usr/bin/env python3
"""Generate the peer-benchmark meshes for benches/compare.py, deterministically.

Writes into benches/data/ (gitignored; about 70 MB):
    cap_7k.ply, cap_30k.ply, cap_120k.ply
        open bumpy, anisotropically scaled hemispheres (boundary = rim, for Dirichlet):
        jittered rings on the unit disk, Delaunay, conformal map onto the hemisphere,
        seeded Gaussian bumps. Irregular but well-shaped triangles (min angle > 12 deg everywhere).
    cap_1m.ply (only with --million; ~48 MB, ~15 s to generate)
        the same kind of cap with about a million vertices, for one-huge-mesh runs by hand.
    batch/b000.ply ... batch/b199.ply
        200 open meshes of ~5k vertices: even indices are bumpy caps (seeded bumps,
        anisotropy and grading), odd ones deformed open cylinders (jittered grid, random
        diagonals, modulated radius; boundary = the two end circles).
All files are binary little-endian PLY: vertex x, y, z as double, faces as
"property list uchar int vertex_indices", consistently oriented.

Run from the repository root:
    python benches/make_meshes.py [--out benches/data] [--batch 200] [--skip-large] [--million]
Needs numpy and scipy (benches/requirements.txt).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.spatial import Delaunay

REPO = Path(__file__).resolve().parents[1]
Array = np.ndarray

# a uniform cap of ring spacing h has about VERTS_PER_H2 / h^2 vertices (measured on this generator)
VERTS_PER_H2 = 1.0 * 2 * np.pi
LARGE = {"cap_7k": 7_000, "cap_30k": 30_000, "cap_120k": 120_000}


def disk_points(h_of_rho: Callable[[float], float], rng: np.random.Generator, jitter: float) -> Array:
    """Jittered concentric rings in the unit disk with local spacing h(rho); outer ring on |p| = 1."""
    radii = [0.0]
    while radii[-1] < 1.0:
        radii.append(radii[-1] + h_of_rho(radii[-1]))
    radii_arr = np.array(radii) / radii[-1]
    pts = [np.zeros((1, 2))]
    for i, rho in enumerate(radii_arr[1:], start=1):
        h = h_of_rho(rho)
        n = max(6, round(2 * np.pi * rho / h))
        t = rng.uniform(0, 2 * np.pi) + 2 * np.pi * (np.arange(n) + rng.uniform(-jitter, jitter, n)) / n
        r = np.ones(n) if i == len(radii_arr) - 1 else rho + rng.uniform(-jitter, jitter, n) * h
        pts.append(np.column_stack((r * np.cos(t), r * np.sin(t))))
    return np.vstack(pts)


def orient_up(p: Array, f: Array) -> Array:
    a, b, c = p[f[:, 0]], p[f[:, 1]], p[f[:, 2]]
    s = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    f = f.copy()
    f[s < 0] = f[s < 0][:, [0, 2, 1]]
    return f


def bumps(x: Array, rng: np.random.Generator, n: int, amp: float, width: float) -> Array:
    """Sum of n seeded Gaussian bumps on the unit sphere at unit vectors x (chunked for memory)."""
    c = rng.normal(size=(n, 3))
    c /= np.linalg.norm(c, axis=1, keepdims=True)
    a = rng.uniform(-amp, amp, n)
    out = np.empty(len(x))
    for s in range(0, len(x), 20_000):
        d2 = np.sum((x[s : s + 20_000, None, :] - c[None]) ** 2, axis=2)
        out[s : s + 20_000] = np.exp(-d2 / width**2) @ a
    return out


def bumpy_cap(n_target: int, seed: int, grading: float = 0.0) -> tuple[Array, Array]:
    """Open bumpy hemisphere of about n_target vertices; grading > 0 makes the rim coarser."""
    rng = np.random.default_rng(seed)
    h0 = np.sqrt(VERTS_PER_H2 / n_target) / (1 + 0.5 * grading)
    p = disk_points(lambda rho: h0 * (1 + grading * rho) * (1 + rho * rho) / 2, rng, 0.25)
    f = orient_up(p, Delaunay(p).simplices.astype(np.int64))
    r2 = np.sum(p * p, axis=1)
    x = np.column_stack((2 * p[:, 0], 2 * p[:, 1], 1 - r2)) / (1 + r2)[:, None]
    r = 1 + bumps(x, rng, n=int(rng.integers(5, 14)), amp=0.12, width=float(rng.uniform(0.3, 0.6)))
    scale = rng.uniform(0.7, 1.3, 3)
    return x * r[:, None] * scale, f


def open_cylinder(n_target: int, seed: int) -> tuple[Array, Array]:
    """Deformed open cylinder of about n_target vertices (boundary: the two end loops)."""
    rng = np.random.default_rng(seed)
    aspect = rng.uniform(0.3, 0.8)  # height / circumference
    nt = round(np.sqrt(n_target / aspect))
    nz = max(3, round(n_target / nt))
    it, iz = np.meshgrid(np.arange(nt), np.arange(nz), indexing="ij")
    jt = rng.uniform(-0.2, 0.2, it.shape)
    jz = rng.uniform(-0.2, 0.2, iz.shape)
    jz[:, [0, -1]] = 0.0
    t = 2 * np.pi * (it + jt) / nt
    h = 2 * np.pi / nt
    z = (iz + jz) * h
    ph = rng.uniform(0, 2 * np.pi, 4)
    r = 1 + 0.15 * np.sin(2 * t + ph[0]) * np.cos(z / z.max() * np.pi + ph[1]) + 0.1 * np.sin(3 * z / z.max() + ph[2])
    bend = 0.2 * np.sin(z / z.max() * np.pi + ph[3])
    v = np.column_stack(((r * np.cos(t) + bend).ravel(), (rng.uniform(0.9, 1.1) * r * np.sin(t)).ravel(), z.ravel()))
    diag = rng.integers(0, 2, size=(nt, nz - 1))
    i, j = np.meshgrid(np.arange(nt), np.arange(nz - 1), indexing="ij")
    a, b = i * nz + j, ((i + 1) % nt) * nz + j
    c, d = b + 1, a + 1
    f1 = np.where(diag[..., None], np.stack((a, b, c), -1), np.stack((a, b, d), -1)).reshape(-1, 3)
    f2 = np.where(diag[..., None], np.stack((a, c, d), -1), np.stack((b, c, d), -1)).reshape(-1, 3)
    return v, np.vstack((f1, f2)).astype(np.int64)


def write_ply(path: Path, v: Array, f: Array, comment: str) -> None:
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"comment {comment}\n"
        f"element vertex {len(v)}\nproperty double x\nproperty double y\nproperty double z\n"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    rec = np.zeros(len(f), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    rec["n"] = 3
    rec["i"] = f
    with path.open("wb") as out:
        out.write(header.encode("ascii"))
        out.write(np.ascontiguousarray(v, dtype="<f8").tobytes())
        out.write(rec.tobytes())


def check(v: Array, f: Array, name: str) -> None:
    d = np.vstack((f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]))
    if len(np.unique(d, axis=0)) != len(d):
        raise ValueError(f"{name}: inconsistent orientation")
    if len(np.unique(f)) != len(v):
        raise ValueError(f"{name}: unreferenced vertices")
    a = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    if a.min() < 1e-3 * a.mean():
        raise ValueError(f"{name}: near-degenerate face")


def main() -> int:
    ap = argparse.ArgumentParser(description="Generate benches/data meshes.")
    ap.add_argument("--out", type=Path, default=REPO / "benches" / "data")
    ap.add_argument("--batch", type=int, default=200, help="number of ~5k-vertex batch meshes")
    ap.add_argument("--batch-vertices", type=int, default=5000)
    ap.add_argument("--skip-large", action="store_true")
    ap.add_argument("--million", action="store_true", help="also write cap_1m.ply (about 10^6 vertices)")
    args = ap.parse_args()
    (args.out / "batch").mkdir(parents=True, exist_ok=True)
    if not args.skip_large:
        for seed, (name, n) in enumerate(LARGE.items(), start=100):
            v, f = bumpy_cap(n, seed)
            check(v, f, name)
            write_ply(args.out / f"{name}.ply", v, f, f"specunion benches bumpy_cap n={n} seed={seed}")
            print(f"{name}.ply: {len(v)} vertices, {len(f)} faces")
    if args.million:
        v, f = bumpy_cap(1_000_000, 7)
        check(v, f, "cap_1m")
        write_ply(args.out / "cap_1m.ply", v, f, "specunion benches bumpy_cap n=1000000 seed=7")
        print(f"cap_1m.ply: {len(v)} vertices, {len(f)} faces")
    counts = []
    for i in range(args.batch):
        if i % 2 == 0:
            v, f = bumpy_cap(args.batch_vertices, 1000 + i, grading=float(np.random.default_rng(i).uniform(0, 1.5)))
        else:
            v, f = open_cylinder(args.batch_vertices, 1000 + i)
        check(v, f, f"b{i:03d}")
        write_ply(args.out / "batch" / f"b{i:03d}.ply", v, f, f"specunion benches batch {i}")
        counts.append(len(v))
    if counts:
        print(f"batch: {len(counts)} meshes, {min(counts)}..{max(counts)} vertices (mean {np.mean(counts):.0f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
