import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
# The suite's programs are tiny and compiled once or twice each, so XLA's compile time dominates:
# without LLVM's optimisation passes a tiny training run takes 27 s instead of 35 s (2026-12-13).
# Subprocesses inherit it.  Numbers are compared within one setting, never against stored ones.
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_backend_optimization_level=0").strip()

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


def pytest_sessionfinish(session, exitstatus):
    """The controller (not an xdist worker) removes the run's compilation cache."""
    import shutil

    if not hasattr(session.config, "workerinput"):
        d = os.environ.get("JAX_COMPILATION_CACHE_DIR", "")
        if os.path.basename(os.path.dirname(d)) == "upright_jax_test_jit" and os.path.basename(d) == str(os.getpid()):
            shutil.rmtree(d, ignore_errors=True)
