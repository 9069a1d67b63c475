"""Training throughput: environment steps per second of a whole A2C update (rollout + losses +
gradient + Adam), and the fraction of XLA's float32 matrix-product rate it achieves.

    python experiments/bench_train.py [--updates 5] [--json OUT]

Settings: the ``paper`` configuration (2048 points, PointNet 3→64→128→1024, 20 steps) at batch 4
and batch 16, and the ``quick`` configuration.  The ``before`` rows are the same updates with the
encoder's gradient as it was from 2026-12-13 to 2026-12-16 (``_encoder_before``: plain autodiff
through the hidden layers at every point, a sparse rule for the last layer and the pool only),
for a before/after on the same machine in the same run: this machine kind's speed varies by up
to 2× from hour to hour, so only figures from one run compare.  Environment steps = batch × t_max per update (every
step of every environment is computed; the update's cost does not depend on when episodes stop).
FLOPs per environment step are counted from the network's shapes (the per-point layers dominate;
XLA's cost analysis counts a ``lax.scan`` body once, so it cannot be used here): the forward pass
of every PointNet layer, and the backward pass of ``networks.pointnet_maxpool``: the hidden layers
recomputed and differentiated (3× forward) at the B·C winning points (or at all B·N points when
there are no more points than channels, as in ``quick``), and the last layer's gathered rows.  ``dense-equiv`` is the same step counted as
plain autodiff would compute it (3× forward everywhere), the figure the project notes use (about
1.7 GFLOP per step of the paper network).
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


def _encoder_before():
    """``networks.PointNetEncoder`` as it was from 2026-12-13 to 2026-12-16 (sparse gradient only):
    ``nn.Dense`` hidden layers differentiated by autodiff at every point, then the last layer and
    the pool with a custom rule that sends the gradient to the winning point of each channel.
    The same parameters, values and gradients; patched into ``networks`` for the ``before`` row."""
    import flax.linen as nn

    from upright_jax import networks as N

    @jax.custom_vjp
    def drm(x, kernel, bias):
        return jax.nn.relu(N.max_product(x, kernel)[1] + bias)

    def fwd(x, kernel, bias):
        idx, top = N.max_product(x, kernel)
        top = top + bias
        return jax.nn.relu(top), (x, kernel, idx, top)

    def bwd(res, g):
        x, kernel, idx, top = res
        g = jnp.where(top > 0, g, 0.0)
        x_sel = jnp.take_along_axis(x, idx[..., None], axis=1)  # (B, C, I)
        b_idx = jnp.broadcast_to(jnp.arange(x.shape[0])[:, None], idx.shape)
        d_x = jnp.zeros_like(x).at[b_idx, idx].add(g[..., None] * kernel.T[None])
        return d_x, jnp.einsum("bci,bc->ic", x_sel, g), g.sum(0)

    drm.defvjp(fwd, bwd)

    class Encoder(nn.Module):
        features: tuple = (64, 128, 1024)
        sparse_grad: bool = True
        pool: str = "max"

        @nn.compact
        def __call__(self, points):
            x = points
            for f in self.features[:-1]:
                x = jax.nn.relu(nn.Dense(f)(x))
            k, b = N.DenseParams(self.features[-1], name=f"Dense_{len(self.features) - 1}")(x.shape[-1])
            return drm(x, k, b)

    return Encoder


def bench(name: str, overrides: list[str], updates: int, before: bool = False) -> dict:
    cfg = load_config(name, overrides)
    from upright_jax import networks as N

    current = N.PointNetEncoder
    if before:
        N.PointNetEncoder = _encoder_before()
    try:
        row = _bench(cfg, updates, before)
    finally:
        N.PointNetEncoder = current
    return {"config": name + (" (before)" if before else ""), "overrides": overrides, **row}


def _bench(cfg: dict, updates: int, before: bool = False) -> dict:
    tr = make_trainer(cfg, cache=False)  # fresh closures: the before rows patch networks
    env_params, init, update = tr.env_params, tr.init, tr.update
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(64, cfg["env"]["n_points"], 3)).astype(np.float32)
    pts /= np.linalg.norm(pts, axis=-1).max(axis=1, keepdims=True)[..., None]
    points, up = jnp.asarray(pts), jnp.tile(jnp.array([[0.0, 0.0, 1.0]]), (64, 1))
    state = init(jax.random.PRNGKey(0))
    compiled = jax.jit(update, donate_argnums=0).lower(state, points, up).compile()
    flops_step, dense_step = step_flops(cfg, before)
    state, m = compiled(state, points, up)
    jax.block_until_ready(state)
    times = []
    for _ in range(updates):
        t = time.perf_counter()
        state, m = compiled(state, points, up)
        jax.block_until_ready(state)
        times.append(time.perf_counter() - t)
    dt = float(np.median(times))
    steps = cfg["train"]["num_envs"] * env_params.t_max
    rate = steps / dt
    return {"batch": cfg["train"]["num_envs"], "n_points": cfg["env"]["n_points"],
            "t_max": env_params.t_max, "s_per_update": dt, "env_steps_per_s": rate,
            "gflop_per_step": flops_step / 1e9, "dense_gflop_per_step": dense_step / 1e9,
            "achieved_gflops": rate * flops_step / 1e9, "dense_equiv_gflops": rate * dense_step / 1e9}


def step_flops(cfg, before: bool = False):
    """(FLOPs of one training environment step as computed, the same with dense autodiff).
    ``before``: as ``_encoder_before`` computes it (the hidden layers' backward at every point)."""
    n = cfg["env"]["n_points"]
    widths = [3] + list(cfg["model"]["encoder"])
    layers = [2 * n * a * b for a, b in zip(widths[:-1], widths[1:])]  # forward, per cloud
    fc = [widths[-1]] + list(cfg["model"]["fc"])
    head = sum(2 * a * b for a, b in zip(fc[:-1], fc[1:])) + 2 * 4 * 2 * fc[-1] * cfg["model"]["lstm"]
    c = widths[-1]
    # the hidden layers' backward: now recomputed and differentiated (3× forward) at min(C, N)
    # points; before, differentiated (2× forward) at every point with their activations saved
    rows, times = (n, 2) if before else (min(c, n), 3)
    hidden = sum(2 * rows * a * b for a, b in zip(widths[:-2], widths[1:-1]))
    ours = sum(layers) + times * hidden + 3 * head + 4 * c * widths[-2]
    dense = 3 * (sum(layers) + head)
    return ours, dense


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--updates", type=int, default=5)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    peak = matmul_gflops()
    rows = [bench("paper", ["train.num_envs=4"], args.updates, before=True),
            bench("paper", ["train.num_envs=4"], args.updates),
            bench("paper", ["train.num_envs=16"], max(2, args.updates // 2)),
            bench("quick", [], args.updates, before=True),
            bench("quick", [], args.updates)]
    peak_after = matmul_gflops()
    peak = max(peak, peak_after)
    print(f"{datetime.date.today()}  {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"jax {jax.__version__} on {jax.devices()[0].platform}")
    print(f"XLA float32 matmul 2048x2048: {peak:.1f} GFLOP/s")
    print(f"{'setting':<17}{'batch':>6}{'points':>7}{'s/update':>10}{'env steps/s':>13}{'GFLOP/step':>12}"
          f"{'GFLOP/s':>9}{'of matmul':>10}{'dense-equiv GFLOP/s':>21}{'of matmul':>10}")
    for r in rows:
        print(f"{r['config']:<17}{r['batch']:>6}{r['n_points']:>7}{r['s_per_update']:>10.3f}{r['env_steps_per_s']:>13.1f}"
              f"{r['gflop_per_step']:>12.3f}{r['achieved_gflops']:>9.1f}{r['achieved_gflops'] / peak:>10.2f}"
              f"{r['dense_equiv_gflops']:>21.1f}{r['dense_equiv_gflops'] / peak:>10.2f}")
    print("reference: the authors' PyTorch release, same machine kind: 12.2 env steps/s at batch 4, 9.6 at batch 16")
    if args.json:
        from upright_jax.config import save_json_atomic

        save_json_atomic({"date": str(datetime.date.today()), "matmul_gflops": peak, "rows": rows,
                          "devices": [str(d) for d in jax.devices()]}, args.json)


if __name__ == "__main__":
    main()
