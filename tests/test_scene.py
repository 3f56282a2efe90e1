"""Scenes: TOML round trip, derived quantities, effects, keys, and validation of bad input."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from granxr.scene import Scene, describe_error

REPO = Path(__file__).resolve().parents[1]
SCENES = sorted((REPO / "catalog" / "scenes").glob("*.toml"))

FULL = """
name = "periodic-L60"
seed = 7
[system]
box = 60.0
packing_fraction = 0.30
radius = 0.5
mass = "sphere"
density = 1.0
[initial]
v2 = 25.0
[tracer]
radius = 1.5
v2 = 0.0
[boundary]
kind = "periodic"
[collisions]
normal_restitution = 0.87
tangential_restitution = 0.4
friction = 0.25
contact_duration = 1e-4
[heating]
eta0_sq = 50.0
interval = 0.01
[run]
equilibrate = 20.0
duration = 100.0
sample_every = 0.05
[protocol]
kind = "stationary"
trajectories = 500
decorrelate = 5.0
[time_step]
contact_time = 0.002
steps_per_contact = 50
"""


def base(**sections):
    d = {"system": {"box": 30.0, "packing_fraction": 0.3}, "run": {"duration": 2.0, "sample_every": 0.1}}
    for k, v in sections.items():
        if isinstance(v, dict) and isinstance(d.get(k), dict):
            d[k] = {**d[k], **v}
        else:
            d[k] = v
    return d


def test_contract_layout_round_trip_exact():
    s = Scene.from_toml_string(FULL)
    again = Scene.from_toml_string(s.to_toml())
    assert again == s
    assert again.key == s.key
    assert again.to_toml() == s.to_toml()


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_shipped_scenes_valid_and_round_trip(path):
    s = Scene.from_toml(path)
    assert Scene.from_toml_string(s.to_toml()) == s


def test_particle_number_from_packing_fraction_includes_tracer():
    s = Scene.from_toml_string(FULL)
    # N_b = round((phi L^2 - pi R_s^2) / (pi R_b^2))
    expect = round((0.3 * 3600 - math.pi * 1.5**2) / (math.pi * 0.25))
    assert s.n_particles == expect
    assert s.n_total == expect + 1
    assert abs(s.packing_fraction - 0.3) < 0.5 * math.pi * 0.25 / 3600


def test_masses_and_inertia_laws():
    sph = Scene.model_validate(base(system={"mass": "sphere", "density": 2.0}))
    dsk = Scene.model_validate(base(system={"mass": "disk", "density": 2.0}))
    assert sph.mass_of(0.5) == pytest.approx(2.0 * 4 / 3 * math.pi * 0.125)
    assert dsk.mass_of(0.5) == pytest.approx(2.0 * math.pi * 0.25)
    assert sph.inertia_of(0.5) == pytest.approx(0.4 * sph.mass_of(0.5) * 0.25)
    assert dsk.inertia_of(0.5) == pytest.approx(0.5 * dsk.mass_of(0.5) * 0.25)


def test_effects_follow_sections():
    assert Scene.model_validate(base()).effects == {"collisions", "periodic"}
    assert Scene.model_validate(base(boundary={"kind": "reflecting"})).effects == {"collisions", "walls"}
    assert "restitution" in Scene.model_validate(base(collisions={"normal_restitution": 0.9})).effects
    # e_n = 1 is elastic: no restitution effect, no TC
    fx = Scene.model_validate(base(collisions={"normal_restitution": 1.0, "contact_duration": 1e-3})).effects
    assert fx == {"collisions", "periodic"}
    full = Scene.from_toml_string(FULL).effects
    assert {"friction", "spin", "heating", "tracer", "contact_duration", "restitution"} <= full
    # zero friction or e_s = -1: smooth
    assert "spin" not in Scene.model_validate(base(collisions={"tangential_restitution": 0.4, "friction": 0.0})).effects
    assert "spin" not in Scene.model_validate(base(collisions={"tangential_restitution": -1.0})).effects


def test_key_is_stable_and_sensitive():
    a = Scene.model_validate(base())
    assert a.key == Scene.model_validate(base()).key
    assert a.key != Scene.model_validate(base(seed=1)).key
    assert a.key != a.with_overrides({"simulator": "time-step"}).key
    assert a.key != a.with_overrides({"system.box": 31.0}).key
    assert len(a.key) == 16


def test_key_ignores_the_name_unused_sections_and_explicit_defaults():
    a = Scene.model_validate(base(name="first", heating={"eta0_sq": 1.0, "interval": 0.1}))
    same = [
        a.with_overrides({"name": "renamed"}),                                  # name: not physics
        a.with_overrides({"time_step.contact_time": 0.001}),                    # event-driven ignores it
        a.with_overrides({"time_step.steps_per_contact": 80, "name": "x"}),
        a.with_overrides({"heating.zero_momentum": True}),                      # defaults written out
        a.with_overrides({"protocol.decorrelate": 5.0}),
        a.with_overrides({"protocol.kind": "stationary", "protocol.trajectories": 500}),
        a.with_overrides({"initial.v2": 1.0}),
        a.with_overrides({"initial.v2": 1}),                                    # int of a float default
        a.with_overrides({"boundary.kind": "periodic", "system.radius": 0.5, "system.mass": "sphere"}),
        a.with_overrides({"run.equilibrate": 0.0, "seed": 0, "simulator": "event-driven"}),
        a.with_overrides({"collisions.normal_restitution": 1.0}),              # = absent: elastic, smooth
        # a stationary run reads neither protocol.trajectories nor protocol.decorrelate
        a.with_overrides({"protocol.trajectories": 7, "protocol.decorrelate": 0.5}),
    ]
    for s in same:
        assert s.key == a.key, s.canonical()
    # the scene as written is what is stored (name included), not what is hashed
    assert same[0].canonical()["name"] == "renamed" and same[0].to_json() != a.to_json()


@pytest.mark.parametrize("override", [
    {"seed": 1}, {"simulator": "time-step"}, {"system.box": 31.0}, {"system.radius": 0.4},
    {"system.mass": "disk"}, {"system.density": 2.0}, {"initial.v2": 2.0},
    {"boundary.kind": "reflecting"}, {"collisions.normal_restitution": 0.9},
    {"collisions.tangential_restitution": 0.4}, {"heating.zero_momentum": False},
    {"heating.eta0_sq": 2.0}, {"heating.interval": 0.2}, {"run.equilibrate": 1.0},
    {"run.duration": 3.0}, {"run.sample_every": 0.05}, {"tracer.radius": 1.0},
    {"tracer.radius": 1.0, "tracer.v2": 0.0},
], ids=lambda o: ",".join(o))
def test_key_changes_with_every_physics_field(override):
    a = Scene.model_validate(base(heating={"eta0_sq": 1.0, "interval": 0.1}))
    assert a.with_overrides(override).key != a.key


def test_escape_key_reads_its_protocol_fields():
    esc = Scene.model_validate(base(tracer={"radius": 1.0}, boundary={"kind": "reflecting"},
                                    protocol={"kind": "escape"}))
    assert esc.with_overrides({"protocol.trajectories": 500, "protocol.decorrelate": 5.0}).key == esc.key
    assert esc.with_overrides({"protocol.trajectories": 7}).key != esc.key
    assert esc.with_overrides({"protocol.decorrelate": 1.0}).key != esc.key
    assert esc.with_overrides({"protocol.kind": "stationary"}).key != esc.key


def test_time_step_key_depends_on_its_section():
    from granxr.plugins import Simulator, simulator_class
    from granxr.catalog.keys import keyed, run_key
    from granxr.scene import PHYSICS_SECTIONS

    assert simulator_class("time-step").sections == PHYSICS_SECTIONS | {"time_step"}
    assert simulator_class("event-driven").sections == Simulator.sections == PHYSICS_SECTIONS
    ts = Scene.model_validate(base(simulator="time-step"))
    assert ts.with_overrides({"time_step.contact_time": 0.001}).key != ts.key
    assert ts.with_overrides({"time_step.steps_per_contact": 80}).key != ts.key
    # absent [time_step] means its defaults: written out, they hash the same
    assert ts.with_overrides({"time_step.contact_time": 0.002, "time_step.steps_per_contact": 50}).key == ts.key
    assert "time_step" in keyed(ts.with_overrides({"time_step.contact_time": 0.001}))
    # the key follows the simulator the run uses (name, class or instance)
    cls = simulator_class("time-step")
    ed = Scene.model_validate(base(time_step={"contact_time": 0.001}))
    assert run_key(ed, "time-step") == run_key(ed, cls) == run_key(ed, cls()) == \
        ed.with_overrides({"simulator": "time-step"}).key
    # an unknown simulator reads the default sections
    assert keyed(ed, "nowhere")["simulator"] == "nowhere" and "time_step" not in keyed(ed, "nowhere")


def test_simulator_version_is_not_in_the_key():
    from granxr.plugins import simulator_class
    from granxr.catalog.keys import run_key

    s = Scene.model_validate(base())
    cls = simulator_class("event-driven")
    newer = type("Newer", (cls,), {"version": str(int(cls.version) + 1)})
    assert run_key(s, newer) == run_key(s, cls) == s.key


BAD = [
    (base(system={"radius": -1.0}), "system.radius"),
    (base(system={"box": 0.0}), "system.box"),
    (base(system={"packing_fraction": 0.9}), "system.packing_fraction"),
    (base(system={"packing_fraction": 0.0}), "system.packing_fraction"),
    (base(system={"box": 2.0}), "system.box"),
    (base(system={"n_particles": 10}), "exactly one"),
    (base(collisions={"normal_restitution": 1.2}), "collisions.normal_restitution"),
    (base(collisions={"tangential_restitution": -1.5}), "collisions.tangential_restitution"),
    (base(collisions={"friction": -0.1}), "collisions.friction"),
    (base(run={"duration": 1.0, "sample_every": 2.0}), "run.sample_every"),
    (base(protocol={"kind": "escape"}, boundary={"kind": "reflecting"}), "tracer"),
    (base(protocol={"kind": "escape"}, tracer={"radius": 1.0}), "reflecting"),
    (base(system={"raduis": 0.5}), "system.raduis"),
    (base(colisions={"normal_restitution": 0.5}), "colisions"),
    (base(boundary={"kind": "helical"}), "boundary.kind"),
]


@pytest.mark.parametrize("data,field", BAD, ids=[f for _, f in BAD])
def test_bad_scenes_name_the_field(data, field):
    with pytest.raises(ValueError) as info:
        Scene.model_validate(data)
    assert field in describe_error(info.value)


_number = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6),
                    st.text(max_size=5), st.booleans(), st.none())
_fields = st.sampled_from([
    ("system", "box"), ("system", "packing_fraction"), ("system", "radius"), ("system", "density"),
    ("system", "mass"), ("initial", "v2"), ("tracer", "radius"), ("collisions", "normal_restitution"),
    ("collisions", "tangential_restitution"), ("collisions", "friction"), ("heating", "eta0_sq"),
    ("heating", "interval"), ("run", "duration"), ("run", "sample_every"), ("protocol", "kind"),
    ("boundary", "kind"), ("system", "typo_field"), ("run", "equilibrate"),
])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(changes=st.lists(st.tuples(_fields, _number), min_size=1, max_size=4))
def test_random_scenes_validate_or_raise_valueerror(changes):
    data = base(tracer={"radius": 1.0}, heating={"eta0_sq": 1.0, "interval": 0.1})
    for (section, field), value in changes:
        data.setdefault(section, {})[field] = value
    try:
        s = Scene.model_validate(data)
    except ValueError as exc:
        line = describe_error(exc)
        assert line and "\n" not in line
        return
    # accepted scenes satisfy every documented range
    assert s.system.box > 0 and s.system.radius > 0
    assert 0 < s.packing_fraction <= 0.8
    assert s.run.sample_every <= s.run.duration
    if s.collisions is not None:
        assert 0 <= s.collisions.normal_restitution <= 1


@settings(max_examples=25, deadline=None)
@given(value=st.one_of(st.floats(max_value=0.0), st.floats(min_value=0.8000001), st.just(float("nan"))))
def test_cli_bad_packing_fraction_is_one_line_exit_2(tmp_path_factory, value):
    path = tmp_path_factory.mktemp("scene") / "s.toml"
    path.write_text("[system]\nbox = 30.0\npacking_fraction = 0.3\n[run]\nduration = 1.0\nsample_every = 0.1\n")
    import contextlib
    import io

    from granxr.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(["run", str(path), "--set", f"system.packing_fraction={value!r}".replace("nan", "nan"),
                   "--catalog", str(path.parent / "cat")])
    assert rc == 2
    text = err.getvalue().strip()
    assert text.startswith("granxr: error:") and "\n" not in text and "Traceback" not in text


def test_cli_subprocess_bad_scene_no_traceback(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[system]\nbox = 30.0\npacking_fraction = 0.3\nradius = -1\n[run]\nduration = 1.0\nsample_every = 0.1\n")
    out = subprocess.run([sys.executable, "-m", "granxr.cli", "run", str(path)], capture_output=True, text=True)
    assert out.returncode == 2
    assert out.stderr.strip().count("\n") == 0 and "system.radius" in out.stderr
    assert "Traceback" not in out.stderr
    out = subprocess.run([sys.executable, "-m", "granxr.cli", "run", str(path), "--bogus"], capture_output=True, text=True)
    assert out.returncode == 2 and out.stderr.strip().count("\n") == 0


@pytest.mark.parametrize("radius", [1.5234755619664975e-215, 5e-324, 1e-3])
def test_too_many_particles_from_packing_fraction_is_a_clean_error(radius):
    # found by hypothesis: R_b^2 underflowed to 0 and N_b = phi L^2 / (pi R_b^2) divided by zero
    data = base()
    data["system"]["radius"] = radius
    with pytest.raises(ValueError, match="bath particles, allowed at most 10000000"):
        Scene.model_validate(data)
