"""Grasp-and-place in MuJoCo (issue 10): scene, gripper, antipodal sampler, projection filter,
placement rotation.  No rendering, no model."""

import math

import numpy as np
import pytest
import trimesh

mujoco = pytest.importorskip("mujoco")

from upright_jax.grasp import grasps as GR  # noqa: E402
from upright_jax.grasp import place as PL  # noqa: E402
from upright_jax.grasp import run as RN  # noqa: E402
from upright_jax.grasp import scene as S  # noqa: E402
from upright_jax.grasp.perception import PCAUp, TruthUp, estimate_normals, scan_object  # noqa: E402

BOX = (0.05, 0.06, 0.16)  # lying on its side: 5 cm wide, easy to close across


@pytest.fixture(scope="module")
def spec():
    return GR.GripperSpec.from_xml()


@pytest.fixture(scope="module")
def box_scene():
    return S.build_scene(trimesh.creation.box(extents=BOX), name="box", collision="hull")


def _top_down(center, closing, width, quality=1.0):
    c = np.asarray(closing, np.float64)
    c /= np.linalg.norm(c)
    return GR.Grasp(np.asarray(center, np.float64), np.array([0.0, 0.0, -1.0]), c, width, quality,
                    opening=width + 2 * GR.APPROACH_CLEARANCE)


def test_gripper_spec_matches_the_mjcf(spec):
    assert spec.max_opening == pytest.approx(0.11)
    lo, hi = spec.pad_z
    assert lo < 0 < hi  # the TCP lies on the pads
    assert spec.keypoints(0.05).shape == (24, 3)


def test_every_category_is_scaled_to_fit_the_gripper_across_its_grasp_axis(spec):
    """``scene.fit_scale``: whatever the category, the extent the gripper closes across once the
    object lies on its side ends within the opening less the approach clearance on both sides, so
    every object of the experiments has a grasp (a lamp's shade too: a 23 cm shade over a hidden
    stem once left the real lamps with none); the longest extent is capped as well."""
    room = spec.max_opening - 2 * GR.APPROACH_CLEARANCE
    for cat in list(S.SIZE_LIMITS) + ["unknown"]:
        max_extent, axes, width = S.SIZE_LIMITS.get(cat, S.DEFAULT_SIZE_LIMITS)
        assert axes is not None and width <= room, cat
        wide = trimesh.creation.cylinder(radius=0.115, height=0.3)  # a shade 23 cm across, 30 cm tall
        s = S.fit_scale(wide, cat)
        ext = wide.extents * s
        across = {"x": ext[0], "y": ext[1], "xy": min(ext[0], ext[1])}[axes]
        assert across <= width + 1e-9 and ext.max() <= max_extent + 1e-9, (cat, ext)
    small = trimesh.creation.box(extents=(0.03, 0.03, 0.05))
    assert S.fit_scale(small, "lamp") == 1.0  # never enlarged


def test_scene_builds_from_a_trimesh_mesh_and_the_object_settles(box_scene):
    sc = box_scene
    obj = sc.obj
    assert obj.collision == "hull" and len(obj.pieces) == 1
    assert obj.mass == pytest.approx(S.DENSITY * np.prod(BOX), rel=1e-6)
    np.testing.assert_allclose(obj.com, [0, 0, BOX[2] / 2], atol=1e-9)
    d, settled = S.dropped(sc, 30.0)
    assert settled
    # lying on a long face: up horizontal, turned by 30 degrees about the vertical, resting on the table
    up = sc.object_up(d)
    assert abs(up[2]) < 0.02
    np.testing.assert_allclose(up[:2], [math.sin(math.radians(30)), -math.cos(math.radians(30))], atol=0.03)
    low = sc.world_mesh(d).vertices[:, 2].min()
    assert abs(low - S.TABLE_TOP) < 0.003
    assert np.linalg.norm(d.qvel[sc.object_qvel:sc.object_qvel + 6]) < 0.05


def test_coacd_or_hull_collision_for_a_concave_mesh():
    # a U shape: "auto" on a concave category decomposes it (or falls back to the hull and says so)
    parts = [trimesh.creation.box(extents=(0.02, 0.06, 0.06)).apply_translation((x, 0, 0.03)) for x in (-0.03, 0.03)]
    parts.append(trimesh.creation.box(extents=(0.08, 0.06, 0.015)).apply_translation((0, 0, 0.0075)))
    mesh = trimesh.util.concatenate(parts)
    obj = S.prepare_object(mesh, "u", "mug", collision="hull")
    assert obj.collision == "hull" and len(obj.pieces) == 1
    sc = S.Scene(obj)
    assert sc.model.ngeom > 3


def test_gripper_holds_a_box_through_a_lift(box_scene, spec):
    sc = box_scene
    d, _ = S.dropped(sc, 0.0)  # the box's long axis along -y: close across its 5 cm along x
    p, R = sc.object_pose(d)
    center = p + R @ np.array([0.0, 0.0, BOX[2] / 2])  # the box's centre
    case_state = RN._snapshot(d)
    g = _top_down(center, [1.0, 0.0, 0.0], BOX[0])
    pts = trimesh.sample.sample_surface(sc.world_mesh(d), 800, seed=0)[0]
    out = RN.Episode(sc, case_state, RN.Plan(g, "level", None, sc.object_up(d)), np.asarray(pts), spec).run()
    assert out["reason"] not in ("grasp_missed", "lift_failed", "dropped_in_transit", "table_collision"), out
    assert out["closed_opening"] == pytest.approx(BOX[0], abs=0.004)
    assert out["lift_height_m"] > 0.1  # it went up with the hand
    assert out["lift_drift_m"] < 0.004 and out["lift_drift_deg"] < 3.0  # and did not slip
    assert out["reason"] == "not_upright"  # placed level, a lying box stays lying


def _box_pipeline(box_scene, spec, seed=0):
    """Drop, scan, sample, select with the ground-truth up, and run one upright-placing episode."""
    d, _ = S.dropped(box_scene, 60.0)
    scan = scan_object(box_scene.world_mesh(d), true_up=box_scene.object_up(d), rng=np.random.default_rng(seed))
    cands = GR.sample_antipodal(scan.points, scan.normals, spec, rng=np.random.default_rng(seed), eye=scan.eye)
    up = TruthUp()([scan])[0]
    g, info = GR.select_grasp(cands, scan.points, up, spec)
    assert g is not None and info["n_valid"] > 0
    return RN.Episode(box_scene, RN._snapshot(d), RN.Plan(g, "upright", up, scan.true_up), scan.points, spec).run()


def test_box_stood_upright_by_the_full_pipeline(box_scene, spec):
    # ground-truth up, upright-guided grasp and upright placement on the scanned box
    out = _box_pipeline(box_scene, spec)
    assert out["success"], out


def test_the_same_seed_gives_the_same_episode(box_scene, spec):
    # scan, sampler and physics are deterministic: the same case twice gives the same outcome and
    # the same measurements (final tilt, lift drift, closed opening), not merely the same verdict
    a, b = _box_pipeline(box_scene, spec, seed=3), _box_pipeline(box_scene, spec, seed=3)
    assert {"final_tilt_deg", "closed_opening", "lift_drift_m"} <= set(a)
    assert a == b


def _box_cloud(extents, n=4000, seed=0):
    box = trimesh.creation.box(extents=extents)
    box.apply_translation((0, 0, extents[2] / 2))
    pts, fi = trimesh.sample.sample_surface(box, n, seed=seed)
    return np.asarray(pts), np.asarray(box.face_normals[fi])


def test_antipodal_sampler_finds_the_obvious_grasps_on_a_box(spec):
    ext = (0.06, 0.14, 0.10)  # only the 6 cm across x fits the gripper
    pts, nrm = _box_cloud(ext)
    cands = GR.sample_antipodal(pts, nrm, spec, rng=np.random.default_rng(0))
    assert len(cands) >= 20
    for g in cands:
        assert abs(g.closing[0]) > 0.99  # across the two x faces
        assert g.width == pytest.approx(ext[0], abs=0.003)
        assert g.quality > 0.95
        assert g.tilt_deg() <= 45.0 + 1e-6
        assert abs(g.center[0]) < 0.003  # centred between the faces
        assert g.keypoints(spec, g.opening)[:, 2].min() >= S.TABLE_TOP + GR.TABLE_CLEARANCE - 1e-9
    assert min(g.tilt_deg() for g in cands) < 1.0  # the straight top-down grasp is among them
    # scan normals (PCA of neighbours) give the same grasps
    est = estimate_normals(pts, eye=(0.0, 0.0, 1.0))
    est[np.einsum("ij,ij->i", est, nrm) < 0] *= -1  # outward, as a camera around the box would see
    cands2 = GR.sample_antipodal(pts, est, spec, rng=np.random.default_rng(0))
    assert len(cands2) >= 10
    assert all(abs(g.closing[0]) > 0.98 for g in cands2[:20])  # the most confident: across x
    assert np.mean([abs(g.closing[0]) > 0.98 for g in cands2]) > 0.8  # (seeds at edges tilt a few)


def test_sampler_on_a_partial_scan_infers_the_hidden_face(spec):
    # one camera sees the front, top and one side of the box: the back face is hidden
    box = trimesh.creation.box(extents=(0.05, 0.12, 0.08))
    box.apply_translation((0, 0, 0.04))
    scan = scan_object(box, rng=np.random.default_rng(0))
    seen = GR.sample_antipodal(scan.points, scan.normals, spec, rng=np.random.default_rng(0))
    inferred = GR.sample_antipodal(scan.points, scan.normals, spec, rng=np.random.default_rng(0), eye=scan.eye)
    assert len(inferred) > len(seen)
    good = [g for g in inferred if g.kind == "inferred" and abs(g.closing[0]) > 0.95]
    assert len(good) >= 10
    assert np.median([g.width for g in good]) == pytest.approx(0.05, abs=0.01)


def test_projection_filter_rejects_a_grasp_from_below(spec):
    pts, _ = _box_cloud((0.06, 0.06, 0.12))
    up = np.array([0.0, 0.0, 1.0])
    below = GR.Grasp(np.array([0.0, 0.0, 0.02]), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), 0.06, 1.0)
    side = GR.Grasp(np.array([0.0, 0.0, 0.06]), np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0]), 0.06, 1.0)
    top = GR.Grasp(np.array([0.0, 0.0, 0.09]), np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0]), 0.06, 1.0)
    assert not GR.projection_valid(below, pts, up, spec)  # the palm is under the object's bottom
    assert GR.projection_valid(side, pts, up, spec)
    assert GR.projection_valid(top, pts, up, spec)
    # the same grasp from below is fine for an object whose up points the other way
    assert GR.projection_valid(below, pts, -up, spec)
    # a side grasp too near the bottom: its fingers reach below it
    low = GR.Grasp(np.array([0.0, 0.0, 0.005]), np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0]), 0.06, 1.0)
    assert not GR.projection_valid(low, pts, up, spec)
    g, info = GR.select_grasp([below, side, top], pts, up, spec)
    assert info["n_valid"] == 2
    assert g is side  # closing plane (x, y) perpendicular to up


def test_without_upright_the_most_confident_grasp_is_taken(spec):
    a = GR.Grasp(np.zeros(3), np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0]), 0.05, 0.95)
    b = GR.Grasp(np.zeros(3), np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]), 0.05, 0.99)
    assert GR.select_grasp([a, b])[0] is b
    assert GR.select_grasp([]) == (None, {"n_candidates": 0, "n_valid": 0})


def test_placement_rotation_maps_the_predicted_up_to_z():
    rng = np.random.default_rng(0)
    ups = list(rng.normal(size=(50, 3))) + [np.array([0, 0, 1.0]), np.array([0, 0, -1.0]), np.array([1e-12, 0, -1.0])]
    for u in ups:
        u = u / np.linalg.norm(u)
        R = PL.placement_rotation(u)
        np.testing.assert_allclose(R @ u, [0, 0, 1], atol=1e-9)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
        assert np.linalg.det(R) == pytest.approx(1.0)
    # the place pose carries the grasped points: predicted up -> +Z, lowest point just above the table
    pts, _ = _box_cloud((0.05, 0.05, 0.15))
    R_obj = S.lying_rotation(40.0)
    world = pts @ R_obj.T + np.array([0.1, 0.0, 0.025])
    up = R_obj @ np.array([0.0, 0.0, 1.0])
    hand_p, hand_R = world.mean(0) + np.array([0, 0, 0.01]), np.eye(3)
    turn = PL.placement_rotation(up)
    p, R = PL.place_pose(hand_p, hand_R, world, turn)
    moved = (world - hand_p) @ hand_R @ R.T + p
    np.testing.assert_allclose(R @ hand_R.T @ up, [0, 0, 1], atol=1e-9)
    assert moved[:, 2].min() == pytest.approx(S.TABLE_TOP + PL.CLEARANCE, abs=1e-9)
    np.testing.assert_allclose(moved[:, :2].mean(0), S.PLACE_XY, atol=1e-9)
    # level placement brings the approach back to -Z
    tilted = PL.placement_rotation([0.3, 0.2, 1.0])
    np.testing.assert_allclose(PL.level_rotation(tilted) @ -tilted[:, 2], [0, 0, -1], atol=1e-9)


def test_estimators_on_a_lying_bottle_like_cloud():
    # a cylinder (body) with a thin neck, lying along +x: PCA's axis, signed toward the neck
    rng = np.random.default_rng(0)
    body = np.c_[rng.uniform(0, 0.2, 3000), rng.normal(0, 1, (3000, 2))]
    body[:, 1:] = 0.035 * body[:, 1:] / np.linalg.norm(body[:, 1:], axis=1, keepdims=True)
    neck = np.c_[rng.uniform(0.2, 0.28, 300), rng.normal(0, 1, (300, 2))]
    neck[:, 1:] = 0.012 * neck[:, 1:] / np.linalg.norm(neck[:, 1:], axis=1, keepdims=True)

    class _Scan:
        points = np.concatenate([body, neck])
        true_up = np.array([1.0, 0.0, 0.0])

    np.testing.assert_allclose(PCAUp()([_Scan()])[0], [1, 0, 0], atol=0.02)
    np.testing.assert_allclose(TruthUp()([_Scan()])[0], [1, 0, 0])
