"""Faults under load, at the level of sweeps (real processes, a real dask LocalCluster, a real
Zarr catalog): two ``granxr sweep`` processes on overlapping grids, and ``kill -9`` of a sweep
with its workers in the middle; the catalog stays readable, nothing partial or duplicated is
listed, and the rerun computes only what is missing."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from granxr.catalog import Catalog

REPO = Path(__file__).resolve().parents[1]


def _sweep(tmp_path, name, seeds, duration=0.5):
    p = tmp_path / f"{name}.toml"
    p.write_text(f'scene = "{REPO / "catalog/scenes/quickstart.toml"}"\n[grid]\n"seed" = {seeds}\n[set]\n'
                 f'"run.duration" = {duration}\n"run.equilibrate" = 0.0\n"system.box" = 10.0\n')
    return p


def _granxr(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "granxr.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def _created(cat):
    return {k: json.loads((cat.runs_dir / f"{k}.zarr" / "zarr.json").read_text())["attributes"]["created"]
            for k in cat.index.key}


def test_two_sweeps_on_overlapping_grids(tmp_path):
    root = str(tmp_path / "cat")
    a = _granxr("sweep", str(_sweep(tmp_path, "a", [1, 2, 3, 4])), "--catalog", root, "--workers", "1")
    b = _granxr("sweep", str(_sweep(tmp_path, "b", [3, 4, 5, 6])), "--catalog", root, "--workers", "1")
    for p in (a, b):
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    cat = Catalog(root)
    idx = cat.index
    assert sorted(idx.seed) == [1, 2, 3, 4, 5, 6]  # every run once, none lost
    assert cat.broken.empty and cat.outdated.empty  # no broken store, no duplicate kept


def test_kill_9_of_a_sweep_and_its_workers_then_rerun(tmp_path):
    root = tmp_path / "cat"
    seeds = list(range(1, 41))
    sweep = _sweep(tmp_path, "many", seeds, duration=20.0)
    p = _granxr("sweep", str(sweep), "--catalog", str(root), "--workers", "2", start_new_session=True)

    def some_done():
        return (root / "runs").is_dir() and any((root / "runs").glob("*.zarr"))

    deadline = time.time() + 240
    while not some_done():
        assert time.time() < deadline and p.poll() is None, "no run completed"
        time.sleep(0.1)
    time.sleep(0.3)
    os.killpg(p.pid, signal.SIGKILL)  # the sweep and its dask workers, mid-sweep
    p.communicate(timeout=60)
    cat = Catalog(root)
    before = _created(cat)
    assert 1 <= len(before) < len(seeds) and cat.broken.empty  # readable; no partial run listed
    assert all(cat.open(k).sizes["time"] == 401 for k in before)
    rerun = _granxr("sweep", str(sweep), "--catalog", str(root), "--workers", "2")
    out, err = rerun.communicate(timeout=600)
    assert rerun.returncode == 0, err
    after = _created(Catalog(root))
    assert sorted(Catalog(root).index.seed) == seeds
    assert {k: after[k] for k in before} == before  # the runs already there were not recomputed
