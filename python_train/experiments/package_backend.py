"""Which backend SpectrumCache should use for the dataset build: the binary on PLY files (one
process per batch) or the Python package in process on the arrays. Times both on the same meshes,
fresh caches, `jobs` workers, and checks that the spectra are bitwise equal.

    python benches/make_meshes.py --batch 200 --skip-large     # 200 open meshes of ~5k vertices
    cd python_train && python experiments/package_backend.py [--meshes 200] [--jobs 2] [--rounds 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parents[1]))
sys.path.insert(0, str(HERE.parents[2] / "benches"))
import compare  # noqa: E402  (its PLY reader)
from specunion_train.spectra import SpectrumCache  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--meshes", type=int, default=200)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    files = sorted((HERE.parents[2] / "benches/data/batch").glob("b*.ply"))[: args.meshes]
    meshes = [compare.read_mesh(p) for p in files]
    times = {"binary": [], "package": []}
    spectra = {}
    for _ in range(args.rounds):
        for backend in times:
            with tempfile.TemporaryDirectory() as tmp:
                cache = SpectrumCache(Path(tmp), jobs=args.jobs, backend=backend)
                t = time.perf_counter()
                spectra[backend] = np.stack(cache.compute(meshes))
                times[backend].append(time.perf_counter() - t)
    med = {k: statistics.median(v) for k, v in times.items()}
    same = np.array_equal(spectra["binary"], spectra["package"])
    n = sum(len(v) for v, _ in meshes) // len(meshes)
    print(f"{len(meshes)} meshes (~{n} vertices), jobs {args.jobs}, medians of {args.rounds}: "
          f"binary {med['binary']:.2f} s, package {med['package']:.2f} s "
          f"(binary / package {med['binary'] / med['package']:.2f}); spectra bitwise equal: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
