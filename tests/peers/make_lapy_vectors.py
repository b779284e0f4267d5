#!/usr/bin/env python3
"""Peer-computed Laplace–Beltrami test vectors for specunion, made with LaPy.

What it does
    1. Generates six small, seeded, consistently oriented triangle meshes and writes
       them to ``tests/data/peer/*.off`` (ASCII OFF, coordinates printed with %.17g so
       a reader gets back exactly the doubles used here):
         disk.off            unit disk, irregular rings + Delaunay (Dirichlet: j_mn^2)
         icosphere.off       closed unit sphere, icosahedron subdivided 3 times
         hemisphere.off      unit hemisphere, equator open, irregular (Dirichlet: l(l+1), l+m odd)
         bumpy_cap.off       open, non-symmetric, bumpy hemisphere with graded (non-uniform) triangles
         bumpy_torus.off     closed genus-1 non-symmetric bumpy torus, jittered grid, random diagonals
         two_components.off  disk of radius 0.5 and, apart from it, a closed sphere of radius 0.3
    2. For each mesh builds LaPy's FEM matrices (``lapy.Solver(TriaMesh, lump=...)``;
       attributes ``solver.stiffness`` = A and ``solver.mass`` = B, both scipy CSC), checks
       them against an independent numpy cotangent / mass assembly (to 1e-12 relative), and
       solves A x = lambda B x densely with ``scipy.linalg.eigh`` for the 30 smallest
       eigenvalues: Neumann (full matrices) and Dirichlet (rows/columns of the boundary
       vertices removed; boundary = vertices on an edge used by exactly one face, found
       here from the faces), each with lumped and consistent mass. A shift-invert
       ``eigsh`` run (sigma=-0.01, tol=1e-14) cross-checks the dense values.
    3. Writes ``tests/data/peer/lapy_vectors.json`` and prints the first eigenvalues next
       to the analytic ones where they exist.

Conventions (as specunion's DESIGN.md §1): A is positive semi-definite,
A_ij = -1/2 (cot a + cot b), A_ii = -sum_j A_ij; lumped B_ii = area of incident faces / 3;
consistent B = area/6 on the diagonal, area/12 off it, per face; eigenvalues in file
units^-2, not normalized. LaPy 1.7.0 uses exactly these conventions (no sign or scale
conversion is needed; asserted below). A closed mesh has no boundary, so its Dirichlet
spectra equal its Neumann ones. Its first value is exactly 0 for the discrete operator too (the
constant vector is in the null space of A); the dense solver returns |lambda| ~ 1e-13 there,
so values with |lambda| < 1e-9 are written as 0.0. All other values are the dense solver's,
accurate to ~1e-12 relative (dense and shift-invert eigsh agree to < 1e-12 where ARPACK finds
every copy of each multiple eigenvalue; it does not always, see the notes printed).
Suggested tolerance for a Rust test: |got - want| <= 1e-9 * max(1, |want|).

Versions used to produce the committed vectors: Python 3.11.7, lapy 1.7.0, numpy 2.4.6,
scipy 1.17.1 (recorded in the JSON as well).

Run from the repository root:
    pip install -r benches/requirements.txt     # or: pip install lapy==1.7.0 scipy numpy
    python tests/peers/make_lapy_vectors.py [--out tests/data/peer] [-k 30]
Deterministic: the same versions give byte-identical outputs.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import lapy
import numpy as np
import scipy
import scipy.linalg
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh
from scipy.spatial import Delaunay

REPO = Path(__file__).resolve().parents[2]
Array = np.ndarray
ZERO = 1e-9  # |lambda| below this is written as exactly 0 (the constant mode of a closed component)


@dataclass
class Mesh:
    name: str
    description: str
    v: Array  # (n, 3) float64
    f: Array  # (m, 3) int64
    analytic_dirichlet: list[float] | None = None
    analytic_neumann: list[float] | None = None


# --------------------------------------------------------------------------- geometry


def orient_planar_up(v2: Array, f: Array) -> Array:
    """Flip faces of a planar triangulation so that all have positive signed area."""
    a, b, c = v2[f[:, 0]], v2[f[:, 1]], v2[f[:, 2]]
    s = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    f = f.copy()
    f[s < 0] = f[s < 0][:, [0, 2, 1]]
    return f


def disk_points(h_of_rho: Callable[[float], float], rng: np.random.Generator, jitter: float) -> Array:
    """Points of the unit disk on jittered concentric rings with local spacing h(rho).

    The outermost ring lies exactly on the unit circle (angular jitter only).
    """
    radii = [0.0]
    while radii[-1] < 1.0:
        radii.append(radii[-1] + h_of_rho(radii[-1]))
    radii_arr = np.array(radii) / radii[-1]
    pts = [np.zeros((1, 2))]
    for i, rho in enumerate(radii_arr[1:], start=1):
        h = h_of_rho(rho)
        n = max(6, round(2 * np.pi * rho / h))
        t = rng.uniform(0, 2 * np.pi) + 2 * np.pi * np.arange(n) / n
        t = t + rng.uniform(-jitter, jitter, n) * 2 * np.pi / n
        last = i == len(radii_arr) - 1
        r = np.ones(n) if last else rho + rng.uniform(-jitter, jitter, n) * h
        pts.append(np.column_stack((r * np.cos(t), r * np.sin(t))))
    return np.vstack(pts)


def delaunay_disk(h_of_rho: Callable[[float], float], seed: int, jitter: float = 0.25) -> tuple[Array, Array]:
    rng = np.random.default_rng(seed)
    p = disk_points(h_of_rho, rng, jitter)
    f = Delaunay(p).simplices.astype(np.int64)
    return p, orient_planar_up(p, f)


def icosphere(subdivisions: int) -> tuple[Array, Array]:
    """Unit icosphere: icosahedron, each face split into 4, vertices projected to the sphere."""
    g = (1 + 5**0.5) / 2
    v = np.array(
        [[-1, g, 0], [1, g, 0], [-1, -g, 0], [1, -g, 0], [0, -1, g], [0, 1, g],
         [0, -1, -g], [0, 1, -g], [g, 0, -1], [g, 0, 1], [-g, 0, -1], [-g, 0, 1]], dtype=float)
    f = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int64)
    verts = list(v / np.linalg.norm(v, axis=1, keepdims=True))
    for _ in range(subdivisions):
        mid: dict[tuple[int, int], int] = {}

        def midpoint(i: int, j: int, mid: dict[tuple[int, int], int] = mid) -> int:
            key = (min(i, j), max(i, j))
            if key not in mid:
                m = verts[i] + verts[j]
                verts.append(m / np.linalg.norm(m))
                mid[key] = len(verts) - 1
            return mid[key]

        nf = []
        for a, b, c in f:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            nf += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        f = np.array(nf, dtype=np.int64)
    return np.array(verts), f


def inverse_stereographic(p: Array) -> Array:
    """Unit disk -> upper unit hemisphere, conformal (unit circle -> equator, z = 0 exactly)."""
    r2 = np.sum(p * p, axis=1)
    d = 1 + r2
    return np.column_stack((2 * p[:, 0] / d, 2 * p[:, 1] / d, (1 - r2) / d))


def gaussian_bumps(x: Array, rng: np.random.Generator, n: int, amp: float, width: float) -> Array:
    """Sum of n seeded Gaussian bumps on the unit sphere evaluated at unit vectors x."""
    c = rng.normal(size=(n, 3))
    c /= np.linalg.norm(c, axis=1, keepdims=True)
    a = rng.uniform(-amp, amp, n)
    d2 = np.sum((x[:, None, :] - c[None, :, :]) ** 2, axis=2)
    return np.exp(-d2 / width**2) @ a


def make_disk() -> Mesh:
    p, f = delaunay_disk(lambda rho: 1 / 20, seed=1)
    v = np.column_stack((p, np.zeros(len(p))))
    an = [5.783185962946784, 14.681970642123893, 14.681970642123893, 26.374616427163390,
          26.374616427163390, 30.471262343662087, 40.706465818200320, 40.706465818200320]
    return Mesh("disk", "unit disk, z=0, jittered rings + Delaunay, h~0.05", v, f, an, None)


def make_icosphere() -> Mesh:
    v, f = icosphere(3)
    an = [0.0] + [2.0] * 3 + [6.0] * 5 + [12.0] * 7
    return Mesh("icosphere", "closed unit icosphere, 3 subdivisions", v, f, an, an)


def make_hemisphere() -> Mesh:
    # sphere spacing 0.07 everywhere; the stereographic map scales lengths by 2/(1+rho^2)
    p, f = delaunay_disk(lambda rho: 0.07 * (1 + rho * rho) / 2, seed=2)
    an = [2.0] + [6.0] * 2 + [12.0] * 3 + [20.0] * 4
    an_n = [0.0] + [2.0] * 2 + [6.0] * 3 + [12.0] * 4
    return Mesh("hemisphere", "unit hemisphere z>=0, boundary = equator, irregular", inverse_stereographic(p), f, an, an_n)


def make_bumpy_cap() -> Mesh:
    # graded spacing on the sphere: 0.035 at the pole to 0.11 at the rim
    p, f = delaunay_disk(lambda rho: (0.035 + 0.075 * rho) * (1 + rho * rho) / 2, seed=3, jitter=0.3)
    x = inverse_stereographic(p)
    rng = np.random.default_rng(33)
    r = 1 + gaussian_bumps(x, rng, n=9, amp=0.12, width=0.45)
    v = x * r[:, None] * np.array([1.25, 0.9, 0.75])
    return Mesh("bumpy_cap", "open bumpy anisotropic hemisphere, graded non-uniform triangles", v, f)


def make_bumpy_torus() -> Mesh:
    rng = np.random.default_rng(4)
    nu, nv = 44, 18
    uu, vv = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    u = 2 * np.pi * (uu + rng.uniform(-0.25, 0.25, uu.shape)) / nu
    w = 2 * np.pi * (vv + rng.uniform(-0.25, 0.25, vv.shape)) / nv
    rr = 0.38 * (1 + 0.18 * np.sin(3 * u + 0.7) * np.cos(2 * w - 0.3) + 0.1 * np.cos(u - 1.1))
    rbig = 1.0 + 0.15 * np.cos(2 * u + 0.4)
    v = np.column_stack(
        (((rbig + rr * np.cos(w)) * np.cos(u)).ravel(),
         (1.1 * (rbig + rr * np.cos(w)) * np.sin(u)).ravel(),
         (rr * np.sin(w) + 0.12 * np.sin(u)).ravel()))
    faces = []
    diag = rng.integers(0, 2, size=(nu, nv))
    for i in range(nu):
        for j in range(nv):
            i1, j1 = (i + 1) % nu, (j + 1) % nv
            a, b, c, d = i * nv + j, i1 * nv + j, i1 * nv + j1, i * nv + j1
            faces += [[a, b, c], [a, c, d]] if diag[i, j] else [[a, b, d], [b, c, d]]
    f = np.array(faces, dtype=np.int64)
    if signed_volume(v, f) < 0:
        f = f[:, [0, 2, 1]]
    return Mesh("bumpy_torus", "closed genus-1 bumpy torus, jittered grid, random diagonals", v, f)


def make_two_components() -> Mesh:
    p, fd = delaunay_disk(lambda rho: 1 / 20, seed=5)
    vd = np.column_stack((0.5 * p, np.zeros(len(p))))
    vs, fs = icosphere(2)
    vs = 0.3 * vs + np.array([1.5, 0.0, 0.0])
    v = np.vstack((vd, vs))
    f = np.vstack((fd, fs + len(vd)))
    j2 = [5.783185962946784, 14.681970642123893, 14.681970642123893, 26.374616427163390,
          26.374616427163390, 30.471262343662087]
    sph = [0.0] + [2.0] * 3 + [6.0] * 5
    an = sorted([x / 0.25 for x in j2] + [x / 0.09 for x in sph])[:8]
    return Mesh("two_components", "disk r=0.5 (z=0) + separate closed sphere r=0.3 at x=1.5", v, f, an, None)


# --------------------------------------------------------------------------- mesh checks


def signed_volume(v: Array, f: Array) -> float:
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.sum(np.einsum("ij,ij->i", a, np.cross(b, c))) / 6)


def face_areas(v: Array, f: Array) -> Array:
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def boundary_vertices(f: Array) -> Array:
    """Sorted indices of vertices on an edge used by exactly one face."""
    e = np.sort(np.vstack((f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]])), axis=1)
    ue, cnt = np.unique(e, axis=0, return_counts=True)
    if np.any(cnt > 2):
        raise ValueError("non-manifold edge")
    return np.unique(ue[cnt == 1])


def check_mesh(m: Mesh) -> None:
    """Refuse meshes the peer file should not contain: unused vertices, slivers, bad orientation."""
    n = len(m.v)
    if set(np.unique(m.f)) != set(range(n)):
        raise ValueError(f"{m.name}: unreferenced vertices")
    d = np.vstack((m.f[:, [0, 1]], m.f[:, [1, 2]], m.f[:, [2, 0]]))
    if len(np.unique(d, axis=0)) != len(d):
        raise ValueError(f"{m.name}: inconsistent orientation (a directed edge is used twice)")
    if not lapy.TriaMesh(m.v, m.f).is_oriented():
        raise ValueError(f"{m.name}: LaPy says not oriented")
    ar = face_areas(m.v, m.f)
    if ar.min() < 1e-3 * ar.mean():
        raise ValueError(f"{m.name}: near-degenerate face")


def min_angle_deg(v: Array, f: Array) -> float:
    ang = []
    for i in range(3):
        a, b, c = v[f[:, i]], v[f[:, (i + 1) % 3]], v[f[:, (i + 2) % 3]]
        x, y = b - a, c - a
        cosv = np.einsum("ij,ij->i", x, y) / np.linalg.norm(x, axis=1) / np.linalg.norm(y, axis=1)
        ang.append(np.degrees(np.arccos(np.clip(cosv, -1, 1))))
    return float(np.min(ang))


def components(n: int, f: Array) -> int:
    from scipy.sparse.csgraph import connected_components

    i = np.concatenate((f[:, 0], f[:, 1], f[:, 2]))
    j = np.concatenate((f[:, 1], f[:, 2], f[:, 0]))
    g = sp.coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    return int(connected_components(g, directed=False)[0])


# --------------------------------------------------------------------------- FEM


def own_matrices(v: Array, f: Array) -> tuple[sp.csc_matrix, sp.csc_matrix, sp.csc_matrix]:
    """Independent assembly: cotangent stiffness, lumped mass, consistent mass."""
    n = len(v)
    rows, cols, vals = [], [], []
    for k in range(3):  # angle at vertex k is opposite edge (i, j)
        i, j, o = f[:, (k + 1) % 3], f[:, (k + 2) % 3], f[:, k]
        x, y = v[i] - v[o], v[j] - v[o]
        cot = np.einsum("ij,ij->i", x, y) / np.linalg.norm(np.cross(x, y), axis=1)
        rows += [i, j]
        cols += [j, i]
        vals += [-0.5 * cot, -0.5 * cot]
    off = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsc()
    s = (off - sp.diags(np.asarray(off.sum(axis=1)).ravel())).tocsc()
    ar = face_areas(v, f)
    ml = sp.diags(np.bincount(f.ravel(), weights=np.repeat(ar / 3, 3), minlength=n)).tocsc()
    r, c = np.meshgrid(np.arange(3), np.arange(3), indexing="ij")
    ii, jj = f[:, r.ravel()].ravel(), f[:, c.ravel()].ravel()
    w = np.where(r.ravel() == c.ravel(), 1 / 6, 1 / 12)
    mc = sp.coo_matrix(((ar[:, None] * w[None, :]).ravel(), (ii, jj)), shape=(n, n)).tocsc()
    return s, ml, mc


def max_rel_diff(a: sp.spmatrix, b: sp.spmatrix) -> float:
    d = abs(a - b).max()
    return float(d / max(abs(a).max(), abs(b).max()))


def lapy_matrices(m: Mesh) -> dict[str, sp.csc_matrix]:
    """LaPy's A (stiffness) and B (mass), checked against the own assembly."""
    tria = lapy.TriaMesh(m.v, m.f)
    lump = lapy.Solver(tria, lump=True)
    cons = lapy.Solver(tria, lump=False)
    s, ml, mc = own_matrices(m.v, m.f)
    checks = {
        "stiffness": max_rel_diff(lump.stiffness, s),
        "stiffness(lump=False)": max_rel_diff(cons.stiffness, s),
        "mass lumped": max_rel_diff(lump.mass, ml),
        "mass consistent": max_rel_diff(cons.mass, mc),
    }
    for what, d in checks.items():
        if d > 1e-12:
            raise AssertionError(f"{m.name}: LaPy {what} differs from the recipe by {d:.3g} (relative)")
    return {"S": lump.stiffness.tocsc(), "lumped": lump.mass.tocsc(), "consistent": cons.mass.tocsc()}


def smallest_dense(a: sp.spmatrix, b: sp.spmatrix, k: int) -> Array:
    n = a.shape[0]
    k = min(k, n)
    return scipy.linalg.eigh(a.toarray(), b.toarray(), subset_by_index=[0, k - 1], eigvals_only=True)


def smallest_sparse(a: sp.spmatrix, b: sp.spmatrix, k: int) -> Array:
    k = min(k, a.shape[0] - 1)
    v0 = np.random.default_rng(0).uniform(-1, 1, a.shape[0])
    w = eigsh(a.tocsc(), k, M=b.tocsc(), sigma=-0.01, which="LM", tol=1e-14, v0=v0, return_eigenvectors=False)
    return np.sort(w)


def spectra(mats: dict[str, sp.csc_matrix], interior: Array, k: int) -> tuple[dict[str, list[float]], float, list[str]]:
    """Four spectra (dense, exact); the worst dense-vs-eigsh relative disagreement on |lambda| > 1e-8
    and notes where eigsh (ARPACK) disagrees by more than 1e-9, e.g. by missing a copy of a multiple
    eigenvalue. The dense values are the reference either way."""
    out: dict[str, list[float]] = {}
    worst = 0.0
    notes: list[str] = []
    for bc in ("dirichlet", "neumann"):
        for mass in ("lumped", "consistent"):
            a, b = mats["S"], mats[mass]
            if bc == "dirichlet":
                a, b = a[interior][:, interior], b[interior][:, interior]
            dense = smallest_dense(a, b, k)
            dense[np.abs(dense) < ZERO] = 0.0  # the exact discrete value; dense noise is ~1e-13
            sparse = smallest_sparse(a, b, k)
            ref = dense[: len(sparse)]
            rel = np.where(np.abs(ref) > 1e-8, np.abs(sparse - ref) / np.maximum(np.abs(ref), 1e-300), 0.0)
            bad = np.flatnonzero(rel > 1e-9)
            if len(bad):
                i = int(bad[0])
                notes.append(f"{bc}/{mass}: eigsh differs from index {i} on (dense {ref[i]:.6f}, eigsh {sparse[i]:.6f})")
                rel = rel[:i]
            worst = max(worst, float(rel.max(initial=0.0)))
            out[f"{bc}/{mass}"] = [float(x) for x in dense]
    return out, worst, notes


# --------------------------------------------------------------------------- output


def write_off(path: Path, v: Array, f: Array) -> None:
    lines = ["OFF", f"{len(v)} {len(f)} 0"]
    lines += [f"{x:.17g} {y:.17g} {z:.17g}" for x, y, z in v]
    lines += [f"3 {a} {b} {c}" for a, b, c in f]
    path.write_text("\n".join(lines) + "\n")


def read_off(path: Path) -> tuple[Array, Array]:
    tok = path.read_text().split()
    nv, nf = int(tok[1]), int(tok[2])
    v = np.array(tok[4 : 4 + 3 * nv], dtype=float).reshape(nv, 3)
    f = np.array(tok[4 + 3 * nv :], dtype=np.int64).reshape(nf, 4)[:, 1:]
    return v, f


def show(m: Mesh, spec: dict[str, list[float]]) -> None:
    for bc, an in (("dirichlet", m.analytic_dirichlet), ("neumann", m.analytic_neumann)):
        if an is None:
            continue
        got = spec[f"{bc}/lumped"][: len(an)]
        gotc = spec[f"{bc}/consistent"][: len(an)]
        print(f"  {bc:9s} analytic  " + " ".join(f"{x:8.4f}" for x in an))
        print(f"  {bc:9s} lumped    " + " ".join(f"{x:8.4f}" for x in got))
        print(f"  {bc:9s} consistent" + " ".join(f"{x:8.4f}" for x in gotc))
    if m.analytic_dirichlet is None and m.analytic_neumann is None:
        for key in ("dirichlet/lumped", "neumann/lumped"):
            print(f"  {key:20s}" + " ".join(f"{x:8.4f}" for x in spec[key][:8]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=REPO / "tests" / "data" / "peer")
    ap.add_argument("-k", type=int, default=30)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    makers = [make_disk, make_icosphere, make_hemisphere, make_bumpy_cap, make_bumpy_torus, make_two_components]
    records = []
    for make in makers:
        m = make()
        check_mesh(m)
        path = args.out / f"{m.name}.off"
        write_off(path, m.v, m.f)
        v, f = read_off(path)  # what a reader of the file sees, bit for bit
        assert np.array_equal(v, m.v) and np.array_equal(f, m.f)
        size = path.stat().st_size
        assert size < 200_000, f"{path} is {size} bytes"
        bnd = boundary_vertices(m.f)
        interior = np.setdiff1d(np.arange(len(m.v)), bnd)
        mats = lapy_matrices(m)
        spec, worst, notes = spectra(mats, interior, args.k)
        area = float(np.sum(face_areas(m.v, m.f)))
        print(f"{path.name}: {len(m.v)} vertices, {len(m.f)} faces, {len(bnd)} boundary, area {area:.6f}, "
              f"{components(len(m.v), m.f)} component(s), min angle {min_angle_deg(m.v, m.f):.1f} deg, "
              f"{size // 1024} KiB, dense vs eigsh max rel diff {worst:.2e}")
        for note in notes:
            print(f"  note: {note}")
        show(m, spec)
        records.append({
            "file": path.name, "description": m.description, "vertices": len(m.v), "faces": len(m.f),
            "area": area, "boundary_vertices": len(bnd), "components": components(len(m.v), m.f),
            "spectra": spec,
        })
    doc = {
        "generator": "tests/peers/make_lapy_vectors.py: LaPy Solver stiffness/mass, dense scipy.linalg.eigh; "
                     "Dirichlet = boundary rows/cols removed; eigenvalues in file units^-2, ascending",
        "versions": {"lapy": lapy.__version__, "scipy": scipy.__version__, "numpy": np.__version__,
                     "python": platform.python_version()},
        "meshes": records,
    }
    (args.out / "lapy_vectors.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {args.out / 'lapy_vectors.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
