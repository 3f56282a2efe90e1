"""The heating kicks' normal generator (simulators/_jit.gauss_pair): a pure function of
(seed, kick, particle) whose output is standard normal, the two components independent."""

from __future__ import annotations

import math

import numpy as np
import pytest
from granxr.simulators._random import gauss_pair
from numba import njit
from scipy import stats

# one worker runs this file: its module fixtures are made once (pytest-xdist, --dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_rng")


@njit(cache=False)
def _draw(seed, kicks, n):
    out = np.empty((kicks, n, 2))
    for k in range(kicks):
        for i in range(n):
            a, b = gauss_pair(seed, k, i)
            out[k, i, 0] = a
            out[k, i, 1] = b
    return out


@pytest.fixture(scope="module")
def draws():
    return _draw(12345, 400, 1000)  # 8e5 normals


def test_moments_tails_and_ks(draws):
    z = draws.ravel()
    n = z.size
    assert abs(z.mean()) < 5 / math.sqrt(n)
    assert abs(z.var() - 1) < 5 * math.sqrt(2 / n)
    assert abs(stats.skew(z)) < 5 * math.sqrt(6 / n)
    assert abs(stats.kurtosis(z)) < 5 * math.sqrt(24 / n)
    for c in (1.0, 2.0, 3.0, 3.6541528853610084, 4.0):  # 3.654...: the ziggurat's tail start
        p = 2 * stats.norm.sf(c)
        assert abs(np.mean(np.abs(z) > c) - p) < 5 * math.sqrt(p * (1 - p) / n) + 1 / n
    assert stats.kstest(z, "norm").pvalue > 1e-4


def test_independence(draws):
    n = draws[..., 0].size
    pairs = [(draws[..., 0], draws[..., 1]),            # the two components
             (draws[:, :-1, 0], draws[:, 1:, 0]),       # neighbouring particles
             (draws[:-1, :, 0], draws[1:, :, 0]),       # consecutive kicks
             (draws[..., 0] ** 2, draws[..., 1] ** 2)]  # not only uncorrelated
    for a, b in pairs:
        assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 5 / math.sqrt(n)


def test_pure_function_of_its_key():
    a = _draw(7, 3, 5)
    np.testing.assert_array_equal(a, _draw(7, 3, 5))
    assert not np.any(a == _draw(8, 3, 5))


def test_stream_is_pinned():
    # heating kicks are part of a run's identity (scene + seed -> bit-identical trajectory, and
    # the catalog reuses runs of the same simulator version): these values must never change
    # silently; the hoisted per-kick form gives the same numbers
    from granxr.simulators._random import gauss_pair_h, kick_hash

    pinned = {(12345, 7, 0): (-0.720050650948708, -0.8725667918486018),
              (12345, 7, 1): (0.535556992041318, -0.611038992273879),
              (12345, 7, 999): (1.3353239189884498, 1.1681389319602602),
              (2**62 + 3, 2**40, 123456): (0.23432647850808958, -0.10312161299185475)}
    for (seed, kick, i), want in pinned.items():
        assert gauss_pair(seed, kick, i) == want
        assert gauss_pair_h(kick_hash(seed, kick), i) == want
