"""KiCad's 3D models of electronic parts (Debian ``kicad-packages3d``): chip packages, connectors,
capacitors, resistors, inductors, switches, relays, crystals, displays, mounting hardware; 6,227
parts in 90 libraries, of which ``per_library`` (default 10, a name-hashed choice) are kept from
each library, so that a long series (pin headers 1x01 to 2x40) does not fill the collection.
+Z up, as stored.

Each part comes as STEP and as VRML 2.0 (``.wrl``, the KiCad StepUp export).  ``read_wrl`` reads
the VRML: every ``IndexedFaceSet``'s ``point`` and ``coordIndex`` lists (polygons as fans),
merged; materials are skipped.  The few files with ``Transform`` nodes (about 1 in 70, written by
other exporters) are left out with that reason rather than read half right.  (The STEP files would
need an OpenCASCADE tessellator such as ``cascadio``; the VRML holds the same tessellated shape.)

Axes, as checked on the data (2026-12-20): the board is the XY plane at z = 0 and a part stands on
it, +Z up (``Package_DIP/DIP-10_W10.16mm``'s body sits on z = 0 with its pins going down through
the board); see ``assets/montage_kicad.png``.  The category is the library's family
(``Package_DIP`` → ``Package``); a library is one split group.  The rest must have ``min_faces``
triangles and not be flat (smallest over largest extent at least ``min_flat``).  Parts made to be
mounted under the board (``Reverse`` in the name) are left out: their up is the board's, not theirs.
"""

from __future__ import annotations

import glob
import os
import re
import zlib

import numpy as np

from ..dataset import DatasetError, ShapeDataset
from .meshes import MeshSource, build_dataset, search_roots, solid_mesh

KI_ENV = "KICAD_3DMODELS"
KI_DIR = os.path.join("usr", "share", "kicad", "3dmodels")
KI_DEFAULT = "/"
KI_HELP = ("apt-get download kicad-packages3d && dpkg -x kicad-packages3d_*.deb DIR (or, for the VRML only: "
           "dpkg --fsys-tarfile kicad-packages3d_*.deb | tar x -C DIR --wildcards '*.wrl'), then pass --root DIR "
           f"(the libraries DIR/{KI_DIR}/*.3dshapes are read in place; or set {KI_ENV}=DIR)")

_COORD_INDEX = re.compile(r"coordIndex\s*\[([^\]]*)\]")
_POINT = re.compile(r"point\s*\[([^\]]*)\]")
_REVERSE = re.compile(r"reverse", re.I)  # mounted upside down, under the board


def read_wrl(text: str, where: str) -> tuple[np.ndarray, np.ndarray]:
    """A KiCad VRML 2.0 file's text → ``(vertices (V, 3) float64, faces (F, 3) int64)``, every
    ``IndexedFaceSet`` merged, in the file's frame (+Z up).  ``DatasetError`` naming ``where`` for
    anything it cannot read right (no VRML header, ``Transform`` nodes, malformed lists)."""
    if not text.startswith("#VRML V2.0"):
        raise DatasetError(f"{where}: not a VRML 2.0 file")
    if re.search(r"\bTransform\b", text):
        raise DatasetError(f"{where}: has Transform nodes (not read)")
    verts, faces, off = [], [], 0
    for k, block in enumerate(re.split(r"\bIndexedFaceSet\b", text)[1:]):
        ci, pt = _COORD_INDEX.search(block), _POINT.search(block)
        if not ci or not pt:
            raise DatasetError(f"{where}: IndexedFaceSet {k} lacks its coordIndex or point list")
        try:
            p = np.asarray(pt.group(1).replace(",", " ").split(), np.float64)
            idx = np.asarray(ci.group(1).replace(",", " ").split(), np.int64)
        except ValueError as e:
            raise DatasetError(f"{where}: IndexedFaceSet {k}: malformed list ({e})") from None
        if len(p) % 3:
            raise DatasetError(f"{where}: IndexedFaceSet {k}: {len(p)} point coordinates, not a multiple of 3")
        p = p.reshape(-1, 3)
        if len(idx) == 0:
            continue
        if idx[-1] != -1:
            idx = np.append(idx, -1)
        ends = np.flatnonzero(idx == -1)
        starts = np.concatenate([[0], ends[:-1] + 1])
        lens = ends - starts
        tri = []
        if np.all(lens == 3):
            tri.append(idx[np.stack([starts, starts + 1, starts + 2], 1)])
        else:
            for s, n in zip(starts, lens):
                poly = idx[s:s + n]
                for j in range(1, n - 1):
                    tri.append(poly[[0, j, j + 1]][None])
        if not tri:
            continue
        t = np.concatenate(tri)
        if t.min() < 0 or t.max() >= len(p):
            raise DatasetError(f"{where}: IndexedFaceSet {k} names vertex {t.max()} of {len(p)}")
        verts.append(p)
        faces.append(t + off)
        off += len(p)
    if not faces:
        raise DatasetError(f"{where}: no IndexedFaceSet with faces")
    return np.concatenate(verts), np.concatenate(faces)


def family_of(library: str) -> str:
    """``Package_DIP.3dshapes`` → ``Package``; ``LED_THT`` → ``LED``."""
    return re.sub(r"\.3dshapes$", "", library).split("_", 1)[0]


def _models_dir(root: str) -> str:
    for d in (os.path.join(root, KI_DIR), root):
        if glob.glob(os.path.join(d, "*.3dshapes")):
            return d
    raise DatasetError(f"{root}: no KiCad libraries (*.3dshapes) here or under {KI_DIR}. To get them: {KI_HELP}")


def kicad_sources(root=None, per_library: int | None = 10, min_faces: int = 20,
                  min_flat: float = 0.05) -> list[MeshSource]:
    """The ``MeshSource`` of ``per_library`` parts of every library (all when None)."""
    roots = search_roots(root, KI_ENV, [KI_DEFAULT])
    sources = []
    for r in roots:
        if not os.path.exists(r):
            raise DatasetError(f"{r}: no such file or folder. To get KiCad's 3D models: {KI_HELP}")
        d = _models_dir(r)
        for lib_dir in sorted(glob.glob(os.path.join(d, "*.3dshapes"))):
            lib = os.path.basename(lib_dir)[: -len(".3dshapes")]
            files = [f for f in sorted(glob.glob(os.path.join(lib_dir, "*.wrl")))
                     if not _REVERSE.search(os.path.basename(f))]
            if per_library is not None:
                files = sorted(files, key=lambda f: (zlib.crc32(os.path.basename(f).encode()), f))[:per_library]
            for f in sorted(files):

                def load(f=f):
                    with open(f, encoding="utf-8", errors="replace") as fh:
                        v, fc = read_wrl(fh.read(), f)
                    return solid_mesh(v, fc, min_faces, min_flat)

                part = os.path.splitext(os.path.basename(f))[0]
                sources.append(MeshSource(name=f"kicad/{lib}/{part}", category=family_of(lib), path=f, load=load,
                                          up_rotation=None, group=f"kicad:{lib}"))
    if not sources:
        raise DatasetError(f"no KiCad VRML models under {', '.join(roots)}")
    return sources


def load_kicad(root=None, per_library: int | None = 10, min_faces: int = 20, min_flat: float = 0.05,
               **kw) -> ShapeDataset:
    """KiCad's parts as a ``ShapeDataset`` (+Z up): ``per_library`` of each library.  ``root``: the
    folder the package was unpacked into, or the ``3dmodels`` folder; a list or an
    ``os.pathsep``-joined string.  Default ``$KICAD_3DMODELS``, then the installed libraries.  Exact
    geometric repeats are left out."""
    kw.setdefault("dedupe", True)
    return build_dataset(kicad_sources(root, per_library, min_faces, min_flat), "kicad", **kw)
