"""Long runs at the cost of short ones: what the online correlators and the energy ledger cost
(not a test).

    python benchmarks/long_runs.py [--duration T] [--quick]

The scene: N = 1375 bath disks, φ = 0.30, elastic, periodic, event-driven, T = 10⁴ time units
(``--quick``: N = 153, T = 200). Runs of the same scene and seed, one after the other, CPU time
(``time.process_time``) of each, compilation excluded (a short run of each variant first):

* ``bare``: 10 log-spaced frames a decade without particles, nothing else: the engine's cost;
* ``online δ``: log-spaced frames *with* particles, ``[correlators]`` (p = 16, m = 2) sampled
  every δ = 0.05 (and δ = 0.5), ``run.energy_ledger``;
* ``frames``: every particle every 0.05, what the online route replaces; run only when T ≤ 500
  (8.8 GB at T = 10⁴: its size is computed from the frame size otherwise).

Printed: CPU seconds, the overhead of each online run over ``bare`` (target ≤ 10 %), the bytes
each stores (variables' sizes, uncompressed) against full frames every 0.05 (target ≤ 1 %), and
the MSD at lags 1, 10, 100, 1000 (those ≤ T/2) from the online correlator, from every pair of the
log-spaced frames of the same run, and from full frames when they were made.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import granxr

LAGS = (1.0, 10.0, 100.0, 1000.0)


def scene(box: float, duration: float, correlators=None, **run) -> granxr.Scene:
    spec = {"name": "long-run", "seed": 11, "system": {"box": box, "packing_fraction": 0.30},
            "run": {"equilibrate": 5.0, "duration": duration, "sample_every": 0.05, **run}}
    if correlators is not None:
        spec["correlators"] = correlators
    return granxr.Scene.model_validate(spec)


def stored_bytes(ds) -> int:
    return int(sum(v.nbytes for v in ds.variables.values()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=1e4)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    box, duration = (20.0, 200.0) if args.quick else (60.0, args.duration)
    log = {"frames": "log"}
    variants = {
        "bare": scene(box, duration, record_particles=False, **log),
        "online δ=0.05": scene(box, duration, {"every": 0.05}, energy_ledger=True, **log),
        "online δ=0.5": scene(box, duration, {"every": 0.5}, energy_ledger=True, **log),
    }
    if duration <= 500:
        variants["frames"] = scene(box, duration)
    with tempfile.TemporaryDirectory() as root:
        for sc in variants.values():  # compile every variant on a short run
            granxr.simulate(sc.with_overrides({"run.duration": 1.0, "seed": 99}), catalog=root)
        cpu, runs = {}, {}
        for name, sc in variants.items():
            t0 = time.process_time()
            runs[name] = granxr.simulate(sc, catalog=root)
            cpu[name] = time.process_time() - t0
        n = runs["bare"].sizes["particle"]
        frame_bytes = n * (2 * 8 + 2 * 8 + 2 * 4) + 8 + 8   # position, velocity, image; collisions, time
        full = (int(duration / 0.05 + 1e-9) + 1) * frame_bytes
        print(f"N = {n}, T = {duration:g}, collisions {int(runs['bare'].attrs['collisions_total']):,}")
        for name in variants:
            extra = "" if name == "bare" else f"  overhead {cpu[name] / cpu['bare'] - 1:+7.1%} (target <= +10 %)"
            print(f"{name:14s} CPU {cpu[name]:8.2f} s  stored {stored_bytes(runs[name]) / 1e6:9.3f} MB "
                  f"= {stored_bytes(runs[name]) / full:.1e} of full frames{extra}")
        print(f"full frames every 0.05: {full / 1e9:.2f} GB; correlator memory during a run: "
              f"{runs['online δ=0.05'].attrs['correlator_bytes'] / 1e6:.1f} MB")
        online = runs["online δ=0.05"]
        m_on = online.gran.msd(online=True).compute()
        m_log = online.gran.msd(online=False).compute()
        m_full = runs["frames"].gran.msd().compute() if "frames" in runs else None
        for lag in LAGS:
            if lag > duration / 2:
                continue
            row = [float(m.sel(lag=lag, method="nearest")) for m in (m_on, m_log)]
            text = f"MSD at lag {lag:6g}: online {row[0]:11.4f}  log-frame pairs {row[1]:11.4f}"
            if m_full is not None:
                full_v = float(m_full.sel(lag=lag, method="nearest"))
                text += f"  full frames {full_v:11.4f}  online/full {row[0] / full_v:.4f}"
            else:
                text += f"  online/log {row[0] / row[1]:.4f}"
            print(text)


if __name__ == "__main__":
    main()
