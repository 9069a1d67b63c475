"""Data-parallel and multi-host training (upright_jax/parallel.py), CPU only.

The pytest process has already started JAX with one device, so every run on two devices (one
process split into two host devices with ``XLA_FLAGS``, or two ``jax.distributed`` processes of one
device each) is a subprocess.  The subprocesses are started together, once per module
(``runs``), and each test waits for the ones it reads.
"""

import json
import os
import shutil
import socket
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import TEST_XLA_FLAGS
from upright_jax.a2c import make_trainer
from upright_jax.checkpoint import restore
from upright_jax.config import load_config
from upright_jax.data.sources import load_mixture, make_pool
from upright_jax.train import main

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# two warm-start updates, then two rollout updates: both steps, and a checkpoint at each phase's end
RUN = ["oracle.pretrain_updates=2", "oracle.pretrain_batch=8", "checkpoint.every=2", "eval.every=4"]
N_FIRST, N_TOTAL = 2, 4  # the resume test: updates on two devices, then the total on one

# One sharded update on two devices against the same two per-device draws on one device: vmap over
# the mesh axis with the same name, so axis_index gives each copy a device's index (its batch key)
# and pmean averages over the copies.  Run before the recorded training run in the same process.
SHARDED_VS_ONE = r"""
import jax, jax.numpy as jnp, numpy as np
from upright_jax import parallel
from upright_jax.a2c import make_trainer
from upright_jax.config import load_config
from upright_jax.data import load_dataset

def sharded_vs_one(data):
    assert jax.device_count() == 2, jax.devices()
    ds = load_dataset(data)
    steps = parallel.make_steps(load_config("tiny", [f"data.source={data}", "train.num_envs=4"]), 2)
    assert steps.mesh.shape == {"data": 2}
    state0 = steps.init(jax.random.PRNGKey(0))
    s0 = jax.tree_util.tree_map(np.asarray, parallel.local_copy(state0))  # a host copy: the update donates
    state, m = steps.update(state0, *steps.place((ds.points, ds.up)), None)
    leaf = jax.tree_util.tree_leaves(state.params)[0]
    assert len(leaf.sharding.device_set) == 2 and leaf.sharding.is_fully_replicated
    # the one-device reference: a trainer built on its own for 2 environments per device
    ref_tr = make_trainer(load_config("tiny", [f"data.source={data}", "train.num_envs=2"]), axis_name="data")
    ref = jax.jit(jax.vmap(ref_tr.update, in_axes=(None, None, None, None), axis_name="data", axis_size=2))
    rs, rm = ref(s0, jnp.asarray(ds.points), jnp.asarray(ds.up), None)
    assert len(jax.tree_util.tree_leaves(rs.params)[0].devices()) == 1
    for k in ("loss", "grad_norm", "policy", "value", "imitation"):
        np.testing.assert_allclose(float(m[k]), float(rm[k][0]), rtol=1e-5, atol=1e-6, err_msg=k)
    # a count is the total over the devices: each of the 2 x 2 episodes has a live first step
    assert float(m["valid_steps"]) == 2 * float(rm["valid_steps"][0]) >= 4, (m["valid_steps"], rm["valid_steps"])
    moved = 0.0
    for a, b, c in zip(jax.tree_util.tree_leaves(state.params), jax.tree_util.tree_leaves(rs.params),
                       jax.tree_util.tree_leaves(s0.params)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b)[0], rtol=1e-5, atol=1e-6)
        np.testing.assert_array_equal(np.asarray(b)[0], np.asarray(b)[1])
        moved = max(moved, float(np.abs(np.asarray(a) - c).max()))
    assert moved > 1e-4, moved  # the step did something
    np.testing.assert_array_equal(np.asarray(state.key), np.asarray(rs.key)[0])
    assert int(state.step) == 1
    print("sharded ok", float(m["loss"]), float(m["grad_norm"]), flush=True)
"""

# ``python -m upright_jax.train`` with its own flags, recording the state of every save this process
# makes (its local copy of the replicated arrays) to OUT.npz: the parameters each process holds.
# ``--sharded-check DATA`` first runs SHARDED_VS_ONE.
RECORD = r"""
import sys
import jax, numpy as np
from upright_jax import parallel, train
argv = sys.argv[1:]
if argv[0] == "--sharded-check":
    exec(open(argv[1]).read())
    sharded_vs_one(argv[2])
    argv = argv[3:]
out, argv = argv[0], argv[1:]
start = parallel.initialize
saved = {}

def initialize(*a, **k):  # checkpoint may only be imported after jax.distributed has started
    started = start(*a, **k)
    from upright_jax import checkpoint
    save = checkpoint.Checkpointer.save

    def recording_save(self, state, config, best=False, metrics=None):
        save(self, state, config, best, metrics)
        if not best:
            saved.update(step=int(state.step), leaves=[np.asarray(x) for x in
                                                       jax.tree_util.tree_leaves(parallel.local_copy(state))])

    checkpoint.Checkpointer.save = recording_save
    return started

parallel.initialize = initialize
rc = train.main(argv)
if rc == 0:
    np.savez(out, step=saved["step"], *saved["leaves"])
    print("process", jax.process_index(), "of", jax.process_count(), "devices", jax.device_count())
sys.exit(rc)
"""


def _env(devices=None, **extra):
    """A subprocess's environment: CPU, ``devices`` host devices, the suite's XLA flags
    (``conftest.TEST_XLA_FLAGS``: less compile time; every comparison between subprocesses is under
    the same flags)."""
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_COORDINATOR_ADDRESS",
                                                             "JAX_NUM_PROCESSES", "JAX_PROCESS_ID")}
    env.update(JAX_PLATFORMS="cpu", PYTHONPATH=REPO, XLA_FLAGS=TEST_XLA_FLAGS, **extra)
    if devices:
        env["XLA_FLAGS"] += f" --xla_force_host_platform_device_count={devices}"
    return env


def _common(data):
    return ["--config", "tiny", "--no-progress", "-o", f"data.source={data}", *sum((["-o", o] for o in RUN), [])]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Runs:
    """The module's subprocesses, started at once; ``wait(name)`` gives (returncode, output)."""

    def __init__(self, tmp, data):
        self.tmp, self.procs, self.done = tmp, {}, {}
        scripts = {}
        for name, text in (("sharded", SHARDED_VS_ONE), ("record", RECORD)):
            scripts[name] = str(tmp / f"{name}.py")
            (tmp / f"{name}.py").write_text(text)
        common = _common(data)
        rec = [sys.executable, scripts["record"]]
        port = _free_port()
        # one process on two host devices: the sharded-update check, then a training run whose
        # N_FIRST updates are also the resume test's start
        self.start("two_devices", rec + ["--sharded-check", scripts["sharded"], data, str(tmp / "two_devices.npz"),
                                         *common, "--workdir", str(tmp / "two"), "--devices", "2",
                                         "-o", f"train.num_updates={N_FIRST}"], _env(2))
        # two jax.distributed processes of one device each: process 0 by flags, 1 by environment
        self.start("host0", rec + [str(tmp / "host0.npz"), *common, "--workdir", str(tmp / "multi"),
                                   "-o", f"train.num_updates={N_FIRST}", "--coordinator", f"127.0.0.1:{port}",
                                   "--num-processes", "2", "--process-id", "0"], _env())
        self.start("host1", rec + [str(tmp / "host1.npz"), *common, "--workdir", str(tmp / "multi"),
                                   "-o", f"train.num_updates={N_FIRST}"],
                   _env(JAX_COORDINATOR_ADDRESS=f"127.0.0.1:{port}", JAX_NUM_PROCESSES="2", JAX_PROCESS_ID="1"))

    def start(self, name, cmd, env):
        log = open(self.tmp / f"{name}.log", "w")
        self.procs[name] = (subprocess.Popen(cmd, cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT), log)

    def wait(self, name, timeout=300):
        if name not in self.done:
            proc, log = self.procs[name]
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            log.close()
            self.done[name] = (proc.returncode, (self.tmp / f"{name}.log").read_text())
        return self.done[name]

    def ok(self, name):
        rc, out = self.wait(name)
        assert rc == 0, f"{name} exited {rc}:\n{out[-3000:]}"
        return out

    def close(self):
        for proc, log in self.procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            log.close()


@pytest.fixture(scope="module")
def runs(tmp_path_factory, tiny_data_path):
    r = Runs(tmp_path_factory.mktemp("parallel"), tiny_data_path)
    yield r
    r.close()


def _config(data, *extra):
    return load_config("tiny", [f"data.source={data}", *RUN, *extra])


@pytest.fixture(scope="module")
def one_device_steps(tiny_data_path):
    """The one-device steps as ``train`` ran them before ``parallel`` existed, compiled once."""
    cfg = _config(tiny_data_path)
    tr = make_trainer(cfg)
    entries, parts = load_mixture(cfg["data"], progress=False)
    ds = make_pool(entries, parts, "train").dataset  # the split train() draws from
    points, up = jnp.asarray(ds.points), jnp.asarray(ds.up)
    pretrain, update = jax.jit(tr.pretrain), jax.jit(tr.update)

    def advance(state, to):
        while int(state.step) < to:
            state, _ = (pretrain if int(state.step) < tr.pretrain_updates else update)(state, points, up)
        return state

    return cfg, tr, advance


def _leaves(npz):
    z = np.load(npz)
    return int(z["step"]), [z[f"arr_{i}"] for i in range(len(z.files) - 1)]


def test_default_path_is_the_one_device_loop_bit_for_bit(runs, tmp_path, tiny_data_path, one_device_steps):
    """Without --devices, train() is the loop it was before parallel.py: the same numbers, bit for bit
    (the warm-start phase here; the resume test checks rollout updates under --devices 1)."""
    # first, so that it runs in this process while the two-device subprocesses (``runs``) work
    cfg, tr, advance = one_device_steps
    wd = tmp_path / "default"
    assert main([*_common(tiny_data_path), "--workdir", str(wd), "-o", f"train.num_updates={N_FIRST}"]) == 0
    assert json.load(open(wd / "config.json"))["train"]["devices"] == 1
    want = advance(tr.init(jax.random.PRNGKey(cfg["seed"])), N_FIRST)
    got = restore(str(wd / "checkpoints"), tr.init(jax.random.PRNGKey(9)))[0]
    assert int(got.step) == N_FIRST
    for a, b in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(want), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    rows = [json.loads(line) for line in open(wd / "metrics.jsonl")]
    assert len(rows) == N_FIRST and not any("devices" in r for r in rows)


def test_sharded_update_equals_the_same_global_batch_on_one_device(runs):
    rc, out = runs.wait("two_devices")
    assert "sharded ok" in out, out[-3000:]


def test_two_processes_end_with_the_same_parameters_as_one_process_on_two_devices(runs, tiny_data_path):
    out0, out1, single = runs.ok("host0"), runs.ok("host1"), runs.ok("two_devices")
    assert "process 0 of 2 devices 2" in out0 and "process 1 of 2 devices 2" in out1
    assert "process 0 of 1 devices 2" in single
    (s0, p0), (s1, p1), (s2, p2) = (_leaves(runs.tmp / f"{n}.npz") for n in ("host0", "host1", "two_devices"))
    assert s0 == s1 == s2 == N_FIRST
    for a, b, c in zip(p0, p1, p2, strict=True):
        np.testing.assert_array_equal(a, b)  # the replicas of the two processes agree exactly
        np.testing.assert_allclose(a, c, rtol=1e-5, atol=1e-6)  # and match one process on two devices
    # only process 0 writes the metrics (one line per update) and the plot; the save is whole
    rows = [json.loads(line) for line in open(runs.tmp / "multi" / "metrics.jsonl")]
    assert [r["update"] for r in rows] == list(range(1, N_FIRST + 1)) and all(r["devices"] == 2 for r in rows)
    assert rows[0]["env_steps"] == 8  # global figures: the whole pretrain_batch of 8
    assert (runs.tmp / "multi" / "learning_curve.png").exists()
    template = make_trainer(_config(tiny_data_path)).init(jax.random.PRNGKey(9))
    st, _ = restore(str(runs.tmp / "multi" / "checkpoints"), template)  # saved once, by both processes
    assert int(st.step) == N_FIRST
    for a, b in zip(jax.tree_util.tree_leaves(st), p0, strict=True):
        np.testing.assert_array_equal(np.asarray(a), b)


def test_resume_on_one_device_continues_a_two_device_run(runs, tmp_path, tiny_data_path, one_device_steps):
    """N_FIRST updates on two devices, then --resume --devices 1 to N_TOTAL: the run continues from
    the saved step, and its updates are the one-device loop's, bit for bit, from the saved state."""
    cfg, tr, advance = one_device_steps
    runs.ok("two_devices")
    wd = tmp_path / "resumed"
    shutil.copytree(runs.tmp / "two", wd)
    saved = restore(str(wd / "checkpoints"), tr.init(jax.random.PRNGKey(9)))[0]
    assert int(saved.step) == N_FIRST
    assert main([*_common(tiny_data_path), "--workdir", str(wd), "--resume", "--devices", "1",
                 "-o", f"train.num_updates={N_TOTAL}"]) == 0
    rows = [json.loads(line) for line in open(wd / "metrics.jsonl")]
    assert [r["update"] for r in rows] == list(range(1, N_TOTAL + 1))
    assert [r.get("devices", 1) for r in rows] == [2] * N_FIRST + [1] * (N_TOTAL - N_FIRST)
    assert [r["phase"] for r in rows] == ["pretrain"] * 2 + ["rollout"] * 2
    assert json.load(open(wd / "config.json"))["train"]["devices"] == 1
    got = restore(str(wd / "checkpoints"), tr.init(jax.random.PRNGKey(9)))[0]
    want = advance(saved, N_TOTAL)  # the one-device updates from the two-device save
    assert int(got.step) == N_TOTAL
    for a, b in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(want), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_bad_device_settings_are_clear_errors(tiny_data_path, tmp_path, capsys):
    from upright_jax import parallel

    with pytest.raises(parallel.ParallelError, match="JAX sees 1 device.*xla_force_host_platform_device_count=2"):
        parallel.resolve_devices(2)
    assert parallel.resolve_devices(0) == 1 == parallel.resolve_devices(1)
    with pytest.raises(parallel.ParallelError, match="train.num_envs=4 does not split evenly over 3 devices"):
        parallel.per_device_config(_config(tiny_data_path), 3)
    with pytest.raises(parallel.ParallelError, match="missing --num-processes, --process-id"):
        parallel.initialize("127.0.0.1:1234")
    assert parallel.initialize() is False
    c = parallel.per_device_config(_config(tiny_data_path), 2)
    assert c["train"]["num_envs"] == 2 and c["oracle"]["pretrain_batch"] == 4
    assert main(["--config", "tiny", "--workdir", str(tmp_path / "x"), "--devices", "2",
                 "-o", f"data.source={tiny_data_path}"]) == 2
    err = capsys.readouterr().err
    assert "train.devices=2 but JAX sees 1 device" in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()
