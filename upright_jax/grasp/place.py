"""Placement: where the hand goes to set the object down.

Both modes keep the object rigidly in the hand (what the robot believes after closing), carry the
scanned points with the hand, and put the TCP so that the lowest carried point is ``clearance``
above the table, with the points' centroid over the fixed ``PLACE_XY``.

- *With upright* (``placement_rotation``): the hand and the object turn together by the smallest
  rotation that maps the predicted up to +Z.
- *Without upright* (``level_rotation``): the hand turns back to the horizontal gripper pose (its
  approach exactly -z, by the smallest rotation), whatever the object's up.
"""

from __future__ import annotations

import numpy as np

from .scene import PLACE_XY, TABLE_TOP

#: the lowest carried point is released this far above the table (m)
CLEARANCE = 0.012


def _unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


def rotation_between(a, b) -> np.ndarray:
    """The smallest rotation R with R a = b (unit vectors); for opposite vectors, 180° about an
    axis perpendicular to both."""
    a, b = _unit(a), _unit(b)
    v = np.cross(a, b)
    s, c = float(np.linalg.norm(v)), float(np.clip(a @ b, -1.0, 1.0))
    if s < 1e-9:
        if c > 0:
            return np.eye(3)
        e = np.eye(3)[int(np.argmin(np.abs(a)))]
        k = _unit(np.cross(a, e))
        return 2 * np.outer(k, k) - np.eye(3)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
    ang = np.arctan2(s, c)
    return np.eye(3) + np.sin(ang) * K + (1 - np.cos(ang)) * (K @ K)


def placement_rotation(up) -> np.ndarray:
    """The world rotation that maps the predicted ``up`` onto +Z (applied to hand and object)."""
    return rotation_between(up, [0.0, 0.0, 1.0])


def level_rotation(hand_R: np.ndarray) -> np.ndarray:
    """The world rotation that brings the hand's approach (its -z column) to -Z."""
    return rotation_between(-np.asarray(hand_R)[:, 2], [0.0, 0.0, -1.0])


def place_pose(hand_pos: np.ndarray, hand_R: np.ndarray, points: np.ndarray, turn: np.ndarray,
               xy=PLACE_XY, clearance: float = CLEARANCE, table_z: float = TABLE_TOP):
    """The hand's place pose ``(pos, R)`` after turning the grasped object by the world rotation
    ``turn`` (about the TCP); ``points`` are the scan in the world at grasp time, carried rigidly."""
    P = np.asarray(points, np.float64)
    R_new = turn @ hand_R
    local = (P - hand_pos) @ hand_R  # hand-frame coordinates of the carried points
    moved = local @ R_new.T  # relative to the new TCP
    pos = np.empty(3)
    c = moved.mean(0)
    pos[0], pos[1] = xy[0] - c[0], xy[1] - c[1]
    pos[2] = table_z + clearance - moved[:, 2].min()
    return pos, R_new
