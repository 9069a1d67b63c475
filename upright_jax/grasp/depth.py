"""The scene's own depth camera (issue 34): the partial scan as the paper takes it, from the
rendered scene (the arm and the table occlude), and the full-cloud variant.

``scan_scene``: one MuJoCo ray per pixel of the pinhole camera of ``perception.CAMERA``
(``mj_multiRay`` from its eye against the geoms the camera sees, ``DEPTH_GROUPS``), segmented by geom
id (the pixels whose first hit is the object's visual mesh), gaussian depth noise along the rays,
normals estimated from the scan (``perception.estimate_normals``), the hit faces' normals kept for
the oracle.  ``full_cloud``: points sampled on the whole surface at the object's pose.
"""

from __future__ import annotations

import numpy as np
import trimesh

from ..data.scans import camera_rays
from .perception import CAMERA, DEPTH_NOISE, NORMAL_K, Scan, finish_scan


#: the geom groups the scene's depth camera sees: 0 (robot, table), 1 (the object's visual mesh),
#: 2; not 3 (collision pieces), 4 and 5
DEPTH_GROUPS = np.array([1, 1, 1, 0, 0, 0], np.uint8)


def scan_scene(model, data, object_geom: int, true_up=None, camera: dict | None = None,
               depth_noise: float = DEPTH_NOISE, rng: np.random.Generator | None = None,
               max_points: int = 3000, k: int = NORMAL_K) -> Scan:
    """The partial scan from the scene's own depth camera: one MuJoCo ray per pixel
    (``mj_multiRay`` from the camera's eye, the pinhole of ``CAMERA``) against everything the
    camera sees (table, robot, object: the arm and the table occlude), segmented by geom id (the
    pixels whose first hit is the object's visual mesh), with gaussian depth noise along the rays."""
    import mujoco

    cam = dict(CAMERA, **(camera or {}))
    rng = rng or np.random.default_rng(0)
    eye = np.asarray(cam["eye"], np.float64)
    dirs = np.ascontiguousarray(camera_rays(eye, cam["target"], int(cam["width"]), int(cam["height"]),
                                            float(cam["fov"])), np.float64)
    n = len(dirs)
    geomid = np.zeros(n, np.int32)
    dist = np.zeros(n, np.float64)
    normal = np.zeros((n, 3), np.float64)
    mujoco.mj_multiRay(model, data, eye, dirs.reshape(-1), DEPTH_GROUPS, 1, -1, geomid, dist,
                       normal.reshape(-1), n, 10.0)
    hit = (geomid == object_geom) & (dist > 0)
    locs = eye + dist[hit, None] * dirs[hit]
    return finish_scan(locs, dirs[hit], normal[hit], eye, true_up, depth_noise, rng, max_points, k)


def full_cloud(mesh_world: trimesh.Trimesh, true_up=None, n: int = 3000, rng: np.random.Generator | None = None) -> Scan:
    """The full-cloud variant: ``n`` points sampled on the whole surface (no sensor, nothing
    hidden), normals from the mesh's faces turned away from the cloud's centroid."""
    rng = rng or np.random.default_rng(0)
    pts, fi = trimesh.sample.sample_surface(mesh_world, n, seed=int(rng.integers(1 << 31)))
    pts = np.asarray(pts, np.float64)
    fn = np.asarray(mesh_world.face_normals, np.float64)[np.asarray(fi)]
    fn[np.einsum("ij,ij->i", fn, pts - pts.mean(0)) < 0] *= -1
    up = np.zeros(3) if true_up is None else np.asarray(true_up, np.float64)
    return Scan(pts, fn.copy(), fn, None, up, np.zeros(len(pts)))
