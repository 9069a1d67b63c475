"""Episodes, object sets, cases and the threaded runner of the grasp-and-place experiment.

One *case* is an object dropped lying on its side, turned about the vertical by θ, settled, and
scanned once.  From the case's settled state, an *episode* executes one grasp with one placement:

1. the hand appears 10 cm back along the approach, open, and moves in (0.6 s);
2. it closes (0.5 s): both pads must touch the object with a gap left between them, else
   ``grasp_missed``;
3. it lifts straight up to the transport height (1.0 s, held 0.2 s): the object must be off the
   table and held where it was (drift < 3 cm, < 20°), else ``lift_failed``;
4. it carries the object over the place point while turning it to the place orientation (1.6 s),
   then lowers it until the lowest scanned point is 12 mm above the table (1.0 s): the object must
   stay in the hand (drift < 5 cm, < 30°), else ``dropped_in_transit``;
5. it opens and, still within the 200 control steps (20 ms each: 4 s) that follow the release,
   backs off along its approach and rises.

From the first motion to the release, a touch of palm or finger on the table is a failure
(``table_collision``).  After the 200 control steps the case succeeds when the object's up axis is
within 15° of +Z.  Otherwise it is ``wrong_up`` (placed with an up estimate more than 15° off the
truth), ``fell_over`` (placed with a good estimate, but it did not stay up), ``not_upright``
(placed level, without upright: it was not stood up) or ``fell_off_table``.  With no candidate, or
none left by the projection filter, the case fails before any motion (``no_grasp``).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import math
import os
import time

import numpy as np

from . import grasps as GR
from . import place as PL
from . import scene as S
from .perception import Scan, angle_deg, scan_object

THETAS = tuple(range(0, 181, 30))
SUCCESS_DEG = 15.0
POST_RELEASE_STEPS = 200
PREGRASP_BACK = 0.10
#: drift limits of the object in the hand (translation m, rotation degrees)
LIFT_DRIFT = (0.03, 20.0)
TRANSIT_DRIFT = (0.05, 30.0)

REASONS = ("success", "no_grasp", "unreachable", "grasp_missed", "lift_failed", "dropped_in_transit", "table_collision",
           "wrong_up", "fell_over", "not_upright", "fell_off_table", "not_at_rest")


# ----------------------------------------------------------------------------- motion


def _min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


def _rotvec(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_rotvec()


def _from_rotvec(v: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(v).as_matrix()


class Segment:
    """A straight TCP motion from (p0, R0) to (p1, R1) in ``duration`` s (min-jerk timing,
    rotation along the geodesic), with a gripper command."""

    def __init__(self, name, duration, p0, R0, p1=None, R1=None, ctrl=None):
        self.name, self.duration = name, float(duration)
        self.p0, self.R0 = np.asarray(p0, np.float64), np.asarray(R0, np.float64)
        self.p1 = self.p0 if p1 is None else np.asarray(p1, np.float64)
        self.R1 = self.R0 if R1 is None else np.asarray(R1, np.float64)
        self.ctrl = ctrl
        self._rv = _rotvec(self.R0.T @ self.R1)

    def pose(self, t: float):
        s = _min_jerk(t / self.duration if self.duration > 0 else 1.0)
        return self.p0 + s * (self.p1 - self.p0), self.R0 @ _from_rotvec(s * self._rv)


# ----------------------------------------------------------------------------- episodes


@dataclasses.dataclass
class Plan:
    grasp: GR.Grasp | None
    place: str  # "upright" | "level"
    up: np.ndarray | None  # the up used to place (upright) -- world frame at scan time
    true_up: np.ndarray  # the object's true up at scan time


def _relative(hand_pos, hand_R, obj_pos, obj_R):
    return hand_R.T @ (obj_pos - hand_pos), hand_R.T @ obj_R


def _drift(rel0, rel1):
    dt = float(np.linalg.norm(rel1[0] - rel0[0]))
    c = (np.trace(rel0[1].T @ rel1[1]) - 1) / 2
    return dt, math.degrees(math.acos(float(np.clip(c, -1.0, 1.0))))


class CarryWatch:
    """The checks played while the gripper carries the object, from its pose in the hand at the
    grasp (``rel0``): ``lift`` records the largest drift of the object in the hand (``max_drift``:
    metres, degrees); ``transit`` fails once it drifts past ``TRANSIT_DRIFT``.  Both first run
    ``table_check`` (a collision with the table)."""

    def __init__(self, scene, rel0, table_check):
        self.scene, self.rel0, self.table_check = scene, rel0, table_check
        self.max_drift = [0.0, 0.0]

    def drift(self, d):
        return _drift(self.rel0, _relative(*self.scene.hand_pose(d), *self.scene.object_pose(d)))

    def lift(self, d):
        r = self.table_check(d)
        if r:
            return r
        dr = self.drift(d)
        self.max_drift = [max(self.max_drift[0], dr[0]), max(self.max_drift[1], dr[1])]
        return None

    def transit(self, d):
        r = self.table_check(d)
        if r:
            return r
        dr = self.drift(d)
        return "dropped_in_transit" if dr[0] > TRANSIT_DRIFT[0] or dr[1] > TRANSIT_DRIFT[1] else None


class Episode:
    """One grasp and placement from a settled state.  ``record(label, data)`` (optional) is called
    at the keyframes: grasp, lift, rotate, place, settle."""

    def __init__(self, scene: S.Scene, state: dict, plan: Plan, points: np.ndarray, spec: GR.GripperSpec,
                 record=None):
        self.scene, self.state, self.plan, self.points, self.spec = scene, state, plan, points, spec
        self.record = record
        self.log: dict = {}

    def _restore(self):
        import mujoco

        sc = self.scene
        d = mujoco.MjData(sc.model)
        d.qpos[:], d.qvel[:] = self.state["qpos"], self.state["qvel"]
        d.mocap_pos[:], d.mocap_quat[:] = self.state["mocap_pos"], self.state["mocap_quat"]
        d.ctrl[:] = self.state["ctrl"]
        d.time = self.state["time"]
        mujoco.mj_forward(sc.model, d)
        return d

    def _run_segment(self, d, seg: Segment, check=None):
        """Step through a segment; ``check(d)`` may return a failure reason to stop early."""
        import mujoco

        sc, m = self.scene, self.scene.model
        dt = m.opt.timestep * S.SUBSTEPS
        n = max(1, int(round(seg.duration / dt)))
        if seg.ctrl is not None:
            d.ctrl[0] = seg.ctrl
        for k in range(1, n + 1):
            p, R = seg.pose(k * dt)
            d.mocap_pos[sc.mocap] = p
            d.mocap_quat[sc.mocap] = S.quat_from_mat(R)
            mujoco.mj_step(m, d, nstep=S.SUBSTEPS)
            if check is not None:
                r = check(d)
                if r:
                    return r
        return None

    def _table_check(self, d):
        sc = self.scene
        if sc.touching(d, sc.gripper_geoms, sc.table_geom):
            return "table_collision"
        return None

    def run(self) -> dict:
        plan, sc, spec = self.plan, self.scene, self.spec
        g = plan.grasp
        out = {"place": plan.place}
        if g is None:
            return dict(out, success=False, reason="no_grasp", phase="select")
        d = self._restore()
        R_g = g.rotation
        open_w = g.opening or min(g.width + 2 * GR.APPROACH_CLEARANCE, spec.max_opening)
        pre = g.center - PREGRASP_BACK * g.approach
        sc.set_hand(d, pre, R_g, opening=open_w / 2)
        import mujoco

        mujoco.mj_forward(sc.model, d)
        obj0 = sc.object_pose(d)[0]
        # 1. approach
        r = self._run_segment(d, Segment("approach", 0.6, pre, R_g, g.center, R_g), self._table_check)
        if not r:
            r = self._run_segment(d, Segment("pause", 0.1, g.center, R_g), self._table_check)
        if r:
            return dict(out, success=False, reason=r, phase="approach")
        # 2. close
        r = self._run_segment(d, Segment("close", 0.5, g.center, R_g, ctrl=sc.ctrl_range[0]), self._table_check)
        if r:
            return dict(out, success=False, reason=r, phase="close")
        touching = [sc.touching(d, pad, sc.object_geoms) for pad in sc.pad_geoms]
        out["closed_opening"] = round(sc.opening(d), 4)
        if not all(touching) or sc.opening(d) < 0.003:
            return dict(out, success=False, reason="grasp_missed", phase="close")
        if self.record:
            self.record("grasp", d)
        hand_p, hand_R = sc.hand_pose(d)
        rel0 = _relative(hand_p, hand_R, *sc.object_pose(d))
        # the transport height: everything carried (scan points, gripper) clear of the table
        local = (self.points - hand_p) @ hand_R
        reach = max(np.linalg.norm(local, axis=1).max(), np.linalg.norm(spec.keypoints(open_w), axis=1).max())
        H = S.TABLE_TOP + reach + 0.04
        # 3. lift
        top = np.array([hand_p[0], hand_p[1], max(H, hand_p[2] + 0.1)])
        watch = CarryWatch(sc, rel0, self._table_check)
        r = self._run_segment(d, Segment("lift", 1.0, g.center, R_g, top, R_g), watch.lift)
        if not r:
            r = self._run_segment(d, Segment("hold", 0.2, top, R_g), watch.lift)
        drift_max = watch.max_drift
        out["lift_drift_m"], out["lift_drift_deg"] = round(drift_max[0], 4), round(drift_max[1], 2)
        out["lift_height_m"] = round(float(sc.object_pose(d)[0][2] - obj0[2]), 4)
        if r:
            return dict(out, success=False, reason=r, phase="lift")
        if (sc.touching(d, sc.object_geoms, sc.table_geom) or drift_max[0] > LIFT_DRIFT[0]
                or drift_max[1] > LIFT_DRIFT[1]):
            return dict(out, success=False, reason="lift_failed", phase="lift")
        if self.record:
            self.record("lift", d)
        # 4. transport and turn, lower
        if plan.place == "upright":
            turn = PL.placement_rotation(plan.up)
        else:
            turn = PL.level_rotation(hand_R)
        p_place, R_place = PL.place_pose(hand_p, hand_R, self.points, turn)
        above = np.array([p_place[0], p_place[1], top[2]])

        r = self._run_segment(d, Segment("transport", 1.6, top, R_g, above, R_place), watch.transit)
        if not r:
            r = self._run_segment(d, Segment("hold", 0.2, above, R_place), watch.transit)
        if r:
            return dict(out, success=False, reason=r, phase="transport")
        if self.record:
            self.record("rotate", d)
        r = self._run_segment(d, Segment("lower", 1.0, above, R_place, p_place, R_place), self._table_check)
        if not r:
            r = self._run_segment(d, Segment("hold", 0.2, p_place, R_place), self._table_check)
        if r:
            return dict(out, success=False, reason=r, phase="place")
        out["release_tilt_deg"] = round(angle_deg(sc.object_up(d), [0.0, 0.0, 1.0]), 2)
        if self.record:
            self.record("place", d)
        # 5. release and the 200 control steps after it
        dt = sc.model.opt.timestep * S.SUBSTEPS
        a = -R_place[:, 2]
        back = p_place - 0.08 * a
        up = back + np.array([0.0, 0.0, 0.12])
        segs = [Segment("open", 0.4, p_place, R_place, ctrl=sc.ctrl_range[1]),
                Segment("back", 0.8, p_place, R_place, back, R_place),
                Segment("rise", 0.8, back, R_place, up, R_place)]
        used = 0
        for seg in segs:
            self._run_segment(d, seg)
            used += int(round(seg.duration / dt))
        self._run_segment(d, Segment("idle", (POST_RELEASE_STEPS - used) * dt, up, R_place))
        if self.record:
            self.record("settle", d)
        tilt = angle_deg(sc.object_up(d), [0.0, 0.0, 1.0])
        out["final_tilt_deg"] = round(tilt, 2)
        pos = sc.object_pose(d)[0]
        if tilt <= SUCCESS_DEG:
            return dict(out, success=True, reason="success", phase="done")
        if pos[2] < S.TABLE_TOP - 0.05:
            return dict(out, success=False, reason="fell_off_table", phase="settle")
        if plan.place == "level":
            return dict(out, success=False, reason="not_upright", phase="settle")
        err = angle_deg(plan.up, plan.true_up)
        return dict(out, success=False, reason="wrong_up" if err > SUCCESS_DEG else "fell_over", phase="settle")


# ----------------------------------------------------------------------------- object sets

BOTTLE_SH3D = (("KatorLegaz.sh3f", "Kator Legaz#red-wine-bottle-01"), ("Scopia.sh3f", "Scopia#wine_bottle"),
               ("BlendSwap-CC-BY.sh3f", "Blend Swap CC-BY#beer_bottle"),
               ("BlendSwap-CC-0.sh3f", "Blend Swap CC-0#yogurtBottle"))
#: cups without saucers, lamps that stand (not the hanging ones) and small cabinets
CUP_VARIANTS = ("paper", "tumbler", "stemmed")
LAMP_VARIANTS = ("table", "desk", "floor", "torchiere")
CABINET_VARIANTS = ("nightstand", "drawer_chest", "kitchen")
OTHER_COUNTS = (("mug", 3), ("cup", 3), ("lamp", 2), ("cabinet", 2))


def sh3d_root_candidates() -> list:
    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    c = [os.environ.get("UPRIGHT_SH3D_ROOT", ""), os.path.join(repo, "pkgs", "sweethome3d-furniture"),
         os.path.join(os.path.dirname(repo), "pkgs", "sweethome3d-furniture"),
         os.path.join(os.environ.get("PKGS", "/tmp/pkgs"), "sweethome3d-furniture"),  # as the experiments unpack it
         "/usr/share/sweethome3d/furniture"]
    return [p for p in c if p and os.path.exists(p)]


def _procedural(category, allowed=None, n=10, skip=()):
    from ..data.procedural.library import variant_of

    out, s = [], 0
    while len(out) < n and s < 500:
        if s not in skip and (allowed is None or variant_of(category, s) in allowed):
            out.append({"kind": "procedural", "category": category, "seed": s, "variant": variant_of(category, s)})
        s += 1
    return out


def object_specs(set_name: str, sh3d_root: str | None = "auto") -> tuple:
    """``(specs, notes)``: the 10 objects of a set.  ``bottles``: the Sweet Home 3D bottles (when
    the catalogs are found) and procedural bottles up to 10; ``objects``: mugs, cups, standing
    lamps and squat cabinets of the procedural library."""
    notes = []
    if set_name == "bottles":
        specs = []
        roots = sh3d_root_candidates() if sh3d_root == "auto" else ([sh3d_root] if sh3d_root else [])
        if roots:
            from ..data.loaders.sweethome3d import sweethome3d_roots

            try:
                files = {os.path.basename(f): f for f in sweethome3d_roots(roots[0])}
            except Exception as e:  # noqa: BLE001 - no catalogs: procedural bottles only
                files = {}
                notes.append(f"Sweet Home 3D catalogs not read ({e}); procedural bottles only")
            for cat, ident in BOTTLE_SH3D:
                if cat in files:
                    specs.append({"kind": "sh3d", "category": "bottle", "catalog": files[cat], "id": ident})
        else:
            notes.append("no Sweet Home 3D catalogs found (set UPRIGHT_SH3D_ROOT); procedural bottles only")
        specs += _procedural("bottle", n=10 - len(specs))
        return specs, notes
    if set_name == "objects":
        specs = []
        for cat, k in OTHER_COUNTS:
            allowed = {"cup": CUP_VARIANTS, "lamp": LAMP_VARIANTS, "cabinet": CABINET_VARIANTS}.get(cat)
            specs += _procedural(cat, allowed, n=k)
        return specs, notes
    raise S.GraspError(f"unknown object set {set_name!r}; expected bottles or objects")


def spec_name(spec: dict) -> str:
    if spec.get("label"):
        return spec["label"]
    if spec["kind"] == "procedural":
        return f"{spec['category']}/{spec['seed']}-{spec['variant']}"
    return f"sh3d/{spec['id'].split('#')[-1]}"


def load_mesh(spec: dict):
    """The upright (+Z up, metres) trimesh of an object spec."""
    import trimesh

    if spec["kind"] == "procedural":
        from ..data.procedural.library import make_mesh

        return make_mesh(spec["category"], spec["seed"])
    if spec["kind"] == "sh3d":
        import zipfile

        from ..data.loaders.sweethome3d import _sh3d_entries, parse_properties, sweethome3d_model

        from ..data.loaders.sweethome3d import CATALOG_PROPERTIES

        with zipfile.ZipFile(spec["catalog"]) as z:
            props = {}
            names = z.namelist()
            inside = [c for c in CATALOG_PROPERTIES if c in names]  # the catalog's own file (a jar has many)
            for n in inside or [n for n in names if n.endswith(".properties")]:
                props.update(parse_properties(z.read(n)))
        entry = next((e for e in _sh3d_entries(props) if e["id"] == spec["id"]), None)
        if entry is None:
            raise S.GraspError(f"{spec['catalog']}: no entry {spec['id']!r}")
        m = sweethome3d_model(spec["catalog"], entry)  # +Y up, centimetres
        v = np.asarray(m.vertices) @ S.rot_x(math.pi / 2).T / 100.0
        v[:, 2] -= v[:, 2].min()
        return trimesh.Trimesh(v, m.faces, process=True)
    raise S.GraspError(f"unknown object kind {spec['kind']!r}")


def _prepare_job(spec):
    mesh = load_mesh(spec)
    return S.prepare_object(mesh, spec_name(spec), spec["category"])


def prepare_objects(specs: list, workers: int = 2, progress: bool = True) -> list:
    """``ObjectModel`` per spec.  Decompositions not in the cache yet (CoACD takes seconds per
    mesh) run in ``workers`` processes; the rest is quick and runs here."""
    from tqdm import tqdm

    todo = [i for i, sp in enumerate(specs) if S.needs_decomposition(load_mesh(sp), sp["category"])]
    out = [None] * len(specs)
    if len(todo) > 1 and workers > 1:
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        with cf.ProcessPoolExecutor(min(workers, len(todo)), mp_context=ctx) as ex:
            done = tqdm(ex.map(_prepare_job, [specs[i] for i in todo]), total=len(todo),
                        desc="convex decompositions", disable=not progress)
            for i, o in zip(todo, done):
                out[i] = o
    for i in tqdm(range(len(specs)), desc="objects", disable=not progress):
        if out[i] is None:
            out[i] = _prepare_job(specs[i])
    return out


# ----------------------------------------------------------------------------- cases


@dataclasses.dataclass
class Case:
    set_name: str
    obj_index: int
    name: str
    theta: float
    scene: S.Scene
    state: dict
    settled: bool
    scan: Scan
    candidates: list
    oracle_normals: bool = False

    @property
    def key(self) -> str:
        return f"{self.name}@{self.theta:g}"


def _snapshot(d) -> dict:
    return {"qpos": d.qpos.copy(), "qvel": d.qvel.copy(), "mocap_pos": d.mocap_pos.copy(),
            "mocap_quat": d.mocap_quat.copy(), "ctrl": d.ctrl.copy(), "time": float(d.time)}


def make_case(set_name, obj_index, scene: S.Scene, theta: float, spec: GR.GripperSpec, seed: int = 0,
              oracle_normals: bool = False) -> Case:
    d, ok = S.dropped(scene, theta)
    rng = np.random.default_rng([seed, obj_index, int(theta)])
    scan = scan_object(scene.world_mesh(d), true_up=scene.object_up(d), rng=rng)
    normals = scan.mesh_normals if oracle_normals else scan.normals
    cands = GR.sample_antipodal(scan.points, normals, spec, rng=rng, eye=scan.eye)
    return Case(set_name, obj_index, scene.obj.name, float(theta), scene, _snapshot(d), ok, scan, cands, oracle_normals)


def run_episode(case: Case, plan: Plan, spec: GR.GripperSpec, record=None) -> dict:
    t = time.perf_counter()
    out = Episode(case.scene, case.state, plan, case.scan.points, spec, record).run()
    out["wall_s"] = round(time.perf_counter() - t, 3)
    return out


def threaded(fn, items, workers: int, desc: str, progress: bool = True):
    """``[fn(x) for x in items]`` on ``workers`` threads (MuJoCo releases the GIL in mj_step)."""
    from tqdm import tqdm

    if workers <= 1:
        return [fn(x) for x in tqdm(items, desc=desc, disable=not progress)]
    with cf.ThreadPoolExecutor(workers) as ex:
        return list(tqdm(ex.map(fn, items), total=len(items), desc=desc, disable=not progress))
