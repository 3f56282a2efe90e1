"""Private APIs (scipy's pocketfft r2c into a preallocated buffer; dask's task objects for graph
fusion) each sit behind one adapter with a public fallback; the fallbacks give the same numbers."""

from __future__ import annotations

import granxr.analyses as A
import numpy as np
import pytest
from granxr.analyses import _common, _kernels, testing


def _walk(T=400, N=24, seed=0):
    rng = np.random.default_rng(seed)
    return 5.0 + np.cumsum(rng.normal(scale=0.3, size=(T, N, 2)), axis=0)


def test_rfft_fallback_gives_the_same_msd_and_vacf(monkeypatch):
    ds = testing.stationary(_walk(), dt=0.1)
    m_private, c_private = A.msd(ds).values, A.vacf(ds).values
    assert _kernels._pfft is not None  # the private r2c is what normally runs here
    monkeypatch.setattr(_kernels, "_pfft", None)  # scipy.fft.rfft instead
    np.testing.assert_allclose(A.msd(ds).values, m_private, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(A.vacf(ds).values, c_private, rtol=1e-12, atol=1e-12)


def test_unfused_graph_gives_the_same_numbers(monkeypatch):
    ds = testing.stationary(_walk(seed=1), dt=0.1).chunk({"particle": 6})
    fused_m, fused_c = A.msd(ds), A.vacf(ds)
    monkeypatch.setattr(_common, "_task_graph", lambda arr: None)  # as on dask without task objects
    plain_m, plain_c = A.msd(ds), A.vacf(ds)
    # the fallback really is another graph (not fused), with the same results
    assert len(plain_m.data.__dask_graph__()) > len(fused_m.data.__dask_graph__())
    np.testing.assert_allclose(plain_m.values, fused_m.values, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(plain_c.values, fused_c.values, rtol=1e-12, atol=1e-12)
    eager = A.msd(ds.load()).values
    np.testing.assert_allclose(plain_m.values, eager, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("n", [7, 64, 1000])
def test_rfft_into_matches_numpy(n):
    a = np.random.default_rng(n).normal(size=(3, n))
    out = np.empty((3, n // 2 + 1), complex)
    np.testing.assert_allclose(_kernels._rfft_into(a, out, 1), np.fft.rfft(a, axis=-1), atol=1e-12)
