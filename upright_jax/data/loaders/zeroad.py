"""0 A.D.'s models (Debian ``0ad-data``): buildings, ships and carts, people and animals, trees,
rocks and props of an ancient-world strategy game, about 1,300 standalone objects.  +Y up, turned
+Z up.

The package ships no COLLADA files: its meshes are the engine's own binary ``PSMD`` version-4 files
(``art/meshes/**/*.dae.cached.pmd``) inside one 3.3 GB archive,
``usr/share/games/0ad/mods/public/public.zip``.  ``read_pmd`` reads them (positions and triangles;
normals, UVs and bone weights are skipped), straight from the archive or from an unpacked
``art/meshes`` folder.

Axes, as checked on the data (2026-12-17): the game's ground is the XZ plane at y = 0.  Standing
people (``skeletal/m_naked``: 1.9 × 3.9 × 0.8, the feet at y = 0), horses and giraffes (their hooves
at y = 0), trees and amphorae all stand on y = 0, +Y up.  The engine stores the geometry mirrored
(its handedness differs): every triangle of the sampled files winds against its stored normal.
Negating x undoes the mirror, so the shapes are the modelled ones and the triangles wind outward.

Selection: meshes that are parts (helmets, shields, weapons, heads, roofs, decals, doors, sails,
scaffolds, foundations, rubble, ...; the ``props`` sub-folders of attachments) are left out by
their path; a tree's ``_trunk``, ``_leaves`` and ``_branches`` (one frame) are merged into one
shape; the rest must have ``min_faces`` triangles, not be flat (smallest over largest extent at least
``min_flat``) and stand on the ground (the lowest point within 10 % of the height of y = 0; for
buildings and vehicles, whose foundations and keels go below it, within [−0.5, 0.1] of the height).
Variants of one object (``amphora_a``, ``amphora_b``; ``house_01``, ``house_02``) share a split.
"""

from __future__ import annotations

import glob
import os
import re
import struct
import zipfile
from collections import defaultdict

import numpy as np
import trimesh

from ..dataset import DatasetError, ShapeDataset
from .meshes import MeshSource, build_dataset, search_roots, up_rotation

ZA_ENV = "ZEROAD_ROOT"
ZA_ARCHIVE = os.path.join("usr", "share", "games", "0ad", "mods", "public", "public.zip")
ZA_DEFAULT = "/" + ZA_ARCHIVE
ZA_HELP = ("apt-get download 0ad-data && dpkg -x 0ad-data_*.deb DIR, then pass --root DIR (the archive "
           f"DIR/{ZA_ARCHIVE} is read in place; or set {ZA_ENV}=DIR)")
MESH_DIR = "art/meshes/"

# parts of buildings, attachments and effects: not standalone objects
_PART = re.compile(
    r"(decal|_props?(_|$)|propsa|prop_|_decor|_nature|shield|painting|_roof|scaffold|foundation|rubble|"
    r"_tiles?(_|$)|tile_|_water|_sail|cloth|pieces|_door|arrows|weapon|pivot|construction|_flag|banner|"
    r"_garrison|_smoke|_fire|_ropes?(_|$)|_wall(_|$)|_stairs?|_sheath|quiver|_arm(_|$)|^arm_|projectile|"
    r"_trim|_hay|_fence|_dirt|_ground|_lights?(_|$)|_base(_|$)|_legs?(_|$)|_wheels?(_|$)|_head(_|$)|"
    r"_oars?(_|$)|_mast(_|$))")
_PROP_PARTS = {"helmet", "shield", "weapons", "armor", "heads", "quivers", "horse", "elephant", "standard",
               "structural", "special", "campaigns"}
_SKELETAL_SKIP = re.compile(r"(target_marker|bird_circle|fish_shoal|whale_fin)")
_VEHICLE = re.compile(r"(cart|wagon|chariot|ram|siege|ship|boat|trireme|bireme|quinquereme|penteconter|"
                      r"pentekonter|longship|merchant|catapult|ballista|lithobolos|oxybeles|polybolos|"
                      r"tower_siege|_warship|fishing)")
_TREE_PART = re.compile(r"_(trunk|leaves|branches)$")


def read_pmd(data: bytes, where: str) -> tuple[np.ndarray, np.ndarray]:
    """A ``PSMD`` mesh file's bytes → ``(vertices (V, 3) float64, faces (F, 3) int64)`` in the
    modelled (unmirrored) frame, +Y up.  ``DatasetError`` naming ``where`` for anything else."""
    if data[:4] != b"PSMD":
        raise DatasetError(f"{where}: not a 0 A.D. PMD mesh (no PSMD header)")
    try:
        version, = struct.unpack_from("<I", data, 4)
        if version not in (3, 4):
            raise DatasetError(f"{where}: PMD version {version}, expected 3 or 4")
        o = 12
        nv, = struct.unpack_from("<I", data, o)
        o += 4
        n_uv = 1
        if version >= 4:
            n_uv, = struct.unpack_from("<I", data, o)
            o += 4
        stride = 24 + 8 * n_uv + 20  # position, normal, UV sets, 4 bone indices + 4 weights
        raw = np.frombuffer(data, np.uint8, nv * stride, o).reshape(nv, stride)
        pos = raw[:, :12].copy().view("<f4").reshape(nv, 3).astype(np.float64)
        o += nv * stride
        nf, = struct.unpack_from("<I", data, o)
        faces = np.frombuffer(data, "<u2", nf * 3, o + 4).reshape(nf, 3).astype(np.int64)
    except DatasetError:
        raise
    except (struct.error, ValueError) as e:
        raise DatasetError(f"{where}: truncated or malformed PMD mesh ({e})") from None
    if len(faces) and faces.max() >= nv:
        raise DatasetError(f"{where}: a face names vertex {faces.max()} of {nv}")
    pos[:, 0] *= -1.0  # the engine's mirror undone: the modelled shape, triangles wound outward
    return pos, faces


def category_of(rel: str) -> str | None:
    """``structural/brit_house_01`` → its category, or None for a part or a non-object."""
    parts = rel.split("/")
    top, name = parts[0], parts[-1]
    if top in ("test", "temp"):
        return None
    if top == "skeletal":
        if _SKELETAL_SKIP.search(name):
            return None
        if re.match(r"[mf]_", name) or re.search(r"(trader|soldier|alexander|leonidas)", name):
            return "vehicle" if "cart" in name else "person"
        return "animal"
    if _PART.search(name):
        return None
    if top == "structural":
        return "vehicle" if _VEHICLE.search(name) else "building"
    if top == "gaia":
        if re.search(r"(rock|stone|geo_|boulder|cliff|ore|metal|mine|gold|silver)", name):
            return "rock"
        return "mushroom" if re.search(r"mushroom|fung", rel) else "plant"
    if top == "props":
        if len(parts) > 2 and parts[1] in _PROP_PARTS:
            return None
        return "vehicle" if _VEHICLE.search(name) else "prop"
    return None


def variant_group(rel: str) -> str:
    """Variants of one object share a split: ``props/amphora_b`` and ``props/amphora_a`` →
    ``0ad:props/amphora``; ``structural/brit_house_02`` → ``0ad:structural/brit_house``."""
    g = rel
    for _ in range(2):
        g = re.sub(r"(_\d+|_[a-z]|\d+)$", "", g) or g
    return "0ad:" + g


class _Archive:
    """The ``art/meshes`` files of an unpacked folder or of the package's zip archive."""

    def __init__(self, root: str):
        self.zip = None
        cands = [root, os.path.join(root, ZA_ARCHIVE), os.path.join(root, "public.zip")]
        for c in cands:
            if os.path.isfile(c) and zipfile.is_zipfile(c):
                self.zip, self.where = zipfile.ZipFile(c), c
                self.files = sorted(n[len(MESH_DIR):] for n in self.zip.namelist()
                                    if n.startswith(MESH_DIR) and n.endswith(".pmd"))
                return
        mesh_dir = os.path.join(root, *MESH_DIR.strip("/").split("/"))
        if not os.path.isdir(mesh_dir):
            raise DatasetError(f"{root}: neither an unpacked 0 A.D. folder (art/meshes) nor the package's "
                               f"archive ({ZA_ARCHIVE}). To get it: {ZA_HELP}")
        self.where = mesh_dir
        self.files = sorted(os.path.relpath(p, mesh_dir).replace(os.sep, "/")
                            for p in glob.glob(os.path.join(mesh_dir, "**", "*.pmd"), recursive=True))

    def path(self, rel: str) -> str:
        return f"{self.where}:{MESH_DIR}{rel}" if self.zip else os.path.join(self.where, rel)

    def read(self, rel: str) -> bytes:
        if self.zip:
            return self.zip.read(MESH_DIR + rel)
        with open(os.path.join(self.where, rel), "rb") as f:
            return f.read()


def _stands_on_ground(mesh: trimesh.Trimesh, category: str) -> str | None:
    """Why a +Y-up mesh does not stand on y = 0, or None."""
    lo, h = float(mesh.bounds[0, 1]), float(mesh.extents[1])
    if category in ("building", "vehicle"):
        ok = -0.5 * h <= lo <= 0.1 * h
    else:
        ok = abs(lo) <= 0.1 * h + 0.02
    return None if ok else f"its lowest point y = {lo:.2f} is off the ground for a {category} {h:.2f} tall"


def zeroad_sources(root, min_faces: int = 40, min_flat: float = 0.05) -> list[MeshSource]:
    """The ``MeshSource`` of every standalone object under ``root`` (see the module docstring)."""
    roots = search_roots(root, ZA_ENV, [ZA_DEFAULT])
    sources = []
    for r in roots:
        if not os.path.exists(r):
            raise DatasetError(f"{r}: no such file or folder. To get 0 A.D.'s models: {ZA_HELP}")
        arch = _Archive(r)
        groups: dict[str, list[str]] = defaultdict(list)
        for f in arch.files:
            rel = f.replace(".dae.cached.pmd", "").replace(".pmd", "")
            if rel.endswith("_dead") and _TREE_PART.search(rel[:-5]):
                continue  # the dead variants of a tree's parts
            key = _TREE_PART.sub("", rel) if rel.startswith("gaia/") else rel
            groups[key].append(f)
        for key in sorted(groups):
            cat = category_of(key)
            if cat is None:
                continue
            files = groups[key]

            def load(files=files, cat=cat, arch=arch):
                chunks = [read_pmd(arch.read(f), arch.path(f)) for f in files]
                chunks = [(v, fc) for v, fc in chunks if len(fc)]
                if sum(len(fc) for _, fc in chunks) < min_faces:
                    raise DatasetError(f"fewer than {min_faces} triangles")
                offs = np.cumsum([0] + [len(v) for v, _ in chunks[:-1]])
                mesh = trimesh.Trimesh(np.concatenate([v for v, _ in chunks]),
                                       np.concatenate([fc + o for (_, fc), o in zip(chunks, offs)]), process=True)
                if len(mesh.faces) < min_faces:
                    raise DatasetError(f"{len(mesh.faces)} triangles after merging (< {min_faces})")
                ext = mesh.extents
                if ext.min() < min_flat * ext.max():
                    raise DatasetError(f"flat (extents {np.round(ext, 3).tolist()})")
                why = _stands_on_ground(mesh, cat)
                if why:
                    raise DatasetError(why)
                return mesh

            sources.append(MeshSource(name="0ad/" + key, category=cat, path=arch.path(files[0]), load=load,
                                      up_rotation=up_rotation("+y"), group=variant_group(key)))
    if not sources:
        raise DatasetError(f"no 0 A.D. object meshes under {', '.join(roots)}")
    return sources


def load_zeroad(root=None, min_faces: int = 40, min_flat: float = 0.05, **kw) -> ShapeDataset:
    """0 A.D.'s standalone objects as a ``ShapeDataset`` (+Z up).  ``root``: the folder the
    package was unpacked into (``dpkg -x``), its ``public.zip``, or a folder holding an unpacked
    ``art/meshes``; a list or an ``os.pathsep``-joined string.  Default ``$ZEROAD_ROOT``, then the
    installed game.  Skipped meshes (parts that passed the name filter, flat or floating ones) are
    listed in the build report with the reason."""
    kw.setdefault("dedupe", True)
    return build_dataset(zeroad_sources(root, min_faces, min_flat), "zeroad", **kw)
