"""Long runs at the cost of short ones: what the online correlators and the energy ledger cost
(not a test).

    python benchmarks/long_runs.py [--duration T] [--quick]

The scene: N = 1375 bath disks, φ = 0.30, elastic, periodic, event-driven (``--quick``: N = 153,
T = 200). Three runs of the same trajectory (same scene and seed), one after the other, CPU time
(``time.process_time``) of each, compilation excluded (a short warm-up run of each variant first):

* ``bare``: log-spaced frames (10 a decade) without particles, no correlators, no ledger: the
  engine's own cost;
* ``online``: the same with ``[correlators]`` (δ = 0.05, p = 16, m = 2) and ``run.energy_ledger``;
* ``frames``: full frames every 0.05 (positions, velocities, images), no correlators: the
  storage the online route replaces (skipped above T = 2000: 8.8 GB at T = 10⁴; its size is
  then extrapolated from the frame size).

Printed: CPU seconds of each, the overhead of ``online`` over ``bare`` (target ≤ 10 %), bytes
stored by each (the sum of the variables' sizes as stored, uncompressed), and the MSD of the
online route against the MSD from full frames at lags 1, 10, 100, 1000 (those below T/2, when
the frames run was made).
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

import granxr


def scene(n_box: float, duration: float, **run) -> granxr.Scene:
    return granxr.Scene.model_validate({
        "name": "long-run", "seed": 11, "system": {"box": n_box, "packing_fraction": 0.30},
        "run": {"equilibrate": 5.0, "duration": duration, "sample_every": 0.05, **run}})


def timed(sc: granxr.Scene, root: str) -> tuple[float, object]:
    t0 = time.process_time()
    ds = granxr.simulate(sc, catalog=root)
    return time.process_time() - t0, ds


def stored_bytes(ds) -> int:
    return int(sum(v.nbytes for v in ds.variables.values()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=1e4)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    box, duration = (20.0, 200.0) if args.quick else (60.0, args.duration)
    log = {"frames": "log", "record_particles": False}
    variants = {
        "bare": scene(box, duration, **log).model_dump(),
        "online": {**scene(box, duration, **log, energy_ledger=True).model_dump(exclude_none=True),
                   "correlators": {}},
    }
    with tempfile.TemporaryDirectory() as root:
        for name, spec in variants.items():  # compile each variant on a short run
            short = granxr.Scene.model_validate(spec).with_overrides({"run.duration": 1.0, "seed": 99})
            granxr.simulate(short, catalog=root)
        cpu, runs = {}, {}
        for name, spec in variants.items():
            cpu[name], runs[name] = timed(granxr.Scene.model_validate(spec), root)
            print(f"{name:7s} CPU {cpu[name]:8.2f} s   stored {stored_bytes(runs[name]) / 1e3:10.1f} kB", flush=True)
        n = runs["bare"].sizes["particle"]
        frame_bytes = n * 2 * 8 * 2 + n * 2 * 4 + 8 + 8  # position, velocity, image, collisions, time
        full_bytes = (int(duration / 0.05) + 1) * frame_bytes
        print(f"overhead of the correlators and the ledger: {cpu['online'] / cpu['bare'] - 1:+.1%} "
              f"(target <= +10 %)")
        print(f"online run stores {stored_bytes(runs['online']) / full_bytes:.2e} of full frames every 0.05 "
              f"({full_bytes / 1e9:.2f} GB; target <= 1e-2)")
        print(f"correlator memory during the run: {runs['online'].attrs['correlator_bytes'] / 1e6:.1f} MB")
        if duration <= 2000:
            cpu["frames"], runs["frames"] = timed(scene(box, duration), root)
            print(f"frames  CPU {cpu['frames']:8.2f} s   stored {stored_bytes(runs['frames']) / 1e6:10.1f} MB")
            m_f = runs["frames"].gran.msd().compute()
            m_o = runs["online"].gran.msd().compute()
            for lag in (1.0, 10.0, 100.0, 1000.0):
                if lag > duration / 2:
                    continue
                a, b = float(m_o.sel(lag=lag, method="nearest")), float(m_f.sel(lag=lag, method="nearest"))
                print(f"MSD at lag {lag:6g}: online {a:10.4f}  frames {b:10.4f}  ratio {a / b:.4f}")
        else:
            m_o = runs["online"].gran.msd().compute()
            for lag in (1.0, 10.0, 100.0, 1000.0):
                print(f"MSD at lag {lag:6g}: online {float(m_o.sel(lag=lag, method='nearest')):10.4f}")


if __name__ == "__main__":
    main()
