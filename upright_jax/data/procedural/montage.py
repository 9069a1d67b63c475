"""The montage: a shaded grid of library meshes, one row per category, drawn with matplotlib
(no pyplot) and written atomically.
"""

from __future__ import annotations

import math

import numpy as np

from ..dataset import atomic_write
from .library import CATEGORIES, make_mesh, shape_seed, variant_of
from .mesh_kit import unit


_COLORS = {
    "plane": "#9fb3c8", "cabinet": "#b08457", "car": "#c0392b", "chair": "#8e6e53", "lamp": "#e6c36a",
    "couch": "#5d7ea8", "table": "#a47148", "watercraft": "#e8e8e8", "bathtub": "#f0f0f0", "bicycle": "#3b7dd8",
    "cup": "#e9d8c4", "dog": "#b98b5e", "fruit": "#d35400", "person": "#d9a38b", "bottle": "#3c8d5a", "mug": "#7f8c8d",
}


def _draw_mesh(ax, mesh, color, elev=18.0, azim=-58.0):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    import matplotlib.colors as mcolors

    v = np.asarray(mesh.vertices)
    f = np.asarray(mesh.faces)
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(n, axis=1)
    keep = area > area.max() * 1e-9
    tri, n = tri[keep], n[keep] / area[keep, None]
    # light from the camera side, above; two-sided lambert shading
    e, a = math.radians(elev), math.radians(azim)
    cam = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    light = unit(cam + np.array([0, 0, 0.8]) + 0.3 * np.cross([0, 0, 1], cam))
    lam = np.abs(n @ light)
    base = np.array(mcolors.to_rgb(color))
    shade = (0.25 + 0.75 * lam)[:, None] * base[None]
    cols = np.c_[np.clip(shade, 0, 1), np.ones(len(shade))]
    pc = Poly3DCollection(tri, facecolors=cols, edgecolors=cols, linewidths=0.15)
    ax.add_collection3d(pc)
    lo, hi = v.min(0), v.max(0)
    c, rad = (lo + hi) / 2, (hi - lo).max() / 2 * 1.02
    ax.set_xlim(c[0] - rad, c[0] + rad)
    ax.set_ylim(c[1] - rad, c[1] + rad)
    ax.set_zlim(c[2] - rad, c[2] + rad)
    ax.set_box_aspect((1, 1, 1), zoom=1.35)
    ax.view_init(elev=elev, azim=azim)
    ax.set_axis_off()


def montage_seeds(category: str, n: int, seed: int = 0) -> list[int]:
    """Mesh seeds of dataset ``seed`` to show: new structural variants first, in shape order."""
    chosen, seen, rest = [], set(), []
    for k in range(60 * n):
        s = shape_seed(seed, k)
        v = variant_of(category, s).split("-")[0]
        (rest if v in seen else chosen).append(s)
        seen.add(v)
        if len(chosen) >= n:
            break
    return (chosen + rest)[:n]


def render_montage(out_png: str, per_category: int = 4, seed: int = 0, categories=None, dpi: int = 70) -> str:
    """Shaded grid of ``per_category`` meshes per category (one row each), written atomically."""
    from matplotlib.figure import Figure  # no pyplot: leaves the caller's backend alone
    import mpl_toolkits.mplot3d  # noqa: F401  (registers the 3d projection)

    cats = list(categories) if categories is not None else list(CATEGORIES)
    picks = {c: montage_seeds(c, per_category, seed) for c in cats}
    fig = Figure(figsize=(2.3 * per_category + 1.0, 2.3 * len(cats)))
    for i, c in enumerate(cats):
        for j in range(per_category):
            ax = fig.add_subplot(len(cats), per_category, i * per_category + j + 1, projection="3d")
            s = picks[c][j]
            _draw_mesh(ax, make_mesh(c, s), _COLORS[c])
            ax.text2D(0.5, 0.03, variant_of(c, s), transform=ax.transAxes, ha="center", fontsize=8, color="#444")
        fig.text(0.005, 1 - (i + 0.5) / len(cats), c, fontsize=12, weight="bold", va="center", rotation=90)
    fig.subplots_adjust(left=0.04, right=1, top=1, bottom=0, wspace=0.0, hspace=0.0)
    atomic_write(out_png, lambda tmp: fig.savefig(tmp, dpi=dpi), suffix=".png")
    return out_png
