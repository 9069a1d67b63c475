"""Evaluation helpers: angles, TTA combination, the classical PCA baseline, the coarse start."""

import jax
import jax.numpy as jnp
import numpy as np

from upright_jax import env as E
from upright_jax.eval import PCA_BASELINES, pca_baselines
from upright_jax.models import BaseNet, robust_mean


def test_antiparallel_vectors_give_180_degrees_not_nan():
    a = jnp.array([[0.0, 0.0, 1.0], [0.3, -0.2, 0.9]])
    ang = np.asarray(E.angle_deg(a, -a))
    assert np.all(np.isfinite(ang)) and np.allclose(ang, 180.0, atol=1e-3)
    assert np.allclose(np.asarray(E.angle_deg(a, a)), 0.0, atol=0.1)


def test_tta_on_a_perfect_predictor_changes_nothing():
    u = jax.random.normal(jax.random.PRNGKey(0), (16, 3))
    u = u / jnp.linalg.norm(u, axis=-1, keepdims=True)
    for k in (1, 4, 8):
        combined = robust_mean(jnp.repeat(u[:, None], k, axis=1))
        np.testing.assert_allclose(np.asarray(combined), np.asarray(u), atol=1e-6)


def test_pca_baseline_recovers_the_up_of_an_unrotated_asymmetric_shape():
    rng = np.random.default_rng(0)
    # a wide, heavy slab with a thin post on top: least spread along z, more points below the centroid
    slab = np.c_[rng.uniform(-1, 1, (900, 2)), rng.uniform(0, 0.05, 900)]
    post = np.c_[rng.uniform(-0.03, 0.03, (100, 2)), rng.uniform(0.05, 0.6, 100)]
    pts = jnp.asarray(np.concatenate([slab, post])[None], jnp.float32)
    out = pca_baselines(pts)
    assert set(out) == set(PCA_BASELINES)
    assert float(E.angle_deg(out["pca_least_fewer"], E.Z)[0]) < 5.0
    assert float(E.angle_deg(out["pca_least_more"], E.Z)[0]) > 175.0
    # a tall, thin pole with a heavy foot: greatest spread along z, more points below
    foot = np.c_[rng.uniform(-0.2, 0.2, (600, 2)), rng.uniform(0, 0.1, 600)]
    pole = np.c_[rng.uniform(-0.02, 0.02, (400, 2)), rng.uniform(0.1, 3.0, 400)]
    out = pca_baselines(jnp.asarray(np.concatenate([foot, pole])[None], jnp.float32))
    assert float(E.angle_deg(out["pca_greatest_fewer"], E.Z)[0]) < 5.0


def test_stable_pose_baseline_recovers_the_up_of_a_resting_shape():
    from upright_jax.eval import stable_pose_up

    rng = np.random.default_rng(1)
    # a wide flat-bottomed frustum: resting on its wide base is by far the most probable pose
    z = rng.uniform(0, 1, 2000)
    r = 1.0 - 0.6 * z
    t = rng.uniform(0, 2 * np.pi, 2000)
    pts = np.c_[r * np.cos(t), r * np.sin(t), 0.5 * z]
    up = stable_pose_up(pts)
    assert float(np.degrees(np.arccos(np.clip(up @ [0.0, 0.0, 1.0], -1, 1)))) < 5.0


class _ReadsTheUp:
    """A perfect "BaseNet": every point of the test clouds below is the up vector itself, so the
    normalised mean of the observed cloud is the true up in the observed frame."""

    def apply(self, params, obs):
        m = obs.mean(axis=1)
        return m / jnp.linalg.norm(m, axis=-1, keepdims=True)


def _up_clouds(n: int = 6, seed: int = 0):
    """``n`` random unit up vectors, and clouds of 16 points that are each its up vector."""
    up = np.random.default_rng(seed).normal(size=(n, 3)).astype(np.float32)
    up /= np.linalg.norm(up, axis=-1, keepdims=True)
    return up, np.repeat(up[:, None], 16, axis=1)


def test_tta_through_make_batch_eval_on_a_perfect_predictor_changes_nothing():
    from upright_jax.eval import evaluate_errors, make_batch_eval

    up, pts = _up_clouds()
    params = E.make_params((4.0,), t_max=3, rotations="sphere")
    out = {}
    for k in (1, 3):  # K spins about z, turned back and combined robustly
        run = make_batch_eval(BaseNet(_ReadsTheUp(), params), n_points=8, tta=k)
        out[k] = evaluate_errors(run, None, pts, up, seed=0, batch=6)
        assert np.all(out[k]["agent"] < 0.05), (k, out[k]["agent"])
        np.testing.assert_array_equal(out[k]["agreement"], 1.0)
        for b in ("identity", "oracle"):  # the same samples whatever K is
            np.testing.assert_array_equal(out[k][b], out[1][b])
    assert out[1]["identity"].max() > 20.0  # the samples were rotated


def test_axis_upper_first_guess_picks_the_axis_heads_best_axis_in_the_upper_half():
    """``eval.coarse = "axis_upper"``: the axis head's choice among the signed principal axes that
    point into the input's upper half (z ≥ 0).  Where the unrestricted choice (``axis``) already
    points up it is the same; elsewhere it is the best-scored axis that does; the frame stays a
    rotation."""
    from upright_jax.a2c import SIGNED_AXES, make_trainer
    from upright_jax.config import load_config
    from upright_jax.models import episode_start

    cfg = load_config("tiny", ["env.start=pca", "env.rotations=sphere", "model.axis_head=True", "train.axis_coef=1.0"])
    tr = make_trainer(cfg)
    params = jax.jit(tr.init)(jax.random.PRNGKey(0)).params
    k1, k2 = jax.random.split(jax.random.PRNGKey(1))
    pts = jax.random.normal(k1, (32, 64, 3)) * jnp.array([1.0, 0.6, 0.3])  # distinct principal axes
    rots = jax.vmap(E.sample_sphere_rotation)(jax.random.split(k2, 32))
    pts = jnp.einsum("bij,bnj->bni", rots, pts)
    start = {m: np.asarray(episode_start(tr.network, params, tr.env_params, m, pts)) for m in ("none", "axis", "axis_upper")}
    up_axis, up_upper = start["axis"][:, :, 2], start["axis_upper"][:, :, 2]
    assert np.all(up_upper[:, 2] >= -1e-6)
    kept = up_axis[:, 2] >= 0
    assert 0 < kept.sum() < len(kept)  # both cases occur in this draw
    np.testing.assert_allclose(up_upper[kept], up_axis[kept], atol=1e-5)
    assert np.all(np.abs(np.sum(up_upper[~kept] * up_axis[~kept], -1)) < 1 - 1e-3)  # another axis
    for r in start["axis_upper"]:
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-5)
        assert np.linalg.det(r) > 0
    # the chosen up is one of the signed principal axes of the pca start frame, scored best among those allowed
    obs = jax.vmap(E.observe)(jax.vmap(E.init_state)(pts, jnp.broadcast_to(E.Z, (32, 3)))._replace(
        rot=jnp.asarray(start["none"]), up_pred=jnp.asarray(start["none"])[:, :, 2]))
    _, inter = tr.network.apply(params, tr.network.initial_carry(32), obs, mutable=["intermediates"])
    logits = np.asarray(inter["intermediates"]["axis_logits"][0])
    cand = np.einsum("bij,kj->bki", start["none"], np.asarray(SIGNED_AXES))  # (B, 6, 3) in the input frame
    allowed = np.where(cand[..., 2] >= 0, logits, -np.inf)
    expect = cand[np.arange(32), allowed.argmax(-1)]
    np.testing.assert_allclose(up_upper, expect, atol=1e-5)


def test_tta_resamples_draw_other_points_of_the_same_cloud_under_the_same_rotation():
    from upright_jax.eval import draw_sample, tta_resamples

    rng = np.random.default_rng(0)
    pts = jnp.asarray(rng.normal(size=(300, 3)), jnp.float32)
    up = jnp.asarray([0.0, 0.0, 1.0])
    params = E.make_params(rotations="sphere")
    key = jax.random.PRNGKey(3)
    _, state = draw_sample(key, pts, up, params, 64)
    more = tta_resamples(key, pts, params, 64, 3)
    assert more.shape == (3, 64, 3)
    rot = E.sample_rotation(jax.random.split(key)[0], "sphere")
    np.testing.assert_allclose(np.asarray(rot @ up), np.asarray(state.up_true), atol=1e-6)  # the same rotation
    turned = np.asarray(pts @ rot.T)
    for cloud in [np.asarray(state.points)] + list(np.asarray(more)):
        d = np.linalg.norm(cloud[:, None] - turned[None], axis=-1).min(1)
        assert d.max() < 1e-5  # every point is a point of the turned cloud
    sets = [set(map(tuple, np.round(c, 5))) for c in [np.asarray(state.points)] + list(np.asarray(more))]
    assert all(sets[i] != sets[j] for i in range(4) for j in range(i))  # other draws
