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

from numba import njit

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
