"""The review page (``python -m upright_jax.orient review OUT_DIR``, issue 32), through HTTP with the
standard library's client against a server on a free port in a thread, and once in a real headless
Chromium (skipped where it is not installed).

The folder is made by the real ``orient_files`` with a stand-in predictor (``Stub``): four small
files (OBJ, PLY cloud, OFF, STL), each given a known answer, two alternatives and a confidence,
and a calibration that makes ``p_correct`` the confidence, so three are flagged and one is not."""

import hashlib
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from datetime import datetime

import numpy as np
import pytest
import trimesh

from upright_jax.orient import Orienter, orient_files, read_document
from upright_jax.orient.__main__ import main as cli_main
from upright_jax.orient.geometry import axis_angle
from upright_jax.orient.predict import CALIBRATION_FILE
from upright_jax.orient.review import make_server

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
X, Y, Z = np.eye(3)
#: per file, in sorted order: (name, p_correct, answer up, alternative 1, alternative 2)
FILES = [("a.obj", 0.20, Z, -Z, X), ("b.ply", 0.35, X, Z, Y), ("c.stl", 0.90, Z, -Z, Y), ("d.off", 0.10, Y, Z, -X)]
FLAGGED = sorted((f for f in FILES if f[1] < 0.5), key=lambda f: f[1])


class Stub:
    """Answers for one batch of the files in sorted order: up, confidence and two alternatives
    (as a direction classifier gives them: ``alt_ups`` (B, K, 2, 3), ``alt_mass`` (B, K, 2))."""

    n_points, tta, kind = 128, 1, "direction"

    def __init__(self, checkpoint):
        self.checkpoint = checkpoint

    def __call__(self, clouds):
        b = len(clouds)
        rows = [FILES[min(i, len(FILES) - 1)] for i in range(b)]  # the batch is padded with the last
        return {"up": np.array([r[2] for r in rows]), "confidence": np.array([r[1] for r in rows]),
                "steps": np.zeros(b, np.int32), "alt_ups": np.array([[[r[3], r[4]]] for r in rows]),
                "alt_mass": np.tile([[[0.3, 0.2]]], (b, 1, 1))}


def shape() -> trimesh.Trimesh:
    base = trimesh.creation.box((1.6, 1.0, 0.2))
    post = trimesh.creation.cylinder(radius=0.15, height=1.5, sections=10)
    post.apply_translation([0.3, 0.0, 0.85])
    m = trimesh.util.concatenate([base, post])
    T = np.eye(4)
    T[:3, :3] = axis_angle([1.0, 0.3, 0.0], np.radians(70.0))
    m.apply_transform(T)
    return m


def make_folder(root) -> tuple[str, str]:
    """``(input folder, output folder)``; the tool run with ``--write-alternatives``."""
    inp, out, model = (os.path.join(str(root), d) for d in ("in", "out", "model"))
    os.makedirs(inp)
    os.makedirs(model)
    with open(os.path.join(model, CALIBRATION_FILE), "w") as f:  # p_correct = the confidence
        json.dump({"calibrations": {"sphere/tta1": {"x": [0.0, 1.0], "y": [0.0, 1.0]}}}, f)
    m = shape()
    m.export(os.path.join(inp, "a.obj"))
    trimesh.PointCloud(trimesh.sample.sample_surface(m, 300, seed=0)[0]).export(os.path.join(inp, "b.ply"))
    m.export(os.path.join(inp, "c.stl"))
    m.export(os.path.join(inp, "d.off"))
    rep = orient_files([inp], out, Orienter(Stub(model), batch_size=8), report=os.path.join(out, "orient_report.json"),
                       progress=False, write_alternatives=True)
    assert [os.path.basename(e["input"]) for e in rep["files"]] == [f[0] for f in FILES]
    assert rep["summary"]["to_check"] == 3 and all(len(e["alternatives"]) == 2 for e in rep["files"])
    return inp, out


def sha(path) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


class Running:
    """A review server in a thread, as a context manager."""

    def __init__(self, out, prerender=False):
        self.srv = make_server(out, 0, prerender=prerender)
        self.url = self.srv.url
        self.t = threading.Thread(target=self.srv.serve_forever, daemon=True)

    def __enter__(self):
        self.t.start()
        return self

    def __exit__(self, *a):
        self.srv.shutdown()
        self.srv.server_close()
        self.t.join(5)


def get(url):
    with urllib.request.urlopen(url, timeout=30) as r:
        return r.status, r.headers.get("Content-Type"), r.read()


def post(url, obj):
    req = urllib.request.Request(url + "api/choose", json.dumps(obj).encode(), {"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def rows_of(page: str):
    """``[(id, input, [image URLs])]`` of the rows of a page or fragment, in order."""
    out = []
    for m in re.finditer(r'<div class="row[^"]*" id="r(\d+)" data-id="\d+" data-input="([^"]*)">(.*?)</button></div>',
                         page, re.S):
        out.append((int(m.group(1)), m.group(2), re.findall(r'<img src="([^"]+)"', m.group(3))))
    return out


def report(out):
    with open(os.path.join(out, "orient_report.json")) as f:
        return json.load(f)


def entry(out, name):
    return next(e for e in report(out)["files"] if os.path.basename(e["input"]) == name)


def assert_output_is(out_path, in_path, R):
    a, b = read_document(in_path), read_document(out_path)
    np.testing.assert_allclose(b.vertices, a.vertices @ np.asarray(R).T, atol=1e-6)


# ----------------------------------------------------------------------------- the server


def test_the_page_lists_the_flagged_files_with_three_pngs_each(tmp_path):
    inp, out = make_folder(tmp_path)
    with Running(out) as s:
        code, ctype, body = get(s.url)
        assert code == 200 and ctype.startswith("text/html")
        rows = rows_of(body.decode())
        # exactly the flagged files, lowest p_correct first
        assert [os.path.basename(name) for _, name, _ in rows] == [f[0] for f in FLAGGED]
        urls = [u for _, _, us in rows for u in us]
        assert all(len(us) == 3 for _, _, us in rows) and len(set(urls)) == 9
        for u in urls:
            code, ctype, png = get(s.url.rstrip("/") + u)
            assert code == 200 and ctype == "image/png" and png[:8] == b"\x89PNG\r\n\x1a\n"
        # the three pictures of a file differ (three orientations), and are cached beside the outputs
        a_id = rows[1][0]
        pics = {get(f"{s.url}img/{a_id}/{c}.png")[2] for c in ("answer", "alt1", "alt2")}
        assert len(pics) == 3
        assert len([f for f in os.listdir(os.path.join(out, ".review_cache")) if f.endswith(".png")]) == 9
        # the toggle's rows: the unflagged file alone
        _, _, frag = get(s.url + "rows?set=unflagged")
        assert [os.path.basename(n) for _, n, _ in rows_of(frag.decode())] == ["c.stl"]
        st = json.loads(get(s.url + "api/state")[2])
        assert (st["flagged"], st["done"], st["left"], st["total"]) == (3, 0, 3, 4)
        with pytest.raises(urllib.error.HTTPError) as e:
            get(s.url + "img/999/answer.png")
        assert e.value.code == 404


def test_a_choice_rewrites_the_output_keeps_the_input_and_survives_a_restart(tmp_path):
    inp, out = make_folder(tmp_path)
    before = {f: sha(os.path.join(inp, f)) for f in os.listdir(inp)}
    e = entry(out, "a.obj")
    rid = report(out)["files"].index(e)
    R_alt1 = np.asarray(e["alternatives"][0]["rotation"])
    out_a = os.path.join(out, "a.obj")
    with Running(out) as s:
        code, st = post(s.url, {"id": rid, "input": e["input"], "choice": "alt1"})
        assert code == 200 and (st["done"], st["left"]) == (1, 2)
        assert_output_is(out_a, e["input"], R_alt1)
        # the alternative really is another orientation than the answer the tool wrote
        assert not np.allclose(R_alt1, np.asarray(e["rotation"]), atol=1e-3)
        # bad requests: an unknown choice, an unknown file, a file that changed its name
        assert post(s.url, {"id": rid, "choice": "alt7"})[0] == 400
        assert post(s.url, {"id": 999, "choice": "alt1"})[0] == 409
        assert post(s.url, {"id": rid, "input": "other.obj", "choice": "alt1"})[0] == 409
        # not from another site: a form post, or another origin
        req = urllib.request.Request(s.url + "api/choose", json.dumps({"id": rid, "choice": "alt2"}).encode(),
                                     {"Content-Type": "text/plain"})
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(req, timeout=30)
        assert err.value.code == 403
        req.add_header("Content-Type", "application/json")
        req.add_header("Origin", "http://example.com")
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(req, timeout=30)
        assert err.value.code == 403
    rv = entry(out, "a.obj")["review"]
    assert rv["choice"] == "alt1" and datetime.fromisoformat(rv["at"]).tzinfo is not None
    assert {f: sha(os.path.join(inp, f)) for f in os.listdir(inp)} == before  # the inputs are untouched
    assert not [f for f in os.listdir(out) if f.endswith(".tmp")]
    with Running(out) as s:  # a new server: the choice is there
        st = json.loads(get(s.url + "api/state")[2])
        assert [f["review"]["choice"] for f in st["files"] if f["review"]] == ["alt1"]
        assert '1 done / 2 left' in get(s.url)[2].decode()
        # "none": the output goes back to the tool's answer, the file stays flagged
        code, st = post(s.url, {"id": rid, "input": e["input"], "choice": "none"})
        assert code == 200 and st["done"] == 1
        assert_output_is(out_a, e["input"], e["rotation"])
        # the second alternative of a point cloud, in its own format (PLY)
        b = entry(out, "b.ply")
        assert post(s.url, {"id": report(out)["files"].index(b), "choice": "alt2"})[0] == 200
        assert_output_is(os.path.join(out, "b.ply"), b["input"], b["alternatives"][1]["rotation"])
    assert entry(out, "a.obj")["review"]["choice"] == "none" and entry(out, "b.ply")["review"]["choice"] == "alt2"
    assert {f: sha(os.path.join(inp, f)) for f in os.listdir(inp)} == before


def test_concurrent_choices_on_different_files_are_all_kept(tmp_path):
    """Choices at the same moment, through one server and through a second server on the same folder
    (two tabs, two terminals), each on another file: all of them are in the report."""
    inp, out = make_folder(tmp_path)
    rep = report(out)
    jobs = [(i, e) for i, e in enumerate(rep["files"])]  # every file, the unflagged one too
    with Running(out) as s1, Running(out) as s2:
        for rnd, choice in enumerate(("alt1", "alt2")):
            barrier = threading.Barrier(len(jobs))
            codes = []

            def go(k, i, e):
                barrier.wait()
                codes.append(post((s1, s2)[k % 2].url, {"id": i, "input": e["input"], "choice": choice})[0])

            ts = [threading.Thread(target=go, args=(k, i, e)) for k, (i, e) in enumerate(jobs)]
            for t in ts:
                t.start()
            for t in ts:
                t.join(30)
            assert codes == [200] * len(jobs)
            got = report(out)
            assert [e.get("review", {}).get("choice") for e in got["files"]] == [choice] * len(jobs), rnd
            for e in got["files"]:
                assert_output_is(e["output"], e["input"], e["alternatives"][int(choice[-1]) - 1]["rotation"])


# ----------------------------------------------------------------------------- bad input


def test_bad_inputs_are_one_line_errors_with_exit_status_2(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    r = subprocess.run([sys.executable, "-m", "upright_jax.orient", "review", str(empty), "--no-browser"],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and "no orient report" in r.stderr and str(empty) in r.stderr

    def run(*args):
        rc = cli_main(["review", *args, "--no-browser"])
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("error: "), err
        return rc, err

    rc, err = run(str(tmp_path / "nowhere"))
    assert rc == 2 and "no such folder" in err
    (empty / "orient_report.json").write_text("{broken")
    rc, err = run(str(empty))
    assert rc == 2 and "cannot read the report" in err
    inp, out = make_folder(tmp_path)
    os.remove(os.path.join(out, "d.off"))
    rc, err = run(out)
    assert rc == 2 and "outputs it names are missing" in err and "d.off" in err
    shutil.copy(os.path.join(inp, "d.off"), os.path.join(out, "d.off"))
    with socket.socket() as busy:  # a port in use
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        rc, err = run(out, "--port", str(busy.getsockname()[1]))
    assert rc == 2 and "port in use" in err
    # the tool itself still takes its inputs as before
    assert cli_main([inp, "--out", str(tmp_path / "o2"), "--dry-run", "--checkpoint", str(tmp_path / "none"),
                     "--no-progress"]) == 2
    assert "no such checkpoint directory" in capsys.readouterr().err


# ----------------------------------------------------------------------------- a real browser


def _chromium():
    try:
        import selenium  # noqa: F401
    except ImportError:
        return None, "selenium is not installed (pip install selenium)"
    browser = next((shutil.which(b) for b in ("chromium", "chromium-browser") if shutil.which(b)), None)
    driver = shutil.which("chromedriver")
    if not browser or not driver:
        return None, "no chromium and chromedriver (Debian: apt-get install chromium chromium-driver)"
    return (browser, driver), ""


def chrome(tmp_path, width=1300, height=900):
    """A headless Chromium through selenium (flags for running as root, offline, a fresh profile)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    (browser, driver), _ = _chromium()
    opts = webdriver.ChromeOptions()
    opts.binary_location = browser
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--disable-quic",
              "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync",
              f"--user-data-dir={tmp_path / 'chrome-profile'}", f"--window-size={width},{height}"):
        opts.add_argument(a)
    return webdriver.Chrome(service=Service(driver), options=opts)


def test_in_a_real_browser_key_2_chooses_the_first_rows_alternative_1(tmp_path):
    found, why = _chromium()
    if not found:
        pytest.skip(why)
    from selenium.webdriver.common.by import By

    inp, out = make_folder(tmp_path)
    first = FLAGGED[0][0]  # the lowest p_correct
    e = entry(out, first)
    d = chrome(tmp_path)
    try:
        with Running(out) as s:
            d.get(s.url)
            rows = d.find_elements(By.CSS_SELECTOR, "#flagged .row")
            assert [r.get_attribute("data-input") for r in rows] == [entry(out, f[0])["input"] for f in FLAGGED]
            assert "current" in rows[0].get_attribute("class")
            d.find_element(By.TAG_NAME, "body").send_keys("2")
            t0 = time.time()
            while entry(out, first).get("review") is None and time.time() - t0 < 20:
                time.sleep(0.1)
            assert entry(out, first)["review"]["choice"] == "alt1"
            assert_output_is(os.path.join(out, first), e["input"], e["alternatives"][0]["rotation"])
            t0 = time.time()  # the page marks it and moves on to the next row
            while "current" not in rows[1].get_attribute("class") and time.time() - t0 < 10:
                time.sleep(0.1)
            assert "done" in rows[0].get_attribute("class") and "current" in rows[1].get_attribute("class")
            assert d.find_element(By.ID, "progress").text == "1 done / 2 left"
            # the pictures in view loaded
            js = ("return [...document.images].filter(i => i.getBoundingClientRect().top < innerHeight)"
                  ".every(i => i.complete && i.naturalWidth > 0)")
            t0 = time.time()
            while not d.execute_script(js) and time.time() - t0 < 20:
                time.sleep(0.1)
            assert d.execute_script(js) and d.execute_script("return document.images.length") == 9
    finally:
        d.quit()
