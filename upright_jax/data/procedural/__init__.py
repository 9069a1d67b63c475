"""A procedural library of upright meshes: 16 categories, several structural variants each.

Every mesh is built upright by construction: +Z is up and the object rests on the plane z = 0
(its lowest vertex is at z = 0).  The hanging lamps (``pendant``, ``chandelier``) follow the same
z = 0 convention for their lowest point, but they are held from above: a cord or chain runs up to
a ceiling canopy at the top of the mesh.

Shapes vary the way real objects do: every category has several structural variants (a chair can
be a four-legged dining chair, an armchair, a stool, an office chair on a star base, a sled or
cantilever chair or a rocking chair), random optional parts (arms, stretchers, drawers, cushions,
masts, landing gear ...), a random number of parts (seats, drawers, shelves, engines, spokes ...)
and random proportions over realistic ranges.  The meshes are low-poly (cylinders with 8 to 24
sections) and are assembled from simple parts (boxes, frustums, lathes, lofts, swept tubes,
tori, ellipsoids) concatenated into one triangle soup; no boolean operations.

Modules
-------
``mesh_kit``    the ``Mesh`` builder, its primitives, profiles and sweeps; rotations
``furniture``   chair, table, cabinet, couch
``vehicles``    car, plane, bicycle
``watercraft``  watercraft (boats and ships)
``lamps``       lamp (standing and hanging)
``vessels``     cup, mug, bottle, bathtub
``living``      fruit, dog, person
``library``     the category registry, seeds, variants, ``make_mesh``, ``build_procedural``
``montage``     the montage renderer
``__main__``    the CLI

To add a category: write its generator ``_thing(r, v, m)`` in a family module (``r`` draws the
randomness, ``v`` is the variant, ``m`` the ``Mesh`` to add parts to), list it in that module's
``GENERATORS``, and add the category and its weighted variants to ``library`` (at the end of
``CATEGORIES``, so that the labels of the others stay; bump ``LIBRARY_VERSION``).

API
---
``CATEGORIES``                      the 16 category names, in order
``VARIANTS``                        ``{category: (variant names ...)}``
``variant_of(category, seed)``      the structural variant ``make_mesh`` builds for these args
``is_hanging(category, seed)``      True for lamps hanging from the ceiling
``make_mesh(category, seed)``       a ``trimesh.Trimesh``, deterministic per (category, seed)
``shape_seed(seed, k)``             the mesh seed of shape ``k`` of a category in a dataset
``build_procedural(n_shapes, ...)`` a ``ShapeDataset`` of point clouds (multiprocessing, tqdm)
``render_montage(out_png, ...)``    a shaded grid, one row per category

``python -m upright_jax.data.procedural --montage assets/montage.png`` writes the montage and
``--build out.npz --n-shapes N`` writes a dataset.
"""

from .library import (
    CATEGORIES,
    HANGING,
    LIBRARY_VERSION,
    VARIANTS,
    build_procedural,
    is_hanging,
    make_mesh,
    shape_seed,
    variant_of,
)
from .living import DOG_BREEDS
from .mesh_kit import Mesh, rx, ry, rz
from .montage import montage_seeds, render_montage

__all__ = ["CATEGORIES", "DOG_BREEDS", "HANGING", "LIBRARY_VERSION", "VARIANTS", "Mesh", "build_procedural",
           "is_hanging", "make_mesh", "montage_seeds", "render_montage", "rx", "ry", "rz", "shape_seed",
           "variant_of"]
