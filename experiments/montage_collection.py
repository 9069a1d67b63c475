"""A montage of a collection's shapes as the loader stores them (+Z up), seen from the side: to check
a loader's up convention by eye before trusting it.

    python experiments/montage_collection.py data/warzone.npz --out assets/montage_warzone.png
    python experiments/montage_collection.py --source warzone --root /tmp/pkgs/warzone2100-data \
        --out assets/montage_warzone.png        # straight from the loader (24 meshes, no file)

Each panel is one cloud, its stored up vector turned to the page's up, looked at along -Y (x to the
right, z up), coloured by depth; the title names the shape.  Shapes are a name-hashed choice spread
over the categories.  Deterministic.
"""

from __future__ import annotations

import argparse
import os
import sys
import zlib

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from upright_jax.data.dataset import DatasetError, load_dataset  # noqa: E402


def _to_z(up: np.ndarray) -> np.ndarray:
    """The rotation taking the unit vector ``up`` to +Z (Rodrigues)."""
    u = np.asarray(up, np.float64) / np.linalg.norm(up)
    z = np.array([0.0, 0.0, 1.0])
    v, c = np.cross(u, z), float(u @ z)
    if np.linalg.norm(v) < 1e-9:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K / (1 + c)


def pick(names, cats, n: int) -> list[int]:
    """``n`` indices, one cloud a shape, spread round-robin over categories, name-hashed within each."""
    first = {}
    for i, nm in enumerate(names):
        first.setdefault(nm, i)
    by_cat: dict = {}
    for nm, i in first.items():
        by_cat.setdefault(cats[i], []).append(i)
    for c in by_cat:
        by_cat[c].sort(key=lambda i: (zlib.crc32(names[i].encode()), names[i]))
    out, k = [], 0
    while len(out) < n and any(k < len(v) for v in by_cat.values()):
        for c in sorted(by_cat):
            if k < len(by_cat[c]) and len(out) < n:
                out.append(by_cat[c][k])
        k += 1
    return out


def montage(points, ups, titles, out: str, cols: int = 6, title: str = "") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = int(np.ceil(len(points) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(2.2 * cols, 2.4 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.set_axis_off()
    for ax, p, u, t in zip(axes.ravel(), points, ups, titles):
        q = (np.asarray(p, np.float64) - np.mean(p, 0)) @ _to_z(u).T
        order = np.argsort(-q[:, 1])  # far points first
        ax.scatter(q[order, 0], q[order, 2], c=q[order, 1], s=1.5, cmap="viridis", linewidths=0)
        ax.set_aspect("equal")
        ax.set_title(t, fontsize=6)
        ax.axhline(q[:, 2].min(), color="0.6", lw=0.5)  # the ground under the stored pose
    fig.suptitle(title + "  (side view along -Y, stored up = page up; grey line: lowest point)", fontsize=8)
    fig.tight_layout()
    tmp = out + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", nargs="?", help="a dataset file (.npz)")
    ap.add_argument("--source", help="instead of a file: a loader name (python -m upright_jax.data build's --source)")
    ap.add_argument("--root", action="append", help="with --source: the collection's folder")
    ap.add_argument("--n", type=int, default=None, help="default 24 (--smoke: 4)")
    ap.add_argument("--out", default=None, help="the PNG; required (--smoke: in a temporary folder)")
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import paper_common as C

    ap.add_argument("--smoke", action="store_true", help=C.SMOKE_HELP)
    a = ap.parse_args(argv)
    if a.smoke:
        a.data = a.data or (None if a.source else C.smoke_data())
        a.out = a.out or os.path.join(C.smoke_out("montage_collection"), "montage.png")
    if not a.out:
        ap.error("the following arguments are required: --out")
    a.n = a.n or (4 if a.smoke else 24)
    try:
        if a.data:
            ds = load_dataset(a.data)
            label = a.data
        elif a.source:
            from upright_jax.data.loaders import LOADERS

            root = a.root if a.root is None or len(a.root) > 1 else a.root[0]
            ds = LOADERS[a.source](root, max_shapes=4 * a.n, n_points=1024, progress=False)
            label = f"{a.source} (loader, {4 * a.n} meshes)"
        else:
            ap.error("give a dataset file or --source")
        names = ds.name.tolist()
        cats = [ds.category_names[c] for c in ds.category]
        idx = pick(names, cats, a.n)
        montage(ds.points[idx], ds.up[idx], [f"{cats[i]}: {names[i].split('/', 1)[-1][-28:]}" for i in idx],
                a.out, title=f"{label}: {len(set(names))} shapes")
    except (DatasetError, KeyError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {a.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
