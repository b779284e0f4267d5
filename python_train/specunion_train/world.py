"""The wide-world dataset: many identities over anny's whole shape space, depth-camera views, parts in
several pieces, every part meshed on its own. `python -m specunion_train.world --out data/world`.

Why: the models trained on `data.py`'s dataset (48 identities over six phenotype parameters, the
template's connectivity, single-piece regions with smooth cuts) fell apart on real scans, which keep
none of those restrictions. Spectra vary far less across poses of one identity than across identities
(RESULTS.md, *Dataset*: near-isometry), so this build buys identities (2 poses each) instead of poses.

Identities (`bodies.sample_world_phenotype`), in three groups, each identity drawn from its own
streams (`[seed, group, index, 0]` its phenotype, `[..., 1]` its poses and parts), so that asking for
more identities later keeps every earlier one:
- `train`: outside TEST C's region; the training rows.
- `val`: the same distribution, never trained on: in-distribution held-out identities.
- `test_c`: TEST C, identities from the region no training identity comes from (the tallest and
  heaviest: height + weight ≥ `bodies.TEST_C_SIZE`).

Per posed body (`build_shard`), masks on the template's faces, so that a union is the OR of its parts:
- `cover`: a region of `masks.random_region` and the complement widened by a geodesic band, *not*
  reduced to its largest piece (the complement of a torso band is a head with arms and the legs);
  A ∪ B is the whole body.
- `cuts`: two overlapping regions of `masks.random_region` (the old scenario 2, canonical pair).
- `views`: three depth-camera views (`views.py`) at azimuths 90–200° apart; pairs (1, 2), (2, 3) and
  the triple.
- `chain`: three overlapping cut regions, for U(U(a, b), c).
Each part is meshed on its own (`remesh_part`: isotropic remeshing, gpytoolbox's Botsch–Kobbelt, at a
random target edge length 0.9–1.9× the part's mean edge): every part of the held-out groups, a share
`p_remesh_train` of the training parts. Unions and the complete body keep the template's mesh (they are
targets, not inputs).

Point clouds (`build_points`, a second stage): every part of the held-out identities and of the first
`n_points_train` training identities also sampled as a point cloud from the same surface, its spectrum
by the point-cloud Laplacian (`points/GROUP-INDEX.npz`); the `*_points` rows are the same pairs with
both parts given so.

Spectra: `specunion spectrum` (Dirichlet, k = 20, lumped), the project's one definition. Each identity is
one shard (`shards/GROUP-INDEX.npz`, written when all its spectra are in): a stopped build resumes at
the first missing shard (then the first missing cloud file), and `assemble` (run at the end of every
build) turns whatever shards exist into `dataset.npz` (train.py's format, plus each row's
complete-body spectrum, coverage and input areas) and `summary.json`.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing as mp
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from . import masks as M
from . import views as V
from .bodies import (AnnyBodies, IntersectionChecker, body_local_changes, face_areas, pose_ok,
                     sample_pose, sample_world_phenotype)
from .spectra import Recipe, SpectrumCache, submesh

GROUPS = {"train": 0, "val": 1, "test_c": 2}
KINDS = ["cover", "cuts", "views", "chain_ab", "chain_abc", "views3"]  # `meta` column 2 of a row
COMPLETE_COVERAGE = 0.6  # the completion rows: parts that cover at least this share of the body


@dataclass
class WorldConfig:
    out: str = "data/world"
    seed: int = 0
    n_train: int = 1000
    n_val: int = 40
    n_test_c: int = 40
    n_poses: int = 2
    p_remesh_train: float = 0.5
    remesh_range: tuple[float, float] = (0.9, 1.9)  # target edge length over the part's mean edge
    min_remeshed_vertices: int = 300
    n_points_train: int = 300  # training identities whose parts also come as point clouds (`build_points`)
    jobs: int = 2
    recipe: Recipe = field(default_factory=Recipe)


# ---------------------------------------------------------------------------------------------------
# Parts of one posed body


@dataclass
class Part:
    kind: str
    mask: np.ndarray  # (F,) bool on the template's faces
    remeshed: bool


def cover_pair(g: M.Geometry, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A region and its complement widened by a 2–8 cm geodesic band, in as many pieces as it has."""
    while True:
        _, a = M.random_region(g, rng)
        b = M.dilate(g, ~a, rng.uniform(0.02, 0.08))
        if M.AREA_RANGE[0] <= g.area(b) <= M.AREA_RANGE[1] and (a | b).all():
            return M.canonical_pair(g, a, b, mirror_b=False)


def cut_pair(g: M.Geometry, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Two regions overlapping by more than 50 faces (data.py's scenario 2)."""
    while True:
        _, a = M.random_region(g, rng)
        _, b = M.random_region(g, rng)
        if (a & b).sum() > 50:
            a, b = M.canonical_pair(g, a, b)
            if (a & b).sum() > 50:
                return a, b


def cut_chain(g: M.Geometry, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    while True:
        a, b, c = (M.random_region(g, rng)[1] for _ in range(3))
        if (a & b).sum() > 50 and ((a | b) & c).sum() > 50 and not (a | b).all():
            return a, b, c


def three_views(v: np.ndarray, g: M.Geometry, rng: np.random.Generator) -> list[np.ndarray]:
    """Three views whose azimuths are 90–200° apart in turn; each view holds at least 5 % of the body."""
    while True:
        out = [V.view_mask(v, g.faces, V.camera_around(v, az, rng), g.adj, g.areas)
               for az in V.view_azimuths(rng, 3)]
        if all(g.area(m) >= 0.05 for m in out):
            return out


def coincident_vertices(v: np.ndarray) -> bool:
    """Whether two vertices share a position (to 1e-9 of the mesh's extent)."""
    q = np.round(v / max(float(np.ptp(v)), 1e-30) * 1e9)
    return len(np.unique(q, axis=0)) < len(v)


def remesh_part(v: np.ndarray, f: np.ndarray, rng: np.random.Generator, cfg: WorldConfig
                ) -> tuple[np.ndarray, np.ndarray, bool]:
    """Isotropic remeshing (Botsch–Kobbelt, projected onto the part; its boundary vertices stay) at a
    random target edge length; the part as it was when that leaves fewer than `min_remeshed_vertices`
    vertices. Returns (vertices, faces, remeshed). 5 iterations: on three body parts 10 cost twice the
    time for the same edges (mean within 0.2 %, spread std/mean 0.16–0.24 within 0.003)."""
    import gpytoolbox

    h = np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1).mean() * rng.uniform(*cfg.remesh_range)
    try:
        rv, rf = gpytoolbox.remesh_botsch(v.astype(np.float64), f.astype(np.int32), i=5, h=float(h))
    except Exception:  # a part gpytoolbox cannot remesh keeps the template's mesh
        return v, f, False
    # It can leave an edge in three faces, or two vertices at one point, which the binary's welding
    # turns into such an edge (one part in each of 6 of the first 1,080 identities failed in the
    # binary so; the one examined had two coincident vertices).
    if (len(rv) < cfg.min_remeshed_vertices or len(rf) == 0 or face_areas(rv, rf).min() <= 0
            or len(gpytoolbox.non_manifold_edges(rf)) > 0 or coincident_vertices(rv)):
        return v, f, False
    return rv, rf.astype(np.int32), True


# ---------------------------------------------------------------------------------------------------
# One identity: a shard


_WORKER: dict = {}


def _worker_state() -> dict:
    if "anny" not in _WORKER:
        import torch

        torch.set_num_threads(1)
        anny = AnnyBodies(world=True)
        _WORKER["anny"] = anny
        _WORKER["g"] = M.build_geometry(anny.template)
        _WORKER["checker"] = IntersectionChecker(anny.template.faces)
        _WORKER["local"] = body_local_changes(anny.model.local_change_labels)
    return _WORKER


def identity_phenotype(cfg: WorldConfig, group: str, index: int, local_labels: list[str]) -> dict:
    rng = np.random.default_rng([cfg.seed, GROUPS[group], index, 0])
    return sample_world_phenotype(rng, local_labels, test_c=group == "test_c")


def posed_bodies(cfg: WorldConfig, group: str, index: int
                 ) -> tuple[dict, np.random.Generator, list[np.ndarray], int]:
    """One identity's phenotype and `n_poses` posed bodies (poses that cross themselves redrawn), the
    parts' generator as the poses left it, and the poses tried. Deterministic in (seed, group, index):
    the clouds of `build_points` are sampled from the very bodies `build_shard` cut."""
    w = _worker_state()
    anny, g, checker = w["anny"], w["g"], w["checker"]
    phen = identity_phenotype(cfg, group, index, w["local"])
    rng = np.random.default_rng([cfg.seed, GROUPS[group], index, 1])
    base = checker.count(anny.bodies([phen], [{}])[0], g.part)
    bodies: list[np.ndarray] = []
    tried = 0
    while len(bodies) < cfg.n_poses:
        cands = [sample_pose(rng) for _ in range(2)]
        for v in anny.bodies([phen] * len(cands), cands):
            tried += 1
            if len(bodies) < cfg.n_poses and pose_ok(checker, v, g.part, base):
                bodies.append(v.astype(np.float64))
        if tried > 40 and not bodies:  # an identity whose every pose crosses itself: its rest pose
            bodies.append(anny.bodies([phen], [{}])[0].astype(np.float64))
    return phen, rng, bodies, tried


def build_shard(cfg: WorldConfig, group: str, index: int) -> dict[str, np.ndarray]:
    """Every part, pair and triple of one identity's `n_poses` bodies, with their spectra."""
    w = _worker_state()
    g, faces = w["g"], w["anny"].template.faces
    phen, rng, bodies, tried = posed_bodies(cfg, group, index)
    p_remesh = cfg.p_remesh_train if group == "train" else 1.0

    meshes: list[tuple[np.ndarray, np.ndarray]] = []
    parts: list[dict] = []  # per part: pose, kind, mask, remeshed, vertices
    pairs: list[tuple] = []  # pose, part a, part b, kind, index of the union mesh
    triples: list[tuple] = []  # pose, a, b, c, kind, mesh of a ∪ b, mesh of a ∪ b ∪ c
    full: list[int] = []
    unions: dict[tuple[int, bytes], int] = {}

    def template_mesh(p: int, mask: np.ndarray) -> int:
        key = (p, np.packbits(mask).tobytes())
        if key not in unions:
            unions[key] = len(meshes)
            meshes.append(submesh(bodies[p], faces, mask))
        return unions[key]

    def part(p: int, kind: str, mask: np.ndarray) -> int:
        v, f = submesh(bodies[p], faces, mask)
        remeshed = False
        if rng.random() < p_remesh:
            v, f, remeshed = remesh_part(v, f, rng, cfg)
        parts.append({"pose": p, "kind": kind, "mask": mask, "remeshed": remeshed, "vertices": len(v),
                      "mesh": len(meshes), "pieces": V.count_pieces(g.adj, mask)})
        meshes.append((v, f))
        return len(parts) - 1

    everything = np.ones(len(faces), dtype=bool)
    for p in range(len(bodies)):
        full.append(template_mesh(p, everything))
        a, b = cover_pair(g, rng)
        pairs.append((p, part(p, "cover", a), part(p, "cover", b), KINDS.index("cover"), full[p]))
        a, b = cut_pair(g, rng)
        pairs.append((p, part(p, "cuts", a), part(p, "cuts", b), KINDS.index("cuts"), template_mesh(p, a | b)))
        vs = three_views(bodies[p], g, rng)
        iv = [part(p, "view", m) for m in vs]
        for x, y in ((0, 1), (1, 2)):
            pairs.append((p, iv[x], iv[y], KINDS.index("views"), template_mesh(p, vs[x] | vs[y])))
        triples.append((p, *iv, KINDS.index("views3"), template_mesh(p, vs[0] | vs[1]),
                        template_mesh(p, vs[0] | vs[1] | vs[2])))
        a, b, c = cut_chain(g, rng)
        ic = [part(p, "chain", m) for m in (a, b, c)]
        triples.append((p, *ic, KINDS.index("chain_abc"), template_mesh(p, a | b), template_mesh(p, a | b | c)))

    with tempfile.TemporaryDirectory(prefix="world-") as tmp:
        lam = np.stack(SpectrumCache(Path(tmp), cfg.recipe, jobs=1).compute(meshes))
    area = np.array([face_areas(*m).sum() for m in meshes])
    nf = len(faces)
    return {
        "phenotype": np.array(json.dumps(phen)), "poses_tried": np.array(tried),
        "lam": lam, "area": area, "full": np.array(full, dtype=np.int64),
        "part/pose": np.array([q["pose"] for q in parts], dtype=np.int64),
        "part/kind": np.array(json.dumps([q["kind"] for q in parts])),
        "part/mask": np.packbits(np.stack([q["mask"] for q in parts]), axis=1),
        "part/remeshed": np.array([q["remeshed"] for q in parts]),
        "part/vertices": np.array([q["vertices"] for q in parts], dtype=np.int64),
        "part/pieces": np.array([q["pieces"] for q in parts], dtype=np.int64),
        "part/mesh": np.array([q["mesh"] for q in parts], dtype=np.int64),
        "part/coverage": np.array([g.area(q["mask"]) for q in parts]),
        "pairs": np.array(pairs, dtype=np.int64).reshape(-1, 5),
        "triples": np.array(triples, dtype=np.int64).reshape(-1, 7),
        "n_faces": np.array(nf),
    }


def build_points(cfg: WorldConfig, group: str, index: int) -> dict[str, np.ndarray]:
    """The point-cloud spectrum of every part of one built shard: the part's surface on its posed
    body (the template's faces under its mask) sampled uniformly by area with as many points as the
    part's mesh has vertices (`points.sample_surface`, the old dataset's `_points` recipe), from the
    generator `[seed, group, index, 2, part]`, through `specunion spectrum` on a PLY without faces (the
    point-cloud Laplacian). A cloud whose spectrum fails gets NaN (its pairs have no cloud row)."""
    from .points import sample_surface

    w = _worker_state()
    faces = w["anny"].template.faces
    with np.load(shard_path(Path(cfg.out), group, index)) as z:
        shard = {k: z[k] for k in ("phenotype", "part/pose", "part/mask", "part/vertices", "n_faces")}
    phen, _, bodies, _ = posed_bodies(cfg, group, index)
    if json.dumps(phen) != str(shard["phenotype"]):
        raise RuntimeError(f"{group} {index}: the shard was built from another phenotype (another seed or anny)")
    masks = np.unpackbits(shard["part/mask"], axis=1, count=int(shard["n_faces"])).astype(bool)
    clouds = []
    for j, (pose, mask, n) in enumerate(zip(shard["part/pose"], masks, shard["part/vertices"])):
        v, f = submesh(bodies[pose], faces, mask)
        rng = np.random.default_rng([cfg.seed, GROUPS[group], index, 2, j])
        clouds.append((sample_surface(v, f, int(n), rng), np.zeros((0, 3), dtype=np.int32)))
    with tempfile.TemporaryDirectory(prefix="world-points-") as tmp:
        lam, _ = SpectrumCache(Path(tmp), cfg.recipe, jobs=1).compute_or_nan(clouds)
    return {"phenotype": shard["phenotype"], "lam": lam}


def shard_path(out: Path, group: str, index: int) -> Path:
    return out / "shards" / f"{group}-{index:05d}.npz"


def points_path(out: Path, group: str, index: int) -> Path:
    return out / "points" / f"{group}-{index:05d}.npz"


STAGES = ("parts", "points")  # an identity's shard (`build_shard`), then its clouds (`build_points`)


def stage_path(out: Path, stage: str, group: str, index: int) -> Path:
    return (shard_path if stage == "parts" else points_path)(out, group, index)


def _run_shard(args: tuple[WorldConfig, str, str, int]) -> tuple[str, int, float | str]:
    """Builds and writes one identity's file of a stage (`parts`: its shard, `points`: its clouds'
    spectra); one that fails is reported (the build goes on without it, and the next build tries it
    again)."""
    cfg, stage, group, index = args
    make = build_shard if stage == "parts" else build_points
    t = time.time()
    try:
        arrays = make(cfg, group, index)
    except Exception as e:  # noqa: BLE001 — one identity's failure must not cost the others
        return group, index, f"{type(e).__name__}: {str(e)[:300]}"
    path = stage_path(Path(cfg.out), stage, group, index)
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(path)
    return group, index, time.time() - t


def plan(cfg: WorldConfig) -> list[tuple[str, int]]:
    """Shards in build order: the held-out groups first (so a stopped build can already be measured),
    then the training identities in index order (so any prefix is a smaller training set)."""
    return ([("test_c", i) for i in range(cfg.n_test_c)] + [("val", i) for i in range(cfg.n_val)]
            + [("train", i) for i in range(cfg.n_train)])


def points_plan(cfg: WorldConfig) -> list[tuple[str, int]]:
    """The identities whose parts also come as point clouds: every held-out one and the first
    `n_points_train` training identities."""
    return [(grp, i) for grp, i in plan(cfg) if grp != "train" or i < cfg.n_points_train]


def build(cfg: WorldConfig) -> dict:
    out = Path(cfg.out)
    for stage in STAGES:
        stage_path(out, stage, "train", 0).parent.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps({**asdict(cfg), "recipe": asdict(cfg.recipe)}, indent=2))
    failed: list[str] = []
    for stage, wanted in zip(STAGES, (plan(cfg), points_plan(cfg))):
        # The clouds of an identity are sampled from its shard's parts: only shards that exist.
        todo = [(cfg, stage, grp, i) for grp, i in wanted if not stage_path(out, stage, grp, i).exists()
                and (stage == "parts" or shard_path(out, grp, i).exists())]
        t0 = time.time()
        print(f"{stage}: {len(wanted) - len(todo)} present, {len(todo)} to build", flush=True)
        if not todo:
            continue
        with mp.get_context("fork").Pool(cfg.jobs) as pool:
            for n, (grp, i, dt) in enumerate(pool.imap_unordered(_run_shard, todo), 1):
                el = time.time() - t0
                if isinstance(dt, str):
                    failed.append(f"{stage} {grp} {i}")
                    print(f"  {stage} {grp} {i} FAILED (tried again by the next build): {dt}", flush=True)
                    continue
                print(f"  {stage} {grp} {i}: {dt:.0f} s; {n}/{len(todo)} in {el / 60:.1f} min, "
                      f"~{el / n * (len(todo) - n) / 60:.0f} min left", flush=True)
    if failed:
        print(f"{len(failed)} failed: {', '.join(failed)}", flush=True)
    return assemble(cfg)


# ---------------------------------------------------------------------------------------------------
# The dataset file


def load_shards(cfg: WorldConfig, group: str) -> list[tuple[int, dict]]:
    """(index, arrays) of every shard of `group` built so far; `points/lam` holds its parts' cloud
    spectra where `build_points` made them."""
    out = Path(cfg.out)
    n = {"train": cfg.n_train, "val": cfg.n_val, "test_c": cfg.n_test_c}[group]
    found = []
    for i in range(n):
        path = shard_path(out, group, i)
        if path.exists():
            with np.load(path) as z:
                arrays = {k: z[k] for k in z.files}
            if points_path(out, group, i).exists():
                with np.load(points_path(out, group, i)) as z:
                    arrays["points/lam"] = z["lam"]
            found.append((i, arrays))
    return found


def rows_of(shards: list[tuple[int, dict]], identity_offset: int, clouds: bool = False
            ) -> dict[str, np.ndarray]:
    """Pairs and triples as rows: lam_a, lam_b, lam_u (the union), lam_full (the complete body),
    coverage (of the union), area_a, area_b (the inputs' meshes, m²), meta (identity, pose, kind,
    scenario: 1 when the union is the whole body, else 2; augmented: 0; remeshed parts: 0–2; pieces of
    the parts, summed). A cut triple gives two chain rows, (a, b) → a ∪ b and (a ∪ b, c) → a ∪ b ∪ c,
    and a views triple the second (its first is a views pair); the first input of a second fold is the
    true a ∪ b. With `clouds`, the same rows with the parts given as point clouds (`points/lam`), for
    the shards that have them: only the rows whose every input is a part with a cloud spectrum (no
    second folds)."""
    cols: dict[str, list] = {k: [] for k in ("lam_a", "lam_b", "lam_u", "lam_full", "coverage", "area_a",
                                             "area_b", "meta")}

    def row(z, ident, pose, pa, pb, lu, lf, cov, kind, whole, remeshed, pieces, union_input=False):
        """pa: a part, or with `union_input` the mesh of a union; pb: a part."""
        ma, mb = (pa if union_input else z["part/mesh"][pa]), z["part/mesh"][pb]
        la, lb = z["lam"][ma], z["lam"][mb]
        if clouds:
            if union_input:
                return
            la, lb = z["points/lam"][pa], z["points/lam"][pb]
            if not (np.isfinite(la).all() and np.isfinite(lb).all()):
                return
        cols["area_a"].append(z["area"][ma])
        cols["area_b"].append(z["area"][mb])
        cols["lam_a"].append(la)
        cols["lam_b"].append(lb)
        cols["lam_u"].append(lu)
        cols["lam_full"].append(lf)
        cols["coverage"].append(cov)
        cols["meta"].append([ident, pose, kind, 1 if whole else 2, 0, remeshed, pieces])

    for i, z in shards:
        if clouds and "points/lam" not in z:
            continue
        ident = identity_offset + i
        lam, area, full = z["lam"], z["area"], z["full"]
        rem, pcs = z["part/remeshed"], z["part/pieces"]
        for pose, pa, pb, kind, mu in z["pairs"]:
            cov = area[mu] / area[full[pose]]
            row(z, ident, pose, pa, pb, lam[mu], lam[full[pose]], cov, kind,
                mu == full[pose], int(rem[pa]) + int(rem[pb]), int(pcs[pa]) + int(pcs[pb]))
        for pose, pa, pb, pc, kind, mab, mabc in z["triples"]:
            lf = lam[full[pose]]
            if kind == KINDS.index("chain_abc"):  # a views triple's first fold is already a views pair
                row(z, ident, pose, pa, pb, lam[mab], lf, area[mab] / area[full[pose]],
                    KINDS.index("chain_ab"), False, int(rem[pa]) + int(rem[pb]), int(pcs[pa]) + int(pcs[pb]))
            row(z, ident, pose, mab, pc, lam[mabc], lf, area[mabc] / area[full[pose]], kind,
                False, int(rem[pc]), int(pcs[pc]), union_input=True)
    k = len(cols["lam_a"][0]) if cols["lam_a"] else 0  # no rows: empty arrays of the right rank
    out = {name: np.asarray(cols[name], dtype=np.float64).reshape(len(cols[name]), k)
           for name in ("lam_a", "lam_b", "lam_u", "lam_full")}
    for name in ("coverage", "area_a", "area_b"):
        out[name] = np.asarray(cols[name], dtype=np.float64)
    out["meta"] = np.asarray(cols["meta"], dtype=np.int64).reshape(len(cols["meta"]), 7)
    return out


def triples_of(shards: list[tuple[int, dict]], identity_offset: int) -> dict[str, np.ndarray]:
    """Triples for chains: lam (n, 6, k): a, b, c, a ∪ b, a ∪ b ∪ c, the complete body; meta
    (identity, pose, kind)."""
    lam, meta = [], []
    for i, z in shards:
        L, full, mesh = z["lam"], z["full"], z["part/mesh"]
        for pose, pa, pb, pc, kind, mab, mabc in z["triples"]:
            lam.append(np.stack([L[mesh[pa]], L[mesh[pb]], L[mesh[pc]], L[mab], L[mabc], L[full[pose]]]))
            meta.append([identity_offset + i, pose, kind])
    return {"lam": np.asarray(lam), "meta": np.asarray(meta, dtype=np.int64).reshape(-1, 3)}


def select(rows: dict[str, np.ndarray], keep: np.ndarray, complete: bool = False) -> dict[str, np.ndarray]:
    """The chosen rows; with `complete`, the complete body's spectrum as the target (`lam_u`)."""
    out = {k: v[keep] for k, v in rows.items()}
    if complete:
        out["lam_u"] = out["lam_full"]
    return out


def evaluation_rows(rows: dict[str, np.ndarray], prefix: str) -> dict[str, dict[str, np.ndarray]]:
    """The rows of a held-out group by what they test: cuts (cover and cut pairs, chains' first
    folds), views (two views), complete (views and cuts covering ≥ `COMPLETE_COVERAGE` of the body →
    the complete body)."""
    kind = rows["meta"][:, 2]
    views = kind == KINDS.index("views")
    cuts = np.isin(kind, [KINDS.index("cover"), KINDS.index("cuts"), KINDS.index("chain_ab")])
    wide = rows["coverage"] >= COMPLETE_COVERAGE
    return {f"{prefix}/cuts": select(rows, cuts), f"{prefix}/views": select(rows, views),
            f"{prefix}/complete": select(rows, (views | cuts | (kind == KINDS.index("views3"))) & wide, True)}


def assemble(cfg: WorldConfig) -> dict:
    """`dataset.npz` from the shards at hand: `train` (train.py's format: lam_a, lam_b, lam_u, meta;
    plus lam_full and coverage), `complete_train` (the training rows covering ≥ 60 % with the complete
    body as target), `val/*` and `test_c/*` (see `evaluation_rows`), each also as `*_points` (the same
    rows with the parts as point clouds, where `build_points` made them: `rows_of`), `val/triples`,
    `test_c/triples`; `summary.json` with counts and the training-set hash that train.py stamps on a
    model (of `train`'s mesh rows, so that adding clouds leaves it)."""
    out = Path(cfg.out)
    t = time.time()
    offsets = {"train": 0, "val": 100_000, "test_c": 200_000}  # identity numbers unique across groups
    arrays: dict[str, np.ndarray] = {}
    counts: dict[str, int] = {}
    found = {grp: load_shards(cfg, grp) for grp in GROUPS}
    for suffix, clouds in (("", False), ("_points", True)):
        train = rows_of(found["train"], offsets["train"], clouds)
        for k, v in train.items():
            arrays[f"train{suffix}/{k}"] = v
        kind = train["meta"][:, 2]
        wide = train["coverage"] >= COMPLETE_COVERAGE
        for k, v in select(train, wide & (kind != KINDS.index("chain_ab")), True).items():
            arrays[f"complete_train{suffix}/{k}"] = v
        for grp in ("val", "test_c"):
            rows = rows_of(found[grp], offsets[grp], clouds)
            for name, sel in evaluation_rows(rows, grp).items():
                for k, v in sel.items():
                    arrays[f"{name}{suffix}/{k}"] = v
        for k, v in triples_of(found[grp], offsets[grp]).items():
            arrays[f"{grp}/triples/{k}"] = v
    for name in {k.rsplit("/", 1)[0] for k in arrays if k.endswith("/meta")}:
        counts[name] = int(len(arrays[f"{name}/meta"]))
    h = hashlib.sha256()
    for k in ("train/lam_a", "train/lam_b", "train/lam_u"):
        h.update(np.ascontiguousarray(arrays[k]).tobytes())
    np.savez_compressed(out / "dataset.npz", **arrays)
    pieces = np.concatenate([z["part/pieces"] for grp in GROUPS for _, z in found[grp]]) if any(found.values()) else np.zeros(0)
    summary = {
        "config": {**asdict(cfg), "recipe": asdict(cfg.recipe)},
        "identities": {grp: len(found[grp]) for grp in GROUPS},
        "counts": counts,
        "parts_in_pieces": {str(n): int((pieces == n).sum()) for n in np.unique(pieces)},
        "train_hash": h.hexdigest(),
        "assemble_s": time.time() - t,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps({k: summary[k] for k in ("identities", "counts", "parts_in_pieces")}, indent=2))
    return summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="data/world")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--train-identities", type=int, default=WorldConfig.n_train,
                    help="training identities to have (a later call with more adds the rest)")
    ap.add_argument("--val-identities", type=int, default=WorldConfig.n_val)
    ap.add_argument("--test-c-identities", type=int, default=WorldConfig.n_test_c)
    ap.add_argument("--poses", type=int, default=WorldConfig.n_poses)
    ap.add_argument("--points-train-identities", type=int, default=WorldConfig.n_points_train,
                    help="training identities whose parts also come as point clouds (the held-out ones all do)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--assemble-only", action="store_true", help="only write dataset.npz from the shards at hand")
    args = ap.parse_args()
    cfg = WorldConfig(out=args.out, seed=args.seed, n_train=args.train_identities, n_val=args.val_identities,
                      n_test_c=args.test_c_identities, n_poses=args.poses, jobs=args.jobs,
                      n_points_train=args.points_train_identities)
    if args.assemble_only:
        assemble(cfg)
    else:
        build(cfg)


if __name__ == "__main__":
    main()
