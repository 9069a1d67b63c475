"""Warzone 2100's models (Debian ``warzone2100-data``): the buildings and defences of a real-time
strategy game, the map features (ruined buildings, wrecks, cars, trees, boulders) and the vehicle
and cyborg bodies; about 200 objects.  +Y up, turned +Z up.

The package ships two archives (zip files), ``usr/share/games/warzone2100/base.wz`` and ``mp.wz``,
that hold the engine's text meshes (``.pie``, versions 2 and 3).  ``read_pie`` reads them: every
``LEVEL``'s ``POINTS`` and ``POLYGONS`` (polygons as fans), merged into one mesh; normals,
connectors, texture coordinates and animation are skipped.  Where both archives hold a path, the
multiplayer one (``mp.wz``) wins, as in the game.

Axes, as checked on the data (2026-12-20): the ground is the XZ plane at y = 0 and +Y is up
(``structs/blbrbcr1``'s walls stand from y = 0 to 38; the bodies sit on their propulsion, the
trees' trunks start at y = 0); see ``assets/montage_warzone.png``.

Selection: the folders ``structs``, ``features`` and ``components/bodies``; left out by name are
building modules and uplink parts (attachments, not objects), placeholders (``dummy``, ``znull``),
animation frames and fire effects, and the cyborgs' running, jumping and landing frames.  The rest
must have ``min_faces`` triangles and not be flat (smallest over largest extent at least
``min_flat``).  The faction variants of a building (``blhq``, ``blhq_col``, ``blhq_nex``) share a
split; exact geometric repeats are left out.
"""

from __future__ import annotations

import os
import re
import zipfile

import numpy as np

from ..dataset import DatasetError, ShapeDataset
from .meshes import MeshSource, build_dataset, search_roots, solid_mesh, up_rotation

WZ_ENV = "WARZONE2100_ROOT"
WZ_DIR = os.path.join("usr", "share", "games", "warzone2100")
WZ_DEFAULT = "/"
WZ_ARCHIVES = ("base.wz", "mp.wz")  # later archives override earlier ones, as in the game
WZ_HELP = ("apt-get download warzone2100-data && dpkg -x warzone2100-data_*.deb DIR, then pass --root DIR "
           f"(the archives DIR/{WZ_DIR}/base.wz and mp.wz are read in place; or set {WZ_ENV}=DIR)")
WZ_FOLDERS = ("structs/", "features/", "components/bodies/")

_SKIP = re.compile(r"(^dummy|^znull|anim|module|^miup|flam|fire|^cybd.*(run|jmp|lnd|air)|^cybdp(?!std)|"
                   r"^scbd_run|_run$)")
_PLANT = re.compile(r"(tree|bush)")
_WRECK = re.compile(r"(wrek|wreck)")
_CAR = re.compile(r"(jeep|car|pickup|tanker|camper|chevy|bus|truck|van|tractor)")


def read_pie(text: str, where: str) -> tuple[np.ndarray, np.ndarray]:
    """A PIE mesh's text → ``(vertices (V, 3) float64, faces (F, 3) int64)``, every level merged,
    in the file's frame (+Y up).  ``DatasetError`` naming ``where`` for anything malformed."""
    lines = text.splitlines()
    if not lines or not lines[0].startswith("PIE"):
        raise DatasetError(f"{where}: not a PIE mesh (no PIE header)")
    verts, faces, pts = [], [], None
    n_off = 0
    i = 1
    try:
        while i < len(lines):
            tok = lines[i].split()
            i += 1
            if not tok:
                continue
            if tok[0] == "POINTS":
                n = int(tok[1])
                rows = [lines[i + k].split()[:3] for k in range(n)]
                pts = np.asarray(rows, np.float64).reshape(n, 3)
                i += n
            elif tok[0] == "POLYGONS":
                if pts is None:
                    raise DatasetError(f"{where}: POLYGONS before POINTS (line {i})")
                n = int(tok[1])
                for k in range(n):
                    t = lines[i + k].split()
                    nv = int(t[1])
                    idx = [int(x) for x in t[2:2 + nv]]
                    if len(idx) < nv:
                        raise ValueError(f"polygon line {i + k + 1} shorter than its {nv} vertices")
                    if min(idx) < 0 or max(idx) >= len(pts):
                        raise DatasetError(f"{where}: line {i + k + 1} names vertex {max(idx)} of {len(pts)}")
                    for j in range(1, nv - 1):
                        faces.append((idx[0] + n_off, idx[j] + n_off, idx[j + 1] + n_off))
                i += n
                verts.append(pts)
                n_off += len(pts)
                pts = None
    except DatasetError:
        raise
    except (ValueError, IndexError) as e:
        raise DatasetError(f"{where}: truncated or malformed PIE mesh ({e})") from None
    if not faces:
        raise DatasetError(f"{where}: PIE mesh has no polygons")
    return np.concatenate(verts), np.asarray(faces, np.int64)


def category_of(rel: str) -> str | None:
    """``structs/blhq`` → its category, or None for a part, placeholder or animation frame."""
    folder, name = rel.rsplit("/", 1)
    if _SKIP.search(name):
        return None
    if folder == "structs":
        return "structure"
    if folder == "features":
        if _PLANT.search(name):
            return "plant"
        if name.startswith("mibould"):
            return "rock"
        if _WRECK.search(name):
            return "wreck"
        if _CAR.search(name):
            return "vehicle"
        return "building"
    if folder == "components/bodies":
        return "person" if re.match(r"(cybd|scbd|exbloke)", name) else "vehicle"
    return None


def variant_group(rel: str) -> str:
    """The faction variants of one model share a split: ``structs/blhq_nex`` → ``wz2100:structs/blhq``."""
    return "wz2100:" + re.sub(r"_(col|nex)$", "", rel)


def _archives(root: str) -> list[str]:
    if os.path.isfile(root):
        if not zipfile.is_zipfile(root):
            raise DatasetError(f"{root}: not a Warzone 2100 archive (.wz, a zip file)")
        return [root]
    for d in (os.path.join(root, WZ_DIR), root):
        found = [os.path.join(d, a) for a in WZ_ARCHIVES if os.path.isfile(os.path.join(d, a))]
        if found:
            return found
    raise DatasetError(f"{root}: no Warzone 2100 archives (base.wz, mp.wz) here or under {WZ_DIR}. "
                       f"To get them: {WZ_HELP}")


def warzone_sources(root=None, min_faces: int = 12, min_flat: float = 0.05) -> list[MeshSource]:
    """The ``MeshSource`` of every standalone object (see the module docstring)."""
    roots = search_roots(root, WZ_ENV, [WZ_DEFAULT])
    entries: dict[str, tuple[str, str]] = {}  # rel (no extension) -> (archive, member)
    for r in roots:
        if not os.path.exists(r):
            raise DatasetError(f"{r}: no such file or folder. To get Warzone 2100's models: {WZ_HELP}")
        for arch in _archives(r):
            with zipfile.ZipFile(arch) as z:
                for m in z.namelist():
                    if m.lower().endswith(".pie") and m.startswith(WZ_FOLDERS):
                        entries[m[:-4].lower()] = (arch, m)
    sources = []
    for rel in sorted(entries):
        cat = category_of(rel)
        if cat is None:
            continue
        arch, member = entries[rel]

        def load(arch=arch, member=member):
            where = f"{arch}:{member}"
            with zipfile.ZipFile(arch) as z:
                text = z.read(member).decode("latin-1")
            v, f = read_pie(text, where)
            return solid_mesh(v, f, min_faces, min_flat)

        sources.append(MeshSource(name="wz2100/" + rel, category=cat, path=f"{arch}:{member}", load=load,
                                  up_rotation=up_rotation("+y"), group=variant_group(rel)))
    if not sources:
        raise DatasetError(f"no Warzone 2100 object meshes under {', '.join(roots)}")
    return sources


def load_warzone(root=None, min_faces: int = 12, min_flat: float = 0.05, **kw) -> ShapeDataset:
    """Warzone 2100's standalone objects as a ``ShapeDataset`` (+Z up).  ``root``: the folder the
    package was unpacked into (``dpkg -x``), the folder holding ``base.wz``/``mp.wz``, or one
    archive; a list or an ``os.pathsep``-joined string.  Default ``$WARZONE2100_ROOT``, then the
    installed game.  Exact geometric repeats (a faction variant with only new textures) are left out."""
    kw.setdefault("dedupe", True)
    return build_dataset(warzone_sources(root, min_faces, min_flat), "warzone", **kw)
