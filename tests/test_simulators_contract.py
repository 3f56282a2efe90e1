"""Contract suite run over every registered simulator: schema, only the variables the effects
produce, provenance attrs, bit-identical reproducibility, protocol semantics."""

from __future__ import annotations

import json

import numpy as np
import pytest

import granxr
from granxr import schema
from granxr.boundary import make_boundary
from granxr.plugins import list_simulators
from granxr.protocols import engine_spec
from granxr.scene import Scene

SIMULATORS = sorted(list_simulators())


def _scene(**over) -> Scene:
    d = {"name": "contract", "seed": 3,
         "system": {"box": 12.0, "packing_fraction": 0.3, "radius": 0.5},
         "initial": {"v2": 4.0},
         "run": {"equilibrate": 0.5, "duration": 2.0, "sample_every": 0.1}}
    return Scene.model_validate(d).with_overrides(over) if over else Scene.model_validate(d)


CASES = {
    "elastic-periodic": {},
    "elastic-walls": {"boundary.kind": "reflecting"},
    "inelastic-tc": {"collisions.normal_restitution": 0.8, "collisions.contact_duration": 1e-3},
    "rough-walls": {"boundary.kind": "reflecting", "collisions.normal_restitution": 0.87,
                    "collisions.tangential_restitution": 0.4, "collisions.friction": 0.25,
                    "collisions.contact_duration": 1e-4},
    "heated-tracer": {"collisions.normal_restitution": 0.9, "collisions.contact_duration": 1e-4,
                      "heating.eta0_sq": 5.0, "heating.interval": 0.01, "tracer.radius": 1.5},
    "elastic-channel": {"boundary.kind": "channel"},
    "rough-heated-channel": {"boundary.kind": "channel", "collisions.normal_restitution": 0.87,
                             "collisions.tangential_restitution": 0.4, "collisions.friction": 0.25,
                             "collisions.contact_duration": 1e-4, "heating.eta0_sq": 5.0,
                             "heating.interval": 0.01},
}

EXPECTED_VARS = {"position", "velocity", "radius", "mass", "collisions"}


PAIRS = [(sim, name, _scene(**over, simulator=sim)) for sim in SIMULATORS for name, over in CASES.items()]


@pytest.mark.parametrize("sim,case,scene", PAIRS, ids=[f"{a}-{b}" for a, b, _ in PAIRS])
def test_stationary_contract(tmp_path, sim, case, scene):
    from granxr.plugins import UnsupportedScene

    if not scene.effects <= list_simulators()[sim].supports:
        # a scene asking for an effect the simulator lacks is refused before any work
        with pytest.raises(UnsupportedScene, match="does not support"):
            granxr.simulate(scene, catalog=tmp_path)
        assert granxr.open_catalog(tmp_path).index.empty
        return
    ds = granxr.simulate(scene, catalog=tmp_path)
    schema.validate(ds)
    want = set(EXPECTED_VARS)
    if "periodic" in scene.effects:
        want.add("image")
    if "spin" in scene.effects:
        want.add("spin")
    assert set(ds.data_vars) == want, f"{case}: variables must follow the effects"
    assert ds.sizes["time"] == scene.run.n_frames and ds.sizes["particle"] == scene.n_total
    np.testing.assert_allclose(ds.time.values, np.arange(scene.run.n_frames) * scene.run.sample_every)
    a = ds.attrs
    assert json.loads(a["scene"]) == scene.canonical() and a["seed"] == scene.seed
    assert a["simulator"] == sim and a["simulator_version"] and a["granxr_version"] == granxr.__version__
    pos = ds.position.values
    L = scene.system.box
    assert np.all((pos >= 0) & (pos < L))
    walled = ~make_boundary(scene.boundary.kind, L).axes
    if walled.any():  # no centre nearer to a wall than its radius (less the simulator's overlap)
        r = ds.radius.values[None, :, None] * (1 - list_simulators()[sim].max_overlap) - 1e-12
        p = pos[..., walled]
        assert np.all(p >= r) and np.all(p <= L - r)
    if "image" in ds:  # crossings only along periodic axes
        assert np.all(ds.image.values[..., walled] == 0)
    coll = ds.collisions.values
    assert coll[0] >= 0 and np.all(np.diff(coll) >= 0) and coll[-1] > 0
    if "tracer" in scene.effects:
        assert list(ds.species.values[:1]) == ["s"] and set(ds.species.values[1:]) == {"b"}
        assert ds.radius.values[0] == scene.tracer.radius


@pytest.mark.parametrize("sim", SIMULATORS)
def test_bit_identical_reproducibility(tmp_path, sim):
    s = _scene(simulator=sim, **CASES["heated-tracer"]) if "heating" in list_simulators()[sim].supports \
        else _scene(simulator=sim)
    a = granxr.simulate(s, catalog=tmp_path / "a").load()
    b = granxr.simulate(s, catalog=tmp_path / "b").load()
    for name in a.data_vars:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    c = granxr.simulate(s.with_overrides({"seed": s.seed + 1}), catalog=tmp_path / "c").load()
    assert not np.array_equal(a.position.values, c.position.values)


ESCAPE = [sim for sim in SIMULATORS if "escape" in list_simulators()[sim].protocols]


@pytest.mark.parametrize("sim,boundary", [(sim, b) for sim in ESCAPE for b in ("reflecting", "channel")])
def test_escape_contract(tmp_path, sim, boundary):
    s = _scene(simulator=sim, **{"boundary.kind": boundary, "tracer.radius": 1.0, "tracer.v2": 9.0,
                                 "protocol.kind": "escape", "protocol.trajectories": 6,
                                 "protocol.decorrelate": 0.5, "run.duration": 30.0})
    ds = granxr.simulate(s, catalog=tmp_path)
    schema.validate(ds)
    assert set(ds.data_vars) == {"tracer_position", "tracer_velocity", "tracer_collisions", "exit_time"}
    assert ds.sizes["trajectory"] == 6
    p = ds.tracer_position.values
    L, R = s.system.box, s.tracer.radius
    np.testing.assert_array_equal(p[:, 0], np.full((6, 2), L / 2))   # released at the centre
    exit_time = ds.exit_time.values
    t = ds.time.values
    assert np.isfinite(exit_time).sum() >= 3    # a fast tracer in a small box exits
    for j in range(6):
        alive = np.isfinite(p[j, :, 0])
        if np.isfinite(exit_time[j]):
            assert not alive[t > exit_time[j]].any() and alive[t <= exit_time[j]].all()
        else:
            assert alive.all()
        # never beyond a wall while followed
        r = R * (1 - list_simulators()[sim].max_overlap) - 1e-12
        walled = ~make_boundary(boundary, L).axes
        q = p[j, alive][:, walled]
        assert np.all(q >= r) and np.all(q <= L - r)
        n = ds.tracer_collisions.values[j, alive]
        assert n[0] == 0 and np.all(np.diff(n) >= 0)
    # initial speeds drawn with <v_s^2(0)> = 9 (6 draws: loose bound, exact centre start)
    v0 = ds.tracer_velocity.values[:, 0]
    assert 0.5 < np.mean((v0**2).sum(1)) < 40


def test_escape_releases_keep_the_bath_temperature(tmp_path):
    # a heavy tracer (m_s = 27 m_b) released from rest takes ~its equipartition energy from the
    # bath on every release; the protocol gives it back by rescaling the bath, so after 40
    # releases the elastic bath has the temperature it started with and the tracer reaches
    # equipartition, m_s <v_s^2> = m_b <v_b^2>, before it escapes
    s = _scene(**{"boundary.kind": "reflecting", "tracer.radius": 1.5, "tracer.v2": 0.0,
                  "protocol.kind": "escape", "protocol.trajectories": 40,
                  "protocol.decorrelate": 0.5, "run.duration": 8.0, "system.box": 16.0})
    ds = granxr.simulate(s, catalog=tmp_path)
    first, last = ds.attrs["bath_v2_first"], ds.attrs["bath_v2_last"]
    assert last == pytest.approx(first, rel=1e-6)
    assert first == pytest.approx(s.initial.v2, rel=0.02)
    v = ds.tracer_velocity.where(ds.time >= 3.0)  # 1/(2 gamma) ~ 0.5: relaxed by t = 3
    v2s = float((v**2).sum("spatial", skipna=False).mean(skipna=True))
    ratio = ds.attrs["tracer_mass"] * v2s / (ds.attrs["bath_mass"] * first)
    assert ratio == pytest.approx(1.0, abs=0.25)


def test_simulate_reruns_a_run_of_an_older_simulator_version(tmp_path):
    import json

    s = _scene()
    ds = granxr.simulate(s, catalog=tmp_path)
    meta_path = tmp_path / "runs" / f"{s.key}.zarr" / "zarr.json"
    meta = json.loads(meta_path.read_text())
    current = meta["attributes"]["simulator_version"]
    meta["attributes"]["simulator_version"] = "0"  # as if made by an older engine
    meta_path.write_text(json.dumps(meta))
    ds2 = granxr.simulate(s, catalog=tmp_path)
    assert ds2.attrs["simulator_version"] == current
    np.testing.assert_array_equal(ds2.position.values, ds.position.values)  # same scene + seed


ENGINE_SIMS = [sim for sim in SIMULATORS if hasattr(list_simulators()[sim], "engine_for")]


@pytest.mark.parametrize("sim", ENGINE_SIMS)
def test_engine_follows_the_engine_protocol(sim):
    """Every simulator run by the shared protocols returns an engine with the engine API
    (granxr.protocols.Engine): the members exist, the methods take the protocol's parameters,
    and a run advances time and samples frames of the documented shapes."""
    import inspect

    from granxr.initial import initial_state
    from granxr.protocols import Engine

    scene = _scene(simulator=sim, **{"boundary.kind": "reflecting"})
    state = initial_state(scene)
    engine = list_simulators()[sim].engine_for(scene, state)
    assert isinstance(engine, Engine)
    for name in ("run_until", "sample", "state", "set_state"):
        want = list(inspect.signature(getattr(Engine, name)).parameters)[1:]
        got = list(inspect.signature(getattr(engine, name)).parameters)
        assert got[:len(want)] == want, (sim, name, got)
    n = len(state.radius)
    engine.run_until(0.5)
    assert engine.time == pytest.approx(0.5, abs=0.01) and engine.collisions > 0
    s = engine.sample(np.array([0.6, 0.7]))
    assert s["position"].shape == (2, n, 2) and s["velocity"].shape == (2, n, 2)
    assert s["collisions"].shape == (2,) and s["particle_collisions"].shape == (2, n)
    st = engine.state()
    assert st["position"].shape == (n, 2)
    engine.set_state(st["position"], -st["velocity"])
    np.testing.assert_array_equal(engine.state()["velocity"], -st["velocity"])


@pytest.mark.parametrize("sim", ENGINE_SIMS)
def test_collision_law_reaches_the_kernels_by_name(sim):
    """The scene's [collisions] fields are the kernels' Law record, field by field (so a new law
    is its field in the scene and its rule in the kernels); absent effects are None, and the
    scene path gives the same trajectory as the engine's literal keywords."""
    from granxr.initial import initial_state
    from granxr.scene import Collisions
    from granxr.simulators import _kernel_parts as KP

    assert KP.Law._fields == tuple(Collisions.model_fields) == tuple(Collisions().kernel_law())
    over = {"collisions.normal_restitution": 0.87, "collisions.tangential_restitution": 0.4,
            "collisions.friction": 0.25, "collisions.contact_duration": 1e-4}
    scene = _scene(simulator=sim, **over)
    state = initial_state(scene)
    engine = list_simulators()[sim].engine_for(scene, state)
    law = engine._law if hasattr(engine, "_law") else engine._contact.law
    assert law == KP.Law(0.87, 0.4, 0.25, 1e-4, None)
    elastic = list_simulators()[sim].engine_for(_scene(simulator=sim), initial_state(_scene(simulator=sim)))
    assert (elastic._law if hasattr(elastic, "_law") else elastic._contact.law) == KP.Law(None, None, None, None, None)
    spec = engine_spec(scene, state)
    assert spec.heating is scene.heating and spec.law == scene.collisions.kernel_law()  # one record, from the scene
    kw = dict(position=spec.position, velocity=spec.velocity, radius=spec.radius, mass=spec.mass, box=spec.box,
              boundary=spec.boundary, inertia=spec.inertia, spin=spec.spin, seed=spec.seed)
    cls = type(engine)
    extra = {"contact_time": engine.contact_time, "steps_per_contact": engine.steps_per_contact} \
        if hasattr(engine, "contact_time") else {}
    literal = cls(**kw, **extra, normal_restitution=0.87, tangential_restitution=0.4, friction=0.25,
                  contact_duration=1e-4)
    a = engine.sample(np.array([0.3, 0.6]))
    b = literal.sample(np.array([0.3, 0.6]))
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    with pytest.raises(ValueError, match="not both"):
        cls(**kw, **extra, collisions=scene.collisions, normal_restitution=0.5)
