"""MegaGlest's models (Debian ``megaglest-data``): the units and buildings of the seven factions of
a fantasy real-time strategy game (warriors, workers, animals, siege engines, flying machines and
beasts, houses, towers, temples) and the map objects of its tilesets (trees, bushes, rocks,
statues, ruins); about 300 objects.  +Y up, turned +Z up.

The meshes are the engine's binary ``.g3d`` files (version 4: a morph-target mesh list).
``read_g3d`` reads the first frame of every mesh of a model, merged; normals, texture coordinates
and materials are skipped.

A unit is the model of its ``stop`` skill (the first one in ``units/NAME/NAME.xml``): the unit
standing (a building standing finished).  Its category is ``building`` (no ``move`` skill),
``flyer`` (an ``air`` field) or ``unit``.  A tileset object's category comes from its file name
(tree, plant, rock, statue or object); placeholders (``none``), water decals and body parts are
left out.  The same tileset object in several tilesets is one split group (``megaglest:tileset/
big_stone``), exact geometric repeats are left out.

Axes, as checked on the data (2026-12-20): +Y up, the ground at y = 0 (``tech/castle`` stands from
y = 0 to 6.4, the norsemen's ``thrall`` from 0 to 2.2, ``forest/big_tree1`` from 0 to 5.2); see
``assets/montage_megaglest.png``.  The rest must have ``min_faces`` triangles and not be flat
(smallest over largest extent at least ``min_flat``).
"""

from __future__ import annotations

import glob
import os
import re
import struct

import numpy as np

from ..dataset import DatasetError, ShapeDataset
from .meshes import MeshSource, build_dataset, search_roots, solid_mesh, up_rotation

MG_ENV = "MEGAGLEST_ROOT"
MG_DIR = os.path.join("usr", "share", "games", "megaglest")
MG_DEFAULT = "/"
MG_HELP = ("apt-get download megaglest-data && dpkg -x megaglest-data_*.deb DIR, then pass --root DIR "
           f"(the game's folder DIR/{MG_DIR} is read in place; or set {MG_ENV}=DIR)")

_TILE_SKIP = re.compile(r"(^none$|water|bodypart|^grass|^bone|skullbone|^br\d)")
_TREE = re.compile(r"(tree|palm|pine|tanne|birke|baum|fir\d*$|cypress|willow|mallorn|phoenix|stump|atheleas)")
_PLANT = re.compile(r"(bush|fern|farn|flower|reed|nettle|cact|kaktus|papyrus|mush|garden)")
_ROCK = re.compile(r"(stone|rock|vulcano|hell\d)")
_STATUE = re.compile(r"(statue|obelisk|totem|cross|calendar|birdbath)")


def read_g3d(data: bytes, where: str) -> tuple[np.ndarray, np.ndarray]:
    """A G3D (version 4) model's bytes → ``(vertices (V, 3) float64, faces (F, 3) int64)``: the
    first frame of every mesh, merged, in the file's frame (+Y up).  ``DatasetError`` naming
    ``where`` for anything else."""
    if data[:3] != b"G3D":
        raise DatasetError(f"{where}: not a G3D model (no G3D header)")
    if data[3] != 4:
        raise DatasetError(f"{where}: G3D version {data[3]}, only version 4 is read")
    verts, faces, off = [], [], 0
    try:
        n_mesh, _ = struct.unpack_from("<HB", data, 4)
        o = 7
        for _ in range(n_mesh):
            o += 64  # name
            n_frames, n_v, n_i = struct.unpack_from("<3I", data, o)
            o += 12 + 12 + 12 + 4 + 4  # counts, diffuse, specular, specular power, opacity
            _props, tex = struct.unpack_from("<2I", data, o)
            o += 8 + 64 * bin(tex & 0xFF).count("1")  # a 64-byte texture name per flag bit
            if n_frames < 1 or n_i % 3:
                raise DatasetError(f"{where}: a mesh with {n_frames} frames and {n_i} indices")
            v = np.frombuffer(data, "<f4", n_v * 3, o).reshape(n_v, 3).astype(np.float64)
            o += 2 * n_frames * n_v * 12  # every frame's vertices, then every frame's normals
            if tex:
                o += n_v * 8
            idx = np.frombuffer(data, "<u4", n_i, o).reshape(-1, 3).astype(np.int64)
            o += n_i * 4
            if len(idx) and idx.max() >= n_v:
                raise DatasetError(f"{where}: a face names vertex {idx.max()} of {n_v}")
            verts.append(v)
            faces.append(idx + off)
            off += n_v
    except DatasetError:
        raise
    except (struct.error, ValueError) as e:
        raise DatasetError(f"{where}: truncated or malformed G3D model ({e})") from None
    if o != len(data):
        raise DatasetError(f"{where}: {len(data) - o} bytes left after the last mesh (not a G3D v4 model?)")
    if not faces or not sum(len(f) for f in faces):
        raise DatasetError(f"{where}: G3D model has no triangles")
    return np.concatenate(verts), np.concatenate(faces)


def tile_category(name: str) -> str | None:
    """A tileset object's file name (no extension) → its category, or None to leave it out."""
    if _TILE_SKIP.search(name):
        return None
    for cat, rx in (("statue", _STATUE), ("tree", _TREE), ("plant", _PLANT), ("rock", _ROCK)):
        if rx.search(name):
            return cat
    return "object"


def unit_model(xml_text: str) -> tuple[str | None, str]:
    """A unit's XML → (the model path of its first ``stop`` skill, or None; its category)."""
    model = None
    types = []
    for block in re.findall(r"<skill>(.*?)</skill>", xml_text, re.S):
        t = re.search(r'<type\s+value="([^"]+)"', block)
        if not t:
            continue
        types.append(t.group(1))
        a = re.search(r'<animation\s+path="([^"]+)"', block)
        if t.group(1) == "stop" and a and model is None:
            model = a.group(1)
    if "move" not in types:
        cat = "building"
    else:
        cat = "flyer" if re.search(r'<field\s+value="air"', xml_text) else "unit"
    return model, cat


def _game_dir(root: str) -> str:
    for d in (os.path.join(root, MG_DIR), root):
        if os.path.isdir(os.path.join(d, "techs")) or os.path.isdir(os.path.join(d, "tilesets")):
            return d
    raise DatasetError(f"{root}: no MegaGlest data (techs/, tilesets/) here or under {MG_DIR}. To get it: {MG_HELP}")


def megaglest_sources(root=None, min_faces: int = 20, min_flat: float = 0.05) -> list[MeshSource]:
    """The ``MeshSource`` of every unit, building and tileset object (see the module docstring)."""
    roots = search_roots(root, MG_ENV, [MG_DEFAULT])
    items = []  # (name, category, path, group)
    for r in roots:
        if not os.path.exists(r):
            raise DatasetError(f"{r}: no such file or folder. To get MegaGlest's models: {MG_HELP}")
        g = _game_dir(r)
        for xml in sorted(glob.glob(os.path.join(g, "techs", "*", "factions", "*", "units", "*", "*.xml"))):
            unit_dir = os.path.dirname(xml)
            unit = os.path.basename(unit_dir)
            if os.path.splitext(os.path.basename(xml))[0] != unit:
                continue
            faction = os.path.basename(os.path.dirname(os.path.dirname(unit_dir)))
            with open(xml, encoding="utf-8", errors="replace") as fh:
                model, cat = unit_model(fh.read())
            if model is None:
                continue
            path = os.path.normpath(os.path.join(unit_dir, model))
            items.append((f"megaglest/{faction}/{unit}", cat, path, f"megaglest:unit/{unit}"))
        for path in sorted(glob.glob(os.path.join(g, "tilesets", "*", "models", "*.g3d"))):
            obj = os.path.splitext(os.path.basename(path))[0].lower()
            cat = tile_category(obj)
            if cat is None:
                continue
            tileset = os.path.basename(os.path.dirname(os.path.dirname(path)))
            items.append((f"megaglest/tilesets/{tileset}/{obj}", cat, path, f"megaglest:tileset/{obj}"))
    sources = []
    for name, cat, path, group in items:

        def load(path=path):
            with open(path, "rb") as fh:
                v, f = read_g3d(fh.read(), path)
            return solid_mesh(v, f, min_faces, min_flat)

        sources.append(MeshSource(name=name, category=cat, path=path, load=load, up_rotation=up_rotation("+y"),
                                  group=group))
    if not sources:
        raise DatasetError(f"no MegaGlest models under {', '.join(roots)}")
    return sources


def load_megaglest(root=None, min_faces: int = 20, min_flat: float = 0.05, **kw) -> ShapeDataset:
    """MegaGlest's units, buildings and tileset objects as a ``ShapeDataset`` (+Z up).  ``root``:
    the folder the package was unpacked into (``dpkg -x``) or the game's data folder; a list or an
    ``os.pathsep``-joined string.  Default ``$MEGAGLEST_ROOT``, then the installed game.  Exact
    geometric repeats (a tileset object copied into other tilesets) are left out."""
    kw.setdefault("dedupe", True)
    return build_dataset(megaglest_sources(root, min_faces, min_flat), "megaglest", **kw)
