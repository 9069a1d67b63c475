"""What the paper-experiment scripts share (``table1.py``, ``table3.py``, ``fig3_omega.py``,
``error_curves.py``, ``qualitative.py``, ``paper_recipe.py``): training a config through
``upright_jax.train.train`` into a reusable workdir, evaluating a checkpoint on a named test set
through ``upright_jax.eval`` (``make_batch_eval``, ``evaluate_errors``, ``summarize``), the
machine/date header and the Markdown + JSON + PNG outputs under ``results/``.

Not a script: ``python experiments/<name>.py`` puts this folder first on ``sys.path``.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: the test sets of each scan type, per data source (``data.sources.named_source`` names)
SCAN_TYPES = ("complete", "partial", "single")
SCAN_SOURCES = {
    "procedural": {"complete": "procedural", "partial": "procedural_partial", "single": "procedural_single"},
    "sh3d": {"complete": "sh3d", "partial": "sh3d_partial", "single": "sh3d_single"},
}
SCAN_LABELS = {"complete": "complete", "partial": "partial", "single": "single scan"}

#: (config, overrides) of the agent and of BaseNet at each size.  ``quick``: about 10 minutes a run on
#: 2 CPU cores (the ``quick`` recipe cut to 1,600 warm-start + 400 rollout updates, its cosine schedule
#: over those 2,000; BaseNet's own 8,000 updates, about 3 minutes); ``full``: the configs as they are
#: (``quick``: 4,800 + 1,200 updates, 27 minutes on 2 cores); ``smoke``: seconds, for the tests.
SMOKE = ["train.num_updates=2", "eval.every=2", "eval.n_val=8", "checkpoint.every=2",
         "log.every=1"]
AGENT = {
    "smoke": ("tiny", SMOKE),
    "quick": ("quick", ["oracle.pretrain_updates=1600", "train.num_updates=2000", "train.time_limit_minutes=10.0",
                        "checkpoint.every=500"]),
    "full": ("quick", []),
}
BASENET = {
    "smoke": ("tiny", ["model.kind=basenet", *SMOKE]),
    "quick": ("basenet", ["train.time_limit_minutes=10.0"]),
    "full": ("basenet", []),
}


#: ``--smoke``'s help, the same in every script: what smoke mode does
SMOKE_HELP = ("seconds, no real data: tiny sizes on the tiny config's procedural library (configs/tiny.py), "
              "outputs to a temporary folder unless given; what the tests run (tests/test_smoke.py)")


def smoke_data(scan: str = "complete") -> str:
    """The path of the tiny config's procedural library of one scan type (``configs/tiny.py``: 32
    shapes of 128 points), built once into the data cache (``data.sources.cache_dir``), the same
    file the test suite trains on: what a smoke run reads instead of real data."""
    from upright_jax.config import load_config
    from upright_jax.data import procedural
    from upright_jax.data.sources import cache_dir, get_dataset

    d = {**load_config("tiny")["data"], "source": "procedural", "scan": scan, "mixture": []}
    get_dataset(d, progress=False)
    key = f"procedural-v{procedural.LIBRARY_VERSION}-{scan}-{d['n_shapes']}-{d['stored_points']}-{d['library_seed']}"
    path = os.path.join(cache_dir(), key + ".npz")
    if not os.path.exists(path):
        raise RuntimeError(f"smoke data: {path} was not written by data.sources.get_dataset; update smoke_data")
    return path


def smoke_out(name: str) -> str:
    """A fresh temporary folder for a smoke run's outputs (never results/ or assets/), printed."""
    import tempfile

    d = tempfile.mkdtemp(prefix=f"upright_smoke_{name}_")
    print(f"smoke run: outputs go to {d}", flush=True)
    return d


def shipped(name: str) -> str:
    """``assets/models/NAME``: a shipped model, which smoke runs use on tiny data."""
    return os.path.join(REPO, "assets", "models", name)


def size_of(args) -> str:
    """``smoke`` / ``quick`` / ``full`` from a script's ``--smoke`` and ``--quick`` flags."""
    return "smoke" if getattr(args, "smoke", False) else ("quick" if args.quick else "full")


def add_size_args(ap) -> None:
    """The options every training experiment shares: the size (``--quick``, the hidden ``--smoke``),
    the evaluation seed and test-set cap, where results go, retraining and the progress bar."""
    ap.add_argument("--seed", type=int, default=0, help="evaluation seed (rotations and points)")
    ap.add_argument("--max-test", type=int, default=0, help="at most this many test clouds a set (0: all)")
    ap.add_argument("--quick", action="store_true", help="the 2-CPU-core setting (about 10 minutes a run)")
    ap.add_argument("--smoke", action="store_true", help=SMOKE_HELP)
    ap.add_argument("--results", default=None, help="where the tables and plots go (default results/; "
                    "--smoke: a temporary folder)")
    ap.add_argument("--retrain", action="store_true", help="train again even where a finished run is reused")
    ap.add_argument("--no-progress", action="store_true")


def stem_suffix(size: str) -> str:
    return {"full": "", "quick": "_quick", "smoke": "_smoke"}[size]


def sized(args, stem: str) -> tuple[str, str, str]:
    """``(size, name, runs)`` of a training experiment: its size (``size_of``), the stem of its
    results named for the size (``table1_procedural_quick``), and where its runs go (``--runs``, or
    ``runs/<name>``)."""
    size = size_of(args)
    name = stem + stem_suffix(size)
    if args.results is None:
        args.results = smoke_out(name) if size == "smoke" else os.path.join(REPO, "results")
    runs = args.runs or os.path.join(args.results if size == "smoke" else os.path.join(REPO, "runs"),
                                     "runs" if size == "smoke" else name)
    return size, name, runs


def machine() -> str:
    return f"{platform.machine()} {os.cpu_count()} CPUs"


def header(what: str) -> str:
    return f"{datetime.date.today()} {machine()}; {what}"


def wilson(p: float, n: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson score interval of a proportion ``p`` of ``n`` trials ((nan, nan) when ``n`` is 0)."""
    if not n:
        return float("nan"), float("nan")
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * float(np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))) / d
    return max(0.0, c - h), min(1.0, c + h)


def angle(u, v) -> np.ndarray:
    """Degrees between the vectors of ``u`` and ``v`` (..., 3), broadcast; need not be unit."""
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip((u * v).sum(-1), -1.0, 1.0)))


def fmt(s: dict) -> str:
    """``0.957 / 0.934 / 0.860``: a summary's accuracy within 15° / 10° / 5°."""
    return f"{s['acc15']:.3f} / {s['acc10']:.3f} / {s['acc5']:.3f}"


def data_overrides(source: str, scan: str) -> list[str]:
    """Config overrides that train on one scan type of a source (one source, no mixture)."""
    if source == "procedural":
        return ["data.source=procedural", f"data.scan={scan}", "data.mixture=[]"]
    name = SCAN_SOURCES[source][scan] if source in SCAN_SOURCES else source
    return [f"data.source={name}", "data.mixture=[]"]


def run_training(config_name: str, overrides: list[str], workdir: str, retrain: bool = False,
                 progress: bool = True) -> dict:
    """Train ``config_name`` with ``overrides`` into ``workdir`` (``upright_jax.train.train``) unless a
    finished run of the same config is there already (``done.json``, same fingerprint); a run cut
    short is resumed.  Returns ``{"workdir", "seconds", "last_val", "reused"}``."""
    from upright_jax.config import fingerprint, load_config, save_json_atomic
    from upright_jax.train import train

    config = load_config(config_name, overrides)
    done_path = os.path.join(workdir, "done.json")
    if not retrain and os.path.exists(done_path):
        with open(done_path) as f:
            done = json.load(f)
        if done.get("fingerprint") == fingerprint(config):
            print(f"reusing {workdir} ({done['seconds']:.0f} s of training)", flush=True)
            return {**done, "workdir": workdir, "reused": True}
    if retrain and os.path.isdir(workdir):
        import shutil

        shutil.rmtree(workdir)
    resume = os.path.exists(os.path.join(workdir, "config.json"))
    print(f"training {config_name} {' '.join(overrides)} -> {workdir}{' (resumed)' if resume else ''}", flush=True)
    t0 = time.time()
    last_val = train(config, workdir, resume=resume, progress=progress)
    done = {"fingerprint": fingerprint(config), "seconds": time.time() - t0, "last_val": last_val,
            "config": config_name, "overrides": overrides, "date": str(datetime.date.today()), "machine": machine()}
    save_json_atomic(done, done_path)
    return {**done, "workdir": workdir, "reused": False}


class Model:
    """A loaded checkpoint (``eval.load_model``) and its compiled evaluations, one per rotation
    sampler (``eval.make_batch_eval``), reused across test sets."""

    def __init__(self, checkpoint: str, which: str = "best", tta: int = 1, baselines: bool = False):
        from upright_jax.eval import load_model

        self.config, self.network, self.env_params, self.params, self.dir = load_model(checkpoint, which)
        self.kind = self.config["model"]["kind"]
        self.tta, self.baselines = tta, baselines
        self._runs: dict = {}

    @property
    def trained_on(self) -> str:
        from upright_jax.data.sources import mixture_entries

        return " + ".join(e["label"] for e in mixture_entries(self.config["data"]))

    def dataset(self, source: str, split: str = "test", max_samples: int = 0):
        from upright_jax.data.sources import get_dataset, named_source

        ds = get_dataset(named_source(self.config["data"], source), progress=False).select_split(split)
        if max_samples and len(ds) > max_samples:
            ds = ds.subset(np.arange(len(ds)) < max_samples)
        return ds

    def run_for(self, rotations: str):
        from upright_jax.eval import make_batch_eval
        from upright_jax.models import from_config

        if rotations not in self._runs:
            model = from_config(self.config, self.network, self.env_params).replace(rotations=rotations)
            self._runs[rotations] = make_batch_eval(model, tta=self.tta, with_points=self.baselines)
        return self._runs[rotations]

    def errors(self, ds, rotations: str = "hemisphere", seed: int = 0, batch: int = 64) -> dict:
        """Every sample's errors in degrees (``eval.evaluate_errors``): ``agent`` (the model: the agent
        or BaseNet), ``identity`` (do nothing), ``oracle`` and, with ``baselines``, the PCA variants,
        the rotated clouds and their true up vectors.  Prerotated clouds are used as they are."""
        from upright_jax.eval import evaluate_errors

        rot = "none" if ds.prerotated else rotations
        batch = max(1, min(batch, len(ds)))
        return evaluate_errors(self.run_for(rot), self.params, ds.points, ds.up, seed, batch)


def summaries(errors: dict) -> dict:
    """``{"agent", "identity", "oracle"}`` summaries (``eval.summarize``) of ``Model.errors``."""
    from upright_jax.eval import summarize

    return {k: summarize(errors[k]) for k in ("agent", "identity", "oracle")}


def stable_pose_errors(points: np.ndarray, up: np.ndarray, progress: bool = False) -> np.ndarray:
    """The resting-pose baseline's error (``eval.stable_pose_up``) on every sample, in degrees."""
    from upright_jax.eval import stable_pose_up

    it = zip(points, up)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, total=len(points), desc="stable pose", unit="cloud", dynamic_ncols=True, leave=False)
    return np.array([float(np.degrees(np.arccos(np.clip(stable_pose_up(p) @ u, -1.0, 1.0)))) for p, u in it])


def write_outputs(results_dir: str, stem: str, md_lines: list[str], obj: dict, fig=None,
                  command: str = "") -> list[str]:
    """``results_dir/stem.md``, ``.json`` and (with ``fig``) ``.png``, each written atomically."""
    from upright_jax.config import save_json_atomic
    from upright_jax.data.dataset import atomic_write

    os.makedirs(results_dir, exist_ok=True)
    paths = [os.path.join(results_dir, f"{stem}.{ext}") for ext in ("md", "json", "png")]

    def _w(tmp):
        with open(tmp, "w") as f:
            f.write("\n".join(md_lines) + "\n")

    atomic_write(paths[0], _w)
    save_json_atomic({"date": str(datetime.date.today()), "machine": machine(), "command": command, **obj}, paths[1])
    if fig is None:
        return paths[:2]
    atomic_write(paths[2], lambda tmp: fig.savefig(tmp, dpi=110, format="png"), suffix=".png")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return paths


def command_line(script: str, argv) -> str:
    """``python experiments/NAME.py ARGS``: the command that reproduces a result, each argument
    quoted where the shell needs it (a label with a space stays one argument)."""
    import shlex

    return shlex.join(["python", f"experiments/{os.path.basename(script)}", *(sys.argv[1:] if argv is None else argv)])


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
