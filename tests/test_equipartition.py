"""Equipartition between species, for every engine: heavy tracer-like disks among bath disks share
the kinetic energy, m_h<v_h²> = m_b<v_b²> up to the zero-total-momentum correction (1 − m/M)."""

from __future__ import annotations

import numpy as np
import pytest
from granxr.simulators.event_driven.engine import Engine as EventDriven  # noqa: I001
from granxr.simulators.time_step.engine import Engine as TimeStep

from granxr.boundary import make_boundary
from granxr.initial import place_disks, zero_momenta


def _gas(seed=3, L=26.0, n_heavy=16, r_heavy=1.0, r_b=0.5, phi=0.3):
    rng = np.random.default_rng(seed)
    n_b = int(round((phi * L * L - n_heavy * np.pi * r_heavy**2) / (np.pi * r_b**2)))
    radius = np.r_[np.full(n_heavy, r_heavy), np.full(n_b, r_b)]
    mass = 4 / 3 * np.pi * radius**3
    boundary = make_boundary("periodic", L)
    pos = place_disks(radius, boundary, rng)
    vel = rng.standard_normal((len(radius), 2)) * np.sqrt(1.0 / mass)[:, None]   # T = 1 ...
    vel[:n_heavy] = 0.0                       # ... but the heavy disks start cold: collisions must share it
    vel = zero_momenta(pos, vel, mass, np.ones(len(radius), bool))
    vel -= (mass[:, None] * vel).sum(0) / mass.sum()
    return pos, vel, radius, mass, L, n_heavy


@pytest.mark.parametrize("engine,duration", [(EventDriven, 800.0), (TimeStep, 200.0)], ids=["event-driven", "time-step"])
def test_equipartition_between_species(engine, duration):
    pos, vel, radius, mass, L, nh = _gas()
    kw = {} if engine is EventDriven else {"contact_time": 0.004, "steps_per_contact": 25}
    e = engine(position=pos, velocity=vel, radius=radius, mass=mass, box=L, boundary="periodic", **kw)
    e.run_until(20.0)
    s = e.sample(20.0 + np.arange(1, int(duration / 0.25) + 1) * 0.25)
    ke = 0.5 * mass[None, :] * (s["velocity"] ** 2).sum(-1)          # (frames, N)
    M = mass.sum()
    # per-degree-of-freedom temperature with the momentum constraint removed, frame by frame
    ratio = (ke[:, :nh].mean(1) / (1 - mass[0] / M)) / (ke[:, nh:].mean(1) / (1 - mass[-1] / M))
    blocks = ratio[: len(ratio) // 8 * 8].reshape(8, -1).mean(1)      # heavy-disk KE is slow: blocks
    err = blocks.std(ddof=1) / np.sqrt(len(blocks))
    assert abs(ratio.mean() - 1.0) < 4 * err + 0.01, (ratio.mean(), err)
    assert err < 0.05                                                   # the check has teeth
