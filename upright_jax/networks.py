"""Flax networks: the PointNet encoder, the PointNet-LSTM actor-critic and the supervised BaseNet."""

from __future__ import annotations

from typing import Sequence

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp


def _norm(kind: str):
    if kind == "layer":
        return nn.LayerNorm()
    if kind == "none":
        return lambda x: x
    raise ValueError(f"unknown norm {kind!r}; expected 'layer' or 'none'")


class PointNetEncoder(nn.Module):
    """Shared per-point MLP (e.g. 3→64→128→1024) with ReLU, then a max-pool over points."""

    features: Sequence[int] = (64, 128, 1024)

    @nn.compact
    def __call__(self, points: jax.Array) -> jax.Array:
        chex.assert_rank(points, 3)  # (B, N, 3)
        x = points
        for f in self.features:
            x = nn.relu(nn.Dense(f)(x))
        return jnp.max(x, axis=1)


class FCStack(nn.Module):
    features: Sequence[int] = (512, 256, 128)
    norm: str = "layer"

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for f in self.features:
            x = nn.relu(_norm(self.norm)(nn.Dense(f)(x)))
        return x


class ActorCritic(nn.Module):
    """PointNet features fused over time by an LSTM; an actor (one logit per action) and a critic."""

    num_actions: int
    encoder: Sequence[int] = (64, 128, 1024)
    fc: Sequence[int] = (512, 256, 128)
    lstm: int = 128
    norm: str = "layer"
    remat: bool = False

    def initial_carry(self, batch: int):
        z = jnp.zeros((batch, self.lstm), jnp.float32)
        return (z, z)

    @nn.compact
    def __call__(self, carry, points: jax.Array):
        """``carry``: LSTM (c, h), each (B, lstm); ``points``: (B, N, 3).

        Returns ``(carry, logits (B, A), value (B,))``.
        """
        chex.assert_rank(points, 3)
        chex.assert_type(points, jnp.float32)
        enc_cls = nn.remat(PointNetEncoder) if self.remat else PointNetEncoder
        feat = enc_cls(self.encoder, name="encoder")(points)
        feat = FCStack(self.fc, self.norm, name="fc")(feat)
        carry, h = nn.OptimizedLSTMCell(self.lstm, bias_init=nn.initializers.zeros, name="lstm")(carry, feat)
        logits = nn.Dense(self.num_actions, kernel_init=nn.initializers.normal(0.01),
                          bias_init=nn.initializers.zeros, name="actor")(h)
        value = nn.Dense(1, kernel_init=nn.initializers.normal(1.0 / jnp.sqrt(self.lstm)),
                         bias_init=nn.initializers.zeros, name="critic")(h)[:, 0]
        chex.assert_shape(logits, (points.shape[0], self.num_actions))
        return carry, logits, value


class BaseNet(nn.Module):
    """Supervised baseline (the paper's Figure 4): PointNet + FC regression of the up vector."""

    encoder: Sequence[int] = (64, 128, 1024)
    fc: Sequence[int] = (512, 256, 128)
    norm: str = "layer"

    @nn.compact
    def __call__(self, points: jax.Array) -> jax.Array:
        chex.assert_rank(points, 3)
        feat = PointNetEncoder(self.encoder, name="encoder")(points)
        feat = FCStack(self.fc, self.norm, name="fc")(feat)
        up = nn.Dense(3, name="head")(feat)
        return up / (jnp.linalg.norm(up, axis=-1, keepdims=True) + 1e-8)


def make_network(model_cfg: dict, num_actions: int):
    kind = model_cfg["kind"]
    common = dict(encoder=tuple(model_cfg["encoder"]), fc=tuple(model_cfg["fc"]), norm=model_cfg["norm"])
    if kind == "actor_critic":
        return ActorCritic(num_actions=num_actions, lstm=int(model_cfg["lstm"]),
                           remat=bool(model_cfg.get("remat", False)), **common)
    if kind == "basenet":
        return BaseNet(**common)
    raise ValueError(f"unknown model.kind {kind!r}; expected 'actor_critic' or 'basenet'")
