"""Small numba functions shared by the engines' kernels (scalars in, scalars out).

``wrap_periodic(x, i, L)`` → (x, i): a coordinate moved back into [0, L) with its image count
updated (handles x = −0 round-off landing on L). ``gauss_pair(seed, kick, i)`` → two independent standard normals, a pure function of
(seed, kick index, particle id) built on the splitmix64 finaliser: heating kicks are therefore
bit-identical for the same scene and seed whatever the chunking of a run, and the same in both
engines. (numba's on-disk cache does not notice edits of this file in kernels that call it:
bump those kernels' source, or clear ``__pycache__``, after changing it.)
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@njit(inline="always", **_JIT)
def wrap_periodic(x, i, L):
    """x in [−L, 2L) → (x in [0, L), image count i ± 1)."""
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
def _mix64(z):
    """splitmix64 finaliser (uint64 -> uint64)."""
    z = z + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(**_JIT)
def gauss_pair(seed, kick, i):
    """Two independent standard normals, a pure function of (seed, kick index, particle)."""
    h = _mix64(np.uint64(seed) ^ _mix64(np.uint64(kick) * np.uint64(0x2545F4914F6CDD1D)))
    h = _mix64(h ^ (np.uint64(i) * np.uint64(0x9E3779B97F4A7C15)))
    h2 = _mix64(h)
    u1 = (np.float64(h >> np.uint64(11)) + 1.0) * (1.0 / 9007199254740992.0)
    u2 = np.float64(h2 >> np.uint64(11)) * (1.0 / 9007199254740992.0)
    r = math.sqrt(-2.0 * math.log(u1))
    return r * math.cos(2.0 * math.pi * u2), r * math.sin(2.0 * math.pi * u2)
