"""Bulk escapes: the paper's single-tracer escape protocol read off a stationary walled run.

The paper measures diffusion with walls by releasing one tracer at the centre and following it
until it touches a wall: one escape per release, so hundreds of releases give hundreds of
escapes. A stationary walled run holds far more: every disk that is in the central region at
some instant t0 is, from then on, a tracer released there from the gas's own equilibrium (its
velocity is the bath's, its neighbours are undisturbed), and it escapes when it first comes
within ``margin`` of a wall. :func:`bulk_escapes` turns the frames of such a run into an escape
dataset (``granxr.trajectory/1``, protocol ``escape``) whose trajectories are these (disk,
origin) pairs, so every escape analysis applies as it is: ``ds.gran.msd()`` (below the smallest
exit time, as in the paper, or with ``all_data``), ``ds.gran.diffusion(t1, t2)``,
``ds.gran.vacf()``.

How it relates to the single-tracer protocol: for a tracer of the bath's own size and mass
both estimate ⟨|r(t) − r(0)|²⟩ of a disk that starts at the centre of the walled box in
equilibrium, until the walls are felt. The protocol's release moves the tracer and re-inserts
the bath disks in its way (a small, short perturbation); the bulk version starts from the
unperturbed gas, at any point of a central disc of radius ``region`` instead of the exact
centre (the walls are then ``region`` nearer at most). In a window t ≤ t_w where no trajectory
reaches the walls both are the bulk MSD of the walled gas; ``exit_time`` tells which
trajectories left before t_w (``msd()`` stops at the smallest exit time, ``attrs`` count them).
Trajectories of one run share its collective modes: take errors over runs (seeds), not over
the trajectories of one run.

Contract::

    bulk_escapes(ds, region=None, margin=0.0, follow=None, origin_every=None) -> Dataset
    # ds: stationary, frames on a uniform time grid, at least one walled axis;
    #     position (T, N, 2), velocity (T, N, 2), radius (N,)
    # region: radius of the central disc (default L/10); margin: the surface-to-wall distance
    #     at which a disk has escaped (0: it touches the wall, the paper's rule);
    # follow: how long each trajectory is followed (default a quarter of the run);
    # origin_every: time between origins (default: follow, so a disk's trajectories do not
    #     overlap in time; smaller reuses frames)
    # -> escape dataset: tracer_position, tracer_velocity (trajectory, time, spatial),
    #    NaN after the exit; tracer_collisions (trajectory, time) NaN (frames do not count a
    #    disk's collisions); exit_time (trajectory,) NaN if still in after ``follow``;
    #    coordinates disk (the run's particle index), origin_time, disk_radius (trajectory,)

The same escapes are kept online by the run itself with ``correlators.bulk_follow``
(:mod:`granxr.multitau`: ``bulk_msd``, ``bulk_count``, ``bulk_exits`` on ``bulk_lag``, no
particle frames); :func:`bulk_diffusion` reads D off either::

    bulk_diffusion(ds, t_min=1.0, t_max=2.0, species=None) -> Dataset
    # D (the slope of a least-squares line through the MSD at the lags in [t_min, t_max], / 4),
    # intercept, trajectories (followed from their origin), exited_fraction (of them, at a wall
    # by t_max), t_min, t_max; ds: a run with bulk_msd (online) or an escape dataset of
    # bulk_escapes (its MSD below every exit, the trajectories that are still in)

The exit is detected at frame resolution: exit_time is the first frame time at which the disk's
surface is within ``margin`` of a wall (an upper bound of the true first passage, by at most one
frame interval).
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr
from granxr.analyses import _common as C

__all__ = ["bulk_escapes", "bulk_diffusion"]


def _walled(ds: xr.Dataset):
    """The run's :class:`granxr.boundary.Boundary`, which must have walls."""
    from granxr.boundary import make_boundary

    b = make_boundary(str(ds.attrs["boundary"]), float(ds.attrs["box"]))
    if not b.walls:
        raise ValueError(f"bulk_escapes() needs walls: this run's boundary is {ds.attrs['boundary']!r} "
                         f"(every axis periodic: no wall to escape to)")
    return b


def bulk_escapes(ds: xr.Dataset, region: float | None = None, margin: float = 0.0, follow: float | None = None,
                 origin_every: float | None = None) -> xr.Dataset:
    """Every disk in the central disc of a stationary walled run, followed until it comes within
    ``margin`` of a wall, as an escape dataset: its (disk, origin) trajectories. Parameters and
    layout: the module docstring."""
    C.require_stationary(ds, "bulk_escapes")
    if "velocity" not in ds:
        raise ValueError("bulk_escapes() needs particle frames (position and velocity)")
    if not C.uniform(ds["time"]):
        raise ValueError("bulk_escapes() needs frames on a uniform time grid (this run's are log-spaced)")
    box = _walled(ds)
    L = float(ds.attrs["box"])
    t = np.asarray(ds["time"].values, dtype=np.float64)
    T = t.size
    dt = C.frame_dt(ds["time"])
    region = 0.1 * L if region is None else float(region)
    follow = 0.25 * (t[-1] - t[0]) if follow is None else float(follow)
    every = follow if origin_every is None else float(origin_every)
    if not (region > 0 and follow > 0 and every > 0 and margin >= 0):
        raise ValueError(f"bulk_escapes(): region, follow and origin_every must be > 0 and margin >= 0, "
                         f"got {region}, {follow}, {every}, {margin}")
    n_follow = int(round(follow / dt)) + 1
    step = max(1, int(round(every / dt)))
    starts = np.arange(0, T - n_follow + 1, step)
    if starts.size == 0:
        raise ValueError(f"bulk_escapes(): follow = {follow:g} is longer than the run ({t[-1] - t[0]:g})")
    x = np.asarray(C.positions(ds).transpose("time", "particle", "spatial").values, dtype=np.float64)
    v = np.asarray(ds["velocity"].transpose("time", "particle", "spatial").values, dtype=np.float64)
    R = np.broadcast_to(np.asarray(ds["radius"].values, dtype=np.float64), (x.shape[1],))
    # surface-to-wall distance per frame and disk along the walled axes (periodic axes: inf)
    gap = box.gap(x, R)
    out_frame = gap <= margin  # (T, N)
    centre = np.array([L / 2, L / 2])
    pos, vel, exits, who, when = [], [], [], [], []
    for s in starts:
        r0 = x[s]
        inside = np.flatnonzero((((r0 - centre) ** 2).sum(1) < region ** 2) & ~out_frame[s])
        if inside.size == 0:
            continue
        seg = out_frame[s:s + n_follow, inside]           # (n_follow, m)
        gone = seg.any(0)
        first = np.where(gone, seg.argmax(0), n_follow)   # the first frame out
        keep = np.arange(n_follow)[:, None] < first[None, :]
        p = np.where(keep[..., None], x[s:s + n_follow, inside], np.nan)
        u = np.where(keep[..., None], v[s:s + n_follow, inside], np.nan)
        pos.append(p.transpose(1, 0, 2))
        vel.append(u.transpose(1, 0, 2))
        exits.append(np.where(gone, first * dt, np.nan))
        who.append(inside)
        when.append(np.full(inside.size, t[s] - t[0]))
    if not pos:
        raise ValueError(f"bulk_escapes(): no disk in the central disc of radius {region:g} at any origin")
    P, V = np.concatenate(pos), np.concatenate(vel)
    exit_time = np.concatenate(exits)
    J = P.shape[0]
    lag = np.arange(n_follow) * dt
    from granxr.schema import attrs_for

    data = {
        "tracer_position": xr.Variable(("trajectory", "time", "spatial"), P, attrs=attrs_for("tracer_position")),
        "tracer_velocity": xr.Variable(("trajectory", "time", "spatial"), V, attrs=attrs_for("tracer_velocity")),
        "tracer_collisions": xr.Variable(("trajectory", "time"), np.full(P.shape[:2], np.nan),
                                         attrs={**attrs_for("tracer_collisions"),
                                                "comment": "unknown: frames do not count a disk's collisions"}),
        "exit_time": xr.Variable(("trajectory",), exit_time, attrs=attrs_for("exit_time")),
    }
    particle = np.concatenate(who)
    coords = {
        "time": xr.Variable(("time",), lag, attrs=attrs_for("time")),
        "trajectory": xr.Variable(("trajectory",), np.arange(J, dtype=np.int64), attrs=attrs_for("trajectory")),
        "spatial": xr.Variable(("spatial",), np.array(["x", "y"], dtype=object)),
        "disk": xr.Variable(("trajectory",), particle.astype(np.int64), attrs={"long_name": "the run's particle index"}),
        "origin_time": xr.Variable(("trajectory",), np.concatenate(when), attrs=attrs_for("time")),
        "disk_radius": xr.Variable(("trajectory",), R[particle], attrs=attrs_for("radius")),
    }
    attrs = {**ds.attrs, "protocol": "escape",
             "escape_estimator": "bulk: every disk in the central disc at an origin, followed until its surface "
                                 "is within the margin of a wall (granxr.analyses.bulk)",
             "bulk_region": region, "bulk_margin": float(margin), "bulk_follow": follow,
             "bulk_origin_every": every, "bulk_origins": int(starts.size),
             "bulk_exited": int(np.isfinite(exit_time).sum())}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def window_line(t: np.ndarray, y: np.ndarray, t_min: float, t_max: float) -> tuple[float, float]:
    """(slope, intercept) of the least-squares line through y(t) at the lags in [t_min, t_max]
    (edges with a round-off tolerance); at least two such lags, else ValueError."""
    from granxr.analyses._kernels import linfit_window

    if np.sum((t >= t_min - 1e-9) & (t <= t_max + 1e-9) & np.isfinite(y)) < 2:
        raise ValueError(f"bulk_diffusion(): fewer than 2 lags with data in [{t_min:g}, {t_max:g}]")
    slope, icpt = linfit_window(y, t, np.asarray(t_min - 1e-9), np.asarray(t_max + 1e-9))
    return float(slope), float(icpt)


def bulk_diffusion(ds: xr.Dataset, t_min: float = 1.0, t_max: float = 2.0, species: str | None = None) -> xr.Dataset:
    """D of the bulk escapes on the lags [t_min, t_max], from a run's online ``bulk_msd`` or an
    escape dataset of :func:`bulk_escapes`. Layout: the module docstring."""
    if not 0 <= t_min < t_max:
        raise ValueError(f"bulk_diffusion(): need 0 <= t_min < t_max, got {t_min}, {t_max}")
    if "bulk_msd" in ds:
        n = ds["bulk_count"]
        if species is not None:
            if species not in [str(x) for x in ds["type"].values]:
                raise ValueError(f"no particle of type {species!r} in bulk_msd; present: "
                                 f"{', '.join(str(x) for x in ds['type'].values)}")
            n = n.sel(type=[species])
        m = ds["bulk_msd"].sel(type=n["type"])
        cnt = n.sum("type").values.astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            msd = (m.fillna(0.0) * n).sum("type").values / cnt
        t = np.asarray(ds["bulk_lag"].values, dtype=np.float64)
        start = cnt[0]
        left = float(cnt[t <= t_max + 1e-9][-1]) if np.any(t <= t_max + 1e-9) else math.nan
        how = "online (correlators.bulk_follow)"
    elif "exit_time" in ds and "disk" in ds.coords:
        from granxr.analyses.msd import escape_displacement2

        d2 = escape_displacement2(ds, all_data=True)
        t = np.asarray(d2["lag"].values, dtype=np.float64)
        msd = np.asarray(d2.mean("trajectory", skipna=True).values, dtype=np.float64)
        start = float(ds.sizes["trajectory"])
        e = np.asarray(ds["exit_time"].values, dtype=np.float64)
        left = start - float(np.sum(np.isfinite(e) & (e <= t_max + 1e-9)))
        how = "frames (bulk_escapes)"
    else:
        raise ValueError("bulk_diffusion() needs a run with the online bulk escapes (correlators.bulk_follow) "
                         "or the escape dataset of bulk_escapes()")
    if t_max > t[-1] + 1e-9:
        raise ValueError(f"bulk_diffusion(): t_max = {t_max:g} is past the followed time ({t[-1]:g})")
    slope, icpt = window_line(t, msd, t_min, t_max)
    out = xr.Dataset({
        "D": xr.DataArray(slope / 4.0, attrs={"units": "length^2/time", "long_name": "bulk diffusion coefficient"}),
        "intercept": xr.DataArray(icpt, attrs={"units": "length^2"}),
        "trajectories": xr.DataArray(int(start), attrs={"units": "1", "long_name": "trajectories followed"}),
        "exited_fraction": xr.DataArray(1.0 - left / start if start else math.nan,
                                        attrs={"units": "1", "long_name": "fraction at a wall by t_max"}),
        "t_min": xr.DataArray(float(t_min), attrs={"units": "time"}),
        "t_max": xr.DataArray(float(t_max), attrs={"units": "time"}),
    })
    out.attrs.update(estimator=f"bulk escapes, {how}: a least-squares line through the MSD of the "
                               f"trajectories still in, D = slope / 4")
    return out
