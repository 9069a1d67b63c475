"""Seconds per update of a config and its variants, on random clouds of the config's size (a
supervised update for a one-pass model such as the direction classifier, an A2C update for an agent).

    python experiments/bench_update.py --config configs/orient_local.py [--updates 10] \\
           [--variant "model.edge=[64]" ...] [--json OUT]

Each ``--variant`` is a ``;``-separated list of overrides; the config alone is always the first
row.  The update is jitted once and timed over ``--updates`` calls after a warm-up call.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time

sys.path[:0] = [os.path.dirname(os.path.dirname(os.path.abspath(__file__))), os.path.dirname(os.path.abspath(__file__))]

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402


def seconds_per_update(config: dict, updates: int) -> float:
    from upright_jax.a2c import make_trainer

    tr = make_trainer(config)
    ts = tr.init(jax.random.PRNGKey(0))
    b, n = config["train"]["num_envs"], config["env"]["n_points"]
    pts = jnp.asarray(np.random.default_rng(0).normal(size=(b, n, 3)), jnp.float32)
    up = jnp.tile(jnp.array([[0.0, 0.0, 1.0]]), (b, 1))
    f = jax.jit(tr.update)
    ts, m = f(ts, pts, up)
    jax.block_until_ready(m)
    t = time.perf_counter()
    for _ in range(updates):
        ts, m = f(ts, pts, up)
    jax.block_until_ready(m)
    return (time.perf_counter() - t) / updates


def main(argv=None):
    from upright_jax.config import load_config

    ap = argparse.ArgumentParser()
    import paper_common as C

    ap.add_argument("--config", default=None, help="required (--smoke: configs/tiny.py)")
    ap.add_argument("--variant", action="append", default=[], help="overrides, ';'-separated; repeatable")
    ap.add_argument("--updates", type=int, default=None, help="default 10 (--smoke: 1)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--smoke", action="store_true", help=C.SMOKE_HELP)
    args = ap.parse_args(argv)
    if args.config is None and not args.smoke:
        ap.error("the following arguments are required: --config")
    args.config = args.config or "tiny"
    args.updates = args.updates or (1 if args.smoke else 10)
    if args.smoke and not args.json:
        args.json = os.path.join(C.smoke_out("bench_update"), "bench_update.json")
    rows = []
    for v in [""] + args.variant:
        ov = [o for o in v.split(";") if o]
        c = load_config(args.config, ov)
        s = seconds_per_update(c, args.updates)
        rows.append({"overrides": ov, "seconds_per_update": s, "num_envs": c["train"]["num_envs"],
                     "n_points": c["env"]["n_points"]})
        print(f"{' '.join(ov) or '(the config)':<40} {s:.3f} s/update  ({c['train']['num_envs']} clouds of "
              f"{c['env']['n_points']} points)", flush=True)
    out = {"date": str(datetime.date.today()), "machine": f"{platform.machine()} {os.cpu_count()} CPUs",
           "config": args.config, "updates": args.updates, "rows": rows}
    if args.json:
        from upright_jax.config import save_json_atomic

        save_json_atomic(out, args.json)
    return out


if __name__ == "__main__":
    main()
