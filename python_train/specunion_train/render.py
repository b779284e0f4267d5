"""The pictures of the docs from the binary's real output: localization (docs/commands.md) and
reconstruction (the README, `--reconstruct`).

`python -m specunion_train.render --parts ../examples/localize/part_a.ply ../examples/localize/part_b.ply
--out ../docs/localize.png` runs `specunion localize PARTS -o <tmp>.ply`, reads the coloured template it
wrote and draws the parts (left, as given: their own pose and meshing) beside the template with its
predicted mask (right, viridis: probability 0 purple → 1 yellow). With `--truth MASK.npy` (a boolean
face mask on the template) a third panel shows the true region.

`--example DIR` first writes example parts: two overlapping regions of a body the union model never saw
(an unknown identity in a test pose, from the dataset in --data), each re-meshed on its own.
Needs matplotlib (`pip install -r requirements-render.txt`).
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from .spectra import find_binary, ply_bytes, submesh


def read_ply(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Vertices, triangles and per-vertex RGB (0–1, or None) of a binary little-endian or ASCII PLY
    with float/double coordinates, optional uchar colours and other scalar properties, triangle faces."""
    data = path.read_bytes()
    end = data.index(b"end_header") + len(b"end_header")
    end = data.index(b"\n", end) + 1
    header = data[:end].decode("ascii").splitlines()
    fmt = next(l.split()[1] for l in header if l.startswith("format"))
    elements: list[tuple[str, int, list[tuple[str, str]]]] = []
    for l in header:
        p = l.split()
        if p[0] == "element":
            elements.append((p[1], int(p[2]), []))
        elif p[0] == "property":
            elements[-1][2].append((p[-1], " ".join(p[1:-1])))
    np_type = {"float": "<f4", "float32": "<f4", "double": "<f8", "float64": "<f8", "uchar": "u1", "uint8": "u1",
               "int": "<i4", "int32": "<i4", "uint": "<u4", "uint32": "<u4", "short": "<i2", "ushort": "<u2"}
    body = data[end:]
    out: dict[str, np.ndarray] = {}
    if fmt == "ascii":
        lines = body.decode("ascii").split("\n")
        i = 0
        for name, n, props in elements:
            rows = [lines[i + j].split() for j in range(n)]
            i += n
            if name == "vertex":
                arr = np.array(rows, dtype=np.float64)
                out.update({p: arr[:, j] for j, (p, _) in enumerate(props)})
            elif name == "face":
                out["faces"] = np.array([r[1:4] for r in rows], dtype=np.int64)
    else:
        off = 0
        for name, n, props in elements:
            if name == "face":
                count_t, idx_t = (np_type[t] for t in props[0][1].split()[1:3])
                dt = np.dtype([("n", count_t), ("i", idx_t, (3,))])
                rec = np.frombuffer(body, dtype=dt, count=n, offset=off)
                if (rec["n"] != 3).any():
                    raise ValueError(f"{path}: only triangle faces are read")
                out["faces"] = rec["i"].astype(np.int64)
                off += dt.itemsize * n
            else:
                dt = np.dtype([(p, np_type[t]) for p, t in props])
                rec = np.frombuffer(body, dtype=dt, count=n, offset=off)
                off += dt.itemsize * n
                if name == "vertex":
                    out.update({p: rec[p].astype(np.float64) for p, _ in props})
    v = np.stack([out["x"], out["y"], out["z"]], axis=1)
    rgb = np.stack([out["red"], out["green"], out["blue"]], axis=1) / 255.0 if "red" in out else None
    return v, out["faces"], rgb


def draw(ax, v: np.ndarray, f: np.ndarray, face_rgb: np.ndarray, title: str, view: tuple[float, float]) -> None:
    """Flat-shaded triangles (a headlight-ish Lambert term on the given colours), equal axes."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    # anny's bodies are z-up, x left–right, −y the front, as matplotlib's 3D axes.
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    az, el = np.radians(view[0]), np.radians(view[1])
    eye = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    shade = 0.35 + 0.65 * np.abs(n @ eye)
    ax.add_collection3d(Poly3DCollection(tri, facecolors=np.clip(face_rgb * shade[:, None], 0, 1), linewidths=0))
    c, r = (v.max(0) + v.min(0)) / 2, (v.max(0) - v.min(0)).max() / 2
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.view_init(elev=view[1], azim=view[0])
    ax.set_box_aspect((1, 1, 1), zoom=1.35)
    ax.set_axis_off()
    ax.set_title(title, fontsize=10)


VIEW = (-70.0, 10.0)  # azimuth, elevation of every panel
PALETTE = [np.array([0.85, 0.45, 0.25]), np.array([0.25, 0.55, 0.85]), np.array([0.45, 0.75, 0.35])]


def pyplot():
    """matplotlib's pyplot on the file-only Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def binary_mesh(binary: Path, command: str, parts: list[Path]):
    """`specunion COMMAND PARTS -o <tmp>.ply`: its stdout and the mesh it wrote (`read_ply`)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.ply"
        run = subprocess.run([str(binary), command, *map(str, parts), "-o", str(out)], check=True,
                             capture_output=True, text=True)
        return run.stdout, read_ply(out)


def parts_figure(plt, parts: list[Path], panels: int, note: str):
    """A figure of `panels` panels in a row, the parts drawn in the first ones; (figure, view)."""
    fig = plt.figure(figsize=(3.2 * panels, 4.2), dpi=110)
    for i, p in enumerate(parts):
        v, f, _ = read_ply(p)
        draw(fig.add_subplot(1, panels, i + 1, projection="3d"), v, f, np.tile(PALETTE[i % 3], (len(f), 1)),
             f"part {i + 1}: {p.name}\n({len(v)} vertices{note})", VIEW)
    return fig, VIEW


def render(parts: list[Path], out: Path, truth: Path | None, binary: Path) -> str:
    plt = pyplot()
    stdout, (tv, tf, rgb) = binary_mesh(binary, "localize", parts)
    panels = len(parts) + 1 + (truth is not None)
    fig, view = parts_figure(plt, parts, panels, "")
    draw(fig.add_subplot(1, panels, len(parts) + 1, projection="3d"), tv, tf, rgb[tf].mean(axis=1),
         "predicted region on the template\n(viridis: p = 0 purple, 1 yellow)", view)
    if truth is not None:
        m = np.load(truth)
        colour = np.where(m[:, None], np.array([0.99, 0.91, 0.15]), np.array([0.27, 0.0, 0.33]))
        draw(fig.add_subplot(1, panels, panels, projection="3d"), tv, tf, colour, "true region (A ∪ B)", view)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return stdout


def write_example(data: str, out: Path) -> None:
    """Two overlapping TEST A regions of an unknown identity in a test pose, each re-meshed on its own
    (as the union report's re-meshed rows), and their true union as a face mask."""
    from .data import DataConfig, load_masks, load_split, remesh

    cfg = DataConfig()
    d = load_split(data, "test_a/unknown")
    ma, mb = load_masks(data, "test_a/unknown")
    bodies = np.load(Path(data) / "bodies.npy", mmap_mode="r")
    with np.load(Path(data) / "masks.npz") as z:
        faces = z["template/faces"]
    row = int(np.flatnonzero(d["meta"][:, 3] == 2)[0])  # the first scenario-2 pair (a partial union)
    ident, pose = int(d["meta"][row, 0]), int(d["meta"][row, 1])
    v = np.asarray(bodies[ident, pose], dtype=np.float64)
    out.mkdir(parents=True, exist_ok=True)
    for name, m in (("part_a", ma[row]), ("part_b", mb[row])):
        pv, pf = remesh(*submesh(v, faces, m), cfg.remesh_keep)
        (out / f"{name}.ply").write_bytes(ply_bytes(pv, pf))
    np.save(out / "truth_union.npy", ma[row] | mb[row])
    (out / "README.md").write_text(
        "# Example parts for `specunion localize`\n\n"
        f"Two overlapping regions of one synthetic anny body (identity {ident}, pose {pose} of the dataset "
        "`python -m specunion_train.data --out data/full --seed 0`: an identity the models never saw in training, "
        "in a test pose), each re-meshed on its own to 70 % of its vertices; metres. `truth_union.npy` is the "
        "true union as a boolean mask over the template's faces. Made by\n"
        f"`python -m specunion_train.render --data {data} --example {out}` (from `python_train/`).\n\n"
        "```sh\nspecunion localize examples/localize/part_a.ply examples/localize/part_b.ply -o union.ply\n```\n")
    print(f"wrote {out}: identity {ident}, pose {pose}, test_a/unknown row {row}")


def render_reconstruction(parts: list[Path], truth: Path | None, out: Path, binary: Path) -> str:
    """The README's reconstruction picture: the parts as given, the body `specunion reconstruct
    PARTS` gives back (rest pose), and the true body in its rest pose."""
    plt = pyplot()
    stdout, (bv, bf, _) = binary_mesh(binary, "reconstruct", parts)
    panels = len(parts) + 1 + (truth is not None)
    fig, view = parts_figure(plt, parts, panels, ", its own pose")
    grey = np.array([0.75, 0.75, 0.72])
    draw(fig.add_subplot(1, panels, len(parts) + 1, projection="3d"), bv, bf, np.tile(grey, (len(bf), 1)),
         "reconstructed from the parts' spectra\n(rest pose)", view)
    if truth is not None:
        tv, tf, _ = read_ply(truth)
        draw(fig.add_subplot(1, panels, panels, projection="3d"), tv, tf, np.tile(grey, (len(tf), 1)),
             "the true body (rest pose)", view)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return stdout


def write_reconstruct_example(out: Path, index: int = 0) -> None:
    """Two depth-camera views (front and back) of a TEST C identity (the wide world's region of tall,
    heavy bodies no training identity comes from) in its first pose, and its true body in the rest
    pose, all on the template's meshing (metres)."""
    from . import views as V
    from .world import WorldConfig, _worker_state, posed_bodies

    cfg = WorldConfig()
    w = _worker_state()
    anny, g = w["anny"], w["g"]
    phen, rng, bodies, _ = posed_bodies(cfg, "test_c", index)
    v, faces = bodies[0], anny.template.faces
    out.mkdir(parents=True, exist_ok=True)
    for name, azimuth in (("front", 0.0), ("back", 180.0)):
        m = V.view_mask(v, faces, V.camera_around(v, azimuth, rng), g.adj, g.areas)
        (out / f"{name}.ply").write_bytes(ply_bytes(*submesh(v, faces, m)))
    rest = anny.bodies([phen], [{}])[0].astype(np.float64)
    (out / "truth_rest.ply").write_bytes(ply_bytes(rest, faces))
    (out / "README.md").write_text(
        "# Example parts for `specunion reconstruct`\n\n"
        f"Two depth-camera views (front and back) of one synthetic anny body: TEST C identity {index} of the wide "
        "world (`specunion_train.world`; a tall, heavy body from the region of shape space no training identity "
        "comes from), in a random pose, on the template's meshing; metres, z up. `truth_rest.ply` is the same "
        "identity in the rest pose, what a spectrum can give back. Made by\n"
        f"`python -m specunion_train.render --reconstruct-example {out}` (from `python_train/`).\n\n"
        "```sh\nspecunion reconstruct examples/reconstruct/front.ply examples/reconstruct/back.ply -o body.ply\n```\n")
    print(f"wrote {out}: test_c identity {index}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="+", type=Path)
    ap.add_argument("--truth", type=Path)
    ap.add_argument("--out", type=Path, default=Path("../docs/localize.png"))
    ap.add_argument("--data", default="data/full")
    ap.add_argument("--example", type=Path, help="write example parts to this folder first")
    ap.add_argument("--reconstruct-example", type=Path, help="write the reconstruction example to this folder")
    ap.add_argument("--reconstruct", action="store_true",
                    help="draw the reconstruction picture of --parts (and --truth, a PLY of the true body)")
    args = ap.parse_args()
    if args.reconstruct_example:
        write_reconstruct_example(args.reconstruct_example)
        return
    if args.reconstruct:
        print(render_reconstruction(args.parts, args.truth, args.out, find_binary()), end="")
        print(f"wrote {args.out}")
        return
    if args.example:
        write_example(args.data, args.example)
        if not args.parts:
            return
    print(render(args.parts, args.out, args.truth, find_binary()), end="")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
