"""Grasp-and-place in MuJoCo (issue 10): the paper's Table 5, with upright-guided grasp selection
and placement.

    python experiments/grasp_place.py [--checkpoint DIR] [--sets bottles objects] [--quick | --cases N]
           [--workers 2] [--tta 4] [--oracle-normals] [--out results/grasp_place] [--frames PNG | --no-frames]

Per object set (10 objects × 7 turns θ = 0, 30, ..., 180 about the vertical: 70 cases), the 2×2
table of the paper's Table 5 (grasp without / with upright × place without / with upright) for
the model's up estimate, and the same with the ground-truth up and with the PCA-axis baseline.
Every case's outcome and failure reason go to ``<out>.json`` and ``<out>.md``; a keyframe strip of
a few episodes goes to ``--frames`` (default ``<out>_frames.png``): the run writes nothing outside
its ``--out``.  See ``upright_jax/grasp/run.py`` for the episode.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path[:0] = [REPO, HERE]

from upright_jax.grasp.render import use_offscreen_gl  # noqa: E402

use_offscreen_gl()  # before mujoco is imported anywhere

import numpy as np  # noqa: E402

import paper_common  # noqa: E402

from upright_jax.grasp import grasps as GR  # noqa: E402
from upright_jax.grasp import run as RN  # noqa: E402
from upright_jax.grasp import scene as S  # noqa: E402
from upright_jax.grasp.perception import ModelUp, PCAUp, TruthUp, angle_deg  # noqa: E402

CELLS = ("grasp-/place-", "grasp-/place+", "grasp+/place-", "grasp+/place+")
CELL_TITLES = {"grasp-/place-": "grasp w/o, place w/o", "grasp-/place+": "grasp w/o, place with",
               "grasp+/place-": "grasp with, place w/o", "grasp+/place+": "grasp with, place with"}
PAPER = {"grasp-/place-": 0.143, "grasp+/place-": 0.257, "grasp-/place+": 0.300, "grasp+/place+": 0.486}
SET_TITLES = {"bottles": "bottles", "objects": "other objects (mugs, cups, lamps, cabinets)"}


def default_checkpoint():
    for c in (os.path.join(REPO, "assets", "models", "orient"), os.path.join(REPO, "runs", "orient")):
        if os.path.isdir(c):
            return c
    return None


def build_parser():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", default=None,
                   help="the up model: a run directory or checkpoint folder (default: assets/models/orient, "
                        "else runs/orient)")
    p.add_argument("--which", default="best", choices=("best", "latest"))
    p.add_argument("--tta", type=int, default=4, help="test-time copies of each scan for the model (default 4)")
    p.add_argument("--sets", nargs="+", default=["bottles", "objects"], choices=("bottles", "objects"))
    p.add_argument("--quick", action="store_true", help="a short run: 8 cases per set")
    p.add_argument("--cases", type=int, default=None, help="cases per set (spread over the objects; default all 70)")
    p.add_argument("--workers", type=int, default=2, help="threads simulating episodes (default 2)")
    p.add_argument("--oracle-normals", action="store_true",
                   help="ORACLE: sample grasps with the mesh's normals at the scanned points instead of the scan's")
    p.add_argument("--sh3d-root", default="auto", help="Sweet Home 3D furniture (for its bottles); '' for none")
    p.add_argument("--out", default=os.path.join(REPO, "results", "grasp_place"),
                   help="results prefix: writes <out>.json and <out>.md")
    p.add_argument("--frames", default=None, help="keyframe strip PNG (default <out>_frames.png, beside the results)")
    p.add_argument("--no-frames", action="store_true", help="skip the keyframe strip")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--smoke", action="store_true",
                   help="seconds, no real data: procedural bottles only, 2 cases, TTA 1, no keyframe strip unless "
                        "--frames is given; the results to a temporary folder unless given (what the tests run)")
    return p


def pick_cases(n_objects: int, thetas, n: int | None):
    """(object index, θ) pairs: all, or ``n`` spread over the objects and the turns."""
    pairs = [(o, t) for o in range(n_objects) for t in thetas]
    if n is None or n >= len(pairs):
        return pairs
    order = [(o, thetas[(o * 3 + k) % len(thetas)]) for k in range(len(thetas)) for o in range(n_objects)]
    return sorted(order[:n], key=lambda p: (p[0], p[1]))


def _round(v, d=4):
    return [round(float(x), d) for x in np.ravel(v)]


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.smoke:
        args.sets, args.sh3d_root, args.tta, args.no_progress = ["bottles"], "", 1, True
        args.cases = args.cases or 2
        if args.frames is None:
            args.no_frames = True  # no keyframe strip unless asked for
        if args.out == parser.get_default("out"):
            args.out = os.path.join(paper_common.smoke_out("grasp_place"), "grasp_place")
    if args.frames is None:
        args.frames = args.out + "_frames.png"
    t_start = time.perf_counter()
    progress = not args.no_progress
    ckpt = args.checkpoint or default_checkpoint()
    if ckpt is None or not os.path.exists(ckpt):
        print(f"error: no up model: {ckpt or 'assets/models/orient and runs/orient are missing'}; "
              "pass --checkpoint RUN_DIR", file=sys.stderr)
        return 2
    n_cases = 8 if args.quick and args.cases is None else args.cases
    spec = GR.GripperSpec.from_xml()
    estimators = {"model": ModelUp(ckpt, which=args.which, tta=args.tta, seed=args.seed),
                  "ground truth": TruthUp(),
                  "PCA axis": PCAUp()}
    try:
        model_info = estimators["model"].describe()
    except Exception as e:  # noqa: BLE001 - a checkpoint that does not load: say which and why
        print(f"error: the up model at {ckpt} did not load: {e}", file=sys.stderr)
        return 2
    print(f"up model: {model_info}")

    # ---- objects, scenes and cases
    timings = {}
    sets = {}
    t = time.perf_counter()
    for set_name in args.sets:
        specs, notes = RN.object_specs(set_name, args.sh3d_root)
        objs = RN.prepare_objects(specs, workers=args.workers, progress=progress)
        scenes = [S.Scene(o) for o in objs]
        pairs = pick_cases(len(objs), RN.THETAS, n_cases)

        def _case(pair, set_name=set_name, scenes=scenes):
            o, th = pair
            return RN.make_case(set_name, o, scenes[o], th, spec, seed=args.seed, oracle_normals=args.oracle_normals)

        cases = RN.threaded(_case, pairs, args.workers, f"{set_name}: settle, scan, sample", progress)
        sets[set_name] = dict(specs=specs, notes=notes, objs=objs, cases=cases)
        for n in notes:
            print(f"note ({set_name}): {n}")
    timings["objects_and_cases_s"] = time.perf_counter() - t

    # ---- up estimates: every scan through each estimator at once
    t = time.perf_counter()
    all_cases = [c for s in sets.values() for c in s["cases"]]
    ups = {name: est([c.scan for c in all_cases]) for name, est in estimators.items()}
    timings["up_estimates_s"] = time.perf_counter() - t

    # ---- plans (shared episodes are run once)
    episodes, index = [], {}
    plans = []  # (case, estimator, cell, episode key, selection info)
    for ci, case in enumerate(all_cases):
        g_free, info_free = GR.select_grasp(case.candidates)
        for name in estimators:
            up = ups[name][ci]
            g_up, info_up = GR.select_grasp(case.candidates, case.scan.points, up, spec)
            for cell in CELLS:
                g, info = (g_up, info_up) if cell.startswith("grasp+") else (g_free, info_free)
                place = "upright" if cell.endswith("place+") else "level"
                gid = None if g is None else id(g)
                key = (ci, gid, place, tuple(np.round(up, 6)) if place == "upright" else None)
                if key not in index:
                    index[key] = len(episodes)
                    episodes.append((case, RN.Plan(g, place, up if place == "upright" else None, case.scan.true_up)))
                plans.append((ci, name, cell, index[key], info, g))
    t = time.perf_counter()
    results = RN.threaded(lambda e: RN.run_episode(e[0], e[1], spec), episodes, args.workers,
                          f"episodes ({len(episodes)})", progress)
    timings["episodes_s"] = time.perf_counter() - t

    # ---- tables and records
    report = {"date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
              "command": paper_common.command_line(__file__, argv),
              "checkpoint": ckpt, "model": model_info, "workers": args.workers,
              "oracle_normals": bool(args.oracle_normals), "n_episodes": len(episodes),
              "success_deg": RN.SUCCESS_DEG, "post_release_steps": RN.POST_RELEASE_STEPS,
              "paper": PAPER, "sets": {}}
    offset = 0
    for set_name, s in sets.items():
        cases = s["cases"]
        rec_cases = []
        table = {name: {cell: [] for cell in CELLS} for name in estimators}
        reasons = {name: {cell: {} for cell in CELLS} for name in estimators}
        for k, case in enumerate(cases):
            ci = offset + k
            rc = {"key": case.key, "object": case.name, "theta_deg": case.theta, "settled": case.settled,
                  "n_points": len(case.scan), "n_candidates": len(case.candidates),
                  "true_up": _round(case.scan.true_up), "estimates": {}}
            for name in estimators:
                u = ups[name][ci]
                rc["estimates"][name] = {"up": _round(u), "error_deg": round(angle_deg(u, case.scan.true_up), 2),
                                         "cells": {}}
            rec_cases.append(rc)
        for ci, name, cell, ei, info, g in plans:
            if not (offset <= ci < offset + len(cases)):
                continue
            r = results[ei]
            table[name][cell].append(bool(r["success"]))
            reasons[name][cell][r["reason"]] = reasons[name][cell].get(r["reason"], 0) + 1
            rec_cases[ci - offset]["estimates"][name]["cells"][cell] = dict(
                r, selection=info, grasp=None if g is None else g.to_dict())
        offset += len(cases)
        rates = {name: {cell: (float(np.mean(v)) if v else None) for cell, v in tab.items()} for name, tab in table.items()}
        errs = {name: np.array([rc["estimates"][name]["error_deg"] for rc in rec_cases]) for name in estimators}
        report["sets"][set_name] = {
            "title": SET_TITLES[set_name], "n_cases": len(cases), "notes": s["notes"],
            "objects": [{"name": o.name, "category": o.category, "collision": o.collision, "pieces": len(o.pieces),
                         "mass_kg": round(o.mass, 4), "scale": round(o.scale, 4),
                         "extents_m": _round(o.extents, 4)} for o in s["objs"]],
            "rates": rates, "reasons": reasons,
            "up_error": {n: {"mean_deg": round(float(e.mean()), 2), "median_deg": round(float(np.median(e)), 2),
                             "within15": round(float(np.mean(e <= 15.0)), 4)} for n, e in errs.items()},
            "unsettled": int(sum(not c.settled for c in cases)),
            "cases": rec_cases}
    timings["total_s"] = time.perf_counter() - t_start
    report["timings_s"] = {k: round(v, 1) for k, v in timings.items()}

    text = format_report(report)
    print(text)
    write_results(report, text, args.out)
    if not args.no_frames:
        try:
            t = time.perf_counter()
            render_frames(sets, ups, all_cases, spec, args.frames)
            print(f"keyframes: {args.frames} ({time.perf_counter() - t:.1f} s)")
        except Exception as e:  # noqa: BLE001 - rendering is optional: say why it was skipped
            print(f"keyframes skipped: {type(e).__name__}: {e} (MUJOCO_GL={os.environ.get('MUJOCO_GL')}; "
                  "see the README: EGL through Mesa, or apt-get install -y libosmesa6 and MUJOCO_GL=osmesa)")
    print(f"total time: {time.perf_counter() - t_start:.1f} s ({args.workers} workers)")
    return 0


def format_report(rep: dict) -> str:
    lines = []
    for set_name, s in rep["sets"].items():
        r = s["rates"]
        n = s["n_cases"]
        m = r["model"]
        f = lambda x: "  -  " if x is None else f"{x:.3f}"  # noqa: E731
        oracle = " [ORACLE normals: the mesh's, not the scan's]" if rep["oracle_normals"] else ""
        lines += ["", f"== {s['title']}: {n} cases, placement success (up within {rep['success_deg']:g}° of +Z){oracle}",
                  "   model's up           | grasp w/o upright | grasp with upright",
                  f"   place w/o upright    | {f(m['grasp-/place-']):>17} | {f(m['grasp+/place-']):>18}",
                  f"   place with upright   | {f(m['grasp-/place+']):>17} | {f(m['grasp+/place+']):>18}",
                  "",
                  "   up estimate      | G-/P-  | G-/P+  | G+/P-  | G+/P+  | up error mean / median, <=15°"]
        for name in r:
            e = s["up_error"][name]
            lines.append(f"   {name:<16} | " + " | ".join(f(r[name][c]) for c in
                         ("grasp-/place-", "grasp-/place+", "grasp+/place-", "grasp+/place+"))
                         + f" | {e['mean_deg']:.1f}° / {e['median_deg']:.1f}°, {e['within15']:.3f}")
        p = rep["paper"]
        lines.append(f"   paper (Table 5)  | {p['grasp-/place-']:.3f}  | {p['grasp-/place+']:.3f}  | "
                     f"{p['grasp+/place-']:.3f}  | {p['grasp+/place+']:.3f}  |")
        if set_name == "bottles":
            lines.append("   " + goals_line(s))
        lines.append("   failures (G+/P+): " + ", ".join(
            f"{name}: " + (", ".join(f"{k} {v}" for k, v in sorted(s["reasons"][name]["grasp+/place+"].items(),
                                                                  key=lambda kv: -kv[1]) if k != "success") or "none")
            for name in r))
    t = rep["timings_s"]
    lines.append("")
    lines.append(f"episodes: {rep['n_episodes']}; time: objects and cases {t['objects_and_cases_s']} s, "
                 f"up estimates {t['up_estimates_s']} s, episodes {t['episodes_s']} s, total {t['total_s']} s")
    return "\n".join(lines)


GOALS = {"model": 0.80, "ground truth": 0.95}


def goals_line(s: dict) -> str:
    """The issue's goals on the bottles: grasp and place with upright >= 0.80, ground truth >= 0.95."""
    out = []
    for name, goal in GOALS.items():
        v = s["rates"][name]["grasp+/place+"]
        ok = v is not None and v >= goal
        out.append(f"{name} G+/P+ {'-' if v is None else f'{v:.3f}'} (goal >= {goal:.2f}: {'met' if ok else 'MISSED'})")
    return "goals: " + "; ".join(out) + ("" if s["n_cases"] == 70 else f" [{s['n_cases']} cases, not the full 70]")


def format_markdown(rep: dict) -> str:
    out = [f"# Grasp-and-place (issue 10), {rep['date']}", "",
           f"`{rep['command']}`; up model `{rep['checkpoint']}`"
           + f" ({rep['model'].get('dir', '')}, tta "
           f"{rep['model'].get('tta')}); {rep['n_episodes']} episodes on {rep['workers']} threads in "
           f"{rep['timings_s']['total_s']} s." + (" **ORACLE normals.**" if rep["oracle_normals"] else ""), ""]
    for set_name, s in rep["sets"].items():
        r = s["rates"]
        f = lambda x: "–" if x is None else f"{x:.3f}"  # noqa: E731
        out += [f"## {s['title']} ({s['n_cases']} cases)", "",
                "| up estimate | grasp w/o, place w/o | grasp w/o, place with | grasp with, place w/o | grasp with, place with | up error mean / median, ≤15° |",
                "|---|---|---|---|---|---|"]
        for name in r:
            e = s["up_error"][name]
            out.append(f"| {name} | " + " | ".join(f(r[name][c]) for c in CELLS)
                       + f" | {e['mean_deg']:.1f}° / {e['median_deg']:.1f}°, {e['within15']:.3f} |")
        p = rep["paper"]
        out.append("| paper, Table 5 | " + " | ".join(f"{p[c]:.3f}" for c in CELLS) + " | |")
        if set_name == "bottles":
            out += ["", goals_line(s)]
        out += ["", "Failure reasons (counts):", "", "| up estimate | cell | reasons |", "|---|---|---|"]
        for name in r:
            for c in CELLS:
                rs = s["reasons"][name][c]
                out.append(f"| {name} | {CELL_TITLES[c]} | " + ", ".join(f"{k} {v}" for k, v in sorted(
                    rs.items(), key=lambda kv: -kv[1])) + " |")
        out += ["", "Objects: " + "; ".join(f"{o['name']} ({o['collision']}, {o['pieces']} pieces, {o['mass_kg']} kg)"
                                            for o in s["objects"]), ""]
        if s["notes"]:
            out += ["Notes: " + "; ".join(s["notes"]), ""]
        out += ["| case | up error (model / PCA) | model G+/P+ | truth G+/P+ | G-/P- |", "|---|---|---|---|---|"]
        for c in s["cases"]:
            em, et, ep = c["estimates"]["model"], c["estimates"]["ground truth"], c["estimates"]["PCA axis"]
            cell = lambda e, k: e["cells"].get(k, {}).get("reason", "")  # noqa: E731
            out.append(f"| {c['key']} | {em['error_deg']:.1f}° / {ep['error_deg']:.1f}° | {cell(em, 'grasp+/place+')} | "
                       f"{cell(et, 'grasp+/place+')} | {cell(em, 'grasp-/place-')} |")
        out.append("")
    return "\n".join(out)


def write_results(rep: dict, text: str, prefix: str) -> None:
    from upright_jax.data.dataset import atomic_write

    def _json(tmp):
        with open(tmp, "w") as f:
            json.dump(rep, f, indent=1)

    def _md(tmp):
        with open(tmp, "w") as f:
            f.write(format_markdown(rep))

    atomic_write(prefix + ".json", _json)
    atomic_write(prefix + ".md", _md)
    print(f"results: {prefix}.json, {prefix}.md")


def render_frames(sets, ups, all_cases, spec, path, n_rows: int = 3):
    """Re-run a few model G+/P+ episodes with a renderer attached and save the strip."""
    from upright_jax.grasp import render as RD

    rows = []
    picks = []  # two bottles and one other object where there are (distinct objects, varied turns)
    quota = {"bottles": n_rows - 1, "objects": 1} if len(sets) > 1 else {k: n_rows for k in sets}
    for set_name, s in sets.items():
        seen = set()
        for c in sorted(s["cases"], key=lambda c: (abs(c.theta - 90.0) > 45.0, c.obj_index)):
            if len([p for p in picks if p.set_name == set_name]) < quota.get(set_name, 0) and c.obj_index not in seen:
                picks.append(c)
                seen.add(c.obj_index)
    for case in picks:
        ci = all_cases.index(case)
        up = ups["model"][ci]
        g, _ = GR.select_grasp(case.candidates, case.scan.points, up, spec)
        rend = RD.KeyframeRenderer(case.scene.model, follow_body=case.scene.object_body)
        frames = {}
        ep = RN.Episode(case.scene, case.state, RN.Plan(g, "upright", up, case.scan.true_up), case.scan.points, spec,
                        record=lambda label, d: frames.__setitem__(label, rend.frame(d)))
        d0 = ep._restore()
        keys = None if g is None else g.keypoints(spec, g.opening)
        frames["scan"] = rend.frame(d0, points=case.scan.points, up=up, up_origin=case.scan.points.mean(0),
                                    grasp_keys=keys)
        res = ep.run()
        blank = np.full_like(frames["scan"], 255)
        row = []
        for ph in RD.PHASES:
            img = frames.get(ph, blank)
            txt = f"{case.key}: scan" if ph == "scan" else (ph if ph != "settle" else f"settle: {res['reason']}")
            row.append(RD.label(img, txt))
        rows.append(row)
        rend.close()
    if rows:
        RD.save_strip(rows, path)


if __name__ == "__main__":
    sys.exit(main())
