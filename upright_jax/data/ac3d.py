"""A small reader for AC3D ``.ac`` files (the format of FlightGear's models).

No maintained AC3D reader is pip-installable (``pip download ac3d`` / ``pyac3d`` find nothing, and
trimesh does not read the format), so this module parses the text format itself.  It reads the
geometry only: the object hierarchy, each object's ``rot`` (3x3, row-major, applied as
``R @ v``) and ``loc`` (translation), its vertices and its polygon surfaces.  Materials, textures
and UVs are ignored; line surfaces (closed and open polylines) are dropped; polygons with more than
three vertices are triangulated as fans.

The coordinates are returned exactly as stored in the file (no axis change).  AC3D is Y-up, and
so are FlightGear's ``.ac`` files (checked on all the AI aircraft, ships and vehicles of the Debian
packages: wheels and keels at y <= 0, fins and masts at +y; X runs along the fuselage, Z along the
wings); ``loaders.load_flightgear`` turns them +Z up.

``rot`` is read row-major and applied as ``R @ v`` (no file in flightgear-data-ai/-models uses it).
"""

from __future__ import annotations

import io
import os
import re
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np
import trimesh

__all__ = ["AC3DError", "AC3DObject", "parse_ac3d", "load_ac3d", "drop_stray_parts"]


class AC3DError(ValueError):
    """The text is not a readable AC3D file."""


@dataclass
class AC3DObject:
    name: str
    kind: str  # world / group / poly / light
    vertices: np.ndarray  # (V, 3) float64, already in world coordinates
    triangles: np.ndarray  # (T, 3) int64 into ``vertices``
    depth: int = 0  # depth in the hierarchy (world = 0)
    hidden: bool = False
    path: tuple = field(default_factory=tuple)  # names of the ancestors, root first


def _unquote(s: str) -> str:
    s = s.strip()
    if len(s) >= 2 and s[0] == '"' and s[-1] == '"':
        return s[1:-1]
    return s


def parse_ac3d(text: str, where: str = "<ac3d>") -> list[AC3DObject]:
    """Parse AC3D text into a flat list of objects with world-space geometry."""
    lines = text.splitlines()
    if not lines or not lines[0].lstrip().startswith("AC3D"):
        raise AC3DError(f"{where}: not an AC3D file (the first line does not start with 'AC3D')")
    n = len(lines)
    objects: list[AC3DObject] = []
    # stack of [world_R, world_t, remaining_kids, depth, names]
    stack: list[list] = []
    cur = None
    i = 1

    def finish(obj_state):
        R_loc, t_loc = obj_state["R"], obj_state["t"]
        pR, pt = obj_state["parent_R"], obj_state["parent_t"]
        wR = pR @ R_loc
        wt = pR @ t_loc + pt
        v = obj_state["verts"]
        if v is not None and len(v):
            v = v @ wR.T + wt
        else:
            v = np.zeros((0, 3))
        tris = obj_state["tris"]
        tri = np.asarray(tris, np.int64).reshape(-1, 3) if tris else np.zeros((0, 3), np.int64)
        if len(tri) and (tri.min() < 0 or tri.max() >= len(v)):
            raise AC3DError(f"{where}: object {obj_state['name']!r} has a surface index out of range")
        objects.append(AC3DObject(obj_state["name"], obj_state["kind"], v, tri, obj_state["depth"],
                                  obj_state["hidden"], obj_state["path"]))
        return wR, wt

    try:
        while i < n:
            line = lines[i].strip()
            i += 1
            if not line:
                continue
            parts = line.split(None, 1)
            key = parts[0]
            rest = parts[1] if len(parts) > 1 else ""
            if key == "OBJECT":
                if cur is not None:
                    raise AC3DError(f"{where}:{i}: OBJECT before the previous object's 'kids' line")
                while stack and stack[-1][2] <= 0:
                    stack.pop()
                if stack:
                    pR, pt, _, pdepth, pnames = stack[-1]
                    stack[-1][2] -= 1
                    depth = pdepth + 1
                else:
                    pR, pt, pdepth, pnames, depth = np.eye(3), np.zeros(3), -1, (), 0
                cur = dict(kind=rest.strip().lower(), name="", R=np.eye(3), t=np.zeros(3), verts=None,
                           tris=[], parent_R=pR, parent_t=pt, depth=depth, hidden=False, path=pnames)
            elif key == "MATERIAL" or cur is None:
                continue
            elif key == "name":
                cur["name"] = _unquote(rest)
            elif key == "data":
                need = int(rest.split()[0])
                got = 0
                while got < need and i < n:  # the data block may span several lines
                    got += len(lines[i]) + 1
                    i += 1
            elif key == "url":
                continue
            elif key == "rot":
                vals = [float(x) for x in rest.split()]
                if len(vals) != 9:
                    raise AC3DError(f"{where}:{i}: 'rot' needs 9 numbers")
                cur["R"] = np.asarray(vals, np.float64).reshape(3, 3)
            elif key == "loc":
                vals = [float(x) for x in rest.split()]
                if len(vals) != 3:
                    raise AC3DError(f"{where}:{i}: 'loc' needs 3 numbers")
                cur["t"] = np.asarray(vals, np.float64)
            elif key == "hidden":
                cur["hidden"] = True
            elif key == "numvert":
                nv = int(rest.split()[0])
                rows = lines[i:i + nv]
                i += nv
                if nv and any(not r.strip() for r in rows):  # blank lines inside the block
                    rows = [r for r in rows if r.strip()]
                    while len(rows) < nv and i < n:
                        if lines[i].strip():
                            rows.append(lines[i])
                        i += 1
                if nv:
                    block = " ".join(rows).split()
                    if len(rows) < nv or len(block) % nv:
                        raise AC3DError(f"{where}:{i}: vertex block of {nv} lines is short or ragged")
                    cur["verts"] = np.asarray(block, np.float64).reshape(nv, -1)[:, :3]
                else:
                    cur["verts"] = np.zeros((0, 3))
            elif key == "numsurf":
                ns = int(rest.split()[0])
                tris = cur["tris"]
                done = 0
                surf_type = 0
                while done < ns and i < n:
                    sl = lines[i].strip()
                    i += 1
                    if not sl:
                        continue
                    sk, _, sv = sl.partition(" ")
                    if sk == "SURF":
                        surf_type = int(sv.strip(), 16) & 0xF
                    elif sk == "mat":
                        continue
                    elif sk == "refs":
                        k = int(sv.split()[0])
                        idx = []
                        while len(idx) < k:  # blank lines occur inside some blocks: skip them
                            rl = lines[i].split(None, 1)
                            i += 1
                            if rl:
                                idx.append(int(rl[0]))
                        done += 1
                        if surf_type == 0 and k >= 3:
                            a = idx[0]
                            for j in range(1, k - 1):
                                tris.extend((a, idx[j], idx[j + 1]))
                    else:
                        raise AC3DError(f"{where}:{i}: unexpected {sk!r} inside a surface block")
                if done < ns:
                    raise AC3DError(f"{where}: file ends inside a surface block")
            elif key == "kids":
                k = int(rest.split()[0])
                wR, wt = finish(cur)
                if k > 0:
                    stack.append([wR, wt, k, cur["depth"], cur["path"] + (cur["name"],)])
                cur = None
            # other keys (texture, texrep, texoff, crease, subdiv, locked, folded, ...) are ignored
    except AC3DError:
        raise
    except (ValueError, IndexError) as e:
        raise AC3DError(f"{where}:{i}: malformed AC3D file ({type(e).__name__}: {e})") from e
    if cur is not None:  # a last object without its 'kids' line: accept it
        finish(cur)
    if not objects:
        raise AC3DError(f"{where}: no objects in the file")
    return objects


def _read_text(source) -> tuple[str, str]:
    if isinstance(source, (str, os.PathLike)):
        with open(source, "rb") as f:
            data = f.read()
        where = os.fspath(source)
    elif isinstance(source, (bytes, bytearray)):
        data, where = bytes(source), "<bytes>"
    elif isinstance(source, io.IOBase) or hasattr(source, "read"):
        data = source.read()
        where = getattr(source, "name", "<stream>")
    else:
        raise TypeError(f"cannot read AC3D from {type(source).__name__}")
    if isinstance(data, bytes):
        data = data.decode("latin-1")
    return data, str(where)


def _drop_giant_flat(lo, hi, ext, ntri, keep, flat, giant):
    for i in np.flatnonzero(keep):
        others = keep.copy()
        others[i] = False
        if not others.any():
            continue
        oext = (hi[others].max(0) - lo[others].min(0)).max()
        if ext[i].min() <= flat * ext[i].max():
            limit = 1.0 if (ntri[i] <= 8 and ext[i].min() <= 1e-3 * ext[i].max()) else giant
            if ext[i].max() > limit * oext:
                keep[i] = False


def _drop_far_clusters(lo, hi, ntri, keep, gap, minor):
    idx = np.flatnonzero(keep)
    if len(idx) < 2:
        return
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    pad = 0.5 * gap * (hi[idx].max(0) - lo[idx].min(0)).max()
    L, H = lo[idx] - pad, hi[idx] + pad
    rows, cols = [], []
    for a in range(len(idx)):  # one row at a time: memory stays O(n)
        b = np.flatnonzero(np.all((L[a] <= H) & (H[a] >= L), axis=1))
        rows.append(np.full(len(b), a))
        cols.append(b)
    adj = csr_matrix((np.ones(sum(len(c) for c in cols)), (np.concatenate(rows), np.concatenate(cols))),
                     shape=(len(idx), len(idx)))
    _, label = connected_components(adj, directed=False)
    comps: dict[int, list[int]] = {}
    for a, lab in enumerate(label):
        comps.setdefault(int(lab), []).append(int(idx[a]))
    if len(comps) > 1:
        total = ntri[idx].sum()
        main = max(comps.values(), key=lambda c: ntri[c].sum())
        for c in comps.values():
            if c is not main and ntri[c].sum() < minor * total:
                keep[c] = False


def drop_stray_parts(objects: Sequence[AC3DObject], flat: float = 0.01, giant: float = 1.5,
                     gap: float = 0.1, minor: float = 0.25) -> list[AC3DObject]:
    """Drop parts that are not the model itself: wakes, water and ground planes, and pieces far
    from the rest (a helper sphere 400 m above a train, floats towed behind a trawler).

    * giant flat parts: thinnest extent below ``flat`` times the largest, and the largest extent
      over ``giant`` times that of all the other parts together (over 1.0 times for a plane of at
      most 8 triangles);
    * far clusters: the parts are grouped by overlap of their bounding boxes, enlarged by
      ``gap / 2`` of the whole model's largest extent on every side; clusters other than the one with
      the most triangles are dropped when they hold under ``minor`` of the triangles.

    Objects without triangles are left out.
    """
    parts = [o for o in objects if len(o.triangles)]
    if len(parts) < 2:
        return parts
    lo = np.array([o.vertices.min(0) for o in parts])
    hi = np.array([o.vertices.max(0) for o in parts])
    ext = hi - lo
    ntri = np.array([len(o.triangles) for o in parts])
    keep = np.ones(len(parts), bool)
    for _ in range(2):  # twice: a far part can hide a giant plane, and a giant plane a far part
        _drop_giant_flat(lo, hi, ext, ntri, keep, flat, giant)
        _drop_far_clusters(lo, hi, ntri, keep, gap, minor)
    return [o for o, k in zip(parts, keep) if k]


def load_ac3d(source, exclude: Sequence[str] = ("shadow",), include_hidden: bool = True,
              drop_stray: bool = False) -> trimesh.Trimesh:
    """Read an ``.ac`` file (path, bytes or stream) into one triangle mesh.

    ``exclude``: case-insensitive regular expressions; objects whose name (or an ancestor's name)
    matches one are dropped, together with their kids.  By default shadow objects (flat polygons
    that FlightGear draws under a model) are left out.  ``drop_stray``: also drop giant flat planes
    and far-away parts (``drop_stray_parts``).
    """
    text, where = _read_text(source)
    objects = parse_ac3d(text, where)
    pats = [re.compile(p, re.IGNORECASE) for p in exclude]
    kept = []
    for o in objects:
        if not len(o.triangles):
            continue
        if not include_hidden and o.hidden:
            continue
        if pats and any(p.search(nm) for nm in (o.name,) + tuple(o.path) for p in pats):
            continue
        kept.append(o)
    if drop_stray:
        kept = drop_stray_parts(kept)
    if not kept:
        raise AC3DError(f"{where}: no polygon surfaces")
    verts, faces, off = [], [], 0
    for o in kept:
        verts.append(o.vertices)
        faces.append(o.triangles + off)
        off += len(o.vertices)
    return trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)


def object_names(objects: Iterable[AC3DObject]) -> list[str]:
    return [o.name for o in objects]
