#!/usr/bin/env python3
"""Speed of specunion's point-cloud Laplacian against robust-laplacian 1.1.0 (its C++ via
pybind11), building S and M only (no eigensolve), on Fibonacci spheres of 10k and 100k points.

  robust-laplacian  robust_laplacian.point_cloud_laplacian(points) from an in-memory array
                    (single-threaded C++), best and median of N repeats
  specunion         target/release/examples/robust_laplacian_time FILE 1,2 N: reads the XYZ
                    file once, then times PointCloud::new + point_cloud_laplacian N times in a rayon
                    pool of 1 thread and in one of 2 threads, alternating (kNN and fans, the
                    tufted cover's gluing, the flip test and the assembly in parallel; the flips
                    themselves are sequential); 2 threads vs 1 is also given as the median of
                    the N paired ratios (each pair ran back to back, so both saw the same load)
The machine's own ceiling for 2 threads: two 1-thread runs at once, as two processes (nothing
shared), whose throughput against one alone is 2 · t_alone / t_together (medians); on a shared
virtual machine it can be well below 2, and then no 2-thread program reaches 2 either.
Also reports the total mass / 4π of each (the peer's is wrong at 100k; see
crates/spectrum/src/pointcloud.rs). Writes its table into benches/RESULTS.md between
`<!-- compare_robust.py begin -->` and `<!-- compare_robust.py end -->` (other text kept).

Run from the repository root:
    pip install robust-laplacian==1.1.0 numpy==2.4.6
    cargo build --release --example robust_laplacian_time
    python benches/compare_robust.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import robust_laplacian

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- compare_robust.py begin -->", "<!-- compare_robust.py end -->"


def fibonacci_sphere(n: int) -> np.ndarray:
    i = np.arange(n, dtype=np.float64) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = np.pi * (1.0 + np.sqrt(5.0)) * i
    return np.c_[r * np.cos(phi), r * np.sin(phi), z]


def time_peer(points: np.ndarray, repeats: int) -> tuple[float, float, float]:
    times, mass = [], 0.0
    for _ in range(repeats):
        t = time.perf_counter()
        _, M = robust_laplacian.point_cloud_laplacian(points)
        times.append(time.perf_counter() - t)
        mass = float(M.diagonal().sum())
    times.sort()
    return times[0], times[len(times) // 2], mass


def time_ours(binary: Path, path: Path, repeats: int) -> tuple[tuple[float, float, float],
                                                              tuple[float, float, float], float]:
    """(best, median, mass) on 1 thread and on 2, alternating, and the median paired ratio."""
    out = subprocess.run([str(binary), str(path), "1,2", str(repeats)],
                         check=True, capture_output=True, text=True).stdout
    r = json.loads(out)
    one, two = r["threads"]["1"], r["threads"]["2"]
    return ((one["best"], one["median"], r["mass"]), (two["best"], two["median"], r["mass"]),
            r["paired"]["2"])


def time_ours_together(binary: Path, path: Path, repeats: int) -> float:
    """Median time of one 1-thread run while a second one runs beside it (mean of the two medians)."""
    cmd = [str(binary), str(path), "1", str(repeats)]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(2)]
    medians = [json.loads(p.communicate()[0])["median"] for p in procs]
    return sum(medians) / 2


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--bin", type=Path,
                    default=ROOT / "target" / "release" / "examples" / "robust_laplacian_time")
    ap.add_argument("--no-write", action="store_true", help="print only, leave RESULTS.md alone")
    args = ap.parse_args()
    rows = []
    load_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        for n in (10_000, 100_000):
            pts = fibonacci_sphere(n)
            path = Path(tmp) / f"fib{n}.xyz"
            np.savetxt(path, pts, fmt="%.17g")
            peer = time_peer(pts, args.repeats)
            one, two, paired = time_ours(args.bin, path, args.repeats)
            together = time_ours_together(args.bin, path, args.repeats)
            rows.append((n, peer, one, two, paired, together))
            print(n, peer, one, two, paired, together, file=sys.stderr)
    load_end = os.getloadavg()[0]
    four_pi = 4 * np.pi
    lines = [
        BEGIN,
        "",
        "### Point-cloud Laplacian: specunion vs robust-laplacian 1.1.0 (S and M, no eigensolve)",
        "",
        f"`python benches/compare_robust.py --repeats {args.repeats}` on {platform.machine()}, "
        f"{os.cpu_count()} cores (best / median of {args.repeats}; seconds). Fibonacci spheres, "
        "k = 30 neighbours, mollify 1e-5. 1-minute load average "
        f"{load_start:.2f} at the start and {load_end:.2f} at the end (a load above 0 means "
        "other work shared the cores).",
        "",
        "| points | robust-laplacian (1 thread) | specunion 1 thread | specunion 2 threads "
        "| speed-up vs peer (1 / 2 threads) | 2 threads vs 1 (best / median / paired) "
        "| machine ceiling (two 1-thread processes) | mass / 4π peer | mass / 4π ours |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for n, peer, one, two, paired, together in rows:
        lines.append(
            f"| {n:,} | {peer[0]:.3f} / {peer[1]:.3f} | {one[0]:.3f} / {one[1]:.3f} | "
            f"{two[0]:.3f} / {two[1]:.3f} | {peer[0] / one[0]:.2f}× / {peer[0] / two[0]:.2f}× | "
            f"{one[0] / two[0]:.2f}× / {one[1] / two[1]:.2f}× / {paired:.2f}× | "
            f"{2 * one[1] / together:.2f}× | "
            f"{peer[2] / four_pi:.4f} | {one[2] / four_pi:.4f} |"
        )
    lines += ["", END]
    block = "\n".join(lines)
    print(block)
    if args.no_write:
        return
    results = ROOT / "benches" / "RESULTS.md"
    text = results.read_text() if results.exists() else ""
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        _, tail = rest.split(END, 1)
        text = head + block + tail
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    results.write_text(text)


if __name__ == "__main__":
    main()
