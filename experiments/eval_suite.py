"""Evaluate one trained model on several datasets, rotation samplers and TTA settings, each beside
the do-nothing baseline and the greedy-oracle ceiling on the same rotated samples.

    python experiments/eval_suite.py [--checkpoint assets/models/orient] \
        --on sh3d:test sh3d_partial:test flightgear:all procedural:test procedural_partial:test \
        [--rotations hemisphere sphere] [--tta 1 8] [--json results/x.json] [--md results/x.md]

Each ``--on`` item is ``SOURCE:SPLIT``.  SOURCE is ``procedural`` (the library at the model
config's size, complete clouds), ``procedural_partial`` / ``procedural_single`` (its partial or
single-scan clouds), a dataset name (``data/NAME.npz``) or a path.  Prerotated clouds (single
scans) are used in the pose they were scanned in, so their rows do not depend on ``--rotations``;
they are evaluated once, under the rotation label ``as scanned``.  Results are deterministic for a
seed: every sample's rotation and points come from ``fold_in(PRNGKey(seed), i)``.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time

sys.path[:0] = [os.path.dirname(os.path.dirname(os.path.abspath(__file__))), os.path.dirname(os.path.abspath(__file__))]
import paper_common as C  # noqa: E402
from upright_jax.config import save_json_atomic  # noqa: E402
from upright_jax.data.dataset import atomic_write_text
from upright_jax.data.sources import get_dataset, named_source
from upright_jax.eval import (PCA_BASELINES, evaluate_errors, load_model, make_batch_eval, report,  # noqa: E402
                              stable_pose_errors, summarize)
from upright_jax.models import COARSE_MODES, from_config  # noqa: E402


def dataset_for(item: str, config: dict):
    source, split = item.rsplit(":", 1) if ":" in item else (item, "test")
    return get_dataset(named_source(config["data"], source), progress=False).select_split(split), split


def fmt(s):
    return f"{s['acc15']:.3f} / {s['acc10']:.3f} / {s['acc5']:.3f}"


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=None, help="default: the shipped assets/models/orient")
    ap.add_argument("--on", nargs="+", default=None, metavar="SOURCE:SPLIT",
                    help="required (--smoke: the tiny procedural library, all of it)")
    ap.add_argument("--rotations", nargs="+", default=["hemisphere"], choices=["hemisphere", "sphere", "cube"])
    ap.add_argument("--tta", nargs="+", type=int, default=[1])
    ap.add_argument("--coarse", nargs="+", default=None, choices=list(COARSE_MODES),
                    help="start from the auxiliary head's one-shot guess (head), that guess snapped to a "
                         "principal axis (snap), or the axis head's choice (axis; axis_upper: among the axes "
                         "in the input's upper half, for inputs never upside down), then refine "
                         "(models.coarse_start); several run each; default: the model's eval.coarse")
    ap.add_argument("--baselines", action="store_true",
                    help="add the PCA-axis baseline (eval.pca_baselines) on the same samples")
    ap.add_argument("--pca-variant", default="pca_least_more", choices=list(PCA_BASELINES),
                    help="which PCA variant the table shows (all four go to the JSON)")
    ap.add_argument("--tta-resample", action="store_true",
                    help="TTA copies are other draws of the model's points from each stored cloud (as the orient tool "
                         "samples a mesh K times), not copies of the same points (eval.make_batch_eval(resample=))")
    ap.add_argument("--points", type=int, nargs="+", default=[0],
                    help="points per sample (and per TTA copy); several run each; default 0: what the model trained on")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--per-category", action="store_true")
    ap.add_argument("--json", default=None)
    ap.add_argument("--md", default=None, help="also write the table as Markdown")
    ap.add_argument("--smoke", action="store_true", help=C.SMOKE_HELP)
    args = ap.parse_args(argv)
    if args.on is None and not args.smoke:
        ap.error("the following arguments are required: --on")
    if any(n < 0 for n in args.points):
        ap.error(f"--points must be positive (0: the model's own), got {args.points}")
    if args.smoke:  # the shipped model on the tiny library; the tables to a temporary folder unless given
        args.on = args.on or [f"{C.smoke_data()}:all"]
        if not (args.json or args.md):
            out = C.smoke_out("eval_suite")
            args.json, args.md = os.path.join(out, "eval_suite.json"), os.path.join(out, "eval_suite.md")

    t0 = time.time()
    config, network, env_params, params, ckpt = load_model(args.checkpoint)
    args.coarse = args.coarse or [config["eval"].get("coarse", "none")]  # default: the model's own
    trained_on = ([e["source"] + ("" if e["source"] != "procedural" else f"/{e.get('scan', 'complete')}")
                   for e in config["data"]["mixture"]] or [f"{config['data']['source']}/{config['data']['scan']}"])
    head = (f"{datetime.date.today()} {platform.machine()} {os.cpu_count()} CPUs; model {os.path.relpath(ckpt)} "
            f"({config['name']}, trained on {' + '.join(trained_on)}; train splits only)")
    print(head)
    hdr = (f"{'tested on':<28}{'rotations':<18}{'tta':>4}{'n':>6}   {'agent 15/10/5':<24}{'do nothing 15/10/5':<24}"
           f"{'oracle 15/10/5':<24}{'agent mean/median':<18}")
    print(hdr)
    print("-" * len(hdr))
    pcol = f" PCA ({args.pca_variant[4:]}) | stable pose |" if args.baselines else ""
    md = [head, "", f"| tested on | rotations | TTA | n | agent ≤15 / ≤10 / ≤5 | do nothing | oracle |{pcol} "
          "agent mean / median error |", "|---|---|---|---|---|---|---|---|" + ("---|---|" if args.baselines else "")]
    results, runs, stable = [], {}, {}
    for item in args.on:
        ds, split = dataset_for(item, config)
        rots = ["as scanned"] if ds.prerotated else args.rotations
        for rot in rots:
            for tta, coarse, npts in [(t, c, n) for t in args.tta for c in args.coarse for n in args.points]:
                ck = ("none" if ds.prerotated else rot, tta, coarse, npts)
                if ck not in runs:  # one compiled function per setting (and per cloud size)
                    model = from_config(config, network, env_params, coarse or "none").replace(rotations=ck[0])
                    runs[ck] = make_batch_eval(model, n_points=npts or None, tta=tta, with_points=args.baselines,
                                               resample=args.tta_resample, paper_oracle=True)
                run = runs[ck]
                errors = evaluate_errors(run, params, ds.points, ds.up, args.seed, 64, progress=False)
                rep = report(errors, ds.category, ds.category_names)
                npts = npts or int(config["env"]["n_points"])
                rep.update(on=item, rotations=rot, split=split, data=ds.source, tta=tta, coarse=coarse, n_points=npts)
                if args.baselines:
                    rep["baselines"].update({k: summarize(errors[k]) for k in PCA_BASELINES})
                    if (item, rot, npts) not in stable:  # the same samples for every TTA setting
                        stable[(item, rot, npts)] = stable_pose_errors(errors["points"], errors["up_true"])
                    rep["baselines"]["stable_pose"] = summarize(stable[(item, rot, npts)])
                results.append(rep)
                b = rep["baselines"]
                rlabel = rot + ("" if coarse == "none" else f"+{coarse}") + ("" if args.points == [0] else f", {npts} points")
                print(f"{item:<28}{rlabel:<18}{tta:>4}{rep['n']:>6}   {fmt(rep):<24}{fmt(b['identity']):<24}"
                      f"{fmt(b['oracle']):<24}{rep['mean_err_deg']:.1f}/{rep['median_err_deg']:.1f}", flush=True)
                pca = f" {fmt(b[args.pca_variant])} | {fmt(b['stable_pose'])} |" if args.baselines else ""
                paper = f" (20 × 4°: {fmt(b['oracle_4deg'])})" if "oracle_4deg" in b else ""  # other moves than the paper's
                md.append(f"| {item} | {rlabel} | {tta} | {rep['n']} | **{fmt(rep)}** | {fmt(b['identity'])} | "
                          f"{fmt(b['oracle'])}{paper} |{pca} {rep['mean_err_deg']:.1f}° / {rep['median_err_deg']:.1f}° |")
                if args.baselines:
                    print(f"{'':<28}{'':<18}{'':>4}{'':>6}   PCA " + "  ".join(
                        f"{k[4:]} {fmt(b[k])}" for k in PCA_BASELINES) + f"  stable pose {fmt(b['stable_pose'])}")
                if args.per_category:
                    for cat, d in rep["per_category"].items():
                        print(f"  {cat:<26}{'':<18}{'':>4}{d['agent']['n']:>6}   {fmt(d['agent']):<24}"
                              f"{fmt(d['identity']):<24}{fmt(d['oracle']):<24}")
    took = time.time() - t0
    print(f"total {took:.0f} s")
    md.append("")
    md.append(f"`{C.command_line(__file__, argv)}` ({took:.0f} s)")
    if args.json:
        save_json_atomic({"date": str(datetime.date.today()), "machine": f"{platform.machine()} {os.cpu_count()} CPUs",
                          "checkpoint": os.path.relpath(ckpt), "trained_on": trained_on, "config": config["name"],
                          "seconds": took, "results": results}, args.json)
    if args.md:
        atomic_write_text(args.md, "\n".join(md) + "\n")


if __name__ == "__main__":
    main()
