"""The README's main job, timed: train the main config for its fixed number of updates, then
evaluate it on the procedural test split, exactly as the README's two commands do, and write
``results/main_job.json`` (accuracy with do nothing and the oracle, train and total time, machine).

    python experiments/main_job.py                 # fresh library cache, so the time includes its build
    python experiments/main_job.py --smoke --out /tmp/mj   # seconds: the tiny config, a few updates

The accuracy is the same on every machine (a fixed update count, seeded); the times are this
machine's, and say whether anything else ran beside them (the load average before and after).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MAIN_CONFIG = "configs/quick_direction_agent_fine.py"


def machine() -> str:
    return f"{platform.machine()}, {os.cpu_count()} CPU cores"


def run(cmd: list[str], env: dict) -> float:
    t = time.time()
    print("+ " + " ".join(cmd), flush=True)
    subprocess.run(cmd, cwd=REPO, env=env, check=True)
    return time.time() - t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default=MAIN_CONFIG)
    ap.add_argument("--workdir", default="runs/main_job")
    ap.add_argument("--json", default="results/main_job.json")
    ap.add_argument("--keep-cache", action="store_true", help="reuse the library cache (the time then excludes its build)")
    ap.add_argument("--smoke", action="store_true", help="the tiny config for a few updates, into --out")
    ap.add_argument("--out", default=None, help="with --smoke: the folder for its run and JSON")
    args = ap.parse_args(argv)
    overrides: list[str] = []
    env = dict(os.environ, JAX_PLATFORMS=os.environ.get("JAX_PLATFORMS", "cpu"))
    cache = None
    if args.smoke:
        out = args.out or tempfile.mkdtemp(prefix="main_job_smoke_")
        args.config, args.workdir, args.json = "configs/tiny.py", os.path.join(out, "run"), os.path.join(out, "main_job.json")
        overrides = ["-o", "train.num_updates=4", "-o", "eval.every=4", "-o", "eval.n_val=8"]
    elif not args.keep_cache:
        cache = tempfile.mkdtemp(prefix="upright_cache_")
        env["UPRIGHT_JAX_CACHE"] = cache
    if os.path.exists(args.workdir):
        shutil.rmtree(args.workdir)
    load0 = os.getloadavg()
    t0 = time.time()
    try:
        train_s = run([sys.executable, "-m", "upright_jax.train", "--config", args.config, "--workdir", args.workdir,
                       "--no-progress", *overrides], env)
        test_json = os.path.join(args.workdir, "test.json")
        eval_s = run([sys.executable, "-m", "upright_jax.eval", "--checkpoint", args.workdir, "--split", "test",
                      "--json", test_json], env)
    finally:
        if cache:
            shutil.rmtree(cache, ignore_errors=True)
    total = time.time() - t0
    with open(os.path.join(args.workdir, "config.json")) as f:
        cfg = json.load(f)
    with open(os.path.join(args.workdir, "metrics.jsonl")) as f:
        rows = [json.loads(line) for line in f if line.strip()]
    with open(test_json) as f:
        test = json.load(f)
    load1 = os.getloadavg()
    doc = {
        "command": "python experiments/main_job.py" + (" --smoke" if args.smoke else ""),
        "readme_commands": [f"python -m upright_jax.train --config {args.config} --workdir {args.workdir}",
                            f"python -m upright_jax.eval --checkpoint {args.workdir} --split test"],
        "date": datetime.date.today().isoformat(), "machine": machine(),
        "config": cfg["name"], "kind": cfg["model"]["kind"], "step_degrees": cfg["env"]["step_degrees"],
        "updates": rows[-1]["update"], "num_updates": cfg["train"]["num_updates"],
        "trained_on": f"the procedural library's train split ({cfg['data']['scan']} clouds)",
        "tested_on": "its test split", "rotations": cfg["env"]["rotations"],
        "train_seconds": round(rows[-1]["wall_s"], 1), "train_command_seconds": round(train_s, 1),
        "eval_seconds": round(eval_s, 1), "total_seconds": round(total, 1),
        "library_build_included": cache is not None,
        "load_average": {"before": [round(x, 2) for x in load0], "after": [round(x, 2) for x in load1]},
        "timing_note": (("library build included" if cache else "library cache reused")
                        + f", load average {load0[0]:.1f} before and {load1[0]:.1f} after"),
        "test": test,
    }
    os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
    tmp = args.json + ".tmp"
    with open(tmp, "w") as f:
        json.dump(doc, f, indent=1)
    os.replace(tmp, args.json)
    print(f"{cfg['name']}: {doc['updates']} updates, within 15/10/5: {test['acc15']:.3f} / {test['acc10']:.3f} / "
          f"{test['acc5']:.3f} (do nothing {test['baselines']['identity']['acc15']:.3f}, oracle "
          f"{test['baselines']['oracle']['acc15']:.3f}); {total / 60:.1f} min in all -> {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
