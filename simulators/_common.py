"""What every engine with the common engine API validates the same way.

:class:`EngineSpec` is the one record both engines are built from (configuration arrays, box,
boundary, collision law, heating section, seed, type indices); :func:`engine_args` checks and
normalises it and returns an :class:`EngineArgs` of plain values and float64 arrays:

- ``pos``, ``vel`` (N, 2); ``radius``, ``mass``, ``inertia`` (N,) (inertia = 1 for smooth disks);
  ``spin`` (N,) or None (smooth disks: None; given non-zero spin for smooth disks is an error),
- ``L``, ``boundary`` (the :class:`granxr.boundary.Boundary` value of the ``boundary`` kind),
  ``en`` ∈ [0, 1], ``mu`` ≥ 0 (may be inf), ``rough`` (a tangential law is active), ``beta`` ∈
  [−1, 1] or None (smooth), ``law`` the kernels' ``Law`` record,
- ``heat``: the kernels' ``Heat`` record (kick_std = √(η0²·δt), interval δt, zero_momentum,
  seed) or None,
- ``sigmax``: the largest contact distance (sum of the two largest radii), for cell sizes.

Every invalid value raises ``ValueError`` naming the field. The bounds are those of the scene's
sections (:class:`granxr.scene.Collisions`, :class:`granxr.scene.Heating`), checked by them once.

The rest is what both engines do the same way around their kernels: :func:`box_state` (positions
into the box, image counts, the wall check), :func:`wrapped` (the same for a synchronised state),
:func:`set_state_args`, :func:`sample_args`, :func:`sample_dict` and :func:`interruptible`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from granxr.boundary import Boundary, make_boundary
from granxr.simulators import _kernel_parts as KP


class InelasticCollapseError(RuntimeError):
    """The collision rate of an inelastic hard-disk run exploded (use the TC model)."""


@contextmanager
def interruptible() -> Iterator[None]:
    """Around a compiled kernel's call: a Ctrl-C stays a ``KeyboardInterrupt``.

    A kernel holds the GIL, so the SIGINT handler's exception is raised in the first Python code
    that runs after it, which may be numba's own boxing of the kernel's results; numba then raises
    ``SystemError`` ("returned a result with an exception set") caused by the interrupt."""
    try:
        yield
    except SystemError as exc:
        cause: BaseException | None = exc
        while cause is not None and not isinstance(cause, KeyboardInterrupt):
            cause = cause.__cause__ or cause.__context__
        if cause is None:
            raise
        raise KeyboardInterrupt from None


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
    boundary: Boundary
    en: float
    mu: float
    rough: bool
    beta: float | None
    law: KP.Law
    heat: KP.Heat | None
    sigmax: float
    #: the energy ledger (``KP.Ledger``: each particle's type, the running energies), or None
    ledger: KP.Ledger | None = None


@dataclass(frozen=True)
class EngineSpec:
    """The one record an engine is built from: the configuration arrays (N, 2) / (N,), the box,
    the boundary kind, the collision law as the kernels read it (``law``: the fields of
    ``_kernel_parts.Law`` by name, ``None`` or absent where an effect is absent; from a scene,
    ``Collisions.kernel_law()``), the scene's ``[heating]`` section or None, the noise seed, and
    the optional per-particle type indices of the energy ledger and the collision statistics.
    :func:`granxr.protocols.engine_spec` makes it from a scene; :meth:`build` from keywords."""

    position: Any
    velocity: Any
    radius: Any
    mass: Any
    box: float
    boundary: str = "periodic"
    inertia: Any = None
    spin: Any = None
    law: Mapping[str, float | None] = field(default_factory=dict)
    heating: Any = None        # granxr.scene.Heating or None
    seed: int = 0
    ledger_types: Any = None
    collision_types: Any = None

    @classmethod
    def build(cls, *, position, velocity, radius, mass, box, boundary="periodic", inertia=None, spin=None,
              collisions=None, normal_restitution=1.0, tangential_restitution=None, friction=0.0,
              contact_duration=None, heating=None, seed=0, ledger_types=None,
              collision_types=None) -> EngineSpec:
        """The spec of flat keywords. The collision law comes either from ``collisions``, a scene's
        :class:`granxr.scene.Collisions` section, or from the law keywords, taken literally: a
        tangential restitution with ``friction=0`` is a rough law with no tangential impulse (spin
        carried), ``friction=inf`` no Coulomb cap, ``contact_duration`` the TC model's t_c whatever
        e_n. ``heating``: a :class:`granxr.scene.Heating` or (eta0_sq, interval, zero_momentum)."""
        from granxr.scene import Collisions, Heating

        if collisions is None:
            mu = float(friction)
            tcd = None if contact_duration is None else float(contact_duration)
            if tcd is not None and not tcd >= 0:
                raise ValueError("contact_duration must be >= 0")
            c = Collisions(normal_restitution=normal_restitution, tangential_restitution=tangential_restitution,
                           friction=None if mu == math.inf else mu)  # the scene's bounds
            en = c.normal_restitution
            rough = tangential_restitution is not None or mu > 0.0
            if rough and tangential_restitution is None:
                raise ValueError("friction > 0 needs tangential_restitution (beta0)")
            law = dict(normal_restitution=en if en < 1.0 else None,
                       tangential_restitution=c.tangential_restitution if rough else None,
                       friction=mu if rough else None, contact_duration=tcd)
        else:
            if (normal_restitution, tangential_restitution, friction, contact_duration) != (1.0, None, 0.0, None):
                raise ValueError("give the collision law either as collisions= or as keywords, not both")
            law = collisions.kernel_law()
        if heating is not None and not isinstance(heating, Heating):
            try:
                eta0_sq, interval, zm = heating
            except (TypeError, ValueError):
                raise ValueError("heating must be a Heating section or (eta0_sq, interval, zero_momentum)") from None
            heating = Heating(eta0_sq=eta0_sq, interval=interval, zero_momentum=bool(zm))
        return cls(position, velocity, radius, mass, box, boundary, inertia, spin, law, heating, seed,
                   ledger_types, collision_types)


def engine_args(spec: EngineSpec, reads: frozenset[str]) -> EngineArgs:
    """The validated arrays and records of ``spec`` (see the module docstring) for an engine
    whose collision law reads the fields ``reads`` (its plugin's ``law_fields``): a law that sets
    another is refused, so it can never run as the engine's default."""
    radius = np.array(spec.radius, dtype=np.float64).ravel()
    n = radius.shape[0]
    if n < 1:
        raise ValueError("need at least one particle")
    pos = f64(spec.position, (n, 2), "position")
    vel = f64(spec.velocity, (n, 2), "velocity")
    mass = f64(spec.mass, (n,), "mass")
    if np.any(radius <= 0) or not np.all(np.isfinite(radius)):
        raise ValueError("radius must be positive and finite")
    if np.any(mass <= 0):
        raise ValueError("mass must be positive")
    L = float(spec.box)
    if not (L > 0 and math.isfinite(L)):
        raise ValueError("box must be a positive float (side of the square box)")
    bnd = make_boundary(spec.boundary, L)
    unknown = sorted(set(spec.law) - set(KP.LAW_FIELDS))
    if unknown:
        raise ValueError(f"law field {unknown[0]!r} unknown, allowed: {', '.join(KP.LAW_FIELDS)}")
    unread = sorted(f for f, v in spec.law.items() if v is not None and f not in reads)
    if unread:
        raise ValueError(f"law field {unread[0]!r} is not read by this engine (it reads {', '.join(sorted(reads))})")
    fields = {f: spec.law.get(f) for f in KP.LAW_FIELDS}
    law = KP.law(fields)
    en = 1.0 if fields["normal_restitution"] is None else float(fields["normal_restitution"])
    beta = None if fields["tangential_restitution"] is None else float(fields["tangential_restitution"])
    rough = beta is not None
    mu = math.inf if fields["friction"] is None else float(fields["friction"])
    inertia, spin = spec.inertia, spec.spin
    if rough:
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
    h = spec.heating
    heat = None if h is None else KP.heat(math.sqrt(h.eta0_sq * h.interval), h.interval, h.zero_momentum, spec.seed)
    rs = np.sort(radius)
    sigmax = float(rs[-1] + (rs[-2] if n > 1 else rs[-1]))
    ledger = None
    if spec.ledger_types is not None:
        types = np.array(spec.ledger_types, dtype=np.int64).ravel()
        if types.shape != (n,) or np.any(types < 0):
            raise ValueError(f"ledger_types must be {n} non-negative integers (a type per particle)")
        ledger = KP.ledger(types, int(types.max()) + 1)
    return EngineArgs(n, pos, vel, radius, mass, inertia, spin, L, bnd, en, mu, rough, beta, law,
                      heat, sigmax, ledger)


def cells_per_side(box: float, reach: float, max_side: int, periodic: bool, boundary: str, need: str) -> int:
    """Cells per side of an engine's square grid: each at least ``reach`` wide, at most
    ``max_side`` a side (a dilute gas gets fewer, larger cells), at least 3 with periodic images
    (else ValueError: "need L >= 3 x ``need``")."""
    nc = int(math.floor(box / reach * (1.0 - 1e-12)))
    if periodic and nc < 3:
        raise ValueError(f"{boundary} box L={box} too small: need L >= 3 x {need}")
    return max(min(nc, max_side), 3 if periodic else 1)


def box_state(boundary: Boundary, pos, radius, tol: float, clip: bool):
    """Positions (N, 2) into the box and their image counts (N, 2) int64: wrapped into [0, L)
    along periodic axes (images floor(x / L), so unwrapped positions keep them; 0 along walls);
    a disk overlapping a wall by more than ``tol`` · R is a ValueError, and with ``clip`` smaller
    overlaps are moved back onto contact (``Boundary.gap``, ``Boundary.clip``)."""
    L = boundary.box
    axes = boundary.axes
    img = np.zeros(pos.shape, np.int64)
    if boundary.records_images:
        img = np.where(axes, np.floor(pos / L).astype(np.int64), 0)
        pos = pos - img * L
        pos[(pos >= L) & axes] -= L
        pos[(pos < 0) & axes] = 0.0
    if boundary.walls:
        bad = boundary.gap(pos, radius) < -tol * radius
        if np.any(bad):
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"particle {i} at {pos[i]} crosses a wall (radius {radius[i]}, box {L})")
        if clip:
            pos = boundary.clip(pos, radius)
    return pos, img


def wrapped(boundary: Boundary, pos, img):
    """A synchronised state's positions (N, 2) moved into [0, L) along periodic axes, with the
    image counts (N, 2) updated (in place)."""
    if boundary.records_images:
        L = boundary.box
        axes = boundary.axes
        hi = (pos >= L) & axes
        pos[hi] -= L
        img[hi] += 1
        lo = (pos < 0) & axes
        pos[lo] += L
        img[lo] -= 1
        pos[(pos >= L) & axes] = 0.0
    return pos, img


def set_state_args(n, position, velocity, spin, rough, current_spin):
    """Validated ``set_state`` arguments → (position, velocity (N, 2), spin (N,) or None): a rough
    engine keeps ``current_spin()`` when ``spin`` is None; a smooth one refuses non-zero spins."""
    pos = f64(position, (n, 2), "position")
    vel = f64(velocity, (n, 2), "velocity")
    if rough:
        spin = f64(current_spin() if spin is None else spin, (n,), "spin")
    elif spin is not None and np.any(np.asarray(spin) != 0):
        raise ValueError("spin given but the collision law is smooth")
    else:
        spin = None
    return pos, vel, spin


def sample_args(n, boundary: Boundary, now, times, particles, stop_on_wall_of, slack=0.0):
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
        if not boundary.walls:
            raise ValueError(f"stop_on_wall_of needs walls (boundary {boundary.kind!r} has none)")
        stop_i = int(stop_on_wall_of)
        if not 0 <= stop_i < n:
            raise ValueError("stop_on_wall_of index out of range")
    return times, sel, stop_i


def sample_dict(times, fr: KP.Frames, images, rough, exit_time=None, ledger=None):
    """The ``sample()`` result from the kernel's ``Frames``: only the variables the effects
    produce (image: a periodic axis, spin: rough, exit_time: with ``stop_on_wall_of``,
    collision_energy and injected_energy (k, types): with the energy ledger's ``KP.Ledger``)."""
    out = {"time": times, "position": fr.position, "velocity": fr.velocity, "collisions": fr.collisions,
           "particle_collisions": fr.particle_collisions}
    if images:
        out["image"] = fr.image.astype(np.int32)
    if rough:
        out["spin"] = fr.spin
    if exit_time is not None:
        out["exit_time"] = float(exit_time)
    if ledger is not None:
        out["collision_energy"] = ledger.frames[:, 0].copy()
        out["injected_energy"] = ledger.frames[:, 1].copy()
    return out


class CounterIndices(Protocol):
    """What :class:`KernelCounters` reads from a kernel module (a module satisfies this)."""

    S_COLL: int
    S_WALL: int
    F_VIRIAL: int
    F_WALLP: int


class KernelCounters:
    """Counters every engine reads from its kernel state arrays (``self.ist``, ``self.fst``)
    through the kernel module ``_K`` (indices ``S_COLL``, ``S_WALL``, ``F_VIRIAL``, ``F_WALLP``)."""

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

    @property
    def wall_momentum(self) -> float:
        """The normal momentum the walls have taken (the wall pressure is its rate over
        ``Boundary.perimeter(R)``)."""
        return float(self.fst[self._indices().F_WALLP])
