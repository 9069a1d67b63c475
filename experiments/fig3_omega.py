"""The paper's Figure 3: accuracy within 15°, 10° and 5° against the angle step ω = 1° … 10°, of
agents trained with that ω (several seeds: mean and standard deviation as error bars), with each
ω's greedy-oracle ceiling and the do-nothing baseline on the same test samples.

    python experiments/fig3_omega.py --quick [--omegas 1 2 ... 10] [--seeds 0 1] [--scan complete]

Every agent is ``upright_jax.train.train`` of the ``quick`` recipe with ``env.step_degrees=[ω]`` and
``seed=S`` into ``runs/fig3_omega[_quick]/wW_sS`` (reused when finished), trained on the procedural
library's train split (``--scan``: complete clouds by default) and tested on its test split under the
paper's hemisphere rotations (t_max = 20 for every ω, as in the paper).  ``--quick``: 2 seeds, runs
of about 2.5 minutes each on 2 CPU cores (60 minutes for the ten ω); the full setting: 3 seeds of the
whole ``quick`` schedule.  Writes ``results/fig3_omega[_quick].{md,json,png}``.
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

#: per-run (config, overrides) and default seeds at each size
SIZES = {
    "smoke": ("tiny", C.SMOKE + ["env.t_max=20"], [0]),
    "quick": ("quick", ["oracle.pretrain_updates=400", "train.num_updates=500", "train.time_limit_minutes=2.5",
                        "eval.every=100", "checkpoint.every=250"], [0, 1]),
    "full": ("quick", [], [0, 1, 2]),
}
KEYS = ("acc15", "acc10", "acc5")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--omegas", nargs="+", type=float, default=None, help="default: 1 … 10 (--smoke: 4)")
    ap.add_argument("--seeds", nargs="+", type=int, default=None, help="training seeds (default: 2 quick, 3 full)")
    ap.add_argument("--scan", default="complete", choices=list(C.SCAN_TYPES), help="the clouds trained and tested on")
    ap.add_argument("--runs", default=None, help="workdirs (default runs/fig3_omega[_quick])")
    C.add_size_args(ap)
    args = ap.parse_args(argv)
    size, stem, runs = C.sized(args, "fig3_omega")
    cfg, over, seeds = SIZES[size]
    seeds = args.seeds if args.seeds is not None else seeds
    if args.omegas is None:
        args.omegas = [4.0] if size == "smoke" else [float(w) for w in range(1, 11)]
    test_name = C.SCAN_SOURCES["procedural"][args.scan]
    t0 = time.time()
    rows = []
    for w in args.omegas:
        per_seed, base = [], None
        for s in seeds:
            rec = C.run_training(cfg, C.data_overrides("procedural", args.scan) + over
                                 + [f"env.step_degrees=[{w}]", f"seed={s}"],
                                 os.path.join(runs, f"w{w:g}_s{s}"), args.retrain, progress=not args.no_progress)
            m = C.Model(rec["workdir"])
            ds = m.dataset(test_name, "test", args.max_test)
            summ = C.summaries(m.errors(ds, "hemisphere", args.seed))
            per_seed.append({"seed": s, "train_seconds": rec["seconds"], **summ})
            base = base or summ  # do nothing and the oracle depend on ω and the samples, not the seed
        acc = np.array([[p["agent"][k] for k in KEYS] for p in per_seed])
        rows.append({"omega": w, "n": base["agent"]["n"], "seeds": per_seed, "agent_mean": acc.mean(0).tolist(),
                     "agent_std": acc.std(0, ddof=1).tolist() if len(seeds) > 1 else [0.0] * 3,
                     "oracle": [base["oracle"][k] for k in KEYS], "identity": [base["identity"][k] for k in KEYS]})
        r = rows[-1]
        print(f"ω = {w:g}°: agent " + " / ".join(f"{m_:.3f}±{s_:.3f}" for m_, s_ in zip(r["agent_mean"], r["agent_std"]))
              + "   oracle " + " / ".join(f"{x:.3f}" for x in r["oracle"])
              + "   do nothing " + " / ".join(f"{x:.3f}" for x in r["identity"]), flush=True)
    took = time.time() - t0

    cmd = C.command_line(__file__, argv)
    md = [C.header(f"Figure 3 ({size} setting): agents trained with one angle step ω each on the **procedural "
                   f"{C.SCAN_LABELS[args.scan]}** train split, tested on its test split ({test_name}, hemisphere "
                   f"rotations, evaluation seed {args.seed}); t_max = 20; mean ± standard deviation over "
                   f"training seeds {seeds}"), "",
          "| ω | n | agent ≤15° | agent ≤10° | agent ≤5° | oracle ≤15 / ≤10 / ≤5 | do nothing | "
          "training (s, per seed) |",
          "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['omega']:g}° | {r['n']} | " + " | ".join(
            f"{m_:.3f} ± {s_:.3f}" for m_, s_ in zip(r["agent_mean"], r["agent_std"]))
            + f" | {' / '.join(f'{x:.3f}' for x in r['oracle'])} | {' / '.join(f'{x:.3f}' for x in r['identity'])} | "
            + ", ".join(f"{p['train_seconds']:.0f}" for p in r["seeds"]) + " |")
    md += ["", "The paper chose ω = 4° as the best trade-off between accuracy and steps (its Figure 3).", "",
           f"`{cmd}` ({took:.0f} s in all)"]
    print("\n".join(md))

    plt = C.pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=True)
    ws = np.array([r["omega"] for r in rows])
    for j, (ax, k) in enumerate(zip(axes, KEYS)):
        ax.errorbar(ws, [r["agent_mean"][j] for r in rows], yerr=[r["agent_std"][j] for r in rows], fmt="o-",
                    capsize=3, color="C0", label=f"agent (mean ± sd, {len(seeds)} seeds)")
        ax.plot(ws, [r["oracle"][j] for r in rows], "k--", marker=".", label="greedy oracle")
        ax.plot(ws, [r["identity"][j] for r in rows], ":", color="0.5", label="do nothing")
        ax.set_xlabel("angle step ω (degrees)")
        ax.set_title(f"within {k[3:]}°", fontsize=9)
        ax.set_xticks(ws)
        ax.set_ylim(0, 1.05)
    axes[0].set_ylabel(f"fraction of procedural {C.SCAN_LABELS[args.scan]} test clouds")
    axes[0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    paths = C.write_outputs(args.results, stem, md,
                            {"size": size, "trained_on": f"procedural_{args.scan} train split",
                             "tested_on": f"{test_name} test split", "seeds": seeds, "seconds": took, "rows": rows},
                            fig, cmd)
    print("wrote " + ", ".join(paths))
    return rows


if __name__ == "__main__":
    main()
