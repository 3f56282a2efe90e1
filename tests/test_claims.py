"""The statistics behind the paper's verdicts (granxr.analyses.claims), on data with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from granxr.analyses import claims as cl


def test_mean_err_is_the_standard_error_over_runs():
    m, e, n = cl.mean_err([1.0, 2.0, 3.0, 4.0, float("nan")])
    assert (m, n) == (2.5, 4)
    assert e == pytest.approx(np.std([1, 2, 3, 4], ddof=1) / 2)
    assert math.isnan(cl.mean_err([1.0])[1])


def test_trend_finds_a_growth_and_its_size():
    rng = np.random.default_rng(1)
    x = np.array([20.0, 30, 40, 50, 60])
    err = np.full(5, 0.01)
    y = 1.5 + 0.005 * x + rng.normal(0, 0.01, 5)  # +27 % over the range, 0.6 % errors
    t = cl.trend(x, y, err)
    assert t["slope"] == pytest.approx(0.005, abs=4 * t["slope_err"])
    assert t["p"] < 0.01  # t = 16 with 3 degrees of freedom
    assert t["rel_change"] == pytest.approx(0.2 / y.mean(), rel=0.2)
    assert cl.grows(t) == "agrees" and cl.flat(t) == "disagrees"


def test_flat_needs_the_resolution_to_exclude_five_percent():
    rng = np.random.default_rng(2)
    x = np.array([20.0, 30, 40, 50, 60])
    sharp = cl.trend(x, 2.0 + rng.normal(0, 0.005, 5), np.full(5, 0.005))
    assert cl.flat(sharp) == "agrees" and cl.grows(sharp) == "disagrees"
    blurred = cl.trend(x, 2.0 + rng.normal(0, 0.2, 5), np.full(5, 0.2))  # 10 % errors
    assert cl.flat(blurred) == "undecided"
    assert 2 * blurred["rel_change_err"] > cl.FLAT


def test_trend_scales_errors_that_understate_the_scatter():
    # points scattered by 0.1 but claiming errors of 0.001: the slope error follows the scatter
    rng = np.random.default_rng(3)
    x = np.linspace(0, 1, 20)
    y = rng.normal(0, 0.1, 20)
    t = cl.trend(x, y, np.full(20, 0.001))
    assert t["chi2_dof"] > 100
    assert t["p"] > 0.01  # no false "trend" from the understated errors


def test_compare_z_and_p():
    c = cl.compare(1.0, 0.1, 1.3, 0.0)
    assert c["z"] == pytest.approx(-3.0) and c["p"] == pytest.approx(0.0027, rel=0.01)
    assert math.isnan(cl.compare(1.0, math.nan, 1.0, 0.0)["z"])


def test_a_claim_without_data_is_undecided_not_an_error():
    out = cl.claims({})
    assert [c["id"] for c in out] == list(cl.CLAIM_IDS)
    assert {c["verdict"] for c in out} == {"undecided"}
    assert all(c["why"] and c["paper"] for c in out)


def test_a_curved_monotone_rise_grows():
    # a saturating rise (tau_r against R_s): the straight line fits badly and its chi^2 scaling
    # blurs the slope, but the end-to-end rise is many sigma
    x = [0.25, 0.5, 1.0, 1.5, 2.0]
    y = [0.061, 0.139, 0.743, 1.39, 1.59]
    e = [0.001, 0.001, 0.014, 0.027, 0.066]
    t = cl.trend(x, y, e)
    assert t["end_z"] > 20
    assert cl.grows(t) == "agrees" and cl.flat(t) == "disagrees"
    assert cl.grows(cl.trend(x, y[::-1], e[::-1])) != "agrees"
