"""Mesh collections, common part: reading a mesh, checking it, turning it +Z up, and building a
``ShapeDataset`` from a list of meshes; the folder-of-meshes loader.

Every mesh loader lists the meshes of a collection as ``MeshSource`` records (name, category,
how to read the mesh, the rotation that makes it +Z up) and hands them to ``build_dataset``, which
reads each mesh, checks it, turns it +Z up, samples ``scans_per_mesh`` clouds of the ``scan`` type
with ``scans.make_cloud`` and a per-mesh random generator (``seed`` and the crc32 of the name), and
splits by name.  Bad meshes (unreadable, no area, NaN) are skipped with a warning naming the file
and counted in the summary; an empty result raises ``DatasetError``.

``up_rotation`` gives the rotation for a declared up axis, ``read_off`` reads OFF (ModelNet's
malformed headers too), ``load_mesh`` reads any mesh file or bytes, ``val_from_train`` carves a
validation split out of a collection's official train split by name.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import os
import re
import sys
import time
import warnings
import zlib
from collections import Counter
from typing import Callable, Iterable, Sequence

import numpy as np
import trimesh

from .. import scans
from ..ac3d import load_ac3d
from ..dataset import SPLITS, DatasetError, ShapeDataset, split_by_name

class SkippedMeshWarning(UserWarning):
    """A mesh of a collection could not be used and was left out."""


MESH_EXTENSIONS = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")

# ----------------------------------------------------------------------------- axes


def _rx(deg):
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]], np.float64)


def _ry(deg):
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]], np.float64)


_UP = {
    "+z": np.eye(3), "-z": _rx(180), "+y": _rx(90), "-y": _rx(-90), "+x": _ry(-90), "-x": _ry(90),
}


def up_rotation(axis: str) -> np.ndarray:
    """The proper rotation (det +1) that takes the declared up ``axis`` (+x, -x, +y, -y, +z, -z)
    to +Z.  ``+y`` is the rotation by +90 degrees about X: (x, y, z) -> (x, -z, y)."""
    key = str(axis).strip().lower()
    if key in ("x", "y", "z"):
        key = "+" + key
    if key not in _UP:
        raise DatasetError(f"unknown up axis {axis!r}; expected one of {sorted(_UP)}")
    R = _UP[key].copy()
    R[np.abs(R) < 1e-12] = 0.0
    return R


# ----------------------------------------------------------------------------- reading meshes


def read_off(source, where: str | None = None) -> trimesh.Trimesh:
    """Read an OFF file (path or bytes), including ModelNet's malformed headers where the counts
    follow ``OFF`` on the same line (``OFF123 456 0``).  Colours after the vertex coordinates or the
    face indices are ignored; polygons are triangulated as fans."""
    if isinstance(source, (bytes, bytearray)):
        data, where = bytes(source), where or "<bytes>"
    else:
        where = where or os.fspath(source)
        with open(source, "rb") as f:
            data = f.read()
    text = data.decode("latin-1")
    lines = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if line:
            lines.append(line)
    if not lines:
        raise DatasetError(f"{where}: empty OFF file")
    head = lines[0]
    m = re.match(r"^(ST)?(C)?(N)?(4)?OFF(.*)$", head)
    if not m:
        raise DatasetError(f"{where}: not an OFF file (header {head[:40]!r})")
    rest = m.group(5).split()
    pos = 1
    if len(rest) < 2:  # counts on the next line
        if pos >= len(lines):
            raise DatasetError(f"{where}: OFF header without counts")
        rest = lines[pos].split()
        pos += 1
    try:
        nv, nf = int(rest[0]), int(rest[1])
    except (ValueError, IndexError) as e:
        raise DatasetError(f"{where}: bad OFF counts {rest!r}") from e
    if nv <= 0 or nf <= 0:
        raise DatasetError(f"{where}: OFF file with {nv} vertices and {nf} faces")
    if pos + nv + nf > len(lines):
        raise DatasetError(f"{where}: OFF file is truncated ({len(lines) - pos} data lines, "
                           f"{nv}+{nf} expected)")
    try:
        vrows = [ln.split()[:3] for ln in lines[pos:pos + nv]]
        verts = np.asarray(vrows, np.float64)
        if verts.shape != (nv, 3):
            raise ValueError("vertex lines need 3 coordinates")
        frows = [ln.split() for ln in lines[pos + nv:pos + nv + nf]]
        tris = []
        lens = {len(r) for r in frows}
        if len(lens) == 1:
            arr = np.asarray(frows, np.float64).astype(np.int64)
            k = arr[:, 0]
            if np.all(k == k[0]) and k[0] >= 3 and arr.shape[1] >= k[0] + 1:
                k0 = int(k[0])
                idx = arr[:, 1:k0 + 1]
                for j in range(1, k0 - 1):
                    tris.append(idx[:, [0, j, j + 1]])
                frows = []
        for r in frows:
            k = int(r[0])
            idx = [int(x) for x in r[1:k + 1]]
            if len(idx) < k:
                raise ValueError("face line shorter than its count")
            for j in range(1, k - 1):
                tris.append(np.array([[idx[0], idx[j], idx[j + 1]]], np.int64))
    except ValueError as e:
        raise DatasetError(f"{where}: malformed OFF data ({e})") from e
    if not tris:
        raise DatasetError(f"{where}: OFF file has no polygons")
    faces = np.concatenate(tris)
    if faces.min() < 0 or faces.max() >= nv:
        raise DatasetError(f"{where}: face index out of range of {nv} vertices")
    return trimesh.Trimesh(verts, faces, process=False)


def _as_mesh(obj, where: str) -> trimesh.Trimesh:
    if isinstance(obj, trimesh.Scene):
        geoms = [g for g in obj.dump() if isinstance(g, trimesh.Trimesh)] if obj.geometry else []
        if not geoms:
            raise DatasetError(f"{where}: no triangle geometry")
        obj = trimesh.util.concatenate(geoms)
    if not isinstance(obj, trimesh.Trimesh):
        raise DatasetError(f"{where}: not a triangle mesh ({type(obj).__name__})")
    return obj


def load_mesh(source, file_type: str | None = None, where: str | None = None) -> trimesh.Trimesh:
    """Read one mesh file (path, or bytes with ``file_type``) as a single ``Trimesh``.

    OFF goes through ``read_off``, AC3D through ``ac3d.load_ac3d``, the rest through trimesh
    (materials skipped, scenes flattened with their transforms)."""
    if isinstance(source, (bytes, bytearray)):
        if not file_type:
            raise DatasetError("load_mesh from bytes needs a file_type")
        where = where or f"<{file_type} bytes>"
    else:
        where = where or os.fspath(source)
        file_type = file_type or os.path.splitext(os.fspath(source))[1].lstrip(".")
    file_type = file_type.lower().lstrip(".")
    try:
        if file_type == "off":
            return read_off(source, where)
        if file_type == "ac":
            return load_ac3d(source)
        kwargs = {"skip_materials": True} if file_type == "obj" else {}
        if isinstance(source, (bytes, bytearray)):
            obj = trimesh.load(io.BytesIO(bytes(source)), file_type=file_type, process=False, **kwargs)
        else:
            obj = trimesh.load(os.fspath(source), file_type=file_type, process=False, **kwargs)
        return _as_mesh(obj, where)
    except DatasetError:
        raise
    except Exception as e:  # noqa: BLE001 - any parser failure is a bad file
        raise DatasetError(f"{where}: cannot read mesh ({type(e).__name__}: {e})") from e


def check_mesh(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Raise ``DatasetError`` for a mesh with no faces, non-finite vertices or no area."""
    if len(mesh.faces) == 0 or len(mesh.vertices) == 0:
        raise DatasetError("mesh has no faces")
    if not np.isfinite(mesh.vertices).all():
        raise DatasetError("mesh has NaN or infinite vertices")
    if not float(mesh.area) > 0:
        raise DatasetError("mesh has no area")
    return mesh


def solid_mesh(vertices, faces, min_faces: int, min_flat: float) -> trimesh.Trimesh:
    """A processed mesh of ``vertices`` and ``faces``; ``DatasetError`` when it has fewer than
    ``min_faces`` triangles or is flat (its smallest extent under ``min_flat`` of its largest)."""
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    if len(mesh.faces) < min_faces:
        raise DatasetError(f"{len(mesh.faces)} triangles (< {min_faces})")
    ext = mesh.extents
    if ext.min() < min_flat * ext.max():
        raise DatasetError(f"flat (extents {np.round(ext, 2).tolist()})")
    return mesh


def _rotated(mesh: trimesh.Trimesh, R: np.ndarray | None) -> trimesh.Trimesh:
    if R is None or np.allclose(R, np.eye(3)):
        return mesh
    return trimesh.Trimesh(mesh.vertices @ np.asarray(R, np.float64).T, mesh.faces, process=False)


# ----------------------------------------------------------------------------- building


@dataclasses.dataclass
class MeshSource:
    """One mesh of a collection, before it is read."""

    name: str  # unique shape name (the split and the random generator depend on it)
    category: str
    path: str  # for messages
    load: Callable[[], trimesh.Trimesh]
    up_rotation: np.ndarray | None = None  # applied after ``load``: makes the mesh +Z up
    group: str | None = None  # split group (e.g. variants of one aircraft); default: name
    split: int | None = None  # a fixed split (0/1/2) when the collection has one


@dataclasses.dataclass
class BuildReport:
    source: str = ""
    n_listed: int = 0
    n_meshes: int = 0
    n_clouds: int = 0
    seconds: float = 0.0
    skipped: list = dataclasses.field(default_factory=list)  # (path, reason)
    duplicates: list = dataclasses.field(default_factory=list)  # (path, duplicate of)
    per_category: Counter = dataclasses.field(default_factory=Counter)  # clouds per category

    def format(self) -> str:
        lines = [f"{self.source}: {self.n_clouds} clouds from {self.n_meshes} meshes "
                 f"({self.n_listed} listed) in {self.seconds:.1f} s"]
        if self.per_category:
            lines.append("  per category: " + ", ".join(f"{c}={k}" for c, k in sorted(self.per_category.items())))
        if self.duplicates:
            lines.append(f"  {len(self.duplicates)} duplicate mesh(es) left out")
        if self.skipped:
            lines.append(f"  {len(self.skipped)} mesh(es) skipped:")
            for p, r in self.skipped[:50]:
                lines.append(f"    {p}: {r}")
            if len(self.skipped) > 50:
                lines.append(f"    ... and {len(self.skipped) - 50} more")
        return "\n".join(lines)


def log_stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def mesh_rng(seed: int, name: str) -> np.random.Generator:
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(name.encode("utf-8"))])


def filter_sources(sources, categories, max_shapes):
    """The sources of the given categories (all when None), at most ``max_shapes`` of them (a
    name-hashed subset), sorted by (category, name)."""
    sources = list(sources)
    if categories:
        want = {c.strip().lower() for c in categories}
        sources = [s for s in sources if s.category.lower() in want]
    if max_shapes is not None and len(sources) > max_shapes:
        # a deterministic, name-hashed subset (independent of listing order)
        sources = sorted(sources, key=lambda s: (zlib.crc32(s.name.encode()), s.name))[:max_shapes]
    return sorted(sources, key=lambda s: (s.category, s.name))


def _geometry_signature(mesh: trimesh.Trimesh):
    ext = np.ptp(mesh.vertices, axis=0)
    return (len(mesh.vertices), len(mesh.faces), tuple(np.round(ext / max(ext.max(), 1e-12), 3)))


def val_from_train(names_cats, val_fraction):
    """Names (per category) of the train part that go to validation: the first ``val_fraction`` by
    crc32 order, at least one when a category has 3 or more train shapes."""
    val = set()
    by_cat: dict[str, list[str]] = {}
    for n, c in names_cats:
        by_cat.setdefault(c, []).append(n)
    for c, ns in by_cat.items():
        uniq = sorted(set(ns), key=lambda s: (zlib.crc32(s.encode()), s))
        k = int(round(val_fraction * len(uniq)))
        if len(uniq) >= 3:
            k = max(k, 1)
        val.update(uniq[:k])
    return val


def build_dataset(sources: Iterable[MeshSource], source: str, scan: str = "complete", n_points: int = 2048,
                  seed: int = 0, scans_per_mesh: int = 1, max_shapes: int | None = None,
                  categories: Sequence[str] | None = None, progress: bool = True,
                  report: BuildReport | None = None, dedupe: bool = False, val_fraction: float = 0.1,
                  **scan_params) -> ShapeDataset:
    """Read, check, orient and sample every ``MeshSource``; see the module docstring.

    Splits: sources with a fixed ``split`` keep it (a train split gives ``val_fraction`` of its
    names to validation); the others are split 80/10/10 by ``split_by_name`` on their ``group``.
    ``dedupe``: leave out meshes whose geometry (vertex and face counts, relative extents) repeats
    an earlier one.
    """
    if scan not in scans.SCAN_TYPES:
        raise DatasetError(f"unknown scan type {scan!r}; expected one of {scans.SCAN_TYPES}")
    if scans_per_mesh < 1:
        raise DatasetError("scans_per_mesh must be at least 1")
    if scan == "complete" and scans_per_mesh != 1:
        warnings.warn("complete clouds of one mesh differ only by sampling noise; "
                      f"building {scans_per_mesh} per mesh anyway", stacklevel=2)
    rep = report if report is not None else BuildReport()
    rep.source = source
    t0 = time.time()
    items = filter_sources(sources, categories, max_shapes)
    rep.n_listed = len(items)
    pts_l, up_l, cat_l, name_l, group_l, fixed_l = [], [], [], [], [], []
    seen: dict = {}
    try:
        from tqdm import tqdm
        it = tqdm(items, desc=source, unit="mesh", file=sys.stderr, disable=not progress, dynamic_ncols=True)
    except ImportError:  # pragma: no cover
        it = items
    for src in it:
        try:
            mesh = src.load()
            mesh = check_mesh(_as_mesh(mesh, src.path))
            mesh = _rotated(mesh, src.up_rotation)
            if dedupe:
                sig = (src.category, _geometry_signature(mesh))
                if sig in seen:
                    rep.duplicates.append((src.path, seen[sig]))
                    continue
                seen[sig] = src.path
            rng = mesh_rng(seed, src.name)
            clouds = []
            for _ in range(scans_per_mesh):
                p, u = scans.make_cloud(mesh, scan, n_points, rng, **scan_params)
                if not np.isfinite(p).all():
                    raise DatasetError("cloud holds NaN")
                clouds.append((p, u))
        except DatasetError as e:
            reason = str(e)
            if reason.startswith(src.path):
                reason = reason[len(src.path):].lstrip(": ")
            rep.skipped.append((src.path, reason))
            warnings.warn(f"{src.path}: skipped ({reason})", SkippedMeshWarning, stacklevel=2)
            continue
        except Exception as e:  # noqa: BLE001 - a broken mesh must not end the build
            reason = f"{type(e).__name__}: {e}"
            rep.skipped.append((src.path, reason))
            warnings.warn(f"{src.path}: skipped ({reason})", SkippedMeshWarning, stacklevel=2)
            continue
        rep.n_meshes += 1
        for p, u in clouds:
            pts_l.append(p)
            up_l.append(u)
            cat_l.append(src.category)
            name_l.append(src.name)
            group_l.append(src.group or src.name)
            fixed_l.append(-1 if src.split is None else int(src.split))
    rep.seconds = time.time() - t0
    if not pts_l:
        rep.n_clouds = 0
        if progress and report is None:
            log_stderr(rep.format())
        raise DatasetError(f"{source}: no usable meshes ({rep.n_listed} listed, {len(rep.skipped)} skipped)")
    cat_names = sorted(set(cat_l))
    cat = np.asarray([cat_names.index(c) for c in cat_l], np.int32)
    fixed = np.asarray(fixed_l)
    groups = np.asarray(group_l)
    split = np.zeros(len(pts_l), np.int8)
    free = fixed < 0
    if free.any():
        split[free] = split_by_name(groups[free], cat[free])
    if (~free).any():
        split[~free] = fixed[~free]
        tr = np.flatnonzero(fixed == SPLITS["train"])
        val = val_from_train([(groups[i], cat_l[i]) for i in tr], val_fraction)
        for i in tr:
            if groups[i] in val:
                split[i] = SPLITS["val"]
    ds = ShapeDataset(points=np.stack(pts_l), up=np.stack(up_l), category=cat, category_names=cat_names,
                      name=np.asarray(name_l), source=f"{source}:{scan}", split=split,
                      prerotated=(scan == "single"))
    rep.n_clouds = len(ds)
    rep.per_category = Counter(cat_l)
    if progress and report is None:
        log_stderr(rep.format())
    return ds.validate(source)



def search_roots(root, env: str, defaults: Sequence[str]) -> list[str]:
    if root:
        if isinstance(root, (str, os.PathLike)):
            return [p for p in os.fspath(root).split(os.pathsep) if p]
        return [os.fspath(r) for r in root]
    if os.environ.get(env):
        return [p for p in os.environ[env].split(os.pathsep) if p]
    return [d for d in defaults if os.path.exists(d)] or list(defaults)


# ----------------------------------------------------------------------------- folder


def load_folder(root: str, up: str = "+z", csv_path: str | None = None,
                extensions: Sequence[str] = MESH_EXTENSIONS, **kw) -> ShapeDataset:
    """Any folder of meshes (OBJ/PLY/STL/OFF/GLB/GLTF, recursive) with a declared ``up`` axis.

    ``csv_path``: optional CSV with columns ``file,category`` (files relative to ``root``); only
    those files are used.  Without it the category is the parent folder's name.  Splits are 80/10/10
    by name (the path relative to ``root`` without its extension)."""
    root = os.fspath(root)
    if not os.path.isdir(root):
        raise DatasetError(f"{root}: not a folder")
    R = up_rotation(up)
    exts = tuple(e.lower() if e.startswith(".") else "." + e.lower() for e in extensions)
    entries = []
    if csv_path:
        try:
            with open(csv_path, newline="") as fh:
                rd = csv.DictReader(fh)
                if not rd.fieldnames or not {"file", "category"} <= set(rd.fieldnames):
                    raise DatasetError(f"{csv_path}: needs the columns 'file' and 'category'")
                for row in rd:
                    f = row["file"].strip()
                    if not f:
                        continue
                    entries.append((f if os.path.isabs(f) else os.path.join(root, f), row["category"].strip()))
        except OSError as e:
            raise DatasetError(f"{csv_path}: cannot read ({e})") from e
    else:
        for dp, _, fns in os.walk(root):
            for fn in fns:
                if fn.lower().endswith(exts):
                    p = os.path.join(dp, fn)
                    entries.append((p, os.path.basename(os.path.dirname(p))))
    if not entries:
        raise DatasetError(f"{root}: no mesh files ({', '.join(exts)})")
    sources = []
    for p, c in sorted(entries):
        rel = os.path.relpath(p, root)
        sources.append(MeshSource(name=os.path.splitext(rel)[0].replace(os.sep, "/"), category=c or "unknown",
                                  path=p, load=(lambda p=p: load_mesh(p)), up_rotation=R))
    return build_dataset(sources, f"folder:{os.path.basename(os.path.normpath(root))}", **kw)
