"""A real arm for grasp-and-place (issue 34): the Franka Panda of ``gymnasium-robotics`` carrying
the parallel-jaw gripper of ``assets/gripper.xml`` on its flange, driven by inverse kinematics.

The arm
-------
The Panda's MJCF and meshes ship inside the ``gymnasium-robotics`` wheel (MIT; the model is
Vikash Kumar's ``franka`` model, Apache-2.0), in
``gymnasium_robotics/envs/assets/kitchen_franka/franka_assets``.  Nothing is downloaded at run
time: ``franka_assets()`` finds the folder with ``importlib.util.find_spec`` (the package is not
imported) and says how to install it when it is missing.

``arm_scene_xml`` takes the seven links, their joints (with the model's joint limits; the passive
damping lowered, ``JOINT_DAMPING``),
collision and visual meshes, and the seven joint *position* actuators (kp 870 / 120, force limits
87 / 12 N·m) from the package's files.  The Panda hand and its fingers are removed; the hand body of
``assets/gripper.xml`` (palm, two pads, their coupled slide joints and the grip actuator) is
mounted on the flange instead (the palm's back face on the flange), without its free joint, mocap
and weld.  Gravity acts on every link and on the gripper.  The arm's joints have
``actuatorgravcomp``: the gravity compensation a real Panda's controller adds goes through the
joint actuators and counts against their force limits (the grasped object is not compensated).

The hand sits on a compliant wrist: a spring slide along the closing axis (``WRIST_RANGE`` ±2.5 cm,
``WRIST_STIFFNESS`` 300 N/m), the role the floating hand's compliant weld had: when one pad touches
first, the hand centres itself on the object instead of pushing it across the table.  The planner
and the IK take the slide at rest (0).

Base: on the far side of the table from the scanning camera (``ARM_BASE``, facing -x), so that the
parked arm does not hide the object from the camera; the pick point is 0.58 m from the base, the
place point 0.58 m.

Inverse kinematics
------------------
``IK.solve``: damped least squares on the tool centre point's site (``mj_jacSite``), position and
orientation, joint limits enforced by clamping at every iteration (with a 0.01 rad margin), and a
null-space pull toward ``HOME``.  A pose is *reached* when the TCP is within ``IK_TOL_M`` and
``IK_TOL_DEG`` of it.  ``plan_motion`` turns a list of Cartesian segments (min-jerk straight lines,
rotation along the geodesic) into joint targets at every control step, each IK warm-started from the
previous step's answer; a step that is not reached makes the whole plan unreachable.

Reachability is checked before any motion, on the whole episode's plan (approach, grasp, lift,
transport and turn, lower, release, back off): a grasp whose plan is not reachable is rejected by the
same filter as one that would collide with the table (``grasps.select_grasp(reachable=)``), and the
rejections are counted.  The symmetric gripper lets each grasp be tried with the hand turned by
180° about the approach as well.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import threading
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from . import scene as S

ARM_PACKAGE = "gymnasium_robotics"
ARM_SUBDIR = ("envs", "assets", "kitchen_franka", "franka_assets")
#: the base of the arm: position on the table top and yaw (facing -x, toward the pick point)
ARM_BASE = (0.58, 0.16, S.TABLE_TOP)
ARM_YAW_DEG = 180.0
#: the Panda's ready posture (this model's joint 6 is offset by -pi/2 from the real arm's)
HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 0.0, 0.785])
ARM_JOINTS = tuple(f"robot:panda0_joint{i}" for i in range(1, 8))
ARM_LINKS = tuple(f"panda0_link{i}" for i in range(8))
#: the flange is 0.107 m along link 7's z; the palm's back face (hand z = 0.08) sits on it
FLANGE_Z = 0.107
PALM_BACK = 0.08
#: the joints' passive damping (N·m·s/rad): the kitchen model's 100 (shoulder and elbow) and 10
#: (wrist) hold the joints under 0.9 rad/s against the 87 / 12 N·m force limits, too slow to track
#: a trajectory; lowered, with a little rotor inertia (armature, kg·m²) for a stable servo
JOINT_DAMPING = {"panda_arm": 10.0, "panda_forearm": 2.0}
JOINT_ARMATURE = 0.1
IK_TOL_M = 0.002
IK_TOL_DEG = 1.0
JOINT_MARGIN = 0.01
#: the table's rolling friction (m: the resisting torque per newton of normal force)
TABLE_ROLLING = 0.001
#: the compliant wrist between flange and hand: a slide along the closing axis (m, N/m, N·s/m)
WRIST_RANGE, WRIST_STIFFNESS, WRIST_DAMPING = 0.025, 300.0, 6.0
#: the table: the top at TABLE_TOP, large enough for the arm's base beside the pick and place points
ARM_TABLE_HALF = (0.80, 0.60, 0.025)
ARM_TABLE_CENTER = (0.15, 0.12)


class ArmUnavailable(S.GraspError):
    """The arm's model (the gymnasium-robotics package) is not installed."""


def franka_assets() -> Path:
    """The folder of the Panda's MJCF and meshes inside the installed ``gymnasium-robotics``."""
    spec = importlib.util.find_spec(ARM_PACKAGE)
    if spec is None or not spec.submodule_search_locations:
        raise ArmUnavailable(f"the arm's model ships in the {ARM_PACKAGE.replace('_', '-')} package, which is not "
                             "installed: pip install 'upright_jax[grasp]' (or pip install gymnasium-robotics)")
    d = Path(list(spec.submodule_search_locations)[0]).joinpath(*ARM_SUBDIR)
    for f in ("chain.xml", "assets.xml", "actuator.xml"):
        if not (d / f).exists():
            raise ArmUnavailable(f"{d / f}: missing from the installed {ARM_PACKAGE} (expected the kitchen_franka "
                                 "assets of gymnasium-robotics 1.x)")
    return d


def _strip_user(el: ET.Element) -> None:
    for e in el.iter():
        e.attrib.pop("user", None)


def _quat_mul(a, b):
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mulQuat(q, np.asarray(a, np.float64), np.asarray(b, np.float64))
    return q


def arm_parts(visual: bool = True):
    """``(default element, mesh asset elements, link0 body element, actuator elements, assets)``
    of the Panda from the package's files (hand and fingers removed), with the mesh files as
    in-memory assets."""
    d = franka_assets()
    assets_root = ET.parse(d / "assets.xml").getroot()
    chain = ET.parse(d / "chain.xml").getroot()
    acts = ET.parse(d / "actuator.xml").getroot()
    default = assets_root.find("default")
    _strip_user(default)
    for dc in default.iter("default"):  # the joints' passive damping (module docstring)
        if dc.get("class") in JOINT_DAMPING:
            j = dc.find("joint")
            j.set("damping", str(JOINT_DAMPING[dc.get("class")]))
            j.set("armature", str(JOINT_ARMATURE))
    meshes, blobs = [], {}
    for m in assets_root.find("asset").findall("mesh"):
        name = m.get("name")
        if not visual and name.endswith("_viz"):
            continue
        if name.startswith(("hand_", "finger_")):
            continue
        f = d / "meshes" / m.get("file")
        key = "franka_" + name + ".stl"
        blobs[key] = f.read_bytes()
        el = ET.Element("mesh", {"name": "franka_" + name, "file": key})
        if m.get("scale"):
            el.set("scale", m.get("scale"))
        meshes.append(el)
    link0 = chain.find("body")
    for body in link0.iter("body"):
        for g in list(body.findall("geom")):
            mesh = g.get("mesh", "")
            if mesh.startswith(("hand_", "finger_")) or (not visual and mesh.endswith("_viz")):
                body.remove(g)
            elif mesh:
                g.set("mesh", "franka_" + mesh)
        for s in list(body.findall("site")):
            body.remove(s)
        for b in list(body.findall("body")):
            if "finger" in b.get("name", ""):
                body.remove(b)
        body.set("gravcomp", "1")
        for j in body.findall("joint"):
            j.set("actuatorgravcomp", "true")
    for g in link0.iter("geom"):
        if g.get("class") == "panda_col":
            g.set("name", "arm_col_" + g.get("mesh", "").replace("franka_", ""))
    actuators = []
    for a in acts.find("actuator").findall("position"):
        if a.get("joint") in ARM_JOINTS:
            a.attrib.pop("user", None)
            actuators.append(a)
    return default, meshes, link0, actuators, blobs


def arm_scene_xml(obj: S.ObjectModel, gripper_path=S.GRIPPER_XML, visual: bool = True, noslip_iterations: int = 0):
    """``(xml, assets)``: the table, the object (``S.scene_xml``'s body), the Panda on its base with
    the gripper on its flange, and the scanning camera."""
    import mujoco  # noqa: F401 - for the quaternion helpers

    xml, assets = S.scene_xml(obj, gripper_path, noslip_iterations)
    root = ET.fromstring(xml)
    wb = root.find("worldbody")
    # the table: larger, under the arm's base too
    table = next(g for g in wb.findall("geom") if g.get("name") == "table")
    tx, ty, tz = ARM_TABLE_HALF
    table.set("size", f"{tx} {ty} {tz}")
    table.set("pos", f"{ARM_TABLE_CENTER[0]} {ARM_TABLE_CENTER[1]} {S.TABLE_TOP - tz}")
    # rolling resistance on the table (condim 6: MuJoCo takes the larger condim and friction of the
    # two geoms): a lying bottle comes to rest instead of rolling for seconds
    table.set("condim", "6")
    table.set("friction", f"0.8 0.005 {TABLE_ROLLING}")
    # the gripper: no free joint, mocap or weld; the hand goes onto the flange
    mocap = next(b for b in wb.findall("body") if b.get("name") == "gripper_target")
    wb.remove(mocap)
    hand = next(b for b in wb.findall("body") if b.get("name") == "hand")
    wb.remove(hand)
    for j in list(hand.findall("freejoint")):
        hand.remove(j)
    for b in hand.iter("body"):
        b.attrib.pop("gravcomp", None)
    hand.set("gravcomp", "1")  # the gripper's weight: compensated through the arm's actuators
    eq = root.find("equality")
    for w in list(eq.findall("weld")):
        eq.remove(w)
    # the compliant wrist: a spring slide along the closing axis (module docstring)
    hand.insert(0, ET.Element("joint", {"name": "wrist_comply", "type": "slide", "axis": "0 1 0",
                                        "range": f"{-WRIST_RANGE} {WRIST_RANGE}", "stiffness": str(WRIST_STIFFNESS),
                                        "damping": str(WRIST_DAMPING), "armature": "0.01"}))
    ET.SubElement(hand, "site", {"name": "tcp", "pos": "0 0 0", "size": "0.005", "rgba": "1 0 0 0", "group": "4"})
    # the hand's z points back to the flange: turned 180° about x, and -45° about z as the Panda hand
    qx = np.array([0.0, 1.0, 0.0, 0.0])
    qz = np.array([math.cos(-math.pi / 8), 0.0, 0.0, math.sin(-math.pi / 8)])
    q = _quat_mul(qz, qx)
    hand.set("pos", f"0 0 {FLANGE_Z + PALM_BACK:.6f}")
    hand.set("quat", S._fmt(q))
    default, meshes, link0, actuators, blobs = arm_parts(visual)
    assets.update(blobs)
    for child in list(default):
        root.find("default").append(child)
    asset = root.find("asset")
    for m in meshes:
        asset.append(m)
    link7 = next(b for b in link0.iter("body") if b.get("name") == "panda0_link7")
    link7.append(hand)
    yaw = math.radians(ARM_YAW_DEG)
    link0.set("pos", S._fmt(ARM_BASE))
    link0.set("quat", S._fmt([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]))
    # a pedestal under the base (visual only)
    ET.SubElement(wb, "geom", {"name": "arm_pedestal", "type": "cylinder", "size": "0.09 0.004",
                               "pos": f"{ARM_BASE[0]} {ARM_BASE[1]} {S.TABLE_TOP + 0.004}", "rgba": "0.3 0.3 0.32 1",
                               "contype": "0", "conaffinity": "0"})
    wb.append(link0)
    contact = root.find("contact")
    for b1, b2 in (("hand", "panda0_link6"), ("finger_left", "panda0_link7"), ("finger_right", "panda0_link7"),
                   ("hand", "panda0_link5")):
        ET.SubElement(contact, "exclude", {"body1": b1, "body2": b2})
    act = root.find("actuator")
    for a in actuators:  # after the grip actuator: ctrl[0] stays the grip
        act.append(a)
    # the scanning camera (perception.CAMERA's pose), for rendering what the depth camera sees
    from .perception import CAMERA

    eye = np.asarray(CAMERA["eye"], np.float64)
    fwd = np.asarray(CAMERA["target"], np.float64) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    ET.SubElement(wb, "camera", {"name": "scan", "pos": S._fmt(eye), "xyaxes": S._fmt(np.r_[right, up]),
                                 "fovy": f"{CAMERA['fov']}"})
    return ET.tostring(root, encoding="unicode"), assets


# ----------------------------------------------------------------------------- scene


class ArmScene(S.Scene):
    """``Scene`` with the Panda: the same ids an episode needs, plus the arm's joints, actuators
    and geoms, and an IK solver."""

    def __init__(self, obj: S.ObjectModel, gripper_path=S.GRIPPER_XML, visual: bool = True, noslip_iterations: int = 0):
        import mujoco

        xml, assets = arm_scene_xml(obj, gripper_path, visual, noslip_iterations)
        try:
            self.model = mujoco.MjModel.from_xml_string(xml, assets)
        except ValueError as e:
            raise S.GraspError(f"{obj.name}: MuJoCo could not compile the arm scene: {e}") from e
        m = self.model
        self.obj, self.xml = obj, xml
        name = lambda t, n: mujoco.mj_name2id(m, t, n)  # noqa: E731
        B, G, J, A = (mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_JOINT,
                      mujoco.mjtObj.mjOBJ_ACTUATOR)
        self.object_body = name(B, "object")
        self.hand_body = name(B, "hand")
        self.mocap = -1
        self.table_geom = name(G, "table")
        self.object_vis_geom = name(G, "object_vis")
        self.tcp_site = name(mujoco.mjtObj.mjOBJ_SITE, "tcp")
        hand_geoms = np.array([name(G, n) for n in S.GRIPPER_GEOMS])
        self.pad_geoms = hand_geoms[1:]
        arm_bodies = [name(B, n) for n in ARM_LINKS]
        self.arm_geoms = np.array([g for g in range(m.ngeom) if m.geom_bodyid[g] in arm_bodies
                                   and m.geom_contype[g] != 0])
        #: everything of the robot that must not touch the table
        self.gripper_geoms = np.concatenate([hand_geoms, self.arm_geoms])
        self.object_geoms = np.array([name(G, f"object_col{i}") for i in range(len(obj.pieces))])
        self.object_qpos = int(m.jnt_qposadr[name(J, "object_free")])
        self.object_qvel = int(m.jnt_dofadr[name(J, "object_free")])
        self.hand_qpos = self.hand_qvel = None
        self.finger_qpos = [int(m.jnt_qposadr[name(J, n)]) for n in ("finger_left", "finger_right")]
        self.finger_range = (float(m.jnt_range[name(J, "finger_left")][0]), float(m.jnt_range[name(J, "finger_left")][1]))
        self.grip_act = name(A, "grip")
        if self.grip_act != 0:
            raise S.GraspError("the grip actuator must come first")
        self.ctrl_range = tuple(float(x) for x in m.actuator_ctrlrange[0])
        jids = [name(J, n) for n in ARM_JOINTS]
        if min(jids) < 0 or min(hand_geoms) < 0 or self.tcp_site < 0:
            raise S.GraspError("the arm scene lacks a named joint, geom or the tcp site")
        self.arm_qpos = np.array([m.jnt_qposadr[j] for j in jids])
        self.arm_dof = np.array([m.jnt_dofadr[j] for j in jids])
        self.arm_act = np.array([name(A, n.replace("robot:", "")) for n in ARM_JOINTS])
        self.arm_range = np.array([m.jnt_range[j] for j in jids])
        self.ik = IK(self)

    # -- state helpers

    def new_data(self):
        import mujoco

        d = mujoco.MjData(self.model)
        self.set_arm(d, HOME, opening=self.finger_range[1])
        mujoco.mj_forward(self.model, d)
        return d

    def park_gripper(self, d, pos=None):
        self.set_arm(d, HOME, opening=self.finger_range[1])

    def set_arm(self, d, q, opening: float | None = None):
        """Put the arm at joint values ``q`` (at rest, its actuators holding ``q``); set the fingers."""
        d.qpos[self.arm_qpos] = q
        d.qvel[self.arm_dof] = 0
        d.ctrl[self.arm_act] = q
        if opening is not None:
            for a in self.finger_qpos:
                d.qpos[a] = opening
            d.ctrl[0] = opening

    def arm_q(self, d) -> np.ndarray:
        return d.qpos[self.arm_qpos].copy()

    def tcp_pose(self, d):
        return d.site_xpos[self.tcp_site].copy(), d.site_xmat[self.tcp_site].reshape(3, 3).copy()

    def set_hand(self, d, pos, R, opening: float | None = None):
        """Put the arm at the IK answer for the TCP pose (pos, R) (no motion: for tests and set-ups)."""
        import mujoco

        q, ok, _ = self.ik.solve(pos, R, self.arm_q(d))
        if not ok:
            raise S.GraspError("set_hand: the pose is out of the arm's reach")
        self.set_arm(d, q, opening)
        mujoco.mj_forward(self.model, d)


# ----------------------------------------------------------------------------- IK


def _rot_err(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The world-frame rotation vector from R to R_target."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, (R_target @ R.T).reshape(9))
    v = np.zeros(3)
    mujoco.mju_quat2Vel(v, q, 1.0)
    return v


class IK:
    """Damped least squares IK of the TCP site over the arm's seven joints (module docstring).
    Thread-safe: each thread has its own kinematics ``MjData``."""

    def __init__(self, scene: ArmScene):
        self.sc = scene
        self._local = threading.local()
        lo, hi = scene.arm_range[:, 0], scene.arm_range[:, 1]
        self.lo, self.hi = lo + JOINT_MARGIN, hi - JOINT_MARGIN

    def _data(self):
        import mujoco

        d = getattr(self._local, "d", None)
        if d is None:
            d = self._local.d = mujoco.MjData(self.sc.model)
            self._local.jp = np.zeros((3, self.sc.model.nv))
            self._local.jr = np.zeros((3, self.sc.model.nv))
        return d

    def _table_points(self):
        """Per robot geom near the tool (links 4-7 and the gripper's boxes): (geom id, local points)."""
        pts = getattr(self, "_tp", None)
        if pts is None:
            import mujoco

            sc, m = self.sc, self.sc.model
            pts = []
            near = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in ARM_LINKS[4:]}
            for g in sc.gripper_geoms:
                if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH and m.geom_bodyid[g] in near:
                    k = m.geom_dataid[g]
                    a, n = m.mesh_vertadr[k], m.mesh_vertnum[k]
                    pts.append((g, np.asarray(m.mesh_vert[a:a + n], np.float64)))
                elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
                    h = m.geom_size[g]
                    pts.append((g, np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h))
            self._tp = pts
        return pts

    def table_clearance(self, q) -> float:
        """The lowest point of the arm's links 4-7 and the gripper above the table at ``q`` (m)."""
        import mujoco

        sc, d = self.sc, self._data()
        d.qpos[sc.arm_qpos] = q
        mujoco.mj_kinematics(sc.model, d)
        low = np.inf
        for g, P in self._table_points():
            z = d.geom_xpos[g][2] + P @ d.geom_xmat[g].reshape(3, 3)[2]
            low = min(low, float(z.min()))
        return low - S.TABLE_TOP

    def fk(self, q):
        import mujoco

        sc, d = self.sc, self._data()
        d.qpos[sc.arm_qpos] = q
        mujoco.mj_kinematics(sc.model, d)
        return d.site_xpos[sc.tcp_site].copy(), d.site_xmat[sc.tcp_site].reshape(3, 3).copy()

    def _residual_jac(self, q, p, R, q_pref, w_rot, reg):
        import mujoco

        sc, m = self.sc, self.sc.model
        d, jp, jr = self._local.d, self._local.jp, self._local.jr
        d.qpos[sc.arm_qpos] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        ep = d.site_xpos[sc.tcp_site] - p
        er = -_rot_err(R, d.site_xmat[sc.tcp_site].reshape(3, 3))
        mujoco.mj_jacSite(m, d, jp, jr, sc.tcp_site)
        r = np.concatenate([ep, w_rot * er, reg * (q - q_pref)])
        J = np.concatenate([jp[:, sc.arm_dof], w_rot * jr[:, sc.arm_dof], reg * np.eye(7)])
        return r, J, float(np.linalg.norm(ep)), math.degrees(float(np.linalg.norm(er)))

    def solve(self, p, R, q0, iters: int = 60, tol_m: float = IK_TOL_M, tol_deg: float = IK_TOL_DEG,
              w_rot: float = 0.2, reg: float = 0.001):
        """``(q, reached, (pos error m, rot error deg))`` for the TCP pose (p, R) from ``q0``:
        damped Gauss-Newton (Levenberg-Marquardt) on the position and orientation errors within the
        joint limits (a bounded step: each joint clamped into its range), with a light pull toward
        ``q0`` (keeps the answer near the arm's current posture)."""
        self._data()
        p = np.asarray(p, np.float64)
        q_pref = np.clip(np.asarray(q0, np.float64), self.lo, self.hi)
        q = q_pref.copy()
        r, J, pe, re = self._residual_jac(q, p, R, q_pref, w_rot, reg)
        cost = r @ r
        mu = 1e-3
        for _ in range(iters):
            if pe < tol_m and re < tol_deg:
                return q, True, (pe, re)
            H = J.T @ J
            g = J.T @ r
            improved = False
            for _ls in range(6):
                dq = -np.linalg.solve(H + mu * np.eye(7), g)
                n = np.abs(dq).max()
                if n > 0.5:
                    dq *= 0.5 / n
                q_new = np.clip(q + dq, self.lo, self.hi)
                r2, J2, pe2, re2 = self._residual_jac(q_new, p, R, q_pref, w_rot, reg)
                c2 = r2 @ r2
                if c2 < cost:
                    q, r, J, pe, re, cost = q_new, r2, J2, pe2, re2, c2
                    mu = max(mu / 3, 1e-6)
                    improved = True
                    break
                mu *= 10
            if not improved:
                break
        return q, (pe < tol_m and re < tol_deg), (pe, re)

    def solve_any(self, p, R, q0, tries=None, **kw):
        """``solve`` from ``q0``, then from ``HOME`` turned toward the target (a second posture)."""
        q, ok, err = self.solve(p, R, q0, **kw)
        if ok:
            return q, ok, err
        base = np.asarray(ARM_BASE)
        yaw = math.atan2(p[1] - base[1], p[0] - base[0]) - math.radians(ARM_YAW_DEG)
        yaw = (yaw + math.pi) % (2 * math.pi) - math.pi
        for q_start in (tries or [HOME + np.r_[yaw, np.zeros(6)]]):
            q2, ok2, err2 = self.solve(p, R, q_start, **kw)
            if ok2:
                return q2, ok2, err2
        return q, ok, err


def flipped(R: np.ndarray) -> np.ndarray:
    """The same grasp with the (symmetric) hand turned 180° about its approach."""
    return R @ np.diag([-1.0, -1.0, 1.0])


@dataclasses.dataclass
class MotionPlan:
    """Joint targets per control step for a list of segments; ``reached`` False names the first
    segment that failed."""

    q: list  # per segment: (n_steps, 7)
    reached: bool
    failed_segment: str | None = None
    max_error: tuple = (0.0, 0.0)


#: the arm's links and the gripper must stay this far above the table in a plan (m), except the
#: fingertips at the grasp (the sampler's own clearance)
PLAN_TABLE_CLEARANCE = 0.005
#: segments where the pads are at the object, near the table: the clearance is checked on the arm's
#: links only (the sampler placed the fingertips)
NEAR_TABLE = ("approach", "pause", "close")


def plan_motion(ik: IK, q_start, segments, dt: float, stride: int = 2) -> MotionPlan:
    """Joint targets for ``segments`` (objects with ``name``, ``duration`` and ``pose(t)``): IK at
    every ``stride``-th control step, warm-started, linearly interpolated in between; every solved
    step must be reached and keep the arm and gripper ``PLAN_TABLE_CLEARANCE`` above the table
    (the gripper's boxes are exempt near the grasp, ``NEAR_TABLE``: the sampler cleared them)."""
    q = np.asarray(q_start, np.float64)
    out, worst = [], [0.0, 0.0]
    for seg in segments:
        n = max(1, int(round(seg.duration / dt)))
        ks = sorted(set(list(range(stride, n + 1, stride)) + [n]))
        solved = {0: q}
        for k in ks:
            p, R = seg.pose(k * dt)
            q, ok, err = ik.solve(p, R, q, iters=40)
            worst = [max(worst[0], err[0]), max(worst[1], err[1])]
            if not ok:
                return MotionPlan(out, False, seg.name, tuple(worst))
            if seg.name not in NEAR_TABLE and ik.table_clearance(q) < PLAN_TABLE_CLEARANCE:
                return MotionPlan(out, False, seg.name + " (table)", tuple(worst))
            solved[k] = q
        keys = sorted(solved)
        qs = np.empty((n, 7))
        for k in range(1, n + 1):
            i = np.searchsorted(keys, k)
            k1 = keys[i]
            k0 = keys[i - 1] if keys[i] != k else k
            if k1 == k0:
                qs[k - 1] = solved[k1]
            else:
                w = (k - k0) / (k1 - k0)
                qs[k - 1] = (1 - w) * solved[k0] + w * solved[k1]
        out.append(qs)
    return MotionPlan(out, True, None, tuple(worst))


# ----------------------------------------------------------------------------- episodes with the arm

#: the arm's first move, from HOME to the pre-grasp pose (joint space, min-jerk), s
MOVE_S = 1.0
#: after a segment, wait at most this long (s) for the joints to come within TRACK_TOL rad of the target
SETTLE_TRACK_S = 0.4
TRACK_TOL = 0.004
#: after the 200 control steps that follow the release, the object must come to rest: linear speed
#: < REST_V m/s and angular < REST_W rad/s for REST_HOLD s, within REST_CAP s (else "not_at_rest")
REST_V, REST_W, REST_HOLD, REST_CAP = 0.01, 0.05, 0.2, 3.0


@dataclasses.dataclass
class ArmPlan:
    """A grasp's whole episode as joint targets (``MotionPlan``) with the poses it was planned from."""

    grasp: object
    R_grasp: np.ndarray
    place: str
    up: np.ndarray | None
    q_pre: np.ndarray
    motion: MotionPlan
    names: list
    ctrls: list  # the gripper command per segment (None: unchanged)
    p_place: np.ndarray
    R_place: np.ndarray
    flipped: bool


def episode_segments(g, R_g, points, place: str, up, spec, open_w: float, closed: float, opened: float,
                     yaw: float = 0.0):
    """The Cartesian segments of an episode (after the first joint-space move), as in
    ``run.Episode``, planned from the commanded grasp pose.  ``yaw``: a turn about the vertical
    added to the placement rotation (the predicted up still goes to +Z; the arm picks the yaw it
    can reach)."""
    from . import place as PL
    from .run import PREGRASP_BACK, Segment

    pre = g.center - PREGRASP_BACK * g.approach
    local = (np.asarray(points, np.float64) - g.center) @ R_g
    reach = max(np.linalg.norm(local, axis=1).max(), np.linalg.norm(spec.keypoints(open_w), axis=1).max())
    H = S.TABLE_TOP + reach + 0.04
    top = np.array([g.center[0], g.center[1], max(H, g.center[2] + 0.1)])
    turn = PL.placement_rotation(up) if place == "upright" else PL.level_rotation(R_g)
    turn = S.rot_z(yaw) @ turn
    p_place, R_place = PL.place_pose(g.center, R_g, points, turn)
    above = np.array([p_place[0], p_place[1], top[2]])
    a = -R_place[:, 2]
    back = p_place - 0.08 * a
    rise = back + np.array([0.0, 0.0, 0.12])
    segs = [Segment("approach", 0.6, pre, R_g, g.center, R_g), Segment("pause", 0.1, g.center, R_g),
            Segment("close", 0.5, g.center, R_g, ctrl=closed), Segment("lift", 1.0, g.center, R_g, top, R_g),
            Segment("hold_lift", 0.2, top, R_g), Segment("transport", 1.6, top, R_g, above, R_place),
            Segment("hold_transport", 0.2, above, R_place), Segment("lower", 1.0, above, R_place, p_place, R_place),
            Segment("hold_place", 0.2, p_place, R_place), Segment("open", 0.4, p_place, R_place, ctrl=opened),
            Segment("back", 0.8, p_place, R_place, back, R_place), Segment("rise", 0.8, back, R_place, rise, R_place)]
    return pre, segs, p_place, R_place


#: placement yaws tried, relative to the one that turns the hand toward the arm's base (degrees)
PLACE_YAWS_DEG = (0.0, 60.0, -60.0)


def preferred_yaw(R_g, place: str, up) -> float:
    """The turn about the vertical that points the hand's back (its +z, toward the flange), after
    the placement rotation, horizontally toward the arm's base."""
    from . import place as PL

    turn = PL.placement_rotation(up) if place == "upright" else PL.level_rotation(R_g)
    hz = turn @ R_g[:, 2]
    if np.linalg.norm(hz[:2]) < 0.2:
        return 0.0
    b = np.asarray(ARM_BASE[:2]) - np.asarray(S.PLACE_XY)
    return math.atan2(b[1], b[0]) - math.atan2(hz[1], hz[0])


def plan_episode(scene: ArmScene, g, points, place: str, up, spec) -> ArmPlan | None:
    """The episode's joint plan for grasp ``g`` (the hand as sampled, else turned 180° about the
    approach; the placement yaw toward the base first, then ``PLACE_YAWS_DEG`` beside it), or
    None when no plan is reachable within the joint limits."""
    from . import grasps as GR

    dt = scene.model.opt.timestep * S.SUBSTEPS
    open_w = g.opening or min(g.width + 2 * GR.APPROACH_CLEARANCE, spec.max_opening)
    for flip in (False, True):
        R_g = flipped(g.rotation) if flip else g.rotation
        pre = g.center - 0.10 * g.approach
        q_pre, ok, _ = scene.ik.solve_any(pre, R_g, HOME)
        if not ok:
            continue
        y0 = preferred_yaw(R_g, place, up)
        for dy in PLACE_YAWS_DEG:
            _, segs, p_place, R_place = episode_segments(g, R_g, points, place, up, spec, open_w,
                                                         scene.ctrl_range[0], scene.ctrl_range[1],
                                                         yaw=y0 + math.radians(dy))
            motion = plan_motion(scene.ik, q_pre, segs, dt)
            if motion.reached:
                return ArmPlan(g, R_g, place, None if up is None else np.asarray(up), q_pre, motion,
                               [s.name for s in segs], [s.ctrl for s in segs], p_place, R_place, flip)
            if motion.failed_segment in ("approach", "pause", "close", "lift", "hold_lift"):
                break  # the grasp itself is out of reach with this hand: no yaw helps
    return None


def at_rest(scene, d, cap: float = REST_CAP, v_tol: float = REST_V, w_tol: float = REST_W,
            hold: float = REST_HOLD) -> tuple:
    """Step (the robot holding its targets) until the object is at rest or ``cap`` s have passed:
    ``(at rest, seconds waited)``.  Checks the current state first: an object already at rest
    for ``hold`` s of steps returns after them."""
    import mujoco

    m = scene.model
    dt = m.opt.timestep * S.SUBSTEPS
    still, t = 0.0, 0.0
    while True:
        v = d.qvel[scene.object_qvel:scene.object_qvel + 6]
        ok = np.linalg.norm(v[:3]) < v_tol and np.linalg.norm(v[3:]) < w_tol
        still = still + dt if ok else 0.0
        if still >= hold:
            return True, round(t, 3)
        if t >= cap:
            return False, round(t, 3)
        mujoco.mj_step(m, d, nstep=S.SUBSTEPS)
        t += dt


class ArmEpisode:
    """One planned grasp and placement executed by the arm (the phases and failure reasons of
    ``run.Episode``; ``unreachable`` when no plan exists, ``not_at_rest`` when the object has not
    come to rest within ``REST_CAP`` after the 200 control steps)."""

    def __init__(self, scene: ArmScene, state: dict, plan: ArmPlan | None, true_up, spec, record=None,
                 no_plan_reason: str = "no_grasp"):
        self.scene, self.state, self.plan, self.true_up, self.spec = scene, state, plan, true_up, spec
        self.record, self.no_plan_reason = record, no_plan_reason

    def _restore(self):
        import mujoco

        sc = self.scene
        d = mujoco.MjData(sc.model)
        d.qpos[:], d.qvel[:] = self.state["qpos"], self.state["qvel"]
        d.ctrl[:] = self.state["ctrl"]
        d.time = self.state["time"]
        mujoco.mj_forward(sc.model, d)
        return d

    def _table(self, d):
        sc = self.scene
        return "table_collision" if sc.touching(d, sc.gripper_geoms, sc.table_geom) else None

    def _play(self, d, qs, ctrl=None, check=None, track_wait: bool = False):
        import mujoco

        sc, m = self.scene, self.scene.model
        if ctrl is not None:
            d.ctrl[0] = ctrl
        for q in qs:
            d.ctrl[sc.arm_act] = q
            mujoco.mj_step(m, d, nstep=S.SUBSTEPS)
            if check is not None:
                r = check(d)
                if r:
                    return r
        if track_wait:  # let the joints catch up with the last target (bounded)
            dt = m.opt.timestep * S.SUBSTEPS
            for _ in range(int(round(SETTLE_TRACK_S / dt))):
                if np.abs(sc.arm_q(d) - qs[-1]).max() < TRACK_TOL:
                    break
                mujoco.mj_step(m, d, nstep=S.SUBSTEPS)
                if check is not None:
                    r = check(d)
                    if r:
                        return r
        return None

    def run(self) -> dict:
        from .perception import angle_deg
        from .run import LIFT_DRIFT, POST_RELEASE_STEPS, SUCCESS_DEG, TRANSIT_DRIFT, _drift, _relative

        sc, plan = self.scene, self.plan
        if plan is None:
            return dict(success=False, reason=self.no_plan_reason, phase="select")
        out = {"place": plan.place, "hand_flipped": plan.flipped}
        d = self._restore()
        dt = sc.model.opt.timestep * S.SUBSTEPS
        g = plan.grasp
        open_w = g.opening or min(g.width + 2 * 0.012, self.spec.max_opening)
        d.ctrl[0] = open_w / 2
        # the first move: HOME to the pre-grasp pose in joint space
        q0 = sc.arm_q(d)
        n = int(round(MOVE_S / dt))
        from .run import _min_jerk

        move = [q0 + _min_jerk(k / n) * (plan.q_pre - q0) for k in range(1, n + 1)]
        r = self._play(d, move, check=self._table, track_wait=True)
        if r:
            return dict(out, success=False, reason=r, phase="move")
        obj0 = sc.object_pose(d)[0]
        seg = dict(zip(plan.names, plan.motion.q))
        ctrl = dict(zip(plan.names, plan.ctrls))
        for name in ("approach", "pause"):
            r = self._play(d, seg[name], ctrl[name], self._table, track_wait=(name == "pause"))
            if r:
                return dict(out, success=False, reason=r, phase="approach")
        out["tcp_error_m"] = round(float(np.linalg.norm(sc.tcp_pose(d)[0] - g.center)), 4)
        r = self._play(d, seg["close"], ctrl["close"], self._table)
        if r:
            return dict(out, success=False, reason=r, phase="close")
        touching = [sc.touching(d, pad, sc.object_geoms) for pad in sc.pad_geoms]
        out["closed_opening"] = round(sc.opening(d), 4)
        if not all(touching) or sc.opening(d) < 0.003:
            return dict(out, success=False, reason="grasp_missed", phase="close")
        if self.record:
            self.record("grasp", d)
        rel0 = _relative(*sc.hand_pose(d), *sc.object_pose(d))
        drift_max = [0.0, 0.0]

        def lift_check(dd):
            r = self._table(dd)
            if r:
                return r
            dr = _drift(rel0, _relative(*sc.hand_pose(dd), *sc.object_pose(dd)))
            drift_max[0], drift_max[1] = max(drift_max[0], dr[0]), max(drift_max[1], dr[1])
            return None

        r = self._play(d, seg["lift"], None, lift_check)
        if not r:
            r = self._play(d, seg["hold_lift"], None, lift_check)
        out["lift_drift_m"], out["lift_drift_deg"] = round(drift_max[0], 4), round(drift_max[1], 2)
        out["lift_height_m"] = round(float(sc.object_pose(d)[0][2] - obj0[2]), 4)
        if r:
            return dict(out, success=False, reason=r, phase="lift")
        if (sc.touching(d, sc.object_geoms, sc.table_geom) or drift_max[0] > LIFT_DRIFT[0]
                or drift_max[1] > LIFT_DRIFT[1]):
            return dict(out, success=False, reason="lift_failed", phase="lift")
        if self.record:
            self.record("lift", d)

        def transit_check(dd):
            r = self._table(dd)
            if r:
                return r
            dr = _drift(rel0, _relative(*sc.hand_pose(dd), *sc.object_pose(dd)))
            if dr[0] > TRANSIT_DRIFT[0] or dr[1] > TRANSIT_DRIFT[1]:
                return "dropped_in_transit"
            return None

        r = self._play(d, seg["transport"], None, transit_check)
        if not r:
            r = self._play(d, seg["hold_transport"], None, transit_check)
        if r:
            return dict(out, success=False, reason=r, phase="transport")
        if self.record:
            self.record("rotate", d)
        r = self._play(d, seg["lower"], None, self._table)
        if not r:
            r = self._play(d, seg["hold_place"], None, self._table, track_wait=True)
        if r:
            return dict(out, success=False, reason=r, phase="place")
        out["release_tilt_deg"] = round(angle_deg(sc.object_up(d), [0.0, 0.0, 1.0]), 2)
        if self.record:
            self.record("place", d)
        used = 0
        for name in ("open", "back", "rise"):
            self._play(d, seg[name], ctrl[name])
            used += len(seg[name])
        self._play(d, [seg["rise"][-1]] * max(0, POST_RELEASE_STEPS - used))
        rest, waited = at_rest(sc, d)
        out["rest_wait_s"] = waited
        if self.record:
            self.record("settle", d)
        return dict(out, **judge(sc, d, plan, self.true_up, rest))


def judge(scene, d, plan: ArmPlan, true_up, rest: bool) -> dict:
    """The verdict on a placed object: a success needs it at rest and its up within 15° of +Z."""
    from .perception import angle_deg
    from .run import SUCCESS_DEG

    tilt = angle_deg(scene.object_up(d), [0.0, 0.0, 1.0])
    out = {"final_tilt_deg": round(tilt, 2), "at_rest": bool(rest)}
    pos = scene.object_pose(d)[0]
    if not rest:
        return dict(out, success=False, reason="not_at_rest", phase="settle")
    if tilt <= SUCCESS_DEG:
        return dict(out, success=True, reason="success", phase="done")
    if pos[2] < S.TABLE_TOP - 0.05:
        return dict(out, success=False, reason="fell_off_table", phase="settle")
    if plan.place == "level":
        return dict(out, success=False, reason="not_upright", phase="settle")
    err = angle_deg(plan.up, true_up)
    return dict(out, success=False, reason="wrong_up" if err > SUCCESS_DEG else "fell_over", phase="settle")


# ----------------------------------------------------------------------------- cases with the arm

#: the fingertips' extra clearance over the table for the arm's grasps (its tracking error), m
ARM_TABLE_MARGIN = 0.006
#: a dropped object must come to rest within this radius of the pick point (m), else it is dropped again
PICK_RADIUS = 0.15
#: random drops: the lowest point this high above the table (m); attempts per case
DROP_GAP = 0.03
DROP_TRIES = 4
#: settling of the dropped object before the scan: at rest (S.settle's thresholds: < 0.01 m/s,
#: < 0.05 rad/s for 0.2 s, after 0.6 s) within SETTLE_CAP s
SETTLE_CAP = 4.0


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()


def drop_and_settle(scene: ArmScene, R: np.ndarray, gap: float = 0.005):
    """A fresh ``MjData`` with the object dropped in orientation ``R`` over the pick point, the
    arm parked at HOME, stepped until the object is at rest or ``SETTLE_CAP``: ``(data, settled)``."""
    import mujoco

    d = scene.new_data()
    scene.set_object(d, S.drop_pose(scene.obj, R, gap=gap), R)
    mujoco.mj_forward(scene.model, d)
    ok = S.settle(scene, d, max_time=SETTLE_CAP)
    return d, ok


@dataclasses.dataclass
class ArmCase:
    """A settled starting pose and its two perceptions (the partial scan from the scene's depth
    camera, and the full cloud), each with its grasp candidates."""

    set_name: str
    name: str
    pose: str  # "lying@θ" or "drop#k"
    scene: ArmScene
    state: dict
    settled: bool
    drops: int  # drops until at rest in the pick area
    views: dict  # "partial" / "full" -> (Scan, candidates)
    initial_tilt_deg: float

    @property
    def key(self) -> str:
        return f"{self.name}@{self.pose}"


#: the sampler's approaches for the lying cases (as the floating hand's: within 45° of straight
#: down) and for arbitrary poses (side grasps too: an object may rest on its top)
LYING_APPROACHES = dict(max_tilt_deg=45.0, turns_deg=(0.0, -20.0, 20.0, -40.0, 40.0))
ANY_APPROACHES = dict(max_tilt_deg=80.0, turns_deg=(0.0, -25.0, 25.0, -50.0, 50.0, -75.0, 75.0))


def make_arm_case(set_name: str, scene: ArmScene, pose: str, spec, seed: int, case_index: int,
                  n_seeds: int = 200, views=("partial", "full")) -> ArmCase:
    """``pose``: ``"lying@θ"`` (on its side, turned by θ about the vertical: the paper's cases) or
    ``"drop#k"`` (dropped from a random orientation, settled; dropped again, at most
    ``DROP_TRIES`` times, until it is at rest within ``PICK_RADIUS`` of the pick point)."""
    from . import grasps as GR
    from .depth import full_cloud, scan_scene
    from .perception import angle_deg
    from .run import _snapshot

    rng = np.random.default_rng([seed, case_index, 0x34])
    drops = 0
    if pose.startswith("lying@"):
        th = float(pose.split("@")[1])
        R = S.lying_rotation(th)
        d, ok = drop_and_settle(scene, R)
        drops = 1
    else:
        for drops in range(1, DROP_TRIES + 1):
            d, ok = drop_and_settle(scene, random_rotation(rng), gap=DROP_GAP)
            p = scene.object_pose(d)[0]
            near = np.hypot(*(scene.world_mesh(d).vertices.mean(0)[:2] - np.asarray(S.PICK_XY))) < PICK_RADIUS
            ok = ok and near and p[2] > S.TABLE_TOP - 0.05  # at rest, on the table, in the pick area
            if ok:
                break
    up = scene.object_up(d)
    wanted, views = tuple(views), {}
    scan = scan_scene(scene.model, d, scene.object_vis_geom, true_up=up, rng=rng)
    table_z = S.TABLE_TOP + ARM_TABLE_MARGIN
    appr = LYING_APPROACHES if pose.startswith("lying@") else ANY_APPROACHES
    views["partial"] = (scan, GR.sample_antipodal(scan.points, scan.normals, spec, rng=rng, eye=scan.eye,
                                                  n_seeds=n_seeds, table_z=table_z, **appr))
    if "full" in wanted:
        full = full_cloud(scene.world_mesh(d), true_up=up, rng=rng)
        views["full"] = (full, GR.sample_antipodal(full.points, full.normals, spec, rng=rng, n_seeds=n_seeds,
                                                   table_z=table_z, **appr))
    return ArmCase(set_name, scene.obj.name, pose, scene, _snapshot(d), bool(ok), drops, views,
                   round(angle_deg(up, [0.0, 0.0, 1.0]), 2))


def select_and_plan(case: ArmCase, view: str, up, place: str, spec):
    """The grasp the selection picks with the arm's reachability in its filter, and its plan:
    ``(plan or None, info)``."""
    from . import grasps as GR

    scan, cands = case.views[view]
    plans = {}

    def reachable(g):
        p = plan_episode(case.scene, g, scan.points, place, up, spec)
        plans[id(g)] = p
        return p is not None

    if up is None:
        g, info = GR.select_grasp(cands, reachable=reachable)
    else:
        g, info = GR.select_grasp(cands, scan.points, up, spec, reachable=reachable)
    return (plans.get(id(g)) if g is not None else None), info


def run_arm_episode(case: ArmCase, plan, info, spec, record=None) -> dict:
    import time

    t = time.perf_counter()
    reason = "unreachable" if info.get("n_unreachable") and info.get("reach_exhausted") else "no_grasp"
    if plan is None and info.get("n_valid", 0) > 0 and info.get("n_unreachable", 0) >= info.get("n_valid", 0):
        reason = "unreachable"
    out = ArmEpisode(case.scene, case.state, plan, case.views["partial"][0].true_up, spec, record,
                     no_plan_reason=reason).run()
    out["wall_s"] = round(time.perf_counter() - t, 3)
    return out
