"""A procedural library of upright meshes: 16 categories, several structural variants each.

Every mesh is built upright by construction: +Z is up and the object rests on the plane z = 0
(its lowest vertex is at z = 0).  The hanging lamps (``pendant``, ``chandelier``) follow the same
z = 0 convention for their lowest point, but they are held from above: a cord or chain runs up to
a ceiling canopy at the top of the mesh.

Shapes vary the way real objects do: every category has several structural variants (a chair can
be a four-legged dining chair, an armchair, a stool, an office chair on a star base, a sled or
cantilever chair or a rocking chair), random optional parts (arms, stretchers, drawers, cushions,
masts, landing gear ...), a random number of parts (seats, drawers, shelves, engines, spokes ...)
and random proportions over realistic ranges.  The meshes are low-poly (cylinders with 8 to 24
sections) and are assembled from simple parts (boxes, frustums, lathes, lofts, swept tubes,
tori, ellipsoids) concatenated into one triangle soup; no boolean operations.

API
---
``CATEGORIES``                      the 16 category names, in order
``VARIANTS``                        ``{category: (variant names ...)}``
``variant_of(category, seed)``      the structural variant ``make_mesh`` builds for these args
``is_hanging(category, seed)``      True for lamps hanging from the ceiling
``make_mesh(category, seed)``       a ``trimesh.Trimesh``, deterministic per (category, seed)
``shape_seed(seed, k)``             the mesh seed of shape ``k`` of a category in a dataset
``build_procedural(n_shapes, ...)`` a ``ShapeDataset`` of point clouds (multiprocessing, tqdm)
``render_montage(out_png, ...)``    a shaded grid, one row per category

``python -m upright_jax.data.procedural --montage assets/montage.png`` writes the montage and
``--build out.npz --n-shapes N`` writes a dataset.
"""

from __future__ import annotations

import argparse
import functools
import math
import multiprocessing as mp
import sys
import warnings
import time

import numpy as np
import trimesh

from . import scans
from .dataset import DatasetError
from .dataset import ShapeDataset, atomic_write, save_dataset, split_by_name

# Bump when the shapes change: the cached datasets are keyed by it.
LIBRARY_VERSION = 3

CATEGORIES: list[str] = [
    "plane", "cabinet", "car", "chair", "lamp", "couch", "table", "watercraft",
    "bathtub", "bicycle", "cup", "dog", "fruit", "person", "bottle", "mug",
]

# (variant, weight) per category; the variant is the first draw of the shape's generator.
_VARIANT_WEIGHTS: dict[str, tuple[tuple[str, float], ...]] = {
    "plane": (("airliner", 3), ("fighter", 2), ("propeller", 2), ("glider", 1), ("bizjet", 1), ("cargo", 1)),
    "cabinet": (("wardrobe", 2), ("drawer_chest", 2), ("bookshelf", 2), ("sideboard", 2), ("nightstand", 1),
                ("kitchen", 1)),
    "car": (("sedan", 3), ("hatchback", 2), ("suv", 2), ("pickup", 1), ("van", 1), ("sports", 1),
            ("box_truck", 1)),
    "chair": (("four_leg", 3), ("armchair", 2), ("stool", 2), ("office", 2), ("sled", 1), ("rocking", 1)),
    "lamp": (("floor", 2), ("torchiere", 1), ("arc", 1), ("desk", 2), ("table", 2), ("pendant", 2),
             ("chandelier", 1)),
    "couch": (("sofa", 3), ("sectional", 2), ("armless", 1), ("rolled_arm", 1), ("chaise", 1)),
    "table": (("dining", 3), ("round_pedestal", 2), ("trestle", 1), ("coffee", 2), ("desk", 2), ("side", 1)),
    "watercraft": (("canoe", 1), ("rowboat", 1), ("sailboat", 2), ("motorboat", 2), ("cargo_ship", 1),
                   ("cruise_ship", 1), ("warship", 1)),
    "bathtub": (("clawfoot", 2), ("built_in", 2), ("pedestal", 1), ("corner", 1), ("slipper", 1)),
    "bicycle": (("road", 2), ("mountain", 2), ("city", 2), ("bmx", 1), ("tandem", 1), ("kids", 1)),
    "cup": (("paper", 2), ("teacup", 2), ("espresso", 1), ("tumbler", 1), ("stemmed", 1)),
    "dog": (("standing", 3), ("sitting", 2), ("lying", 1)),
    "fruit": (("apple", 2), ("pear", 2), ("orange", 2), ("banana", 2), ("grapes", 1), ("pineapple", 1)),
    "person": (("standing", 2), ("walking", 2), ("waving", 1), ("arms_up", 1), ("hands_on_hips", 1),
               ("t_pose", 1), ("holding", 1)),
    "bottle": (("wine", 2), ("water", 2), ("beer", 1), ("jug", 1), ("erlenmeyer", 1), ("hip_flask", 1)),
    "mug": (("classic", 3), ("barrel", 1), ("tapered", 1), ("stein", 1), ("travel", 1), ("camp", 1)),
}
VARIANTS: dict[str, tuple[str, ...]] = {c: tuple(n for n, _ in v) for c, v in _VARIANT_WEIGHTS.items()}
HANGING: dict[str, frozenset] = {"lamp": frozenset({"pendant", "chandelier"})}

_DOG_BREEDS = ("dachshund", "greyhound", "bulldog", "shepherd", "terrier", "retriever", "spitz")

# ============================================================================ randomness


class _Rand:
    """Thin wrapper over a numpy Generator with the draws the generators use."""

    __slots__ = ("g",)

    def __init__(self, g: np.random.Generator):
        self.g = g

    def u(self, a: float, b: float) -> float:
        return a + (b - a) * float(self.g.random())

    def i(self, a: int, b: int) -> int:  # inclusive
        return int(self.g.integers(a, b + 1))

    def p(self, q: float) -> bool:
        return float(self.g.random()) < q

    def pick(self, seq, w=None):
        if w is None:
            return seq[int(self.g.integers(len(seq)))]
        w = np.asarray(w, float)
        return seq[int(self.g.choice(len(seq), p=w / w.sum()))]

    def sign(self) -> float:
        return 1.0 if self.g.random() < 0.5 else -1.0


def _rng_for(category: str, seed: int) -> _Rand:
    if category not in CATEGORIES:
        raise ValueError(f"unknown category {category!r}; expected one of {CATEGORIES}")
    ci = CATEGORIES.index(category)
    ss = np.random.SeedSequence([0x5A9E, ci, int(seed) % (1 << 64)])
    return _Rand(np.random.default_rng(ss))


def _draw_variant(category: str, r: _Rand) -> str:
    names, weights = zip(*_VARIANT_WEIGHTS[category])
    return r.pick(names, weights)


def variant_of(category: str, seed: int) -> str:
    """The structural variant that ``make_mesh(category, seed)`` builds (dogs: ``pose-breed``)."""
    r = _rng_for(category, seed)
    v = _draw_variant(category, r)
    if category == "dog":
        return f"{v}-{r.pick(_DOG_BREEDS)}"
    return v


def is_hanging(category: str, seed: int) -> bool:
    """True for lamps that hang from the ceiling (cord up, shade and bulb at the bottom)."""
    return variant_of(category, seed).split("-")[0] in HANGING.get(category, ())


def shape_seed(seed: int, k: int) -> int:
    """Mesh seed of shape ``k`` (within its category) of a dataset built with ``seed``."""
    return int(np.random.SeedSequence([0xB01D, int(seed) % (1 << 64), int(k)]).generate_state(1, np.uint64)[0] >> 1)


# ============================================================================ geometry


def _unit(v):
    v = np.asarray(v, float)
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], float)


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], float)


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], float)


def _perp(d):
    d = _unit(d)
    a = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = _unit(np.cross(a, d))
    return u, np.cross(d, u), d


@functools.lru_cache(maxsize=None)
def _circle(n: int, phase: float = 0.0):
    t = phase + 2 * np.pi * np.arange(n) / n
    return np.cos(t), np.sin(t)


@functools.lru_cache(maxsize=None)
def _ico(sub: int):
    s = trimesh.creation.icosphere(subdivisions=sub)
    return np.asarray(s.vertices, float), np.asarray(s.faces, np.int64)


_BOX_V = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], float)
_BOX_F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                   [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.int64)


def _frames(path, periodic=False):
    """Parallel-transport frames (T, U, V) along a polyline."""
    p = np.asarray(path, float)
    if periodic:
        t = np.roll(p, -1, 0) - np.roll(p, 1, 0)
    else:
        t = np.empty_like(p)
        t[1:-1] = p[2:] - p[:-2]
        t[0] = p[1] - p[0]
        t[-1] = p[-1] - p[-2]
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    u = _perp(t[0])[0]
    us = np.empty_like(p)
    for i in range(len(p)):
        u = u - np.dot(u, t[i]) * t[i]
        n = np.linalg.norm(u)
        u = _perp(t[i])[0] if n < 1e-9 else u / n
        us[i] = u
    return t, us, np.cross(t, us)


class _Mesh:
    """Collects parts as (vertices, faces) arrays; ``build`` concatenates them."""

    def __init__(self):
        self.V: list[np.ndarray] = []
        self.F: list[np.ndarray] = []
        self.n = 0

    def add(self, v, f):
        v = np.asarray(v, float)
        self.V.append(v)
        self.F.append(np.asarray(f, np.int64) + self.n)
        self.n += len(v)

    # ------------------------------------------------------------------ parts
    def loft(self, rings, closed=True, cap0=False, cap1=False, periodic=False):
        """Surface through rings (R, K, 3); caps are fans from the ring centroid."""
        rings = np.asarray(rings, float)
        R, K, _ = rings.shape
        idx = np.arange(R * K).reshape(R, K)
        j0 = np.arange(K)
        j1 = (j0 + 1) % K
        if not closed:
            j0, j1 = j0[:-1], j1[:-1]
        rows = R if periodic else R - 1
        i0 = np.arange(rows)
        i1 = (i0 + 1) % R
        a, b = idx[i0][:, j0], idx[i0][:, j1]
        c, d = idx[i1][:, j1], idx[i1][:, j0]
        faces = [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
        verts = [rings.reshape(-1, 3)]
        nxt = R * K
        js, js1 = np.arange(K), (np.arange(K) + 1) % K
        for cap, ri in ((cap0, 0), (cap1, R - 1)):
            if cap:
                verts.append(rings[ri].mean(0)[None])
                faces.append(np.stack([np.full(K, nxt), idx[ri][js1], idx[ri][js]], -1))
                nxt += 1
        self.add(np.concatenate(verts), np.concatenate(faces))

    def box(self, c, size, R=None):
        v = _BOX_V * np.asarray(size, float)
        if R is not None:
            v = v @ np.asarray(R).T
        self.add(v + np.asarray(c, float), _BOX_F)

    def bounds_box(self, lo, hi):
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        self.box((lo + hi) / 2, np.abs(hi - lo))

    def cyl(self, p0, p1, r0, r1=None, n=16, caps=True, phase=0.0, scale=(1.0, 1.0)):
        """Frustum from p0 (radius r0) to p1 (radius r1)."""
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        r1 = r0 if r1 is None else r1
        u, v, _ = _perp(p1 - p0)
        cs, sn = _circle(n, phase)
        ring = (cs[:, None] * scale[0]) * u + (sn[:, None] * scale[1]) * v
        self.loft([p0 + r0 * ring, p1 + r1 * ring], cap0=caps and r0 > 0, cap1=caps and r1 > 0)

    def sq(self, p0, p1, w, w1=None):
        """Square-section beam (legs, posts) from p0 to p1, side w (tapering to w1)."""
        w1 = w if w1 is None else w1
        self.cyl(p0, p1, w / math.sqrt(2), w1 / math.sqrt(2), n=4, phase=math.pi / 4)

    def sphere(self, c, radii, R=None, sub=1):
        v, f = _ico(sub)
        v = v * np.broadcast_to(np.asarray(radii, float), (3,))
        if R is not None:
            v = v @ np.asarray(R).T
        self.add(v + np.asarray(c, float), f)

    def lathe(self, prof, n=20, c=(0, 0, 0), R=None, sx=1.0, sy=1.0, mod=None, caps=True, phase=0.0):
        """Surface of revolution of profile [(r, z), ...] about the local z axis.

        ``mod`` multiplies the radius per angle (ribs, lobes); ``sx, sy`` make it oval.
        """
        prof = np.asarray(prof, float)
        cs, sn = _circle(n, phase)
        m = np.ones(n) if mod is None else np.asarray(mod, float)
        rr = prof[:, 0:1]
        rings = np.stack([rr * cs * m * sx, rr * sn * m * sy, np.repeat(prof[:, 1:2], n, 1)], -1)
        if R is not None:
            rings = rings @ np.asarray(R).T
        rings = rings + np.asarray(c, float)
        self.loft(rings, cap0=caps and prof[0, 0] > 0, cap1=caps and prof[-1, 0] > 0)

    def tube(self, path, r, n=8, caps=True, periodic=False, scale=(1.0, 1.0)):
        """Circle of radius r (scalar or per point) swept along a polyline."""
        p = np.asarray(path, float)
        _, u, v = _frames(p, periodic)
        r = np.broadcast_to(np.asarray(r, float), (len(p),))[:, None, None]
        cs, sn = _circle(n)
        ring = cs[None, :, None] * scale[0] * u[:, None] + sn[None, :, None] * scale[1] * v[:, None]
        self.loft(p[:, None] + r * ring, cap0=caps and not periodic, cap1=caps and not periodic, periodic=periodic)

    def torus(self, c, R, r, axis=(0, 0, 1), n_major=24, n_minor=8, arc=None, start=0.0):
        """Torus about ``axis``; ``arc`` (radians) gives an open partial torus."""
        u, v, _ = _perp(axis)
        if arc is None:
            t = 2 * np.pi * np.arange(n_major) / n_major
        else:
            t = start + arc * np.linspace(0, 1, n_major)
        path = np.asarray(c, float) + R * (np.cos(t)[:, None] * u + np.sin(t)[:, None] * v)
        self.tube(path, r, n=n_minor, periodic=arc is None)

    def prism(self, poly, z0, z1, R=None, c=(0, 0, 0)):
        """Extrude a star-shaped 2D polygon [(x, y), ...] from z0 to z1 (local), then R, c."""
        poly = np.asarray(poly, float)
        k = len(poly)
        rings = np.stack([np.c_[poly, np.full(k, z0)], np.c_[poly, np.full(k, z1)]])
        if R is not None:
            rings = rings @ np.asarray(R).T
        self.loft(rings + np.asarray(c, float), cap0=True, cap1=True)

    def rotate(self, R, about=(0, 0, 0)):
        """Rotate everything built so far by R about a point."""
        c = np.asarray(about, float)
        self.V = [(v - c) @ np.asarray(R).T + c for v in self.V]

    def centroid(self):
        """Area-weighted centroid of the surface built so far."""
        v = np.concatenate(self.V)
        tri = v[np.concatenate(self.F)]
        a = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        return (tri.mean(1) * a[:, None]).sum(0) / max(a.sum(), 1e-12)

    def build(self) -> trimesh.Trimesh:
        v = np.concatenate(self.V)
        f = np.concatenate(self.F)
        lo, hi = v.min(0), v.max(0)
        v = v - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
        return trimesh.Trimesh(vertices=v, faces=f, process=False, validate=False)


def _superellipse(a, b, n_exp, K, phase=0.0):
    """K points of |x/a|^n + |y/b|^n = 1 (n=2 ellipse, large n a rounded rectangle)."""
    t = phase + 2 * np.pi * np.arange(K) / K
    c, s = np.cos(t), np.sin(t)
    e = 2.0 / n_exp
    return np.c_[a * np.sign(c) * np.abs(c) ** e, b * np.sign(s) * np.abs(s) ** e]


def _star_resample(poly, K, center, phase=0.0):
    """Resample a star-shaped polygon by K rays from ``center`` (for lofts between outlines)."""
    poly = np.asarray(poly, float) - center
    a = poly
    b = np.roll(poly, -1, 0)
    out = np.empty((K, 2))
    for k in range(K):
        t = phase + 2 * np.pi * k / K
        d = np.array([math.cos(t), math.sin(t)])
        e = b - a
        den = d[0] * e[:, 1] - d[1] * e[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (a[:, 0] * e[:, 1] - a[:, 1] * e[:, 0]) / den  # ray parameter
            w = (a[:, 0] * d[1] - a[:, 1] * d[0]) / den  # edge parameter
        ok = (np.abs(den) > 1e-12) & (w >= -1e-9) & (w <= 1 + 1e-9) & (s > 0)
        out[k] = d * (s[ok].max() if ok.any() else 0.0)
    return out + center


def _airfoil(t, camber, K=12):
    """Closed airfoil ring (K points) in (chord fraction 0=LE..1=TE, z/chord)."""
    h = K // 2
    xs = 0.5 * (1 - np.cos(np.linspace(0, np.pi, h + 1)))  # LE..TE, clustered at the ends
    yt = 5 * t * (0.2969 * np.sqrt(xs) - 0.126 * xs - 0.3516 * xs**2 + 0.2843 * xs**3 - 0.1036 * xs**4)
    yc = camber * 4 * xs * (1 - xs)
    up = np.c_[xs, yc + yt][::-1]  # TE -> LE on top
    lo = np.c_[xs, yc - yt][1:-1]  # LE -> TE on the bottom (without the shared ends)
    return np.concatenate([up, lo])


def _interp(x, pts):
    xs, ys = zip(*pts)
    return float(np.interp(x, xs, ys))


# ============================================================================ furniture helpers


def _leg(m, top, bot, t, style, n=12):
    """A furniture leg from ``top`` down to ``bot``; t = thickness at the top."""
    if style == "square":
        m.sq(top, bot, t)
    elif style == "taper_square":
        m.sq(top, bot, t, 0.6 * t)
    elif style == "round":
        m.cyl(top, bot, t / 2, t / 2, n=n)
    elif style == "taper":
        m.cyl(top, bot, t / 2, 0.28 * t, n=n)
    else:  # turned: a lathe with beads, along a vertical leg
        h = top[2] - bot[2]
        zs = np.linspace(0, 1, 11)
        rad = t / 2 * (0.55 + 0.3 * zs + 0.25 * np.exp(-((zs - 0.62) / 0.07) ** 2) + 0.2 * np.exp(-((zs - 0.3) / 0.05) ** 2))
        rad[-2:] = t / 2 * 1.05
        m.lathe(np.c_[rad, zs * h], n=n, c=bot)


def _chair_back(m, r, x_half, yb, z0, bh, tilt, style, t_post, post_style):
    """Back rest rising from the seat rear edge (y = yb) at z0, tilted back by ``tilt``."""
    d = np.array([0.0, math.sin(tilt), math.cos(tilt)])
    R = rx(-tilt)
    base = np.array([0.0, yb, z0])
    if style in ("panel", "upholstered"):
        th = r.u(0.02, 0.04) if style == "panel" else r.u(0.07, 0.14)
        lo = r.u(0.05, 0.2) if style == "panel" else 0.0
        w = 2 * x_half * (r.u(0.85, 1.0) if style == "panel" else 1.0)
        hh = bh * (1 - lo)
        m.box(base + d * (bh - hh / 2) + np.array([0, th / 2, 0]), (w, th, hh), R)
        if style == "panel":
            for s in (-1, 1):
                _leg(m, base + np.array([s * x_half * 0.95, 0, 0]) + d * bh,
                     base + np.array([s * x_half * 0.95, 0, -0.0]), t_post, post_style)
        return
    for s in (-1, 1):  # posts
        p = base + np.array([s * x_half * 0.95, 0, 0])
        m.sq(p, p + d * bh, t_post) if post_style != "round" else m.cyl(p, p + d * bh, t_post / 2, n=10)
    top_h = r.u(0.05, 0.12)
    m.box(base + d * (bh - top_h / 2), (2 * x_half * 0.95, t_post * 0.9, top_h), R)  # top rail
    if style == "slats":
        k = r.i(1, 4)
        for j in range(k):
            f = 0.25 + 0.5 * (j + 0.5) / k
            m.box(base + d * (bh * f), (2 * x_half * 0.93, t_post * 0.5, r.u(0.03, 0.07)), R)
    else:  # spindles
        k = r.i(3, 8)
        for j in range(k):
            x = x_half * 0.95 * (-1 + 2 * (j + 1) / (k + 1))
            p = base + np.array([x, 0, 0])
            m.cyl(p, p + d * (bh - top_h * 0.5), 0.008, 0.008, n=6)


def _chair(r, v, m):
    sw, sd = r.u(0.40, 0.56), r.u(0.38, 0.52)
    sh = r.u(0.42, 0.48)
    st = r.u(0.025, 0.06)
    leg_style = r.pick(["square", "taper_square", "round", "taper", "turned"])
    lt = r.u(0.028, 0.05)
    tilt = r.u(0.03, 0.28)
    if v in ("four_leg", "armchair", "rocking"):
        club = v == "armchair" and r.p(0.45)
        if club:  # upholstered club chair: a one-seat couch
            leg_h = r.u(0.04, 0.14)
            aw = r.u(0.1, 0.2)
            W, D = sw + 2 * aw, sd + r.u(0.15, 0.3)
            base_top = sh - r.u(0.1, 0.16)
            m.bounds_box((-W / 2, -D / 2, leg_h), (W / 2, D / 2, base_top))
            m.box((0, -0.03, (base_top + sh) / 2), (sw, D - 0.12, sh - base_top))  # seat cushion
            ah = sh + r.u(0.12, 0.25)
            for s in (-1, 1):
                m.bounds_box((s * W / 2 - s * aw, -D / 2, leg_h), (s * W / 2, D / 2, ah))
                for yy in (-D / 2 + 0.05, D / 2 - 0.05):
                    _leg(m, (s * (W / 2 - 0.05), yy, leg_h), (s * (W / 2 - 0.05), yy, 0), 0.04, "taper")
            bt = r.u(0.12, 0.2)
            bh = r.u(0.35, 0.6)
            m.box((0, D / 2 - bt / 2 + 0.02, (leg_h + sh + bh) / 2), (W, bt, sh + bh - leg_h), rx(-tilt * 0.5))
            return
        legs_h = sh - st
        splay = r.u(0, 0.04) if v != "rocking" else 0.0
        pos = [(sx * (sw / 2 - lt), sy * (sd / 2 - lt)) for sx in (-1, 1) for sy in (-1, 1)]
        seat_round = r.p(0.15)
        if seat_round:
            m.cyl((0, 0, sh - st), (0, 0, sh), sw / 2, n=20)
        else:
            m.bounds_box((-sw / 2, -sd / 2, sh - st), (sw / 2, sd / 2, sh))
        if r.p(0.3):  # seat cushion
            m.bounds_box((-sw / 2 + 0.02, -sd / 2 + 0.02, sh), (sw / 2 - 0.02, sd / 2 - 0.02, sh + r.u(0.02, 0.06)))
        floor = 0.0
        if v == "rocking":
            rr = r.u(0.9, 1.4)
            L = sd * r.u(1.5, 1.9)
            floor = 0.05
            for sx in (-1, 1):
                ys = np.linspace(-L / 2, L / 2, 13)
                path = np.c_[np.full(13, sx * (sw / 2 - lt)), ys, rr - np.sqrt(rr**2 - ys**2) + 0.02]
                m.tube(path, 0.02, n=6)
        for (x, y) in pos:
            zb = floor + (rr - math.sqrt(rr**2 - y**2) if v == "rocking" else 0.0)
            _leg(m, (x, y, legs_h), (x + np.sign(x) * splay, y + np.sign(y) * splay, zb), lt, leg_style)
        if r.p(0.5) and v != "rocking":  # stretchers
            zs = r.u(0.1, 0.22)
            if r.p(0.5):
                for sx in (-1, 1):
                    m.sq((sx * (sw / 2 - lt), -sd / 2 + lt, zs), (sx * (sw / 2 - lt), sd / 2 - lt, zs), lt * 0.6)
                m.sq((-sw / 2 + lt, 0, zs + 0.03), (sw / 2 - lt, 0, zs + 0.03), lt * 0.6)
            else:
                for sy in (-1, 1):
                    m.sq((-sw / 2 + lt, sy * (sd / 2 - lt), zs), (sw / 2 - lt, sy * (sd / 2 - lt), zs), lt * 0.6)
        if r.p(0.6) and not seat_round:  # apron under the seat
            ah = r.u(0.04, 0.09)
            for sy in (-1, 1):
                m.box((0, sy * (sd / 2 - lt / 2), legs_h - ah / 2), (sw - 2 * lt, lt * 0.5, ah))
        bh = r.u(0.35, 0.6) if v != "rocking" else r.u(0.55, 0.75)
        style = r.pick(["panel", "slats", "spindles", "upholstered"], [3, 3, 2, 1])
        _chair_back(m, r, sw / 2 - lt / 2, sd / 2 - lt / 2, sh - st, bh + st, tilt, style, lt, leg_style
                    if leg_style in ("square", "round") else "square")
        if v == "armchair" or (v == "rocking" and r.p(0.7)):
            ah = sh + r.u(0.18, 0.27)
            aw = r.u(0.04, 0.08)
            for s in (-1, 1):
                x = s * (sw / 2 + aw * 0.3)
                m.box((x, -0.02, ah), (aw, sd * r.u(0.85, 1.05), 0.03))
                m.sq((x, -sd / 2 + 0.06, sh - st), (x, -sd / 2 + 0.06, ah), lt * 0.8)
        return
    if v == "stool":
        bar = r.p(0.5)
        h = r.u(0.62, 0.8) if bar else r.u(0.42, 0.5)
        rs = r.u(0.15, 0.2)
        t = r.u(0.03, 0.06)
        square = r.p(0.3)
        if square:
            m.bounds_box((-rs, -rs, h - t), (rs, rs, h))
        else:
            m.cyl((0, 0, h - t), (0, 0, h), rs, n=20)
            if r.p(0.4):
                m.lathe([(rs * 0.95, h), (rs * 0.85, h + 0.03), (0, h + 0.04)], n=20)
        if r.p(0.25):  # pedestal bar stool
            m.lathe([(0, 0), (r.u(0.18, 0.25), 0), (r.u(0.17, 0.24), 0.025), (0.03, 0.05)], n=20)
            m.cyl((0, 0, 0.04), (0, 0, h - t), 0.025, n=12)
            if bar:
                m.torus((0, 0, r.u(0.22, 0.32)), r.u(0.15, 0.2), 0.01, n_major=20, n_minor=6)
            return
        k = r.pick([3, 4, 4])
        splay = r.u(0.03, 0.1)
        rr = rs * 0.75 if not square else rs * 0.85
        ph = r.u(0, 6.3) if not square else math.pi / 4
        for j in range(k):
            a = ph + 2 * np.pi * j / k
            d = np.array([math.cos(a), math.sin(a), 0.0])
            _leg(m, d * rr + [0, 0, h - t], d * (rr + splay), lt * 0.9, leg_style)
        if bar or r.p(0.4):
            zr = r.u(0.2, 0.32)
            f = 1 - zr / (h - t)
            m.torus((0, 0, zr), rr + splay * f, 0.01, n_major=20, n_minor=6)
        return
    if v == "office":
        n = r.pick([4, 5, 5, 5])
        Rs = r.u(0.26, 0.34)
        cr = r.u(0.022, 0.035)
        hub_z = 2 * cr + r.u(0.04, 0.08)
        ph = r.u(0, 6.3)
        sh = r.u(0.45, 0.55)
        if r.p(0.25):  # disc base
            m.lathe([(0, 0), (Rs * 0.9, 0), (Rs * 0.85, 0.02), (0.06, 0.06), (0, 0.06)], n=24)
            hub_z = 0.05
        else:
            for j in range(n):
                a = ph + 2 * np.pi * j / n
                d = np.array([math.cos(a), math.sin(a), 0])
                end = d * Rs + [0, 0, 2 * cr + 0.01]
                m.cyl([0, 0, hub_z], end, 0.025, 0.015, n=6, scale=(1.0, 0.6))
                m.sphere(d * Rs + [0, 0, cr], (cr, cr * 0.7, cr))
                m.cyl(end, d * Rs + [0, 0, cr * 1.6], 0.008, n=6)
            m.cyl((0, 0, hub_z - 0.02), (0, 0, hub_z + 0.02), 0.04, n=12)
        m.cyl((0, 0, hub_z), (0, 0, sh - st - 0.06), r.u(0.02, 0.03), n=12)
        m.box((0, 0, sh - st - 0.04), (0.18, 0.22, 0.05))
        m.bounds_box((-sw / 2, -sd / 2, sh - st), (sw / 2, sd / 2, sh))
        m.box((0, -0.01, sh + 0.01), (sw - 0.03, sd - 0.04, 0.03))
        bw = sw * r.u(0.8, 1.0)
        bh = r.u(0.35, 0.65)
        z0 = sh + r.u(0.06, 0.15)
        yb = sd / 2 + 0.04
        m.tube([(0, sd / 2 - 0.08, sh - st - 0.03), (0, yb + 0.03, sh - st - 0.02), (0, yb + 0.03, z0 + 0.08)], 0.015, n=6)
        m.box((0, yb + math.sin(tilt) * bh / 2, z0 + math.cos(tilt) * bh / 2), (bw, 0.06, bh), rx(-tilt))
        if r.p(0.3):  # head rest on a short bar
            m.box((0, yb + math.sin(tilt) * (bh + 0.1), z0 + math.cos(tilt) * (bh + 0.1)), (bw * 0.5, 0.06, 0.12),
                  rx(-tilt))
            m.box((0, yb + 0.035 + math.sin(tilt) * (bh + 0.02), z0 + math.cos(tilt) * (bh + 0.02)), (0.04, 0.02, 0.12),
                  rx(-tilt))
        if r.p(0.65):
            ah = r.u(0.18, 0.26)
            for s in (-1, 1):
                x = s * (sw / 2 + 0.02)
                m.sq((x, 0.05, sh - st), (x, 0.05, sh + ah), 0.03)
                m.sq((x * 0.95, 0.08, sh - st), (x * 0.97, -0.05 if r.p(0.5) else 0.08, sh - st - 0.01), 0.025)
                m.box((x, 0.0, sh + ah + 0.015), (0.07, r.u(0.2, 0.28), 0.03))
        return
    # sled / cantilever: bent tubes
    cant = r.p(0.5)
    tr = r.u(0.01, 0.014)
    xh = sw / 2 - 0.02
    bh = r.u(0.35, 0.55)
    m.bounds_box((-sw / 2, -sd / 2, sh - st), (sw / 2, sd / 2, sh))
    for s in (-1, 1):
        x = s * xh
        yf, yb = -sd / 2 + 0.02, sd / 2 - 0.02
        top = (x, yb + bh * math.sin(tilt), sh + bh * math.cos(tilt))
        if cant:
            path = [(x, yb + 0.05, tr), (x, yf - 0.02, tr), (x, yf - 0.06, tr + 0.04), (x, yf - 0.02, sh - st - 0.02),
                    (x, yf + 0.03, sh - st - tr), (x, yb, sh - st - tr), (x, yb + 0.01, sh), top]
        else:
            path = [(x, yf - 0.04, sh - st - tr), (x, yf - 0.02, sh - st - tr - 0.03), (x, yf - 0.05, tr + 0.03),
                    (x, yf - 0.02, tr), (x, yb + 0.02, tr), (x, yb + 0.05, tr + 0.03), (x, yb, sh - st - tr), top]
        m.tube(path, tr, n=8)
    m.box((0, sd / 2 + (bh * 0.7) * math.sin(tilt), sh + bh * 0.7 * math.cos(tilt)), (2 * xh, 0.02, bh * 0.45),
          rx(-tilt))
    m.cyl((-xh, top[1], top[2]), (xh, top[1], top[2]), tr, n=8)


def _table_top(m, r, shape, L, W, h, t):
    if shape == "rect":
        m.bounds_box((-L / 2, -W / 2, h - t), (L / 2, W / 2, h))
        if r.p(0.3):  # edge band
            m.bounds_box((-L / 2 - 0.005, -W / 2 - 0.005, h - t - 0.015), (L / 2 + 0.005, W / 2 + 0.005, h - t + 0.01))
    elif shape == "round":
        m.cyl((0, 0, h - t), (0, 0, h), L / 2, n=32)
    else:  # oval
        m.lathe([(0, h - t), (1, h - t), (1, h), (0, h)], n=32, sx=L / 2, sy=W / 2)


def _table(r, v, m):
    leg_style = r.pick(["square", "taper_square", "round", "taper", "turned"])
    if v in ("dining", "coffee", "side"):
        if v == "dining":
            h, L, W = r.u(0.72, 0.78), r.u(1.1, 2.2), r.u(0.75, 1.05)
            shape = r.pick(["rect", "rect", "oval", "round"])
            lt = r.u(0.04, 0.08)
        elif v == "coffee":
            h, L, W = r.u(0.35, 0.48), r.u(0.8, 1.4), r.u(0.45, 0.8)
            shape = r.pick(["rect", "rect", "oval", "round"])
            lt = r.u(0.035, 0.07)
        else:
            h, L = r.u(0.5, 0.7), r.u(0.4, 0.65)
            W = L if r.p(0.6) else L * r.u(0.6, 0.9)
            shape = r.pick(["round", "rect"])
            lt = r.u(0.025, 0.05)
        if shape == "round":
            W = L
        t = r.u(0.025, 0.06)
        _table_top(m, r, shape, L, W, h, t)
        if v == "coffee" and r.p(0.35):  # slab sides / box base
            sides = r.p(0.5)
            pt = r.u(0.03, 0.06)
            if sides:
                for s in (-1, 1):
                    m.bounds_box((s * (L / 2 - 0.04) - pt / 2, -W / 2 + 0.04, 0), (s * (L / 2 - 0.04) + pt / 2, W / 2 - 0.04, h - t))
                m.bounds_box((-L / 2 + 0.06, -W / 2 + 0.05, 0.08), (L / 2 - 0.06, W / 2 - 0.05, 0.1))
            elif shape != "rect":  # drum base on a recessed plinth
                inset = r.u(0.06, 0.15)
                fx, fy = (L / 2 - inset), (W / 2 - inset)
                m.lathe([(0, 0), (1 - 0.04 / fy, 0), (1 - 0.04 / fy, 0.05), (1, 0.05), (1, h - t), (0, h - t)], n=24, sx=fx, sy=fy)
            else:
                inset = r.u(0.05, 0.15)
                m.bounds_box((-L / 2 + inset, -W / 2 + inset, 0.0), (L / 2 - inset, W / 2 - inset, 0.06))
                m.bounds_box((-L / 2 + inset, -W / 2 + inset, 0.06), (L / 2 - inset, -W / 2 + inset + 0.03, h - t))
                m.bounds_box((-L / 2 + inset, W / 2 - inset - 0.03, 0.06), (L / 2 - inset, W / 2 - inset, h - t))
                for s in (-1, 1):
                    m.bounds_box((s * (L / 2 - inset) - 0.015, -W / 2 + inset, 0.06), (s * (L / 2 - inset) + 0.015, W / 2 - inset, h - t))
            return
        k = 3 if (v == "side" and shape == "round" and r.p(0.5)) else 4
        splay = r.u(0.0, 0.05) if v != "dining" else r.u(0.0, 0.02)
        inset = r.u(0.03, 0.12) * (L / 1.5)
        if shape == "rect":
            pos = [(sx * (L / 2 - inset), sy * (W / 2 - inset * W / L)) for sx in (-1, 1) for sy in (-1, 1)]
        else:
            ph = math.pi / 4 if k == 4 else r.u(0, 6.3)
            pos = [((L / 2 - inset) * 0.72 * math.cos(ph + 2 * math.pi * j / k),
                    (W / 2 - inset) * 0.72 * math.sin(ph + 2 * math.pi * j / k)) for j in range(k)]
        if r.p(0.6) and shape == "rect":
            ah = r.u(0.05, 0.12)
            xs, ys = L / 2 - inset, W / 2 - inset * W / L
            for s in (-1, 1):
                m.box((0, s * ys, h - t - ah / 2), (2 * xs, lt * 0.5, ah))
                m.box((s * xs, 0, h - t - ah / 2), (lt * 0.5, 2 * ys, ah))
        for (x, y) in pos:
            d = _unit([x, y, 0]) * splay
            _leg(m, (x, y, h - t), (x + d[0], y + d[1], 0), lt, leg_style)
        if r.p(0.35 if v == "dining" else 0.5):  # lower shelf or stretchers
            zs = r.u(0.08, 0.25) * h / 0.5
            zs = min(zs, h * 0.45)
            if v == "dining":
                for s in (-1, 1):
                    x = s * (L / 2 - inset)
                    m.sq((x, -W / 2 + inset * W / L, zs), (x, W / 2 - inset * W / L, zs), lt * 0.6)
                m.sq((-L / 2 + inset, 0, zs), (L / 2 - inset, 0, zs), lt * 0.6)
            elif shape == "rect":
                m.bounds_box((-L / 2 + inset, -W / 2 + inset * W / L, zs - 0.02), (L / 2 - inset, W / 2 - inset * W / L, zs))
            else:
                m.cyl((0, 0, zs - 0.02), (0, 0, zs), (L / 2 - inset) * 0.75, n=24)
        return
    if v == "round_pedestal":
        h = r.u(0.7, 0.77) if r.p(0.8) else r.u(0.5, 0.65)
        L = r.u(0.7, 1.3)
        t = r.u(0.025, 0.05)
        shape = r.pick(["round", "round", "rect"])
        _table_top(m, r, shape, L, L if shape == "round" else L * r.u(0.8, 1.0), h, t)
        cr = r.u(0.04, 0.1)
        if r.p(0.5):
            zs = np.linspace(0, 1, 9)
            rad = cr * (1 + 0.5 * np.sin(zs * r.u(2, 6)) ** 2)
            m.lathe(np.c_[rad, 0.05 + zs * (h - t - 0.1)], n=16)
        else:
            m.cyl((0, 0, 0.03), (0, 0, h - t), cr, cr * r.u(0.6, 1.0), n=16)
        m.cyl((0, 0, h - t - 0.05), (0, 0, h - t), cr * 1.8, n=16)
        base = r.pick(["disc", "cross", "tripod"])
        if base == "disc":
            rb = r.u(0.22, 0.35)
            m.lathe([(0, 0), (rb, 0), (rb, 0.02), (cr * 1.4, r.u(0.06, 0.14)), (0, 0.14)], n=24)
        else:
            k = 4 if base == "cross" else 3
            ph = r.u(0, 6.3)
            fl = r.u(0.25, 0.4)
            for j in range(k):
                a = ph + 2 * math.pi * j / k
                d = np.array([math.cos(a), math.sin(a), 0])
                path = [d * 0.02 + [0, 0, 0.18], d * fl * 0.5 + [0, 0, 0.08], d * fl + [0, 0, 0.025]]
                m.tube(path, np.array([0.035, 0.03, 0.022]), n=6)
                m.sphere(d * fl + [0, 0, 0.02], 0.025)
        return
    if v == "trestle":
        h, L, W = r.u(0.72, 0.78), r.u(1.4, 2.4), r.u(0.75, 1.0)
        t = r.u(0.035, 0.07)
        _table_top(m, r, "rect", L, W, h, t)
        xe = L / 2 - r.u(0.15, 0.3)
        pw = r.u(0.06, 0.14)
        for s in (-1, 1):
            x = s * xe
            fw = W * r.u(0.7, 0.9)
            m.bounds_box((x - 0.05, -fw / 2, 0), (x + 0.05, fw / 2, r.u(0.06, 0.1)))
            m.bounds_box((x - 0.04, -fw / 2 + 0.05, h - t - 0.06), (x + 0.04, fw / 2 - 0.05, h - t))
            if r.p(0.5):
                m.bounds_box((x - 0.03, -pw, 0.05), (x + 0.03, pw, h - t - 0.05))
            else:
                for sy in (-1, 1):
                    m.sq((x, sy * fw * 0.3, 0.05), (x, sy * fw * 0.15, h - t - 0.05), pw * 0.6)
        zs = r.u(0.2, 0.45)
        m.sq((-xe, 0, zs), (xe, 0, zs), r.u(0.04, 0.07))
        return
    # desk
    h, L, W = r.u(0.72, 0.77), r.u(1.1, 1.8), r.u(0.55, 0.8)
    t = r.u(0.025, 0.04)
    _table_top(m, r, "rect", L, W, h, t)
    n_ped = r.pick([1, 1, 2])
    pw = r.u(0.35, 0.45)
    side = r.sign()
    peds = [side] if n_ped == 1 else [-1, 1]
    for s in peds:
        x0 = s * (L / 2 - 0.01) - (s * pw)
        lo, hi = sorted([x0, s * (L / 2 - 0.01)])
        plinth = r.u(0.02, 0.08)
        m.bounds_box((lo + 0.01, -W / 2 + 0.04, 0), (hi - 0.01, W / 2 - 0.02, plinth))
        m.bounds_box((lo, -W / 2 + 0.02, plinth), (hi, W / 2 - 0.02, h - t))
        k = r.i(2, 4)
        hh = (h - t - plinth - 0.02) / k
        for j in range(k):
            z = plinth + 0.01 + hh * (j + 0.5)
            m.box(((lo + hi) / 2, -W / 2 + 0.012, z), (hi - lo - 0.02, 0.012, hh - 0.01))
            m.cyl(((lo + hi) / 2 - 0.05, -W / 2, z + hh * 0.25), ((lo + hi) / 2 + 0.05, -W / 2, z + hh * 0.25), 0.007, n=6)
    if n_ped == 1:
        x = -side * (L / 2 - 0.04)
        if r.p(0.5):
            m.bounds_box((x - 0.015, -W / 2 + 0.03, 0), (x + 0.015, W / 2 - 0.03, h - t))
        else:
            for sy in (-1, 1):
                _leg(m, (x, sy * (W / 2 - 0.05), h - t), (x, sy * (W / 2 - 0.05), 0), 0.045, leg_style)
        m.box((side * (-pw / 2), -W / 2 + 0.1, h - t - 0.05), (L - pw - 0.1, W - 0.3, 0.04))  # drawer under top
    if r.p(0.7):
        m.bounds_box((-L / 2 + 0.05, W / 2 - 0.04, h * r.u(0.3, 0.55)), (L / 2 - 0.05, W / 2 - 0.02, h - t))
    if r.p(0.3):  # hutch / shelf on top at the back
        hh = r.u(0.2, 0.5)
        for s in (-1, 1):
            m.bounds_box((s * L / 2 - s * 0.02, W / 2 - 0.25, h), (s * L / 2, W / 2, h + hh))
        m.bounds_box((-L / 2, W / 2 - 0.25, h + hh - 0.02), (L / 2, W / 2, h + hh))
        m.bounds_box((-L / 2, W / 2 - 0.02, h), (L / 2, W / 2, h + hh))


def _handle(m, r, style, c, vertical, size):
    c = np.asarray(c, float)
    if style == "knob":
        m.sphere(c + [0, -0.012, 0], (0.014, 0.014, 0.014), sub=1)
        m.cyl(c, c + [0, -0.01, 0], 0.006, n=6)
    else:
        d = np.array([0, 0, size / 2]) if vertical else np.array([size / 2, 0, 0])
        off = np.array([0, -0.03, 0])
        m.cyl(c - d + off, c + d + off, 0.007, n=6)
        for e in (-d * 0.9, d * 0.9):
            m.cyl(c + e, c + e + off, 0.005, n=5)


def _cabinet_base(m, r, W, D, style):
    """Support under a carcass W x D (front at -y); returns the carcass bottom height."""
    if style == "plinth":
        ph, inset = r.u(0.06, 0.12), r.u(0.03, 0.07)
        m.bounds_box((-W / 2 + inset, -D / 2 + inset, 0), (W / 2 - inset, D / 2 - inset * 0.5, ph + 0.01))
        return ph
    if style == "legs":
        lh = r.u(0.1, 0.3)
        lt = r.u(0.03, 0.05)
        st = r.pick(["taper", "taper_square", "round", "square"])
        splay = r.u(0, 0.03)
        for sx in (-1, 1):
            for sy in (-1, 1):
                x, y = sx * (W / 2 - 0.05), sy * (D / 2 - 0.05)
                _leg(m, (x, y, lh + 0.01), (x + sx * splay, y + sy * splay, 0), lt, st)
        return lh
    fh = r.u(0.04, 0.1)  # bun / bracket feet
    bun = r.p(0.5)
    for sx in (-1, 1):
        for sy in (-1, 1):
            x, y = sx * (W / 2 - 0.06), sy * (D / 2 - 0.06)
            if bun:
                m.sphere((x, y, fh / 2), (0.045, 0.045, fh / 2 + 0.005))
            else:
                m.box((x, y, fh / 2 + 0.005), (0.09, 0.09, fh + 0.01))
    return fh


def _doors(m, r, x0, x1, z0, z1, y, n, handle):
    w = (x1 - x0) / n
    for j in range(n):
        a = x0 + j * w
        m.box((a + w / 2, y - 0.008, (z0 + z1) / 2), (w - 0.006, 0.018, z1 - z0 - 0.006))
        if n == 1:
            hx = a + w * 0.85
        else:
            hx = a + w * (0.85 if j % 2 == 0 else 0.15)
        _handle(m, r, handle, (hx, y - 0.017, z0 + (z1 - z0) * (0.5 if z1 - z0 < 1.0 else 0.45)), True,
                min(0.3, 0.3 * (z1 - z0)))


def _drawers(m, r, x0, x1, z0, z1, y, n, handle, cols=1, grad=0.0):
    """n rows of drawer fronts; ``grad`` > 0 makes the lower drawers deeper (graduated chests)."""
    wts = 1 + grad * (n - 1 - np.arange(n)) / max(n - 1, 1)
    edges = z0 + (z1 - z0) * np.r_[0, np.cumsum(wts)] / wts.sum()
    w = (x1 - x0) / cols
    for j in range(n):
        hh = edges[j + 1] - edges[j]
        for c in range(cols):
            cx = x0 + w * (c + 0.5)
            cz = edges[j] + hh / 2
            m.box((cx, y - 0.008, cz), (w - 0.006, 0.018, hh - 0.006))
            if handle == "knob" and w > 0.5:
                for f in (-0.25, 0.25):
                    _handle(m, r, "knob", (cx + f * w, y - 0.017, cz), False, 0)
            else:
                _handle(m, r, handle, (cx, y - 0.017, cz), False, min(0.25, w * 0.4))


def _cabinet(r, v, m):
    handle = r.pick(["knob", "bar"])
    if v == "wardrobe":
        W, D, H = r.u(0.8, 2.0), r.u(0.5, 0.65), r.u(1.8, 2.3)
        base = r.pick(["plinth", "plinth", "feet", "legs"])
    elif v == "drawer_chest":
        W, D, H = r.u(0.5, 1.4), r.u(0.4, 0.55), r.u(0.7, 1.3)
        base = r.pick(["plinth", "feet", "legs"])
    elif v == "bookshelf":
        W, D, H = r.u(0.6, 1.6), r.u(0.25, 0.4), r.u(0.8, 2.2)
        base = r.pick(["plinth", "plinth", "feet", "none"])
    elif v == "sideboard":
        W, D, H = r.u(1.2, 2.2), r.u(0.4, 0.55), r.u(0.65, 0.9)
        base = r.pick(["legs", "legs", "plinth", "feet"])
    elif v == "nightstand":
        W, D, H = r.u(0.4, 0.6), r.u(0.35, 0.5), r.u(0.45, 0.7)
        base = r.pick(["legs", "plinth", "feet"])
    else:  # kitchen base cabinet with worktop and toe kick
        W, D, H = r.u(0.6, 2.4), r.u(0.55, 0.65), r.u(0.86, 0.92)
        base = "plinth"
    z0 = _cabinet_base(m, r, W, D, base) if base != "none" else 0.0
    if v == "bookshelf":
        if base == "none":
            z0 = 0.0
        t = r.u(0.015, 0.03)
        for s in (-1, 1):
            m.bounds_box((s * W / 2 - s * t, -D / 2, z0 if base != "plinth" else 0), (s * W / 2, D / 2, H))
        m.bounds_box((-W / 2, D / 2 - 0.01, z0), (W / 2, D / 2, H))
        k = max(2, int(round((H - z0) / r.u(0.3, 0.42))))
        zs = np.linspace(z0, H - t, k + 1)
        for z in zs:
            m.bounds_box((-W / 2 + t, -D / 2, z), (W / 2 - t, D / 2 - 0.01, z + t))
        if r.p(0.3) and W > 1.0:  # middle divider
            m.bounds_box((-t / 2, -D / 2, z0), (t / 2, D / 2, H - t))
        for a, b in zip(zs[:-1], zs[1:]):  # books standing on the shelves
            gap = b - a - t
            x = -W / 2 + t + r.u(0, 0.1)
            end = W / 2 - t - 0.01
            while x < end:
                if r.p(0.12):
                    x += r.u(0.05, 0.25)
                    continue
                bw = r.u(0.015, 0.05)
                if x + bw > end:
                    break
                bh = gap * r.u(0.55, 0.92)
                bd = min(D - 0.04, r.u(0.15, 0.26))
                m.bounds_box((x, -D / 2 + 0.02 + (D - 0.03 - bd), a + t), (x + bw, D / 2 - 0.015, a + t + bh))
                x += bw + 0.002
        return
    top_t = r.u(0.02, 0.04)
    over = r.u(0.015, 0.045) if v != "kitchen" else 0.02
    body_top = H - top_t
    m.bounds_box((-W / 2, -D / 2 + 0.02, z0), (W / 2, D / 2, body_top))
    m.bounds_box((-W / 2 - over, -D / 2 - over, body_top), (W / 2 + over, D / 2 + 0.005, H))
    yf = -D / 2 + 0.02
    if v == "wardrobe":
        if base == "plinth" or r.p(0.5):  # cornice
            ch = r.u(0.04, 0.1)
            m.bounds_box((-W / 2 - 0.03, -D / 2 - 0.03, H), (W / 2 + 0.03, D / 2 + 0.01, H + ch))
        nd = max(1, int(round(W / r.u(0.45, 0.6))))
        nd = min(nd, 4)
        zd = z0
        if r.p(0.4):
            k = r.i(1, 2)
            zd = z0 + k * r.u(0.18, 0.25)
            _drawers(m, r, -W / 2, W / 2, z0, zd, yf, k, handle, cols=2 if W > 1.2 else 1)
        _doors(m, r, -W / 2, W / 2, zd, body_top, yf, nd, "bar")
    elif v == "drawer_chest":
        k = r.i(3, 6)
        split_top = r.p(0.35) and W > 0.8
        if split_top:
            hh = (body_top - z0) / k
            _drawers(m, r, -W / 2, W / 2, z0, body_top - hh, yf, k - 1, handle, grad=r.u(0.0, 0.6))
            _drawers(m, r, -W / 2, W / 2, body_top - hh, body_top, yf, 1, handle, cols=2)
        else:
            _drawers(m, r, -W / 2, W / 2, z0, body_top, yf, k, handle, grad=r.u(0.0, 0.6))
    elif v == "sideboard":
        nd = r.i(2, 4)
        if r.p(0.5):
            zt = body_top - r.u(0.12, 0.18)
            _drawers(m, r, -W / 2, W / 2, zt, body_top, yf, 1, handle, cols=nd)
            _doors(m, r, -W / 2, W / 2, z0, zt, yf, nd, handle)
        elif r.p(0.5):  # doors with a drawer column in the middle
            a, b = -W * 0.18, W * 0.18
            _doors(m, r, -W / 2, a, z0, body_top, yf, 1, handle)
            _doors(m, r, b, W / 2, z0, body_top, yf, 1, handle)
            _drawers(m, r, a, b, z0, body_top, yf, r.i(2, 4), handle)
        else:
            _doors(m, r, -W / 2, W / 2, z0, body_top, yf, nd, handle)
    elif v == "nightstand":
        k = r.i(1, 3)
        if r.p(0.5):  # drawers above an open niche
            zn = z0 + (body_top - z0) * r.u(0.35, 0.55)
            _drawers(m, r, -W / 2, W / 2, zn, body_top, yf, k, handle)
            m.bounds_box((-W / 2 + 0.02, yf - 0.01, z0 + 0.02), (W / 2 - 0.02, yf + 0.005, z0 + 0.04))
            if r.p(0.5):  # a book in the niche
                m.bounds_box((-W / 4, yf + 0.02, z0 + 0.04), (W / 4, D / 2 - 0.05, z0 + 0.07))
        else:
            _drawers(m, r, -W / 2, W / 2, z0, body_top, yf, k, handle)
    else:  # kitchen
        nd = max(1, int(round(W / 0.5)))
        zt = body_top - 0.15
        _drawers(m, r, -W / 2, W / 2, zt, body_top - 0.01, yf, 1, "bar", cols=nd)
        _doors(m, r, -W / 2, W / 2, z0, zt, yf, nd, "bar")
        if r.p(0.4):  # a tap on the worktop
            x = r.u(-W / 4, W / 4)
            m.cyl((x, D / 4, H), (x, D / 4, H + 0.25), 0.015, n=8)
            m.tube([(x, D / 4, H + 0.24), (x, D / 4 - 0.08, H + 0.28), (x, D / 4 - 0.2, H + 0.2)], 0.012, n=6)


def _couch(r, v, m):
    cw = r.u(0.5, 0.72)
    n = r.pick([2, 3, 3, 4], [3, 4, 2, 1]) if v != "chaise" else 1
    aw = 0.0 if v == "armless" else (r.u(0.1, 0.25) if v != "rolled_arm" else r.u(0.18, 0.28))
    D = r.u(0.8, 1.0)
    legs = r.p(0.75)
    leg_h = r.u(0.05, 0.2) if legs else 0.0
    base_h = leg_h + r.u(0.18, 0.28)
    ct = r.u(0.1, 0.18)
    seat = base_h + ct
    back_top = seat + r.u(0.3, 0.5)
    bd = r.u(0.15, 0.25)
    arm_top = seat + r.u(0.12, 0.25)
    if v == "chaise":
        L = r.u(1.5, 1.9)
        W = r.u(0.65, 0.85)
        m.bounds_box((-L / 2, -W / 2, leg_h), (L / 2, W / 2, base_h))
        m.bounds_box((-L / 2 + 0.03, -W / 2 + 0.03, base_h), (L / 2 - 0.03, W / 2 - 0.03, seat))
        s = r.sign()
        tilt = r.u(0.4, 0.8)
        bl = r.u(0.6, 0.85)
        Rb = ry(-s * tilt)
        m.box((s * (L / 2 - 0.05 - bl / 2 * math.cos(tilt)), 0, seat + bl / 2 * math.sin(tilt) + 0.02),
              (bl, W - 0.06, 0.15), Rb)
        if r.p(0.7):  # one side back rest
            m.bounds_box((-L / 2 + (0.4 if s > 0 else 0), W / 2 - 0.1, leg_h), (L / 2 - (0.4 if s < 0 else 0), W / 2, seat + 0.3))
        if r.p(0.5):
            m.bounds_box((s * L / 2 - s * 0.12, -W / 2, leg_h), (s * L / 2, W / 2, arm_top + 0.15))
        for sx in (-1, 1):
            for sy in (-1, 1):
                _leg(m, (sx * (L / 2 - 0.05), sy * (W / 2 - 0.05), leg_h + 0.01), (sx * (L / 2 - 0.03), sy * (W / 2 - 0.03), 0), 0.04, "taper")
        if r.p(0.5):
            m.sphere((s * (L / 2 - 0.05 - bl * 0.8 * math.cos(tilt)), 0, seat + bl * 0.8 * math.sin(tilt) + 0.12),
                     (0.1, 0.2, 0.07), Rb)
        return
    W = n * cw + 2 * aw
    xs = -n * cw / 2 + cw * (np.arange(n) + 0.5)
    m.bounds_box((-W / 2, -D / 2, leg_h), (W / 2, D / 2, base_h))  # frame
    back_w = W if aw > 0 else W
    tilt = r.u(0.05, 0.25)
    m.box((0, D / 2 - bd / 2, (leg_h + back_top) / 2), (back_w, bd, back_top - leg_h))
    if v == "rolled_arm":
        m.cyl((-W / 2, D / 2 - bd / 2, back_top), (W / 2, D / 2 - bd / 2, back_top), bd * 0.6, n=12)
    bench = r.p(0.25)
    if bench:  # one long seat cushion
        m.bounds_box((-n * cw / 2, -D / 2 + 0.02, base_h), (n * cw / 2, D / 2 - bd, seat))
    else:
        for x in xs:
            m.bounds_box((x - cw / 2 + 0.008, -D / 2 + 0.02, base_h), (x + cw / 2 - 0.008, D / 2 - bd, seat))
    if r.p(0.75):  # back cushions
        bc = r.u(0.14, 0.22)
        hh = back_top - seat - r.u(0.0, 0.08)
        for x in xs:
            m.box((x, D / 2 - bd - bc / 2 + 0.03 + hh / 2 * math.sin(tilt), seat + hh / 2 * math.cos(tilt)),
                  (cw - 0.02, bc, hh), rx(-tilt))
    if aw > 0:
        for s in (-1, 1):
            x0, x1 = sorted([s * W / 2, s * (W / 2 - aw)])
            m.bounds_box((x0, -D / 2, leg_h), (x1, D / 2 - bd * 0.5, arm_top))
            if v == "rolled_arm":
                m.cyl((s * (W / 2 - aw / 2), -D / 2 - 0.02, arm_top), (s * (W / 2 - aw / 2), D / 2 - bd * 0.5, arm_top),
                      aw * 0.6, n=12)
    if v == "sectional":  # chaise extension on one side
        s = r.sign()
        ext = r.u(0.5, 0.8)
        x0, x1 = sorted([s * (n * cw / 2 - cw), s * (W / 2)])
        m.bounds_box((x0, -D / 2 - ext, leg_h), (x1, -D / 2, base_h))
        m.bounds_box((s * (n * cw / 2 - cw) + 0.01 * s, -D / 2 - ext + 0.02, base_h), (s * (n * cw / 2), -D / 2 + 0.05, seat))
        if aw > 0:
            xa0, xa1 = sorted([s * W / 2, s * (W / 2 - aw)])
            m.bounds_box((xa0, -D / 2 - ext, leg_h), (xa1, -D / 2, arm_top))
        if legs:
            for xx in (x0 + 0.05, x1 - 0.05):
                _leg(m, (xx, -D / 2 - ext + 0.05, leg_h + 0.01), (xx, -D / 2 - ext + 0.05, 0), 0.045, "taper")
    if r.p(0.5):  # throw pillows
        for s in (-1, 1):
            if r.p(0.7):
                m.sphere((s * (n * cw / 2 - 0.2), D / 2 - bd - 0.15, seat + 0.17), (0.18, 0.07, 0.17), rx(-0.3))
    if legs:
        style = r.pick(["taper", "square", "round", "bun"])
        nx = 3 if W > 2.2 else 2
        for x in np.linspace(-W / 2 + 0.06, W / 2 - 0.06, nx):
            for y in (-D / 2 + 0.06, D / 2 - 0.06):
                if style == "bun":
                    m.sphere((x, y, leg_h / 2), (0.05, 0.05, leg_h / 2 + 0.01))
                else:
                    _leg(m, (x, y, leg_h + 0.01), (x, y, 0), 0.045, style)
    else:
        m.bounds_box((-W / 2 + 0.03, -D / 2 + 0.03, -0.02), (W / 2 - 0.03, D / 2 - 0.03, 0.0))


# ============================================================================ vehicles


def _wheel(m, c, rw, ww, rim_frac=0.62, n=18, hub=True):
    """A wheel about the y axis centred at c: tyre (lathe) plus a rim disc."""
    rr = rw * rim_frac
    e = min(0.04, ww * 0.25)
    prof = [(rr, -ww / 2), (rw - e, -ww / 2), (rw, -ww / 2 + e), (rw, ww / 2 - e), (rw - e, ww / 2), (rr, ww / 2)]
    m.lathe(prof, n=n, c=c, R=rx(math.pi / 2), caps=False)
    if hub:
        m.lathe([(0, -ww / 2 + 0.01), (rr, -ww / 2 + 0.02), (rr, ww / 2 - 0.02), (0, ww / 2 - 0.01)], n=n, c=c,
                R=rx(math.pi / 2))


def _car_section(yw, zb, zt, e=0.08, et=0.12):
    """Closed cross-section ring in (y, z) with chamfered corners: 8 points."""
    e = min(e, (zt - zb) / 3)
    et = min(et, (zt - zb) / 3, yw * 0.5)
    return np.array([(-yw, zb + e), (-yw + e, zb), (yw - e, zb), (yw, zb + e),
                     (yw, zt - et), (yw - et, zt), (-yw + et, zt), (-yw, zt - et)])


def _car(r, v, m):
    spec = {  # L, W, ground clearance, beltline, roof, wheel radius
        "sedan": ((4.3, 5.0), (1.75, 1.9), (0.13, 0.18), (0.88, 1.0), (1.38, 1.5), (0.3, 0.34)),
        "hatchback": ((3.6, 4.4), (1.65, 1.82), (0.13, 0.18), (0.9, 1.0), (1.42, 1.55), (0.28, 0.32)),
        "suv": ((4.3, 4.9), (1.8, 2.0), (0.2, 0.27), (1.05, 1.18), (1.65, 1.85), (0.36, 0.42)),
        "pickup": ((5.0, 5.8), (1.85, 2.0), (0.22, 0.28), (1.1, 1.2), (1.75, 1.9), (0.37, 0.42)),
        "van": ((4.5, 5.5), (1.8, 2.0), (0.16, 0.2), (1.0, 1.1), (1.9, 2.3), (0.32, 0.36)),
        "sports": ((4.0, 4.6), (1.8, 1.95), (0.09, 0.12), (0.72, 0.82), (1.12, 1.28), (0.32, 0.35)),
        "box_truck": ((6.0, 8.0), (2.2, 2.45), (0.28, 0.35), (1.3, 1.45), (2.5, 2.7), (0.45, 0.52)),
    }[v]
    L, W, gc, belt, roof, rw = (r.u(*s) for s in spec)
    x_front, x_rear = L / 2, -L / 2
    hood_drop = r.u(0.05, 0.12) if v != "sports" else r.u(0.12, 0.2)
    if v == "sedan":
        trunk = L * r.u(0.18, 0.25)
        c0 = x_rear + trunk
        r0 = c0 + L * r.u(0.1, 0.17)
        r1 = r0 + L * r.u(0.2, 0.28)
        c1 = r1 + L * r.u(0.11, 0.16)
    elif v in ("hatchback", "suv"):
        c0 = x_rear + L * r.u(0.0, 0.04)
        r0 = c0 + L * r.u(0.03, 0.1)
        r1 = r0 + L * r.u(0.32, 0.42)
        c1 = r1 + L * r.u(0.1, 0.15)
    elif v == "pickup":
        c0 = x_rear + L * r.u(0.3, 0.38)
        r0 = c0 + 0.08
        r1 = r0 + L * r.u(0.16, 0.24)
        c1 = r1 + L * r.u(0.08, 0.12)
    elif v == "van":
        c0 = x_rear + 0.02
        r0 = c0 + 0.08
        r1 = x_front - L * r.u(0.22, 0.3)
        c1 = x_front - L * r.u(0.06, 0.14)
    elif v == "sports":
        c0 = x_rear + L * r.u(0.12, 0.2)
        r0 = c0 + L * r.u(0.16, 0.25)
        r1 = r0 + L * r.u(0.1, 0.15)
        c1 = r1 + L * r.u(0.15, 0.2)
    else:  # box truck cab at the front
        c1 = x_front - 0.25
        r1 = c1 - 0.45
        c0 = x_front - r.u(1.8, 2.3)
        r0 = c0 + 0.05
    # ---- lower body
    nose_h = belt - hood_drop
    top_pts = [(x_rear, belt - 0.15), (x_rear + 0.15, belt - 0.02), (c0, belt), (c1, belt),
               (x_front - 0.25, nose_h), (x_front, nose_h - 0.18)]
    if v == "pickup":
        bed_floor = belt - r.u(0.4, 0.5)
        top_pts = [(x_rear, bed_floor), (c0 - 0.06, bed_floor), (c0 - 0.04, belt)] + top_pts[3:]
    bot_pts = [(x_rear, gc + 0.12), (x_rear + 0.35, gc), (x_front - 0.35, gc), (x_front, gc + 0.12)]
    stations = np.unique(np.r_[np.linspace(x_rear, x_front, 12), [p[0] for p in top_pts]])
    rings = []
    for x in stations:
        zt = _interp(x, top_pts)
        zb = _interp(x, bot_pts)
        yw = W / 2 * (1 - 0.07 * (abs(x) / (L / 2)) ** 4)
        sec = _car_section(yw, zb, max(zt, zb + 0.05), e=0.06, et=0.08)
        rings.append(np.c_[np.full(8, x), sec])
    m.loft(rings, cap0=True, cap1=True)
    # ---- greenhouse
    wb, wt = W / 2 * 0.93, W / 2 * r.u(0.72, 0.82)
    gh = [(c0, belt - 0.02, wb), (r0, roof, wt), ((r0 + r1) / 2, roof + 0.02, wt), (r1, roof, wt), (c1, belt - 0.02, wb)]
    if v in ("hatchback", "suv", "van"):
        gh[0] = (c0, roof - (roof - belt) * 0.25, wb * 0.98)
        gh.insert(0, (c0 - 0.01, belt - 0.02, wb))
    rings = []
    for (x, z, w) in gh:
        zb = belt - 0.02
        h = max(z - zb, 0.02)
        ww = wb + (w - wb) * min(1.0, h / max(roof - zb, 1e-6))
        sec = np.array([(-wb, zb), (wb, zb), (ww, zb + h * 0.85), (ww * 0.92, zb + h), (-ww * 0.92, zb + h), (-ww, zb + h * 0.85)])
        rings.append(np.c_[np.full(6, x), sec])
    m.loft(rings, cap0=True, cap1=True)
    if v == "box_truck":  # cargo box
        bx0, bx1 = x_rear + 0.05, c0 - 0.1
        bz0, bz1 = belt - 0.25, r.u(3.0, 3.6)
        m.bounds_box((bx0, -W / 2 - 0.05, bz0), (bx1, W / 2 + 0.05, bz1))
    if v == "pickup":
        for s in (-1, 1):
            m.bounds_box((x_rear, s * W / 2 - s * 0.06, bed_floor), (c0 - 0.04, s * W / 2, belt))
        m.bounds_box((x_rear, -W / 2, bed_floor), (x_rear + 0.06, W / 2, belt - 0.02))
        if r.p(0.3):  # roll bar
            for s in (-1, 1):
                m.cyl((c0 - 0.2, s * (W / 2 - 0.06), belt), (c0 - 0.2, s * (W / 2 - 0.1), roof - 0.1), 0.03, n=8)
            m.cyl((c0 - 0.2, -(W / 2 - 0.1), roof - 0.1), (c0 - 0.2, W / 2 - 0.1, roof - 0.1), 0.03, n=8)
    # ---- wheels
    ww = r.u(0.18, 0.26) if v != "box_truck" else 0.3
    ov_f, ov_r = r.u(0.14, 0.22) * L, r.u(0.14, 0.24) * L
    if v == "van":
        ov_f = r.u(0.12, 0.17) * L
    if v == "box_truck":
        ov_f, ov_r = 0.25 * L, 0.2 * L
    xf, xr = x_front - ov_f, x_rear + ov_r
    yw = W / 2 - ww / 2 + 0.01
    for x in (xf, xr):
        for s in (-1, 1):
            _wheel(m, (x, s * yw, rw), rw, ww)
    if v == "box_truck" or (v == "pickup" and r.p(0.2)):
        for s in (-1, 1):
            _wheel(m, (xr - 2.1 * rw, s * yw, rw), rw, ww)
    # ---- details
    for s in (-1, 1):  # mirrors and lights
        m.box((c1 - 0.05, s * (W / 2 + 0.08), belt + 0.08), (0.1, 0.14, 0.09))
        m.box((x_front - 0.03, s * W * 0.33, nose_h - 0.22), (0.04, W * 0.18, 0.08))
        m.box((x_rear + 0.03, s * W * 0.38, belt - 0.25), (0.04, W * 0.14, 0.08))
    m.box((x_front - 0.02, 0, gc + 0.15), (0.12, W * 0.95, 0.15))
    m.box((x_rear + 0.02, 0, gc + 0.15), (0.12, W * 0.95, 0.15))
    if v == "sports" and r.p(0.6):
        for s in (-1, 1):
            m.cyl((x_rear + 0.25, s * W * 0.3, belt - 0.05), (x_rear + 0.2, s * W * 0.3, belt + 0.15), 0.02, n=6)
        m.box((x_rear + 0.2, 0, belt + 0.17), (0.28, W * 0.9, 0.03), ry(0.15))
    if v in ("suv", "van") and r.p(0.4):  # roof rack
        for s in (-1, 1):
            m.cyl((r0 + 0.05, s * wt * 0.8, roof + 0.06), (r1 - 0.05, s * wt * 0.8, roof + 0.06), 0.02, n=6)
    if v == "suv" and r.p(0.4):  # spare wheel on the tailgate
        m.cyl((x_rear - 0.01, 0, belt + 0.05), (x_rear - 0.2, 0, belt + 0.05), rw * 0.95, n=16)


def _fuselage(m, L, R, nose, tail, upsweep, droop=0.1, tail_frac=0.12, sy=1.0, sz=1.0, n_st=16, K=14):
    """Fuselage along x (nose at +L/2); the top line stays straight at the tail, the belly sweeps up.

    Returns (radius(x), centre_z(x)).
    """
    def rad(x):
        t_n = (L / 2 - x) / nose
        t_t = (x + L / 2) / tail
        if t_n < 1:
            return R * max(0.03, math.sqrt(max(0.0, 1 - (1 - t_n) ** 2)))
        if t_t < 1:
            return R * (tail_frac + (1 - tail_frac) * t_t**0.9)
        return R

    def zc(x):
        t_n = (L / 2 - x) / nose
        t_t = (x + L / 2) / tail
        if t_n < 1:
            return -(R - rad(x)) * droop
        if t_t < 1:
            return (R - rad(x)) * upsweep
        return 0.0

    xs = np.r_[np.linspace(-L / 2, -L / 2 + tail, n_st // 2, endpoint=False),
               np.linspace(-L / 2 + tail, L / 2 - nose, 3, endpoint=False),
               L / 2 - nose * (1 - np.sin(np.linspace(0, np.pi / 2, n_st // 2)))]
    cs, sn = _circle(K, math.pi / 2)
    rings = []
    for x in xs:
        rr, z = rad(x), zc(x)
        rings.append(np.c_[np.full(K, x), rr * sy * cs, z + rr * sz * sn])
    m.loft(rings, cap0=True, cap1=True)
    return rad, zc


def _wing(m, x_le, y0, z0, span, c_root, c_tip, sweep, dihedral, t=0.12, camber=0.03, side=1.0, K=12, vertical=False):
    """Half wing from the root leading edge (x_le, y0, z0) out along +y*side (or +z if vertical)."""
    af = _airfoil(t, camber, K)
    rings = []
    for f, c in ((0.0, c_root), (1.0, c_tip)):
        xs = x_le - sweep * f - af[:, 0] * c
        th = af[:, 1] * c
        if vertical:
            rings.append(np.c_[xs, y0 + th + side * span * f * math.sin(dihedral), z0 + np.full(K, span * f * math.cos(dihedral))])
        else:
            rings.append(np.c_[xs, np.full(K, y0 + side * span * f), z0 + span * f * math.tan(dihedral) + th])
    m.loft(rings, cap0=True, cap1=True)


def _gear(m, x, y, z_top, z_ground, wr, pair=True, strut=0.05):
    m.cyl((x, y, z_top), (x, y, z_ground + wr), strut, n=8)
    ww = wr * 0.7
    for s in ((-1, 1) if pair else (0,)):
        _wheel(m, (x, y + s * (ww / 2 + strut), z_ground + wr), wr, ww, n=12, hub=False)


def _nacelle(m, x, y, z, L, R, prop=None):
    m.lathe([(R * 0.85, 0), (R, L * 0.15), (R * 0.95, L * 0.7), (R * 0.5, L)], n=14, c=(x, y, z),
            R=ry(-math.pi / 2), caps=True)
    if prop is not None:
        _prop(m, (x + 0.02, y, z), R * 0.5, prop[0], prop[1])


def _prop(m, c, spinner_r, radius, blades, phase=0.3):
    c = np.asarray(c, float)
    m.cyl(c, c + [spinner_r * 2, 0, 0], spinner_r, 0.0, n=10)
    for j in range(blades):
        a = phase + 2 * math.pi * j / blades
        d = np.array([0, math.cos(a), math.sin(a)])
        m.box(c + [spinner_r * 0.6, 0, 0] + d * radius / 2, (0.04 * radius, 0.13 * radius, radius), R=rx(a - math.pi / 2) @ ry(0.3))


def _plane(r, v, m):
    if v == "airliner":
        L = r.u(30, 70)
        R = L * r.u(0.045, 0.055)
        rad, zc = _fuselage(m, L, R, nose=R * r.u(2.0, 3.0), tail=L * r.u(0.2, 0.28), upsweep=r.u(0.6, 0.9))
        span = L * r.u(0.9, 1.1)
        c_root = L * r.u(0.15, 0.2)
        sweep_a = math.radians(r.u(24, 35))
        x_le = L * r.u(0.05, 0.15)
        zw = -0.55 * R
        semi = span / 2 - R
        for s in (-1, 1):
            _wing(m, x_le, s * R * 0.8, zw, semi, c_root, c_root * r.u(0.22, 0.35), semi * math.tan(sweep_a),
                  math.radians(r.u(4, 7)), t=0.11, side=s)
        n_eng = r.pick([1, 1, 1, 2])
        er = R * r.u(0.35, 0.5)
        for j in range(n_eng):
            f = 0.32 if n_eng == 1 else (0.27 + 0.3 * j)
            y = R + semi * f
            x = x_le - semi * f * math.tan(sweep_a) + er * 1.2
            z = zw + semi * f * math.tan(math.radians(5)) - er * 1.3
            for s in (-1, 1):
                _nacelle(m, x + er * 1.5, s * y, z, er * 5, er)
                m.box((x - er * 2, s * y, z + er * 0.9), (er * 3, er * 0.2, er * 0.9))
        t_tail = r.p(0.15)
        fin_h = L * r.u(0.14, 0.19)
        fc = L * r.u(0.12, 0.17)
        xt = -L / 2 + fc * 1.05
        _wing(m, xt, 0, R * 0.6, fin_h, fc, fc * 0.35, fin_h * 0.7, 0.0, t=0.1, camber=0, vertical=True)
        hs = L * r.u(0.15, 0.2)
        hz, hx = (R * 0.6 + fin_h * 0.95, xt - fin_h * 0.7) if t_tail else (zc(xt) + R * 0.1, xt - fc * 0.1)
        for s in (-1, 1):
            _wing(m, hx, 0, hz, hs, fc * 0.7, fc * 0.25, hs * 0.6, math.radians(5), t=0.1, camber=0, side=s)
        zg = -R - R * r.u(0.5, 0.8)
        xm = m.centroid()[0] - L * r.u(0.02, 0.05)  # main gear just aft of the centre of mass
        for s in (-1, 1):
            _gear(m, xm, s * R * 0.9, zw, zg, R * 0.18, strut=R * 0.05)
        _gear(m, L / 2 - R * 3.5, 0, -R * 0.6, zg, R * 0.12, strut=R * 0.04)
        return
    if v == "fighter":
        L = r.u(14, 20)
        R = L * r.u(0.05, 0.065)
        rad, zc = _fuselage(m, L, R, nose=L * r.u(0.25, 0.35), tail=L * 0.08, upsweep=0.0, droop=0.0,
                            tail_frac=0.75, sy=1.25, sz=0.85)
        c_root = L * r.u(0.4, 0.55)
        semi = L * r.u(0.22, 0.33)
        sweep = semi * math.tan(math.radians(r.u(42, 62)))
        c_tip = c_root * r.u(0.04, 0.2)
        x_le = -L / 2 + c_root + L * r.u(0.0, 0.06)
        zw = R * r.pick([-0.3, 0.0, 0.2])
        for s in (-1, 1):
            _wing(m, x_le, s * R, zw, semi, c_root, c_tip, sweep, math.radians(r.u(-3, 2)), t=0.05, camber=0, side=s)
        m.sphere((L / 2 - L * 0.3, 0, R * 0.75), (L * r.u(0.1, 0.14), R * 0.6, R * 0.6), sub=2)  # canopy
        for s in (-1, 1):  # intakes
            m.box((L * 0.05, s * R * 1.2, -R * 0.2), (L * 0.25, R * 0.7, R * 1.0))
        fin_h = L * r.u(0.16, 0.22)
        fc = L * r.u(0.15, 0.22)
        if r.p(0.45):  # twin canted fins
            for s in (-1, 1):
                _wing(m, -L / 2 + fc * 1.1, s * R * 0.7, R * 0.5, fin_h, fc, fc * 0.35, fin_h * 0.8,
                      math.radians(r.u(10, 25)) * s, t=0.06, camber=0, vertical=True)
        else:
            _wing(m, -L / 2 + fc * 1.1, 0, R * 0.6, fin_h, fc, fc * 0.3, fin_h * 0.9, 0, t=0.06, camber=0, vertical=True)
        if r.p(0.55):  # tailplanes
            for s in (-1, 1):
                _wing(m, -L / 2 + fc * 0.7, s * R, 0, L * 0.15, fc * 0.6, fc * 0.2, L * 0.1, math.radians(-3), t=0.05,
                      camber=0, side=s)
        if r.p(0.3):  # canards
            for s in (-1, 1):
                _wing(m, L * 0.2, s * R, R * 0.3, L * 0.08, L * 0.07, L * 0.02, L * 0.04, 0.05, t=0.05, camber=0, side=s)
        m.cyl((-L / 2 + 0.1, 0, 0), (-L / 2 - L * 0.03, 0, 0), R * 0.65, R * 0.55, n=12)  # nozzle
        if r.p(0.5):  # stores under the wings
            for s in (-1, 1):
                y = s * (R + semi * 0.5)
                m.cyl((x_le - c_root * 0.3, y, zw - R * 0.5), (x_le - c_root * 0.3 - L * 0.2, y, zw - R * 0.5),
                      R * 0.18, n=8)
        zg = -R * 0.85 - R * r.u(0.8, 1.3)
        xm = m.centroid()[0] - L * r.u(0.02, 0.05)
        for s in (-1, 1):
            _gear(m, xm, s * R * 1.3, zw, zg, R * 0.3, pair=False, strut=R * 0.07)
        _gear(m, L * 0.25, 0, -R * 0.7, zg, R * 0.22, pair=False, strut=R * 0.06)
        return
    if v in ("propeller", "glider", "bizjet", "cargo"):
        if v == "propeller":
            L = r.u(7, 11)
            R = L * r.u(0.06, 0.075)
            rad, zc = _fuselage(m, L, R, nose=R * 1.5, tail=L * r.u(0.5, 0.6), upsweep=0.7, tail_frac=0.2)
            span = L * r.u(1.1, 1.45)
            c_root = L * r.u(0.14, 0.17)
            high = r.p(0.5)
            zw = R * 0.9 if high else -R * 0.7
            sweep, taper, dih = 0.0, r.u(0.6, 1.0), r.u(1, 7)
        elif v == "glider":
            L = r.u(6.5, 9)
            R = L * r.u(0.04, 0.05)
            rad, zc = _fuselage(m, L, R, nose=R * 2.5, tail=L * 0.62, upsweep=0.8, tail_frac=0.25)
            span = L * r.u(2.0, 2.6)
            c_root = L * r.u(0.07, 0.09)
            zw, sweep, taper, dih = R * 0.7, 0.0, r.u(0.35, 0.5), r.u(2, 5)
        elif v == "bizjet":
            L = r.u(14, 24)
            R = L * r.u(0.05, 0.06)
            rad, zc = _fuselage(m, L, R, nose=R * 2.8, tail=L * 0.3, upsweep=0.6)
            span = L * r.u(0.85, 1.05)
            c_root = L * r.u(0.14, 0.18)
            zw, sweep, taper, dih = -R * 0.6, L * 0.2, r.u(0.3, 0.4), r.u(3, 6)
        else:
            L = r.u(28, 45)
            R = L * r.u(0.065, 0.08)
            rad, zc = _fuselage(m, L, R, nose=R * 1.8, tail=L * 0.3, upsweep=1.0, tail_frac=0.2)
            span = L * r.u(1.0, 1.25)
            c_root = L * r.u(0.1, 0.13)
            zw, sweep, taper, dih = R * 0.85, L * r.u(0.0, 0.12), r.u(0.4, 0.6), r.u(-3, 1)
        semi = span / 2
        x_le = L * (r.u(0.12, 0.22) if v != "bizjet" else r.u(-0.02, 0.05))
        for s in (-1, 1):
            _wing(m, x_le, s * R * 0.5, zw, semi, c_root, c_root * taper, sweep, math.radians(dih), t=0.13, side=s)
            if v == "bizjet" and r.p(0.6):  # winglet
                tip = (x_le - sweep, s * (R * 0.5 + semi), zw + semi * math.tan(math.radians(dih)))
                _wing(m, tip[0], tip[1], tip[2], L * 0.05, c_root * taper, c_root * taper * 0.5, L * 0.03, 0.2 * s,
                      t=0.08, camber=0, vertical=True)
        if v == "propeller" and high and r.p(0.8):  # wing struts
            for s in (-1, 1):
                m.cyl((x_le - c_root * 0.4, s * R * 0.9, -R * 0.6), (x_le - c_root * 0.4, s * semi * 0.55, zw), R * 0.06, n=6)
        t_tail = (v == "glider" and r.p(0.7)) or (v in ("bizjet", "cargo") and r.p(0.75)) or (v == "propeller" and r.p(0.15))
        fin_h = L * r.u(0.14, 0.2)
        fc = L * r.u(0.1, 0.15)
        xt = -L / 2 + fc * 1.05
        _wing(m, xt, 0, zc(xt) + R * 0.2, fin_h, fc, fc * 0.5, fin_h * 0.5, 0.0, t=0.1, camber=0, vertical=True)
        hs = L * r.u(0.16, 0.22) * (1.4 if v == "glider" else 1.0)
        hz, hx = (zc(xt) + R * 0.2 + fin_h * 0.95, xt - fin_h * 0.45) if t_tail else (zc(xt) + rad(xt) * 0.3, xt - fc * 0.1)
        for s in (-1, 1):
            _wing(m, hx, 0, hz, hs, fc * 0.7, fc * 0.45, hs * 0.15, 0.0, t=0.1, camber=0, side=s)
        if v in ("propeller", "glider"):  # cockpit canopy
            m.sphere((L / 2 - R * 3.2, 0, R * 0.6), (R * (2.0 if v == "propeller" else 2.8), R * 0.75, R * 0.7), sub=2)
        if v == "propeller":
            zg = -R - R * r.u(0.6, 1.1)
            if r.p(0.3):  # twin engine
                for s in (-1, 1):
                    y = s * semi * 0.3
                    zn = zw - R * 0.15
                    _nacelle(m, x_le - c_root * 0.9, y, zn, c_root * 1.5, R * 0.45,
                             prop=(min(L * 0.12, 0.85 * (zn - zg)), r.i(2, 3)))
                m.sphere((L / 2 - R * 0.3, 0, 0), (R * 0.8, R * 0.7, R * 0.6))
            else:  # ground clearance for the nose propeller
                _prop(m, (L / 2 - 0.05, 0, 0), R * 0.35, min(L * r.u(0.1, 0.14), -0.85 * zg), r.i(2, 3), phase=r.u(0, 3))
            taildragger = r.p(0.35)
            if taildragger:
                zg -= R * 0.3
            xm = m.centroid()[0] + (L * 0.06 if taildragger else -L * r.u(0.02, 0.05))
            for s in (-1, 1):
                m.cyl((xm, s * R * 0.6, -R * 0.6), (xm, s * R * 2.2, zg + R * 0.35), R * 0.06, n=6)
                _wheel(m, (xm, s * R * 2.2, zg + R * 0.35), R * 0.35, R * 0.25, n=12, hub=False)
            if taildragger:  # sits nose-up on its tail wheel
                xt = -L / 2 + L * 0.06
                pitch = math.radians(r.u(7, 10))
                zt = min(zg + (xm - xt) * math.tan(pitch), zc(xt) - R * 0.15)
                _gear(m, xt, 0, zc(xt), zt, R * 0.12, pair=False, strut=R * 0.03)
                m.rotate(ry(-math.atan2(zt - zg, xm - xt)), (xm, 0, zg))
            else:
                _gear(m, L / 2 - R * 1.5, 0, -R * 0.5, zg, R * 0.3, pair=False, strut=R * 0.06)
        elif v == "glider":
            _wheel(m, (x_le - c_root * 0.2, 0, -R - R * 0.35), R * 0.45, R * 0.3, n=12, hub=False)
            m.sphere((-L / 2 + L * 0.08, 0, zc(-L / 2 + L * 0.08) - rad(-L / 2 + L * 0.08)), (R * 0.3, R * 0.1, R * 0.2))
            m.sphere((L / 2 - R * 2, 0, -R * 0.95), (R * 0.8, R * 0.2, R * 0.2))
        elif v == "bizjet":
            er = R * r.u(0.35, 0.45)
            for s in (-1, 1):
                _nacelle(m, -L / 2 + L * 0.2, s * (R + er * 1.4), R * 0.35, er * 5, er)
                m.box((-L / 2 + L * 0.2 - er * 2.5, s * (R + er * 0.5), R * 0.35), (er * 2.5, er * 1.5, er * 0.3))
            zg = -R - R * r.u(0.5, 0.8)
            xm = m.centroid()[0] - L * r.u(0.02, 0.05)
            for s in (-1, 1):
                _gear(m, xm, s * R * 1.2, zw, zg, R * 0.22, pair=False, strut=R * 0.06)
            _gear(m, L / 2 - R * 3, 0, -R * 0.5, zg, R * 0.16, pair=False, strut=R * 0.05)
        else:  # cargo
            n_eng = r.pick([1, 2])
            er = R * r.u(0.25, 0.35)
            turboprop = r.p(0.5)
            for j in range(n_eng):
                y = R + semi * (0.25 + 0.3 * j)
                for s in (-1, 1):
                    _nacelle(m, x_le - c_root * 0.8 - er * 2, s * y, zw - er * 0.8, er * 6, er,
                             prop=(L * 0.07, 4) if turboprop else None)
            zg = -R - R * r.u(0.15, 0.35)
            xm = m.centroid()[0] - L * 0.02
            for s in (-1, 1):
                m.sphere((xm, s * R * 0.95, -R * 0.7), (L * 0.08, R * 0.3, R * 0.35), sub=2)
                for dx in (-0.05, 0.05):
                    _wheel(m, (xm + dx * L, s * R * 0.95, zg + R * 0.25), R * 0.25, R * 0.2, n=12, hub=False)
            _gear(m, L / 2 - R * 2, 0, -R * 0.7, zg, R * 0.2, strut=R * 0.06)
        return
    raise ValueError(v)


def _hull(m, L, B, D, n_exp=2.0, stern_w=0.7, bow_pow=1.6, sheer=0.0, bow_rise=0.0, forefoot=0.3,
          closed=True, n_st=16, K=11, pointed_stern=False, stern_rise=0.0):
    """Hull along x (bow at +L/2), keel at z=0.  Returns (deck_z(x), half_beam(x))."""
    tm = 0.45 if not pointed_stern else 0.5

    def hb(x):
        t = (x + L / 2) / L
        if t >= tm:
            f = max(0.0, 1 - ((t - tm) / (1 - tm)) ** bow_pow) ** 0.6
        elif pointed_stern:
            f = max(0.0, 1 - ((tm - t) / tm) ** bow_pow) ** 0.6
        else:
            f = stern_w + (1 - stern_w) * max(0.0, 1 - ((tm - t) / tm) ** 2) ** 0.5
        return max(B / 2 * f, B * 0.004)

    def deck(x):
        t = (x + L / 2) / L
        return D + sheer * (2 * t - 1) ** 2 + bow_rise * max(0.0, (t - 0.6) / 0.4) ** 2

    def keel(x):
        t = (x + L / 2) / L
        k = forefoot * D * max(0.0, (t - 0.75) / 0.25) ** 2
        if pointed_stern:
            k += forefoot * D * max(0.0, (0.25 - t) / 0.25) ** 2
        return k + stern_rise * D * max(0.0, (0.2 - t) / 0.2)

    th = np.linspace(0, np.pi, K)
    c, s = np.cos(th), np.sin(th)
    e = 2.0 / n_exp
    xs = np.linspace(-L / 2, L / 2, n_st)
    rings = []
    for x in xs:
        b, zd, zk = hb(x), deck(x), keel(x)
        y = b * np.sign(c) * np.abs(c) ** e
        z = zd - (zd - zk) * np.abs(s) ** e
        rings.append(np.c_[np.full(K, x), y, z])
    m.loft(rings, closed=closed, cap0=True, cap1=closed)
    return deck, hb


def _superstructure(m, r, x0, x1, z, B, levels, shrink=(0.05, 0.15), lvl_h=(2.4, 3.0), windows=False):
    """Stacked deck houses from x0..x1 on deck z, width B (ships)."""
    for _ in range(levels):
        h = r.u(*lvl_h)
        m.bounds_box((x0, -B / 2, z), (x1, B / 2, z + h))
        if windows:
            m.bounds_box((x0 - 0.05, -B / 2 - 0.05, z + h * 0.45), (x1 + 0.05, B / 2 + 0.05, z + h * 0.7))
        z += h
        L = x1 - x0
        x0 += L * r.u(*shrink) * r.u(0.3, 1.0)
        x1 -= L * r.u(*shrink) * r.u(0.0, 0.7)
        B *= r.u(0.85, 1.0)
        if x1 - x0 < 1.0:
            break
    return z


def _watercraft(r, v, m):
    if v == "canoe":
        L, B, D = r.u(4.0, 5.5), r.u(0.75, 0.95), r.u(0.32, 0.42)
        deck, hb = _hull(m, L, B, D, n_exp=r.u(1.8, 2.4), bow_pow=1.5, sheer=r.u(0.05, 0.12),
                         bow_rise=r.u(0.1, 0.25), forefoot=0.5, closed=False, pointed_stern=True, n_st=18, K=11)
        for x in np.linspace(-L * 0.3, L * 0.3, r.i(2, 3)):  # thwarts
            b = hb(x)
            m.box((x, 0, deck(x) - 0.03), (0.05, 2 * b * 0.98, 0.025))
        for x in (-L * 0.36, L * 0.3):  # seats hung under the gunwale
            b = hb(x)
            m.box((x, 0, deck(x) - 0.12), (0.25, 2 * b * 0.85, 0.03))
        if r.p(0.5):  # paddle lying across
            x = r.u(-0.5, 0.5)
            m.cyl((x - 0.6, -0.2, deck(x) - 0.05), (x + 0.6, 0.25, deck(x) - 0.05), 0.015, n=6)
            m.box((x + 0.75, 0.3, deck(x) - 0.05), (0.45, 0.18, 0.01), rz(0.35))
        return
    if v == "rowboat":
        L, B, D = r.u(2.5, 4.0), r.u(1.1, 1.5), r.u(0.4, 0.55)
        deck, hb = _hull(m, L, B, D, n_exp=r.u(1.6, 2.2), stern_w=r.u(0.55, 0.75), bow_pow=1.4,
                         sheer=r.u(0.04, 0.1), bow_rise=r.u(0.1, 0.2), forefoot=0.5, closed=False, K=11)
        nb = r.i(2, 3)
        for x in np.linspace(-L * 0.3, L * 0.25, nb):
            b = hb(x)
            m.box((x, 0, deck(x) - 0.14), (0.22, 2 * b * 0.9, 0.03))
        m.box((0, 0, 0.06), (L * 0.7, 0.3, 0.02))  # floor boards
        if r.p(0.6):  # oars
            for s in (-1, 1):
                z = deck(0) + 0.02
                m.cyl((-L * 0.35, s * 0.25, z), (L * 0.3, s * 0.35, z), 0.02, n=6)
                m.box((-L * 0.4, s * 0.24, z), (0.45, 0.12, 0.015))
        if r.p(0.4):  # outboard motor on the transom
            x = -L / 2
            m.box((x - 0.15, 0, deck(x) + 0.15), (0.3, 0.25, 0.3))
            m.bounds_box((x - 0.17, -0.03, 0.02), (x - 0.09, 0.03, deck(x)))
        return
    if v == "sailboat":
        L = r.u(6, 14)
        B, D = L * r.u(0.28, 0.35), L * r.u(0.09, 0.12)
        deck, hb = _hull(m, L, B, D, n_exp=r.u(1.6, 2.2), stern_w=r.u(0.55, 0.8), bow_pow=1.5, sheer=L * 0.01,
                         bow_rise=L * 0.01, forefoot=0.4, closed=True)
        kc = L * r.u(0.15, 0.3)
        kd = L * r.u(0.12, 0.2)
        kx = -L * 0.02
        ring0 = np.c_[kx - _airfoil(0.1, 0)[:, 0] * kc + kc / 2, _airfoil(0.1, 0)[:, 1] * kc, np.full(12, D * 0.25)]
        ring1 = np.c_[kx - _airfoil(0.1, 0)[:, 0] * kc * 0.6 + kc / 4, _airfoil(0.1, 0)[:, 1] * kc * 0.6, np.full(12, -kd)]
        m.loft([ring0, ring1], cap0=True, cap1=True)
        if r.p(0.6):
            m.sphere((kx - kc * 0.1, 0, -kd), (kc * 0.4, L * 0.02, L * 0.02))
        m.box((-L / 2 + L * 0.08, 0, -L * 0.03), (L * 0.06, 0.04, L * 0.1))  # rudder
        # cabin trunk
        if r.p(0.8):
            cl = L * r.u(0.2, 0.35)
            cx = -L * r.u(0.0, 0.1)
            ch = L * r.u(0.04, 0.07)
            b = hb(cx) * 0.6
            poly = np.array([(-cl / 2, -b), (cl / 2, -b * 0.7), (cl / 2, b * 0.7), (-cl / 2, b)])
            m.loft([np.c_[poly + [cx, 0], np.full(4, deck(cx) - 0.05)],
                    np.c_[poly * [0.95, 0.85] + [cx, 0], np.full(4, deck(cx) + ch)]], cap0=True, cap1=True)
        mx = L * r.u(0.05, 0.15)
        mh = L * r.u(1.1, 1.45)
        z0 = deck(mx)
        m.cyl((mx, 0, z0), (mx, 0, z0 + mh), L * 0.008, L * 0.006, n=8)
        boom_z = z0 + L * r.u(0.1, 0.15)
        bl = L * r.u(0.35, 0.45)
        m.cyl((mx, 0, boom_z), (mx - bl, 0, boom_z), L * 0.005, n=6)
        if r.p(0.75):  # sails up
            m.loft([np.array([(mx - 0.08, -0.01, boom_z + 0.05), (mx - bl, -0.01, boom_z + 0.05), (mx - bl, 0.01, boom_z + 0.05), (mx - 0.08, 0.01, boom_z + 0.05)]),
                    np.array([(mx - 0.08, -0.01, z0 + mh * 0.97), (mx - 0.2, -0.01, z0 + mh * 0.97), (mx - 0.2, 0.01, z0 + mh * 0.97), (mx - 0.08, 0.01, z0 + mh * 0.97)])],
                   cap0=True, cap1=True)
            bx = L / 2 - 0.2
            zb = deck(bx) + 0.1
            m.loft([np.array([(mx + 0.1, -0.01, z0 + 0.3), (bx, -0.01, zb), (bx, 0.01, zb), (mx + 0.1, 0.01, z0 + 0.3)]),
                    np.array([(mx + 0.05, -0.01, z0 + mh * 0.85), (mx + 0.1, -0.01, z0 + mh * 0.85), (mx + 0.1, 0.01, z0 + mh * 0.85), (mx + 0.05, 0.01, z0 + mh * 0.85)])],
                   cap0=True, cap1=True)
        else:
            m.cyl((mx - 0.1, 0, boom_z + 0.1), (mx - bl, 0, boom_z + 0.1), L * 0.012, n=8)
            m.cyl((mx, 0, z0 + mh), (L / 2, 0, deck(L / 2)), 0.01, n=4)
        if r.p(0.5):  # rails
            for s in (-1, 1):
                m.cyl((-L * 0.45, s * hb(-L * 0.45) * 0.95, deck(-L * 0.45) + 0.6), (L * 0.35, s * hb(L * 0.35) * 0.95, deck(L * 0.35) + 0.6), 0.015, n=4)
        return
    if v == "motorboat":
        L = r.u(5, 14)
        B, D = L * r.u(0.3, 0.38), L * r.u(0.1, 0.13)
        deck, hb = _hull(m, L, B, D, n_exp=r.u(1.2, 1.6), stern_w=r.u(0.8, 0.92), bow_pow=1.7, sheer=L * 0.005,
                         bow_rise=L * r.u(0.01, 0.03), forefoot=0.6, closed=True)
        style = r.pick(["cabin", "console", "flybridge"])
        cx = -L * r.u(0.05, 0.15)
        cl = L * r.u(0.25, 0.4)
        b = hb(cx) * r.u(0.7, 0.85)
        ch = L * r.u(0.06, 0.1)
        z0 = deck(cx)
        if style == "console":
            m.bounds_box((cx - 0.4, -0.4, z0), (cx + 0.4, 0.4, z0 + 1.0))
            m.box((cx + 0.45, 0, z0 + 1.2), (0.05, 0.9, 0.4), ry(-0.5))
        else:
            prof = np.array([(-cl / 2, -b), (cl / 2, -b * 0.8), (cl / 2, b * 0.8), (-cl / 2, b)]) + [cx, 0]
            top = np.array([(-cl / 2, -b * 0.9), (cl / 2 - ch * 1.5, -b * 0.7), (cl / 2 - ch * 1.5, b * 0.7), (-cl / 2, b * 0.9)]) + [cx, 0]
            m.loft([np.c_[prof, np.full(4, z0 - 0.05)], np.c_[top, np.full(4, z0 + ch)]], cap0=True, cap1=True)
            if style == "flybridge":
                m.bounds_box((cx - cl * 0.4, -b * 0.8, z0 + ch), (cx + cl * 0.15, b * 0.8, z0 + ch * 1.5))
                m.cyl((cx - cl * 0.1, 0, z0 + ch * 1.5), (cx - cl * 0.1, 0, z0 + ch * 2.5), 0.05, n=6)
        if r.p(0.5):  # outboards
            x = -L / 2
            for y in ([0] if r.p(0.5) else [-0.35, 0.35]):
                m.box((x - 0.25, y, deck(x) + 0.1), (0.45, 0.35, 0.55))
                m.bounds_box((x - 0.26, y - 0.04, 0.0), (x - 0.14, y + 0.04, deck(x) - 0.15))
        if r.p(0.5):  # bow rails on stanchions
            for s in (-1, 1):
                m.cyl((L * 0.1, s * hb(L * 0.1) * 0.9, deck(L * 0.1) + 0.5), (L * 0.45, s * hb(L * 0.45) * 0.6, deck(L * 0.45) + 0.5), 0.02, n=4)
                for f in (0.1, 0.22, 0.34, 0.45):
                    y = s * hb(L * f) * (0.9 - 0.3 * (f - 0.1) / 0.35)
                    m.cyl((L * f, y, deck(L * f)), (L * f, y, deck(L * f) + 0.5), 0.015, n=4)
        return
    # ships
    L = r.u(90, 250) if v != "warship" else r.u(100, 170)
    B = L * (r.u(0.13, 0.17) if v != "warship" else r.u(0.1, 0.13))
    D = B * r.u(0.55, 0.75)
    deck, hb = _hull(m, L, B, D, n_exp=r.u(3.5, 6.0) if v != "warship" else r.u(2.2, 3.0), stern_w=r.u(0.6, 0.85),
                     bow_pow=r.u(1.6, 2.4), sheer=L * 0.004, bow_rise=L * r.u(0.005, 0.015), forefoot=0.5,
                     closed=True, n_st=18, K=13)
    if v == "cargo_ship":
        xb = -L / 2 + L * r.u(0.06, 0.1)
        bl = L * r.u(0.08, 0.12)
        z0 = deck(xb)
        zt = _superstructure(m, r, xb, xb + bl, z0, B * r.u(0.75, 0.95), r.i(4, 7), shrink=(0.0, 0.1))
        m.bounds_box((xb + bl * 0.2, -B * 0.55, zt - 2.5), (xb + bl * 0.8, B * 0.55, zt - 0.5))  # bridge wings
        m.box((xb - bl * 0.25, 0, z0 + (zt - z0) * 0.6), (bl * 0.35, B * 0.3, (zt - z0) * 1.2))  # funnel
        m.cyl((xb + bl * 0.5, 0, zt), (xb + bl * 0.5, 0, zt + B * 0.4), 0.5, n=6)
        m.bounds_box((L / 2 - L * 0.12, -B * 0.45, deck(L / 2 - L * 0.12)), (L / 2 - L * 0.02, B * 0.45, deck(L / 2 - L * 0.12) + 2.5))
        if r.p(0.7):  # containers
            x = xb + bl + 2
            end = L / 2 - L * 0.13
            cl = 12.2
            while x + cl < end:
                b = hb(x + cl / 2) * 0.9
                nrow = max(1, int(2 * b / 2.5))
                for j in range(nrow):
                    y = -b + 2.5 * (j + 0.5) * (2 * b / 2.5) / nrow
                    hh = 2.6 * r.i(1, 6)
                    z = deck(x)
                    m.bounds_box((x, y - 1.2, z), (x + cl, y + 1.2, z + hh))
                x += cl + 0.8
        else:  # bulk carrier: hatch covers and cranes
            n_h = r.i(4, 8)
            xs = np.linspace(xb + bl + L * 0.05, L / 2 - L * 0.17, n_h)
            for x in xs:
                m.bounds_box((x - L * 0.03, -B * 0.35, deck(x)), (x + L * 0.03, B * 0.35, deck(x) + 1.8))
            for x in (xs[:-1] + xs[1:])[::2] / 2:
                m.cyl((x, 0, deck(x)), (x, 0, deck(x) + B * 0.7), 1.0, n=8)
                m.cyl((x, 0, deck(x) + B * 0.65), (x + B * 0.6, B * 0.25, deck(x) + B * 0.3), 0.5, n=6)
        return
    if v == "cruise_ship":
        x0 = -L / 2 + L * r.u(0.05, 0.12)
        x1 = L / 2 - L * r.u(0.15, 0.25)
        z0 = deck(0)
        zt = _superstructure(m, r, x0, x1, z0, B * 0.95, r.i(5, 10), shrink=(0.01, 0.05), lvl_h=(2.8, 3.2), windows=True)
        for j in range(r.i(1, 3)):
            fx = x0 + (x1 - x0) * (0.2 + 0.15 * j)
            m.lathe([(B * 0.12, 0), (B * 0.1, B * 0.35), (0, B * 0.36)], n=12, c=(fx, 0, zt), sx=1.5)
        for s in (-1, 1):  # lifeboats
            for x in np.linspace(x0 + L * 0.1, x1 - L * 0.1, r.i(4, 8)):
                m.sphere((x, s * B * 0.5, z0 + 7), (4.5, 1.4, 1.3))
        return
    # warship
    x_s = -L * r.u(0.05, 0.12)
    sl = L * r.u(0.2, 0.3)
    z0 = deck(x_s)
    zt = _superstructure(m, r, x_s - sl / 2, x_s + sl / 2, z0, B * 0.7, r.i(2, 4), shrink=(0.05, 0.2))
    mast_h = B * r.u(0.8, 1.4)
    mx = x_s + sl * 0.2
    m.cyl((mx, 0, zt), (mx, 0, zt + mast_h), 1.0, 0.4, n=6)
    m.box((mx, 0, zt + mast_h * 0.7), (1.5, B * 0.5, 0.6))
    m.box((x_s - sl * 0.3, 0, zt + 2), (sl * 0.15, B * 0.15, 5))  # funnel
    nt = r.i(1, 3)
    for j in range(nt):  # turrets fore (and aft)
        x = x_s + sl / 2 + L * (0.08 + 0.07 * j)
        if j == 2:
            x = x_s - sl / 2 - L * 0.08
        z = deck(x)
        m.lathe([(B * 0.18, 0), (B * 0.15, 2.5), (0, 2.6)], n=12, c=(x, 0, z))
        sgn = 1 if x > x_s else -1
        m.cyl((x, 0, z + 1.5), (x + sgn * B * 0.5, 0, z + 1.8), 0.3, n=6)
    if r.p(0.6):  # hangar + helipad at the stern
        xh = x_s - sl / 2
        m.bounds_box((xh - L * 0.08, -B * 0.35, deck(xh)), (xh, B * 0.35, deck(xh) + 5))


def _bicycle(r, v, m):
    spec = {"road": (0.34, 0.012), "mountain": (0.345, 0.028), "city": (0.35, 0.02), "bmx": (0.255, 0.028),
            "tandem": (0.34, 0.016), "kids": (0.2, 0.022)}
    rw, tr = spec[v]
    rw *= r.u(0.95, 1.05)
    k = rw / 0.34 if v != "bmx" else 0.75
    wb = (r.u(0.97, 1.08) if v != "tandem" else r.u(1.7, 1.85)) * k
    if v == "bmx":
        wb = r.u(0.95, 1.0)
    Ar = np.array([0.0, 0, rw])
    Af = np.array([wb, 0, rw])
    tube_r = r.u(0.014, 0.02) * (1.3 if v == "mountain" else 1.0)
    for A in (Ar, Af):  # wheels
        m.torus(A, rw - tr, tr, axis=(0, 1, 0), n_major=28, n_minor=6)
        m.torus(A, rw - 2.2 * tr, tr * 0.5, axis=(0, 1, 0), n_major=24, n_minor=4)
        m.cyl(A - [0, 0.05, 0], A + [0, 0.05, 0], 0.02, n=8)
        ns = r.pick([8, 12]) if v != "bmx" else r.pick([5, 12])
        for j in range(ns):
            a = 2 * math.pi * j / ns
            e = np.array([math.cos(a), 0, math.sin(a)]) * (rw - 2.2 * tr)
            side = 0.03 if j % 2 else -0.03
            m.cyl(A + [0, side, 0], A + e, 0.003 if v != "bmx" or ns > 5 else 0.012, n=3)
    cs = (0.42 if v != "bmx" else 0.36) * k ** 0.5
    bb_drop = r.u(0.05, 0.08)
    BB = np.array([cs, 0, rw - bb_drop])
    sta = math.radians(r.u(71, 75))
    st_len = r.u(0.48, 0.58) * k if v != "bmx" else 0.25
    ST = BB + st_len * np.array([-math.cos(sta), 0, math.sin(sta)])
    ha = math.radians(r.u(68, 73))
    ax = np.array([-math.cos(ha), 0, math.sin(ha)])
    fork_len = rw + r.u(0.04, 0.1) + (0.08 if v == "mountain" else 0)
    HTb = Af + fork_len * ax
    HTt = HTb + r.u(0.12, 0.2) * ax
    tube = functools.partial(m.cyl, n=8)
    tube(HTb, HTt, tube_r * 1.3)
    tube(BB, ST, tube_r)
    step = v == "city" and r.p(0.6)
    if step:  # step-through frame
        m.tube([HTb + 0.3 * (HTt - HTb), (BB + HTb) / 2 + [0, 0, -0.02], BB + [0.05, 0, 0.02]], tube_r * 1.2, n=8)
        tube(HTb, BB, tube_r * 1.1)
    else:
        tube(ST - 0.04 * (ST - BB), HTt - 0.02 * ax, tube_r)
        tube(BB, HTb, tube_r * 1.2)
    for s in (-1, 1):
        tube(BB + [0, s * 0.03, 0], Ar + [0, s * 0.06, 0], tube_r * 0.6)
        tube(ST - 0.05 * (ST - BB) + [0, s * 0.02, 0], Ar + [0, s * 0.06, 0], tube_r * 0.55)
        fr = tube_r * (1.4 if v == "mountain" else 0.8)
        m.tube([HTb + [0, s * 0.04, 0], (HTb + Af) / 2 + [0.02, s * 0.05, 0], Af + [0.03, s * 0.05, 0]], fr, n=6)
    if v == "tandem":  # second seat tube and bottom bracket
        BB2 = BB + [0.65, 0, 0]
        ST2 = BB2 + st_len * np.array([-math.cos(sta), 0, math.sin(sta)])
        tube(BB2, ST2, tube_r)
        tube(BB, BB2, tube_r)
        tube(ST, ST2, tube_r)
        tube(BB2, HTb, tube_r * 1.2)
        seats = [ST, ST2]
    else:
        seats = [ST]
    # steering
    stem = HTt + ax * 0.04 + [r.u(0.05, 0.12), 0, r.u(-0.02, 0.05)]
    tube(HTt, HTt + ax * 0.05, tube_r)
    tube(HTt + ax * 0.05, stem, tube_r * 0.9)
    hw = r.u(0.2, 0.24) if v != "mountain" else r.u(0.3, 0.38)
    if v == "road":  # drop bar
        for s in (-1, 1):
            m.tube([stem, stem + [0, s * hw, 0], stem + [0.08, s * hw, -0.02], stem + [0.09, s * hw, -0.1],
                    stem + [0.02, s * hw, -0.13]], 0.012, n=6, caps=False)
    elif v == "city":  # swept-back bar
        for s in (-1, 1):
            m.tube([stem, stem + [0.02, s * 0.1, 0.04], stem + [-0.12, s * hw * 1.1, 0.06], stem + [-0.2, s * hw * 1.15, 0.05]],
                   0.012, n=6)
    elif v == "bmx":
        for s in (-1, 1):
            m.tube([stem, stem + [0, s * 0.1, 0.15], stem + [-0.03, s * hw * 1.2, 0.2]], 0.012, n=6)
        tube(stem + [0, -0.08, 0.1], stem + [0, 0.08, 0.1], 0.01)
    else:
        tube(stem + [0, -hw, 0.02], stem + [0, hw, 0.02], 0.012)
        for s in (-1, 1):
            tube(stem + [0, s * hw, 0.02], stem + [0, s * (hw - 0.12), 0.02], 0.017)
    # saddles
    for S in seats:
        post = S + r.u(0.05, 0.2) * np.array([-math.cos(sta), 0, math.sin(sta)])
        tube(S, post, tube_r * 0.7)
        wide = v in ("city", "kids") or (v == "tandem" and r.p(0.3))
        m.sphere(post + [0.02, 0, 0.03], (0.13, 0.08 if wide else 0.06, 0.03), ry(0.05), sub=2)
        m.sphere(post + [-0.03, 0, 0.025], (0.07, 0.1 if wide else 0.07, 0.035), sub=1)
    if v == "tandem":  # stoker bar
        tube(seats[1] + [0.12, -0.18, 0.2], seats[1] + [0.12, 0.18, 0.2], 0.011)
        tube(seats[1] + [0.02, 0, 0.15], seats[1] + [0.12, 0, 0.2], 0.011)
    # drive train
    ca = r.u(0, 2 * math.pi)
    cl = 0.17 * k ** 0.5
    m.cyl(BB + [0, 0.04, 0], BB + [0, 0.05, 0], 0.1 * k ** 0.5, n=20)
    for s, a in ((1, ca), (-1, ca + math.pi)):
        e = BB + [cl * math.cos(a), s * 0.08, cl * math.sin(a)]
        tube(BB + [0, s * 0.06, 0], e, 0.01)
        m.box(e + [0, s * 0.05, 0], (0.1, 0.08, 0.02))
    if v == "city":
        for A in (Ar, Af):  # fenders
            m.torus(A, rw + 0.02, 0.012, axis=(0, -1, 0), n_major=14, n_minor=4, arc=math.radians(150),
                    start=math.radians(r.u(10, 25) if A is Af else r.u(5, 20)))
        if r.p(0.6):  # rear rack
            top = Ar + [0.0, 0, rw + 0.06]
            m.box(top, (0.35, 0.14, 0.015))
            for s in (-1, 1):
                tube(top + [-0.05, s * 0.07, 0], Ar + [0, s * 0.06, 0], 0.006)
        if r.p(0.5):  # front basket
            c = Af + [0.05, 0, rw * 0.9 + 0.08]
            m.bounds_box(c + [-0.13, -0.17, -0.1], c + [0.13, 0.17, -0.09])
            for s in (-1, 1):
                m.bounds_box(c + [-0.13, s * 0.17 - 0.005, -0.1], c + [0.13, s * 0.17 + 0.005, 0.1])
                m.bounds_box(c + [s * 0.13 - 0.005, -0.17, -0.1], c + [s * 0.13 + 0.005, 0.17, 0.1])
    if v == "kids":  # training wheels
        for s in (-1, 1):
            c = Ar + [-0.02, s * 0.2, -rw + 0.08]
            tube(Ar + [0, s * 0.06, 0], c + [0, -s * 0.03, 0.0], 0.008)
            m.torus(c, 0.065, 0.015, axis=(0, 1, 0), n_major=14, n_minor=4)
    elif r.p(0.4) and v != "bmx":  # kick stand
        tube(BB + [-0.05, 0.05, 0], BB + [-0.2, 0.22, -(rw - bb_drop) + 0.005 + 0.01], 0.01)


# ============================================================================ household objects


def _shade(m, r, c, style, rb, rt, h):
    """Open lamp shade from z=c[2] (bottom) up to c[2]+h; rb, rt = bottom/top radius."""
    c = np.asarray(c, float)
    if style == "drum":
        prof = [(rb, 0), (rt, h)]
    elif style == "cone":
        prof = [(rb, 0), (rb * 0.6 + rt * 0.4, h * 0.5), (rt, h)]
    elif style == "dome":  # bell/dome, closed at the top (pendants, desk heads)
        prof = [(rb, 0)] + [(rb * math.cos(a) + 0.0, h * math.sin(a)) for a in np.linspace(0.25, math.pi / 2, 5)]
        prof[-1] = (0.0, h)
    else:  # bowl, open at the top (torchiere)
        prof = [(0.0, 0)] + [(rt * math.sin(a), h * (1 - math.cos(a))) for a in np.linspace(0.3, math.pi / 2, 5)]
    m.lathe(prof, n=20, c=c, caps=False)
    if style in ("drum", "cone") and r.p(0.5):  # trim rings
        m.torus(c, rb, 0.004, n_major=20, n_minor=4)


def _lamp(r, v, m):
    if v in ("floor", "torchiere", "arc"):
        rb = r.u(0.13, 0.22)
        H = r.u(1.4, 1.85)
        if v == "arc":
            bw = r.u(0.28, 0.42)  # heavy counterweight base
            m.box((0, 0, 0.03), (bw, bw, 0.06)) if r.p(0.5) else m.cyl((0, 0, 0), (0, 0, 0.06), bw * 0.6, n=20)
            reach = r.u(0.8, 1.5)
            H = r.u(1.7, 2.1)
            t = np.linspace(0, 1, 14)
            path = np.c_[reach * (1 - np.cos(t * math.pi / 2)) ** 1.2, np.zeros(14), 0.06 + H * np.sin(t * math.pi / 2) ** 0.7]
            path[-1] = path[-2] + [0.12, 0, -0.08]
            m.tube(path, 0.012, n=8)
            top = path[-1]
            rs = r.u(0.18, 0.3)
            _shade(m, r, top + [0, 0, -rs * 0.7], "dome", rs, 0, rs * 0.7)
            m.sphere(top + [0, 0, -rs * 0.6], 0.04)
            return
        base = r.pick(["disc", "dome", "tripod"])
        if base == "tripod":
            for j in range(3):
                a = 2 * math.pi * j / 3
                m.cyl((0, 0, H * 0.45), (rb * 1.6 * math.cos(a), rb * 1.6 * math.sin(a), 0), 0.012, n=6)
            zb = H * 0.45
        elif base == "dome":
            m.lathe([(0, 0), (rb, 0), (rb * 0.9, 0.03), (rb * 0.3, 0.07), (0.015, 0.08)], n=20)
            zb = 0.07
        else:
            m.cyl((0, 0, 0), (0, 0, r.u(0.02, 0.04)), rb, n=20)
            zb = 0.02
        m.cyl((0, 0, zb), (0, 0, H), r.u(0.01, 0.018), n=8)
        if v == "torchiere":
            rt = r.u(0.15, 0.25)
            _shade(m, r, (0, 0, H), "bowl", 0, rt, rt * r.u(0.4, 0.7))
            return
        sb, st_, sh = r.u(0.18, 0.3), r.u(0.1, 0.2), r.u(0.22, 0.38)
        st_ = min(st_, sb)
        style = r.pick(["drum", "cone"])
        _shade(m, r, (0, 0, H - sh * 0.7), style, sb, st_, sh)
        m.sphere((0, 0, H - sh * 0.35), 0.04)
        for j in range(3):  # spider arms
            a = 2 * math.pi * j / 3
            m.cyl((0, 0, H), (st_ * math.cos(a), st_ * math.sin(a), H + sh * 0.3), 0.003, n=3)
        if r.p(0.3):  # reading arm
            m.tube([(0, 0, H * 0.6), (0.15, 0, H * 0.68), (0.25, 0, H * 0.72)], 0.008, n=6)
            _shade(m, r, (0.28, 0, H * 0.68), "dome", 0.06, 0, 0.07)
        return
    if v == "desk":
        if r.p(0.5):  # weighted base
            m.lathe([(0, 0), (r.u(0.08, 0.13), 0), (r.u(0.07, 0.11), 0.03), (0.02, 0.045), (0, 0.045)], n=20)
        else:
            m.box((0, 0, 0.02), (r.u(0.14, 0.22), r.u(0.12, 0.18), 0.04))
        a1 = math.radians(r.u(55, 85))
        a2 = math.radians(r.u(-40, 10))
        l1, l2 = r.u(0.3, 0.45), r.u(0.25, 0.4)
        j0 = np.array([0, 0, 0.05])
        j1 = j0 + l1 * np.array([math.cos(a1) * 0.4, 0, math.sin(a1)])
        j2 = j1 + l2 * np.array([math.cos(a2), 0, math.sin(a2)])
        for s in (-1, 1):
            m.cyl(j0 + [0, s * 0.012, 0], j1 + [0, s * 0.012, 0], 0.006, n=6)
            m.cyl(j1 + [0, s * 0.012, 0], j2 + [0, s * 0.012, 0], 0.006, n=6)
        m.cyl(j1 + [0, -0.02, 0], j1 + [0, 0.02, 0], 0.015, n=8)
        m.cyl(j0 + [0, -0.02, 0], j0 + [0, 0.02, 0], 0.015, n=8)
        tilt = math.radians(r.u(15, 60))
        hr = r.u(0.05, 0.09)
        hh = r.u(0.07, 0.14)
        hc = j2 + [0.02, 0, -0.02]
        R = ry(-tilt)  # head opening faces down and forward
        prof = [(hr, -hh), (hr * 0.7, -hh * 0.5), (hr * 0.35, 0), (0, 0.01)]
        m.lathe(prof, n=16, c=hc, R=R, caps=False)
        m.sphere(hc + R @ [0, 0, -hh * 0.6], hr * 0.35)
        if r.p(0.4):  # springs
            m.cyl(j0 + [0.03, 0, 0.02], j1 * 0.6 + j0 * 0.4 + [0.03, 0, 0], 0.008, n=6)
        return
    if v == "table":
        bh = r.u(0.2, 0.45)
        br = r.u(0.06, 0.13)
        style = r.pick(["vase", "gourd", "cylinder", "candlestick"])
        if style == "vase":
            zs = np.linspace(0, 1, 9)
            rad = br * (0.45 + 0.55 * np.sin(np.pi * (0.15 + 0.75 * zs)) ** 1.5)
            prof = np.c_[rad, zs * bh]
            prof = np.r_[[[0, 0]], prof, [[0.02, bh], [0, bh]]]
        elif style == "gourd":
            zs = np.linspace(0, 1, 11)
            rad = br * (0.35 + 0.65 * np.abs(np.sin(np.pi * zs * 1.6 + 0.3))) * (1 - 0.4 * zs)
            prof = np.r_[[[0, 0]], np.c_[rad, zs * bh], [[0, bh]]]
        elif style == "candlestick":
            br *= 0.6
            prof = [(0, 0), (br * 1.3, 0), (br * 1.2, 0.03), (0.02, 0.06), (0.015, bh * 0.8), (br * 0.4, bh * 0.9), (0.015, bh), (0, bh)]
        else:
            prof = [(0, 0), (br, 0), (br, bh), (0, bh)]
        m.lathe(prof, n=20)
        if r.p(0.5):
            m.cyl((0, 0, 0), (0, 0, 0.02), br * 1.1, n=20)
        m.cyl((0, 0, bh), (0, 0, bh + r.u(0.05, 0.15)), 0.008, n=6)
        sb = r.u(0.14, 0.24)
        st_ = sb * r.u(0.55, 0.9)
        sh = r.u(0.16, 0.28)
        z = bh + r.u(0.05, 0.15)
        _shade(m, r, (0, 0, z - sh * 0.4), r.pick(["drum", "cone"]), sb, st_, sh)
        m.sphere((0, 0, z), 0.03)
        if r.p(0.4):
            m.sphere((0, 0, z + sh * 0.6 + 0.02), 0.012)  # finial
        return
    # hanging lamps: canopy at the top, cord, shade/bulb at the bottom
    cord = r.u(0.3, 1.2)
    if v == "pendant":
        style = r.pick(["dome", "cone", "drum", "globe", "bare"])
        rs = r.u(0.1, 0.35) if style != "bare" else 0.03
        h = rs * r.u(0.5, 0.9) if style != "drum" else r.u(0.15, 0.3)
        top = h + cord
        if style == "globe":
            m.sphere((0, 0, rs), (rs, rs, rs), sub=2)
            top = 2 * rs + cord
            m.cyl((0, 0, 2 * rs - 0.02), (0, 0, 2 * rs + 0.04), 0.03, n=12)
        elif style == "bare":
            m.sphere((0, 0, 0.04), (0.035, 0.035, 0.045))
            m.cyl((0, 0, 0.07), (0, 0, 0.12), 0.015, n=10)
            top = 0.12 + cord
            h = 0.12
        else:
            _shade(m, r, (0, 0, 0), style, rs, rs * (0.1 if style == "cone" else 0.9), h)
            if style == "drum":
                for j in range(3):
                    a = 2 * math.pi * j / 3
                    m.cyl((0, 0, h * 0.6), (rs * 0.9 * math.cos(a), rs * 0.9 * math.sin(a), h), 0.003, n=3)
            m.sphere((0, 0, h * 0.35), (0.04, 0.04, 0.05))
            m.cyl((0, 0, h * 0.45), (0, 0, h + 0.02), 0.02, n=10)
        zc = (2 * rs if style == "globe" else h)
        m.cyl((0, 0, zc), (0, 0, top), 0.004, n=6)
        m.cyl((0, 0, top), (0, 0, top + 0.03), r.u(0.05, 0.08), n=16)  # ceiling canopy
        return
    # chandelier
    narm = r.i(3, 8)
    R_ = r.u(0.25, 0.5)
    zb = r.u(0.15, 0.3)
    col = r.u(0.3, 0.6)
    m.lathe([(0, 0), (0.04, 0.02), (0.06, 0.08), (0.03, 0.15), (0.05, col * 0.6), (0.02, col), (0, col)], n=12)
    if r.p(0.4):
        m.sphere((0, 0, -0.02), 0.03)
    for j in range(narm):
        a = 2 * math.pi * j / narm
        d = np.array([math.cos(a), math.sin(a), 0])
        path = [d * 0.05 + [0, 0, zb * 0.5], d * R_ * 0.5 + [0, 0, zb * 0.2], d * R_ * 0.9 + [0, 0, zb * 0.45],
                d * R_ + [0, 0, zb]]
        m.tube(path, 0.008, n=6)
        c = d * R_ + [0, 0, zb]
        m.lathe([(0, 0), (0.03, 0.005), (0.035, 0.03), (0, 0.03)], n=10, c=c)
        m.cyl(c + [0, 0, 0.03], c + [0, 0, 0.12], 0.011, n=8)
        m.sphere(c + [0, 0, 0.15], (0.015, 0.015, 0.028))
    m.cyl((0, 0, col), (0, 0, col + cord), 0.006, n=6)
    m.cyl((0, 0, col + cord), (0, 0, col + cord + 0.03), r.u(0.05, 0.09), n=16)


def _tub_rings(outer_fn, inner_fn, K, zs):
    """Rings for a tub shell: outer bottom -> outer top -> rim -> inner top -> inner bottom."""
    rings = []
    for kind, z, f in zs:
        xy = outer_fn(f) if kind == "o" else inner_fn(f)
        rings.append(np.c_[xy, np.full(K, z)])
    return rings


def _bathtub(r, v, m):
    K = 32
    L, W = r.u(1.5, 1.85), r.u(0.7, 0.85)
    H = r.u(0.5, 0.65)
    wall = r.u(0.04, 0.08)
    depth = H - r.u(0.06, 0.14)
    if v in ("clawfoot", "pedestal", "slipper"):
        n_exp = r.u(2.2, 3.0) if v != "pedestal" else r.u(2.0, 3.5)
        zb = r.u(0.1, 0.18) if v == "clawfoot" else (r.u(0.12, 0.2) if v == "pedestal" else 0.0)
        a, b = L / 2, W / 2

        def outer(f):
            return _superellipse(a * f, b * f, n_exp, K)

        inner = lambda f: _superellipse((a - wall) * f, (b - wall) * f, n_exp, K)  # noqa: E731
        zr = zb + H
        rings = _tub_rings(outer, inner, K, [("o", zb, 0.8), ("o", zb + H * 0.3, 0.95), ("o", zr - 0.03, 1.0),
                                             ("o", zr, 1.02), ("i", zr, 1.0), ("i", zr - depth * 0.3, 0.96),
                                             ("i", zr - depth, 0.75)])
        if v == "slipper":  # one end (or both) raised
            ends = r.pick([(1,), (1, -1)])
            for ring in rings[2:5]:
                x = ring[:, 0] / a
                lift = sum(np.clip(s * x, 0, None) ** 2 for s in ends) * r.u(0.15, 0.25)
                ring[:, 2] += lift * 1.0
        m.loft(rings, cap0=True, cap1=True)
        if v == "clawfoot":
            for sx in (-1, 1):
                for sy in (-1, 1):
                    c = np.array([sx * a * 0.62, sy * b * 0.55, 0])
                    m.sphere(c + [0, 0, zb * 0.6], (0.05, 0.05, zb * 0.5))
                    m.sphere(c + [sx * 0.02, sy * 0.02, 0.025], (0.045, 0.045, 0.025))
        elif v == "pedestal":
            f = r.u(0.55, 0.75)
            m.loft([np.c_[_superellipse(a * f, b * f, n_exp, K), np.zeros(K)],
                    np.c_[_superellipse(a * f * 0.9, b * f * 0.9, n_exp, K), np.full(K, zb + 0.02)]], cap0=True, cap1=True)
        tx = r.sign() * (a - wall * 0.5)
        zt = zr + (0.2 if v == "slipper" else 0)
        if r.p(0.7):  # tap at one end
            m.cyl((tx, 0, zt - 0.02), (tx, 0, zt + 0.1), 0.015, n=8)
            m.tube([(tx, 0, zt + 0.1), (tx - np.sign(tx) * 0.05, 0, zt + 0.14), (tx - np.sign(tx) * 0.12, 0, zt + 0.1)], 0.012, n=6)
            for s in (-1, 1):
                m.cyl((tx, s * 0.08, zt - 0.01), (tx, s * 0.08, zt + 0.05), 0.01, n=6)
                m.cyl((tx - 0.02, s * 0.08, zt + 0.05), (tx + 0.02, s * 0.08, zt + 0.05), 0.012, n=6)
        elif r.p(0.5):  # floor standing mixer
            fx = tx + np.sign(tx) * 0.12
            m.cyl((fx, 0, 0), (fx, 0, zr + 0.25), 0.02, n=8)
            m.tube([(fx, 0, zr + 0.25), (fx - np.sign(tx) * 0.15, 0, zr + 0.3), (fx - np.sign(tx) * 0.2, 0, zr + 0.2)], 0.015, n=6)
        m.cyl((-tx * 0.75, 0, zr - depth - 0.005), (-tx * 0.75, 0, zr - depth + 0.003), 0.03, n=12)  # drain
        return
    if v == "built_in":
        Lo, Wo = L + r.u(0.0, 0.15), W + r.u(0.0, 0.15)
        n_in = r.u(3, 8)
        outer = lambda f: _superellipse(Lo / 2 * f, Wo / 2 * f, 30, K)  # noqa: E731
        inner = lambda f: _superellipse((Lo / 2 - wall * 1.5) * f, (Wo / 2 - wall * 1.5) * f, n_in, K)  # noqa: E731
        kick = r.p(0.5)
        rings = _tub_rings(outer, inner, K, [("o", 0.0 if not kick else 0.08, 0.97 if kick else 1.0), ("o", H, 1.0),
                                             ("i", H, 1.0), ("i", H - 0.05, 0.97), ("i", H - depth, 0.8)])
        m.loft(rings, cap0=True, cap1=True)
        if kick:
            m.loft([np.c_[outer(0.95), np.zeros(K)], np.c_[outer(0.95), np.full(K, 0.09)]], cap0=True, cap1=True)
        side = r.sign()
        tx = side * (Lo / 2 - wall * 0.75)
        m.cyl((tx, 0, H), (tx, 0, H + 0.12), 0.018, n=8)
        m.tube([(tx, 0, H + 0.12), (tx - side * 0.12, 0, H + 0.13)], 0.014, n=6)
        if r.p(0.5):  # headrest bump at the other end
            m.sphere((-tx * 0.85, 0, H - 0.05), (0.08, 0.2, 0.06))
        if r.p(0.5):  # shower screen on one side
            m.box((tx - side * 0.4, Wo / 2 - 0.03, H + 0.7), (0.8, 0.015, 1.4))
        m.cyl((tx * 0.8, 0, H - depth - 0.005), (tx * 0.8, 0, H - depth + 0.003), 0.03, n=12)
        return
    # corner tub: square back corner, rounded front, oval basin along the diagonal
    Sx = r.u(1.2, 1.7)
    Sy = Sx * r.u(0.75, 1.0)
    mS = min(Sx, Sy)
    w = r.u(0.35, 0.65) * mS
    cxy = np.array([Sx - w, Sy - w])
    arc = [cxy + w * np.array([math.cos(t), math.sin(t)]) for t in np.linspace(0, math.pi / 2, 7)]
    poly = np.array([(0, 0), (Sx, 0)] + arc + [(0, Sy)])
    cen = np.array([Sx * 0.45, Sy * 0.45])
    outer_ring = _star_resample(poly, K, cen)
    ea, eb = mS * r.u(0.34, 0.42), mS * r.u(0.22, 0.3)
    rot = math.atan2(Sy, Sx)
    t = 2 * np.pi * np.arange(K) / K
    ang = t - rot  # ellipse along the diagonal, sampled on the same rays as the outline
    rad = 1.0 / np.sqrt((np.cos(ang) / ea) ** 2 + (np.sin(ang) / eb) ** 2)
    inner_ring = cen + np.c_[rad * np.cos(t), rad * np.sin(t)]
    plinth = r.p(0.4)
    z0 = 0.08 if plinth else 0.0
    rings = [np.c_[cen + (outer_ring - cen) * (0.97 if plinth else 1.0), np.full(K, z0)], np.c_[outer_ring, np.full(K, H)],
             np.c_[inner_ring, np.full(K, H)], np.c_[cen + (inner_ring - cen) * 0.95, np.full(K, H - 0.08)],
             np.c_[cen + (inner_ring - cen) * r.u(0.6, 0.8), np.full(K, H - depth)]]
    m.loft(rings, cap0=True, cap1=True)
    if plinth:
        m.loft([np.c_[cen + (outer_ring - cen) * 0.94, np.zeros(K)], np.c_[cen + (outer_ring - cen) * 0.94, np.full(K, z0 + 0.01)]],
               cap0=True, cap1=True)
    tp = r.u(0.1, 0.2)
    m.cyl((mS * tp, mS * tp, H), (mS * tp, mS * tp, H + 0.12), 0.02, n=8)
    m.tube([(mS * tp, mS * tp, H + 0.12), (mS * (tp + 0.1), mS * (tp + 0.1), H + 0.14)], 0.014, n=6)
    for s_ in ((0.5, 0.1), (0.1, 0.5)):
        m.cyl((Sx * s_[0], Sy * s_[1], H), (Sx * s_[0], Sy * s_[1], H + 0.04), 0.02, n=8)
    if r.p(0.5):  # whirlpool jets in the basin wall
        for j in range(r.i(4, 8)):
            k = int(j * K / 8) % K
            p = cen + (inner_ring[k] - cen) * 0.88
            m.cyl((p[0], p[1], H - depth * 0.55), (p[0], p[1], H - depth * 0.55 + 0.015), 0.02, n=8)
    if r.p(0.4):  # head pillow in the corner end of the basin
        p = cen - (cen - 0) * 0.0 + np.array([math.cos(rot + math.pi), math.sin(rot + math.pi)]) * ea * 0.8
        m.sphere((p[0], p[1], H - 0.06), (0.12, 0.2, 0.05), rz(rot + math.pi / 2))


def _vessel(m, outer, wall, bottom, n=24, mod=None, sx=1.0, sy=1.0):
    """Open-topped vessel: outer profile [(r, z)...] from the bottom centre up to the rim, then
    the inside back down to the inner bottom at height ``bottom``."""
    outer = [tuple(p) for p in outer]
    rim_r, rim_z = outer[-1]
    inner = []
    for (rr, z) in reversed(outer[1:]):
        if z <= bottom:
            break
        inner.append((max(rr - wall, 0.002), z))
    prof = [(0.0, outer[0][1])] + outer + [(rim_r - wall * 0.5, rim_z + wall * 0.3)] + inner + \
        [(max(outer[1][0] - wall * 1.2, 0.002), bottom), (0.0, bottom)]
    m.lathe(prof, n=n, mod=mod, sx=sx, sy=sy)


def _loop_handle(m, x0, z_top, z_bot, reach, r_h, ear=0.3, n_pts=9, y=0.0, scale=(1.0, 1.0)):
    """Mug/cup handle in the x-z plane from (x0, z_top) out by ``reach`` to (x0, z_bot)."""
    t = np.linspace(0, math.pi, n_pts)
    zm = (z_top + z_bot) / 2 + ear * (z_top - z_bot) * 0.3
    hz = (z_top - z_bot) / 2
    xs = x0 + reach * np.sin(t) * (1 + ear * 0.4 * np.cos(t))
    zs = zm + hz * np.cos(t) * (1 + 0.3 * ear * np.sin(t))
    zs[0], zs[-1] = z_top, z_bot
    m.tube(np.c_[xs, np.full(n_pts, y), zs], r_h, n=8, scale=scale)


def _saucer(m, r, rs, z=0.0):
    m.lathe([(0, z), (rs * 0.45, z), (rs * 0.5, z + 0.006), (rs * 0.55, z + 0.004), (rs * 0.95, z + 0.016),
             (rs, z + 0.02), (rs * 0.96, z + 0.022), (rs * 0.55, z + 0.01), (0, z + 0.01)], n=28)
    return z + 0.01


def _cup(r, v, m):
    if v == "paper":
        h, rt = r.u(0.09, 0.16), r.u(0.035, 0.05)
        rb = rt * r.u(0.65, 0.8)
        _vessel(m, [(rb, 0.0), (rb * 1.02, 0.01), (rt, h)], 0.002, 0.008, n=24)
        m.torus((0, 0, h), rt, 0.003, n_major=24, n_minor=4)
        if r.p(0.5):  # takeaway lid
            m.lathe([(rt * 1.04, h - 0.004), (rt * 1.05, h + 0.008), (rt * 0.9, h + 0.012), (rt * 0.85, h + 0.02), (0, h + 0.021)], n=24)
            m.box((rt * 0.55, 0, h + 0.022), (0.012, 0.006, 0.004))
        if r.p(0.4):  # sleeve band
            z0 = h * 0.3
            f0 = rb + (rt - rb) * 0.3
            f1 = rb + (rt - rb) * 0.72
            m.lathe([(f0 + 0.002, z0), (f1 + 0.002, h * 0.72)], n=24, caps=False)
        return
    if v == "stemmed":
        fr = r.u(0.03, 0.045)
        sh = r.u(0.04, 0.1)
        bh = r.u(0.06, 0.12)
        br = r.u(0.03, 0.05)
        bowl = [(0.004, sh), (br * 0.6, sh + bh * 0.1), (br, sh + bh * 0.45), (br * r.u(0.7, 1.0), sh + bh)]
        m.lathe([(0, 0), (fr, 0), (fr * 0.9, 0.003), (0.004, 0.01), (0.004, sh), (0, sh)], n=20)
        _vessel(m, bowl, 0.002, sh + bh * 0.06, n=20)
        return
    if v == "tumbler":
        h, rt = r.u(0.08, 0.15), r.u(0.03, 0.045)
        rb = rt * r.u(0.75, 1.0)
        base = r.u(0.008, 0.025)
        faceted = r.p(0.35)
        mod = 1 + 0.03 * np.cos(np.arange(24) * math.pi) if faceted else None
        _vessel(m, [(rb, 0.0), (rb, base), (rt, h)], 0.003, base, n=24, mod=mod)
        return
    # teacup / espresso: bowl-shaped, foot ring, handle, maybe a saucer
    espresso = v == "espresso"
    rt = r.u(0.03, 0.038) if espresso else r.u(0.04, 0.055)
    h = r.u(0.05, 0.065) if espresso else r.u(0.05, 0.08)
    rb = rt * (r.u(0.6, 0.8) if espresso else r.u(0.4, 0.6))
    z0 = 0.0
    if r.p(0.85 if espresso else 0.6):
        z0 = _saucer(m, r, rt * r.u(1.7, 2.2))
    curve = r.u(0.3, 0.7)
    pts = [(rb, z0), (rb * 0.95, z0 + 0.006), (rb * 1.05, z0 + 0.008)]
    for f in np.linspace(0.15, 1, 5):
        pts.append((rb + (rt - rb) * f ** curve, z0 + 0.008 + (h - 0.008) * f))
    _vessel(m, pts, 0.003 if not espresso else 0.005, z0 + 0.012, n=24)
    reach = rt * r.u(0.35, 0.6)
    _loop_handle(m, rt * 0.92, z0 + h * 0.85, z0 + h * 0.35, reach, 0.004, ear=r.u(0.2, 0.8), scale=(1.0, 1.6))


def _mug(r, v, m):
    rr = r.u(0.036, 0.05)
    h = r.u(0.08, 0.12)
    wall = r.u(0.004, 0.007)
    base = r.u(0.006, 0.015)
    handle = True
    if v == "classic":
        prof = [(rr * 0.96, 0), (rr, 0.005), (rr, h)]
    elif v == "barrel":
        prof = [(rr * 0.8, 0)] + [(rr * (0.82 + 0.18 * math.sin(math.pi * f)), h * f) for f in np.linspace(0.1, 1, 7)]
    elif v == "tapered":
        f = r.pick([r.u(0.7, 0.85), r.u(1.12, 1.25)])
        prof = [(rr * f, 0), (rr, h)]
    elif v == "stein":
        h = r.u(0.14, 0.2)
        prof = [(rr * 1.15, 0), (rr * 1.12, 0.012), (rr * 0.97, 0.02), (rr * 0.95, h * 0.5), (rr * 0.9, h)]
        base = 0.02
    elif v == "travel":
        h = r.u(0.15, 0.2)
        rr = r.u(0.035, 0.045)
        prof = [(rr * 0.75, 0), (rr * 0.78, h * 0.4), (rr, h)]
        handle = r.p(0.4)
    else:  # camp enamel mug: wide and low with a rolled rim
        h = r.u(0.06, 0.09)
        rr = r.u(0.045, 0.06)
        prof = [(rr * 0.95, 0), (rr, 0.006), (rr, h)]
        wall = 0.002
    _vessel(m, prof, wall, base, n=24)
    top_r, top_z = prof[-1]
    if v == "camp":
        m.torus((0, 0, top_z), top_r, 0.003, n_major=24, n_minor=4)
    if v == "stein":  # hinged lid with thumb lever
        lr = top_r * 1.05
        m.lathe([(lr, top_z), (lr, top_z + 0.008), (lr * 0.6, top_z + 0.02), (lr * 0.3, top_z + 0.03), (0, top_z + 0.032)], n=20)
        m.box((top_r + 0.01, 0, top_z + 0.02), (0.02, 0.012, 0.02))
        m.sphere((0, 0, top_z + 0.04), 0.008)
    if v == "travel":  # lid
        m.lathe([(top_r * 1.03, top_z - 0.01), (top_r * 1.05, top_z + 0.01), (top_r * 0.95, top_z + 0.025), (0, top_z + 0.026)], n=24)
        m.box((top_r * 0.6, 0, top_z + 0.03), (0.015, 0.01, 0.008))
    if handle:
        zt = top_z * r.u(0.78, 0.9)
        zb = top_z * r.u(0.18, 0.4) if v != "stein" else top_z * 0.2
        rad_at = lambda z: _interp(z, [(p[1], p[0]) for p in prof])  # noqa: E731
        reach = r.u(0.022, 0.04)
        shape = r.pick(["c", "d", "ear"])
        ear = {"c": 0.0, "d": 0.15, "ear": 0.7}[shape]
        x0 = min(rad_at(zt), rad_at(zb)) - 0.002
        _loop_handle(m, x0, zt, zb, reach, r.u(0.004, 0.007), ear=ear, scale=(1.0, r.u(1.0, 1.8)))


def _bottle_profile(body_r, body_h, shoulder_h, neck_r, neck_h, shoulder="round", punt=0.0, base_round=0.005):
    if punt > 0:
        prof = [(0.0, punt), (body_r * 0.4, punt * 0.6), (body_r * 0.8, 0.002)]
    else:
        prof = [(0.0, 0.0)]
    prof += [(body_r - base_round, 0.0), (body_r, base_round), (body_r, body_h)]
    for f in np.linspace(0, 1, 6)[1:]:
        if shoulder == "round":
            rr = neck_r + (body_r - neck_r) * math.cos(f * math.pi / 2)
            z = body_h + shoulder_h * math.sin(f * math.pi / 2)
        elif shoulder == "sharp":
            rr = neck_r + (body_r - neck_r) * (1 - f**0.5)
            z = body_h + shoulder_h * f**0.6
        else:  # long slope (burgundy)
            rr = neck_r + (body_r - neck_r) * (1 - math.sin(f * math.pi / 2)) ** 1.3
            z = body_h + shoulder_h * f
        prof.append((rr, z))
    top = body_h + shoulder_h + neck_h
    prof += [(neck_r, top)]
    return prof, top


def _bottle(r, v, m):
    if v in ("wine", "beer", "water"):
        if v == "wine":
            br, bh = r.u(0.036, 0.045), r.u(0.17, 0.22)
            sh = r.pick(["sharp", "long"])
            shh = r.u(0.03, 0.05) if sh == "sharp" else r.u(0.07, 0.1)
            nr, nh = r.u(0.0125, 0.015), r.u(0.07, 0.1)
            punt = r.u(0.015, 0.035)
        elif v == "beer":
            br, bh = r.u(0.028, 0.034), r.u(0.1, 0.14)
            sh, shh = r.pick(["round", "long"]), r.u(0.03, 0.06)
            nr, nh = r.u(0.011, 0.013), r.u(0.05, 0.08)
            punt = 0.005
        else:
            br, bh = r.u(0.03, 0.042), r.u(0.14, 0.24)
            sh, shh = "round", r.u(0.03, 0.06)
            nr, nh = r.u(0.012, 0.016), r.u(0.012, 0.02)
            punt = 0.0
        prof, top = _bottle_profile(br, bh, shh, nr, nh, sh, punt)
        if v == "water" and r.p(0.6):  # ribs
            nrib = r.i(3, 7)
            zs = np.linspace(bh * 0.3, bh * 0.92, 2 * nrib + 1)
            i = next(k for k, p in enumerate(prof) if p[1] >= bh * 0.3)
            prof = prof[:i] + [(br * (0.94 if k % 2 else 1.0), z) for k, z in enumerate(zs)] + prof[i:]
        m.lathe(prof, n=20, caps=False)
        if v == "wine":
            m.cyl((0, 0, top - 0.04), (0, 0, top + 0.002), nr * 1.08, n=16)  # capsule
            m.torus((0, 0, top - 0.003), nr, 0.003, n_major=16, n_minor=4)
            if r.p(0.5):  # label
                m.lathe([(br + 0.001, bh * 0.3), (br + 0.001, bh * 0.8)], n=20, caps=False)
        elif v == "beer":
            m.cyl((0, 0, top - 0.004), (0, 0, top + 0.006), nr * 1.15, n=16)
        else:
            ch = r.u(0.015, 0.025)
            m.cyl((0, 0, top - 0.008), (0, 0, top + ch), nr * 1.25, n=16)
            if r.p(0.3):  # sport cap
                m.cyl((0, 0, top + ch), (0, 0, top + ch + 0.012), nr * 0.6, n=12)
            m.cyl((0, 0, top - 0.01), (0, 0, top - 0.008), nr * 1.6, n=16)
        return
    if v == "jug":
        br, bh = r.u(0.06, 0.11), r.u(0.15, 0.28)
        nr = r.u(0.015, 0.025)
        prof, top = _bottle_profile(br, bh, r.u(0.04, 0.08), nr, r.u(0.02, 0.05), "round")
        square = r.p(0.4)
        mod = None
        if square:
            t = 2 * np.pi * np.arange(20) / 20
            c, s = np.cos(t), np.sin(t)
            mod = 1.0 / np.maximum(np.abs(c), np.abs(s)) ** 0.8
        m.lathe(prof, n=20, mod=mod, caps=True)
        m.cyl((0, 0, top - 0.005), (0, 0, top + 0.02), nr * 1.2, n=16)
        _loop_handle(m, br * 0.5, top - 0.03, bh * 0.65, br * 0.6, 0.012, ear=0.3)
        return
    if v == "erlenmeyer":
        br = r.u(0.04, 0.07)
        h = r.u(0.1, 0.18)
        nr = r.u(0.012, 0.02)
        nh = r.u(0.03, 0.05)
        prof = [(0, 0.003), (br * 0.9, 0.0), (br, 0.006), (nr, h), (nr, h + nh), (nr * 1.2, h + nh + 0.004)]
        _vessel(m, prof, 0.002, 0.003, n=24)
        if r.p(0.6):  # stopper
            m.cyl((0, 0, h + nh - 0.01), (0, 0, h + nh + 0.015), nr * 0.9, nr * 1.1, n=12)
        if r.p(0.5):  # liquid inside
            lz = h * r.u(0.2, 0.5)
            m.cyl((0, 0, 0.004), (0, 0, lz), br * 0.93 + (nr - br) * lz / h, n=24)
        return
    # hip flask: flattened, cap on top
    br, bh = r.u(0.05, 0.07), r.u(0.1, 0.15)
    nr = r.u(0.01, 0.014)
    prof, top = _bottle_profile(br, bh, r.u(0.015, 0.03), nr, 0.015, "sharp", base_round=0.01)
    m.lathe(prof, n=24, sy=r.u(0.3, 0.45), caps=True)
    m.cyl((0, 0, top - 0.005), (0, 0, top + 0.015), nr * 1.3, n=12)
    m.box((0.0, 0, top + 0.016), (nr * 1.8, nr * 0.8, 0.004))


# ============================================================================ natural shapes


def _leaf(m, base, direction, length, width, droop=0.3):
    """A thin curved leaf from ``base`` along ``direction`` (drooping under gravity)."""
    d = _unit(direction)
    side = _unit(np.cross(d, [0, 0, 1])) if abs(d[2]) < 0.95 else np.array([1.0, 0, 0])
    t = np.linspace(0, 1, 6)
    spine = np.asarray(base) + np.outer(t * length, d) + np.outer(-droop * length * t**2, [0, 0, 1])
    w = width / 2 * np.sin(np.pi * np.clip(t, 0.05, 0.95)) ** 0.8
    th = np.full_like(w, 0.08 * width)  # a leaf is thin but not a zero-area sheet edge-on
    up = np.array([0.0, 0.0, 1.0])
    rings = np.stack([spine - np.outer(w, side), spine + np.outer(th, up), spine + np.outer(w, side),
                      spine - np.outer(th * 0.5, up)], 1)
    m.loft(rings, cap0=True, cap1=True)


def _stem(m, r, top, length, radius, bend=0.3):
    top = np.asarray(top, float)
    a = r.u(0, 2 * math.pi)
    d = np.array([math.cos(a), math.sin(a), 0]) * bend
    path = [top - [0, 0, length * 0.2], top + [0, 0, length * 0.4] + d * length * 0.2, top + [0, 0, length] + d * length]
    m.tube(path, np.array([radius * 1.3, radius, radius * 0.9]), n=6)
    return np.asarray(path[-1])


def _fruit(r, v, m):
    if v in ("apple", "orange", "pear"):
        if v == "apple":
            R = r.u(0.035, 0.05)
            k = r.u(0.85, 1.0)  # height/width
            ts = np.linspace(0, math.pi, 12)
            prof = np.c_[R * np.sin(ts) * (1 + 0.12 * (-np.cos(ts))), R * k * (1 - np.cos(ts))]
            prof[0, 1] += R * 0.15
            prof[-1, 1] -= R * 0.2
            prof[1, 1] -= R * 0.02
            lobes = 1 + 0.03 * np.cos(5 * 2 * np.pi * np.arange(20) / 20)
            m.lathe(prof, n=20, mod=lobes)
            top = (0, 0, prof[-1, 1])
            _stem(m, r, top, R * r.u(0.4, 0.7), R * 0.06)
            if r.p(0.6):
                a = r.u(0, 2 * math.pi)
                _leaf(m, np.asarray(top) + [0, 0, R * 0.3], (math.cos(a), math.sin(a), 0.3), R * r.u(0.8, 1.3), R * 0.6)
            return
        if v == "orange":
            R = r.u(0.035, 0.05)
            ts = np.linspace(0, math.pi, 12)
            k = r.u(0.85, 0.97)
            rad = R * np.sin(ts)
            z = R * k * (1 - np.cos(ts))
            # flattened resting patch at the bottom and a slightly fuller top
            rad = rad * (1 + 0.05 * (1 - np.cos(ts)) / 2)
            prof = np.c_[rad, z]
            prof[1, 1] = prof[0, 1] + R * 0.005
            prof[1, 0] *= 1.1
            prof[-1, 1] -= R * 0.06
            m.lathe(prof, n=20)
            zt = prof[-1, 1]
            for j in range(5):  # calyx
                a = 2 * math.pi * j / 5
                m.box((R * 0.08 * math.cos(a), R * 0.08 * math.sin(a), zt + 0.001), (R * 0.16, R * 0.05, R * 0.03), rz(a))
            m.cyl((0, 0, zt - 0.002), (0, 0, zt + R * r.u(0.15, 0.4)), R * 0.05, n=6)
            if r.p(0.7):
                for j in range(r.i(1, 2)):
                    a = r.u(0, 2 * math.pi)
                    _leaf(m, (0, 0, zt + R * 0.15), (math.cos(a), math.sin(a), 0.35), R * r.u(1.0, 1.6), R * 0.6)
            return
        # pear
        R = r.u(0.03, 0.045)
        Hh = R * r.u(2.4, 3.0)
        zs = np.linspace(0, 1, 12)
        neck = r.u(0.3, 0.45)
        rad = R * (np.sin(np.pi * np.clip(zs * 1.0, 0, 1)) ** 0.5 * (1 - 0.5 * np.clip((zs - 0.3) / 0.7, 0, 1) ** 0.8))
        rad = R * np.where(zs < 0.45, np.sin(np.pi / 2 * np.clip(zs / 0.45, 0, 1)) ** 0.6,
                           1 - (1 - neck) * np.sin(np.pi / 2 * np.clip((zs - 0.45) / 0.55, 0, 1)) ** 1.2)
        rad[-1] = R * neck * 0.5
        rad[0] = 0
        prof = np.c_[rad, zs * Hh]
        prof = np.r_[prof, [[0, Hh * 1.01]]]
        m.lathe(prof, n=20)
        m.V[-1][:, 0] += R * r.u(0.0, 0.25) * (m.V[-1][:, 2] / Hh) ** 2  # lean the neck
        _stem(m, r, (m.V[-1][-1, 0], 0, Hh), R * r.u(0.5, 0.8), R * 0.07)
        if r.p(0.4):
            a = r.u(0, 6.3)
            _leaf(m, (m.V[-1][-1, 0], 0, Hh + R * 0.2), (math.cos(a), math.sin(a), 0.2), R * 1.2, R * 0.6)
        return
    if v == "banana":
        n_b = r.pick([1, 1, 2, 3, 4, 5])
        Lb = r.u(0.15, 0.22)
        rb = r.u(0.016, 0.022)
        curv = r.u(0.5, 0.9)
        spread = r.u(0.25, 0.45)
        crown = np.array([-Lb * 0.5, 0, rb * 2.0])
        for j in range(n_b):
            a = (j - (n_b - 1) / 2) * spread
            t = np.linspace(0, 1, 12)
            # an arc lying on its side: the middle rests on the table, the ends curve upwards
            x = Lb * (t - 0.5)
            z = rb + curv * Lb * (t - 0.5) ** 2 * 0.9
            y = np.zeros_like(t)
            pts = np.c_[x, y, z]
            pts[:, 2] += 0.004 * abs(j - (n_b - 1) / 2) * 6
            pts = (pts - crown) @ rz(a).T + crown
            rad = rb * np.clip(np.sin(np.pi * np.clip(t * 0.9 + 0.05, 0, 1)) ** 0.5, 0.25, 1)
            m.tube(pts, rad, n=5)
            m.tube([pts[0], pts[0] + (pts[0] - pts[1]) * 0.8], [rb * 0.3, rb * 0.25], n=5)  # stalk
            m.sphere(pts[-1] + (pts[-1] - pts[-2]) * 0.3, rb * 0.25)
        if n_b > 1:
            m.sphere(crown + [-Lb * 0.08, 0, rb * 0.2 + Lb * 0.12], (rb * 1.0, rb * 1.4, rb * 0.9))
        return
    if v == "grapes":  # a bunch lying on the table, main stalk curving up at one end
        n = r.i(12, 40)
        gr = r.u(0.008, 0.012)
        Lb = gr * r.u(10, 16)
        # settled in layers: a wide bottom layer on the table, narrower layers on top
        placed, z_top, x_end = 0, gr, 0.0
        for layer in range(4):
            z = gr * (1.0 + 1.55 * layer)
            shrink = 1 - 0.3 * layer
            for x in np.arange(0, Lb * (1 - 0.2 * layer), gr * 1.8):
                t = x / Lb
                wid = (Lb * 0.3 * (1 - t) ** 0.7 + gr) * shrink
                for y in np.arange(-wid, wid + 1e-9, gr * 1.8):
                    if placed >= n or r.p(0.15 * layer):
                        continue
                    jit = np.array([r.u(-0.3, 0.3) * gr, r.u(-0.3, 0.3) * gr, 0])
                    m.sphere(np.array([x + gr * 0.9 * (layer % 2), y, z]) + jit, (gr, gr, gr * r.u(1.0, 1.15)), sub=1)
                    placed += 1
                    z_top, x_end = z, max(x_end, x)
        zt = z_top  # the stalk rests on the top layer
        m.tube([(-gr * 3, 0, zt + gr), (x_end * 0.4, 0, zt + gr * 0.5), (x_end * 0.85, 0, zt)], gr * 0.15, n=5)
        m.tube([(-gr * 3, 0, zt + gr), (-gr * 3.8, 0, zt + gr * 2.2), (-gr * 4, 0, zt + gr * 3)], gr * 0.22, n=5)
        if r.p(0.5):
            _leaf(m, (-gr * 3.8, 0, zt + gr * 2.2), (0.3, 1, 0.25), Lb * 0.6, Lb * 0.5)
        return
    # pineapple: scaly ellipsoid body and a crown of leaves on top
    R = r.u(0.06, 0.08)
    H = R * r.u(2.2, 2.8)
    zs = np.linspace(0, 1, 12)
    rad = R * np.sin(np.pi * (0.15 + 0.7 * zs)) ** 0.6 * (1 - 0.1 * zs)
    prof = np.r_[[[0, 0]], np.c_[rad, zs * H], [[0, H]]]
    m.lathe(prof, n=16, mod=1 + 0.04 * np.cos(8 * 2 * np.pi * np.arange(16) / 16))
    nl = r.i(7, 14)
    for j in range(nl):
        a = 2 * math.pi * j / nl + r.u(-0.2, 0.2)
        el = math.radians(r.u(45, 80))
        d = np.array([math.cos(a) * math.cos(el), math.sin(a) * math.cos(el), math.sin(el)])
        _leaf(m, (0, 0, H * 0.97), d, R * r.u(1.2, 2.2), R * 0.35, droop=0.15)


def _dog(r, v, m, breed):
    table = {  # body length, chest depth, body width, leg length, leg radius, head size, snout, ears, tail
        "dachshund": (0.5, 0.18, 0.16, 0.12, 0.025, 0.1, 0.7, "floppy", "straight"),
        "greyhound": (0.7, 0.3, 0.18, 0.5, 0.025, 0.11, 0.9, "rose", "down"),
        "bulldog": (0.48, 0.3, 0.3, 0.2, 0.045, 0.15, 0.15, "rose", "stub"),
        "shepherd": (0.75, 0.3, 0.24, 0.38, 0.035, 0.13, 0.7, "erect", "down"),
        "terrier": (0.38, 0.18, 0.15, 0.2, 0.025, 0.09, 0.5, r.pick(["erect", "floppy"]), "up"),
        "retriever": (0.7, 0.3, 0.26, 0.36, 0.038, 0.13, 0.6, "floppy", "straight"),
        "spitz": (0.58, 0.26, 0.24, 0.3, 0.033, 0.12, 0.45, "erect", "curl"),
    }[breed]
    bl, cd, bw, ll, lr, hs, snout, ears, tail = table
    s = r.u(0.8, 1.2)
    bl, cd, bw, ll, lr, hs = (x * s * r.u(0.9, 1.1) for x in (bl, cd, bw, ll, lr, hs))
    snout *= r.u(0.85, 1.15)
    rump_d = cd * r.u(0.65, 0.8)
    # torso in its own frame: x from rump (0) to chest (bl), top line at z=0
    ts = np.linspace(0, 1, 9)
    depth = rump_d + (cd - rump_d) * np.clip((ts - 0.3) / 0.5, 0, 1) ** 1.2
    depth[0] *= 0.75
    depth[-1] *= 0.7
    wid = bw * (0.75 + 0.25 * np.sin(np.pi * ts) ** 0.5)
    wid[0] *= 0.7
    wid[-1] *= 0.6
    cs, sn = _circle(12, math.pi / 2)
    body_rings = [np.c_[np.full(12, bl * t - 0.02 * (t == 0)), w / 2 * cs, -d / 2 + d / 2 * sn]
                  for t, d, w in zip(ts, depth, wid)]
    hip_b = np.array([bl * 0.1, 0, -rump_d * 0.45])
    sh_b = np.array([bl * 0.85, 0, -cd * 0.45])
    pitch = 0.0
    if v == "standing":
        top_z = ll + cd * 0.9
        hip_w = np.array([0, 0, top_z]) + hip_b
    elif v == "sitting":
        pitch = math.radians(r.u(35, 50))
        hip_w = np.array([0, 0, rump_d * 0.45])
    else:  # lying: belly on the ground
        top_z = cd * 0.95
        hip_w = np.array([0, 0, top_z]) + hip_b
    Rb = ry(-pitch)

    def w(p):  # body frame -> world
        return (np.asarray(p, float) - hip_b) @ Rb.T + hip_w

    m.loft([w(rg) for rg in body_rings], cap0=True, cap1=True)
    m.sphere(w([bl * 0.88, 0, -cd * 0.5]), (cd * 0.45, bw * 0.45, cd * 0.5), Rb)  # chest
    m.sphere(w([bl * 0.1, 0, -rump_d * 0.5]), (rump_d * 0.55, bw * 0.42, rump_d * 0.5), Rb)  # haunch
    # legs
    pr = lr * 1.3
    for side in (-1, 1):
        y = side * bw * 0.3
        sh = w(sh_b + [0, y, 0])
        hp = w(hip_b + [0, y, 0])
        if v == "standing":
            fpaw = np.array([sh[0] + r.u(-0.02, 0.04), y, pr * 0.6])
            m.tube([sh, (sh + fpaw) / 2 + [-0.02, 0, 0], fpaw + [0, 0, ll * 0.15], fpaw], [lr * 1.5, lr, lr * 0.85, lr * 0.8], n=8)
            hpaw = np.array([hp[0] - r.u(0.0, 0.06) * s, y, pr * 0.6])
            knee = hp + [ll * 0.25, 0, -(hp[2] - pr) * 0.4]
            hock = np.array([hpaw[0] - ll * 0.15, y, ll * 0.3])
            m.tube([hp, knee, hock, hpaw], [lr * 2.0, lr * 1.3, lr * 0.85, lr * 0.8], n=8)
        elif v == "sitting":
            fpaw = np.array([sh[0] + r.u(0.0, 0.04), y * 0.8, pr * 0.6])
            m.tube([sh, (sh + fpaw) / 2, fpaw], [lr * 1.5, lr, lr * 0.85], n=8)
            knee = np.array([hp[0] + ll * 0.6, side * bw * 0.45, lr * 2])
            hock = np.array([hp[0] - ll * 0.05, side * bw * 0.42, lr * 1.2])
            hpaw = np.array([hp[0] + ll * 0.35, side * bw * 0.38, pr * 0.6])
            m.tube([hp, knee, hock, hpaw], [lr * 2.4, lr * 1.6, lr * 0.9, lr * 0.8], n=8)
        else:
            elbow = np.array([sh[0] + 0.02, y * 1.1, lr])
            fpaw = elbow + [ll * 0.7, 0, 0]
            m.tube([sh, elbow, fpaw], [lr * 1.5, lr * 1.1, lr * 0.85], n=8)
            knee = np.array([hp[0] + ll * 0.5, side * bw * 0.5, lr * 1.6])
            hpaw = np.array([hp[0] + ll * 0.2, side * bw * 0.55, lr])
            m.tube([hp, knee, np.array([hp[0] - 0.02, side * bw * 0.5, lr]), hpaw], [lr * 2.2, lr * 1.5, lr, lr * 0.8], n=8)
        m.sphere(fpaw + [lr * 0.5, 0, -pr * 0.2], (pr * 1.3, pr * 0.9, pr * 0.6))
        m.sphere(hpaw + [lr * 0.5, 0, -pr * 0.2], (pr * 1.3, pr * 0.9, pr * 0.6))
    # neck and head (head kept level in the world)
    nb = w([bl * 0.95, 0, -cd * 0.25])
    na = math.radians(r.u(35, 65)) if v != "sitting" else math.radians(r.u(65, 85))
    nl = hs * r.u(1.0, 1.6) * (0.6 if breed == "bulldog" else 1.0)
    hc = nb + nl * np.array([math.cos(na), 0, math.sin(na)])
    m.tube([nb, hc], [cd * 0.3, hs * 0.55], n=10)
    yaw = r.u(-0.4, 0.4)
    Rh = rz(yaw) @ ry(r.u(-0.1, 0.2))
    m.sphere(hc, (hs * 0.65, hs * 0.5, hs * 0.55), Rh)
    sl = hs * snout * 0.9
    sb = hc + Rh @ [hs * 0.45, 0, -hs * 0.12]
    se = sb + Rh @ [sl + hs * 0.15, 0, -hs * 0.08]
    m.cyl(sb, se, hs * 0.32, hs * 0.24, n=10)
    m.sphere(se, hs * 0.14)
    if r.p(0.6):  # eyes
        for side in (-1, 1):
            m.sphere(hc + Rh @ [hs * 0.5, side * hs * 0.22, hs * 0.15], hs * 0.07)
    if r.p(0.15):  # panting tongue
        m.box(se + Rh @ [-hs * 0.15, 0, -hs * 0.3], (hs * 0.25, hs * 0.12, hs * 0.03), Rh @ ry(0.5))
    if r.p(0.35):  # collar round the neck
        mid = nb + 0.45 * (hc - nb)
        m.torus(mid, cd * 0.3 + (hs * 0.55 - cd * 0.3) * 0.45, hs * 0.05, axis=hc - nb, n_major=16, n_minor=4)
    for side in (-1, 1):
        eb = hc + Rh @ [-hs * 0.1, side * hs * 0.32, hs * 0.35]
        if ears == "erect":
            m.cyl(eb, eb + Rh @ [0, side * hs * 0.15, hs * 0.6], hs * 0.16, 0.0, n=6, scale=(1.0, 0.45))
        elif ears == "floppy":
            m.sphere(eb + Rh @ [0, side * hs * 0.12, -hs * 0.35], (hs * 0.22, hs * 0.06, hs * 0.42), Rh @ rx(side * 0.2))
        else:
            m.sphere(eb + Rh @ [-hs * 0.05, side * hs * 0.1, 0], (hs * 0.18, hs * 0.06, hs * 0.14), Rh @ rx(side * 0.9))
    # tail
    tb = w([-0.02, 0, -rump_d * 0.2])
    tl = bl * r.u(0.4, 0.6)
    if tail == "stub":
        path = [tb, tb + [-tl * 0.15, 0, tl * 0.02]]
    elif tail == "curl":
        path = [tb, tb + [-tl * 0.2, 0, tl * 0.3], tb + [0, 0, tl * 0.5], tb + [tl * 0.25, r.sign() * 0.03, tl * 0.35]]
    elif tail == "up":
        path = [tb, tb + [-tl * 0.1, 0, tl * 0.3], tb + [-tl * 0.12, 0, tl * 0.6]]
    elif tail == "down":
        path = [tb, tb + [-tl * 0.3, 0, -tl * 0.3], tb + [-tl * 0.4, 0, -tl * 0.7], tb + [-tl * 0.3, 0, -tl * 0.95]]
    else:
        path = [tb, tb + [-tl * 0.5, 0, tl * 0.1], tb + [-tl, 0, tl * 0.05]]
    path = np.asarray(path)
    if v != "standing":  # tail resting on the ground
        path[:, 2] = np.maximum(path[:, 2], lr * 0.8)
        if v == "lying" or path[-1, 2] <= lr:
            path[1:, 0] = np.minimum(path[1:, 0], tb[0] - 0.02)
    m.tube(path, np.linspace(lr * 0.9, lr * 0.35, len(path)), n=6)


def _person(r, v, m):
    child = r.p(0.15)
    H = r.u(1.0, 1.4) if child else r.u(1.52, 1.95)
    hu = H / (r.u(5.0, 6.0) if child else r.u(7.0, 8.0))
    bf = r.u(0.85, 1.25)  # build
    fem = r.p(0.5)
    z_ankle, z_knee, z_hip = 0.045 * H, 0.28 * H, 0.51 * H
    z_crotch = z_hip - 0.04 * H
    z_sh = H - hu * 1.45
    z_waist = z_hip + (z_sh - z_hip) * 0.32
    z_chest = z_hip + (z_sh - z_hip) * 0.7
    hw = 0.085 * H * bf * (1.08 if fem else 1.0)
    sw = 0.115 * H * (bf * 0.8 + 0.2) * (0.9 if fem else 1.05)
    dep = 0.075 * H * bf
    # torso
    K = 12
    cs, sn = _circle(K)
    secs = [(z_crotch, hw * 0.9, dep * 0.85), (z_hip, hw * 1.0, dep), (z_waist, hw * (0.8 if fem else 0.9), dep * 0.85),
            (z_chest, sw * 0.85, dep * 1.05), (z_sh - 0.02 * H, sw * 0.92, dep * 0.9), (z_sh + 0.015 * H, sw * 0.5, dep * 0.6)]
    m.loft([np.c_[d * cs, w * sn, np.full(K, z)] for z, w, d in secs], cap0=True, cap1=True)
    m.cyl((0, 0, z_sh), (0, 0, H - hu * 0.9), 0.028 * H * bf ** 0.5, n=10)
    hc = np.array([0.01 * H, 0, H - hu * 0.5])
    m.sphere(hc, (hu * 0.42, hu * 0.37, hu * 0.5), sub=2)
    m.sphere(hc + [hu * 0.4, 0, -hu * 0.05], (hu * 0.06, hu * 0.05, hu * 0.1))
    # legs
    lt, ls = z_hip - z_knee, z_knee - z_ankle
    if v == "walking":
        th = math.radians(r.u(12, 25))
        flex = {1: th, -1: -th}
        lead = r.sign()
    else:
        flex = {1: math.radians(r.u(-3, 3)), -1: math.radians(r.u(-3, 3))}
        lead = 1
    ab = math.radians(r.u(0, 6))
    lr = 0.055 * H * bf ** 0.5
    for side in (-1, 1):
        f = flex[side * lead]
        J = np.array([0, side * hw * 0.5, z_hip - 0.02 * H])
        d1 = np.array([math.sin(f), side * math.sin(ab), -math.cos(f)])
        Kn = J + lt * _unit(d1)
        kb = math.radians(r.u(0, 5))  # straight legs: both feet stay on the ground mid-stride
        d2 = np.array([math.sin(f - kb), side * math.sin(ab), -math.cos(f - kb)])
        A = Kn + ls * _unit(d2)
        m.tube([J, Kn, A], [lr, lr * 0.75, lr * 0.5], n=10)
        fl = 0.15 * H
        Rf = ry(-0.5 * f if v == "walking" else 0.0)
        m.sphere(A + Rf @ [fl * 0.3, 0, -0.02 * H], (fl * 0.55, 0.045 * H * 0.7, 0.03 * H), Rf)
    # a dress or skirt
    if fem and r.p(0.4):
        zb = z_knee + r.u(-0.08, 0.12) * H
        m.lathe([(hw * 0.95, z_waist), (hw * 1.1, z_hip), (hw * r.u(1.2, 1.6), zb)], n=16, sx=1.0, sy=1.0, caps=False)
    # arms
    la1, la2 = 0.17 * H, 0.15 * H
    ar = 0.035 * H * bf ** 0.5
    wave_side = r.sign()
    for side in (-1, 1):
        S = np.array([0, side * sw, z_sh - 0.025 * H])
        a_down = math.radians(r.u(4, 14))
        if v in ("standing",) or (v == "waving" and side != wave_side):
            d1 = (0.05, side * math.sin(a_down), -math.cos(a_down))
            d2 = (0.15, side * math.sin(a_down) * 0.5, -1)
        elif v == "walking":
            sw_a = -flex[side * lead] * r.u(1.0, 1.5)
            d1 = (math.sin(sw_a), side * 0.08, -math.cos(sw_a))
            d2 = (math.sin(sw_a) + 0.3, side * 0.05, -math.cos(sw_a))
        elif v == "waving":
            d1 = (0.1, side * 0.8, 0.45)
            d2 = (0.05, side * 0.1, 1.0)
        elif v == "arms_up":
            e = math.radians(r.u(10, 35))
            d1 = (0.05, side * math.sin(e), math.cos(e))
            d2 = (0.05, side * math.sin(e) * 0.7, 1.0)
        elif v == "hands_on_hips":
            d1 = (-0.25, side * 0.75, -0.6)
            E = S + la1 * _unit(d1)
            d2 = tuple(np.array([0.0, side * hw * 1.05, z_waist]) - E)
        elif v == "t_pose":
            e = math.radians(r.u(-10, 10))
            d1 = (0, side * math.cos(e), math.sin(e))
            d2 = d1
        else:  # holding something in front
            d1 = (0.25, side * 0.12, -0.95)
            d2 = (1.0, -side * 0.15, 0.15)
        E = S + la1 * _unit(d1)
        W = E + la2 * _unit(d2)
        m.tube([S, E, W], [ar, ar * 0.8, ar * 0.6], n=8)
        m.sphere(W + _unit(d2) * 0.04 * H, (0.045 * H, 0.025 * H, 0.045 * H) if v != "t_pose" else (0.045 * H, 0.045 * H, 0.02 * H))
    if v == "holding" and r.p(0.6):  # a box carried in front
        m.box((0.35 * H * 0.7, 0, z_waist + 0.03 * H), (0.18 * H, 0.22 * H, 0.12 * H))
    if r.p(0.2):  # hat
        m.cyl(hc + [0, 0, hu * 0.3], hc + [0, 0, hu * 0.32], hu * 0.7, n=16)
        m.cyl(hc + [0, 0, hu * 0.3], hc + [0, 0, hu * 0.7], hu * 0.4, n=16)
    elif r.p(0.5):  # hair
        m.sphere(hc + [-hu * 0.06, 0, hu * 0.08], (hu * 0.44, hu * 0.39, hu * 0.46), sub=1)
        if fem and r.p(0.6):
            m.sphere(hc + [-hu * 0.3, 0, -hu * 0.45], (hu * 0.15, hu * 0.32, hu * 0.5))
    if r.p(0.12) and v not in ("arms_up",):  # backpack
        m.box((-dep - 0.06 * H * 0.5, 0, z_chest - 0.05 * H), (0.1 * H, sw * 1.2, 0.22 * H))


# ============================================================================ public API

_GENERATORS = {
    "plane": _plane, "cabinet": _cabinet, "car": _car, "chair": _chair, "lamp": _lamp, "couch": _couch,
    "table": _table, "watercraft": _watercraft, "bathtub": _bathtub, "bicycle": _bicycle, "cup": _cup,
    "fruit": _fruit, "person": _person, "bottle": _bottle, "mug": _mug,
}


def make_mesh(category: str, seed: int) -> trimesh.Trimesh:
    """The upright mesh (``+Z`` up, lowest point at z = 0, centred in x/y) of (category, seed)."""
    r = _rng_for(category, seed)
    v = _draw_variant(category, r)
    m = _Mesh()
    if category == "dog":
        _dog(r, v, m, r.pick(_DOG_BREEDS))
    else:
        _GENERATORS[category](r, v, m)
    return m.build()


def _shape_job(args):
    """Worker: one mesh -> one cloud.  Top level so that spawned processes can import it."""
    ci, _k, mesh_seed, cloud_seed, n_points, scan, scan_params = args
    mesh = make_mesh(CATEGORIES[ci], mesh_seed)
    rng = np.random.default_rng(cloud_seed)
    try:
        pts, up = scans.make_cloud(mesh, scan, n_points, rng, up=(0.0, 0.0, 1.0), **scan_params)
    except DatasetError as e:  # e.g. a scan that sees too little of a thin shape: skipped, reported
        return str(e)
    return np.asarray(pts, np.float32), np.asarray(up, np.float32)


def _spawn_safe_main() -> bool:
    """Spawned workers re-import ``__main__`` from its file; that fails for ``python - < script``."""
    import os

    f = getattr(sys.modules.get("__main__"), "__file__", None)
    return f is None or os.path.exists(f)


def build_procedural(n_shapes: int, n_points: int = 2048, seed: int = 0, scan: str = "complete",
                     workers: int = 2, progress: bool = True, **scan_params) -> ShapeDataset:
    """``n_shapes`` clouds spread round-robin over ``CATEGORIES``.

    Shape ``k`` of category ``c`` is named ``f"{c}_{seed}_{k:05d}"`` and built by
    ``make_mesh(c, shape_seed(seed, k))``; its cloud comes from ``scans.make_cloud`` with a
    per-shape generator, so the result does not depend on ``workers``.
    """
    if n_shapes <= 0:
        raise ValueError("n_shapes must be positive")
    jobs, names, cats = [], [], []
    for i in range(n_shapes):
        ci, k = i % len(CATEGORIES), i // len(CATEGORIES)
        c = CATEGORIES[ci]
        names.append(f"{c}_{seed}_{k:05d}")
        cats.append(ci)
        cloud_seed = np.random.SeedSequence([0xC10D, int(seed) % (1 << 64), ci, k])
        jobs.append((ci, k, shape_seed(seed, k), cloud_seed, n_points, scan, dict(scan_params)))
    points = np.empty((n_shapes, n_points, 3), np.float32)
    ups = np.empty((n_shapes, 3), np.float32)
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover
        tqdm = None
    bar = tqdm(total=n_shapes, unit="shape", disable=not progress, desc=f"procedural {scan}", smoothing=0.05, mininterval=0.5,
               dynamic_ncols=True) if tqdm is not None else None
    if workers > 1 and not _spawn_safe_main():
        workers = 1  # spawned workers would try to re-run an unreadable __main__ (python - < script)
    ok = np.ones(n_shapes, bool)

    def _take(i, res):
        if isinstance(res, str):
            ok[i] = False
            warnings.warn(f"procedural shape {names[i]} skipped: {res}", stacklevel=3)
        else:
            points[i], ups[i] = res
        if bar is not None:
            bar.update(1)

    try:
        if workers <= 1:
            for i, res in enumerate(map(_shape_job, jobs)):
                _take(i, res)
        else:
            ctx = mp.get_context("spawn")  # never fork a process that may hold JAX/XLA threads
            chunk = max(1, min(32, n_shapes // (workers * 8)))
            with ctx.Pool(workers) as pool:
                for i, res in enumerate(pool.imap(_shape_job, jobs, chunksize=chunk)):
                    _take(i, res)
    finally:
        if bar is not None:
            bar.close()
    if not ok.all():
        print(f"procedural {scan}: skipped {int((~ok).sum())} of {n_shapes} shapes (see warnings)", file=sys.stderr)
        points, ups = points[ok], ups[ok]
        names = [n for n, keep in zip(names, ok) if keep]
        cats = [c for c, keep in zip(cats, ok) if keep]
    if not names:
        raise DatasetError(f"procedural {scan}: every shape failed")
    cats = np.asarray(cats, np.int32)
    ds = ShapeDataset(points=points, up=ups, category=cats, category_names=list(CATEGORIES), name=np.asarray(names),
                      source="procedural", split=split_by_name(names, cats), prerotated=(scan == "single"))
    return ds.validate("procedural")


# ============================================================================ montage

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
    light = _unit(cam + np.array([0, 0, 0.8]) + 0.3 * np.cross([0, 0, 1], cam))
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


def _main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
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
    sys.exit(_main())
