"""Speed, memory and accuracy of ``granxr.analyses.msd`` / ``vacf`` (run: python benchmarks/analyses.py).

Figures printed (``--quick`` shrinks every size by ~5-20x for a smoke run):

1. T = 20 000 frames x N = 1400 particles x 2 (float64, 427 MiB) written to a Zarr store with the
   catalog's chunking (time 2048, particles 128), analysed lazily (dask threads) when opened
   with the store chunks (the analysis rechunks time) and with time-contiguous dask chunks
   (``open_zarr(chunks={"time": -1, "particle": 128})``, no rechunk): wall and CPU time, peak
   traced memory (tracemalloc, separate pass) relative to the input size; in memory (numpy);
   then from the store on one thread, alternating on one core with a ``tidynamics.msd`` /
   ``tidynamics.acf`` per-particle loop in memory (loading not timed for tidynamics; the median
   of the per-pair CPU-time ratios); relative error of granxr against tidynamics and against
   direct O(T) sums at 64 lags for 8 particles; and the floor: granxr's real FFTs alone on one
   thread (same rows, same zero-padded length), the speed-up over tidynamics an analysis
   costing only those transforms would have.
2. T = 200 000 x N = 10, in memory, both on one core: granxr vs tidynamics, alternating calls
   (median of the per-pair CPU-time ratios); then granxr's wall time on all cores.
3. A sweep of 32 runs of T = 20 000 x N = 1536 (stacked along ``box``, stored as the catalog
   stores runs; 8 trajectories, each under 4 store names made of hard links, so that the 32 runs
   fit the disk and its page cache; ~30 s of msd on one worker) on a
   ``dask.distributed`` LocalCluster of 1 and of 2 single-threaded worker processes
   (:func:`granxr.cluster.local_cluster`: zarr on one thread per worker, lean monitoring), three
   rounds (order alternating): wall time and speed-up of the computation and end to end, the
   machine's load average before and after, and in the same rounds a reference: a CPU-bound job
   (FFT batches) in 1 and split over 2 processes, what the shared machine gives 2 workers.

Targets: >= 5x faster than tidynamics, peak memory <= 1.3x the input, <= 1e-10 relative error;
the sweep >= 1.8x faster on 2 workers than on 1.

``--docs`` writes the figures of the run, as tables, into docs/benchmarks.md
(``benchmarks/_docs.py``): sections ``analyses:big``, ``analyses:long`` and ``analyses:sweep``,
those of the parts that ran.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import tempfile
import time
import tracemalloc

import dask
import granxr.analyses as A
import numpy as np
import xarray as xr
from granxr.analyses import testing

TARGET_SPEEDUP, TARGET_MEMORY, TARGET_ERROR, TARGET_SWEEP = 5.0, 1.3, 1e-10, 1.8
TARGET_STORE_MSD = 10.0  # msd from a Zarr store against tidynamics in memory (issue 25)
PAIRS = 3  # alternating granxr / tidynamics pairs on one core in the big section


def make_run(T, N, seed=0, L=60.0):
    rng = np.random.default_rng(seed)
    a = np.exp(-0.05)
    v = np.empty((T, N, 2))
    v[0] = rng.normal(size=(N, 2))
    noise = np.sqrt(1 - a * a)
    for t in range(1, T):  # OU velocities: decorrelate over ~20 frames like a dense gas
        v[t] = a * v[t - 1] + noise * rng.normal(size=(N, 2))
    u = rng.uniform(0, L, (1, N, 2)) + np.cumsum(v, 0) * 0.01
    image = np.floor(u / L).astype(np.int32)
    return testing.stationary(u - image * L, v, image=image, dt=0.01, box=L, boundary="periodic",
                              collisions=np.arange(T) * 7, seed=seed)


def timed(f, *args):
    w0, c0 = time.perf_counter(), time.process_time()
    out = f(*args)
    return out, time.perf_counter() - w0, time.process_time() - c0


def peak_traced(f):
    tracemalloc.start()
    tracemalloc.reset_peak()
    out = f()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return out, peak


def tidy_msd(x):
    import tidynamics

    return np.mean([tidynamics.msd(x[:, p]) for p in range(x.shape[1])], axis=0)


def tidy_vacf(v):
    import tidynamics

    acf = np.mean([tidynamics.acf(v[:, p]) for p in range(v.shape[1])], axis=0)
    m2 = (v.reshape(-1, 2).mean(0) ** 2).sum()
    return (acf - m2) / (acf[0] - m2)


def fft_floor(T, N, D=2, repeat=3):
    """CPU seconds of the msd's real FFTs alone, on one thread: N particles' D rows of T samples,
    zero-padded to granxr's transform length and transformed in its batches into its reused
    buffers (median of ``repeat``).  The part of the one-thread msd no other pass can remove: the
    speed-up over tidynamics of an msd that cost only these transforms."""
    from granxr.analyses import _kernels as K

    n = K._nfft(T)
    b = K._batch(N, D, n)
    buf = np.zeros((b, D, n))
    buf[..., :T] = np.random.default_rng(0).normal(size=(b, D, T))
    F = np.empty((b, D, n // 2 + 1), dtype=np.complex128)

    def transforms():
        for s in range(0, N, b):
            m = min(b, N - s)
            K._rfft_into(buf[:m], F[:m], 1)

    transforms()
    return float(np.median([timed(transforms)[2] for _ in range(repeat)]))


def direct_msd(x, lags):
    return np.array([((x[k:] - x[: x.shape[0] - k]) ** 2).sum(-1).mean() if k else 0.0 for k in lags])


def rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    scale = np.abs(b)
    ok = scale > 0
    return float(np.max(np.abs(a[ok] - b[ok]) / scale[ok]))


def write_like_catalog(ds, path):
    """Store ``ds`` as the catalog writer stores runs (:func:`granxr.catalog.store_encoding`:
    time chunks of 2048 frames here, particles of 128, floats uncompressed); ``Catalog.open``
    then reads time whole."""
    from granxr.catalog import store_encoding

    ds.to_zarr(path, encoding=store_encoding(ds, "time", 2048), zarr_format=3, consolidated=False)


def section_big(T, N, workdir):
    print(f"\n== {T} frames x {N} particles x 2 float64 from Zarr ==")
    ds = make_run(T, N)
    path = os.path.join(workdir, "big.zarr")
    write_like_catalog(ds, path)
    nbytes = ds["position"].nbytes
    print(f"input position array: {nbytes / 2**20:.0f} MiB; store chunks (time 2048, particle 128), "
          "floats uncompressed as the catalog writes them")
    del ds
    results = {}
    cpu_of = {}
    res = {"T": T, "N": N, "nbytes": nbytes, "lazy": {}, "eager": {}, "tidy": {}}
    for how, chunks in (("store chunks", {}), ("catalog chunks", {"time": -1, "particle": 128})):
        lazy = xr.open_zarr(path, chunks=chunks, consolidated=False)
        for name, f in (("msd", A.msd), ("vacf", A.vacf)):
            with dask.config.set(scheduler="threads"):
                out, wall, cpu = timed(lambda: f(lazy).compute())
                _, peak = peak_traced(lambda: f(lazy).compute())
            results[name] = out.values
            cpu_of[(name, how)] = cpu
            print(f"granxr {name:5s} from Zarr, {how:22s}: wall {wall:6.2f} s  cpu {cpu:6.2f} s  "
                  f"peak traced {peak / 2**20:5.0f} MiB = {peak / nbytes:.2f} x input")
            res["lazy"][(name, how)] = (wall, cpu, peak / nbytes)
    eager = xr.open_zarr(path, consolidated=False).load()
    for name, f in (("msd", A.msd), ("vacf", A.vacf)):
        out, wall, cpu = timed(lambda: f(eager).values)
        cpu_of[(name, "memory")] = cpu
        lazy_eager = np.nanmax(np.abs(out - results[name])) / np.nanmax(np.abs(out))
        print(f"granxr {name:5s} in memory (numpy){'':13s}: wall {wall:6.2f} s  cpu {cpu:6.2f} s  "
              f"max |lazy - eager| / max = {lazy_eager:.1e}")
        res["eager"][name] = (wall, cpu, lazy_eager)
    x = (eager["position"] + eager["image"] * 60.0).values
    v = eager["velocity"].values
    del eager
    # granxr from the store on one thread (dask's synchronous scheduler) and the reference,
    # alternating on one core: the reference's own setting, and the threaded CPU above includes
    # what two threads lose to each other on a 2-core host; the speed-up is the median of the
    # per-pair ratios, as the shared machine's speed drifts over a minute
    res["sync"], res["pairs"] = {}, PAIRS
    lazy = xr.open_zarr(path, chunks={"time": -1, "particle": 128}, consolidated=False)
    allowed = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {max(allowed)})
    try:
        res["fft"] = fft_floor(T, N)
        for name, f, tf, arr in (("msd", A.msd, tidy_msd, x), ("vacf", A.vacf, tidy_vacf, v)):
            mine, ref_runs = [], []
            with dask.config.set(scheduler="synchronous"):
                f(lazy).compute()
                for _ in range(PAIRS):
                    mine.append(timed(lambda: f(lazy).compute())[1:])
                    ref, *wc = timed(tf, arr)
                    ref_runs.append(wc)
            ratio = [r[1] / m[1] for m, r in zip(mine, ref_runs)]
            (wall, one), (twall, cpu) = np.median(mine, axis=0), np.median(ref_runs, axis=0)
            res["sync"][name] = (wall, one)
            g = results[name]
            print(f"granxr {name:5s} from Zarr, catalog chunks, one thread: wall {wall:6.2f} s  "
                  f"cpu {one:6.2f} s (median of {PAIRS})")
            print(f"tidynamics {name:5s} loop: wall {twall:6.2f} s  cpu {cpu:6.2f} s (median of {PAIRS})  "
                  f"rel. diff granxr vs tidynamics (lags 1..T/2): {rel(g[1:T // 2], ref[1:T // 2]):.2e}")
            print(f"  speed-up {name} (cpu, same run): {cpu / cpu_of[(name, 'memory')]:.1f}x in memory, "
                  f"{cpu / cpu_of[(name, 'catalog chunks')]:.1f}x granxr from Zarr (threads) vs "
                  f"tidynamics in memory; on one core {np.median(ratio):.1f}x (pairs {min(ratio):.1f}-"
                  f"{max(ratio):.1f}x)")
            res["tidy"][name] = (twall, cpu, rel(g[1:T // 2], ref[1:T // 2]), cpu / cpu_of[(name, "memory")],
                                 cpu / cpu_of[(name, "catalog chunks")], float(np.median(ratio)),
                                 cpu / res["fft"], min(ratio), max(ratio))
            print(f"  {name} costing only granxr's FFTs would be {cpu / res['fft']:.1f}x tidynamics "
                  f"(the FFTs alone: cpu {res['fft']:.2f} s, {res['fft'] / one:.0%} of granxr's {name})")
    finally:
        os.sched_setaffinity(0, allowed)
    lags = np.unique(np.geomspace(1, T - 1, 64).astype(int))
    sub = x[:, :8]
    ref = direct_msd(sub, lags)
    mine = A.msd(xr.open_zarr(path, consolidated=False).isel(particle=slice(0, 8))).values[lags]
    print(f"rel. error vs direct sums (8 particles, {lags.size} lags up to T-1): {rel(mine, ref):.2e}")
    res.update(direct=rel(mine, ref), nlags=lags.size)
    return res


def section_long(T, N, repeat=7):
    print(f"\n== {T} frames x {N} particles, in memory, both on one core (a warm-up, then "
          f"{repeat} alternating granxr / tidynamics calls: the speed-up is the median of the "
          "per-pair CPU-time ratios, as the shared machine's memory bandwidth drifts between "
          "calls) ==")
    allowed = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {max(allowed)})  # granxr then uses one thread (its affinity)
    try:
        res = {"T": T, "N": N, "repeat": repeat, "one": _long(T, N, repeat), "all": {},
               "cores": len(allowed)}
    finally:
        os.sched_setaffinity(0, allowed)
    ds = make_run(T, N, seed=1)
    for name, f in (("msd", A.msd), ("vacf", A.vacf)):
        f(ds).values
        walls = [timed(lambda: f(ds).values)[1] for _ in range(5)]
        print(f"{name:5s}: granxr wall on all {len(allowed)} cores (threads share the particles): "
              f"{np.median(walls):.2f} s (median of 5)")
        res["all"][name] = float(np.median(walls))
    return res


def _long(T, N, repeat):
    ds = make_run(T, N, seed=1)
    x = (ds["position"] + ds["image"] * 60.0).values
    res = {}
    for name, f, tf, arr in (("msd", A.msd, tidy_msd, x), ("vacf", A.vacf, tidy_vacf, ds["velocity"].values)):
        out, ref = f(ds).values, tf(arr)
        g, t = [], []
        for _ in range(repeat):
            g.append(timed(lambda: f(ds).values))
            t.append(timed(tf, arr))
        wall, cpu = np.median([r[1] for r in g]), np.median([r[2] for r in g])
        twall, tcpu = np.median([r[1] for r in t]), np.median([r[2] for r in t])
        ratios = np.array([b[2] / a[2] for a, b in zip(g, t)])
        ratio, lo, hi = np.median(ratios), ratios.min(), ratios.max()
        print(f"{name:5s}: granxr wall {wall:5.2f} s cpu {cpu:5.2f} s | tidynamics wall {twall:5.2f} s "
              f"cpu {tcpu:5.2f} s | speed-up (cpu) {ratio:4.1f}x (range {lo:.1f}-{hi:.1f}) | "
              f"rel. diff {rel(out[1:T // 2], ref[1:T // 2]):.1e}")
        res[name] = (wall, cpu, twall, tcpu, ratio, lo, hi, rel(out[1:T // 2], ref[1:T // 2]))
    return res


def _fft_work(units):
    """``units`` real FFTs of 52 zero-padded rows of 40 000 points (~10 ms each, the sweep's kernel
    tasks' largest part): CPU time of a process, for :func:`reference_speedup`."""
    import scipy.fft as sfft

    a = np.zeros((52, 40_000))
    a[:, :20_000] = np.random.default_rng(0).normal(size=(52, 20_000))
    for _ in range(units):
        sfft.rfft(a, axis=-1)
    return units


def reference_speedup(units=300):
    """Wall time of ``units`` FFT batches in 1 process and split over 2 processes: what 2 cores
    give a CPU-bound job on this machine at the moment (the other loads included)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    walls = {}
    for n in (1, 2):
        with ProcessPoolExecutor(n, mp_context=mp.get_context("spawn")) as ex:
            list(ex.map(_fft_work, [1] * n))  # start the processes, import scipy
            w0 = time.perf_counter()
            list(ex.map(_fft_work, [units // n] * n))
            walls[n] = time.perf_counter() - w0
    return walls[1], walls[2]


def section_sweep(T, N, workdir, rounds=3, distinct=8, names=4):
    from granxr.cluster import local_cluster

    m = distinct * names
    print(f"\n== sweep of {m} runs ({T} x {N}, stored as the catalog stores runs: {distinct} trajectories, "
          f"each under {names} store names, hard links) on "
          f"dask.distributed: {rounds} rounds of a fresh granxr.cluster.local_cluster of 1 and "
          "of 2 single-threaded worker processes (order alternating); the speed-up is the median of the per-round "
          f"wall-time ratios, of the computation (workers) and end to end (+ opening the {m} stores "
          "and building the graph in the client) ==")
    paths = []
    for i in range(distinct):
        p = os.path.join(workdir, f"run{i}.zarr")
        write_like_catalog(make_run(T, N, seed=10 + i).drop_vars("species"), p)
        paths.append(p)
    for k in range(1, names):  # the same files under other store names: distinct runs to dask
        for i in range(distinct):
            q = os.path.join(workdir, f"run{i}-{k}.zarr")
            shutil.copytree(paths[i], q, copy_function=os.link)
            paths.append(q)

    def sweep():
        runs = [xr.open_zarr(p, chunks={"time": -1, "particle": 128}, consolidated=False)
                for p in paths]
        return xr.concat(runs, "box", coords="minimal", compat="override").assign_coords(box=np.arange(float(m)))

    load0 = os.getloadavg()
    walls = {1: [], 2: []}
    builds = {1: [], 2: []}
    busy = {1: [], 2: []}
    outs = {}
    refs = []
    for r in range(rounds):
        refs.append(reference_speedup())
        for n in ((1, 2) if r % 2 == 0 else (2, 1)):  # alternating order: the machine drifts
            with local_cluster(n) as client:  # lean monitoring, zarr on one thread per worker
                A.msd(sweep().isel(box=slice(0, n))).compute()  # warm-up: imports, numba cache
                cpu0 = client.run(time.process_time)
                lazy, build, _ = timed(lambda: A.msd(sweep()))
                outs[n], wall, _ = timed(lambda: lazy.compute().values)
                cpu1 = client.run(time.process_time)
            walls[n].append(wall)
            builds[n].append(build)
            busy[n].append(sum(cpu1[w] - cpu0[w] for w in cpu0))
    load1 = os.getloadavg()
    res = {"T": T, "N": N, "rounds": rounds, "workers": {}, "speedup": {}, "runs": m, "distinct": distinct,
           "names": names, "load": (load0, load1)}
    print(f"load average (1, 5, 15 min) before: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, "
          f"after: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    for n in (1, 2):
        w, b = np.median(walls[n]), np.median(busy[n])
        res["workers"][n] = (w, min(walls[n]), max(walls[n]), b, b / (n * w), np.median(builds[n]))
        print(f"{n} worker(s): msd of the sweep (dims box, lag) computed in {w:.2f} s wall (median; "
              f"range {min(walls[n]):.2f}-{max(walls[n]):.2f}), workers' CPU {b:.2f} s (parallel "
              f"efficiency {b / (n * w):.0%}); opening + graph {np.median(builds[n]):.2f} s")
    for what, r in (("computation", np.array(walls[1]) / np.array(walls[2])),
                    ("end to end", (np.add(walls[1], builds[1])) / np.add(walls[2], builds[2]))):
        print(f"speed-up 2 vs 1 worker, {what}: {np.median(r):.2f}x (range {r.min():.2f}-{r.max():.2f})")
        res["speedup"][what] = (np.median(r), r.min(), r.max())
    ref = np.array([a / b for a, b in refs])
    res["reference"] = (float(np.median(ref)), float(ref.min()), float(ref.max()))
    print(f"reference, a CPU-bound job (FFTs) in 1 vs 2 processes, same rounds: {np.median(ref):.2f}x "
          f"(range {ref.min():.2f}-{ref.max():.2f})")
    res["equal"] = bool(np.allclose(outs[1], outs[2], rtol=1e-12))
    print(f"results equal: {res['equal']}")
    return res


def _x(x):
    return f"{x:.1f}×"


def docs_big(r):
    from _docs import table

    T, N = r["T"], r["N"]
    rows = []
    for how, label in (("store chunks", "store chunks (time 2048)"),
                       ("catalog chunks", "time-contiguous chunks, as `Catalog.open` reads")):
        rows.append((f"granxr from the Zarr store, {label}: wall / CPU s",
                     *(f"{r['lazy'][(m, how)][0]:.2f} / {r['lazy'][(m, how)][1]:.2f}" for m in ("msd", "vacf")), ""))
    rows.append((f"granxr from the store, time-contiguous chunks, one thread (median of {r['pairs']}): wall / CPU s",
                 *(f"{r['sync'][m][0]:.2f} / {r['sync'][m][1]:.2f}" for m in ("msd", "vacf")), ""))
    rows.append(("granxr in memory (numpy): wall / CPU s",
                 *(f"{r['eager'][m][0]:.2f} / {r['eager'][m][1]:.2f}" for m in ("msd", "vacf")), ""))
    rows.append((f"tidynamics per-particle loop in memory, one thread (median of {r['pairs']}): wall / CPU s",
                 *(f"{r['tidy'][m][0]:.2f} / {r['tidy'][m][1]:.2f}" for m in ("msd", "vacf")), ""))
    rows.append(("CPU speed-up vs tidynamics, granxr in memory", *(_x(r["tidy"][m][3]) for m in ("msd", "vacf")),
                 f"≥ {TARGET_SPEEDUP:g}×"))
    rows.append(("CPU speed-up vs tidynamics in memory, granxr from the store (time-contiguous chunks)",
                 *(_x(r["tidy"][m][4]) for m in ("msd", "vacf")),
                 f"msd ≥ {TARGET_STORE_MSD:g}×, vacf ≥ {TARGET_SPEEDUP:g}×"))
    rows.append((f"the same on one core, alternating with the reference (the reference's setting): "
                 f"median (range) of {r['pairs']} pairs",
                 *(f"{r['tidy'][m][5]:.1f}× ({r['tidy'][m][7]:.1f}–{r['tidy'][m][8]:.1f})" for m in ("msd", "vacf")),
                 f"msd ≥ {TARGET_STORE_MSD:g}×"))
    rows.append((f"granxr's real FFTs alone, one thread: {r['fft']:.2f} CPU s "
                 f"({r['fft'] / r['sync']['msd'][1]:.0%} of msd's); tidynamics / that",
                 *(_x(r["tidy"][m][6]) for m in ("msd", "vacf")), "the ceiling with these transforms"))
    for how, label in (("store chunks", "store chunks"), ("catalog chunks", "time-contiguous chunks")):
        rows.append((f"peak traced memory / input, from the store ({label})",
                     *(f"{r['lazy'][(m, how)][2]:.2f}" for m in ("msd", "vacf")), f"≤ {TARGET_MEMORY:g}"))
    rows.append(("relative difference vs tidynamics (lags 1 … T/2)",
                 *(f"{r['tidy'][m][2]:.1e}" for m in ("msd", "vacf")), ""))
    rows.append((f"relative error vs direct sums (8 particles, {r['nlags']} lags up to T − 1)",
                 f"{r['direct']:.1e}", "", f"≤ {TARGET_ERROR:g}"))
    rows.append(("max |lazy − eager| / max", *(f"{r['eager'][m][2]:.1e}" for m in ("msd", "vacf")), ""))
    return (f"`msd()` / `vacf()` on T = {T:,} frames × N = {N:,} particles × 2 float64 "
            f"({r['nbytes'] / 2**20:.0f} MiB of positions) stored as the catalog stores runs, against a "
            "tidynamics per-particle loop in the same run (its loading not timed); the lazy runs on dask "
            "threads, both cores:\n\n" + table(["", "msd", "vacf", "target"], rows))


def docs_long(r):
    from _docs import table

    one = r["one"]
    rows = [("granxr, one core: wall / CPU s (median)", *(f"{one[m][0]:.2f} / {one[m][1]:.2f}" for m in ("msd", "vacf")), ""),
            ("tidynamics, one core: wall / CPU s (median)",
             *(f"{one[m][2]:.2f} / {one[m][3]:.2f}" for m in ("msd", "vacf")), ""),
            (f"CPU speed-up: median of {r['repeat']} alternating pairs (range)",
             *(f"{one[m][4]:.1f}× ({one[m][5]:.1f}–{one[m][6]:.1f})" for m in ("msd", "vacf")),
             f"≥ {TARGET_SPEEDUP:g}×"),
            ("relative difference vs tidynamics (lags 1 … T/2)", *(f"{one[m][7]:.1e}" for m in ("msd", "vacf")), ""),
            (f"granxr wall time on all {r['cores']} cores (threads share the particles; median of 5)",
             *(f"{r['all'][m]:.2f} s" for m in ("msd", "vacf")), "")]
    return (f"A long run in memory: T = {r['T']:,} frames × N = {r['N']} particles, granxr and tidynamics "
            "alternating on one core:\n\n" + table(["", "msd", "vacf", "target"], rows))


def docs_sweep(r):
    from _docs import table

    w = r["workers"]
    rows = [(f"{n} worker{'s' if n > 1 else ''}", f"{w[n][0]:.2f} ({w[n][1]:.2f}–{w[n][2]:.2f})",
             f"{w[n][3]:.2f}", f"{w[n][4]:.0%}", f"{w[n][5]:.2f}") for n in (1, 2)]
    sp = r["speedup"]
    srows = [(what, f"{sp[what][0]:.2f}×", f"{sp[what][1]:.2f}–{sp[what][2]:.2f}×",
              f"≥ {TARGET_SWEEP:g}×" if what == "computation" else "") for what in ("computation", "end to end")]
    rf = r["reference"]
    srows.append(("reference: FFT batches in 1 vs 2 processes, in the same rounds (what the machine "
                  "gave a CPU-bound job)", f"{rf[0]:.2f}×", f"{rf[1]:.2f}–{rf[2]:.2f}×", ""))
    l0, l1 = r["load"]
    return (f"`msd()` of a sweep of {r['runs']} runs of T = {r['T']:,} × N = {r['N']} (stacked along `box`, "
            f"stored as the catalog stores runs: {r['distinct']} trajectories, each under {r['names']} store "
            f"names as hard links, so that they fit the disk and its page cache) on "
            f"`granxr.cluster.local_cluster` of 1 and of 2 single-threaded worker "
            f"processes, {r['rounds']} rounds in alternating order; results equal on 1 and 2 workers: "
            f"{'yes' if r['equal'] else 'NO'}. The machine's load average (1 / 5 / 15 min) was "
            f"{l0[0]:.2f} / {l0[1]:.2f} / {l0[2]:.2f} before and {l1[0]:.2f} / {l1[1]:.2f} / {l1[2]:.2f} "
            "after (2 cores: above ~1, other processes took CPU time from the workers):\n\n" +
            table(["", "computation, wall s: median (range)", "workers' CPU s", "parallel efficiency",
                   "opening the stores + building the graph, s"], rows) + "\n\n" +
            table(["speed-up, 2 vs 1 workers", "median", "range", "target"], srows))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (smoke run)")
    ap.add_argument("--no-sweep", action="store_true", help="skip the distributed sweep")
    ap.add_argument("--only", choices=("big", "long", "sweep"), help="run one section")
    ap.add_argument("--docs", action="store_true", help="write the tables into docs/benchmarks.md")
    args = ap.parse_args(argv)
    big = (4000, 280) if args.quick else (20_000, 1400)
    long = (40_000, 10) if args.quick else (200_000, 10)
    sweep = (2000, 128) if args.quick else (20_000, 1536)
    workdir = tempfile.mkdtemp(prefix="granxr-bench-")
    run = {"big", "long", "sweep"} if args.only is None else {args.only}
    if args.no_sweep:
        run.discard("sweep")
    out = {}
    try:
        if "big" in run:
            out["big"] = section_big(*big, workdir)
        if "long" in run:
            out["long"] = section_long(*long)
        if "sweep" in run:
            out["sweep"] = section_sweep(*sweep, workdir)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"\nmax RSS of the benchmark process (includes the tidynamics copies): {rss:.0f} MiB")
    if args.docs:
        from _docs import command_line, write_section

        quick = "Quick sizes (--quick). " if args.quick else ""
        for part, doc in (("big", docs_big), ("long", docs_long), ("sweep", docs_sweep)):
            if part in out:
                body = quick + doc(out[part])
                if part == "big":
                    body += f"\n\nMax RSS of the whole benchmark process (the tidynamics copies included): {rss:.0f} MiB."
                write_section(f"analyses:{part}", command_line(), body)


if __name__ == "__main__":
    main()
