"""granxr: labelled, lazy simulation and analysis of 2D granular gases.

A *scene* (:class:`Scene`, TOML) describes a run; a simulator plugin (``event-driven``, …)
streams its trajectory to a Zarr catalog (:func:`open_catalog`); analyses are pure functions in
:mod:`granxr.analyses`, reached through the ``ds.gran`` accessor, lazy across sweeps.

``import granxr`` registers the accessor (when xarray is imported: :mod:`granxr._postimport`),
imports neither xarray, numba, pandas nor pydantic (the public names are imported on first use)
and compiles nothing (numba compiles at the first run and caches to disk).
"""

from __future__ import annotations

__version__ = "0.1.0"

import logging as _logging

# granxr logs to the "granxr" logger tree (INFO: what a command did, DEBUG: each step); the CLI
# shows it on stderr (--verbose, --quiet), a library user configures logging as they like
_logging.getLogger("granxr").addHandler(_logging.NullHandler())
_log = _logging.getLogger("granxr")

from typing import TYPE_CHECKING

from granxr._postimport import when_imported as _when_imported

if TYPE_CHECKING:
    from granxr.catalog import Catalog, open_catalog
    from granxr.plugins import Simulator, UnsupportedScene, get_simulator, list_simulators
    from granxr.scene import Scene
    from granxr.schema import SchemaError, validate

#: the public names and the module each is imported from on first use (PEP 562): ``import
#: granxr`` and the CLI's quick paths need neither pandas nor pydantic
_LAZY = {"Catalog": "granxr.catalog", "open_catalog": "granxr.catalog",
         "Simulator": "granxr.plugins", "UnsupportedScene": "granxr.plugins",
         "get_simulator": "granxr.plugins", "list_simulators": "granxr.plugins",
         "Scene": "granxr.scene", "SchemaError": "granxr.schema", "validate": "granxr.schema"}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'granxr' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


def _register_accessor() -> None:
    import granxr.accessor  # noqa: F401 - registers ds.gran


# ds.gran is registered now if xarray is imported, else as soon as it is (granxr._postimport)
_when_imported("xarray", _register_accessor)


def simulate(scene: Scene | str, simulator: str | None = None, catalog=None, progress: bool = False):
    """Run ``scene`` (or reuse the complete run with the same key made by the same simulator
    version) and return its lazy Dataset.

    The key (:func:`granxr.scene.run_key`) is the physics as the simulator uses it: renaming a
    scene, adding a section the simulator ignores or writing a default explicitly reuses the run.
    A run of another simulator version is re-run; the old store is kept in the catalog's
    ``outdated/`` folder (:attr:`Catalog.outdated`), never deleted. A catalog written under an
    older key scheme is re-keyed once on first use (:meth:`Catalog.reindex`).

    ``scene`` may be a :class:`Scene` or a path to a TOML file; ``simulator`` overrides
    ``scene.simulator``; ``catalog`` is a :class:`Catalog`, a folder, or None for the default.
    A scene the simulator cannot simulate is refused before any work. A scene starting from a
    saved state (``initial.from``) is first resolved against ``catalog``
    (:func:`granxr.initial.resolve_source`: a key prefix to the full key, ``@last`` to the exact
    time, a file to its frame and sha256), and stored so.
    """
    from granxr.catalog import open_catalog
    from granxr.plugins import get_simulator
    import warnings

    from granxr.catalog.keys import UnusedFieldWarning, run_key, unread
    from granxr.scene import Scene

    if not isinstance(scene, Scene):
        scene = Scene.from_toml(scene)
    if simulator is not None and simulator != scene.simulator:
        scene = scene.with_overrides({"simulator": simulator})
    cat = open_catalog(catalog)
    if scene.initial.from_ is not None:
        from granxr.initial import resolve_source

        scene = resolve_source(scene, cat)
    sim = get_simulator(scene.simulator, scene)
    for why in unread(scene, sim):
        warnings.warn(why, UnusedFieldWarning, stacklevel=2)
    key = run_key(scene, sim)
    if not cat.is_current(key, sim):
        _log.debug("computing %s (%s, %s) into %s", key, scene.name, sim.name, cat.root)
        with cat.writer(scene, sim, progress=progress) as writer:
            sim.run(scene, writer)
        _log.debug("computed %s", key)
    else:
        _log.debug("reused %s (%s) from %s", key, scene.name, cat.root)
    return cat.open(key)


def continue_run(key: str, duration: float, catalog=None, simulator: str | None = None,
                 progress: bool = False):
    """Continue the stationary run ``key`` (or a unique prefix) of ``catalog`` for ``duration``:
    :func:`simulate` of its stored scene with ``initial.from = "KEY@last"`` (its last frame, used
    as is), ``run.equilibrate = 0`` and ``run.duration = duration``, into the same catalog.
    Returns the new run's lazy Dataset; its time restarts at 0 (the source's last frame is its
    frame 0) and its ``image`` continues the source's, so the two concatenate into one
    trajectory. ``simulator`` overrides the stored scene's (e.g. for an imported run). Heating
    kicks continue with a fresh random stream (``Scene.noise_seed``); the event-driven engine
    records a frame before the kick due at its instant, so when the last frame falls on a kick
    time the joined trajectory lacks that one kick."""
    from granxr.catalog import open_catalog
    from granxr.scene import Initial, Scene

    cat = open_catalog(catalog)
    full = cat.resolve(key)
    attrs = cat.open(full).attrs
    if attrs.get("protocol") != "stationary":
        raise ValueError(f"run {full} is an {attrs.get('protocol')!r} run: only stationary runs continue")
    scene = Scene.model_validate_json(attrs["scene"]).with_overrides(
        {"initial.from": f"{full}@last", "run.equilibrate": 0.0, "run.duration": float(duration),
         "initial.v2": Initial.model_fields["v2"].default})  # the velocities come from the state
    return simulate(scene, simulator=simulator, catalog=cat, progress=progress)


__all__ = ["Catalog", "Scene", "SchemaError", "Simulator", "UnsupportedScene", "continue_run",
           "get_simulator", "list_simulators", "open_catalog", "simulate", "validate", "__version__"]
