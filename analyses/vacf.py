"""Normalised velocity autocorrelation C(t) (paper eq. c-t), its integral and the relaxation time.

    C(k dt) = ( <v(t0 + k dt) . v(t0)> - |<v>|^2 ) / ( <v^2> - |<v>|^2 )

``<v(t0+t).v(t0)>`` is averaged over particles (or escape trajectories) and all time origins
with valid pairs (masked FFT correlation, :func:`granxr.analyses._kernels.vacf_parts`);
``<v>`` and ``<v^2>`` are averages over every valid sample, so C(0) = 1 exactly.

* :func:`vacf` -> (..., lag), dimensionless.
* :func:`vacf_error` -> (..., lag) standard error of C(t): C_b(t) of each of ``n_blocks`` blocks
  of particles / trajectories (each normalised by its own <v>, <v^2>), err = std_b / sqrt(n_b)
  (:func:`granxr.analyses._common.block_stderr`); a single particle (one block) falls back to
  ``n_blocks`` consecutive time segments (lags beyond a segment: NaN). err(0) = 0.
* :func:`vacf_integral` -> (..., lag) cumulative trapezoid int_0^t C dt' (time units); in the
  diffusive regime D ~ <v^2>/2 x this integral (2D Green-Kubo, per component <v_x^2> = <v^2>/2).
* :func:`relaxation_time` -> Dataset of (...) scalars:

  - ``tau_r``: first zero of C (linear interpolation between the bracketing lags); NaN if C never
    reaches 0. Hinges on where a noisy C first touches zero.
  - ``tau_e``: first time C falls to 1/e (linear interpolation); = tau for C = exp(-t/tau).
  - ``t_star``: the noise-floor cutoff, the first lag where C < ``floor_sigmas`` x C_err (the
    noise floor; C_err from :func:`vacf_error`) or C <= 0, whichever comes first; NaN if neither.
  - ``tau_int`` = int_0^{t*} C dt (trapezoid over the lags 0..t*); for C = exp(-t/tau) this is
    tau (1 - e^{-t*/tau}), i.e. tau minus ~ tau x floor.
  - ``tau_e_err`` / ``tau_int_err``: std / sqrt(n) of the same estimators on the per-block C_b
    (``tau_int`` of a block integrated to the common t*).
  - ``collisions``, ``collisions_e``, ``collisions_int``: tau_r, tau_e, tau_int x the collision
    rate per particle (when ``collisions`` / ``tracer_collisions`` are recorded; paper: tau_r ~ 20,
    ~200 collisions, L = 60).

  White-noise velocities (C = 1, 0, 0...): tau_e = (1 - 1/e) dt, tau_int = dt / 2, t* = dt.

Shapes: ``velocity`` (..., time, particle, spatial) or ``tracer_velocity``
(..., trajectory, time, spatial); leading sweep dims are kept; dask in, dask out (the per-block
sums of one pass over the data give both C and C_err).
"""

from __future__ import annotations

import functools

import numpy as np
import xarray as xr
from granxr.analyses import _common as C
from granxr.analyses import sparse
from granxr.analyses._kernels import first_crossing, first_zero, integral_to, noise_cutoff, vacf_parts
from granxr.analyses._zarr_direct import direct

__all__ = ["vacf", "vacf_error", "vacf_integral", "relaxation_time"]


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


def _packed(ds: xr.Dataset, species: str | None, all_data: bool, n_blocks: int | None):
    """Per-block VACF sums packed (..., block, out = [corr | pairs | sum v | count]), their
    sizes, and the member dim ("particle" or "trajectory")."""
    v, member = _velocities(ds, species, all_data)
    v = direct(v)
    T = v.sizes["time"]
    vb = C.blocked(v, member, n_blocks, core=("time", "spatial"))
    sizes = (T, T, v.sizes["spatial"], None)
    packed = xr.apply_ufunc(
        functools.partial(C.map_parts, vacf_parts, ncore=[3], out_sizes=sizes),
        vb,
        input_core_dims=[["time", "member", "spatial"]],  # time-major, as stored
        output_core_dims=[["out"]],
        kwargs={"workers": 1 if C.is_dask(vb) else -1},
        dask="allowed",  # one blockwise task per particle block (C.map_parts)
    )
    return packed, sizes, member


def _label_c(out: xr.DataArray, ds: xr.Dataset, species: str | None) -> xr.DataArray:
    out = out.assign_coords(lag=C.lag_coord(ds["time"]))
    return C.label(out, ds, "1", "velocity autocorrelation C(t)", name="C",
                   species=species if species is not None else "all")


def vacf(ds: xr.Dataset, species: str | None = None, all_data: bool = False,
         online: bool | None = None) -> xr.DataArray:
    """Normalised VACF C(t), dims (..., lag). ``species`` selects "s"/"b" particles; for escape
    data ``all_data=False`` stops at the smallest exit time like :func:`granxr.analyses.msd`.
    ``online``: the run's online multiple-tau ⟨v(0)·v(t)⟩ (``vacf_online``) divided by its lag-0
    value, instead of the frames (default: only when the run has no particle frames); log-spaced
    frames are averaged over every pair of frames (:mod:`granxr.analyses.sparse`)."""
    if not C.is_escape(ds, species):
        if online or (online is None and "velocity" not in ds and "vacf_online" in ds):
            cvv = sparse.online(ds, "vacf_online", species)
            return C.label(cvv / cvv.isel(lag=0), ds, "1", "velocity autocorrelation C(t)", name="C",
                           species=species if species is not None else "all",
                           vacf_estimator="online multiple-tau correlator (granxr.multitau)")
        if not C.uniform(ds["time"]):
            return sparse.vacf_pairs(ds, species)
    packed, sizes, _ = _packed(ds, species, all_data, None)
    out = C.reduce_blocks(packed, _normalised, sizes[0], sizes=sizes)
    return _label_c(out, ds, species)


def _block_curves(ds: xr.Dataset, species: str | None, all_data: bool, n_blocks: int,
                  packed: xr.DataArray | None = None, sizes=None, member: str | None = None):
    """C_b(t) of each block (..., block, lag) and how the blocks were made."""
    if packed is None:
        packed, sizes, member = _packed(ds, species, all_data, n_blocks)
    T = sizes[0]
    if packed.sizes["block"] >= 2 or member == "trajectory":
        cb = xr.apply_ufunc(_normalised, packed, input_core_dims=[["out"]], output_core_dims=[["lag"]],
                            kwargs={"sizes": sizes}, dask="parallelized", output_dtypes=[np.float64],
                            dask_gufunc_kwargs={"output_sizes": {"lag": T}})
        plural = "trajectories" if member == "trajectory" else "particles"
        return cb.assign_coords(lag=C.lag_coord(ds["time"])), f"blocks of {plural}"
    # a single particle: consecutive time segments, C of each up to its own length
    nb = max(1, int(n_blocks))
    seg = T // nb
    lag = C.lag_coord(ds["time"])
    if seg < 4 or nb < 2:
        return (vacf(ds, species, all_data) * np.nan).expand_dims(block=1), "time segments"
    curves = [vacf(ds.isel(time=slice(i * seg, (i + 1) * seg)), species, all_data).drop_vars("lag")
              .pad(lag=(0, T - seg)) for i in range(nb)]
    cb = xr.concat(curves, "block").assign_coords(lag=lag)
    return (cb.chunk({"lag": -1}) if C.is_dask(cb) else cb), "time segments"


def _error_of(cb: xr.DataArray, ds: xr.Dataset, how: str) -> xr.DataArray:
    err = C.block_stderr(cb).transpose(*[d for d in cb.dims if d != "block"])
    return C.label(err, ds, "1", f"standard error of C(t) ({how})", name="C_err",
                   n_blocks=int(cb.sizes["block"]), **{k: v for k, v in cb.attrs.items()
                                                      if k == "species"})


def vacf_error(ds: xr.Dataset, species: str | None = None, all_data: bool = False,
               n_blocks: int = 8) -> xr.DataArray:
    """Standard error of :func:`vacf` at each lag, dims (..., lag): C_b(t) of ``n_blocks`` blocks
    of particles / trajectories, std_b / sqrt(n_b) (one particle: blocks of time). NaN where
    fewer than 2 blocks have data."""
    cb, how = _block_curves(ds, species, all_data, n_blocks)
    return _error_of(cb, ds, how)


def vacf_integral(c: xr.DataArray) -> xr.DataArray:
    """Cumulative trapezoid int_0^t C(t') dt' along ``lag`` (units: time)."""
    out = c.cumulative_integrate("lag")
    attrs = dict(c.attrs)
    return C.label(out, None, "time", "integral of C(t)", name="int_C", **{k: v for k, v in attrs.items()
                                                            if k not in ("units", "long_name")})


def _times(c, err, t, sigmas):
    """c, err (..., K) -> (..., 3): tau_e (1/e crossing), t* (noise-floor cutoff), tau_int."""
    tau_e = first_crossing(c, t, np.exp(-1.0))
    t_star = noise_cutoff(c, err, t, sigmas)
    return np.stack([tau_e, t_star, integral_to(c, t, t_star)], axis=-1)


def _block_times(cb, t, t_star):
    """per-block c_b (..., K), common t* (...) -> (..., 2): tau_e and int_0^{t*} c_b of the block."""
    return np.stack([first_crossing(cb, t, np.exp(-1.0)), integral_to(cb, t, t_star)], axis=-1)


def _lag_ufunc(func, *args, n_out, core, kwargs=None):
    return xr.apply_ufunc(func, *args, input_core_dims=core, output_core_dims=[["q"]],
                          kwargs=kwargs or {}, dask="parallelized", output_dtypes=[np.float64],
                          dask_gufunc_kwargs={"output_sizes": {"q": n_out}})


def relaxation_time(ds: xr.Dataset, species: str | None = None, c: xr.DataArray | None = None,
                    all_data: bool = False, n_blocks: int = 8, floor_sigmas: float = 2.0,
                    c_err: xr.DataArray | None = None) -> xr.Dataset:
    """Relaxation times of C(t): Dataset ``tau_r`` (first zero), ``tau_e`` (1/e), ``tau_int``
    (integral of C up to the noise-floor cutoff ``t_star``), ``tau_e_err``, ``tau_int_err`` and,
    when collisions are recorded, ``collisions`` / ``collisions_e`` / ``collisions_int`` (tau x
    collision rate per particle: 2 dN_coll / (N dt); escape: tracer collisions per unit time).

    ``c`` may be a precomputed :func:`vacf` (``c_err`` a precomputed :func:`vacf_error`) to avoid
    recomputing it; C_err (and the block errors) come from ``n_blocks`` blocks of particles /
    trajectories of ``ds`` (one pass over the data yields C and C_err). ``floor_sigmas``: the
    cutoff t* is the first lag where C < floor_sigmas x C_err or C <= 0. ``all_data``: escape
    data as in :func:`vacf`. See the module docstring for the definitions.
    """
    from granxr.analyses.collisions import collision_frequency

    if c is None or c_err is None:
        packed, sizes, member = _packed(ds, species, all_data, n_blocks)
        if c is None:
            c = _label_c(C.reduce_blocks(packed, _normalised, sizes[0], sizes=sizes), ds, species)
        cb, how = _block_curves(ds, species, all_data, n_blocks, packed, sizes, member)
        if c_err is None:
            c_err = _error_of(cb, ds, how)
    else:
        cb, how = None, "given C_err"
    lag = c["lag"]
    res = _lag_ufunc(_times, c, c_err, lag, n_out=3, core=[["lag"], ["lag"], ["lag"]],
                     kwargs={"sigmas": float(floor_sigmas)})
    tau_e, t_star, tau_int = (res.isel(q=i, drop=True) for i in range(3))
    tau = xr.apply_ufunc(first_zero, c, lag, input_core_dims=[["lag"], ["lag"]],
                         dask="parallelized", output_dtypes=[np.float64])
    floor = f"first lag where C < {floor_sigmas:g} x C_err (standard error, {how}) or C <= 0"
    out = xr.Dataset(attrs=dict(ds.attrs))
    out["tau_r"] = C.label(tau, ds, "time", "relaxation time tau_r (first zero of C)")
    out["tau_e"] = C.label(tau_e, ds, "time", "relaxation time tau_e (C falls to 1/e)")
    out["tau_int"] = C.label(tau_int, ds, "time", "relaxation time tau_int = int_0^t* C dt",
                             cutoff=floor)
    out["t_star"] = C.label(t_star, ds, "time", "noise-floor cutoff t* of C", definition=floor)
    if cb is not None:
        bt = _lag_ufunc(_block_times, cb, lag, t_star, n_out=2, core=[["lag"], ["lag"], []])
        nb = int(cb.sizes["block"])
        for i, k in enumerate(("tau_e", "tau_int")):
            err = C.block_stderr(bt.isel(q=i, drop=True))
            out[k + "_err"] = C.label(err, ds, "time", f"standard error of {k} ({how})",
                                      n_blocks=nb, note="NaN unless at least 2 blocks have a value")
    coll_vars = ("collisions", "tracer_collisions")
    if any(v in ds for v in coll_vars):
        rate = collision_frequency(ds)["frequency"]
        for k, suffix in (("tau_r", ""), ("tau_e", "_e"), ("tau_int", "_int")):
            out["collisions" + suffix] = C.label(out[k] * rate, ds, "1",
                                                 f"collisions per particle within {k}")
    return out
