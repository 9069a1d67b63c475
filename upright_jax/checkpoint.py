"""Orbax checkpoints of a training run.

A run's workdir holds ``checkpoints/`` (the latest ``keep`` saves, every K updates) and ``best/``
(the save with the best validation accuracy).  Each save holds the parameters, the optimiser
state, the step, the PRNG key and the configuration.  Orbax writes each save into a temporary
folder and renames it when complete, so a killed save leaves the previous one usable.
"""

from __future__ import annotations

import contextlib
import logging
import os

import jax
import numpy as np
import orbax.checkpoint as ocp

from .a2c import TrainState


class CheckpointError(RuntimeError):
    pass


def _manager(directory: str, keep: int | None, create: bool = True) -> ocp.CheckpointManager:
    """A manager that writes: the trainer's and an export's.  On opening it removes the temporary
    folders of a save that was killed, so only a writer of that folder may open one."""
    opts = ocp.CheckpointManagerOptions(max_to_keep=keep, create=create, enable_async_checkpointing=False,
                                        cleanup_tmp_directories=True)
    return ocp.CheckpointManager(os.path.abspath(directory), options=opts)


@contextlib.contextmanager
def _reader(directory: str):
    """A read-only manager, closed on leaving: it creates, deletes and cleans up nothing, so reading
    a run while it trains (eval, the orient tool, an export) cannot remove a save in progress."""
    opts = ocp.CheckpointManagerOptions(create=False, read_only=True, cleanup_tmp_directories=False,
                                        enable_async_checkpointing=False, save_interval_steps=0)
    with quiet_orbax():  # it warns that the folder is read-only: what was asked for
        mngr = ocp.CheckpointManager(os.path.abspath(directory), options=opts)
    try:
        yield mngr
    finally:
        mngr.close()


@contextlib.contextmanager
def quiet_orbax():
    """Orbax's notices (absl warnings that restate the options it was given) held back while
    inside: the default paths of ``train``, ``eval`` and ``orient`` print none.  Errors still show."""
    log = logging.getLogger("absl")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(level)


def _tree(state: TrainState) -> dict:
    return {"params": state.params, "opt_state": state.opt_state, "step": state.step,
            "key": jax.random.key_data(state.key) if jax.dtypes.issubdtype(state.key.dtype, jax.dtypes.prng_key)
            else state.key}


class Checkpointer:
    def __init__(self, workdir: str, keep: int = 2):
        self.latest = _manager(os.path.join(workdir, "checkpoints"), keep)
        self.best = _manager(os.path.join(workdir, "best"), 1)

    def save(self, state: TrainState, config: dict, best: bool = False, metrics: dict | None = None) -> None:
        step = int(state.step)
        args = ocp.args.Composite(state=ocp.args.StandardSave(_tree(state)),
                                  meta=ocp.args.JsonSave({"config": config, "step": step, "metrics": metrics or {}}))
        mngr = self.best if best else self.latest
        if step in mngr.all_steps():
            return
        if best:
            for s in mngr.all_steps():  # keep exactly one best save
                mngr.delete(s)
        mngr.save(step, args=args)
        mngr.wait_until_finished()

    def latest_step(self):
        return self.latest.latest_step()

    def close(self):
        self.latest.close()
        self.best.close()


def export_model(ckpt_dir: str, out_dir: str, extra_meta: dict | None = None) -> str:
    """Write the parameters of the latest save in ``ckpt_dir`` to ``out_dir`` as a model to ship:
    no optimiser state (a third of the size), the config and metrics kept, ``params_only`` set.
    Written to a temporary folder beside ``out_dir`` and renamed, so a killed export leaves the
    previous model whole.  ``out_dir`` also gets ``config.json``.  Returns ``out_dir``."""
    meta = read_meta(ckpt_dir)
    with _reader(ckpt_dir) as src:
        step = src.latest_step()
        raw = src.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore()))["state"]
    return _write_model(raw["params"], raw["step"], {**meta, **(extra_meta or {})}, out_dir)


MEMBER_KEYS = ("encoder", "fc", "pool", "norm", "sparse_grad", "local_scales", "edge", "edge_k")  # what model.members holds of each


def same_prediction_settings(a: dict, b: dict) -> bool:
    """Whether direction classifiers of configs ``a`` and ``b`` can be averaged: the same grid and
    symmetrisation, and the same environment but for the points they see (training-only settings,
    such as the target width or the augmentation, may differ)."""
    keys = ("symmetrize",)
    return (a["model"].get("directions") == b["model"].get("directions")
            and all(a["direction"].get(k) == b["direction"].get(k) for k in keys)
            and {**a["env"], "n_points": 0} == {**b["env"], "n_points": 0})


def export_ensemble(model_dirs: list[str], out_dir: str, extra_meta: dict | None = None) -> str:
    """Ship direction classifiers (``model.kind = "direction"``, exported models or runs) as one
    model: ``networks.DirectionEnsemble``, their distributions averaged.  Its config is that of the
    member that sees the most points, with ``model.members`` listing each member's layers and
    points and ``env.n_points`` their maximum; its parameters are the members' (``ensemble_params``).
    The members must score the same grid with the same settings (``same_prediction_settings``); a
    clear error names the one that does not.  Written like ``export_model`` (a temporary folder, renamed)."""
    from .networks import ensemble_params

    loaded = [(c, tr.network, tr.env_params, p, d) for c, tr, p, d in (load(m) for m in model_dirs)]
    if len(loaded) < 2:
        raise CheckpointError("an ensemble needs two models or more")
    base = loaded[0][0]
    for c, _, _, _, d in loaded:
        if c["model"]["kind"] != "direction" or c["model"].get("members"):
            raise CheckpointError(f"{d}: an ensemble member must be one direction classifier "
                                  f"(model.kind={c['model']['kind']!r})")
        if not same_prediction_settings(c, base):
            raise CheckpointError(f"{d}: its grid, symmetrisation or environment settings differ from {loaded[0][4]}'s")
    big = max(loaded, key=lambda m: int(m[0]["env"]["n_points"]))[0]
    members = [{**{k: c["model"][k] for k in MEMBER_KEYS if k in c["model"]}, "n_points": int(c["env"]["n_points"])}
               for c, *_ in loaded]
    config = {**big, "name": "+".join(c["name"] for c, *_ in loaded),
              "model": {**big["model"], "members": members},
              "data": {**big["data"], "mixture": _union_of_mixtures([c["data"] for c, *_ in loaded])}}
    meta = {"config": config, "step": 0, "metrics": {}, "members": [os.path.relpath(d) for *_, d in loaded],
            **(extra_meta or {})}
    params = ensemble_params([p for _, _, _, p, _ in loaded])
    return _write_model(params, np.zeros((), np.int32), meta, out_dir)


def _union_of_mixtures(datas: list[dict]) -> list[dict]:
    """The sources an ensemble's members trained on, each once (by its mixture label,
    ``data.sources.mixture_entries``; in the members' order, the first member's entry kept): what
    the ensemble as a whole has seen, so that every report's "trained on" names them all.  A member
    without a mixture trained on its ``data.source``."""
    from .data.sources import mixture_entries

    out, seen = [], set()
    for d in datas:
        raw = d.get("mixture") or [{"source": d["source"], "scan": d.get("scan", "complete")}]
        for item, entry in zip(raw, mixture_entries(d)):
            if entry["label"] not in seen:
                seen.add(entry["label"])
                out.append(dict(item))
    return out


def _write_model(params, step, meta: dict, out_dir: str) -> str:
    """``params`` (and the update count ``step``) as a params-only model in ``out_dir``, with its
    ``config.json``; through a temporary folder beside it, renamed."""
    import json
    import shutil
    import tempfile

    out_dir = os.path.abspath(out_dir)
    parent = os.path.dirname(out_dir)
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(dir=parent, prefix="." + os.path.basename(out_dir) + ".")
    try:
        mngr = _manager(tmp, None)
        meta = {**meta, "params_only": True}
        mngr.save(int(meta["step"]), args=ocp.args.Composite(
            state=ocp.args.StandardSave({"params": params, "step": step}),
            meta=ocp.args.JsonSave(meta)))
        mngr.wait_until_finished()
        mngr.close()
        with open(os.path.join(tmp, "config.json"), "w") as f:
            json.dump(meta["config"], f, sort_keys=True, indent=1)
        old = out_dir + ".old"
        if os.path.exists(out_dir):
            os.replace(out_dir, old)
        os.replace(tmp, out_dir)
        shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_dir


def restore_params(ckpt_dir: str, template: TrainState, step: int | None = None):
    """The parameters alone, from a full save (``restore``) or an exported model (``export_model``)."""
    meta = read_meta(ckpt_dir, step)
    if not meta.get("params_only"):
        return restore(ckpt_dir, template, step)[0].params
    with _reader(ckpt_dir) as mngr:
        step = mngr.latest_step() if step is None else step
        tree = {"params": template.params, "step": template.step}
        abstract = jax.tree_util.tree_map(ocp.utils.to_shape_dtype_struct, tree)
        try:
            out = mngr.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract)))
        except Exception as e:
            raise CheckpointError(f"{ckpt_dir}: model {step} is missing, corrupt or of another shape "
                                  f"({type(e).__name__}: {e})") from e
    return out["state"]["params"]


def load(path: str, which: str = "best", step: int | None = None):
    """``(config, trainer, params, folder)``: the model at ``path`` (a run directory or a
    checkpoint folder, ``find_checkpoint_dir``), its saved config with today's defaults filled in,
    the trainer that config builds (``a2c.make_trainer``: its network and environment) and the
    parameters of its latest save, or of update ``step``."""
    from .a2c import make_trainer
    from .config import with_defaults

    d = find_checkpoint_dir(path, which)
    config = with_defaults(read_meta(d, step)["config"])
    tr = make_trainer(config)
    template = jax.eval_shape(tr.init, jax.random.PRNGKey(0))
    template = jax.tree_util.tree_map(lambda s: jax.numpy.zeros(s.shape, s.dtype), template)
    return config, tr, restore_params(d, template, step), d


def find_checkpoint_dir(path: str, which: str = "best") -> str:
    """Accept a workdir (uses ``best/`` or ``checkpoints/``) or a checkpoint folder itself."""
    if not os.path.isdir(path):
        raise CheckpointError(f"{path}: no such checkpoint directory")
    for sub in ([which, "checkpoints", "best"] if which == "best" else ["checkpoints", "best"]):
        d = os.path.join(path, sub)
        if os.path.isdir(d) and _latest_step(d) is not None:
            return d
    if _latest_step(path) is not None:
        return path
    raise CheckpointError(f"{path}: holds no checkpoint (expected best/ or checkpoints/ with a saved step)")


def _latest_step(ckpt_dir: str) -> int | None:
    with _reader(ckpt_dir) as mngr:
        return mngr.latest_step()


def saved_steps(ckpt_dir: str) -> list[int]:
    """The steps saved in a checkpoint folder (``checkpoints/`` or ``best/`` of a run), in order."""
    if not os.path.isdir(ckpt_dir):
        raise CheckpointError(f"{ckpt_dir}: no such checkpoint directory")
    with _reader(ckpt_dir) as mngr:
        return sorted(int(s) for s in mngr.all_steps())


def read_meta(ckpt_dir: str, step: int | None = None) -> dict:
    with _reader(ckpt_dir) as mngr:
        step = mngr.latest_step() if step is None else step
        if step is None:
            raise CheckpointError(f"{ckpt_dir}: holds no checkpoint")
        try:
            return mngr.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))["meta"]
        except Exception as e:
            raise CheckpointError(f"{ckpt_dir}: checkpoint {step} is unreadable ({type(e).__name__}: {e})") from e


def restore(ckpt_dir: str, template: TrainState, step: int | None = None) -> tuple[TrainState, dict]:
    """Restore into the structure of ``template``.  Raises ``CheckpointError`` naming the folder."""
    with _reader(ckpt_dir) as mngr:
        step = mngr.latest_step() if step is None else step
        if step is None:
            raise CheckpointError(f"{ckpt_dir}: holds no checkpoint")
        abstract = jax.tree_util.tree_map(ocp.utils.to_shape_dtype_struct, _tree(template))
        try:
            out = mngr.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract),
                                                             meta=ocp.args.JsonRestore()))
        except Exception as e:
            raise CheckpointError(f"{ckpt_dir}: checkpoint {step} is missing or corrupt ({type(e).__name__}: {e})") from e
    t = out["state"]
    key = np.asarray(t["key"])
    state = TrainState(t["params"], t["opt_state"], t["step"], jax.numpy.asarray(key, template.key.dtype))
    return state, out["meta"]
