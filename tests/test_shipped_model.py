"""The shipped models (assets/models/orient, the full-sphere direction classifier, served alone
as its defaults.json says, for roughly upright inputs too; assets/models/orient_tilted, the
hemisphere agent; assets/models/orient_agent, the
full-sphere agent the experiments of 2026-12-13/14 ran): they load offline, within their size
budget, and the tool's default stands known shapes upright from upside down and from on their
side."""

import os

import numpy as np
import pytest
import trimesh

from upright_jax import env as E
from upright_jax.eval import default_checkpoint, load_model

MODEL = default_checkpoint()


def _size(d):
    return sum(os.path.getsize(os.path.join(r, f)) for r, _, fs in os.walk(d) for f in fs)


def test_shipped_model_is_there_and_small():
    assert os.path.isdir(MODEL), f"{MODEL}: the shipped model is missing"
    assert os.path.exists(os.path.join(MODEL, "config.json"))
    assert _size(MODEL) < 25e6
    config, network, env_params, params, d = load_model(MODEL)  # offline: nothing is fetched
    assert config["env"]["rotations"] == "sphere" and config["model"]["kind"] == "direction"
    assert "flightgear" not in {e["source"] for e in config["data"]["mixture"]}  # the held-out collection
    agent = os.path.join(os.path.dirname(MODEL), "orient_agent")
    assert _size(agent) < 25e6
    config, network, env_params, params, d = load_model(agent)
    assert config["model"]["kind"] == "actor_critic" and env_params.num_actions == 9


# procedural shapes of the library's *test* split (named f"{category}_0_{k:05d}"), picked among
# the first test shapes of their category as ones the model orients: this checks that the shipped
# artifact loads and works, not how accurate it is (results/orient.md says that)
KNOWN = [("table", 15), ("chair", 3), ("bottle", 1)]


@pytest.fixture(scope="module")
def orienter():
    from upright_jax.orient import Orienter

    from upright_jax.config import shipped_defaults

    o = Orienter(tta=4)  # what the tool runs by default; loaded and compiled once for the module
    assert os.path.realpath(o.checkpoint) == os.path.realpath(MODEL)
    assert set(shipped_defaults()) == {"roughly_upright", "why_roughly_upright"}  # the cascade's keys retired
    return o


def test_roughly_upright_inputs_follow_the_shipped_models_defaults(tmp_path, monkeypatch):
    """``default_checkpoint(roughly_upright=True)``: the model the shipped model's ``defaults.json``
    names; without the file, the hemisphere model (the models shipped before it existed)."""
    from upright_jax import config as cfg

    (tmp_path / "orient").mkdir()
    (tmp_path / "orient_tilted").mkdir()
    monkeypatch.setattr(cfg, "shipped_models_dir", lambda: tmp_path)
    assert cfg.default_checkpoint(roughly_upright=True) == str(tmp_path / "orient_tilted")
    assert cfg.default_checkpoint() == str(tmp_path / "orient")
    (tmp_path / "orient" / "defaults.json").write_text('{"roughly_upright": "orient"}')
    assert cfg.default_checkpoint(roughly_upright=True) == str(tmp_path / "orient")
    (tmp_path / "orient" / "defaults.json").write_text('{"roughly_upright": "missing"}')  # not in the checkout
    assert cfg.default_checkpoint(roughly_upright=True) == str(tmp_path / "orient")
    (tmp_path / "orient" / "defaults.json").write_text('["none"]')
    with pytest.raises(cfg.ConfigError, match="defaults.json.*JSON object"):
        cfg.default_checkpoint(roughly_upright=True)


@pytest.mark.parametrize("category,k", KNOWN)
def test_shipped_model_stands_a_known_shape_upright(orienter, category, k):
    from upright_jax.data.dataset import split_by_name
    from upright_jax.data.procedural.library import make_mesh, shape_seed

    assert split_by_name([f"{category}_0_{k:05d}"])[0] == 2  # never trained on
    mesh = make_mesh(category, shape_seed(0, k))
    pts, _ = trimesh.sample.sample_surface(mesh, 2048, seed=0)
    for axis, deg in (([1.0, 0.0, 0.0], 180.0), ([0.6, 0.8, 0.0], 100.0), ([0.0, 1.0, 0.0], 45.0)):
        R = trimesh.transformations.rotation_matrix(np.radians(deg), axis)[:3, :3]
        r = orienter.orient_points(np.asarray(pts) @ R.T)
        truth = R @ [0.0, 0.0, 1.0]
        err = float(E.angle_deg(np.asarray(r.up, np.float32), np.asarray(truth, np.float32)))
        assert err < 15.0, (category, k, axis, deg, err)
        assert 0.0 <= r.confidence <= 1.0
        assert 0.0 <= r.p_correct <= 1.0  # calibrated (results/calibration.md)
        # its next answers: far from the answer and from each other, each with some of the mass
        ups = [r.up] + [a["up"] for a in r.alternatives]
        assert 1 <= len(r.alternatives) <= 2 and all(0.0 < a["mass"] <= 1.0 for a in r.alternatives)
        assert all(np.dot(ups[i], ups[j]) < np.cos(np.radians(45.0)) for i in range(len(ups)) for j in range(i))


def test_shipped_model_is_calibrated_for_every_way_the_tool_runs_it():
    """``assets/models/orient/calibration.json`` (``experiments/calibrate_confidence.py --write``):
    a fit for each mode at TTA 1 and 4, fitted on validation splits only, each non-decreasing."""
    import json

    from upright_jax.orient.predict import CALIBRATION_FILE, calibration_key, load_calibration

    with open(os.path.join(MODEL, CALIBRATION_FILE)) as f:
        meta = json.load(f)
    assert all(item.endswith(":val") for item in meta["fitted_on"])
    assert not any(item.startswith("flightgear") for item in meta["fitted_on"])  # held out, as in training
    for mode in ("sphere", "roughly_upright", "axis_aligned"):
        for tta in (1, 4):
            assert calibration_key(mode, tta) in meta["calibrations"]
            cal = load_calibration(MODEL, mode, tta)
            p = cal(np.linspace(0.0, 1.0, 101))
            assert np.all(np.diff(p) >= 0) and 0.0 <= p.min() and p.max() <= 1.0 and cal.n > 1000


def test_shipped_tilted_model_loads_and_roughly_upright_inputs_use_the_classifier():
    """``assets/models/orient_tilted``: the hemisphere agent, within its size budget, trained under
    hemisphere rotations without FlightGear.
    ``orient --roughly-upright`` without a checkpoint uses what ``defaults.json`` names: since
    2026-12-17 the shipped classifier itself, its answer kept to the upper half."""
    import json

    from upright_jax.orient import Orienter
    from upright_jax.orient.core import default_checkpoint as tool_default

    tilted = os.path.join(os.path.dirname(MODEL), "orient_tilted")
    assert os.path.isdir(tilted) and _size(tilted) < 25e6
    config, network, env_params, params, d = load_model(tilted)
    assert config["env"]["rotations"] == "hemisphere"
    assert {e.get("scan", "complete") for e in config["data"]["mixture"]} >= {"complete", "partial"}
    assert "flightgear" not in {e["source"] for e in config["data"]["mixture"]}  # the held-out collection
    with open(os.path.join(MODEL, "defaults.json")) as f:
        assert json.load(f)["roughly_upright"] == "orient"
    assert os.path.realpath(tool_default(roughly_upright=True)) == os.path.realpath(MODEL)
    o = Orienter(roughly_upright="y")
    assert os.path.realpath(o.checkpoint) == os.path.realpath(MODEL)
    assert o.predictor.kind == "direction" and o.predictor.coarse == "axis_upper"


def test_axis_aligned_inputs_get_an_exact_quarter_or_half_turn():
    """``orient --axis-aligned``: for a known shape whose up is a signed axis of its frame (on its
    side, upside down, Y-up), the shipped classifier's answer is that axis exactly and the turn is
    a signed permutation (a quarter or half turn, no stray degree). Models it cannot serve are
    refused with a message that names them."""
    from upright_jax.data.procedural.library import make_mesh, shape_seed
    from upright_jax.orient import FixedUp, Orienter, OrientError

    o = Orienter(tta=4, axis_aligned=True)
    assert o.predictor.coarse == "input_axes"
    for category, k in KNOWN:
        pts, _ = trimesh.sample.sample_surface(make_mesh(category, shape_seed(0, k)), 2048, seed=0)
        for i in (0, 5, 10, 17, 22):  # the identity, then on a side, upside down and the like
            R = E.CUBE_ROTATIONS[i].astype(np.float64)
            r = o.orient_points(np.asarray(pts) @ R.T)
            np.testing.assert_allclose(r.up, R @ [0.0, 0.0, 1.0], atol=1e-6, err_msg=f"{category} {i}")
            rot = np.asarray(r.rotation)
            np.testing.assert_allclose(np.abs(rot).max(1), 1.0, atol=1e-6)
            np.testing.assert_allclose(np.abs(rot).sum(1), 1.0, atol=1e-6)
            assert r.tilt_deg < 1e-3 or abs(r.tilt_deg - 90.0) < 1e-3 or abs(r.tilt_deg - 180.0) < 1e-3
            for a in r.alternatives:  # other signed axes of the frame, exactly
                assert np.abs(a["up"]).max() == pytest.approx(1.0, abs=1e-6) and not np.allclose(a["up"], r.up)
    with pytest.raises(OrientError, match="--roughly-upright"):
        Orienter(axis_aligned=True, roughly_upright="z")
    with pytest.raises(OrientError, match="orient_tilted.*direction classifier"):
        Orienter(checkpoint=os.path.join(os.path.dirname(MODEL), "orient_tilted"), axis_aligned=True)
    with pytest.raises(OrientError, match="direction classifier"):
        Orienter(FixedUp([0.0, 0.0, 1.0]), axis_aligned=True)


def test_reading_a_model_leaves_a_save_in_progress_and_starts_no_cleanup(tmp_path):
    """Loading a model only reads: a save in progress beside it (orbax's temporary folder, as a
    training run leaves one for the seconds a save takes) is still there afterwards, and the command
    that reads a model exits without the traceback that a writer's background clean-up printed when
    the process ended under it (the reason test_commands_reject_bad_input failed now and then)."""
    import shutil
    import subprocess
    import sys

    from upright_jax.checkpoint import find_checkpoint_dir, read_meta, saved_steps

    d = tmp_path / "model"
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    shutil.copytree(os.path.join(repo, "assets", "models", "orient_tilted"), d)
    steps = saved_steps(str(d))
    in_progress = d / f"{steps[-1] + 1}.orbax-checkpoint-tmp-1797534000000000"
    in_progress.mkdir()
    (in_progress / "part").write_text("half-written")
    assert find_checkpoint_dir(str(d)) == str(d) and read_meta(str(d))["step"] == steps[-1]
    load_model(str(d))
    assert (in_progress / "part").read_text() == "half-written"
    assert saved_steps(str(d)) == steps
    corrupt = tmp_path / "corrupt" / "checkpoints" / "3"
    corrupt.mkdir(parents=True)
    (corrupt / "junk").write_text("x")
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    r = subprocess.run([sys.executable, "-m", "upright_jax.eval", "--checkpoint", str(tmp_path / "corrupt")],
                       cwd=repo, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 2 and "unreadable" in r.stderr and "Traceback" not in r.stderr, r.stderr


# ----------------------------------------------------------------------------- the candidate ranker (--ranker)

RANKER = os.path.join(os.path.dirname(MODEL), "candidates")


@pytest.fixture(scope="module")
def ranked():
    from upright_jax.orient import Orienter

    return Orienter(tta=4, ranker="")  # ``orient --ranker``: the shipped ranker over the shipped classifier


def test_shipped_ranker_is_there_small_and_calibrated():
    """``assets/models/candidates`` (``experiments/cross_collection.py --save-ranker``): the ranker,
    within its size budget, trained on every collection of the yardstick, and its calibration for
    the way the tool runs it, fitted on leave-one-collection-out answers, non-decreasing."""
    import json

    from upright_jax.orient.predict import CALIBRATION_FILE, RANKER_FILE, load_calibration

    assert os.path.isfile(os.path.join(RANKER, RANKER_FILE)) and _size(RANKER) < 25e6
    with open(os.path.join(RANKER, CALIBRATION_FILE)) as f:
        meta = json.load(f)
    assert meta["fitted_on"].startswith("the leave-one-collection-out answers")
    for mode in ("sphere", "axis_aligned"):  # any pose, and the choice among the axes (--axis-aligned, frame evidence)
        cal = load_calibration(RANKER, mode, 1)
        p = cal(np.linspace(0.0, 1.0, 101))
        assert np.all(np.diff(p) >= 0) and 0.0 <= p.min() and p.max() <= 1.0 and cal.n > 1000


def test_shipped_ranker_stands_known_shapes_upright(ranked):
    from upright_jax.data.procedural.library import make_mesh, shape_seed

    assert ranked.predictor.kind == "candidates" and ranked.tta == 1 and ranked.calibration is not None
    for category, k in KNOWN:
        pts, _ = trimesh.sample.sample_surface(make_mesh(category, shape_seed(0, k)), 2048, seed=0)
        # upside down (the table only) and a general turn
        for axis, deg in (([1.0, 0.0, 0.0], 180.0), ([0.6, 0.8, 0.0], 100.0))[(category != "table"):]:
            R = trimesh.transformations.rotation_matrix(np.radians(deg), axis)[:3, :3]
            r = ranked.orient_points(np.asarray(pts) @ R.T)
            err = float(E.angle_deg(np.asarray(r.up, np.float32), np.asarray(R @ [0.0, 0.0, 1.0], np.float32)))
            assert err < 15.0, (category, k, axis, deg, err)
            assert 0.0 < r.confidence <= 1.0 and 0.0 <= r.p_correct <= 1.0
            ups = [r.up] + [a["up"] for a in r.alternatives]  # the next candidates, apart from it
            assert 1 <= len(r.alternatives) <= 2
            assert all(np.dot(ups[i], ups[j]) < np.cos(np.radians(45.0)) for i in range(len(ups)) for j in range(i))
    again = ranked.orient_points(np.asarray(pts) @ R.T)  # the same seed, the same answer
    np.testing.assert_array_equal(again.up, r.up)


def test_shipped_ranker_serves_every_mode_and_refuses_a_missing_file(ranked, tmp_path):
    """With ``--ranker``, ``--axis-aligned`` answers a signed axis of the input frame exactly,
    ``--roughly-upright`` keeps the answer in the upper half, and a missing or broken ranker is an
    error that names its file."""
    from upright_jax.data.procedural.library import make_mesh, shape_seed
    from upright_jax.orient import Orienter, OrientError

    category, k = KNOWN[0]
    pts = np.asarray(trimesh.sample.sample_surface(make_mesh(category, shape_seed(0, k)), 2048, seed=0)[0])
    predictor = ranked.predictor  # loaded once for the module; each mode sets its coarse, reset after
    try:
        o = Orienter(predictor, axis_aligned=True)
        assert o.calibration is not None  # the choice among the axes has its own fit
        for i in (5, 17):  # on a side, upside down
            R = E.CUBE_ROTATIONS[i].astype(np.float64)
            r = o.orient_points(pts @ R.T)
            np.testing.assert_allclose(r.up, R @ [0.0, 0.0, 1.0], atol=1e-6, err_msg=f"{category} {i}")
            np.testing.assert_allclose(np.abs(np.asarray(r.rotation)).max(1), 1.0, atol=1e-6)  # an exact turn
        R = trimesh.transformations.rotation_matrix(np.radians(60.0), [1.0, 0.0, 0.0])[:3, :3]
        predictor.set_coarse("none")
        r = Orienter(predictor, roughly_upright="z").orient_points(pts @ R.T)
        assert r.up[2] >= 0.0 and float(E.angle_deg(np.asarray(r.up, np.float32), np.asarray(R[:, 2], np.float32))) < 15.0
    finally:
        predictor.set_coarse("none")
    with pytest.raises(OrientError, match="nowhere: no such ranker"):
        Orienter(ranker=str(tmp_path / "nowhere"))
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "ranker.txt").write_text("not a model\n")
    with pytest.raises(OrientError, match="broken/ranker.txt: not a ranker"):
        Orienter(ranker=str(tmp_path / "broken"))


def test_shipped_ranker_answers_a_cloud_alike_alone_or_in_a_batch(ranked):
    """Each cloud's views and samples come from its own generator, seeded by its points, so a file
    gets the same answer whatever else is in its batch (as with the default predictor).  (Before,
    one generator served the batch, and a cloud's views were turned by other rotations in a batch
    of two: its answer could change.)"""
    from upright_jax.data.procedural.library import make_mesh, shape_seed
    from upright_jax.orient.geometry import normalize

    clouds = [normalize(np.asarray(trimesh.sample.sample_surface(make_mesh(c, shape_seed(0, k)), 2048, seed=0)[0]))
              for c, k in KNOWN[:2]]
    x = np.stack(clouds).astype(np.float32)[:, None]  # (2, 1, n, 3)
    pair, alone = ranked.predictor(x), ranked.predictor(x[1:])
    # the same candidate chosen; the network's numbers differ in the last digits from batch 2 to batch 1
    np.testing.assert_allclose(pair["up"][1], alone["up"][0], atol=1e-5)
    assert pair["confidence"][1] == pytest.approx(alone["confidence"][0], abs=1e-4)
