"""The statistics behind the paper's verdicts (granxr.study.claims), on data with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from granxr.study import claims as cl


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


# ---------------------------------------------------------------------- finite-size law
BOXES = [20.0, 30.0, 40.0, 60.0, 120.0, 240.0]


def _fs_rows(D, err=0.01, slope=0.4, slope_err=0.01, tail=None):
    rows = []
    for L, d in zip(BOXES, D):
        rows.append({"box": L, "D": float(d), "D_err": err, "nu": 4.5, "nu_err": 0.1,
                     "slope": slope, "slope_err": slope_err, "tau_L": L**2 / (4 * np.pi**2 * 6.5),
                     "tail": tail or {"window": [1.2, 3.0], "lags": 0}})
    return rows


def _verdict(cid, summary):
    return next(c for c in cl.claims(summary) if c["id"] == cid)


def test_finite_size_models_prediction_and_fits():
    """The predicted rise is the trapezoid of the local slopes in ln L (exact for a constant
    slope); exact ln L data with that slope fit lnL with chi^2 = 0 and the offset D(L_min)."""
    L = np.array(BOXES)
    D = 2.0 + 0.4 * np.log(L / 20)
    fm = cl.finite_size_models(L, D, np.full(6, 0.01), np.full(6, 0.4), np.full(6, 0.01))
    np.testing.assert_allclose(fm["prediction"], 0.4 * np.log(L / 20), rtol=1e-12)
    assert fm["slope_pred"] == pytest.approx(0.4) and fm["slope_fit"] == pytest.approx(0.4)
    lnl = fm["models"]["lnL"]
    assert lnl["chi2"] == pytest.approx(0.0, abs=1e-12) and lnl["params"][0] == pytest.approx(2.0)
    assert lnl["k"] == 1 and fm["models"]["line"]["k"] == 2 and fm["models"]["saturation"]["k"] == 1
    assert fm["winner"] == "lnL" and fm["decided"] and fm["delta_lnL"] > 100
    # a slope growing with L: the trapezoid of s(L) = 0.3 + 0.001 L, not the mean slope x ln L
    s = 0.3 + 0.001 * L
    fm = cl.finite_size_models(L, D, np.full(6, 0.01), s, np.full(6, 0.01))
    x = np.log(L / 20)
    want = np.concatenate([[0], np.cumsum(np.diff(x) * (s[1:] + s[:-1]) / 2)])
    np.testing.assert_allclose(fm["prediction"], want, rtol=1e-12)
    assert fm["slope_pred"] == pytest.approx(want[-1] / x[-1])
    assert cl.finite_size_models(L[:2], D[:2], [0.01] * 2, [0.4] * 2, [0.01] * 2)["winner"] is None


def test_finite_size_verdict_follows_the_law_the_data_pick():
    rng = np.random.default_rng(4)
    L = np.array(BOXES)
    noise = rng.normal(0, 0.01, 6)
    lnL = 2.0 + 0.4 * np.log(L / 20) + noise
    line = 1.9 + 0.01 * L + noise          # the paper's L = 20-60 rise continued as a line
    flat = 2.0 + noise
    assert _verdict("finite-size-lnL", {"finite_size": _fs_rows(lnL)})["verdict"] == "agrees"
    for D in (line, flat):
        c = _verdict("finite-size-lnL", {"finite_size": _fs_rows(D)})
        assert c["verdict"] == "disagrees", c["measured"]
    c = _verdict("finite-size-lnL", {"finite_size": _fs_rows(line)})
    assert c["numbers"]["winner"] == "line" and c["numbers"]["delta_lnL"] < -2
    # errors too large to tell the laws apart: undecided
    assert _verdict("finite-size-lnL", {"finite_size": _fs_rows(lnL, err=1.0)})["verdict"] == "undecided"
    # the verdict flips as the data move from the predicted ln L law to saturation
    verdicts = [_verdict("finite-size-lnL", {"finite_size": _fs_rows(2.0 + f * 0.4 * np.log(L / 20), err=0.03)})
                ["verdict"] for f in (1.0, 0.5, 0.0)]
    assert verdicts[0] == "agrees" and verdicts[-1] == "disagrees"
    assert set(verdicts) <= set(cl.VERDICTS)


def test_the_prediction_error_enters_the_ln_L_fit():
    """Data on ln L with slope 0.5 against a predicted 0.4: rejected (p < 0.01) when the
    prediction is sharp, accepted when its error (0.06 per box) covers the difference."""
    L = np.array(BOXES)
    D = 2.0 + 0.5 * np.log(L / 20)
    sharp = cl.finite_size_models(L, D, np.full(6, 0.01), np.full(6, 0.4), np.full(6, 1e-6))
    loose = cl.finite_size_models(L, D, np.full(6, 0.01), np.full(6, 0.4), np.full(6, 0.06))
    assert sharp["models"]["lnL"]["p"] < 0.01 < loose["models"]["lnL"]["p"]
    assert _verdict("finite-size-lnL", {"finite_size": _fs_rows(D, slope_err=1e-6)})["verdict"] == "disagrees"
    assert _verdict("finite-size-lnL", {"finite_size": _fs_rows(D, slope_err=0.06)})["verdict"] == "agrees"


def _tail(plateau, err, pred=0.016, pred_err=0.0005):
    return {"window": [1.2, 60.0], "lags": 40, "amplitude": pred, "amplitude_err": pred_err, "box_factor": 1.0,
            "prediction": pred, "prediction_err": pred_err, "plateau": plateau, "plateau_err": err}


def test_vacf_tail_verdict_flips_at_its_thresholds():
    sig = math.hypot(0.0003, 0.0005)
    def v(plateau, err=0.0003):
        return _verdict("vacf-tail", {"finite_size": _fs_rows([2.0] * 6, tail=_tail(plateau, err))})["verdict"]
    assert v(0.016) == "agrees"
    assert v(0.016 + 1.9 * sig) == "agrees" and v(0.016 + 2.5 * sig) == "undecided"
    assert v(0.016 + 3.1 * sig) == "disagrees" and v(0.016 - 3.1 * sig) == "disagrees"
    assert v(0.0, err=0.0003) == "disagrees"          # no tail at all
    assert v(0.016, err=0.01) == "undecided"          # not detected (< 3 sigma above 0)
    c = _verdict("vacf-tail", {"finite_size": _fs_rows([2.0] * 6)})   # an empty window
    assert c["verdict"] == "undecided" and "too short" in c["measured"]


# ---------------------------------------------------------------------- heated periodic gas
def _heated_rows(excess=lambda k: 0.8 / k**2, D_rel=(1.55, 2.79, 4.17), err=0.03, D_err=0.08):
    rows = []
    for L, d in zip((20.0, 40.0, 60.0), D_rel):
        k = 2 * np.pi * np.sqrt([1.0, 2.0, 4.0]) / L
        s = 1 + excess(k)
        rows.append({"box": L, "D_rel": d, "D_rel_err": D_err, "k": k.tolist(), "S_rel": s.tolist(),
                     "S_rel_err": (err * s).tolist(), "S_rel_pred": s.tolist()})
    return rows


def test_log_convexity():
    x = np.array([20.0, 40.0, 60.0])
    flat = cl.log_convexity(x, np.log(x), [0.01] * 3)
    assert flat["diff"] == pytest.approx(0.0, abs=1e-12) and flat["g_small"] == pytest.approx(1.0)
    lin = cl.log_convexity(x, 0.07 * x, [0.01] * 3)
    assert lin["g_large"] > lin["g_small"] and lin["z"] > 2
    # the middle point is in both slopes: diff = y3/b - y2 (1/a + 1/b) + y1/a
    a, b = np.log(2), np.log(1.5)
    assert lin["diff_err"] == pytest.approx(0.01 * math.sqrt(1 / a**2 + (1 / a + 1 / b) ** 2 + 1 / b**2))
    assert math.isnan(cl.log_convexity(x[:2], x[:2], [0.1] * 2)["z"])


def test_heated_verdict_needs_both_the_1_over_k2_rise_and_the_fast_growth():
    assert _verdict("heated-finite-size", {"inelastic_periodic": _heated_rows()})["verdict"] == "agrees"
    c = _verdict("heated-finite-size", {"inelastic_periodic": _heated_rows()})
    assert c["numbers"]["spectrum"]["power"] == pytest.approx(2.0, abs=1e-9)
    # an elastic-like spectrum (S_perp = T/m): disagrees
    c = _verdict("heated-finite-size", {"inelastic_periodic": _heated_rows(excess=lambda k: 0 * k, err=0.02)})
    assert c["verdict"] == "disagrees" and c["numbers"]["inverse_k2"] == "no"
    # a 1/k rise (p = 1, well measured): disagrees; p = 1.8: agrees (within 0.25)
    assert _verdict("heated-finite-size", {"inelastic_periodic": _heated_rows(excess=lambda k: 0.5 / k)})["verdict"] == "disagrees"
    assert _verdict("heated-finite-size", {"inelastic_periodic": _heated_rows(excess=lambda k: 0.8 / k**1.8)})["verdict"] == "agrees"
    # D growing as ln L exactly, slower (sqrt ln L), or too noisy to tell
    ln = tuple(1.0 + 0.8 * np.log(np.array([20.0, 40.0, 60.0]) / 20))
    assert _verdict("heated-finite-size", {"inelastic_periodic": _heated_rows(D_rel=ln)})["verdict"] == "undecided"
    slow = tuple(1.0 + 2.0 * np.sqrt(np.log(np.array([20.0, 40.0, 60.0]) / 10)))
    assert _verdict("heated-finite-size", {"inelastic_periodic": _heated_rows(D_rel=slow, D_err=0.01)})["verdict"] == "disagrees"
    assert _verdict("heated-finite-size", {"inelastic_periodic": _heated_rows(D_err=0.5)})["verdict"] == "undecided"


def test_nu_per_collision_verdict_flips_at_its_thresholds():
    """Agrees within 2 sigma of the paper's uniform nu~, disagrees beyond 3 sigma."""
    def v(nu, err=0.02):
        summary = {"nu": {"nu_uniform": -0.724, "nu_flux": -1.256, "nu_sim": -1.69, "nu_sim_err": 0.05},
                   "collision_stats": [{"R_s": 0.25, "seeds": 4, "collisions_per_run": 1300.0, "nu": nu,
                                        "nu_err": err, "nu_kinetic": -1.231, "nu_enskog_relaxation": -1.778}]}
        return _verdict("nu-per-collision", summary)
    assert v(-0.724)["verdict"] == "agrees" and v(-0.724 - 1.9 * 0.02)["verdict"] == "agrees"
    assert v(-0.724 - 2.5 * 0.02)["verdict"] == "undecided"
    c = v(-1.236)
    assert c["verdict"] == "disagrees" and abs(c["numbers"]["z_kinetic"]) < 1
    assert _verdict("nu-per-collision", {"nu": {}})["verdict"] == "undecided"   # no data


def test_D_el_counts_only_diffusive_windows():
    def v(diffusive, q=(1.0, 1.0, 2.5)):
        rows = [{"R_s": r, "D": d, "D_err": 0.02, "D_paper": 1.0, "D_enskog": 1.0, "diffusive": f}
                for r, d, f in zip((0.25, 0.5, 1.0), q, diffusive)]
        return _verdict("D_el", {"radii": rows, "theory": {"D_paper_equal": 1.0, "enskog_D": 1.0}})["verdict"]
    assert v((True, True, True)) == "undecided"          # 2 of 3 agree
    assert v((True, True, False)) == "agrees"            # the failing one is not diffusive
    assert v((False, False, False)) == "undecided"
    assert v((True, True, True), q=(2.0, 2.5, 3.0)) == "disagrees"


def test_lange_msd_counts_the_fitted_parameters_error():
    """A deviation of 3 % against an MSD error of 1 % disagrees, unless eq. lang5's own error
    from the fitted parameters (2 %) makes the combined error large enough."""
    def v(fit_se):
        lg = {"D_lang": 1.0, "D_lang_err": 0.05, "D": 1.0, "D_err": 0.05, "msd_standard_error_rel": 0.01,
              "lang5_standard_error_rel": fit_se, "lang5_rms_rel": 0.03, "lang5_rms_rel1": 0.05,
              "lang5_t_max": 4.0}
        return _verdict("lange-msd", {"langevin": lg})["verdict"]
    assert v(float("nan")) == "disagrees" and v(0.005) == "disagrees"
    assert v(0.02) == "agrees"


def test_res_ine_D_is_heated_against_unheated_with_one_formula():
    """D/[v^2 tau_e/2] of heated over unheated tracers of the same R_s: above 1 by > 2 sigma
    agrees; level within a resolved 5 % disagrees; unresolved or not diffusive: undecided."""
    def rows(q, err=0.01, diffusive=True):
        return [{"R_s": r, "D": q * 2.0, "D_err": err * 2.0 * q, "v2_s": 2.0, "tau_e": 2.0, "tau_e_err": 0.0,
                 "diffusive": diffusive, "D_paper": 5.0, "slope": 1.0} for r in (0.25, 0.5, 1.0)]
    def v(q_heated, err=0.01, diffusive=True):
        return _verdict("res-ine-D", {"heated_radii": rows(q_heated, err, diffusive), "radii": rows(1.0, err)})
    assert v(1.2)["verdict"] == "agrees"
    assert v(1.0)["verdict"] == "disagrees" and v(0.9)["verdict"] == "disagrees"
    assert v(1.2, err=0.2)["verdict"] == "undecided"
    assert v(1.2, diffusive=False)["verdict"] == "undecided"


def test_claims_that_share_the_paper_nu_average_name_it_once():
    summary = {"nu": {"R_s": 0.25, "nu_uniform": -0.724, "nu_flux": -1.256, "nu_sim": -1.69, "nu_sim_err": 0.05,
                      "collisions_sim": 0.6, "collisions_sim_err": 0.02},
               "collision_stats": [{"R_s": 0.25, "seeds": 4, "collisions_per_run": 1300.0, "nu": -1.236,
                                    "nu_err": 0.018, "nu_kinetic": -1.231, "nu_enskog_relaxation": -1.778}]}
    items = cl.claims(summary)
    by = {c["id"]: c for c in items}
    assert by["nu_theta"]["verdict"] == "disagrees" and by["nu_theta"]["cause"] == "paper-nu-average"
    assert by["nu-per-collision"]["cause"] == "paper-nu-average"
    assert by["perio"]["cause"] is None  # undecided: no data, no cause
    (cause,) = cl.causes(items, summary)
    assert set(cause["claims"]) >= {"nu_theta", "nu-per-collision"}
    for number in ("-0.724", "-1.256", "-1.778", "-1.690", "-1.236"):
        assert number in cause["explanation"], number
    page = cl.markdown(items, shared=[cause])
    assert page.count("## cause `paper-nu-average`") == 1
