import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from upright_jax.a2c import Transition, a2c_losses, make_trainer, n_step_returns
from upright_jax.checkpoint import Checkpointer, CheckpointError, find_checkpoint_dir, restore
from upright_jax.config import ConfigError, base_config, load_config, with_defaults
from upright_jax.networks import ActorCritic, BaseNet
from upright_jax.train import RunError, train

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def tiny(data_path, *extra):
    return load_config("tiny", [f"data.source={data_path}", *extra])


def test_network_shapes():
    net = ActorCritic(num_actions=5, encoder=(16, 32), fc=(32, 16), lstm=8)
    x = jnp.zeros((3, 50, 3), jnp.float32)
    params = jax.jit(net.init)(jax.random.PRNGKey(0), net.initial_carry(3), x)  # jitted: one compile, not one per op
    carry, logits, value, up = jax.jit(net.apply)(params, net.initial_carry(3), x)
    assert logits.shape == (3, 5) and value.shape == (3,) and up.shape == (3, 3)
    assert carry[0].shape == (3, 8) and carry[1].shape == (3, 8)
    enc = params["params"]["encoder"]
    assert [enc[f"Dense_{i}"]["kernel"].shape for i in range(2)] == [(3, 16), (16, 32)]
    # the actor starts nearly uniform (small-norm head), the LSTM biases at zero
    assert float(jnp.abs(params["params"]["actor"]["kernel"]).max()) < 0.1
    # paper sizes: 3→64→128→1024, FC 512→256→128, LSTM 128
    paper = load_config("paper")["model"]
    assert paper["encoder"] == [64, 128, 1024] and paper["fc"] == [512, 256, 128] and paper["lstm"] == 128
    bn = BaseNet(encoder=(16,), fc=(8,))
    bp = jax.jit(bn.init)(jax.random.PRNGKey(1), x)
    up = jax.jit(bn.apply)(bp, x + jax.random.normal(jax.random.PRNGKey(2), x.shape))
    assert up.shape == (3, 3)
    np.testing.assert_allclose(np.linalg.norm(np.asarray(up), axis=-1), 1.0, atol=1e-5)
    with pytest.raises(AssertionError):  # chex shape check at the boundary
        net.apply(params, net.initial_carry(3), jnp.zeros((50, 3)))


def test_returns_bootstrap_and_stop():
    # three steps; env 0 stops at step 1, env 1 runs to t_max and is bootstrapped with V(s_T)
    reward = jnp.array([[5.0, 5.0], [-1.0, -1.0], [0.0, 5.0]])
    stopped = jnp.array([[False, False], [True, False], [False, False]])
    traj = Transition(logits=None, value=None, action=None, oracle=None, oracle_p=None, reward=reward,
                      valid=None, stopped=stopped, up=None, up_target=None)
    R = np.asarray(n_step_returns(traj, jnp.array([100.0, 10.0]), 0.5))
    assert np.isclose(R[1, 0], -1.0) and np.isclose(R[0, 0], 5.0 + 0.5 * -1.0)
    assert np.isclose(R[2, 1], 5.0 + 0.5 * 10.0)
    assert np.isclose(R[0, 1], 5.0 + 0.5 * (-1.0 + 0.5 * R[2, 1]))


def test_losses_ignore_steps_after_the_end():
    T, B, A = 4, 2, 5
    rng = np.random.default_rng(0)
    logits = jnp.asarray(rng.normal(size=(T, B, A)), jnp.float32)
    base = dict(logits=logits, value=jnp.zeros((T, B)), action=jnp.zeros((T, B), jnp.int32),
                oracle=jnp.ones((T, B), jnp.int32), oracle_p=jax.nn.one_hot(jnp.ones((T, B), jnp.int32), A),
                reward=jnp.ones((T, B)), stopped=jnp.zeros((T, B), bool),
                up=jnp.zeros((T, B, 3)), up_target=jnp.ones((T, B, 3)))
    valid = jnp.array([[1, 1], [1, 1], [0, 1], [0, 1]], bool)
    losses = jax.jit(lambda tr: a2c_losses(tr, jnp.ones((T, B)), {}))  # one compile, not one per primitive
    L1 = losses(Transition(valid=valid, **base))
    # garbage at the invalid steps changes nothing
    logits2 = logits.at[2:, 0].set(100.0)
    L2 = losses(Transition(valid=valid, **{**base, "logits": logits2}))
    for k in L1:
        assert np.isclose(float(L1[k]), float(L2[k]), atol=1e-5), k


def test_one_update_changes_params_and_is_seeded(tiny_data_path):
    from upright_jax.data import load_dataset

    cfg = tiny(tiny_data_path)
    ds = load_dataset(tiny_data_path)
    pts, up = jnp.asarray(ds.points), jnp.asarray(ds.up)
    tr = make_trainer(cfg)
    init, update = tr.init, tr.update
    update = jax.jit(update)
    s0 = init(jax.random.PRNGKey(0))
    s1, m = update(s0, pts, up)
    assert int(s1.step) == 1
    assert all(np.isfinite(float(v)) for v in m.values())
    assert 0 < float(m["valid_steps"]) <= cfg["train"]["num_envs"] * cfg["env"]["t_max"]
    diff = jax.tree_util.tree_map(lambda a, b: float(jnp.abs(a - b).max()), s0.params, s1.params)
    assert max(jax.tree_util.tree_leaves(diff)) > 0
    s1b, mb = update(init(jax.random.PRNGKey(0)), pts, up)  # same seed → same numbers
    for a, b in zip(jax.tree_util.tree_leaves(s1.params), jax.tree_util.tree_leaves(s1b.params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    # BaseNet trains through the same interface
    btr = make_trainer(load_config("tiny", [f"data.source={tiny_data_path}", "model.kind=basenet"]))
    binit, bupdate = btr.init, btr.update
    b1, bm = jax.jit(bupdate)(binit(jax.random.PRNGKey(0)), pts, up)
    assert np.isfinite(float(bm["loss"])) and int(b1.step) == 1


def test_imitation_learns_the_oracle(tiny_data_path):
    """With imitation only, agreement with the oracle's actions rises well above chance."""
    from upright_jax.data import load_dataset

    cfg = tiny(tiny_data_path, "oracle.imitation_coef=1.0", "oracle.imitation_final=1.0",
               "oracle.a2c_start=100000", "train.num_envs=16", "env.t_max=8", "train.lr=3e-3")
    ds = load_dataset(tiny_data_path)
    pts, up = jnp.asarray(ds.points), jnp.asarray(ds.up)
    tr = make_trainer(cfg)
    init, update = tr.init, tr.update
    update = jax.jit(update)
    s = init(jax.random.PRNGKey(0))
    hist = []
    for i in range(240):  # 2026-12-20: at 200 the two checks below already held (0.72 of the first loss, 0.60 agreement)
        s, m = update(s, pts, up)
        hist.append((float(m["imitation"]), float(m["oracle_agree"])))
    first, last = np.mean(hist[:20], axis=0), np.mean(hist[-20:], axis=0)
    assert last[0] < 0.75 * first[0]  # cross-entropy on the oracle's actions falls
    assert last[1] > 0.5 and first[1] < 0.4  # argmax agrees with the oracle (5 actions: chance 0.2)


@pytest.mark.parametrize("tau", [0.0, 1.0])
def test_warm_start_learns_the_oracle(tiny_data_path, tau):
    """The single-state warm start, with one-hot or soft targets, learns the oracle's choices."""
    from upright_jax.data import load_dataset

    cfg = tiny(tiny_data_path, f"oracle.soft_tau_deg={tau}", "oracle.pretrain_updates=200",
               "oracle.pretrain_batch=64", "train.lr=3e-3")
    ds = load_dataset(tiny_data_path)
    pts, up = jnp.asarray(ds.points), jnp.asarray(ds.up)
    tr = make_trainer(cfg)
    pretrain = jax.jit(tr.pretrain)
    s = tr.init(jax.random.PRNGKey(0))
    hist = []
    for i in range(120):  # 2026-12-20: both checks held from update 80 on (agreement 0.57 / 0.58), and at 100 and 150
        s, m = pretrain(s, pts, up)
        hist.append((float(m["imitation"]), float(m["oracle_agree"])))
    first, last = np.mean(hist[:10], axis=0), np.mean(hist[-10:], axis=0)
    assert np.isfinite(last).all() and last[0] < first[0]
    assert last[1] > 0.5 and first[1] < 0.4


def test_checkpoint_round_trip_and_corruption(tmp_path, tiny_data_path):
    cfg = tiny(tiny_data_path)
    tr = make_trainer(cfg)
    init, update = tr.init, tr.update
    from upright_jax.data import load_dataset

    ds = load_dataset(tiny_data_path)
    s = jax.jit(update)(init(jax.random.PRNGKey(3)), jnp.asarray(ds.points), jnp.asarray(ds.up))[0]
    ck = Checkpointer(str(tmp_path / "run"))
    ck.save(s, cfg)
    ck.close()
    r, meta = restore(find_checkpoint_dir(str(tmp_path / "run"), "latest"), init(jax.random.PRNGKey(9)))
    assert meta["config"] == cfg and int(r.step) == int(s.step)
    for a, b in zip(jax.tree_util.tree_leaves(s), jax.tree_util.tree_leaves(r)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        find_checkpoint_dir(str(tmp_path / "nope"))
    # corrupt the arrays of the save: restoring names the folder
    d = tmp_path / "run" / "checkpoints"
    for root, _, files in os.walk(d / "1" / "state"):
        for f in files:
            with open(os.path.join(root, f), "wb") as fh:
                fh.write(b"garbage")
    with pytest.raises(CheckpointError, match="checkpoints"):
        restore(str(d), init(jax.random.PRNGKey(9)))


def test_resume_reaches_the_same_parameters(tmp_path, tiny_data_path):
    # two warm-start updates, then rollouts: the resume at update 3 is past the phase boundary
    cfg = tiny(tiny_data_path, "train.num_updates=6", "checkpoint.every=3", "eval.every=3",
               "oracle.pretrain_updates=2", "oracle.pretrain_batch=8")
    train(cfg, str(tmp_path / "full"), progress=False)
    half = {**cfg, "train": {**cfg["train"], "num_updates": 3}}
    train(half, str(tmp_path / "split"), progress=False)
    train(cfg, str(tmp_path / "split"), resume=True, progress=False)
    init = make_trainer(cfg).init
    t = init(jax.random.PRNGKey(0))
    a, _ = restore(str(tmp_path / "full" / "checkpoints"), t)
    b, _ = restore(str(tmp_path / "split" / "checkpoints"), t)
    assert int(a.step) == int(b.step) == 6
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    rows = [json.loads(l) for l in open(tmp_path / "split" / "metrics.jsonl")]
    assert [r["update"] for r in rows] == list(range(1, 7))
    assert [r["phase"] for r in rows] == ["pretrain"] * 2 + ["rollout"] * 4
    assert (tmp_path / "full" / "learning_curve.png").stat().st_size > 1000
    # a workdir that holds a run: no overwrite without --resume, and no resume with another config
    with pytest.raises(RunError, match="already holds"):
        train(cfg, str(tmp_path / "full"), progress=False)
    other = tiny(tiny_data_path, "train.lr=0.5")
    with pytest.raises(RunError, match="different"):
        train(other, str(tmp_path / "full"), resume=True, progress=False)


def test_a_loss_that_goes_nan_stops_the_run_with_a_clear_error(tmp_path, tiny_data_path, monkeypatch):
    """A non-finite loss ends the run at the next log with an error naming the update and the
    checkpoint kept, before any save of those parameters (a run once trained on through NaNs)."""
    from upright_jax import parallel

    real = parallel.make_steps

    def nan_from_update_3(config, devices):
        st = real(config, devices)

        def update(state, *args):
            state, m = st.update(state, *args)
            return state, {**m, "loss": jnp.where(state.step >= 3, jnp.nan, m["loss"])}

        return st._replace(update=update)

    monkeypatch.setattr(parallel, "make_steps", nan_from_update_3)
    cfg = tiny(tiny_data_path, "train.num_updates=6", "checkpoint.every=2", "eval.every=3")
    with pytest.raises(RunError, match=r"loss is nan at update 3 .*last checkpoint \(update 2\) is kept"):
        train(cfg, str(tmp_path / "run"), progress=False)
    rows = [json.loads(line) for line in open(tmp_path / "run" / "metrics.jsonl")]
    assert [r["update"] for r in rows] == [1, 2, 3] and np.isnan(rows[-1]["loss"])
    assert sorted(os.listdir(tmp_path / "run" / "checkpoints")) == ["2"]


def test_init_from_starts_from_a_models_parameters(tmp_path, tiny_data_path):
    """``train.init_from``: a fine-tuning start from another run's parameters (and another number of
    points: a PointNet pools them), a fresh optimiser; the run's fingerprint changes only when it is
    set; a network of other layer shapes is refused by name."""
    from upright_jax.checkpoint import Checkpointer
    from upright_jax.config import fingerprint

    cfg = tiny(tiny_data_path, "train.num_updates=2", "checkpoint.every=2", "eval.every=2")
    src = make_trainer(cfg).init(jax.random.PRNGKey(7))  # another seed than the run's own
    ck = Checkpointer(str(tmp_path / "src"))
    ck.save(src, cfg, best=True)
    ck.close()
    n = int(cfg["env"]["n_points"])
    ft = tiny(tiny_data_path, "train.num_updates=0", f"train.init_from={tmp_path / 'src'}", f"env.n_points={2 * n}")
    assert fingerprint(ft) != fingerprint({**ft, "train": {**ft["train"], "init_from": ""}})
    # unset, the new keys leave the fingerprint of a run made before them as it was
    before = {**cfg, "train": {k: v for k, v in cfg["train"].items() if k != "init_from"},
              "model": {k: v for k, v in cfg["model"].items() if k != "members"}}
    assert fingerprint(cfg) == fingerprint(before)
    assert fingerprint(cfg) != fingerprint({**cfg, "model": {**cfg["model"], "members": [{"n_points": 8}]}})
    train(ft, str(tmp_path / "ft"), progress=False)  # no updates: the saved parameters are the start
    got, _ = restore(str(tmp_path / "ft" / "checkpoints"), make_trainer(ft).init(jax.random.PRNGKey(0)))
    for x, y in zip(jax.tree_util.tree_leaves(got.params), jax.tree_util.tree_leaves(src.params)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert int(got.step) == 0
    wide = tiny(tiny_data_path, "train.num_updates=1", f"train.init_from={tmp_path / 'src'}",
                f"model.encoder=[8, {2 * cfg['model']['encoder'][-1]}]")
    with pytest.raises(RunError, match="init_from.*differs"):
        train(wide, str(tmp_path / "wide"), progress=False)


def test_config_errors():
    with pytest.raises(ConfigError, match="valid keys"):
        load_config("tiny", ["train.lrr=1"])
    with pytest.raises(ConfigError, match="no such config"):
        load_config("does_not_exist")
    with pytest.raises(ConfigError, match="number"):
        load_config("tiny", ["train.lr=fast"])
    c = load_config("quick", ["train.lr=3e-4", "env.step_degrees=[2.0, 4.0]"])
    assert c["train"]["lr"] == 3e-4 and c["env"]["step_degrees"] == [2.0, 4.0]


def test_old_saved_config_gets_new_keys_with_defaults():
    c = load_config("quick")
    old = json.loads(json.dumps(c))
    del old["oracle"]["soft_tau_deg"], old["eval"]
    filled = with_defaults(old)
    assert filled["oracle"]["soft_tau_deg"] == base_config()["oracle"]["soft_tau_deg"]
    assert filled["eval"] == base_config()["eval"]
    assert filled["oracle"]["pretrain_updates"] == c["oracle"]["pretrain_updates"]  # kept, not reset
    assert "soft_tau_deg" not in old["oracle"]  # the input is not modified
    with pytest.raises(ConfigError, match="mapping"):
        with_defaults([1, 2])


def _cli(*args, cwd=REPO):
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True, env=env,
                          timeout=600)


def test_commands_end_to_end(tmp_path, tiny_data_path):
    wd = str(tmp_path / "run")
    r = _cli("upright_jax.train", "--config", "configs/tiny.py", "--workdir", wd, "--no-progress",
             "-o", f"data.source={tiny_data_path}")
    assert r.returncode == 0, r.stderr
    assert {"config.json", "metrics.jsonl", "learning_curve.png", "checkpoints", "best"} <= set(os.listdir(wd))
    out = str(tmp_path / "eval.json")
    r = _cli("upright_jax.eval", "--checkpoint", wd, "--split", "all", "--json", out, "--tta", "2")
    assert r.returncode == 0, r.stderr
    assert "do nothing" in r.stdout and "oracle" in r.stdout
    assert any(l.split()[:2] == ["overall", "agent"] for l in r.stdout.splitlines()), r.stdout  # the kind's label
    rep = json.load(open(out))
    assert {"acc15", "acc10", "acc5", "mean_err_deg", "median_err_deg", "n", "per_category", "baselines"} <= set(rep)
    assert rep["n"] == 40 and set(rep["baselines"]) == {"identity", "oracle"}
    assert rep["acc15"] >= rep["acc10"] >= rep["acc5"]
    assert rep["baselines"]["oracle"]["acc15"] >= rep["baselines"]["identity"]["acc15"]
    # deterministic for a seed (in this process: the same numbers as the command's)
    from upright_jax.eval import main as eval_main

    out2 = str(tmp_path / "eval2.json")
    assert eval_main(["--checkpoint", wd, "--split", "all", "--json", out2, "--tta", "2", "--baselines"]) == 0
    rep2 = json.load(open(out2))
    assert rep2["per_category"] == rep["per_category"]  # the baselines do not change the agent's samples
    assert set(rep2["baselines"]) == {"identity", "oracle", "stable_pose", "pca_least_more", "pca_least_fewer",
                                      "pca_greatest_more", "pca_greatest_fewer"}
    assert rep2["baselines"]["identity"] == rep["baselines"]["identity"]
    assert all(rep2["baselines"][k]["n"] == 40 for k in rep2["baselines"])
    # more points per sample than it trained on (--points): recorded, the same samples' rotations
    out3 = str(tmp_path / "eval3.json")
    trained = json.load(open(os.path.join(wd, "config.json")))["env"]["n_points"]
    assert rep["n_points"] == trained
    assert eval_main(["--checkpoint", wd, "--split", "all", "--json", out3, "--points", str(2 * trained)]) == 0
    rep3 = json.load(open(out3))
    assert rep3["n_points"] == 2 * trained and rep3["n"] == 40
    assert rep3["baselines"]["identity"] == rep["baselines"]["identity"]  # same rotations, whatever the points
    assert eval_main(["--checkpoint", wd, "--split", "all", "--points", "-1"]) == 2


def _shown(r):
    """An assertion message that keeps the command's whole stderr: printed, so pytest shows it under
    "Captured stdout" however short its summary line.  (The corrupt-checkpoint check failed now and
    then under load: a reader's orbax clean-up thread printed a traceback as the process ended; reads
    are read-only since, ``checkpoint._reader``.)"""
    print(f"exit {r.returncode}; stderr:\n{r.stderr}")
    return f"exit {r.returncode}, see the captured stdout"


def _in_process(main, argv, capsys):
    """``main(argv)`` of a command in this process: (exit code, stderr).  What ``python -m`` adds is
    ``sys.exit`` of that code; the subprocess checks above and below keep that path covered."""
    capsys.readouterr()
    rc = main(argv)
    return rc, capsys.readouterr().err


def test_commands_reject_bad_input(tmp_path, tiny_data_path, capsys):
    from upright_jax.eval import main as eval_main
    from upright_jax.train import main as train_main

    # config typo
    rc, err = _in_process(train_main, ["--config", "tiny", "--workdir", str(tmp_path / "a"), "-o", "train.lrr=1"], capsys)
    assert rc == 2 and "unknown config key 'train.lrr'" in err and "train.lr" in err, err
    assert not (tmp_path / "a").exists()
    # missing checkpoint
    rc, err = _in_process(eval_main, ["--checkpoint", str(tmp_path / "missing")], capsys)
    assert rc == 2 and "missing" in err and "Traceback" not in err, err
    # a dataset with a NaN cloud
    from upright_jax.data import load_dataset

    ds = load_dataset(tiny_data_path)
    bad = str(tmp_path / "nan.npz")
    pts = ds.points.copy()
    pts[3, 5, 1] = np.nan
    np.savez(bad, points=pts, up=ds.up, category=ds.category, category_names=np.asarray(ds.category_names),
             name=ds.name, split=ds.split)
    rc, err = _in_process(train_main, ["--config", "tiny", "--workdir", str(tmp_path / "b"), "--no-progress",
                                       "-o", f"data.source={bad}"], capsys)
    assert rc == 2 and "nan.npz" in err and "NaN" in err, err
    assert not (tmp_path / "b" / "checkpoints").exists()
    # empty clouds
    empty = str(tmp_path / "empty.npz")
    np.savez(empty, points=np.zeros((4, 0, 3), np.float32), up=ds.up[:4], category=ds.category[:4],
             category_names=np.asarray(ds.category_names), name=ds.name[:4], split=ds.split[:4])
    rc, err = _in_process(train_main, ["--config", "tiny", "--workdir", str(tmp_path / "c"), "--no-progress",
                                       "-o", f"data.source={empty}"], capsys)
    assert rc == 2 and "empty.npz" in err and "empty" in err, err
    # a corrupt checkpoint, as a real command: a reader's clean-up thread once printed a traceback as
    # the process ended (see _shown)
    wd = tmp_path / "corrupt"
    (wd / "checkpoints" / "3").mkdir(parents=True)
    (wd / "checkpoints" / "3" / "junk").write_text("x")
    r = _cli("upright_jax.eval", "--checkpoint", str(wd))
    assert r.returncode == 2 and str(wd) in r.stderr and "Traceback" not in r.stderr, _shown(r)


def test_sparse_maxpool_gradient_is_exact():
    """``pointnet_maxpool``'s custom gradient equals autodiff of the plain encoder, in both of its
    branches: more points than channels (the trunk at the winners) and no more (at every point)."""
    from upright_jax.networks import PointNetEncoder

    # fewer points than channels, C == N with two hidden layers, N > 128 (the chunked max_product)
    # with more points than channels, and one layer on a cloud that holds every point twice (ties)
    for n, feats, dup in ((10, (8, 16), False), (32, (4, 8, 32), False), (256, (4, 8, 16), False), (40, (16,), True)):
        x = jax.random.normal(jax.random.PRNGKey(n), (3, n // 2 if dup else n, 3))
        if dup:
            x = jnp.concatenate([x, x], axis=1)
        enc_s, enc_d = PointNetEncoder(feats, sparse_grad=True), PointNetEncoder(feats, sparse_grad=False)
        # jitted: one compile each instead of one per primitive and shape (most of this test's time)
        p = jax.jit(enc_d.init)(jax.random.PRNGKey(1), x)
        ps = jax.jit(enc_s.init)(jax.random.PRNGKey(1), x)  # the same layout and the same initial values
        assert jax.tree_util.tree_structure(p) == jax.tree_util.tree_structure(ps)
        for a, b in zip(jax.tree_util.tree_leaves(p), jax.tree_util.tree_leaves(ps)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        w = jax.random.normal(jax.random.PRNGKey(2), (3, feats[-1]))

        def loss(enc, params, x):
            return jnp.sum(jnp.sin(enc.apply(params, x) * w))

        np.testing.assert_allclose(*jax.jit(lambda p, x: (loss(enc_s, p, x), loss(enc_d, p, x)))(p, x), rtol=1e-6)
        gs = jax.jit(jax.grad(lambda p, x: loss(enc_s, p, x), argnums=(0, 1)))(p, x)
        gd = jax.jit(jax.grad(lambda p, x: loss(enc_d, p, x), argnums=(0, 1)))(p, x)
        assert float(jnp.abs(gd[1]).max()) > 0  # the points do receive gradient
        # with ties only the points' gradient may differ (all of it goes to one copy, not half to each)
        for a, b in zip(jax.tree_util.tree_leaves(gs[0] if dup else gs), jax.tree_util.tree_leaves(gd[0] if dup else gd)):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-4, atol=1e-5)
        if dup:  # the two copies of each point together get what autodiff gives them together
            h = n // 2
            np.testing.assert_allclose(np.asarray(gs[1][:, :h] + gs[1][:, h:]), np.asarray(gd[1][:, :h] + gd[1][:, h:]),
                                       rtol=1e-4, atol=1e-5)
    # the layers may come as lists: the gradient still has their structure
    from upright_jax.networks import pointnet_maxpool

    x = jax.random.normal(jax.random.PRNGKey(5), (2, 10, 3))
    layers = [[jax.random.normal(jax.random.PRNGKey(6), (3, 8)), jnp.zeros(8)],
              [jax.random.normal(jax.random.PRNGKey(7), (8, 16)), jnp.zeros(16)]]
    g = jax.jit(jax.grad(lambda l: pointnet_maxpool(x, l).sum()))(layers)
    assert jax.tree_util.tree_structure(g) == jax.tree_util.tree_structure(layers)


def test_tree_argmax_over_points_matches_argmax():
    from upright_jax.networks import argmax_points, max_product

    tree = jax.jit(argmax_points)
    for n in (1, 5, 64):
        pre = jax.random.normal(jax.random.PRNGKey(n), (3, n, 7))
        idx, top = tree(pre)
        np.testing.assert_array_equal(np.asarray(idx), np.asarray(jnp.argmax(pre, axis=1)))
        np.testing.assert_array_equal(np.asarray(top), np.asarray(pre.max(axis=1)))
    # ties: the chosen point holds the maximum
    pre = jnp.round(jax.random.normal(jax.random.PRNGKey(9), (2, 33, 5)))
    idx, top = tree(pre)
    np.testing.assert_array_equal(np.asarray(jnp.take_along_axis(pre, idx[:, None], 1)[:, 0]), np.asarray(top))
    assert idx.dtype == jnp.int32 and int(idx.max()) < 33
    # the chunked product (a running max over chunks of points) gives the same as one product
    x, w = jax.random.normal(jax.random.PRNGKey(3), (2, 96, 4)), jax.random.normal(jax.random.PRNGKey(4), (4, 9))
    for chunk in (8, 96, 7):  # 7 does not divide 96: one product
        idx, top = jax.jit(max_product, static_argnums=2)(x, w, chunk)
        np.testing.assert_array_equal(np.asarray(idx), np.asarray(jnp.argmax(x @ w, axis=1)))
        np.testing.assert_allclose(np.asarray(top), np.asarray((x @ w).max(axis=1)), rtol=1e-6)


def test_trainer_is_cached_by_config_and_isolated_from_later_edits(tiny_data_path):
    cfg = tiny(tiny_data_path)
    a = make_trainer(cfg)
    assert make_trainer(json.loads(json.dumps(cfg))) is a  # equal as JSON: the same Trainer
    assert make_trainer(cfg, cache=False) is not a
    other = tiny(tiny_data_path, "train.lr=0.5")
    assert make_trainer(other) is not a
    cfg["train"]["gamma"] = 0.99  # the caller edits its dict afterwards: a new config, a new Trainer
    b = make_trainer(cfg)
    assert b is not a and make_trainer(tiny(tiny_data_path)) is a
    # what the Trainer is not built from is not in its key: the data, the saves, validation, the count
    # of updates under a constant schedule; under a cosine schedule the count is
    assert make_trainer(load_config("tiny", ["data.source=elsewhere.npz", "train.num_updates=9",
                                             "checkpoint.every=5", "eval.every=4"])) is a
    cos = tiny(tiny_data_path, "train.lr_schedule=cosine")
    assert make_trainer(cos) is not a
    assert make_trainer({**cos, "train": {**cos["train"], "num_updates": 99}}) is not make_trainer(cos)


def test_killed_save_leaves_previous_checkpoint_usable(tmp_path, tiny_data_path):
    cfg = tiny(tiny_data_path)
    tr = make_trainer(cfg)
    s = tr.init(jax.random.PRNGKey(0))
    ck = Checkpointer(str(tmp_path / "run"))
    ck.save(s, cfg)
    ck.close()
    # a save killed half-way leaves orbax's temporary folder behind, never a step folder
    junk = tmp_path / "run" / "checkpoints" / "7.orbax-checkpoint-tmp-1234567"
    (junk / "state").mkdir(parents=True)
    (junk / "state" / "half").write_bytes(b"\0" * 10)
    d = find_checkpoint_dir(str(tmp_path / "run"), "latest")
    r, meta = restore(d, s)
    assert int(r.step) == 0 and meta["step"] == 0


def test_a_run_that_fails_closes_its_checkpoints_and_resumes(tmp_path, tiny_data_path, monkeypatch):
    """An error in the loop (here: the learning curve's plot after the save at update 2) still closes
    the writer managers, which finishes the save in flight, so ``--resume`` goes on from it."""
    import upright_jax.train as train_mod

    # the resume test's warm start (2 updates of 8 states): the same Trainer, compiled once for both
    cfg = tiny(tiny_data_path, "train.num_updates=4", "checkpoint.every=2", "eval.every=2",
               "oracle.pretrain_updates=2", "oracle.pretrain_batch=8")
    closed = []
    real_close = Checkpointer.close

    def spy(self):
        closed.append(True)
        real_close(self)

    def broken_plot(*a, **k):
        raise RuntimeError("plotting failed")

    monkeypatch.setattr(Checkpointer, "close", spy)
    monkeypatch.setattr(train_mod, "plot_curve", broken_plot)
    with pytest.raises(RuntimeError, match="plotting failed"):
        train(cfg, str(tmp_path / "run"), progress=False)
    assert closed == [True]
    monkeypatch.undo()
    s = make_trainer(cfg).init(jax.random.PRNGKey(0))
    assert int(restore(find_checkpoint_dir(str(tmp_path / "run"), "latest"), s)[0].step) == 2
    train(cfg, str(tmp_path / "run"), resume=True, progress=False)
    assert int(restore(find_checkpoint_dir(str(tmp_path / "run"), "latest"), s)[0].step) == 4


def test_robust_tta_mean_ignores_a_flipped_copy():
    from upright_jax.models import robust_mean

    z = np.array([0.0, 0.0, 1.0])
    tilt = np.array([np.sin(np.radians(3)), 0.0, np.cos(np.radians(3))])
    ups = jnp.asarray(np.stack([[z, tilt, z, -z]]), jnp.float32)  # one copy flipped upside down
    out = np.asarray(robust_mean(ups))[0]
    assert np.degrees(np.arccos(np.clip(out @ z, -1, 1))) < 1.5  # the plain mean would be ~1.5° off z... and shrink
    plain = np.asarray(ups[0]).mean(0)
    assert np.linalg.norm(plain) < 0.8  # the plain mean is dragged by the flip


def _two_source_mixture(tmp_path):
    import dataclasses

    from conftest import synthetic_dataset
    from upright_jax.data.dataset import save_dataset, split_by_name

    paths = []
    for k, prefix in enumerate(("a", "b")):
        ds = synthetic_dataset(30, 128, seed=k)
        names = np.asarray([f"{prefix}{n}" for n in ds.name])
        save_dataset(dataclasses.replace(ds, name=names, split=split_by_name(names)), str(tmp_path / f"{prefix}.npz"))
        paths.append(str(tmp_path / f"{prefix}.npz"))
    return [{"source": paths[0], "weight": 1.0}, {"source": paths[1], "weight": 2.0}]


def test_full_sphere_mixture_run_with_axis_head_exports_and_serves(tmp_path):
    """One tiny run of the shipped recipe's parts: a two-source mixture, sphere rotations, the
    {4°, 16°} actions, the pca start, augmentation, the axis head as the first guess; then the
    exported model (no optimiser state) loads with the same parameters and evaluates."""
    from upright_jax.a2c import SIGNED_AXES, axis_targets
    from upright_jax.checkpoint import export_model
    from upright_jax.eval import evaluate_errors, load_model, make_batch_eval
    from upright_jax.models import Agent

    up = jnp.array([[0.1, 0.2, -0.9], [0.8, 0.1, 0.2], [-0.2, -0.9, 0.1]])
    np.testing.assert_array_equal(np.asarray(axis_targets(up)), [5, 0, 3])
    assert np.asarray(SIGNED_AXES)[4] @ [0, 0, 1] == 1.0  # class 4 is +z
    mix = _two_source_mixture(tmp_path)
    cfg = load_config("tiny", [f"data.mixture={mix!r}", "env.rotations=sphere", "env.step_degrees=[4.0, 16.0]",
                               "env.start=pca", "augment.noise_std=0.01", "augment.density=1.0", "augment.scale=0.1",
                               "model.axis_head=True", "train.axis_coef=1.0", "eval.coarse=axis",
                               "eval.val_sources=['b']", "oracle.pretrain_updates=2", "oracle.pretrain_batch=8",
                               "train.num_updates=4", "eval.every=2", "checkpoint.every=2"])
    val = train(cfg, str(tmp_path / "run"), progress=False)
    assert 0.0 <= val["val_acc15"] <= 1.0 and val["val_oracle_acc15"] >= val["val_identity_acc15"]
    rows = [json.loads(l) for l in open(tmp_path / "run" / "metrics.jsonl")]
    assert len(rows) == 4 and all(np.isfinite(r["loss"]) for r in rows)
    assert all(np.isfinite(r["axis_ce"]) for r in rows if r["phase"] == "pretrain")

    src = find_checkpoint_dir(str(tmp_path / "run"), "best")
    out = export_model(src, str(tmp_path / "model"), {"note": "test"})
    assert os.path.exists(os.path.join(out, "config.json"))
    c1, _, _, p1, _ = load_model(str(tmp_path / "run"))
    c2, network, env_params, p2, d2 = load_model(out)
    assert c1 == c2 and d2 == out
    for a, b in zip(jax.tree_util.tree_leaves(p1), jax.tree_util.tree_leaves(p2)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))

    def size(d):
        return sum(os.path.getsize(os.path.join(r, f)) for r, _, fs in os.walk(d) for f in fs)

    assert size(out) < size(src)  # no optimiser state
    export_model(src, out)  # exporting again replaces it whole
    assert sorted(os.listdir(tmp_path)) == ["a.npz", "b.npz", "model", "run"]

    from upright_jax.data import load_dataset

    ds = load_dataset(mix[1]["source"])
    run = make_batch_eval(Agent(network, env_params, coarse="axis"), 64, tta=2)
    err = evaluate_errors(run, p2, ds.points[:8], ds.up[:8], batch=8)
    assert err["agent"].shape == (8,) and np.all(np.isfinite(err["agent"]))
    with pytest.raises(ValueError, match="axis_head"):
        make_trainer(load_config("tiny", ["train.axis_coef=1.0"]))
