"""The paper-experiment scripts (issue 11): the step schedule reaches the trainer, and the two
evaluation-only scripts (error curves, qualitative figures) run end to end on a tiny checkpoint and
agree with the evaluation.  Every script's ``--smoke`` run, the training scripts (table1, table3,
fig3_omega, paper_recipe) included, is in tests/test_smoke.py."""

import json
import os
import sys

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, "experiments"))


def test_step_schedule_reaches_the_trainer_and_the_fixed_default_is_untouched():
    from upright_jax import a2c
    from upright_jax.config import load_config

    cfg = load_config("tiny", ["env.t_max=20", "env.step_schedule=decreased"])
    tr = a2c.make_trainer(cfg)
    assert tr.env_params.step_moves is not None and tr.env_params.step_moves.shape == (20, 4, 3, 3)
    assert tr.env_params.num_actions == 5
    assert a2c.make_trainer(load_config("tiny")).env_params.step_moves is None
    multiple = a2c.make_trainer(load_config("tiny", ["env.step_degrees=[2.0, 4.0, 8.0]"]))
    assert multiple.env_params.num_actions == 13 and multiple.network.num_actions == 13


def test_cumulative_error_curve():
    import error_curves

    c = error_curves.cumulative(np.array([0.0, 4.9, 5.0, 90.0, 180.0]))
    assert c[0] == 0.2 and c[4] == 0.2 and c[5] == 0.6 and c[89] == 0.6 and c[90] == 0.8 and c[180] == 1.0
    assert np.all(np.diff(c) >= 0)


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    """An untrained tiny agent, saved as the trainer saves its best checkpoint."""
    import jax

    from upright_jax.a2c import make_trainer
    from upright_jax.checkpoint import Checkpointer
    from upright_jax.config import load_config

    wd = str(tmp_path_factory.mktemp("run") / "tiny")
    config = load_config("tiny")
    ck = Checkpointer(wd)
    ck.save(jax.jit(make_trainer(config).init)(jax.random.PRNGKey(0)), config, best=True)
    ck.close()
    return wd


def test_error_curves_and_qualitative_run_end_to_end(tmp_path, tiny_checkpoint, tiny_data_path):
    import error_curves
    import qualitative

    out = str(tmp_path / "results")
    common = ["--checkpoint", tiny_checkpoint, "--on", f"{tiny_data_path}:all", "--rotations", "sphere",
              "--max-samples", "6", "--results", out, "--tag", "t"]
    (p,) = error_curves.main(common)
    assert {f"error_curves_t.{e}" for e in ("md", "json", "png")} <= set(os.listdir(out))
    assert {"agent", "identity", "oracle", "stable_pose", "pca_least_more"} <= set(p["curves"])
    for k, c in p["curves"].items():
        assert len(c) == 181 and c[-1] == 1.0 and np.all(np.diff(c) >= 0), k
        assert abs(c[15] - p["summary"][k]["acc15"]) < 1e-4 and abs(c[5] - p["summary"][k]["acc5"]) < 1e-4, k
        np.testing.assert_allclose(c, error_curves.cumulative(p["errors_deg"][k]), atol=1e-3)
    saved = json.load(open(os.path.join(out, "error_curves_t.json")))
    assert saved["panels"][0]["curves"]["agent"] == p["curves"]["agent"]

    (r,) = qualitative.main(common + ["--n", "3", "--frames", "3"])
    assert {"qualitative_t.png", "qualitative_t_trajectory.png", "qualitative_t.md"} <= set(os.listdir(out))
    # the errors shown are the evaluation's on the same samples (same seed, same draw)
    assert r["index"] == [0, 2, 5]
    for key, method in (("agent_err_deg", "agent"), ("input_err_deg", "identity")):
        np.testing.assert_allclose(r[key], np.asarray(p["errors_deg"][method])[r["index"]], atol=0.05)


def test_axis_ranker_features_are_rotation_invariant_and_see_the_base():
    """experiments/axis_ranker.py: a rotated cloud gives the same features, its axes rotated with
    it; and the features of a cloud's bottom and top differ (a slab under a post is not a post
    under a slab)."""
    import jax
    import jax.numpy as jnp

    from axis_ranker import batch_features
    from conftest import synthetic_dataset
    from upright_jax.data.scans import random_rotation

    ds = synthetic_dataset(n_shapes=2, n_points=128)
    pts = jnp.asarray(ds.points)
    R = jnp.asarray(random_rotation(np.random.default_rng(0), "sphere"), jnp.float32)
    f, a = batch_features(pts)
    fr, ar = batch_features(pts @ R.T)
    # the eigen solver may flip an axis's sign, which swaps its + and - rows: match the rows by
    # direction, then every signed axis turned with the cloud and kept its features
    match = np.argmax(np.einsum("bki,bji->bkj", np.asarray(ar), np.asarray(a @ R.T)), axis=-1)  # (B, 6)
    turned = np.take_along_axis(np.asarray(a @ R.T), match[..., None], 1)
    np.testing.assert_allclose(np.einsum("bki,bki->bk", np.asarray(ar), turned), 1.0, atol=1e-4)
    np.testing.assert_allclose(np.asarray(fr), np.take_along_axis(np.asarray(f), match[..., None], 1), atol=1e-3)
    # the + and - directions of the least-spread (vertical, for this flat shape) axis differ
    assert not np.allclose(np.asarray(f[:, 0]), np.asarray(f[:, 1]), atol=1e-3)
    assert jax.numpy.all(jnp.isfinite(f))


def test_time_to_accuracy_scores_each_kept_checkpoint_at_its_logged_wall_time(tmp_path, tiny_data_path):
    """``time_to_accuracy --also-val``: each checkpoint kept at a logged update is evaluated with its
    own parameters and placed at that update's wall time; a save at an update never logged is skipped."""
    import jax
    import jax.numpy as jnp
    import time_to_accuracy

    from upright_jax.a2c import make_trainer
    from upright_jax.checkpoint import Checkpointer
    from upright_jax.config import load_config
    from upright_jax.data.sources import get_dataset, named_source
    from upright_jax.eval import evaluate_errors, load_model, make_batch_eval
    from upright_jax.models import Agent

    wd = str(tmp_path / "run")
    config = load_config("tiny")
    init = jax.jit(make_trainer(config).init)
    ck = Checkpointer(wd, keep=time_to_accuracy.KEEP_ALL)
    for seed, step in ((0, 2), (1, 4), (2, 5)):  # other weights at each save
        ck.save(init(jax.random.PRNGKey(seed))._replace(step=jnp.asarray(step)), config)
    ck.close()
    rows = [{"update": 2, "wall_s": 10.0}, {"update": 3, "wall_s": 14.0}, {"update": 4, "wall_s": 21.5}]
    item = f"{tiny_data_path}:all"
    out = time_to_accuracy.also_val_curves(wd, rows, [item], repeats=2)[item]
    ds = get_dataset(named_source(config["data"], tiny_data_path), progress=False).select_split("all")
    assert out["n"] == 2 * len(ds) and out["trained_on_source"] is False
    assert [(p["update"], p["wall_s"]) for p in out["curve"]] == [(2, 10.0), (4, 21.5)]
    pts, up = np.tile(ds.points, (2, 1, 1)), np.tile(ds.up, (2, 1))
    for p in out["curve"]:
        _, network, env_params, params, _ = load_model(os.path.join(wd, "checkpoints"), step=p["update"])
        run = make_batch_eval(Agent(network, env_params), config["env"]["n_points"])
        err = evaluate_errors(run, params, pts, up, seed=12345, batch=min(64, len(pts)))
        assert p["val_acc15"] == pytest.approx(float((err["agent"] <= 15).mean()))
        assert p["val_acc5"] == pytest.approx(float((err["agent"] <= 5).mean()))
    assert out["identity"]["acc15"] == pytest.approx(float((err["identity"] <= 15).mean()))
    best = max(out["curve"], key=lambda p: (p["val_acc15"] + p["val_acc5"], -p["wall_s"]))
    assert out["best"] == best


def test_tiebreak_modes_start_at_the_classifiers_answer_and_stay_apart():
    """``tiebreak_direction.modes``: the first mode is the argmax refined as the classifier decodes
    it (``decode_direction``), so λ = 0 is the classifier; later modes keep their separation and
    come in order of probability."""
    import jax.numpy as jnp
    import paper_common as C
    import tiebreak_direction as T

    from upright_jax.networks import decode_direction, direction_grid

    grid = direction_grid(3).astype(np.float64)
    rng = np.random.default_rng(0)
    for _ in range(5):
        logits = rng.normal(size=len(grid)) * 3.0
        p = np.exp(logits - logits.max())
        p /= p.sum()
        m = T.modes(p, grid, 3, 45.0)
        ref = np.asarray(decode_direction(jnp.log(jnp.asarray(p[None], jnp.float32)), jnp.asarray(grid, jnp.float32)))[0]
        np.testing.assert_allclose(m[0][0], ref, atol=1e-5)
        assert m[0][1] == p.max() and m[0][1] >= m[1][1] >= m[2][1]
        assert m[0][2] == int(np.argmax(p))
        for i in range(3):
            assert abs(np.linalg.norm(m[i][0]) - 1.0) < 1e-9 and m[i][1] == p[m[i][2]]
            for j in range(i):  # the grid directions they grew from are 45° or more apart
                assert C.angle(grid[m[i][2]], grid[m[j][2]]) >= 45.0
        # no direction 45° from both earlier modes is more probable than the third
        free = (C.angle(grid, grid[m[0][2]]) >= 45.0) & (C.angle(grid, grid[m[1][2]]) >= 45.0)
        assert p[free].max() == m[2][1]
    # a distribution with two equal peaks at opposite poles: both are modes
    z = np.zeros(len(grid))
    top, bottom = int(np.argmax(grid[:, 2])), int(np.argmin(grid[:, 2]))
    z[top] = z[bottom] = 0.5
    (u0, p0, _), (u1, p1, _) = T.modes(z, grid, 2, 45.0)
    assert p0 == p1 == 0.5 and abs(u0[2]) > 0.999 and abs(u1[2]) > 0.999 and u0[2] * u1[2] < 0


def test_self_symmetries_find_a_disc_turned_over_and_nothing_moving_a_cones_up():
    """experiments/ambiguity.py's self_symmetries and pose_count:
    a flat disc looks the same upside down (two poses); a cone standing on its base has only
    symmetries about its up (one pose); a cube has six."""
    import trimesh

    import ambiguity

    def cloud(mesh, seed):
        pts, _ = trimesh.sample.sample_surface(mesh, 2048, seed=seed)
        return pts - pts.mean(0)

    z = [0.0, 0.0, 1.0]
    disc = ambiguity.self_symmetries(cloud(trimesh.creation.cylinder(radius=1.0, height=0.1, sections=64), 1))
    cone = ambiguity.self_symmetries(cloud(trimesh.creation.cone(radius=0.5, height=1.5, sections=64), 2))
    cube = ambiguity.self_symmetries(cloud(trimesh.creation.box(extents=(1.0, 1.0, 1.0)), 3))
    for s in (disc, cone, cube):
        assert s["floor"] > 0 and all(np.allclose(r @ r.T, np.eye(3), atol=1e-6) and np.linalg.det(r) > 0
                                      for _, r in s["found"])
    assert ambiguity.pose_count(disc["found"], z) == 2
    assert ambiguity.pose_count(cone["found"], z) == 1
    assert ambiguity.pose_count(cube["found"], z) == 6
    # the cone's symmetries all keep its up (spins about z); any up of the disc has its opposite
    assert all((r @ z)[2] > np.cos(np.radians(15)) for ratio, r in cone["found"] if ratio <= ambiguity.SYMMETRY_TAU)
    assert ambiguity.pose_count(disc["found"], [0.0, 0.0, -1.0]) == 2
    with pytest.raises(ValueError, match="fewer than"):
        ambiguity.self_symmetries(np.zeros((100, 3)), n=64 * 2)
    # the experiment first turns a tilted input upright by its true up
    up = np.array([1.0, 2.0, 2.0]) / 3.0
    pts = np.random.default_rng(0).normal(size=(10, 3))
    rot = trimesh.geometry.align_vectors([0, 0, 1.0], up)[:3, :3]
    assert np.allclose(ambiguity.upright(pts @ rot.T, up), pts, atol=1e-9)


def test_paper_recipe_replot_redraws_the_png_from_its_json_and_leaves_the_json_alone(tmp_path):
    import paper_recipe

    row = lambda t, a: {"wall_s": t, "update": int(t), "val_acc15": a, "val_acc10": a, "val_acc5": a / 2,
                        "val_identity_acc15": 0.33, "val_oracle_acc15": 0.98}
    rec = {"machine": "test machine", "paper_val": [row(60, 0.01), row(120, 0.02)],
           "quick_val": [row(30, 0.6), row(90, 0.9)]}
    src = tmp_path / "paper_recipe.json"
    src.write_text(json.dumps(rec))
    before = src.read_bytes()
    png = paper_recipe.replot(str(src))
    assert png == str(tmp_path / "paper_recipe.png")
    with open(png, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert src.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper_recipe.json", "paper_recipe.png"]  # no temp left


def test_calibrate_confidence_fits_on_validation_writes_beside_the_model_and_the_tool_reads_it(tmp_path, tiny_data_path):
    """``experiments/calibrate_confidence.py`` on a copy of the shipped model: it refuses to fit on a
    test split, fits on the validation split, scores the test split, writes ``calibration.json``
    beside the model with the key of the way it ran, and the tool then reports ``p_correct``."""
    import shutil

    import calibrate_confidence

    from upright_jax.eval import default_checkpoint
    from upright_jax.orient import Orienter
    from upright_jax.orient.predict import CALIBRATION_FILE

    model = tmp_path / "model"
    shutil.copytree(default_checkpoint(), model)
    (model / CALIBRATION_FILE).unlink()
    args = ["--checkpoint", str(model), "--test-on", f"{tiny_data_path}:test", "--modes", "axis_aligned", "--tta", "1",
            "--results", str(tmp_path / "results"), "--no-progress"]
    with pytest.raises(SystemExit, match="validation splits, or on all of a collection"):
        calibrate_confidence.main(args + ["--fit-on", f"{tiny_data_path}:test"])
    with pytest.raises(SystemExit, match="never trained on .*it trained on .*sh3d"):  # all of a trained collection
        calibrate_confidence.main(args + ["--fit-on", "sh3d:all"])
    assert Orienter(checkpoint=str(model), tta=1, axis_aligned=True).calibration is None
    calibrate_confidence.main(args + ["--fit-on", f"{tiny_data_path}:val", "--write"])
    saved = json.load(open(tmp_path / "results" / "calibration.json"))
    r = saved["results"]["axis_aligned/tta1"]
    assert r["n_test"] > 0 and r["n_fit"] > 0 and 0.0 <= r["test"]["calibrated"]["ece"] <= 1.0
    assert (tmp_path / "results" / "calibration.png").exists()
    cal = json.load(open(model / CALIBRATION_FILE))
    assert list(cal["calibrations"]) == ["axis_aligned/tta1"] and cal["fitted_on"] == [f"{tiny_data_path}:val"]
    o = Orienter(checkpoint=str(model), tta=1, axis_aligned=True)
    pts = np.random.default_rng(0).normal(size=(200, 3)) * [1.0, 0.7, 0.4]
    assert o.calibration is not None and 0.0 <= o.orient_points(pts).p_correct <= 1.0
    assert Orienter(checkpoint=str(model), tta=4, axis_aligned=True).calibration is None  # no fit for TTA 4


def test_ablation_table_averages_the_validations_from_another_folder(tmp_path):
    """``ablate_orient.py --no-train`` tabulates runs that exist: the mean over the validations
    each has, its wall clock, the reference first; run from another folder, where it writes
    ``results/`` and ``assets/``."""
    import subprocess

    def run(name, accs):
        os.makedirs(tmp_path / "runs" / name)
        with open(tmp_path / "runs" / name / "metrics.jsonl", "w") as f:
            for k, a in enumerate(accs, start=1):
                f.write(json.dumps({"update": 500 * k, "wall_s": 10.0 * k, "val_acc15": a}) + "\n")
                f.write(json.dumps({"update": 500 * k + 50, "loss": 1.0}) + "\n")  # a log line, no validation
            f.write("{broken\n")  # a line cut by a kill is skipped
    run("ref", [0.2, 0.4, 0.6])
    run("dropout", [0.3, 0.3])
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    out = subprocess.run([sys.executable, os.path.join(REPO, "experiments", "ablate_orient.py"), "--no-train",
                          "--reference", "runs/ref", "--workdir", "runs", "--only", "dropout", "--stop", "1500",
                          "--out", "t"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    md = (tmp_path / "results" / "t.md").read_text()
    assert "| reference | the reference | 0.200 | 0.400 | 0.600 | 0.400 | 30 |" in md
    assert "| dropout | dropout of 0.3" in md and "| 0.300 | 0.300 |  | 0.300 | 20 |" in md
    assert json.loads((tmp_path / "results" / "t.json").read_text())["variants"]["dropout"]["change"] == ["model.dropout=0.3"]
    assert (tmp_path / "assets" / "t.png").stat().st_size > 1000
    out = subprocess.run([sys.executable, os.path.join(REPO, "experiments", "ablate_orient.py"), "--no-train",
                          "--reference", "runs/ref", "--workdir", "runs", "--only", "dropout", "--stop", "1500",
                          "--start", "1000", "--out", "t2"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    md = (tmp_path / "results" / "t2.md").read_text()  # only the validations from update 1000 on, and their mean
    assert "| 1000 | 1500 | mean |" in md and "| reference | the reference | 0.400 | 0.600 | 0.500 | 30 |" in md


def test_near_duplicates_finds_a_turned_copy_and_not_a_different_shape(tmp_path):
    """``near_duplicates.py``: a query shape that is a reference shape turned a quarter about up
    (another sampling of the same surface) is flagged; a different shape is not."""
    import near_duplicates as nd

    from upright_jax.data.dataset import ShapeDataset, load_dataset, save_dataset

    rng = np.random.default_rng(0)

    def box(n, ext):  # n points on the surface of a box with these half-extents
        p = rng.uniform(-1, 1, size=(n, 3))
        face = rng.integers(0, 3, n)
        p[np.arange(n), face] = np.sign(p[np.arange(n), face])
        return p * ext

    def cone(n):
        z = rng.uniform(0, 1, n)
        t = rng.uniform(0, 2 * np.pi, n)
        return np.stack([(1 - z) * np.cos(t), (1 - z) * np.sin(t), 2 * z], 1)

    def ds(clouds, names, path):
        save_dataset(ShapeDataset(points=np.stack(clouds).astype(np.float32), up=np.tile(np.float32([0, 0, 1]), (len(clouds), 1)),
                                  category=np.zeros(len(clouds), np.int32), category_names=["c"], name=np.array(names),
                                  split=np.zeros(len(clouds), np.int8), source="t"), str(path))

    ref = tmp_path / "ref.npz"
    ds([box(512, [1.0, 0.5, 0.3]), cone(512)], ["ref/box", "ref/cone"], ref)
    turned = box(512, [0.5, 1.0, 0.3])  # the same box, a quarter turn about up, another sampling
    qry = tmp_path / "q.npz"
    ds([turned, box(512, [0.3, 0.3, 1.5])], ["q/box", "q/tower"], qry)
    md = tmp_path / "d.md"
    assert nd.main([str(qry), str(ref), "--points", "256", "--coarse", "64", "--top", "2", "--md", str(md)]) == 0
    text = md.read_text()
    assert "**1** within 1.25 times their own copy's distance of a reference shape" in text
    assert "`q/box` nearest `ref/box` (train split)" in text
    out = tmp_path / "unique.npz"
    assert nd.main([str(qry), str(ref), "--points", "256", "--coarse", "64", "--top", "2",
                    "--keep-unique", str(qry), str(out)]) == 0
    assert list(load_dataset(str(out)).name) == ["q/tower"]  # the copy is dropped, the other shape kept
    with pytest.raises(SystemExit, match="write over its input"):
        nd.main([str(qry), str(ref), "--points", "256", "--coarse", "64", "--keep-unique", str(qry), str(qry)])


def test_yardstick_judges_every_model_on_the_same_sets_and_names_what_it_leaves_out(tmp_path, capsys):
    """``experiments/yardstick.py``: the mean and the worst set per model, complete and partial
    apart, over the sets of the models scored on the most sets; a model scored on fewer is left
    out by name, a set not scored for every model too, and files of different seeds are refused."""
    import yardstick

    def row(model, on, acc, nothing=0.02):
        return {"members": model if isinstance(model, list) else [model], "on": on, "rotations": "sphere",
                "agent": {"acc15": acc}, "identity": {"acc15": nothing}, "oracle": {"acc15": 1.0}}

    a = {"seed": 0, "command": "python experiments/ensemble_direction.py A", "date": "d", "results": [
        row("m1", "x:all", 0.6), row("m1", "x_partial:all", 0.5), row("m1", "y:all", 0.2),
        row("m2", "x:all", 0.4), row("m2", "x_partial:all", 0.3), row("m2", "y:all", 0.4),
        row(["m1", "m2"], "x:all", 0.9)]}  # the pair is scored on one set only
    b = {"seed": 0, "results": [row("m1", "z:all", 0.8), row("m2", "z:all", 0.5), row("m2", "only_m2:all", 0.7)]}
    pa, pb = tmp_path / "a.json", tmp_path / "b.json"
    pa.write_text(json.dumps(a))
    pb.write_text(json.dumps(b))
    out = tmp_path / "y.json"
    assert yardstick.main([str(pa), str(pb), "--json", str(out), "--md", str(tmp_path / "y.md")]) == 0
    d = json.load(open(out))
    # m2 has the most sets (5); m1 has 4 of them, so the sets are m2's and m1 (missing only_m2) is left out
    assert d["sets"] == ["only_m2:all", "x:all", "x_partial:all", "y:all", "z:all"]
    assert "m1" in d["models_left_out"] and "m1 + m2" in d["models_left_out"]
    m2 = d["models"]["m2"]
    assert m2["complete"]["mean"] == pytest.approx((0.4 + 0.4 + 0.5 + 0.7) / 4)
    assert m2["complete"]["worst"] == pytest.approx(0.4) and m2["partial"]["mean"] == pytest.approx(0.3)
    assert d["models"]["do nothing"]["complete"]["mean"] == pytest.approx(0.02)
    # judged without the set only m2 has, m1 comes back and the pair stays out
    assert yardstick.main([str(pa), str(pb), "--exclude", "only_m2:all", "--json", str(out)]) == 0
    d = json.load(open(out))
    assert d["models_left_out"] == ["m1 + m2"] and d["sets"] == ["x:all", "x_partial:all", "y:all", "z:all"]
    m1 = d["models"]["m1"]["complete"]
    assert m1["mean"] == pytest.approx((0.6 + 0.2 + 0.8) / 3) and m1["worst_set"] == "y:all"
    assert "Models left out" in capsys.readouterr().out
    b["seed"] = 1
    pb.write_text(json.dumps(b))
    assert yardstick.main([str(pa), str(pb)]) == 2
    assert "different seeds" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text("{}")
    assert yardstick.main([str(tmp_path / "bad.json")]) == 2
    assert "bad.json" in capsys.readouterr().err


def test_a_recorded_command_keeps_an_argument_with_a_space_whole():
    """``paper_common.command_line``: the command a result records runs as it ran: an argument
    holding a space (a label) is quoted, and plain arguments are written as they are."""
    import shlex

    import paper_common as C

    argv = ["--checkpoint", "my run=runs/a b", "--points", "1024"]
    cmd = C.command_line("/somewhere/experiments/agent_ceiling.py", argv)
    assert shlex.split(cmd) == ["python", "experiments/agent_ceiling.py", *argv]
    assert C.command_line("x/eval_suite.py", ["--on", "sh3d:test"]) == "python experiments/eval_suite.py --on sh3d:test"
