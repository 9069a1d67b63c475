"""Build and inspect cached datasets.

    python -m upright_jax.data build --source flightgear --root /tmp/pkgs/flightgear-data-models \\
        --root /tmp/pkgs/flightgear-data-ai --scan complete --n-points 2048 --out data/flightgear.npz
    python -m upright_jax.data build --source modelnet-resampled --root /tmp/modelnet40_normal_resampled \\
        --n-points 2048 --out data/modelnet40.npz
    python -m upright_jax.data build --source zeroad --root /tmp/pkgs/0ad-data --out data/zeroad.npz
    python -m upright_jax.data info data/flightgear.npz
    python -m upright_jax.data subset data/sh3d.npz --train-fraction 0.5 --out data/sh3d_half.npz

Errors (a missing folder, an unreadable file, an empty result) print one line on stderr naming the
file and exit with status 2.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

from .dataset import DatasetError, load_dataset, save_dataset, train_subset

SOURCES = ("procedural", "modelnet", "modelnet-resampled", "modelnet-h5", "shapenet", "uprightrl-h5", "folder",
           "sweethome3d", "flightgear", "zeroad", "warzone", "megaglest", "kicad")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m upright_jax.data", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="build a dataset file from a shape collection")
    b.add_argument("--source", required=True, choices=SOURCES)
    b.add_argument("--root", action="append", default=None,
                   help="collection folder or file (repeat for several, e.g. the two FlightGear packages)")
    b.add_argument("--scan", default="complete", choices=("complete", "partial", "single"))
    b.add_argument("--n-points", type=int, default=2048)
    b.add_argument("--n-shapes", type=int, default=None, help="procedural: number of shapes")
    b.add_argument("--max-shapes", type=int, default=None, help="use at most this many meshes (name-hashed subset)")
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--scans-per-mesh", type=int, default=1)
    b.add_argument("--up", default="+z", help="folder: the meshes' up axis (+x,-x,+y,-y,+z,-z)")
    b.add_argument("--csv", default=None, help="folder: CSV with columns file,category")
    b.add_argument("--categories", default=None, help="comma-separated categories to keep")
    b.add_argument("--category", default=None, help="uprightrl-h5: the category of the file(s)")
    b.add_argument("--modelnet-classes", type=int, default=40, choices=(10, 40),
                   help="modelnet-resampled: use the modelnet10_* or modelnet40_* split lists")
    b.add_argument("--split-n", type=int, default=None,
                   help="uprightrl-h5: first n shapes test, next n val (default: the paper's n per category)")
    b.add_argument("--depth-noise", type=float, default=None, help="partial/single: gaussian depth noise std")
    b.add_argument("--rotation", default=None, choices=("hemisphere", "sphere"), help="single: pose distribution")
    b.add_argument("--quiet", action="store_true", help="no progress bar")
    b.add_argument("--out", required=True)
    t = sub.add_parser("subset", help="keep a fraction of the train split's shapes (by name); val and test unchanged")
    t.add_argument("file")
    t.add_argument("--train-fraction", type=float, required=True,
                   help="the fraction of training shapes kept, chosen by a hash of the name (every cloud of a kept "
                        "name is kept, so complete and partial subsets agree)")
    t.add_argument("--out", required=True)
    i = sub.add_parser("info", help="print a dataset file's summary")
    i.add_argument("file")
    return ap


def _build(a) -> int:
    t0 = time.time()
    scan_params = {}
    if a.depth_noise is not None:
        if a.scan == "complete":
            raise DatasetError("--depth-noise applies to partial and single scans only")
        scan_params["depth_noise"] = a.depth_noise
    if a.rotation is not None:
        if a.scan != "single":
            raise DatasetError("--rotation applies to single scans only")
        scan_params["rotation"] = a.rotation
    cats = [c.strip() for c in a.categories.split(",") if c.strip()] if a.categories else None
    root = a.root if a.root is None or len(a.root) > 1 else a.root[0]
    where = root if isinstance(root, str) else (os.pathsep.join(root) if root else "(default location)")
    print(f"building {a.source} from {where}: {a.scan} clouds of {a.n_points} points, seed {a.seed} -> {a.out}",
          file=sys.stderr, flush=True)
    from .loaders import BuildReport

    rep = BuildReport()
    common = dict(scan=a.scan, n_points=a.n_points, seed=a.seed, progress=not a.quiet, report=rep,
                  **scan_params)
    if a.source == "procedural":
        try:
            from .procedural import build_procedural
        except ImportError as e:
            raise DatasetError(f"procedural data is not available ({e})") from e
        ds = build_procedural(a.n_shapes or 1000, a.n_points, a.seed, a.scan, progress=not a.quiet,
                              **scan_params)
    else:
        from . import loaders

        more = dict(scans_per_mesh=a.scans_per_mesh, max_shapes=a.max_shapes, categories=cats)
        if a.source in ("modelnet", "modelnet-resampled", "modelnet-h5", "shapenet", "folder", "uprightrl-h5") \
                and not root:
            raise DatasetError(f"--source {a.source} needs --root")
        if isinstance(root, list) and a.source not in ("flightgear", "sweethome3d", "zeroad", "warzone", "megaglest",
                                                       "kicad"):
            raise DatasetError(f"--source {a.source} takes one --root")
        try:
            if a.source == "folder":
                ds = loaders.load_folder(root, up=a.up, csv_path=a.csv, **common, **more)
            elif a.source == "uprightrl-h5":
                ds = loaders.load_uprightrl_h5(root, category=a.category, split_n=a.split_n, n_points=a.n_points,
                                               seed=a.seed, progress=not a.quiet, categories=cats,
                                               max_shapes=a.max_shapes, report=rep)
            elif a.source == "modelnet-resampled":
                ds = loaders.load_modelnet_resampled(root, classes=a.modelnet_classes, **common, **more)
            else:
                ds = loaders.LOADERS[a.source](root, **common, **more)
        except DatasetError:
            if rep.skipped:
                print(rep.format(), file=sys.stderr)
            raise
    if rep.source:
        print(rep.format(), file=sys.stderr)
    save_dataset(ds, a.out)
    print(ds.summary(), file=sys.stderr)
    print(f"wrote {a.out} ({os.path.getsize(a.out) / 1e6:.1f} MB) in {time.time() - t0:.1f} s", file=sys.stderr)
    return 0


def _subset(a) -> int:
    if os.path.abspath(a.out) == os.path.abspath(a.file):
        raise DatasetError(f"{a.out}: --out is the input file; write the subset elsewhere")
    ds = load_dataset(a.file)
    sub = train_subset(ds, a.train_fraction)
    save_dataset(sub, a.out)
    n = lambda d: len(set(d.name[d.split == 0].tolist()))  # noqa: E731
    print(f"{a.file}: kept {n(sub)} of {n(ds)} training shapes ({int((sub.split == 0).sum())} clouds), every val "
          f"and test cloud -> {a.out}", file=sys.stderr)
    return 0


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"warning: {message}", file=sys.stderr if file is None else file, flush=True)


def main(argv=None) -> int:
    a = _parser().parse_args(argv)
    warnings.showwarning = _show_warning
    try:
        if a.cmd == "info":
            ds = load_dataset(a.file)
            print(ds.summary())
            print(f"prerotated={ds.prerotated}")
            return 0
        if a.cmd == "subset":
            return _subset(a)
        return _build(a)
    except (DatasetError, ValueError) as e:  # DatasetError is a ValueError
        print(f"error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"error: {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
