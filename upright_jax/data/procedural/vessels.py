"""Vessel generators, things that hold liquid: cups, mugs, bottles and bathtubs.

Cups, mugs and bottles are open lathed shells (``_vessel``) with loop handles; bathtubs are
shells lofted between superellipse or corner outlines (``_tub_rings``).
"""

from __future__ import annotations

import math

import numpy as np

from .mesh_kit import interp, rz, star_resample, superellipse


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
        rad_at = lambda z: interp(z, [(p[1], p[0]) for p in prof])  # noqa: E731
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
            return superellipse(a * f, b * f, n_exp, K)

        inner = lambda f: superellipse((a - wall) * f, (b - wall) * f, n_exp, K)  # noqa: E731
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
            m.loft([np.c_[superellipse(a * f, b * f, n_exp, K), np.zeros(K)],
                    np.c_[superellipse(a * f * 0.9, b * f * 0.9, n_exp, K), np.full(K, zb + 0.02)]], cap0=True, cap1=True)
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
        outer = lambda f: superellipse(Lo / 2 * f, Wo / 2 * f, 30, K)  # noqa: E731
        inner = lambda f: superellipse((Lo / 2 - wall * 1.5) * f, (Wo / 2 - wall * 1.5) * f, n_in, K)  # noqa: E731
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
    outer_ring = star_resample(poly, K, cen)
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


GENERATORS = {
    "cup": _cup,
    "mug": _mug,
    "bottle": _bottle,
    "bathtub": _bathtub,
}
