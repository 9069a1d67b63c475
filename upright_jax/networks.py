"""Flax networks: the PointNet encoder, the PointNet-LSTM actor-critic, the supervised BaseNet and
the direction classifier (the full-sphere first stage).  The encode-once encoders and their agents
are in ``encode_once``; ``a2c.make_network`` builds any of them from a config."""

from __future__ import annotations

from typing import Sequence

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np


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


def sign_averaged_logp(score, canon: jax.Array, grid: np.ndarray) -> jax.Array:
    """(B, D) log-probabilities over ``grid`` (D, 3) in the frame of the clouds ``canon`` (B, N, 3),
    averaged over the frame's eight sign flips: ``score`` (a ``(B', N, 3) → (B', D)`` logits
    function, the direction classifier) reads each flipped cloud ``s⊙canon``, and each flip's
    distribution is mapped back onto the grid before the mean, so the answer does not depend on the
    principal axes' signs."""
    b, n, _ = canon.shape
    signs, perms = jnp.asarray(SIGN_VECTORS), jnp.asarray(direction_sign_perms(grid))
    p = jax.nn.softmax(score((canon[None] * signs[:, None, None]).reshape(8 * b, n, 3)).reshape(8, b, -1), axis=-1)
    # p_s[j] scores s⊙g_j in the unflipped frame; s⊙s = 1, so g_i gets p_s[perm[s, i]]
    return jnp.log(jnp.take_along_axis(p, perms[:, None, :], axis=-1).mean(0) + 1e-30)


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



def ensemble_params(member_params) -> dict:
    """The parameters of a ``DirectionEnsemble`` from its members' (each ``{"params": ...}``)."""
    return {"params": {f"member_{k}": p["params"] for k, p in enumerate(member_params)}}
