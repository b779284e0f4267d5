#!/usr/bin/env python3
"""The Python package in process against the Python peers, one thread, in one run.

Meshes (benches/data/cap_*.ply from make_meshes.py), k = 20, Dirichlet, lumped mass:
  specunion.spectrum(V, F)  the package on in-memory arrays (cleaning, assembly, solve, the copy
                            into NumPy): one call per fresh interpreter, after a warm-up on the
                            mesh renumbered, so no symbolic analysis is reused from a repeat
  Rust library              examples/time_spectrum: assembly + solve in process, the library's
                            own figure (compare.py's "specunion library" column)
  Rust, same work           examples/time_spectrum --arrays: spectrum::compute on the arrays, the
                            cleaning included, as the package calls it (without the binding)
  LaPy                      lapy.Solver(lump=True) + boundary removal + Solver.eigs (compare.py's)
  scipy+CHOLMOD             compare.py's; skipped when scikit-sparse is not installed
Point clouds (the caps' vertices): the Laplacian alone, S and M,
  specunion.laplacian(P)    against robust_laplacian.point_cloud_laplacian(P) (its defaults:
                            mollify 1e-5, 30 neighbours, as ours).
Medians of --repeats rounds, interleaved. RAYON_NUM_THREADS=1 and every BLAS on one thread. The
table goes into benches/RESULTS.md between `<!-- compare_python.py begin -->` and `end -->`.

    pip install ./python lapy==1.7.0 robust-laplacian==1.1.0
    python benches/make_meshes.py --batch 4
    cargo build --release -p specunion-spectrum --example time_spectrum
    python benches/compare_python.py [--repeats 7] [--sizes 7k,30k,120k]
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "RAYON_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse
import datetime
import importlib.metadata as md
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import compare  # noqa: E402  (the peers, as benches/compare.py times them)

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benches" / "RESULTS.md"
BEGIN, END = "<!-- compare_python.py begin -->", "<!-- compare_python.py end -->"

# One package call in a fresh interpreter: a warm-up on the same mesh with its vertices renumbered
# (memory of the same size touched, another sparsity pattern, so no symbolic analysis is reused),
# then the timed call; warm as the library's second repeat is.
ONE_CALL = """
import os, sys, time, json, numpy as np, specunion
d = np.load(sys.argv[1]); v, f = d["v"], d["f"]
p = np.random.default_rng(0).permutation(len(v)); specunion.spectrum(v[p], np.argsort(p)[f])
t = time.perf_counter(); s = specunion.spectrum(v, f); t = time.perf_counter() - t
print(json.dumps({"seconds": t, "eigenvalues": s.eigenvalues.tolist()}))
"""


def package_once(npz: Path) -> tuple[float, np.ndarray]:
    out = subprocess.run([sys.executable, "-c", ONE_CALL, str(npz)], capture_output=True,
                         text=True, check=True, env=os.environ)
    doc = json.loads(out.stdout)
    return doc["seconds"], np.asarray(doc["eigenvalues"])


def timed(f, *args):
    t = time.perf_counter()
    r = f(*args)
    return time.perf_counter() - t, r


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--sizes", default="7k,30k,120k")
    ap.add_argument("--timer", type=Path, default=ROOT / "target/release/examples/time_spectrum")
    args = ap.parse_args()
    import specunion

    have_cholmod = compare.have("sksparse")
    rows, cloud_rows = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for size in args.sizes.split(","):
            path = ROOT / f"benches/data/cap_{size}.ply"
            v, f = compare.read_mesh(path)
            npz = Path(tmp) / f"{size}.npz"
            np.savez(npz, v=v, f=f)
            times: dict[str, list[float]] = {"package": [], "library": [], "same work": [], "LaPy": [],
                                             "scipy+CHOLMOD": []}
            values = {}
            for _ in range(args.repeats):
                t, values["package"] = package_once(npz)
                times["package"].append(t)
                if args.timer.exists():
                    t, values["library"] = compare.specunion_library(args.timer, path)
                    times["library"].append(t)
                    _, out = compare.run_timed([str(args.timer), str(path), "2", "--arrays"])
                    doc = json.loads(out)
                    times["same work"].append(doc["times"][-1])
                    values["same work"] = np.asarray(doc["eigenvalues"])
                t, values["LaPy"] = timed(compare.peer_lapy, v, f)
                times["LaPy"].append(t)
                if have_cholmod:
                    t, values["scipy+CHOLMOD"] = timed(compare.peer_cholmod, v, f)
                    times["scipy+CHOLMOD"].append(t)
            ref = values["LaPy"]
            agree = max(float(np.max(np.abs(values[k] - ref) / np.abs(ref))) for k in values)
            med = {k: statistics.median(t) for k, t in times.items() if t}
            rows.append((size, len(v), med, agree))
            # The same vertices as a point cloud: the Laplacian alone.
            import robust_laplacian

            ct = {"package": [], "robust-laplacian": []}
            for _ in range(args.repeats):
                ct["package"].append(timed(specunion.laplacian, v)[0])
                ct["robust-laplacian"].append(timed(robust_laplacian.point_cloud_laplacian, v)[0])
            cloud_rows.append((size, len(v), {k: statistics.median(t) for k, t in ct.items()}))

    stamp = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
    versions = ", ".join(f"{p} {md.version(p)}" for p in ("numpy", "scipy", "lapy", "robust-laplacian"))
    lines = [BEGIN, "", f"`python benches/compare_python.py --repeats {args.repeats}`, {stamp}, one thread "
             f"({versions}; scipy+CHOLMOD {'timed' if have_cholmod else 'not installed: skipped'}).",
             "Meshes, k = 20, Dirichlet, lumped mass (seconds, medians; ratios against the package):", "",
             "| mesh | vertices | package | Rust library | Rust, same work | LaPy | scipy+CHOLMOD | package / library | package / same work | LaPy / package | eigenvalues agree |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for size, n, med, agree in rows:
        p, lib, same, ch = med["package"], med.get("library"), med.get("same work"), med.get("scipy+CHOLMOD")
        cell = lambda x: "-" if x is None else f"{x:.4f}"  # noqa: E731
        ratio = lambda x: "-" if x is None else f"{p / x:.2f}"  # noqa: E731
        lines.append(f"| cap_{size} | {n:,} | {p:.4f} | {cell(lib)} | {cell(same)} | {med['LaPy']:.4f} | "
                     f"{cell(ch)} | {ratio(lib)} | {ratio(same)} | {med['LaPy'] / p:.1f}× | {agree:.1e} |")
    lines += ["", "Point clouds (the caps' vertices), the Laplacian's S and M alone:", "",
              "| points | package | robust-laplacian | robust-laplacian / package |", "|---|---|---|---|"]
    for size, n, med in cloud_rows:
        lines.append(f"| {n:,} | {med['package']:.4f} | {med['robust-laplacian']:.4f} | "
                     f"{med['robust-laplacian'] / med['package']:.1f}× |")
    lines += ["", END]
    block = "\n".join(lines)
    text = RESULTS.read_text()
    if BEGIN in text:
        a, b = text.index(BEGIN), text.index(END) + len(END)
        text = text[:a] + block + text[b:]
    else:
        text = text.rstrip() + "\n\n# The Python package in process\n\n" + block + "\n"
    RESULTS.write_text(text)
    print(block)
    return 0


if __name__ == "__main__":
    sys.exit(main())
