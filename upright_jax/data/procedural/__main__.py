"""The procedural library's CLI: write a montage PNG and/or build a dataset ``.npz``.

    python -m upright_jax.data.procedural --montage assets/montage.png [--per-category 4]
    python -m upright_jax.data.procedural --build out.npz --n-shapes N [--scan partial --workers 2]
"""

from __future__ import annotations

import argparse
import sys
import time

from ..dataset import save_dataset
from .library import build_procedural
from .montage import render_montage


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m upright_jax.data.procedural", description=__doc__.split("\n")[0])
    ap.add_argument("--montage", help="write a montage PNG here")
    ap.add_argument("--per-category", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--categories", nargs="*", default=None, help="montage only these categories")
    ap.add_argument("--build", help="write a dataset .npz here")
    ap.add_argument("--n-shapes", type=int, default=10000)
    ap.add_argument("--n-points", type=int, default=2048)
    ap.add_argument("--scan", default="complete")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    if not args.montage and not args.build:
        ap.error("nothing to do: give --montage and/or --build")
    if args.montage:
        render_montage(args.montage, per_category=args.per_category, seed=args.seed, categories=args.categories)
        print(f"wrote {args.montage}")
    if args.build:
        t0 = time.perf_counter()
        ds = build_procedural(args.n_shapes, args.n_points, seed=args.seed, scan=args.scan, workers=args.workers)
        dt = time.perf_counter() - t0
        save_dataset(ds, args.build)
        print(f"{ds.summary()}\n{dt:.1f} s ({1000 * dt / len(ds):.1f} ms/shape, {args.workers} workers) -> {args.build}")


if __name__ == "__main__":
    sys.exit(main())
