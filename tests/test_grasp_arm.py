"""Grasp-and-place with the Franka Panda (issue 34): the arm reaches what it is told, an
unreachable grasp is rejected by the selection's filter, a success needs the object at rest, and a
run is deterministic for a seed.  Skipped without mujoco or gymnasium-robotics (the arm's model)."""

import math

import numpy as np
import pytest
import trimesh

mujoco = pytest.importorskip("mujoco")

from upright_jax.grasp import arm as A, arm_episode as AE  # noqa: E402
from upright_jax.grasp import grasps as GR  # noqa: E402
from upright_jax.grasp import scene as S  # noqa: E402

try:
    A.franka_assets()
except A.ArmUnavailable as e:  # pragma: no cover - the grasp extra is not installed
    pytest.skip(str(e), allow_module_level=True)

BOX = (0.05, 0.06, 0.16)


@pytest.fixture(scope="module")
def spec():
    return GR.GripperSpec.from_xml()


@pytest.fixture(scope="module")
def box_arm():
    obj = S.prepare_object(trimesh.creation.box(extents=BOX), "box", collision="hull")
    return A.ArmScene(obj)


def test_the_arm_scene_has_gravity_limits_and_position_actuators(box_arm):
    m = box_arm.model
    assert m.opt.gravity[2] == pytest.approx(-9.81)
    assert len(box_arm.arm_act) == 7 and all(m.actuator_gaintype[a] == 0 for a in box_arm.arm_act)
    assert np.all(m.jnt_limited[[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in A.ARM_JOINTS]])
    # the gripper hangs on the flange: no free joint of its own, no mocap
    assert m.nmocap == 0 and m.njnt == 1 + 7 + 1 + 2  # the object's free joint, the arm, the wrist, the fingers
    # forces are bounded as on the real arm (87 / 12 N·m)
    np.testing.assert_allclose(np.abs(m.actuator_forcerange[box_arm.arm_act]).max(1), [87] * 4 + [12] * 3)


def test_the_arm_reaches_a_commanded_pose(box_arm):
    sc = box_arm
    target = np.array([0.05, 0.12, 0.20])
    R = S.rot_z(0.3)  # a top-down hand (its +z up: the approach is -z), turned about the vertical
    q, ok, err = sc.ik.solve(target, R, A.HOME)
    assert ok and err[0] < A.IK_TOL_M and err[1] < A.IK_TOL_DEG
    assert np.all(q >= sc.arm_range[:, 0]) and np.all(q <= sc.arm_range[:, 1])
    # driven there under gravity by the joint position actuators (a 1 s joint-space move, then 0.5 s)
    d = sc.new_data()
    q0 = sc.arm_q(d)
    n = 50
    for k in range(1, n + 26):
        s = min(k / n, 1.0)
        d.ctrl[sc.arm_act] = q0 + (10 * s**3 - 15 * s**4 + 6 * s**5) * (q - q0)
        mujoco.mj_step(sc.model, d, nstep=S.SUBSTEPS)
    p, Rc = sc.tcp_pose(d)
    assert np.linalg.norm(p - target) < 0.005
    ang = math.degrees(math.acos(np.clip((np.trace(R.T @ Rc) - 1) / 2, -1, 1)))
    assert ang < 2.0


def _top_down(center, quality):
    return GR.Grasp(np.asarray(center, np.float64), np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0]),
                    BOX[0], quality, opening=BOX[0] + 2 * GR.APPROACH_CLEARANCE)


def test_an_unreachable_grasp_is_rejected_by_the_filter(box_arm, spec):
    sc = box_arm
    d, _ = S.dropped(sc, 0.0)
    p, R = sc.object_pose(d)
    center = p + R @ np.array([0.0, 0.0, BOX[2] / 2])
    pts = np.asarray(trimesh.sample.sample_surface(sc.world_mesh(d), 600, seed=0)[0])
    up = sc.object_up(d)
    far = _top_down(center + np.array([-0.9, 0.0, 0.0]), 0.99)  # 1.5 m from the base: out of reach
    near = _top_down(center, 0.90)
    assert AE.plan_episode(sc, far, pts, "upright", up, spec) is None
    assert AE.plan_episode(sc, near, pts, "upright", up, spec) is not None

    def reachable(g):
        return AE.plan_episode(sc, g, pts, "upright", up, spec) is not None

    g, info = GR.select_grasp([far, near], reachable=reachable)  # the most confident first: rejected
    assert g is near and info["n_unreachable"] == 1
    g, info = GR.select_grasp([far], reachable=reachable)
    assert g is None and info["n_unreachable"] == 1 and info["reach_exhausted"]


def test_a_success_needs_the_object_at_rest(box_arm):
    sc = box_arm
    d = sc.new_data()
    sc.set_object(d, S.drop_pose(sc.obj, np.eye(3)), np.eye(3))  # standing upright
    mujoco.mj_forward(sc.model, d)
    assert S.settle(sc, d)
    plan = AE.ArmPlan(None, np.eye(3), "upright", np.array([0.0, 0.0, 1.0]), A.HOME, None, [], [], None, None, False)
    d.qvel[sc.object_qvel + 5] = 4.0  # spinning about its (vertical) up axis: upright, not at rest
    rest, waited = AE.at_rest(sc, d, cap=0.1)
    assert not rest and waited >= 0.1
    verdict = AE.judge(sc, d, plan, sc.object_up(d), rest)
    assert verdict["final_tilt_deg"] <= 15 and not verdict["success"] and verdict["reason"] == "not_at_rest"
    rest, _ = AE.at_rest(sc, d)  # friction stops it
    assert rest
    assert AE.judge(sc, d, plan, sc.object_up(d), rest)["success"]


def _one_run(sc, spec, seed):
    case = AE.make_arm_case("test", sc, "lying@60", spec, seed, 0, n_seeds=60, views=("partial",))
    up = case.views["partial"][0].true_up
    plan, info = AE.select_and_plan(case, "partial", up, "upright", spec)
    out = AE.run_arm_episode(case, plan, info, spec)
    out.pop("wall_s")
    return case, out


@pytest.fixture(scope="module")
def box_run(box_arm, spec):
    """One seeded run of the box lying on its side, stood up with the true up (shared by the tests
    that read it)."""
    return _one_run(box_arm, spec, seed=3)


def test_a_run_is_deterministic_for_a_seed(box_arm, spec, box_run):
    c1, a = box_run
    c2, b = _one_run(box_arm, spec, seed=3)
    np.testing.assert_array_equal(c1.views["partial"][0].points, c2.views["partial"][0].points)
    assert {"final_tilt_deg", "closed_opening", "lift_drift_m"} <= set(a), a
    assert a == b
    assert a["success"], a  # a box on its side, stood up by the arm with the true up


def test_the_set_down_stops_at_the_first_contact_and_backs_out_from_there(box_run):
    """The guarded set-down: the hand lowers the object until it touches the table (not to the
    planned height, 12 mm above it), releases it there, and backs out from where it stopped."""
    _, a = box_run
    assert a["set_down"] in ("object", "gripper") and a["success"], a
    assert a["release_gap_m"] < 0.003, a  # released on the table, not dropped
    assert a["set_down_gap_m"] < -0.005, a  # below the planned pose (12 mm of air under the lowest scanned point)
    assert a["retreat"] == "from_stop", a  # the retreat was planned again from where the hand stopped


def test_a_retry_starts_where_the_failed_attempt_left_the_object(box_arm, spec):
    """A grasp that closes on air fails before the release; ``recover`` backs the arm off to
    HOME, lets the object settle where it was left and scans it again, and the next attempt from
    that state succeeds.  A failure after the release is final."""
    import dataclasses

    sc = box_arm
    case = AE.make_arm_case("test", sc, "lying@60", spec, 3, 0, n_seeds=60, views=("partial",))
    scan, cands = case.views["partial"]
    g, _ = GR.select_grasp(cands, scan.points, scan.true_up, spec)
    air = dataclasses.replace(g, center=np.asarray(g.center) + np.array([0.0, 0.0, 0.12]))
    plan = AE.plan_episode(sc, air, scan.points, "upright", scan.true_up, spec)
    assert plan is not None
    keep = []
    out = AE.run_arm_episode(case, plan, {}, spec, keep=keep)
    assert out["reason"] == "grasp_missed" and out["phase"] in AE.RETRY_PHASES, out
    left = sc.object_pose(keep[0].data)[0].copy()
    retry = AE.recover(case, keep[0], 1, spec, 3, 0, n_seeds=60, views=("partial",))
    assert isinstance(retry, AE.ArmCase) and retry.pose == "lying@60+retry1" and retry.settled, retry
    d = AE.ArmEpisode(sc, retry.state, None, None, spec)._restore()
    assert np.abs(sc.arm_q(d) - A.HOME).max() < 0.05  # the arm is back at HOME
    assert np.linalg.norm(sc.object_pose(d)[0] - left) < 0.01  # the object where the attempt left it
    assert d.time > case.state["time"]  # physics went on, nothing was reset
    plan2, info2 = AE.select_and_plan(retry, "partial", retry.views["partial"][0].true_up, "upright", spec)
    assert AE.run_arm_episode(retry, plan2, info2, spec)["success"]

    # placed as-is, the box lies on its side again: a failure after the release is not retried
    res = AE.run_with_retries(case, "partial", lambda c: None, "level", spec, 3, 0, attempts=3, n_seeds=60,
                              views=("partial",))
    assert res["reasons"] == ["not_upright"] and res["attempts"] == 1 and not res["first_success"], res


def test_side_directions_lay_the_object_on_its_side():
    for up in ([0.3, -0.2, -0.93], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]):
        u = np.asarray(up) / np.linalg.norm(up)
        dirs = AE.side_directions(u)
        assert len(dirs) == len(AE.REGRASP_TURNS_DEG)
        for h in dirs:  # unit, perpendicular to up: the predicted up ends horizontal
            assert np.linalg.norm(h) == pytest.approx(1.0) and abs(h @ u) < 1e-9
        # the first is the one nearest the world's vertical (the smallest turn)
        assert dirs[0][2] == pytest.approx(max(h[2] for h in dirs)) and dirs[0][2] >= -1e-9
    np.testing.assert_allclose(AE.side_directions([1.0, 0.0, 0.0])[0], [0.0, 0.0, 1.0], atol=1e-9)


def test_a_regrasp_lays_an_upside_down_cup_on_its_side_then_stands_it_up(spec):
    """A cylinder standing on its top: no grasp the arm can reach turns it over in one move, so
    the attempt is rejected (``unreachable``).  With regrasps the arm first lays it on its side
    (its up horizontal), it settles, is scanned again, and the next attempt stands it upright."""
    obj = S.prepare_object(trimesh.creation.cylinder(radius=0.03, height=0.11), "cylinder", collision="hull")
    sc = A.ArmScene(obj)
    d, ok = AE.drop_and_settle(sc, np.diag([1.0, -1.0, -1.0]))
    assert ok and sc.object_up(d)[2] < -0.99
    case = AE._perceive("test", sc, d, "upside_down", spec, np.random.default_rng(3), ok, 1, 60, ("partial",))

    def truth(c):
        return c.views["partial"][0].true_up

    once = AE.run_with_retries(case, "partial", truth, "upright", spec, 3, 0, n_seeds=60, views=("partial",),
                               regrasp=False)
    assert not once["success"] and once["reasons"] == ["unreachable"], once
    res = AE.run_with_retries(case, "partial", truth, "upright", spec, 3, 0, n_seeds=60, views=("partial",))
    assert res["success"] and res["regrasps"] >= 1 and res["reasons"][0] == "regrasped", res
    assert res["attempts"] == res["regrasps"] + 1 <= AE.ATTEMPTS
