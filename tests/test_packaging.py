"""The *installed* package: every module imports, every entry point resolves, layout mapping."""

from __future__ import annotations

import importlib
import pkgutil
from importlib.metadata import distribution, entry_points

import granxr


def _modules(pkg) -> list[str]:
    return [m.name for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + ".")]


def test_every_module_of_the_installed_package_imports():
    import granxr.analyses
    import granxr.simulators
    import granxr.study

    # package-dir maps the subpackages to other folders: walk each one
    names = _modules(granxr) + ["granxr.simulators", "granxr.analyses", "granxr.study"]
    names += _modules(granxr.simulators) + _modules(granxr.analyses) + _modules(granxr.study)
    assert "granxr.simulators.event_driven" in names
    assert "granxr.analyses" in names
    for name in names:
        importlib.import_module(name)


def test_subpackages_map_to_top_level_folders():
    import granxr.analyses
    import granxr.simulators
    import granxr.study

    assert granxr.simulators.__file__.replace("\\", "/").rsplit("/", 2)[-2] == "simulators"
    assert granxr.analyses.__file__.replace("\\", "/").rsplit("/", 2)[-2] == "analyses"
    assert granxr.study.__file__.replace("\\", "/").rsplit("/", 2)[-2] == "study"


def test_entry_points_resolve():
    eps = entry_points(group="granxr.simulators")
    assert eps, "no simulator entry points installed"
    for ep in eps:
        assert ep.load().name == ep.name
    scripts = {ep.name: ep for ep in entry_points(group="console_scripts") if ep.name == "granxr"}
    assert scripts["granxr"].load().__name__ == "main"


def test_distribution_metadata():
    dist = distribution("granxr")
    assert dist.version == granxr.__version__
    requires = " ".join(dist.requires or [])
    for dep in ("numpy", "numba", "scipy", "xarray", "zarr", "dask", "pandas", "pydantic", "hvplot"):
        assert dep in requires
