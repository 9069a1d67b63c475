"""The value-greedy agent (upright_jax/scorer.py): its views, its search, its training."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from upright_jax import env as E
from upright_jax import scorer as S
from upright_jax.config import load_config


def test_icosphere_directions_cover_the_sphere():
    d = S.icosphere_directions(2)
    assert d.shape == (162, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-6)
    # every direction of the sphere is within 11° of a candidate (the look-around's coarseness)
    rng = np.random.default_rng(0)
    q = rng.normal(size=(4000, 3))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    worst = np.degrees(np.arccos(np.clip((q @ d.T).max(1), -1, 1))).max()
    assert worst < 11.0


def test_frame_toward_is_a_rotation_showing_d_as_z():
    rng = np.random.default_rng(1)
    ds = rng.normal(size=(64, 3))
    ds = np.concatenate([ds, [[0, 0, 1.0], [0, 0, -1.0]]])  # parallel and antiparallel to z
    ds /= np.linalg.norm(ds, axis=1, keepdims=True)
    R = np.asarray(jax.vmap(S.frame_toward)(jnp.asarray(ds, jnp.float32)))
    np.testing.assert_allclose(np.einsum("bji,bjk->bik", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-5)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-5)
    np.testing.assert_allclose(R[:, :, 2], ds, atol=1e-5)
    # the observed cloud P R puts d at +z
    np.testing.assert_allclose(np.einsum("bi,bij->bj", ds, R), np.broadcast_to([0, 0, 1.0], ds.shape), atol=1e-5)


@pytest.mark.parametrize("near_frac", [0.0, 1.0])
def test_tilted_view_has_the_tilt_it_reports(near_frac):
    keys = jax.random.split(jax.random.PRNGKey(0), 256)
    up = jnp.asarray(np.random.default_rng(2).normal(size=(256, 3)), jnp.float32)
    up = up / jnp.linalg.norm(up, axis=1, keepdims=True)
    m, theta = jax.jit(jax.vmap(S.tilted_view, in_axes=(0, 0, None, None)), static_argnums=(2, 3))(
        keys, up, near_frac, 30.0)
    m, theta = np.asarray(m), np.asarray(theta)
    np.testing.assert_allclose(np.einsum("bji,bjk->bik", m, m), np.broadcast_to(np.eye(3), m.shape), atol=1e-5)
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-5)
    shown = np.einsum("bij,bj->bi", m, np.asarray(up))  # the view's up
    tilt = np.degrees(np.arccos(np.clip(shown[:, 2], -1, 1)))
    np.testing.assert_allclose(tilt, theta, atol=0.05)
    if near_frac == 1.0:
        assert theta.max() <= 30.0
    else:  # the angle of a uniform direction: about half the views lie below 90°
        assert 0.35 < (theta < 90).mean() < 0.65 and theta.max() > 150


class _MarkerCritic:
    """A critic that knows the answer: the cloud's first point marks its true up, so the tilt of a
    view is the angle of that point from +z.  With it the search must find the up to within the
    resolution of its action set, from any pose."""

    def apply(self, params, views):
        v = views[:, 0]
        return jnp.degrees(jnp.arccos(jnp.clip(v[:, 2] / jnp.linalg.norm(v, axis=-1), -1.0, 1.0)))


def test_search_with_a_perfect_critic_finds_any_up_upside_down_included():
    rng = np.random.default_rng(3)
    b, n = 24, 32
    up = rng.normal(size=(b, 3))
    up[0] = [0, 0, -1.0]  # upside down
    up[1] = [1.0, 0, 0]  # on its side
    up /= np.linalg.norm(up, axis=1, keepdims=True)
    pts = rng.normal(size=(b, n, 3)) * 0.3
    pts[:, 0] = up  # the marker
    env_params = E.make_params([2.0, 8.0], t_max=20, rotations="sphere")
    dirs = jnp.asarray(S.icosphere_directions(1))  # 42 candidates, about 30° apart: refining must do the rest
    found, tilt, moves = jax.jit(lambda p: S.search(_MarkerCritic(), None, p, env_params, dirs, 2))(
        jnp.asarray(pts, jnp.float32))
    err = np.degrees(np.arccos(np.clip(np.sum(np.asarray(found) * up, axis=1), -1, 1)))
    assert err.max() < 2.5, err
    np.testing.assert_allclose(np.asarray(tilt), err, atol=0.1)  # the reported tilt is the final view's
    assert np.asarray(moves).max() > 0  # 42 candidates alone cannot reach 2.5°: the greedy moves did
    assert np.asarray(moves).max() <= env_params.t_max


def test_search_stops_when_no_move_helps():
    """Already upright under the critic: the winning candidate is +z itself and no move is taken."""
    rng = np.random.default_rng(4)
    pts = rng.normal(size=(4, 16, 3)) * 0.3
    pts[:, 0] = [0, 0, 1.0]
    env_params = E.make_params([2.0, 8.0], t_max=20, rotations="sphere")
    dirs = jnp.asarray(S.icosphere_directions(1))  # contains +z
    found, tilt, moves = jax.jit(lambda p: S.search(_MarkerCritic(), None, p, env_params, dirs, 1))(
        jnp.asarray(pts, jnp.float32))
    np.testing.assert_allclose(np.asarray(found), np.broadcast_to([0, 0, 1.0], (4, 3)), atol=1e-5)
    np.testing.assert_array_equal(np.asarray(moves), 0)


def test_scorer_trains_evaluates_and_round_trips(tmp_path, tiny_data_path):
    from upright_jax.eval import evaluate_errors, load_model, make_batch_eval
    from upright_jax.orient.predict import ModelPredictor
    from upright_jax.train import train

    over = [f"data.source={tiny_data_path}", "model.kind=scorer", "env.rotations=sphere",
            "env.step_degrees=[8.0]", "scorer.candidates=1", "scorer.top_k=2", "train.num_updates=4",
            "eval.every=4"]
    cfg = load_config("tiny", over)
    last = train(cfg, str(tmp_path / "a"), progress=False)
    assert set(last) >= {"val_acc15", "val_acc5", "val_identity_acc15", "val_oracle_acc15"}
    assert all(0.0 <= last[k] <= 1.0 for k in ("val_acc15", "val_acc5", "val_oracle_acc15"))
    rows = [json.loads(x) for x in open(tmp_path / "a" / "metrics.jsonl")]
    assert [r["update"] for r in rows] == [1, 2, 3, 4] and all(np.isfinite(r["loss"]) for r in rows)
    assert all(r["phase"] == "supervised" for r in rows)
    # evaluation and the orient tool run the same search on the same points
    config, network, env_params, params, _ = load_model(str(tmp_path / "a"), "latest")
    run = make_batch_eval(network, env_params, "scorer", 64, scorer=config["scorer"], with_points=True)
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.PRNGKey(0), i))(jnp.arange(4))
    from upright_jax.data.dataset import load_dataset

    ds = load_dataset(tiny_data_path)
    out = run(params, jnp.asarray(ds.points[:4]), jnp.asarray(ds.up[:4]), keys)
    pred = ModelPredictor(str(tmp_path / "a"), "latest", tta=1)
    res = pred(np.asarray(out["points"])[:, None])
    err_tool = np.asarray(E.angle_deg(jnp.asarray(res["up"]), out["up_true"]))
    np.testing.assert_allclose(err_tool, np.asarray(out["agent"]), atol=1e-3)
    assert np.all((np.asarray(res["confidence"]) >= 0) & (np.asarray(res["confidence"]) <= 1))
    err = evaluate_errors(run, params, ds.points[:6], ds.up[:6], batch=4)
    assert err["agent"].shape == (6,) and np.all(np.isfinite(err["agent"]))


def test_scorer_update_is_seeded_and_learns(tiny_data_path):
    """The same seed gives the same parameters; a few dozen updates lower the tilt regression loss."""
    from upright_jax.a2c import make_trainer
    from upright_jax.data.dataset import load_dataset

    cfg = load_config("tiny", [f"data.source={tiny_data_path}", "model.kind=scorer", "train.lr=3e-3"])
    tr = make_trainer(cfg)
    ds = load_dataset(tiny_data_path)
    pts, up = jnp.asarray(ds.points), jnp.asarray(ds.up)
    update = jax.jit(tr.update)

    def run(n):
        st, losses = tr.init(jax.random.PRNGKey(0)), []
        for _ in range(n):
            st, m = update(st, pts, up)
            losses.append(float(m["loss"]))
        return st, losses

    a, la = run(40)
    b, lb = run(40)
    assert la == lb
    for x, y in zip(jax.tree_util.tree_leaves(a.params), jax.tree_util.tree_leaves(b.params)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert np.mean(la[-10:]) < 0.8 * np.mean(la[:5]), (la[:5], la[-10:])


def test_rival_views_show_the_shape_near_upright_upside_down_and_on_its_sides():
    keys = jax.random.split(jax.random.PRNGKey(5), 64)
    up = jnp.asarray(np.random.default_rng(6).normal(size=(64, 3)), jnp.float32)
    up = up / jnp.linalg.norm(up, axis=1, keepdims=True)
    m, theta = jax.jit(jax.vmap(S.rival_views, in_axes=(0, 0, None, None)), static_argnums=(2, 3))(keys, up, 8, 30.0)
    m, theta = np.asarray(m), np.asarray(theta)
    assert m.shape == (64, 8, 3, 3) and theta.shape == (64, 8)
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-5)
    shown = np.einsum("bvij,bj->bvi", m, np.asarray(up))
    np.testing.assert_allclose(np.degrees(np.arccos(np.clip(shown[..., 2], -1, 1))), theta, atol=0.05)
    t0 = theta[:, 0]
    assert t0.max() <= 30.0
    np.testing.assert_allclose(theta[:, 1], 180.0 - t0, atol=0.05)  # upside down
    assert np.all(np.abs(theta[:, 2:6] - 90.0) <= t0[:, None] + 0.05)  # on a side
    assert np.all(np.argmin(theta[:, :6], axis=1) == 0)  # the first is the most upright
    with pytest.raises(ValueError, match="rivals"):
        from upright_jax.a2c import make_trainer

        make_trainer(load_config("tiny", ["model.kind=scorer", "scorer.rivals=True", "scorer.views=4"]))


def test_max_mean_pooling_keeps_the_encoder_layout_and_sees_where_the_points_are():
    """``model.pool = max_mean``: the same encoder parameters as the max-pool, twice the features;
    two clouds with the same envelope but their points massed at opposite ends score differently."""
    from upright_jax.networks import PointNetEncoder, TiltScorer

    x = jnp.asarray(np.random.default_rng(7).normal(size=(2, 32, 3)), jnp.float32)
    enc_max, enc_mean = PointNetEncoder((8, 16), pool="max"), PointNetEncoder((8, 16), pool="max_mean")
    p_max = enc_max.init(jax.random.PRNGKey(0), x)
    p_mean = enc_mean.init(jax.random.PRNGKey(0), x)
    assert jax.tree_util.tree_structure(p_max) == jax.tree_util.tree_structure(p_mean)
    f_max, f_mean = enc_max.apply(p_max, x), enc_mean.apply(p_max, x)
    assert f_max.shape == (2, 16) and f_mean.shape == (2, 32)
    np.testing.assert_allclose(np.asarray(f_mean[:, :16]), np.asarray(f_max), rtol=1e-5, atol=1e-6)
    # a box's corners, with extra points repeated at the top or at the bottom: same max, other mean
    corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], np.float32)
    top = np.concatenate([corners, np.repeat(corners[corners[:, 2] > 0], 6, axis=0)])
    bottom = top * np.array([1, 1, -1], np.float32)
    net = TiltScorer(encoder=(8, 16), fc=(16,), pool="max_mean")
    params = net.init(jax.random.PRNGKey(1), jnp.asarray(top[None]))
    v = np.asarray(net.apply(params, jnp.asarray(np.stack([top, bottom]))))
    assert abs(v[0] - v[1]) > 1e-3
    with pytest.raises(ValueError, match="pool"):
        PointNetEncoder((8,), pool="sum").init(jax.random.PRNGKey(0), x)
