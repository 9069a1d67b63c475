"""Stand a folder of meshes and scans upright with the shipped model (``assets/models/orient``, the
direction classifier) or any other (``--checkpoint``: ``assets/models/orient_agent``, the full-sphere
agent; ``assets/models/orient_tilted``, the hemisphere agent; a training run).

    python -m upright_jax.orient INPUT... --out DIR [--checkpoint CKPT] [--up z|y]
           [--roughly-upright z|y | --axis-aligned] [--tta K] [--report report.json] [--suffix S] [--split] [--rest-on-ground]
           [--dry-run] [--write-alternatives] [--shard K/N]

Python API::

    from upright_jax.orient import Orienter, orient_points, orient_mesh, orient_files
    o = Orienter(tta=4)                    # the shipped models; load once, reuse
    r = o.orient_points(points)            # OrientResult: up, rotation, tilt_deg, confidence, p_correct,
                                           # alternatives (the classifier's next answers), ...
    upright = r.apply(points)
    mesh2, r = o.orient_mesh(mesh)         # a rotated copy of a trimesh.Trimesh
    report = orient_files(["scans/"], "out/", orienter=o)

The module-level ``orient_points`` / ``orient_mesh`` load the default model on first use (or take
``orienter=``).  Clouds from many files go through one jitted, vmapped rollout in fixed-size
batches (the last one padded), so a folder of any size compiles once.
"""

from .core import (  # noqa: F401
    REPORT_KEYS,
    UPRIGHT_DEG,
    OrientError,
    Orienter,
    OrientResult,
    check_points,
    default_checkpoint,
    discover,
    orient_files,
    summary_line,
    write_report,
)
from .fileio import SUPPORTED, InputError, read_document  # noqa: F401
from .geometry import pca_up, rotation_to  # noqa: F401
from .predict import FixedUp, FunctionPredictor  # noqa: F401

__all__ = ["REPORT_KEYS", "SUPPORTED", "UPRIGHT_DEG", "FixedUp", "FunctionPredictor", "InputError", "OrientError",
           "OrientResult", "Orienter", "check_points", "default_checkpoint", "discover", "orient_files", "orient_mesh",
           "orient_points", "pca_up", "read_document", "rotation_to", "summary_line", "write_report"]

_DEFAULT: dict = {}


def _get(orienter=None, **kw):
    if orienter is not None:
        return orienter
    key = tuple(sorted(kw.items()))
    if key not in _DEFAULT:
        _DEFAULT[key] = Orienter(**kw)
    return _DEFAULT[key]


def orient_points(points, orienter=None, **kw) -> OrientResult:
    """Orient one (N, 3) point cloud; ``kw`` go to ``Orienter`` (checkpoint, tta, up, ...)."""
    return _get(orienter, **kw).orient_points(points)


def orient_mesh(mesh, orienter=None, rest_on_ground: bool = False, **kw):
    """Orient a ``trimesh.Trimesh``: ``(rotated copy, OrientResult)``."""
    return _get(orienter, **kw).orient_mesh(mesh, rest_on_ground=rest_on_ground)
