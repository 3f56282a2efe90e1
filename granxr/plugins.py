"""Simulator plugins: discovery by entry point, declaration by class metadata.

A simulator is a class registered in the entry-point group ``granxr.simulators``
(builtins: ``event-driven``, ``time-step``; more register the same way from any installed package)::

    class MySimulator(Simulator):
        name = "my-sim"
        description = "..."
        version = "1.0"
        supports = frozenset({"collisions", "periodic", "walls", ...})   # effects it can simulate
        protocols = frozenset({"stationary"})
        records = frozenset({"position", "velocity", ...})                  # variables it may write
        law_fields = frozenset({"normal_restitution", ...})                 # [collisions] fields it reads
        sections = Simulator.sections | {"my_section"}                      # scene sections it reads
        def run(self, scene, writer) -> None: ...                           # stream frames to writer

``sections`` names the scene sections the simulator reads: the physics sections every simulator
reads (:data:`granxr.scene.PHYSICS_SECTIONS`, the default) plus its own optional ones (the
time-step simulator adds ``time_step``). The run key (:func:`granxr.scene.run_key`) hashes only
these, so a section a simulator ignores never makes another run. ``version`` is provenance: it is
stored in the run's attrs, not hashed into the key; a run of another version is recomputed and
kept beside the new one (:mod:`granxr.catalog`).

:func:`get_simulator` refuses a scene whose effects, protocol or collision-law fields
(``law_fields``) the simulator lacks *before* any
work (:class:`UnsupportedScene`, a ``ValueError``). A plugin that fails to import warns and is
skipped: it never breaks ``import granxr`` (as xarray's backend plugins).
"""

from __future__ import annotations

import importlib
import sys
import warnings
from importlib.metadata import EntryPoint, entry_points
from typing import TYPE_CHECKING, ClassVar

from granxr.scene import PHYSICS_SECTIONS

if TYPE_CHECKING:
    from granxr.catalog import RunWriter
    from granxr.scene import Scene

GROUP = "granxr.simulators"

#: builtins, found even when the package metadata (entry points) is not installed
BUILTINS: dict[str, str] = {
    "event-driven": "granxr.simulators.event_driven:EventDrivenSimulator",
    "time-step": "granxr.simulators.time_step:TimeStepSimulator",
}


class UnsupportedScene(ValueError):
    """The scene asks for an effect or protocol the simulator does not implement."""


class Simulator:
    """Base class of simulator plugins (see module docstring)."""

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    version: ClassVar[str] = "0"
    supports: ClassVar[frozenset[str]] = frozenset()
    protocols: ClassVar[frozenset[str]] = frozenset({"stationary"})
    records: ClassVar[frozenset[str]] = frozenset()
    #: the scene sections this simulator reads (the run key hashes only these, see module docstring)
    sections: ClassVar[frozenset[str]] = PHYSICS_SECTIONS
    #: the fields of the scene's ``[collisions]`` (the collision law) this simulator reads: a scene
    #: that sets another is refused, so a law the simulator lacks never runs as its default
    law_fields: ClassVar[frozenset[str]] = frozenset({"normal_restitution", "tangential_restitution",
                                                      "friction", "contact_duration"})
    #: the deepest overlap (disk–disk or disk–wall) the model allows, relative to the radius:
    #: ~0 for hard disks, a few per cent for soft contacts
    max_overlap: ClassVar[float] = 0.0

    def check(self, scene: Scene) -> None:
        """Raise :class:`UnsupportedScene` if ``scene`` needs something this simulator lacks."""
        missing = sorted(scene.effects - self.supports)
        if missing:
            raise UnsupportedScene(f"simulator {self.name!r} does not support effect(s) "
                                   f"{', '.join(missing)} (supports: {', '.join(sorted(self.supports))})")
        if scene.collisions is not None:
            unread = sorted(scene.collisions.model_fields_set - self.law_fields)
            if unread:
                raise UnsupportedScene(f"simulator {self.name!r} does not read collisions.{unread[0]} (its collision "
                                       f"law reads {', '.join(sorted(self.law_fields))})")
        if scene.protocol.kind not in self.protocols:
            raise UnsupportedScene(f"simulator {self.name!r} does not support protocol "
                                   f"{scene.protocol.kind!r} (supports: {', '.join(sorted(self.protocols))})")

    def run(self, scene: Scene, writer: RunWriter) -> None:  # pragma: no cover - interface
        raise NotImplementedError


def _load(target: str) -> type[Simulator]:
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)


def _checked(cls: object) -> type[Simulator]:
    if not (isinstance(cls, type) and issubclass(cls, Simulator)):
        raise TypeError(f"{cls!r} is not a granxr.plugins.Simulator subclass")
    return cls


def list_simulators(warn: bool = True) -> dict[str, type[Simulator]]:
    """Name → class of every simulator that loads; broken plugins warn (unless ``warn=False``)
    and are skipped."""
    found: dict[str, str | EntryPoint] = dict(BUILTINS)
    for ep in entry_points(group=GROUP):
        found[ep.name] = ep
    out: dict[str, type[Simulator]] = {}
    for name, target in sorted(found.items()):
        try:
            cls = _checked(_load(target) if isinstance(target, str) else target.load())
        except Exception as exc:  # noqa: BLE001 - a broken plugin must not break the host
            if warn:
                warnings.warn(f"granxr: simulator plugin {name!r} failed to load: {exc}",
                              RuntimeWarning, stacklevel=2)
            continue
        out[name] = cls
    return out


_CLASS_CACHE: dict[tuple, type[Simulator] | None] = {}


def simulator_class(name: str) -> type[Simulator] | None:
    """The class of simulator ``name``, or None if it is unknown or fails to load (quietly: the
    run key of a scene whose simulator is not installed uses the :class:`Simulator` defaults).
    Cached per name, builtin target and ``sys.path`` (entry points are looked up once)."""
    target = BUILTINS.get(name)
    memo = (name, target, tuple(sys.path))
    if memo in _CLASS_CACHE:
        return _CLASS_CACHE[memo]
    cls: type[Simulator] | None = None
    try:
        eps = [ep for ep in entry_points(group=GROUP) if ep.name == name]
        if eps:  # an installed entry point wins over the builtin table, as in list_simulators
            cls = _checked(eps[-1].load())
        elif target is not None:
            cls = _checked(_load(target))
    except Exception:  # noqa: BLE001 - reported by get_simulator when the simulator is used
        cls = None
    _CLASS_CACHE[memo] = cls
    return cls


def get_simulator(name: str, scene: Scene | None = None) -> Simulator:
    """An instance of simulator ``name``; with ``scene``, checked to support it. The class comes
    from :func:`simulator_class` (cached); an unknown or broken one is reported with the list of
    those that load (a broken plugin warns)."""
    cls = simulator_class(name)
    if cls is None:
        sims = list_simulators()
        raise UnsupportedScene(f"unknown simulator {name!r}, available: {', '.join(sims) or 'none'}")
    sim = cls()
    if scene is not None:
        sim.check(scene)
    return sim
