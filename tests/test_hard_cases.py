"""Hard cases never return garbage: a soft-disk (time-step) run is valid only while its contacts
stay shallow and resolved. A scene whose speeds would drive contacts too deep is refused before
any work, naming ``time_step.contact_time`` and a value that keeps the overlap under the limit;
a run that gets there anyway (a rare fast collision, a drifting elastic energy) stops with a
clear error and leaves nothing in the catalog. The cases that are fine keep running."""

from __future__ import annotations

import math

import numpy as np
import pytest

import granxr
from granxr.cli import main
from granxr.plugins import UnsupportedScene, list_simulators
from granxr.scene import Scene
from granxr.simulators.time_step.engine import Engine, SoftContactError
from granxr.testing import lattice_config

QUICKSTART = "catalog/scenes/quickstart.toml"
FAST = {"simulator": "time-step", "time_step.contact_time": 0.01, "time_step.steps_per_contact": 50,
        "run.equilibrate": 0.0, "run.duration": 2.0}


def _scene(**over) -> Scene:
    return Scene.from_toml(QUICKSTART).with_overrides({**FAST, **over})


@pytest.mark.parametrize("v2", [1e6, 1e4])
def test_time_step_refuses_contacts_that_would_be_too_deep(tmp_path, v2):
    scene = _scene(**{"initial.v2": v2})
    with pytest.raises(UnsupportedScene, match=r"time_step.contact_time = 0.01 lets contacts overlap") as exc:
        granxr.simulate(scene, catalog=tmp_path)
    assert granxr.open_catalog(tmp_path).index.empty
    suggested = float(str(exc.value).rsplit("<= ", 1)[1])
    # a linear spring of half period tau_c overlaps by v tau_c / pi: 0.1 sigma at v = 3 sqrt(<v^2>)
    assert suggested == pytest.approx(0.1 * math.pi / (3 * math.sqrt(v2)), rel=0.1)
    list_simulators()["time-step"]().check(scene.with_overrides({"time_step.contact_time": suggested}))


def test_the_cli_refuses_in_one_line(tmp_path, capsys):
    code = main(["run", QUICKSTART, "--simulator", "time-step", "--catalog", str(tmp_path), "--no-progress",
                 "--set", "initial.v2=1e6", "--set", "time_step.contact_time=0.01"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "time_step.contact_time" in err


def test_a_run_whose_contacts_get_too_deep_stops_and_leaves_nothing(tmp_path, capsys):
    # <v^2> = 88: the estimate (approach speeds up to 3 sqrt(<v^2>)) keeps the overlap at 0.09, so
    # the scene is accepted; about one collision in 200 is faster, and the run meets one
    scene = _scene(**{"initial.v2": 88.0})
    list_simulators()["time-step"]().check(scene)
    with pytest.raises(SoftContactError, match=r"stopped at t ~ [\d.]+: contacts overlap by 0\.1\d*"):
        granxr.simulate(scene, catalog=tmp_path)
    assert granxr.open_catalog(tmp_path).index.empty
    code = main(["run", QUICKSTART, "--catalog", str(tmp_path), "--no-progress",
                 *[a for k, v in {**FAST, "initial.v2": 88.0}.items() for a in ("--set", f"{k}={v}")]])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "overlap by" in err
    assert granxr.open_catalog(tmp_path).index.empty


def test_the_engine_stops_garbage_it_is_given_directly():
    # the case, past the scene check: L ~ 20, phi = 0.3, tau_c = 0.01, <v^2> = 1e4
    pos, vel, L = lattice_config(11, 0.3, seed=2, temperature=0.5e4)
    n = len(pos)
    e = Engine(position=pos, velocity=vel, radius=np.full(n, 0.5), mass=np.ones(n), box=L,
               boundary="periodic", contact_time=0.01, steps_per_contact=50)
    with pytest.raises(SoftContactError, match="overlap by"):
        e.run_until(1.0)


def test_an_elastic_run_whose_energy_drifts_stops():
    pos, vel, L = lattice_config(8, 0.3, seed=3, temperature=2.0)
    n = len(pos)
    kw = dict(position=pos, velocity=vel, radius=np.full(n, 0.5), mass=np.ones(n), box=L,
              boundary="periodic", contact_time=0.01, steps_per_contact=10)
    Engine(**kw).run_until(2.0)  # the default tolerance (1 %) holds at 10 steps per contact
    with pytest.raises(SoftContactError, match="energy of an elastic run changed by"):
        Engine(**kw, energy_tolerance=1e-9).run_until(2.0)
    # a dissipative run is not held to energy conservation
    Engine(**kw, normal_restitution=0.9, energy_tolerance=1e-9).run_until(2.0)


@pytest.mark.parametrize("path", ["catalog/scenes/quickstart.toml", "catalog/scenes/periodic-L60.toml",
                                  "catalog/scenes/reflecting-L60.toml", "catalog/scenes/heated-rough.toml",
                                  "catalog/scenes/escape-Rs1.5.toml"])
def test_the_shipped_scenes_pass_the_time_step_check(path):
    list_simulators()["time-step"]().check(Scene.from_toml(path).with_overrides({"simulator": "time-step"}))


# ----------------------------------------------------------------------------- event-driven
def _min_gap_over_frames(ds):
    """Smallest (distance / contact distance - 1) over all pairs and frames (minimum image)."""
    from granxr.boundary import make_boundary

    bnd = make_boundary(ds.attrs["boundary"], ds.attrs["box"])
    x, r = ds.position.values, ds.radius.values
    sig = r[:, None] + r[None, :]
    iu = np.triu_indices(len(r), 1)
    best = np.inf
    for frame in x[:: max(1, len(x) // 20)]:
        d = bnd.displacement(frame[:, None, :], frame[None, :, :])
        best = min(best, float((np.hypot(d[..., 0], d[..., 1]) / sig)[iu].min() - 1))
    return best


@pytest.mark.parametrize("case,over", [
    ("dense walls", {"boundary.kind": "reflecting", "system.box": 10.0, "system.packing_fraction": 0.78}),
    ("tiny tracer", {"tracer.radius": 0.05}),
    ("dilute", {"system.box": 40.0, "system.packing_fraction": 0.005}),
    ("fast", {"initial.v2": 1e12, "run.duration": 1e-6, "run.sample_every": 1e-7}),
    ("slow", {"initial.v2": 1e-12, "run.duration": 1e6, "run.sample_every": 1e5}),
])
def test_event_driven_hard_cases_stay_exact(tmp_path, case, over):
    """Hard disks that are dense, tiny, dilute, fast or slow: energy conserved to round-off, no
    overlaps, every frame inside the box."""
    base = {"system.box": 12.0, "run.duration": 1.0, "run.sample_every": 0.1, "run.equilibrate": 0.0,
            "initial.v2": 1.0}
    s = Scene.from_toml(QUICKSTART).with_overrides({**base, **over})
    ds = granxr.simulate(s, catalog=tmp_path).load()
    ek = 0.5 * (ds.mass * (ds.velocity**2).sum("spatial")).sum("particle")
    assert float(abs(ek / ek[0] - 1).max()) < 1e-12
    assert _min_gap_over_frames(ds) > -1e-9
    L = s.system.box
    assert np.all((ds.position.values >= 0) & (ds.position.values < L))
    assert int(ds.collisions[-1]) > 0 or case == "dilute"


def test_hard_disks_have_no_time_scale(tmp_path):
    """Elastic hard disks are scale free: at <v^2> = 1e12 the frames at t / 1e6 are those at
    <v^2> = 1 at t (to round-off, over a few collisions per disk before chaos amplifies it)."""
    base = {"system.box": 12.0, "run.equilibrate": 0.0}
    a = granxr.simulate(Scene.from_toml(QUICKSTART).with_overrides(
        {**base, "run.duration": 0.3, "run.sample_every": 0.1}), catalog=tmp_path).load()
    b = granxr.simulate(Scene.from_toml(QUICKSTART).with_overrides(
        {**base, "initial.v2": 25.0 * 1e12, "run.duration": 0.3e-6, "run.sample_every": 0.1e-6}),
        catalog=tmp_path).load()
    assert int(a.collisions[-1]) > a.sizes["particle"]  # more than one collision per disk
    np.testing.assert_array_equal(a.collisions.values, b.collisions.values)
    np.testing.assert_allclose(b.position.values, a.position.values, rtol=0, atol=1e-8)
    np.testing.assert_allclose(b.velocity.values / 1e6, a.velocity.values, rtol=1e-8)


def test_a_tangential_restitution_of_minus_one_changes_no_spin():
    """e_s = -1 (Walton: no tangential impulse) with friction: rough disks keep their spins (to
    the round-off of n x (j_n n)) and the energy, spin included, is conserved."""
    from granxr.simulators.event_driven.engine import Engine as ED

    pos, vel, L = lattice_config(8, 0.3, seed=4)
    n = len(pos)
    w0 = np.random.default_rng(1).normal(size=n)
    e = ED(position=pos, velocity=vel, radius=np.full(n, 0.5), mass=np.ones(n), box=L, boundary="periodic",
           tangential_restitution=-1.0, friction=0.5, inertia=np.full(n, 0.1), spin=w0)
    e0 = e.kinetic_energy()
    e.run_until(5.0)
    assert e.collisions > 100
    np.testing.assert_allclose(e.state()["spin"], w0, rtol=0, atol=1e-12)
    assert abs(e.kinetic_energy() / e0 - 1) < 1e-12


def test_kicks_every_1e_4_heat_as_the_noise_says(tmp_path):
    """Heating kicks every 1e-4 (10^4 per time unit, each re-predicting every disk): an elastic
    heated gas gains <v^2> at 2 eta0^2 (1 - 1/N) per unit time (the mean kick removed)."""
    s = Scene.from_toml(QUICKSTART).with_overrides(
        {"system.box": 10.0, "initial.v2": 1.0, "heating.eta0_sq": 2.0, "heating.interval": 1e-4,
         "run.equilibrate": 0.0, "run.duration": 0.5, "run.sample_every": 0.05})
    ds = granxr.simulate(s, catalog=tmp_path).load()
    n = ds.sizes["particle"]
    v2 = (ds.velocity**2).sum("spatial").mean("particle").values
    rate = np.polyfit(ds.time.values, v2, 1)[0]
    want = 2 * 2.0 * (1 - 1 / n)
    # <v^2> of N disks fluctuates by ~ sqrt(8 eta0^2 t v2 / N) about its mean
    assert rate == pytest.approx(want, rel=4 * math.sqrt(8 * 2.0 * 0.5 * 2.0 / n) / (want * 0.5))


@pytest.mark.slow
def test_long_elastic_runs_keep_their_energy():
    """10^7 collisions (and a re-based clock to t = 10^6 for slow disks): the energy drift of an
    elastic run stays at round-off (benchmarks/event_driven.py --drift: 10^8 and t = 10^7)."""
    from granxr.simulators.event_driven.engine import Engine as ED

    pos, vel, L = lattice_config(37, 0.3, seed=1)
    n = len(pos)
    e = ED(position=pos, velocity=vel, radius=np.full(n, 0.5), mass=np.ones(n), box=L, boundary="periodic")
    e0 = e.kinetic_energy()
    while e.collisions < 10**7:
        e.run_until(e.time + 100.0)
    assert abs(e.kinetic_energy() / e0 - 1) < 1e-11
    pos, vel, L = lattice_config(3, 0.2, seed=5, temperature=1e-4)
    e = ED(position=pos, velocity=vel, radius=np.full(9, 0.5), mass=np.ones(9), box=L, boundary="periodic")
    e0 = e.kinetic_energy()
    e.run_until(1e6)
    assert e.time == 1e6 and e.collisions > 10**4
    assert abs(e.kinetic_energy() / e0 - 1) < 1e-11
