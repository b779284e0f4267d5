"""Point-cloud inputs for the union report (the paper's Figure 8 setting): every test pair's two parts
given as point clouds sampled from the same surfaces, so the union model sees spectra of the robust
point-cloud Laplacian (`specunion spectrum` on a PLY without faces: k nearest neighbours, local
Delaunay fans, tufted cover; Dirichlet on the boundary the fans detect) while the truth stays the mesh
union's spectrum.

`python -m specunion_train.points --data data/full` writes `points.npz` (per test row: lam_a, lam_b and
an `ok` flag; a cloud whose spectrum fails is reported and its pair left out), which
`specunion_train.evaluate` reports as the `_points` rows; `--train` writes `points_train.npz`, the same for
the training pairs, which `specunion_train.train --points true` adds as training rows.

Each part is sampled uniformly by area with as many points as its mesh has vertices (the same
density), from a generator seeded by the row, so the clouds are reproducible.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from .data import SPLITS, DataConfig, load_masks, load_split
from .spectra import SpectrumCache, submesh

TEST_ROWS = [s for s in SPLITS if s != "train"]


def sample_surface(v: np.ndarray, f: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """n points uniform by area on the triangles (v, f)."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    t = rng.choice(len(f), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    return (1 - s)[:, None] * a[t] + (s * (1 - r2))[:, None] * b[t] + (s * r2)[:, None] * c[t]


def points_file(train: bool) -> str:
    """The file of the clouds' spectra: the training split's (the inputs of `train --points true`) or
    the test rows'."""
    return "points_train.npz" if train else "points.npz"


def build(data: str, jobs: int, seed: int = 0, train: bool = False,
          pairs: int | None = None) -> dict[str, np.ndarray]:
    """The clouds of every pair of the test rows, or of the training split with `train`, and their
    spectra, into `points_file(train)`. Row r's clouds are drawn from the generator seeded by (seed,
    r, pair, part), r the row's index in TEST_ROWS and len(TEST_ROWS) for the training split. With
    `pairs`, only that many pairs of each row, drawn by the generator seeded by (seed, r); the others
    get `ok` False (about 4 pairs/s on 2 cores: the 11,520 training pairs take 47 min)."""
    cfg = DataConfig()
    out = Path(data)
    bodies = np.load(out / "bodies.npy", mmap_mode="r")
    with np.load(out / "masks.npz") as z:
        faces = z["template/faces"]
    # Not the dataset's cache: its key is the file's content, and the point-cloud Laplacian's
    # boundary rule may change between binaries; the clouds are recomputed on every run (~7 min).
    cache = SpectrumCache(Path(tempfile.mkdtemp(prefix="specunion-points-")), cfg.recipe, jobs=jobs)
    arrays: dict[str, np.ndarray] = {}
    rows = [(len(TEST_ROWS), "train")] if train else list(enumerate(TEST_ROWS))
    for r, name in rows:
        t = time.time()
        meta = load_split(data, name)["meta"]
        ma, mb = load_masks(data, name)
        chosen = np.arange(len(meta))
        if pairs is not None and pairs < len(meta):
            chosen = np.sort(np.random.default_rng([seed, r]).choice(len(meta), pairs, replace=False))
        clouds = []
        for i in chosen:
            ident, pose = meta[i, :2]
            v = np.asarray(bodies[ident, pose], dtype=np.float64)
            for m in (ma[i], mb[i]):
                sv, sf = submesh(v, faces, m)
                rng = np.random.default_rng([seed, r, i, len(clouds) % 2])
                clouds.append((sample_surface(sv, sf, len(sv), rng), np.zeros((0, 3), dtype=np.int32)))
        lam, error = cache.compute_or_nan(clouds)
        if error:
            print(f"  {name}: {error[:300]}")
        lam_a, lam_b = (np.full((len(meta), cfg.recipe.k), np.nan) for _ in range(2))
        lam_a[chosen], lam_b[chosen] = lam[0::2], lam[1::2]
        ok = np.isfinite(lam_a).all(1) & np.isfinite(lam_b).all(1)
        arrays[f"{name}/lam_a"], arrays[f"{name}/lam_b"], arrays[f"{name}/ok"] = lam_a, lam_b, ok
        print(f"{name}: {len(chosen)} of {len(meta)} pairs, {int(len(chosen) - ok.sum())} left out, "
              f"{time.time() - t:.0f} s", flush=True)
    np.savez_compressed(out / points_file(train), **arrays)
    shutil.rmtree(cache.path.parent, ignore_errors=True)
    return arrays


def load_points(data: str, name: str) -> dict[str, np.ndarray] | None:
    """The point-cloud inputs of row `name` (a test row from `points.npz`, `train` from
    `points_train.npz`), or None when the file does not have it."""
    path = Path(data) / points_file(name == "train")
    if not path.exists():
        return None
    with np.load(path) as z:
        if f"{name}/ok" not in z.files:
            return None
        return {k: z[f"{name}/{k}"] for k in ("lam_a", "lam_b", "ok")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data/full")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--train", action="store_true",
                    help="the training split's clouds instead (→ points_train.npz, for train --points true)")
    ap.add_argument("--pairs", type=int, default=None,
                    help="only this many pairs per row, a seeded random subset (default: all)")
    args = ap.parse_args()
    build(args.data, args.jobs, args.seed, train=args.train, pairs=args.pairs)


if __name__ == "__main__":
    main()
