"""The circular container (``boundary.kind = "circle"``): a hard circle of diameter
``system.box`` about the box's centre, in both engines.

Physics checked: smooth elastic disks conserve their energy and their angular momentum about
the centre (the wall's force is radial); the contact theorem (the momentum the wall takes per
time and length equals the bulk pressure of the pair virial over the centres' disc); φ over
the disc; the escape protocol ends on the wall."""

from __future__ import annotations

import math

import numpy as np
import pytest

import granxr
from granxr.boundary import make_boundary
from granxr.initial import initial_state
from granxr.plugins import list_simulators
from granxr.scene import Scene

TS = {"time_step.contact_time": 0.01, "time_step.steps_per_contact": 20}


def _scene(sim: str, **over) -> Scene:
    d = {"name": "circle", "seed": 4, "simulator": sim,
         "system": {"box": 30.0, "packing_fraction": 0.25, "radius": 0.5, "mass": "disk"},
         "initial": {"v2": 2.0}, "boundary": {"kind": "circle"},
         "run": {"duration": 1.0, "sample_every": 0.5}}
    sc = Scene.model_validate(d)
    return sc.with_overrides({**(TS if sim == "time-step" else {}), **over})


def _lz(st, mass, box):
    r = st["position"] - 0.5 * box
    v = st["velocity"]
    return float(np.sum(mass * (r[:, 0] * v[:, 1] - r[:, 1] * v[:, 0])))


def test_geometry_of_the_disc():
    b = make_boundary("circle", 10.0)
    assert b.walls and not b.records_images and b.n_walls == 1
    assert b.area() == pytest.approx(math.pi * 25.0) and b.area(1.0) == pytest.approx(math.pi * 16.0)
    assert b.perimeter(1.0) == pytest.approx(2 * math.pi * 4.0)
    pos = np.array([[5.0, 5.0], [9.0, 5.0], [9.5, 9.5]])
    np.testing.assert_allclose(b.gap(pos, 1.0), [4.0, 0.0, 4.0 - math.hypot(4.5, 4.5)])
    assert b.admissible(pos, 1.0).tolist() == [True, True, False]
    c = b.clip(pos, 1.0)
    np.testing.assert_allclose(c[:2], pos[:2])
    assert math.hypot(*(c[2] - 5.0)) == pytest.approx(4.0)
    sc = _scene("event-driven")
    # φ over the disc: N = φ π (L/2)² / (π R²)
    assert sc.n_particles == round(0.25 * math.pi * 15.0**2 / (math.pi * 0.25))
    st = initial_state(sc)
    assert np.all(b.__class__(30.0).gap(st.position, st.radius) >= 0)


@pytest.mark.parametrize("sim,duration,energy_tol", [("event-driven", 50.0, 1e-11), ("time-step", 5.0, 2e-3)])
def test_energy_and_angular_momentum_about_the_centre(sim, duration, energy_tol):
    scene = _scene(sim)
    st = initial_state(scene)
    e = list_simulators()[sim].engine_for(scene, st)
    energy = getattr(e, "energy", e.kinetic_energy)  # soft disks: kinetic + spring energy
    e0 = energy()
    box = scene.system.box
    scale = float(np.sum(st.mass * 0.5 * box * np.hypot(*st.velocity.T)))  # Σ m |r| |v|
    l0 = _lz(e.state(), st.mass, box)
    for t in np.linspace(duration / 5, duration, 5):
        e.run_until(t)
        assert abs(_lz(e.state(), st.mass, box) - l0) < 1e-11 * scale
    assert abs(energy() / e0 - 1) < energy_tol
    assert e.wall_collisions > 50
    s = e.state()
    assert np.all(make_boundary("circle", box).gap(s["position"], st.radius) > -1e-9 * (1 if sim == "event-driven" else 1e7))


@pytest.mark.parametrize("sim,tol", [("event-driven", 0.0), ("time-step", 0.02)])
def test_contact_theorem(sim, tol):
    """P_wall = (wall momentum) / (t · 2π(R_c − R)) equals the virial pressure
    (N T + virial / 2t) / (π (R_c − R)²): the virial theorem of a gas in a circle, whose wall
    force on a disk is radial at distance R_c − R from the centre."""
    scene = _scene(sim, **({"system.packing_fraction": 0.35} if sim == "event-driven" else {}))
    st = initial_state(scene)
    e = list_simulators()[sim].engine_for(scene, st)
    b = make_boundary("circle", scene.system.box)
    R, N = scene.system.radius, len(st.mass)
    T = e.kinetic_energy() / N  # 2D: E = N T
    e.run_until(5.0)
    j0, v0, t0 = e.wall_momentum, e.virial, e.time
    e.run_until(105.0 if sim == "event-driven" else 25.0)
    t = e.time - t0
    p_wall = (e.wall_momentum - j0) / t / b.perimeter(R)
    p_bulk = (N * T + (e.virial - v0) / (2 * t)) / b.area(R)
    z = p_bulk * b.area(R) / (N * T)
    assert z > 1.5  # a dense enough gas that the ideal-gas law would fail
    n_wall = e.wall_collisions
    assert p_wall == pytest.approx(p_bulk, rel=tol + 4.0 / math.sqrt(n_wall) + 0.005)


@pytest.mark.parametrize("sim", ["event-driven", "time-step"])
def test_escape_protocol_ends_on_the_wall(tmp_path, sim):
    scene = _scene(sim, **{"system.box": 20.0, "tracer.radius": 1.5, "tracer.v2": 0.0,
                           "protocol.kind": "escape", "protocol.trajectories": 3,
                           "run.duration": 400.0, "run.sample_every": 0.1})
    ds = granxr.simulate(scene, catalog=tmp_path)
    exits = ds["exit_time"].values
    assert np.all(np.isfinite(exits)) and np.all(exits > 0)
    msd = ds.gran.msd().compute().values  # below the smallest exit time
    msd = msd[np.isfinite(msd)]
    assert msd[-1] > 1.0 and np.all(np.diff(msd[len(msd) // 2:]) > -0.5)  # released from rest, it spreads
    # the last recorded position of each trajectory lies within a step's flight of the wall
    pos = ds["tracer_position"].values  # (trajectory, time, 2)
    last = np.array([p[np.isfinite(p[:, 0])][-1] for p in pos])
    gap = make_boundary("circle", 20.0).gap(last, 1.5)
    assert np.all(gap < 1.0) and np.all(gap > -0.1)


def test_the_analysis_lz_about_the_box_centre_is_conserved(tmp_path):
    """``angular_momentum(about="box")`` of a circle run is the conserved L_z; about the centre of
    mass (which the wall pushes around) it is not."""
    ds = granxr.simulate(_scene("event-driven", **{"run.duration": 30.0, "run.sample_every": 1.0}),
                         catalog=tmp_path)
    box = ds.gran.angular_momentum(about="box")["L_z"].values
    com = ds.gran.angular_momentum()["L_z"].values
    scale = float((ds["mass"] * 0.5 * ds.attrs["box"] * np.hypot(*ds["velocity"].isel(time=0).values.T)).sum())
    assert np.abs(box - box[0]).max() < 1e-11 * scale
    assert np.abs(com - com[0]).max() > 1e-4 * scale
    with pytest.raises(ValueError, match="about: one of 'centre_of_mass', 'box'"):
        ds.gran.angular_momentum(about="origin")
