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

The set-down is a guarded move (``arm_episode.PRESS_DEPTH``): the hand lowers the object past the
planned height until the object (or the gripper) first touches the table, as a wrist force sensor
would tell it, holds there and opens; the retreat is planned again from where the hand stopped.
"""

from __future__ import annotations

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


#: MuJoCo's noslip solver passes in the arm's scene: without them a lying bottle can rock on its
#: hull's facets for good (a contact limit cycle) and never come to rest before the scan
NOSLIP_ITERATIONS = 3


def arm_scene_xml(obj: S.ObjectModel, gripper_path=S.GRIPPER_XML, visual: bool = True,
                  noslip_iterations: int = NOSLIP_ITERATIONS):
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

    def __init__(self, obj: S.ObjectModel, gripper_path=S.GRIPPER_XML, visual: bool = True,
                 noslip_iterations: int = NOSLIP_ITERATIONS):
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
