"""Counter-based normal random numbers for the heating kicks of both engines (scalars in, scalars out).

``gauss_pair(seed, kick, i)`` → two independent standard normals, a pure function of
(seed, kick index, particle id) (``gauss_pair_h(kick_hash(seed, kick), i)`` in loops over particles): a ziggurat sampler (Marsaglia & Tsang) on a splitmix64 hash chain: heating kicks are therefore
bit-identical for the same scene and seed whatever the chunking of a run, and the same in both
engines. (numba's on-disk cache does not notice edits of this file in kernels that call it:
bump those kernels' source, or clear ``__pycache__``, after changing it.)
"""

from __future__ import annotations

import math

import numpy as np
from typing import Literal, TypedDict

from numba import njit


class JitOptions(TypedDict):
    """The keyword options the kernels pass to ``numba.njit`` (typed so ``**`` unpacking checks)."""

    cache: bool
    nogil: bool
    error_model: Literal["python", "numpy"]


#: the options of every kernel of both engines (no ZeroDivisionError checks, cached on disk)
JIT: JitOptions = dict(cache=True, nogil=True, error_model="numpy")
_JIT = JIT


@njit(**_JIT)
def _mix64(z):
    """splitmix64 finaliser (uint64 -> uint64)."""
    z = z + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def _ziggurat_tables(n=256):
    """Right edges x_0 > x_1 = r > ... > x_{n-1} > x_n = 0 of the n equal-area layers of the
    standard normal density f(x) = exp(-x^2/2) (Marsaglia & Tsang 2000), and f at the edges."""
    f = lambda x: math.exp(-0.5 * x * x)  # noqa: E731
    r = 3.6541528853610084   # n = 256: the last layer then has the area v of the others
    v = r * f(r) + math.sqrt(math.pi / 2) * math.erfc(r / math.sqrt(2))
    x = [v / f(r), r]
    for k in range(1, n - 1):
        x.append(math.sqrt(-2.0 * math.log(v / x[k] + f(x[k]))))
    x.append(0.0)
    x = np.array(x)
    return x, np.exp(-0.5 * x * x), r


_ZX, _ZF, _ZR = _ziggurat_tables()


@njit(inline="always", **_JIT)
def _u53(h):
    """Uniform in [0, 1) from the top 53 bits of h."""
    return np.float64(h >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(inline="always", **_JIT)
def _normal(h):
    """(standard normal, advanced hash state): ziggurat of 256 layers on the splitmix64 chain
    starting at h (layer from bits 0-7, sign from bit 8, abscissa from bits 11-63)."""
    while True:
        h = _mix64(h)
        k = np.intp(h & np.uint64(255))
        # the sign as a factor ±1 (exact): a select on a random bit compiles to a branch that
        # mispredicts half the time, which cost more than the rest of the sampler
        sgn = 1.0 - 2.0 * np.float64(np.int64((h >> np.uint64(8)) & np.uint64(1)))
        z = _u53(h) * _ZX[k]
        if z < _ZX[k + 1]:          # inside the part of layer k under the curve (~99 %)
            return z * sgn, h
        if k == 0:                  # base layer beyond r: the tail (Marsaglia 1964)
            while True:
                h = _mix64(h)
                a = -math.log(1.0 - _u53(h)) / _ZR
                h = _mix64(h)
                b = -math.log(1.0 - _u53(h))
                if 2.0 * b > a * a:
                    z = _ZR + a
                    return z * sgn, h
        h = _mix64(h)
        y = _ZF[k] + _u53(h) * (_ZF[k + 1] - _ZF[k])
        if y < math.exp(-0.5 * z * z):
            return z * sgn, h


@njit(inline="always", **_JIT)
def kick_hash(seed, kick):
    """The hash of (seed, kick index) that :func:`gauss_pair_h` starts from (one per kick)."""
    return _mix64(np.uint64(seed) ^ _mix64(np.uint64(kick) * np.uint64(0x2545F4914F6CDD1D)))


@njit(inline="always", **_JIT)
def _rectangle(h):
    """The ziggurat's common case for the hash state h: (candidate z with its sign, accepted)."""
    k = np.intp(h & np.uint64(255))
    z = _u53(h) * _ZX[k]
    sgn = 1.0 - 2.0 * np.float64(np.int64((h >> np.uint64(8)) & np.uint64(1)))
    return z * sgn, z < _ZX[k + 1]


@njit(**_JIT)
def _pair_sequential(h):
    """Two normals by :func:`_normal` from the state h (the rare draws that leave a rectangle)."""
    z1, h = _normal(h)
    z2, h = _normal(h)
    return z1, z2


@njit(inline="always", **_JIT)
def gauss_pair_h(hk, i):
    """:func:`gauss_pair` from the kick's hash ``hk = kick_hash(seed, kick)`` (hoisted out of
    the loop over particles: half the hashing of a kick).  Both draws are tried in their
    rectangles first (97 % of pairs); otherwise the same chain is drawn again by
    :func:`_normal` in an outlined call, so the common path holds no call and no loop."""
    h = _mix64(np.uint64(hk) ^ (np.uint64(i) * np.uint64(0x9E3779B97F4A7C15)))
    h1 = _mix64(h)
    h2 = _mix64(h1)
    z1, ok1 = _rectangle(h1)
    z2, ok2 = _rectangle(h2)
    if ok1 & ok2:
        return z1, z2
    return _pair_sequential(h)


@njit(**_JIT)
def gauss_pair(seed, kick, i):
    """Two independent standard normals, a pure function of (seed, kick index, particle)."""
    return gauss_pair_h(kick_hash(seed, kick), i)
