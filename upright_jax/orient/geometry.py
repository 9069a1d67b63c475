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
