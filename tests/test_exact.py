"""Exactly rounded sums (granxr.exact) where sums set a run's state: initial momenta, escape
energy bookkeeping. Bits must not depend on the order of the particles (a stand-in for the
summation order that numpy's SIMD code paths choose on different CPUs)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from granxr.exact import solve3, xdot2, xsum
from granxr.initial import zero_momenta


def test_xsum_is_exactly_rounded_and_order_free():
    rng = np.random.default_rng(3)
    a = rng.normal(size=10_001) * np.exp(rng.uniform(-20, 20, 10_001))
    want = math.fsum(a.tolist())
    assert xsum(a) == want
    for _ in range(5):
        assert xsum(rng.permutation(a)) == want
    b = rng.normal(size=(999, 2))
    np.testing.assert_array_equal(xsum(b, axis=0), [math.fsum(b[:, 0]), math.fsum(b[:, 1])])
    assert xdot2(np.array([3.0, 4.0])) == 25.0
    with pytest.raises(ValueError):
        xsum(b, axis=1)


def test_solve3_matches_lapack():
    rng = np.random.default_rng(4)
    for _ in range(20):
        A = rng.normal(size=(3, 3)) + 3 * np.eye(3)
        b = rng.normal(size=3)
        np.testing.assert_allclose(solve3(A, b), np.linalg.solve(A, b), rtol=1e-12, atol=1e-14)
    with pytest.raises(np.linalg.LinAlgError):
        solve3(np.ones((3, 3)), np.ones(3))


def test_zero_momenta_is_a_function_of_the_set_of_particles():
    # the same disks in another order give the same velocities bit for bit, and total momentum and
    # angular momentum vanish (numpy's pairwise sums fail the first part for some orders)
    rng = np.random.default_rng(5)
    n = 3000
    pos = rng.uniform(0, 80, (n, 2))
    vel = rng.normal(size=(n, 2)) * 3.0
    mass = np.where(rng.random(n) < 0.01, 27.0, 1.0)
    free = np.ones(n, bool)
    free[0] = False
    out = zero_momenta(pos, vel, mass, free)
    for _ in range(4):
        p = np.r_[0, 1 + rng.permutation(n - 1)]
        outp = zero_momenta(pos[p], vel[p], mass[p], free[p])
        np.testing.assert_array_equal(outp, out[p])
    c = (mass[:, None] * pos).sum(0) / mass.sum()
    r = pos - c
    scale = (mass[:, None] * np.abs(vel)).sum()
    assert np.all(np.abs((mass[:, None] * out).sum(0)) < 1e-12 * scale)
    Lz = (mass * (r[:, 0] * out[:, 1] - r[:, 1] * out[:, 0])).sum()
    assert abs(Lz) < 1e-12 * scale * 80.0
