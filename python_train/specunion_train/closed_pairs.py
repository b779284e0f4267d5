"""More training pairs whose union is the whole body: `python -m specunion_train.closed_pairs --data data/strat`
→ `<data>/closed_train.npz`, used by `train.py --closed true`.

The dataset's training split has 226 scenario-1 pair types (the union is the whole body). On fresh ones
(the retrieval report's queries, from the same generator) the shipped model is 2.5 % off per eigenvalue in
the median but 25 % or more on one query in ten, almost all plane cuts through the trunk with their
complement, whose union it takes for an open surface (`retrieval_errors.py`). Whether that is too few such
types seen in training is what these rows test: `--types` fresh scenario-1 types from their own stream
(`[seed, 7]`, so the dataset's layout and every test row stay as they are), none whose two parts both
resemble a TEST A type's (IoU ≥ `--max-iou` for A and for B), drawn `--per-body` times per training body
(known identities, training poses; not augmented, so the union stays the whole body). The truth of every
row is that body's own spectrum (`full/lam`); the parts' spectra come from the binary through the
dataset's cache.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from . import masks as M
from .built import load_built
from .data import LAYOUT_FILE, DataConfig, draw_samples, identity_sets, layout_key, load_layout, make_pair_types
from .spectra import SpectrumCache, submesh

FILE = "closed_train.npz"


def fresh_types(g: M.Geometry, n: int, seed: int, held_out: list, max_iou: float) -> list:
    """`n` scenario-1 pair types from the stream [seed, 7], less those whose parts both resemble a
    held-out type's parts (IoU ≥ max_iou for A and for B)."""
    rng = np.random.default_rng([seed, 7])
    types = make_pair_types(DataConfig(n_pair_types=n, p_scenario1=1.0), g, rng)
    if not held_out:
        return types
    iou = {side: M.iou_matrix(np.stack([getattr(t, side) for t in types]), g.areas,
                              np.stack([getattr(t, side) for t in held_out])) for side in "ab"}
    close = (np.minimum(iou["a"], iou["b"]) >= max_iou).any(axis=1)
    return [t for t, c in zip(types, close) if not c]


def near_duplicates(g: M.Geometry, queries: list, reference: list, iou: float = 0.9) -> int:
    """How many of `queries` have a type in `reference` whose parts both overlap theirs by IoU ≥ `iou`."""
    best = np.minimum(*(M.iou_matrix(np.stack([getattr(t, side) for t in queries]), g.areas,
                                     np.stack([getattr(t, side) for t in reference])) for side in "ab"))
    return int((best.max(axis=1) >= iou).sum())


def load_closed(data: str | Path) -> dict[str, np.ndarray] | None:
    path = Path(data) / FILE
    if not path.exists():
        return None
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data/strat")
    ap.add_argument("--types", type=int, default=1000)
    ap.add_argument("--per-body", type=int, default=10)
    ap.add_argument("--max-iou", type=float, default=0.9)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--retrieval-seed", type=int, default=1,
                    help="the seed of retrieval.py's query types, to count how many of them these resemble")
    args = ap.parse_args()
    t0 = time.time()
    data = Path(args.data)
    built = load_built(data)
    summary, cfg, tpl, g = built.summary, built.cfg, built.tpl, built.g
    layout = load_layout(data / LAYOUT_FILE, layout_key(cfg, tpl), len(tpl.faces))
    if layout is None:
        raise SystemExit(f"{data / LAYOUT_FILE}: missing or drawn by other code; build the dataset first")
    types, split, _, _ = layout
    held_out = [types[i] for i in split["test_a"] if types[i].scenario == 1]
    fresh = fresh_types(g, args.types, cfg.seed, held_out, args.max_iou)
    print(f"{len(fresh)} fresh scenario-1 types ({args.types - len(fresh)} left out as too close to one of "
          f"{len(held_out)} TEST A types), {time.time() - t0:.0f} s", flush=True)
    # retrieval.py's query pool (its --seed): how many of its types have a near-copy here, and in the
    # training split's own whole-body types (which every model trained on).
    pool = make_pair_types(DataConfig(n_pair_types=200, p_scenario1=1.0), g,
                           np.random.default_rng(args.retrieval_seed))
    seen = [types[i] for i in split["train"] if types[i].scenario == 1]
    print(f"retrieval query types (seed {args.retrieval_seed}) with a type whose parts both have IoU ≥ 0.9: "
          f"{near_duplicates(g, pool, fresh)} of {len(pool)} among these, "
          f"{near_duplicates(g, pool, seen)} among the training split's {len(seen)}", flush=True)
    known, _ = identity_sets(cfg)
    poses = range(cfg.n_poses - cfg.n_test_poses)
    samples = draw_samples(cfg, g, fresh, "train", known, poses, list(range(len(fresh))), args.per_body, False,
                           np.zeros(0), np.zeros(0), np.random.default_rng([cfg.seed, 8]))
    bodies = np.load(data / "bodies.npy", mmap_mode="r")
    with np.load(data / "dataset.npz") as z:
        full = z["full/lam"]
    cache = SpectrumCache(data / "cache", cfg.recipe, jobs=args.jobs)
    lam_a, lam_b = [], []
    for j in range(0, len(samples), 200):
        chunk = samples[j:j + 200]
        meshes = []
        for s in chunk:
            v = bodies[s.identity, s.pose].astype(np.float64)
            meshes += [submesh(v, tpl.faces, s.a), submesh(v, tpl.faces, s.b)]
        lams = cache.compute(meshes)
        lam_a += lams[0::2]
        lam_b += lams[1::2]
        print(f"  pairs {min(j + 200, len(samples))}/{len(samples)}, {time.time() - t0:.0f} s", flush=True)
    meta = np.array([[s.identity, s.pose, s.type_id] for s in samples], dtype=np.int64)
    np.savez_compressed(data / FILE, lam_a=np.array(lam_a), lam_b=np.array(lam_b),
                        lam_u=full[meta[:, 0], meta[:, 1]], meta=meta,
                        train_hash=np.array(summary["train_hash"]))
    print(f"wrote {data / FILE}: {len(samples)} pairs of {len(fresh)} types, {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
