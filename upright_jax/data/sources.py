"""Where a config's data comes from: one source, or a weighted mixture of several.

This module stands above the rest of ``upright_jax.data``: it imports ``dataset`` (the interface
and the file format), ``procedural`` (the built-in library) and nothing imports it back from there.

A *source* is ``"procedural"`` (the built-in library, built once and cached under
``cache_dir()``), a dataset name (``"sh3d"`` resolves to ``data/sh3d.npz``), or a path to a
``.npz`` file.  A config's ``data`` section names one source (``data.source``), or a mixture
(``data.mixture``): a list of entries such as

    {"source": "procedural", "scan": "partial", "weight": 1.0}
    {"source": "sh3d", "weight": 2.0}

A weight of 0 keeps a source out of training but in the mixture's validation split (to choose
checkpoints on a collection the model never trains on).  Each entry may set any key of the ``data`` section (``scan``, ``n_shapes``, ...); the rest come
from the section itself.  Training draws a source with probability proportional to its weight,
then a shape of that source uniformly (``Pool.weights``).  Every source keeps its own train, val
and test splits, which are by shape name (``dataset.split_by_name``), so a test shape of any
source is never trained on.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Sequence

import numpy as np

from .dataset import DatasetError, ShapeDataset, concat, load_dataset, save_dataset

MIXTURE_KEYS = ("source", "weight", "scan", "n_shapes", "stored_points", "library_seed", "label")


def cache_dir() -> str:
    return os.environ.get("UPRIGHT_JAX_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "upright_jax"))


def resolve_source(source: str) -> str:
    """A path to a ``.npz`` or a dataset name (``sh3d`` → ``data/sh3d.npz``) → the file path."""
    if source.endswith(".npz") or os.path.sep in source:
        return source
    for d in ("data", os.path.join(os.path.dirname(__file__), "..", "..", "data"), cache_dir()):
        p = os.path.join(d, f"{source}.npz")
        if os.path.exists(p):
            return os.path.abspath(p)
    raise DatasetError(
        f"dataset {source!r} not found (looked for data/{source}.npz and {cache_dir()}/{source}.npz); "
        f"build it first, e.g. `python -m upright_jax.data build --source {source} --out data/{source}.npz`"
    )


def get_dataset(data_cfg: dict, progress: bool = True) -> ShapeDataset:
    """The dataset one source names: the built-in procedural library (built once, then cached) or a file."""
    if data_cfg["source"] != "procedural":
        return load_dataset(resolve_source(data_cfg["source"]))
    from . import procedural

    key = (f"procedural-v{procedural.LIBRARY_VERSION}-{data_cfg['scan']}-{data_cfg['n_shapes']}"
           f"-{data_cfg['stored_points']}-{data_cfg['library_seed']}")
    path = os.path.join(cache_dir(), key + ".npz")
    if os.path.exists(path):
        return load_dataset(path)
    ds = procedural.build_procedural(int(data_cfg["n_shapes"]), int(data_cfg["stored_points"]),
                                     seed=int(data_cfg["library_seed"]), scan=data_cfg["scan"],
                                     progress=progress)
    save_dataset(ds, path)
    return ds


def named_source(data_cfg: dict, name: str) -> dict:
    """The ``data`` section of one named source, for testing on it: ``procedural`` (complete
    clouds of the library at the config's size), ``procedural_partial`` / ``procedural_single``, a
    dataset name or a path.  The config's mixture is dropped."""
    cfg = {**data_cfg, "source": name, "mixture": []}
    if name == "procedural":
        cfg["scan"] = "complete"
    elif name.startswith("procedural_"):
        cfg.update(source="procedural", scan=name.split("_", 1)[1])
    return cfg


# ----------------------------------------------------------------------------- mixtures


def mixture_entries(data_cfg: dict) -> list[dict]:
    """The sources a ``data`` section names, each a full ``data``-like dict with a weight and a
    label.  Without ``data.mixture`` that is ``data.source`` alone, with weight 1."""
    raw = data_cfg.get("mixture") or []
    base = {k: v for k, v in data_cfg.items() if k not in ("mixture",)}
    if not raw:
        e = dict(base, weight=1.0)
        e["label"] = _label(e)
        return [e]
    out = []
    for i, item in enumerate(raw):
        if not isinstance(item, dict) or "source" not in item:
            raise DatasetError(f"data.mixture[{i}] must be a mapping with a 'source', got {item!r}")
        unknown = sorted(set(item) - set(MIXTURE_KEYS))
        if unknown:
            raise DatasetError(f"data.mixture[{i}]: unknown key(s) {unknown}; valid: {list(MIXTURE_KEYS)}")
        e = dict(base, weight=1.0)
        e.update(item)
        w = e["weight"]
        if not isinstance(w, (int, float)) or isinstance(w, bool) or not np.isfinite(w) or w < 0:
            raise DatasetError(f"data.mixture[{i}]: weight must be a number >= 0, got {w!r}")
        e["label"] = str(item.get("label") or _label(e))
        out.append(e)
    if not any(e["weight"] > 0 for e in out):
        raise DatasetError("data.mixture: every weight is 0; at least one source must be trained on")
    labels = [e["label"] for e in out]
    if len(set(labels)) != len(labels):
        raise DatasetError(f"data.mixture: two entries share a label ({labels}); give each a 'label'")
    return out


def _label(e: dict) -> str:
    if e["source"] == "procedural":
        return f"procedural_{e['scan']}"
    return os.path.splitext(os.path.basename(str(e["source"])))[0]


@dataclasses.dataclass
class Pool:
    """The clouds of one split of a mixture, with what the sampler needs.

    ``dataset`` is every source's split concatenated (clouds resampled to one size);
    ``source_index[i]`` is the mixture entry of cloud ``i``; ``weights[i]`` is the probability of
    drawing cloud ``i`` (a source's weight spread evenly over its clouds; sums to 1)."""

    dataset: ShapeDataset
    source_index: np.ndarray  # (S,) int32
    weights: np.ndarray  # (S,) float32
    labels: list[str]
    source_weights: np.ndarray  # (K,) the entries' weights, normalised; 0 where a split is empty

    def __len__(self) -> int:
        return len(self.dataset)

    def select(self, labels: Sequence[str]) -> "Pool":
        """The clouds of the named sources only (for validation on some of them)."""
        unknown = sorted(set(labels) - set(self.labels))
        if unknown:
            raise DatasetError(f"unknown mixture source(s) {unknown}; the mixture has {self.labels}")
        keep = np.isin(self.source_index, [self.labels.index(x) for x in labels])
        return _pool(self.dataset.subset(keep), self.source_index[keep], self.labels,
                     np.where(np.isin(np.arange(len(self.labels)), [self.labels.index(x) for x in labels]),
                              self.source_weights, 0.0))


def _pool(ds: ShapeDataset, source_index: np.ndarray, labels: list[str], raw_weights) -> Pool:
    counts = np.bincount(source_index, minlength=len(labels))
    w = np.where(counts > 0, np.asarray(raw_weights, np.float64), 0.0)
    if not w.sum() > 0:
        return Pool(ds, source_index.astype(np.int32), np.zeros(len(ds), np.float32), labels, w)
    w = w / w.sum()
    per = np.where(counts > 0, w / np.maximum(counts, 1), 0.0)[source_index]
    return Pool(ds, source_index.astype(np.int32), (per / per.sum()).astype(np.float32), labels, w)


def _fit_points(ds: ShapeDataset, n: int, seed: int) -> ShapeDataset:
    """Clouds resampled to ``n`` points each (a seeded subset, or repeats when a cloud has fewer)."""
    if ds.n_points == n:
        return ds
    rng = np.random.default_rng(seed)
    m = ds.n_points
    idx = np.stack([rng.choice(m, n, replace=m < n) for _ in range(len(ds))])
    return dataclasses.replace(ds, points=np.take_along_axis(ds.points, idx[..., None], axis=1))


def load_mixture(data_cfg: dict, progress: bool = True) -> tuple[list[dict], list[ShapeDataset]]:
    """Every entry of the mixture and its whole dataset, clouds resampled to ``data.stored_points``.

    In a mixture, prerotated clouds (single scans) are given a fresh rotation like the others:
    under sphere rotations the composed pose is still uniform."""
    entries = mixture_entries(data_cfg)
    n = int(data_cfg["stored_points"])
    parts = []
    for k, e in enumerate(entries):
        ds = get_dataset(e, progress=progress)
        if len(entries) > 1:
            ds = _fit_points(ds, n, seed=k)
            ds = dataclasses.replace(ds, prerotated=False)
        parts.append(ds)
    return entries, parts


def make_pool(entries: list[dict], parts: list[ShapeDataset], split: str) -> Pool:
    """One split (``train``/``val``/``test``/``all``) of a loaded mixture as a ``Pool``."""
    sel = [p.select_split(split) for p in parts]
    labels = [e["label"] for e in entries]
    if len(parts) == 1:
        ds = sel[0]
    else:
        nonempty = [s for s in sel if len(s)]
        if not nonempty:
            raise DatasetError(f"mixture {labels}: the {split} split is empty in every source")
        ds = concat(nonempty, source="+".join(labels))
    index = np.concatenate([np.full(len(s), k, np.int32) for k, s in enumerate(sel)])
    return _pool(ds, index, labels, [e["weight"] for e in entries])


def check_disjoint(parts: Sequence[ShapeDataset]) -> None:
    """Raise if a shape name sits in two different splits, within a source or across sources
    (the same mesh built twice, say complete and partial clouds of Sweet Home 3D)."""
    seen: dict[str, int] = {}
    for p in parts:
        for name, sp in zip(p.name.tolist(), p.split.tolist()):
            if seen.setdefault(name, sp) != sp:
                raise DatasetError(f"shape {name!r} of {p.source} is in two splits ({seen[name]} and {sp})")
