"""Long runs at the cost of short ones: what the online correlators and the energy ledger cost
(not a test).

    python benchmarks/long_runs.py [--duration T] [--rounds R] [--every D ...] [--quick] [--docs]

The scene: N = 1375 bath disks, φ = 0.30, elastic, periodic, event-driven, T = 10⁴ time units
(``--quick``: N = 153, T = 200). Runs of the same scene and seed, CPU time
(``time.process_time``) of each, compilation excluded (a short run of each variant first), in
``--rounds`` alternating rounds (default 3; the medians are compared):

* ``bare``: 10 log-spaced frames a decade without particles, nothing else: the engine's cost;
* ``ledger``: the same with ``run.energy_ledger``;
* ``online δ``: log-spaced frames *with* particles, ``[correlators]`` (p = 16, m = 2) sampled
  every δ (``--every``, default 0.05 0.25 0.5 1), and the energy ledger;
* ``frames``: every particle every 0.05, what the online route replaces; run only when T ≤ 500
  (8.8 GB at T = 10⁴: its size is computed from the frame size otherwise).

Printed: CPU seconds, each run's overhead over ``bare`` (target ≤ 10 %), the bytes it stores
(variables' sizes, uncompressed) against full frames every 0.05 (target ≤ 1 %), and the MSD at
lags 1, 10, 100, 1000 (those ≤ T/2; the nearest lag each route holds) from the online correlator,
from every pair of the log-spaced frames of the same run, and from full frames when they were
made. For reference, in the same process: the correlator alone (``MultiTau.push`` of N random
walkers, µs a sample) against the engine's CPU per δ (``bare`` over T/δ): the overhead that the
correlators' arithmetic alone sets, whatever the engine does.

``--docs`` writes the table into docs/benchmarks.md (section ``long_runs``, ``benchmarks/_docs.py``).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

import numpy as np

import granxr
from granxr.multitau import MultiTau

LAGS = (1.0, 10.0, 100.0, 1000.0)
TARGET_OVERHEAD = 0.10
TARGET_BYTES = 0.01


def scene(box: float, duration: float, correlators=None, **run) -> granxr.Scene:
    spec = {"name": "long-run", "seed": 11, "system": {"box": box, "packing_fraction": 0.30},
            "run": {"equilibrate": 5.0, "duration": duration, "sample_every": 0.05, **run}}
    if correlators is not None:
        spec["correlators"] = correlators
    return granxr.Scene.model_validate(spec)


def stored_bytes(ds) -> int:
    return int(sum(v.nbytes for v in ds.variables.values()))


def correlator_alone(n: int, dt: float, duration: float, seconds: float = 2.0) -> float:
    """CPU µs per sample of ``MultiTau.push`` for n random walkers (p = 16, m = 2)."""
    rng = np.random.default_rng(0)
    x = np.cumsum(rng.normal(size=(256, n, 2)), axis=0)
    v = rng.normal(size=(256, n, 2))
    c = MultiTau(np.zeros(n, np.int64), 1, dt, duration)
    c.push(x, v)
    t0, pushed = time.process_time(), 0
    while time.process_time() - t0 < seconds:
        c.push(x, v)
        pushed += x.shape[0]
    return (time.process_time() - t0) / pushed * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=1e4)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--every", type=float, nargs="+", default=[0.05, 0.25, 0.5, 1.0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--docs", action="store_true", help="write the table into docs/benchmarks.md")
    args = ap.parse_args()
    box, duration = (20.0, 200.0) if args.quick else (60.0, args.duration)
    log = {"frames": "log"}
    variants = {"bare": scene(box, duration, record_particles=False, **log),
                "ledger": scene(box, duration, record_particles=False, energy_ledger=True, **log)}
    for d in args.every:
        variants[f"online δ={d:g}"] = scene(box, duration, {"every": d}, energy_ledger=True, **log)
    if duration <= 500:
        variants["frames"] = scene(box, duration)
    cpu: dict[str, list[float]] = {name: [] for name in variants}
    with tempfile.TemporaryDirectory() as root:
        for sc in variants.values():  # compile every variant on a short run
            granxr.simulate(sc.with_overrides({"run.duration": 4.0, "seed": 99}), catalog=root)
        runs = {}
        for r in range(args.rounds):  # alternating rounds: the host's drift hits every variant alike
            for name, sc in variants.items():
                t0 = time.process_time()
                runs[name] = granxr.simulate(sc.with_overrides({"seed": 11 + 1000 * r}), catalog=root)
                cpu[name].append(time.process_time() - t0)
            print(f"round {r + 1}: " + "  ".join(f"{k} {v[-1]:.2f}" for k, v in cpu.items()), flush=True)
        med = {name: statistics.median(v) for name, v in cpu.items()}
        n = runs["bare"].sizes["particle"]
        frame_bytes = n * (2 * 8 + 2 * 8 + 2 * 4) + 8 + 8   # position, velocity, image; collisions, time
        full = (int(duration / 0.05 + 1e-9) + 1) * frame_bytes
        engine_per_time = med["bare"] / duration
        rows = []
        print(f"\nN = {n}, T = {duration:g}, collisions {int(runs['bare'].attrs['collisions_total']):,}, "
              f"{args.rounds} rounds (medians)")
        for name in variants:
            over = med[name] / med["bare"] - 1
            size = stored_bytes(runs[name])
            ref = ""
            if name.startswith("online"):
                d = float(runs[name].attrs["correlator_every"])
                alone = correlator_alone(n, d, duration, seconds=1.0)
                floor = alone * 1e-6 / (engine_per_time * d)
                ref = f"correlator alone {alone:.1f} µs a sample = {floor:+.1%} of the engine per δ"
            extra = "" if name == "bare" else f"  overhead {over:+7.1%} (target <= +{TARGET_OVERHEAD:.0%})"
            print(f"{name:14s} CPU {med[name]:8.2f} s  stored {size / 1e6:9.3f} MB "
                  f"= {size / full:.1e} of full frames{extra}  {ref}")
            rows.append((name, f"{med[name]:.2f} s", "" if name == "bare" else f"{over:+.1%}",
                         f"{size / 1e6:.3f} MB = {size / full:.1e}", ref))
        print(f"full frames every 0.05: {full / 1e9:.2f} GB; engine CPU {engine_per_time * 1e6:.0f} µs per "
              f"time unit; correlator memory during a run: "
              f"{runs[f'online δ={args.every[0]:g}'].attrs['correlator_bytes'] / 1e6:.1f} MB")
        fine = runs[f"online δ={min(args.every):g}"]
        coarse = runs[f"online δ={max(args.every):g}"]
        routes = {f"online δ={min(args.every):g}": fine.gran.msd(online=True).compute(),
                  f"online δ={max(args.every):g}": coarse.gran.msd(online=True).compute(),
                  "log-frame pairs": fine.gran.msd(online=False).compute()}
        if "frames" in runs:
            routes["full frames"] = runs["frames"].gran.msd().compute()
        msd_rows = []
        for lag in LAGS:
            if lag > duration / 2:
                continue
            vals = {k: m.sel(lag=lag, method="nearest") for k, m in routes.items()}
            print(f"MSD at lag {lag:6g}: " + "  ".join(
                f"{k} {float(v):.4g} (lag {float(v['lag']):g})" for k, v in vals.items()))
            msd_rows.append([f"{lag:g}"] + [f"{float(v):.4g} (lag {float(v['lag']):g})" for v in vals.values()])
    if args.docs:
        from _docs import command_line, table, write_section

        body = (f"N = {n}, φ = 0.30, T = {duration:g}, elastic periodic event-driven gas; CPU time, "
                f"medians of {args.rounds} alternating rounds; full frames every 0.05 would be "
                f"{full / 1e9:.2f} GB. Online runs: log-spaced frames with particles, correlators "
                f"(p = 16, m = 2) every δ, energy ledger.\n\n"
                + table(["run", "CPU", f"overhead (target ≤ {TARGET_OVERHEAD:.0%})",
                         f"stored, of full frames (target ≤ {TARGET_BYTES:.0%})",
                         "reference: the correlator alone, of the engine's CPU per δ"], rows)
                + "\n\nMSD at the nearest lag each route holds:\n\n"
                + table(["lag"] + list(routes), msd_rows))
        write_section("long_runs", command_line(), body)


if __name__ == "__main__":
    main()
