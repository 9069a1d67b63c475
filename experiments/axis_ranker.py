"""A hand-made first guess for issue 8: which of a cloud's six signed principal axes is up, chosen
by a small learned ranker over geometric features of each axis (tried, not shipped).

For each signed axis a of the cloud's principal frame (``axis_features``): the axis's rank by spread
and the spread ratios; where the centroid sits along a and the skew of the points along it; for a
slab of 2 %, 5 % and 10 % of the height at the bottom and at the top, the share of the points, the
area of their bounding box against the whole footprint, how far inside that box the centroid
projects (the resting stability of Fu et al. 2008, on a box), and their spread about the axis; and
an 8-bin profile along a (share of points, mean distance from the axis, width in both other axes).
A two-layer MLP scores each axis; a softmax over the six is trained (cross-entropy on the axis
nearest the true up, shapes whose nearest axis is over 20° off left out) on the train splits of
the shipped model's mixture: procedural complete and partial clouds, Sweet Home 3D and its
partial scans.  Tested on validation splits and on all of FlightGear (never trained on): the share
of samples whose chosen axis is within 15° of up, beside the best of the six axes (the ceiling of
any axis choice) and the first axis (no choice).

    python experiments/axis_ranker.py [--updates 3000] [--points 512] [--seed 0]

Features are rotation invariant, so no rotations are drawn; each train cloud is seen as a few
random subsets of its points with jitter.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

BINS = 8
CHUNK = 256  # clouds per call of batch_features


def axis_features(p: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(N, 3) cloud → ((6, F) features, (6, 3) the signed principal axes, ± the least to greatest)."""
    c = p - p.mean(0)
    c = c / (jnp.max(jnp.linalg.norm(c, axis=-1)) + 1e-9)
    w, v = jnp.linalg.eigh(c.T @ c / c.shape[0])  # ascending spread
    q = c @ v
    ev = w / (w.sum() + 1e-12)
    feats, axes = [], []
    for i in range(3):
        others = [j for j in range(3) if j != i]
        for s in (1.0, -1.0):
            h = s * q[:, i]
            lo, hi = h.min(), h.max()
            ext = hi - lo + 1e-9
            hn = (h - lo) / ext  # 0 at the bottom
            u = q[:, others]
            r = jnp.linalg.norm(u, axis=-1)
            rmax = r.max() + 1e-9
            umin, umax = u.min(0), u.max(0)
            full = jnp.prod(umax - umin) + 1e-9
            f = [jax.nn.one_hot(i, 3), ev,
                 jnp.stack([hn.mean(), jnp.median(hn), ((hn - hn.mean()) ** 3).mean() / (hn.std() ** 3 + 1e-9), ext])]
            for t in (0.02, 0.05, 0.1):
                for m in (hn < t, hn > 1 - t):
                    mw = m.astype(jnp.float32)
                    cnt = mw.sum() + 1e-9
                    big = 1e3 * (1 - mw)[:, None]
                    bmin, bmax = (u + big).min(0), (u - big).max(0)
                    area = jnp.where(cnt >= 1, jnp.prod(jnp.maximum(bmax - bmin, 0)) / full, 0.0)
                    inside = jnp.where(cnt >= 1, jnp.min(jnp.concatenate([-bmin, bmax])) / (jnp.max(umax - umin) + 1e-9), -1.0)
                    f.append(jnp.stack([cnt / p.shape[0], area, inside, (mw * r).sum() / cnt / rmax]))
            oh = jax.nn.one_hot(jnp.clip((hn * BINS).astype(jnp.int32), 0, BINS - 1), BINS)
            cnt = oh.sum(0)
            f += [cnt / p.shape[0], (oh * r[:, None]).sum(0) / (cnt + 1e-9) / rmax]
            big = 1e3 * (1 - oh)
            for k in range(2):
                width = (u[:, k:k + 1] - big).max(0) - (u[:, k:k + 1] + big).min(0)
                f.append(jnp.maximum(width, 0) / (umax[k] - umin[k] + 1e-9))
            feats.append(jnp.concatenate(f))
            axes.append(s * v[:, i])
    return jnp.stack(feats), jnp.stack(axes)


batch_features = jax.jit(jax.vmap(axis_features))


def features_of(points: np.ndarray, up: np.ndarray, rng, reps: int, n: int):
    F, A, U = [], [], []
    for _ in range(reps):
        idx = np.stack([rng.choice(points.shape[1], n, replace=points.shape[1] < n) for _ in range(len(points))])
        q = np.take_along_axis(points, idx[..., None], 1)
        q = (q + rng.normal(0, 0.005, q.shape)).astype(np.float32)
        for s in range(0, len(q), CHUNK):  # every chunk padded to CHUNK clouds: one compile, whatever the sizes
            chunk = q[s:s + CHUNK]
            f, a = batch_features(jnp.asarray(np.concatenate([chunk, np.repeat(chunk[-1:], CHUNK - len(chunk), 0)])))
            F.append(np.asarray(f)[:len(chunk)])
            A.append(np.asarray(a)[:len(chunk)])
        U.append(up)
    return np.concatenate(F), np.concatenate(A), np.concatenate(U)


def angles(A: np.ndarray, U: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.einsum("bki,bi->bk", A, U), -1, 1)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import paper_common as C

    ap.add_argument("--updates", type=int, default=None, help="default 3000 (--smoke: 5)")
    ap.add_argument("--points", type=int, default=None, help="default 512 (--smoke: 64)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="OUT.md, OUT.json (default results/axis_ranker; --smoke: a temporary folder)")
    ap.add_argument("--smoke", action="store_true",
                    help=C.SMOKE_HELP + "; every collection replaced by the tiny library (complete or partial clouds)")
    args = ap.parse_args(argv)
    args.updates = args.updates or (5 if args.smoke else 3000)
    args.points = args.points or (64 if args.smoke else 512)
    args.out = args.out or (os.path.join(C.smoke_out("axis_ranker"), "axis_ranker") if args.smoke
                            else os.path.join(REPO, "results", "axis_ranker"))

    import flax.linen as nn
    import optax

    from upright_jax.config import save_json_atomic
    from upright_jax.data.dataset import atomic_write
    from upright_jax.data.sources import get_dataset

    t0 = time.time()
    rng = np.random.default_rng(args.seed)
    lib = {"n_shapes": 4000, "stored_points": 1024, "library_seed": 0}
    real = {"sh3d": "sh3d", "sh3d_partial": "sh3d_partial", "flightgear": "flightgear"}
    if args.smoke:  # no real data: the tiny library stands in for every collection
        real = {"sh3d": C.smoke_data(), "sh3d_partial": C.smoke_data("partial"), "flightgear": C.smoke_data()}
        from upright_jax.config import load_config

        lib = {k: v for k, v in load_config("tiny")["data"].items() if k in lib}
    sets = {"procedural": get_dataset({"source": "procedural", "scan": "complete", **lib}, progress=False),
            "procedural_partial": get_dataset({"source": "procedural", "scan": "partial", **lib}, progress=False),
            **{k: get_dataset({"source": v, **lib}) for k, v in real.items()}}
    reps = {"procedural": 1, "procedural_partial": 1, "sh3d": 4, "sh3d_partial": 1}  # SH3D: 650 shapes, seen 4×
    train = [features_of(sets[k].points[sets[k].split == 0], sets[k].up[sets[k].split == 0], rng, r, args.points)
             for k, r in reps.items()]
    tests = {f"{k}:val": (sets[k].split == 1) for k in ("procedural", "procedural_partial", "sh3d", "sh3d_partial")}
    tests["flightgear:all"] = np.ones(len(sets["flightgear"]), bool)
    test_f = {k: features_of(sets[k.split(":")[0]].points[m], sets[k.split(":")[0]].up[m], rng, 1, args.points)
              for k, m in tests.items()}
    F = np.concatenate([x[0] for x in train])
    A = np.concatenate([x[1] for x in train])
    U = np.concatenate([x[2] for x in train])
    flat = F.reshape(-1, F.shape[-1])
    mu, sd = flat.mean(0), flat.std(0) + 1e-6
    err = angles(A, U)
    label, weight = err.argmin(1), (err.min(1) < 20).astype(np.float32)
    print(f"features of {len(F)} train clouds in {time.time() - t0:.0f} s", flush=True)

    class Ranker(nn.Module):
        @nn.compact
        def __call__(self, x):
            for width in (128, 128):
                x = nn.relu(nn.Dense(width)(x))
            return nn.Dense(1)(x)[..., 0]

    model = Ranker()
    params = model.init(jax.random.PRNGKey(args.seed), jnp.zeros((1, 6, F.shape[-1])))
    opt = optax.adamw(1e-3, weight_decay=1e-4)
    opt_state = opt.init(params)
    Fn, lab, wt = jnp.asarray((F - mu) / sd), jnp.asarray(label), jnp.asarray(weight)

    @jax.jit
    def update(params, opt_state, key):
        idx = jax.random.randint(key, (256,), 0, Fn.shape[0])

        def loss(p):
            ce = optax.softmax_cross_entropy_with_integer_labels(model.apply(p, Fn[idx]), lab[idx])
            return (ce * wt[idx]).sum() / jnp.maximum(wt[idx].sum(), 1.0)

        value, grads = jax.value_and_grad(loss)(params)
        updates, opt_state = opt.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, value

    key = jax.random.PRNGKey(args.seed + 1)
    for _ in range(args.updates):
        key, k = jax.random.split(key)
        params, opt_state, value = update(params, opt_state, k)
    results = {}
    for name, (f, a, u) in test_f.items():
        e = angles(a, u)
        pick = e[np.arange(len(e)), np.asarray(model.apply(params, jnp.asarray((f - mu) / sd))).argmax(1)]
        results[name] = {"n": len(e), "ranker_acc15": float((pick <= 15).mean()),
                         "best_axis_acc15": float((e.min(1) <= 15).mean()),
                         "first_axis_acc15": float((e[:, 0] <= 15).mean())}
        r = results[name]
        print(f"{name:22s} n={r['n']:4d}  ranker {r['ranker_acc15']:.3f}  best axis {r['best_axis_acc15']:.3f}  "
              f"first axis {r['first_axis_acc15']:.3f}", flush=True)
    lines = [f"{time.strftime('%Y-%m-%d')} {os.uname().machine} {os.cpu_count()} CPUs; trained on the train splits of "
             "procedural (complete, partial), sh3d, sh3d_partial; "
             f"{args.updates} updates, {args.points} points, seed {args.seed}; within 15° of the true up"
             + (" (**--smoke**: every collection is the tiny procedural library)" if args.smoke else ""), "",
             "| tested on | n | ranker's axis | best of the six axes (ceiling) | least-spread axis, + (no choice) |",
             "|---|---|---|---|---|"]
    lines += [f"| {k} | {r['n']} | **{r['ranker_acc15']:.3f}** | {r['best_axis_acc15']:.3f} | {r['first_axis_acc15']:.3f} |"
              for k, r in results.items()]
    lines += ["", f"`python experiments/axis_ranker.py --updates {args.updates} --points {args.points} --seed {args.seed}`"
              f" ({time.time() - t0:.0f} s)"]
    os.makedirs(os.path.dirname(args.out), exist_ok=True)

    def write(tmp):
        with open(tmp, "w") as fh:
            fh.write("\n".join(lines) + "\n")

    atomic_write(args.out + ".md", write)
    save_json_atomic({"args": vars(args), "results": results}, args.out + ".json")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
