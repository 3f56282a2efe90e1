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
        return frozenset(({"periodic"} if self.records_images else set()) | ({"walls"} if self.walls else set()))

    @property
    def kernel_axes(self) -> tuple[bool | None, bool | None]:
        """The engines' compile-time specialisation: True (periodic) or None (walls) per axis."""
        return tuple(True if p else None for p in self.periodic)  # type: ignore[return-value]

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


BOUNDARIES: dict[str, type[Boundary]] = {cls.kind: cls for cls in (Periodic, Reflecting, Channel)}


def make_boundary(kind: str, box: float) -> Boundary:
    """The boundary value for a scene's ``boundary.kind`` and ``system.box``."""
    try:
        return BOUNDARIES[kind](float(box))
    except KeyError:
        raise ValueError(f"boundary.kind {kind!r} unknown, allowed: {', '.join(BOUNDARIES)}") from None

