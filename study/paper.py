"""The paper's study as one job: simulate, analyse, decide every claim, draw the figures.

:func:`paper_scenes` builds the scenes of Henrique, Batrouni & Bideau at three scales
(``"tiny"``: seconds, the tests; ``"quick"``: ~2-3 minutes on two cores, the README's main job;
``"full"``: the paper's sizes); :func:`run_paper` runs the missing ones on ``dask.distributed``
(:func:`granxr.sweep.run_sweep`), analyses them from the catalog (:func:`analyse`), decides the
paper's claims (:func:`granxr.study.claims.claims`) and writes ``summary.json``,
``summary.txt`` and the figures (PNG and HTML) to ``out``.

Every measured number comes with the standard error over *independent runs* (seeds): blocks
of particles of one run share its collective (hydrodynamic) modes and give errors that are too
small. Parts (paper section -> figures / claims):

``periodic`` (II.A -> perio, perio-vacf, tau_r, inertia, lz, D1D2)
    elastic disks R = 0.5, phi = 0.30 in periodic boxes L, ``seeds`` runs each, recorded for
    4 L^2/``periodic_divisor`` (the box's hydrodynamic time grows as L^2); D fitted on
    t = 1 .. L^2/``periodic_divisor`` and, like the walls, on the common window.
``periodic_long`` (beyond the paper: how far the apparent D keeps growing)
    the same gases for ``long_factor`` L^2/``periodic_divisor`` (4x longer), stored in kilobytes
    (log-spaced frames without particles, the online MSD every ``long_every``): the apparent
    D(t) at 1, 2, 4 and 8 times the periodic fit window's end.
``escape`` (II.B -> R2_wall)
    the same gas between reflecting walls, tracer R_s = R_b released at the centre; D on the
    common window t = 1 .. min(2, smallest exit time of every escape run).
``langevin`` (III -> lange-v2, lange-msd)
    a tracer R_s = 3 R_b released from rest: eq. lang4 fitted with three parameters and with the
    paper's one (v^2(0) = 0, v^2(inf) at equipartition); eq. lang5 against the MSD.
``radii`` (III -> D_el, nu_theta, nu-three-collisions)
    escape runs of tracers of several R_s: D against v^2/(2 gamma); the tracer's C(t) gives the
    relaxation per collision that nu~ predicts.
``heating`` (IV.A -> v2_eta, energy-P)
    rough inelastic acetate disks (e_n = 0.87 and 0.4, e_s = 0.4, mu = 0.25, walls as inelastic)
    under random kicks at the tracer runs' box size: v^2(inf) ~ (eta0^2)^b and P = eta0^2 tau_c / v^2.
``heating_radii`` (IV.A -> v2-more-b)
    monodisperse heated acetate gases of several disk radii R (box L = ``heating_box_radii`` R,
    so N is the same), one eta0^2: v^2(inf) against tau_c.
``inelastic_periodic`` (II.A -> inelastic-periodic; beyond the paper -> heated-finite-size, heated_S_perp)
    heated acetate gases in periodic boxes: D / D_Enskog(T) against L; from their frames the
    transverse velocity structure factor S⊥(k)/(T/m) and ν(k) of the 3 smallest |k| shells
    (errors over seeds, one seed: its time blocks) against van Noije et al.'s 1 + η0²/(2νk²T/m).
``finite_size`` (beyond the paper: the finite-size law of diffusion -> finite-size-lnL, vacf-tail;
finite_size_D, vacf_tail, nu_k)
    elastic gases (R = 0.5, phi = 0.30) in periodic boxes ``fs_boxes`` (full: L = 20-240, N up to
    22,000), ``fs_seeds`` runs each, equilibrated for >= 1/(ν k_min²) (:func:`finite_equilibrate`)
    and run for 2W, W = L²/``periodic_divisor`` (at least ``fs_min_duration``), without particle
    frames: log frames of the collision count, the online MSD and VACF and the transverse
    currents of the ``fs_wavevectors`` smallest |k| shells at every correlator sample, δ =
    :func:`finite_every` (0.1-0.5): 0.1-1.5 MB a run (L = 240: 1.5 MB, 0.55 MB of it the currents). Per L: the apparent D at W, ν(2π/L), T, ρ,
    the predicted dD/dlnL = T/(4πρ(D + ν)); the ln L law with that slope against a line in L and
    saturation (:func:`granxr.study.claims.finite_size_models`); t·C(t) of the largest box
    against 1/(8πn(D + ν)).
``engines`` (II.A -> engines-agree)
    periodic elastic scenes run by both simulators.
``heated_tracers``, ``heated_radii`` (IV.B -> res-ine-v2, res-ine-D, tau_r-inset; second stage)
    at the eta0^2 that gives v_b^2 = 25 (calibrated on the ``heating`` runs at the same box):
    stationary heated runs with the tracer give v_s^2(inf); escape runs (the tracer keeps its own
    heated velocity at each release, the bath is never rescaled) give D and tau_r.
"""

from __future__ import annotations

import json
import math
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from granxr.study import claims as cl
from granxr import theory as th
from granxr.catalog.keys import run_key

_COMMON = dict(periodic_divisor=40.0, sample_every=0.1, escape_sample=0.05, decorrelate=2.0,
               long_factor=16.0, long_every=0.5, fs_wavevectors=3,
               walls_window=(1.0, 2.0), walls_every=0.1, walls_origin_every=1.0, walls_equilibrate=20.0,
               walls_margin=1.0)
SCALES: dict[str, dict[str, Any]] = {
    "tiny": dict(_COMMON, boxes=[10.0, 12.0, 14.0], seeds=2, min_duration=8.0,
                 escape_seeds=2, escape_trajectories=12, escape_duration=4.0,
                 langevin_box=12.0, langevin_seeds=2, langevin_trajectories=8, langevin_duration=6.0,
                 radii=[0.25, 0.5, 1.0], radii_box=12.0, radii_seeds=2, radii_trajectories=8, radii_duration=5.0,
                 eta0_sq=[25.0, 100.0], heating_seeds=2, heating_duration=2.0,
                 heating_R=[0.5, 1.0], heating_box_radii=24.0, heating_R_eta0_sq=50.0,
                 heated_seeds=2, heated_duration=6.0, heated_trajectories=6, heated_escape_duration=4.0,
                 inel_boxes=[10.0, 12.0, 14.0], inel_seeds=1,
                 engine_boxes=[10.0], engine_seeds=2, long_seeds=1,
                 collision_box=12.0, collision_seeds=2, collision_duration=10.0,
                 fs_boxes=[10.0, 14.0, 20.0], fs_seeds=2, fs_min_duration=20.0,
                 walls_boxes=[10.0, 14.0, 20.0], walls_seeds=2, walls_duration=20.0),
    "quick": dict(_COMMON, boxes=[16.0, 24.0, 32.0], seeds=3, min_duration=20.0,
                  escape_seeds=3, escape_trajectories=60, escape_duration=5.0,
                  langevin_box=24.0, langevin_seeds=3, langevin_trajectories=40, langevin_duration=20.0,
                  radii=[0.25, 0.5, 1.0, 1.5], radii_box=24.0, radii_seeds=3, radii_trajectories=30,
                  radii_duration=12.0,
                  eta0_sq=[12.5, 50.0, 200.0], heating_seeds=2, heating_duration=8.0,
                  heating_R=[0.25, 0.5, 1.0], heating_box_radii=40.0, heating_R_eta0_sq=50.0,
                  heated_seeds=3, heated_duration=40.0, heated_trajectories=25, heated_escape_duration=10.0,
                  inel_boxes=[16.0, 24.0, 32.0], inel_seeds=2,
                  engine_boxes=[16.0], engine_seeds=3, long_seeds=2,
                  collision_box=20.0, collision_seeds=3, collision_duration=40.0,
                  fs_boxes=[16.0, 24.0, 32.0, 48.0], fs_seeds=3, fs_min_duration=200.0,
                  walls_boxes=[16.0, 24.0, 32.0, 48.0], walls_seeds=3, walls_duration=150.0),
    "full": dict(_COMMON, boxes=[20.0, 30.0, 40.0, 50.0, 60.0], seeds=8, min_duration=40.0,
                 escape_seeds=8, escape_trajectories=250, escape_duration=6.0,
                 langevin_box=40.0, langevin_seeds=4, langevin_trajectories=125, langevin_duration=60.0,
                 radii=[0.25, 0.5, 1.0, 1.5, 2.0, 3.0], radii_box=40.0, radii_seeds=4,
                 radii_trajectories=125, radii_duration=40.0,
                 eta0_sq=[6.25, 12.5, 25.0, 50.0, 100.0, 200.0], heating_seeds=3, heating_duration=40.0,
                 heating_R=[0.25, 0.5, 1.0], heating_box_radii=64.0, heating_R_eta0_sq=50.0,
                 heated_seeds=4, heated_duration=200.0, heated_trajectories=125, heated_escape_duration=20.0,
                 inel_boxes=[20.0, 40.0, 60.0], inel_seeds=8,
                 engine_boxes=[20.0, 30.0], engine_seeds=4, long_seeds=4,
                 collision_box=20.0, collision_seeds=4, collision_duration=200.0,
                 fs_boxes=[20.0, 30.0, 40.0, 60.0, 120.0, 240.0], fs_seeds=8, fs_min_duration=400.0,
                 walls_boxes=[20.0, 30.0, 40.0, 60.0, 120.0], walls_seeds=8, walls_duration=2000.0),
}

R_B = 0.5
PHI = 0.30
V2_B = 25.0
ACETATE = {"normal_restitution": 0.87, "tangential_restitution": 0.4, "friction": 0.25,
           "contact_duration": 1e-4}
KICK_INTERVAL = 0.01
#: how the study's heated and escape runs are made (stated in the summary)
PROTOCOL_NOTES = (
    "heating: a Gaussian kick of variance eta0^2 dt per component every dt = 0.01 to every disk, the "
    "mean kick removed with equal weight per particle (every disk keeps the same acceleration noise, "
    "as in the paper); escape releases in heated gases keep the tracer's own heated velocity (turned "
    "by a random angle) and never rescale the bath; unheated releases draw the tracer at "
    "equipartition and rescale the bath to conserve the kinetic energy")
TIME_STEP = {"contact_time": 0.002, "steps_per_contact": 20}
#: tracer radii of the per-collision velocity change (the paper's nu~ case R_s = 0.25, and R_b)
COLLISION_RADII = (0.25, 0.5)


def _scene(name: str, box: float, boundary: str, seed: int, duration: float, sample_every: float,
           equilibrate: float = 10.0, radius: float = R_B, ledger: bool = False, run_extra=None,
           **sections) -> Any:
    from granxr.scene import Scene

    run: dict[str, Any] = {"equilibrate": equilibrate, "duration": duration, "sample_every": sample_every,
                           **(run_extra or {})}
    if ledger:
        run["energy_ledger"] = True
    d: dict[str, Any] = {"name": name, "seed": seed,
                         "system": {"box": box, "packing_fraction": PHI, "radius": radius, "mass": "sphere"},
                         "initial": {"v2": V2_B}, "boundary": {"kind": boundary}, "run": run}
    d.update(sections)
    return Scene.model_validate(d)


def _escape(p, name, box, seed, trajectories, tracer, duration, **sections):
    return _scene(name, box, "reflecting", seed, duration, p["escape_sample"], tracer=tracer,
                  protocol={"kind": "escape", "trajectories": trajectories, "decorrelate": p["decorrelate"]},
                  **sections)


def periodic_window(p: dict[str, Any], box: float) -> tuple[float, float]:
    """The periodic fit window t = 1 .. L^2 / periodic_divisor (scales with the hydrodynamic time)."""
    return 1.0, max(2.0, box**2 / p["periodic_divisor"])


def _periodic_duration(p, box):
    return max(p["min_duration"], 4 * periodic_window(p, box)[1])


def _heated(eta0_sq):
    return {"eta0_sq": float(eta0_sq), "interval": KICK_INTERVAL}


def finite_every(box: float) -> float:
    """δ of the ``finite_size`` runs' correlators (and their log frames' grid): 0.1 up to L = 40,
    0.2 up to L = 80, 0.5 beyond; at most 1/10 of the decay time 1/(νk²) of the third kept
    shell (|n|² = 4) from L = 40 on (ν ≈ 4.5), and 1/20 of the smallest shell's from L = 20 on."""
    return 0.1 if box <= 40 else (0.2 if box <= 80 else 0.5)


def finite_duration(p: dict[str, Any], box: float) -> float:
    """Length of a ``finite_size`` run: 2W (W = L²/periodic_divisor, the apparent D is read at W
    from MSD(W) and MSD(W/2)), at least ``fs_min_duration`` (the small boxes cost nothing)."""
    return max(p["fs_min_duration"], 2 * periodic_window(p, box)[1])


def walls_duration(p: dict[str, Any], box: float) -> float:
    """Length of a ``walls`` run: ``walls_duration``, times L/60 beyond L = 60 (the bulk D's
    error per trajectory grows with the box: its collective modes live longer)."""
    return p["walls_duration"] * max(1.0, box / 60.0)


def finite_equilibrate(box: float) -> float:
    """Equilibration of a ``finite_size`` run: at least one decay time 1/(νk²) ≈ L²/180 of the
    box's smallest shear mode (k = 2π/L, ν ≈ 4.5), at least 10. The initial state has zero
    angular momentum (a rigid rotation removed from the Maxwellian velocities), which depletes
    mostly those modes until they relax."""
    return max(10.0, float(round(box**2 / 180.0)))


def paper_scenes(scale: str = "quick", heated_eta0_sq: float | None = None) -> dict[str, list]:
    """Scenes of each part of the study (module docstring); the second-stage parts
    ``heated_tracers`` and ``heated_radii`` only when their kick strength is given."""
    if scale not in SCALES:
        raise ValueError(f"scale must be one of {', '.join(SCALES)}, got {scale!r}")
    p = SCALES[scale]
    seeds = range(p["seeds"])
    out: dict[str, list] = {
        "periodic": [_scene(f"periodic-L{L:g}", L, "periodic", 1000 * i + k, _periodic_duration(p, L),
                            p["sample_every"])
                     for i, L in enumerate(p["boxes"]) for k in seeds],
        # the same gases followed 4x longer than "periodic" (long_factor L^2/divisor), stored in
        # kilobytes: log-spaced frames without particles and the online MSD (δ = long_every)
        "periodic_long": [_scene(f"periodic-long-L{L:g}", L, "periodic", 110000 + 1000 * i + k,
                                 p["long_factor"] * periodic_window(p, L)[1], p["sample_every"],
                                 run_extra={"frames": "log", "record_particles": False},
                                 correlators={"every": p["long_every"]})
                          for i, L in enumerate(p["boxes"]) for k in range(p["long_seeds"])],
        "escape": [_escape(p, f"escape-L{L:g}", L, 20000 + 1000 * i + k, p["escape_trajectories"],
                           {"radius": R_B}, p["escape_duration"])
                   for i, L in enumerate(p["boxes"]) for k in range(p["escape_seeds"])],
        "langevin": [_escape(p, "langevin-Rs1.5", p["langevin_box"], 30000 + k, p["langevin_trajectories"],
                             {"radius": 3 * R_B, "v2": 0.0}, p["langevin_duration"])
                     for k in range(p["langevin_seeds"])],
        "radii": [_escape(p, f"escape-Rs{r:g}", p["radii_box"], 40000 + 1000 * i + k, p["radii_trajectories"],
                          {"radius": r}, p["radii_duration"])
                  for i, r in enumerate(p["radii"]) for k in range(p["radii_seeds"])],
        "heating": [_scene(f"heated-en{en:g}-eta{eta:g}", p["radii_box"], "reflecting",
                           50000 + 1000 * j + 100 * i + k, p["heating_duration"], 0.1, ledger=True,
                           collisions={**ACETATE, "normal_restitution": en}, heating=_heated(eta))
                    for j, en in enumerate((0.87, 0.4)) for i, eta in enumerate(p["eta0_sq"])
                    for k in range(p["heating_seeds"])],
        "heating_radii": [_scene(f"heated-R{r:g}", p["heating_box_radii"] * r, "reflecting", 60000 + 100 * i + k,
                                 p["heating_duration"], 0.1, radius=r, collisions=dict(ACETATE),
                                 heating=_heated(p["heating_R_eta0_sq"]))
                          for i, r in enumerate(p["heating_R"]) for k in range(p["heating_seeds"])],
        "inelastic_periodic": [_scene(f"heated-periodic-L{L:g}", L, "periodic", 70000 + 1000 * i + k,
                                      _periodic_duration(p, L), p["sample_every"], collisions=dict(ACETATE),
                                      heating=_heated(p["heating_R_eta0_sq"]))
                               for i, L in enumerate(p["inel_boxes"]) for k in range(p["inel_seeds"])],
        "engines": [_scene(f"engines-L{L:g}", L, "periodic", 80000 + 1000 * i + 10 * k + j, _periodic_duration(p, L),
                           p["sample_every"], simulator=sim, time_step=dict(TIME_STEP))
                    for i, L in enumerate(p["engine_boxes"]) for k in range(p["engine_seeds"])
                    for j, sim in enumerate(("event-driven", "time-step"))],
        # elastic periodic gases for the finite-size law: no particle frames (log frames of the
        # collision count), the online MSD and VACF and the transverse currents of the 3 smallest
        # |k| shells at every correlator sample: megabytes per run at every L
        "finite_size": [_scene(f"finite-size-L{L:g}", L, "periodic", 120000 + 1000 * i + k, finite_duration(p, L),
                               finite_every(L), equilibrate=finite_equilibrate(L),
                               run_extra={"frames": "log", "record_particles": False},
                               correlators={"every": finite_every(L), "wavevectors": p["fs_wavevectors"]})
                        for i, L in enumerate(p["fs_boxes"]) for k in range(p["fs_seeds"])],
        # elastic walled gases at the finite-size boxes: every disk that starts within 2.5 of the
        # centre followed in the kernel until its surface comes within walls_margin of a wall
        # (correlators.bulk_follow; a margin of 1 catches a disk at the 0.1 samples before it
        # touches unless it moves faster than 10 = 2 rms speeds towards the wall), origins
        # every walls_origin_every, no particle frames: the bulk D on the fixed window walls_window
        "walls": [_scene(f"walls-L{L:g}", L, "reflecting", 140000 + 1000 * i + k, walls_duration(p, L),
                         p["walls_every"], equilibrate=p["walls_equilibrate"],
                         run_extra={"frames": "log", "record_particles": False},
                         correlators={"every": p["walls_every"], "bulk_follow": p["walls_window"][1],
                                      "bulk_origin_every": p["walls_origin_every"],
                                      "bulk_margin": p["walls_margin"]})
                  for i, L in enumerate(p["walls_boxes"]) for k in range(p["walls_seeds"])],
        # the walled control of D1D2: the periodic part's gases, durations and frames between walls
        "walls_tensor": [_scene(f"walls-tensor-L{L:g}", L, "reflecting", 150000 + 1000 * i + k,
                                _periodic_duration(p, L), p["sample_every"])
                         for i, L in enumerate(p["boxes"]) for k in seeds],
        # the tracer's velocity change per collision, summed over every pair collision in the
        # kernel (run.collision_stats): the paper's nu~ measured directly
        "collision_stats": [_scene(f"collision-Rs{r:g}", p["collision_box"], "periodic", 130000 + 1000 * i + k,
                                   p["collision_duration"], p["collision_duration"] / 2, tracer={"radius": r},
                                   run_extra={"collision_stats": True})
                            for i, r in enumerate(COLLISION_RADII) for k in range(p["collision_seeds"])],
    }
    if heated_eta0_sq is not None:
        out["heated_tracers"] = [
            _scene(f"heated-tracer-Rs{r:g}", p["radii_box"], "reflecting", 90000 + 1000 * i + k,
                   p["heated_duration"], 0.5, equilibrate=20.0, tracer={"radius": r}, ledger=True,
                   collisions=dict(ACETATE), heating=_heated(heated_eta0_sq))
            for i, r in enumerate(p["radii"]) for k in range(p["heated_seeds"])]
        out["heated_radii"] = [
            _escape(p, f"heated-escape-Rs{r:g}", p["radii_box"], 100000 + 1000 * i + k, p["heated_trajectories"],
                    {"radius": r}, p["heated_escape_duration"], collisions=dict(ACETATE),
                    heating=_heated(heated_eta0_sq))
            for i, r in enumerate(p["radii"]) for k in range(p["heated_seeds"])]
    return out


# ---------------------------------------------------------------------- helpers
IN_MEMORY_BYTES = 256 * 2**20


def _open(cat, key: str):
    """Run ``key`` of ``cat``, read into memory when it holds at most ``IN_MEMORY_BYTES``: for a
    small run building dask's graph costs more than the arithmetic; a bigger one stays lazy."""
    ds = cat.open(key)
    return ds.load() if ds.nbytes <= IN_MEMORY_BYTES else ds


def _f(x) -> float:
    v = np.asarray(x.compute() if hasattr(x, "compute") else x, dtype=float)
    return float(v) if v.ndim == 0 else float(v.ravel()[0])


def _groups(scenes, key):
    g: dict[Any, list] = defaultdict(list)
    for s in scenes:
        g[key(s)].append(s)
    return dict(sorted(g.items()))


def _me(values):
    m, e, n = cl.mean_err(values)
    return m, e


def _stat(rows: list[dict], names: list[str]) -> dict[str, float]:
    """Mean and standard error over independent runs of each named per-run value."""
    out: dict[str, float] = {}
    for k in names:
        out[k], out[k + "_err"] = _me([r[k] for r in rows])
    return out


def _pool(dss):
    """Escape runs of one scene (several seeds) as one dataset of all their trajectories."""
    import xarray as xr

    out = xr.concat([d.drop_vars("trajectory", errors="ignore") for d in dss], "trajectory",
                    data_vars="minimal", coords="minimal", compat="override", join="override")
    n = out.sizes["trajectory"]
    return out.assign_coords(trajectory=np.arange(n)).assign_attrs(dss[0].attrs)


def _mean_curve(curves):
    import xarray as xr

    c = xr.concat([x.compute() for x in curves], "run", coords="minimal", compat="override", join="override")
    return c.mean("run"), (c.std("run", ddof=1) / math.sqrt(c.sizes["run"]) if c.sizes["run"] > 1 else c * np.nan)


def _masses(r_s):
    return 4 / 3 * math.pi * r_s**3, 4 / 3 * math.pi * R_B**3


def tracer_theory(r_s: float, v2_s: float, v2_b: float = V2_B) -> dict[str, float]:
    """ω_c (eq. wc), γ from eq. gamma (ν̃ averaged as written and flux-weighted), γ_E (kinetic
    theory) and the Langevin D = v_s²/(2γ) of each, for a tracer of radius ``r_s``."""
    m_s, m_b = _masses(r_s)
    n = th.number_density(PHI, R_B)
    chi = float(th.chi_tracer(PHI, r_s, R_B))
    g_p = float(th.gamma_paper(chi, r_s, R_B, n, v2_s, v2_b, m_s, m_b))
    g_f = float(th.gamma_paper(chi, r_s, R_B, n, v2_s, v2_b, m_s, m_b, weighting="flux"))
    g_e = float(th.gamma_enskog(chi, r_s, R_B, n, v2_s, v2_b, m_s, m_b))
    return {"omega_c": float(th.collision_rate_tracer(chi, r_s, R_B, n, v2_s, v2_b)),
            "gamma_paper": g_p, "gamma_flux": g_f, "gamma_enskog": g_e,
            "D_paper": float(th.langevin_diffusion(g_p, v2_s)), "D_flux": float(th.langevin_diffusion(g_f, v2_s)),
            "D_enskog": float(th.langevin_diffusion(g_e, v2_s))}


def _anisotropy_ideal(n: int, box: float, samples: int = 400, seed: int = 0) -> tuple[float, float]:
    """(λ_p − λ_n)/(λ_p + λ_n) of n uncorrelated uniform positions in the box: mean, its error."""
    rng = np.random.default_rng([seed, n])
    x = rng.uniform(0, box, (samples, n, 2))
    d = x - x.mean(1, keepdims=True)
    gxx, gyy, gxy = (d[..., 0] ** 2).sum(1), (d[..., 1] ** 2).sum(1), (d[..., 0] * d[..., 1]).sum(1)
    a = np.sqrt((gxx - gyy) ** 2 + 4 * gxy**2) / (gxx + gyy)
    return float(a.mean()), float(a.std(ddof=1) / math.sqrt(samples))


def _walkers_ratio(n: int, box: float, D: float, T: float, samples: int = 400, seed: int = 0):
    """Eigenvalue ratio of (I(T) − I(0))/(N m T) for n independent random walkers (D, uniform
    start in the box, centre of mass removed): the finite-N value of the D1/D2 estimator."""
    rng = np.random.default_rng([seed, n, 1])
    x0 = rng.uniform(0, box, (samples, n, 2))
    x1 = x0 + rng.normal(0, math.sqrt(2 * D * T), (samples, n, 2))
    r = []
    for x in (x0, x1):
        d = x - x.mean(1, keepdims=True)
        r.append(np.stack([(d[..., 1] ** 2).sum(1), -(d[..., 0] * d[..., 1]).sum(1), (d[..., 0] ** 2).sum(1)]))
    dxx, dxy, dyy = r[1] - r[0]
    tr, det = dxx + dyy, np.sqrt(((dxx - dyy) / 2) ** 2 + dxy**2)
    lam1, lam2 = tr / 2 + det, tr / 2 - det
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.abs(lam1 / lam2)
    q = q[np.isfinite(q)]
    return float(np.median(q)), float(1.2533 * q.std(ddof=1) / math.sqrt(q.size))


def _walkers_means(n: int, box: float, D: float, T: float, every: float, samples: int = 8, seed: int = 0):
    """The time mean of D1 − D2 (the splitting of the paper's plotted eigenvalues) of the
    diffusion tensor from I(t) at dt = 1 (:func:`granxr.analyses.diffusion_tensor` itself) for n
    independent random walkers (D, uniform start, frames every ``every`` for T): its mean and
    error over ``samples`` realisations, the finite-N value of the splitting."""
    from granxr import analyses as an
    from granxr.analyses import testing

    rng = np.random.default_rng([seed, n, 2])
    frames = int(round(T / every)) + 1
    q = []
    for _ in range(samples):
        x = rng.uniform(0, box, (1, n, 2)) + np.concatenate(
            [np.zeros((1, n, 2)), np.cumsum(rng.normal(0, math.sqrt(2 * D * every), (frames - 1, n, 2)), 0)])
        t = an.diffusion_tensor(testing.stationary(x, dt=every, box=box, boundary="reflecting"), dt=1.0)
        q.append(float((t["D1"] - t["D2"]).mean()))
    return cl.mean_err(q)[:2]


def _ratio_of(tensor_end, tensor_start):
    d = np.asarray(tensor_end) - np.asarray(tensor_start)
    w = np.linalg.eigvalsh(0.5 * (d + d.T))
    return float(abs(w[-1] / w[0])) if w[0] != 0 else math.nan


# ---------------------------------------------------------------------- the parts
def analyse_heating(cat, scenes: dict[str, list]) -> dict[str, Any]:
    """``heating`` and ``heating_radii``: v²(∞)(η0²) power laws, P per run, v²(∞) against τ_c."""
    from granxr import analyses as an

    def one(s):
        ds = _open(cat, run_key(s))
        v = ds.velocity.where(ds.species == "b")
        v2 = _f((v**2).sum("spatial").mean())
        tau_c = _f(an.collision_frequency(ds)["tau_c"])
        n = int(ds.sizes["particle"])
        # energy balance (eq. stat2): P omega_c m v^2 = m eta0^2 (1 - 1/N) (the mean kick removed)
        out = {"v2": v2, "tau_c": tau_c, "P": s.heating.eta0_sq * (1 - 1 / n) * tau_c / v2}
        if "collision_energy" in ds:  # the dissipation itself, from the energy ledger:
            # Gamma = -(energy the collisions took per particle and time) = P omega_c m v^2
            lost = -_f(ds.collision_energy.isel(time=-1).sum() - ds.collision_energy.isel(time=0).sum())
            span = _f(ds.time.isel(time=-1) - ds.time.isel(time=0))
            m = _f(ds.mass.where(ds.species == "b").mean())
            out["P_ledger"] = lost / (n * span) * tau_c / (m * v2)
            out["injected_per_dissipated"] = _f(ds.injected_energy.isel(time=-1).sum()) / lost
        return out

    runs = {run_key(s): one(s) for s in scenes["heating"] + scenes["heating_radii"]}  # each run read once
    rows = []
    for (en, eta), group in _groups(scenes["heating"], lambda s: (s.collisions.normal_restitution,
                                                                  s.heating.eta0_sq)).items():
        per = [runs[run_key(s)] for s in group]
        rows.append({"normal_restitution": en, "eta0_sq": eta, "seeds": len(per), **_stat(per, ["v2", "tau_c", "P"])})
    fits, P = {}, {}
    for en in sorted({r["normal_restitution"] for r in rows}):
        sub = [r for r in rows if r["normal_restitution"] == en]
        fits[str(en)] = _power_law([r["eta0_sq"] for r in sub], [r["v2"] for r in sub], [r["v2_err"] for r in sub])
        m, e, n = cl.mean_err([runs[run_key(s)]["P"] for s in scenes["heating"] if s.collisions.normal_restitution == en])
        P[str(en)] = {"mean": m, "err": e, "n": n}
        led = [runs[run_key(s)] for s in scenes["heating"] if s.collisions.normal_restitution == en and "P_ledger" in runs[run_key(s)]]
        if led:
            ml, el, nl = cl.mean_err([r["P_ledger"] for r in led])
            bal = cl.mean_err([r["injected_per_dissipated"] for r in led])
            P[str(en)].update(ledger_mean=ml, ledger_err=el, injected_per_dissipated=bal[0],
                              injected_per_dissipated_err=bal[1])
    rr = []
    for r, group in _groups(scenes["heating_radii"], lambda s: s.system.radius).items():
        per = [runs[run_key(s)] for s in group]
        rr.append({"radius": r, "seeds": len(per), **_stat(per, ["v2", "tau_c"])})
    f = _power_law([r["tau_c"] for r in rr], [r["v2"] for r in rr], [r["v2_err"] for r in rr])
    return {"heating": {"runs": rows, "power_law": fits, "paper_exponent": 2 / 3, "P": P, "paper_P_acetate": 0.145},
            "heating_radii": {"runs": rr, "eta0_sq": scenes["heating_radii"][0].heating.eta0_sq,
                              "power_law": {"exponent": f["exponent"], "exponent_err": f["exponent_err"]}}}


def _power_law(x, y, err) -> dict[str, float]:
    """y = A x^b by a weighted line in log-log (errors of log y: err/y), the exponent's error from
    :func:`granxr.study.claims.trend`; with fewer than 3 points the plain line, no error."""
    lx, ly = np.log(x), np.log(y)
    t = cl.trend(lx, ly, [_rel(e, v) for e, v in zip(err, y)])
    b = t["slope"]
    if math.isfinite(b):
        a = float(np.mean(ly - b * lx))
    else:
        b, a = np.polyfit(lx, ly, 1) if len(lx) >= 2 else (math.nan, math.nan)
    return {"exponent": float(b), "exponent_err": t["slope_err"], "prefactor": float(math.exp(a))}


def _rel(err, v):
    return err / v if math.isfinite(err) and err > 0 else 0.05


def heated_eta0_sq(summary: dict[str, Any], v2_b: float = V2_B, e_n: float = 0.87) -> float:
    """η0² giving v_b²(∞) = ``v2_b`` in the heated acetate gas, from the power law fitted to the
    ``heating`` runs at the tracers' box size (4 significant digits: it becomes part of the scenes)."""
    f = summary["heating"]["power_law"][str(e_n)]
    return float(f"{(v2_b / f['prefactor']) ** (1 / f['exponent']):.4g}")


def _periodic(cat, scenes, p, common, curves, out):
    from granxr import analyses as an

    rows, inertia_rows, lz_rows, d_rows = [], [], [], []
    groups = _groups(scenes["periodic"], lambda s: s.system.box)
    t_fix = min(periodic_window(p, L)[1] for L in groups)
    for L, group in groups.items():
        lo, hi = periodic_window(p, L)
        per, msds, ints, lzs = [], [], [], []
        for s in group:
            ds = _open(cat, run_key(s))
            d = an.diffusion(ds, t_min=lo, t_max=hi).compute()
            dc = an.diffusion(ds, t_min=common[0], t_max=common[1]).compute()
            c = an.vacf(ds)
            rt = an.relaxation_time(ds, c=c).compute()
            v2 = _f((ds.velocity**2).sum("spatial").mean())
            integral = an.vacf_integral(c).compute()
            inert = an.inertia(ds).compute()
            lam_n, lam_p = inert["lambda_n"], inert["lambda_p"]
            rp = an.rotation_persistence(inert, smooth=0.5).compute()
            lz = an.angular_momentum(ds).compute()["L_z"]
            m = float(ds["mass"].values[0])
            d2 = _f((inert["trace"] / inert["total_mass"]).mean())
            tens = an.inertia(ds, unwrap=True)["tensor"].isel(time=[0, -1]).compute().values
            dt_ = an.diffusion_tensor(ds, dt=1.0, unwrap=True).compute()
            T_span = float(ds.time[-1] - ds.time[0])
            per.append({"D": _f(d["D"]), "D_common": _f(dc["D"]), "tau_r": _f(rt["tau_r"]),
                        "tau_e": _f(rt["tau_e"]), "tau_int": _f(rt["tau_int"]),
                        "coll_r": _f(rt["collisions"]), "coll_int": _f(rt["collisions_int"]),
                        "coll_e": _f(rt["collisions_e"]),
                        "D_gk": 0.5 * v2 * _f(integral.sel(lag=t_fix, method="nearest")),
                        "Z": float(ds.attrs.get("Z", math.nan)),
                        "collision_rate": _f(an.collision_frequency(ds)["frequency"]),
                        "anisotropy": _f(((lam_p - lam_n) / (lam_p + lam_n)).mean()),
                        "persistence": _f(rp["persistence"]), "omega_corr_time": _f(rp["omega_corr_time"]),
                        "Lz_std": _f(lz.std()),
                        "Lz_std_scaled": _f(lz.std()) / (m * math.sqrt(len(ds.particle) * d2 * v2 / 2)),
                        "D1": _f(dt_["D1"].mean()), "D2": _f(dt_["D2"].mean()),
                        "split": _f((dt_["D1"] - dt_["D2"]).mean()),
                        "ratio": _ratio_of(tens[1], tens[0]), "T_span": T_span,
                        "diffusive": bool(d["diffusive"].values)})
            msds.append(an.msd(ds))
            ints.append(integral)
            lzs.append(lz)
        N = group[0].n_total
        st = _stat(per, ["D", "D_common", "tau_r", "tau_e", "tau_int", "coll_r", "coll_int", "coll_e", "D_gk", "Z",
                         "collision_rate", "anisotropy", "persistence", "omega_corr_time", "Lz_std",
                         "Lz_std_scaled", "D1", "D2", "ratio", "split"])
        rows.append({"box": L, "N": N, "seeds": len(per), "window": [lo, hi],
                     "diffusive": all(r["diffusive"] for r in per), **st})
        a_id = _anisotropy_ideal(N, L)
        inertia_rows.append({"box": L, "N": N, "anisotropy": st["anisotropy"], "anisotropy_err": st["anisotropy_err"],
                             "anisotropy_ideal": a_id[0], "anisotropy_ideal_err": a_id[1],
                             "persistence": st["persistence"], "persistence_err": st["persistence_err"],
                             "omega_corr_time": st["omega_corr_time"], "omega_corr_time_err": st["omega_corr_time_err"],
                             "tau_int": st["tau_int"], "tau_int_err": st["tau_int_err"]})
        lz_rows.append({"box": L, "N": N, **{k: st[k] for k in ("Lz_std", "Lz_std_err", "Lz_std_scaled",
                                                                 "Lz_std_scaled_err")}})
        q = _walkers_ratio(N, L, st["D"], per[0]["T_span"])
        qm = _walkers_means(N, L, st["D"], per[0]["T_span"], p["sample_every"])
        d_rows.append({"box": L, "N": N, **{k: st[k] for k in ("D1", "D1_err", "D2", "D2_err", "ratio", "ratio_err",
                                                                "split", "split_err")},
                       "ratio_ideal": q[0], "ratio_ideal_err": q[1], "split_ideal": qm[0], "split_ideal_err": qm[1]})
        curves[f"msd_periodic_L{L:g}"] = _mean_curve(msds)
        curves[f"vacfint_periodic_L{L:g}"] = _mean_curve(ints)[0]
        curves[f"lz_L{L:g}"] = lzs[0]
    big = max(groups)
    ds = _open(cat, run_key(groups[big][0]))
    curves["inertia"] = an.inertia(ds).compute()
    curves["diffusion_tensor"] = an.diffusion_tensor(ds, dt=1.0, unwrap=True).compute()
    out.update(periodic=rows, inertia=inertia_rows, lz=lz_rows, D1D2=d_rows, vacf_integral_lag=t_fix)


def _walls_tensor(cat, scenes, rows: list[dict[str, Any]]) -> None:
    """The walled control of D1D2 (``walls_tensor``): per box, the time means of D1, D2 and
    D1 − D2 at dt = 1 (per run, mean ± error over seeds) added to the periodic part's D1D2 ``rows``
    (in a closed box I(t) is stationary, so D1 + D2 averages to 0 and D1 − D2 is the tensor's
    fluctuation alone)."""
    from granxr import analyses as an

    by_box = {r["box"]: r for r in rows}
    for L, group in _groups(scenes.get("walls_tensor", []), lambda s: s.system.box).items():
        per = []
        for s in group:
            t = an.diffusion_tensor(_open(cat, run_key(s)), dt=1.0).compute()
            per.append({"D1": _f(t["D1"].mean()), "D2": _f(t["D2"].mean()), "split": _f((t["D1"] - t["D2"]).mean())})
        st = _stat(per, ["D1", "D2", "split"])
        if L in by_box:
            by_box[L].update({f"walls_{k}": v for k, v in st.items()}, walls_seeds=len(per))


def _window_D(m, lo: float, hi: float) -> float:
    """D = slope / 4 of a least-squares line through an MSD (on ``lag``) at the lags in [lo, hi]
    (NaN with fewer than two)."""
    from granxr.analyses.bulk import window_line

    try:
        return window_line(np.asarray(m["lag"].values, dtype=np.float64), np.asarray(m.values, dtype=np.float64),
                     lo, hi)[0] / 4
    except ValueError:
        return math.nan


def _walls(cat, scenes, p, curves) -> list[dict[str, Any]]:
    """Per box of ``walls``: the bulk D on the fixed window ``walls_window`` from the online bulk
    escapes (:func:`granxr.analyses.bulk_diffusion`; mean ± standard error over seeds), the
    trajectories followed, the fraction at a wall by the window's end, and the runs' cost."""
    from granxr import analyses as an

    rows = []
    lo, hi = p["walls_window"]
    for L, group in _groups(scenes.get("walls", []), lambda s: s.system.box).items():
        per, msds = [], []
        for s in group:
            ds = _open(cat, run_key(s))
            b = an.bulk_diffusion(ds, lo, hi)
            region, margin = float(ds.attrs.get("bulk_region", math.nan)), float(ds.attrs.get("bulk_margin", math.nan))
            origins = int(ds.attrs.get("bulk_origins", 0))
            # packing fraction at the centre: the disks in the central disc at the origins
            phi_c = (int(b["trajectories"]) / origins / (math.pi * region**2) * math.pi * R_B**2
                     if origins else math.nan)
            T = float(ds.attrs["kinetic_energy_mean"]) / int(ds.sizes["particle"])
            m = float(ds["mass"].values[0])
            D_E = float(th.enskog_diffusion(th.number_density(phi_c, R_B), 2 * R_B, th.chi_henderson(phi_c), T, m))
            per.append({"D": _f(b["D"]), "exited": _f(b["exited_fraction"]), "trajectories": int(b["trajectories"]),
                        "phi_centre": phi_c, "D_rel_centre": _f(b["D"]) / D_E,
                        "cpu": float(ds.attrs.get("cpu_time_s", math.nan)),
                        "collisions": float(ds.attrs.get("collisions_total", math.nan)), "bytes": float(ds.nbytes)})
            msds.append(ds["bulk_msd"].sel(type="b").rename(bulk_lag="lag").compute())
        st = _stat(per, ["D", "exited", "phi_centre", "D_rel_centre"])
        curves[f"bulk_msd_L{L:g}"] = _mean_curve(msds)
        rows.append({"box": L, "N": group[0].n_total, "seeds": len(per), "window": [lo, hi], "region": region, "margin": margin,
                     "duration": float(group[0].run.duration), **st,
                     "trajectories": int(sum(r["trajectories"] for r in per)),
                     "cpu_s": float(np.nansum([r["cpu"] for r in per])),
                     "collisions": float(np.nansum([r["collisions"] for r in per])),
                     "bytes_per_run": float(np.mean([r["bytes"] for r in per]))})
    return rows


def _escape_part(cat, scenes, common, curves):
    from granxr import analyses as an

    rows = []
    for L, group in _groups(scenes["escape"], lambda s: s.system.box).items():
        dss = [_open(cat, run_key(s)) for s in group]
        per = [{"D_common": _f(an.diffusion(d, t_min=common[0], t_max=common[1])["D"]),
                "min_exit": _f(d.exit_time.min())} for d in dss]
        st = _stat(per, ["D_common"])
        pooled = _pool(dss)
        rows.append({"box": L, "seeds": len(per), "trajectories": int(pooled.sizes["trajectory"]),
                     "recorded": group[0].run.duration,
                     "min_exit_time": min((r["min_exit"] for r in per if math.isfinite(r["min_exit"])), default=math.nan),
                     **st})
        curves[f"msd_escape_L{L:g}"] = an.msd(pooled).compute()
    return rows


def _langevin(cat, scenes, curves):
    from granxr import analyses as an

    group = scenes["langevin"]
    dss = [_open(cat, run_key(s)) for s in group]
    r_s = group[0].tracer.radius
    m_s, m_b = _masses(r_s)
    per = []
    for d in dss:
        v2_b = float(d.attrs.get("bath_v2_mean", V2_B))
        f3 = an.langevin_fit(d).compute()
        f1 = an.langevin_fit(d, v2_0=0.0, v2_inf=v2_b * m_b / m_s).compute()
        dd = an.diffusion(d).compute()
        per.append({"gamma_fit": _f(f3["gamma"]), "v2_inf_fit": _f(f3["v2_inf"]), "gamma_fit1": _f(f1["gamma"]),
                    "D": _f(dd["D"]), "D_lang": _f(f3["v2_inf"]) / (2 * _f(f3["gamma"])), "v2_b": v2_b})
    st = _stat(per, ["gamma_fit", "v2_inf_fit", "gamma_fit1", "D", "D_lang", "v2_b"])
    pooled = _pool(dss)
    v2 = an.v2(pooled).compute()
    fit3 = an.langevin_fit(pooled).compute()
    v2_eq = st["v2_b"] * m_b / m_s
    fit1 = an.langevin_fit(pooled, v2_0=0.0, v2_inf=v2_eq).compute()
    msd = an.msd(pooled).compute()
    t_max = float(msd["lag"].where(msd.notnull(), drop=True).max())
    # the MSD's own statistical error, from the scatter of the independent runs' MSDs
    per_msd = [an.msd(d).compute().sel(lag=msd["lag"]) for d in dss]
    se_msd = _mean_curve(per_msd)[1]
    ok = (msd["lag"] > 0) & (msd["lag"] <= t_max) & msd.notnull() & se_msd.notnull()
    msd_se_rel = _f(np.sqrt(((se_msd / msd) ** 2).where(ok).mean()))
    # eq. lang5 with "all the parameters known": v0 = the release speed (0), gamma and v2(inf) fitted
    v0 = float(group[0].tracer.v2 or 0.0)
    rms3 = _f(an.langevin_msd_rms(msd, fit3["gamma"], v2_0=v0, v2_inf=fit3["v2_inf"]))
    rms1 = _f(an.langevin_msd_rms(msd, fit1))
    # the fitted gamma and v2(inf) carry their own error into eq. lang5: refitted leaving one run
    # out at a time (jackknife), the curve's standard error at each lag, relative to the MSD
    lang5_se_rel = math.nan
    if len(dss) > 2:
        jk = []
        for i in range(len(dss)):
            f = an.langevin_fit(_pool([d for j, d in enumerate(dss) if j != i])).compute()
            jk.append(th.langevin_msd(msd["lag"], _f(f["gamma"]), v0, _f(f["v2_inf"])))
        jk_arr = np.array([np.asarray(c, dtype=float) for c in jk])
        n_jk = jk_arr.shape[0]
        se_lang = np.sqrt((n_jk - 1) / n_jk * ((jk_arr - jk_arr.mean(0)) ** 2).sum(0))
        okv = np.asarray(ok, dtype=bool)
        lang5_se_rel = float(np.sqrt(np.mean((se_lang[okv] / np.asarray(msd)[okv]) ** 2))) if okv.any() else math.nan
    lang = th.langevin_v2(v2["time"], fit3["gamma"], fit3["v2_0"], fit3["v2_inf"])
    sp2 = (pooled["tracer_velocity"] ** 2).sum("spatial", skipna=False)
    se = (sp2.std("trajectory", skipna=True) / np.sqrt(sp2.notnull().sum("trajectory"))).compute()
    both = v2.notnull() & se.notnull()
    lg = {"R_s": r_s, "seeds": len(per), "trajectories": int(pooled.sizes["trajectory"]), **st,
          "v2_inf_equipartition": v2_eq,
          "lang4_fit_rms_dev": _f(np.sqrt(((v2 - lang) ** 2).where(both).mean())) / v2_eq,
          "v2_standard_error_rms": _f(np.sqrt((se**2).where(both).mean())) / v2_eq,
          "lang5_rms_rel": rms3, "lang5_rms_rel1": rms1, "lang5_t_max": t_max, "release_v2": v0,
          "msd_standard_error_rel": msd_se_rel, "lang5_standard_error_rel": lang5_se_rel,
          **tracer_theory(r_s, v2_eq, st["v2_b"])}
    curves.update(langevin_v2=v2, langevin_fit=fit3, langevin_fit1=fit1, langevin_msd=msd)
    return lg


def _radii(cat, scenes, curves):
    from granxr import analyses as an

    rows = []
    for r_s, group in _groups(scenes["radii"], lambda s: s.tracer.radius).items():
        per = []
        for s in group:
            d = _open(cat, run_key(s))
            dd = an.diffusion(d).compute()
            rt = an.relaxation_time(d).compute()
            rate = _f(an.collision_frequency(d)["frequency"])
            per.append({"D": _f(dd["D"]), "v2_s": _f(an.v2(d).mean("time")), "tau_e": _f(rt["tau_e"]),
                        "omega": rate, "coll_e": _f(rt["tau_e"]) * rate, "nu_sim": -1 / (_f(rt["tau_e"]) * rate),
                        "diffusive": bool(dd["diffusive"].values), "v2_b": float(d.attrs.get("bath_v2_mean", V2_B))})
        st = _stat(per, ["D", "v2_s", "tau_e", "omega", "coll_e", "nu_sim", "v2_b"])
        rows.append({"R_s": r_s, "seeds": len(per), "diffusive": all(x["diffusive"] for x in per), **st,
                     **tracer_theory(r_s, st["v2_s"], st["v2_b"])})
    return rows


def _nu(rows, r_s):
    """Simulated relaxation per collision of the tracer closest to ``r_s`` against the paper's ν̃
    (averaged as written, and flux-weighted) at its release state: equipartition with the bath."""
    r = min(rows, key=lambda x: abs(x["R_s"] - r_s))
    m_s, m_b = _masses(r["R_s"])
    v2_s = r["v2_b"] * m_b / m_s
    vs, vb = th.mean_speed(v2_s), th.mean_speed(r["v2_b"])
    return {"R_s": r["R_s"], "nu_sim": r["nu_sim"], "nu_sim_err": r["nu_sim_err"],
            "collisions_sim": r["coll_e"], "collisions_sim_err": r["coll_e_err"],
            "nu_uniform": float(th.nu_tilde(float(vs), float(vb), m_s, m_b)),
            "nu_flux": float(th.nu_tilde(float(vs), float(vb), m_s, m_b, weighting="flux"))}


def _collision_stats(cat, scenes) -> list[dict[str, Any]]:
    """Per tracer radius: the tracer's ⟨Δv_s·v_s⟩/⟨v_s²⟩ over its pair collisions (kernel sums,
    ``run.collision_stats``), mean and standard error over seeds, with the molecular-chaos value
    (:func:`theory.nu_per_collision`) and the Enskog relaxation per collision −2 m_b/(m_s + m_b)."""
    rows = []
    for r_s, group in _groups(scenes.get("collision_stats", []), lambda s: s.tracer.radius).items():
        per, counts = [], []
        for s in group:
            ds = _open(cat, run_key(s))
            k = [str(t) for t in ds["type"].values].index("s")
            per.append({"nu": _f(ds["collision_dv_v"][k] / ds["collision_v2"][k])})
            counts.append(int(ds["collision_count"][k]))
        m_s, m_b = _masses(r_s)
        rows.append({"R_s": r_s, "seeds": len(per), "collisions_per_run": float(np.mean(counts)),
                     **_stat(per, ["nu"]), "nu_kinetic": float(th.nu_per_collision(m_s, m_b)),
                     "nu_enskog_relaxation": -2 * m_b / (m_s + m_b)})
    return rows


def _inelastic_periodic(cat, scenes, p):
    from granxr import analyses as an

    rows = []
    m = _masses(R_B)[1]
    n, chi = th.number_density(PHI, R_B), float(th.chi_henderson(PHI))
    for L, group in _groups(scenes["inelastic_periodic"], lambda s: s.system.box).items():
        lo, hi = periodic_window(p, L)
        per, sks, vks = [], [], []
        for s in group:
            ds = _open(cat, run_key(s))
            D = _f(an.diffusion(ds, t_min=lo, t_max=hi)["D"])
            v2 = _f((ds.velocity**2).sum("spatial").mean())
            per.append({"D": D, "v2": v2, "D_rel": D / float(th.enskog_diffusion(n, 2 * R_B, chi, m * v2 / 2, m))})
            # S_perp(k) and nu(k) of the heated gas from its frames (errors: time blocks of the run)
            sks.append(an.transverse_structure_factor(ds, kmax=3, runs=None, online=False).compute())
            vks.append(an.viscosity(ds, kmax=3, runs=None, online=False).compute())
        row = {"box": L, "seeds": len(per), "window": [lo, hi], **_stat(per, ["D", "v2", "D_rel"]),
               "k": sks[0]["k"].values.tolist(), "eta0_sq": float(group[0].heating.eta0_sq)}
        for name, src, var in (("S_rel", sks, "S_rel"), ("T_over_m", sks, "T_over_m"), ("nu_k", vks, "nu")):
            row[name], row[name + "_err"] = _over_runs(src, var)
        row["T_over_m"], row["T_over_m_err"] = row["T_over_m"][0], row["T_over_m_err"][0]
        # van Noije et al. (1999): S_perp / (T/m) = 1 + eta0^2 / (2 nu k^2 T/m), nu the heated gas' own
        row["S_rel_pred"] = [1 + float(th.heated_transverse_excess(row["eta0_sq"], v, k)) / row["T_over_m"]
                             for v, k in zip(row["nu_k"], row["k"])]
        rows.append(row)
    return rows


def _over_runs(results, var: str) -> tuple[list[float], list[float]]:
    """Mean over runs of ``var`` (a Dataset variable on k, or a scalar) and its standard error:
    over the runs when there are two or more, else the run's own (time-block) error."""
    vals = np.array([np.atleast_1d(r[var].values) for r in results], float)
    if len(results) >= 2:
        return vals.mean(0).tolist(), (vals.std(0, ddof=1) / math.sqrt(len(results))).tolist()
    err = f"{var}_err"
    own = np.atleast_1d(results[0][err].values) if err in results[0] else np.full(vals.shape[1], np.nan)
    return vals[0].tolist(), own.astype(float).tolist()


def _engines(cat, scenes, p):
    from granxr import analyses as an

    rows = []
    for L, group in _groups(scenes["engines"], lambda s: s.system.box).items():
        lo, hi = periodic_window(p, L)
        res: dict[str, list] = defaultdict(list)
        for s in group:
            ds = _open(cat, run_key(s))
            res[s.simulator].append({"D": _f(an.diffusion(ds, t_min=lo, t_max=hi)["D"]),
                                     "tau": _f(an.relaxation_time(ds)["tau_int"])})
        ed, ts = _stat(res["event-driven"], ["D", "tau"]), _stat(res["time-step"], ["D", "tau"])
        rows.append({"box": L, "seeds": len(res["event-driven"]), "window": [lo, hi],
                     "D_ed": ed["D"], "D_ed_err": ed["D_err"], "D_ts": ts["D"], "D_ts_err": ts["D_err"],
                     "tau_ed": ed["tau"], "tau_ed_err": ed["tau_err"], "tau_ts": ts["tau"], "tau_ts_err": ts["tau_err"]})
    return rows


def _heated_tracers(cat, scenes):
    rows = []
    for r_s, group in _groups(scenes.get("heated_tracers", []), lambda s: s.tracer.radius).items():
        per = []
        for s in group:
            ds = _open(cat, run_key(s))
            v2 = (ds.velocity**2).sum("spatial")
            sp = ds.species.values
            row = {"v2_s": _f(v2.isel(particle=int(np.flatnonzero(sp == "s")[0])).mean()),
                   "v2_b": _f(v2.isel(particle=np.flatnonzero(sp == "b")).mean())}
            if "collision_energy" in ds:  # the tracer's own energy balance, from the ledger
                ce = ds.collision_energy.sel(type="s")
                lost = -_f(ce.isel(time=-1) - ce.isel(time=0))
                span = _f(ds.time.isel(time=-1) - ds.time.isel(time=0))
                m_s = _masses(r_s)[0]
                omega = tracer_theory(r_s, row["v2_s"], row["v2_b"])["omega_c"]
                # Gamma = P(m_s, m_b) omega_c m_s v_s^2, omega_c from eq. wc
                row["P_s"] = lost / span / (omega * m_s * row["v2_s"])
                row["injected_per_dissipated_s"] = _f(ds.injected_energy.sel(type="s").isel(time=-1)) / lost
            per.append(row)
        names = ["v2_s", "v2_b"] + (["P_s", "injected_per_dissipated_s"] if all("P_s" in r for r in per) else [])
        rows.append({"R_s": r_s, "eta0_sq": group[0].heating.eta0_sq, "seeds": len(per), **_stat(per, names)})
    return rows


def _heated_radii(cat, scenes, tracers):
    from granxr import analyses as an

    v2_of = {r["R_s"]: r for r in tracers}
    rows = []
    for r_s, group in _groups(scenes.get("heated_radii", []), lambda s: s.tracer.radius).items():
        per = []
        for s in group:
            d = _open(cat, run_key(s))
            dd = an.diffusion(d).compute()
            rt = an.relaxation_time(d).compute()
            per.append({"D": _f(dd["D"]), "tau_e": _f(rt["tau_e"]), "diffusive": bool(dd["diffusive"].values),
                        "slope": _f(dd["slope"]), "v2_release": float(d.attrs.get("tracer_v2_release", math.nan)),
                        "v2_b": float(d.attrs.get("bath_v2_mean", math.nan)),
                        "bath_v2_first": float(d.attrs.get("bath_v2_first", math.nan)),
                        "bath_v2_last": float(d.attrs.get("bath_v2_last", math.nan))})
        st = _stat(per, ["D", "tau_e", "slope", "v2_release", "v2_b", "bath_v2_first", "bath_v2_last"])
        ref = v2_of.get(r_s, {})
        v2_s = ref.get("v2_s", st["v2_release"])
        rows.append({"R_s": r_s, "eta0_sq": group[0].heating.eta0_sq, "seeds": len(per),
                     "diffusive": all(x["diffusive"] for x in per), **st, "v2_s": v2_s,
                     **tracer_theory(r_s, v2_s, ref.get("v2_b", st["v2_b"]))})
    return rows


def _periodic_long(cat, scenes, p) -> list[dict[str, Any]]:
    """The apparent D(t) = [MSD(t) − MSD(t/2)] / (2t) of long periodic runs (online MSD) at
    t = L²/divisor (the end of the periodic fit window) and 2, 4, 8 times it: in 2D the velocity
    memory's long-time tail makes it keep growing with the window."""
    from granxr import analyses as an

    rows = []
    for L, group in _groups(scenes.get("periodic_long", []), lambda s: s.system.box).items():
        hi = periodic_window(p, L)[1]
        per: list[dict[str, float]] = []
        for s in group:
            m = an.msd(_open(cat, run_key(s))).compute()
            row = {}
            for f in (1, 2, 4, 8):
                t = f * hi
                if t > float(m["lag"][-1]):
                    continue
                a, b = _f(m.sel(lag=t / 2, method="nearest")), _f(m.sel(lag=t, method="nearest"))
                ta, tb = float(m["lag"].sel(lag=t / 2, method="nearest")), float(m["lag"].sel(lag=t, method="nearest"))
                row[f"D_{f}"] = (b - a) / (4 * (tb - ta))
            per.append(row)
        keys = sorted({k for r in per for k in r}, key=lambda k: int(k.split("_")[1]))
        rows.append({"box": L, "window_end": hi, "seeds": len(per), "duration": group[0].run.duration,
                     **_stat(per, keys)})
    return rows


def _stack_currents(dss):
    """The kept transverse currents of runs of one box stacked along ``seed`` (one Dataset with
    what :func:`granxr.analyses.viscosity` needs: currents, wavevectors, masses, the run attrs)."""
    import xarray as xr

    base = dss[0]
    tc = xr.concat([d["transverse_current"] for d in dss], "seed", coords="minimal", compat="override",
                   join="override")
    return xr.Dataset({"transverse_current": tc.assign_coords(seed=np.arange(len(dss))),
                       "wavevector_n": base["wavevector_n"], "mass": base["mass"]}, attrs=dict(base.attrs))


def _online_D(m, t: float) -> float:
    """Apparent D(t) = [MSD(t) − MSD(t/2)] / (2t) from an online MSD (the nearest lags)."""
    a, b = _f(m.sel(lag=t / 2, method="nearest")), _f(m.sel(lag=t, method="nearest"))
    ta, tb = float(m["lag"].sel(lag=t / 2, method="nearest")), float(m["lag"].sel(lag=t, method="nearest"))
    return (b - a) / (4 * (tb - ta))


#: the VACF tail's window: from TAIL_FROM_COLLISIONS mean free times to tau_L / TAIL_TO_BOX
TAIL_FROM_COLLISIONS = 10.0
TAIL_TO_BOX = 3.0


def _finite_size(cat, scenes, p, curves) -> list[dict[str, Any]]:
    """Per box of ``finite_size``: the apparent D at W = L²/divisor from the online MSD (each
    run's [MSD(W) − MSD(W/2)]/(2W), mean ± standard error over seeds), ν(k) of the 3 smallest
    shells from the kept currents (the runs stacked along seed: errors over runs), S⊥(k)/(T/m)
    (the elastic check: 1), T = kinetic energy per particle, ρ = N m / L², the predicted local
    slope s = T/(4πρ(D + ν(k_min))) with its error, τ_L, and the VACF tail: t·C(t) of the online
    VACF averaged over the lags in [TAIL_FROM_COLLISIONS / ω, τ_L / TAIL_TO_BOX] (ω the measured
    collision rate per particle) per run, against the box's mode sum t·C_L(t) over the same lags
    with D → MSD(t)/(4t) (the runs' mean online MSD: the tagged disk's own spread, mode coupling's
    exp(−k²(MSD/4 + νt))), i.e. ≈ 1/(8πn(MSD(t)/4t + ν)); also 1/(8πn(D_W + ν)). Cost: CPU
    seconds (the engine's, equilibration included) and collisions."""
    from granxr import analyses as an

    rows = []
    for L, group in _groups(scenes.get("finite_size", []), lambda s: s.system.box).items():
        W = periodic_window(p, L)[1]
        dss = [_open(cat, run_key(s)) for s in group]
        per, tcs, msds = [], [], []
        for ds in dss:
            N = int(ds.sizes["particle"])
            m = an.msd(ds).compute()
            c = an.vacf(ds, online=True).compute()
            tcs.append(c * c["lag"])
            msds.append(m)
            dur = float(group[0].run.duration)
            per.append({"D": _online_D(m, W), "D_window": _window_D(m, *p["walls_window"]),
                        "T": float(ds.attrs["kinetic_energy_mean"]) / N,
                        "rate": 2 * float(ds.attrs["collisions_recorded"]) / (N * dur),
                        "cpu": float(ds.attrs.get("cpu_time_s", math.nan)),
                        "collisions": float(ds.attrs.get("collisions_total", math.nan)), "bytes": float(ds.nbytes)})
        st = _stat(per, ["D", "D_window", "T", "rate"])
        stacked = _stack_currents(dss) if len(dss) > 1 else dss[0]
        vis = an.viscosity(stacked, kmax=p["fs_wavevectors"], online=True).compute()
        sk = an.transverse_structure_factor(stacked, kmax=p["fs_wavevectors"], online=True).compute()
        N = int(dss[0].sizes["particle"])
        mass = float(dss[0]["mass"].values[0])
        n, rho = N / L**2, N * mass / L**2
        nu, nu_err = float(vis["nu"][0]), float(vis["nu_err"][0])
        D, D_err = st["D"], st["D_err"]
        slope = float(th.finite_size_slope(st["T"], rho, D, nu))
        slope_err = slope * math.hypot(D_err, nu_err) / (D + nu)
        tau_L = float(th.box_time(L, D, nu))
        t_lo, t_hi = TAIL_FROM_COLLISIONS / st["rate"], tau_L / TAIL_TO_BOX
        lag = tcs[0]["lag"].values
        win = (lag >= t_lo) & (lag <= t_hi)
        amp_W = float(th.vacf_tail_amplitude(n, D, nu))
        tail: dict[str, Any] = {"window": [t_lo, t_hi], "lags": int(win.sum()), "amplitude_DW": amp_W}
        if win.sum() >= 2:
            # mode coupling with the disk's own Gaussian spread: exp(-k^2 (MSD(t)/4 + nu t)), i.e.
            # D -> MSD(t)/(4t) of the same runs at each lag (the box's long-time D_W only for t >> tau_c)
            D_app = np.mean([mm.values for mm in msds], 0)[win] / (4 * lag[win])
            amp_t = th.vacf_tail_amplitude(n, D_app, nu)
            box_sum = th.vacf_tail_box(lag[win], L, n, D_app, nu) * lag[win]
            plate = cl.mean_err([float(np.mean(tc.values[win])) for tc in tcs])
            amp = float(np.mean(amp_t))
            tail.update(plateau=plate[0], plateau_err=plate[1], D_apparent=float(np.mean(D_app)), amplitude=amp,
                        amplitude_err=float(np.mean(amp_t * nu_err / (D_app + nu))),
                        prediction=float(np.mean(box_sum)), box_factor=float(np.mean(box_sum)) / amp)
            mid = math.sqrt(t_lo * t_hi)  # the window's two halves in ln t: is t C(t) flat?
            for name, sel in (("early", win & (lag < mid)), ("late", win & (lag >= mid))):
                if sel.any():
                    h = cl.mean_err([float(np.mean(tc.values[sel])) for tc in tcs])
                    tail[f"plateau_{name}"], tail[f"plateau_{name}_err"] = h[0], h[1]
            tail["prediction_err"] = tail["amplitude_err"] * tail["box_factor"]
        mean_tc, se_tc = _mean_curve(tcs)
        curves[f"tC_L{L:g}"] = (mean_tc, se_tc)
        curves[f"Dapp_L{L:g}"] = _mean_curve(msds)[0] / (4 * msds[0]["lag"])  # MSD(t)/4t
        cost = {k: float(np.nansum([r[k] for r in per])) for k in ("cpu", "collisions")}
        rows.append({"box": L, "N": N, "seeds": len(per), "duration": float(group[0].run.duration), "W": W,
                     "every": float(group[0].correlators.every), "n": n, "rho": rho, **st,
                     "nu": nu, "nu_err": nu_err, "k": vis["k"].values.tolist(), "nu_k": vis["nu"].values.tolist(),
                     "nu_k_err": vis["nu_err"].values.tolist(), "S_rel": sk["S_rel"].values.tolist(),
                     "S_rel_err": sk["S_rel_err"].values.tolist(), "slope": slope, "slope_err": slope_err,
                     "tau_L": tau_L, "tail": tail, "cpu_s": cost["cpu"], "collisions": cost["collisions"],
                     "bytes_per_run": float(np.mean([r["bytes"] for r in per])),
                     "nu_enskog": float(th.enskog_kinematic_viscosity(PHI, st["T"], mass, 2 * R_B))})
    return rows


def _end_change(rows, key):
    """D(L_max)/D(L_min) − 1 of ``rows`` (sorted by box) and its error."""
    a, b = rows[0], rows[-1]
    q = b[key] / a[key]
    return q - 1, q * math.hypot(a[key + "_err"] / a[key], b[key + "_err"] / b[key])


def boundary_test(periodic: list[dict[str, Any]], walls: list[dict[str, Any]], window) -> dict[str, Any]:
    """Periodic minus walls on the same window and boxes: the change of D from the smallest to
    the largest box both have (the periodic ``finite_size`` runs' D on ``window``, ``D_window``,
    and the walls' bulk D), its two-sample comparison (``diff`` = periodic − walls, ``z``, ``p``),
    and, for reference, the weighted lines dD/dL (``periodic``, ``walls``: :func:`claims.trend`)."""
    shared = sorted({r["box"] for r in periodic} & {r["box"] for r in walls})
    if len(shared) < 2:
        return {"boxes": shared, "window": list(window), "diff": math.nan, "err": math.nan, "z": math.nan,
                "p": math.nan}
    pr = [next(r for r in periodic if r["box"] == L) for L in shared]
    wr = [next(r for r in walls if r["box"] == L) for L in shared]
    cp, ep = _end_change(pr, "D_window")
    cw, ew = _end_change(wr, "D")
    tp = cl.trend(shared, [r["D_window"] for r in pr], [r["D_window_err"] for r in pr])
    tw = cl.trend(shared, [r["D"] for r in wr], [r["D_err"] for r in wr])
    return {"boxes": shared, "window": list(window), "periodic": tp, "walls": tw,
            "periodic_change": cp, "periodic_change_err": ep, "walls_change": cw, "walls_change_err": ew,
            "diff": cp - cw, "err": math.hypot(ep, ew), **cl.compare(cp, ep, cw, ew)}


def analyse(cat, scenes: dict[str, list], scale: str = "quick", heating: dict[str, Any] | None = None) -> dict[str, Any]:
    """Analyse the runs of :func:`paper_scenes` in catalog ``cat``: the summary dict (with the
    ``claims``), plus the curves the figures need under the private key ``_curves``."""
    p = SCALES[scale]
    out: dict[str, Any] = {"scale": scale, "R_b": R_B, "phi": PHI, "_curves": {}}
    curves = out["_curves"]
    m_b = _masses(R_B)[1]
    n = th.number_density(PHI, R_B)
    chi = float(th.chi_henderson(PHI))
    T = m_b * V2_B / 2
    out["theory"] = {"enskog_rate": float(th.enskog_rate(n, 2 * R_B, chi, T, m_b)),
                     "enskog_D": float(th.enskog_diffusion(n, 2 * R_B, chi, T, m_b)),
                     "henderson_Z": float(th.z_henderson(PHI)),
                     "D_paper_equal": tracer_theory(R_B, V2_B)["D_paper"]}
    # one common window for both boundaries: from t = 1 (past the ballistic regime) to the smallest
    # exit time of all escape runs, capped at 2 (the 2D long-time tail makes the local slope grow)
    exits = [_f(_open(cat, run_key(s)).exit_time.min()) for s in scenes["escape"]]
    common = (1.0, max(1.2, min([2.0] + [e for e in exits if math.isfinite(e)])))
    out["common_window"] = list(common)
    out["windows"] = {"periodic_divisor": p["periodic_divisor"], "common": list(common),
                      "periodic": {f"{L:g}": list(periodic_window(p, L)) for L in p["boxes"]}}
    _periodic(cat, scenes, p, common, curves, out)
    out["escape"] = _escape_part(cat, scenes, common, curves)
    _walls_tensor(cat, scenes, out["D1D2"])
    out["langevin"] = _langevin(cat, scenes, curves)
    out["radii"] = _radii(cat, scenes, curves)
    out["nu"] = _nu(out["radii"], 0.25)
    out["nu_equal"] = _nu(out["radii"], R_B)
    out.update(heating if heating is not None else analyse_heating(cat, scenes))
    out["inelastic_periodic"] = _inelastic_periodic(cat, scenes, p)
    out["engines"] = _engines(cat, scenes, p)
    out["heated_tracers"] = _heated_tracers(cat, scenes)
    out["heated_radii"] = _heated_radii(cat, scenes, out["heated_tracers"])
    out["periodic_long"] = _periodic_long(cat, scenes, p)
    out["finite_size"] = _finite_size(cat, scenes, p, curves)
    out["walls"] = _walls(cat, scenes, p, curves)
    out["boundary_test"] = boundary_test(out["finite_size"], out["walls"], p["walls_window"])
    out["collision_stats"] = _collision_stats(cat, scenes)
    out["protocol_notes"] = PROTOCOL_NOTES
    out["claims"] = cl.claims(out)
    out["causes"] = cl.causes(out["claims"], out)
    return out


# ---------------------------------------------------------------------- report and job
def report(summary: dict[str, Any]) -> str:
    """The summary as plain text: the verdict table first, then the main numbers."""
    t = summary["theory"]
    lines = ["verdicts on the paper's claims (errors: standard errors over independent runs)", "",
             cl.table(summary["claims"]), "",
             *[f"shared cause {c['id']} ({', '.join(c['claims'])}): {c['explanation']}"
               for c in summary.get("causes", [])],
             f"protocols: {summary['protocol_notes']}", "",
             f"Enskog: collision rate {t['enskog_rate']:.3f}/particle/time, D_E = {t['enskog_D']:.3f}; "
             f"Henderson Z = {t['henderson_Z']:.4f}", "",
             "periodic boundaries (elastic, R = 0.5, phi = 0.30); D on t = 1 .. L^2/"
             f"{summary['windows']['periodic_divisor']:g}, D_c on the common window t = "
             f"{summary['common_window'][0]:g}-{summary['common_window'][1]:.3g}",
             f"{'L':>5} {'N':>5} {'runs':>4} {'D':>7} {'±':>6} {'D_c':>7} {'±':>6} {'tau_int':>7} {'±':>6} "
             f"{'tau_r':>6} {'coll_int':>8} {'Z':>6} {'rate':>6}"]
    for r in summary["periodic"]:
        lines.append(f"{r['box']:5g} {r['N']:5d} {r['seeds']:4d} {r['D']:7.3f} {r['D_err']:6.3f} {r['D_common']:7.3f} "
                     f"{r['D_common_err']:6.3f} {r['tau_int']:7.3f} {r['tau_int_err']:6.3f} {r['tau_r']:6.2f} "
                     f"{r['coll_int']:8.1f} {r['Z']:6.3f} {r['collision_rate']:6.3f}")
    if summary.get("periodic_long"):
        lines += ["", "periodic, 4x longer runs stored in kilobytes (online MSD): apparent D(t) = "
                  "[MSD(t) - MSD(t/2)] / 2t at t = W, 2W, 4W, 8W (W = L^2/"
                  f"{summary['windows']['periodic_divisor']:g}, the fit window's end)",
                  f"{'L':>5} {'runs':>4} " + " ".join(f"{'D(' + str(f) + 'W)':>8} {'±':>6}" for f in (1, 2, 4, 8))]
        for r in summary["periodic_long"]:
            cells = " ".join(f"{r[f'D_{f}']:8.3f} {r[f'D_{f}_err']:6.3f}" if f"D_{f}" in r else f"{'-':>8} {'':>6}"
                             for f in (1, 2, 4, 8))
            lines.append(f"{r['box']:5g} {r['seeds']:4d} {cells}")
    lines += _finite_size_report(summary)
    lines += ["", "reflecting walls, escape from the centre (common window)",
              f"{'L':>5} {'escapes':>7} {'D_c':>7} {'±':>6} {'min t_w':>7}"]
    for r in summary["escape"]:
        t_w = f"{r['min_exit_time']:7.2f}" if math.isfinite(r["min_exit_time"]) else f"{'>' + format(r['recorded'], 'g'):>7}"
        lines.append(f"{r['box']:5g} {r['trajectories']:7d} {r['D_common']:7.3f} {r['D_common_err']:6.3f} {t_w}")
    if summary.get("walls"):
        w0 = summary["walls"][0]
        lines += ["", f"reflecting walls, bulk escapes (every disk starting within {w0['region']:g} of the centre, followed "
                  f"until within {w0['margin']:g} of a wall): D on the fixed window t = {w0['window'][0]:g}-"
                  f"{w0['window'][1]:g}; the centre's packing fraction; D / D_Enskog at it; the periodic D on the same "
                  "window (finite-size runs)",
                  f"{'L':>5} {'N':>6} {'runs':>4} {'traj':>7} {'out %':>6} {'D':>7} {'±':>6} {'phi_c':>7} {'D/D_E':>6} "
                  f"{'±':>6} {'D_per':>7} {'±':>6} {'CPU s':>7} {'MB/run':>6}"]
        per = {r["box"]: r for r in summary.get("finite_size", [])}
        for r in summary["walls"]:
            q = per.get(r["box"], {})
            dp = (f"{q['D_window']:7.3f} {q['D_window_err']:6.3f}" if "D_window" in q else f"{'-':>7} {'':>6}")
            lines.append(f"{r['box']:5g} {r['N']:6d} {r['seeds']:4d} {r['trajectories']:7d} {100 * r['exited']:6.2f} "
                         f"{r['D']:7.3f} {r['D_err']:6.3f} {r['phi_centre']:7.4f} {r['D_rel_centre']:6.3f} "
                         f"{r['D_rel_centre_err']:6.3f} {dp} {r['cpu_s']:7.0f} {r['bytes_per_run'] / 1e6:6.2f}")
        bt = summary.get("boundary_test") or {}
        if math.isfinite(bt.get("z", math.nan)):
            lines.append(f"change of D on that window from L = {bt['boxes'][0]:g} to {bt['boxes'][-1]:g}: periodic "
                         f"{100 * bt['periodic_change']:+.1f} ± {100 * bt['periodic_change_err']:.1f} %, walls "
                         f"{100 * bt['walls_change']:+.1f} ± {100 * bt['walls_change_err']:.1f} %: periodic minus walls "
                         f"z = {bt['z']:+.1f}")
    lines += ["", "tracer radius (elastic): D vs v_s^2/(2 gamma)",
              f"{'R_s':>5} {'D':>7} {'±':>6} {'D_paper':>8} {'D_flux':>7} {'D_enskog':>8} {'coll/tau_e':>10}"]
    for r in summary["radii"]:
        lines.append(f"{r['R_s']:5g} {r['D']:7.3f} {r['D_err']:6.3f} {r['D_paper']:8.3f} {r['D_flux']:7.3f} "
                     f"{r['D_enskog']:8.3f} {r['coll_e']:10.2f}")
    if summary.get("heated_radii"):
        lines += ["", f"heated acetate gas, eta0^2 = {summary['heated_radii'][0]['eta0_sq']:g} (v_b^2 = 25): tracers",
                  f"{'R_s':>5} {'v2_s':>7} {'±':>6} {'v2_b':>6} {'D':>7} {'±':>6} {'diffusive':>9} "
                  f"{'D_paper':>8} {'tau_e':>6}"]
        for r in summary["heated_radii"]:
            D = f"{r['D']:7.3f} {r['D_err']:6.3f}" if r["diffusive"] else f"{'—':>7} {'':>6}"
            lines.append(f"{r['R_s']:5g} {r['v2_s']:7.2f} {_v2_s_err(summary, r['R_s']):>6} {r['v2_b']:6.2f} {D} "
                         f"{str(r['diffusive']):>9} {r['D_paper']:8.3f} {r['tau_e']:6.3f}")
    tracers = [r for r in summary.get("heated_tracers", []) if "P_s" in r]
    if tracers:
        lines += ["", "the tracer's energy balance (energy ledger): P(m_s, m_b) = Gamma_s / (omega_c m_s v_s^2), "
                  "omega_c from eq. wc; injected / dissipated by the tracer",
                  f"{'R_s':>5} {'P(m_s,m_b)':>10} {'±':>7} {'inj/diss':>8} {'±':>6}"]
        for r in tracers:
            lines.append(f"{r['R_s']:5g} {r['P_s']:10.4f} {r['P_s_err']:7.4f} {r['injected_per_dissipated_s']:8.3f} "
                         f"{r['injected_per_dissipated_s_err']:6.3f}")
    return "\n".join(lines)


def _numbers(summary, cid: str) -> dict[str, Any]:
    return next((c.get("numbers") or {} for c in summary.get("claims", []) if c["id"] == cid), {})


def _finite_size_report(summary: dict[str, Any]) -> list[str]:
    """The finite-size part's table, which law the data pick and by how much, ν, the VACF tail
    and the heated gas' S⊥(k)."""
    fs = summary.get("finite_size") or []
    lines: list[str] = []
    if fs:
        lines += ["", "finite-size law (elastic periodic, no particle frames: online MSD / VACF and the transverse "
                  "currents of the 3 smallest |k| shells); D at W = L^2/"
                  f"{summary['windows']['periodic_divisor']:g} from [MSD(W) - MSD(W/2)]/2W; nu at k = 2 pi/L; "
                  "s = T/(4 pi rho (D + nu)) the predicted dD/dlnL",
                  f"{'L':>5} {'N':>6} {'runs':>4} {'D':>7} {'±':>6} {'nu':>6} {'±':>5} {'s':>6} {'±':>5} "
                  f"{'tau_L':>6} {'S/(T/m)':>7} {'±':>5} {'CPU-s':>7} {'collisions':>10} {'kB/run':>7}"]
        for r in fs:
            lines.append(f"{r['box']:5g} {r['N']:6d} {r['seeds']:4d} {r['D']:7.3f} {r['D_err']:6.3f} {r['nu']:6.2f} "
                         f"{r['nu_err']:5.2f} {r['slope']:6.3f} {r['slope_err']:5.3f} {r['tau_L']:6.2f} "
                         f"{r['S_rel'][0]:7.3f} {r['S_rel_err'][0]:5.3f} {r['cpu_s']:7.1f} {r['collisions']:10.3g} "
                         f"{r['bytes_per_run'] / 1e3:7.0f}")
        fm = _numbers(summary, "finite-size-lnL")
        mods = fm.get("models") or {}
        if mods:
            names = {"lnL": "ln L, predicted slope", "line": "line in L", "saturation": "saturation"}
            lines.append("laws of D(L), AIC = chi^2 + 2k: " + "; ".join(
                f"{names[m]}: AIC {v['aic']:.1f} (chi^2 {v['chi2']:.1f}, {v['dof']} dof, p = {_fmt(v['p'], 2)})"
                for m, v in mods.items()))
            lines.append(f"the data pick: {names[fm['winner']]} by Delta AIC = {fm['delta']:.1f} over the next law "
                         f"({'decided' if fm['decided'] else 'undecided'}: the margin is {cl.DELTA_AIC:g}); best other law "
                         f"minus ln L: {fm['delta_lnL']:+.1f}; predicted slope {_fmt(fm['slope_pred'])} ± "
                         f"{_fmt(fm['slope_pred_err'])}, freely fitted ln L slope {_fmt(fm['slope_fit'])} ± "
                         f"{_fmt(fm['slope_fit_err'])}")
        big = max(fs, key=lambda r: r["box"])
        lines.append(f"shear viscosity nu(2 pi/L) at L = {big['box']:g}: {big['nu']:.3f} ± {big['nu_err']:.3f} "
                     f"(2D Enskog {big['nu_enskog']:.3f}); every box: " + ", ".join(
                         f"{r['box']:g}: {r['nu']:.2f} ± {r['nu_err']:.2f}" for r in fs))
        t = big["tail"]
        if "plateau" in t:
            lines.append(f"VACF tail, L = {big['box']:g}: t C(t) = {t['plateau']:.4f} ± {t['plateau_err']:.4f} over t = "
                         f"{t['window'][0]:.3g} .. {t['window'][1]:.3g} ({t['lags']} lags) against 1/(8 pi n (D + nu)) = "
                         f"{t['amplitude']:.4f} ± {t['amplitude_err']:.4f} with D = MSD(t)/4t (mean {t['D_apparent']:.3f}; "
                         f"x box factor {t['box_factor']:.3f}), {t['amplitude_DW']:.4f} with D = D_W")
        else:
            lines.append(f"VACF tail, L = {big['box']:g}: window t = {t['window'][0]:.3g} .. {t['window'][1]:.3g} too "
                         "short for a plateau (tau_L/3 below 10 mean free times)")
        lines.append(f"storage: {np.mean([r['bytes_per_run'] for r in fs]) / 1e6:.2f} MB per run on average, "
                     f"{sum(r['bytes_per_run'] * r['seeds'] for r in fs) / 1e6:.1f} MB in all; cost: "
                     f"{sum(r['cpu_s'] for r in fs):.0f} CPU-s, {sum(r['collisions'] for r in fs):.3g} collisions")
    ip = [r for r in summary.get("inelastic_periodic") or [] if r.get("S_rel")]
    if ip:
        lines += ["", "heated periodic gas (acetate, eta0^2 = "
                  f"{ip[0]['eta0_sq']:g}): S_perp(k)/(T/m) measured (predicted 1 + eta0^2/(2 nu k^2 T/m) with the "
                  "heated runs' own nu(k))"]
        for r in ip:
            lines.append(f"L = {r['box']:g}: " + ", ".join(
                f"k = {k:.3f}: {v:.2f} ± {e:.2f} ({pr:.2f})" for k, v, e, pr in
                zip(r["k"], r["S_rel"], r["S_rel_err"], r["S_rel_pred"])) + f"; D/D_E = {r['D_rel']:.2f}")
        hn = _numbers(summary, "heated-finite-size")
        if hn.get("spectrum"):
            sp, cv = hn["spectrum"], hn["convexity"]
            lines.append(f"excess ~ k^-p: p = {_fmt(sp['power'])} ± {_fmt(sp['power_err'])}; faster than ln L: "
                         f"{hn['faster_than_lnL']} (slope per ln L {_fmt(cv['g_small'])} -> {_fmt(cv['g_large'])}, "
                         f"z = {_fmt(cv['z'], 2)}); rises as 1/k^2: {hn['inverse_k2']}")
    return lines


def _fmt(v, digits: int = 3) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.{digits}g}"


def _v2_s_err(summary, r_s) -> str:
    for r in summary.get("heated_tracers", []):
        if r["R_s"] == r_s:
            return f"{r['v2_s_err']:.2f}"
    return ""


def run_paper(scale: str = "quick", catalog=None, out: str | Path | None = None, n_workers: int | None = None,
              draw: bool = True, progress: bool = False) -> dict[str, Any]:
    """Simulate what is missing, analyse, decide the claims, write ``summary.json``,
    ``summary.txt`` (and the figures) to ``out``."""
    from granxr.catalog import open_catalog
    from granxr.plugins import get_simulator
    from granxr.sweep import run_sweep

    t0 = time.perf_counter()
    cat = open_catalog(catalog)
    counts = {"computed": 0, "reused": 0}

    def sweep(todo):
        missing = sum(not cat.is_current(run_key(s), get_simulator(s.simulator, s)) for s in {run_key(s): s for s in todo}.values())
        counts["computed"] += missing
        counts["reused"] += len({run_key(s) for s in todo}) - missing
        run_sweep(todo, catalog=cat, n_workers=n_workers, progress=progress)

    scenes = paper_scenes(scale)
    sweep([s for part in scenes.values() for s in part])
    # second stage: the heated tracers need the kick strength that gives v_b^2 = 25
    heating = analyse_heating(cat, scenes)
    scenes = paper_scenes(scale, heated_eta0_sq(heating))
    sweep(scenes["heated_tracers"] + scenes["heated_radii"])
    t_sim = time.perf_counter() - t0
    summary = analyse(cat, scenes, scale, heating)
    out = Path(out) if out is not None else Path(cat.root) / "paper" / scale
    out.mkdir(parents=True, exist_ok=True)
    if draw:
        from granxr.study.figures import figures

        summary["figures"] = [str(p) for p in figures(summary, out)]
    summary["wall_time_s"] = {"simulations": t_sim, "total": time.perf_counter() - t0}
    summary["runs"] = counts
    public = {k: v for k, v in summary.items() if not k.startswith("_")}
    (out / "summary.json").write_text(json.dumps(cl.jsonable(public), indent=2))
    summary["report"] = report(summary)
    (out / "summary.txt").write_text(summary["report"] + "\n")
    (out / "claims.md").write_text(cl.markdown(
        summary["claims"], f"The paper's claims, `granxr paper --scale {scale}`", summary.get("causes")))
    return summary
