"""Grasp-and-place with a real arm, from a partial scan, on objects the model never saw (issue 34).

    python experiments/grasp_arm.py [--checkpoint DIR] [--quick | --smoke] [--drops K] [--attempts 3]
           [--workers 2] [--out results/grasp_place_arm] [--frames PNG | --no-frames] [--cache DIR]

The Franka Panda of ``gymnasium-robotics`` carries the parallel-jaw gripper on its flange, under
gravity, with its joint limits, driven through its joint position actuators by inverse kinematics
(``upright_jax/grasp/arm.py``).  A grasp whose whole episode the arm cannot reach is rejected by the
selection's filter, like one that would hit the table, and counted.

Two object sets, both of objects no shipped model trained on (named in the results):

- ``bottles``: the paper's 70 cases: 10 bottles × 7 turns about the vertical (0, 30, ..., 180°),
  lying on the table.  The bottles: the Sweet Home 3D furniture's test-split spray bottle and nine
  procedural bottles of the test split.
- ``arbitrary``: bottles and other graspable objects (test-split Sweet Home 3D glasses and lamp,
  Sweet Home 3D's own default catalog, procedural test-split cups and mugs), each dropped ``--drops``
  times from a random orientation and settled by physics until at rest.

Rows per set (success: the object at rest with its up within 15° of +Z after the 200 control steps
that follow the release):

- place as-is: the most confident reachable grasp, set down level (no upright);
- model, ground truth, PCA axis: upright-guided grasp and upright placement, the up and the grasps
  from the partial scan of the scene's depth camera (the paper's perception);
- model (full cloud): the same from the whole surface (points and face normals sampled on the mesh).

Each case gets up to ``--attempts`` tries (``arm_episode.run_with_retries``): after a failure before
the release the arm retraces its path to HOME, the object settles where it was left, and the depth
camera scans it again for a fresh up estimate and fresh grasps, passing over the candidates near a
grasp that failed.  When no reachable grasp can set the object upright in one move (it rests
upside down, say), the attempt is a *regrasp*: the arm lays the object on its side at the pick
point, in the camera's view (the estimated up horizontal), goes back to HOME, and the object settles and is scanned again for the next
attempt (``arm_episode.plan_regrasp``; ``--no-regrasp`` turns it off).  Regrasps count as
attempts.  The report gives the first attempt's rate beside the final one.

Writes only ``<out>.json``, ``<out>.md`` and (unless ``--no-frames``) ``--frames`` (default
``<out>_frames.png``).  CoACD decompositions are cached under ``--cache`` (default: the project's
``data/cache``; ``$UPRIGHT_JAX_CACHE`` if set).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path[:0] = [REPO, HERE]

from upright_jax.grasp.render import use_offscreen_gl  # noqa: E402

use_offscreen_gl()  # before mujoco is imported anywhere

import numpy as np  # noqa: E402

import paper_common  # noqa: E402

#: the paper's Table 5: grasp and place without the up vector (as-is), and both with it
PAPER = {"grasp-/place-": 0.143, "grasp+/place+": 0.486}
GOALS = {"bottles": {"model": 0.90, "ground truth": 0.95}, "arbitrary": {"model": 0.80}}
THETAS = tuple(range(0, 181, 30))

#: the test split of the procedural library (names bottle_0_k ... of split 2) and of the Sweet
#: Home 3D furniture, and Sweet Home 3D's default catalog (the application's jar)
PROC_TEST = {"bottle": (9, 31, 36, 47, 53, 59, 61, 67, 95), "cup": (0, 2, 42), "mug": (10, 5)}
SH3D_TEST = (("KatorLegaz.sh3f", "Kator Legaz#spray-bottle", "bottle"),
             ("KatorLegaz.sh3f", "Kator Legaz#highball-glass", "cup"),
             ("BlendSwap-CC-BY.sh3f", "Blend Swap CC-BY#cocktailGlass", "cup"),
             ("Scopia.sh3f", "Scopia#little_lamp2", "lamp"))
SH3D_DEFAULT = (("eTeks#lamp", "lamp"), ("eTeks#bedsideTable", "cabinet"), ("eTeks#flowers", "cup"))


def build_parser():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", default=None, help="the up model (default: assets/models/orient)")
    p.add_argument("--tta", type=int, default=4)
    p.add_argument("--sets", nargs="+", default=["bottles", "arbitrary"], choices=("bottles", "arbitrary"))
    p.add_argument("--drops", type=int, default=4, help="random drops per object in the arbitrary set (default 4)")
    p.add_argument("--quick", action="store_true", help="8 cases per set (about 3 minutes)")
    p.add_argument("--smoke", action="store_true",
                   help="one case, ground truth and PCA only, no model and no frames (seconds)")
    p.add_argument("--cases", type=int, default=None, help="cases per set (default: all)")
    p.add_argument("--attempts", type=int, default=None,
                   help="attempts per case: after a failure before the release the arm backs off, the object settles "
                        "where it was left and is scanned again (default arm_episode.ATTEMPTS, 3; 1: a single attempt)")
    p.add_argument("--no-regrasp", action="store_true",
                   help="no regrasps: when no grasp sets the object upright in one move, the case fails")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--n-seeds", type=int, default=150, help="seed points of the antipodal sampler per cloud")
    p.add_argument("--pkgs", default=os.environ.get("PKGS", "/tmp/pkgs"),
                   help="where the Debian packages sweethome3d-furniture and sweethome3d are unpacked")
    p.add_argument("--out", default=os.path.join(REPO, "results", "grasp_place_arm"),
                   help="results prefix: <out>.json, <out>.md")
    p.add_argument("--frames", default=None, help="keyframe strip PNG (default <out>_frames.png)")
    p.add_argument("--no-frames", action="store_true")
    p.add_argument("--cache", default=None, help="cache folder (default $UPRIGHT_JAX_CACHE, else data/cache)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--machine", default="2 CPU cores", help="the machine, for the record (default: 2 CPU cores)")
    p.add_argument("--no-progress", action="store_true")
    return p


# ----------------------------------------------------------------------------- objects


def object_specs(set_name: str, pkgs: str) -> tuple:
    from upright_jax.data.procedural.library import shape_seed, variant_of

    notes, specs = [], []
    furn = os.path.join(pkgs, "sweethome3d-furniture", "usr", "share", "sweethome3d", "furniture")
    jar = os.path.join(pkgs, "sweethome3d", "usr", "share", "sweethome3d", "sweethome3d.jar")

    def proc(cat, k):
        s = shape_seed(0, k)
        return {"kind": "procedural", "category": cat, "seed": s, "variant": variant_of(cat, s),
                "label": f"procedural/{cat}_0_{k:05d} ({variant_of(cat, s)}, test split)"}

    def sh3d(cat_file, ident, cat):
        f = os.path.join(furn, cat_file)
        if not os.path.exists(f):
            notes.append(f"{f} missing (apt-get download sweethome3d-furniture; dpkg -x into {pkgs}/sweethome3d-furniture)")
            return None
        return {"kind": "sh3d", "category": cat, "catalog": f, "id": ident,
                "label": f"sh3d/{ident.split('#')[-1]} (test split)"}

    def default(ident, cat):
        if not os.path.exists(jar):
            notes.append(f"{jar} missing (apt-get download sweethome3d; dpkg -x into {pkgs}/sweethome3d)")
            return None
        return {"kind": "sh3d", "category": cat, "catalog": jar, "id": ident,
                "label": f"sh3d-default/{ident.split('#')[-1]} (unseen catalog)"}

    if set_name == "bottles":
        s = sh3d(*SH3D_TEST[0])
        specs = ([s] if s else []) + [proc("bottle", k) for k in PROC_TEST["bottle"]]
        specs = specs[:10]
    else:
        specs = [x for x in (sh3d(*SH3D_TEST[0]), sh3d(*SH3D_TEST[1]), sh3d(*SH3D_TEST[2]), sh3d(*SH3D_TEST[3])) if x]
        specs += [x for x in (default(i, c) for i, c in SH3D_DEFAULT) if x]
        specs += [proc("bottle", k) for k in PROC_TEST["bottle"][:2]]
        specs += [proc("cup", k) for k in PROC_TEST["cup"]] + [proc("mug", k) for k in PROC_TEST["mug"]]
    return specs, sorted(set(notes))


def pick(items: list, n: int | None) -> list:
    if n is None or n >= len(items):
        return items
    idx = np.unique(np.linspace(0, len(items) - 1, n).round().astype(int))
    return [items[i] for i in idx]


# ----------------------------------------------------------------------------- main


ROWS = (("place as-is", "partial", None, "level"), ("model", "partial", "model", "upright"),
        ("ground truth", "partial", "ground truth", "upright"), ("PCA axis", "partial", "PCA axis", "upright"),
        ("model (full cloud)", "full", "model", "upright"))


def wilson(k: int, n: int):
    """The 95 % Wilson interval of ``k`` of ``n``, rounded to 3 places ((None, None) when ``n`` is 0)."""
    return (None, None) if n == 0 else tuple(round(x, 3) for x in paper_common.wilson(k / n, n))


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.smoke:
        args.no_progress = True
        if args.out == parser.get_default("out"):
            args.out = os.path.join(paper_common.smoke_out("grasp_arm"), "grasp_place_arm")
    t_start = time.perf_counter()
    cache = args.cache or os.environ.get("UPRIGHT_JAX_CACHE") or os.path.join(REPO, "data", "cache")
    os.environ["UPRIGHT_JAX_CACHE"] = cache
    from upright_jax.grasp import arm as A, arm_episode as AE
    from upright_jax.grasp import grasps as GR
    from upright_jax.grasp import place as PL
    from upright_jax.grasp import run as RN
    from upright_jax.grasp.perception import ModelUp, PCAUp, TruthUp, angle_deg

    progress = not args.no_progress
    try:
        A.franka_assets()
    except A.ArmUnavailable as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    spec = GR.GripperSpec.from_xml()
    args.attempts = AE.ATTEMPTS if args.attempts is None else args.attempts
    if args.attempts < 1:
        print(f"error: --attempts must be at least 1, got {args.attempts}", file=sys.stderr)
        return 2
    rows = [r for r in ROWS if not (args.smoke and (r[2] == "model" or r[1] == "full"))]
    if args.smoke:
        args.n_seeds = min(args.n_seeds, 60)
    views = tuple(sorted({r[1] for r in rows}))
    estimators = {"ground truth": TruthUp(), "PCA axis": PCAUp()}
    model_info = None
    if not args.smoke:
        ckpt = args.checkpoint or os.path.join(REPO, "assets", "models", "orient")
        if not os.path.exists(ckpt):
            print(f"error: no up model at {ckpt}; pass --checkpoint", file=sys.stderr)
            return 2
        estimators["model"] = ModelUp(ckpt, tta=args.tta, seed=args.seed)
        try:
            model_info = estimators["model"].describe()
        except Exception as e:  # noqa: BLE001
            print(f"error: the up model at {ckpt} did not load: {e}", file=sys.stderr)
            return 2
    n_cases = 1 if args.smoke else (8 if args.quick and args.cases is None else args.cases)
    set_names = ["bottles"] if args.smoke else args.sets

    timings, sets = {}, {}
    t = time.perf_counter()
    for set_name in set_names:
        specs, notes = object_specs(set_name, args.pkgs)
        if args.smoke:
            specs = specs[-1:]
        if set_name == "bottles":
            poses = [(o, f"lying@{th}") for o in range(len(specs)) for th in THETAS]
        else:
            poses = [(o, f"drop#{k}") for o in range(len(specs)) for k in range(args.drops)]
        poses = pick(poses, n_cases)
        used = sorted({o for o, _ in poses})  # only the objects the cases use
        specs = [specs[o] for o in used]
        poses = [(used.index(o), pose) for o, pose in poses]
        objs = RN.prepare_objects(specs, workers=args.workers, progress=progress)
        scenes = [A.ArmScene(o) for o in objs]

        def _case(item, set_name=set_name, scenes=scenes):
            i, (o, pose) = item
            return AE.make_arm_case(set_name, scenes[o], pose, spec, args.seed, 1000 * (set_name == "arbitrary") + i,
                                   n_seeds=args.n_seeds, views=views)

        cases = RN.threaded(_case, list(enumerate(poses)), args.workers, f"{set_name}: drop, settle, scan, sample",
                            progress)
        sets[set_name] = dict(specs=specs, notes=notes, objs=objs, cases=cases)
        for n in notes:
            print(f"note ({set_name}): {n}")
    timings["objects_and_cases_s"] = time.perf_counter() - t

    # ---- the scored set: settled cases only (the unsettled are counted)
    scored = {k: [c for c in s["cases"] if c.settled] for k, s in sets.items()}
    all_cases = [c for k in scored for c in scored[k]]
    t = time.perf_counter()
    ups = {}
    for view in views:
        for name, est in estimators.items():
            if not all_cases:
                continue
            ups[(view, name)] = est([c.views[view][0] for c in all_cases])
    timings["up_estimates_s"] = time.perf_counter() - t

    jobs = []
    for ci, case in enumerate(all_cases):
        for row, view, est, place in rows:
            up = None if est is None else ups[(view, est)][ci]
            jobs.append((ci, row, view, up, place, est))

    est_lock = threading.Lock()  # the up estimators of retried cases run one at a time

    def _episode(job):
        ci, row, view, up, place, est = job
        case0 = all_cases[ci]

        def up_for(case):  # the batch's estimate for the first attempt, a fresh one on each new scan
            if case is case0:
                return up
            if est is None:
                return None
            with est_lock:
                return estimators[est]([case.views[view][0]])[0]

        return AE.run_with_retries(case0, view, up_for, place, spec, args.seed, 10**6 + ci,
                                   attempts=args.attempts, n_seeds=args.n_seeds, views=views,
                                   regrasp=not args.no_regrasp)

    t = time.perf_counter()
    results = RN.threaded(_episode, jobs, args.workers, f"select, plan and run ({len(jobs)} episodes)", progress)
    timings["episodes_s"] = time.perf_counter() - t

    # ---- report
    report = {"date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
              "command": paper_common.command_line(__file__, argv),
              "model": model_info, "workers": args.workers, "seed": args.seed, "n_seeds": args.n_seeds,
              "arm": {"model": "Franka Panda, gymnasium-robotics " + _version("gymnasium-robotics")
                      + " (kitchen_franka/franka_assets; MIT, the model Apache-2.0)",
                      "base": list(A.ARM_BASE), "home": A.HOME.round(3).tolist(),
                      "joint_damping": A.JOINT_DAMPING, "ik_tol": [A.IK_TOL_M, A.IK_TOL_DEG]},
              "success_deg": RN.SUCCESS_DEG, "rest": {"v": AE.REST_V, "w": AE.REST_W, "hold_s": AE.REST_HOLD,
                                                      "cap_s": AE.REST_CAP},
              "settle": {"cap_s": AE.SETTLE_CAP, "drop_tries": AE.DROP_TRIES, "pick_radius_m": AE.PICK_RADIUS},
              "avoid_radius_m": AE.AVOID_RADIUS,
              "set_down": {"press_depth_m": AE.PRESS_DEPTH, "clearance_m": PL.CLEARANCE},
              "machine": args.machine, "paper": PAPER, "goals": GOALS, "sets": {}}
    by_case = {}
    for job, res in zip(jobs, results):
        by_case.setdefault(job[0], {})[job[1]] = res
    offset = 0
    for set_name, s in sets.items():
        cs = scored[set_name]
        recs = []
        for k, case in enumerate(cs):
            ci = offset + k
            rec = {"key": case.key, "object": case.name, "pose": case.pose, "drops": case.drops,
                   "initial_tilt_deg": case.initial_tilt_deg,
                   "n_points": len(case.views["partial"][0]), "n_candidates": len(case.views["partial"][1]),
                   "n_candidates_full": len(case.views["full"][1]) if "full" in case.views else None,
                   "true_up": [round(float(x), 4) for x in case.views["partial"][0].true_up], "up_error_deg": {},
                   "rows": by_case.get(ci, {})}
            for (view, name), u in ups.items():
                rec["up_error_deg"][f"{name} ({view})"] = round(angle_deg(u[ci], case.views[view][0].true_up), 2)
            recs.append(rec)
        offset += len(cs)
        rates, reasons, intervals, unreach, first, tries, regrasps = {}, {}, {}, {}, {}, {}, {}
        for row, *_ in rows:
            v = [r["rows"][row]["success"] for r in recs if row in r["rows"]]
            rates[row] = float(np.mean(v)) if v else None
            intervals[row] = wilson(int(np.sum(v)), len(v))
            v1 = [r["rows"][row]["first_success"] for r in recs if row in r["rows"]]
            first[row] = {"success": float(np.mean(v1)) if v1 else None, "ci95": wilson(int(np.sum(v1)), len(v1))}
            tries[row] = int(sum(r["rows"][row]["attempts"] for r in recs if row in r["rows"]))
            regrasps[row] = int(sum(r["rows"][row]["regrasps"] for r in recs if row in r["rows"]))
            reasons[row] = {}
            for r in recs:
                if row in r["rows"]:
                    x = r["rows"][row]["reason"]
                    reasons[row][x] = reasons[row].get(x, 0) + 1
            unreach[row] = int(sum(r["rows"][row].get("selection", {}).get("n_unreachable", 0) for r in recs
                                   if row in r["rows"]))
        # every goal line on every object group: the set as a whole, and its bottles and other objects apart
        cat = {o.name: o.category for o in s["objs"]}
        groups = {}
        if set_name == "arbitrary":
            for gname, keep in (("bottles", lambda c: cat[c["object"]] == "bottle"),
                                ("other objects", lambda c: cat[c["object"]] != "bottle")):
                sub = [r for r in recs if keep(r)]
                g_rates = {}
                for row, *_ in rows:
                    v = [r["rows"][row]["success"] for r in sub if row in r["rows"]]
                    g_rates[row] = float(np.mean(v)) if v else None
                groups[gname] = {"n": len(sub), "success": g_rates,
                                 "ci95": {row: wilson(int(round((g_rates[row] or 0) * len(sub))), len(sub))
                                          for row in g_rates},
                                 "goals": goal_lines(set_name, g_rates, len(sub),
                                                     None if (args.quick or args.smoke or args.cases) else len(sub))}
        # the table of experiments/report.py (README): estimator -> {cell: rate}
        as_is = rates.get("place as-is")
        table = {}
        for row, view, est, place in rows:
            if est is not None:
                table[row] = {"grasp-/place-": as_is if view == "partial" else None, "grasp+/place+": rates[row]}
        report["sets"][set_name] = {
            "title": SET_TITLES[set_name], "n_cases": len(cs), "n_drawn": len(s["cases"]),
            "unsettled": int(sum(not c.settled for c in s["cases"])),
            "unsettled_cases": [c.key for c in s["cases"] if not c.settled],
            "redropped": int(sum(c.drops > 1 for c in s["cases"])), "notes": s["notes"],
            "objects": [{"name": o.name, "category": o.category, "collision": o.collision, "pieces": len(o.pieces),
                         "mass_kg": round(o.mass, 4), "scale": round(o.scale, 4),
                         "extents_m": [round(float(x), 4) for x in o.extents]} for o in s["objs"]],
            "rates": table, "success": rates, "ci95": intervals, "groups": groups, "reasons": reasons, "unreachable_rejected": unreach,
            "first_attempt": first, "attempts_used": tries, "regrasps": regrasps, "max_attempts": args.attempts,
            "regrasp": not args.no_regrasp,
            "goals": goal_lines(set_name, rates, len(cs), None if (args.quick or args.smoke or args.cases) else len(cs)),
            "cases": recs}
    timings["total_s"] = time.perf_counter() - t_start
    report["timings_s"] = {k: round(v, 1) for k, v in timings.items()}
    text = format_markdown(report)
    print(text)
    write_results(report, text, args.out)
    if not args.no_frames and not args.smoke:
        path = args.frames or args.out + "_frames.png"
        try:
            t = time.perf_counter()
            render_frames(sets, scored, ups, all_cases, spec, path)
            print(f"keyframes: {path} ({time.perf_counter() - t:.1f} s)")
        except Exception as e:  # noqa: BLE001 - rendering is optional: say why it was skipped
            print(f"keyframes skipped: {type(e).__name__}: {e} (MUJOCO_GL={os.environ.get('MUJOCO_GL')})")
    print(f"total time: {time.perf_counter() - t_start:.1f} s ({args.workers} workers)")
    return 0


def _version(pkg: str) -> str:
    try:
        from importlib.metadata import version

        return version(pkg)
    except Exception:  # noqa: BLE001
        return "?"


def goal_lines(set_name: str, rates: dict, n: int, full_n) -> list:
    out = []
    for row, goal in GOALS.get(set_name, {}).items():
        v = rates.get(row)
        ok = v is not None and v >= goal
        note = "" if full_n is not None else f" [{n} cases: not the full set]"
        out.append(f"{row}: {'-' if v is None else f'{v:.3f}'} (goal >= {goal:.2f}: {'met' if ok else 'MISSED'}){note}")
    return out


SET_TITLES = {"bottles": "the paper's 70 bottle cases (10 unseen bottles × 7 turns, lying on the table)",
              "arbitrary": "arbitrary poses (dropped from random orientations, settled), unseen objects"}


def format_markdown(rep: dict) -> str:
    f = lambda x: "-" if x is None else f"{x:.3f}"  # noqa: E731
    out = [f"# Grasp-and-place with the Franka Panda (issue 34), {rep['date']}", "",
           f"`{rep['command']}`; arm: {rep['arm']['model']}; up model: "
           + (f"`{os.path.relpath(rep['model']['dir'], REPO)}` (tta {rep['model']['tta']})" if rep["model"] else "none")
           + f"; {rep['workers']} threads; times (s): {rep['timings_s']}.", "",
           f"Success: the object at rest (mean speeds < {rep['rest']['v']} m/s and < {rep['rest']['w']} rad/s over "
           f"{rep['rest']['hold_s']} s, within {rep['rest']['cap_s']} s) with its up within {rep['success_deg']:g}° of +Z "
           "after the 200 control steps that follow the release."
           + (f"  Set-down: a guarded move; the hand lowers the object until its first contact with the table "
              f"(at most {rep['set_down']['press_depth_m']} m past the planned height, {1000 * rep['set_down']['clearance_m']:g} mm "
              "over the lowest scanned point), holds there and opens, then backs out from where it stopped."
              if "set_down" in rep else "")
           + "  Scored cases: the starting pose settled "
           f"(at rest within {rep['settle']['cap_s']} s; a dropped object is dropped again, at most "
           f"{rep['settle']['drop_tries']} times, until it rests within {rep['settle']['pick_radius_m']} m of the pick point).  "
           "Attempts: after a failure before the release (a collision on the way in, a missed grasp, a failed lift, a drop "
           "in transit) "
           "the gripper opens, the arm retraces its path to HOME, the object settles where it was left, and the depth "
           "camera scans it again for a new up estimate and new grasps; the case fails when the object does not come "
           "to rest on the table (away from the pick point, the arm reaches for it where it lies, or rejects the "
           "grasps it cannot reach).  A new attempt passes over the candidates within "
           f"{rep['avoid_radius_m']} m of a grasp that failed.  Regrasps: when no reachable grasp sets the "
           "object upright in one move, the arm lays it on its side (the estimated up horizontal), goes back to HOME, "
           "and the object settles and is scanned again for the next attempt; a regrasp counts as an attempt.  A "
           "failure after an upright placement is final."]
    for set_name, s in rep["sets"].items():
        out += ["", f"## {SET_TITLES[set_name]}: {s['n_cases']} scored of {s['n_drawn']} cases", "",
                f"Unsettled (not scored): {s['unsettled']}" + (f" ({', '.join(s['unsettled_cases'])})" if s["unsettled"] else "")
                + f"; dropped again: {s['redropped']}.", "",
                f"| grasp and place | success (≤ {s['max_attempts']} attempts) | 95 % interval | first attempt "
                "[95 %] | attempts | regrasps | unreachable grasps rejected (last attempt) | failures (last attempt) |",
                "|---|---|---|---|---|---|---|---|"]
        for row, v in s["success"].items():
            lo, hi = s["ci95"][row]
            a = s["first_attempt"][row]
            fails = ", ".join(f"{k} {n}" for k, n in sorted(s["reasons"][row].items(), key=lambda kv: -kv[1]) if k != "success")
            out.append(f"| {row} | {f(v)} | {'-' if lo is None else f'{lo:.3f}–{hi:.3f}'} | {f(a['success'])} "
                       f"[{f(a['ci95'][0])}–{f(a['ci95'][1])}] | {s['attempts_used'][row]} | "
                       f"{s['regrasps'][row]} | "
                       f"{s['unreachable_rejected'][row]} | {fails or 'none'} |")
        out.append(f"| paper (Table 5): as-is / upright | {rep['paper']['grasp-/place-']:.3f} / "
                   f"{rep['paper']['grasp+/place+']:.3f} | | | | | | |")
        if s["goals"]:
            out += ["", "Goals: " + "; ".join(s["goals"])]
        for gname, g in s.get("groups", {}).items():
            cells = ", ".join(f"{row} {f(v)}" + (f" [{g['ci95'][row][0]:.3f}–{g['ci95'][row][1]:.3f}]"
                                                 if g["ci95"][row][0] is not None else "")
                              for row, v in g["success"].items())
            out += ["", f"Of them, {gname} ({g['n']} cases): {cells}. Goals: " + "; ".join(g["goals"])]
        out += ["", "Objects: " + "; ".join(f"{o['name']} [{o['category']}, {o['collision']}, {o['mass_kg']} kg]"
                                             for o in s["objects"])]
        if s["notes"]:
            out += ["", "Notes: " + "; ".join(s["notes"])]
        err = {}
        for c in s["cases"]:
            for k, v in c["up_error_deg"].items():
                err.setdefault(k, []).append(v)
        if err:
            out += ["", "Up error (median °, share ≤ 15°): " + "; ".join(
                f"{k} {np.median(v):.1f}°, {np.mean(np.asarray(v) <= 15):.3f}" for k, v in err.items())]
    return "\n".join(out) + "\n"


def write_results(rep: dict, text: str, out: str) -> None:
    from upright_jax.data.dataset import atomic_write

    def _json(tmp):
        with open(tmp, "w") as fh:
            json.dump(rep, fh, indent=1, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))

    def _md(tmp):
        with open(tmp, "w") as fh:
            fh.write(text)

    atomic_write(out + ".json", _json)
    atomic_write(out + ".md", _md)
    print(f"wrote {out}.json, {out}.md")


def render_frames(sets, scored, ups, all_cases, spec, path):
    """The arm grasping and placing: the model's episode on the first successful case of each set
    (scan, grasp, lift, rotate, place, settle), re-run with a recorder."""
    from upright_jax.grasp import arm_episode as AE
    from upright_jax.grasp import render as RD

    rows = []
    for set_name in sets:
        for case in scored[set_name]:
            ci = all_cases.index(case)
            up = ups[("partial", "model")][ci]
            plan, info = AE.select_and_plan(case, "partial", up, "upright", spec)
            if plan is None:
                continue
            rend = RD.KeyframeRenderer(case.scene.model, width=320, height=240)
            rend.cam.lookat[:] = [0.12, 0.14, 0.2]
            rend.cam.distance, rend.cam.azimuth, rend.cam.elevation = 1.5, -30.0, -22.0
            frames = []
            d0 = AE.ArmEpisode(case.scene, case.state, plan, case.views["partial"][0].true_up, spec)._restore()
            scan = case.views["partial"][0]
            frames.append(RD.label(rend.frame(d0, points=scan.points, up=up, up_origin=scan.points.mean(0)),
                                   f"{case.key}: scan"))
            res = AE.ArmEpisode(case.scene, case.state, plan, scan.true_up, spec,
                               record=lambda ph, d: frames.append(RD.label(rend.frame(d), ph))).run()
            rend.close()
            if not res["success"] or len(frames) < 6:
                continue
            rows.append(frames[:6])
            break
    if rows:
        RD.save_strip(rows, path)


if __name__ == "__main__":
    sys.exit(main())
