"""Lamp generators: floor, torchiere, arc, desk and table lamps, which stand, and pendants and
chandeliers, which hang (a cord or chain up to a ceiling canopy at the top of the mesh; their
lowest point is still at z = 0).
"""

from __future__ import annotations

import math

import numpy as np

from .mesh_kit import ry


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


GENERATORS = {
    "lamp": _lamp,
}
