"""The numba side of :mod:`granxr.boundary`: scalar kernels per axis, shared by both engines'
kernels and the initial placement. ``periodic`` is the axis's flag from
``Boundary.kernel_axes``: ``True`` (periodic) or ``None`` (walled), an argument, so numba prunes
the wrap of a walled axis at compile time. Importing this module compiles nothing.

- :func:`min_image` (d, L, periodic) → the minimum-image separation along the axis,
- :func:`wrap` (x, i, L, periodic) → (x back in [0, L), image count) along a periodic axis,
- :func:`cell_image` (c, nc, L, periodic) → (neighbour cell, image shift, it exists),
- :func:`wrap_periodic` (x, i, L): the periodic wrap itself.
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import Any

import numpy as np
from numba import njit, types
from numba.extending import overload

_JIT: dict = dict(cache=True, nogil=True, error_model="numpy")  # as the engines' kernels


@njit(**_JIT)
def min_image(d, L, periodic):
    """The minimum image of a separation |d| < L along one axis (``periodic`` None: d)."""
    if periodic is None:
        return d
    if d > 0.5 * L:
        d -= L
    elif d < -0.5 * L:
        d += L
    return d


@njit(inline="always", **_JIT)
def wrap_periodic(x, i, L):
    """x in [−L, 2L) → (x in [0, L), image count i ± 1) (handles x = −0 round-off landing on L)."""
    if x >= L:
        x -= L
        i += 1
    elif x < 0.0:
        x += L
        i -= 1
        if x >= L:
            x = 0.0
            i += 1
    return x, i


@njit(**_JIT)
def wrap(x, i, L, periodic):
    """:func:`wrap_periodic` along a periodic axis; (x, i) unchanged along a walled one."""
    if periodic is None:
        return x, i
    return wrap_periodic(x, i, L)


@njit(**_JIT)
def cell_image(c, nc, L, periodic):
    """Neighbour cell coordinate c in [−1, nc] → (c in [0, nc), shift of its positions to the
    image next to the cell being scanned, the cell exists). Walled axis: no cell beyond the edge."""
    if periodic is None:
        return c, 0.0, (c >= 0) & (c < nc)
    if c < 0:
        return c + nc, -L, True
    if c >= nc:
        return c - nc, L, True
    return c, 0.0, True


# ---------------------------------------------------------------------- walls as geometry values
# A boundary's walls reach the kernels as one record, ``Boundary.kernel_walls``: a namedtuple
# whose *type* names its geometry (``Planes`` here; ``None`` for a box without walls). The
# methods below are generic: numba picks the geometry's implementation from the record's type
# when it compiles the caller, so a kernel holds only the code of its own walls. A geometry is
# one class of njit functions registered with :func:`geometry`; walls are numbered 0 … count−1
# within it and the kernels know nothing else about them ("wall w").
#
# Methods (scalars in, scalars out; r the disk's radius, (x, y) its centre, (vx, vy) its velocity)
#   wall_range(g) -> (lo, hi)               the walls w in [lo, hi) of this record
#   wall_time(g, x, y, vx, vy, r) -> (t, w) the earliest time ≥ 0 the moving disk touches a wall
#                                           (inf, −1: never); 0 for a disk already at or beyond
#                                           a wall and moving outwards
#   wall_gap(g, w, x, y, r)                 distance of the disk's rim to wall w (< 0: overlap)
#   wall_normal(g, w, x, y) -> (nx, ny)     the unit normal of wall w at the disk, into the box
#   wall_touch(g, w, x, y, r) -> (x, y)     the centre moved onto contact with wall w
#   min_gap(g, x, y, r)                     the smallest wall_gap (inf without walls)
#   admissible(g, x, y, r)                  the disk lies inside every wall (min_gap ≥ 0)
# The area and perimeter that φ and the wall pressure need are the Python value's
# (:meth:`granxr.boundary.Boundary.area`, ``perimeter``).

Planes = namedtuple("Planes", ["box", "x", "y"])
"""Plane walls at 0 and ``box`` along each axis whose flag is True (None: no walls on that axis).
Walls: 0 at x = box, 1 at x = 0, 2 at y = box, 3 at y = 0."""

#: how the generic methods compile into a kernel: inlined, with the kernels' options
_OVERLOAD: dict = dict(inline="always", jit_options=dict(nogil=True, error_model="numpy"))

#: geometry record type → {method name: njit function}
GEOMETRIES: dict[type, dict[str, Any]] = {}
METHODS = ("wall_range", "wall_time", "wall_gap", "wall_normal", "wall_touch", "min_gap", "admissible")


def geometry(record: type):
    """Register the class's njit functions (named as :data:`METHODS`) as the walls of ``record``."""
    def register(cls):
        GEOMETRIES[record] = {m: getattr(cls, m) for m in METHODS}
        return cls
    return register


def _impl(g, name: str):
    """The geometry's njit function ``name`` for the numba type ``g`` of a walls record."""
    if isinstance(g, (types.NamedTuple, types.NamedUniTuple)):
        for record, methods in GEOMETRIES.items():
            if g.instance_class is record:
                return methods[name]
    raise TypeError(f"walls of type {g} are not a registered geometry")


def wall_range(g):
    raise NotImplementedError("numba only")


def wall_time(g, x, y, vx, vy, r):
    raise NotImplementedError("numba only")


def wall_gap(g, w, x, y, r):
    raise NotImplementedError("numba only")


def wall_normal(g, w, x, y):
    raise NotImplementedError("numba only")


def wall_touch(g, w, x, y, r):
    raise NotImplementedError("numba only")


def min_gap(g, x, y, r):
    raise NotImplementedError("numba only")


def admissible(g, x, y, r):
    raise NotImplementedError("numba only")


@overload(wall_range, **_OVERLOAD)
def _ov_wall_range(g):
    if isinstance(g, types.NoneType):
        return lambda g: (0, 0)
    f = _impl(g, "wall_range")
    return lambda g: f(g)


@overload(wall_time, **_OVERLOAD)
def _ov_wall_time(g, x, y, vx, vy, r):
    if isinstance(g, types.NoneType):
        return lambda g, x, y, vx, vy, r: (np.inf, -1)
    f = _impl(g, "wall_time")
    return lambda g, x, y, vx, vy, r: f(g, x, y, vx, vy, r)


@overload(wall_gap, **_OVERLOAD)
def _ov_wall_gap(g, w, x, y, r):
    if isinstance(g, types.NoneType):  # typed in a kernel's wall branch, never reached
        return lambda g, w, x, y, r: np.inf
    f = _impl(g, "wall_gap")
    return lambda g, w, x, y, r: f(g, w, x, y, r)


@overload(wall_normal, **_OVERLOAD)
def _ov_wall_normal(g, w, x, y):
    if isinstance(g, types.NoneType):  # typed in a kernel's wall branch, never reached
        return lambda g, w, x, y: (0.0, 0.0)
    f = _impl(g, "wall_normal")
    return lambda g, w, x, y: f(g, w, x, y)


@overload(wall_touch, **_OVERLOAD)
def _ov_wall_touch(g, w, x, y, r):
    if isinstance(g, types.NoneType):  # typed in a kernel's wall branch, never reached
        return lambda g, w, x, y, r: (x, y)
    f = _impl(g, "wall_touch")
    return lambda g, w, x, y, r: f(g, w, x, y, r)


@overload(min_gap, **_OVERLOAD)
def _ov_min_gap(g, x, y, r):
    if isinstance(g, types.NoneType):
        return lambda g, x, y, r: np.inf
    f = _impl(g, "min_gap")
    return lambda g, x, y, r: f(g, x, y, r)


@overload(admissible, **_OVERLOAD)
def _ov_admissible(g, x, y, r):
    if isinstance(g, types.NoneType):
        return lambda g, x, y, r: True
    f = _impl(g, "admissible")
    return lambda g, x, y, r: f(g, x, y, r)


@njit(inline="always", **_JIT)
def _planes_time(wx, wy, L, x, y, vx, vy, r):
    """(time, wall) until a disk touches the planes at 0 and L of the walled axes (``wx``/``wy``
    True; None: no walls), the x walls first on a tie."""
    t = np.inf
    w = -1
    if wx is not None:
        if vx > 0.0:
            t = (L - r - x) / vx
            w = 0
        elif vx < 0.0:
            t = (r - x) / vx
            w = 1
    if wy is not None:
        if vy > 0.0:
            ty = (L - r - y) / vy
            if ty < t:
                t = ty
                w = 2
        elif vy < 0.0:
            ty = (r - y) / vy
            if ty < t:
                t = ty
                w = 3
    return t, w


@njit(inline="always", **_JIT)
def _axis_gap(walled, u, r, L):
    if walled is None:
        return np.inf
    return min(u - r, L - r - u)


@geometry(Planes)
class _Planes:
    @staticmethod
    @njit(inline="always", **_JIT)
    def wall_range(g):
        return (0 if g.x is not None else 2), (4 if g.y is not None else 2)

    @staticmethod
    @njit(inline="always", **_JIT)
    def wall_time(g, x, y, vx, vy, r):
        return _planes_time(g.x, g.y, g.box, x, y, vx, vy, r)

    @staticmethod
    @njit(inline="always", **_JIT)
    def wall_gap(g, w, x, y, r):
        if w == 0:
            return g.box - (x + r)
        if w == 1:
            return x - r
        if w == 2:
            return g.box - (y + r)
        return y - r

    @staticmethod
    @njit(inline="always", **_JIT)
    def wall_normal(g, w, x, y):
        if w == 0:
            return -1.0, 0.0
        if w == 1:
            return 1.0, 0.0
        if w == 2:
            return 0.0, -1.0
        return 0.0, 1.0

    @staticmethod
    @njit(inline="always", **_JIT)
    def wall_touch(g, w, x, y, r):
        if w == 0:
            return g.box - r, y
        if w == 1:
            return r, y
        if w == 2:
            return x, g.box - r
        return x, r

    @staticmethod
    @njit(inline="always", **_JIT)
    def min_gap(g, x, y, r):
        return min(_axis_gap(g.x, x, r, g.box), _axis_gap(g.y, y, r, g.box))

    @staticmethod
    @njit(inline="always", **_JIT)
    def admissible(g, x, y, r):
        return _axis_gap(g.x, x, r, g.box) >= 0.0 and _axis_gap(g.y, y, r, g.box) >= 0.0


Circle = namedtuple("Circle", ["cx", "cy", "radius"])
"""A hard circular container: wall 0, the circle of ``radius`` about (``cx``, ``cy``)."""


@njit(inline="always", **_JIT)
def _disc_gap(g, x, y, r):
    """The rim's distance to the circle (the one wall of a Circle record)."""
    return (g.radius - r) - math.hypot(x - g.cx, y - g.cy)


@geometry(Circle)
class _Circle:
    @staticmethod
    @njit(inline="always", **_JIT)
    def wall_range(g):
        return 0, 1

    @staticmethod
    @njit(inline="always", **_JIT)
    def wall_time(g, x, y, vx, vy, r):
        # |d + v t| = s, d the centre's offset, s = radius − r: the root t > 0 of a t² + 2 b t + c
        dx = x - g.cx
        dy = y - g.cy
        s = g.radius - r
        a = vx * vx + vy * vy
        b = dx * vx + dy * vy
        c = dx * dx + dy * dy - s * s
        if a == 0.0:
            return np.inf, -1
        if c >= 0.0 and b >= 0.0:  # at or beyond the wall, moving out: now
            return 0.0, 0
        q = math.sqrt(max(b * b - a * c, 0.0))
        t = (q - b) / a if b <= 0.0 else -c / (b + q)  # the stable form of the larger root
        return max(t, 0.0), 0

    @staticmethod
    @njit(inline="always", **_JIT)
    def wall_gap(g, w, x, y, r):
        return _disc_gap(g, x, y, r)

    @staticmethod
    @njit(inline="always", **_JIT)
    def wall_normal(g, w, x, y):
        dx = g.cx - x
        dy = g.cy - y
        d = math.hypot(dx, dy)
        return dx / d, dy / d

    @staticmethod
    @njit(inline="always", **_JIT)
    def wall_touch(g, w, x, y, r):
        dx = x - g.cx
        dy = y - g.cy
        f = (g.radius - r) / math.hypot(dx, dy)
        return g.cx + dx * f, g.cy + dy * f

    @staticmethod
    @njit(inline="always", **_JIT)
    def min_gap(g, x, y, r):
        return _disc_gap(g, x, y, r)

    @staticmethod
    @njit(inline="always", **_JIT)
    def admissible(g, x, y, r):
        return _disc_gap(g, x, y, r) >= 0.0
