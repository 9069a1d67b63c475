"""Where a full-sphere agent loses its points: the first guess or the refinement.

On each test set, every sample's rotation and points are drawn as in evaluation (``eval.draw_sample``,
seed 0), and the agent's greedy episode is started from three frames instead of its own:

* **the true up** (the frame that shows the true up as +z): what the refinement alone keeps;
* **the best signed principal axis** (of the six, the one nearest the true up): the ceiling of a
  perfect axis classifier followed by this agent;
* its **own first guess** (the model's ``eval.coarse``, TTA 1), for reference.

Beside them: how often that best principal axis itself lies within 15° / 5° of up (with no agent),
and do nothing.

    python experiments/refine_ceiling.py [--checkpoint assets/models/orient] [--on sh3d:val ...]
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [REPO, os.path.dirname(os.path.abspath(__file__))]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", default=os.path.join(REPO, "assets", "models", "orient_agent"),
                   help="a full-sphere agent (default: assets/models/orient_agent, the agent that was the shipped "
                        "first stage before the direction classifier)")
    p.add_argument("--on", nargs="+", default=None,
                   help="default sh3d:val sh3d_partial:val procedural:val flightgear:all (--smoke: the tiny library)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--md", default=None, help="default results/refine_ceiling.md (--smoke: a temporary folder)")
    p.add_argument("--json", default=None, help="default results/refine_ceiling.json (--smoke: a temporary folder)")
    import paper_common as C

    p.add_argument("--smoke", action="store_true", help=C.SMOKE_HELP)
    args = p.parse_args(argv)
    out = C.smoke_out("refine_ceiling") if args.smoke and not (args.md and args.json) else os.path.join(REPO, "results")
    args.md = args.md or os.path.join(out, "refine_ceiling.md")
    args.json = args.json or os.path.join(out, "refine_ceiling.json")
    args.on = args.on or ([f"{C.smoke_data()}:all"] if args.smoke else
                          ["sh3d:val", "sh3d_partial:val", "procedural:val", "flightgear:all"])

    import jax
    import jax.numpy as jnp
    import numpy as np

    from upright_jax import env as E
    from upright_jax.a2c import partial_turn
    from upright_jax.config import save_json_atomic
    from upright_jax.data.dataset import atomic_write
    from upright_jax.data.sources import get_dataset, named_source
    from upright_jax.eval import draw_sample, evaluate_errors, load_model
    from upright_jax.models import Agent, from_config, greedy_rollout

    config, network, env_params, params, ck = load_model(args.checkpoint)
    model = from_config(config, network, env_params).replace(rotations="sphere")
    if not isinstance(model, Agent):
        print("error: refine_ceiling needs a turning agent (model.kind = actor_critic)", file=sys.stderr)
        return 2
    env_params = model.env_params
    npts = int(config["env"]["n_points"])
    draw = functools.partial(draw_sample, env_params=env_params, n_points=npts)

    @jax.jit
    def run(params, pts, up, keys):
        _, st = jax.vmap(draw)(keys, pts, up)
        up_obs = st.up_true  # the episodes below start from the input frame of the drawn sample
        axes = jax.vmap(E.pca_frame)(st.points)  # (B, 3, 3) principal axes as columns
        cand = jnp.concatenate([jnp.swapaxes(axes, 1, 2), -jnp.swapaxes(axes, 1, 2)], 1)  # (B, 6, 3)
        best_axis = jnp.take_along_axis(cand, jnp.argmax(jnp.einsum("bki,bi->bk", cand, up_obs), 1)[:, None, None],
                                        1)[:, 0]
        out = {"identity": E.angle_deg(jnp.broadcast_to(E.Z, up_obs.shape), up_obs),
               "best_axis_alone": E.angle_deg(best_axis, up_obs)}
        for name, d in (("from_true_up", up_obs), ("from_best_axis", best_axis)):
            rot0 = jax.vmap(partial_turn)(d, jnp.ones(d.shape[0]))  # the frame that shows d as +z
            u, _, _ = greedy_rollout(network, params, env_params, st.points, rot0)
            out[name] = E.angle_deg(u, up_obs)
        own = model.orient(params, st.points[:, None])
        out["own_first_guess"] = E.angle_deg(own["up"], up_obs)
        return out

    t0 = time.time()
    cols = ["identity", "best_axis_alone", "own_first_guess", "from_best_axis", "from_true_up"]
    results = {}
    for item in args.on:
        source, split = item.rsplit(":", 1)
        ds = get_dataset(named_source(config["data"], source), progress=False).select_split(split)
        err = evaluate_errors(run, params, ds.points, ds.up, args.seed, min(args.batch, len(ds)))
        results[item] = {k: {"acc15": float((err[k] <= 15).mean()), "acc5": float((err[k] <= 5).mean()),
                             "median_deg": float(np.median(err[k]))} for k in cols}
        results[item]["n"] = len(ds)
        r = results[item]
        print(item, len(ds), " ".join(f"{k} {r[k]['acc15']:.3f}" for k in cols), flush=True)
    head = ("| tested on | n | do nothing | best principal axis, alone | the agent from its own first guess "
            f"(`{model.coarse}`) | the agent from the best principal axis | the agent from the true up |")
    lines = [f"{time.strftime('%Y-%m-%d')} {os.uname().machine} {os.cpu_count()} CPUs; model {ck} "
             f"({config['name']}); sphere rotations, seed {args.seed}, TTA 1; within 15° / within 5°", "", head,
             "|---|---|---|---|---|---|---|"]
    for item, r in results.items():
        lines.append(f"| {item} | {r['n']} | " + " | ".join(f"{r[k]['acc15']:.3f} / {r[k]['acc5']:.3f}" for k in cols)
                     + " |")
    lines += ["", f"`python experiments/refine_ceiling.py --on {' '.join(args.on)}` ({time.time() - t0:.0f} s)"]
    os.makedirs(os.path.dirname(os.path.abspath(args.md)), exist_ok=True)
    def write(tmp):
        with open(tmp, "w") as f:
            f.write("\n".join(lines) + "\n")

    atomic_write(args.md, write)
    save_json_atomic({"checkpoint": ck, "results": results}, args.json)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
