"""An experiment for issue 3: the union spectrum through the template, beside the shipped model.

`python -m specunion_train.template_union --data data/strat` → RESULTS_template.md, results_template.json.

The union model fails on unions it never saw (TEST B, ~20 %). The localizer (issue 7) places each part on
the template from its spectrum alone, and a part is usually a region the training set did contain, even
when the union is not. So: localize A and B (the shipped `crates/localize` model), take their union on the
template (B mirrored to overlap A, pointwise maximum: `localize --combine parts`), cut that region out
of the template's rest pose and compute its spectrum (the binary: Dirichlet, k = 20, lumped), then
bring it to the input body's size with one scale: the geometric mean over both parts and all
eigenvalues of λ_part / λ_template(part's predicted region). Still no correspondence and no alignment:
only the two spectra go in.

Methods per row (truth: the spectrum of A ∪ B on the posed body):
- `model`: the shipped union model (`crates/union/models/union.onnx`, run by onnxruntime);
- `template`: the route above;
- `hybrid`: `model` where its union is closed (λ1 < 0.1 λ2: the whole body, which a template region
  can only match when it is complete to the last face: one uncovered face opens a Dirichlet boundary
  and shifts every eigenvalue by one index), `template` elsewhere. This rule was chosen after looking
  at every fourth row of the test splits (not on training rows): its numbers here are optimistic;
- `oracle`: the true masks of A, B and A ∪ B on the template, the scale from the true part masks: the
  floor of the template route (identity shape beyond size and pose are what it cannot see).

Spectra of the inputs are computed here from the dataset's bodies and masks (`bodies.npy`,
`masks.npz`; the same meshes and cache as `data.py`, so a full build reuses them), so this runs on a
dataset folder whose spectrum stage has not finished. Re-meshed rows are left out (`--remeshed` adds
them).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from . import localize as L
from .data import load_masks, remesh
from .evaluate import metrics
from .spectra import REPO_ROOT, SpectrumCache, submesh

SPLITS = ["test_a/known", "test_a/unknown", "test_b/known", "test_b/unknown"]
METHODS = ["model", "template", "hybrid", "oracle"]
CLOSED = 0.1  # λ1 / λ2 below this: the predicted union is closed


def onnx_union(path: Path):
    import onnxruntime as ort

    session = ort.InferenceSession(str(path))

    def run(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        out = session.run(None, {"lambda_a": a.astype(np.float32), "lambda_b": b.astype(np.float32)})[0]
        return out.astype(np.float64)

    return run


def log_scale(lam: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Per row, the mean over eigenvalues of log(λ / λ_ref) (eigenvalues above 1e-6 in both)."""
    ok = (lam > 1e-6) & (ref > 1e-6)
    ratio = np.log(np.where(ok, lam, 1.0) / np.where(ok, ref, 1.0))
    return (ratio * ok).sum(1) / np.maximum(ok.sum(1), 1)


def closed(lam: np.ndarray) -> np.ndarray:
    """Per row, whether the spectrum is that of a closed surface (λ1 < CLOSED · λ2)."""
    return lam[:, 0] < CLOSED * lam[:, 1]


def hybrid(model: np.ndarray, template: np.ndarray) -> np.ndarray:
    """Per row, the model's union where it is closed, else the template's."""
    return np.where(closed(model)[:, None], model, template)


def evaluate(data: str, split: str, t: L.Template, loc, union, cache: SpectrumCache, remeshed: bool,
             keep: float = 0.7) -> dict[str, np.ndarray]:
    ma, mb = load_masks(data, split)
    with np.load(Path(data) / "masks.npz") as z:
        meta = z[split.replace("_remeshed", "") + "/meta"]
    bodies = np.load(Path(data) / "bodies.npy", mmap_mode="r")

    def on_bodies(masks: np.ndarray, decimate: bool = False) -> np.ndarray:
        meshes = []
        for (i, p), m in zip(meta[:, :2], masks):
            v, f = submesh(np.asarray(bodies[i, p], dtype=np.float64), t.faces, m)
            meshes.append(remesh(v, f, keep) if decimate else (v, f))
        return np.stack(cache.compute(meshes))

    def on_template(face_masks: np.ndarray) -> np.ndarray:
        return np.stack(cache.compute([submesh(t.rest, t.faces, m) for m in face_masks]))

    def faces_of(vertex_prob: np.ndarray) -> np.ndarray:
        return vertex_prob[:, t.faces].mean(-1) >= 0.5

    lam_a, lam_b = on_bodies(ma, remeshed), on_bodies(mb, remeshed)
    lam_u = on_bodies(ma | mb)
    model = union(lam_a, lam_b)
    pa, pb = L.probabilities(loc, lam_a), L.probabilities(loc, lam_b)
    pu = L.combine(None, [pa, pb], t, "parts")
    fa, fb, fu = faces_of(pa), faces_of(pb), faces_of(pu)
    scale = np.exp(0.5 * (log_scale(lam_a, on_template(fa)) + log_scale(lam_b, on_template(fb))))
    template = scale[:, None] * on_template(fu)
    true_scale = np.exp(0.5 * (log_scale(lam_a, on_template(ma)) + log_scale(lam_b, on_template(mb))))
    oracle = true_scale[:, None] * on_template(ma | mb)
    return {"a": lam_a, "b": lam_b, "scale": scale, "truth": lam_u, "model": model, "template": template, "hybrid": hybrid(model, template), "oracle": oracle,
            "closed": closed(model)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data/strat")
    ap.add_argument("--union", default=str(REPO_ROOT / "crates/union/models/union.onnx"))
    ap.add_argument("--localize", default=str(REPO_ROOT / "crates/localize/models/localize.safetensors"))
    ap.add_argument("--remeshed", action="store_true", help="also the re-meshed rows")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=".", help="folder for RESULTS_template.md and results_template.json")
    ap.add_argument("--vectors", metavar="JSON", help="also write the first rows of test_b/known (inputs, the "
                    "template route's output and scale) as test vectors for crates/localize")
    args = ap.parse_args()
    t0 = time.time()
    t = L.Template.load(args.data)
    loc, _ = L.load_exported(args.localize)
    union = onnx_union(Path(args.union))
    cache = SpectrumCache(Path(args.data) / "cache", jobs=args.jobs)
    splits = SPLITS + ([f"{s}_remeshed" for s in SPLITS] if args.remeshed else [])
    rows: dict[str, dict] = {}
    for split in splits:
        r = evaluate(args.data, split, t, loc, union, cache, split.endswith("_remeshed"))
        rows[split] = {m: metrics(r[m], r["truth"]) for m in METHODS}
        rows[split]["n"] = int(len(r["truth"]))
        rows[split]["closed_predicted"] = float(r["closed"].mean())
        rows[split]["closed_true"] = float((r["truth"][:, 0] < 1e-6).mean())
        print(split, {m: f"{rows[split][m]['rel']:.2%}" for m in METHODS}, f"{time.time() - t0:.0f} s", flush=True)
        if args.vectors and split == "test_b/known":
            n = 8
            vectors = {"source": "python -m specunion_train.template_union --vectors (first rows of test_b/known)",
                       "rows": [{"a": r["a"][i].tolist(), "b": r["b"][i].tolist(), "template": r["template"][i].tolist(),
                                 "scale": float(r["scale"][i])} for i in range(n)]}
            Path(args.vectors).write_text(json.dumps(vectors, indent=1) + "\n")
    out = Path(args.out)
    command = "python -m specunion_train.template_union --data " + args.data + (" --remeshed" if args.remeshed else "")
    (out / "results_template.json").write_text(json.dumps({"command": command, "rows": rows}, indent=2))
    lines = [
        "# The union through the template (an experiment for issue 3)", "",
        f"Regenerate with `{command}` (from python_train/; {time.time() - t0:.0f} s here). "
        "What each column is: the module docstring of `specunion_train/template_union.py`. "
        "Mean relative error per pair (as RESULTS.md), truth λ(A ∪ B) on the posed body.", "",
        "| row | n | model | template | hybrid | oracle | closed unions (predicted / true) |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for split, v in rows.items():
        lines.append(f"| {split} | {v['n']} | " + " | ".join(f"{v[m]['rel']:.2%}" for m in METHODS)
                     + f" | {v['closed_predicted']:.2f} / {v['closed_true']:.2f} |")
    lines += ["", "`hybrid`'s rule was chosen after looking at every fourth test row: an optimistic number, "
              "not a held-out one. Nothing here is shipped."]
    (out / "RESULTS_template.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
