"""``experiments/near_duplicates.py`` for large reference sets: the same report, with its first
(coarse Chamfer) pass run only on each query shape's ``--prefilter`` nearest reference shapes by a
cheap descriptor, instead of on every reference shape.

    python experiments/near_duplicates_prefiltered.py data/kicad.npz data/sh3d.npz data/flightgear.npz ... \
        --md results/near_duplicates_kicad.md          # every option of near_duplicates.py, plus --prefilter

The plain script measures every (query, reference) pair at 256 points: about 3 ms a pair on one
core, so an hour and more for a collection of 700 shapes against the 3,000 of the others.  The
descriptor is the 2D histogram of a normalised cloud's points over (distance from the up axis,
height): it does not change under turns about the up axis, like the script's best-of-four-quarter-
turns Chamfer, and two copies of one shape have nearly the same histogram.  Pairs outside a query's
``--prefilter`` nearest by histogram (L1) are never measured; everything after (the ``--top``
nearest by coarse Chamfer, measured again at ``--points``, the ``--tau`` test, ``--keep-unique``)
is the plain script's own code.  Deterministic.

How much it misses (2026-12-20): of the 24 near-duplicates the plain script finds in
``sh3d_default`` against ``sh3d``, ``--prefilter 32`` keeps 23 and 128 (the default) all 24, with the
same distances.  It does miss weak nearest neighbours: for 15 shapes each of warzone and megaglest
against zeroad and of kicad against sh3d, the plain coarse pass's nearest is among the histogram's
32 for 0.60 to 0.73 of them; only pairs that are close in Chamfer (copies) have close histograms.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import near_duplicates as nd  # noqa: E402
from upright_jax.data.dataset import atomic_write_text  # noqa: E402

R_EDGES = np.linspace(0.0, 2.5, 9)
Z_EDGES = np.linspace(-2.5, 2.5, 11)


def descriptor(p: np.ndarray) -> np.ndarray:
    """A normalised (centred, unit RMS radius, +Z up) cloud → its (radius, height) histogram, sums to 1."""
    r = np.hypot(p[:, 0], p[:, 1])
    h, _, _ = np.histogram2d(np.clip(r, 0, 2.4999), np.clip(p[:, 2], -2.4999, 2.4999), bins=(R_EDGES, Z_EDGES))
    return (h / max(h.sum(), 1)).ravel()


def prefilter_mask(query, ref, k: int) -> np.ndarray:
    """(len(query), len(ref)) bool: each query's ``k`` nearest reference clouds by histogram L1."""
    dq = np.stack([descriptor(q) for q in query])
    dr = np.stack([descriptor(r) for r in ref])
    mask = np.zeros((len(query), len(ref)), bool)
    k = min(k, len(ref))
    for i in range(len(query)):
        d = np.abs(dr - dq[i]).sum(1)
        mask[i, np.argsort(d, kind="stable")[:k]] = True
    return mask


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(add_help=False)
    ap.add_argument("--prefilter", type=int, default=128)
    ap.add_argument("--md", default=None)
    a, rest = ap.parse_known_args(argv)
    full = nd.distances

    def distances(query, ref, pairs=None):
        if pairs is None:  # the coarse pass: only the histogram's nearest
            pairs = prefilter_mask(query, ref, a.prefilter)
        return full(query, ref, pairs)

    nd.distances = distances
    try:
        rc = nd.main(rest + (["--md", a.md] if a.md else []))
    finally:
        nd.distances = full
    if a.md and rc == 0:
        with open(a.md) as fh:
            head, _, body = fh.read().partition("\n")
        note = (f"; coarse pass on each shape's {a.prefilter} nearest by a (radius, height) histogram "
                f"(experiments/near_duplicates_prefiltered.py)")
        atomic_write_text(a.md, head + note + "\n" + body)
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
