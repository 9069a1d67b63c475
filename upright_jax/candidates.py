"""Candidate ups from geometry, per-candidate features, and a learned ranker over them (issue 31).

For a cloud (N, 3) in any pose, ``candidate_ups`` lists at most ``MAX_CANDIDATES`` directions that
should hold its true up:

- the inward normals of the convex hull's support planes (``hull_planes``: hull faces whose
  normals and offsets agree merged into one plane, ranked by area; for a scan, the hull of what is
  seen) — the shape resting on that plane has this up;
- the six signed principal axes (an axis of rotational symmetry is a principal axis, so it is one
  of these; the symmetry is a feature, ``sym_rot``);
- the shipped direction classifier's modes (``ClassifierDistribution``: its distribution over 218
  directions, TTA 1, the modes ``networks.direction_modes`` finds);

de-duplicated within ``DEDUP_DEG`` (a merged candidate keeps every source's flag).

``candidate_features`` describes each candidate as if the shape stood on it: physics (does the
centre of mass project inside the support polygon, the margin, the tipping angle, the support area,
the height of the centre of mass, the flatness of the base), shape (symmetry about the vertical
through the centroid, mass above and below, and its ``profile``: how the points and their reach
spread over height, the footprints of its lowest and highest slabs, how many separate contacts
touch the ground, each also against the same shape upside down), model (the classifier's mass
within 20° of it, its rank among the modes, and its mass over ``N_VIEWS`` turned views of the
cloud: ``ClassifierDistribution.views``), and where it came from.  Each shape's candidates are a query of ``Ranker``
(LightGBM ``lambdarank``, listwise, seeded and deterministic), trained on graded relevance (3: within
5° of the truth, 2: 10°, 1: 15°).

``orient.predict.CandidatePredictor`` runs all of it as an orient-tool predictor (``python -m
upright_jax.orient --ranker``).
"""

from __future__ import annotations

import numpy as np

#: at most this many candidates a cloud
MAX_CANDIDATES = 32
#: candidates closer than this are one
DEDUP_DEG = 5.0
#: hull faces whose normals are within this and whose planes are within ``PLANE_TOL`` are one plane
MERGE_DEG = 8.0
PLANE_TOL = 0.02
#: hull planes kept (largest first), classifier modes kept (and how far apart)
N_HULL = 20
N_MODES = 6
MODE_SEPARATION_DEG = 30.0
#: the band above the lowest point that counts as touching the ground, in units of the unit radius
CONTACT_TOL = 0.02
#: the classifier's probability within this of a candidate is its ``model_mass``
MASS_RADIUS_DEG = 20.0
#: relevance grades: within 5, 10, 15 degrees of the truth
GRADES_DEG = (5.0, 10.0, 15.0)
#: the classifier's views of a cloud (``ClassifierDistribution.views``): the cloud as it is, then
#: turned by seeded uniform rotations, each its own sample of points
N_VIEWS = 8
#: height bins of the profile features (``profile``)
PROFILE_BINS = 8
#: the band of the lowest and highest heights whose footprints ``profile`` compares (of the height)
SLAB = 0.1
#: base points closer than this (unit radius) are one contact (``profile``'s ``legs``)
LEG_LINK = 0.06

SOURCES = ("model", "pca", "hull")


def unit(v) -> np.ndarray:
    v = np.asarray(v, np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def angles_deg(u, v) -> np.ndarray:
    """Angles (degrees) between the rows of u (..., 3) and v (..., 3), broadcast."""
    return np.degrees(np.arccos(np.clip(np.sum(unit(u) * unit(v), -1), -1.0, 1.0)))


def normalize_cloud(points) -> np.ndarray:
    """Centred on the centroid, scaled to unit radius (float64)."""
    p = np.asarray(points, np.float64)
    p = p - p.mean(0)
    r = np.linalg.norm(p, axis=1).max()
    return p / (r if r > 0 else 1.0)


# ----------------------------------------------------------------------------- candidates


def hull_planes(points: np.ndarray, merge_deg: float = MERGE_DEG, plane_tol: float = PLANE_TOL):
    """The convex hull's support planes: ``(ups (F, 3), areas (F,))``, largest first.  ``ups`` are
    the inward normals (the up of the shape resting on that plane).  Hull faces are merged greedily,
    largest first, into the first plane whose normal is within ``merge_deg`` and whose offset is
    within ``plane_tol`` (unit-radius units), so a flat base sampled by many points is one plane."""
    from scipy.spatial import ConvexHull, QhullError

    p = np.asarray(points, np.float64)
    try:
        hull = ConvexHull(p)
    except (QhullError, ValueError):
        return np.zeros((0, 3)), np.zeros(0)
    nrm, off = hull.equations[:, :3], -hull.equations[:, 3]  # outward: n·x = off on the face
    tri = p[hull.simplices]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    cos_m = np.cos(np.radians(merge_deg))
    free = np.ones(len(area), bool)
    by_area = np.argsort(-area, kind="stable")
    cn, ca = [], []
    for f in by_area:  # the largest free face seeds a plane; every free face near it joins
        if not free[f]:
            continue
        join = free & (nrm @ nrm[f] >= cos_m) & (np.abs(off - off[f]) <= plane_tol)
        free &= ~join
        cn.append((area[join, None] * nrm[join]).sum(0))
        ca.append(area[join].sum())
    ca = np.asarray(ca)
    order = np.argsort(-ca, kind="stable")
    return -unit(np.asarray(cn)[order]), ca[order]


def pca_axes(points: np.ndarray) -> np.ndarray:
    """(3, 3): the principal axes as rows, greatest spread first."""
    p = np.asarray(points, np.float64)
    c = p - p.mean(0)
    w, v = np.linalg.eigh(c.T @ c / len(p))
    return v[:, np.argsort(w)[::-1]].T


def dedup(ups: np.ndarray, tags: list[dict], deg: float = DEDUP_DEG, limit: int = MAX_CANDIDATES):
    """Keep the first of candidates within ``deg`` of each other (merging their tags), at most
    ``limit``: ``(ups (C, 3), tags)``."""
    cos = np.cos(np.radians(deg))
    keep_u, keep_t = [], []
    for u, t in zip(unit(ups), tags):
        if keep_u:
            d = np.asarray(keep_u) @ u
            j = int(np.argmax(d))
            if d[j] >= cos:
                for k, v in t.items():
                    if k not in keep_t[j] or keep_t[j][k] is None:
                        keep_t[j][k] = v
                continue
        if len(keep_u) >= limit:
            continue
        keep_u.append(u)
        keep_t.append(dict(t))
    return np.asarray(keep_u).reshape(-1, 3), keep_t


def candidate_ups(points: np.ndarray, modes: tuple | None = None, sources=SOURCES, n_hull: int = N_HULL,
                  limit: int = MAX_CANDIDATES):
    """``(ups (C, 3), tags)`` for a cloud (N, 3), C ≤ ``limit``.  ``modes``: the classifier's
    ``(ups (M, 3), masses (M,))`` in the cloud's frame (``ClassifierDistribution.modes``), or None.
    ``sources``: which of ``model``, ``pca``, ``hull`` to use, in this order of priority; each tag
    says which sources named the candidate (``model_rank``, ``pca_axis`` 0..2 (greatest spread
    first), ``hull_rank`` and ``hull_area``)."""
    p = normalize_cloud(points)
    ups, tags = [], []
    for s in sources:
        if s == "model" and modes is not None:
            for r, u in enumerate(np.asarray(modes[0])):
                ups.append(u)
                tags.append({"model_rank": r})
        elif s == "pca":
            for i, a in enumerate(pca_axes(p)):
                for sg in (1.0, -1.0):
                    ups.append(sg * a)
                    tags.append({"pca_axis": i})
        elif s == "hull":
            hu, ha = hull_planes(p)
            for r, (u, a) in enumerate(zip(hu[:n_hull], ha[:n_hull])):
                ups.append(u)
                tags.append({"hull_rank": r, "hull_area": float(a)})
        elif s != "model":
            raise ValueError(f"unknown candidate source {s!r}; expected one of {SOURCES}")
    if not ups:
        return np.zeros((0, 3)), []
    return dedup(np.asarray(ups), tags, limit=limit)


# ----------------------------------------------------------------------------- features


def _frame(u: np.ndarray) -> np.ndarray:
    """(3, 3) rows: two horizontal axes and ``u``, a right-handed frame."""
    a = np.eye(3)[int(np.argmin(np.abs(u)))]
    e1 = unit(np.cross(u, a))
    return np.stack([e1, np.cross(u, e1), u])


def support_polygon(xy: np.ndarray):
    """The convex hull of 2-D contact points: ``(vertices (V, 2) counter-clockwise, area)``; fewer
    than 3 points or collinear ones give their hull as a segment or point, area 0."""
    from scipy.spatial import ConvexHull, QhullError

    xy = np.asarray(xy, np.float64)
    if len(xy) >= 3:
        try:
            h = ConvexHull(xy)
            return xy[h.vertices], float(h.volume)
        except (QhullError, ValueError):
            pass
    return xy, 0.0


def polygon_margin(poly: np.ndarray, q: np.ndarray) -> float:
    """The signed distance from ``q`` (2,) to the boundary of a convex polygon (V, 2) listed
    counter-clockwise: positive inside.  A degenerate polygon (segment, point) gives minus the
    distance to its nearest point."""
    if len(poly) < 3:
        if len(poly) == 0:
            return -1.0
        if len(poly) == 1:
            return -float(np.linalg.norm(q - poly[0]))
        a, b = poly[np.argmin(poly @ (poly[1] - poly[0]))], poly[np.argmax(poly @ (poly[1] - poly[0]))]
        t = np.clip((q - a) @ (b - a) / max((b - a) @ (b - a), 1e-18), 0, 1)
        return -float(np.linalg.norm(q - (a + t * (b - a))))
    a, b = poly, np.roll(poly, -1, axis=0)
    e = b - a
    n = np.stack([e[:, 1], -e[:, 0]], 1) / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-18)
    d = ((a - q) * n).sum(1)  # outward normals (ccw): distance inside is positive
    inside = float(d.min())
    if inside >= 0:
        return inside
    # outside: distance to the nearest edge segment
    t = np.clip(((q - a) * e).sum(1) / np.maximum((e * e).sum(1), 1e-18), 0, 1)
    return -float(np.linalg.norm(a + t[:, None] * e - q, axis=1).min())


#: what lies above and below, the shape standing on the candidate (``profile``): the share of points
#: in each height bin and their mean distance from the vertical through the centroid (of the
#: greatest), the footprints of the lowest and highest slabs (of the whole footprint) and their
#: difference, the number of separate contacts with the ground, how far the centres of those slabs
#: lie off the vertical, how much the middle narrows, and the slopes of both profiles with height.
#: Each also as its difference from the candidate's opposite (``*_vs_opposite``: upside down).
PROFILE = (tuple(f"share{i}" for i in range(PROFILE_BINS)) + tuple(f"reach{i}" for i in range(PROFILE_BINS)) +
           ("foot_low", "foot_high", "foot_low_minus_high", "legs", "low_offset", "high_offset", "waist",
            "reach_slope", "share_slope"))

FEATURES = (
    # physics: the shape standing on the candidate
    "inside", "margin", "tip_deg", "support_area", "com_height", "com_height_abs", "base_frac", "base_frac5", "base_spread",
    # shape
    "above_frac", "median_height", "skew", "height_ratio", "cos_pca0", "cos_pca1", "cos_pca2",
    "sym_rot", "sym_mirror", "sym_flip", "top_frac",
    # model
    "model_mass", "model_logmass", "model_rank", "model_max",
    # source
    "is_model", "is_pca", "is_hull", "hull_rank", "hull_area", "pca_axis",
    # relative to the shape's other candidates
    "margin_rel", "area_rel", "mass_rel", "tip_rel", "n_candidates",
    # the classifier over its views (``N_VIEWS``): the mean, least and spread of its mass near the
    # candidate, the share of views whose answer it is, the mean mass against the shape's best
    "views_mass", "views_min", "views_sd", "views_top", "views_mass_rel",
) + PROFILE + tuple(f"{f}_vs_opposite" for f in PROFILE)


def _symmetry_maps(u: np.ndarray, frame: np.ndarray, ps: np.ndarray) -> np.ndarray:
    """(4, 3, 3): the maps ``_symmetry`` scores for the vertical ``u`` (its ``frame``): a half turn
    about ``u`` through the centroid, the mirrors in the two vertical planes through the horizontal
    principal axes of the points ``ps``, the mirror in the horizontal plane."""
    xy = (ps @ frame.T)[:, :2]
    w, v = np.linalg.eigh(xy.T @ xy / len(xy))
    a1 = v[:, 1] @ frame[:2]
    return np.stack([2 * np.outer(u, u) - np.eye(3)] +
                    [np.eye(3) - 2 * np.outer(n, n) for n in (a1, np.cross(u, a1))] + [np.eye(3) - 2 * np.outer(u, u)])


def _symmetry(p: np.ndarray, tree, floor: float, maps: np.ndarray) -> np.ndarray:
    """How well the cloud maps onto itself under each candidate's ``_symmetry_maps`` (maps (C, 4,
    3, 3)): the mean nearest-neighbour distance of the mapped points over ``floor`` (1 = as close
    as its own sampling), (C, 3): the half turn about the vertical, the better of the two vertical
    mirrors, the mirror in the horizontal plane (up and down look alike).  One query for all."""
    mapped = np.einsum("cmij,nj->cmni", maps, p)
    err = tree.query(mapped.reshape(-1, 3))[0].reshape(mapped.shape[:3]).mean(-1) / floor
    return np.stack([err[:, 0], np.minimum(err[:, 1], err[:, 2]), err[:, 3]], 1)


def _footprint(xy: np.ndarray) -> float:
    return support_polygon(xy)[1] if len(xy) >= 3 else 0.0


def _legs(xy: np.ndarray) -> int:
    """How many separate contacts of at least 3 points the base points (n, 2) make, points closer
    than ``LEG_LINK`` linked: the connected components of that graph (labels propagated to each
    component's least index)."""
    from scipy.spatial import cKDTree

    n = len(xy)
    if n < 3:
        return 0
    pairs = cKDTree(xy).query_pairs(LEG_LINK, output_type="ndarray")
    labels = np.arange(n)
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        while True:
            m = np.minimum(labels[i], labels[j])
            new = labels.copy()
            np.minimum.at(new, i, m)
            np.minimum.at(new, j, m)
            new = new[new]  # each label is a smaller index of the same component: jump to its label
            if np.array_equal(new, labels):
                break
            labels = new
    return int((np.bincount(labels) >= 3).sum())


def _profile(q: np.ndarray, area_of) -> np.ndarray:
    """``profile`` with the footprint areas from ``area_of(mask)`` (the area of the hull of the
    rows ``mask`` of the cloud, seen from above)."""
    h = q[:, 2] - q[:, 2].min()
    hn = h / max(float(h.max()), 1e-9)
    r = np.linalg.norm(q[:, :2], axis=1)
    rn = r / max(float(r.max()), 1e-9)
    b = np.minimum((hn * PROFILE_BINS).astype(int), PROFILE_BINS - 1)
    count = np.bincount(b, minlength=PROFILE_BINS).astype(np.float64)
    share = count / len(q)
    reach = np.bincount(b, weights=rn, minlength=PROFILE_BINS) / np.maximum(count, 1)
    whole = max(area_of(np.ones(len(q), bool)), 1e-9)
    lo, hi = hn <= SLAB, hn >= 1 - SLAB
    low, high = q[lo, :2], q[hi, :2]
    f_low, f_high = area_of(lo) / whole, area_of(hi) / whole
    legs = _legs(q[h <= CONTACT_TOL, :2])
    rmax = max(float(r.max()), 1e-9)
    off_low = float(np.linalg.norm(low.mean(0))) / rmax if len(low) else 1.0
    off_high = float(np.linalg.norm(high.mean(0))) / rmax if len(high) else 1.0
    k = PROFILE_BINS // 4
    waist = reach[k:-k].mean() - 0.5 * (reach[:k].mean() + reach[-k:].mean())
    t = np.arange(PROFILE_BINS) / (PROFILE_BINS - 1) - 0.5
    slope = lambda y: float(((t - t.mean()) * (y - y.mean())).sum() / ((t - t.mean()) ** 2).sum())  # noqa: E731
    return np.array([*share, *reach, f_low, f_high, f_low - f_high, min(legs, 8), off_low, off_high, waist,
                     slope(reach), slope(share)], np.float64)


def profile(q: np.ndarray) -> np.ndarray:
    """``PROFILE`` (len(PROFILE),) of a cloud (N, 3) in a candidate's frame (``_frame``: x, y
    horizontal, z the candidate's up), centred on its centroid: what lies above and below."""
    return _profile(q, lambda mask: _footprint(q[mask, :2]))


def profiles(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``profile`` of the cloud standing on the candidate and upside down (a half turn about x),
    sharing their footprints: the same points seen from above and from below have the same hull
    area, so each set of rows is hulled once."""
    areas: dict = {}

    def area_of(mask):
        key = np.packbits(mask).tobytes()
        if key not in areas:
            areas[key] = _footprint(q[mask, :2])
        return areas[key]

    return _profile(q, area_of), _profile(q * np.array([1.0, -1.0, -1.0]), area_of)


def candidate_features(points: np.ndarray, ups: np.ndarray, tags: list[dict], dist: tuple | None = None,
                       n_sym: int = 256, seed: int = 0, views: tuple | None = None) -> np.ndarray:
    """(C, len(FEATURES)) float32 for a cloud (N, 3) and its candidates (``candidate_ups``).
    ``dist``: the classifier's ``(dirs (D, 3), p (D,))`` in the cloud's frame, or None (its
    features are then 0).  ``views``: its views of the cloud (``ClassifierDistribution.views``, one
    shape's ``(dirs (V, D, 3), p (V, D), answers (V, 3))`` in the cloud's frame), or None (then
    ``dist`` is the one view); ``dist`` defaults to their view 0.  The centre of mass is the centroid of the (surface) points."""
    from scipy.spatial import cKDTree

    p = normalize_cloud(points)
    rng = np.random.default_rng(seed)
    ps = p[rng.choice(len(p), size=min(n_sym, len(p)), replace=False)]
    tree = cKDTree(ps)
    floor = float(tree.query(ps, k=2)[0][:, 1].mean()) + 1e-9
    ax = pca_axes(p)
    cos_r = np.cos(np.radians(MASS_RADIUS_DEG))
    if dist is None and views is not None:
        dist = (np.asarray(views[0][0]), np.asarray(views[1][0]))
    if views is None and dist is not None:
        d0, p0 = np.asarray(dist[0]), np.asarray(dist[1])
        views = (d0[None], p0[None], d0[int(np.argmax(p0))][None])
    uu = unit(ups).reshape(-1, 3)
    frames = [_frame(u) for u in uu]
    sym = _symmetry(ps, tree, floor, np.stack([_symmetry_maps(u, fr, ps) for u, fr in zip(uu, frames)])
                    ) if len(uu) else np.zeros((0, 3))
    rows = []
    for u, t, fr, (sr, sm, sf) in zip(uu, tags, frames, sym):
        q = p @ fr.T
        h = q[:, 2] - q[:, 2].min()
        height = max(float(h.max()), 1e-9)
        hc = -float(q[:, 2].min())  # the centroid's height above the ground
        base = h <= CONTACT_TOL
        poly, area = support_polygon(q[base, :2])
        margin = polygon_margin(poly, np.zeros(2))
        spread = np.sqrt(np.clip(np.linalg.eigvalsh(np.cov(q[:, :2].T)), 0, None))
        hh = q[:, 2]
        sd = float(hh.std()) + 1e-9
        if dist is not None:
            near = dist[0] @ u >= cos_r
            mass = float(dist[1][near].sum())
            mmax = float(dist[1][near].max()) if near.any() else 0.0
        else:
            mass, mmax = 0.0, 0.0
        if views is not None:
            vm = ((np.asarray(views[0]) @ u >= cos_r) * np.asarray(views[1])).sum(1)  # (V,)
            vt = float((unit(views[2]) @ u >= cos_r).mean())
            seen = [float(vm.mean()), float(vm.min()), float(vm.std()), vt, 0.0]
        else:
            seen = [0.0] * 5
        up_prof, down_prof = profiles(q)  # and the same shape upside down
        rows.append([
            float(margin > 0), margin, float(np.degrees(np.arctan2(margin, max(hc, 1e-9)))), area, hc / height, hc,
            float(base.mean()), float((h <= 2.5 * CONTACT_TOL).mean()), float(np.sqrt(area) / (spread.sum() + 1e-9)),
            float((hh > 0).mean()), float(np.median(hh)) / height, float(((hh / sd) ** 3).mean()),
            height / (2 * spread.max() + 1e-9), *np.abs(ax @ u),
            sr, sm, sf, float((h >= height - CONTACT_TOL).mean()),
            mass, float(np.log(mass + 1e-6)), float(t.get("model_rank", N_MODES + 1)), mmax,
            float("model_rank" in t), float("pca_axis" in t), float("hull_rank" in t),
            float(t.get("hull_rank", N_HULL + 1)), float(t.get("hull_area", 0.0)), float(t.get("pca_axis", -1)),
            0.0, 0.0, 0.0, 0.0, float(len(ups)), *seen, *up_prof, *(up_prof - down_prof)])
    x = np.asarray(rows, np.float64).reshape(-1, len(FEATURES))
    if len(x):
        for name, src in (("margin_rel", "margin"), ("area_rel", "support_area"), ("mass_rel", "model_mass"),
                          ("tip_rel", "tip_deg"), ("views_mass_rel", "views_mass")):
            j = FEATURES.index(src)
            x[:, FEATURES.index(name)] = x[:, j] - x[:, j].max()
    return x.astype(np.float32)


#: the hemisphere agent's first look at the cloud turned so that the candidate is up (``AgentCheck``):
#: its auxiliary head's tilt from +z, its critic's value and its probability of stopping there
AGENT_FEATURES = ("agent_tilt", "agent_value", "agent_stop")
#: features ranked within each shape's candidates (``augment``): 0 for the largest, 1 for the smallest
RANKED = ("margin", "tip_deg", "support_area", "com_height", "base_frac", "base_frac5", "above_frac", "sym_mirror",
          "sym_rot", "model_mass", "hull_area", "top_frac", "height_ratio")
#: the orient tool's own answer for the cloud (the shipped model at its default TTA): its cosine with the candidate
TOOL_FEATURES = ("tool_cos",)
ALL_FEATURES = FEATURES + AGENT_FEATURES + TOOL_FEATURES + tuple(f"{f}_order" for f in RANKED)


def extra_columns(ups: np.ndarray, agent: np.ndarray | None = None, answer: np.ndarray | None = None) -> np.ndarray:
    """The columns after ``FEATURES`` of one shape's C candidates ups (C, 3), (C, 4):
    ``AGENT_FEATURES`` (``AgentCheck``'s (C, 3), or NaN) and ``TOOL_FEATURES`` (the cosine with
    the tool's answer (3,), or NaN)."""
    c = len(ups)
    a = np.full((c, len(AGENT_FEATURES)), np.nan) if agent is None else np.asarray(agent, np.float64)
    t = np.full((c, 1), np.nan) if answer is None else (unit(ups) @ unit(answer))[:, None]
    return np.concatenate([a, t], axis=1)


def augment(x: np.ndarray) -> np.ndarray:
    """One shape's features (C, len(FEATURES)), with or without the columns after them
    (``extra_columns``; the agent's alone, from before the tool's: C, 3; missing: NaN), and each
    ``RANKED`` feature's place among its candidates appended (C, len(ALL_FEATURES)): the ranker
    compares candidates of one shape."""
    x = np.asarray(x, np.float64)
    c = len(x)
    n_extra = len(AGENT_FEATURES) + len(TOOL_FEATURES)
    if x.shape[1] < len(FEATURES) + n_extra:
        x = np.concatenate([x, np.full((c, len(FEATURES) + n_extra - x.shape[1]), np.nan)], axis=1)
    cols = [FEATURES.index(f) for f in RANKED]
    order = np.argsort(np.argsort(-x[:, cols], axis=0, kind="stable"), axis=0, kind="stable")
    return np.concatenate([x, order / max(c - 1, 1)], axis=1)


def relevance(ups: np.ndarray, true_up: np.ndarray) -> np.ndarray:
    """(C,) int grades of each candidate against the truth: 3 within 5°, 2 within 10°, 1 within
    15°, else 0."""
    a = angles_deg(ups, np.asarray(true_up)[None])
    return sum((a <= g).astype(np.int32) for g in GRADES_DEG)


# ----------------------------------------------------------------------------- the classifier


class ClassifierDistribution:
    """The shipped direction classifier's distribution over its grid, for clouds in any frame, TTA
    1 (the principal frame without a sign flip, as ``models.Model.orient`` runs copy 0): ``__call__``
    (B, n, 3) normalized clouds → ``(dirs (B, D, 3), p (B, D), mode_ups (B, M, 3), mode_mass (B, M))``
    in the clouds' frames.  Mode 0 is the shipped model's own answer at TTA 1."""

    def __init__(self, checkpoint: str | None = None, n_modes: int = N_MODES,
                 separation_deg: float = MODE_SEPARATION_DEG):
        import functools

        import jax

        from .config import default_checkpoint
        from .eval import load_model

        self.loaded = load_model(checkpoint or default_checkpoint(False))  # (``ModelPredictor`` reuses it)
        self.config, self.network, _, self.params, self.checkpoint = self.loaded
        if self.config["model"]["kind"] != "direction":
            raise ValueError(f"{self.checkpoint}: not a direction classifier")
        self.n_points = int(self.config["env"]["n_points"])
        settings = dict(self.config["direction"], directions=self.config["model"]["directions"])
        self._fn = jax.jit(functools.partial(self._run, self.network, settings, int(n_modes),
                                             float(separation_deg)))

    @staticmethod
    def _run(network, settings, k, sep, params, pts):
        import jax.numpy as jnp

        from .models import direction_distribution
        from .networks import direction_modes

        m = pts.shape[0]
        flips = jnp.broadcast_to(jnp.eye(3, dtype=jnp.float32), (m, 3, 3))
        rot0, logp, grid = direction_distribution(network, params, settings, pts, flips)
        ups, mass = direction_modes(logp, grid, k, separation_deg=sep, radius_deg=MASS_RADIUS_DEG)
        return (jnp.einsum("mij,dj->mdi", rot0, grid), jnp.exp(logp), jnp.einsum("mij,mkj->mki", rot0, ups), mass)

    def __call__(self, clouds, batch: int = 64):
        import jax.numpy as jnp

        clouds = np.asarray(clouds, np.float32)
        outs = []
        for s in range(0, len(clouds), batch):
            x = clouds[s: s + batch]
            pad = batch - len(x)
            x = np.concatenate([x, np.repeat(x[-1:], pad, 0)]) if pad else x
            outs.append([np.asarray(v)[: batch - pad] for v in self._fn(self.params, jnp.asarray(x))])
        return tuple(np.concatenate([o[i] for o in outs]) for i in range(4))

    def views(self, clouds: list, rng: np.random.Generator, n_views: int = N_VIEWS, batch: int = 64):
        """The classifier on ``n_views`` views of each cloud (a list of (N_i, 3)), all turned back
        to the cloud's frame: ``(dirs (S, V, D, 3), p (S, V, D), mode_ups (S, M, 3), mode_mass (S, M),
        answers (S, V, 3))``.  View 0 is the cloud as it is (``__call__``'s TTA 1, whose modes are
        returned); view ``v`` > 0 turns it by a uniform rotation, each view its own sample of
        ``n_points`` points, all drawn from ``rng``.  ``rng`` may also be a list of generators, one
        a cloud: each cloud's rotations and samples are then its own, whatever else is in the batch."""
        own = isinstance(rng, (list, tuple))
        rngs = list(rng) if own else [rng] * len(clouds)
        dirs, prob, answers = [], [], []
        for v in range(max(int(n_views), 1)):
            if v == 0:
                rots = np.broadcast_to(np.eye(3), (len(clouds), 3, 3))
            else:
                rots = np.stack([random_rotation(g) for g in rngs]) if own else np.broadcast_to(
                    random_rotation(rng), (len(clouds), 3, 3))
            d, p, mu, mm = self(np.stack([model_inputs(c @ r.T, self.n_points, g) for c, r, g in zip(clouds, rots, rngs)]),
                                batch)
            if v == 0:
                modes = (mu, mm)
            # (S, D, 3): back to each cloud's frame
            dirs.append(np.einsum("sdi,sij->sdj", d, rots) if own else d @ rots[0])
            prob.append(p)
            answers.append(np.einsum("si,sij->sj", mu[:, 0], rots) if own else mu[:, 0] @ rots[0])
        return np.stack(dirs, 1), np.stack(prob, 1), modes[0], modes[1], np.stack(answers, 1)


class AgentCheck:
    """The hemisphere agent (default ``assets/models/orient_tilted``) looking once at a cloud turned
    so that each candidate is +z (the smallest turn), from a fresh LSTM state: ``__call__(cloud
    (n, 3), ups (C, 3)) → (C, 3)``: its auxiliary up head's angle from +z (degrees), its critic's
    value and its policy's probability of the stop action (``AGENT_FEATURES``)."""

    def __init__(self, checkpoint: str = "assets/models/orient_tilted", pad: int = MAX_CANDIDATES):
        import functools

        import jax

        from .eval import load_model

        self.config, self.network, env, self.params, self.checkpoint = load_model(checkpoint)
        if self.config["model"]["kind"] != "actor_critic":
            raise ValueError(f"{self.checkpoint}: not an actor-critic agent")
        self.n_points, self.pad, stop = int(self.config["env"]["n_points"]), int(pad), int(env.stop_action)
        self._fn = jax.jit(functools.partial(self._run, self.network, stop))

    @staticmethod
    def _run(network, stop, params, pts):
        import jax
        import jax.numpy as jnp

        _, logits, value, up = network.apply(params, network.initial_carry(pts.shape[0]), pts)
        tilt = jnp.degrees(jnp.arccos(jnp.clip(up[:, 2], -1.0, 1.0)))
        return jnp.stack([tilt, value, jax.nn.softmax(logits, -1)[:, stop]], -1)

    def __call__(self, cloud: np.ndarray, ups: np.ndarray) -> np.ndarray:
        import jax.numpy as jnp

        from .orient.geometry import rotation_to

        c = np.asarray(cloud, np.float64)
        turned = np.stack([c @ rotation_to(u, "z").T for u in ups] + [c] * (self.pad - len(ups))).astype(np.float32)
        return np.asarray(self._fn(self.params, jnp.asarray(turned)))[: len(ups)]


def model_inputs(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` of a cloud's points, centred and scaled to unit radius (what the classifier sees)."""
    p = np.asarray(points)
    return normalize_cloud(p[rng.choice(len(p), size=n, replace=len(p) < n)]).astype(np.float32)


# ----------------------------------------------------------------------------- the ranker


class Ranker:
    """A listwise ranker over each shape's candidates: LightGBM's ``lambdarank`` on
    ``ALL_FEATURES`` (``augment``; or the subset named by ``features``), seeded and deterministic
    (one thread, fixed row order).  ``fit(X, grades, group)``: X (rows, len(FEATURES)), ``group``
    the number of candidates of each shape, in order; ``score(X)``: one shape's candidates."""

    def __init__(self, seed: int = 0, n_estimators: int = 300, features=ALL_FEATURES, **params):
        self.seed, self.n_estimators = int(seed), int(n_estimators)
        self.features = tuple(features)
        self._cols = [ALL_FEATURES.index(f) for f in self.features]
        self.params = dict(learning_rate=0.05, num_leaves=15, min_child_samples=20, subsample=0.8, subsample_freq=1,
                           colsample_bytree=0.8, reg_lambda=1.0, **params)
        self.model = None

    def _make(self):
        import lightgbm as lgb

        return lgb.LGBMRanker(objective="lambdarank", n_estimators=self.n_estimators, random_state=self.seed,
                              deterministic=True, force_row_wise=True, n_jobs=1, verbose=-1,
                              label_gain=[0, 1, 3, 7], lambdarank_truncation_level=8, **self.params)

    def fit(self, x: np.ndarray, grades: np.ndarray, group) -> "Ranker":
        self.model = self._make()
        starts = np.concatenate([[0], np.cumsum(group)[:-1]]).astype(int)
        xa = np.concatenate([augment(x[s: s + n]) for s, n in zip(starts, group)])
        self.model.fit(xa[:, self._cols], np.asarray(grades, np.int32), group=list(group))
        return self

    def score(self, x: np.ndarray) -> np.ndarray:
        """The scores of one shape's candidates (C, len(FEATURES))."""
        if self.model is None:
            raise RuntimeError("Ranker.score before fit or load")
        return np.asarray(self.model.predict(augment(x)[:, self._cols], num_threads=1))

    def importances(self) -> dict:
        """Total gain of each feature's splits, as a share of all."""
        g = self.model.booster_.feature_importance(importance_type="gain")
        g = g / max(g.sum(), 1e-12)
        return {f: float(v) for f, v in sorted(zip(self.features, g), key=lambda t: -t[1])}

    def save(self, path: str) -> None:
        import json
        import os

        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        tmp = path + ".tmp"
        self.model.booster_.save_model(tmp)
        os.replace(tmp, path)
        with open(path + ".json.tmp", "w") as f:
            json.dump({"features": list(self.features), "seed": self.seed}, f)
        os.replace(path + ".json.tmp", path + ".json")

    @classmethod
    def load(cls, path: str) -> "Ranker":
        import json

        import lightgbm as lgb

        with open(path + ".json") as f:
            meta = json.load(f)
        r = cls(seed=meta["seed"], features=meta["features"])
        booster = lgb.Booster(model_file=path)

        class _Wrap:  # predict and booster_ as an LGBMRanker offers them
            booster_ = booster

            @staticmethod
            def predict(x, num_threads=1):
                return booster.predict(x, num_threads=num_threads)

        r.model = _Wrap()
        return r


def shape_softmax(scores: np.ndarray, temperature: float = 1.0) -> np.ndarray:
    s = np.asarray(scores, np.float64) / temperature
    e = np.exp(s - s.max())
    return e / e.sum()


# ----------------------------------------------------------------------------- a collection, prepared


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniform rotation (3, 3): a normalised Gaussian quaternion."""
    w, x, y, z = unit(rng.normal(size=4))
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def turn_collection(points, up, seed: int = 0, max_points: int = 2048, rotations: str = "sphere"):
    """Each shape's cloud turned by its own rotation (``sphere``: uniform, from ``default_rng([seed,
    i])``; ``cube``: one of the 24 turns between signed axes, a file as it comes in another up
    convention or on a side; ``none``: as stored), at most ``max_points`` of its points:
    ``(clouds, true ups (S, 3))``."""
    from .data.scans import CUBE_ROTATIONS

    if rotations not in ("sphere", "cube", "none"):
        raise ValueError(f"unknown rotations {rotations!r}")
    turned, true = [], []
    for i in range(len(points)):
        rng = np.random.default_rng([seed, i])
        R = (random_rotation(rng) if rotations == "sphere" else
             np.asarray(CUBE_ROTATIONS[rng.integers(len(CUBE_ROTATIONS))], np.float64) if rotations == "cube" else np.eye(3))
        p = np.asarray(points[i], np.float64)
        if len(p) > max_points:
            p = p[rng.choice(len(p), size=max_points, replace=False)]
        turned.append(p @ R.T)
        true.append(R @ unit(up[i]))
    return turned, np.asarray(true)


def agent_columns(turned: list, ups: list, agent, seed: int = 0, progress: str | None = None) -> list:
    """``AgentCheck`` on each turned cloud's candidates: a list of (C_i, 3)."""
    from tqdm import tqdm

    rng = np.random.default_rng([seed, 10**6 + 1])
    it = range(len(turned)) if progress is None else tqdm(range(len(turned)), desc=progress, unit="shape",
                                                         dynamic_ncols=True)
    return [agent(model_inputs(turned[i], agent.n_points, rng), ups[i]) for i in it]


def prepare(points: np.ndarray, up: np.ndarray, classifier=None, seed: int = 0, max_points: int = 2048,
            rotations: str = "sphere", sources=SOURCES, features: bool = True, baselines: bool = True,
            progress: str | None = None) -> dict:
    """Every shape of a collection (S, N, 3) with true ups (S, 3), turned by its own rotation
    (``turn_collection``: ``sphere``, ``cube`` or ``none``), its candidates,
    their features and grades, and the baselines on the same turned cloud: ``{"true" (S, 3),
    "ups"/"x"/"grade": lists of (C_i, ...), "shipped" (S, 3) (the classifier's answer, TTA 1),
    "identity", "pca_*", "resting_face" (S, 3)}``."""
    from tqdm import tqdm

    s_n = len(points)
    turned, true = turn_collection(points, up, seed, max_points, rotations)
    out = {"true": true, "ups": [], "x": [], "grade": [], "tags": []}
    if classifier is not None:
        rng = np.random.default_rng([seed, 10**6])
        vdirs, vprob, mu, mm, answers = classifier.views(turned, rng)
        out["shipped"] = unit(mu[:, 0])
    it = range(s_n) if progress is None else tqdm(range(s_n), desc=progress, unit="shape", dynamic_ncols=True)
    base = {k: [] for k in ("identity", "pca_least_more", "pca_least_fewer", "pca_greatest_more",
                            "pca_greatest_fewer", "resting_face")} if baselines else {}
    for i in it:
        p = turned[i]
        modes = None if classifier is None else (mu[i], mm[i])
        ups, tags = candidate_ups(p, modes, sources)
        out["ups"].append(ups)
        out["tags"].append(tags)
        out["grade"].append(relevance(ups, out["true"][i]))
        if features:
            v = None if classifier is None else (vdirs[i], vprob[i], answers[i])
            out["x"].append(candidate_features(p, ups, tags, seed=i, views=v))
        if baselines:
            c = normalize_cloud(p)
            base["identity"].append(np.array([0.0, 0.0, 1.0]))
            ax = pca_axes(c)
            for name, a in (("least", ax[2]), ("greatest", ax[0])):
                more = np.sign((c @ a > 0).mean() - 0.5 + 1e-6)
                base[f"pca_{name}_more"].append(a * more)
                base[f"pca_{name}_fewer"].append(-a * more)
            if features:
                base["resting_face"].append(resting_face(ups, out["x"][-1]))
            else:
                from .eval import stable_pose_up

                base["resting_face"].append(stable_pose_up(c))
    out.update({k: np.asarray(v) for k, v in base.items()})
    return out


def resting_face(ups: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The hull's most probable resting face among the candidates (``eval.stable_pose_up`` on the
    merged planes): of the hull planes the centre of mass projects inside, the one with the largest
    area over the squared height of the centre of mass (the share of random drops that end on it);
    the largest plane when none is stable."""
    hull = x[:, FEATURES.index("is_hull")] > 0
    if not hull.any():
        return ups[0]
    ok = hull & (x[:, FEATURES.index("inside")] > 0)
    score = x[:, FEATURES.index("hull_area")] / np.maximum(x[:, FEATURES.index("com_height_abs")], 1e-6) ** 2
    pick = ok if ok.any() else hull
    return ups[np.flatnonzero(pick)[np.argmax(score[pick])]]


def bootstrap_ci(hits: np.ndarray, n_boot: int = 2000, seed: int = 0) -> list[float]:
    """95 % percentile bootstrap interval of a mean over shapes."""
    h = np.asarray(hits, np.float64)
    if len(h) == 0:
        return [float("nan"), float("nan")]
    rng = np.random.default_rng(seed)
    m = h[rng.integers(0, len(h), size=(n_boot, len(h)))].mean(1)
    return [float(np.percentile(m, 2.5)), float(np.percentile(m, 97.5))]
