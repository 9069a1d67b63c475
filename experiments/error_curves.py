"""Error curves: the cumulative fraction of test clouds within x° of the true up, x = 0 … 180°, of the
agent and every baseline on one plot per test set and rotation sampler, all on the same rotated
samples: do nothing, the greedy oracle of the agent's action set, the four PCA-axis guesses
(``eval.pca_baselines``), the convex hull's most probable resting pose (``eval.stable_pose_up``) and,
given ``--basenet``, BaseNet.

    python experiments/error_curves.py [--checkpoint assets/models/orient] [--basenet runs/basenet] \
        [--on sh3d:test procedural:test sh3d_partial:test] [--rotations hemisphere sphere] [--tag NAME]

Each ``--on`` item is ``SOURCE:SPLIT`` (``data.sources.named_source``).  Prerotated clouds (single
scans) are used as scanned, once.  Evaluation only (no training): the shipped model on the three
default sets takes a few minutes on 2 CPU cores.  Writes
``results/error_curves_TAG.{md,json,png}`` (TAG: the checkpoint's folder name by default).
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

XS = np.arange(0, 181)  # degrees
STYLE = {  # method -> (label, matplotlib style)
    "agent": ("agent", dict(color="C0", lw=2.2)),
    "basenet": ("BaseNet", dict(color="C1", lw=1.8)),
    "oracle": ("greedy oracle", dict(color="k", ls="--", lw=1.2)),
    "identity": ("do nothing", dict(color="0.5", ls=":", lw=1.5)),
    "stable_pose": ("resting pose of the hull", dict(color="C2", lw=1.4)),
    "pca_least_more": ("PCA least spread, side with more points", dict(color="C4", lw=0.9, ls="-.")),
    "pca_least_fewer": ("PCA least spread, side with fewer points", dict(color="C4", lw=0.9)),
    "pca_greatest_more": ("PCA greatest spread, side with more points", dict(color="C5", lw=0.9, ls="-.")),
    "pca_greatest_fewer": ("PCA greatest spread, side with fewer points", dict(color="C5", lw=0.9)),
}


def cumulative(err: np.ndarray, xs: np.ndarray = XS) -> np.ndarray:
    """The fraction of ``err`` (degrees) at or below each x of ``xs``."""
    err = np.sort(np.asarray(err, np.float64))
    return np.searchsorted(err, xs, side="right") / max(1, err.size)


def curves_for(agent: C.Model, basenet, ds, rotations: str, seed: int, stable: bool) -> dict:
    """Every method's per-sample errors on one test set under one rotation sampler."""
    from upright_jax.eval import PCA_BASELINES

    e = agent.errors(ds, rotations, seed)
    errs = {k: e[k] for k in ("agent", "identity", "oracle", *PCA_BASELINES)}
    if basenet is not None:  # same seed: the same rotations (and points where n_points agree)
        b = basenet.errors(ds, rotations, seed)
        np.testing.assert_allclose(b["up_true"], e["up_true"], atol=1e-5)
        errs["basenet"] = b["agent"]
    if stable:
        errs["stable_pose"] = C.stable_pose_errors(e["points"], e["up_true"])
    return errs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", default=None, help="the agent (default: the shipped assets/models/orient)")
    ap.add_argument("--basenet", default=None, help="a BaseNet run or checkpoint, evaluated on the same samples")
    ap.add_argument("--on", nargs="+", default=None, metavar="SOURCE:SPLIT",
                    help="default sh3d:test procedural:test sh3d_partial:test (--smoke: the tiny procedural library)")
    ap.add_argument("--rotations", nargs="+", default=["hemisphere", "sphere"], choices=["hemisphere", "sphere"])
    ap.add_argument("--tta", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-samples", type=int, default=0, help="at most this many clouds a set (0: all)")
    ap.add_argument("--no-stable-pose", action="store_true", help="skip the (host-side, slower) resting-pose guess")
    ap.add_argument("--tag", default=None, help="the output name: results/error_curves_TAG.*")
    ap.add_argument("--results", default=None, help="default results/ (--smoke: a temporary folder)")
    ap.add_argument("--smoke", action="store_true", help=C.SMOKE_HELP + "; 8 clouds, one rotation sampler")
    args = ap.parse_args(argv)
    if args.smoke:
        args.on = args.on or [f"{C.smoke_data()}:all"]
        args.max_samples = args.max_samples or 8
        args.rotations = args.rotations[:1]
    args.on = args.on or ["sh3d:test", "procedural:test", "sh3d_partial:test"]
    args.results = args.results or (C.smoke_out("error_curves") if args.smoke else os.path.join(C.REPO, "results"))
    from upright_jax.eval import default_checkpoint

    t0 = time.time()
    agent = C.Model(args.checkpoint or default_checkpoint(), tta=args.tta, baselines=True)
    basenet = C.Model(args.basenet, baselines=True) if args.basenet else None
    tag = args.tag or os.path.basename(os.path.normpath(args.checkpoint or default_checkpoint()))
    panels = []
    for item in args.on:
        source, split = item.rsplit(":", 1) if ":" in item else (item, "test")
        ds = agent.dataset(source, split, args.max_samples)
        for rot in (["as scanned"] if ds.prerotated else args.rotations):
            errs = curves_for(agent, basenet, ds, rot, args.seed, not args.no_stable_pose)
            from upright_jax.eval import summarize

            panels.append({"on": item, "data": ds.source, "rotations": rot, "n": len(ds),
                           "summary": {k: summarize(v) for k, v in errs.items()},
                           "curves": {k: cumulative(v).round(4).tolist() for k, v in errs.items()},
                           "errors_deg": {k: np.round(v, 3).tolist() for k, v in errs.items()}})
            s = panels[-1]["summary"]
            print(f"{item:<22}{rot:<12}n={len(ds):<5}" + "  ".join(
                f"{STYLE[k][0].split(',')[0]} {C.fmt(v)}" for k, v in s.items() if not k.startswith("pca_")), flush=True)
    took = time.time() - t0

    cmd = C.command_line(__file__, argv)
    trained = f"{agent.config['name']}, trained on {agent.trained_on} (train splits)"
    md = [C.header(f"error curves of `{os.path.relpath(agent.dir, C.REPO)}` ({trained})"
                   + (f" and BaseNet `{os.path.relpath(basenet.dir, C.REPO)}` (trained on {basenet.trained_on})"
                      if basenet else "; no BaseNet checkpoint given")
                   + f"; TTA {args.tta}; evaluation seed {args.seed}; every method on the same rotated samples"), ""]
    for p in panels:
        md += [f"### {p['on']} ({p['data']}), {p['rotations']} rotations, n = {p['n']}", "",
               "| method | ≤15 / ≤10 / ≤5 | ≤30° | ≤90° | mean / median error |", "|---|---|---|---|---|"]
        for k, s in p["summary"].items():
            c = p["curves"][k]
            md.append(f"| {STYLE[k][0]} | {'**' + C.fmt(s) + '**' if k == 'agent' else C.fmt(s)} | {c[30]:.3f} | "
                      f"{c[90]:.3f} | {s['mean_err_deg']:.1f}° / {s['median_err_deg']:.1f}° |")
        md.append("")
    md += [f"![error curves](error_curves_{tag}.png)", "", f"`{cmd}` ({took:.0f} s)"]
    print("\n".join(md))

    plt = C.pyplot()
    sets = list(dict.fromkeys(p["on"] for p in panels))
    rots = list(dict.fromkeys(p["rotations"] for p in panels if p["rotations"] != "as scanned")) or ["as scanned"]
    fig, axes = plt.subplots(len(sets), len(rots), figsize=(5.2 * len(rots), 3.9 * len(sets)), squeeze=False)
    for ax in axes.flat:
        ax.set_visible(False)
    for p in panels:
        ax = axes[sets.index(p["on"])][rots.index(p["rotations"]) if p["rotations"] in rots else 0]
        ax.set_visible(True)
        for k, c in p["curves"].items():
            ax.plot(XS, c, label=STYLE[k][0], **STYLE[k][1])
        for t in (5, 10, 15):
            ax.axvline(t, color="0.85", lw=0.6, zorder=0)
        ax.set_xlim(0, 180)
        ax.set_ylim(0, 1.01)
        ax.set_xticks([0, 15, 30, 45, 60, 90, 120, 150, 180])
        ax.set_xlabel("x (degrees)")
        ax.set_ylabel("fraction within x° of the true up")
        ax.set_title(f"{p['on']}, {p['rotations']} rotations (n = {p['n']})", fontsize=9)
    handles, labels = next(ax for ax in axes.flat if ax.get_visible()).get_legend_handles_labels()
    ncol = 3 if len(rots) > 1 else 2
    fig.legend(handles, labels, loc="lower center", ncol=ncol, fontsize=7, frameon=False)
    fig.suptitle(f"{tag}: {trained}", fontsize=9)
    legend_h = 0.16 * np.ceil(len(labels) / ncol) / (3.9 * len(sets))  # figure fraction of ~0.16 in a row
    fig.tight_layout(rect=(0, legend_h + 0.01, 1, 0.97))
    paths = C.write_outputs(args.results, f"error_curves_{tag}", md,
                            {"checkpoint": os.path.relpath(agent.dir, C.REPO), "trained_on": agent.trained_on,
                             "basenet": os.path.relpath(basenet.dir, C.REPO) if basenet else None, "tta": args.tta,
                             "seed": args.seed, "xs_deg": XS.tolist(), "seconds": took, "panels": panels}, fig, cmd)
    print("wrote " + ", ".join(paths))
    return panels


if __name__ == "__main__":
    main()
