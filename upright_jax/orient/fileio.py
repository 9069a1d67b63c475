"""Reading and writing the orient tool's file formats, with a rigid transform baked in.

Every reader returns a ``Document``: the file's points in its own frame (``vertices``, and
``faces`` for meshes) for the model, and a ``write(path, T)`` that writes the same file with the
4×4 rigid transform ``T`` applied (``T`` a list with one transform per part under ``--split``).

What is kept, per format:

* **OBJ** is rewritten in place: only the numbers of the ``v`` lines (x, y, z) and of the ``vn``
  lines (rotated) change (those lines are written ``v x y z [extra]``, their indentation and
  spacing normalised; line ends kept); faces, texture coordinates, groups, materials, comments
  and any extra numbers of a ``v`` line (w, vertex colours) are kept as they were.  The ``mtllib`` files
  and the texture maps they name are copied beside the output when it is in another folder.
* **PLY** is rewritten in place: the vertex element's x, y, z and normals (nx, ny, nz) change,
  every other property and element (faces, colours, uv, ...) is kept byte for byte, in the
  file's own encoding (ASCII or binary).  A file whose vertex element is not the first one goes
  through trimesh instead.
* **OFF** (and COFF, NOFF: normals rotated) is rewritten line by line like OBJ.
* **STL**, **GLB/GLTF** go through trimesh (STL in its own encoding, ASCII or binary; glTF
  materials and textures as trimesh keeps them; a scene's node transforms are baked into the
  vertices, so the output's node tree is flat; a ``.gltf`` is written with its buffers embedded).
* **XYZ/TXT** and **NPY** point clouds: columns 0–2 are x, y, z; when there are at least six
  columns and columns 3–5 are unit vectors on every row (normals), they are rotated too; other
  columns are kept (a text table is written back with 9 significant digits, its ``#`` header
  lines and its delimiter; an integer NPY array becomes float64).

Numbers that change are written with 9 significant digits.  A file whose transform is the identity
(already upright) is copied byte for byte (OBJ, PLY, OFF).

Errors are ``InputError`` with a message that does not repeat the path (the caller names it).
"""

from __future__ import annotations

import io
import os
import re
import shutil
from typing import Callable

import numpy as np

from ..data.dataset import atomic_write

MESH_EXTS = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
POINT_EXTS = (".xyz", ".txt", ".npy")
SUPPORTED = MESH_EXTS + POINT_EXTS


class InputError(ValueError):
    """A file that cannot be oriented (unreadable, unknown format, empty, NaN, degenerate)."""


def _fmt(x: np.ndarray) -> list[str]:
    return ["%.9g" % v for v in np.asarray(x, np.float64).ravel()]


def _apply(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    return p @ T[:3, :3].T + T[:3, 3]


def _rot(T: np.ndarray, n: np.ndarray) -> np.ndarray:
    return n @ T[:3, :3].T


def _write_bytes(path: str, data: bytes) -> None:
    def w(tmp):
        with open(tmp, "wb") as f:
            f.write(data)

    atomic_write(path, w)


def _identity(transforms) -> bool:
    return all(np.array_equal(T, np.eye(4)) for T in transforms)


def looks_like_normals(cols: np.ndarray) -> bool:
    """Columns (N, 3) that are unit vectors on every row (within 0.01), or zero."""
    if cols.shape[0] == 0 or not np.isfinite(cols).all():
        return False
    n = np.linalg.norm(cols, axis=1)
    return bool(np.all((np.abs(n - 1.0) < 0.01) | (n == 0)) and np.any(n > 0))


class Document:
    """One input file.  ``vertices`` (N, 3) float64 and ``faces`` (F, 3) or None (points)."""

    fmt = ""
    is_points = False
    vertices: np.ndarray
    faces: np.ndarray | None = None

    def parts(self):
        """``[(name, vertex_indices, face_indices)]``: the objects a scene holds (``--split``)."""
        return [("", np.arange(len(self.vertices)), None if self.faces is None else np.arange(len(self.faces)))]

    def write(self, path: str, transforms: list, protect: Callable[[str], bool] = lambda p: False) -> list[str]:
        """Write the file with ``transforms[k]`` applied to part k; returns the paths written.
        ``protect(path)`` is True for paths that must not be written (inputs)."""
        raise NotImplementedError


# ----------------------------------------------------------------------------- OBJ

_MAP_KEYS = (b"map_ka", b"map_kd", b"map_ks", b"map_ns", b"map_d", b"map_bump", b"bump", b"disp", b"decal",
             b"refl", b"norm", b"map_pr", b"map_pm", b"map_ps", b"map_ke", b"map_rma", b"map_orm")


_LINE = rb"^[ \t]*%s[ \t]+[^\r\n]*"
_V_RE = re.compile(_LINE % rb"v", re.M)
_VN_RE = re.compile(_LINE % rb"vn", re.M)
_F_RE = re.compile(_LINE % rb"f", re.M)
_OBJ_RE = re.compile(rb"^[ \t]*(o|g)[ \t]+([^\r\n]*)", re.M)
_SLASH = re.compile(rb"/\S*")
_LEAD_KEY = re.compile(rb"\n[ \t]+(?:vn?|f)[ \t]")  # an indented keyword (after a line end)
_LEAD_KEY0 = re.compile(rb"[ \t]+(?:vn?|f)[ \t]")  # ... on the first line


class _Lines:
    """The lines of one keyword (``v``, ``vn`` or ``f``) of an OBJ buffer: each line's span
    ``[start, end)`` (from the keyword, or the indentation before it, to the line end, without the
    ``\\r\\n``) and the runs of consecutive such lines, which are parsed and rewritten as blocks."""

    def __init__(self, data: bytes, key: bytes, starts: np.ndarray, ends: np.ndarray):
        self.data, self.key = data, key
        self.starts, self.ends = np.asarray(starts, np.int64), np.asarray(ends, np.int64)
        n = len(self.starts)
        if n:
            gap = self.starts[1:] - self.ends[:-1]
            nxt = np.frombuffer(data, np.uint8)[np.minimum(self.ends[:-1], len(data) - 1)]
            joined = (gap == 1) | ((gap == 2) & (nxt == 13))
            brk = np.flatnonzero(~joined)
            self.runs = list(zip(np.r_[0, brk + 1].tolist(), np.r_[brk, n - 1].tolist()))
        else:
            self.runs = []

    def __len__(self):
        return len(self.starts)

    def tokens(self, strip_slash: bool = False):
        """``(tokens (T,) bytes array, line start index into tokens (n,), tokens per line (n,))``,
        the keyword tokens left out."""
        d = self.data
        text = b"\n".join(d[self.starts[a]:self.ends[b]] for a, b in self.runs)
        if strip_slash:
            text = _SLASH.sub(b"", text)
        arr = np.array(text.split())
        mark = arr == self.key
        pos = np.flatnonzero(mark)
        if len(pos) != len(self):
            raise InputError(f"cannot split the '{self.key.decode()}' lines into tokens")
        counts = np.diff(np.r_[pos, len(arr)]) - 1
        first = pos - np.arange(len(pos))  # index of each line's first token once the keywords are gone
        return arr[~mark], first, counts

    def values(self, dtype, strip_slash: bool = False):
        """The fast path of ``tokens``: ``(numbers (T,), first (n,), counts (n,))`` parsed by
        ``np.fromstring``, the tokens of each line counted with NumPy.  Raises ``ValueError`` when a
        token is not a number (the caller then takes ``tokens``)."""
        import warnings

        text = b"\n".join(self.data[self.starts[a]:self.ends[b]] for a, b in self.runs)
        if strip_slash:
            text = _SLASH.sub(b"", text)
        buf = np.frombuffer(text, np.uint8)
        sep = (buf == 32) | (buf == 9) | (buf == 10) | (buf == 13)
        start = ~sep
        start[1:] &= sep[:-1]
        line = np.cumsum(buf == 10)
        counts = np.bincount(line[start], minlength=len(self)) - 1  # less the keyword
        if len(counts) != len(self) or (counts < 0).any():
            raise ValueError("unexpected line structure")
        body = text.replace(self.key, b" " * len(self.key))  # numbers hold no 'v', 'vn' or 'f'
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            vals = np.fromstring(body, dtype=dtype, sep=" ")
        if vals.size != counts.sum():
            raise ValueError("not every token is a number")
        return vals, np.r_[0, np.cumsum(counts)[:-1]].astype(np.int64), counts

    def contents(self):
        """Each line's text after the keyword (slow path: ``--split`` and irregular lines)."""
        d = self.data
        return [d[a:e].lstrip().split(None, 1)[1] if len(d[a:e].split()) > 1 else b""
                for a, e in zip(self.starts.tolist(), self.ends.tolist())]


def _scan_obj(data: bytes):
    """``_Lines`` of the v, vn and f lines.  Lines are classified by their first bytes with NumPy;
    a file with indented keywords goes through regular expressions."""
    if _LEAD_KEY.search(data) or _LEAD_KEY0.match(data):
        out = []
        for key, rx in ((b"v", _V_RE), (b"vn", _VN_RE), (b"f", _F_RE)):
            sp = np.array([m.span() for m in rx.finditer(data)], np.int64).reshape(-1, 2)
            out.append(_Lines(data, key, sp[:, 0], sp[:, 1]))
        return out
    b = np.frombuffer(data, np.uint8)
    nl = np.flatnonzero(b == 10)
    starts = np.r_[0, nl + 1]
    ends = np.r_[nl, len(b)]
    keep = starts < len(b)
    starts, ends = starts[keep], ends[keep]
    pad = np.r_[b, np.zeros(3, np.uint8)]
    c0, c1, c2 = pad[starts], pad[starts + 1], pad[starts + 2]
    ws1, ws2 = (c1 == 32) | (c1 == 9), (c2 == 32) | (c2 == 9)
    ends = ends - (pad[np.maximum(ends - 1, 0)] == 13)
    out = []
    for key, m in ((b"v", (c0 == 118) & ws1), (b"vn", (c0 == 118) & (c1 == 110) & ws2), (b"f", (c0 == 102) & ws1)):
        out.append(_Lines(data, key, starts[m], ends[m]))
    return out


class ObjDocument(Document):
    """An OBJ file, parsed and rewritten in blocks of consecutive lines with NumPy: only the
    numbers of its ``v`` and ``vn`` lines change."""

    fmt = "obj"

    def __init__(self, path: str, data: bytes):
        self.path, self.data = path, data
        if b"\x00" in data[:4096]:
            raise InputError("not a text OBJ file (binary data)")
        if re.search(rb"\\\r?\n", data):
            raise InputError("OBJ line continuations ('\\') are not supported")
        self.v, self.vn, self.f = _scan_obj(data)
        self.vertices, self.v_rest = self._numbers(self.v)
        self.normals, self.vn_rest = self._numbers(self.vn)
        self._faces = self._face_line = None
        self._split = None

    @staticmethod
    def _numbers(lines: _Lines):
        """(N, 3) float64 and, where some line holds more than 3 numbers, each line's extra tokens."""
        what = lines.key.decode()
        if not len(lines):
            return np.zeros((0, 3)), None
        try:
            vals, first, counts = lines.values(np.float64)
            if (counts == 3).all():
                return vals.reshape(-1, 3), None
        except (ValueError, DeprecationWarning):
            pass
        tok, first, counts = lines.tokens()
        if (counts < 3).any():
            raise InputError(f"a '{what}' line with fewer than 3 numbers")
        try:
            if (counts == 3).all():
                return tok.astype(np.float64).reshape(-1, 3), None
            idx = first[:, None] + np.arange(3)
            rest = [tok[a + 3: a + c].tolist() for a, c in zip(first.tolist(), counts.tolist())]
            return tok[idx].astype(np.float64), rest
        except ValueError as e:
            raise InputError(f"bad number in a '{what}' line ({e})") from None

    @property
    def faces(self):
        if self._faces is None and len(self.f):
            self._faces, self._face_line = self._parse_faces()
        return self._faces

    def _parse_faces(self):
        nv = len(self.vertices)
        try:  # the vertex index of each corner
            tok, start, counts = self.f.values(np.int64, strip_slash=True)
        except (ValueError, DeprecationWarning):
            try:
                tok, start, counts = self.f.tokens(strip_slash=True)
                tok = tok.astype(np.int64)
            except ValueError as e:
                raise InputError(f"bad vertex index in an 'f' line ({e})") from None
        # negative indices count back from the v lines seen so far
        seen = np.searchsorted(self.v.starts, self.f.starts)
        idx = np.where(tok < 0, np.repeat(seen, counts) + tok, tok - 1)
        tl, fl = [], []
        for k in range(1, int(counts.max(initial=0)) - 1):  # fan triangulation of polygons
            m = counts >= k + 2
            tl.append(np.stack([idx[start[m]], idx[start[m] + k], idx[start[m] + k + 1]], 1))
            fl.append(np.flatnonzero(m))
        if not tl:
            return None, None
        tris, face_line = np.concatenate(tl), np.concatenate(fl)
        if tris.min() < 0 or tris.max() >= nv:
            raise InputError(f"face index out of range of {nv} vertices")
        return tris, face_line

    def _objects(self):
        """(names, object of each f line): by ``o`` lines, else by ``g`` lines."""
        ms = list(_OBJ_RE.finditer(self.data))
        key = b"o" if any(m.group(1) == b"o" for m in ms) else b"g"
        ms = [m for m in ms if m.group(1) == key]
        names = [m.group(2).strip().decode("utf-8", "replace") or f"object{i}" for i, m in enumerate(ms)]
        pos = np.searchsorted(np.asarray([m.start() for m in ms], np.int64), self.f.starts)
        if (pos == 0).any():  # faces before the first object line
            names = ["default"] + names
        else:
            pos = pos - 1
        return names, pos

    def parts(self):
        if self.faces is None:
            return super().parts()
        names, of_line = self._objects()
        face_obj = of_line[self._face_line]
        corner_obj = np.repeat(face_obj, 3)
        vert_obj = np.full(len(self.vertices), -1, np.int64)
        first = np.unique(self.faces.ravel(), return_index=True)  # a vertex goes with the first face using it
        vert_obj[first[0]] = corner_obj[first[1]]
        self._split = (face_obj, vert_obj, of_line)
        out, self._part_ids = [], []
        for k, nm in enumerate(names):
            f = np.flatnonzero(face_obj == k)
            if len(f):
                out.append((nm, np.flatnonzero(vert_obj == k), f))
                self._part_ids.append(k)
        return out

    def _vn_objects(self):
        """Object of each normal: the first face corner that uses it (``--split``)."""
        of_line = self._split[2]
        vn_obj = np.full(len(self.normals), -1, np.int64)
        seen = np.searchsorted(self.vn.starts, self.f.starts).tolist()
        for li, (c, s) in enumerate(zip(self.f.contents(), seen)):
            for tok in c.split():
                p = tok.split(b"/")
                if len(p) == 3 and p[2]:
                    j = int(p[2])
                    j = s + j if j < 0 else j - 1
                    if 0 <= j < len(vn_obj) and vn_obj[j] < 0:
                        vn_obj[j] = of_line[li]
        return vn_obj

    def write(self, path, transforms, protect=lambda p: False):
        if _identity(transforms):  # already upright: the file as it is
            written = self._copy_materials(path, protect)
            _write_bytes(path, self.data)
            return written + [path]
        if len(transforms) == 1:
            V = _apply(transforms[0], self.vertices)
            N = _rot(transforms[0], self.normals)
        else:  # --split: each vertex and normal moves with the object that uses it first
            vert_obj = self._split[1]
            vn_obj = self._vn_objects()
            V, N = self.vertices.copy(), self.normals.copy()
            for pid, T in zip(self._part_ids, transforms):
                V[vert_obj == pid] = _apply(T, self.vertices[vert_obj == pid])
                N[vn_obj == pid] = _rot(T, self.normals[vn_obj == pid])
        blocks = _blocks(self.v, V, self.v_rest) + _blocks(self.vn, N, self.vn_rest)
        blocks.sort(key=lambda x: x[0])
        pieces, pos, d = [], 0, self.data
        for s, e, text in blocks:
            pieces += [d[pos:s], text]
            pos = e
        pieces.append(d[pos:])
        written = self._copy_materials(path, protect)
        _write_bytes(path, b"".join(pieces))
        return written + [path]

    def _copy_materials(self, path, protect):
        src_dir = os.path.dirname(os.path.abspath(self.path))
        dst_dir = os.path.dirname(os.path.abspath(path))
        # (a case-insensitive pattern over the whole file is slow: only files that name a library run it)
        libs = re.findall(rb"(?im)^[ \t]*mtllib[ \t]+([^\r\n]*)", self.data) if b"mtllib" in self.data.lower() else []
        if not libs or os.path.realpath(src_dir) == os.path.realpath(dst_dir):
            return []
        written = []
        for lib in libs:
            nm = lib.strip().decode("utf-8", "replace")
            cands = [nm] if os.path.exists(os.path.join(src_dir, nm)) else nm.split()
            for m in cands:
                src = os.path.join(src_dir, m)
                if not os.path.isfile(src):
                    continue
                written += _copy_rel(src_dir, dst_dir, m, protect)
                with open(src, "rb") as f:
                    mtl = f.read()
                for mln in mtl.split(b"\n"):
                    t = mln.strip().split()
                    if t and t[0].lower() in _MAP_KEYS and len(t) > 1:
                        tex = t[-1].decode("utf-8", "replace").replace("\\", "/")
                        rel = os.path.normpath(os.path.join(os.path.dirname(m), tex))
                        if os.path.isfile(os.path.join(src_dir, rel)):
                            written += _copy_rel(src_dir, dst_dir, rel, protect)
        return written


def _blocks(lines: _Lines, a: np.ndarray, rest) -> list:
    """``[(start, end, new text)]``: each run of ``lines`` rewritten with the rows of ``a``
    (9 significant digits), each line keeping its extra tokens and the run its line ends."""
    out = []
    key = lines.key
    flat = np.asarray(a, np.float64).ravel().tolist()
    for i0, i1 in lines.runs:
        s, e = int(lines.starts[i0]), int(lines.ends[i1])
        eol = b"\r\n" if b"\r" in lines.data[s:e] else b"\n"
        n = i1 - i0 + 1
        if rest is None:
            text = ((key + b" %.9g %.9g %.9g" + eol) * n) % tuple(flat[3 * i0: 3 * i1 + 3])
            text = text[: -len(eol)]
        else:
            rows = [(key + b" %.9g %.9g %.9g") % tuple(flat[3 * i: 3 * i + 3]) + (b" " + b" ".join(r) if r else b"")
                    for i, r in zip(range(i0, i1 + 1), rest[i0: i1 + 1])]
            text = eol.join(rows)
        out.append((s, e, text))
    return out


def _copy_rel(src_dir, dst_dir, rel, protect) -> list[str]:
    """Copy ``src_dir/rel`` to ``dst_dir/rel`` (atomically) unless it is there already, the same."""
    if os.path.isabs(rel) or rel.startswith(".."):
        return []  # a file outside the input's folder: the output refers to it as it is
    src, dst = os.path.join(src_dir, rel), os.path.join(dst_dir, rel)
    if os.path.exists(dst):
        if protect(dst) or os.path.samefile(src, dst):
            return []
        if os.path.getsize(dst) == os.path.getsize(src):
            with open(src, "rb") as a, open(dst, "rb") as b:
                if a.read() == b.read():
                    return []
    atomic_write(dst, lambda tmp: shutil.copyfile(src, tmp))
    return [dst]


# ----------------------------------------------------------------------------- PLY

_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}
_NORMAL_NAMES = (("nx", "ny", "nz"), ("normal_x", "normal_y", "normal_z"))


class PlyDocument(Document):
    fmt = "ply"

    def __init__(self, path: str, data: bytes):
        self.path, self.data = path, data
        m = re.search(rb"end_header\r?\n", data[:65536])
        if not data.startswith(b"ply") or m is None:
            raise InputError("not a PLY file (no 'ply' ... 'end_header' header)")
        self.body_start = m.end()
        header = data[: self.body_start].decode("latin-1").splitlines()
        self.encoding = None
        self.elements = []  # [name, count, [(prop, type) or (prop, ('list', ct, it))]]
        for ln in header:
            t = ln.split()
            if not t:
                continue
            if t[0] == "format":
                self.encoding = t[1]
            elif t[0] == "element":
                self.elements.append([t[1], int(t[2]), []])
            elif t[0] == "property" and self.elements:
                if t[1] == "list":
                    self.elements[-1][2].append((t[4], ("list", t[2], t[3])))
                else:
                    self.elements[-1][2].append((t[2], t[1]))
        if self.encoding not in ("ascii", "binary_little_endian", "binary_big_endian"):
            raise InputError(f"unknown PLY format {self.encoding!r}")
        names = [e[0] for e in self.elements]
        if "vertex" not in names:
            raise InputError("PLY file without a vertex element")
        import trimesh

        try:
            obj = trimesh.load(io.BytesIO(data), file_type="ply", process=False)
        except Exception as e:  # noqa: BLE001
            raise InputError(f"cannot read PLY ({type(e).__name__}: {e})") from None
        self.vertices = np.asarray(obj.vertices, np.float64).reshape(-1, 3)
        faces = getattr(obj, "faces", None)
        self.faces = None if faces is None or len(faces) == 0 else np.asarray(faces, np.int64)
        self.is_points = self.faces is None
        self.trimesh_obj = obj
        vprops = dict(self.elements[names.index("vertex")][2])
        self.in_place = names[0] == "vertex" and all(not isinstance(t, tuple) for t in vprops.values()) \
            and all(t in _PLY_TYPES for t in vprops.values()) and {"x", "y", "z"} <= set(vprops)
        self.normal_names = next((n for n in _NORMAL_NAMES if set(n) <= set(vprops)), None)

    def write(self, path, transforms, protect=lambda p: False):
        T = transforms[0]
        if _identity(transforms):
            _write_bytes(path, self.data)
            return [path]
        if not self.in_place:
            return self._write_trimesh(path, T)
        nv = self.elements[0][1]
        props = self.elements[0][2]
        body = self.data[self.body_start:]
        if self.encoding == "ascii":
            text = body.split(b"\n")
            # the first nv non-empty lines are the vertices
            idx = [i for i, ln in enumerate(text) if ln.strip()][:nv]
            rows = [text[i].split() for i in idx]
            if len(rows) != nv or any(len(r) != len(props) for r in rows):
                return self._write_trimesh(path, T)
            cols = [p for p, _ in props]
            groups = [(("x", "y", "z"), lambda q: _apply(T, q))]
            if self.normal_names:
                groups.append((self.normal_names, lambda q: _rot(T, q)))
            for names, fn in groups:
                j = [cols.index(c) for c in names]
                try:
                    q = np.array([[float(r[k]) for k in j] for r in rows], np.float64).reshape(-1, 3)
                except ValueError as e:
                    raise InputError(f"bad number in the PLY vertex list ({e})") from None
                txt = _fmt(fn(q))
                for ri, r in enumerate(rows):
                    for c, k in enumerate(j):
                        r[k] = txt[3 * ri + c].encode()
            for r, i in zip(rows, idx):
                cr = b"\r" if text[i].endswith(b"\r") else b""
                text[i] = b" ".join(r) + cr
            out = self.data[: self.body_start] + b"\n".join(text)
        else:
            end = "<" if self.encoding == "binary_little_endian" else ">"
            dt = np.dtype([(p, end + _PLY_TYPES[t]) for p, t in props])
            if len(body) < nv * dt.itemsize:
                raise InputError("PLY file is truncated (fewer vertex bytes than the header says)")
            v = np.frombuffer(body[: nv * dt.itemsize], dt).copy()
            self._transform_struct(v, T)
            out = self.data[: self.body_start] + v.tobytes() + body[nv * dt.itemsize:]
        _write_bytes(path, out)
        return [path]

    def _transform_struct(self, v, T):
        xyz = np.stack([v["x"], v["y"], v["z"]], 1).astype(np.float64)
        p = _apply(T, xyz)
        for k, c in enumerate("xyz"):
            v[c] = p[:, k].astype(v.dtype[c])
        if self.normal_names:
            n = np.stack([v[c] for c in self.normal_names], 1).astype(np.float64)
            n = _rot(T, n)
            for k, c in enumerate(self.normal_names):
                v[c] = n[:, k].astype(v.dtype[c])

    def _write_trimesh(self, path, T):
        obj = self.trimesh_obj.copy()
        obj.apply_transform(T)
        enc = "ascii" if self.encoding == "ascii" else "binary"
        data = obj.export(file_type="ply", encoding=enc)
        _write_bytes(path, data)
        return [path]


# ----------------------------------------------------------------------------- OFF


class OffDocument(Document):
    fmt = "off"

    def __init__(self, path: str, data: bytes):
        self.path = path
        lines = data.split(b"\n")
        self.lines = lines
        # significant lines: not empty, not a comment
        sig = [i for i, ln in enumerate(lines) if ln.strip() and not ln.lstrip().startswith(b"#")]
        if not sig:
            raise InputError("empty OFF file")
        head = lines[sig[0]].split(b"#")[0].strip()
        m = re.match(rb"^(ST)?(C)?(N)?(4)?(n)?OFF(.*)$", head)
        if m is None:
            raise InputError("not an OFF file (no OFF header)")
        if m.group(4) or m.group(5):
            raise InputError("4D / nD OFF files are not supported")
        self.has_normals = bool(m.group(3))
        rest = m.group(6).split()
        k = 1
        if len(rest) >= 2:  # counts on the header line (ModelNet's 'OFF490 518 0')
            counts = rest
        else:
            if len(sig) < 2:
                raise InputError("OFF file without the counts line")
            counts = lines[sig[1]].split(b"#")[0].split()
            k = 2
        try:
            nv, nf = int(counts[0]), int(counts[1])
        except (ValueError, IndexError):
            raise InputError("bad OFF counts line") from None
        if len(sig) < k + nv + nf:
            raise InputError(f"OFF file is truncated ({len(sig) - k} data lines, header says {nv} + {nf})")
        self.v_idx = sig[k: k + nv]
        rows = [lines[i].split(b"#")[0].split() for i in self.v_idx]
        need = 6 if self.has_normals else 3
        try:
            a = np.array([[float(x) for x in r[:need]] for r in rows], np.float64).reshape(-1, need)
        except ValueError as e:
            raise InputError(f"bad number in an OFF vertex line ({e})") from None
        if any(len(r) < need for r in rows):
            raise InputError("an OFF vertex line with too few numbers")
        self.vertices = a[:, :3]
        self.normals = a[:, 3:6] if self.has_normals else None
        self.v_rest = [r[need:] for r in rows]
        tris = []
        try:
            for i in sig[k + nv: k + nv + nf]:
                t = lines[i].split(b"#")[0].split()
                n = int(t[0])
                p = [int(x) for x in t[1: 1 + n]]
                if len(p) < n:
                    raise InputError("an OFF face line with too few indices")
                for j in range(1, n - 1):
                    tris.append((p[0], p[j], p[j + 1]))
        except ValueError as e:
            raise InputError(f"bad OFF face line ({e})") from None
        self.faces = np.asarray(tris, np.int64).reshape(-1, 3) if tris else None
        self.is_points = self.faces is None
        if self.faces is not None and (self.faces.min() < 0 or self.faces.max() >= nv):
            raise InputError(f"face index out of range of {nv} vertices")

    def write(self, path, transforms, protect=lambda p: False):
        T = transforms[0]
        if _identity(transforms):
            _write_bytes(path, b"\n".join(self.lines))
            return [path]
        lines = list(self.lines)
        V = _fmt(_apply(T, self.vertices))
        N = _fmt(_rot(T, self.normals)) if self.has_normals else None
        for j, i in enumerate(self.v_idx):
            cr = b"\r" if lines[i].endswith(b"\r") else b""
            parts = V[3 * j: 3 * j + 3] + (N[3 * j: 3 * j + 3] if N else [])
            extra = [x.decode("latin-1") for x in self.v_rest[j]]
            lines[i] = " ".join(parts + extra).encode() + cr
        _write_bytes(path, b"\n".join(lines))
        return [path]


# ----------------------------------------------------------------------------- trimesh formats


class TrimeshDocument(Document):
    """STL, GLB and GLTF, through trimesh; scenes are flattened with their transforms."""

    def __init__(self, path: str, data: bytes, fmt: str):
        import trimesh

        self.path, self.fmt = path, fmt
        self.ascii_stl = fmt == "stl" and data[:5].lower() == b"solid" and b"facet" in data[:4096]
        try:
            if fmt == "gltf":
                obj = trimesh.load(path, process=False, force="scene")  # buffers beside the file
            else:
                obj = trimesh.load(io.BytesIO(data), file_type=fmt, process=False, force="scene")
        except Exception as e:  # noqa: BLE001 - any parser failure is a bad file
            raise InputError(f"cannot read {fmt.upper()} ({type(e).__name__}: {e})") from None
        self.geoms = []  # (name, geometry in the file's frame)
        for g in obj.dump(concatenate=False):
            if hasattr(g, "vertices") and len(g.vertices):
                self.geoms.append((str(g.metadata.get("name") or f"geometry{len(self.geoms)}"), g))
        if not self.geoms:
            raise InputError(f"no geometry found (not a valid {fmt.upper()} file?)")
        self.scene = obj
        vs, fs, self._ranges, off = [], [], [], 0
        foff = 0
        for _, g in self.geoms:
            v = np.asarray(g.vertices, np.float64)
            f = np.asarray(getattr(g, "faces", np.zeros((0, 3), np.int64)), np.int64).reshape(-1, 3)
            vs.append(v)
            fs.append(f + off)
            self._ranges.append((np.arange(off, off + len(v)), np.arange(foff, foff + len(f))))
            off += len(v)
            foff += len(f)
        self.vertices = np.concatenate(vs) if vs else np.zeros((0, 3))
        faces = np.concatenate(fs) if fs else np.zeros((0, 3), np.int64)
        self.faces = faces if len(faces) else None
        self.is_points = self.faces is None

    def parts(self):
        return [(nm, v, f) for (nm, _), (v, f) in zip(self.geoms, self._ranges)]

    def write(self, path, transforms, protect=lambda p: False):
        import trimesh

        geoms = []
        for k, (nm, g) in enumerate(self.geoms):
            g = g.copy()
            g.apply_transform(transforms[k] if len(transforms) > 1 else transforms[0])
            geoms.append((nm, g))
        if self.fmt == "stl":
            meshes = [g for _, g in geoms if isinstance(g, trimesh.Trimesh)]
            m = meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)
            data = m.export(file_type="stl_ascii" if self.ascii_stl else "stl")
        else:
            scene = trimesh.Scene()
            for nm, g in geoms:
                scene.add_geometry(g, geom_name=nm, node_name=nm)
            if self.fmt == "glb":
                data = scene.export(file_type="glb")
            else:
                files = trimesh.exchange.gltf.export_gltf(scene, embed_buffers=True)
                data = files.get("model.gltf") or next(iter(files.values()))
        _write_bytes(path, data if isinstance(data, bytes) else data.encode())
        return [path]


# ----------------------------------------------------------------------------- point arrays


class ArrayDocument(Document):
    """XYZ/TXT text tables and NPY arrays of shape (N, >= 3)."""

    is_points = True

    def __init__(self, path: str, data: bytes, fmt: str):
        self.path, self.fmt = path, fmt
        if fmt == "npy":
            try:
                a = np.load(io.BytesIO(data), allow_pickle=False)
            except Exception as e:  # noqa: BLE001
                raise InputError(f"cannot read NPY ({type(e).__name__}: {e})") from None
            if a.dtype.names or not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
                raise InputError(f"NPY array of dtype {a.dtype} is not a numeric (N, 3) array")
            self.header = []
            self.delimiter = None
        else:
            text = data.decode("utf-8", "replace")
            rows = text.splitlines()
            self.header = [r for r in rows[:50] if r.lstrip().startswith(("#", "//"))]
            body = [r for r in rows if r.strip() and not r.lstrip().startswith(("#", "//"))]
            if not body:
                raise InputError("no points (no data rows)")
            self.delimiter = "," if "," in body[0] else (";" if ";" in body[0] else None)
            joined = "\n".join(body)
            if self.delimiter:
                joined = joined.replace(self.delimiter, " ")
            ncol = len(joined[: joined.find("\n") if "\n" in joined else None].split())
            try:
                tok = np.array(joined.split(), np.float64)
            except ValueError as e:
                raise InputError(f"cannot read a numeric table ({e})") from None
            if ncol == 0 or tok.size != ncol * len(body):
                raise InputError(f"cannot read a numeric table (rows have different numbers of columns; "
                                 f"the first has {ncol})")
            a = tok.reshape(len(body), ncol)
        if a.ndim != 2 or a.shape[1] < 3:
            raise InputError(f"expected an array of shape (N, 3) or (N, >= 3), got {a.shape}")
        self.array = a
        self.vertices = np.asarray(a[:, :3], np.float64)
        self.has_normals = a.shape[1] >= 6 and looks_like_normals(np.asarray(a[:, 3:6], np.float64))

    def write(self, path, transforms, protect=lambda p: False):
        T = transforms[0]
        floating = np.issubdtype(self.array.dtype, np.floating)
        a = np.array(self.array, dtype=self.array.dtype if floating else np.float64)
        a[:, :3] = _apply(T, np.asarray(a[:, :3], np.float64))
        if self.has_normals:
            a[:, 3:6] = _rot(T, np.asarray(a[:, 3:6], np.float64))
        if self.fmt == "npy":
            def w(tmp):
                with open(tmp, "wb") as f:
                    np.save(f, a)
        else:
            d = self.delimiter or " "

            def w(tmp):
                with open(tmp, "w") as f:
                    for h in self.header:
                        f.write(h + "\n")
                    np.savetxt(f, a, fmt="%.9g", delimiter=d)
        atomic_write(path, w)
        return [path]


def read_document(path: str) -> Document:
    """Read one supported file.  Raises ``InputError`` for an unknown format, an empty or
    unreadable file."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in SUPPORTED:
        raise InputError(f"unknown format {ext or '(no extension)'!r}; supported: {', '.join(SUPPORTED)}")
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise InputError(f"cannot read ({e.strerror or e})") from None
    if len(data) == 0:
        raise InputError("empty file (0 bytes)")
    fmt = ext[1:]
    try:
        if fmt == "obj":
            return ObjDocument(path, data)
        if fmt == "ply":
            return PlyDocument(path, data)
        if fmt == "off":
            return OffDocument(path, data)
        if fmt in ("stl", "glb", "gltf"):
            return TrimeshDocument(path, data, fmt)
        return ArrayDocument(path, data, fmt)
    except InputError:
        raise
    except Exception as e:  # noqa: BLE001 - any other parser failure is a bad file
        raise InputError(f"cannot read {fmt.upper()} ({type(e).__name__}: {e})") from None
