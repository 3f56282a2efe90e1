"""Small, deterministic configurations for engine tests and benchmarks.

:func:`lattice_config` returns a jittered square lattice of equal disks in a periodic box of the
requested packing fraction, with Maxwellian velocities of zero total momentum:
``pos`` (N, 2), ``vel`` (N, 2), ``L``; N = n_side². :func:`make_engine` builds any engine of the
common engine API on it with equal radii and masses; :func:`cross` is the 2D cross product of
(..., 2) arrays; :func:`enskog_rate` the Enskog collision rate and :func:`haff_cooling` a free
cooling run against Haff's law; :func:`one_line` checks that an error is one line holding
given words.
"""

from __future__ import annotations

import math

import numpy as np


def lattice_config(n_side, phi, radius=0.5, seed=0, jitter=0.9, temperature=1.0, mass=1.0):
    """Jittered square lattice at packing fraction ``phi``; velocities with variance T/m per
    component and zero mean. Returns (pos, vel, L)."""
    rng = np.random.default_rng(seed)
    n = n_side * n_side
    L = math.sqrt(n * math.pi * radius ** 2 / phi)
    a = L / n_side
    g = (np.arange(n_side) + 0.5) * a
    X, Y = np.meshgrid(g, g)
    pos = np.c_[X.ravel(), Y.ravel()]
    pos += rng.uniform(-1, 1, pos.shape) * jitter * (a - 2 * radius) / 2
    vel = rng.normal(scale=math.sqrt(temperature / mass), size=pos.shape)
    vel -= vel.mean(0)
    return pos, vel, L


def pin_one_core(which: int = -1) -> None:
    """Pin this process to one allowed core (``which``-th of them, default the last; environment
    ``GRANXR_BENCH_CPU`` overrides with a core number), so CPU times of benchmarks compare."""
    import os

    try:
        cpu = int(os.environ.get("GRANXR_BENCH_CPU", sorted(os.sched_getaffinity(0))[which]))
        os.sched_setaffinity(0, {cpu})
    except (AttributeError, OSError, ValueError):
        pass


def make_engine(engine_cls, pos, vel, L, boundary="periodic", radius=0.5, mass=1.0, **kw):
    """``engine_cls`` on (pos, vel) with equal radii and masses."""
    n = len(pos)
    return engine_cls(position=pos, velocity=vel, radius=np.broadcast_to(radius, (n,)).copy(),
                      mass=np.broadcast_to(mass, (n,)).copy(), box=L, boundary=boundary, **kw)


def cross(a, b):
    """z component of a x b for (..., 2) arrays: (...,)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def enskog_rate(phi, T, sigma=1.0, m=1.0):
    """Enskog collisions per particle per unit time of equal disks of diameter ``sigma``."""
    from granxr import theory

    n = theory.number_density(phi, sigma / 2)
    return float(theory.enskog_rate(n, sigma, theory.chi_henderson(phi), T, m))


def haff_cooling(make, phi, restitution, seeds, relax, n_side=20):
    """Homogeneous cooling of ``n_side``² disks at ``phi`` against Haff's law, one run a seed.

    ``make(pos, vel, L, **kw)`` builds an engine of the common API. Each run relaxes the lattice
    elastically for ``relax`` time units, rescales the velocities to T = 1 with zero mean, then
    cools with ``normal_restitution=restitution``; T(t) / T_Haff(t) = T(t) (1 + t/t0)² is taken
    at t = t0/4 and t0/2, with t0 = 4 / ((1 - e_n²) ω_E(T = 1)) (2D).
    Returns (mean ratio (2,), its standard error (2,), mean T(t0/2)/T(0))."""
    ratios, cooled = [], []
    for seed in seeds:
        pos, vel, L = lattice_config(n_side, phi, seed=seed)
        el = make(pos, vel, L)
        el.run_until(relax)
        st = el.state()
        v = st["velocity"] - st["velocity"].mean(0)
        v /= np.sqrt(np.mean(v ** 2))
        e = make(st["position"], v, L, normal_restitution=restitution)
        t0 = 4.0 / ((1 - restitution ** 2) * enskog_rate(phi, 1.0))
        ts = np.array([0.0, 0.25, 0.5]) * t0
        T = np.mean(e.sample(e.time + ts)["velocity"] ** 2, axis=(1, 2))
        ratios.append(T[1:] * (1 + ts[1:] / t0) ** 2)
        cooled.append(T[2] / T[0])
    r = np.array(ratios)
    return r.mean(0), r.std(0, ddof=1) / math.sqrt(len(r)), float(np.mean(cooled))


_COMPILE_SNIPPET = """
import time
t0 = time.perf_counter()
from {module} import Engine
e = Engine(position=[[2.0, 2.0], [6.0, 6.0]], velocity=[[1.0, 0.3], [-0.2, 0.5]],
           radius=[0.5, 0.5], mass=[1.0, 1.0], box=10.0, boundary="periodic")
e.run_until({run_time})
print(time.perf_counter() - t0)
"""


def compile_times(module: str, run_time: float) -> list[float]:
    """Wall seconds to import ``module`` and run its elastic periodic Engine briefly in a fresh
    process: [cold numba cache, warm cache] (a private cache directory)."""
    import os
    import subprocess
    import sys
    import tempfile

    code = _COMPILE_SNIPPET.format(module=module, run_time=run_time)
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        out = []
        for _ in range(2):
            r = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True)
            out.append(float(r.stdout.strip().splitlines()[-1]))
    return out


def one_line(exc, *words: str) -> str:
    """The message of ``exc`` (a ``pytest.ExceptionInfo`` or an exception), asserted to be one
    line that contains every one of ``words``."""
    msg = str(getattr(exc, "value", exc))
    assert "\n" not in msg, msg
    for w in words:
        assert w in msg, (w, msg)
    return msg
