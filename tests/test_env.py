import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from upright_jax import env as E


def _cloud(key, n=64):
    return jax.random.normal(key, (n, 3), jnp.float32)


@pytest.fixture
def params():
    return E.make_params((4.0,), t_max=20)


def test_move_rotations_orthonormal_and_axes():
    mats = E.move_rotations((2.0, 4.0, 8.0))
    assert mats.shape == (12, 3, 3)
    for m in mats:
        np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-6)
        assert np.isclose(np.linalg.det(m), 1.0, atol=1e-6)
    # +x then -x of the same size cancel; x rotations keep the x axis fixed, y rotations the y axis
    np.testing.assert_allclose(mats[0] @ mats[1], np.eye(3), atol=1e-6)
    np.testing.assert_allclose(mats[0][:, 0], [1, 0, 0], atol=1e-7)
    np.testing.assert_allclose(mats[2][:, 1], [0, 1, 0], atol=1e-7)
    assert np.isclose(np.degrees(np.arccos(mats[4][1, 1])), 4.0, atol=1e-4)
    assert E.action_names((4.0,)) == ["+x4", "-x4", "+y4", "-y4", "stop"]


@pytest.mark.parametrize("sampler", ["hemisphere", "sphere", "cube"])
def test_samplers_are_rotations(sampler):
    keys = jax.random.split(jax.random.PRNGKey(0), 500)
    rots = jax.vmap(lambda k: E.sample_rotation(k, sampler))(keys)
    eye = np.broadcast_to(np.eye(3), rots.shape)
    np.testing.assert_allclose(np.einsum("bij,bkj->bik", rots, rots), eye, atol=1e-5)
    np.testing.assert_allclose(np.linalg.det(np.asarray(rots)), 1.0, atol=1e-5)
    ups = np.asarray(rots[:, :, 2])
    if sampler == "hemisphere":
        assert (ups[:, 2] >= -1e-6).all()  # the true up stays in the upper hemisphere
    elif sampler == "cube":  # up lands on a signed axis, each about a sixth of the time
        np.testing.assert_allclose(np.abs(ups).max(1), 1.0, atol=1e-6)
        counts = np.array([(np.abs(ups - a).max(1) < 1e-6).sum() for a in np.concatenate([np.eye(3), -np.eye(3)])])
        assert counts.sum() == 500 and counts.min() > 50 and counts.max() < 120
    else:
        assert (ups[:, 2] < 0).mean() > 0.4  # upside down happens about half the time


def test_cube_rotations_are_the_24_turns_between_signed_axes():
    """``E.CUBE_ROTATIONS``: 24 distinct proper rotations with entries in {-1, 0, 1}, the identity
    first, closed under composition (a group), and every signed axis is the image of +z four times."""
    c = E.CUBE_ROTATIONS
    assert c.shape == (24, 3, 3)
    np.testing.assert_array_equal(c[0], np.eye(3))
    assert set(np.unique(c)) <= {-1.0, 0.0, 1.0}
    np.testing.assert_allclose(np.linalg.det(c), 1.0)
    keys = {m.tobytes() for m in c}
    assert len(keys) == 24
    assert all((a @ b).astype(np.float32).tobytes() in keys for a in c for b in c)
    ups = c[:, :, 2]
    for a in np.concatenate([np.eye(3), -np.eye(3)]):
        assert (np.abs(ups - a).max(1) == 0).sum() == 4


def test_hemisphere_do_nothing_matches_measured_figure():
    keys = jax.random.split(jax.random.PRNGKey(1), 20000)
    ups = jax.vmap(lambda k: E.sample_hemisphere_rotation(k)[:, 2])(keys)
    tilt = np.asarray(E.angle_deg(ups, jnp.broadcast_to(E.Z, ups.shape)))
    # IMPLEMENTATION_NOTES: 0.376 within 15°, median tilt 22.7° (200,000 draws)
    assert abs((tilt <= 15).mean() - 0.376) < 0.015
    assert abs(np.median(tilt) - 22.7) < 1.0


class EnvVariantsTest(chex.TestCase):
    @chex.variants(with_jit=True, without_jit=True)
    def test_invariants(self):
        params = E.make_params((4.0,), t_max=200)
        k1, k2 = jax.random.split(jax.random.PRNGKey(3))
        pts = _cloud(k1)
        obs, state = E.reset(k2, pts, E.Z, params)
        step = self.variant(lambda s, a: E.step(s, a, params))
        rng = np.random.default_rng(0)
        for _ in range(150):
            a = jnp.asarray(rng.integers(0, 4), jnp.int32)
            err_before = float(E.error_of(state))
            obs, state, reward, done, info = step(state, a)
            err_after = float(E.error_of(state))
            R = np.asarray(state.rot)
            np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-5)  # stays orthonormal
            np.testing.assert_allclose(np.asarray(state.up_pred), R[:, 2], atol=1e-6)
            # the observation is the input cloud turned by R_tᵀ
            np.testing.assert_allclose(np.asarray(obs), np.asarray(state.points) @ R, atol=1e-5)
            # reward sign follows the error; the step penalty is mu*(t+1)
            expected = (5.0 if err_after < err_before else -1.0) - 0.001 * int(state.t)
            assert np.isclose(float(reward), expected, atol=1e-5)
            assert bool(info.valid)
        # stop terminates, and gets the "worse" reward
        t = int(state.t)
        obs, state, reward, done, info = step(state, jnp.asarray(params.stop_action, jnp.int32))
        assert bool(done) and bool(state.done)
        assert np.isclose(float(reward), -1.0 - 0.001 * (t + 1), atol=1e-5)
        frozen = np.asarray(state.rot)
        # after the end: no reward, no motion, not valid
        obs, state, reward, done, info = step(state, jnp.asarray(0, jnp.int32))
        assert float(reward) == 0.0 and not bool(info.valid) and bool(done)
        np.testing.assert_array_equal(np.asarray(state.rot), frozen)
        assert int(state.t) == t + 1


def test_t_max_terminates(params):
    _, state = E.reset(jax.random.PRNGKey(4), _cloud(jax.random.PRNGKey(5)), E.Z, params)
    for i in range(params.t_max):
        assert not bool(state.done)
        _, state, _, done, _ = E.step(state, jnp.asarray(i % 4, jnp.int32), params)
    assert bool(done) and int(state.t) == params.t_max


def test_action_rotates_observed_frame(params):
    # +x4 rotates the *observed* cloud by 4° about its x axis: R_{t+1} = R_t ΔR
    _, state = E.reset(jax.random.PRNGKey(6), _cloud(jax.random.PRNGKey(7)), E.Z, params)
    obs0 = E.observe(state)
    obs1, state1, *_ = E.step(state, jnp.asarray(0, jnp.int32), params)
    dR = np.asarray(params.move_rotations[0])
    np.testing.assert_allclose(np.asarray(obs1), np.asarray(obs0) @ dR, atol=1e-5)


def test_oracle_reduces_error_and_stops(params):
    keys = jax.random.split(jax.random.PRNGKey(8), 2000)
    pts = jnp.zeros((8, 3), jnp.float32)
    _, states = jax.vmap(lambda k: E.reset(k, pts, E.Z, params))(keys)
    before = np.asarray(E.angle_deg(states.up_pred, states.up_true))
    final = jax.vmap(E.rollout_oracle, in_axes=(0, None))(states, params)
    after = np.asarray(E.angle_deg(final.up_pred, final.up_true))
    assert (after <= before + 1e-4).all()  # never worse than doing nothing
    # The release turns about the input frame's axes: 0.964 / 0.943 / 0.915 (IMPLEMENTATION_NOTES).
    # Our actions turn about the observed frame's axes, whose reach is higher: 0.978 / 0.961 / 0.936
    # on 20,000 draws (experiments/oracle_ceiling.py).
    acc = [(after <= t).mean() for t in (15, 10, 5)]
    assert abs(acc[0] - 0.978) < 0.012 and abs(acc[1] - 0.961) < 0.015 and abs(acc[2] - 0.936) < 0.02
    assert acc[0] > 0.955 and acc[2] > 0.9
    # the oracle stops when no action helps: an upright state chooses stop at once
    _, s = E.reset(jax.random.PRNGKey(0), pts, E.Z, E.make_params(rotations="none"))
    assert int(E.oracle_action(s, params)) == params.stop_action
    # and a single greedy step lowers the error
    s2 = jax.tree_util.tree_map(lambda x: x[0], states)
    a = E.oracle_action(s2, params)
    _, s3, r, _, _ = E.step(s2, a, params)
    if int(a) != params.stop_action:
        assert float(E.error_of(s3)) < float(E.error_of(s2)) and float(r) > 0


def test_soft_oracle_targets(params):
    keys = jax.random.split(jax.random.PRNGKey(3), 256)
    pts = jnp.zeros((8, 3), jnp.float32)
    _, states = jax.vmap(lambda k: E.reset(k, pts, E.Z, params))(keys)
    oracle = np.asarray(jax.vmap(E.oracle_action, in_axes=(0, None))(states, params))
    hard = np.asarray(jax.vmap(E.oracle_targets, in_axes=(0, None, None))(states, params, 0.0))
    np.testing.assert_array_equal(hard, np.eye(params.num_actions)[oracle])
    soft = np.asarray(jax.vmap(E.oracle_targets, in_axes=(0, None, None))(states, params, 1.0))
    np.testing.assert_allclose(soft.sum(-1), 1.0, atol=1e-5)
    assert (soft > 0).all() and (soft.max(-1) < 1.0).any()
    np.testing.assert_array_equal(soft.argmax(-1), oracle)  # the best action keeps the most mass
    # an action 1 degree worse than the best gets e^-1 of its weight
    errs = np.asarray(jax.vmap(E.candidate_errors, in_axes=(0, None))(states, params))
    ang = np.degrees(2 * np.arcsin(errs / 2))
    ratio = soft / soft.max(-1, keepdims=True)
    np.testing.assert_allclose(ratio, np.exp(-(ang - ang.min(-1, keepdims=True))), rtol=1e-3, atol=1e-6)


def test_multiscale_action_set_is_data():
    p = E.make_params((2.0, 4.0, 8.0), t_max=20)
    assert p.num_actions == 13 and p.stop_action == 12
    keys = jax.random.split(jax.random.PRNGKey(9), 3000)
    pts = jnp.zeros((4, 3), jnp.float32)
    _, states = jax.vmap(lambda k: E.reset(k, pts, E.Z, p))(keys)
    final = jax.vmap(E.rollout_oracle, in_axes=(0, None))(states, p)
    after = np.asarray(E.angle_deg(final.up_pred, final.up_true))
    assert (after <= 15).mean() > 0.98  # notes: 0.998 for {2°, 4°, 8°}


def test_coarse_and_fine_moves_reach_further_and_closer_than_the_papers():
    """The ±8° / ±2° action set of ``configs/quick_direction_agent_fine.py``: its greedy oracle
    corrects steep tilts that 20 × 4° cannot reach and lands closer; the eval's ``oracle_4deg`` is the
    paper's oracle on the same samples, and only a model with other moves gets it."""
    from upright_jax.eval import paper_oracle_params

    paper, fine = E.make_params((4.0,)), E.make_params((8.0, 2.0))
    assert paper_oracle_params(paper) is None and fine.num_actions == 9
    back = paper_oracle_params(fine)
    np.testing.assert_allclose(np.asarray(back.move_rotations), np.asarray(paper.move_rotations))
    keys = jax.random.split(jax.random.PRNGKey(11), 2000)
    pts = jnp.zeros((4, 3), jnp.float32)
    _, states = jax.vmap(lambda k: E.reset(k, pts, E.Z, fine))(keys)
    acc = {}
    for name, prm in (("paper", back), ("fine", fine)):
        final = jax.vmap(E.rollout_oracle, in_axes=(0, None))(states, prm)
        acc[name] = float((np.asarray(E.angle_deg(final.up_pred, final.up_true)) <= 5.0).mean())
    assert acc["fine"] > 0.99 and acc["fine"] > acc["paper"] + 0.03, acc  # 0.936 for the paper's (above)


def test_bad_params():
    with pytest.raises(ValueError, match="rotation sampler"):
        E.make_params(rotations="tetrahedron")
    with pytest.raises(ValueError, match="t_max"):
        E.make_params(t_max=0)


# ----------------------------------------------------------------------------- step schedules (Table 3)

DECREASED_DEG = [8.0] * 6 + [4.0] * 6 + [2.0] * 8  # the paper: steps 1–6, 7–12, 13–20


def _turned_about_x(deg):
    """A state whose truth is ẑ turned by ``deg`` about x (the observed frame is the input's)."""
    a = np.radians(deg)
    up = jnp.array([0.0, -np.sin(a), np.cos(a)], jnp.float32)
    return E.init_state(jnp.zeros((8, 3), jnp.float32), up)


def test_decreased_schedule_applies_the_right_step_at_each_t():
    p = E.make_params((4.0,), t_max=20, step_schedule="decreased")
    assert p.num_actions == 5 and p.step_moves.shape == (20, 4, 3, 3)
    np.testing.assert_allclose(E.schedule_degrees((4.0,), "decreased", 20)[:, 0], DECREASED_DEG)
    # the same as the explicit segments, and as the config key through params_from_env_config
    explicit = E.make_params((4.0,), t_max=20, step_schedule=[[6, 2.0], [6, 1.0], [8, 0.5]])
    np.testing.assert_array_equal(np.asarray(explicit.step_moves), np.asarray(p.step_moves))
    from upright_jax.config import load_config

    env_cfg = load_config("quick", ["env.step_schedule=decreased"])["env"]
    np.testing.assert_array_equal(np.asarray(E.params_from_env_config(env_cfg).step_moves), np.asarray(p.step_moves))
    # each step turns the observed frame by ω(t) about its x (actions 0, 1) or y (2, 3) axis
    _, state = jax.jit(lambda k: E.reset(k, _cloud(jax.random.PRNGKey(1)), E.Z, p))(jax.random.PRNGKey(0))
    step = jax.jit(lambda s, a: E.step(s, a, p))
    for t in range(20):
        a = t % 4
        _, s2, _, done, _ = step(state, jnp.asarray(a, jnp.int32))
        delta = np.asarray(state.rot).T @ np.asarray(s2.rot)
        angle = np.degrees(np.arccos(np.clip((np.trace(delta) - 1) / 2, -1, 1)))
        assert abs(angle - DECREASED_DEG[t]) < 1e-2, (t, angle)
        axis = 0 if a < 2 else 1
        np.testing.assert_allclose(delta[:, axis], np.eye(3)[axis], atol=1e-5)  # turned about that axis
        assert bool(done) == (t == 19)
        state = s2
    # a schedule of scale 1 everywhere is the fixed action set, bit for bit
    fixed, ones = E.make_params((4.0,), t_max=20), E.make_params((4.0,), t_max=20, step_schedule=[[20, 1.0]])
    assert fixed.step_moves is None and E.make_params((4.0,), step_schedule="fixed").step_moves is None
    keys = jax.random.split(jax.random.PRNGKey(2), 64)
    _, states = jax.jit(jax.vmap(lambda k: E.reset(k, jnp.zeros((8, 3), jnp.float32), E.Z, fixed)))(keys)
    roll = jax.jit(jax.vmap(E.rollout_oracle, in_axes=(0, None)))
    np.testing.assert_array_equal(np.asarray(roll(states, fixed).rot), np.asarray(roll(states, ones).rot))
    with pytest.raises(ValueError, match="step schedule"):
        E.make_params(step_schedule="faster")
    with pytest.raises(ValueError, match="n_steps"):
        E.make_params(step_schedule=[[0, 1.0]])


def test_the_oracle_uses_the_schedule():
    p = E.make_params((4.0,), t_max=20, step_schedule="decreased")
    # the candidate moves at step t turn the prediction by ω(t): with the truth at the prediction,
    # every move's error is the chord 2 sin(ω/2)
    s = E.init_state(jnp.zeros((8, 3), jnp.float32), E.Z)
    for t in (0, 5, 6, 11, 12, 19):
        errs = np.asarray(E.candidate_errors(s._replace(t=jnp.asarray(t, jnp.int32)), p))
        np.testing.assert_allclose(errs[:4], 2 * np.sin(np.radians(DECREASED_DEG[t]) / 2), atol=1e-5)
        assert errs[4] == 0.0
    # 3° off: an 8° move overshoots to 5° (stop), a 2° move reaches 1° (move, the right way)
    s3 = _turned_about_x(3.0)
    assert int(E.oracle_action(s3, p)) == p.stop_action
    a = int(E.oracle_action(s3._replace(t=jnp.asarray(15, jnp.int32)), p))
    assert a in (0, 1) and int(E.oracle_action(s3, E.make_params((4.0,)))) == a
    # a 51° tilt: six 8° moves (3° left), one 4° move (1° left), then stop; fixed 4° needs 13 moves
    final = E.rollout_oracle(_turned_about_x(51.0), p)
    assert int(final.t) == 8 and abs(float(E.angle_deg(final.up_pred, final.up_true)) - 1.0) < 1e-2
    final = E.rollout_oracle(_turned_about_x(51.0), E.make_params((4.0,), t_max=20))
    assert int(final.t) == 14 and abs(float(E.angle_deg(final.up_pred, final.up_true)) - 1.0) < 1e-2
    # the soft targets see the same moves
    tgt = np.asarray(E.oracle_targets(s3, p, 1.0))
    assert tgt.argmax() == p.stop_action
