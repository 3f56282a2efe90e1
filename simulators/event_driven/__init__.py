"""Event-driven hard-disk simulator plugin (``event-driven``).

Wraps :class:`granxr.simulators.event_driven.engine.Engine` (numba event loop: cell lists,
tournament-tree calendar, per-particle clocks; kernels specialised on the scene's effects);
the measurement protocols (stationary, escape) are the shared ones of :mod:`granxr.protocols`.
"""
from __future__ import annotations

from granxr.protocols import ENGINE_EFFECTS, EngineSimulator, engine_spec


class EventDrivenSimulator(EngineSimulator):
    name = "event-driven"
    description = "event-driven hard disks (numba): elastic, inelastic, rough (Walton), TC, walls, random heating"
    version = "7"  # the history: CHANGELOG.md, "Simulator versions"
    max_overlap = 1e-9
    law_fields = frozenset({"normal_restitution", "tangential_restitution", "friction", "contact_duration",
                            "viscoelastic"})
    supports = ENGINE_EFFECTS | {"collision_stats"}  # per pair collision: only hard disks have them

    @staticmethod
    def engine_for(scene, state):
        from granxr.simulators.event_driven.engine import Engine

        return Engine(engine_spec(scene, state))
