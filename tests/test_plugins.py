"""Plugin discovery through real entry points, broken plugins, refusal of unsupported scenes."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import warnings

import pytest

import granxr
from granxr.plugins import UnsupportedScene, get_simulator, list_simulators
from granxr.scene import Scene


def _install_fake_dist(root, entries: dict[str, str], modules: dict[str, str]):
    dist = root / "granxr_fakeplugins-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: granxr-fakeplugins\nVersion: 0.1\n")
    lines = ["[granxr.simulators]"] + [f"{k} = {v}" for k, v in entries.items()]
    (dist / "entry_points.txt").write_text("\n".join(lines) + "\n")
    for name, src in modules.items():
        (root / f"{name}.py").write_text(textwrap.dedent(src))


GOOD = """
    from granxr.plugins import Simulator
    class Good(Simulator):
        name = "good"
        description = "a third-party plugin"
        supports = frozenset({"collisions", "periodic"})
        def run(self, scene, writer):
            raise RuntimeError("not for running")
"""


def test_entry_point_discovery_and_broken_plugins(tmp_path, monkeypatch):
    _install_fake_dist(tmp_path, {"good": "fake_good:Good", "broken": "fake_broken:Nope",
                                  "notasim": "fake_good:GOOD_CONST"},
                       {"fake_good": textwrap.dedent(GOOD) + "\nGOOD_CONST = 3\n", "fake_broken": "raise ImportError('missing dep')\n"})
    monkeypatch.syspath_prepend(str(tmp_path))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sims = list_simulators()
    assert "good" in sims and "event-driven" in sims
    assert "broken" not in sims and "notasim" not in sims
    messages = " ".join(str(w.message) for w in caught)
    assert "'broken'" in messages and "missing dep" in messages and "'notasim'" in messages
    # the host keeps working
    s = Scene.model_validate({"system": {"box": 10.0, "n_particles": 4}, "run": {"duration": 1.0, "sample_every": 0.5}})
    assert get_simulator("good", s).name == "good"


def test_installed_entry_point_of_builtin():
    from importlib.metadata import entry_points

    names = {ep.name: ep for ep in entry_points(group="granxr.simulators")}
    assert "event-driven" in names
    assert names["event-driven"].load() is list_simulators()["event-driven"]


def test_unsupported_effects_refused_before_any_work(tmp_path, monkeypatch):
    _install_fake_dist(tmp_path, {"good": "fake_good:Good"}, {"fake_good": GOOD})
    monkeypatch.syspath_prepend(str(tmp_path))
    s = Scene.model_validate({"system": {"box": 10.0, "n_particles": 4}, "boundary": {"kind": "reflecting"},
                              "collisions": {"normal_restitution": 0.9},
                              "run": {"duration": 1.0, "sample_every": 0.5}})
    with pytest.raises(UnsupportedScene, match="restitution, walls"):
        granxr.simulate(s, simulator="good", catalog=tmp_path / "cat")
    assert not (tmp_path / "cat").exists()     # nothing written, nothing run
    with pytest.raises(UnsupportedScene, match="unknown simulator"):
        get_simulator("nope", s)


def test_import_compiles_nothing():
    code = ("import sys, granxr, xarray as xr;"
            "import numba.core.registry as r;"
            "from granxr.simulators.event_driven import EventDrivenSimulator;"
            "ds = xr.Dataset(); assert hasattr(ds, 'gran') or 'granxr.accessor' not in sys.modules;"
            "from numba.core.dispatcher import Dispatcher;"
            "import gc;"
            "n = sum(len(d.overloads) for d in gc.get_objects() if isinstance(d, Dispatcher));"
            "print(n)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"


def test_import_granxr_imports_neither_xarray_nor_numba_and_ds_gran_still_works():
    """``import granxr`` stays light (neither pandas nor pydantic either: the CLI's cached
    ``catalog list`` needs only the standard library); the public names load on use; the accessor is
    registered whether xarray is imported before granxr, after it, or by granxr itself, and
    xarray's own loader (resources, specs) is left as it was."""
    cases = {
        "light": ("import sys, granxr, granxr.cli, granxr._listing;"
                  "print(*(m in sys.modules for m in ('xarray', 'numba', 'zarr', 'pandas', 'pydantic')));"
                  "print(granxr.Scene.__module__, 'pydantic' in sys.modules, 'Catalog' in dir(granxr))"),
        "after": ("import granxr, xarray as xr, importlib.resources as res;"
                  "print(type(xr.Dataset().gran).__name__, type(xr.__spec__.loader).__name__,"
                  " res.files('xarray').joinpath('__init__.py').is_file())"),
        "before": "import xarray as xr, granxr; print(type(xr.Dataset().gran).__name__)",
        "by granxr": ("import sys, granxr;"
                      "granxr.Catalog('/nonexistent-catalog').index;"
                      "import xarray.core.dataset as d; print(type(d.Dataset().gran).__name__)"),
    }
    out = {name: subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                check=True).stdout.split() for name, code in cases.items()}
    assert out["light"] == ["False"] * 5 + ["granxr.scene", "True", "True"]
    assert out["after"] == ["GranDatasetAccessor", "SourceFileLoader", "True"]
    assert out["before"] == ["GranDatasetAccessor"] and out["by granxr"] == ["GranDatasetAccessor"]
