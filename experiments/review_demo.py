"""The review page (``python -m upright_jax.orient review``) on Sweet Home 3D's default catalog, a
collection no model was trained on: how many files a person must look at, and how many are right
after choosing among the three pictures of each.

    python experiments/review_demo.py [--jar .../sweethome3d.jar] [--work /tmp/review_demo]
           [--screenshot assets/review_page.png] [--out results/review_demo] [--serve [--port P]]
    python experiments/review_demo.py --smoke      # tiny procedural inputs, a stand-in model, seconds

1. The 92 models of the catalog (every one, as ``experiments/orient_files.py --collections
   sh3d_default`` takes them) are turned by the same seeded uniform random rotations and written
   as OBJ meshes, and as partial scans (PLY point clouds): 184 files, the truth known for each.
2. The tool runs on them as a user would (``python -m upright_jax.orient DIR --out OUT
   --write-alternatives``, a subprocess, the shipped model).
3. From its report and the truth: the flagged files (``p_correct`` < 0.5), the answer's accuracy
   (within 15°), the answer-or-alternative rate (the best of the three within 15°), and the accuracy
   after a review of the flagged files: the answer for the unflagged ones, the right one of the three
   for a flagged file where there is one ("none" where there is not).  95 % Wilson intervals.
4. That review is then done for real, on a copy of the folder, through the page's server: the
   first row's choice by its key in a headless Chromium (selenium; skipped where none is installed),
   which then takes the screenshot of the first rows (``--screenshot``), the rest by HTTP ``POST``.
   The accuracy after the review is measured again from the files written: each output's rotation
   of its input (a least-squares fit of the vertices) applied to the true up.
5. ``--serve``: the page on the untouched folder, until Ctrl-C.

Writes ``OUT.json`` and ``OUT.md`` (``--smoke``: into a temporary folder, not ``results/``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import threading
import time
import urllib.request

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PKGS = os.environ.get("PKGS", "/tmp/pkgs")  # the unpacked Debian packages (README, data commands)
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from upright_jax.data.dataset import atomic_write, atomic_write_text  # noqa: E402
from upright_jax.orient.core import CHECK_BELOW  # noqa: E402
from upright_jax.orient.geometry import AXES, angle_deg  # noqa: E402

RIGHT_DEG = 15.0


def wilson(k: int, n: int):
    """The 95 % Wilson interval of ``k`` of ``n``, rounded to 4 places (None when ``n`` is 0)."""
    import paper_common as C

    return None if n == 0 else [round(x, 4) for x in C.wilson(k / n, n)]


def rate(ok) -> dict:
    ok = np.asarray(ok, bool)
    return {"k": int(ok.sum()), "n": int(ok.size), "rate": round(float(ok.mean()), 4) if ok.size else None,
            "ci95": wilson(int(ok.sum()), int(ok.size))}


# ----------------------------------------------------------------------------- inputs


def catalog_files(work: str, jar: str, seed: int):
    """The catalog's 184 files, as ``orient_files.py --collections sh3d_default`` writes them;
    ``{abs path: truth up}``."""
    from orient_files import test_meshes, write_sets

    from upright_jax.data.loaders import load_sweethome3d

    if not os.path.exists(jar):
        sys.exit(f"error: {jar}: no Sweet Home 3D jar (apt-get download sweethome3d && dpkg -x sweethome3d_*.deb "
                 f"{PKGS}/sweethome3d)")
    meshes = test_meshes(load_sweethome3d, jar, 0, only_split=None)
    files = write_sets(work, {"sh3dd_mesh": ("obj", meshes), "sh3dd_scan": ("ply_scan", meshes)}, seed)
    return {os.path.abspath(r["path"]): np.asarray(r["truth"]) for rows in files.values() for r in rows}


class SmokeModel:
    """A stand-in direction classifier for ``--smoke``: for the files in sorted order (one batch),
    a given answer, two alternatives and a confidence."""

    n_points, tta, kind = 128, 1, "direction"

    def __init__(self, checkpoint, answers):
        self.checkpoint, self.answers = checkpoint, answers

    def __call__(self, clouds):
        b = len(clouds)
        rows = [self.answers[min(i, len(self.answers) - 1)] for i in range(b)]
        return {"up": np.array([r[0] for r in rows]), "confidence": np.array([r[1] for r in rows]),
                "steps": np.zeros(b, np.int32), "alt_ups": np.array([[[r[2], r[3]]] for r in rows]),
                "alt_mass": np.tile([[[0.3, 0.2]]], (b, 1, 1))}


def smoke_files(work: str, seed: int):
    """Six tiny procedural files (OBJ meshes and a PLY cloud), each turned by a seeded rotation;
    the stand-in's answers: right, wrong with the truth among the alternatives, or wrong."""
    import trimesh

    from upright_jax.data.scans import random_rotation
    from upright_jax.orient.predict import CALIBRATION_FILE

    d = os.path.join(work, "files")
    model = os.path.join(work, "model")
    os.makedirs(d, exist_ok=True)
    os.makedirs(model, exist_ok=True)
    with open(os.path.join(model, CALIBRATION_FILE), "w") as f:  # p_correct = the confidence
        json.dump({"calibrations": {"sphere/tta1": {"x": [0.0, 1.0], "y": [0.0, 1.0]}}}, f)
    rng = np.random.default_rng(seed)
    truth, answers = {}, []
    # (kind, which of answer/alt1/alt2 is right (-1: none), confidence)
    plan = [("mesh", 1, 0.1), ("mesh", 0, 0.3), ("cloud", 2, 0.2), ("mesh", -1, 0.25), ("mesh", 0, 0.9),
            ("cloud", 0, 0.8)]
    for i, (kind, right, conf) in enumerate(plan):
        base = trimesh.creation.box((1.2 + 0.2 * i, 0.8, 0.15))
        post = trimesh.creation.cylinder(radius=0.1, height=1.0 + 0.1 * i, sections=10)
        post.apply_translation([0.3, 0.0, 0.55 + 0.05 * i])
        m = trimesh.util.concatenate([base, post])
        Q = random_rotation(rng, "sphere")
        m.apply_transform(np.r_[np.c_[Q, np.zeros(3)], [[0, 0, 0, 1]]])
        path = os.path.join(d, f"s{i}.obj" if kind == "mesh" else f"s{i}.ply")
        if kind == "mesh":
            m.export(path)
        else:
            trimesh.PointCloud(trimesh.sample.sample_surface(m, 600, seed=i)[0]).export(path)
        t = Q[:, 2]
        a = np.cross(t, [0.3, 0.5, 0.8])
        a /= np.linalg.norm(a)
        ups = [-t, a, -a]  # three wrong answers, 90° or more from the truth and from each other
        if right >= 0:
            ups[right] = t
        truth[os.path.abspath(path)] = t
        answers.append((ups[0], conf, ups[1], ups[2]))
    order = sorted(range(len(plan)), key=lambda k: os.path.abspath(list(truth)[k]))
    return truth, SmokeModel(model, [answers[k] for k in order]), d


# ----------------------------------------------------------------------------- scoring


def score(rep: dict, truth: dict) -> dict:
    """Per file: the answer's and the alternatives' errors against the truth, flagged or not."""
    rows = []
    for e in rep["files"]:
        t = truth.get(os.path.abspath(e["input"]))
        if t is None or e.get("error") and not e.get("output"):
            continue
        errs = [angle_deg(e["up"], t)] + [angle_deg(a["up"], t) for a in (e.get("alternatives") or [])]
        p = e.get("p_correct")
        rows.append({"input": e["input"], "flagged": p is None or p < CHECK_BELOW, "p_correct": p, "errs": errs})
    return rows


def summary(rows) -> dict:
    flagged = np.array([r["flagged"] for r in rows])
    ans = np.array([r["errs"][0] <= RIGHT_DEG for r in rows])
    best = np.array([min(r["errs"][:3]) <= RIGHT_DEG for r in rows])
    after = np.where(flagged, best, ans)
    return {"files": len(rows), "flagged": int(flagged.sum()), "flagged_share": rate(flagged),
            "answer": rate(ans), "answer_or_alternative": rate(best),
            "flagged_answer": rate(ans[flagged]), "flagged_answer_or_alternative": rate(best[flagged]),
            "unflagged_answer": rate(ans[~flagged]), "after_review": rate(after),
            "do_nothing": None}


def oracle_choice(r) -> str:
    """What a person who knows the right up chooses: the right one of the three, else none."""
    errs = r["errs"][:3]
    k = int(np.argmin(errs))
    return ("answer", "alt1", "alt2")[k] if errs[k] <= RIGHT_DEG else "none"


def kabsch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation R that best takes the points a to b (b ≈ R a + t)."""
    a0, b0 = a - a.mean(0), b - b.mean(0)
    u, _, vt = np.linalg.svd(b0.T @ a0)
    s = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    return u @ s @ vt


def measured_after(rep: dict, truth: dict, up_axis: str) -> list[bool]:
    """Right or not, from the files written: each output's rotation of its input on the true up."""
    from upright_jax.orient import read_document

    ok = []
    for e in rep["files"]:
        t = truth.get(os.path.abspath(e["input"]))
        if t is None or not e.get("output"):
            continue
        R = kabsch(read_document(e["input"]).vertices, read_document(e["output"]).vertices)
        ok.append(angle_deg(R @ t, AXES[up_axis]) <= RIGHT_DEG)
    return ok


# ----------------------------------------------------------------------------- the browser


def find_chromium():
    try:
        import selenium  # noqa: F401
    except ImportError:
        return None, "selenium is not installed"
    browser = next((shutil.which(b) for b in ("chromium", "chromium-browser") if shutil.which(b)), None)
    driver = shutil.which("chromedriver")
    if not browser or not driver:
        return None, "no chromium / chromedriver (apt-get install chromium chromium-driver)"
    return (browser, driver), ""


def browser_session(url: str, first_key: str | None, shot: str | None, profile: str, width=1320, height=1060,
                    timeout=300.0):
    """Load the page in headless Chromium, press ``first_key`` on the first row, wait for the pictures
    in view, and save a screenshot of the first rows to ``shot``.  Returns what it saw."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By

    (browser, driver), _ = find_chromium()
    opts = webdriver.ChromeOptions()
    opts.binary_location = browser
    opts.page_load_strategy = "eager"  # the document, not every picture (they are drawn on demand)
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--disable-quic",
              "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync",
              "--hide-scrollbars", f"--user-data-dir={profile}", f"--window-size={width},{height}"):
        opts.add_argument(a)
    d = webdriver.Chrome(service=Service(driver), options=opts)
    try:
        d.set_page_load_timeout(timeout)
        d.get(url)
        rows = d.find_elements(By.CSS_SELECTOR, "#flagged .row")
        if first_key and rows:
            d.find_element(By.TAG_NAME, "body").send_keys(first_key)
            t0 = time.time()
            while "done" not in rows[0].get_attribute("class") and time.time() - t0 < 30:
                time.sleep(0.2)
            time.sleep(1.0)  # the smooth scroll to the next row
            d.execute_script("window.scrollTo(0, 0)")
        t0 = time.time()
        js = ("return [...document.images].filter(i => i.getBoundingClientRect().top < innerHeight)"
              ".every(i => i.complete && i.naturalWidth > 0)")
        while not d.execute_script(js) and time.time() - t0 < timeout:
            time.sleep(0.5)
        seen = {"rows": len(rows), "progress": d.find_element(By.ID, "progress").text,
                "first_row_done": bool(rows) and "done" in rows[0].get_attribute("class")}
        if shot:
            png = d.get_screenshot_as_png()

            def w(tmp):
                with open(tmp, "wb") as f:
                    f.write(png)

            atomic_write(shot, w, suffix=".png")
        return seen
    finally:
        d.quit()


# ----------------------------------------------------------------------------- main


def to_markdown(res: dict) -> str:
    s = res["summary"]

    def f(r):
        return f"{r['rate']:.3f} ({r['k']} of {r['n']}; 95 % CI {r['ci95'][0]:.3f}–{r['ci95'][1]:.3f})" if r["n"] else "–"

    L = [f"# The review page on {res['inputs']} ({res['date']})", "",
         f"{res['machine']}; the tool: `{res['tool_line']}`", "",
         f"- files: {s['files']}; **flagged (a person looks at them): {s['flagged']}**",
         f"- the answer right (within {RIGHT_DEG:g}°), no review: {f(s['answer'])}",
         f"- the answer or an alternative right: {f(s['answer_or_alternative'])} (what a review of every file, "
         f"the page's toggle on, would give)",
         f"- of the flagged: the answer {f(s['flagged_answer'])}; the answer or an alternative "
         f"{f(s['flagged_answer_or_alternative'])}",
         f"- of the unflagged: the answer {f(s['unflagged_answer'])}",
         f"- **right after the review of the flagged files** (the answer where unflagged, the right one of the "
         f"three where flagged): {f(s['after_review'])}",
         f"- the same, measured on the outputs the page wrote (a simulated reviewer choosing the right one of "
         f"the three, else none, through the server): {f(res['measured_after_review'])}",
         f"- do nothing (the file's +Z as up): {f(res['do_nothing'])}", "",
         f"Choices made: {res['choices']}. Browser: {res['browser']}."]
    return "\n".join(L) + "\n"


def run_server(out: str, prerender: bool):
    from upright_jax.orient.review import make_server

    srv = make_server(out, 0, prerender=prerender)
    t = threading.Thread(target=srv.serve_forever, daemon=True)
    t.start()
    return srv, t


def post(url: str, obj: dict) -> dict:
    req = urllib.request.Request(url + "api/choose", json.dumps(obj).encode(), {"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jar", default=os.path.join(PKGS, "sweethome3d", "usr", "share", "sweethome3d", "sweethome3d.jar"))
    ap.add_argument("--checkpoint", default=None, help="default: the shipped assets/models/orient")
    ap.add_argument("--tta", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--work", default=None, help="the files, outputs and review copy (default: /tmp/review_demo; "
                    "--smoke: a temporary folder)")
    ap.add_argument("--screenshot", default=None, help="default: assets/review_page.png (--smoke: in the work folder)")
    ap.add_argument("--out", default=None, help="OUT.json and OUT.md (default: results/review_demo; --smoke: in "
                    "the work folder)")
    ap.add_argument("--no-browser", action="store_true", help="no Chromium (no screenshot)")
    ap.add_argument("--serve", action="store_true", help="then serve the page on the untouched outputs until Ctrl-C")
    ap.add_argument("--port", type=int, default=0)
    ap.add_argument("--smoke", action="store_true", help="tiny procedural inputs and a stand-in model")
    args = ap.parse_args(argv)
    t_start = time.time()
    tmp_ctx = tempfile.TemporaryDirectory(prefix="review_smoke_") if args.smoke and not args.work else None
    work = args.work or (tmp_ctx.name if tmp_ctx else "/tmp/review_demo")
    shot = args.screenshot or (os.path.join(work, "review_page.png") if args.smoke
                               else os.path.join(REPO, "assets", "review_page.png"))
    out_base = args.out or (os.path.join(work, "review_demo") if args.smoke else os.path.join(REPO, "results", "review_demo"))
    if os.path.exists(work) and not args.smoke:
        shutil.rmtree(work)
    os.makedirs(work, exist_ok=True)
    out = os.path.join(work, "out")
    report = os.path.join(out, "orient_report.json")

    if args.smoke:
        from upright_jax.orient import Orienter, orient_files, summary_line

        truth, model, folder = smoke_files(work, args.seed)
        rep = orient_files([folder], out, Orienter(model, batch_size=8), report=report, progress=False,
                           write_alternatives=True)
        line, inputs = summary_line(rep), "tiny procedural files (--smoke, a stand-in model)"
    else:
        from orient_files import run_cli

        print("writing the catalog's files ...", flush=True)
        truth = catalog_files(work, args.jar, args.seed)
        folder = os.path.join(work, "files")
        print(f"  {len(truth)} files; running the tool ...", flush=True)
        rep, wall, line = run_cli(folder, out, args.checkpoint, args.tta, report, extra=["--write-alternatives"])
        print(f"  {line}  [{wall:.1f} s wall]", flush=True)
        inputs = "Sweet Home 3D's default catalog (never trained on): 92 OBJ meshes and their 92 partial scans (PLY)"
    rows = score(rep, truth)
    s = summary(rows)
    do_nothing = rate([angle_deg(AXES[rep["summary"]["up_axis"]], t) <= RIGHT_DEG for t in truth.values()])

    # the review, for real, on a copy of the outputs (the original stays for --serve)
    sim = os.path.join(work, "reviewed")
    if os.path.exists(sim):
        shutil.rmtree(sim)
    shutil.copytree(out, sim)
    # the copy's report names the copy's outputs
    with open(os.path.join(sim, "orient_report.json")) as f:
        rep_sim = json.load(f)
    def moved(p):
        return p and os.path.join(sim, os.path.relpath(os.path.abspath(p), os.path.abspath(out)))

    for e in rep_sim["files"]:
        e["output"] = moved(e.get("output"))
        for a in e.get("alternatives") or ():
            a["output"] = moved(a.get("output"))
    rep_sim["summary"]["out"] = sim
    from upright_jax.orient import write_report

    write_report(rep_sim, os.path.join(sim, "orient_report.json"))
    by_input = {r["input"]: r for r in rows}
    srv, t = run_server(sim, prerender=True)
    choices = {c: 0 for c in ("answer", "alt1", "alt2", "none")}
    browser = "not used (--no-browser)"
    try:
        order = [r for r in srv.review.rows if r["flagged"]]
        key = {"answer": "1", "alt1": "2", "alt2": "3", "none": "4"}
        first_choice = oracle_choice(by_input[order[0]["name"]]) if order else None
        done_in_browser = False
        if not args.no_browser:
            found, why = find_chromium()
            if found:
                prof = tempfile.mkdtemp(prefix="review_chrome_")
                try:
                    seen = browser_session(srv.url, key[first_choice] if first_choice else None, shot, prof)
                finally:
                    shutil.rmtree(prof, ignore_errors=True)
                done_in_browser = seen["first_row_done"]
                browser = (f"headless Chromium: {seen['rows']} flagged rows, the first chosen by its key "
                           f"('{key.get(first_choice)}'), progress '{seen['progress']}'; screenshot {shot}")
                print(f"  {browser}", flush=True)
            else:
                browser = f"skipped: {why}"
                print(f"  browser {browser}", flush=True)
        for k, r in enumerate(order):
            c = oracle_choice(by_input[r["name"]])
            choices[c] += 1
            if k == 0 and done_in_browser:
                continue
            post(srv.url, {"id": r["id"], "input": r["name"], "choice": c})
        state = srv.review.state()
    finally:
        srv.shutdown()
        srv.server_close()
    with open(os.path.join(sim, "orient_report.json")) as f:
        rep_done = json.load(f)
    measured = rate(measured_after(rep_done, truth, rep["summary"]["up_axis"]))
    reviews = [e.get("review") for e in rep_done["files"] if e.get("review")]
    assert len(reviews) == s["flagged"] == state["done"], (len(reviews), s["flagged"], state)

    res = {"date": time.strftime("%Y-%m-%d"), "inputs": inputs, "smoke": bool(args.smoke),
           "machine": f"{os.cpu_count()} CPU cores, load average {os.getloadavg()[0]:.1f} at the end (shared)",
           "tool_line": line, "right_within_deg": RIGHT_DEG, "check_below": CHECK_BELOW, "summary": s,
           "measured_after_review": measured, "do_nothing": do_nothing, "choices": choices, "browser": browser,
           "page_state_after": {k: state[k] for k in ("flagged", "done", "left", "total")},
           "per_file": [{"input": os.path.relpath(r["input"], work), "flagged": r["flagged"], "p_correct": r["p_correct"],
                         "err_deg": [round(float(x), 2) for x in r["errs"]]} for r in rows],
           "seconds": round(time.time() - t_start, 1)}
    res["summary"]["do_nothing"] = do_nothing
    md = to_markdown(res)
    print(md)
    atomic_write_text(out_base + ".json", json.dumps(res, indent=1) + "\n")
    atomic_write_text(out_base + ".md", md)
    print(f"wrote {out_base}.json and {out_base}.md in {res['seconds']:.1f} s")
    if args.serve:
        from upright_jax.orient.review import main as review_main

        review_main([out, "--port", str(args.port), "--no-browser"])
    if tmp_ctx:
        tmp_ctx.cleanup()
    return res


if __name__ == "__main__":
    main()
