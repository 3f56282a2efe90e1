"""Boundaries as values (granxr.boundary): each kind's numpy kernels, and the physics of the channel
(periodic in x, walls at y = 0 and L) in both engines: x momentum conserved exactly while the
walls reverse y momentum, crossings counted only along x, and the contact theorem at the walls
(the pressure the walls feel equals the bulk pressure from the pair virial)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from granxr.boundary import BOUNDARIES, make_boundary
from granxr.initial import initial_state
from granxr.plugins import list_simulators
from granxr.scene import Scene


def test_each_kind_closes_the_axes_it_says():
    L = 10.0
    a, b = np.array([9.5, 9.5]), np.array([0.5, 0.5])
    want = {"periodic": [-1.0, -1.0], "reflecting": [9.0, 9.0], "channel": [-1.0, 9.0], "circle": [9.0, 9.0]}
    assert set(BOUNDARIES) == set(want)
    for kind, d in want.items():
        bnd = make_boundary(kind, L)
        np.testing.assert_allclose(bnd.displacement(a, b), d)
        per = np.array(bnd.periodic)
        np.testing.assert_allclose(bnd.wrap(np.array([10.5, -0.5])), np.where(per, [0.5, 9.5], [10.5, -0.5]))
        lo, hi = bnd.admissible_centre(0.5)
        np.testing.assert_allclose(lo, np.where(per, 0.0, 0.5))
        np.testing.assert_allclose(hi, np.where(per, L, L - 0.5))
        assert bnd.effects - {"circle"} == ({"periodic"} if per.any() else set()) | ({"walls"} if not per.all() else set())
        assert bnd.kernel_axes == tuple(True if p else None for p in per)
        if bnd.records_images:
            np.testing.assert_allclose(bnd.unwrap(np.array([1.0, 2.0]), np.array([2, 0])), [21.0, 2.0])
    with pytest.raises(ValueError, match="allowed: periodic, reflecting, channel, circle"):
        make_boundary("helical", L)


def _channel(simulator: str, **over) -> Scene:
    d = {"name": "channel", "seed": 5, "simulator": simulator,
         "system": {"box": 30.0, "packing_fraction": 0.2, "radius": 0.5, "mass": "disk"},
         "initial": {"v2": 2.0}, "boundary": {"kind": "channel"},
         "run": {"duration": 1.0, "sample_every": 0.5}}
    return Scene.model_validate(d).with_overrides(over) if over else Scene.model_validate(d)


@pytest.mark.parametrize("sim,duration,energy_tol", [("event-driven", 100.0, 1e-11), ("time-step", 10.0, 2e-3)])
def test_channel_conserves_x_momentum_and_energy(sim, duration, energy_tol):
    over = {"time_step.contact_time": 0.01, "time_step.steps_per_contact": 20} if sim == "time-step" else {}
    scene = _channel(sim, **over)
    st = initial_state(scene)
    e = list_simulators()[sim].engine_for(scene, st)
    m = st.mass[:, None]
    energy = getattr(e, "energy", e.kinetic_energy)  # soft disks: kinetic + spring energy
    e0 = energy()
    p_y = []
    for t in np.linspace(duration / 10, duration, 10):
        e.run_until(t)
        s = e.state()
        p = (m * s["velocity"]).sum(0)
        p_y.append(p[1])
        assert abs(p[0]) < 1e-10  # periodic along x: no external force, P_x = 0 stays 0
        assert np.all(s["image"][:, 1] == 0)  # walls along y: no crossings
    assert abs(energy() / e0 - 1) < energy_tol
    assert np.abs(s["image"][:, 0]).max() > 0  # disks did cross the periodic ends
    assert np.std(p_y) > 0.3 * math.sqrt(len(m))  # the walls reverse y momentum
    assert e.wall_collisions > 0


def test_channel_walls_feel_the_bulk_pressure():
    """Contact theorem: the wall collision rate per unit wall length of an equilibrium gas is
    n_c sqrt(kT / 2 pi m) with P = n_c kT (n_c the contact density), so P_wall = rate / (2L) *
    sqrt(2 pi m kT); the bulk pressure is n kT Z with Z = 1 + virial / (2 E t) from the pair
    collisions and n = N / (L (L - 2R)) (the centres' accessible area). They must agree."""
    scene = _channel("event-driven")
    st = initial_state(scene)
    e = list_simulators()["event-driven"].engine_for(scene, st)
    m, L, R, N = float(st.mass[0]), scene.system.box, scene.system.radius, len(st.mass)
    kT = 0.5 * m * scene.initial.v2
    e.run_until(20.0)
    w0, v0, t0 = e.wall_collisions, e.virial, e.time
    e.run_until(420.0)
    t = e.time - t0
    walls = e.wall_collisions - w0
    p_wall = walls / t / (2 * L) * math.sqrt(2 * math.pi * m * kT)
    z = 1 + (e.virial - v0) / (2 * N * kT * t)
    p_bulk = N / (L * (L - 2 * R)) * kT * z
    assert z > 1.4  # a dense enough gas that an ideal-gas answer would fail
    assert p_wall == pytest.approx(p_bulk, rel=3.0 / math.sqrt(walls) + 0.01)
