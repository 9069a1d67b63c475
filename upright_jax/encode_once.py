"""The encode-once encoders and their actor-critics (issue 33): an episode encodes its cloud once
and every step turns the features by the accumulated rotation instead of running the encoder on the
turned cloud.  Vector Neurons (``VNEncoder``), a PointNet in the cloud's principal frame
(``FrameEncoder``), their actor-critic (``VNActorCritic``), and the agent on the direction
classifier's distribution (``DirectionActorCritic``).  ``a2c.make_network`` builds them from a
config (``model.encoder_type``)."""

from __future__ import annotations

from typing import Sequence

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from .env import SIGN_FLIPS, pca_frame
from .networks import (SIGN_VECTORS, DirectionNet, FCStack, PointNetEncoder, argmax_points, decode_direction,
                       direction_grid, direction_sign_perms, sign_averaged_logp)

# ----------------------------------------------------------------------------- Vector Neurons


def vn_inputs(points: jax.Array, scales: Sequence[float] = ()) -> jax.Array:
    """(B, N, 3) → (B, N, 3, K): the vectors each point enters a Vector Neuron encoder with, as
    columns, all turning with the cloud (rows ``P R`` give columns ``Rᵀ v``, for a proper rotation):
    the point ``x``; the cloud's second-moment tensor applied to it, ``M x / tr M`` with
    ``M = mean xxᵀ``; and for each window width ``sigma`` of ``scales`` (``local_shape``'s Gaussian
    windows) the offset from the window's centroid ``o = (x − μ) / sigma``, the window's covariance
    applied to the point ``Σ x / sigma²`` and ``x × o``.  K = 2 + 3·len(scales).  A single input
    vector would not do: every VN channel of one vector is a multiple of it, so the per-point layers
    would be linear in ``x``.  Fixed (no parameters), without gradient."""
    chex.assert_rank(points, 3)
    p = jax.lax.stop_gradient(points)
    m = jnp.einsum("bni,bnj->bij", p, p) / p.shape[1]
    tr = jnp.trace(m, axis1=1, axis2=2)[:, None, None]
    chans = [p, jnp.einsum("bij,bnj->bni", m, p) / (tr + 1e-8)]
    if scales:
        sq = jnp.sum(p * p, axis=-1)
        d2 = jnp.maximum(sq[:, :, None] + sq[:, None, :] - 2.0 * jnp.einsum("bnd,bmd->bnm", p, p), 0.0)
        outer = (p[..., :, None] * p[..., None, :]).reshape(p.shape[:2] + (9,))
        for sigma in scales:
            w = jnp.exp(-0.5 * d2 / sigma**2)
            w = w / w.sum(-1, keepdims=True)
            mu = jnp.einsum("bnm,bmi->bni", w, p)
            m2 = jnp.einsum("bnm,bmk->bnk", w, outer).reshape(p.shape[:2] + (3, 3))
            cov = (m2 - mu[..., :, None] * mu[..., None, :]) / sigma**2
            off = (p - mu) / sigma
            chans += [off, jnp.einsum("bnij,bnj->bni", cov, p), jnp.cross(p, off)]
    out = jnp.stack(chans, axis=-1)
    chex.assert_shape(out, p.shape[:2] + (3, 2 + 3 * len(scales)))
    return out


def vn_leaky_relu(q: jax.Array, d: jax.Array, slope: float = 0.2, axis: int = -2) -> jax.Array:
    """Deng et al.'s VN-LeakyReLU on vectors ``q`` (their coordinates along ``axis``) with learned
    directions ``d``: where ``q·d < 0`` the part of ``q`` along ``d`` is removed (a fraction
    ``1 − slope`` of it).  The test and the division are by invariants, so the output turns with
    the input."""
    dot = jnp.sum(q * d, axis=axis, keepdims=True)
    dd = jnp.sum(d * d, axis=axis, keepdims=True)
    return q - (1.0 - slope) * jnp.where(dot < 0, dot / (dd + 1e-6), 0.0) * d


def _vn_relu_lead(q: jax.Array, d: jax.Array, slope: float) -> jax.Array:
    """``vn_leaky_relu`` with the coordinates on the leading axis (3, ...): the inner products as
    sums of three contiguous slabs.  XLA:CPU's reduction over a middle axis of size 3 is not
    vectorised: at the paper's size (4, 2048, 3, 341) the encoder's forward took 0.97 s with the
    coordinates second to last (2026-12-20, 2 busy CPU cores)."""
    dot = q[0] * d[0] + q[1] * d[1] + q[2] * d[2]
    dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    return q - ((1.0 - slope) * jnp.where(dot < 0, dot / (dd + 1e-6), 0.0))[None] * d


def vn_norms(v: jax.Array, axis: int = -2) -> jax.Array:
    """The lengths of vectors along ``axis``, with a gradient that stays finite at 0."""
    return jnp.sqrt(jnp.sum(v * v, axis=axis) + 1e-8)


def _vn_trunk(x: jax.Array, kernels, slope: float) -> jax.Array:
    """VN-linear + VN-LeakyReLU layers on (3, ..., C_in) vectors, each kernel (C_in, 2 C_out): the
    first C_out columns the linear map, the others the ReLU's directions."""
    for w in kernels:
        f = w.shape[1] // 2
        qd = x @ w
        x = _vn_relu_lead(qd[..., :f], qd[..., f:], slope)
    return x


def _vn_scores(x: jax.Array, w: jax.Array) -> jax.Array:
    """The last layer's max-pool score at every point, (3, B, n, I) → (B, n, C): ``q·d``, the
    linear map's output along its learned direction (an invariant)."""
    f = w.shape[1] // 2
    qd = x @ w
    q, d = qd[..., :f], qd[..., f:]
    return q[0] * d[0] + q[1] * d[1] + q[2] * d[2]


def vn_max_indices(x: jax.Array, kernels, slope: float, chunk: int = 256) -> jax.Array:
    """(3, B, N, K) inputs → (B, C) int: for each channel of the last layer, the point with the
    largest score (``_vn_scores``), the trunk run ``chunk`` points at a time (``lax.scan``, a running
    max, ``argmax_points``) so that no (B, N, C) activation is kept; no gradient."""
    x = jax.lax.stop_gradient(x)
    kernels = [jax.lax.stop_gradient(w) for w in kernels]
    _, b, n, k = x.shape
    score = lambda xc: _vn_scores(_vn_trunk(xc, kernels[:-1], slope), kernels[-1])
    if chunk <= 0 or n <= chunk or n % chunk:
        return argmax_points(score(x))[0]
    xs = jnp.moveaxis(x.reshape(3, b, n // chunk, chunk, k), 2, 0)  # (chunks, 3, B, chunk, K)
    c_out = kernels[-1].shape[1] // 2

    def body(c, xc):
        j, top, idx = c
        ci, ct = argmax_points(score(xc))
        better = ct > top
        return (j + 1, jnp.where(better, ct, top), jnp.where(better, ci + j * chunk, idx)), None

    init = (jnp.zeros((), jnp.int32), jnp.full((b, c_out), -jnp.inf, x.dtype), jnp.zeros((b, c_out), jnp.int32))
    (_, _, idx), _ = jax.lax.scan(body, init, xs)
    return idx


class VNEncoder(nn.Module):
    """A Vector Neuron encoder (Deng et al., ICCV 2021): per-point VN-linear layers (a linear map
    over channels, the same for the three coordinates; no bias) each followed by VN-LeakyReLU,
    then a pool over points, (B, N, 3) → (B, 3, C): C vectors as columns, C = ``features[-1]``.
    SO(3)-equivariant: the features of ``P R`` (rows) are ``Rᵀ F`` (``vn_inputs``, the layers and
    the pools all commute with the turn).  Each layer's linear map and its ReLU directions are one
    (C_in, 2 C_out) product.

    ``pool``: ``mean``, the mean over points of the last layer (plain autodiff: every point gets
    gradient); or ``max``, for each channel the last layer's linear output ``q`` at the point where
    it reaches furthest along its learned direction ``d`` (the largest ``q·d``, an invariant, so
    the choice turns with the cloud; a VN-MaxPool whose directions are the last ReLU's).  For
    ``max`` the winners are found without gradient (``vn_max_indices``, chunked over points) and
    the trunk is run again, with gradient, at the B·C winning points only, the rule
    ``pointnet_maxpool`` uses for the PointNet: its gradient is that of the max (a tie sends it to
    one of the tied points)."""

    features: Sequence[int] = (21, 42, 341)
    local_scales: Sequence[float] = ()
    pool: str = "mean"  # mean | max
    slope: float = 0.2

    @nn.compact
    def __call__(self, points: jax.Array) -> jax.Array:
        chex.assert_rank(points, 3)
        # the coordinates on the leading axis, (3, B, N, K): each layer is one product of
        # (3·B·N, C_in) rows, the inner products are sums of three slabs (_vn_relu_lead)
        x = jnp.moveaxis(vn_inputs(points, tuple(self.local_scales)), 2, 0)
        init = nn.initializers.variance_scaling(1.0, "fan_in", "normal")
        widths = (x.shape[-1],) + tuple(self.features)
        kernels = [self.param(f"vn_{i}", init, (a, 2 * f), jnp.float32)
                   for i, (a, f) in enumerate(zip(widths[:-1], self.features))]
        c = self.features[-1]
        if self.pool == "mean":
            out = _vn_trunk(x, kernels, self.slope).mean(axis=2)  # (3, B, C)
        elif self.pool == "max":
            idx = vn_max_indices(x, kernels, self.slope)  # (B, C)
            sel = jnp.take_along_axis(x, idx[None, :, :, None], axis=2)  # (3, B, C, K): channel c's winner
            h = _vn_trunk(sel, kernels[:-1], self.slope)  # (3, B, C, H)
            out = jnp.einsum("xbch,hc->xbc", h, kernels[-1][:, :c])  # channel c of q at its own winner
        else:
            raise ValueError(f"unknown VN pool {self.pool!r}; expected 'mean' or 'max'")
        out = jnp.moveaxis(out, 0, 1)  # (B, 3, C)
        chex.assert_shape(out, (points.shape[0], 3, c))
        return out


class FrameEncoder(nn.Module):
    """An encode-once encoder from the cloud's own principal frame (``model.encoder_type = "frame"``),
    (B, N, 3) → (B, 3, C): C vectors that turn with the cloud, as ``VNEncoder``'s do.

    The cloud is put in its principal frame F (``env.pca_frame``, a proper rotation) times each of
    the four proper sign flips S (``env.SIGN_FLIPS``: the eigen solver's signs are arbitrary); a
    PointNet and an FC stack read each of the four canonical clouds ``P F S`` and give C vectors in
    that frame, which are turned back into the input frame (``F S w``) and averaged over the
    flips.  The cloud ``P R`` has the frame ``Rᵀ F S'`` for some flip S', which only permutes the
    four canonical clouds, so its vectors are exactly ``Rᵀ`` times those of ``P`` (wherever the
    three spreads differ).  Any per-point network works in the canonical frame; this one is the
    PointNet the direction classifier reads its clouds with, in that same frame."""

    features: Sequence[int] = (64, 128, 256)
    fc: Sequence[int] = (256,)
    vectors: int = 32
    local_scales: Sequence[float] = ()
    norm: str = "layer"

    @nn.compact
    def __call__(self, points: jax.Array) -> jax.Array:
        chex.assert_rank(points, 3)
        b, n, _ = points.shape
        frames = jnp.einsum("bij,sjk->bsik", jax.vmap(pca_frame)(points), jnp.asarray(SIGN_FLIPS))  # (B, 4, 3, 3)
        canon = jnp.einsum("bnj,bsjk->bsnk", points, frames).reshape(b * 4, n, 3)  # rows P F S
        g = PointNetEncoder(tuple(self.features), local_scales=tuple(self.local_scales), name="encoder")(canon)
        g = FCStack(tuple(self.fc), self.norm, name="fc")(g)
        # in each canonical frame; no bias: the four flips of a constant vector sum to zero
        w = nn.Dense(3 * self.vectors, use_bias=False, name="vectors")(g).reshape(b, 4, self.vectors, 3)
        out = jnp.einsum("bsjk,bsck->bjc", frames, w) / 4.0  # F S w, averaged over the flips
        chex.assert_shape(out, (b, 3, self.vectors))
        return out


def turn_features(feats: jax.Array, rot: jax.Array) -> jax.Array:
    """(B, 3, C) features of the input cloud → those of the observed cloud ``P R`` (``env.observe``):
    ``Rᵀ F``, one 3×3 product per channel."""
    return jnp.einsum("bji,bjc->bic", rot, feats)


class VNActorCritic(nn.Module):
    """The actor-critic with an encode-once encoder (``model.encoder_type = "vn"``: a Vector
    Neuron encoder, ``VNEncoder``; ``"frame"``: ``FrameEncoder``, a PointNet in the cloud's own
    principal frame) whose features turn with the cloud, so an episode encodes its
    cloud once (``encode``) and every step turns the features by the accumulated rotation
    (``step``; ``a2c.rollout``, ``models.greedy_rollout``).  The heads read the turned features in the
    observed frame: their coordinates (the policy's move depends on the current orientation, so
    they cannot be invariant) and their lengths (invariant), then the FC stack, the LSTM and the
    heads as in ``ActorCritic``.  ``__call__(carry, points)`` encodes the observed cloud itself (the
    same outputs to float tolerance; the warm start and the coarse first guess use it)."""

    num_actions: int
    encoder: Sequence[int] = (21, 42, 341)
    fc: Sequence[int] = (512, 256, 128)
    lstm: int = 128
    norm: str = "layer"
    axis_head: bool = False
    local_scales: Sequence[float] = ()
    pool: str = "mean"
    encoder_type: str = "vn"  # vn (VNEncoder) | frame (FrameEncoder: model.frame_vectors vectors)
    frame_vectors: int = 32

    encode_once = True  # a class attribute, not a field: a2c.rollout and models.greedy_rollout test it

    def setup(self):
        if self.encoder_type == "frame":
            self.vn = FrameEncoder(tuple(self.encoder), vectors=self.frame_vectors, local_scales=tuple(self.local_scales),
                                   norm=self.norm)
        else:
            self.vn = VNEncoder(tuple(self.encoder), tuple(self.local_scales), self.pool)
        self.fc_stack = FCStack(tuple(self.fc), self.norm)
        if self.axis_head:
            self.axis_dense = nn.Dense(6)
        self.lstm_cell = nn.OptimizedLSTMCell(self.lstm, bias_init=nn.initializers.zeros)
        self.actor = nn.Dense(self.num_actions, kernel_init=nn.initializers.normal(0.01),
                              bias_init=nn.initializers.zeros)
        self.critic = nn.Dense(1, kernel_init=nn.initializers.normal(1.0 / np.sqrt(self.lstm)),
                               bias_init=nn.initializers.zeros)
        self.up_head = nn.Dense(3)

    def initial_carry(self, batch: int):
        z = jnp.zeros((batch, self.lstm), jnp.float32)
        return (z, z)

    def encode(self, points: jax.Array) -> jax.Array:
        """(B, N, 3) → (B, 3, C): the features of ``points`` in their own frame."""
        chex.assert_rank(points, 3)
        chex.assert_type(points, jnp.float32)
        return self.vn(points)

    def heads(self, carry, feats: jax.Array):
        """The read-out of features in the observed frame (B, 3, C) → ``(carry, logits, value, up)``."""
        b = feats.shape[0]
        x = jnp.concatenate([feats.reshape(b, -1), vn_norms(feats, axis=1)], axis=-1)
        feat = self.fc_stack(x)
        if self.axis_head:
            self.sow("intermediates", "axis_logits", self.axis_dense(feat))
        carry, h = self.lstm_cell(carry, feat)
        logits = self.actor(h)
        value = self.critic(h)[:, 0]
        up = self.up_head(h)
        up = up / (jnp.linalg.norm(up, axis=-1, keepdims=True) + 1e-6)
        chex.assert_shape(logits, (b, self.num_actions))
        return carry, logits, value, up

    def step(self, carry, feats: jax.Array, rot: jax.Array):
        """One step from the input cloud's features (``encode``) and the accumulated rotations
        ``rot`` (B, 3, 3): the same as ``__call__`` on the observed cloud ``P R``."""
        chex.assert_shape(rot, (feats.shape[0], 3, 3))
        return self.heads(carry, turn_features(feats, rot))

    def __call__(self, carry, points: jax.Array):
        return self.heads(carry, self.encode(points))



class DirectionActorCritic(nn.Module):
    """The agent on a direction classifier (``model.encoder_type = "direction"``): an encode-once
    actor-critic whose per-shape feature is the classifier's distribution over up directions.

    ``encode`` puts the cloud in its principal frame F (``env.pca_frame``), runs the direction
    classifier's network (``DirectionNet``: PointNet and FC, one logit per direction of
    ``direction_grid``) on it and returns ``(F, logp)``: ``logp[d]`` the log-probability that up is
    ``F g_d``.  Evaluation averages the eight sign flips of the frame (as the classifier's
    ``direction.symmetrize``), so the distribution of the cloud ``P R`` is exactly that of ``P``
    turned by ``Rᵀ`` (the frame of ``P R`` is ``Rᵀ F`` times a flip, which only permutes the grid);
    training draws one flip per episode, and may turn F by a small rotation (``direction.jitter_deg``),
    as the classifier's trainer does.  A step turns the feature by the accumulated rotation, one
    3×3 product (``step``: ``(Rᵀ F, logp)``).

    The heads read, in the observed frame: the distribution's refined mode (``decode_direction``)
    and its mass; the same restricted to the half-sphere above the start frame's horizon (the
    start's ẑ, ``Rᵀ ẑ``, is known to the agent: its own turns); for each action, the angle between
    the up its move would bring to ẑ and the mode (both modes) and the expected angle under the
    distribution.  These go through an FC stack and the LSTM to the actor and the critic; the actor's
    logits also get the angles themselves, each times a learned weight (``-w·angle``, starting at
    the greedy move toward the mode), so the policy starts as the oracle would act if up were at
    the mode.  ``up`` (the auxiliary estimate) is the mode."""

    num_actions: int
    moves: tuple  # (A-1, 3, 3) the action set's rotations (env.move_rotations), as nested tuples
    encoder: Sequence[int] = (64, 128, 512)
    fc: Sequence[int] = (512, 256)
    head_fc: Sequence[int] = (128,)
    lstm: int = 128
    norm: str = "layer"
    pool: str = "max_mean"
    local_scales: Sequence[float] = ()
    directions: int = 3

    encode_once = True
    direction_encoder = True  # a2c: the trainer adds the classifier's cross-entropy on ``encode``

    def setup(self):
        self.classifier = DirectionNet(num_directions=len(direction_grid(self.directions)), encoder=tuple(self.encoder),
                                       fc=tuple(self.fc), norm=self.norm, pool=self.pool,
                                       local_scales=tuple(self.local_scales))
        self.head_stack = FCStack(tuple(self.head_fc), self.norm)
        self.lstm_cell = nn.OptimizedLSTMCell(self.lstm, bias_init=nn.initializers.zeros)
        self.actor = nn.Dense(self.num_actions, kernel_init=nn.initializers.normal(0.01),
                              bias_init=nn.initializers.zeros)
        self.critic = nn.Dense(1, kernel_init=nn.initializers.normal(1.0 / np.sqrt(self.lstm)),
                               bias_init=nn.initializers.zeros)
        # per degree, on the angles to the mode, to the upper mode and expected (see the docstring)
        self.angle_weights = self.param("angle_weights", lambda k: jnp.array([0.5, 0.5, 0.0], jnp.float32))

    def initial_carry(self, batch: int):
        z = jnp.zeros((batch, self.lstm), jnp.float32)
        return (z, z)

    def encode(self, points: jax.Array, signs: jax.Array | None = None, jitter: jax.Array | None = None):
        """(B, N, 3) → ``(F (B, 3, 3), logp (B, D))`` (see the class).  ``signs`` (B,) int: the one
        sign flip (``SIGN_VECTORS``) each cloud is seen in (training); None averages all eight.
        ``jitter`` (B, 3, 3): rotations F is turned by before the cloud is read (training)."""
        chex.assert_rank(points, 3)
        chex.assert_type(points, jnp.float32)
        b = points.shape[0]
        frame = jax.vmap(pca_frame)(points)
        if jitter is not None:
            chex.assert_shape(jitter, (b, 3, 3))
            frame = jnp.einsum("bij,bjk->bik", frame, jitter)
        canon = jnp.einsum("bnj,bjk->bnk", points, frame)
        grid = direction_grid(self.directions)
        if signs is None:
            logp = sign_averaged_logp(self.classifier, canon, grid)
        else:  # the one flip s of each cloud, mapped back onto the grid as sign_averaged_logp maps each
            chex.assert_shape(signs, (b,))
            perms = jnp.asarray(direction_sign_perms(grid))
            logp_s = jax.nn.log_softmax(self.classifier(canon * jnp.asarray(SIGN_VECTORS)[signs][:, None, :]), axis=-1)
            logp = jnp.take_along_axis(logp_s, perms[signs], axis=-1)
        chex.assert_shape(logp, (b, len(grid)))
        return frame, logp

    def heads(self, carry, feats, start_z: jax.Array):
        """``feats`` ``(F, logp)`` in the observed frame, ``start_z`` (B, 3) the start frame's ẑ in
        it → ``(carry, logits, value, up)``."""
        frame, logp = feats
        b = logp.shape[0]
        grid = jnp.asarray(direction_grid(self.directions))
        dirs = jnp.einsum("bij,dj->bdi", frame, grid)  # (B, D, 3) in the observed frame
        p = jnp.exp(logp)
        # where each action would put the current ẑ: the up it brings to ẑ is M_a ẑ (stop: ẑ)
        zs = jnp.concatenate([jnp.asarray(self.moves, jnp.float32)[:, :, 2], jnp.array([[0.0, 0.0, 1.0]])], 0)

        def angle(c):  # degrees; the clip keeps arccos's gradient finite at ±1
            return jnp.degrees(jnp.arccos(jnp.clip(c, -1.0 + 1e-6, 1.0 - 1e-6)))

        def mode_of(lp):
            u = jnp.einsum("bij,bj->bi", frame, decode_direction(lp, grid))
            mass = (jnp.exp(lp) * (jnp.einsum("bdi,bi->bd", dirs, u) >= np.cos(np.radians(20.0)))).sum(-1)
            ang = angle(u @ zs.T)  # (B, A)
            return u, mass, ang

        u, mass, ang = mode_of(logp)
        above = jnp.einsum("bdi,bi->bd", dirs, start_z) >= 0.0
        lp_up = jnp.where(above, logp, -jnp.inf)
        lp_up = lp_up - jax.scipy.special.logsumexp(lp_up, axis=-1, keepdims=True)
        u_up, mass_up, ang_up = mode_of(lp_up)
        ang_exp = jnp.einsum("bd,bda->ba", p, angle(dirs @ zs.T))
        x = jnp.concatenate([u, mass[:, None], u_up, mass_up[:, None], start_z,
                             ang / 30.0, ang_up / 30.0, ang_exp / 30.0], axis=-1)
        carry, h = self.lstm_cell(carry, self.head_stack(x))
        w = self.angle_weights
        logits = self.actor(h) - w[0] * ang - w[1] * ang_up - w[2] * ang_exp
        value = self.critic(h)[:, 0]
        chex.assert_shape(logits, (b, self.num_actions))
        return carry, logits, value, u

    def step(self, carry, feats, rot: jax.Array):
        """One step from the start cloud's ``encode`` and the accumulated rotations ``rot`` (B, 3, 3)."""
        frame, logp = feats
        chex.assert_shape(rot, (logp.shape[0], 3, 3))
        return self.heads(carry, (jnp.einsum("bji,bjk->bik", rot, frame), logp), rot[:, 2, :])

    def __call__(self, carry, points: jax.Array, rot: jax.Array | None = None):
        """On the observed cloud itself; ``rot`` (B, 3, 3): the turn from the start (default: none,
        the observed cloud is the start)."""
        if rot is None:
            rot = jnp.broadcast_to(jnp.eye(3, dtype=jnp.float32), (points.shape[0], 3, 3))
        return self.heads(carry, self.encode(points), rot[:, 2, :])

