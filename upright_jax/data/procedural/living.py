"""Generators of living things: fruit, dogs and people.

A dog is a pose (the category's variant: standing, sitting, lying) and a breed (``DOG_BREEDS``,
the draw after the pose); ``variant_of`` names it ``pose-breed``.
"""

from __future__ import annotations

import math

import numpy as np

from .mesh_kit import circle, rx, ry, rz, unit

DOG_BREEDS = ("dachshund", "greyhound", "bulldog", "shepherd", "terrier", "retriever", "spitz")


def _leaf(m, base, direction, length, width, droop=0.3):
    """A thin curved leaf from ``base`` along ``direction`` (drooping under gravity)."""
    d = unit(direction)
    side = unit(np.cross(d, [0, 0, 1])) if abs(d[2]) < 0.95 else np.array([1.0, 0, 0])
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
    cs, sn = circle(12, math.pi / 2)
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
    cs, sn = circle(K)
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
        Kn = J + lt * unit(d1)
        kb = math.radians(r.u(0, 5))  # straight legs: both feet stay on the ground mid-stride
        d2 = np.array([math.sin(f - kb), side * math.sin(ab), -math.cos(f - kb)])
        A = Kn + ls * unit(d2)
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
            E = S + la1 * unit(d1)
            d2 = tuple(np.array([0.0, side * hw * 1.05, z_waist]) - E)
        elif v == "t_pose":
            e = math.radians(r.u(-10, 10))
            d1 = (0, side * math.cos(e), math.sin(e))
            d2 = d1
        else:  # holding something in front
            d1 = (0.25, side * 0.12, -0.95)
            d2 = (1.0, -side * 0.15, 0.15)
        E = S + la1 * unit(d1)
        W = E + la2 * unit(d2)
        m.tube([S, E, W], [ar, ar * 0.8, ar * 0.6], n=8)
        m.sphere(W + unit(d2) * 0.04 * H, (0.045 * H, 0.025 * H, 0.045 * H) if v != "t_pose" else (0.045 * H, 0.045 * H, 0.02 * H))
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


def _dog_of_any_breed(r, v, m):
    """The dog as the library draws it: the pose ``v``, then the breed (the next draw)."""
    _dog(r, v, m, r.pick(DOG_BREEDS))


GENERATORS = {
    "fruit": _fruit,
    "dog": _dog_of_any_breed,
    "person": _person,
}
