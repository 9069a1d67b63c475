"""Data-parallel and multi-host training on ``jax.sharding``.

``make_steps(config, devices)`` builds the training steps of a run on ``devices`` devices.  One
device (and one process) is the plain path: ``jax.jit`` of the trainer's update, as it always
was.  More devices form a 1-D ``Mesh`` with the axis ``data``: the parameters, the optimiser
state, the step and the PRNG key are replicated on every device, and one jitted ``shard_map``
runs the per-device update everywhere.  Every device draws its own part of the global batch
(``train.num_envs`` and ``oracle.pretrain_batch`` are split evenly; ``a2c.make_sgd_update``
folds the device's index into the batch key) and the gradients and metrics are averaged across
the axis (``pmean``), so every replica takes the same optimiser step.

Multi-host: ``initialize`` calls ``jax.distributed.initialize``, JAX's own multi-controller
runtime.  Every process runs the same program on its own devices; the mesh spans the devices of
all processes, so each process draws the parts of the batch that its devices hold.  Process 0 is
the primary (``is_primary``): it alone validates (``broadcast`` shares the result) and writes
metrics and plots; every process calls the checkpoint saves (orbax's multi-host mode).
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

if TYPE_CHECKING:  # .a2c is imported where used: importing it creates JAX arrays, and
    from .a2c import Trainer  # jax.distributed.initialize must come first (initialize)

AXIS = "data"  # the mesh axis the batch is split along

#: metrics that are counts: the global figure is the sum over devices, not the mean
SUMMED_METRICS = ("valid_steps",)

#: the environment variables that stand in for the multi-host flags (``JAX_COORDINATOR_ADDRESS``
#: is also read by ``jax.distributed.initialize`` itself)
ENV_COORDINATOR, ENV_NUM_PROCESSES, ENV_PROCESS_ID = "JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID"


class ParallelError(ValueError):
    pass


class Steps(NamedTuple):
    """What ``make_steps`` builds.  ``init(key)`` gives the first ``TrainState`` where the steps
    expect it; ``update``/``pretrain`` are jitted ``(state, points, up, weights) -> (state,
    metrics)`` that donate the state; ``place`` puts a pytree of host or device arrays where the
    steps expect them (replicated on the mesh); ``local`` gives one local device's copy of
    replicated arrays (validation, which runs on one device)."""

    trainer: "Trainer"  # built for one device's share of the batch
    init: Callable
    update: Callable
    pretrain: Callable | None
    place: Callable
    local: Callable
    devices: int  # devices in the run, all processes together
    mesh: Mesh | None  # None on the one-device path


def initialize(coordinator: str | None = None, num_processes: int | None = None, process_id: int | None = None,
               auto: bool = False) -> bool:
    """Start JAX's multi-controller runtime when asked to; returns whether it was started.

    ``coordinator`` (``HOST:PORT`` of process 0), ``num_processes`` and ``process_id`` name the
    run; with ``auto`` the ones not given are left to JAX's cluster auto-detection (SLURM, Open
    MPI, Kubernetes, Cloud TPU).  With none of them and no ``auto`` nothing happens (one process).
    Must run before anything else touches JAX's devices."""
    given = {"--coordinator": coordinator, "--num-processes": num_processes, "--process-id": process_id}
    if not auto and all(v is None for v in given.values()):
        return False
    missing = [k for k, v in given.items() if v is None]
    if not auto and missing:
        raise ParallelError(f"multi-host training needs --coordinator, --num-processes and --process-id (or "
                            f"{ENV_COORDINATOR}, {ENV_NUM_PROCESSES}, {ENV_PROCESS_ID}); missing {', '.join(missing)} "
                            f"(or pass --distributed to let JAX detect the cluster)")
    if num_processes is not None and num_processes < 1:
        raise ParallelError(f"--num-processes must be at least 1, got {num_processes}")
    if process_id is not None and num_processes is not None and not 0 <= process_id < num_processes:
        raise ParallelError(f"--process-id must be in [0, {num_processes}), got {process_id}")
    if coordinator is not None and not coordinator.rpartition(":")[2].isdigit():
        raise ParallelError(f"--coordinator must look like HOST:PORT, got {coordinator!r}")
    try:
        jax.distributed.initialize(coordinator_address=coordinator, num_processes=num_processes,
                                   process_id=process_id)
    except (RuntimeError, ValueError) as e:
        raise ParallelError(f"jax.distributed.initialize failed: {e}") from e
    return True


def resolve_devices(requested: int) -> int:
    """The number of devices a run uses: ``requested``, or every device of every process for 0.
    Raises ``ParallelError`` naming the problem when the devices are not there."""
    available, procs = jax.device_count(), jax.process_count()
    n = available if requested == 0 else int(requested)
    if n < 1:
        raise ParallelError(f"train.devices must be 0 (all) or a positive count, got {requested}")
    if n > available:
        hint = (" (on CPU, start Python with XLA_FLAGS=--xla_force_host_platform_device_count="
                f"{n} to split the host into {n} devices)" if jax.default_backend() == "cpu" else "")
        raise ParallelError(f"train.devices={n} but JAX sees {available} device(s){hint}")
    if procs > 1 and n != available:
        raise ParallelError(f"train.devices={n}, but a run of {procs} processes uses every device of every "
                            f"process ({available}); pass --devices {available} or 0")
    return n


def per_device_config(config: dict, n: int) -> dict:
    """``config`` with the batch sizes of one device's share: ``train.num_envs`` and
    ``oracle.pretrain_batch`` divided by ``n`` (each must split evenly)."""
    tc, oc = config["train"], config["oracle"]
    for key, value in (("train.num_envs", tc["num_envs"]), ("oracle.pretrain_batch", oc["pretrain_batch"])):
        if int(value) % n:
            raise ParallelError(f"{key}={value} does not split evenly over {n} devices; choose a multiple of {n}")
    return {**config, "train": {**tc, "num_envs": int(tc["num_envs"]) // n},
            "oracle": {**oc, "pretrain_batch": int(oc["pretrain_batch"]) // n}}


def make_mesh(n: int) -> Mesh:
    """A 1-D mesh of the first ``n`` devices (every process's, in process order) along ``AXIS``."""
    return Mesh(np.asarray(jax.devices()[:n]), (AXIS,))


def _shard_map(f, mesh, in_specs, out_specs):
    # The replication check is off: the rollout's ``lax.scan`` starts its carries from constants
    # (zero LSTM state, the identity frame) that turn device-varying inside the loop, which the
    # checker rejects.  The outputs are replicated by construction: the state is updated with the
    # pmean-ed gradients, the metrics are pmean-ed, and the next key is split from the replicated one.
    if hasattr(jax, "shard_map"):
        return jax.shard_map(f, mesh=mesh, in_specs=in_specs, out_specs=out_specs, check_vma=False)
    from jax.experimental.shard_map import shard_map  # JAX before 0.6

    return shard_map(f, mesh=mesh, in_specs=in_specs, out_specs=out_specs, check_rep=False)


def data_parallel(step: Callable, mesh: Mesh) -> Callable:
    """One jitted global step from a per-device ``step(state, points, up, weights)`` built with
    ``axis_name=AXIS``: everything in replicated, the state and the (averaged) metrics out
    replicated; ``SUMMED_METRICS`` are turned into totals over the devices."""
    n = mesh.devices.size
    mapped = _shard_map(step, mesh, in_specs=(P(), P(), P(), P()), out_specs=(P(), P()))

    def global_step(state, points, up, weights=None):
        state, metrics = mapped(state, points, up, weights)
        return state, {k: v * n if k in SUMMED_METRICS else v for k, v in metrics.items()}

    return jax.jit(global_step, donate_argnums=0)


def replicate(tree: Any, mesh: Mesh) -> Any:
    """Every array of ``tree`` as a global array replicated on every device of ``mesh`` (of all
    processes; each process supplies the same values)."""
    sharding = NamedSharding(mesh, P())

    def put(x):
        if x is None:
            return None
        x = np.asarray(x)  # a host array, or the local copy of a replicated one
        return jax.make_array_from_callback(x.shape, sharding, lambda idx: x[idx])

    return jax.tree_util.tree_map(put, tree)


def local_copy(tree: Any) -> Any:
    """The copy on this process's first device of each replicated array of ``tree``."""
    return jax.tree_util.tree_map(lambda a: a.addressable_shards[0].data if isinstance(a, jax.Array) else a, tree)


_JITTED: dict = {}  # id of a cached Trainer → (that Trainer, its jitted update, its jitted pretrain)


def make_steps(config: dict, devices: int) -> Steps:
    """The training steps of ``config`` on ``devices`` devices (``resolve_devices``).  One device in
    one process is the plain path (``make_trainer(config)`` under ``jax.jit``), bit for bit."""
    from .a2c import make_trainer

    if devices == 1 and jax.process_count() == 1:
        from .config import memo

        trainer = make_trainer(config)  # cached by config, and so are its jitted steps (below)
        _, update, pretrain = memo(_JITTED, id(trainer), lambda: (
            trainer, jax.jit(trainer.update, donate_argnums=0),
            jax.jit(trainer.pretrain, donate_argnums=0) if trainer.pretrain_updates else None))

        def place(tree):  # uncommitted arrays, as init gives them: a restored state (committed
            # to the device by orbax) would otherwise compile the steps again for the new layout
            return jax.tree_util.tree_map(lambda x: jnp.asarray(np.asarray(x)), tree)

        return Steps(trainer, trainer.init, update, pretrain, place, lambda t: t, 1, None)
    mesh = make_mesh(devices)
    trainer = make_trainer(per_device_config(config, devices), axis_name=AXIS)
    pretrain = data_parallel(trainer.pretrain, mesh) if trainer.pretrain_updates else None
    # computed on every device (and in every process) alike, straight into the replicated layout
    init = jax.jit(trainer.init, out_shardings=NamedSharding(mesh, P()))
    return Steps(trainer, init, data_parallel(trainer.update, mesh), pretrain, lambda t: replicate(t, mesh),
                 local_copy, devices, mesh)


def is_primary() -> bool:
    """Whether this is process 0, the one that validates and writes metrics and plots."""
    return jax.process_index() == 0


def broadcast(tree: Any) -> Any:
    """Process 0's value of ``tree`` (numbers or arrays) in every process; ``tree`` itself with one."""
    if jax.process_count() == 1:
        return tree
    from jax.experimental import multihost_utils

    return jax.tree_util.tree_map(lambda x: np.asarray(x).item() if np.ndim(x) == 0 else np.asarray(x),
                                  multihost_utils.broadcast_one_to_all(tree))


def sync(name: str) -> None:
    """Wait until every process gets here (a no-op with one process)."""
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)


def env_int(name: str) -> int | None:
    """An integer environment variable, or None when unset; a clear error when it is not a number."""
    text = os.environ.get(name)
    if text in (None, ""):
        return None
    try:
        return int(text)
    except ValueError:
        raise ParallelError(f"{name}={text!r} is not an integer") from None
