"""Furniture generators: chairs, tables, cabinets and couches, with their legs, backs, tops,
doors, drawers and handles.
"""

from __future__ import annotations

import math

import numpy as np

from .mesh_kit import rx, ry, unit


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
            d = unit([x, y, 0]) * splay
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


GENERATORS = {
    "chair": _chair,
    "table": _table,
    "cabinet": _cabinet,
    "couch": _couch,
}
