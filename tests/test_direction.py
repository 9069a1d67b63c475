"""The direction classifier (model.kind = "direction"): its grid, its soft targets, its decoding,
its invariance to the principal axes' signs, its training and its answer through ``models``."""

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from upright_jax import env as E
from upright_jax.a2c import direction_targets, make_trainer
from upright_jax.config import load_config
from upright_jax.models import DirectionClassifier, direction_ups
from upright_jax.networks import SIGN_VECTORS, decode_direction, direction_grid, direction_sign_perms


def _tiny_direction(**extra):
    c = load_config("tiny")
    c["model"].update(kind="direction", pool="max_mean", directions=2, **extra)
    c["env"].update(rotations="sphere", start="pca", step_degrees=[4.0, 16.0])
    c["oracle"].update(imitation_coef=0.0, imitation_final=0.0)
    return c


def test_grid_holds_the_axes_and_covers_the_sphere():
    g = direction_grid(3)
    assert g.shape == (218, 3)
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-6)
    for a in np.eye(3):  # the six signed axes are on it exactly
        assert np.isclose((g @ a).max(), 1.0) and np.isclose((g @ -a).max(), 1.0)
    q = np.random.default_rng(0).normal(size=(20000, 3))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    assert np.degrees(np.arccos(np.clip((q @ g.T).max(1), -1, 1))).max() < 13.0


def test_sign_perms_map_the_grid_onto_itself():
    g = direction_grid(3)
    perms = direction_sign_perms(g)
    for s, sg in enumerate(SIGN_VECTORS):
        np.testing.assert_allclose(g[perms[s]], g * sg, atol=1e-6)
        assert sorted(perms[s]) == list(range(len(g)))  # a permutation


def test_targets_peak_at_the_true_up_and_decoding_recovers_it():
    g = jnp.asarray(direction_grid(3))
    rng = np.random.default_rng(1)
    up = rng.normal(size=(64, 3))
    up[0] = [0, 0, -1.0]
    up /= np.linalg.norm(up, axis=1, keepdims=True)
    q = direction_targets(jnp.asarray(up, jnp.float32), g, 10.0)
    np.testing.assert_allclose(q.sum(-1), 1.0, atol=1e-5)
    nearest = np.argmax(up @ np.asarray(g).T, axis=1)
    np.testing.assert_array_equal(np.argmax(np.asarray(q), axis=1), nearest)
    # the target itself, decoded, is within a few degrees of the truth: finer than the grid (whose
    # nearest direction alone is up to 12.6° off), the rest is the refining agent's
    err = np.asarray(E.angle_deg(decode_direction(jnp.log(q), g), jnp.asarray(up, jnp.float32)))
    assert err.max() < 6.0 and err.mean() < 3.0, (err.max(), err.mean())


def test_symmetrized_answer_does_not_depend_on_the_axes_signs():
    c = _tiny_direction()
    tr = make_trainer(c)
    ts = tr.init(jax.random.PRNGKey(0))
    pts = jnp.asarray(np.random.default_rng(2).normal(size=(3, 64, 3)) * [1.0, 0.6, 0.3], jnp.float32)
    settings = DirectionClassifier.settings_of(c)
    assert settings["symmetrize"] and settings["directions"] == 2
    answers = []
    for f in range(4):
        flips = jnp.broadcast_to(jnp.asarray(E.SIGN_FLIPS)[f], (3, 3, 3))
        up, check = direction_ups(tr.network, ts.params, settings, pts, flips)
        np.testing.assert_allclose(np.linalg.norm(up, axis=-1), 1.0, atol=1e-5)
        assert np.all(np.asarray(check) >= 0) and np.all(np.isfinite(np.asarray(check)))
        answers.append(np.asarray(up))
    for a in answers[1:]:
        np.testing.assert_allclose(a, answers[0], atol=1e-4)
    # without the symmetrization a random network's answer moves with the signs
    plain = [np.asarray(direction_ups(tr.network, ts.params, dict(settings, symmetrize=False), pts,
                                      jnp.broadcast_to(jnp.asarray(E.SIGN_FLIPS)[f], (3, 3, 3)))[0]) for f in range(4)]
    assert max(np.abs(p - plain[0]).max() for p in plain[1:]) > 1e-3


def test_training_lowers_the_loss_and_is_seeded():
    c = _tiny_direction()
    c["train"].update(num_envs=16, lr=3e-3)
    tr = make_trainer(c)
    rng = np.random.default_rng(3)
    pts = jnp.asarray(rng.normal(size=(8, 128, 3)) * [1.0, 0.7, 0.2], jnp.float32)  # flat boxes: up = least spread
    up = jnp.broadcast_to(jnp.asarray([0, 0, 1.0], jnp.float32), (8, 3))
    update = jax.jit(tr.update)

    def run(seed, n):
        ts, losses = tr.init(jax.random.PRNGKey(seed)), []
        for _ in range(n):
            ts, m = update(ts, pts, up)
            losses.append(float(m["loss"]))
        return ts, losses

    ts, losses = run(0, 60)
    assert np.isfinite(losses).all()
    assert np.mean(losses[-10:]) < np.mean(losses[:10]) - 0.2, (losses[:10], losses[-10:])
    ts2, losses2 = run(0, 5)
    np.testing.assert_array_equal(losses2, losses[:5])


def test_needs_a_principal_frame_start():
    c = _tiny_direction()
    c["env"]["start"] = "identity"
    with pytest.raises(ValueError, match="env.start"):
        make_trainer(c)


class _OneHot:
    """A classifier that puts all its mass on one grid direction of the observed frame."""

    def __init__(self, j, d):
        self.j, self.d = j, d

    def apply(self, params, obs):
        return jnp.where(jnp.arange(self.d) == self.j, 0.0, -1e9)[None].repeat(obs.shape[0], 0)


def test_check_is_the_confidence_of_the_mass_near_the_answer():
    from upright_jax.models import SELF_CHECK_SIGMA_DEG
    from upright_jax.orient.predict import CONF_SIGMA_DEG

    assert SELF_CHECK_SIGMA_DEG == CONF_SIGMA_DEG
    g = direction_grid(2)
    j = int(np.argmax(g @ [0.0, 0.0, 1.0]))
    pts = jnp.asarray(np.random.default_rng(5).normal(size=(2, 32, 3)) * [1.0, 0.6, 0.3], jnp.float32)
    flips = jnp.broadcast_to(jnp.eye(3, dtype=jnp.float32), (2, 3, 3))
    # all the mass on one direction, unsymmetrised: the answer is that direction, and sure of it
    up, check = direction_ups(_OneHot(j, len(g)), None, {"directions": 2, "symmetrize": False}, pts, flips)
    np.testing.assert_allclose(np.asarray(check), 0.0, atol=1e-3)
    frames = jax.vmap(E.pca_frame)(pts)
    np.testing.assert_allclose(np.asarray(up), np.asarray(frames[:, :, 2]), atol=1e-5)  # +z of the frame
    # symmetrised, the sign flips split it between +z and -z of the frame: half the mass each
    _, check = direction_ups(_OneHot(j, len(g)), None, {"directions": 2, "symmetrize": True}, pts, flips)
    conf = np.exp(-np.asarray(check) ** 2 / (2 * CONF_SIGMA_DEG**2))
    np.testing.assert_allclose(conf, 0.5, atol=1e-3)


def test_input_axes_answer_exactly_the_signed_axis_with_the_most_mass():
    """``direction_ups(axes=True)`` (``eval.coarse = "input_axes"``, ``orient --axis-aligned``): the
    answer is exactly one of the input frame's six signed axes, the one nearest the classifier's
    mass; turning the cloud by a rotation between axes turns the answer with it; and a trained
    classifier's answers are signed axes whatever the cloud."""
    from upright_jax.models import INPUT_AXES

    g = direction_grid(2)
    j = int(np.argmax(g @ [0.0, 0.0, 1.0]))
    rng = np.random.default_rng(6)
    pts = rng.normal(size=(3, 2000, 3)) * [1.0, 0.6, 0.3]  # principal axes near the input axes
    flips = jnp.broadcast_to(jnp.eye(3, dtype=jnp.float32), (3, 3, 3))
    net, st = _OneHot(j, len(g)), {"directions": 2, "symmetrize": False}
    for R in (np.eye(3), E.CUBE_ROTATIONS[7], E.CUBE_ROTATIONS[19]):
        p = jnp.asarray(pts @ R.T, jnp.float32)
        up, check = direction_ups(net, None, st, p, flips, axes=True)
        frame_z = np.asarray(jax.vmap(E.pca_frame)(p))[:, :, 2]  # where the mass is, in the input frame
        want = INPUT_AXES[np.argmax(frame_z @ INPUT_AXES.T, axis=1)]
        np.testing.assert_array_equal(np.asarray(up), want)
        np.testing.assert_allclose(np.asarray(check), 0.0, atol=1e-3)  # all the mass within 20° of it
    c = _tiny_direction()
    tr = make_trainer(c)
    ts = tr.init(jax.random.PRNGKey(0))
    up, _ = direction_ups(tr.network, ts.params, DirectionClassifier.settings_of(c), jnp.asarray(rng.normal(size=(4, 64, 3)), jnp.float32),
                          jnp.broadcast_to(jnp.eye(3, dtype=jnp.float32), (4, 3, 3)), axes=True)
    assert all(any(np.array_equal(u, a) for a in INPUT_AXES) for u in np.asarray(up))


def test_input_axes_is_refused_for_an_agent():
    from upright_jax.models import coarse_start

    c = load_config("tiny")
    tr = make_trainer(c)
    ts = tr.init(jax.random.PRNGKey(0))
    pts = jnp.asarray(np.random.default_rng(0).normal(size=(2, 32, 3)), jnp.float32)
    st = jax.vmap(E.init_state)(pts, jnp.broadcast_to(E.Z, (2, 3)))
    with pytest.raises(ValueError, match="input_axes.*direction classifier"):
        coarse_start(tr.network, ts.params, st, "input_axes")


def _save_untrained(config, wd):
    from upright_jax.checkpoint import Checkpointer

    ck = Checkpointer(wd)
    ck.save(jax.jit(make_trainer(config).init)(jax.random.PRNGKey(0)), config, best=True)
    ck.close()
    return wd


def test_eval_cli_lists_the_misses_worst_first(tmp_path, tiny_data_path, capsys):
    import json

    from upright_jax.eval import main

    first = _save_untrained(_tiny_direction(), str(tmp_path / "direction"))
    alone = str(tmp_path / "alone.json")
    common = ["--checkpoint", first, "--data", tiny_data_path, "--split", "all", "--rotations", "sphere"]
    assert main(common + ["--json", alone, "--misses"]) == 0
    rows = [l.split() for l in capsys.readouterr().out.splitlines() if l.startswith("overall")]
    rep1 = json.load(open(alone))
    # the table names the model's kind; a model with other moves than the paper's ±4° (the direction
    # configs have ±4° and ±16°) also gets the paper's 20 × 4° oracle on the same samples
    paper = ["oracle"] if "oracle_4deg" in rep1["baselines"] else []
    assert [r[1] for r in rows] == ["do", "classifier", "oracle"] + paper
    assert bool(paper) == (_tiny_direction()["env"]["step_degrees"] != [4.0])
    # --misses lists exactly the samples more than 15° off, worst first
    errs = [m["err_deg"] for m in rep1["misses"]]
    assert len(errs) == round((1 - rep1["acc15"]) * rep1["n"]) and all(e > 15 for e in errs)
    assert errs == sorted(errs, reverse=True) and all(m["name"] for m in rep1["misses"])
    with pytest.raises(SystemExit):  # the cascade is retired: no such option
        main(common + ["--refine", "none"])


def test_ensemble_averages_the_members_distributions_on_their_own_points():
    """``networks.DirectionEnsemble``: its distribution is the mean of its members'; member k sees
    the first ``n_points[k]`` points only; one member is that member itself."""
    from upright_jax.networks import DirectionEnsemble, ensemble_params

    c = _tiny_direction()
    tr = make_trainer(c)
    pa, pb = tr.init(jax.random.PRNGKey(0)).params, tr.init(jax.random.PRNGKey(1)).params
    pts = jnp.asarray(np.random.default_rng(3).normal(size=(2, 64, 3)), jnp.float32)
    net = tr.network
    ens = DirectionEnsemble(members=(net, net), n_points=(32, 64))
    logp = ens.apply(ensemble_params([pa, pb]), pts)
    want = 0.5 * (jax.nn.softmax(net.apply(pa, pts[:, :32])) + jax.nn.softmax(net.apply(pb, pts)))
    np.testing.assert_allclose(np.exp(np.asarray(logp)), np.asarray(want), atol=1e-6)
    np.testing.assert_allclose(np.exp(np.asarray(logp)).sum(-1), 1.0, atol=1e-5)
    one = DirectionEnsemble(members=(net,), n_points=(32,))
    moved = pts.at[:, 32:].set(pts[:, 32:] * 3.0 + 1.0)  # the points it does not see
    np.testing.assert_allclose(np.asarray(one.apply(ensemble_params([pa]), moved)),
                               np.asarray(jax.nn.log_softmax(net.apply(pa, pts[:, :32]))), atol=1e-5)
    settings = DirectionClassifier.settings_of(c)
    flips = jnp.broadcast_to(jnp.eye(3), (2, 3, 3))
    up_e = direction_ups(ens, ensemble_params([pa, pb]), settings, pts, flips)[0]
    np.testing.assert_allclose(np.linalg.norm(np.asarray(up_e), axis=-1), 1.0, atol=1e-5)


def test_exported_ensemble_loads_as_one_model(tmp_path):
    """``checkpoint.export_ensemble``: two classifiers that see 32 and 64 points ship as one model
    whose answers are the ensemble's and whose config names what its members trained on; a member
    of other settings is refused by name."""
    from upright_jax.checkpoint import Checkpointer, CheckpointError, export_ensemble
    from upright_jax.eval import load_model
    from upright_jax.networks import DirectionEnsemble, ensemble_params

    dirs, params = [], []
    for k, n in enumerate((32, 64)):
        c = _tiny_direction()
        c["env"]["n_points"] = n
        c["name"] = f"m{n}"
        if k == 1:  # trained on a mixture: the ensemble names every source its members saw, once
            c["data"]["mixture"] = [{"source": "procedural", "scan": "complete", "weight": 1.0},
                                    {"source": "sh3d", "weight": 1.0}]
        ts = make_trainer(c).init(jax.random.PRNGKey(k))
        ck = Checkpointer(str(tmp_path / f"m{n}"))
        ck.save(ts, c, best=True)
        ck.close()
        dirs.append(str(tmp_path / f"m{n}"))
        params.append(ts.params)
    out = export_ensemble(dirs, str(tmp_path / "ens"))
    config, network, env_params, p, _ = load_model(out)
    assert config["env"]["n_points"] == 64 and [m["n_points"] for m in config["model"]["members"]] == [32, 64]
    assert (tmp_path / "ens" / "config.json").exists()
    assert config["data"]["source"] == "procedural" and config["data"]["scan"] == "complete"
    assert [(e["source"], e.get("scan")) for e in config["data"]["mixture"]] == [("procedural", "complete"),
                                                                                ("sh3d", None)]
    pts = jnp.asarray(np.random.default_rng(4).normal(size=(2, 64, 3)), jnp.float32)
    one = make_trainer(_tiny_direction()).network
    want = DirectionEnsemble(members=(one, one), n_points=(32, 64)).apply(ensemble_params(params), pts)
    np.testing.assert_allclose(np.asarray(network.apply(p, pts)), np.asarray(want), atol=1e-5)
    # ens#k: member k alone, its own points and parameters, the same answers as the member
    for k, n in enumerate((32, 64)):
        ck_, net_k, env_k, p_k, _ = load_model(f"{out}#{k}")
        assert ck_["env"]["n_points"] == n and not ck_["model"]["members"]
        np.testing.assert_allclose(np.asarray(net_k.apply(p_k, pts[:, :n])),
                                   np.asarray(one.apply(params[k], pts[:, :n])), atol=1e-6)
    with pytest.raises(CheckpointError, match="no member 2"):
        load_model(f"{out}#2")
    flips = jnp.broadcast_to(jnp.eye(3), (2, 3, 3))
    up = direction_ups(network, p, DirectionClassifier.settings_of(config), pts, flips)[0]
    np.testing.assert_allclose(np.linalg.norm(np.asarray(up), axis=-1), 1.0, atol=1e-5)
    odd = _tiny_direction()
    odd["direction"]["symmetrize"] = False
    ck = Checkpointer(str(tmp_path / "odd"))
    ck.save(make_trainer(odd).init(jax.random.PRNGKey(5)), odd, best=True)
    ck.close()
    with pytest.raises(CheckpointError, match="odd.*settings differ"):
        export_ensemble([dirs[0], str(tmp_path / "odd")], str(tmp_path / "bad"))
    assert not (tmp_path / "bad").exists()


def _rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def test_local_shape_turns_with_the_cloud_and_finds_a_planes_normal():
    """``networks.local_shape``: moving the cloud leaves it unchanged, turning the cloud turns each
    point's offset and covariance with it (R o, R C Rᵀ), and on a flat patch the window's least
    spread is along the patch's normal; two scales give the features of each, side by side."""
    from upright_jax.networks import local_shape

    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.5, 0.5, (2, 200, 3)).astype(np.float32)
    pts[1, :, 2] = 0.002 * rng.normal(size=200)  # cloud 1: a flat patch in the xy plane
    f = np.asarray(local_shape(jnp.asarray(pts), (0.1,)), np.float64)
    assert f.shape == (2, 200, 9) and np.all(np.isfinite(f))
    np.testing.assert_allclose(np.asarray(local_shape(jnp.asarray(pts + 0.3), (0.1,))), f, atol=2e-4)
    r = _rotation(1)
    g = np.asarray(local_shape(jnp.asarray(pts @ r.T), (0.1,)), np.float64)
    np.testing.assert_allclose(g[..., :3], f[..., :3] @ r.T, atol=2e-4)
    iu = np.triu_indices(3)

    def full(c):
        m = np.zeros(c.shape[:-1] + (3, 3))
        m[..., iu[0], iu[1]] = c
        m[..., iu[1], iu[0]] = c
        return m

    np.testing.assert_allclose(full(g[..., 3:]), r @ full(f[..., 3:]) @ r.T, atol=2e-4)
    cov = full(f[1, :, 3:])
    w, v = np.linalg.eigh(cov)
    assert np.all(np.abs(v[:, 2, 0]) > 0.99)  # least spread along z, the patch's normal
    assert np.all(w[:, 0] < 0.01 * w[:, 2])
    two = np.asarray(local_shape(jnp.asarray(pts), (0.1, 0.3)))
    assert two.shape == (2, 200, 18)
    np.testing.assert_allclose(two[..., :9], f, atol=1e-5)


def test_local_scales_reach_the_network_and_leave_old_fingerprints_alone(tmp_path):
    """``model.local_scales``: the direction classifier's first layer (and the agent's) then takes
    3 + 9·S inputs, it trains, an ensemble member keeps its own setting, and a config without it
    has the same fingerprint as before the key existed (old runs still resume)."""
    from upright_jax.checkpoint import MEMBER_KEYS
    from upright_jax.config import fingerprint

    c = _tiny_direction(local_scales=[0.1, 0.2])
    tr = make_trainer(c)
    ts = tr.init(jax.random.PRNGKey(0))
    assert ts.params["params"]["encoder"]["Dense_0"]["kernel"].shape[0] == 3 + 18
    pts = jnp.asarray(np.random.default_rng(2).normal(size=(8, 64, 3)), jnp.float32)
    up = jnp.tile(jnp.array([[0.0, 0.0, 1.0]]), (8, 1))
    ts2, m = jax.jit(tr.update)(ts, pts, up)
    assert np.isfinite(float(m["loss"])) and not np.allclose(
        np.asarray(ts2.params["params"]["encoder"]["Dense_0"]["kernel"]),
        np.asarray(ts.params["params"]["encoder"]["Dense_0"]["kernel"]))
    assert "local_scales" in MEMBER_KEYS
    agent = make_trainer(load_config("tiny", ["model.local_scales=[0.1]"])).init(jax.random.PRNGKey(0))
    assert agent.params["params"]["encoder"]["Dense_0"]["kernel"].shape[0] == 3 + 9
    plain = _tiny_direction()
    old = {**plain, "model": {k: v for k, v in plain["model"].items() if k != "local_scales"}}
    assert fingerprint(plain) == fingerprint(old) != fingerprint(c)


def test_upper_half_keeps_the_answer_above_the_horizon_and_leaves_upper_answers_alone():
    """``direction_ups(upper=True)`` (``eval.coarse = "axis_upper"``, ``orient --roughly-upright``):
    every answer points into the input frame's upper half; an answer that was already well above
    the horizon (so its whole refinement window is) is unchanged, one below it is moved."""
    c = _tiny_direction()
    tr = make_trainer(c)
    ts = tr.init(jax.random.PRNGKey(0))
    rng = np.random.default_rng(7)
    base = rng.normal(size=(64, 3)) * [1.0, 0.6, 0.3]
    pts = jnp.asarray(np.stack([base @ _rotation(s).T for s in range(32)]), jnp.float32)
    flips = jnp.broadcast_to(jnp.asarray(E.SIGN_FLIPS)[0], (32, 3, 3))
    settings = DirectionClassifier.settings_of(c)
    up, _ = direction_ups(tr.network, ts.params, settings, pts, flips)
    up_u, check_u = direction_ups(tr.network, ts.params, settings, pts, flips, upper=True)
    up, up_u = np.asarray(up), np.asarray(up_u)
    np.testing.assert_allclose(np.linalg.norm(up_u, axis=-1), 1.0, atol=1e-5)
    assert np.all(np.isfinite(np.asarray(check_u)))
    assert np.all(up_u[:, 2] >= -1e-6), up_u[:, 2].min()
    high, low = up[:, 2] > np.sin(np.radians(40.0)), up[:, 2] < 0.0
    assert high.any() and low.any()  # both cases occur among these 32 turns
    np.testing.assert_allclose(up_u[high], up[high], atol=1e-5)
    assert np.all(np.abs(up_u[low] - up[low]).max(-1) > 1e-2)


def test_roughly_upright_keeps_a_direction_classifier_to_the_upper_half(tmp_path):
    """The orient tool's ``roughly_upright`` switches a direction classifier to ``axis_upper``: its
    answers lie in the half that the prior axis points into."""
    from upright_jax.orient import Orienter
    from upright_jax.orient.predict import ModelPredictor

    pred = ModelPredictor(_save_untrained(_tiny_direction(), str(tmp_path / "d")), tta=2, alternatives=2)
    assert pred.coarse == "none"
    o = Orienter(pred, batch_size=4, roughly_upright="y")
    assert pred.coarse == "axis_upper"
    rng = np.random.default_rng(3)
    base = rng.normal(size=(200, 3)) * [1.0, 0.6, 0.3]
    rs = [o.orient_points(base @ _rotation(s).T) for s in range(6)]
    ups = np.array([r.up for r in rs])
    assert np.all(ups @ [0.0, 1.0, 0.0] >= -1e-5), ups
    # its alternatives too, turned back from the prior's frame like the answer
    alts = np.array([a["up"] for r in rs for a in r.alternatives])
    assert len(alts) and np.all(alts @ [0.0, 1.0, 0.0] >= -1e-5), alts


def test_knn_indices_are_the_nearest_points_and_start_with_each_point_itself():
    """``networks.knn_indices`` against a brute-force sort, on a cloud with distinct distances; a
    ``k`` beyond the cloud is an error that names the setting."""
    from upright_jax.networks import knn_indices

    pts = np.random.default_rng(3).normal(size=(2, 50, 3)).astype(np.float32)
    idx = np.asarray(knn_indices(jnp.asarray(pts), 6))
    assert idx.shape == (2, 50, 6)
    d = np.linalg.norm(pts[:, :, None] - pts[:, None], axis=-1)
    want = np.argsort(d, axis=-1)[..., :6]
    np.testing.assert_array_equal(idx[..., 0], np.broadcast_to(np.arange(50), (2, 50)))
    np.testing.assert_array_equal(np.sort(idx, -1), np.sort(want, -1))
    with pytest.raises(ValueError, match="model.edge_k"):
        knn_indices(jnp.asarray(pts), 51)


def test_neighbour_max_matches_the_plain_gather_in_value_and_gradient():
    """``networks.neighbour_max``'s winner-only gradient is autodiff's of the plain gather-then-max
    (no ties in random features), and its value is the brute-force maximum."""
    from upright_jax.networks import knn_indices, neighbour_max

    rng = np.random.default_rng(4)
    pts = jnp.asarray(rng.normal(size=(3, 40, 3)), jnp.float32)
    feat = jnp.asarray(rng.normal(size=(3, 40, 5)), jnp.float32)
    w = jnp.asarray(rng.normal(size=(3, 40, 5)), jnp.float32)
    idx = knn_indices(pts, 7)

    def plain(f):
        return jax.vmap(lambda t, i: t[i])(f, idx).max(axis=2)

    np.testing.assert_allclose(np.asarray(neighbour_max(feat, idx)), np.asarray(plain(feat)), rtol=0, atol=0)
    brute = np.stack([[np.asarray(feat)[b][np.asarray(idx)[b, i]].max(0) for i in range(40)] for b in range(3)])
    np.testing.assert_allclose(np.asarray(neighbour_max(feat, idx)), brute, atol=0)
    g_custom = jax.grad(lambda f: jnp.sum(w * neighbour_max(f, idx)))(feat)
    g_plain = jax.grad(lambda f: jnp.sum(w * plain(f)))(feat)
    np.testing.assert_allclose(np.asarray(g_custom), np.asarray(g_plain), atol=1e-6)


def test_edge_conv_reaches_the_encoder_trains_and_follows_the_points():
    """``model.edge``: the encoder gets an ``edge`` submodule whose output widens the PointNet's
    first layer, it trains, its per-point output moves with the points when they are permuted (a
    function of the cloud, not of the order), an ensemble member keeps the setting, and a config
    without it keeps its old fingerprint (old runs still resume)."""
    from upright_jax.checkpoint import MEMBER_KEYS
    from upright_jax.config import fingerprint
    from upright_jax.networks import EdgeConv, knn_indices

    c = _tiny_direction(local_scales=[0.1], edge=[8], edge_k=4)
    tr = make_trainer(c)
    ts = tr.init(jax.random.PRNGKey(0))
    enc = ts.params["params"]["encoder"]
    assert enc["Dense_0"]["kernel"].shape[0] == 3 + 9 + 8
    assert set(enc["edge"]) == {"centre", "neighbour"}
    pts = jnp.asarray(np.random.default_rng(2).normal(size=(8, 64, 3)), jnp.float32)
    up = jnp.tile(jnp.array([[0.0, 0.0, 1.0]]), (8, 1))
    ts2, m = jax.jit(tr.update)(ts, pts, up)
    assert np.isfinite(float(m["loss"]))
    assert not np.allclose(np.asarray(ts2.params["params"]["encoder"]["edge"]["neighbour"]["kernel"]),
                           np.asarray(enc["edge"]["neighbour"]["kernel"]))
    two = EdgeConv((8, 6))  # the per-edge path (more than one layer)
    x = pts[:2, :30]
    p2 = two.init(jax.random.PRNGKey(1), x, knn_indices(x, 5))
    out = two.apply(p2, x, knn_indices(x, 5))
    perm = np.random.default_rng(5).permutation(30)
    out_p = two.apply(p2, x[:, perm], knn_indices(x[:, perm], 5))
    assert out.shape == (2, 30, 6)
    np.testing.assert_allclose(np.asarray(out_p), np.asarray(out)[:, perm], atol=1e-5)
    assert {"edge", "edge_k"} <= set(MEMBER_KEYS)
    plain = _tiny_direction()
    old = {**plain, "model": {k: v for k, v in plain["model"].items() if k not in ("edge", "edge_k")}}
    assert fingerprint(plain) == fingerprint(old) != fingerprint(c)


def test_dropout_drops_in_training_only_and_keeps_the_parameters():
    """``model.dropout``: no parameter is added (a checkpoint trained with it loads as any other),
    a call without a key (evaluation, the orient tool) is the plain network, a call with a key
    zeroes about that fraction of the FC stack's outputs and is the same for the same key, the
    trainer learns with it, and a config without it keeps its old fingerprint."""
    from upright_jax.config import fingerprint
    from upright_jax.a2c import make_network
    from upright_jax.networks import FCStack

    c = _tiny_direction(dropout=0.5)
    plain_cfg = _tiny_direction()
    net, plain = make_network(c["model"], 5), make_network(plain_cfg["model"], 5)
    pts = jnp.asarray(np.random.default_rng(3).normal(size=(4, 64, 3)), jnp.float32)
    params = plain.init(jax.random.PRNGKey(0), pts)
    assert jax.tree_util.tree_structure(net.init(jax.random.PRNGKey(0), pts)) == jax.tree_util.tree_structure(params)
    np.testing.assert_array_equal(np.asarray(net.apply(params, pts)), np.asarray(plain.apply(params, pts)))
    k = jax.random.PRNGKey(7)
    a, b = net.apply(params, pts, dropout_key=k), net.apply(params, pts, dropout_key=k)
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert not np.allclose(np.asarray(a), np.asarray(plain.apply(params, pts)))
    one = FCStack((256,), "layer", 0.5)  # one layer: about half the live outputs zeroed, the rest scaled by 2
    x = jnp.asarray(np.random.default_rng(4).normal(size=(16, 10)), jnp.float32)
    p1 = one.init(jax.random.PRNGKey(1), x)
    y, y_drop = np.asarray(one.apply(p1, x)), np.asarray(one.apply(p1, x, k))
    alive, kept = y > 0, y_drop != 0
    assert 0.4 < ((y_drop == 0) & alive).sum() / alive.sum() < 0.6
    np.testing.assert_allclose(y_drop[kept], 2.0 * y[kept], rtol=1e-5)
    tr = make_trainer(c)
    ts = tr.init(jax.random.PRNGKey(0))
    up = jnp.tile(jnp.array([[0.0, 0.0, 1.0]]), (8, 1))
    ts2, m = jax.jit(tr.update)(ts, jnp.tile(pts, (2, 1, 1)), up)
    assert np.isfinite(float(m["loss"]))
    old = {**plain_cfg, "model": {k: v for k, v in plain_cfg["model"].items() if k != "dropout"}}
    assert fingerprint(plain_cfg) == fingerprint(old) != fingerprint(c)
    with pytest.raises(ValueError, match="model.dropout is for the direction classifier"):
        make_network({**load_config("tiny")["model"], "dropout": 0.3}, 5)  # an agent would ignore it silently


def _deg(a, b):
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def test_modes_are_the_peaks_far_apart_in_order_with_their_mass():
    """``networks.direction_modes``: mode 0 is ``decode_direction``'s answer; the next ones are the
    other peaks, most probable first, at least 45° apart, each with the probability near it; a
    distribution with no probability left (``-inf`` everywhere else) gives later modes of mass 0."""
    from upright_jax.networks import direction_modes

    g = direction_grid(2)
    jz, jx = int(np.argmax(g @ [0.0, 0.0, 1.0])), int(np.argmax(g @ [1.0, 0.0, 0.0]))
    p = np.full(len(g), 0.1 / len(g))
    p[jz] += 0.6
    p[jx] += 0.3
    logp = jnp.asarray(np.log(p)[None], jnp.float32)
    ups, mass = (np.asarray(x)[0] for x in direction_modes(logp, jnp.asarray(g), 3))
    np.testing.assert_allclose(ups[0], np.asarray(decode_direction(logp, jnp.asarray(g)))[0], atol=1e-6)
    assert _deg(ups[0], [0, 0, 1]) < 5 and _deg(ups[1], [1, 0, 0]) < 5
    assert all(_deg(ups[i], ups[j]) >= 45 for i in range(3) for j in range(i))
    near = lambda u: p[(g @ u) >= np.cos(np.radians(20.0))].sum()  # noqa: E731
    np.testing.assert_allclose(mass, [near(u) for u in ups], atol=1e-5)
    assert mass[0] > mass[1] > mass[2] > 0
    one = np.full(len(g), -np.inf)
    one[jz] = 0.0
    _, m1 = direction_modes(jnp.asarray(one[None], jnp.float32), jnp.asarray(g), 3)
    np.testing.assert_allclose(np.asarray(m1)[0], [1.0, 0.0, 0.0], atol=1e-6)


def test_alternatives_leave_the_answer_alone_and_name_the_other_side():
    """``direction_ups(alternatives=A)`` gives the same answer and check as without; when the sign
    flips split the mass between +z and -z of the frame, the first alternative is the opposite of
    the answer with half the mass; with ``axes`` the alternatives are other signed axes."""
    from upright_jax.models import INPUT_AXES

    g = direction_grid(2)
    j = int(np.argmax(g @ [0.0, 0.0, 1.0]))
    pts = jnp.asarray(np.random.default_rng(5).normal(size=(2, 32, 3)) * [1.0, 0.6, 0.3], jnp.float32)
    flips = jnp.broadcast_to(jnp.eye(3, dtype=jnp.float32), (2, 3, 3))
    st = {"directions": 2, "symmetrize": True}
    up, check = direction_ups(_OneHot(j, len(g)), None, st, pts, flips)
    up2, check2, alt, mass = direction_ups(_OneHot(j, len(g)), None, st, pts, flips, alternatives=2)
    np.testing.assert_allclose(np.asarray(up2), np.asarray(up), atol=1e-6)
    np.testing.assert_allclose(np.asarray(check2), np.asarray(check), atol=1e-4)
    assert alt.shape == (2, 2, 3) and mass.shape == (2, 2)
    np.testing.assert_allclose(np.asarray(alt)[:, 0], -np.asarray(up), atol=1e-5)
    np.testing.assert_allclose(np.asarray(mass), [[0.5, 0.0], [0.5, 0.0]], atol=1e-4)
    up_a, _, alt_a, mass_a = direction_ups(_OneHot(j, len(g)), None, st, pts, flips, axes=True, alternatives=2)
    for u, alts in zip(np.asarray(up_a), np.asarray(alt_a)):
        assert all(any(np.array_equal(v, a) for a in INPUT_AXES) and not np.array_equal(v, u) for v in alts)
    assert np.all(np.diff(np.asarray(mass_a), axis=-1) <= 1e-6)  # next axes, most mass first


def test_the_tool_writes_alternatives_for_answers_to_check(tmp_path):
    """``orient_files(write_alternatives=True)`` with a direction classifier: every report entry
    names up to two alternatives, each at least 45° from the answer and from each other; for an
    uncalibrated model every answer is one to check, so each alternative is written as
    ``STEM.altK.EXT``, the input turned by that alternative's rotation; the input is untouched."""
    from upright_jax.orient import orient_files, read_document
    from upright_jax.orient.predict import ModelPredictor
    from upright_jax.orient import Orienter

    pred = ModelPredictor(_save_untrained(_tiny_direction(), str(tmp_path / "d")), tta=2, alternatives=2)
    src = tmp_path / "in"
    src.mkdir()
    rng = np.random.default_rng(4)
    pts = (rng.normal(size=(300, 3)) * [1.0, 0.6, 0.3]) @ _rotation(8).T
    np.save(src / "cloud.npy", pts)
    before = (src / "cloud.npy").read_bytes()
    rep = orient_files([str(src)], str(tmp_path / "out"), Orienter(pred, batch_size=2), progress=False,
                       write_alternatives=True)
    (e,) = rep["files"]
    assert e["error"] is None and e["p_correct"] is None and 1 <= len(e["alternatives"]) <= 2
    ups = [np.asarray(e["up"])] + [np.asarray(a["up"]) for a in e["alternatives"]]
    assert all(_deg(ups[i], ups[j]) >= 45 for i in range(len(ups)) for j in range(i))
    for k, a in enumerate(e["alternatives"], 1):
        assert a["output"] == str(tmp_path / "out" / f"cloud.alt{k}.npy") and a["mass"] > 0
        R = np.asarray(a["rotation"])
        np.testing.assert_allclose(R @ a["up"], [0, 0, 1], atol=1e-5)
        np.testing.assert_allclose(read_document(a["output"]).vertices, pts @ R.T, atol=1e-5)
    assert rep["summary"]["alternatives_written"] == len(e["alternatives"])
    assert (src / "cloud.npy").read_bytes() == before
    # an alternative whose name is another input's output is an error that names both; the other
    # file's output is kept, and the answer's own output is still written
    np.save(src / "cloud.alt1.npy", pts[:200])
    rep = orient_files([str(src)], str(tmp_path / "out2"), Orienter(pred, batch_size=2), progress=False,
                       write_alternatives=True)
    by = {os.path.basename(x["input"]): x for x in rep["files"]}
    assert by["cloud.alt1.npy"]["error"] is None
    err = by["cloud.npy"]["error"]
    assert "cannot write its alternatives" in err and "cloud.alt1.npy" in err and "also the output of" in err
    assert by["cloud.npy"]["output"] == str(tmp_path / "out2" / "cloud.npy") and os.path.exists(by["cloud.npy"]["output"])
    np.testing.assert_allclose(read_document(str(tmp_path / "out2" / "cloud.alt1.npy")).vertices,
                               pts[:200] @ np.asarray(by["cloud.alt1.npy"]["rotation"]).T, atol=1e-5)
    assert rep["summary"]["failed"] == 1
