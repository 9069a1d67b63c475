"""A learned uprightness critic and the value-greedy agent that acts on it (``model.kind = "scorer"``).

The critic ``V(P)`` (``networks.TiltScorer``) is trained by plain regression: a cloud is shown at a
random tilt ``θ`` from upright (and a random spin about ẑ, which does not change the tilt), and
``V`` learns ``θ / 180°``.  Under the paper's reward (+5 when the error shrinks) the value of a
state under the optimal policy decreases with the error, so a policy that is greedy in ``-V`` is an
agent in the same environment: the same cloud, the same action set (``EnvParams.move_rotations``),
the same stop (no move lowers ``V``) and the same ``t_max``.

Acting (``search``), in one jitted function:

1. **Look around.** ``V`` scores the cloud turned to put each of ``C`` candidate directions at ẑ:
   the vertices of an icosphere (``scorer.candidates`` subdivisions; 162 directions, about 17°
   apart, for 2) and the six signed principal axes of the cloud.  This reaches any orientation,
   upside down included, in one step, where ±ω turns would need up to 180°/ω of them.
2. **Refine.** From each of the ``top_k`` best candidates, greedy moves of the action set while
   one lowers ``V`` (``lax.scan`` over ``t_max`` steps); the end with the lowest ``V`` wins.

Training (``a2c.make_scorer_trainer``) is supervised, one network pass per view, so it is many times cheaper per sample than a
rollout, and ``V`` is a *relative* judgement (which of these views of one shape looks upright),
which is what transfers to shapes it never saw.
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import numpy as np

from . import env as E


def icosphere_directions(subdivisions: int) -> np.ndarray:
    """(C, 3) unit vectors: the vertices of trimesh's icosphere (12, 42, 162, 642 for 0–3)."""
    import trimesh

    v = np.asarray(trimesh.creation.icosphere(subdivisions=int(subdivisions)).vertices, np.float64)
    return (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(np.float32)


def frame_toward(d: jax.Array) -> jax.Array:
    """A proper rotation whose third column is unit ``d``: the frame that shows ``d`` as ẑ."""
    return E.turn_toward(E.Z, d, jnp.ones(()))


def spin_about_z(angle: jax.Array) -> jax.Array:
    c, s = jnp.cos(angle), jnp.sin(angle)
    return jnp.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], jnp.float32)


def tilted_view(key: chex.PRNGKey, up: jax.Array, near_frac: float, near_max_deg: float):
    """A rotation ``M`` that shows a cloud with true up ``up`` at tilt ``θ`` (returned, degrees).

    ``θ`` is the angle of a uniform direction on the sphere (upside down included), or with
    probability ``near_frac`` uniform in ``[0, near_max_deg]``, where a ranking must be finest.
    ``M = S T Q``: ``Q`` turns ``up`` to ẑ, ``T`` tilts by ``θ`` about a random horizontal axis,
    ``S`` spins about ẑ at random."""
    k_near, k_far, k_close, k_h, k_s = jax.random.split(key, 5)
    far = jnp.degrees(jnp.arccos(jax.random.uniform(k_far, (), minval=-1.0, maxval=1.0)))
    close = jax.random.uniform(k_close, (), maxval=near_max_deg)
    theta = jnp.where(jax.random.uniform(k_near, ()) < near_frac, close, far)
    phi = jax.random.uniform(k_h, (), maxval=2 * jnp.pi)
    h = jnp.stack([jnp.cos(phi), jnp.sin(phi), jnp.zeros(())])
    q = E.turn_toward(up / jnp.linalg.norm(up), E.Z, jnp.ones(()))
    m = spin_about_z(jax.random.uniform(k_s, (), maxval=2 * jnp.pi)) @ E.axis_angle(h, jnp.radians(theta)) @ q
    return m, theta


#: the six turns that take an upright view to its five rivals along the axes (and itself): what a
#: look-around over the principal axes must tell apart (upside down, and on each of four sides)
AXIS_TURNS = np.stack([np.eye(3), np.diag([1.0, -1.0, -1.0]),
                       [[1, 0, 0], [0, 0, -1], [0, 1, 0]], [[1, 0, 0], [0, 0, 1], [0, -1, 0]],
                       [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], [[0, 0, -1], [0, 1, 0], [1, 0, 0]]]).astype(np.float32)


def rival_views(key: chex.PRNGKey, up: jax.Array, n_views: int, near_max_deg: float):
    """``n_views`` ≥ 6 rotations of one shape (true up ``up``) and their tilts: a near-upright view
    ``M0`` (tilt uniform in ``[0, near_max_deg]``), its five rivals ``F M0`` for the turns of
    ``AXIS_TURNS`` (upside down, four sides), each spun about ẑ at random, and ``n_views - 6``
    views at uniform directions.  The tilts are measured from the rotated up, not assumed."""
    k0, ks, kf = jax.random.split(key, 3)
    m0, _ = tilted_view(k0, up, 1.0, near_max_deg)
    spins = jax.vmap(spin_about_z)(jax.random.uniform(ks, (6,), maxval=2 * jnp.pi))
    ms = jnp.einsum("vij,vjk,kl->vil", spins, jnp.asarray(AXIS_TURNS), m0)
    if n_views > 6:
        far = jax.vmap(tilted_view, in_axes=(0, None, None, None))(jax.random.split(kf, n_views - 6), up, 0.0,
                                                                  near_max_deg)[0]
        ms = jnp.concatenate([ms, far], axis=0)
    shown = jnp.einsum("vij,j->vi", ms, up / jnp.linalg.norm(up))
    return ms, jnp.degrees(jnp.arccos(jnp.clip(shown[:, 2], -1.0, 1.0)))


def _score_views(network, params, points: jax.Array, frames: jax.Array, chunk: int) -> jax.Array:
    """``V`` of ``points`` (B, N, 3) seen in each of ``frames`` (B, K, 3, 3): (B, K) tilts in degrees.

    The views are scored ``chunk`` frames at a time (``lax.map``) to bound memory."""
    b, k = frames.shape[:2]
    pad = (-k) % chunk
    f = jnp.concatenate([frames, jnp.broadcast_to(jnp.eye(3, dtype=frames.dtype), (b, pad, 3, 3))], 1)
    f = f.reshape(b, -1, chunk, 3, 3).transpose(1, 0, 2, 3, 4)  # (K/chunk, B, chunk, 3, 3)

    def one(fc):  # (B, chunk, 3, 3) → (B, chunk)
        views = jnp.einsum("bni,bkij->bknj", points, fc).reshape(b * chunk, points.shape[1], 3)
        return network.apply(params, views).reshape(b, chunk)

    out = jax.lax.map(one, f).transpose(1, 0, 2).reshape(b, -1)
    return out[:, :k]


def search(network, params, points: jax.Array, env_params: E.EnvParams, directions: jax.Array,
           top_k: int = 3, chunk: int = 16):
    """The value-greedy agent on ``points`` (B, N, 3), observed frame.  Returns
    ``(up (B, 3), tilt (B,), moves (B,))``: the predicted up in the observed frame, ``V``'s tilt
    (degrees) of the final view, and the number of refining moves taken by the winner."""
    chex.assert_rank(points, 3)
    b = points.shape[0]
    axes = jax.vmap(E.pca_frame)(points)  # (B, 3, 3), columns
    cand = jnp.concatenate([jnp.broadcast_to(directions, (b,) + directions.shape),
                            jnp.swapaxes(axes, 1, 2), -jnp.swapaxes(axes, 1, 2)], axis=1)  # (B, C, 3)
    frames = jax.vmap(jax.vmap(frame_toward))(cand)  # (B, C, 3, 3)
    scores = _score_views(network, params, points, frames, chunk)
    k = min(int(top_k), cand.shape[1])
    s0, idx = jax.lax.top_k(-scores, k)  # (B, k)
    rot = jnp.take_along_axis(frames, idx[:, :, None, None], axis=1).reshape(b * k, 3, 3)
    pts = jnp.repeat(points, k, axis=0)
    moves = env_params.move_rotations  # (M, 3, 3)

    def step(carry, _):
        r, s, n, done = carry
        trial = jnp.einsum("bij,mjk->bmik", r, moves)  # (Bk, M, 3, 3)
        ts = _score_views(network, params, pts, trial, moves.shape[0])
        best = jnp.argmin(ts, axis=-1)
        tbest = jnp.take_along_axis(ts, best[:, None], 1)[:, 0]
        go = (~done) & (tbest < s)
        r = jnp.where(go[:, None, None], jnp.take_along_axis(trial, best[:, None, None, None], 1)[:, 0], r)
        return (r, jnp.where(go, tbest, s), n + go.astype(jnp.int32), done | ~go), None

    init = (rot, -s0.reshape(b * k), jnp.zeros(b * k, jnp.int32), jnp.zeros(b * k, bool))
    (rot, s, n, _), _ = jax.lax.scan(step, init, None, length=env_params.t_max)
    win = jnp.argmin(s.reshape(b, k), axis=-1)
    pick = lambda x: jnp.take_along_axis(x.reshape((b, k) + x.shape[1:]), win.reshape((b,) + (1,) * x.ndim), 1)[:, 0]
    r = pick(rot)
    return r[:, :, 2], pick(s), pick(n)
