"""Folder scans take only what is a shape: licence and readme files beside downloaded models are
skipped and counted, never failed (issue 30); a file named on the command line is still read."""

from __future__ import annotations

import os

import numpy as np
import trimesh

from upright_jax.orient import FixedUp, Orienter, orient_files
from upright_jax.orient.__main__ import main as cli_main
from upright_jax.orient.core import sniff

Z = np.array([0.0, 0.0, 1.0])


def model_folder(root) -> dict:
    """A downloaded-models folder: two meshes, a cloud, and the text files such folders hold."""
    m = trimesh.creation.box((1.0, 0.6, 0.3))
    (root / "chair").mkdir(parents=True)
    (root / "lamp").mkdir()
    m.export(str(root / "chair" / "chair.obj"))
    m.export(str(root / "lamp" / "lamp.stl"))
    np.savetxt(str(root / "lamp" / "points.xyz"), np.random.default_rng(0).normal(size=(64, 3)))
    not_shapes = {
        "chair/LICENSE.txt": b"Creative Commons Attribution 4.0\n\nYou are free to share.\n",
        "lamp/README.txt": b"Lamp model, 2019.\nUnits: metres\n",
        "lamp/notes.txt": b"1 2\n3 4\n",  # numbers, but two columns: not a cloud
        "lamp/build.obj": b"\x4c\x01\x03\x00" + bytes(60),  # a compiled object file
        "lamp/empty.txt": b"",
    }
    for rel, data in not_shapes.items():
        (root / rel).write_bytes(data)
    return not_shapes


def test_sniff_tells_shapes_from_other_files(tmp_path):
    not_shapes = model_folder(tmp_path)
    for rel in not_shapes:
        assert sniff(str(tmp_path / rel)) is not None, rel
    for rel in ("chair/chair.obj", "lamp/lamp.stl", "lamp/points.xyz"):
        assert sniff(str(tmp_path / rel)) is None, rel
    (tmp_path / "c.txt").write_text("# x y z\n1,2,3\n-4.5e-1,.5,6\n")
    assert sniff(str(tmp_path / "c.txt")) is None
    # a broken file of an unambiguous shape format is not skipped: reading it fails and is reported
    (tmp_path / "empty.ply").write_bytes(b"")
    (tmp_path / "garbage.stl").write_text("this is not an STL file")
    (tmp_path / "broken.obj").write_text("v 0 0 0\nv 1 x 0\n")
    for name in ("empty.ply", "garbage.stl", "broken.obj"):
        assert sniff(str(tmp_path / name)) is None, name


def test_a_folder_with_licence_files_orients_its_models_and_counts_the_rest_as_skipped(tmp_path, capsys):
    not_shapes = model_folder(tmp_path / "models")
    out = tmp_path / "out"
    rc = cli_main([str(tmp_path / "models"), "--out", str(out), "--no-progress"],
                  orienter=Orienter(FixedUp(Z), batch_size=4))
    assert rc == 0
    import json

    rep = json.loads((out / "orient_report.json").read_text())
    s = rep["summary"]
    assert s["files"] == 3 and s["done"] == 3 and s["failed"] == 0
    assert s["skipped"] == len(not_shapes)
    assert sorted(os.path.relpath(f, tmp_path / "models") for f in s["skipped_files"]) == sorted(not_shapes)
    assert {os.path.basename(e["input"]) for e in rep["files"]} == {"chair.obj", "lamp.stl", "points.xyz"}
    assert f"{len(not_shapes)} skipped" in capsys.readouterr().out
    # nothing was written for the skipped files
    assert not (out / "chair" / "LICENSE.txt").exists()


def test_a_file_named_explicitly_is_still_read_and_fails(tmp_path):
    model_folder(tmp_path)
    rep = orient_files([str(tmp_path / "chair" / "LICENSE.txt"), str(tmp_path / "chair" / "chair.obj")],
                       str(tmp_path / "out"), Orienter(FixedUp(Z), batch_size=4), progress=False)
    s = rep["summary"]
    assert s["failed"] == 1 and s["done"] == 1 and s["skipped"] == 0
    bad = [e for e in rep["files"] if e["error"]]
    assert len(bad) == 1 and "LICENSE.txt" in bad[0]["error"] and "numeric table" in bad[0]["error"]


def test_a_folder_of_only_non_shapes_is_an_error_that_says_so(tmp_path, capsys):
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "LICENSE.txt").write_text("MIT License\n")
    rc = cli_main([str(tmp_path / "d"), "--out", str(tmp_path / "o"), "--no-progress"],
                  orienter=Orienter(FixedUp(Z), batch_size=4))
    assert rc == 2
    assert "not shapes" in capsys.readouterr().err
