"""Retrieval from partial views, the paper's Table 4 protocol, run through the Rust binary:
`python -m specunion_train.retrieval --data data/full`.

Database: 44 identities × 10 poses of complete anny bodies (the 12 identities the union model never saw,
then the first 32 it did; poses 5–14 of each, so the three poses held out of training are in), added with
`specunion index add --label <identity>`. Queries: for each body, 10 pairs of partial shapes (A, B) whose
union is the whole body, from fresh scenario-1 masks (seed `--seed`, not the training seed): 4,400 pairs.
Top-1/5/10 identity accuracy, always leaving the query's own body out of the ranking, for

- (a) ShapeDNA on the complete bodies themselves (leave-one-out): the reference;
- (b) ShapeDNA on one partial shape (part A of each pair);
- (c) ours: the union spectrum of A and B predicted by the embedded whole-body model (`specunion union
  --pairs --route whole-body`, one batch), then searched with `specunion retrieve` (what `specunion
  retrieve A B` does per query, without paying the model's load 4,400 times); rows `c_route_gate` and
  `c_route_general` fold the same pairs through the gate (`union`'s default) and the general model
  alone (`--routes`); with `--union-methods model,hybrid` also the union by `union --method hybrid`
  (row `c_hybrid`; `c_ours` is always the model's);

each under every signature that applies (area: λ·A/i; raw: λ/i; log: scale-robust; relative: the RMS of
ln(λ_query / λ_shape)), so the default can be chosen by these numbers. Writes `results_retrieval.json` and
a section file `RESULTS_retrieval.md`; with `--keep`, the work folder also has each query pair's type
(`pair_types.json`, for `retrieval_errors.py`).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from . import masks as M
from .built import load_built
from .data import DataConfig, make_pair_types
from .spectra import SpectrumCache, find_binary, ply_bytes, submesh

TOPS = (1, 5, 10)


def pick_bodies(n_identities: int, n_unknown: int, total: int, n_poses: int, poses: int) -> list[tuple[int, int]]:
    unknown = list(range(n_identities - n_unknown, n_identities))[:total]
    known = list(range(total - len(unknown)))
    return [(i, p) for i in unknown + known for p in range(n_poses - poses, n_poses)]


def body_name(i: int, p: int) -> str:
    return f"id{i:02d}_pose{p:02d}"


def retrieve_batch(binary: Path, db: Path, queries: list[list[Path]], signature: str, top: int,
                   work: Path, jobs: int) -> list[list[dict]]:
    """Every query's matches from one `specunion retrieve --queries` process, in order."""
    name = f"queries_{signature}_{len(list(work.glob('queries_*.jsonl')))}"
    listed, out = work / f"{name}.jsonl", work / f"{name}_matches.jsonl"
    listed.write_text("".join(json.dumps({"parts": [str(p) for p in q]}) + "\n" for q in queries))
    cmd = [str(binary), "retrieve", "--db", str(db), "--top", str(top), "--quiet", "--signature", signature,
           "--queries", str(listed), "-o", str(out), "-j", str(jobs)]
    run = subprocess.run(cmd, capture_output=True, text=True)
    if run.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}: exit {run.returncode}: {run.stderr.strip()}")
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(lines) == len(queries), (len(lines), len(queries))
    return [line["matches"] for line in lines]


def accuracy(ranked: list[list[str]], truth: list[str]) -> dict[str, float]:
    return {f"top{t}": float(np.mean([y in r[:t] for r, y in zip(ranked, truth)])) for t in TOPS}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data/full")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--identities", type=int, default=44)
    ap.add_argument("--poses", type=int, default=10)
    ap.add_argument("--pairs-per-body", type=int, default=10)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=".")
    ap.add_argument("--union-methods", default="model",
                    help="comma list of `union --method` values for (c): model (row c_ours), template, hybrid")
    ap.add_argument("--union-model", default=None, metavar="FILE",
                    help="an exported union model (.onnx) for (c) instead of the embedded one, run by tract")
    ap.add_argument("--routes", default=None,
                    help="comma list of `union --route` values for --union-methods model: the first gives "
                         "row c_ours, each other a row c_route_NAME (default: whole-body,gate,general, "
                         "whole-body first as `specunion retrieve` folds parts; general with --union-model)")
    ap.add_argument("--spectra-only", action="store_true", help="fill the spectrum cache and stop")
    ap.add_argument("--keep", default=None, help="move the work folder (the parts' and unions' spectra "
                    "as JSON, the database, the query lists) here instead of removing it")
    args = ap.parse_args()
    t0 = time.time()
    data = Path(args.data)
    built = load_built(data)
    summary, cfg, tpl, g = built.summary, built.cfg, built.tpl, built.g
    bodies = np.load(data / "bodies.npy", mmap_mode="r")
    chosen = pick_bodies(cfg.n_identities, cfg.n_unknown, args.identities, cfg.n_poses, args.poses)
    binary = find_binary()
    rng = np.random.default_rng(args.seed)
    pool = make_pair_types(DataConfig(n_pair_types=200, p_scenario1=1.0), g, rng)

    work = Path(tempfile.mkdtemp(prefix="specunion-retrieval-"))
    (work / "db").mkdir()
    (work / "parts").mkdir()
    db = work / "index.sqlite"
    # Query parts: spectra in one batch (content-hash cache), written as spectrum JSON files.
    cache = SpectrumCache(data / "cache", cfg.recipe, jobs=args.jobs)
    meshes, names, pair_types = [], [], {}
    for i, p in chosen:
        v = bodies[i, p].astype(np.float64)
        meshes.append((v, tpl.faces))
        names.append(f"{body_name(i, p)}_full")
        for q, t in enumerate(rng.choice(len(pool), size=args.pairs_per_body, replace=False)):
            for side, mask in (("a", pool[t].a), ("b", pool[t].b)):
                meshes.append(submesh(v, tpl.faces, mask))
                names.append(f"{body_name(i, p)}_q{q}{side}")
            pair_types[f"{body_name(i, p)}_q{q}"] = int(t)
    # Each query pair's type, for `retrieval_errors.py` (kept with the work folder).
    (work / "pair_types.json").write_text(json.dumps({
        "pairs": pair_types,
        "types": [{"kind_a": t.kind_a, "kind_b": t.kind_b, "area_a": g.area(t.a), "area_b": g.area(t.b),
                   "overlap": g.area(t.a & t.b)} for t in pool]}))
    recipe = {"k": cfg.recipe.k, "bc": cfg.recipe.bc, "mass": cfg.recipe.mass}
    for j in range(0, len(meshes), 400):
        lams = cache.compute(meshes[j:j + 400])
        for name, lam, (v, f) in zip(names[j:j + 400], lams, meshes[j:j + 400]):
            rec = {"path": name, **recipe, "eigenvalues": lam.tolist(), "vertices": len(v), "faces": len(f),
                   "area": float(M.face_areas(v, f).sum())}
            (work / "parts" / f"{name}.json").write_text(json.dumps(rec))
        print(f"  query spectra {min(j + 400, len(meshes))}/{len(meshes)}, {time.time() - t0:.0f} s", flush=True)

    if args.spectra_only:
        return
    # The database: complete bodies, one `index add` per identity (its label).
    for i in sorted({i for i, _ in chosen}):
        files = []
        for j, p in chosen:
            if j == i:
                f = work / "db" / f"{body_name(i, p)}.ply"
                f.write_bytes(ply_bytes(bodies[i, p].astype(np.float64), tpl.faces))
                files.append(str(f))
        subprocess.run([str(binary), "index", "add", "--db", str(db), "--label", f"id{i:02d}", "--quiet",
                        "-j", str(args.jobs), *files], check=True)
    print(f"database: {len(chosen)} bodies, {time.time() - t0:.0f} s", flush=True)

    # (c)'s unions in one batch (`specunion union --pairs`), each written as a spectrum JSON file.
    part = lambda name: work / "parts" / f"{name}.json"  # noqa: E731
    pair_names = [f"{body_name(i, p)}_q{q}" for i, p in chosen for q in range(args.pairs_per_body)]
    (work / "pairs.csv").write_text("".join(f"{part(n + 'a')},{part(n + 'b')}\n" for n in pair_names))
    methods = [m for m in args.union_methods.split(",") if m]
    if "model" not in methods:
        methods.insert(0, "model")
    routes = [r for r in (args.routes or ("general" if args.union_model else "whole-body,gate,general")).split(",")
              if r]
    # (name, union flags): the model method once per route (the first is c_ours), then the other methods,
    # which use the general model whatever the route.
    runs = [("model" if j == 0 else f"route_{r}", ["--method", "model", "--route", r]) for j, r in enumerate(routes)]
    runs += [(m, ["--method", m]) for m in methods if m != "model"]
    union_s = {}
    for method, flags in runs:
        t = time.time()
        subprocess.run([str(binary), "union", "--pairs", str(work / "pairs.csv"), "-o", str(work / "unions.jsonl"),
                        *flags, "--force", "--quiet", "-j", str(args.jobs)]
                       + (["--model", args.union_model, "--engine", "tract"] if args.union_model else []), check=True)
        by_inputs = {}
        for line in (work / "unions.jsonl").read_text().splitlines():
            rec = json.loads(line)
            by_inputs[(rec["inputs"][0]["path"], rec["inputs"][1]["path"])] = rec
        suffix = "union" if method == "model" else f"union_{method}"
        for n in pair_names:
            rec = by_inputs[(str(part(n + "a")), str(part(n + "b")))]
            (work / "parts" / f"{n}_{suffix}.json").write_text(json.dumps({"path": f"{n}_{suffix}", **recipe,
                                                                          "eigenvalues": rec["eigenvalues"]}))
        union_s[method] = time.time() - t
        print(f"unions ({method}): {len(pair_names)} pairs in {union_s[method]:.1f} s", flush=True)

    # The three methods under each signature; the query's own body is left out of its ranking.
    queries = {
        "a_complete": [([part(f"{body_name(i, p)}_full")], (i, p)) for i, p in chosen],
        "b_one_part": [([part(f"{body_name(i, p)}_q{q}a")], (i, p)) for i, p in chosen
                       for q in range(args.pairs_per_body)],
        "c_ours": [([part(f"{body_name(i, p)}_q{q}_union")], (i, p)) for i, p in chosen
                   for q in range(args.pairs_per_body)],
        **{f"c_{m}": [([part(f"{body_name(i, p)}_q{q}_union_{m}")], (i, p)) for i, p in chosen
                      for q in range(args.pairs_per_body)] for m, _ in runs if m != "model"},
    }
    every = ["area", "raw", "log", "relative"]  # area needs the query's area: not a union's
    signatures = {"a_complete": every, "b_one_part": every,
                  **{name: every[1:] for name in queries if name.startswith("c_")}}
    rows: dict[str, dict] = {}
    for method, qs in queries.items():
        for sig in signatures[method]:
            t = time.time()

            found = retrieve_batch(binary, db, [q[0] for q in qs], sig, max(TOPS) + 1, work, args.jobs)
            ranked = [[m["label"] for m in ms if Path(m["path"]).stem != body_name(*q[1])][: max(TOPS)]
                      for q, ms in zip(qs, found)]
            truth = [f"id{i:02d}" for _, (i, _) in qs]
            rows[f"{method}/{sig}"] = {**accuracy(ranked, truth), "n": len(qs),
                                       "seconds_per_query": (time.time() - t) / len(qs)}
            print(f"{method}/{sig}: {rows[f'{method}/{sig}']}", flush=True)

    res = {"rows": rows, "database": {"identities": args.identities, "poses": args.poses, "bodies": len(chosen)},
           "pairs_per_body": args.pairs_per_body, "seed": args.seed, "binary": str(binary),
           "train_hash": summary["train_hash"], "union_batch_s": union_s, "wall_s": time.time() - t0}
    out = Path(args.out)
    (out / "results_retrieval.json").write_text(json.dumps(res, indent=2))
    lines = ["## Retrieval from partial views (the paper's Table 4 protocol)", "",
             f"Regenerate with `python -m specunion_train.retrieval --data {args.data} --seed {args.seed} "
             f"--identities {args.identities} --poses {args.poses} --pairs-per-body {args.pairs_per_body}"
             + (f" --union-methods {args.union_methods}" if args.union_methods != "model" else "")
             + (f" --union-model {args.union_model}" if args.union_model else "")
             + (f" --routes {args.routes}" if args.routes else "")
             + (f" --out {args.out}" if args.out != "." else "") + "`. "
             f"{len(chosen)} complete bodies ({args.identities} identities × {args.poses} poses) indexed by "
             f"`specunion index add`; the queries of each row by one `specunion retrieve --queries`, each query's own body left out. "
             f"(c) `c_ours`: the two parts' union by `specunion union --route {routes[0]}`"
             + (" (what `specunion retrieve A B` folds them with)" if routes[0] == "whole-body" else "")
             + "".join(f"; `c_route_{r}`: by `--route {r}`" for r in routes[1:]) + ". "
             "Paper (SMPL bodies): ours 86.14 / 97.75 / 99.20 %, ShapeDNA on complete shapes "
             "86.59 / 96.81 / 97.72 %.", "",
             "| method / signature | n | top-1 | top-5 | top-10 |", "|---|---:|---:|---:|---:|"]
    for name, r in rows.items():
        lines.append(f"| {name} | {r['n']} | " + " | ".join(f"{r[f'top{t}']:.2%}" for t in TOPS) + " |")
    best = {m: max(signatures[m], key=lambda sig: (rows[f"{m}/{sig}"]["top1"], rows[f"{m}/{sig}"]["top5"]))
            for m in ("a_complete", "c_ours")}
    lines += ["", "Signatures (`crates/retrieve/src/signature.rs`): area λ_i·A / i and raw λ_i / i, Euclidean "
              "(LaPy's ShapeDNA with and without its area normalization); log, the spread of ln(λ_query,i / "
              "λ_shape,i) once the best common scale is removed; relative, the root mean square of the same log "
              "ratios, the scale kept. Best top-1 (then top-5) here: "
              f"{best['a_complete']} for complete shapes, {best['c_ours']} for the unions; `specunion retrieve` "
              "searches with relative unless told otherwise (`--signature auto`)."]
    (out / "RESULTS_retrieval.md").write_text("\n".join(lines) + "\n")
    if args.keep:
        shutil.move(str(work), args.keep)
    else:
        shutil.rmtree(work)  # the body meshes and part spectra (kept when a step fails, to look at)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
