"""The paper's own recipe, trained: ``configs/paper.py`` (2048 points, PointNet 64-128-1024, LSTM 128,
batch 4, A2C alone, Adam 1e-3) for a wall-time budget on the procedural library, its validation
curve against wall time on the same axes as a ``quick`` run's (read from that run's
``metrics.jsonl``), and its best checkpoint on the test split beside do nothing and the oracle.
This is what a user of the authors' recipe would get on this machine in that time.

    python experiments/paper_recipe.py --quick [--minutes M] [--compare runs/quick/metrics.jsonl]

The run is ``upright_jax.train.train`` into ``runs/paper_recipe[_quick]`` (reused when finished).
Full setting: 120 minutes (validation every 500 updates); ``--quick``: 10 minutes (every 100).
Validation is the trainer's own (256 fixed validation clouds, argmax actions), so the two curves
are measured the same way.  Writes ``results/paper_recipe[_quick].{md,json,png}``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.dirname(HERE), HERE]  # the package and paper_common, without an install

import numpy as np  # noqa: E402

import paper_common as C  # noqa: E402

SIZES = {
    "smoke": (["data.n_shapes=32", "data.stored_points=128", "env.n_points=64", "env.t_max=6", "model.encoder=[16, 32]",
               "model.fc=[32]", "model.lstm=16", "train.num_updates=2", "eval.every=1", "eval.n_val=8", "eval.batch=8",
               "log.every=1", "checkpoint.every=2"], 0.0),
    "quick": (["eval.every=100", "checkpoint.every=500"], 10.0),
    "full": (["eval.every=500", "checkpoint.every=1000"], 120.0),
}


def val_rows(path: str) -> list[dict]:
    """The validation rows of a run's ``metrics.jsonl``, or the ``quick_val`` rows of an earlier
    ``results/paper_recipe*.json`` (the same rows, kept when the run directory is gone)."""
    from upright_jax.train import read_metrics

    if path.endswith(".json"):
        with open(path) as f:
            rows = json.load(f).get("quick_val")
        if not rows:
            raise SystemExit(f"{path}: no quick_val rows to compare with")
        return rows
    return [r for r in read_metrics(path) if "val_acc15" in r]


def at_time(rows: list[dict], seconds: float):
    """The last validation at or before ``seconds`` of wall time, or None."""
    done = [r for r in rows if r["wall_s"] <= seconds]
    return done[-1] if done else None


def plot_curves(paper: list, quick: list, machine: str):
    """Validation within 15° and 5° against wall time: the paper's recipe beside ``quick``."""
    plt = C.pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    for ax, k in zip(axes, ("val_acc15", "val_acc5")):
        for name, rows, c in (("paper recipe (A2C, 2048 points, batch 4)", paper, "C3"),
                              ("quick (oracle-guided, 256 points)", quick, "C0")):
            if rows:
                ax.plot([r["wall_s"] / 60 for r in rows], [r[k] for r in rows], "o-", ms=3, color=c, label=name)
        if paper:
            ax.axhline(paper[-1]["val_identity_acc15"] if k == "val_acc15" else np.nan, color="0.5", ls=":",
                       label="do nothing ≤15°")
            ax.axhline(paper[-1]["val_oracle_acc15"] if k == "val_acc15" else np.nan, color="k", ls="--",
                       label="oracle ≤15°")
        ax.set_xlabel(f"wall time (minutes; {machine})")
        ax.set_title(f"validation within {k[7:]}°", fontsize=9)
        ax.set_ylim(0, 1.02)
    axes[0].set_ylabel("fraction of validation clouds")
    # between the do-nothing line and the curves' plateau, right of where quick's curve ends
    axes[0].legend(fontsize=7, loc="center right", bbox_to_anchor=(1.0, 0.62))
    fig.tight_layout()
    return fig


def replot(json_path: str) -> str:
    """Redraw ``results/paper_recipe*.png`` from its committed JSON, without training."""
    with open(json_path) as f:
        rec = json.load(f)
    png = os.path.splitext(json_path)[0] + ".png"
    fig = plot_curves(rec["paper_val"], rec["quick_val"], rec["machine"])
    from upright_jax.data.dataset import atomic_write

    atomic_write(png, lambda tmp: fig.savefig(tmp, dpi=110, format="png"), suffix=".png")
    return png


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=None, help="wall-time budget (default: 120, --quick 10)")
    ap.add_argument("--compare", default=os.path.join(C.REPO, "runs", "quick", "metrics.jsonl"),
                    help="the metrics.jsonl of a quick run to plot beside (skipped when missing), or an earlier "
                         "results/paper_recipe*.json whose quick_val rows to reuse")
    ap.add_argument("--runs", default=None, help="workdir (default runs/paper_recipe[_quick])")
    ap.add_argument("--no-test", action="store_true", help="skip the test-split evaluation of the best checkpoint")
    ap.add_argument("--replot", metavar="JSON", default=None,
                    help="only redraw the PNG beside this results/paper_recipe*.json from its rows (no training)")
    C.add_size_args(ap)
    args = ap.parse_args(argv)
    if args.replot:
        print("wrote " + replot(args.replot))
        return None
    size, stem, workdir = C.sized(args, "paper_recipe")
    over, minutes = SIZES[size]
    minutes = args.minutes if args.minutes is not None else minutes
    t0 = time.time()
    rec = C.run_training("paper", ["data.source=procedural", "data.scan=complete", "data.mixture=[]", *over,
                                   f"train.time_limit_minutes={minutes}"], workdir, args.retrain,
                         progress=not args.no_progress)
    paper = val_rows(os.path.join(workdir, "metrics.jsonl"))
    with open(os.path.join(workdir, "config.json")) as f:
        cfg = json.load(f)
    quick = val_rows(args.compare) if args.compare and os.path.exists(args.compare) else []
    test = None
    if not args.no_test:
        from upright_jax.checkpoint import read_meta

        m = C.Model(workdir)
        ds = m.dataset("procedural", "test", args.max_test)
        test = {"n": len(ds), "step": int(read_meta(m.dir)["step"]), **C.summaries(m.errors(ds, "hemisphere", args.seed))}
    took = time.time() - t0

    cmd = C.command_line(__file__, argv)
    last = paper[-1] if paper else {}
    md = [C.header(f"the paper's recipe (`configs/paper.py`, {size} setting: {minutes:g} minutes of wall time) "
                   f"trained on the **procedural** train split (complete clouds, {cfg['env']['n_points']} points, batch "
                   f"{cfg['train']['num_envs']}), validated on {cfg['eval']['n_val']} clouds of its validation split "
                   "(hemisphere rotations, argmax actions)"
                   + (f", beside `{os.path.relpath(args.compare, C.REPO)}`" if quick else "; no quick run to compare")), "",
          "| run | wall time | update | val ≤15 / ≤10 / ≤5 | do nothing ≤15 | oracle ≤15 |",
          "|---|---|---|---|---|---|"]
    for name, rows in (("paper recipe", paper), ("quick", quick)):
        for r in rows:
            md.append(f"| {name} | {r['wall_s'] / 60:.1f} min | {r['update']} | {r['val_acc15']:.3f} / "
                      f"{r['val_acc10']:.3f} / {r['val_acc5']:.3f} | {r['val_identity_acc15']:.3f} | "
                      f"{r['val_oracle_acc15']:.3f} |")
    if quick and paper:
        md += ["", "At equal wall time (the last validation at or before it), within 15°:", ""]
        span = paper[-1]["wall_s"]
        for t in np.linspace(span / 4, span, 4):
            p, q = at_time(paper, t), at_time(quick, t)
            md.append(f"- {t / 60:.1f} min: paper recipe {p['val_acc15']:.3f}" if p else f"- {t / 60:.1f} min: paper recipe –")
            md[-1] += f", quick {q['val_acc15']:.3f}" if q else ", quick –"
    if test:
        md += ["", f"Best checkpoint (update {test['step']}) on the procedural test split (n = {test['n']}, hemisphere "
               f"rotations, seed {args.seed}): **{C.fmt(test['agent'])}**; do nothing {C.fmt(test['identity'])}; "
               f"oracle {C.fmt(test['oracle'])}; mean / median error {test['agent']['mean_err_deg']:.1f}° / "
               f"{test['agent']['median_err_deg']:.1f}°."]
    if last:
        md += ["", f"{last['update']} updates ({last['env_steps']} environment steps) in {last['wall_s'] / 60:.1f} min; "
               f"the whole command took {took:.0f} s."]
    md += ["", f"`{cmd}`"]
    print("\n".join(md))

    fig = plot_curves(paper, quick, C.machine())
    paths = C.write_outputs(args.results, stem, md,
                            {"size": size, "minutes": minutes, "trained_on": "procedural complete, train split",
                             "train_seconds": rec["seconds"], "paper_val": paper, "quick_val": quick,
                             "compare": args.compare if quick else None, "test": test, "seconds": took}, fig, cmd)
    print("wrote " + ", ".join(paths))
    return {"paper": paper, "quick": quick, "test": test}


if __name__ == "__main__":
    main()
