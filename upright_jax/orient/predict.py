"""Predictors: what turns a batch of clouds into up vectors and confidences.

A predictor is any callable ``predictor(clouds) -> dict`` where ``clouds`` is a float32 array
(B, K, n, 3): B clouds, each as K independent samples of n points, centred and scaled to unit
radius.  It returns ``up`` (B, 3) (unit, in the clouds' frame), ``confidence`` (B,) in [0, 1] and
``steps`` (B,), as arrays (they may be JAX arrays still being computed: the caller converts them
with ``np.asarray`` when it needs them, so loading the next batch overlaps with the network).
It has the attributes ``n_points`` (n) and ``tta`` (K).

``ModelPredictor`` is a trained model of any kind (``models.Model``); ``FixedUp`` and
``FunctionPredictor`` are stand-ins for tests and for other methods (a PCA baseline, say).
"""

from __future__ import annotations

import functools

import numpy as np

#: the width (degrees) of the agreement kernel of the confidence
CONF_SIGMA_DEG = 10.0


class FixedUp:
    """Predicts the same ``up`` for every cloud (tests: a file rotated by a known rotation)."""

    def __init__(self, up, confidence: float = 1.0, n_points: int = 256, tta: int = 1):
        self.up = np.asarray(up, np.float64) / np.linalg.norm(up)
        self.confidence, self.n_points, self.tta = float(confidence), int(n_points), int(tta)
        self.calls: list = []  # the shapes of the batches it was given

    def __call__(self, clouds):
        clouds = np.asarray(clouds)
        self.calls.append(clouds.shape)
        b = clouds.shape[0]
        return {"up": np.tile(self.up, (b, 1)), "confidence": np.full(b, self.confidence),
                "steps": np.zeros(b, np.int32)}


class FunctionPredictor:
    """Wraps ``fn(cloud (n, 3)) -> up (3,)``, applied to the first sample of each cloud."""

    def __init__(self, fn, n_points: int = 256, tta: int = 1):
        self.fn, self.n_points, self.tta = fn, int(n_points), int(tta)

    def __call__(self, clouds):
        clouds = np.asarray(clouds)
        ups = np.stack([np.asarray(self.fn(c[0]), np.float64) for c in clouds])
        ups /= np.linalg.norm(ups, axis=-1, keepdims=True)
        b = clouds.shape[0]
        return {"up": ups, "confidence": np.full(b, 0.5), "steps": np.zeros(b, np.int32)}


#: the file beside a shipped model that holds its calibrations (``Calibration``)
CALIBRATION_FILE = "calibration.json"


class Calibration:
    """The probability that the tool's answer is within ``threshold_deg`` of the true up, as a
    non-decreasing function of its confidence: an isotonic fit (``scipy.optimize.isotonic_regression``)
    of right (1) or wrong (0) on the confidence of validation clouds, applied by linear
    interpolation between the fit's knots (constant beyond them).  ``experiments/calibrate_confidence.py``
    fits one per way of running the tool (``calibration_key``) and writes them beside the model."""

    def __init__(self, x, y, threshold_deg: float = 15.0, n: int = 0):
        self.x, self.y = np.asarray(x, np.float64), np.asarray(y, np.float64)
        if self.x.ndim != 1 or self.x.shape != self.y.shape or len(self.x) < 1 or np.any(np.diff(self.x) <= 0):
            raise ValueError("a calibration needs increasing knots x and as many values y")
        if np.any(np.diff(self.y) < -1e-12) or self.y.min() < 0 or self.y.max() > 1:
            raise ValueError("a calibration's values must be probabilities that never decrease")
        self.threshold_deg, self.n = float(threshold_deg), int(n)

    @classmethod
    def fit(cls, confidence, correct, threshold_deg: float = 15.0) -> "Calibration":
        from scipy.optimize import isotonic_regression

        c = np.asarray(confidence, np.float64)
        r = np.asarray(correct, np.float64)
        if c.shape != r.shape or c.ndim != 1 or len(c) < 2:
            raise ValueError("fit needs one confidence and one outcome per cloud, at least two")
        order = np.argsort(c, kind="stable")
        c, r = c[order], r[order]
        xs, inv = np.unique(c, return_inverse=True)  # tied confidences pooled first
        w = np.bincount(inv).astype(np.float64)
        ys = np.bincount(inv, weights=r) / w
        fit = isotonic_regression(ys, weights=w, increasing=True)
        y, blocks = fit.x, fit.blocks  # one knot per block: its weighted mean confidence
        kx = np.array([np.average(xs[a:b], weights=w[a:b]) for a, b in zip(blocks[:-1], blocks[1:])])
        ky = np.array([y[a] for a in blocks[:-1]])
        return cls(kx, np.clip(ky, 0.0, 1.0), threshold_deg, len(c))

    def __call__(self, confidence):
        return np.interp(np.asarray(confidence, np.float64), self.x, self.y)

    def to_dict(self) -> dict:
        return {"x": [round(float(v), 6) for v in self.x], "y": [round(float(v), 6) for v in self.y],
                "threshold_deg": self.threshold_deg, "n": self.n}

    @classmethod
    def from_dict(cls, d: dict) -> "Calibration":
        return cls(d["x"], d["y"], d.get("threshold_deg", 15.0), d.get("n", 0))


def bin_index(p, edges) -> np.ndarray:
    """The bin of each probability: ``b`` where ``edges[b] <= p < edges[b + 1]``, the last bin closed
    (it holds 1.0); values outside the edges go to the end bins.  One binning for the expected
    calibration error and every reliability table.  The edges are rounded to 12 decimals, so that
    0.3 falls in [0.3, 0.4) although ``np.linspace(0, 1, 11)[3]`` is 0.30000000000000004."""
    edges = np.round(np.asarray(edges, np.float64), 12)
    return np.clip(np.digitize(np.asarray(p, np.float64), edges[1:-1]), 0, len(edges) - 2)


def bin_labels(edges) -> list[str]:
    """``[lo, hi)`` for each bin of ``bin_index``, the last one ``[lo, hi]``."""
    n = len(edges) - 1
    return [f"[{edges[b]:.1f}, {edges[b + 1]:.1f}{']' if b == n - 1 else ')'}" for b in range(n)]


def expected_calibration_error(p, correct, bins: int = 10) -> float:
    """The mean over ``bins`` equal-width bins of [0, 1] of |accuracy − mean probability|, weighted
    by each bin's share of the samples (the last bin holds 1.0)."""
    p, correct = np.asarray(p, np.float64), np.asarray(correct, np.float64)
    idx = bin_index(p, np.linspace(0.0, 1.0, bins + 1))
    return float(sum(abs(correct[idx == b].mean() - p[idx == b].mean()) * (idx == b).mean()
                     for b in range(bins) if (idx == b).any()))


def calibration_key(mode: str, tta: int) -> str:
    """``mode`` (``sphere``: the default, ``roughly_upright`` or ``axis_aligned``) and the TTA copies:
    each way of running the tool has its own distribution of confidences, so its own calibration."""
    if mode not in ("sphere", "roughly_upright", "axis_aligned"):
        raise ValueError(f"unknown calibration mode {mode!r}")
    return f"{mode}/tta{int(tta)}"


def load_calibration(model_dir: str | None, mode: str, tta: int) -> Calibration | None:
    """The calibration of ``model_dir`` for this way of running it, or None (no file, or none fitted
    for it).  A file that exists but cannot be read is an error that names it."""
    import json
    import os

    path = os.path.join(model_dir, CALIBRATION_FILE) if model_dir else None
    if not path or not os.path.isfile(path):
        return None
    try:
        with open(path) as f:
            d = json.load(f)["calibrations"].get(calibration_key(mode, tta))
        return None if d is None else Calibration.from_dict(d)
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{path}: not a calibration file ({type(e).__name__}: {e})") from None


def _predict(model, params, clouds, alternatives=0):
    """The jitted body of ``ModelPredictor``: (B, K, n, 3) → dict of (B, ...) arrays; the model runs
    exactly as in evaluation (``models.Model.orient``).  A model that names its next answers (the
    direction classifier) with ``alternatives`` also gives each copy's (``alt_ups``, ``alt_mass``)."""
    o = model.orient(params, clouds, alternatives=alternatives)
    return {**{k: o[k] for k in ("up", "ups", "confidence", "agreement", "self_check")}, "steps": o["moves"][:, 0],
            **{k: o[k] for k in ("alt_ups", "alt_mass", *AXIS_KEYS) if k in o}}


#: what a direction classifier asked for its axis choice too (``frame_axes``) returns beside its answer
AXIS_KEYS = ("axis_up", "axis_confidence", "axis_alt_ups", "axis_alt_mass")


class ModelPredictor:
    """A trained checkpoint (``eval.load_model``) as a jitted, batched predictor: its
    ``models.Model`` (``model``), whatever its kind.

    Test-time augmentation, as ``eval.make_batch_eval``: copy ``i`` of a cloud (its own sample of
    points) is spun about the input's z axis by ``360°·i/K`` (a model whose episodes start from the
    input frame, ``env.start = "identity"``) or starts from the ``i mod 4``-th sign variant of its
    principal frame (``env.start = "pca"``); every copy is oriented, the K predicted up vectors are
    turned back to the input frame and combined by ``models.robust_mean``.

    Confidence (``models.confidence``): the mean over the copies of ``exp(-(d_i² + a_i²) / 2σ²)``,
    σ = 10°, where ``d_i`` is the angle of copy i's prediction from the consensus (the TTA
    agreement, 0 when K = 1) and ``a_i`` the model's own check of copy i (for the agent, the angle
    between the auxiliary head's up estimate at its final state and +Z: its check that what it
    ended on looks upright).  Both parts are also returned (``agreement``, ``self_check``).  A
    model whose config sets ``eval.coarse`` starts every copy from that first guess, as its
    validation did; ``coarse`` replaces it.

    ``frame_axes``: a direction classifier also returns its choice among the input frame's six
    signed axes (``AXIS_KEYS``: the up, its confidence and the next axes), computed from the same
    distribution in the same pass.

    ``alternatives`` = A: a model that names its next answers (the direction classifier) also
    returns each copy's next A answers (``alt_ups`` (B, K, A, 3) in the input frame, ``alt_mass``
    (B, K, A)); the orient tool merges them over the copies (``core.merge_alternatives``).  Other
    models return none.
    """

    def __init__(self, checkpoint: str, which: str = "best", tta: int = 4, coarse: str | None = None,
                 alternatives: int = 0, frame_axes: bool = True, loaded: tuple | None = None):
        from ..eval import load_model
        from ..models import from_config

        # ``loaded``: what ``eval.load_model(checkpoint, which)`` returned already (not read again)
        self.config, self.network, self.env_params, self.params, self.checkpoint = loaded or load_model(checkpoint, which)
        self.model = from_config(self.config, self.network, self.env_params, coarse)
        # ``frame_axes``: a model that can choose among the input's axes (``axes_coarse``) also
        # gives that choice (``AXIS_KEYS``) beside its answer, from the same pass, so the orient
        # tool can take it for files whose frame is evidence that up is an axis
        self.frame_axes = bool(frame_axes and self.model.axes_coarse())
        if self.frame_axes:
            self.model = self.model.replace(settings={**self.model.settings, "with_axes": True})
        self.kind = self.model.kind
        self.n_points = int(self.config["env"]["n_points"])
        self.rotations = self.config["env"]["rotations"]
        self.tta = max(1, int(tta))
        self.alternatives = int(alternatives)
        self.set_coarse(self.model.coarse)

    def set_coarse(self, coarse: str) -> None:
        """Start every copy from this first guess (``eval.coarse``) from now on."""
        import jax

        self.coarse = coarse
        self.model = self.model.replace(coarse=coarse)
        self._fn = jax.jit(functools.partial(_predict, self.model, alternatives=self.alternatives))

    def __call__(self, clouds):
        import jax.numpy as jnp

        return self._fn(self.params, jnp.asarray(clouds, jnp.float32))


# ----------------------------------------------------------------------------- the candidate ranker

#: the ranker's file in its folder (``experiments/cross_collection.py --save-ranker``), its
#: ``calibration.json`` beside it
RANKER_FILE = "ranker.txt"
#: a candidate this close to a signed axis of the input frame stands for that axis (``snap_to_axes``)
AXIS_SNAP_DEG = 10.0


def default_ranker() -> str:
    """The shipped candidate ranker's folder, ``assets/models/candidates``."""
    from ..config import shipped_models_dir

    return str(shipped_models_dir() / "candidates")


def tool_answers(predictor, clouds, tta: int, rng: np.random.Generator, batch: int = 64, key: str = "up") -> np.ndarray:
    """The orient tool's answer, ``predictor`` (a ``ModelPredictor``) at ``tta`` copies, for clouds
    (a list of (N_i, 3) in any frame): each copy its own sample of ``predictor.n_points`` points
    drawn from ``rng`` cloud by cloud (or from its own generator, ``rng`` a list of one a cloud) →
    (S, 3) unit ups in the clouds' frames (``key``: ``"axis_up"`` for its choice among the clouds'
    signed axes, ``frame_axes``)."""
    from ..candidates import model_inputs, unit

    n = predictor.n_points
    rngs = list(rng) if isinstance(rng, (list, tuple)) else [rng] * len(clouds)
    x = np.stack([np.stack([model_inputs(p, n, g) for _ in range(int(tta))]) for p, g in zip(clouds, rngs)])
    return unit(np.concatenate([np.asarray(predictor(x[s: s + batch])[key]) for s in range(0, len(x), batch)]))


def snap_to_axes(ups: np.ndarray, prob: np.ndarray, within_deg: float = AXIS_SNAP_DEG):
    """The ranker's choice among the six signed axes of the input frame, from its ranked candidates
    (``ups`` (C, 3) best first, ``prob`` (C,)): the axis of the best candidate within ``within_deg``
    of one (of the best candidate, if none is), then the other axes by the ranker's probability of
    the candidates nearest each → ``(axes (6, 3), mass (6,))``."""
    axes = np.concatenate([np.eye(3), -np.eye(3)])
    cos = np.asarray(ups, np.float64) @ axes.T
    nearest = cos.argmax(1)
    close = np.flatnonzero(cos.max(1) >= np.cos(np.radians(within_deg)))
    first = int(nearest[close[0]] if len(close) else nearest[0])
    mass = np.bincount(nearest, weights=np.asarray(prob, np.float64), minlength=6)
    order = [first] + [int(k) for k in np.argsort(-mass, kind="stable") if k != first]
    return axes[order], mass[order]


def apart(ups: np.ndarray, n: int, separation_deg: float = 45.0) -> list[int]:
    """The indices of the first ``n`` of ranked ``ups`` (C, 3) after the first that lie at least
    ``separation_deg`` from it and from each other (the tool's alternatives,
    ``core.ALTERNATIVE_SEPARATION_DEG``)."""
    cos = np.cos(np.radians(separation_deg))
    kept = [0]
    for j in range(1, len(ups)):
        if len(kept) > n:
            break
        if all(float(ups[j] @ ups[k]) < cos for k in kept):
            kept.append(j)
    return kept[1:]


class CandidatePredictor:
    """The candidate ranker as an orient-tool predictor (``python -m upright_jax.orient --ranker``):
    for each cloud, ``candidates.candidate_ups`` (hull support planes, signed principal axes, the
    direction classifier's modes), their features (``candidate_features``: physics, shape, the
    classifier over ``candidates.N_VIEWS`` turned views) and the orient tool's own answer (the
    classifier at ``tool_tta`` copies, ``tool_answers``), ranked by the shipped ``Ranker``.

    Returns ``up`` (the best candidate), ``confidence`` (its share of the softmax of the scores),
    ``steps`` (0), the next candidates as ``alt_ups`` (B, 1, A, 3) / ``alt_mass``, and with
    ``frame_axes`` the choice among the input frame's signed axes (``AXIS_KEYS``, ``snap_to_axes``).
    ``set_coarse("input_axes")`` (``--axis-aligned``) answers that choice;  ``"axis_upper"``
    (``--roughly-upright``) keeps the candidates in the upper half.  ``checkpoint`` is the ranker's
    folder: its ``calibration.json`` calibrates the confidence (``experiments/cross_collection.py
    --save-ranker`` fits it on the leave-one-collection-out answers).  ``tta`` is 1: the candidates
    read one cloud of ``n_points`` points (as the ranker was trained), the classifier its own views."""

    kind = "candidates"

    def __init__(self, ranker: str | None = None, classifier: str | None = None, n_points: int = 2048,
                 alternatives: int = 2, seed: int = 0, tool_tta: int = 4, frame_axes: bool = True):
        import os

        from ..candidates import ClassifierDistribution, Ranker

        path = ranker or default_ranker()
        if os.path.isdir(path):
            path = os.path.join(path, RANKER_FILE)
        if not os.path.isfile(path):
            raise ValueError(f"{path}: no such ranker (a folder holding {RANKER_FILE}, or the file itself; "
                             "experiments/cross_collection.py --save-ranker fits one)")
        try:
            self.ranker = Ranker.load(path)
        except Exception as e:  # LightGBM's own error for a file that is not a model
            raise ValueError(f"{path}: not a ranker ({type(e).__name__}: {e})") from None
        self.classifier = ClassifierDistribution(classifier)
        self.tool = ModelPredictor(self.classifier.checkpoint, tta=tool_tta, loaded=self.classifier.loaded)
        self.tool_tta = int(tool_tta)
        self.n_points, self.tta, self.alternatives, self.seed = int(n_points), 1, int(alternatives), int(seed)
        self.frame_axes = bool(frame_axes)
        self.checkpoint = os.path.dirname(os.path.abspath(path))
        self.coarse, self.model, self.rotations = "none", self, "sphere"

    def axes_coarse(self) -> str:
        return "input_axes"

    def upper_half_coarse(self) -> str:
        return "axis_upper"

    def set_coarse(self, coarse: str) -> None:
        self.coarse = coarse

    def rank(self, points: np.ndarray, modes=None, views=None, answer=None):
        """``(ups (C, 3), probabilities (C,))`` of one cloud's candidates, best first."""
        from ..candidates import candidate_features, candidate_ups, extra_columns, shape_softmax

        ups, tags = candidate_ups(points, modes)
        if self.coarse == "axis_upper":
            keep = ups[:, 2] >= 0.0
            ups, tags = (ups[keep], [t for t, k in zip(tags, keep) if k]) if keep.any() else (np.eye(3)[2:], [{}])
        x = candidate_features(points, ups, tags, views=views)
        s = self.ranker.score(np.concatenate([x, extra_columns(ups, answer=answer)], axis=1))
        order = np.argsort(-s, kind="stable")
        return ups[order], shape_softmax(s)[order]

    def __call__(self, clouds):
        import zlib

        clouds = np.asarray(clouds, np.float32)
        first = [c[0] for c in clouds]
        # each cloud's views and samples from its own generator, seeded by its points: its answer is
        # the same alone or in any batch (as the default's, whose samples are seeded per file)
        rngs = [np.random.default_rng([self.seed, zlib.crc32(c.tobytes())]) for c in first]
        vdirs, vprob, mu, mm, answers = self.classifier.views(first, rngs, batch=len(first))
        tool = tool_answers(self.tool, first, self.tool_tta, rngs, batch=len(first))
        a = max(self.alternatives, 1)
        b = len(clouds)
        out = {"up": np.zeros((b, 3)), "confidence": np.zeros(b), "steps": np.zeros(b, np.int32),
               "alt_ups": np.zeros((b, 1, a, 3)), "alt_mass": np.zeros((b, 1, a))}
        with_axes = self.frame_axes and self.coarse == "none"
        if with_axes:
            out.update(axis_up=np.zeros((b, 3)), axis_confidence=np.zeros(b), axis_alt_ups=np.zeros((b, 1, a, 3)),
                       axis_alt_mass=np.zeros((b, 1, a)))
        for i in range(b):
            if i and np.array_equal(clouds[i], clouds[i - 1]):  # the batch's padding: the same answer
                for v in out.values():
                    v[i] = v[i - 1]
                continue
            u, p = self.rank(first[i], (mu[i], mm[i]), (vdirs[i], vprob[i], answers[i]), tool[i])
            if self.coarse == "input_axes":
                u, p = snap_to_axes(u, p)
            out["up"][i], out["confidence"][i] = u[0], p[0]
            nxt = apart(u, a)  # the next candidates at least 45° from it and from each other
            out["alt_ups"][i, 0, :len(nxt)], out["alt_mass"][i, 0, :len(nxt)] = u[nxt], p[nxt]
            if with_axes:
                au, ap = snap_to_axes(u, p)
                out["axis_up"][i], out["axis_confidence"][i] = au[0], ap[0]
                out["axis_alt_ups"][i, 0], out["axis_alt_mass"][i, 0] = au[1: 1 + a], ap[1: 1 + a]
        if not self.alternatives:
            for key in ("alt_ups", "alt_mass", "axis_alt_ups", "axis_alt_mass"):
                out.pop(key, None)
        return out
