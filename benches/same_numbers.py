#!/usr/bin/env python3
"""Whether two `specunion` binaries give bitwise the same numbers: for refactors that must not move a
digit. Spectra of every mesh under tests/data and examples under eight recipes, eigenvectors of a
mesh and of a cloud, a 122,500-vertex grid (the nested-dissection path) under two recipes, and a
union and a chain; exits 1 and lists what differs.

    python3 benches/same_numbers.py OLD_BINARY target/release/specunion
"""

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RECIPES = ["", "--bc neumann", "--mass consistent", "--laplacian tufted", "--points", "-k 50",
           "--simplify 300", "--fill-holes 0.5 --min-component 0.1"]
SUFFIXES = {".obj", ".off", ".ply", ".stl", ".glb", ".gltf", ".xyz"}


def run(binary: str, args: list[str]) -> str:
    return subprocess.run([binary, *args], cwd=ROOT, capture_output=True, text=True).stdout


def grid(path: Path, n: int = 350) -> None:
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    v = np.c_[x.ravel(), y.ravel(), 0.1 * np.sin(3 * x.ravel()) * np.cos(2 * y.ravel())]
    a = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]).ravel()
    f = np.r_[np.c_[a, a + 1, a + n + 1], np.c_[a, a + n + 1, a + n]]
    with open(path, "w") as out:
        out.write(f"OFF\n{len(v)} {len(f)} 0\n")
        np.savetxt(out, v, fmt="%.17g")
        np.savetxt(out, np.c_[np.full(len(f), 3), f], fmt="%d")


def records(text: str, one: bool) -> list[dict]:
    """A command's JSON output (one object) or JSON lines, as a list of records."""
    return [json.loads(text)] if one else [json.loads(line) for line in text.splitlines() if line.strip()]


def main() -> int:
    old, new = sys.argv[1:3]
    files = sorted(str(p.relative_to(ROOT)) for d in ("tests/data", "examples") for p in (ROOT / d).rglob("*")
                   if p.suffix in SUFFIXES)
    differ = []
    with tempfile.TemporaryDirectory() as tmp:
        big = Path(tmp) / "grid.off"
        grid(big)
        jobs = [(f"spectrum {r or 'default'}", ["spectrum", "-q", "--format", "jsonl", *r.split(), *files])
                for r in RECIPES]
        jobs += [(f"grid {r}", ["spectrum", "-q", "--format", "jsonl", *r.split(), str(big)])
                 for r in ("", "--bc neumann --mass consistent")]
        jobs += [("union", ["union", "-q", "--format", "json", "examples/reconstruct/front.ply",
                            "examples/reconstruct/back.ply"]),
                 ("chain", ["chain", "-q", "--format", "json", "examples/reconstruct/front.ply",
                            "examples/reconstruct/back.ply", "tests/data/peer/disk.off"])]
        for name, args in jobs:
            a, b = run(old, args), run(new, args)
            ra, rb = (records(a, one=name in ("union", "chain")), records(b, one=name in ("union", "chain")))
            for x, y in zip(ra, rb):
                if x.get("eigenvalues") != y.get("eigenvalues") or x.get("error") != y.get("error"):
                    differ.append(f"{name}: {x.get('path', '')}: {x.get('error') or 'ok'} / {y.get('error') or 'ok'}")
            if len(ra) != len(rb):
                differ.append(f"{name}: {len(ra)} against {len(rb)} records")
        for flags in ([], ["--points"]):
            paths = [Path(tmp) / f"{b}{len(flags)}.npy" for b in ("old", "new")]
            for binary, p in zip((old, new), paths):
                run(binary, ["spectrum", "-q", *flags, "--vectors", str(p), "tests/data/peer/disk.off"])
            if not np.array_equal(np.load(paths[0]), np.load(paths[1])):
                differ.append(f"eigenvectors {' '.join(flags) or 'mesh'}")
    print("\n".join(differ) or f"bitwise equal: {len(files)} files x {len(RECIPES)} recipes, the grid, "
          "eigenvectors, union, chain")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
