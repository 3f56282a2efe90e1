"""Speed figures of the event-driven engine (not a test).

    python benchmarks/event_driven.py [--quick] [--no-compile] [--large N] [--scan] [--drift] [--dilute] [--docs]

Pins itself to one core and reports CPU time (time.process_time):
  * compile time of the elastic periodic variant, cold (fresh NUMBA_CACHE_DIR, in a subprocess)
    and cached (second subprocess on the same cache);
  * collisions and events per CPU-second at N = 1369, phi = 0.30, elastic periodic;
  * the same at N ~ 1e5 and the cost-per-collision ratio to N = 1369 (measured before and after);
  * relative cost per collision of each effect (inelastic, rough, reflecting, heating at two
    kick intervals), compile time excluded: medians of 3 alternating base / case runs;
  * ``--drift``: long elastic runs: the relative kinetic-energy drift after 10^8 collisions
    (N = 1369, phi = 0.30) and after t = 10^7 (9 slow disks: the clock is re-based all along),
    with the CPU time of each;
  * ``--dilute``: dilute gases (N = 400, φ = 0.3 … 5×10⁻⁴), heated (kicks every 0.01) and
    elastic: CPU per kick interval and collisions per CPU-s with the engine's cells (at most
    ``CELLS_PER_DISK`` N) against cells one contact distance wide (the cap lifted), alternating;
  * ``--scan``: cost per collision against N (1369 ... 1e5, with the hot per-particle working set
    in MiB): where it leaves the L2 and the L3 cache of the machine.

Targets (issue 3): >= 2.0 M collisions per CPU-second at N = 1369 (elastic periodic), and a cost
per collision at N = 1e5 within 1.5x of that at N = 1369.

``--docs`` writes the figures of the run, as tables, into docs/benchmarks.md
(``benchmarks/_docs.py``): section ``event_driven`` (the default run), ``event_driven:drift``
(``--drift``), ``event_driven:scan`` (``--scan``) or ``event_driven:dilute`` (``--dilute``).
"""
import argparse
import math
import time

import numpy as np
from granxr.testing import lattice_config, pin_one_core
from granxr.simulators.event_driven.engine import Engine

from granxr.testing import compile_times as _compile_times

R = 0.5
TARGET_RATE = 2.0e6  # collisions per CPU-s at N = 1369
TARGET_LARGE = 1.5  # cost per collision at N = 1e5 / at N = 1369


def config(n_side, phi, seed=0):
    return lattice_config(n_side, phi, radius=R, seed=seed)


def make(n_side, boundary="periodic", **kw):
    pos, vel, L = config(n_side, 0.30)
    n = len(pos)
    if boundary != "periodic":
        # plain square lattice inside [R, L - R] (same box and N)
        a = (L - 2 * R) / n_side
        g = R + (np.arange(n_side) + 0.5) * a
        X, Y = np.meshgrid(g, g)
        pos = np.c_[X.ravel(), Y.ravel()]
    if kw.get("tangential_restitution") is not None:
        kw.setdefault("inertia", np.full(n, 0.5 * R * R))
        kw.setdefault("spin", np.zeros(n))
    return Engine(position=pos, velocity=vel, radius=np.full(n, R), mass=np.ones(n), box=L,
                  boundary=boundary, **kw)


def measure(e, ncoll, warm=0.5, rescale=False):
    """CPU time per collision over >= ncoll collisions (after a warm-up run)."""
    e.run_until(e.time + warm)
    c0, ev0 = e.collisions, e.events
    t_unit = 1.0
    cpu = 0.0
    while e.collisions - c0 < ncoll:
        if rescale:  # keep the temperature of cooling systems near 1 (inelastic runs)
            st = e.state()
            v = st["velocity"]
            T = float(np.mean(v * v))
            if T < 0.5:
                e.set_state(st["position"], v / math.sqrt(T), st.get("spin"))
        t0 = time.process_time()
        e.run_until(e.time + t_unit)
        cpu += time.process_time() - t0
        if not rescale:
            t_unit = min(t_unit * 2, 50.0)
    dc, dev = e.collisions - c0, e.events - ev0
    return dc / cpu, dev / cpu, dev / dc


def compile_times():
    return _compile_times("granxr.simulators.event_driven.engine", 5.0)


def working_set(e):
    """Bytes per particle touched by the elastic event loop: float and integer records, event
    and candidate times, mass, collision count, tournament tree (2P int32)."""
    return e.ps.itemsize * e.ps.shape[1] + e.irec.itemsize * e.irec.shape[1] + 8 * 4 + \
        8 * (1 << max(1, (e.n - 1).bit_length())) / e.n


def drift(collisions=10**8, t_end=1e7):
    """Energy drift of long elastic runs (the re-based clock keeps local times small)."""
    e = make(37)
    e0 = e.kinetic_energy()
    t0 = time.process_time()
    while e.collisions < collisions:
        e.run_until(e.time + 100.0)
    cpu = time.process_time() - t0
    rows = [(f"N = {e.n}, φ = 0.30", e.collisions, e.events, e.time, e.kinetic_energy() / e0 - 1,
             None, cpu)]
    print(f"N={e.n} elastic periodic, {e.collisions:.3g} collisions (t = {e.time:.4g}): relative energy "
          f"drift {e.kinetic_energy() / e0 - 1:.2e}, {cpu:.0f} CPU-s")
    pos, vel, L = lattice_config(3, 0.2, radius=R, seed=5, temperature=1e-4)  # 9 slow disks
    e = Engine(position=pos, velocity=vel, radius=np.full(9, R), mass=np.ones(9), box=L,
               boundary="periodic")
    e0 = e.kinetic_energy()
    t0 = time.process_time()
    e.run_until(t_end)
    cpu = time.process_time() - t0
    print(f"9 disks, L={L:.3g}, <v^2> = 2e-4, t = {e.time:.6g} ({e.collisions:.3g} collisions, {e.events:.3g} events): "
          f"relative energy drift {e.kinetic_energy() / e0 - 1:.2e}, time error {e.time - t_end:.1e}, "
          f"{cpu:.0f} CPU-s")
    rows.append((f"9 slow disks (⟨v²⟩ = 2×10⁻⁴), L = {L:.3g}", e.collisions, e.events, e.time,
                 e.kinetic_energy() / e0 - 1, e.time - t_end, cpu))
    return rows


def dilute(rounds=3, n_side=20, duration=5.0):
    """Heated and elastic gases from dense to dilute, with the engine's cell cap and without."""
    import granxr.simulators.event_driven.engine as M

    cap = M.CELLS_PER_DISK
    rows = []
    for phi in (0.3, 0.05, 0.005, 5e-4):
        pos, vel, L = lattice_config(n_side, phi, radius=R, seed=1)
        n = len(pos)
        got = {}
        for _ in range(rounds):
            for name, c in (("capped", cap), ("one diameter", 10**12)):
                M.CELLS_PER_DISK = c
                try:
                    h = Engine(position=pos, velocity=vel, radius=np.full(n, R), mass=np.ones(n), box=L,
                               boundary="periodic", normal_restitution=0.9, heating=(0.5, 0.01, True))
                    el = Engine(position=pos, velocity=vel, radius=np.full(n, R), mass=np.ones(n), box=L,
                                boundary="periodic")
                finally:
                    M.CELLS_PER_DISK = cap
                h.run_until(0.1)
                t0 = time.process_time()
                h.run_until(h.time + duration)
                kick = (time.process_time() - t0) / (duration / 0.01)
                el.run_until(1.0)
                c0, t0 = el.collisions, time.process_time()
                el.run_until(el.time + duration * 20 * math.sqrt(0.3 / phi))
                rate = (el.collisions - c0) / max(time.process_time() - t0, 1e-9)
                got.setdefault(name, []).append((kick, rate, h.nc))
        med = {k: (float(np.median([g[0] for g in v])), float(np.median([g[1] for g in v])), v[0][2])
               for k, v in got.items()}
        (kc, rc, ncc), (ko, ro, nco) = med["capped"], med["one diameter"]
        print(f"phi {phi:g} (N = {n}, L = {L:.0f}): cells a disk {ncc**2 / n:.1f} vs {nco**2 / n:.0f}; "
              f"heated: {kc * 1e6:.0f} vs {ko * 1e6:.0f} us per kick interval; elastic: {rc / 1e6:.3f} vs "
              f"{ro / 1e6:.3f} M collisions/CPU-s", flush=True)
        rows.append((phi, n, L, ncc ** 2 / n, nco ** 2 / n, kc, ko, rc, ro))
    return rows


def write_docs_dilute(rows):
    """Section ``event_driven:dilute`` of docs/benchmarks.md."""
    from _docs import command_line, table, write_section

    body = ("Dilute gases, N = 400 disks of radius 0.5 in periodic boxes: the engine's cells (at most "
            "4 N, each at least a contact distance wide) against cells one contact distance wide, "
            "medians of 3 alternating rounds, CPU time. Heated: e_n = 0.9, kicks every 0.01; elastic: "
            "collisions per CPU-s.\n\n" +
            table(["φ", "cells a disk: engine / one diameter", "heated, CPU per kick interval",
                   "elastic, collisions per CPU-s", "speed-up heated / elastic"],
                  [(f"{phi:g}", f"{a:.1f} / {b:.0f}", f"{kc * 1e6:.0f} µs / {ko * 1e6:.0f} µs",
                    f"{rc / 1e6:.3f} M / {ro / 1e6:.3f} M", f"{ko / kc:.2f}× / {rc / ro:.2f}×")
                   for phi, n, L, a, b, kc, ko, rc, ro in rows]) +
            "\n\nAt φ = 0.3 the cap does not bind and both columns run the same engine: that row shows "
            "the host's noise between rounds.")
    write_section("event_driven:dilute", command_line(), body)


def scan(e, ncoll):
    """Cost per collision against N, each size between two runs of the small system."""
    print("cost per collision against N (elastic periodic, phi = 0.30); ratio to N = "
          f"{e.n} measured just before and after each size:")
    rows = []
    for side in (37, 60, 100, 160, 224, 316):
        b0 = measure(e, ncoll)[0]
        el = make(side)
        el.run_until(0.01)
        r = measure(el, ncoll, warm=0.2)[0]
        b1 = measure(e, ncoll)[0]
        print(f"  N = {el.n:6d}  working set {el.n * working_set(el) / 2**20:5.1f} MiB: "
              f"{r / 1e6:.3f} M collisions/CPU-s, cost ratio {0.5 * (b0 + b1) / r:.2f}", flush=True)
        rows.append((el.n, el.n * working_set(el) / 2**20, working_set(el), r, 0.5 * (b0 + b1) / r, 0.5 * (b0 + b1)))
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-compile", action="store_true")
    ap.add_argument("--large", type=int, default=100_000)
    ap.add_argument("--scan", action="store_true", help="cost per collision against N only")
    ap.add_argument("--drift", action="store_true", help="energy drift of long elastic runs only")
    ap.add_argument("--dilute", action="store_true", help="dilute gases: the cell cap against none, only")
    ap.add_argument("--docs", action="store_true", help="write the tables into docs/benchmarks.md")
    args = ap.parse_args()
    pin_one_core()  # the last allowed core (override with GRANXR_BENCH_CPU)
    q = args.quick
    ncoll = 300_000 if q else 3_000_000

    if args.dilute:
        rows = dilute(2 if q else 3, 20, 2.0 if q else 5.0)
        if args.docs:
            write_docs_dilute(rows)
        return
    if args.drift:
        rows = drift(10**7 if q else 10**8, 1e6 if q else 1e7)
        if args.docs:
            write_docs_drift(rows)
        return
    res = {"compile": None, "quick": q, "ncoll": ncoll}
    if not args.no_compile:
        cold, cached = compile_times()
        print(f"compile+first run (wall, incl. imports): cold {cold:.2f} s, cached {cached:.2f} s")
        res["compile"] = (cold, cached)

    e = make(37)
    e.run_until(0.01)  # compile / load outside the timing
    if args.scan:
        rows = scan(e, ncoll // 5)
        if args.docs:
            write_docs_scan(rows, e.n, ncoll // 5)
        return
    base, evs, epc = measure(e, ncoll)
    print(f"N={e.n} phi=0.30 elastic periodic: {base / 1e6:.3f} M collisions/CPU-s, "
          f"{evs / 1e6:.3f} M events/CPU-s ({epc:.2f} events/collision)")

    ns = int(round(math.sqrt(args.large)))
    el = make(ns)
    big, bevs, _ = measure(el, max(ncoll, 2 * el.n), warm=0.2)
    after, _, _ = measure(e, ncoll // 2)  # the small system again: the machine drifts
    ref = 0.5 * (base + after)
    print(f"N={el.n} phi=0.30 elastic periodic: {big / 1e6:.3f} M collisions/CPU-s, "
          f"{bevs / 1e6:.3f} M events/CPU-s; cost per collision ratio vs N={e.n}: "
          f"{ref / big:.2f} (N={e.n} measured before and after: {base / 1e6:.3f}, "
          f"{after / 1e6:.3f} M/CPU-s)")
    res.update(n=e.n, base=base, evs=evs, epc=epc, n_large=el.n, big=big, bevs=bevs, after=after,
               ratio=ref / big, effects=[])
    del el

    cases = [
        ("inelastic e_n=0.9", dict(normal_restitution=0.9), True),
        ("rough e_n=0.9 beta0=0.4 mu=0.25",
         dict(normal_restitution=0.9, tangential_restitution=0.4, friction=0.25), True),
        ("reflecting walls (elastic)", dict(boundary="reflecting"), False),
        ("heating dt=0.1 (elastic)", dict(heating=(0.01, 0.1, True)), False),
        ("heating dt=0.01 (elastic)", dict(heating=(0.01, 0.01, True)), False),
        ("TC t_c=1e-4 e_n=0.9", dict(normal_restitution=0.9, contact_duration=1e-4), True),
    ]
    print(f"relative cost vs elastic periodic (N={e.n}, mean free time ~0.4; cooling runs are "
          f"rescaled to T=1 whenever T<0.5, they develop clusters/vortices, hence more "
          f"events per collision); each ratio is the median of 3 alternating base/case runs "
          f"(a shared machine drifts between cases):")
    for name, kw, rescale in cases:
        ee = make(37, **kw)
        ee.run_until(0.01)
        rc, rev, ratios, eratios = [], [], [], []
        for _ in range(3):
            b_c, b_ev, _ = measure(e, ncoll // 6)
            r, re_, epc = measure(ee, ncoll // 6, rescale=rescale)
            rc.append(r)
            rev.append(re_)
            ratios.append(b_c / r)
            eratios.append(b_ev / re_)
        print(f"  {name:34s} {np.median(ratios):5.2f}x per collision, {np.median(eratios):5.2f}x per "
              f"event ({np.median(rc) / 1e6:.3f} M coll/CPU-s, {epc:.2f} ev/coll)")
        res["effects"].append((name, np.median(ratios), min(ratios), max(ratios), np.median(eratios),
                               np.median(rc), epc))
    if args.docs:
        write_docs(res)


def write_docs(res):
    """Section ``event_driven`` of docs/benchmarks.md: the figures of this run."""
    from _docs import command_line, table, write_section

    comp = res["compile"]
    n, nl = res["n"], res["n_large"]
    speed = table(["figure", "this run", "target"], [
        ("compile + first run of the elastic periodic variant, wall incl. imports: cold / cached "
         "numba cache", f"{comp[0]:.2f} s / {comp[1]:.2f} s" if comp else "not measured (--no-compile)", ""),
        (f"N = {n}: collisions per CPU-s", f"{res['base'] / 1e6:.3f} M", f"≥ {TARGET_RATE / 1e6:.1f} M"),
        (f"N = {n}: events per CPU-s (events per collision)", f"{res['evs'] / 1e6:.3f} M ({res['epc']:.2f})", ""),
        (f"N = {nl}: collisions per CPU-s (events per CPU-s)",
         f"{res['big'] / 1e6:.3f} M ({res['bevs'] / 1e6:.3f} M)", ""),
        (f"cost per collision, N = {nl} / N = {n} (N = {n} measured before and after: "
         f"{res['base'] / 1e6:.3f}, {res['after'] / 1e6:.3f} M/CPU-s)", f"{res['ratio']:.2f}×",
         f"≤ {TARGET_LARGE:g}×"),
    ])
    effects = table(["effect (N = %d)" % n, "cost per collision / elastic periodic: median (range of 3)",
                     "cost per event / elastic periodic", "collisions per CPU-s", "events per collision"],
                    [(name, f"{r:.2f}× ({lo:.2f}–{hi:.2f})", f"{er:.2f}×", f"{rc / 1e6:.3f} M", f"{epc:.2f}")
                     for name, r, lo, hi, er, rc, epc in res["effects"]])
    body = "\n\n".join([
        f"{'Quick sizes (--quick). ' if res['quick'] else ''}Elastic periodic hard disks, φ = 0.30, "
        f"CPU time on one core, ≥ {res['ncoll']:,} collisions a figure after a warm-up.",
        speed,
        "Relative cost of effects, each the median of 3 alternating runs of the elastic periodic base "
        f"and the case ({res['ncoll'] // 6:,} collisions each); cooling runs are rescaled to T = 1 whenever "
        "T < 0.5:",
        effects])
    write_section("event_driven", command_line(), body)


def write_docs_drift(rows):
    """Section ``event_driven:drift`` of docs/benchmarks.md."""
    from _docs import command_line, table, write_section

    body = table(["long elastic run, periodic", "collisions", "events", "simulated time",
                  "relative energy drift", "time error", "CPU-s"],
                 [(name, f"{c:.3g}", f"{ev:.3g}", f"{t:.6g}", f"{d:.1e}", "" if te is None else f"{te:.1e}",
                   f"{cpu:.0f}") for name, c, ev, t, d, te, cpu in rows])
    write_section("event_driven:drift", command_line(), body)


def write_docs_scan(rows, n0, ncoll):
    """Section ``event_driven:scan`` of docs/benchmarks.md."""
    from _docs import command_line, table, write_section

    body = (f"Cost per collision against N (elastic periodic, φ = 0.30, {ncoll:,} collisions a figure); "
            f"the ratio is to N = {n0}, measured just before and after each size:\n\n" +
            table(["N", "hot working set", "bytes per particle", "collisions per CPU-s",
                   f"cost per collision / N = {n0}"],
                  [(f"{n:,}", f"{mib:.1f} MiB", f"{bpp:.0f}", f"{r / 1e6:.3f} M", f"{ratio:.2f}×")
                   for n, mib, bpp, r, ratio, _ in rows]))
    write_section("event_driven:scan", command_line(), body)


if __name__ == "__main__":
    main()
