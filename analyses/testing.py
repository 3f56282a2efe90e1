"""Builders of small synthetic ``granxr.trajectory/1`` datasets for tests and benchmarks.

``stationary(position, velocity=None, image=None, ...)``: arrays (T, N, 2) -> Dataset with
``position``, ``velocity``, optional ``image``, ``radius``, ``mass`` (N,), ``collisions`` (T,),
coordinates time/particle/spatial/species and every required attr (schema, scene, protocol...).
``escape(position, velocity, exit_time, ...)``: arrays (J, T, 2), (J,) -> escape layout.
``ou_velocities(T, N, gamma, dt, seed, drift)``: exact Ornstein-Uhlenbeck velocities (T, N, 2)
(C(t) = exp(-gamma t), unit variance per component), a process with known relaxation times.
Units and long names come from :func:`granxr.schema.attrs_for`.
"""

from __future__ import annotations

import json

import numpy as np
import xarray as xr

from granxr.schema import SCHEMA, attrs_for

__all__ = ["stationary", "escape", "ou_velocities"]


def ou_velocities(T: int, N: int, gamma: float, dt: float, seed: int = 0, drift=(0.0, 0.0)) -> np.ndarray:
    """Exact Ornstein-Uhlenbeck velocities (T, N, 2), unit stationary variance per component,
    sampled every ``dt``: v(t + dt) = a v(t) + sqrt(1 - a^2) xi, a = exp(-gamma dt); plus ``drift``."""
    rng = np.random.default_rng(seed)
    a = np.exp(-gamma * dt)
    v = np.empty((T, N, 2))
    v[0] = rng.normal(size=(N, 2))
    for t in range(1, T):
        v[t] = a * v[t - 1] + np.sqrt(1 - a * a) * rng.normal(size=(N, 2))
    return v + np.asarray(drift)


def _attrs(protocol: str, boundary: str, box: float, seed: int) -> dict:
    scene = {"box": box, "boundary": boundary, "protocol": protocol, "seed": seed}
    return {
        "schema": SCHEMA, "scene": json.dumps(scene, sort_keys=True), "simulator": "synthetic",
        "simulator_version": "0", "granxr_version": "0.1.0", "seed": seed, "protocol": protocol,
        "boundary": boundary, "box": float(box), "wall_time_s": 0.0,
    }


def _var(name, dims, data):
    return xr.Variable(dims, data, attrs=attrs_for(name))


def stationary(position, velocity=None, image=None, dt: float = 1.0, box: float = 10.0,
               boundary: str = "reflecting", mass=1.0, radius=0.5, species=None,
               collisions=None, seed: int = 0) -> xr.Dataset:
    position = np.asarray(position, dtype=np.float64)
    T, N, _ = position.shape
    if velocity is None:
        velocity = np.gradient(position, dt, axis=0) if T > 1 else np.zeros_like(position)
    mass = np.broadcast_to(np.asarray(mass, dtype=np.float64), (N,)).copy()
    radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (N,)).copy()
    if species is None:
        species = np.array(["b"] * N)
    if collisions is None:
        collisions = np.zeros(T, dtype=np.int64)
    data = {
        "position": _var("position", ("time", "particle", "spatial"), position),
        "velocity": _var("velocity", ("time", "particle", "spatial"), np.asarray(velocity, dtype=np.float64)),
        "radius": _var("radius", ("particle",), radius),
        "mass": _var("mass", ("particle",), mass),
        "collisions": _var("collisions", ("time",), np.asarray(collisions, dtype=np.int64)),
    }
    if image is not None:
        data["image"] = _var("image", ("time", "particle", "spatial"), np.asarray(image, dtype=np.int32))
    coords = {
        "time": _var("time", ("time",), np.arange(T) * dt),
        "particle": _var("particle", ("particle",), np.arange(N, dtype=np.int64)),
        "spatial": _var("spatial", ("spatial",), np.array(["x", "y"], dtype=object)),
        "species": _var("species", ("particle",), np.asarray(species).astype(str).astype(object)),
    }
    return xr.Dataset(data, coords=coords, attrs=_attrs("stationary", boundary, box, seed))


def escape(position, velocity, exit_time, dt: float = 1.0, box: float = 10.0,
           collisions=None, boundary: str = "reflecting", seed: int = 0) -> xr.Dataset:
    position = np.asarray(position, dtype=np.float64)
    J, T, _ = position.shape
    if collisions is None:
        collisions = np.where(np.isfinite(position[..., 0]), 0.0, np.nan)
    data = {
        "tracer_position": _var("tracer_position", ("trajectory", "time", "spatial"), position),
        "tracer_velocity": _var("tracer_velocity", ("trajectory", "time", "spatial"),
                                np.asarray(velocity, dtype=np.float64)),
        "tracer_collisions": _var("tracer_collisions", ("trajectory", "time"),
                                  np.asarray(collisions, dtype=np.float64)),
        "exit_time": _var("exit_time", ("trajectory",), np.asarray(exit_time, dtype=np.float64)),
    }
    coords = {
        "time": _var("time", ("time",), np.arange(T) * dt),
        "trajectory": _var("trajectory", ("trajectory",), np.arange(J, dtype=np.int64)),
        "spatial": _var("spatial", ("spatial",), np.array(["x", "y"], dtype=object)),
    }
    return xr.Dataset(data, coords=coords, attrs=_attrs("escape", boundary, box, seed))
