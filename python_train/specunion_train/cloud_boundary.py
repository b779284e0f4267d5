"""How well the point-cloud boundary rule stands in for a mesh's exact Dirichlet boundary, on parts of
the training bodies (the rule's constants in `crates/spectrum/src/pointcloud.rs` were chosen here;
the test rows are not used).

`python -m specunion_train.cloud_boundary --data data/full --pairs 30` takes the two parts of
`--pairs` random training pairs, and gives each to the binary three times: as the mesh (exact
boundary: the vertices of edges with one face), as its own vertices without faces, and as a cloud of
as many points sampled uniformly by area. It prints, for both kinds of cloud, the mean over parts of
the mean relative error of the 20 Dirichlet eigenvalues against the mesh's, the same for the Neumann
eigenvalues (the Laplacian without the labels), and the number of boundary points the rule finds per
mesh boundary vertex.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from .data import load_masks, load_split
from .points import sample_surface
from .spectra import find_binary, ply_bytes, submesh


def run_binary(paths: list[Path], bc: str, points: bool, out: Path) -> dict[str, dict]:
    """Spectra of `paths` (jsonl written to `out`), by file stem; failed files are left out."""
    out.unlink(missing_ok=True)
    cmd = [str(find_binary()), "spectrum", "--bc", bc, "--format", "jsonl", "-o", str(out)]
    cmd += ["--points"] if points else []
    subprocess.run(cmd + [str(p) for p in paths], capture_output=True, text=True)
    rows = {}
    for line in out.read_text().splitlines():
        r = json.loads(line)
        if "eigenvalues" in r and len(r["eigenvalues"]) == 20:
            rows[Path(r["path"]).stem] = r
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data/full")
    ap.add_argument("--pairs", type=int, default=30)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    data = Path(args.data)
    bodies = np.load(data / "bodies.npy", mmap_mode="r")
    with np.load(data / "masks.npz") as z:
        faces = z["template/faces"]
    meta = load_split(args.data, "train")["meta"]
    ma, mb = load_masks(args.data, "train")
    rows = np.random.default_rng(args.seed).choice(len(meta), args.pairs, replace=False)
    with tempfile.TemporaryDirectory(prefix="specunion-cb-") as tmp_dir:
        tmp = Path(tmp_dir)
        names = []
        for i in rows:
            v = np.asarray(bodies[meta[i, 0], meta[i, 1]], dtype=np.float64)
            for side, m in (("a", ma[i]), ("b", mb[i])):
                sv, sf = submesh(v, faces, m)
                cloud = sample_surface(sv, sf, len(sv), np.random.default_rng([args.seed, int(i)]))
                name = f"{i}_{side}"
                none = np.zeros((0, 3), dtype=np.int32)
                (tmp / f"{name}_mesh.ply").write_bytes(ply_bytes(sv, sf))
                (tmp / f"{name}_vertices.ply").write_bytes(ply_bytes(sv, none))
                (tmp / f"{name}_random.ply").write_bytes(ply_bytes(cloud, none))
                names.append(name)
        for bc in ("dirichlet", "neumann"):
            mesh = run_binary([tmp / f"{n}_mesh.ply" for n in names], bc, False, tmp / "out.jsonl")
            for kind in ("vertices", "random"):
                got = run_binary([tmp / f"{n}_{kind}.ply" for n in names], bc, True, tmp / "out.jsonl")
                err, found, truth = [], 0, 0
                for n in names:
                    m, c = mesh.get(f"{n}_mesh"), got.get(f"{n}_{kind}")
                    if m is None or c is None:
                        continue
                    lm, lc = np.array(m["eigenvalues"]), np.array(c["eigenvalues"])
                    keep = lm > 1e-9 * lm.max()  # Neumann's zero
                    err.append(np.mean(np.abs(lc[keep] / lm[keep] - 1)))
                    found += c["boundary_vertices"]
                    truth += m["boundary_vertices"]
                line = f"{bc:9s} {kind:8s} parts {len(err):3d}  mean relative error {np.mean(err):6.1%}"
                if bc == "dirichlet":
                    line += f"  boundary points per mesh boundary vertex {found / max(truth, 1):.2f}"
                print(line, flush=True)


if __name__ == "__main__":
    main()
