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
    assert v2.dims == ("time",) and v2.attrs["dimensionality"] == "length^2/time^2"
    fit = A.langevin_fit(v2)
    assert abs(float(fit["gamma"]) - g) < max(4 * float(fit["gamma_err"]), 0.05 * g)
    assert abs(float(fit["v2_inf"]) - 1.0) < 0.05
    assert abs(float(fit["v2_0"]) - 9.0) < 0.2
    assert float(fit["gamma_err"]) > 0
    assert fit["gamma"].attrs["dimensionality"] == "1/time"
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
    assert res["D"].attrs["dimensionality"] == "length^2/time"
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
    # free particles kicked every dt with per-component variance s^2: eta0^2 = s^2 / dt (white noise)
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
    from granxr import theory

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


# ---------------------------------------------------------------- fixed-parameter Langevin fits
def noisy_lang4(gammas=(0.5, 1.0, 2.0), v2_0=4.0, v2_inf=1.0, noise=0.03, seed=1):
    t = np.linspace(0, 5, 300)
    g = np.asarray(gammas)
    rng = np.random.default_rng(seed)
    y = A.langevin_v2(t[None], g[:, None], v2_0, v2_inf) + rng.normal(scale=noise, size=(g.size, t.size))
    return xr.DataArray(y, dims=("tracer_radius", "time"),
                        coords={"time": t, "tracer_radius": [0.25, 0.5, 1.5][:g.size]}), g


def test_langevin_fit_with_fixed_limits_recovers_gamma():
    da, g = noisy_lang4()
    free = A.langevin_fit(da)
    assert free.attrs["fixed"] == ""
    one = A.langevin_fit(da, v2_0=4.0, v2_inf=1.0)  # the paper's one-parameter fit
    assert one.attrs["fixed"] == "v2_0, v2_inf" and one["v2_inf"].attrs["fixed"] == 1
    assert "fixed" not in one["gamma"].attrs
    assert set(one.data_vars) == set(free.data_vars)
    np.testing.assert_array_equal(one["v2_0"].values, 4.0)
    np.testing.assert_array_equal(one["v2_inf"].values, 1.0)
    np.testing.assert_array_equal(one["v2_0_err"].values, 0.0)
    np.testing.assert_array_equal(one["v2_inf_err"].values, 0.0)
    err = one["gamma_err"].values
    assert (np.abs(one["gamma"].values - g) < 4 * err).all()
    assert (err < free["gamma_err"].values).all()  # fewer free parameters: tighter gamma
    np.testing.assert_allclose(one["D"].values, 1.0 / (2 * one["gamma"].values))
    # only v2_inf fixed: gamma and v2_0 fitted
    part = A.langevin_fit(da, v2_inf=1.0)
    assert part.attrs["fixed"] == "v2_inf" and (part["v2_0_err"].values > 0).all()
    assert (np.abs(part["gamma"].values - g) < 4 * part["gamma_err"].values).all()
    assert (np.abs(part["v2_0"].values - 4.0) < 4 * part["v2_0_err"].values).all()


def test_fixing_v2_inf_wrong_biases_gamma_in_the_expected_direction():
    # a cooling curve (v2_0 > v2_inf): an asymptote fixed too low can only meet the late data,
    # still at v2_inf, with a slower decay (smaller gamma); one fixed too high, a faster one
    da, g = noisy_lang4()
    lo = A.langevin_fit(da, v2_0=4.0, v2_inf=0.9)
    hi = A.langevin_fit(da, v2_0=4.0, v2_inf=1.1)
    ok = A.langevin_fit(da, v2_0=4.0, v2_inf=1.0)
    assert (lo["gamma"].values < g - 5 * ok["gamma_err"].values).all()
    assert (hi["gamma"].values > g + 5 * ok["gamma_err"].values).all()
    # and the other way round for a heating curve (v2_0 < v2_inf)
    up, _ = noisy_lang4(v2_0=0.5, v2_inf=2.0)
    assert (A.langevin_fit(up, v2_0=0.5, v2_inf=1.8)["gamma"].values > g).all()
    assert (A.langevin_fit(up, v2_0=0.5, v2_inf=2.2)["gamma"].values < g).all()


def test_langevin_fit_fixed_dataarray_broadcasts_and_is_lazy():
    import dask

    da, g = noisy_lang4(v2_inf=1.0)
    vinf = xr.DataArray([1.0, np.nan, 1.0], dims="tracer_radius", coords={"tracer_radius": da["tracer_radius"]})
    eager = A.langevin_fit(da, v2_inf=vinf)  # NaN entry: v2_inf free there
    np.testing.assert_array_equal(eager["v2_inf_err"].values[[0, 2]], 0.0)
    assert eager["v2_inf_err"].values[1] > 0 and eager["v2_inf"].values[1] != 1.0
    lazy_in = da.chunk({"tracer_radius": 1})

    def no_compute(*args, **kwargs):
        raise AssertionError("computed dask data while building the fit")

    with dask.config.set(scheduler=no_compute):
        lazy = A.langevin_fit(lazy_in, v2_inf=vinf.chunk({"tracer_radius": 1}))
    assert lazy["gamma"].chunks is not None
    got = lazy.compute(scheduler="sync")
    for k in eager.data_vars:
        np.testing.assert_allclose(got[k].values, eager[k].values, rtol=1e-12, err_msg=k)


def test_langevin_fit_dataset_with_fixed_limits_block_errors():
    g, dt = 1.5, 0.02
    pos, v = langevin_tracers(J=600, T=300, gamma=g, dt=dt, seed=3)
    ds = testing.escape(pos, v, np.full(pos.shape[0], np.nan), dt=dt, box=100.0)
    fit = A.langevin_fit(ds, v2_0=9.0, v2_inf=1.0)
    assert fit.attrs["fixed"] == "v2_0, v2_inf"
    assert float(fit["v2_0_err"]) == 0.0 and float(fit["v2_inf_err"]) == 0.0
    assert fit["gamma_err"].attrs["n_blocks"] == 8 and "trajectories" in fit["gamma_err"].attrs["long_name"]
    e = float(fit["gamma_err"])
    assert 0 < e < 0.05 * g and abs(float(fit["gamma"]) - g) < 4 * e


def test_langevin_msd_rms():
    g, v0, vinf = 2.0, 3.0, 1.5
    t = np.arange(200) * 0.05
    exact = xr.DataArray(A.langevin_msd(t, g, v0, v2_inf=vinf), dims="lag", coords={"lag": t})
    np.testing.assert_allclose(float(A.langevin_msd_rms(exact, g, v0, vinf)), 0.0, atol=1e-12)
    # 10 % too high everywhere: (1.1 M - M) / (1.1 M) at every lag
    r = A.langevin_msd_rms(exact * 1.1, g, v0, vinf)
    np.testing.assert_allclose(float(r), 0.1 / 1.1, rtol=1e-10)
    assert r.attrs["units"] == "1" and "lang5" in r.attrs["long_name"]
    # deviations only beyond t = 2: invisible with t_max = 2; half the lags 20 % off otherwise
    bent = exact.where(exact["lag"] <= 2.0, exact * 1.25)
    assert float(A.langevin_msd_rms(bent, g, v0, vinf, t_max=2.0)) < 1e-12
    n_off = int((t > 2.0).sum())
    np.testing.assert_allclose(float(A.langevin_msd_rms(bent, g, v0, vinf)),
                               0.2 * np.sqrt(n_off / (t.size - 1)), rtol=1e-10)
    # a wrong gamma is seen
    assert float(A.langevin_msd_rms(exact, 1.5 * g, v0, vinf)) > 0.1
    # measured tracers against their own fit (a langevin_fit Dataset as parameters), lazily too
    pos, v = langevin_tracers(J=600, T=300, gamma=1.5, dt=0.02, seed=5)
    ds = testing.escape(pos, v, np.full(pos.shape[0], np.nan), dt=0.02, box=100.0)
    fit = A.langevin_fit(ds)
    rms = float(A.langevin_msd_rms(ds, fit, t_max=4.0))
    assert 0 < rms < 0.06
    lazy = A.langevin_msd_rms(A.msd(ds).chunk(), fit["gamma"], fit["v2_0"], fit["v2_inf"], t_max=4.0)
    assert lazy.chunks is not None
    np.testing.assert_allclose(float(lazy.compute()), rms, rtol=1e-12)


# ---------------------------------------------------------------- is the fitting window diffusive?
def test_ballistic_msd_is_not_diffusive():
    rng = np.random.default_rng(9)
    T, N, dt = 400, 10, 0.05
    vel = rng.normal(size=(N, 2))
    x = 500.0 + np.arange(T)[:, None, None] * dt * vel[None]
    res = A.diffusion(testing.stationary(x, np.broadcast_to(vel, (T, N, 2)), dt=dt, box=1000.0))
    assert res["diffusive"].dtype == bool and not bool(res["diffusive"])
    np.testing.assert_allclose(float(res["slope"]), 2.0, atol=1e-6)
    # the slope never fell: t_min is the first lag (D is still reported: the caller decides)
    assert float(res["t_min"]) == pytest.approx(dt)
    assert np.isfinite(float(res["D"]))


def ou_positions(T, N, dt, gamma, seed):
    v = testing.ou_velocities(T, N, gamma, dt, seed=seed)
    return 500.0 + np.cumsum(v, 0) * dt, v


def test_ou_msd_is_diffusive_with_slope_one():
    # tau = 1/gamma = 0.5 << t_max = 50: MSD = 4 D [t - tau (1 - e^{-t/tau})], D = <v_x^2> tau
    T, N, dt, gamma = 2000, 32, 0.1, 2.0
    x, v = ou_positions(T, N, dt, gamma, seed=10)
    res = A.diffusion(testing.stationary(x, v, dt=dt, box=1000.0))
    assert bool(res["diffusive"])
    assert abs(float(res["slope"]) - 1.0) < 0.1
    assert abs(float(res["D"]) - 1 / gamma) < max(4 * float(res["D_err"]), 0.05)
    assert res["diffusive"].attrs["definition"].startswith("local log-log slope")
    # the kernel on the exact curve: the slope t (1 - e^-t) / (t - 1 + e^-t) (tau = 1) reaches
    # 1.2 at t_c = 5.903; diffusive iff t_c <= t_max / 2
    from granxr.analyses._kernels import fit_window, window_slope

    t = np.arange(20001) * 0.01
    m = 2.0 * (t + np.expm1(-t))
    for hi, want in ((2 * 5.903 * 0.95, 0.0), (2 * 5.903 * 1.05, 1.0)):
        lo_hi = fit_window(m, t, np.inf, np.nan, hi)
        d, s = window_slope(m, t, *lo_hi)
        assert d == want and 1.0 < s < 1.25
    d, s = window_slope(m, t, *fit_window(m, t, np.inf, np.nan, np.nan))
    assert d == 1.0 and abs(s - 1.0) < 0.06
    # a stricter slope_max needs a longer window: slope 1.01 only at t ~ 101 > t_max / 2 = 50
    assert window_slope(m, t, 5.0, 100.0, slope_max=1.01)[0] == 0.0
    assert window_slope(m, t, 5.0, 2 * 102.0, slope_max=1.01)[0] == 1.0
    # capped: the slope falls below 1.2 only after t_max / 2, t_min = t_max / 2, not diffusive
    lo_hi = fit_window(m, t, np.inf, np.nan, 8.0)
    assert lo_hi[0] == 4.0 and window_slope(m, t, *lo_hi)[0] == 0.0


def test_accessor_passes_the_new_parameters():
    import granxr.accessor  # noqa: F401  (registers .gran)

    x, v = ou_positions(600, 8, 0.1, 2.0, seed=12)
    ds = testing.stationary(x, v, dt=0.1, box=1000.0)
    xr.testing.assert_identical(ds.gran.diffusion(slope_max=1.5, saturation_fraction=0.1),
                                A.diffusion(ds, slope_max=1.5, saturation_fraction=0.1))
    pos, vt = langevin_tracers(J=64, T=120, seed=13)
    esc = testing.escape(pos, vt, np.full(64, np.nan), dt=0.02, box=100.0)
    fit = esc.gran.langevin_fit(v2_inf=1.0, n_blocks=4)
    xr.testing.assert_identical(fit, A.langevin_fit(esc, v2_inf=1.0, n_blocks=4))
    assert fit.attrs["fixed"] == "v2_inf"
    xr.testing.assert_identical(esc.gran.langevin_msd_rms(fit, t_max=1.0),
                                A.langevin_msd_rms(esc, fit, t_max=1.0))
    tree = xr.DataTree.from_dict({"/a": esc})
    assert tree.gran.langevin_fit(v2_inf=1.0, n_blocks=4)["a"].attrs["fixed"] == "v2_inf"
