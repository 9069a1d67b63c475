"""Watercraft generators: canoes, rowboats, sailboats, motorboats, cargo and cruise ships and
warships, built on a lofted hull (``_hull``) with decks and superstructures.
"""

from __future__ import annotations

import numpy as np

from .mesh_kit import airfoil, ry, rz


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
        ring0 = np.c_[kx - airfoil(0.1, 0)[:, 0] * kc + kc / 2, airfoil(0.1, 0)[:, 1] * kc, np.full(12, D * 0.25)]
        ring1 = np.c_[kx - airfoil(0.1, 0)[:, 0] * kc * 0.6 + kc / 4, airfoil(0.1, 0)[:, 1] * kc * 0.6, np.full(12, -kd)]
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


GENERATORS = {
    "watercraft": _watercraft,
}
