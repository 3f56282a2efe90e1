"""Inertia tensor, principal axis rotation, diffusion tensor and angular momentum (paper II.A)."""

from __future__ import annotations

import granxr.analyses as A
import granxr  # noqa: F401  (registers the ds.gran accessor)
import numpy as np
import pytest
from granxr.analyses import testing


def rigid_rotation(T=400, dt=0.01, omega=3.0, seed=0):
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(0.5, 2.0, 6), rng.uniform(0.1, 0.4, 6)
    # symmetric cloud (+-a, +-b): principal axes along x (long) and y at t = 0
    r0 = np.concatenate([np.stack([sx * a, sy * b], -1) for sx in (1, -1) for sy in (1, -1)])
    m = np.tile(rng.uniform(1.0, 2.0, 6), 4)
    t = np.arange(T) * dt
    c, s = np.cos(omega * t), np.sin(omega * t)
    x = c[:, None] * r0[None, :, 0] - s[:, None] * r0[None, :, 1]
    y = s[:, None] * r0[None, :, 0] + c[:, None] * r0[None, :, 1]
    pos = np.stack([x, y], -1) + 5.0
    vel = omega * np.stack([-y, x], -1)
    return testing.stationary(pos, vel, dt=dt, mass=m), r0, m, t, omega


def test_rigid_rotation_inertia_angle_and_lz():
    ds, r0, m, t, omega = rigid_rotation()
    I = A.inertia(ds)
    gxx, gyy = (m * r0[:, 0] ** 2).sum(), (m * r0[:, 1] ** 2).sum()
    np.testing.assert_allclose(I["lambda_n"].values, gyy, rtol=1e-10)
    np.testing.assert_allclose(I["lambda_p"].values, gxx, rtol=1e-10)
    np.testing.assert_allclose(I["trace"].values, I["lambda_n"].values + I["lambda_p"].values, rtol=1e-12)
    # angle of the long axis = omega t, unwrapped over several half turns
    assert omega * t[-1] > 3 * np.pi
    np.testing.assert_allclose(I["angle"].values, omega * t, atol=1e-9)
    assert I["angle"].attrs["units"] == "rad"
    L = A.angular_momentum(ds)
    np.testing.assert_allclose(L["L_z"].values, omega * (gxx + gyy), rtol=1e-10)
    assert "jump" not in L  # reflecting run: no image, no crossings


def naive_inertia(pos, m):
    T = pos.shape[0]
    out = np.empty((T, 2, 2))
    for k in range(T):
        rc = (m[:, None] * pos[k]).sum(0) / m.sum()
        d = pos[k] - rc
        G = (m[:, None, None] * d[:, :, None] * d[:, None, :]).sum(0)
        out[k] = np.trace(G) * np.eye(2) - G
    return out


def test_tensor_against_naive_and_diffusion_tensor():
    rng = np.random.default_rng(3)
    T, N, dt = 60, 15, 0.2
    pos = 5 + np.cumsum(rng.normal(size=(T, N, 2)), 0) * 0.2
    m = rng.uniform(1, 3, N)
    ds = testing.stationary(pos, dt=dt, mass=m)
    I = A.inertia(ds)
    ref = naive_inertia(pos, m)
    assert I["tensor"].dims == ("time", "i", "j")
    np.testing.assert_allclose(I["tensor"].values, ref, rtol=1e-10, atol=1e-12)
    ev = np.linalg.eigvalsh(ref)
    np.testing.assert_allclose(I["lambda_n"].values, ev[:, 0], rtol=1e-10)
    np.testing.assert_allclose(I["lambda_p"].values, ev[:, 1], rtol=1e-10)
    for k in (1, 3):
        D = A.diffusion_tensor(ds, dt=k * dt)
        dref = (ref[k:] - ref[:-k]) / (m.sum() * k * dt)
        assert D.sizes["time"] == T - k
        np.testing.assert_allclose(D["tensor"].values, dref, rtol=1e-9, atol=1e-12)
        evd = np.linalg.eigvalsh(dref)
        np.testing.assert_allclose(D["D2"].values, evd[:, 0], rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(D["D1"].values, evd[:, 1], rtol=1e-8, atol=1e-12)


def test_angular_momentum_jumps_at_periodic_crossings():
    rng = np.random.default_rng(4)
    T, N, L, dt = 300, 10, 5.0, 0.05
    u0 = rng.uniform(0, L, (N, 2))
    v = rng.normal(size=(N, 2))  # free flight, total momentum not zero on purpose
    m = rng.uniform(1, 2, N)
    u = u0[None] + np.arange(T)[:, None, None] * dt * v[None]
    image = np.floor(u / L).astype(np.int32)
    pos = u - image * L
    ds = testing.stationary(pos, np.broadcast_to(v, (T, N, 2)), image=image, dt=dt, box=L,
                            boundary="periodic", mass=m)
    out = A.angular_momentum(ds)
    lz = out["L_z"].values
    dl = np.diff(lz)
    assert out["crossings"].values.sum() > 20
    np.testing.assert_allclose(dl, out["jump"].values[1:], atol=1e-9 * np.abs(lz).max())
    quiet = out["crossings"].values[1:] == 0
    assert quiet.any() and np.abs(dl[quiet]).max() < 1e-9 * np.abs(lz).max()
    assert np.abs(dl[~quiet]).min() > 1e-6  # crossings do change L_z


def test_centre_of_mass_at_rest_for_rigid_rotation():
    ds, r0, m, t, omega = rigid_rotation(T=50)
    com = A.inertia(ds)["centre_of_mass"]
    assert com.dims == ("time", "spatial")
    np.testing.assert_allclose(com.values, 5.0, atol=1e-12)


@pytest.mark.parametrize("name", ["inertia", "diffusion_tensor", "angular_momentum"])
def test_whole_system_observables_refuse_escape_data(name):
    J, T = 3, 20
    pos = np.zeros((J, T, 2)) + 5.0
    ds = testing.escape(pos, np.zeros((J, T, 2)), np.full(J, np.nan), dt=0.1, box=10.0)
    with pytest.raises(ValueError, match=f"{name}\\(\\) needs every particle's positions"):
        getattr(ds.gran, name)()


@pytest.mark.parametrize("name", ["msd", "vacf", "v2", "diffusion"])
def test_escape_data_has_only_the_tracer_species(name):
    J, T = 4, 50
    rng = np.random.default_rng(0)
    pos = 5.0 + np.cumsum(rng.normal(scale=0.01, size=(J, T, 2)), 1)
    ds = testing.escape(pos, rng.normal(size=(J, T, 2)), np.full(J, np.nan), dt=0.1, box=10.0)
    getattr(A, name)(ds, species="s")
    with pytest.raises(ValueError, match="escape datasets record only the tracer"):
        getattr(A, name)(ds, species="b")


# ---------------------------------------------------------------- persistence of the axis rotation
def angle_da(theta, dt):
    import xarray as xr

    return xr.DataArray(theta, dims="time", coords={"time": np.arange(theta.size) * dt},
                        attrs={"units": "rad"})


def zigzag(durations, dt, rate=0.3, theta0=1.0):
    """theta(t) piecewise linear: slope +rate, -rate, +rate... for the given segment durations."""
    om = np.concatenate([np.full(int(round(d / dt)), rate * (-1) ** k) for k, d in enumerate(durations)])
    return np.concatenate([[theta0], theta0 + np.cumsum(om * dt)])


def test_rotation_persistence_of_piecewise_linear_angle():
    dt, d, M = 0.1, 2.5, 41
    out = A.rotation_persistence(angle_da(zigzag([d] * M, dt), dt))
    np.testing.assert_allclose(float(out["persistence"]), d, rtol=1e-12)
    assert float(out["complete_runs"]) == M - 2
    np.testing.assert_allclose(float(out["turns"]), 0.3 * d, rtol=1e-12)  # one more up than down
    # triangle-wave autocorrelation 1 - 2t/d: first zero d/2, integral d/4
    np.testing.assert_allclose(float(out["omega_corr_time"]), d / 4, rtol=0.05)
    assert out["persistence"].attrs["dimensionality"] == "time" and out["turns"].attrs["units"] == "rad"
    # alternating durations, the record cut mid-run at both ends: the complete runs only
    alt = A.rotation_persistence(angle_da(zigzag([0.4] + [1.0, 3.0] * 10 + [0.3], dt), dt))
    np.testing.assert_allclose(float(alt["persistence"]), 2.0, rtol=1e-12)
    assert float(alt["complete_runs"]) == 20
    # mild smoothing (FWHM << d) does not move the sign changes of a symmetric zig-zag
    sm = A.rotation_persistence(angle_da(zigzag([d] * M, dt), dt), smooth=0.5)
    np.testing.assert_allclose(float(sm["persistence"]), d, rtol=0.02)
    assert sm.attrs["smooth"] == 0.5


def test_rotation_persistence_of_noise_is_the_smoothing_scale():
    # theta = const + white noise: d theta/dt has no persistence beyond the smoothing window:
    # Rice's formula for Gaussian smoothing (sigma = FWHM / 2.3548) gives persistence
    # pi sigma sqrt(2/3) = 1.089 FWHM and omega_corr_time sqrt(2) e^-1/2 sigma = 0.364 FWHM
    dt = 0.1
    th = angle_da(0.5 + 0.01 * np.random.default_rng(0).normal(size=40000), dt)
    raw = A.rotation_persistence(th)
    np.testing.assert_allclose(float(raw["persistence"]), 1.5 * dt, rtol=0.03)  # sign flips w.p. 2/3
    np.testing.assert_allclose(float(raw["turns"]), float(th[-1] - th[0]), rtol=1e-12)
    for smooth in (1.0, 3.0):
        out = A.rotation_persistence(th, smooth=smooth)
        np.testing.assert_allclose(float(out["persistence"]), 1.0893 * smooth, rtol=0.08)
        np.testing.assert_allclose(float(out["omega_corr_time"]), 0.3643 * smooth, rtol=0.08)


def test_rotation_persistence_of_a_rigid_rotation_via_accessor():
    ds, r0, m, t, omega = rigid_rotation(T=300)
    out = ds.gran.rotation_persistence()
    expect = A.rotation_persistence(A.inertia(ds))
    for k in expect.data_vars:
        np.testing.assert_array_equal(out[k].values, expect[k].values)
    np.testing.assert_allclose(float(out["turns"]), omega * t[-1], rtol=1e-9)
    # one run cut at both ends: no complete run, the record length as a lower bound
    assert float(out["complete_runs"]) == 0
    np.testing.assert_allclose(float(out["persistence"]), t[-1], rtol=1e-12)
    assert np.isnan(float(out["omega_corr_time"]))  # a steady rotation never decorrelates
    assert out.attrs["seed"] == ds.attrs["seed"]


def test_rotation_persistence_lazy_sweep():
    import dask
    import xarray as xr

    dt = 0.1
    ths = [zigzag([d] * 21, dt) for d in (1.0, 2.0, 4.0)]
    n = min(len(x) for x in ths)
    da = xr.concat([angle_da(x[:n], dt) for x in ths], "segment").assign_coords(segment=[1.0, 2.0, 4.0])
    eager = A.rotation_persistence(da)

    def no_compute(*args, **kwargs):
        raise AssertionError("computed dask data while building")

    with dask.config.set(scheduler=no_compute):
        lazy = A.rotation_persistence(da.chunk({"segment": 1, "time": 50}))
    assert lazy["persistence"].dims == ("segment",) and lazy["persistence"].chunks is not None
    got = lazy.compute(scheduler="sync")
    for k in eager.data_vars:
        np.testing.assert_allclose(got[k].values, eager[k].values, rtol=1e-12)
    np.testing.assert_allclose(eager["persistence"].values, [1.0, 2.0, 4.0], rtol=1e-12)


def test_padded_frames_give_nan_not_zero():
    """A sweep of runs of different lengths pads the shorter runs' frames with NaN: there the
    whole-system observables are NaN (no particle), and the angle unwraps over the real frames."""
    import xarray as xr

    ds, r0, m, t, omega = rigid_rotation(T=300)
    short = ds.isel(time=slice(0, 200)).reindex(time=ds["time"])  # frames 200... all NaN
    sweep = xr.concat([ds, short], "run")
    I, L = A.inertia(sweep), A.angular_momentum(sweep)
    for name in ("lambda_n", "lambda_p", "trace", "angle"):
        assert np.isnan(I[name].isel(run=1, time=slice(200, None)).values).all(), name
        np.testing.assert_allclose(I[name].isel(run=1, time=slice(0, 200)).values,
                                   I[name].isel(run=0, time=slice(0, 200)).values, rtol=1e-10, atol=1e-12)
    assert np.isnan(I["centre_of_mass"].isel(run=1, time=slice(200, None)).values).all()
    assert np.isnan(L["L_z"].isel(run=1, time=slice(200, None)).values).all()
    np.testing.assert_allclose(I["angle"].isel(run=0).values, omega * t, atol=1e-9)
