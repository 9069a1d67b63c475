"""Offscreen keyframes of episodes (the paper's Figure 9): scan, grasp, lift, rotate, place, settle.

MuJoCo renders offscreen through EGL or OSMesa, chosen by the ``MUJOCO_GL`` environment variable
*before* ``mujoco`` is first imported (``use_offscreen_gl`` sets a default).  On a CPU-only Debian
machine EGL works through Mesa (``libegl-mesa0``, ``libgl1-mesa-dri``); OSMesa needs
``apt-get install -y libosmesa6`` and ``MUJOCO_GL=osmesa``.
"""

from __future__ import annotations

import os

import numpy as np

from .scene import PICK_XY, PLACE_XY, TABLE_TOP

PHASES = ("scan", "grasp", "lift", "rotate", "place", "settle")


def use_offscreen_gl(default: str = "egl") -> str:
    """Set ``MUJOCO_GL`` to ``default`` unless it is set; returns the value in force."""
    os.environ.setdefault("MUJOCO_GL", default)
    return os.environ["MUJOCO_GL"]


class KeyframeRenderer:
    """Renders a scene from a free camera that follows the object (``follow``) or looks over the
    pick and place points."""

    def __init__(self, model, width: int = 320, height: int = 240, follow_body: int | None = None,
                 distance: float = 0.85):
        import mujoco

        self.mujoco = mujoco
        self.model = model
        self.r = mujoco.Renderer(model, height, width, max_geom=4000)
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        mid = np.array([(PICK_XY[0] + PLACE_XY[0]) / 2, (PICK_XY[1] + PLACE_XY[1]) / 2, TABLE_TOP + 0.13])
        cam.lookat[:] = mid
        cam.distance, cam.azimuth, cam.elevation = (distance if follow_body is not None else 0.9), -150.0, -20.0
        self.cam = cam
        self.follow = follow_body
        self.opt = mujoco.MjvOption()

    def frame(self, d, points=None, up=None, up_origin=None, grasp_keys=None) -> np.ndarray:
        mj = self.mujoco
        if self.follow is not None:
            c = np.array(d.xipos[self.follow], np.float64)
            c[2] = max(c[2], TABLE_TOP + 0.06)
            self.cam.lookat[:] = c
        self.r.update_scene(d, camera=self.cam, scene_option=self.opt)
        scn = self.r.scene
        if points is not None:
            pts = np.asarray(points)
            step = max(1, len(pts) // 1500)
            for p in pts[::step]:
                if scn.ngeom >= scn.maxgeom - 40:
                    break
                mj.mjv_initGeom(scn.geoms[scn.ngeom], mj.mjtGeom.mjGEOM_SPHERE, np.array([0.003, 0, 0]),
                                np.asarray(p, np.float64), np.eye(3).ravel(), np.array([1.0, 0.2, 0.1, 1.0], np.float32))
                scn.ngeom += 1
        if up is not None and up_origin is not None:
            a = np.asarray(up_origin, np.float64)
            b = a + 0.25 * np.asarray(up, np.float64)
            g = scn.geoms[scn.ngeom]
            mj.mjv_initGeom(g, mj.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                            np.array([0.1, 0.8, 0.2, 1.0], np.float32))
            mj.mjv_connector(g, mj.mjtGeom.mjGEOM_ARROW, 0.008, a, b)
            scn.ngeom += 1
        if grasp_keys is not None:
            for p in np.asarray(grasp_keys):
                if scn.ngeom >= scn.maxgeom:
                    break
                mj.mjv_initGeom(scn.geoms[scn.ngeom], mj.mjtGeom.mjGEOM_SPHERE, np.array([0.004, 0, 0]),
                                np.asarray(p, np.float64), np.eye(3).ravel(), np.array([1.0, 0.9, 0.1, 1.0], np.float32))
                scn.ngeom += 1
        return self.r.render().copy()

    def close(self):
        self.r.close()


def label(img: np.ndarray, text: str) -> np.ndarray:
    """The image with ``text`` in its top-left corner (PIL)."""
    from PIL import Image, ImageDraw

    im = Image.fromarray(img)
    dr = ImageDraw.Draw(im)
    dr.rectangle([0, 0, 7 * len(text) + 8, 16], fill=(255, 255, 255))
    dr.text((4, 2), text, fill=(0, 0, 0))
    return np.asarray(im)


def save_strip(rows: list, path: str) -> None:
    """Rows of equally sized frames as one PNG (atomic)."""
    from PIL import Image

    from ..data.dataset import atomic_write

    grid = np.concatenate([np.concatenate(r, axis=1) for r in rows], axis=0)

    def _write(tmp):
        Image.fromarray(grid).save(tmp, format="PNG")

    atomic_write(path, _write)
