"""The paper's Table 3: angle-step strategies, each trained and tested on single scans, beside the
do-nothing baseline and its own greedy-oracle ceiling (the oracle of its action set and schedule) on
the same test samples.

    python experiments/table3.py --quick [--source procedural|sh3d] [--only fixed decreased multiple]

- *fixed*: ω = 4° at every step (``env.step_degrees=[4]``, 5 actions);
- *decreased*: 8° for steps 1–6, 4° for steps 7–12, 2° for steps 13–20
  (``env.step_schedule=decreased``: ω is a function of t inside the environment, 5 actions);
- *multiple*: the agent chooses ω from {2°, 4°, 8°} (``env.step_degrees=[2, 4, 8]``, 13 actions).

Single scans are in the pose they were scanned in (the library's ``single`` scans, or
``data/sh3d_single.npz`` with ``--source sh3d``).  Every run is ``upright_jax.train.train`` into
``runs/table3_SOURCE[_quick]/STRATEGY`` (reused when finished; ``--quick``: about 10 minutes each on
2 CPU cores).  Writes ``results/table3_SOURCE[_quick].{md,json,png}``.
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

#: strategy -> (config overrides, what it is)
STRATEGIES = {
    "fixed": (["env.step_degrees=[4.0]", "env.step_schedule=[]"], "ω = 4° at every step"),
    "decreased": (["env.step_degrees=[4.0]", "env.step_schedule=decreased"],
                  "ω = 8° for steps 1–6, 4° for 7–12, 2° for 13–20"),
    "multiple": (["env.step_degrees=[2.0, 4.0, 8.0]", "env.step_schedule=[]"], "ω chosen from {2°, 4°, 8°}"),
}
#: the paper's Table 3 (single scans), within 15° / 10° / 5°
PAPER = {"decreased": (0.910, 0.866, 0.623), "multiple": (0.927, 0.891, 0.754), "fixed": (0.927, 0.902, 0.758)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--source", default="procedural", choices=sorted(C.SCAN_SOURCES))
    ap.add_argument("--only", nargs="+", default=None, choices=list(STRATEGIES),
                    help="default: all three (--smoke: decreased)")
    ap.add_argument("--runs", default=None, help="workdirs (default runs/table3_SOURCE[_quick])")
    C.add_size_args(ap)
    args = ap.parse_args(argv)
    size, stem, runs = C.sized(args, f"table3_{args.source}")
    if args.only is None:
        args.only = ["decreased"] if size == "smoke" else list(STRATEGIES)
    cfg, over = C.AGENT[size]
    if size == "smoke":
        over = over + ["env.t_max=20"]  # the schedule spans 20 steps
    t0 = time.time()
    test_name = C.SCAN_SOURCES[args.source]["single"]
    results = []
    for name in args.only:
        rec = C.run_training(cfg, C.data_overrides(args.source, "single") + over + STRATEGIES[name][0],
                             os.path.join(runs, name), args.retrain, progress=not args.no_progress)
        m = C.Model(rec["workdir"])
        ep = m.env_params
        ds = m.dataset(test_name, "test", args.max_test)
        s = C.summaries(m.errors(ds, "hemisphere", args.seed))
        from upright_jax import env as E

        degrees = E.schedule_degrees(m.config["env"]["step_degrees"], m.config["env"].get("step_schedule", []),
                                     ep.t_max)
        results.append({"strategy": name, "what": STRATEGIES[name][1], "num_actions": ep.num_actions,
                        "step_degrees_per_t": degrees.tolist(), "scheduled": ep.step_moves is not None,
                        "n": s["agent"]["n"], "train_seconds": rec["seconds"], "workdir": rec["workdir"], **s})
        print(f"{name:<10} {ep.num_actions:>2} actions  agent {C.fmt(s['agent'])}   do nothing {C.fmt(s['identity'])}"
              f"   oracle {C.fmt(s['oracle'])}", flush=True)
        if name == "decreased" and ep.step_moves is None:
            raise RuntimeError("the decreased run was built without its step schedule")
    took = time.time() - t0

    cmd = C.command_line(__file__, argv)
    md = [C.header(f"Table 3 ({size} setting): angle-step strategies, each agent trained on the **{args.source} "
                   f"single-scan** train split and tested on its test split ({test_name}, as scanned); within "
                   f"15° / 10° / 5°, evaluation seed {args.seed}; the oracle is each strategy's own"), "",
          "| strategy | ω | actions | n | agent ≤15 / ≤10 / ≤5 | do nothing | its oracle | agent mean / median | "
          "paper | training |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        md.append(f"| {r['strategy']} | {r['what']} | {r['num_actions']} | {r['n']} | **{C.fmt(r['agent'])}** | "
                  f"{C.fmt(r['identity'])} | {C.fmt(r['oracle'])} | {r['agent']['mean_err_deg']:.1f}° / "
                  f"{r['agent']['median_err_deg']:.1f}° | {' / '.join(f'{x:.3f}' for x in PAPER[r['strategy']])} | "
                  f"{r['train_seconds']:.0f} s |")
    md += ["", f"`{cmd}` ({took:.0f} s in all)"]
    print("\n".join(md))

    plt = C.pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    x = np.arange(3)
    w = 0.8 / max(1, len(results))
    for k, r in enumerate(results):
        xs = x + (k - (len(results) - 1) / 2) * w
        ax.bar(xs, [r["agent"][t] for t in ("acc15", "acc10", "acc5")], w, color=f"C{k}", label=f"{r['strategy']} agent")
        ax.plot(xs, [r["oracle"][t] for t in ("acc15", "acc10", "acc5")], "_", color="k", ms=14, mew=2,
                label="its oracle" if k == 0 else None)
        ax.plot(xs, PAPER[r["strategy"]], "v", color=f"C{k}", mec="k", label=f"paper {r['strategy']}")
    if results:
        ax.plot(x, [results[0]["identity"][t] for t in ("acc15", "acc10", "acc5")], "_", color="0.5", ms=40, mew=2,
                label="do nothing")
    ax.set_xticks(x, ["≤15°", "≤10°", "≤5°"])
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("fraction of test scans")
    ax.set_title(f"angle-step strategies, trained and tested on {args.source} single scans", fontsize=9)
    ax.legend(fontsize=7, ncol=2, loc="lower left")
    fig.tight_layout()
    paths = C.write_outputs(args.results, stem, md,
                            {"size": size, "source": args.source, "tested_on": test_name, "seconds": took,
                             "results": results, "paper": PAPER}, fig, cmd)
    print("wrote " + ", ".join(paths))
    return results


if __name__ == "__main__":
    main()
