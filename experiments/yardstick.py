"""Judge direction classifiers on many collections at once (issue 31): the mean and the worst
collection within 15°, complete clouds and partial scans apart, from the JSON files that
``experiments/ensemble_direction.py`` writes.

    python experiments/yardstick.py results/a.json results/b.json --md results/yardstick.md

Every row of those files is a model (a classifier, a member of a shipped ensemble, or an ensemble
of them: its ``members``) on one set (``on``), with doing nothing and the oracle on the same
samples beside it (listed last).  Files made with the same ``--seed`` score the same
rotated samples, so their rows compare.  A set counts as partial when its source's name says so.
A model is summarised over the sets of the models scored on the most sets; the sets and models
outside that are listed, so that each mean is over the same collections.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys


def model_name(row: dict) -> str:
    m = row["members"]
    return m[0] if len(m) == 1 else " + ".join(m)


def set_name(row: dict) -> str:
    """The set a row was scored on: its source and split, and its rotations unless uniform."""
    rot = row.get("rotations", "sphere")
    return row["on"] if rot == "sphere" else f"{row['on']}@{rot}"


def summarise(rows: list[dict]) -> tuple[dict, list[str], list[str], list[str], dict]:
    """``({model: {scan: {"mean", "worst", "worst_set", "n_sets"}}}, sets used, sets left out,
    models left out, {model: {set: within 15°}})``: the sets are those of the models scored on the
    most sets, and a model not scored on all of them is left out."""
    table: dict = {}
    for r in rows:
        table.setdefault(model_name(r), {})[set_name(r)] = float(r["agent"]["acc15"])
    for r in rows:  # the same samples for every model of a set: its baselines, once
        for name, key in (("do nothing", "identity"), ("oracle", "oracle")):
            if key in r:
                table.setdefault(name, {}).setdefault(set_name(r), float(r[key]["acc15"]))
    if not table:
        return {}, [], [], [], {}
    # the sets of the models scored on the most sets; a model scored on fewer is left out by name
    most = max(len(v) for v in table.values())
    every = set.intersection(*(set(v) for v in table.values() if len(v) == most))
    partial_models = sorted(m for m, v in table.items() if not every <= set(v))
    left = sorted(set().union(*(set(v) for v in table.values())) - every)
    out = {}
    for name, by_set in table.items():
        if name in partial_models:
            continue
        out[name] = {}
        for scan in ("complete", "partial"):
            sets = sorted(s for s in every if ("partial" in s.split(":")[0]) == (scan == "partial"))
            if not sets:
                continue
            acc = {s: by_set[s] for s in sets}
            worst = min(acc, key=acc.get)
            out[name][scan] = {"mean": sum(acc.values()) / len(acc), "worst": acc[worst], "worst_set": worst,
                               "n_sets": len(acc)}
    return out, sorted(every), left, partial_models, table


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="*", help="JSON files of experiments/ensemble_direction.py")
    ap.add_argument("--exclude", nargs="*", default=[], metavar="SOURCE:SPLIT",
                    help="sets not to judge on (e.g. the procedural library's, which is not a real collection)")
    ap.add_argument("--note", default="", help="a line printed under the table (e.g. what a model path was then)")
    ap.add_argument("--md", default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--smoke", action="store_true",
                    help="seconds: the committed results/heldout_pairs.json as the only file (tests/test_smoke.py)")
    args = ap.parse_args(argv)
    if args.smoke and not args.files:
        args.files = [os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "results",
                                   "heldout_pairs.json")]
    if not args.files:
        ap.error("give the JSON files of experiments/ensemble_direction.py to summarise")
    rows, seeds, sources = [], set(), []
    for path in args.files:
        try:
            with open(path) as f:
                d = json.load(f)
            rows += d["results"]
        except (OSError, ValueError, KeyError) as e:
            print(f"error: {path}: not a JSON file of experiments/ensemble_direction.py ({e})", file=sys.stderr)
            return 2
        sources.append({"file": path, "command": d.get("command"), "date": d.get("date")})
        seeds.add(d.get("seed", 0))
    if len(seeds) > 1:
        print(f"error: the files were made with different seeds {sorted(seeds)}: their samples differ", file=sys.stderr)
        return 2
    # a model scored on a set in two files: the same samples, so the same figure; keep the first
    seen, unique = set(), []
    for r in rows:
        k = (model_name(r), set_name(r))
        if k not in seen and r["on"] not in args.exclude:
            seen.add(k)
            unique.append(r)
    summary, used, left, skipped, per_set = summarise(unique)
    command = (f"python experiments/yardstick.py {' '.join(args.files)}"
               + (f" --exclude {' '.join(args.exclude)}" if args.exclude else "")
               + (" --note '…'" if args.note else "") + (f" --md {args.md}" if args.md else "")
               + (f" --json {args.json}" if args.json else ""))
    baselines = [m for m in ("oracle", "do nothing") if m in summary]
    order = sorted((m for m in summary if m not in baselines),
                   key=lambda m: -summary[m].get("complete", {}).get("mean", 0.0)) + baselines
    md = [f"Direction classifiers on many collections at once (within 15°; TTA 1; uniform rotations unless a set "
          "names others), "
          f"{len(used)} sets: " + ", ".join(f"`{s}`" for s in used), "",
          "| model | complete: mean | worst (set) | partial: mean | worst (set) |", "|---|---|---|---|---|"]
    for m in order:
        cells = []
        for scan in ("complete", "partial"):
            s = summary[m].get(scan)
            cells += ["–", "–"] if s is None else [f"**{s['mean']:.3f}**", f"{s['worst']:.3f} ({s['worst_set']})"]
        md.append(f"| {m} | " + " | ".join(cells) + " |")
    md += ["", "Each set (within 15°), the models in the order above:", "",
           "| set | " + " | ".join(f"{k + 1}" for k in range(len(order))) + " |", "|---|" + "---|" * len(order)]
    md += [f"| {s} | " + " | ".join(f"{per_set[m][s]:.3f}" for m in order) + " |" for s in used]
    md += ["", "Models: " + "; ".join(f"{k + 1}. `{m}`" for k, m in enumerate(order))]
    if args.note:
        md += ["", args.note]
    if left:
        md += ["", "Sets left out (not scored for every model): " + ", ".join(f"`{s}`" for s in left)]
    if skipped:
        md += ["", "Models left out (not scored on every set): " + ", ".join(f"`{m}`" for m in skipped)]
    md += ["", "From: " + "; ".join(f"`{s['command']}` ({s['date']})" if s["command"] else f"`{s['file']}`"
                                     for s in sources),
           "", f"`{command}`"]
    text = "\n".join(md) + "\n"
    print(text)
    from upright_jax.config import save_json_atomic
    from upright_jax.data.dataset import atomic_write_text

    if args.md:
        atomic_write_text(args.md, text)
    if args.json:
        save_json_atomic({"models": summary, "sets": used, "sets_left_out": left, "models_left_out": skipped,
                          "sources": sources, "command": command, "note": args.note,
                          "date": str(datetime.date.today())}, args.json)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    sys.exit(main())
