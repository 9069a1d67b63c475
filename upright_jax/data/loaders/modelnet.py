"""ModelNet, ShapeNet and the UprightRL release: the loaders of the research collections.

=====================================  ========  ===============================================
release                                stored    loader
=====================================  ========  ===============================================
ModelNet10/40 aligned OFF meshes       +Z up     ``load_modelnet``: as it is
``modelnet40_normal_resampled`` text   +Y up     ``load_modelnet_resampled``: rotate +Y to +Z
PointNet HDF5 (``ply_data_*.h5``)      +Y up     ``load_modelnet_h5``: rotate +Y to +Z
ShapeNetCore v1 / v2 meshes            +Y up     ``load_shapenet``: rotate +Y to +Z
UprightRL HDF5 clouds                  y-up      ``load_uprightrl_h5``: swap the y and z columns
=====================================  ========  ===============================================

The ModelNet releases keep their official train/test split; ``val_fraction`` of each
category's train shapes (by name, ``meshes.val_from_train``) go to validation.  The two point
cloud releases of ModelNet40 (``load_modelnet_resampled``, ``load_modelnet_h5``) are clouds
already: they are resampled to ``n_points`` and normalised (``dataset.normalize_cloud``); they
give complete clouds only.
"""

from __future__ import annotations

import dataclasses
import glob
import json
import os
import re
import sys
import time
import warnings
import zlib
from collections import Counter
from typing import Callable, Sequence

import numpy as np

from ..dataset import SPLITS, DatasetError, ShapeDataset, normalize_cloud, resample
from .meshes import (BuildReport, MeshSource, SkippedMeshWarning, build_dataset, filter_sources, load_mesh,
                     log_stderr, mesh_rng, read_off, up_rotation, val_from_train)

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


# ----------------------------------------------------------------------------- ModelNet40 point clouds

MODELNET_RESAMPLED_DIR = "modelnet40_normal_resampled"
MODELNET_H5_DIR = "modelnet40_ply_hdf5_2048"


@dataclasses.dataclass
class _Cloud:
    """One shape of a point-cloud release, before its points are read."""

    name: str
    category: str
    path: str  # for messages
    split: int  # the release's split (train or test)
    read: Callable[[], np.ndarray]  # the stored points, (P, 3+), in the release's frame


def _cloud_options(source: str, scan: str, scans_per_mesh: int, scan_params: dict) -> None:
    if scan != "complete":
        raise DatasetError(f"{source}: the release holds complete clouds; a {scan!r} scan needs meshes")
    if scans_per_mesh != 1:
        raise DatasetError(f"{source}: one cloud per shape (scans_per_mesh must be 1)")
    if scan_params:
        raise DatasetError(f"{source}: unexpected option(s) {sorted(scan_params)}")


def _release_dir(root: str, subdir: str, patterns: Sequence[str]) -> str | None:
    """``root`` or ``root/subdir``, whichever holds a file matching one of ``patterns``."""
    for d in (root, os.path.join(root, subdir)):
        if any(glob.glob(os.path.join(d, p)) for p in patterns):
            return d
    return None


def _read_lines(path: str, what: str) -> list[str]:
    try:
        with open(path, encoding="utf-8") as fh:
            lines = [ln.strip() for ln in fh]
    except FileNotFoundError as e:
        raise DatasetError(f"{path}: missing ({what})") from e
    except (OSError, UnicodeDecodeError) as e:
        raise DatasetError(f"{path}: cannot read ({what}: {e})") from e
    lines = [ln for ln in lines if ln]
    if not lines:
        raise DatasetError(f"{path}: empty ({what})")
    return lines


def _clouds_dataset(clouds: list[_Cloud], source: str, root: str, n_points: int, seed: int,
                    categories, max_shapes, progress: bool, report: BuildReport | None,
                    val_fraction: float) -> ShapeDataset:
    """Read, turn +Z up (+Y was up), resample to ``n_points`` and normalise every cloud; keep the
    release's train/test split and give ``val_fraction`` of each category's train names to val."""
    rep = report if report is not None else BuildReport()
    rep.source = source
    t0 = time.time()
    items = filter_sources(clouds, categories, max_shapes)
    rep.n_listed = len(items)
    if not items:
        raise DatasetError(f"{root}: no shapes of the categories {sorted(categories or [])}")
    R = up_rotation("+y")
    pts = np.empty((len(items), n_points, 3), np.float32)
    try:
        from tqdm import tqdm
        it = tqdm(items, desc=source, unit="shape", file=sys.stderr, disable=not progress, dynamic_ncols=True)
    except ImportError:  # pragma: no cover
        it = items
    for i, c in enumerate(it):
        p = c.read()
        if p.ndim != 2 or p.shape[0] == 0 or p.shape[1] < 3:
            raise DatasetError(f"{c.path}: expected P x 3 (or more) coordinates for {c.name}, got {p.shape}")
        p = np.asarray(p[:, :3], np.float64)
        if not np.isfinite(p).all():
            raise DatasetError(f"{c.path}: NaN or infinite coordinates in {c.name}")
        p = p @ R.T
        if p.shape[0] != n_points:
            p = resample(p, n_points, mesh_rng(seed, c.name))
        try:
            pts[i] = normalize_cloud(p)
        except DatasetError as e:
            raise DatasetError(f"{c.path}: {c.name}: {e}") from e
    train = [(c.name, c.category) for c in items if c.split == SPLITS["train"]]
    val = val_from_train(train, val_fraction)
    split = [SPLITS["val"] if c.split == SPLITS["train"] and c.name in val else c.split for c in items]
    cat_names = sorted({c.category for c in items})
    ds = ShapeDataset(points=pts, up=np.tile(np.float32([0, 0, 1]), (len(items), 1)),
                      category=[cat_names.index(c.category) for c in items], category_names=cat_names,
                      name=[c.name for c in items], source=f"{source}:complete", split=split)
    rep.seconds = time.time() - t0
    rep.n_meshes = rep.n_clouds = len(ds)
    rep.per_category = Counter(c.category for c in items)
    if progress and report is None:
        log_stderr(rep.format())
    return ds.validate(root)


def _read_resampled(path: str, listed_in: str) -> np.ndarray:
    if not os.path.isfile(path):
        raise DatasetError(f"{path}: missing (listed in {listed_in})")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # loadtxt warns on an empty file; it is an error below
            p = np.loadtxt(path, delimiter=",", dtype=np.float64, ndmin=2)
    except (ValueError, OSError) as e:
        raise DatasetError(f"{path}: malformed point file, expected lines x,y,z,nx,ny,nz ({e})") from e
    if p.shape[0] == 0 or p.shape[1] not in (3, 6):
        raise DatasetError(f"{path}: malformed point file, expected lines x,y,z,nx,ny,nz (got {p.shape[1]} "
                           f"columns, {p.shape[0]} lines)")
    return p


def load_modelnet_resampled(root: str, classes: int = 40, n_points: int = 2048, seed: int = 0,
                            scan: str = "complete", scans_per_mesh: int = 1, max_shapes: int | None = None,
                            categories: Sequence[str] | None = None, progress: bool = True,
                            report: BuildReport | None = None, val_fraction: float = 0.1,
                            **scan_params) -> ShapeDataset:
    """ModelNet40 (or 10) as PointNet++ resampled it: ``modelnet40_normal_resampled/``.

    ``ROOT`` (the release folder, or a folder holding it) has ``<class>/<class>_NNNN.txt`` with one
    ``x,y,z,nx,ny,nz`` line a point (10,000 points a shape), ``modelnet40_train.txt`` and
    ``modelnet40_test.txt`` naming the shape ids of the official split, and
    ``modelnet40_shape_names.txt`` (``classes=10``: the ``modelnet10_*`` lists).  The clouds are
    +Y up, like those of the PointNet HDF5 files (the releases' augmentation turns them about Y):
    they are turned +Z up by the rotation of +90 degrees about X, ``(x, y, z) -> (x, -z, y)``.
    The normals are not used.  Shapes are named ``<class>/<class>_NNNN``, as ``load_modelnet``
    names the OFF meshes; the official test split is kept and ``val_fraction`` of each class's
    train shapes go to validation.  A missing or malformed file raises ``DatasetError`` naming it.
    """
    source = f"modelnet{classes}_resampled"
    _cloud_options(source, scan, scans_per_mesh, scan_params)
    root = os.fspath(root)
    prefix = f"modelnet{classes}"
    d = _release_dir(root, MODELNET_RESAMPLED_DIR, [f"{prefix}_train.txt", f"{prefix}_test.txt"])
    if d is None:
        raise DatasetError(f"{root}: no ModelNet resampled release (expected {prefix}_train.txt, {prefix}_test.txt "
                           f"and <class>/<class>_NNNN.txt, here or in {MODELNET_RESAMPLED_DIR}/)")
    names_file = os.path.join(d, f"{prefix}_shape_names.txt")
    known = set(_read_lines(names_file, "the class names")) if os.path.exists(names_file) else None
    clouds, seen = [], {}
    for part in ("train", "test"):
        listed_in = os.path.join(d, f"{prefix}_{part}.txt")
        for k, sid in enumerate(_read_lines(listed_in, f"the shape ids of the {part} split"), 1):
            m = re.fullmatch(r"(.+)_(\d+)", sid)
            if not m:
                raise DatasetError(f"{listed_in}: line {k}: bad shape id {sid!r} (expected <class>_NNNN)")
            cls = m.group(1)
            if known is not None and cls not in known:
                raise DatasetError(f"{listed_in}: line {k}: {sid!r} is not of a class in {names_file}")
            if sid in seen:
                raise DatasetError(f"{listed_in}: {sid!r} is listed twice (also in {seen[sid]})")
            seen[sid] = listed_in
            path = os.path.join(d, cls, sid + ".txt")
            clouds.append(_Cloud(name=f"{cls}/{sid}", category=cls, path=path, split=SPLITS[part],
                                 read=(lambda path=path, listed_in=listed_in: _read_resampled(path, listed_in))))
    return _clouds_dataset(clouds, source, root, n_points, seed, categories, max_shapes, progress, report,
                           val_fraction)


def _h5_names(f: str, n: int, labels: np.ndarray, shape_names: list[str]) -> list[str]:
    """Shape names from the release's ``<file>_id2file.json`` (``ply_data_train0.h5`` ->
    ``ply_data_train_0_id2file.json``): ``airplane/airplane_0627``; else ``<class>/<file>_<i>``."""
    stem = os.path.splitext(os.path.basename(f))[0]
    for js in (re.sub(r"(\d+)$", r"_\1", stem), stem):
        jp = os.path.join(os.path.dirname(f), js + "_id2file.json")
        if not os.path.exists(jp):
            continue
        try:
            with open(jp, encoding="utf-8") as fh:
                ids = json.load(fh)
        except (OSError, ValueError) as e:
            raise DatasetError(f"{jp}: cannot read ({type(e).__name__}: {e})") from e
        if not isinstance(ids, list) or len(ids) != n or not all(isinstance(s, str) for s in ids):
            raise DatasetError(f"{jp}: expected a list of {n} file names, one per shape of {f}")
        out = []
        for s, lab in zip(ids, labels):
            s = os.path.splitext(s.replace("\\", "/"))[0]
            out.append(s if "/" in s else f"{shape_names[lab]}/{s}")
        return out
    return [f"{shape_names[lab]}/{stem}_{i:04d}" for i, lab in enumerate(labels)]


def load_modelnet_h5(root: str, n_points: int = 2048, seed: int = 0, scan: str = "complete",
                     scans_per_mesh: int = 1, max_shapes: int | None = None,
                     categories: Sequence[str] | None = None, progress: bool = True,
                     report: BuildReport | None = None, val_fraction: float = 0.1, **scan_params) -> ShapeDataset:
    """ModelNet40 as PointNet's HDF5 files: ``modelnet40_ply_hdf5_2048/``.

    ``ROOT`` (the release folder, or a folder holding it) has ``ply_data_train*.h5`` and
    ``ply_data_test*.h5`` (the official split), each with ``data`` (n x 2048 x 3 float) and
    ``label`` (n x 1 int, an index into ``shape_names.txt``).  The clouds are +Y up (PointNet's
    augmentation turns them about Y): they are turned +Z up by the rotation of +90 degrees about
    X, ``(x, y, z) -> (x, -z, y)``.  Shapes are named from the release's ``*_id2file.json``
    (``airplane/airplane_0627``, as ``load_modelnet`` names the OFF meshes) when it is there,
    else ``<class>/<file>_<index>``; ``val_fraction`` of each class's train shapes go to
    validation.  A missing or malformed file raises ``DatasetError`` naming it.
    """
    import h5py

    source = "modelnet40_h5"
    _cloud_options(source, scan, scans_per_mesh, scan_params)
    root = os.fspath(root)
    d = _release_dir(root, MODELNET_H5_DIR, ["ply_data_train*.h5", "ply_data_test*.h5"])
    if d is None:
        raise DatasetError(f"{root}: no PointNet HDF5 files (expected ply_data_train*.h5, ply_data_test*.h5 and "
                           f"shape_names.txt, here or in {MODELNET_H5_DIR}/)")
    shape_names = _read_lines(os.path.join(d, "shape_names.txt"), "the class names of the labels")
    clouds = []
    for part in ("train", "test"):
        for f in sorted(glob.glob(os.path.join(d, f"ply_data_{part}*.h5"))):
            try:
                with h5py.File(f, "r") as h:
                    missing = [k for k in ("data", "label") if k not in h]
                    if missing:
                        raise DatasetError(f"{f}: no {' or '.join(map(repr, missing))} dataset "
                                           f"(keys {sorted(h.keys())})")
                    data = np.asarray(h["data"], np.float32)
                    labels = np.asarray(h["label"]).reshape(-1)
            except DatasetError:
                raise
            except Exception as e:  # noqa: BLE001 - any HDF5 failure is a bad file
                raise DatasetError(f"{f}: cannot read HDF5 ({type(e).__name__}: {e})") from e
            if data.ndim != 3 or data.shape[2] < 3 or len(labels) != len(data):
                raise DatasetError(f"{f}: 'data' must be n x P x 3 with one 'label' per shape, got {data.shape} "
                                   f"and {len(labels)} labels")
            if len(data) == 0:
                raise DatasetError(f"{f}: holds no shapes")
            if not np.issubdtype(labels.dtype, np.integer) or labels.min() < 0 or labels.max() >= len(shape_names):
                raise DatasetError(f"{f}: labels must be integers in [0, {len(shape_names)}) (the lines of "
                                   f"shape_names.txt), got {labels.dtype} in [{labels.min()}, {labels.max()}]")
            names = _h5_names(f, len(data), labels, shape_names)
            for i, (lab, name) in enumerate(zip(labels, names)):
                clouds.append(_Cloud(name=name, category=shape_names[int(lab)], path=f, split=SPLITS[part],
                                     read=(lambda data=data, i=i: data[i])))
    return _clouds_dataset(clouds, source, root, n_points, seed, categories, max_shapes, progress, report,
                           val_fraction)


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
        log_stderr(rep.format())
    return ds.validate(root)
