"""Direction classifiers alone and averaged (``networks.DirectionEnsemble``), on the same rotated
samples.

Every sample draws as many points as the largest member sees; a member that sees fewer takes the
first of them (a random subset).  Rows: each member alone, then the ensemble of all of them
(``eval.make_batch_eval``), doing nothing and the oracle beside it.  Meant for the validation
splits: the choice of what ships is made there.  (Until 2026-12-20 each row was also refined by the
hemisphere agent, the retired cascade: docs/history.md.)

    python experiments/ensemble_direction.py --members runs/orient_local/best runs/orient_0ad_ft/best \\
           --on sh3d:val sh3d_partial:val [--rotations sphere] [--md results/ensemble_direction_val.md]

A member may be one classifier of a shipped ensemble (``assets/models/orient#1``); ``--ensembles 0,1 0,2``
scores those sets of members instead of all of them together.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [REPO, os.path.dirname(os.path.abspath(__file__))]


def fmt(s):
    return f"{s['acc15']:.3f} / {s['acc10']:.3f} / {s['acc5']:.3f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    import paper_common as C

    ap.add_argument("--members", nargs="+", default=None,
                    help="direction classifiers (model.kind=direction); required (--smoke: the shipped one, twice)")
    ap.add_argument("--on", nargs="+", default=None, metavar="SOURCE:SPLIT",
                    help="default sh3d:val sh3d_partial:val (--smoke: the tiny procedural library)")
    ap.add_argument("--rotations", nargs="+", default=["sphere"], choices=["hemisphere", "sphere"])
    ap.add_argument("--ensembles", nargs="+", default=None, metavar="I,J",
                    help="which ensembles to score, as member indices (default: all members together)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--md", default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--smoke", action="store_true", help=C.SMOKE_HELP)
    args = ap.parse_args(argv)
    if args.members is None and not args.smoke:
        ap.error("the following arguments are required: --members")
    if args.smoke:
        args.members = args.members or [C.shipped("orient")] * 2
        if not (args.md or args.json):
            out = C.smoke_out("ensemble_direction")
            args.md, args.json = os.path.join(out, "ensemble.md"), os.path.join(out, "ensemble.json")
    args.on = args.on or ([f"{C.smoke_data()}:all"] if args.smoke else ["sh3d:val", "sh3d_partial:val"])

    from eval_suite import dataset_for
    from upright_jax.checkpoint import CheckpointError, same_prediction_settings
    from upright_jax.config import save_json_atomic
    from upright_jax.data.dataset import atomic_write_text
    from upright_jax.eval import evaluate_errors, load_model, make_batch_eval, summarize
    from upright_jax.models import DirectionClassifier
    from upright_jax.networks import DirectionEnsemble, ensemble_params

    t0 = time.time()
    try:
        members = [load_model(m) for m in args.members]
        for c, _, _, _, d in members:
            if c["model"]["kind"] != "direction":
                raise CheckpointError(f"{d}: not a direction classifier (model.kind={c['model']['kind']!r})")
            if not same_prediction_settings(c, members[0][0]):
                raise CheckpointError(f"{d}: its grid, symmetrisation or environment differ from {members[0][4]}'s")
    except CheckpointError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    ns = [int(c["env"]["n_points"]) for c, *_ in members]
    n = max(ns)
    big = max(range(len(ns)), key=ns.__getitem__)
    c1, env1 = members[big][0], members[big][2]
    settings = DirectionClassifier.settings_of(c1)
    names = [f"{os.path.relpath(d, REPO)} ({c['name']}, {c['env']['n_points']} points)" for c, _, _, _, d in members]
    variants = [(names[k], (k,)) for k in range(len(members))]
    if args.ensembles:
        for e in args.ensembles:
            idx = tuple(int(i) for i in e.split(","))
            if not idx or min(idx) < 0 or max(idx) >= len(members):
                ap.error(f"--ensembles {e}: indices run from 0 to {len(members) - 1}")
            variants.append(("ensemble of " + " + ".join(f"member {i}" for i in idx), idx))
    else:
        variants.append(("ensemble of all" if len(members) > 1 else "the member", tuple(range(len(members)))))

    head = (f"{datetime.date.today()} {platform.machine()} {os.cpu_count()} CPUs; direction classifiers and their "
            f"ensemble; {n} points per sample (a member with fewer takes the first of them); TTA 1; "
            f"within 15° / 10° / 5°")
    print(head)
    md = [head, "", "| model | tested on | rotations | n | model [95 % CI of ≤15°] | do nothing | oracle |",
          "|---|---|---|---|---|---|---|"]
    rows = []
    for label, idx in variants:
        net = DirectionEnsemble(members=tuple(members[k][1] for k in idx), n_points=tuple(ns[k] for k in idx))
        params = ensemble_params([members[k][3] for k in idx])
        for item in args.on:
            ds, split = dataset_for(item, c1)
            for rot in (["none"] if ds.prerotated else args.rotations):
                model = DirectionClassifier(net, env1.replace(rotations=rot), settings, "none", n)
                err = evaluate_errors(make_batch_eval(model), params, ds.points, ds.up, args.seed, 64)
                s = {k: summarize(v) for k, v in err.items()}
                rows.append({"first": label, "members": [args.members[k] for k in idx], "on": item,
                             "rotations": rot, "n": len(ds), **s})
                lo, hi = C.wilson(s["agent"]["acc15"], len(ds))
                line = (f"| {label} | {item} | {rot} | {len(ds)} | **{fmt(s['agent'])}** [{lo:.3f}, {hi:.3f}] | "
                        f"{fmt(s['identity'])} | {fmt(s['oracle'])} |")
                print(line, flush=True)
                md.append(line)
    took = time.time() - t0
    cmd = f"python experiments/ensemble_direction.py {' '.join(sys.argv[1:] if argv is None else argv)}"
    md += ["", f"`{cmd}` ({took:.0f} s)"]
    if args.json:
        save_json_atomic({"date": str(datetime.date.today()), "machine": f"{platform.machine()} {os.cpu_count()} CPUs",
                          "members": args.members, "seconds": took, "command": cmd, "seed": args.seed,
                          "results": rows}, args.json)
    if args.md:
        atomic_write_text(args.md, "\n".join(md) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
