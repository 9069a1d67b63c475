"""Where an agent fails: its misses (> 15°) by initial tilt, by final error and by steps used.

    python experiments/failure_modes.py --checkpoint runs/quick [runs/other ...] [--split val] [--which best]

Greedy rollouts on one fixed hemisphere rotation per cloud (seed 0, the same samples as
``upright_jax.eval``).  Also prints the accuracy of the auxiliary head's up estimate at the first
step (before any turn, so in the input frame).  The first committed ``quick`` recipe, for
comparison, is ``quick`` with the overrides that ``experiments/ablate_warmstart.py`` lists as OLD
plus ``-o oracle.pretrain_updates=4000 -o train.num_updates=5400``.
"""

from __future__ import annotations

import argparse
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from upright_jax import env as E  # noqa: E402
from upright_jax.a2c import rollout  # noqa: E402
from upright_jax.data.sources import get_dataset  # noqa: E402
from upright_jax.eval import draw_sample, evaluate_errors, load_model  # noqa: E402


def analyse(checkpoint: str, split: str, which: str, seed: int = 0) -> None:
    config, network, env_params, params, ckpt = load_model(checkpoint, which)
    ds = get_dataset(config["data"], progress=False).select_split(split)
    n_points = config["env"]["n_points"]

    @jax.jit
    def run(params, pts, up, keys):
        obs, st = jax.vmap(lambda k, p, u: draw_sample(k, p, u, env_params, n_points))(keys, pts, up)
        final, traj, _ = rollout(network, params, env_params, jax.random.PRNGKey(0), obs, st, greedy=True)
        aux_first = traj.up[0] / jnp.linalg.norm(traj.up[0], axis=-1, keepdims=True)  # rot = I at t = 0
        return dict(err=E.angle_deg(final.up_pred, st.up_true),
                    init=E.angle_deg(jnp.broadcast_to(E.Z, st.up_true.shape), st.up_true),
                    aux_first=E.angle_deg(aux_first, st.up_true),
                    steps=traj.valid.sum(0))

    r = evaluate_errors(run, params, ds.points, ds.up, seed)
    miss = r["err"] > 15.0
    print(f"{ckpt} ({config['name']}) on {ds.source}:{split}, n={len(ds)}, greedy, seed {seed}")
    print(f"  agent ≤15°: {1 - miss.mean():.3f}; the auxiliary head's up estimate at the first step alone "
          f"(a BaseNet-like one-shot guess) ≤15°: {np.mean(r['aux_first'] <= 15):.3f}")
    edges = [0, 15, 30, 45, 60, 75, 90]
    h_all = np.histogram(r["init"], edges)[0]
    h_miss = np.histogram(r["init"][miss], edges)[0]
    print(f"  misses: {miss.sum()} of {len(ds)}")
    print("  initial tilt      " + "".join(f"{f'{a}-{b}°':>9}" for a, b in zip(edges[:-1], edges[1:])))
    print("  clouds            " + "".join(f"{v:>9d}" for v in h_all))
    print("  misses            " + "".join(f"{v:>9d}" for v in h_miss))
    fe = [15, 30, 60, 90, 180]
    print("  final error of the misses: " + ", ".join(
        f"{a}-{b}°: {v}" for a, b, v in zip(fe[:-1], fe[1:], np.histogram(r["err"][miss], fe)[0])))
    print(f"  misses that used all {env_params.t_max} steps: {(r['steps'][miss] == env_params.t_max).sum()}; "
          f"ended worse than they started: {(r['err'][miss] > r['init'][miss]).sum()}")
    names = np.array(ds.category_names)[ds.category[miss]]
    cats, counts = np.unique(names, return_counts=True)
    order = np.argsort(-counts)
    print("  misses by category: " + ", ".join(f"{cats[i]} {counts[i]}" for i in order))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", nargs="+", required=True)
    ap.add_argument("--split", default="val")
    ap.add_argument("--which", default="best", choices=["best", "latest"])
    args = ap.parse_args()
    for c in args.checkpoint:
        analyse(c, args.split, args.which)


if __name__ == "__main__":
    main()
