"""Evaluation: accuracy within 15°/10°/5°, mean and median error, per category, with the
do-nothing baseline and the greedy-oracle ceiling computed on the same rotated samples.

    python -m upright_jax.eval --checkpoint RUN_DIR [--split test] [--rotations hemisphere|sphere]
                               [--tta K] [--data SOURCE] [--refine auto|none|CKPT] [--json OUT]

Every sample ``i`` draws its rotation and its points from ``fold_in(PRNGKey(seed), i)``, so the
numbers do not depend on the batch size and the same seed gives the same numbers.
"""

from __future__ import annotations

import argparse
import functools
import sys

import chex
import jax
import jax.numpy as jnp
import numpy as np

from . import env as E
from .config import default_checkpoint, resolve_refine  # noqa: F401 - the shipped model, as the tool finds it

THRESHOLDS = (15.0, 10.0, 5.0)
#: the width of the orient tool's confidence, ``exp(-check² / 2σ²)`` (``orient.predict.CONF_SIGMA_DEG``)
SELF_CHECK_SIGMA_DEG = 10.0


def spin_z(k: int, n: int) -> jax.Array:
    a = 2 * jnp.pi * k / n
    c, s = jnp.cos(a), jnp.sin(a)
    return jnp.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], jnp.float32)


def robust_mean(ups: jax.Array, inlier_deg: float = 10.0) -> jax.Array:
    """(B, K, 3) unit vectors → (B, 3): the medoid (the prediction closest to all others), then the
    mean of the predictions within ``inlier_deg`` of it.  One flipped copy cannot drag the result."""
    u = ups / jnp.linalg.norm(ups, axis=-1, keepdims=True)
    cos = jnp.einsum("bki,bji->bkj", u, u)
    med = jnp.take_along_axis(u, jnp.argmax(cos.sum(-1), axis=1)[:, None, None], axis=1)[:, 0]
    inlier = (jnp.einsum("bki,bi->bk", u, med) >= jnp.cos(jnp.radians(inlier_deg)))[..., None]
    m = (u * inlier).sum(1)
    return m / jnp.linalg.norm(m, axis=-1, keepdims=True)


def draw_sample(key, pts, up, env_params: E.EnvParams, n_points: int):
    """One evaluation sample: ``n_points`` of the cloud's points and a rotation, from ``key``."""
    k_rot, k_pts = jax.random.split(key)
    idx = jax.random.choice(k_pts, pts.shape[0], (n_points,), replace=pts.shape[0] < n_points)
    return E.reset(k_rot, pts[idx], up, env_params)


COARSE_MODES = ("none", "head", "snap", "axis", "axis_upper", "input_axes")


def coarse_start(network, params, state: E.EnvState, mode: str = "head") -> E.EnvState:
    """The *coarse first guess* design: one pass of the network on the cloud as the episode would
    start, its auxiliary up head's estimate taken as the up vector, and the episode started from the
    frame that puts that estimate at ẑ (the agent then refines it; the LSTM starts afresh).
    ``snap``: the estimate is first snapped to the nearest of the cloud's six signed principal
    axes (most man-made objects stand on one of them).  ``axis``: the signed axis of the observed
    frame that the axis head (``model.axis_head``) chooses.  ``axis_upper``: the same choice among
    the signed axes that point into the input frame's upper half (z ≥ 0): for inputs known to be
    tilted by less than 90°, never upside down (the paper's hemisphere protocol)."""
    from .a2c import SIGNED_AXES, partial_turn

    if mode not in COARSE_MODES or mode == "none":
        raise ValueError(f"unknown coarse mode {mode!r}; expected one of {COARSE_MODES}")
    if mode == "input_axes":
        raise ValueError("coarse mode 'input_axes' needs a direction classifier (model.kind = direction), "
                         "which scores every direction; an agent's episode has no such choice")
    obs = jax.vmap(E.observe)(state)
    if mode in ("axis", "axis_upper"):
        _, inter = network.apply(params, network.initial_carry(obs.shape[0]), obs, mutable=["intermediates"])
        logits = inter["intermediates"]["axis_logits"][0]
        if mode == "axis_upper":  # each observed-frame axis a is rot·a in the input frame
            upper = jnp.einsum("bij,kj->bki", state.rot, SIGNED_AXES)[..., 2] >= 0.0
            logits = jnp.where(upper, logits, -jnp.inf)
        up_obs = SIGNED_AXES[jnp.argmax(logits, axis=-1)]
    else:
        _, _, _, up_obs = network.apply(params, network.initial_carry(obs.shape[0]), obs)
    if mode == "snap":
        V = jax.vmap(E.pca_frame)(obs)  # principal axes in the observed frame, as columns
        proj = jnp.einsum("bji,bj->bi", V, up_obs)
        i = jnp.argmax(jnp.abs(proj), axis=-1)
        sign = jnp.sign(jnp.take_along_axis(proj, i[:, None], axis=1))
        up_obs = jnp.take_along_axis(V, i[:, None, None], axis=2)[:, :, 0] * sign
    rot = jnp.einsum("bij,bjk->bik", state.rot, jax.vmap(partial_turn)(up_obs, jnp.ones(obs.shape[0])))
    return state._replace(rot=rot, up_pred=rot[:, :, 2])


def episode_start(network, params, env_params: E.EnvParams, coarse, points: jax.Array, flips=None) -> jax.Array:
    """(M, 3, 3) the frame a greedy episode on each of ``points`` (M, n, 3) starts from: the input
    frame, or for ``env.start = "pca"`` the cloud's principal frame times ``flips`` (M, 3, 3; default
    the first sign variant), then the first guess (``coarse_start``) when ``coarse`` is set."""
    m = points.shape[0]
    st = jax.vmap(E.init_state)(points, jnp.broadcast_to(E.Z, (m, 3)))
    if env_params.start == "pca":
        f = jnp.broadcast_to(jnp.asarray(E.SIGN_FLIPS)[0], (m, 3, 3)) if flips is None else flips
        rot = jnp.einsum("bij,bjk->bik", jax.vmap(E.pca_frame)(points), f)
        st = st._replace(rot=rot, up_pred=rot[:, :, 2])
    if coarse and coarse != "none":
        st = coarse_start(network, params, st, "head" if coarse is True else coarse)
    return st.rot


def greedy_rollout(network, params, env_params: E.EnvParams, points: jax.Array, rot0=None):
    """The agent's greedy episode on a batch of clouds (M, n, 3), stopping as soon as every
    episode has ended (``lax.while_loop``; the states are those of ``a2c.rollout(greedy=True)``).
    ``rot0`` (M, 3, 3): the frame each episode starts from (default: the identity, the cloud as
    given).

    Returns ``(up_pred (M, 3), aux (M, 3), moves (M,))``: the predicted up in the input frame, the
    auxiliary head's up estimate in the observed frame at the final state (≈ +Z when the agent
    believes it is done), and the number of turns taken.
    """
    m = points.shape[0]
    state = jax.vmap(E.init_state)(points, jnp.broadcast_to(E.Z, (m, 3)))
    if rot0 is not None:
        state = state._replace(rot=rot0, up_pred=rot0[:, :, 2])
    vstep = jax.vmap(E.step, in_axes=(0, 0, None))
    vobs = jax.vmap(E.observe)
    stop = env_params.stop_action

    def cond(c):
        return (c[0] < env_params.t_max) & ~jnp.all(c[2].done)

    def body(c):
        t, lstm, s, moves, aux, stopped = c
        lstm2, logits, _, up = network.apply(params, lstm, vobs(s))
        action = jnp.argmax(logits, axis=-1).astype(jnp.int32)
        live = ~s.done
        _, s2, _, _, _ = vstep(s, action, env_params)
        is_stop = live & (action == stop)
        moves = moves + (live & ~is_stop).astype(jnp.int32)
        aux = jnp.where(is_stop[:, None], up, aux)
        lstm = jax.tree_util.tree_map(lambda a, b: jnp.where(live[:, None], a, b), lstm2, lstm)
        return t + 1, lstm, s2, moves, aux, stopped | is_stop

    init = (jnp.zeros((), jnp.int32), network.initial_carry(m), state, jnp.zeros(m, jnp.int32),
            jnp.broadcast_to(E.Z, (m, 3)), jnp.zeros(m, bool))
    _, lstm, final, moves, aux, stopped = jax.lax.while_loop(cond, body, init)
    # episodes that ran out of turns: read the auxiliary head once more, at the final state
    _, _, _, up_last = network.apply(params, lstm, vobs(final))
    aux = jnp.where(stopped[:, None], aux, up_last)
    return final.up_pred, aux, moves


def orient_copies(network, env_params: E.EnvParams, kind: str, coarse: str, scorer: dict | None,
                  params, clouds: jax.Array, alternatives: int = 0) -> dict:
    """What every user of a model runs (``make_batch_eval``, the orient tool's ``ModelPredictor``):
    ``clouds`` (B, K, n, 3), K copies of each cloud (the same points or K samples), to
    ``{"up" (B, 3), "ups" (B, K, 3), "check_deg" (B, K), "moves" (B, K)}``.

    Test-time augmentation: copy ``i`` starts from the ``i mod 4``-th sign variant of its principal
    frame (``E.SIGN_FLIPS``) for a model whose episodes start from it (``env.start = "pca"``), or is
    spun about z by ``360°·i/K`` (other models); each copy is oriented, turned back to the input
    frame, and the K ups are combined by ``robust_mean``.  ``coarse``: the first guess an episode
    starts from (``coarse_start``).  ``check_deg``: the model's own check of its final view, the
    angle between the auxiliary head's up estimate and +Z (actor-critic) or the critic's tilt
    (``kind = "scorer"``); 0 for BaseNet.

    ``alternatives`` = A > 0, for a direction classifier: also ``"alt_ups"`` (B, K, A, 3) in the
    input frame and ``"alt_mass"`` (B, K, A), each copy's next answers (``direction_ups``).
    """
    b, k, n, _ = clouds.shape
    chex.assert_shape(clouds, (b, k, n, 3))
    pca = kind in ("actor_critic", "direction") and env_params.start == "pca"
    if pca:
        spins = jnp.broadcast_to(jnp.eye(3, dtype=jnp.float32), (k, 3, 3))
        flips = jnp.asarray(E.SIGN_FLIPS)[jnp.arange(k) % 4]  # (K, 3, 3)
    else:
        spins = jnp.stack([spin_z(i, k) for i in range(k)])  # (K, 3, 3)
    pts = jnp.einsum("bknj,kij->bkni", clouds, spins).reshape(b * k, n, 3)  # copy i: P A_iᵀ
    zeros = jnp.zeros(b * k)
    moves = jnp.zeros(b * k, jnp.int32)
    alt = {}  # a direction classifier's next answers, when asked for
    if kind == "basenet":
        ups, check = network.apply(params, pts), zeros
    elif kind == "scorer":
        from .scorer import icosphere_directions, search

        sc = scorer or {}
        directions = jnp.asarray(icosphere_directions(sc.get("candidates", 2)))
        ups, check, moves = search(network, params, pts, env_params, directions, sc.get("top_k", 3))
    elif kind == "direction":
        copy_flips = jnp.broadcast_to(flips, (b, k, 3, 3)).reshape(b * k, 3, 3)
        got = direction_ups(network, params, scorer or {}, pts, copy_flips, upper=coarse == "axis_upper",
                            axes=coarse == "input_axes", alternatives=alternatives)
        ups, check = got[:2]
        if alternatives:
            alt = {"alt_ups": jnp.einsum("bkai,kij->bkaj", got[2].reshape(b, k, alternatives, 3), spins),
                   "alt_mass": got[3].reshape(b, k, alternatives)}
    else:
        copy_flips = jnp.broadcast_to(flips, (b, k, 3, 3)).reshape(b * k, 3, 3) if pca else None
        rot0 = episode_start(network, params, env_params, coarse, pts, copy_flips)
        ups, aux, moves = greedy_rollout(network, params, env_params, pts, rot0)
        check = E.angle_deg(aux, jnp.broadcast_to(E.Z, aux.shape))
    ups = jnp.einsum("bki,kij->bkj", ups.reshape(b, k, 3), spins)  # back to the input frame: A_iᵀ u
    return {"up": robust_mean(ups), "ups": ups, "check_deg": check.reshape(b, k), "moves": moves.reshape(b, k),
            **alt}


#: the six signed axes of a frame, the candidates of ``direction_ups(axes=True)``
INPUT_AXES = np.concatenate([np.eye(3), -np.eye(3)]).astype(np.float32)


def direction_ups(network, params, settings: dict, points: jax.Array, flips: jax.Array, upper: bool = False,
                  axes: bool = False, alternatives: int = 0):
    """The direction classifier (``model.kind = "direction"``) on clouds (M, n, 3), each seen in
    its principal frame times ``flips`` (M, 3, 3): ``(up (M, 3) in the input frame, check (M,))``.
    The up is the distribution's most probable direction, refined as ``decode_direction`` does (mode
    0 of ``direction_modes``), and turned back into the input frame.  ``check``: its own check, in degrees, on the scale of the
    agent's (the orient tool's confidence is ``exp(-check² / 2σ²)``, σ = ``SELF_CHECK_SIGMA_DEG``):
    the check whose confidence is the probability mass within ``radius`` (20°) of the answer, so 1
    when all of it is there and near 0.5 when it hesitates between up and down.

    ``upper``: the answer is kept to the input frame's upper half (for inputs known to be tilted
    by less than 90°, the paper's hemisphere protocol; ``eval.coarse = "axis_upper"``, the orient
    tool's ``--roughly-upright``): the directions whose up points below the horizon get no
    probability, and the rest is renormalised.

    ``axes``: the answer is one of the six signed axes of the input frame (``INPUT_AXES``; for
    files whose up is an axis of their own frame, such as models exported with another up
    convention or lying on a side: ``eval.coarse = "input_axes"``, the orient tool's
    ``--axis-aligned``), the one with the most probability within ``radius`` of it, exactly; its
    check is that mass, as above.

    ``alternatives`` = A > 0 also returns ``(alt_ups (M, A, 3), alt_mass (M, A))``: the next A
    answers, in the input frame, with the probability within ``radius`` of each: the next modes of
    the distribution at least 45° from the answer and from each other (``networks.direction_modes``),
    or with ``axes`` the next axes by mass."""
    from .networks import direction_modes

    rot0, logp, grid = direction_distribution(network, params, settings, points, flips)
    radius = 20.0
    if axes:  # axis a of the input frame is rot0ᵀ a in the observed one
        near = jnp.einsum("mji,aj,di->mad", rot0, jnp.asarray(INPUT_AXES), grid) >= jnp.cos(jnp.radians(radius))
        mass = jnp.einsum("md,mad->ma", jnp.exp(logp), near.astype(logp.dtype))  # (M, 6)
        best = jnp.argmax(mass, axis=-1)
        check = SELF_CHECK_SIGMA_DEG * jnp.sqrt(-2.0 * jnp.log(jnp.clip(mass.max(-1), 1e-6, 1.0)))
        if alternatives:
            order = jnp.argsort(-mass, axis=-1)[:, 1: 1 + alternatives]  # argsort is stable: best is first
            return (jnp.asarray(INPUT_AXES)[best], check, jnp.asarray(INPUT_AXES)[order],
                    jnp.take_along_axis(mass, order, axis=-1))
        return jnp.asarray(INPUT_AXES)[best], check
    if upper:  # direction d is rot0 @ grid[d] in the input frame
        above = jnp.einsum("mij,dj->mdi", rot0, grid)[..., 2] >= 0.0
        logp = jnp.where(above, logp, -jnp.inf)
        logp = logp - jax.scipy.special.logsumexp(logp, axis=-1, keepdims=True)
    # mode 0 is decode_direction's answer and its mass; the later modes are the alternatives
    ups, masses = direction_modes(logp, grid, 1 + alternatives, radius_deg=radius)
    check = SELF_CHECK_SIGMA_DEG * jnp.sqrt(-2.0 * jnp.log(jnp.clip(masses[:, 0], 1e-6, 1.0)))
    up = jnp.einsum("mij,mj->mi", rot0, ups[:, 0])
    if alternatives:
        return up, check, jnp.einsum("mij,maj->mai", rot0, ups[:, 1:]), masses[:, 1:]
    return up, check


def direction_distribution(network, params, settings: dict, points: jax.Array, flips: jax.Array):
    """The direction classifier's distribution for clouds (M, n, 3), each seen in its principal
    frame times ``flips`` (M, 3, 3): ``(rot0 (M, 3, 3), logp (M, D), grid (D, 3))``, ``logp[m, d]``
    the log-probability that up is ``rot0[m] @ grid[d]`` in the input frame.  With
    ``settings["symmetrize"]`` the frame's eight sign flips are scored and their distributions
    averaged (mapped back onto the grid), so it does not depend on the principal axes' signs."""
    from .networks import SIGN_VECTORS, direction_grid, direction_sign_perms

    m, n, _ = points.shape
    chex.assert_shape(flips, (m, 3, 3))
    grid_np = direction_grid(settings.get("directions", 3))
    grid = jnp.asarray(grid_np)
    rot0 = jnp.einsum("mij,mjk->mik", jax.vmap(E.pca_frame)(points), flips)
    obs = jnp.einsum("mni,mij->mnj", points, rot0)
    if settings.get("symmetrize", True):
        signs, perms = jnp.asarray(SIGN_VECTORS), jnp.asarray(direction_sign_perms(grid_np))
        logits = network.apply(params, (obs[None] * signs[:, None, None]).reshape(8 * m, n, 3))
        p = jax.nn.softmax(logits.reshape(8, m, -1), axis=-1)
        # p_s[j] scores s⊙d_j in the unflipped frame; s⊙s = 1, so d_i gets p_s[perm[s, i]]
        p = jnp.take_along_axis(p, perms[:, None, :], axis=-1).mean(0)
        logp = jnp.log(p + 1e-30)
    else:
        logp = jax.nn.log_softmax(network.apply(params, obs), axis=-1)
    return rot0, logp, grid


def kind_settings(config: dict) -> dict:
    """The settings ``orient_copies`` needs beside the network for a config's ``model.kind``: the
    ``scorer`` section (value-greedy agent), or the ``direction`` section and the grid size
    (direction classifier)."""
    if config["model"]["kind"] == "direction":
        return dict(config["direction"], directions=config["model"]["directions"])
    return config["scorer"]


def refine_from(network, env_params: E.EnvParams, kind: str, coarse: str, scorer: dict | None, params,
                clouds: jax.Array, up0: jax.Array, n_points: int | None = None) -> dict:
    """A second model refines a first answer (the *cascade*): the K copies of each cloud
    (B, K, n, 3) are turned so that its first answer ``up0`` (B, 3, input frame) is at +z
    (``a2c.partial_turn``, the shortest turn), oriented by this model from there
    (``orient_copies``), and the answers are turned back into the input frame.  Returns
    ``orient_copies``'s dict with ``up`` and ``ups`` in the input frame.  Meant for a full-sphere
    model's answer refined by a hemisphere model, which assumes that up is within 90° of +z.
    ``n_points``: the second model sees the first ``n_points`` points of each copy only (its input
    size, where the first model sees more; the points of a sample are in random order)."""
    from .a2c import partial_turn

    if n_points is not None:
        clouds = clouds[:, :, :n_points]
    b, k, n, _ = clouds.shape
    chex.assert_shape(up0, (b, 3))
    rot0 = jax.vmap(partial_turn)(up0, jnp.ones(b))  # its third column is up0
    o = orient_copies(network, env_params, kind, coarse, scorer, params,
                      jnp.einsum("bkni,bij->bknj", clouds, rot0))  # rot0ᵀ p: up0 at +z
    return dict(o, up=jnp.einsum("bij,bj->bi", rot0, o["up"]), ups=jnp.einsum("bij,bkj->bki", rot0, o["ups"]))


def model_spec(config: dict, network, env_params: E.EnvParams) -> tuple:
    """``(network, env_params, kind, coarse, scorer)``: how ``orient_copies`` and ``refine_from``
    run a loaded model (its ``eval.coarse`` first guess, its scorer settings)."""
    return (network, env_params, config["model"]["kind"], config["eval"].get("coarse", "none"), kind_settings(config))


def check_refiner(first: dict, second: dict, where: str) -> None:
    """Raise ``CheckpointError`` unless the model of config ``second`` (its folder: ``where``) can
    refine the answers of the model of config ``first``: an agent trained under hemisphere
    rotations that sees at most as many points (it then refines from a subset of them:
    ``refine_from(n_points=)``)."""
    from .checkpoint import CheckpointError

    if second["env"]["rotations"] != "hemisphere" or second["model"]["kind"] != "actor_critic":
        raise CheckpointError(f"{where}: a refining model must be an agent trained under hemisphere rotations "
                              f"(this one: {second['model']['kind']}, {second['env']['rotations']!r} rotations)")
    if int(second["env"]["n_points"]) > int(first["env"]["n_points"]):
        raise CheckpointError(f"{where}: the refining model sees {second['env']['n_points']} points, "
                              f"more than the first model's {first['env']['n_points']}")


def make_cascade_eval(first: tuple, second: tuple, n_points: int, tta: tuple[int, int] = (1, 1),
                      n_second: int | None = None):
    """``make_batch_eval`` for the cascade: ``first`` and ``second`` are each ``(network,
    env_params, kind, coarse, scorer)``; the samples (rotations and points) are drawn with the
    first's ``env_params``, as ``make_batch_eval`` draws them.  ``run((params1, params2), points,
    up, keys)`` returns the errors of the cascade (``agent``), of the first model alone
    (``first``), of the second alone from the input frame (``second``), of doing nothing and of the
    first model's greedy oracle, on the same samples.  ``n_second``: the points the second model
    sees (``refine_from(n_points=)``; the second alone sees them too), when fewer than ``n_points``."""
    net1, env1, kind1, coarse1, sc1 = first
    net2, env2, kind2, coarse2, sc2 = second
    draw = functools.partial(draw_sample, env_params=env1, n_points=n_points)

    @jax.jit
    def run(params, pts, up, keys):
        p1, p2 = params
        _, state = jax.vmap(draw)(keys, pts, up)
        b = pts.shape[0]

        def copies(k):
            return jnp.broadcast_to(state.points[:, None], (b, k) + state.points.shape[1:])

        u1 = orient_copies(net1, env1, kind1, coarse1, sc1, p1, copies(max(1, tta[0])))["up"]
        u2 = orient_copies(net2, env2, kind2, coarse2, sc2, p2, copies(max(1, tta[1]))[:, :, :n_second])["up"]
        uc = refine_from(net2, env2, kind2, coarse2, sc2, p2, copies(max(1, tta[1])), u1, n_points=n_second)["up"]
        oracle = jax.vmap(E.rollout_oracle, in_axes=(0, None))(state, env1).up_pred
        t = state.up_true
        return dict(agent=E.angle_deg(uc, t), first=E.angle_deg(u1, t), second=E.angle_deg(u2, t),
                    identity=E.angle_deg(jnp.broadcast_to(E.Z, t.shape), t), oracle=E.angle_deg(oracle, t))

    return run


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


def make_batch_eval(network, env_params: E.EnvParams, kind: str, n_points: int, tta: int = 1,
                    coarse: bool | str = False, with_points: bool = False, scorer: dict | None = None,
                    resample: bool = False):
    """A jitted ``(params, points (B, M, 3), up (B, 3), keys (B,)) -> dict of (B,) errors``.

    Each sample's rotation and points come from its key (``draw_sample``); the model orients it
    as the orient tool does (``orient_copies``, with ``tta`` copies of the same points).
    ``resample``: copies 2…K are other draws of ``n_points`` from the stored cloud under the same
    rotation (``tta_resamples``), as the orient tool samples a mesh K times; copy 1 is the TTA-1
    sample.  (A direction classifier is blind to the copies' sign flips, so for it only
    ``resample`` makes TTA differ from TTA 1.)
    ``coarse``: the first guess an episode starts from (``coarse_start``; True or ``"head"``,
    ``"snap"``, ``"axis"``).  ``scorer``: the config's ``scorer`` section (``kind = "scorer"``).
    ``with_points``: also return the PCA baselines' errors (``pca_baselines``), the rotated clouds
    and the true up vectors (for host-side baselines such as ``stable_pose_up``).
    """
    tta = max(1, int(tta))
    draw = functools.partial(draw_sample, env_params=env_params, n_points=n_points)
    orient = functools.partial(orient_copies, network, env_params, kind, coarse or "none", scorer)

    @jax.jit
    def run(params, pts, up, keys):
        _, state = jax.vmap(draw)(keys, pts, up)
        copies = jnp.broadcast_to(state.points[:, None], (pts.shape[0], tta) + state.points.shape[1:])
        if resample and tta > 1:
            more = jax.vmap(lambda k_, p_: tta_resamples(k_, p_, env_params, n_points, tta - 1))(keys, pts)
            copies = jnp.concatenate([state.points[:, None], more], axis=1)
        o = orient(params, copies)
        pred, stack = o["up"], o["ups"]
        oracle = jax.vmap(E.rollout_oracle, in_axes=(0, None))(state, env_params).up_pred
        identity = jnp.broadcast_to(E.Z, state.up_true.shape)
        out = dict(agent=E.angle_deg(pred, state.up_true), identity=E.angle_deg(identity, state.up_true),
                   oracle=E.angle_deg(oracle, state.up_true),
                   # the share of the K predictions within 15° of the combined one (1 when K = 1)
                   agreement=(E.angle_deg(stack, pred[:, None]) <= 15.0).mean(-1),
                   check_deg=o["check_deg"].mean(-1))
        if with_points:  # the classical baselines on the same samples, and the samples themselves
            for name, u in pca_baselines(state.points).items():
                out[name] = E.angle_deg(u, state.up_true)
            out.update(points=state.points, up_true=state.up_true)
        return out

    return run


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
    return out


def format_table(rep: dict, title: str = "") -> str:
    hdr = f"{'':<16}{'method':<20}{'<=15':>7}{'<=10':>7}{'<=5':>7}{'mean':>8}{'median':>8}{'n':>7}"
    lines = [title, hdr, "-" * len(hdr)] if title else [hdr, "-" * len(hdr)]

    def row(label, method, s):
        lines.append(f"{label:<16}{method:<20}{s['acc15']:>7.3f}{s['acc10']:>7.3f}{s['acc5']:>7.3f}"
                     f"{s['mean_err_deg']:>8.2f}{s['median_err_deg']:>8.2f}{s['n']:>7d}")

    for cat, d in rep["per_category"].items():
        row(cat, "agent", d["agent"])
    lines.append("-" * len(hdr))
    row("overall", "do nothing", rep["baselines"]["identity"])
    row("overall", "agent", {k: rep[k] for k in ("acc15", "acc10", "acc5", "mean_err_deg", "median_err_deg", "n")})
    row("overall", "oracle", rep["baselines"]["oracle"])
    for name, b in rep["baselines"].items():  # the classical ones, when evaluated (--baselines)
        if name not in ("identity", "oracle"):
            row("overall", name.replace("_", " "), b)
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
    model when ``checkpoint`` is empty."""
    from .checkpoint import load

    config, trainer, params, d = load(checkpoint or default_checkpoint(), which, step)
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
    p.add_argument("--coarse", default=None, choices=list(COARSE_MODES),
                   help="start from the auxiliary up head's one-shot guess (head), or that guess snapped to "
                        "the nearest principal axis (snap), then let the agent refine it")
    p.add_argument("--refine", default="auto", metavar="auto|none|CKPT",
                   help="a hemisphere agent that refines the model's answer (the cascade, as the orient tool runs "
                        "it): 'auto' (default) is what the shipped model's defaults.json names when no --checkpoint "
                        "is given (since 2026-12-17: none), 'none' scores the model alone, "
                        "assets/models/orient_tilted is the shipped hemisphere agent")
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
        coarse = args.coarse or config["eval"].get("coarse", "none")
        env_params = env_params.replace(rotations=rotations)
        refine = resolve_refine(args.refine, args.checkpoint)
        if refine and args.baselines:
            raise ValueError("--baselines scores one model: pass --refine none with it")
        if refine:  # the cascade, scored as the orient tool runs it (the second model refines one copy)
            c2, net2, env2, p2, d2 = load_model(refine, args.which)
            check_refiner(config, c2, d2)
            first = (network, env_params, config["model"]["kind"], coarse, kind_settings(config))
            run = make_cascade_eval(first, model_spec(c2, net2, env2), config["env"]["n_points"], (args.tta, 1),
                                    n_second=int(c2["env"]["n_points"]))
            params = (params, p2)
        else:
            run = make_batch_eval(network, env_params, config["model"]["kind"], config["env"]["n_points"], args.tta,
                                  coarse, with_points=args.baselines, scorer=kind_settings(config))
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
    if refine:  # the first stage alone, on the same samples
        rep["baselines"]["first_stage_alone"] = summarize(errors["first"])
    rep.update(checkpoint=ckpt_dir, refine=refine, data=ds.source, split=args.split, rotations=rotations,
               tta=args.tta, coarse=coarse, seed=args.seed, trained_on=trained_on)
    title = (f"{ds.source} [{args.split}], rotations={rotations}, tta={args.tta}, "
             f"model trained on {trained_on} ({config['name']})"
             + (f", refined by {refine}" if refine else ""))
    print(format_table(rep, title))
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
