"""Time to accuracy: validation accuracy within 15° and within 5° against wall-clock seconds.

    python experiments/time_to_accuracy.py [--configs quick ...] [--minutes M] [--quick]
           [--workdir runs/time_to_accuracy] [--out results/time_to_accuracy] [--plot-only] [-o KEY=VALUE ...]
           [--also-val sh3d:val ...] [--val-repeats 4]

Trains each config in turn on this machine (``python -m upright_jax.train``, one run at a time, in
``WORKDIR/<config>``), then reads each run's ``metrics.jsonl``: its ``wall_s`` is the training wall
time from the first update (data loading and start-up are not counted; the first update's compile
and the validation runs are), and ``val_acc15``/``val_acc5`` are on the config's validation split
(the procedural one for ``quick``).  Prints, and writes to ``OUT.md`` and
``OUT.json``, the time each run first reaches 0.80 and 0.90 within 15°, with its best and last
validation accuracy; plots both curves to ``OUT.png``.

``--also-val SOURCE:SPLIT ...`` (default ``sh3d:val``, the Sweet Home 3D validation split, which
the default config does not train on; the table says whether a run's training sources hold it): every run keeps a checkpoint at each of its validations
(``checkpoint.every`` = ``eval.every``, all kept), and after training each one is evaluated on those
sets, hemisphere rotations, each cloud ``--val-repeats`` times under other rotations, beside doing
nothing and the oracle on the same samples.  The scoring is after training, outside its wall time;
``quick`` already saves at every validation, so for it the saves are the same too
(a config that saves less often gets one save per validation more).  ``--also-val`` with no set turns it off.

``--minutes M`` gives every run the same time limit (``train.time_limit_minutes``; default: each
config's own, 29 min for ``quick``).  (``quick_a2c``, A2C without the warm start, was retired on
2026-12-20: ``results/archive/quick_a2c.txt``, ``results/time_to_accuracy.md``.)  ``--quick``
is a short check: 3 minutes a run and a validation every 50 updates, written to
``OUT_quick.*``.  ``-o`` overrides apply to every config.  ``--plot-only`` reads existing workdirs
without training.  The load average is recorded: numbers taken while other jobs share the CPU
are slower.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import subprocess
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [REPO, os.path.dirname(os.path.abspath(__file__))]

from upright_jax.config import ConfigError, load_config, save_json_atomic  # noqa: E402
from upright_jax.train import check_workdir, read_metrics  # noqa: E402

THRESHOLDS = (0.80, 0.90)  # within 15°
KEEP_ALL = 100_000  # checkpoint.keep that keeps every save of a run
QUICK = {"minutes": 3.0, "overrides": ["eval.every=50"]}
#: ``--smoke``: configs/tiny.py for 2 updates, a validation and a checkpoint at each
SMOKE = {"configs": ["tiny"], "overrides": ["train.num_updates=2", "eval.every=1", "checkpoint.every=1"]}


def first_time(curve: list[dict], key: str, level: float):
    """The wall seconds of the first validation at or above ``level``, or None."""
    return next((r["wall_s"] for r in curve if r[key] >= level), None)


def reach_and_best(curve: list[dict]) -> dict:
    """The times a curve first reaches each threshold within 15°, and its best point (by 15° + 5°)."""
    return {"reach15": {f"{t:.2f}": first_time(curve, "val_acc15", t) for t in THRESHOLDS},
            "best": max(curve, key=lambda r: (r["val_acc15"] + r["val_acc5"], -r["wall_s"]))}


def also_val_curves(workdir: str, rows: list[dict], sets: list[str], repeats: int, seed: int = 12345) -> dict:
    """``{SOURCE:SPLIT: {"n", "curve", "reach15", "best"}}``: every checkpoint kept in
    ``workdir/checkpoints`` evaluated on each set (the run's own environment and first-guess rule,
    ``eval.make_batch_eval``; each cloud ``repeats`` times, each under its own rotation), placed at
    the wall time of the metrics row of its update.  ``identity`` and ``oracle``: doing nothing and
    the greedy oracle on the same samples (the same at every checkpoint)."""
    import numpy as np

    from upright_jax.checkpoint import saved_steps
    from upright_jax.data.sources import get_dataset, mixture_entries, named_source
    from upright_jax.eval import evaluate_errors, load_model, make_batch_eval, summarize
    from upright_jax.models import from_config

    ckdir = os.path.join(workdir, "checkpoints")
    wall = {r["update"]: r["wall_s"] for r in rows}
    steps = [s for s in saved_steps(ckdir) if s in wall]
    if not steps:
        raise SystemExit(f"error: {ckdir} holds no checkpoint at a logged update; train with "
                         f"checkpoint.every = eval.every and checkpoint.keep={KEEP_ALL}")
    config, network, env_params, params, _ = load_model(ckdir, step=steps[0])
    run = make_batch_eval(from_config(config, network, env_params))
    data = {}
    for item in sets:
        source, _, split = item.partition(":")
        ds = get_dataset(named_source(config["data"], source), progress=False).select_split(split or "val")
        data[item] = (np.tile(ds.points, (repeats, 1, 1)), np.tile(ds.up, (repeats, 1)))
    sources = [e["source"] for e in mixture_entries(config["data"])]
    out = {item: {"n": len(pts), "curve": [], "trained_on_source": item.partition(":")[0] in sources}
           for item, (pts, _) in data.items()}
    for step in steps:
        if step != steps[0]:
            params = load_model(ckdir, step=step)[3]
        for item, (pts, up) in data.items():
            err = evaluate_errors(run, params, pts, up, seed=seed, batch=min(64, len(pts)))
            s = summarize(err["agent"])
            out[item]["curve"].append({"update": step, "wall_s": wall[step], "val_acc15": s["acc15"],
                                       "val_acc5": s["acc5"]})
            if "identity" not in out[item]:
                out[item].update(identity=summarize(err["identity"]), oracle=summarize(err["oracle"]))
        print(f"{os.path.basename(workdir)} update {step}: " + ", ".join(
            f"{k} {v['curve'][-1]['val_acc15']:.3f}" for k, v in out.items()), flush=True)
    for v in out.values():
        v.update(reach_and_best(v["curve"]))
    return out


def summarize_run(name: str, workdir: str, overrides: list[str], process_s: float | None,
                  also_val: list[str] = (), repeats: int = 4) -> dict:
    rows = read_metrics(os.path.join(workdir, "metrics.jsonl"))
    curve = [{k: r[k] for k in ("update", "env_steps", "wall_s", "val_acc15", "val_acc5")}
             for r in rows if "val_acc15" in r]
    if not curve:
        raise SystemExit(f"error: {workdir}/metrics.jsonl holds no validation row; was the run cut short?")
    extra = also_val_curves(workdir, rows, list(also_val), repeats) if also_val else {}
    return {"config": name, "workdir": workdir, "overrides": overrides, "curve": curve, **reach_and_best(curve),
            "last": curve[-1], "updates": rows[-1]["update"], "wall_s": rows[-1]["wall_s"],
            "devices": rows[-1].get("devices", 1), "process_s": process_s, "also_val": extra}


def train_one(name: str, workdir: str, overrides: list[str]) -> float:
    """Train ``name`` in ``workdir`` in a fresh process; returns the process's wall seconds."""
    config = load_config(name, overrides)
    if os.path.exists(os.path.join(workdir, "config.json")):
        check_workdir(workdir, config, resume=True)  # a RunError if it holds another run
        raise SystemExit(f"error: {workdir} already holds this run; pass --plot-only to use it, or choose "
                         f"another --workdir")
    cmd = [sys.executable, "-m", "upright_jax.train", "--config", name, "--workdir", workdir, "--no-progress"]
    cmd += [a for o in overrides for a in ("-o", o)]
    print("$", " ".join(cmd), flush=True)
    t0 = time.time()
    subprocess.run(cmd, cwd=REPO, check=True)
    return time.time() - t0


def fmt_s(s) -> str:
    return "not reached" if s is None else f"{s:.0f} s ({s / 60:.1f} min)"


def write_markdown(path: str, report: dict) -> str:
    lines = [f"# Time to accuracy ({report['date']})", "",
             f"{report['machine']}; load average {report['load_before']} before, {report['load_after']} after "
             f"(1/5/15 min). Training wall time from the first update (data loading and start-up not counted; the "
             f"first compile and the validation runs are); validation accuracy on each config's validation split, "
             f"hemisphere rotations, as `train` logs it."
             + (" **Short runs (`--quick`)**: not the full configs." if report["quick"] else ""), "",
             "| config | devices | updates (last logged) | wall | ≥ 0.80 within 15° | ≥ 0.90 within 15° | best 15° / 5° (at) "
             "| last 15° / 5° |", "|---|---|---|---|---|---|---|---|"]
    for r in report["runs"]:
        b, last = r["best"], r["last"]
        lines.append(f"| `{r['config']}` | {r['devices']} | {r['updates']} | {r['wall_s']:.0f} s | "
                     f"{fmt_s(r['reach15']['0.80'])} | {fmt_s(r['reach15']['0.90'])} | "
                     f"{b['val_acc15']:.3f} / {b['val_acc5']:.3f} ({b['wall_s']:.0f} s) | "
                     f"{last['val_acc15']:.3f} / {last['val_acc5']:.3f} |")
    sets = [k for r in report["runs"] for k in r.get("also_val", {})]
    for item in dict.fromkeys(sets):
        lines += ["", f"On `{item}` (each checkpoint kept at a validation, evaluated after training, "
                      f"{report['val_repeats']} rotations a cloud, hemisphere):", "",
                  "| config | trained on this source | n | ≥ 0.80 within 15° | ≥ 0.90 within 15° | best 15° / 5° (at) "
                  "| last 15° / 5° | do nothing 15° / 5° | oracle 15° / 5° |", "|---|---|---|---|---|---|---|---|---|"]
        for r in report["runs"]:
            v = r.get("also_val", {}).get(item)
            if not v:
                continue
            b, last, i, o = v["best"], v["curve"][-1], v["identity"], v["oracle"]
            lines.append(f"| `{r['config']}` | {'yes (its other splits)' if v['trained_on_source'] else 'no'} | {v['n']} | {fmt_s(v['reach15']['0.80'])} | {fmt_s(v['reach15']['0.90'])} | "
                         f"{b['val_acc15']:.3f} / {b['val_acc5']:.3f} ({b['wall_s']:.0f} s) | "
                         f"{last['val_acc15']:.3f} / {last['val_acc5']:.3f} | {i['acc15']:.3f} / {i['acc5']:.3f} | "
                         f"{o['acc15']:.3f} / {o['acc5']:.3f} |")
    lines += ["", f"![time to accuracy]({os.path.basename(report['plot'])})", ""]
    text = "\n".join(lines)
    with open(path, "w") as f:
        f.write(text)
    return text


def plot(runs: list[dict], path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True)
    for k, (ax, key, deg) in enumerate(zip(axes, ("val_acc15", "val_acc5"), (15, 5))):
        for i, r in enumerate(runs):
            x = [p["wall_s"] / 60 for p in r["curve"]]
            ax.plot(x, [p[key] for p in r["curve"]], "o-", ms=3, color=f"C{i}", label=f"{r['config']} (own val)")
            for j, (item, v) in enumerate(r.get("also_val", {}).items()):
                ax.plot([p["wall_s"] / 60 for p in v["curve"]], [p[key] for p in v["curve"]], marker="s^vD"[j % 4],
                        ls="--", ms=3, color=f"C{i}", alpha=0.7, label=f"{r['config']} on {item}")
        if deg == 15:
            for t in THRESHOLDS:
                ax.axhline(t, color="k", ls=":", lw=0.8)
        ax.set_xlabel("training wall time (min)")
        ax.set_ylabel(f"validation accuracy within {deg}°")
        ax.set_ylim(0, 1.02)
        ax.set_xlim(left=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--configs", nargs="+", default=["quick"])
    ap.add_argument("--minutes", type=float, default=None, help="time limit of every run (default: each config's own)")
    ap.add_argument("--quick", action="store_true",
                    help=f"short runs ({QUICK['minutes']:.0f} min each, {' '.join(QUICK['overrides'])})")
    ap.add_argument("--workdir", default=os.path.join("runs", "time_to_accuracy"),
                    help="runs go to WORKDIR/<config> (default %(default)s)")
    ap.add_argument("--out", default=os.path.join("results", "time_to_accuracy"),
                    help="writes OUT.md, OUT.json, OUT.png (with --quick: OUT_quick.*)")
    ap.add_argument("--plot-only", action="store_true", help="read the runs already in --workdir, train nothing")
    ap.add_argument("-o", "--override", action="append", default=[], metavar="KEY=VALUE",
                    help="a config override for every run (repeatable)")
    ap.add_argument("--also-val", nargs="*", default=["sh3d:val"], metavar="SOURCE:SPLIT",
                    help="also validate every kept checkpoint on these sets after training (default %(default)s; "
                         "none: off)")
    ap.add_argument("--val-repeats", type=int, default=4, help="rotations a cloud on --also-val sets (default 4)")
    import paper_common as C

    ap.add_argument("--smoke", action="store_true",
                    help=C.SMOKE_HELP + f"; {' '.join(SMOKE['configs'])} with {' '.join(SMOKE['overrides'])}, "
                         "--also-val on the tiny library, runs and results in the temporary folder")
    args = ap.parse_args(argv)

    overrides = list(args.override)
    if args.smoke:
        if args.configs == ap.get_default("configs"):
            args.configs = SMOKE["configs"]
        overrides = SMOKE["overrides"] + overrides
        if args.also_val == ap.get_default("also_val"):
            args.also_val = [f"{C.smoke_data()}:all"]
        args.val_repeats = 1
        if args.out == ap.get_default("out") or args.workdir == ap.get_default("workdir"):
            tmp = C.smoke_out("time_to_accuracy")
            args.out = os.path.join(tmp, "time_to_accuracy") if args.out == ap.get_default("out") else args.out
            args.workdir = os.path.join(tmp, "runs") if args.workdir == ap.get_default("workdir") else args.workdir
    minutes = args.minutes
    out = args.out
    if args.quick:
        overrides = QUICK["overrides"] + overrides
        minutes = QUICK["minutes"] if minutes is None else minutes
        out += "_quick"
    if minutes is not None:
        overrides.append(f"train.time_limit_minutes={minutes}")
    per_run = {}
    try:
        for name in args.configs:
            config = load_config(name, overrides)  # every config and override checked before the first run
            # a checkpoint at every validation, all kept, for the --also-val curves
            keep = [f"checkpoint.every={config['eval']['every']}", f"checkpoint.keep={KEEP_ALL}"] if args.also_val else []
            per_run[name] = overrides + keep
            load_config(name, per_run[name])
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    load_before = [round(x, 2) for x in os.getloadavg()]
    runs = []
    for name in args.configs:
        wd = os.path.join(args.workdir, name)
        process_s = None if args.plot_only else train_one(name, wd, per_run[name])
        runs.append(summarize_run(name, wd, per_run[name], process_s, args.also_val, args.val_repeats))
    import jax

    machine = (f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, jax {jax.__version__} "
               f"on {jax.devices()[0].platform}")
    report = {"date": str(datetime.date.today()), "machine": machine, "quick": args.quick, "minutes": minutes,
              "load_before": load_before, "load_after": [round(x, 2) for x in os.getloadavg()],
              "thresholds15": list(THRESHOLDS), "plot": out + ".png", "val_repeats": args.val_repeats, "runs": runs}
    plot(runs, out + ".png", f"time to accuracy, {report['date']}, {machine}")
    save_json_atomic(report, out + ".json")
    print(write_markdown(out + ".md", report))
    for r in runs:
        print(f"{r['config']}: 0.80 within 15°: {fmt_s(r['reach15']['0.80'])}; "
              f"0.90: {fmt_s(r['reach15']['0.90'])}")
    print(f"wrote {out}.md, {out}.json, {out}.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
