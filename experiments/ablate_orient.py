"""What makes the full-sphere `orient` model generalize: short runs of `configs/orient.py` with one
change each, scored on the validation splits of the real collection it trains on (Sweet Home 3D,
complete and partial clouds, sphere rotations: `eval.val_sources`), never on a test split.

    python experiments/ablate_orient.py [--stop 1500] [--reference runs/orient] [--only NAME ...]
           [--config configs/orient.py] [--out ablation_orient]

Every variant trains the first ``--stop`` updates of the full schedule (``train.stop_at_update``;
the learning-rate schedule still spans the full run), with the same seed, so its validation curve
is comparable point by point with the reference run's, which is the full `orient` run itself (its
metrics.jsonl up to the same update).  Runs go to runs/ablate_orient/NAME and are reused when
complete.  Writes results/ablation_orient.{md,json} and assets/ablation_orient.png.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the package, without an install

VARIANTS = {
    # name: (overrides, what it tests)
    "axis_head": (["model.axis_head=True", "train.axis_coef=1.0", "eval.coarse=axis"],
                  "an axis head picks the first frame (`configs/orient_axis.py`, whose own schedule is shorter)"),
    "identity_start": (["env.start=identity"], "episodes start from the input frame, not the principal axes"),
    "no_augment": (["augment.noise_std=0.0", "augment.scale=0.0", "augment.density=0.0"],
                   "no jitter, scaling or uneven density"),
    "procedural_only": (["data.mixture=[{'source': 'procedural', 'scan': 'complete', 'weight': 1.0}, "
                         "{'source': 'procedural', 'scan': 'partial', 'weight': 1.0}, "
                         "{'source': 'sh3d', 'weight': 0.0}, {'source': 'sh3d_partial', 'weight': 0.0}]"],
                        "no real shapes in training (Sweet Home 3D at weight 0: validation only)"),
    "points_512": (["env.n_points=512"], "512 points per cloud instead of 256"),
    "local_shape": (["model.local_scales=[0.08]"],
                    "each point also sees the surface around it (networks.local_shape, a Gaussian window of 0.08)"),
    "local_two_scales": (["model.local_scales=[0.08, 0.2]"],
                         "local_shape at two scales: windows of 0.08 and 0.2"),
    "edge_conv": (["model.edge=[64]"],
                  "an edge convolution (DGCNN's EdgeConv, one layer of 64, on each point's 16 nearest) before the PointNet "
                  "(networks.EdgeConv); on configs/orient_local.py, beside its local features"),
    "weight_decay": (["train.weight_decay=0.05"], "decoupled weight decay of 0.05 (optax.adamw) instead of none"),
    "strong_augment": (["augment.noise_std=0.02", "augment.scale=0.3", "augment.density=3.0"],
                       "twice the jitter, scaling and uneven density (0.02, 0.3, 3.0 against 0.01, 0.15, 1.5)"),
    "dropout": (["model.dropout=0.3"], "dropout of 0.3 in the FC stack in training (model.dropout, as PointNet's classifier)"),
    "furniture_heavy": (["data.mixture=[{'source': 'procedural', 'scan': 'complete', 'weight': 1.0}, "
                         "{'source': 'procedural', 'scan': 'partial', 'weight': 1.0}, "
                         "{'source': 'sh3d', 'weight': 3.0}, {'source': 'sh3d_partial', 'weight': 3.0}]"],
                        "the mixture's weights: Sweet Home 3D (complete and partial) at 3 instead of 1.5 "
                        "(configs/orient_local.py's mixture otherwise)"),
    "furniture_half": (["data.mixture=[{'source': 'procedural', 'scan': 'complete', 'weight': 1.0}, "
                        "{'source': 'procedural', 'scan': 'partial', 'weight': 1.0}, "
                        "{'source': 'sh3d_half', 'label': 'sh3d', 'weight': 1.5}, "
                        "{'source': 'sh3d_partial_half', 'label': 'sh3d_partial', 'weight': 1.5}]"],
                       "half of Sweet Home 3D's training shapes (`python -m upright_jax.data subset --train-fraction 0.5`: "
                       "328 of 677, by name; the validation split unchanged), at the same weights: is furniture "
                       "validation limited by the number of training shapes?"),
    "cutout": (["augment.cutout=0.3"],
               "a missing part in each drawn cloud: no points within r ~ U[0, 0.3] of a random point (augment.cutout)"),
}


def read_rows(path):
    rows = []
    if os.path.exists(path):
        for line in open(path):
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                pass
    return [r for r in rows if "val_acc15" in r]


#: ``--smoke``: configs/tiny.py, one variant, 2 updates with a validation at each
SMOKE = {"config": "configs/tiny.py", "only": ["identity_start"], "stop": 2, "overrides": ["eval.every=1", "checkpoint.every=1"]}


def main(argv=None):
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import paper_common as C

    ap = argparse.ArgumentParser()
    ap.add_argument("--stop", type=int, default=None, help="updates per variant (default 1500)")
    ap.add_argument("--reference", default="runs/orient", help="the full orient run (same seed)")
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--start", type=int, default=0,
                    help="tabulate and average only the validations at this update and later (e.g. the last eight of a "
                         "full schedule: --stop 20000 --start 16500); the plot shows every one")
    ap.add_argument("--no-train", action="store_true", help="only tabulate the runs that exist")
    ap.add_argument("--workdir", default="runs/ablate_orient")
    ap.add_argument("--config", default="configs/orient.py",
                    help="the recipe the variants change (e.g. configs/orient_direction.py, with its run as --reference)")
    ap.add_argument("--out", default="ablation_orient", help="RESULTS/OUT.{md,json} and ASSETS/OUT.png")
    ap.add_argument("--results", default=None, help="default results (of the current folder; --smoke: a temporary one)")
    ap.add_argument("--assets", default=None, help="default assets (of the current folder; --smoke: a temporary one)")
    ap.add_argument("--smoke", action="store_true",
                    help=C.SMOKE_HELP + f"; {SMOKE['config']}, variant {' '.join(SMOKE['only'])}, {SMOKE['stop']} updates")
    ap.add_argument("--extra", nargs="*", default=[], metavar="NAME=DIR",
                    help="an existing workdir of a variant (e.g. identity_start=runs/orient_identity_start)")
    args = ap.parse_args(argv)
    smoke_over = []
    if args.smoke:
        if args.config == ap.get_default("config"):
            args.config = SMOKE["config"]
        args.only = args.only or SMOKE["only"]
        args.stop = args.stop or SMOKE["stop"]
        smoke_over = SMOKE["overrides"]
        if not (args.results and args.assets) or args.workdir == ap.get_default("workdir"):
            tmp = C.smoke_out("ablate_orient")
            args.results = args.results or os.path.join(tmp, "results")
            args.assets = args.assets or os.path.join(tmp, "assets")
            if args.workdir == ap.get_default("workdir"):
                args.workdir = os.path.join(tmp, "runs")
    args.stop = args.stop or 1500
    args.results, args.assets = args.results or "results", args.assets or "assets"
    extra = dict(x.split("=", 1) for x in args.extra)
    names = args.only or list(VARIANTS)
    t0 = time.time()
    curves = {"reference": [r for r in read_rows(os.path.join(args.reference, "metrics.jsonl")) if r["update"] <= args.stop]}
    for name in names:
        overrides, _ = VARIANTS[name]
        wd = extra.get(name, os.path.join(args.workdir, name))
        rows = read_rows(os.path.join(wd, "metrics.jsonl"))
        if not args.no_train and (not rows or rows[-1]["update"] < args.stop):
            cmd = [sys.executable, "-m", "upright_jax.train", "--config", args.config, "--workdir", wd,
                   "--no-progress", "-o", f"train.stop_at_update={args.stop}"]
            for o in overrides + smoke_over:
                cmd += ["-o", o]
            if os.path.exists(os.path.join(wd, "config.json")):
                cmd.append("--resume")
            print(" ".join(cmd), flush=True)
            subprocess.run(cmd, check=True)
            rows = read_rows(os.path.join(wd, "metrics.jsonl"))
        curves[name] = [r for r in rows if r["update"] <= args.stop]
    took = time.time() - t0

    marks = sorted({r["update"] for rows in curves.values() for r in rows})
    marks = [m for m in marks if m % 500 == 0 and m >= args.start]
    lines = [f"{datetime.date.today()} {platform.machine()} {os.cpu_count()} CPUs; validation accuracy within 15° "
             "(the model as validation runs it: an agent's greedy episode from its own first guess, a classifier's "
             "answer alone) on the Sweet Home 3D validation split, complete and "
             "partial clouds (315 clouds, sphere rotations; do nothing 0.019, greedy oracle 1.000), against "
             "updates of the same schedule and seed", "",
             f"| run | change against `{args.config}` | " + " | ".join(f"{m}" for m in marks)
             + " | mean | wall s to the last |",
             "|---|---|" + "---|" * (len(marks) + 2)]
    for name, rows in curves.items():
        what = "the reference" if name == "reference" else (VARIANTS[name][1] if name in VARIANTS else name)
        by = {r["update"]: r for r in rows}
        at = [by[m]["val_acc15"] for m in marks if m in by]
        lines.append(f"| {name} | {what} | " + " | ".join(
            f"{by[m]['val_acc15']:.3f}" if m in by else "" for m in marks)
            + f" | {sum(at) / max(1, len(at)):.3f} | {rows[-1].get('wall_s', 0.0) if rows else 0.0:.0f} |")
    lines += ["", "mean: over the validations shown; wall s: the run's own clock at its last validation here "
              "(training and validation; other jobs on the machine slow it)", "",
              f"`{C.command_line(__file__, argv)}` ({took:.0f} s)"]
    text = "\n".join(lines)
    print(text)
    os.makedirs(args.results, exist_ok=True)
    os.makedirs(args.assets, exist_ok=True)
    from upright_jax.config import save_json_atomic
    from upright_jax.data.dataset import atomic_write

    save_json_atomic({"date": str(datetime.date.today()), "stop": args.stop, "variants":
                      {k: {"change": VARIANTS[k][0] if k in VARIANTS else [], "val": v} for k, v in curves.items()}},
                     os.path.join(args.results, f"{args.out}.json"))

    def _w(tmp):
        with open(tmp, "w") as f:
            f.write(text + "\n")

    atomic_write(os.path.join(args.results, f"{args.out}.md"), _w)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, rows in curves.items():
        ax.plot([r["update"] for r in rows], [r["val_acc15"] for r in rows], "o-", ms=3, label=name)
    ax.set_xlabel("update")
    ax.set_ylabel("val ≤15° (Sweet Home 3D, sphere)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    atomic_write(os.path.join(args.assets, f"{args.out}.png"), lambda tmp: fig.savefig(tmp, dpi=110, format="png"), suffix=".png")


if __name__ == "__main__":
    main()
