"""Collision frequency and mean time between collisions (paper: tau_c, ~200 collisions in tau_r).

Stationary protocol: ``collisions`` (..., time) is the cumulative number of *pair* collisions.
Each pair collision counts for both partners, so the rate per particle is

    omega = 2 (c_last - c_first) / (N (t_last - t_first)),     tau_c = 1 / omega,

N = number of particles with a valid ``mass`` (NaN-padded sweep particles are not counted).

Escape protocol: ``tracer_collisions`` (..., trajectory, time) counts the tracer's own
collisions since release (NaN after exit); omega = sum_j c_j(last) / sum_j t_j(last) over
trajectories (total collisions over total observed time).

Returns a Dataset with ``frequency`` (1/time) and ``tau_c`` (time), leading sweep dims kept,
lazy for dask inputs (plain xarray reductions).
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from granxr.analyses import _common as C

__all__ = ["collision_frequency"]


def collision_frequency(ds: xr.Dataset) -> xr.Dataset:
    """Collision rate per particle ``frequency`` and mean free time ``tau_c`` = 1/frequency."""
    if C.protocol(ds) == "escape":
        c = ds["tracer_collisions"].astype(np.float64, copy=False)
        t = ds["time"].where(c.notnull())
        t_obs = (t - ds["time"].isel(time=0)).max("time")
        rate = c.max("time").sum("trajectory") / t_obs.sum("trajectory").where(lambda x: x > 0)
        how = "tracer collisions / observed time, summed over trajectories"
    else:
        c = ds["collisions"].astype(np.float64, copy=False)
        t = ds["time"].where(c.notnull())
        n = ds["mass"].notnull().sum("particle")
        dt = t.max("time") - t.min("time")
        rate = 2.0 * (c.max("time") - c.min("time")) / (n * dt.where(dt > 0))
        how = "2 x pair collisions / (N x duration)"
    rate = C.label(rate, ds, "1/time", "collision frequency per particle", method=how)
    tau = C.label(1.0 / rate.where(rate > 0), ds, "time",
                  "mean time between collisions tau_c (NaN without collisions)")
    return xr.Dataset({"frequency": rate, "tau_c": tau}, attrs=dict(ds.attrs))
