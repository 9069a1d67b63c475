"""Flax networks: the PointNet encoder, the PointNet-LSTM actor-critic, the encode-once encoders
(Vector Neurons; a PointNet in the cloud's principal frame) and their actor-critic, the supervised
BaseNet and the direction classifier (the full-sphere first stage)."""

from __future__ import annotations

from typing import Sequence

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from .env import SIGN_FLIPS, pca_frame


def _norm(kind: str):
    if kind == "layer":
        return nn.LayerNorm()
    if kind == "none":
        return lambda x: x
    raise ValueError(f"unknown norm {kind!r}; expected 'layer' or 'none'")


def max_product(x: jax.Array, kernel: jax.Array, chunk: int = 128) -> tuple[jax.Array, jax.Array]:
    """``(argmax, max)`` over the points of ``x @ kernel``, (B, N, I) × (I, C) → two (B, C), the
    product computed ``chunk`` points at a time (``lax.scan``) with a running max, so that its
    output never leaves the cache: for the paper's (4, 2048, 128) × (128, 1024) that took 26 ms
    against 55 ms in one product (2026-12-13, 2 CPU cores).  Exact; a tie keeps the earlier point.
    One product when ``chunk`` is 0 or does not divide N."""
    b, n, i = x.shape
    if chunk <= 0 or n <= chunk or n % chunk:
        return argmax_points(x @ kernel)
    xs = jnp.swapaxes(x.reshape(b, n // chunk, chunk, i), 0, 1)  # (chunks, B, chunk, I)

    def body(c, xc):
        j, top, idx = c
        ci, ct = argmax_points(xc @ kernel)
        better = ct > top
        return (j + 1, jnp.where(better, ct, top), jnp.where(better, ci + j * chunk, idx)), None

    init = (jnp.zeros((), jnp.int32), jnp.full((b, kernel.shape[1]), -jnp.inf, x.dtype),
            jnp.zeros((b, kernel.shape[1]), jnp.int32))
    (_, top, idx), _ = jax.lax.scan(body, init, xs)
    return idx, top


def argmax_points(pre: jax.Array) -> tuple[jax.Array, jax.Array]:
    """``(argmax, max)`` of (B, N, C) over the points axis, each (B, C): a pairwise tree of
    log2(N) elementwise passes (the halves compared, the larger kept with its index).  Exact; a
    tie goes to one of the tied points.  XLA:CPU's two-operand argmax reduction over a non-minor
    axis is not vectorised: for the paper's (4, 2048, 1024) it took 93 ms against 10 ms for the
    tree, which XLA also fuses into the matrix product (2026-12-13, 2 CPU cores)."""
    n = pre.shape[1]
    size = 1 << max(n - 1, 0).bit_length()
    if size != n:  # pad the points to a power of two with -inf, which never wins
        pre = jnp.pad(pre, ((0, 0), (0, size - n), (0, 0)), constant_values=-jnp.inf)
    idx = None
    while pre.shape[1] > 1:
        h = pre.shape[1] // 2
        a, b = pre[:, :h], pre[:, h:]
        keep = a >= b
        if idx is None:
            first = jnp.arange(h, dtype=jnp.int32)[None, :, None]
            idx = jnp.where(keep, first, first + h)
        else:
            idx = jnp.where(keep, idx[:, :h], idx[:, h:])
        pre = jnp.maximum(a, b)
    if idx is None:  # one point
        idx = jnp.zeros(pre.shape[:1] + pre.shape[2:], jnp.int32)[:, None]
    return idx[:, 0], pre[:, 0]


def pointnet_maxpool(points: jax.Array, layers) -> jax.Array:
    """A PointNet trunk and its max-pool: ``max_n relu(... relu(points[b, n] @ k0 + b0) ... @ kL + bL)``,
    (B, N, 3) → (B, C), ``layers`` the ((kernel, bias), ...) of every per-point layer.

    The same value as the plain composition, with a cheaper exact gradient.  Only the point that
    wins the max-pool in each channel receives gradient.  When there are fewer channels C than
    points N, the backward pass recomputes the trunk at those B·C winning points only (their rows
    of ``points``, saved with the winners' indices) instead of differentiating every layer at all
    N points; otherwise it recomputes the hidden layers at every point and gathers the last
    layer's winning rows.  Either way the residuals are the cloud and the indices, not the
    (B, N, I) activations, which also makes a ``lax.scan`` over steps cheaper to reverse.  Against
    the rule before (2026-12-13 to 16: autodiff through the hidden layers at every point, a custom
    rule for the last layer only), the paper's 3→64→128→1024 on 2048 points differentiates its
    hidden layers at 1024 points instead of 2048 (0.628 against 0.645 GFLOP a step) and no longer
    saves 6 MB of activations a step: its whole update took 0.624 s against 0.750 s (batch 4,
    ``bench_train``'s ``before`` row, 2026-12-16, 2 CPU cores), mostly for the memory.  The second
    branch recomputes the hidden layers (3× their forward instead of 2×) to keep the residuals
    small; ``quick`` (256 points, 256 channels) took 0.577 s against 0.639 s.  Ties in the max send
    the whole gradient to one of the tied points (autodiff of ``jnp.max`` splits it).  relu is monotone and the bias is the same for every
    point, so the max of relu(x W + b) is relu(max(x W) + b): the pool runs on the bare product
    (``max_product``)."""
    return _pointnet_maxpool(points, _as_layers(layers))


@jax.custom_vjp
def _pointnet_maxpool(points: jax.Array, layers: tuple) -> jax.Array:
    return _pm_fwd(points, layers)[0]


def _as_layers(layers) -> tuple:
    """``layers`` as a tuple of (kernel, bias) tuples: the cotangent's container must match."""
    return tuple((k, b) for k, b in layers)


def _hidden(x: jax.Array, layers) -> jax.Array:
    for k, b in layers:
        x = nn.relu(x @ k + b)
    return x


def _pm_fwd(points, layers):
    kernel, bias = layers[-1]
    idx, top = max_product(_hidden(points, layers[:-1]), kernel)  # (B, C)
    top = top + bias
    return nn.relu(top), (points, layers, idx, top)


def _pm_bwd(res, g):
    points, layers, idx, top = res
    g = jnp.where(top > 0, g, 0.0)  # (B, C)
    b_idx = jnp.broadcast_to(jnp.arange(points.shape[0])[:, None], idx.shape)
    kernel, bias = layers[-1]
    if idx.shape[1] < points.shape[1]:  # fewer channels than points: the trunk at the winners only
        p_sel = jnp.take_along_axis(points, idx[..., None], axis=1)  # (B, C, 3): each channel's winner

        def winners(p_sel, layers):  # channel c of the trunk at its own winning point, before the relu
            return jnp.einsum("bci,ic->bc", _hidden(p_sel, layers[:-1]), layers[-1][0]) + layers[-1][1]

        _, vjp = jax.vjp(winners, p_sel, layers)
        d_sel, d_layers = vjp(g)
        return jnp.zeros_like(points).at[b_idx, idx].add(d_sel), d_layers
    # otherwise the hidden layers at every point, recomputed, and the last layer's gathered rows
    x, vjp = jax.vjp(_hidden, points, layers[:-1])
    x_sel = jnp.take_along_axis(x, idx[..., None], axis=1)  # (B, C, I)
    d_x = jnp.zeros_like(x).at[b_idx, idx].add(g[..., None] * kernel.T[None])
    d_points, d_hidden = vjp(d_x)
    return d_points, (*d_hidden, (jnp.einsum("bci,bc->ic", x_sel, g), g.sum(0)))


_pointnet_maxpool.defvjp(_pm_fwd, _pm_bwd)


class DenseParams(nn.Module):
    """The kernel and bias of an ``nn.Dense`` (same names, shapes and initialisers), for a
    layer that a custom rule applies."""

    features: int

    @nn.compact
    def __call__(self, in_features: int):
        kernel = self.param("kernel", nn.initializers.lecun_normal(), (in_features, self.features), jnp.float32)
        bias = self.param("bias", nn.initializers.zeros, (self.features,), jnp.float32)
        return kernel, bias


def local_shape(points: jax.Array, scales: Sequence[float]) -> jax.Array:
    """(B, N, 3) → (B, N, 9 S): what the surface looks like around each point, from a Gaussian
    window of width ``sigma`` for each of the S ``scales`` (in the cloud's units; clouds have unit
    radius): the point's offset from the window's weighted centroid, divided by ``sigma`` (3), and
    the window's covariance divided by ``sigma²`` (its six distinct entries).  The covariance holds
    the local normal (its least eigenvector) and whether the surface there is flat, an edge or a
    blob (its spread), the cues that a flat base, a leg or a rim give; a PointNet's per-point
    layers see one point at a time and miss them.  Fixed features (no parameters), computed on the observed cloud and
    without gradient: (B, N, N) weights, then one product with the points and their squares."""
    chex.assert_rank(points, 3)
    p = jax.lax.stop_gradient(points)
    sq = jnp.sum(p * p, axis=-1)
    d2 = jnp.maximum(sq[:, :, None] + sq[:, None, :] - 2.0 * jnp.einsum("bnd,bmd->bnm", p, p), 0.0)
    outer = (p[..., :, None] * p[..., None, :]).reshape(p.shape[:2] + (9,))
    iu = np.triu_indices(3)
    out = []
    for sigma in scales:
        w = jnp.exp(-0.5 * d2 / sigma**2)
        w = w / w.sum(-1, keepdims=True)  # each row includes its own point: never empty
        mu = jnp.einsum("bnm,bmi->bni", w, p)
        m2 = jnp.einsum("bnm,bmk->bnk", w, outer).reshape(p.shape[:2] + (3, 3))
        cov = (m2 - mu[..., :, None] * mu[..., None, :]) / sigma**2
        out += [(p - mu) / sigma, cov[..., iu[0], iu[1]]]
    out = jnp.concatenate(out, axis=-1)
    chex.assert_shape(out, p.shape[:2] + (9 * len(scales),))
    return out


def knn_indices(points: jax.Array, k: int) -> jax.Array:
    """(B, N, 3) → (B, N, k) int: each point's ``k`` nearest points of its own cloud, itself
    first (distance 0), by Euclidean distance; no gradient flows through the choice."""
    chex.assert_rank(points, 3)
    if not 1 <= k <= points.shape[1]:
        raise ValueError(f"model.edge_k = {k} must lie in [1, {points.shape[1]}] (the points per cloud)")
    p = jax.lax.stop_gradient(points)
    sq = jnp.sum(p * p, axis=-1)
    d2 = sq[:, :, None] + sq[:, None, :] - 2.0 * jnp.einsum("bnd,bmd->bnm", p, p)
    d2 = d2.at[:, jnp.arange(p.shape[1]), jnp.arange(p.shape[1])].set(-1.0)  # itself first, whatever the rounding
    return jax.lax.top_k(-d2, k)[1]


@jax.custom_vjp
def neighbour_max(feat: jax.Array, idx: jax.Array) -> jax.Array:
    """``out[b, i, c] = max_k feat[b, idx[b, i, k], c]``, (B, N, C) and (B, N, k) → (B, N, C).
    Its gradient goes to the winning neighbour alone, a scatter of (B, N, C) values instead of
    autodiff's (B, N, k, C) (the same gradient but for ties, where autodiff splits it): on 2 CPU
    cores the plain gather's backward pass cost more than the PointNet's."""
    return _nm_fwd(feat, idx)[0]


def _nm_fwd(feat, idx):
    g = jax.vmap(lambda t, i: t[i])(feat, idx)  # (B, N, k, C)
    arg = jnp.argmax(g, axis=2)  # (B, N, C)
    src = jnp.take_along_axis(idx, arg, axis=2)  # (B, N, C): the winner's index in the cloud
    return g.max(axis=2), (src, feat.shape[1])


def _nm_bwd(res, g):
    src, n = res
    b, _, c = src.shape
    bi = jnp.broadcast_to(jnp.arange(b)[:, None, None], src.shape)
    ci = jnp.broadcast_to(jnp.arange(c)[None, None, :], src.shape)
    return jnp.zeros((b, n, c), g.dtype).at[bi, src, ci].add(g), None


neighbour_max.defvjp(_nm_fwd, _nm_bwd)


class EdgeConv(nn.Module):
    """DGCNN's edge convolution (Wang et al. 2019) on a fixed kNN graph: for each point i,
    ``max_j mlp([x_i, x_j - x_i])`` over its ``k`` nearest points j, (B, N, F) → (B, N, features[-1]).
    The first layer of the MLP on the concatenation is computed as two products, one per point for
    ``x_i`` and one for ``x_j`` gathered afterwards (``[x_i, x_j - x_i] W = x_i (W_a - W_b) + x_j W_b``,
    the same function with the two halves as free parameters), so only the later layers run per
    edge."""

    features: Sequence[int] = (64, 64)

    @nn.compact
    def __call__(self, x: jax.Array, idx: jax.Array) -> jax.Array:
        chex.assert_rank([x, idx], [3, 3])
        chex.assert_equal_shape_prefix([x, idx], 2)
        f0 = self.features[0]
        centre = nn.Dense(f0, name="centre")(x)  # (B, N, f0)
        nb = nn.Dense(f0, use_bias=False, name="neighbour")(x)
        if len(self.features) == 1:  # relu is monotone: max_j relu(c_i + n_j) = relu(c_i + max_j n_j)
            return nn.relu(centre + neighbour_max(nb, idx))
        nb = jax.vmap(lambda t, i: t[i])(nb, idx)  # (B, N, k, f0)
        h = nn.relu(centre[:, :, None, :] + nb)
        for j, f in enumerate(self.features[1:]):
            h = nn.relu(nn.Dense(f, name=f"Dense_{j}")(h))
        return h.max(axis=2)


class PointNetEncoder(nn.Module):
    """Shared per-point MLP (e.g. 3→64→128→1024) with ReLU, then a max-pool over points.

    ``sparse_grad``: the layers and the max-pool are ``pointnet_maxpool`` (same values, a
    cheaper exact gradient); False uses plain autodiff.  Both have the same parameters.
    ``pool = "max_mean"`` always uses plain autodiff (the mean sends gradient to every point).
    """

    features: Sequence[int] = (64, 128, 1024)
    sparse_grad: bool = True
    pool: str = "max"  # max | max_mean: the mean over points of the last layer concatenated to its max
    local_scales: Sequence[float] = ()  # local_shape's features at these scales beside each point's coordinates
    edge: Sequence[int] = ()  # an EdgeConv of these widths on the kNN graph, its output beside each point's input
    edge_k: int = 16

    @nn.compact
    def __call__(self, points: jax.Array) -> jax.Array:
        chex.assert_rank(points, 3)  # (B, N, 3)
        xyz = points
        if self.local_scales:
            points = jnp.concatenate([points, local_shape(xyz, self.local_scales)], axis=-1)
        if self.edge:
            e = EdgeConv(tuple(self.edge), name="edge")(points, knn_indices(xyz, self.edge_k))
            points = jnp.concatenate([points, e], axis=-1)
        if self.pool == "max" and self.sparse_grad:
            widths = (points.shape[-1],) + tuple(self.features)
            layers = tuple(DenseParams(f, name=f"Dense_{i}")(w) for i, (w, f) in enumerate(zip(widths, self.features)))
            return pointnet_maxpool(points, layers)
        x = points
        for f in self.features[:-1]:
            x = nn.relu(nn.Dense(f)(x))
        n = len(self.features) - 1
        if self.pool == "max":
            return jnp.max(nn.relu(nn.Dense(self.features[-1], name=f"Dense_{n}")(x)), axis=1)
        if self.pool == "max_mean":
            x = nn.relu(nn.Dense(self.features[-1], name=f"Dense_{n}")(x))
            return jnp.concatenate([x.max(axis=1), x.mean(axis=1)], axis=-1)
        raise ValueError(f"unknown model.pool {self.pool!r}; expected 'max' or 'max_mean'")


class FCStack(nn.Module):
    """Dense, norm, ReLU per layer.  ``dropout`` (model.dropout): the fraction of each layer's
    outputs zeroed in training, as PointNet's classifier does; only when ``dropout_key`` is given
    (the trainers), so evaluation and the orient tool are deterministic and no parameter is added."""

    features: Sequence[int] = (512, 256, 128)
    norm: str = "layer"
    dropout: float = 0.0

    @nn.compact
    def __call__(self, x: jax.Array, dropout_key: jax.Array | None = None) -> jax.Array:
        for i, f in enumerate(self.features):
            x = nn.relu(_norm(self.norm)(nn.Dense(f)(x)))
            if self.dropout > 0 and dropout_key is not None:
                keep = jax.random.bernoulli(jax.random.fold_in(dropout_key, i), 1.0 - self.dropout, x.shape)
                x = jnp.where(keep, x / (1.0 - self.dropout), 0.0)
        return x


class ActorCritic(nn.Module):
    """PointNet features fused over time by an LSTM; an actor (one logit per action) and a critic."""

    num_actions: int
    encoder: Sequence[int] = (64, 128, 1024)
    fc: Sequence[int] = (512, 256, 128)
    lstm: int = 128
    norm: str = "layer"
    remat: bool = False
    sparse_grad: bool = True
    axis_head: bool = False  # sow "axis_logits" (B, 6): which signed axis of the observed frame is up
    local_scales: Sequence[float] = ()  # model.local_scales: local_shape's features per point
    edge: Sequence[int] = ()  # model.edge: an EdgeConv before the PointNet (PointNetEncoder)
    edge_k: int = 16

    def initial_carry(self, batch: int):
        z = jnp.zeros((batch, self.lstm), jnp.float32)
        return (z, z)

    @nn.compact
    def __call__(self, carry, points: jax.Array):
        """``carry``: LSTM (c, h), each (B, lstm); ``points``: (B, N, 3).

        Returns ``(carry, logits (B, A), value (B,), up (B, 3))``; ``up`` is an auxiliary estimate
        of the up vector in the observed frame.
        """
        chex.assert_rank(points, 3)
        chex.assert_type(points, jnp.float32)
        enc_cls = nn.remat(PointNetEncoder) if self.remat else PointNetEncoder
        feat = enc_cls(self.encoder, self.sparse_grad, local_scales=tuple(self.local_scales), edge=tuple(self.edge),
                       edge_k=self.edge_k, name="encoder")(points)
        feat = FCStack(self.fc, self.norm, name="fc")(feat)
        if self.axis_head:  # read with apply(..., mutable=["intermediates"]); see a2c.axis_targets
            self.sow("intermediates", "axis_logits", nn.Dense(6, name="axis_head")(feat))
        carry, h = nn.OptimizedLSTMCell(self.lstm, bias_init=nn.initializers.zeros, name="lstm")(carry, feat)
        logits = nn.Dense(self.num_actions, kernel_init=nn.initializers.normal(0.01),
                          bias_init=nn.initializers.zeros, name="actor")(h)
        value = nn.Dense(1, kernel_init=nn.initializers.normal(1.0 / jnp.sqrt(self.lstm)),
                         bias_init=nn.initializers.zeros, name="critic")(h)[:, 0]
        # auxiliary head: the up vector in the observed frame (trained when train.aux_up_coef > 0)
        up = nn.Dense(3, name="up_head")(h)
        up = up / (jnp.linalg.norm(up, axis=-1, keepdims=True) + 1e-6)
        chex.assert_shape(logits, (points.shape[0], self.num_actions))
        return carry, logits, value, up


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


class OnePassNet(nn.Module):
    """The trunk of the one-pass networks (BaseNet, the direction classifier):
    a PointNet encoder (its ``pool``), then an FC stack; each subclass puts its head on ``trunk``.
    The submodules are named ``encoder`` and ``fc``, as the checkpoints have them."""

    encoder: Sequence[int] = (64, 128, 1024)
    fc: Sequence[int] = (512, 256, 128)
    norm: str = "layer"
    sparse_grad: bool = True
    pool: str = "max"
    local_scales: Sequence[float] = ()  # model.local_scales: local_shape's features per point (PointNetEncoder)
    edge: Sequence[int] = ()  # model.edge: an EdgeConv before the PointNet (PointNetEncoder)
    edge_k: int = 16
    dropout: float = 0.0  # model.dropout, in the FC stack, training only (FCStack)

    def trunk(self, points: jax.Array, dropout_key: jax.Array | None = None) -> jax.Array:
        """(B, N, 3) → (B, fc[-1]); called from a subclass's compact ``__call__``."""
        chex.assert_rank(points, 3)
        feat = PointNetEncoder(self.encoder, self.sparse_grad, self.pool, tuple(self.local_scales),
                               tuple(self.edge), self.edge_k, name="encoder")(points)
        return FCStack(self.fc, self.norm, self.dropout, name="fc")(feat, dropout_key)


class BaseNet(OnePassNet):
    """Supervised baseline (the paper's Figure 4): PointNet + FC regression of the up vector."""

    @nn.compact
    def __call__(self, points: jax.Array) -> jax.Array:
        up = nn.Dense(3, name="head")(self.trunk(points))
        return up / (jnp.linalg.norm(up, axis=-1, keepdims=True) + 1e-8)


def direction_grid(k: int) -> np.ndarray:
    """(D, 3) unit vectors: the integer points of the cube surface ``max |x_i| = k``, normalised.
    The grid holds the six signed axes, the twelve edge and eight corner diagonals, and it maps to
    itself under every sign flip and permutation of the axes (``k = 3``: 218 directions, about 14°
    apart).  The direction classifier scores the up vector against it in the principal frame."""
    r = np.arange(-int(k), int(k) + 1)
    g = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
    g = g[np.abs(g).max(axis=1) == int(k)].astype(np.float64)
    return (g / np.linalg.norm(g, axis=1, keepdims=True)).astype(np.float32)


def direction_sign_perms(grid: np.ndarray) -> np.ndarray:
    """(8, D) int: ``perm[s, j]`` is the index of ``signs[s] * grid[j]`` in ``grid``, for the eight
    sign vectors of ``SIGN_VECTORS`` (the grid maps to itself under each)."""
    out = np.zeros((8, len(grid)), np.int64)
    for s, sg in enumerate(SIGN_VECTORS):
        d = (grid * sg) @ grid.T
        out[s] = np.argmax(d, axis=1)
        assert np.allclose(d[np.arange(len(grid)), out[s]], 1.0, atol=1e-5), "grid not closed under sign flips"
    return out


#: the eight sign vectors (reflections and half-turns about the axes); the first is the identity
SIGN_VECTORS = np.array([[a, b, c] for a in (1, -1) for b in (1, -1) for c in (1, -1)], np.float32)


def decode_direction(logp: jax.Array, grid: jax.Array, radius_deg: float = 20.0) -> jax.Array:
    """(B, D) log-probabilities over ``grid`` (D, 3) → (B, 3) unit up vectors: the most probable
    direction, refined by the probability-weighted mean of the directions within ``radius_deg`` of
    it (finer than the grid's spacing)."""
    p = jnp.exp(logp)
    best = grid[jnp.argmax(logp, axis=-1)]  # (B, 3)
    near = (best @ grid.T) >= jnp.cos(jnp.radians(radius_deg))  # (B, D)
    m = jnp.einsum("bd,di->bi", p * near, grid)
    return m / (jnp.linalg.norm(m, axis=-1, keepdims=True) + 1e-12)


def direction_modes(logp: jax.Array, grid: jax.Array, k: int, separation_deg: float = 45.0,
                    radius_deg: float = 20.0) -> tuple[jax.Array, jax.Array]:
    """(B, D) log-probabilities over ``grid`` (D, 3) → ``(ups (B, k, 3), mass (B, k))``: the ``k``
    most probable directions at least ``separation_deg`` apart, in order, each refined as
    ``decode_direction`` refines the first (so mode 0 is its answer), and the probability within
    ``radius_deg`` of each refined mode.  A later mode is the most probable direction far enough
    from the ones before (it may lie on an earlier peak's flank).  Directions with no probability
    left (``-inf``, e.g. below the horizon) give a mode of mass 0."""
    p = jnp.exp(logp)
    cos_r, cos_s = jnp.cos(jnp.radians(radius_deg)), jnp.cos(jnp.radians(separation_deg))
    free, ups, mass = logp, [], []
    for _ in range(k):
        best = grid[jnp.argmax(free, axis=-1)]  # (B, 3)
        m = jnp.einsum("bd,di->bi", p * ((best @ grid.T) >= cos_r), grid)
        u = m / (jnp.linalg.norm(m, axis=-1, keepdims=True) + 1e-12)
        ups.append(u)
        mass.append((p * ((u @ grid.T) >= cos_r)).sum(-1) * jnp.isfinite(free.max(-1)))
        free = jnp.where((best @ grid.T) >= cos_s, -jnp.inf, free)
    return jnp.stack(ups, axis=1), jnp.stack(mass, axis=1)


class DirectionNet(OnePassNet):
    """The direction classifier (``model.kind = "direction"``): PointNet + FC, and one logit per
    direction of ``direction_grid`` for "this is the up vector" in the observed frame (the cloud's
    principal frame).  One pass per cloud; the hemisphere agent then refines its answer."""

    num_directions: int = 218  # len(direction_grid(3)); make_network passes the config's

    @nn.compact
    def __call__(self, points: jax.Array, dropout_key: jax.Array | None = None) -> jax.Array:
        logits = nn.Dense(self.num_directions, name="head")(self.trunk(points, dropout_key))
        chex.assert_shape(logits, (points.shape[0], self.num_directions))
        return logits


class DirectionEnsemble(nn.Module):
    """Direction classifiers averaged: the log of the mean of their distributions over the same
    grid.  Member k sees the first ``n_points[k]`` points of the cloud (a random subset where the
    points are in random order, as the evaluation and the orient tool sample them), so a 256-point
    and a 512-point classifier can vote on one 512-point sample.  Its parameters are the members',
    under ``member_0``, ``member_1``, ... (``ensemble_params``).  All members see the cloud in one
    frame, the principal frame of all its points (``models.direction_ups``): the frame that makes
    their distributions over the grid comparable; a member that sees fewer points would compute a
    slightly different frame from them alone."""

    members: tuple
    n_points: tuple

    @nn.compact
    def __call__(self, points: jax.Array) -> jax.Array:
        # copies named member_k: the same network object twice is still two members
        nets = [m.clone(parent=self, name=f"member_{k}") for k, m in enumerate(self.members)]
        logp = [jax.nn.log_softmax(net(points[:, :n]), axis=-1) for net, n in zip(nets, self.n_points)]
        return jax.nn.logsumexp(jnp.stack(logp), axis=0) - jnp.log(float(len(logp)))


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
        b, n, _ = points.shape
        frame = jax.vmap(pca_frame)(points)
        if jitter is not None:
            chex.assert_shape(jitter, (b, 3, 3))
            frame = jnp.einsum("bij,bjk->bik", frame, jitter)
        canon = jnp.einsum("bnj,bjk->bnk", points, frame)
        grid = direction_grid(self.directions)
        sv, perms = jnp.asarray(SIGN_VECTORS), jnp.asarray(direction_sign_perms(grid))
        if signs is None:
            logits = self.classifier((canon[None] * sv[:, None, None]).reshape(8 * b, n, 3))
            p = jax.nn.softmax(logits.reshape(8, b, -1), axis=-1)
            # p_s[j] scores s⊙g_j in frame F; g_i is s⊙g_perm[s, i] (s⊙s = 1)
            logp = jnp.log(jnp.take_along_axis(p, perms[:, None, :], axis=-1).mean(0) + 1e-30)
        else:
            chex.assert_shape(signs, (b,))
            logp_s = jax.nn.log_softmax(self.classifier(canon * sv[signs][:, None, :]), axis=-1)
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


def ensemble_params(member_params) -> dict:
    """The parameters of a ``DirectionEnsemble`` from its members' (each ``{"params": ...}``)."""
    return {"params": {f"member_{k}": p["params"] for k, p in enumerate(member_params)}}


def _nested(a) -> tuple:
    """An array as nested tuples of floats (a hashable module field)."""
    a = np.asarray(a, np.float64)
    return tuple(_nested(x) for x in a) if a.ndim > 1 else tuple(float(x) for x in a)


def make_network(model_cfg: dict, num_actions: int, moves=None):
    """The network of ``model_cfg`` (``configs/base.py``'s ``model``).  ``moves`` (A-1, 3, 3): the
    action set's rotations, which the direction agent (``encoder_type = "direction"``) reads."""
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
