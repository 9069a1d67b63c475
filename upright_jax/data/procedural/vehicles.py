"""Vehicle generators on wheels and wings: cars, planes and bicycles.

Cars and planes share the wheel (``_wheel``); the planes' fuselage, wings, gear, nacelles and
propellers are here too.  Watercraft have their own module (``watercraft``).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .mesh_kit import airfoil, circle, interp, rx, ry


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
        zt = interp(x, top_pts)
        zb = interp(x, bot_pts)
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
    cs, sn = circle(K, math.pi / 2)
    rings = []
    for x in xs:
        rr, z = rad(x), zc(x)
        rings.append(np.c_[np.full(K, x), rr * sy * cs, z + rr * sz * sn])
    m.loft(rings, cap0=True, cap1=True)
    return rad, zc


def _wing(m, x_le, y0, z0, span, c_root, c_tip, sweep, dihedral, t=0.12, camber=0.03, side=1.0, K=12, vertical=False):
    """Half wing from the root leading edge (x_le, y0, z0) out along +y*side (or +z if vertical)."""
    af = airfoil(t, camber, K)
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


GENERATORS = {
    "car": _car,
    "plane": _plane,
    "bicycle": _bicycle,
}
