"""Point clouds from meshes: complete, partial and single-scan.

Every function returns clouds that are resampled to N points, centred on the centroid and scaled
to unit radius (``dataset.normalize_cloud``), together with the true up vector in the cloud's frame.

Scan types (``SCAN_TYPES``)
---------------------------
``complete``
    Uniform, area-weighted samples of the whole surface.  ``up`` is the input up.
``partial``
    What a pinhole depth camera sees from a random viewpoint, uniform on a sphere around the object
    (as Completion3D's partial clouds, back-projected from 2.5D depth images).  The cloud stays in
    the mesh's own (upright) frame, so ``up`` is the input up.
``single``
    A Kinect-like single scan as in the paper: the mesh is centred on its mass centre, given a
    random rotation ``R`` (the paper's hemisphere distribution by default) and scanned from the
    fixed viewpoint (0, 0, 1.5) looking at the origin.  The cloud is in the scanner's frame and
    ``up = R @ up_in``; such datasets are ``prerotated``.

Ray casting uses ``mesh.ray.intersects_location(..., multiple_hits=False)``: trimesh's embree
back end when ``embreex`` is installed (it is here), its pure-Python one otherwise (slow).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .dataset import DatasetError, normalize_cloud, resample

if TYPE_CHECKING:  # trimesh is imported where a mesh is sampled: the rotation helpers (and env, which
    import trimesh  # imports CUBE_ROTATIONS from here) do not pay for it at start-up

SCAN_TYPES = ("complete", "partial", "single")
ROTATIONS = ("hemisphere", "sphere", "cube", "none")

#: defaults of the partial scanner (viewpoint distance in bounding radii; fov None = fit the object)
PARTIAL_DEFAULTS = dict(radius=2.5, width=160, height=120, fov=None, depth_noise=0.0)
#: defaults of the single scanner.  The paper's viewpoint (0, 0, 1.5) with a Kinect-like camera
#: (320x240, 57 x 43 degrees).  The object is scaled to radius 0.5 about its mass centre (the size of
#: a ShapeNet mesh, whose bounding-box diagonal is 1), so that it is seen whole: its bounding sphere
#: subtends 2*asin(0.5/1.5) = 38.9 degrees < 43.  This is the same picture as a unit-radius object
#: seen from distance 3.0.  A unit-radius object at 1.5 would need a fov of 83.6 degrees.
SINGLE_DEFAULTS = dict(viewpoint=(0.0, 0.0, 1.5), object_radius=0.5, width=320, height=240,
                       fov=(57.0, 43.0), depth_noise=0.0, rotation="hemisphere")
MIN_HITS = 32
MAX_TRIES = 8


# ----------------------------------------------------------------------------- complete


def complete(mesh: trimesh.Trimesh, n_points: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform surface sampling (area-weighted), then normalised."""
    if not mesh.area > 0:
        raise DatasetError("mesh has no area")
    import trimesh

    pts, _ = trimesh.sample.sample_surface(mesh, n_points, seed=int(rng.integers(2**31)))
    return normalize_cloud(resample(np.asarray(pts), n_points, rng))


# ----------------------------------------------------------------------------- geometry helpers


def rotation_about(axis, angle: float) -> np.ndarray:
    """Rodrigues: rotation by ``angle`` (radians) about the unit ``axis``."""
    a = np.asarray(axis, np.float64)
    a = a / np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


def cube_rotations() -> np.ndarray:
    """(24, 3, 3): the proper rotations that map the axes onto the signed axes (the cube's rotation
    group: signed permutation matrices of determinant +1); the first is the identity.  They are
    the turns between the up conventions of files (+Z up, +Y up, lying on a side, upside down)."""
    import itertools

    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            m = np.zeros((3, 3), np.float32)
            m[np.arange(3), perm] = signs
            if np.linalg.det(m) > 0:
                out.append(m)
    return np.stack(out)


CUBE_ROTATIONS = cube_rotations()


def random_rotation(rng: np.random.Generator, kind="hemisphere") -> np.ndarray:
    """A random rotation matrix.

    ``hemisphere``: the paper's training distribution: the axis has polar angle uniform in
    [0, 90] degrees and azimuth uniform in [0, 360); the angle is uniform in [-90, 90] degrees, so
    ``R @ +Z`` stays in the upper hemisphere.  ``sphere``: uniform on SO(3).  ``cube``: one of the
    24 ``CUBE_ROTATIONS``, uniformly.  ``none``: identity.  A (3, 3) array is returned as it is.
    """
    if not isinstance(kind, str):
        R = np.asarray(kind, np.float64)
        if R.shape != (3, 3):
            raise DatasetError(f"rotation must be one of {ROTATIONS} or a 3x3 matrix")
        return R
    if kind == "none":
        return np.eye(3)
    if kind == "cube":
        return CUBE_ROTATIONS[int(rng.integers(len(CUBE_ROTATIONS)))].astype(np.float64)
    if kind == "hemisphere":
        polar = rng.uniform(0.0, math.pi / 2)
        azim = rng.uniform(0.0, 2 * math.pi)
        angle = rng.uniform(-math.pi / 2, math.pi / 2)
        axis = (math.sin(polar) * math.cos(azim), math.sin(polar) * math.sin(azim), math.cos(polar))
        return rotation_about(axis, angle)
    if kind == "sphere":
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        w, x, y, z = q
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])
    raise DatasetError(f"unknown rotation {kind!r}; expected one of {ROTATIONS}")


def random_direction(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def mass_center(mesh: trimesh.Trimesh) -> np.ndarray:
    """Volume centroid of a watertight mesh, else the area-weighted centroid of the surface."""
    try:
        if mesh.is_watertight and abs(float(mesh.volume)) > 1e-12:
            c = np.asarray(mesh.center_mass, np.float64)
            if np.all(np.isfinite(c)):
                return c
    except Exception:  # noqa: BLE001 - fall back to the surface centroid
        pass
    a = mesh.area_faces
    if not a.sum() > 0:
        raise DatasetError("mesh has no area")
    return (mesh.triangles_center * a[:, None]).sum(0) / a.sum()


def _fov_pair(fov, width: int, height: int):
    """(fov_x, fov_y) in radians from a scalar (vertical, square pixels) or a pair in degrees."""
    if np.ndim(fov) == 0:
        fy = math.radians(float(fov))
        fx = 2 * math.atan(math.tan(fy / 2) * width / height)
        return fx, fy
    fx, fy = (math.radians(float(f)) for f in fov)
    return fx, fy


def camera_rays(eye, target, width: int, height: int, fov, up_hint=(0.0, 0.0, 1.0)):
    """Unit ray directions (height*width, 3) through the pixel centres of a pinhole camera at ``eye``
    looking at ``target``; ``fov`` as in ``_fov_pair`` (degrees)."""
    eye = np.asarray(eye, np.float64)
    f = np.asarray(target, np.float64) - eye
    f /= np.linalg.norm(f)
    hint = np.asarray(up_hint, np.float64)
    if abs(float(f @ hint)) > 0.99:  # looking along the hint: pick another
        hint = np.array([0.0, 1.0, 0.0]) if abs(f[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    r = np.cross(f, hint)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    fx, fy = _fov_pair(fov, width, height)
    xs = ((np.arange(width) + 0.5) / width * 2 - 1) * math.tan(fx / 2)
    ys = (1 - (np.arange(height) + 0.5) / height * 2) * math.tan(fy / 2)
    X, Y = np.meshgrid(xs, ys)
    d = f[None] + X.reshape(-1, 1) * r[None] + Y.reshape(-1, 1) * u[None]
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def cast(mesh: trimesh.Trimesh, eye, dirs: np.ndarray):
    """First hits of rays from ``eye``: (points (M, 3), ray index (M,))."""
    origins = np.broadcast_to(np.asarray(eye, np.float64), dirs.shape)
    locs, idx_ray, _ = mesh.ray.intersects_location(np.ascontiguousarray(origins), dirs,
                                                    multiple_hits=False)
    return np.asarray(locs, np.float64), np.asarray(idx_ray)


def _add_depth_noise(eye, dirs, locs, idx, std, rng):
    if not std:
        return locs
    return locs + rng.normal(0.0, float(std), size=(len(locs), 1)) * dirs[idx]


def depth_scan(mesh: trimesh.Trimesh, eye, target, width: int, height: int, fov, depth_noise: float = 0.0,
               rng: np.random.Generator | None = None, up_hint=(0.0, 0.0, 1.0)) -> np.ndarray:
    """The back-projected depth image of a pinhole camera at ``eye`` looking at ``target``: the
    first hit of each pixel's ray, in the mesh's coordinates (M, 3), with gaussian noise of std
    ``depth_noise`` along the rays."""
    dirs = camera_rays(eye, target, width, height, fov, up_hint)
    locs, idx = cast(mesh, eye, dirs)
    if depth_noise:
        locs = _add_depth_noise(eye, dirs, locs, idx, depth_noise, rng or np.random.default_rng())
    return locs


# ----------------------------------------------------------------------------- partial


def partial(mesh: trimesh.Trimesh, n_points: int, rng: np.random.Generator, radius: float = 2.5,
            width: int = 160, height: int = 120, fov=None, depth_noise: float = 0.0,
            min_hits: int = MIN_HITS, max_tries: int = MAX_TRIES, return_viewpoint: bool = False,
            view=None):
    """The surface seen by a depth camera from a random viewpoint on a sphere.

    ``radius``: distance of the viewpoint from the bounding-box centre, in bounding radii.
    ``view``: a fixed viewing direction (from the centre toward the camera) instead of a random one.
    ``fov``: vertical field of view in degrees (square pixels), a (fov_x, fov_y) pair, or None to
    fit the bounding sphere with a 5 % margin.  ``depth_noise``: gaussian noise along each ray, in
    bounding radii.  The cloud stays in the mesh's frame (the up vector does not change).
    """
    if not mesh.area > 0:
        raise DatasetError("mesh has no area")
    center = mesh.bounds.mean(axis=0)
    rad = float(np.linalg.norm(mesh.vertices - center, axis=1).max())
    if not rad > 0:
        raise DatasetError("mesh has zero extent")
    if radius <= 1.0:
        raise DatasetError(f"partial scan radius {radius} must exceed 1 bounding radius")
    if fov is None:
        fov = 2 * math.degrees(math.asin(1.0 / radius)) * 1.05
    fixed = view is not None
    for _ in range(max_tries):
        v = np.asarray(view, np.float64) / np.linalg.norm(view) if fixed else random_direction(rng)
        eye = center + v * radius * rad
        dirs = camera_rays(eye, center, width, height, fov)
        locs, idx = cast(mesh, eye, dirs)
        if len(locs) >= min_hits:
            locs = _add_depth_noise(eye, dirs, locs, idx, depth_noise * rad, rng)
            pts = normalize_cloud(resample(locs, n_points, rng))
            return (pts, v) if return_viewpoint else pts
        if fixed:
            break
    raise DatasetError(f"partial scan: fewer than {min_hits} hits from {max_tries} viewpoints")


# ----------------------------------------------------------------------------- single


def single(mesh: trimesh.Trimesh, n_points: int, rng: np.random.Generator, up=(0.0, 0.0, 1.0),
           rotation="hemisphere", viewpoint=(0.0, 0.0, 1.5), object_radius: float = 0.5,
           width: int = 320, height: int = 240, fov=(57.0, 43.0), depth_noise: float = 0.0,
           min_hits: int = MIN_HITS, max_tries: int = MAX_TRIES, return_rotation: bool = False):
    """A Kinect-like single scan of the mesh in a random pose, from a fixed viewpoint.

    The mesh is centred on its mass centre, scaled so that its farthest vertex is at
    ``object_radius``, rotated by ``R = random_rotation(rng, rotation)`` and scanned from
    ``viewpoint`` looking at the origin (image ``width`` x ``height``, ``fov`` in degrees as a
    (horizontal, vertical) pair or a vertical scalar).  ``depth_noise``: gaussian noise along each
    ray, in the scene's units (object radius ``object_radius``).

    Returns ``(points, R @ up)`` (and ``R`` when ``return_rotation``).
    """
    if not mesh.area > 0:
        raise DatasetError("mesh has no area")
    c = mass_center(mesh)
    rad = float(np.linalg.norm(mesh.vertices - c, axis=1).max())
    if not rad > 0:
        raise DatasetError("mesh has zero extent")
    s = object_radius / rad
    eye_w = np.asarray(viewpoint, np.float64)
    if np.linalg.norm(eye_w) <= object_radius:
        raise DatasetError("single scan: the viewpoint lies inside the object's bounding sphere")
    dirs_w = camera_rays(eye_w, np.zeros(3), width, height, fov, up_hint=(0.0, 1.0, 0.0))
    up = np.asarray(up, np.float64)
    for _ in range(max_tries):
        R = random_rotation(rng, rotation)
        # world p_w = s R (p_m - c): cast in the mesh frame, so the mesh's BVH is reused
        eye_m = R.T @ eye_w / s + c
        dirs_m = dirs_w @ R  # rows: R^T d
        locs_m, idx = cast(mesh, eye_m, dirs_m)
        if len(locs_m) >= min_hits:
            locs_w = s * (locs_m - c) @ R.T
            locs_w = _add_depth_noise(eye_w, dirs_w, locs_w, idx, depth_noise, rng)
            pts = normalize_cloud(resample(locs_w, n_points, rng))
            u = R @ up
            u = (u / np.linalg.norm(u)).astype(np.float32)
            return (pts, u, R) if return_rotation else (pts, u)
        if not isinstance(rotation, str) or rotation == "none":
            break  # a fixed pose: another try would see the same
    raise DatasetError(f"single scan: fewer than {min_hits} hits in {max_tries} poses")


# ----------------------------------------------------------------------------- one entry point


def make_cloud(mesh: trimesh.Trimesh, scan: str, n_points: int, rng: np.random.Generator,
               up=(0.0, 0.0, 1.0), **scan_params):
    """One cloud of ``scan`` type from an upright mesh whose up axis is ``up``.

    Returns ``(points (N, 3) float32, up (3,) float32)``.  ``scan_params`` go to ``partial`` or
    ``single`` (e.g. ``depth_noise``, ``fov``, ``width``, ``height``, ``rotation``).
    """
    up = np.asarray(up, np.float32)
    if scan == "complete":
        if scan_params:
            raise DatasetError(f"complete scans take no parameters, got {sorted(scan_params)}")
        return complete(mesh, n_points, rng), up
    if scan == "partial":
        return partial(mesh, n_points, rng, **scan_params), up
    if scan == "single":
        pts, u = single(mesh, n_points, rng, up=up, **scan_params)
        return pts, u
    raise DatasetError(f"unknown scan type {scan!r}; expected one of {SCAN_TYPES}")
