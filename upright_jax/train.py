"""Train an UprightRL agent (or the BaseNet baseline).

    python -m upright_jax.train --config configs/quick.py --workdir runs/quick [--resume] [-o key=value ...]
        [--devices N] [--coordinator HOST:PORT --num-processes N --process-id I | --distributed]

``--devices N`` (``train.devices``) trains data-parallel on N devices, and the multi-host flags
run one process of a ``jax.distributed`` run (``upright_jax/parallel.py``).  The workdir receives
``config.json``, ``metrics.jsonl``, ``learning_curve.png``, ``checkpoints/`` (every
``checkpoint.every`` updates) and ``best/`` (best validation accuracy).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import jax
import numpy as np

from . import parallel
from .config import ConfigError, fingerprint, load_config, memo, save_json_atomic, to_json, with_defaults
from .data.dataset import DatasetError, atomic_write
from .data.sources import check_disjoint, load_mixture, make_pool

# .checkpoint and .eval are imported where they are used: importing them creates JAX arrays (env.Z),
# and a multi-host run must start jax.distributed before that (main).


class RunError(RuntimeError):
    pass


def check_workdir(workdir: str, config: dict, resume: bool) -> None:
    path = os.path.join(workdir, "config.json")
    if not os.path.exists(path):
        if resume and os.path.isdir(workdir) and os.listdir(workdir):
            raise RunError(f"{workdir}: --resume given but the folder holds no run (no config.json)")
        return
    try:
        with open(path) as f:
            old = with_defaults(json.load(f))
    except (OSError, json.JSONDecodeError, ConfigError) as e:
        raise RunError(f"{path}: unreadable ({e}); choose another --workdir") from e
    same = fingerprint(old) == fingerprint(config)
    if not resume:
        what = "this run" if same else f"a different run ({old.get('name')!r}, fingerprint {fingerprint(old)})"
        raise RunError(f"{workdir}: already holds {what}; pass --resume to continue it or choose another --workdir")
    if not same:
        raise RunError(f"{workdir}: holds a run with a different config (fingerprint {fingerprint(old)} vs "
                       f"{fingerprint(config)}); --resume needs the same config")


def read_metrics(path: str) -> list[dict]:
    rows = []
    if os.path.exists(path):
        with open(path) as f:
            for line in f:
                try:
                    rows.append(json.loads(line))
                except json.JSONDecodeError:  # a line cut short by a kill
                    pass
    return rows


def write_metrics(path: str, rows: list[dict]) -> None:
    def _w(tmp):
        with open(tmp, "w") as f:
            for r in rows:
                f.write(json.dumps(r) + "\n")

    atomic_write(path, _w)


def plot_curve(rows: list[dict], path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = [r for r in rows if "train_acc15" in r]
    va = [r for r in rows if "val_acc15" in r]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    ax = axes[0]
    if tr:
        x = np.array([r["env_steps"] for r in tr])
        y = np.array([r["train_acc15"] for r in tr])
        k = max(1, len(y) // 50)
        ys = np.convolve(y, np.ones(k) / k, mode="valid")
        ax.plot(x[k - 1:], ys, label="train episodes ≤15° (sampled actions)", color="0.6")
    for key, c in (("val_acc15", "C0"), ("val_acc10", "C1"), ("val_acc5", "C2")):
        if va:
            ax.plot([r["env_steps"] for r in va], [r[key] for r in va], "o-", color=c, ms=3,
                    label=f"val {key[4:]}° (argmax)")
    if va:
        ax.axhline(va[-1]["val_identity_acc15"], color="k", ls=":", label="do nothing ≤15°")
        ax.axhline(va[-1]["val_oracle_acc15"], color="k", ls="--", label="oracle ≤15°")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("accuracy")
    ax.set_ylim(0, 1.02)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="lower right")
    ax.set_title(title, fontsize=9)
    ax = axes[1]
    if tr and "reward" in tr[0]:
        ax.plot([r["env_steps"] for r in tr], [r["reward"] for r in tr], color="C3", lw=0.8, label="mean reward")
        ax2 = ax.twinx()
        ag = [r for r in rows if "oracle_agree" in r]
        ax2.plot([r["env_steps"] for r in ag], [r["oracle_agree"] for r in ag], color="C4", lw=0.8,
                 label="argmax = oracle")
        ax2.set_ylim(0, 1)
        ax2.legend(fontsize=7, loc="lower right")
    ax.set_xlabel("environment steps")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"), suffix=".png")
    plt.close(fig)


_VAL_RUNS: dict = {}  # (id of a cached Trainer, coarse, the model's settings) → (that Trainer, its validation function)


def init_params(path: str, template):
    """The network parameters of the model or run at ``path`` (``train.init_from``), read with that
    model's own config (so its optimiser may differ), checked against the tree and shapes of
    ``template`` (a TrainState): a fine-tuning start.  The points per cloud may differ, as pooling
    makes a PointNet independent of their number; the layers may not.  ``path#k`` starts from member
    ``k`` of an ensemble (``assets/models/orient#1``: the shipped ensemble's second classifier)."""
    from .checkpoint import CheckpointError
    from .eval import load_model

    try:
        params = load_model(path)[3]  # path#k: member k of an ensemble
    except CheckpointError as e:
        raise RunError(f"train.init_from={path}: {e}") from None
    want = jax.tree_util.tree_map(lambda a: (a.shape, a.dtype), template.params)
    got = jax.tree_util.tree_map(lambda a: (a.shape, a.dtype), params)
    if jax.tree_util.tree_structure(want) != jax.tree_util.tree_structure(got) or want != got:
        raise RunError(f"train.init_from={path}: its network differs from this config's (layers or their shapes)")
    return params


def train(config: dict, workdir: str, resume: bool = False, progress: bool = True) -> dict:
    """Run (or continue) training.  Returns the last validation summary.

    ``train.devices`` > 1 (0: all) trains data-parallel (``parallel.make_steps``); in a multi-host
    run every process calls this, and process 0 alone validates and writes metrics and plots."""
    from .checkpoint import Checkpointer, restore
    from .eval import evaluate_errors, make_batch_eval, summarize
    from .models import from_config

    primary = parallel.is_primary()
    progress = progress and primary
    n_dev = parallel.resolve_devices(config["train"].get("devices", 1))
    entries, parts = load_mixture(config["data"], progress=progress)
    check_disjoint(parts)
    train_pool = make_pool(entries, parts, "train")
    val_pool = make_pool(entries, parts, "val")
    if config["eval"]["val_sources"]:
        val_pool = val_pool.select(config["eval"]["val_sources"])
    train_ds, val_ds = train_pool.dataset, val_pool.dataset
    ds = train_ds
    if len(train_ds) == 0:
        raise DatasetError(f"{ds.source}: the train split is empty")
    if len(val_ds) == 0:
        val_ds = train_ds
    if len(entries) > 1 and progress:
        for k, e in enumerate(entries):
            print(f"source {e['label']}: weight {train_pool.source_weights[k]:.3f}, "
                  f"{int((train_pool.source_index == k).sum())} train / {int((val_pool.source_index == k).sum())} val clouds")
    if ds.prerotated and config["env"]["rotations"] != "none":
        if primary:
            print(f"note: {ds.source} holds prerotated clouds; training on them as they are (rotations=none)")
        config = {**config, "env": {**config["env"], "rotations": "none"}}
    check_workdir(workdir, config, resume)
    parallel.sync("train: workdir checked")  # before process 0 writes into it
    if primary:
        os.makedirs(workdir, exist_ok=True)
        save_json_atomic(config, os.path.join(workdir, "config.json"))

    tc = config["train"]
    steps = parallel.make_steps(config, n_dev)
    trainer, update, pretrain = steps.trainer, steps.update, steps.pretrain
    network, env_params = trainer.network, trainer.env_params
    state = steps.init(jax.random.PRNGKey(config["seed"]))
    ckpt = Checkpointer(workdir, keep=config["checkpoint"]["keep"])
    try:  # the managers close (and finish a save in flight) however the run ends
        metrics_path = os.path.join(workdir, "metrics.jsonl")
        rows: list[dict] = []
        best = -1.0
        resuming = resume and ckpt.latest_step() is not None
        if tc.get("init_from") and not resuming:
            state = state._replace(params=steps.place(init_params(tc["init_from"], steps.local(state))))
            if primary:
                print(f"parameters from {tc['init_from']} (train.init_from); a fresh optimiser and schedule")
        if resuming:
            # a save of any device count: replicated state is saved once, restored onto these devices
            state = steps.place(restore(os.path.join(workdir, "checkpoints"), state)[0])
            rows = [r for r in read_metrics(metrics_path) if r["update"] <= int(state.step)]
            best = max([r["val_acc15"] + r["val_acc5"] for r in rows if "val_acc15" in r], default=-1.0)
            if primary:
                print(f"resumed {workdir} at update {int(state.step)}" + (f" on {n_dev} devices" if n_dev > 1 else ""))
        parallel.sync("train: metrics read")
        if primary:
            write_metrics(metrics_path, rows)

        points, up = steps.place((train_ds.points, train_ds.up))
        weights = steps.place(train_pool.weights) if len(entries) > 1 else None
        n_val = min(config["eval"]["n_val"], len(val_ds))
        vsel = np.linspace(0, len(val_ds) - 1, n_val).astype(int)
        val_model = from_config(config, network, env_params)
        val_key = (id(trainer), val_model.coarse, json.dumps(val_model.settings, sort_keys=True))
        # the same (cached) trainer validates with the same compiled function
        val_run = memo(_VAL_RUNS, val_key, lambda: (trainer, make_batch_eval(val_model)))[1]

        def steps_per_update(step):  # environment steps (network passes on a cloud) per update
            if config["model"]["kind"] in ("basenet", "direction"):
                return tc["num_envs"]
            if step < trainer.pretrain_updates:
                return config["oracle"]["pretrain_batch"]
            return tc["num_envs"] * env_params.t_max

        def env_steps(step):
            pre = min(step, trainer.pretrain_updates)
            return pre * steps_per_update(0) + (step - pre) * steps_per_update(step)

        def validate():  # on process 0's first device; every process gets its figures
            if primary:
                err = evaluate_errors(val_run, steps.local(state.params), val_ds.points[vsel], val_ds.up[vsel],
                                      seed=12345, batch=min(config["eval"]["batch"], n_val))
                s, i, o = summarize(err["agent"]), summarize(err["identity"]), summarize(err["oracle"])
                out = {"val_acc15": s["acc15"], "val_acc10": s["acc10"], "val_acc5": s["acc5"],
                       "val_err_deg": s["mean_err_deg"], "val_identity_acc15": i["acc15"],
                       "val_oracle_acc15": o["acc15"]}
            else:
                out = dict.fromkeys(("val_acc15", "val_acc10", "val_acc5", "val_err_deg", "val_identity_acc15",
                                     "val_oracle_acc15"), 0.0)
            return parallel.broadcast(out)

        def out_of_time():  # process 0's clock decides, so that all processes stop at the same update
            return bool(parallel.broadcast(limit_s > 0 and time.time() - t0 > limit_s))

        from tqdm import tqdm

        start = int(state.step)
        total = int(tc["num_updates"])
        limit_s = float(tc["time_limit_minutes"]) * 60.0
        bar = tqdm(total=total, initial=start, unit="upd", dynamic_ncols=True, disable=not progress,
                   desc=config["name"])
        t0 = t_log = time.time()
        wall0 = rows[-1]["wall_s"] if rows else 0.0
        last_val: dict = {}
        log_every, eval_every, ckpt_every = config["log"]["every"], config["eval"]["every"], config["checkpoint"]["every"]
        acc_window: list = []
        while int(state.step) < total:
            state, m = (pretrain if int(state.step) < trainer.pretrain_updates else update)(state, points, up, weights)
            step = int(state.step)
            acc_window.append(m)
            bar.update(1)
            if step % log_every == 0 or step == total:
                ms = jax.device_get(acc_window)
                acc_window = []
                keys = sorted(set.intersection(*(set(x) for x in ms)))
                mean = {k: float(np.mean([x[k] for x in ms])) for k in keys}
                now = time.time()
                elapsed = now - t0
                rate = len(ms) / max(now - t_log, 1e-9)  # updates/s over this logging window
                t_log = now
                phase = ("pretrain" if step <= trainer.pretrain_updates else "rollout") if config["model"]["kind"] == "actor_critic" \
                    else "supervised"  # BaseNet and the tilt critic: one phase, no rollouts
                row = {"update": step, "env_steps": env_steps(step), "wall_s": wall0 + elapsed, "phase": phase}
                if n_dev > 1:
                    row["devices"] = n_dev
                if "acc15" in mean:
                    row["train_acc15"] = mean.pop("acc15")
                row.update(mean)
                if step % eval_every == 0 or step == total:
                    last_val = validate()
                    row.update(last_val)
                    score = last_val["val_acc15"] + last_val["val_acc5"]
                    if score > best:
                        best = score
                        ckpt.save(state, config, best=True, metrics=last_val)
                rows.append(row)
                if primary:
                    with open(metrics_path, "a") as f:
                        f.write(json.dumps(row) + "\n")
                if not np.isfinite(mean.get("loss", 0.0)):  # before any save of these parameters
                    kept = ckpt.latest_step()
                    raise RunError(f"{workdir}: the loss is {mean['loss']} at update {step} (the mean over updates "
                                   f"{step - len(ms) + 1}-{step}); training stopped, "
                                   + (f"the last checkpoint (update {kept}) is kept" if kept is not None
                                      else "no checkpoint was saved")
                                   + ". Lower train.lr or look at the data; metrics.jsonl holds the row.")
                post = {"phase": phase, "env_steps/s": f"{rate * steps_per_update(step - 1):.0f}"}
                if "reward" in mean:
                    post["reward"] = f"{mean['reward']:.2f}"
                if "train_acc15" in row:
                    post["acc15"] = f"{row['train_acc15']:.2f}"
                if "oracle_agree" in mean:
                    post["agree"] = f"{mean['oracle_agree']:.2f}"
                if n_dev > 1:
                    post["devices"] = n_dev
                if last_val:
                    post["val15/5"] = f"{last_val['val_acc15']:.2f}/{last_val['val_acc5']:.2f}"
                bar.set_postfix(post)
            if step % ckpt_every == 0 or step == total:
                ckpt.save(state, config)  # every process: orbax writes multi-host saves together
                if primary and step != total:  # at the end the run's last plot below draws the same rows
                    plot_curve(rows, os.path.join(workdir, "learning_curve.png"), f"{config['name']} on {ds.source}")
            if tc.get("stop_at_update") and step >= int(tc["stop_at_update"]):
                if primary:
                    print(f"\nstopped at update {step} (train.stop_at_update)")
                break
            if limit_s and out_of_time():
                if primary:
                    print(f"\ntime limit of {tc['time_limit_minutes']} min reached at update {step}")
                break
        bar.close()
        if not last_val or rows[-1].get("update") != int(state.step):
            last_val = validate()
        ckpt.save(state, config)
        if best < 0:
            ckpt.save(state, config, best=True, metrics=last_val)
    finally:
        ckpt.close()
    if primary:
        plot_curve(rows, os.path.join(workdir, "learning_curve.png"), f"{config['name']} on {ds.source}")
        print(f"done: {int(state.step)} updates in {time.time() - t0:.0f} s"
              + (f" on {n_dev} devices" if n_dev > 1 else "") + f"; last validation {json.dumps(last_val)}")
    return last_val


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m upright_jax.train", description=__doc__.split("\n\n")[0])
    p.add_argument("--config", required=True, help="configs/<name>.py or a config name")
    p.add_argument("--workdir", required=True)
    p.add_argument("--resume", action="store_true", help="continue the run in --workdir")
    p.add_argument("-o", "--override", action="append", default=[], metavar="KEY=VALUE",
                   help="override one config key, e.g. -o train.num_updates=100 (repeatable)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--print-config", action="store_true", help="print the resolved config and exit")
    g = p.add_argument_group("data-parallel and multi-host training (upright_jax/parallel.py)")
    g.add_argument("--devices", type=int, default=None, metavar="N",
                   help="devices to train on, all processes together (train.devices; 0 = all; default: the "
                        "config's, or all in a multi-host run); the batch train.num_envs is split among them")
    g.add_argument("--coordinator", default=os.environ.get(parallel.ENV_COORDINATOR), metavar="HOST:PORT",
                   help=f"address of process 0 of a multi-host run (env {parallel.ENV_COORDINATOR})")
    g.add_argument("--num-processes", type=int, default=None, metavar="N",
                   help=f"processes in the run (env {parallel.ENV_NUM_PROCESSES})")
    g.add_argument("--process-id", type=int, default=None, metavar="I",
                   help=f"this process's index, 0 to N-1 (env {parallel.ENV_PROCESS_ID})")
    g.add_argument("--distributed", action="store_true",
                   help="start jax.distributed and let JAX detect what the flags above do not give (SLURM, "
                        "Open MPI, Kubernetes, Cloud TPU)")
    args = p.parse_args(argv)
    try:
        config = load_config(args.config, args.override)
        if args.devices is not None:
            config["train"]["devices"] = args.devices
        if args.print_config:
            print(to_json(config))
            return 0
        nproc = args.num_processes if args.num_processes is not None else parallel.env_int(parallel.ENV_NUM_PROCESSES)
        pid = args.process_id if args.process_id is not None else parallel.env_int(parallel.ENV_PROCESS_ID)
        multihost = parallel.initialize(args.coordinator, nproc, pid, auto=args.distributed)
    except (ConfigError, parallel.ParallelError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from .checkpoint import CheckpointError  # after jax.distributed (see the imports)

    if multihost and args.devices is None:
        config["train"]["devices"] = 0  # every device of every process
    try:
        train(config, args.workdir, args.resume, progress=not args.no_progress)
    except (ConfigError, RunError, DatasetError, CheckpointError, parallel.ParallelError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ninterrupted; the last checkpoint is kept (continue with --resume)", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
