import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
# The suite's programs are tiny and compiled once or twice each, so XLA's compile time dominates:
# without LLVM's optimisation passes a tiny training run takes 27 s instead of 35 s (2026-12-13), and
# with XLA:CPU's older loop emitters instead of its fusion emitters the tiny agent's update compiles
# in 2.4 s instead of 6.1 s, for the same run time (2026-12-20; not for the real recipes, whose
# updates run slower with them: ``quick``'s 450 ms against 347 ms, so only the tests set them; the
# suite went from 406 s to 250 s with them and the order below).  Subprocesses inherit them
# (test_parallel.py passes them on by name).  Numbers are compared within one setting, never
# against stored ones.
TEST_XLA_FLAGS = "--xla_backend_optimization_level=0 --xla_cpu_use_fusion_emitters=false"
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + TEST_XLA_FLAGS).strip()

# One persistent compilation cache for the whole run, shared by the xdist workers (children of the
# controller: its pid names the folder) and the subprocesses the CLI tests start: a program that several tests,
# or a test and the command it runs, compile is compiled once.  XLA keys each entry by the program,
# its compile options and the jax/jaxlib versions, so a hit is the same executable; a fresh
# directory per run keeps one run's timing independent of the last.
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    import tempfile

    _run = str(os.getppid() if os.environ.get("PYTEST_XDIST_WORKER") else os.getpid())
    os.environ["JAX_COMPILATION_CACHE_DIR"] = os.path.join(tempfile.gettempdir(), "upright_jax_test_jit", _run)
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")

import numpy as np
import pytest

from upright_jax.data.dataset import ShapeDataset, normalize_cloud, save_dataset, split_by_name


def synthetic_dataset(n_shapes: int = 40, n_points: int = 128, seed: int = 0) -> ShapeDataset:
    """Small clouds with a clear up: a wide slab at the bottom and a narrow post on top."""
    rng = np.random.default_rng(seed)
    clouds, names, cats = [], [], []
    for i in range(n_shapes):
        w, h = rng.uniform(0.6, 1.2), rng.uniform(0.5, 1.5)
        base = np.c_[rng.uniform(-w, w, (n_points // 2, 2)), rng.uniform(0, 0.1, n_points // 2)]
        post = np.c_[rng.uniform(-0.1, 0.1, (n_points - n_points // 2, 2)),
                     rng.uniform(0.1, 0.1 + h, n_points - n_points // 2)]
        clouds.append(normalize_cloud(np.concatenate([base, post])))
        names.append(f"s{i:03d}")
        cats.append(i % 2)
    cats = np.asarray(cats)
    return ShapeDataset(points=np.stack(clouds), up=np.tile([0.0, 0.0, 1.0], (n_shapes, 1)), category=cats,
                        category_names=["slab", "post"], name=np.asarray(names), source="synthetic",
                        split=split_by_name(names, cats))


@pytest.fixture(scope="session")
def tiny_data_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "synthetic.npz"
    save_dataset(synthetic_dataset(), str(path))
    return str(path)


#: Seconds each slow module took in the suite (``--durations=0``, summed per file; 2026-12-21 23:40 UTC, 2
#: CPU cores, quiet but slow that hour, with ``TEST_XLA_FLAGS``: 705 s of tests in 376 s of wall time;
#: at 14:05 the same machine kind ran 503 s of them in 272 s).  Under ``--dist loadfile`` a module runs
#: whole on one worker, and xdist hands out modules in order of their number of tests: test_train.py,
#: the longest, started late and the other worker sat idle at the end (406 s of wall time for 709 s of
#: tests, before the flags).  Handing out the longest first (``pytest_collection_modifyitems``;
#: xdist's own reordering off) keeps both workers busy to the end.  A module not listed here goes
#: after these, in the usual order.
MODULE_SECONDS = {"test_train.py": 153, "test_direction.py": 115, "test_equivariant.py": 73, "test_parallel.py": 63,
                  "test_experiments.py": 55, "test_orient.py": 37, "test_shipped_model.py": 35, "test_sources.py": 31,
                  "test_procedural.py": 29, "test_env.py": 27, "test_eval.py": 25, "test_grasp_arm.py": 15,
                  "test_review.py": 10, "test_grasp.py": 8, "test_loaders.py": 8, "test_models.py": 6, "test_house.py": 6,
                  "test_frame_evidence.py": 4, "test_candidates.py": 3, "test_collections.py": 2}


def pytest_configure(config):
    if hasattr(config.option, "loadscopereorder"):  # pytest-xdist: keep the order set below
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(session, config, items):
    """The longest modules first (``MODULE_SECONDS``); a stable sort, so each module's own order
    (test_parallel.py's first test runs while its subprocesses work) is kept."""
    items.sort(key=lambda item: -MODULE_SECONDS.get(item.path.name, 0))


def pytest_sessionfinish(session, exitstatus):
    """The controller (not an xdist worker) removes the run's compilation cache."""
    import shutil

    if not hasattr(session.config, "workerinput"):
        d = os.environ.get("JAX_COMPILATION_CACHE_DIR", "")
        if os.path.basename(os.path.dirname(d)) == "upright_jax_test_jit" and os.path.basename(d) == str(os.getpid()):
            shutil.rmtree(d, ignore_errors=True)
