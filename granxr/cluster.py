"""A ``dask.distributed`` LocalCluster set up for granxr's work: CPU-bound numba and FFT tasks.

    from granxr.cluster import local_cluster
    with local_cluster() as client:          # one single-threaded worker process per core
        msd = cat.open_sweep(boundary=["periodic", "reflecting"]).gran.msd().compute()

Contract: :func:`local_cluster` returns a connected :class:`distributed.Client` that owns its
cluster (``close()`` or the ``with`` exit shuts both down); ``n_workers`` single-threaded worker
processes (default: the cores of this process's CPU affinity); extra keyword arguments go to
:class:`distributed.LocalCluster`.  :func:`run_sweep <granxr.sweep.run_sweep>` and the
benchmarks use it; any other cluster works too (analyses are plain dask graphs).

What it changes from a default ``LocalCluster`` and why (measured on 2 cores, msd of an
8-run sweep, ``python benchmarks/analyses.py --only sweep``):

* workers' statistical profiler off (``distributed.worker.profile.enabled``): it samples every
  thread's Python stack every 10 ms, ~10 % of a busy worker's CPU here;
* the event-loop tick (20 ms -> 1 s), system monitor (0.5 s -> 2 s) and nanny memory monitor
  (0.1 s -> 1 s) intervals relaxed: with them the scheduler, client and nannies took ~0.7 s of
  CPU per 6 s of computing, on the same cores as the workers (0.25 s relaxed);
* glibc's mmap threshold at its maximum, 32 MiB (``MALLOC_MMAP_THRESHOLD_``): dask sets
  ``MALLOC_TRIM_THRESHOLD_`` for its workers, which turns glibc's adaptive threshold off, so
  every buffer above 128 KiB (zarr chunk reads, FFT work buffers) was a fresh ``mmap`` whose
  pages the kernel faults in and zeroes on first touch: 1.27 M page faults per sweep, 0.40 M
  with the threshold raised, and ~20 % less worker CPU;
* glibc's trim threshold 256 MiB instead of dask's 64 KiB (``MALLOC_TRIM_THRESHOLD_``): with
  64 KiB, the memory a task frees at the top of the heap goes back to the kernel and the next
  task faults it in again (~10 k page faults per 128-particle msd task, ~1 k at 256 MiB);
  the workers' CPU per sweep fell another 10-15 %.  A worker keeps at most 256 MiB of free
  heap, well below its memory limit;
* Zarr's decoding thread pool limited to one thread per worker (:class:`SingleThreadZarr`):
  zarr (v3) decodes chunks in its own pool of ``cpu_count + 4`` threads, so a
  "single-threaded" worker would decode on every core and compete with the others.

The dashboard's profile page is empty as a consequence; pass ``profile=True`` to keep it.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Any

from distributed import Client
from distributed.diagnostics.plugin import WorkerPlugin

from granxr._host import cores

#: dask config for the cluster's scheduler, nannies and workers (set while they start)
LEAN_CONFIG: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
}


#: environment of the worker processes (on top of dask's ``distributed.nanny.pre-spawn-environ``)
WORKER_ENVIRON: dict[str, Any] = {"MALLOC_MMAP_THRESHOLD_": 32 << 20, "MALLOC_TRIM_THRESHOLD_": 256 << 20}


class SingleThreadZarr(WorkerPlugin):
    """Worker plugin: zarr decodes in one thread in each worker (see module docs)."""

    name = "granxr-single-thread-zarr"

    def setup(self, worker):
        import zarr

        zarr.config.set({"threading.max_workers": 1})


@contextlib.contextmanager
def _workers_ignore_ctrl_c():
    """Start processes with SIGINT ignored (a disposition they keep across exec, and Python keeps
    for an ignored SIGINT): Ctrl-C then reaches only this process, which stops the sweep and
    closes the cluster, instead of every worker printing its traceback."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def local_cluster(n_workers: int | None = None, profile: bool = False, dashboard: bool = False,
                  **kwargs) -> Client:
    """A Client on a new LocalCluster (closed with the client) of ``n_workers`` single-threaded
    worker processes, which ignore Ctrl-C (the caller handles it); ``profile=True`` keeps the
    workers' profiler, ``dashboard=True`` serves the dashboard on a free port."""
    import dask

    config = dict(LEAN_CONFIG)
    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
    environ.update(WORKER_ENVIRON)
    config["distributed.nanny.pre-spawn-environ"] = environ
    if profile:
        del config["distributed.worker.profile.enabled"]
    kwargs.setdefault("threads_per_worker", 1)
    kwargs.setdefault("processes", True)
    kwargs.setdefault("dashboard_address", ":0" if dashboard else None)
    with dask.config.set(config), _workers_ignore_ctrl_c():
        client = Client(n_workers=n_workers or cores(), **kwargs)  # owns its LocalCluster
    try:
        client.register_plugin(SingleThreadZarr())
    except BaseException:
        client.close()
        raise
    return client
