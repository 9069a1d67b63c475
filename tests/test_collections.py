"""The loaders of the collections added for the leave-one-collection-out yardstick (issue 31):
Warzone 2100 (PIE), MegaGlest (G3D) and KiCad (VRML).  Each test writes a tiny fixture in the
collection's own format and layout: a cone whose apex points along the collection's stored up
axis, which must come out +Z up (its base disc at the bottom)."""

import os
import struct
import warnings
import zipfile

import numpy as np
import pytest
import trimesh

from upright_jax.data import loaders
from upright_jax.data.__main__ import main as cli_main
from upright_jax.data.dataset import DatasetError, load_dataset

N = 256


def cone(axis: str) -> trimesh.Trimesh:
    """A cone with its base disc at the bottom and its apex along ``axis``, the base on the ground."""
    c = trimesh.creation.cone(radius=0.4, height=1.0, sections=24)  # apex +Z, base at z = 0
    R = loaders.up_rotation(axis).T  # takes +Z to ``axis``
    return trimesh.Trimesh(c.vertices @ R.T, c.faces, process=False)


def apex_is_up(points) -> bool:
    """For a cone cloud: the bottom slice (base disc) is wide, the top slice (apex) narrow."""
    z = points[:, 2]
    lo, hi = points[z <= np.quantile(z, 0.1)], points[z >= np.quantile(z, 0.9)]
    return np.hypot(lo[:, 0], lo[:, 1]).max() > 2 * np.hypot(hi[:, 0], hi[:, 1]).max()


def quiet(fn, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", loaders.SkippedMeshWarning)
        return fn(*a, **kw)


def check_upright(ds, names):
    assert sorted(set(ds.name.tolist())) == sorted(names)
    np.testing.assert_allclose(ds.up, np.broadcast_to([0.0, 0.0, 1.0], ds.up.shape))
    for p in ds.points:
        assert apex_is_up(p)


# ----------------------------------------------------------------------------- Warzone 2100 (PIE, +Y up)


def pie_text(mesh, version=3, quads=False) -> str:
    v, f = mesh.vertices * 40.0, mesh.faces
    out = [f"PIE {version}", "TYPE 10200", "TEXTURE 0 page-1.png 0 0", "LEVELS 1", "LEVEL 1", f"POINTS {len(v)}"]
    out += [f"\t{a:.3f} {b:.3f} {c:.3f}" for a, b, c in v]
    out.append(f"POLYGONS {len(f)}")
    out += [f"\t200 3 {a} {b} {c} 0.1 0.2 0.3 0.4 0.5 0.6" for a, b, c in f]
    out += ["CONNECTORS 1", "\t0 0 40"]
    return "\n".join(out) + "\n"


def warzone_tree(root):
    d = root / loaders.warzone.WZ_DIR
    d.mkdir(parents=True)
    flat = trimesh.creation.box(extents=[1.0, 0.01, 1.0])
    with zipfile.ZipFile(d / "base.wz", "w") as z:
        z.writestr("structs/tower.pie", pie_text(cone("+y")))
        z.writestr("structs/tower_nex.pie", pie_text(cone("+y")))  # a faction skin: the same geometry
        z.writestr("structs/dummy.pie", pie_text(cone("+y")))  # a placeholder, left out by name
        z.writestr("features/mislick.pie", pie_text(flat))  # flat, skipped
        z.writestr("components/bodies/body1.pie", pie_text(cone("-y")))  # replaced by mp.wz's
        z.writestr("components/weapons/gun.pie", pie_text(cone("+y")))  # not an object folder
    with zipfile.ZipFile(d / "mp.wz", "w") as z:
        z.writestr("components/bodies/body1.pie", pie_text(trimesh.Trimesh(cone("+y").vertices * [1.0, 1.0, 0.7],
                                                                           cone("+y").faces), version=2))


def test_warzone_y_up_becomes_z_up_and_the_selection(tmp_path):
    warzone_tree(tmp_path)
    rep = loaders.BuildReport()
    ds = quiet(loaders.load_warzone, str(tmp_path), n_points=N, progress=False, report=rep)
    check_upright(ds, ["wz2100/components/bodies/body1", "wz2100/structs/tower"])
    assert len(rep.duplicates) == 1 and any("flat" in r for _, r in rep.skipped)
    assert loaders.warzone.variant_group("structs/tower_nex") == loaders.warzone.variant_group("structs/tower")
    assert loaders.warzone.category_of("features/arizonatree1") == "plant"
    assert loaders.warzone.category_of("structs/factory_module1") is None


def test_read_pie_merges_levels_fans_polygons_and_names_the_file(tmp_path):
    text = ("PIE 2\nTYPE 200\nLEVELS 2\nLEVEL 1\nPOINTS 4\n0 0 0\n1 0 0\n1 1 0\n0 1 0\nPOLYGONS 1\n200 4 0 1 2 3\n"
            "LEVEL 2\nPOINTS 3\n0 0 1\n1 0 1\n0 1 1\nPOLYGONS 1\n200 3 0 1 2 0 0 0 0 0 0\n")
    v, f = loaders.read_pie(text, "x.pie")
    assert v.shape == (7, 3) and f.tolist() == [[0, 1, 2], [0, 2, 3], [4, 5, 6]]
    with pytest.raises(DatasetError, match="bad.pie"):
        loaders.read_pie("PIE 2\nPOINTS 2\n0 0 0\n1 1 1\nPOLYGONS 1\n200 3 0 1 5\n", "bad.pie")
    with pytest.raises(DatasetError, match="not a PIE"):
        loaders.read_pie("hello", "bad.pie")


# ----------------------------------------------------------------------------- MegaGlest (G3D v4, +Y up)


def g3d_bytes(mesh, frames=2) -> bytes:
    v = np.asarray(mesh.vertices, np.float32)
    idx = np.asarray(mesh.faces, np.uint32).ravel()
    out = [b"G3D", bytes([4]), struct.pack("<HB", 1, 0)]
    out.append(b"body".ljust(64, b"\0"))
    out.append(struct.pack("<3I", frames, len(v), len(idx)))
    out.append(struct.pack("<8f", 1, 1, 1, 0, 0, 0, 1, 1))
    out.append(struct.pack("<2I", 0, 1) + b"texture.png".ljust(64, b"\0"))
    lying = v[:, [1, 0, 2]]  # later frames of the animation: the cone lying down
    out += [v.tobytes()] + [lying.tobytes()] * (frames - 1)
    out += [np.zeros_like(v).tobytes()] * frames  # normals
    out.append(np.zeros((len(v), 2), np.float32).tobytes())  # texture coordinates
    out.append(idx.tobytes())
    return b"".join(out)


def megaglest_tree(root):
    g = root / loaders.megaglest.MG_DIR
    unit = g / "techs" / "megapack" / "factions" / "tech" / "units" / "tower"
    (unit / "models").mkdir(parents=True)
    (unit / "tower.xml").write_text(
        '<unit><skills><skill><type value="stop"/><name value="stop_skill"/>'
        '<animation path="models/tower_standing.g3d"/></skill>'
        '<skill><type value="attack"/><animation path="models/tower_attacking.g3d"/></skill></skills></unit>')
    (unit / "models" / "tower_standing.g3d").write_bytes(g3d_bytes(cone("+y")))
    (unit / "models" / "tower_attacking.g3d").write_bytes(g3d_bytes(cone("-y")))
    tiles = g / "tilesets" / "forest" / "models"
    tiles.mkdir(parents=True)
    (tiles / "big_tree1.g3d").write_bytes(g3d_bytes(cone("+y"), frames=1))
    (tiles / "none.g3d").write_bytes(g3d_bytes(cone("+y"), frames=1))  # a placeholder, left out


def test_megaglest_y_up_becomes_z_up_first_frame_of_the_stop_skill(tmp_path):
    megaglest_tree(tmp_path)
    ds = quiet(loaders.load_megaglest, str(tmp_path), n_points=N, progress=False)
    check_upright(ds, ["megaglest/tech/tower", "megaglest/tilesets/forest/big_tree1"])
    cats = {n: ds.category_names[c] for n, c in zip(ds.name, ds.category)}
    assert cats == {"megaglest/tech/tower": "building", "megaglest/tilesets/forest/big_tree1": "tree"}
    assert loaders.megaglest.unit_model('<skill><type value="move"/></skill><skill><type value="stop"/>'
                                        '<animation path="a.g3d"/></skill><field value="air"/>') == ("a.g3d", "flyer")


def test_read_g3d_errors_name_the_file():
    good = g3d_bytes(cone("+y"))
    v, f = loaders.read_g3d(good, "m.g3d")
    assert len(f) == len(cone("+y").faces)
    with pytest.raises(DatasetError, match="m.g3d.*truncated"):
        loaders.read_g3d(good[:200], "m.g3d")
    with pytest.raises(DatasetError, match="m.g3d.*version 3"):
        loaders.read_g3d(b"G3D" + bytes([3]) + good[4:], "m.g3d")
    with pytest.raises(DatasetError, match="m.g3d.*bytes left"):
        loaders.read_g3d(good + b"\0" * 8, "m.g3d")


# ----------------------------------------------------------------------------- KiCad (VRML 2.0, +Z up)


def wrl_text(mesh, transform=False) -> str:
    pts = ",".join(f"{a:.4f} {b:.4f} {c:.4f}" for a, b, c in mesh.vertices)
    idx = ",".join(f"{a},{b},{c},-1" for a, b, c in mesh.faces)
    shape = (f"Shape {{ appearance Appearance {{material USE PIN-01 }}\ngeometry IndexedFaceSet\n"
             f"{{ creaseAngle 0.50 coordIndex [{idx}]\ncoord Coordinate {{ point [{pts}]\n}}}}\n}}\n")
    if transform:
        shape = f"Transform {{ rotation 1 0 0 1.57 children [ {shape} ] }}\n"
    return "#VRML V2.0 utf8\n#kicad StepUp wrl exported\n" + shape


def kicad_tree(root):
    lib = root / loaders.kicad.KI_DIR / "Package_TEST.3dshapes"
    lib.mkdir(parents=True)
    (lib / "PART-1.wrl").write_text(wrl_text(cone("+z")))
    (lib / "PART-2_Reverse.wrl").write_text(wrl_text(cone("-z")))  # mounted under the board, left out
    (lib / "PART-3.wrl").write_text(wrl_text(cone("+z"), transform=True))  # skipped with its reason
    (lib / "PART-1.step").write_text("ISO-10303-21;")  # not read


def test_kicad_z_up_as_stored(tmp_path):
    kicad_tree(tmp_path)
    rep = loaders.BuildReport()
    ds = quiet(loaders.load_kicad, str(tmp_path), n_points=N, progress=False, report=rep)
    check_upright(ds, ["kicad/Package_TEST/PART-1"])
    assert ds.category_names == ["Package"]
    assert [r for _, r in rep.skipped] == ["has Transform nodes (not read)"]
    assert len(loaders.kicad_sources(str(tmp_path), per_library=1)) == 1


def test_read_wrl_polygons_and_errors():
    text = ("#VRML V2.0 utf8\nShape { geometry IndexedFaceSet { coordIndex [0,1,2,3,-1]\n"
            "coord Coordinate { point [0 0 0,1 0 0,1 1 0,0 1 0] } } }\n")
    v, f = loaders.read_wrl(text, "p.wrl")
    assert v.shape == (4, 3) and f.tolist() == [[0, 1, 2], [0, 2, 3]]
    with pytest.raises(DatasetError, match="p.wrl.*names vertex 7"):
        loaders.read_wrl(text.replace("3,-1", "7,-1"), "p.wrl")
    with pytest.raises(DatasetError, match="p.wrl: not a VRML"):
        loaders.read_wrl("solid x", "p.wrl")


# ----------------------------------------------------------------------------- the CLI


@pytest.mark.parametrize("source,tree", [("warzone", warzone_tree), ("megaglest", megaglest_tree),
                                         ("kicad", kicad_tree)])
def test_cli_builds_complete_and_partial(tmp_path, source, tree, capsys):
    tree(tmp_path / "pkg")
    for scan in ("complete", "partial"):
        out = tmp_path / f"{source}_{scan}.npz"
        rc = quiet(cli_main, ["build", "--source", source, "--root", str(tmp_path / "pkg"), "--scan", scan,
                              "--n-points", str(N), "--quiet", "--out", str(out)])
        assert rc == 0
        ds = load_dataset(str(out))
        assert ds.source == f"{source}:{scan}" and len(ds) >= 1 and ds.points.shape[1] == N
    assert cli_main(["build", "--source", source, "--root", str(tmp_path / "missing"), "--out",
                     str(tmp_path / "x.npz")]) == 2
    assert "missing" in capsys.readouterr().err and not os.path.exists(tmp_path / "x.npz")


# ----------------------------------------------------------------------------- the near-duplicate prefilter


def test_prefilter_keeps_a_copy_turned_about_up_and_drops_other_shapes():
    import importlib.util

    path = os.path.join(os.path.dirname(__file__), "..", "experiments", "near_duplicates_prefiltered.py")
    spec = importlib.util.spec_from_file_location("ndp", path)
    ndp = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ndp)
    rng = np.random.default_rng(0)
    shapes = [cone("+z"), trimesh.creation.box(extents=[1, 1, 0.3]), trimesh.creation.box(extents=[0.3, 0.3, 1]),
              trimesh.creation.icosphere(2), trimesh.creation.cylinder(0.5, 0.2)]
    ref = [ndp.nd.normalise(trimesh.sample.sample_surface(s, 512, seed=k)[0], 256) for k, s in enumerate(shapes)]
    turned = (ref[0] @ np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
              + rng.normal(0, 0.01, ref[0].shape))
    lying = ref[2][:, [2, 1, 0]]  # the tall box on its side: not a copy in the upright frame
    mask = ndp.prefilter_mask([turned, lying], ref, 1)
    assert mask.sum(1).tolist() == [1, 1] and mask[0, 0] and not mask[1, 2]


# ----------------------------------------------------------------------------- the real packages (when unpacked)

REAL = {"warzone": "/tmp/pkgs/warzone2100-data", "megaglest": "/tmp/pkgs/megaglest-data",
        "kicad": "/tmp/pkgs/kicad-packages3d"}


@pytest.mark.parametrize("source", sorted(REAL))
def test_real_package_smoke(source):
    if not os.path.isdir(REAL[source]):
        pytest.skip(f"{REAL[source]} not unpacked")
    ds = quiet(loaders.LOADERS[source], REAL[source], max_shapes=8, n_points=N, progress=False)
    assert len(ds) >= 6 and len(set(ds.name.tolist())) == len(ds)
    np.testing.assert_allclose(ds.up, np.broadcast_to([0.0, 0.0, 1.0], ds.up.shape))
