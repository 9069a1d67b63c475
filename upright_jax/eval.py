"""Evaluation: accuracy within 15°/10°/5°, mean and median error, per category, with the
do-nothing baseline and the greedy-oracle ceiling computed on the same rotated samples.

    python -m upright_jax.eval --checkpoint RUN_DIR [--split test] [--rotations hemisphere|sphere]
                               [--tta K] [--data SOURCE] [--json OUT]

The model is run through ``models.Model.orient``, as the orient tool runs it, whatever its kind.
Every sample ``i`` draws its rotation and its points from ``fold_in(PRNGKey(seed), i)``, so the
numbers do not depend on the batch size and the same seed gives the same numbers.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys

import jax
import jax.numpy as jnp
import numpy as np

from . import env as E
from .config import default_checkpoint
from .models import COARSE_MODES, Model, episode_start, from_config

THRESHOLDS = (15.0, 10.0, 5.0)


def draw_sample(key, pts, up, env_params: E.EnvParams, n_points: int):
    """One evaluation sample: ``n_points`` of the cloud's points and a rotation, from ``key``."""
    k_rot, k_pts = jax.random.split(key)
    idx = jax.random.choice(k_pts, pts.shape[0], (n_points,), replace=pts.shape[0] < n_points)
    return E.reset(k_rot, pts[idx], up, env_params)


def tta_resamples(key, pts: jax.Array, env_params: E.EnvParams, n_points: int, k: int) -> jax.Array:
    """(k, n_points, 3): ``k`` further independent draws of ``n_points`` of the cloud ``pts`` (M, 3),
    turned by the same rotation as ``draw_sample(key, ...)``'s sample (the orient tool's TTA: K
    samples of the same surface)."""
    k_rot, k_pts = jax.random.split(key)
    rot = E.sample_rotation(k_rot, env_params.rotations)

    def one(i):
        idx = jax.random.choice(jax.random.fold_in(k_pts, i), pts.shape[0], (n_points,),
                                replace=pts.shape[0] < n_points)
        return pts[idx] @ rot.T

    return jax.vmap(one)(jnp.arange(1, k + 1))


def make_batch_eval(model: Model, n_points: int | None = None, tta: int = 1, with_points: bool = False,
                    resample: bool = False, paper_oracle: bool = False):
    """A jitted ``(params, points (B, M, 3), up (B, 3), keys (B,)) -> dict of (B,) errors``.

    Each sample's rotation and points come from its key (``draw_sample``, under the rotations of
    ``model.env_params``; ``n_points``: default ``model.n_points``); the model orients it as the
    orient tool does (``model.orient``, with ``tta`` copies of the same points, from its first
    guess ``model.coarse``).
    ``resample``: copies 2…K are other draws of ``n_points`` from the stored cloud under the same
    rotation (``tta_resamples``), as the orient tool samples a mesh K times; copy 1 is the TTA-1
    sample.  (A direction classifier is blind to the copies' sign flips, so for it only
    ``resample`` makes TTA differ from TTA 1.)
    ``with_points``: also return the PCA baselines' errors (``pca_baselines``), the rotated clouds
    and the true up vectors (for host-side baselines such as ``stable_pose_up``).
    ``paper_oracle``: a model whose moves are not the paper's (±4° about x or y at every step) also
    gets ``oracle_4deg``, the greedy oracle of the paper's action set on the same samples (the eval
    command's and ``eval_suite``'s tables; training's validation does without it).
    """
    tta = max(1, int(tta))
    env_params = model.env_params
    paper = paper_oracle_params(env_params) if paper_oracle else None
    n_points = int(n_points or model.n_points)
    draw = functools.partial(draw_sample, env_params=env_params, n_points=n_points)

    @jax.jit
    def run(params, pts, up, keys):
        _, state = jax.vmap(draw)(keys, pts, up)
        copies = jnp.broadcast_to(state.points[:, None], (pts.shape[0], tta) + state.points.shape[1:])
        if resample and tta > 1:
            more = jax.vmap(lambda k_, p_: tta_resamples(k_, p_, env_params, n_points, tta - 1))(keys, pts)
            copies = jnp.concatenate([state.points[:, None], more], axis=1)
        o = model.orient(params, copies)
        pred, stack = o["up"], o["ups"]
        oracle = jax.vmap(E.rollout_oracle, in_axes=(0, None))(state, env_params).up_pred
        identity = jnp.broadcast_to(E.Z, state.up_true.shape)
        out = dict(agent=E.angle_deg(pred, state.up_true), identity=E.angle_deg(identity, state.up_true),
                   oracle=E.angle_deg(oracle, state.up_true),
                   # the share of the K predictions within 15° of the combined one (1 when K = 1)
                   agreement=(E.angle_deg(stack, pred[:, None]) <= 15.0).mean(-1),
                   check_deg=o["check_deg"].mean(-1))
        if paper is not None:
            out["oracle_4deg"] = E.angle_deg(jax.vmap(E.rollout_oracle, in_axes=(0, None))(state, paper).up_pred,
                                             state.up_true)
        if with_points:  # the classical baselines on the same samples, and the samples themselves
            for name, u in pca_baselines(state.points).items():
                out[name] = E.angle_deg(u, state.up_true)
            out.update(points=state.points, up_true=state.up_true)
        return out

    return run


def paper_oracle_params(env_params: E.EnvParams) -> E.EnvParams | None:
    """``env_params`` with the paper's moves (±4° about x or y at every step), or None when they are
    its moves already."""
    paper = E.with_moves(env_params, [4.0])
    moves = np.asarray(env_params.move_rotations)
    if env_params.step_moves is None and moves.shape == paper.move_rotations.shape and np.allclose(
            moves, paper.move_rotations):
        return None
    return paper


PCA_BASELINES = ("pca_least_more", "pca_least_fewer", "pca_greatest_more", "pca_greatest_fewer")


def pca_baselines(points: jax.Array) -> dict:
    """The classical guess: up along the principal axis of least (or greatest) spread, pointing
    to the side of the centroid that holds more (or fewer) of the points.  (B, N, 3) → four (B, 3)."""
    c = points - points.mean(axis=1, keepdims=True)
    _, v = jnp.linalg.eigh(jnp.einsum("bni,bnj->bij", c, c))
    out = {}
    for which, col in (("least", 0), ("greatest", 2)):
        a = v[:, :, col]
        more = jnp.sign((jnp.einsum("bni,bi->bn", c, a) > 0).mean(-1) - 0.5 + 1e-6)
        out[f"pca_{which}_more"] = a * more[:, None]
        out[f"pca_{which}_fewer"] = -a * more[:, None]
    return out


def stable_pose_up(points: np.ndarray) -> np.ndarray:
    """The up of the convex hull's most probable resting pose, in the spirit of Fu et al. 2008.

    The hull's faces are grouped into planar facets (trimesh); a facet is a stable base when the
    centre of mass (the cloud's centroid) projects inside it, and its probability is taken as the
    solid angle it subtends from the centre of mass (area × cos / distance², the share of random
    drops that end on it).  Up is the outward normal of the most probable base, negated.
    (N, 3) → (3,) unit vector."""
    import trimesh

    hull = trimesh.convex.convex_hull(np.asarray(points, np.float64))
    c = np.asarray(points, np.float64).mean(0)
    groups = [list(f) for f in hull.facets]
    grouped = set(i for g in groups for i in g)
    groups += [[i] for i in range(len(hull.faces)) if i not in grouped]
    best, best_score = np.array([0.0, 0.0, 1.0]), -1.0
    tri = hull.triangles
    for g in groups:
        n = hull.face_normals[g[0]]
        d = float((tri[g[0], 0] - c) @ n)  # distance from the centre of mass to the plane
        if d <= 1e-9:
            continue
        q = c + d * n  # the centre of mass dropped onto the plane
        bary = trimesh.triangles.points_to_barycentric(tri[g], np.repeat(q[None], len(g), 0))
        if not np.any(np.all(bary >= -1e-9, axis=1)):
            continue  # it would tip over
        score = float(hull.area_faces[g].sum()) / d**2
        if score > best_score:
            best, best_score = -n, score
    return best / np.linalg.norm(best)


def stable_pose_errors(points: np.ndarray, up_true: np.ndarray) -> np.ndarray:
    """(B,) degrees: the resting-pose baseline (``stable_pose_up``) on each of the samples ``points``
    (B, N, 3) that ``make_batch_eval(..., with_points=True)`` returns, against their true ups."""
    return np.array([float(np.degrees(np.arccos(np.clip(stable_pose_up(p) @ u, -1.0, 1.0))))
                     for p, u in zip(np.asarray(points), np.asarray(up_true))])


def evaluate_errors(run, params, points: np.ndarray, up: np.ndarray, seed: int = 0, batch: int = 64,
                    progress: bool = False) -> dict:
    """Every sample's outputs of ``run`` (from ``make_batch_eval``: the errors in degrees of the
    agent, doing nothing and the oracle), as arrays of length ``len(points)``."""
    n = points.shape[0]
    base = jax.random.PRNGKey(seed)
    keys = jax.vmap(lambda i: jax.random.fold_in(base, i))(jnp.arange(n))
    out = {}
    starts = range(0, n, batch)
    if progress:
        from tqdm import tqdm

        starts = tqdm(starts, desc="eval", unit="batch", dynamic_ncols=True)
    for s in starts:
        e = min(s + batch, n)
        pad = batch - (e - s)  # pad the last batch so one compiled shape serves all
        sl = np.concatenate([np.arange(s, e), np.full(pad, e - 1)])
        r = run(params, jnp.asarray(points[sl]), jnp.asarray(up[sl]), keys[sl])
        for k, v in r.items():
            out.setdefault(k, []).append(np.asarray(v)[: e - s])
    return {k: np.concatenate(v) for k, v in out.items()}


def summarize(err: np.ndarray) -> dict:
    err = np.asarray(err, np.float64)
    if err.size == 0:
        return {"acc15": float("nan"), "acc10": float("nan"), "acc5": float("nan"),
                "mean_err_deg": float("nan"), "median_err_deg": float("nan"), "n": 0}
    d = {f"acc{int(t)}": float((err <= t).mean()) for t in THRESHOLDS}
    d.update(mean_err_deg=float(err.mean()), median_err_deg=float(np.median(err)), n=int(err.size))
    return d


def report(errors: dict, category: np.ndarray, category_names) -> dict:
    """The ``--json`` layout: the agent's summary, per category, and the two baselines."""
    out = summarize(errors["agent"])
    out["per_category"] = {}
    for i, name in enumerate(category_names):
        m = category == i
        if m.any():
            out["per_category"][name] = {k: summarize(errors[k][m]) for k in ("agent", "identity", "oracle")}
    out["baselines"] = {"identity": summarize(errors["identity"]), "oracle": summarize(errors["oracle"])}
    if "oracle_4deg" in errors:  # the paper's 20 × 4° oracle, for a model with other moves
        out["baselines"]["oracle_4deg"] = summarize(errors["oracle_4deg"])
    return out


#: the table's name for each kind of model (``model.kind``)
KIND_LABELS = {"actor_critic": "agent", "direction": "classifier", "basenet": "BaseNet"}


def format_table(rep: dict, title: str = "", method: str = "agent") -> str:
    """The table ``python -m upright_jax.eval`` prints; ``method`` names the model's rows."""
    hdr = f"{'':<16}{'method':<20}{'<=15':>7}{'<=10':>7}{'<=5':>7}{'mean':>8}{'median':>8}{'n':>7}"
    lines = [title, hdr, "-" * len(hdr)] if title else [hdr, "-" * len(hdr)]

    def row(label, method, s):
        lines.append(f"{label:<16}{method:<20}{s['acc15']:>7.3f}{s['acc10']:>7.3f}{s['acc5']:>7.3f}"
                     f"{s['mean_err_deg']:>8.2f}{s['median_err_deg']:>8.2f}{s['n']:>7d}")

    for cat, d in rep["per_category"].items():
        row(cat, method, d["agent"])
    lines.append("-" * len(hdr))
    row("overall", "do nothing", rep["baselines"]["identity"])
    row("overall", method, {k: rep[k] for k in ("acc15", "acc10", "acc5", "mean_err_deg", "median_err_deg", "n")})
    row("overall", "oracle", rep["baselines"]["oracle"])
    for name, b in rep["baselines"].items():  # the classical ones, when evaluated (--baselines)
        if name not in ("identity", "oracle"):
            row("overall", "oracle (20 x 4 deg)" if name == "oracle_4deg" else name.replace("_", " "), b)
    return "\n".join(lines)


# ----------------------------------------------------------------------------- trajectories (figures)


def agent_trajectory(network, params, env_params: E.EnvParams, state: E.EnvState, coarse: bool | str = "none"):
    """The greedy agent's episode on a batch of drawn samples (``draw_sample``), frame by frame, for
    figures.

    The episode starts as the evaluation starts it with TTA 1 (``episode_start``); the greedy rollout (``a2c.rollout``) runs and its actions are
    replayed through ``env.step`` to recover every step's frame.  Returns ``(rots (T+1, B, 3, 3),
    errors (T+1, B) in degrees, turns (B,))``: index 0 is the start frame, ``turns`` the moves made
    before the stop."""
    from .a2c import rollout

    rot0 = episode_start(network, params, env_params, coarse, state.points)
    state = jax.vmap(E.init_state)(state.points, state.up_true)._replace(rot=rot0, up_pred=rot0[:, :, 2])
    obs = jax.vmap(E.observe)(state)
    _, traj, _ = rollout(network, params, env_params, jax.random.PRNGKey(0), obs, state, greedy=True)
    vstep = jax.vmap(E.step, in_axes=(0, 0, None))

    def body(s, action):
        s2 = vstep(s, action, env_params)[1]
        return s2, s2.rot

    _, rots = jax.lax.scan(body, state, traj.action)
    rots = jnp.concatenate([state.rot[None], rots])
    errors = E.angle_deg(rots[..., 2], state.up_true[None])
    turns = (traj.valid & (traj.action != env_params.stop_action)).sum(0)
    return rots, errors, turns


# ----------------------------------------------------------------------------- CLI


def load_model(checkpoint: str, which: str = "best", step: int | None = None):
    """``(config, network, env_params, params, folder)`` from a run directory or a checkpoint
    folder: its latest save, or the save of update ``step`` (``checkpoint.load``); the shipped
    model when ``checkpoint`` is empty.

    ``folder#k`` is member ``k`` of an ensemble, alone: its own config (the ensemble's with the
    member's layers and points), network and parameters (``assets/models/orient#1``).
    """
    from .a2c import make_trainer
    from .checkpoint import CheckpointError, load

    path, _, member = (checkpoint or default_checkpoint()).partition("#")
    config, trainer, params, d = load(path, which, step)
    if member:
        members = config["model"].get("members") or []
        if not member.isdigit() or int(member) >= len(members):
            raise CheckpointError(f"{path}#{member}: no member {member} there "
                                  f"({len(members)} members)" if members else f"{path}: not an ensemble")
        m = members[int(member)]
        config = json.loads(json.dumps(config))
        config["name"] = f"{config['name']}#{member}"
        config["model"].update({k: v for k, v in m.items() if k != "n_points"}, members=[])
        config["env"]["n_points"] = int(m["n_points"])
        trainer = make_trainer(config)
        params = {"params": params["params"][f"member_{member}"]}
    return config, trainer.network, trainer.env_params, params, d


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m upright_jax.eval", description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", default=None,
                   help="a training workdir or a checkpoint folder (default: the shipped assets/models/orient)")
    p.add_argument("--which", default="best", choices=["best", "latest"], help="which save of a workdir")
    p.add_argument("--split", default="test", choices=["train", "val", "test", "all"])
    p.add_argument("--data", default=None, help="dataset to test on (default: the one it trained on)")
    p.add_argument("--rotations", default=None, choices=list(E.ROTATION_SAMPLERS),
                   help="rotation sampler (default: the training config's)")
    p.add_argument("--tta", type=int, default=1, help="test-time augmentation: K spins about z")
    p.add_argument("--points", type=int, default=0,
                   help="points drawn per sample (default 0: as many as the model trained on); more than the "
                        "stored clouds hold repeats points")
    p.add_argument("--coarse", default=None, choices=list(COARSE_MODES),
                   help="start from the auxiliary up head's one-shot guess (head), or that guess snapped to "
                        "the nearest principal axis (snap), then let the agent refine it")
    p.add_argument("--baselines", action="store_true",
                   help="also the classical baselines on the same samples: the four PCA-axis variants and the "
                        "convex hull's most probable resting pose")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--max-samples", type=int, default=0, help="evaluate only the first M samples (0: all)")
    p.add_argument("--misses", action="store_true",
                   help="also list every sample more than 15° off: its error, category and shape name")
    p.add_argument("--json", default=None, help="write the results here as JSON")
    args = p.parse_args(argv)

    from .checkpoint import CheckpointError
    from .config import save_json_atomic
    from .data.dataset import DatasetError
    from .data.sources import get_dataset, load_mixture, make_pool, named_source

    try:
        config, network, env_params, params, ckpt_dir = load_model(args.checkpoint, args.which)
        if args.data:
            ds = get_dataset(named_source(config["data"], args.data)).select_split(args.split)
        else:  # what it trained on: every source of its mixture, this split of each
            ds = make_pool(*load_mixture(config["data"]), args.split).dataset
        if len(ds) == 0:
            raise DatasetError(f"{ds.source}: split {args.split!r} is empty")
        if args.max_samples:
            ds = ds.subset(np.arange(len(ds)) < args.max_samples)
        rotations = "none" if ds.prerotated else (args.rotations or config["env"]["rotations"])
        model = from_config(config, network, env_params, args.coarse).replace(rotations=rotations)
        if args.points < 0:
            raise ValueError(f"--points must be positive (0: the model's own), got {args.points}")
        run = make_batch_eval(model, n_points=args.points or None, tta=args.tta, with_points=args.baselines,
                              paper_oracle=True)
        errors = evaluate_errors(run, params, ds.points, ds.up, args.seed, args.batch, progress=True)
    except (CheckpointError, DatasetError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from .data.sources import mixture_entries

    trained_on = "+".join(e["label"] for e in mixture_entries(config["data"]))
    rep = report(errors, ds.category, ds.category_names)
    if args.baselines:
        for name in PCA_BASELINES:
            rep["baselines"][name] = summarize(errors[name])
        rep["baselines"]["stable_pose"] = summarize(stable_pose_errors(errors["points"], errors["up_true"]))
    rep.update(checkpoint=ckpt_dir, data=ds.source, split=args.split, rotations=rotations,
               tta=args.tta, n_points=int(args.points or model.n_points), coarse=model.coarse, seed=args.seed, trained_on=trained_on)
    title = (f"{ds.source} [{args.split}], rotations={rotations}, tta={args.tta}, points={rep['n_points']}, "
             f"model trained on {trained_on} ({config['name']})")
    print(format_table(rep, title, KIND_LABELS[config["model"]["kind"]]))
    if args.misses:
        e = errors["agent"]
        rep["misses"] = [{"err_deg": float(e[i]), "category": ds.category_names[ds.category[i]], "name": str(ds.name[i])}
                         for i in np.argsort(-e) if e[i] > 15.0]
        print(f"\n{len(rep['misses'])} of {len(e)} samples more than 15° off:")
        for m in rep["misses"]:
            print(f"  {m['err_deg']:6.1f}°  {m['category']:<20} {m['name']}")
    if args.json:
        save_json_atomic(rep, args.json)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
