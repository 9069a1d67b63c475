"""Candidate coverage (issue 31, point 2): the fraction of shapes with a candidate up within 10° of
the true up, per collection, complete clouds and partial scans, each shape under its own uniform
rotation, with a 95 % bootstrap interval over shapes; and which sources earn their place (coverage
with each source alone and without it).

    python experiments/candidate_coverage.py --on sh3d sh3d_partial flightgear flightgear_partial \
        --max-shapes 300 --out results/candidate_coverage
    python experiments/candidate_coverage.py --smoke        # tiny procedural library, seconds

Each ``--on`` item is a dataset name (``data/NAME.npz``) or path, with ``:SPLIT`` (default ``all``);
``_partial`` in the name marks partial scans.  The candidates, their features and the baselines are
cached under ``runs/candidates/`` for ``experiments/cross_collection.py`` (same seed, same shapes).
"""

from __future__ import annotations

import argparse
import datetime
import os
import pickle
import platform
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import paper_common  # noqa: E402
from upright_jax import candidates as C  # noqa: E402

CACHE = os.path.join("runs", "candidates")
THRESHOLD_DEG = 10.0
#: the tag a source leaves on its candidates (a merged candidate has every source's)
TAG = {"model": "model_rank", "pca": "pca_axis", "hull": "hull_rank"}


def commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def select(ds, split: str, max_shapes: int, seed: int):
    """The split's shapes, at most ``max_shapes`` of them (a seeded choice, kept in stored order)."""
    ds = ds.select_split(split)
    if max_shapes and len(ds) > max_shapes:
        keep = np.zeros(len(ds), bool)
        keep[np.random.default_rng(seed).choice(len(ds), max_shapes, replace=False)] = True
        ds = ds.subset(keep)
    return ds


def load_prepared(item: str, classifier, max_shapes: int, seed: int, rotations: str = "sphere",
                  refresh: bool = False, ds=None, agent=None, tool=None) -> dict:
    """The prepared collection (``candidates.prepare``) of ``NAME[:SPLIT]``, from the cache when it
    is there and has today's features: its candidates, features, grades and baselines, and its
    shapes' names, splits and categories.  ``agent`` (``candidates.AgentCheck``) adds its columns
    (``xa``); ``tool`` (a callable on the turned clouds, ``cross_collection.ToolAnswer``) adds the
    orient tool's own answers (``tool``)."""
    from upright_jax.data.dataset import load_dataset
    from upright_jax.data.sources import resolve_source

    name, split = item.rsplit(":", 1) if ":" in item else (item, "all")
    key = f"{os.path.basename(name).removesuffix('.npz')}_{split}_{rotations}_s{seed}_n{max_shapes}"
    path = os.path.join(CACHE, key + ".pkl")
    out = None
    if ds is None and not refresh and os.path.exists(path):
        with open(path, "rb") as f:
            out = pickle.load(f)
        if any(len(x) and x.shape[1] != len(C.FEATURES) for x in out["x"]):
            out = None  # cached before the features changed
    # turned among the signed axes: also the tool's choice among them and whether the cloud's own frame
    # is evidence for it (what ``python -m upright_jax.orient`` reads for a file as it comes)
    axes = rotations == "cube"
    wanted = {"xa": agent is not None, "tool": tool is not None, "tool_axis": axes and tool is not None,
              "frame_evidence": axes}
    if out is not None and all(k in out for k, want in wanted.items() if want):
        return out
    full = ds if ds is not None else load_dataset(resolve_source(name))
    if full.prerotated:
        raise SystemExit(f"error: {item}: pre-rotated scans have no stored up frame; use complete or partial clouds")
    d = select(full, split, max_shapes, seed)
    if out is None:
        out = C.prepare(d.points, d.up, classifier, seed=seed, rotations=rotations, progress=key)
        out.update(name=key, item=item, scan="partial" if "partial" in os.path.basename(name) else "complete",
                   names=[str(n) for n in d.name], split=np.asarray(d.split), category=np.asarray(d.category),
                   category_names=[str(c) for c in d.category_names], data=d.source)
    todo = {k for k, want in wanted.items() if want and k not in out}
    if todo:
        from upright_jax.orient.geometry import axis_evidence

        turned, _ = C.turn_collection(d.points, d.up, seed, rotations=rotations)
        if "xa" in todo:
            out["xa"] = C.agent_columns(turned, out["ups"], agent, seed, progress=key + " agent")
        if "tool" in todo:
            out["tool"] = tool(turned, seed)
        if "tool_axis" in todo:
            out["tool_axis"] = tool(turned, seed, key="axis_up")
        if "frame_evidence" in todo:
            out["frame_evidence"] = np.array([axis_evidence(t)["aligned"] for t in turned])
    if ds is None:
        os.makedirs(CACHE, exist_ok=True)
        with open(path + ".tmp", "wb") as f:
            pickle.dump(out, f)
        os.replace(path + ".tmp", path)
    return out


def covered(prep: dict, keep=None, threshold: float = THRESHOLD_DEG) -> np.ndarray:
    """(S,) bool: a candidate (of the sources ``keep``, all when None) within ``threshold``."""
    hits = []
    for ups, tags, true in zip(prep["ups"], prep["tags"], prep["true"]):
        m = np.ones(len(ups), bool) if keep is None else np.array(
            [any(TAG[s] in t for s in keep) for t in tags], bool)
        hits.append(bool(m.any()) and float(C.angles_deg(ups[m], true[None]).min()) <= threshold)
    return np.asarray(hits)


def smoke_datasets():
    """Two tiny procedural libraries (complete and partial), built in memory."""
    from upright_jax.data.procedural import build_procedural

    return [("procedural_smoke", build_procedural(16, 512, seed=0, scan="complete", progress=False)),
            ("procedural_smoke_partial", build_procedural(16, 512, seed=0, scan="partial", progress=False))]


def time_inputs(item: str, classifier, n: int, seed: int) -> dict:
    """Milliseconds a shape for what the ranker reads, on the first ``n`` shapes of ``item``
    turned as the yardstick turns them, after one warm-up pass: the classifier's views (one batch),
    ``candidate_ups`` and ``candidate_features``."""
    import contextlib

    from upright_jax.data.dataset import load_dataset
    from upright_jax.data.sources import resolve_source

    name, split = item.rsplit(":", 1) if ":" in item else (item, "all")
    d = select(load_dataset(resolve_source(name)), split, 0, seed)
    turned, _ = C.turn_collection(d.points[:n], d.up[:n], seed)
    classifier.views(turned[:2], np.random.default_rng(seed))  # compile
    try:  # NumPy's and SciPy's thread pools held to one thread (the classifier runs on XLA's own)
        from threadpoolctl import threadpool_limits
    except ImportError:
        def threadpool_limits(_):
            return contextlib.nullcontext()
    with threadpool_limits(1):
        t = time.perf_counter()
        vd, vp, mu, mm, ans = classifier.views(turned, np.random.default_rng(seed))
        t_views = time.perf_counter() - t
        t = time.perf_counter()
        cands = [C.candidate_ups(c, (mu[i], mm[i])) for i, c in enumerate(turned)]
        t_cands = time.perf_counter() - t
        t = time.perf_counter()
        for i, (c, (u, tags)) in enumerate(zip(turned, cands)):
            C.candidate_features(c, u, tags, seed=i, views=(vd[i], vp[i], ans[i]))
        t_feats = time.perf_counter() - t
    k = len(turned)
    return {"item": item, "n_shapes": k, "n_candidates_mean": float(np.mean([len(u) for u, _ in cands])),
            "ms_views": 1e3 * t_views / k, "ms_candidates": 1e3 * t_cands / k, "ms_features": 1e3 * t_feats / k,
            "ms_total": 1e3 * (t_views + t_cands + t_feats) / k}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--on", nargs="+", default=[], metavar="NAME[:SPLIT]")
    ap.add_argument("--max-shapes", type=int, default=300, help="at most this many shapes a collection (0: all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--checkpoint", default=None, help="the classifier whose modes are candidates (default: shipped)")
    ap.add_argument("--no-model", action="store_true", help="geometry only (no classifier modes)")
    ap.add_argument("--refresh", action="store_true", help="recompute even where a cached preparation exists")
    ap.add_argument("--smoke", action="store_true", help="a tiny procedural library, nothing cached")
    ap.add_argument("--speed", type=int, default=0, metavar="N",
                    help="also time the ranker's inputs on the first N shapes of the first --on collection: the "
                         "classifier's views (batched, XLA's threads), the candidates and their features (NumPy on "
                         "one thread), per shape")
    ap.add_argument("--out", default="results/candidate_coverage")
    args = ap.parse_args(argv)
    t0 = time.time()
    clf = None if args.no_model else C.ClassifierDistribution(args.checkpoint)
    if args.smoke:
        preps = [load_prepared(n, clf, 0, args.seed, ds=d) for n, d in smoke_datasets()]
    else:
        if not args.on:
            raise SystemExit("error: name the collections (--on) or pass --smoke")
        preps = [load_prepared(it, clf, args.max_shapes, args.seed, refresh=args.refresh) for it in args.on]
    sources = [s for s in C.SOURCES if s != "model" or clf is not None]
    rows = []
    for p in preps:
        n = len(p["true"])
        hit = covered(p)
        row = {"name": p["name"], "item": p["item"], "scan": p["scan"], "n_shapes": n,
               "n_candidates_mean": float(np.mean([len(u) for u in p["ups"]])),
               "coverage10": float(hit.mean()), "ci95": C.bootstrap_ci(hit, seed=args.seed),
               "coverage15": float(covered(p, threshold=15.0).mean()),
               "coverage5": float(covered(p, threshold=5.0).mean()),
               "alone": {s: float(covered(p, [s]).mean()) for s in sources},
               "without": {s: float(covered(p, [o for o in sources if o != s]).mean()) for s in sources}}
        # the first k candidates by source priority (classifier modes, principal axes, hull planes)
        row["first_k"] = {k: float(np.mean([len(u) and C.angles_deg(u[:k], t[None]).min() <= THRESHOLD_DEG
                                            for u, t in zip(p["ups"], p["true"])])) for k in (1, 3, 6, 12, 20, 32)}
        rows.append(row)
        print(f"{row['name']}: {n} shapes, {row['n_candidates_mean']:.1f} candidates, coverage within 10° "
              f"{row['coverage10']:.3f} [{row['ci95'][0]:.3f}, {row['ci95'][1]:.3f}]; alone "
              + ", ".join(f"{s} {v:.3f}" for s, v in row["alone"].items()) + "; without "
              + ", ".join(f"{s} {v:.3f}" for s, v in row["without"].items()), flush=True)
    speed = time_inputs(args.on[0], clf, args.speed, args.seed) if args.speed and args.on and clf is not None else None
    took = time.time() - t0
    cmd = paper_common.command_line(__file__, argv)
    target = {"complete": 0.97, "partial": 0.93}
    head = (f"{datetime.date.today()}, {platform.machine()} {os.cpu_count()} CPUs (shared with other jobs); each shape "
            f"under its own uniform rotation; candidates: the shipped classifier's {C.N_MODES} modes "
            f"({C.MODE_SEPARATION_DEG:.0f}° apart, TTA 1), the 6 signed principal axes, the {C.N_HULL} largest hull "
            f"planes, de-duplicated within {C.DEDUP_DEG:.0f}°, at most {C.MAX_CANDIDATES}")
    md = [head, "", "| collection | scan | shapes | candidates | coverage ≤10° [95 % CI] | target | ≤15° | ≤5° | "
          + " | ".join(f"{s} alone" for s in sources) + " | " + " | ".join(f"without {s}" for s in sources)
          + " | first 6 / 12 / 20 |", "|" + "---|" * (9 + 2 * len(sources))]
    for r in rows:
        ok = r["coverage10"] >= target[r["scan"]]
        md.append(f"| {r['name']} | {r['scan']} | {r['n_shapes']} | {r['n_candidates_mean']:.1f} | **{r['coverage10']:.3f}** "
                  f"[{r['ci95'][0]:.3f}, {r['ci95'][1]:.3f}] | {target[r['scan']]:.2f} {'met' if ok else 'MISSED'} | "
                  f"{r['coverage15']:.3f} | {r['coverage5']:.3f} | "
                  + " | ".join(f"{r['alone'][s]:.3f}" for s in sources) + " | "
                  + " | ".join(f"{r['without'][s]:.3f}" for s in sources)
                  + f" | {r['first_k'][6]:.3f} / {r['first_k'][12]:.3f} / {r['first_k'][20]:.3f} |")
    md += ["", "Coverage: the fraction of shapes with a candidate within 10° of the true up. \"alone\": only that "
               "source's candidates; \"without\": every source but it. \"first k\": the first k candidates in the "
               "order classifier modes, principal axes, hull planes (largest first).",
           "The classifier trained on the train splits of sh3d, zeroad and the procedural library: its modes on "
           "those collections include shapes it saw."]
    if speed:
        md += ["", f"Speed on {speed['n_shapes']} shapes of {speed['item']} ({speed['n_candidates_mean']:.1f} candidates "
               f"a shape; NumPy on one thread): the classifier's {C.N_VIEWS} views {speed['ms_views']:.0f} ms, the candidates "
               f"{speed['ms_candidates']:.0f} ms, their features {speed['ms_features']:.0f} ms, "
               f"{speed['ms_total']:.0f} ms a shape in all."]
    md += ["", f"`{cmd}` ({took:.0f} s)"]
    rep = {"date": str(datetime.date.today()), "machine": f"{platform.machine()} {os.cpu_count()} CPUs, shared",
           "threshold_deg": THRESHOLD_DEG, "max_candidates": C.MAX_CANDIDATES, "dedup_deg": C.DEDUP_DEG,
           "rows": rows, "speed": speed, "command": cmd, "commit": commit(), "seconds": took}
    print("\n".join(md))
    if not args.smoke or args.out != ap.get_default("out"):
        from upright_jax.config import save_json_atomic
        from upright_jax.data.dataset import atomic_write_text

        save_json_atomic(rep, args.out + ".json")
        atomic_write_text(args.out + ".md", "\n".join(md) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
