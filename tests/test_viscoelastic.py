"""Viscoelastic disks (``collisions.viscoelastic = δ``): the normal restitution of
Brilliantov & Pöschel, e_n(g) = 1 − C1 δ g^{1/5} + C2 δ² g^{2/5} (C1 = 1.15344,
C2 = 0.79826) at the normal impact speed g, clipped to [0, 1], in the event-driven engine.

Physics checked: single pair and wall collisions reverse g into e_n(g) g exactly; a
homogeneously cooling dilute gas follows T ∝ t^{−5/3} at late times where a constant e_n
gives Haff's t^{−2}; the time-step engine, which has no such force, refuses the field in one
line, on the command line too."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from granxr.boundary import make_boundary
from granxr.initial import place_disks
from granxr.plugins import UnsupportedScene, get_simulator
from granxr.scene import Collisions, Scene
from granxr.simulators.event_driven.engine import Engine

C1, C2 = 1.15344, 0.79826


def e_n(delta, g):
    u = delta * g ** 0.2
    return min(max(1 - C1 * u + C2 * u * u, 0.0), 1.0)


@pytest.mark.parametrize("delta,g", [(0.1, 2.0), (0.3, 0.05), (0.5, 7.0), (1.0, 10.0)])
def test_pair_and_wall_collisions_follow_e_n_of_g(delta, g):
    law = Collisions(viscoelastic=delta)
    # head-on pair, equal masses: relative normal speed g → e_n(g) g
    e = Engine(position=[[5.0, 5.0], [8.0, 5.0]], velocity=[[g / 2, 0.0], [-g / 2, 0.0]], radius=[0.5, 0.5],
               mass=[1.0, 1.0], box=20.0, boundary="reflecting", collisions=law)
    e.run_until(3.0 / g)
    assert e.collisions == 1
    v = e.state()["velocity"]
    assert (v[1, 0] - v[0, 0]) / g == pytest.approx(e_n(delta, g), rel=1e-13, abs=1e-15)
    # a disk into the wall at x = L: the wall takes 1 + e_n(g) times its momentum
    w = Engine(position=[[18.0, 5.0]], velocity=[[g, 0.3]], radius=[0.5], mass=[2.0], box=20.0,
               boundary="reflecting", collisions=law)
    w.run_until(2.0 / g)
    assert w.wall_collisions == 1
    assert -w.state()["velocity"][0, 0] / g == pytest.approx(e_n(delta, g), rel=1e-13, abs=1e-15)
    assert w.wall_momentum == pytest.approx(2.0 * g * (1 + e_n(delta, g)), rel=1e-13)
    assert w.state()["velocity"][0, 1] == 0.3  # smooth: the tangential velocity is kept


def test_e_n_clipped_and_one_law_at_a_time():
    assert e_n(1.0, 10.0) == 1.0  # the quadratic passes 1 beyond δ g^{1/5} = C1 / C2
    with pytest.raises(ValueError, match="viscoelastic replaces normal_restitution"):
        Collisions(viscoelastic=0.1, normal_restitution=0.9)
    with pytest.raises(ValueError):
        Collisions(viscoelastic=-0.1)
    c = Collisions(viscoelastic=0.2)
    assert c.inelastic and c.kernel_law()["viscoelastic"] == 0.2 and c.kernel_law()["normal_restitution"] is None
    assert Collisions(viscoelastic=0.0).kernel_law()["viscoelastic"] is None  # δ = 0: elastic


def _cooling(law: dict, seed: int, n: int = 400, phi: float = 0.05):
    R = 0.5
    L = math.sqrt(n * math.pi * R * R / phi)
    rng = np.random.default_rng(seed)
    pos = place_disks(np.full(n, R), make_boundary("periodic", L), rng)
    vel = rng.standard_normal((n, 2))
    vel -= vel.mean(0)
    vel /= math.sqrt((vel ** 2).sum() / n / 2)  # T = 1 (m = 1; 2D: E / N = T)
    e = Engine(position=pos, velocity=vel, radius=np.full(n, R), mass=np.ones(n), box=L, boundary="periodic",
               collisions=Collisions(**law))
    ts = np.geomspace(1.5e3, 2e4, 8)
    T = []
    for t in ts:
        e.run_until(t)
        T.append(e.kinetic_energy() / n)
    return float(np.polyfit(np.log(ts), np.log(T), 1)[0])


@pytest.mark.slow
def test_cooling_gas_follows_t_to_the_minus_five_thirds():
    """Haff's law with e_n(g): dT/dt ∝ −(1 − e_n²) ω T ∝ −δ T^{1/10} T^{1/2} T gives T ∝ t^{−5/3};
    a constant e_n gives T ∝ t^{−2}. Late times (t = 1.5·10³ … 2·10⁴, T down by 10³…10⁵), a
    dilute gas (φ = 0.05, 400 disks) that stays homogeneous, two seeds each."""
    visco = [_cooling({"viscoelastic": 0.1}, s) for s in (1, 2)]
    const = [_cooling({"normal_restitution": 0.9}, s) for s in (1, 2)]
    assert np.mean(visco) == pytest.approx(-5 / 3, abs=0.06)
    assert np.mean(const) == pytest.approx(-2.0, abs=0.06)


def _scene(sim: str) -> Scene:
    return Scene.model_validate({"name": "visco", "simulator": sim, "system": {"box": 20.0, "packing_fraction": 0.2},
                                 "collisions": {"viscoelastic": 0.2},
                                 "run": {"duration": 1.0, "sample_every": 0.5}})


def test_time_step_refuses_it_in_one_line(tmp_path):
    get_simulator("event-driven", _scene("event-driven"))  # accepted
    with pytest.raises(UnsupportedScene, match=r"does not read collisions\.viscoelastic"):
        get_simulator("time-step", _scene("time-step"))
    f = tmp_path / "visco.toml"
    f.write_text('name = "visco"\nsimulator = "time-step"\n[system]\nbox = 20.0\npacking_fraction = 0.2\n'
                 '[collisions]\nviscoelastic = 0.2\n[run]\nduration = 1.0\nsample_every = 0.5\n')
    out = subprocess.run([sys.executable, "-m", "granxr.cli", "run", str(f), "--catalog", str(tmp_path / "cat")],
                         capture_output=True, text=True)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "collisions.viscoelastic" in lines[0], out.stderr
