"""Perception: one partial scan of the object on the table, normals from the scan, and the up
estimators.

Scan (``scan_object``): a pinhole depth camera (``CAMERA``: above and in front of the table,
looking at the pick point) ray-casts the object's true mesh at its settled pose with
``upright_jax.data.scans`` (``camera_rays`` + the mesh's ray intersector), keeps the hits on the
object (a segmented depth image), adds gaussian depth noise along the rays and back-projects to
world points.  The mesh's face normals at the hits are kept for the labelled oracle mode.

Normals (``estimate_normals``): PCA of the k nearest neighbours (``scipy.spatial.cKDTree``),
turned toward the camera (a visible surface faces the camera, so that is its outward side).

Up estimators: callables ``estimator(scans) -> (B, 3)`` unit up vectors in the world frame.
``ModelUp`` (the trained agent, batched through one jitted call), ``TruthUp`` (the object's true
up at scan time: separates estimator error from grasp and placement error) and ``PCAUp`` (the
scan's axis of greatest spread, signed so that more points lie below the centroid: a bottle's
body is below its neck).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import trimesh

from ..data.scans import camera_rays
from .scene import PICK_XY, TABLE_TOP, GraspError

#: the scanning camera: position, look-at point, image size and vertical field of view (degrees)
CAMERA = dict(eye=(PICK_XY[0] - 0.42, PICK_XY[1] - 0.12, TABLE_TOP + 0.40),
              target=(PICK_XY[0], PICK_XY[1], TABLE_TOP + 0.04), width=320, height=240, fov=45.0)
DEPTH_NOISE = 0.001  # m, along the ray
NORMAL_K = 20
MIN_POINTS = 64


@dataclasses.dataclass
class Scan:
    points: np.ndarray  # (M, 3) world
    normals: np.ndarray  # (M, 3) estimated from the scan, toward the camera
    mesh_normals: np.ndarray  # (M, 3) the hit faces' normals (oracle)
    eye: np.ndarray  # (3,)
    true_up: np.ndarray  # (3,) the object's up at scan time (for TruthUp and the records)
    variation: np.ndarray = None  # (M,) surface variation of the scan's normals (edges: high)

    def __len__(self):
        return len(self.points)


def estimate_normals(points: np.ndarray, eye, k: int = NORMAL_K, return_variation: bool = False):
    """Unit normals by PCA of each point's k nearest neighbours, oriented toward ``eye``; with
    ``return_variation`` also the surface variation ``λ_min / Σλ`` (0 on a plane, high at edges
    and corners, where the normal is unreliable)."""
    from scipy.spatial import cKDTree

    P = np.asarray(points, np.float64)
    if len(P) < 3:
        raise GraspError("too few points for normals")
    k = min(k, len(P))
    _, idx = cKDTree(P).query(P, k=k)
    nb = P[idx]  # (M, k, 3)
    c = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("mki,mkj->mij", c, c)
    w, v = np.linalg.eigh(cov)
    n = v[:, :, 0]
    flip = np.einsum("ij,ij->i", n, np.asarray(eye, np.float64) - P) < 0
    n[flip] *= -1
    if return_variation:
        return n, w[:, 0] / np.maximum(w.sum(1), 1e-30)
    return n


def scan_object(mesh_world: trimesh.Trimesh, true_up=None, camera: dict | None = None,
                depth_noise: float = DEPTH_NOISE, rng: np.random.Generator | None = None,
                max_points: int = 3000, k: int = NORMAL_K) -> Scan:
    """The segmented partial scan of the object (its mesh in world coordinates)."""
    cam = dict(CAMERA, **(camera or {}))
    rng = rng or np.random.default_rng(0)
    eye = np.asarray(cam["eye"], np.float64)
    dirs = camera_rays(eye, cam["target"], int(cam["width"]), int(cam["height"]), float(cam["fov"]))
    origins = np.broadcast_to(eye, dirs.shape)
    locs, idx_ray, idx_tri = mesh_world.ray.intersects_location(np.ascontiguousarray(origins), dirs,
                                                                multiple_hits=False)
    locs = np.asarray(locs, np.float64)
    fn = np.asarray(mesh_world.face_normals)[np.asarray(idx_tri)]
    return finish_scan(locs, dirs[idx_ray], fn, eye, true_up, depth_noise, rng, max_points, k)


def finish_scan(locs, dirs_hit, fn, eye, true_up, depth_noise, rng, max_points, k) -> Scan:
    """A scan from the camera's hits: ``locs`` (N, 3), the rays that hit (``dirs_hit``) and the faces'
    normals there (``fn``): depth noise along the rays, the normals turned to the side the camera saw,
    estimated normals, at most ``max_points`` kept (``scan_object`` and ``depth.scan_scene``)."""
    if len(locs) < MIN_POINTS:
        raise GraspError(f"the scan saw only {len(locs)} points of the object (need {MIN_POINTS})")
    if depth_noise:
        locs = locs + rng.normal(0.0, depth_noise, size=(len(locs), 1)) * dirs_hit
    fn = np.asarray(fn, np.float64).copy()
    fn[np.einsum("ij,ij->i", fn, eye - locs) < 0] *= -1  # the side the camera saw
    normals, var = estimate_normals(locs, eye, k, return_variation=True)
    if len(locs) > max_points:
        keep = rng.choice(len(locs), size=max_points, replace=False)
        locs, normals, fn, var = locs[keep], normals[keep], fn[keep], var[keep]
    up = np.zeros(3) if true_up is None else np.asarray(true_up, np.float64)
    return Scan(locs, normals, fn, eye, up, var)


# ----------------------------------------------------------------------------- estimators


def _unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


class TruthUp:
    """The ground truth: the object's up axis at scan time."""

    name = "ground truth"

    def __call__(self, scans):
        return np.stack([_unit(s.true_up) for s in scans])


class PCAUp:
    """The PCA-axis baseline: the axis of greatest spread of the scan, pointing away from the side
    that holds more of the points (``orient.geometry.pca_up(axis="greatest", sign="below")``)."""

    name = "PCA axis"

    def __call__(self, scans):
        out = []
        for s in scans:
            p = np.asarray(s.points, np.float64)
            c = p - p.mean(0)
            _, v = np.linalg.eigh(c.T @ c)
            a = v[:, -1]
            if np.median(c @ a) > 0:  # more points above the centroid along a: a points down
                a = -a
            out.append(a)
        return np.stack(out)


class ModelUp:
    """The trained agent on the scan alone, all scans through one jitted, vmapped call.

    ``backend="orient"``: ``upright_jax.orient.Orienter`` (the project's orient API: each scan
    resampled to the model's ``n_points`` ``tta`` times, normalised, oriented by greedy rollouts
    started from the frame the model was trained from, the copies combined robustly).
    ``backend="local"``: the same here with ``eval.load_model``, ``env.init_state`` +
    ``env.start_state`` (the PCA frame and its ``tta`` sign variants, or ``tta`` spins about z for
    a model that starts from the input frame), ``data.dataset.normalize_cloud`` and
    ``a2c.rollout(greedy=True)``, combined by ``models.robust_mean``.  ``"auto"``: the orient API
    when it imports and loads the checkpoint, else local."""

    name = "model"

    def __init__(self, checkpoint: str, which: str = "best", tta: int = 4, seed: int = 0, backend: str = "auto",
                 batch: int = 64):
        if backend not in ("auto", "orient", "local"):
            raise GraspError(f"unknown backend {backend!r}; expected auto, orient or local")
        self.checkpoint, self.which, self.tta, self.seed, self.batch = checkpoint, which, max(1, int(tta)), seed, batch
        self.backend = backend
        self._loaded = None

    def describe(self) -> dict:
        L = self._load()
        return {"checkpoint": str(self.checkpoint), "dir": str(L["dir"]), "tta": self.tta,
                "start": L["start"],
                "backend": L["backend"], "n_points": L["n_points"], "note": L.get("note", "")}

    def _load(self):
        if self._loaded is not None:
            return self._loaded
        import os

        if not self.checkpoint or not os.path.exists(self.checkpoint):
            raise GraspError(f"{self.checkpoint}: no such checkpoint (pass --checkpoint RUN_DIR or a checkpoint "
                             "folder; the shipped model is assets/models/orient)")
        note = ""
        if self.backend in ("auto", "orient"):
            try:
                from ..orient import Orienter

                o = Orienter(checkpoint=self.checkpoint, which=self.which, tta=self.tta, seed=self.seed,
                             batch_size=self.batch)
                pr = o.predictor
                self._loaded = dict(backend="orient", orienter=o, dir=getattr(pr, "checkpoint", self.checkpoint),
                                    start=getattr(getattr(pr, "env_params", None), "start", "?"), n_points=o.n_points)
                return self._loaded
            except Exception as e:  # noqa: BLE001 - auto: fall back to the local path, and say why
                if self.backend == "orient":
                    raise GraspError(f"the orient API could not load {self.checkpoint}: {e}") from e
                note = f"orient API unavailable ({type(e).__name__}: {e}); local inference"
        from ..eval import load_model

        config, network, env_params, params, d = load_model(self.checkpoint, self.which)
        self._loaded = dict(backend="local", network=network, env_params=env_params, params=params, dir=d,
                            start=getattr(env_params, "start", "identity"), n_points=int(config["env"]["n_points"]),
                            fn=_make_local(network, env_params, self.tta), note=note)
        return self._loaded

    def __call__(self, scans):
        L = self._load()
        if L["backend"] == "orient":
            res = L["orienter"].orient_clouds([np.asarray(s.points, np.float64) for s in scans])
            return np.stack([_unit(r.up) for r in res])
        from ..data.dataset import normalize_cloud, resample

        n = L["n_points"]
        rng = np.random.default_rng(self.seed)
        clouds = np.stack([normalize_cloud(resample(np.asarray(s.points), n, rng)) for s in scans])
        out = []
        b = self.batch
        for i in range(0, len(clouds), b):
            chunk = clouds[i:i + b]
            pad = np.concatenate([chunk, np.repeat(chunk[-1:], b - len(chunk), 0)]) if len(chunk) < b else chunk
            out.append(np.asarray(L["fn"](L["params"], pad))[:len(chunk)])
        return _unit(np.concatenate(out).astype(np.float64))


def _make_local(network, env_params, tta: int):
    import jax
    import jax.numpy as jnp

    from .. import env as E
    from ..a2c import rollout
    from ..models import robust_mean, spin_z

    @jax.jit
    def run(params, clouds):
        b = clouds.shape[0]
        up0 = jnp.broadcast_to(E.Z, (b, 3))
        preds = []
        for k in range(tta):
            if env_params.start == "pca":
                s = jax.vmap(E.init_state)(clouds, up0)
                s = jax.vmap(E.start_state, in_axes=(0, None, None))(s, env_params, k % 4)
                final, _, _ = rollout(network, params, env_params, jax.random.PRNGKey(0), jax.vmap(E.observe)(s), s,
                                      greedy=True)
                preds.append(final.up_pred)
            else:
                A = spin_z(k, tta)
                s = jax.vmap(E.init_state)(clouds @ A.T, up0)
                final, _, _ = rollout(network, params, env_params, jax.random.PRNGKey(0), jax.vmap(E.observe)(s), s,
                                      greedy=True)
                preds.append(final.up_pred @ A)
        return robust_mean(jnp.stack(preds, axis=1))

    return run


def angle_deg(u, v) -> float:
    return math.degrees(math.acos(float(np.clip(_unit(u) @ _unit(v), -1.0, 1.0))))

