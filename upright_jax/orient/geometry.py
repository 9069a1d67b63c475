"""Rotations and cloud geometry of the orient tool (NumPy only, no model).

Conventions: points are rows, a rotation ``R`` acts as ``p' = R p`` (``P @ R.T`` on a (N, 3)
array), and an up vector ``u`` is a unit direction in the frame of the file it was found in.
"""

from __future__ import annotations

import numpy as np

AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}

#: thickness (smallest principal spread over the largest) below which a cloud is a plane
PLANE_RATIO = 1e-3
#: middle principal spread over the largest below which a cloud is a line
LINE_RATIO = 1e-3


def unit(v) -> np.ndarray:
    v = np.asarray(v, np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def angle_deg(u, v) -> float:
    """Angle in degrees between two directions."""
    return float(np.degrees(np.arccos(np.clip(np.dot(unit(u), unit(v)), -1.0, 1.0))))


def axis_angle(axis, angle: float) -> np.ndarray:
    """Rodrigues: the rotation by ``angle`` radians about ``axis``."""
    a = unit(axis)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def rotation_to(up, target="z") -> np.ndarray:
    """The smallest rotation ``R`` with ``R @ up = target``.

    It turns about ``up × target`` by the angle between them, so whatever is perpendicular to both
    (the spin of the object about its own vertical) is left as it was.  When ``up`` is (within
    1e-9) the opposite of ``target`` there is no unique axis; it turns by 180° about the horizontal
    axis ``target × e``, with ``e`` the coordinate axis least aligned with ``target`` (for +Z: about
    +Y; for +Y: about +Z).  ``target`` is a vector or one of ``"x"``, ``"y"``, ``"z"``.
    """
    u = unit(up)
    t = unit(AXES[target] if isinstance(target, str) else target)
    c = float(np.clip(u @ t, -1.0, 1.0))
    axis = np.cross(u, t)
    s = float(np.linalg.norm(axis))
    if s < 1e-9:
        if c > 0:
            return np.eye(3)
        e = np.eye(3)[int(np.argmin(np.abs(t)))]
        return axis_angle(np.cross(t, e), np.pi)
    return axis_angle(axis / s, float(np.arctan2(s, c)))


def principal_spreads(points: np.ndarray):
    """``(spreads, axes)``: the standard deviations along the principal axes, largest first, and
    the axes as the columns of a 3×3 matrix (float64)."""
    p = np.asarray(points, np.float64)
    c = p - p.mean(axis=0)
    cov = c.T @ c / max(len(p), 1)
    w, v = np.linalg.eigh(cov)
    order = np.argsort(w)[::-1]
    return np.sqrt(np.clip(w[order], 0.0, None)), v[:, order]


def shape_kind(points: np.ndarray):
    """Classify a finite cloud: ``("solid" | "plane" | "line" | "few", normal)``.

    ``few``: fewer than 3 distinct points.  ``line``: the second principal spread is below
    ``LINE_RATIO`` of the first.  ``plane``: the third is below ``PLANE_RATIO`` of the first;
    ``normal`` is then the plane's normal (sign arbitrary), else None.
    """
    p = np.asarray(points)
    if len(p) < 3:
        return "few", None
    s, axes = principal_spreads(p)
    if not s[0] > 0:
        return "few", None
    if s[1] <= LINE_RATIO * s[0]:
        few = len(np.unique(p, axis=0)) < 3
        return ("few" if few else "line"), None
    if s[2] <= PLANE_RATIO * s[0]:
        return "plane", axes[:, 2]
    return "solid", None


def resample_cloud(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` of the points: without replacement when there are enough."""
    m = len(points)
    return np.asarray(points)[rng.choice(m, size=n, replace=m < n)]


def normalize(points: np.ndarray) -> np.ndarray:
    """Centre on the centroid and scale to unit radius (as the training clouds are)."""
    p = np.asarray(points, np.float64)
    c = p - p.mean(axis=0)
    r = np.linalg.norm(c, axis=-1).max()
    return (c / (r if r > 0 else 1.0)).astype(np.float32)


def pca_up(points: np.ndarray, axis: str = "least", sign: str = "below") -> np.ndarray:
    """The PCA-axis baseline: the principal axis of least (``axis="least"``) or greatest
    (``"greatest"``) spread, signed so that more of the points lie below the centroid
    (``sign="below"``: the median height is negative) or above it (``"above"``)."""
    p = np.asarray(points, np.float64)
    _, axes = principal_spreads(p)
    a = axes[:, 2] if axis == "least" else axes[:, 0]
    below = np.median((p - p.mean(axis=0)) @ a) < 0
    return a if below == (sign == "below") else -a


#: a face normal within this angle (degrees) of a coordinate axis counts as on that axis
AXIS_NORMAL_DEG = 3.0
#: the fraction of a mesh's area on the coordinate axes above which its frame is axis-aligned
AXIS_AREA_FRACTION = 0.15
#: principal axes within this angle (degrees) of the coordinate axes mean an axis-aligned frame ...
AXIS_PCA_DEG = 2.0
#: ... counting the axes whose spread differs from both others' by this ratio (the others are not defined)
AXIS_PCA_DISTINCT = 1.1


def axis_evidence(vertices: np.ndarray, faces: np.ndarray | None = None) -> dict:
    """How much a file's own frame says that its up is one of the coordinate axes: files as they
    come are often modelled axis-aligned (floors, walls and table tops on the axes), with only the
    up convention (+Y against +Z) or a side unknown; a shape turned at random is not.

    Returns ``{"aligned", "area_on_axes", "pca_off_deg"}``: ``area_on_axes`` the fraction of the
    mesh's area whose face normal is within ``AXIS_NORMAL_DEG`` of a coordinate axis (None without
    faces), ``pca_off_deg`` the largest angle between a defined principal axis (one whose spread
    differs from both others' by ``AXIS_PCA_DISTINCT``: a bottle has one, a sphere none) and its
    nearest coordinate axis (None when no axis is defined), and ``aligned`` whether either passes
    its threshold (``AXIS_AREA_FRACTION``, ``AXIS_PCA_DEG``).  Under a uniformly random rotation a
    normal falls within 3° of an axis with probability 0.004, and a defined axis within 2° with
    0.002, so a turned file rarely passes."""
    v = np.asarray(vertices, np.float64)
    area_frac = None
    if faces is not None and len(faces):
        f = np.asarray(faces)
        tri = v[f[:, :3]]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area = np.linalg.norm(n, axis=-1)
        ok = area > 0
        if ok.any():
            cos = np.abs(n[ok] / area[ok, None]).max(axis=-1)
            area_frac = float(area[ok][cos >= np.cos(np.radians(AXIS_NORMAL_DEG))].sum() / area[ok].sum())
    s, axes = principal_spreads(v)
    pca_off = None
    if s[0] > 0:
        r = np.maximum(s, 1e-12 * s[0])
        ratio = r[:, None] / r[None, :]
        defined = [i for i in range(3) if all(max(ratio[i, j], 1 / ratio[i, j]) >= AXIS_PCA_DISTINCT
                                              for j in range(3) if j != i)]
        if defined:
            off = np.degrees(np.arccos(np.clip(np.abs(axes[:, defined]).max(axis=0), -1.0, 1.0)))
            pca_off = float(off.max())
    aligned = bool((area_frac is not None and area_frac >= AXIS_AREA_FRACTION)
                   or (pca_off is not None and pca_off <= AXIS_PCA_DEG))
    return {"aligned": aligned, "area_on_axes": area_frac, "pca_off_deg": pca_off}
