"""Inertia tensor of the whole system and the diffusion tensor built from it (paper sec. II.A).

With masses m_k and positions r_k(t) (wrapped, inside the box, as in the paper), centre of mass
r_cm = sum m r / sum m and d_k = r_k - r_cm, the gyration sums G_ab = sum_k m_k d_ka d_kb give
the planar inertia tensor

    I = [[ G_yy, -G_xy],
         [-G_xy,  G_xx]],      lambda_n + lambda_p = tr I = sum_k m_k |d_k|^2,

eigenvalues lambda_{n,p} = tr/2 -+ sqrt(((G_xx - G_yy)/2)^2 + G_xy^2), lambda_n <= lambda_p.
The eigenvector u_n of lambda_n is the long axis of the cloud (the ellipse of the paper); its
angle theta = atan2(2 G_xy, G_xx - G_yy)/2 is defined modulo pi and unwrapped in time, so its
drift gives the rotation direction (a rigid rotation at omega gives theta = theta_0 + omega t).

Diffusion tensor (paper): D(t) = (I(t + dt) - I(t)) / (N m dt) with N m = total mass, and its
eigenvalues D1 >= D2.

Rotation of the principal axis (paper: the eigenvectors "keep the same direction of rotation for
a long time (~tau_r)"): :func:`rotation_persistence` takes the ``angle`` theta(t) of
:func:`inertia` and its angular velocity omega_k = (theta_{k+1} - theta_k) / dt (forward
differences, T - 1 values), optionally smoothed by a Gaussian moving average of FWHM ``smooth``
(time units; edges where the window overhangs the record are dropped), and returns

* ``persistence``: mean duration of the runs of constant sign of omega (complete runs, bounded
  by sign changes at both ends; zeros continue a run; with no complete run the mean of the cut
  runs, a lower bound, and ``complete_runs`` = 0);
* ``complete_runs``: the number of complete runs averaged;
* ``omega_corr_time`` = int_0^{t0} rho(t) dt, rho(k dt) = <omega_t omega_t+k> / <omega^2> the
  normalised autocorrelation about zero (a steady rotation stays correlated), t0 its first zero
  (linear interpolation); NaN if rho never reaches 0;
* ``turns``: net unwrapped rotation theta(last) - theta(first) of the record (rad).

Why a Gaussian and not a box-car window: the sign of a box-car average of the derivative of
noise flips every few frames whatever the width (its autocorrelation has a kink at 0, so sign
changes come at ~sqrt(width) frames), whereas for a smooth window the mean run of pure noise
is set by the window: theta = const + white noise gives persistence = pi sigma sqrt(2/3) =
1.09 FWHM (Rice's formula) and omega_corr_time = sqrt(2) e^{-1/2} sigma = 0.364 FWHM
(sigma = FWHM / 2.3548); unsmoothed white noise gives persistence 1.5 dt. A persistence well
above ~FWHM is rotation, not noise. Zig-zag theta (slopes +-a, segments of duration d):
persistence d, omega_corr_time ~ d / 4.

Shapes: ``position`` (..., time, particle, spatial), ``mass`` (..., particle)
-> Dataset of (..., time) and ``tensor`` (..., time, i, j) with i, j in ["x", "y"];
:func:`rotation_persistence`: angle (..., time) -> Dataset of (...) scalars.
NaN (padded) particles are excluded; a frame with none left (the NaN padding of a sweep of runs
of different lengths) gives NaN, and the angle is unwrapped over the other frames. Lazy: only
xarray reductions, plus time-wise kernels (unwrap, rotation statistics) via ``apply_ufunc`` with
time in one chunk.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from granxr.analyses import _common as C
from granxr.analyses._kernels import autocorr, first_zero, gaussian_smooth, integral_to, sign_runs

__all__ = ["inertia", "diffusion_tensor", "rotation_persistence"]


def _tensor(xx, xy, yy):
    row_x = xr.concat([xx, xy], dim="j")
    row_y = xr.concat([xy, yy], dim="j")
    t = xr.concat([row_x, row_y], dim="i").assign_coords(i=["x", "y"], j=["x", "y"])
    return t.transpose(..., "i", "j")


def _eig(xx, xy, yy):
    half = 0.5 * (xx + yy)
    rad = np.sqrt((0.5 * (xx - yy)) ** 2 + xy ** 2)
    return half - rad, half + rad


def _gyration(ds: xr.Dataset, species: str | None, unwrap: bool, what: str):
    C.require_stationary(ds, what)
    sel = C.select_species(ds, species)
    r = C.positions(sel, unwrap=unwrap)
    valid = r.notnull().all("spatial")
    m = sel["mass"].astype(np.float64).where(valid, 0.0)
    M = m.sum("particle")
    some = M > 0  # frames with at least one particle (NaN padding has none: NaN, not 0)
    r0 = r.fillna(0.0)
    rc = (m * r0).sum("particle") / M
    d = (r0 - rc).where(valid, 0.0)
    dx, dy = d.sel(spatial="x", drop=True), d.sel(spatial="y", drop=True)
    gxx = (m * dx * dx).sum("particle").where(some)
    gyy = (m * dy * dy).sum("particle").where(some)
    gxy = (m * dx * dy).sum("particle").where(some)
    return gxx, gxy, gyy, M.where(some), rc.where(some)


def _nan_unwrap(a: np.ndarray) -> np.ndarray:
    """np.unwrap along the last axis over the finite samples of each row (NaN stays NaN and does
    not spread to the samples after it)."""
    out = np.full(a.shape, np.nan)
    flat, rows = a.reshape(-1, a.shape[-1]), out.reshape(-1, a.shape[-1])
    for row, res in zip(flat, rows):
        ok = np.isfinite(row)
        res[ok] = np.unwrap(row[ok])
    return out


def _unwrap_half_angle(theta2: xr.DataArray) -> xr.DataArray:
    if C.is_dask(theta2):
        theta2 = theta2.chunk({"time": -1})
    return 0.5 * xr.apply_ufunc(_nan_unwrap, theta2, input_core_dims=[["time"]],
                                output_core_dims=[["time"]],
                                dask="parallelized", output_dtypes=[np.float64])


def inertia(ds: xr.Dataset, species: str | None = None, unwrap: bool = False) -> xr.Dataset:
    """Inertia tensor about the centre of mass and its principal values / axis, dims (..., time).

    Variables: ``tensor`` (..., time, i, j), ``lambda_n`` <= ``lambda_p``, ``trace``
    (= lambda_n + lambda_p = sum m |r - r_cm|^2), ``angle`` (long-axis angle, unwrapped, rad),
    ``total_mass``, ``centre_of_mass`` (..., time, spatial). ``unwrap=True`` uses unwrapped periodic positions instead of wrapped ones.
    """
    gxx, gxy, gyy, M, rc = _gyration(ds, species, unwrap, "inertia")
    lam_n, lam_p = _eig(gxx, gxy, gyy)
    angle = _unwrap_half_angle(np.arctan2(2.0 * gxy, gxx - gyy))
    out = xr.Dataset(attrs=dict(ds.attrs))
    out["tensor"] = C.label(_tensor(gyy, -gxy, gxx), ds, "mass*length^2", "inertia tensor I about the centre of mass")
    out["lambda_n"] = C.label(lam_n, ds, "mass*length^2", "smaller eigenvalue of I")
    out["lambda_p"] = C.label(lam_p, ds, "mass*length^2", "larger eigenvalue of I")
    out["trace"] = C.label(gxx + gyy, ds, "mass*length^2", "m sum |r - r_cm|^2 (= lambda_n + lambda_p)")
    out["angle"] = C.label(angle, ds, "rad", "principal axis angle (long axis, unwrapped)")
    out["total_mass"] = C.label(M, ds, "mass", "total mass N m")
    out["centre_of_mass"] = C.label(rc, ds, "length", "centre of mass")
    return out


def diffusion_tensor(ds: xr.Dataset, dt: float | None = None, species: str | None = None,
                     unwrap: bool = False) -> xr.Dataset:
    """D(t) = (I(t + dt) - I(t)) / (N m dt) and eigenvalues D1 >= D2, dims (..., time).

    ``dt`` is rounded to a whole number k >= 1 of frames (default one frame); the time
    coordinate is the left end t of each interval (length T - k).
    """
    gxx, gxy, gyy, M, _ = _gyration(ds, species, unwrap, "diffusion_tensor")
    step = C.frame_dt(ds["time"])
    k = 1 if dt is None else max(1, int(round(float(dt) / step)))
    T = ds.sizes["time"]
    if k >= T:
        raise ValueError(f"dt = {dt} spans the whole run ({T} frames)")
    delta = k * step

    def diff(a):
        a1 = a.isel(time=slice(k, None)).assign_coords(time=a["time"].values[: T - k])
        return (a1 - a.isel(time=slice(0, T - k))) / (M.isel(time=slice(0, T - k)) * delta)

    dxx, dxy, dyy = diff(gyy), diff(-gxy), diff(gxx)  # components of dI
    d2, d1 = _eig(dxx, dxy, dyy)
    out = xr.Dataset(attrs=dict(ds.attrs))
    out["tensor"] = C.label(_tensor(dxx, dxy, dyy), ds, "length^2/time", "diffusion tensor from I(t)", dt=delta)
    out["D1"] = C.label(d1, ds, "length^2/time", "larger eigenvalue D1 of the diffusion tensor", dt=delta)
    out["D2"] = C.label(d2, ds, "length^2/time", "smaller eigenvalue D2 of the diffusion tensor", dt=delta)
    return out


def _rotation(theta, dt, fwhm):
    """theta (..., T) -> (..., 4): persistence, complete runs, omega_corr_time, turns."""
    theta = np.asarray(theta, dtype=np.float64)
    lead, T = theta.shape[:-1], theta.shape[-1]
    flat = theta.reshape(-1, T)
    out = np.full((flat.shape[0], 4), np.nan)
    for i, th in enumerate(flat):
        good = th[np.isfinite(th)]
        if good.size < 2:
            continue
        out[i, 3] = good[-1] - good[0]
        omega = gaussian_smooth(np.diff(th) / dt, fwhm)
        omega = omega[np.isfinite(omega)]
        if omega.size < 2:
            continue
        out[i, :2] = sign_runs(omega, dt)
        rho = autocorr(omega)
        lags = np.arange(omega.size) * dt
        out[i, 2] = integral_to(rho, lags, first_zero(rho, lags))
    return out.reshape(lead + (4,))


def rotation_persistence(inertia_ds: xr.Dataset | xr.DataArray, smooth: float | None = None) -> xr.Dataset:
    """How long the principal axis keeps turning one way: Dataset ``persistence``,
    ``complete_runs``, ``omega_corr_time``, ``turns`` (dims (...)) from the ``angle`` (..., time)
    of :func:`inertia` (or that angle itself). ``smooth``: FWHM (time units) of the Gaussian moving
    average applied to d theta/dt first (None: raw forward differences). Definitions: module
    docstring."""
    theta = inertia_ds["angle"] if isinstance(inertia_ds, xr.Dataset) else inertia_ds
    attrs = dict(inertia_ds.attrs) if isinstance(inertia_ds, xr.Dataset) else {
        k: v for k, v in theta.attrs.items() if k not in ("units", "long_name")}
    C.lag_coord(theta["time"])  # checks the uniform sampling
    dt = C.frame_dt(theta["time"])
    theta = theta.astype(np.float64)
    if C.is_dask(theta):
        theta = theta.chunk({"time": -1})
    fwhm = None if smooth is None else float(smooth) / dt
    res = xr.apply_ufunc(_rotation, theta, input_core_dims=[["time"]], output_core_dims=[["q"]],
                         kwargs={"dt": dt, "fwhm": fwhm}, dask="parallelized",
                         output_dtypes=[np.float64], dask_gufunc_kwargs={"output_sizes": {"q": 4}})
    how = ("d theta/dt, forward differences" if smooth is None else
           f"d theta/dt, forward differences, Gaussian moving average of FWHM {float(smooth):g}")
    ref = xr.Dataset(attrs=attrs)
    out = xr.Dataset(attrs=attrs if smooth is None else dict(attrs, smooth=float(smooth)))
    out["persistence"] = C.label(res.isel(q=0, drop=True), ref, "time",
                                 "mean duration of the runs of one sign of the axis rotation",
                                 omega=how, note="mean over complete runs; with none (complete_runs "
                                 "= 0) the mean of the runs cut by the record ends, a lower bound")
    out["complete_runs"] = C.label(res.isel(q=1, drop=True), ref, "1",
                                   "number of complete runs of one sign of rotation")
    out["omega_corr_time"] = C.label(res.isel(q=2, drop=True), ref, "time",
                                     "integral of the autocorrelation of d theta/dt to its first zero",
                                     omega=how)
    out["turns"] = C.label(res.isel(q=3, drop=True), ref, "rad",
                           "net rotation of the principal axis over the record")
    return out
