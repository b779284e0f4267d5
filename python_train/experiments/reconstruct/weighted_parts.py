"""Two parts completed, then refined: the misfit weighed by the completion's 1 / log-sd
(`reconstruct --weighted`) against equal weights (the default), on the `val` group alone (one
complete row per identity, as `reconstruct.py evaluate` draws them).

    cd python_train && PYTHONPATH=. python experiments/reconstruct/weighted_parts.py

Measured 2026-12-24: weighted 62.7 mm, height 5.11 %, area 4.43 %, misfit 0.48 %; equal weights
62.1 mm, 5.16 %, 4.36 %, 0.46 %. No gain: the default stays equal weights.
"""

import json
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from specunion_train.data import load_split
from specunion_train.reconstruct import (WORLD_OFFSET, height, load_group, read_ply_vertices, spectrum_json,
                                         surface_area, vertex_error)
from specunion_train.spectra import find_binary


def main() -> None:
    g = load_group(Path("data/bodies"), "val")
    faces = np.load("data/bodies/faces.npy")
    c = load_split("data/world", "val/complete")
    ident = c["meta"][:, 0] - WORLD_OFFSET["val"]
    rows = [int(np.flatnonzero(ident == i)[0]) for i in range(len(g["lam"])) if (ident == i).any()]
    tmp = Path(tempfile.mkdtemp(prefix="weighted-"))

    def one(args):
        r, flags = args
        src = tmp / f"p{r}.json"
        src.write_text(json.dumps([spectrum_json(c["lam_a"][r]), spectrum_json(c["lam_b"][r])]))
        body = tmp / f"p{r}{''.join(flags)}.ply"
        p = subprocess.run([str(find_binary()), "reconstruct", str(src), "-o", str(body), "--force", "--format",
                            "json", "-j", "1", "-q", *flags], capture_output=True, text=True, check=True)
        return json.loads(p.stdout), read_ply_vertices(body)

    truth = g["vertices"][ident[rows]].astype(np.float64)
    for name, flags in (("weighted", ["--weighted"]), ("equal weights (default)", [])):
        with ThreadPoolExecutor(2) as ex:
            out = list(ex.map(one, [(r, flags) for r in rows]))
        v = np.stack([x for _, x in out])
        rel = lambda a, b: 100 * float(np.mean(np.abs(a - b) / b))  # noqa: E731
        print(f"{name}: {1000 * vertex_error(v, truth).mean():.1f} mm, height {rel(height(v), height(truth)):.2f} %, "
              f"area {rel(surface_area(v, faces), surface_area(truth, faces)):.2f} %, misfit "
              f"{100 * np.mean([r['misfit'] for r, _ in out]):.2f} %", flush=True)


if __name__ == "__main__":
    main()
