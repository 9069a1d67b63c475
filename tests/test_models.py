"""The model kinds' one interface (``upright_jax.models``): every kind that stays turns a batch of
clouds into up vectors, a confidence and (the classifier only) alternatives, with the same keys and
shapes, and says which of the tool's modes it can serve."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from upright_jax.a2c import make_trainer
from upright_jax.config import load_config
from upright_jax.models import KINDS, Agent, BaseNet, DirectionClassifier, from_config

OVERRIDES = {"actor_critic": [], "basenet": ["model.kind=basenet"],
             "direction": ["model.kind=direction", "model.directions=2", "env.start=pca"]}


def test_the_kinds_that_stay_and_a_retired_one():
    assert set(KINDS) == {"direction", "actor_critic", "basenet"}
    cfg = load_config("tiny")
    cfg["model"]["kind"] = "scorer"  # the tilt scorer, retired 2026-12-20
    with pytest.raises(ValueError, match="unknown model.kind 'scorer'"):
        from_config(cfg, None, None)


@pytest.mark.parametrize("kind", sorted(OVERRIDES))
def test_every_kind_orients_a_batch_through_the_same_protocol(kind):
    cfg = load_config("tiny", OVERRIDES[kind])
    tr = make_trainer(cfg)
    params = jax.jit(tr.init)(jax.random.PRNGKey(0)).params
    model = from_config(cfg, tr.network, tr.env_params)
    assert type(model) is KINDS[kind] and model.kind == kind and model.n_points == cfg["env"]["n_points"]
    b, k, n = 2, 3, 32
    clouds = jnp.asarray(np.random.default_rng(0).normal(size=(b, k, n, 3)) * [1.0, 0.6, 0.3], jnp.float32)
    out = jax.jit(lambda p, c: model.orient(p, c, alternatives=2))(params, clouds)
    shapes = {"up": (b, 3), "ups": (b, k, 3), "check_deg": (b, k), "moves": (b, k), "confidence": (b,),
              "agreement": (b,), "self_check": (b,)}
    if kind == "direction":  # the only kind with next answers
        shapes.update(alt_ups=(b, k, 2, 3), alt_mass=(b, k, 2))
    assert {key: tuple(v.shape) for key, v in out.items()} == shapes
    np.testing.assert_allclose(np.linalg.norm(np.asarray(out["up"]), axis=-1), 1.0, atol=1e-5)
    conf = np.asarray(out["confidence"])
    assert np.all((conf >= 0) & (conf <= 1))
    assert np.all(np.asarray(out["check_deg"]) >= 0)
    if kind != "actor_critic":  # one pass: no turns
        assert not np.asarray(out["moves"]).any()


def test_the_modes_each_kind_can_serve():
    sphere = load_config("tiny", ["env.rotations=sphere"])
    tr = make_trainer(sphere)
    net, env = tr.network, tr.env_params
    assert DirectionClassifier(net, env).upper_half_coarse() == "axis_upper"
    assert DirectionClassifier(net, env).axes_coarse() == "input_axes"
    assert Agent(net, env).upper_half_coarse() is None  # a full-sphere agent from its own frame: cannot
    assert Agent(net, env, coarse="axis").upper_half_coarse() == "axis_upper"  # its axis head's choice
    hemi = Agent(net, env, coarse="snap").replace(rotations="hemisphere")
    assert hemi.upper_half_coarse() == "snap" and hemi.env_params.rotations == "hemisphere"  # +z its prior
    assert Agent(net, env).axes_coarse() is None and BaseNet(net, env).axes_coarse() is None
    assert BaseNet(net, env).upper_half_coarse() is None
