"""Mixtures of sources, the weighted sampler, augmentation and the full-sphere action set."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from upright_jax import env as E
from upright_jax.a2c import augment_clouds, compose_clouds, draw_point_indices, sample_batch
from upright_jax.data.dataset import DatasetError, save_dataset, split_by_name
from upright_jax.data.sources import check_disjoint, load_mixture, make_pool, mixture_entries

from conftest import synthetic_dataset


def _renamed(ds, prefix, n_points=None):
    names = np.asarray([f"{prefix}{n}" for n in ds.name])
    return dataclasses.replace(ds, name=names, split=split_by_name(names), source=prefix)


@pytest.fixture()
def two_sources(tmp_path):
    a = _renamed(synthetic_dataset(60, 128, seed=1), "a")
    b = _renamed(synthetic_dataset(20, 64, seed=2), "b")
    pa, pb = tmp_path / "a.npz", tmp_path / "b.npz"
    save_dataset(a, str(pa))
    save_dataset(b, str(pb))
    cfg = {"source": "procedural", "scan": "complete", "n_shapes": 10, "stored_points": 96, "library_seed": 0,
           "mixture": [{"source": str(pa), "weight": 1.0}, {"source": str(pb), "weight": 3.0}]}
    return cfg


def test_mixture_sampler_draws_each_source_at_its_weight(two_sources):
    entries, parts = load_mixture(two_sources, progress=False)
    assert [p.n_points for p in parts] == [96, 96]  # resampled to stored_points
    pool = make_pool(entries, parts, "train")
    np.testing.assert_allclose(pool.source_weights, [0.25, 0.75])
    np.testing.assert_allclose(pool.weights.sum(), 1.0, rtol=1e-5)
    pts, up, w = jnp.asarray(pool.dataset.points), jnp.asarray(pool.dataset.up), jnp.asarray(pool.weights)
    # tag every cloud by its source through its first coordinate, then count draws
    tag = jnp.asarray(pool.source_index, jnp.float32)
    pts = pts.at[:, :, 0].set(tag[:, None])
    drawn, _ = jax.jit(sample_batch, static_argnums=(3, 4))(jax.random.PRNGKey(0), pts, up, 20000, 4, w)
    frac_b = float((drawn[:, 0, 0] == 1.0).mean())
    assert abs(frac_b - 0.75) < 0.015, frac_b
    # uniform within a source: source a's 60·0.8 clouds are all drawn at about the same rate
    a_rows = np.flatnonzero(pool.source_index == 0)
    assert np.allclose(pool.weights[a_rows], pool.weights[a_rows[0]])


def test_mixture_splits_stay_disjoint_by_name(two_sources):
    entries, parts = load_mixture(two_sources, progress=False)
    pools = {s: make_pool(entries, parts, s) for s in ("train", "val", "test")}
    names = {s: set(p.dataset.name.tolist()) for s, p in pools.items()}
    assert names["train"] and names["val"] and names["test"]
    assert not (names["train"] & names["val"]) and not (names["train"] & names["test"])
    assert not (names["val"] & names["test"])
    check_disjoint(parts)
    # the same shape name in two splits (a mesh built twice with different splits) is refused
    bad = dataclasses.replace(parts[1], name=parts[0].name[: len(parts[1])],
                              split=(parts[0].split[: len(parts[1])] + 1) % 3)
    with pytest.raises(DatasetError, match="two splits"):
        check_disjoint([parts[0], bad])


def test_mixture_entries_are_checked():
    base = {"source": "procedural", "scan": "complete", "n_shapes": 10, "stored_points": 64, "library_seed": 0}
    assert mixture_entries(base)[0]["label"] == "procedural_complete"
    with pytest.raises(DatasetError, match="weight"):
        mixture_entries({**base, "mixture": [{"source": "x", "weight": -1}]})
    with pytest.raises(DatasetError, match="every weight is 0"):
        mixture_entries({**base, "mixture": [{"source": "x", "weight": 0}]})
    with pytest.raises(DatasetError, match="unknown key"):
        mixture_entries({**base, "mixture": [{"source": "x", "colour": 1}]})
    with pytest.raises(DatasetError, match="label"):
        mixture_entries({**base, "mixture": [{"source": "procedural"}, {"source": "procedural"}]})


def test_augmentation_keeps_up_true_and_clouds_normalised():
    key = jax.random.PRNGKey(3)
    # a flat slab (up +z) tilted: after per-axis scaling the slab's normal must still be the up vector
    rng = np.random.default_rng(0)
    slab = np.c_[rng.uniform(-1, 1, (256, 2)), np.zeros(256)]
    R = np.asarray(E.sample_sphere_rotation(jax.random.PRNGKey(1)))
    pts = jnp.asarray((slab @ R.T)[None], jnp.float32)
    up = jnp.asarray((R @ [0.0, 0.0, 1.0])[None], jnp.float32)
    p2, u2 = augment_clouds(key, pts, up, {"scale": 0.3, "noise_std": 0.0})
    c = np.asarray(p2[0])
    normal = np.linalg.svd(c - c.mean(0))[2][-1]  # least-spread direction of the scaled slab
    assert abs(abs(float(normal @ np.asarray(u2[0]))) - 1.0) < 1e-4
    np.testing.assert_allclose(np.linalg.norm(u2, axis=-1), 1.0, rtol=1e-5)
    np.testing.assert_allclose(np.abs(c.mean(0)), 0.0, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(c, axis=-1).max(), 1.0, rtol=1e-5)
    p3, _ = augment_clouds(key, pts, up, {"noise_std": 0.05})
    assert float(jnp.abs(p3 - pts).max()) > 0.01  # noise did something
    # uneven density draws distinct points (without replacement) and favours one side
    big = jnp.asarray(rng.uniform(-1, 1, size=(64, 1024, 3)), jnp.float32)
    idx = draw_point_indices(key, big, 128, 8.0)
    assert all(len(np.unique(np.asarray(x))) == 128 for x in idx)
    picked = np.take_along_axis(np.asarray(big), np.asarray(idx)[..., None], axis=1)
    assert np.linalg.norm(picked.mean(1), axis=-1).mean() > 0.3  # pulled toward a random side
    uniform = np.take_along_axis(np.asarray(big), np.asarray(draw_point_indices(key, 1024, 128, 0.0, 64))[..., None], 1)
    assert np.linalg.norm(uniform.mean(1), axis=-1).mean() < 0.15
    d, _ = sample_batch(key, big, jnp.tile(E.Z, (64, 1)), 8, 128, None, {"density": 8.0})
    np.testing.assert_allclose(np.linalg.norm(np.asarray(d), axis=-1).max(1), 1.0, rtol=1e-5)
    # adding cutout leaves a density draw as it was (old runs draw the same points)
    np.testing.assert_array_equal(np.asarray(idx), np.asarray(draw_point_indices(key, big, 128, 8.0, 1, 0.0)))


def test_composed_scenes_stand_on_one_floor_or_on_top_and_keep_the_up():
    rng = np.random.default_rng(5)
    b, n = 16, 2048
    # points on the faces of boxes of random sizes, each tilted by its own rotation (its up is R ẑ)
    p = rng.uniform(-1, 1, size=(b, n, 3))
    axis = rng.integers(0, 3, size=(b, n, 1))
    np.put_along_axis(p, axis, rng.choice([-1.0, 1.0], size=(b, n, 1)), axis=2)
    p = p * rng.uniform(0.3, 1.0, size=(b, 1, 3))
    Rs = np.stack([np.asarray(E.sample_sphere_rotation(k)) for k in jax.random.split(jax.random.PRNGKey(2), b)])
    pts = jnp.asarray(np.einsum("bij,bnj->bni", Rs, p), jnp.float32)
    up = jnp.asarray(Rs[:, :, 2], jnp.float32)
    key = jax.random.PRNGKey(7)
    out, u2 = compose_clouds(key, pts, up, 1.0)
    np.testing.assert_array_equal(np.asarray(u2), np.asarray(up))  # the scene's up is the shape's
    o = np.asarray(out)
    np.testing.assert_allclose(np.abs(o.mean(1)), 0.0, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(o, axis=-1).max(1), 1.0, rtol=1e-5)
    h = np.einsum("bni,bi->bn", o, np.asarray(up))  # heights along the up
    beside = on_top = 0
    for k in range(b):
        # the shape keeps at least the first half of the points, the partner has at least the last quarter
        lo_s, hi_s, lo_p = h[k, : n // 2].min(), h[k, : n // 2].max(), h[k, -n // 4:].min()
        assert not np.allclose(o[k], np.asarray(pts[k]))
        assert abs(h[k].min() - lo_s) < 0.02  # nothing lies below the floor the shape stands on
        beside += abs(lo_p - lo_s) < 0.02  # the partner on the same floor
        on_top += abs(lo_p - hi_s) < 0.02  # or on the shape's top
        assert abs(lo_p - lo_s) < 0.02 or abs(lo_p - hi_s) < 0.02, (k, lo_s, hi_s, lo_p)
    assert beside > 0 and on_top > 0
    # probability 0 leaves every cloud as drawn, and sample_batch composes only when asked
    same, _ = compose_clouds(key, pts, up, 0.0)
    np.testing.assert_array_equal(np.asarray(same), np.asarray(pts))
    plain = np.asarray(sample_batch(key, pts, up, 8, 256)[0])
    np.testing.assert_array_equal(np.asarray(sample_batch(key, pts, up, 8, 256, None, {"compose": 0.0})[0]), plain)
    assert not np.allclose(np.asarray(sample_batch(key, pts, up, 8, 256, None, {"compose": 1.0})[0]), plain)


def test_cutout_leaves_a_hole_and_draws_distinct_points():
    rng = np.random.default_rng(3)
    key = jax.random.PRNGKey(4)
    big = rng.normal(size=(32, 1024, 3))
    big = jnp.asarray(big / np.linalg.norm(big, axis=-1, keepdims=True), jnp.float32)  # points on the unit sphere
    idx = np.asarray(draw_point_indices(key, big, 256, 0.0, 32, 1.0))
    assert all(len(np.unique(x)) == 256 for x in idx)  # without replacement

    def widest_gap(b, chosen):  # how far the stored point farthest from every chosen one lies from them
        stored = np.asarray(big[b])
        return np.linalg.norm(stored[:, None] - stored[chosen][None], axis=-1).min(1).max()

    holes = np.mean([widest_gap(b, idx[b]) for b in range(32)])
    plain_idx = np.asarray(draw_point_indices(key, big, 256, 1e-6, 32, 0.0))  # the same draw without the hole
    plain = np.mean([widest_gap(b, plain_idx[b]) for b in range(32)])
    assert plain < 0.4  # 256 of 1024 points on the sphere leave gaps of about 0.3
    assert holes > plain + 0.15  # r ~ U[0, 1]: a cap of mean radius 0.5 is left empty
    # sample_batch applies it, and the clouds stay unit-radius and centred as stored
    pts, u = sample_batch(key, big, jnp.tile(E.Z, (32, 1)), 8, 256, None, {"cutout": 0.5})
    assert pts.shape == (8, 256, 3)
    np.testing.assert_allclose(np.asarray(u), np.tile(np.asarray(E.Z), (8, 1)))


def test_sphere_action_set_turns_an_upside_down_shape_over():
    params = E.make_params([4.0, 16.0], t_max=20, rotations="sphere")
    pts = jnp.asarray(np.random.default_rng(0).normal(size=(64, 3)), jnp.float32)
    oracle = jax.jit(lambda st: E.rollout_oracle(st, params))
    for axis in ([1.0, 0.0, 0.0], [0.3, 0.7, 0.0], [0.0, 1.0, 0.0]):
        flip = E.axis_angle(jnp.asarray(axis), jnp.pi)  # exactly upside down: up = -z in the input
        state = E.init_state(pts @ flip.T, flip @ E.Z)
        assert float(E.angle_deg(state.up_pred, state.up_true)) > 179.0
        final = oracle(state)
        assert float(E.angle_deg(final.up_pred, final.up_true)) < 5.0
    # the hemisphere action set (4° only) cannot: 20 x 4° = 80° of turning at most
    small = E.make_params([4.0], t_max=20)
    final = jax.jit(lambda st: E.rollout_oracle(st, small))(E.init_state(pts @ flip.T, flip @ E.Z))
    assert float(E.angle_deg(final.up_pred, final.up_true)) > 90.0


def test_pca_start_frame_is_a_proper_rotation_equivariant_up_to_sign_flips():
    rng = np.random.default_rng(0)
    pts = jnp.asarray(rng.normal(size=(300, 3)) * [3.0, 2.0, 1.0], jnp.float32)
    V = np.asarray(E.pca_frame(pts))
    np.testing.assert_allclose(V.T @ V, np.eye(3), atol=1e-5)
    assert abs(np.linalg.det(V) - 1.0) < 1e-5
    assert abs(abs(V[0, 0]) - 1.0) < 0.01 and abs(abs(V[2, 2]) - 1.0) < 0.01  # greatest spread first
    for i in range(5):
        R = np.asarray(E.sample_sphere_rotation(jax.random.PRNGKey(i)))
        M = (R @ V).T @ np.asarray(E.pca_frame(pts @ R.T))  # must be one of the four sign flips
        assert min(np.abs(M - F).max() for F in E.SIGN_FLIPS) < 1e-3
    # every start the environment draws is one of the four variants, and the oracle finishes from it
    params = E.make_params([4.0, 16.0], rotations="sphere", start="pca")
    keys = jax.random.split(jax.random.PRNGKey(0), 24)
    _, s = jax.jit(jax.vmap(lambda k: E.reset(k, pts, E.Z, params)))(keys)
    final = jax.jit(jax.vmap(lambda st: E.rollout_oracle(st, params)))(s)
    assert float(E.angle_deg(final.up_pred, final.up_true).max()) < 5.0
    V2 = np.asarray(jax.vmap(E.pca_frame)(s.points))
    seen = {int(np.argmin([np.abs(V2[i] @ F - np.asarray(s.rot[i])).max() for F in E.SIGN_FLIPS])) for i in range(24)}
    assert seen == {0, 1, 2, 3}
