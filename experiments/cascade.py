"""The cascade: a full-sphere model's answer refined by a hemisphere model.

The first model (default: the shipped full-sphere ``assets/models/orient``) orients each cloud
from any pose; the cloud is then turned so that its answer is at +z, and the second model (default:
the shipped hemisphere ``assets/models/orient_tilted``) refines it from there, as it was trained to
(up within 90° of +z), and its answer is turned back (``eval.refine_from``).  Each row gives, on the
same rotated samples (``eval.make_cascade_eval``; rotations and points from ``fold_in(PRNGKey(seed),
i)``): the cascade, each model alone, doing nothing and the first model's greedy oracle.

    python experiments/cascade.py [--first DIR] [--second DIR] --on sh3d:val sh3d_partial:val ...
           [--rotations sphere hemisphere] [--tta 1 4] [--md results/cascade.md] [--json results/cascade.json]

``--tta K`` gives each model K copies (``--tta-second M``: M for the second; the orient tool refines
one copy, ``--tta 4 --tta-second 1``).  The second model alone starts from the input frame: under
sphere rotations it is out of its domain, and that row shows it.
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
    ap.add_argument("--first", default=os.path.join(REPO, "assets", "models", "orient"))
    ap.add_argument("--second", default=os.path.join(REPO, "assets", "models", "orient_tilted"))
    ap.add_argument("--on", nargs="+", default=["sh3d:val", "sh3d_partial:val", "flightgear:all"],
                    metavar="SOURCE:SPLIT")
    ap.add_argument("--rotations", nargs="+", default=["sphere"], choices=["hemisphere", "sphere"])
    ap.add_argument("--tta", nargs="+", type=int, default=[1])
    ap.add_argument("--tta-second", type=int, default=None,
                    help="copies for the second model (default: each --tta value; the orient tool uses 1)")
    ap.add_argument("--first-coarse", default=None, choices=["none", "axis_upper"],
                    help="the first model's first guess (default its config's eval.coarse); axis_upper keeps a "
                         "direction classifier's answer to the upper half (orient --roughly-upright)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--md", default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)

    from eval_suite import dataset_for
    from upright_jax.config import save_json_atomic
    from upright_jax.data.dataset import atomic_write_text
    from upright_jax.eval import check_refiner, evaluate_errors, load_model, make_cascade_eval, model_spec, summarize

    from upright_jax.checkpoint import CheckpointError

    t0 = time.time()
    try:
        c1, net1, env1, p1, d1 = load_model(args.first)
        c2, net2, env2, p2, d2 = load_model(args.second)
        check_refiner(c1, c2, d2)
        if args.first_coarse:
            c1["eval"]["coarse"] = args.first_coarse
    except CheckpointError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    def label(c, d):
        srcs = "+".join(e["source"] + (f"/{e.get('scan', 'complete')}" if e["source"] == "procedural" else "")
                        for e in c["data"]["mixture"]) or f"{c['data']['source']}/{c['data']['scan']}"
        return f"{os.path.relpath(d, REPO)} ({c['name']}, trained on {srcs}, {c['env']['rotations']})"

    head = (f"{datetime.date.today()} {platform.machine()} {os.cpu_count()} CPUs; first {label(c1, d1)}; "
            f"second {label(c2, d2)}; train splits only; within 15° / 10° / 5°")
    print(head)
    md = [head, "", "| tested on | rotations | TTA | n | cascade | first alone | second alone | do nothing | "
          "oracle (first's actions) | cascade mean / median error |", "|---|---|---|---|---|---|---|---|---|---|"]
    rows = []
    for item in args.on:
        ds, split = dataset_for(item, c1)
        for rot in (["none"] if ds.prerotated else args.rotations):
            for tta in args.tta:
                run = make_cascade_eval(model_spec(c1, net1, env1.replace(rotations=rot)), model_spec(c2, net2, env2),
                                        c1["env"]["n_points"], (tta, args.tta_second or tta),
                                        n_second=int(c2["env"]["n_points"]))
                err = evaluate_errors(run, (p1, p2), ds.points, ds.up, args.seed, 64)
                s = {k: summarize(v) for k, v in err.items()}
                rows.append({"on": item, "rotations": rot, "tta": tta, "tta_second": args.tta_second or tta,
                             "n": len(ds), **s})
                rl = "as scanned" if rot == "none" else rot
                tl = f"{tta}, {args.tta_second}" if args.tta_second else f"{tta}"
                line = (f"| {item} | {rl} | {tl} | {len(ds)} | **{fmt(s['agent'])}** | {fmt(s['first'])} | "
                        f"{fmt(s['second'])} | {fmt(s['identity'])} | {fmt(s['oracle'])} | "
                        f"{s['agent']['mean_err_deg']:.1f}° / {s['agent']['median_err_deg']:.1f}° |")
                print(line, flush=True)
                md.append(line)
    took = time.time() - t0
    md += ["", f"`python experiments/cascade.py {' '.join(sys.argv[1:] if argv is None else argv)}` ({took:.0f} s)"]
    if args.json:
        save_json_atomic({"date": str(datetime.date.today()), "machine": f"{platform.machine()} {os.cpu_count()} CPUs",
                          "first": os.path.relpath(d1, REPO), "second": os.path.relpath(d2, REPO),
                          "seconds": took, "results": rows}, args.json)
    if args.md:
        atomic_write_text(args.md, "\n".join(md) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
