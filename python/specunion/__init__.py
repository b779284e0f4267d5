"""Laplace–Beltrami spectra of meshes and point clouds, and their learned unions, on NumPy arrays.

The Rust library of the `specunion` command, in process: the same cleaning, operators and
eigensolver, bitwise the same eigenvalues as the command line, the GIL released while it works.

    import numpy as np, specunion
    s = specunion.spectrum(V, F)                 # k = 20, Dirichlet, lumped mass, linear FEM
    s.eigenvalues                                # (k,) float64, ascending, (units of V)⁻²
    s = specunion.spectrum(V, F, vectors=True)   # s.vectors: (len(V), k), M-orthonormal
    S, M = specunion.laplacian(V, F)             # scipy.sparse CSR (Neumann: every vertex)
    u = specunion.union(s_a, s_b)                # the union's spectrum, from the two alone

Units: eigenvalues are in (units of V)⁻²; scaling a shape by c divides them by c².
Errors: :class:`SpecunionError`, with the library's message (the file or label and the problem).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any, Iterator, Optional, Sequence, Union

import numpy as np

from . import _native
from ._native import SpecunionError

__all__ = ["spectrum", "spectrum_file", "spectrum_files", "spectra", "laplacian", "union", "chain", "complete",
           "localize", "Index", "Spectrum", "Laplacian", "SpecunionError"]
__version__ = "0.1.0"

PathLike = Union[str, "os.PathLike[str]"]


@dataclass
class Spectrum:
    """One shape's spectrum: ``eigenvalues`` (k,), ascending, in (units)⁻²; ``vectors`` (n, k) with
    one row per input vertex (M-orthonormal; 0 on vertices left out, such as the boundary under
    Dirichlet) or None; ``report`` the record ``specunion spectrum --format json`` writes (recipe,
    counts, area, cleaning, solver) with ``notes``, what cleaning did in words."""

    eigenvalues: np.ndarray
    vectors: Optional[np.ndarray]
    report: dict = field(repr=False)

    def __iter__(self) -> Iterator[Any]:
        # ``evals, evecs = specunion.spectrum(...)``, as LaPy's Solver.eigs returns them.
        return iter((self.eigenvalues, self.vectors))


def _options(k: int = 20, bc: str = "dirichlet", mass: str = "lumped", laplacian: str = "cotan",
             points: bool = False, neighbors: int = 30, mollify: float = 1e-5, vectors: bool = False,
             tolerance: Optional[float] = None, seed: int = 0x5EED5EED, verify: bool = False,
             weld: bool = True, weld_tolerance: float = 0.0, min_component: float = 0.0,
             fill_holes: float = 0.0, simplify: int = 0) -> dict:
    return dict(k=int(k), bc=bc, mass=mass, laplacian=laplacian, points=bool(points), neighbors=int(neighbors),
                mollify=float(mollify), vectors=bool(vectors), tolerance=tolerance, seed=int(seed),
                verify=bool(verify), weld=bool(weld), weld_tolerance=float(weld_tolerance),
                min_component=float(min_component), fill_holes=float(fill_holes), simplify=int(simplify))


def _arrays(V, F):
    """V as C-contiguous float64 (n, 3) and F as int64 (m, 3): no copy when they already are."""
    V = np.ascontiguousarray(V, dtype=np.float64)
    if V.ndim != 2 or V.shape[1] != 3:
        raise SpecunionError(f"V must be an (n, 3) array of positions, got shape {V.shape}")
    if F is not None:
        F = np.asarray(F)
        if F.dtype.kind not in "iu":
            raise SpecunionError(f"F must hold integer vertex indices, got dtype {F.dtype}")
        F = np.ascontiguousarray(F, dtype=np.int64)
        if F.ndim != 2 or F.shape[1] != 3:
            raise SpecunionError(f"F must be an (m, 3) array of triangles, got shape {F.shape}")
    return V, F


def spectrum(V, F=None, k: int = 20, bc: str = "dirichlet", mass: str = "lumped", vectors: bool = False,
             laplacian: str = "cotan", *, label: str = "arrays", **options) -> Spectrum:
    """The k smallest eigenvalues of ``S φ = λ M φ`` on a mesh (V: (n, 3) positions, F: (m, 3)
    triangles) or, with F None, a point cloud (the point-cloud Laplacian of Sharp & Crane).

    bc: "dirichlet" (the boundary fixed at 0; the paper's default) or "neumann". mass: "lumped"
    (area/3 per vertex) or "consistent" (the P1 Galerkin mass; cotan meshes only). laplacian:
    "cotan" (linear FEM; needs a manifold mesh) or "tufted" (any triangle soup). Other options,
    as the command's flags: points (treat a mesh as its vertices), neighbors (30), mollify (1e-5),
    tolerance (1e-7, 1e-8 with vectors), seed, verify (an inertia count certifies the result),
    weld (True: merge bitwise-equal vertices), weld_tolerance, min_component, fill_holes, simplify.
    """
    V, F = _arrays(V, F)
    values, vecs, report = _native.spectrum_arrays(V, F, _options(k, bc, mass, laplacian, vectors=vectors,
                                                                  **options), label)
    return Spectrum(values, vecs, report)


def spectrum_file(path: PathLike, k: int = 20, bc: str = "dirichlet", mass: str = "lumped",
                  vectors: bool = False, laplacian: str = "cotan", **options) -> Spectrum:
    """:func:`spectrum` of a file (OBJ, glTF/GLB, PLY, OFF, STL; XYZ/PTS/ASC point clouds), read and
    cleaned as the command line does (the same options)."""
    (result,) = spectrum_files([path], k, bc, mass, vectors, laplacian, jobs=1, **options)
    if isinstance(result, Exception):
        raise result
    return result


def spectrum_files(paths: Sequence[PathLike], k: int = 20, bc: str = "dirichlet", mass: str = "lumped",
                   vectors: bool = False, laplacian: str = "cotan", jobs: Optional[int] = None,
                   **options) -> list:
    """:func:`spectrum_file` of many files in parallel on ``jobs`` threads (None: every core), in
    order; a file that fails gives its :class:`SpecunionError` in its place, the others their
    :class:`Spectrum`."""
    out = _native.spectrum_files([os.fspath(p) for p in paths],
                                 _options(k, bc, mass, laplacian, vectors=vectors, **options), jobs)
    return [r if isinstance(r, Exception) else Spectrum(*r) for r in out]


def spectra(shapes: Sequence[Any], k: int = 20, bc: str = "dirichlet", mass: str = "lumped",
            vectors: bool = False, laplacian: str = "cotan", jobs: Optional[int] = None, **options) -> list:
    """:func:`spectrum` of many shapes, each ``(V, F)`` or ``V`` alone (a point cloud), in parallel on
    ``jobs`` threads (None: every core) with the GIL released, in order; a shape that fails gives
    its :class:`SpecunionError` (naming ``shape i``) in its place."""
    arrays = [_arrays(*(s if isinstance(s, tuple) else (s, None))) for s in shapes]
    out = _native.spectrum_batch(arrays, _options(k, bc, mass, laplacian, vectors=vectors, **options), jobs)
    return [r if isinstance(r, Exception) else Spectrum(*r) for r in out]


@dataclass
class Laplacian:
    """A shape's operator: ``stiffness`` S and ``mass`` M (scipy.sparse CSR when scipy is installed,
    else ``(data, indices, indptr)`` tuples), restricted to the unknowns of the boundary condition;
    ``rows[r]`` is the input vertex of row r (the first, where cleaning merged several); ``recipe``
    what was built. ``S, M = laplacian(...)`` unpacks the two matrices."""

    stiffness: Any
    mass: Any
    rows: np.ndarray
    recipe: dict

    def __iter__(self) -> Iterator[Any]:
        return iter((self.stiffness, self.mass))


def _matrix(parts, n: int):
    data, indices, indptr = parts
    try:
        import scipy.sparse as sp
    except ImportError:
        return parts
    return sp.csr_matrix((data, indices, indptr), shape=(n, n))


def laplacian(V=None, F=None, bc: str = "neumann", mass: str = "lumped", laplacian: str = "cotan", *,
              path: Optional[PathLike] = None, label: str = "arrays", **options) -> Laplacian:
    """The stiffness S (the cotangent Laplacian, positive semi-definite: xᵀSx = ∫|∇x|²) and the mass
    M of a mesh or point cloud (or of the file at ``path``), cleaned as :func:`spectrum` cleans it,
    so that ``scipy.sparse.linalg.eigsh(S, k, M, sigma=...)`` solves the same problem. By default
    Neumann: one row per (cleaned) vertex; "dirichlet" drops the boundary rows."""
    opts = _options(bc=bc, mass=mass, laplacian=laplacian, **options)
    if path is not None:
        s, m, n, rows, recipe = _native.laplacian_parts(None, None, os.fspath(path), opts, label)
    else:
        V, F = _arrays(V, F)
        s, m, n, rows, recipe = _native.laplacian_parts(V, F, None, opts, label)
    return Laplacian(_matrix(s, n), _matrix(m, n), rows, recipe)


def _part(p):
    """A part for a union: a Spectrum, eigenvalues, or a path to a mesh or spectrum JSON file."""
    if isinstance(p, Spectrum):
        return [float(x) for x in p.eigenvalues]
    if isinstance(p, dict) and "eigenvalues" in p:
        return [float(x) for x in p["eigenvalues"]]
    if isinstance(p, (str, os.PathLike)):
        return os.fspath(p)
    return [float(x) for x in np.asarray(p, dtype=np.float64).ravel()]


def _union_result(d: dict) -> dict:
    for key in ("lower", "upper", "log_sd"):
        if "interval" in d and key in d["interval"]:
            d["interval"][key] = np.asarray(d["interval"][key])
    return d


def chain(parts: Sequence[Any], route: str = "gate", model: Optional[PathLike] = None, engine: str = "native",
          order: str = "given", **options) -> dict:
    """The union of two or more parts folded left, U(...U(U(a, b), c)...), from their spectra alone
    (each a :class:`Spectrum`, eigenvalues computed with the model's recipe, or a path to a mesh or
    spectrum JSON file). route: "gate" (the general model, and the whole-body model where the union
    is closed), "general" or "whole-body". order: "given" or "area" (the largest part first).
    Returns a dict: ``eigenvalues`` (k,), ``interval`` (``lower``, ``upper``, ``log_sd``,
    ``coverage``, ``novelty``) when the model has one, ``model``, ``inputs``, ``steps``."""
    return _union_result(_native.chain([_part(p) for p in parts], route,
                                       None if model is None else os.fspath(model), engine, order,
                                       _options(**options)))


def union(a, b, route: str = "gate", model: Optional[PathLike] = None, engine: str = "native",
          **options) -> dict:
    """The spectrum of the union of two shapes from their spectra alone (:func:`chain` of two)."""
    return chain([a, b], route=route, model=model, engine=engine, **options)


def complete(parts: Sequence[Any], **options) -> dict:
    """The spectrum of the complete body the parts are views of: :func:`chain` by the whole-body
    (completion) model, trained on parts covering at least 60 % of a body."""
    return chain(parts, route="whole-body", **options)


def localize(parts: Sequence[Any], engine: str = "native", **options) -> dict:
    """Where on the template body the parts lie (several: their union's region): a dict with
    ``probabilities`` (one per template vertex), ``template_vertices`` (n, 3) and
    ``template_faces`` (m, 3) in metres, ``confidence`` (the mask's expected IoU),
    ``covered_area_fraction`` and the ``eigenvalues`` localized."""
    return _native.localize_parts([_part(p) for p in parts], engine, _options(**options))


class Index:
    """A shape index: one SQLite file of complete shapes' spectra (created when missing), as
    ``specunion index`` builds it; ``query`` finds the nearest shapes to one part or to the
    completion of several."""

    def __init__(self, path: PathLike):
        self._index = _native.Index(os.fspath(path))

    def add(self, paths: Union[PathLike, Sequence[PathLike]], label: Optional[str] = None, k: int = 50,
            jobs: Optional[int] = None, **options) -> list:
        """Adds each file's spectrum (k = 50 by default, as ``index add``); returns (id, status) per
        file, status 'added', 'replaced' (the file changed) or 'exists'. Files that fail raise one
        SpecunionError after the others are added."""
        if isinstance(paths, (str, os.PathLike)):
            paths = [paths]
        return self._index.add([os.fspath(p) for p in paths], label, _options(k=k, **options), jobs)

    def query(self, parts: Sequence[Any], top: int = 10, signature: str = "auto", weighted: bool = True,
              **options) -> dict:
        """The ``top`` nearest shapes (``matches``: rank, distance, margin, shape) to one part or to
        the completion of several (each a Spectrum, eigenvalues or a path)."""
        if isinstance(parts, (str, os.PathLike, Spectrum)):
            parts = [parts]
        return self._index.query([_part(p) for p in parts], top, signature, weighted, _options(**options))

    def remove(self, *targets: Union[int, PathLike]) -> list:
        """Removes rows by id, path, or every path under a directory; returns the (id, path) removed."""
        return self._index.remove([str(t) if isinstance(t, int) else os.fspath(t) for t in targets])

    def __len__(self) -> int:
        return len(self._index)
