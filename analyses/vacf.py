"""Normalised velocity autocorrelation C(t) (paper eq. c-t), its integral and the relaxation time.

    C(k dt) = ( <v(t0 + k dt) . v(t0)> - |<v>|^2 ) / ( <v^2> - |<v>|^2 )

``<v(t0+t).v(t0)>`` is averaged over particles (or escape trajectories) and all time origins
with valid pairs (masked FFT correlation, :func:`granxr.analyses._kernels.vacf_parts`);
``<v>`` and ``<v^2>`` are averages over every valid sample, so C(0) = 1 exactly.

* :func:`vacf` -> (..., lag), dimensionless.
* :func:`vacf_integral` -> (..., lag) cumulative trapezoid int_0^t C dt' (time units); in the
  diffusive regime D ~ <v^2>/2 x this integral (2D Green-Kubo, per component <v_x^2> = <v^2>/2).
* :func:`relaxation_time` -> Dataset ``tau_r`` (first zero of C, linear interpolation) and
  ``collisions`` = tau_r x collision rate per particle (paper: tau_r ~ 20, ~200 collisions, L = 60).

Shapes: ``velocity`` (..., time, particle, spatial) or ``tracer_velocity``
(..., trajectory, time, spatial); leading sweep dims are kept; dask in, dask out.
"""

from __future__ import annotations

import functools

import numpy as np
import xarray as xr
from granxr.analyses import _common as C
from granxr.analyses._kernels import first_zero, vacf_parts

__all__ = ["vacf", "vacf_integral", "relaxation_time"]


def _velocities(ds: xr.Dataset, species: str | None, all_data: bool):
    if C.is_escape(ds, species):
        v = ds["tracer_velocity"].astype(np.float64, copy=False)
        if not all_data and "exit_time" in ds:
            v = v.where(~(ds["time"] >= ds["exit_time"].min("trajectory", skipna=True)))
        return v, "trajectory"
    sel = C.select_species(ds, species)
    return sel["velocity"].astype(np.float64, copy=False), "particle"


def _normalised(p, sizes):
    """Packed block-summed [corr | pairs | sum v | count] -> C(t) (..., lag)."""
    corr, pairs, vsum, count = C.unpack(p, sizes)
    with np.errstate(invalid="ignore", divide="ignore"):  # no valid sample: NaN
        m2 = ((vsum / count[..., None]) ** 2).sum(-1)[..., None]  # |<v>|^2
        cvv = corr / np.where(pairs > 0, pairs, np.nan)
        return (cvv - m2) / (cvv[..., :1] - m2)


def vacf(ds: xr.Dataset, species: str | None = None, all_data: bool = False) -> xr.DataArray:
    """Normalised VACF C(t), dims (..., lag). ``species`` selects "s"/"b" particles; for escape
    data ``all_data=False`` stops at the smallest exit time like :func:`granxr.analyses.msd`."""
    v, member = _velocities(ds, species, all_data)
    T = v.sizes["time"]
    vb = C.blocked(v, member, None, core=("time", "spatial"))
    sizes = (T, T, v.sizes["spatial"], None)
    packed = xr.apply_ufunc(
        functools.partial(C.map_parts, vacf_parts, ncore=[3], out_sizes=sizes),
        vb,
        input_core_dims=[["time", "member", "spatial"]],  # time-major, as stored
        output_core_dims=[["out"]],
        kwargs={"workers": 1 if C.is_dask(vb) else -1},
        dask="allowed",  # one blockwise task per particle block (C.map_parts)
    )
    out = C.reduce_blocks(packed, _normalised, T, sizes=sizes)
    out = out.assign_coords(lag=C.lag_coord(ds["time"]))
    return C.label(out, ds, "1", "velocity autocorrelation C(t)", name="C",
                   species=species if species is not None else "all")


def vacf_integral(c: xr.DataArray) -> xr.DataArray:
    """Cumulative trapezoid int_0^t C(t') dt' along ``lag`` (units: time)."""
    out = c.cumulative_integrate("lag")
    attrs = dict(c.attrs)
    return C.label(out, None, "time", "integral of C(t)", name="int_C", **{k: v for k, v in attrs.items()
                                                            if k not in ("units", "long_name")})


def relaxation_time(ds: xr.Dataset, species: str | None = None, c: xr.DataArray | None = None) -> xr.Dataset:
    """tau_r: first time where C(t) reaches 0 (linear interpolation between the bracketing lags),
    and the number of collisions per particle within tau_r (rate from ``collisions``:
    2 dN_coll / (N dt); escape: tracer collisions per unit time).

    ``c`` may be a precomputed :func:`vacf` to avoid recomputing it.
    """
    from granxr.analyses.collisions import collision_frequency

    if c is None:
        c = vacf(ds, species=species)
    tau = xr.apply_ufunc(first_zero, c, c["lag"], input_core_dims=[["lag"], ["lag"]],
                         dask="parallelized", output_dtypes=[np.float64])
    tau = C.label(tau, ds, "time", "relaxation time tau_r (first zero of C)")
    out = xr.Dataset({"tau_r": tau}, attrs=dict(ds.attrs))
    coll_vars = ("collisions", "tracer_collisions")
    if any(v in ds for v in coll_vars):
        rate = collision_frequency(ds)["frequency"]
        out["collisions"] = C.label(tau * rate, ds, "1", "collisions per particle within tau_r")
    return out
