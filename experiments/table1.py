"""The paper's Table 1: the agent and BaseNet, each trained on complete, on partial and on single-scan
clouds, each tested on every scan type (its own, and cross-tested), within 15° / 10° / 5°, beside
the do-nothing baseline and the greedy-oracle ceiling on the same samples.

    python experiments/table1.py --quick [--source procedural|sh3d] [--scans complete partial single]
           [--models agent basenet] [-o KEY=VALUE ... --tag TAG]

``--source procedural`` trains on the procedural library's train split of each scan type and tests on
its test splits (and, when the files exist, on the Sweet Home 3D test splits: real shapes never
trained on); ``--source sh3d`` trains on ``data/sh3d.npz``, ``data/sh3d_partial.npz`` and
``data/sh3d_single.npz`` (train splits) and tests on their test splits.  Complete and partial clouds
get the paper's hemisphere rotations; single scans are tested in the pose they were scanned in.
Every run is ``upright_jax.train.train`` into ``runs/table1_SOURCE[_quick]/MODEL_SCAN`` and is reused
when it finished; ``--quick`` runs are about 10 minutes each on 2 CPU cores (the agent) and 3
minutes (BaseNet).  Writes ``results/table1_SOURCE[_quick].{md,json,png}``.  ``-o`` overrides the
config of every model it trains (a variant, e.g. ``-o model.local_scales=[0.08]``); ``--tag`` names
its runs and results (``table1_SOURCE_TAG[_quick]``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.dirname(HERE), HERE]  # the package and paper_common, without an install

import numpy as np  # noqa: E402

import paper_common as C  # noqa: E402

#: the paper's Table 1, within 15° / 10° / 5°
PAPER = {
    "complete": {"basenet": (0.793, 0.690, 0.418), "agent": (0.940, 0.927, 0.836)},
    "partial": {"basenet": (0.609, 0.476, 0.238), "agent": (0.881, 0.851, 0.699)},
    "single": {"basenet": (0.783, 0.649, 0.337), "agent": (0.927, 0.902, 0.758)},
}
MODELS = {"agent": "agent", "basenet": "BaseNet"}


def test_sets(source: str, scans, also: list[str]):
    """``[(label, source name, scan type)]``: every scan type of ``source``, then the ``also`` sets."""
    out = [(f"{source} {C.SCAN_LABELS[s]}", C.SCAN_SOURCES[source][s], s) for s in scans]
    for name in also:
        scan = next((s for s in C.SCAN_TYPES if name.endswith("_" + s)), "complete")
        out.append((name, name, scan))
    return out


def available(name: str) -> bool:
    from upright_jax.data.dataset import DatasetError
    from upright_jax.data.sources import resolve_source

    if name.startswith("procedural"):
        return True
    try:
        return os.path.exists(resolve_source(name))
    except DatasetError:
        return False


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--source", default="procedural", choices=sorted(C.SCAN_SOURCES))
    ap.add_argument("--scans", nargs="+", default=None, choices=list(C.SCAN_TYPES),
                    help="default: all three (--smoke: complete)")
    ap.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    ap.add_argument("--also-test", nargs="*", default=None, metavar="SOURCE",
                    help="more test sets (default for --source procedural: sh3d sh3d_partial sh3d_single, "
                         "where the files exist)")
    ap.add_argument("--runs", default=None, help="workdirs (default runs/table1_SOURCE[_TAG][_quick])")
    ap.add_argument("-o", "--override", action="append", default=[], metavar="KEY=VALUE",
                    help="a config override for every model trained (e.g. model.local_scales=[0.08]); repeatable")
    ap.add_argument("--tag", default="", help="names the results and runs of a variant: table1_SOURCE_TAG[_quick]")
    ap.add_argument("--tta", type=int, default=1,
                    help="test-time augmentation, K spins about z averaged (default 1, the paper's Table 1); "
                         "K > 1 adds _ttaK to the results' name, not to the runs'")
    ap.add_argument("--split", default="test", choices=["test", "val"],
                    help="the split every model is tested on: val to choose a setting (e.g. --tta) before a "
                         "test split is looked at; adds _val to the results' name")
    C.add_size_args(ap)
    args = ap.parse_args(argv)
    if args.tta < 1:
        ap.error(f"--tta must be at least 1, not {args.tta}")
    if args.scans is None:
        args.scans = ["complete"] if args.smoke else list(C.SCAN_TYPES)
    size, stem, runs = C.sized(args, f"table1_{args.source}" + (f"_{args.tag}" if args.tag else ""))
    stem += (f"_tta{args.tta}" if args.tta > 1 else "") + ("_val" if args.split == "val" else "")
    also = args.also_test if args.also_test is not None else (
        ["sh3d", "sh3d_partial", "sh3d_single"] if args.source == "procedural" else [])
    sets = [t for t in test_sets(args.source, args.scans, also) if available(t[1])]
    t0 = time.time()

    trained = {}  # (model, scan) -> run_training's record
    for scan in args.scans:
        for model in args.models:
            cfg, over = (C.AGENT if model == "agent" else C.BASENET)[size]
            trained[(model, scan)] = C.run_training(cfg, C.data_overrides(args.source, scan) + over + args.override,
                                                    os.path.join(runs, f"{model}_{scan}"), args.retrain,
                                                    progress=not args.no_progress)

    results = []  # one row per (model, trained on, tested on)
    for (model, scan), rec in trained.items():
        m = C.Model(rec["workdir"], tta=args.tta)
        for label, name, test_scan in sets:
            ds = m.dataset(name, args.split, args.max_test)
            s = C.summaries(m.errors(ds, "hemisphere", args.seed))
            results.append({"model": model, "trained_on": scan, "train_source": args.source, "tested_on": label,
                            "test_source": name, "test_scan": test_scan, "n": s["agent"]["n"],
                            "rotations": "as scanned" if ds.prerotated else "hemisphere",
                            "train_seconds": rec["seconds"], **s})
            print(f"{MODELS[model]:<8} trained on {args.source} {scan:<9} tested on {label:<28} "
                  f"{C.fmt(s['agent'])}   do nothing {C.fmt(s['identity'])}   oracle {C.fmt(s['oracle'])}", flush=True)
    took = time.time() - t0

    def row(model, scan, test_label):
        return next((r for r in results if r["model"] == model and r["trained_on"] == scan
                     and r["tested_on"] == test_label), None)

    cmd = C.command_line(__file__, argv)
    md = [C.header(f"Table 1 ({size} setting): each model trained on the **{args.source}** train split of one scan "
                   f"type and tested on {'**validation** splits' if args.split == 'val' else 'test splits'} "
                   "(complete and partial: hemisphere rotations; single scans: as "
                   f"scanned); within 15° / 10° / 5°, evaluation seed {args.seed}, TTA {args.tta}"
                   + (f"; every model trained with {', '.join(f'`{o}`' for o in args.override)}" if args.override else "")), "",
          "### Trained and tested on the same scan type", "",
          "| scan type | n | BaseNet | agent | do nothing | oracle | paper BaseNet | paper agent |",
          "|---|---|---|---|---|---|---|---|"]
    verdicts = []
    for scan in args.scans:
        label = f"{args.source} {C.SCAN_LABELS[scan]}"
        a, b = row("agent", scan, label), row("basenet", scan, label)
        ref = a or b
        if ref is None:
            continue
        p = PAPER[scan]
        md.append(f"| {C.SCAN_LABELS[scan]} | {ref['n']} | {C.fmt(b['agent']) if b else ''} | "
                  f"{'**' + C.fmt(a['agent']) + '**' if a else ''} | {C.fmt(ref['identity'])} | {C.fmt(ref['oracle'])} | "
                  f"{' / '.join(f'{x:.3f}' for x in p['basenet'])} | {' / '.join(f'{x:.3f}' for x in p['agent'])} |")
        if a and b:
            beats = [t for t in ("acc10", "acc5") if a["agent"][t] > b["agent"][t]]
            missed = " and ".join(t[3:] + "°" for t in ("acc10", "acc5") if t not in beats)
            verdicts.append(f"- {C.SCAN_LABELS[scan]}: the agent "
                            + ("beats BaseNet within 10° and 5°" if not missed else
                               f"does **not** beat BaseNet within {missed}")
                            + f" ({a['agent']['acc10']:.3f} / {a['agent']['acc5']:.3f} against "
                              f"{b['agent']['acc10']:.3f} / {b['agent']['acc5']:.3f}).")
    if verdicts:
        md += ["", "The issue's check, the agent above BaseNet within 10° and 5° on every scan type:", *verdicts]
    goals = [("partial", f"{args.source} partial", 0.85), ("partial", "sh3d_partial", 0.80)]
    if args.source == "sh3d":
        goals = [("partial", "sh3d partial", 0.80)]
    for scan, label, target in goals if args.split == "test" else []:
        a = row("agent", scan, label)
        if a:
            v = a["agent"]["acc15"]
            md.append(f"- Goal: trained on partial scans, ≥ {target:.2f} within 15° on {label} test clouds: "
                      f"{v:.3f} ({'met' if v >= target else 'MISSED'}).")
    md += ["", "### Cross-test: every model on every test set", "",
           "| model | trained on | tested on | n | model ≤15 / ≤10 / ≤5 | do nothing | oracle | mean / median error |",
           "|---|---|---|---|---|---|---|---|"]
    for r in results:
        md.append(f"| {MODELS[r['model']]} | {args.source} {C.SCAN_LABELS[r['trained_on']]} | {r['tested_on']} "
                  f"({r['rotations']}) | {r['n']} | {C.fmt(r['agent'])} | {C.fmt(r['identity'])} | "
                  f"{C.fmt(r['oracle'])} | {r['agent']['mean_err_deg']:.1f}° / {r['agent']['median_err_deg']:.1f}° |")
    md += ["", "Training wall time per run: " + ", ".join(
        f"{MODELS[m]} {s} {rec['seconds']:.0f} s{' (reused)' if rec['reused'] else ''}"
        for (m, s), rec in trained.items()) + ".", "", f"`{cmd}` ({took:.0f} s in all)"]
    text = "\n".join(md)
    print(text)

    plt = C.pyplot()
    own = [(s, row("agent", s, f"{args.source} {C.SCAN_LABELS[s]}"), row("basenet", s, f"{args.source} {C.SCAN_LABELS[s]}"))
           for s in args.scans]
    width = 4.2 * len(own) + 1.5  # 1.5 inches on the right for the legend, clear of the bars
    fig, axes = plt.subplots(1, len(own), figsize=(width, 3.6), squeeze=False)
    for ax, (scan, a, b) in zip(axes[0], own):
        x = np.arange(3)
        for k, (r, name, c) in enumerate(((b, "BaseNet", "C1"), (a, "agent", "C0"))):
            if r:
                ax.bar(x + (k - 0.5) * 0.38, [r["agent"][t] for t in ("acc15", "acc10", "acc5")], 0.38, color=c,
                       label=name)
        ref = a or b
        if ref:
            ax.plot(x, [ref["oracle"][t] for t in ("acc15", "acc10", "acc5")], "k_", ms=28, mew=2, label="oracle")
            ax.plot(x, [ref["identity"][t] for t in ("acc15", "acc10", "acc5")], "_", color="0.5", ms=28, mew=2,
                    label="do nothing")
        ax.plot(x - 0.19, PAPER[scan]["basenet"], "v", color="C1", mec="k", label="paper BaseNet")
        ax.plot(x + 0.19, PAPER[scan]["agent"], "v", color="C0", mec="k", label="paper agent")
        ax.set_xticks(x, ["≤15°", "≤10°", "≤5°"])
        ax.set_ylim(0, 1.05)
        ax.set_title(f"trained and tested on {args.source} {C.SCAN_LABELS[scan]}", fontsize=9)
    axes[0][0].set_ylabel("fraction of test clouds")
    axes[0][-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.tight_layout()  # it makes room for the legend outside the axes
    paths = C.write_outputs(args.results, stem, md,
                            {"size": size, "source": args.source, "seconds": took, "results": results,
                             "train": {f"{m}_{s}": {k: v for k, v in rec.items() if k != "last_val"}
                                       for (m, s), rec in trained.items()}, "paper": PAPER}, fig, cmd)
    print("wrote " + ", ".join(paths))
    return results


if __name__ == "__main__":
    main()
