"""Near-duplicate shapes between two collections: before a collection is called "never seen",
check that none of its shapes is (nearly) a shape the model trained on under another name.

    python experiments/near_duplicates.py data/sh3d_default.npz data/sh3d.npz \
        [--files pkgs/sweethome3d/usr/share/sweethome3d/sweethome3d.jar pkgs/sweethome3d-furniture] \
        --md results/near_duplicates_sh3d_default.md

Each upright cloud is centred and scaled to unit RMS radius.  For each shape of the first
collection the distance to every shape of the second is the symmetric Chamfer distance (mean
nearest-neighbour distance, both ways), minimised over the four quarter turns about the up axis
(a catalog may store the same model facing another way).  A first pass at ``--coarse`` points
finds each shape's ``--top`` nearest candidates; they are measured again at ``--points`` points.
The scale of "the same shape" is the distance between a shape's own two disjoint halves of
``--points`` points: a pair within ``--tau`` times that is a near-duplicate (two samplings of
one surface land on either side of it by chance, so ``--tau`` 1 would miss about half of the
true copies).  So that the two compare alike, a query shape is always the first ``--points``
points of a fixed permutation of its cloud, a reference shape the next ``--points`` (the stored
clouds need twice ``--points``).  ``--files`` also compares the model
files of the two collections' archives byte for byte; ``--keep-unique`` writes the collection
without its near-duplicates, to score a model on what is unseen in shape as well as in name.
Deterministic.
"""

from __future__ import annotations

import argparse
import datetime
import glob
import hashlib
import os
import platform
import sys
import zipfile

import numpy as np
from scipy.spatial import cKDTree

sys.path[:0] = [os.path.dirname(os.path.dirname(os.path.abspath(__file__))), os.path.dirname(os.path.abspath(__file__))]
import paper_common as C  # noqa: E402
from upright_jax.data.dataset import SPLITS, atomic_write_text, load_dataset, save_dataset  # noqa: E402


def normalise(points: np.ndarray, n: int, half: int = 0) -> np.ndarray:
    """(N, 3) → (n, 3): the first (half 0) or the next (half 1) n points of a fixed permutation,
    centred, unit RMS radius."""
    if (half + 1) * n > len(points):
        raise ValueError(f"{(half + 1) * n} points asked of a cloud of {len(points)}")
    idx = np.random.default_rng(0).permutation(len(points))[half * n:(half + 1) * n]
    p = np.asarray(points, np.float64)[idx]
    p = p - p.mean(0)
    return p / max(np.sqrt((p ** 2).sum(1).mean()), 1e-12)


def quarter_turns(p: np.ndarray) -> list[np.ndarray]:
    out, q = [], p
    for _ in range(4):
        out.append(q)
        q = q @ np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90° about +z
    return out


def chamfer(a: np.ndarray, tree_b: cKDTree, b: np.ndarray, tree_a: cKDTree) -> float:
    return 0.5 * (tree_b.query(a)[0].mean() + tree_a.query(b)[0].mean())


def distances(query: list[np.ndarray], ref: list[np.ndarray], pairs=None) -> np.ndarray:
    """(len(query), len(ref)) Chamfer distances, each the best of the quarter turns of the query;
    with ``pairs`` (a boolean mask of that shape) only those are measured, the rest are inf."""
    ref_trees = [cKDTree(r) for r in ref]
    out = np.full((len(query), len(ref)), np.inf)
    for i, q in enumerate(query):
        cols = range(len(ref)) if pairs is None else np.flatnonzero(pairs[i])
        turns = [(t, cKDTree(t)) for t in quarter_turns(q)]
        for j in cols:
            out[i, j] = min(chamfer(t, ref_trees[j], ref[j], tt) for t, tt in turns)
    return out


def self_distance(points: np.ndarray, n: int) -> float:
    """One shape's two disjoint halves of its points: the distance two copies of a shape have."""
    a, b = normalise(points, n), normalise(points, n, 1)
    return chamfer(a, cKDTree(b), b, cKDTree(a))


MODEL_EXTENSIONS = (".obj", ".mtl", ".3ds", ".dae", ".zip")


def model_files(archives: list[str]) -> dict[str, str]:
    """SHA-1 of every model file (OBJ, MTL, 3DS, DAE, nested zip) in the zips (``.sh3f``, ``.jar``)
    given or found under the folders given → ``archive!member``."""
    paths = []
    for a in archives:
        paths += glob.glob(os.path.join(a, "**", "*.sh3f"), recursive=True) if os.path.isdir(a) else [a]
    out = {}
    for path in sorted(paths):
        with zipfile.ZipFile(path) as z:
            for n in z.namelist():
                if n.lower().endswith(MODEL_EXTENSIONS):
                    out[hashlib.sha1(z.read(n)).hexdigest()] = f"{os.path.basename(path)}!{n}"
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("query", nargs="?", help="required (--smoke: the tiny library's complete clouds)")
    ap.add_argument("reference", nargs="*", help="required (--smoke: its partial scans)")
    ap.add_argument("--points", type=int, default=None, help="default 1024 (--smoke: 64)")
    ap.add_argument("--coarse", type=int, default=None, help="default 256 (--smoke: 32)")
    ap.add_argument("--top", type=int, default=5)
    ap.add_argument("--tau", type=float, default=1.25,
                    help="a pair is a near-duplicate when its distance is at most tau times the query's own copy's")
    ap.add_argument("--files", nargs=2, metavar=("QUERY_ARCHIVES", "REFERENCE_ARCHIVES"), default=None,
                    help="also look for byte-identical model files between the two collections' archives "
                         "(a .jar/.sh3f, or a folder searched for .sh3f; separate several with ':')")
    ap.add_argument("--keep-unique", nargs=2, action="append", default=[], metavar=("IN", "OUT"),
                    help="write IN (the query collection, or another dataset of the same shapes, e.g. its partial "
                         "scans) without the clouds of the query's near-duplicate names to OUT (repeatable)")
    ap.add_argument("--md", default=None)
    ap.add_argument("--smoke", action="store_true", help=C.SMOKE_HELP)
    a = ap.parse_args(argv)
    if a.smoke:
        a.query = a.query or C.smoke_data()
        a.reference = a.reference or [C.smoke_data("partial")]
        a.md = a.md or os.path.join(C.smoke_out("near_duplicates"), "near_duplicates.md")
    if not a.query or not a.reference:
        ap.error("the following arguments are required: query, reference")
    a.points = a.points or (64 if a.smoke else 1024)
    a.coarse = a.coarse or (32 if a.smoke else 256)
    for src, dst in a.keep_unique:  # before any work
        if os.path.abspath(src) == os.path.abspath(dst):
            raise SystemExit(f"error: {dst}: --keep-unique would write over its input")
    q = load_dataset(a.query)
    split_names = {v: k for k, v in SPLITS.items()}
    self_d = np.array([self_distance(p, a.points) for p in q.points])
    lines = [f"- each shape's two halves of {a.points} points (two copies of one shape): "
             f"median {np.median(self_d):.3f}, max {self_d.max():.3f}"]
    all_dups: set[str] = set()
    for ref_path in a.reference:
        r = load_dataset(ref_path)
        coarse = distances([normalise(p, a.coarse) for p in q.points], [normalise(p, a.coarse, 1) for p in r.points])
        keep = np.zeros_like(coarse, bool)
        np.put_along_axis(keep, np.argsort(coarse, axis=1)[:, :a.top], True, axis=1)
        fine = distances([normalise(p, a.points) for p in q.points], [normalise(p, a.points, 1) for p in r.points],
                         keep)
        best, which = fine.min(1), fine.argmin(1)
        ratio = best / np.maximum(self_d, 1e-12)
        dup = np.flatnonzero(ratio <= a.tau)
        all_dups.update(str(q.name[i]) for i in dup)
        lines += [f"- against `{ref_path}` ({len(r)} shapes): each shape's nearest, min {best.min():.3f}, "
                  f"5th percentile {np.percentile(best, 5):.3f}, median {np.median(best):.3f}; "
                  f"**{len(dup)}** within {a.tau} times their own copy's distance of a reference shape"
                  + (", by that ratio:" if len(dup) else "; the closest five:")]
        for i in (dup[np.argsort(ratio[dup])] if len(dup) else np.argsort(ratio)[:5]):
            lines.append(f"  - `{q.name[i]}` nearest `{r.name[which[i]]}` ({split_names[int(r.split[which[i]])]} "
                         f"split): {best[i]:.3f} (its own copy: {self_d[i]:.3f}; ratio {ratio[i]:.2f})")
    for src, dst in a.keep_unique:
        d = load_dataset(src)
        keep = ~np.isin(d.name, sorted(all_dups))
        save_dataset(d.subset(keep), dst)
        lines.append(f"- wrote `{dst}`: `{src}` without the near-duplicates' {int((~keep).sum())} clouds, "
                     f"{int(keep.sum())} left ({len(set(d.name[keep].tolist()))} shapes)")
    if a.files:
        qf, rf = (model_files(x.split(":")) for x in a.files)
        same = sorted((qf[h], rf[h]) for h in qf.keys() & rf.keys())
        lines.append(f"- model files: {len(qf)} in `{a.files[0]}`, {len(rf)} in `{a.files[1]}`, "
                     f"**{len(same)}** byte-identical" + "".join(f"\n  - `{x}` = `{y}`" for x, y in same))
    head = (f"{datetime.date.today()} {platform.machine()} {os.cpu_count()} CPUs; near-duplicates of "
            f"`{a.query}` ({len(q)} shapes): Chamfer at unit RMS radius, best of 4 quarter turns about up, "
            f"{a.coarse} points to find the {a.top} nearest, {a.points} to measure them; tau {a.tau}")
    text = "\n".join([head, ""] + lines) + "\n"
    print(text, end="")
    if a.md:
        atomic_write_text(a.md, text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
