"""MSD: analytic trajectories, naive O(T^2) reference, tidynamics oracle, unwrapping, NaN, escape."""

from __future__ import annotations

import granxr.analyses as A
import numpy as np
import pytest
import tidynamics
from granxr.analyses import testing
from granxr.analyses._kernels import msd_parts
from hypothesis import given, settings
from hypothesis import strategies as st

from granxr.schema import validate


def naive_msd(x: np.ndarray) -> np.ndarray:
    """Direct O(T^2) time-origin and particle average, NaN pairs skipped. x (T, N, D)."""
    T = x.shape[0]
    out = np.full(T, np.nan)
    for k in range(T):
        d = ((x[k:] - x[: T - k]) ** 2).sum(-1)
        ok = np.isfinite(d)
        if ok.any():
            out[k] = d[ok].mean()
    return out


def random_walk(T, N, seed=0, step=0.3, start=5.0):
    rng = np.random.default_rng(seed)
    return start + np.cumsum(rng.normal(scale=step, size=(T, N, 2)), axis=0)


def test_at_rest_is_zero():
    x = np.broadcast_to(np.random.default_rng(0).uniform(0, 10, (1, 7, 2)), (50, 7, 2))
    m = A.msd(testing.stationary(x, dt=0.5))
    assert m.dims == ("lag",)
    np.testing.assert_allclose(m.values, 0.0, atol=1e-12)
    np.testing.assert_allclose(m["lag"].values, np.arange(50) * 0.5)


def test_ballistic_is_v2_t2():
    rng = np.random.default_rng(1)
    T, N, dt = 200, 9, 0.05
    v = rng.normal(size=(N, 2))
    t = np.arange(T) * dt
    x = 3.0 + t[:, None, None] * v[None]
    m = A.msd(testing.stationary(x, np.broadcast_to(v, (T, N, 2)), dt=dt))
    expect = (v ** 2).sum(-1).mean() * t ** 2
    np.testing.assert_allclose(m.values, expect, rtol=1e-9, atol=1e-12)
    assert m.attrs["dimensionality"] == "length^2" and m.attrs["long_name"]
    assert m.attrs["seed"] == 0 and m.attrs["boundary"] == "reflecting"


def test_against_naive_and_tidynamics():
    x = random_walk(300, 12, seed=2)
    m = A.msd(testing.stationary(x, dt=1.0)).values
    ref = np.mean([tidynamics.msd(x[:, p]) for p in range(x.shape[1])], axis=0)
    np.testing.assert_allclose(m[1:], ref[1:], rtol=1e-10)
    np.testing.assert_allclose(m, naive_msd(x), rtol=1e-10, atol=1e-12)


def test_species_selects_tracer():
    x = random_walk(120, 6, seed=3)
    sp = ["s"] + ["b"] * 5
    ds = testing.stationary(x, species=sp)
    np.testing.assert_allclose(A.msd(ds, species="s").values[1:], tidynamics.msd(x[:, 0])[1:], rtol=1e-10)
    np.testing.assert_allclose(A.msd(ds, species="b").values, naive_msd(x[:, 1:]), rtol=1e-10, atol=1e-12)
    with pytest.raises(ValueError):
        A.msd(ds, species="q")


def test_per_particle():
    x = random_walk(80, 4, seed=4)
    pp = A.msd(testing.stationary(x), per_particle=True)
    assert pp.dims == ("particle", "lag")
    for p in range(4):
        np.testing.assert_allclose(pp.values[p, 1:], tidynamics.msd(x[:, p])[1:], rtol=1e-10)


def test_periodic_unwrapping():
    L = 4.0
    u = random_walk(400, 5, seed=5, step=0.5, start=2.0)  # crosses the box many times
    image = np.floor(u / L).astype(np.int32)
    wrapped = u - image * L
    assert np.abs(image).max() >= 2
    ds = testing.stationary(wrapped, image=image, box=L, boundary="periodic")
    validate(ds)
    np.testing.assert_allclose(A.msd(ds).values, naive_msd(u), rtol=1e-9, atol=1e-12)
    no_img = ds.drop_vars("image")
    assert not np.allclose(A.msd(no_img).values, naive_msd(u), rtol=1e-3)


def test_nan_frames_and_padded_particles():
    x = random_walk(150, 6, seed=6)
    x[40:60, 1] = np.nan  # missing frames
    x[100:, 2] = np.nan  # particle lost at the end
    x[:, 3] = np.nan  # padding (sweep of runs with fewer particles)
    x[:20, 4, 0] = np.nan  # one component missing -> frame invalid
    m = A.msd(testing.stationary(x)).values
    np.testing.assert_allclose(m, naive_msd(x), rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("threads", [2, 3, 7])
def test_particle_threads_match_naive(threads):
    """Threads sharing the particles (in-memory inputs) give the serial sums: ranges holding
    masked, padded and clean particles, images unwrapped, vacf sums as well."""
    from granxr.analyses._kernels import vacf_parts

    x = random_walk(300, 7, seed=8)
    x[50:80, 0] = np.nan
    x[:, 5] = np.nan
    img = np.floor(x / 4.0)
    img[np.isnan(img)] = 0
    wrapped = x - 4.0 * img
    num, den = msd_parts(wrapped, img, 4.0, workers=threads)
    n1, d1 = msd_parts(wrapped, img, 4.0, workers=1)
    np.testing.assert_allclose(num, n1, rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(den, d1)
    with np.errstate(invalid="ignore", divide="ignore"):
        np.testing.assert_allclose(np.where(den > 0, num / den, np.nan), naive_msd(x), rtol=1e-10)
    got = vacf_parts(np.diff(x, axis=0), workers=threads)
    ref = vacf_parts(np.diff(x, axis=0), workers=1)
    for a, b in zip(got, ref):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(T=st.integers(2, 40), N=st.integers(1, 5), seed=st.integers(0, 10_000), frac=st.floats(0, 0.6))
def test_masked_kernel_property(T, N, seed, frac):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(T, N, 2)).cumsum(0)
    x[rng.random((T, N)) < frac] = np.nan
    num, den = msd_parts(x)  # time-major (T, P, D)
    with np.errstate(invalid="ignore", divide="ignore"):
        got = np.where(den > 0, num / den, np.nan)
    np.testing.assert_allclose(got, naive_msd(x), rtol=1e-8, atol=1e-9)


def _escape(J=40, T=200, seed=7, dt=0.1):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(J, T, 2))
    pos = 5.0 + np.cumsum(v, axis=1) * dt
    pos[:, 0] = 5.0
    exit_frame = rng.integers(60, T, size=J)
    exit_frame[0] = T  # one tracer never exits -> NaN exit time
    exit_t = np.where(exit_frame < T, exit_frame * dt, np.nan)
    for j, f in enumerate(exit_frame):
        pos[j, f:] = np.nan
        v[j, f:] = np.nan
    return testing.escape(pos, v, exit_t, dt=dt), pos, exit_frame


def test_escape_msd_until_first_exit():
    ds, pos, ef = _escape()
    validate(ds)
    m = A.msd(ds)
    assert m.dims == ("lag",)
    first = ef.min()
    d2 = ((pos - pos[:, :1]) ** 2).sum(-1)
    np.testing.assert_allclose(m.values[:first], d2[:, :first].mean(0), rtol=1e-12)
    assert np.isnan(m.values[first:]).all()
    allm = A.msd(ds, all_data=True)
    np.testing.assert_allclose(allm.values, np.nanmean(d2, axis=0), rtol=1e-12)
    assert np.isfinite(allm.values).all()


def test_sweep_dims_kept():
    x = random_walk(64, 8, seed=8)
    ds = testing.stationary(x)
    import xarray as xr

    sw = xr.concat([ds, ds.assign(position=ds.position * 2)], "box").assign_coords(box=[10.0, 20.0])
    sw = xr.concat([sw, sw], "boundary").assign_coords(boundary=["periodic", "reflecting"])
    m = A.msd(sw)
    assert m.dims == ("boundary", "box", "lag")
    np.testing.assert_allclose(m.sel(box=20.0).values[0], 4 * naive_msd(x), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("T", [1029, 2100, 2560])
def test_short_lag_windows_exact(T):
    """Long runs take the locally centred short-lag path: still equal to the direct sums,
    and more accurate there than the plain FFT formula (tidynamics) for nearly ballistic data."""
    rng = np.random.default_rng(T)
    a = np.exp(-0.02)
    v = np.empty((T, 3, 2))
    v[0] = rng.normal(size=(3, 2))
    for t in range(1, T):
        v[t] = a * v[t - 1] + np.sqrt(1 - a * a) * rng.normal(size=(3, 2))
    x = 1e3 + np.cumsum(v, 0) * 0.01
    m = A.msd(testing.stationary(x)).values
    lags = np.r_[np.arange(0, 40), np.arange(40, T, 97), T - 1]
    ref = np.array([((x[k:] - x[: T - k]) ** 2).sum(-1).mean() for k in lags])
    np.testing.assert_allclose(m[lags], ref, rtol=2e-11, atol=0)


def test_a_dataset_without_box_gets_a_clear_error():
    rng = np.random.default_rng(5)
    x = 5.0 + np.cumsum(rng.normal(scale=0.1, size=(20, 3, 2)), axis=0)
    ds = testing.stationary(x, image=np.zeros((20, 3, 2), int), boundary="periodic")
    del ds.attrs["box"]
    with pytest.raises(ValueError, match=r"no attrs\['box'\].*boundary.*protocol"):
        A.msd(ds)


def test_irregular_frames_on_a_finer_grid():
    """Frames at t = 0, 1, 2.5, 4, 5 ...: the lags are multiples of 0.5 (the frames' common
    grid), not of the smallest interval 1; free flight gives MSD = v² lag² at every lag."""
    t = np.array([0.0, 1.0, 2.5, 4.0, 5.0, 6.5, 7.5])
    v = np.random.default_rng(2).normal(size=(5, 2))
    ds = testing.stationary(t[:, None, None] * v[None], np.broadcast_to(v, (t.size, 5, 2)))
    ds = ds.assign_coords(time=("time", t, ds["time"].attrs))
    m = A.msd(ds)
    lags = np.unique((t[None] - t[:, None])[np.triu_indices(t.size)])
    np.testing.assert_allclose(m["lag"].values, lags, rtol=1e-12)
    np.testing.assert_allclose(m.values, (v ** 2).sum(1).mean() * lags ** 2, rtol=1e-12)
    off = ds.assign_coords(time=("time", t * np.r_[1, 1, 1, 1, 1, 1, np.sqrt(2)], ds["time"].attrs))
    with pytest.raises(ValueError, match="time: the 7 frame times are not on a common grid"):
        A.msd(off)
    back = ds.assign_coords(time=("time", t[::-1], ds["time"].attrs))
    with pytest.raises(ValueError, match="time: the frame times must increase"):
        A.msd(back)
