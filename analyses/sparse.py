"""MSD and C(t) of runs without a uniform frame grid: log-spaced frames, or no frames at all.

Two routes, chosen by :func:`granxr.analyses.msd` and :func:`granxr.analyses.vacf`:

* **frame pairs** (``run.frames = "log"``, or any other non-uniform ``time`` whose frames lie on
  a common grid, integer multiples of one step): every pair of frames (t_i < t_j) gives one time
  origin at lag t_j − t_i; the lags are the distinct differences, each averaged over its pairs and
  the particles. O(T² N) for T frames; a log-spaced run has T ~ 10² frames. The result's ``lag``
  coordinate holds only the lags the frames have, and a ``pairs`` coordinate how many frame pairs
  each averages.
* **online** (``[correlators]``: ``msd_online``, ``vacf_online`` from :mod:`granxr.multitau`):
  the per-type sums the engine accumulated during the run, combined over the selected types
  (weighted by ``type_count``). Used when the run has no particle frames, or when asked for.

Shapes: ``position`` / ``velocity`` (..., time, particle, spatial) -> (..., lag); ``msd_online``
(..., type, lag) -> (..., lag). Leading (sweep) dims are kept; dask inputs stay lazy (one task
per sweep member: the particles of a run are brought into one chunk, which log-spaced frames
keep small).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from granxr.analyses import _common as C

__all__ = ["pair_lags", "msd_pairs", "vacf_pairs", "online"]


#: the grid step is the smallest frame interval divided by at most this
MAX_DIVISOR = 1000

#: frame times within this many grid steps of a grid point are on it (round-off)
GRID_TOL = 1e-6


def _grid_step(t: np.ndarray) -> float:
    """The largest step dt = min(diff t) / q, q = 1 ... MAX_DIVISOR, of which every t - t[0] is an
    integer multiple (to GRID_TOL steps); ValueError if there is none."""
    d = np.diff(t)
    if not (d > 0).all():
        raise ValueError("time: the frame times must increase")
    base = float(d.min())
    rel = (t - t[0]) / base
    for q in range(1, MAX_DIVISOR + 1):
        x = rel * q
        if np.abs(x - np.rint(x)).max() <= GRID_TOL:
            return base / q
    raise ValueError(f"time: the {t.size} frame times are not on a common grid (integer multiples of one "
                     f"step, down to 1/{MAX_DIVISOR} of the smallest interval {base:g}); the frame-pair "
                     f"MSD and C(t) average pairs of frames by their lag on such a grid: times written "
                     f"with few digits can be put back on theirs, "
                     f"ds.assign_coords(time=np.round(ds.time / dt) * dt)")


def pair_lags(time: xr.DataArray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(integer frame steps (T,), distinct lag steps (K,), pairs per lag (K,), grid step): the
    frames' times are integer multiples of the grid step (:func:`_grid_step`)."""
    t = np.asarray(time.values, dtype=np.float64)
    dt = _grid_step(t) if t.size > 1 else 1.0
    steps = np.rint((t - t[0]) / dt).astype(np.int64)
    diffs = (steps[None, :] - steps[:, None])[np.triu_indices(steps.size)]
    lags, pairs = np.unique(diffs, return_counts=True)
    return steps, lags, pairs, dt


def _pairs(a: np.ndarray, steps: np.ndarray, lags: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """Sums over frame pairs and particles: a (T, P, 2) -> (num (K,), den (K,)); NaN samples
    (padded particles) are left out. ``kind``: "msd" |r_j − r_i|², "vacf" v_i·v_j."""
    T = a.shape[0]
    num = np.zeros(lags.size)
    den = np.zeros(lags.size)
    valid = np.isfinite(a).all(-1)
    a = np.where(valid[..., None], a, 0.0)
    for i in range(T):
        rest = a[i:]
        if kind == "msd":
            val = ((rest - a[i]) ** 2).sum(-1)
        else:
            val = (rest * a[i]).sum(-1)
        ok = valid[i:] & valid[i]
        k = np.searchsorted(lags, steps[i:] - steps[i])
        np.add.at(num, k, np.where(ok, val, 0.0).sum(-1))
        np.add.at(den, k, ok.sum(-1))
    return num, den


def _apply(x: xr.DataArray, kind: str):
    steps, lags, pairs, dt = pair_lags(x["time"])
    if C.is_dask(x):
        x = x.chunk({"time": -1, "particle": -1, "spatial": -1})

    def kernel(a):
        out = np.empty(a.shape[:-3] + (2, lags.size))
        for idx in np.ndindex(*a.shape[:-3]):
            out[idx] = _pairs(np.asarray(a[idx], dtype=np.float64), steps, lags, kind)
        return out

    packed = xr.apply_ufunc(kernel, x, input_core_dims=[["time", "particle", "spatial"]],
                            output_core_dims=[["part", "lag"]], dask="parallelized",
                            output_dtypes=[np.float64],
                            dask_gufunc_kwargs={"output_sizes": {"part": 2, "lag": lags.size}})
    units = {k: x["time"].attrs[k] for k in ("units", "dimensionality") if k in x["time"].attrs}
    lag = xr.DataArray(lags * dt, dims="lag", attrs={**units, "long_name": "lag time"})
    num, den = packed.isel(part=0, drop=True), packed.isel(part=1, drop=True)
    coords = {"lag": lag, "pairs": ("lag", pairs, {"long_name": "frame pairs at each lag", "units": "1",
                                                  "dimensionality": "1"})}
    return num.assign_coords(coords), den.assign_coords(coords)


def msd_pairs(ds: xr.Dataset, species: str | None = None) -> xr.DataArray:
    """MSD from every pair of frames (irregular frame times), dims (..., lag)."""
    num, den = _apply(C.positions(C.select_species(ds, species)), "msd")
    return C.label(num / den.where(den > 0), ds, "length^2", "mean square displacement", name="msd",
                   msd_estimator="every pair of frames (log-spaced frames), particle average",
                   species=species if species is not None else "all")


def vacf_pairs(ds: xr.Dataset, species: str | None = None) -> xr.DataArray:
    """Normalised C(t) from every pair of frames, dims (..., lag): (⟨v_i·v_j⟩ − |⟨v⟩|²) / (⟨v²⟩ − |⟨v⟩|²)."""
    v = C.select_species(ds, species)["velocity"].astype(np.float64)
    num, den = _apply(v, "vacf")
    cvv = num / den.where(den > 0)
    vm = v.mean(("time", "particle"), skipna=True)
    m2 = (vm ** 2).sum("spatial")
    out = (cvv - m2) / (cvv.isel(lag=0) - m2)
    return C.label(out, ds, "1", "velocity autocorrelation C(t)", name="C",
                   species=species if species is not None else "all",
                   vacf_estimator="every pair of frames (log-spaced frames)")


def online(ds: xr.Dataset, name: str, species: str | None = None) -> xr.DataArray:
    """``msd_online`` / ``vacf_online`` of the selected type(s), weighted by ``type_count``."""
    if name not in ds:
        raise ValueError(f"this run has no {name!r}: give the scene a [correlators] section")
    val = ds[name]
    if species is not None:
        if species not in [str(t) for t in ds["type"].values]:
            raise ValueError(f"no particle of type {species!r} in {name}; present: "
                             f"{', '.join(str(t) for t in ds['type'].values)}")
        return val.sel(type=species, drop=True)
    n = ds["type_count"].astype(np.float64)
    return (val * n).sum("type", skipna=True) / n.where(val.notnull()).sum("type")
