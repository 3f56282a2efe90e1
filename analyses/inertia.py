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

Shapes: ``position`` (..., time, particle, spatial), ``mass`` (..., particle)
-> Dataset of (..., time) and ``tensor`` (..., time, i, j) with i, j in ["x", "y"].
NaN (padded) particles are excluded. Lazy: only xarray reductions, plus a time-wise unwrap via
``apply_ufunc`` with time in one chunk.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from granxr.analyses import _common as C

__all__ = ["inertia", "diffusion_tensor"]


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
    r0 = r.fillna(0.0)
    rc = (m * r0).sum("particle") / M
    d = (r0 - rc).where(valid, 0.0)
    dx, dy = d.sel(spatial="x", drop=True), d.sel(spatial="y", drop=True)
    gxx = (m * dx * dx).sum("particle")
    gyy = (m * dy * dy).sum("particle")
    gxy = (m * dx * dy).sum("particle")
    return gxx, gxy, gyy, M, rc


def _unwrap_half_angle(theta2: xr.DataArray) -> xr.DataArray:
    if C.is_dask(theta2):
        theta2 = theta2.chunk({"time": -1})
    return 0.5 * xr.apply_ufunc(np.unwrap, theta2, input_core_dims=[["time"]],
                                output_core_dims=[["time"]], kwargs={"axis": -1},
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
