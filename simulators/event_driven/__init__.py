"""Event-driven hard-disk simulator plugin (``event-driven``).

Wraps :class:`granxr.simulators.event_driven.engine.Engine` (numba event loop: cell lists,
tournament-tree calendar, per-particle clocks; kernels specialised on the scene's effects);
the measurement protocols (stationary, escape) are the shared ones of :mod:`granxr.protocols`.
"""
from __future__ import annotations

import math

from granxr.plugins import Simulator
from granxr.protocols import run_protocol


class EventDrivenSimulator(Simulator):
    name = "event-driven"
    description = "event-driven hard disks (numba): elastic, inelastic, rough (Walton), TC, walls, random heating"
    version = "1"
    supports = frozenset({"collisions", "periodic", "walls", "restitution", "contact_duration",
                          "friction", "spin", "heating", "tracer"})
    protocols = frozenset({"stationary", "escape"})
    records = frozenset({"position", "image", "velocity", "spin", "radius", "mass", "collisions",
                         "tracer_position", "tracer_velocity", "tracer_collisions", "exit_time"})

    # ------------------------------------------------------------------ engine set-up
    @staticmethod
    def engine_for(scene, state):
        from granxr.simulators.event_driven.engine import Engine

        c = scene.collisions
        rough = c is not None and c.rough
        kwargs = dict(position=state.position, velocity=state.velocity, radius=state.radius,
                      mass=state.mass, box=scene.system.box, boundary=scene.boundary.kind,
                      seed=scene.seed)
        if c is not None:
            kwargs["normal_restitution"] = c.normal_restitution
            if c.normal_restitution < 1 and c.contact_duration is not None:
                kwargs["contact_duration"] = c.contact_duration
            if rough:
                kwargs.update(inertia=state.inertia, spin=state.spin,
                              tangential_restitution=c.tangential_restitution,
                              friction=math.inf if c.friction is None else c.friction)
        if scene.heating is not None:
            h = scene.heating
            kwargs["heating"] = (h.eta0_sq, h.interval, h.zero_momentum)
        return Engine(**kwargs)

    def run(self, scene, writer) -> None:
        run_protocol(self, scene, writer, self.engine_for)
