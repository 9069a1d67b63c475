"""The reach of an action space: the greedy oracle's accuracy, from the up vectors alone.

    python experiments/oracle_ceiling.py [--draws 20000] [--json OUT]

Also prints the do-nothing baseline under the same rotations.  Our actions turn the *observed*
cloud about its own x/y axes (R_{t+1} = R_t ΔR); the release's turn about the input frame's axes
(R_{t+1} = ΔR R_t), whose ceiling is printed beside for comparison.
"""

from __future__ import annotations

import argparse
import datetime
import os
import sys

sys.path[:0] = [os.path.dirname(os.path.dirname(os.path.abspath(__file__))), os.path.dirname(os.path.abspath(__file__))]

import jax
import jax.numpy as jnp
import numpy as np

from upright_jax import env as E

SETTINGS = [("hemisphere", (4.0,), 20), ("hemisphere", (4.0,), 30), ("hemisphere", (2.0, 4.0, 8.0), 20),
            ("hemisphere", (4.0, 16.0), 20), ("sphere", (4.0,), 20), ("sphere", (4.0,), 40),
            ("sphere", (2.0, 4.0, 8.0), 20), ("sphere", (4.0, 16.0), 20), ("sphere", (4.0, 16.0, 45.0), 20)]


def ceiling(sampler, steps, t_max, draws, seed=0, input_frame=False):
    p = E.make_params(steps, t_max, rotations=sampler)
    keys = jax.random.split(jax.random.PRNGKey(seed), draws)
    ut = jax.vmap(lambda k: E.sample_rotation(k, sampler)[:, 2])(keys)
    M = p.move_rotations

    def one(u_true):
        def body(R, _):
            cands = jnp.einsum("aij,jk->aik", M, R) if input_frame else jnp.einsum("ij,ajk->aik", R, M)
            errs = jnp.linalg.norm(u_true - cands[:, :, 2], axis=-1)
            b = jnp.argmin(errs)
            return jnp.where(errs[b] < jnp.linalg.norm(u_true - R[:, 2]), cands[b], R), None

        R, _ = jax.lax.scan(body, jnp.eye(3), None, length=t_max)
        return E.angle_deg(R[:, 2], u_true)

    err = np.asarray(jax.jit(jax.vmap(one))(ut))
    ident = np.asarray(E.angle_deg(ut, jnp.broadcast_to(E.Z, ut.shape)))
    return [float((err <= t).mean()) for t in (15, 10, 5)], [float((ident <= t).mean()) for t in (15, 10, 5)]


def main(argv=None):
    import paper_common as C

    ap = argparse.ArgumentParser()
    ap.add_argument("--draws", type=int, default=None, help="default 20000 (--smoke: 64)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--smoke", action="store_true", help=C.SMOKE_HELP + "; two of the settings")
    args = ap.parse_args(argv)
    settings = [SETTINGS[0], SETTINGS[4]] if args.smoke else SETTINGS
    args.draws = args.draws or (64 if args.smoke else 20000)
    if args.smoke and not args.json:
        args.json = os.path.join(C.smoke_out("oracle_ceiling"), "oracle_ceiling.json")
    print(f"{datetime.date.today()}, {args.draws} draws, greedy oracle within 15°/10°/5°")
    print(f"{'rotations':<11}{'steps':<16}{'t_max':>6}   {'observed-frame (ours)':<24}{'input-frame (release)':<24}{'do nothing':<20}")
    rows = []
    for sampler, steps, t in settings:
        ours, ident = ceiling(sampler, steps, t, args.draws)
        rel, _ = ceiling(sampler, steps, t, args.draws, input_frame=True)
        f = lambda a: " / ".join(f"{x:.3f}" for x in a)
        print(f"{sampler:<11}{str(list(steps)):<16}{t:>6}   {f(ours):<24}{f(rel):<24}{f(ident):<20}")
        rows.append(dict(rotations=sampler, steps=list(steps), t_max=t, ours=ours, release=rel, identity=ident))
    if args.json:
        from upright_jax.config import save_json_atomic

        save_json_atomic({"date": str(datetime.date.today()), "draws": args.draws, "rows": rows}, args.json)


if __name__ == "__main__":
    main()
