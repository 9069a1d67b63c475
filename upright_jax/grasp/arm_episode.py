"""The arm's episodes (issue 34): the motion plan of a whole grasp-and-place episode through the
arm's inverse kinematics (``arm.IK``), its replay under physics, settling and the at-rest verdict,
and the cases of the experiment (lying bottles, objects dropped from random orientations).  The
arm, its scene and its IK are in ``arm``; see its docstring."""

from __future__ import annotations
import dataclasses
import math
import numpy as np
from . import scene as S

from .arm import (ARM_BASE, ArmScene, HOME, IK)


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
#: links only (the sampler placed the fingertips; ``press`` is a guarded move that stops at the first
#: contact with the table; ``retreat`` and ``retreat_rise`` back the open hand out from where it stopped)
NEAR_TABLE = ("approach", "pause", "close", "press", "retreat", "retreat_rise")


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
#: after the 200 control steps that follow the release, the object must come to rest: mean linear
#: speed < REST_V m/s and angular < REST_W rad/s over REST_HOLD s (``at_rest``), within REST_CAP s
#: (else "not_at_rest")
REST_V, REST_W, REST_HOLD, REST_CAP = 0.01, 0.05, 0.2, 3.0


def joint_move(q0, q1, dt: float) -> list:
    """The joint targets of a ``MOVE_S`` min-jerk move from ``q0`` to ``q1``, one per control step."""
    from .run import _min_jerk

    q0, q1 = np.asarray(q0, np.float64), np.asarray(q1, np.float64)
    n = int(round(MOVE_S / dt))
    return [q0 + _min_jerk(k / n) * (q1 - q0) for k in range(1, n + 1)]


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
                     yaw: float = 0.0, xy=S.PLACE_XY):
    """The Cartesian segments of an episode (after the first joint-space move), as in
    ``run.Episode``, planned from the commanded grasp pose.  ``yaw``: a turn about the vertical
    added to the placement rotation (the predicted up still goes to +Z; the arm picks the yaw it
    can reach).  ``xy``: where the object is set down (a regrasp lays it back at the pick point)."""
    from . import place as PL
    from .run import PREGRASP_BACK, Segment

    pre = g.center - PREGRASP_BACK * g.approach
    local = (np.asarray(points, np.float64) - g.center) @ R_g
    reach = max(np.linalg.norm(local, axis=1).max(), np.linalg.norm(spec.keypoints(open_w), axis=1).max())
    H = S.TABLE_TOP + reach + 0.04
    top = np.array([g.center[0], g.center[1], max(H, g.center[2] + 0.1)])
    turn = PL.placement_rotation(up) if place == "upright" else PL.level_rotation(R_g)
    turn = S.rot_z(yaw) @ turn
    p_place, R_place = PL.place_pose(g.center, R_g, points, turn, xy=xy)
    above = np.array([p_place[0], p_place[1], top[2]])
    back, rise = back_off(p_place, R_place)
    press = p_place - np.array([0.0, 0.0, PRESS_DEPTH])
    segs = [Segment("approach", 0.6, pre, R_g, g.center, R_g), Segment("pause", 0.1, g.center, R_g),
            Segment("close", 0.5, g.center, R_g, ctrl=closed), Segment("lift", 1.0, g.center, R_g, top, R_g),
            Segment("hold_lift", 0.2, top, R_g), Segment("transport", 1.6, top, R_g, above, R_place),
            Segment("hold_transport", 0.2, above, R_place), Segment("lower", 1.0, above, R_place, p_place, R_place),
            Segment("press", PRESS_S, p_place, R_place, press, R_place), Segment("hold_place", 0.2, p_place, R_place),
            Segment("open", 0.4, p_place, R_place, ctrl=opened),
            Segment("back", 0.8, p_place, R_place, back, R_place), Segment("rise", 0.8, back, R_place, rise, R_place)]
    return pre, segs, p_place, R_place


#: the guarded set-down: after ``lower`` (the lowest scanned point ``place.CLEARANCE`` above the
#: table), the hand goes on down by at most PRESS_DEPTH m in PRESS_S s; the arm stops lowering at
#: the first contact of the object (or the gripper) with the table, as a wrist force sensor would
#: tell it, holds there and opens.  The scan may miss the object's lowest part, and the object may
#: have slipped in the hand: the planned height alone would push it into the table or drop it.
PRESS_DEPTH, PRESS_S = 0.03, 0.6


def back_off(p, R):
    """After the release: the hand backs 8 cm out along its approach, then rises 12 cm."""
    back = np.asarray(p, np.float64) + 0.08 * np.asarray(R)[:, 2]
    return back, back + np.array([0.0, 0.0, 0.12])


#: placement yaws tried, relative to the one that turns the hand toward the arm's base (degrees)
PLACE_YAWS_DEG = (0.0, 60.0, -60.0)


def preferred_yaw(R_g, place: str, up, xy=S.PLACE_XY) -> float:
    """The turn about the vertical that points the hand's back (its +z, toward the flange), after
    the placement rotation, horizontally toward the arm's base."""
    from . import place as PL

    turn = PL.placement_rotation(up) if place == "upright" else PL.level_rotation(R_g)
    hz = turn @ R_g[:, 2]
    if np.linalg.norm(hz[:2]) < 0.2:
        return 0.0
    b = np.asarray(ARM_BASE[:2]) - np.asarray(xy)
    return math.atan2(b[1], b[0]) - math.atan2(hz[1], hz[0])


def plan_episode(scene: ArmScene, g, points, place: str, up, spec, xy=S.PLACE_XY) -> ArmPlan | None:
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
        y0 = preferred_yaw(R_g, place, up, xy)
        for dy in PLACE_YAWS_DEG:
            _, segs, p_place, R_place = episode_segments(g, R_g, points, place, up, spec, open_w,
                                                         scene.ctrl_range[0], scene.ctrl_range[1],
                                                         yaw=y0 + math.radians(dy), xy=xy)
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
    ``(at rest, seconds waited)``.  At rest: over the last ``hold`` s the object stayed within
    ``v_tol * hold`` m and ``w_tol * hold`` rad of where it was at the window's start (its mean
    speeds under ``v_tol`` and ``w_tol``).  Judged on the pose, not the instantaneous velocity: a
    resting box whose contacts chatter (speed spikes with no net motion) is at rest, a slow roll
    is not.  Checks the current state first: an object already at rest returns after ``hold`` s."""
    import collections

    import mujoco

    from .run import _drift

    m = scene.model
    dt = m.opt.timestep * S.SUBSTEPS
    n = max(1, int(round(hold / dt)))
    window, t = collections.deque(maxlen=n + 1), 0.0
    while True:
        window.append(scene.object_pose(d))
        if len(window) == n + 1:
            drift = [_drift(window[0], pose) for pose in window]  # (m, degrees) from the window's start
            if max(x for x, _ in drift) < v_tol * hold and max(math.radians(a) for _, a in drift) < w_tol * hold:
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
        self.data, self.played = None, []  # after run(): the scene's state and the arm targets played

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
        for i, q in enumerate(qs):
            d.ctrl[sc.arm_act] = q
            mujoco.mj_step(m, d, nstep=S.SUBSTEPS)
            if check is not None:
                r = check(d)
                if r:
                    self.played.append(qs[:i + 1])  # what was played (a retry retraces it)
                    return r
        self.played.append(qs)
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

    def _back_off(self, q, dt: float, t_back: float, t_rise: float):
        """The joint targets that back the hand out from where the set-down stopped (``back_off``),
        or None when the IK cannot follow them (the planned ones are used instead)."""
        from .run import Segment

        p, R = self.scene.ik.fk(q)
        back, rise = back_off(p, R)
        motion = plan_motion(self.scene.ik, q, [Segment("retreat", t_back, p, R, back, R),
                                                Segment("retreat_rise", t_rise, back, R, rise, R)], dt)
        return motion.q if motion.reached else None

    def run(self) -> dict:
        from .perception import angle_deg
        from .run import LIFT_DRIFT, POST_RELEASE_STEPS, CarryWatch, _relative

        sc, plan = self.scene, self.plan
        if plan is None:
            return dict(success=False, reason=self.no_plan_reason, phase="select")
        out = {"place": plan.place, "hand_flipped": plan.flipped}
        d = self.data = self._restore()
        dt = sc.model.opt.timestep * S.SUBSTEPS
        g = plan.grasp
        open_w = g.opening or min(g.width + 2 * 0.012, self.spec.max_opening)
        d.ctrl[0] = open_w / 2
        # the first move: HOME to the pre-grasp pose in joint space
        r = self._play(d, joint_move(sc.arm_q(d), plan.q_pre, dt), check=self._table, track_wait=True)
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
        watch = CarryWatch(sc, rel0, self._table)
        r = self._play(d, seg["lift"], None, watch.lift)
        if not r:
            r = self._play(d, seg["hold_lift"], None, watch.lift)
        drift_max = watch.max_drift
        out["lift_drift_m"], out["lift_drift_deg"] = round(drift_max[0], 4), round(drift_max[1], 2)
        out["lift_height_m"] = round(float(sc.object_pose(d)[0][2] - obj0[2]), 4)
        if r:
            return dict(out, success=False, reason=r, phase="lift")
        if (sc.touching(d, sc.object_geoms, sc.table_geom) or drift_max[0] > LIFT_DRIFT[0]
                or drift_max[1] > LIFT_DRIFT[1]):
            return dict(out, success=False, reason="lift_failed", phase="lift")
        if self.record:
            self.record("lift", d)

        r = self._play(d, seg["transport"], None, watch.transit)
        if not r:
            r = self._play(d, seg["hold_transport"], None, watch.transit)
        if r:
            return dict(out, success=False, reason=r, phase="transport")
        if self.record:
            self.record("rotate", d)

        def down(d):  # the guarded set-down (see PRESS_DEPTH): stop at the first contact with the table
            if self._table(d):  # the gripper first (its fingertips below the object): release there
                return "gripper"
            return "object" if sc.touching(d, sc.object_geoms, sc.table_geom) else None

        r = self._play(d, list(seg["lower"]) + list(seg["press"]), None, down)
        out["set_down"] = r or "no_contact"
        q_stop = sc.arm_q(d).copy()  # hold where the hand is (the target ran on ahead of it)
        out["set_down_gap_m"] = round(float(sc.tcp_pose(d)[0][2] - plan.p_place[2]), 4)
        self._play(d, [q_stop] * len(seg["hold_place"]), None, None, track_wait=True)
        out["release_tilt_deg"] = round(angle_deg(sc.object_up(d), [0.0, 0.0, 1.0]), 2)
        # the object's lowest point over the table as the hand opens
        out["release_gap_m"] = round(float(sc.world_mesh(d).vertices[:, 2].min() - S.TABLE_TOP), 4)
        if self.record:
            self.record("place", d)
        self._play(d, [q_stop] * len(seg["open"]), ctrl["open"])
        used = len(seg["open"])
        back = self._back_off(q_stop, dt, len(seg["back"]) * dt, len(seg["rise"]) * dt)
        out["retreat"] = "from_stop" if back else "planned"
        for qs in (back or [seg["back"], seg["rise"]]):
            self._play(d, qs)
            used += len(qs)
        self._play(d, [self.played[-1][-1]] * max(0, POST_RELEASE_STEPS - used))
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


#: a cloud with fewer grasp candidates than this is sampled again with RESAMPLE_SEEDS times the seeds
MIN_CANDIDATES = 10
RESAMPLE_SEEDS = 4


def make_arm_case(set_name: str, scene: ArmScene, pose: str, spec, seed: int, case_index: int,
                  n_seeds: int = 200, views=("partial", "full")) -> ArmCase:
    """``pose``: ``"lying@θ"`` (on its side, turned by θ about the vertical: the paper's cases) or
    ``"drop#k"`` (dropped from a random orientation, settled; dropped again, at most
    ``DROP_TRIES`` times, until it is at rest within ``PICK_RADIUS`` of the pick point)."""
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
            ok = ok and _in_pick_area(scene, d)  # at rest, on the table, in the pick area
            if ok:
                break
    return _perceive(set_name, scene, d, pose, spec, rng, bool(ok), drops, n_seeds, views)


def _perceive(set_name: str, scene: ArmScene, d, pose: str, spec, rng, ok: bool, drops: int, n_seeds: int,
              views) -> ArmCase:
    """The case of the scene's state ``d``: its partial scan from the depth camera and its full
    cloud, each with its grasp candidates."""
    from . import grasps as GR
    from .depth import full_cloud, scan_scene
    from .perception import angle_deg
    from .run import _snapshot

    up = scene.object_up(d)
    wanted, views = tuple(views), {}
    scan = scan_scene(scene.model, d, scene.object_vis_geom, true_up=up, rng=rng)
    table_z = S.TABLE_TOP + ARM_TABLE_MARGIN
    appr = LYING_APPROACHES if pose.startswith("lying@") else ANY_APPROACHES

    def sample(cloud, eye=None):  # a scan that gives too few candidates is sampled again, with more seeds
        kw = dict(rng=rng, eye=eye, table_z=table_z, **appr)
        cands = GR.sample_antipodal(cloud.points, cloud.normals, spec, n_seeds=n_seeds, **kw)
        if len(cands) < MIN_CANDIDATES:
            cands = GR.sample_antipodal(cloud.points, cloud.normals, spec, n_seeds=RESAMPLE_SEEDS * n_seeds, **kw)
        return cands

    views["partial"] = (scan, sample(scan, scan.eye))
    if "full" in wanted:
        full = full_cloud(scene.world_mesh(d), true_up=up, rng=rng)
        views["full"] = (full, sample(full))
    return ArmCase(set_name, scene.obj.name, pose, scene, _snapshot(d), bool(ok), drops, views,
                   round(angle_deg(up, [0.0, 0.0, 1.0]), 2))


#: a failed attempt is followed by another, from where it left the object, at most this many in all
ATTEMPTS = 3
#: the phases after which the object has not been released: the arm backs off and tries again
RETRY_PHASES = ("move", "approach", "close", "lift", "transport")
#: of them, the phases in which the grasp itself failed: the next attempt passes over grasps near it
GRASP_FAILED_PHASES = ("approach", "close", "lift", "transport")


def _in_pick_area(scene: ArmScene, d) -> bool:
    p = scene.object_pose(d)[0]
    near = np.hypot(*(scene.world_mesh(d).vertices.mean(0)[:2] - np.asarray(S.PICK_XY))) < PICK_RADIUS
    return bool(near and p[2] > S.TABLE_TOP - 0.05)


def recover(case: ArmCase, episode: "ArmEpisode", attempt: int, spec, seed: int, case_index: int,
            n_seeds: int = 200, views=("partial", "full")) -> ArmCase | str:
    """After a failed attempt that had not released the object (``RETRY_PHASES``): the gripper
    opens, the arm retraces every target it played back to HOME, the object settles where the
    attempt left it, and the scene's depth camera scans it again, with fresh grasp candidates.
    The new case starts from that state (physics goes on; nothing is reset).  A string (why) instead
    when the object did not come to rest on the table.  It may rest away from the pick point: the
    arm then reaches for it there, or rejects every grasp it cannot reach (``unreachable``)."""
    import mujoco

    sc, d = case.scene, episode.data
    if d is None:
        return "no attempt was made"
    m = sc.model
    d.ctrl[0] = spec.max_opening / 2
    hold = sc.arm_q(d)
    for _ in range(int(round(0.3 / (m.opt.timestep * S.SUBSTEPS)))):  # let the fingers open
        d.ctrl[sc.arm_act] = hold
        mujoco.mj_step(m, d, nstep=S.SUBSTEPS)
    for qs in reversed(list(episode.played)):
        for q in reversed(list(qs)):
            d.ctrl[sc.arm_act] = q
            mujoco.mj_step(m, d, nstep=S.SUBSTEPS)
    d.ctrl[sc.arm_act] = HOME
    return _settle_and_rescan(case, d, f"{case.pose}+retry{attempt}", attempt, spec, seed, case_index, n_seeds, views)


#: a retry passes over the candidates within this distance (m) of a grasp that failed before
AVOID_RADIUS = 0.04


def select_and_plan(case: ArmCase, view: str, up, place: str, spec, max_reach_tries: int | None = None,
                    avoid=(), xy=S.PLACE_XY):
    """The grasp the selection picks with the arm's reachability in its filter, and its plan:
    ``(plan or None, info)``.  ``avoid``: world points of grasps that failed in earlier attempts;
    candidates within ``AVOID_RADIUS`` of one are passed over while others remain."""
    from . import grasps as GR

    scan, cands = case.views[view]
    if len(avoid) and cands:
        A_ = np.asarray(avoid, np.float64).reshape(-1, 3)
        far = [g for g in cands if np.linalg.norm(A_ - np.asarray(g.center), axis=1).min() > AVOID_RADIUS]
        cands = far or cands
    tries = GR.MAX_REACH_TRIES if max_reach_tries is None else max_reach_tries
    plans = {}

    def reachable(g):
        p = plan_episode(case.scene, g, scan.points, place, up, spec, xy)
        plans[id(g)] = p
        return p is not None

    if up is None:
        g, info = GR.select_grasp(cands, reachable=reachable, max_reach_tries=tries)
    else:
        g, info = GR.select_grasp(cands, scan.points, up, spec, reachable=reachable, max_reach_tries=tries)
    return (plans.get(id(g)) if g is not None else None), info


#: a regrasp lays the object on its side first: the object direction set vertical is one of these
#: turns (degrees) about the predicted up of the horizontal direction nearest the world's +Z
REGRASP_TURNS_DEG = (0.0, 90.0, -90.0, 180.0)
#: reachability checks per side direction of a regrasp
REGRASP_REACH_TRIES = 8


def side_directions(up) -> list:
    """The object directions a regrasp may set vertical: perpendicular to ``up`` (so the object is
    laid on its side), the first the one nearest the world's +Z (the smallest turn), then the
    others of ``REGRASP_TURNS_DEG`` about ``up``."""
    from scipy.spatial.transform import Rotation

    u = np.asarray(up, np.float64) / np.linalg.norm(up)
    z = np.array([0.0, 0.0, 1.0])
    h = z - (z @ u) * u
    if np.linalg.norm(h) < 0.2:  # up near the vertical: any horizontal direction, the world's x first
        h = np.cross(u, np.cross([1.0, 0.0, 0.0], u))
        if np.linalg.norm(h) < 1e-6:
            h = np.cross(u, np.cross([0.0, 1.0, 0.0], u))
    h = h / np.linalg.norm(h)
    return [Rotation.from_rotvec(math.radians(t) * u).apply(h) for t in REGRASP_TURNS_DEG]


def plan_regrasp(case: ArmCase, view: str, up, spec, avoid=()):
    """When no grasp sets the object upright from where it rests: a plan that lays it on its side
    instead (a direction of ``side_directions(up)`` vertical, i.e. the predicted up horizontal),
    set back down at the pick point (in the camera's view), from where a later attempt grasps it
    again.  ``(plan or None, info, side direction or None)``."""
    info = {}
    for u in side_directions(up):
        plan, info = select_and_plan(case, view, u, "upright", spec, max_reach_tries=REGRASP_REACH_TRIES,
                                     avoid=avoid, xy=S.PICK_XY)
        if plan is not None:
            return plan, info, u
    return None, info, None


def rescan_after_release(case: ArmCase, episode: "ArmEpisode", attempt: int, spec, seed: int, case_index: int,
                         n_seeds: int = 200, views=("partial", "full")) -> ArmCase | str:
    """After a regrasp's release: the arm goes back to HOME in joint space, the object settles
    where it was laid, and the depth camera scans it again (``_perceive``).  A string (why) when the
    object did not come to rest on the table."""
    import mujoco

    sc, d = case.scene, episode.data
    m = sc.model
    for q in joint_move(sc.arm_q(d), HOME, m.opt.timestep * S.SUBSTEPS):
        d.ctrl[sc.arm_act] = q
        mujoco.mj_step(m, d, nstep=S.SUBSTEPS)
    return _settle_and_rescan(case, d, f"{case.pose}+regrasp{attempt}", attempt, spec, seed, case_index, n_seeds,
                              views)


def _settle_and_rescan(case: ArmCase, d, pose: str, attempt: int, spec, seed: int, case_index: int, n_seeds: int,
                       views) -> ArmCase | str:
    """The new case from the scene's state ``d`` after an attempt, once the object is at rest, or
    why there is none (a string): it did not come to rest, it fell off the table, or the camera no
    longer sees enough of it (pushed out of its view)."""
    from .scene import GraspError

    sc = case.scene
    if not S.settle(sc, d, max_time=SETTLE_CAP):
        return "the object did not come to rest"
    if sc.object_pose(d)[0][2] < S.TABLE_TOP - 0.05:
        return "the object fell off the table"
    rng = np.random.default_rng([seed, case_index, 0x34, attempt])
    try:
        return _perceive(case.set_name, case.scene, d, pose, spec, rng, True, case.drops, n_seeds, views)
    except GraspError as e:
        return f"no new scan: {e}"


def run_arm_episode(case: ArmCase, plan, info, spec, record=None, keep: list | None = None) -> dict:
    """One attempt from the case's state.  ``keep``: a list the ``ArmEpisode`` is appended to
    (its final state, for ``recover``)."""
    import time

    t = time.perf_counter()
    reason = "unreachable" if info.get("n_unreachable") and info.get("reach_exhausted") else "no_grasp"
    if plan is None and info.get("n_valid", 0) > 0 and info.get("n_unreachable", 0) >= info.get("n_valid", 0):
        reason = "unreachable"
    ep = ArmEpisode(case.scene, case.state, plan, case.views["partial"][0].true_up, spec, record,
                    no_plan_reason=reason)
    out = ep.run()
    if keep is not None:
        keep.append(ep)
    out["wall_s"] = round(time.perf_counter() - t, 3)
    return out


def run_with_retries(case: ArmCase, view: str, up_for, place: str, spec, seed: int, case_index: int,
                     attempts: int = ATTEMPTS, n_seeds: int = 200, views=("partial", "full"),
                     regrasp: bool = True) -> dict:
    """Up to ``attempts`` attempts at one case: after a failure before the release
    (``RETRY_PHASES``), ``recover`` and plan again on the new scan, passing over the candidates
    near the grasps that failed (``AVOID_RADIUS``); ``up_for(case)`` gives the up estimate of a case
    (None: place as-is).  With ``regrasp``, an attempt for which no reachable grasp sets the object
    upright (and which is not the last) lays it on its side instead (``plan_regrasp``); after the
    release the object settles and is scanned again (``rescan_after_release``).  The last
    attempt's result, with ``attempts``, ``regrasps``, the first attempt's ``first_success`` and
    ``first_reason``, and every attempt's reason in ``reasons`` (``regrasped`` for a regrasp)."""
    tries, avoid = [], []
    for k in range(attempts):
        up = up_for(case)
        plan, info = select_and_plan(case, view, up, place, spec, avoid=avoid)
        side = None
        if plan is None and regrasp and up is not None and place == "upright" and k + 1 < attempts:
            plan_r, info_r, side = plan_regrasp(case, view, up, spec, avoid=avoid)
            if plan_r is not None:
                plan, info = plan_r, dict(info, regrasp=info_r)
        keep = []
        out = dict(run_arm_episode(case, plan, info, spec, keep=keep), selection=info,
                   grasp=None if plan is None else plan.grasp.to_dict())
        if side is not None and plan is not None:
            out["regrasp_side"] = [round(float(x), 4) for x in side]
            if out.get("phase") in ("settle", "done") and out.get("reason") != "fell_off_table":
                out.update(success=False, reason="regrasped", phase="regrasp")
        tries.append(out)
        if out["success"] or out.get("phase") not in RETRY_PHASES + ("regrasp",) or k + 1 == attempts:
            break
        if out["phase"] in GRASP_FAILED_PHASES:
            avoid.append(plan.grasp.center)
        if out["phase"] == "regrasp":
            case = rescan_after_release(case, keep[0], k + 1, spec, seed, case_index, n_seeds, views)
        else:
            case = recover(case, keep[0], k + 1, spec, seed, case_index, n_seeds, views)
        if isinstance(case, str):
            out["retry"] = case
            if out["reason"] == "regrasped":  # laid on its side, then lost: the case fails there
                out["reason"] = "regrasp_lost"
            break
    return dict(tries[-1], attempts=len(tries), first_success=bool(tries[0]["success"]),
                first_reason=tries[0]["reason"], reasons=[t["reason"] for t in tries],
                regrasps=sum(t["reason"] == "regrasped" for t in tries))
