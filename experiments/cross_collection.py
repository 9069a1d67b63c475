"""Leave one collection out (issue 31, points 1 and 3): for each collection, the candidate ranker
(``upright_jax.candidates.Ranker``) trained on the train splits of all the others, tested on all of
it, complete clouds and partial scans, each shape under its own uniform rotation; beside do
nothing, the best principal axis, the hull's resting face, the shipped classifier (its answer, TTA
1), the orient tool as it runs by default (the same model, TTA 4: ``ToolAnswer``) and the geometric
ceiling (``experiments/ambiguity.py``, where measured).

    python experiments/candidate_coverage.py --on sh3d sh3d_partial ... --max-shapes 300   # caches first
    python experiments/cross_collection.py --collections sh3d flightgear zeroad sh3d_default \
        --train-only cand_proc --max-shapes 300 --out results/cross_collection

A collection ``NAME`` is ``data/NAME.npz`` (complete) and ``data/NAME_partial.npz`` (partial, where
it exists); ``--train-only`` collections are only ever trained on.  The shipped classifier trained
on the train splits of sh3d, zeroad and the procedural library: on those its features are of kinds
it has seen, so their rows also give the figures on their val and test splits alone.
"""

from __future__ import annotations

import argparse
import datetime
import glob
import json
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import paper_common  # noqa: E402
from candidate_coverage import commit, load_prepared  # noqa: E402
from upright_jax import candidates as C  # noqa: E402
from upright_jax.orient.predict import expected_calibration_error  # noqa: E402

#: the collections the shipped classifier trained on (train splits)
SHIPPED_TRAINED_ON = ("sh3d", "zeroad", "procedural", "cand_proc")
MODEL_FEATURES = ("model_mass", "model_logmass", "model_rank", "model_max", "is_model", "mass_rel")
#: categories with fewer shapes than this in a held-out file are left out of its per-category line
MIN_CATEGORY = 8
GEOMETRY_FEATURES = tuple(f for f in C.ALL_FEATURES
                          if f not in MODEL_FEATURES + C.AGENT_FEATURES + C.TOOL_FEATURES and f != "model_mass_order"
                          and not f.startswith("views_"))
#: the orient tool's test-time augmentation (``python -m upright_jax.orient``'s default ``--tta``)
TOOL_TTA = 4


class LazyClassifier:
    """``candidates.ClassifierDistribution``, loaded on first use."""

    _clf = None

    def _get(self):
        if self._clf is None:
            self._clf = C.ClassifierDistribution()
        return self._clf

    @property
    def n_points(self):
        return self._get().n_points

    def __call__(self, clouds):
        return self._get()(clouds)

    def views(self, clouds, rng, n_views=C.N_VIEWS):
        return self._get().views(clouds, rng, n_views)


class ToolAnswer:
    """The orient tool's own answer for turned clouds, as ``python -m upright_jax.orient`` gives
    it by default: the shipped model (``orient.predict.ModelPredictor``) at ``TOOL_TTA`` copies,
    each its own seeded sample of the model's points.  Loaded on first use."""

    _pred = None

    def __call__(self, turned, seed, key="up"):
        from upright_jax.config import default_checkpoint
        from upright_jax.orient.predict import ModelPredictor, tool_answers

        if self._pred is None:
            self._pred = ModelPredictor(default_checkpoint(False), tta=TOOL_TTA)
        return tool_answers(self._pred, turned, TOOL_TTA, np.random.default_rng([seed, 10**6 + 4]), key=key)


def shipped_saw(item: str) -> bool:
    """Whether the shipped classifier trained on this collection's train split."""
    base = os.path.basename(item.split(":")[0]).removesuffix(".npz").removesuffix("_partial")
    return base in SHIPPED_TRAINED_ON or base.startswith(("procedural", "cand_proc"))


def acc(err, t):
    return float((np.asarray(err) <= t).mean()) if len(err) else float("nan")


def stack(preps, mask_fn):
    """Features, grades and group sizes of the shapes ``mask_fn(prep)`` keeps, over several
    prepared collections."""
    xs, gs, groups, names = [], [], [], []
    for p in preps:
        keep = mask_fn(p)
        for i in np.flatnonzero(keep):
            if len(p["x"][i]):
                xs.append(p["x"][i])
                gs.append(p["grade"][i])
                groups.append(len(p["x"][i]))
                names.append(p["names"][i])
    return np.concatenate(xs), np.concatenate(gs), np.asarray(groups), names


def choose(ranker, p, snap=None):
    """The ranker's answer for each shape of a prepared collection, the softmax mass of its top
    candidate, and its next candidates.  ``snap`` (S,) bool: for those shapes, its choice among the
    signed axes instead (``orient.predict.snap_to_axes``: what the tool answers for a file whose own
    frame is evidence, or for every file with ``--axis-aligned``) and that axis's mass."""
    from upright_jax.orient.predict import snap_to_axes

    ups, conf, alts = [], [], []
    for i, (x, u) in enumerate(zip(p["x"], p["ups"])):
        s = ranker.score(x)
        order = np.argsort(-s, kind="stable")
        ranked, prob = u[order], C.shape_softmax(s)[order]
        if snap is not None and snap[i]:
            ranked, prob = snap_to_axes(ranked, prob)
        ups.append(ranked[0])
        conf.append(float(prob[0]))
        alts.append(ranked[1:3])
    return np.asarray(ups), np.asarray(conf), alts


def ceilings() -> dict:
    """The geometric ceiling (τ = 1.25) of every collection ``results/ambiguity*.json`` measured,
    by source name (the last file measured wins)."""
    out = {}
    for path in sorted(glob.glob("results/ambiguity*.json")):
        try:
            with open(path) as f:
                rows = json.load(f)["rows"]
        except (OSError, ValueError, KeyError):
            continue
        for r in rows:
            t = r["by_tau"].get("1.25") or next(iter(r["by_tau"].values()))
            out[r["source"]] = {"ceiling": t["ceiling15"], "splits": r["splits"], "n_shapes": r["n_shapes"],
                                "file": path}
    return out


def row_for(name, scan, p, pred, conf, seen):
    true = p["true"]
    err = {k: C.angles_deg(v, true) for k, v in pred.items()}
    hit = err["model"] <= 15.0
    pca = {k: acc(err[k], 15) for k in err if k.startswith("pca_")}
    best_pca = max(pca, key=pca.get)
    cov = np.array([C.angles_deg(u, t[None]).min() <= 15.0 for u, t in zip(p["ups"], true)])
    row = {"name": name, "n_shapes": int(len(true)), "scan": scan,
           "model": {"acc15": acc(err["model"], 15), "acc10": acc(err["model"], 10), "acc5": acc(err["model"], 5),
                     "ci95": C.bootstrap_ci(hit)},
           "shipped_before": {"acc15": acc(err["shipped"], 15), "acc10": acc(err["shipped"], 10),
                              "acc5": acc(err["shipped"], 5), "ci95": C.bootstrap_ci(err["shipped"] <= 15.0)},
           **({"shipped_tool": {"acc15": acc(err["tool"], 15), "acc10": acc(err["tool"], 10),
                                "acc5": acc(err["tool"], 5), "ci95": C.bootstrap_ci(err["tool"] <= 15.0),
                                "tta": TOOL_TTA}} if "tool" in err else {}),
           "do_nothing": {"acc15": acc(err["identity"], 15)},
           "resting_face": {"acc15": acc(err["resting_face"], 15)},
           "best_pca": {"acc15": pca[best_pca], "which": best_pca},
           "candidate_oracle": {"acc15": float(cov.mean())},
           "ranker_geometry_only": {"acc15": acc(err["geometry"], 15), "ci95": C.bootstrap_ci(err["geometry"] <= 15.0)},
           "mean_confidence": float(np.mean(conf)),
           "ece": expected_calibration_error(conf, hit), "_conf": np.asarray(conf, np.float64), "_hit": hit}
    cats, names = np.asarray(p["category"]), p["category_names"]
    ship_hit = err["shipped"] <= 15.0
    tool_hit = err["tool"] <= 15.0 if "tool" in err else None
    row["per_category"] = [{"category": str(names[k]), "n_shapes": int((cats == k).sum()),
                            "model": {"acc15": float(hit[cats == k].mean())},
                            "shipped_before": {"acc15": float(ship_hit[cats == k].mean())},
                            **({"shipped_tool": {"acc15": float(tool_hit[cats == k].mean())}}
                               if tool_hit is not None else {})}
                           for k in np.unique(cats) if (cats == k).sum() >= MIN_CATEGORY]
    if seen:  # the shapes the shipped classifier never trained on
        m = p["split"] != 0
        row["never_trained_splits"] = {"n_shapes": int(m.sum()), "model": {"acc15": acc(err["model"][m], 15)},
                                       "shipped_before": {"acc15": acc(err["shipped"][m], 15)},
                                       **({"shipped_tool": {"acc15": acc(err["tool"][m], 15)}} if "tool" in err else {}),
                                       "ranker_geometry_only": {"acc15": acc(err["geometry"][m], 15)}}
    return row


def calibrate(rows, save_dir=None, mode="sphere", meta=None):
    """The ranker's confidence (its top candidate's share of the softmax) as a probability of being
    within 15°: for each held-out collection, an isotonic fit (``orient.predict.Calibration``) on
    the leave-one-out answers of all the *other* collections, judged on it (``calibrated``: its ECE,
    and how often the answers it gives ``p_correct`` ≥ 0.8 are right), so the figure is for a
    collection the calibration never saw.  ``save_dir``: also the fit on every collection's answers,
    written into the ranker folder's ``calibration.json`` for ``mode`` at TTA 1 (how
    ``CandidatePredictor`` runs; ``axis_aligned`` from the cube run: the choice among the signed
    axes), beside the fits already there."""
    from upright_jax.config import save_json_atomic
    from upright_jax.orient.predict import CALIBRATION_FILE, Calibration, calibration_key

    for r in rows:
        others = [o for o in rows if o["name"] != r["name"]]
        if not others:
            continue
        cal = Calibration.fit(np.concatenate([o["_conf"] for o in others]), np.concatenate([o["_hit"] for o in others]))
        pc, hit = cal(r["_conf"]), r["_hit"]
        hi = pc >= 0.8
        r["calibrated"] = {"ece": expected_calibration_error(pc, hit), "mean_p_correct": float(pc.mean()),
                           "n_p80": int(hi.sum()), "acc_p80": float(hit[hi].mean()) if hi.any() else None}
    if save_dir:
        cal = Calibration.fit(np.concatenate([r["_conf"] for r in rows]), np.concatenate([r["_hit"] for r in rows]))
        path = os.path.join(save_dir, CALIBRATION_FILE)
        old = {}
        if os.path.exists(path):
            with open(path) as f:
                old = json.load(f)
        key = calibration_key(mode, 1)
        meta = dict(meta or {})
        made = {k: meta.pop(k) for k in ("command", "commit") if k in meta}
        save_json_atomic({**meta, "calibrations": {**old.get("calibrations", {}), key: cal.to_dict()},
                          "made_by": {**old.get("made_by", {}), key: made}}, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--collections", nargs="+", required=True)
    ap.add_argument("--train-only", nargs="*", default=[], help="collections only trained on (the procedural library)")
    ap.add_argument("--max-shapes", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-estimators", type=int, default=300)
    ap.add_argument("--train-on", default="train", choices=["train", "unseen-by-shipped", "all"],
                    help="the shapes of the other collections the ranker trains on: their train splits, the shapes "
                         "the shipped classifier never trained on (the val and test splits of the collections it trained "
                         "on, the train splits of the others), so its features there are as on a new collection, or "
                         "all of them (every split: none is the held-out collection's)")
    ap.add_argument("--rotations", default="sphere", choices=["sphere", "cube"],
                    help="how the held-out shapes are turned: uniformly (sphere), or from their stored frame by one of "
                         "the 24 turns between signed axes (cube: files as they come, in another up convention or on a "
                         "side; the tool and the ranker then answer as the orient tool does, among the signed axes "
                         "where the cloud's own frame is evidence, and with --axis-aligned). The ranker always "
                         "trains on uniformly turned shapes")
    ap.add_argument("--agent", action="store_true",
                    help="add the hemisphere agent's look at each candidate (candidates.AgentCheck) to the features")
    ap.add_argument("--save-ranker", default=None, metavar="DIR",
                    help="also fit on the train splits of every collection and save it as DIR/ranker.txt, with its "
                         "calibration on every collection's leave-one-out answers as DIR/calibration.json (the shipped "
                         "one: assets/models/candidates)")
    ap.add_argument("--out", default="results/cross_collection")
    ap.add_argument("--smoke", action="store_true", help="seconds, no real data: two copies of the tiny config's "
                    "procedural library as the collections, 8 shapes, 5 trees, no caches kept; outputs to a temporary "
                    "folder unless --out is given (tests/test_smoke.py)")
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--smoke" in argv and "--collections" not in argv:
        argv += ["--collections", "smoke_a", "smoke_b"]
    args = ap.parse_args(argv)
    if args.smoke:
        import shutil
        import tempfile

        import candidate_coverage

        tmp = tempfile.mkdtemp(prefix="upright_smoke_cross_collection_")
        for scan, sfx in (("complete", ""), ("partial", "_partial")):
            src = paper_common.smoke_data(scan)
            for c in ("smoke_a", "smoke_b"):
                shutil.copy(src, os.path.join(tmp, f"{c}{sfx}.npz"))
        os.environ["UPRIGHT_JAX_CACHE"] = tmp  # where resolve_source finds the two collections
        candidate_coverage.CACHE = os.path.join(tmp, "prepared")
        os.makedirs(candidate_coverage.CACHE, exist_ok=True)
        args.collections, args.train_only = ["smoke_a", "smoke_b"], []
        args.max_shapes, args.n_estimators, args.agent = 8, 5, False
        if args.out == ap.get_default("out"):
            args.out = os.path.join(tmp, "cross_collection")
        print(f"smoke run: outputs go to {os.path.dirname(os.path.abspath(args.out))}", flush=True)
    t0 = time.time()
    from upright_jax.data.sources import resolve_source

    def have(name):
        try:
            resolve_source(name)
            return True
        except Exception:
            return False

    agent = C.AgentCheck() if args.agent else None
    tool = None if args.smoke else ToolAnswer()  # the smoke run has no time for the tool's compile
    clf = LazyClassifier()  # the caches hold the classifier's outputs; it loads only where one is missing

    def prepared(name, rotations="sphere"):
        p = load_prepared(name, clf, args.max_shapes, args.seed, rotations=rotations, agent=agent, tool=tool)
        # the agent's columns (or NaN) and the tool's answer after the features
        p["x"] = [np.concatenate([x, C.extra_columns(u, p["xa"][i] if args.agent else None,
                                                     p["tool"][i] if "tool" in p else None)], 1)
                  for i, (x, u) in enumerate(zip(p["x"], p["ups"]))]
        return p

    preps = {}
    for c in list(args.collections) + list(args.train_only):
        for scan, name in (("complete", c), ("partial", c + "_partial")):
            if have(name):
                preps[(c, scan)] = prepared(name)
    # what each held-out collection is tested on: the same clouds, or its shapes turned among the axes
    tests = preps if args.rotations == "sphere" else {
        (c, scan): prepared(c if scan == "complete" else c + "_partial", args.rotations)
        for (c, scan) in preps if c in args.collections}
    ceil = ceilings()

    def train_mask(p):
        if args.train_on == "all":
            return np.ones(len(p["split"]), bool)
        seen = shipped_saw(p["item"])
        return (p["split"] != 0) if (args.train_on == "unseen-by-shipped" and seen) else (p["split"] == 0)

    rows, importances, leaks = [], [], []
    for held in args.collections:
        train = [p for (c, _), p in preps.items() if c != held]
        if not train:
            raise SystemExit("error: leave-one-out needs at least two collections")
        x, g, groups, train_names = stack(train, train_mask)
        test_names = set(n for (c, _), p in preps.items() if c == held for n in p["names"])
        leak = sorted(test_names & set(train_names))
        leaks.append({"held_out": held, "shared_names": len(leak), "examples": leak[:5]})
        full = C.Ranker(seed=args.seed, n_estimators=args.n_estimators).fit(x, g, groups)
        geo = C.Ranker(seed=args.seed, n_estimators=args.n_estimators, features=GEOMETRY_FEATURES).fit(x, g, groups)
        importances.append(full.importances())
        for scan in ("complete", "partial"):
            p = tests.get((held, scan))
            if p is None:
                continue
            ev = p.get("frame_evidence")  # turned among the axes: where the cloud's frame is evidence
            ups, conf, _ = choose(full, p, snap=ev)
            gups, _, _ = choose(geo, p, snap=ev)
            pred = {"model": ups, "geometry": gups, **{k: p[k] for k in ("shipped", "identity", "resting_face", "tool")
                                                       if k in p},
                    **{k: p[k] for k in p if k.startswith("pca_")}}
            if ev is not None and "tool_axis" in p:  # the tool's default: its axis choice where there is evidence
                pred["tool"] = np.where(ev[:, None], p["tool_axis"], p["tool"])
            seen = shipped_saw(held)
            row = row_for(held, scan, p, pred, conf, seen)
            if ev is not None:  # and with --axis-aligned: among the signed axes for every shape
                aups, aconf, _ = choose(full, p, snap=np.ones(len(p["true"]), bool))
                ahit = C.angles_deg(aups, p["true"]) <= 15.0
                row["frame_evidence_share"] = float(np.mean(ev))
                row["axis_aligned_mode"] = {"model": {"acc15": float(ahit.mean()), "ci95": C.bootstrap_ci(ahit)}}
                if "tool_axis" in p:
                    thit = C.angles_deg(p["tool_axis"], p["true"]) <= 15.0
                    row["axis_aligned_mode"]["shipped_tool"] = {"acc15": float(thit.mean()), "ci95": C.bootstrap_ci(thit)}
                # the calibration of the axis choice (``axis_aligned``), which the frame's evidence uses too
                row["_conf"], row["_hit"], row["ece"] = aconf, ahit, expected_calibration_error(aconf, ahit)
            row["ceiling"] = ceil.get(held, {}).get("ceiling") if scan == "complete" else None
            row["ceiling_from"] = ceil.get(held) if scan == "complete" else None
            row["shipped_trained_on_it"] = seen
            row["trained_on"] = sorted({c for (c, _) in preps if c != held})
            row["rotations"] = args.rotations
            row["n_train_shapes"] = int(len(groups))
            rows.append(row)
            print(f"{held} {scan}: ranker {row['model']['acc15']:.3f} [{row['model']['ci95'][0]:.3f}, "
                  f"{row['model']['ci95'][1]:.3f}] (geometry only {row['ranker_geometry_only']['acc15']:.3f}), shipped "
                  f"{row['shipped_before']['acc15']:.3f}, candidates {row['candidate_oracle']['acc15']:.3f}, resting "
                  f"{row['resting_face']['acc15']:.3f}, PCA {row['best_pca']['acc15']:.3f}, nothing "
                  f"{row['do_nothing']['acc15']:.3f}", flush=True)
    summary = {}
    for scan in ("complete", "partial"):
        rs = [r for r in rows if r["scan"] == scan]
        if rs:
            summary[scan] = {k: {"mean_acc15": float(np.mean([r[k]["acc15"] for r in rs])),
                                 "worst_acc15": float(np.min([r[k]["acc15"] for r in rs])),
                                 "worst": min(rs, key=lambda r: r[k]["acc15"])["name"]}
                             for k in ("model", "shipped_before", "shipped_tool", "ranker_geometry_only",
                                       "candidate_oracle") if all(k in r for r in rs)}
            for k in ("model", "shipped_tool"):
                if all(k in r.get("axis_aligned_mode", {}) for r in rs):
                    a = [r["axis_aligned_mode"][k]["acc15"] for r in rs]
                    summary[scan][f"axis_aligned_{k}"] = {"mean_acc15": float(np.mean(a)), "worst_acc15": float(min(a)),
                                                          "worst": rs[int(np.argmin(a))]["name"]}
    imp = {f: float(np.mean([d.get(f, 0.0) for d in importances])) for f in C.ALL_FEATURES}
    imp = dict(sorted(imp.items(), key=lambda t: -t[1]))
    cmd = paper_common.command_line(__file__, argv)
    took = time.time() - t0
    main_scan = "complete" if "complete" in summary else next(iter(summary))
    rep = {"collections": rows, "mean_acc15": summary[main_scan]["model"]["mean_acc15"],
           "worst_acc15": summary[main_scan]["model"]["worst_acc15"], "mean_worst_over": main_scan,
           "by_scan": summary, "feature_importance_gain": imp, "name_overlap": leaks,
           "train_only": args.train_only, "train_on": args.train_on, "rotations": args.rotations, "agent_features": bool(args.agent), "max_shapes": args.max_shapes, "seed": args.seed,
           "date": str(datetime.date.today()), "machine": f"{platform.machine()} {os.cpu_count()} CPUs, shared",
           "seconds": took, "command": cmd, "commit": commit()}
    if args.save_ranker and args.rotations == "sphere":  # (the cube run only adds the axis choice's calibration)
        from upright_jax.orient.predict import RANKER_FILE

        x, g, groups, _ = stack(list(preps.values()), train_mask)
        path = os.path.join(args.save_ranker, RANKER_FILE)
        C.Ranker(seed=args.seed, n_estimators=args.n_estimators).fit(x, g, groups).save(path)
        rep["saved_ranker"] = {"path": path, "n_train_shapes": int(len(groups)),
                               "trained_on": sorted({c for (c, _) in preps})}
    calibrate(rows, args.save_ranker, "axis_aligned" if args.rotations == "cube" else "sphere",
              {"fitted_on": "the leave-one-collection-out answers of " + ", ".join(args.collections),
               "command": cmd, "commit": rep["commit"]})
    for r in rows:  # the answers behind the calibration, not for the JSON
        r.pop("_conf"), r.pop("_hit")
    trained = {"train": "the train splits of", "all": "every shape (all splits) of",
               "unseen-by-shipped": "the shapes the shipped classifier never trained on (val and test splits where it "
                                    "trained on the train split) of"}[args.train_on]
    md = [f"{rep['date']}, {rep['machine']}; leave one collection out: the ranker trained on {trained} "
          f"the other collections{' and ' + ', '.join(args.train_only) if args.train_only else ''} (complete and "
          f"partial), tested on all of the held-out one (at most {args.max_shapes} shapes a file), each shape under its "
          + ("own uniform rotation" if args.rotations == "sphere" else
             "stored frame turned by one of the 24 turns between signed axes (a file as it comes, in another up "
             "convention or on a side), the ranker still trained under uniform rotations; the ranker and the tool "
             "answer as the tool's default mode does: among the signed axes where the cloud's own frame is evidence "
             "(`orient.geometry.axis_evidence` on its points), freely elsewhere; the ECE is that of the choice among "
             "the axes (`--axis-aligned`)") + "; within 15° unless named", "",
          "| held out | scan | shapes | ranker ≤15 [95 % CI] | ≤10 | ≤5 | geometry-only ranker | shipped classifier, "
          f"TTA 1 [95 % CI] | the orient tool (TTA {TOOL_TTA}) [95 % CI] | candidates hold it (≤15) | resting face | "
          "best PCA axis | do nothing | ceiling | ECE raw / calibrated | p_correct ≥ 0.8: shapes, right |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]

    def calibrated(r):
        c = r.get("calibrated")
        if c is None:
            return f"{r['ece']:.3f} / — | —"
        hi = "—" if c["acc_p80"] is None else f"{c['acc_p80']:.3f}"
        return f"{r['ece']:.3f} / {c['ece']:.3f} | {c['n_p80']}, {hi}"

    def cell(d):
        return "—" if d is None else f"{d['acc15']:.3f} [{d['ci95'][0]:.3f}, {d['ci95'][1]:.3f}]"

    for r in rows:
        m, s = r["model"], r["shipped_before"]
        seen = " (shipped model trained on its train split)" if r["shipped_trained_on_it"] else ""
        ce = "—" if r["ceiling"] is None else f"{r['ceiling']:.3f}"
        md.append(f"| {r['name']}{seen} | {r['scan']} | {r['n_shapes']} | **{m['acc15']:.3f}** [{m['ci95'][0]:.3f}, "
                  f"{m['ci95'][1]:.3f}] | {m['acc10']:.3f} | {m['acc5']:.3f} | {r['ranker_geometry_only']['acc15']:.3f} | "
                  f"{cell(s)} | {cell(r.get('shipped_tool'))} | {r['candidate_oracle']['acc15']:.3f} | "
                  f"{r['resting_face']['acc15']:.3f} | {r['best_pca']['acc15']:.3f} | {r['do_nothing']['acc15']:.3f} | "
                  f"{ce} | {calibrated(r)} |")
    md += ["", "| scan | ranker mean / worst | shipped classifier (TTA 1) mean / worst | the orient tool mean / worst | "
           "geometry-only mean / worst | candidates mean / worst |", "|---|---|---|---|---|---|"]
    for scan, d in summary.items():
        md.append(f"| {scan} | " + " | ".join("—" if k not in d else
                                              f"{d[k]['mean_acc15']:.3f} / {d[k]['worst_acc15']:.3f} ({d[k]['worst']})"
                                              for k in ("model", "shipped_before", "shipped_tool",
                                                        "ranker_geometry_only", "candidate_oracle")) + " |")
    if args.rotations != "sphere":
        md += ["", "The same shapes with `--axis-aligned` (every answer among the signed axes of the frame), and how "
               "many clouds the default mode finds evidence for:", "",
               "| held out | scan | frame evidence | ranker, --axis-aligned [95 % CI] | the tool, --axis-aligned [95 % CI] |"
               " default mode: ranker / the tool | ceiling |", "|---|---|---|---|---|---|---|"]
        for r in rows:
            a = r["axis_aligned_mode"]
            ce = "—" if r["ceiling"] is None else f"{r['ceiling']:.3f}"
            md.append(f"| {r['name']} | {r['scan']} | {r['frame_evidence_share']:.2f} | {cell(a['model'])} | "
                      f"{cell(a.get('shipped_tool'))} | {r['model']['acc15']:.3f} / "
                      f"{r.get('shipped_tool', {}).get('acc15', float('nan')):.3f} | {ce} |")
        md += ["", "| scan | ranker, --axis-aligned mean / worst | the tool, --axis-aligned mean / worst |", "|---|---|---|"]
        for scan, d in summary.items():
            md.append(f"| {scan} | " + " | ".join(
                "—" if k not in d else f"{d[k]['mean_acc15']:.3f} / {d[k]['worst_acc15']:.3f} ({d[k]['worst']})"
                for k in ("axis_aligned_model", "axis_aligned_shipped_tool")) + " |")
    seen_rows = [r for r in rows if "never_trained_splits" in r]
    if seen_rows:
        md += ["", "On the splits the shipped classifier never trained on (val + test) of the collections it trained on:",
               "", "| collection | scan | shapes | ranker | shipped classifier (TTA 1) | the orient tool | geometry-only |",
               "|---|---|---|---|---|---|---|"]
        md += [f"| {r['name']} | {r['scan']} | {r['never_trained_splits']['n_shapes']} | "
               f"{r['never_trained_splits']['model']['acc15']:.3f} | "
               f"{r['never_trained_splits']['shipped_before']['acc15']:.3f} | "
               f"{r['never_trained_splits'].get('shipped_tool', {}).get('acc15', float('nan')):.3f} | "
               f"{r['never_trained_splits']['ranker_geometry_only']['acc15']:.3f} |" for r in seen_rows]
    md += ["", f"By category (at least {MIN_CATEGORY} shapes), ranker / shipped classifier (TTA 1) / the orient tool "
           "within 15°:", ""]
    md += [f"- {r['name']}, {r['scan']}: " + "; ".join(
        f"{c['category']} ({c['n_shapes']}) {c['model']['acc15']:.2f} / {c['shipped_before']['acc15']:.2f} / "
        f"{c.get('shipped_tool', {}).get('acc15', float('nan')):.2f}"
        for c in r["per_category"]) for r in rows if r["per_category"]]
    md += ["", "Feature importance (share of split gain, mean over the folds): "
           + ", ".join(f"{k} {v:.3f}" for k, v in list(imp.items())[:12]),
           "", "Shapes named alike in a held-out collection and its training data: "
           + ", ".join(f"{d['held_out']} {d['shared_names']}" for d in leaks),
           "", "The shipped classifier: its answer at TTA 1 on the same turned clouds (its distribution's mode 0; the "
           "ranker's model features come from it and from its other views). The orient tool: "
           f"`python -m upright_jax.orient`'s answer as it runs by default (the shipped model, TTA {TOOL_TTA}), on the "
           "same turned clouds. best PCA "
           "axis: the best of the four principal-axis rules on that collection (a choice made on the test data). "
           "Resting face: the merged hull plane with the largest area over the squared height of the centre of mass "
           "among those the centre of mass projects inside. Ceiling: experiments/ambiguity.py (τ 1.25) on the splits "
           "it measured (its file is in the JSON). ECE: the expected calibration error (10 bins) of the ranker's "
           "confidence (its top candidate's share of the softmax of the scores), raw and calibrated (an isotonic fit "
           "on the leave-one-out answers of the other collections, both scans; p_correct ≥ 0.8: how many answers it "
           "puts there and the share of them within 15°).", "", f"`{cmd}` ({took:.0f} s)"]
    from upright_jax.config import save_json_atomic
    from upright_jax.data.dataset import atomic_write_text

    save_json_atomic(rep, args.out + ".json")
    atomic_write_text(args.out + ".md", "\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
