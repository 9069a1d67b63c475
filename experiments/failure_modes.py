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
sys.path[:0] = [REPO, os.path.dirname(os.path.abspath(__file__))]

from upright_jax import env as E  # noqa: E402
from upright_jax.a2c import rollout  # noqa: E402
from upright_jax.data.sources import get_dataset, named_source  # noqa: E402
from upright_jax.eval import draw_sample, evaluate_errors, load_model  # noqa: E402


def analyse(checkpoint: str, split: str, which: str, seed: int = 0, data: str | None = None) -> dict:
    """Prints the analysis; returns its numbers (``--json``)."""
    config, network, env_params, params, ckpt = load_model(checkpoint, which)
    if config["model"]["kind"] != "actor_critic":
        raise SystemExit(f"error: {ckpt}: failure_modes needs a turning agent (model.kind = actor_critic)")
    data_cfg = config["data"] if data is None else named_source(config["data"], data)
    ds = get_dataset(data_cfg, progress=False).select_split(split)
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
    return {"checkpoint": ckpt, "data": ds.source, "split": split, "n": len(ds), "seed": seed,
            "acc15": float(1 - miss.mean()), "aux_first_acc15": float(np.mean(r["aux_first"] <= 15)),
            "tilt_edges_deg": edges, "clouds_by_tilt": h_all.tolist(), "misses_by_tilt": h_miss.tolist(),
            "misses_using_all_steps": int((r["steps"][miss] == env_params.t_max).sum()),
            "misses_by_category": {str(cats[i]): int(counts[i]) for i in order}}


def main(argv=None):
    import paper_common as C

    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", nargs="+", default=None,
                    help="required (--smoke: the shipped agent, assets/models/orient_agent)")
    ap.add_argument("--split", default=None, help="default val (--smoke: all)")
    ap.add_argument("--which", default="best", choices=["best", "latest"])
    ap.add_argument("--data", default=None, metavar="SOURCE",
                    help="the clouds (data.sources.named_source; default: what the checkpoint trained on; "
                         "--smoke: the tiny procedural library)")
    ap.add_argument("--json", default=None, help="also write the numbers here")
    ap.add_argument("--smoke", action="store_true", help=C.SMOKE_HELP)
    args = ap.parse_args(argv)
    if args.checkpoint is None and not args.smoke:
        ap.error("the following arguments are required: --checkpoint")
    if args.smoke:
        args.checkpoint = args.checkpoint or [C.shipped("orient_agent")]
        args.data = args.data or C.smoke_data()
        args.json = args.json or os.path.join(C.smoke_out("failure_modes"), "failure_modes.json")
    args.split = args.split or ("all" if args.smoke else "val")
    out = [analyse(c, args.split, args.which, data=args.data) for c in args.checkpoint]
    if args.json:
        from upright_jax.config import save_json_atomic

        save_json_atomic({"header": C.header("failure modes"), "runs": out}, args.json)


if __name__ == "__main__":
    main()
