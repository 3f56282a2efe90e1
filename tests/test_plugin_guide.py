"""The plugin guide's example (docs/plugins.md) works as written: installed as a real entry point,
it is discovered, refuses what it does not support, writes valid datasets into a real catalog,
and its free flight has the exact MSD v^2 t^2 (periodic) and stays inside the walls."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import granxr
from granxr import schema
from granxr.plugins import UnsupportedScene, list_simulators
from granxr.scene import Scene

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture()
def free_flight(tmp_path, monkeypatch):
    page = (ROOT / "docs" / "plugins.md").read_text()
    code = re.search(r"```python\n(.*?)```", page, re.S).group(1)
    toml = re.search(r'```toml\n\[project.entry-points."granxr.simulators"\]\n(.*?)\n```', page, re.S).group(1)
    name, target = (x.strip().strip('"') for x in toml.split("=", 1))
    site = tmp_path / "site"
    dist = site / "free_flight-1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: free-flight\nVersion: 1\n")
    (dist / "entry_points.txt").write_text(f"[granxr.simulators]\n{name} = {target}\n")
    (site / "free_flight.py").write_text(code)
    monkeypatch.syspath_prepend(str(site))
    return name


def _scene(**over):
    return Scene.model_validate({"name": "guide", "seed": 2, "simulator": "free-flight",
                                 "system": {"box": 10.0, "n_particles": 30, "radius": 0.5},
                                 "initial": {"v2": 4.0},
                                 "run": {"duration": 5.0, "sample_every": 0.1}}).with_overrides(over)


def test_the_guides_plugin_runs_as_written(tmp_path, free_flight):
    assert free_flight in list_simulators()
    ds = granxr.simulate(_scene(), catalog=tmp_path / "cat")
    schema.validate(ds)
    assert ds.attrs["simulator"] == "free-flight" and ds.attrs["simulator_version"] == "1"
    v2 = float((ds.velocity.isel(time=0) ** 2).sum("spatial").mean())
    m = ds.gran.msd()
    np.testing.assert_allclose(m.values, v2 * m.lag.values**2, rtol=1e-9, atol=1e-9)
    for kind in ("reflecting", "channel"):
        w = granxr.simulate(_scene(**{"boundary.kind": kind}), catalog=tmp_path / "cat")
        schema.validate(w)
        p = w.position.values
        walled = np.array([kind == "reflecting", True])
        assert np.all(p[..., walled] >= 0.5 - 1e-12) and np.all(p[..., walled] <= 9.5 + 1e-12)
        speed = np.hypot(*w.velocity.values.transpose(2, 0, 1))
        np.testing.assert_allclose(speed, np.broadcast_to(speed[:1], speed.shape), rtol=1e-12)  # walls turn, never slow


def test_the_guides_plugin_refuses_what_it_lacks(tmp_path, free_flight):
    with pytest.raises(UnsupportedScene, match="does not support"):
        granxr.simulate(_scene(**{"heating.eta0_sq": 1.0, "heating.interval": 0.1}), catalog=tmp_path)
    assert granxr.open_catalog(tmp_path).index.empty
