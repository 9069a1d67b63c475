"""Training throughput: environment steps per second of a whole A2C update (rollout + losses +
gradient + Adam), and the fraction of XLA's float32 matrix-product rate it achieves.

    python experiments/bench_train.py [--updates 5] [--json OUT] [--md OUT]
    python experiments/bench_train.py --smoke      # tiny sizes, a few seconds: the script runs

Settings: the ``paper`` configuration (2048 points, PointNet 3→64→128→1024, 20 steps) at batch 4
and batch 16, the same with the encode-once Vector Neuron encoder (``model.encoder_type = "vn"``,
``encode_once.VNActorCritic``; vector channels 21→42→341, Deng et al.'s C/3 rule, so the encoder
holds about as many numbers per point as the PointNet), the same with the encode-once principal-frame
encoder (``model.encoder_type = "frame"``, ``encode_once.FrameEncoder``: the paper's PointNet on the
cloud's four sign-flipped principal frames once per episode, 32 vectors), the same with the direction
agent (``model.encoder_type = "direction"``, ``encode_once.DirectionActorCritic``: the direction
classifier's network on one sign flip of the principal-frame cloud once per episode, its
distribution turned at each step), and ``quick`` beside ``quick_vn``, ``quick_frame`` and
``quick_direction_agent``, ``quick_direction_agent512`` and ``quick_direction_agent_fine`` (the main
job: its moves of ±8° and ±2° make nine actions instead of five).  All rows
come from one run: this machine kind's speed varies by up to 2× from hour to hour, so only figures
from one run compare.  Environment steps = batch × t_max per update (every step of every
environment is computed; the update's cost does not depend on when episodes stop).  For configs
with a warm start the rate of its updates is given too (``pretrain states/s``: single states, one
network pass each, ``oracle.pretrain_views`` states per encoded cloud for ``vn``).

FLOPs per environment step are counted from the network's shapes (XLA's cost analysis counts a
``lax.scan`` body once, so it cannot be used here).  PointNet: the forward pass of every layer at
every step, and the backward pass of ``networks.pointnet_maxpool``: the hidden layers recomputed
and differentiated (3× forward) at the B·C winning points (or at all B·N points when there are no
more points than channels, as in ``quick``), and the last layer's gathered rows.  VN: the encoder
once per episode (its per-point (C_in, 2·C_out) products at the three coordinates, the moment
tensor and any Gaussian windows of ``vn_inputs``); with ``vn_pool = max`` that forward runs without
gradient and the trunk runs again at the B·C winning points, 3× forward there (the rule
``pointnet_maxpool`` uses); with ``mean``, 3× forward everywhere; divided among the t_max steps; then at every
step the turn of the features (a 3×3 product per channel) and the FC stack, LSTM and heads on the
read-out (3 C coordinates + C lengths), 3× forward.  Frame: the PointNet as above on four clouds
(its FC layer and vectors beside it) once per episode, divided among the t_max steps, then each
step's turn and heads as for VN.  ``dense-equiv`` is the step counted as plain
autodiff would compute it (3× forward everywhere), the figure the project notes use (about 1.7
GFLOP per step of the paper network); for VN it is the same count.

The ``before`` rows of earlier versions (the PointNet gradient rule of 2026-12-13 to 16, patched in)
are gone: the encoder they patched has changed (local features, EdgeConv), and their figures stay in
the git history of ``results/bench_train.*``.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the package, without an install

import jax
import jax.numpy as jnp
import numpy as np

from upright_jax.a2c import make_trainer
from upright_jax.config import load_config


def matmul_gflops(n: int = 2048, reps: int = 10) -> float:
    a = jax.random.normal(jax.random.PRNGKey(0), (n, n), jnp.float32)
    b = jax.random.normal(jax.random.PRNGKey(1), (n, n), jnp.float32)
    f = jax.jit(lambda x, y: x @ y)
    f(a, b).block_until_ready()
    best = float("inf")
    for _ in range(reps):
        t = time.perf_counter()
        f(a, b).block_until_ready()
        best = min(best, time.perf_counter() - t)
    return 2 * n**3 / best / 1e9


def bench(name: str, overrides: list[str], updates: int, label: str | None = None,
          pretrain_updates: int = 0) -> dict:
    cfg = load_config(name, overrides)
    row = _bench(cfg, updates, pretrain_updates)
    return {"config": label or name, "overrides": overrides, **row}


def _timed(fn, state, points, up, updates: int):
    """The median seconds of ``updates`` calls of ``fn`` after one untimed, and the last state."""
    state, _ = fn(state, points, up)
    jax.block_until_ready(state)
    times = []
    for _ in range(max(1, updates)):
        t = time.perf_counter()
        state, _ = fn(state, points, up)
        jax.block_until_ready(state)
        times.append(time.perf_counter() - t)
    return float(np.median(times)), state


def _bench(cfg: dict, updates: int, pretrain_updates: int = 0) -> dict:
    tr = make_trainer(cfg, cache=False)
    env_params, init, update = tr.env_params, tr.init, tr.update
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(64, cfg["env"]["n_points"], 3)).astype(np.float32)
    pts /= np.linalg.norm(pts, axis=-1).max(axis=1, keepdims=True)[..., None]
    points, up = jnp.asarray(pts), jnp.tile(jnp.array([[0.0, 0.0, 1.0]]), (64, 1))
    state = init(jax.random.PRNGKey(0))
    compiled = jax.jit(update, donate_argnums=0).lower(state, points, up).compile()
    flops_step, dense_step = step_flops(cfg)
    dt, state = _timed(compiled, state, points, up, updates)
    steps = cfg["train"]["num_envs"] * env_params.t_max
    rate = steps / dt
    row = {"encoder_type": cfg["model"].get("encoder_type", "pointnet"), "encoder": list(cfg["model"]["encoder"]),
           "local_scales": list(cfg["model"].get("local_scales") or []),
           "batch": cfg["train"]["num_envs"], "n_points": cfg["env"]["n_points"],
           "t_max": env_params.t_max, "s_per_update": dt, "env_steps_per_s": rate,
           "gflop_per_step": flops_step / 1e9, "dense_gflop_per_step": dense_step / 1e9,
           "achieved_gflops": rate * flops_step / 1e9, "dense_equiv_gflops": rate * dense_step / 1e9}
    if pretrain_updates > 0 and tr.pretrain_updates > 0:
        pre = jax.jit(tr.pretrain, donate_argnums=0).lower(state, points, up).compile()
        pdt, _ = _timed(pre, state, points, up, pretrain_updates)
        row.update(pretrain_batch=int(cfg["oracle"]["pretrain_batch"]),
                   pretrain_views=int(cfg["oracle"].get("pretrain_views", 1)), s_per_pretrain_update=pdt,
                   pretrain_states_per_s=int(cfg["oracle"]["pretrain_batch"]) / pdt)
    return row


def _head_flops(cfg, read_in: int) -> int:
    """Forward FLOPs of the FC stack, the LSTM cell and the heads at one step, from ``read_in`` inputs."""
    m = cfg["model"]
    fc = [read_in] + list(m["fc"])
    lstm = int(m["lstm"])
    return (sum(2 * a * b for a, b in zip(fc[:-1], fc[1:])) + 2 * 4 * (fc[-1] + lstm) * lstm
            + 2 * lstm * (5 + 1 + 3))


def vn_encode_flops(cfg) -> tuple[int, int]:
    """Forward FLOPs of one ``encode_once.VNEncoder`` pass on one cloud: (at every point, i.e.
    ``vn_inputs`` and every layer; at the winning points only, for ``vn_pool = max``: the hidden
    layers again at the C winners and each channel's column of the last layer, else 0)."""
    m = cfg["model"]
    n = cfg["env"]["n_points"]
    scales = list(m.get("local_scales") or [])
    widths = [2 + 3 * len(scales)] + list(m["encoder"])
    inputs = 2 * n * 9 * 2 + 2 * n * 9  # the moment tensor and its product with every point
    # per Gaussian window: distances (2·3 N²), exp and normalisation (≈3 N²), centroid (2·3 N²),
    # second moments (2·9 N²), then per point the covariance product and the cross product
    inputs += len(scales) * (33 * n * n + 2 * n * 9 + 9 * n)
    # each layer: the (C_in, 2 C_out) product at 3 coordinates, and the ReLU's ≈ 8 C_out per point
    layer = lambda rows, a, b: 2 * rows * 3 * a * 2 * b + 8 * rows * b
    every = inputs + sum(layer(n, a, b) for a, b in zip(widths[:-1], widths[1:]))
    c = widths[-1]
    if m.get("vn_pool", "max") == "max":
        every += 5 * n * c  # the scores q·d
        winners = sum(layer(c, a, b) for a, b in zip(widths[:-2], widths[1:-1])) + 2 * 3 * widths[-2] * c
        return every, winners
    return every + 3 * n * c, 0


def _pointnet_flops(n: int, widths: list[int]) -> tuple[int, int]:
    """FLOPs of a PointNet (``widths`` from the input's) on one cloud of ``n`` points, forward and
    backward: (as computed, ``pointnet_maxpool``'s rule: the forward of every layer at every point,
    the hidden layers recomputed and differentiated, 3× forward, at min(C, N) points, the last
    layer's gathered rows; the same with dense autodiff, 3× forward everywhere)."""
    layers = [2 * n * a * b for a, b in zip(widths[:-1], widths[1:])]
    rows = min(widths[-1], n)
    hidden = sum(2 * rows * a * b for a, b in zip(widths[:-2], widths[1:-1]))
    return sum(layers) + 3 * hidden + 4 * widths[-1] * widths[-2], 3 * sum(layers)


def step_flops(cfg):
    """(FLOPs of one training environment step as computed, the same with dense autodiff)."""
    m = cfg["model"]
    if m.get("encoder_type", "pointnet") == "frame":
        # once per episode: the PointNet on the four sign flips of the principal-frame cloud, then
        # its FC stack (encode_once.FrameEncoder.fc) and the V vectors, forward and backward (3×);
        # divided among the t_max steps; at every step the turn (a 3×3 product per vector) and the
        # heads on 3 V coordinates + V lengths, 3× forward
        from upright_jax.encode_once import FrameEncoder

        v, t_max = int(m.get("frame_vectors", 32)), int(cfg["env"]["t_max"])
        ours, dense = _pointnet_flops(int(cfg["env"]["n_points"]), [3] + list(m["encoder"]))
        widths = [int(m["encoder"][-1])] + list(FrameEncoder.fc) + [3 * v]
        fc = 3 * sum(2 * a * b for a, b in zip(widths[:-1], widths[1:]))
        per_step = 3 * (2 * 9 * v + _head_flops(cfg, 4 * v))
        return 4 * (ours + fc) / t_max + per_step, 4 * (dense + fc) / t_max + per_step
    if m.get("encoder_type", "pointnet") == "direction":
        return direction_step_flops(cfg)
    if m.get("encoder_type", "pointnet") == "vn":
        c = int(m["encoder"][-1])
        t_max = int(cfg["env"]["t_max"])
        every, winners = vn_encode_flops(cfg)
        # once per episode: max pool, the forward at every point (no gradient) and the winners'
        # trunk forward and backward (3×); mean pool, forward and backward at every point
        enc = (every + 3 * winners if winners else 3 * every) / t_max
        per_step = 3 * (2 * 9 * c + _head_flops(cfg, 4 * c))
        return enc + per_step, 3 * every / t_max + per_step
    widths = [3] + list(m["encoder"])
    fc = [widths[-1]] + list(m["fc"])
    head = sum(2 * a * b for a, b in zip(fc[:-1], fc[1:])) + 2 * 4 * 2 * fc[-1] * m["lstm"]
    ours, dense = _pointnet_flops(int(cfg["env"]["n_points"]), widths)
    return ours + 3 * head, dense + 3 * head


def direction_step_flops(cfg) -> tuple[int, int]:
    """The direction agent (``encode_once.DirectionActorCritic``), as ``step_flops``: once per episode
    the classifier's network on one sign flip of the principal-frame cloud (its Gaussian windows as
    ``vn_encode_flops`` counts them, the PointNet at every point, ``max_mean`` pooling, the FC stack
    and one logit per direction), forward and backward with plain autodiff (3×), divided among the
    t_max steps; at every step, 3× forward: the turn of the frame, the D directions in the observed
    frame, the two refined modes and their masses (≈ 12 D each), the upper half's mask (6 D), the
    expected angle per action (≈ 26 D A, the arccos counted as 20), then the heads' FC stack
    (``model.head_fc``), the LSTM and the actor and critic on the 11 + 3 A read-out numbers.  With
    ``pool = "max"`` the PointNet's layers are counted by ``pointnet_maxpool``'s rule
    (``_pointnet_flops``: its sparse gradient; dense autodiff in the second column); with
    ``max_mean`` both columns count plain autodiff."""
    from upright_jax.networks import direction_grid

    m = cfg["model"]
    n, t_max = int(cfg["env"]["n_points"]), int(cfg["env"]["t_max"])
    scales = list(m.get("local_scales") or [])
    d, a = len(direction_grid(int(m.get("directions", 3)))), len(cfg["env"]["step_degrees"]) * 4 + 1
    widths = [3 + 9 * len(scales)] + list(m["encoder"])
    pooled = widths[-1] * (2 if m.get("pool", "max_mean") == "max_mean" else 1)
    fc = [pooled] + list(m["fc"]) + [d]
    pointnet = sum(2 * n * x * y for x, y in zip(widths[:-1], widths[1:]))
    rest = 33 * n * n * len(scales) + sum(2 * x * y for x, y in zip(fc[:-1], fc[1:]))
    head = [11 + 3 * a] + list(m.get("head_fc", [128]))
    lstm = int(m["lstm"])
    heads = (sum(2 * x * y for x, y in zip(head[:-1], head[1:])) + 2 * 4 * (head[-1] + lstm) * lstm
             + 2 * lstm * (a + 1))
    per_step = 3 * (2 * 27 + 2 * 9 * d + 2 * 12 * d + 6 * d + 26 * d * a + heads)
    if m.get("pool", "max_mean") == "max":
        ours, dense = _pointnet_flops(n, widths)
        return (ours + 3 * rest) / t_max + per_step, (dense + 3 * rest) / t_max + per_step
    once = 3 * (pointnet + rest) / t_max
    return once + per_step, once + per_step


VN_PAPER = ["model.encoder_type=vn", "model.encoder=[21, 42, 341]", "model.vn_pool=max"]
#: the principal-frame encoder at the paper's sizes: its PointNet 3→64→128→1024, 32 vectors
FRAME_PAPER = ["model.encoder_type=frame", "model.frame_vectors=32"]
#: the direction agent with the paper's PointNet 3→64→128→1024 (pooled by max and mean), FC 512→256
DIRECTION_PAPER = ["model.encoder_type=direction", "model.pool=max_mean", "model.fc=[512, 256]", "model.head_fc=[128]"]


def settings(smoke: bool) -> list[tuple]:
    """(label, config, overrides, warm-start timing) of every row, in order."""
    if smoke:
        tiny_vn = ["model.encoder_type=vn", "model.encoder=[8, 16]", "model.local_scales=[0.3]"]
        return [("tiny", "tiny", [], False), ("tiny vn", "tiny", tiny_vn, False),
                ("tiny frame", "tiny", ["model.encoder_type=frame", "model.frame_vectors=8"], False),
                ("tiny direction", "tiny", ["model.encoder_type=direction", "model.directions=2"], False)]
    return [("paper", "paper", ["train.num_envs=4"], False),
            ("paper vn", "paper", ["train.num_envs=4", *VN_PAPER], False),
            ("paper frame", "paper", ["train.num_envs=4", *FRAME_PAPER], False),
            ("paper direction", "paper", ["train.num_envs=4", *DIRECTION_PAPER], False),
            ("paper vn local", "paper", ["train.num_envs=4", *VN_PAPER, "model.local_scales=[0.08]"], False),
            ("paper", "paper", ["train.num_envs=16"], False),
            ("paper vn", "paper", ["train.num_envs=16", *VN_PAPER], False),
            ("quick", "quick", [], True),
            ("quick_vn", "quick_vn", [], True),
            ("quick_frame", "quick_frame", [], True),
            ("quick_direction_agent", "quick_direction_agent", [], True),
            ("quick_direction_agent512", "quick_direction_agent512", [], True),
            ("quick_direction_agent_fine", "quick_direction_agent_fine", [], True)]


def markdown(report: dict) -> str:
    peak = report["matmul_gflops"]
    lines = [f"# Training throughput ({report['date']})", "",
             f"{report['host']}; jax {report['jax']} on {report['platform']}; XLA float32 matmul {report['matmul_n']}²: "
             f"{peak:.1f} GFLOP/s (the better of before and after the rows). {report['note']}", "",
             "| setting | encoder | batch | points | s / update | env steps/s | GFLOP / step | GFLOP/s | of matmul | "
             "dense-equiv GFLOP/s | of matmul | warm-start states/s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in report["rows"]:
        enc = f"{r['encoder_type']} {r['encoder']}" + (f" local {r['local_scales']}" if r["local_scales"] else "")
        pre = (f"{r['pretrain_states_per_s']:.0f} ({r['pretrain_batch']} states, {r['pretrain_views']} per cloud)"
               if "pretrain_states_per_s" in r else "")
        lines.append(f"| {r['config']} | {enc} | {r['batch']} | {r['n_points']} | {r['s_per_update']:.3f} | "
                     f"{r['env_steps_per_s']:.1f} | {r['gflop_per_step']:.3f} | {r['achieved_gflops']:.1f} | "
                     f"{r['achieved_gflops'] / peak:.2f} | {r['dense_equiv_gflops']:.1f} | "
                     f"{r['dense_equiv_gflops'] / peak:.2f} | {pre} |")
    for a, b in report.get("ratios", []):
        lines.append("")
        lines.append(f"- {b['label']} against {a['label']} (batch {a['batch']}): {b['ratio']:.2f}× the env steps/s")
    lines += ["", "Reference: the authors' PyTorch release, same machine kind: 12.2 env steps/s at batch 4, 9.6 at batch 16.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--updates", type=int, default=None, help="timed updates per row (default 5; smoke 1)")
    p.add_argument("--smoke", action="store_true", help="tiny sizes, a few seconds: that the script runs")
    p.add_argument("--json", default=None, help="write the rows here (e.g. results/bench_train.json)")
    p.add_argument("--md", default=None, help="write the table here (e.g. results/bench_train.md)")
    p.add_argument("--note", default="", help="a line for the table (e.g. how busy the machine was)")
    args = p.parse_args(argv)
    updates = args.updates or (1 if args.smoke else 5)
    peak = matmul_gflops(256 if args.smoke else 2048, reps=2 if args.smoke else 10)
    rows = []
    for label, name, ov, pre in settings(args.smoke):
        n = updates if "num_envs=16" not in " ".join(ov) else max(2, updates // 2)
        rows.append(bench(name, ov, n, label, pretrain_updates=n if pre else 0))
        r = rows[-1]
        print(f"{label:<16} batch {r['batch']:>3}: {r['env_steps_per_s']:8.1f} env steps/s"
              + (f", warm start {r['pretrain_states_per_s']:.0f} states/s" if "pretrain_states_per_s" in r else ""),
              flush=True)
    peak = max(peak, matmul_gflops(256 if args.smoke else 2048, reps=2 if args.smoke else 10))
    ratios = []
    for a in rows:  # every encode-once row against the pointnet row of the same config and batch
        for b in rows:
            if (a["encoder_type"] == "pointnet" and b["encoder_type"] in ("vn", "frame", "direction") and a["batch"] == b["batch"]
                    and b["config"].split()[0].split("_")[0] == a["config"].split()[0].split("_")[0]):
                ratios.append(({"label": a["config"], "batch": a["batch"]},
                               {"label": b["config"], "ratio": b["env_steps_per_s"] / a["env_steps_per_s"]}))
    report = {"date": str(datetime.date.today()), "host": f"{platform.processor() or platform.machine()}, "
              f"{os.cpu_count()} CPUs", "jax": jax.__version__, "platform": jax.devices()[0].platform,
              "matmul_gflops": peak, "matmul_n": 256 if args.smoke else 2048, "smoke": args.smoke, "note": args.note, "rows": rows, "ratios": ratios,
              "devices": [str(d) for d in jax.devices()]}
    text = markdown(report)
    print(text)
    from upright_jax.config import save_json_atomic

    if args.json:
        save_json_atomic(report, args.json)
    if args.md:
        save_json_atomic(text, args.md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
