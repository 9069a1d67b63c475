"""Qualitative figures like the paper's Figures 5 and 7: for a few test shapes of each scan type, the
input cloud, BaseNet's output and the agent's output side by side, with the true up (green) and the
predicted up (red) drawn as arrows; and one figure of an agent's trajectory: the cloud at each step
and the error against t.

    python experiments/qualitative.py [--checkpoint assets/models/orient] [--basenet runs/basenet] \
        [--on sh3d:test sh3d_partial:test sh3d_single:test procedural:test] [--n 6] [--rotations sphere]

The shapes are evenly spaced over each split, and sample i of a set is drawn exactly as
``eval.evaluate_errors`` draws it with the same seed (``fold_in(PRNGKey(seed), i)``), so the errors
shown are those of the evaluation.  Without ``--basenet`` the middle row is a PCA-axis guess
(``--pca-variant``) and says so.  The agent runs as in the evaluation with TTA 1 (its own first guess,
``eval.coarse``).  Evaluation only.  Writes ``results/qualitative_TAG.{md,json,png}`` and
``results/qualitative_TAG_trajectory.png``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.dirname(HERE), HERE]  # the package and paper_common, without an install
AGENT = os.path.join(os.path.dirname(HERE), "assets", "models", "orient_agent")  # the full-sphere agent

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import paper_common as C  # noqa: E402


def draw(model: C.Model, ds, idx: np.ndarray, rotations: str, seed: int):
    """The evaluation's samples ``idx`` of ``ds`` (``eval.draw_sample``, keys ``fold_in(seed, i)``)."""
    from upright_jax.eval import draw_sample

    ep = model.env_params.replace(rotations="none" if ds.prerotated else rotations)
    base = jax.random.PRNGKey(seed)
    keys = jax.vmap(lambda i: jax.random.fold_in(base, i))(jnp.asarray(idx))
    fn = jax.jit(jax.vmap(lambda k, p, u: draw_sample(k, p, u, ep, model.config["env"]["n_points"])[1]))
    return fn(keys, jnp.asarray(ds.points[idx]), jnp.asarray(ds.up[idx])), ep


def upright_turn(up: np.ndarray) -> np.ndarray:
    """(B, 3) predicted ups → (B, 3, 3) the smallest rotations that take each to +z."""
    from upright_jax.a2c import turn_toward

    return np.asarray(jax.vmap(lambda u: turn_toward(u, jnp.array([0.0, 0.0, 1.0]), 1.0))(
        jnp.asarray(up / np.linalg.norm(up, axis=-1, keepdims=True), jnp.float32)))


def run_agent(model: C.Model, state, ep):
    """``(rots (T+1, B, 3, 3), errors (T+1, B), turns (B,))`` of the agent (``eval.agent_trajectory``)."""
    from upright_jax.eval import agent_trajectory

    coarse = model.config["eval"].get("coarse", "none")
    fn = jax.jit(lambda p, s: agent_trajectory(model.network, p, ep, s, coarse))
    return tuple(np.asarray(x) for x in fn(model.params, state))


def run_basenet(model: C.Model, state) -> np.ndarray:
    """BaseNet's up estimates in the input frame, (B, 3)."""
    obs = jax.vmap(lambda s: s.points @ s.rot)(state)
    pred = jax.jit(model.network.apply)(model.params, obs)
    return np.asarray(jnp.einsum("bij,bj->bi", state.rot, pred))


def show(ax, cloud, up_true, up_pred, title):
    """One panel: the cloud, coloured by height, and the true (green) and predicted (red) up arrows."""
    ax.scatter(cloud[:, 0], cloud[:, 1], cloud[:, 2], s=1.2, c=cloud[:, 2], cmap="viridis", depthshade=False)
    for u, c in ((up_true, "tab:green"), (up_pred, "tab:red")):
        u = u / np.linalg.norm(u)
        ax.quiver(0, 0, 0, *u, length=1.25, color=c, lw=1.6, arrow_length_ratio=0.2)
    ax.set_xlim(-1, 1), ax.set_ylim(-1, 1), ax.set_zlim(-1, 1)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=12, azim=-60)
    ax.set_axis_off()
    ax.set_title(title, fontsize=6.5)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", default=None,
                    help="the agent (default: assets/models/orient_agent, the full-sphere agent; its trajectory "
                         "figure needs an agent)")
    ap.add_argument("--basenet", default=None, help="a BaseNet run or checkpoint (the middle row)")
    ap.add_argument("--on", nargs="+", default=None, metavar="SOURCE:SPLIT",
                    help="one set per scan type (default sh3d:test sh3d_partial:test sh3d_single:test procedural:test; "
                         "--smoke: the tiny procedural library)")
    ap.add_argument("--n", type=int, default=None, help="shapes per set (default 6, --smoke 2)")
    ap.add_argument("--rotations", default=None, choices=["hemisphere", "sphere"],
                    help="rotation sampler (default: the agent's training sampler; single scans: as scanned)")
    ap.add_argument("--pca-variant", default="pca_greatest_fewer",
                    help="the PCA guess of the middle row when no BaseNet is given (eval.PCA_BASELINES)")
    ap.add_argument("--frames", type=int, default=8, help="frames of the trajectory figure")
    ap.add_argument("--max-samples", type=int, default=0, help="pick among the first M clouds of a set (0: all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tag", default=None, help="the output name: results/qualitative_TAG.*")
    ap.add_argument("--results", default=None, help="default results/ (--smoke: a temporary folder)")
    ap.add_argument("--smoke", action="store_true", help=C.SMOKE_HELP)
    args = ap.parse_args(argv)
    if args.smoke:
        args.on = args.on or [f"{C.smoke_data()}:all"]
        args.max_samples = args.max_samples or 8
        args.frames = min(args.frames, 3)
    args.on = args.on or ["sh3d:test", "sh3d_partial:test", "sh3d_single:test", "procedural:test"]
    args.n = args.n or (2 if args.smoke else 6)
    args.results = args.results or (C.smoke_out("qualitative") if args.smoke else os.path.join(C.REPO, "results"))
    from upright_jax.eval import pca_baselines

    t0 = time.time()
    agent = C.Model(args.checkpoint or AGENT)
    basenet = C.Model(args.basenet) if args.basenet else None
    tag = args.tag or os.path.basename(os.path.normpath(args.checkpoint or AGENT))
    rotations = args.rotations or agent.config["env"]["rotations"]
    mid = "BaseNet" if basenet else f"PCA ({args.pca_variant[4:].replace('_', ', ')}; no BaseNet given)"

    blocks = []  # one per test set
    for item in args.on:
        source, split = item.rsplit(":", 1) if ":" in item else (item, "test")
        ds = agent.dataset(source, split, args.max_samples)
        idx = np.unique(np.linspace(0, len(ds) - 1, min(args.n, len(ds))).astype(int))
        state, ep = draw(agent, ds, idx, rotations, args.seed)
        rots, errs, turns = run_agent(agent, state, ep)
        if basenet:
            bstate, _ = draw(basenet, ds, idx, rotations, args.seed)
            mid_up = run_basenet(basenet, bstate)
        else:
            mid_up = np.asarray(pca_baselines(state.points)[args.pca_variant])
        pts, up_true = np.asarray(state.points), np.asarray(state.up_true)
        blocks.append({"on": item, "data": ds.source, "scan": ds.source.split(":")[-1],
                       "rotations": "as scanned" if ds.prerotated else rotations, "idx": idx, "points": pts,
                       "up_true": up_true, "mid_up": mid_up, "rots": rots, "errs": errs, "turns": turns,
                       "input_err": C.angle(np.broadcast_to([0.0, 0.0, 1.0], up_true.shape), up_true),
                       "mid_err": C.angle(mid_up, up_true), "names": ds.name[idx].tolist(),
                       "categories": [ds.category_names[c] for c in ds.category[idx]]})
        b = blocks[-1]
        print(f"{item}: agent errors " + " ".join(f"{e:.1f}" for e in b["errs"][-1]) + f"; {mid.split(' (')[0]} "
              + " ".join(f"{e:.1f}" for e in b["mid_err"]), flush=True)

    plt = C.pyplot()
    n = max(len(b["idx"]) for b in blocks)
    fig = plt.figure(figsize=(1.9 * n, 2.0 * 3 * len(blocks) + 0.4))
    for k, b in enumerate(blocks):
        for j in range(len(b["idx"])):
            p, u = b["points"][j], b["up_true"][j]
            R_mid = upright_turn(b["mid_up"][j:j + 1])[0]
            R_T = b["rots"][-1, j]
            rows = [(p, u, np.array([0.0, 0.0, 1.0]),
                     f"{b['categories'][j][:16]}\ninput: {b['input_err'][j]:.0f}° from upright"),
                    (p @ R_mid.T, R_mid @ u, np.array([0.0, 0.0, 1.0]), f"{mid.split(' (')[0]}: {b['mid_err'][j]:.1f}°"),
                    (p @ R_T, R_T.T @ u, np.array([0.0, 0.0, 1.0]),
                     f"agent: {b['errs'][-1, j]:.1f}°, {int(b['turns'][j])} turns")]
            for r, (cloud, ut, upred, title) in enumerate(rows):
                ax = fig.add_subplot(3 * len(blocks), n, (3 * k + r) * n + j + 1, projection="3d")
                show(ax, cloud, ut, upred, title)
        fig.text(0.005, 1 - (3 * k + 1.5) / (3 * len(blocks)) * 0.97 - 0.015, f"{b['on']}\n({b['rotations']})",
                 rotation=90, va="center", fontsize=8)
    import textwrap

    fig.suptitle("\n".join(textwrap.wrap(
        f"rows per set: input (green: true up, red: +z as given), {mid}, agent ({agent.config['name']}, trained on "
        f"{agent.trained_on}); each output is turned so that its predicted up is +z (red)", int(16 * n))), fontsize=8)
    fig.tight_layout(rect=(0.02, 0, 1, 0.98))

    # the trajectory figure: the sample with the most turns among the agent's successes
    cands = [(k, j) for k, b in enumerate(blocks) for j in range(len(b["idx"]))]
    ok = [c for c in cands if blocks[c[0]]["errs"][-1, c[1]] <= 15.0] or cands
    k, tj = max(ok, key=lambda c: (int(blocks[c[0]]["turns"][c[1]]), blocks[c[0]]["input_err"][c[1]]))
    b = tb = blocks[k]
    j = tj
    T = int(b["turns"][j])
    frames = np.unique(np.linspace(0, T, min(args.frames, T + 1)).astype(int))
    fig2 = plt.figure(figsize=(2.0 * (len(frames) + 1) + 3.2, 2.6))
    p, u = b["points"][j], b["up_true"][j]
    ax = fig2.add_subplot(1, len(frames) + 2, 1, projection="3d")
    show(ax, p, u, np.array([0.0, 0.0, 1.0]), f"input\n{b['input_err'][j]:.1f}°")
    for f_i, t in enumerate(frames):
        R = b["rots"][t, j]
        ax = fig2.add_subplot(1, len(frames) + 2, f_i + 2, projection="3d")
        show(ax, p @ R, R.T @ u, np.array([0.0, 0.0, 1.0]),
             f"{'start frame' if t == 0 else f't = {t}'}\n{b['errs'][t, j]:.1f}°")
    ax = fig2.add_subplot(1, len(frames) + 2, len(frames) + 2)
    ax.plot(np.arange(T + 1), b["errs"][: T + 1, j], "o-", ms=3, color="C0", label="agent")
    ax.axhline(b["input_err"][j], color="0.5", ls=":", label="input (do nothing)")
    for thr in (15, 10, 5):
        ax.axhline(thr, color="0.85", lw=0.6)
    ax.set_xlabel("step t")
    ax.set_ylabel("error (degrees)")
    ax.legend(fontsize=6)
    start = ("principal frame" if agent.env_params.start == "pca" else "input frame") + (
        f", then the first guess ({agent.config['eval'].get('coarse')})"
        if agent.config["eval"].get("coarse", "none") != "none" else "")
    fig2.suptitle(f"{b['on']} ({b['rotations']}): {b['names'][j]} ({b['categories'][j]}); start frame: {start}; "
                  f"the agent's {T} turns (green: true up, red: the agent's up, +z)", fontsize=8)
    fig2.tight_layout()
    took = time.time() - t0

    cmd = C.command_line(__file__, argv)
    md = [C.header(f"qualitative results of `{os.path.relpath(agent.dir, C.REPO)}` ({agent.config['name']}, trained on "
                   f"{agent.trained_on}, train splits); middle row: {mid}"
                   + (f" `{os.path.relpath(basenet.dir, C.REPO)}` (trained on {basenet.trained_on})" if basenet else "")
                   + f"; evaluation seed {args.seed}, TTA 1"), "",
          f"![qualitative](qualitative_{tag}.png)", "",
          f"| set | rotations | shape | category | input tilt | {mid.split(' (')[0]} error | agent error | agent turns |",
          "|---|---|---|---|---|---|---|---|"]
    for b in blocks:
        for j in range(len(b["idx"])):
            md.append(f"| {b['on']} | {b['rotations']} | {b['names'][j]} | {b['categories'][j]} | "
                      f"{b['input_err'][j]:.1f}° | {b['mid_err'][j]:.1f}° | {b['errs'][-1, j]:.1f}° | "
                      f"{int(b['turns'][j])} |")
    md += ["", f"Trajectory: {tb['on']} ({tb['rotations']}) {tb['names'][tj]}, input {tb['input_err'][tj]:.1f}°, "
           "then the error by step from the start frame: "
           + ", ".join(f"{e:.1f}°" for e in tb["errs"][: T + 1, tj]) + ".", "",
           f"![trajectory](qualitative_{tag}_trajectory.png)", "", f"`{cmd}` ({took:.0f} s)"]
    print("\n".join(md))
    from upright_jax.data.dataset import atomic_write

    os.makedirs(args.results, exist_ok=True)
    traj_path = os.path.join(args.results, f"qualitative_{tag}_trajectory.png")
    atomic_write(traj_path, lambda tmp: fig2.savefig(tmp, dpi=110, format="png"), suffix=".png")
    plt.close(fig2)
    record = [{"on": b["on"], "data": b["data"], "rotations": b["rotations"], "index": b["idx"].tolist(),
               "names": b["names"], "categories": b["categories"], "input_err_deg": b["input_err"].round(2).tolist(),
               "middle_err_deg": b["mid_err"].round(2).tolist(), "agent_err_deg": b["errs"][-1].round(2).tolist(),
               "agent_turns": b["turns"].tolist()} for b in blocks]
    paths = C.write_outputs(args.results, f"qualitative_{tag}", md,
                            {"checkpoint": os.path.relpath(agent.dir, C.REPO), "trained_on": agent.trained_on,
                             "middle": mid, "seed": args.seed, "sets": record,
                             "trajectory": {"on": tb["on"], "name": tb["names"][tj],
                                            "input_err_deg": round(float(tb["input_err"][tj]), 2),
                                            "errors_deg": tb["errs"][: T + 1, tj].round(2).tolist()},
                             "seconds": took}, fig, cmd)
    print("wrote " + ", ".join(paths + [traj_path]))
    return record


if __name__ == "__main__":
    main()
