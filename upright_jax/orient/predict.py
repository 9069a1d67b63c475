"""Predictors: what turns a batch of clouds into up vectors and confidences.

A predictor is any callable ``predictor(clouds) -> dict`` where ``clouds`` is a float32 array
(B, K, n, 3): B clouds, each as K independent samples of n points, centred and scaled to unit
radius.  It returns ``up`` (B, 3) (unit, in the clouds' frame), ``confidence`` (B,) in [0, 1] and
``steps`` (B,), as arrays (they may be JAX arrays still being computed: the caller converts them
with ``np.asarray`` when it needs them, so loading the next batch overlaps with the network).
It has the attributes ``n_points`` (n) and ``tta`` (K).

``ModelPredictor`` is the trained agent; ``FixedUp`` and ``FunctionPredictor`` are stand-ins for
tests and for other methods (a PCA baseline, say).
"""

from __future__ import annotations

import functools

import numpy as np

#: the width (degrees) of the agreement kernel of the confidence
CONF_SIGMA_DEG = 10.0


class FixedUp:
    """Predicts the same ``up`` for every cloud (tests: a file rotated by a known rotation)."""

    def __init__(self, up, confidence: float = 1.0, n_points: int = 256, tta: int = 1):
        self.up = np.asarray(up, np.float64) / np.linalg.norm(up)
        self.confidence, self.n_points, self.tta = float(confidence), int(n_points), int(tta)
        self.calls: list = []  # the shapes of the batches it was given

    def __call__(self, clouds):
        clouds = np.asarray(clouds)
        self.calls.append(clouds.shape)
        b = clouds.shape[0]
        return {"up": np.tile(self.up, (b, 1)), "confidence": np.full(b, self.confidence),
                "steps": np.zeros(b, np.int32)}


class FunctionPredictor:
    """Wraps ``fn(cloud (n, 3)) -> up (3,)``, applied to the first sample of each cloud."""

    def __init__(self, fn, n_points: int = 256, tta: int = 1):
        self.fn, self.n_points, self.tta = fn, int(n_points), int(tta)

    def __call__(self, clouds):
        clouds = np.asarray(clouds)
        ups = np.stack([np.asarray(self.fn(c[0]), np.float64) for c in clouds])
        ups /= np.linalg.norm(ups, axis=-1, keepdims=True)
        b = clouds.shape[0]
        return {"up": ups, "confidence": np.full(b, 0.5), "steps": np.zeros(b, np.int32)}


def greedy_rollout(network, params, env_params, points, rot0=None):
    """The agent's greedy episode on a batch of clouds (M, n, 3), stopping as soon as every
    episode has ended (``lax.while_loop``; the states are those of ``a2c.rollout(greedy=True)``).
    ``rot0`` (M, 3, 3): the frame each episode starts from (default: the identity, the cloud as
    given).

    Returns ``(up_pred (M, 3), aux (M, 3), moves (M,))``: the predicted up in the input frame, the
    auxiliary head's up estimate in the observed frame at the final state (≈ +Z when the agent
    believes it is done), and the number of turns taken.
    """
    import jax
    import jax.numpy as jnp

    from .. import env as E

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


def _angle(u, v):
    import jax.numpy as jnp

    u = u / jnp.linalg.norm(u, axis=-1, keepdims=True)
    v = v / jnp.linalg.norm(v, axis=-1, keepdims=True)
    return jnp.degrees(jnp.arccos(jnp.clip(jnp.sum(u * v, axis=-1), -1.0, 1.0)))


def _predict(network, env_params, kind, coarse, params, clouds):
    """The jitted body of ``ModelPredictor``: (B, K, n, 3) → dict of (B, ...) arrays."""
    import jax.numpy as jnp

    from .. import env as E
    from ..eval import robust_mean, spin_z

    import jax

    b, k, n, _ = clouds.shape
    pca = kind != "basenet" and getattr(env_params, "start", "identity") == "pca"
    if pca:  # copy i starts from the i-th sign variant of its principal frame, as in training
        spins = jnp.broadcast_to(jnp.eye(3, dtype=jnp.float32), (k, 3, 3))
        flips = jnp.asarray(E.SIGN_FLIPS)[jnp.arange(k) % 4]  # (K, 3, 3)
    else:  # copy i is spun about z by 360°·i/K
        spins = jnp.stack([spin_z(i, k) for i in range(k)])  # (K, 3, 3)
    pts = jnp.einsum("bknj,kij->bkni", clouds, spins).reshape(b * k, n, 3)  # copy i: P A_iᵀ
    if kind == "basenet":
        ups = network.apply(params, pts)
        aux_dev = jnp.zeros(b * k)
        moves = jnp.zeros(b * k, jnp.int32)
    else:
        rot0 = None
        if pca:
            frames = jax.vmap(E.pca_frame)(pts).reshape(b, k, 3, 3)
            rot0 = jnp.einsum("bkij,kjl->bkil", frames, flips).reshape(b * k, 3, 3)
        if coarse != "none":  # the model's first guess (eval.coarse_start), then the agent refines it
            from ..eval import coarse_start

            st = jax.vmap(E.init_state)(pts, jnp.broadcast_to(E.Z, (b * k, 3)))
            if rot0 is not None:
                st = st._replace(rot=rot0, up_pred=rot0[:, :, 2])
            rot0 = coarse_start(network, params, st, coarse).rot
        ups, aux, moves = greedy_rollout(network, params, env_params, pts, rot0)
        aux_dev = _angle(aux, jnp.broadcast_to(E.Z, aux.shape))
    ups = jnp.einsum("bki,kij->bkj", ups.reshape(b, k, 3), spins)  # back to the input frame: A_iᵀ u
    up = robust_mean(ups)
    spread = _angle(ups, up[:, None, :])  # (B, K): each copy against the consensus
    aux_dev = aux_dev.reshape(b, k)
    s2 = 2.0 * CONF_SIGMA_DEG**2
    return {"up": up, "ups": ups, "steps": moves.reshape(b, k)[:, 0],
            "confidence": jnp.exp(-(spread**2 + aux_dev**2) / s2).mean(axis=1),
            "agreement": jnp.exp(-spread**2 / s2).mean(axis=1),
            "self_check": jnp.exp(-aux_dev**2 / s2).mean(axis=1)}


class ModelPredictor:
    """A trained checkpoint (``eval.load_model``) as a jitted, batched predictor.

    Test-time augmentation, as ``eval.make_batch_eval``: copy ``i`` of a cloud (its own sample of
    points) is spun about the input's z axis by ``360°·i/K`` (a model whose episodes start from the
    input frame, ``env.start = "identity"``) or starts from the ``i mod 4``-th sign variant of its
    principal frame (``env.start = "pca"``); every copy is oriented by the greedy agent, the K
    predicted up vectors are turned back to the input frame and combined by ``eval.robust_mean``.

    Confidence: the mean over the copies of ``exp(-(d_i² + a_i²) / 2σ²)``, σ = 10°, where ``d_i``
    is the angle of copy i's prediction from the consensus (the TTA agreement, 0 when K = 1) and
    ``a_i`` the angle between the auxiliary head's up estimate at copy i's final state and +Z
    (the agent's own check that what it ended on looks upright).  Both parts are also returned
    (``agreement``, ``self_check``).  A model whose config sets ``eval.coarse`` starts every copy
    from that first guess (``eval.coarse_start``), as its validation did.
    """

    def __init__(self, checkpoint: str, which: str = "best", tta: int = 4):
        import jax

        from ..eval import load_model

        self.config, self.network, self.env_params, self.params, self.checkpoint = load_model(checkpoint, which)
        self.kind = self.config["model"]["kind"]
        self.n_points = int(self.config["env"]["n_points"])
        self.rotations = self.config["env"]["rotations"]
        self.tta = max(1, int(tta))
        self.coarse = self.config["eval"].get("coarse", "none")
        self._fn = jax.jit(functools.partial(_predict, self.network, self.env_params, self.kind, self.coarse))

    def __call__(self, clouds):
        import jax.numpy as jnp

        return self._fn(self.params, jnp.asarray(clouds, jnp.float32))
