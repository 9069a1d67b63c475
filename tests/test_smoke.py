"""Every experiment runs (issue 30, point 5): each script that ``experiments/reproduce.sh`` calls is
run as a user would run it, ``python experiments/NAME.py --smoke ...``, in a subprocess, with its
outputs sent to the test's temporary folder; the test asserts exit 0 and that the output file it
names exists and parses.  ``--smoke`` is tiny sizes and no real data: the tiny config's procedural
library (``paper_common.smoke_data``), the shipped models on it, synthetic meshes, procedural grasp
objects.  The subprocesses share the run's persistent compilation cache (``tests/conftest.py``).

The runs are marked ``smoke`` and left out of the default suite (``pyproject.toml``: ``-m "not smoke"``),
which must stay within five minutes on 2 cores; ``.ci/run`` runs them as a second step,
``python -m pytest -q -n 2 --dist load -m smoke tests/test_smoke.py``.

A script named in ``reproduce.sh`` that has no entry here fails ``test_every_reproduced_script_has_a_smoke_run``:
a new experiment comes with its smoke run, so a crash like the benchmark's (issue 30) cannot land
unseen again."""

import json
import os
import re
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXPERIMENTS = os.path.join(REPO, "experiments")


def _json(path):
    with open(path) as f:
        return json.load(f)


def _png(path):
    with open(path, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG"
    return path


def _md(path):
    with open(path) as f:
        text = f.read()
    assert text.strip(), f"{path}: empty"
    return text


PARSE = {".json": _json, ".png": _png, ".md": _md}

#: name -> (arguments after --smoke, with {d} the output folder; the files it must write, under {d})
SMOKE = {
    "oracle_ceiling": (["--json", "{d}/oracle.json"], ["oracle.json"]),
    "ablate_warmstart": (["--workdirs", "{d}/runs", "--json", "{d}/ablation.json"], ["ablation.json"]),
    "eval_suite": (["--json", "{d}/eval.json", "--md", "{d}/eval.md"], ["eval.json", "eval.md"]),
    "failure_modes": (["--json", "{d}/failure_modes.json"], ["failure_modes.json"]),
    "render_examples": (["--out", "{d}/examples.png"], ["examples.png"]),
    "bench_train": (["--json", "{d}/bench_train.json"], ["bench_train.json"]),
    "time_to_accuracy": (["--workdir", "{d}/runs", "--out", "{d}/tta"], ["tta.json", "tta.md", "tta.png"]),
    "refine_ceiling": (["--md", "{d}/refine.md", "--json", "{d}/refine.json"], ["refine.md", "refine.json"]),
    "agent_ceiling": (["--out", "{d}/agent_ceiling", "--walks", "8,2"], ["agent_ceiling.json", "agent_ceiling.md"]),
    "axis_ranker": (["--out", "{d}/axis_ranker"], ["axis_ranker.json", "axis_ranker.md"]),
    "orient_files": (["--out", "{d}/orient_files"], ["orient_files.json", "orient_files.md"]),
    "render_orient": (["--out", "{d}/orient.png"], ["orient.png"]),
    "grasp_place": (["--out", "{d}/grasp"], ["grasp.json", "grasp.md"]),
    "error_curves": (["--results", "{d}", "--tag", "t"], ["error_curves_t.json", "error_curves_t.png"]),
    "qualitative": (["--results", "{d}", "--tag", "t"], ["qualitative_t.json", "qualitative_t.png"]),
    "table3": (["--results", "{d}"], ["table3_procedural_smoke.json", "table3_procedural_smoke.png"]),
    "table1": (["--results", "{d}"], ["table1_procedural_smoke.json", "table1_procedural_smoke.png"]),
    "fig3_omega": (["--results", "{d}"], ["fig3_omega_smoke.json", "fig3_omega_smoke.png"]),
    "paper_recipe": (["--results", "{d}"], ["paper_recipe_smoke.json", "paper_recipe_smoke.png"]),
    "ablate_orient": (["--workdir", "{d}/runs", "--results", "{d}", "--assets", "{d}", "--out", "ab"],
                      ["ab.json", "ab.md", "ab.png"]),
    "ensemble_direction": (["--md", "{d}/ensemble.md", "--json", "{d}/ensemble.json"], ["ensemble.json"]),
    "tiebreak_direction": (["--results", "{d}", "--stem", "tb"], ["tb.json", "tb.png"]),
    "ambiguity": (["--out", "{d}/ambiguity"], ["ambiguity.json", "ambiguity.png"]),
    "bench_update": (["--json", "{d}/bench_update.json"], ["bench_update.json"]),
    "calibrate_confidence": (["--results", "{d}", "--stem", "cal"], ["cal.json", "cal.png"]),
    "near_duplicates": (["--md", "{d}/near.md"], ["near.md"]),
    "near_duplicates_prefiltered": (["--md", "{d}/near.md"], ["near.md"]),
    "montage_collection": (["--out", "{d}/montage.png"], ["montage.png"]),
    "review_demo": (["--work", "{d}/work", "--out", "{d}/review_demo", "--no-browser"], ["review_demo.json"]),
    "gpu_check": (["--out", "{d}/gpu_check"], ["gpu_check.json"]),
    "candidate_coverage": (["--out", "{d}/coverage"], ["coverage.json", "coverage.md"]),
    "cross_collection": (["--out", "{d}/cross"], ["cross.json", "cross.md"]),
    "grasp_arm": (["--out", "{d}/grasp_arm", "--no-frames"], ["grasp_arm.json", "grasp_arm.md"]),
    "main_job": (["--out", "{d}"], ["main_job.json"]),
    "report": (["--out", "{d}/results.md"], ["results.md", "README.md"]),
    "yardstick": (["--md", "{d}/yardstick.md", "--json", "{d}/yardstick.json"], ["yardstick.md", "yardstick.json"]),
}
#: scripts whose --smoke another change adds: run when their --help names it, skipped (saying so) until then
PENDING = {"bench_train", "gpu_check", "review_demo"}


def reproduced_scripts() -> list[str]:
    with open(os.path.join(EXPERIMENTS, "reproduce.sh")) as f:
        text = f.read()
    return sorted(set(re.findall(r"experiments/([A-Za-z0-9_]+)\.py", text)))


def test_every_reproduced_script_has_a_smoke_run():
    names = reproduced_scripts()
    assert "eval_suite" in names  # the pattern reads the file
    missing = [n for n in names if n not in SMOKE]
    assert not missing, f"experiments/reproduce.sh calls {missing}, which have no smoke run in tests/test_smoke.py"
    gone = [n for n in names if not os.path.exists(os.path.join(EXPERIMENTS, f"{n}.py"))]
    assert not gone, f"experiments/reproduce.sh calls scripts that do not exist: {gone}"


@pytest.fixture(scope="session")
def smoke_data():
    """The tiny library of every scan type, built once before the subprocesses read it."""
    sys.path.insert(0, EXPERIMENTS)
    import paper_common

    return {scan: paper_common.smoke_data(scan) for scan in ("complete", "partial", "single")}


def run_smoke(name: str, out_dir: str, extra=()):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.setdefault("JAX_PLATFORMS", "cpu")
    env["MPLBACKEND"] = "Agg"
    cmd = [sys.executable, os.path.join(EXPERIMENTS, f"{name}.py"), "--smoke", *extra]
    return subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=600)


@pytest.mark.smoke
@pytest.mark.parametrize("name", sorted(SMOKE))
def test_smoke(name, tmp_path, smoke_data):
    path = os.path.join(EXPERIMENTS, f"{name}.py")
    if not os.path.exists(path):
        pytest.skip(f"experiments/{name}.py does not exist")
    if name in PENDING:
        h = subprocess.run([sys.executable, path, "--help"], cwd=REPO, capture_output=True, text=True, timeout=300)
        if "--smoke" not in h.stdout:
            pytest.skip(f"experiments/{name}.py has no --smoke yet (another change adds it)")
    args, outputs = SMOKE[name]
    d = str(tmp_path)
    r = run_smoke(name, d, [a.format(d=d) for a in args])
    assert r.returncode == 0, f"{name} --smoke exited {r.returncode}:\n{r.stdout[-2000:]}\n{r.stderr[-4000:]}"
    for rel in outputs:
        p = os.path.join(d, rel)
        assert os.path.exists(p), f"{name} --smoke wrote no {rel}; it wrote {sorted(os.listdir(d))}"
        PARSE[os.path.splitext(p)[1]](p)
    wrote = re.findall(r"(?:wrote|written to|go to)\s+(\S+)", r.stdout + r.stderr)
    inside = [w for w in wrote if os.path.abspath(w).startswith((os.path.join(REPO, "results"), os.path.join(REPO, "assets")))]
    assert not inside, f"{name} --smoke says it wrote into results/ or assets/: {inside}"
