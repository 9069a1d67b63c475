"""The MuJoCo scene: a table, one object built from a trimesh mesh, and the parallel-jaw gripper.

Object
------
``prepare_object`` takes an upright mesh (+Z up, metres) and returns an ``ObjectModel``: the mesh
scaled to fit the gripper (``fit_scale``), put in its body frame (lowest point at z = 0, centred
in x/y), its convex collision pieces and its mass properties.

- Collision: ``"hull"`` (the convex hull: bottles, cabinets, any convex shape) or ``"coacd"`` (a
  convex decomposition by the ``coacd`` package, for concave shapes: mugs, cups, lamps).
  ``"auto"`` picks by category (``CONCAVE_CATEGORIES``).  Without ``coacd`` installed, ``"coacd"``
  falls back to the hull and says so (``ObjectModel.collision`` records what was used).
  Decompositions are cached on disk (``decomposition_cache()``), keyed by the mesh's bytes.
- Mass and inertia: from trimesh, on the collision pieces (watertight convex solids; the
  procedural meshes are unions of overlapping open parts whose own volume is meaningless), at
  ``DENSITY``.  The visual geom is the original mesh (no collision, no mass).

Meshes go into the MJCF as binary STL exported by trimesh, passed to MuJoCo as in-memory assets.

Scene
-----
The table top is the plane z = ``TABLE_TOP``; the object is dropped lying on its side near
``PICK_XY`` and settles (``settle``); ``PLACE_XY`` is where it is set down.  The gripper comes from
``assets/gripper.xml`` (merged into the scene's MJCF).

Solver: ``timestep`` 2 ms, ``implicitfast``, elliptic friction cones with ``impratio`` 10 (less
slip in the grasp), Newton with 50 iterations.  Finger pads: ``condim`` 4 (torsional friction),
friction 1.5; object and table: ``condim`` 4, friction 0.9 and 0.8 (MuJoCo takes the larger of
the two geoms' values).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import trimesh

#: density of the objects (kg/m³): a 25 cm water bottle of 7 cm weighs about 0.3 kg
DENSITY = 300.0
TABLE_TOP = 0.0
TABLE_HALF = (0.45, 0.55, 0.025)
PICK_XY = (0.0, 0.0)
PLACE_XY = (0.0, 0.32)
TIMESTEP = 0.002
#: physics steps per control step (20 ms)
SUBSTEPS = 10
CONCAVE_CATEGORIES = frozenset({"mug", "cup", "lamp"})
#: scaling per category: (largest extent, axes, width): the largest extent at most the first (m),
#: and the extent along ``axes`` ("xy": the narrower of x and y) at most ``width``.  That extent
#: is what the gripper closes across once the object lies on its side (``lying_rotation`` turns
#: the object's z to the horizontal and keeps x horizontal): a bottle's or cup's diameter, a mug's
#: body without its handle (y), a cabinet's width (x), a lamp's shade (xy, as a cup's rim: a shade
#: wider than the gripper's opening, over a stem it hides, left the real lamps with no grasp at all)
SIZE_LIMITS = {"bottle": (0.28, "xy", 0.075), "mug": (0.14, "y", 0.075), "cup": (0.16, "xy", 0.08),
               "lamp": (0.26, "xy", 0.08), "cabinet": (0.16, "x", 0.075)}
DEFAULT_SIZE_LIMITS = (0.28, "xy", 0.075)
#: CoACD settings (fast enough on 2 cores: about 5-15 s per mesh)
COACD_PARAMS = dict(threshold=0.08, max_convex_hull=12, preprocess_resolution=30, resolution=1000,
                    mcts_iterations=60, mcts_max_depth=2, mcts_nodes=10, seed=0)

GRIPPER_XML = Path(__file__).resolve().parents[2] / "assets" / "gripper.xml"
GRIPPER_GEOMS = ("palm", "finger_left", "finger_right")


class GraspError(RuntimeError):
    """A problem with the grasp-and-place set-up (a bad mesh, a missing asset, no scan...)."""


# ----------------------------------------------------------------------------- rotations


def quat_from_mat(R: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of a rotation matrix."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, np.float64).reshape(9))
    return q


def mat_from_quat(q) -> np.ndarray:
    import mujoco

    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, np.float64))
    return R.reshape(3, 3)


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], np.float64)


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], np.float64)


# ----------------------------------------------------------------------------- objects


@dataclasses.dataclass
class ObjectModel:
    """An object ready for the scene, in its body frame (+Z is its up axis)."""

    name: str
    category: str
    mesh: trimesh.Trimesh  # the visual mesh (true geometry, ray-cast by the scanner)
    pieces: list  # convex collision pieces (trimesh.Trimesh)
    collision: str  # "hull" | "coacd" | "hull (coacd unavailable)"
    mass: float
    com: np.ndarray  # (3,)
    inertia: np.ndarray  # (3, 3) about the centre of mass
    scale: float

    @property
    def extents(self) -> np.ndarray:
        return np.asarray(self.mesh.extents)


def fit_scale(mesh: trimesh.Trimesh, category: str = "") -> float:
    """The scale (at most 1) that keeps the mesh within its category's ``SIZE_LIMITS``."""
    ext = np.asarray(mesh.extents, np.float64)
    if not np.all(np.isfinite(ext)) or ext.max() <= 0:
        raise GraspError("mesh has zero extent")
    max_extent, axes, max_width = SIZE_LIMITS.get(category, DEFAULT_SIZE_LIMITS)
    s = min(1.0, max_extent / ext.max())
    if axes is not None:
        w = {"x": ext[0], "y": ext[1], "xy": min(ext[0], ext[1])}[axes]
        s = min(s, max_width / max(w, 1e-9))
    return float(s)


def decomposition_cache() -> str:
    root = os.environ.get("UPRIGHT_JAX_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "upright_jax"))
    return os.path.join(root, "grasp_coacd")


def _mesh_key(mesh: trimesh.Trimesh, params: dict) -> str:
    h = hashlib.blake2b(digest_size=12)
    h.update(np.ascontiguousarray(mesh.vertices, np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, np.int64).tobytes())
    h.update(repr(sorted(params.items())).encode())
    return h.hexdigest()


def coacd_available() -> bool:
    try:
        import coacd  # noqa: F401
    except Exception:  # noqa: BLE001 - any import problem means "not available"
        return False
    return True


def coacd_pieces(mesh: trimesh.Trimesh, params: dict | None = None, cache: str | None = "default") -> list:
    """Convex pieces of ``mesh`` by CoACD (cached on disk by the mesh's bytes and the parameters)."""
    from ..data.dataset import atomic_write

    params = dict(COACD_PARAMS if params is None else params)
    path = None
    if cache:
        d = decomposition_cache() if cache == "default" else cache
        path = os.path.join(d, _mesh_key(mesh, params) + ".npz")
        if os.path.exists(path):
            with np.load(path) as z:
                n = int(z["n"])
                return [trimesh.Trimesh(z[f"v{i}"], z[f"f{i}"], process=False) for i in range(n)]
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)),
                            **params)
    pieces = [trimesh.Trimesh(v, f, process=True).convex_hull for v, f in parts]
    pieces = [p for p in pieces if p.volume > 1e-10]
    if not pieces:
        raise GraspError("CoACD returned no solid piece")
    if path:
        def _write(tmp):
            arrays = {"n": np.asarray(len(pieces))}
            for i, p in enumerate(pieces):
                arrays[f"v{i}"], arrays[f"f{i}"] = np.asarray(p.vertices), np.asarray(p.faces)
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)

        atomic_write(path, _write)
    return pieces


def mass_properties(pieces: list, density: float = DENSITY):
    """``(mass, com (3,), inertia (3, 3) about the com)`` of the union of convex pieces (their
    overlaps, small for CoACD pieces, are counted twice)."""
    m_tot, mc = 0.0, np.zeros(3)
    parts = []
    for p in pieces:
        v = float(p.volume)
        if not v > 0:
            continue
        m = density * v
        c = np.asarray(p.center_mass, np.float64)
        I = np.asarray(p.moment_inertia, np.float64) * density  # about its own com, density 1 -> density
        parts.append((m, c, I))
        m_tot += m
        mc += m * c
    if not m_tot > 0:
        raise GraspError("the collision pieces have no volume")
    com = mc / m_tot
    inertia = np.zeros((3, 3))
    for m, c, I in parts:
        d = c - com
        inertia += I + m * (d @ d * np.eye(3) - np.outer(d, d))
    return m_tot, com, inertia


def body_mesh(mesh: trimesh.Trimesh, category: str = "", scale: float | None = None):
    """``(mesh in its body frame, scale)``: scaled by ``fit_scale`` (or ``scale``), lowest point at
    z = 0, bounding box centred in x/y."""
    s = fit_scale(mesh, category) if scale is None else float(scale)
    v = np.asarray(mesh.vertices, np.float64) * s
    lo, hi = v.min(0), v.max(0)
    v = v - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    return trimesh.Trimesh(v, np.asarray(mesh.faces), process=False), s


def needs_decomposition(mesh: trimesh.Trimesh, category: str = "", collision: str = "auto") -> bool:
    """Whether ``prepare_object`` would run CoACD (not cached yet) for this mesh."""
    if collision == "auto":
        collision = "coacd" if category in CONCAVE_CATEGORIES else "hull"
    if collision != "coacd" or not coacd_available():
        return False
    vis, _ = body_mesh(mesh, category)
    return not os.path.exists(os.path.join(decomposition_cache(), _mesh_key(vis, dict(COACD_PARAMS)) + ".npz"))


def prepare_object(mesh: trimesh.Trimesh, name: str = "object", category: str = "", collision: str = "auto",
                   scale: float | None = None, density: float = DENSITY, cache: str | None = "default") -> ObjectModel:
    """An upright mesh (+Z up, metres) as an ``ObjectModel`` (see the module docstring)."""
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise GraspError(f"{name}: expected a trimesh.Trimesh with faces")
    if not np.all(np.isfinite(mesh.vertices)):
        raise GraspError(f"{name}: the mesh has NaN or inf vertices")
    vis, s = body_mesh(mesh, category, scale)
    if collision == "auto":
        collision = "coacd" if category in CONCAVE_CATEGORIES else "hull"
    if collision == "coacd" and not coacd_available():
        pieces, used = [vis.convex_hull], "hull (coacd unavailable)"
    elif collision == "coacd":
        pieces, used = coacd_pieces(vis, cache=cache), "coacd"
    elif collision == "hull":
        pieces, used = [vis.convex_hull], "hull"
    else:
        raise GraspError(f"unknown collision {collision!r}; expected auto, hull or coacd")
    mass, com, inertia = mass_properties(pieces, density)
    return ObjectModel(name, category, vis, pieces, used, mass, com, inertia, s)


# ----------------------------------------------------------------------------- MJCF


def _stl(mesh: trimesh.Trimesh) -> bytes:
    return trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).export(file_type="stl")


def _fmt(a) -> str:
    return " ".join(f"{float(x):.9g}" for x in np.ravel(a))


def gripper_tree(path=GRIPPER_XML) -> ET.Element:
    path = Path(path)
    if not path.exists():
        raise GraspError(f"{path}: the gripper's MJCF is missing")
    return ET.parse(path).getroot()


def scene_xml(obj: ObjectModel, gripper_path=GRIPPER_XML, noslip_iterations: int = 0):
    """``(xml string, assets dict)`` of the scene with ``obj`` (at the origin; ``drop_pose`` puts it
    on the table)."""
    assets = {"object_vis.stl": _stl(obj.mesh)}
    for i, p in enumerate(obj.pieces):
        assets[f"object_col{i}.stl"] = _stl(p)
    I = obj.inertia
    eig = np.linalg.eigvalsh(I)
    if eig.min() <= 0:
        raise GraspError(f"{obj.name}: the inertia is not positive definite")
    tx, ty, tz = TABLE_HALF
    root = ET.fromstring(f"""
<mujoco model="grasp_place">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{TIMESTEP}" integrator="implicitfast" cone="elliptic" impratio="10" solver="Newton"
          iterations="50" ls_iterations="20" noslip_iterations="{int(noslip_iterations)}"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
  </visual>
  <default>
    <default class="object">
      <geom type="mesh" condim="4" friction="0.9 0.01 0.0001" solref="0.004 1" solimp="0.95 0.99 0.001"
            rgba="0.2 0.6 0.9 0.0" group="3"/>
    </default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.78 0.70" rgb2="0.74 0.70 0.62" width="256" height="256"/>
    <material name="table" texture="grid" texrepeat="6 6" reflectance="0.05"/>
    <mesh name="object_vis" file="object_vis.stl" inertia="shell"/>
    {"".join(f'<mesh name="object_col{i}" file="object_col{i}.stl" inertia="convex"/>' for i in range(len(obj.pieces)))}
  </asset>
  <worldbody>
    <light name="key" pos="0.3 -0.6 1.4" dir="-0.2 0.4 -1" diffuse="0.6 0.6 0.6" castshadow="true"/>
    <geom name="table" type="box" size="{tx} {ty} {tz}" pos="0 0.1 {TABLE_TOP - tz}" material="table"
          condim="4" friction="0.8 0.005 0.0001" solref="0.004 1" solimp="0.95 0.99 0.001"/>
    <body name="object" pos="0 0 0.5">
      <freejoint name="object_free"/>
      <inertial pos="{_fmt(obj.com)}" mass="{obj.mass:.9g}"
                fullinertia="{_fmt([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}"/>
      <geom name="object_vis" type="mesh" mesh="object_vis" contype="0" conaffinity="0" group="1"
            rgba="0.25 0.55 0.85 1"/>
      {"".join(f'<geom name="object_col{i}" class="object" mesh="object_col{i}"/>' for i in range(len(obj.pieces)))}
    </body>
  </worldbody>
</mujoco>""")
    g = gripper_tree(gripper_path)
    for section in ("default", "worldbody", "contact", "equality", "actuator", "asset"):
        src = g.find(section)
        if src is None:
            continue
        dst = root.find(section)
        if dst is None:
            dst = ET.SubElement(root, section)
        for child in list(src):
            dst.append(child)
    return ET.tostring(root, encoding="unicode"), assets


# ----------------------------------------------------------------------------- scene


class Scene:
    """A compiled model of the scene with the ids an episode needs.  One ``Scene`` per object; the
    model is shared read-only by the episodes (one ``MjData`` each, any thread)."""

    def __init__(self, obj: ObjectModel, gripper_path=GRIPPER_XML, noslip_iterations: int = 0):
        import mujoco

        xml, assets = scene_xml(obj, gripper_path, noslip_iterations)
        try:
            self.model = mujoco.MjModel.from_xml_string(xml, assets)
        except ValueError as e:
            raise GraspError(f"{obj.name}: MuJoCo could not compile the scene: {e}") from e
        m = self.model
        self.obj = obj
        self.xml = xml
        name = lambda t, n: mujoco.mj_name2id(m, t, n)  # noqa: E731
        B, G, J = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_JOINT
        self.object_body = name(B, "object")
        self.hand_body = name(B, "hand")
        self.mocap = int(m.body_mocapid[name(B, "gripper_target")])
        self.table_geom = name(G, "table")
        self.gripper_geoms = np.array([name(G, n) for n in GRIPPER_GEOMS])
        self.pad_geoms = self.gripper_geoms[1:]
        self.object_geoms = np.array([name(G, f"object_col{i}") for i in range(len(obj.pieces))])
        self.object_qpos = int(m.jnt_qposadr[name(J, "object_free")])
        self.object_qvel = int(m.jnt_dofadr[name(J, "object_free")])
        self.hand_qpos = int(m.jnt_qposadr[name(J, "hand_free")])
        self.hand_qvel = int(m.jnt_dofadr[name(J, "hand_free")])
        self.finger_qpos = [int(m.jnt_qposadr[name(J, n)]) for n in ("finger_left", "finger_right")]
        self.finger_range = (float(m.jnt_range[name(J, "finger_left")][0]), float(m.jnt_range[name(J, "finger_left")][1]))
        self.ctrl_range = tuple(float(x) for x in m.actuator_ctrlrange[0])
        if min(self.gripper_geoms.min(), self.object_geoms.min(), self.table_geom, self.mocap) < 0:
            raise GraspError(f"{gripper_path}: the gripper lacks a named part ({GRIPPER_GEOMS})")

    # -- state helpers

    def new_data(self):
        import mujoco

        d = mujoco.MjData(self.model)
        self.park_gripper(d)
        return d

    def park_gripper(self, d, pos=(0.0, -0.35, 0.6)):
        """Put the gripper out of the way, open."""
        self.set_hand(d, np.asarray(pos, np.float64), np.eye(3), opening=self.finger_range[1])

    def set_hand(self, d, pos, R, opening: float | None = None):
        """Teleport hand and mocap to the TCP pose (pos, R), zero its velocity; set the fingers."""
        q = quat_from_mat(R)
        d.mocap_pos[self.mocap], d.mocap_quat[self.mocap] = pos, q
        d.qpos[self.hand_qpos:self.hand_qpos + 3] = pos
        d.qpos[self.hand_qpos + 3:self.hand_qpos + 7] = q
        d.qvel[self.hand_qvel:self.hand_qvel + 6] = 0
        if opening is not None:
            for a in self.finger_qpos:
                d.qpos[a] = opening
            d.ctrl[0] = opening

    def set_object(self, d, pos, R):
        d.qpos[self.object_qpos:self.object_qpos + 3] = pos
        d.qpos[self.object_qpos + 3:self.object_qpos + 7] = quat_from_mat(R)
        d.qvel[self.object_qvel:self.object_qvel + 6] = 0

    def object_pose(self, d):
        """(pos (3,), R (3, 3)) of the object's body frame."""
        return d.xpos[self.object_body].copy(), d.xmat[self.object_body].reshape(3, 3).copy()

    def hand_pose(self, d):
        return d.xpos[self.hand_body].copy(), d.xmat[self.hand_body].reshape(3, 3).copy()

    def object_up(self, d) -> np.ndarray:
        return d.xmat[self.object_body].reshape(3, 3)[:, 2].copy()

    def world_mesh(self, d) -> trimesh.Trimesh:
        """The object's visual mesh at its current pose (world coordinates)."""
        p, R = self.object_pose(d)
        return trimesh.Trimesh(self.obj.mesh.vertices @ R.T + p, self.obj.mesh.faces, process=False)

    def contacts(self, d):
        """(ncon, 2) geom ids of the active contacts."""
        n = d.ncon
        if n == 0:
            return np.zeros((0, 2), np.int64)
        return np.asarray(d.contact.geom[:n]).reshape(n, 2)

    def touching(self, d, a, b) -> bool:
        """Whether any geom of the set ``a`` touches any of ``b`` (within the contact margin)."""
        c = self.contacts(d)
        if len(c) == 0:
            return False
        a, b = np.atleast_1d(a), np.atleast_1d(b)
        ia, ib = np.isin(c, a), np.isin(c, b)
        return bool(np.any((ia[:, 0] & ib[:, 1]) | (ia[:, 1] & ib[:, 0])))

    def opening(self, d) -> float:
        """The gap between the pads (m)."""
        return float(d.qpos[self.finger_qpos[0]] + d.qpos[self.finger_qpos[1]])


def build_scene(mesh_or_obj, name: str = "object", category: str = "", collision: str = "auto",
                scale: float | None = None, **kw) -> Scene:
    """A ``Scene`` from a trimesh mesh (upright, +Z up, metres) or a prepared ``ObjectModel``."""
    obj = mesh_or_obj if isinstance(mesh_or_obj, ObjectModel) else prepare_object(
        mesh_or_obj, name, category, collision, scale)
    return Scene(obj, **kw)


# ----------------------------------------------------------------------------- drop and settle


def lying_rotation(theta_deg: float) -> np.ndarray:
    """The object on its side (its up axis turned to -Y), then turned about the vertical by θ."""
    return rot_z(math.radians(theta_deg)) @ rot_x(math.pi / 2)


def drop_pose(obj: ObjectModel, R: np.ndarray, xy=PICK_XY, gap: float = 0.005):
    """The body position that puts the object's lowest point ``gap`` above the table with its
    bounding box centred over ``xy``."""
    pts = np.concatenate([np.asarray(p.vertices) for p in obj.pieces]) @ R.T
    lo, hi = pts.min(0), pts.max(0)
    return np.array([xy[0] - (lo[0] + hi[0]) / 2, xy[1] - (lo[1] + hi[1]) / 2, TABLE_TOP + gap - lo[2]])


def settle(scene: Scene, d, min_time: float = 0.6, max_time: float = 4.0, v_tol: float = 0.01,
           w_tol: float = 0.05) -> bool:
    """Step until the object is at rest (linear speed < ``v_tol`` m/s and angular < ``w_tol``
    rad/s for 0.2 s, after ``min_time``) or ``max_time``; returns whether it came to rest."""
    import mujoco

    m = scene.model
    still = 0.0
    dt = m.opt.timestep * SUBSTEPS
    t0 = d.time
    while d.time - t0 < max_time:
        mujoco.mj_step(m, d, nstep=SUBSTEPS)
        v = d.qvel[scene.object_qvel:scene.object_qvel + 6]
        ok = np.linalg.norm(v[:3]) < v_tol and np.linalg.norm(v[3:]) < w_tol
        still = still + dt if ok else 0.0
        if d.time - t0 >= min_time and still >= 0.2:
            return True
    return False


def dropped(scene: Scene, theta_deg: float, seed_offset: float = 0.0):
    """A fresh ``MjData`` with the object dropped lying down, turned by θ, and settled.
    Returns ``(data, settled)``."""
    import mujoco

    d = scene.new_data()
    R = lying_rotation(theta_deg + seed_offset)
    scene.set_object(d, drop_pose(scene.obj, R), R)
    mujoco.mj_forward(scene.model, d)
    ok = settle(scene, d)
    return d, ok
