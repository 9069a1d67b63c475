"""Generate the results pages from the committed result files: ``docs/results.md`` whole, and the
README's headline tables between their markers.  Nothing in either is typed by hand.

    python experiments/report.py            # rewrite docs/results.md and the README's tables
    python experiments/report.py --check    # exit 1 if either differs from what is committed

Each table names its result file, the command that wrote it, its date and its machine.  An
accuracy is shown with its 95 % interval (Wilson's, over the clouds the file counts) and beside do
nothing and the oracle (or the geometric ceiling) measured on the same samples, where the file has
them.  A README section is the text between ``<!-- results:NAME -->`` and ``<!-- /results:NAME -->``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(REPO, "results")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from paper_common import wilson  # noqa: E402


class Missing(Exception):
    """A section's result file is not there (yet): the section says so instead of a table."""


# ----------------------------------------------------------------------------- formatting


def load(name: str) -> dict:
    path = os.path.join(RESULTS, name)
    if not os.path.exists(path):
        raise Missing(name)
    with open(path) as f:
        return json.load(f)


def f3(x) -> str:
    return "–" if x is None else f"{x:.3f}"


def acc(d: dict | None, key: str = "acc15", ci: bool = True, bold: bool = False) -> str:
    """``0.977 [0.957, 0.988]`` from a dict with ``acc15`` and ``n`` (``ci``: with the interval)."""
    if not d or d.get(key) is None:
        return "–"
    s = f"**{d[key]:.3f}**" if bold else f"{d[key]:.3f}"
    if ci and d.get("n"):
        lo, hi = wilson(d[key], int(d["n"]))
        s += f" [{lo:.2f}, {hi:.2f}]"
    return s


def accs(d: dict | None, keys=("acc15", "acc10", "acc5")) -> str:
    if not d:
        return "–"
    return " / ".join(f3(d.get(k)) for k in keys)


def table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def reproduce_commands() -> list[str]:
    """The commands of ``experiments/reproduce.sh``, continuation lines joined, comments dropped."""
    path = os.path.join(REPO, "experiments", "reproduce.sh")
    text = open(path).read().replace("\\\n", " ") if os.path.exists(path) else ""
    return [re.sub(r"\s+", " ", line.split(" #")[0]).strip() for line in text.splitlines()
            if line.strip() and not line.lstrip().startswith("#")]


def command_for(name: str) -> str | None:
    """The command of ``experiments/reproduce.sh`` that writes ``results/NAME`` (by its stem)."""
    stem = os.path.splitext(name)[0]
    pat = re.compile(rf"results/{re.escape(stem)}(\.|\b)(?!_)")
    hits = [c for c in reproduce_commands() if pat.search(c)]
    return hits[0] if hits else None


def provenance(doc: dict, files: list[str], command: str | None = None) -> str:
    cmd = doc.get("command") or command or command_for(files[0])
    bits = [f"`{cmd}`" if cmd else "command not recorded"]
    if doc.get("date"):
        bits.append(str(doc["date"]))
    if doc.get("machine"):
        bits.append(str(doc["machine"]))
    return "Source: " + ", ".join(f"`results/{f}`" for f in files) + "; " + "; ".join(bits) + "."


# ----------------------------------------------------------------------------- sections


def moves_label(step_degrees) -> str:
    """``[8, 2]`` -> ``"±8° or ±2°"``: an agent's move sizes."""
    return " or ".join(f"±{float(w):g}°" for w in step_degrees)


def main_job() -> str:
    d = load("main_job.json")
    t = d["test"]
    b = t["baselines"]
    rows = [["the trained model", acc(t, "acc15", bold=True), acc(t, "acc10"), acc(t, "acc5"), t["n"]],
            ["do nothing", acc(b["identity"]), acc(b["identity"], "acc10"), acc(b["identity"], "acc5"), t["n"]],
            [f"greedy oracle of its moves (20 × {moves_label(d.get('step_degrees', [4.0]))})", acc(b["oracle"]),
             acc(b["oracle"], "acc10"), acc(b["oracle"], "acc5"), t["n"]]]
    if "oracle_4deg" in b:  # a model with other moves than the paper's: the paper's oracle beside
        o = b["oracle_4deg"]
        rows.append(["greedy oracle of the paper's moves (20 × 4°)", acc(o), acc(o, "acc10"), acc(o, "acc5"), t["n"]])
    return "\n".join([
        f"`{d['config']}` trained for a fixed {d['updates']:,} updates on {d['trained_on']}, tested on "
        f"{d['tested_on']} ({d['rotations']} rotations, the paper's protocol). Training took "
        f"{d['train_seconds'] / 60:.1f} min and the whole command {d['total_seconds'] / 60:.1f} min "
        f"({d['timing_note']}).",
        "",
        table(["", "within 15°", "within 10°", "within 5°", "n"], rows),
        "",
        provenance(d, ["main_job.json"])])


def _orient_files_rows(doc: dict, with_alt: bool = True) -> list[list[str]]:
    rows = []
    for name, s in doc["sets"].items():
        pca = s.get("pca", {}).get(s.get("pca_best"), {})
        row = [name, s["agent"]["n"], acc(s["agent"], bold=True)]
        if with_alt:
            row.append(acc(s.get("with_alternatives")))
        row += [acc(s.get("do_nothing"), ci=False), acc(pca, ci=False)]
        rows.append(row)
    return rows


def _flagged(doc: dict) -> str:
    f = doc.get("flagged")
    if not f:
        return ""
    return (f"Of the {f['n']} of {f['of']} files the tool flags to check (`p_correct` < 0.5), the answer is right for "
            f"{f3(f['answer_acc15'])} and the answer or an alternative for {f3(f['with_alternatives_acc15'])}.")


def orient_any_pose() -> str:
    f = "orient_files_sphere_default.json"
    d = load(f)
    return "\n".join([
        f"Files turned by uniform random rotations (upside down included), through the command line, "
        f"the default model, TTA {d.get('tta')}; right = within 15° of the true up.",
        "",
        table(["files", "n", "right", "right or an alternative", "do nothing", "best PCA axis"], _orient_files_rows(d)),
        "",
        _flagged(d) + f" The file's own frame was taken as evidence for {d.get('axis_frame_files')} of them. The "
        "oracle of this output space is 1.000 on these shapes (`results/unseen_sh3d_default_orient.json`).",
        "",
        provenance(d, [f])])


def _eval_suite_rows(doc: dict, label=None) -> list[list[str]]:
    rows = []
    for r in doc["results"]:
        b = r.get("baselines", {})
        rows.append([label(r) if label else r["on"], r["rotations"], r["n"], acc(r, bold=True), accs(r),
                     acc(b.get("identity"), ci=False), acc(b.get("oracle"), ci=False)])
    return rows


def orient_roughly_upright() -> str:
    f = "unseen_sh3d_default_roughly_upright.json"
    d = load(f)
    return "\n".join([
        "Inputs tilted by less than 90° (`--roughly-upright z`), the paper's hemisphere rotations, on Sweet "
        "Home 3D's default catalog, which no model trained on:",
        "",
        table(["clouds", "rotations", "n", "within 15°", "15° / 10° / 5°", "do nothing", "oracle"],
              _eval_suite_rows(d, lambda r: f"{r['on']} ({r['data'].split(':')[-1]})")),
        "",
        provenance(d, [f])])


def orient_axis_aligned() -> str:
    out = ["Files in their stored frame (up is one of their six signed axes: exported with another up convention, "
           "on a side or upside down), turned by the 24 rotations between axes. By default the tool takes such a "
           "frame as evidence and chooses among the axes (the report's `axis_frame`); `--axis-aligned` says so "
           "for every file.", ""]
    for f, what in (("orient_files_cube_default.json", "default mode"),
                    ("orient_files_axis_aligned.json", "`--axis-aligned`")):
        d = load(f)
        note = f" (frame evidence for {d['axis_frame_files']} of the files)" if d.get("axis_frame_files") is not None else ""
        out += [f"**{what}**{note}:", "",
                table(["files", "n", "right", "right or an alternative", "do nothing", "best PCA axis"],
                      _orient_files_rows(d)), "", provenance(d, [f]), ""]
    return "\n".join(out).rstrip()


def mean_worst(b: dict, k: str) -> str:
    """``mean / worst (collection)`` of a yardstick summary's entry ``k`` (``by_scan[scan]``), or –."""
    return f"{f3(b[k]['mean_acc15'])} / {f3(b[k]['worst_acc15'])} ({b[k]['worst']})" if k in b else "–"


def cross_collection() -> str:
    f = "cross_collection.json"
    d = load(f)
    rows = []
    for c in d["collections"]:
        m = c["model"]
        lo, hi = c["model"].get("ci95") or wilson(m["acc15"], c["n_shapes"])
        cal = c.get("calibrated", {}).get("ece")
        rows.append([c["name"], c["scan"], c["n_shapes"], f"**{m['acc15']:.3f}** [{lo:.2f}, {hi:.2f}]",
                     f"{m['acc10']:.3f} / {m['acc5']:.3f}", f3(c.get("ceiling")),
                     f3(c.get("shipped_tool", {}).get("acc15")), f3(c.get("shipped_before", {}).get("acc15")),
                     f3(c.get("do_nothing", {}).get("acc15")), f3(c.get("resting_face", {}).get("acc15")), f3(cal)])
    by_scan = d.get("by_scan", {})
    # where the ranker beats what the tool gives today, on the mean and the worst collection (issue 31's rule)
    wins = {scan: b["model"]["mean_acc15"] > b["shipped_tool"]["mean_acc15"]
            and b["model"]["worst_acc15"] > b["shipped_tool"]["worst_acc15"]
            for scan, b in by_scan.items() if "shipped_tool" in b}
    kind = {"complete": "complete clouds", "partial": "partial scans"}
    verdict = ("It beats the tool on both the mean and the worst collection of "
               + " and ".join(kind.get(s, s) for s, w in wins.items() if w) + "; " if any(wins.values()) else "")
    lost = [s for s, w in wins.items() if not w]
    verdict += (f"it does not on {' and '.join(kind.get(s, s) for s in lost)}." if lost else
                "it wins on every kind of cloud.")
    speed, files = ranker_speed(), [f]
    if speed:
        files.append("orient_files_ranker.json")
        verdict += (f" It is `python -m upright_jax.orient --ranker`, not the default: {speed['files']} meshes took "
                    f"{speed['ranker']:.0f} s through the command line against {speed['tool']:.0f} s without it, in "
                    f"the same run (the tool's budget is 20 s). Through the command line on test meshes neither "
                    "model trained on, within 15°, with and without it: "
                    + "; ".join(f"{label.split(',')[0].removesuffix(' test')} ({n} files) {a:.3f} "
                                f"[{wilson(a, n)[0]:.2f}, {wilson(a, n)[1]:.2f}] against {b:.3f} "
                                f"[{wilson(b, n)[0]:.2f}, {wilson(b, n)[1]:.2f}]"
                                for label, n, a, b in speed["meshes"])
                    + f" (`{speed['command']}`; {speed['machine']}).")
    eces = [c["calibrated"]["ece"] for c in d["collections"] if "calibrated" in c]
    if eces:
        verdict += (f" Its `p_correct` (calibrated on the other collections' answers) is off by {min(eces):.2f} to "
                    f"{max(eces):.2f} (expected calibration error per left-out set; the target is 0.05).")

    out = [
        "Leave one collection out, the yardstick for kinds of shapes never seen: each collection is tested whole "
        "(at most 300 clouds) by the candidate ranker (`upright_jax/candidates.py`: candidate ups from the hull, "
        "the principal axes and the classifier's modes, ranked by gradient-boosted trees on their physics, their "
        "profile above and below, the classifier's mass over eight views and the tool's own answer) trained on the other "
        "collections' train splits; uniform random rotations, within 15°. \"The tool\" is what "
        "`python -m upright_jax.orient` gives by default (the shipped model, TTA 4), \"classifier\" the same model "
        "at TTA 1, whose features the ranker reads; it trained on Sweet Home 3D's and 0 A.D.'s train splits, so "
        "its figures there are not on unseen kinds. " + verdict,
        "",
        table(["left out", "clouds", "shapes", "ranker within 15° [95 %]", "10° / 5°", "ceiling", "the tool",
               "classifier", "do nothing", "hull's resting face", "ECE of p_correct"], rows),
        "",
        table(["clouds", "ranker mean / worst", "the tool mean / worst", "classifier mean / worst",
               "candidates hold the truth (mean / worst)"],
              [[scan, mean_worst(b, "model"), mean_worst(b, "shipped_tool"), mean_worst(b, "shipped_before"),
                f"{f3(b['candidate_oracle']['mean_acc15'])} / {f3(b['candidate_oracle']['worst_acc15'])}"]
               for scan, b in by_scan.items()]),
        "",
        provenance(d, files)]
    try:
        out += ["", cross_collection_cube()]
    except Missing:
        pass
    return "\n".join(out + ["", yardstick_ship()])


def ranker_speed() -> dict | None:
    """The command line's time on the same meshes with and without ``--ranker``, from one run of
    ``experiments/orient_files.py --ranker`` (None before it ran)."""
    try:
        d = load("orient_files_ranker.json")
    except Missing:
        return None
    runs = {bool(s.get("ranker")): s for s in d.get("speed", []) if s["tta"] == d["tta"]}
    if set(runs) != {False, True}:
        return None
    meshes = [(label, r["agent"]["n"], r["agent"]["acc15"], r["without_ranker"]["acc15"])
              for label, r in d["sets"].items() if label.endswith("meshes") and "without_ranker" in r]
    return {"files": runs[True]["files"], "ranker": runs[True]["seconds"], "tool": runs[False]["seconds"],
            "meshes": meshes, "machine": d["machine"], "command": d.get("command", "command not recorded")}


def cross_collection_cube() -> str:
    """Files as they come: the same yardstick with each shape's stored frame turned among the axes."""
    f = "cross_collection_cube.json"
    d = load(f)
    def ci(m, bold=False):
        if not m:
            return "–"
        v = f"**{m['acc15']:.3f}**" if bold else f"{m['acc15']:.3f}"
        return v + (f" [{m['ci95'][0]:.2f}, {m['ci95'][1]:.2f}]" if m.get("ci95") else "")

    rows = [[c["name"], c["scan"], f"{c['frame_evidence_share']:.2f}", ci(c["model"], True), ci(c.get("shipped_tool")),
             ci(c["axis_aligned_mode"]["model"]), ci(c["axis_aligned_mode"].get("shipped_tool")), f3(c.get("ceiling"))]
            for c in d["collections"]]
    by_scan = d["by_scan"]

    return "\n".join([
        "Files as they come: the same left-out collections in their stored frames, each shape turned by one of the 24 "
        "turns between signed axes (another up convention, on a side, upside down). The default mode answers among "
        "the signed axes where the cloud's own frame is evidence (the share of clouds in which it finds some; points "
        "only, so less than a mesh's faces give) and freely elsewhere; `--axis-aligned` answers among the axes always.",
        "",
        table(["left out", "clouds", "frame evidence", "ranker, default mode", "the tool, default mode",
               "ranker, --axis-aligned", "the tool, --axis-aligned", "ceiling"], rows),
        "",
        table(["clouds", "ranker, default mode", "the tool, default mode", "ranker, --axis-aligned",
               "the tool, --axis-aligned"],
              [[scan, mean_worst(b, "model"), mean_worst(b, "shipped_tool"), mean_worst(b, "axis_aligned_model"),
                mean_worst(b, "axis_aligned_shipped_tool")] for scan, b in by_scan.items()]),
        "",
        provenance(d, [f])])


def yardstick_ship() -> str:
    """The default ensemble against single classifiers, on the same seven collections."""
    f = "yardstick_ship.json"
    d = load(f)
    names = {"assets/models/orient#0 + assets/models/orient#1": "the default model (the ensemble)",
             "runs/orient_compose_ctrl_final": "`orient_0ad_ft2` alone (not shipped)",
             "assets/models/orient#1": "the default's second member alone (`orient_0ad_ft`)",
             "do nothing": "do nothing", "oracle": "oracle (the best direction)"}
    rows = []
    for key, label in names.items():
        m = d["models"][key]
        rows.append([label] + [f"{m[s]['mean']:.3f} / {m[s]['worst']:.3f} ({m[s]['worst_set'].split(':')[0]})"
                               for s in ("complete", "partial")])
    return "\n".join([
        f"The direction classifiers alone (no ranker) on the {len(d['sets'])} sets of the same seven collections "
        "(Sweet Home 3D's and 0 A.D.'s test splits, the other five whole), TTA 1, within 15°, mean / worst "
        "collection. A single classifier leads the default ensemble there, on the kinds the ensemble's first member "
        "never saw; it is not the default because it fell behind on furniture files through the command line "
        "and on MegaGlest's units and statues (`configs/orient_0ad_ft2.py`, `docs/history.md`):", "",
        table(["classifier", "complete clouds", "partial scans"], rows), "",
        provenance(d, [f])])


def review() -> str:
    f = "review_demo.json"
    d = load(f)
    s = d["summary"]

    def cell(x):
        lo, hi = x["ci95"]
        return f"{x['rate']:.3f} [{lo:.2f}, {hi:.2f}] ({x['k']} of {x['n']})"

    rows = [["files a person looks at (flagged, p_correct < 0.5)", cell(s["flagged_share"])],
            ["right without a review (the answer)", cell(s["answer"])],
            ["**right after reviewing the flagged files**", cell(s["after_review"])],
            ["right if every file is reviewed (answer or an alternative)", cell(s["answer_or_alternative"])],
            ["do nothing", cell(s["do_nothing"])]]
    return "\n".join([f"{d['inputs']}, turned at random, right = within {d['right_within_deg']:g}°:", "",
                      table(["", "rate [95 %] (count)"], rows), "", provenance(d, [f], "python experiments/review_demo.py")])


TABLE1_FILES = ("table1_procedural_quick.json", "table1_procedural_local.json", "table1_sh3d_quick.json",
                "table1_sh3d_local.json", "table1_sh3d_local512.json")


def table1() -> str:
    out = ["The paper's Table 1: each model trained on one scan type's train split and tested on the same scan "
           "type's test split; hemisphere rotations for complete and partial clouds, single scans as scanned. "
           "Each file's other cells (every model on every test split) are in its `.md` beside it.", ""]
    rows = []
    for f in TABLE1_FILES:
        try:
            d = load(f)
        except Missing:
            continue
        paper = d.get("paper", {})
        for r in d["results"]:
            if r["test_scan"] != r["trained_on"] or r["train_source"] not in r["test_source"]:
                continue
            p = paper.get(r["trained_on"], {}).get(r["model"])
            rows.append([f"`{f}`", r["model"], r["tested_on"], r["n"], acc(r["agent"], bold=True), accs(r["agent"]),
                         accs(r["identity"]), accs(r["oracle"]), " / ".join(f3(x) for x in p) if p else "–"])
        out_prov = provenance(d, [f])
        out.append(out_prov)
    head = ["file", "model", "trained and tested on", "n", "within 15°", "15° / 10° / 5°", "do nothing",
            "oracle", "paper (ShapeNet)"]
    return "\n".join([*out[:2], table(head, rows), "", *out[2:]])


def table3() -> str:
    f = "table3_procedural_quick.json"
    d = load(f)
    rows = [[r["strategy"], r["what"], r["num_actions"], acc(r["agent"], bold=True), accs(r["agent"]),
             accs(r["identity"]), accs(r["oracle"]), " / ".join(f3(x) for x in d["paper"].get(r["strategy"], []))]
            for r in d["results"]]
    return "\n".join([
        f"The paper's Table 3 (angle-step strategies), trained on the procedural single-scan train split, tested on "
        f"{d['tested_on']}:", "",
        table(["strategy", "steps", "actions", "within 15°", "15 / 10 / 5", "do nothing", "its oracle", "paper"], rows),
        "", provenance(d, [f])])


def fig3() -> str:
    f = "fig3_omega_quick.json"
    d = load(f)
    rows = [[f"{r['omega']:g}°", " / ".join(f"{m:.3f} ± {s:.3f}" for m, s in zip(r["agent_mean"], r["agent_std"])),
             " / ".join(f3(x) for x in r["identity"]), " / ".join(f3(x) for x in r["oracle"]), len(r["seeds"])]
            for r in d["rows"]]
    return "\n".join([
        f"The paper's Figure 3 (the step ω), trained on {d['trained_on']}, tested on {d['tested_on']}; "
        "within 15° / 10° / 5°, mean ± std over seeds:", "",
        table(["ω", "agent", "do nothing", "its oracle", "seeds"], rows), "", provenance(d, [f])])


def bench() -> str:
    f = "bench_train.json"
    d = load(f)
    rows = []
    for r in d["rows"]:
        rows.append([r["config"], f"{r.get('encoder_type', 'pointnet')} {r.get('encoder', '')}", r["n_points"], r["batch"],
                     f"{r['env_steps_per_s']:.0f}", f"{r.get('achieved_gflops', float('nan')):.0f}",
                     f"{r['achieved_gflops'] / d['matmul_gflops']:.2f}" if r.get("achieved_gflops") else "–"])
    return "\n".join([
        f"Training throughput in one run (matrix-product rate of this machine in the same run: "
        f"{d['matmul_gflops']:.0f} GFLOP/s; devices {', '.join(d.get('devices', []))}). `vn`, `frame` and `direction` "
        "are the encode-once agents (`model.encoder_type`: Vector Neurons, a PointNet on the cloud's principal frame, "
        "or the direction classifier's distribution over up directions; the cloud encoded once per episode, its "
        "features turned by each step's rotation). Only the last is as accurate as the PointNet agent at a "
        "comparable update count (`results/quick_vn.md`, `results/quick_frame.md`, "
        "`results/quick_direction_agent.md`). Compare rows only within one run: this machine kind's speed varies."
        + (f" {d['note']}" if d.get("note") else ""), "",
        table(["config", "encoder", "points", "batch", "env steps/s", "GFLOP/s", "of matmul rate"], rows), "",
        provenance(d, [f], "python experiments/bench_train.py")])


def grasp() -> str:
    for f in ("grasp_place_arm.json", "grasp_place.json"):
        try:
            d = load(f)
            break
        except Missing:
            continue
    else:
        raise Missing("grasp_place.json")
    other_file = f.replace(".json", "_seed1.json")
    try:
        other = load(other_file)
    except Missing:
        other = None
    out = []
    paper = d.get("paper", {})
    cells = list(paper) or ["grasp+/place+"]
    tries = next((s.get("max_attempts") for s in d["sets"].values() if s.get("first_attempt")), None)

    def cell(s, est, c, v):  # the upright rate with its 95 % interval where the file has one
        ci = (s.get("ci95") or {}).get(est) if c == "grasp+/place+" else None
        return f3(v) + (f" [{ci[0]:.3f}, {ci[1]:.3f}]" if v is not None and ci and ci[0] is not None else "")

    for key, s in d["sets"].items():
        first = s.get("first_attempt") or {}
        rows = [[est] + [cell(s, est, c, rates.get(c)) for c in cells] + ([f3(first[est]["success"])] if tries else [])
                for est, rates in s["rates"].items()]
        rows.append(["paper"] + [f3(paper.get(c)) for c in cells] + (["–"] if tries else []))
        out += [f"**{s.get('title', key)}** ({s['n_cases']} cases; unsettled before the scan: {s.get('unsettled', 0)})", "",
                table(["up from"] + cells + (["grasp+/place+, first attempt"] if tries else []), rows), ""]
        o = other["sets"].get(key) if other else None
        if o:  # the same experiment on a second draw of the poses (another seed)
            out += [f"A second draw of these poses (seed {other.get('seed')}, {o['n_cases']} cases, "
                    f"`results/{other_file}`): "
                    + ", ".join(f"{est} {cell(o, est, 'grasp+/place+', v)}" for est, v in o["success"].items()) + ".", ""]
    regrasp = any(s.get("regrasp") for s in d["sets"].values())
    what = ("" if not tries else f" Up to {tries} attempts per case: after a failure before the release the arm backs "
            "off, the object settles where it was left and is scanned again"
            + ("; when no grasp can set the object upright in one move, an attempt lays it on its side first "
               "(a regrasp)." if regrasp else "."))
    return "\n".join(["Grasp-and-place success in MuJoCo (up vector from each source; `grasp+`/`place+`: "
                      "the grasp/placement uses the up vector)" + (("." + what) if what else ":"), "", *out,
                      provenance(d, [f])])


SECTIONS = {
    "main_job": ("The main job", main_job),
    "orient_any_pose": ("Files in any pose", orient_any_pose),
    "orient_roughly_upright": ("Roughly upright files", orient_roughly_upright),
    "orient_axis_aligned": ("Files exported with another up axis", orient_axis_aligned),
    "review": ("The review page", review),
    "cross_collection": ("Collections never seen in training", cross_collection),
    "table1": ("Table 1: scan types and BaseNet", table1),
    "table3": ("Table 3: angle-step strategies", table3),
    "fig3": ("Figure 3: the step size", fig3),
    "bench": ("Training throughput", bench),
    "grasp": ("Grasp-and-place", grasp),
}


def section(name: str) -> str:
    try:
        return SECTIONS[name][1]()
    except Missing as e:
        return f"_Not measured yet: `results/{e}` is missing._"


def results_page() -> str:
    out = ["# Results", "",
           "Generated by `python experiments/report.py` from the committed files under `results/`; do not edit by "
           "hand. Every accuracy is within the named angle of the true up, with its 95 % interval in brackets "
           "(Wilson's, over the clouds counted).", ""]
    for name, (title, _) in SECTIONS.items():
        out += [f"## {title}", "", section(name), ""]
    return "\n".join(out).rstrip() + "\n"


MARKER = re.compile(r"(<!-- results:(\w+) -->\n)(.*?)(<!-- /results:\2 -->)", re.S)


def fill_readme(text: str) -> str:
    def sub(m):
        if m.group(2) not in SECTIONS:
            raise SystemExit(f"README.md: unknown results section {m.group(2)!r}; known: {', '.join(SECTIONS)}")
        return m.group(1) + section(m.group(2)) + "\n" + m.group(4)
    return MARKER.sub(sub, text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="compare with the committed files instead of writing")
    ap.add_argument("--readme", default=os.path.join(REPO, "README.md"))
    ap.add_argument("--out", default=os.path.join(REPO, "docs", "results.md"))
    ap.add_argument("--smoke", action="store_true", help="write the page and a copy of the README, filled, into a "
                    "temporary folder (or --out's), leaving the committed ones alone (tests/test_smoke.py)")
    args = ap.parse_args(argv)
    if args.smoke:
        import shutil
        import tempfile

        if args.out == ap.get_default("out"):
            args.out = os.path.join(tempfile.mkdtemp(prefix="upright_smoke_report_"), "results.md")
        copy = os.path.join(os.path.dirname(os.path.abspath(args.out)), "README.md")
        os.makedirs(os.path.dirname(copy), exist_ok=True)
        shutil.copy(args.readme, copy)
        args.readme = copy
        print(f"smoke run: outputs go to {os.path.dirname(copy)}", flush=True)
    with open(args.readme) as f:
        readme = f.read()
    want = {args.out: results_page(), args.readme: fill_readme(readme)}
    stale = []
    for path, text in want.items():
        have = open(path).read() if os.path.exists(path) else None
        if have != text:
            stale.append(path)
            if not args.check:
                os.makedirs(os.path.dirname(path), exist_ok=True)
                tmp = path + ".tmp"
                with open(tmp, "w") as f:
                    f.write(text)
                os.replace(tmp, path)
    if args.check and stale:
        print("out of date (run python experiments/report.py): " + ", ".join(os.path.relpath(p, REPO) for p in stale),
              file=sys.stderr)
        return 1
    print(("up to date: " if not stale else "wrote: ") + ", ".join(os.path.relpath(p, REPO) for p in (stale or want)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
