"""VACF (paper eq. c-t), its integral, relaxation time and collision frequency."""

from __future__ import annotations

import granxr.analyses as A
import numpy as np
import tidynamics
from granxr.analyses import testing


ou_velocities = testing.ou_velocities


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
    assert ic.attrs["dimensionality"] == "time"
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


# ---------------------------------------------------------------- relaxation times beyond tau_r
def test_kernel_helpers_known_answers():
    from granxr.analyses._kernels import first_crossing, integral_to, noise_cutoff

    t = np.arange(11) * 0.5
    c = 1.0 - 0.2 * t  # crosses 1/e at (1 - 1/e)/0.2, zero at 5
    np.testing.assert_allclose(first_crossing(c, t, np.exp(-1)), (1 - np.exp(-1)) / 0.2)
    np.testing.assert_allclose(first_crossing(np.stack([c, c]), t, [0.5, 0.0]), [2.5, 5.0])
    # the piecewise-linear integral to an off-grid end point: t - 0.1 t^2
    np.testing.assert_allclose(integral_to(c, t, 1.3), 1.3 - 0.1 * 1.3 ** 2, rtol=1e-12)
    np.testing.assert_allclose(integral_to(c, t, 0.0), 0.0)
    assert np.isnan(integral_to(c, t, np.nan)) and np.isnan(integral_to(c, t, 99.0))
    err = np.full(11, 0.15)
    assert noise_cutoff(c, err, t, 2.0) == 3.5  # first c < 0.3: c(3.5) = 0.3 is not < 0.3
    assert noise_cutoff(c, err * 0, t, 2.0) == 5.0  # no floor: c <= 0
    assert np.isnan(noise_cutoff(c + 2, err * np.nan, t, 2.0))


def bartlett_stderr(gamma, dt, T, N):
    """Large-lag standard error of the OU VACF estimate: var = sum_j rho_j^2 / (D N T)."""
    a2 = np.exp(-2 * gamma * dt)
    return np.sqrt((1 + a2) / (1 - a2) / (2 * N * T))


def test_relaxation_times_of_ou_velocities():
    tau, dt, T, N = 1.0, 0.05, 4000, 40
    v = ou_velocities(T, N, gamma=1 / tau, dt=dt, seed=2)
    coll = np.arange(T) * 6  # 6 pair collisions per frame: 12 / (N dt) per particle and time
    ds = testing.stationary(np.cumsum(v, 0) * dt, v, dt=dt, collisions=coll)
    rt = A.relaxation_time(ds)
    for k in ("tau_r", "tau_e", "tau_int", "t_star", "tau_e_err", "tau_int_err"):
        assert rt[k].dims == () and rt[k].attrs["dimensionality"] == "time", k
    e, de = float(rt["tau_e"]), float(rt["tau_e_err"])
    assert 0 < de < 0.05 and abs(e - tau) < 4 * de
    # the noise floor: C_err of the blocks matches the Bartlett error of an OU estimate
    c, err = A.vacf(ds), A.vacf_error(ds)
    assert err.dims == ("lag",) and err.attrs["n_blocks"] == 8 and float(err[0]) == 0.0
    far = err.sel(lag=slice(5 * tau, 10 * tau)).mean()
    np.testing.assert_allclose(float(far), bartlett_stderr(1 / tau, dt, T, N), rtol=0.3)
    # t*: the first lag where C < 2 C_err (or C <= 0)
    ts = float(rt["t_star"])
    below = (c < 2 * err) | (c <= 0)
    assert bool(below.sel(lag=ts)) and not bool(below.sel(lag=slice(0, ts - dt / 2)).any())
    assert 3 * tau < ts < 6 * tau
    # tau_int = int_0^t* C = tau (1 - e^{-t*/tau}) within its error
    ti, dti = float(rt["tau_int"]), float(rt["tau_int_err"])
    assert 0 < dti < 0.05 and abs(ti - tau * (1 - np.exp(-ts / tau))) < 4 * dti
    np.testing.assert_allclose(ti, float(A.vacf_integral(c).sel(lag=ts)), rtol=1e-12)
    # a stricter floor stops earlier: a smaller integral
    rt4 = A.relaxation_time(ds, c=c, floor_sigmas=4.0)
    assert float(rt4["t_star"]) < ts and float(rt4["tau_int"]) < ti
    rate = 2 * 6 / (N * dt)
    np.testing.assert_allclose(float(rt["collisions_e"]), e * rate, rtol=1e-12)
    np.testing.assert_allclose(float(rt["collisions_int"]), ti * rate, rtol=1e-12)


def test_relaxation_times_of_white_noise_are_one_frame():
    dt = 0.1
    v = np.random.default_rng(5).normal(size=(2000, 20, 2))
    rt = A.relaxation_time(testing.stationary(np.zeros_like(v), v, dt=dt))
    # C = 1, ~0, ~0...: the 1/e point (1 - 1/e) dt, the trapezoid to t* = dt gives dt / 2
    np.testing.assert_allclose(float(rt["tau_e"]), (1 - np.exp(-1)) * dt, rtol=0.03)
    assert float(rt["t_star"]) <= 2 * dt
    np.testing.assert_allclose(float(rt["tau_int"]), 0.5 * dt, rtol=0.1)
    assert "collisions_e" in rt and float(rt["collisions_e"]) == 0.0  # no collision recorded


def test_relaxation_times_lazy_sweep_equal_eager():
    import dask
    import xarray as xr

    dt, T, N = 0.05, 800, 16
    runs = [testing.stationary(np.zeros((T, N, 2)), ou_velocities(T, N, gamma=g, dt=dt, seed=7 + i),
                               dt=dt, collisions=np.arange(T) * 2) for i, g in enumerate([1.0, 4.0])]
    sw = xr.concat(runs, "gamma", coords="minimal", compat="override").assign_coords(gamma=[1.0, 4.0])
    lazy = sw.chunk({"particle": 4})

    def no_compute(*a, **k):
        raise AssertionError("computed while building")

    with dask.config.set(scheduler=no_compute):
        rt = A.relaxation_time(lazy)
        err = A.vacf_error(lazy)
    assert rt["tau_int"].dims == ("gamma",) and rt["tau_int"].chunks is not None
    got = rt.compute(scheduler="sync")
    eager = A.relaxation_time(sw)
    for k in eager.data_vars:
        np.testing.assert_allclose(got[k].values, eager[k].values, rtol=1e-10, err_msg=k)
    for i, run in enumerate(runs):  # the sweep member equals the run on its own
        one = A.relaxation_time(run)
        np.testing.assert_allclose(got["tau_int"].isel(gamma=i), float(one["tau_int"]), rtol=1e-10)
    np.testing.assert_allclose(err.compute(scheduler="sync").isel(gamma=1), A.vacf_error(runs[1]), rtol=1e-10)
    np.testing.assert_allclose(got["tau_e"].values, 1 / np.array([1.0, 4.0]), rtol=0.15)


def test_relaxation_time_single_particle_and_escape():
    dt, T = 0.05, 8000
    v = ou_velocities(T, 1, gamma=2.0, dt=dt, seed=11)
    ds = testing.stationary(np.zeros_like(v), v, dt=dt)
    err = A.vacf_error(ds)  # one particle: 8 time segments, C of each up to T / 8
    assert "time segments" in err.attrs["long_name"]
    assert np.isfinite(err.values[1:T // 8]).all() and np.isnan(err.values[T // 8:]).all()
    rt = A.relaxation_time(ds)
    assert abs(float(rt["tau_e"]) - 0.5) < max(4 * float(rt["tau_e_err"]), 0.05)
    assert np.isfinite(float(rt["tau_int"]))
    # escape: blocks of trajectories (no exit: every frame valid)
    ve = np.swapaxes(ou_velocities(300, 64, gamma=2.0, dt=dt, seed=12), 0, 1)
    esc = testing.escape(np.zeros_like(ve), ve, np.full(64, np.nan), dt=dt)
    re = A.relaxation_time(esc)
    assert "trajectories" in re["tau_e_err"].attrs["long_name"]
    assert abs(float(re["tau_e"]) - 0.5) < max(4 * float(re["tau_e_err"]), 0.03)


def test_accessor_relaxation_time_parameters():
    import granxr.accessor  # noqa: F401  (registers .gran)
    import xarray as xr

    v = ou_velocities(500, 12, gamma=1.0, dt=0.05, seed=13)
    ds = testing.stationary(np.zeros_like(v), v, dt=0.05, collisions=np.arange(500))
    xr.testing.assert_identical(ds.gran.relaxation_time(n_blocks=4, floor_sigmas=3.0),
                                A.relaxation_time(ds, n_blocks=4, floor_sigmas=3.0))
    xr.testing.assert_identical(ds.gran.vacf_error(n_blocks=4), A.vacf_error(ds, n_blocks=4))
    tree = xr.DataTree.from_dict({"/r": ds})
    got = tree.gran.relaxation_time(floor_sigmas=3.0)["r"].to_dataset()
    assert float(got["tau_int"]) == float(A.relaxation_time(ds, floor_sigmas=3.0)["tau_int"])
