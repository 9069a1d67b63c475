"""The one dataset interface that training and evaluation use.

A dataset is a set of point clouds, each with its true up vector in the cloud's own frame,
a category, a shape name and a split.  On disk it is one ``.npz`` file, written atomically.

Conventions
-----------
* ``points``: (S, N, 3) float32, each cloud centred on its centroid and scaled to unit radius.
* ``up``: (S, 3) float32 unit vectors.  Upright meshes give +Z; single scans give the rotated +Z.
* ``prerotated``: True when the clouds are already in a random pose (single scans).  The
  environment then uses them as they are instead of drawing a fresh rotation.
* ``split``: (S,) int8, 0 = train, 1 = val, 2 = test.  The split is by shape name: every cloud
  of one mesh (several scans, say) lands in the same split.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import hashlib
from typing import Sequence

import numpy as np

SPLITS = {"train": 0, "val": 1, "test": 2}


class DatasetError(ValueError):
    """A dataset file is missing, unreadable or holds bad clouds."""


@dataclasses.dataclass
class ShapeDataset:
    points: np.ndarray  # (S, N, 3) float32
    up: np.ndarray  # (S, 3) float32
    category: np.ndarray  # (S,) int32 index into category_names
    category_names: list[str]
    name: np.ndarray  # (S,) str: the shape (mesh) each cloud comes from
    source: str
    split: np.ndarray  # (S,) int8
    prerotated: bool = False

    def __post_init__(self):
        self.points = np.asarray(self.points, np.float32)
        self.up = np.asarray(self.up, np.float32)
        self.category = np.asarray(self.category, np.int32)
        self.name = np.asarray(self.name).astype(str)
        self.split = np.asarray(self.split, np.int8)
        self.category_names = [str(c) for c in self.category_names]

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_points(self) -> int:
        return int(self.points.shape[1])

    def subset(self, mask: np.ndarray) -> "ShapeDataset":
        mask = np.asarray(mask)
        return dataclasses.replace(
            self,
            points=self.points[mask],
            up=self.up[mask],
            category=self.category[mask],
            name=self.name[mask],
            split=self.split[mask],
        )

    def select_split(self, split: str) -> "ShapeDataset":
        """``train``/``val``/``test`` or ``all``."""
        if split == "all":
            return self
        if split not in SPLITS:
            raise DatasetError(f"unknown split {split!r}; expected one of {sorted(SPLITS)} or 'all'")
        return self.subset(self.split == SPLITS[split])

    def validate(self, where: str = "<memory>") -> "ShapeDataset":
        """Raise ``DatasetError`` naming ``where`` for empty clouds, NaN or bad shapes."""
        p = self.points
        if p.ndim != 3 or p.shape[-1] != 3:
            raise DatasetError(f"{where}: points must have shape (S, N, 3), got {p.shape}")
        if p.shape[0] == 0:
            raise DatasetError(f"{where}: the dataset holds no clouds")
        if p.shape[1] == 0:
            raise DatasetError(f"{where}: the clouds are empty (0 points each)")
        n = p.shape[0]
        for field in ("up", "category", "name", "split"):
            if getattr(self, field).shape[0] != n:
                raise DatasetError(f"{where}: {field} has {getattr(self, field).shape[0]} rows, points has {n}")
        bad = ~np.isfinite(p).all(axis=(1, 2))
        if bad.any():
            idx = np.flatnonzero(bad)
            raise DatasetError(
                f"{where}: {bad.sum()} cloud(s) hold NaN or inf, e.g. index {idx[0]} ({self.name[idx[0]]})"
            )
        if not np.isfinite(self.up).all():
            raise DatasetError(f"{where}: up vectors hold NaN or inf")
        norms = np.linalg.norm(self.up, axis=-1)
        if np.any(np.abs(norms - 1.0) > 1e-3):
            raise DatasetError(f"{where}: up vectors must be unit length")
        degenerate = np.ptp(p, axis=1).max(axis=-1) <= 0
        if degenerate.any():
            i = int(np.flatnonzero(degenerate)[0])
            raise DatasetError(f"{where}: cloud {i} ({self.name[i]}) is a single point repeated")
        if self.category.min() < 0 or self.category.max() >= len(self.category_names):
            raise DatasetError(f"{where}: category index out of range of {len(self.category_names)} names")
        return self

    def summary(self) -> str:
        counts = np.bincount(self.category, minlength=len(self.category_names))
        per = ", ".join(f"{c}={k}" for c, k in zip(self.category_names, counts) if k)
        sp = np.bincount(self.split, minlength=3)
        return (
            f"{self.source}: {len(self)} clouds x {self.n_points} points, "
            f"train/val/test={sp[0]}/{sp[1]}/{sp[2]}, {per}"
        )


# ----------------------------------------------------------------------------- clouds


def normalize_cloud(points: np.ndarray) -> np.ndarray:
    """Centre on the centroid (the paper's mass centre) and scale to unit radius."""
    points = np.asarray(points, np.float64)
    c = points - points.mean(axis=0, keepdims=True)
    r = np.linalg.norm(c, axis=-1).max()
    if not np.isfinite(r) or r <= 0:
        raise DatasetError("cloud has zero extent")
    return (c / r).astype(np.float32)


def resample(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Resample a cloud to exactly ``n`` points: without replacement when it has enough."""
    m = points.shape[0]
    if m == 0:
        raise DatasetError("cannot resample an empty cloud")
    idx = rng.choice(m, size=n, replace=m < n)
    return points[idx]


# ----------------------------------------------------------------------------- splits


def split_by_name(names: Sequence[str], categories: np.ndarray = None, fractions=(0.8, 0.1, 0.1)) -> np.ndarray:
    """Deterministic split by shape name: 80 % train, 10 % val, 10 % test.

    A name's split depends on its stable hash (BLAKE2b) alone, never on the other names, the order
    of the rows or a random seed.  So every cloud of one name lands in one split, and a shape
    keeps its split in every dataset built from it (complete, partial and single-scan clouds of
    the procedural library, a collection built twice with different filters, ...): no test shape
    is ever trained on.  ``categories`` is accepted for the callers' convenience and not needed.
    """
    h = name_hash(names)
    return np.where(h < fractions[0], 0, np.where(h < fractions[0] + fractions[1], 1, 2)).astype(np.int8)


def name_hash(names: Sequence[str], salt: bytes = b"") -> np.ndarray:
    """Each name's stable hash (BLAKE2b, 8 bytes, ``salt``) as a float in [0, 1): the split's
    (no salt), or another selection independent of it (a salt of its own)."""
    return np.array([int.from_bytes(hashlib.blake2b(str(s).encode(), digest_size=8, salt=salt).digest(), "big")
                     for s in np.asarray(names).astype(str)], np.float64) / 2.0**64


def train_subset(ds: ShapeDataset, fraction: float) -> ShapeDataset:
    """``ds`` with only the training shapes whose name hashes below ``fraction`` (``name_hash``
    with its own salt, so independent of the split); validation and test clouds are all kept.  The
    same names are kept from every dataset of a collection (complete, partial, single scans)."""
    if not 0.0 < fraction <= 1.0:
        raise DatasetError(f"--train-fraction must be in (0, 1], got {fraction}")
    keep = (ds.split != 0) | (name_hash(ds.name, salt=b"subset") < fraction)
    if not (keep & (ds.split == 0)).any():
        raise DatasetError(f"{ds.source}: no training shape is left at --train-fraction {fraction}")
    return ds.subset(keep)


# ----------------------------------------------------------------------------- files


def atomic_write(path: str, write_fn, suffix: str = "") -> None:
    """Call ``write_fn(tmp_path)`` then rename onto ``path``: never a half-written file."""
    path = os.fspath(path)
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, prefix="." + os.path.basename(path) + ".", suffix=".tmp" + suffix)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
    try:
        write_fn(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def atomic_write_text(path: str, text: str) -> None:
    """Write ``text`` to ``path`` through ``atomic_write``."""
    def _w(tmp):
        with open(tmp, "w") as f:
            f.write(text)

    atomic_write(path, _w)


def save_dataset(ds: ShapeDataset, path: str) -> None:
    ds.validate(path)

    def _write(tmp):
        with open(tmp, "wb") as f:
            np.savez(
                f,
                points=ds.points,
                up=ds.up,
                category=ds.category,
                category_names=np.asarray(ds.category_names),
                name=ds.name,
                source=np.asarray(ds.source),
                split=ds.split,
                prerotated=np.asarray(ds.prerotated),
            )

    atomic_write(path, _write)


def load_dataset(path: str) -> ShapeDataset:
    path = os.fspath(path)
    if not os.path.exists(path):
        raise DatasetError(f"{path}: no such dataset file")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = {"points", "up", "category", "category_names", "name", "split"} - set(z.files)
            if missing:
                raise DatasetError(f"{path}: not a dataset file, missing keys {sorted(missing)}")
            ds = ShapeDataset(
                points=z["points"],
                up=z["up"],
                category=z["category"],
                category_names=list(z["category_names"]),
                name=z["name"],
                source=str(z["source"]) if "source" in z.files else os.path.basename(path),
                split=z["split"],
                prerotated=bool(z["prerotated"]) if "prerotated" in z.files else False,
            )
    except DatasetError:
        raise
    except Exception as e:  # zip/pickle/format errors
        raise DatasetError(f"{path}: cannot read dataset ({type(e).__name__}: {e})") from e
    return ds.validate(path)


def concat(datasets: Sequence[ShapeDataset], source: str) -> ShapeDataset:
    """Merge datasets, unifying category names."""
    names: list[str] = []
    for d in datasets:
        for c in d.category_names:
            if c not in names:
                names.append(c)
    cat = np.concatenate([np.asarray([names.index(d.category_names[i]) for i in d.category]) for d in datasets])
    if len({d.prerotated for d in datasets}) > 1:
        raise DatasetError("cannot concatenate prerotated and upright datasets")
    return ShapeDataset(
        points=np.concatenate([d.points for d in datasets]),
        up=np.concatenate([d.up for d in datasets]),
        category=cat,
        category_names=names,
        name=np.concatenate([d.name for d in datasets]),
        source=source,
        split=np.concatenate([d.split for d in datasets]),
        prerotated=datasets[0].prerotated,
    )
