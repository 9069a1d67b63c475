"""The shape of the package: the procedural library unchanged bit for bit, no import cycle, one-way data
flow through ``upright_jax/data``, no module over 800 lines."""

import ast
import importlib.util
import json
import os
import pathlib

import numpy as np

from upright_jax.data import procedural as P

ROOT = pathlib.Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "upright_jax"
FIXTURES = pathlib.Path(__file__).resolve().parent / "fixtures"
MAX_LINES = 800
#: modules allowed over MAX_LINES, each with the reason
LONG_MODULES: dict[str, str] = {}


# ----------------------------------------------------------------------------- the procedural library


def _hash_script():
    spec = importlib.util.spec_from_file_location("procedural_hashes", FIXTURES / "procedural_hashes.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_procedural_library_is_bit_for_bit_unchanged():
    """One mesh of every category and variant (every pose and breed of the dogs), and a small
    built dataset, hash as they did when the hashes were committed (before the library became a
    package).  A deliberate change of the shapes bumps LIBRARY_VERSION and rewrites the JSON
    (``python tests/fixtures/procedural_hashes.py tests/fixtures/procedural_hashes.json``)."""
    want = json.loads((FIXTURES / "procedural_hashes.json").read_text())
    assert P.LIBRARY_VERSION == want["library_version"] == 3, "the cached datasets are keyed by LIBRARY_VERSION"
    got = _hash_script().library_hashes(P)
    assert len(got["shapes"]) == len(want["shapes"]) == 112
    key = lambda s: (s["category"], s["variant"])  # noqa: E731
    w = {key(s): s for s in want["shapes"]}
    changed = [f"{c}/{v} (seed {s['seed']})" for s in got["shapes"] for c, v in [key(s)] if w.get(key(s)) != s]
    assert not changed, f"{len(changed)} meshes changed: {changed}"
    assert {s["category"] for s in want["shapes"]} == set(P.CATEGORIES)
    assert got["build_procedural_32x64_seed5"] == want["build_procedural_32x64_seed5"]


def test_procedural_cache_of_this_library_version_still_loads(tmp_path, monkeypatch):
    """A cache file written under the key of LIBRARY_VERSION 3 is read back, not rebuilt."""
    from upright_jax.data import sources
    from upright_jax.data.dataset import ShapeDataset, save_dataset

    monkeypatch.setenv("UPRIGHT_JAX_CACHE", str(tmp_path))
    ds = ShapeDataset(points=np.random.default_rng(0).normal(size=(2, 16, 3)), up=np.tile([0.0, 0, 1], (2, 1)),
                      category=[0, 1], category_names=["plane", "cabinet"], name=["a", "b"], source="cached",
                      split=[0, 2])
    save_dataset(ds, tmp_path / "procedural-v3-complete-2-16-0.npz")
    got = sources.get_dataset({"source": "procedural", "scan": "complete", "n_shapes": 2, "stored_points": 16,
                               "library_seed": 0}, progress=False)
    assert got.source == "cached" and len(got) == 2


# ----------------------------------------------------------------------------- imports


def _modules() -> dict[str, pathlib.Path]:
    """Every module of ``upright_jax`` by its dotted name (a package by its ``__init__.py``)."""
    out = {}
    for p in sorted(PACKAGE.rglob("*.py")):
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _imports(name: str, path: pathlib.Path, modules) -> set[str]:
    """The package's modules that module ``name`` imports, anywhere in it (inside functions too).

    ``from X import y`` imports the module ``X.y`` when there is one, else ``X`` itself.  A module
    does not depend on the packages above it: Python runs their ``__init__`` first, but that is
    the order of imports, not a dependency of the module's code."""
    is_pkg = path.name == "__init__.py"
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - (node.level - 1)] if node.level > 1 else here
                base = ".".join(base + ([node.module] if node.module else []))
            else:
                base = node.module
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in modules and "." in t:  # import a.b.c of a function c: the module a.b
                t = t.rsplit(".", 1)[0]
            if t in modules and t != name:
                out.add(t)
    return out


def import_graph() -> dict[str, set[str]]:
    mods = _modules()
    return {m: _imports(m, p, mods) for m, p in mods.items()}


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (``[a, b, ..., a]``) per strongly connected component with more than one module."""
    index, low, stack, on, sccs = {}, {}, [], set(), []

    def strong(v):  # Tarjan
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                sccs.append(set(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    cycles = []
    for comp in sccs:  # a shortest way round, from the component's first module back to it
        start = min(comp)
        prev, frontier = {start: None}, [start]
        found = None
        while frontier and found is None:
            nxt = []
            for v in frontier:
                for w in sorted(graph[v] & comp):
                    if w == start:
                        found = v
                        break
                    if w not in prev:
                        prev[w] = v
                        nxt.append(w)
                if found is not None:
                    break
            frontier = nxt
        path = [start]
        v = found
        while v is not None and v != start:
            path.append(v)
            v = prev[v]
        cycles.append([start] + path[1:][::-1] + [start])
    return cycles


def test_import_graph_sees_relative_and_function_level_imports():
    g = import_graph()
    assert "upright_jax.data.procedural" in g["upright_jax.data.sources"]  # `from . import procedural`, in a function
    assert "upright_jax.data.dataset" in g["upright_jax.data.procedural.library"]  # `from ..dataset import`
    assert "upright_jax.data.procedural.furniture" in g["upright_jax.data.procedural.library"]  # `from . import x`
    assert "upright_jax.data.loaders" in g["upright_jax.data.__main__"]  # inside a function
    assert find_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c", "a"]]
    assert find_cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle():
    cycles = find_cycles(import_graph())
    assert not cycles, "import cycles in upright_jax:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_dataset_imports_nothing_of_the_package():
    """``dataset`` is the interface everything stands on: data flows one way, up from it."""
    g = import_graph()
    assert g["upright_jax.data.dataset"] == set()
    below = {"upright_jax.data.dataset", "upright_jax.data.scans", "upright_jax.data.ac3d"}
    for m in ("upright_jax.data.procedural", "upright_jax.data.loaders", "upright_jax.data.scans"):
        for dep in g[m] | {d for n in g if n.startswith(m + ".") for d in g[n]}:
            assert "sources" not in dep and "__main__" not in dep, f"{m} imports {dep}, which stands above it"
    assert g["upright_jax.data.scans"] <= below


# ----------------------------------------------------------------------------- size


def test_no_module_over_800_lines():
    long = {}
    for p in sorted(PACKAGE.rglob("*.py")):
        rel = os.fspath(p.relative_to(ROOT))
        n = len(p.read_text().splitlines())
        if n > MAX_LINES and rel not in LONG_MODULES:
            long[rel] = n
    assert not long, f"modules over {MAX_LINES} lines (split them, or list them in LONG_MODULES with why): {long}"
