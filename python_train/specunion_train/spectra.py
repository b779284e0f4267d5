"""Spectra from the Rust library, the project's one definition of a spectrum, cached by mesh content.

A mesh is written as binary little-endian PLY (double x, y, z; uchar/int face lists), hashed (SHA-256 of
those bytes plus the recipe), and only meshes whose hash is not in the cache are computed: by the
binary, `specunion spectrum -k K --bc BC --mass MASS --format jsonl` on the PLY files (backend
`binary`), or by the Python package in process on the arrays (backend `package`, `pip install
./python`; bitwise the same numbers). `SPECUNION_BACKEND` picks one; the default is the package
when it is installed (a little faster, bitwise the same spectra: benches/RESULTS.md, *The Python
package in process*), else the binary. The cache is one JSONL file per recipe:
each line {"hash", "eigenvalues", "area", "vertices"}.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Recipe:
    k: int = 20
    bc: str = "dirichlet"
    mass: str = "lumped"

    def tag(self) -> str:
        return f"k{self.k}-{self.bc}-{self.mass}"


def ply_bytes(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """Binary little-endian PLY: double x, y, z; `property list uchar int vertex_indices`."""
    v = np.ascontiguousarray(vertices, dtype="<f8")
    f = np.ascontiguousarray(faces, dtype="<i4")
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(v)}\nproperty double x\nproperty double y\nproperty double z\n"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode()
    rec = np.empty(len(f), dtype=[("n", "u1"), ("idx", "<i4", (3,))])
    rec["n"] = 3
    rec["idx"] = f
    return header + v.tobytes() + rec.tobytes()


def submesh(vertices: np.ndarray, faces: np.ndarray, face_mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The faces selected by a boolean mask, with unused vertices dropped and indices compacted."""
    f = faces[face_mask]
    used, inv = np.unique(f, return_inverse=True)
    return vertices[used], inv.reshape(f.shape).astype(np.int32)


def find_binary() -> Path:
    env = os.environ.get("SPECUNION_BIN")
    candidates = [Path(env)] if env else []
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO_ROOT / "target"))
    candidates += [target / "release" / "specunion", REPO_ROOT / "target" / "release" / "specunion"]
    for c in candidates:
        if c.is_file():
            return c
    raise FileNotFoundError(
        "specunion binary not found; build it with `cargo build --release -p specunion` "
        "or set SPECUNION_BIN"
    )


def default_backend() -> str:
    """`package` when `import specunion` works, else `binary`."""
    import importlib.util

    return "package" if importlib.util.find_spec("specunion") is not None else "binary"


class SpectrumCache:
    """Content-addressed spectra: `compute([(vertices, faces), ...])` → list of eigenvalue arrays."""

    def __init__(self, cache_dir: Path, recipe: Recipe = Recipe(), jobs: int = 2,
                 backend: str | None = None) -> None:
        self.recipe = recipe
        self.jobs = jobs
        self.backend = backend or os.environ.get("SPECUNION_BACKEND") or default_backend()
        if self.backend not in ("binary", "package"):
            raise ValueError(f"backend must be 'binary' or 'package', got {self.backend!r}")
        cache_dir.mkdir(parents=True, exist_ok=True)
        self.path = cache_dir / f"spectra-{recipe.tag()}.jsonl"
        self.table: dict[str, dict] = {}
        if self.path.exists():
            with open(self.path) as fh:
                for line in fh:
                    rec = json.loads(line)
                    self.table[rec["hash"]] = rec
        self.computed = 0

    def key(self, data: bytes) -> str:
        h = hashlib.sha256(data)
        h.update(self.recipe.tag().encode())
        return h.hexdigest()

    def compute(self, meshes: list[tuple[np.ndarray, np.ndarray]]) -> list[np.ndarray]:
        blobs = [ply_bytes(v, f) for v, f in meshes]
        keys = [self.key(b) for b in blobs]
        todo = {k: b for k, b in zip(keys, blobs) if k not in self.table}
        if todo and self.backend == "package":
            self._run_package({k: m for k, m in zip(keys, meshes) if k in todo})
        elif todo:
            self._run(todo)
        return [np.asarray(self.table[k]["eigenvalues"], dtype=np.float64) for k in keys]

    def compute_or_nan(self, meshes: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, str | None]:
        """(n, k) spectra of `meshes`, a row of NaN for each one the binary refuses, and the first
        line of the binary's error if any did: one batch, then (the good ones are cached by then) one
        mesh at a time to find which."""
        lam = np.full((len(meshes), self.recipe.k), np.nan)
        try:
            lam[:] = np.stack(self.compute(meshes))
            return lam, None
        except RuntimeError as e:
            for j, m in enumerate(meshes):
                try:
                    lam[j] = self.compute([m])[0]
                except RuntimeError:
                    pass
            return lam, str(e).splitlines()[0]

    def _store(self, results: list[tuple[str, dict | None, str | None]], failure: str) -> None:
        """Caches each (hash, record, error) that has every eigenvalue; raises for the others."""
        errors, new = [], []
        for k, rec, error in results:
            if error is not None:
                errors.append(f"{k[:12]}: {error}")
            elif len(rec["eigenvalues"]) < self.recipe.k:
                errors.append(f"{k[:12]}: only {len(rec['eigenvalues'])} eigenvalues")
            else:
                entry = {"hash": k, "eigenvalues": list(map(float, rec["eigenvalues"])), "area": rec["area"],
                         "vertices": rec["vertices"]}
                self.table[k] = entry
                new.append(entry)
        with open(self.path, "a") as fh:
            for e in new:
                fh.write(json.dumps(e) + "\n")
        self.computed += len(new)
        if errors:
            raise RuntimeError(f"specunion failed on {len(errors)} meshes{failure}: " + "; ".join(errors[:5]))

    def _run_package(self, todo: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
        """The package in process on the arrays, `jobs` meshes at a time (the GIL released)."""
        import specunion

        out = specunion.spectra(list(todo.values()), k=self.recipe.k, bc=self.recipe.bc, mass=self.recipe.mass,
                                jobs=self.jobs)
        self._store([(k, None, str(r)) if isinstance(r, Exception) else
                     (k, {"eigenvalues": r.eigenvalues, **r.report}, None) for k, r in zip(todo, out)], "")

    def _run(self, todo: dict[str, bytes]) -> None:
        binary = find_binary()
        with tempfile.TemporaryDirectory(prefix="specunion-") as tmp:
            meshes = Path(tmp) / "meshes"  # passed as one directory: tens of thousands of paths overflow argv
            meshes.mkdir()
            for k, b in todo.items():
                (meshes / f"{k}.ply").write_bytes(b)
            out = Path(tmp) / "out.jsonl"
            cmd = [
                str(binary), "spectrum", "-k", str(self.recipe.k), "--bc", self.recipe.bc,
                "--mass", self.recipe.mass, "--format", "jsonl", "-j", str(self.jobs), "-o", str(out),
                str(meshes),
            ]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            results = []
            with open(out) as fh:
                for line in fh:
                    rec = json.loads(line)
                    results.append((Path(rec["path"]).stem, rec, rec.get("error")))
            stderr = "" if proc.stderr == "" else f"\n{proc.stderr[-2000:]}"
            try:
                self._store(results, f" (exit {proc.returncode})")
            except RuntimeError as e:
                raise RuntimeError(f"{e}{stderr}") from None
