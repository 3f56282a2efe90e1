"""VACF (paper eq. c-t), its integral, relaxation time and collision frequency."""

from __future__ import annotations

import granxr.analyses as A
import numpy as np
import tidynamics
from granxr.analyses import testing


def ou_velocities(T, N, gamma, dt, seed=0, drift=(0.0, 0.0)):
    """Exact Ornstein-Uhlenbeck velocities (unit stationary variance per component)."""
    rng = np.random.default_rng(seed)
    a = np.exp(-gamma * dt)
    v = np.empty((T, N, 2))
    v[0] = rng.normal(size=(N, 2))
    for t in range(1, T):
        v[t] = a * v[t - 1] + np.sqrt(1 - a * a) * rng.normal(size=(N, 2))
    return v + np.asarray(drift)


def naive_vacf(v):
    T = v.shape[0]
    ok = np.isfinite(v).all(-1)
    m = np.nanmean(v[ok], axis=0)
    c = np.full(T, np.nan)
    for k in range(T):
        p = (v[k:] * v[: T - k]).sum(-1)
        good = np.isfinite(p)
        c[k] = p[good].mean()
    return (c - (m ** 2).sum()) / (c[0] - (m ** 2).sum())


def test_vacf_matches_tidynamics_and_naive():
    v = ou_velocities(400, 10, gamma=0.5, dt=0.1, seed=1, drift=(0.3, -0.2))
    ds = testing.stationary(np.cumsum(v, 0) * 0.1, v, dt=0.1)
    c = A.vacf(ds)
    assert c.dims == ("lag",) and c.attrs["units"] == "1"
    acf = np.mean([tidynamics.acf(v[:, p]) for p in range(10)], axis=0)
    m2 = (v.reshape(-1, 2).mean(0) ** 2).sum()
    ref = (acf - m2) / (acf[0] - m2)
    np.testing.assert_allclose(c.values, ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(c.values, naive_vacf(v), rtol=1e-10, atol=1e-12)
    assert c.values[0] == 1.0


def test_vacf_decays_as_ou_exponential():
    g, dt = 1.0, 0.05
    v = ou_velocities(4000, 40, gamma=g, dt=dt, seed=2)
    c = A.vacf(testing.stationary(np.cumsum(v, 0) * dt, v, dt=dt))
    t = c["lag"].values
    sel = t < 2.0
    np.testing.assert_allclose(c.values[sel], np.exp(-g * t[sel]), atol=0.03)


def test_vacf_masked_nan():
    v = ou_velocities(200, 5, gamma=0.3, dt=0.1, seed=3)
    v[50:80, 1] = np.nan
    v[:, 4] = np.nan
    c = A.vacf(testing.stationary(np.zeros_like(v), v, dt=0.1))
    np.testing.assert_allclose(c.values, naive_vacf(v), rtol=1e-9, atol=1e-10)


def test_vacf_integral_and_relaxation_time():
    T, dt, w = 400, 0.01, 2 * np.pi
    t = np.arange(T) * dt
    # every particle rotates at angular speed w: v(t0+t).v(t0) = |v|^2 cos(w t), C = cos(w t)
    phase = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ang = w * t[:, None] + phase[None]
    v = np.stack([-np.sin(ang), np.cos(ang)], axis=-1)
    coll = np.arange(T) * 4  # 4 pair collisions per frame
    ds = testing.stationary(np.zeros_like(v), v, dt=dt, collisions=coll)
    c = A.vacf(ds)
    np.testing.assert_allclose(c.values, np.cos(w * t), atol=1e-12)
    ic = A.vacf_integral(c)
    assert ic.attrs["units"] == "time"
    np.testing.assert_allclose(ic.values, np.sin(w * t) / w, atol=2e-4)
    rt = A.relaxation_time(ds, c=c)
    np.testing.assert_allclose(float(rt["tau_r"]), 0.25, atol=1e-4)  # first zero of cos(2 pi t)
    freq = A.collision_frequency(ds)
    np.testing.assert_allclose(float(freq["frequency"]), 2 * 4 / (8 * dt))
    np.testing.assert_allclose(float(freq["tau_c"]), 8 * dt / 8)
    np.testing.assert_allclose(float(rt["collisions"]), 0.25 * 100.0, rtol=1e-3)


def test_relaxation_time_never_zero_is_nan():
    v = np.ones((20, 3, 2))
    v[:, :, 1] = np.linspace(1, 2, 20)[:, None]
    c = A.vacf(testing.stationary(np.zeros_like(v), v))
    c = c.where(c["lag"] < 0) * 0 + 1.0  # C = 1 everywhere
    assert np.isnan(float(A.relaxation_time(testing.stationary(np.zeros_like(v), v), c=c)["tau_r"]))


def test_escape_collision_frequency():
    J, T, dt = 4, 50, 0.1
    pos = np.zeros((J, T, 2))
    coll = np.tile(np.arange(T, dtype=float) * 2, (J, 1))  # 2 collisions per frame = 20 / time
    for j, f in enumerate([10, 20, 30, 50]):
        pos[j, f:] = np.nan
        coll[j, f:] = np.nan
    ds = testing.escape(pos, pos, [1.0, 2.0, 3.0, np.nan], dt=dt, collisions=coll)
    np.testing.assert_allclose(float(A.collision_frequency(ds)["frequency"]), 20.0)
