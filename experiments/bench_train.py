"""Training throughput: environment steps per second of a whole A2C update (rollout + losses +
gradient + Adam), and the fraction of XLA's float32 matrix-product rate it achieves.

    python experiments/bench_train.py [--updates 5] [--json OUT]

Settings: the ``paper`` configuration (2048 points, PointNet 3→64→128→1024, 20 steps) at batch 4
and batch 16, and the ``quick`` configuration.  ``paper (before)`` is the batch-4 update with the
last layer's pool computed as before 2026-12-13 (XLA's argmax reduction over the whole product;
``_pool_before``), for a before/after on the same machine in the same run: this machine kind's
speed varies by up to 2× from hour to hour, so only figures from one run compare.  Environment steps = batch × t_max per update (every
step of every environment is computed; the update's cost does not depend on when episodes stop).
FLOPs per environment step are counted from the network's shapes (the per-point layers dominate;
XLA's cost analysis counts a ``lax.scan`` body once, so it cannot be used here): the forward pass
of every PointNet layer, the backward pass (2× forward) of all but the last, and the last layer's
sparse backward (``networks.dense_relu_maxpool``).  ``dense-equiv`` is the same step counted as
plain autodiff would compute it (3× forward everywhere), the figure the project notes use (about
1.7 GFLOP per step of the paper network).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import time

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


def _pool_before():
    """The last PointNet layer's forward rule as it was before 2026-12-13: the bias added to the
    whole (B, N, C) product, then XLA's ``argmax`` reduction over the points (same values and
    gradient, slower).  Patched into ``networks`` for the ``before`` rows of this benchmark only."""
    from upright_jax import networks as N

    @jax.custom_vjp
    def drm(x, kernel, bias):
        return jnp.max(jax.nn.relu(x @ kernel + bias), axis=1)

    def fwd(x, kernel, bias):
        pre = x @ kernel + bias
        idx = jnp.argmax(pre, axis=1)
        top = jnp.take_along_axis(pre, idx[:, None, :], axis=1)[:, 0]
        return jax.nn.relu(top), (x, kernel, idx, top)

    drm.defvjp(fwd, N._drm_bwd)
    return drm


def bench(name: str, overrides: list[str], updates: int, before: bool = False) -> dict:
    cfg = load_config(name, overrides)
    from upright_jax import networks as N

    current = N.dense_relu_maxpool
    if before:
        N.dense_relu_maxpool = _pool_before()
    try:
        row = _bench(cfg, updates)
    finally:
        N.dense_relu_maxpool = current
    return {"config": name + (" (before)" if before else ""), "overrides": overrides, **row}


def _bench(cfg: dict, updates: int) -> dict:
    tr = make_trainer(cfg, cache=False)  # fresh closures: the before rows patch networks
    env_params, init, update = tr.env_params, tr.init, tr.update
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(64, cfg["env"]["n_points"], 3)).astype(np.float32)
    pts /= np.linalg.norm(pts, axis=-1).max(axis=1, keepdims=True)[..., None]
    points, up = jnp.asarray(pts), jnp.tile(jnp.array([[0.0, 0.0, 1.0]]), (64, 1))
    state = init(jax.random.PRNGKey(0))
    compiled = jax.jit(update, donate_argnums=0).lower(state, points, up).compile()
    flops_step, dense_step = step_flops(cfg)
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


def step_flops(cfg):
    """(FLOPs of one training environment step as computed, the same with dense autodiff)."""
    n = cfg["env"]["n_points"]
    widths = [3] + list(cfg["model"]["encoder"])
    layers = [2 * n * a * b for a, b in zip(widths[:-1], widths[1:])]  # forward, per cloud
    fc = [widths[-1]] + list(cfg["model"]["fc"])
    head = sum(2 * a * b for a, b in zip(fc[:-1], fc[1:])) + 2 * 4 * 2 * fc[-1] * cfg["model"]["lstm"]
    ours = sum(layers) + 2 * sum(layers[:-1]) + 3 * head + 4 * widths[-1] * widths[-2]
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
