"""A review page for the orient tool's flagged files: ``python -m upright_jax.orient review OUT_DIR``.

It reads the report in ``OUT_DIR`` (``orient_report.json``, or ``--report``) and serves one HTML page
on 127.0.0.1 (standard library ``http.server``; inline JavaScript, no build step, nothing from the
internet).  One row per file to check (``p_correct`` below 0.5, or unknown), lowest ``p_correct``
first; each row shows the file stood up three ways: the tool's answer, alternative 1 and
alternative 2 (the report's ``rotation`` and each alternative's ``rotation``), rendered from one
fixed camera looking slightly down at a ground plane.  A click, or the keys 1, 2, 3, chooses the
upright one; 4 is "none of them" (the output keeps the tool's answer, and the file stays flagged).

A choice is written at once: the input is read again (``fileio.read_document``) and the chosen
rotation of it written as the file's output, in the input's own format (to a temporary name, then
renamed; the input is never written), then the report's entry gets ``review: {"choice", "at"}``,
written atomically.  One lock (a ``threading.Lock`` and an ``fcntl`` lock file, for two servers on
one folder), and the report re-read from disk before each write, so that two tabs never lose a
choice; the report on disk is the page's state, so a restarted server shows every choice made.

Renders are PNG files cached in ``OUT_DIR/.review_cache/`` (named by the input, its size and time,
and the rotation), made on demand and, in the background, for the flagged rows in page order.

Bad input (no report, a report whose outputs are missing, a port in use): one line on stderr, exit 2.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import hashlib
import html
import io
import json
import os
import sys
import threading
import urllib.parse
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np

from .core import CHECK_BELOW, write_report
from .fileio import InputError, read_document

CHOICES = ("answer", "alt1", "alt2", "none")
#: the pictures of a row, in the order of the keys 1, 2, 3
PICTURES = ("answer", "alt1", "alt2")
CACHE_DIR = ".review_cache"
REPORT_NAME = "orient_report.json"
#: bump when the pictures change, so that old cached renders are not served
RENDER_VERSION = 1
RENDER_PX = 240
MAX_FACES = 12000
MAX_POINTS = 5000
#: the camera: azimuth and elevation (degrees), looking slightly down
CAMERA_AZ, CAMERA_EL = -60.0, 22.0


class ReviewError(RuntimeError):
    """A problem with the review as a whole (no report, missing outputs, port in use)."""


# ----------------------------------------------------------------------------- the report


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).astimezone().isoformat(timespec="seconds")


def load_report(path: str) -> dict:
    try:
        with open(path) as f:
            rep = json.load(f)
    except FileNotFoundError:
        raise ReviewError(f"{path}: no orient report here (run `python -m upright_jax.orient INPUT... --out DIR` "
                          f"first, or give --report PATH)") from None
    except (OSError, ValueError) as e:
        raise ReviewError(f"{path}: cannot read the report ({type(e).__name__}: {e})") from None
    if not isinstance(rep, dict) or not isinstance(rep.get("files"), list) or not isinstance(rep.get("summary"), dict):
        raise ReviewError(f"{path}: not an orient report (no 'files' list and 'summary')")
    return rep


def is_flagged(e: dict) -> bool:
    """A file to check by hand: ``p_correct`` below ``CHECK_BELOW``, or no calibrated probability."""
    p = e.get("p_correct")
    return p is None or p < CHECK_BELOW


def _sort_key(e: dict):
    p = e.get("p_correct")
    return (p if p is not None else (e.get("confidence") or 0.0), e.get("input") or "")


def rotation_of(e: dict, choice: str) -> np.ndarray | None:
    """The 3×3 rotation a choice stands for (``none``: the answer's), or None for a missing alternative."""
    if choice in ("answer", "none"):
        return np.asarray(e["rotation"], np.float64).reshape(3, 3)
    k = int(choice[3:]) - 1
    alts = e.get("alternatives") or []
    if k >= len(alts) or alts[k].get("rotation") is None:
        return None
    return np.asarray(alts[k]["rotation"], np.float64).reshape(3, 3)


class Review:
    """One report and the folder it describes.  ``rows``: the reviewable entries (an output, not a
    part of a ``--split`` scene), each ``{"id": index in the report, "input", "output" (resolved
    paths), "flagged"}``, in page order (flagged first, lowest ``p_correct`` first)."""

    def __init__(self, out_dir: str, report: str | None = None):
        self.out_dir = os.path.abspath(out_dir)
        if not os.path.isdir(self.out_dir):
            raise ReviewError(f"{out_dir}: no such folder")
        self.report_path = os.path.abspath(report or os.path.join(out_dir, REPORT_NAME))
        rep = load_report(self.report_path)
        s = rep["summary"]
        self.up_axis = s.get("up_axis") or "z"
        self.rest_on_ground = bool(s.get("rest_on_ground"))
        self.base = self._base_dir(s.get("out"))
        self.cache = os.path.join(self.out_dir, CACHE_DIR)
        self.lock = threading.Lock()
        self.render_lock = threading.Lock()
        self._docs: dict = {}
        rows, missing, no_input = [], [], []
        for i, e in enumerate(rep["files"]):
            if not isinstance(e, dict) or not e.get("output") or not e.get("input") or e.get("rotation") is None:
                continue
            if "::" in e["input"]:  # a part of a --split scene: its output holds the others too
                continue
            inp, out = self.resolve(e["input"]), self.resolve(e["output"])
            if not os.path.isfile(out):
                missing.append(e["output"])
            if not os.path.isfile(inp):
                no_input.append(e["input"])
            rows.append({"id": i, "input": inp, "output": out, "name": e["input"], "flagged": is_flagged(e),
                         "key": _sort_key(e)})
        if missing:
            raise ReviewError(f"{self.report_path}: {len(missing)} of the outputs it names are missing, e.g. "
                              f"{missing[0]} (moved, deleted, or a --dry-run report?)")
        if no_input:
            raise ReviewError(f"{self.report_path}: {len(no_input)} of the inputs it names are missing, e.g. "
                              f"{no_input[0]} (a choice is written from the input)")
        if not rows:
            raise ReviewError(f"{self.report_path}: no output to review (every file failed, or a --split report)")
        outs = [r["output"] for r in rows]
        self.inputs_real = {os.path.realpath(r["input"]) for r in rows}
        if any(os.path.realpath(o) in self.inputs_real for o in outs):
            raise ReviewError(f"{self.report_path}: an output is also an input; refusing to write it")
        try:  # what a row is called: its path under the inputs' common folder
            common = os.path.commonpath([os.path.dirname(r["input"]) for r in rows])
        except ValueError:  # different drives
            common = ""
        for r in rows:
            r["label"] = os.path.relpath(r["input"], common) if common else r["input"]
        rows.sort(key=lambda r: (not r["flagged"], r["key"]))
        self.rows = rows
        self.by_id = {r["id"]: r for r in rows}

    # -- paths

    def _base_dir(self, out_as_given) -> str:
        """The folder the tool ran in: ``out_dir`` less the report's ``out`` (relative paths in the
        report are relative to it); the current folder when they do not line up."""
        if not out_as_given or os.path.isabs(out_as_given):
            return os.getcwd()
        parts = [p for p in os.path.normpath(out_as_given).split(os.sep) if p not in ("", ".")]
        here = self.out_dir.split(os.sep)
        if parts and ".." not in parts and here[-len(parts):] == parts:
            return os.sep.join(here[: -len(parts)]) or os.sep
        return os.getcwd()

    def resolve(self, p: str) -> str:
        if os.path.isabs(p):
            return p
        for c in (os.path.join(self.base, p), os.path.abspath(p)):
            if os.path.exists(c):
                return c
        return os.path.join(self.base, p)

    # -- state

    def read(self) -> dict:
        return load_report(self.report_path)

    def entry(self, rep: dict, rid: int) -> dict:
        row = self.by_id.get(rid)
        if row is None or rid >= len(rep["files"]) or rep["files"][rid].get("input") != row["name"]:
            raise KeyError(f"no file {rid} in the report (was it written again? reload the page)")
        return rep["files"][rid]

    def state(self, rep: dict | None = None) -> dict:
        rep = rep or self.read()
        files = []
        for r in self.rows:
            e = rep["files"][r["id"]] if r["id"] < len(rep["files"]) else {}
            files.append({"id": r["id"], "input": r["name"], "flagged": r["flagged"], "review": e.get("review")})
        flagged = [f for f in files if f["flagged"]]
        done = sum(1 for f in flagged if f["review"])
        return {"files": files, "flagged": len(flagged), "done": done, "left": len(flagged) - done,
                "total": len(files)}

    # -- a choice

    @contextlib.contextmanager
    def _locked(self):
        with self.lock:
            os.makedirs(self.cache, exist_ok=True)
            try:
                import fcntl
            except ImportError:  # not POSIX: the thread lock alone
                yield
                return
            with open(os.path.join(self.cache, "lock"), "a") as f:
                fcntl.flock(f, fcntl.LOCK_EX)
                try:
                    yield
                finally:
                    fcntl.flock(f, fcntl.LOCK_UN)

    def transform(self, doc, R: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = R
        if self.rest_on_ground:  # as the tool wrote it: the lowest point at height 0
            from .geometry import AXES

            t = AXES[self.up_axis]
            T[:3, 3] = -((np.asarray(doc.vertices) @ R.T) @ t).min() * t
        return T

    def choose(self, rid: int, choice: str, name: str | None = None) -> dict:
        """Write the output as ``choice`` of file ``rid`` and record it in the report; returns the state."""
        if choice not in CHOICES:
            raise ValueError(f"choice must be one of {', '.join(CHOICES)}, not {choice!r}")
        row = self.by_id.get(rid)
        if row is None or (name is not None and name != row["name"]):
            raise KeyError(f"no file {rid} ({name}) in the report (reload the page)")
        with self._locked():
            rep = self.read()  # another tab or server may have written since
            e = self.entry(rep, rid)
            R = rotation_of(e, choice)
            if R is None:
                raise ValueError(f"{row['name']} has no {choice}")
            try:
                doc = read_document(row["input"])
            except InputError as err:
                raise ValueError(f"{row['input']}: {err}") from None
            out = row["output"]
            if os.path.realpath(out) in self.inputs_real:
                raise ValueError(f"{out} is an input; not written")
            doc.write(out, [self.transform(doc, R)], lambda p: os.path.realpath(p) in self.inputs_real)
            e["review"] = {"choice": choice, "at": _now()}
            write_report(rep, self.report_path)
            return self.state(rep)

    # -- pictures

    def document(self, path: str):
        d = self._docs.get(path)
        if d is None:
            d = read_document(path)
            if len(self._docs) > 16:
                self._docs.pop(next(iter(self._docs)))
            self._docs[path] = d
        return d

    def picture(self, rid: int, choice: str, rep: dict | None = None) -> bytes | None:
        """The PNG of file ``rid`` turned as ``choice`` (cached), or None for a missing alternative."""
        row = self.by_id.get(rid)
        if row is None or choice not in PICTURES:
            raise KeyError(f"no picture {rid}/{choice}")
        e = self.entry(rep or self.read(), rid)
        R = rotation_of(e, choice)
        if R is None:
            return None
        st = os.stat(row["input"])
        key = hashlib.sha1(json.dumps([RENDER_VERSION, RENDER_PX, os.path.realpath(row["input"]), st.st_size,
                                       st.st_mtime_ns, np.round(R, 6).tolist(), self.up_axis]).encode()).hexdigest()
        path = os.path.join(self.cache, key[:20] + ".png")
        if os.path.exists(path):
            with open(path, "rb") as f:
                return f.read()
        with self.render_lock:
            if not os.path.exists(path):
                doc = self.document(row["input"])
                png = render_png(doc.vertices, None if doc.is_points else doc.faces, R, self.up_axis)
                from ..data.dataset import atomic_write

                def w(tmp):
                    with open(tmp, "wb") as f:
                        f.write(png)

                atomic_write(path, w, suffix=".png")
                return png
        with open(path, "rb") as f:
            return f.read()

    def prerender(self, stop: threading.Event) -> None:
        """Render the flagged rows' pictures in page order (a background thread)."""
        rep = self.read()
        for r in self.rows:
            if not r["flagged"]:
                break
            for c in PICTURES:
                if stop.is_set():
                    return
                try:
                    self.picture(r["id"], c, rep)
                except Exception:  # noqa: BLE001 - the request for it will report the error
                    pass


# ----------------------------------------------------------------------------- renders


def _camera():
    az, el = np.radians(CAMERA_AZ), np.radians(CAMERA_EL)
    eye = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])  # toward the camera
    right = np.array([-np.sin(az), np.cos(az), 0.0])
    up = np.cross(eye, right)
    return eye, right, up


def render_png(vertices, faces, R, up_axis: str = "z", px: int = RENDER_PX) -> bytes:
    """A shaded render (PNG bytes) of the mesh (or the points, ``faces`` None) turned by ``R``, its
    up axis (``up_axis``) drawn up, standing on a ground plane at its lowest point, seen from a fixed
    camera looking slightly down (orthographic; faces drawn far to near)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    v = np.asarray(vertices, np.float64) @ np.asarray(R, np.float64).T
    if up_axis == "y":  # draw +y up: (x, y, z) -> (x, -z, y)
        v = np.stack([v[:, 0], -v[:, 2], v[:, 1]], 1)
    lo, hi = v.min(0), v.max(0)
    c = (lo + hi) / 2
    r = float(np.linalg.norm(v - c, axis=1).max()) or 1.0  # the same for every rotation of the file
    v = (v - c) / r
    ground = float(v[:, 2].min())
    eye, right, cup = _camera()
    light = np.array([0.35, -0.55, 0.76])
    light /= np.linalg.norm(light)

    fig = Figure(figsize=(px / 100, px / 100), dpi=100)
    FigureCanvasAgg(fig)
    fig.patch.set_facecolor("#eef2f7")
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(-1.12, 1.12)
    ax.set_ylim(-1.12, 1.12)
    ax.set_aspect("equal")
    ax.axis("off")

    def proj(p):
        return np.stack([p @ right, p @ cup], -1)

    # the ground: a square with a grid, at the lowest point
    g = 1.6
    sq = np.array([[-g, -g, ground], [g, -g, ground], [g, g, ground], [-g, g, ground]])
    ax.add_collection(PolyCollection([proj(sq)], facecolors="#d8d2c4", edgecolors="none", zorder=0))
    ticks = np.linspace(-g, g, 9)
    lines = [proj(np.array([[t, -g, ground], [t, g, ground]])) for t in ticks] + \
            [proj(np.array([[-g, t, ground], [g, t, ground]])) for t in ticks]
    from matplotlib.collections import LineCollection

    ax.add_collection(LineCollection(lines, colors="#c2bba9", linewidths=0.6, zorder=0.5))
    flat = v.copy()
    flat[:, 2] = ground
    if faces is not None and len(faces):
        f = np.asarray(faces, np.int64)
        tri = v[f]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area = np.linalg.norm(n, axis=1)
        if len(f) > MAX_FACES:  # the largest faces
            keep = np.argsort(-area, kind="stable")[:MAX_FACES]
            f, tri, n, area = f[keep], tri[keep], n[keep], area[keep]
        n = n / (area[:, None] + 1e-12)
        ax.add_collection(PolyCollection(proj(flat[f]), facecolors="#9d978a", edgecolors="#9d978a",
                                         linewidths=0.3, zorder=1))  # the shadow, straight below
        shade = 0.3 + 0.7 * np.abs(n @ light)
        base = np.array([0.50, 0.62, 0.86])
        col = np.clip(shade[:, None] * base + 0.08, 0, 1)
        order = np.argsort(tri.mean(1) @ eye, kind="stable")  # far to near
        ax.add_collection(PolyCollection(proj(tri[order]), facecolors=col[order], edgecolors=col[order],
                                         linewidths=0.25, zorder=2))
    else:
        if len(v) > MAX_POINTS:
            v = v[np.random.default_rng(0).choice(len(v), MAX_POINTS, replace=False)]
            flat = np.c_[v[:, :2], np.full(len(v), ground)]
        s = proj(flat)
        ax.scatter(s[:, 0], s[:, 1], s=3, c="#a39d90", linewidths=0, zorder=1)
        depth = v @ eye
        order = np.argsort(depth, kind="stable")
        h = (v[:, 2] - ground) / max(float(np.ptp(v[:, 2])), 1e-9)
        col = np.c_[0.25 + 0.35 * h, 0.40 + 0.30 * h, 0.75 + 0.15 * h]
        p = proj(v)
        ax.scatter(p[order, 0], p[order, 1], s=4, c=col[order], linewidths=0, zorder=2)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, facecolor=fig.get_facecolor())
    return buf.getvalue()


# ----------------------------------------------------------------------------- the page


PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>orient review: {title}</title>
<style>
body {{ font: 14px/1.35 system-ui, sans-serif; margin: 0; background: #f7f8fa; color: #222; }}
header {{ position: sticky; top: 0; z-index: 5; background: #1f2d3d; color: #fff; padding: 8px 16px;
  display: flex; gap: 24px; align-items: center; flex-wrap: wrap; }}
header b {{ font-size: 16px; }} header label {{ cursor: pointer; }}
#progress {{ font-weight: 600; }} #bar {{ width: 160px; height: 8px; background: #44546a; border-radius: 4px; }}
#bar i {{ display: block; height: 100%; background: #6fcf97; border-radius: 4px; width: 0; }}
.help {{ color: #c9d3df; font-size: 12px; }} kbd {{ border: 1px solid #999; border-radius: 3px; padding: 0 4px;
  background: #fff; color: #222; font-size: 12px; }}
main {{ padding: 8px 16px 60vh; }}
.row {{ display: flex; gap: 12px; align-items: stretch; background: #fff; border: 2px solid #e1e5ea;
  border-radius: 8px; margin: 10px 0; padding: 8px; }}
.row.current {{ border-color: #2f80ed; box-shadow: 0 0 0 3px #cfe0fb; }}
.row.done {{ opacity: .55; }} .row.done.current {{ opacity: 1; }}
.meta {{ width: 220px; flex: none; overflow-wrap: anywhere; font-size: 13px; }}
.meta .name {{ font-weight: 600; }} .meta .p {{ color: #555; margin-top: 4px; }}
.meta .status {{ margin-top: 6px; font-weight: 600; color: #1b7f3b; }}
.row.chose-none .status {{ color: #b54708; }}
figure {{ margin: 0; cursor: pointer; border: 3px solid transparent; border-radius: 6px; text-align: center; }}
figure:hover {{ border-color: #9bbcf0; }} figure.chosen {{ border-color: #27ae60; background: #e8f6ee; }}
figure img, figure .missing {{ width: {px}px; height: {px}px; display: block; border-radius: 4px; }}
figure .missing {{ background: #eee; color: #888; display: flex; align-items: center; justify-content: center; }}
figure.off {{ cursor: default; }}
figcaption {{ font-size: 12px; padding: 2px; }}
button.none {{ align-self: center; padding: 8px 12px; border-radius: 6px; border: 1px solid #bbb; background: #fafafa;
  cursor: pointer; }} button.none.chosen {{ border-color: #b54708; background: #fdf1e7; }}
h2 {{ font-size: 15px; margin: 18px 0 4px; color: #445; }}
#unflagged {{ display: none; }} body.all #unflagged {{ display: block; }}
#msg {{ color: #ffb4a8; }}
</style></head>
<body>
<header><b>orient review</b><span>{title}</span>
<span id="progress">{done} done / {left} left</span><span id="bar"><i></i></span>
<label><input type="checkbox" id="toggle"> show unflagged files too ({n_unflagged})</label>
<span class="help"><kbd>1</kbd> answer <kbd>2</kbd> alternative 1 <kbd>3</kbd> alternative 2 <kbd>4</kbd> none
 &middot; <kbd>&darr;</kbd><kbd>&uarr;</kbd> move &middot; a click chooses too</span><span id="msg"></span></header>
<main>
<h2>{n_flagged} file(s) to check (p_correct &lt; {check:g}), least sure first</h2>
<div id="flagged">{rows}</div>
<div id="unflagged"><h2>{n_unflagged} unflagged file(s)</h2><div id="unflagged-rows"></div></div>
</main>
<script>
const KEYS = {{"1": "answer", "2": "alt1", "3": "alt2", "4": "none", "0": "none"}};
const LABEL = {{"answer": "answer", "alt1": "alternative 1", "alt2": "alternative 2", "none": "none (still flagged)"}};
const CHOICES = ["answer", "alt1", "alt2", "none"];
let current = null, loadedUnflagged = false;
function visibleRows() {{
  return [...document.querySelectorAll(".row")].filter(r => r.offsetParent !== null);
}}
function setCurrent(row, scroll) {{
  if (current) current.classList.remove("current");
  current = row;
  if (!row) return;
  row.classList.add("current");
  if (scroll) row.scrollIntoView({{block: "center", behavior: "smooth"}});
}}
function nextOpen(after) {{
  const rows = visibleRows(), i = rows.indexOf(after);
  for (const r of rows.slice(i + 1).concat(rows.slice(0, i + 1)))
    if (!r.classList.contains("done")) return r;
  return null;
}}
function mark(row, review) {{
  row.querySelectorAll(".chosen").forEach(e => e.classList.remove("chosen"));
  CHOICES.forEach(c => row.classList.remove("chose-" + c));
  const st = row.querySelector(".status");
  if (!review) {{ row.classList.remove("done"); st.textContent = ""; return; }}
  row.classList.add("done", "chose-" + review.choice);
  const el = row.querySelector('[data-choice="' + review.choice + '"]');
  if (el) el.classList.add("chosen");
  st.textContent = "chosen: " + LABEL[review.choice];
}}
function progress(s) {{
  document.getElementById("progress").textContent = s.done + " done / " + s.left + " left";
  document.querySelector("#bar i").style.width = (s.flagged ? 100 * s.done / s.flagged : 100) + "%";
}}
function apply(s) {{
  for (const f of s.files) {{
    const row = document.getElementById("r" + f.id);
    if (row) mark(row, f.review);
  }}
  progress(s);
}}
async function choose(row, choice) {{
  const el = row.querySelector('[data-choice="' + choice + '"]');
  if (!el || el.classList.contains("off")) return;
  const msg = document.getElementById("msg");
  try {{
    const r = await fetch("/api/choose", {{method: "POST", headers: {{"Content-Type": "application/json"}},
      body: JSON.stringify({{id: +row.dataset.id, input: row.dataset.input, choice: choice}})}});
    const s = await r.json();
    if (!r.ok) throw new Error(s.error || r.statusText);
    msg.textContent = "";
    apply(s);
    setCurrent(nextOpen(row) || row, true);
  }} catch (e) {{ msg.textContent = "not saved: " + e.message; }}
}}
document.addEventListener("click", e => {{
  const el = e.target.closest("[data-choice]"), row = e.target.closest(".row");
  if (el && row) {{ setCurrent(row, false); choose(row, el.dataset.choice); }}
}});
document.addEventListener("keydown", e => {{
  if (e.ctrlKey || e.metaKey || e.altKey) return;
  if (KEYS[e.key] && current) {{ e.preventDefault(); choose(current, KEYS[e.key]); }}
  else if (e.key === "ArrowDown" || e.key === "j" || e.key === "ArrowUp" || e.key === "k") {{
    const rows = visibleRows(), i = rows.indexOf(current);
    const j = (e.key === "ArrowDown" || e.key === "j") ? Math.min(i + 1, rows.length - 1) : Math.max(i - 1, 0);
    if (rows[j]) {{ e.preventDefault(); setCurrent(rows[j], true); }}
  }}
}});
document.getElementById("toggle").addEventListener("change", async e => {{
  if (e.target.checked && !loadedUnflagged) {{
    const r = await fetch("/rows?set=unflagged");
    document.getElementById("unflagged-rows").innerHTML = await r.text();
    loadedUnflagged = true;
    apply(await (await fetch("/api/state")).json());
  }}
  document.body.classList.toggle("all", e.target.checked);
  if (!current || current.offsetParent === null) setCurrent(visibleRows()[0] || null, false);
}});
async function poll() {{  // choices made in another tab
  try {{ apply(await (await fetch("/api/state")).json()); }} catch (e) {{}}
}}
setInterval(poll, 4000);
apply({state});
const rows0 = visibleRows();
setCurrent(rows0.find(r => !r.classList.contains("done")) || rows0[0] || null, false);
</script>
</body></html>
"""


def _row_html(review: Review, row: dict, e: dict) -> str:
    rid = row["id"]
    p = e.get("p_correct")
    pc = f"p_correct {p:.2f}" if p is not None else f"confidence {e.get('confidence') or 0:.2f} (no calibration)"
    alts = e.get("alternatives") or []
    parts = [f'<div class="row{" flagged" if row["flagged"] else " unflagged"}" id="r{rid}" data-id="{rid}" '
             f'data-input="{html.escape(row["name"], quote=True)}">',
             f'<div class="meta"><div class="name" title="{html.escape(row["input"], quote=True)}">'
             f'{html.escape(row["label"])}</div><div class="p">{pc}'
             f'{", tilt %.0f°" % e["tilt_deg"] if e.get("tilt_deg") is not None else ""}</div>'
             f'<div class="status"></div></div>']
    for k, c in enumerate(PICTURES, 1):
        label = "answer" if c == "answer" else f"alternative {k - 1}"
        if c != "answer":
            a = alts[k - 2] if k - 2 < len(alts) else None
            if a is None or a.get("rotation") is None:
                parts.append(f'<figure class="off" data-choice="{c}"><div class="missing">no {label}</div>'
                             f'<figcaption><kbd>{k}</kbd> {label}</figcaption></figure>')
                continue
            if a.get("mass") is not None:
                label += f" (mass {a['mass']:.2f})"
        parts.append(f'<figure data-choice="{c}"><img src="/img/{rid}/{c}.png" loading="lazy" alt="{c}" width="{RENDER_PX}" '
                     f'height="{RENDER_PX}"><figcaption><kbd>{k}</kbd> {label}</figcaption></figure>')
    parts.append('<button class="none" data-choice="none"><kbd>4</kbd> none</button></div>')
    return "".join(parts)


def page_html(review: Review) -> str:
    rep = review.read()
    st = review.state(rep)
    flagged = [r for r in review.rows if r["flagged"]]
    rows = "\n".join(_row_html(review, r, rep["files"][r["id"]]) for r in flagged)
    return PAGE.format(title=html.escape(review.report_path), done=st["done"], left=st["left"], rows=rows,
                       n_flagged=len(flagged), n_unflagged=len(review.rows) - len(flagged), check=CHECK_BELOW,
                       px=RENDER_PX, state=json.dumps(st).replace("</", "<\\/"))


def rows_html(review: Review, which: str) -> str:
    rep = review.read()
    want = which == "flagged"
    return "\n".join(_row_html(review, r, rep["files"][r["id"]]) for r in review.rows if r["flagged"] == want)


# ----------------------------------------------------------------------------- the server


class Handler(BaseHTTPRequestHandler):
    server_version = "upright-review/1"
    review: Review  # set on the subclass the server makes

    def log_message(self, fmt, *args):  # quiet: the page polls
        pass

    def _send(self, code: int, body: bytes, ctype: str, cache: bool = False):
        self.send_response(code)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-cache" if not cache else "max-age=3600")
        self.end_headers()
        self.wfile.write(body)

    def _json(self, code: int, obj):
        self._send(code, json.dumps(obj).encode(), "application/json")

    def do_GET(self):  # noqa: N802 - http.server's name
        u = urllib.parse.urlsplit(self.path)
        q = urllib.parse.parse_qs(u.query)
        try:
            if u.path in ("/", "/index.html"):
                return self._send(200, page_html(self.review).encode(), "text/html; charset=utf-8")
            if u.path == "/rows":
                which = (q.get("set") or ["unflagged"])[0]
                return self._send(200, rows_html(self.review, which).encode(), "text/html; charset=utf-8")
            if u.path == "/api/state":
                return self._json(200, self.review.state())
            if u.path.startswith("/img/") and u.path.endswith(".png"):
                rid, choice = u.path[len("/img/"): -len(".png")].split("/")
                png = self.review.picture(int(rid), choice)
                if png is None:
                    return self._json(404, {"error": f"file {rid} has no {choice}"})
                return self._send(200, png, "image/png")
        except (KeyError, ValueError) as e:
            return self._json(404, {"error": str(e).strip("'\"")})
        except Exception as e:  # noqa: BLE001 - a bad file must not take the page down
            return self._json(500, {"error": f"{type(e).__name__}: {e}"})
        return self._json(404, {"error": f"no such page {u.path}"})

    def do_POST(self):  # noqa: N802
        u = urllib.parse.urlsplit(self.path)
        if u.path != "/api/choose":
            return self._json(404, {"error": f"no such endpoint {u.path}"})
        # only the page itself: a JSON request (no plain form from another site) to this address
        port = self.server.server_address[1]
        own = {f"127.0.0.1:{port}", f"localhost:{port}"}
        origin = self.headers.get("Origin")
        if (self.headers.get("Content-Type") or "").split(";")[0].strip() != "application/json" \
                or (self.headers.get("Host") or "") not in own \
                or (origin and urllib.parse.urlsplit(origin).netloc not in own):
            return self._json(403, {"error": "a choice is taken from the review page only (JSON, same origin)"})
        try:
            n = int(self.headers.get("Content-Length") or 0)
            body = json.loads(self.rfile.read(n) or b"{}")
            rid, choice = int(body["id"]), str(body["choice"])
        except (ValueError, KeyError, TypeError) as e:
            return self._json(400, {"error": f"expected JSON {{id, choice[, input]}} ({type(e).__name__}: {e})"})
        try:
            return self._json(200, self.review.choose(rid, choice, body.get("input")))
        except KeyError as e:
            return self._json(409, {"error": str(e).strip("'\"")})
        except ValueError as e:
            return self._json(400, {"error": str(e)})
        except Exception as e:  # noqa: BLE001
            return self._json(500, {"error": f"{type(e).__name__}: {e}"})


class ReviewServer(ThreadingHTTPServer):
    daemon_threads = True

    def handle_error(self, request, client_address):
        if isinstance(sys.exc_info()[1], (BrokenPipeError, ConnectionResetError)):
            return  # a tab closed while its pictures were on the way
        super().handle_error(request, client_address)


def make_server(out_dir: str, port: int = 0, report: str | None = None, prerender: bool = True):
    """A ``ReviewServer`` on 127.0.0.1 (``port`` 0: a free one) for the report in ``out_dir``; not
    yet serving (call ``serve_forever``; ``shutdown`` and ``server_close`` to stop).  ``server.url``
    is its address.  Raises ``ReviewError`` for a bad folder or report, or a port in use."""
    review = Review(out_dir, report)
    handler = type("BoundHandler", (Handler,), {"review": review})
    try:
        srv = ReviewServer(("127.0.0.1", int(port)), handler)
    except OSError as e:
        raise ReviewError(f"cannot listen on 127.0.0.1:{port}: "
                          f"{'port in use' if e.errno in (98, 48, 10048) else 'refused'} ({e.strerror or e})") from None
    srv.review = review
    srv.url = f"http://127.0.0.1:{srv.server_address[1]}/"
    srv.stop_event = threading.Event()
    srv.prerender_thread = None
    if prerender:
        srv.prerender_thread = threading.Thread(target=review.prerender, args=(srv.stop_event,), daemon=True)
        srv.prerender_thread.start()
    orig_close = srv.server_close

    def close():
        # stop the pre-rendering and wait for the picture it is drawing: a daemon thread still inside
        # native drawing code when the interpreter exits aborts the process ("terminate called ...")
        srv.stop_event.set()
        if srv.prerender_thread is not None:
            srv.prerender_thread.join()
        orig_close()

    srv.server_close = close
    return srv


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m upright_jax.orient review",
                                description="Check the orient tool's flagged files by eye in a browser: one row "
                                            "per file, the answer and its two alternatives; a click or the keys "
                                            "1/2/3 (4: none) writes the chosen one as the output.")
    p.add_argument("out_dir", metavar="OUT_DIR", help="the tool's --out folder (holds orient_report.json)")
    p.add_argument("--port", type=int, default=0, help="port on 127.0.0.1 (default: a free one)")
    p.add_argument("--report", default=None, help="the report (default: OUT_DIR/orient_report.json)")
    p.add_argument("--no-browser", action="store_true", help="only print the address")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        srv = make_server(args.out_dir, args.port, args.report)
    except ReviewError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    st = srv.review.state()
    print(f"review {srv.review.report_path}: {st['flagged']} flagged of {st['total']} file(s), {st['done']} done, "
          f"{st['left']} left; open {srv.url}  (Ctrl-C to stop)", flush=True)
    if not args.no_browser:
        try:
            import webbrowser

            webbrowser.open(srv.url)
        except Exception:  # noqa: BLE001 - the address is printed
            pass
    try:
        srv.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        srv.server_close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
