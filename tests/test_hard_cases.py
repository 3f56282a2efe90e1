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
