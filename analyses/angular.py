"""Total angular momentum about the centre of mass (or the box centre) and its jumps at box
crossings (paper sec. II.A).

    L_z(t) = sum_k m_k ((x_k - x_c) v_ky - (y_k - y_c) v_kx),   x_c = x_cm (default) or L/2

with the *wrapped* positions (inside the box), as in the paper: when a particle crosses a
periodic boundary its position jumps by -delta_image * L, so L_z jumps although no force acts
(the paper's Delta L_z = -2 l_z for a crossing at the box centre's frame). Between frames t-1
and t the wrap-induced jump is computed exactly from the ``image`` changes (velocities and total
momentum P taken at frame t):

    jump(t) = sum_k m_k (s_k x v_k)_z - (S x P)_z / M,   s_k = -(image_k(t) - image_k(t-1)) L,
    S = sum_k m_k s_k,

so for free flight (constant velocities) L_z(t) - L_z(t-1) = jump(t) to round-off. About the box
centre (``about="box"``) the centre does not move and the second term is absent. Walls exert
forces on the centre of mass, so in a walled box the L_z about the centre of mass changes at
every wall collision; in a circular container of smooth elastic disks the L_z about the box
centre (the container's centre) is the conserved one.

Frames where no particle has a finite position and velocity (NaN padding of a sweep of runs of
different lengths) give NaN, not 0.

Shapes: ``position``, ``velocity``, ``image`` (..., time, particle, spatial), ``mass``
(..., particle) -> Dataset ``L_z`` (..., time); ``jump`` and ``crossings`` (number of particles
whose image changed) (..., time) when ``image`` is present (first frame: 0). Lazy xarray ops.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from granxr.analyses import _common as C

__all__ = ["angular_momentum"]

#: the centres L_z can be taken about
ABOUT = {"centre_of_mass": "the centre of mass", "box": "the box centre (L/2, L/2)"}


def _cross(a: xr.DataArray, b: xr.DataArray) -> xr.DataArray:
    return (a.sel(spatial="x", drop=True) * b.sel(spatial="y", drop=True)
            - a.sel(spatial="y", drop=True) * b.sel(spatial="x", drop=True))


def angular_momentum(ds: xr.Dataset, species: str | None = None, about: str = "centre_of_mass") -> xr.Dataset:
    """Total L_z(t) about the centre of mass (``about="centre_of_mass"``, the paper's) or the box
    centre (``about="box"``), from wrapped positions, and per-frame crossing jumps."""
    if about not in ABOUT:
        raise ValueError(f"about: one of {', '.join(map(repr, ABOUT))}, got {about!r}")
    C.require_stationary(ds, "angular_momentum")
    sel = C.select_species(ds, species)
    r = sel["position"].astype(np.float64, copy=False)
    v = sel["velocity"].astype(np.float64, copy=False)
    valid = r.notnull().all("spatial") & v.notnull().all("spatial")
    m = sel["mass"].astype(np.float64).where(valid, 0.0)
    M = m.sum("particle")
    some = M > 0  # frames with at least one particle
    r0, v0 = r.fillna(0.0), v.fillna(0.0)
    L = C.box_length(sel)
    rc = (m * r0).sum("particle") / M if about == "centre_of_mass" else 0.5 * L
    lz = (m * _cross((r0 - rc).where(valid, 0.0), v0)).sum("particle").where(some)
    out = xr.Dataset(attrs=dict(ds.attrs))
    out["L_z"] = C.label(lz, ds, "mass*length^2/time", f"total angular momentum L_z about {ABOUT[about]}")
    if "image" in sel:
        img = sel["image"].astype(np.float64).fillna(0.0)
        dimg = img.diff("time", label="upper")
        s = -dimg * L
        mt = m.isel(time=slice(1, None))
        vt = v0.isel(time=slice(1, None))
        jump = (mt * _cross(s, vt)).sum("particle")
        if about == "centre_of_mass":  # the centre of mass moves by S / M
            P = (mt * vt).sum("particle")
            S = (mt * s).sum("particle")
            jump = jump - _cross(S, P) / M.isel(time=slice(1, None))
        jump = jump.where(some.isel(time=slice(1, None)))
        crossings = (dimg != 0).any("spatial").sum("particle")
        zero = xr.zeros_like(lz.isel(time=slice(0, 1)))
        out["jump"] = C.label(xr.concat([zero, jump], "time"), ds, "mass*length^2/time",
                              "L_z jump from boundary crossings since the previous frame")
        out["crossings"] = C.label(xr.concat([zero.astype(np.int64), crossings], "time"), ds, "1",
                                   "particles crossing a boundary since the previous frame")
    return out
