"""The escape protocol in a heated gas (paper sec. IV.B): releases must not disturb the steady state.

A heated tracer's steady ⟨v_s²⟩ is set by the balance of kicks and collisional losses, far above
equipartition with the bath for a heavy tracer (the acceleration noise is mass independent). The
protocol therefore carries the tracer's own velocity into each release and never rescales the
bath: the bath ⟨v²⟩ over the releases equals that of a stationary heated run of the same scene,
and the tracer starts from the ⟨v_s²⟩ that the stationary run measures. Resetting the tracer to
equipartition and pushing the difference into the bath (an elastic-run device) pumps the bath by
~m_s/(N m_b) of its energy per release and starts every trajectory from the wrong state.
"""

from __future__ import annotations

import numpy as np
import pytest

import granxr
from granxr.scene import Scene

HEATED = {"name": "heated-tracer", "seed": 5,
          "system": {"box": 16.0, "packing_fraction": 0.3, "radius": 0.5},
          "initial": {"v2": 12.0}, "boundary": {"kind": "reflecting"},
          "tracer": {"radius": 1.5},
          "collisions": {"normal_restitution": 0.9, "contact_duration": 1e-4},
          "heating": {"eta0_sq": 20.0, "interval": 0.01},
          "run": {"equilibrate": 20.0, "duration": 400.0, "sample_every": 0.5}}


def test_heated_releases_start_from_the_heated_steady_state(tmp_path):
    stat = granxr.simulate(Scene.model_validate(HEATED), catalog=tmp_path)
    v2 = (stat.velocity**2).sum("spatial")
    v2_b = float(v2.where(stat.species == "b").mean())
    v2_s = float(v2.isel(particle=int(np.flatnonzero(stat.species.values == "s")[0])).mean())
    # a heavy heated tracer (m_s = 27 m_b) is nowhere near equipartition (v_b^2 / 27)
    assert v2_s > 0.3 * v2_b

    esc = dict(HEATED, seed=6, protocol={"kind": "escape", "trajectories": 60, "decorrelate": 2.0},
               run={"equilibrate": 20.0, "duration": 10.0, "sample_every": 0.1})
    ds = granxr.simulate(Scene.model_validate(esc), catalog=tmp_path)
    # the bath keeps its steady temperature over the releases (instantaneous <v^2> of ~90 disks
    # fluctuates by ~10 %: compare the mean over 60 releases, and the last one loosely)
    assert ds.attrs["bath_v2_mean"] == pytest.approx(v2_b, rel=0.05)
    assert ds.attrs["bath_v2_last"] == pytest.approx(v2_b, rel=0.3)
    # the tracer starts from its own heated state: <|v_s(0)|^2> over the releases against the
    # stationary run's time average (errors: ~60 and ~200 independent samples of an exponential)
    v0 = float((ds.tracer_velocity.isel(time=0) ** 2).sum("spatial").mean())
    assert v0 == pytest.approx(ds.attrs["tracer_v2_release"], rel=1e-12)
    err = v2_s * np.hypot(1 / np.sqrt(60), 1 / np.sqrt(200))
    assert abs(v0 - v2_s) < 4 * err, (v0, v2_s, err)
    # and no release is from rest or from equipartition: the speeds are carried, not drawn
    v0s = (ds.tracer_velocity.isel(time=0) ** 2).sum("spatial").values
    assert np.all(v0s > 0)


def test_explicit_release_velocity_in_a_heated_gas(tmp_path):
    """``tracer.v2`` still sets the release (here: from rest), and the bath is not rescaled."""
    esc = dict(HEATED, seed=7, tracer={"radius": 1.5, "v2": 0.0},
               protocol={"kind": "escape", "trajectories": 20, "decorrelate": 2.0},
               run={"equilibrate": 20.0, "duration": 5.0, "sample_every": 0.1})
    ds = granxr.simulate(Scene.model_validate(esc), catalog=tmp_path)
    np.testing.assert_array_equal(ds.tracer_velocity.isel(time=0).values, 0.0)
    assert ds.attrs["tracer_v2_release"] == 0.0
    # the tracer heats up from rest: its v^2 grows at first at the kick rate 2 eta0^2 t
    v2 = (ds.tracer_velocity**2).sum("spatial").mean("trajectory", skipna=True)
    early = float(v2.sel(time=0.2, method="nearest"))
    assert 0 < early < 4 * 2 * HEATED["heating"]["eta0_sq"] * 0.2
