#!/usr/bin/env python3
"""Peer benchmark: specunion against scipy+CHOLMOD, scipy (SuperLU) and LaPy.

Every tool computes the k = 20 smallest eigenvalues of S phi = lambda M phi on the same
meshes: Dirichlet (boundary vertices removed), lumped mass, one thread. Timed per mesh
(median of N repeats, interleaved: each round runs every tool once, in turn):
  scipy+CHOLMOD    own vectorised cotangent assembly + boundary removal + scikit-sparse
                   CHOLMOD factor of S - sigma M as OPinv + eigsh (shift-invert, sigma=-0.01);
                   --cholmod-mode simplicial (default; 10-40 % faster here than supernodal,
                   whose dense kernels run on Debian's reference BLAS) or supernodal / auto
  scipy (SuperLU)  same assembly, eigsh(S, k, M=M, sigma=sigma) (scipy factors with splu)
  LaPy             lapy.TriaMesh + lapy.Solver(lump=True) (its FEM), boundary rows/columns
                   removed from solver.stiffness / solver.mass, then its Solver.eigs (splu)
  LaPy+cholespy    the same with Solver(use_cholmod=True) (LaPy 1.7 takes CHOLMOD from
                   cholespy); skipped when cholespy is not installed
  specunion        `specunion spectrum -k 20 --bc dirichlet --mass lumped --format json -j 1 FILE`
                   as a subprocess, wall time including process start and file reading;
                   also reported minus the median `specunion --version` time
  specunion library  the same work in process, as the peers are timed: `examples/time_spectrum`
                   reads the mesh once, then assembles and solves twice (symbolic analysis
                   included: each starts with an empty memo) and the second is timed, warm as
                   the peers' interpreter is; one such process per round; skipped when not built
Python peers are timed from in-memory vertex/face arrays (file reading excluded). All
eigenvalues are checked against scipy+CHOLMOD (max relative difference must be < 1e-6).
Batch: `specunion spectrum -j 1` vs `-j 2` on the 200 batch meshes, one process, all files
as arguments, --format jsonl -o FILE; scipy+CHOLMOD over the same files, one by one, for scale.
The tables go into benches/RESULTS.md between `<!-- compare.py begin -->` and
`<!-- compare.py end -->` (other text is kept).

Run from the repository root:
    pip install -r benches/requirements.txt       # needs libsuitesparse-dev for scikit-sparse
    python benches/make_meshes.py
    cargo build --release                         # gives target/release/specunion
    cargo build --release -p specunion-spectrum --example time_spectrum   # the library column
    python benches/compare.py [--bin PATH] [--repeats 5] [--repeats-large 3] [--sizes 7k,30k,120k]
    python benches/compare.py --peers-only        # without the binary: peers only
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy is imported, so every BLAS runs single-threaded

import argparse
import datetime
import importlib.metadata as md
import json
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, eigsh

REPO = Path(__file__).resolve().parents[1]
K = 20
SIGMA = -0.01
TOL_AGREE = 1e-6
CHOLMOD_MODE = "simplicial"  # faster than "supernodal" here: Debian's CHOLMOD links the reference BLAS
LIBRARY = "specunion library"  # in-process column (examples/time_spectrum)
BEGIN, END = "<!-- compare.py begin -->", "<!-- compare.py end -->"
Array = np.ndarray


# --------------------------------------------------------------------------- mesh io


def read_ply(path: Path) -> tuple[Array, Array]:
    """Binary little-endian PLY as written by make_meshes.py (double xyz, uchar/int triangles)."""
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").split("\n")
    nv = next(int(h.split()[2]) for h in header if h.startswith("element vertex"))
    nf = next(int(h.split()[2]) for h in header if h.startswith("element face"))
    if "property double x" not in header or "property list uchar int vertex_indices" not in header:
        raise ValueError(f"{path}: not the PLY layout make_meshes.py writes")
    v = np.frombuffer(data, dtype="<f8", count=3 * nv, offset=end).reshape(nv, 3).astype(np.float64)
    rec = np.frombuffer(data, dtype=[("n", "u1"), ("i", "<i4", (3,))], count=nf, offset=end + 24 * nv)
    if np.any(rec["n"] != 3):
        raise ValueError(f"{path}: non-triangle face")
    return v, rec["i"].astype(np.int64)


def read_off(path: Path) -> tuple[Array, Array]:
    tok = path.read_text().split()
    nv, nf = int(tok[1]), int(tok[2])
    v = np.array(tok[4 : 4 + 3 * nv], dtype=float).reshape(nv, 3)
    f = np.array(tok[4 + 3 * nv : 4 + 3 * nv + 4 * nf], dtype=np.int64).reshape(nf, 4)[:, 1:]
    return v, f


def read_mesh(path: Path) -> tuple[Array, Array]:
    return read_ply(path) if path.suffix == ".ply" else read_off(path)


# --------------------------------------------------------------------------- FEM (own, vectorised)


def cotan_stiffness(v: Array, f: Array) -> sp.csc_matrix:
    """S_ij = -1/2 (cot a + cot b), S_ii = -sum_j S_ij."""
    n = len(v)
    i = np.concatenate((f[:, 1], f[:, 2], f[:, 0]))
    j = np.concatenate((f[:, 2], f[:, 0], f[:, 1]))
    o = np.concatenate((f[:, 0], f[:, 1], f[:, 2]))
    x, y = v[i] - v[o], v[j] - v[o]
    cot = np.einsum("ij,ij->i", x, y) / np.linalg.norm(np.cross(x, y), axis=1)
    w = -0.5 * cot
    diag = -np.bincount(i, weights=w, minlength=n) - np.bincount(j, weights=w, minlength=n)
    rows = np.concatenate((i, j, np.arange(n)))
    cols = np.concatenate((j, i, np.arange(n)))
    return sp.csc_matrix((np.concatenate((w, w, diag)), (rows, cols)), shape=(n, n))


def lumped_mass(v: Array, f: Array) -> Array:
    a = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    return np.bincount(f.ravel(), weights=np.repeat(a / 3, 3), minlength=len(v))


def interior_vertices(f: Array, n: int) -> Array:
    """Vertices not on an edge used by exactly one face."""
    e = np.sort(np.vstack((f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]])), axis=1)
    key = e[:, 0] * n + e[:, 1]
    uk, cnt = np.unique(key, return_counts=True)
    b = np.zeros(n, dtype=bool)
    once = uk[cnt == 1]
    b[once // n] = True
    b[once % n] = True
    return np.flatnonzero(~b)


def dirichlet_system(v: Array, f: Array) -> tuple[sp.csc_matrix, sp.csc_matrix]:
    keep = interior_vertices(f, len(v))
    s = cotan_stiffness(v, f)[keep][:, keep].tocsc()
    m = sp.diags(lumped_mass(v, f)[keep]).tocsc()
    return s, m


def start_vector(n: int) -> Array:
    return np.random.default_rng(0).uniform(-1, 1, n)


# --------------------------------------------------------------------------- peers


CHOLMOD_SOLVES: list[int] = [0]  # OPinv applications in the last peer_cholmod call


def peer_cholmod(v: Array, f: Array) -> Array:
    from sksparse.cholmod import cholesky

    s, m = dirichlet_system(v, f)
    factor = cholesky((s - SIGMA * m).tocsc(), mode=CHOLMOD_MODE)
    CHOLMOD_SOLVES[0] = 0

    def solve(x: Array) -> Array:
        CHOLMOD_SOLVES[0] += 1
        return factor(x)

    op = LinearOperator(s.shape, matvec=solve, dtype=np.float64)
    w = eigsh(s, K, M=m, sigma=SIGMA, which="LM", OPinv=op, v0=start_vector(s.shape[0]), return_eigenvectors=False)
    return np.sort(w)


def peer_superlu(v: Array, f: Array) -> Array:
    s, m = dirichlet_system(v, f)
    w = eigsh(s, K, M=m, sigma=SIGMA, which="LM", v0=start_vector(s.shape[0]), return_eigenvectors=False)
    return np.sort(w)


def _lapy(v: Array, f: Array, use_cholmod: bool) -> Array:
    import lapy

    solver = lapy.Solver(lapy.TriaMesh(v, f), lump=True, use_cholmod=use_cholmod)
    keep = interior_vertices(f, len(v))
    solver.stiffness = solver.stiffness[keep][:, keep].tocsc()
    solver.mass = solver.mass[keep][:, keep].tocsc()
    w, _ = solver.eigs(k=K, sigma=SIGMA, v0=start_vector(len(keep)))
    return np.sort(w)


def peer_lapy(v: Array, f: Array) -> Array:
    return _lapy(v, f, use_cholmod=False)


def peer_lapy_cholespy(v: Array, f: Array) -> Array:
    return _lapy(v, f, use_cholmod=True)


def have(module: str) -> bool:
    try:
        __import__(module)
        return True
    except ImportError:
        return False


def peers() -> dict[str, Callable[[Array, Array], Array]]:
    out: dict[str, Callable[[Array, Array], Array]] = {"scipy+CHOLMOD": peer_cholmod, "scipy (SuperLU)": peer_superlu, "LaPy": peer_lapy}
    if have("cholespy"):
        out["LaPy+cholespy"] = peer_lapy_cholespy
    if not have("sksparse"):
        raise SystemExit("scikit-sparse is missing: apt-get install -y libsuitesparse-dev && "
                         "pip install 'scikit-sparse<=0.4.15'")
    return out


# --------------------------------------------------------------------------- specunion


def spectrum_cmd(binary: Path, files: list[Path], jobs: int, fmt: str, out: Path | None = None) -> list[str]:
    cmd = [str(binary), "spectrum", "-k", str(K), "--bc", "dirichlet", "--mass", "lumped",
           "--format", fmt, "-j", str(jobs)]
    if out is not None:
        cmd += ["-o", str(out), "--force"]  # repeated runs rewrite the same scratch file
    return cmd + [str(p) for p in files]


def run_timed(cmd: list[str]) -> tuple[float, str]:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"error: `{' '.join(cmd[:12])}{' ...' if len(cmd) > 12 else ''}` exited "
                         f"{r.returncode}:\n{r.stderr.strip()}")
    return dt, r.stdout


def specunion_one(binary: Path, path: Path) -> tuple[float, Array, int]:
    cmd = spectrum_cmd(binary, [path], 1, "json")
    dt, out = run_timed(cmd)
    try:
        doc = json.loads(out)
        if isinstance(doc, list):
            doc = doc[0]
        return dt, np.asarray(doc["eigenvalues"], dtype=float), int(doc.get("solver", {}).get("solves", -1))
    except (json.JSONDecodeError, KeyError, IndexError, TypeError) as err:
        raise SystemExit(f"error: `{' '.join(cmd)}` exited 0 but did not print a JSON object with "
                         f"'eigenvalues' ({err}); stdout began {out[:200]!r}") from None


def specunion_library(timer: Path, path: Path) -> tuple[float, Array]:
    """In-process assembly + solve time of `examples/time_spectrum` (the second of two repeats in
    one process: warm, as the Python peers run in a warm interpreter), and its eigenvalues."""
    _, out = run_timed([str(timer), str(path), "2"])
    doc = json.loads(out)
    return doc["times"][-1], np.asarray(doc["eigenvalues"], dtype=float)


def startup_time(binary: Path, repeats: int = 10) -> float:
    return statistics.median(run_timed([str(binary), "--version"])[0] for _ in range(repeats))


def require_binary(binary: Path) -> None:
    if not (binary.is_file() and os.access(binary, os.X_OK)):
        raise SystemExit(
            f"error: specunion binary not found or not executable at {binary}.\n"
            "Build it with `cargo build --release` (gives target/release/specunion), pass its path\n"
            "with --bin PATH, or run the peers alone with --peers-only.")


# --------------------------------------------------------------------------- measuring


@dataclass
class Row:
    name: str
    vertices: int
    interior: int
    times: dict[str, float] = field(default_factory=dict)  # tool -> median seconds
    diffs: dict[str, float] = field(default_factory=dict)  # tool -> max rel diff vs reference
    startup: float | None = None
    solves: dict[str, int] = field(default_factory=dict)  # tool -> shift-invert solves (vectors)


def rel_diff(a: Array, ref: Array) -> float:
    if a.shape != ref.shape:
        return float("inf")
    return float(np.max(np.abs(a - ref) / np.abs(ref)))


def timed(fn: Callable[[], Array]) -> tuple[float, Array]:
    t0 = time.perf_counter()
    result = fn()
    return time.perf_counter() - t0, result


def measure_mesh(path: Path, tools: dict[str, Callable[[Array, Array], Array]], binary: Path | None,
                 timer: Path | None, repeats: int, startup: float | None) -> Row:
    """Times every tool `repeats` times, interleaved: each round runs each tool once, in turn, so a
    drift of the host's speed during the run reaches every tool alike (timed in blocks, one tool's
    repeats after another's, the ratios moved with the host from run to run)."""
    v, f = read_mesh(path)
    row = Row(path.stem, len(v), len(interior_vertices(f, len(v))), startup=startup)
    times: dict[str, list[float]] = {}
    results: dict[str, list[Array]] = {}
    solves = -1

    def record(name: str, dt: float, w: Array) -> None:
        times.setdefault(name, []).append(dt)
        results.setdefault(name, []).append(w)

    for _ in range(repeats):
        for name, fn in tools.items():
            record(name, *timed(lambda fn=fn: fn(v, f)))  # type: ignore[misc]
        if binary is not None:
            dt, w, solves = specunion_one(binary, path)
            record("specunion", dt, w)
        if timer is not None:
            record(LIBRARY, *specunion_library(timer, path))
    ref = results[next(iter(tools))][-1]
    for name, ts in times.items():
        row.times[name] = statistics.median(ts)
        row.diffs[name] = max(rel_diff(w, ref) for w in results[name])
        print(f"  {path.stem:10s} {name:16s} {row.times[name]:9.3f} s   max rel diff {row.diffs[name]:.1e}",
              flush=True)
    row.solves["scipy+CHOLMOD"] = CHOLMOD_SOLVES[0]
    if binary is not None:
        row.solves["specunion"] = solves
    return row


def batch_reference(files: list[Path]) -> tuple[float, dict[str, Array]]:
    """scipy+CHOLMOD over the batch, one mesh after another (reading included), one pass."""
    ref: dict[str, Array] = {}
    t0 = time.perf_counter()
    for p in files:
        v, f = read_mesh(p)
        ref[p.name] = peer_cholmod(v, f)
    return time.perf_counter() - t0, ref


def jsonl_spectra(path: Path, files: list[Path]) -> dict[str, Array]:
    """Map file name -> eigenvalues from specunion's JSON lines (by a file-ish key, else by order)."""
    lines = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    out: dict[str, Array] = {}
    for i, doc in enumerate(lines):
        key = next((doc[k] for k in ("file", "path", "input", "mesh") if isinstance(doc.get(k), str)), None)
        name = Path(key).name if key else (files[i].name if len(lines) == len(files) else f"#{i}")
        out[name] = np.asarray(doc["eigenvalues"], dtype=float)
    return out


@dataclass
class Batch:
    files: int
    reference: float  # scipy+CHOLMOD, sequential, seconds
    times: dict[int, float] = field(default_factory=dict)  # specunion -j N -> median seconds
    diffs: dict[int, float] = field(default_factory=dict)  # specunion -j N -> max rel diff


def measure_batch(binary: Path | None, files: list[Path], repeats: int) -> Batch:
    t_ref, ref = batch_reference(files)
    res = Batch(len(files), t_ref)
    print(f"  batch      scipy+CHOLMOD    {t_ref:9.3f} s  ({len(files)} meshes, sequential)", flush=True)
    if binary is None:
        return res
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "x.jsonl"
        for jobs in (1, 2):
            times = [run_timed(spectrum_cmd(binary, files, jobs, "jsonl", out))[0] for _ in range(repeats)]
            got = jsonl_spectra(out, files)
            worst = max((rel_diff(got[k], ref[k]) for k in ref if k in got), default=float("inf"))
            res.times[jobs] = statistics.median(times)
            res.diffs[jobs] = worst if len(got) == len(files) else float("inf")
            print(f"  batch      specunion -j {jobs}   {res.times[jobs]:9.3f} s   max rel diff {res.diffs[jobs]:.1e}",
                  flush=True)
    return res


# --------------------------------------------------------------------------- report


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def versions(binary: Path | None) -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("numpy", "scipy", "lapy", "scikit-sparse", "cholespy"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    try:
        out["SuiteSparse (libcholmod)"] = subprocess.run(
            ["dpkg-query", "-W", "-f=${Version}", "libsuitesparse-dev"], capture_output=True, text=True, check=False).stdout
    except OSError:
        pass
    if binary is not None:
        out["specunion"] = run_timed([str(binary), "--version"])[1].strip().removeprefix("specunion ")
    return out


def fmt_s(x: float | None) -> str:
    return "—" if x is None else (f"{x * 1000:.0f} ms" if x < 1 else f"{x:.2f} s")


def markdown(rows: list[Row], batch: Batch | None, tools: list[str], binary: Path | None,
             repeats: dict[str, int]) -> str:
    ver = versions(binary)
    lines = [
        (f"Generated by `benches/compare.py` on {datetime.datetime.now().astimezone():%Y-%m-%d %H:%M %Z}; "
         f"{os.cpu_count()} CPUs (nproc), {cpu_model()}; single-threaded (BLAS threads = 1, `-j 1`)."),
        "",
        "Versions: " + ", ".join(f"{k} {v}" for k, v in ver.items()) + ".",
        "",
        f"Task: k = {K} smallest eigenvalues, Dirichlet (boundary removed), lumped mass, shift σ = {SIGMA}; "
        f"CHOLMOD mode {CHOLMOD_MODE}. "
        "Median wall time of " + ", ".join(f"{n} repeats ({m})" for m, n in repeats.items()) + ", "
        "interleaved (each round runs every tool once, in turn). "
        "Python peers start from in-memory arrays (assembly + boundary removal + factor + eigsh); "
        "specunion is a subprocess (process start + file read + everything); the `− start` column "
        "subtracts the median `specunion --version` time; `specunion library` is the same work in process, "
        "from a mesh read beforehand, as the peers are timed (`examples/time_spectrum`: assembly + boundary "
        "removal + symbolic analysis + factor + eigensolve, a fresh analysis; the second of two in one process).",
        "",
    ]
    library = binary is not None and all(LIBRARY in r.times for r in rows)
    cols = tools + (["specunion", "specunion − start"] if binary else []) + ([LIBRARY] if library else [])
    lines.append("| mesh | vertices | interior | " + " | ".join(cols) + " |")
    lines.append("|---|---:|---:|" + "---:|" * len(cols))
    for r in rows:
        cells = [fmt_s(r.times.get(t)) for t in tools]
        if binary:
            su = r.times["specunion"]
            cells += [fmt_s(su), fmt_s(su - (r.startup or 0.0))]
        if library:
            cells.append(fmt_s(r.times[LIBRARY]))
        lines.append(f"| {r.name} | {r.vertices} | {r.interior} | " + " | ".join(cells) + " |")
    if binary:
        lines += ["", ("specunion speed-up (peer time / specunion time, with process start; in brackets without"
                       + ("; then the library in process" if library else "") + "):"), "",
                  "| mesh | " + " | ".join(tools) + " |", "|---|" + "---:|" * len(tools)]
        for r in rows:
            su, su0 = r.times["specunion"], r.times["specunion"] - (r.startup or 0.0)
            lines.append(f"| {r.name} | " + " | ".join(
                f"{r.times[t] / su:.1f}× ({r.times[t] / max(su0, 1e-9):.1f}×)"
                + (f"; {r.times[t] / r.times[LIBRARY]:.1f}×" if library else "") for t in tools) + " |")
    acc = tools[1:] + (["specunion"] if binary else []) + ([LIBRARY] if library else [])
    lines += ["", (f"Agreement: max relative difference of the {K} eigenvalues against scipy+CHOLMOD "
                   f"(must be < {TOL_AGREE:g}):"), "", "| mesh | " + " | ".join(acc) + " |", "|---|" + "---:|" * len(acc)]
    for r in rows:
        lines.append(f"| {r.name} | " + " | ".join(f"{r.diffs[t]:.1e}" for t in acc) + " |")
    if any(r.solves for r in rows):
        lines += ["", ("Shift-invert solves (vectors): scipy+CHOLMOD is ARPACK, one vector at a time (counted by "
                       "wrapping OPinv); specunion solves blocks (`solver.solves` of its JSON)."), "",
                  "| mesh | " + " | ".join(r.name for r in rows) + " |", "|---|" + "---:|" * len(rows)]
        for tool in ("scipy+CHOLMOD", "specunion"):
            if all(tool in r.solves for r in rows):
                lines.append(f"| {tool} | " + " | ".join(str(r.solves[tool]) for r in rows) + " |")
    if batch:
        n = batch.files
        lines += ["", (f"Batch: {n} meshes of ~5k vertices, one process, all files as arguments "
                       "(`--format jsonl -o FILE`), median of repeats; scipy+CHOLMOD one by one in one "
                       "Python process, one pass."),
                  "", "| tool | wall time | per mesh | max rel diff |", "|---|---:|---:|---:|",
                  f"| scipy+CHOLMOD (sequential) | {fmt_s(batch.reference)} | {fmt_s(batch.reference / n)} | reference |"]
        for j, t in batch.times.items():
            lines.append(f"| specunion -j {j} | {fmt_s(t)} | {fmt_s(t / n)} | {batch.diffs[j]:.1e} |")
        if 1 in batch.times and 2 in batch.times:
            lines += ["", (f"Speed-up of -j 2 over -j 1: {batch.times[1] / batch.times[2]:.2f}×; specunion -j 1 "
                           f"over sequential scipy+CHOLMOD: {batch.reference / batch.times[1]:.1f}×.")]
    if not binary:
        lines += ["", "_Peers only (`--peers-only`): specunion was not run._"]
    return "\n".join(lines) + "\n"


def write_section(path: Path, body: str) -> None:
    text = path.read_text() if path.exists() else (
        "# Peer benchmark\n\nHow specunion compares with scipy+CHOLMOD, scipy (SuperLU) and LaPy on the same meshes.\n"
        "Regenerate with `python benches/make_meshes.py && python benches/compare.py`.\n\n")
    block = f"{BEGIN}\n{body}{END}"
    if BEGIN in text and END in text:
        text = text[: text.index(BEGIN)] + block + text[text.index(END) + len(END):]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    path.write_text(text)


# --------------------------------------------------------------------------- main


def main() -> int:
    ap = argparse.ArgumentParser(description="specunion vs scipy+CHOLMOD / SuperLU / LaPy")
    ap.add_argument("--bin", type=Path, default=REPO / "target" / "release" / "specunion")
    ap.add_argument("--timer", type=Path, default=REPO / "target" / "release" / "examples" / "time_spectrum",
                    help="the in-process timer (examples/time_spectrum); its column is left out when missing")
    ap.add_argument("--data", type=Path, default=REPO / "benches" / "data")
    ap.add_argument("--sizes", default="7k,30k,120k", help="comma list of cap sizes to run")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--repeats-large", type=int, default=3, help="repeats for the 120k mesh")
    ap.add_argument("--batch-repeats", type=int, default=3)
    ap.add_argument("--no-batch", action="store_true")
    ap.add_argument("--cholmod-mode", choices=("simplicial", "supernodal", "auto"), default=CHOLMOD_MODE)
    ap.add_argument("--peers-only", action="store_true", help="do not run specunion (binary not needed)")
    ap.add_argument("--results", type=Path, default=REPO / "benches" / "RESULTS.md")
    ap.add_argument("--no-write", action="store_true", help="print the tables, leave RESULTS.md alone")
    args = ap.parse_args()
    globals()["CHOLMOD_MODE"] = args.cholmod_mode

    binary = None if args.peers_only else args.bin.resolve()
    if binary is not None:
        require_binary(binary)
    tools = peers()
    files = [args.data / f"cap_{s}.ply" for s in args.sizes.split(",") if s]
    missing = [str(p) for p in files if not p.exists()]
    if missing:
        raise SystemExit(f"missing {', '.join(missing)}: run `python benches/make_meshes.py` first")
    if binary is not None:
        specunion_one(binary, files[0])  # fail fast, before minutes of peer timing
    timer = args.timer.resolve() if binary is not None and args.timer.is_file() else None
    if binary is not None and timer is None:
        print(f"note: {args.timer} not built, so no library column "
              "(cargo build --release -p specunion-spectrum --example time_spectrum)")
    startup = startup_time(binary) if binary else None
    if startup is not None:
        print(f"specunion --version: {startup * 1000:.1f} ms (median of 10)")
    rows, repeats = [], {}
    for p in files:
        n = args.repeats_large if p.stem.endswith("120k") else args.repeats
        repeats[p.stem.removeprefix("cap_")] = n
        rows.append(measure_mesh(p, tools, binary, timer, n, startup))
    batch = None
    if not args.no_batch:
        bfiles = sorted((args.data / "batch").glob("*.ply"))
        if not bfiles:
            raise SystemExit("no batch meshes: run `python benches/make_meshes.py` first")
        batch = measure_batch(binary, bfiles, args.batch_repeats)
    body = markdown(rows, batch, list(tools), binary, repeats)
    print("\n" + body)
    if not args.no_write:
        write_section(args.results, body)
        print(f"wrote {args.results}")
    bad = [(r.name, t, d) for r in rows for t, d in r.diffs.items() if not d < TOL_AGREE]
    if batch:
        bad += [("batch", f"specunion -j {j}", d) for j, d in batch.diffs.items() if not d < TOL_AGREE]
    for name, tool, d in bad:
        print(f"DISAGREEMENT: {tool} on {name}: max rel diff {d:.2e} >= {TOL_AGREE:g}", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
