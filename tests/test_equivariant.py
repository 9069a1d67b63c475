"""The encode-once Vector Neuron agent (issue 33, ``model.encoder_type = "vn"``): its features turn
with the cloud, an episode that encodes its cloud once sees what re-encoding every step would
show, and it trains deterministically.  Tiny sizes: seconds on a CPU."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from upright_jax import env as E
from upright_jax.a2c import encode_once_policy, make_network, make_trainer
from upright_jax.config import fingerprint, load_config
from upright_jax.encode_once import (DirectionActorCritic, FrameEncoder, VNActorCritic, VNEncoder, turn_features,
                                     vn_inputs)
from upright_jax.networks import ActorCritic, direction_grid


def _clouds(seed: int, b: int = 3, n: int = 64) -> jax.Array:
    x = jax.random.normal(jax.random.PRNGKey(seed), (b, n, 3))
    x = x * jnp.array([1.0, 0.6, 0.3])  # not round: the features have directions to find
    return x / jnp.linalg.norm(x, axis=-1).max(axis=1)[:, None, None]


def _rotations(seed: int, b: int) -> jax.Array:
    return jax.vmap(E.sample_sphere_rotation)(jax.random.split(jax.random.PRNGKey(seed), b))


def test_vn_inputs_turn_with_the_cloud():
    x, r = _clouds(0), _rotations(1, 3)
    inputs = jax.jit(lambda p: vn_inputs(p, (0.3,)))  # one compile, not one per primitive
    v, vr = inputs(x), inputs(x @ r)  # rows P R: each column vector turns by Rᵀ
    np.testing.assert_allclose(vr, jnp.einsum("bji,bnjk->bnik", r, v), atol=2e-5)
    assert float(jnp.abs(v).max()) > 0.1


@pytest.mark.parametrize("pool", ["max", "mean", "frame"])
def test_vn_features_of_a_turned_cloud_are_the_turned_features(pool):
    """f(R·X) = R·f(X) for random rotations, to float tolerance, for both pools of the Vector
    Neurons and for the principal-frame encoder (``frame``)."""
    enc = (FrameEncoder((8, 16), fc=(16,), vectors=16, local_scales=(0.3,)) if pool == "frame"
           else VNEncoder((8, 16), local_scales=(0.3,), pool=pool))
    x = _clouds(2)
    params = jax.jit(enc.init)(jax.random.PRNGKey(3), x)
    apply = jax.jit(enc.apply)  # one compile for the four clouds, not one per primitive
    f = apply(params, x)
    assert f.shape == (3, 3, 16)
    scale = float(jnp.abs(f).max())
    assert scale > 1e-3  # not a trivially zero feature
    for seed in range(3):
        r = _rotations(10 + seed, 3)
        got = apply(params, x @ r)  # the cloud turned: rows P R, i.e. vectors Rᵀ p
        np.testing.assert_allclose(got, turn_features(f, r), atol=1e-5 * max(scale, 1.0))
        # and not trivially: the features do change with the turn
        assert float(jnp.abs(got - f).max()) > 1e-3 * scale


def test_vn_max_pool_gradient_is_that_of_the_max():
    """The max pool's winners-only gradient equals plain autodiff of the same max."""
    from upright_jax.encode_once import _vn_scores, _vn_trunk

    enc = VNEncoder((8, 16), pool="max")
    x = _clouds(4, b=2, n=32)
    params = jax.jit(enc.init)(jax.random.PRNGKey(5), x)
    c = 16

    def dense(params):  # the same pool, written as a gather from the full last layer
        ks = [params["params"][f"vn_{i}"] for i in range(2)]
        xin = jnp.moveaxis(vn_inputs(x), 2, 0)
        h = _vn_trunk(xin, ks[:-1], 0.2)
        q = (h @ ks[-1])[..., :c]
        idx = jnp.argmax(_vn_scores(h, ks[-1]), axis=1)  # (B, C)
        return jnp.moveaxis(jnp.take_along_axis(q, idx[None, :, None, :], axis=2)[:, :, 0], 0, 1)

    w = jax.random.normal(jax.random.PRNGKey(6), (2, 3, c))
    # compiled as two programs (op by op, the many small ops of the trunk cost most of this test's time)
    both = jax.jit(lambda p: (enc.apply(p, x), dense(p)))
    np.testing.assert_allclose(*both(params), atol=1e-6)
    g1, g2 = jax.jit(lambda p: (jax.grad(lambda q: jnp.sum(w * enc.apply(q, x)))(p),
                                jax.grad(lambda q: jnp.sum(w * dense(q)))(p)))(params)
    for a, b in zip(jax.tree_util.tree_leaves(g1), jax.tree_util.tree_leaves(g2)):
        np.testing.assert_allclose(a, b, atol=1e-5)
        assert float(jnp.abs(a).max()) > 0


def _direction_agent(env_params):
    return make_network({**load_config("tiny")["model"], "encoder_type": "direction", "encoder": [8, 16],
                         "fc": [32], "head_fc": [16], "lstm": 16, "local_scales": [0.3], "directions": 2},
                        env_params.num_actions, env_params.move_rotations)


def test_the_direction_agents_distribution_of_a_turned_cloud_is_the_turned_distribution():
    """The direction agent's encoding (the classifier's distribution, the eight sign flips of the
    principal frame averaged) of R·X is its encoding of X turned by R: each direction turns, and
    keeps its probability, to float tolerance."""
    env_params = E.make_params((4.0,), t_max=6)
    net = _direction_agent(env_params)
    assert isinstance(net, DirectionActorCritic)
    x = _clouds(12)
    params = jax.jit(net.init)(jax.random.PRNGKey(13), net.initial_carry(3), x)
    enc = jax.jit(lambda p, c: net.apply(p, c, method="encode"))
    grid = jnp.asarray(direction_grid(2))
    frame, logp = enc(params, x)
    p = np.exp(logp)
    assert p.shape == (3, len(grid)) and np.allclose(p.sum(-1), 1.0, atol=1e-5)
    assert float(p.max(-1).min()) > 1.5 / len(grid)  # not uniform: the directions carry something
    for seed in range(2):
        r = _rotations(20 + seed, 3)
        frame_r, logp_r = enc(params, x @ r)
        turned = jnp.einsum("bji,bjk,dk->bdi", r, frame, grid)  # Rᵀ F g_d: each direction, turned
        seen = jnp.einsum("bij,dj->bdi", frame_r, grid)  # F' g_e: the turned cloud's directions
        dots = jnp.einsum("bdi,bei->bde", turned, seen)
        match = np.asarray(jnp.argmax(dots, -1))
        np.testing.assert_allclose(np.take_along_axis(np.asarray(dots), match[..., None], -1)[..., 0], 1.0, atol=1e-5)
        np.testing.assert_allclose(np.take_along_axis(np.exp(np.asarray(logp_r)), match, -1), p, atol=1e-5)


def test_the_direction_agents_gradient_is_finite_when_its_mode_is_up():
    """A distribution peaked at ẑ puts the mode exactly at one action's target: the angles' arccos
    at 1, whose derivative is infinite unless kept away from it (a run went NaN at update ~400)."""
    env_params = E.make_params((4.0,), t_max=6)
    net = _direction_agent(env_params)
    x = _clouds(14)
    params = jax.jit(net.init)(jax.random.PRNGKey(15), net.initial_carry(3), x)
    grid = direction_grid(2)
    logp = jnp.log(jnp.asarray(np.where(np.all(grid == [0.0, 0.0, 1.0], axis=1), 1.0, 1e-9), jnp.float32))
    feats = (jnp.broadcast_to(jnp.eye(3), (3, 3, 3)), jnp.broadcast_to(logp - jax.nn.logsumexp(logp), (3, len(grid))))

    def loss(p, f):
        _, logits, value, up = net.apply(p, net.initial_carry(3), f, jnp.broadcast_to(jnp.eye(3), (3, 3, 3)),
                                         method="step")
        return logits.sum() + value.sum() + up.sum()

    np.testing.assert_allclose(net.apply(params, net.initial_carry(3), feats, jnp.broadcast_to(jnp.eye(3), (3, 3, 3)),
                                         method="step")[3], jnp.broadcast_to(E.Z, (3, 3)), atol=1e-5)
    g = jax.jit(jax.grad(loss, argnums=(0, 1)))(params, feats)
    assert all(bool(jnp.all(jnp.isfinite(a))) for a in jax.tree_util.tree_leaves(g))


@pytest.mark.parametrize("encoder_type", ["vn", "frame", "direction"])
def test_encoding_once_and_turning_equals_reencoding_every_step(encoder_type):
    """Along an episode of random moves, the policy's logits, value and aux up at every step are
    the same whether the observed cloud is encoded at that step or the step-0 features are turned."""
    env_params = E.make_params((4.0,), t_max=6)
    if encoder_type == "direction":
        net = _direction_agent(env_params)
    else:
        net = VNActorCritic(num_actions=env_params.num_actions, encoder=(8, 16), fc=(32,), lstm=16,
                            local_scales=(0.3,), encoder_type=encoder_type, frame_vectors=8)
    pts = _clouds(7)
    b = pts.shape[0]
    obs0, state = jax.vmap(E.reset, in_axes=(0, 0, 0, None))(
        jax.random.split(jax.random.PRNGKey(8), b), pts, jnp.tile(E.Z, (b, 1)), env_params)
    params = jax.jit(net.init)(jax.random.PRNGKey(9), net.initial_carry(b), obs0)
    assert encode_once_policy(net, params, state) is not None
    # jitted: each function compiled once for the episode instead of once per primitive; the
    # policy is built inside, from the step-0 state, as a rollout builds it
    once = jax.jit(lambda p, s0, c, s: encode_once_policy(net, p, s0)(c, s))
    if encoder_type == "direction":  # its heads also read the start frame's ẑ: the turn so far
        again = jax.jit(lambda p, c, s: net.apply(p, c, jax.vmap(E.observe)(s), s.rot))
    else:
        again = jax.jit(lambda p, c, s: net.apply(p, c, jax.vmap(E.observe)(s)))
    step = jax.jit(lambda s, a: jax.vmap(E.step, in_axes=(0, 0, None))(s, a, env_params))
    c_once = c_re = net.initial_carry(b)
    actions = jax.random.randint(jax.random.PRNGKey(10), (env_params.t_max, b), 0, env_params.num_actions - 1)
    s = state
    for t in range(env_params.t_max):
        c_once, *out_once = once(params, state, c_once, s)
        c_re, *out_re = again(params, c_re, s)
        for a, r in zip(out_once, out_re):  # relative too: the direction agent's logits are angles (degrees)
            np.testing.assert_allclose(a, r, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(c_once[1], c_re[1], atol=1e-5)
        _, s, _, _, _ = step(s, actions[t])
    assert float(jnp.abs(s.rot - state.rot).max()) > 0.01  # the episode did turn


def test_the_default_agent_is_unchanged_and_old_runs_keep_their_fingerprint():
    cfg = load_config("tiny")
    assert cfg["model"]["encoder_type"] == "pointnet"
    assert isinstance(make_network(cfg["model"], 5), ActorCritic)
    assert encode_once_policy(make_network(cfg["model"], 5), None, None) is None
    old = {k: dict(v) if isinstance(v, dict) else v for k, v in cfg.items()}
    for key in ("encoder_type", "vn_pool"):
        old["model"].pop(key)
    old["oracle"].pop("pretrain_views")
    assert fingerprint(old) == fingerprint(cfg)
    vn = load_config("tiny", ["model.encoder_type=vn"])
    assert fingerprint(vn) != fingerprint(cfg)
    assert isinstance(make_network(vn["model"], 5), VNActorCritic)
    with pytest.raises(ValueError, match="encoder_type"):
        make_network({**cfg["model"], "encoder_type": "nope"}, 5)


TINY_VN = ["model.encoder_type=vn", "model.encoder=[8, 16]", "model.local_scales=[0.3]",
           "oracle.pretrain_updates=2", "oracle.pretrain_batch=8", "oracle.pretrain_views=4"]


def _train(cfg, seed: int = 0):
    tr = make_trainer(cfg)  # cached: the runs share one compilation
    pts = _clouds(11, b=16, n=cfg["env"]["n_points"])
    up = jnp.tile(E.Z, (16, 1))
    state = tr.init(jax.random.PRNGKey(seed))
    pre, upd = jax.jit(tr.pretrain), jax.jit(tr.update)
    losses = []
    for _ in range(2):
        state, m = pre(state, pts, up)
        losses.append(float(m["loss"]))
    for _ in range(2):
        state, m = upd(state, pts, up)
        losses.append(float(m["loss"]))
    return state, losses


@pytest.mark.parametrize("encoder_type", ["vn", "frame", "direction"])
def test_a_short_vn_training_run_is_deterministic_and_finite(encoder_type):
    cfg = load_config("tiny", TINY_VN + [f"model.encoder_type={encoder_type}", "model.frame_vectors=8",
                                         "model.directions=2", "model.fc=[32]", "model.head_fc=[16]"])
    s0 = make_trainer(cfg).init(jax.random.PRNGKey(0))
    s1, l1 = _train(cfg)
    s2, l2 = _train(cfg)
    assert np.all(np.isfinite(l1)) and l1 == l2
    for a, b in zip(jax.tree_util.tree_leaves(s1.params), jax.tree_util.tree_leaves(s2.params)):
        np.testing.assert_array_equal(a, b)
    # the gradient reaches every layer of the encoder through the one encoding per episode
    enc = "classifier" if encoder_type == "direction" else "vn"
    moved = jax.tree_util.tree_map(lambda a, b: float(jnp.abs(a - b).max()), s1.params["params"][enc],
                                   s0.params["params"][enc])
    assert len(jax.tree_util.tree_leaves(moved)) >= 2 and min(jax.tree_util.tree_leaves(moved)) > 0, moved
    _, l3 = _train(cfg, seed=1)
    assert l3 != l1


def test_pretrain_views_must_divide_the_batch():
    with pytest.raises(ValueError, match="pretrain_views"):
        make_trainer(load_config("tiny", TINY_VN + ["oracle.pretrain_views=3"]), cache=False)
