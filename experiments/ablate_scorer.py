"""Ablation of the value-greedy agent's critic (``model.kind = "scorer"``), on validation splits only.

For each run: its validation accuracy (Sweet Home 3D validation split, complete and partial,
sphere rotations) at the updates it logged, and two diagnostics of its critic ``V`` at a chosen
checkpoint, on the validation splits of the procedural library and of Sweet Home 3D:

* **rival ranking**: a near-upright view (tilt ≤ 20°) and its five rivals along the axes
  (``scorer.rival_views``: upside down, four sides); the share of shapes where ``V`` ranks the
  near-upright view first (chance: 1/6), and where it ranks it below the upside-down view;
* **the mean ``V`` per view type**, against the mean true tilt: a critic whose values are pulled
  to the median does not separate them.

    python experiments/ablate_scorer.py NAME=RUN_DIR [NAME=RUN_DIR ...] [--which latest|best]
           [--md results/ablation_scorer.md] [--json results/ablation_scorer.json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)


def rival_diagnostics(network, params, config, source: str, n: int = 128, seed: int = 0) -> dict:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from upright_jax import scorer as S
    from upright_jax.a2c import sample_batch
    from upright_jax.data.sources import get_dataset, named_source

    ds = get_dataset(named_source(config["data"], source), progress=False).select_split("val")
    npts = int(config["env"]["n_points"])
    pts, up = sample_batch(jax.random.PRNGKey(seed), jnp.asarray(ds.points), jnp.asarray(ds.up), n, npts)
    keys = jax.random.split(jax.random.PRNGKey(seed + 1), n)
    m, th = jax.vmap(S.rival_views, in_axes=(0, 0, None, None))(keys, up, 6, 20.0)
    obs = jnp.einsum("bni,bvji->bvnj", pts, m).reshape(-1, npts, 3)
    v = np.asarray(jax.jit(network.apply)(params, obs)).reshape(th.shape)
    return {"n": n, "near_first": float((np.argmin(v, 1) == 0).mean()),
            "near_below_upside_down": float((v[:, 0] < v[:, 1]).mean()),
            "mean_V": [round(float(x), 1) for x in v.mean(0)],
            "mean_tilt": [round(float(x), 1) for x in np.asarray(th).mean(0)]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", help="NAME=RUN_DIR")
    p.add_argument("--which", default="latest", choices=["latest", "best"])
    p.add_argument("--md", default=os.path.join(REPO, "results", "ablation_scorer.md"))
    p.add_argument("--json", default=os.path.join(REPO, "results", "ablation_scorer.json"))
    args = p.parse_args(argv)

    from upright_jax.config import save_json_atomic
    from upright_jax.eval import load_model

    t0 = time.time()
    out = {}
    for spec in args.runs:
        name, _, run = spec.partition("=")
        if not run or not os.path.isdir(run):
            print(f"error: {spec!r}: expected NAME=RUN_DIR with an existing folder", file=sys.stderr)
            return 2
        rows = [json.loads(x) for x in open(os.path.join(run, "metrics.jsonl"))]
        config, network, _, params, ck = load_model(run, args.which)
        val = [(r["update"], round(r["wall_s"]), r["val_acc15"], r["val_acc5"]) for r in rows if "val_acc15" in r]
        sc = config["scorer"]
        last = os.path.basename(ck.rstrip("/"))  # a save's folder is named by its step
        out[name] = {"run": run, "checkpoint": ck, "step": int(last) if last.isdigit() else None,
                     "recipe": {k: sc[k] for k in ("views", "rivals", "rank_coef", "rank_tau_deg", "regress_max_deg")}
                     | {"pool": config["model"].get("pool", "max"), "num_envs": config["train"]["num_envs"]},
                     "val": val,
                     "rivals": {s: rival_diagnostics(network, params, config, s) for s in ("procedural", "sh3d")}}
        print(name, json.dumps(out[name]["rivals"]), flush=True)
    lines = [f"{time.strftime('%Y-%m-%d')} {os.uname().machine} {os.cpu_count()} CPUs; `python experiments/ablate_scorer.py "
             + " ".join(args.runs) + f"` ({time.time() - t0:.0f} s)", "",
             "| run | recipe | validation ≤15 / ≤5 at (update, wall s) | V ranks the upright view first among it and its 5 rivals (procedural val / Sweet Home 3D val; chance 0.167) | upright below upside down | mean V: upright, upside down, sides (true tilt 10, 170, 90) |",
             "|---|---|---|---|---|---|"]
    for name, r in out.items():
        curve = ", ".join(f"{a:.3f} / {b:.3f} ({u}, {w})" for u, w, a, b in r["val"])
        rp, rs = r["rivals"]["procedural"], r["rivals"]["sh3d"]
        lines.append(f"| {name} | {json.dumps(r['recipe'])} | {curve} | {rp['near_first']:.3f} / {rs['near_first']:.3f} | "
                     f"{rp['near_below_upside_down']:.3f} / {rs['near_below_upside_down']:.3f} | {rs['mean_V'][0]}, {rs['mean_V'][1]}, "
                     f"{sum(rs['mean_V'][2:]) / 4:.1f} |")
    text = "\n".join(lines) + "\n"
    os.makedirs(os.path.dirname(args.md), exist_ok=True)
    tmp = args.md + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, args.md)
    save_json_atomic(out, args.json)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
