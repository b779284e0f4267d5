"""Shape retrieval from partial views, the paper's Table 4 protocol, through the real commands.

`python -m specunion_train.retrieval --data data/full --model ../crates/union/models/union.onnx --out runs/retrieval`

1. Database: `--identities` (44) × `--poses` (10) complete bodies from `data/full/bodies.npy`, written as PLY
   and indexed by `specunion index add` (k = 50, label = the identity). Unknown identities (never seen in
   training) come first, then known ones; a known identity's test poses (never seen in training) first.
2. Queries: for every body, `--pairs` (10) pairs of partial shapes whose union is the whole body (data.py's
   scenario 1: B is the complement of A widened by a geodesic band), from pair types drawn with `--seed`
   (not the training types). Part spectra from `specunion spectrum` (cached by content, spectra.py).
3. Methods, each under every signature of `specunion retrieve --signature` (area, raw, log):
   (a) ShapeDNA on the complete body itself; (b) ShapeDNA on one partial shape (A of each pair);
   (c) ours: U(A, B) by the model (`specunion union --pairs`), then retrieved.
   In all three the query's own body is left out of the ranking (for (a) this is leave-one-out; with it in,
   (a) would find itself at distance 0); the table "own body included" is given too.
4. Top-1/5/10 identity accuracy: the fraction of queries with a body of the right identity among the first
   1/5/10 matches. Writes retrieval.json and RETRIEVAL.md into `--out`.

Targets (the issue): (c) within 2 points of (a) at top-1, and at least 30 points above (b).
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from . import masks as M
from .spectra import Recipe, SpectrumCache, find_binary, ply_bytes, submesh

SIGNATURES = ["area", "raw", "log"]
METHODS = {"a": "ShapeDNA, complete body", "b": "ShapeDNA, one partial shape", "c": "ours, union of the pair"}
TOPS = (1, 5, 10)


def choose_bodies(n_total: int, n_poses_total: int, n_unknown: int, n_test_poses: int,
                  identities: int, poses: int) -> list[tuple[int, int]]:
    """(identity, pose) of the database bodies: unknown identities first, test poses first."""
    unknown = list(range(n_total - n_unknown, n_total))
    known = list(range(n_total - n_unknown))
    test_poses = list(range(n_poses_total - n_test_poses, n_poses_total))
    other = [p for p in range(n_poses_total) if p not in test_poses]
    out = []
    for i in (unknown + known)[:identities]:
        order = list(range(n_poses_total)) if i in unknown else test_poses + other
        out += [(i, p) for p in order[:poses]]
    return out


def scenario1_types(g: M.Geometry, n: int, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    """Pairs (A, B) with A ∪ B the whole body, as data.make_pair_types draws scenario 1."""
    out: list[tuple[np.ndarray, np.ndarray]] = []
    while len(out) < n:
        _, a = M.random_region(g, rng)
        b = M.dilate(g, ~a, rng.uniform(0.02, 0.08))
        if M.largest_piece(g, b).sum() != b.sum() or not (M.AREA_RANGE[0] <= g.area(b) <= M.AREA_RANGE[1]):
            continue
        a, b = M.canonical_pair(g, a, b, mirror_b=False)
        if (a | b).all():
            out.append((a, b))
    return out


def run(cmd: list[str]) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[:4])} ... failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return proc


def spectrum_json(path: Path, eigenvalues: np.ndarray, area: float | None) -> str:
    rec = {"path": path.name, "k": len(eigenvalues), "bc": "dirichlet", "mass": "lumped", "laplacian": "cotan",
           "eigenvalues": [float(x) for x in eigenvalues]}
    if area is not None:
        rec["area"] = float(area)
    path.write_text(json.dumps(rec))
    return str(path)


def retrieve(binary: Path, db: Path, query: str, signature: str, top: int) -> list[dict] | None:
    """The matches of one query, or None when the signature cannot take it (area of a union)."""
    proc = subprocess.run([str(binary), "retrieve", "--db", str(db), "--format", "json", "--signature", signature,
                           "--top", str(top), "-q", query], capture_output=True, text=True)
    if proc.returncode != 0:
        if "needs the query's surface area" in proc.stderr:
            return None
        raise RuntimeError(f"retrieve {query} failed: {proc.stderr[-2000:]}")
    return json.loads(proc.stdout)["matches"]


def accuracy(ranked: list[list[str]], truth: list[str]) -> dict[str, float]:
    return {f"top{k}": float(np.mean([t in r[:k] for r, t in zip(ranked, truth)])) for k in TOPS}


def evaluate(args: argparse.Namespace) -> dict:
    from .bodies import AnnyBodies

    t0 = time.time()
    out = Path(args.out)
    (out / "bodies").mkdir(parents=True, exist_ok=True)
    (out / "queries").mkdir(parents=True, exist_ok=True)
    binary = find_binary()
    data = Path(args.data)
    bodies = np.load(data / "bodies.npy")  # (identities, poses, n, 3)
    cfg = json.loads((data / "summary.json").read_text())["config"]
    template = AnnyBodies().template
    faces = template.faces
    g = M.build_geometry(template)
    chosen = choose_bodies(bodies.shape[0], bodies.shape[1], cfg["n_unknown"], cfg["n_test_poses"],
                           args.identities, args.poses)
    unknown = set(range(bodies.shape[0] - cfg["n_unknown"], bodies.shape[0]))
    test_poses = set(range(bodies.shape[1] - cfg["n_test_poses"], bodies.shape[1]))

    # 1. The database.
    db = out / "index.db"
    for suffix in ("", "-wal", "-shm"):
        Path(f"{db}{suffix}").unlink(missing_ok=True)
    by_identity: dict[int, list[str]] = {}
    for i, p in chosen:
        f = out / "bodies" / f"id{i:02d}_pose{p:02d}.ply"
        f.write_bytes(ply_bytes(bodies[i, p].astype(np.float64), faces))
        by_identity.setdefault(i, []).append(str(f))
    for i, files in by_identity.items():
        run([str(binary), "index", "add", "--db", str(db), "--label", f"id{i:02d}", "-j", str(args.jobs), "-q",
             *files])
    rows = json.loads(run([str(binary), "index", "list", "--db", str(db), "--format", "json"]).stdout)
    body_row = {Path(r["path"]).name: r for r in rows}
    print(f"database: {len(rows)} bodies indexed, {time.time() - t0:.0f} s", flush=True)

    # 2. Query pairs and their part spectra.
    rng = np.random.default_rng(args.seed)
    types = scenario1_types(g, args.types, rng)
    cache = SpectrumCache(out / "cache", Recipe(), jobs=args.jobs)
    queries = []  # (identity, body file name, a spectrum, b spectrum, a area)
    for i, p in chosen:
        v = bodies[i, p].astype(np.float64)
        picks = rng.choice(len(types), size=args.pairs, replace=False)
        meshes = [submesh(v, faces, m) for t in picks for m in types[t]]
        lam = cache.compute(meshes)
        for j in range(args.pairs):
            va, fa = meshes[2 * j]  # part A's area, for the area signature of (b)
            area_a = float(M.face_areas(va, fa).sum())
            queries.append((i, f"id{i:02d}_pose{p:02d}.ply", lam[2 * j], lam[2 * j + 1], area_a))
    print(f"queries: {len(queries)} pairs, {cache.computed} part spectra computed, {time.time() - t0:.0f} s",
          flush=True)

    # 3. Query files: (a) the body's own spectrum (k = 20 of its 50, with its area), (b) part A, (c) the union.
    qdir = out / "queries"
    files: dict[str, list[str]] = {"a": [], "b": [], "c": []}
    for name, r in body_row.items():
        files["a"].append(spectrum_json(qdir / f"a_{name}.json", np.asarray(r["eigenvalues"][:20]), r["area"]))
    pairs_csv = qdir / "pairs.csv"
    with open(pairs_csv, "w", newline="") as fh:
        w = csv.writer(fh)
        for n, (_, _, la, lb, area_a) in enumerate(queries):
            fa = spectrum_json(qdir / f"part{n:05d}_a.json", la, area_a)
            fb = spectrum_json(qdir / f"part{n:05d}_b.json", lb, None)
            files["b"].append(fa)
            w.writerow([fa, fb])
    model = ["--model", args.model] if args.model else []
    unions = run([str(binary), "union", "--pairs", str(pairs_csv), "-q", *model]).stdout.splitlines()
    for n, line in enumerate(unions):
        files["c"].append(spectrum_json(qdir / f"union{n:05d}.json", np.asarray(json.loads(line)["eigenvalues"]), None))
    print(f"unions: {len(unions)} by the model, {time.time() - t0:.0f} s", flush=True)

    # 4. Retrieval: top 11 (one more than 10, for the query's own body).
    truth = {"a": [body_row[n]["label"] for n in body_row], "b": [f"id{q[0]:02d}" for q in queries]}
    truth["c"] = truth["b"]
    own = {"a": [body_row[n]["id"] for n in body_row], "b": [body_row[q[1]]["id"] for q in queries]}
    own["c"] = own["b"]
    results: dict = {}
    with ThreadPoolExecutor(args.jobs) as pool:
        for method in METHODS:
            for sig in SIGNATURES:
                matches = list(pool.map(lambda f: retrieve(binary, db, f, sig, 11), files[method]))
                if any(m is None for m in matches):
                    results[f"{method}/{sig}"] = None
                    continue
                excluded = [[m["label"] for m in ms if m["id"] != o][:10] for ms, o in zip(matches, own[method])]
                included = [[m["label"] for m in ms][:10] for ms in matches]
                results[f"{method}/{sig}"] = {"own_body_excluded": accuracy(excluded, truth[method]),
                                              "own_body_included": accuracy(included, truth[method]),
                                              "n": len(matches)}
                print(f"  {method}/{sig}: {results[f'{method}/{sig}']['own_body_excluded']}", flush=True)
    unseen = [(i in unknown) or (p in test_poses) for i, p in chosen]
    return {"results": results, "bodies": len(chosen), "identities": len(by_identity), "queries": len(queries),
            "bodies_unseen_in_training": int(sum(unseen)), "types": args.types, "seed": args.seed,
            "model": args.model or "embedded", "seconds": time.time() - t0}


def markdown(res: dict, cmd: str) -> str:
    lines = ["# Shape retrieval (the paper's Table 4 protocol)", "", f"Regenerate with `{cmd}`.", "",
             f"{res['identities']} identities × {res['bodies'] // max(res['identities'], 1)} poses in the index "
             f"({res['bodies_unseen_in_training']} of the {res['bodies']} bodies unseen in training); "
             f"{res['queries']} query pairs whose union is the whole body; model: {res['model']}. "
             "Identity accuracy; the query's own body is left out of the ranking.", "",
             "| method | signature | top-1 | top-5 | top-10 |", "|---|---|---:|---:|---:|"]
    for key in ("own_body_excluded", "own_body_included"):
        if key == "own_body_included":
            lines += ["", "Own body included (for (b) and (c), the complete version of the query's body is "
                      "in the index):", "", "| method | signature | top-1 | top-5 | top-10 |", "|---|---|---:|---:|---:|"]
        for method, name in METHODS.items():
            for sig in SIGNATURES:
                r = res["results"][f"{method}/{sig}"]
                if r is None:
                    lines.append(f"| ({method}) {name} | {sig} | n/a (no area) | | |")
                else:
                    a = r[key]
                    lines.append(f"| ({method}) {name} | {sig} | {a['top1']:.2%} | {a['top5']:.2%} | {a['top10']:.2%} |")
    lines += ["", "## Targets", ""]
    for sig in SIGNATURES:
        a, b, c = (res["results"][f"{m}/{sig}"] for m in "abc")
        if a is None or b is None or c is None:
            continue
        ta, tb, tc = (x["own_body_excluded"]["top1"] for x in (a, b, c))
        ok = tc >= ta - 0.02 and tc >= tb + 0.30
        lines.append(f"- {sig}: (c) top-1 {tc:.2%} vs (a) {ta:.2%} (within 2 points: {tc >= ta - 0.02}) and (b) "
                     f"{tb:.2%} (30 points above: {tc >= tb + 0.30}): {'met' if ok else 'missed'}")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data/full")
    ap.add_argument("--model", default=None, help="an ONNX union model (default: the one embedded in the binary)")
    ap.add_argument("--out", default="runs/retrieval")
    ap.add_argument("--identities", type=int, default=44)
    ap.add_argument("--poses", type=int, default=10)
    ap.add_argument("--pairs", type=int, default=10, help="query pairs per body")
    ap.add_argument("--types", type=int, default=200, help="scenario-1 pair types to draw the pairs from")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    res = evaluate(args)
    out = Path(args.out)
    (out / "retrieval.json").write_text(json.dumps(res, indent=2))
    cmd = (f"python -m specunion_train.retrieval --data {args.data} --out {args.out}"
           + (f" --model {args.model}" if args.model else "")
           + f" --identities {args.identities} --poses {args.poses} --pairs {args.pairs} --seed {args.seed}")
    text = markdown(res, cmd)
    (out / "RETRIEVAL.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
