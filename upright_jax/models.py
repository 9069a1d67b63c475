"""The model kinds behind one small interface: a loaded model turns a batch of clouds into up
vectors, their confidence and, for the kinds that have them, the next answers.

    model = from_config(config, network, env_params)      # eval.load_model gives the three
    out = model.orient(params, clouds)                    # clouds (B, K, n, 3): K copies of each
    out["up"] (B, 3), out["confidence"] (B,), out["alt_ups"] (B, K, A, 3) with alternatives=A

Every user of a model runs this: ``eval.make_batch_eval`` (evaluation, training's validation, the
experiments) and the orient tool (``orient.predict.ModelPredictor``).  One class per kind, chosen by
``model.kind`` once, here (``KINDS``):

- ``DirectionClassifier`` (``direction``, and its ensemble ``networks.DirectionEnsemble``, the
  shipped ``assets/models/orient``): one pass scores a grid of directions; its answer is the
  distribution's most probable one (``direction_ups``), with the next modes as alternatives.
- ``Agent`` (``actor_critic``, the shipped ``orient_agent`` and ``orient_tilted``): the paper's
  turning agent, its greedy episode (``greedy_rollout``) from an optional first guess
  (``coarse_start``).
- ``BaseNet`` (``basenet``, the paper's Table 1 baseline): one pass regresses the up vector.

Test-time augmentation is common to all: copy ``i`` of a cloud starts from the ``i mod 4``-th sign
variant of its principal frame (``env.SIGN_FLIPS``) for a model that sees clouds in that frame
(``uses_pca_frame``), or is spun about z by ``360°·i/K`` (the others); each copy is oriented, turned
back to the input frame, and the K ups are combined by ``robust_mean``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import chex
import jax
import jax.numpy as jnp
import numpy as np

from . import env as E

#: the width of the confidence, ``exp(-check² / 2σ²)``, in degrees (``orient.predict.CONF_SIGMA_DEG``)
SELF_CHECK_SIGMA_DEG = 10.0


@dataclasses.dataclass(frozen=True, eq=False)
class Model:
    """A loaded model of one kind (a subclass) and how it is run.

    ``network``: its Flax module; ``env_params``: the environment it was trained in (its
    ``rotations`` are also those ``eval.make_batch_eval`` draws samples under: ``replace(rotations=)``);
    ``settings``: what the kind needs beside the network (``from_config``); ``coarse``: the first
    guess it starts from (``eval.coarse``, ``COARSE_MODES``); ``n_points``: the points it was
    trained on.  Parameters are passed to ``orient``, so one model serves any checkpoint of its
    config."""

    network: Any
    env_params: E.EnvParams
    settings: dict = dataclasses.field(default_factory=dict)
    coarse: str = "none"
    n_points: int = 0

    kind: ClassVar[str] = ""

    @classmethod
    def settings_of(cls, config: dict) -> dict:
        """The settings of this kind in a config (none by default)."""
        return {}

    def replace(self, *, rotations: str | None = None, **changes) -> "Model":
        """A copy with some fields changed; ``rotations``: the environment's rotation sampler."""
        if rotations is not None:
            changes["env_params"] = changes.get("env_params", self.env_params).replace(rotations=rotations)
        return dataclasses.replace(self, **changes)

    @property
    def uses_pca_frame(self) -> bool:
        """Whether the copies start from sign variants of the principal frame (else spins about z)."""
        return self.env_params.start == "pca"

    def upper_half_coarse(self) -> str | None:
        """The first guess that keeps its answers to the input's upper half (for inputs tilted by
        less than 90°, ``orient --roughly-upright``): the model's own when it was trained under
        hemisphere rotations (+z already its prior), else None (it cannot)."""
        return self.coarse if self.env_params.rotations == "hemisphere" else None

    def axes_coarse(self) -> str | None:
        """The first guess that chooses among the input frame's six signed axes (``orient
        --axis-aligned``), or None where the kind has no such choice."""
        return None

    def orient_points(self, params, points: jax.Array, flips: jax.Array | None, alternatives: int) -> dict:
        """The kind's answer for clouds (M, n, 3), each seen in its principal frame times ``flips``
        (M, 3, 3; None for a model that does not use that frame): ``{"up" (M, 3), "check" (M,)
        in degrees, "moves" (M,)}``, and for a kind with alternatives and ``alternatives`` = A > 0
        ``"alt_ups" (M, A, 3)``, ``"alt_mass" (M, A)``; all in the clouds' frame."""
        raise NotImplementedError

    def orient(self, params, clouds: jax.Array, alternatives: int = 0) -> dict:
        """``clouds`` (B, K, n, 3), K copies of each cloud (the same points or K samples), to
        ``{"up" (B, 3), "ups" (B, K, 3), "check_deg" (B, K), "moves" (B, K)}`` and the confidence
        (``confidence``: ``confidence``, ``agreement``, ``self_check``, each (B,)).  ``check_deg``:
        the model's own check of its answer (0 for BaseNet).  ``alternatives`` = A > 0: a kind that
        has them also returns ``"alt_ups"`` (B, K, A, 3) in the input frame and ``"alt_mass"``
        (B, K, A), each copy's next answers (the others return none)."""
        b, k, n, _ = clouds.shape
        chex.assert_shape(clouds, (b, k, n, 3))
        flips = None
        if self.uses_pca_frame:
            spins = jnp.broadcast_to(jnp.eye(3, dtype=jnp.float32), (k, 3, 3))
            flips = jnp.asarray(E.SIGN_FLIPS)[jnp.arange(k) % 4]  # (K, 3, 3)
            flips = jnp.broadcast_to(flips, (b, k, 3, 3)).reshape(b * k, 3, 3)
        else:
            spins = jnp.stack([spin_z(i, k) for i in range(k)])  # (K, 3, 3)
        pts = jnp.einsum("bknj,kij->bkni", clouds, spins).reshape(b * k, n, 3)  # copy i: P A_iᵀ
        got = self.orient_points(params, pts, flips, alternatives)

        def per_cloud(x):  # (B·K, ...) → (B, K, ...)
            return x.reshape(b, k, *x.shape[1:])

        def answers(up: str, check: str, alt: str) -> dict:
            """One answer of every copy turned back to the input frame (A_iᵀ u), combined, with its
            copies' checks and, where the kind names them, their next answers."""
            ups = jnp.einsum("bki,kij->bkj", per_cloud(got[up]), spins)
            res = {"up": robust_mean(ups), "ups": ups, "check_deg": per_cloud(got[check])}
            if f"{alt}_ups" in got:
                res.update(alt_ups=jnp.einsum("bkai,kij->bkaj", per_cloud(got[f"{alt}_ups"]), spins),
                           alt_mass=per_cloud(got[f"{alt}_mass"]))
            return res

        out = {**answers("up", "check", "alt"), "moves": per_cloud(got["moves"])}
        if "axis_up" in got:  # the axis choice beside the answer (``DirectionClassifier``, ``with_axes``)
            ax = answers("axis_up", "axis_check", "axis_alt")
            out.update(axis_up=ax["up"], axis_confidence=confidence(ax)["confidence"],
                       **{f"axis_{key}": ax[key] for key in ("alt_ups", "alt_mass") if key in ax})
        return {**out, **confidence(out)}


class DirectionClassifier(Model):
    """``model.kind = "direction"``, one network or an ensemble of them: the distribution over a grid
    of directions, in the principal frame (``direction_ups``).  ``coarse``: ``"axis_upper"`` keeps
    the answer to the upper half, ``"input_axes"`` chooses it among the input frame's signed axes;
    any other first guess is the plain answer."""

    kind = "direction"

    @classmethod
    def settings_of(cls, config: dict) -> dict:
        return dict(config["direction"], directions=config["model"]["directions"])

    @property
    def uses_pca_frame(self) -> bool:
        return True

    def upper_half_coarse(self) -> str | None:
        return "axis_upper"

    def axes_coarse(self) -> str | None:
        return "input_axes"

    def orient_points(self, params, points, flips, alternatives):
        dist = direction_distribution(self.network, params, self.settings, points, flips)
        if self.coarse == "input_axes":
            got = axis_answers(*dist, alternatives)
        else:
            got = free_answers(*dist, upper=self.coarse == "axis_upper", alternatives=alternatives)
        out = {"up": got[0], "check": got[1], "moves": jnp.zeros(points.shape[0], jnp.int32)}
        if alternatives:
            out.update(alt_ups=got[2], alt_mass=got[3])
        if self.settings.get("with_axes") and self.coarse not in ("input_axes", "axis_upper"):
            # the axis choice too, for inputs whose own frame is evidence that up is an axis (the
            # orient tool decides per file: orient.geometry.axis_evidence)
            ax = axis_answers(*dist, alternatives)
            out.update(axis_up=ax[0], axis_check=ax[1])
            if alternatives:
                out.update(axis_alt_ups=ax[2], axis_alt_mass=ax[3])
        return out


class Agent(Model):
    """``model.kind = "actor_critic"``: the greedy episode (``greedy_rollout``) from the input frame
    or the principal frame (``env.start``), after the first guess ``coarse`` (``episode_start``).
    Its check: the angle between the auxiliary up head's estimate at the final state and +Z."""

    kind = "actor_critic"

    def upper_half_coarse(self) -> str | None:
        if self.coarse in ("axis", "axis_upper"):  # its axis head's choice, kept to the upper half
            return "axis_upper"
        return super().upper_half_coarse()

    def orient_points(self, params, points, flips, alternatives):
        rot0 = episode_start(self.network, params, self.env_params, self.coarse, points, flips)
        ups, aux, moves = greedy_rollout(self.network, params, self.env_params, points, rot0)
        return {"up": ups, "check": E.angle_deg(aux, jnp.broadcast_to(E.Z, aux.shape)), "moves": moves}


class BaseNet(Model):
    """``model.kind = "basenet"``: one pass regresses the up vector (the paper's Table 1 baseline);
    no check of its own (0) and no first guess."""

    kind = "basenet"

    @property
    def uses_pca_frame(self) -> bool:
        return False

    def orient_points(self, params, points, flips, alternatives):
        m = points.shape[0]
        return {"up": self.network.apply(params, points), "check": jnp.zeros(m), "moves": jnp.zeros(m, jnp.int32)}


#: ``model.kind`` → its class
KINDS: dict[str, type[Model]] = {c.kind: c for c in (DirectionClassifier, Agent, BaseNet)}


def from_config(config: dict, network, env_params: E.EnvParams, coarse: str | None = None) -> Model:
    """The model of a (loaded) config: its kind's class, its settings, its ``eval.coarse`` first guess
    (or ``coarse``) and its ``env.n_points``."""
    kind = config["model"]["kind"]
    if kind not in KINDS:
        raise ValueError(f"unknown model.kind {kind!r}; expected one of {sorted(KINDS)}")
    cls = KINDS[kind]
    return cls(network, env_params, cls.settings_of(config), coarse or config["eval"].get("coarse", "none"),
               int(config["env"]["n_points"]))


def confidence(o: dict) -> dict:
    """``Model.orient``'s ``up`` (B, 3), ``ups`` (B, K, 3) and ``check_deg`` (B, K) → ``confidence``,
    ``agreement`` and ``self_check``, each (B,): the mean over the copies of
    ``exp(-(d_i² + a_i²) / 2σ²)``, σ = ``SELF_CHECK_SIGMA_DEG``, where ``d_i`` is the angle of copy
    i's answer from the consensus (the TTA agreement, 0 when K = 1) and ``a_i`` its check; the two
    parts alone are ``agreement`` and ``self_check``."""
    ups, up = o["ups"], o["up"]
    spread = E.angle_deg(ups, up[:, None])  # (B, K): each copy against the consensus
    check = o["check_deg"]
    s2 = 2.0 * SELF_CHECK_SIGMA_DEG**2
    return {"confidence": jnp.exp(-(spread**2 + check**2) / s2).mean(axis=1),
            "agreement": jnp.exp(-spread**2 / s2).mean(axis=1),
            "self_check": jnp.exp(-check**2 / s2).mean(axis=1)}


# ----------------------------------------------------------------------------- test-time augmentation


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


# ----------------------------------------------------------------------------- the agent's episode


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

    from .a2c import encode_once_policy

    policy = encode_once_policy(network, params, state)  # an encode-once network: features turned per step

    def body(c):
        t, lstm, s, moves, aux, stopped = c
        if policy is None:
            lstm2, logits, _, up = network.apply(params, lstm, vobs(s))
        else:
            lstm2, logits, _, up = policy(lstm, s)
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
    _, _, _, up_last = network.apply(params, lstm, vobs(final)) if policy is None else policy(lstm, final)
    aux = jnp.where(stopped[:, None], aux, up_last)
    return final.up_pred, aux, moves


# ----------------------------------------------------------------------------- the direction classifier


#: the six signed axes of a frame, the candidates of ``direction_ups(axes=True)``
INPUT_AXES = np.concatenate([np.eye(3), -np.eye(3)]).astype(np.float32)


def direction_ups(network, params, settings: dict, points: jax.Array, flips: jax.Array, upper: bool = False,
                  axes: bool = False, alternatives: int = 0):
    """The direction classifier (``model.kind = "direction"``) on clouds (M, n, 3), each seen in
    its principal frame times ``flips`` (M, 3, 3): ``(up (M, 3) in the input frame, check (M,))``.
    The up is the distribution's most probable direction, refined as ``decode_direction`` does (mode
    0 of ``direction_modes``), and turned back into the input frame.  ``check``: its own check, in degrees, on the scale of the
    agent's (the orient tool's confidence is ``exp(-check² / 2σ²)``, σ = ``SELF_CHECK_SIGMA_DEG``):
    the check whose confidence is the probability mass within ``MASS_RADIUS_DEG`` (20°) of the answer, so 1
    when all of it is there and near 0.5 when it hesitates between up and down.

    ``upper``: the answer is kept to the input frame's upper half (for inputs known to be tilted
    by less than 90°, the paper's hemisphere protocol; ``eval.coarse = "axis_upper"``, the orient
    tool's ``--roughly-upright``): the directions whose up points below the horizon get no
    probability, and the rest is renormalised.

    ``axes``: the answer is one of the six signed axes of the input frame (``INPUT_AXES``; for
    files whose up is an axis of their own frame, such as models exported with another up
    convention or lying on a side: ``eval.coarse = "input_axes"``, the orient tool's
    ``--axis-aligned``), the one with the most probability within ``MASS_RADIUS_DEG`` of it, exactly; its
    check is that mass, as above.

    ``alternatives`` = A > 0 also returns ``(alt_ups (M, A, 3), alt_mass (M, A))``: the next A
    answers, in the input frame, with the probability within ``MASS_RADIUS_DEG`` of each: the next modes of
    the distribution at least 45° from the answer and from each other (``networks.direction_modes``),
    or with ``axes`` the next axes by mass."""
    rot0, logp, grid = direction_distribution(network, params, settings, points, flips)
    if axes:
        return axis_answers(rot0, logp, grid, alternatives)
    return free_answers(rot0, logp, grid, upper, alternatives)


#: the radius (degrees) within which the classifier's probability counts as an answer's mass
MASS_RADIUS_DEG = 20.0


def _mass_check(mass: jax.Array) -> jax.Array:
    """The check (degrees) whose confidence ``exp(-check² / 2σ²)`` is the probability ``mass``."""
    return SELF_CHECK_SIGMA_DEG * jnp.sqrt(-2.0 * jnp.log(jnp.clip(mass, 1e-6, 1.0)))


def axis_answers(rot0: jax.Array, logp: jax.Array, grid: jax.Array, alternatives: int = 0):
    """``direction_ups(axes=True)`` from a distribution (``direction_distribution``): the input
    frame's signed axis with the most probability within ``MASS_RADIUS_DEG`` of it, its check, and
    with ``alternatives`` = A the next A axes by mass and their masses."""
    # axis a of the input frame is rot0ᵀ a in the observed one
    near = jnp.einsum("mji,aj,di->mad", rot0, jnp.asarray(INPUT_AXES), grid) >= jnp.cos(jnp.radians(MASS_RADIUS_DEG))
    mass = jnp.einsum("md,mad->ma", jnp.exp(logp), near.astype(logp.dtype))  # (M, 6)
    best = jnp.argmax(mass, axis=-1)
    check = _mass_check(mass.max(-1))
    if alternatives:
        order = jnp.argsort(-mass, axis=-1)[:, 1: 1 + alternatives]  # argsort is stable: best is first
        return (jnp.asarray(INPUT_AXES)[best], check, jnp.asarray(INPUT_AXES)[order],
                jnp.take_along_axis(mass, order, axis=-1))
    return jnp.asarray(INPUT_AXES)[best], check


def free_answers(rot0: jax.Array, logp: jax.Array, grid: jax.Array, upper: bool = False, alternatives: int = 0):
    """``direction_ups`` without ``axes`` from a distribution: the most probable direction (kept
    to the upper half with ``upper``), its check, and the next modes as alternatives."""
    from .networks import direction_modes

    if upper:  # direction d is rot0 @ grid[d] in the input frame
        above = jnp.einsum("mij,dj->mdi", rot0, grid)[..., 2] >= 0.0
        logp = jnp.where(above, logp, -jnp.inf)
        logp = logp - jax.scipy.special.logsumexp(logp, axis=-1, keepdims=True)
    # mode 0 is decode_direction's answer and its mass; the later modes are the alternatives
    ups, masses = direction_modes(logp, grid, 1 + alternatives, radius_deg=MASS_RADIUS_DEG)
    check = _mass_check(masses[:, 0])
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
    from .networks import direction_grid, sign_averaged_logp

    m, n, _ = points.shape
    chex.assert_shape(flips, (m, 3, 3))
    grid_np = direction_grid(settings.get("directions", 3))
    grid = jnp.asarray(grid_np)
    rot0 = jnp.einsum("mij,mjk->mik", jax.vmap(E.pca_frame)(points), flips)
    obs = jnp.einsum("mni,mij->mnj", points, rot0)
    if settings.get("symmetrize", True):
        logp = sign_averaged_logp(lambda x: network.apply(params, x), obs, grid_np)
    else:
        logp = jax.nn.log_softmax(network.apply(params, obs), axis=-1)
    return rot0, logp, grid
