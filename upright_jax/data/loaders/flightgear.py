"""FlightGear's vehicle models (AC3D ``.ac`` files, read by ``ac3d``): which files are
vehicles, their categories and split groups, and the loader (+Y up, turned +Z up)."""

from __future__ import annotations

import glob
import os
import re
from typing import Sequence

from ..ac3d import load_ac3d
from ..dataset import DatasetError, ShapeDataset
from .meshes import MeshSource, build_dataset, search_roots, up_rotation

# ----------------------------------------------------------------------------- FlightGear

FG_ENV = "FG_ROOT"
FG_DEFAULT = "/usr/share/games/flightgear"
FG_HELP = ("apt-get download flightgear-data-models flightgear-data-ai && "
           "dpkg -x flightgear-data-models_*.deb DIR && dpkg -x flightgear-data-ai_*.deb DIR, then pass "
           "--root DIR (or set " + FG_ENV + "=DIR/usr/share/games/flightgear)")
# helper files (lights, discs, tanks, cones, ...) that are not a vehicle model
_FG_HELPER = re.compile(
    r"light(?!ning)|flash|flare|beacon|strobe|cone|shadow|wake|sillage|propeller|propdisc|propblur|^tank$|"
    r"droptank|^wheels?$|exhaust|banner|^ssme$|omspods|^nav|toggle|refuel|probe|parks-and-objects|rembrandt|"
    r"ensign|^foxtrot$|^golf$|pilot|towrope|cursor|^bomb-500lbs|^aim|^rp-3|crater|puff",
    re.IGNORECASE)
# objects inside a model that are not the vehicle
FG_EXCLUDE_OBJECTS = (r"shadow", r"wake", r"sillage", r"^flash", r"light[-_ ]?cone", r"halo")


def _fg_dirs(roots: Sequence[str]):
    """(ai_aircraft_dir or None, models_dir or None) pairs found under the roots."""
    found = []
    for r in roots:
        for base in (r, os.path.join(r, "usr", "share", "games", "flightgear")):
            ai, models = os.path.join(base, "AI", "Aircraft"), os.path.join(base, "Models")
            a = ai if os.path.isdir(ai) else None
            m = models if os.path.isdir(models) else None
            if a or m:
                found.append((base, a, m))
    return found


def flightgear_roots(root=None) -> list:
    cands = search_roots(root, FG_ENV, [FG_DEFAULT])
    found = _fg_dirs(cands)
    if not found:
        raise DatasetError(f"no FlightGear data (AI/Aircraft or Models) under {', '.join(cands)}. "
                           f"To get it: {FG_HELP}")
    return found


def _fg_rules(models_dir: str):
    """(glob relative to Models/, category) for the vehicle models of flightgear-data-models."""
    return [
        ("Aircraft/H-60.ac", "helicopter"), ("Aircraft/dauphin.ac", "helicopter"),
        ("Aircraft/F-15-lowpoly.ac", "aircraft"),
        ("Maritime/Civilian/**/*.ac", "ship"), ("Maritime/Military/**/*.ac", "ship"),
        ("Maritime/Misc/*[Bb]uoy*.ac", "buoy"),
        ("Geometry/Nimitz/nimitz.ac", "ship"), ("Geometry/Nimitz/truman.ac", "ship"),
        ("Geometry/Nimitz/vinson.ac", "ship"), ("Geometry/SanAntonio/*.ac", "ship"),
        ("Geometry/Ferry/*.ac", "ship"),
        ("Geometry/KC-130/KC-130.ac", "aircraft"), ("Geometry/KC135/KC135.ac", "aircraft"),
        ("Geometry/KA6-D/KA6-D.ac", "aircraft"), ("Geometry/A4-F/a4-f-tanker.ac", "aircraft"),
        ("Transport/*.ac", "ground_vehicle"), ("Military/*.ac", "ground_vehicle"),
        ("Airport/Pushback/*.ac", "ground_vehicle"), ("Airport/Vehicle/*.ac", "ground_vehicle"),
    ]


def _fg_is_helper(path: str, top: str) -> bool:
    rel = os.path.relpath(path, top)
    parts = rel.split(os.sep)
    stem = os.path.splitext(parts[-1])[0]
    if _FG_HELPER.search(stem):
        return True
    return any(re.search(r"^(lights?|refueling|propellers?)$", p, re.IGNORECASE) for p in parts[:-1])


def _fg_group(label: str) -> str:
    """Split group: copies of one vehicle in several places (LPD17 and SanAntonio/LPD17, CG-57 and
    CG57, the three FerryBoat1) share a split."""
    g = re.sub(r"[^a-z0-9]", "", label.lower())
    g = re.sub(r"(lowpoly|highdetail|model|ai)$", "", g) or g
    return "fg:" + g


def load_flightgear(root=None, min_faces: int = 100, min_bytes: int = 2000, **kw) -> ShapeDataset:
    """FlightGear's vehicle models (Debian ``flightgear-data-ai`` and ``flightgear-data-models``).

    ``root``: FlightGear data folders (``FG_ROOT``-like, holding ``AI/Aircraft`` and/or
    ``Models``), or folders into which the packages were unpacked; a list or an ``os.pathsep``-joined
    string.  Default ``$FG_ROOT``, then ``/usr/share/games/flightgear``.

    Selection: every ``.ac`` under ``AI/Aircraft/<type>/`` (category aircraft; balloon for the
    balloons; ship for the ferry kept there), and, under ``Models/``, the helicopters, ships
    (``Maritime/``, the carriers of ``Geometry/``), buoys and ground vehicles (``Transport/``,
    pushback tugs); helper files (lights, cones, tanks, ...), files under ``min_bytes`` and meshes
    under ``min_faces`` faces are left out, and meshes with the same geometry (liveries of one
    airframe) are kept once.  Variants of one ``AI/Aircraft/<type>`` share a split.

    Axes, as checked on all 112 AI aircraft: the ``.ac`` files are +Y up (the wheels at y ~ 0, the
    fin at the top, y the shortest extent), X along the fuselage (the fin at +X, aft) and Z the
    wing span (symmetric about z = 0); ships and vehicles are +Y up too (keel below y = 0).  They
    are turned +Z up.  Shadow, wake and light-cone objects and stray parts are dropped
    (``ac3d.drop_stray_parts``).
    """
    found = flightgear_roots(root)
    R = up_rotation("+y")
    sources, seen_paths = [], set()

    def loader(p):
        def _load():
            m = load_ac3d(p, exclude=FG_EXCLUDE_OBJECTS, drop_stray=True)
            if len(m.faces) < min_faces:
                raise DatasetError(f"only {len(m.faces)} faces (< {min_faces})")
            return m
        return _load

    def add(p, cat, name, group):
        rp = os.path.realpath(p)
        if rp in seen_paths or os.path.getsize(p) < min_bytes:
            return
        seen_paths.add(rp)
        sources.append(MeshSource(name=name, category=cat, path=p, load=loader(p), up_rotation=R, group=group))

    for base, ai, models in found:
        if ai:
            for d in sorted(os.listdir(ai)):
                top = os.path.join(ai, d)
                if not os.path.isdir(top):
                    continue
                cat = "balloon" if d.lower() == "balloon" else ("ship" if d.lower() == "ferry" else "aircraft")
                for p in sorted(glob.glob(os.path.join(top, "**", "*.ac"), recursive=True)):
                    if _fg_is_helper(p, top):
                        continue
                    stem = os.path.splitext(os.path.basename(p))[0]
                    add(p, cat, f"AI/Aircraft/{d}/{stem}", _fg_group(d))
        if models:
            for pat, cat in _fg_rules(models):
                for p in sorted(glob.glob(os.path.join(models, pat), recursive=True)):
                    if _fg_is_helper(p, models):
                        continue
                    rel = os.path.splitext(os.path.relpath(p, models))[0].replace(os.sep, "/")
                    add(p, cat, f"Models/{rel}", _fg_group(os.path.basename(rel)))
    if not sources:
        raise DatasetError(f"no FlightGear vehicle models under {', '.join(b for b, _, _ in found)}")
    kw.setdefault("dedupe", True)
    return build_dataset(sources, "flightgear", **kw)
