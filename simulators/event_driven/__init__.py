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
    version = "6"  # 2: ziggurat heating kicks, energy-conserving escape releases; 3: exactly rounded momentum and energy sums (initial states, escape releases); 4: mean heating kick removed with equal weight per particle, heated escape releases keep the tracer's own velocity and never rescale the bath; 5: online correlator samples taken inside the kernel (a run with [correlators] follows the trajectory of the same run without them); 6: at most 4 N cells (a dilute gas gets larger cells; runs with fewer cells than that are bit-identical to version 5's)
    max_overlap = 1e-9
    law_fields = frozenset({"normal_restitution", "tangential_restitution", "friction", "contact_duration",
                            "viscoelastic"})
    supports = ENGINE_EFFECTS | {"collision_stats"}  # per pair collision: only hard disks have them

    @staticmethod
    def engine_for(scene, state):
        from granxr.simulators.event_driven.engine import Engine

        return Engine(engine_spec(scene, state))
