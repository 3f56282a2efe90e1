"""The event-driven engine against a plain C loop of the same algorithm, in the same run (not a test).

    python benchmarks/vs_c.py [--quick] [--rounds 3] [--large] [--docs]

Builds ``benchmarks/c_reference/ed_reference.c`` with the system compiler (``cc -O3
-march=native``, into ``benchmarks/c_reference/build/``), then, for each size (N = 37² = 1369 and
149² = 22,201; with ``--large`` also 316² = 99,856), elastic hard disks of radius 0.5 in a
periodic box at φ = 0.30 from the same initial state (``granxr.testing.lattice_config``, seed 0):

* alternating rounds of granxr (``Engine``, in this process) and of the C program (a
  subprocess), both pinned to the same core (``granxr.testing.pin_one_core``; ``taskset`` for the
  C program); each round starts from the initial state, runs a warm-up (simulated time 0.2, not
  timed), then at least the given number of pair collisions, timed in CPU time
  (``time.process_time`` here, ``clock()`` in the C program);
* the medians of the collision rates (M collisions per CPU-second) and the median of the
  per-round ratios granxr / C;
* a physical check: the collision rate per particle per unit time of the two (each the mean
  over its rounds) agree within 1 %, and each conserves the kinetic energy to 1e-10 (relative);
* heating: the CPU per collision of a heated gas over that of the elastic one, alternating
  rounds. The heated gas is the study's kind at its steady state: e_n = 0.87, kicks every 0.01
  (zero total momentum), η0² chosen so that the steady ⟨v²⟩ of van Noije & Ernst is the elastic
  run's; at the study's ⟨v²⟩ = 25 for N = 1369 and 22,201, and at ⟨v²⟩ = 2 (N = 1369), where a
  disk has a tenth as many collisions between two kicks. A kick re-predicts every disk, so the
  ratio is set by those collisions (printed, with the ⟨v²⟩ the run kept): the target is at
  most 5×.

Targets (issue 25): granxr ≥ 0.8× the C loop at N = 1369 and ≥ 1.0× at N ≥ 20,000; heating ≤ 5×.

``--quick``: fewer collisions a round (noisier); ``--only c`` or ``--only heating``: one part.
``--docs`` writes the tables into section ``vs_c`` of docs/benchmarks.md (``benchmarks/_docs.py``).

``--scaling`` (instead of the above; ``--docs`` writes section ``vs_c:scaling``): the elastic
comparison from N = 37² to 894² (about 8 × 10⁵ disks), with the disks in the lattice's order
(rows of the lattice: neighbours in space are mostly neighbours in memory, the C loop's best
case, its state at the start of a run) and shuffled (memory order uncorrelated with space, as a
long run leaves it: granxr re-sorts, the C loop does not), the same input to both programs.  It
shows where granxr's spatial sorting pays: only when the C loop's disks and tree no longer fit
the last-level cache (about 100 bytes a disk against 32 MiB here: N ≳ 3 × 10⁵).
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from granxr.testing import lattice_config, pin_one_core

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "c_reference" / "ed_reference.c"
BUILD = HERE / "c_reference" / "build"
R = 0.5
PHI = 0.30
WARM = 0.2
TARGET_SMALL = 0.8
TARGET_LARGE = 1.0
TARGET_HEAT = 5.0
HEAT_EN = 0.87  # the study's normal restitution (cellulose acetate)
HEAT_INTERVAL = 0.01
STUDY_V2 = 25.0  # the mean square speed of the study's scenes (initial.v2)
COLD_V2 = 2.0  # the lattice's (T = 1): a tenth of the collisions between two kicks
SCALING_SIDES = (37, 74, 149, 316, 447, 632, 894)
SCALING_COLLISIONS = 2_000_000  # a round, every size (2.5 collisions a disk at the largest)


def build() -> Path:
    """Compile the C reference; returns the executable."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        raise SystemExit("no C compiler (cc, gcc or clang) found")
    BUILD.mkdir(parents=True, exist_ok=True)
    exe = BUILD / "ed_reference"
    subprocess.run([cc, "-O3", "-march=native", "-o", str(exe), str(SOURCE), "-lm"], check=True)
    return exe


def state(n_side, shuffled=False):
    """The lattice state of n_side² disks, in the lattice's order or (``shuffled``) permuted."""
    pos, vel, L = lattice_config(n_side, PHI, radius=R, seed=0)
    if shuffled:
        p = np.random.default_rng(1).permutation(len(pos))
        pos, vel = pos[p], vel[p]
    return np.ascontiguousarray(pos), np.ascontiguousarray(vel), L


def write_state(path, pos, vel, L):
    """The C program's input: int64 N, float64 L, R, then positions (N, 2) and velocities (N, 2)."""
    with open(path, "wb") as f:
        np.array([len(pos)], np.int64).tofile(f)
        np.array([L, R]).tofile(f)
        pos.tofile(f)
        vel.tofile(f)


def kinetic(v):
    return 0.5 * float(np.sum(v * v))


def engine(pos, vel, L, **kw):
    from granxr.simulators.event_driven.engine import Engine

    n = len(pos)
    return Engine(position=pos, velocity=vel, radius=np.full(n, R), mass=np.ones(n), box=L,
                  boundary="periodic", **kw)


def granxr_round(pos, vel, L, ncoll, **kw):
    """One round of granxr: {rate (M coll / CPU-s), per (collisions per particle per time), drift}."""
    e = engine(pos, vel, L, **kw)
    e.run_until(WARM)
    n = e.n
    c0, t_0 = e.collisions, e.time
    k0 = kinetic(e.state()["velocity"])
    chunk = ncoll / (1.2 * n * 8)  # ~8 calls (about 2.4 collisions per particle per unit time)
    cpu = 0.0
    while e.collisions - c0 < ncoll:
        t0 = time.process_time()
        e.run_until(e.time + chunk)
        cpu += time.process_time() - t0
    dc = e.collisions - c0
    k1 = kinetic(e.state()["velocity"])
    return dict(rate=dc / cpu, per=2.0 * dc / (n * (e.time - t_0)), drift=k1 / k0 - 1.0, cpu_per=cpu / dc,
                v2=(k0 + k1) / n)


def c_round(exe, path, core, ncoll):
    cmd = [str(exe), str(path), repr(WARM), str(ncoll)]
    if core is not None and shutil.which("taskset"):
        cmd = ["taskset", "-c", str(core)] + cmd
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.split()
    d = {k: float(v) for k, v in zip(out[::2], out[1::2])}
    return dict(rate=d["collisions"] / d["cpu_seconds"], per=d["rate"], drift=d["ke_end"] / d["ke_start"] - 1.0)


def compare(exe, core, n_side, ncoll, rounds, tmp, shuffled=False):
    pos, vel, L = state(n_side, shuffled)
    path = Path(tmp) / f"state{n_side}.bin"
    write_state(path, pos, vel, L)
    g, c = [], []
    for r in range(rounds):
        g.append(granxr_round(pos, vel, L, ncoll))
        c.append(c_round(exe, path, core, ncoll))
        print(f"  N = {n_side ** 2:6d} round {r + 1}: granxr {g[-1]['rate'] / 1e6:.3f}, "
              f"C {c[-1]['rate'] / 1e6:.3f} M collisions/CPU-s", flush=True)
    ratios = [a["rate"] / b["rate"] for a, b in zip(g, c)]
    pg, pc = np.mean([a["per"] for a in g]), np.mean([b["per"] for b in c])
    return dict(n=n_side ** 2, granxr=float(np.median([a["rate"] for a in g])),
                c=float(np.median([b["rate"] for b in c])), ratio=float(np.median(ratios)),
                lo=min(ratios), hi=max(ratios), per_g=float(pg), per_c=float(pc),
                drift_g=max(abs(a["drift"]) for a in g), drift_c=max(abs(b["drift"]) for b in c))


def physics_agree(r):
    """(collision rates per particle agree within 1 %, both conserve the energy to 1e-10) for a
    :func:`compare` row."""
    return abs(r["per_g"] / r["per_c"] - 1.0) < 0.01, r["drift_g"] < 1e-10 and r["drift_c"] < 1e-10


def steady_eta0_sq(n, L, v2):
    """The noise strength η0² whose steady state (van Noije & Ernst, ``granxr.theory``) has the mean
    square speed ``v2``, for HEAT_EN and unit masses: T_st ∝ (η0²)^(2/3)."""
    from granxr import theory

    rho = n / L ** 2
    t1 = theory.heated_temperature(1.0, HEAT_EN, rho, 2 * R, theory.chi_henderson(PHI), 1.0)
    return (v2 / 2 / t1) ** 1.5


def heating(n_side, ncoll, rounds, v2):
    """Median over alternating rounds of CPU per collision heated / elastic: the heated gas of the
    study's kind (e_n = HEAT_EN, kicks every HEAT_INTERVAL) at its steady ⟨v²⟩ = ``v2``, against
    the elastic gas at the same ⟨v²⟩, both from the lattice state with its velocities scaled."""
    pos, vel, L = state(n_side)
    vel = vel * math.sqrt(v2 / 2.0)
    heat = (steady_eta0_sq(len(pos), L, v2), HEAT_INTERVAL, True)
    ratios, he, el, per, v2s = [], [], [], [], []
    for _ in range(rounds):
        a = granxr_round(pos, vel, L, ncoll)
        b = granxr_round(pos, vel, L, ncoll, heating=heat, normal_restitution=HEAT_EN)
        ratios.append(b["cpu_per"] / a["cpu_per"])
        el.append(a["rate"])
        he.append(b["rate"])
        per.append(b["per"])
        v2s.append(b["v2"])
    return dict(n=n_side ** 2, ratio=float(np.median(ratios)), lo=min(ratios), hi=max(ratios),
                elastic=float(np.median(el)), heated=float(np.median(he)), v2=v2, eta0_sq=heat[0],
                v2_run=float(np.mean(v2s)), per_kick=float(np.mean(per)) * HEAT_INTERVAL)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--large", action="store_true", help="also N = 99,856")
    ap.add_argument("--docs", action="store_true", help="write the tables into docs/benchmarks.md")
    ap.add_argument("--only", choices=["c", "heating"], help="one of the two parts (not with --docs)")
    ap.add_argument("--scaling", action="store_true",
                    help=f"only the elastic comparison at N = {SCALING_SIDES[0]}² … {SCALING_SIDES[-1]}², "
                         "lattice order and shuffled")
    args = ap.parse_args()
    if args.only and args.docs:
        ap.error("--docs writes both parts: drop --only")
    if args.scaling and (args.only or args.large or args.quick):
        ap.error("--scaling runs its own sizes: drop --only / --large / --quick")
    pin_one_core()  # the last allowed core (override with GRANXR_BENCH_CPU)
    try:
        core = sorted(os.sched_getaffinity(0))[0]
    except (AttributeError, OSError):
        core = None
    if args.scaling:
        return scaling(core, args)
    exe = build() if args.only != "heating" else None
    q = args.quick
    sizes = [(37, 300_000 if q else 3_000_000), (149, 600_000 if q else 3_000_000)]
    if args.only == "heating":
        sizes = []
    elif args.large:
        sizes.append((316, 1_000_000 if q else 5_000_000))
    e = engine(*state(37))
    e.run_until(0.01)  # compile / load outside the timing
    engine(*state(37), heating=(1.0, HEAT_INTERVAL, True), normal_restitution=HEAT_EN).run_until(0.02)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n_side, ncoll in sizes:
            rows.append(compare(exe, core, n_side, ncoll, args.rounds, tmp))
            rows[-1]["ncoll"] = ncoll
    print("elastic periodic, φ = 0.30 (medians of %d alternating rounds, pinned to core %s):" % (args.rounds, core))
    ok_all = True
    for r in rows:
        target = TARGET_SMALL if r["n"] < 20_000 else TARGET_LARGE
        agree, conserved = physics_agree(r)
        ok_all &= agree and conserved
        print(f"  N = {r['n']:6d}: granxr {r['granxr'] / 1e6:.3f}, C {r['c'] / 1e6:.3f} M collisions/CPU-s, "
              f"ratio {r['ratio']:.2f} ({r['lo']:.2f}–{r['hi']:.2f}; target ≥ {target:g}); collisions per "
              f"particle per unit time {r['per_g']:.4f} vs {r['per_c']:.4f} ({'agree' if agree else 'DIFFER'} "
              f"within 1 %); |ΔE/E| {r['drift_g']:.1e} vs {r['drift_c']:.1e}")
    heat = [] if args.only == "c" else [
        heating(37, 300_000 if q else 3_000_000, args.rounds, STUDY_V2),
        heating(149, 600_000 if q else 3_000_000, args.rounds, STUDY_V2),
        heating(37, 100_000 if q else 1_000_000, args.rounds, COLD_V2)]
    for h in heat:
        print(f"  heating (e_n = {HEAT_EN:g}, kicks every {HEAT_INTERVAL:g}, eta0^2 = {h['eta0_sq']:.3g}), "
              f"N = {h['n']}, steady <v^2> = {h['v2']:g} (in the run {h['v2_run']:.3g}; "
              f"{h['per_kick']:.3f} collisions per disk per kick): CPU per collision heated / elastic "
              f"{h['ratio']:.2f}× ({h['lo']:.2f}–{h['hi']:.2f}; target ≤ {TARGET_HEAT:g}×); "
              f"{h['heated'] / 1e6:.3f} vs {h['elastic'] / 1e6:.3f} M collisions/CPU-s")
    if not ok_all:
        print("PHYSICAL CHECK FAILED: the two disagree (rate or energy)", file=sys.stderr)
    if args.docs:
        write_docs(rows, heat, args)
    return 0 if ok_all else 1


def scaling(core, args):
    """The elastic comparison over SCALING_SIDES, lattice order and shuffled (see the module)."""
    exe = build()
    engine(*state(37)).run_until(0.01)  # compile / load outside the timing
    rows = []
    ok_all = True
    with tempfile.TemporaryDirectory() as tmp:
        for n_side in SCALING_SIDES:
            pair = [compare(exe, core, n_side, SCALING_COLLISIONS, args.rounds, tmp, shuffled)
                    for shuffled in (False, True)]
            rows.append(pair)
            for r, how in zip(pair, ("lattice order", "shuffled")):
                agree, conserved = physics_agree(r)
                ok_all &= agree and conserved
                print(f"N = {r['n']:7,d} {how:13s}: granxr {r['granxr'] / 1e6:.3f}, C {r['c'] / 1e6:.3f} "
                      f"M collisions/CPU-s, ratio {r['ratio']:.2f} ({r['lo']:.2f}–{r['hi']:.2f}); collision "
                      f"rates {'agree' if agree else 'DIFFER'}", flush=True)
    if not ok_all:
        print("PHYSICAL CHECK FAILED: the two disagree (rate or energy)", file=sys.stderr)
    if args.docs:
        from _docs import command_line, table, write_section

        t = table(["N", "granxr / C, lattice order: median (range)", "M collisions/CPU-s: granxr / C",
                   "granxr / C, shuffled: median (range)", "M collisions/CPU-s: granxr / C"],
                  [(f"{a['n']:,}",
                    f"{a['ratio']:.2f}× ({a['lo']:.2f}–{a['hi']:.2f})", f"{a['granxr'] / 1e6:.3f} / {a['c'] / 1e6:.3f}",
                    f"{b['ratio']:.2f}× ({b['lo']:.2f}–{b['hi']:.2f})", f"{b['granxr'] / 1e6:.3f} / {b['c'] / 1e6:.3f}")
                   for a, b in rows])
        write_section("vs_c:scaling", command_line(), "\n\n".join([
            f"The elastic comparison above (φ = 0.30, radius 0.5, periodic, both pinned to one core) "
            f"from N = {SCALING_SIDES[0] ** 2:,} to {SCALING_SIDES[-1] ** 2:,}: {args.rounds} alternating "
            f"rounds of {SCALING_COLLISIONS:,} collisions after a warm-up to t = {WARM:g}, the disks given "
            f"to both programs in the lattice's order (rows: the C loop's best case) and shuffled (memory "
            f"order uncorrelated with space, as a long run leaves the C loop's; granxr re-sorts):", t]))
    return 0 if ok_all else 1


def write_docs(rows, heat, args):
    """Section ``vs_c`` of docs/benchmarks.md."""
    from _docs import command_line, table, write_section

    t1 = table(["N", "granxr, M collisions/CPU-s", "C, M collisions/CPU-s",
                "granxr / C: median (range)", "target", "collisions per particle per unit time: granxr / C",
                "max. energy change |ΔE/E|: granxr / C"],
               [(f"{r['n']:,}", f"{r['granxr'] / 1e6:.3f}", f"{r['c'] / 1e6:.3f}",
                 f"{r['ratio']:.2f}× ({r['lo']:.2f}–{r['hi']:.2f})",
                 f"≥ {TARGET_SMALL if r['n'] < 20_000 else TARGET_LARGE:g}×",
                 f"{r['per_g']:.4f} / {r['per_c']:.4f}", f"{r['drift_g']:.0e} / {r['drift_c']:.0e}")
                for r in rows])
    t2 = table(["N", "⟨v²⟩: steady (in the run)", "η0²", "collisions per disk per kick interval", "CPU per collision, heated / elastic: median (range)",
                "target", "M collisions/CPU-s: heated / elastic"],
               [(f"{h['n']:,}", f"{h['v2']:g} ({h['v2_run']:.3g})", f"{h['eta0_sq']:.3g}", f"{h['per_kick']:.3f}", f"{h['ratio']:.2f}× ({h['lo']:.2f}–{h['hi']:.2f})",
                 f"≤ {TARGET_HEAT:g}×",
                 f"{h['heated'] / 1e6:.3f} / {h['elastic'] / 1e6:.3f}") for h in heat])
    body = "\n\n".join([
        f"{'Quick sizes (--quick). ' if args.quick else ''}Elastic hard disks (radius 0.5) in a periodic "
        f"box, φ = 0.30, the same initial state for both; granxr's `Engine` against "
        f"`benchmarks/c_reference/ed_reference.c` (`cc -O3 -march=native`), both pinned to the same "
        f"core, {args.rounds} alternating rounds of {', '.join(format(r['ncoll'], ',') for r in rows)} "
        f"collisions (by size) after a warm-up to t = {WARM:g}, CPU time:",
        t1,
        f"Heating: the study's heated gas (e_n = {HEAT_EN:g}, kicks every {HEAT_INTERVAL:g} with zero "
        f"total momentum, φ = 0.30) at its steady state, η0² chosen for the ⟨v²⟩ of the table "
        f"(van Noije & Ernst; the run's own ⟨v²⟩ is printed), against elastic disks at that ⟨v²⟩: the CPU "
        f"per collision of the heated run over that of the elastic one, {args.rounds} alternating rounds:",
        t2])
    write_section("vs_c", command_line(), body)


if __name__ == "__main__":
    sys.exit(main())
