"""Boundaries as values: one small object per kind, shared by simulators and analyses.

A boundary knows the square box [0, L)² and how space closes on itself there. It provides
plain-numpy kernels on arrays whose last axis is ``spatial`` (size 2):

- ``displacement(a, b)`` → a − b (minimum image for periodic; plain difference for walls),
- ``wrap(r)`` → the position inside the box (periodic: modulo L; walls: unchanged),
- ``unwrap(position, image)`` → the continuous path (periodic: position + image·L),
- ``admissible_centre(radius)`` → (low, high) for a disk centre (walls keep R from the wall),
- ``code`` → the integer flag the numba engines specialise on (0 periodic, 1 reflecting).

Code asks the value (``boundary.unwrap(...)``) instead of branching on a string, so that a new
boundary kind is one class added to :data:`BOUNDARIES`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np


@dataclass(frozen=True)
class Boundary:
    box: float
    kind: ClassVar[str] = ""
    code: ClassVar[int] = -1
    #: the simulation records box crossings (``image``) for this boundary
    records_images: ClassVar[bool] = False

    def displacement(self, a, b):
        return a - b

    def wrap(self, r):
        return r

    def unwrap(self, position, image=None):
        return position

    def admissible_centre(self, radius: float) -> tuple[float, float]:
        return 0.0, self.box


@dataclass(frozen=True)
class Periodic(Boundary):
    kind: ClassVar[str] = "periodic"
    code: ClassVar[int] = 0
    records_images: ClassVar[bool] = True

    def displacement(self, a, b):
        d = a - b
        return d - self.box * np.round(d / self.box)

    def wrap(self, r):
        return np.mod(r, self.box)

    def unwrap(self, position, image=None):
        if image is None:
            raise ValueError("periodic unwrapping needs the image counts")
        return position + image * self.box


@dataclass(frozen=True)
class Reflecting(Boundary):
    kind: ClassVar[str] = "reflecting"
    code: ClassVar[int] = 1

    def admissible_centre(self, radius: float) -> tuple[float, float]:
        return float(radius), self.box - float(radius)


BOUNDARIES: dict[str, type[Boundary]] = {cls.kind: cls for cls in (Periodic, Reflecting)}


def make_boundary(kind: str, box: float) -> Boundary:
    """The boundary value for a scene's ``boundary.kind`` and ``system.box``."""
    try:
        return BOUNDARIES[kind](float(box))
    except KeyError:
        raise ValueError(f"boundary.kind {kind!r} unknown, allowed: {', '.join(BOUNDARIES)}") from None
