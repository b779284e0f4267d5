"""The refinement's prior α, chosen on the `val` group alone: each α's refined vertex error, spectrum
misfit, height and area errors and median seconds over the 40 val bodies (the binary on one core, two
at a time).

    cd python_train && PYTHONPATH=. python experiments/reconstruct/prior_sweep.py

Measured 2026-12-24 13:58 (α: mm, misfit, height, area, s): 1e-4: 30.7, 0.45 %, 1.13 %, 1.57 %, 1.02;
1e-3: 30.3, 1.21 %, 1.33 %, 1.91 %, 0.56; 1e-5: 32.2, 0.12 %, 1.26 %, 1.71 %, 1.70; 1e-4 with 20 steps
allowed: as with 12 (0.44 %). Shipped: 1e-4, the largest α whose misfit is within 0.5 %. (The first
run, with the gradients' triangle derivatives by central differences, gave the same but for the
seconds: 1.68, 0.85, 2.82.)
"""

import json
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from specunion_train.reconstruct import height, load_group, read_ply_vertices, spectrum_json, surface_area, vertex_error
from specunion_train.spectra import find_binary


def main() -> None:
    g = load_group(Path("data/bodies"), "val")
    truth = g["vertices"].astype(np.float64)
    faces = np.load("data/bodies/faces.npy")
    tmp = Path(tempfile.mkdtemp(prefix="prior-"))

    def one(args):
        i, prior, steps = args
        src = tmp / f"v{i}.json"
        src.write_text(json.dumps(spectrum_json(g["lam"][i])))
        body = tmp / f"v{i}_{prior}_{steps}.ply"
        p = subprocess.run([str(find_binary()), "reconstruct", str(src), "-o", str(body), "--force", "--format", "json",
                            "-j", "1", "-q", "--prior", str(prior), "--iterations", str(steps)],
                           capture_output=True, text=True, check=True)
        return json.loads(p.stdout), read_ply_vertices(body)

    for prior, steps in ((1e-4, 12), (1e-3, 12), (1e-5, 12), (1e-4, 20)):
        with ThreadPoolExecutor(2) as ex:
            out = list(ex.map(one, [(i, prior, steps) for i in range(len(truth))]))
        v = np.stack([x for _, x in out])
        rel = lambda a, b: 100 * float(np.mean(np.abs(a - b) / b))  # noqa: E731
        print(f"α {prior:g}, {steps} steps: {1000 * vertex_error(v, truth).mean():.1f} mm, misfit "
              f"{100 * np.mean([r['misfit'] for r, _ in out]):.2f} %, height {rel(height(v), height(truth)):.2f} %, "
              f"area {rel(surface_area(v, faces), surface_area(truth, faces)):.2f} %, "
              f"{np.median([r['seconds'] for r, _ in out]):.2f} s", flush=True)


if __name__ == "__main__":
    main()
