"""Scans: complete, partial (random viewpoint) and single (Kinect-like, fixed viewpoint) clouds."""

import numpy as np
import pytest
import trimesh

from upright_jax.data import scans
from upright_jax.data.dataset import DatasetError

EXT = np.array([2.0, 1.0, 0.5])  # box half sizes 1, 0.5, 0.25
EPS = 1e-6


@pytest.fixture(scope="module")
def box():
    return trimesh.creation.box(extents=EXT)


def _check_cloud(p, n):
    assert p.shape == (n, 3) and p.dtype == np.float32
    assert np.isfinite(p).all()
    np.testing.assert_allclose(p.mean(0), 0.0, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(p, axis=1).max(), 1.0, rtol=1e-5)


def test_scan_types():
    assert scans.SCAN_TYPES == ("complete", "partial", "single")


@pytest.mark.parametrize("scan", scans.SCAN_TYPES)
def test_make_cloud_shape_norm_determinism(box, scan):
    a, ua = scans.make_cloud(box, scan, 512, np.random.default_rng(3))
    b, ub = scans.make_cloud(box, scan, 512, np.random.default_rng(3))
    c, _ = scans.make_cloud(box, scan, 512, np.random.default_rng(4))
    _check_cloud(a, 512)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ua, ub)
    assert not np.array_equal(a, c)
    assert ua.shape == (3,) and abs(np.linalg.norm(ua) - 1) < 1e-5
    if scan != "single":
        np.testing.assert_array_equal(ua, [0, 0, 1])


def test_complete_covers_every_face(box):
    p, _ = scans.make_cloud(box, "complete", 2048, np.random.default_rng(0))
    for ax in range(3):
        assert (p[:, ax] < p[:, ax].min() + 1e-4).sum() > 10
        assert (p[:, ax] > p[:, ax].max() - 1e-4).sum() > 10


def test_depth_scan_from_plus_x_sees_only_the_plus_x_face(box):
    hits = scans.depth_scan(box, eye=(5.0, 0, 0), target=(0, 0, 0), width=80, height=60, fov=40)
    assert len(hits) > 100
    np.testing.assert_allclose(hits[:, 0], 1.0, atol=EPS)  # all on the +X face
    assert not (hits[:, 0] < -1 + 1e-3).any()  # none on the hidden -X face


def test_depth_scan_from_a_corner_sees_three_faces_not_the_hidden_three(box):
    hits = scans.depth_scan(box, eye=(4.0, 3.0, 2.0), target=(0, 0, 0), width=120, height=90, fov=50)
    half = EXT / 2
    on_visible = np.abs(hits - half) < 1e-6  # (M, 3): on the +X, +Y, +Z faces
    assert on_visible.any(axis=1).all()  # every hit lies on a face that faces the camera
    for ax in range(3):
        on_hidden = np.abs(hits[:, ax] + half[ax]) < 1e-6
        # a hit on an edge belongs to a visible face too; none lies inside a hidden face
        assert not (on_hidden & ~on_visible.any(axis=1)).any(), f"points on the hidden -{'XYZ'[ax]} face"
        assert on_visible[:, ax].sum() > 50


def test_partial_fixed_view_only_the_visible_face(box):
    # from +X every point lies on the +X face: one x value after normalisation
    p = scans.partial(box, 1024, np.random.default_rng(0), view=(1.0, 0, 0))
    _check_cloud(p, 1024)
    assert np.ptp(p[:, 0]) < 1e-5
    assert np.ptp(p[:, 1]) > 0.5 and np.ptp(p[:, 2]) > 0.2


def test_partial_random_views_never_see_opposite_faces(box):
    """From outside a convex box, the +A and -A faces are never both visible: for every axis, at
    most one of the two extreme planes of the cloud holds points."""
    rng = np.random.default_rng(1)
    for _ in range(8):
        p, view = scans.partial(box, 1024, rng, return_viewpoint=True)
        _check_cloud(p, 1024)
        seen = 0
        for ax in range(3):
            if np.ptp(p[:, ax]) < 1e-5:  # a single face, seen head-on along this axis
                seen += 1
                continue
            at_min = (np.abs(p[:, ax] - p[:, ax].min()) < 1e-5).sum()
            at_max = (np.abs(p[:, ax] - p[:, ax].max()) < 1e-5).sum()
            assert min(at_min, at_max) <= 2, (view, ax, at_min, at_max)
            seen += max(at_min, at_max) > 2
        assert 1 <= seen <= 3


def test_single_identity_sees_only_the_top_face(box):
    p, up = scans.single(box, 1024, np.random.default_rng(0), rotation="none")
    _check_cloud(p, 1024)
    np.testing.assert_allclose(up, [0, 0, 1], atol=1e-6)
    assert np.ptp(p[:, 2]) < 1e-5  # one plane: the top face; the bottom face gets no points
    # the top face is 2 x 1: the cloud keeps its aspect
    assert 1.8 < np.ptp(p[:, 0]) / np.ptp(p[:, 1]) < 2.2


def test_single_upside_down_sees_the_bottom_and_rotates_up():
    # a mesh whose top and bottom differ: a cone (base disc at z=0, apex up)
    cone = trimesh.creation.cone(radius=0.5, height=1.0, sections=64)
    R = np.diag([1.0, -1.0, -1.0])  # rotation by 180 degrees about X
    p, up = scans.single(cone, 1024, np.random.default_rng(0), rotation=R)
    np.testing.assert_allclose(up, [0, 0, -1], atol=1e-6)
    assert np.ptp(p[:, 2]) < 1e-5  # only the flat base faces the camera
    p2, up2 = scans.single(cone, 1024, np.random.default_rng(0), rotation="none")
    assert np.ptp(p2[:, 2]) > 0.3  # the lateral surface, apex toward the camera


def test_single_up_is_R_up_and_in_the_upper_hemisphere(box):
    rng = np.random.default_rng(5)
    for _ in range(20):
        p, up, R = scans.single(box, 256, rng, return_rotation=True)
        np.testing.assert_allclose(up, R @ [0, 0, 1], atol=1e-6)
        assert up[2] >= -1e-6
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
        assert abs(np.linalg.det(R) - 1) < 1e-9


def test_single_default_fov_sees_the_whole_object():
    # a sphere fills its bounding sphere: with the defaults its scan must not be cropped
    sph = trimesh.creation.icosphere(subdivisions=4)
    hits = scans.depth_scan(sph.copy().apply_scale(0.5), eye=(0, 0, 1.5), target=(0, 0, 0),
                            width=320, height=240, fov=(57.0, 43.0), up_hint=(0, 1, 0))
    # the silhouette of the sphere is seen whole: the visible cap reaches its full radius in x and y
    rim = np.hypot(hits[:, 0], hits[:, 1]).max()
    assert rim > 0.45
    assert hits[:, 1].max() > 0.45 and hits[:, 1].min() < -0.45


def test_single_depth_noise_moves_points_off_the_face(box):
    p, _ = scans.single(box, 512, np.random.default_rng(0), rotation="none", depth_noise=0.01)
    assert np.ptp(p[:, 2]) > 1e-3


def test_random_rotation_distributions():
    rng = np.random.default_rng(0)
    hz = np.array([scans.random_rotation(rng, "hemisphere")[:, 2] for _ in range(2000)])
    assert hz[:, 2].min() >= -1e-9  # the paper's distribution keeps up in the upper hemisphere
    sz = np.array([scans.random_rotation(rng, "sphere")[:, 2] for _ in range(2000)])
    assert (sz[:, 2] < 0).mean() == pytest.approx(0.5, abs=0.05)
    assert abs(np.median(np.degrees(np.arccos(np.clip(hz[:, 2], -1, 1)))) - 22.7) < 3  # notes: 22.7 deg
    with pytest.raises(DatasetError):
        scans.random_rotation(rng, "bogus")


def test_too_few_hits_raises(box):
    with pytest.raises(DatasetError, match="fewer than"):
        scans.partial(box, 64, np.random.default_rng(0), width=2, height=2, max_tries=3)
    with pytest.raises(DatasetError, match="fewer than"):
        scans.single(box, 64, np.random.default_rng(0), width=2, height=2, max_tries=3)


def test_unknown_scan_and_params(box):
    with pytest.raises(DatasetError, match="unknown scan"):
        scans.make_cloud(box, "lidar", 64, np.random.default_rng(0))
    with pytest.raises(DatasetError):
        scans.make_cloud(box, "complete", 64, np.random.default_rng(0), depth_noise=0.1)
