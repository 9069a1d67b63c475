"""Calibrate the orient tool's confidence: the probability that its answer is within 15°.

    python experiments/calibrate_confidence.py [--checkpoint assets/models/orient] [--write]
           [--fit-on SOURCE:SPLIT ...] [--test-on SOURCE:SPLIT ...] [--tta 1 4]
           [--modes sphere roughly_upright axis_aligned] [--stem calibration]

For each way of running the tool (``--modes``: the default full sphere, ``--roughly-upright`` and
``--axis-aligned``, each with the rotations it is meant for: uniform, the paper's hemisphere, the
24 turns between signed axes) and each ``--tta``, every cloud of the sets is turned by a rotation
seeded by ``--seed``, the set and the cloud's index, and oriented by ``Orienter`` exactly as the
tool does (its own surface samples, its reported confidence, the plane rule included).

1. **Fit** (``--fit-on``: validation splits, or all of a collection the model never trained on):
   ``predict.Calibration.fit``, an isotonic map from
   the confidence to right (within 15°) or wrong, pooled over the sets.  All of FlightGear is left
   out of the default fit sets, as it is out of the model's training: it stays a collection that
   neither ever saw.
2. **Test** (``--test-on``): per mode and TTA, on the sets pooled, the expected calibration error
   (ECE: the mean over 10 equal-width bins of |accuracy − mean probability|, weighted by the bin's
   share) and the Brier score, of the raw confidence read as a probability and of the calibrated
   one; the AUROC of the confidence for ≤ 15° (a monotone map leaves it as it is); and a
   reliability table per bin.
3. ``--write`` stores the fits beside the model (``CHECKPOINT/calibration.json``, written to a
   temporary name and renamed; fits of other keys already there are kept), where the tool reads
   them and reports ``p_correct`` for every file.

Writes ``results/STEM.{md,json,png}`` (the PNG: reliability diagrams of the default mode on the
test sets, raw against calibrated) and prints the total time.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.dirname(HERE), HERE]  # the package and paper_common, without an install

import numpy as np  # noqa: E402

import paper_common as C  # noqa: E402
from orient_files import auroc  # noqa: E402

FIT_ON = ["sh3d:val", "sh3d_partial:val", "zeroad:val", "zeroad_partial:val", "procedural:val"]
TEST_ON = ["sh3d:test", "sh3d_partial:test", "flightgear:all", "flightgear_partial:all", "zeroad:test",
           "zeroad_partial:test", "procedural:test"]
ROTATIONS = {"sphere": "sphere", "roughly_upright": "hemisphere", "axis_aligned": "cube"}
BINS = np.linspace(0.0, 1.0, 11)
THRESHOLD = 15.0


def rotation(seed: int, item: str, i: int, kind: str) -> np.ndarray:
    from upright_jax.data.scans import random_rotation

    return random_rotation(np.random.default_rng([seed, zlib.crc32(item.encode()), i]), kind)


def load_set(item: str, config: dict):
    from upright_jax.data.sources import get_dataset, named_source

    source, split = item.rsplit(":", 1)
    ds = get_dataset(named_source(config["data"], source), progress=False).select_split(split)
    if ds.prerotated:
        raise SystemExit(f"{item}: single scans are scanned in their own pose; calibrate on complete or partial clouds")
    return ds


Z = np.array([0.0, 0.0, 1.0])


def outcomes(orienter, sets: dict, kind: str, seed: int, bar=None):
    """``(confidence, error in degrees, set label, do nothing's error)`` of every cloud, as the tool
    reports them; do nothing keeps the input's +z."""
    from upright_jax.orient.geometry import angle_deg

    conf, err, label, still = [], [], [], []
    for item, ds in sets.items():
        clouds, truth = [], []
        for i in range(len(ds)):
            Q = rotation(seed, item, i, kind)
            clouds.append(np.asarray(ds.points[i], np.float64) @ Q.T)
            truth.append(Q @ np.asarray(ds.up[i], np.float64))
        for s in range(0, len(clouds), 64):
            for r, t in zip(orienter.orient_clouds(clouds[s: s + 64]), truth[s: s + 64]):
                conf.append(r.confidence)
                err.append(angle_deg(r.up, t))
                still.append(angle_deg(Z, t))
                label.append(item)
            if bar is not None:
                bar.update(len(clouds[s: s + 64]))
    return np.array(conf), np.array(err), np.array(label), np.array(still)


def reliability(p, correct) -> list[dict]:
    from upright_jax.orient.predict import bin_index, bin_labels

    idx = bin_index(p, BINS)
    return [{"bin": label, "n": int((idx == b).sum()),
             "mean_p": float(p[idx == b].mean()) if (idx == b).any() else None,
             "acc15": float(correct[idx == b].mean()) if (idx == b).any() else None} for b, label in enumerate(bin_labels(BINS))]


def scores(p, correct) -> dict:
    from upright_jax.orient.predict import expected_calibration_error

    return {"ece": expected_calibration_error(p, correct), "brier": float(np.mean((p - correct) ** 2)), "mean_p": float(p.mean()),
            "acc15": float(correct.mean()), "reliability": reliability(p, correct)}


def write_calibrations(model_dir: str, fits: dict, meta: dict) -> str:
    from upright_jax.config import save_json_atomic
    from upright_jax.orient.predict import CALIBRATION_FILE

    path = os.path.join(model_dir, CALIBRATION_FILE)
    old = {}
    if os.path.exists(path):
        with open(path) as f:
            old = json.load(f).get("calibrations", {})
    save_json_atomic({**meta, "calibrations": {**old, **{k: c.to_dict() for k, c in fits.items()}}}, path)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", default=None, help="default: the shipped assets/models/orient")
    ap.add_argument("--fit-on", nargs="+", default=None, metavar="SOURCE:SPLIT",
                    help=f"default {' '.join(FIT_ON)} (--smoke: the tiny library's validation split)")
    ap.add_argument("--test-on", nargs="+", default=None, metavar="SOURCE:SPLIT",
                    help=f"default {' '.join(TEST_ON)} (--smoke: the tiny library's test split)")
    ap.add_argument("--modes", nargs="+", default=None, choices=list(ROTATIONS),
                    help=f"default {' '.join(ROTATIONS)} (--smoke: sphere)")
    ap.add_argument("--tta", nargs="+", type=int, default=None, help="default 4 1 (--smoke: 1)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--write", action="store_true", help="store the fits as CHECKPOINT/calibration.json")
    ap.add_argument("--stem", default="calibration")
    ap.add_argument("--results", default=None, help="default results/ (--smoke: a temporary folder)")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--smoke", action="store_true", help=C.SMOKE_HELP)
    args = ap.parse_args(argv)
    if args.smoke:
        if args.write and not args.checkpoint:
            raise SystemExit("error: --smoke --write would write into the shipped model; give --checkpoint (a copy)")
        args.fit_on = args.fit_on or [f"{C.smoke_data()}:val"]
        args.test_on = args.test_on or [f"{C.smoke_data()}:test"]
        args.modes, args.tta = args.modes or ["sphere"], args.tta or [1]
        args.no_progress = True
        args.results = args.results or C.smoke_out("calibrate_confidence")
    args.fit_on, args.test_on = args.fit_on or FIT_ON, args.test_on or TEST_ON
    args.modes, args.tta = args.modes or list(ROTATIONS), args.tta or [4, 1]
    args.results = args.results or os.path.join(os.path.dirname(HERE), "results")
    from upright_jax.data.sources import mixture_entries
    from upright_jax.eval import load_model
    from upright_jax.orient import Orienter
    from upright_jax.orient.predict import Calibration, calibration_key

    t0 = time.time()
    config, _, _, _, ckpt = load_model(args.checkpoint)
    trained = {e["label"] for e in mixture_entries(config["data"])} | {str(e["source"]) for e in mixture_entries(config["data"])}
    for item in args.fit_on:
        source = item.rsplit(":", 1)[0]
        if not (item.endswith(":val") or (item.endswith(":all") and source not in trained)):
            raise SystemExit(f"--fit-on {item}: the fit is made on validation splits, or on all of a collection "
                             f"the model never trained on (it trained on {', '.join(sorted(trained))})")
    fit_sets = {k: load_set(k, config) for k in args.fit_on}
    test_sets = {k: load_set(k, config) for k in args.test_on}
    n_all = sum(map(len, fit_sets.values())) + sum(map(len, test_sets.values()))
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=n_all * len(args.modes) * len(args.tta), desc="orienting", unit="cloud", dynamic_ncols=True)
    fits, res = {}, {}
    for mode in args.modes:
        for tta in args.tta:
            o = Orienter(checkpoint=ckpt, tta=tta, roughly_upright="z" if mode == "roughly_upright" else None,
                         axis_aligned=mode == "axis_aligned")
            kind = ROTATIONS[mode]
            c_fit, e_fit, _, _ = outcomes(o, fit_sets, kind, args.seed, bar)
            cal = Calibration.fit(c_fit, e_fit <= THRESHOLD, THRESHOLD)
            key = calibration_key(mode, tta)
            fits[key] = cal
            c, e, lab, still = outcomes(o, test_sets, kind, args.seed, bar)
            ok = e <= THRESHOLD
            res[key] = {"mode": mode, "tta": tta, "rotations": kind, "n_fit": len(c_fit), "n_test": len(c),
                        "fit_in_sample": {"raw": scores(c_fit, e_fit <= THRESHOLD), "calibrated": scores(cal(c_fit), e_fit <= THRESHOLD)},
                        "test": {"raw": scores(c, ok), "calibrated": scores(cal(c), ok)},
                        "auroc15_test": auroc(c, ok), "knots": cal.to_dict(),
                        "do_nothing_acc15_test": float((still <= THRESHOLD).mean()),
                        "per_set": {item: {"n": int((lab == item).sum()), "acc15": float(ok[lab == item].mean()),
                                           "do_nothing_acc15": float((still[lab == item] <= THRESHOLD).mean()),
                                           "mean_raw": float(c[lab == item].mean()),
                                           "mean_calibrated": float(cal(c[lab == item]).mean())}
                                    for item in test_sets}}
    if bar is not None:
        bar.close()

    head = C.header(f"the orient tool's confidence calibrated on {' + '.join(args.fit_on)} (validation splits), tested "
                    f"on {' + '.join(args.test_on)}; model {os.path.relpath(ckpt)} ({config['name']}); seed {args.seed}")
    md = [head, "", "Each way of running the tool under the rotations it is meant for; ECE and Brier score of the "
          "probability that the answer is within 15° (lower is better), the raw confidence read as that probability "
          "against the calibrated `p_correct`, on the test sets pooled; the fit's own (in-sample) ECE in brackets. "
          "Do nothing (the input's +z) on the same rotated clouds; the greedy oracle of these models reaches 1.000 "
          "under every protocol here (`results/axis_aligned_test.md`, `assets/models/orient/evaluation.md`).", "",
          "| mode | rotations | TTA | fit n | test n | test accuracy ≤15° | do nothing | mean raw / calibrated | ECE raw | ECE calibrated | Brier raw | Brier calibrated | AUROC |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for key, r in res.items():
        t = r["test"]
        md.append(f"| {r['mode']} | {r['rotations']} | {r['tta']} | {r['n_fit']} | {r['n_test']} | {t['raw']['acc15']:.3f} | "
                  f"{r['do_nothing_acc15_test']:.3f} | "
                  f"{t['raw']['mean_p']:.3f} / {t['calibrated']['mean_p']:.3f} | {t['raw']['ece']:.3f} "
                  f"({r['fit_in_sample']['raw']['ece']:.3f}) | **{t['calibrated']['ece']:.3f}** "
                  f"({r['fit_in_sample']['calibrated']['ece']:.3f}) | {t['raw']['brier']:.3f} | **{t['calibrated']['brier']:.3f}** | "
                  f"{'–' if r['auroc15_test'] is None else format(r['auroc15_test'], '.3f')} |")
    first = next(iter(res))
    md += ["", f"Per test set ({first}): accuracy within 15° against the mean probability, raw and calibrated.", "",
           "| tested on | n | accuracy ≤15° | do nothing | mean raw | mean calibrated |", "|---|---|---|---|---|---|"]
    for item, s in res[first]["per_set"].items():
        md.append(f"| {item} | {s['n']} | {s['acc15']:.3f} | {s['do_nothing_acc15']:.3f} | {s['mean_raw']:.3f} | "
                  f"{s['mean_calibrated']:.3f} |")
    md += ["", f"Reliability ({first}, test sets pooled): accuracy per bin of the probability.", "",
           "| bin | n raw | mean raw | accuracy | n calibrated | mean calibrated | accuracy |", "|---|---|---|---|---|---|---|"]
    f3 = lambda x: "–" if x is None else f"{x:.3f}"  # noqa: E731
    for a, b in zip(res[first]["test"]["raw"]["reliability"], res[first]["test"]["calibrated"]["reliability"]):
        md.append(f"| {a['bin']} | {a['n']} | {f3(a['mean_p'])} | {f3(a['acc15'])} | {b['n']} | {f3(b['mean_p'])} | {f3(b['acc15'])} |")
    wrote = ""
    if args.write:
        meta = {"what": "P(the answer is within threshold_deg of the true up) given the tool's confidence, per "
                        "mode/TTA (orient.predict.Calibration)", "date": time.strftime("%Y-%m-%d"),
                "fitted_on": args.fit_on, "seed": args.seed,
                "command": C.command_line(__file__, argv)}
        wrote = write_calibrations(ckpt, fits, meta)
        md += ["", f"Written to `{os.path.relpath(wrote)}` (the tool reports `p_correct` from it)."]
    md += ["", f"`{C.command_line(__file__, argv)}` ({time.time() - t0:.0f} s)"]

    plt = C.pyplot()
    keys = [k for k in res if res[k]["mode"] == "sphere"] or list(res)
    fig, axes = plt.subplots(1, len(keys), figsize=(4.6 * len(keys), 4.2), squeeze=False)
    for ax, key in zip(axes[0], keys):
        for name, style in (("raw", dict(color="C7", marker="o", ls="--")), ("calibrated", dict(color="C0", marker="s"))):
            rel = [b for b in res[key]["test"][name]["reliability"] if b["n"]]
            ax.plot([b["mean_p"] for b in rel], [b["acc15"] for b in rel], label=f"{name} (ECE {res[key]['test'][name]['ece']:.3f})", **style)
        ax.plot([0, 1], [0, 1], color="k", lw=0.8)
        ax.set(xlim=(0, 1), ylim=(0, 1), xlabel="probability the tool gives", ylabel="fraction within 15°",
               title=f"{key}: test sets, n = {res[key]['n_test']}")
        ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    C.write_outputs(args.results, args.stem, md, {"checkpoint": os.path.relpath(ckpt), "fit_on": args.fit_on,
                                                  "test_on": args.test_on, "results": res,
                                                  "calibration_file": os.path.relpath(wrote) if wrote else None},
                    fig=fig, command=C.command_line(__file__, argv))
    print("\n".join(md))
    print(f"total {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
