"""Loaders that turn real shape collections into one ``ShapeDataset``, one module a collection.

``meshes``       the common part: ``MeshSource``, ``build_dataset``, ``load_mesh``, ``read_off``,
                 ``up_rotation``, ``BuildReport``; and ``load_folder`` (any folder of meshes)
``modelnet``     ModelNet (OFF meshes, the resampled text clouds, PointNet's HDF5 clouds),
                 ShapeNet, and the UprightRL release's HDF5 clouds
``sweethome3d``  the Sweet Home 3D furniture catalogs
``flightgear``   FlightGear's vehicle models (through ``upright_jax.data.ac3d``)
``zeroad``       0 A.D.'s buildings, vehicles, people, animals, plants and props (PMD meshes)
``warzone``      Warzone 2100's buildings, map features and vehicle bodies (PIE meshes)
``megaglest``    MegaGlest's units, buildings and map objects (G3D meshes)
``kicad``        KiCad's electronic parts (VRML meshes)

Axis conventions, as checked on the data (see each loader):

=============================  =======  ==================================================
collection                     stored   loader
=============================  =======  ==================================================
ModelNet10/40 aligned OFF      +Z up    as it is
ModelNet40 resampled / HDF5    +Y up    rotate +Y to +Z
ShapeNetCore v1 / v2           +Y up    rotate +Y to +Z
UprightRL HDF5                 y-up     swap the y and z columns (complete / partial files)
folder of meshes               declared rotate the declared axis to +Z
Sweet Home 3D                  +Y up    after ``modelRotation`` and the catalog size; rotate
FlightGear ``.ac``             +Y up    X along the fuselage, Z the wing span; rotate
0 A.D. PMD                     +Y up    mirrored by the engine: x negated; rotate
Warzone 2100 PIE               +Y up    rotate
MegaGlest G3D                  +Y up    rotate (first frame of the standing animation)
KiCad VRML                     +Z up    as it is (the board is the XY plane)
=============================  =======  ==================================================

Everything is importable from here (``from upright_jax.data.loaders import load_modelnet``);
``LOADERS`` maps the data CLI's ``--source`` names to the loaders.
"""

from .zeroad import ZA_DEFAULT, ZA_ENV, ZA_HELP, category_of, load_zeroad, read_pmd, variant_group, zeroad_sources
from .megaglest import MG_ENV, MG_HELP, load_megaglest, megaglest_sources, read_g3d
from .kicad import KI_ENV, KI_HELP, kicad_sources, load_kicad, read_wrl
from .warzone import WZ_ENV, WZ_HELP, load_warzone, read_pie, warzone_sources
from .flightgear import FG_DEFAULT, FG_ENV, FG_EXCLUDE_OBJECTS, FG_HELP, flightgear_roots, load_flightgear
from .meshes import (
    MESH_EXTENSIONS,
    BuildReport,
    MeshSource,
    SkippedMeshWarning,
    build_dataset,
    check_mesh,
    load_folder,
    load_mesh,
    mesh_rng,
    read_off,
    up_rotation,
)
from .modelnet import (
    PAPER_SPLIT_N,
    SHAPENET_SYNSETS,
    load_modelnet,
    load_modelnet_h5,
    load_modelnet_resampled,
    load_shapenet,
    load_uprightrl_h5,
)
from .sweethome3d import (  # _sh3d_entries: the tests read catalog entries with it
    SH3D_DEFAULT,
    SH3D_ENV,
    SH3D_HELP,
    _sh3d_entries,  # noqa: F401
    load_sweethome3d,
    parse_properties,
    sweethome3d_model,
    sweethome3d_roots,
)

__all__ = [
    "SkippedMeshWarning", "MeshSource", "BuildReport", "up_rotation", "read_off", "load_mesh",
    "check_mesh", "build_dataset", "load_modelnet", "load_modelnet_resampled", "load_modelnet_h5",
    "load_shapenet", "load_uprightrl_h5", "load_folder", "load_sweethome3d", "load_flightgear",
    "SHAPENET_SYNSETS", "PAPER_SPLIT_N", "parse_properties", "sweethome3d_model", "sweethome3d_roots",
    "flightgear_roots", "mesh_rng", "MESH_EXTENSIONS", "SH3D_ENV", "SH3D_DEFAULT", "SH3D_HELP", "FG_ENV",
    "FG_DEFAULT", "FG_HELP", "FG_EXCLUDE_OBJECTS", "LOADERS",
    "ZA_DEFAULT", "ZA_ENV", "ZA_HELP", "category_of", "load_zeroad", "read_pmd", "variant_group", "zeroad_sources",
    "WZ_ENV", "WZ_HELP", "load_warzone", "read_pie", "warzone_sources",
    "MG_ENV", "MG_HELP", "load_megaglest", "megaglest_sources", "read_g3d",
    "KI_ENV", "KI_HELP", "kicad_sources", "load_kicad", "read_wrl",
]

#: the CLI's sources (procedural is handled by the CLI itself)
LOADERS = {
    "modelnet": load_modelnet,
    "modelnet-resampled": load_modelnet_resampled,
    "modelnet-h5": load_modelnet_h5,
    "shapenet": load_shapenet,
    "uprightrl-h5": load_uprightrl_h5,
    "folder": load_folder,
    "sweethome3d": load_sweethome3d,
    "flightgear": load_flightgear,
    "zeroad": load_zeroad,
    "warzone": load_warzone,
    "megaglest": load_megaglest,
    "kicad": load_kicad,
}
