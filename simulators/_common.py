"""What every engine with the common engine API validates the same way.

:func:`engine_args` checks and normalises the constructor keywords shared by the event-driven
and time-step engines (configuration arrays, box, boundary, collision law, heating) and returns
an :class:`EngineArgs` of plain values and float64 arrays:

- ``pos``, ``vel`` (N, 2); ``radius``, ``mass``, ``inertia`` (N,) (inertia = 1 for smooth disks);
  ``spin`` (N,) or None (smooth disks: None; given non-zero spin for smooth disks is an error),
- ``L``, ``periodic``, ``en`` ∈ [0, 1], ``mu`` ≥ 0 (may be inf), ``rough`` (a tangential law is
  active), ``beta`` ∈ [−1, 1] or None (smooth),
- heating: ``heat``, ``kick_std`` = √(η0²·δt), ``interval`` δt, ``zero_mom`` (0/1),
- ``sigmax``: the largest contact distance (sum of the two largest radii), for cell sizes.

Every invalid value raises ``ValueError`` naming the keyword.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np


class InelasticCollapseError(RuntimeError):
    """The collision rate of an inelastic hard-disk run exploded (use the TC model)."""


def f64(a, shape, name):
    """A float64 copy of ``a`` with the given shape and finite values, or ValueError."""
    a = np.array(a, dtype=np.float64, copy=True)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


@dataclass
class EngineArgs:
    n: int
    pos: np.ndarray
    vel: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    spin: np.ndarray | None
    L: float
    periodic: bool
    en: float
    mu: float
    rough: bool
    beta: float | None
    heat: bool
    kick_std: float
    interval: float
    zero_mom: int
    sigmax: float


def engine_args(*, position, velocity, radius, mass, box, boundary, inertia=None, spin=None,
                normal_restitution=1.0, tangential_restitution=None, friction=0.0,
                heating=None) -> EngineArgs:
    radius = np.array(radius, dtype=np.float64).ravel()
    n = radius.shape[0]
    if n < 1:
        raise ValueError("need at least one particle")
    pos = f64(position, (n, 2), "position")
    vel = f64(velocity, (n, 2), "velocity")
    mass = f64(mass, (n,), "mass")
    if np.any(radius <= 0) or not np.all(np.isfinite(radius)):
        raise ValueError("radius must be positive and finite")
    if np.any(mass <= 0):
        raise ValueError("mass must be positive")
    L = float(box)
    if not (L > 0 and math.isfinite(L)):
        raise ValueError("box must be a positive float (side of the square box)")
    from granxr.boundary import BOUNDARIES

    # the kernels implement the boundaries of codes 0 (periodic) and 1 (reflecting walls)
    if boundary not in BOUNDARIES or BOUNDARIES[boundary].code not in (0, 1):
        raise ValueError(f"boundary must be one the engines implement (periodic, reflecting), got {boundary!r}")
    en = float(normal_restitution)
    if not 0.0 <= en <= 1.0:
        raise ValueError("normal_restitution must be in [0, 1]")
    mu = float(friction)
    if not mu >= 0.0:
        raise ValueError("friction must be >= 0")
    rough = tangential_restitution is not None or mu > 0.0
    beta = None
    if rough:
        if tangential_restitution is None:
            raise ValueError("friction > 0 needs tangential_restitution (beta0)")
        beta = float(tangential_restitution)
        if not -1.0 <= beta <= 1.0:
            raise ValueError("tangential_restitution must be in [-1, 1]")
        if inertia is None or spin is None:
            raise ValueError("rough disks need inertia and spin arrays")
        inertia = f64(inertia, (n,), "inertia")
        if np.any(inertia <= 0):
            raise ValueError("inertia must be positive")
        spin = f64(spin, (n,), "spin")
    else:
        if spin is not None and np.any(np.asarray(spin) != 0):
            raise ValueError("spin given but the collision law is smooth (no tangential law)")
        inertia = np.ones(n)
        spin = None
    heat = heating is not None
    kick_std, interval, zero_mom = 0.0, 1.0, 0
    if heat:
        try:
            eta0_sq, interval, zm = heating
        except (TypeError, ValueError):
            raise ValueError("heating must be (eta0_sq, interval, zero_momentum)") from None
        eta0_sq = float(eta0_sq)
        interval = float(interval)
        if not (eta0_sq >= 0 and interval > 0 and math.isfinite(interval)):
            raise ValueError("heating needs eta0_sq >= 0 and interval > 0")
        kick_std = math.sqrt(eta0_sq * interval)
        zero_mom = int(bool(zm))
    rs = np.sort(radius)
    sigmax = float(rs[-1] + (rs[-2] if n > 1 else rs[-1]))
    return EngineArgs(n, pos, vel, radius, mass, inertia, spin, L, boundary == "periodic", en, mu,
                      rough, beta, heat, kick_std, interval, zero_mom, sigmax)


def sample_args(n, periodic, now, times, particles, stop_on_wall_of, slack=0.0):
    """Validated ``sample()`` arguments → (times (k,), sel (m,) int64, stop_i or −1).

    ``slack``: how far before ``now`` the first time may lie (a time-step engine stands at a step
    boundary); relative round-off is always allowed.
    """
    times = np.array(times, dtype=np.float64).ravel()
    if times.size == 0:
        raise ValueError("times is empty")
    if np.any(np.diff(times) < 0):
        raise ValueError("times must be increasing")
    if times[0] < now - slack - 1e-12 * max(1.0, abs(now)):
        raise ValueError(f"times[0]={times[0]} is before the current time {now}")
    if particles is None:
        sel = np.arange(n, dtype=np.int64)
    else:
        sel = np.array(particles, dtype=np.int64).ravel()
        if np.any((sel < 0) | (sel >= n)):
            raise ValueError("particle index out of range")
    stop_i = -1
    if stop_on_wall_of is not None:
        if periodic:
            raise ValueError("stop_on_wall_of needs reflecting boundaries")
        stop_i = int(stop_on_wall_of)
        if not 0 <= stop_i < n:
            raise ValueError("stop_on_wall_of index out of range")
    return times, sel, stop_i


def sample_buffers(k, m, periodic, rough):
    """Output arrays a kernel fills for k frames of m particles:
    (position, velocity, image, spin, collisions, particle_collisions)."""
    return (np.empty((k, m, 2)), np.empty((k, m, 2)), np.zeros((k, m if periodic else 0, 2), np.int64),
            np.empty((k, m if rough else 0)), np.empty(k, np.int64), np.empty((k, m), np.int64))


def sample_dict(times, buffers, periodic, rough, exit_time=None):
    """The ``sample()`` result: only the variables the effects produce (image: periodic, spin:
    rough, exit_time: with ``stop_on_wall_of``)."""
    o_pos, o_vel, o_img, o_spin, o_coll, o_pcoll = buffers
    out = {"time": times, "position": o_pos, "velocity": o_vel, "collisions": o_coll,
           "particle_collisions": o_pcoll}
    if periodic:
        out["image"] = o_img.astype(np.int32)
    if rough:
        out["spin"] = o_spin
    if exit_time is not None:
        out["exit_time"] = float(exit_time)
    return out


def flag_bits(K, **on) -> int:
    """The kernel's effect bit flags: ``flag_bits(K, periodic=True, inelastic=False, …)`` ORs
    ``K.PERIODIC``, ``K.INELASTIC``, … for the effects that are on."""
    bits = 0
    for name, active in on.items():
        if active:
            bits |= getattr(K, name.upper())
    return bits


class CounterIndices(Protocol):
    """What :class:`KernelCounters` reads from a kernel module (a module satisfies this)."""

    S_COLL: int
    S_WALL: int
    F_VIRIAL: int


class KernelCounters:
    """Counters every engine reads from its kernel state arrays (``self.ist``, ``self.fst``)
    through the kernel module ``_K`` (indices ``S_COLL``, ``S_WALL``, ``F_VIRIAL``)."""

    _K: CounterIndices | None = None   # the engine's kernel module
    ist: np.ndarray   # integer kernel state, set by the engine
    fst: np.ndarray   # float kernel state, set by the engine

    def _indices(self) -> CounterIndices:
        assert self._K is not None, "an engine sets _K to its kernel module"
        return self._K

    @property
    def collisions(self) -> int:
        return int(self.ist[self._indices().S_COLL])

    @property
    def wall_collisions(self) -> int:
        return int(self.ist[self._indices().S_WALL])

    @property
    def virial(self) -> float:
        return float(self.fst[self._indices().F_VIRIAL])
