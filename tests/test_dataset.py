import os

import numpy as np
import pytest

from upright_jax.data.dataset import (DatasetError, atomic_write, load_dataset, normalize_cloud, save_dataset,
                                      split_by_name)
from upright_jax.data.sources import get_dataset

from conftest import synthetic_dataset


def test_split_is_by_name_deterministic_and_80_10_10():
    names = [f"shape{i}" for i in range(2000)] * 2  # two clouds per shape (e.g. two scans)
    cats = np.array([i % 4 for i in range(2000)] * 2)
    s1 = split_by_name(names, cats)
    perm = np.random.default_rng(0).permutation(len(names))
    s2 = split_by_name(np.asarray(names)[perm], cats[perm])
    np.testing.assert_array_equal(s1[perm], s2)  # independent of row order
    by_name = {}
    for n, s in zip(names, s1):
        by_name.setdefault(n, set()).add(int(s))
    assert all(len(v) == 1 for v in by_name.values())  # never split by rotated copy
    frac = np.bincount(s1[:2000], minlength=3) / 2000
    np.testing.assert_allclose(frac, [0.8, 0.1, 0.1], atol=0.025)
    for c in range(4):  # per category too
        f = np.bincount(s1[:2000][cats[:2000] == c], minlength=3) / 500
        np.testing.assert_allclose(f, [0.8, 0.1, 0.1], atol=0.05)
    # a subset (a smaller build, a filtered collection) keeps every shape's split
    sub = np.arange(0, 2000, 7)
    np.testing.assert_array_equal(split_by_name(np.asarray(names)[sub], cats[sub]), s1[sub])


def test_normalize_cloud():
    p = np.random.default_rng(1).normal(size=(500, 3)) * 7 + 3
    q = normalize_cloud(p)
    np.testing.assert_allclose(q.mean(0), 0, atol=1e-5)
    assert np.isclose(np.linalg.norm(q, axis=1).max(), 1.0, atol=1e-6)
    with pytest.raises(DatasetError):
        normalize_cloud(np.ones((10, 3)))


def test_save_load_round_trip_and_errors(tmp_path):
    ds = synthetic_dataset(12, 32)
    path = str(tmp_path / "d.npz")
    save_dataset(ds, path)
    back = load_dataset(path)
    np.testing.assert_array_equal(back.points, ds.points)
    assert back.category_names == ds.category_names and list(back.name) == list(ds.name)
    assert [f for f in os.listdir(tmp_path) if f.endswith(".tmp")] == []
    with pytest.raises(DatasetError, match="no such dataset"):
        load_dataset(str(tmp_path / "missing.npz"))
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(DatasetError, match="junk.npz"):
        load_dataset(str(tmp_path / "junk.npz"))
    with pytest.raises(DatasetError, match="not found"):
        get_dataset({"source": "no_such_collection"})


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")

    def boom(tmp):
        with open(tmp, "wb") as f:
            f.write(b"half")
        raise RuntimeError("killed")

    with pytest.raises(RuntimeError):
        atomic_write(str(target), boom)
    assert target.read_bytes() == b"old"  # the previous file survives
    assert os.listdir(tmp_path) == ["out.bin"]  # no temporary left behind
