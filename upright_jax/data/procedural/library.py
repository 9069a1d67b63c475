"""The library itself: the category registry, seeds and variants, ``make_mesh`` and
``build_procedural``.

``CATEGORIES`` lists the 16 categories in order (a category's index is its label);
``_VARIANT_WEIGHTS`` gives each category's structural variants and their weights, and the
variant is the first draw of a shape's generator.  A shape is deterministic per
(category, seed): ``_rng_for`` seeds one generator from both, and the family modules
(``furniture``, ``vehicles``, ``watercraft``, ``lamps``, ``vessels``, ``living``) draw from it.
``LIBRARY_VERSION`` keys the cached datasets (``sources.get_dataset``): bump it when the shapes
change.
"""

from __future__ import annotations

import multiprocessing as mp
import sys
import warnings

import numpy as np
import trimesh

from .. import scans
from ..dataset import DatasetError, ShapeDataset, split_by_name
from . import furniture, lamps, living, vehicles, vessels, watercraft
from .living import DOG_BREEDS
from .mesh_kit import Mesh


# Bump when the shapes change: the cached datasets are keyed by it.
LIBRARY_VERSION = 3


CATEGORIES: list[str] = [
    "plane", "cabinet", "car", "chair", "lamp", "couch", "table", "watercraft",
    "bathtub", "bicycle", "cup", "dog", "fruit", "person", "bottle", "mug",
]


# (variant, weight) per category; the variant is the first draw of the shape's generator.
_VARIANT_WEIGHTS: dict[str, tuple[tuple[str, float], ...]] = {
    "plane": (("airliner", 3), ("fighter", 2), ("propeller", 2), ("glider", 1), ("bizjet", 1), ("cargo", 1)),
    "cabinet": (("wardrobe", 2), ("drawer_chest", 2), ("bookshelf", 2), ("sideboard", 2), ("nightstand", 1),
                ("kitchen", 1)),
    "car": (("sedan", 3), ("hatchback", 2), ("suv", 2), ("pickup", 1), ("van", 1), ("sports", 1),
            ("box_truck", 1)),
    "chair": (("four_leg", 3), ("armchair", 2), ("stool", 2), ("office", 2), ("sled", 1), ("rocking", 1)),
    "lamp": (("floor", 2), ("torchiere", 1), ("arc", 1), ("desk", 2), ("table", 2), ("pendant", 2),
             ("chandelier", 1)),
    "couch": (("sofa", 3), ("sectional", 2), ("armless", 1), ("rolled_arm", 1), ("chaise", 1)),
    "table": (("dining", 3), ("round_pedestal", 2), ("trestle", 1), ("coffee", 2), ("desk", 2), ("side", 1)),
    "watercraft": (("canoe", 1), ("rowboat", 1), ("sailboat", 2), ("motorboat", 2), ("cargo_ship", 1),
                   ("cruise_ship", 1), ("warship", 1)),
    "bathtub": (("clawfoot", 2), ("built_in", 2), ("pedestal", 1), ("corner", 1), ("slipper", 1)),
    "bicycle": (("road", 2), ("mountain", 2), ("city", 2), ("bmx", 1), ("tandem", 1), ("kids", 1)),
    "cup": (("paper", 2), ("teacup", 2), ("espresso", 1), ("tumbler", 1), ("stemmed", 1)),
    "dog": (("standing", 3), ("sitting", 2), ("lying", 1)),
    "fruit": (("apple", 2), ("pear", 2), ("orange", 2), ("banana", 2), ("grapes", 1), ("pineapple", 1)),
    "person": (("standing", 2), ("walking", 2), ("waving", 1), ("arms_up", 1), ("hands_on_hips", 1),
               ("t_pose", 1), ("holding", 1)),
    "bottle": (("wine", 2), ("water", 2), ("beer", 1), ("jug", 1), ("erlenmeyer", 1), ("hip_flask", 1)),
    "mug": (("classic", 3), ("barrel", 1), ("tapered", 1), ("stein", 1), ("travel", 1), ("camp", 1)),
}
VARIANTS: dict[str, tuple[str, ...]] = {c: tuple(n for n, _ in v) for c, v in _VARIANT_WEIGHTS.items()}
HANGING: dict[str, frozenset] = {"lamp": frozenset({"pendant", "chandelier"})}


# ============================================================================ randomness


class _Rand:
    """Thin wrapper over a numpy Generator with the draws the generators use."""

    __slots__ = ("g",)

    def __init__(self, g: np.random.Generator):
        self.g = g

    def u(self, a: float, b: float) -> float:
        return a + (b - a) * float(self.g.random())

    def i(self, a: int, b: int) -> int:  # inclusive
        return int(self.g.integers(a, b + 1))

    def p(self, q: float) -> bool:
        return float(self.g.random()) < q

    def pick(self, seq, w=None):
        if w is None:
            return seq[int(self.g.integers(len(seq)))]
        w = np.asarray(w, float)
        return seq[int(self.g.choice(len(seq), p=w / w.sum()))]

    def sign(self) -> float:
        return 1.0 if self.g.random() < 0.5 else -1.0


def _rng_for(category: str, seed: int) -> _Rand:
    if category not in CATEGORIES:
        raise ValueError(f"unknown category {category!r}; expected one of {CATEGORIES}")
    ci = CATEGORIES.index(category)
    ss = np.random.SeedSequence([0x5A9E, ci, int(seed) % (1 << 64)])
    return _Rand(np.random.default_rng(ss))


def _draw_variant(category: str, r: _Rand) -> str:
    names, weights = zip(*_VARIANT_WEIGHTS[category])
    return r.pick(names, weights)


def variant_of(category: str, seed: int) -> str:
    """The structural variant that ``make_mesh(category, seed)`` builds (dogs: ``pose-breed``)."""
    r = _rng_for(category, seed)
    v = _draw_variant(category, r)
    if category == "dog":
        return f"{v}-{r.pick(DOG_BREEDS)}"
    return v


def is_hanging(category: str, seed: int) -> bool:
    """True for lamps that hang from the ceiling (cord up, shade and bulb at the bottom)."""
    return variant_of(category, seed).split("-")[0] in HANGING.get(category, ())


def shape_seed(seed: int, k: int) -> int:
    """Mesh seed of shape ``k`` (within its category) of a dataset built with ``seed``."""
    return int(np.random.SeedSequence([0xB01D, int(seed) % (1 << 64), int(k)]).generate_state(1, np.uint64)[0] >> 1)


# ============================================================================ meshes and datasets

# category -> generator(r, v, m): draws from ``r`` and adds the parts of variant ``v`` to ``m``
_GENERATORS = {**furniture.GENERATORS, **vehicles.GENERATORS, **watercraft.GENERATORS, **lamps.GENERATORS,
               **vessels.GENERATORS, **living.GENERATORS}
assert sorted(_GENERATORS) == sorted(CATEGORIES) == sorted(_VARIANT_WEIGHTS)


def make_mesh(category: str, seed: int) -> trimesh.Trimesh:
    """The upright mesh (``+Z`` up, lowest point at z = 0, centred in x/y) of (category, seed)."""
    r = _rng_for(category, seed)
    v = _draw_variant(category, r)
    m = Mesh()
    _GENERATORS[category](r, v, m)  # the dog draws its breed next (living.DOG_BREEDS)
    return m.build()


def _shape_job(args):
    """Worker: one mesh -> one cloud.  Top level so that spawned processes can import it."""
    ci, _k, mesh_seed, cloud_seed, n_points, scan, scan_params = args
    mesh = make_mesh(CATEGORIES[ci], mesh_seed)
    rng = np.random.default_rng(cloud_seed)
    try:
        pts, up = scans.make_cloud(mesh, scan, n_points, rng, up=(0.0, 0.0, 1.0), **scan_params)
    except DatasetError as e:  # e.g. a scan that sees too little of a thin shape: skipped, reported
        return str(e)
    return np.asarray(pts, np.float32), np.asarray(up, np.float32)


def _spawn_safe_main() -> bool:
    """Spawned workers re-import ``__main__`` from its file; that fails for ``python - < script``."""
    import os

    f = getattr(sys.modules.get("__main__"), "__file__", None)
    return f is None or os.path.exists(f)


def build_procedural(n_shapes: int, n_points: int = 2048, seed: int = 0, scan: str = "complete",
                     workers: int = 2, progress: bool = True, **scan_params) -> ShapeDataset:
    """``n_shapes`` clouds spread round-robin over ``CATEGORIES``.

    Shape ``k`` of category ``c`` is named ``f"{c}_{seed}_{k:05d}"`` and built by
    ``make_mesh(c, shape_seed(seed, k))``; its cloud comes from ``scans.make_cloud`` with a
    per-shape generator, so the result does not depend on ``workers``.
    """
    if n_shapes <= 0:
        raise ValueError("n_shapes must be positive")
    jobs, names, cats = [], [], []
    for i in range(n_shapes):
        ci, k = i % len(CATEGORIES), i // len(CATEGORIES)
        c = CATEGORIES[ci]
        names.append(f"{c}_{seed}_{k:05d}")
        cats.append(ci)
        cloud_seed = np.random.SeedSequence([0xC10D, int(seed) % (1 << 64), ci, k])
        jobs.append((ci, k, shape_seed(seed, k), cloud_seed, n_points, scan, dict(scan_params)))
    points = np.empty((n_shapes, n_points, 3), np.float32)
    ups = np.empty((n_shapes, 3), np.float32)
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover
        tqdm = None
    bar = tqdm(total=n_shapes, unit="shape", disable=not progress, desc=f"procedural {scan}", smoothing=0.05, mininterval=0.5,
               dynamic_ncols=True) if tqdm is not None else None
    if workers > 1 and not _spawn_safe_main():
        workers = 1  # spawned workers would try to re-run an unreadable __main__ (python - < script)
    ok = np.ones(n_shapes, bool)

    def _take(i, res):
        if isinstance(res, str):
            ok[i] = False
            warnings.warn(f"procedural shape {names[i]} skipped: {res}", stacklevel=3)
        else:
            points[i], ups[i] = res
        if bar is not None:
            bar.update(1)

    try:
        if workers <= 1:
            for i, res in enumerate(map(_shape_job, jobs)):
                _take(i, res)
        else:
            ctx = mp.get_context("spawn")  # never fork a process that may hold JAX/XLA threads
            chunk = max(1, min(32, n_shapes // (workers * 8)))
            with ctx.Pool(workers) as pool:
                for i, res in enumerate(pool.imap(_shape_job, jobs, chunksize=chunk)):
                    _take(i, res)
    finally:
        if bar is not None:
            bar.close()
    if not ok.all():
        print(f"procedural {scan}: skipped {int((~ok).sum())} of {n_shapes} shapes (see warnings)", file=sys.stderr)
        points, ups = points[ok], ups[ok]
        names = [n for n, keep in zip(names, ok) if keep]
        cats = [c for c, keep in zip(cats, ok) if keep]
    if not names:
        raise DatasetError(f"procedural {scan}: every shape failed")
    cats = np.asarray(cats, np.int32)
    ds = ShapeDataset(points=points, up=ups, category=cats, category_names=list(CATEGORIES), name=np.asarray(names),
                      source="procedural", split=split_by_name(names, cats), prerotated=(scan == "single"))
    return ds.validate("procedural")
