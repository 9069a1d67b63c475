"""The rotation environment, as pure functions (gymnax style).

One episode: an input cloud ``P`` (N, 3) with true up vector ``u_true`` in its frame.  The state
keeps the accumulated rotation ``R_t``; the agent observes ``R_tᵀ P`` (the cloud turned toward
upright) and its prediction of the up vector, in the input frame, is ``u_t = R_t ẑ``.

An action rotates the *observed* cloud by ±ω about its x or y axis, or stops.  In terms of
``R`` that is ``R_{t+1} = R_t ΔR`` (the observation becomes ``ΔRᵀ R_tᵀ P``), so what to do next
depends only on what the agent sees.  The action set is data (``EnvParams.move_rotations``): any
number of step sizes, the stop action is always the last index.  A *step schedule*
(``EnvParams.step_moves``, ``make_params(step_schedule=...)``) makes ω a function of the step t: the
same actions, their angles scaled per step (the paper's *decreased* strategy, Table 3: 8° for steps
1–6, 4° for 7–12, 2° for 13–20); the greedy oracle uses the same per-step moves.

Reward (the paper's equation 2): ``+5 − μ(t+1)`` when ``‖u_true − u_t‖`` shrank, ``−1 − μ(t+1)``
otherwise (a stop never shrinks the error), and 0 for every step after the episode ended.
The episode ends on stop or when ``t`` reaches ``t_max``.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import chex
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from .data.scans import CUBE_ROTATIONS  # the 24 turns between signed axes, defined beside the host-side sampler

Z = jnp.array([0.0, 0.0, 1.0], jnp.float32)
ROTATION_SAMPLERS = ("hemisphere", "sphere", "cube", "none")
STARTS = ("identity", "pca")
#: the four proper rotations that flip the signs of two principal axes
SIGN_FLIPS = np.array([np.diag(d) for d in ((1, 1, 1), (-1, -1, 1), (-1, 1, -1), (1, -1, -1))], np.float32)


# ----------------------------------------------------------------------------- rotations


def axis_angle(axis: jax.Array, angle: jax.Array) -> jax.Array:
    """Rodrigues: rotation matrix of ``angle`` (radians) about unit ``axis`` (3,)."""
    axis = axis / jnp.linalg.norm(axis)
    x, y, z = axis[0], axis[1], axis[2]
    k = jnp.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]], jnp.float32)
    s, c = jnp.sin(angle), jnp.cos(angle)
    return jnp.eye(3, dtype=jnp.float32) + s * k + (1.0 - c) * (k @ k)


def turn_toward(a: jax.Array, b: jax.Array, frac: jax.Array) -> jax.Array:
    """The rotation that turns unit ``a`` a fraction ``frac`` of the way toward unit ``b`` (about a×b)."""
    axis = jnp.cross(a, b)
    s = jnp.linalg.norm(axis)
    angle = jnp.arctan2(s, jnp.dot(a, b)) * frac
    # antiparallel (or equal): an axis perpendicular to a, x̂ (or ŷ when a is near x̂) with its part
    # along a removed (for a = ẑ that is x̂ itself)
    e = jnp.where(jnp.abs(a[0]) < 0.9, jnp.array([1.0, 0.0, 0.0]), jnp.array([0.0, 1.0, 0.0]))
    perp = e - jnp.dot(e, a) * a
    safe = jnp.where(s > 1e-6, axis / jnp.maximum(s, 1e-12), perp / jnp.linalg.norm(perp))
    return axis_angle(safe, angle)


def sample_hemisphere_rotation(key: chex.PRNGKey) -> jax.Array:
    """The paper's rotations: axis polar angle U[0°, 90°], azimuth U[0°, 360°), angle U[−90°, 90°]."""
    k1, k2, k3 = jax.random.split(key, 3)
    polar = jax.random.uniform(k1, (), minval=0.0, maxval=jnp.pi / 2)
    azim = jax.random.uniform(k2, (), minval=0.0, maxval=2 * jnp.pi)
    angle = jax.random.uniform(k3, (), minval=-jnp.pi / 2, maxval=jnp.pi / 2)
    axis = jnp.stack([jnp.sin(polar) * jnp.cos(azim), jnp.sin(polar) * jnp.sin(azim), jnp.cos(polar)])
    return axis_angle(axis, angle)


def quaternion_matrix(q: jax.Array) -> jax.Array:
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ],
        jnp.float32,
    )


def sample_sphere_rotation(key: chex.PRNGKey) -> jax.Array:
    """Uniform over SO(3) (a normalised Gaussian quaternion)."""
    q = jax.random.normal(key, (4,), jnp.float32)
    return quaternion_matrix(q / jnp.linalg.norm(q))


def sample_cube_rotation(key: chex.PRNGKey) -> jax.Array:
    """Uniform over the 24 rotations of ``CUBE_ROTATIONS``: up lands on each signed axis with
    probability 1/6 (so doing nothing is right for a sixth of the draws)."""
    return jnp.asarray(CUBE_ROTATIONS)[jax.random.randint(key, (), 0, len(CUBE_ROTATIONS))]


def sample_rotation(key: chex.PRNGKey, sampler: str) -> jax.Array:
    if sampler == "hemisphere":
        return sample_hemisphere_rotation(key)
    if sampler == "sphere":
        return sample_sphere_rotation(key)
    if sampler == "cube":
        return sample_cube_rotation(key)
    if sampler == "none":
        return jnp.eye(3, dtype=jnp.float32)
    raise ValueError(f"unknown rotation sampler {sampler!r}; expected one of {ROTATION_SAMPLERS}")


def angle_deg(u: jax.Array, v: jax.Array) -> jax.Array:
    """Angle in degrees between vectors along the last axis (the paper's equation 5)."""
    un = u / jnp.linalg.norm(u, axis=-1, keepdims=True)
    vn = v / jnp.linalg.norm(v, axis=-1, keepdims=True)
    return jnp.degrees(jnp.arccos(jnp.clip(jnp.sum(un * vn, axis=-1), -1.0, 1.0)))


# ----------------------------------------------------------------------------- params, state


def move_rotations(step_degrees: Sequence[float]) -> np.ndarray:
    """(4·len(step_degrees), 3, 3): for each ω, rotations by +ω, −ω about x, then +ω, −ω about y."""
    mats = []
    for w in step_degrees:
        a = np.radians(float(w))
        c, s = np.cos(a), np.sin(a)
        for sgn in (1.0, -1.0):
            mats.append([[1, 0, 0], [0, c, -sgn * s], [0, sgn * s, c]])
        for sgn in (1.0, -1.0):
            mats.append([[c, 0, sgn * s], [0, 1, 0], [-sgn * s, 0, c]])
    return np.asarray(mats, np.float32)


#: the paper's *decreased* strategy (Table 3) for ``step_degrees = [4]``: ω × 2 for steps 1–6, × 1 for
#: 7–12, × 0.5 for 13–20, i.e. 8°, 4°, 2°.  Entries are ``(number of steps, scale of every ω)``.
DECREASED_SCHEDULE = ((6, 2.0), (6, 1.0), (8, 0.5))
STEP_SCHEDULES = {"fixed": (), "decreased": DECREASED_SCHEDULE}


def schedule_scales(step_schedule, t_max: int) -> np.ndarray | None:
    """(t_max,) the scale of every ω at each step t = 0 … t_max − 1 (the paper's steps 1 … t_max),
    or None for the fixed schedule (``[]``, ``"fixed"``).  ``step_schedule``: a name of
    ``STEP_SCHEDULES`` or a list of ``[n_steps, scale]`` segments, in order; the last segment's scale
    holds to ``t_max`` and segments past ``t_max`` are cut off."""
    if isinstance(step_schedule, str):
        if step_schedule not in STEP_SCHEDULES:
            raise ValueError(f"unknown step schedule {step_schedule!r}; expected one of {sorted(STEP_SCHEDULES)} "
                             "or a list of [n_steps, scale] segments")
        step_schedule = STEP_SCHEDULES[step_schedule]
    segments = [tuple(seg) for seg in (step_schedule or ())]
    if not segments:
        return None
    scales = []
    for seg in segments:
        if len(seg) != 2 or int(seg[0]) != seg[0] or int(seg[0]) < 1 or not float(seg[1]) > 0:
            raise ValueError(f"step schedule segment {list(seg)!r} must be [n_steps >= 1, scale > 0]")
        scales += [float(seg[1])] * int(seg[0])
    scales += [scales[-1]] * max(0, t_max - len(scales))
    return np.asarray(scales[:t_max], np.float64)


def schedule_degrees(step_degrees: Sequence[float], step_schedule, t_max: int) -> np.ndarray:
    """(t_max, len(step_degrees)) the step sizes in degrees that each step t uses."""
    scales = schedule_scales(step_schedule, t_max)
    base = np.asarray([float(w) for w in step_degrees], np.float64)
    return base[None] * (np.ones(t_max) if scales is None else scales)[:, None]


def action_names(step_degrees: Sequence[float]) -> list[str]:
    names = []
    for w in step_degrees:
        names += [f"+x{w:g}", f"-x{w:g}", f"+y{w:g}", f"-y{w:g}"]
    return names + ["stop"]


@struct.dataclass
class EnvParams:
    move_rotations: jax.Array  # (A-1, 3, 3); the stop action is index A-1
    t_max: int = struct.field(pytree_node=False, default=20)
    mu: float = struct.field(pytree_node=False, default=0.001)
    reward_better: float = struct.field(pytree_node=False, default=5.0)
    reward_worse: float = struct.field(pytree_node=False, default=-1.0)
    rotations: str = struct.field(pytree_node=False, default="hemisphere")
    start: str = struct.field(pytree_node=False, default="identity")
    # (t_max, A-1, 3, 3) the moves of each step t (a step schedule), or None: move_rotations at every step
    step_moves: jax.Array | None = None

    @property
    def num_actions(self) -> int:
        return int(self.move_rotations.shape[0]) + 1

    @property
    def stop_action(self) -> int:
        return int(self.move_rotations.shape[0])


def make_params(step_degrees: Sequence[float] = (4.0,), t_max: int = 20, mu: float = 0.001,
                reward_better: float = 5.0, reward_worse: float = -1.0,
                rotations: str = "hemisphere", start: str = "identity", step_schedule=()) -> EnvParams:
    """The environment's parameters.  ``step_schedule`` (``schedule_scales``): ``()`` keeps ω fixed
    (``step_moves`` None, the computation unchanged); otherwise each step t turns by its own ω."""
    if rotations not in ROTATION_SAMPLERS:
        raise ValueError(f"unknown rotation sampler {rotations!r}; expected one of {ROTATION_SAMPLERS}")
    if start not in STARTS:
        raise ValueError(f"unknown start frame {start!r}; expected one of {STARTS}")
    if t_max < 1:
        raise ValueError("t_max must be at least 1")
    params = EnvParams(jnp.asarray(move_rotations(step_degrees)), int(t_max), float(mu),
                       float(reward_better), float(reward_worse), rotations, start)
    return with_step_schedule(params, step_degrees, step_schedule)


def with_moves(params: EnvParams, step_degrees: Sequence[float]) -> EnvParams:
    """``params`` with the action set ``step_degrees`` (±ω about x or y for each ω) at every step,
    no step schedule: the same episodes under other moves (for their greedy oracle, say)."""
    return params.replace(move_rotations=jnp.asarray(move_rotations(step_degrees)), step_moves=None)


def with_step_schedule(params: EnvParams, step_degrees: Sequence[float], step_schedule) -> EnvParams:
    """``params`` with the per-step moves of ``step_schedule`` (``schedule_scales``) for the action
    set ``step_degrees`` (the one ``params.move_rotations`` was built from); a fixed schedule leaves
    ``params`` as it is."""
    if schedule_scales(step_schedule, params.t_max) is None:
        return params
    base = move_rotations(step_degrees)
    if base.shape != tuple(params.move_rotations.shape):
        raise ValueError(f"step_degrees {list(step_degrees)} do not match the params' {params.num_actions - 1} moves")
    per_t = np.stack([move_rotations(w) for w in schedule_degrees(step_degrees, step_schedule, params.t_max)])
    return params.replace(step_moves=jnp.asarray(per_t))


def params_from_env_config(env_cfg: dict) -> EnvParams:
    """``make_params`` from a config's ``env`` section (``configs/base.py``)."""
    e = env_cfg
    return make_params(e["step_degrees"], e["t_max"], e["mu"], e["reward_better"], e["reward_worse"],
                       e["rotations"], e.get("start", "identity"), e.get("step_schedule", ()))


def moves_at(params: EnvParams, t: jax.Array) -> jax.Array:
    """(A-1, 3, 3) the moves available at step ``t`` (``move_rotations`` without a schedule)."""
    if params.step_moves is None:
        return params.move_rotations
    return params.step_moves[jnp.clip(t, 0, params.step_moves.shape[0] - 1)]


class EnvState(NamedTuple):
    points: jax.Array  # (N, 3) the input cloud
    up_true: jax.Array  # (3,) true up in the input frame
    rot: jax.Array  # (3, 3) accumulated R_t
    up_pred: jax.Array  # (3,) u_t = R_t ẑ
    t: jax.Array  # () int32
    done: jax.Array  # () bool


class StepInfo(NamedTuple):
    error_deg: jax.Array  # angle between u_{t+1} and the truth, after the step
    valid: jax.Array  # the step was taken in a live episode (counts in the loss)


# ----------------------------------------------------------------------------- dynamics


def observe(state: EnvState) -> jax.Array:
    """The input cloud turned by R_tᵀ (rows are points, so ``P @ R``)."""
    return state.points @ state.rot


def init_state(points: jax.Array, up_true: jax.Array) -> EnvState:
    chex.assert_rank(points, 2)
    chex.assert_shape(up_true, (3,))
    chex.assert_type([points, up_true], jnp.float32)
    eye = jnp.eye(3, dtype=jnp.float32)
    return EnvState(points, up_true, eye, Z, jnp.zeros((), jnp.int32), jnp.zeros((), bool))


def pca_frame(points: jax.Array) -> jax.Array:
    """(N, 3) → (3, 3) proper rotation whose columns are the cloud's principal axes, the axis of
    greatest spread first and of least spread last.  The axes' signs are whatever the eigen solver
    gives (``start_state`` draws one of the four sign variants on top)."""
    c = points - points.mean(axis=0, keepdims=True)
    _, v = jnp.linalg.eigh(c.T @ c / points.shape[0])  # ascending eigenvalues
    v = v[:, ::-1]
    v = v.at[:, 2].set(v[:, 2] * jnp.sign(jnp.linalg.det(v) + 1e-12))  # det +1
    return jax.lax.stop_gradient(v.astype(jnp.float32))


def start_state(state: EnvState, params: EnvParams, flip: jax.Array | int = 0) -> EnvState:
    """The frame an episode starts from.  ``identity`` (the paper): the cloud as given.  ``pca``:
    the cloud's principal axes (``pca_frame``) times ``SIGN_FLIPS[flip]``, so the agent sees every
    shape in one of four canonical poses instead of any pose of SO(3)."""
    if params.start == "identity":
        return state
    rot = pca_frame(state.points) @ jnp.asarray(SIGN_FLIPS)[flip]
    return state._replace(rot=rot, up_pred=rot[:, 2])


def reset(key: chex.PRNGKey, points: jax.Array, up: jax.Array, params: EnvParams):
    """Rotate an upright cloud (up vector ``up`` in its frame) by a fresh random rotation.

    Returns ``(obs, state)``.  ``params.rotations == 'none'`` keeps the cloud as it is
    (for prerotated data such as single scans).  The episode starts from ``start_state`` (with
    ``start == 'pca'``, one of the four sign variants drawn from ``key``).
    """
    rot = sample_rotation(key, params.rotations)
    state = init_state(points @ rot.T, rot @ up)
    if params.start != "identity":
        state = start_state(state, params, jax.random.randint(jax.random.fold_in(key, 1), (), 0, 4))
    return observe(state), state


def error_of(state: EnvState) -> jax.Array:
    return jnp.linalg.norm(state.up_true - state.up_pred)


def step(state: EnvState, action: jax.Array, params: EnvParams):
    """Apply one action.  Returns ``(obs, state, reward, done, info)``."""
    chex.assert_shape(action, ())
    stop = action == params.stop_action
    moves = moves_at(params, state.t)
    delta = jnp.where(stop, jnp.eye(3, dtype=jnp.float32), moves[jnp.minimum(action, moves.shape[0] - 1)])
    live = ~state.done
    rot = jnp.where(live, state.rot @ delta, state.rot)
    up_pred = rot[:, 2]
    err_before = error_of(state)
    err_after = jnp.linalg.norm(state.up_true - up_pred)
    t1 = state.t + live.astype(jnp.int32)
    base = jnp.where(err_after < err_before, params.reward_better, params.reward_worse)
    reward = jnp.where(live, base - params.mu * t1.astype(jnp.float32), 0.0)
    done = state.done | stop | (t1 >= params.t_max)
    new = state._replace(rot=rot, up_pred=up_pred, t=t1, done=done)
    info = StepInfo(angle_deg(up_pred, state.up_true), live)
    return observe(new), new, reward, done, info


def candidate_errors(state: EnvState, params: EnvParams) -> jax.Array:
    """(A,) error ‖u_true − u‖ after each action (the moves of step ``state.t``); the last entry
    (stop) is the current error."""
    ups = jnp.einsum("ij,ajk->aik", state.rot, moves_at(params, state.t))[:, :, 2]
    moved = jnp.linalg.norm(state.up_true[None] - ups, axis=-1)
    return jnp.concatenate([moved, error_of(state)[None]])


def oracle_action(state: EnvState, params: EnvParams) -> jax.Array:
    """Greedy oracle: the move that most reduces the error, or stop when none reduces it."""
    errs = candidate_errors(state, params)
    best = jnp.argmin(errs[:-1])
    return jnp.where(errs[best] < errs[-1], best, params.stop_action).astype(jnp.int32)


def oracle_targets(state: EnvState, params: EnvParams, tau_deg: float) -> jax.Array:
    """(A,) soft imitation targets: a softmax over how much each action falls short of the best
    one, ``exp(-(e_a - e_min) / tau)`` with the errors as angles in degrees.  ``tau_deg <= 0``
    gives the greedy oracle's one-hot action."""
    if tau_deg <= 0:
        return jax.nn.one_hot(oracle_action(state, params), params.num_actions, dtype=jnp.float32)
    ang = jnp.degrees(2.0 * jnp.arcsin(jnp.clip(candidate_errors(state, params) / 2.0, 0.0, 1.0)))
    return jax.nn.softmax(-(ang - ang.min()) / tau_deg)


def rollout_oracle(state: EnvState, params: EnvParams) -> EnvState:
    """Run the greedy oracle to the end of the episode (no network needed)."""

    def body(s, _):
        _, s2, _, _, _ = step(s, oracle_action(s, params), params)
        return s2, None

    final, _ = jax.lax.scan(body, state, None, length=params.t_max)
    return final
