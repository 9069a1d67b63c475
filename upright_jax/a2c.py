"""Advantage actor-critic (the paper's Algorithm 1), with optional imitation of the greedy oracle.

``make_trainer(config)`` returns pure functions in the PureJaxRL style: ``init(key)``
gives a ``TrainState`` and ``update(state, points, up)`` performs one whole update — sampling a
batch of shapes and rotations, the rollout of ``t_max`` steps (``lax.scan`` over time of
``vmap``-ped environments), the n-step returns, the losses, the gradient and the optimiser step —
as one compiled function.  Metrics leave it as arrays.

The supervised BaseNet (``make_supervised_trainer``) and the direction classifier
(``make_direction_trainer``) have the same interface.
"""

from __future__ import annotations

import copy
import json
from typing import Any, NamedTuple

import chex
import jax
import jax.numpy as jnp
import numpy as np
import optax

from . import env as E
from .encode_once import DirectionActorCritic, VNActorCritic
from .networks import (SIGN_VECTORS, ActorCritic, BaseNet, DirectionEnsemble, DirectionNet, decode_direction,
                       direction_grid)


class TrainState(NamedTuple):
    params: Any
    opt_state: Any
    step: jax.Array  # () int32, updates done
    key: jax.Array  # PRNG key for the next update


class Trainer(NamedTuple):
    """What ``make_trainer`` builds.  ``update`` and ``pretrain`` map ``(TrainState, points, up)`` to
    ``(TrainState, metrics)``; the first ``pretrain_updates`` updates of a run use ``pretrain``."""

    network: Any
    env_params: E.EnvParams
    optimizer: optax.GradientTransformation
    # jitted: run eagerly, the network's initialisation would compile every primitive on its own
    # (17.7 s of a 47 s tiny training run in the test suite, 2026-12-13)
    init: Any
    update: Any
    pretrain: Any = None
    pretrain_updates: int = 0


class Transition(NamedTuple):
    logits: jax.Array  # (B, A)
    value: jax.Array  # (B,)
    action: jax.Array  # (B,)
    oracle: jax.Array  # (B,) the greedy oracle's action at this state
    oracle_p: jax.Array  # (B, A) the imitation target (E.oracle_targets; one-hot of oracle at tau 0)
    reward: jax.Array  # (B,)
    valid: jax.Array  # (B,) the step belongs to a live episode
    stopped: jax.Array  # (B,) this step was a stop
    up: jax.Array  # (B, 3) the auxiliary head's up estimate in the observed frame
    up_target: jax.Array  # (B, 3) the true up in the observed frame, R_tᵀ u_true


def _nested(a) -> tuple:
    """An array as nested tuples of floats (a hashable module field)."""
    a = np.asarray(a, np.float64)
    return tuple(_nested(x) for x in a) if a.ndim > 1 else tuple(float(x) for x in a)


def make_network(model_cfg: dict, num_actions: int, moves=None):
    """The network (``networks``, ``encode_once``) of ``model_cfg`` (``configs/base.py``'s ``model``).
    ``moves`` (A-1, 3, 3): the action set's rotations, which the direction agent
    (``encoder_type = "direction"``) reads."""
    kind = model_cfg["kind"]
    if float(model_cfg.get("dropout", 0.0)) > 0 and kind != "direction":
        raise ValueError(f"model.dropout is for the direction classifier (model.kind = 'direction'), not {kind!r}")
    common = dict(encoder=tuple(model_cfg["encoder"]), fc=tuple(model_cfg["fc"]), norm=model_cfg["norm"],
                  sparse_grad=bool(model_cfg.get("sparse_grad", True)))
    common["local_scales"] = tuple(float(x) for x in model_cfg.get("local_scales") or ())
    common["edge"] = tuple(int(x) for x in model_cfg.get("edge") or ())
    common["edge_k"] = int(model_cfg.get("edge_k", 16))
    encoder_type = model_cfg.get("encoder_type", "pointnet")
    if encoder_type not in ("pointnet", "vn", "frame", "direction"):
        raise ValueError(f"unknown model.encoder_type {encoder_type!r}; expected 'pointnet', 'vn', 'frame' "
                         "or 'direction'")
    if encoder_type == "direction":
        if kind != "actor_critic":
            raise ValueError(f"model.encoder_type = 'direction' is for the agent (model.kind = 'actor_critic'), "
                             f"not {kind!r}")
        if moves is None:
            raise ValueError("model.encoder_type = 'direction' reads the action set: make_network needs moves")
        if common["edge"]:
            raise ValueError("model.encoder_type = 'direction' has no EdgeConv (model.edge must be [])")
        return DirectionActorCritic(num_actions=num_actions, moves=_nested(moves), encoder=common["encoder"],
                                    fc=common["fc"], head_fc=tuple(model_cfg.get("head_fc", (128,))),
                                    lstm=int(model_cfg["lstm"]), norm=common["norm"],
                                    pool=model_cfg.get("pool", "max_mean"), local_scales=common["local_scales"],
                                    directions=int(model_cfg.get("directions", 3)))
    if encoder_type in ("vn", "frame"):
        if kind != "actor_critic":
            raise ValueError(f"model.encoder_type = {encoder_type!r} is for the agent (model.kind = 'actor_critic'), "
                             f"not {kind!r}")
        if common["edge"]:
            raise ValueError(f"model.encoder_type = {encoder_type!r} has no EdgeConv (model.edge must be [])")
        return VNActorCritic(num_actions=num_actions, encoder=common["encoder"], fc=common["fc"],
                             lstm=int(model_cfg["lstm"]), norm=common["norm"],
                             axis_head=bool(model_cfg.get("axis_head", False)),
                             local_scales=common["local_scales"], pool=model_cfg.get("vn_pool", "max"),
                             encoder_type=encoder_type, frame_vectors=int(model_cfg.get("frame_vectors", 32)))
    if kind == "actor_critic":
        return ActorCritic(num_actions=num_actions, lstm=int(model_cfg["lstm"]),
                           remat=bool(model_cfg.get("remat", False)),
                           axis_head=bool(model_cfg.get("axis_head", False)), **common)
    if kind == "basenet":
        return BaseNet(**common)
    if kind == "direction" and model_cfg.get("members"):
        members = model_cfg["members"]
        nets = tuple(make_network({**model_cfg, "local_scales": [], "edge": [], **{k: v for k, v in m.items() if k != "n_points"}, "members": []},
                                  num_actions) for m in members)
        return DirectionEnsemble(members=nets, n_points=tuple(int(m["n_points"]) for m in members))
    if kind == "direction":
        return DirectionNet(num_directions=len(direction_grid(model_cfg.get("directions", 3))),
                            pool=model_cfg.get("pool", "max"), dropout=float(model_cfg.get("dropout", 0.0)), **common)
    raise ValueError(f"unknown model.kind {kind!r}; expected 'actor_critic', 'basenet' or 'direction'")


def env_params_from(config: dict) -> E.EnvParams:
    return E.params_from_env_config(config["env"])


def make_optimizer(tc: dict) -> optax.GradientTransformation:
    lr = tc["lr"]
    if tc["lr_schedule"] == "constant":
        sched = lr
    elif tc["lr_schedule"] == "step":
        sched = optax.exponential_decay(lr, tc["lr_decay_every"], tc["lr_decay_factor"], staircase=True)
    elif tc["lr_schedule"] == "cosine":
        sched = optax.cosine_decay_schedule(lr, max(1, tc["num_updates"]), alpha=0.05)
    else:
        raise ValueError(f"unknown train.lr_schedule {tc['lr_schedule']!r}; expected constant, step or cosine")
    parts = []
    if tc["grad_clip"] and tc["grad_clip"] > 0:
        parts.append(optax.clip_by_global_norm(tc["grad_clip"]))
    if tc["weight_decay"] and tc["weight_decay"] > 0:
        parts.append(optax.adamw(sched, weight_decay=tc["weight_decay"]))
    else:
        parts.append(optax.adam(sched))
    return optax.chain(*parts)


def sample_batch(key: chex.PRNGKey, points: jax.Array, up: jax.Array, batch: int, n_points: int,
                 weights: jax.Array | None = None, augment: dict | None = None):
    """Draw ``batch`` shapes and ``n_points`` of each stored cloud's points, on the device.

    ``weights`` (S,): the probability of each shape (a mixture's, ``sources.Pool.weights``);
    None draws uniformly.  ``augment`` (the config's ``augment`` section) perturbs the drawn clouds
    (``augment_clouds``); None or all zeros leaves them as stored."""
    chex.assert_rank(points, 3)
    k1, k2 = jax.random.split(key)  # as before augmentation existed: old runs draw the same batches
    k3 = jax.random.fold_in(key, 1)
    if weights is None:
        idx = jax.random.randint(k1, (batch,), 0, points.shape[0])
    else:
        chex.assert_shape(weights, (points.shape[0],))
        idx = jax.random.choice(k1, points.shape[0], (batch,), p=weights)
    aug = augment or {}
    uneven = aug.get("density", 0.0) > 0 or aug.get("cutout", 0.0) > 0
    pidx = draw_point_indices(k2, points[idx] if uneven else points.shape[1],
                              n_points, aug.get("density", 0.0), batch, aug.get("cutout", 0.0))
    pts, u = points[idx[:, None], pidx], up[idx]
    if aug.get("compose", 0.0) > 0:  # its own key: the other draws are as before it existed
        pts, u = compose_clouds(jax.random.fold_in(key, 2), pts, u, aug["compose"])
    if any(aug.get(k, 0.0) > 0 for k in AUGMENTATIONS):
        pts, u = augment_clouds(k3, pts, u, aug)
    return pts, u


AUGMENTATIONS = ("noise_std", "scale", "density")  # cutout acts in draw_point_indices only, compose in compose_clouds

#: compose_clouds: the partner's scale (its unit radius times U[lo, hi]), beside and on top
COMPOSE_SCALE_BESIDE, COMPOSE_SCALE_ON_TOP = (0.35, 1.0), (0.2, 0.6)
#: compose_clouds: the share of the points the partner gets, U[lo, hi]; the gap beside, U[0, hi] unit radii
COMPOSE_SHARE, COMPOSE_GAP = (0.25, 0.5), 0.1
#: compose_clouds: the probability that a composed partner stands on top of the shape (else beside it),
#: centred over the shape's points within COMPOSE_CREST (unit radii) of its highest
COMPOSE_ON_TOP, COMPOSE_CREST = 0.25, 0.05


def compose_clouds(key: chex.PRNGKey, pts: jax.Array, up: jax.Array, prob: float):
    """Scenes of two upright shapes (``augment.compose``): with probability ``prob`` a drawn cloud
    (B, N, 3) shares its points with the next cloud of the batch (its partner).  Both are stood
    upright (their up at +z); the partner is turned about the vertical, scaled, and set on the same
    floor beside the shape (a gap of U[0, ``COMPOSE_GAP``] between them along a random horizontal
    direction) or, one time in ``1 / COMPOSE_ON_TOP``, on its top, over the centroid of its highest
    points.  The scene keeps the shape's first points and puts the partner's in the rest (a share
    of ``COMPOSE_SHARE``; the drawn points are in random order), is turned back into the shape's
    frame (its up is the shape's) and re-centred and scaled to unit radius.  Whatever stands on one
    floor stands upright together, so each scene is an upright shape no collection has, made of
    parts of shapes that do: the up must be read from what rests on what, not from which shape it
    is.  (Not kept for the shipped model: ``configs/orient_compose.py``.)"""
    chex.assert_rank(pts, 3)
    b, n, _ = pts.shape
    k_on, k_yaw, k_sb, k_st, k_dir, k_gap, k_share, k_top = jax.random.split(key, 8)
    R = jax.vmap(lambda u: E.turn_toward(u, E.Z, 1.0))(up)  # R u = ẑ
    upright = jnp.einsum("bnj,bij->bni", pts, R)  # rows P Rᵀ
    partner = jnp.roll(upright, -1, axis=0)
    yaw = jax.vmap(lambda a: E.axis_angle(E.Z, a))(jax.random.uniform(k_yaw, (b,), maxval=2 * jnp.pi))
    partner = jnp.einsum("bnj,bij->bni", partner, yaw)
    on_top = jax.random.uniform(k_top, (b,)) < COMPOSE_ON_TOP
    s = jnp.where(on_top, jax.random.uniform(k_st, (b,), minval=COMPOSE_SCALE_ON_TOP[0], maxval=COMPOSE_SCALE_ON_TOP[1]),
                  jax.random.uniform(k_sb, (b,), minval=COMPOSE_SCALE_BESIDE[0], maxval=COMPOSE_SCALE_BESIDE[1]))
    partner = partner * s[:, None, None]
    phi = jax.random.uniform(k_dir, (b,), maxval=2 * jnp.pi)
    d = jnp.stack([jnp.cos(phi), jnp.sin(phi), jnp.zeros_like(phi)], -1)  # (B, 3) horizontal
    reach = jnp.einsum("bni,bi->bn", upright, d).max(1) + jnp.einsum("bni,bi->bn", partner, -d).max(1)
    beside = d * (reach + jax.random.uniform(k_gap, (b,), maxval=COMPOSE_GAP))[:, None]
    beside = beside.at[:, 2].set(upright[..., 2].min(1) - partner[..., 2].min(1))  # one floor
    zmax = upright[..., 2].max(1)
    crest = (upright[..., 2] >= zmax[:, None] - COMPOSE_CREST)[..., None]  # the shape's top points
    centre = (upright * crest).sum(1) / crest.sum(1)
    top = jnp.stack([centre[:, 0] - partner[..., 0].mean(1), centre[:, 1] - partner[..., 1].mean(1),
                     zmax - partner[..., 2].min(1)], -1)
    partner = partner + jnp.where(on_top[:, None], top, beside)[:, None, :]
    keep = jnp.round(n * (1.0 - jax.random.uniform(k_share, (b,), minval=COMPOSE_SHARE[0], maxval=COMPOSE_SHARE[1])))
    scene = jnp.where((jnp.arange(n)[None, :] < keep[:, None])[..., None], upright, partner)
    scene = scene - scene.mean(1, keepdims=True)
    scene = scene / jnp.max(jnp.linalg.norm(scene, axis=-1), axis=1)[:, None, None]
    scene = jnp.einsum("bni,bij->bnj", scene, R)  # back into the shape's frame: rows S R
    on = jax.random.uniform(k_on, (b,)) < prob
    return jnp.where(on[:, None, None], scene, pts), up


def draw_point_indices(key: chex.PRNGKey, clouds, n_points: int, density: float = 0.0, batch: int = 1,
                       cutout: float = 0.0):
    """(batch, n_points) indices into stored clouds.  ``density`` and ``cutout`` 0: uniform with
    replacement (``clouds`` may be just the number of stored points).  Otherwise a draw without
    replacement from the (batch, M, 3) stored ``clouds``: ``density`` > 0, uneven density, with
    weights ``exp(k p·d)`` for a random direction ``d`` and ``k ~ U[0, density]`` per cloud;
    ``cutout`` > 0, a missing part, the points within a radius ``r ~ U[0, cutout]`` (in unit radii)
    of a random stored point come last (a hole, as a scan or an open mesh leaves one: they are drawn
    only when fewer than ``n_points`` remain)."""
    if density <= 0 and cutout <= 0:
        m = clouds if isinstance(clouds, int) else clouds.shape[1]
        return jax.random.randint(key, (batch, n_points), 0, m)
    kd, kw, kg = jax.random.split(key, 3)  # as before cutout existed: old runs draw the same points
    kc, kr = jax.random.split(jax.random.fold_in(key, 2))
    b, m = clouds.shape[0], clouds.shape[1]
    d = jax.random.normal(kd, (b, 3))
    d = d / jnp.linalg.norm(d, axis=-1, keepdims=True)
    strength = jax.random.uniform(kw, (b, 1), maxval=max(density, 0.0))
    logits = strength * jnp.einsum("bmi,bi->bm", clouds, d)
    if cutout > 0:
        centre = clouds[jnp.arange(b), jax.random.randint(kc, (b,), 0, m)]
        radius = jax.random.uniform(kr, (b, 1), maxval=cutout)
        hole = jnp.linalg.norm(clouds - centre[:, None], axis=-1) < radius
        logits = logits - 1e4 * hole
    return jax.lax.top_k(logits + jax.random.gumbel(kg, logits.shape), n_points)[1]


def augment_clouds(key: chex.PRNGKey, pts: jax.Array, up: jax.Array, aug: dict):
    """Noise and per-axis scaling of a batch of clouds (B, N, 3), then re-centred and scaled to unit
    radius as the stored clouds are.  Scaling by ``S`` maps the ground plane's normal ``u`` to
    ``S⁻¹ u`` (normalised), so the up vectors stay true."""
    kn, ks = jax.random.split(key)
    if aug.get("scale", 0.0) > 0:
        s = jnp.exp(jax.random.uniform(ks, (pts.shape[0], 1, 3), minval=-aug["scale"], maxval=aug["scale"]))
        pts = pts * s
        up = up / s[:, 0]
        up = up / jnp.linalg.norm(up, axis=-1, keepdims=True)
    if aug.get("noise_std", 0.0) > 0:
        pts = pts + aug["noise_std"] * jax.random.normal(kn, pts.shape)
    pts = pts - pts.mean(axis=1, keepdims=True)
    pts = pts / jnp.max(jnp.linalg.norm(pts, axis=-1), axis=1)[:, None, None]
    return pts, up


def reset_batch(key: chex.PRNGKey, pts: jax.Array, up: jax.Array, env_params: E.EnvParams):
    keys = jax.random.split(key, pts.shape[0])
    return jax.vmap(E.reset, in_axes=(0, 0, 0, None))(keys, pts, up, env_params)


def rollout(network, params, env_params: E.EnvParams, key: chex.PRNGKey, obs, state: E.EnvState,
            greedy: bool = False, behaviour_mix: jax.Array | float = 0.0, soft_tau: float = 0.0, feats=None):
    """Run the policy for ``t_max`` steps on a batch.  Returns ``(final_state, transitions, last_value)``.
    ``soft_tau`` (degrees) sets the imitation targets recorded with each step (E.oracle_targets).
    ``feats``: an encode-once network's encoding of ``state.points``, when the caller has it."""
    batch = obs.shape[0]
    carry = network.initial_carry(batch)
    vstep = jax.vmap(E.step, in_axes=(0, 0, None))
    voracle = jax.vmap(E.oracle_action, in_axes=(0, None))
    vtargets = jax.vmap(E.oracle_targets, in_axes=(0, None, None))

    policy = encode_once_policy(network, params, state, feats)  # None: the network runs on the observed cloud

    def body(c, k):
        lstm, s, o = c
        if policy is None:
            lstm, logits, value, up = network.apply(params, lstm, o)
        else:
            lstm, logits, value, up = policy(lstm, s)
        ka, km = jax.random.split(k)
        if greedy:
            action = jnp.argmax(logits, axis=-1).astype(jnp.int32)
        else:
            action = jax.random.categorical(ka, jax.lax.stop_gradient(logits)).astype(jnp.int32)
        oracle, oracle_p = voracle(s, env_params), vtargets(s, env_params, soft_tau)
        use_oracle = jax.random.uniform(km, (batch,)) < behaviour_mix
        action = jnp.where(use_oracle, oracle, action)
        o2, s2, reward, _, info = vstep(s, action, env_params)
        stopped = info.valid & (action == env_params.stop_action)
        up_target = jnp.einsum("bji,bj->bi", s.rot, s.up_true)
        return (lstm, s2, o2), Transition(logits, value, action, oracle, oracle_p, reward, info.valid,
                                          stopped, up, up_target)

    keys = jax.random.split(key, env_params.t_max)
    (lstm, final, last_obs), traj = jax.lax.scan(body, (carry, state, obs), keys)
    if policy is None:
        _, _, last_value, _ = network.apply(params, lstm, last_obs)
    else:
        _, _, last_value, _ = policy(lstm, final)
    return final, traj, last_value


def encode_once_policy(network, params, state: E.EnvState, feats=None):
    """For an encode-once network (``network.encode_once``: ``encode_once.VNActorCritic``,
    ``encode_once.DirectionActorCritic``): the features of the batch's input clouds ``state.points``
    (B, N, 3), computed here once (or ``feats``, computed by the caller), and
    ``policy(lstm, s) -> (lstm, logits, value, up)`` that turns them by each state's rotation
    ``s.rot`` (the observed cloud is ``P R``) instead of encoding the observed cloud; the gradient
    reaches the encoder through this one encoding.  None for any other network."""
    if not getattr(network, "encode_once", False):
        return None
    if feats is None:
        feats = network.apply(params, state.points, method="encode")
    return lambda lstm, s: network.apply(params, lstm, feats, s.rot, method="step")


def n_step_returns(traj: Transition, last_value: jax.Array, gamma: float) -> jax.Array:
    """R_t = r_t + γ R_{t+1}; R after a stop is 0, after t_max it is the critic's V(s_T)."""

    def body(R, x):
        reward, stopped = x
        R = reward + gamma * jnp.where(stopped, 0.0, R)
        return R, R

    _, returns = jax.lax.scan(body, jax.lax.stop_gradient(last_value), (traj.reward, traj.stopped),
                              reverse=True)
    return returns


def imitation_weight(oc: dict, step: jax.Array) -> jax.Array:
    w0, w1, n = oc["imitation_coef"], oc["imitation_final"], oc["imitation_decay_updates"]
    if n <= 0:
        return jnp.asarray(w0, jnp.float32)
    frac = jnp.clip(step.astype(jnp.float32) / n, 0.0, 1.0)
    return jnp.asarray(w0 + (w1 - w0) * frac, jnp.float32)


def a2c_losses(traj: Transition, returns: jax.Array, tc: dict):
    """Policy-gradient, value, entropy and imitation terms, each averaged over the valid steps."""
    mask = traj.valid.astype(jnp.float32)
    n = jnp.maximum(mask.sum(), 1.0)
    logp = jax.nn.log_softmax(traj.logits)
    logp_a = jnp.take_along_axis(logp, traj.action[..., None], axis=-1)[..., 0]
    adv = jax.lax.stop_gradient(returns - traj.value)
    policy = -(mask * logp_a * adv).sum() / n
    value = (mask * 0.5 * (returns - traj.value) ** 2).sum() / n
    entropy = (mask * -(jnp.exp(logp) * logp).sum(-1)).sum() / n
    imitation = -(mask * (traj.oracle_p * logp).sum(-1)).sum() / n
    agree = (mask * (jnp.argmax(traj.logits, -1) == traj.oracle)).sum() / n
    up_err = (mask * jnp.linalg.norm(traj.up - traj.up_target, axis=-1)).sum() / n
    return dict(policy=policy, value=value, entropy=entropy, imitation=imitation, oracle_agree=agree,
                aux_up=up_err)


def make_sgd_update(loss_fn, optimizer, batch: int, n_points: int, axis_name: str | None = None,
                    augment: dict | None = None):
    """One optimiser step of ``loss_fn(params, key, points, up, step) -> (loss, metrics)`` on a
    batch of ``batch`` shapes drawn on the device (``weights``: each shape's probability, or None
    for uniform).  Under ``axis_name`` every device draws its own batch and the gradients and
    metrics are averaged across devices (data parallel)."""

    def update(ts: TrainState, points: jax.Array, up: jax.Array, weights: jax.Array | None = None):
        key, k_batch, k_loss = jax.random.split(ts.key, 3)
        if axis_name is not None:  # a different batch on every device
            k_batch = jax.random.fold_in(k_batch, jax.lax.axis_index(axis_name))
            k_loss = jax.random.fold_in(k_loss, jax.lax.axis_index(axis_name))
        pts, u = sample_batch(k_batch, points, up, batch, n_points, weights, augment)
        grads, metrics = jax.grad(loss_fn, has_aux=True)(ts.params, k_loss, pts, u, ts.step)
        if axis_name is not None:
            grads = jax.lax.pmean(grads, axis_name)
            metrics = jax.lax.pmean(metrics, axis_name)
        updates, opt_state = optimizer.update(grads, ts.opt_state, ts.params)
        metrics["grad_norm"] = optax.global_norm(grads)
        return TrainState(optax.apply_updates(ts.params, updates), opt_state, ts.step + 1, key), metrics

    return update


_TRAINERS: dict = {}  # (config as JSON, axis_name) → Trainer; see make_trainer(cache=True)


def make_trainer(config: dict, axis_name: str | None = None, cache: bool = True):
    """Build the ``Trainer`` (network, env params, optimizer, init, update, pretrain) of a config.

    ``axis_name``: when the update runs under ``pmap``/``shard_map`` with that axis, gradients and
    metrics are averaged across it (data parallel).

    ``cache``: the Trainer is a pure function of its arguments, so configs equal as JSON in what it is
    built from (``_trainer_part``: not the data, checkpoint, log or validation settings, nor the
    number of updates unless the schedule uses it) get the same Trainer object within a process
    (the last 16 kept).  Its functions are then
    traced and compiled once however many runs use them (``jax.jit`` of the same function reuses
    its compilation): a resumed run, an evaluation after training, the test suite.  ``cache=False``
    builds afresh (a benchmark that patches a module between builds).
    """
    if not cache:
        return _build_trainer(config, axis_name)
    from .config import memo

    key = (json.dumps(_trainer_part(config), sort_keys=True, default=str), axis_name)
    # a deep copy: a caller's later edits to its dict stay out of the cached Trainer
    return memo(_TRAINERS, key, lambda: _build_trainer(copy.deepcopy(config), axis_name))


# what a Trainer is built from: runs whose configs differ elsewhere (the data, its checkpoint and log
# settings, validation, the number of updates under a schedule that does not use it) share it
_TRAINER_SECTIONS = ("env", "model", "train", "oracle", "augment", "direction")
_RUN_ONLY_TRAIN_KEYS = ("init_from", "stop_at_update", "time_limit_minutes", "devices")


def _trainer_part(config: dict) -> dict:
    part = {k: config.get(k) for k in _TRAINER_SECTIONS}
    tc = {k: v for k, v in (part["train"] or {}).items() if k not in _RUN_ONLY_TRAIN_KEYS}
    if tc.get("lr_schedule") != "cosine":
        tc.pop("num_updates", None)
    part["train"] = tc
    return part


def _build_trainer(config: dict, axis_name: str | None = None):
    if config["model"]["kind"] == "basenet":
        return make_supervised_trainer(config, axis_name)
    if config["model"]["kind"] == "direction":
        return make_direction_trainer(config, axis_name)
    env_params = env_params_from(config)
    network = make_network(config["model"], env_params.num_actions, env_params.move_rotations)
    tc, oc = config["train"], config["oracle"]
    optimizer = make_optimizer(tc)
    batch, n_points = int(tc["num_envs"]), int(config["env"]["n_points"])
    soft_tau = float(oc["soft_tau_deg"])
    direction_ce = direction_encoding_loss(config, network, env_params)

    def init(key: chex.PRNGKey) -> TrainState:
        k_init, k_state = jax.random.split(key)
        dummy = jnp.zeros((1, n_points, 3), jnp.float32)
        params = network.init(k_init, network.initial_carry(1), dummy)
        return TrainState(params, optimizer.init(params), jnp.zeros((), jnp.int32), k_state)

    def loss_fn(params, key, pts, up, step):
        k_reset, k_roll = jax.random.split(key)
        obs, state = reset_batch(k_reset, pts, up, env_params)
        feats, dir_ce = None, 0.0
        if direction_ce is not None:  # the direction agent: its encoding and the classifier's loss on it
            feats, dir_ce = direction_ce(params, jax.random.fold_in(k_roll, 7), state.points, state.up_true)
        final, traj, last_value = rollout(network, params, env_params, k_roll, obs, state,
                                          behaviour_mix=oc["behaviour_mix"], soft_tau=soft_tau, feats=feats)
        returns = n_step_returns(traj, last_value, tc["gamma"])
        L = a2c_losses(traj, returns, tc)
        a2c_on = (step >= oc["a2c_start"]).astype(jnp.float32)
        w_imit = imitation_weight(oc, step)
        loss = a2c_on * (tc["policy_coef"] * L["policy"] + tc["value_coef"] * L["value"]
                         - tc["entropy_coef"] * L["entropy"]) + w_imit * L["imitation"] \
            + tc["aux_up_coef"] * L["aux_up"] + tc.get("direction_coef", 1.0) * dir_ce
        if direction_ce is not None:
            L["direction_ce"] = dir_ce
        err = E.angle_deg(final.up_pred, final.up_true)
        mask = traj.valid.astype(jnp.float32)
        metrics = dict(loss=loss, **L,
                       reward=(traj.reward * mask).sum() / jnp.maximum(mask.sum(), 1.0),
                       episode_len=mask.sum(0).mean(), acc15=(err <= 15.0).mean(), err_deg=err.mean(),
                       valid_steps=mask.sum(), imitation_weight=w_imit)
        return loss, metrics

    pre_batch, near = int(oc["pretrain_batch"]), float(oc["pretrain_near_frac"])
    axis_coef = float(tc.get("axis_coef", 0.0))
    if axis_coef > 0 and not config["model"].get("axis_head"):
        raise ValueError("train.axis_coef > 0 needs model.axis_head = True")
    near_max = float(oc["pretrain_near_max"])
    views = int(oc.get("pretrain_views", 1))
    if views < 1 or pre_batch % views:
        raise ValueError(f"oracle.pretrain_views ({views}) must be >= 1 and divide oracle.pretrain_batch ({pre_batch})")

    def pretrain_loss(params, key, pts, up, step):
        """Imitation warm start on single states: one forward per sample instead of a rollout."""
        k_reset, k_near, k_scale = jax.random.split(key, 3)
        _, state = reset_batch(k_reset, pts, up, env_params)
        if views > 1:  # oracle.pretrain_views: several states on each drawn (rotated) cloud
            state0 = state
            state = jax.tree_util.tree_map(lambda a: jnp.repeat(a, views, axis=0), state)
            pts = jnp.repeat(pts, views, axis=0)
        # Half of the states near upright, where the agent spends most of its steps: pull the
        # predicted frame part of the way toward the truth (a partial rotation about u×ẑ).
        frac = jnp.where(jax.random.uniform(k_near, (pts.shape[0],)) < near,
                         jax.random.uniform(k_scale, (pts.shape[0],), maxval=near_max), 1.0)
        # from the start frame (ẑ and the identity for env.start = identity) toward upright
        turn = jax.vmap(turn_toward)(state.up_pred, state.up_true, 1.0 - frac)
        state = state._replace(rot=jnp.einsum("bij,bjk->bik", turn, state.rot))
        state = state._replace(up_pred=state.rot[:, :, 2])
        obs = jax.vmap(E.observe)(state)
        carry0 = network.initial_carry(pts.shape[0])
        dir_ce = None
        if direction_ce is not None:  # the direction agent: each drawn cloud encoded once, as in a rollout
            s0 = state0 if views > 1 else state
            feats, dir_ce = direction_ce(params, jax.random.fold_in(k_near, 7), s0.points, s0.up_true)
            feats = jax.tree_util.tree_map(lambda a: jnp.repeat(a, views, axis=0), feats)
            args, method = (carry0, feats, state.rot), "step"
        elif views > 1 and getattr(network, "encode_once", False):  # each drawn cloud encoded once
            feats = jnp.repeat(network.apply(params, state0.points, method="encode"), views, axis=0)
            args, method = (carry0, feats, state.rot), "step"
        else:
            args, method = (carry0, obs), None
        if axis_coef > 0:
            (_, logits, _, up_hat), inter = network.apply(params, *args, method=method, mutable=["intermediates"])
            axis_logits = inter["intermediates"]["axis_logits"][0]
        else:
            _, logits, _, up_hat = network.apply(params, *args, method=method)
        oracle = jax.vmap(E.oracle_action, in_axes=(0, None))(state, env_params)
        target = jnp.einsum("bji,bj->bi", state.rot, state.up_true)
        logp = jax.nn.log_softmax(logits)
        targets = jax.vmap(E.oracle_targets, in_axes=(0, None, None))(state, env_params, soft_tau)
        ce = -(targets * logp).sum(-1).mean()
        up_err = jnp.linalg.norm(up_hat - target, axis=-1).mean()
        loss = ce + tc["aux_up_coef"] * up_err
        agree = (jnp.argmax(logits, -1) == oracle).mean()
        extra = {}
        if dir_ce is not None:
            loss = loss + tc.get("direction_coef", 1.0) * dir_ce
            extra["direction_ce"] = dir_ce
        if axis_coef > 0:  # on the unturned start states only, where the observed axes are principal
            start = (frac >= 1.0).astype(jnp.float32)
            cls = axis_targets(target)
            axis_ce = -(start * jnp.take_along_axis(jax.nn.log_softmax(axis_logits), cls[:, None], 1)[:, 0]).sum()
            axis_ce = axis_ce / jnp.maximum(start.sum(), 1.0)
            loss = loss + axis_coef * axis_ce
            extra = dict(axis_ce=axis_ce,
                         axis_acc=(start * (jnp.argmax(axis_logits, -1) == cls)).sum() / jnp.maximum(start.sum(), 1.0))
        return loss, dict(loss=loss, imitation=ce, aux_up=up_err, oracle_agree=agree, **extra)

    aug = config.get("augment")
    update = make_sgd_update(loss_fn, optimizer, batch, n_points, axis_name, aug)
    pretrain = make_sgd_update(pretrain_loss, optimizer, pre_batch // views, n_points, axis_name, aug)
    return Trainer(network, env_params, optimizer, jax.jit(init), update, pretrain, int(oc["pretrain_updates"]))


turn_toward = E.turn_toward  # the rotation helper lives with the other rotations (env.py)


def direction_encoding_loss(config: dict, network, env_params: E.EnvParams):
    """For the direction agent (``encode_once.DirectionActorCritic``), ``f(params, key, points, up) ->
    (feats, ce)``: the encoding of the episodes' start clouds ``points`` (B, N, 3) as training sees
    them (one random sign flip each, the frame turned by up to ``direction.jitter_deg``) and the
    direction classifier's cross-entropy on it against the true ``up`` (B, 3) (``direction_targets``,
    ``direction.tau_deg`` wide), as ``make_direction_trainer`` trains the classifier.  None for
    any other network."""
    if not getattr(network, "direction_encoder", False):
        return None
    if env_params.step_moves is not None:
        raise ValueError("model.encoder_type = 'direction' reads a fixed action set; env.step_schedule must be []")
    if env_params.start != "identity":
        raise ValueError("model.encoder_type = 'direction' finds the principal frame itself; env.start must be 'identity'")
    dc = config["direction"]
    grid = jnp.asarray(direction_grid(int(config["model"].get("directions", 3))))
    tau, jitter = float(dc["tau_deg"]), float(dc["jitter_deg"])
    # mirror images too (8 flips), or the four proper flips only (the eigen solver's signs)
    signs_of = jnp.arange(8) if dc["reflect"] else jnp.asarray(np.flatnonzero(np.prod(SIGN_VECTORS, axis=1) > 0))

    def f(params, key, points, up):
        b = points.shape[0]
        chex.assert_shape(up, (b, 3))
        k_sign, k_jit = jax.random.split(key)
        signs = signs_of[jax.random.randint(k_sign, (b,), 0, signs_of.shape[0])]
        turn = None
        if jitter > 0:
            turn = jax.vmap(random_small_rotation, in_axes=(0, None))(jax.random.split(k_jit, b), jitter)
        frame, logp = network.apply(params, points, signs, turn, method="encode")
        target = direction_targets(jnp.einsum("bji,bj->bi", frame, up), grid, tau)  # up in the frame F
        return (frame, logp), -(target * logp).sum(-1).mean()

    return f


def partial_turn(u: jax.Array, frac: jax.Array) -> jax.Array:
    """The rotation that turns ẑ a fraction ``frac`` of the way toward ``u`` (about ẑ×u)."""
    return turn_toward(E.Z, u, frac)


#: the six signed axes, in the axis head's class order: +x, -x, +y, -y, +z, -z
SIGNED_AXES = jnp.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], jnp.float32)


def axis_targets(up_obs: jax.Array) -> jax.Array:
    """(B, 3) up vectors in the observed frame → (B,) the class of the nearest signed axis."""
    return jnp.argmax(up_obs @ SIGNED_AXES.T, axis=-1).astype(jnp.int32)


def make_supervised_trainer(config: dict, axis_name: str | None = None):
    """BaseNet: regress the up vector of the rotated cloud with the L2 loss (the paper's eq. 6)."""
    env_params = env_params_from(config)
    network = make_network(config["model"], env_params.num_actions)
    tc = config["train"]
    optimizer = make_optimizer(tc)
    batch, n_points = int(tc["num_envs"]), int(config["env"]["n_points"])

    def init(key):
        k_init, k_state = jax.random.split(key)
        params = network.init(k_init, jnp.zeros((1, n_points, 3), jnp.float32))
        return TrainState(params, optimizer.init(params), jnp.zeros((), jnp.int32), k_state)

    def loss_fn(params, key, pts, up, step):
        obs, state = reset_batch(key, pts, up, env_params)
        pred = network.apply(params, obs)
        loss = jnp.linalg.norm(pred - state.up_true, axis=-1).mean()
        err = E.angle_deg(pred, state.up_true)
        return loss, dict(loss=loss, acc15=(err <= 15.0).mean(), err_deg=err.mean())

    update = make_sgd_update(loss_fn, optimizer, batch, n_points, axis_name, config.get("augment"))
    return Trainer(network, env_params, optimizer, jax.jit(init), update)


def random_small_rotation(key: chex.PRNGKey, max_deg: float) -> jax.Array:
    """A rotation about a uniform axis by a uniform angle in [0, ``max_deg``] degrees."""
    k_axis, k_angle = jax.random.split(key)
    axis = jax.random.normal(k_axis, (3,))
    angle = jnp.radians(max_deg) * jax.random.uniform(k_angle, ())
    return E.axis_angle(axis, angle)


def direction_targets(up_obs: jax.Array, grid: jax.Array, tau_deg: float) -> jax.Array:
    """(B, 3) true up vectors in the observed frame → (B, D) the soft target over ``grid``:
    ``q_j ∝ exp(-(1 - cos θ_j) / (1 - cos tau))``, θ_j the angle of direction j from the up."""
    cos = up_obs @ grid.T
    return jax.nn.softmax(-(1.0 - cos) / (1.0 - jnp.cos(jnp.radians(tau_deg))), axis=-1)


def make_direction_trainer(config: dict, axis_name: str | None = None):
    """The direction classifier (``model.kind = "direction"``): the cloud is rotated as the env
    rotates it (``env.rotations``), seen in its principal frame (``env.start = "pca"``, one of four
    sign variants), turned by up to ``direction.jitter_deg`` and mirrored along random axes
    (``direction.reflect``); the loss is the cross-entropy against ``direction_targets``."""
    env_params = env_params_from(config)
    if env_params.start != "pca":
        raise ValueError("model.kind = 'direction' needs env.start = 'pca' (it scores directions in the principal frame)")
    network = make_network(config["model"], env_params.num_actions)
    tc, dc = config["train"], config["direction"]
    optimizer = make_optimizer(tc)
    batch, n_points = int(tc["num_envs"]), int(config["env"]["n_points"])
    grid = jnp.asarray(direction_grid(config["model"]["directions"]))
    tau, jitter, reflect = float(dc["tau_deg"]), float(dc["jitter_deg"]), bool(dc["reflect"])
    dropout = float(config["model"].get("dropout", 0.0))
    if config["model"].get("members") and dropout > 0:
        raise ValueError("model.dropout trains one classifier; an ensemble (model.members) is built from trained ones")
    signs = jnp.asarray(SIGN_VECTORS)

    def init(key):
        k_init, k_state = jax.random.split(key)
        params = network.init(k_init, jnp.zeros((1, n_points, 3), jnp.float32))
        return TrainState(params, optimizer.init(params), jnp.zeros((), jnp.int32), k_state)

    def loss_fn(params, key, pts, up, step):
        k_reset, k_jit, k_sign = jax.random.split(key, 3)
        obs, state = reset_batch(k_reset, pts, up, env_params)
        target = jnp.einsum("bji,bj->bi", state.rot, state.up_true)  # up in the observed frame
        b = pts.shape[0]
        if jitter > 0:
            turn = jax.vmap(random_small_rotation, in_axes=(0, None))(jax.random.split(k_jit, b), jitter)
            obs, target = jnp.einsum("bij,bnj->bni", turn, obs), jnp.einsum("bij,bj->bi", turn, target)
        if reflect:
            s = signs[jax.random.randint(k_sign, (b,), 0, 8)]
            obs, target = obs * s[:, None], target * s
        if dropout > 0:  # its own key: the other draws are as before dropout existed
            logp = jax.nn.log_softmax(network.apply(params, obs, dropout_key=jax.random.fold_in(key, 3)))
        else:
            logp = jax.nn.log_softmax(network.apply(params, obs))
        ce = -(direction_targets(target, grid, tau) * logp).sum(-1).mean()
        err = E.angle_deg(decode_direction(logp, grid), target)
        return ce, dict(loss=ce, acc15=(err <= 15.0).mean(), err_deg=err.mean())

    update = make_sgd_update(loss_fn, optimizer, batch, n_points, axis_name, config.get("augment"))
    return Trainer(network, env_params, optimizer, jax.jit(init), update)
