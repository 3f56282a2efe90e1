"""What accuracy costs: for each knob, the error it buys and the CPU time it takes (not a test).

    python benchmarks/accuracy.py [--quick] [--docs]

Each row: the knob, its setting, the error against an exact or converged reference, and the CPU
time (``time.process_time``, one core). ``--docs`` writes ``docs/accuracy.md`` (the tables and,
per knob, the cheapest setting at 1 % and at 0.1 %) and ``docs/accuracy.png`` (error against CPU
time, log-log, one curve per knob).

Knobs
-----
* ``time-step steps/contact``: soft disks, e_n = 0.9 asked, tau_c = 0.002: the worst two-body
  |e_n - 0.9| over touch phases (exact reference); CPU per simulated time unit at N = 1369.
* ``time-step contact time``: 50 steps per contact; collision rate per particle against the
  event-driven engine's on the same equilibrium state (hard disks are the tau_c -> 0 limit);
  CPU per time unit.
* ``heating interval (event-driven)``: a heated inelastic gas (e_n = 0.9): the steady <v^2>
  (mean over independent seeds, with its standard error) against its kick interval -> 0 limit
  (the intercept of a weighted line through the points); CPU of the runs. The time-step engine
  on the same scene and reference: ``heating (time-step)``.
* ``escape trajectories``: the standard error of D (and of tau_e, gamma) from blocks of
  trajectories, relative; CPU of the run.
* ``sampling interval``: MSD and C(t) at lag 0.2 from frames every dt against frames every
  0.01 of the same run; CPU of the analyses, bytes stored.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import time_step as TSB  # noqa: E402  (the time-step benchmark's helpers)

import granxr  # noqa: E402
from granxr import analyses as A  # noqa: E402
from granxr.scene import Scene  # noqa: E402
from granxr.simulators.event_driven.engine import Engine as EDEngine  # noqa: E402
from granxr.testing import pin_one_core  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def row(knob, setting, error, err_of, cpu, **extra):
    r = dict(knob=knob, setting=setting, error=float(error), err_of=err_of, cpu=float(cpu), **extra)
    print(f"  {knob:32s} {setting:>12s}  error {r['error']:.2e} ({err_of})  CPU {r['cpu']:.3g} s"
          + "".join(f"  {k} {v}" for k, v in extra.items()), flush=True)
    return r


def scene(seed=7, **over) -> Scene:
    d = {"name": "accuracy", "seed": seed, "system": {"box": 20.0, "packing_fraction": 0.3, "radius": 0.5},
         "initial": {"v2": 2.0}, "run": {"equilibrate": 2.0, "duration": 10.0, "sample_every": 0.05}}
    return Scene.model_validate(d).with_overrides(over)


def simulate(s: Scene, tmp: str):
    """The run and its CPU time, compile excluded (a short run of the same effects first)."""
    short = {"run.duration": 2 * s.run.sample_every, "run.equilibrate": 0.0}
    if s.protocol.kind == "escape":
        short["protocol.trajectories"] = 1
    granxr.simulate(s.with_overrides(short), catalog=os.path.join(tmp, "warm"))
    ds = granxr.simulate(s, catalog=tmp)
    return ds, float(ds.attrs["cpu_time_s"])


# ------------------------------------------------------------------------------------ knobs
def steps_per_contact(q):
    out = []
    e = TSB.ts(*TSB.config(37), steps_per_contact=50)
    e.run_until(0.01)
    for spc in (10, 20, 50) if q else (10, 20, 50, 100, 200):
        err = TSB.two_body_en(0.9, spc)
        e = TSB.ts(*TSB.config(37), steps_per_contact=spc, normal_restitution=0.9)
        e.run_until(0.005)
        cpu = TSB.best_cpu_per_tu(e, 0.02 if q else 0.05, repeats=2)
        out.append(row("time-step steps/contact", str(spc), err, "|e_n - 0.9|", cpu, per="time unit"))
    return out


def contact_time(q):
    out = []
    pos, vel, L = TSB.equilibrated(20)
    n = len(pos)
    dur = 30.0 if q else 300.0  # ~1e4 / 1e5 collisions per engine
    ed = EDEngine(position=pos, velocity=vel, radius=np.full(n, TSB.R), mass=np.ones(n), box=L,
                  boundary="periodic")
    ed.run_until(dur)
    rate_ed = 2 * ed.collisions / (n * dur)
    for tc in (0.008, 0.004, 0.002) if q else (0.008, 0.004, 0.002, 0.001):
        e = TSB.ts(pos, vel, L, contact_time=tc, steps_per_contact=50)
        t0 = time.process_time()
        e.run_until(dur)
        cpu = (time.process_time() - t0) / dur * (37 * 37 / n)  # per time unit at N = 1369
        rate = 2 * e.collisions / (n * dur)
        se = math.sqrt(2.0 / ed.collisions)  # two independent counts, Poisson
        out.append(row("time-step contact time", f"{tc:g}", abs(rate / rate_ed - 1), "collision rate",
                       cpu, per="time unit at N = 1369", noise=f"{se:.1e}"))
    return out


def heated(q, tmp):
    """<v^2> of a heated gas per kick interval: mean and standard error over independent seeds
    (a small heated gas's temperature fluctuates slowly); the reference is the interval -> 0
    intercept of a weighted straight line through the event-driven points."""
    base = {"collisions.normal_restitution": 0.9, "collisions.contact_duration": 1e-4,
            "heating.eta0_sq": 2.0, "system.box": 16.0 if q else 20.0,
            "run.equilibrate": 5.0, "run.duration": 20.0 if q else 60.0, "run.sample_every": 0.1}
    seeds = range(1, 5 if q else 9)
    dts = (0.1, 0.03, 0.01) if q else (0.1, 0.03, 0.01, 0.003)

    def measure(**over):
        v, cpu = [], 0.0
        for seed in seeds:
            ds, c = simulate(scene(**base, **over, seed=seed), tmp)
            v.append(float((ds.velocity**2).sum("spatial").mean()))
            cpu += c
        return float(np.mean(v)), float(np.std(v, ddof=1) / math.sqrt(len(v))), cpu

    ed = {dt: measure(**{"heating.interval": dt}) for dt in dts}
    x = np.array(dts)
    y = np.array([ed[dt][0] for dt in dts])
    w = 1.0 / np.array([ed[dt][1] for dt in dts]) ** 2
    A_ = np.vstack([np.ones_like(x), x]).T * np.sqrt(w)[:, None]
    coef, *_ = np.linalg.lstsq(A_, y * np.sqrt(w), rcond=None)
    cov = np.linalg.inv(A_.T @ A_)
    ref, ref_se = float(coef[0]), float(math.sqrt(cov[0, 0]))
    print(f"  <v^2> at interval -> 0: {ref:.4g} +- {ref_se:.2g}")
    out = [row("heating interval (event-driven)", f"{dt:g}", abs(m / ref - 1), "<v^2>", c,
               v2=f"{m:.4g} +- {se:.2g}", noise=f"{math.hypot(se, ref_se) / ref:.1e}")
           for dt, (m, se, c) in ed.items()]
    for spc in (10, 20):
        m, se, c = measure(**{"heating.interval": dts[-1], "simulator": "time-step",
                              "time_step.contact_time": 0.002, "time_step.steps_per_contact": spc})
        out.append(row("heating (time-step)", f"{spc} st/c", abs(m / ref - 1), "<v^2>", c,
                       v2=f"{m:.4g} +- {se:.2g}", noise=f"{math.hypot(se, ref_se) / ref:.1e}"))
    return out


def trajectories(q, tmp):
    out = []
    for k in (50, 100, 200) if q else (50, 100, 200, 500, 1000):
        ds, c = simulate(scene(**{"boundary.kind": "reflecting", "system.box": 12.0, "tracer.radius": 1.0,
                                  "tracer.v2": 0.0, "protocol.kind": "escape", "protocol.trajectories": k,
                                  "protocol.decorrelate": 0.5, "run.duration": 20.0}), tmp)
        d = A.diffusion(ds)
        rel = float(d.D_err / d.D)
        tau = A.relaxation_time(ds)
        g = A.langevin_fit(ds)
        out.append(row("escape trajectories", str(k), rel, "SE(D)/D", c,
                       tau_e=f"{float(tau.tau_e_err / tau.tau_e):.2g}",
                       gamma=f"{float(g.gamma_err / g.gamma):.2g}"))
    return out


def sampling(q, tmp):
    out = []
    ds, _ = simulate(scene(**{"system.box": 16.0, "run.duration": 10.0 if q else 40.0,
                              "run.sample_every": 0.01}), tmp)
    ds = ds.load()
    lag = 0.2

    def at(da):
        return float(da.sel(lag=lag, method="nearest"))

    ref_m, ref_c = at(A.msd(ds)), at(A.vacf(ds))
    for dt in (0.02, 0.05, 0.1, 0.2):
        sub = ds.isel(time=slice(None, None, int(round(dt / 0.01))))
        t0 = time.process_time()
        m, c = at(A.msd(sub)), at(A.vacf(sub))
        cpu = time.process_time() - t0
        nbytes = sum(sub[v].nbytes for v in ("position", "velocity", "image"))
        err = max(abs(m / ref_m - 1), abs(c / ref_c - 1))
        out.append(row("sampling interval", f"{dt:g}", err, "MSD, C at lag 0.2", cpu,
                       bytes=f"{nbytes / 2**20:.1f} MiB", shortest_lag=f"{dt:g}"))
    return out


# ------------------------------------------------------------------------------------ output
def cheapest(rows, limit):
    """The cheapest setting whose error, plus the statistical noise of the comparison where
    there is one, is within ``limit``."""
    ok = [r for r in rows if r["error"] + float(r.get("noise", 0.0)) <= limit]
    return min(ok, key=lambda r: r["cpu"]) if ok else None


def write_docs(rows, q, cmd):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    knobs = list(dict.fromkeys(r["knob"] for r in rows))
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k in knobs:
        rs = [r for r in rows if r["knob"] == k]
        ax.loglog([r["cpu"] for r in rs], [max(r["error"], 1e-7) for r in rs], "o-", label=k)
        for r in rs:
            ax.annotate(r["setting"], (r["cpu"], max(r["error"], 1e-7)), fontsize=7)
    for lim in (1e-2, 1e-3):
        ax.axhline(lim, color="grey", lw=0.5, ls="--")
    ax.set_xlabel("CPU time (s; per time unit for the time-step knobs)")
    ax.set_ylabel("relative error")
    ax.set_title("what accuracy costs")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(ROOT, "docs", "accuracy.png"), dpi=110)
    lines = ["# What accuracy costs", "",
             f"Generated by `{cmd}` on {time.strftime('%Y-%m-%d')} ({'quick' if q else 'full'} sizes; "
             "CPU time on one core of the 2-core development machine). Error against an exact or "
             "converged reference (see the script's docstring for each); ![](accuracy.png)", ""]
    for k in knobs:
        rs = [r for r in rows if r["knob"] == k]
        extra = [c for c in rs[0] if c not in ("knob", "setting", "error", "err_of", "cpu")]
        lines += [f"## {k}", "", "| setting | error (" + rs[0]["err_of"].replace("|", "\\|") + ") | CPU s | " +
                  " | ".join(extra) + " |", "|---" * (3 + len(extra)) + "|"]
        lines += [f"| {r['setting']} | {r['error']:.2e} | {r['cpu']:.3g} | " +
                  " | ".join(str(r[c]) for c in extra) + " |" for r in rs]
        for lim in (1e-2, 1e-3):
            c = cheapest(rs, lim)
            lines.append(f"- {lim:.1%} error: " + (f"`{c['setting']}`, {c['cpu']:.3g} CPU s" if c
                                                    else "not reached (or not resolved: error + noise above it)"))
        if k == "escape trajectories":  # a standard error falls as 1/sqrt(K), the CPU grows as K
            K = np.array([float(r["setting"]) for r in rs])
            a = float(np.exp(np.mean(np.log(np.array([r["error"] for r in rs]) * np.sqrt(K)))))
            per = float(np.mean([r["cpu"] / kk for r, kk in zip(rs, K)]))
            for lim in (1e-2, 1e-3):
                need = (a / lim) ** 2
                lines.append(f"- {lim:.1%} standard error of D, extrapolated (SE = {a:.2g} / sqrt(K)): "
                             f"K ~ {need:.2g} escapes, ~{need * per:.3g} CPU s")
        lines.append("")
    ed = cheapest([r for r in rows if r["knob"] == "heating interval (event-driven)"], 1e-2)
    ts = [r for r in rows if r["knob"] == "heating (time-step)"]
    if ed and ts:
        best = min(ts, key=lambda r: r["error"] + float(r.get("noise", 0.0)))
        lines += ["## A heated scene: which engine", "",
                  f"The event-driven engine reaches 1 % on ⟨v²⟩ at a kick interval of {ed['setting']} for "
                  f"{ed['cpu']:.3g} CPU s; the time-step engine's best here ({best['setting']}, error "
                  f"{best['error']:.1e} ± {best.get('noise', '?')}) takes {best['cpu']:.3g} CPU s: "
                  f"{best['cpu'] / ed['cpu']:.1f}× the event-driven cost.", ""]
    with open(os.path.join(ROOT, "docs", "accuracy.md"), "w") as f:
        f.write("\n".join(lines))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, fewer settings")
    ap.add_argument("--docs", action="store_true", help="write docs/accuracy.md and docs/accuracy.png")
    args = ap.parse_args()
    pin_one_core()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, f in (("steps per contact", lambda: steps_per_contact(args.quick)),
                        ("contact time", lambda: contact_time(args.quick)),
                        ("heating", lambda: heated(args.quick, tmp)),
                        ("trajectories", lambda: trajectories(args.quick, tmp)),
                        ("sampling", lambda: sampling(args.quick, tmp))):
            print(name, flush=True)
            rows += f()
    if args.docs:
        write_docs(rows, args.quick, "python benchmarks/accuracy.py" + (" --quick" if args.quick else "")
                   + " --docs")


if __name__ == "__main__":
    main()
