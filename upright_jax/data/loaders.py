"""Loaders that turn real shape collections into one ``ShapeDataset``.

Every mesh loader lists the meshes of a collection as ``MeshSource`` records (name, category,
how to read the mesh, the rotation that makes it +Z up) and hands them to ``build_dataset``, which
reads each mesh, checks it, turns it +Z up, samples ``scans_per_mesh`` clouds of the ``scan`` type
with ``scans.make_cloud`` and a per-mesh random generator (``seed`` and the crc32 of the name), and
splits by name.  Bad meshes (unreadable, no area, NaN) are skipped with a warning naming the file
and counted in the summary; an empty result raises ``DatasetError``.

Axis conventions, as checked on the data (see each loader):

=====================  =======  ==================================================
collection             stored   loader
=====================  =======  ==================================================
ModelNet10/40 aligned  +Z up    as it is
ShapeNetCore v1 / v2   +Y up    rotate +Y to +Z
UprightRL HDF5         y-up     swap the y and z columns (complete / partial files)
folder of meshes       declared rotate the declared axis to +Z
Sweet Home 3D          +Y up    after ``modelRotation`` and the catalog size; rotate
FlightGear ``.ac``     +Y up    X along the fuselage, Z the wing span; rotate
=====================  =======  ==================================================
"""

from __future__ import annotations

import csv
import dataclasses
import glob
import io
import os
import re
import sys
import time
import warnings
import zipfile
import zlib
from collections import Counter
from typing import Callable, Iterable, Sequence

import numpy as np
import trimesh

from . import scans
from .dataset import SPLITS, DatasetError, ShapeDataset, normalize_cloud, resample, split_by_name

__all__ = [
    "SkippedMeshWarning", "MeshSource", "BuildReport", "up_rotation", "read_off", "load_mesh",
    "check_mesh", "build_dataset", "load_modelnet", "load_shapenet", "load_uprightrl_h5",
    "load_folder", "load_sweethome3d", "load_flightgear", "SHAPENET_SYNSETS", "PAPER_SPLIT_N",
    "parse_properties", "sweethome3d_roots", "flightgear_roots", "LOADERS",
]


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
            from .ac3d import load_ac3d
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


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def mesh_rng(seed: int, name: str) -> np.random.Generator:
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(name.encode("utf-8"))])


def _filter_sources(sources, categories, max_shapes):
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


def _val_from_train(names_cats, val_fraction):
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
    items = _filter_sources(sources, categories, max_shapes)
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
            _log(rep.format())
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
        val = _val_from_train([(groups[i], cat_l[i]) for i in tr], val_fraction)
        for i in tr:
            if groups[i] in val:
                split[i] = SPLITS["val"]
    ds = ShapeDataset(points=np.stack(pts_l), up=np.stack(up_l), category=cat, category_names=cat_names,
                      name=np.asarray(name_l), source=f"{source}:{scan}", split=split,
                      prerotated=(scan == "single"))
    rep.n_clouds = len(ds)
    rep.per_category = Counter(cat_l)
    if progress and report is None:
        _log(rep.format())
    return ds.validate(source)


_BUILD_KW = ("scan", "n_points", "seed", "scans_per_mesh", "max_shapes", "categories", "progress",
             "report")


# ----------------------------------------------------------------------------- ModelNet


def load_modelnet(root: str, **kw) -> ShapeDataset:
    """ModelNet10/40: ``ROOT/<category>/{train,test}/*.off``, +Z up (the aligned release).

    The official test split is kept; 10 % of each category's train shapes go to validation.
    """
    root = os.fspath(root)
    files = sorted(glob.glob(os.path.join(root, "*", "train", "*.off"))
                   + glob.glob(os.path.join(root, "*", "test", "*.off")))
    if not files:
        raise DatasetError(f"{root}: no ModelNet meshes (expected ROOT/<category>/{{train,test}}/*.off)")
    sources = []
    for f in files:
        part, cat = os.path.basename(os.path.dirname(f)), os.path.basename(os.path.dirname(os.path.dirname(f)))
        stem = os.path.splitext(os.path.basename(f))[0]
        sources.append(MeshSource(name=f"{cat}/{stem}", category=cat, path=f,
                                  load=(lambda f=f: read_off(f)),
                                  split=SPLITS["test"] if part == "test" else SPLITS["train"]))
    ncat = len({s.category for s in sources})
    name = {10: "modelnet10", 40: "modelnet40"}.get(ncat, "modelnet")
    return build_dataset(sources, name, **kw)


# ----------------------------------------------------------------------------- ShapeNet

SHAPENET_SYNSETS = {
    "02691156": "airplane", "02747177": "trash_bin", "02773838": "bag", "02801938": "basket",
    "02808440": "bathtub", "02818832": "bed", "02828884": "bench", "02843684": "birdhouse",
    "02871439": "bookshelf", "02876657": "bottle", "02880940": "bowl", "02924116": "bus",
    "02933112": "cabinet", "02942699": "camera", "02946921": "can", "02954340": "cap",
    "02958343": "car", "02992529": "cellphone", "03001627": "chair", "03046257": "clock",
    "03085013": "keyboard", "03207941": "dishwasher", "03211117": "display", "03261776": "earphone",
    "03325088": "faucet", "03337140": "file_cabinet", "03467517": "guitar", "03513137": "helmet",
    "03593526": "jar", "03624134": "knife", "03636649": "lamp", "03642806": "laptop",
    "03691459": "loudspeaker", "03710193": "mailbox", "03759954": "microphone", "03761084": "microwave",
    "03790512": "motorbike", "03797390": "mug", "03928116": "piano", "03938244": "pillow",
    "03948459": "pistol", "03991062": "pot", "04004475": "printer", "04074963": "remote",
    "04090263": "rifle", "04099429": "rocket", "04225987": "skateboard", "04256520": "sofa",
    "04330267": "stove", "04379243": "table", "04401088": "telephone", "04460130": "tower",
    "04468005": "train", "04530566": "watercraft", "04554684": "washer",
}


def load_shapenet(root: str, **kw) -> ShapeDataset:
    """ShapeNetCore v1 (``ROOT/<synset>/<model>/model.obj``) or v2
    (``ROOT/<synset>/<model>/models/model_normalized.obj``).  The meshes are +Y up: they are turned
    +Z up by the rotation of +90 degrees about X.  Categories are named from ``SHAPENET_SYNSETS``
    (the synset id otherwise); splits are 80/10/10 by name."""
    root = os.fspath(root)
    v1 = glob.glob(os.path.join(root, "*", "*", "model.obj"))
    v2 = glob.glob(os.path.join(root, "*", "*", "models", "model_normalized.obj"))
    if not v1 and not v2:
        raise DatasetError(f"{root}: no ShapeNet meshes (expected ROOT/<synset>/<model>/model.obj or "
                           "ROOT/<synset>/<model>/models/model_normalized.obj)")
    R = up_rotation("+y")
    sources, seen = [], set()
    for f, depth in [(f, 1) for f in sorted(v2)] + [(f, 0) for f in sorted(v1)]:
        d = os.path.dirname(f)
        if depth:
            d = os.path.dirname(d)
        model_id = os.path.basename(d)
        synset = os.path.basename(os.path.dirname(d))
        key = f"{synset}/{model_id}"
        if key in seen:
            continue
        seen.add(key)
        sources.append(MeshSource(name=key, category=SHAPENET_SYNSETS.get(synset, synset), path=f,
                                  load=(lambda f=f: load_mesh(f, "obj")), up_rotation=R))
    return build_dataset(sources, "shapenet_v2" if v2 and not v1 else "shapenet", **kw)


# ----------------------------------------------------------------------------- UprightRL HDF5

#: per category: the first n shapes are test, the next n validation, the rest train (the release)
PAPER_SPLIT_N = {"plane": 400, "cabinet": 150, "car": 300, "chair": 600, "lamp": 200, "couch": 300,
                 "table": 250, "watercraft": 150}
_H5_ALIASES = {
    "plane": ("plane", "airplane", "aeroplane", "02691156"),
    "cabinet": ("cabinet", "02933112"),
    "car": ("car", "02958343"),
    "chair": ("chair", "03001627"),
    "lamp": ("lamp", "03636649"),
    "couch": ("couch", "sofa", "04256520"),
    "table": ("table", "04379243"),
    "watercraft": ("watercraft", "vessel", "boat", "ship", "04530566"),
}


def _canon_category(text: str) -> str | None:
    t = text.lower()
    for canon, aliases in _H5_ALIASES.items():
        if t in aliases:
            return canon
    return None


def _category_from_filename(path: str) -> str | None:
    toks = re.split(r"[^a-z0-9]+", os.path.splitext(os.path.basename(path))[0].lower())
    hits = {c for tok in toks if (c := _canon_category(tok))}
    return hits.pop() if len(hits) == 1 else None


def _category_from_name(name: str) -> str | None:
    m = re.match(r"^(\d{8})[/_\-]", name)
    if m:
        return _canon_category(m.group(1)) or m.group(1)
    return None


def load_uprightrl_h5(root: str, category: str | None = None, split_n=None, n_points: int = 2048,
                      seed: int = 0, swap_yz: bool | None = None, progress: bool = True,
                      report: BuildReport | None = None, categories: Sequence[str] | None = None,
                      max_shapes: int | None = None, **unused) -> ShapeDataset:
    """The UprightRL release's HDF5 files: ``gt`` (S x P x 3), ``name`` and, in single-scan files,
    ``gt_up`` (S x 1 x 3).

    ``root``: one ``.h5`` file or a folder of them (searched recursively).  The category of a file
    is ``category`` when given, else the synset id that prefixes the shape names
    (``02691156/...``), else a category word in the file name (``plane``, ``chair_complete.h5``,
    ...).  Complete and partial files are y-up: their y and z columns are swapped (``swap_yz``
    None = swap exactly when there is no ``gt_up``); single-scan files give ``prerotated`` clouds
    with ``up = gt_up``.  Split per category, in file order: the first n shapes are test, the next n
    validation, the rest train, with n from ``split_n`` (an int, or a dict by category) or
    ``PAPER_SPLIT_N``.
    """
    import h5py

    for k in unused:
        if k not in ("scan", "scans_per_mesh"):
            raise DatasetError(f"uprightrl-h5: unexpected option {k!r}")
    root = os.fspath(root)
    if os.path.isfile(root):
        files = [root]
    else:
        files = sorted(glob.glob(os.path.join(root, "**", "*.h5"), recursive=True)
                       + glob.glob(os.path.join(root, "**", "*.hdf5"), recursive=True))
    if not files:
        raise DatasetError(f"{root}: no .h5 files")
    rep = report if report is not None else BuildReport()
    rep.source = "uprightrl"
    t0 = time.time()
    rows_pts, rows_up, rows_cat, rows_name = [], [], [], []
    kinds = set()
    for f in files:
        try:
            with h5py.File(f, "r") as h:
                if "gt" not in h:
                    raise DatasetError(f"{f}: no 'gt' dataset (keys {sorted(h.keys())})")
                gt = np.asarray(h["gt"], np.float64)
                names = [n.decode() if isinstance(n, bytes) else str(n) for n in np.asarray(h["name"]).reshape(-1)] \
                    if "name" in h else [f"{os.path.basename(f)}:{i}" for i in range(len(gt))]
                gt_up = np.asarray(h["gt_up"], np.float64).reshape(len(gt), -1)[:, :3] if "gt_up" in h else None
        except DatasetError:
            raise
        except Exception as e:  # noqa: BLE001
            raise DatasetError(f"{f}: cannot read HDF5 ({type(e).__name__}: {e})") from e
        if gt.ndim != 3 or gt.shape[-1] != 3 or len(names) != len(gt):
            raise DatasetError(f"{f}: 'gt' must be S x P x 3 with one name per shape, got {gt.shape}, {len(names)} names")
        single = gt_up is not None
        kinds.add(single)
        swap = (not single) if swap_yz is None else bool(swap_yz)
        if swap:
            gt = gt[..., [0, 2, 1]]
            if gt_up is not None:
                gt_up = gt_up[:, [0, 2, 1]]
        file_cat = None
        if category:
            file_cat = _canon_category(category) or category
        elif _category_from_filename(f):
            file_cat = _category_from_filename(f)
        for i in range(len(gt)):
            c = file_cat if category else (_category_from_name(names[i]) or file_cat)
            if c is None:
                raise DatasetError(f"{f}: cannot tell the category (no category argument, no synset id in the "
                                   f"names such as {names[i]!r}, no category word in the file name)")
            rows_pts.append(gt[i])
            rows_up.append(gt_up[i] if single else np.array([0.0, 0.0, 1.0]))
            rows_cat.append(c)
            rows_name.append(names[i])
    if len(kinds) > 1:
        raise DatasetError(f"{root}: mixes single-scan files (with gt_up) and complete/partial files")
    prerotated = kinds.pop()
    # split by order of first appearance, per category
    rank: dict[str, dict[str, int]] = {}
    for c, n in zip(rows_cat, rows_name):
        rank.setdefault(c, {}).setdefault(n, len(rank[c]))

    def n_of(c):
        if isinstance(split_n, dict):
            if c in split_n:
                return int(split_n[c])
        elif split_n is not None:
            return int(split_n)
        if c in PAPER_SPLIT_N:
            return PAPER_SPLIT_N[c]
        raise DatasetError(f"{root}: no split size for category {c!r}; pass split_n")

    want = {c.lower() for c in categories} if categories else None
    pts_l, up_l, cat_l, name_l, split_l = [], [], [], [], []
    keep_names = None
    if max_shapes is not None:
        uniq = sorted(set(rows_name), key=lambda s: (zlib.crc32(s.encode()), s))
        keep_names = set(uniq[:max_shapes])
    for p, u, c, n in zip(rows_pts, rows_up, rows_cat, rows_name):
        if want is not None and c.lower() not in want:
            continue
        if keep_names is not None and n not in keep_names:
            continue
        where = f"{n} ({c})"
        try:
            if not np.isfinite(p).all() or not np.isfinite(u).all() or np.linalg.norm(u) == 0:
                raise DatasetError("NaN in the cloud or its up vector")
            rng = mesh_rng(seed, n)
            q = p if p.shape[0] == n_points else resample(p, n_points, rng)
            q = normalize_cloud(q)
        except DatasetError as e:
            rep.skipped.append((where, str(e)))
            warnings.warn(f"{where}: skipped ({e})", SkippedMeshWarning, stacklevel=2)
            continue
        k, r = n_of(c), rank[c][n]
        pts_l.append(q)
        up_l.append(u / np.linalg.norm(u))
        cat_l.append(c)
        name_l.append(n)
        split_l.append(SPLITS["test"] if r < k else (SPLITS["val"] if r < 2 * k else SPLITS["train"]))
    rep.seconds = time.time() - t0
    rep.n_listed = len(rows_name)
    if not pts_l:
        raise DatasetError(f"{root}: no usable clouds ({len(rep.skipped)} skipped)")
    cat_names = sorted(set(cat_l))
    ds = ShapeDataset(points=np.stack(pts_l), up=np.stack(up_l), category=[cat_names.index(c) for c in cat_l],
                      category_names=cat_names, name=name_l,
                      source="uprightrl:" + ("single" if prerotated else "complete/partial"),
                      split=split_l, prerotated=prerotated)
    rep.n_meshes = len(set(name_l))
    rep.n_clouds = len(ds)
    rep.per_category = Counter(cat_l)
    if progress and report is None:
        _log(rep.format())
    return ds.validate(root)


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


# ----------------------------------------------------------------------------- Sweet Home 3D

_JAVA_ESC = {"t": "\t", "n": "\n", "r": "\r", "f": "\f"}


def _java_unescape(s: str) -> str:
    out, i = [], 0
    while i < len(s):
        ch = s[i]
        if ch == "\\" and i + 1 < len(s):
            nx = s[i + 1]
            if nx == "u" and i + 6 <= len(s):
                try:
                    out.append(chr(int(s[i + 2:i + 6], 16)))
                    i += 6
                    continue
                except ValueError:
                    pass
            out.append(_JAVA_ESC.get(nx, nx))
            i += 2
            continue
        out.append(ch)
        i += 1
    return "".join(out)


def parse_properties(data: bytes | str) -> dict[str, str]:
    """A Java ``.properties`` file (UTF-8, else ISO-8859-1) as a dict: comments (``#``/``!``),
    line continuations, ``key=value``, ``key: value`` and ``key value``, backslash escapes."""
    if isinstance(data, bytes):
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            text = data.decode("latin-1")
    else:
        text = data
    out: dict[str, str] = {}
    buf = ""
    for raw in text.splitlines():
        line = raw.lstrip()
        if not buf and (not line or line[0] in "#!"):
            continue
        trailing = len(line) - len(line.rstrip("\\"))
        if trailing % 2 == 1:
            buf += line[:-1]
            continue
        line, buf = buf + line, ""
        i, n = 0, len(line)
        while i < n:
            if line[i] == "\\":
                i += 2
                continue
            if line[i] in "=: \t\f":
                break
            i += 1
        key = line[:i]
        j = i
        while j < n and line[j] in " \t\f":
            j += 1
        if j < n and line[j] in "=:":
            j += 1
            while j < n and line[j] in " \t\f":
                j += 1
        out[_java_unescape(key)] = _java_unescape(line[j:])
    return out


def _sh3d_entries(props: dict[str, str]):
    idx = sorted({int(m.group(1)) for k in props if (m := re.match(r"^model#(\d+)$", k))})
    for i in idx:
        g = lambda key, default=None: props.get(f"{key}#{i}", default)  # noqa: E731
        yield dict(index=i, id=g("id", str(i)), name=g("name", ""), category=g("category", "unknown"),
                   model=g("model"), rotation=g("modelRotation"), width=g("width"), depth=g("depth"),
                   height=g("height"))


def _zip_member(zf: zipfile.ZipFile, path: str) -> bytes:
    p = path.lstrip("/")
    if "!" in p:  # a model zipped inside the catalog: a.zip!/b.obj
        outer, inner = p.split("!", 1)
        with zipfile.ZipFile(io.BytesIO(zf.read(outer.lstrip("/")))) as z2:
            return _zip_member(z2, inner)
    return zf.read(p)


def _float(s):
    try:
        return float(s)
    except (TypeError, ValueError):
        return None


def sweethome3d_model(sh3f: str, entry: dict, apply_size: bool = True) -> trimesh.Trimesh:
    """One catalog entry as a +Y-up mesh the way Sweet Home 3D places it: the ``modelRotation``
    (row-major 3x3, applied as ``M @ v``), then the catalog size (width along X, height along Y,
    depth along Z) when ``apply_size``."""
    model = entry["model"]
    if not model:
        raise DatasetError("catalog entry without a model")
    with zipfile.ZipFile(sh3f) as zf:
        try:
            data = _zip_member(zf, model)
        except KeyError as e:
            raise DatasetError(f"model {model} not in the catalog") from e
    ext = os.path.splitext(model.split("!")[-1])[1].lstrip(".").lower() or "obj"
    mesh = load_mesh(data, ext, where=f"{sh3f}!{model}")
    v = np.asarray(mesh.vertices, np.float64)
    if entry.get("rotation"):
        vals = [float(x) for x in entry["rotation"].split()]
        if len(vals) != 9:
            raise DatasetError(f"modelRotation needs 9 numbers, got {entry['rotation']!r}")
        v = v @ np.asarray(vals).reshape(3, 3).T
    if apply_size and len(v):
        size = np.array([_float(entry.get("width")), _float(entry.get("height")), _float(entry.get("depth"))],
                        dtype=object)
        if all(s is not None and s > 0 for s in size):
            ext3 = np.ptp(v, axis=0)
            ok = ext3 > 1e-9 * max(ext3.max(), 1e-30)
            scale = np.where(ok, np.asarray(size, np.float64) / np.where(ok, ext3, 1.0), 1.0)
            v = (v - (v.min(0) + v.max(0)) / 2) * scale
    return trimesh.Trimesh(v, mesh.faces, process=False)


SH3D_ENV = "UPRIGHT_SH3D_ROOT"
SH3D_DEFAULT = "/usr/share/sweethome3d/furniture"
SH3D_HELP = ("apt-get download sweethome3d-furniture && dpkg -x sweethome3d-furniture_*.deb DIR, "
             "then pass --root DIR (or set " + SH3D_ENV + "=DIR); the catalogs are the .sh3f files under "
             "DIR/usr/share/sweethome3d/furniture/")


def sweethome3d_roots(root=None) -> list[str]:
    """The ``.sh3f`` catalogs under ``root`` (a file, or a folder searched recursively; default
    ``$UPRIGHT_SH3D_ROOT`` then the installed package's folder)."""
    cands = _roots(root, SH3D_ENV, [SH3D_DEFAULT])
    files = []
    for r in cands:
        if os.path.isfile(r) and r.lower().endswith(".sh3f"):
            files.append(r)
        elif os.path.isdir(r):
            files += glob.glob(os.path.join(r, "**", "*.sh3f"), recursive=True)
    if not files:
        where = ", ".join(cands) if cands else "(nowhere)"
        raise DatasetError(f"no Sweet Home 3D furniture catalogs (.sh3f) in {where}. To get them: {SH3D_HELP}")
    return sorted(set(os.path.abspath(f) for f in files))


def _roots(root, env: str, defaults: Sequence[str]) -> list[str]:
    if root:
        if isinstance(root, (str, os.PathLike)):
            return [p for p in os.fspath(root).split(os.pathsep) if p]
        return [os.fspath(r) for r in root]
    if os.environ.get(env):
        return [p for p in os.environ[env].split(os.pathsep) if p]
    return [d for d in defaults if os.path.exists(d)] or list(defaults)


def load_sweethome3d(root=None, apply_size: bool = True, **kw) -> ShapeDataset:
    """Sweet Home 3D furniture catalogs (the Debian package ``sweethome3d-furniture``).

    Each ``.sh3f`` is a zip with ``PluginFurnitureCatalog.properties`` (entries ``id#N``,
    ``name#N``, ``category#N``, ``model#N``, ``modelRotation#N``, ``width#N``/``depth#N``/
    ``height#N``) and OBJ models.  The model is rotated by ``modelRotation`` and sized as the
    catalog says (``sweethome3d_model``), which makes it +Y up (Sweet Home 3D's convention: y is
    the elevation); it is then turned +Z up.  The category is ``category#N`` (the English names:
    Bathroom, Bedroom, Kitchen, Living room, ...)."""
    files = sweethome3d_roots(root)
    R = up_rotation("+y")
    sources, seen = [], set()
    for f in files:
        try:
            with zipfile.ZipFile(f) as zf:
                props = parse_properties(zf.read("PluginFurnitureCatalog.properties"))
        except (zipfile.BadZipFile, KeyError, OSError) as e:
            warnings.warn(f"{f}: skipped catalog ({type(e).__name__}: {e})", SkippedMeshWarning, stacklevel=2)
            continue
        stem = os.path.splitext(os.path.basename(f))[0]
        for e in _sh3d_entries(props):
            key = (f, e["model"], e["rotation"])
            if key in seen:
                continue
            seen.add(key)
            name = f"{stem}/{e['id']}"
            sources.append(MeshSource(name=name, category=e["category"], path=f"{f}!{e['model']}",
                                      load=(lambda f=f, e=e: sweethome3d_model(f, e, apply_size)), up_rotation=R))
    if not sources:
        raise DatasetError(f"no furniture entries in {', '.join(files)}")
    return build_dataset(sources, "sweethome3d", **kw)


# ----------------------------------------------------------------------------- FlightGear

FG_ENV = "FG_ROOT"
FG_DEFAULT = "/usr/share/games/flightgear"
FG_HELP = ("apt-get download flightgear-data-models flightgear-data-ai && "
           "dpkg -x flightgear-data-models_*.deb DIR && dpkg -x flightgear-data-ai_*.deb DIR, then pass "
           "--root DIR (or set " + FG_ENV + "=DIR/usr/share/games/flightgear)")
# helper files (lights, discs, tanks, cones, ...) that are not a vehicle model
_FG_HELPER = re.compile(
    r"light(?!ning)|flash|flare|beacon|strobe|cone|shadow|wake|sillage|propeller|propdisc|propblur|^tank$|"
    r"droptank|^wheels?$|exhaust|banner|^ssme$|omspods|^nav|toggle|refuel|probe|parks-and-objects|rembrandt|"
    r"ensign|^foxtrot$|^golf$|pilot|towrope|cursor|^bomb-500lbs|^aim|^rp-3|crater|puff",
    re.IGNORECASE)
# objects inside a model that are not the vehicle
FG_EXCLUDE_OBJECTS = (r"shadow", r"wake", r"sillage", r"^flash", r"light[-_ ]?cone", r"halo")


def _fg_dirs(roots: Sequence[str]):
    """(ai_aircraft_dir or None, models_dir or None) pairs found under the roots."""
    found = []
    for r in roots:
        for base in (r, os.path.join(r, "usr", "share", "games", "flightgear")):
            ai, models = os.path.join(base, "AI", "Aircraft"), os.path.join(base, "Models")
            a = ai if os.path.isdir(ai) else None
            m = models if os.path.isdir(models) else None
            if a or m:
                found.append((base, a, m))
    return found


def flightgear_roots(root=None) -> list:
    cands = _roots(root, FG_ENV, [FG_DEFAULT])
    found = _fg_dirs(cands)
    if not found:
        raise DatasetError(f"no FlightGear data (AI/Aircraft or Models) under {', '.join(cands)}. "
                           f"To get it: {FG_HELP}")
    return found


def _fg_rules(models_dir: str):
    """(glob relative to Models/, category) for the vehicle models of flightgear-data-models."""
    return [
        ("Aircraft/H-60.ac", "helicopter"), ("Aircraft/dauphin.ac", "helicopter"),
        ("Aircraft/F-15-lowpoly.ac", "aircraft"),
        ("Maritime/Civilian/**/*.ac", "ship"), ("Maritime/Military/**/*.ac", "ship"),
        ("Maritime/Misc/*[Bb]uoy*.ac", "buoy"),
        ("Geometry/Nimitz/nimitz.ac", "ship"), ("Geometry/Nimitz/truman.ac", "ship"),
        ("Geometry/Nimitz/vinson.ac", "ship"), ("Geometry/SanAntonio/*.ac", "ship"),
        ("Geometry/Ferry/*.ac", "ship"),
        ("Geometry/KC-130/KC-130.ac", "aircraft"), ("Geometry/KC135/KC135.ac", "aircraft"),
        ("Geometry/KA6-D/KA6-D.ac", "aircraft"), ("Geometry/A4-F/a4-f-tanker.ac", "aircraft"),
        ("Transport/*.ac", "ground_vehicle"), ("Military/*.ac", "ground_vehicle"),
        ("Airport/Pushback/*.ac", "ground_vehicle"), ("Airport/Vehicle/*.ac", "ground_vehicle"),
    ]


def _fg_is_helper(path: str, top: str) -> bool:
    rel = os.path.relpath(path, top)
    parts = rel.split(os.sep)
    stem = os.path.splitext(parts[-1])[0]
    if _FG_HELPER.search(stem):
        return True
    return any(re.search(r"^(lights?|refueling|propellers?)$", p, re.IGNORECASE) for p in parts[:-1])


def _fg_group(label: str) -> str:
    """Split group: copies of one vehicle in several places (LPD17 and SanAntonio/LPD17, CG-57 and
    CG57, the three FerryBoat1) share a split."""
    g = re.sub(r"[^a-z0-9]", "", label.lower())
    g = re.sub(r"(lowpoly|highdetail|model|ai)$", "", g) or g
    return "fg:" + g


def load_flightgear(root=None, min_faces: int = 100, min_bytes: int = 2000, **kw) -> ShapeDataset:
    """FlightGear's vehicle models (Debian ``flightgear-data-ai`` and ``flightgear-data-models``).

    ``root``: FlightGear data folders (``FG_ROOT``-like, holding ``AI/Aircraft`` and/or
    ``Models``), or folders into which the packages were unpacked; a list or an ``os.pathsep``-joined
    string.  Default ``$FG_ROOT``, then ``/usr/share/games/flightgear``.

    Selection: every ``.ac`` under ``AI/Aircraft/<type>/`` (category aircraft; balloon for the
    balloons; ship for the ferry kept there), and, under ``Models/``, the helicopters, ships
    (``Maritime/``, the carriers of ``Geometry/``), buoys and ground vehicles (``Transport/``,
    pushback tugs); helper files (lights, cones, tanks, ...), files under ``min_bytes`` and meshes
    under ``min_faces`` faces are left out, and meshes with the same geometry (liveries of one
    airframe) are kept once.  Variants of one ``AI/Aircraft/<type>`` share a split.

    Axes, as checked on all 112 AI aircraft: the ``.ac`` files are +Y up (the wheels at y ~ 0, the
    fin at the top, y the shortest extent), X along the fuselage (the fin at +X, aft) and Z the
    wing span (symmetric about z = 0); ships and vehicles are +Y up too (keel below y = 0).  They
    are turned +Z up.  Shadow, wake and light-cone objects and stray parts are dropped
    (``ac3d.drop_stray_parts``).
    """
    from .ac3d import load_ac3d

    found = flightgear_roots(root)
    R = up_rotation("+y")
    sources, seen_paths = [], set()

    def loader(p):
        def _load():
            m = load_ac3d(p, exclude=FG_EXCLUDE_OBJECTS, drop_stray=True)
            if len(m.faces) < min_faces:
                raise DatasetError(f"only {len(m.faces)} faces (< {min_faces})")
            return m
        return _load

    def add(p, cat, name, group):
        rp = os.path.realpath(p)
        if rp in seen_paths or os.path.getsize(p) < min_bytes:
            return
        seen_paths.add(rp)
        sources.append(MeshSource(name=name, category=cat, path=p, load=loader(p), up_rotation=R, group=group))

    for base, ai, models in found:
        if ai:
            for d in sorted(os.listdir(ai)):
                top = os.path.join(ai, d)
                if not os.path.isdir(top):
                    continue
                cat = "balloon" if d.lower() == "balloon" else ("ship" if d.lower() == "ferry" else "aircraft")
                for p in sorted(glob.glob(os.path.join(top, "**", "*.ac"), recursive=True)):
                    if _fg_is_helper(p, top):
                        continue
                    stem = os.path.splitext(os.path.basename(p))[0]
                    add(p, cat, f"AI/Aircraft/{d}/{stem}", _fg_group(d))
        if models:
            for pat, cat in _fg_rules(models):
                for p in sorted(glob.glob(os.path.join(models, pat), recursive=True)):
                    if _fg_is_helper(p, models):
                        continue
                    rel = os.path.splitext(os.path.relpath(p, models))[0].replace(os.sep, "/")
                    add(p, cat, f"Models/{rel}", _fg_group(os.path.basename(rel)))
    if not sources:
        raise DatasetError(f"no FlightGear vehicle models under {', '.join(b for b, _, _ in found)}")
    kw.setdefault("dedupe", True)
    return build_dataset(sources, "flightgear", **kw)


#: the CLI's sources (procedural is handled by the CLI itself)
LOADERS = {
    "modelnet": load_modelnet,
    "shapenet": load_shapenet,
    "uprightrl-h5": load_uprightrl_h5,
    "folder": load_folder,
    "sweethome3d": load_sweethome3d,
    "flightgear": load_flightgear,
}
