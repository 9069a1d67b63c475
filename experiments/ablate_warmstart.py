"""Ablation of the imitation warm start behind ``configs/quick.py``.

Every variant is ``quick`` cut to a warm start alone (1,500 imitation updates, cosine schedule to
zero, no rollout phase), trained from the same seed, then scored with greedy rollouts on the whole
procedural *training* split (3,213 clouds, one fixed hemisphere rotation each, seed 0).  The
training split is used because it is eight times larger than the validation split (standard error
about 0.006 instead of 0.017), and these short runs underfit: the full ``quick`` run scored 0.870
on it and 0.883 on validation.  The test split is never looked at here.

    python experiments/ablate_warmstart.py [--only A B ...] [--workdirs runs] [--json results/ablation_warmstart.json]

A variant whose workdir already holds a finished run with the same config is only re-scored.
Each variant changes one thing against the row it builds on (``base``).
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

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from upright_jax.config import load_config, save_json_atomic  # noqa: E402
from upright_jax.train import check_workdir  # noqa: E402

UPDATES = 1500
# the recipe before this ablation (the first committed quick), expressed as overrides of quick
OLD = ["oracle.pretrain_near_max=0.25", "train.aux_up_coef=1.0", "oracle.soft_tau_deg=0.0",
       "model.fc=[256,128]", "model.lstm=128"]
# name: (built on, what changes, overrides on top of that row)
VARIANTS = {
    "A": (None, "first committed quick recipe", []),
    "B": ("A", "near states along the whole path (near_max 0.25 → 1)",
          ["oracle.pretrain_near_max=1.0"]),
    "C": ("B", "auxiliary up-vector weight 1 → 3", ["train.aux_up_coef=3.0"]),
    "D": ("B", "learning rate 1e-3 → 2e-3", ["train.lr=2e-3"]),
    "E": ("B", "fraction of near states 0.5 → 0.3", ["oracle.pretrain_near_frac=0.3"]),
    "F": ("C", "FC 256→128 → 512→256, LSTM 128 → 256", ["model.fc=[512,256]", "model.lstm=256"]),
    "G": ("C", "soft imitation targets, tau = 1°", ["oracle.soft_tau_deg=1.0"]),
    "H": ("C", "auxiliary weight 3 → 6", ["train.aux_up_coef=6.0"]),
    "I": ("G", "FC 512→256, LSTM 256 (F + G)", ["model.fc=[512,256]", "model.lstm=256"]),
    "J": ("G", "FC 1024→512, LSTM 512 (the new quick's warm start)", ["model.fc=[1024,512]", "model.lstm=512"]),
}


def overrides(name: str) -> list[str]:
    parent, _, own = VARIANTS[name]
    mine = list(own)
    out = overrides(parent) if parent else list(OLD)
    keys = {o.split("=", 1)[0] for o in mine}
    return [o for o in out if o.split("=", 1)[0] not in keys] + mine


def common(updates: int = UPDATES) -> list[str]:
    return [f"train.num_updates={updates}", f"oracle.pretrain_updates={updates}", "train.time_limit_minutes=0",
            f"eval.every={min(500, updates)}"]


#: ``--smoke``: configs/tiny.py (its own model sizes: the variants' model.* overrides are dropped) for 2 updates
SMOKE_UPDATES = 2


def finished(workdir: str, config: dict, updates: int = UPDATES) -> bool:
    path = os.path.join(workdir, "config.json")
    if not os.path.exists(path):
        return False
    check_workdir(workdir, config, resume=True)  # RunError if it holds a different run
    rows = [json.loads(line) for line in open(os.path.join(workdir, "metrics.jsonl"))]
    return bool(rows) and rows[-1].get("update", 0) >= updates


def main(argv=None):
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import paper_common as C

    ap = argparse.ArgumentParser()
    ap.add_argument("--only", nargs="+", default=None, help="default: every variant (--smoke: A)")
    ap.add_argument("--workdirs", default=None, help="variant X trains in WORKDIRS/ab2_X (default runs; --smoke: "
                    "a temporary folder)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--smoke", action="store_true",
                    help=C.SMOKE_HELP + f"; configs/tiny.py for {SMOKE_UPDATES} updates, its own model sizes")
    args = ap.parse_args(argv)
    config_name, updates = ("tiny", SMOKE_UPDATES) if args.smoke else ("quick", UPDATES)
    args.only = args.only or (["A"] if args.smoke else list(VARIANTS))
    if args.smoke and not (args.workdirs and args.json):
        out = C.smoke_out("ablate_warmstart")
        args.workdirs = args.workdirs or os.path.join(out, "runs")
        args.json = args.json or os.path.join(out, "ablation_warmstart.json")
    args.workdirs = args.workdirs or "runs"

    from upright_jax.data.sources import get_dataset
    from upright_jax.eval import evaluate_errors, load_model, make_batch_eval, summarize
    from upright_jax.models import from_config

    rows = {}
    for name in args.only:
        ov = [o for o in overrides(name) if not (args.smoke and o.startswith("model."))] + common(updates)
        config = load_config(config_name, ov)
        wd = os.path.join(args.workdirs, f"ab2_{name}")
        if not finished(wd, config, updates):
            t0 = time.time()
            cmd = [sys.executable, "-m", "upright_jax.train", "--config", f"configs/{config_name}.py", "--workdir", wd,
                   "--no-progress"] + [a for o in ov for a in ("-o", o)]
            print("$", " ".join(cmd), flush=True)
            subprocess.run(cmd, cwd=REPO, check=True)
            print(f"{name}: trained in {time.time() - t0:.0f} s", flush=True)
        cfg, network, env_params, params, _ = load_model(wd, "latest")
        ds = get_dataset(cfg["data"], progress=False).select_split("train")
        run = make_batch_eval(from_config(cfg, network, env_params, "none"))
        err = evaluate_errors(run, params, ds.points, ds.up, seed=0)
        s = {k: summarize(err[k]) for k in ("agent", "identity", "oracle")}
        rows[name] = dict(base=VARIANTS[name][0], change=VARIANTS[name][1], overrides=overrides(name), **s)
        f = lambda d: f"{d['acc15']:.3f} / {d['acc10']:.3f} / {d['acc5']:.3f}"
        print(f"{name} (on {VARIANTS[name][0] or '-'}): {VARIANTS[name][1]}: agent {f(s['agent'])}, "
              f"do nothing {f(s['identity'])}, oracle {f(s['oracle'])}, n={s['agent']['n']}", flush=True)

    print(f"\n{datetime.date.today()} {platform.machine()} {os.cpu_count()} CPUs; warm start alone, {updates} "
          f"updates; scored on the procedural training split, hemisphere rotations, seed 0")
    print(f"{'':<3}{'on':<4}{'change':<62}{'agent 15 / 10 / 5':<24}{'do nothing 15':<15}{'oracle 15':<10}")
    for name, r in rows.items():
        a = r["agent"]
        print(f"{name:<3}{r['base'] or '-':<4}{r['change']:<62}{a['acc15']:.3f} / {a['acc10']:.3f} / {a['acc5']:.3f}"
              f"     {r['identity']['acc15']:.3f}          {r['oracle']['acc15']:.3f}")
    if args.json:
        save_json_atomic({"date": str(datetime.date.today()), "config": config_name, "updates": updates,
                          "variants": rows}, args.json)


if __name__ == "__main__":
    main()
