"""Numba cache files made before a change to any numba module are dropped before a kernel runs
(granxr._numba_cache): a kernel that inlines another module's functions is never loaded with
that module's old code."""

from __future__ import annotations

import os

import pytest

from granxr import _numba_cache as nc


@pytest.fixture
def tree(tmp_path, monkeypatch):
    pkg = tmp_path / "pkg"
    (pkg / "__pycache__").mkdir(parents=True)
    (pkg / "kernel.py").write_text("from numba import njit\n")
    (pkg / "parts.py").write_text("import numba\nX = 1\n")
    (pkg / "cli.py").write_text("print('no jit here')\n")
    monkeypatch.setattr(nc, "_roots", lambda: [pkg])
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(nc, "_done", nc._done)  # restored after the test: the real check stays as it was
    return pkg


def run(tree):
    nc._done = False
    cache = tree / "__pycache__" / "kernel.run-10.py311.nbi"
    if not cache.exists():
        cache.write_bytes(b"index")
    nc.ensure_fresh()
    return cache.exists()


def test_stale_caches_are_dropped_and_fresh_ones_kept(tree):
    assert run(tree) is False                      # no stamp yet: caches of unknown origin go
    assert (tree / "__pycache__" / nc.STAMP).read_text() == nc.sources_digest()
    assert run(tree) is True                       # same sources: kept
    (tree / "cli.py").write_text("print('edited, still no jit')\n")
    assert run(tree) is True                       # a file without numba does not count
    (tree / "parts.py").write_text("import numba\nX = 2  # changed\n")
    assert run(tree) is False                      # an inlined module changed: dropped
    assert run(tree) is True


def test_a_managed_cache_dir_is_left_alone(tree, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", os.fspath(tree / "elsewhere"))
    assert run(tree) is True and not (tree / "__pycache__" / nc.STAMP).exists()
