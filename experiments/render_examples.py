"""Before/after renders: rotated input clouds and the agent's uprighted output, with the errors.

    python experiments/render_examples.py --checkpoint runs/quick --data sh3d --split all \
        --n 8 --out assets/examples_sh3d.png

Row 1: the input (hemisphere rotation, seed 0) with its tilt; row 2: the input turned by the
agent's final R_Tᵀ, with the remaining error.  The samples are evenly spaced over the split.
"""

from __future__ import annotations

import argparse
import os
import sys

sys.path[:0] = [os.path.dirname(os.path.dirname(os.path.abspath(__file__))), os.path.dirname(os.path.abspath(__file__))]

import jax
import jax.numpy as jnp
import numpy as np

from upright_jax import env as E
from upright_jax.a2c import rollout
from upright_jax.data.dataset import atomic_write
from upright_jax.data.sources import get_dataset
from upright_jax.eval import load_model


def main(argv=None):
    import paper_common as C

    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=None, help="an agent; required (--smoke: assets/models/orient_agent)")
    ap.add_argument("--data", default=None, help="default: what it trained on (--smoke: the tiny procedural library)")
    ap.add_argument("--split", default=None, help="default test (--smoke: all)")
    ap.add_argument("--n", type=int, default=None, help="default 8 (--smoke: 2)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="the PNG; required (--smoke: in a temporary folder)")
    ap.add_argument("--smoke", action="store_true", help=C.SMOKE_HELP)
    args = ap.parse_args(argv)
    if not args.smoke and (args.checkpoint is None or args.out is None):
        ap.error("the following arguments are required: --checkpoint, --out")
    if args.smoke:
        args.checkpoint = args.checkpoint or C.shipped("orient_agent")
        args.data = args.data or C.smoke_data()
        args.out = args.out or os.path.join(C.smoke_out("render_examples"), "examples.png")
    args.split = args.split or ("all" if args.smoke else "test")
    args.n = args.n or (2 if args.smoke else 8)

    config, network, env_params, params, ckpt = load_model(args.checkpoint)
    if config["model"]["kind"] != "actor_critic":
        raise SystemExit(f"error: {ckpt}: render_examples draws an agent's episode (model.kind = actor_critic)")
    data_cfg = dict(config["data"]) if not args.data else {**config["data"], "source": args.data}
    ds = get_dataset(data_cfg, progress=False).select_split(args.split)
    sel = np.linspace(0, len(ds) - 1, args.n).astype(int)
    n_pts = config["env"]["n_points"]
    pts = jnp.asarray(ds.points[sel][:, :: max(1, ds.n_points // n_pts)][:, :n_pts])
    up = jnp.asarray(ds.up[sel])
    rot = "none" if ds.prerotated else "hemisphere"
    ep = env_params.replace(rotations=rot)
    keys = jax.random.split(jax.random.PRNGKey(args.seed), args.n)
    obs, state = jax.vmap(E.reset, in_axes=(0, 0, 0, None))(keys, pts, up, ep)
    final, _, _ = rollout(network, params, ep, jax.random.PRNGKey(0), obs, state, greedy=True)
    before = np.asarray(E.angle_deg(state.up_pred, state.up_true))
    after = np.asarray(E.angle_deg(final.up_pred, final.up_true))
    inp = np.asarray(state.points)
    out = np.asarray(jax.vmap(E.observe)(final))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(2.1 * args.n, 4.4))
    for i in range(args.n):
        for row, (cloud, label) in enumerate(((inp[i], f"input: {before[i]:.1f}°"),
                                              (out[i], f"agent: {after[i]:.1f}°, {int(final.t[i])} steps"))):
            ax = fig.add_subplot(2, args.n, row * args.n + i + 1, projection="3d")
            ax.scatter(cloud[:, 0], cloud[:, 1], cloud[:, 2], s=1.5, c=cloud[:, 2], cmap="viridis")
            ax.set_xlim(-1, 1), ax.set_ylim(-1, 1), ax.set_zlim(-1, 1)
            ax.set_box_aspect((1, 1, 1))
            ax.view_init(elev=12, azim=-60)
            ax.set_axis_off()
            cat = ds.category_names[ds.category[sel[i]]]
            ax.set_title(f"{cat[:18]}\n{label}" if row == 0 else label, fontsize=7)
    fig.suptitle(f"{ds.source} [{args.split}], model trained on {config['data']['source']} ({config['name']})",
                 fontsize=9)
    fig.tight_layout()
    atomic_write(args.out, lambda tmp: fig.savefig(tmp, dpi=100, format="png"), suffix=".png")
    print(f"wrote {args.out}: mean error {before.mean():.1f}° before, {after.mean():.1f}° after")


if __name__ == "__main__":
    main()
