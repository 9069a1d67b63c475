"""How much would a better up-or-down decision gain the direction classifier, and does the hull's
resting pose (a physical prior, Fu et al. 2008) supply it?

On the same rotated samples as the evaluation (``eval.make_batch_eval``, the shipped classifier
alone, TTA 1), the classifier's distribution over its grid (``models.direction_distribution``) is
split into *modes*: the most probable directions at least ``--separation`` degrees apart, each
refined by the probability-weighted mean within 20° (``networks.decode_direction``) and scored by
its probability; the first mode is the classifier's answer.  A later mode is the most probable
direction far enough from the ones before, not necessarily a local maximum: it may sit on the
flank of an earlier peak.  Rows:

- the classifier as shipped (the first mode), do nothing, the greedy oracle, the resting pose alone;
- ceilings: a perfect choice between the answer and its antipode, and the best of the first k modes;
- the tie-breaker: among the first k modes, the one that maximises ``log p + λ·[the resting pose's
  up is within 30°]``; λ = 0 is the classifier (on 2026-12-16 it differed from the first row in one
  of 315 samples: a shape whose up and down were equally probable, a tie that float rounding in
  the two computations broke either way).

Meant for the validation splits (the choice of what ships is made there).

    python experiments/tiebreak_direction.py [--checkpoint assets/models/orient] --on sh3d:val sh3d_partial:val
"""

from __future__ import annotations

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.dirname(HERE), HERE]  # the package and paper_common, without an install

import numpy as np  # noqa: E402

import paper_common as C  # noqa: E402

NEAR_DEG = 20.0  # a mode's refinement radius (as models.direction_ups)
PRIOR_DEG = 30.0  # a mode agrees with the resting pose within this angle


def modes(p: np.ndarray, grid: np.ndarray, k: int, separation_deg: float) -> list[tuple[np.ndarray, float, int]]:
    """The ``k`` most probable directions of ``p`` over ``grid`` (D, 3), each at least
    ``separation_deg`` from the ones before, as ``(refined unit vector, its probability, its index
    in grid)``; the refinement is ``decode_direction``'s (the weighted mean of the directions within
    NEAR_DEG)."""
    near = grid @ grid.T >= np.cos(np.radians(NEAR_DEG))
    out, taken = [], []
    for j in np.argsort(-p):
        if any(grid[j] @ grid[t] >= np.cos(np.radians(separation_deg)) for t in taken):
            continue
        m = (p[near[j]][:, None] * grid[near[j]]).sum(0)
        out.append((m / np.linalg.norm(m), float(p[j]), int(j)))
        taken.append(j)
        if len(out) == k:
            break
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", default=None, help="a direction classifier (default: the shipped one)")
    ap.add_argument("--on", nargs="+", default=None, metavar="SOURCE:SPLIT",
                    help="default sh3d:val sh3d_partial:val (--smoke: the tiny procedural library)")
    ap.add_argument("--rotations", default="sphere", choices=["hemisphere", "sphere"])
    ap.add_argument("--weights", nargs="+", type=float, default=[0.0, 0.25, 0.5, 1.0, 2.0, 4.0])
    ap.add_argument("--k", nargs="+", type=int, default=[2, 3], help="how many modes the tie-breaker chooses among")
    ap.add_argument("--separation", type=float, default=45.0, help="degrees between two modes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--results", default=None, help="default results/ (--smoke: a temporary folder)")
    ap.add_argument("--stem", default="tiebreak_direction_val")
    ap.add_argument("--smoke", action="store_true", help=C.SMOKE_HELP)
    args = ap.parse_args(argv)
    args.on = args.on or ([f"{C.smoke_data()}:all"] if args.smoke else ["sh3d:val", "sh3d_partial:val"])
    args.results = args.results or (C.smoke_out("tiebreak") if args.smoke else os.path.join(C.REPO, "results"))

    import jax
    import jax.numpy as jnp

    from eval_suite import dataset_for
    from upright_jax.eval import evaluate_errors, load_model, make_batch_eval, stable_pose_up
    from upright_jax.models import DirectionClassifier, direction_distribution, from_config
    from upright_jax.networks import direction_grid

    t0 = time.time()
    config, net, env, params, folder = load_model(args.checkpoint)
    model = from_config(config, net, env, "none").replace(rotations=args.rotations)
    if not isinstance(model, DirectionClassifier):
        raise SystemExit(f"error: {folder}: not a direction classifier (model.kind={model.kind!r})")
    settings = model.settings
    run = make_batch_eval(model, with_points=True)
    @jax.jit
    def dist(params, pts, up, keys):  # on the drawn samples, batched by evaluate_errors as the evaluation is
        flips = jnp.broadcast_to(jnp.eye(3), (pts.shape[0], 3, 3))
        rot0, logp, _ = direction_distribution(net, params, settings, pts, flips)
        return {"rot0": rot0, "logp": logp}

    grid = np.asarray(direction_grid(settings.get("directions", 3)), np.float64)
    kmax = max(args.k)
    per_set, pooled = {}, {}
    for item in args.on:
        ds, _ = dataset_for(item, config)
        err = evaluate_errors(run, params, ds.points, ds.up, args.seed, 64)
        pts, up = err["points"], err["up_true"]
        d = evaluate_errors(dist, params, pts, up, args.seed, 64)
        rot0, logp = d["rot0"].astype(np.float64), d["logp"].astype(np.float64)
        p = np.exp(logp)
        m = [modes(p[i], grid, kmax, args.separation) for i in range(len(pts))]
        # the modes in the input frame: rot0 @ direction
        ups = np.stack([np.stack([rot0[i] @ u for u, _, _ in mi] + [rot0[i] @ mi[-1][0]] * (kmax - len(mi))) for i, mi in enumerate(m)])
        peak = np.array([[w for _, w, _ in mi] + [0.0] * (kmax - len(mi)) for mi in m])
        e_modes = C.angle(ups, up[:, None])  # (B, kmax)
        rest = np.stack([stable_pose_up(q) for q in pts])
        e = {"classifier alone": np.asarray(err["agent"]), "do nothing": np.asarray(err["identity"]),
             "greedy oracle": np.asarray(err["oracle"]), "resting pose of the hull, alone": C.angle(rest, up),
             "ceiling: the answer or its antipode, whichever is right": np.minimum(e_modes[:, 0], 180 - e_modes[:, 0])}
        for k in args.k:
            e[f"ceiling: the best of the first {k} modes"] = e_modes[:, :k].min(1)
        agree = C.angle(ups, rest[:, None]) <= PRIOR_DEG
        for k in args.k:
            for lam in args.weights:
                score = np.log(peak[:, :k] + 1e-30) + lam * agree[:, :k]
                e[f"tie-break among {k} modes, λ = {lam:g}"] = e_modes[np.arange(len(pts)), score.argmax(1)]
        per_set[item] = {"n": len(pts), "errors": e}
        for name, v in e.items():
            pooled.setdefault(name, []).append(v)
        print(f"{item}: n = {len(pts)}, classifier {np.mean(e['classifier alone'] <= 15):.3f}", flush=True)
    pooled = {name: np.concatenate(v) for name, v in pooled.items()}
    took = time.time() - t0

    def acc(v):
        return {"acc15": float(np.mean(v <= 15)), "acc10": float(np.mean(v <= 10)), "acc5": float(np.mean(v <= 5))}

    cmd = C.command_line(__file__, argv)
    total = sum(s["n"] for s in per_set.values())
    from upright_jax.data.sources import mixture_entries

    trained = " + ".join(e["label"] for e in mixture_entries(config["data"]))
    md = [C.header(f"`{os.path.relpath(folder, C.REPO)}` ({config['name']}, trained on {trained} (train splits)); "
                   f"{args.rotations} rotations, TTA 1, evaluation seed {args.seed}; every row on the same samples; "
                   f"modes {args.separation:g}° apart; within 15° / 10° / 5°"), "",
          "| method | " + " | ".join(f"{item} (n = {s['n']})" for item, s in per_set.items()) + f" | pooled (n = {total}) |",
          "|---|" + "---|" * (len(per_set) + 1)]
    for name in pooled:
        cells = [C.fmt(acc(s["errors"][name])) for s in per_set.values()] + [C.fmt(acc(pooled[name]))]
        md.append(f"| {name} | " + " | ".join(cells) + " |")
    md += ["", f"`{cmd}` ({took:.0f} s)"]
    print("\n".join(md))

    plt = C.pyplot()
    fig, ax = plt.subplots(figsize=(8.4, 3.8))
    ax.axhline(acc(pooled["classifier alone"])["acc15"], color="k", lw=0.8, label="classifier alone")
    for i, k in enumerate(args.k):
        c = f"C{(0, 1, 2, 4, 5, 6)[i % 6]}"
        ax.plot(args.weights, [acc(pooled[f"tie-break among {k} modes, λ = {lam:g}"])["acc15"] for lam in args.weights],
                "o-", color=c, label=f"tie-break among {k} modes")
        ax.axhline(acc(pooled[f"ceiling: the best of the first {k} modes"])["acc15"], color=c, ls="--",
                   label=f"ceiling: best of {k} modes")
    ax.axhline(acc(pooled["ceiling: the answer or its antipode, whichever is right"])["acc15"], color="C3", ls="-.",
               label="ceiling: answer or antipode")
    ax.axhline(acc(pooled["resting pose of the hull, alone"])["acc15"], color="0.5", ls=":", label="resting pose alone")
    ax.set_xlabel("λ, the weight of the resting pose's vote")
    ax.set_ylabel(f"within 15°, pooled over {total} clouds")
    ax.set_title(f"{', '.join(args.on)}, {args.rotations} rotations ({C.machine()})", fontsize=8)
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    obj = {"checkpoint": os.path.relpath(folder, C.REPO), "rotations": args.rotations, "seed": args.seed,
           "separation_deg": args.separation, "prior_deg": PRIOR_DEG, "seconds": took,
           "sets": {item: {"n": s["n"], **{name: acc(v) for name, v in s["errors"].items()}} for item, s in per_set.items()},
           "pooled": {name: acc(v) for name, v in pooled.items()}}
    print("wrote " + ", ".join(C.write_outputs(args.results, args.stem, md, obj, fig, cmd)))
    return obj


if __name__ == "__main__":
    main()
