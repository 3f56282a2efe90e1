"""The study's figures, one per figure of the paper (PNG and HTML), from :func:`granxr.study.paper.analyse`.

:func:`figures` takes the summary (with its private ``_curves``) and writes ``fig_<label>.png``
and ``fig_<label>.html`` for every figure of Henrique, Batrouni & Bideau that the study compares,
titled with the paper's figure label; points carry their standard errors over independent runs,
theory is drawn as lines. Beyond the paper, the finite-size law: ``fig_finite_size_D`` (D against
L on a log axis with the ln L law of the predicted slope, its error band, a line in L and
saturation; both boundaries on the walls' fixed window: the walled gases' bulk D and the
periodic D on the same window), ``fig_vacf_tail``
(t·C(t) of every box, the tail amplitude, the largest box's mode sum and its τ_L), ``fig_nu_k``
(ν(k) against Enskog) and ``fig_heated_S_perp`` (S⊥(k)/(T/m) of the heated periodic gas against
van Noije et al.'s 1 + η0²/(2νk²T/m), the elastic runs at 1). Importing this module imports
hvplot/holoviews (seconds).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from granxr.analyses import plot
from granxr import theory as th


def _stack(curves, prefix: str, dim: str = "box") -> xr.DataArray:
    keys = sorted((k for k in curves if k.startswith(prefix)), key=lambda k: float(k.rsplit("L", 1)[1]))
    items = [curves[k][0] if isinstance(curves[k], tuple) else curves[k] for k in keys]
    return xr.concat(items, dim, coords="minimal", compat="override", join="outer").assign_coords(
        {dim: [float(k.rsplit("L", 1)[1]) for k in keys]})


def _col(rows, k):
    return [r.get(k, math.nan) for r in rows]


def _pts(rows, x, y, label, err=None):
    return plot.points(_col(rows, x), _col(rows, y), _col(rows, err or y + "_err"), label=label)


def figures(summary: dict[str, Any], out: Path) -> list[Path]:
    """Write every figure of the study to ``out`` (PNG and HTML); returns the PNG paths."""
    c = summary["_curves"]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    made: list[Path] = []

    def save(obj, stem):
        paths = plot.save_both(obj, str(out / stem))
        made.extend(Path(p) for p in paths if p.endswith(".png"))

    per, esc = summary["periodic"], summary["escape"]
    msd = _stack(c, "msd_periodic_")
    save(plot.msd(msd, title="Fig. perio a: MSD, periodic boundaries (mean over runs)"), "fig_perio_msd")
    save(plot.msd_over_t(msd, title="Fig. perio a: MSD/4t, periodic boundaries (growing D)"), "fig_perio_msd_over_t")
    save(plot.vacf_integral(_stack(c, "vacfint_periodic_"), title="Fig. perio b: integral of C(t), periodic"),
         "fig_perio_vacf_integral")
    save(plot.overlay(_pts(per, "box", "D", "periodic, t = 1 .. L²/%g" % summary["windows"]["periodic_divisor"]),
                      _pts(per, "box", "D_common", "periodic, common window"),
                      _pts(esc, "box", "D_common", "reflecting (escape), common window"),
                      title="Fig. perio / R2_wall: D against L", xlabel="L", ylabel="D"), "fig_D_vs_L")
    save(plot.overlay(_pts(per, "box", "tau_r", "first zero of C"), _pts(per, "box", "tau_e", "C = 1/e"),
                      _pts(per, "box", "tau_int", "integral of C to its noise floor"),
                      plot.curve([min(_col(per, "box")), max(_col(per, "box"))], [20, 20], "paper: 20 at L = 60",
                                 dashed=True),
                      title="tau_r against L (periodic)", xlabel="L", ylabel="tau_r"), "fig_tau_r")
    save(plot.msd(_stack(c, "msd_escape_"), title="Fig. R2_wall: MSD, reflecting walls (escape protocol)"),
         "fig_R2_wall")
    save(plot.inertia(c["inertia"], title="Inertia tensor: lambda_n, lambda_p (largest periodic box)"),
         "fig_inertia")
    ine = summary["inertia"]
    save(plot.overlay(_pts(ine, "box", "anisotropy", "simulation"),
                      _pts(ine, "box", "anisotropy_ideal", "uncorrelated positions"),
                      title="Inertia anisotropy (lambda_p - lambda_n)/(lambda_p + lambda_n) against L",
                      xlabel="L", ylabel="anisotropy"), "fig_inertia_anisotropy")
    ang = c["inertia"]["angle"]
    save(plot.overlay(plot.curve(ang["time"].values, ang.values, "principal-axis angle (unwrapped)"),
                      title="Inertia tensor: principal-axis angle against t (largest periodic box)",
                      xlabel="t", ylabel="angle (rad)"), "fig_inertia_angle")
    save(plot.overlay(_pts(ine, "box", "persistence", "runs of one turning direction"),
                      _pts(ine, "box", "omega_corr_time", "angular-velocity correlation time"),
                      _pts(ine, "box", "tau_int", "tau_int of C(t)", err="tau_int_err"),
                      title="Principal axis: how long it keeps turning one way, against L",
                      xlabel="L", ylabel="time"), "fig_inertia_rotation")
    save(plot.diffusion_tensor(c["diffusion_tensor"], title="Fig. D1D2: D1, D2 against t (largest periodic box)"),
         "fig_D1D2")
    save(plot.overlay(_pts(summary["D1D2"], "box", "D1", "D1 (time mean)"),
                      _pts(summary["D1D2"], "box", "D2", "D2 (time mean)"),
                      title="Fig. D1D2: D1, D2 against L", xlabel="L", ylabel="D1, D2"), "fig_D1D2_L")
    save(plot.overlay(_pts(summary["D1D2"], "box", "ratio", "simulation"),
                      _pts(summary["D1D2"], "box", "ratio_ideal", "independent random walkers"),
                      title="Fig. D1D2: eigenvalue ratio of the run-averaged diffusion tensor",
                      xlabel="L", ylabel="D1/D2"), "fig_D1D2_ratio")
    lzk = sorted((k for k in c if k.startswith("lz_L")), key=lambda k: float(k[4:]))
    paper_pair = [k for k in lzk if float(k[4:]) in (20.0, 50.0)]  # the paper's Fig. lz-t sizes
    for k in (paper_pair if len(paper_pair) == 2 else (lzk[0], lzk[-1]) if lzk else ()):
        save(plot.angular_momentum(xr.Dataset({"L_z": c[k]}), title=f"Fig. lz-t: L_z(t), L = {k[4:]}"), f"fig_{k}")
    save(plot.overlay(_pts(summary["lz"], "box", "Lz_std", "std of L_z(t)"),
                      title="Fig. lz-t: L_z fluctuations against L", xlabel="L", ylabel="std L_z"), "fig_lz_std")
    lg = summary["langevin"]
    v2 = c["langevin_v2"]
    t = v2["time"].values
    save(plot.overlay(plot.points(t, v2.values, None, label="simulation"),
                      plot.curve(t, th.langevin_v2(t, lg["gamma_fit"], 0.0, lg["v2_inf_fit"]), "eq. lang4, 3 parameters"),
                      plot.curve(t, th.langevin_v2(t, lg["gamma_fit1"], 0.0, lg["v2_inf_equipartition"]),
                                 "eq. lang4, gamma only", dashed=True),
                      title=f"Fig. lange a: v²(t), R_s = {lg['R_s']:g} released from rest", xlabel="t", ylabel="v²"),
         "fig_lange_v2")
    m = c["langevin_msd"]
    m = m.where(m["lag"] > 0, drop=True)
    lag = m["lag"].values
    fit = c["langevin_fit"]
    save(plot.overlay(plot.points(lag, m.values, None, label="simulation"),
                      plot.curve(lag, th.langevin_msd(lag, float(fit["gamma"]), lg["release_v2"], float(fit["v2_inf"])),
                                 "eq. lang5, fitted gamma"),
                      plot.curve(lag, th.langevin_msd(lag, lg["gamma_fit1"], lg["release_v2"], lg["v2_inf_equipartition"]),
                                 "eq. lang5, one-parameter gamma", dashed=True),
                      plot.curve(lag, 4 * lg["D_lang"] * lag, "4 D t, D = v²/(2 gamma)", dashed=True),
                      title=f"Fig. lange b: MSD, R_s = {lg['R_s']:g}", xlabel="t", ylabel="MSD", logx=True, logy=True),
         "fig_lange_msd")
    # Fig. nu-theta (theory): R_s = 0.25 among R_b = 0.5 disks with v_b^2 = 25, tracer at equipartition
    r_s, r_b, v2b = 0.25, summary["R_b"], 25.0
    m_s, m_b = (r_s / r_b) ** 3, 1.0
    v_s, v_b = th.mean_speed(v2b * m_b / m_s), th.mean_speed(v2b)
    theta = np.linspace(0.0, math.pi, 721)
    nu = th.nu_theta(theta, float(v_s), float(v_b), m_s, m_b)
    ok = np.isfinite(nu)
    save(plot.overlay(plot.curve(theta[ok], nu[ok], "eqs. sol1/sol2"),
                      title=f"Fig. nu-theta: nu(theta), R_s = {r_s:g}, R_b = {r_b:g}, v_b² = {v2b:g}",
                      xlabel="theta", ylabel="nu"), "fig_nu_theta")
    rad = summary["radii"]
    x = _col(rad, "R_s")
    save(plot.overlay(_pts(rad, "R_s", "D", "simulation"), plot.curve(x, _col(rad, "D_paper"), "v²/2γ, paper's γ"),
                      plot.curve(x, _col(rad, "D_flux"), "v²/2γ, flux-weighted ν̃", dashed=True),
                      plot.curve(x, _col(rad, "D_enskog"), "v²/2γ_E, kinetic theory", dashed=True),
                      title="Fig. D-el: D against R_s (elastic)", xlabel="R_s", ylabel="D"), "fig_D_el")
    h = summary["heating"]
    items = []
    for en, f in h["power_law"].items():
        sub = [r for r in h["runs"] if str(r["normal_restitution"]) == en]
        items.append(_pts(sub, "eta0_sq", "v2", f"e_n = {en}"))
        e = np.array(_col(sub, "eta0_sq"))
        items.append(plot.curve(e, f["prefactor"] * e ** f["exponent"], f"fit: exponent {f['exponent']:.3f}", dashed=True))
    save(plot.overlay(*items, title="Fig. v2-more a: v²(∞) against η0² (paper: exponent 2/3)", xlabel="eta0^2",
                      ylabel="v²(∞)", logx=True, logy=True), "fig_v2_eta")
    hr = summary["heating_radii"]["runs"]
    save(plot.overlay(_pts(hr, "tau_c", "v2", "disks of radius R = " + ", ".join(f"{r['radius']:g}" for r in hr)),
                      title="Fig. v2-more b: v²(∞) against τ_c (paper: proportional)", xlabel="tau_c",
                      ylabel="v²(∞)", logx=True, logy=True), "fig_v2_tau_c")
    ip = summary["inelastic_periodic"]
    save(plot.overlay(_pts(ip, "box", "D_rel", "heated acetate gas, periodic"),
                      title="Inelastic periodic gas: D / D_Enskog(T) against L", xlabel="L", ylabel="D/D_E"),
         "fig_inelastic_periodic")
    _finite_size_figures(summary, c, save)
    eng = summary["engines"]
    save(plot.overlay(_pts(eng, "box", "D_ed", "event-driven"), _pts(eng, "box", "D_ts", "time-step"),
                      title="Both engines, same periodic scenes: D", xlabel="L", ylabel="D"), "fig_engines")
    save(plot.overlay(_pts(eng, "box", "tau_ed", "event-driven"), _pts(eng, "box", "tau_ts", "time-step"),
                      title="Both engines, same periodic scenes: tau_int", xlabel="L", ylabel="tau_int"),
         "fig_engines_tau")
    ht, hd = summary.get("heated_tracers"), summary.get("heated_radii")
    if ht:
        save(plot.overlay(_pts(ht, "R_s", "v2_s", "tracer v_s²(∞), stationary heated runs"),
                          _pts(ht, "R_s", "v2_b", "bath v_b²"),
                          title="Fig. res-ine a: heated v_s²(∞) against R_s", xlabel="R_s", ylabel="v²"),
             "fig_res_ine_v2")
    if hd:
        ok = [r for r in hd if r["diffusive"]]
        x = _col(hd, "R_s")
        save(plot.overlay(_pts(ok, "R_s", "D", "simulation (diffusive windows only)"),
                          plot.curve(x, _col(hd, "D_paper"), "v²/2γ, paper's γ"),
                          plot.curve(x, _col(hd, "D_enskog"), "v²/2γ_E, kinetic theory", dashed=True),
                          title="Fig. res-ine b: heated D against R_s", xlabel="R_s", ylabel="D"), "fig_res_ine_D")
        save(plot.overlay(_pts(hd, "R_s", "tau_e", "simulation: C = 1/e"),
                          plot.curve(x, [1 / r["gamma_paper"] for r in hd], "1/γ, paper's γ"),
                          title="Fig. res-ine b inset: τ_r against R_s (heated)", xlabel="R_s", ylabel="tau_r"),
             "fig_tau_r_inset")
    return made


def _claim_numbers(summary, cid: str) -> dict[str, Any]:
    return next((c.get("numbers") or {} for c in summary.get("claims", []) if c["id"] == cid), {})


def _vline(x, lo, hi, label, color):
    return plot.curve([x, x], [lo, hi], label, dashed=True, color=color)


def _finite_size_figures(summary: dict[str, Any], c: dict[str, Any], save) -> None:
    """The finite-size law (D against ln L with the no-free-parameter ln L band and the other
    laws), t·C(t) of each box with the tail's plateau and the box cut-off, ν(k) against k with
    Enskog, and S⊥(k)/(T/m) of the heated periodic gas against k (elastic runs for contrast)."""
    fs = summary.get("finite_size") or []
    if fs:
        nums = _claim_numbers(summary, "finite-size-lnL")
        walls = summary.get("walls") or []
        items = [_pts(fs, "box", "D", "periodic: D at W = L²/40 (online MSD)")]
        if walls:
            lo, hi = walls[0]["window"]
            items += [_pts(fs, "box", "D_window", f"periodic: D on t = {lo:g}-{hi:g}"),
                      _pts(walls, "box", "D", f"reflecting walls: bulk D on t = {lo:g}-{hi:g}")]
        models = nums.get("models") or {}
        if models:
            L = np.array(nums["box"], float)
            lnl = np.array(models["lnL"]["curve"], float)
            P = np.array(nums["prediction"], float)
            rel = (nums["slope_pred_err"] or 0.0) / nums["slope_pred"] if nums.get("slope_pred") else 0.0
            items += [plot.curve(L, lnl, f"ln L law, predicted slope {nums['slope_pred']:.3f} (offset fitted)"),
                      plot.curve(L, lnl + rel * P, "ln L law ± its prediction error", dashed=True),
                      plot.curve(L, lnl - rel * P, None, dashed=True)]
            grid = np.geomspace(L.min(), L.max(), 50)
            a, b = models["line"]["params"]
            items += [plot.curve(grid, a + b * grid, f"line in L (AIC {models['line']['aic'] - models['lnL']['aic']:+.1f} "
                                 "vs ln L)", dashed=True),
                      plot.curve(grid, np.full(grid.size, models["saturation"]["params"][0]),
                                 f"saturation (AIC {models['saturation']['aic'] - models['lnL']['aic']:+.1f} vs ln L)",
                                 dashed=True)]
        where = "periodic and walled" if walls else "periodic"
        save(plot.overlay(*items, title=f"Finite-size law: D against L, log axis ({where})", xlabel="L (log)",
                          ylabel="D", logx=True), "fig_finite_size_D")
        big = max(fs, key=lambda r: r["box"])
        t_end = 2 * big["tau_L"]  # beyond, t C(t) is noise growing as t
        items, shown = [], []
        for r in fs:
            key = f"tC_L{r['box']:g}"
            if key not in c:
                continue
            mean, se = c[key]
            keep = (mean["lag"].values >= 0.1) & (mean["lag"].values <= t_end)
            t, y = mean["lag"].values[keep], mean.values[keep]
            shown += list(y[np.isfinite(y)])
            if r is big:
                items.append(plot.points(t, y, se.values[keep], label=f"L = {r['box']:g} (largest), mean over runs"))
            else:
                items.append(plot.curve(t, y, f"L = {r['box']:g}"))
        if items:
            tail = big["tail"]
            amp = tail["amplitude_DW"]
            t = np.geomspace(0.1, t_end, 200)
            dkey = f"Dapp_L{big['box']:g}"
            if dkey in c:  # the mode sum with the disk's own spread, D -> MSD(t)/4t
                d = c[dkey]
                d = d.where((d["lag"] >= 0.1) & (d["lag"] <= t_end), drop=True)
                t, dapp = d["lag"].values, d.values
            else:
                dapp = np.full(t.size, big["D"])
            box = th.vacf_tail_box(t, big["box"], big["n"], dapp, big["nu"]) * t
            lo, hi = min(shown + [0.0]), max(shown + [1.5 * amp])
            items += [plot.curve(t, np.full(t.size, amp), f"1/(8π n (D_W + ν)) = {amp:.4f}"),
                      plot.curve(t, box, f"mode sum of the L = {big['box']:g} box, D = MSD(t)/4t", dashed=True),
                      _vline(tail["window"][0], lo, hi, "plateau window", "gray"),
                      _vline(tail["window"][1], lo, hi, None, "gray"),
                      _vline(big["tau_L"], lo, hi, f"τ_L = L²/(4π²(D + ν)) = {big['tau_L']:.3g}", "black")]
            save(plot.overlay(*items, title="VACF tail: t C(t) against t (online VACF, periodic)", xlabel="t (log)",
                              ylabel="t C(t)", logx=True), "fig_vacf_tail")
        items = [plot.points(r["k"], r["nu_k"], r["nu_k_err"], label=f"L = {r['box']:g}") for r in fs]
        ks = np.array([k for r in fs for k in r["k"]], float)
        grid = np.geomspace(ks.min(), ks.max(), 60)
        nu_E = float(np.mean([r["nu_enskog"] for r in fs]))
        ell = float(th.mean_free_path(th.number_density(summary["phi"], summary["R_b"]), 2 * summary["R_b"],
                                      th.chi_henderson(summary["phi"])))
        items += [plot.curve(grid, np.full(grid.size, nu_E), f"Enskog ν = {nu_E:.3g}"),
                  plot.curve(grid, nu_E / (1 + 4 / math.pi * (grid * ell) ** 2), "Enskog × BGK finite-k factor",
                             dashed=True)]
        save(plot.overlay(*items, title="Shear viscosity ν(k) from the kept transverse currents (elastic, periodic)",
                          xlabel="k", ylabel="ν(k)", logx=True), "fig_nu_k")
    ip = [r for r in summary.get("inelastic_periodic") or [] if r.get("S_rel")]
    if ip:
        items = [plot.points(r["k"], r["S_rel"], r["S_rel_err"], label=f"heated, L = {r['box']:g}") for r in ip]
        ks = np.array([k for r in ip for k in r["k"]] + [k for r in fs for k in r["k"]], float)
        grid = np.geomspace(ks.min(), ks.max(), 60)
        nu_h = float(np.nanmean([r["nu_k"][0] for r in ip]))
        tm = float(np.mean([r["T_over_m"] for r in ip]))
        eta = ip[0]["eta0_sq"]
        items.append(plot.curve(grid, 1 + th.heated_transverse_excess(eta, nu_h, grid) / tm,
                                f"1 + η0²/(2νk² T/m), ν = {nu_h:.3g} (heated runs)", dashed=True))
        if fs:
            items.append(plot.points([k for r in fs for k in r["k"]], [v for r in fs for v in r["S_rel"]],
                                     [v for r in fs for v in r["S_rel_err"]], label="elastic (finite-size runs)"))
        items.append(plot.curve(grid, np.ones(grid.size), "T/m (elastic gas)", dashed=True))
        save(plot.overlay(*items, title="Transverse velocity structure factor S⊥(k)/(T/m), heated periodic gas",
                          xlabel="k", ylabel="S⊥(k) / (T/m)", logx=True, logy=True), "fig_heated_S_perp")
