"""Candidate ups, their features and the ranker (upright_jax.candidates, issue 31).  Fast: no model."""

import numpy as np
import pytest

from upright_jax import candidates as C


def surface(mesh, n, seed=0):
    """n points on a trimesh's surface, by area, seeded."""
    rng = np.random.default_rng(seed)
    tri = np.asarray(mesh.triangles)
    a = np.asarray(mesh.area_faces)
    f = rng.choice(len(tri), size=n, p=a / a.sum())
    r = rng.random((n, 2))
    flip = r.sum(1) > 1
    r[flip] = 1 - r[flip]
    t = tri[f]
    return t[:, 0] + r[:, :1] * (t[:, 1] - t[:, 0]) + r[:, 1:] * (t[:, 2] - t[:, 0])


def box_points(extents=(2.0, 1.0, 0.5), n=3000, seed=0):
    import trimesh

    return surface(trimesh.creation.box(extents=extents), n, seed)


def cone_points(n=3000, seed=0):
    import trimesh

    m = trimesh.creation.cone(radius=1.0, height=1.5, sections=48)  # base at z = 0, apex at z = 1.5
    return surface(m, n, seed)


def table_points(n=4000, seed=0):
    import trimesh

    parts = [trimesh.creation.box(extents=(2.0, 1.2, 0.1), transform=trimesh.transformations.translation_matrix([0, 0, 1.0]))]
    for x in (-0.9, 0.9):
        for y in (-0.5, 0.5):
            parts.append(trimesh.creation.box(extents=(0.1, 0.1, 1.0),
                                              transform=trimesh.transformations.translation_matrix([x, y, 0.5])))
    return surface(trimesh.util.concatenate(parts), n, seed)


def feats(points, ups):
    ups = np.asarray(ups, np.float64)
    x = C.candidate_features(points, ups, [{} for _ in ups])
    return {f: x[:, i] for i, f in enumerate(C.FEATURES)}


def test_hull_planes_of_a_turned_box_are_its_faces():
    R = C.random_rotation(np.random.default_rng(3))
    p = box_points() @ R.T
    ups, areas = C.hull_planes(C.normalize_cloud(p))
    faces = np.concatenate([np.eye(3), -np.eye(3)]) @ R.T  # outward face normals, turned
    # the six largest planes are the six faces (inward normals), the two largest the 2 x 1 faces
    assert len(ups) >= 6
    d = C.angles_deg(ups[:6, None], -faces[None])  # (6, 6)
    assert d.min(1).max() < 1.0 and len(set(d.argmin(1))) == 6
    assert set(d[:2].argmin(1)) == {2, 5}
    assert areas[0] == pytest.approx(areas[1], rel=0.03) and areas[1] > 1.9 * areas[2]


def test_candidates_turn_with_the_cloud():
    p = table_points(2000)
    R = C.random_rotation(np.random.default_rng(7))
    u0, _ = C.candidate_ups(p, sources=("pca", "hull"))
    u1, _ = C.candidate_ups(p @ R.T, sources=("pca", "hull"))
    assert len(u0) == len(u1) <= C.MAX_CANDIDATES
    # every candidate of the turned cloud is a turned candidate of the cloud (signs of axes aside)
    assert C.angles_deg(u1[:, None], (u0 @ R.T)[None]).min(1).max() < 0.5


def test_box_features_known_answers():
    p = box_points()
    r = np.linalg.norm([1.0, 0.5, 0.25])  # the corner: unit radius after normalisation
    f = feats(p, [[0, 0, 1.0], [1.0, 0, 0]])
    assert f["inside"][0] == 1 and f["inside"][1] == 1
    assert f["margin"][0] == pytest.approx(0.5 / r, abs=0.02)  # on the 2 x 1 face: half the short side
    assert f["margin"][1] == pytest.approx(0.25 / r, abs=0.02)  # on the 1 x 0.5 end
    assert f["support_area"][0] == pytest.approx(2.0 / r**2, rel=0.05)
    assert f["com_height_abs"][0] == pytest.approx(0.25 / r, abs=0.01)
    assert f["com_height"][0] == pytest.approx(0.5, abs=0.01)
    assert f["tip_deg"][0] == pytest.approx(np.degrees(np.arctan2(0.5, 0.25)), abs=2.0)
    assert f["base_frac"][0] == pytest.approx(2.0 / 7.0, abs=0.03)  # the face's share of the area
    assert f["sym_rot"][0] < 2.0 and f["sym_flip"][0] < 2.0  # a box is symmetric both ways


def test_cone_features_known_answers():
    p = cone_points()
    f = feats(p, [[0, 0, 1.0], [0, 0, -1.0]])
    assert f["inside"][0] == 1 and f["margin"][0] > 0.4  # on its base
    # on its apex: a point (the contact band's tiny disc), it tips at the slightest push
    assert f["margin"][1] < 0.03 and f["tip_deg"][1] < 5.0 < 20.0 < f["tip_deg"][0]
    assert f["base_frac"][0] > 5 * f["base_frac"][1]
    assert f["above_frac"][0] < 0.5 < f["above_frac"][1]  # the mass is low when it stands on its base
    assert f["sym_rot"][0] < 2.0 and f["sym_flip"][0] > 2.0  # round, but not the same upside down


def test_table_features_known_answers():
    p = table_points()
    f = feats(p, [[0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0]])
    assert f["inside"][0] == 1 and f["inside"][1] == 1
    # on its legs: the feet span 1.9 x 1.1 (outer edges), less wide than the top (2.0 x 1.2)
    assert f["support_area"][0] < f["support_area"][1]
    assert f["base_frac"][0] < 0.05 < f["base_frac"][1]  # only the feet touch; upside down the top does
    assert f["com_height"][0] > 0.5 > f["com_height"][1]  # the top is heavy
    assert f["margin"][2] < f["margin"][0]  # on its side it is narrower


def test_procedural_coverage_in_known_poses():
    from upright_jax.data.procedural import build_procedural

    ds = build_procedural(10, 384, seed=0, scan="complete", progress=False)
    out = C.prepare(ds.points, ds.up, None, seed=0, features=False, baselines=False)
    hit = [C.angles_deg(u, t[None]).min() <= 10.0 for u, t in zip(out["ups"], out["true"])]
    # geometry alone (principal axes and hull planes) covers most of them (15 of the first 16 on 2026-12-20)
    assert np.mean(hit) >= 0.7
    assert all(len(u) <= C.MAX_CANDIDATES for u in out["ups"])
    # no two candidates of a cloud within the de-duplication angle
    for u in out["ups"]:
        d = C.angles_deg(u[:, None], u[None]) + 180 * np.eye(len(u))
        assert d.min() >= C.DEDUP_DEG


def _toy(seed):
    rng = np.random.default_rng(seed)
    groups = rng.integers(4, 10, size=60)
    x = rng.normal(size=(groups.sum(), len(C.FEATURES))).astype(np.float32)
    g = np.zeros(groups.sum(), np.int32)
    s = 0
    for n in groups:  # in each shape the candidate with the largest margin is right
        g[s + np.argmax(x[s: s + n, C.FEATURES.index("margin")])] = 3
        s += n
    return x, g, groups


def test_ranker_is_deterministic_for_a_seed_and_learns():
    x, g, groups = _toy(0)
    a = C.Ranker(seed=1, n_estimators=40).fit(x, g, groups).score(x)
    b = C.Ranker(seed=1, n_estimators=40).fit(x, g, groups).score(x)
    np.testing.assert_array_equal(a, b)
    xt, gt, gr = _toy(1)
    r = C.Ranker(seed=1, n_estimators=40).fit(x, g, groups)
    starts = np.concatenate([[0], np.cumsum(gr)[:-1]])
    # scored one shape at a time, as it is used (its order features compare one shape's candidates)
    top = [gt[s + np.argmax(r.score(xt[s: s + n]))] == 3 for s, n in zip(starts, gr)]
    assert np.mean(top) > 0.6  # chance is about 1/7


def test_ranker_save_load_round_trip(tmp_path):
    x, g, groups = _toy(0)
    r = C.Ranker(seed=0, n_estimators=20).fit(x, g, groups)
    r.save(str(tmp_path / "ranker.txt"))
    np.testing.assert_allclose(C.Ranker.load(str(tmp_path / "ranker.txt")).score(x), r.score(x), rtol=1e-6)


def test_profile_of_a_table_counts_its_legs_and_sees_it_upside_down():
    p = table_points()
    f = feats(p, [[0, 0, 1.0], [0, 0, -1.0]])
    assert f["legs"][0] == 4 and f["legs"][1] == 1  # four feet touch the floor; upside down, the top
    # the lowest slab of the upright table is its four feet, the highest its top
    assert f["foot_low"][0] > 0.8 and f["foot_high"][0] > 0.8  # the feet span nearly the top's footprint
    assert f["share7"][0] > 3 * f["share3"][0]  # the top holds more points than a band of the legs
    assert f["share0"][1] == pytest.approx(f["share7"][0], abs=0.02)  # upside down, the top is at the bottom
    # each profile feature against its opposite is the difference of the two views
    for name in ("legs", "share7", "reach0", "foot_low"):
        assert f[f"{name}_vs_opposite"][0] == pytest.approx(f[name][0] - f[name][1], abs=1e-5)
        assert f[f"{name}_vs_opposite"][1] == pytest.approx(f[name][1] - f[name][0], abs=1e-5)


def test_shared_profiles_symmetry_and_legs_equal_their_plain_definitions():
    """The fast paths of ``candidate_features`` compute what the plain definitions do: ``profiles``
    (footprints hulled once for the shape and upside down) against ``profile`` of the flipped
    cloud, the batched ``_symmetry`` against one query a map, ``_legs`` against scipy's connected
    components."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    p = C.normalize_cloud(table_points(2000))
    rng = np.random.default_rng(3)
    ups = C.unit(np.concatenate([[[0, 0, 1.0]], rng.normal(size=(5, 3))]))
    frames = [C._frame(u) for u in ups]
    for fr in frames:
        q = p @ fr.T
        up, down = C.profiles(q)
        np.testing.assert_allclose(up, C.profile(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(down, C.profile(q * np.array([1.0, -1.0, -1.0])), rtol=0, atol=1e-12)
    ps = p[:256]
    tree = cKDTree(ps)
    floor = float(tree.query(ps, k=2)[0][:, 1].mean())
    maps = np.stack([C._symmetry_maps(u, fr, ps) for u, fr in zip(ups, frames)])
    got = C._symmetry(ps, tree, floor, maps)
    for c in range(len(ups)):
        err = [float(tree.query(ps @ m.T)[0].mean()) / floor for m in maps[c]]
        np.testing.assert_allclose(got[c], [err[0], min(err[1], err[2]), err[3]], rtol=1e-12)
    assert got[0, 0] < 2.0 and got[0, 2] > 2.0  # the table turns onto itself about its vertical, not when flipped
    for seed in range(20):
        xy = np.random.default_rng(seed).random((int(np.random.default_rng(seed).integers(0, 60)), 2)) * 0.4
        want = 0
        if len(xy) >= 3:
            pairs = cKDTree(xy).query_pairs(C.LEG_LINK, output_type="ndarray")
            g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(xy), len(xy)))
            want = int((np.bincount(connected_components(g, directed=False)[1]) >= 3).sum())
        assert C._legs(xy) == want, seed


def test_cone_profile_narrows_upward():
    f = feats(cone_points(), [[0, 0, 1.0], [0, 0, -1.0]])
    assert f["reach_slope"][0] < 0 < f["reach_slope"][1]  # on its base it narrows with height
    assert f["foot_low"][0] > 0.6 > 0.05 > f["foot_high"][0]  # the base is the whole footprint, the apex nothing
    assert f["low_offset"][0] < 0.05 and f["high_offset"][0] < 0.1  # round about the vertical


def test_views_features_are_the_mass_over_the_views():
    p = box_points(n=1000)
    ups = np.array([[0, 0, 1.0], [1.0, 0, 0]])
    grid = np.concatenate([np.eye(3), -np.eye(3), C.unit(np.random.default_rng(0).normal(size=(400, 3)))])
    # three views: two put all their mass near +z, one near +x
    masses = []
    for target in ([0, 0, 1.0], [0, 0, 1.0], [1.0, 0, 0]):
        w = (grid @ np.asarray(target) >= np.cos(np.radians(10))).astype(np.float64)
        masses.append(w / w.sum())
    views = (np.stack([grid] * 3), np.stack(masses), np.array([[0, 0, 1.0], [0, 0, 1.0], [1.0, 0, 0]]))
    x = C.candidate_features(p, ups, [{} for _ in ups], (grid, masses[0]), views=views)
    f = {n: x[:, i] for i, n in enumerate(C.FEATURES)}
    assert f["views_mass"] == pytest.approx([2 / 3, 1 / 3], abs=1e-5)
    assert f["views_min"] == pytest.approx([0.0, 0.0], abs=1e-6)
    assert f["views_top"] == pytest.approx([2 / 3, 1 / 3], abs=1e-5)
    assert f["views_mass_rel"] == pytest.approx([0.0, -1 / 3], abs=1e-5)
    assert f["model_mass"] == pytest.approx([1.0, 0.0], abs=1e-5)  # the first view's mass alone


def test_the_columns_after_the_features_line_up_whatever_is_missing():
    p = box_points(n=800)
    ups = np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 0, -1.0]])
    x = C.candidate_features(p, ups, [{} for _ in ups])
    a = C.augment(x)  # neither the agent's look nor the tool's answer
    b = C.augment(np.concatenate([x, C.extra_columns(ups)], 1))
    np.testing.assert_array_equal(a, b)
    assert a.shape == (3, len(C.ALL_FEATURES))
    t = C.augment(np.concatenate([x, C.extra_columns(ups, answer=np.array([0, 0, 2.0]))], 1))
    col = C.ALL_FEATURES.index("tool_cos")
    np.testing.assert_allclose(t[:, col], [1.0, 0.0, -1.0], atol=1e-12)
    assert np.isnan(t[:, C.ALL_FEATURES.index("agent_tilt")]).all()


def test_snap_to_axes_takes_the_best_candidate_near_an_axis():
    from upright_jax.orient.predict import snap_to_axes

    t = np.radians(30.0)
    ups = np.array([[np.sin(t), 0.0, np.cos(t)],  # best, 30° from +z: stands for no axis
                    [0.0, 0.05, -1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    ups /= np.linalg.norm(ups, axis=1, keepdims=True)
    prob = np.array([0.4, 0.3, 0.2, 0.1])
    axes, mass = snap_to_axes(ups, prob)
    np.testing.assert_array_equal(axes[0], [0.0, 0.0, -1.0])  # the best within 10° of an axis: -z, not +z
    assert mass[0] == pytest.approx(0.3)
    # then the others by the mass of the candidates nearest them: +z holds the best and the last
    np.testing.assert_array_equal(axes[1], [0.0, 0.0, 1.0])
    assert mass[1] == pytest.approx(0.5) and mass[2] == pytest.approx(0.2)
    assert sorted(map(tuple, axes)) == sorted(map(tuple, np.concatenate([np.eye(3), -np.eye(3)])))
    far = snap_to_axes(ups[:1], prob[:1])[0][0]  # no candidate near an axis: the best one's nearest
    np.testing.assert_array_equal(far, [0.0, 0.0, 1.0])
