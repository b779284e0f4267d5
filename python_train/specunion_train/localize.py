"""Region localization (the paper's §6.2): from a union spectrum, the region of the template it covers.

`python -m specunion_train.localize --data data/full --union runs/default_drop0_e70 --out runs/loc_all`

Input: a spectrum (k = 20, the dataset's recipe: Dirichlet, lumped mass, 1/m²), either a part's own or
the union model's prediction for two parts. Features: log(λ_i / λ_k + 1e-4) for i < k (the shape of the
spectrum, scale-free; λ_1 = 0 of a closed union becomes log 1e-4) and, with `--scale-feature true`,
log λ_k (the absolute scale: by Weyl's law, −log of the area; off by default, so that the model works in
any unit and on bodies of any size). Output: one probability per template vertex that the vertex lies in
the region.

Models (`--model`):
- `faithful`: the paper's MLP, features → 1300 → 2600 → 3900 → 5200 → n_vertices, LayerNorm, ELU,
  dropout 0.5 (for 13,348 vertices about 103 M parameters, 413 MB in f32).
- `compact` (shipped): the same kind of MLP, the features → 512 → 512 → 512 → n_coarse, onto a decimated
  template (quadric edge collapse to `coarse` vertices), whose logits reach the full template through a
  fixed map: every template vertex takes the barycentric combination of the closest point on the coarse
  mesh. About 1.5 M parameters, 3.5 MB as f16 with the template.

Loss (both): the paper's symmetry-invariant loss, area-weighted per-vertex squared error, the minimum
over the true mask and its left/right mirror (a body's spectrum cannot tell them apart). Targets: per
vertex the fraction of its incident area that the face mask covers.

Training samples (setting `all`: every training identity; `six`: identities 0–5; `single`: identity
0): per training pair, the predicted union U(λA, λB) and the true λ(A ∪ B) with the mask A ∪ B, and the
parts λA, λB with their own masks. Evaluation (`--evaluate`): the union report's rows, the input being
the union model's prediction from the (re-meshed) parts, the mask A ∪ B; IoU area-weighted at
threshold 0.5 and maximised over the mirror, as the paper; `acc` the area fraction classified right.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import torch
from torch import nn

from .bodies import face_areas, lumped_mass
from .data import load_masks, load_split
from .evaluate import ROWS, predict, spearman
from .train import load_model

SETTINGS = {"all": None, "six": list(range(6)), "single": [0]}


@dataclass
class LocConfig:
    data: str = "data/full"
    union: str = "runs/default_drop0_e70"  # the frozen union model (a run folder with model.pt)
    out: str = "runs/loc_all"
    setting: str = "all"
    model: str = "compact"
    epochs: int = 60
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-5
    dropout: float = 0.1  # compact; faithful uses the paper's 0.5 unless given
    hidden: int = 512
    coarse: int = 2000
    scale_feature: bool = False  # log λ_k as a feature (absolute size: needs metres); off: scale-free
    singles: bool = True
    extra: bool = False  # also train on loc_extra.npz (--make-extra): random regions and their unions
    val_frac: float = 0.05
    seed: int = 0
    threads: int = 1


# ---------------------------------------------------------------------------------------------------
# The template


@dataclass
class Template:
    rest: np.ndarray  # (n, 3) metres
    faces: np.ndarray  # (F, 3)
    vertex_sym: np.ndarray  # (n,) the mirrored vertex
    face_sym: np.ndarray  # (F,)
    vertex_area: np.ndarray  # (n,) lumped mass, m²
    face_to_vertex: sp.csr_matrix  # (n, F): row v averages v's incident faces by area

    @staticmethod
    def load(data: str | Path) -> "Template":
        with np.load(Path(data) / "masks.npz") as z:
            rest, faces = z["template/rest"], z["template/faces"]
            vsym, fsym = z["template/vertex_sym"], z["template/face_sym"]
        rows = faces.ravel()
        cols = np.repeat(np.arange(len(faces)), 3)
        w = np.repeat(face_areas(rest, faces) / 3.0, 3)
        vertex_area = lumped_mass(rest, faces)
        f2v = sp.csr_matrix((w / vertex_area[rows], (rows, cols)), shape=(len(rest), len(faces)))
        return Template(rest, faces, vsym, fsym, vertex_area, f2v)

    def targets(self, face_masks: np.ndarray) -> np.ndarray:
        """(n_masks, n) the covered fraction of each vertex's incident area."""
        return np.asarray((self.face_to_vertex @ face_masks.T.astype(np.float64)).T, dtype=np.float32)


def closest_on_mesh(points: np.ndarray, v: np.ndarray, f: np.ndarray, candidates: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """For each point the closest point on the triangle mesh (v, f), searched among the `candidates`
    faces with the nearest centroids: returns (n, 3) vertex indices and (n, 3) barycentric weights."""
    from scipy.spatial import cKDTree

    _, cand = cKDTree(v[f].mean(axis=1)).query(points, k=candidates)
    a, b, c = (v[f[cand, i]] for i in range(3))  # (n, m, 3)
    p = points[:, None, :]
    # Closest point on a triangle (Ericson, Real-Time Collision Detection §5.1.5), vectorised.
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp = p - b
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    cp = p - c
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    denom = np.where(np.abs(va + vb + vc) > 0, va + vb + vc, 1.0)
    w1, w2 = vb / denom, vc / denom  # interior
    bary = np.stack([1 - w1 - w2, w1, w2], axis=-1)

    def setw(mask, wa, wb, wc):
        bary[mask] = np.stack([wa[mask], wb[mask], wc[mask]], axis=-1)

    z = np.zeros_like(d1)
    o = np.ones_like(d1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_ab = np.clip(d1 / (d1 - d3), 0, 1)
        t_ac = np.clip(d2 / (d2 - d6), 0, 1)
        t_bc = np.clip((d4 - d3) / ((d4 - d3) + (d5 - d6)), 0, 1)
    setw((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1 - t_ab, t_ab, z)
    setw((vb <= 0) & (d2 >= 0) & (d6 <= 0), 1 - t_ac, z, t_ac)
    setw((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), z, 1 - t_bc, t_bc)
    setw((d1 <= 0) & (d2 <= 0), o, z, z)
    setw((d3 >= 0) & (d4 <= d3), z, o, z)
    setw((d6 >= 0) & (d5 <= d6), z, z, o)
    q = bary[..., 0:1] * a + bary[..., 1:2] * b + bary[..., 2:3] * c
    best = np.argmin(((q - p) ** 2).sum(-1), axis=1)
    rows = np.arange(len(points))
    return f[cand[rows, best]], bary[rows, best]


def decimate(t: Template, n_coarse: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The coarse template (vertices, faces) and the fixed map: (n, 3) coarse indices and weights."""
    import fast_simplification

    ratio = 1.0 - n_coarse / len(t.rest)
    cv, cf = fast_simplification.simplify(t.rest.astype(np.float64), t.faces.astype(np.int32), target_reduction=ratio)
    idx, w = closest_on_mesh(t.rest, cv, cf)
    return cv, cf.astype(np.int32), idx.astype(np.int64), w.astype(np.float32)


# ---------------------------------------------------------------------------------------------------
# Model


def features(lam: np.ndarray, scale: bool = True) -> np.ndarray:
    """(n, k) spectra in 1/m² → features: log(λ_i/λ_k + 1e-4) for i < k, then (with `scale`) log λ_k."""
    lam = np.asarray(lam, dtype=np.float64)
    top = np.maximum(lam[:, -1:], 1e-12)
    parts = [np.log(lam[:, :-1] / top + 1e-4)] + ([np.log(top)] if scale else [])
    return np.concatenate(parts, axis=1).astype(np.float32)


class MaskMLP(nn.Module):
    """Standardized features → Linear, LayerNorm, ELU, Dropout (per hidden layer) → output logits;
    with an upsampling map (compact), the output is on the coarse template and each template vertex
    takes the barycentric combination of three coarse logits."""

    def __init__(self, k: int, widths: list[int], n_out: int, dropout: float, mean: np.ndarray, std: np.ndarray,
                 up_idx: np.ndarray | None = None, up_w: np.ndarray | None = None, scale_feature: bool = True) -> None:
        super().__init__()
        self.scale_feature = scale_feature
        self.register_buffer("mean", torch.tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.tensor(std, dtype=torch.float32))
        layers: list[nn.Module] = []
        d = k
        for w in widths:
            layers += [nn.Linear(d, w), nn.LayerNorm(w), nn.ELU(), nn.Dropout(dropout)]
            d = w
        layers.append(nn.Linear(d, n_out))
        self.net = nn.Sequential(*layers)
        self.up = up_idx is not None
        if self.up:
            self.register_buffer("up_idx", torch.tensor(up_idx, dtype=torch.long))
            self.register_buffer("up_w", torch.tensor(up_w, dtype=torch.float32))

    def forward(self, feats: torch.Tensor) -> torch.Tensor:
        """Logits per template vertex."""
        z = self.net((feats - self.mean) / self.std)
        if self.up:
            z = (z[:, self.up_idx] * self.up_w).sum(-1)
        return z


def symmetric_loss(logits: torch.Tensor, target: torch.Tensor, vsym: torch.Tensor, area: torch.Tensor) -> torch.Tensor:
    """Mean over the batch of min(wMSE(p, t), wMSE(p, t∘mirror)), wMSE area-weighted per vertex."""
    p = torch.sigmoid(logits)
    w = area / area.sum()
    direct = (((p - target) ** 2) * w).sum(-1)
    mirrored = (((p - target[:, vsym]) ** 2) * w).sum(-1)
    return torch.minimum(direct, mirrored).mean()


def expected_iou(prob: np.ndarray, area: np.ndarray) -> np.ndarray:
    """Per row, the mask's (prob ≥ 0.5) expected IoU with the true region were each vertex in it with
    its probability: Σ_M p·a / (Σ_M a + Σ_{not M} p·a), area-weighted; the binary's one-number
    confidence (`localize::Template::confidence`)."""
    m = prob >= 0.5
    inter = (np.where(m, prob, 0.0) * area).sum(1)
    union = (np.where(m, 1.0, prob) * area).sum(1)
    return np.where(union > 0, inter / np.maximum(union, 1e-30), 1.0)


def iou_scores(prob: np.ndarray, target: np.ndarray, vsym: np.ndarray, area: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row (IoU, accuracy), area-weighted at threshold 0.5, each maximised over the mirror (the
    accuracy of the mirror choice that maximises IoU)."""
    p = prob >= 0.5
    best_iou = np.full(len(p), -1.0)
    best_acc = np.zeros(len(p))
    for t in (target >= 0.5, target[:, vsym] >= 0.5):
        inter = ((p & t) * area).sum(1)
        union = ((p | t) * area).sum(1)
        iou = np.where(union > 0, inter / np.maximum(union, 1e-30), 1.0)
        acc = ((p == t) * area).sum(1) / area.sum()
        better = iou > best_iou
        best_iou = np.where(better, iou, best_iou)
        best_acc = np.where(better, acc, best_acc)
    return best_iou, best_acc


def probabilities(model: MaskMLP, lam: np.ndarray, batch: int = 256) -> np.ndarray:
    model.eval()
    f = torch.tensor(features(lam, scale=model.scale_feature))
    with torch.no_grad():
        return torch.cat([torch.sigmoid(model(f[i:i + batch])) for i in range(0, len(f), batch)]).numpy()


# ---------------------------------------------------------------------------------------------------
# Data


def union_prediction(union: torch.nn.Module, lam_a: np.ndarray, lam_b: np.ndarray) -> np.ndarray:
    return predict(union, lam_a.astype(np.float32), lam_b.astype(np.float32))


def training_set(cfg: LocConfig, t: Template, union: torch.nn.Module) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(spectra, face masks, row of origin) of the setting's training samples."""
    d = load_split(cfg.data, "train")
    ma, mb = load_masks(cfg.data, "train")
    keep = SETTINGS[cfg.setting]
    sel = np.ones(len(d["meta"]), dtype=bool) if keep is None else np.isin(d["meta"][:, 0], keep)
    la, lb, lu, ma, mb = d["lam_a"][sel], d["lam_b"][sel], d["lam_u"][sel], ma[sel], mb[sel]
    mu = ma | mb
    rows = np.arange(len(la))
    spectra = [union_prediction(union, la, lb), lu]
    masks = [mu, mu]
    origin = [rows, rows]
    if cfg.singles:
        spectra += [la, lb]
        masks += [ma, mb]
        origin += [rows, rows]
    if cfg.extra:
        with np.load(Path(cfg.data) / "loc_extra.npz") as z:
            em = np.unpackbits(z["masks"], axis=1, count=ma.shape[1]).astype(bool)
            esel = np.ones(len(em), dtype=bool) if keep is None else np.isin(z["meta"][:, 0], keep)
            spectra.append(z["lam"][esel])
            masks.append(em[esel])
            # Each extra sample is its own "pair" for the validation split.
            origin.append(len(rows) + np.arange(int(esel.sum())))
    return np.concatenate(spectra), np.concatenate(masks), np.concatenate(origin)


def make_extra(data: str, n: int, seed: int = 1, jobs: int = 1) -> None:
    """`loc_extra.npz`: n more (spectrum, mask) samples for localization, on training identities and
    poses: half single random regions, half unions of two overlapping ones (as TEST B's kind). A
    region whose IoU with a TEST B union, or its mirror, exceeds 0.7 (the dataset's own TEST B rule) is
    redrawn, so TEST B stays unseen."""
    from . import masks as M
    from .bodies import AnnyBodies
    from .data import DataConfig
    from .spectra import SpectrumCache

    cfg = DataConfig()
    rng = np.random.default_rng(seed)
    tpl = AnnyBodies().template
    g = M.build_geometry(tpl)
    ta, tb = load_masks(data, "test_b/known")
    ua, ub = load_masks(data, "test_b/unknown")
    test_b = M.with_mirrors(g, np.unique(np.concatenate([ta | tb, ua | ub]), axis=0))
    known = np.arange(cfg.n_identities - cfg.n_unknown)
    bodies = np.load(Path(data) / "bodies.npy", mmap_mode="r")
    from .spectra import submesh

    masks, meta, meshes = [], [], []
    while len(masks) < n:
        _, m = M.random_region(g, rng)
        if len(masks) % 2 == 1:
            _, m2 = M.random_region(g, rng)
            if (m & m2).sum() <= 50 or g.area(m | m2) > 0.9:
                continue
            m = m | m2
        if not M.unseen(m[None], test_b, g.areas)[0]:
            continue
        i = int(rng.choice(known))
        p = int(rng.integers(cfg.n_poses - cfg.n_test_poses))
        masks.append(m)
        meta.append((i, p))
        meshes.append(submesh(np.asarray(bodies[i, p], dtype=np.float64), tpl.faces, m))
    cache = SpectrumCache(Path(data) / "cache", cfg.recipe, jobs=jobs)
    lam = np.stack(cache.compute(meshes))
    np.savez_compressed(Path(data) / "loc_extra.npz", lam=lam, meta=np.array(meta, dtype=np.int64),
                        masks=np.packbits(np.stack(masks), axis=1))
    print(f"wrote {Path(data) / 'loc_extra.npz'}: {n} regions ({cache.computed} spectra computed)")


def build_model(cfg: LocConfig, t: Template, feats: np.ndarray) -> tuple[MaskMLP, dict]:
    mean, std = feats.mean(0), feats.std(0) + 1e-6
    k = feats.shape[1]
    if cfg.model == "faithful":
        widths = [1300, 2600, 3900, 5200]
        model = MaskMLP(k, widths, len(t.rest), cfg.dropout, mean, std, scale_feature=cfg.scale_feature)
        extra: dict = {}
    else:
        widths = [cfg.hidden] * 3
        cv, cf, idx, w = decimate(t, cfg.coarse)
        model = MaskMLP(k, widths, len(cv), cfg.dropout, mean, std, idx, w, cfg.scale_feature)
        extra = {"coarse_vertices": cv, "coarse_faces": cf}
    return model, {"widths": widths, **extra}


def train(cfg: LocConfig) -> dict:
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    t = Template.load(cfg.data)
    union, _ = load_model(Path(cfg.union) / "model.pt")
    spectra, masks, origin = training_set(cfg, t, union)
    targets = t.targets(masks)
    feats = features(spectra, cfg.scale_feature)
    # Validation holds out whole training pairs (all four samples of a pair).
    n_rows = origin.max() + 1
    val_rows = rng.permutation(n_rows)[: max(1, int(round(cfg.val_frac * n_rows)))]
    val = np.isin(origin, val_rows)
    tr = np.flatnonzero(~val)
    model, arch = build_model(cfg, t, feats[tr])
    n_params = sum(p.numel() for p in model.parameters())
    print(f"{cfg.model}/{cfg.setting}: {n_params:,} parameters; {len(tr)} training samples "
          f"({n_rows - len(val_rows)} pairs), {int(val.sum())} validation", flush=True)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps = cfg.epochs * ((len(tr) + cfg.batch_size - 1) // cfg.batch_size)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=steps, pct_start=0.1)
    vsym = torch.tensor(t.vertex_sym, dtype=torch.long)
    area = torch.tensor(t.vertex_area, dtype=torch.float32)
    F, T = torch.tensor(feats), torch.tensor(targets)
    history = []
    t0 = time.time()
    for epoch in range(1, cfg.epochs + 1):
        model.train()
        perm = torch.tensor(rng.permutation(tr))
        tot = 0.0
        for i in range(0, len(perm), cfg.batch_size):
            b = perm[i:i + cfg.batch_size]
            loss = symmetric_loss(model(F[b]), T[b], vsym, area)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            tot += float(loss.detach()) * len(b)
        prob = probabilities(model, spectra[val])
        iou, _ = iou_scores(prob, targets[val], t.vertex_sym, t.vertex_area)
        history.append({"epoch": epoch, "train_loss": tot / len(tr), "val_iou": float(iou.mean()),
                        "seconds": time.time() - t0})
        print(f"epoch {epoch:4d}/{cfg.epochs}  train {tot / len(tr):.5f}  val IoU {100 * iou.mean():6.2f}%  "
              f"{time.time() - t0:6.0f} s", flush=True)
    torch.save({"config": asdict(cfg), "arch": {k: v for k, v in arch.items() if k == "widths"},
                "state_dict": model.state_dict(), "n_out": model.net[-1].out_features,
                "coarse": {k: arch[k] for k in ("coarse_vertices", "coarse_faces") if k in arch}},
               out / "model.pt")
    info = {"config": asdict(cfg), "parameters": n_params, "train_samples": int(len(tr)),
            "wall_s": time.time() - t0, "history": history}
    (out / "train.json").write_text(json.dumps(info, indent=2))
    return info


def load_loc(path: str | Path) -> tuple[MaskMLP, dict]:
    ck = torch.load(Path(path), map_location="cpu", weights_only=False)
    sd = ck["state_dict"]
    cfg = ck["config"]
    up = "up_idx" in sd
    model = MaskMLP(len(sd["mean"]), ck["arch"]["widths"], ck["n_out"], cfg["dropout"], sd["mean"].numpy(),
                    sd["std"].numpy(), sd["up_idx"].numpy() if up else None, sd["up_w"].numpy() if up else None,
                    cfg.get("scale_feature", True))
    model.load_state_dict(sd)
    model.eval()
    return model, ck


def load_exported(path: str | Path) -> tuple[MaskMLP, dict]:
    """The Rust crate's model file (written by `export`) as a MaskMLP with its f16-rounded weights (what
    the binary runs), and a checkpoint-like dict (`config`: model, setting, union model; `arch`)."""
    from safetensors import safe_open
    from safetensors.numpy import load_file

    tensors = load_file(str(path))
    with safe_open(str(path), "np") as f:
        meta = f.metadata()
    n_hidden = len([k for k in tensors if k.startswith("hidden.") and k.endswith(".ln_weight")])
    widths = [int(tensors[f"hidden.{i}.bias"].shape[0]) for i in range(n_hidden)]
    up = "upsample.index" in tensors
    model = MaskMLP(int(tensors["mean"].shape[0]), widths, int(tensors["output.bias"].shape[0]), 0.0,
                    tensors["mean"], tensors["std"], tensors["upsample.index"].astype(np.int64) if up else None,
                    tensors["upsample.weight"] if up else None, meta.get("scale_feature") == "true")
    linears = [m for m in model.net if isinstance(m, nn.Linear)]
    norms = [m for m in model.net if isinstance(m, nn.LayerNorm)]
    with torch.no_grad():
        for i, (lin, ln) in enumerate(zip(linears[:-1], norms)):
            lin.weight.copy_(torch.tensor(tensors[f"hidden.{i}.weight"].astype(np.float32)))
            lin.bias.copy_(torch.tensor(tensors[f"hidden.{i}.bias"]))
            ln.weight.copy_(torch.tensor(tensors[f"hidden.{i}.ln_weight"]))
            ln.bias.copy_(torch.tensor(tensors[f"hidden.{i}.ln_bias"]))
        linears[-1].weight.copy_(torch.tensor(tensors["output.weight"].astype(np.float32)))
        linears[-1].bias.copy_(torch.tensor(tensors["output.bias"]))
    model.eval()
    return model, {"config": {"model": meta["model"], "setting": meta["setting"], "union": meta["union_model"]},
                   "arch": {"widths": widths}}


def load_any(run: str | Path) -> tuple[MaskMLP, dict]:
    """A run directory (its model.pt) or an exported `.safetensors` file."""
    run = Path(run)
    return load_exported(run) if run.suffix == ".safetensors" else load_loc(run / "model.pt")


# ---------------------------------------------------------------------------------------------------
# Evaluation


METHODS = ("auto", "union", "parts", "blend")
AGREEMENT = 0.7  # the dataset's own rule for "the same region" (IoU > 0.7 makes a union seen)


def align(reference: np.ndarray, p: np.ndarray, t: Template) -> np.ndarray:
    """Each row of p, or its mirror image, whichever overlaps the reference row more (a spectrum
    cannot tell a region from its mirror; the masks of overlapping parts should overlap)."""
    mirrored = p[:, t.vertex_sym]
    return np.where((overlap(reference, mirrored, t) > overlap(reference, p, t))[:, None], mirrored, p)


def overlap(p: np.ndarray, q: np.ndarray, t: Template) -> np.ndarray:
    """Per row, the area both masks cover (probabilities thresholded at 0.5)."""
    return (((p >= 0.5) & (q >= 0.5)) * t.vertex_area).sum(1)


def agreement(p: np.ndarray, q: np.ndarray, t: Template) -> np.ndarray:
    """Per row, the area-weighted IoU of the two masks (thresholded at 0.5), as given."""
    inter = overlap(p, q, t)
    union = (((p >= 0.5) | (q >= 0.5)) * t.vertex_area).sum(1)
    return np.where(union > 0, inter / np.maximum(union, 1e-30), 1.0)


def combine(p_union: np.ndarray, p_parts: list[np.ndarray], t: Template, method: str) -> np.ndarray:
    """The localization of several parts (as crates/localize/src/combine.rs):
    - `union` (the paper): the mask of the union model's spectrum U(λ1, λ2, ...);
    - `parts`: each part's own mask, mirrored to overlap the parts before it, pointwise maximum;
    - `blend`: the mean of the two, `union` mirrored to overlap `parts`;
    - `auto` (default): `blend` where the two masks agree (IoU > AGREEMENT: the union spectrum
      looks like a region the model knows), else `parts`."""
    if method == "union":
        return p_union
    acc = p_parts[0]
    for p in p_parts[1:]:
        acc = np.maximum(acc, align(acc, p, t))
    if method == "parts":
        return acc
    u = align(acc, p_union, t)
    blend = 0.5 * (u + acc)
    if method == "blend":
        return blend
    return np.where((agreement(u, acc, t) > AGREEMENT)[:, None], blend, acc)


def evaluate_rows(model: MaskMLP, data: str, union: torch.nn.Module, t: Template) -> dict[str, dict]:
    """The union report's rows, for each method of `combine`: inputs λA, λB (re-meshed in the
    `_remeshed` rows) and U(λA, λB); truth A ∪ B. Also `true_union` (the true λ(A ∪ B): a perfect union
    model) and `single_part` (A from λA)."""
    rows: dict[str, dict] = {}

    def score(prob: np.ndarray, target: np.ndarray) -> dict:
        iou, acc = iou_scores(prob, target, t.vertex_sym, t.vertex_area)
        conf = expected_iou(prob, t.vertex_area)
        return {"iou": float(iou.mean()), "acc": float(acc.mean()), "n": int(len(iou)),
                "confidence": float(conf.mean()),
                "confidence_spearman": spearman(conf, iou) if len(iou) > 2 else float("nan")}

    for name in ROWS:
        d = load_split(data, name)
        ma, mb = load_masks(data, name)
        target = t.targets(ma | mb)
        pu = probabilities(model, union_prediction(union, d["lam_a"], d["lam_b"]))
        pa, pb = probabilities(model, d["lam_a"]), probabilities(model, d["lam_b"])
        methods = {m: score(combine(pu, [pa, pb], t, m), target) for m in METHODS}
        rows[name] = {**methods[METHODS[0]], "methods": methods}
        if not name.endswith("_remeshed"):
            rows[f"{name}/true_union"] = score(probabilities(model, d["lam_u"]), target)
            rows[f"{name}/single_part"] = score(pa, t.targets(ma))
    return rows


def same_rows_bridge(union_report: Path, previous_hash: str, rows_hash: str) -> dict:
    """The union report's record that the test rows hashed `previous_hash` are the pairs now hashed
    `rows_hash` (a model evaluated on both repeated its numbers; evaluate.carry), or SystemExit."""
    union = json.loads(union_report.read_text()) if union_report.exists() else {}
    bridge = union.get("carried_across")
    if union.get("test_hash") != rows_hash or not bridge or bridge["previous_test_hash"] != previous_hash:
        raise SystemExit("--carry: the previous localization report was made on other test rows (and "
                         f"{union_report} does not show them to be these pairs: run evaluate with "
                         "--same-rows-by first)")
    return bridge


def report(runs: dict[str, str], data: str, union_run: str, out_json: Path, out_md: Path,
           carry: list[str] | None = None) -> dict:
    """results_localize.json (`rows` of the shipped run, `settings` of every run) and a section in
    RESULTS.md between markers. `carry`: settings of the previous results_localize.json whose runs are
    not at hand, kept as `LABEL*` with the union model they were evaluated with (refused when that
    report's test rows differ, unless the union report beside it, results.json, has shown that its
    previous rows with that hash are the same pairs: its `carried_across`, see evaluate.carry)."""
    from .evaluate import test_hash

    union, _ = load_model(Path(union_run) / "model.pt")
    t = Template.load(data)
    rows_hash = test_hash(data)
    settings = {}
    for label, run in runs.items():
        model, ck = load_any(run)
        settings[label] = {"run": run, "model": ck["config"]["model"], "setting": ck["config"]["setting"],
                           "parameters": sum(p.numel() for p in model.parameters()), "union_model": union_run,
                           "rows": evaluate_rows(model, data, union, t)}
        print(label, json.dumps({k: round(v["iou"], 4) for k, v in settings[label]["rows"].items()}), flush=True)
    if carry:
        prev = json.loads(out_json.read_text())
        bridge = None
        if prev.get("test_hash", rows_hash) != rows_hash:
            bridge = same_rows_bridge(out_json.parent / "results.json", prev["test_hash"], rows_hash)
        for label in carry:
            # The previous report's carried column, or its fresh one where it had none: a fresh
            # column is made again in this run, so carrying the carried one keeps a rerun's report
            # the same.
            key = label.rstrip("*")
            entry = prev["settings"].get(key + "*") or prev["settings"][key]
            settings[key + "*"] = {"union_model": prev["union_model"], **entry}
    shipped = next(iter(settings))
    main_rows = {n: {k: v for k, v in r.items() if k != "methods"} for n, r in settings[shipped]["rows"].items()}
    result = {"rows": main_rows, "method": METHODS[0], "shipped": shipped, "union_model": union_run,
              "test_hash": rows_hash, "settings": settings}
    if carry and bridge:
        result["carried_across"] = bridge
    out_json.write_text(json.dumps(result, indent=2))
    pct = lambda x: f"{100 * x:.1f} %"  # noqa: E731
    ship = settings[shipped]["rows"]
    lines = ["<!-- localize:begin -->", "## Localization", "",
             f"Regenerate with `python -m specunion_train.localize --data {data} --union {union_run} --report "
             + " ".join(f"{k}={v}" for k, v in runs.items())
             + "".join(f" --carry {c}" for c in carry or []) + "` (→ `results_localize.json`).", "",
             "Mean IoU, area-weighted over template vertices at threshold 0.5 and maximised over the left/right "
             "mirror (the paper's measure); truth A ∪ B. Methods (`specunion localize --combine`): `union` is the "
             "paper's (the mask of the union model's U(λA, λB)), `parts` the pointwise maximum of each part's own "
             "mask (B mirrored to overlap A), `blend` their mean, `auto` (the default) `blend` where the two masks "
             f"agree (IoU > {AGREEMENT}, the dataset's own rule for the same region) and `parts` elsewhere. "
             "`auto` was designed after `blend` and `parts` had been measured on these rows; its threshold is the "
             "dataset's rule, not tuned on them. `true_union` feeds the true λ(A ∪ B) (a perfect union model); "
             "`single_part` localizes A alone from λA.", "",
             f"Shipped model: `{shipped}` ({settings[shipped]['model']}, setting `{settings[shipped]['setting']}`, "
             f"{settings[shipped]['parameters']:,} parameters).", "",
             "`confidence`: the mean of the binary's one-number confidence for the `auto` mask (its expected IoU "
             "under its own probabilities, `expected_iou`), beside the measured IoU; `ρ`: Spearman between the two "
             "over the row's pairs (how well the confidence ranks the masks).", "",
             "| row | n | auto | union (paper) | parts | blend | acc (auto) | true_union | single_part | confidence | ρ |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for n in ROWS:
        r = ship[n]
        base = n.replace("_remeshed", "")
        m = r["methods"]
        lines.append(f"| {n} | {r['n']} | {pct(m['auto']['iou'])} | {pct(m['union']['iou'])} | "
                     f"{pct(m['parts']['iou'])} | {pct(m['blend']['iou'])} | {pct(m['auto']['acc'])} | "
                     f"{pct(ship[base + '/true_union']['iou'])} | {pct(ship[base + '/single_part']['iou'])} | "
                     f"{pct(m['auto']['confidence'])} | {m['auto']['confidence_spearman']:.2f} |")
    lines += ["", "Every run, IoU of `auto` / `union` (settings: `single` trains on one identity, `six` on six, "
              "`all` on the 48 known ones; the paper's Tables 2 and 3 are its single- and six-identity settings; "
              "`known` rows hold test poses of the union model's training identities, most of which a "
              "single- or six-identity localization model never saw)"
              + ("; a starred column is carried from the previous report (its run is not in this checkout) and "
                 "was evaluated there, on these rows, with the union model named in its header" if carry else "")
              + (" (the rows before the dataset was rebuilt: the same pairs, their spectra equal to float32, as "
                 "the union report's `carried_across` shows)" if result.get("carried_across") else "")
              + ":", "",
              "| row | " + " | ".join(f"{k} ({settings[k]['model']}/{settings[k]['setting']}, "
                                     f"{settings[k]['parameters'] / 1e6:.1f} M"
                                     + (f"; union {settings[k]['union_model']}" if settings[k]["union_model"] != union_run else "")
                                     + ")" for k in settings) + " |",
              "|---|" + "---:|" * len(settings)]
    for n in ROWS:
        lines.append(f"| {n} | " + " | ".join(
            f"{pct(settings[k]['rows'][n]['methods']['auto']['iou'])} / {pct(settings[k]['rows'][n]['methods']['union']['iou'])}"
            for k in settings) + " |")
    lines += ["", "<!-- localize:end -->"]
    md = out_md.read_text() if out_md.exists() else ""
    block = "\n".join(lines)
    if "<!-- localize:begin -->" in md:
        pre, rest = md.split("<!-- localize:begin -->", 1)
        md = pre + block + rest.split("<!-- localize:end -->", 1)[1]
    else:
        md = md.rstrip() + "\n\n" + block + "\n"
    out_md.write_text(md)
    return result


# ---------------------------------------------------------------------------------------------------
# Export


def export(run: str | Path, data: str, out: Path, vectors: Path, union_run: str) -> dict:
    """The Rust crate's model file (safetensors, the big matrices in f16; see crates/localize/src/
    model.rs for the layout) and test vectors: the f16-rounded model's probabilities for spectra from
    every test split, which the Rust forward pass must reproduce."""
    from safetensors.numpy import save_file

    model, ck = load_loc(Path(run) / "model.pt")
    if "up_idx" not in model.state_dict() and ck["n_out"] > 20000:
        raise SystemExit("refusing to export a faithful per-vertex model (hundreds of MB); export a compact one")
    t = Template.load(data)
    sd = {k: v.numpy() for k, v in model.state_dict().items()}
    tensors: dict[str, np.ndarray] = {"mean": sd["mean"].astype(np.float32), "std": sd["std"].astype(np.float32)}
    linears = [m for m in model.net if isinstance(m, nn.Linear)]
    norms = [m for m in model.net if isinstance(m, nn.LayerNorm)]
    for i, (lin, ln) in enumerate(zip(linears[:-1], norms)):
        tensors[f"hidden.{i}.weight"] = lin.weight.detach().numpy().astype(np.float16)
        tensors[f"hidden.{i}.bias"] = lin.bias.detach().numpy().astype(np.float32)
        tensors[f"hidden.{i}.ln_weight"] = ln.weight.detach().numpy().astype(np.float32)
        tensors[f"hidden.{i}.ln_bias"] = ln.bias.detach().numpy().astype(np.float32)
    tensors["output.weight"] = linears[-1].weight.detach().numpy().astype(np.float16)
    tensors["output.bias"] = linears[-1].bias.detach().numpy().astype(np.float32)
    if model.up:
        tensors["upsample.index"] = sd["up_idx"].astype(np.uint16 if sd["up_idx"].max() < 65536 else np.uint32)
        tensors["upsample.weight"] = sd["up_w"].astype(np.float32)
    n = len(t.rest)
    tensors["template.vertices"] = t.rest.astype(np.float32)
    tensors["template.faces"] = t.faces.astype(np.uint16 if n < 65536 else np.uint32)
    tensors["template.mirror"] = t.vertex_sym.astype(np.uint16 if n < 65536 else np.uint32)
    cfg = ck["config"]
    meta = {
        "format": "specunion-localize/1",
        "recipe": json.dumps({"k": int(len(sd["mean"])) + (0 if model.scale_feature else 1), "bc": "dirichlet", "mass": "lumped", "laplacian": "cotan"}),
        "layer_norm_eps": "1e-05",
        "scale_feature": "true" if model.scale_feature else "false",
        "features": "ln(lambda_i / lambda_k + 1e-4) for i < k, ln(lambda_k); lambda in 1/m^2",
        "model": cfg["model"], "setting": cfg["setting"], "seed": str(cfg["seed"]),
        "union_model": str(cfg["union"]),
        "train_command": "python -m specunion_train.localize " + " ".join(
            f"--{k.replace('_', '-')} {v}" for k, v in cfg.items()),
        "template": f"anny body, {n} vertices, rest pose, metres",
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    save_file(tensors, str(out), metadata=meta)
    # The shipped numbers are the rounded model's, what the binary runs: the file read back.
    model, _ = load_exported(out)
    # Test vectors: a few spectra of every split, predicted (union) and single parts.
    union, _ = load_model(Path(union_run) / "model.pt")
    lam = []
    for name in ("test_a/known", "test_b/unknown_remeshed"):
        d = load_split(data, name)
        lam += [union_prediction(union, d["lam_a"][:3], d["lam_b"][:3]), d["lam_a"][:2]]
    lam = np.concatenate(lam)
    prob = probabilities(model, lam)
    area = t.vertex_area
    pick = np.linspace(0, n - 1, 400).round().astype(int)
    vectors.write_text(json.dumps({
        "note": "made by python -m specunion_train.localize --export; probabilities of the f16-rounded model (PyTorch f32)",
        "vertices": pick.tolist(),
        "cases": [{"eigenvalues": l.tolist(), "probabilities": p[pick].astype(float).tolist(),
                   "covered_area_fraction": float(area[p >= 0.5].sum() / area.sum())} for l, p in zip(lam, prob)],
    }, indent=1))
    size = out.stat().st_size
    print(f"wrote {out} ({size / 1e6:.2f} MB) and {vectors}")
    return {"bytes": size}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f, v in asdict(LocConfig()).items():
        if isinstance(v, bool):
            ap.add_argument(f"--{f.replace('_', '-')}", type=lambda x: x.lower() in ("1", "true", "yes"), default=v)
        else:
            ap.add_argument(f"--{f.replace('_', '-')}", type=type(v), default=None if f == "dropout" else v)
    ap.add_argument("--report", nargs="+", metavar="LABEL=RUN",
                    help="evaluate these runs or exported .safetensors files (the first is the shipped one) instead of training")
    ap.add_argument("--carry", nargs="+", action="extend", default=[], metavar="LABEL",
                    help="with --report: settings of the previous results_localize.json to keep (as LABEL*)")
    ap.add_argument("--export", metavar="RUN", help="write the Rust crate's model file from this run")
    ap.add_argument("--make-extra", type=int, metavar="N", help="write N extra training regions (loc_extra.npz)")
    args = vars(ap.parse_args())
    runs = args.pop("report")
    exp = args.pop("export")
    carried = args.pop("carry")
    n_extra = args.pop("make_extra")
    if n_extra:
        torch.set_num_threads(args["threads"])
        make_extra(args["data"], n_extra, seed=args["seed"] + 1)
        return
    if exp:
        root = Path(__file__).resolve().parents[2] / "crates" / "localize" / "models"
        export(exp, args["data"], root / "localize.safetensors", root / "localize_test_vectors.json", args["union"])
        return
    if runs:
        torch.set_num_threads(args["threads"])
        report(dict(r.split("=", 1) for r in runs), args["data"], args["union"],
               Path("results_localize.json"), Path("RESULTS.md"), carried)
        return
    if args["dropout"] is None:
        args["dropout"] = 0.5 if args["model"] == "faithful" else LocConfig.dropout
    train(LocConfig(**args))


if __name__ == "__main__":
    main()
