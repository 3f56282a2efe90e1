"""granxr's time-step engine against LAMMPS ``pair_style gran/hooke/history`` on the same gas (not a test).

    python benchmarks/vs_lammps.py [--rounds 3] [--duration 2] [--lmp lmp] [--keep DIR] [--docs]

The system: N = 1369 equal disks (R = 0.5, m = 1), φ = 0.30, periodic square box, the hard-disk
equilibrium state of ``benchmarks/time_step.py`` (T = 1), τ_c = 0.002, 50 steps per contact
(dt = 4×10⁻⁵), neighbour skin 0.25 (granxr's default, 0.25 of the contact distance). Scenes:

* ``elastic``: e_n = 1, smooth;
* ``rough``: the acetate disks, e_n = 0.87, β0 = 0.4, μ = 0.25, I = 0.4 m R² (spheres in a plane,
  LAMMPS's ``fix nve/sphere`` default);
* ``heated``: the rough disks with a Gaussian kick to every disk every 0.01 time units
  (η0² = ``ETA0_SQ``, the mean kick removed).

The LAMMPS input (2D, ``atom_style sphere``, ``fix nve/sphere``, ``fix enforce2d``,
``neighbor 0.25 bin``, ``neigh_modify delay 0 every 1 check yes``) is written here, the state goes
through :func:`granxr.io.write_lammps_data`. The contact law maps one to one: granxr's per-pair
spring-dashpot is k_n = m_eff W2, γ_n = m_eff G, k_t = m_t OT2 (``engine.contact_law``, the
clamped spring-dashpot solved for e_n and τ_c), and LAMMPS's hooke law is
F_n = k_n δ − m_eff γ_n v_n, F_t = −k_t ξ capped at μ F_n, so ``pair_style gran/hooke/history``
gets kn = m_eff W2, kt = m_t OT2, gamman = G, gammat = 0 (granxr has no tangential dashpot),
xmu = μ, dampflag 0, ``limit_damping`` (no attractive normal force, as granxr clamps it); with
equal masses m_eff = m/2 and 1/m_t = 2/m + 2R²/I.

Heating in LAMMPS: ``run N pre no post yes every 250 "velocity all create T s dist gaussian mom yes rot no
sum yes"`` with T = η0² × 0.01 (per-component variance, m = 1) and a new seed s every kick: the
same Gaussian kicks, the mean removed, except that LAMMPS rescales each kick to exactly that
temperature where granxr draws it. Segments after the first skip LAMMPS's setup (``pre no``).

Timing: both pinned to the same core (``granxr.testing.pin_one_core``; LAMMPS through
``taskset``), alternating rounds (granxr, LAMMPS per scene), CPU time: granxr's
``time.process_time`` around ``run_until``; LAMMPS's own ``Loop time`` × ``% CPU use`` from its
log, summed over the segments of a heated run (the ``velocity`` commands between segments are
outside LAMMPS's loop time). Printed per scene: CPU-s per time unit of each, the ratio
LAMMPS / granxr of every round and its median, against the 2× target.

Same physics: one more pair of runs per scene (untimed) compares the translational and
rotational kinetic energy at the end (heated: the mean over the second half of the run, sampled
every 0.01) and the time-averaged pair virial Σ r_ij·F_ij (LAMMPS: ``compute pressure NULL
virial`` averaged every step, Σ r·F = 2 A P_vir in 2D).

``--docs`` writes the table into section ``vs_lammps`` of docs/benchmarks.md
(``benchmarks/_docs.py``).
"""
from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import xarray as xr

TARGET = 2.0
R = 0.5
TAU_C = 0.002
SPC = 50
DT = TAU_C / SPC
SKIN = 0.25
Q = 0.4  # I = Q m R²
ETA0_SQ = 0.4
KICK = 0.01
KICK_STEPS = round(KICK / DT)
ACETATE = dict(normal_restitution=0.87, tangential_restitution=0.4, friction=0.25)
SCENES = {"elastic": {}, "rough": dict(ACETATE), "heated": dict(ACETATE, heating=(ETA0_SQ, KICK, True))}
LABELS = {"elastic": "elastic (e_n = 1, smooth)", "rough": "rough acetate (e_n 0.87, β0 0.4, μ 0.25)",
          "heated": f"heated rough (η0² = {ETA0_SQ:g}, kicks every {KICK:g})"}


def initial_state():
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import time_step as TS

    return TS.equilibrated(37)


def granxr_engine(pos, vel, L, kw):
    from granxr.simulators.time_step.engine import Engine

    n = len(pos)
    kw = dict(kw)
    if kw.get("tangential_restitution") is not None:
        kw.update(inertia=np.full(n, Q * R * R), spin=np.zeros(n))
    return Engine(position=pos, velocity=vel, radius=np.full(n, R), mass=np.ones(n), box=L,
                  boundary="periodic", contact_time=TAU_C, steps_per_contact=SPC, skin=SKIN, **kw)


def write_data(path, pos, vel, L):
    from granxr import io

    n = len(pos)
    ds = xr.Dataset({"position": (("time", "particle", "spatial"), pos[None]),
                     "velocity": (("time", "particle", "spatial"), vel[None]),
                     "radius": ("particle", np.full(n, R)), "mass": ("particle", np.ones(n))},
                    coords={"time": [0.0]}, attrs={"protocol": "stationary", "box": L, "simulator": "time-step"})
    io.write_lammps_data(ds, path)


def pair_coefficients(kw):
    """(kn, kt, gamman, gammat, xmu, dampflag) of ``pair_style gran/hooke/history`` for granxr's law."""
    from granxr.simulators.time_step.engine import contact_law

    en = kw.get("normal_restitution", 1.0)
    beta = kw.get("tangential_restitution")
    W2, G, OT2, _ = contact_law(en, beta, TAU_C)
    meff = 0.5
    mt = 1.0 / (2.0 + 2.0 * R * R / (Q * R * R))
    mu = kw.get("friction", 0.0) if beta is not None else 0.0
    return meff * W2, mt * OT2, G, 0.0, mu, 0


def lammps_input(kw, steps, data, check=False, seed=12345):
    kn, kt, gn, gt, mu, damp = pair_coefficients(kw)
    lines = ["units lj", "dimension 2", "atom_style sphere", "boundary p p p", "comm_modify vel yes",
             "newton off", f"read_data {data}",
             f"pair_style gran/hooke/history {kn!r} {kt!r} {gn!r} {gt!r} {mu!r} {damp} limit_damping",
             "pair_coeff * *", f"neighbor {SKIN!r} bin", "neigh_modify delay 0 every 1 check yes",
             f"timestep {DT!r}", "fix 1 all nve/sphere", "fix 2 all enforce2d",
             "compute rot all erotate/sphere"]
    every = KICK_STEPS if check else steps
    if check:
        lines += ["compute pv all pressure NULL virial",
                  f"fix vir all ave/time 1 {steps} {steps} c_pv file vir.out"]
    lines += ["thermo_style custom step ke c_rot", "thermo_modify norm no", f"thermo {every}"]
    if "heating" in kw:
        eta0_sq, interval, _ = kw["heating"]
        lines += [f"variable s equal {seed}+step",
                  f'run {steps} pre no post yes every {KICK_STEPS} "velocity all create {eta0_sq * interval!r} '
                  f'${{s}} dist gaussian mom yes rot no sum yes"']
    else:
        lines += [f"run {steps}"]
    return "\n".join(lines) + "\n"


LOOP = re.compile(r"^Loop time of ([0-9.eE+-]+) on 1 procs for (\d+) steps")
CPU = re.compile(r"^([0-9.]+)% CPU use")
THERMO = re.compile(r"^\s*(\d+)\s+([-0-9.eE+]+)\s+([-0-9.eE+]+)\s*$")


def run_lammps(lmp, cpu, workdir, text):
    """Run LAMMPS on ``text`` in ``workdir`` pinned to ``cpu``. Returns (loop CPU-s, steps, thermo rows)."""
    with open(os.path.join(workdir, "in.bench"), "w") as f:
        f.write(text)
    subprocess.run(["taskset", "-c", str(cpu), lmp, "-in", "in.bench", "-log", "log.bench", "-screen", "none"],
                   cwd=workdir, check=True)
    loop, steps, cpu_s, rows = 0.0, 0, 0.0, {}
    pending = None
    with open(os.path.join(workdir, "log.bench")) as f:
        for line in f:
            m = LOOP.match(line)
            if m:
                pending = float(m.group(1))
                steps += int(m.group(2))
                loop += pending
                continue
            m = CPU.match(line)
            if m and pending is not None:
                cpu_s += pending * float(m.group(1)) / 100.0
                pending = None
                continue
            m = THERMO.match(line)
            if m:
                rows[int(m.group(1))] = (float(m.group(2)), float(m.group(3)))
    if pending is not None:
        raise RuntimeError("LAMMPS log: a loop time without its CPU use line")
    return cpu_s, steps, rows


def granxr_timed(pos, vel, L, kw, duration):
    e = granxr_engine(pos, vel, L, kw)
    t0 = time.process_time()
    e.run_until(duration)
    return time.process_time() - t0, e.steps


def granxr_check(pos, vel, L, kw, duration):
    """(translational KE, rotational KE) at the end, or their mean over the second half sampled
    every KICK (heated); and the time-averaged pair virial."""
    e = granxr_engine(pos, vel, L, kw)
    ke = []
    k = 0
    while e.time < duration - 0.5 * DT:
        k += 1
        e.run_until(k * KICK)
        st = e.state()
        tr = 0.5 * float(np.sum(st["velocity"] ** 2))
        ke.append((tr, e.kinetic_energy() - tr))
    ke = np.array(ke)
    kt, kr = ke[len(ke) // 2:].mean(0) if "heating" in kw else ke[-1]
    return kt, kr, e.virial / e.time


def lammps_check(lmp, cpu, workdir, kw, steps, L):
    _, _, rows = run_lammps(lmp, cpu, workdir, lammps_input(kw, steps, "state.data", check=True))
    keys = sorted(k for k in rows if k > 0)
    ke = np.array([rows[k] for k in keys])
    kt, kr = ke[len(ke) // 2:].mean(0) if "heating" in kw else ke[-1]
    with open(os.path.join(workdir, "vir.out")) as f:
        pv = [float(line.split()[1]) for line in f if not line.startswith("#")]
    return kt, kr, 2.0 * L * L * pv[-1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--duration", type=float, default=2.0, help="simulated time per timed run")
    ap.add_argument("--lmp", default="lmp", help="the LAMMPS executable")
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--no-check", action="store_true", help="skip the same-physics runs")
    ap.add_argument("--keep", help="keep LAMMPS's inputs and logs in this directory")
    ap.add_argument("--docs", action="store_true", help="write the table into docs/benchmarks.md")
    args = ap.parse_args()
    from granxr.testing import pin_one_core

    pin_one_core()
    cpu = sorted(os.sched_getaffinity(0))[0]
    lmp = shutil.which(args.lmp) or args.lmp
    names = [s for s in args.scenes.split(",") if s]
    work = args.keep or tempfile.mkdtemp(prefix="granxr-lammps-")
    os.makedirs(work, exist_ok=True)
    try:
        pos, vel, L = initial_state()
        write_data(os.path.join(work, "state.data"), pos, vel, L)
        steps = round(args.duration / DT)
        for name in names:  # compile (or load from the cache) outside the timing
            granxr_engine(pos, vel, L, SCENES[name]).run_until(10 * DT)
        print(f"N = {len(pos)}, phi = 0.30, dt = {DT:g}, {steps} steps per run, core {cpu}; "
              f"load average {os.getloadavg()[0]:.2f}")
        per = {name: {"granxr": [], "lammps": []} for name in names}
        for r in range(args.rounds):
            for name in names:
                kw = SCENES[name]
                g_cpu, g_steps = granxr_timed(pos, vel, L, kw, args.duration)
                l_cpu, l_steps, _ = run_lammps(lmp, cpu, work, lammps_input(kw, steps, "state.data"))
                if g_steps != steps or l_steps != steps:
                    raise RuntimeError(f"{name}: steps granxr {g_steps}, LAMMPS {l_steps}, expected {steps}")
                per[name]["granxr"].append(g_cpu / args.duration)
                per[name]["lammps"].append(l_cpu / args.duration)
                print(f"  round {r + 1} {name:8s} granxr {g_cpu / args.duration:.4f} CPU-s/t.u., "
                      f"LAMMPS {l_cpu / args.duration:.4f} CPU-s/t.u., ratio {l_cpu / g_cpu:.2f}", flush=True)
        res = {"n": len(pos), "steps": steps, "duration": args.duration, "rounds": args.rounds,
               "load": os.getloadavg()[0], "scenes": []}
        print(f"{'scene':42s} {'granxr CPU-s/t.u.':>18s} {'LAMMPS CPU-s/t.u.':>18s} "
              f"{'LAMMPS/granxr':>14s}  target {TARGET:g}x")
        for name in names:
            g, lm = per[name]["granxr"], per[name]["lammps"]
            ratios = [b / a for a, b in zip(g, lm)]
            med = statistics.median(ratios)
            row = dict(name=name, granxr=statistics.median(g), lammps=statistics.median(lm), ratio=med,
                       lo=min(ratios), hi=max(ratios), steps_per_s=DT ** -1 / statistics.median(g))
            res["scenes"].append(row)
            print(f"{LABELS[name]:42s} {row['granxr']:18.4f} {row['lammps']:18.4f} {med:9.2f}x "
                  f"({min(ratios):.2f}-{max(ratios):.2f})  {'met' if med >= TARGET else 'NOT met'}")
        res["checks"] = []
        if not args.no_check:
            print("same physics (untimed runs): KE translational / rotational at the end (heated: mean "
                  "over the second half), time-averaged pair virial sum r.F")
            for name in names:
                kw = SCENES[name]
                g = granxr_check(pos, vel, L, kw, args.duration)
                lm = lammps_check(lmp, cpu, work, kw, steps, L)
                rel = [b / a - 1.0 if a else 0.0 for a, b in zip(g, lm)]
                res["checks"].append((name, g, lm, rel))
                print(f"  {name:8s} granxr KE {g[0]:.2f} / {g[1]:.2f}, virial {g[2]:.1f};  LAMMPS KE "
                      f"{lm[0]:.2f} / {lm[1]:.2f}, virial {lm[2]:.1f};  LAMMPS/granxr - 1: "
                      + ", ".join(f"{x:+.3f}" for x in rel))
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    if args.docs:
        write_docs(res)


def write_docs(res):
    """Section ``vs_lammps`` of docs/benchmarks.md: the figures of this run."""
    from _docs import command_line, table, write_section

    speed = table(["scene", "granxr CPU-s per t.u.", "granxr steps per CPU-s", "LAMMPS CPU-s per t.u.",
                   f"LAMMPS / granxr (median, range over {res['rounds']} rounds)", f"target {TARGET:g}×"],
                  [(LABELS[s["name"]], f"{s['granxr']:.4f}", f"{s['steps_per_s']:,.0f}", f"{s['lammps']:.4f}",
                    f"{s['ratio']:.2f}× ({s['lo']:.2f}–{s['hi']:.2f})", "met" if s["ratio"] >= TARGET else "not met")
                   for s in res["scenes"]])
    parts = [f"N = {res['n']}, φ = 0.30, periodic, τ_c = 0.002, 50 steps per contact (dt = 4×10⁻⁵), "
             f"skin 0.25, {res['steps']} steps ({res['duration']:g} t.u.) per run from the same state; "
             "both on one core, alternating rounds, CPU time (LAMMPS: its loop time × its CPU use). "
             f"Load average at the end: {res['load']:.2f}.", speed]
    if res["checks"]:
        parts += ["Same physics (untimed runs of the same length): kinetic energy at the end "
                  "(heated: mean over the second half) and time-averaged pair virial:",
                  table(["scene", "KE transl. granxr / LAMMPS", "KE rot. granxr / LAMMPS",
                         "Σ r·F granxr / LAMMPS", "largest relative difference"],
                        [(name, f"{g[0]:.1f} / {lm[0]:.1f}", f"{g[1]:.2f} / {lm[1]:.2f}",
                          f"{g[2]:.1f} / {lm[2]:.1f}", f"{max(abs(x) for x in rel):.3f}")
                         for name, g, lm, rel in res["checks"]])]
    write_section("vs_lammps", command_line(), "\n\n".join(parts))


if __name__ == "__main__":
    main()
