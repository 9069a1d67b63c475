"""The mesh kit the generators build with: rotations, the ``Mesh`` builder and its primitives,
2D profiles and outlines.

``Mesh`` collects parts as (vertices, faces) arrays (boxes, frustums, square beams, ellipsoids,
lathes, lofts through rings, tubes swept along polylines with parallel-transport frames, tori,
prisms) and ``build`` concatenates them into one triangle soup, centred in x/y with its lowest
point at z = 0.  No boolean operations.  The profiles are ``superellipse`` (ellipses to rounded
rectangles), ``star_resample`` (an outline resampled by rays, to loft between outlines),
``airfoil`` (wings, sails, keels) and ``interp`` (a piecewise-linear profile).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import trimesh


def unit(v):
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


def perp(d):
    d = unit(d)
    a = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = unit(np.cross(a, d))
    return u, np.cross(d, u), d


@functools.lru_cache(maxsize=None)
def circle(n: int, phase: float = 0.0):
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
    u = perp(t[0])[0]
    us = np.empty_like(p)
    for i in range(len(p)):
        u = u - np.dot(u, t[i]) * t[i]
        n = np.linalg.norm(u)
        u = perp(t[i])[0] if n < 1e-9 else u / n
        us[i] = u
    return t, us, np.cross(t, us)


class Mesh:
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
        u, v, _ = perp(p1 - p0)
        cs, sn = circle(n, phase)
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
        cs, sn = circle(n, phase)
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
        cs, sn = circle(n)
        ring = cs[None, :, None] * scale[0] * u[:, None] + sn[None, :, None] * scale[1] * v[:, None]
        self.loft(p[:, None] + r * ring, cap0=caps and not periodic, cap1=caps and not periodic, periodic=periodic)

    def torus(self, c, R, r, axis=(0, 0, 1), n_major=24, n_minor=8, arc=None, start=0.0):
        """Torus about ``axis``; ``arc`` (radians) gives an open partial torus."""
        u, v, _ = perp(axis)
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


def superellipse(a, b, n_exp, K, phase=0.0):
    """K points of |x/a|^n + |y/b|^n = 1 (n=2 ellipse, large n a rounded rectangle)."""
    t = phase + 2 * np.pi * np.arange(K) / K
    c, s = np.cos(t), np.sin(t)
    e = 2.0 / n_exp
    return np.c_[a * np.sign(c) * np.abs(c) ** e, b * np.sign(s) * np.abs(s) ** e]


def star_resample(poly, K, center, phase=0.0):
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


def airfoil(t, camber, K=12):
    """Closed airfoil ring (K points) in (chord fraction 0=LE..1=TE, z/chord)."""
    h = K // 2
    xs = 0.5 * (1 - np.cos(np.linspace(0, np.pi, h + 1)))  # LE..TE, clustered at the ends
    yt = 5 * t * (0.2969 * np.sqrt(xs) - 0.126 * xs - 0.3516 * xs**2 + 0.2843 * xs**3 - 0.1036 * xs**4)
    yc = camber * 4 * xs * (1 - xs)
    up = np.c_[xs, yc + yt][::-1]  # TE -> LE on top
    lo = np.c_[xs, yc - yt][1:-1]  # LE -> TE on the bottom (without the shared ends)
    return np.concatenate([up, lo])


def interp(x, pts):
    xs, ys = zip(*pts)
    return float(np.interp(x, xs, ys))
