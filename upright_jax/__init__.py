"""upright_jax: upright orientation of 3D shapes by reinforcement learning, in JAX."""

__version__ = "0.1.0"
