"""Shape from spectrum: a body back from its Laplace–Beltrami spectrum (the paper's §6.1 use, after
Marin et al., 3DV 2019), as `specunion reconstruct` does it.

    python -m specunion_train.reconstruct build --out data/bodies --identities 4000   # bodies, spectra
    python -m specunion_train.reconstruct train --data data/bodies --out runs/reconstruct
    python -m specunion_train.reconstruct export --run runs/reconstruct --data data/bodies
    python -m specunion_train.reconstruct evaluate --data data/bodies --world data/world   # → RESULTS_reconstruct.md

**Bodies** (`build`): anny in its rest pose over its whole shape space, one body per identity of the
wide world's streams (`world.identity_phenotype`: every phenotype parameter and a random share of the
body local changes; `train` outside TEST C's region of tall and heavy bodies, `val` and `test_c` the
wide world's held-out identities, so that their parts in `data/world` can be completed and then
reconstructed). Every body is on the template's connectivity (13,348 vertices, in metres) and its
spectrum is the binary's (Dirichlet, k = 20, lumped; a closed body, so λ1 ≈ 0).

**Decoder** (`train`): the rest-pose vertices' mean and their first `components` principal directions
over the training bodies (PCA by SVD), each scaled to its standard deviation, so a body is
v = mean + Σ_j c_j · basis_j with c ~ N(0, 1) a priori; and an MLP from the spectrum's features
f = ln λ2..λk (in 1/m²: size is in the eigenvalues, which scale as 1/length²) standardized by the
training set's mean and sd, to the code c, trained by the mean squared error on c.

**Export**: `crates/reconstruct/models/body_decoder.safetensors` (the basis in half precision, the
rest f32; metadata: recipe, components, the training command) and its test vectors (PyTorch's codes
and decoded vertices for held-out spectra). The binary refines the network's code by Gauss–Newton
on the spectrum (`crates/reconstruct`).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .spectra import REPO_ROOT, SpectrumCache

GROUPS = ("train", "val", "test_c")
MODEL_DIR = REPO_ROOT / "crates" / "reconstruct" / "models"


def body_path(data: Path, group: str) -> Path:
    return data / f"bodies_{group}.npz"


def build(out: Path, identities: int, held_out: int, jobs: int, seed: int = 0) -> None:
    """Rest-pose bodies and their spectra per group, resumable by group (`bodies_GROUP.npz`)."""
    import torch

    from .bodies import AnnyBodies, body_local_changes
    from .world import WorldConfig, identity_phenotype

    torch.set_num_threads(1)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    anny = AnnyBodies(world=True)
    local = body_local_changes(anny.model.local_change_labels)
    faces = anny.template.faces.astype(np.int32)
    np.save(out / "faces.npy", faces)
    cfg = WorldConfig(seed=seed)
    cache = SpectrumCache(out / "cache", jobs=jobs)
    print(f"anny loaded in {time.time() - t0:.0f} s; {len(anny.template.rest)} vertices, {len(faces)} faces", flush=True)
    for group, n in (("val", held_out), ("test_c", held_out), ("train", identities)):
        path = body_path(out, group)
        if path.exists():
            print(f"{group}: {path} exists", flush=True)
            continue
        phen = [identity_phenotype(cfg, group, i, local) for i in range(n)]
        verts = np.empty((n, len(anny.template.rest), 3), np.float32)
        lam = np.empty((n, cache.recipe.k))
        step = 64
        for i in range(0, n, step):
            v = anny.bodies(phen[i:i + step], [{}] * len(phen[i:i + step]))
            verts[i:i + len(v)] = v
            lam[i:i + len(v)] = np.stack(cache.compute([(x.astype(np.float64), faces) for x in v]))
            print(f"  {group}: {i + len(v)}/{n} in {time.time() - t0:.0f} s", flush=True)
        np.savez(path, vertices=verts, lam=lam,
                 phenotypes=np.array([json.dumps(p, sort_keys=True) for p in phen]))
    summary = {"identities": identities, "held_out": held_out, "seed": seed, "recipe": asdict(cache.recipe),
               "hash": data_hash(out)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"done in {time.time() - t0:.0f} s", flush=True)


def data_hash(data: Path) -> str:
    """SHA-256 over every group's spectra and vertices (float32 bytes)."""
    h = hashlib.sha256()
    for group in GROUPS:
        with np.load(body_path(data, group)) as z:
            h.update(z["lam"].tobytes())
            h.update(z["vertices"].tobytes())
    return h.hexdigest()


def load_group(data: Path, group: str) -> dict[str, np.ndarray]:
    with np.load(body_path(data, group)) as z:
        return {k: z[k] for k in z.files}


def spectrum_features(lam: np.ndarray) -> np.ndarray:
    """ln λ2..λk (1/m²): the closed body's λ1 ≈ 0 is left out."""
    return np.log(np.maximum(lam[:, 1:], 1e-12))


def surface_area(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(B,) areas of bodies (B, n, 3) on faces f."""
    a, b, c = v[:, f[:, 0]], v[:, f[:, 1]], v[:, f[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=2).sum(1)


def height(v: np.ndarray) -> np.ndarray:
    """(B,) heights (m): the extent along z, anny's up axis."""
    return v[:, :, 2].max(1) - v[:, :, 2].min(1)


@dataclass
class DecoderConfig:
    components: int = 48
    pca_bodies: int = 4000  # the basis from the first this many training bodies (an SVD of all is slow)
    width: int = 256
    depth: int = 3
    epochs: int = 300
    lr: float = 2e-3
    weight_decay: float = 1e-4
    batch_size: int = 128
    seed: int = 0


def principal_components(vertices: np.ndarray, components: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean (n·3,), basis (C, n·3) with unit rows, sd (C,)) of the bodies (B, n, 3)."""
    x = vertices.reshape(len(vertices), -1).astype(np.float64)
    mean = x.mean(0)
    _, s, vt = np.linalg.svd(x - mean, full_matrices=False)
    return mean, vt[:components], s[:components] / math.sqrt(len(x) - 1)


def codes_of(vertices: np.ndarray, mean: np.ndarray, basis: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """Whitened codes c (B, C) of bodies: projections onto the basis over their sd."""
    return ((vertices.reshape(len(vertices), -1) - mean) @ basis.T) / sd


class CodeNet:
    """The MLP from standardized spectrum features to the code (torch module built on demand)."""

    @staticmethod
    def build(n_in: int, n_out: int, cfg: DecoderConfig):
        import torch.nn as nn

        layers, width = [], n_in
        for _ in range(cfg.depth):
            layers += [nn.Linear(width, cfg.width), nn.GELU()]
            width = cfg.width
        layers.append(nn.Linear(width, n_out))
        return nn.Sequential(*layers)


def train(data: Path, out: Path, cfg: DecoderConfig) -> dict:
    """PCA of the training bodies, then the code network; writes `out/decoder.npz` (mean, basis,
    sd, feature mean / sd, the network's weights by name) and `out/info.json`."""
    import torch

    torch.set_num_threads(1)
    torch.manual_seed(cfg.seed)
    t0 = time.time()
    tr, va = load_group(data, "train"), load_group(data, "val")
    mean, basis, sd = principal_components(tr["vertices"][:cfg.pca_bodies], cfg.components)
    print(f"PCA of {min(cfg.pca_bodies, len(tr['vertices']))} bodies in {time.time() - t0:.0f} s", flush=True)
    f_tr, f_va = spectrum_features(tr["lam"]), spectrum_features(va["lam"])
    f_mean, f_sd = f_tr.mean(0), f_tr.std(0)
    x = torch.tensor((f_tr - f_mean) / f_sd, dtype=torch.float32)
    y = torch.tensor(codes_of(tr["vertices"], mean, basis, sd), dtype=torch.float32)
    xv = torch.tensor((f_va - f_mean) / f_sd, dtype=torch.float32)
    w = torch.tensor(sd ** 2 / (sd ** 2).sum(), dtype=torch.float32)  # vertex-space squared error
    net = CodeNet.build(x.shape[1], cfg.components, cfg)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, cfg.lr, total_steps=cfg.epochs * -(-len(x) // cfg.batch_size))
    gen = torch.Generator().manual_seed(cfg.seed)
    history = []
    for epoch in range(cfg.epochs):
        net.train()
        perm = torch.randperm(len(x), generator=gen)
        total = 0.0
        for i in range(0, len(x), cfg.batch_size):
            idx = perm[i:i + cfg.batch_size]
            loss = (((net(x[idx]) - y[idx]) ** 2) * w).sum(1).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(idx)
        if epoch % 25 == 24 or epoch == cfg.epochs - 1:
            net.eval()
            with torch.no_grad():
                code = net(xv).double().numpy()
            err = vertex_error(decode(code, mean, basis, sd), va["vertices"])
            history.append({"epoch": epoch + 1, "train_loss": total / len(x), "val_mm": 1000 * float(err.mean())})
            print(f"epoch {epoch + 1}: train {total / len(x):.4f}, val {history[-1]['val_mm']:.1f} mm", flush=True)
    out.mkdir(parents=True, exist_ok=True)
    tensors = {f"net.{k}": v.detach().numpy() for k, v in net.state_dict().items()}
    np.savez(out / "decoder.npz", mean=mean, basis=basis, sd=sd, feature_mean=f_mean, feature_sd=f_sd,
             faces=np.load(data / "faces.npy"), **tensors)
    command = "python -m specunion_train.reconstruct train --data " + str(data) + " --out " + str(out) + "".join(
        f" --{k.replace('_', '-')} {v}" for k, v in asdict(cfg).items())
    info = {"config": asdict(cfg), "command": command, "data": str(data), "data_hash": json.loads((data / "summary.json").read_text())["hash"],
            "history": history, "wall_s": time.time() - t0, "training_bodies": int(len(x))}
    (out / "info.json").write_text(json.dumps(info, indent=2))
    return info


def decode(code: np.ndarray, mean: np.ndarray, basis: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """Bodies (B, n, 3) of whitened codes (B, C)."""
    return (mean + (code * sd) @ basis).reshape(len(code), -1, 3)


def vertex_error(v: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per body, the mean over vertices of |v − truth| (metres)."""
    return np.linalg.norm(v - truth, axis=2).mean(1)


FORMAT = "specunion-body-decoder-1"  # crates/reconstruct/src/decoder.rs reads this


def load_run(run: Path) -> dict[str, np.ndarray]:
    with np.load(run / "decoder.npz") as z:
        return {k: z[k] for k in z.files}


def network_layers(d: dict[str, np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(weight, bias) of the code network's Linear layers in order (`net.0`, `net.2`, ...)."""
    out, i = [], 0
    while f"net.{i}.weight" in d:
        out.append((d[f"net.{i}.weight"], d[f"net.{i}.bias"]))
        i += 2
    return out


def code_of(d: dict[str, np.ndarray], lam: np.ndarray) -> np.ndarray:
    """The network's codes (B, C) for spectra (B, k), in float32 as PyTorch runs it."""
    import torch

    x = torch.tensor((spectrum_features(lam) - d["feature_mean"]) / d["feature_sd"], dtype=torch.float32)
    layers = network_layers(d)
    with torch.no_grad():
        for i, (w, b) in enumerate(layers):
            x = x @ torch.tensor(w, dtype=torch.float32).T + torch.tensor(b, dtype=torch.float32)
            if i + 1 < len(layers):
                x = torch.nn.functional.gelu(x)
    return x.double().numpy()


def shipped_basis(d: dict[str, np.ndarray]) -> np.ndarray:
    """The basis as the file holds it (half precision), back in float64: what the binary decodes with."""
    return d["basis"].astype(np.float16).astype(np.float64)


def export(run: Path, data: Path, out: Path) -> Path:
    """`out/body_decoder.safetensors` and `out/body_decoder_test_vectors.json` (8 held-out spectra:
    PyTorch's codes, and vertices decoded with the half-precision basis)."""
    from safetensors.numpy import save_file

    d = load_run(run)
    info = json.loads((run / "info.json").read_text())
    n = len(d["mean"]) // 3
    c = len(d["sd"])
    tensors = {"mean": d["mean"].reshape(n, 3).astype(np.float32),
               "basis": d["basis"].reshape(c, n, 3).astype(np.float16),
               "sd": d["sd"].astype(np.float32), "faces": d["faces"].astype(np.uint16),
               "feature_mean": d["feature_mean"].astype(np.float32), "feature_sd": d["feature_sd"].astype(np.float32)}
    for k, v in d.items():
        if k.startswith("net."):
            tensors[k] = v.astype(np.float32)
    recipe = json.loads((data / "summary.json").read_text())["recipe"]
    metadata = {"format": FORMAT, "recipe": json.dumps({**recipe, "laplacian": "cotan"}),
                "components": str(c), "training_bodies": str(info["training_bodies"]),
                "data_hash": info["data_hash"], "train_command": info.get("command", ""),
                "features": "ln lambda_2..lambda_k (1/m^2), standardized by feature_mean / feature_sd",
                "code": "whitened: v = mean + sum_j c_j sd_j basis_j", "activation": "gelu (exact, erf)"}
    out.mkdir(parents=True, exist_ok=True)
    path = out / "body_decoder.safetensors"
    save_file(tensors, str(path), metadata=metadata)
    g = load_group(data, "test_c")
    pick = np.arange(0, len(g["lam"]), max(1, len(g["lam"]) // 8))[:8]
    code = code_of(d, g["lam"][pick])
    basis = shipped_basis({"basis": tensors["basis"].reshape(c, -1)})
    mean = tensors["mean"].reshape(-1).astype(np.float64)
    sd = tensors["sd"].astype(np.float64)
    verts = decode(code, mean, basis, sd)
    vectors = {"decoder": path.name, "data_hash": info["data_hash"],
               "bodies": [{"eigenvalues": g["lam"][i].tolist(), "code_pytorch": code[j].tolist(),
                           "vertices_head": verts[j, :50].tolist()} for j, i in enumerate(pick)]}
    (out / "body_decoder_test_vectors.json").write_text(json.dumps(vectors, indent=1))
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB) and {len(pick)} test vectors", flush=True)
    return path


WORLD_OFFSET = {"val": 100_000, "test_c": 200_000}  # world.py's identity offsets of the held-out groups


def read_ply_vertices(path: Path) -> np.ndarray:
    """The vertices of a PLY the binary wrote."""
    from .render import read_ply

    return read_ply(path)[0]


def spectrum_json(lam: np.ndarray) -> dict:
    return {"k": int(len(lam)), "bc": "dirichlet", "mass": "lumped", "eigenvalues": [float(x) for x in lam]}


def run_binary(inputs: list[dict], decoder: Path | None, tmp: Path, name: str, refine: bool = True) -> tuple[dict, np.ndarray]:
    """`specunion reconstruct` on one spectrum (or several parts: one JSON array) on one core: its
    JSON report and the body's vertices."""
    import subprocess

    from .spectra import find_binary

    src = tmp / f"{name}.json"
    src.write_text(json.dumps(inputs[0] if len(inputs) == 1 else inputs))
    body = tmp / f"{name}.ply"
    cmd = [str(find_binary()), "reconstruct", str(src), "-o", str(body), "--force", "--format", "json", "-j", "1", "-q"]
    if decoder is not None:
        cmd += ["--decoder", str(decoder)]
    if not refine:
        cmd.append("--no-refine")
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: {proc.stderr.strip()}")
    return json.loads(proc.stdout), read_ply_vertices(body)


def evaluate(data: Path, world: Path, run: Path, decoder: Path | None, jobs: int, per_group: int) -> dict:
    """Every row of RESULTS_reconstruct.md (module docs): per held-out group, the rest-pose bodies
    from their own spectra (baselines: the mean body, the nearest training body by spectrum; the
    network alone; the binary with refinement), from the posed complete body's spectrum, and from
    two parts completed by the whole-body model."""
    import tempfile
    from concurrent.futures import ThreadPoolExecutor

    from .data import load_split

    d = load_run(run)
    tr = load_group(data, "train")
    faces = np.load(data / "faces.npy")
    mean_body = d["mean"].reshape(-1, 3)
    f_train = spectrum_features(tr["lam"])
    res: dict = {"groups": {}}
    with tempfile.TemporaryDirectory(prefix="reconstruct-") as tmpdir:
        tmp = Path(tmpdir)
        for group in ("val", "test_c"):
            g = load_group(data, group)
            truth = g["vertices"].astype(np.float64)
            n = len(truth)
            rows: dict[str, dict] = {}

            def summary(v: np.ndarray, idx: np.ndarray, extra: dict | None = None) -> dict:
                t = truth[idx]
                return {"bodies": int(len(idx)), "vertex_mm": 1000 * float(vertex_error(v, t).mean()),
                        "height": float(np.mean(np.abs(height(v) - height(t)) / height(t))),
                        "area": float(np.mean(np.abs(surface_area(v, faces) - surface_area(t, faces)) / surface_area(t, faces))),
                        **(extra or {})}

            every = np.arange(n)
            rows["mean body"] = summary(np.broadcast_to(mean_body, truth.shape), every)
            dist = np.sqrt(((spectrum_features(g["lam"])[:, None] - f_train[None]) ** 2).mean(2))
            rows["nearest training body by spectrum"] = summary(tr["vertices"][dist.argmin(1)].astype(np.float64), every)
            net = decode(code_of(d, g["lam"]), d["mean"], shipped_basis(d), d["sd"])
            rows["network (python)"] = summary(net, every)

            def binary_rows(label: str, jobs_in: list[tuple[int, list[dict]]], refine: bool) -> None:
                with ThreadPoolExecutor(jobs) as ex:
                    out = list(ex.map(lambda a: run_binary(a[1][1], decoder, tmp, f"{group}_{label[:4]}_{a[0]}", refine),
                                      enumerate(jobs_in)))
                idx = np.array([i for i, _ in jobs_in])
                verts = np.stack([v for _, v in out])
                rows[label] = summary(verts, idx, {
                    "misfit": float(np.mean([r["misfit"] for r, _ in out])),
                    "start_misfit": float(np.mean([r["start_misfit"] for r, _ in out])),
                    "seconds_median": float(np.median([r["seconds"] for r, _ in out])),
                    "seconds_max": float(np.max([r["seconds"] for r, _ in out])),
                    "iterations": float(np.mean([r["iterations"] for r, _ in out]))})
                print(group, label, json.dumps({k: round(v, 4) for k, v in rows[label].items()}), flush=True)

            own = [(i, [spectrum_json(g["lam"][i])]) for i in range(min(n, per_group))]
            binary_rows("binary, no refinement", own, False)
            binary_rows("binary, refined", own, True)
            c = load_split(world, f"{group}/complete")
            ident = c["meta"][:, 0] - WORLD_OFFSET[group]
            first = [int(np.flatnonzero(ident == i)[0]) for i in range(n) if (ident == i).any()][:per_group]
            posed = [(int(ident[r]), [spectrum_json(c["lam_full"][r])]) for r in first]
            binary_rows("posed complete body, refined", posed, True)
            parts = [(int(ident[r]), [spectrum_json(c["lam_a"][r]), spectrum_json(c["lam_b"][r])]) for r in first]
            binary_rows("two parts: completion, refined", parts, True)
            res["groups"][group] = rows
    res["data_hash"] = json.loads((data / "summary.json").read_text())["hash"]
    res["training_bodies"] = int(len(tr["lam"]))
    return res


def markdown(res: dict, cmd: str) -> str:
    lines = ["# Shape from spectrum: `specunion reconstruct`", "", f"Made by `{cmd}` (from `python_train/`).", "",
             f"Held-out identities (the wide world's `val` and `test_c`, never in training; `test_c` is the region of "
             f"tall and heavy bodies no training identity comes from), rest pose, the template's vertex order, so the "
             f"error is per vertex with no alignment. Training bodies: {res['training_bodies']:,} (data hash "
             f"{res['data_hash'][:12]}…). Columns: mean vertex error (mm); height and surface-area error (mean "
             "relative); the spectrum's misfit after / before refinement (mean |λᵢ − tᵢ| / tᵢ over λ2..λ20); the "
             "binary's seconds per body on one core (median / max) and its accepted steps.", ""]
    for group, rows in res["groups"].items():
        lines += [f"## {group}", "", "| from | bodies | vertex error | height | area | misfit | misfit before | s (median / max) | steps |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for name, r in rows.items():
            m = (f"{100 * r['misfit']:.2f} % | {100 * r['start_misfit']:.2f} % | {r['seconds_median']:.2f} / {r['seconds_max']:.2f} | "
                 f"{r['iterations']:.1f}") if "misfit" in r else " |  |  | "
            lines.append(f"| {name} | {r['bodies']} | {r['vertex_mm']:.1f} mm | {100 * r['height']:.2f} % | "
                         f"{100 * r['area']:.2f} % | {m} |")
        lines.append("")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="rest-pose bodies and their spectra")
    b.add_argument("--out", default="data/bodies")
    b.add_argument("--identities", type=int, default=4000)
    b.add_argument("--held-out", type=int, default=40)
    b.add_argument("--jobs", type=int, default=2)
    t = sub.add_parser("train", help="the PCA decoder and the spectrum-to-code network")
    t.add_argument("--data", default="data/bodies")
    t.add_argument("--out", default="runs/reconstruct")
    for name, value in asdict(DecoderConfig()).items():
        t.add_argument(f"--{name.replace('_', '-')}", type=type(value), default=value)
    e = sub.add_parser("export", help="the decoder file and its test vectors for crates/reconstruct")
    e.add_argument("--run", default="runs/reconstruct")
    e.add_argument("--data", default="data/bodies")
    e.add_argument("--out", default=str(MODEL_DIR))
    v = sub.add_parser("evaluate", help="RESULTS_reconstruct.md")
    v.add_argument("--data", default="data/bodies")
    v.add_argument("--world", default="data/world")
    v.add_argument("--run", default="runs/reconstruct")
    v.add_argument("--decoder", default=None, help="a decoder file for the binary (default: the embedded one)")
    v.add_argument("--jobs", type=int, default=2, help="binary runs at once (each on one core)")
    v.add_argument("--per-group", type=int, default=40, help="bodies per group through the binary (one per identity)")
    v.add_argument("--report", default=str(Path(__file__).resolve().parents[1] / "RESULTS_reconstruct.md"))
    args = ap.parse_args()
    if args.command == "evaluate":
        res = evaluate(Path(args.data), Path(args.world), Path(args.run), Path(args.decoder) if args.decoder else None,
                       args.jobs, args.per_group)
        cmd = (f"python -m specunion_train.reconstruct evaluate --data {args.data} --world {args.world} --run {args.run}"
               + (f" --decoder {args.decoder}" if args.decoder else ""))
        Path(args.report).with_suffix(".json").write_text(json.dumps(res, indent=1))
        Path(args.report).write_text(markdown(res, cmd))
        print(markdown(res, cmd))
    elif args.command == "export":
        export(Path(args.run), Path(args.data), Path(args.out))
    elif args.command == "build":
        build(Path(args.out), args.identities, args.held_out, args.jobs)
    elif args.command == "train":
        cfg = DecoderConfig(**{k: getattr(args, k) for k in asdict(DecoderConfig())})
        train(Path(args.data), Path(args.out), cfg)


if __name__ == "__main__":
    main()
