"""Event-driven molecular dynamics of 2D hard disks (the ``Engine`` the event-driven plugin wraps).

Algorithm: cell lists with cell-crossing events, per-particle local clocks (lazy free flight), one
predicted event per particle kept in a branch-free tournament tree, invalidation by per-particle
collision counters, re-basing of the clock.  The whole event loop is one numba function
(:func:`._kernel.run`) specialised at compile time on the set of effects (see ``_kernel`` docs).
Importing this module compiles nothing.

Conventions / documented choices
--------------------------------
* ``virial`` = sum over pair collisions of r_ij . dp_i (r_ij = r_i - r_j, dp_i impulse on i) > 0,
  so Z = 1 + virial / (2 N T t).
* Rough disks (Walton): ``tangential_restitution`` = beta0, ``friction`` = mu.  ``friction=0`` with
  a tangential restitution is taken literally (Coulomb cap 0: no tangential impulse);
  ``friction=np.inf`` gives the pure constant-beta0 (always sticking) model.
* TC model: a collision (pair or wall) within ``contact_duration`` of the previous collision (pair or
  wall) of either partner is elastic with no tangential impulse.
* Heating kicks at absolute times k*interval (k = 1, 2, ...); random numbers are a counter-based hash
  of (seed, k, particle index), so runs are bit-reproducible (same inputs and call sequence give
  identical arrays).
* ``collapse_rate`` (default 1e6): the run raises :class:`InelasticCollapseError` if, over a window
  of max(20 N, 20000) particle events, the event rate per particle exceeds
  ``collapse_rate * v_rms / sigma_mean`` (v_rms over all particles, sigma_mean mean diameter).
  The check is O(N) per window, the run stops within one window; afterwards the engine refuses
  to continue (the state is mid-collapse and not synchronised).
* ``sample(..., stop_on_wall_of=i)``: the engine stops *at* the first wall contact of i, with that
  wall collision **not performed** (it is still pending: i touches the wall with its pre-collision
  velocity, i.e. moving into the wall; the next advance performs it unless ``set_state`` is used).
* ``set_state`` resets periodic image counts (from the new positions) and the TC clocks.
* ``events`` counts processed events: pair collisions, wall collisions, cell crossings and heating
  kicks (predictions found stale at pop time are not counted).
* ``collision_types`` (N,) type indices: the kernel sums, per type and over pair collisions, Δv·v
  (v before the collision), v² before it and the count (:attr:`Engine.collision_stats`), e.g. the
  tracer's mean relative velocity change per collision ⟨Δv·v⟩/⟨v²⟩; without it none of that
  arithmetic is compiled in.
* Systems with N >= 4096 are kept internally sorted by cell (Z-order of the cells, re-sorted every
  20 N loop iterations) for memory locality; this is invisible through the API (all arrays are in
  the caller's order).
* Cells: square, side >= the largest contact distance (sum of the two largest radii), and at most
  ``CELLS_PER_DISK`` N cells in all (a dilute gas gets fewer, larger cells: a full re-prediction
  sorts every cell); a periodic box needs at least 3 cells per side (L >= 3 x that distance),
  else ValueError.
* Walton's rule with ``friction=0`` and a tangential restitution given: no tangential impulse (smooth,
  but spin is carried and recorded).
"""
from __future__ import annotations

import math

import numpy as np
from granxr.simulators import _kernel_parts as KP
from granxr.simulators import _common as C
from granxr.simulators.event_driven import EventDrivenSimulator
from granxr.simulators._common import InelasticCollapseError, KernelCounters
from granxr.simulators.event_driven import _kernel as K

__all__ = ["Engine", "InelasticCollapseError"]


def _morton(cx, cy):
    """Z-order (Morton) key of cell coordinates: cells close in 2D are mostly close in memory, so
    the 3 rows of a neighbourhood scan and the tournament-tree paths of neighbours share lines."""
    def spread(v):
        v = v.astype(np.uint64) & np.uint64(0xFFFFFFFF)
        v = (v | (v << np.uint64(16))) & np.uint64(0x0000FFFF0000FFFF)
        v = (v | (v << np.uint64(8))) & np.uint64(0x00FF00FF00FF00FF)
        v = (v | (v << np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
        v = (v | (v << np.uint64(2))) & np.uint64(0x3333333333333333)
        v = (v | (v << np.uint64(1))) & np.uint64(0x5555555555555555)
        return v
    return spread(cx) | (spread(cy) << np.uint64(1))


CELLS_PER_DISK = 4


class Engine(KernelCounters):
    """Event-driven hard-disk engine; see the module docstring for conventions."""

    _K = K

    def __init__(self, spec: C.EngineSpec | None = None, /, *, collapse_rate=None, **keywords):
        """From ``spec`` (:class:`granxr.simulators._common.EngineSpec`), or from its keywords
        (``EngineSpec.build``: position, velocity, radius, mass, box, boundary, the law, heating…).
        ``collapse_rate``: see the module docstring."""
        if spec is None:
            spec = C.EngineSpec.build(**keywords)
        elif keywords:
            raise TypeError(f"give the system either as a spec or as keywords, not both ({', '.join(keywords)})")
        a = C.engine_args(spec, EventDrivenSimulator.law_fields)
        boundary, collision_types = spec.boundary, spec.collision_types
        n, pos, vel, radius, mass, inertia, L = a.n, a.pos, a.vel, a.radius, a.mass, a.inertia, a.L
        cr = 1e6 if collapse_rate is None else float(collapse_rate)
        if not cr > 0:
            raise ValueError("collapse_rate must be > 0")

        self.space = a.boundary
        self.periodic = a.boundary.records_images
        self.boundary = boundary
        self.rough = a.rough
        self.n = n
        self.box = L

        # cells: side >= largest contact distance, and no more than ~CELLS_PER_DISK cells a disk
        # (each full re-prediction, e.g. a heating kick, sorts every cell)
        sigmax = a.sigmax
        nc = C.cells_per_side(L, sigmax, max(1, math.isqrt(CELLS_PER_DISK * n)), self.periodic, boundary,
                              f"largest contact distance ({sigmax})")
        self.nc = nc
        self.w = L / nc
        p2 = 2
        while p2 < n:
            p2 *= 2
        # the kernel's parameter records (see _kernel)
        self._space = KP.space(a.boundary, self.w, nc)
        self._law = a.law
        self._heat = a.heat
        self._ledger = a.ledger  # KP.Ledger or None
        self._tau = None          # granxr.multitau.Tau while correlate() feeds one
        self._stats = None        # KP.Stats (per-collision sums per type) or None
        if collision_types is not None:
            ct = np.asarray(collision_types, dtype=np.int64)
            if ct.shape != (n,) or ct.min(initial=0) < 0:
                raise ValueError(f"collision_types must be {n} type indices >= 0")
            self._stats = KP.stats(ct, int(ct.max(initial=0)) + 1)
        self._ctl = K.Control(n, p2, max(20 * n, 20000), max(n, 1000), cr, 2.0 * float(np.mean(radius)))

        self.mass = mass          # original order (user-facing)
        self.radius = radius
        self.inertia = inertia
        self._m = mass.copy()     # internal (possibly cell-sorted) order
        self._I = inertia.copy()
        self.ps = np.zeros((n, 8))
        self.ps[:, 5] = radius
        self.ps[:, 7] = -np.inf
        self.img = np.zeros((n, 2), np.int64)
        # integer record: ev_code, cand, cand_cnt, counter, cx, cy, nxt, prv (see _kernel)
        self.irec = np.zeros((n, 8), np.int32)
        self.irec[:, 1] = -1
        self.head = np.full(nc * nc, -1, np.int32)
        self.cand_t = np.full(n, np.inf)
        self.tree = np.zeros(2 * p2, np.int32)
        self.tree_t = np.full(2 * p2, np.inf)
        self.pcoll = np.zeros(n, np.int64)
        self.fst = np.zeros(K.NFST)
        self.ist = np.zeros(K.NIST, np.int64)
        self.ist[K.S_KICK] = 1
        self._collapsed = None
        self.ids = np.arange(n, dtype=np.int64)   # internal index -> original id
        self.inv = np.arange(n, dtype=np.int64)   # original id -> internal index
        self._resort_every = 20 * n if n >= 4096 else 2 ** 62
        self._set(pos, vel, a.spin)

    # ------------------------------------------------------------------ internals
    def _set(self, pos, vel, spin):
        pos, img = C.box_state(self.space, pos, self.radius, 1e-9, clip=True)
        ids = self.ids
        ps = self.ps
        ps[:, 0:2] = pos[ids]
        ps[:, 2:4] = vel[ids]
        ps[:, 4] = 0.0
        ps[:, 6] = spin[ids] if self.rough else 0.0
        ps[:, 7] = -np.inf
        self.img[:] = img[ids]
        K.build_cells(ps, self.irec[:, 4:6], self.head, self.irec[:, 6], self.irec[:, 7], self.w, self.nc)
        if self._resort_every < 2 ** 62:
            self._resort()
            ps = self.ps
        i, j, gap = K.closest_pair(ps, self.irec[:, 4:6], self.head, self.irec[:, 6], self._space, 1e-10)
        if gap < -1e-10:
            i, j = int(self.ids[i]), int(self.ids[j])
            r = self.radius
            raise ValueError(f"initial configuration overlaps: particles {i} and {j} overlap by "
                             f"{-gap * (r[i] + r[j]):.6g} (contact distance {r[i] + r[j]:.6g})")
        self.fst[K.F_TNOW] = 0.0
        self.fst[K.F_WIN_T0] = self.fst[K.F_BASE]
        self.ist[K.S_WIN_IT] = self.ist[K.S_ITER]
        self._call(np.array([self.time]), None, -1, True)

    def _call(self, times, sel, stop_i, rebuild):
        """Run the kernel through ``times``; ``sel``/``stop_i`` are original particle ids.  Large
        systems are re-sorted into cell order every ``_resort_every`` loop iterations."""
        if sel is None:
            sel = np.zeros(0, np.int64)
        fr = KP.frames(times.shape[0], sel.shape[0], self.periodic, self.rough)
        lg = KP.ledger_for(self._ledger, times.shape[0])
        if self._collapsed is not None:
            raise InelasticCollapseError(f"engine unusable after an inelastic collapse: {self._collapsed}")
        done = 0
        while True:
            sel_int = self.inv[sel]
            stop_int = int(self.inv[stop_i]) if stop_i >= 0 else -1
            max_iter = int(self.ist[K.S_ITER]) + self._resort_every
            st = K.State(self.ps, self._m, self._I, self.img, self.irec, self.head, self.cand_t,
                         self.tree, self.tree_t, self.pcoll, self.fst, self.ist, self.ids)
            with C.interruptible():
                status = K.run(self._space, self._law, self._heat, self._ctl, st, times[done:], sel_int,
                               KP.frames_from(fr, done), np.int64(stop_int), rebuild, np.int64(max_iter),
                               KP.ledger_from(lg, done), self._tau, self._stats)
            done += int(self.ist[K.S_FRAME])
            if status == 1:
                self._collapsed = f"collapse at t ~ {self.fst[K.F_BASE] + self.fst[K.F_TNOW]:.6g}"
                raise InelasticCollapseError(
                    f"inelastic collapse at t ~ {self.fst[K.F_BASE] + self.fst[K.F_TNOW]:.6g}: "
                    f"more than {self._ctl.window} events at a rate per particle above "
                    f"collapse_rate={self._ctl.collapse_rate:g} x v_rms/sigma "
                    f"({self.ist[K.S_COLL]} pair collisions so far); use the TC model "
                    f"(contact_duration) or a larger normal_restitution")
            if status == 2:
                self._resort()
                rebuild = True
                continue
            break
        self._last_ledger = lg
        return fr

    def _resort(self):
        """Permute the internal particle order into cell order (Z-order of the cells; memory
        locality for large N).
        All particles are synchronised (kernel return); predictions are rebuilt afterwards."""
        order = np.argsort(_morton(self.irec[:, 4], self.irec[:, 5]), kind="stable")
        self.ps = np.ascontiguousarray(self.ps[order])
        self._m = np.ascontiguousarray(self._m[order])
        self._I = np.ascontiguousarray(self._I[order])
        self.img = np.ascontiguousarray(self.img[order])
        self.pcoll = np.ascontiguousarray(self.pcoll[order])
        self.ids = np.ascontiguousarray(self.ids[order])
        self.irec = np.zeros((self.n, 8), np.int32)
        self.irec[:, 1] = -1
        self.inv = np.empty_like(self.ids)
        self.inv[self.ids] = np.arange(self.n)
        K.build_cells(self.ps, self.irec[:, 4:6], self.head, self.irec[:, 6], self.irec[:, 7], self.w, self.nc)

    # ------------------------------------------------------------------ API
    @property
    def time(self) -> float:
        return float(self.fst[K.F_BASE] + self.fst[K.F_TNOW])

    @property
    def events(self) -> int:
        return int(self.ist[K.S_EVENTS])

    @property
    def particle_collisions(self) -> np.ndarray:
        return self.pcoll[self.inv]

    def run_until(self, t: float) -> None:
        t = float(t)
        if t < self.time:
            raise ValueError(f"cannot run backwards: t={t} < time={self.time}")
        self._call(np.array([t]), None, -1, False)

    def sample(self, times, particles=None, stop_on_wall_of=None) -> dict:
        times, sel, stop_i = C.sample_args(self.n, self.space, self.time, times, particles, stop_on_wall_of)
        fr = self._call(times, sel, stop_i, False)
        return C.sample_dict(times, fr, self.periodic, self.rough, float(self.fst[K.F_EXIT]) if stop_i >= 0 else None,
                             self._last_ledger)

    @property
    def collision_stats(self) -> np.ndarray | None:
        """(3, T) per particle type, over its pair collisions so far: Σ Δv·v (v before the
        collision), Σ v² before it, and the count; None without ``collision_types``."""
        return None if self._stats is None else self._stats.sums.copy()

    def correlate(self, correlator) -> None:
        """Feed ``correlator`` (a :class:`granxr.multitau.MultiTau` whose clock is started) from
        inside the kernel at each of its sample times, as ``run_until``/``sample`` pass them;
        ``None`` stops."""
        self._tau = None if correlator is None else correlator.state

    def state(self) -> dict:
        # after every kernel call all particles are synchronised at self.time
        inv = self.inv
        pos = self.ps[inv, 0:2]
        pos, img = C.wrapped(self.space, pos, self.img[inv])
        out = {"position": pos, "velocity": self.ps[inv, 2:4]}
        if self.periodic:
            out["image"] = img.astype(np.int32)
        if self.rough:
            out["spin"] = self.ps[inv, 6]
        return out

    def set_state(self, position, velocity, spin=None) -> None:
        self._set(*C.set_state_args(self.n, position, velocity, spin, self.rough, lambda: self.ps[self.inv, 6]))

    # diagnostics used by tests / benchmarks
    def min_gap(self) -> float:
        """min over neighbouring pairs of distance/sigma - 1 at self.time (negative = overlap)."""
        return float(K.closest_pair(self.ps, self.irec[:, 4:6], self.head, self.irec[:, 6], self._space,
                                    np.inf)[2])

    def kinetic_energy(self) -> float:
        v = self.ps[:, 2:4]
        e = 0.5 * float(np.sum(self._m[:, None] * v * v))
        if self.rough:
            e += 0.5 * float(np.sum(self._I * self.ps[:, 6] ** 2))
        return e
