"""Build the union dataset from a seed: `python -m specunion_train.data --out data/full --seed 0`.

1. Bodies: identities (adult phenotypes) × poses (random joint rotations within anatomical limits; a
   pose is rejected when it has more edge–triangle crossings than the identity's rest pose).
2. Pair types on the template: scenario 1 (A ∪ B is the whole body: B is the complement of A widened by
   a geodesic overlap band) and scenario 2 (A, B overlap by more than 50 faces, A ∪ B is partial),
   made canonical for the left/right ambiguity (masks.canonical_pair).
3. Splits, as the paper: TEST B holds pair types whose union is never seen in training (no training
   union has IoU > 0.7 with it); TEST A holds unseen poses (3 per identity) and held-out pair types whose
   union is seen; known identities are in training, unknown ones are not. Every test pair also comes
   re-meshed: each input decimated on its own (quadric edge collapse, 70 % of the vertices).
4. Training masks are augmented (projection onto 40 template eigenfunctions, threshold in 0.15–0.85).
5. Spectra of every part and union from `specunion spectrum` (Dirichlet, k = 20, lumped), cached by mesh
   content. Output: `dataset.npz` (arrays per split) and `summary.json` (counts, sizes, times, hash).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import tempfile
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from . import masks as M
from .bodies import AnnyBodies, IntersectionChecker, lumped_mass, pose_ok, sample_phenotype, sample_pose
from .spectra import Recipe, SpectrumCache, find_binary, ply_bytes, submesh

SPLITS = ["train", "test_a/known", "test_a/unknown", "test_b/known", "test_b/unknown"]


@dataclass
class DataConfig:
    out: str = "data/full"
    seed: int = 0
    n_identities: int = 60
    n_unknown: int = 12  # identities never seen in training
    n_poses: int = 15
    n_test_poses: int = 3  # per identity, never seen in training
    n_pair_types: int = 1200  # many, so that enough survive the TEST B exclusion (IoU ≤ 0.7)
    p_scenario1: float = 0.4
    n_test_b_types: int = 30
    n_test_a_types: int = 20
    pairs_per_train_body: int = 10
    pairs_per_test_body: int = 2
    # Extra training pair types (scenario 2, drawn from their own streams after everything above, so the
    # test rows stay the same): at most this many candidates, kept by union area (at most
    # `extra_per_bin` unions in each bin of `extra_area_bins`, area fractions), and samples per training
    # body from the kept ones. Random pairs rarely have a small union (of 400 scenario-2 candidates,
    # 11 had one under 65 % of the body that passes TEST B's rule; 208 were over 75 %), and a model
    # cannot learn unions it never sees: the bins give every union size the same share.
    n_extra_types: int = 60000
    extra_area_bins: tuple[float, ...] = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
    extra_per_bin: int = 250
    extra_pairs_per_train_body: int = 10
    p_augment: float = 0.5
    n_triples: int = 100
    n_basis: int = 40
    remesh_keep: float = 0.7
    jobs: int = 2
    recipe: Recipe = field(default_factory=Recipe)


def small_config(out: str = "data/small", seed: int = 0) -> DataConfig:
    return DataConfig(out=out, seed=seed, n_identities=10, n_unknown=3, n_poses=6, n_test_poses=2,
                      n_pair_types=80, n_test_b_types=10, n_test_a_types=6, pairs_per_train_body=6,
                      n_triples=20, n_extra_types=400, extra_per_bin=10, extra_pairs_per_train_body=3)


# ---------------------------------------------------------------------------------------------------
# Bodies


_WORKER: dict = {}


def _identity_poses(args: tuple[dict, int, int, np.ndarray]) -> tuple[np.ndarray, int]:
    """Poses of one identity: draw, skin, keep those without self-intersection (see bodies.pose_ok)."""
    phen, n_poses, seed, part = args
    if "anny" not in _WORKER:
        import torch

        torch.set_num_threads(1)
        _WORKER["anny"] = AnnyBodies()
        _WORKER["checker"] = IntersectionChecker(_WORKER["anny"].template.faces)
    anny, checker = _WORKER["anny"], _WORKER["checker"]
    rng = np.random.default_rng(seed)
    base = checker.count(anny.bodies([phen], [{}])[0], part)
    kept: list[np.ndarray] = []
    tried = 0
    while len(kept) < n_poses:
        cands = [sample_pose(rng) for _ in range(4)]
        for v in anny.bodies([phen] * len(cands), cands):
            tried += 1
            if len(kept) < n_poses and pose_ok(checker, v, part, base):
                kept.append(v.astype(np.float32))
    return np.stack(kept), tried


def make_bodies(cfg: DataConfig, part: np.ndarray, rng: np.random.Generator, out: Path) -> tuple[np.ndarray, dict]:
    """(identities, poses, n, 3) float32 vertices, one worker process per job. Each identity is saved as
    it finishes (out/bodies/), so an interrupted build resumes where it stopped."""
    import multiprocessing as mp

    phen = [sample_phenotype(rng) for _ in range(cfg.n_identities)]
    seeds = rng.integers(2**63, size=cfg.n_identities)
    folder = out / "bodies"
    folder.mkdir(parents=True, exist_ok=True)
    todo = [i for i in range(cfg.n_identities) if not (folder / f"{i:03d}.json").exists()]
    jobs = [(phen[i], cfg.n_poses, int(seeds[i]), part) for i in todo]
    if jobs:
        with mp.get_context("fork").Pool(cfg.jobs) as pool:
            for i, r in zip(todo, pool.imap(_identity_poses, jobs)):
                np.save(folder / f"{i:03d}.npy", r[0])
                (folder / f"{i:03d}.json").write_text(json.dumps({"tried": r[1], "phenotype": phen[i]}))
                print(f"  identity {i + 1}/{cfg.n_identities}: {r[1]} poses tried", flush=True)
    bodies = np.stack([np.load(folder / f"{i:03d}.npy") for i in range(cfg.n_identities)])
    tried = int(sum(json.loads((folder / f"{i:03d}.json").read_text())["tried"] for i in range(cfg.n_identities)))
    return bodies, {"phenotypes": phen, "poses_tried": tried, "poses_kept": cfg.n_identities * cfg.n_poses}


# ---------------------------------------------------------------------------------------------------
# Pair types and splits


@dataclass
class PairType:
    scenario: int
    kind_a: str
    kind_b: str
    a: np.ndarray
    b: np.ndarray

    @property
    def u(self) -> np.ndarray:
        return self.a | self.b


def make_pair_types(cfg: DataConfig, g: M.Geometry, rng: np.random.Generator) -> list[PairType]:
    types: list[PairType] = []
    while len(types) < cfg.n_pair_types:
        ka, a = M.random_region(g, rng)
        if rng.random() < cfg.p_scenario1:
            b = M.dilate(g, ~a, rng.uniform(0.02, 0.08))
            if M.largest_piece(g, b).sum() != b.sum() or not (M.AREA_RANGE[0] <= g.area(b) <= M.AREA_RANGE[1]):
                continue
            a, b = M.canonical_pair(g, a, b, mirror_b=False)
            if not (a | b).all():
                continue
            types.append(PairType(1, ka, "complement", a, b))
        else:
            kb, b = M.random_region(g, rng)
            if (a & b).sum() <= 50:
                continue
            a, b = M.canonical_pair(g, a, b)
            if (a & b).sum() <= 50 or g.area(a | b) > 0.9:
                continue
            types.append(PairType(2, ka, kb, a, b))
    return types


def split_pair_types(cfg: DataConfig, g: M.Geometry, types: list[PairType],
                     rng: np.random.Generator) -> dict[str, list[int]]:
    """test_b: unions unseen in training; test_a: held out, but their union is seen; train: the rest."""
    ious = M.iou_matrix(np.stack([t.u for t in types]), g.areas)
    cand = [i for i, t in enumerate(types) if t.scenario == 2 and g.area(t.u) <= 0.65]
    rng.shuffle(cand)
    test_b: list[int] = []
    for i in cand:
        if len(test_b) == cfg.n_test_b_types:
            break
        test_b.append(i)
    rest = [i for i in range(len(types)) if i not in test_b and ious[i, test_b].max() <= 0.7]
    rng.shuffle(rest)
    test_a: list[int] = []
    train: list[int] = []
    for i in rest:
        if len(test_a) < cfg.n_test_a_types:
            test_a.append(i)
        else:
            train.append(i)
    # A held-out type whose union no training union resembles (IoU ≥ 0.7) is not a TEST A type.
    test_a = [i for i in test_a if ious[i, train].max() >= 0.7]
    return {"train": train, "test_a": test_a, "test_b": test_b}


# ---------------------------------------------------------------------------------------------------
# Samples


@dataclass
class Sample:
    split: str
    identity: int
    pose: int
    type_id: int
    a: np.ndarray
    b: np.ndarray
    augmented: bool = False


def augment(g: M.Geometry, t: PairType, basis: np.ndarray, mass: np.ndarray,
            rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray] | None:
    a = M.smooth(g, t.a, basis, mass, rng.uniform(0.15, 0.85))
    if t.scenario == 1:
        b = t.b | ~a  # keep A ∪ B the whole body
        b = M.largest_piece(g, b)
        if not (a | b).all():
            return None
    else:
        b = M.smooth(g, t.b, basis, mass, rng.uniform(0.15, 0.85))
        if (a & b).sum() <= 50:
            return None
    for m in (a, b):
        if not (M.AREA_RANGE[0] <= g.area(m) <= M.AREA_RANGE[1]):
            return None
    return a, b


def draw_samples(cfg: DataConfig, g: M.Geometry, types: list[PairType], name: str, idents, poses,
                 pool: list[int], per_body: int, aug: bool, basis: np.ndarray, mass: np.ndarray,
                 rng: np.random.Generator) -> list[Sample]:
    """`per_body` distinct pair types from `pool` on every (identity, pose); training ones augmented."""
    out: list[Sample] = []
    for i in idents:
        for p in poses:
            for t in rng.choice(pool, size=min(per_body, len(pool)), replace=False):
                t = int(t)
                a, b, did = types[t].a, types[t].b, False
                if aug and rng.random() < cfg.p_augment:
                    res = augment(g, types[t], basis, mass, rng)
                    if res is not None:
                        (a, b), did = res, True
                out.append(Sample(name, int(i), int(p), t, a, b, did))
    return out


def identity_sets(cfg: DataConfig) -> tuple[list[int], list[int]]:
    """(known, unknown) identities: the last n_unknown are never seen in training."""
    return (list(range(cfg.n_identities - cfg.n_unknown)),
            list(range(cfg.n_identities - cfg.n_unknown, cfg.n_identities)))


def make_samples(cfg: DataConfig, g: M.Geometry, types: list[PairType], split: dict[str, list[int]],
                 basis: np.ndarray, mass: np.ndarray, rng: np.random.Generator) -> list[Sample]:
    known, unknown = identity_sets(cfg)
    train_poses = list(range(cfg.n_poses - cfg.n_test_poses))
    test_poses = list(range(cfg.n_poses - cfg.n_test_poses, cfg.n_poses))
    all_poses = list(range(cfg.n_poses))

    def draw(name: str, idents, poses, pool: list[int], per_body: int, aug: bool) -> list[Sample]:
        return draw_samples(cfg, g, types, name, idents, poses, pool, per_body, aug, basis, mass, rng)

    seen_or_held = split["train"] + split["test_a"]
    return (draw("train", known, train_poses, split["train"], cfg.pairs_per_train_body, True)
            + draw("test_a/known", known, test_poses, seen_or_held, cfg.pairs_per_test_body, False)
            + draw("test_a/unknown", unknown, all_poses, seen_or_held, cfg.pairs_per_test_body, False)
            + draw("test_b/known", known, test_poses, split["test_b"], cfg.pairs_per_test_body, False)
            + draw("test_b/unknown", unknown, all_poses, split["test_b"], cfg.pairs_per_test_body, False))


_EXTRA_CHUNK = 2000


def _extra_candidates(args: tuple[DataConfig, int, int]) -> list[PairType]:
    """`n` scenario-2 pair types from the stream [seed, 2, chunk] (a worker process; `_WORKER["g"]`)."""
    cfg, chunk, n = args
    rng = np.random.default_rng([cfg.seed, 2, chunk])
    return make_pair_types(replace(cfg, n_pair_types=n, p_scenario1=0.0), _WORKER["g"], rng)


def make_extra_types(cfg: DataConfig, g: M.Geometry, test_b: list[PairType]) -> list[PairType]:
    """Scenario-2 training types, kept when their union has IoU ≤ 0.7 with every TEST B union and its
    mirror (a mirrored region has the same spectrum; TEST B's own rule) and its union-area bin is not
    full. Candidates come in chunks of `_EXTRA_CHUNK`, each from its own stream, one process per job,
    and are kept in chunk order, so the result depends on the seed only."""
    import multiprocessing as mp

    bins = np.asarray(cfg.extra_area_bins)
    room = np.full(len(bins) - 1, cfg.extra_per_bin)
    if cfg.n_extra_types <= 0 or room.sum() == 0:
        return []
    held_out = M.with_mirrors(g, np.stack([t.u for t in test_b]))
    sizes = [min(_EXTRA_CHUNK, cfg.n_extra_types - s) for s in range(0, cfg.n_extra_types, _EXTRA_CHUNK)]
    kept: list[PairType] = []
    _WORKER["g"] = g
    with mp.get_context("fork").Pool(cfg.jobs) as pool:
        for chunk in pool.imap(_extra_candidates, [(cfg, c, n) for c, n in enumerate(sizes)]):
            ok = M.unseen(np.stack([t.u for t in chunk]), held_out, g.areas)
            for t, fresh in zip(chunk, ok):
                j = int(np.searchsorted(bins, g.area(t.u), side="right")) - 1
                if fresh and 0 <= j < len(room) and room[j] > 0:
                    room[j] -= 1
                    kept.append(t)
            if room.sum() == 0:
                pool.terminate()
                break
    return kept


def make_triples(cfg: DataConfig, g: M.Geometry, rng: np.random.Generator) -> list[tuple[int, int, np.ndarray, ...]]:
    """Chains A, B, C (A ∩ B and B ∩ C of more than 50 faces) on test poses, for associativity."""
    out = []
    while len(out) < cfg.n_triples:
        _, a = M.random_region(g, rng)
        _, b = M.random_region(g, rng)
        _, c = M.random_region(g, rng)
        if (a & b).sum() <= 50 or (b & c).sum() <= 50:
            continue
        i = int(rng.integers(cfg.n_identities))
        p = int(rng.integers(cfg.n_poses - cfg.n_test_poses, cfg.n_poses))
        out.append((i, p, a, b, c))
    return out


def remesh(v: np.ndarray, f: np.ndarray, keep: float) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse to about `keep` of the vertices, the boundary kept (so the area is too)."""
    import fast_simplification

    target = int(round(len(f) * keep))
    pv, pf = fast_simplification.simplify(v.astype(np.float64), f.astype(np.int32), target_count=target,
                                          preserve_border=True)
    return pv, pf.astype(np.int32)


# ---------------------------------------------------------------------------------------------------
# The build


def template_basis(cfg: DataConfig, v: np.ndarray, f: np.ndarray, out: Path) -> tuple[np.ndarray, np.ndarray]:
    """The first n_basis eigenfunctions of the template (from the Rust binary) and its lumped mass."""
    path = out / "template_basis.npy"
    if not path.exists():
        with tempfile.TemporaryDirectory() as tmp:
            mesh = Path(tmp) / "template.ply"
            mesh.write_bytes(ply_bytes(v, f))
            subprocess.run([str(find_binary()), "spectrum", "-k", str(cfg.n_basis), "--bc", "neumann",
                            "--format", "json", "--vectors", str(path), str(mesh)],
                           check=True, capture_output=True)
    return np.load(path), lumped_mass(v, f)


def make_layout(cfg: DataConfig, g: M.Geometry, tpl, out: Path) -> tuple[list[PairType], dict[str, list[int]],
                                                                  list[Sample], list]:
    """Pair types, splits, samples and triples: everything drawn from the seed (the bodies use their own
    stream), so that `--masks-only` reproduces a built dataset's masks exactly."""
    rng = np.random.default_rng(cfg.seed)
    basis, mass = template_basis(cfg, tpl.rest, tpl.faces, out)
    types = make_pair_types(cfg, g, rng)
    split = split_pair_types(cfg, g, types, rng)
    samples = make_samples(cfg, g, types, split, basis, mass, rng)
    triples = make_triples(cfg, g, rng)
    if cfg.n_extra_types and cfg.extra_pairs_per_train_body:
        extra_rng = np.random.default_rng([cfg.seed, 2])
        extra = make_extra_types(cfg, g, [types[i] for i in split["test_b"]])
        ids = list(range(len(types), len(types) + len(extra)))
        types = types + extra
        split["train"] = split["train"] + ids
        split["train_extra"] = ids
        known, _ = identity_sets(cfg)
        samples += draw_samples(cfg, g, types, "train", known, range(cfg.n_poses - cfg.n_test_poses), ids,
                                cfg.extra_pairs_per_train_body, True, basis, mass, extra_rng)
    return types, split, samples, triples


LAYOUT_FILE = "layout.npz"


def layout_key(cfg: DataConfig, tpl) -> str:
    """What `make_layout` draws from: the config (less where it writes and how many jobs), the template,
    and the code that draws it (this file and masks.py: any edit there draws the layout anew)."""
    config = {k: v for k, v in asdict(cfg).items() if k not in ("out", "jobs")}
    h = hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode())
    h.update(np.ascontiguousarray(tpl.faces, dtype=np.int64).tobytes())
    h.update(np.ascontiguousarray(tpl.rest, dtype=np.float64).tobytes())
    for source in (Path(__file__), Path(M.__file__)):
        h.update(source.read_bytes())
    return h.hexdigest()


def _packed(masks: list[np.ndarray], n_faces: int) -> np.ndarray:
    return np.packbits(np.stack(masks), axis=1) if masks else np.zeros((0, (n_faces + 7) // 8), np.uint8)


def _unpacked(bits: np.ndarray, n_faces: int) -> list[np.ndarray]:
    return list(np.unpackbits(bits, axis=1, count=n_faces).astype(bool))


def save_layout(path: Path, key: str, layout: tuple, n_faces: int) -> None:
    """`make_layout`'s result as one npz (face masks bit-packed), written atomically, so that a build
    that stops (after the bodies and masks, during the spectra) resumes without drawing the masks again."""
    types, split, samples, triples = layout
    arrays = {
        "key": np.array(key), "n_faces": np.array(n_faces),
        "types/scenario": np.array([t.scenario for t in types], dtype=np.int64),
        "types/kinds": np.array(json.dumps([[t.kind_a, t.kind_b] for t in types])),
        "types/a": _packed([t.a for t in types], n_faces), "types/b": _packed([t.b for t in types], n_faces),
        "split": np.array(json.dumps(split)),
        "samples/split": np.array(json.dumps([s.split for s in samples])),
        "samples/meta": np.array([[s.identity, s.pose, s.type_id, int(s.augmented)] for s in samples],
                                 dtype=np.int64).reshape(-1, 4),
        "samples/a": _packed([s.a for s in samples], n_faces), "samples/b": _packed([s.b for s in samples], n_faces),
        "triples/ip": np.array([[i, p] for i, p, *_ in triples], dtype=np.int64).reshape(-1, 2),
        **{f"triples/{name}": _packed([t[2 + j] for t in triples], n_faces) for j, name in enumerate("abc")},
    }
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, **arrays)
    tmp.replace(path)


def load_layout(path: Path, key: str, n_faces: int) -> tuple | None:
    """The layout saved by `save_layout` if it was drawn with the same `layout_key`, else None."""
    if not path.exists():
        return None
    with np.load(path) as z:
        if str(z["key"]) != key or int(z["n_faces"]) != n_faces:
            return None
        kinds = json.loads(str(z["types/kinds"]))
        types = [PairType(int(sc), ka, kb, a, b) for sc, (ka, kb), a, b in zip(
            z["types/scenario"], kinds, _unpacked(z["types/a"], n_faces), _unpacked(z["types/b"], n_faces))]
        split = json.loads(str(z["split"]))
        samples = [Sample(name, int(i), int(p), int(t), a, b, bool(aug)) for name, (i, p, t, aug), a, b in zip(
            json.loads(str(z["samples/split"])), z["samples/meta"], _unpacked(z["samples/a"], n_faces),
            _unpacked(z["samples/b"], n_faces))]
        triples = [(int(i), int(p), a, b, c) for (i, p), a, b, c in zip(
            z["triples/ip"], *(_unpacked(z[f"triples/{name}"], n_faces) for name in "abc"))]
    return types, split, samples, triples


def sample_meta(samples: list[Sample], types: list[PairType] | None = None) -> np.ndarray:
    """(n, 5) identity, pose, type id, scenario, augmented: the `meta` array of dataset.npz."""
    return np.array([[s.identity, s.pose, s.type_id, types[s.type_id].scenario if types else -1, int(s.augmented)]
                     for s in samples], dtype=np.int64)


def save_masks(out: Path, samples: list[Sample], tpl, g: M.Geometry) -> None:
    """`masks.npz`: per split the face masks of A and B (bit-packed rows, aligned with dataset.npz) and
    the template (rest vertices in metres, faces, the left/right vertex and face maps), for the
    localization model."""
    arrays: dict[str, np.ndarray] = {
        "template/rest": tpl.rest.astype(np.float64), "template/faces": tpl.faces.astype(np.int32),
        "template/vertex_sym": g.vertex_sym.astype(np.int64), "template/face_sym": g.face_sym.astype(np.int64),
    }
    for name in SPLITS:
        sel = [s for s in samples if s.split == name]
        arrays[f"{name}/a"] = np.packbits(np.stack([s.a for s in sel]), axis=1)
        arrays[f"{name}/b"] = np.packbits(np.stack([s.b for s in sel]), axis=1)
        arrays[f"{name}/meta"] = sample_meta(sel)
    np.savez_compressed(out / "masks.npz", **arrays)


def load_masks(path: str | Path, name: str) -> tuple[np.ndarray, np.ndarray]:
    """The (n, faces) boolean masks of A and B for the rows of split `name` (a `_remeshed` split shares
    its original's masks)."""
    name = name.replace("_remeshed", "")
    with np.load(Path(path) / "masks.npz") as z:
        nf = len(z["template/faces"])
        return (np.unpackbits(z[f"{name}/a"], axis=1, count=nf).astype(bool),
                np.unpackbits(z[f"{name}/b"], axis=1, count=nf).astype(bool))


def masks_only(cfg: DataConfig) -> None:
    """Write `masks.npz` for a dataset built before masks were saved; checks the rows against its meta."""
    out = Path(cfg.out)
    tpl = AnnyBodies().template
    g = M.build_geometry(tpl)
    _, _, samples, _ = make_layout(cfg, g, tpl, out)
    with np.load(out / "dataset.npz") as z:
        for name in SPLITS:
            got = sample_meta([s for s in samples if s.split == name])
            want = z[f"{name}/meta"]
            if got.shape != want.shape or not (got[:, [0, 1, 2, 4]] == want[:, [0, 1, 2, 4]]).all():
                raise SystemExit(f"{out}: the masks drawn from seed {cfg.seed} do not match the rows of {name}")
    save_masks(out, samples, tpl, g)
    print(f"wrote {out / 'masks.npz'} ({(out / 'masks.npz').stat().st_size / 1e6:.1f} MB)")


def build(cfg: DataConfig) -> dict:
    t0 = time.time()
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    anny = AnnyBodies()
    tpl = anny.template
    g = M.build_geometry(tpl)
    _, _, sym_err = M.symmetry_map(tpl.rest, tpl.faces)
    print(f"template: {len(tpl.keep)} vertices, {len(tpl.faces)} faces, area {g.total_area:.4f} m², "
          f"symmetry map residual {sym_err:.2e} m")
    timings = {}

    bodies_path = out / "bodies.npy"
    meta_path = out / "bodies.json"
    t = time.time()
    if bodies_path.exists():
        bodies = np.load(bodies_path)
        body_meta = json.loads(meta_path.read_text())
    else:
        bodies, body_meta = make_bodies(cfg, g.part, np.random.default_rng([cfg.seed, 1]), out)
        np.save(bodies_path, bodies)
        meta_path.write_text(json.dumps(body_meta))
    timings["bodies_s"] = time.time() - t
    print(f"bodies: {bodies.shape[0]} identities × {bodies.shape[1]} poses "
          f"({body_meta['poses_tried']} poses tried), {timings['bodies_s']:.0f} s")

    t = time.time()
    key = layout_key(cfg, tpl)
    layout = load_layout(out / LAYOUT_FILE, key, len(tpl.faces))
    drawn = layout is None
    if layout is None:
        layout = make_layout(cfg, g, tpl, out)
        save_layout(out / LAYOUT_FILE, key, layout, len(tpl.faces))
    types, split, samples, triples = layout
    save_masks(out, samples, tpl, g)
    timings["masks_s"] = time.time() - t
    print(f"pair types: {len(types)} (scenario 1: {sum(t.scenario == 1 for t in types)}); "
          f"train {len(split['train'])} (scenario 2: {sum(types[i].scenario == 2 for i in split['train'])}), "
          f"test_a {len(split['test_a'])}, test_b {len(split['test_b'])}; "
          f"{timings['masks_s']:.0f} s" + ("" if drawn else f" (the layout from {out / LAYOUT_FILE})"))

    # Every mesh whose spectrum is needed, by key; spectra computed in batches.
    t = time.time()
    cache = SpectrumCache(out / "cache", cfg.recipe, jobs=cfg.jobs)
    faces = tpl.faces
    need: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}

    def part(i: int, p: int, mask: np.ndarray, remeshed: bool = False) -> tuple:
        key = (i, p, hashlib.sha1(np.packbits(mask).tobytes()).hexdigest(), remeshed)
        if key not in need:
            v, f = submesh(bodies[i, p].astype(np.float64), faces, mask)
            need[key] = remesh(v, f, cfg.remesh_keep) if remeshed else (v, f)
        return key

    full = np.ones(len(faces), dtype=bool)
    rows = []
    for s in samples:
        ka, kb, ku = part(s.identity, s.pose, s.a), part(s.identity, s.pose, s.b), part(s.identity, s.pose, s.a | s.b)
        kr = None
        if s.split != "train":
            kr = (part(s.identity, s.pose, s.a, True), part(s.identity, s.pose, s.b, True))
        rows.append((s, ka, kb, ku, kr))
    trip_keys = [tuple(part(i, p, m) for m in (a, b, c, a | b, b | c, a | b | c)) for i, p, a, b, c in triples]
    full_keys = [part(i, p, full) for i in range(bodies.shape[0]) for p in range(bodies.shape[1])]
    keys = list(need)
    spectra: dict[tuple, np.ndarray] = {}
    batch = 400
    for j in range(0, len(keys), batch):
        chunk = keys[j:j + batch]
        for k, lam in zip(chunk, cache.compute([need[k] for k in chunk])):
            spectra[k] = lam
        print(f"  spectra {min(j + batch, len(keys))}/{len(keys)} ({cache.computed} computed, "
              f"{time.time() - t:.0f} s)", flush=True)
    timings["spectra_s"] = time.time() - t

    arrays: dict[str, np.ndarray] = {}
    for name in SPLITS:
        sel = [r for r in rows if r[0].split == name]
        arrays[f"{name}/lam_a"] = np.stack([spectra[r[1]] for r in sel])
        arrays[f"{name}/lam_b"] = np.stack([spectra[r[2]] for r in sel])
        arrays[f"{name}/lam_u"] = np.stack([spectra[r[3]] for r in sel])
        arrays[f"{name}/meta"] = np.array([[r[0].identity, r[0].pose, r[0].type_id, types[r[0].type_id].scenario,
                                            int(r[0].augmented)] for r in sel], dtype=np.int64)
        if name != "train":
            arrays[f"{name}_remeshed/lam_a"] = np.stack([spectra[r[4][0]] for r in sel])
            arrays[f"{name}_remeshed/lam_b"] = np.stack([spectra[r[4][1]] for r in sel])
            arrays[f"{name}_remeshed/lam_u"] = arrays[f"{name}/lam_u"]
            arrays[f"{name}_remeshed/meta"] = arrays[f"{name}/meta"]
    arrays["triples/lam"] = np.stack([np.stack([spectra[k] for k in ks]) for ks in trip_keys])
    arrays["full/lam"] = np.stack([spectra[k] for k in full_keys]).reshape(bodies.shape[0], bodies.shape[1], -1)
    h = hashlib.sha256()
    for k in ("train/lam_a", "train/lam_b", "train/lam_u"):
        h.update(np.ascontiguousarray(arrays[k]).tobytes())
    train_hash = h.hexdigest()
    np.savez_compressed(out / "dataset.npz", **arrays)

    # Near-isometry: the whole body's spectrum across poses of one identity and across identities.
    fl = arrays["full/lam"][:, :, 1:]  # λ_1 = 0 for the closed body
    within = float(np.mean(fl.std(axis=1) / fl.mean(axis=1)))
    across = float(np.mean(fl.mean(axis=1).std(axis=0) / fl.mean(axis=(0, 1))))
    areas_vs = [len(need[k][0]) for k in keys]
    summary = {
        "config": {**asdict(cfg), "recipe": asdict(cfg.recipe)},
        "counts": {name: int(len(arrays[f"{name}/meta"])) for name in SPLITS},
        "pair_types": {k: len(v) for k, v in split.items()},
        "triples": len(triples),
        "meshes": len(keys),
        "mesh_vertices": {"min": int(min(areas_vs)), "mean": float(np.mean(areas_vs)), "max": int(max(areas_vs))},
        "spectra_computed_now": cache.computed,
        "near_isometry": {"within_identity_rel_std": within, "across_identities_rel_std": across},
        "train_hash": train_hash,
        "timings_s": {**timings, "total_s": time.time() - t0},
        "bytes": {"dataset.npz": (out / "dataset.npz").stat().st_size, "bodies.npy": bodies_path.stat().st_size},
        "symmetry_residual_m": sym_err,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps({k: summary[k] for k in summary if k != "config"}, indent=2))
    return summary


def load_split(path: str | Path, name: str) -> dict[str, np.ndarray]:
    with np.load(Path(path) / "dataset.npz") as z:
        return {k.split("/")[-1]: z[k] for k in z.files if k.startswith(name + "/")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--small", action="store_true", help="a small dataset for a quick end-to-end run")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--extra-types", type=int, default=None,
                    help="candidate extra training pair types (default 60000, fewer when every union-area "
                         "bin fills first; 0: the dataset without them, on which the runs marked v1 in "
                         "README.md were trained)")
    ap.add_argument("--masks-only", action="store_true",
                    help="only write masks.npz for the dataset already in --out (no spectra)")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    cfg = small_config(seed=args.seed) if args.small else DataConfig(seed=args.seed)
    if args.out:
        cfg.out = args.out
    cfg.jobs = args.jobs
    if args.extra_types is not None:
        cfg.n_extra_types = args.extra_types
    if args.masks_only:
        masks_only(cfg)
    else:
        build(cfg)


if __name__ == "__main__":
    main()
