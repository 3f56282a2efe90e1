"""Diffusion coefficient, mean square velocity and the Langevin description (paper sec. III).

* :func:`diffusion` -- D from the least-squares line MSD(t) ~ 4 D t + c (paper eq. D) over a
  window [t_min, t_max]; standard error from ``n_blocks`` blocks of particles / trajectories:
  D_err = std_b(D_b) / sqrt(n_b). Default window (chosen per curve from the data, returned as
  the variables ``t_min``/``t_max``): t_min = end of the ballistic regime (local log-log slope of
  the MSD below 1.2), t_max = 1/4 of the longest lag (stationary) or the smallest exit time
  (escape), and for reflecting walls also before the MSD reaches 5 % of its plateau (L - 2R)^2/3.
  Also ``diffusive`` (bool): the local log-log slope d ln MSD / d ln t fell below ``slope_max``
  (1.2) at some lag <= t_max / 2, i.e. the window is past the ballistic regime (otherwise the
  default t_min is t_max / 2, or the first lag if the slope never falls, and D is the slope of a
  still ballistic curve: report it as "not diffusive"); and ``slope``, the mean local log-log
  slope over the lags of the window (~1 when diffusive, 2 ballistic). D is computed as before.
* :func:`v2` -- v^2(t) = <|v|^2> over particles (species selectable) or escape trajectories.
* :func:`langevin_v2` -- eq. lang4: v^2(t) = v2_inf + (v2_0 - v2_inf) exp(-2 gamma t).
* :func:`langevin_msd` -- eq. lang5:
  <|r(t)-r(0)|^2> = (v0^2 - q/gamma)(1 - e^{-gamma t})^2/gamma^2 + 2 q t/gamma^2
                    - 2 q (1 - e^{-gamma t})/gamma^3,  q = gamma v2_inf;  D = v2_inf / (2 gamma).
* :func:`langevin_fit` -- gamma, v2_0, v2_inf of eq. lang4 fitted to v^2(t), mapped over leading
  dims. Given a *dataset*, the standard errors come from ``n_blocks`` blocks of trajectories /
  particles (each block's v^2(t) fitted; err = std_b / sqrt(n_b)): the points of one v^2(t)
  curve are correlated in time, so the covariance of ``curve_fit`` (the errors given for a bare
  v^2 curve) underestimates them several-fold. ``v2_0`` and/or ``v2_inf`` given (floats or
  DataArrays broadcasting against the leading dims; NaN entries stay free) are held fixed and
  only the other parameters (at least gamma) are fitted (the paper's one-parameter fit: gamma
  with v2_0, v2_inf fixed); a fixed parameter has err 0 and is listed in ``attrs["fixed"]``.
* :func:`langevin_msd_rms` -- relative rms deviation of a measured MSD from eq. lang5,
  sqrt( mean_k [(MSD(t_k) - M_lang5(t_k)) / MSD(t_k)]^2 ) over the lags t_min < t_k <= t_max
  with finite MSD > 0 (default: every lag t_k > 0).
* :func:`heated_free_msd` -- eq. r2-ine, v2_0 t^2 + (2/3) eta0^2 t^3 (heated, between collisions).
* :func:`power_law` -- y = A x^b along a sweep coordinate (eq. stat2: exponent 2/3 in eta0^2).

A single tracer (``species="s"`` with one particle) has no particle blocks: its D_err comes
from ``n_blocks`` consecutive time segments instead (each fitted on the same window, lags
beyond a segment dropped).

Shapes: MSD (..., lag) -> Dataset of (...) scalars; v^2 (..., time) -> Dataset of (...) scalars;
:func:`langevin_msd_rms` -> (...) DataArray.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr
from granxr.analyses import _common as C
from granxr.boundary import BOUNDARIES
from granxr import theory
from granxr.analyses._kernels import fit_window, linfit_window, window_slope
from granxr.theory import langevin_v2
from granxr.theory import msd_between_collisions_heated as heated_free_msd

__all__ = ["diffusion", "v2", "langevin_v2", "langevin_msd", "langevin_fit", "langevin_msd_rms",
           "heated_free_msd", "power_law"]


def _saturation(ds: xr.Dataset, species: str | None):
    """The MSD's long-time limit: (L - 2R)^2 / 3 with walls on both axes, inf with a periodic
    axis, along which the disk diffuses without bound (DataArray or float)."""
    if C.protocol(ds) == "escape" or "radius" not in ds:
        return np.inf
    L = C.box_length(ds)
    R = C.select_species(ds, species)["radius"].mean("particle")
    sat = (L - 2.0 * R) ** 2 / 3.0  # twice the variance of a uniform centre, per axis x 2
    walled = [k for k, cls in BOUNDARIES.items() if not any(cls.periodic)]
    b = C.boundary_of(ds)
    if isinstance(b, str):
        return sat if b in walled else np.inf
    return sat.where(b.isin(walled), np.inf)


def _time_blocks(ds: xr.Dataset, species: str | None, n_blocks: int) -> xr.DataArray:
    """MSD of ``n_blocks`` consecutive time segments (..., block, lag), NaN beyond a segment."""
    from granxr.analyses.msd import msd, msd_sums

    T = ds.sizes["time"]
    seg = T // max(1, n_blocks)
    if seg < 4:
        num, den = msd_sums(ds, species)
        return (num / den.where(den > 0)).isel(block=slice(0, 1)) * np.nan
    curves = []
    for i in range(n_blocks):
        c = msd(ds.isel(time=slice(i * seg, (i + 1) * seg)), species)
        curves.append(c.drop_vars("lag").pad(lag=(0, T - seg)))
    lag = C.lag_coord(ds["time"])
    out = xr.concat(curves, "block").assign_coords(lag=lag)
    return out.chunk({"lag": -1}) if C.is_dask(out) else out  # lag is a core dim of the fits


def diffusion(ds: xr.Dataset, t_min: float | None = None, t_max: float | None = None,
              species: str | None = None, n_blocks: int = 8, all_data: bool = False,
              saturation_fraction: float = 0.05, slope_max: float = 1.2, online: bool | None = None) -> xr.Dataset:
    """D from MSD ~ 4 D t + c on [t_min, t_max]; Dataset D, D_err, intercept, t_min, t_max,
    diffusive, slope.

    ``online``: fit the run's online multiple-tau MSD (``msd_online``, a ``[correlators]`` run)
    instead of the frames; default: when the run has it and no particle frames. It is summed
    over the particles, so D_err is NaN (errors come from independent runs).

    ``saturation_fraction``: for reflecting walls the default window ends where the MSD reaches
    this fraction of the plateau (L - 2R)^2/3; confinement already lowers the fitted D by ~10 %
    at 0.05 (scale-free for a walk in a box), which is why the paper uses the escape protocol.
    ``slope_max``: the default t_min is the first lag where d ln MSD / d ln t < slope_max;
    ``diffusive`` is False when that never happens at a lag <= t_max / 2 (then the default window
    is still ballistic and D is not a diffusion coefficient); ``slope``: the mean local slope
    over the window.
    """
    from granxr.analyses.msd import escape_displacement2, msd_sums

    escape = C.is_escape(ds, species)
    from_online = not escape and (online or (online is None and "position" not in ds and "msd_online" in ds))
    blocks = None
    if from_online:
        from granxr.analyses.msd import msd as _msd

        total = _msd(ds, species=species, online=True)
        frac = 0.25
        how = "none: the online MSD is summed over the particles"
    elif escape:
        d2 = escape_displacement2(ds, all_data=all_data)
        db = C.blocked(d2, "trajectory", n_blocks)
        s = db.sum("member", skipna=True)
        n = db.notnull().sum("member")
        frac = 1.0
    else:
        s, n = msd_sums(ds, species, n_blocks=n_blocks)
        frac = 0.25
    if not from_online:
        total = s.sum("block", skipna=False) / n.sum("block", skipna=False).where(lambda x: x > 0)
        blocks = s / n.where(n > 0)
        how = "trajectories" if escape else "particles"
        if blocks.sizes["block"] < 2 and not escape:  # a single tracer: blocks of time instead
            blocks = _time_blocks(ds, species, n_blocks)
            how = "time segments"
    lag = total["lag"]
    sat = _saturation(ds, species)
    tmin_in = np.nan if t_min is None else float(t_min)
    tmax_in = np.nan if t_max is None else float(t_max)
    win = xr.apply_ufunc(
        fit_window, total, lag, sat,
        input_core_dims=[["lag"], ["lag"], []], output_core_dims=[["bound"]],
        kwargs={"tmin": tmin_in, "tmax": tmax_in, "frac_max": frac, "sat_frac": saturation_fraction,
                "slope_max": float(slope_max)},
        dask="parallelized", output_dtypes=[np.float64],
        dask_gufunc_kwargs={"output_sizes": {"bound": 2}},
    )
    lo, hi = win.isel(bound=0), win.isel(bound=1)
    diag = xr.apply_ufunc(
        window_slope, total, lag, lo, hi,
        input_core_dims=[["lag"], ["lag"], [], []], output_core_dims=[["coef"]],
        kwargs={"slope_max": float(slope_max)}, dask="parallelized", output_dtypes=[np.float64],
        dask_gufunc_kwargs={"output_sizes": {"coef": 2}},
    )

    def fit(y):
        return xr.apply_ufunc(
            linfit_window, y, lag, lo, hi,
            input_core_dims=[["lag"], ["lag"], [], []], output_core_dims=[["coef"]],
            dask="parallelized", output_dtypes=[np.float64],
            dask_gufunc_kwargs={"output_sizes": {"coef": 2}},
        )

    ft = fit(total)
    D = ft.isel(coef=0, drop=True) / 4.0
    if blocks is None:
        err = xr.full_like(D, np.nan)
    else:
        err = C.block_stderr(fit(blocks).isel(coef=0, drop=True) / 4.0)
    rule = (f"MSD ~ 4 D t + c on [t_min, t_max]; default t_min: local log-log slope < {slope_max:g}; "
            f"default t_max: {frac:g} x longest lag" + ("" if escape else
            f", reflecting: before MSD reaches {saturation_fraction:g} x (L-2R)^2/3"))
    out = xr.Dataset(attrs=dict(ds.attrs))
    out["D"] = C.label(D, ds, "length^2/time", "diffusion coefficient D", window_rule=rule)
    if blocks is None:
        out["D_err"] = C.label(err, ds, "length^2/time", "standard error of D (no blocks)",
                               n_blocks=0, note=f"NaN: {how}; take errors over independent runs")
        out["D"].attrs["msd_estimator"] = "online multiple-tau correlator (granxr.multitau)"
    else:
        note = ("NaN unless at least 2 blocks have a fit: a single tracer's time segments (duration / "
                "n_blocks) must be longer than t_max") if how == "time segments" else \
            "NaN unless at least 2 blocks have a fit"
        out["D_err"] = C.label(err, ds, "length^2/time", f"standard error of D (blocks of {how})",
                               n_blocks=int(blocks.sizes["block"]), note=note)
    out["intercept"] = C.label(ft.isel(coef=1, drop=True), ds, "length^2", "fit intercept c")
    out["t_min"] = C.label(lo.drop_vars("bound", errors="ignore"), ds, "time", "fit window start")
    out["t_max"] = C.label(hi.drop_vars("bound", errors="ignore"), ds, "time", "fit window end")
    diffusive = diag.isel(coef=0, drop=True) == 1.0
    out["diffusive"] = C.label(diffusive.drop_vars("bound", errors="ignore"), ds, "1",
                               "window past the ballistic regime",
                               definition=f"local log-log slope d ln MSD / d ln t < {slope_max:g} "
                                          "at some lag <= t_max / 2")
    out["slope"] = C.label(diag.isel(coef=1, drop=True).drop_vars("bound", errors="ignore"), ds, "1",
                           "mean local log-log slope d ln MSD / d ln t over the fit window")
    out.attrs["window_rule"] = rule
    return out


def _speed2(ds: xr.Dataset, species: str | None, all_data: bool) -> tuple[xr.DataArray, str]:
    """|v|^2 (..., time, member) and the member dim ("trajectory" or "particle")."""
    if C.is_escape(ds, species):
        v = ds["tracer_velocity"].astype(np.float64, copy=False)
        s = (v ** 2).sum("spatial", skipna=False)
        if not all_data and "exit_time" in ds:
            s = s.where(~(ds["time"] >= ds["exit_time"].min("trajectory", skipna=True)))
        return s, "trajectory"
    if "velocity" not in ds:
        C.positions(ds)  # the error that names what such a run has
    v = C.select_species(ds, species)["velocity"].astype(np.float64, copy=False)
    return (v ** 2).sum("spatial", skipna=False), "particle"


def _v2_of(s: xr.DataArray, member: str, ds: xr.Dataset, species: str | None) -> xr.DataArray:
    return C.label(s.mean(member, skipna=True), ds, "length^2/time^2", "mean square velocity v^2",
                   name="v2", species=species if species is not None else "all")


def v2(ds: xr.Dataset, species: str | None = None, all_data: bool = False) -> xr.DataArray:
    """Mean square velocity v^2(t) = <|v|^2> over particles or trajectories, dims (..., time)."""
    return _v2_of(*_speed2(ds, species, all_data), ds, species)


def langevin_msd(t, gamma, v2_0, q=None, v2_inf=None):
    """Eq. lang5 (:func:`granxr.theory.langevin_msd`) with the noise strength given as
    q or as v2_inf = q / gamma."""
    if v2_inf is None:
        if q is None:
            raise ValueError("give q or v2_inf")
        v2_inf = q / gamma
    return theory.langevin_msd(t, gamma, v2_0, v2_inf)


def _lang_jac(t, g, a, b):
    """Analytic Jacobian of eq. lang4 (exact, so the fit converges to round-off)."""
    e = np.exp(-2.0 * g * t)
    return np.stack([-2.0 * t * (a - b) * e, e, 1.0 - e], axis=-1)


_PARAMS = ("gamma", "v2_0", "v2_inf")


def _lang_fit_1d(y, t, t_min, t_max, v2_0=np.nan, v2_inf=np.nan):
    """Eq. lang4 fitted to one curve -> [gamma, v2_0, v2_inf, their errors]; a finite v2_0 /
    v2_inf is held fixed (error 0) and only the other parameters are fitted."""
    from scipy.optimize import curve_fit

    out = np.full(6, np.nan)
    fixed = np.array([False, np.isfinite(v2_0), np.isfinite(v2_inf)])
    free = ~fixed
    ok = np.isfinite(y) & (t >= t_min) & (t <= t_max)
    if ok.sum() < max(4, free.sum() + 1):
        return out
    tt, yy = t[ok], y[ok]
    tt0 = tt - tt[0]
    v0 = v2_0 if fixed[1] else yy[0]
    vinf = v2_inf if fixed[2] else np.mean(yy[-max(1, yy.size // 5):])
    half = 0.5 * (v0 + vinf)
    cross = np.flatnonzero((yy - half) * np.sign(v0 - vinf) <= 0)
    t_half = tt0[cross[0]] if cross.size and tt0[cross[0]] > 0 else 0.1 * tt0[-1]
    g0 = np.log(2.0) / (2.0 * t_half)
    full = np.array([g0, v0, vinf], dtype=np.float64)

    def params(p):
        q = full.copy()
        q[free] = p
        return q

    def model(t, *p):
        return langevin_v2(t, *params(p))

    def jac(t, *p):
        return _lang_jac(t, *params(p))[:, free]

    try:
        # trial steps of the optimiser may try gamma < 0, where exp(-2 gamma t) overflows: expected
        # on short noisy curves, and a non-finite result is discarded below
        with np.errstate(over="ignore", invalid="ignore"):
            p, cov = curve_fit(model, tt, yy, p0=full[free], jac=jac, maxfev=20000, ftol=1e-15,
                               xtol=1e-15, gtol=1e-15)
    except (RuntimeError, ValueError):
        return out
    if not np.all(np.isfinite(p)):
        return out
    out[:3] = params(p)
    err = np.zeros(3)
    err[free] = np.sqrt(np.abs(np.diag(np.atleast_2d(cov))))
    out[3:] = err
    return out


def _lang_fit(y, t, v2_0, v2_inf, t_min, t_max):
    y = np.asarray(y, dtype=np.float64)
    lead = y.shape[:-1]
    flat = y.reshape(-1, y.shape[-1])
    f0 = np.broadcast_to(np.asarray(v2_0, dtype=np.float64), lead).reshape(-1)
    finf = np.broadcast_to(np.asarray(v2_inf, dtype=np.float64), lead).reshape(-1)
    t = np.asarray(t, dtype=np.float64)
    res = np.stack([_lang_fit_1d(r, t, t_min, t_max, a, b) for r, a, b in zip(flat, f0, finf)])
    return res.reshape(lead + (6,))


def _fixed_arg(x):
    """A fixed parameter as an apply_ufunc argument: NaN (free) when None."""
    if x is None:
        return np.nan
    return x.astype(np.float64) if isinstance(x, xr.DataArray) else float(x)


def langevin_fit(v2: xr.DataArray | xr.Dataset, t_min: float | None = None,
                 t_max: float | None = None, dim: str | None = None, species: str | None = None,
                 all_data: bool = False, n_blocks: int = 8, v2_0=None, v2_inf=None) -> xr.Dataset:
    """Fit eq. lang4 to v^2(t) -> Dataset gamma, v2_0, v2_inf (+ ``*_err``), D = v2_inf/(2 gamma).

    ``v2``: a v^2(t) curve (errors: fit covariance, which treats its points as independent), or
    a trajectory dataset (v^2 from :func:`v2` with ``species``/``all_data``; errors from
    ``n_blocks`` blocks of trajectories or particles). ``dim``: the time dimension (default
    ``time``, or ``lag``); other dims are mapped over. ``v2_0`` / ``v2_inf``: hold v^2(0) /
    v^2(infinity) fixed at these values (floats or DataArrays broadcasting against the leading
    dims, NaN entries free) and fit only the rest; fixed parameters get err 0, and
    ``attrs["fixed"]`` (dataset) lists them, e.g. "v2_0, v2_inf" ("" when all were fitted).
    """
    fixed_names = [k for k, x in (("v2_0", v2_0), ("v2_inf", v2_inf)) if x is not None]
    if isinstance(v2, xr.Dataset):
        ds = v2
        s, member = _speed2(ds, species, all_data)
        out = langevin_fit(_v2_of(s, member, ds, species), t_min, t_max, v2_0=v2_0, v2_inf=v2_inf)
        nb = min(int(n_blocks), s.sizes[member])
        if nb >= 2:
            plural = "trajectories" if member == "trajectory" else "particles"
            curves = C.blocked(s, member, nb, core=("time",)).mean("member", skipna=True)
            fb = langevin_fit(curves, t_min, t_max, v2_0=v2_0, v2_inf=v2_inf)
            for k in _PARAMS:
                err = C.block_stderr(fb[k])
                fix = {"v2_0": v2_0, "v2_inf": v2_inf}.get(k)
                if fix is not None:  # exactly 0, not the round-off of identical block values
                    err = err.where(~np.isfinite(_fixed_arg(fix)), 0.0)
                out[k + "_err"] = err.assign_attrs(out[k + "_err"].attrs, n_blocks=nb,
                                                   long_name=out[k + "_err"].attrs["long_name"]
                                                   + f" (blocks of {plural})")
        else:  # one trajectory / particle: the curve's fit covariance is all there is
            for k in _PARAMS:
                out[k + "_err"].attrs["long_name"] += " (fit covariance: underestimates)"
        return out
    dim = dim or ("time" if "time" in v2.dims else "lag")
    if C.is_dask(v2):
        v2 = v2.chunk({dim: -1})
    lo = -np.inf if t_min is None else float(t_min)
    hi = np.inf if t_max is None else float(t_max)
    res = xr.apply_ufunc(
        _lang_fit, v2, v2[dim], _fixed_arg(v2_0), _fixed_arg(v2_inf),
        input_core_dims=[[dim], [dim], [], []], output_core_dims=[["param"]],
        kwargs={"t_min": lo, "t_max": hi}, dask="parallelized", output_dtypes=[np.float64],
        dask_gufunc_kwargs={"output_sizes": {"param": 6}},
    )
    base = {k: v for k, v in v2.attrs.items() if k not in ("units", "long_name", "fixed")}
    names = [("gamma", "1/time", "Langevin friction gamma"),
             ("v2_0", "length^2/time^2", "v^2(0)"),
             ("v2_inf", "length^2/time^2", "v^2(infinity)")]
    out = xr.Dataset(attrs=dict(base, fixed=", ".join(fixed_names)))
    for i, (nm, u, ln) in enumerate(names):
        val = res.isel(param=i, drop=True)
        err = res.isel(param=i + 3, drop=True)
        extra: dict[str, Any] = {"fixed": 1} if nm in fixed_names else {}  # extra attrs
        out[nm] = C.label(val, None, u, ln + (" (fixed)" if extra else ""), **base, **extra)
        out[nm + "_err"] = C.label(err, None, u, "standard error of " + ln, **base, **extra)
    out["D"] = C.label(out["v2_inf"] / (2.0 * out["gamma"]), None, "length^2/time",
                       "Langevin D = v2_inf / (2 gamma)", **base)
    return out


def langevin_msd_rms(msd: xr.DataArray | xr.Dataset, gamma, v2_0=None, v2_inf=None,
                     t_max: float | None = None, t_min: float | None = None,
                     species: str | None = None, all_data: bool = False) -> xr.DataArray:
    """Relative rms deviation of a measured MSD from eq. lang5, dims (...):

        rms = sqrt( mean_k [ (MSD(t_k) - M(t_k)) / MSD(t_k) ]^2 ),  M = theory.langevin_msd

    over the lags t_min < t_k <= t_max (defaults: every lag > 0) where the MSD is finite and > 0;
    dimensionless (0.05 = a 5 % typical deviation). ``msd``: a (..., lag) MSD or a trajectory
    dataset (its :func:`granxr.analyses.msd` with ``species`` / ``all_data``). ``gamma``,
    ``v2_0``, ``v2_inf``: floats or DataArrays broadcasting against the leading dims, or
    ``gamma`` the Dataset of :func:`langevin_fit` (its gamma, v2_0, v2_inf, unless given).
    Lazy on dask (plain xarray arithmetic and a mean over ``lag``).
    """
    if isinstance(msd, xr.Dataset):
        from granxr.analyses.msd import msd as msd_of

        msd = msd_of(msd, species=species, all_data=all_data)
    if isinstance(gamma, xr.Dataset):
        fit = gamma
        gamma = fit["gamma"]
        v2_0 = fit["v2_0"] if v2_0 is None else v2_0
        v2_inf = fit["v2_inf"] if v2_inf is None else v2_inf
    if v2_0 is None or v2_inf is None:
        raise ValueError("give v2_0 and v2_inf (or a langevin_fit Dataset as gamma)")
    lag = msd["lag"]
    model = theory.langevin_msd(lag, gamma, v2_0, v2_inf)
    sel = (lag > (0.0 if t_min is None else float(t_min))) & (msd > 0)
    if t_max is not None:
        sel = sel & (lag <= float(t_max))
    m = msd.where(sel)
    rel = (m - model) / m
    rms = np.sqrt((rel ** 2).mean("lag", skipna=True))
    base = {k: v for k, v in msd.attrs.items() if k not in ("units", "long_name")}
    lo = 0.0 if t_min is None else float(t_min)
    win = f"{lo:g} < t <= " + ("the longest lag" if t_max is None else f"{float(t_max):g}")
    return C.label(rms, None, "1", "relative rms deviation of the MSD from eq. lang5", name="msd_rms",
                   definition="sqrt(mean_t [(MSD - M_lang5) / MSD]^2) over " + win, **base)


def _loglog_fit(y, x):
    y = np.asarray(y, dtype=np.float64)
    x = np.broadcast_to(np.asarray(x, dtype=np.float64), y.shape)
    ok = np.isfinite(y) & (y > 0) & (x > 0)
    n = ok.sum(-1)
    lx = np.where(ok, np.log(np.where(ok, x, 1.0)), 0.0)
    ly = np.where(ok, np.log(np.where(ok, y, 1.0)), 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mx, my = lx.sum(-1) / n, ly.sum(-1) / n
        dx = np.where(ok, lx - mx[..., None], 0.0)
        dy = np.where(ok, ly - my[..., None], 0.0)
        sxx = (dx * dx).sum(-1)
        b = (dx * dy).sum(-1) / sxx
        a = my - b * mx
        res = np.where(ok, dy - b[..., None] * dx, 0.0)
        se_b = np.sqrt((res * res).sum(-1) / (n - 2) / sxx)
        se_a = se_b * np.sqrt((np.where(ok, lx * lx, 0.0)).sum(-1) / n)
    out = np.stack([b, se_b, np.exp(a), np.exp(a) * se_a], axis=-1)
    return np.where((n >= 3)[..., None], out, np.nan)


def power_law(y: xr.DataArray, dim: str) -> xr.Dataset:
    """Fit y = A x^b along the coordinate ``dim`` (log-log least squares), e.g. the paper's
    v^2(inf) ~ (eta0^2)^(2/3) and v^2(inf) ~ tau_c (eq. stat2) across a sweep.
    Returns ``exponent``, ``exponent_err``, ``prefactor``, ``prefactor_err`` over the other dims."""
    if C.is_dask(y):
        y = y.chunk({dim: -1})
    res = xr.apply_ufunc(_loglog_fit, y, y[dim].astype(np.float64), input_core_dims=[[dim], [dim]],
                         output_core_dims=[["param"]], dask="parallelized", output_dtypes=[np.float64],
                         dask_gufunc_kwargs={"output_sizes": {"param": 4}})
    base = {k: v for k, v in y.attrs.items() if k not in ("units", "dimensionality", "long_name")}
    out = xr.Dataset(attrs=base)
    for i, (nm, u, ln) in enumerate([("exponent", "1", f"power-law exponent vs {dim}"),
                                     ("exponent_err", "1", "standard error of the exponent"),
                                     ("prefactor", y.attrs.get("dimensionality", "1"), "power-law prefactor"),
                                     ("prefactor_err", y.attrs.get("dimensionality", "1"), "standard error of the prefactor")]):
        out[nm] = C.label(res.isel(param=i, drop=True), None, u, ln, **base)
    return out
