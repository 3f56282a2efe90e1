"""Mean square displacement (paper eq. D and sec. II.B) on granxr trajectory datasets.

Stationary protocol (time-origin average, FFT, O(P T log T))::

    MSD(k dt) = sum_p sum_t w_pt w_p,t+k |r_p(t+k) - r_p(t)|^2 / sum_p sum_t w_pt w_p,t+k

with r unwrapped across periodic boundaries (``position + image * L``), w = 1 on valid frames
(NaN frames / NaN-padded particles get w = 0), see :mod:`granxr.analyses._kernels` for the
masked-correlation formulation. Without missing data this is the particle average of the usual
per-particle MSD (tidynamics ``msd``, freud ``MSD(mode="window")``).

Escape protocol (tracers released at the centre at t = 0, NaN after the exit)::

    MSD(t) = < |r(t) - r(0)|^2 >_trajectories,   t < min_j t_w,j  (default, paper sec. II.B)

or, with ``all_data=True``, averaged over the trajectories still inside at t.

Shapes: ``position`` (..., time, particle, spatial) -> (..., lag); ``per_particle=True`` keeps
(..., particle, lag); escape ``tracer_position`` (..., trajectory, time, spatial) -> (..., lag).
The lag coordinate is in time units. Leading (sweep) dims are kept; dask-backed inputs give a
dask-backed result (time is brought into one chunk, particles stay split, one partial sum per
particle chunk, combined by ``sum`` over blocks). The unwrapping ``position + image * L`` is done
inside the kernel, block by block (L may be a ``box`` sweep coordinate). Open stores with
time-contiguous chunks (``xr.open_zarr(path, chunks={"time": -1, "particle": 128})``) to avoid a
rechunk (and, on a distributed cluster, transfers between workers). The blocks of a local
uncompressed or zstd Zarr store are read without zarr (:mod:`granxr.analyses._zarr_direct`:
mapped file pages where a block is whole chunks, the same values).

Accuracy: relative error <= ~5e-12 against direct sums at every lag for T = 2e4 (lags < 16
summed directly, see :mod:`granxr.analyses._kernels`); tidynamics' FFT MSD is off by ~4e-9 at
lag 1 on the same data. Eager and lazy results agree to ~2e-13 (different summation order;
the last 16 lags, with few time origins, are summed directly as well).
"""

from __future__ import annotations

import functools

import numpy as np
import xarray as xr
from granxr.analyses import _common as C
from granxr.analyses import sparse
from granxr.analyses._kernels import msd_parts, msd_parts_pp
from granxr.analyses._zarr_direct import direct

__all__ = ["msd", "msd_sums", "escape_displacement2"]


def _packed_sums(ds: xr.Dataset, species: str | None, n_blocks: int | None) -> xr.DataArray:
    """Per-block partial sums of the stationary MSD, packed (..., block, out = [num | den])."""
    ds = C.select_species(ds, species)
    x = direct(C.positions(ds, unwrap=False))
    T = x.sizes["time"]
    core = ["time", "member", "spatial"]  # time-major, as stored
    args = [C.blocked(x, "particle", n_blocks, core=("time", "spatial"))]
    cores = [core]
    if "image" in ds:  # unwrapped inside the kernel (x + image * L), saving a pass over the data
        img = direct(C.drop_dim_coords(ds["image"], "particle"))
        if C.is_dask(x):  # same particle blocks as x
            x_chunks = x.variable.chunks
            assert x_chunks is not None  # dask-backed, hence chunked
            img = img.chunk(dict(zip(x.dims, x_chunks)))
        args += [C.blocked(img, "particle", n_blocks, core=("time", "spatial"), fill=0), C.box_length(ds)]
        cores += [core, []]
    return xr.apply_ufunc(
        functools.partial(C.map_parts, msd_parts, ncore=[len(c) for c in cores], out_sizes=(T, T)),
        *args,
        input_core_dims=cores,
        output_core_dims=[["out"]],
        kwargs={"workers": 1 if C.is_dask(args[0]) else -1},
        dask="allowed",  # one blockwise task per particle block (C.map_parts)
    )


def msd_sums(ds: xr.Dataset, species: str | None = None, n_blocks: int | None = None):
    """Per-block partial sums (num, den), dims (..., block, lag), of the stationary MSD."""
    p = _packed_sums(ds, species, n_blocks)
    T = ds.sizes["time"]
    lag = C.lag_coord(ds["time"])
    num, den = (p.isel(out=slice(a, a + T)).rename(out="lag").assign_coords(lag=lag) for a in (0, T))
    return num, den


def _ratio(p):
    """Packed block-summed [num | den] -> num / den (NaN where no pair of frames)."""
    num, den = C.unpack(p, (p.shape[-1] // 2,) * 2)
    return num / np.where(den > 0, den, np.nan)


def escape_displacement2(ds: xr.Dataset, all_data: bool = False) -> xr.DataArray:
    """|r(t) - r(0)|^2 per trajectory, dims (..., trajectory, lag); NaN from the first exit on
    (default) or only where the trajectory itself has no data (``all_data=True``)."""
    r = ds["tracer_position"].astype(np.float64, copy=False)
    d2 = ((r - r.isel(time=0)) ** 2).sum("spatial", skipna=False)
    if not all_data and "exit_time" in ds:
        tw = ds["exit_time"].min("trajectory", skipna=True)
        d2 = d2.where(~(ds["time"] >= tw))
    lag = C.lag_coord(ds["time"])
    return d2.rename(time="lag").assign_coords(lag=lag)


def msd(ds: xr.Dataset, species: str | None = None, per_particle: bool = False,
        all_data: bool = False, online: bool | None = None) -> xr.DataArray:
    """Mean square displacement <|r(t0 + t) - r(t0)|^2> (stationary) or <|r(t) - r(0)|^2> (escape).

    Parameters
    ----------
    ds : granxr.trajectory/1 dataset (possibly stacked along sweep dims, possibly dask-backed)
    species : "s" (tracer) or "b" (bath) to select particles via the ``species`` coordinate
    per_particle : keep the ``particle`` (``trajectory``) dimension instead of averaging
    all_data : escape only -- use every non-NaN sample instead of stopping at the smallest exit
        time (default False, as in the paper)
    online : use the run's online multiple-tau MSD (``msd_online``, a ``[correlators]`` run:
        :mod:`granxr.analyses.sparse`) instead of its frames; default: only when it has no
        particle frames. Log-spaced frames are averaged over every pair of frames.

    Returns
    -------
    DataArray (..., lag) float64, units length^2, lag coordinate in time units.
    """
    if C.is_escape(ds, species):
        d2 = escape_displacement2(ds, all_data=all_data)
        out = d2 if per_particle else d2.mean("trajectory", skipna=True)
        what = "<|r(t) - r(0)|^2> over trajectories"
        if not all_data:
            what += ", t < min exit time"
        return C.label(out, ds, "length^2", "mean square displacement", name="msd", msd_estimator=what)
    if online or (online is None and "position" not in ds and "msd_online" in ds):
        if per_particle:
            raise ValueError("the online MSD is summed over particles: per_particle needs particle frames")
        return C.label(sparse.online(ds, "msd_online", species), ds, "length^2", "mean square displacement",
                       name="msd", msd_estimator="online multiple-tau correlator (granxr.multitau)",
                       species=species if species is not None else "all")
    if not C.uniform(ds["time"]):
        if per_particle:
            raise ValueError("per_particle needs frames on a uniform time grid (this run's frames are log-spaced)")
        return sparse.msd_pairs(ds, species)
    if per_particle:
        sel = C.select_species(ds, species)
        x = C.positions(sel)
        if C.is_dask(x):
            x = x.chunk({"time": -1, "spatial": -1})
        num, den = xr.apply_ufunc(
            msd_parts_pp, x,
            input_core_dims=[["time", "spatial"]],
            output_core_dims=[["lag"], ["lag"]],
            kwargs={"workers": 1 if C.is_dask(x) else -1},
        dask="parallelized",
            output_dtypes=[np.float64, np.float64],
            dask_gufunc_kwargs={"output_sizes": {"lag": x.sizes["time"]}},
        )
        out = (num / den.where(den > 0)).assign_coords(lag=C.lag_coord(sel["time"]))
        return C.label(out, ds, "length^2", "mean square displacement", name="msd",
                       msd_estimator="per particle, time-origin average")
    out = C.reduce_blocks(_packed_sums(ds, species, None), _ratio, ds.sizes["time"])
    out = out.assign_coords(lag=C.lag_coord(ds["time"]))
    return C.label(out, ds, "length^2", "mean square displacement", name="msd",
                   msd_estimator="time-origin and particle average (FFT)",
                   species=species if species is not None else "all")
