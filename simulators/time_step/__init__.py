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

from granxr.plugins import UnsupportedScene
from granxr.protocols import EngineSimulator, engine_kwargs
from granxr.scene import TimeStep


class TimeStepSimulator(EngineSimulator):
    name = "time-step"
    description = "time-step soft disks (numba): linear spring-dashpot, Cundall-Strack friction, walls, random heating"
    version = "4"  # 2: ziggurat heating kicks, energy-conserving escape releases; 3: exactly rounded momentum and energy sums (initial states, escape releases); 4: mean heating kick removed with equal weight per particle, heated escape releases keep the tracer's own velocity and never rescale the bath
    sections = EngineSimulator.sections | {"time_step"}  # the time step is part of its run key
    max_overlap = 0.1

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

    @staticmethod
    def engine_for(scene, state):
        from granxr.simulators.time_step.engine import Engine

        ts = scene.time_step or TimeStep()
        return Engine(**engine_kwargs(scene, state), contact_time=ts.contact_time,
                      steps_per_contact=ts.steps_per_contact)
