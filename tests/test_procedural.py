"""The procedural library: categories, variants, determinism, upright cues, dataset building, montage."""

import subprocess
import sys

import numpy as np
import pytest
import trimesh
from shapely.geometry import MultiPoint, Point

from upright_jax.data import procedural as P
from upright_jax.data.dataset import ShapeDataset, normalize_cloud

EXPECTED = ["plane", "cabinet", "car", "chair", "lamp", "couch", "table", "watercraft",
            "bathtub", "bicycle", "cup", "dog", "fruit", "person", "bottle", "mug"]

# lamps whose arm reaches far past a heavy base (real ones balance on the base's weight,
# not on the surface centroid), so the area-centroid support test does not apply to them
CANTILEVERED = {("lamp", "arc"), ("lamp", "desk")}


def _sample(mesh, n=20000, seed=0):
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return np.asarray(pts)


def _flip_asymmetry(pts):
    """Total variation between the (height, radius) histogram and its upside-down copy."""
    z = pts[:, 2] - pts[:, 2].min()
    z = z / z.max()
    rr = np.linalg.norm(pts[:, :2] - pts[:, :2].mean(0), axis=1)
    rr = rr / rr.max()
    h, _, _ = np.histogram2d(z, rr, bins=8, range=[[0, 1], [0, 1]])
    hf, _, _ = np.histogram2d(1 - z, rr, bins=8, range=[[0, 1], [0, 1]])
    return 0.5 * np.abs(h - hf).sum() / len(pts)


def _support_gap(pts):
    """Distance from the centroid's xy to the convex hull of the lowest 5 % of the shape,
    as a fraction of the shape's xy extent (0 = the centroid is over the support)."""
    z = pts[:, 2]
    low = pts[z < z.min() + 0.05 * (z.max() - z.min())]
    hull = MultiPoint(low[:, :2]).convex_hull
    return hull.distance(Point(pts[:, :2].mean(0))) / np.ptp(pts[:, :2], 0).max()


def test_categories_and_variants_are_declared():
    assert P.CATEGORIES == EXPECTED
    assert set(P.VARIANTS) == set(EXPECTED)
    for c in EXPECTED:
        assert len(P.VARIANTS[c]) >= 3, c
    with pytest.raises(ValueError):
        P.make_mesh("spaceship", 0)


@pytest.mark.parametrize("category", EXPECTED)
def test_meshes_are_valid_and_rest_on_the_floor(category):
    for seed in range(6):
        m = P.make_mesh(category, seed)
        v = np.asarray(m.vertices)
        assert isinstance(m, trimesh.Trimesh)
        assert len(m.faces) > 20
        assert np.isfinite(v).all()
        assert m.area > 0
        assert abs(v[:, 2].min()) < 1e-9  # resting on z = 0
        assert m.faces.max() < len(v)
        ext = m.extents
        assert ext[2] > 0 and ext.max() / ext[ext > 0].min() < 100  # no stray vertices far away


def test_hanging_lamps_hang_from_a_cord_at_the_top():
    hanging = [s for s in range(60) if P.is_hanging("lamp", s)]
    standing = [s for s in range(60) if not P.is_hanging("lamp", s)]
    assert len(hanging) >= 5 and len(standing) >= 20
    assert {P.variant_of("lamp", s) for s in hanging} == set(P.HANGING["lamp"])
    for s in hanging:
        m = P.make_mesh("lamp", s)
        H = m.extents[2]
        xy = m.extents[:2].max()
        # a horizontal cut through the top fifth meets only the thin cord (or chain / column)
        sec = m.section(plane_origin=[0, 0, 0.85 * H], plane_normal=[0, 0, 1])
        assert sec is not None
        assert sec.extents[:2].max() < 0.25 * xy, (s, P.variant_of("lamp", s))
        # and the very top is the ceiling canopy, right above the lamp's centre of mass
        top = m.vertices[m.vertices[:, 2] > H - 1e-6]
        assert np.abs(top[:, :2].mean(0) - _sample(m, 5000)[:, :2].mean(0)).max() < 0.05 * xy
    for s in standing[:10]:  # standing lamps are widest at the bottom (base) or at the shade, never a cord on top
        m = P.make_mesh("lamp", s)
        top = m.vertices[m.vertices[:, 2] > 0.9 * m.extents[2]]
        assert np.ptp(top[:, :2], 0).max() > 0.02


def test_deterministic_per_category_and_seed():
    for c in EXPECTED:
        a, b = P.make_mesh(c, 7), P.make_mesh(c, 7)
        assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
        d = P.make_mesh(c, 8)
        assert a.vertices.shape != d.vertices.shape or not np.allclose(a.vertices, d.vertices)
        assert P.variant_of(c, 7) == P.variant_of(c, 7)
    # the same seed in two categories is two different shapes
    assert P.make_mesh("cup", 3).vertices.shape != P.make_mesh("mug", 3).vertices.shape or \
        not np.allclose(P.make_mesh("cup", 3).vertices, P.make_mesh("mug", 3).vertices)


def test_many_distinct_shapes():
    # 16 categories x unbounded seeds; every one of 100 seeds per category is a different mesh
    for c in EXPECTED:
        keys = set()
        for s in range(100):
            v = P.make_mesh(c, s).vertices
            keys.add((v.shape, round(float(v.sum()), 6), round(float(np.abs(v).max()), 6)))
        assert len(keys) == 100, c


@pytest.mark.parametrize("category", EXPECTED)
def test_structural_variants_really_differ(category):
    seeds = range(30)
    variants = [P.variant_of(category, s).split("-")[0] for s in seeds]
    assert len(set(variants)) >= 3, (category, set(variants))
    # parts are separate components of the triangle soup: their number varies with the shape
    parts = [len(P.make_mesh(category, s).split(only_watertight=False)) for s in seeds]
    assert len(set(parts)) >= 3, (category, parts)
    # and variants differ in structure, not only in size: their part counts are not all equal
    by_variant = {}
    for v, n in zip(variants, parts):
        by_variant.setdefault(v, set()).add(n)
    assert len(set.union(*by_variant.values())) > 1


def test_variant_semantics():
    for s in range(80):
        v = P.variant_of("chair", s)
        h = P.make_mesh("chair", s).extents[2]
        if v == "stool":
            assert h < 0.86, (s, h)  # no back rest
        else:
            assert h > 0.7, (s, v, h)  # a back rises above the seat
    for s in range(40):  # handles break the rotational symmetry of mugs and teacups
        cv, mv = P.variant_of("cup", s), P.variant_of("mug", s)
        ce, me = P.make_mesh("cup", s).extents, P.make_mesh("mug", s).extents
        if cv in ("paper", "tumbler", "stemmed"):
            assert abs(ce[0] - ce[1]) < 1e-6
        if cv == "teacup" and ce[0] - ce[1] < 0.01:  # a saucer is wider than the handle reach
            assert ce[2] < 0.1
        if mv != "travel":
            assert me[0] - me[1] > 0.015, (s, mv, me)
    dog_poses = {P.variant_of("dog", s).split("-")[0] for s in range(40)}
    dog_breeds = {P.variant_of("dog", s).split("-")[1] for s in range(40)}
    assert dog_poses == {"standing", "sitting", "lying"} and len(dog_breeds) >= 5


def test_flip_asymmetry_metric_discriminates():
    # a symmetric box and cylinder score near zero; a table (top slab on legs) scores high
    box = trimesh.creation.box((0.6, 0.5, 2.0))
    cyl = trimesh.creation.cylinder(0.3, 1.0, sections=24)
    assert _flip_asymmetry(_sample(box)) < 0.04
    assert _flip_asymmetry(_sample(cyl)) < 0.04
    table = next(s for s in range(50) if P.variant_of("table", s) == "dining")
    assert _flip_asymmetry(_sample(P.make_mesh("table", table))) > 0.3


@pytest.mark.parametrize("category", EXPECTED)
def test_shapes_have_learnable_upright_cues(category):
    for seed in range(8):
        m = P.make_mesh(category, seed)
        pts = _sample(m, seed=seed)
        H = np.ptp(pts[:, 2])
        assert 0.02 * H < pts[:, 2].mean() < 0.98 * H
        assert _flip_asymmetry(pts) > 0.05, (category, seed, P.variant_of(category, seed))
        v = P.variant_of(category, seed)
        if P.is_hanging(category, seed) or (category, v) in CANTILEVERED:
            continue
        # the lowest 5 % of the height is a support under the centre of mass
        assert _support_gap(pts) < 0.1, (category, seed, v)


def test_build_procedural_small():
    ds = P.build_procedural(32, n_points=256, seed=3, workers=1, progress=False)
    assert isinstance(ds, ShapeDataset)
    ds.validate()
    assert ds.points.shape == (32, 256, 3) and ds.points.dtype == np.float32
    assert ds.up.shape == (32, 3) and np.allclose(ds.up, [0, 0, 1])
    assert ds.category_names == EXPECTED
    assert np.array_equal(np.bincount(ds.category, minlength=16), np.full(16, 2))
    assert ds.name[0] == "plane_3_00000" and ds.name[16] == "plane_3_00001" and ds.name[31] == "mug_3_00001"
    assert all(n.startswith(EXPECTED[c] + "_3_") for n, c in zip(ds.name, ds.category))
    assert ds.source == "procedural" and ds.prerotated is False
    assert set(np.unique(ds.split)) <= {0, 1, 2}
    # clouds are normalised: centred on the centroid, unit radius
    assert np.abs(ds.points.mean(1)).max() < 1e-4
    assert np.allclose(np.linalg.norm(ds.points, axis=-1).max(1), 1.0, atol=1e-4)
    # each cloud comes from its named mesh: the cloud of shape k matches make_mesh(c, shape_seed(seed, k))
    mesh = P.make_mesh("chair", P.shape_seed(3, 1))
    cloud = ds.points[list(ds.name).index("chair_3_00001")]
    ref = normalize_cloud(_sample(mesh, 4000))
    d = np.linalg.norm(cloud[:, None] - ref[None], axis=-1).min(1)
    assert np.median(d) < 0.05
    # the upright clouds are not flip-symmetric in their own frame
    assert np.mean([_flip_asymmetry(p) for p in ds.points]) > 0.2


def test_build_procedural_is_independent_of_workers():
    a = P.build_procedural(20, n_points=64, seed=1, workers=1, progress=False)
    b = P.build_procedural(20, n_points=64, seed=1, workers=2, progress=False)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.name, b.name)
    assert np.array_equal(a.split, b.split)
    c = P.build_procedural(20, n_points=64, seed=2, workers=1, progress=False)
    assert not np.allclose(a.points, c.points)


def test_montage(tmp_path):
    out = tmp_path / "m.png"
    P.render_montage(str(out), per_category=2, categories=["chair", "lamp"])
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    seeds = P.montage_seeds("lamp", 4)
    assert len({P.variant_of("lamp", s) for s in seeds}) == 4  # the montage shows distinct variants first
    assert not list(tmp_path.glob("*.tmp*"))  # written atomically, no leftovers


def test_cli_montage(tmp_path):
    out = tmp_path / "cli.png"
    r = subprocess.run([sys.executable, "-m", "upright_jax.data.procedural", "--montage", str(out),
                        "--per-category", "1", "--seed", "2", "--categories", "cup", "mug"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:4] == b"\x89PNG"
