"""Boundaries as values: one small object per kind, shared by simulators and analyses.

A boundary closes the square box [0, L)² axis by axis: each axis (x, y) is either *periodic*
(space wraps, crossings are counted as image numbers) or *walled* (hard walls at 0 and L that
reflect the disks). A kind is the pair of axis kinds, :attr:`Boundary.periodic`:

============  ==============  ==========================================================
kind          periodic (x, y)  what it is
============  ==============  ==========================================================
periodic      (True, True)    a torus (the paper's periodic boundaries)
reflecting    (False, False)  four walls (the paper's reflecting boundaries)
channel       (True, False)   periodic along x, walls at y = 0 and y = L (a channel flow cell)
circle        (False, False)  a hard circular container of diameter L about (L/2, L/2)
============  ==============  ==========================================================

The value provides plain-numpy kernels on arrays whose last axis is ``spatial`` (size 2):

- ``displacement(a, b)`` → a − b, the minimum image along periodic axes,
- ``wrap(r)`` → the position inside the box (modulo L along periodic axes),
- ``unwrap(position, image)`` → the continuous path (position + image·L; image is 0 along walls),
- ``admissible_centre(radius)`` → (low (2,), high (2,)) for a disk centre (R from each wall),
- ``kernel_axes`` → ``(True | None, True | None)``: the per-axis flags the numba kernels of both
  engines specialise on (``True`` periodic, ``None`` walled; the walled axis gets wall events in
  the event-driven engine and wall forces in the time-step one, the periodic axis wraps),
- ``effects``: the scene effects it switches on (``"periodic"`` and/or ``"walls"``).

Its numba side is per axis (:mod:`granxr.boundary_kernels`: minimum image, wrap, cell image,
each taking the axis's ``kernel_axes`` flag), so a new kind needs no kernel code.

Code asks the value instead of branching on a string. A new kind that combines periodic and
walled axes differently is one subclass added to :data:`BOUNDARIES` (plus its tests): the scene,
schema and simulator checks, the engines' kernels, the initial placement and the analyses read
everything from here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np


@dataclass(frozen=True)
class Boundary:
    box: float
    kind: ClassVar[str] = ""
    #: per axis (x, y): periodic (True) or walled (False)
    periodic: ClassVar[tuple[bool, bool]] = (False, False)
    #: the walls' shape: "planes" (at 0 and L along the walled axes) or another geometry's name
    shape: ClassVar[str] = "planes"

    # ------------------------------------------------------------------ derived
    @property
    def axes(self) -> np.ndarray:
        """(2,) bool: the periodic axes."""
        return np.array(self.periodic)

    @property
    def records_images(self) -> bool:
        """The simulation records box crossings (``image``) for this boundary."""
        return any(self.periodic)

    @property
    def walls(self) -> bool:
        """The box has walls (on at least one axis): the escape protocol can run in it."""
        return not all(self.periodic)

    @property
    def effects(self) -> frozenset[str]:
        """``periodic`` and/or ``walls``, and the walls' shape where it is not the square's planes
        (:attr:`shape`): a simulator that handles only plane walls refuses the others."""
        fx = ({"periodic"} if self.records_images else set()) | ({"walls"} if self.walls else set())
        return frozenset(fx | ({self.shape} if self.walls and self.shape != "planes" else set()))

    @property
    def kernel_axes(self) -> tuple[bool | None, bool | None]:
        """The engines' compile-time specialisation: True (periodic) or None (walls) per axis."""
        return tuple(True if p else None for p in self.periodic)  # type: ignore[return-value]

    @property
    def kernel_walls(self):
        """The walls as the kernels' geometry record (:mod:`granxr.boundary_kernels`), or None."""
        from granxr.boundary_kernels import Planes  # the kernels' side, imported when they ask

        if not self.walls:
            return None
        x, y = (None if p else True for p in self.periodic)
        return Planes(float(self.box), x, y)

    @property
    def n_walls(self) -> int:
        """The number of wall indices of :attr:`kernel_walls` (0 without walls)."""
        return 4 if self.walls else 0

    @property
    def centre(self) -> np.ndarray:
        """(2,): the centre of the box, the origin of the wall virial."""
        return np.full(2, 0.5 * self.box)

    # ------------------------------------------------------------------ geometry
    def area(self, radius: float = 0.0) -> float:
        """The area open to the centre of a disk of ``radius`` (0: the container's, for φ)."""
        return float(np.prod(np.where(self.axes, self.box, self.box - 2.0 * radius)))

    def perimeter(self, radius: float = 0.0) -> float:
        """The length of the walls of the region open to the centre of a disk of ``radius`` (the
        wall pressure is the momentum the walls take per time over this length)."""
        side = np.where(self.axes, self.box, self.box - 2.0 * radius)
        return float(2.0 * side[1] * (not self.periodic[0]) + 2.0 * side[0] * (not self.periodic[1]))

    def gap(self, position, radius):
        """(…,) the distance of each disk's rim to the nearest wall (< 0: overlap; inf: no walls);
        the kernels' ``min_gap``, rounded the same way."""
        pos = np.asarray(position, dtype=np.float64)
        r = np.asarray(radius, dtype=np.float64)
        g = np.full(pos.shape[:-1], np.inf)
        for a in range(2):
            if not self.periodic[a]:
                g = np.minimum(g, np.minimum(pos[..., a] - r, self.box - r - pos[..., a]))
        return g

    def admissible(self, position, radius):
        """(…,) bool: the disk lies inside every wall."""
        return self.gap(position, radius) >= 0.0

    def clip(self, position, radius):
        """Positions moved onto the nearest admissible centre (unchanged where admissible)."""
        pos = np.array(position, dtype=np.float64)
        r = np.asarray(radius, dtype=np.float64)
        for a in range(2):
            if not self.periodic[a]:
                pos[..., a] = np.clip(pos[..., a], r, self.box - r)
        return pos

    # ------------------------------------------------------------------ kernels
    def displacement(self, a, b):
        d = a - b
        if self.records_images:
            d = np.where(self.axes, d - self.box * np.round(d / self.box), d)
        return d

    def wrap(self, r):
        return np.where(self.axes, np.mod(r, self.box), r) if self.records_images else r

    def unwrap(self, position, image=None):
        if not self.records_images:
            return position
        if image is None:
            raise ValueError(f"{self.kind} unwrapping needs the image counts")
        return position + image * self.box

    def admissible_centre(self, radius: float) -> tuple[np.ndarray, np.ndarray]:
        r = np.where(self.axes, 0.0, float(radius))
        return r, self.box - r


@dataclass(frozen=True)
class Periodic(Boundary):
    kind: ClassVar[str] = "periodic"
    periodic: ClassVar[tuple[bool, bool]] = (True, True)


@dataclass(frozen=True)
class Reflecting(Boundary):
    kind: ClassVar[str] = "reflecting"
    periodic: ClassVar[tuple[bool, bool]] = (False, False)


@dataclass(frozen=True)
class Channel(Boundary):
    kind: ClassVar[str] = "channel"
    periodic: ClassVar[tuple[bool, bool]] = (True, False)


@dataclass(frozen=True)
class Circle(Boundary):
    """A hard circular container of diameter ``box`` centred in the square [0, box)²; φ and the
    wall pressure are taken over its disc and circumference."""
    kind: ClassVar[str] = "circle"
    periodic: ClassVar[tuple[bool, bool]] = (False, False)
    shape: ClassVar[str] = "circle"

    @property
    def kernel_walls(self):
        from granxr.boundary_kernels import Circle as Disc

        return Disc(0.5 * self.box, 0.5 * self.box, 0.5 * self.box)

    @property
    def n_walls(self) -> int:
        return 1

    def area(self, radius: float = 0.0) -> float:
        return float(np.pi * (0.5 * self.box - radius) ** 2)

    def perimeter(self, radius: float = 0.0) -> float:
        return float(2.0 * np.pi * (0.5 * self.box - radius))

    def gap(self, position, radius):
        d = np.asarray(position, dtype=np.float64) - 0.5 * self.box
        return (0.5 * self.box - np.asarray(radius, dtype=np.float64)) - np.hypot(d[..., 0], d[..., 1])

    def clip(self, position, radius):
        pos = np.array(position, dtype=np.float64)
        d = pos - 0.5 * self.box
        s = 0.5 * self.box - np.asarray(radius, dtype=np.float64)
        rho = np.hypot(d[..., 0], d[..., 1])
        out = rho > s
        f = np.where(out, s / np.where(out, rho, 1.0), 1.0)
        return np.where(out[..., None], 0.5 * self.box + d * f[..., None], pos)


BOUNDARIES: dict[str, type[Boundary]] = {cls.kind: cls for cls in Boundary.__subclasses__()}

#: the effects of every kind: engines whose kernels ask the walls' geometry methods run them all
BOUNDARY_EFFECTS: frozenset[str] = frozenset().union(*(cls(1.0).effects for cls in BOUNDARIES.values()))


def make_boundary(kind: str, box: float) -> Boundary:
    """The boundary value for a scene's ``boundary.kind`` and ``system.box``."""
    try:
        return BOUNDARIES[kind](float(box))
    except KeyError:
        raise ValueError(f"boundary.kind {kind!r} unknown, allowed: {', '.join(BOUNDARIES)}") from None

