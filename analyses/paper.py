"""The paper's study as one job: simulate, analyse, compare with theory, draw the figures.

:func:`paper_scenes` builds the scenes of Henrique, Batrouni & Bideau at two scales
(``"quick"``: minutes on two cores, the README's main job; ``"full"``: the paper's sizes);
:func:`run_paper` runs the missing ones on ``dask.distributed`` (:func:`granxr.sweep.run_sweep`),
then analyses them lazily from the catalog and returns a JSON-able summary; figures (PNG through
hvplot's matplotlib backend) go to ``out``.

Parts (paper section → figure):

``boundaries`` (II.A, II.B → Figs. perio, R2_wall)
    elastic disks R = 0.5, φ = 0.30, boxes L: periodic stationary runs give D(L), τ_r(L) and
    ∫C(t)dt growing with L; escape runs between walls give an MSD independent of L.
``rotation`` (II.A → Figs. D1D2, lz-t)
    inertia eigenvalues λ_n ≤ λ_p and D1, D2 of a periodic box; L_z(t) for a small and a large box.
``langevin`` (III → Fig. lange)
    a tracer R_s = 3R_b released from rest: v²(t) fitted with eq. (lang4) → γ, then the MSD
    against eq. (lang5); γ also from the paper's eq. (gamma) and from kinetic theory.
``radii`` (III → Fig. D-el)
    D of tracers of several R_s (escape protocol) against v²(∞)/(2γ) with the paper's γ.
``heating`` (IV → Fig. v2-more)
    rough inelastic acetate disks (e_n = 0.87 and 0.4, e_s = 0.4, μ = 0.25) under random kicks:
    v²(∞) ∝ (η0²)^b, the paper finds b = 2/3; and the energy balance v²(∞) = η0² τ_c / P
    (eq. stat2), P the relative energy loss per collision (the paper: P ≈ 0.145 for acetate).
``heated_radii`` (IV.B → Fig. res-ine)
    tracers of several R_s in the heated acetate gas, η0² chosen (from the ``heating`` runs) so
    that v_b² = 25 as in the elastic part: v_s²(∞) against R_s, D (escape protocol) against
    v²(∞)/(2γ), τ_r. Run as a second stage, once the ``heating`` runs exist.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from granxr.analyses import theory as th

SCALES: dict[str, dict[str, Any]] = {
    "tiny": dict(boxes=[10.0, 14.0], duration=6.0, trajectories=8, langevin_box=14.0, heated_trajectories=6,
                 langevin_trajectories=8, radii=[0.5, 1.5], radii_box=14.0, eta0_sq=[25.0, 100.0],
                 heated_box=10.0, heated_duration=2.0),
    "quick": dict(boxes=[16.0, 24.0, 32.0], duration=30.0, trajectories=60, langevin_box=24.0, heated_trajectories=60,
                  langevin_trajectories=120, radii=[0.25, 0.5, 1.0, 1.5], radii_box=24.0,
                  eta0_sq=[12.5, 50.0, 200.0], heated_box=16.0, heated_duration=10.0),
    "full": dict(boxes=[20.0, 30.0, 40.0, 50.0, 60.0], duration=100.0, trajectories=500, langevin_box=40.0,
                 heated_trajectories=200,
                 langevin_trajectories=500, radii=[0.25, 0.5, 1.0, 1.5, 2.0, 3.0], radii_box=40.0,
                 eta0_sq=[6.25, 12.5, 25.0, 50.0, 100.0, 200.0], heated_box=30.0, heated_duration=50.0),
}

R_B = 0.5
PHI = 0.30
V2_B = 25.0


def _scene(name: str, box: float, boundary: str, seed: int, duration: float, **sections) -> Any:
    from granxr.scene import Scene

    d: dict[str, Any] = {"name": name, "seed": seed,
                         "system": {"box": box, "packing_fraction": PHI, "radius": R_B, "mass": "sphere"},
                         "initial": {"v2": V2_B}, "boundary": {"kind": boundary},
                         "run": {"equilibrate": 10.0, "duration": duration, "sample_every": 0.05}}
    for k, v in sections.items():
        d[k] = {**d.get(k, {}), **v} if isinstance(v, dict) else v
    return Scene.model_validate(d)


def _escape(name, box, seed, trajectories, tracer, duration=80.0, **sections):
    return _scene(name, box, "reflecting", seed, duration, tracer=tracer,
                  protocol={"kind": "escape", "trajectories": trajectories, "decorrelate": 2.0}, **sections)


ACETATE = {"normal_restitution": 0.87, "tangential_restitution": 0.4, "friction": 0.25,
           "contact_duration": 1e-4}


def paper_scenes(scale: str = "quick", heated_eta0_sq: float | None = None) -> dict[str, list]:
    """Scenes of each part of the study (see module docstring); ``heated_radii`` only when the
    kick strength ``heated_eta0_sq`` of the heated tracer part is given (second stage)."""
    if scale not in SCALES:
        raise ValueError(f"scale must be one of {', '.join(SCALES)}, got {scale!r}")
    p = SCALES[scale]
    acetate = ACETATE
    out = {
        "periodic": [_scene(f"periodic-L{L:g}", L, "periodic", 100 + i, p["duration"])
                     for i, L in enumerate(p["boxes"])],
        "escape": [_escape(f"escape-L{L:g}", L, 200 + i, p["trajectories"], {"radius": R_B})
                   for i, L in enumerate(p["boxes"])],
        "langevin": [_escape("langevin-Rs1.5", p["langevin_box"], 300, p["langevin_trajectories"],
                             {"radius": 3 * R_B, "v2": 0.0}, duration=60.0)],
        "radii": [_escape(f"escape-Rs{r:g}", p["radii_box"], 400 + i, p["trajectories"], {"radius": r})
                  for i, r in enumerate(p["radii"])],
        "heating": [_scene(f"heated-en{en:g}-eta{eta:g}", p["heated_box"], "reflecting", 500 + 10 * j + i,
                           p["heated_duration"], collisions={**acetate, "normal_restitution": en},
                           heating={"eta0_sq": eta, "interval": 0.01},
                           run={"equilibrate": 10.0, "duration": p["heated_duration"], "sample_every": 0.1})
                    for j, en in enumerate((0.87, 0.4)) for i, eta in enumerate(p["eta0_sq"])],
    }
    if heated_eta0_sq is not None:
        out["heated_radii"] = [
            _escape(f"heated-escape-Rs{r:g}", p["radii_box"], 600 + i, p["heated_trajectories"],
                    {"radius": r}, collisions=dict(acetate),
                    heating={"eta0_sq": float(heated_eta0_sq), "interval": 0.01})
            for i, r in enumerate(p["radii"])]
    return out


def heated_eta0_sq(summary: dict[str, Any], v2_b: float = V2_B, e_n: float = 0.87) -> float:
    """η0² giving v_b²(∞) = ``v2_b`` in the heated acetate gas, from the power law fitted to the
    ``heating`` runs (4 significant digits: it becomes part of the scenes)."""
    f = summary["heating"]["power_law"][str(e_n)]
    return float(f"{(v2_b / f['prefactor']) ** (1 / f['exponent']):.4g}")


def _f(x) -> float:
    return float(np.asarray(x.compute() if hasattr(x, "compute") else x))


def _tracer_theory(r_s: float, v2_s: float, v2_b: float = V2_B) -> dict[str, float]:
    m_s, m_b = 4 / 3 * math.pi * r_s**3, 4 / 3 * math.pi * R_B**3
    n = th.number_density(PHI, R_B)
    chi = float(th.chi_tracer(PHI, r_s, R_B))
    g_p = float(th.gamma_paper(chi, r_s, R_B, n, v2_s, v2_b, m_s, m_b))
    g_f = float(th.gamma_paper(chi, r_s, R_B, n, v2_s, v2_b, m_s, m_b, weighting="flux"))
    g_e = float(th.gamma_enskog(chi, r_s, R_B, n, v2_s, v2_b, m_s, m_b))
    return {"omega_c": float(th.collision_rate_tracer(chi, r_s, R_B, n, v2_s, v2_b)),
            "gamma_paper": g_p, "gamma_flux": g_f, "gamma_enskog": g_e,
            "D_paper": float(th.langevin_diffusion(g_p, v2_s)), "D_flux": float(th.langevin_diffusion(g_f, v2_s)),
            "D_enskog": float(th.langevin_diffusion(g_e, v2_s))}


def analyse_heating(cat, scenes: dict[str, list]) -> dict[str, Any]:
    """The ``heating`` part: v²(∞)(η0²) power laws, τ_c and the energy-loss factor P per run."""
    from granxr import analyses as an

    rows = []
    for s in scenes["heating"]:
        ds = cat.open(s.key)
        v = ds.velocity.where(ds.species == "b")
        v2_inf = _f((v**2).sum("spatial").mean())
        tau_c = _f(an.collision_frequency(ds)["tau_c"])
        rows.append({"normal_restitution": s.collisions.normal_restitution, "eta0_sq": s.heating.eta0_sq,
                     "v2_inf": v2_inf, "tau_c": tau_c,
                     # energy balance (eq. stat2): P omega_c m v^2 = m eta0^2
                     "P": s.heating.eta0_sq * tau_c / v2_inf})
    fits = {}
    for en in sorted({r["normal_restitution"] for r in rows}):
        pts = [(r["eta0_sq"], r["v2_inf"]) for r in rows if r["normal_restitution"] == en]
        x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
        b, a = np.polyfit(x, y, 1)
        fits[str(en)] = {"exponent": float(b), "prefactor": float(math.exp(a))}
    P = {str(en): float(np.mean([r["P"] for r in rows if r["normal_restitution"] == en])) for en in
         sorted({r["normal_restitution"] for r in rows})}
    return {"heating": {"runs": rows, "power_law": fits, "paper_exponent": 2 / 3, "P": P, "paper_P_acetate": 0.145}}


def analyse(cat, scenes: dict[str, list], heating: dict[str, Any] | None = None) -> dict[str, Any]:
    """Analyse the runs of :func:`paper_scenes` in catalog ``cat``; returns the summary dict and
    keeps the curves needed by the figures under the private key ``_curves`` (``heating``: the
    result of :func:`analyse_heating` when the caller already has it)."""
    from granxr import analyses as an

    out: dict[str, Any] = {"_curves": {}}
    curves = out["_curves"]
    m_b = 4 / 3 * math.pi * R_B**3
    n = th.number_density(PHI, R_B)
    chi = float(th.chi_henderson(PHI))
    T = m_b * V2_B / 2
    out["theory"] = {"enskog_rate": float(th.enskog_rate(n, 2 * R_B, chi, T, m_b)),
                     "enskog_D": float(th.enskog_diffusion(n, 2 * R_B, chi, T, m_b)),
                     "henderson_Z": float(th.z_henderson(PHI))}

    # one common fit window for every box and both boundaries: from 1 time unit (past the
    # ballistic regime) to the smallest exit time of all escape runs (capped at 2): the default
    # windows grow with L, and the 2D long-time tail makes the local slope grow with the lag
    exits = [_f(cat.open(s.key).exit_time.min()) for s in scenes["escape"]]
    common = (1.0, max(1.2, min([2.0] + [e for e in exits if math.isfinite(e)])))
    out["common_window"] = list(common)

    rows = []
    for s in scenes["periodic"]:
        ds = cat.open(s.key)
        d = an.diffusion(ds).compute()
        dc = an.diffusion(ds, t_min=common[0], t_max=common[1]).compute()
        rt = an.relaxation_time(ds).compute()
        c = an.vacf(ds)
        rows.append({"box": s.system.box, "N": s.n_total, "D": _f(d["D"]), "D_err": _f(d["D_err"]),
                     "D_common": _f(dc["D"]), "D_common_err": _f(dc["D_err"]),
                     "tau_r": _f(rt["tau_r"]), "collisions_per_particle_in_tau_r": _f(rt["collisions"]),
                     "vacf_integral_end": _f(an.vacf_integral(c).isel(lag=-1)),
                     "Z": float(ds.attrs.get("Z", math.nan)),
                     "collision_rate": _f(an.collision_frequency(ds)["frequency"])})
        curves[f"msd_periodic_L{s.system.box:g}"] = an.msd(ds).compute()
        curves[f"vacfint_periodic_L{s.system.box:g}"] = an.vacf_integral(c).compute()
    out["periodic"] = rows

    rows = []
    for s in scenes["escape"]:
        ds = cat.open(s.key)
        d = an.diffusion(ds).compute()
        dc = an.diffusion(ds, t_min=common[0], t_max=common[1]).compute()
        rows.append({"box": s.system.box, "D": _f(d["D"]), "D_err": _f(d["D_err"]),
                     "D_common": _f(dc["D"]), "D_common_err": _f(dc["D_err"]),
                     "t_max": _f(d["t_max"]), "min_exit_time": _f(ds.exit_time.min())})
        curves[f"msd_escape_L{s.system.box:g}"] = an.msd(ds).compute()
    out["escape"] = rows

    rot = {}
    for s in scenes["periodic"]:
        ds = cat.open(s.key)
        if s.system.box in (min(x.system.box for x in scenes["periodic"]), max(x.system.box for x in scenes["periodic"])):
            lz = an.angular_momentum(ds).compute()
            curves[f"lz_L{s.system.box:g}"] = lz
            rot[f"L{s.system.box:g}"] = {"Lz_std": _f(lz["L_z"].std()) if "L_z" in lz else math.nan}
    s = scenes["periodic"][len(scenes["periodic"]) // 2]
    ds = cat.open(s.key)
    dt = an.diffusion_tensor(ds, dt=1.0, unwrap=True).compute()
    curves["diffusion_tensor"] = dt
    inert = an.inertia(ds, unwrap=True).compute()
    rot["diffusion_tensor_box"] = s.system.box
    rot["D1_mean"] = _f(dt[list(dt.data_vars)[0]].mean()) if len(dt.data_vars) else math.nan
    rot["D2_mean"] = _f(dt[list(dt.data_vars)[1]].mean()) if len(dt.data_vars) > 1 else math.nan
    lam = [v for v in inert.data_vars]
    rot["inertia_vars"] = lam
    out["rotation"] = rot

    (s,) = scenes["langevin"]
    ds = cat.open(s.key)
    v2 = an.v2(ds).compute()
    fit = an.langevin_fit(ds).compute()  # errors from blocks of escape trajectories
    tt = _tracer_theory(s.tracer.radius, _f(fit["v2_inf"]))
    out["langevin"] = {"R_s": s.tracer.radius, "gamma_fit": _f(fit["gamma"]), "gamma_fit_err": _f(fit["gamma_err"]),
                       "v2_inf_fit": _f(fit["v2_inf"]), "v2_inf_equipartition": V2_B * m_b / (4 / 3 * math.pi * s.tracer.radius**3),
                       **tt}
    curves["langevin_v2"] = v2
    curves["langevin_fit"] = fit
    curves["langevin_msd"] = an.msd(ds).compute()
    # beyond eq. lang4: the same tracer released with equilibrium velocities (the radii scene of
    # this R_s and box) gives C(t) from the release; a Gaussian velocity process then predicts the
    # release from rest, v^2(t) = v2_eq (1 - C(t)^2), with no fitted parameter
    twin = [r for r in scenes["radii"] if r.tracer.radius == s.tracer.radius and r.system.box == s.system.box]
    if twin:
        dr = cat.open(twin[0].key)
        vr = dr["tracer_velocity"].where(dr["time"] < dr["exit_time"].min("trajectory", skipna=True))
        v0 = vr.isel(time=0)
        c = ((vr * v0).sum("spatial", skipna=False).mean("trajectory", skipna=True)
             / (v0**2).sum("spatial").mean("trajectory")).compute()
        v2_eq = out["langevin"]["v2_inf_equipartition"]
        pred = th.v2_from_vacf(c, v2_eq)
        lang = th.langevin_v2(v2["time"], fit["gamma"], fit["v2_0"], fit["v2_inf"])
        both = v2.notnull() & pred.notnull()
        sp2 = (ds["tracer_velocity"] ** 2).sum("spatial", skipna=False)
        se = sp2.std("trajectory", skipna=True) / np.sqrt(sp2.notnull().sum("trajectory"))

        def rms(x):
            return _f(np.sqrt((x**2).where(both).mean())) / v2_eq

        out["langevin"]["vacf_prediction_rms_dev"] = rms(v2 - pred)
        out["langevin"]["lang4_fit_rms_dev"] = rms(v2 - lang)
        out["langevin"]["v2_standard_error_rms"] = rms(se)
        out["langevin"]["vacf_prediction_t_max"] = _f(v2["time"].where(both).max())
        curves["langevin_v2_from_vacf"] = pred.rename("v2")

    rows = []
    for s in scenes["radii"]:
        ds = cat.open(s.key)
        d = an.diffusion(ds).compute()
        v2s = _f(an.v2(ds).mean("time"))
        rows.append({"R_s": s.tracer.radius, "D": _f(d["D"]), "D_err": _f(d["D_err"]), "v2_s": v2s,
                     **_tracer_theory(s.tracer.radius, v2s)})
    out["radii"] = rows

    out.update(heating if heating is not None else analyse_heating(cat, scenes))

    rows = []
    for s in scenes.get("heated_radii", []):
        ds = cat.open(s.key)
        d = an.diffusion(ds).compute()
        v2s = _f(an.v2(ds).mean("time"))
        v2b = 0.5 * (float(ds.attrs["bath_v2_first"]) + float(ds.attrs["bath_v2_last"]))
        rt = an.relaxation_time(ds).compute()
        rows.append({"R_s": s.tracer.radius, "eta0_sq": s.heating.eta0_sq, "v2_s": v2s, "v2_b": v2b,
                     "D": _f(d["D"]), "D_err": _f(d["D_err"]), "tau_r": _f(rt["tau_r"]),
                     **_tracer_theory(s.tracer.radius, v2s, v2b)})
    if rows:
        out["heated_radii"] = rows
    return out


def figures(summary: dict[str, Any], out: Path) -> list[Path]:
    """PNG figures of the study (matplotlib backend of hvplot)."""
    import holoviews as hv
    import xarray as xr
    from granxr.analyses import plot

    curves = summary["_curves"]
    out.mkdir(parents=True, exist_ok=True)
    made = []

    def stack(prefix: str, dim: str) -> xr.DataArray:
        keys = sorted((k for k in curves if k.startswith(prefix)), key=lambda k: float(k.rsplit("L", 1)[1]))
        return xr.concat([curves[k] for k in keys], dim).assign_coords({dim: [float(k.rsplit("L", 1)[1]) for k in keys]})

    for name, obj in [
        ("fig_perio_msd.png", plot.msd(stack("msd_periodic_", "box"))),
        ("fig_perio_vacf_integral.png", plot.vacf_integral(stack("vacfint_periodic_", "box"))),
        ("fig_R2_wall.png", plot.msd(stack("msd_escape_", "box"))),
        ("fig_D1D2.png", plot.diffusion_tensor(curves["diffusion_tensor"])),
        ("fig_lange_v2.png", plot.v2(curves["langevin_v2"], curves.get("langevin_fit"))
         * (plot.v2(curves["langevin_v2_from_vacf"].rename("v2_eq (1 - C^2)"))
            if "langevin_v2_from_vacf" in curves else hv.Overlay([]))),
        ("fig_lange_msd.png", plot.msd(curves["langevin_msd"])),
    ]:
        made.append(Path(plot.save(obj, str(out / name))))
    for k in sorted(k for k in curves if k.startswith("lz_L")):
        made.append(Path(plot.save(plot.angular_momentum(curves[k]), str(out / f"fig_{k}.png"))))
    radii = summary["radii"]
    d = hv.Scatter([(r["R_s"], r["D"]) for r in radii], "R_s", "D", label="simulation")
    lines = [hv.Curve([(r["R_s"], r[k]) for r in radii], "R_s", "D", label=lab)
             for k, lab in (("D_paper", "v2/2γ, paper eq."), ("D_flux", "v2/2γ, flux-weighted"),
                            ("D_enskog", "v2/2γ_E, kinetic theory"))]
    made.append(Path(plot.save(hv.Overlay([d, *lines]).opts(title="D vs R_s"), str(out / "fig_D_el.png"))))
    runs = summary["heating"]["runs"]
    curves_h = [hv.Scatter([(r["eta0_sq"], r["v2_inf"]) for r in runs if r["normal_restitution"] == en],
                           "eta0_sq", "v2_inf", label=f"e_n={en:g}")
                for en in sorted({r["normal_restitution"] for r in runs})]
    made.append(Path(plot.save(hv.Overlay(curves_h).opts(logx=True, logy=True), str(out / "fig_v2_eta.png"))))
    # Fig. nu-theta (theory): nu(theta) for R_s = 0.25 among R_b = 0.5 disks with v_b^2 = 25,
    # the tracer at equipartition (v_s > v_b: no collision beyond pi - theta_c)
    r_s = 0.25
    m_s, m_b = (r_s / R_B) ** 3, 1.0
    v_s, v_b = th.mean_speed(V2_B * m_b / m_s), th.mean_speed(V2_B)
    theta = np.linspace(0.0, math.pi, 721)
    nu = th.nu_theta(theta, float(v_s), float(v_b), m_s, m_b)
    ok = np.isfinite(nu)
    made.append(Path(plot.save(hv.Curve((theta[ok], nu[ok]), "theta", "nu").opts(
        title=f"nu(theta), R_s = {r_s:g}, R_b = {R_B:g}, v_b^2 = {V2_B:g}"), str(out / "fig_nu_theta.png"))))
    hr = summary.get("heated_radii")
    if hr:
        v2s = hv.Curve([(r["R_s"], r["v2_s"]) for r in hr], "R_s", "v2_s", label="v_s^2(inf)") \
            * hv.Scatter([(r["R_s"], r["v2_s"]) for r in hr], "R_s", "v2_s")
        made.append(Path(plot.save(v2s.opts(title="heated gas: v_s^2 vs R_s"), str(out / "fig_res_ine_v2.png"))))
        d = hv.Scatter([(r["R_s"], r["D"]) for r in hr], "R_s", "D", label="simulation")
        lines = [hv.Curve([(r["R_s"], r[k]) for r in hr], "R_s", "D", label=lab)
                 for k, lab in (("D_paper", "v2/2γ, paper eq."), ("D_flux", "v2/2γ, flux-weighted"))]
        made.append(Path(plot.save(hv.Overlay([d, *lines]).opts(title="heated gas: D vs R_s"),
                                   str(out / "fig_res_ine_D.png"))))
    return made


def report(summary: dict[str, Any]) -> str:
    """The summary as a few plain-text tables."""
    t = summary["theory"]
    lines = [f"Enskog: collision rate {t['enskog_rate']:.3f}/particle/time, D_E = {t['enskog_D']:.3f}; "
             f"Henderson Z = {t['henderson_Z']:.4f}",
             "", "periodic boundaries (elastic, R = 0.5, phi = 0.30): D grows with L",
             f"(D: default window; D_c: common window t = {summary['common_window'][0]:g}-"
             f"{summary['common_window'][1]:.3g} for every box and both boundaries)",
             f"{'L':>6} {'N':>6} {'D':>8} {'±':>6} {'D_c':>7} {'±':>6} {'tau_r':>7} {'coll/tau_r':>10} "
             f"{'Z':>7} {'rate':>7}"]
    for r in summary["periodic"]:
        lines.append(f"{r['box']:6g} {r['N']:6d} {r['D']:8.3f} {r['D_err']:6.3f} {r['D_common']:7.3f} "
                     f"{r['D_common_err']:6.3f} {r['tau_r']:7.2f} "
                     f"{r['collisions_per_particle_in_tau_r']:10.1f} {r['Z']:7.4f} {r['collision_rate']:7.3f}")
    lines += ["", "reflecting walls, escape from the centre: D independent of L",
              f"{'L':>6} {'D':>8} {'±':>6} {'D_c':>7} {'±':>6} {'min t_w':>8}"]
    for r in summary["escape"]:
        lines.append(f"{r['box']:6g} {r['D']:8.3f} {r['D_err']:6.3f} {r['D_common']:7.3f} "
                     f"{r['D_common_err']:6.3f} {r['min_exit_time']:8.2f}")
    lg = summary["langevin"]
    lines += ["", f"Langevin, tracer R_s = {lg['R_s']:g} from rest: gamma_fit = {lg['gamma_fit']:.4f} ± "
              f"{lg['gamma_fit_err']:.4f}, v2(inf) = {lg['v2_inf_fit']:.3f} (equipartition {lg['v2_inf_equipartition']:.3f}); "
              f"gamma paper eq. = {lg['gamma_paper']:.4f}, flux-weighted = {lg['gamma_flux']:.4f}, "
              f"kinetic theory = {lg['gamma_enskog']:.4f}"]
    if "vacf_prediction_rms_dev" in lg:
        lines.append(f"  v2(t) from rest, t <= {lg['vacf_prediction_t_max']:.1f}, rms deviation / v2_eq: "
                     f"from v2_eq (1 - C(t)^2) with C of equilibrium releases (no fit) "
                     f"{lg['vacf_prediction_rms_dev']:.3f}; eq. lang4 fitted {lg['lang4_fit_rms_dev']:.3f}; "
                     f"statistical error of v2(t) {lg['v2_standard_error_rms']:.3f}")
    lines += [
              "", "tracer radius: D (simulation) vs v2/(2 gamma)",
              f"{'R_s':>6} {'D':>8} {'±':>6} {'D_paper':>8} {'D_flux':>8} {'D_enskog':>9}"]
    for r in summary["radii"]:
        lines.append(f"{r['R_s']:6g} {r['D']:8.3f} {r['D_err']:6.3f} {r['D_paper']:8.3f} {r['D_flux']:8.3f} "
                     f"{r['D_enskog']:9.3f}")
    h = summary["heating"]
    lines += ["", "random heating: v2(inf) ~ (eta0^2)^b (paper: b = 2/3); energy balance "
              "v2(inf) = eta0^2 tau_c / P (paper: P = 0.145 for acetate, e_n = 0.87)"]
    for en, f in h["power_law"].items():
        Ps = [r["P"] for r in h["runs"] if str(r["normal_restitution"]) == en]
        lines.append(f"  e_n = {en}: b = {f['exponent']:.3f}; P = {np.mean(Ps):.3f} "
                     f"(range {min(Ps):.3f}-{max(Ps):.3f} over eta0^2)")
    if "heated_radii" in summary:
        hr = summary["heated_radii"]
        lines += ["", f"heated acetate gas, tracer radius (eta0^2 = {hr[0]['eta0_sq']:g} for v_b^2 = 25; "
                  f"paper Fig. res-ine): D vs v2_s/(2 gamma)",
                  f"{'R_s':>6} {'v2_s':>7} {'v2_b':>7} {'D':>8} {'±':>6} {'D_paper':>8} {'D_flux':>8} {'tau_r':>7}"]
        for r in hr:
            lines.append(f"{r['R_s']:6g} {r['v2_s']:7.3f} {r['v2_b']:7.2f} {r['D']:8.3f} {r['D_err']:6.3f} "
                         f"{r['D_paper']:8.3f} {r['D_flux']:8.3f} {r['tau_r']:7.3f}")
    return "\n".join(lines)


def run_paper(scale: str = "quick", catalog=None, out: str | Path | None = None, n_workers: int | None = None,
              draw: bool = True, progress: bool = False) -> dict[str, Any]:
    """Simulate what is missing, analyse, write ``summary.json`` (and figures) to ``out``."""
    from granxr.catalog import open_catalog
    from granxr.sweep import run_sweep

    cat = open_catalog(catalog)
    scenes = paper_scenes(scale)
    run_sweep([s for part in scenes.values() for s in part], catalog=cat, n_workers=n_workers, progress=progress)
    # second stage: the heated tracers need the kick strength that gives v_b^2 = 25
    heating = analyse_heating(cat, scenes)
    scenes = paper_scenes(scale, heated_eta0_sq(heating))
    run_sweep(scenes["heated_radii"], catalog=cat, n_workers=n_workers, progress=progress)
    summary = analyse(cat, scenes, heating)
    out = Path(out) if out is not None else Path(cat.root) / "paper" / scale
    out.mkdir(parents=True, exist_ok=True)
    if draw:
        summary["figures"] = [str(p) for p in figures(summary, out)]
    public = {k: v for k, v in summary.items() if not k.startswith("_")}
    (out / "summary.json").write_text(json.dumps(public, indent=2))
    summary["report"] = report(summary)
    (out / "summary.txt").write_text(summary["report"] + "\n")
    return summary
