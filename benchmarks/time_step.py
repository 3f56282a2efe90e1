"""Speed and accuracy-vs-cost figures of the time-step (soft-disk DEM) engine (not a test).

    python benchmarks/time_step.py [--quick] [--no-compile] [--docs]

Pins itself to one core and reports CPU time (time.process_time):
  * compile time of the elastic periodic variant, cold (fresh NUMBA_CACHE_DIR) and cached;
  * steps/CPU-s, contacts/CPU-s and CPU per simulated time unit at N = 1369, phi = 0.30, T = 1,
    tau_c = 0.002, steps_per_contact = 50 (elastic periodic), and the relative cost of effects;
  * what accuracy costs: for steps_per_contact in (10, 20, 50, 100, 200): the largest two-body e_n
    error over touch phases (e_n = 0.9 head-on), the achieved sticking beta0 (requested 0.4), the
    energy error of an elastic N = 400 gas (rms change per 0.1 time units and net drift over 3 time
    units, relative), and the CPU per simulated time unit at N = 1369;
  * the event-driven engine on the same initial state: collision rates per particle (they must
    agree) and CPU per simulated time unit; the collision-rate deficit of soft contacts vs tau_c.

``--docs`` writes these figures, as tables, into section ``time_step`` of docs/benchmarks.md
(``benchmarks/_docs.py``).
"""
import argparse
import math
import time

import numpy as np
from granxr.testing import lattice_config, pin_one_core
from granxr.simulators.event_driven.engine import Engine as EDEngine
from granxr.simulators.time_step.engine import Engine

from granxr.testing import compile_times as _compile_times

R = 0.5
PHI = 0.30


def config(n_side, phi=PHI, seed=0):
    return lattice_config(n_side, phi, radius=R, seed=seed)


def equilibrated(n_side, t=5.0, seed=0):
    """Hard-disk equilibrium state (event-driven engine, elastic), T rescaled to 1."""
    pos, vel, L = config(n_side, seed=seed)
    n = len(pos)
    ed = EDEngine(position=pos, velocity=vel, radius=np.full(n, R), mass=np.ones(n), box=L,
                  boundary="periodic")
    ed.run_until(t)
    st = ed.state()
    v = st["velocity"] - st["velocity"].mean(0)
    v /= math.sqrt(np.mean(v * v))
    return st["position"], v, L


def ts(pos, vel, L, **kw):
    n = len(pos)
    if kw.get("tangential_restitution") is not None:
        kw.setdefault("inertia", np.full(n, 0.5 * R * R))
        kw.setdefault("spin", np.zeros(n))
    return Engine(position=pos, velocity=vel, radius=np.full(n, R), mass=np.ones(n), box=L,
                  boundary="periodic", **kw)


def cpu_run(e, duration):
    c0, s0 = e.collisions, e.steps
    t0 = time.process_time()
    e.run_until(e.time + duration)
    cpu = time.process_time() - t0
    return cpu, e.collisions - c0, e.steps - s0


def best_cpu_per_tu(e, duration, repeats=3):
    """Smallest CPU time per simulated time unit over ``repeats`` consecutive runs (the machine is
    shared: the minimum is the least disturbed figure)."""
    return min(cpu_run(e, duration)[0] / duration for _ in range(repeats))


def two_body_en(en, spc, beta=None, nphase=8):
    """Largest |e_n - en| over touch phases (head-on) or the achieved beta0 (oblique, sticking)."""
    dt = 0.002 / spc
    out = []
    for k in range(nphase):
        gap = 0.3 + k * dt / nphase
        b = 0.0 if beta is None else 0.5
        sig = 1.0
        rc = np.array([10.0, 10.0])
        rj = rc + np.array([math.sqrt(1 - b * b), b]) * sig
        vi, vj = np.array([0.1, -0.05]), np.array([-1.0, 0.2])
        tc = 1.0 + gap
        kw = dict(normal_restitution=en, steps_per_contact=spc)
        if beta is not None:
            kw.update(tangential_restitution=beta, friction=np.inf, inertia=[0.125, 0.125],
                      spin=[2.0, -1.0])
        e = Engine(position=[rc - vi * tc, rj - vj * tc], velocity=[vi, vj], radius=[R, R],
                   mass=[1.0, 1.0], box=20.0, boundary="periodic", **kw)
        e.run_until(tc + 0.2)
        st = e.state()
        v, r = st["velocity"], st["position"]
        n_in = (rc - rj) / sig
        dr, dv = r[0] - r[1], v[0] - v[1]
        a_, b_, c_ = dv @ dv, dr @ dv, dr @ dr - sig * sig
        s = (-b_ + math.sqrt(b_ * b_ - a_ * c_)) / a_
        n_out = (dr + dv * s) / sig
        if beta is None:
            out.append(abs(-(dv @ n_out) / ((vi - vj) @ n_in) - en))
        else:
            w0, w1 = np.array([2.0, -1.0]), st["spin"]
            t_in, t_out = np.array([-n_in[1], n_in[0]]), np.array([-n_out[1], n_out[0]])
            g0 = (vi - vj) @ t_in - R * (w0[0] + w0[1])
            g1 = dv @ t_out - R * (w1[0] + w1[1])
            out.append(-g1 / g0)
    return max(out) if beta is None else float(np.mean(out))


def energy_error(spc, pos, vel, L, k=30, dt_meas=0.1):
    e = ts(pos, vel, L, steps_per_contact=spc)
    E = [e.energy()]
    for i in range(k):
        e.run_until((i + 1) * dt_meas)
        E.append(e.energy())
    E = np.array(E)
    return float(np.sqrt(np.mean(np.diff(E) ** 2)) / E[0]), float((E[-1] - E[0]) / E[0])


def compile_times():
    return _compile_times("granxr.simulators.time_step.engine", 0.5)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-compile", action="store_true")
    ap.add_argument("--docs", action="store_true", help="write the tables into docs/benchmarks.md")
    args = ap.parse_args()
    res = {"quick": args.quick, "compile": None}
    pin_one_core(0)  # the first allowed core (override with GRANXR_BENCH_CPU)
    q = args.quick
    dur = 1.0 if q else 4.0

    if not args.no_compile:
        cold, cached = compile_times()
        print(f"compile+first run (wall, incl. imports): cold {cold:.2f} s, cached {cached:.2f} s")
        res["compile"] = (cold, cached)

    pos, vel, L = equilibrated(37)
    n = len(pos)
    e = ts(pos, vel, L)
    e.run_until(0.01)  # compile / load outside the timing
    cpu, dc, ds = cpu_run(e, dur)
    base_cpu_per_t = min(cpu / dur, best_cpu_per_tu(e, dur / 4))
    rate_ts = 2 * dc / n / dur
    print(f"N={n} phi=0.30 T=1 elastic periodic, tau_c=0.002, 50 steps/contact (dt=4e-5): "
          f"{ds / dur / base_cpu_per_t:,.0f} steps/CPU-s "
          f"({base_cpu_per_t * dur / ds / n * 1e9:.1f} ns per particle-step), "
          f"{dc / dur / base_cpu_per_t:,.0f} contacts/CPU-s, {base_cpu_per_t:.3f} CPU-s per time unit, "
          f"{e.list_rebuilds} list rebuilds")
    res.update(n=n, dur=dur, steps=ds / dur / base_cpu_per_t, ns=base_cpu_per_t * dur / ds / n * 1e9,
               contacts=dc / dur / base_cpu_per_t, cpu_tu=base_cpu_per_t, rebuilds=e.list_rebuilds)

    # ---- comparison with the event-driven engine (same initial state) ----
    ed = EDEngine(position=pos, velocity=vel, radius=np.full(n, R), mass=np.ones(n), box=L,
                  boundary="periodic")
    ed.run_until(0.01)
    c0 = ed.collisions
    t0 = time.process_time()
    ed.run_until(0.01 + 10 * dur)
    ed_cpu = time.process_time() - t0
    rate_ed = 2 * (ed.collisions - c0) / n / (10 * dur)
    chi = (1 - 7 * PHI / 16) / (1 - PHI) ** 2
    enskog = 2 * PHI / (math.pi * R * R) * 2 * R * chi * math.sqrt(math.pi)
    print(f"collision rate per particle: time-step {rate_ts:.4f} (over {dur} t.u.), event-driven "
          f"{rate_ed:.4f} (over {10 * dur} t.u.), ratio {rate_ts / rate_ed:.4f}; Enskog {enskog:.4f}")
    print(f"CPU per simulated time unit: time-step {base_cpu_per_t:.4f} s, event-driven "
          f"{ed_cpu / (10 * dur):.5f} s -> time-step is {base_cpu_per_t / (ed_cpu / (10 * dur)):.0f}x "
          f"slower at tau_c = 0.002 (cost ~ 1/dt = steps_per_contact / tau_c)")
    res.update(rate_ts=rate_ts, rate_ed=rate_ed, enskog=enskog, ed_cpu_tu=ed_cpu / (10 * dur), taus=[],
               effects=[], accuracy=[])

    # ---- finite contact time: collision rate vs tau_c (same initial state, 50 steps/contact) ----
    print("collision rate vs contact time (soft contacts are 'busy' for tau_c; same initial state):")
    tdur = 1.0 if q else 3.0
    ed = EDEngine(position=pos, velocity=vel, radius=np.full(n, R), mass=np.ones(n), box=L,
                  boundary="periodic")
    ed.run_until(tdur)
    r_ed = 2 * ed.collisions / n / tdur
    for tau in (0.008, 0.002, 0.0005):
        ee = ts(pos, vel, L, contact_time=tau)
        c, dc, _ = cpu_run(ee, tdur)
        ratio, c_tu = 2 * dc / n / tdur / r_ed, min(c / tdur, best_cpu_per_tu(ee, 0.1, 2))
        print(f"  tau_c={tau:<7g} rate/event-driven = {ratio:.4f} "
              f"(over {tdur} t.u.), {c_tu:.3f} CPU-s per "
              f"time unit")
        res["taus"].append((tau, ratio, c_tu, tdur))

    # ---- relative cost of effects ----
    cases = [("inelastic e_n=0.9", dict(normal_restitution=0.9)),
             ("rough e_n=0.9 beta0=0.4 mu=0.25",
              dict(normal_restitution=0.9, tangential_restitution=0.4, friction=0.25)),
             ("heating every step (elastic)", dict(heating=(0.01, 4e-5, True)))]
    print(f"relative CPU per time unit vs elastic periodic (N={n}, 50 steps/contact):")
    for name, kw in cases:
        ee = ts(pos, vel, L, **kw)
        ee.run_until(0.01)
        c = best_cpu_per_tu(ee, dur / 8)
        print(f"  {name:34s} {c / base_cpu_per_t:5.2f}x")
        res["effects"].append((name, c / base_cpu_per_t))

    # ---- accuracy vs cost ----
    p4, v4, L4 = equilibrated(20, seed=1)
    print("accuracy vs cost (tau_c = 0.002):")
    print("  steps/contact |  max|e_n-0.9| | beta0 (0.4) | gas dE rms/0.1tu | gas drift 3tu | "
          "CPU-s/tu N=1369")
    for spc in (10, 20, 50, 100, 200):
        den = two_body_en(0.9, spc)
        b0 = two_body_en(0.9, spc, beta=0.4, nphase=3)
        rms, drift = energy_error(spc, p4, v4, L4, k=10 if q else 30)
        ee = ts(pos, vel, L, steps_per_contact=spc)
        ee.run_until(0.005)
        c = best_cpu_per_tu(ee, 0.02 if q else 0.1)
        print(f"  {spc:13d} | {den:13.2e} | {b0:11.5f} | {rms:16.2e} | {drift:13.2e} | "
              f"{c:8.4f}")
        res["accuracy"].append((spc, den, b0, rms, drift, c))
    res["drift_tu"] = 0.1 * (10 if q else 30)
    if args.docs:
        write_docs(res)


def write_docs(res):
    """Section ``time_step`` of docs/benchmarks.md: the figures of this run."""
    from _docs import command_line, fmt, table, write_section

    n = res["n"]
    comp = res["compile"]
    speed = table(["figure", "this run"], [
        ("compile + first run, wall incl. imports: cold / cached numba cache",
         f"{comp[0]:.2f} s / {comp[1]:.2f} s" if comp else "not measured (--no-compile)"),
        ("steps per CPU-s", f"{res['steps']:,.0f}"),
        ("CPU per particle-step", f"{res['ns']:.1f} ns"),
        ("contacts per CPU-s", f"{res['contacts']:,.0f}"),
        ("CPU-s per simulated time unit", f"{res['cpu_tu']:.3f}"),
        ("event-driven engine, same state: CPU-s per time unit", f"{res['ed_cpu_tu']:.5f}"),
        ("time-step / event-driven CPU per time unit", f"{res['cpu_tu'] / res['ed_cpu_tu']:.0f}×"),
        (f"collisions per particle per time unit: time-step (over {res['dur']:g} t.u.) / "
         f"event-driven (over {10 * res['dur']:g} t.u.) / Enskog",
         f"{res['rate_ts']:.4f} / {res['rate_ed']:.4f} / {res['enskog']:.4f}"),
        ("time-step / event-driven collision rate", f"{res['rate_ts'] / res['rate_ed']:.4f}"),
        ("neighbour-list rebuilds in the timed run", f"{res['rebuilds']}"),
    ])
    taus = table(["contact time τ_c", "collision rate / event-driven", "CPU-s per time unit"],
                 [(f"{t:g}", f"{r:.4f}", f"{c:.3f}") for t, r, c, _ in res["taus"]])
    effects = table(["effect", "CPU per time unit / elastic periodic"],
                    [(name, f"{x:.2f}×") for name, x in res["effects"]])
    acc = table(["steps per contact", "worst |e_n − 0.9| (head-on, over touch phases)",
                 "β0 achieved (0.4 asked)", "energy: rms change per 0.1 t.u., relative (N = 400)",
                 f"energy drift over {res['drift_tu']:g} t.u., relative", f"CPU-s per time unit (N = {n})"],
                [(spc, f"{den:.1e}", f"{b0:.4f}", f"{rms:.1e}", f"{drift:.1e}", fmt(c))
                 for spc, den, b0, rms, drift, c in res["accuracy"]])
    body = "\n\n".join([
        f"{'Quick sizes (--quick). ' if res['quick'] else ''}N = {n}, φ = 0.30, elastic periodic, "
        "τ_c = 0.002, 50 steps per contact (dt = 4×10⁻⁵), hard-disk equilibrium initial state; "
        "CPU time on one core unless said.",
        speed,
        "Collision rate against the contact time (50 steps per contact, the same initial state):",
        taus,
        f"Relative cost of effects (N = {n}, 50 steps per contact; heating kicks every step):",
        effects,
        "What accuracy costs (τ_c = 0.002, e_n = 0.9 asked):",
        acc])
    write_section("time_step", command_line(), body)


if __name__ == "__main__":
    main()
