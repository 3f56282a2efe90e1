"""Sweeps on a real dask.distributed LocalCluster: expansion, validation, skipping complete runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from granxr.catalog import Catalog
from granxr.cli import main
from granxr.sweep import expand, run_sweep

REPO = Path(__file__).resolve().parents[1]


def _sweep_file(tmp_path, grid: str, extra: str = "") -> Path:
    p = tmp_path / "sweep.toml"
    p.write_text(f'scene = "{REPO / "catalog/scenes/quickstart.toml"}"\n[grid]\n{grid}\n[set]\n'
                 '"run.duration" = 0.5\n"run.equilibrate" = 0.1\n"system.box" = 10.0\n' + extra)
    return p


def test_expand_grid_and_shipped_sweeps(tmp_path):
    p = _sweep_file(tmp_path, '"boundary.kind" = ["periodic", "reflecting"]\n"seed" = [1, 2, 3]')
    scenes = expand(p)
    assert len(scenes) == 6 and len({s.key for s in scenes}) == 6
    assert [s.boundary.kind for s in scenes[:3]] == ["periodic"] * 3
    assert all(s.run.duration == 0.5 for s in scenes)
    shipped = expand(REPO / "catalog/sweeps/boundaries.toml")
    assert sorted({s.system.box for s in shipped}) == [20.0, 30.0, 40.0, 50.0, 60.0]
    bad = _sweep_file(tmp_path, '"system.packing_fraction" = [0.3, 0.95]')
    with pytest.raises(ValueError, match="packing_fraction"):
        expand(bad)


def test_sweep_on_local_cluster_skips_complete(tmp_path, capsys):
    p = _sweep_file(tmp_path, '"boundary.kind" = ["periodic", "reflecting"]\n"seed" = [1, 2]')
    scenes = expand(p)
    cat = Catalog(tmp_path / "cat")
    keys = run_sweep(scenes, catalog=cat, n_workers=2, progress=False)
    assert sorted(keys) == sorted(cat.index["key"])
    created = dict(zip(cat.index["key"], cat.index["created"]))
    sw = cat.open_sweep(boundary=["periodic", "reflecting"], seed=[1, 2])
    assert sw.position.dims[:2] == ("boundary", "seed")
    assert np.isfinite(sw.position.isel(time=-1).values).all()
    # a second sweep runs nothing
    assert run_sweep(scenes, catalog=cat, n_workers=2, progress=False) == keys
    assert dict(zip(cat.index["key"], cat.index["created"])) == created
    assert main(["sweep", str(p), "--catalog", str(cat.root), "--dry-run"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 4 and all("complete" in line for line in lines)
    assert "boundary.kind=reflecting  seed=2" in lines[-1] and "boundary.kind=periodic  seed=1" in lines[0]
