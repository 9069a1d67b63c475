"""Accuracy, calibration and speed of ``python -m upright_jax.orient`` on real files.

    python experiments/orient_files.py [--checkpoint assets/models/orient] [--max-files N] [--tta 4]
           [--out results/orient_files] [--skip-speed] [--keep DIR]

1. Every test-split mesh of Sweet Home 3D (written as OBJ, its own format) and of FlightGear (its
   AC3D files cannot be written by trimesh, so they are written as GLB) is turned by a seeded
   uniform random rotation and written to a temporary folder; the tool is run on the folder as a
   user would (a subprocess: start-up, compilation and file I/O included), and the ``up`` of its
   report is scored against the truth (the rotated +Z): within 15° / 10° / 5°, mean and median
   error.  Beside it, on the same files: **do nothing** (up = the file's +Z) and a **PCA axis**
   (the axis of least or of greatest spread, signed toward the side with more or fewer points;
   all four variants are computed and the best of them on each set is shown, named).
2. The same for partial scans (what a depth camera sees from a random viewpoint,
   ``data.scans.partial``, 2048 points) of the same test meshes, saved as PLY point clouds.
3. Calibration: accuracy per bin of the reported confidence, over all the files of 1 and 2.
4. Speed: 200 meshes of about 20k faces (deformed, randomly turned icospheres of 20,480 faces,
   as OBJ) through the CLI, end to end; the time and files per second (target: 20 s on 2 cores).

Writes ``OUT.md`` and ``OUT.json`` and prints the total time.  The meshes come from the
Debian packages unpacked under $PKGS (default /tmp/pkgs; see the README's data commands); ``--sh3d-root`` and
``--fg-root`` point elsewhere.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import zlib

import numpy as np
import trimesh

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PKGS = os.environ.get("PKGS", "/tmp/pkgs")  # the unpacked Debian packages (README, data commands)
sys.path.insert(0, REPO)

from upright_jax.data.dataset import atomic_write_text, split_by_name  # noqa: E402
from upright_jax.orient.geometry import angle_deg, pca_up  # noqa: E402
from upright_jax.orient.core import CHECK_BELOW  # noqa: E402
from upright_jax.orient.predict import bin_index, bin_labels, expected_calibration_error  # noqa: E402

THRESHOLDS = (15, 10, 5)
PCA_VARIANTS = [(a, s) for a in ("least", "greatest") for s in ("below", "above")]
BINS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)


# ----------------------------------------------------------------------------- meshes and truth


class _Captured(Exception):
    pass


def mesh_sources(loader, **kw):
    """The ``MeshSource`` list a collection loader (``load_sweethome3d``, ``load_flightgear``) would
    build its dataset from, and the keywords it would build with: its ``build_dataset`` call is
    intercepted, nothing is sampled."""
    g = loader.__globals__
    if "build_dataset" not in g:
        raise RuntimeError(f"{loader.__module__}.{loader.__name__} does not call build_dataset; update mesh_sources")
    orig, got = g["build_dataset"], {}

    def capture(sources, source, **k):
        got.update(sources=list(sources), kw=k)
        raise _Captured

    g["build_dataset"] = capture
    try:
        loader(**kw)
    except _Captured:
        pass
    finally:
        g["build_dataset"] = orig
    return got["sources"], got["kw"]


def test_meshes(loader, roots, max_files: int, only_split: int | None = 2):
    """``[(name, category, upright Trimesh)]`` of the collection's test split (``split_by_name`` of
    each source's group, as ``build_dataset`` does; ``only_split=None``: every mesh), in its build order;
    duplicates (same vertex and face counts and relative extents) are kept once when the loader
    dedupes."""
    from upright_jax.data import loaders

    sources, kw = mesh_sources(loader, root=roots)
    sources = sorted(sources, key=lambda s: (s.category, s.name))
    groups = [s.group or s.name for s in sources]
    split = split_by_name(groups)
    out, seen = [], set()
    for s, sp in zip(sources, split):
        if only_split is not None and (s.split if s.split is not None else sp) != only_split:
            continue
        try:
            m = s.load()
            if isinstance(m, trimesh.Scene):
                m = m.dump(concatenate=True)
            m = loaders.check_mesh(m)
            R = s.up_rotation
            if R is not None:
                m = trimesh.Trimesh(m.vertices @ np.asarray(R, np.float64).T, m.faces, process=False)
        except Exception as e:  # noqa: BLE001 - the dataset builds skip these too
            print(f"  skipped {s.path}: {e}", file=sys.stderr)
            continue
        if kw.get("dedupe"):
            ext = np.ptp(m.vertices, axis=0)
            sig = (s.category, len(m.vertices), len(m.faces), tuple(np.round(ext / max(ext.max(), 1e-12), 3)))
            if sig in seen:
                continue
            seen.add(sig)
        out.append((s.name, s.category, m))
        if max_files and len(out) >= max_files:
            break
    return out


def synthetic_meshes(n: int = 3) -> list:
    """``[(name, category, upright Trimesh)]``: ``n`` simple shapes standing on +Z (a slab, a cone
    on its base, a post on a wide foot, ...) for smoke runs (``--smoke``), which need no real data."""
    C = trimesh.creation
    shapes = [("slab", C.box(extents=(1.0, 0.6, 0.1))), ("cone", C.cone(radius=0.5, height=1.2, sections=24)),
              ("post", trimesh.util.concatenate([C.box(extents=(0.8, 0.8, 0.1)),
                                                 C.cylinder(radius=0.08, height=1.0, sections=16,
                                                            transform=trimesh.transformations.translation_matrix(
                                                                [0, 0, 0.55]))])),
              ("bowl", C.annulus(r_min=0.3, r_max=0.5, height=0.3, sections=24))]
    return [(f"synthetic/{name}{i // len(shapes) or ''}", name, m.copy())
            for i, (name, m) in ((i, shapes[i % len(shapes)]) for i in range(n))]


def seeded_rotation(seed: int, name: str, salt: str = "", kind: str = "sphere") -> np.ndarray:
    """A rotation seeded by ``seed`` and the file's name: uniform over SO(3) (``sphere``), or one of
    the 24 turns between signed axes (``cube``: the file's up lands on an axis of its frame, as
    for a model exported with another up convention or lying on a side)."""
    from upright_jax.data.scans import random_rotation

    rng = np.random.default_rng([seed, zlib.crc32((salt + name).encode())])
    return random_rotation(rng, kind)


def safe_name(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def surface_points(m: trimesh.Trimesh, n: int, seed: int) -> np.ndarray:
    return np.asarray(trimesh.sample.sample_surface(m, n, seed=seed)[0])


def write_sets(tmp: str, sets: dict, seed: int, rotations: str = "sphere"):
    """Write every set's files; returns ``{set: [(path, truth up, points for the baselines)]}``."""
    from upright_jax.data.scans import partial

    files = {}
    for label, (fmt, meshes) in sets.items():
        rows = []
        d = os.path.join(tmp, "files", label)
        os.makedirs(d, exist_ok=True)
        for name, cat, m in meshes:
            Q = seeded_rotation(seed, name, label, rotations)
            if fmt == "ply_scan":
                rng = np.random.default_rng([seed, zlib.crc32(name.encode())])
                try:
                    pts = partial(m, 2048, rng)
                except Exception as e:  # noqa: BLE001
                    print(f"  no partial scan of {name}: {e}", file=sys.stderr)
                    continue
                pts = pts @ Q.T
                path = os.path.join(d, safe_name(name) + ".ply")
                trimesh.PointCloud(pts).export(path)
                base = pts
            else:
                r = trimesh.Trimesh(m.vertices @ Q.T, m.faces, process=False)
                path = os.path.join(d, safe_name(name) + "." + fmt)
                r.export(path)
                base = surface_points(r, 2048, seed)
            rows.append(dict(path=path, truth=Q[:, 2], base=base, category=cat, name=name))
        files[label] = rows
    return files


# ----------------------------------------------------------------------------- scoring


def summarize(err) -> dict:
    err = np.asarray(err, np.float64)
    if err.size == 0:
        return {"n": 0}
    d = {f"acc{t}": float((err <= t).mean()) for t in THRESHOLDS}
    d.update(mean_err_deg=float(err.mean()), median_err_deg=float(np.median(err)), n=int(err.size))
    return d


def auroc(score, correct) -> float | None:
    """P(score of a correct file > score of a wrong one), ties counted half."""
    score, correct = np.asarray(score, float), np.asarray(correct, bool)
    pos, neg = score[correct], score[~correct]
    if len(pos) == 0 or len(neg) == 0:
        return None
    gt = (pos[:, None] > neg[None]).mean()
    eq = (pos[:, None] == neg[None]).mean()
    return float(gt + 0.5 * eq)


def calibration(conf, err) -> list[dict]:
    conf, err = np.asarray(conf, float), np.asarray(err, float)
    idx = bin_index(conf, BINS)
    rows = []
    for b, label in enumerate(bin_labels(BINS)):
        m = idx == b
        row = {"bin": label, "n": int(m.sum()), "mean_conf": float(conf[m].mean()) if m.any() else None}
        for t in THRESHOLDS:
            row[f"acc{t}"] = float((err[m] <= t).mean()) if m.any() else None
        rows.append(row)
    return rows


def run_cli(folder: str, out: str, checkpoint: str | None, tta: int, report: str, extra=()) -> tuple[dict, float, str]:
    cmd = [sys.executable, "-m", "upright_jax.orient", folder, "--out", out, "--tta", str(tta), "--report", report,
           "--no-progress", *extra]
    if checkpoint:
        cmd += ["--checkpoint", checkpoint]
    t0 = time.time()
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    wall = time.time() - t0
    if r.returncode not in (0, 1) or not os.path.exists(report):
        raise RuntimeError(f"the tool failed ({r.returncode}):\n{r.stderr[-3000:]}")
    with open(report) as f:
        return json.load(f), wall, r.stdout.strip().splitlines()[-1]


def score_set(rows, rep):
    by = {os.path.abspath(e["input"]): e for e in rep["files"]}
    err, conf, pc, nothing, failed, any_err = [], [], [], [], [], []
    pca = {v: [] for v in PCA_VARIANTS}
    for r in rows:
        e = by.get(os.path.abspath(r["path"]))
        if e is None or e["error"]:
            failed.append((r["path"], e["error"] if e else "not in the report"))
            continue
        err.append(angle_deg(e["up"], r["truth"]))
        # the answer or one of the alternatives the report names (what a reviewer chooses among)
        any_err.append(min([err[-1]] + [angle_deg(a["up"], r["truth"]) for a in (e.get("alternatives") or ())]))
        conf.append(e["confidence"])
        pc.append(e.get("p_correct"))
        nothing.append(angle_deg([0, 0, 1], r["truth"]))
        for v in PCA_VARIANTS:
            pca[v].append(angle_deg(pca_up(r["base"], *v), r["truth"]))
    pca_s = {f"{a}/{s}": summarize(e) for (a, s), e in pca.items()}
    best = max(pca_s, key=lambda k: (pca_s[k].get("acc15", 0), pca_s[k].get("acc5", 0)))
    return dict(agent=summarize(err), with_alternatives=summarize(any_err), do_nothing=summarize(nothing),
                pca_best=best, pca=pca_s, failed=failed, err=err, conf=conf, p_correct=pc, any_err=any_err)


def signal_scores(files: dict, checkpoint, tta: int) -> dict:
    """The confidence's two parts, in process on the same files (``--signals``): for each of
    ``confidence``, ``agreement`` (TTA spread) and ``self_check`` (auxiliary head at the final
    state), the AUROC for ≤15° and the calibration table."""
    from upright_jax.orient import Orienter, read_document
    from upright_jax.orient.core import check_points

    o = Orienter(checkpoint=checkpoint, tta=tta)
    clouds, truth = [], []
    for rows in files.values():
        for r in rows:
            try:
                d = read_document(r["path"])
                check_points(d.vertices)
            except Exception:  # noqa: BLE001 - failures are counted by the CLI run
                continue
            clouds.append(o.sample(d.vertices, d.faces))
            truth.append(r["truth"])
    preds = o.predict(clouds)
    err = np.array([angle_deg(p["up"], t) for p, t in zip(preds, truth)])
    out = {}
    for k in ("confidence", "agreement", "self_check"):
        sc = np.array([float(p[k]) for p in preds])
        out[k] = {"auroc15": auroc(sc, err <= 15), "calibration": calibration(sc, err)}
    return out


# ----------------------------------------------------------------------------- speed


def speed_files(d: str, n: int, seed: int) -> float:
    """``n`` OBJ meshes of 20,480 faces: icospheres with a random low-frequency bump field, stretched
    and turned at random.  Returns the mean face count."""
    os.makedirs(d, exist_ok=True)
    base = trimesh.creation.icosphere(subdivisions=5)
    rng = np.random.default_rng(seed)
    for i in range(n):
        v = base.vertices.copy()
        k = rng.normal(size=(4, 3))
        bump = 1 + 0.25 * np.tanh(np.sin(v @ k.T * 2.0).sum(1))
        v = v * bump[:, None] * rng.uniform(0.4, 1.6, 3)
        Q = seeded_rotation(seed, f"speed{i}")
        trimesh.Trimesh(v @ Q.T, base.faces, process=False).export(os.path.join(d, f"m{i:03d}.obj"))
    return float(len(base.faces))


# ----------------------------------------------------------------------------- report


def ci15(s):
    """The Wilson 95 % interval of a summary's ≤15° accuracy."""
    if not s.get("n"):
        return ""
    from paper_common import wilson

    lo, hi = wilson(s["acc15"], int(s["n"]))
    return f"[{lo:.2f}, {hi:.2f}]"


def fmt_acc(s):
    if not s.get("n"):
        return "–"
    return f"{s['acc15']:.3f} / {s['acc10']:.3f} / {s['acc5']:.3f}"


def to_markdown(res: dict) -> str:
    L = [f"# `python -m upright_jax.orient` on real files ({res['date']})", "",
         f"Checkpoint: `{res['checkpoint']}`"
         + f"; TTA K = {res['tta']}; seed {res['seed']}; "
         + {"sphere": "files turned by uniform random rotations; ",
            "cube": "files turned by random turns between signed axes (the 24 of the cube); "}[res.get("rotations", "sphere")]
         + ("the tool run with `--axis-aligned`; " if res.get("axis_aligned") else "")
         + ("the tool run with `--ranker` (the shipped candidate ranker, `assets/models/candidates`); "
            if res.get("ranker") else "") +
         f"{res['machine']}.", "",
         "| files | format | n | tool ≤15 / ≤10 / ≤5 | tool mean / median | do nothing | PCA axis (best variant) |",
         "|---|---|---|---|---|---|---|"]
    for label, r in res["sets"].items():
        a = r["agent"]
        pca = r["pca"][r["pca_best"]]
        L.append(f"| {label} | {r['format']} | {a.get('n', 0)} | **{fmt_acc(a)}** | "
                 f"{a.get('mean_err_deg', float('nan')):.1f}° / {a.get('median_err_deg', float('nan')):.1f}° | "
                 f"{fmt_acc(r['do_nothing'])} | {fmt_acc(pca)} ({r['pca_best']}) |")
    if any("without_ranker" in r for r in res["sets"].values()):
        L += ["", "The same files through the tool without `--ranker` (its default), in the same run:", "",
              "| files | n | with `--ranker` ≤15 / ≤10 / ≤5 [95 % CI of ≤15] | without ≤15 / ≤10 / ≤5 [95 % CI of ≤15] |",
              "|---|---|---|---|"]
        for label, r in res["sets"].items():
            w, a = r.get("without_ranker") or {}, r["agent"]
            L.append(f"| {label} | {a.get('n', 0)} | {fmt_acc(a)} {ci15(a)} | {fmt_acc(w)} {ci15(w)} |")
    L += ["", "PCA variants: `least`/`greatest` = the axis of least/greatest spread; `below`/`above` = signed "
          "so that more of the points lie below/above the centroid.", ""]
    if any((r.get("with_alternatives") or {}).get("n") and r["with_alternatives"] != r["agent"]
           for r in res["sets"].values()):
        L += ["The answer or one of the alternatives the report names (`alternatives`: the model's next answers, "
              "at least 45° apart; what `--write-alternatives` writes for a file to check), whichever is "
              "closest: what a person choosing among them gets.", "",
              "| files | n | answer ≤15 / ≤10 / ≤5 | answer or an alternative ≤15 / ≤10 / ≤5 |", "|---|---|---|---|"]
        for label, r in res["sets"].items():
            L.append(f"| {label} | {r['agent'].get('n', 0)} | {fmt_acc(r['agent'])} | **{fmt_acc(r['with_alternatives'])}** |")
        fl = res.get("flagged")
        if fl and fl["n"]:
            L += ["", f"Of the {fl['n']} files of {fl['of']} that the tool flags to check by hand (`p_correct` < "
                  f"{CHECK_BELOW:g}), the answer is within 15° in {fl['answer_acc15']:.3f}, the answer or an "
                  f"alternative in **{fl['with_alternatives_acc15']:.3f}**."]
        L.append("")
    L += [
          "Calibration (all files above): accuracy per bin of the reported confidence "
          f"(AUROC of the confidence for ≤15°: {res['auroc15']:.3f})." if res["auroc15"] is not None else
          "Calibration (all files above): accuracy per bin of the reported confidence.", "",
          "| confidence | n | mean confidence | ≤15° | ≤10° | ≤5° |", "|---|---|---|---|---|---|"]
    for row in res["calibration"]:
        f = lambda x: "–" if x is None else f"{x:.3f}"  # noqa: E731
        L.append(f"| {row['bin']} | {row['n']} | {f(row['mean_conf'])} | {f(row['acc15'])} | {f(row['acc10'])} | "
                 f"{f(row['acc5'])} |")
    if res.get("calibration_p"):
        fit = ("on the leave-one-collection-out answers of experiments/cross_collection.py, "
               "`assets/models/candidates" if res.get("ranker") else "on validation splits, `assets/models/orient")
        L += ["", f"The same files by the reported `p_correct` (the confidence calibrated {fit}/calibration.json`): "
              f"expected calibration error {res['ece_p']:.3f}, against "
              f"{res['ece_raw']:.3f} for the raw confidence read as a probability.", "",
              "| p_correct | n | mean p_correct | ≤15° |", "|---|---|---|---|"]
        for row in res["calibration_p"]:
            f = lambda x: "–" if x is None else f"{x:.3f}"  # noqa: E731
            L.append(f"| {row['bin']} | {row['n']} | {f(row['mean_conf'])} | {f(row['acc15'])} |")
    if res.get("signals"):
        L += ["", "The confidence's parts, in process on the same files (AUROC for ≤15°): " + ", ".join(
            f"{k} {v['auroc15']:.3f}" if v["auroc15"] is not None else f"{k} –" for k, v in res["signals"].items())]
    for s in res.get("speed", []):
        L += ["", f"Speed, TTA {s['tta']}{', `--ranker`' if s.get('ranker') else ''}: {s['files']} OBJ meshes of {s['faces']:.0f} faces through the CLI, end to "
              f"end (start-up, compilation, reading and writing): **{s['seconds']:.1f} s, {s['files_per_s']:.1f} "
              f"files/s**{' (target: 200 files in ≤ 20 s on 2 cores)' if s['files'] == 200 else ''}. The tool's own line: `{s['line'].split('; report')[0]}`"]
    for label, r in res["sets"].items():
        if r["failed"]:
            L += ["", f"{label}: {len(r['failed'])} file(s) failed: " +
                  "; ".join(f"{os.path.basename(p)}: {m}" for p, m in r["failed"][:10])]
    L += ["", f"Total time of the experiment: {res['total_seconds']:.1f} s."]
    return "\n".join(L) + "\n"


def write_text(path: str, text: str) -> None:
    atomic_write_text(path, text)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", default=None, help="default: the shipped assets/models/orient")
    ap.add_argument("--max-files", type=int, default=0, help="at most N meshes per collection (0: all)")
    ap.add_argument("--tta", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sh3d-root", default=os.path.join(PKGS, "sweethome3d-furniture"))
    ap.add_argument("--sh3d-default-root", default=os.path.join(PKGS, "sweethome3d", "usr", "share", "sweethome3d",
                                                                "sweethome3d.jar"),
                    help="the application's jar (package sweethome3d), for --collections sh3d_default")
    ap.add_argument("--collections", nargs="+", default=["sh3d", "flightgear"],
                    choices=["sh3d", "flightgear", "sh3d_default", "synthetic"],
                    help="sh3d, flightgear: their test splits; sh3d_default: every model of Sweet Home 3D's own "
                         "default catalog, a collection no model trained on (calibration pools what is run)")
    ap.add_argument("--fg-root", nargs="+",
                    default=[os.path.join(PKGS, "flightgear-data-models"), os.path.join(PKGS, "flightgear-data-ai")])
    ap.add_argument("--speed-files", type=int, default=200)
    ap.add_argument("--skip-speed", action="store_true")
    ap.add_argument("--speed-tta", default="4,1", help="TTA values to time the speed run with (default 4,1)")
    ap.add_argument("--note", default="", help="a note for the results (e.g. what else ran on the machine)")
    ap.add_argument("--rotations", default="sphere", choices=["sphere", "cube"],
                    help="how the files are turned: uniformly (sphere, default) or by one of the 24 turns between "
                         "signed axes (cube)")
    ap.add_argument("--axis-aligned", action="store_true", help="run the tool with --axis-aligned")
    ap.add_argument("--ignore-frame", action="store_true", help="run the tool with --ignore-frame (the files' own "
                    "frames not taken as evidence)")
    ap.add_argument("--ranker", action="store_true",
                    help="run the tool with --ranker (the shipped candidate ranker); the speed run then also times "
                         "the tool without it, in the same run")
    ap.add_argument("--signals", action="store_true", help="also score the confidence's parts (in process)")
    ap.add_argument("--keep", default=None, help="keep the generated files in this folder (default: a temp folder)")
    ap.add_argument("--out", default=None, help="OUT.md and OUT.json (default results/orient_files; --smoke: a "
                    "temporary folder)")
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import paper_common as C

    ap.add_argument("--smoke", action="store_true",
                    help=C.SMOKE_HELP + "; three synthetic meshes (no real files), TTA 1, no speed run")
    args = ap.parse_args(argv)
    if args.smoke:
        if args.collections == ap.get_default("collections"):
            args.collections = ["synthetic"]
        args.tta, args.skip_speed = 1, True
        args.out = args.out or os.path.join(C.smoke_out("orient_files"), "orient_files")
    args.out = args.out or os.path.join(REPO, "results", "orient_files")
    t_start = time.time()
    # the tool's flags, and without --ranker for the default beside it (``--ranker``'s comparisons)
    base_flags = (["--axis-aligned"] if args.axis_aligned else []) + (["--ignore-frame"] if args.ignore_frame else [])
    tool_flags = base_flags + (["--ranker"] if args.ranker else [])

    from upright_jax.data.loaders import load_flightgear, load_sweethome3d

    tmp_ctx = None if args.keep else tempfile.TemporaryDirectory(prefix="orient_files_")
    tmp = args.keep or tmp_ctx.name
    print("collecting meshes ...", flush=True)
    # (label, format, key, meshes) in the table's order: meshes first, then their partial scans
    collections = {"sh3d": ("Sweet Home 3D test", "obj", "sh3d",
                            lambda: test_meshes(load_sweethome3d, args.sh3d_root, args.max_files)),
                   "flightgear": ("FlightGear test", "glb", "fg",
                                  lambda: test_meshes(load_flightgear, args.fg_root, args.max_files)),
                   "sh3d_default": ("Sweet Home 3D default catalog (never trained on), all", "obj", "sh3dd",
                                    lambda: test_meshes(load_sweethome3d, args.sh3d_default_root, args.max_files,
                                                        only_split=None)),
                   "synthetic": ("synthetic shapes (smoke)", "obj", "syn", lambda: synthetic_meshes(args.max_files or 3))}
    got = {c: collections[c][3]() for c in args.collections}
    print("  " + "; ".join(f"{collections[c][0]}: {len(m)} meshes" for c, m in got.items()), flush=True)
    sets, keys = {}, {}
    for kind, fmt_of in (("meshes", None), ("partial scans", "ply_scan")):
        for c, meshes in got.items():
            label, fmt, key, _ = collections[c]
            sets[f"{label}, {kind}"] = (fmt_of or fmt, meshes)
            keys[f"{label}, {kind}"] = f"{key}_{'scan' if fmt_of else 'mesh'}"
    files = write_sets(tmp, {keys[k]: v for k, v in sets.items()}, args.seed, args.rotations)
    folder = os.path.join(tmp, "files")
    print(f"wrote {sum(len(v) for v in files.values())} files to {folder}; running the tool ...", flush=True)
    rep, wall, line = run_cli(folder, os.path.join(tmp, "out"), args.checkpoint, args.tta,
                              os.path.join(tmp, "report.json"), extra=tool_flags)
    print(f"  {line}  [{wall:.1f} s wall]", flush=True)
    base_rep = None
    if args.ranker:  # the same files through the tool without --ranker, for the comparison in the same run
        print("running the tool without --ranker on the same files ...", flush=True)
        base_rep, bwall, bline = run_cli(folder, os.path.join(tmp, "out_base"), args.checkpoint, args.tta,
                                         os.path.join(tmp, "report_base.json"),
                                         extra=base_flags)
        print(f"  {bline}  [{bwall:.1f} s wall]", flush=True)

    res = {"date": time.strftime("%Y-%m-%d"), "checkpoint": rep["summary"]["checkpoint"],
           "command": C.command_line(__file__, sys.argv[1:] if argv is None else argv),
           "tta": args.tta,
           "seed": args.seed, "rotations": args.rotations, "axis_aligned": bool(args.axis_aligned),
           "ranker": bool(args.ranker),
           "ignore_frame": bool(args.ignore_frame), "axis_frame_files": rep["summary"].get("axis_frame"),
           "machine": f"{os.cpu_count()} CPU cores, load average {os.getloadavg()[0]:.1f} at the start"
           + (f"; {args.note}" if args.note else ""), "sets": {}, "tool_line": line,
           "tool_wall_seconds": wall}
    all_err, all_conf, all_p, all_any = [], [], [], []
    for label, (fmt, _) in sets.items():
        r = score_set(files[keys[label]], rep)
        all_any += r.pop("any_err")
        all_err += r.pop("err")
        all_conf += r.pop("conf")
        all_p += r.pop("p_correct")
        r["format"] = {"obj": "OBJ", "glb": "GLB (from AC3D)", "ply_scan": "PLY point cloud"}[fmt]
        if base_rep is not None:
            b = score_set(files[keys[label]], base_rep)
            r["without_ranker"] = b["agent"]
        res["sets"][label] = r
    res["calibration"] = calibration(all_conf, all_err)
    res["auroc15"] = auroc(all_conf, np.asarray(all_err) <= 15)
    if all_p and all(p is not None for p in all_p):  # the tool's calibrated probability (p_correct)
        ok = np.asarray(all_err) <= 15
        res["calibration_p"] = calibration(all_p, all_err)
        res["ece_p"] = expected_calibration_error(np.asarray(all_p), ok)
        res["ece_raw"] = expected_calibration_error(np.asarray(all_conf), ok)
        flagged = np.asarray(all_p, float) < CHECK_BELOW  # the files the tool asks a person to check
        res["flagged"] = {"n": int(flagged.sum()), "of": len(all_p),
                          "answer_acc15": float(ok[flagged].mean()) if flagged.any() else None,
                          "with_alternatives_acc15": float((np.asarray(all_any)[flagged] <= 15).mean())
                          if flagged.any() else None}
    res["per_file"] = {"err_deg": all_err, "confidence": all_conf, "best_of_alternatives_err_deg": all_any}

    if args.signals:
        print("scoring the confidence's parts in process ...", flush=True)
        res["signals"] = signal_scores(files, args.checkpoint, args.tta)

    if not args.skip_speed:
        d = os.path.join(tmp, "speed")
        faces = speed_files(os.path.join(d, "in"), args.speed_files, args.seed)
        res["speed"] = []
        runs = [(k, r) for k in [int(x) for x in args.speed_tta.split(",") if x]
                for r in ((False, True) if args.ranker else (False,))]
        for k, with_ranker in runs:
            flags = base_flags + (["--ranker"] if with_ranker else [])
            name = f"{k}{'r' if with_ranker else ''}"
            print(f"speed: {args.speed_files} meshes of {faces:.0f} faces, TTA {k}"
                  f"{', --ranker' if with_ranker else ''} ...", flush=True)
            srep, swall, sline = run_cli(os.path.join(d, "in"), os.path.join(d, f"out{name}"), args.checkpoint, k,
                                         os.path.join(d, f"report{name}.json"), extra=flags)
            res["speed"].append({"tta": k, "ranker": with_ranker, "files": args.speed_files, "faces": faces,
                                 "seconds": swall, "files_per_s": args.speed_files / swall, "line": sline,
                                 "failed": srep["summary"]["failed"]})
            print(f"  {sline}; end to end {swall:.1f} s, {args.speed_files / swall:.1f} files/s", flush=True)

    res["total_seconds"] = time.time() - t_start
    md = to_markdown(res)
    print(md)
    write_text(args.out + ".md", md)
    write_text(args.out + ".json", json.dumps(res, indent=1, default=float) + "\n")
    print(f"wrote {args.out}.md and {args.out}.json; total time {res['total_seconds']:.1f} s")
    if tmp_ctx:
        tmp_ctx.cleanup()


if __name__ == "__main__":
    main()
