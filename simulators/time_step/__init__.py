"""Time-step (soft-disk DEM) simulator plugin (``time-step``).

Wraps :class:`granxr.simulators.time_step.engine.Engine`: linear spring-dashpot contacts whose
damping and stiffness are solved so that a *clamped* (never attractive) binary collision has the
scene's e_n and lasts ``time_step.contact_time``; Cundall–Strack tangential springs with a Coulomb
cap for rough disks; velocity Verlet with dt = contact_time / steps_per_contact. The measurement
protocols are the shared ones of :mod:`granxr.protocols`, so both simulators write the same
datasets. ``collisions`` counts contacts begun. Soft contacts cannot collapse, so the TC model
(``collisions.contact_duration``) is accepted and has nothing to do. It reads the
``[time_step]`` section (``sections``), so its run key depends on it (absent = the defaults).
"""

from __future__ import annotations

import math

from granxr.plugins import UnsupportedScene
from granxr.protocols import EngineSimulator, engine_spec
from granxr.scene import TimeStep


#: approach speeds up to this many times sqrt(<v^2>) are covered by the overlap estimate (the
#: flux-weighted normal approach speed is Rayleigh distributed with scale sqrt(<v^2>): one
#: collision in ~90 is faster; faster and deeper ones are caught while running)
SPEED_QUANTILE = 3.0


def speed_scale(scene) -> float:
    """The largest <v^2> a scene's disks start with or are driven to: the bath's, an explicit
    tracer's, and with heating the heated steady state (van Noije & Ernst 1998,
    ``theory.heated_temperature``) of the bath."""
    v2 = scene.initial.v2
    if scene.tracer is not None and scene.tracer.v2 is not None:
        v2 = max(v2, scene.tracer.v2)
    if scene.heating is not None:
        from granxr import theory

        R = scene.system.radius
        phi = scene.packing_fraction
        e_n = scene.collisions.normal_restitution if scene.collisions is not None else 1.0
        m = scene.mass_of(R)
        if e_n < 1:
            T = theory.heated_temperature(scene.heating.eta0_sq, e_n, theory.number_density(phi, R), 2 * R,
                                          theory.chi_henderson(phi), m)
            v2 = max(v2, 2.0 * float(T) / m)
        else:  # elastic and heated: heats without bound, <v^2> grows by 2 eta0^2 t
            v2 = max(v2, 2.0 * scene.heating.eta0_sq * (scene.run.equilibrate + scene.run.duration))
    return float(v2)


def expected_overlap(v2: float, contact_time: float, sigma: float) -> float:
    """The overlap (fraction of the contact distance ``sigma``) of a head-on elastic contact of
    duration ``contact_time`` at the approach speed SPEED_QUANTILE sqrt(<v^2>): a linear spring
    of half period contact_time reaches v_n contact_time / pi."""
    return SPEED_QUANTILE * math.sqrt(v2) * contact_time / math.pi / sigma


class TimeStepSimulator(EngineSimulator):
    name = "time-step"
    description = "time-step soft disks (numba): linear spring-dashpot, Cundall-Strack friction, walls, random heating"
    version = "4"  # the history: CHANGELOG.md, "Simulator versions"
    sections = EngineSimulator.sections | {"time_step"}  # the time step is part of its run key
    max_overlap = 0.1
    law_fields = frozenset({"normal_restitution", "tangential_restitution", "friction", "contact_duration"})  # contact_duration: accepted, soft contacts cannot collapse

    def check(self, scene) -> None:
        super().check(scene)
        from granxr.simulators.time_step.engine import E_MIN  # the critically damped spring-dashpot's e_n

        c = scene.collisions
        if c is not None and c.normal_restitution < E_MIN:
            raise UnsupportedScene(f"simulator 'time-step': collisions.normal_restitution must be >= "
                                   f"{E_MIN:.4f} (critically damped spring-dashpot), got {c.normal_restitution}")
        ts = scene.time_step or TimeStep()
        if ts.contact_time / ts.steps_per_contact > scene.run.sample_every:
            raise UnsupportedScene("simulator 'time-step': time step contact_time/steps_per_contact must be "
                                   f"<= run.sample_every = {scene.run.sample_every}")
        v2 = speed_scale(scene)
        r_min = min(scene.system.radius, scene.tracer.radius if scene.tracer else math.inf)
        depth = expected_overlap(v2, ts.contact_time, 2.0 * r_min)
        if depth > self.max_overlap:
            ok = ts.contact_time * self.max_overlap / depth
            step = 10.0 ** (math.floor(math.log10(ok)) - 1)
            ok = math.floor(ok / step) * step  # two digits, rounded down: the value passes
            raise UnsupportedScene(
                f"simulator 'time-step': time_step.contact_time = {ts.contact_time:g} lets contacts overlap "
                f"by ~{depth:.2g} of the contact distance at <v^2> ~ {v2:.3g} (allowed {self.max_overlap:g}); "
                f"use time_step.contact_time <= {ok:.2g}")

    @staticmethod
    def engine_for(scene, state):
        from granxr.simulators.time_step.engine import Engine

        ts = scene.time_step or TimeStep()
        return Engine(engine_spec(scene, state), contact_time=ts.contact_time,
                      steps_per_contact=ts.steps_per_contact, max_overlap=TimeStepSimulator.max_overlap)
