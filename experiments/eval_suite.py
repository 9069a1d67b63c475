"""Evaluate one trained model on several datasets, each beside the do-nothing baseline and the
greedy-oracle ceiling on the same rotated samples.

    python experiments/eval_suite.py --checkpoint runs/quick \
        --on procedural:test sh3d:all flightgear:all [--tta 1] [--json results/x.json]

Each ``--on`` item is ``SOURCE:SPLIT``; SOURCE is ``procedural`` (the config's own library), a
dataset name (``data/NAME.npz``) or a path.  Rotations are the paper's hemisphere ones unless
``--rotations`` says otherwise (prerotated single scans are used as they are).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform


from upright_jax.config import save_json_atomic
from upright_jax.data.dataset import get_dataset
from upright_jax.eval import evaluate_errors, load_model, make_batch_eval, report


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--on", nargs="+", required=True, metavar="SOURCE:SPLIT")
    ap.add_argument("--rotations", default="hemisphere")
    ap.add_argument("--tta", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--per-category", action="store_true")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

    config, network, env_params, params, ckpt = load_model(args.checkpoint)
    print(f"{datetime.date.today()} {platform.machine()} {os.cpu_count()} CPUs; model {ckpt} "
          f"({config['name']}, trained on {config['data']['source']}/{config['data']['scan']}), tta={args.tta}")
    hdr = f"{'tested on':<30}{'n':>6}   {'agent 15/10/5':<20}{'do nothing 15/10/5':<22}{'oracle 15/10/5':<20}{'agent mean/median':<18}"
    print(hdr)
    print("-" * len(hdr))
    results = {}
    for item in args.on:
        source, split = item.rsplit(":", 1) if ":" in item else (item, "test")
        data_cfg = {**config["data"], "source": source}  # "procedural": the library at the config's size
        ds = get_dataset(data_cfg, progress=False).select_split(split)
        rot = "none" if ds.prerotated else args.rotations
        run = make_batch_eval(network, env_params.replace(rotations=rot), config["model"]["kind"],
                              config["env"]["n_points"], args.tta)
        errors = evaluate_errors(run, params, ds.points, ds.up, args.seed, 64, progress=False)
        rep = report(errors, ds.category, ds.category_names)
        rep.update(rotations=rot, split=split, data=ds.source)
        results[item] = rep
        f = lambda s: f"{s['acc15']:.3f}/{s['acc10']:.3f}/{s['acc5']:.3f}"
        b = rep["baselines"]
        label = item
        print(f"{label:<30}{rep['n']:>6}   {f(rep):<20}{f(b['identity']):<22}{f(b['oracle']):<20}"
              f"{rep['mean_err_deg']:.1f}/{rep['median_err_deg']:.1f}")
        if args.per_category:
            for cat, d in rep["per_category"].items():
                print(f"  {cat:<28}{d['agent']['n']:>6}   {f(d['agent']):<20}{f(d['identity']):<22}{f(d['oracle']):<20}")
    if args.json:
        save_json_atomic({"date": str(datetime.date.today()), "checkpoint": ckpt, "trained_on": config["data"],
                          "config": config["name"], "tta": args.tta, "results": results}, args.json)


if __name__ == "__main__":
    main()
