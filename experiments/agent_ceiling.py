"""Where the direction agent loses its 5° points: its own classifier, or the walk of its moves.

The direction agent (``model.encoder_type = "direction"``, ``encode_once.DirectionActorCritic``)
encodes each cloud once as its classifier's distribution over up directions and then moves ±ω
about x or y, or stops (ω = 4°, the paper's; ``quick_direction_agent_fine`` moves ±8° or ±2°).  On
the same samples as ``python -m upright_jax.eval`` (``eval.draw_sample``, seed 0), this script puts
beside the agent:

* **its classifier alone**: the distribution's refined mode above the start's horizon (the
  ``upper mode`` its heads read), as an answer by itself, with no moves;
* **the walk toward that mode**: the greedy oracle of the agent's action set (20 steps), aimed at
  the classifier's mode instead of the true up; what a perfect policy on the agent's own encoding does;
* **the walk toward the true up**: the greedy oracle itself;
* do nothing;
* with ``--walks``, the same two walks in other action sets (``--walks 4,1 8,4,1``), to choose one
  on a validation split before training an agent on it.

So the gap between the agent and the walk toward its mode is the policy's; the gap between that
walk and the oracle is the classifier's, made larger by coarse moves: a walk of 4° moves ends
within about 3° of its target, so it ends within 5° of the truth only when the mode is within about
3°, and 20 of them do not reach a steeply tilted up.

    python experiments/agent_ceiling.py --checkpoint reference=runs/quick_direction_agent [label=run ...]
    python experiments/agent_ceiling.py --checkpoint fine=runs/quick_direction_agent_fine --split val --walks 4 4,1 8,2
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [REPO, os.path.dirname(os.path.abspath(__file__))]

THRESHOLDS = (15.0, 10.0, 5.0, 3.0)
COLUMNS = (("identity", "do nothing"), ("agent", "the agent"), ("mode", "its classifier alone (upper mode)"),
           ("walk_mode", "its moves' walk toward that mode"), ("oracle", "its moves' walk toward the true up"))


def walk_key(steps) -> str:
    return "+".join(f"{w:g}" for w in steps)


def make_run(config: dict, network, env_params, n_points: int = 0, walks=()):
    """A jitted ``(params, points, up, keys) -> errors`` of the columns, for ``eval.evaluate_errors``;
    ``walks``: other action sets (each a list of ω in degrees) whose greedy walks toward the mode and
    toward the true up are added as ``walk_mode@4+1`` and ``oracle@4+1``."""
    import jax
    import jax.numpy as jnp

    from upright_jax import env as E
    from upright_jax.eval import draw_sample
    from upright_jax.models import free_answers, from_config
    from upright_jax.networks import direction_grid

    agent = from_config(config, network, env_params).replace(rotations=config["env"]["rotations"])
    env_params = agent.env_params
    grid = jnp.asarray(direction_grid(int(config["model"]["directions"])))
    draw = functools.partial(draw_sample, env_params=env_params, n_points=int(n_points or config["env"]["n_points"]))
    walk_params = env_params.replace(start="identity")
    other = {walk_key(w): E.with_moves(walk_params, w) for w in walks}

    def walk(points, target, params=walk_params):
        return E.rollout_oracle(E.init_state(points, target), params).up_pred

    @jax.jit
    def run(params, pts, up, keys):
        _, st = jax.vmap(draw)(keys, pts, up)
        frame, logp = network.apply(params, st.points, method="encode")  # the 8-flip average
        mode, _ = free_answers(frame, logp, grid, upper=True)  # the refined mode above the start's horizon
        got = agent.orient(params, st.points[:, None])["up"]
        return {"identity": E.angle_deg(jnp.broadcast_to(E.Z, st.up_true.shape), st.up_true),
                "agent": E.angle_deg(got, st.up_true), "mode": E.angle_deg(mode, st.up_true),
                "walk_mode": E.angle_deg(jax.vmap(walk)(st.points, mode), st.up_true),
                "oracle": E.angle_deg(jax.vmap(walk)(st.points, st.up_true), st.up_true),
                **{f"{col}@{k}": E.angle_deg(jax.vmap(functools.partial(walk, params=wp))(st.points, target),
                                             st.up_true)
                   for k, wp in other.items() for col, target in (("walk_mode", mode), ("oracle", st.up_true))}}

    return run


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", nargs="+", default=None,
                   help="LABEL=RUN of direction agents (default reference=runs/quick_direction_agent)")
    p.add_argument("--which", default="best", choices=["best", "latest"])
    p.add_argument("--split", default="test")
    p.add_argument("--points", type=int, default=0,
                   help="points per evaluation sample (default: what each run trained on)")
    p.add_argument("--walks", nargs="*", default=[], metavar="W[,W...]",
                   help="other action sets, each a comma-separated list of ω in degrees (e.g. 4,1 8,4,1): their greedy "
                        "walks toward the mode and toward the true up are added as columns")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--out", default=None, help="results prefix (default results/agent_ceiling; --smoke: a temporary folder)")
    import paper_common as C

    p.add_argument("--smoke", action="store_true", help=C.SMOKE_HELP)
    args = p.parse_args(argv)
    out = args.out or os.path.join(C.smoke_out("agent_ceiling") if args.smoke else os.path.join(REPO, "results"),
                                   "agent_ceiling")
    if args.smoke and not args.checkpoint:  # a tiny direction agent, a few updates on the tiny library
        run = C.run_training("tiny", ["model.encoder_type=direction", "model.encoder=[8, 16]", "model.fc=[16]",
                                      "model.head_fc=[8]", "model.directions=2", "model.local_scales=[0.3]",
                                      "oracle.pretrain_updates=2", "oracle.pretrain_batch=8",
                                      "oracle.pretrain_views=4", "train.num_updates=4",
                                      f"data.source={C.smoke_data()}"],
                             os.path.join(os.path.dirname(out), "runs", "tiny_direction_agent"), progress=False)
        args.checkpoint = [f"tiny={run['workdir']}"]
    args.checkpoint = args.checkpoint or [f"reference={os.path.join(REPO, 'runs', 'quick_direction_agent')}"]

    import numpy as np

    from upright_jax.checkpoint import CheckpointError
    from upright_jax.data.sources import load_mixture, make_pool
    from upright_jax.eval import evaluate_errors, load_model

    try:
        walks = [[float(w) for w in item.split(",")] for item in args.walks]
    except ValueError:
        print(f"error: --walks {' '.join(args.walks)}: each must be a comma-separated list of degrees", file=sys.stderr)
        return 2
    if any(not w or min(w) <= 0 for w in walks):
        print("error: --walks: every ω must be positive", file=sys.stderr)
        return 2
    columns = list(COLUMNS) + [(f"{col}@{walk_key(w)}", f"{name} ({walk_key(w).replace('+', '°, ')}°)")
                               for w in walks for col, name in (("walk_mode", "the walk toward that mode"),
                                                                ("oracle", "the walk toward the true up"))]
    t0 = time.time()
    rows = []
    for item in args.checkpoint:
        label, _, path = item.rpartition("=")
        label = label or os.path.basename(path.rstrip("/"))
        try:
            config, network, env_params, params, ck = load_model(path, args.which)
        except CheckpointError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        if config["model"].get("encoder_type") != "direction":
            print(f"error: {path}: not a direction agent (model.encoder_type = "
                  f"{config['model'].get('encoder_type')!r}; expected 'direction')", file=sys.stderr)
            return 2
        ds = make_pool(*load_mixture(config["data"]), args.split).dataset
        run = make_run(config, network, env_params, args.points, walks)
        err = evaluate_errors(run, params, ds.points, ds.up, args.seed, min(args.batch, len(ds)))
        n = len(ds)
        res = {}
        for key, _ in columns:
            acc = {f"acc{int(t)}": float((err[key] <= t).mean()) for t in THRESHOLDS}
            res[key] = {**acc, "median_deg": float(np.median(err[key])),
                        "ci95_acc15": list(C.wilson(acc["acc15"], n)), "ci95_acc5": list(C.wilson(acc["acc5"], n))}
        rows.append({"label": label, "checkpoint": ck, "config": config["name"], "n": n, "data": ds.source,
                     "points": int(args.points or config["env"]["n_points"]),
                     "split": args.split, "rotations": config["env"]["rotations"], "results": res})
        print(label, n, " ".join(f"{k} {res[k]['acc15']:.3f}/{res[k]['acc5']:.3f}" for k, _ in columns), flush=True)

    lines = [C.header(f"the direction agent beside its own classifier and the greedy walks; split {args.split}, "
                      f"seed {args.seed}; within 15° / 10° / 5° / 3°, 95 % Wilson intervals of 15° and 5°"), ""]
    lines += ["| run | tested on | n | " + " | ".join(name for _, name in columns) + " |",
              "|---|---|---|" + "---|" * len(columns)]
    for r in rows:
        cells = []
        for key, _ in columns:
            s = r["results"][key]
            lo15, hi15 = s["ci95_acc15"]
            lo5, hi5 = s["ci95_acc5"]
            cells.append(f"{s['acc15']:.3f} [{lo15:.2f}, {hi15:.2f}] / {s['acc10']:.3f} / {s['acc5']:.3f} "
                         f"[{lo5:.2f}, {hi5:.2f}] / {s['acc3']:.3f}")
        lines.append(f"| {r['label']} (`{r['config']}`, {r['points']} points) | {r['data']} [{r['split']}], "
                     f"{r['rotations']} | {r['n']} | "
                     + " | ".join(cells) + " |")
    cmd = C.command_line(__file__, argv)
    lines += ["", f"`{cmd}` ({time.time() - t0:.0f} s)"]
    C.write_outputs(os.path.dirname(out), os.path.basename(out), lines, {"rows": rows}, command=cmd)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
