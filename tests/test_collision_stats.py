"""Per-collision statistics summed inside the event-driven kernel (``run.collision_stats``):
the tracer's mean relative velocity change per collision ⟨Δv·v⟩/⟨v²⟩ against the exact
molecular-chaos value −4α/(2 + α), α = m_b/(m_s + m_b) (granxr.theory.nu_per_collision),
and against the paper's uniform angle average ν̃ (which it is not); a run without the option
pays nothing: the same trajectory, no variables."""

from __future__ import annotations

import numpy as np
import pytest

import granxr
from granxr import theory
from granxr.plugins import UnsupportedScene, get_simulator
from granxr.scene import Scene

# one worker runs this file: its module fixtures are made once (pytest-xdist, --dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_collision_stats")

QUICK = "catalog/scenes/quickstart.toml"


def _scene(**over):
    base = {"system.box": 20.0, "run.equilibrate": 2.0, "run.duration": 60.0, "run.sample_every": 5.0,
            "run.collision_stats": True}
    return Scene.from_toml(QUICK).with_overrides({**base, **over})


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Four seeds of the elastic periodic gas with a small tracer (R_s = R_b / 2)."""
    cat = tmp_path_factory.mktemp("stats")
    return [granxr.simulate(_scene(seed=k, **{"tracer.radius": 0.25}), catalog=cat).load() for k in range(4)]


def _ratio(ds, t):
    k = list(ds["type"].values).index(t)
    return float(ds.collision_dv_v[k] / ds.collision_v2[k])


def test_per_collision_velocity_change_is_kinetic_theory(runs):
    granxr.validate(runs[0])
    for t, m_s in (("b", None), ("s", None)):
        vals = np.array([_ratio(ds, t) for ds in runs])
        err = vals.std(ddof=1) / np.sqrt(vals.size)
        ds = runs[0]
        mb = float(ds.mass[1])
        ms = float(ds.mass[0]) if t == "s" else mb
        want = float(theory.nu_per_collision(ms, mb))
        assert abs(vals.mean() - want) < 4 * err + 0.01 * abs(want), (t, vals.mean(), err, want)
        assert err < 0.03 * abs(want)
    # the paper's uniform angle average at the tracer's own rms speeds is far from it
    ds = runs[0]
    ms, mb = float(ds.mass[0]), float(ds.mass[1])
    vb = 5.0
    uniform = theory.nu_tilde(vb * np.sqrt(mb / ms), vb, ms, mb, weighting="uniform")
    tracer = np.mean([_ratio(d, "s") for d in runs])
    assert abs(uniform - tracer) > 0.3, (uniform, tracer)
    counts = np.array([int(d.collision_count[0]) for d in runs])
    assert np.all(counts > 500)


def test_the_option_changes_nothing_else(tmp_path):
    s = _scene(**{"run.duration": 5.0, "run.sample_every": 0.5})
    with_stats = granxr.simulate(s, catalog=tmp_path).load()
    without = granxr.simulate(s.with_overrides({"run.collision_stats": False}), catalog=tmp_path).load()
    np.testing.assert_array_equal(with_stats.position.values, without.position.values)
    np.testing.assert_array_equal(with_stats.velocity.values, without.velocity.values)
    assert "collision_dv_v" not in without and int(with_stats.collision_count.sum()) == 2 * int(
        with_stats.attrs["collisions_recorded"])


def test_escape_runs_keep_them_and_time_step_refuses(tmp_path):
    s = Scene.from_toml("catalog/scenes/escape-Rs1.5.toml").with_overrides(
        {"system.box": 12.0, "run.equilibrate": 1.0, "run.duration": 2.0, "protocol.trajectories": 3,
         "run.collision_stats": True})
    ds = granxr.simulate(s, catalog=tmp_path).load()
    granxr.validate(ds)
    assert list(ds["type"].values) == ["s", "b"] and int(ds.collision_count[0]) > 0
    with pytest.raises(UnsupportedScene, match="collision_stats"):
        get_simulator("time-step", s.with_overrides({"protocol.kind": "stationary", "simulator": "time-step"}))
