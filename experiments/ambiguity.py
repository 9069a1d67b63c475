"""Geometric ambiguity: how many shapes of each collection can be oriented from geometry at all (issue 8).

A shape is *ambiguous* when a rotation that moves its up by more than 15° maps it onto itself: a
round rug turned over, a radiator or a plain slab turned by 180°, a box on its side.  A method
that sees only the point cloud cannot tell exactly symmetric poses apart, so under random
rotations it is right on such a shape at most 1/k of the time, k the number of distinct ups (15°
apart) among the shape's symmetries.  The mean of 1/k over a collection is its **geometric
ceiling**; the greedy oracle (which knows the true up) ignores it.

How it is measured, for each shape (its complete cloud: 2,048 surface samples drawn by area, the
procedural library 1,024):
- the cloud is split into two halves, two independent samplings of the same surface (``--points``
  each, at most half the cloud); the chamfer distance between them is the shape's *noise floor*;
- candidate symmetries: rotations about each principal axis by multiples of 30°, and half turns
  about axes in each principal plane every 30° (a symmetry of the shape is one of its covariance,
  which leaves only these when the eigenvalues are distinct, and these families when two are
  close); each candidate whose chamfer is under ``--prefilter`` times the floor is refined by ICP
  (``trimesh.registration.icp``, rotation only);
- a refined rotation is a symmetry when the chamfer between one half and the other half turned by
  it is at most ``tau`` times the noise floor; the report gives two values of ``tau``.

So "symmetric" means "the same up to what this many samples can resolve": the ceiling is an
estimate at that resolution, not a bound.  A learned model can use differences below it (on the
procedural library, halves of 512 points, the shipped model scores above the estimate).
Symmetries that no candidate comes near are missed, which raises the estimate.

Beside the ceiling it scores the shipped model (or ``--checkpoint``) on the same shapes, under
sphere rotations (``--repeats`` a shape, TTA 1), with do nothing and the oracle, overall and on the
unambiguous and the ambiguous shapes apart, on shapes it never trained on: the val and test
splits of the collections it trained on, all of the others (``--on SOURCE:SPLIT``).  It also asks
whether the ambiguity would sharpen the orient tool's confidence (AUROC of each signal).

    python experiments/ambiguity.py --on sh3d flightgear:all zeroad procedural:test --out results/ambiguity
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from upright_jax.orient.geometry import axis_angle, principal_spreads, unit  # noqa: E402

#: a rotation is a symmetry of a cloud when the chamfer distance it leaves is at most this many
#: times the noise floor (two independent samplings of the same surface)
SYMMETRY_TAU = 1.25
#: ups closer than this are one pose (the accuracy threshold of the evaluation)
SAME_UP_DEG = 15.0


def chamfer(a: np.ndarray, b: np.ndarray, tree_a=None, tree_b=None) -> float:
    """Symmetric mean nearest-neighbour distance between clouds (n, 3) and (m, 3)."""
    from scipy.spatial import cKDTree

    ta = tree_a if tree_a is not None else cKDTree(a)
    tb = tree_b if tree_b is not None else cKDTree(b)
    return 0.5 * (float(tb.query(a)[0].mean()) + float(ta.query(b)[0].mean()))


def candidate_symmetries(points: np.ndarray, step_deg: float = 30.0) -> list[np.ndarray]:
    """Rotations that a symmetry of the cloud is near: turns about each principal axis by multiples
    of ``step_deg``, and half turns about axes in each principal plane every ``step_deg`` (the
    identity excluded).  A symmetry leaves the covariance unchanged, which allows only these when
    the principal spreads are distinct, and these families when two are close."""
    _, v = principal_spreads(points)
    out = [axis_angle(v[:, i], np.radians(k * step_deg)) for i in range(3)
           for k in range(1, int(round(360 / step_deg)))]
    for i in range(3):
        e1, e2 = v[:, (i + 1) % 3], v[:, (i + 2) % 3]
        for k in range(1, int(round(180 / step_deg))):  # k = 0 is a principal axis, done above
            t = np.radians(k * step_deg)
            out.append(axis_angle(np.cos(t) * e1 + np.sin(t) * e2, np.pi))
    return out


def self_symmetries(points: np.ndarray, n: int = 1024, prefilter: float = 4.0, seed: int = 0) -> dict:
    """The near-symmetries of a cloud (N, 3) of surface samples drawn by area, N ≥ 2n:
    ``{"floor": float, "found": [(ratio, R (3, 3)), ...]}``.

    The cloud is split at random into two halves of ``n`` points, two samplings of one surface;
    ``floor`` is the chamfer distance between them.  Each candidate rotation
    (``candidate_symmetries``) that leaves at most ``prefilter`` times the floor is refined by ICP
    (``trimesh.registration.icp``, rotation only) and kept with ``ratio``, the chamfer between one
    half and the other turned by it, over the floor."""
    import trimesh
    from scipy.spatial import cKDTree

    p = np.asarray(points, np.float64)
    if len(p) < 2 * n:
        raise ValueError(f"self_symmetries: {len(p)} points, fewer than 2 × {n}")
    p = p - p.mean(0)
    idx = np.random.default_rng(seed).permutation(len(p))
    a, b = p[idx[:n]], p[idx[n:2 * n]]
    ta, tb = cKDTree(a), cKDTree(b)
    floor = chamfer(a, b, ta, tb)
    found = []
    if not floor > 0:
        return {"floor": floor, "found": found}
    for r in candidate_symmetries(p):
        if chamfer(a, b @ r.T, tree_a=ta) > prefilter * floor:
            continue
        init = np.eye(4)
        init[:3, :3] = r
        m, _, _ = trimesh.registration.icp(b, a, initial=init, threshold=1e-6, max_iterations=30,
                                           reflection=False, translation=False, scale=False)
        r2 = np.asarray(m)[:3, :3]
        found.append((chamfer(a, b @ r2.T, tree_a=ta) / floor, r2))
    return {"floor": floor, "found": found}


def pose_count(found: list, up, tau: float = SYMMETRY_TAU, tol_deg: float = SAME_UP_DEG) -> int:
    """k: how many distinct ups (more than ``tol_deg`` apart) the symmetries in ``found`` (ratio ≤
    ``tau``) send ``up`` to, ``up`` itself included.  k > 1: the cloud looks the same in k poses
    with different ups, so from its geometry an answer is right in at most 1/k of them."""
    u0 = unit(up)
    ups = [u0]
    cos = np.cos(np.radians(tol_deg))
    for ratio, r in found:
        if ratio <= tau:
            u = r @ u0
            if all(float(u @ w) < cos for w in ups):
                ups.append(u)
    return len(ups)


TAUS = (SYMMETRY_TAU, 1.5)


def upright(points: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The cloud turned so that its true ``up`` is +z."""
    import trimesh

    r = trimesh.geometry.align_vectors(np.asarray(up, np.float64), [0.0, 0.0, 1.0])[:3, :3]
    return np.asarray(points, np.float64) @ r.T


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--on", nargs="+", default=None,
                    metavar="SOURCE[:SPLIT]", help="sources of complete clouds, as the model's config names them, "
                    "each with its split (train, val, test, all; default: --splits); default sh3d flightgear:all "
                    "zeroad procedural:test (--smoke: the tiny library)")
    ap.add_argument("--splits", nargs="+", default=["val", "test"],
                    help="splits measured where --on names none (the model is scored on them)")
    ap.add_argument("--checkpoint", default=None, help="default: the shipped assets/models/orient")
    ap.add_argument("--points", type=int, default=1024,
                    help="points in each half (at most half of what a source stores: the procedural library has 1,024)")
    ap.add_argument("--prefilter", type=float, default=4.0)
    ap.add_argument("--repeats", type=int, default=4, help="sphere rotations a shape for the model")
    ap.add_argument("--max-shapes", type=int, default=0, help="at most this many shapes a source (0: all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="OUT.md, .json, .png (default results/ambiguity; --smoke: a temporary folder)")
    ap.add_argument("--no-progress", action="store_true")
    import paper_common as C

    ap.add_argument("--smoke", action="store_true", help=C.SMOKE_HELP + "; 4 shapes of 64 + 64 points, 1 rotation each")
    args = ap.parse_args(argv)
    if args.smoke:
        args.on = args.on or [f"{C.smoke_data()}:all"]
        args.points, args.max_shapes, args.repeats, args.no_progress = 64, args.max_shapes or 4, 1, True
        args.out = args.out or os.path.join(C.smoke_out("ambiguity"), "ambiguity")
    args.on = args.on or ["sh3d", "flightgear:all", "zeroad", "procedural:test"]
    args.out = args.out or "results/ambiguity"

    from tqdm import tqdm

    from upright_jax.config import save_json_atomic
    from upright_jax.data.dataset import atomic_write, atomic_write_text
    from upright_jax.data.sources import get_dataset, named_source
    from orient_files import auroc
    from upright_jax.eval import evaluate_errors, load_model, make_batch_eval, summarize
    from upright_jax.models import SELF_CHECK_SIGMA_DEG, from_config

    t0 = time.time()
    config, network, env_params, params, ckpt = load_model(args.checkpoint)
    run = make_batch_eval(from_config(config, network, env_params).replace(rotations="sphere"))
    trained = sorted({e["source"] for e in config["data"].get("mixture", [])} or {config["data"]["source"]})
    rows = []
    for item in args.on:
        source, splits = (item.split(":", 1)[0], item.split(":", 1)[1].split(",")) if ":" in item else (item, args.splits)
        bad = [s for s in splits if s not in ("train", "val", "test", "all")]
        if bad:
            raise SystemExit(f"error: --on {item}: unknown split {bad[0]!r} (train, val, test, all)")
        ds = get_dataset(named_source(config["data"], source), progress=False)
        if ds.prerotated:
            raise SystemExit(f"error: {source}: pre-rotated scans have no upright cloud to test for symmetry")
        keep = np.zeros(len(ds), bool)
        for s in splits:
            keep |= np.ones(len(ds), bool) if s == "all" else ds.split == {"train": 0, "val": 1, "test": 2}[s]
        ds = ds.subset(keep)
        if args.max_shapes and len(ds) > args.max_shapes:
            ds = ds.subset(np.arange(len(ds)) < args.max_shapes)
        half = min(args.points, ds.points.shape[1] // 2)  # a source stored with fewer points uses all of them
        if half < 64:
            raise SystemExit(f"error: {source}: {ds.points.shape[1]} points a cloud, too few to split in two")
        ks = {tau: [] for tau in TAUS}
        best_ratio = []
        it = range(len(ds))
        if not args.no_progress:
            it = tqdm(it, desc=f"symmetries {source}", unit="shape", dynamic_ncols=True)
        for i in it:
            s = self_symmetries(upright(ds.points[i], ds.up[i]), half, args.prefilter, args.seed + i)
            moving = [(ratio, r) for ratio, r in s["found"]
                      if float((r @ np.array([0, 0, 1.0]))[2]) < np.cos(np.radians(SAME_UP_DEG))]
            best_ratio.append(min([ratio for ratio, _ in moving], default=np.inf))
            for tau in TAUS:
                ks[tau].append(pose_count(s["found"], [0.0, 0.0, 1.0], tau))
        # the model on the same shapes, ``repeats`` sphere rotations each
        reps = max(1, args.repeats)
        pts = np.repeat(ds.points, reps, axis=0)
        ups = np.repeat(ds.up, reps, axis=0)
        err = evaluate_errors(run, params, pts, ups, args.seed, 64)
        row = {"source": source, "data": ds.source, "splits": splits, "n_shapes": len(ds), "points_each_half": half,
               "trained_on_this_source": source in trained or any(t.startswith(source) for t in trained),
               "repeats": reps, "overall": {k: summarize(err[k]) for k in ("agent", "identity", "oracle")},
               "best_ratio": [float(x) for x in best_ratio], "names": [str(x) for x in ds.name], "by_tau": {}}
        shape_acc = (err["agent"] <= 15.0).reshape(len(ds), reps).mean(1)
        correct = err["agent"] <= 15.0
        conf = np.exp(-np.asarray(err["check_deg"], np.float64) ** 2 / (2 * SELF_CHECK_SIGMA_DEG ** 2))
        row["shape_acc15"] = [float(x) for x in shape_acc]
        row["auroc_confidence"] = auroc(conf, correct)
        for tau in TAUS:
            k = np.asarray(ks[tau])
            amb = k > 1
            per = np.repeat(amb, reps)
            cats = {}
            for ci, cname in enumerate(ds.category_names):
                m = ds.category == ci
                if m.any():
                    cats[str(cname)] = {"n": int(m.sum()), "ambiguous": float(amb[m].mean()),
                                        "ceiling": float((1.0 / k[m]).mean()), "agent15": float(shape_acc[m].mean())}
            row["by_tau"][str(tau)] = {
                "ambiguous_fraction": float(amb.mean()), "ceiling15": float((1.0 / k).mean()),
                "k": [int(x) for x in k],
                "agent_unambiguous": summarize(err["agent"][~per]), "agent_ambiguous": summarize(err["agent"][per]),
                "oracle_unambiguous": summarize(err["oracle"][~per]),
                "identity_unambiguous": summarize(err["identity"][~per]),
                "per_category": cats,
                # how well each signal tells a right answer (≤ 15°) from a wrong one, per sample
                "auroc_unambiguous": auroc(~per, correct),
                "auroc_confidence_over_k": auroc(conf / np.repeat(k, reps), correct),
                "ambiguous_names": [str(n) for n, a in zip(ds.name, amb) if a]}
        rows.append(row)
        r = row["by_tau"][str(TAUS[0])]
        print(f"{source}: {len(ds)} shapes, ambiguous {r['ambiguous_fraction']:.3f} (tau {TAUS[0]}), ceiling "
              f"{r['ceiling15']:.3f}; agent {row['overall']['agent']['acc15']:.3f} (unambiguous "
              f"{r['agent_unambiguous']['acc15']:.3f}, ambiguous {r['agent_ambiguous']['acc15']:.3f})", flush=True)
    took = time.time() - t0

    head = (f"{datetime.date.today()} {platform.machine()} {os.cpu_count()} CPUs; model {os.path.relpath(ckpt)} "
            f"({config['name']}, trained on the train splits of {' + '.join(trained)}); complete clouds; the model under sphere rotations, {args.repeats} a shape, TTA 1, "
            f"within 15°")
    md = [head, "", "| collection | shapes | τ | ambiguous | geometric ceiling | model (all) | model, unambiguous "
          "| model, ambiguous | do nothing (all) | oracle (all) | AUROC: confidence / unambiguous / confidence ÷ k |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        for tau in TAUS:
            r = row["by_tau"][str(tau)]
            md.append(f"| {row['source']} {'+'.join(row['splits'])} ({row['points_each_half']} + {row['points_each_half']} points)"
                      f"{'' if row['trained_on_this_source'] else ' (never trained on)'} | "
                      f"{row['n_shapes']} | {tau} | {r['ambiguous_fraction']:.3f} | {r['ceiling15']:.3f} | "
                      f"{row['overall']['agent']['acc15']:.3f} | {r['agent_unambiguous']['acc15']:.3f} "
                      f"({r['agent_unambiguous']['n'] // row['repeats']}) | {r['agent_ambiguous']['acc15']:.3f} "
                      f"({r['agent_ambiguous']['n'] // row['repeats']}) | {row['overall']['identity']['acc15']:.3f} | "
                      f"{row['overall']['oracle']['acc15']:.3f} | {fa(row['auroc_confidence'])} / "
                      f"{fa(r['auroc_unambiguous'])} / {fa(r['auroc_confidence_over_k'])} |")
    md += ["", "AUROC: how well a signal ranks the model's right answers (≤ 15°) above its wrong ones, per sample: "
               "the orient tool's confidence, the shape being unambiguous, and the confidence divided by k.",
           "", f"τ: a rotation is a symmetry when the chamfer distance it leaves is at most τ times the noise floor "
               f"(two samplings of the same surface). The ceiling is the mean of 1/k. In brackets: shapes.", ""]
    for row in rows:
        r = row["by_tau"][str(TAUS[0])]
        md += [f"### {row['source']}: by category (τ = {TAUS[0]})", "",
               "| category | shapes | ambiguous | ceiling | model |", "|---|---|---|---|---|"]
        md += [f"| {c} | {v['n']} | {v['ambiguous']:.2f} | {v['ceiling']:.2f} | {v['agent15']:.2f} |"
               for c, v in r["per_category"].items()]
        names = r["ambiguous_names"]
        md += ["", f"Ambiguous shapes ({len(names)}): " + ", ".join(n.split("#")[-1] for n in names[:60])
               + (" …" if len(names) > 60 else ""), ""]
    md.append(f"`python {' '.join(sys.argv)}` ({took:.0f} s)")
    report = {"date": str(datetime.date.today()), "machine": f"{platform.machine()} {os.cpu_count()} CPUs",
              "checkpoint": os.path.relpath(ckpt), "config": config["name"], "taus": list(TAUS),
              "points": args.points, "seconds": took, "rows": rows}
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    save_json_atomic(report, args.out + ".json")
    atomic_write_text(args.out + ".md", "\n".join(md) + "\n")
    plot(rows, args.out + ".png", atomic_write)
    print("\n".join(md))
    return 0


def fa(x) -> str:
    return "–" if x is None else f"{x:.3f}"


def plot(rows: list, path: str, atomic_write) -> None:
    """Bars per collection: the geometric ceiling, the model on all, unambiguous and ambiguous shapes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tau = str(TAUS[0])
    labels = [r["source"] for r in rows]
    series = [("geometric ceiling", [r["by_tau"][tau]["ceiling15"] for r in rows]),
              ("model, all shapes", [r["overall"]["agent"]["acc15"] for r in rows]),
              ("model, unambiguous", [r["by_tau"][tau]["agent_unambiguous"]["acc15"] for r in rows]),
              ("model, ambiguous", [r["by_tau"][tau]["agent_ambiguous"]["acc15"] for r in rows]),
              ("do nothing", [r["overall"]["identity"]["acc15"] for r in rows])]
    fig, ax = plt.subplots(figsize=(8, 4))
    w = 0.8 / len(series)
    for j, (name, vals) in enumerate(series):
        ax.bar(np.arange(len(rows)) + (j - (len(series) - 1) / 2) * w, np.nan_to_num(vals), w, label=name)
    ax.set_xticks(np.arange(len(rows)), labels)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("within 15° (sphere rotations)")
    ax.set_title(f"Geometric ambiguity (τ = {tau}) and the model")
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png"), suffix=".png")
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
