"""Grasp candidates: the analytic antipodal sampler, the projection filter and the selection rules.

A grasp is a TCP pose of the parallel-jaw gripper (``assets/gripper.xml``): ``center`` (the TCP,
midway between the pads), ``approach`` (the unit direction the fingers point and move in, the
hand frame's -z) and ``closing`` (the axis the fingers close along, the hand frame's y).  The
hand frame is ``R = [x, y, z] = [closing × (-approach), closing, -approach]``; ``binormal`` (the
hand's x, the pads' width direction) is normal to the *closing plane* (spanned by the approach and
closing axes).

Sampler (``sample_antipodal``): seed points on the scan; a seed's closing axis ``c`` points into
the surface (``-n``), and its approach directions are perpendicular to ``c``: the one nearest to
-z and turns of it about ``c``, kept within ``max_tilt_deg`` (45°, as in the paper) of -z.  For
each, the scanned points under the pads (within the pads' width and length, in front of the seed
along ``c``) give the two contacts: the nearest and the farthest of them along ``c``.  The
confidence is the antipodal quality ``q = min(-n₁·c, n₂·c)`` (medians over the points at each
contact; outward normals).  From one camera the far face is often hidden; when it lies on the side
away from the camera (``eye`` given), the far contact is inferred: mirrored from the near one about
the crest (the points under the pads nearest the palm), or the farthest scanned point if that is
farther, and ``q`` is the near contact's quality times ``INFERRED_QUALITY``.  Kept: ``q ≥
cos(cone_deg)`` (times ``INFERRED_QUALITY`` when inferred) and a width that fits the opening.  A
candidate is dropped when an open finger or the palm would pass through scanned points on the way
in, when fewer than 3 scanned points lie between the pads, or when the fingers would reach below
the table (the hand may back off along the approach by up to ``MAX_BACKOFF`` to clear it, keeping
the contacts on the pads).

Upright-guided selection (the paper's Section 5.1): ``projection_valid`` projects the gripper's
key points (the corners of palm and fingers at the grasp's opening) and the scan onto the
predicted up axis; the grasp is invalid when any key point lies below the scan's lowest point
(the gripper would hit the table once the object stands upright).  ``select_grasp(..., up)`` then
takes, among the valid grasps, the one whose closing plane is most nearly perpendicular to up
(largest ``|binormal·up|``; ties within ``ANGLE_TIE_DEG`` go to the more confident).  Without an
up estimate it takes the most confident grasp.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .scene import GRIPPER_XML, TABLE_TOP, GraspError

#: clearance added to the grasp width when the fingers approach (each side), m
APPROACH_CLEARANCE = 0.012
#: the hand may back off along the approach by this much to keep the fingertips off the table
MAX_BACKOFF = 0.02
#: fingertips must stay this far above the table
TABLE_CLEARANCE = 0.004
#: angle-selection ties: grasps within this many degrees of the best alignment count as equal
ANGLE_TIE_DEG = 8.0
#: a grasp whose far contact is inferred on the side hidden from the camera has the near contact's
#: quality times this
INFERRED_QUALITY = 0.9
#: an inferred grasp spans at least this (m): thinner regions are edges seen from the side
MIN_INFERRED_WIDTH = 0.015
#: with an arm, the selection checks at most this many candidates for reachability
MAX_REACH_TRIES = 25


def _unit(v):
    v = np.asarray(v, np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


# ----------------------------------------------------------------------------- the gripper


@dataclasses.dataclass(frozen=True)
class GripperSpec:
    """The gripper's geometry in its hand frame (TCP at the origin, approach -z, closing y), read
    from its MJCF so that sampler and simulation agree."""

    palm_half: tuple  # (x, y, z) half sizes
    palm_center: tuple
    finger_half: tuple  # (x, y, z) half sizes of a finger box
    finger_center_z: float
    max_opening: float  # m, the largest gap between the pads

    @staticmethod
    def from_xml(path=GRIPPER_XML) -> "GripperSpec":
        path = Path(path)
        if not path.exists():
            raise GraspError(f"{path}: the gripper's MJCF is missing")
        root = ET.parse(path).getroot()
        geoms = {g.get("name"): g for g in root.iter("geom")}
        joints = {j.get("name"): j for j in root.iter("joint")}
        try:
            palm, fin = geoms["palm"], geoms["finger_left"]
            rng = joints["finger_left"].get("range")
            if rng is None:  # from its class
                rng = next(j.get("range") for j in root.iter("joint") if j.get("range"))
        except (KeyError, StopIteration) as e:
            raise GraspError(f"{path}: the gripper lacks palm, finger_left or its joint range") from e
        f = lambda s: tuple(float(x) for x in s.split())  # noqa: E731
        return GripperSpec(palm_half=f(palm.get("size")), palm_center=f(palm.get("pos")),
                           finger_half=f(fin.get("size")), finger_center_z=f(fin.get("pos"))[2],
                           max_opening=2 * f(rng)[1])

    @property
    def pad_z(self) -> tuple:
        """(lowest, highest) z of the pads in the hand frame."""
        return (self.finger_center_z - self.finger_half[2], self.finger_center_z + self.finger_half[2])

    def boxes(self, opening: float):
        """The hand-frame boxes ``(center (3,), half (3,))`` of palm, left and right finger with the
        pads' inner faces at ±opening/2."""
        fy = opening / 2 + self.finger_half[1]
        return [(np.asarray(self.palm_center), np.asarray(self.palm_half)),
                (np.array([0.0, fy, self.finger_center_z]), np.asarray(self.finger_half)),
                (np.array([0.0, -fy, self.finger_center_z]), np.asarray(self.finger_half))]

    def keypoints(self, opening: float) -> np.ndarray:
        """(24, 3) hand-frame corners of palm and fingers at ``opening``."""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], np.float64)
        return np.concatenate([c + signs * h for c, h in self.boxes(opening)])


# ----------------------------------------------------------------------------- grasps


@dataclasses.dataclass(eq=False)
class Grasp:
    center: np.ndarray  # (3,) TCP position, world
    approach: np.ndarray  # (3,) unit
    closing: np.ndarray  # (3,) unit, perpendicular to approach
    width: float  # distance between the two contacts
    quality: float  # antipodal quality in [-1, 1]: the confidence
    contacts: np.ndarray = None  # (2, 3)
    backoff: float = 0.0
    opening: float = 0.0  # the gap the fingers approach with
    kind: str = "seen"  # "seen": both contacts scanned; "inferred": the far one hidden from the camera

    @property
    def binormal(self) -> np.ndarray:
        return np.cross(self.closing, -self.approach)

    @property
    def rotation(self) -> np.ndarray:
        """The hand frame (columns x, y, z) in the world."""
        return np.stack([self.binormal, self.closing, -self.approach], axis=1)

    def keypoints(self, spec: GripperSpec, opening: float | None = None) -> np.ndarray:
        """World corners of the gripper at this grasp (opening: the grasp width by default)."""
        o = self.width if opening is None else opening
        return spec.keypoints(o) @ self.rotation.T + self.center

    def tilt_deg(self) -> float:
        """Angle of the approach from -z."""
        return math.degrees(math.acos(float(np.clip(-self.approach[2], -1.0, 1.0))))

    def to_dict(self) -> dict:
        return {"center": np.round(self.center, 5).tolist(), "approach": np.round(self.approach, 5).tolist(),
                "closing": np.round(self.closing, 5).tolist(), "width": round(float(self.width), 5),
                "quality": round(float(self.quality), 4), "tilt_deg": round(self.tilt_deg(), 2),
                "backoff": round(float(self.backoff), 4), "opening": round(float(self.opening), 4), "kind": self.kind}


def _in_box(local: np.ndarray, center, half, margin: float = 0.0) -> np.ndarray:
    return np.all(np.abs(local - center) <= np.asarray(half) + margin, axis=-1)


def _approaches(c: np.ndarray, max_tilt_deg: float, turns_deg) -> list:
    """Unit approach directions perpendicular to ``c``: the one nearest to -z turned about ``c`` by
    each of ``turns_deg``, those within ``max_tilt_deg`` of -z."""
    down = np.array([0.0, 0.0, -1.0])
    a0 = down - (down @ c) * c
    n = np.linalg.norm(a0)
    if n < 1e-6:
        return []
    a0 /= n
    b = np.cross(c, a0)
    out = []
    cos_max = math.cos(math.radians(max_tilt_deg)) - 1e-9
    for t in turns_deg:
        r = math.radians(t)
        a = math.cos(r) * a0 + math.sin(r) * b
        if -a[2] >= cos_max:
            out.append(a)
    return out


def sample_antipodal(points: np.ndarray, normals: np.ndarray, spec: GripperSpec | None = None,
                     rng: np.random.Generator | None = None, eye=None, n_seeds: int = 300, cone_deg: float = 30.0,
                     max_tilt_deg: float = 45.0, turns_deg=(0.0, -20.0, 20.0, -40.0, 40.0),
                     min_width: float = 0.008, table_z: float = TABLE_TOP, inferred_quality: float = INFERRED_QUALITY,
                     max_points: int = 2000, seed_ok: np.ndarray | None = None) -> list:
    """Antipodal grasp candidates on a cloud with outward normals (see the module docstring),
    most confident first.  ``eye``: the camera position; with it, a far contact on the side hidden
    from the camera may be inferred (without it, both contacts must be seen).  ``seed_ok``: which
    points may seed a grasp (e.g. those whose normal is reliable)."""
    spec = spec or GripperSpec.from_xml()
    rng = rng or np.random.default_rng(0)
    P = np.asarray(points, np.float64)
    N = _unit(normals)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) < 8:
        raise GraspError(f"expected a scan of at least 8 points (N, 3), got {P.shape}")
    if N.shape != P.shape:
        raise GraspError(f"normals {N.shape} do not match the points {P.shape}")
    ok = np.ones(len(P), bool) if seed_ok is None else np.asarray(seed_ok, bool)
    if ok.shape != (len(P),):
        raise GraspError(f"seed_ok {ok.shape} does not match the points {P.shape}")
    if len(P) > max_points:
        keep = rng.choice(len(P), size=max_points, replace=False)
        P, N, ok = P[keep], N[keep], ok[keep]
    max_w = spec.max_opening - 2 * APPROACH_CLEARANCE
    cos_cone = math.cos(math.radians(cone_deg))
    lo_pad, hi_pad = spec.pad_z
    half_x = spec.finger_half[0]
    pool = np.flatnonzero(ok)
    if len(pool) == 0:
        return []
    seeds = rng.choice(pool, size=min(n_seeds, len(pool)), replace=False)
    cands = []
    for i in seeds:
        c = -N[i]
        for a in _approaches(c, max_tilt_deg, turns_deg):
            b = np.cross(c, -a)
            rel = P - P[i]
            x, y, z = rel @ b, rel @ c, rel @ (-a)
            reg = (np.abs(x) <= half_x) & (z >= lo_pad + 0.005) & (z <= hi_pad) & (y >= -0.02) & (y <= max_w + 0.02)
            if reg.sum() < 3:
                continue
            ys = y[reg]
            near, far = float(ys.min()), float(ys.max())
            w = far - near
            if w < min_width or w > max_w:
                continue
            idx = np.flatnonzero(reg)
            near_set, far_set = idx[ys <= near + 0.003], idx[ys >= far - 0.003]
            q_near = float(np.median(-(N[near_set] @ c)))
            q_far = float(np.median(N[far_set] @ c))
            kind = "seen"
            if q_far < cos_cone:
                if eye is None:
                    continue
                v = _unit(np.asarray(eye, np.float64) - P[far_set].mean(0))
                if float(c @ v) >= 0.0:  # the far side faces the camera: it would have been seen
                    continue
                q_far, kind = inferred_quality, "inferred"
                # the hidden far contact mirrored from the near one about the crest (the scanned
                # points nearest the palm), unless a scanned point lies farther
                zs = z[reg]
                crest = float(ys[zs >= zs.max() - 0.003].mean())
                if zs.max() < hi_pad - 0.003:  # the crest is under the pads, not cut by the region
                    far = max(far, 2 * crest - near)
                w = far - near
                if w > max_w or w < MIN_INFERRED_WIDTH or reg.sum() < 10:
                    continue
            q = q_near * inferred_quality if kind == "inferred" else min(q_near, q_far)
            if q < cos_cone * (inferred_quality if kind == "inferred" else 1.0):
                continue
            contacts = np.stack([P[i] + near * c, P[i] + far * c])
            g = Grasp(contacts.mean(0), a, c, w, q, contacts, kind=kind)
            open_w = min(w + 2 * APPROACH_CLEARANCE + (0.02 if kind == "inferred" else 0.0), spec.max_opening)
            g = _clear(g, P, spec, open_w, table_z, lo_pad, hi_pad)
            if g is not None:
                cands.append(g)
    cands.sort(key=lambda g: -g.quality)
    return _dedupe(cands)


def _dedupe(cands: list, pos_tol: float = 0.004, ang_tol_deg: float = 8.0) -> list:
    """Drop candidates within ``pos_tol`` and ``ang_tol_deg`` (approach and closing) of a better one."""
    kept = []
    ct = math.cos(math.radians(ang_tol_deg))
    for g in cands:
        if any(np.linalg.norm(g.center - k.center) < pos_tol and g.approach @ k.approach > ct
               and abs(g.closing @ k.closing) > ct for k in kept):
            continue
        kept.append(g)
    return kept


def _clear(g: Grasp, P: np.ndarray, spec: GripperSpec, open_w: float, table_z: float, lo_pad: float,
           hi_pad: float):
    """The grasp, backed off if needed to clear the table, or None when it collides."""
    for backoff in np.arange(0.0, MAX_BACKOFF + 1e-9, 0.005):
        center = g.center - backoff * g.approach
        R = np.stack([np.cross(g.closing, -g.approach), g.closing, -g.approach], axis=1)
        local = (P - center) @ R  # hand-frame coordinates of the scan
        # the contacts must stay on the pads (5 mm from the fingertip)
        cz = (g.contacts - center) @ R[:, 2]
        if cz.min() < lo_pad + 0.005 or cz.max() > hi_pad:
            break
        keys = spec.keypoints(open_w) @ R.T + center
        if keys[:, 2].min() < table_z + TABLE_CLEARANCE:
            continue
        boxes = spec.boxes(open_w)
        hit = False
        for k, (bc, bh) in enumerate(boxes):
            if k == 0:
                hit |= bool(_in_box(local, bc, bh, 0.002).any())
            else:  # the finger and the column it sweeps on the way in (10 cm back)
                col_c = bc + np.array([0.0, 0.0, 0.05])
                col_h = np.asarray(bh) + np.array([0.0, 0.0, 0.05])
                hit |= bool(_in_box(local, col_c, col_h, 0.002).any())
            if hit:
                break
        if hit:
            return None
        between = _in_box(local, np.array([0.0, 0.0, spec.finger_center_z]),
                          np.array([spec.finger_half[0], open_w / 2, spec.finger_half[2]]))
        if between.sum() < 3:
            return None
        return dataclasses.replace(g, center=center, backoff=float(backoff), opening=float(open_w))
    return None


# ----------------------------------------------------------------------------- selection


def projection_valid(g: Grasp, points: np.ndarray, up: np.ndarray, spec: GripperSpec | None = None,
                     margin: float = 0.0) -> bool:
    """The projection filter: no key point of the gripper lies below the scan's lowest point along
    ``up`` (by more than ``-margin``)."""
    spec = spec or GripperSpec.from_xml()
    u = _unit(up)
    h_obj = float((np.asarray(points, np.float64) @ u).min())
    h_grip = float((g.keypoints(spec) @ u).min())
    return h_grip >= h_obj + margin


def closing_plane_alignment(g: Grasp, up: np.ndarray) -> float:
    """|cos| of the angle between the closing plane's normal and ``up``: 1 when the closing plane
    is perpendicular to up."""
    return abs(float(g.binormal @ _unit(up)))


def select_grasp(cands: list, points: np.ndarray | None = None, up: np.ndarray | None = None,
                 spec: GripperSpec | None = None, tie_deg: float = ANGLE_TIE_DEG, reachable=None,
                 max_reach_tries: int = MAX_REACH_TRIES):
    """The grasp to execute, and why: ``(grasp or None, info)``.

    ``up`` None: the most confident candidate.  Otherwise the projection filter, then the angle
    selection (see the module docstring).  ``reachable`` (optional, ``grasp -> bool``: an arm's
    reachability) joins the filter: the candidate the rule picks is checked, and while it is not
    reachable it is rejected (``info["n_unreachable"]``) and the rule picks again among the rest,
    at most ``max_reach_tries`` times (then ``info["reach_exhausted"]``)."""
    if not cands:
        return None, {"n_candidates": 0, "n_valid": 0}
    if up is None:
        info = {"n_candidates": len(cands), "n_valid": len(cands)}
        order = sorted(cands, key=lambda c: -c.quality)
        if reachable is None:
            return order[0], info
        info["n_unreachable"] = 0
        for g in order[:max_reach_tries]:
            if reachable(g):
                return g, info
            info["n_unreachable"] += 1
        info["reach_exhausted"] = True
        return None, info
    spec = spec or GripperSpec.from_xml()
    valid = [g for g in cands if projection_valid(g, points, up, spec)]
    info = {"n_candidates": len(cands), "n_valid": len(valid)}
    if not valid:
        return None, info
    ang = [math.degrees(math.acos(min(1.0, closing_plane_alignment(g, up)))) for g in valid]
    if reachable is not None:
        info["n_unreachable"] = 0
    while valid:
        best = min(ang)
        k = max((i for i, a in enumerate(ang) if a <= best + tie_deg), key=lambda i: valid[i].quality)
        g = valid[k]
        if reachable is None or reachable(g):
            info["plane_angle_deg"] = round(float(ang[k]), 2)
            return g, info
        info["n_unreachable"] += 1
        if info["n_unreachable"] >= max_reach_tries:
            break
        del valid[k], ang[k]
    info["reach_exhausted"] = True
    return None, info
