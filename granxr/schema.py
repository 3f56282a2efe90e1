"""Trajectory dataset schema ``granxr.trajectory/1``: one table, one validator.

Every simulator writes, and every analysis reads, an :class:`xarray.Dataset` laid out as below.
Static knowledge (names, dims, dtypes, units, long names) lives in the table :data:`VARIABLES`;
:func:`validate` checks a dataset against it and raises :class:`SchemaError` (a ``ValueError``)
naming the first offending variable or attribute.

Two layouts, told apart by ``ds.attrs["protocol"]``:

``stationary`` (whole system observed at exact instants ``time``)
    =============  ==========================  ==========================================
    variable       dims                        notes
    =============  ==========================  ==========================================
    position       (time, particle, spatial)   inside the box [0, L)², float64
    image          (time, particle, spatial)   with a periodic axis: box crossings (int32, 0 along walls);
                                               unwrapped = position + image * L
    velocity       (time, particle, spatial)   float64
    spin           (time, particle)            only for rough disks (friction/tangential)
    radius, mass   (particle,)                 coordinate ``species`` (particle,) "s"/"b"
    collisions     (time,)                     cumulative pair collisions (int64)
    =============  ==========================  ==========================================

``escape`` (tracer released at the centre, followed until it touches a wall, repeated)
    tracer_position, tracer_velocity  (trajectory, time, spatial), NaN after exit
    tracer_collisions                 (trajectory, time), cumulative since release, NaN after exit
    exit_time                         (trajectory,), NaN if the tracer never reached a wall

Coordinates: ``time`` (float64; time since the start of recording, or since release for
escape), ``particle`` (int64), ``spatial`` = ["x", "y"], ``trajectory`` (int64), ``species``.

Required dataset attrs (:data:`REQUIRED_ATTRS`): ``schema``, ``scene`` (canonical JSON),
``simulator``, ``simulator_version``, ``granxr_version``, ``seed``, ``protocol``, ``boundary``
(a kind of granxr.boundary.BOUNDARIES), ``box`` (side L), ``wall_time_s``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import xarray as xr

SCHEMA = "granxr.trajectory/1"


class SchemaError(ValueError):
    """A dataset does not follow ``granxr.trajectory/1``."""


@dataclass(frozen=True)
class Variable:
    dims: tuple[str, ...]
    kind: str  # numpy dtype kind: "f" float, "i" signed integer, "U"/"O" text
    units: str  # dimensionality over length, time, mass (granxr.units); "" for text
    long_name: str
    protocol: str  # "stationary" | "escape" | "both"


VARIABLES: dict[str, Variable] = {
    "position": Variable(("time", "particle", "spatial"), "f", "length", "position", "stationary"),
    "image": Variable(("time", "particle", "spatial"), "i", "1", "periodic image count", "stationary"),
    "velocity": Variable(("time", "particle", "spatial"), "f", "length/time", "velocity", "stationary"),
    "spin": Variable(("time", "particle"), "f", "1/time", "angular velocity w_z", "stationary"),
    "radius": Variable(("particle",), "f", "length", "radius", "stationary"),
    "mass": Variable(("particle",), "f", "mass", "mass", "stationary"),
    "collisions": Variable(("time",), "i", "1", "cumulative pair collisions", "stationary"),
    "tracer_position": Variable(("trajectory", "time", "spatial"), "f", "length", "tracer position", "escape"),
    "tracer_velocity": Variable(("trajectory", "time", "spatial"), "f", "length/time", "tracer velocity", "escape"),
    "tracer_collisions": Variable(("trajectory", "time"), "f", "1", "tracer collisions since release", "escape"),
    "exit_time": Variable(("trajectory",), "f", "time", "time of first wall contact", "escape"),
    # [correlators] (granxr.multitau): per particle type, on the correlators' own lags
    "msd_online": Variable(("type", "lag"), "f", "length^2", "online multiple-tau MSD", "stationary"),
    "vacf_online": Variable(("type", "lag"), "f", "length^2/time^2",
                            "online multiple-tau <v(t0)·v(t0+lag)>", "stationary"),
    "online_pairs": Variable(("lag",), "i", "1", "time origins averaged at each lag", "stationary"),
    "type_count": Variable(("type",), "i", "1", "particles of each type", "stationary"),
    # run.collision_stats: per particle type, over the pair collisions after equilibration
    "collision_dv_v": Variable(("type",), "f", "length^2/time^2", "sum of dv.v over pair collisions (v before)", "both"),
    "collision_v2": Variable(("type",), "f", "length^2/time^2", "sum of v^2 before pair collisions", "both"),
    "collision_count": Variable(("type",), "i", "1", "pair collisions of the type's particles", "both"),
    # correlators.wavevectors: the transverse currents at every correlator sample (granxr.multitau)
    "transverse_current": Variable(("current_time", "wavevector"), "c", "length/time",
                                   "transverse current sum_i (m_i/<m>) v_i,perp exp(i k.r_i)", "stationary"),
    "wavevector_n": Variable(("wavevector", "spatial"), "i", "1", "wavevector indices n (k = 2 pi n / L)",
                             "stationary"),
    # correlators.bulk_follow: the bulk escapes of walled runs (granxr.multitau), per particle type
    "bulk_msd": Variable(("type", "bulk_lag"), "f", "length^2",
                         "MSD of the disks that started in the central disc and have not reached a wall", "stationary"),
    "bulk_count": Variable(("type", "bulk_lag"), "i", "1", "disks followed (not yet at a wall)", "stationary"),
    "bulk_exits": Variable(("type", "bulk_lag"), "i", "1", "disks first found at a wall", "stationary"),
    # run.energy_ledger: per particle type, at every frame
    "kinetic_energy": Variable(("time", "type"), "f", "mass*length^2/time^2",
                               "kinetic energy (translational + rotational)", "stationary"),
    "collision_energy": Variable(("time", "type"), "f", "mass*length^2/time^2",
                                 "energy gained in collisions since recording began (pair and wall)", "stationary"),
    "injected_energy": Variable(("time", "type"), "f", "mass*length^2/time^2",
                                "energy injected by heating kicks since recording began", "stationary"),
}

#: variables every dataset of a protocol must have (the rest depend on the scene's effects)
REQUIRED: dict[str, tuple[str, ...]] = {
    "stationary": ("position", "velocity", "radius", "mass", "collisions"),
    "escape": ("tracer_position", "tracer_velocity", "tracer_collisions", "exit_time"),
}

COORDS: dict[str, Variable] = {
    "time": Variable(("time",), "f", "time", "time", "both"),
    "particle": Variable(("particle",), "i", "1", "particle index", "stationary"),
    "spatial": Variable(("spatial",), "U", "", "axis", "both"),
    "species": Variable(("particle",), "U", "", "species (s: tracer, b: bath)", "stationary"),
    "trajectory": Variable(("trajectory",), "i", "1", "escape trajectory", "escape"),
    "lag": Variable(("lag",), "f", "time", "lag time", "stationary"),
    "type": Variable(("type",), "U", "", "particle type (s: tracer, b: bath)", "both"),
    "current_time": Variable(("current_time",), "f", "time", "time of the current samples", "stationary"),
    "wavevector": Variable(("wavevector",), "i", "1", "wavevector index", "stationary"),
    "bulk_lag": Variable(("bulk_lag",), "f", "time", "time since the origin (bulk escapes)", "stationary"),
}

#: the stationary variables a run without ``run.record_particles`` does not have
PARTICLE_FRAMES = ("position", "velocity", "image", "spin")

REQUIRED_ATTRS = (
    "schema", "scene", "simulator", "simulator_version", "granxr_version", "seed",
    "protocol", "boundary", "box", "wall_time_s",
)


def attrs_for(name: str) -> dict[str, str]:
    """``units`` (CF, reduced: :mod:`granxr.units`), ``dimensionality`` and ``long_name`` of a
    schema variable or coordinate (text coordinates: ``long_name`` only)."""
    from granxr.units import unit_attrs

    v = VARIABLES.get(name) or COORDS[name]
    if not v.units:
        return {"long_name": v.long_name}
    return {**unit_attrs(v.units), "long_name": v.long_name}


def _kind_ok(actual: np.dtype, wanted: str) -> bool:
    if wanted == "U":
        return actual.kind in "UOT"
    if wanted == "i":
        return actual.kind in "iu"
    return actual.kind == wanted


def validate(ds: xr.Dataset) -> xr.Dataset:
    """Check ``ds`` against ``granxr.trajectory/1``; return it unchanged or raise SchemaError.

    Checks attrs, required variables, dims, dtype kinds, units/long_name, the ``spatial``
    labels and, for periodic stationary runs, the presence of ``image``. Works on lazy
    (dask) datasets without computing anything.
    """
    import xarray as xr

    if not isinstance(ds, xr.Dataset):
        raise SchemaError(f"expected an xarray.Dataset, got {type(ds).__name__}")
    missing = [a for a in REQUIRED_ATTRS if a not in ds.attrs]
    if missing:
        raise SchemaError(f"dataset attrs missing: {', '.join(missing)}")
    if ds.attrs["schema"] != SCHEMA:
        raise SchemaError(f"attrs['schema'] is {ds.attrs['schema']!r}, expected {SCHEMA!r}")
    protocol = ds.attrs["protocol"]
    if protocol not in REQUIRED:
        raise SchemaError(f"attrs['protocol'] is {protocol!r}, allowed: {sorted(REQUIRED)}")
    from granxr.boundary import BOUNDARIES, make_boundary

    if ds.attrs["boundary"] not in BOUNDARIES:
        raise SchemaError(f"attrs['boundary'] is {ds.attrs['boundary']!r}, allowed: {', '.join(BOUNDARIES)}")
    if not float(ds.attrs["box"]) > 0:
        raise SchemaError(f"attrs['box'] must be > 0, got {ds.attrs['box']!r}")
    framed = bool(ds.attrs.get("record_particles", True))
    for required in REQUIRED[protocol]:
        if required not in ds.variables and (framed or required not in PARTICLE_FRAMES):
            raise SchemaError(f"{protocol} dataset lacks required variable {required!r}")
    if (protocol == "stationary" and framed and make_boundary(ds.attrs["boundary"], ds.attrs["box"]).records_images
            and "image" not in ds):
        raise SchemaError(f"{ds.attrs['boundary']} stationary dataset lacks 'image' (box crossings)")
    for name, var in ds.variables.items():
        spec = VARIABLES.get(str(name)) or COORDS.get(str(name))
        if spec is None:
            continue  # extra variables are allowed
        if spec.protocol not in ("both", protocol):
            raise SchemaError(f"variable {name!r} belongs to the {spec.protocol} layout, not {protocol}")
        if tuple(var.dims) != spec.dims:
            raise SchemaError(f"variable {name!r} has dims {tuple(var.dims)}, expected {spec.dims}")
        if not _kind_ok(var.dtype, spec.kind):
            raise SchemaError(f"variable {name!r} has dtype {var.dtype}, expected kind {spec.kind!r}")
        if name in VARIABLES:
            for key in ("units", "long_name"):
                if key not in var.attrs:
                    raise SchemaError(f"variable {name!r} lacks attrs[{key!r}]")
    if "spatial" in ds.coords and [str(s) for s in ds["spatial"].values] != ["x", "y"]:
        raise SchemaError("coordinate 'spatial' must be ['x', 'y']")
    return ds
