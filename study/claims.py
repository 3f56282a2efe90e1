"""The paper's claims decided one by one from the study's numbers (:mod:`granxr.study.paper`).

:func:`claims` turns the summary of :func:`granxr.study.paper.analyse` into a list of
verdicts, one per figure or stated result of Henrique, Batrouni & Bideau, and three beyond the
paper from the kinetic theory of the 2D long-time tail (``finite-size-lnL``, ``vacf-tail``,
``heated-finite-size``: the reference stated in ``paper``), each a dict::

    {"id": "perio",            # the paper's label (figure or result)
     "paper": "...",           # what the paper says, with its numbers where it gives them
     "measured": "...",        # ours, with the error (standard error over independent runs)
     "verdict": "agrees" | "disagrees" | "undecided",
     "why": "...",             # one sentence: the test that decided it
     "numbers": {...}}         # the values behind `measured`

Nothing here is tuned to agree: each verdict is a fixed statistical rule stated in ``why``.

Statistics (pure functions on floats; errors are standard errors):

* :func:`mean_err` -- mean and standard error over independent runs (seeds): std/√n.
* :func:`trend` -- weighted least-squares line y = a + b x with the errors of y; the slope's
  standard error (scaled by √(χ²/dof) when the points scatter more than their errors say), the
  two-sided p-value of b = 0 (Student t, n − 2 dof), the relative change over the x range
  Δ = b (x_max − x_min) / ȳ with its error, and the z-score of the end-to-end change
  y(x_max) − y(x_min): "grows" is p < 0.05 with b > 0, or an end-to-end rise of more than
  3σ (a monotone but curved rise that the line's χ² scaling blurs); "does not change by
  more than 5 %" is no trend at p < 0.05, |end-to-end z| < 2 and |Δ| + 2σ_Δ < 0.05.
* :func:`compare` -- z = (a − b)/√(σ_a² + σ_b²) and its two-sided p-value.
* :func:`finite_size_models` -- D(L) against three laws by generalised least squares (χ² with
  the covariance of the points), AIC = χ² + 2 (number of fitted parameters): (a) ``lnL``, D =
  D_ref + P(L), P the predicted rise ∫ s d ln L with the measured local slopes s = T/(4πρ(D +
  ν)) (trapezoid between the boxes; 1 parameter, the offset; the covariance adds the prediction's
  own error σ_rel² P Pᵀ, σ_rel the relative error of its mean slope); (b) ``line``, D = a + bL
  (2); (c) ``saturation``, D = c (1). A law is preferred when its AIC is lower than every other's
  by at least :data:`DELTA_AIC`.
* :func:`log_convexity` -- does y grow faster than ln x: the slope of y against ln x between the
  two largest x minus that between the two smallest, with its z-score.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

VERDICTS = ("agrees", "disagrees", "undecided")
CLAIM_IDS = ("perio", "perio-vacf", "tau_r", "inertia", "lz", "D1D2", "R2_wall", "lange-v2",
             "lange-msd", "nu_theta", "nu-three-collisions", "nu-per-collision", "D_el", "v2_eta", "v2-more-b",
             "energy-P", "res-ine-v2", "res-ine-D", "tau_r-inset", "inelastic-periodic",
             "engines-agree", "finite-size-lnL", "vacf-tail", "heated-finite-size")
#: a relative change smaller than this is "independent of L"
FLAT = 0.05
#: significance level of every test
ALPHA = 0.05
#: AIC margin by which a law must beat every other to be preferred (Burnham & Anderson: a law within
#: 2 of the best keeps substantial support)
DELTA_AIC = 2.0
#: a law preferred by AIC must still fit: chi^2 p-value at least this
FIT_P = 0.01


def mean_err(values: Sequence[float]) -> tuple[float, float, int]:
    """Mean, standard error (std with ddof 1 over √n; NaN for n < 2) and n of the finite values."""
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], float)
    n = x.size
    if n == 0:
        return math.nan, math.nan, 0
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan, n


def trend(x: ArrayLike, y: ArrayLike, err: ArrayLike) -> dict[str, float]:
    """Weighted line through (x, y ± err): slope, slope_err, p (b = 0), rel_change and its error,
    and ``end_z``: the z-score of y at the largest x minus y at the smallest x."""
    xa, ya, e = (np.asarray(a, float) for a in (x, y, err))
    ok = np.isfinite(xa) & np.isfinite(ya) & np.isfinite(e) & (e > 0)
    xa, ya, e = xa[ok], ya[ok], e[ok]
    n = xa.size
    nan = {"slope": math.nan, "slope_err": math.nan, "p": math.nan, "rel_change": math.nan,
           "rel_change_err": math.nan, "n": n, "end_z": math.nan}
    if n < 3:
        return nan
    w = 1 / e**2
    xm, ym = (w * xa).sum() / w.sum(), (w * ya).sum() / w.sum()
    sxx = (w * (xa - xm) ** 2).sum()
    b = (w * (xa - xm) * (ya - ym)).sum() / sxx
    a = ym - b * xm
    chi2 = float((w * (ya - a - b * xa) ** 2).sum())
    dof = n - 2
    se = math.sqrt(1 / sxx) * max(1.0, math.sqrt(chi2 / dof))
    p = float(2 * stats.t.sf(abs(b) / se, dof))
    span = float(xa.max() - xa.min())
    ybar = float(ya.mean())
    lo, hi = int(np.argmin(xa)), int(np.argmax(xa))
    return {"slope": float(b), "slope_err": se, "p": p, "rel_change": b * span / ybar,
            "rel_change_err": se * span / abs(ybar), "n": n, "chi2_dof": chi2 / dof,
            "end_z": float((ya[hi] - ya[lo]) / math.hypot(e[hi], e[lo]))}


def compare(a: float, ea: float, b: float, eb: float) -> dict[str, float]:
    """z-score of a − b with independent errors and its two-sided p-value."""
    s = math.hypot(ea, eb) if math.isfinite(ea) and math.isfinite(eb) else math.nan
    z = (a - b) / s if s and math.isfinite(s) and s > 0 else math.nan
    return {"z": z, "p": float(2 * stats.norm.sf(abs(z))) if math.isfinite(z) else math.nan}


def _gls(y: np.ndarray, X: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, float]:
    """Generalised least squares: parameters β of y ≈ X β with covariance V, and χ² = rᵀV⁻¹r."""
    Vi = np.linalg.inv(V)
    beta = np.linalg.solve(X.T @ Vi @ X, X.T @ Vi @ y)
    r = y - X @ beta
    return beta, float(r @ Vi @ r)


def finite_size_models(box: ArrayLike, D: ArrayLike, err: ArrayLike, slope: ArrayLike,
                       slope_err: ArrayLike) -> dict[str, Any]:
    """The three laws of D(L) (module docstring) fitted to (L, D ± err), the predicted local
    slopes ``slope`` ± ``slope_err`` at each L: per law ``chi2``, ``k`` (parameters), ``aic``,
    ``p`` (χ² with n − k dof), ``params``, ``curve`` (the fitted D at each L); ``winner`` (the
    lowest AIC), ``delta`` (the next AIC minus the winner's), ``decided`` (delta >= DELTA_AIC),
    ``delta_lnL`` (the best other law's AIC minus lnL's: > 0 favours lnL), ``slope_pred`` ±
    ``slope_pred_err`` (the mean predicted slope over the range: P(L_max)/ln(L_max/L_min)), the
    freely fitted ln L slope ``slope_fit`` ± ``slope_fit_err`` (D = a + b ln L, for comparison
    only), ``n``. Points with a non-finite value or error are left out; n < 3: ``winner`` None."""
    arr = [np.asarray(a, float) for a in (box, D, err, slope, slope_err)]
    ok = np.logical_and.reduce([np.isfinite(a) for a in arr]) & (arr[2] > 0)
    L, y, e, sl, se = (a[ok] for a in arr)
    order = np.argsort(L)
    L, y, e, sl, se = L[order], y[order], e[order], sl[order], se[order]
    n = L.size
    out: dict[str, Any] = {"n": int(n), "box": L.tolist(), "winner": None, "decided": False, "models": {}}
    if n < 3:
        return out
    x = np.log(L / L[0])
    h = np.diff(x)
    P = np.concatenate([[0.0], np.cumsum(h * (sl[1:] + sl[:-1]) / 2)])
    wts = np.zeros(n)  # P(L_max) = sum w_i s_i (trapezoid weights)
    wts[:-1] += h / 2
    wts[1:] += h / 2
    s_mean = float(P[-1] / x[-1])
    s_mean_err = float(math.sqrt((wts**2 * se**2).sum()) / x[-1])
    rel = s_mean_err / s_mean if s_mean else math.nan
    diag = np.diag(e**2)
    ones = np.ones((n, 1))
    specs = {"lnL": (ones, diag + (rel**2 if math.isfinite(rel) else 0.0) * np.outer(P, P), P),
             "line": (np.column_stack([np.ones(n), L]), diag, np.zeros(n)),
             "saturation": (ones, diag, np.zeros(n))}
    for name, (X, V, offset) in specs.items():
        beta, chi2 = _gls(y - offset, X, V)
        k = X.shape[1]
        out["models"][name] = {"chi2": chi2, "k": k, "aic": chi2 + 2 * k, "dof": n - k,
                               "p": float(stats.chi2.sf(chi2, n - k)) if n > k else math.nan,
                               "params": beta.tolist(), "curve": (X @ beta + offset).tolist()}
    aic: dict[str, float] = {m: v["aic"] for m, v in out["models"].items()}
    ranked = sorted(aic, key=lambda m: aic[m])
    fit = trend(np.log(L), y, e)
    out.update(winner=ranked[0], delta=aic[ranked[1]] - aic[ranked[0]],
               decided=bool(aic[ranked[1]] - aic[ranked[0]] >= DELTA_AIC),
               delta_lnL=min(aic["line"], aic["saturation"]) - aic["lnL"],
               slope_pred=s_mean, slope_pred_err=s_mean_err, prediction=P.tolist(),
               slope_fit=fit["slope"], slope_fit_err=fit["slope_err"])
    return out


def log_convexity(x: ArrayLike, y: ArrayLike, err: ArrayLike) -> dict[str, float]:
    """Whether y grows faster than ln x: g = Δy/Δln x between the two smallest x (``g_small``)
    and between the two largest (``g_large``), ``diff`` = g_large − g_small with its standard
    error (independent errors of y; a point shared by both pairs counted once) and ``z``.
    Fewer than 3 finite points: NaN."""
    xa, ya, ea = (np.asarray(a, float) for a in (x, y, err))
    ok = np.isfinite(xa) & np.isfinite(ya) & np.isfinite(ea) & (ea > 0)
    xa, ya, ea = xa[ok], ya[ok], ea[ok]
    o = np.argsort(xa)
    xa, ya, ea = xa[o], ya[o], ea[o]
    nan = {"g_small": math.nan, "g_large": math.nan, "diff": math.nan, "diff_err": math.nan, "z": math.nan}
    if xa.size < 3:
        return nan
    lx = np.log(xa)
    c = np.zeros(xa.size)  # diff = sum c_i y_i
    a, b = lx[1] - lx[0], lx[-1] - lx[-2]
    c[0] += 1 / a
    c[1] -= 1 / a
    c[-1] += 1 / b
    c[-2] -= 1 / b
    g_small, g_large = (ya[1] - ya[0]) / a, (ya[-1] - ya[-2]) / b
    de = float(math.sqrt((c**2 * ea**2).sum()))
    d = g_large - g_small
    return {"g_small": float(g_small), "g_large": float(g_large), "diff": float(d), "diff_err": de,
            "z": float(d / de) if de > 0 else math.nan}


def _pm(v: float, e: float, digits: int = 3) -> str:
    if not math.isfinite(v):
        return "n/a"
    if not math.isfinite(e):
        return f"{v:.{digits}g}"
    return f"{v:.{digits}g} ± {e:.2g}"


def _claim(cid: str, paper: str, measured: str, verdict: str, why: str, **numbers) -> dict[str, Any]:
    assert cid in CLAIM_IDS and verdict in VERDICTS
    return {"id": cid, "paper": paper, "measured": measured, "verdict": verdict, "why": why,
            "numbers": {k: jsonable(v) for k, v in numbers.items()}}


def read_summary(path) -> dict[str, Any]:
    """A study's ``summary.json`` read back for :func:`claims`: JSON's nulls (NaN and inf when
    written) as NaN, so that the claims can be decided again from the stored numbers."""
    import json
    from pathlib import Path

    def nan(v):
        if v is None:
            return math.nan
        if isinstance(v, dict):
            return {k: nan(x) for k, x in v.items()}
        if isinstance(v, list):
            return [nan(x) for x in v]
        return v

    data = json.loads(Path(path).read_text())
    return {k: (v if k in ("claims", "causes") else nan(v)) for k, v in data.items()}


def jsonable(v):
    """``v`` with numpy floats as floats and NaN/inf as None, recursively (for JSON)."""
    if isinstance(v, dict):
        return {k: jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    return v


def grows(t: dict[str, float]) -> str:
    """Verdict of "y grows with x" from :func:`trend`."""
    if not math.isfinite(t["p"]):
        return "undecided"
    if (t["p"] < ALPHA and t["slope"] > 0) or t["end_z"] > 3:
        return "agrees"
    if t["rel_change"] + 2 * t["rel_change_err"] < FLAT:  # excluded even a 5 % growth
        return "disagrees"
    return "undecided"


def flat(t: dict[str, float]) -> str:
    """Verdict of "y does not depend on x" (by more than :data:`FLAT` over the range)."""
    if not math.isfinite(t["p"]):
        return "undecided"
    if t["p"] < ALPHA or abs(t["end_z"]) > 3:
        return "disagrees"
    if abs(t["rel_change"]) + 2 * t["rel_change_err"] < FLAT and abs(t["end_z"]) < 2:
        return "agrees"
    return "undecided"


def _trend_text(t: dict[str, float], what: str = "relative change over the range") -> str:
    return (f"{what} {100 * t['rel_change']:+.1f} ± {100 * t['rel_change_err']:.1f} %, p = {t['p']:.2g}, "
            f"end to end {t['end_z']:+.1f} sigma")


def _rows(summary, part):
    rows = summary.get(part)
    if not rows:
        raise KeyError(f"no {part} runs")
    return rows


#: claims whose disagreement comes from one shared root cause (:data:`CAUSES`)
CAUSE_OF = {"nu_theta": "paper-nu-average", "nu-three-collisions": "paper-nu-average",
            "D_el": "paper-nu-average", "nu-per-collision": "paper-nu-average",
            "R2_wall": "walls-bulk-density"}


def claims(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """One verdict per paper item (see module docstring), in the order of :data:`CLAIM_IDS`;
    each with ``cause``: the id of the root cause it shares with others (:func:`causes`) when it
    disagrees for that reason, else None."""
    out = []
    for cid in CLAIM_IDS:
        f = _BUILDERS[cid]
        try:
            c = f(summary)
        except (KeyError, IndexError, TypeError, ZeroDivisionError) as exc:
            c = _claim(cid, _PAPER[cid], "n/a", "undecided",
                       f"the study has no data for it ({type(exc).__name__}: {exc})")
        c["cause"] = CAUSE_OF.get(cid) if c["verdict"] == "disagrees" else None
        if c["cause"] == "walls-bulk-density":
            n = c["numbers"]  # named when the local density accounts for most of the walls' D(L)
            if not abs(n["end_change_scaled"]) < 0.5 * abs(n["end_change"]):
                c["cause"] = None
        c.update(power(cid, summary, c))
        out.append(c)
    return out


# ---------------------------------------------------------------------- statistical power
def _rel2(err: float, ref: float) -> float:
    """2 sigma relative to |ref| (inf when either is not finite or ref is 0)."""
    return 2 * abs(err / ref) if math.isfinite(err) and math.isfinite(ref) and ref else math.inf


def _trend_power(t: dict[str, float]) -> float:
    return 2 * t["rel_change_err"] if math.isfinite(t.get("rel_change_err", math.nan)) else math.inf


def _pw_trend(key: str, what: str):
    """A trend rule excludes a change of FLAT when 2 sigma < FLAT, and detects the change it sees
    when the line's slope is nonzero at p < 0.05 or the end-to-end change exceeds 3 sigma."""
    def f(s, c):
        t = c["numbers"][key]
        seen = t["p"] < ALPHA or abs(t["end_z"]) > 3
        return _trend_power(t), FLAT, what, abs(t["rel_change"]), 0.0 if seen else math.inf
    return f


def _pw_tau_r(s, c):
    r = _rows(s, "periodic")[-1]
    if r["box"] < 60:  # the paper's statement is at L = 60
        return math.inf, 0.5, f"the study's largest periodic box is L = {r['box']:g}, the claim is at L = 60", None
    return _rel2(r["tau_r_err"], r["tau_r"]), 0.5, "tau_r within a factor 1.5 of 20", abs(r["tau_r"] / 20 - 1)


def _pw_inertia(s, c):
    rows = _rows(s, "inertia")
    res = max(_rel2(math.hypot(r["anisotropy_err"], r["anisotropy_ideal_err"]), r["anisotropy_ideal"]) for r in rows)
    obs = min(abs(r["anisotropy"] / r["anisotropy_ideal"] - 1) for r in rows)
    return res, 0.1, "an anisotropy 10 % above that of uncorrelated positions", obs


def _pw_d1d2(s, c):
    rows = _rows(s, "D1D2")
    res = max(_rel2(math.hypot(r["split_err"], r["split_ideal_err"]), r["split_ideal"]) for r in rows)
    obs = min(abs(r["split"] / r["split_ideal"] - 1) for r in rows)
    return res, 0.1, "D1 - D2 of the periodic gas 10 % above the independent walkers' at every L", obs


def _pw_r2_wall(s, c):
    """The walls' rule decides on the end-to-end change as well as the line: its power is 2 sigma
    of D(L_max) − D(L_min), relative."""
    rows = sorted(_rows(s, "walls"), key=lambda r: r["box"])
    lo, hi = rows[0], rows[-1]
    t = c["numbers"]["trend"]
    seen = abs(t["end_z"]) > 3 or t["p"] < ALPHA
    return (_rel2(math.hypot(lo["D_err"], hi["D_err"]), lo["D"]), FLAT,
            "a 5 % change from the smallest to the largest box", abs(hi["D"] / lo["D"] - 1), None if seen else math.inf)


def _pw_lange_msd(s, c):
    lg = s["langevin"]
    both = math.hypot(lg["msd_standard_error_rel"], lg.get("lang5_standard_error_rel", 0.0) or 0.0)
    res = max(2 * both, _rel2(math.hypot(lg["D_lang_err"], lg["D_err"]), lg["D"]))
    return res, 0.1, "eq. lang5 and D = v^2/(2 gamma) to 10 %", max(lg["lang5_rms_rel"], abs(lg["D_lang"] / lg["D"] - 1))


def _pw_lange_v2(s, c):
    lg = s["langevin"]
    return _rel2(lg["v2_standard_error_rms"], lg["v2_inf_fit"]), 0.1, "a 10 % deviation of v^2(t) from eq. lang4", None


def _pw_nu(s, c):
    ref = s["nu"]["nu_uniform"]
    if c["id"] == "nu-per-collision":
        r = {round(x["R_s"], 6): x for x in s["collision_stats"]}[0.25]
        v, e = r["nu"], r["nu_err"]
    else:
        v, e = s["nu"]["nu_sim"], s["nu"]["nu_sim_err"]
    return _rel2(e, ref), 0.1, "nu~ to 10 % of the paper's value", abs(v / ref - 1)


def _pw_three(s, c):
    r = s["nu_equal"]
    return _rel2(r["collisions_sim_err"], r["collisions_sim"]), 0.25, "the collisions to 25 % (the band 2-4.5)", None


def _pw_d_el(s, c):
    ratios = [(q, e) for (_, q, e), r in zip(c["numbers"].get("ratios") or [], _rows(s, "radii")) if r.get("diffusive")]
    if not ratios:
        return math.inf, 0.1, "no radius with a diffusive window", None
    return (max(2 * e for _, e in ratios), 0.1, "D to 10 % of v^2/(2 gamma) at every diffusive R_s",
            max(abs(q - 1) for q, _ in ratios))


def _pw_v2_eta(s, c):
    h = s["heating"]["power_law"].values()
    return (max(_rel2(f["exponent_err"], 2 / 3) for f in h), 0.1, "the exponent to 10 % of 2/3",
            max(abs(1.5 * f["exponent"] - 1) for f in h))


def _pw_v2_tau(s, c):
    f = s["heating_radii"]["power_law"]
    return _rel2(f["exponent_err"], 1.0), 0.1, "the exponent to 10 % of 1", abs(f["exponent"] - 1)


def _pw_energy_p(s, c):
    P = s["heating"]["P"]["0.87"]
    v = P.get("ledger_mean", P["mean"])
    return _rel2(P.get("ledger_err", P["err"]), 0.145), 0.1, "P to 10 % of 0.145", abs(v / 0.145 - 1)


def _pw_res_ine_v2(s, c):
    rows = _rows(s, "heated_tracers")
    mid = next((r for r in rows if r["R_s"] == s["R_b"]), None)
    small = [r for r in rows if r["R_s"] < s["R_b"]]
    big = [r for r in rows if r["R_s"] > s["R_b"]]
    if mid is None or not small or not big:
        return math.inf, 0.05, "needs radii below, at and above R_b", None

    def res(r):
        return _rel2(math.hypot(r["v2_s_err"], mid["v2_s_err"]), mid["v2_s"])

    def ok(r):  # this comparison excludes 5 % or detects the difference it sees
        return res(r) < max(0.05, abs(r["v2_s"] / mid["v2_s"] - 1))

    # the rule needs every radius below R_b and one above (the one furthest above)
    top = max(big, key=lambda r: (r["v2_s"] - mid["v2_s"]) / max(res(r), 1e-300))
    need = small + [top]
    return {"res": max(res(r) for r in need), "tol": 0.05, "seen": None,
            "note": "v_s^2 against the tracer R_s = R_b's: each comparison the rule needs excludes 5 % or detects "
                    "the difference it sees", "resolved": all(ok(r) for r in need)}


def _pw_res_ine_d(s, c):
    heated = {round(r["R_s"], 6): r for r in _rows(s, "heated_radii")}
    plain = {round(r["R_s"], 6): r for r in _rows(s, "radii")}
    errs, obs = [], []
    for key in set(heated) & set(plain):
        h, u = heated[key], plain[key]
        if h["diffusive"] and u["diffusive"]:
            (qh, eh), (qu, eu) = _rw_ratio(h), _rw_ratio(u)
            errs.append(2 * math.hypot(eh, eu))
            obs.append(abs(qh / qu - 1))
    if not errs:
        return math.inf, 0.1, "no radius diffusive in both", None
    return float(np.median(errs)), 0.1, "heated over unheated D/[v^2 tau_e/2] to 10 % (most radii)", float(np.median(obs))


def _pw_engines(s, c):
    rows = _rows(s, "engines")
    res = max(_rel2(math.hypot(r["D_ed_err"], r["D_ts_err"]), r["D_ed"]) for r in rows)
    return res, 0.05, "the engines' D to 5 %", max(abs(r["D_ts"] / r["D_ed"] - 1) for r in rows)


def _pw_finite_lnL(s, c):
    n = c["numbers"]
    mods = n.get("models") or {}
    if not mods:
        return math.inf, math.nan, "fewer than 3 boxes", None
    L = np.asarray(n["box"], float)
    D = np.asarray([r["D"] for r in _rows(s, "finite_size")], float)
    err = np.asarray([r["D_err"] for r in _rows(s, "finite_size")], float)
    lnl = np.asarray(mods["lnL"]["curve"], float)
    a, b = mods["line"]["params"]
    gap = min(np.max(np.abs(lnl - (a + b * L))), np.max(np.abs(lnl - mods["saturation"]["params"][0])))
    return (2 * float(np.median(err / D)), float(gap / np.mean(D)),
            "the largest gap between the ln L law and the closer of a line and saturation", None)


def _pw_vacf_tail(s, c):
    t = c["numbers"]
    if "plateau" not in t:
        return math.inf, 0.1, "no plateau window", None
    return (_rel2(math.hypot(t["plateau_err"], t.get("prediction_err", math.nan)), t["prediction"]), 0.1,
            "the tail amplitude to 10 % of mode coupling's", abs(t["plateau"] / t["prediction"] - 1))


def _pw_heated_fs(s, c):
    n = c["numbers"]
    cv, sp = n["convexity"], n["spectrum"]
    res = max(2 * cv["diff_err"] / abs(cv["g_small"]) if cv["g_small"] else math.inf,
              sp["power_err"] if math.isfinite(sp["power_err"] or math.nan) else math.inf)
    seen = abs(cv["diff"] / cv["g_small"]) if cv["g_small"] and abs(cv["z"]) > 2 else None
    return res, 0.5, "a 50 % steeper D/D_E against ln L in the larger boxes, and the power of S_perp to 25 % of 2", seen


#: claim id -> (summary, claim) -> (resolution at 2 sigma, the rule's tolerance, what it is, the
#: effect observed[, the smallest effect the rule's test detects when not 2 sigma])
_POWER = {"perio": _pw_trend("trend", "a 5 % change over the boxes"),
          "perio-vacf": lambda s, c: max(_pw_trend("trend_integral", "a 5 % change over the boxes")(s, c),
                                         _pw_trend("trend_tau", "a 5 % change over the boxes")(s, c),
                                         key=lambda r: r[4] / max(r[3], r[1])),
          "tau_r": _pw_tau_r, "inertia": _pw_inertia, "lz": _pw_trend("trend", "a 5 % change over the boxes"),
          "D1D2": _pw_d1d2, "R2_wall": _pw_r2_wall,
          "lange-v2": _pw_lange_v2, "lange-msd": _pw_lange_msd, "nu_theta": _pw_nu, "nu-per-collision": _pw_nu,
          "nu-three-collisions": _pw_three, "D_el": _pw_d_el, "v2_eta": _pw_v2_eta, "v2-more-b": _pw_v2_tau,
          "energy-P": _pw_energy_p, "res-ine-v2": _pw_res_ine_v2, "res-ine-D": _pw_res_ine_d,
          "tau_r-inset": _pw_trend("trend", "a 5 % change over the radii"),
          "inelastic-periodic": _pw_trend("trend", "a 5 % change over the boxes"),
          "engines-agree": _pw_engines, "finite-size-lnL": _pw_finite_lnL, "vacf-tail": _pw_vacf_tail,
          "heated-finite-size": _pw_heated_fs}


def power(cid: str, summary: dict[str, Any], claim: dict[str, Any]) -> dict[str, Any]:
    """Whether this scale resolves what the claim's rule tests: ``resolution`` (the smallest
    effect, relative, that the data detect at 2 sigma; inf where the scale does not reach the
    claim's conditions), ``effect`` (the relative size the rule tests: its tolerance, or the
    effect the data show where that is larger, since a detected effect is resolved;
    ``power_note`` says what it is) and ``resolved`` = resolution < effect."""
    forced = None
    try:
        got = _POWER[cid](summary, claim)
        if isinstance(got, dict):  # a rule of several comparisons says itself whether it is resolved
            res, tol, note, seen, more, forced = got["res"], got["tol"], got["note"], got["seen"], [], got["resolved"]
        else:
            res, tol, note, seen, *more = got
    except (KeyError, IndexError, TypeError, ValueError, ZeroDivisionError) as exc:
        res, tol, note, seen, more = math.inf, math.nan, f"no data ({type(exc).__name__})", None, []
    res, eff = float(res), float(tol)
    detect = float(more[0]) if more and more[0] is not None else res  # what the rule's own test detects
    ok = bool(math.isfinite(res) and math.isfinite(eff) and res < eff)
    if seen is not None and math.isfinite(seen) and math.isfinite(eff):
        ok = ok or bool(detect < seen)
        eff = max(eff, float(seen))
    if forced is not None:
        ok = bool(forced)
    return {"resolved": ok, "resolution": jsonable(res), "effect": jsonable(eff), "power_note": note}


def causes(items: list[dict[str, Any]], summary: dict[str, Any]) -> list[dict[str, Any]]:
    """The root causes the disagreeing claims share, each explained once with its numbers:
    ``id``, ``claims`` (the ids resting on it), ``explanation``, ``numbers``."""
    out = []
    shared = [c["id"] for c in items if c.get("cause") == "paper-nu-average"]
    if shared:
        nu = summary.get("nu", {})
        cs = {round(r["R_s"], 6): r for r in summary.get("collision_stats", [])}.get(0.25, {})
        num = {"uniform": nu.get("nu_uniform"), "flux_weighted": nu.get("nu_flux"),
               "enskog_relaxation": cs.get("nu_enskog_relaxation"), "from_C_t": nu.get("nu_sim"),
               "from_C_t_err": nu.get("nu_sim_err"), "per_collision": cs.get("nu"),
               "per_collision_err": cs.get("nu_err"), "molecular_chaos": cs.get("nu_kinetic")}
        f = (lambda x: "n/a" if x is None or not math.isfinite(x) else f"{x:.3f}")
        text = (f"the paper's nu~ is the uniform average of nu(theta) over theta, with no collision-flux weight: "
                f"{f(num['uniform'])} at R_s = 0.25, against {f(num['flux_weighted'])} flux-weighted at fixed "
                f"speeds, {f(num['per_collision'])} ± {f(num['per_collision_err'])} measured per collision in the "
                f"kernel (molecular chaos {f(num['molecular_chaos'])}), {f(num['enskog_relaxation'])} for the "
                f"Enskog relaxation per collision and {f(num['from_C_t'])} ± {f(num['from_C_t_err'])} from the "
                f"tracer's C(t); gamma = -nu~ omega_c and every formula built on it inherit the factor")
        out.append({"id": "paper-nu-average", "claims": shared, "explanation": text, "numbers": jsonable(num)})
    walls = [c for c in items if c.get("cause") == "walls-bulk-density"]
    if walls:
        n = walls[0]["numbers"]
        tc = n.get("trend_enskog_centre") or {}
        phis = ", ".join(f"{b:g}: {p:.4f}" for b, p in zip(n.get("box", []), n.get("phi_centre", [])))
        text = ("with walls the disks' centres cannot enter the strip of width R along the walls, so at the same "
                "nominal packing fraction N pi R^2 / L^2 the gas away from the walls is denser in a small box: the "
                f"packing fraction measured in the central disc is {phis}; from the smallest to the largest box D "
                f"changes by {100 * n['end_change']:+.1f} %, D scaled by the Enskog value at that local packing "
                f"fraction and the run's temperature by {100 * n['end_change_scaled']:+.1f} % ({_trend_text(tc)}): the "
                "density accounts for most of the walls' D(L); the rest is the walls' own effect on the dynamics")
        out.append({"id": "walls-bulk-density", "claims": [c["id"] for c in walls], "explanation": text,
                    "numbers": jsonable({"box": n.get("box"), "phi_centre": n.get("phi_centre"), "trend_enskog": tc})})
    return out


_PAPER = {
    "nu-per-collision": "eq. gamma: nu~ is the tracer's mean relative velocity change per collision "
                        "(-0.724 at R_s = 0.25: the uniform average of nu(theta))",
    "perio": "Fig. perio a: with periodic boundaries the MSD slope, D, increases with L (20-60), "
             "already at short times",
    "perio-vacf": "Fig. perio b: the integral of C(t), proportional to D, and tau_r increase with L",
    "tau_r": "tau_r ~ 20, about 200 collisions per particle, at L = 60 (periodic, N ~ 1400)",
    "inertia": "the periodic system becomes an ellipsoid (lambda_n < lambda_p); its axes rotate and "
               "keep one direction of rotation for ~tau_r",
    "lz": "Fig. lz-t: L_z(t) fluctuates (not conserved with periodic boundaries), more for L = 50 "
          "than for L = 20",
    "D1D2": "Fig. D1D2: the eigenvalues D1, D2 of the diffusion tensor from I(t) differ strongly and "
            "depend on L",
    "R2_wall": "Fig. R2_wall: with reflecting walls (escape protocol, 500 releases) the MSD does not "
               "depend on L",
    "lange-v2": "Fig. lange a: v^2(t) of a tracer R_s = 3 R_b released from rest follows eq. lang4",
    "lange-msd": "Fig. lange b: eq. lang5 with the fitted gamma matches the simulated MSD; "
                 "D = v^2(inf)/(2 gamma)",
    "nu_theta": "Fig. nu-theta, eqs. sol1/sol2: the mean relative loss nu(theta) gives gamma = "
                "-nu~ omega_c",
    "nu-three-collisions": "R_s = R_b: relaxation takes about three collisions (from nu~)",
    "D_el": "Fig. D-el: D(R_s) from simulation agrees very well with v^2(inf)/(2 gamma), gamma from "
            "eq. gamma",
    "v2_eta": "Fig. v2-more a: v^2(inf) ~ (eta0^2)^(2/3) for e_n = 0.87 and 0.4",
    "v2-more-b": "Fig. v2-more b: v^2(inf) ~ tau_c (disks of several R)",
    "energy-P": "P(m, m) ~ 0.145 for acetate (energy balance Gamma = P omega_c m v^2)",
    "res-ine-v2": "Fig. res-ine a: heated v_s^2(inf) decreases with R_s below R_b and increases "
                  "above",
    "res-ine-D": "Fig. res-ine b: heated D is larger than v^2/(2 gamma)",
    "tau_r-inset": "Fig. res-ine b inset: tau_r = 1/gamma increases with R_s (heated)",
    "inelastic-periodic": "the growth of D with L is also seen for inelastic (heated) periodic gases",
    "engines-agree": "the time-step and the event-driven algorithms give the same results",
    "finite-size-lnL": "2D mode coupling (Alder & Wainwright 1970; Ernst, Hauge & van Leeuwen 1970): in a "
                       "periodic box of side L the velocity tail is cut off at tau_L ~ L^2/(4 pi^2 (D + nu)), so "
                       "D(L) = D(L0) + T/(4 pi rho (D + nu)) ln(L/L0), the slope with no free parameter "
                       "(beyond the paper, which reports only that D grows with L)",
    "vacf-tail": "Alder & Wainwright 1970: in 2D the normalised VACF has the tail C(t) = 1/(8 pi n (D + nu) t) "
                 "for tau_c << t << tau_L",
    "heated-finite-size": "van Noije, Ernst, Trizac & Pagonabarraga, PRE 59, 4326 (1999): under white-noise "
                          "heating the transverse velocity structure factor rises above T/m as 1/k^2 at small k "
                          "(S_perp - T/m = eta0^2/(2 nu k^2)), so the heated periodic gas' D(L) grows faster "
                          "than the elastic ln L",
}


def _perio(s):
    rows = _rows(s, "periodic")
    t = trend([r["box"] for r in rows], [r["D"] for r in rows], [r["D_err"] for r in rows])
    tc = trend([r["box"] for r in rows], [r["D_common"] for r in rows], [r["D_common_err"] for r in rows])
    diff = s.get("boundary_test", {})
    meas = ("D(L) = " + ", ".join(f"{r['box']:g}: {_pm(r['D'], r['D_err'])}" for r in rows)
            + f" (windows t = 1 .. L^2/{s['windows']['periodic_divisor']:g}); " + _trend_text(t)
            + f"; in the short common window: {_trend_text(tc)}")
    if diff:
        meas += f"; periodic minus reflecting slope p = {diff['p']:.2g}"
    return _claim("perio", _PAPER["perio"], meas, grows(t),
                  "weighted line D(L) over independent seeds: grows if the slope is > 0 at p < 0.05 or D rises from the smallest to the largest L by > 3 sigma",
                  trend=t, trend_common=tc, boundary_test=diff)


def _perio_vacf(s):
    rows = _rows(s, "periodic")
    box = [r["box"] for r in rows]
    ti = trend(box, [r["D_gk"] for r in rows], [r["D_gk_err"] for r in rows])
    tt = trend(box, [r["tau_int"] for r in rows], [r["tau_int_err"] for r in rows])
    v = grows(ti) if grows(ti) == grows(tt) else "undecided"
    meas = ("Green-Kubo D = <v^2>/2 int C at the window end: " + ", ".join(
        f"{b:g}: {_pm(r['D_gk'], r['D_gk_err'])}" for b, r in zip(box, rows)) + f" ({_trend_text(ti)}); "
            "tau_int: " + ", ".join(f"{b:g}: {_pm(r['tau_int'], r['tau_int_err'])}" for b, r in zip(box, rows))
            + f" ({_trend_text(tt)})")
    return _claim("perio-vacf", _PAPER["perio-vacf"], meas, v,
                  "both the Green-Kubo integral and tau_int (integral of C to its noise floor) must "
                  "grow with L (the rule of 'perio')", trend_integral=ti, trend_tau=tt)


def _tau_r(s):
    r = _rows(s, "periodic")[-1]
    paper_tau, paper_coll = 20.0, 200.0
    est = {k: (r[k], r[k + "_err"]) for k in ("tau_r", "tau_e", "tau_int")}
    tau0, coll0 = r["tau_r"], r["coll_r"]
    if not (math.isfinite(tau0) and math.isfinite(coll0)):
        verdict = "undecided"
    elif paper_tau / 1.5 <= tau0 <= 1.5 * paper_tau and paper_coll / 2 <= coll0 <= 2 * paper_coll:
        verdict = "agrees"
    else:
        verdict = "disagrees"
    meas = (f"L = {r['box']:g}: first zero of C {_pm(*est['tau_r'])} ({_pm(coll0, r['coll_r_err'])} "
            f"collisions per particle); the velocity memory itself: 1/e time {_pm(*est['tau_e'])}, "
            f"integral of C {_pm(*est['tau_int'])} ({_pm(r['coll_int'], r['coll_int_err'])} collisions)")
    return _claim("tau_r", _PAPER["tau_r"], meas, verdict,
                  "the paper's tau_r is the first zero of C: it agrees if that is within a factor 1.5 "
                  "of 20 and its collisions within a factor 2 of 200; the 1/e and integral times say "
                  "how many collisions the memory of the velocity really lasts",
                  paper_tau=paper_tau, paper_collisions=paper_coll, box=r["box"],
                  **{k: v for k, (v, _) in est.items()})


def _inertia(s):
    rows = _rows(s, "inertia")
    worst = []
    for r in rows:
        c = compare(r["anisotropy"], r["anisotropy_err"], r["anisotropy_ideal"], r["anisotropy_ideal_err"])
        worst.append((r, c))
    above = [c["z"] > 2 for _, c in worst]
    rot = [(r["omega_corr_time"], r["omega_corr_time_err"], r["tau_int"]) for r in rows]
    meas = "; ".join(f"L = {r['box']:g}: <(lambda_p - lambda_n)/(lambda_p + lambda_n)> = "
                     f"{_pm(r['anisotropy'], r['anisotropy_err'])} vs {_pm(r['anisotropy_ideal'], r['anisotropy_ideal_err'])} "
                     f"for uncorrelated positions; axis turning-direction persistence "
                     f"{_pm(r['persistence'], r['persistence_err'])}, angular-velocity correlation time "
                     f"{_pm(r['omega_corr_time'], r['omega_corr_time_err'])} vs tau_int {r['tau_int']:.3g}"
                     for r, _ in worst)
    if all(above):
        longer = all(w >= 0.5 * t for w, _, t in rot)
        verdict = "agrees" if longer else "undecided"
    elif not any(above):
        verdict = "disagrees"
    else:
        verdict = "undecided"
    return _claim("inertia", _PAPER["inertia"], meas, verdict,
                  "anomalous ellipse only if the anisotropy exceeds that of the same number of "
                  "uncorrelated positions in the box by > 2 sigma at every L (and the axis' "
                  "rotation then stays correlated for >= tau_r/2)", rows=rows)


def _lz(s):
    rows = _rows(s, "lz")
    t = trend([r["box"] for r in rows], [r["Lz_std"] for r in rows], [r["Lz_std_err"] for r in rows])
    meas = "std L_z: " + ", ".join(f"L = {r['box']:g}: {_pm(r['Lz_std'], r['Lz_std_err'])} "
                                   f"({_pm(r['Lz_std_scaled'], r['Lz_std_scaled_err'])} of m sqrt(N <r^2> <v^2>/2))"
                                   for r in rows) + f"; {_trend_text(t)}"
    return _claim("lz", _PAPER["lz"], meas, grows(t),
                  "the standard deviation of L_z(t) over independent seeds must grow with L (the rule of 'perio'); the ratio to m sqrt(N <r^2> <v^2>/2) compares it with uncorrelated particles",
                  trend=t, rows=rows)


def _d1d2(s):
    rows = _rows(s, "D1D2")
    nan = math.nan
    zn = [compare(r["split"], r["split_err"], r["split_ideal"], r["split_ideal_err"])["z"] for r in rows]
    zw = [compare(r["split"], r["split_err"], r.get("walls_split", nan), r.get("walls_split_err", nan))["z"]
          for r in rows]
    meas = "; ".join(
        f"L = {r['box']:g}: time means D1 = {_pm(r['D1'], r['D1_err'])}, D2 = {_pm(r['D2'], r['D2_err'])}, "
        f"D1 - D2 = {_pm(r['split'], r['split_err'])} vs {_pm(r['split_ideal'], r['split_ideal_err'])} for "
        f"independent random walkers (z = {a:+.1f}) and {_pm(r.get('walls_split', nan), r.get('walls_split_err', nan))} "
        f"for the same gas between walls (D1 = {_pm(r.get('walls_D1', nan), r.get('walls_D1_err', nan))}, D2 = "
        f"{_pm(r.get('walls_D2', nan), r.get('walls_D2_err', nan))}; two-sample z = {b:+.1f})"
        for r, a, b in zip(rows, zn, zw))
    fin_n = [v for v in zn if math.isfinite(v)]
    fin_w = [v for v in zw if math.isfinite(v)]
    both = bool(fin_w) and len(fin_w) == len(fin_n)
    if not fin_n:
        verdict = "undecided"
    elif all(v > 2 for v in fin_n) and both and all(v > 2 for v in fin_w):
        verdict = "agrees"
    elif all(v < 2 for v in fin_n) or (both and all(v < 2 for v in fin_w)):
        verdict = "disagrees"
    else:
        verdict = "undecided"
    return _claim("D1D2", _PAPER["D1D2"], meas, verdict,
                  "the quantity the paper plots, D1 and D2 of the tensor from I(t) over dt = 1, averaged over time: "
                  "how strongly they differ is the time mean of D1 - D2 per run (errors over seeds); a real "
                  "anisotropy of the periodic gas must exceed, by > 2 sigma at every L, both the splitting that the "
                  "same estimator gives for as many independent random walkers (finite-N noise) and that of the "
                  "same gas between reflecting walls (a two-sample test); disagrees if it exceeds neither by 2 "
                  "sigma at any L, or does not exceed the walled gas' at any L", rows=rows, z_null=zn, z_walls=zw)


def _r2_wall(s):
    rows = _rows(s, "walls")
    t = trend([r["box"] for r in rows], [r["D"] for r in rows], [r["D_err"] for r in rows])
    ends = sorted(rows, key=lambda r: r["box"])
    res = 2 * math.hypot(ends[0]["D_err"], ends[-1]["D_err"]) / ends[0]["D"]
    end_change = ends[-1]["D"] / ends[0]["D"] - 1
    lo, hi = rows[0]["window"]
    meas = (f"bulk D of the walled gases on the fixed window t = {lo:g}-{hi:g} (every disk that starts within "
            f"{rows[0].get('region', math.nan):g} of the centre, followed until its surface comes within "
            f"{rows[0].get('margin', math.nan):g} of a wall): "
            + ", ".join(f"{r['box']:g}: {_pm(r['D'], r['D_err'])} ({r['trajectories']} trajectories, "
                        f"{100 * r['exited']:.2g} % out by t = {hi:g})" for r in rows)
            + f"; {_trend_text(t)}; from L = {ends[0]['box']:g} to {ends[-1]['box']:g} {100 * end_change:+.1f} %, "
              f"resolving {100 * res:.1f} % (2 sigma)")
    tc = trend([r["box"] for r in rows], [r["D_rel_centre"] for r in rows], [r["D_rel_centre_err"] for r in rows])
    scaled = ends[-1]["D_rel_centre"] / ends[0]["D_rel_centre"] - 1
    meas += ("; packing fraction at the centre " + ", ".join(f"{r['box']:g}: {r['phi_centre']:.4f}" for r in rows)
             + f" (nominal N pi R^2 / L^2 = 0.30); D / D_Enskog(centre's phi, T): {_trend_text(tc)}, from the smallest "
               f"to the largest box {100 * scaled:+.1f} %")
    bt = s.get("boundary_test") or {}
    effect = "undecided"
    if math.isfinite(bt.get("z", math.nan)):
        effect = ("periodic grows faster" if bt["z"] > 2 else "walls grow faster" if bt["z"] < -2 else
                  "no difference resolved")
        meas += (f"; on the same window from L = {bt['boxes'][0]:g} to {bt['boxes'][-1]:g} the periodic D changes by "
                 f"{100 * bt['periodic_change']:+.1f} ± {100 * bt['periodic_change_err']:.1f} % and the walled by "
                 f"{100 * bt['walls_change']:+.1f} ± {100 * bt['walls_change_err']:.1f} %: periodic minus walls "
                 f"{100 * bt['diff']:+.1f} ± {100 * bt['err']:.1f} % (z = {bt['z']:+.1f}): {effect}")
    esc = s.get("escape") or []
    if esc:
        te = trend([r["box"] for r in esc], [r["D_common"] for r in esc], [r["D_common_err"] for r in esc])
        meas += (f"; the paper's escape protocol (common window {s['common_window'][0]:g}-{s['common_window'][1]:.3g}, "
                 f"{sum(r['trajectories'] for r in esc)} releases): {_trend_text(te)}")
    v = flat(t)
    why = ("independent of L if no trend at p < 0.05, no end-to-end change > 2 sigma and |change| + 2 sigma < 5 %, "
           "on the bulk escapes' window fixed before the runs (errors over seeds); the boundary effect: the "
           "changes of D from the smallest to the largest box of periodic and walled gases on that window, "
           "different if |z| > 2; "
           + ("the bulk escapes resolve 5 %" if res < FLAT else "these runs cannot resolve a 5 % change"))
    return _claim("R2_wall", _PAPER["R2_wall"], meas, v, why, trend=t, resolution=res, boundary_test=bt,
                  boundary_effect=effect, trend_enskog_centre=tc, end_change=end_change, end_change_scaled=scaled,
                  phi_centre=[r["phi_centre"] for r in rows], box=[r["box"] for r in rows])


def _lange_v2(s):
    lg = s["langevin"]
    ratio = lg["lang4_fit_rms_dev"] / lg["v2_standard_error_rms"]
    v = "agrees" if ratio < 1.5 else "disagrees"
    meas = (f"R_s = {lg['R_s']:g}: gamma (3 parameters) {_pm(lg['gamma_fit'], lg['gamma_fit_err'])}, "
            f"gamma (paper's 1 parameter: v^2(0) = 0, v^2(inf) from equipartition) "
            f"{_pm(lg['gamma_fit1'], lg['gamma_fit1_err'])}; rms deviation of the fit / statistical "
            f"error of v^2(t) = {ratio:.2f}; theory: eq. gamma {lg['gamma_paper']:.3g}, kinetic "
            f"theory {lg['gamma_enskog']:.3g}")
    return _claim("lange-v2", _PAPER["lange-v2"], meas, v,
                  "eq. lang4 describes v^2(t) if its rms deviation is < 1.5 x the statistical error "
                  "of the curve", ratio=ratio, **{k: lg[k] for k in ("gamma_fit", "gamma_fit1", "gamma_paper", "gamma_enskog")})


def _lange_msd(s):
    lg = s["langevin"]
    c = compare(lg["D_lang"], lg["D_lang_err"], lg["D"], lg["D_err"])
    se = lg["msd_standard_error_rel"]
    se_fit = lg.get("lang5_standard_error_rel", math.nan)
    both = math.hypot(se, se_fit) if math.isfinite(se_fit) else se
    ok = lg["lang5_rms_rel"] < 2 * both and abs(c["z"]) < 2
    meas = (f"rms relative deviation of eq. lang5 (v0 = 0, fitted gamma and v^2(inf)) from the MSD for t <= "
            f"{lg['lang5_t_max']:.3g}: {100 * lg['lang5_rms_rel']:.1f} % (1-parameter gamma: "
            f"{100 * lg['lang5_rms_rel1']:.1f} %) against the MSD's statistical error {100 * se:.1f} % rms and "
            f"eq. lang5's own from the fitted parameters (jackknife over runs) {100 * se_fit:.1f} %: combined "
            f"{100 * both:.1f} %; v^2/(2 gamma_fit) = {_pm(lg['D_lang'], lg['D_lang_err'])} vs D = "
            f"{_pm(lg['D'], lg['D_err'])} (z = {c['z']:.2f})")
    return _claim("lange-msd", _PAPER["lange-msd"], meas, "agrees" if ok else "disagrees",
                  "agrees if eq. lang5 deviates from the MSD by less than 2 x the combined error of the MSD "
                  "(rms over lags, from independent runs) and of eq. lang5 with the fitted gamma and v^2(inf) "
                  "(jackknife over runs), and v^2/(2 gamma) is within 2 sigma of D",
                  z=c["z"], rms=lg["lang5_rms_rel"], standard_error=se, fit_standard_error=se_fit)


def _nu_theta(s):
    r = s["nu"]
    cu = compare(r["nu_sim"], r["nu_sim_err"], r["nu_uniform"], 0.0)
    cf = compare(r["nu_sim"], r["nu_sim_err"], r["nu_flux"], 0.0)
    meas = (f"R_s = {r['R_s']:g}: simulated nu~ = -1/(omega_c tau_e) = {_pm(r['nu_sim'], r['nu_sim_err'])}; "
            f"paper's average as written {r['nu_uniform']:.3f} (z = {cu['z']:.1f}), flux-weighted "
            f"{r['nu_flux']:.3f} (z = {cf['z']:.1f})")
    v = "agrees" if abs(cu["z"]) < 2 else "disagrees"
    return _claim("nu_theta", _PAPER["nu_theta"], meas, v,
                  "the paper's nu~ must match the relaxation per collision that the tracer's C(t) shows "
                  "(within 2 sigma)", z_uniform=cu["z"], z_flux=cf["z"], **r)


def _nu_per_collision(s):
    rows = {round(r["R_s"], 6): r for r in s["collision_stats"]}
    r = rows[0.25]
    ref = s["nu"]
    cu = compare(r["nu"], r["nu_err"], ref["nu_uniform"], 0.0)
    ck = compare(r["nu"], r["nu_err"], r["nu_kinetic"], 0.0)
    meas = (f"R_s = 0.25: <dv_s.v_s>/<v_s^2> over {r['collisions_per_run']:.0f} collisions a run = "
            f"{_pm(r['nu'], r['nu_err'])} ({r['seeds']} runs); the paper's uniform average {ref['nu_uniform']:.3f} "
            f"(z = {cu['z']:.1f}), flux-weighted at fixed speeds {ref['nu_flux']:.3f}, molecular chaos "
            f"-4a/(2+a) = {r['nu_kinetic']:.3f} (z = {ck['z']:.1f}), the Enskog relaxation per collision "
            f"{r['nu_enskog_relaxation']:.3f}, -1/(omega_c tau_e) from C(t) {_pm(ref['nu_sim'], ref['nu_sim_err'])}")
    if 0.5 in rows:
        e = rows[0.5]
        meas += f"; equal disks {_pm(e['nu'], e['nu_err'])} (molecular chaos {e['nu_kinetic']:.3f})"
    v = "agrees" if abs(cu["z"]) < 2 else ("disagrees" if abs(cu["z"]) > 3 else "undecided")
    why = ("the paper's nu~ read as what it stands for in eq. gamma, the tracer's mean relative velocity change per "
           "collision, measured from every tracer collision (kernel sums of dv.v and v^2 before the collision, "
           "run.collision_stats; error over runs); agrees if within 2 sigma of the paper's value, disagrees if more "
           "than 3 sigma from it, else undecided")
    return _claim("nu-per-collision", _PAPER["nu-per-collision"], meas, v, why, z_uniform=cu["z"], z_kinetic=ck["z"],
                  **{k: r[k] for k in ("R_s", "nu", "nu_err", "nu_kinetic", "nu_enskog_relaxation")})


def _three(s):
    r = s["nu_equal"]
    v = "agrees" if 2.0 <= r["collisions_sim"] <= 4.5 else "disagrees"
    meas = (f"R_s = R_b: collisions within the 1/e time of C, simulated {_pm(r['collisions_sim'], r['collisions_sim_err'])}; "
            f"paper's average as written 1/|nu~| = {1 / abs(r['nu_uniform']):.2f} (nu~ = {r['nu_uniform']:.3f}), "
            f"flux-weighted {1 / abs(r['nu_flux']):.2f} (nu~ = {r['nu_flux']:.3f})")
    return _claim("nu-three-collisions", _PAPER["nu-three-collisions"], meas, v,
                  "'about three' read as 2 to 4.5 collisions per 1/e relaxation of the velocity", **r)


def _d_el(s):
    rows = _rows(s, "radii")
    ratios = [(r["R_s"], r["D"] / r["D_paper"], r["D_err"] / r["D_paper"]) for r in rows]
    diffusive = [bool(r.get("diffusive", False)) for r in rows]
    ok = [abs(q - 1) < max(0.1, 2 * e) for (_, q, e), d in zip(ratios, diffusive) if d]
    en = [(r["D"] / r["D_enskog"]) for r in rows]
    meas = ("D / [v^2/(2 gamma_paper)]: " + ", ".join(
                f"R_s = {a:g}: {q:.2f} ± {e:.2f}" + ("" if d else " (not diffusive: not counted)")
                for (a, q, e), d in zip(ratios, diffusive))
            + "; D / [v^2/(2 gamma_E)] (kinetic theory): " + ", ".join(f"{q:.2f}" for q in en)
            + f"; the paper's omega_c with nu~ at R_s = R_b implies D = {s['theory']['D_paper_equal']:.2f} "
            f"vs Enskog {s['theory']['enskog_D']:.2f}")
    n = len(ok)
    v = "undecided" if n == 0 else ("agrees" if all(ok) else ("disagrees" if sum(ok) < n / 2 else "undecided"))
    return _claim("D_el", _PAPER["D_el"], meas, v,
                  "agreement means D within max(10 %, 2 sigma) of v^2/(2 gamma) at every R_s whose MSD window is "
                  "diffusive (like res-ine-D, the others are not counted; none diffusive: undecided)",
                  ratios=ratios, enskog_ratios=en, diffusive=n)


def _v2_eta(s):
    h = s["heating"]["power_law"]
    parts, oks = [], []
    for en, f in h.items():
        c = compare(f["exponent"], f["exponent_err"], 2 / 3, 0.0)
        oks.append(abs(c["z"]) < 2 or abs(f["exponent"] - 2 / 3) < 0.02)
        parts.append(f"e_n = {en}: exponent {_pm(f['exponent'], f['exponent_err'])}")
    return _claim("v2_eta", _PAPER["v2_eta"], "; ".join(parts), "agrees" if all(oks) else "disagrees",
                  "each fitted exponent within 2 sigma (or 0.02) of 2/3", fits=h)


def _v2_tau(s):
    f = s["heating_radii"]["power_law"]
    c = compare(f["exponent"], f["exponent_err"], 1.0, 0.0)
    v = "agrees" if abs(c["z"]) < 2 or abs(f["exponent"] - 1) < 0.03 else "disagrees"
    rows = s["heating_radii"]["runs"]
    meas = (", ".join(f"R = {r['radius']:g}: v^2 = {_pm(r['v2'], r['v2_err'])}, tau_c = {r['tau_c']:.4g}" for r in rows)
            + f"; v^2 ~ tau_c^b, b = {_pm(f['exponent'], f['exponent_err'])}")
    return _claim("v2-more-b", _PAPER["v2-more-b"], meas, v, "exponent within 2 sigma (or 0.03) of 1", fit=f)


def _energy_p(s):
    P = s["heating"]["P"]["0.87"]
    if "ledger_mean" in P:  # the dissipation measured by the energy ledger (run.energy_ledger)
        value, err = P["ledger_mean"], P["ledger_err"]
        how = (f"P = Gamma tau_c / (m v^2), Gamma the energy the collisions took per particle and time "
               f"(energy ledger) = {_pm(value, err)} over {P['n']} runs (from the injection, "
               f"eta0^2 tau_c / v^2: {_pm(P['mean'], P['err'])}; injected / dissipated = "
               f"{_pm(P['injected_per_dissipated'], P['injected_per_dissipated_err'])})")
    else:
        value, err = P["mean"], P["err"]
        how = f"P = eta0^2 tau_c / v^2 = {_pm(value, err)} over {P['n']} runs"
    ok = abs(value - 0.145) <= max(0.1 * 0.145, 2 * err)
    low = s["heating"]["P"]["0.4"]
    meas = (f"acetate (e_n = 0.87, e_s = 0.4, mu = 0.25): {how}; e_n = 0.4: "
            f"{_pm(low.get('ledger_mean', low['mean']), low.get('ledger_err', low['err']))}")
    return _claim("energy-P", _PAPER["energy-P"], meas, "agrees" if ok else "disagrees",
                  "within max(10 %, 2 sigma) of 0.145 ('approximately')", P=P)


def _res_ine_v2(s):
    rows = _rows(s, "heated_tracers")
    by = {r["R_s"]: r for r in rows}
    rb = s["R_b"]
    small = [r for r in rows if r["R_s"] < rb]
    big = [r for r in rows if r["R_s"] > rb]
    mid = by.get(rb)
    meas = ("v_s^2(inf), stationary heated runs: " + ", ".join(f"R_s = {r['R_s']:g}: {_pm(r['v2_s'], r['v2_s_err'])}"
                                                              for r in rows)
            + (f" (bath {_pm(mid['v2_b'], mid['v2_b_err'])})" if mid else ""))
    if not (small and big and mid):
        return _claim("res-ine-v2", _PAPER["res-ine-v2"], meas, "undecided", "needs radii below, at and above R_b")
    dec = all(compare(r["v2_s"], r["v2_s_err"], mid["v2_s"], mid["v2_s_err"])["z"] > 2 for r in small)
    inc = any(compare(r["v2_s"], r["v2_s_err"], mid["v2_s"], mid["v2_s_err"])["z"] > 2 for r in big)
    notdec = all(compare(r["v2_s"], r["v2_s_err"], mid["v2_s"], mid["v2_s_err"])["z"] < -2 for r in small)
    v = "agrees" if dec and inc else ("disagrees" if notdec else "undecided")
    return _claim("res-ine-v2", _PAPER["res-ine-v2"], meas, v,
                  "v_s^2 at R_s < R_b above that at R_b by > 2 sigma, and some R_s > R_b above it by > 2 sigma")


def _rw_ratio(r) -> tuple[float, float]:
    """D / [v_s^2/(2 gamma)] with gamma = 1/tau_e (the random-walk value from the tracer's own
    C(t)) and its relative error from D's and tau_e's (and v_s^2's where known)."""
    q = r["D"] / (r["v2_s"] * r["tau_e"] / 2)
    rel = math.sqrt(sum((r.get(k + "_err", 0.0) / r[k]) ** 2 for k in ("D", "tau_e", "v2_s")
                        if math.isfinite(r.get(k + "_err", 0.0)) and r[k]))
    return q, rel


def _res_ine_d(s):
    heated = {round(r["R_s"], 6): r for r in _rows(s, "heated_radii")}
    plain = {round(r["R_s"], 6): r for r in _rows(s, "radii")}
    parts, larger, level, n = [], 0, 0, 0
    for key in sorted(set(heated) & set(plain)):
        h, u = heated[key], plain[key]
        if not (h["diffusive"] and u["diffusive"]):
            parts.append(f"R_s = {key:g}: not diffusive in its window (heated slope {h.get('slope', math.nan):.2f}), "
                         f"not counted")
            continue
        n += 1
        qh, eh = _rw_ratio(h)
        qu, eu = _rw_ratio(u)
        ratio = qh / qu
        err = ratio * math.hypot(eh, eu)
        larger += ratio - 1 > 2 * err
        level += ratio - 1 <= 2 * err and 2 * err < 0.1
        parts.append(f"R_s = {key:g}: D/[v^2 tau_e/2] heated {qh:.3f} ± {qh * eh:.3f}, unheated {qu:.3f} ± "
                     f"{qu * eu:.3f}, ratio {ratio:.3f} ± {err:.3f}; heated D vs v^2/(2 gamma_paper) "
                     f"{_pm(h['D'], h['D_err'])} vs {h['D_paper']:.3g}")
    v = "undecided" if n == 0 else ("agrees" if larger > n / 2 else ("disagrees" if level > n / 2 else "undecided"))
    return _claim("res-ine-D", _PAPER["res-ine-D"], "; ".join(parts) or "no radius with both runs", v,
                  "heating must raise D above the random-walk value v^2/(2 gamma): the same formula for heated and "
                  "unheated tracers of the same R_s, gamma = 1/tau_e from each one's own C(t), so the ratio of "
                  "D/[v^2 tau_e/2] heated to unheated tests the heating alone (gamma_paper's own failure cancels); "
                  "agrees if that ratio exceeds 1 by > 2 sigma for most R_s diffusive in both, disagrees if for "
                  "most it does not while resolving 5 % (2 sigma < 0.1), else undecided",
                  larger=larger, level=level, diffusive=n)


def _tau_inset(s):
    rows = _rows(s, "heated_radii")
    t_sim = trend([r["R_s"] for r in rows], [r["tau_e"] for r in rows], [r["tau_e_err"] for r in rows])
    meas = ("1/gamma (eq. gamma with measured v^2): " + ", ".join(f"{r['R_s']:g}: {1 / r['gamma_paper']:.3g}" for r in rows)
            + "; simulated 1/e time of C: " + ", ".join(f"{r['R_s']:g}: {_pm(r['tau_e'], r['tau_e_err'])}" for r in rows)
            + f" ({_trend_text(t_sim)})")
    return _claim("tau_r-inset", _PAPER["tau_r-inset"], meas, grows(t_sim),
                  "the simulated relaxation time must grow with R_s (the rule of 'perio')", trend=t_sim)


def _inel_perio(s):
    rows = _rows(s, "inelastic_periodic")
    t = trend([r["box"] for r in rows], [r["D_rel"] for r in rows], [r["D_rel_err"] for r in rows])
    meas = ("heated acetate gas, periodic, D / D_Enskog(T measured): " + ", ".join(
        f"L = {r['box']:g}: {_pm(r['D_rel'], r['D_rel_err'])} (D = {_pm(r['D'], r['D_err'])}, v^2 = {r['v2']:.3g})"
        for r in rows) + f"; {_trend_text(t)}")
    return _claim("inelastic-periodic", _PAPER["inelastic-periodic"], meas, grows(t),
                  "D scaled by the Enskog value at each run's temperature must grow with L (the rule of 'perio')", trend=t)


def _engines(s):
    rows = _rows(s, "engines")
    zs, parts = [], []
    for r in rows:
        cd = compare(r["D_ed"], r["D_ed_err"], r["D_ts"], r["D_ts_err"])
        ct = compare(r["tau_ed"], r["tau_ed_err"], r["tau_ts"], r["tau_ts_err"])
        zs += [cd["z"], ct["z"]]
        parts.append(f"L = {r['box']:g}: D event-driven {_pm(r['D_ed'], r['D_ed_err'])} vs time-step "
                     f"{_pm(r['D_ts'], r['D_ts_err'])} (z = {cd['z']:.1f}); tau_int {_pm(r['tau_ed'], r['tau_ed_err'])} "
                     f"vs {_pm(r['tau_ts'], r['tau_ts_err'])} (z = {ct['z']:.1f})")
    fin = [abs(z) for z in zs if math.isfinite(z)]
    v = "undecided" if not fin else ("agrees" if max(fin) < 3 else "disagrees")
    return _claim("engines-agree", _PAPER["engines-agree"], "; ".join(parts), v,
                  "every |z| < 3 between the two engines on the same scenes (independent seeds)", z=zs)


def _finite_lnL(s):
    rows = _rows(s, "finite_size")
    col = lambda k: [r[k] for r in rows]  # noqa: E731
    fm = finite_size_models(col("box"), col("D"), col("D_err"), col("slope"), col("slope_err"))
    per = "; ".join(f"L = {r['box']:g}: D = {_pm(r['D'], r['D_err'])}, nu(k_min) = {_pm(r['nu'], r['nu_err'])}, "
                    f"s = {_pm(r['slope'], r['slope_err'])}" for r in rows)
    why = ("D(L) = apparent D at W = L^2/40 ([MSD(W) - MSD(W/2)]/2W, online MSD, standard errors over seeds); "
           "the ln L law's slope is not fitted: s = T/(4 pi rho (D + nu)) from each box's own T, rho, D and "
           "nu(2 pi/L) (kept transverse currents), integrated over ln L between the boxes (trapezoid), its "
           "error in the covariance; laws compared by AIC = chi^2 + 2k (lnL: 1 parameter, line in L: 2, "
           f"saturation: 1): agrees if lnL's AIC is lower than both others' by >= {DELTA_AIC:g} and its chi^2 "
           f"p >= {FIT_P:g}; disagrees if another law beats it by >= {DELTA_AIC:g}, or it wins but p < {FIT_P:g}; "
           "else undecided")
    if fm["winner"] is None:
        return _claim("finite-size-lnL", _PAPER["finite-size-lnL"], per or "n/a", "undecided",
                      "needs at least 3 box sizes; " + why, **fm)
    mods = fm["models"]
    others = min(mods["line"]["aic"], mods["saturation"]["aic"])
    lnl = mods["lnL"]
    if fm["delta_lnL"] >= DELTA_AIC:
        verdict = "agrees" if lnl["p"] >= FIT_P else "disagrees"
    elif others + DELTA_AIC <= lnl["aic"]:
        verdict = "disagrees"
    else:
        verdict = "undecided"
    meas = (per + f"; predicted mean slope {_pm(fm['slope_pred'], fm['slope_pred_err'])} per unit ln L (fitted "
            f"freely: {_pm(fm['slope_fit'], fm['slope_fit_err'])}); AIC lnL {lnl['aic']:.1f} (chi^2 "
            f"{lnl['chi2']:.1f}, {lnl['dof']} dof, p = {lnl['p']:.2g}), line {mods['line']['aic']:.1f} (p = "
            f"{mods['line']['p']:.2g}), saturation {mods['saturation']['aic']:.1f} (p = {mods['saturation']['p']:.2g}); "
            f"best other minus lnL: {fm['delta_lnL']:+.1f}")
    return _claim("finite-size-lnL", _PAPER["finite-size-lnL"], meas, verdict, why, **fm)


def _vacf_tail(s):
    rows = _rows(s, "finite_size")
    r = max(rows, key=lambda x: x["box"])
    t = r["tail"]
    why = ("t C(t) of the online VACF averaged over the correlator's lags in [10 mean free times, tau_L/3] of the "
           "largest box (tau_L = L^2/(4 pi^2 (D_W + nu)), D_W and nu(2 pi/L) from the same runs), mean and standard "
           "error over seeds, against 1/(8 pi n (D + nu)) with D = MSD(t)/4t of the same runs at each lag (mode "
           "coupling with the disk's own Gaussian spread), times the box's mode-sum factor (the missing k = 0 "
           "mode), averaged over the same lags, its error from nu's; agrees if the plateau is > 3 sigma above 0 "
           "and within 2 sigma (combined) of the prediction; disagrees if more than 3 sigma from it; else undecided")
    w = t["window"]
    head = (f"L = {r['box']:g} (tau_L = {r['tau_L']:.3g}): window t = {w[0]:.3g} .. {w[1]:.3g} ({t['lags']} lags)")
    if "plateau" not in t or not math.isfinite(t.get("plateau_err", math.nan)):
        return _claim("vacf-tail", _PAPER["vacf-tail"], head + ": too short a window (or one run) for a plateau",
                      "undecided", why, box=r["box"], **t)
    c = compare(t["plateau"], t["plateau_err"], t["prediction"], t["prediction_err"])
    detected = t["plateau"] > 3 * t["plateau_err"]
    verdict = "agrees" if detected and abs(c["z"]) < 2 else ("disagrees" if abs(c["z"]) > 3 else "undecided")
    meas = (head + f": t C(t) = {_pm(t['plateau'], t['plateau_err'])} against 1/(8 pi n (D + nu)) = "
            f"{_pm(t['amplitude'], t['amplitude_err'])} (D = MSD(t)/4t"
            + (f", window mean {t['D_apparent']:.3g}" if "D_apparent" in t else "")
            + f"; x box factor {t['box_factor']:.3f}: {_pm(t['prediction'], t['prediction_err'])}), ratio "
            f"{t['plateau'] / t['prediction']:.3f}, z = {c['z']:.1f}")
    if "amplitude_DW" in t:
        meas += f"; with the box's long-time D_W instead: 1/(8 pi n (D_W + nu)) = {t['amplitude_DW']:.3g}"
    if "plateau_early" in t and "plateau_late" in t:
        meas += (f"; first / second half of the window (ln t): {_pm(t['plateau_early'], t['plateau_early_err'])} / "
                 f"{_pm(t['plateau_late'], t['plateau_late_err'])}")
    return _claim("vacf-tail", _PAPER["vacf-tail"], meas, verdict, why, box=r["box"], z=c["z"], **t)


def heated_spectrum(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The excess E = S⊥/(T/m) − 1 of every (box, shell) of the heated periodic runs: the power
    law E ∝ k^-p fitted by :func:`trend` on (ln k, ln E) over the points with E > 2σ (≥ 3 of
    them), and E at the smallest k with its error; measured against predicted (η0²/(2νk²T/m))."""
    pts = [(k, s - 1, e, pr - 1) for r in rows for k, s, e, pr in
           zip(r["k"], r["S_rel"], r["S_rel_err"], r.get("S_rel_pred", [math.nan] * len(r["k"])))]
    pts = [q for q in pts if all(math.isfinite(v) for v in q[:3])]
    if not pts:
        raise KeyError("no S_perp of the heated runs")
    sig = [q for q in pts if q[2] > 0 and q[1] > 2 * q[2]]
    t = trend([math.log(q[0]) for q in sig], [math.log(q[1]) for q in sig], [q[2] / q[1] for q in sig])
    kmin = min(pts, key=lambda q: q[0])
    ratio = [q[1] / q[3] for q in pts if math.isfinite(q[3]) and q[3] > 0]
    return {"power": -t["slope"], "power_err": t["slope_err"], "n_fit": len(sig), "k_min": kmin[0],
            "excess_kmin": kmin[1], "excess_kmin_err": kmin[2], "excess_kmin_pred": kmin[3],
            "measured_over_predicted": ratio}


def _heated_fs(s):
    rows = _rows(s, "inelastic_periodic")
    sp = heated_spectrum(rows)
    cv = log_convexity([r["box"] for r in rows], [r["D_rel"] for r in rows], [r["D_rel_err"] for r in rows])
    faster = "yes" if cv["z"] > 2 else ("no" if cv["z"] < -2 else "unknown")
    E, Ee, p, pe = sp["excess_kmin"], sp["excess_kmin_err"], sp["power"], sp["power_err"]
    rises = math.isfinite(Ee) and E > 2 * Ee
    if rises and math.isfinite(pe) and abs(p - 2) <= 2 * pe + 0.25:
        inv_k2 = "yes"
    elif (math.isfinite(Ee) and E + 2 * Ee < 0.1) or (rises and math.isfinite(pe) and abs(p - 2) > 3 * pe + 0.25):
        inv_k2 = "no"
    else:
        inv_k2 = "unknown"
    verdict = ("agrees" if faster == inv_k2 == "yes" else
               "disagrees" if "no" in (faster, inv_k2) else "undecided")
    ratio = sp["measured_over_predicted"]
    meas = ("S_perp/(T/m): " + "; ".join(
        f"L = {r['box']:g}: " + ", ".join(f"k = {k:.3g}: {_pm(v, e)}" for k, v, e in zip(r["k"], r["S_rel"], r["S_rel_err"]))
        for r in rows)
            + f"; excess at k_min = {sp['k_min']:.3g}: {_pm(E, Ee)} (eta0^2/(2 nu k^2 T/m) with the heated gas' nu(k): "
            f"{sp['excess_kmin_pred']:.3g}); excess ~ k^-p, p = {_pm(p, pe)} over {sp['n_fit']} points"
            + (f"; measured / predicted excess {min(ratio):.2f}-{max(ratio):.2f}" if ratio else ""))
    meas += (f"; D/D_E slope per ln L: {cv['g_small']:.3g} (smallest boxes) -> {cv['g_large']:.3g} (largest), "
             f"difference {_pm(cv['diff'], cv['diff_err'])} (z = {cv['z']:.1f})")
    why = ("faster than ln L: the slope of D/D_E against ln L between the two largest boxes exceeds that between "
           "the two smallest by > 2 sigma (below by > 2 sigma: slower); S_perp rises as 1/k^2: the excess "
           "S_perp/(T/m) - 1 at the smallest k is > 2 sigma and the power p of a weighted fit ln(excess) vs ln k "
           "(points with excess > 2 sigma) is within 2 sigma + 0.25 of 2 (no: excess + 2 sigma < 0.1, or p more "
           "than 3 sigma + 0.25 from 2); errors over seeds (one seed: its time blocks); agrees if both hold, "
           "disagrees if either fails, else undecided")
    return _claim("heated-finite-size", _PAPER["heated-finite-size"], meas, verdict, why,
                  faster_than_lnL=faster, inverse_k2=inv_k2, convexity=cv, spectrum=sp)


_BUILDERS = {"perio": _perio, "perio-vacf": _perio_vacf, "tau_r": _tau_r, "inertia": _inertia, "lz": _lz,
             "D1D2": _d1d2, "R2_wall": _r2_wall, "lange-v2": _lange_v2, "lange-msd": _lange_msd,
             "nu_theta": _nu_theta, "nu-three-collisions": _three, "nu-per-collision": _nu_per_collision, "D_el": _d_el, "v2_eta": _v2_eta,
             "v2-more-b": _v2_tau, "energy-P": _energy_p, "res-ine-v2": _res_ine_v2, "res-ine-D": _res_ine_d,
             "tau_r-inset": _tau_inset, "inelastic-periodic": _inel_perio, "engines-agree": _engines,
             "finite-size-lnL": _finite_lnL, "vacf-tail": _vacf_tail, "heated-finite-size": _heated_fs}


def _power_text(c: dict[str, Any]) -> str:
    res, eff = c.get("resolution"), c.get("effect")
    f = (lambda x: "n/a" if x is None or not math.isfinite(x) else f"{100 * x:.2g} %")
    head = "resolved" if c.get("resolved") else "NOT RESOLVED at this scale"
    return f"{head}: detects {f(res)} at 2 sigma; the rule tests {f(eff)} ({c.get('power_note', '')})"


def table(items: list[dict[str, Any]]) -> str:
    """The claims as plain text: id, verdict, then the paper's statement, ours and why."""
    lines = [f"{'claim':<20} {'verdict':<10} measured", "-" * 100]
    for c in items:
        lines.append(f"{c['id']:<20} {c['verdict']:<10} {c['measured']}")
        lines.append(f"{'':<20} {'':<10} paper: {c['paper']}")
        lines.append(f"{'':<20} {'':<10} why: {c['why']}")
        if c.get("cause"):
            lines.append(f"{'':<20} {'':<10} cause: {c['cause']} (explained below the table)")
        if "resolved" in c:
            lines.append(f"{'':<20} {'':<10} {_power_text(c)}")
    return "\n".join(lines)


def markdown(items: list[dict[str, Any]], title: str = "The paper's claims",
             shared: list[dict[str, Any]] | None = None) -> str:
    """The claims as a Markdown page: a table of id, verdict and shared cause, the causes
    explained once (``shared``, :func:`causes`), then each claim in full."""
    esc = (lambda t: str(t).replace("|", "\\|"))
    lines = [f"# {title}", "", "| claim | verdict | resolved | cause | the paper says |", "|---|---|---|---|---|"]
    lines += [f"| `{c['id']}` | **{c['verdict']}** | {'yes' if c.get('resolved') else '**no**'} | {c.get('cause') or ''} | "
              f"{esc(c['paper'])} |" for c in items]
    for cause in shared or []:
        lines += ["", f"## cause `{cause['id']}` ({', '.join(cause['claims'])})", "", cause["explanation"]]
    for c in items:
        lines += ["", f"## `{c['id']}`: {c['verdict']}", "", f"- paper: {c['paper']}",
                  f"- measured: {c['measured']}", f"- why: {c['why']}"]
        if "resolved" in c:
            lines.append(f"- power: {_power_text(c)}")
    return "\n".join(lines) + "\n"
