"""The ``Orienter``: sample clouds, run a predictor in fixed-size batches, turn the answers into
rotations, and orient whole folders of files (``orient_files``)."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

from . import geometry as G
from ..config import default_checkpoint  # the tool's default model, shared with eval
from .fileio import SUPPORTED, InputError, read_document

#: a predicted tilt below this is "already upright": the file is left unrotated
UPRIGHT_DEG = 2.0
#: the confidence of a planar cloud is multiplied by this (a plane has two candidate ups)
PLANE_CONFIDENCE = 0.5
REPORT_KEYS = ("input", "output", "up", "rotation", "tilt_deg", "confidence", "p_correct", "alternatives", "steps",
               "seconds", "already_upright", "axis_frame", "error")
#: a calibrated answer below this probability of being right is counted as one to check by hand
CHECK_BELOW = 0.5
#: the next answers a direction classifier names (``OrientResult.alternatives``), and how far apart
ALTERNATIVES = 2
ALTERNATIVE_SEPARATION_DEG = 45.0


class OrientError(RuntimeError):
    """A problem with the command as a whole (missing checkpoint, a refused --out, no files)."""


@dataclasses.dataclass
class OrientResult:
    """What the tool decided for one cloud, mesh or file.

    ``up``: the predicted up, a unit vector in the input's own frame.  ``rotation``: the 3×3
    rotation applied (``p' = R p``; exactly the identity when ``already_upright``).  ``tilt_deg``:
    the angle between ``up`` and the target axis.  ``confidence`` in [0, 1].  ``p_correct``: the
    probability that ``up`` is within 15° of the truth, from the model's calibration of this
    confidence on validation clouds (``predict.Calibration``), or None where the model has none for
    the way it is run.  ``steps``: the turns
    the agent took (on the unspun TTA copy).  ``translation``: added after the rotation (non-zero
    only with ``rest_on_ground``, or for a part under ``split``, which turns about its own centre).
    ``alternatives``: for a direction classifier, its next answers, most probable first, each
    ``{"up", "rotation", "mass"}`` at least 45° from ``up`` and from each other (``mass``: the
    model's probability near that up, averaged over the TTA copies; not calibrated); for a planar
    input, the plane's other side (``mass`` None); empty for other models.  ``axis_frame``: the
    input's own frame was evidence that its up is a coordinate axis (``geometry.axis_evidence``),
    so the answer was chosen among the six signed axes, as ``--axis-aligned`` does.
    """

    up: np.ndarray
    rotation: np.ndarray
    tilt_deg: float
    confidence: float
    steps: int
    already_upright: bool
    p_correct: float | None = None
    planar: bool = False
    translation: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    extra: dict = dataclasses.field(default_factory=dict)
    alternatives: list = dataclasses.field(default_factory=list)
    axis_frame: bool = False

    @property
    def transform(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.rotation, self.translation
        return T

    def apply(self, points: np.ndarray) -> np.ndarray:
        """The points (N, 3) with the rotation (and translation) applied."""
        return np.asarray(points, np.float64) @ self.rotation.T + self.translation


def check_points(points: np.ndarray, what: str = "points"):
    """Raise ``InputError`` for no points, NaN/inf, fewer than 3 distinct points or a line.
    Returns ``(kind, plane_normal)`` (``kind`` is "solid" or "plane")."""
    p = np.asarray(points)
    if p.ndim != 2 or p.shape[-1] != 3:
        raise InputError(f"expected {what} of shape (N, 3), got {p.shape}")
    if len(p) == 0:
        raise InputError(f"no {what} (empty)")
    bad = ~np.isfinite(p).all(axis=1)
    if bad.any():
        raise InputError(f"holds NaN or inf ({int(bad.sum())} of {len(p)} {what})")
    kind, normal = G.shape_kind(p)
    if kind == "few":
        raise InputError(f"degenerate: fewer than 3 distinct {what}")
    if kind == "line":
        raise InputError(f"degenerate: all {what} lie on a line (no up direction)")
    return kind, normal


class Orienter:
    """A loaded model (or any predictor) and the geometry around it.

    ``predictor``: a callable as described in ``predict`` (``FixedUp`` in tests); None loads
    ``checkpoint`` (default: the shipped ``assets/models/orient``) as a ``ModelPredictor`` with
    ``tta`` copies.  ``up``: the target axis, ``"z"`` or ``"y"``.  ``batch_size``: clouds per call of
    the compiled function (the last batch is padded, so a folder compiles once).

    ``roughly_upright``: ``"z"`` or ``"y"`` for inputs known to be tilted by less than 90° from that
    axis of their own frame (scans and models that are tilted, never upside down).  The clouds are
    turned so that this axis is +z before the model sees them, and the model's first guess is kept
    to the upper half (``eval.coarse = "axis_upper"``); the answers are turned back.  Without a
    ``checkpoint`` it loads what the shipped model's ``defaults.json`` names
    (``config.default_checkpoint``; since 2026-12-17 the shipped classifier itself, its
    distribution kept to the upper half, which beat the hemisphere agent ``orient_tilted`` on the
    validation splits).  The model must be a direction classifier, have its axis head as first
    guess, or have been trained under the paper's hemisphere rotations, for which +z is already
    the prior.

    ``axis_aligned``: every input's up is one of the six signed axes of its own frame; the answer is
    chosen among them (``choose_among_axes``), so the turn is exact.  It needs a direction
    classifier and excludes ``roughly_upright``.

    ``frame_evidence`` (default, any-pose mode only): an input whose own frame says that its up is
    one of its coordinate axes (``geometry.axis_evidence``: much of a mesh's area faces the axes, or
    its principal axes lie on them; most modelled files as they come, exported +Y or +Z up, on a side
    or upside down) gets the model's choice among the six signed axes, as ``axis_aligned`` gives
    every input; any other input the free answer.  Both come from the same network pass.

    ``ranker``: the candidate ranker's folder (``predict.CandidatePredictor``; ``""`` for the
    shipped ``assets/models/candidates``) instead of the classifier's own answer; ``checkpoint`` is
    then the classifier it reads, and ``tta`` the copies of the classifier's answer among its features.

    ``calibration``: the model folder's fit for this mode and TTA (``predict.load_calibration``),
    which turns each confidence into ``p_correct``; None without one (and ``axis_calibration``, the
    axis-aligned fit, for the inputs ``frame_evidence`` turns among the axes).
    """

    def __init__(self, predictor=None, *, checkpoint: str | None = None, which: str = "best", tta: int = 4,
                 up: str = "z", batch_size: int = 16, seed: int = 0, upright_deg: float = UPRIGHT_DEG,
                 roughly_upright: str | None = None, axis_aligned: bool = False, alternatives: int = ALTERNATIVES,
                 frame_evidence: bool = True, ranker: str | None = None):
        if up not in ("z", "y"):
            raise OrientError(f"--up must be 'z' or 'y', got {up!r}")
        if roughly_upright not in (None, "z", "y"):
            raise OrientError(f"--roughly-upright must be 'z' or 'y', got {roughly_upright!r}")
        if axis_aligned and roughly_upright:
            raise OrientError("--axis-aligned cannot be combined with --roughly-upright (an input whose up is an axis "
                              "of its frame and within 90 degrees of +z is already upright)")
        if predictor is None and ranker is not None:
            from .predict import CandidatePredictor

            try:
                predictor = CandidatePredictor(ranker or None, checkpoint, alternatives=alternatives, seed=seed,
                                               tool_tta=tta,
                                               frame_axes=frame_evidence and not (roughly_upright or axis_aligned))
            except (OSError, ValueError) as e:
                raise OrientError(str(e)) from e
        if predictor is None:
            ckpt = checkpoint or default_checkpoint(roughly_upright is not None)
            if not os.path.isdir(ckpt):
                hint = (" (the shipped model is not in this checkout; pass --checkpoint RUN_DIR, a training "
                        "workdir or a checkpoint folder)" if checkpoint is None else "")
                raise OrientError(f"{ckpt}: no such checkpoint directory{hint}")
            from ..checkpoint import CheckpointError
            from .predict import ModelPredictor

            try:
                predictor = ModelPredictor(ckpt, which, tta, alternatives=alternatives,
                                           frame_axes=frame_evidence and not (roughly_upright or axis_aligned))
            except CheckpointError as e:
                raise OrientError(str(e)) from e
        if roughly_upright and hasattr(predictor, "set_coarse"):
            keep_to_upper_half(predictor)
        if axis_aligned:
            choose_among_axes(predictor)
        self.axis_aligned = bool(axis_aligned)
        self.predictor = predictor
        self.checkpoint = getattr(predictor, "checkpoint", None)
        self.n_points = int(predictor.n_points)
        self.tta = int(getattr(predictor, "tta", 1))
        self.up_axis = up
        self.target = G.AXES[up]
        self.batch_size = int(batch_size)
        self.seed = int(seed)
        self.upright_deg = float(upright_deg)
        self.roughly_upright = roughly_upright
        # the prior's frame: its rows turn input coordinates so that the prior axis is +z
        self.prior = None if roughly_upright is None else G.rotation_to(G.AXES[roughly_upright], "z")
        self.mode = "roughly_upright" if roughly_upright else "axis_aligned" if axis_aligned else "sphere"
        # the inputs' own frames as evidence: in the any-pose mode, with a predictor that gives the axis choice
        self.frame_evidence = bool(frame_evidence and self.mode == "sphere" and getattr(predictor, "frame_axes", False))
        self.calibration = self.axis_calibration = None
        if self.checkpoint:
            from .predict import load_calibration

            try:
                self.calibration = load_calibration(self.checkpoint, self.mode, self.tta)
                if self.frame_evidence:
                    self.axis_calibration = load_calibration(self.checkpoint, "axis_aligned", self.tta)
            except ValueError as e:
                raise OrientError(str(e)) from e

    # ------------------------------------------------------------------ clouds

    def sample(self, vertices: np.ndarray, faces: np.ndarray | None = None) -> np.ndarray:
        """(K, n, 3) float32: K independent samples of n points, each centred and scaled to unit
        radius.  A mesh is sampled on its surface (area-weighted, seeded); a cloud is resampled."""
        k, n = self.tta, self.n_points
        rng = np.random.default_rng(self.seed)
        v = np.asarray(vertices, np.float64)
        pts = None
        if faces is not None and len(faces):
            tri = v[np.asarray(faces)]
            area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
            total = area.sum()
            if np.isfinite(total) and total > 0:
                f = rng.choice(len(tri), size=k * n, p=area / total)
                r = rng.random((k * n, 2))
                flip = r.sum(1) > 1
                r[flip] = 1 - r[flip]
                t = tri[f]
                pts = t[:, 0] + r[:, :1] * (t[:, 1] - t[:, 0]) + r[:, 1:] * (t[:, 2] - t[:, 0])
        if pts is None:  # a point cloud, or a mesh with no area: its vertices
            pts = G.resample_cloud(v, k * n, rng)
        if self.prior is not None:  # into the prior's frame (``collect`` turns the answers back)
            pts = pts @ self.prior.T
        return np.stack([G.normalize(c) for c in pts.reshape(k, n, 3)])

    def _turn(self, up: np.ndarray) -> tuple[np.ndarray, float, bool]:
        """The rotation that takes ``up`` to the target axis, its tilt, and whether it is upright
        already (then exactly the identity)."""
        tilt = G.angle_deg(up, self.target)
        upright = tilt < self.upright_deg
        return (np.eye(3) if upright else G.rotation_to(up, self.target)), tilt, bool(upright)

    def frame_is_evidence(self, vertices, faces=None) -> bool:
        """Whether this input's own frame says its up is a coordinate axis (``frame_evidence``)."""
        return self.frame_evidence and G.axis_evidence(vertices, faces)["aligned"]

    def _finish(self, pred_up, conf, steps, kind, normal, extra=None, axis_frame: bool = False) -> OrientResult:
        extra = dict(extra or {})
        planar = kind == "plane"
        axis_frame = bool(axis_frame and not planar and "axis_up" in extra)
        calibration = self.calibration
        alt_key = "alt"
        if axis_frame:  # the model's choice among the input's signed axes, from the same pass
            pred_up, conf, calibration, alt_key = extra["axis_up"], extra["axis_confidence"], self.axis_calibration, "axis_alt"
        up = G.unit(pred_up)
        alts = []
        if planar:  # the plane's normal, on the side the model chose; two candidates: low confidence
            nrm = G.unit(normal)
            up = nrm if float(up @ nrm) >= 0 else -nrm
            conf = PLANE_CONFIDENCE * conf
            alts = [(-up, None)]
        elif f"{alt_key}_ups" in extra:
            alts = merge_alternatives(up, extra[f"{alt_key}_ups"], extra[f"{alt_key}_mass"], ALTERNATIVES)
        R, tilt, upright = self._turn(up)
        conf = float(np.clip(conf, 0.0, 1.0))
        p = None if calibration is None else float(calibration(conf))
        alternatives = [{"up": u, "rotation": self._turn(u)[0], "mass": m} for u, m in alts]
        return OrientResult(up=up, rotation=R, tilt_deg=tilt, confidence=conf, p_correct=p,
                            steps=int(steps), already_upright=upright, planar=planar, extra=extra,
                            alternatives=alternatives, axis_frame=axis_frame)

    def _batch_size_for(self, n: int) -> int:
        b = 1
        while b < min(n, self.batch_size):
            b *= 2
        return min(b, self.batch_size)

    def dispatch(self, clouds: list[np.ndarray], batch: int):
        """Start the predictor on up to ``batch`` (K, n, 3) clouds, padded to ``batch``."""
        x = np.stack(clouds + [clouds[-1]] * (batch - len(clouds))).astype(np.float32)
        return self.predictor(x), len(clouds), self.prior

    @staticmethod
    def collect(pending):
        """The first ``n`` answers of a dispatched batch, with the up vectors in the input frame."""
        out, n, prior = pending
        res = {k: np.asarray(v)[:n] for k, v in out.items()}
        if prior is not None:  # u_input = Rᵀ u_prior
            res["up"] = res["up"] @ prior
            if "alt_ups" in res:
                res["alt_ups"] = res["alt_ups"] @ prior
        return res

    def predict(self, clouds: list[np.ndarray]) -> list[dict]:
        """Run the predictor on sampled clouds (each (K, n, 3)), in fixed-size batches."""
        res = []
        b = self._batch_size_for(len(clouds))
        for s in range(0, len(clouds), b):
            out = self.collect(self.dispatch(clouds[s: s + b], b))
            res += [{k: v[i] for k, v in out.items()} for i in range(len(out["up"]))]
        return res

    def orient_clouds(self, clouds: list[np.ndarray]) -> list[OrientResult]:
        """Orient many point clouds (each (N, 3)) in batches.  Raises ``InputError`` for a bad one."""
        checks = [check_points(c) for c in clouds]
        preds = self.predict([self.sample(c) for c in clouds])
        return [self._finish(p["up"], p["confidence"], p["steps"], k, nrm, _extra(p), self.frame_is_evidence(c))
                for p, (k, nrm), c in zip(preds, checks, clouds)]

    def orient_points(self, points: np.ndarray) -> OrientResult:
        """Orient one point cloud (N, 3).  ``result.apply(points)`` gives the upright cloud."""
        return self.orient_clouds([points])[0]

    def orient_mesh(self, mesh, rest_on_ground: bool = False):
        """Orient a ``trimesh.Trimesh`` (or ``Scene``): returns ``(rotated copy, OrientResult)``.
        Vertex normals are rotated with it; visuals are kept."""
        import trimesh

        if isinstance(mesh, trimesh.Scene):
            flat = mesh.dump(concatenate=True)
            v, f = np.asarray(flat.vertices), np.asarray(flat.faces)
        else:
            v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        kind, nrm = check_points(v, "vertices")
        p = self.predict([self.sample(v, f if len(f) else None)])[0]
        r = self._finish(p["up"], p["confidence"], p["steps"], kind, nrm, _extra(p),
                         self.frame_is_evidence(v, f if len(f) else None))
        if rest_on_ground:
            r.translation = -((v @ r.rotation.T) @ self.target).min() * self.target
        out = mesh.copy()
        out.apply_transform(r.transform)
        return out, r


def merge_alternatives(answer, alt_ups, alt_mass, n: int, separation_deg: float = ALTERNATIVE_SEPARATION_DEG):
    """The next ``n`` answers of a direction classifier, from its K TTA copies' own (``alt_ups``
    (K, A, 3), ``alt_mass`` (K, A); ``models.direction_ups``): most massive first, every copy's
    candidate joins the first kept answer within ``separation_deg`` of it, or starts a new one;
    those near ``answer`` are its own.  Each answer is the mass-weighted mean of its candidates,
    with their mass summed and divided by K (the mean over copies: a copy without a candidate there
    counts 0); a mean that lands within ``separation_deg`` of the answer or of a more massive one is
    left out.  Returns ``[(unit up, mass)]``, most massive first."""
    ups = np.asarray(alt_ups, np.float64).reshape(-1, 3)
    mass = np.asarray(alt_mass, np.float64).reshape(-1)
    k = len(np.atleast_2d(alt_mass))
    cos_s = np.cos(np.radians(separation_deg))
    groups: list[list] = []  # [vector sum, mass, first direction]
    a = G.unit(np.asarray(answer, np.float64))
    for i in np.argsort(-mass, kind="stable"):
        if mass[i] <= 0:
            break
        u = G.unit(ups[i])
        if u @ a >= cos_s:
            continue
        for g in groups:
            if u @ g[2] >= cos_s:
                g[0] += mass[i] * u
                g[1] += mass[i]
                break
        else:
            groups.append([mass[i] * u, mass[i], u])
    groups.sort(key=lambda g: -g[1])
    out: list[tuple[np.ndarray, float]] = []
    for g in groups:  # a merged mean can drift: keep every answer 45° from the ones before it
        u = G.unit(g[0])
        if u @ a < cos_s and all(u @ v < cos_s for v, _ in out):
            out.append((u, float(g[1] / k)))
    return out[:n]


def choose_among_axes(predictor) -> None:
    """For ``axis_aligned``: the model's answer is chosen among the six signed axes of each input's
    own frame (``eval.coarse = "input_axes"``), so the turn is exactly a quarter or half turn.  Only
    a direction classifier (the shipped ``assets/models/orient``) scores every direction
    (``models.Model.axes_coarse``); any other model is refused."""
    model = getattr(predictor, "model", None)
    if model is None or model.axes_coarse() is None or not hasattr(predictor, "set_coarse"):
        raise OrientError(f"{getattr(predictor, 'checkpoint', predictor)}: --axis-aligned needs a direction "
                          f"classifier (model.kind = direction, as assets/models/orient), not "
                          f"{getattr(predictor, 'kind', type(predictor).__name__)!r}")
    predictor.set_coarse(model.axes_coarse())


def keep_to_upper_half(predictor) -> None:
    """For ``roughly_upright``: a ``ModelPredictor`` whose answer can be kept to the upper half
    (``models.Model.upper_half_coarse``) is switched to it: a direction classifier's distribution
    (the shipped ``assets/models/orient``), or an agent's first guess by its axis head
    (``eval.coarse = "axis_upper"``).  One trained under hemisphere rotations already assumes it.
    Any other model is refused."""
    coarse = predictor.model.upper_half_coarse()
    if coarse is not None:
        predictor.set_coarse(coarse)
    else:
        raise OrientError(f"{predictor.checkpoint}: --roughly-upright needs a direction classifier, a model whose "
                          f"first guess is its axis head (eval.coarse = axis) or one trained under hemisphere "
                          f"rotations; this one starts from {predictor.coarse!r} under {predictor.rotations!r} rotations")


def _extra(p: dict) -> dict:
    return {k: (np.asarray(v).tolist()) for k, v in p.items() if k not in ("up", "confidence", "steps")}


# ----------------------------------------------------------------------------- files


_NUMBER = re.compile(rb"^[\s,;]*[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?([\s,;]+[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?){2,}[\s,;]*$")


def sniff(path: str, size: int = 4096) -> str | None:
    """Why a file found by searching a folder is not a shape at all, or None.  Only extensions that
    other kinds of files share are checked: a ``.txt`` that is not a numeric table of at least three
    columns (the ``LICENSE.txt`` or ``README.txt`` beside downloaded models) and a binary ``.obj`` (a
    compiled object file).  A broken file of a shape format (an empty PLY, a garbled STL) passes, so
    that reading it fails and is reported.  It reads at most ``size`` bytes."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".txt", ".obj"):
        return None
    try:
        with open(path, "rb") as f:
            head = f.read(size)
    except OSError:
        return None  # reading it fails and is reported
    if ext == ".obj":
        return "binary content, not a Wavefront OBJ" if b"\0" in head else None
    rows = [r.strip() for r in head.splitlines()[:-1 if len(head) == size else None]]
    rows = [r for r in rows if r and not r.startswith((b"#", b"//"))]
    if not rows or not all(_NUMBER.match(r) for r in rows[:20]):
        return "not a numeric table of at least 3 columns"
    return None


def discover(inputs) -> tuple[list[tuple[str, str]], list[str], list[str]]:
    """``([(file, root)], errors, skipped)``: the files of the inputs (folders searched recursively
    for supported extensions), each with the folder its output path is relative to.  A file found
    by searching a folder whose content is not a shape of its extension (``sniff``: a
    ``LICENSE.txt`` or ``README.txt`` beside the models, a compiled ``.obj``) is skipped and named
    in ``skipped``; a file named explicitly is always taken (and fails if it is not a shape)."""
    found, errors, skipped = [], [], []
    for inp in inputs:
        inp = os.fspath(inp)
        if os.path.isdir(inp):
            files = sorted(str(p) for p in Path(inp).rglob("*")
                           if p.is_file() and p.suffix.lower() in SUPPORTED and not p.name.startswith("."))
            why = {f: sniff(f) for f in files}
            shapes = [f for f in files if why[f] is None]
            skipped += [f for f in files if why[f] is not None]
            if not shapes:
                errors.append(f"{inp}: no supported file in this directory (looked for {', '.join(SUPPORTED)}"
                              + (f"; {len(files)} file(s) with those extensions are not shapes)" if files else ")"))
            found += [(f, inp) for f in shapes]
        elif os.path.exists(inp) or os.path.islink(inp):
            found.append((inp, os.path.dirname(inp)))
        else:
            errors.append(f"{inp}: no such file or directory")
    # one entry per file, in a stable order
    seen, out = set(), []
    for f, root in sorted(found, key=lambda x: os.path.abspath(x[0])):
        a = os.path.abspath(f)
        if a not in seen:
            seen.add(a)
            out.append((f, root))
    skipped = sorted({os.path.abspath(f): f for f in skipped if os.path.abspath(f) not in seen}.values())
    return out, errors, skipped


def parse_shard(s: str | None):
    if not s:
        return None
    try:
        k, n = (int(x) for x in s.split("/"))
    except ValueError:
        raise OrientError(f"--shard must be K/N (integers, 0 <= K < N), got {s!r}") from None
    if not (n >= 1 and 0 <= k < n):
        raise OrientError(f"--shard K/N needs 0 <= K < N, got {s!r}")
    return k, n


def output_path(path: str, root: str, out: str, suffix: str | None) -> str:
    rel = os.path.relpath(os.path.abspath(path), os.path.abspath(root or "."))
    if suffix:
        stem, ext = os.path.splitext(rel)
        rel = stem + suffix + ext
    return os.path.join(out, rel)


def _same(a: str, b: str) -> bool:
    return os.path.realpath(a) == os.path.realpath(b)


def _entry(inp, **kw) -> dict:
    e = dict.fromkeys(REPORT_KEYS)
    e.update(input=inp, **kw)
    return e


def _round(x, d=6):
    return None if x is None else [round(float(v), d) + 0.0 for v in np.asarray(x).ravel()]


def orient_files(inputs, out: str, orienter: Orienter | None = None, *, checkpoint: str | None = None,
                 up: str = "z", tta: int = 4, suffix: str | None = None, split: bool = False,
                 rest_on_ground: bool = False, dry_run: bool = False, shard=None, report: str | None = None,
                 progress: bool = True, batch_size: int = 16, roughly_upright: str | None = None,
                 axis_aligned: bool = False, write_alternatives: bool = False, frame_evidence: bool = True,
                 ranker: str | None = None) -> dict:
    """Orient every supported file of ``inputs`` (files or folders) into ``out``; returns the report
    (and writes it to ``report`` when given).  See the module docstring of ``upright_jax.orient``.

    ``write_alternatives``: for every answer to check by hand (``p_correct`` below ``CHECK_BELOW``;
    every answer when the model has no calibration), each of its alternatives is also written,
    as the output's ``STEM.altK.EXT`` beside it (not with ``split`` or ``dry_run``).

    Raises ``OrientError`` when nothing can be done (no files, a refused ``out``, no model)."""
    t0 = time.time()
    shard = parse_shard(shard) if isinstance(shard, str) or shard is None else tuple(shard)
    files, errors, skipped = discover(inputs)
    if not files:
        raise OrientError("; ".join(errors) or "no input files")
    # a second run must not take the first one's outputs for inputs: skip files under --out when
    # --out lies inside an input folder (not when it is the folder itself, as with --suffix)
    out_real = os.path.realpath(out)
    files = [(f, r) for f, r in files
             if not (os.path.realpath(f).startswith(out_real + os.sep) and out_real != os.path.realpath(r or ".")
                     and out_real.startswith(os.path.realpath(r or ".") + os.sep))]
    if not files:
        raise OrientError(f"no input files outside --out {out}")
    inputs_real = {os.path.realpath(f) for f, _ in files}  # every shard's inputs: never written
    if shard:
        files = files[shard[0]:: shard[1]]
    plan = [(f, output_path(f, root, out, suffix)) for f, root in files]
    onto = [(f, o) for f, o in plan if os.path.realpath(o) in inputs_real]
    if onto and not suffix:
        f, o = onto[0]
        raise OrientError(f"--out {out} would write onto the input {f} ({len(onto)} file(s) in all); "
                          f"choose another --out, or give --suffix S to name the outputs STEM+S+EXT")
    if orienter is None:
        orienter = Orienter(checkpoint=checkpoint, up=up, tta=tta, batch_size=batch_size,
                            roughly_upright=roughly_upright, axis_aligned=axis_aligned, frame_evidence=frame_evidence,
                            ranker=ranker)
    if write_alternatives and (split or dry_run):
        raise OrientError("--write-alternatives cannot be combined with --split or --dry-run")

    def protect(p):
        return os.path.realpath(p) in inputs_real

    entries: list[dict] = []
    seen_out: dict[str, str] = {}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(plan), desc="orient", unit="file", file=sys.stderr, dynamic_ncols=True)

    def load(f, o):
        """(entry-or-None, job): read, check and sample one file."""
        ts = time.time()
        try:
            if protect(o):
                raise InputError(f"its output {o} would overwrite an input; choose another --suffix")
            if os.path.realpath(o) in seen_out:
                raise InputError(f"its output {o} is also the output of {seen_out[os.path.realpath(o)]}")
            seen_out[os.path.realpath(o)] = f
            doc = read_document(f)
            what = "points" if doc.is_points else "vertices"
            if split and not doc.is_points:
                parts = doc.parts()
            else:
                parts = [("", None, None)]
            jobs = []
            for name, vi, fi in parts:
                if fi is not None:  # a part of a mesh: the vertices its faces use
                    faces = doc.faces[fi]
                    v = doc.vertices[np.unique(faces)]
                    verts = doc.vertices
                else:
                    v = verts = doc.vertices if vi is None else doc.vertices[vi]
                    faces = doc.faces if vi is None else None
                try:
                    kind, nrm = check_points(v, what)
                except InputError as e:
                    raise InputError(f"{name}: {e}" if name else str(e)) from None
                if fi is not None:  # the part's own vertices and faces
                    used, inv = np.unique(faces, return_inverse=True)
                    axis_frame = orienter.frame_is_evidence(verts[used], inv.reshape(faces.shape))
                else:
                    axis_frame = orienter.frame_is_evidence(v, faces)
                jobs.append(dict(name=name, v=v, kind=kind, normal=nrm, cloud=orienter.sample(verts, faces),
                                 axis_frame=axis_frame))
            return dict(file=f, out=o, doc=doc, jobs=jobs, t=time.time() - ts)
        except InputError as e:
            return dict(file=f, out=o, error=f"{f}: {e}", t=time.time() - ts)
        except Exception as e:  # noqa: BLE001 - one bad file must not stop the others
            return dict(file=f, out=o, error=f"{f}: {type(e).__name__}: {e}", t=time.time() - ts)

    def finish(items, pending, t_pred):
        preds = Orienter.collect(pending) if pending else None
        n_jobs = sum(len(it.get("jobs", ())) for it in items)
        share = (time.time() - t_pred) / max(n_jobs, 1)
        j = 0
        for it in items:
            ts = time.time()
            if "error" in it:
                entries.append(_entry(it["file"], error=it["error"], seconds=round(it["t"], 4)))
                if bar is not None:
                    bar.update(1)
                continue
            results = []
            for job in it["jobs"]:
                p = {k: v[j] for k, v in preds.items()}
                j += 1
                r = orienter._finish(p["up"], p["confidence"], p["steps"], job["kind"], job["normal"], _extra(p),
                                     job["axis_frame"])
                if split and len(it["jobs"]) > 1:  # a part turns about its own centre
                    c = job["v"].min(0) / 2 + job["v"].max(0) / 2
                    r.translation = c - r.rotation @ c
                if rest_on_ground:
                    r.translation = r.translation - (r.apply(job["v"]) @ orienter.target).min() * orienter.target
                results.append(r)
            err = alt_err = None
            alt_out: list[list] = [[None] * len(r.alternatives) for r in results]
            if not dry_run:
                try:
                    it["doc"].write(it["out"], [r.transform for r in results], protect)
                except Exception as e:  # noqa: BLE001
                    err = f"{it['file']}: cannot write {it['out']} ({type(e).__name__}: {e})"
            if (write_alternatives and err is None and len(results) == 1
                    and (results[0].p_correct is None or results[0].p_correct < CHECK_BELOW)):
                try:  # the output itself is written: a failure here is the alternatives' alone
                    alt_out[0] = write_alternative_files(it["doc"], it["out"], results[0], orienter.target,
                                                         rest_on_ground, protect, seen_out, it["file"])
                except Exception as e:  # noqa: BLE001
                    alt_err = f"{it['file']}: cannot write its alternatives ({type(e).__name__}: {e})"
            secs = round(it["t"] + share * len(results) + time.time() - ts, 4)
            for job, r, outs in zip(it["jobs"], results, alt_out):
                name = f"{it['file']}::{job['name']}" if split and len(it["jobs"]) > 1 else it["file"]
                entries.append(_entry(
                    name, output=None if err else it["out"], up=_round(r.up),
                    rotation=[_round(row, 9) for row in r.rotation],
                    tilt_deg=round(r.tilt_deg, 3), confidence=round(r.confidence, 4),
                    p_correct=None if r.p_correct is None else round(r.p_correct, 4),
                    alternatives=[{"up": _round(a["up"]), "rotation": [_round(row, 9) for row in a["rotation"]],
                                   "mass": None if a["mass"] is None else round(a["mass"], 4),
                                   "output": None if err else o} for a, o in zip(r.alternatives, outs)],
                    steps=r.steps,
                    seconds=secs, already_upright=r.already_upright, axis_frame=r.axis_frame, error=err or alt_err))
            if bar is not None:
                bar.update(1)

    b = orienter._batch_size_for(len(plan))
    prev = None  # (items, pending, t) of the batch the predictor is working on
    i = 0
    while i < len(plan) or prev is not None:
        items, clouds = [], []
        # read files until a batch of clouds is full (a split scene may give several)
        while i < len(plan) and len(clouds) < b:
            it = load(*plan[i])
            i += 1
            items.append(it)
            clouds += [job["cloud"] for job in it.get("jobs", ())]
        cur = None
        if items:
            t_pred = time.time()
            pend = None
            if clouds:
                pend = []
                for s in range(0, len(clouds), b):
                    pend.append(orienter.dispatch(clouds[s: s + b], b))
            cur = (items, pend, t_pred)
        if prev is not None:
            items_p, pend_p, t_p = prev
            finish(items_p, _merge(pend_p), t_p)
        prev = cur
    if bar is not None:
        bar.close()

    seconds = time.time() - t0
    failed = sum(1 for e in entries if e["error"])
    files_failed = len({e["input"].split("::")[0] for e in entries if e["error"]})
    summary = {
        "files": len(plan), "done": len(plan) - files_failed, "failed": files_failed,
        "entries_failed": failed, "skipped": len(skipped),
        "already_upright": sum(1 for e in entries if e["already_upright"]),
        "axis_frame": sum(1 for e in entries if e["axis_frame"]),
        "frame_evidence": bool(getattr(orienter, "frame_evidence", False)),
        "seconds": round(seconds, 3), "files_per_s": round(len(plan) / seconds, 3) if seconds > 0 else None,
        "checkpoint": orienter.checkpoint, "tta": orienter.tta,
        "up_axis": orienter.up_axis,
        "roughly_upright": getattr(orienter, "roughly_upright", None),
        "axis_aligned": bool(getattr(orienter, "axis_aligned", False)), "out": out,
        "calibrated": getattr(orienter, "calibration", None) is not None,
        "to_check": sum(1 for e in entries if e["p_correct"] is not None and e["p_correct"] < CHECK_BELOW),
        "alternatives_written": sum(1 for e in entries for a in (e["alternatives"] or ()) if a["output"]),
        "dry_run": bool(dry_run), "split": bool(split), "rest_on_ground": bool(rest_on_ground),
        "suffix": suffix, "shard": f"{shard[0]}/{shard[1]}" if shard else None, "errors": errors,
        "skipped_files": skipped,
    }
    rep = {"files": entries, "summary": summary}
    if report:
        write_report(rep, report)
    return rep


def alternative_path(out: str, k: int) -> str:
    """Where alternative ``k`` (from 1) of the output ``out`` is written: ``STEM.altK.EXT``."""
    stem, ext = os.path.splitext(out)
    return f"{stem}.alt{k}{ext}"


def write_alternative_files(doc, out: str, r: OrientResult, target: np.ndarray, rest_on_ground: bool, protect,
                            seen_out: dict, source: str) -> list[str]:
    """Write each alternative of ``r`` beside ``out`` (``alternative_path``), turned so that its up
    is ``target`` (and resting on the ground with ``rest_on_ground``); returns their paths.  A path
    that is an input, or another file's output, is an error naming it."""
    paths = []
    for k, a in enumerate(r.alternatives, 1):
        path = alternative_path(out, k)
        if protect(path):
            raise InputError(f"its alternative {path} would overwrite an input; choose another --out")
        if os.path.realpath(path) in seen_out and seen_out[os.path.realpath(path)] != source:
            raise InputError(f"its alternative {path} is also the output of {seen_out[os.path.realpath(path)]}")
        seen_out[os.path.realpath(path)] = source
        T = np.eye(4)
        T[:3, :3] = a["rotation"]
        if rest_on_ground:
            T[:3, 3] = -((doc.vertices @ a["rotation"].T) @ target).min() * target
        doc.write(path, [T], protect)
        paths.append(path)
    return paths


def write_report(rep: dict, path: str) -> None:
    """The report as JSON (keys in the documented order), written atomically."""
    from ..data.dataset import atomic_write

    text = json.dumps(rep, indent=1)

    def w(tmp):
        with open(tmp, "w") as f:
            f.write(text + "\n")

    atomic_write(os.fspath(path), w)


def _merge(pends):
    """Join the outputs of several dispatched batches into one pending result."""
    if not pends:
        return None
    if len(pends) == 1:
        return pends[0]
    outs = [Orienter.collect(p) for p in pends]
    merged = {k: np.concatenate([o[k] for o in outs]) for k in outs[0]}
    return merged, len(merged["up"]), None  # already in the input frame


def summary_line(rep: dict) -> str:
    s = rep["summary"]
    rate = f"{s['files_per_s']:.1f} files/s" if s["files_per_s"] else "-"
    extra = f", {len(s['errors'])} input error(s)" if s["errors"] else ""
    if s.get("skipped"):
        names = ", ".join(os.path.basename(f) for f in s["skipped_files"][:3]) + (", ..." if s["skipped"] > 3 else "")
        extra += f", {s['skipped']} skipped as not shapes ({names})"
    dry = " (dry run: nothing written)" if s["dry_run"] else ""
    check = (f", {s['to_check']} to check by hand (p_correct < {CHECK_BELOW:g})" if s.get("calibrated") else "")
    if s.get("alternatives_written"):
        check += f", {s['alternatives_written']} alternative(s) written beside them"
    return (f"oriented {s['done']} of {s['files']} file(s): {s['failed']} failed, {s['already_upright']} already "
            f"upright{extra}{check}, in {s['seconds']:.1f} s ({rate}){dry}")
