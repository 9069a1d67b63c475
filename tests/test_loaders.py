"""Loaders of real collections, on small fixtures written into tmp_path."""

import os
import subprocess
import sys
import warnings
import zipfile

import h5py
import numpy as np
import pytest
import trimesh

from upright_jax.data import ac3d, loaders
from upright_jax.data.__main__ import main as cli_main
from upright_jax.data.dataset import SPLITS, DatasetError, load_dataset, save_dataset, split_by_name

N = 256


# ----------------------------------------------------------------------------- helpers


def tall_box(axis: int, height=1.0, width=0.2) -> trimesh.Trimesh:
    ext = [width] * 3
    ext[axis] = height
    return trimesh.creation.box(extents=ext)


def cone_up(axis: str = "+z") -> trimesh.Trimesh:
    """A cone with its base disc at the bottom and its apex along ``axis``."""
    c = trimesh.creation.cone(radius=0.4, height=1.0, sections=48)  # apex +Z
    R = loaders.up_rotation(axis).T  # takes +Z to ``axis``
    return trimesh.Trimesh(c.vertices @ R.T, c.faces, process=False)


def write_off(path, mesh, malformed=False):
    v, f = mesh.vertices, mesh.faces
    head = f"OFF{len(v)} {len(f)} 0\n" if malformed else f"OFF\n{len(v)} {len(f)} 0\n"
    body = "".join(f"{a:.6f} {b:.6f} {c:.6f}\n" for a, b, c in v)
    body += "".join(f"3 {a} {b} {c}\n" for a, b, c in f)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as fh:
        fh.write(head + body)


def write_obj(path, mesh):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as fh:
        fh.write("mtllib model.mtl\n")  # a missing material file must not matter
        fh.write("".join(f"v {a:.6f} {b:.6f} {c:.6f}\n" for a, b, c in mesh.vertices))
        fh.write("".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in mesh.faces))


def obj_text(mesh) -> str:
    return ("".join(f"v {a:.6f} {b:.6f} {c:.6f}\n" for a, b, c in mesh.vertices)
            + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in mesh.faces))


def tall_axis(points) -> int:
    return int(np.argmax(np.ptp(points, axis=0)))


def apex_is_up(points) -> bool:
    """For a cone cloud: the bottom slice (base disc) is wide, the top slice (apex) narrow."""
    z = points[:, 2]
    lo, hi = points[z <= np.quantile(z, 0.1)], points[z >= np.quantile(z, 0.9)]
    return np.hypot(lo[:, 0], lo[:, 1]).max() > 2 * np.hypot(hi[:, 0], hi[:, 1]).max()


def build_kw(**kw):
    return dict(n_points=N, progress=False, **kw)


# ----------------------------------------------------------------------------- axes


def test_up_rotation_maps_axis_to_z_and_is_proper():
    for ax, v in {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "-y": (0, -1, 0), "+z": (0, 0, 1),
                  "-z": (0, 0, -1)}.items():
        R = loaders.up_rotation(ax)
        np.testing.assert_allclose(R @ v, [0, 0, 1], atol=1e-12)
        assert abs(np.linalg.det(R) - 1) < 1e-12
    with pytest.raises(DatasetError):
        loaders.up_rotation("up")


# ----------------------------------------------------------------------------- ModelNet


def modelnet_tree(root):
    write_off(root / "chair" / "train" / "chair_0001.off", cone_up("+z"))
    write_off(root / "chair" / "test" / "chair_0002.off", cone_up("+z"), malformed=True)
    write_off(root / "table" / "train" / "table_0001.off", tall_box(2))
    return root


def test_read_off_malformed_header_same_mesh(tmp_path):
    m = tall_box(0)
    write_off(tmp_path / "a" / "good.off", m)
    write_off(tmp_path / "a" / "bad.off", m, malformed=True)
    assert open(tmp_path / "a" / "bad.off").readline().startswith("OFF8 12 0")
    g, b = loaders.read_off(tmp_path / "a" / "good.off"), loaders.read_off(tmp_path / "a" / "bad.off")
    np.testing.assert_allclose(g.vertices, b.vertices)
    np.testing.assert_array_equal(g.faces, b.faces)
    assert g.area == pytest.approx(m.area, rel=1e-5)


def test_read_off_quads_and_colours(tmp_path):
    p = tmp_path / "q.off"
    p.write_text("COFF\n# a comment\n4 1 0\n0 0 0 255 0 0\n1 0 0 255 0 0\n1 1 0 1 2 3\n0 1 0 4 5 6\n4 0 1 2 3 9 9 9\n")
    m = loaders.read_off(p)
    assert len(m.faces) == 2 and m.area == pytest.approx(1.0)


def test_modelnet(tmp_path):
    root = modelnet_tree(tmp_path / "ModelNet10")
    ds = loaders.load_modelnet(root, **build_kw())
    assert len(ds) == 3 and ds.points.shape == (3, N, 3)
    assert ds.category_names == ["chair", "table"]
    i = list(ds.name).index("chair/chair_0002")
    assert ds.split[i] == SPLITS["test"]  # the official test split, malformed header read
    assert apex_is_up(ds.points[i])  # +Z up kept as it is
    assert tall_axis(ds.points[list(ds.name).index("table/table_0001")]) == 2
    np.testing.assert_array_equal(ds.up, np.tile([0, 0, 1], (3, 1)))
    assert not ds.prerotated


def test_modelnet_missing_layout(tmp_path):
    with pytest.raises(DatasetError, match="ModelNet"):
        loaders.load_modelnet(tmp_path, **build_kw())


# ----------------------------------------------------------------------------- ModelNet40 point clouds

# the fixtures' shapes: three airplanes (cones, apex +Y) and two night stands (boxes tall along +Y);
# both releases are +Y up
MN_SHAPES = [("airplane_0001", "train"), ("airplane_0002", "train"), ("airplane_0003", "train"),
             ("airplane_0004", "test"), ("night_stand_0001", "train"), ("night_stand_0002", "test")]


def yup_cloud(sid, n=300):
    mesh = cone_up("+y") if sid.startswith("airplane") else tall_box(1)
    pts = trimesh.sample.sample_surface(mesh, n, seed=int(sid[-4:]))[0]
    return pts * 3.0 + [1.0, 2.0, -0.5]  # not centred, not unit: the loader normalises


def modelnet_resampled_tree(root, n=300):
    d = root / "modelnet40_normal_resampled"
    for sid, _ in MN_SHAPES:
        cls = sid.rsplit("_", 1)[0]
        (d / cls).mkdir(parents=True, exist_ok=True)
        p = yup_cloud(sid, n if sid != "night_stand_0002" else 100)  # fewer points than asked: resampled up
        nrm = np.tile([0.0, 1.0, 0.0], (len(p), 1))
        np.savetxt(d / cls / f"{sid}.txt", np.c_[p, nrm], fmt="%.6f", delimiter=",")
    for part in ("train", "test"):
        (d / f"modelnet40_{part}.txt").write_text("".join(f"{s}\n" for s, sp in MN_SHAPES if sp == part))
    (d / "modelnet40_shape_names.txt").write_text("airplane\nnight_stand\n")
    return d


def check_modelnet_clouds(ds, parts):
    """``parts``: {shape name: "train" or "test"}, the release's split."""
    assert ds.category_names == ["airplane", "night_stand"] and ds.points.shape == (6, N, 3)
    assert sorted(ds.name) == sorted(parts)
    for i, name in enumerate(ds.name):
        p = ds.points[i]
        np.testing.assert_allclose(p.mean(0), 0, atol=1e-5)  # dataset.normalize_cloud
        assert np.linalg.norm(p, axis=1).max() == pytest.approx(1.0, abs=1e-5)
        if name.startswith("airplane"):
            assert apex_is_up(p)  # +Y went to +Z, not -Z
        else:
            assert tall_axis(p) == 2
    np.testing.assert_array_equal(ds.up, np.tile([0, 0, 1], (6, 1)))
    assert not ds.prerotated
    split = dict(zip(ds.name, ds.split))
    for name, part in parts.items():  # the official test split is kept; val comes out of train
        want = (SPLITS["test"],) if part == "test" else (SPLITS["train"], SPLITS["val"])
        assert split[name] in want, (name, split[name])
    # three train airplanes: one goes to validation (by name, as for the OFF meshes); one night stand stays
    assert [split[n] for n in parts if n.startswith("airplane")].count(SPLITS["val"]) == 1
    assert SPLITS["val"] not in [split[n] for n in parts if n.startswith("night_stand")]


def test_modelnet_resampled(tmp_path):
    d = modelnet_resampled_tree(tmp_path)
    ds = loaders.load_modelnet_resampled(d, **build_kw())
    check_modelnet_clouds(ds, {f"{s.rsplit('_', 1)[0]}/{s}": part for s, part in MN_SHAPES})
    assert ds.source == "modelnet40_resampled:complete"
    # the folder that holds the release folder works too; the same seed gives the same clouds
    ds2 = loaders.load_modelnet_resampled(tmp_path, **build_kw())
    np.testing.assert_array_equal(ds.points, ds2.points)
    np.testing.assert_array_equal(ds.split, ds2.split)
    only = loaders.load_modelnet_resampled(d, categories=["night_stand"], **build_kw())
    assert only.category_names == ["night_stand"] and len(only) == 2
    assert len(loaders.load_modelnet_resampled(d, max_shapes=3, **build_kw())) == 3


def test_modelnet_resampled_errors(tmp_path):
    with pytest.raises(DatasetError, match="modelnet40_train.txt"):
        loaders.load_modelnet_resampled(tmp_path, **build_kw())
    d = modelnet_resampled_tree(tmp_path)
    with pytest.raises(DatasetError, match="complete clouds"):
        loaders.load_modelnet_resampled(d, scan="partial", **build_kw())
    with pytest.raises(DatasetError, match="modelnet10_train.txt"):
        loaders.load_modelnet_resampled(d, classes=10, **build_kw())
    bad = d / "airplane" / "airplane_0002.txt"
    bad.write_text("0.1,0.2,0.3,0,1,0\n0.1,0.2\n")
    with pytest.raises(DatasetError, match=f"{bad}.*malformed"):
        loaders.load_modelnet_resampled(d, **build_kw())
    bad.unlink()
    with pytest.raises(DatasetError, match=f"{bad}: missing.*modelnet40_train.txt"):
        loaders.load_modelnet_resampled(d, **build_kw())
    (d / "modelnet40_test.txt").write_text("chair_0001\n")
    with pytest.raises(DatasetError, match="chair_0001.*modelnet40_shape_names.txt"):
        loaders.load_modelnet_resampled(d, **build_kw())
    (d / "modelnet40_test.txt").write_text("airplane\n")
    with pytest.raises(DatasetError, match="modelnet40_test.txt: line 1: bad shape id"):
        loaders.load_modelnet_resampled(d, **build_kw())
    (d / "modelnet40_test.txt").unlink()
    with pytest.raises(DatasetError, match="modelnet40_test.txt: missing"):
        loaders.load_modelnet_resampled(d, **build_kw())


def modelnet_h5_tree(root, id2file=True):
    d = root / "modelnet40_ply_hdf5_2048"
    d.mkdir(parents=True)
    (d / "shape_names.txt").write_text("airplane\nnight_stand\n")
    for part, k in (("train", 0), ("test", 0)):
        sids = [s for s, sp in MN_SHAPES if sp == part]
        with h5py.File(d / f"ply_data_{part}{k}.h5", "w") as h:
            h["data"] = np.stack([yup_cloud(s) for s in sids]).astype(np.float32)
            h["label"] = np.array([[0 if s.startswith("airplane") else 1] for s in sids], np.uint8)
            h["normal"] = np.zeros((len(sids), 300, 3), np.float32)  # the release has normals; unused
        if id2file and part == "test":
            (d / f"ply_data_{part}_{k}_id2file.json").write_text(
                "[" + ", ".join(f'"{s.rsplit("_", 1)[0]}/{s}.ply"' for s in sids) + "]")
    return d


def test_modelnet_h5(tmp_path):
    d = modelnet_h5_tree(tmp_path)
    ds = loaders.load_modelnet_h5(d, **build_kw())
    # test names from ply_data_test_0_id2file.json, train names from the file and index
    parts = {"airplane/airplane_0004": "test", "night_stand/night_stand_0002": "test"}
    parts.update({f"{c}/ply_data_train0_{i:04d}": "train" for i, c in enumerate(["airplane"] * 3 + ["night_stand"])})
    check_modelnet_clouds(ds, parts)
    assert ds.source == "modelnet40_h5:complete"
    ds2 = loaders.load_modelnet_h5(tmp_path, **build_kw())  # the folder holding the release folder
    np.testing.assert_array_equal(ds.points, ds2.points)


def test_modelnet_h5_errors(tmp_path):
    with pytest.raises(DatasetError, match="ply_data_train"):
        loaders.load_modelnet_h5(tmp_path, **build_kw())
    d = modelnet_h5_tree(tmp_path / "a")
    (d / "shape_names.txt").unlink()
    with pytest.raises(DatasetError, match="shape_names.txt: missing"):
        loaders.load_modelnet_h5(d, **build_kw())
    d = modelnet_h5_tree(tmp_path / "b")
    with h5py.File(d / "ply_data_test0.h5", "a") as h:
        h["label"][0] = 7
    with pytest.raises(DatasetError, match="ply_data_test0.h5: labels must be"):
        loaders.load_modelnet_h5(d, **build_kw())
    with h5py.File(d / "ply_data_test0.h5", "a") as h:
        del h["label"]
    with pytest.raises(DatasetError, match="ply_data_test0.h5: no 'label'"):
        loaders.load_modelnet_h5(d, **build_kw())
    (d / "ply_data_test0.h5").write_bytes(b"not hdf5")
    with pytest.raises(DatasetError, match="ply_data_test0.h5: cannot read HDF5"):
        loaders.load_modelnet_h5(d, **build_kw())
    d = modelnet_h5_tree(tmp_path / "c")
    (d / "ply_data_test_0_id2file.json").write_text('["airplane/airplane_0004.ply"]')
    with pytest.raises(DatasetError, match="id2file.json: expected a list of 2"):
        loaders.load_modelnet_h5(d, **build_kw())


def test_cli_modelnet_clouds(tmp_path, capsys):
    for source, tree in (("modelnet-resampled", modelnet_resampled_tree), ("modelnet-h5", modelnet_h5_tree)):
        d = tree(tmp_path / source)
        out = tmp_path / f"{source}.npz"
        assert cli_main(["build", "--source", source, "--root", str(d), "--n-points", "64", "--quiet",
                         "--out", str(out)]) == 0
        ds = load_dataset(out)
        assert ds.points.shape == (6, 64, 3) and (ds.split == SPLITS["test"]).sum() == 2
    capsys.readouterr()
    assert cli_main(["build", "--source", "modelnet-resampled", "--modelnet-classes", "10", "--root",
                     str(tmp_path / "modelnet-resampled"), "--out", str(tmp_path / "x.npz")]) == 2
    assert "modelnet10_train.txt" in capsys.readouterr().err
    assert cli_main(["build", "--source", "modelnet-h5", "--root", str(tmp_path / "modelnet-h5"), "--scan",
                     "partial", "--out", str(tmp_path / "x.npz")]) == 2
    assert "complete clouds" in capsys.readouterr().err


# ----------------------------------------------------------------------------- ShapeNet


@pytest.mark.parametrize("version", [1, 2])
def test_shapenet_y_up_becomes_z_up(tmp_path, version):
    rel = "model.obj" if version == 1 else os.path.join("models", "model_normalized.obj")
    write_obj(str(tmp_path / "03001627" / "chairA" / rel), tall_box(1))  # tall along +Y
    write_obj(str(tmp_path / "02691156" / "planeB" / rel), cone_up("+y"))  # apex along +Y
    write_obj(str(tmp_path / "99999999" / "odd" / rel), tall_box(1))
    ds = loaders.load_shapenet(tmp_path, **build_kw())
    names = list(ds.name)
    assert sorted(ds.category_names) == ["99999999", "airplane", "chair"]
    assert tall_axis(ds.points[names.index("03001627/chairA")]) == 2  # tall along +Z now
    assert apex_is_up(ds.points[names.index("02691156/planeB")])  # +Y went to +Z, not -Z


# ----------------------------------------------------------------------------- UprightRL HDF5


def _yup_clouds(n, rng, p=64):
    """Clouds tall along +y with a dense cap at +y (the files are y-up)."""
    c = rng.normal(size=(n, p, 3)) * [0.1, 1.0, 0.1]
    c[:, : p // 4, 1] = 3.0  # a cap at +y
    return c.astype(np.float32)


def test_uprightrl_h5_swap_and_split(tmp_path):
    rng = np.random.default_rng(0)
    f = tmp_path / "chair_complete.h5"
    with h5py.File(f, "w") as h:
        h["gt"] = _yup_clouds(7, rng)
        h["name"] = np.array([f"c{i}".encode() for i in range(7)])
    ds = loaders.load_uprightrl_h5(f, split_n=2, n_points=32, progress=False)
    assert ds.category_names == ["chair"] and ds.points.shape == (7, 32, 3)
    assert list(ds.split) == [2, 2, 1, 1, 0, 0, 0]  # first n test, next n val, rest train
    for p in ds.points:
        assert tall_axis(p) == 2 and np.median(p[:, 2]) < p[:, 2].max() - 0.5  # cap went to +z
    assert not ds.prerotated
    np.testing.assert_array_equal(ds.up, np.tile([0, 0, 1], (7, 1)))
    # the paper's n for the category when split_n is not given: 600 chairs -> all test here
    ds2 = loaders.load_uprightrl_h5(f, progress=False)
    assert (ds2.split == 2).all() and ds2.n_points == 2048


def test_uprightrl_h5_single_scans_are_prerotated(tmp_path):
    rng = np.random.default_rng(1)
    f = tmp_path / "scans.h5"
    ups = rng.normal(size=(4, 1, 3))
    with h5py.File(f, "w") as h:
        h["gt"] = rng.normal(size=(4, 64, 3)).astype(np.float32)
        h["gt_up"] = ups.astype(np.float32)
        h["name"] = np.array([b"02958343/a", b"02958343/b", b"04379243/c", b"04379243/d"])
    ds = loaders.load_uprightrl_h5(f, split_n={"car": 1, "table": 1}, n_points=64, progress=False)
    assert ds.prerotated
    assert ds.category_names == ["car", "table"]  # from the synset ids in the names
    u = ups[:, 0] / np.linalg.norm(ups[:, 0], axis=1, keepdims=True)
    np.testing.assert_allclose(ds.up, u, atol=1e-6)  # no y/z swap for single scans
    assert list(ds.split) == [2, 1, 2, 1]


def test_uprightrl_h5_unknown_category(tmp_path):
    f = tmp_path / "data.h5"
    with h5py.File(f, "w") as h:
        h["gt"] = np.zeros((2, 8, 3), np.float32) + np.arange(8)[None, :, None]
        h["name"] = np.array([b"a", b"b"])
    with pytest.raises(DatasetError, match="category"):
        loaders.load_uprightrl_h5(f, progress=False)
    ds = loaders.load_uprightrl_h5(f, category="Plane", split_n=1, n_points=8, progress=False)
    assert ds.category_names == ["plane"]


# ----------------------------------------------------------------------------- folder


def test_folder_with_csv_and_up_axis(tmp_path):
    root = tmp_path / "meshes"
    (root / "sub").mkdir(parents=True)
    tall_box(1).export(root / "a.stl")
    cone_up("+y").export(root / "sub" / "b.ply")
    write_obj(str(root / "sub" / "c.obj"), tall_box(1))
    csvp = tmp_path / "cats.csv"
    csvp.write_text("file,category\na.stl,box\nsub/b.ply,cone\n")
    ds = loaders.load_folder(root, up="+y", csv_path=csvp, **build_kw())
    assert len(ds) == 2 and sorted(ds.category_names) == ["box", "cone"]  # only the listed files
    assert tall_axis(ds.points[list(ds.name).index("a")]) == 2
    assert apex_is_up(ds.points[list(ds.name).index("sub/b")])
    ds2 = loaders.load_folder(root, up="+y", **build_kw())  # category = parent folder
    assert dict(zip(ds2.name, np.asarray(ds2.category_names)[ds2.category])) == {
        "a": "meshes", "sub/b": "sub", "sub/c": "sub"}


# ----------------------------------------------------------------------------- bad files


def bad_folder(root):
    root.mkdir(parents=True, exist_ok=True)
    (root / "corrupt.off").write_text("OFF\n8 12 0\n0 0 garbage\n")
    (root / "corrupt.stl").write_bytes(b"\x00\x01 not an stl at all" * 3)
    (root / "flat.off").write_text("OFF\n3 1 0\n0 0 0\n1 1 1\n2 2 2\n3 0 1 2\n")  # zero area
    (root / "nan.off").write_text("OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n")
    return root


def test_bad_meshes_are_skipped_with_warnings_and_counted(tmp_path):
    root = bad_folder(tmp_path / "m")
    write_off(root / "good.off", tall_box(2))
    rep = loaders.BuildReport()
    with pytest.warns(loaders.SkippedMeshWarning) as rec:
        ds = loaders.load_folder(root, report=rep, **build_kw())
    assert list(ds.name) == ["good"]
    skipped = {os.path.basename(p): r for p, r in rep.skipped}
    assert set(skipped) == {"corrupt.off", "corrupt.stl", "flat.off", "nan.off"}
    assert "area" in skipped["flat.off"] and "NaN" in skipped["nan.off"]
    msgs = " ".join(str(w.message) for w in rec)
    for name in skipped:
        assert name in msgs
    assert "4 mesh(es) skipped" in rep.format() and "flat.off" in rep.format()


def test_empty_result_raises(tmp_path):
    root = bad_folder(tmp_path / "m")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(DatasetError, match="no usable meshes"):
            loaders.load_folder(root, **build_kw())
    with pytest.raises(DatasetError, match="no mesh files"):
        loaders.load_folder(tmp_path / "m" / "..", extensions=(".glb",), **build_kw())


# ----------------------------------------------------------------------------- splits, scans per mesh


def test_split_determinism_and_scans_per_mesh(tmp_path):
    root = tmp_path / "many"
    for i in range(30):
        write_off(root / ("a" if i % 2 else "b") / f"m{i:02d}.off", tall_box(i % 3, height=1 + 0.1 * i))
    a = loaders.load_folder(root, scan="partial", scans_per_mesh=3, seed=1, **build_kw())
    b = loaders.load_folder(root, scan="partial", scans_per_mesh=3, seed=1, **build_kw())
    c = loaders.load_folder(root, scan="partial", scans_per_mesh=3, seed=2, **build_kw())
    assert len(a) == 90
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.split, b.split)
    np.testing.assert_array_equal(a.split, c.split)  # the split depends on names only
    assert not np.array_equal(a.points, c.points)
    for n in set(a.name):
        rows = np.flatnonzero(a.name == n)
        assert len(rows) == 3 and len(set(a.split[rows])) == 1  # one mesh, one split
        assert not np.array_equal(a.points[rows[0]], a.points[rows[1]])  # different viewpoints
    assert set(a.split) == {0, 1, 2}
    sub1 = loaders.load_folder(root, max_shapes=5, **build_kw())
    sub2 = loaders.load_folder(root, max_shapes=5, **build_kw())
    assert len(sub1) == 5 and list(sub1.name) == list(sub2.name)
    only_a = loaders.load_folder(root, categories=["a"], **build_kw())
    assert only_a.category_names == ["a"]


def test_single_scans_are_prerotated(tmp_path):
    root = tmp_path / "s"
    write_off(root / "x" / "cone.off", cone_up("+z"))
    ds = loaders.load_folder(root, scan="single", scans_per_mesh=4, **build_kw())
    assert ds.prerotated and len(ds) == 4
    assert (ds.up[:, 2] >= -1e-6).all() and not np.allclose(ds.up, [0, 0, 1])


# ----------------------------------------------------------------------------- Sweet Home 3D


PROPS = """# a catalog
id=test
id#1=Test#tallthing
name#1=Tall thing \\u00e9
category#1=Living room
model#1=/tall/cone_zup.obj
modelRotation#1=1 0 0 0 0 1 0 -1 0
width#1=40
depth#1=40
height#1=100
id#2=Test#plain
name#2=Plain
category#2=Kitchen
model#2=/plain/sub/cone_yup.obj
width#2=80
depth#2=80
height#2=100
"""


def make_sh3f(path):
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("PluginFurnitureCatalog.properties", PROPS)
        z.writestr("tall/cone_zup.obj", obj_text(cone_up("+z")))  # the file is Z-up: modelRotation fixes it
        z.writestr("plain/sub/cone_yup.obj", obj_text(cone_up("+y")))  # already Y-up


def test_parse_properties():
    p = loaders.parse_properties(PROPS.encode("latin-1") + b"key\\\n  continued=v\\u0041\nk2: x y\nk3 z\n")
    assert p["name#1"] == "Tall thing \u00e9"
    assert p["keycontinued"] == "vA" and p["k2"] == "x y" and p["k3"] == "z"
    assert p["modelRotation#1"] == "1 0 0 0 0 1 0 -1 0"


def test_sweethome3d_model_rotation_and_size(tmp_path):
    d = tmp_path / "usr" / "share" / "sweethome3d" / "furniture"
    d.mkdir(parents=True)
    make_sh3f(d / "Test.sh3f")
    m = loaders.sweethome3d_model(str(d / "Test.sh3f"), next(loaders._sh3d_entries(loaders.parse_properties(PROPS))))
    np.testing.assert_allclose(np.ptp(m.vertices, axis=0), [40, 100, 40], rtol=1e-3)  # +Y up, catalog size
    ds = loaders.load_sweethome3d(tmp_path, **build_kw())  # found under the dpkg -x folder
    assert sorted(ds.category_names) == ["Kitchen", "Living room"]
    for p in ds.points:
        assert tall_axis(p) == 2 or np.ptp(p[:, 2]) > 0.9 * np.ptp(p, axis=0).max()
        assert apex_is_up(p)  # the apex ends at +Z in both entries


def test_sweethome3d_reads_the_default_catalog_in_the_applications_jar(tmp_path):
    jar = tmp_path / "usr" / "share" / "sweethome3d" / "sweethome3d.jar"
    jar.parent.mkdir(parents=True)
    with zipfile.ZipFile(jar, "w") as z:
        z.writestr("com/eteks/sweethome3d/io/DefaultFurnitureCatalog.properties", PROPS)
        z.writestr("com/eteks/sweethome3d/io/Other.class", b"\xca\xfe")
        z.writestr("tall/cone_zup.obj", obj_text(cone_up("+z")))
        z.writestr("plain/sub/cone_yup.obj", obj_text(cone_up("+y")))
    ds = loaders.load_sweethome3d(jar, **build_kw())  # the jar named as a file
    assert sorted(ds.name) == ["sweethome3d/Test#plain", "sweethome3d/Test#tallthing"]
    assert all(apex_is_up(p) for p in ds.points)  # the same rotation and size as in a plug-in catalog
    with pytest.raises(DatasetError, match="no Sweet Home 3D furniture catalogs"):
        loaders.load_sweethome3d(jar.parent, **build_kw())  # a folder's jars are not read: its .sh3f only
    bad = tmp_path / "empty.jar"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("x.txt", "no catalog")
    with pytest.warns(loaders.SkippedMeshWarning, match="empty.jar: skipped catalog"):
        with pytest.raises(DatasetError, match="no furniture entries"):
            loaders.load_sweethome3d(bad, **build_kw())


def test_sweethome3d_missing_package_says_what_to_run(tmp_path, monkeypatch):
    monkeypatch.delenv(loaders.SH3D_ENV, raising=False)
    with pytest.raises(DatasetError) as e:
        loaders.load_sweethome3d(tmp_path / "nothing", **build_kw())
    msg = str(e.value)
    assert "apt-get download sweethome3d-furniture" in msg and "dpkg -x" in msg and "--root" in msg


# ----------------------------------------------------------------------------- AC3D and FlightGear

AC = """AC3Db
MATERIAL "m" rgb 1 1 1  amb 0.2 0.2 0.2  emis 0 0 0  spec 0.5 0.5 0.5  shi 10  trans 0
OBJECT world
kids 2
OBJECT group
name "body"
loc 1 0 0
kids 2
OBJECT poly
name "quad"
data 11
two
 lines
loc 0 2 0
numvert 5
0 0 0
1 0 0

1 0 1
0 0 1
9 9 9
numsurf 2
SURF 0x10
mat 0
refs 4
0 0 0
1 1 0

2 1 1
3 0 1
SURF 0x02
mat 0
refs 2
3 0 0
4 0 0
kids 0
OBJECT poly
name "tri"
rot 0 -1 0 1 0 0 0 0 1
numvert 3
1 0 0
0 1 0
0 0 0
numsurf 1
SURF 0X30
mat 0
refs 3
0 0 0
1 0 0
2 0 0
kids 0
OBJECT poly
name "Shadow"
numvert 3
0 0 0
5 0 0
0 0 5
numsurf 1
SURF 0x10
mat 0
refs 3
0 0 0
1 0 0
2 0 0
kids 0
"""


def test_ac3d_parse_geometry_and_hierarchy(tmp_path):
    objs = ac3d.parse_ac3d(AC.replace("\n", "\r\n"))  # CRLF files too
    by = {o.name: o for o in objs}
    assert set(by) == {"", "body", "quad", "tri", "Shadow"}
    q = by["quad"]
    # loc of the group (1,0,0) and of the quad (0,2,0) add up; the blank line is skipped
    np.testing.assert_allclose(q.vertices[:4], [[1, 2, 0], [2, 2, 0], [2, 2, 1], [1, 2, 1]])
    assert q.triangles.tolist() == [[0, 1, 2], [0, 2, 3]]  # the quad as a fan; the line dropped
    t = by["tri"]  # rot (row-major, R @ v) then the parent's loc
    np.testing.assert_allclose(t.vertices, [[1, 1, 0], [0, 0, 0], [1, 0, 0]], atol=1e-12)
    assert by["quad"].path == ("", "body")
    m = ac3d.load_ac3d(AC.encode())
    assert len(m.faces) == 3  # shadow left out
    assert m.area == pytest.approx(1.5)
    with pytest.raises(ac3d.AC3DError):
        ac3d.parse_ac3d("OBJECT world\nkids 0\n")


def test_ac3d_drop_stray_parts():
    b = trimesh.creation.box(extents=(10, 3, 2)).subdivide().subdivide()  # 192 triangles
    body = ac3d.AC3DObject("body", "poly", b.vertices, b.faces)
    box = trimesh.creation.box(extents=(1, 1, 1))
    far = ac3d.AC3DObject("far", "poly", box.vertices + [0, 400, 0], box.faces)
    wake = ac3d.AC3DObject("sea", "poly", np.array([[-50, 0, -20], [50, 0, -20], [50, 0, 20.0]]),
                           np.array([[0, 1, 2]]))
    near = ac3d.AC3DObject("wheel", "poly", box.vertices * 0.3 + [4, -1.8, 0], box.faces)
    kept = [o.name for o in ac3d.drop_stray_parts([body, far, wake, near])]
    assert kept == ["body", "wheel"]


def ac_of(mesh, name="body") -> str:
    v = "\n".join(f"{a:.5f} {b:.5f} {c:.5f}" for a, b, c in mesh.vertices)
    s = "\n".join(f"SURF 0x10\nmat 0\nrefs 3\n{a} 0 0\n{b} 0 0\n{c} 0 0" for a, b, c in mesh.faces)
    return (f'AC3Db\nOBJECT world\nkids 1\nOBJECT poly\nname "{name}"\nnumvert {len(mesh.vertices)}\n{v}\n'
            f"numsurf {len(mesh.faces)}\n{s}\nkids 0\n")


def test_flightgear_tree(tmp_path):
    fg = tmp_path / "usr" / "share" / "games" / "flightgear"
    plane = fg / "AI" / "Aircraft" / "Foo" / "Models"
    plane.mkdir(parents=True)
    (plane / "foo.ac").write_text(ac_of(cone_up("+y")))  # FlightGear .ac files are +Y up
    (plane / "foo-livery2.ac").write_text(ac_of(cone_up("+y")))  # same geometry: kept once
    (plane / "lights").mkdir()
    (plane / "lights" / "GreenLight.ac").write_text(ac_of(tall_box(0)))  # helper: left out
    (plane / "shadow.ac").write_text(ac_of(tall_box(0)))
    ship = fg / "Models" / "Maritime" / "Civilian"
    ship.mkdir(parents=True)
    (ship / "Boat.ac").write_text(ac_of(tall_box(1)))
    (fg / "Models" / "Buildings").mkdir()
    (fg / "Models" / "Buildings" / "house.ac").write_text(ac_of(tall_box(1)))  # not a vehicle
    rep = loaders.BuildReport()
    ds = loaders.load_flightgear(str(tmp_path), min_faces=1, min_bytes=0, report=rep, **build_kw())
    assert sorted(ds.name) == ["AI/Aircraft/Foo/foo", "Models/Maritime/Civilian/Boat"]
    assert len(rep.duplicates) == 1
    names = list(ds.name)
    assert apex_is_up(ds.points[names.index("AI/Aircraft/Foo/foo")])
    assert tall_axis(ds.points[names.index("Models/Maritime/Civilian/Boat")]) == 2
    assert sorted(ds.category_names) == ["aircraft", "ship"]


def test_flightgear_missing_package(tmp_path, monkeypatch):
    monkeypatch.delenv(loaders.FG_ENV, raising=False)
    with pytest.raises(DatasetError, match="apt-get download flightgear-data-models"):
        loaders.load_flightgear(str(tmp_path), **build_kw())


# ----------------------------------------------------------------------------- CLI


def test_cli_build_info_and_errors(tmp_path, capsys):
    root = modelnet_tree(tmp_path / "mn")
    out = tmp_path / "out" / "mn.npz"
    rc = cli_main(["build", "--source", "modelnet", "--root", str(root), "--n-points", "64", "--quiet",
                   "--out", str(out)])
    assert rc == 0 and load_dataset(out).points.shape == (3, 64, 3)
    err = capsys.readouterr().err
    assert "per category" in err and "wrote" in err
    assert cli_main(["info", str(out)]) == 0
    assert "3 clouds x 64 points" in capsys.readouterr().out
    # errors: a message naming the file on stderr, exit code 2, no traceback
    assert cli_main(["build", "--source", "modelnet", "--root", str(tmp_path / "nope"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "error:" in err and str(tmp_path / "nope") in err and "Traceback" not in err
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    assert cli_main(["info", str(bad)]) == 2
    assert str(bad) in capsys.readouterr().err


def test_cli_subset_keeps_val_and_test_and_the_same_names_across_scan_types(tmp_path, capsys):
    from upright_jax.data.dataset import ShapeDataset, train_subset

    rng = np.random.default_rng(0)
    names = np.array([f"shape{i}" for i in range(200)])

    def ds(k):  # k clouds a name, as a partial dataset holds several scans of each shape
        n = np.repeat(names, k)
        return ShapeDataset(points=rng.normal(size=(len(n), 16, 3)).astype(np.float32),
                            up=np.tile(np.float32([0, 0, 1]), (len(n), 1)), category=np.zeros(len(n), np.int32),
                            category_names=["c"], name=n, split=split_by_name(n), source="t")
    full, part = ds(1), ds(4)
    half, half_p = train_subset(full, 0.5), train_subset(part, 0.5)
    for a, b in ((full, half), (part, half_p)):
        for s in (1, 2):  # val and test: every cloud, in order
            np.testing.assert_array_equal(a.points[a.split == s], b.points[b.split == s])
    kept = set(half.name[half.split == 0])
    assert kept == set(half_p.name[half_p.split == 0])  # the same shapes from both
    n_train = int((full.split == 0).sum())
    assert 0.35 * n_train < len(kept) < 0.65 * n_train
    assert train_subset(full, 1.0).points.shape == full.points.shape
    with pytest.raises(DatasetError, match="train-fraction"):
        train_subset(full, 0.0)
    src = tmp_path / "full.npz"
    save_dataset(full, str(src))
    before = src.read_bytes()
    assert cli_main(["subset", str(src), "--train-fraction", "0.5", "--out", str(src)]) == 2
    assert "is the input file" in capsys.readouterr().err and src.read_bytes() == before  # never overwritten
    out = tmp_path / "half.npz"
    assert cli_main(["subset", str(src), "--train-fraction", "0.5", "--out", str(out)]) == 0
    assert f"kept {len(kept)} of {n_train} training shapes" in capsys.readouterr().err
    assert set(load_dataset(str(out)).name) == set(half.name)


def test_cli_subprocess_exit_code(tmp_path):
    r = subprocess.run([sys.executable, "-m", "upright_jax.data", "info", str(tmp_path / "missing.npz")],
                       capture_output=True, text=True, timeout=120,
                       cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    assert r.returncode == 2
    assert "missing.npz" in r.stderr and "Traceback" not in r.stderr


# ----------------------------------------------------------------------------- the real packages (when unpacked)

SH3D_REAL = "/tmp/pkgs/sweethome3d-furniture"
FG_REAL = ["/tmp/pkgs/flightgear-data-models", "/tmp/pkgs/flightgear-data-ai"]
ZA_REAL = "/tmp/pkgs/0ad-data"


@pytest.mark.skipif(not os.path.isdir(SH3D_REAL), reason="sweethome3d-furniture not unpacked")
def test_real_sweethome3d_smoke():
    ds = loaders.load_sweethome3d(SH3D_REAL, max_shapes=4, **build_kw())
    assert len(ds) == 4


@pytest.mark.skipif(not all(os.path.isdir(p) for p in FG_REAL), reason="FlightGear data not unpacked")
def test_real_flightgear_smoke():
    ds = loaders.load_flightgear(FG_REAL, max_shapes=4, **build_kw())
    assert len(ds) >= 3


@pytest.mark.skipif(not os.path.isdir(ZA_REAL), reason="0ad-data not unpacked")
def test_real_zeroad_smoke():
    """The package's own archive, where dpkg -x puts it: objects of several categories, labelled +Z up."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", loaders.SkippedMeshWarning)
        ds = loaders.load_zeroad(ZA_REAL, max_shapes=40, **build_kw())
    assert len(ds) >= 10 and {"building", "prop"} <= set(ds.category_names)
    np.testing.assert_allclose(ds.up, np.broadcast_to([0.0, 0.0, 1.0], ds.up.shape))


def test_load_mesh_glb_scene_applies_transforms(tmp_path):
    s = trimesh.Scene()
    s.add_geometry(tall_box(1), transform=trimesh.transformations.translation_matrix([5, 0, 0]))
    s.add_geometry(trimesh.creation.icosphere(subdivisions=1))
    s.export(tmp_path / "t.glb")
    m = loaders.load_mesh(tmp_path / "t.glb")
    assert isinstance(m, trimesh.Trimesh) and m.bounds[1, 0] == pytest.approx(5.1)


# ----------------------------------------------------------------------------- 0 A.D.


def pmd_bytes(mesh: trimesh.Trimesh, mirror: bool = True) -> bytes:
    """A PSMD version-4 file as the 0 A.D. engine writes it (one UV set, no bones), the geometry
    mirrored in x as the engine stores it."""
    import struct

    v = np.asarray(mesh.vertices, np.float32) * ([-1.0, 1.0, 1.0] if mirror else 1.0)
    rec = b"".join(struct.pack("<3f3f2f4B4f", *p, 0.0, 1.0, 0.0, 0.0, 0.0, 0, 0, 0, 0, 0.0, 0.0, 0.0, 0.0)
                   for p in v)
    body = struct.pack("<II", len(v), 1) + rec + struct.pack("<I", len(mesh.faces))
    body += np.asarray(mesh.faces, "<u2").tobytes() + struct.pack("<II", 0, 0)
    return b"PSMD" + struct.pack("<II", 4, len(body)) + body


def zeroad_tree(mesh_dir):
    """A small art/meshes tree: a building, two variants of a prop, a helmet (a part), a tree in
    two parts, a floating prop and a flat one."""
    shift = trimesh.transformations.translation_matrix
    files = {
        "structural/brit_house_01.dae.cached.pmd": tall_box(1).apply_transform(shift([0, 0.3, 0])),
        "props/amphora_a.dae.cached.pmd": cone_up("+y"),
        "props/amphora_b.dae.cached.pmd": cone_up("+y").apply_scale([1.0, 1.5, 1.0]),
        "props/helmet/helmet_a.dae.cached.pmd": cone_up("+y"),
        "gaia/oak_trunk.dae.cached.pmd": tall_box(1, width=0.1).apply_transform(shift([0, 0.5, 0])),
        "gaia/oak_leaves.dae.cached.pmd": trimesh.creation.icosphere(1, 0.5).apply_transform(shift([0, 1.3, 0])),
        "props/floating_pot.dae.cached.pmd": cone_up("+y").apply_transform(shift([0, 3.0, 0])),
        "props/plank.dae.cached.pmd": trimesh.creation.box([1.0, 0.01, 1.0]).apply_transform(shift([0, 0.005, 0])),
    }
    for rel, m in files.items():
        p = mesh_dir / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(pmd_bytes(m))
    return files


def test_read_pmd_undoes_the_mirror_and_names_the_file_on_bad_input(tmp_path):
    m = trimesh.Trimesh(cone_up("+y").vertices + [0.3, 0.0, 0.1], cone_up("+y").faces)  # off-centre in x
    v, f = loaders.read_pmd(pmd_bytes(m), "a.pmd")
    np.testing.assert_allclose(v, m.vertices, atol=1e-6)  # the engine's mirror undone
    np.testing.assert_array_equal(f, m.faces)
    assert trimesh.Trimesh(v, f).volume > 0  # triangles wound outward
    with pytest.raises(DatasetError, match=r"bad\.pmd: not a 0 A\.D\. PMD mesh"):
        loaders.read_pmd(b"GLTF" + bytes(40), "bad.pmd")
    with pytest.raises(DatasetError, match=r"^v9\.pmd: PMD version 9, expected 3 or 4$"):
        loaders.read_pmd(b"PSMD" + (9).to_bytes(4, "little") + bytes(40), "v9.pmd")
    with pytest.raises(DatasetError, match=r"cut\.pmd: truncated"):
        loaders.read_pmd(pmd_bytes(m)[:200], "cut.pmd")


def test_zeroad_categories_and_variant_groups():
    assert loaders.category_of("structural/brit_house_01") == "building"
    assert loaders.category_of("structural/celt_merchant") == "vehicle"
    assert loaders.category_of("skeletal/m_naked") == "person"
    assert loaders.category_of("skeletal/horse") == "animal"
    assert loaders.category_of("gaia/rock_desert_a") == "rock"
    for part in ("props/helmet/helmet_a", "structural/brit_house_01_roof", "props/decal_ground", "test/box"):
        assert loaders.category_of(part) is None, part
    assert loaders.variant_group("props/amphora_b") == loaders.variant_group("props/amphora_a") == "0ad:props/amphora"
    assert loaders.variant_group("structural/brit_house_02") == "0ad:structural/brit_house"


@pytest.mark.parametrize("packed", [False, True])
def test_zeroad_loader_reads_the_folder_or_the_packages_archive(tmp_path, packed):
    """+Y-up objects come out +Z up; parts, floating and flat meshes are left out (the last two
    with a reason); a tree's parts make one shape; variants share a split.  The same from an
    unpacked art/meshes folder and from the archive where ``dpkg -x`` puts it."""
    files = zeroad_tree(tmp_path / "src" / "art" / "meshes")
    if packed:
        arc = tmp_path / "pkg" / loaders.zeroad.ZA_ARCHIVE
        arc.parent.mkdir(parents=True)
        with zipfile.ZipFile(arc, "w") as z:
            for rel in files:
                z.write(tmp_path / "src" / "art" / "meshes" / rel, "art/meshes/" + rel)
        root = tmp_path / "pkg"
    else:
        root = tmp_path / "src"
    rep = loaders.BuildReport()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", loaders.SkippedMeshWarning)
        ds = loaders.load_zeroad(str(root), min_faces=1, report=rep, **build_kw())
    names = list(ds.name)
    assert sorted(names) == ["0ad/gaia/oak", "0ad/props/amphora_a", "0ad/props/amphora_b",
                             "0ad/structural/brit_house_01"]
    cats = {n: ds.category_names[c] for n, c in zip(names, ds.category)}
    assert cats == {"0ad/gaia/oak": "plant", "0ad/props/amphora_a": "prop", "0ad/props/amphora_b": "prop",
                    "0ad/structural/brit_house_01": "building"}
    reasons = {os.path.basename(p.split(":")[-1]): r for p, r in rep.skipped}
    assert "off the ground" in reasons["floating_pot.dae.cached.pmd"]
    assert reasons["plank.dae.cached.pmd"].startswith("flat")
    assert apex_is_up(ds.points[names.index("0ad/props/amphora_a")])
    assert tall_axis(ds.points[names.index("0ad/structural/brit_house_01")]) == 2
    oak = ds.points[names.index("0ad/gaia/oak")]
    assert np.ptp(oak[:, 2]) > 1.5 * max(np.ptp(oak[:, 0]), np.ptp(oak[:, 1]))  # trunk and crown, one shape
    split = dict(zip(names, ds.split))
    assert split["0ad/props/amphora_a"] == split["0ad/props/amphora_b"]


def test_zeroad_missing_package_says_what_to_run(tmp_path, monkeypatch):
    monkeypatch.delenv(loaders.ZA_ENV, raising=False)
    with pytest.raises(DatasetError, match="apt-get download 0ad-data"):
        loaders.load_zeroad(str(tmp_path), **build_kw())
