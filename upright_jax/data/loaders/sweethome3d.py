"""Sweet Home 3D furniture catalogs (``.sh3f``): the Java ``.properties`` reader, the models as
Sweet Home 3D places them (+Y up), and the loader."""

from __future__ import annotations

import glob
import io
import os
import re
import warnings
import zipfile

import numpy as np
import trimesh

from ..dataset import DatasetError, ShapeDataset
from .meshes import MeshSource, SkippedMeshWarning, build_dataset, load_mesh, search_roots, up_rotation

# ----------------------------------------------------------------------------- Sweet Home 3D

_JAVA_ESC = {"t": "\t", "n": "\n", "r": "\r", "f": "\f"}


def _java_unescape(s: str) -> str:
    out, i = [], 0
    while i < len(s):
        ch = s[i]
        if ch == "\\" and i + 1 < len(s):
            nx = s[i + 1]
            if nx == "u" and i + 6 <= len(s):
                try:
                    out.append(chr(int(s[i + 2:i + 6], 16)))
                    i += 6
                    continue
                except ValueError:
                    pass
            out.append(_JAVA_ESC.get(nx, nx))
            i += 2
            continue
        out.append(ch)
        i += 1
    return "".join(out)


def parse_properties(data: bytes | str) -> dict[str, str]:
    """A Java ``.properties`` file (UTF-8, else ISO-8859-1) as a dict: comments (``#``/``!``),
    line continuations, ``key=value``, ``key: value`` and ``key value``, backslash escapes."""
    if isinstance(data, bytes):
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            text = data.decode("latin-1")
    else:
        text = data
    out: dict[str, str] = {}
    buf = ""
    for raw in text.splitlines():
        line = raw.lstrip()
        if not buf and (not line or line[0] in "#!"):
            continue
        trailing = len(line) - len(line.rstrip("\\"))
        if trailing % 2 == 1:
            buf += line[:-1]
            continue
        line, buf = buf + line, ""
        i, n = 0, len(line)
        while i < n:
            if line[i] == "\\":
                i += 2
                continue
            if line[i] in "=: \t\f":
                break
            i += 1
        key = line[:i]
        j = i
        while j < n and line[j] in " \t\f":
            j += 1
        if j < n and line[j] in "=:":
            j += 1
            while j < n and line[j] in " \t\f":
                j += 1
        out[_java_unescape(key)] = _java_unescape(line[j:])
    return out


def _sh3d_entries(props: dict[str, str]):
    idx = sorted({int(m.group(1)) for k in props if (m := re.match(r"^model#(\d+)$", k))})
    for i in idx:
        g = lambda key, default=None: props.get(f"{key}#{i}", default)  # noqa: E731
        yield dict(index=i, id=g("id", str(i)), name=g("name", ""), category=g("category", "unknown"),
                   model=g("model"), rotation=g("modelRotation"), width=g("width"), depth=g("depth"),
                   height=g("height"))


def _zip_member(zf: zipfile.ZipFile, path: str) -> bytes:
    p = path.lstrip("/")
    if "!" in p:  # a model zipped inside the catalog: a.zip!/b.obj
        outer, inner = p.split("!", 1)
        with zipfile.ZipFile(io.BytesIO(zf.read(outer.lstrip("/")))) as z2:
            return _zip_member(z2, inner)
    return zf.read(p)


def _float(s):
    try:
        return float(s)
    except (TypeError, ValueError):
        return None


def sweethome3d_model(sh3f: str, entry: dict, apply_size: bool = True) -> trimesh.Trimesh:
    """One catalog entry as a +Y-up mesh the way Sweet Home 3D places it: the ``modelRotation``
    (row-major 3x3, applied as ``M @ v``), then the catalog size (width along X, height along Y,
    depth along Z) when ``apply_size``."""
    model = entry["model"]
    if not model:
        raise DatasetError("catalog entry without a model")
    with zipfile.ZipFile(sh3f) as zf:
        try:
            data = _zip_member(zf, model)
        except KeyError as e:
            raise DatasetError(f"model {model} not in the catalog") from e
    ext = os.path.splitext(model.split("!")[-1])[1].lstrip(".").lower() or "obj"
    mesh = load_mesh(data, ext, where=f"{sh3f}!{model}")
    v = np.asarray(mesh.vertices, np.float64)
    if entry.get("rotation"):
        vals = [float(x) for x in entry["rotation"].split()]
        if len(vals) != 9:
            raise DatasetError(f"modelRotation needs 9 numbers, got {entry['rotation']!r}")
        v = v @ np.asarray(vals).reshape(3, 3).T
    if apply_size and len(v):
        size = np.array([_float(entry.get("width")), _float(entry.get("height")), _float(entry.get("depth"))],
                        dtype=object)
        if all(s is not None and s > 0 for s in size):
            ext3 = np.ptp(v, axis=0)
            ok = ext3 > 1e-9 * max(ext3.max(), 1e-30)
            scale = np.where(ok, np.asarray(size, np.float64) / np.where(ok, ext3, 1.0), 1.0)
            v = (v - (v.min(0) + v.max(0)) / 2) * scale
    return trimesh.Trimesh(v, mesh.faces, process=False)


SH3D_ENV = "UPRIGHT_SH3D_ROOT"
SH3D_DEFAULT = "/usr/share/sweethome3d/furniture"
SH3D_HELP = ("apt-get download sweethome3d-furniture && dpkg -x sweethome3d-furniture_*.deb DIR, "
             "then pass --root DIR (or set " + SH3D_ENV + "=DIR); the catalogs are the .sh3f files under "
             "DIR/usr/share/sweethome3d/furniture/. The application's own default catalog is in its jar: "
             "apt-get download sweethome3d && dpkg -x sweethome3d_*.deb DIR2, then pass "
             "--root DIR2/usr/share/sweethome3d/sweethome3d.jar")
# The catalog inside a plug-in library (.sh3f), and the default one inside the application's jar.
CATALOG_PROPERTIES = ("PluginFurnitureCatalog.properties", "com/eteks/sweethome3d/io/DefaultFurnitureCatalog.properties")


def sweethome3d_roots(root=None) -> list[str]:
    """The ``.sh3f`` catalogs under ``root`` (a file, or a folder searched recursively; default
    ``$UPRIGHT_SH3D_ROOT`` then the installed package's folder).  A ``.jar`` named as a file is
    taken too (the application's ``sweethome3d.jar``, whose default catalog is read); a folder's
    jars are not, so a folder means the same shapes as before."""
    cands = search_roots(root, SH3D_ENV, [SH3D_DEFAULT])
    files = []
    for r in cands:
        if os.path.isfile(r) and r.lower().endswith((".sh3f", ".jar")):
            files.append(r)
        elif os.path.isdir(r):
            files += glob.glob(os.path.join(r, "**", "*.sh3f"), recursive=True)
    if not files:
        where = ", ".join(cands) if cands else "(nowhere)"
        raise DatasetError(f"no Sweet Home 3D furniture catalogs (.sh3f) in {where}. To get them: {SH3D_HELP}")
    return sorted(set(os.path.abspath(f) for f in files))


def load_sweethome3d(root=None, apply_size: bool = True, **kw) -> ShapeDataset:
    """Sweet Home 3D furniture catalogs (the Debian package ``sweethome3d-furniture``).

    Each ``.sh3f`` is a zip with ``PluginFurnitureCatalog.properties`` (entries ``id#N``,
    ``name#N``, ``category#N``, ``model#N``, ``modelRotation#N``, ``width#N``/``depth#N``/
    ``height#N``) and OBJ models.  The model is rotated by ``modelRotation`` and sized as the
    catalog says (``sweethome3d_model``), which makes it +Y up (Sweet Home 3D's convention: y is
    the elevation); it is then turned +Z up.  The category is ``category#N`` (the English names:
    Bathroom, Bedroom, Kitchen, Living room, ...).  The application's jar (package
    ``sweethome3d``) holds its default catalog the same way, in
    ``com/eteks/sweethome3d/io/DefaultFurnitureCatalog.properties``; its shapes are named
    ``sweethome3d/<id>``."""
    files = sweethome3d_roots(root)
    R = up_rotation("+y")
    sources, seen = [], set()
    for f in files:
        try:
            with zipfile.ZipFile(f) as zf:
                members = set(zf.namelist())
                inside = next((c for c in CATALOG_PROPERTIES if c in members), None)
                if inside is None:
                    raise KeyError(f"no {' or '.join(CATALOG_PROPERTIES)} in it")
                props = parse_properties(zf.read(inside))
        except (zipfile.BadZipFile, KeyError, OSError) as e:
            warnings.warn(f"{f}: skipped catalog ({type(e).__name__}: {e})", SkippedMeshWarning, stacklevel=2)
            continue
        stem = os.path.splitext(os.path.basename(f))[0]
        for e in _sh3d_entries(props):
            key = (f, e["model"], e["rotation"])
            if key in seen:
                continue
            seen.add(key)
            name = f"{stem}/{e['id']}"
            sources.append(MeshSource(name=name, category=e["category"], path=f"{f}!{e['model']}",
                                      load=(lambda f=f, e=e: sweethome3d_model(f, e, apply_size)), up_rotation=R))
    if not sources:
        raise DatasetError(f"no furniture entries in {', '.join(files)}")
    return build_dataset(sources, "sweethome3d", **kw)
