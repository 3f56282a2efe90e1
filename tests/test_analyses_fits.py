"""Diffusion fits, v^2(t) and the Langevin description (paper eqs. D, lang4, lang5)."""

from __future__ import annotations

import granxr.analyses as A
import numpy as np
import pytest
import xarray as xr
from granxr.analyses import testing


def langevin_tracers(J=1500, T=400, dt=0.02, gamma=1.5, v2_inf=1.0, v2_0=9.0, seed=0):
    """Exact OU velocity updates (per component variance v2_inf/2), positions by trapezoid."""
    rng = np.random.default_rng(seed)
    a = np.exp(-gamma * dt)
    s = np.sqrt(v2_inf / 2 * (1 - a * a))
    v = np.empty((J, T, 2))
    ang = rng.uniform(0, 2 * np.pi, J)
    v[:, 0] = np.sqrt(v2_0) * np.stack([np.cos(ang), np.sin(ang)], -1)
    for t in range(1, T):
        v[:, t] = a * v[:, t - 1] + s * rng.normal(size=(J, 2))
    pos = np.zeros_like(v)
    pos[:, 1:] = np.cumsum(0.5 * (v[:, 1:] + v[:, :-1]) * dt, axis=1)
    return pos + 50.0, v


def test_langevin_fit_recovers_gamma_from_tracers():
    g, dt = 1.5, 0.02
    pos, v = langevin_tracers(gamma=g, dt=dt)
    ds = testing.escape(pos, v, np.full(pos.shape[0], np.nan), dt=dt, box=100.0)
    v2 = A.v2(ds)
    assert v2.dims == ("time",) and v2.attrs["units"] == "length^2/time^2"
    fit = A.langevin_fit(v2)
    assert abs(float(fit["gamma"]) - g) < max(4 * float(fit["gamma_err"]), 0.05 * g)
    assert abs(float(fit["v2_inf"]) - 1.0) < 0.05
    assert abs(float(fit["v2_0"]) - 9.0) < 0.2
    assert float(fit["gamma_err"]) > 0
    assert fit["gamma"].attrs["units"] == "1/time"
    # MSD of the same tracers follows eq. lang5 with the fitted parameters
    m = A.msd(ds)
    theory = A.langevin_msd(m["lag"], fit["gamma"], fit["v2_0"], v2_inf=fit["v2_inf"])
    sel = m["lag"] > 0.1
    np.testing.assert_allclose(m.where(sel, drop=True), theory.where(sel, drop=True), rtol=0.06)


def test_langevin_fit_noisy_curve_vectorised():
    t = np.linspace(0, 5, 300)
    gammas = np.array([0.5, 1.0, 2.0])
    rng = np.random.default_rng(1)
    y = A.langevin_v2(t[None], gammas[:, None], 4.0, 1.0) + rng.normal(scale=0.03, size=(3, 300))
    da = xr.DataArray(y, dims=("tracer_radius", "time"), coords={"time": t, "tracer_radius": [0.25, 0.5, 1.5]})
    fit = A.langevin_fit(da)
    assert fit["gamma"].dims == ("tracer_radius",)
    err = np.abs(fit["gamma"].values - gammas)
    assert (err < 4 * fit["gamma_err"].values).all()
    assert (fit["gamma_err"].values < 0.05 * gammas).all()
    np.testing.assert_allclose(fit["D"].values, fit["v2_inf"].values / (2 * fit["gamma"].values))


def test_langevin_msd_limits():
    g, v0, vinf = 2.0, 3.0, 1.5
    t = np.array([1e-4, 200.0])
    m = A.langevin_msd(t, g, v0, v2_inf=vinf)
    np.testing.assert_allclose(m[0], v0 * t[0] ** 2, rtol=1e-3)
    D = vinf / (2 * g)
    slope = (A.langevin_msd(201.0, g, v0, q=g * vinf) - m[1]) / 1.0
    np.testing.assert_allclose(slope, 4 * D, rtol=1e-9)
    with pytest.raises(ValueError):
        A.langevin_msd(t, g, v0)


def test_diffusion_random_walk_with_error():
    rng = np.random.default_rng(2)
    T, N, dt, D = 2000, 32, 0.1, 0.3
    x = 500 + np.cumsum(rng.normal(scale=np.sqrt(2 * D * dt), size=(T, N, 2)), 0)
    ds = testing.stationary(x, dt=dt, box=1000.0)
    res = A.diffusion(ds)
    d, e = float(res["D"]), float(res["D_err"])
    assert 0 < e < 0.1 * D
    assert abs(d - D) < 4 * e
    assert res["D"].attrs["units"] == "length^2/time"
    assert float(res["t_max"]) == pytest.approx(0.25 * (T - 1) * dt, rel=1e-9)
    fixed = A.diffusion(ds, t_min=1.0, t_max=10.0)
    assert float(fixed["t_min"]) == 1.0 and float(fixed["t_max"]) == 10.0


def test_diffusion_window_stops_before_reflecting_saturation():
    # a tracer trapped in a small reflecting box: MSD saturates at (L - 2R)^2 / 3
    rng = np.random.default_rng(3)
    T, N, L, R = 4000, 8, 4.0, 0.5
    u = np.cumsum(rng.normal(scale=0.1, size=(T, N, 2)), 0)
    lo, hi = R, L - R
    w = hi - lo
    y = np.mod(u, 2 * w)
    x = lo + np.where(y > w, 2 * w - y, y)  # reflected walk in [R, L-R]
    ds = testing.stationary(x, dt=1.0, box=L, radius=R)
    res = A.diffusion(ds)
    m = A.msd(ds)
    sat = (L - 2 * R) ** 2 / 3
    assert float(m.isel(lag=slice(500, 2000)).mean()) == pytest.approx(sat, rel=0.2)
    assert float(m.sel(lag=float(res["t_max"]) - 1.0)) < 0.05 * sat <= float(m.sel(lag=float(res["t_max"])))
    assert abs(float(res["D"]) - 0.1 ** 2 / 2) < 0.15 * 0.005
    assert "reflecting" in res.attrs["window_rule"]


def test_escape_diffusion_matches_langevin_D():
    g, dt = 2.0, 0.05
    pos, v = langevin_tracers(J=1000, T=400, dt=dt, gamma=g, v2_0=1.0, v2_inf=1.0, seed=4)
    ds = testing.escape(pos, v, np.full(pos.shape[0], np.nan), dt=dt, box=100.0)
    res = A.diffusion(ds, t_min=3.0)
    D = 1.0 / (2 * g)
    assert abs(float(res["D"]) - D) < max(4 * float(res["D_err"]), 0.05 * D)


def test_single_tracer_error_from_time_blocks():
    rng = np.random.default_rng(6)
    T, N, D = 8000, 5, 0.2
    x = 500 + np.cumsum(rng.normal(scale=np.sqrt(2 * D), size=(T, N, 2)), 0)
    ds = testing.stationary(x, dt=1.0, box=1000.0, species=["s"] + ["b"] * 4)
    res = A.diffusion(ds, species="s", t_min=1.0, t_max=50.0)
    assert res["D_err"].attrs["n_blocks"] == 8 and "time" in res["D_err"].attrs["long_name"]
    d, e = float(res["D"]), float(res["D_err"])
    assert 0 < e < 0.2 * D and abs(d - D) < 4 * e


def test_heated_free_flight_msd():
    # free particles kicked every dt with per-component variance s^2: eta0^2 = s^2 / dt (PHYSICS.md)
    rng = np.random.default_rng(7)
    J, T, dt, s = 4000, 60, 0.01, 0.3
    v = np.empty((J, T, 2))
    v[:, 0] = rng.normal(size=(J, 2))
    for t in range(1, T):
        v[:, t] = v[:, t - 1] + s * rng.normal(size=(J, 2))
    pos = 50 + np.concatenate([np.zeros((J, 1, 2)), np.cumsum(v[:, :-1] * dt, 1)], 1)
    ds = testing.escape(pos, v, np.full(J, np.nan), dt=dt, box=100.0)
    m = A.msd(ds)
    t = m["lag"].values
    theory = A.heated_free_msd(t, float(A.v2(ds).isel(time=0)), s ** 2 / dt)
    sel = t > 0.1
    np.testing.assert_allclose(m.values[sel], theory[sel], rtol=0.08)
    # the t^3 term matters: pure ballistic v2_0 t^2 is far off at the end
    assert m.values[-1] > 1.5 * float(A.v2(ds).isel(time=0)) * t[-1] ** 2


def test_power_law_exponent():
    eta2 = np.array([0.5, 1.0, 2.0, 4.0, 8.0])
    rng = np.random.default_rng(8)
    y = 3.0 * eta2 ** (2 / 3) * (1 + 0.01 * rng.normal(size=5))
    da = xr.DataArray(np.stack([y, 2 * y]), dims=("e_n", "eta0_sq"),
                      coords={"eta0_sq": eta2, "e_n": [0.87, 0.4]}, attrs={"units": "length^2/time^2"})
    fit = A.power_law(da, "eta0_sq")
    assert fit["exponent"].dims == ("e_n",)
    np.testing.assert_allclose(fit["exponent"].values, 2 / 3, atol=4 * fit["exponent_err"].values.max() + 1e-3)
    np.testing.assert_allclose(fit["prefactor"].values, [3.0, 6.0], rtol=0.03)


def test_langevin_fit_block_errors_match_the_scatter_of_independent_ensembles():
    # six independent ensembles of OU tracers: the spread of their fitted gamma is the honest
    # error; block errors from one dataset must agree with it (the covariance of one v^2 curve,
    # whose points share the trajectories, is several times too small)
    g, dt = 1.5, 0.02
    fits, cov_err = [], []
    for seed in range(6):
        pos, v = langevin_tracers(J=240, T=300, dt=dt, gamma=g, seed=10 + seed)
        ds = testing.escape(pos, v, np.full(pos.shape[0], np.nan), dt=dt, box=100.0)
        fits.append(A.langevin_fit(ds, n_blocks=8))
        cov_err.append(float(A.langevin_fit(A.v2(ds))["gamma_err"]))
    gam = np.array([float(f["gamma"]) for f in fits])
    err = np.array([float(f["gamma_err"]) for f in fits])
    scatter = gam.std(ddof=1)
    assert 0.4 < np.mean(err) / scatter < 2.5, (err, scatter)
    assert np.mean(cov_err) < 0.5 * np.mean(err)
    assert abs(gam.mean() - g) < 4 * scatter / np.sqrt(gam.size)
    assert fits[0]["gamma_err"].attrs["n_blocks"] == 8


def test_release_from_rest_predicted_by_the_equilibrium_vacf():
    # exact OU tracers: v^2(t) after a release from rest equals v2_eq (1 - C(t)^2) with C(t) the
    # VACF measured from releases with equilibrium velocities; eq. lang4 is this with C = e^-gt
    from granxr.analyses import theory

    g, dt, J = 1.2, 0.02, 4000
    t = np.arange(200) * dt
    np.testing.assert_allclose(theory.v2_from_vacf(np.exp(-g * t), 1.0, 0.3),
                               theory.langevin_v2(t, g, 0.3, 1.0), rtol=1e-14)
    _, v_rest = langevin_tracers(J=J, T=200, dt=dt, gamma=g, v2_0=0.0, seed=1)
    _, v_eq = langevin_tracers(J=J, T=200, dt=dt, gamma=g, v2_0=1.0, seed=2)
    c = (v_eq * v_eq[:, :1]).sum(-1).mean(0) / (v_eq[:, 0] ** 2).sum(-1).mean()
    sp2 = (v_rest ** 2).sum(-1)
    v2, se = sp2.mean(0), sp2.std(0) / np.sqrt(J)
    pred = theory.v2_from_vacf(c, 1.0)
    z = (v2 - pred)[1:] / np.hypot(se[1:], 2 * np.abs(c[1:]) / np.sqrt(J))  # v2 and C errors
    assert np.sqrt(np.mean(z**2)) < 2.0 and np.abs(z).max() < 5.0
    assert np.abs(c - np.exp(-g * t)).max() < 5 / np.sqrt(J)
