"""The orient tool (``python -m upright_jax.orient``): geometry, file formats, bad input, safety, the
report, sharding, and one pass through a real (tiny, untrained) network.

Most tests use a stand-in predictor (``FixedUp``: the true up of the test shape), so they check the
geometry and the I/O exactly without a trained model."""

import hashlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from upright_jax.orient import (REPORT_KEYS, FixedUp, FunctionPredictor, Orienter, OrientError, orient_files,
                                rotation_to)
from upright_jax.orient.__main__ import main as cli_main
from upright_jax.orient.geometry import axis_angle

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
Z = np.array([0.0, 0.0, 1.0])
TILT = axis_angle([1.0, 0.3, 0.0], np.radians(70.0))  # about a horizontal axis
UP = TILT @ Z


def upright_shape() -> trimesh.Trimesh:
    """A wide slab with a post on it (+Z up), off the origin; vertex normals cached."""
    base = trimesh.creation.box((1.6, 1.0, 0.2))
    post = trimesh.creation.cylinder(radius=0.15, height=1.5, sections=12)
    post.apply_translation([0.3, 0.0, 0.85])
    m = trimesh.util.concatenate([base, post])
    m.apply_translation([0.5, -0.2, 0.1])
    m.vertex_normals  # noqa: B018 - cache them so that exporters write them
    return m


def tilted_shape() -> trimesh.Trimesh:
    m = upright_shape()
    T = np.eye(4)
    T[:3, :3] = TILT
    m.apply_transform(T)
    m.vertex_normals  # noqa: B018
    return m


def fixed(up=UP, **kw) -> Orienter:
    return Orienter(FixedUp(up, **kw), batch_size=4)


def sha(path) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def tree_hashes(root) -> dict:
    return {os.path.relpath(os.path.join(r, f), root): sha(os.path.join(r, f))
            for r, _, fs in os.walk(root) for f in fs}


# ----------------------------------------------------------------------------- geometry


def test_rotation_undoes_known_rotations():
    from scipy.spatial.transform import Rotation

    for R in Rotation.random(200, random_state=0).as_matrix():
        u = R @ Z
        for target in ("z", "y"):
            Rc = rotation_to(u, target)
            t = np.eye(3)[2 if target == "z" else 1]
            np.testing.assert_allclose(Rc @ u, t, atol=1e-6)
            np.testing.assert_allclose(Rc @ Rc.T, np.eye(3), atol=1e-9)
            assert np.isclose(np.linalg.det(Rc), 1.0)
    # a tilt about a horizontal axis is undone exactly
    np.testing.assert_allclose(rotation_to(UP) @ TILT, np.eye(3), atol=1e-9)
    # upside down (exactly and nearly): a half turn about a horizontal axis
    for u in (-Z, -Z + [1e-12, 0, 0], -Z + [0, 1e-7, 0]):
        Rc = rotation_to(u)
        np.testing.assert_allclose(Rc @ (u / np.linalg.norm(u)), Z, atol=1e-6)
        assert np.isclose(np.linalg.det(Rc), 1.0)
    np.testing.assert_allclose(rotation_to(Z), np.eye(3))


def test_spin_about_the_vertical_is_preserved():
    rng = np.random.default_rng(1)
    for _ in range(50):
        spin = axis_angle(Z, rng.uniform(0, 2 * np.pi))
        a = rng.uniform(0, 2 * np.pi)
        tilt = axis_angle([np.cos(a), np.sin(a), 0.0], rng.uniform(-3.0, 3.0))
        # the input is the upright object spun, then tilted; the output is the spun object
        np.testing.assert_allclose(rotation_to(tilt @ Z) @ tilt @ spin, spin, atol=1e-8)
        # the front of any tilted object keeps its heading: R leaves up × target fixed
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        axis = np.cross(u, Z)
        np.testing.assert_allclose(rotation_to(u) @ axis, axis, atol=1e-8)


def test_orient_points_and_mesh_api():
    o = fixed()
    m = tilted_shape()
    r = o.orient_points(m.vertices)
    np.testing.assert_allclose(r.up, UP, atol=1e-9)
    assert abs(r.tilt_deg - 70.0) < 1e-6 and not r.already_upright and r.steps == 0
    np.testing.assert_allclose(r.apply(m.vertices), upright_shape().vertices, atol=1e-9)
    out, r2 = o.orient_mesh(m, rest_on_ground=True)
    assert out is not m and len(out.vertices) == len(m.vertices)
    assert abs(out.vertices[:, 2].min()) < 1e-9
    np.testing.assert_allclose(out.vertex_normals, upright_shape().vertex_normals, atol=1e-6)
    # already upright: the rotation is exactly the identity
    r3 = fixed(axis_angle([1, 0, 0], np.radians(1.0)) @ Z).orient_points(upright_shape().vertices)
    assert r3.already_upright and np.array_equal(r3.rotation, np.eye(3)) and 0.9 < r3.tilt_deg < 1.1


def test_roughly_upright_shows_the_model_its_prior_axis_as_z_and_turns_the_answer_back(tmp_path):
    """``roughly_upright="y"``: the predictor sees each cloud turned so that +y is +z, and its answer
    is turned back.  A predictor that always says +z then means +y of the input; one that points at
    the cloud's farthest point finds the same direction with or without the prior."""
    m = tilted_shape()
    r = Orienter(FixedUp(Z), batch_size=4, roughly_upright="y").orient_points(m.vertices)
    np.testing.assert_allclose(r.up, [0.0, 1.0, 0.0], atol=1e-9)

    def farthest(c):
        return c[np.argmax(np.linalg.norm(c - c.mean(0), axis=1))]

    pts = np.random.default_rng(0).normal(size=(500, 3)) * 0.1
    pts[0] = [0.2, 3.0, -0.4]  # a spike that any frame can find
    plain = Orienter(FunctionPredictor(farthest), batch_size=4).orient_points(pts)
    prior = Orienter(FunctionPredictor(farthest), batch_size=4, roughly_upright="y").orient_points(pts)
    np.testing.assert_allclose(prior.up, plain.up, atol=1e-6)
    assert plain.up[1] > 0.9
    # the file API reports the prior; a bad axis is a clear error
    d = _folder(tmp_path, 1)
    rep = orient_files([str(d)], str(tmp_path / "o"), Orienter(FixedUp(Z), roughly_upright="z"), progress=False)
    assert rep["summary"]["roughly_upright"] == "z"
    with pytest.raises(OrientError, match="roughly-upright"):
        Orienter(FixedUp(Z), roughly_upright="x")


# ----------------------------------------------------------------------------- formats


def _write_input(fmt: str, path: str, m: trimesh.Trimesh, pts: np.ndarray):
    if fmt in ("obj", "ply", "stl", "off", "glb"):
        m.export(path)
    elif fmt == "ply_points":
        n = m.vertex_normals[:len(pts)]
        hdr = ("ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\nproperty float y\n"
               "property float z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty uchar red\n"
               "end_header\n" % len(pts))
        rec = np.zeros(len(pts), [("p", "<f4", 3), ("n", "<f4", 3), ("red", "u1")])
        rec["p"], rec["n"], rec["red"] = pts, n, np.arange(len(pts)) % 256
        with open(path, "wb") as f:
            f.write(hdr.encode() + rec.tobytes())
    elif fmt == "xyz":
        np.savetxt(path, np.c_[pts, np.arange(len(pts))], header="x y z index")
    elif fmt == "npy":
        np.save(path, np.c_[pts, m.vertex_normals[:len(pts)], np.arange(len(pts))].astype(np.float32))


FORMATS = {"obj": "shape.obj", "ply": "shape.ply", "stl": "shape.stl", "off": "shape.off", "glb": "shape.glb",
           "ply_points": "cloud.ply", "xyz": "cloud.xyz", "npy": "cloud.npy"}


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_each_format_round_trips_with_the_rotation(tmp_path, fmt):
    m = tilted_shape()
    pts = m.vertices[:300]
    src = tmp_path / "in" / "sub" / FORMATS[fmt]
    src.parent.mkdir(parents=True)
    _write_input(fmt, str(src), m, pts)
    out = tmp_path / "out"
    rep = orient_files([str(tmp_path / "in")], str(out), fixed(), progress=False)
    (e,) = rep["files"]
    assert e["error"] is None, e["error"]
    dst = out / "sub" / FORMATS[fmt]
    assert e["output"] == str(dst) and dst.exists()
    R = np.asarray(e["rotation"])
    np.testing.assert_allclose(R, rotation_to(UP), atol=1e-5)
    up_v = upright_shape().vertices
    if fmt in ("xyz", "npy"):
        a_in = np.loadtxt(src) if fmt == "xyz" else np.load(src)
        a = np.loadtxt(dst) if fmt == "xyz" else np.load(dst)
        assert a.shape == a_in.shape and a.dtype == a_in.dtype
        np.testing.assert_allclose(a[:, :3], up_v[:300], atol=1e-5)
        np.testing.assert_array_equal(a[:, -1], a_in[:, -1])  # extra columns kept
        if fmt == "npy":  # unit columns 3:6 are normals: rotated
            np.testing.assert_allclose(a[:, 3:6], upright_shape().vertex_normals[:300], atol=1e-5)
        return
    a_in = trimesh.load(str(src), process=False)
    a_out = trimesh.load(str(dst), process=False)
    if fmt == "glb":
        a_in, a_out = a_in.dump(concatenate=True), a_out.dump(concatenate=True)
    assert len(a_out.vertices) == len(a_in.vertices)
    if fmt == "ply_points":
        np.testing.assert_allclose(a_out.vertices, up_v[:300], atol=1e-5)
        raw_in = a_in.metadata["_ply_raw"]["vertex"]["data"]
        raw = a_out.metadata["_ply_raw"]["vertex"]["data"]
        np.testing.assert_array_equal(raw["red"], raw_in["red"])
        n = np.c_[raw["nx"], raw["ny"], raw["nz"]]
        np.testing.assert_allclose(n, upright_shape().vertex_normals[:300], atol=1e-5)
        return
    np.testing.assert_array_equal(a_out.faces, a_in.faces)
    np.testing.assert_allclose(a_out.vertices, np.asarray(a_in.vertices) @ R.T, atol=1e-5)
    if fmt != "stl":  # STL's vertices are per face corner
        np.testing.assert_allclose(a_out.vertices, up_v, atol=1e-5)
    if fmt in ("obj", "ply"):  # the files' vertex normals are rotated
        np.testing.assert_allclose(a_out.vertex_normals, upright_shape().vertex_normals, atol=1e-5)


@pytest.mark.parametrize("keyword", ["mtllib", "MtlLib"])  # the keyword in any case names the library
def test_obj_keeps_materials_textures_and_text(tmp_path, keyword):
    src = tmp_path / "in"
    src.mkdir()
    from PIL import Image

    Image.new("RGB", (4, 4), (200, 10, 10)).save(src / "wood.png")
    (src / "chair.mtl").write_text("newmtl wood\nKd 1 1 1\nmap_Kd wood.png\n")
    v = tilted_shape().vertices[:8]
    body = f"# a comment\n{keyword} chair.mtl\no chair\n" + "".join(f"v {x} {y} {z} 0.5 0.5 0.5\n" for x, y, z in v)
    body += "vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\nusemtl wood\ns 1\nf 1/1/1 2/2/1 3/3/1\nf 4/1/1 5/2/1 6/3/1 7/1/1\n"
    (src / "chair.obj").write_text(body)
    rep = orient_files([str(src)], str(tmp_path / "out"), fixed(), progress=False)
    assert rep["files"][0]["error"] is None
    out = (tmp_path / "out" / "chair.obj").read_text().splitlines()
    inp = body.splitlines()
    assert len(out) == len(inp)
    for a, b in zip(inp, out):
        if a.startswith("v "):
            assert b.split()[4:] == a.split()[4:]  # vertex colours kept
        elif a.startswith("vn "):
            np.testing.assert_allclose([float(x) for x in b.split()[1:]], rotation_to(UP) @ Z, atol=1e-7)
        else:
            assert a == b  # faces, uv, groups, materials, comments: unchanged
    assert (tmp_path / "out" / "chair.mtl").read_text() == (src / "chair.mtl").read_text()
    assert sha(tmp_path / "out" / "wood.png") == sha(src / "wood.png")
    if keyword == "mtllib":  # (trimesh reads the lower-case keyword only)
        tex = trimesh.load(str(tmp_path / "out" / "chair.obj"), process=False)
        assert tex.visual.material.image is not None


@pytest.mark.parametrize("indent", ["", "  "])
def test_obj_with_crlf_comments_and_indented_keywords(tmp_path, indent):
    vl = [f"{indent}v {x!r} {y!r} {z!r}" for x, y, z in tilted_shape().vertices[:6].tolist()]
    lines = ["# made by hand", "g part"] + vl[:3] + ["# between"] + vl[3:] + [f"{indent}f -6 -5 -4", "f 4 5 6 1"]
    (tmp_path / "crlf.obj").write_bytes(("\r\n".join(lines) + "\r\n").encode())
    rep = orient_files([str(tmp_path / "crlf.obj")], str(tmp_path / "out"), fixed(), progress=False)
    assert rep["files"][0]["error"] is None, rep["files"][0]["error"]
    out = (tmp_path / "out" / "crlf.obj").read_bytes().split(b"\r\n")
    assert len(out) == len(lines) + 1 and b"\n" not in b"".join(out)  # CRLF kept on every line
    got = np.array([[float(x) for x in ln.split()[1:]] for ln in out if ln.strip().startswith(b"v ")])
    np.testing.assert_allclose(got, upright_shape().vertices[:6], atol=1e-9)
    assert [ln for ln in out if not ln.strip().startswith(b"v ")][:-1] == \
        [ln.encode() for ln in lines if not ln.strip().startswith("v ")]


def test_split_orients_each_object_on_its_own(tmp_path):
    def post(tilt_axis, deg, at):
        p = trimesh.creation.box((0.2, 0.3, 2.0))
        T = np.eye(4)
        T[:3, :3] = axis_angle(tilt_axis, np.radians(deg))
        T[:3, 3] = at
        return p.apply_transform(T)

    scene = trimesh.Scene()
    scene.add_geometry(post([1, 0, 0], 40, [3, 0, 0]), geom_name="a", node_name="a")
    scene.add_geometry(post([0, 1, 0], -65, [-3, 1, 0]), geom_name="b", node_name="b")
    scene.export(str(tmp_path / "two.glb"))

    def long_axis(c):  # the greatest-spread axis: a post's up, up to sign (a box is symmetric)
        w, v = np.linalg.eigh(np.cov(c.T))
        return v[:, -1] * np.sign(v[2, -1])

    o = Orienter(FunctionPredictor(long_axis), batch_size=4)
    rep = orient_files([str(tmp_path / "two.glb")], str(tmp_path / "out"), o, split=True, progress=False)
    assert sorted(e["input"].split("::")[1] for e in rep["files"]) == ["a", "b"]
    assert all(e["error"] is None for e in rep["files"])
    out = trimesh.load(str(tmp_path / "out" / "two.glb"))
    centres = {}
    for g in out.dump():
        ext = np.ptp(g.vertices, axis=0)
        assert ext[2] > 1.9 and ext[:2].max() < 0.35  # each post stands upright
        centres[g.metadata["name"]] = g.vertices.mean(0)
    np.testing.assert_allclose(centres["a"], [3, 0, 0], atol=1e-6)  # turned about its own centre
    np.testing.assert_allclose(centres["b"], [-3, 1, 0], atol=1e-6)


def test_split_obj_objects_with_negative_indices_and_quads(tmp_path):
    rng = np.random.default_rng(0)
    lines = []
    tilts = {"left": axis_angle([1, 0, 0], 0.7), "right": axis_angle([0, 1, 0], -1.1)}
    box = trimesh.creation.box((0.2, 0.3, 2.0))
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    for name, at in (("left", [-2.0, 0, 0]), ("right", [2.0, 1.0, 0])):
        v = trimesh.bounds.corners(box.bounds) @ tilts[name].T + at
        lines += [f"o {name}"] + [f"v {x:.12g} {y:.12g} {z:.12g}" for x, y, z in v] + ["vn 0 0 1"]
        # negative indices: relative to the vertices (and normals) read so far
        lines += ["f " + " ".join(f"{k - 8}//-1" for k in q) for q in quads]
    (tmp_path / "pair.obj").write_text("\n".join(lines) + "\n")
    del rng
    known = [t @ Z for t in tilts.values()]

    def exact_up(c):  # the known up closest to the cloud's long axis
        w, v = np.linalg.eigh(np.cov(c.T))
        return max(known, key=lambda u: abs(u @ v[:, -1]))

    o = Orienter(FunctionPredictor(exact_up), batch_size=4)
    rep = orient_files([str(tmp_path / "pair.obj")], str(tmp_path / "out"), o, split=True, progress=False)
    assert sorted(e["input"].rsplit("::", 1)[1] for e in rep["files"]) == ["left", "right"]
    text = (tmp_path / "out" / "pair.obj").read_text().splitlines()
    def others(ls):
        return [ln for ln in ls if not ln.startswith(("v ", "vn "))]

    assert others(text) == others(lines)
    v = np.array([[float(x) for x in ln.split()[1:]] for ln in text if ln.startswith("v ")])
    for k, at in enumerate(([-2.0, 0, 0], [2.0, 1.0, 0])):
        part = v[8 * k: 8 * k + 8]
        np.testing.assert_allclose(np.ptp(part, axis=0), [0.2, 0.3, 2.0], atol=1e-6)  # upright, unturned about z
        np.testing.assert_allclose(part.mean(0), at, atol=1e-6)
    vn = np.array([[float(x) for x in ln.split()[1:]] for ln in text if ln.startswith("vn ")])
    # each object's normals turned with it (the file's normal is +Z in both objects)
    np.testing.assert_allclose(vn, [rotation_to(u) @ Z for u in known], atol=1e-6)


def test_up_y_and_rest_on_ground(tmp_path):
    m = tilted_shape()
    m.export(str(tmp_path / "s.ply"))
    rep = orient_files([str(tmp_path / "s.ply")], str(tmp_path / "out"), Orienter(FixedUp(UP), up="y"),
                       rest_on_ground=True, progress=False)
    e = rep["files"][0]
    out = trimesh.load(str(tmp_path / "out" / "s.ply"), process=False)
    R = np.asarray(e["rotation"])
    np.testing.assert_allclose(R @ UP, [0, 1, 0], atol=1e-6)
    assert abs(out.vertices[:, 1].min()) < 1e-6  # lowest point at height 0 along y
    # only moved along the up axis
    d = out.vertices - m.vertices @ R.T
    np.testing.assert_allclose(d[:, [0, 2]], 0.0, atol=1e-6)


# ----------------------------------------------------------------------------- bad input


def test_bad_inputs_are_named_and_the_others_still_processed(tmp_path, capsys):
    d = tmp_path / "in"
    d.mkdir()
    tilted_shape().export(str(d / "good.obj"))
    (d / "empty.ply").write_bytes(b"")
    (d / "garbage.stl").write_text("this is not an STL file")
    (d / "broken.obj").write_text("v 0 0 0\nv 1 x 0\n")
    np.save(d / "nan.npy", np.array([[0, 0, 0], [1, np.inf, 0], [0, 1, 0], [1, 1, 1]], float))
    np.savetxt(d / "two.xyz", np.array([[0, 0, 0], [1, 1, 1]] * 5, float))
    np.savetxt(d / "line.xyz", np.c_[np.linspace(0, 1, 20), 2 * np.linspace(0, 1, 20), np.zeros(20)])
    rng = np.random.default_rng(0)
    plane = np.c_[rng.random((200, 2)), np.zeros(200)] @ axis_angle([1, 0, 0], 0.4).T
    np.savetxt(d / "plane.xyz", plane)
    (tmp_path / "notes.doc").write_text("hello")
    out = tmp_path / "out"
    o = fixed(confidence=0.9)
    rc = cli_main([str(d), str(tmp_path / "notes.doc"), "--out", str(out), "--no-progress"], orienter=o)
    assert rc == 1
    err = capsys.readouterr().err
    rep = json.loads((out / "orient_report.json").read_text())
    by = {os.path.basename(e["input"]): e for e in rep["files"]}
    expect = {"empty.ply": "empty file", "garbage.stl": "no geometry", "broken.obj": "bad number",
              "nan.npy": "NaN or inf", "two.xyz": "fewer than 3 distinct", "line.xyz": "on a line",
              "notes.doc": "unknown format"}
    for name, what in expect.items():
        msg = by[name]["error"]
        assert msg and name in msg and what in msg, (name, msg)
        assert name in err
        assert by[name]["output"] is None and not (out / name).exists()
    assert by["good.obj"]["error"] is None and (out / "good.obj").exists()
    # a plane is not an error: the plane's normal, with a low confidence
    p = by["plane.xyz"]
    assert p["error"] is None and p["confidence"] <= 0.5
    n = axis_angle([1, 0, 0], 0.4) @ Z
    assert abs(abs(np.dot(p["up"], n)) - 1) < 1e-6
    assert rep["summary"]["failed"] == len(expect) and rep["summary"]["done"] == 2


def test_a_folder_without_supported_files_is_an_error(tmp_path, capsys):
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "readme.md").write_text("no meshes")
    rc = cli_main([str(tmp_path / "d"), "--out", str(tmp_path / "o")], orienter=fixed())
    assert rc == 2
    err = capsys.readouterr().err
    assert str(tmp_path / "d") in err and "no supported file" in err
    # beside a good file, the empty folder is reported and the exit status is non-zero
    tilted_shape().export(str(tmp_path / "a.stl"))
    rc = cli_main([str(tmp_path / "d"), str(tmp_path / "a.stl"), "--out", str(tmp_path / "o"), "--no-progress"],
                  orienter=fixed())
    assert rc == 1 and (tmp_path / "o" / "a.stl").exists()


def test_million_face_mesh_is_sampled(tmp_path):
    n = 710  # a grid of 2·709² ≈ 1.0M triangles, bent into a dome
    x, y = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    v = np.c_[x.ravel(), y.ravel(), 0.5 * np.exp(-2 * (x**2 + y**2)).ravel()]
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    f = np.r_[np.c_[a, b, d], np.c_[a, d, c]]
    assert len(f) > 1_000_000
    m = trimesh.Trimesh(v, f, process=False)
    m.export(str(tmp_path / "big.ply"))
    pred = FixedUp(Z, n_points=256, tta=2)
    rep = orient_files([str(tmp_path / "big.ply")], str(tmp_path / "o"), Orienter(pred), progress=False)
    assert rep["files"][0]["error"] is None
    assert pred.calls == [(1, 2, 256, 3)]  # the network sees 2 × 256 sampled points, not the mesh


# ----------------------------------------------------------------------------- safety, report, shards


def _folder(tmp_path, n=5):
    d = tmp_path / "in"
    (d / "sub").mkdir(parents=True)
    m = tilted_shape()
    for k in range(n):
        m.export(str(d / ("sub" if k % 2 else "") / f"m{k}.{['obj', 'ply', 'stl', 'off', 'glb'][k % 5]}"))
    return d


def test_inputs_are_never_overwritten(tmp_path, capsys):
    d = _folder(tmp_path)
    before = tree_hashes(d)
    rc = cli_main([str(d), "--out", str(d), "--no-progress"], orienter=fixed())
    assert rc == 2 and "--suffix" in capsys.readouterr().err
    assert tree_hashes(d) == before
    # a file given on its own, with --out its own folder
    rc = cli_main([str(d / "m0.obj"), "--out", str(d), "--no-progress"], orienter=fixed())
    assert rc == 2 and tree_hashes(d) == before
    rc = cli_main([str(d), "--out", str(d), "--suffix", "_up", "--no-progress", "--report",
                   str(tmp_path / "r.json")], orienter=fixed())
    assert rc == 0
    after = tree_hashes(d)
    assert {k: after[k] for k in before} == before  # every input byte for byte
    assert sorted(set(after) - set(before)) == sorted(k.replace(".", "_up.") for k in before)
    # a second run over the folder now holding the outputs: an output name that is an input is refused
    rc = cli_main([str(d), "--out", str(d), "--suffix", "_up", "--no-progress", "--report",
                   str(tmp_path / "r2.json")], orienter=fixed())
    rep = json.loads((tmp_path / "r2.json").read_text())
    refused = [e for e in rep["files"] if e["error"]]
    assert rc == 1 and refused and all("overwrite an input" in e["error"] for e in refused)
    assert {k: tree_hashes(d)[k] for k in after} == after


def test_report_layout_and_dry_run(tmp_path):
    d = _folder(tmp_path, 3)
    out = tmp_path / "out"
    rc = cli_main([str(d), "--out", str(out), "--dry-run", "--no-progress"], orienter=fixed())
    assert rc == 0
    assert sorted(os.listdir(out)) == ["orient_report.json"]  # only the report
    rep = json.loads((out / "orient_report.json").read_text())
    assert list(rep) == ["files", "summary"]
    for e in rep["files"]:
        assert tuple(e) == REPORT_KEYS
        assert os.path.isabs(e["input"]) or os.path.exists(e["input"])
        assert np.isclose(np.linalg.norm(e["up"]), 1.0, atol=1e-5)
        assert np.asarray(e["rotation"]).shape == (3, 3)
        assert isinstance(e["tilt_deg"], float) and 0.0 <= e["confidence"] <= 1.0
        assert isinstance(e["steps"], int) and e["seconds"] >= 0 and e["already_upright"] is False
        assert e["error"] is None and e["output"].startswith(str(out))
    s = rep["summary"]
    assert s["files"] == 3 and s["done"] == 3 and s["failed"] == 0 and s["dry_run"] is True
    assert {"already_upright", "seconds", "files_per_s"} <= set(s)


def test_shards_partition_the_files(tmp_path):
    d = _folder(tmp_path, 7)
    seen = []
    for k in range(3):
        rc = cli_main([str(d), "--out", str(tmp_path / "o"), "--shard", f"{k}/3", "--no-progress", "--dry-run"],
                      orienter=fixed())
        assert rc == 0
        rep = json.loads((tmp_path / "o" / f"orient_report.shard{k}of3.json").read_text())
        seen.append([e["input"] for e in rep["files"]])
    flat = [f for s in seen for f in s]
    assert len(flat) == 7 and len(set(flat)) == 7
    everything = sorted(flat, key=os.path.abspath)
    assert all(seen[k] == everything[k::3] for k in range(3))  # every 3rd file from the k-th, stable order
    assert cli_main([str(d), "--out", str(tmp_path / "o"), "--shard", "3/3"], orienter=fixed()) == 2


def test_missing_default_model_is_a_clear_error(tmp_path, monkeypatch, capsys):
    from upright_jax.orient import core

    monkeypatch.setattr(core, "default_checkpoint",
                        lambda roughly_upright=False: str(tmp_path / "assets" / "models" / "orient"))
    tilted_shape().export(str(tmp_path / "a.stl"))
    rc = cli_main([str(tmp_path / "a.stl"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "assets/models/orient" in err and "--checkpoint" in err
    monkeypatch.undo()  # the real default lies in the repository
    assert core.default_checkpoint() == os.path.join(REPO, "assets", "models", "orient")


# ----------------------------------------------------------------------------- the network path


@pytest.fixture(scope="module")
def tiny_checkpoints(tmp_path_factory):
    """Tiny untrained actor-critics saved as checkpoints, full-sphere with 9 actions like the
    shipped model, one per start frame (``identity``: spins for TTA; ``pca``: the sign variants of
    the principal frame, as the shipped model).  The tool's plumbing does not depend on the weights,
    and saving an initial state is faster than training (the update is never compiled)."""
    import jax

    from upright_jax.a2c import make_trainer
    from upright_jax.checkpoint import Checkpointer
    from upright_jax.config import load_config

    out, state = {}, None
    for start in ("identity", "pca"):
        cfg = load_config("tiny", ["env.rotations=sphere", "env.step_degrees=[4.0, 16.0]", f"env.start={start}"])
        if state is None:  # the start frame does not change the parameters' shapes
            state = jax.jit(make_trainer(cfg).init)(jax.random.PRNGKey(0))
        wd = str(tmp_path_factory.mktemp(f"tiny_{start}"))
        ck = Checkpointer(wd)
        ck.save(state, cfg, best=True)
        ck.close()
        out[start] = wd
    return out


@pytest.mark.parametrize("start", ["identity", "pca"])
def test_model_path_batches_compile_once_and_match_the_rollout(tiny_checkpoints, start):
    import jax
    import jax.numpy as jnp

    from upright_jax import env as E
    from upright_jax.a2c import rollout
    from upright_jax.models import greedy_rollout
    from upright_jax.orient.predict import ModelPredictor

    pred = ModelPredictor(tiny_checkpoints[start], tta=2)
    assert pred.n_points == 64 and pred.env_params.num_actions == 9 and pred.env_params.start == start
    o = Orienter(pred, batch_size=4)
    rng = np.random.default_rng(0)
    clouds = [tilted_shape().vertices + rng.normal(scale=0.01, size=(len(tilted_shape().vertices), 3))
              for _ in range(10)]
    res = o.orient_clouds(clouds)  # 10 clouds in batches of 4 (the last padded)
    assert pred._fn._cache_size() == 1
    for r in res:
        assert np.isclose(np.linalg.norm(r.up), 1) and 0 <= r.confidence <= 1 and 0 <= r.steps <= 6
    # the early-stopping greedy loop ends in the states of a2c.rollout(greedy=True), from the same start
    pts = jnp.asarray(np.stack([o.sample(c)[0] for c in clouds[:4]]))
    state = jax.vmap(E.init_state)(pts, jnp.broadcast_to(E.Z, (4, 3)))
    rot0 = None
    if start == "pca":
        state = jax.vmap(E.start_state, in_axes=(0, None, None))(state, pred.env_params, 0)
        rot0 = state.rot
    final, traj, _ = rollout(pred.network, pred.params, pred.env_params, jax.random.PRNGKey(0),
                             jax.vmap(E.observe)(state), state, greedy=True)
    up, aux, moves = greedy_rollout(pred.network, pred.params, pred.env_params, pts, rot0)
    np.testing.assert_allclose(np.asarray(up), np.asarray(final.up_pred), atol=1e-6)
    moved = np.asarray((traj.valid & (traj.action != pred.env_params.stop_action)).sum(0))
    np.testing.assert_array_equal(np.asarray(moves), moved)
    # the predictor's first TTA copy is that episode: no spin, the first sign variant of the frame
    samples = np.stack([o.sample(c) for c in clouds[:4]])
    np.testing.assert_array_equal(samples[:, 0], np.asarray(pts))
    out = pred(samples)
    np.testing.assert_allclose(np.asarray(out["ups"])[:, 0], np.asarray(up), atol=1e-5)
    if start == "pca":  # the second copy: its own sample, from the second sign variant
        p1 = jnp.asarray(samples[:, 1])
        rot1 = jnp.einsum("bij,jk->bik", jax.vmap(E.pca_frame)(p1), jnp.asarray(E.SIGN_FLIPS[1]))
        up1, _, _ = greedy_rollout(pred.network, pred.params, pred.env_params, p1, rot1)
        np.testing.assert_allclose(np.asarray(out["ups"])[:, 1], np.asarray(up1), atol=1e-5)


def test_roughly_upright_keeps_the_axis_heads_guess_to_the_upper_half(tiny_checkpoints):
    """With a model whose first guess is its axis head, ``roughly_upright`` switches it to
    ``axis_upper``; a full-sphere model without one is refused by name."""
    import jax

    from upright_jax.a2c import make_trainer
    from upright_jax.checkpoint import Checkpointer
    from upright_jax.config import load_config
    from upright_jax.orient.predict import ModelPredictor

    with pytest.raises(OrientError, match="roughly-upright needs a direction classifier"):
        Orienter(ModelPredictor(tiny_checkpoints["pca"]), roughly_upright="z")
    cfg = load_config("tiny", ["env.rotations=sphere", "env.start=pca", "model.axis_head=True",
                               "train.axis_coef=1.0", "eval.coarse=axis"])
    wd = os.path.join(os.path.dirname(tiny_checkpoints["pca"]), "tiny_axis")
    ck = Checkpointer(wd)
    ck.save(jax.jit(make_trainer(cfg).init)(jax.random.PRNGKey(0)), cfg, best=True)
    ck.close()
    pred = ModelPredictor(wd, tta=1)
    assert pred.coarse == "axis"
    o = Orienter(pred, batch_size=2, roughly_upright="y")
    assert pred.coarse == "axis_upper"
    r = o.orient_points(tilted_shape().vertices)
    assert np.isclose(np.linalg.norm(r.up), 1.0) and 0 <= r.confidence <= 1


def test_cli_end_to_end_with_a_model(tiny_checkpoints, tmp_path):
    tiny_checkpoint = tiny_checkpoints["pca"]
    d = _folder(tmp_path, 3)
    np.save(d / "bad.npy", np.zeros((5, 3)))
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    r = subprocess.run([sys.executable, "-m", "upright_jax.orient", str(d), "--out", str(tmp_path / "o"),
                        "--checkpoint", tiny_checkpoint, "--tta", "2", "--report", str(tmp_path / "r.json")],
                       cwd=REPO, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 1, r.stderr  # bad.npy failed
    assert "bad.npy" in r.stderr and "fewer than 3 distinct" in r.stderr
    assert "oriented 3 of 4 file(s): 1 failed" in r.stdout and "files/s" in r.stdout
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["summary"]["tta"] == 2 and rep["summary"]["checkpoint"].startswith(tiny_checkpoint)
    for e in rep["files"]:
        if e["error"] is None:
            assert os.path.exists(e["output"]) and 0 <= e["confidence"] <= 1


def test_outputs_inside_an_input_folder_are_not_taken_for_inputs(tmp_path):
    d = _folder(tmp_path, 2)
    for _ in range(2):  # the second run finds the first one's outputs under d/upright and skips them
        rep = orient_files([str(d)], str(d / "upright"), fixed(), progress=False)
        assert rep["summary"]["files"] == 2 and rep["summary"]["failed"] == 0
    assert not (d / "upright" / "upright").exists()


def test_calibration_fit_is_monotone_recovers_a_known_curve_and_round_trips():
    """``predict.Calibration``: an isotonic fit of outcomes drawn with P(right | c) = c² comes back
    close to c² and never decreases; it survives ``to_dict``/``from_dict``; bad knots are refused."""
    from upright_jax.orient.predict import Calibration

    rng = np.random.default_rng(0)
    c = rng.random(20000)
    right = rng.random(20000) < c**2
    cal = Calibration.fit(c, right)
    grid = np.linspace(0.05, 0.95, 19)
    p = cal(grid)
    assert np.all(np.diff(p) >= 0) and p.min() >= 0 and p.max() <= 1
    np.testing.assert_allclose(p, grid**2, atol=0.06)
    again = Calibration.from_dict(json.loads(json.dumps(cal.to_dict())))
    np.testing.assert_allclose(again(grid), p, atol=1e-5)
    assert cal.n == 20000 and cal.threshold_deg == 15.0
    tied = Calibration.fit([0.5, 0.5, 0.5, 0.9], [1, 0, 0, 1])  # ties are pooled: one knot at 0.5
    np.testing.assert_allclose(tied([0.5, 0.9]), [1 / 3, 1.0])
    from upright_jax.orient.predict import expected_calibration_error as ece

    assert ece(c, right) > 0.1 and ece(cal(c), right) < 0.02  # c is not a probability of c²; the fit is
    assert ece(np.ones(10), np.r_[np.ones(5), np.zeros(5)]) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="increasing knots"):
        Calibration([0.5, 0.2], [0.1, 0.2])
    with pytest.raises(ValueError, match="never decrease"):
        Calibration([0.2, 0.5], [0.6, 0.2])


def test_alternatives_merge_over_the_copies_away_from_the_answer(tmp_path):
    """``merge_alternatives``: the copies' candidates near the answer are its own; those within 45°
    of each other are one alternative, their mass summed over the K copies and divided by K; the
    rest come after, most massive first.  Writing them is refused with ``split`` and ``dry_run``."""
    from upright_jax.orient.core import merge_alternatives

    z, x = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    tilt = np.array([np.sin(np.radians(5)), 0.0, -np.cos(np.radians(5))])  # 5° from -z
    ups = np.array([[-z, x], [tilt, [0.1, 0.0, 0.995]]])  # copy 1's second is near the answer +z
    mass = np.array([[0.4, 0.1], [0.2, 0.3]])
    got = merge_alternatives(z, ups, mass, 2)
    assert len(got) == 2
    (u0, m0), (u1, m1) = got
    assert m0 == pytest.approx(0.3) and m1 == pytest.approx(0.05)
    np.testing.assert_allclose(u0, (0.4 * -z + 0.2 * tilt) / np.linalg.norm(0.4 * -z + 0.2 * tilt), atol=1e-9)
    np.testing.assert_allclose(u1, x, atol=1e-9)
    (one,) = merge_alternatives(z, ups, mass, 1)
    np.testing.assert_allclose(one[0], u0)
    assert one[1] == pytest.approx(m0)
    assert merge_alternatives(z, ups, np.zeros_like(mass), 2) == []  # no mass: no alternative
    np.save(tmp_path / "c.npy", np.random.default_rng(0).normal(size=(50, 3)))
    for flag in ("split", "dry_run"):
        with pytest.raises(OrientError, match="write-alternatives cannot be combined"):
            orient_files([str(tmp_path / "c.npy")], str(tmp_path / "o"), Orienter(FixedUp(Z), batch_size=4),
                         progress=False, write_alternatives=True, **{flag: True})
    assert not (tmp_path / "o").exists()


def test_one_binning_of_probabilities_puts_each_edge_in_the_bin_it_opens():
    """The expected calibration error and both reliability tables (``calibrate_confidence`` and
    ``orient_files``) bin with ``bin_index``: [lo, hi) with the last bin closed, so 0.3 opens
    [0.3, 0.4) even though ``np.linspace(0, 1, 11)[3]`` is a hair above 0.3, and 1.0 is in the last."""
    from upright_jax.orient.predict import bin_index, bin_labels, expected_calibration_error as ece

    tenths = np.linspace(0.0, 1.0, 11)
    np.testing.assert_array_equal(bin_index([0.0, 0.1, 0.2, 0.3, 0.6, 0.7, 0.95, 1.0, 1.5, -0.1], tenths),
                                  [0, 1, 2, 3, 6, 7, 9, 9, 9, 0])
    np.testing.assert_array_equal(bin_index([0.199, 0.2, 0.8, 1.0], (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)), [0, 1, 4, 4])
    assert bin_labels((0.0, 0.5, 1.0)) == ["[0.0, 0.5)", "[0.5, 1.0]"]
    # 0.25 (wrong) and 0.3 (right) in bins of their own: (0.25 + 0.7) / 2; pooled they would give 0.225
    assert ece([0.25, 0.3], [0, 1]) == pytest.approx(0.475)


def test_the_tool_reports_p_correct_from_the_models_calibration(tmp_path):
    """A model folder's ``calibration.json`` gives every result and report entry ``p_correct`` for the
    mode and TTA the tool runs with (None where it has no fit for them, or without the file), the
    summary counts the answers to check by hand, and a broken file is an error that names it."""
    from upright_jax.orient.core import summary_line
    from upright_jax.orient.predict import CALIBRATION_FILE, Calibration

    model = tmp_path / "model"
    model.mkdir()
    cal = Calibration([0.2, 0.8], [0.1, 0.9])
    (model / CALIBRATION_FILE).write_text(json.dumps({"calibrations": {"sphere/tta1": cal.to_dict()}}))

    def orienter(conf, **kw):
        pred = FixedUp(UP, confidence=conf)
        pred.checkpoint = str(model)
        return Orienter(pred, batch_size=4, **kw)

    o = orienter(0.5)
    r = o.orient_points(tilted_shape().vertices)
    assert o.calibration is not None and np.isclose(r.p_correct, 0.5)  # halfway between the knots
    assert orienter(0.5, axis_aligned=False, roughly_upright="z").orient_points(tilted_shape().vertices).p_correct is None
    d = _folder(tmp_path, 3)
    rep = orient_files([str(d)], str(tmp_path / "o"), orienter(0.3), progress=False)
    assert all(np.isclose(e["p_correct"], 0.1 + 0.8 * (0.1 / 0.6), atol=1e-4) for e in rep["files"])  # rounded
    assert rep["summary"]["calibrated"] is True and rep["summary"]["to_check"] == 3
    assert "3 to check by hand" in summary_line(rep)
    rep = orient_files([str(d)], str(tmp_path / "o2"), fixed(), progress=False)  # no model folder: no calibration
    assert all(e["p_correct"] is None for e in rep["files"]) and rep["summary"]["to_check"] == 0
    (model / CALIBRATION_FILE).write_text("{not json")
    with pytest.raises(OrientError, match="calibration.json: not a calibration file"):
        orienter(0.5)


def test_cli_refuses_axis_aligned_with_roughly_upright(tmp_path, capsys):
    d = _folder(tmp_path, 1)
    rc = cli_main([str(d), "--out", str(tmp_path / "o"), "--axis-aligned", "--roughly-upright", "z", "--no-progress"])
    assert rc == 2 and "--axis-aligned cannot be combined with --roughly-upright" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # nothing written
