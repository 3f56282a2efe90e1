"""Time-step (soft-disk DEM) molecular dynamics of 2D disks — the ``Engine`` of the time-step plugin.

Same Python API as :class:`granxr.simulators.event_driven.engine.Engine` (constructor keywords,
``run_until``, ``sample``, ``state``, ``set_state``, counters), plus the keyword-only
``contact_time`` (tau_c, default 0.002) and ``steps_per_contact`` (default 50; dt = tau_c /
steps_per_contact) and ``skin`` (Verlet-list skin, default 0.25 x largest contact distance).
Importing this module compiles nothing; the numba kernels (:mod:`._kernel`) are specialised at
compile time on the effect set (periodic / inelastic / rough / heating).

Contact law and documented choices
----------------------------------
* Normal: linear spring-dashpot, F_n = max(0, k_n delta + gamma_n d(delta)/dt), per pair
  k_n = m_eff omega0^2, gamma_n = 2 m_eff zeta omega0 (walls: m_eff = m_i).  Because the force may not
  turn attractive (clamped at 0), the textbook inverse gamma_n = -2 m_eff ln(e_n)/tau_c would give
  e_n = 0.902 for 0.9.  :func:`contact_law` instead solves the *clamped* binary collision exactly
  (dimensionless, it depends only on the damping ratio zeta): zeta is chosen so that the clamped
  collision has restitution e_n, and omega0 so that the **overlap** lasts exactly tau_c (touch to
  separation; the force itself vanishes slightly earlier, at t* < tau_c).  Hence any pair type (tracer,
  wall) has the requested e_n and duration.  Reachable: e_n >= e^-2 = 0.1353 (critical damping);
  ``normal_restitution`` below that raises ValueError.  Elastic: gamma_n = 0, omega0 = pi / tau_c.
* Tangential (rough disks, only when ``tangential_restitution`` beta0 is given): Cundall-Strack spring
  xi (rotated into the tangent plane each step), F_t = -k_t xi, Coulomb cap mu F_n (friction=inf: no
  cap; friction=0: no tangential force), no tangential dashpot.  k_t = m_t Omega_t^2 with
  1/m_t = 1/m_i + 1/m_j + R_i^2/I_i + R_j^2/I_j and Omega_t tau_c = arccos(-beta0): in a sticking binary
  collision the tangential contact-point velocity oscillates harmonically for tau_c, so
  g_t' = cos(Omega_t tau_c) g_t = -beta0 g_t (beta0 = 1 -> k_t = (2/7) k_n for spheres in a plane,
  the classic choice).  The energy left in the spring at separation is dissipated.  The spring acts
  while the disks overlap (with a finite mu the cap mu F_n switches it off with F_n at t*).  Walls:
  same law with 1/m_t = 1/m_i + R_i^2/I_i.  Torque lever arms a_i = R_i d/(R_i + R_j), so total
  angular momentum is conserved to round-off.  Measured (oblique, spinning, 50 steps/contact,
  friction=inf): beta0 = 0.4 -> 0.4015, 1 -> 1.002, -0.5 -> -0.502 (``benchmarks/time_step.py``).
  With a finite mu this is not Walton's rule beta = min(beta0, -1 + mu (1 + e_n)(1 + 1/q) |g_n|/|g_t|)
  that the event-driven engine applies (Walton & Braun 1986): in a collision that slips and then
  sticks the spring stores less than a full oscillation's energy, so the contact keeps less tangential
  velocity reversal than beta0 and returns less spin to translation (Schaefer, Dippel & Wolf 1996).
  For the acetate gas (e_n = 0.87, beta0 = 0.4, mu = 0.25) a sticking-range oblique collision ends at
  g_t'/g_t ~ -0.30 instead of -0.4, and a heated rough gas settles at a lower T_rot / T_tr than the
  event-driven run of the same scene; scenes that must match Walton's rule use the event-driven engine.
* Integrator: velocity Verlet (leapfrog form: the half-step velocity is the stored state, the
  full-step one is computed for output, so chunking / sampling never changes the trajectory, bit for
  bit) with the dashpot evaluated at the predicted velocity v* = v_half + F_k dt/2m (see
  ``_kernel``).  Time grid t_k = k dt.  Contact onset and (tangential)
  separation inside a step are corrected to second order: the dashpot force jumps to gamma v_n at
  touch, and Verlet would credit it for dt/2 instead of the time tau since the touch (an O(dt) error
  in e_n, 2e-3 at 50 steps/contact), so an impulse gamma v_n (tau - dt/2) is added at onset (tau from
  the overlap / approach speed); the tangential spring starts with xi = g_t tau, and its force
  -k_t xi, which jumps to 0 at separation, gets the analogous correction.  Achieved head-on e_n = 0.9
  error (worst over touch phases): 1.1e-2, 3.4e-3, 3.2e-4, 9.6e-5, 3.2e-5 at 10, 20, 50, 100, 200
  steps/contact.
* ``collisions`` / ``particle_collisions`` / ``wall_collisions`` count contacts *begun* (a pair
  starting to overlap).  ``events`` = number of time steps.  ``virial`` = sum over steps of
  sum_pairs r_ij . F_ij dt (> 0 for repulsion), so Z = 1 + virial / (2 E_kin t) as for the
  event-driven engine (wall forces excluded).
* ``run_until(t)`` stops at the last step boundary <= t (``time`` <= t < ``time`` + dt).
  ``sample(times)`` records at the exact instants: a time between two steps is interpolated inside
  the step (position x_k + (t - t_k) v_half, which is exactly the drift of the step; velocity and
  spin linear between the step ends; counters as of t_k); the trajectory does not depend on when or
  how often it is sampled.  After ``sample`` the engine is at the first step boundary >= times[-1].
* ``sample(..., stop_on_wall_of=i)``: stops after the step in which disk i first touches a wall;
  ``exit_time`` is the touching instant interpolated linearly inside that step; frames after it are
  NaN (counters -1).  ``time`` is then the end of that step (>= exit_time).
* Heating: kick k (k = 1, 2, ...) is applied at the first step boundary >= k * interval (several per
  step if interval < dt) with per-component variance eta0_sq * interval; random numbers are a
  counter-based hash of (seed, k, particle) (same generator as the event-driven engine): reruns are
  bit-identical and independent of chunking.  zero_momentum removes the mean kick with equal weight per particle.
* ``contact_duration`` (TC model) and ``collapse_rate`` are accepted and ignored: soft contacts cannot
  collapse.
* ``set_state`` (and the constructor) accept small overlaps (< 10 % of the contact distance, e.g. a
  state taken mid-contact); contacts present then are flagged but not counted, tangential springs
  restart from zero, image counts are reset from the new positions (floor(x / L), so unwrapped
  positions keep their images).
"""
from __future__ import annotations

import math

import numpy as np
from granxr.simulators import _kernel_parts as KP
from granxr.simulators import _common as C
from granxr.simulators.time_step import TimeStepSimulator
from granxr.simulators._common import InelasticCollapseError, KernelCounters
from granxr.simulators.time_step import _kernel as K

__all__ = ["Engine", "contact_law", "clamped_collision", "InelasticCollapseError", "SoftContactError"]


class SoftContactError(RuntimeError):
    """A soft-disk run left the regime where its contacts stand for hard-disk collisions (contacts
    too deep, or the energy of an elastic run drifting): its frames would be garbage."""

#: largest overlap accepted by the constructor / set_state (fraction of the contact distance)
MAX_INITIAL_OVERLAP = 0.1


def clamped_collision(zeta):
    """Binary collision of the clamped linear spring-dashpot with omega0 = 1, damping ratio zeta < 1.

    Returns (e, t_star, D): restitution, time at which the force vanishes (then clamped at 0) and the
    overlap duration (touch to separation, t_star plus the free flight out of the overlap)."""
    z = float(zeta)
    w = math.sqrt(1.0 - z * z)
    ts = (math.pi - math.atan2(2.0 * z * w, 1.0 - 2.0 * z * z)) / w
    e = math.exp(-z * ts) * (-math.cos(w * ts) + z / w * math.sin(w * ts))
    x = math.exp(-z * ts) * math.sin(w * ts) / w
    return e, ts, ts + x / e


E_MIN = clamped_collision(1.0 - 1e-9)[0]


def contact_law(normal_restitution, tangential_restitution, contact_time):
    """Kernel parameters (W2 = omega0^2, G = 2 zeta omega0, OT2 = Omega_t^2) and zeta: per pair
    k_n = m_eff W2, gamma_n = m_eff G, k_t = m_t OT2.  See the module docstring."""
    en = float(normal_restitution)
    tc = float(contact_time)
    if en >= 1.0:
        zeta = 0.0
    else:
        if en < E_MIN:
            raise ValueError(f"normal_restitution={en} is below {E_MIN:.4f}, the smallest restitution "
                             "of a clamped (non-attractive) linear spring-dashpot")
        lo, hi = 0.0, 1.0 - 1e-9
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if clamped_collision(mid)[0] > en:
                lo = mid
            else:
                hi = mid
            if hi - lo < 1e-16:
                break
        zeta = 0.5 * (lo + hi)
    D = clamped_collision(zeta)[2]
    omega0 = D / tc
    ot2 = 0.0
    if tangential_restitution is not None:
        ot = math.acos(-float(tangential_restitution)) / tc
        ot2 = ot * ot
    return omega0 * omega0, 2.0 * zeta * omega0, ot2, zeta



class Engine(KernelCounters):
    """Soft-disk time-step engine; see the module docstring for conventions."""

    _K = K

    def __init__(self, spec: C.EngineSpec | None = None, /, *, collapse_rate=None, contact_time=0.002,
                 steps_per_contact=50, skin=None, max_overlap=0.1, energy_tolerance=0.01, **keywords):
        """From ``spec`` (:class:`granxr.simulators._common.EngineSpec`), or from its keywords
        (``EngineSpec.build``); the contact model's own keywords: see the module docstring."""
        if spec is None:
            spec = C.EngineSpec.build(**keywords)
        elif keywords:
            raise TypeError(f"give the system either as a spec or as keywords, not both ({', '.join(keywords)})")
        if spec.collision_types is not None:
            raise ValueError("collision_types: the time-step engine has no per-collision statistics")
        a = C.engine_args(spec, TimeStepSimulator.law_fields)
        boundary = spec.boundary
        self._ledger = a.ledger  # KP.Ledger or None
        n, pos, vel, radius, mass, inertia, L = a.n, a.pos, a.vel, a.radius, a.mass, a.inertia, a.L
        en, mu, rough, beta = a.en, a.mu, a.rough, a.beta
        spin = a.spin if a.spin is not None else np.zeros(n)
        tc_ = float(contact_time)
        if not (tc_ > 0 and math.isfinite(tc_)):
            raise ValueError("contact_time must be positive")
        spc = int(steps_per_contact)
        if spc < 2:
            raise ValueError("steps_per_contact must be >= 2")
        W2, G, OT2, zeta = contact_law(en, beta, tc_)

        self.space = a.boundary
        self.periodic = a.boundary.records_images
        self.boundary = boundary
        self.rough = rough
        self.n = n
        self.box = L
        self.contact_time = tc_
        self.steps_per_contact = spc
        self.dt = tc_ / spc
        self.zeta = zeta

        sigmax = a.sigmax
        sk = 0.25 * sigmax if skin is None else float(skin)
        if not sk > 0:
            raise ValueError("skin must be > 0")
        # cells: side >= largest contact distance + skin, no more than ~2N of them
        nc = C.cells_per_side(L, sigmax + sk, int(math.sqrt(2 * n)) + 1, self.periodic, boundary,
                              f"(largest contact distance + skin) = {3 * (sigmax + sk)}")
        self.nc = nc
        self.skin = sk

        self.mass = mass
        self.imass = 1.0 / mass
        self.radius = radius
        self.inertia = inertia
        self.pos = np.zeros((n, 2))
        self.vel = np.zeros((n, 2))
        self.frc = np.zeros((n, 2))
        self.vp = np.zeros((n, 2))
        self.img = np.zeros((n, 2), np.int64)
        self.spin = np.zeros(n)
        self.trq = np.zeros(n)
        self.pcoll = np.zeros(n, np.int64)
        self.wflag = np.zeros(n, np.int64)
        self.wxi = np.zeros((n if rough else 0, 2 * a.boundary.n_walls))
        self.nb_start = np.zeros(0, np.int64)
        self.nb_j = np.zeros(0, np.int64)
        self.nb_flag = np.zeros(0, np.int64)
        self.nb_xi = np.zeros((0, 2))
        # the kernel's parameter records (see _kernel)
        self._space = KP.space(a.boundary, L / nc, nc)
        self._contact = K.Contact(self.dt, W2, G if en < 1.0 else None, OT2 if rough else None,
                                  (-1.0 if math.isinf(mu) else mu) if rough else None, sk, a.law)
        self._heat = a.heat
        self._ids = np.arange(n, dtype=np.int64)
        self.fst = np.zeros(K.NFST)
        self.ist = np.zeros(K.NIST, np.int64)
        self.ist[K.S_KICK] = 1
        self.max_overlap = float(max_overlap)
        self._sigma_min = 2.0 * float(np.min(radius))
        self.energy_tolerance = float(energy_tolerance)
        # a smooth elastic unheated run conserves kinetic + spring energy: checked per call
        self._conservative = en >= 1.0 and not rough and a.heat is None
        self._set(pos, vel, spin)

    # ------------------------------------------------------------------ internals
    def _check(self):
        """Stop a run that has left the regime where soft contacts stand for hard collisions: the
        deepest overlap since the last check above ``max_overlap`` (of the smallest contact
        distance; walls: of R), or, in a smooth elastic unheated run, the energy off by more than
        ``energy_tolerance`` (relative)."""
        # a contact's overlap is v_n tau_c / pi whatever the pair (the springs are scaled to the
        # pair's mass): the deepest is a bath pair's, a fraction of the smallest contact distance
        ov, t = float(self.fst[K.F_MAXOV]) / self._sigma_min, float(self.fst[K.F_MAXOV_T])
        self.fst[K.F_MAXOV] = 0.0
        tc, spc = self.contact_time, self.steps_per_contact
        if ov > self.max_overlap:
            raise SoftContactError(
                f"time-step run stopped at t ~ {t:.6g}: contacts overlap by {ov:.3g} of the contact "
                f"distance (limit {self.max_overlap:g}); time_step.contact_time = {tc:g} is too long "
                f"for these speeds, about {0.8 * tc * self.max_overlap / ov:.3g} would keep it under")
        if self._conservative and self._e_ref > 0:
            rel = abs(self.energy() / self._e_ref - 1.0)
            if rel > self.energy_tolerance:
                raise SoftContactError(
                    f"time-step run stopped at t ~ {self.time:.6g}: the energy of an elastic run changed "
                    f"by {rel:.3g} (limit {self.energy_tolerance:g}); time_step.steps_per_contact = "
                    f"{spc} is too few or time_step.contact_time = {tc:g} too long")

    def _set(self, pos, vel, spin):
        pos, self.img[:] = C.box_state(self.space, pos, self.radius, MAX_INITIAL_OVERLAP, clip=False)
        self.pos[:] = pos
        self.vel[:] = vel
        self.spin[:] = spin
        self._call(np.zeros(0), None, int(self.ist[K.S_STEP]), -1, True)
        i, j, ov = self._worst_overlap()
        if ov > MAX_INITIAL_OVERLAP:
            raise ValueError(f"initial configuration overlaps: particles {i} and {j} overlap by "
                             f"{ov:.6g} of their contact distance (max {MAX_INITIAL_OVERLAP})")
        self.fst[K.F_MAXOV] = 0.0  # overlaps of a given state are the caller's (checked above)
        self._e_ref = self.energy()

    def _pairs(self):
        st = self.nb_start
        ii = np.repeat(np.arange(self.n), np.diff(st))
        jj = self.nb_j
        d = self.pos[ii] - self.pos[jj]
        d = self.space.displacement(d, 0.0)
        sig = self.radius[ii] + self.radius[jj]
        return ii, jj, np.hypot(d[:, 0], d[:, 1]), sig

    def _worst_overlap(self):
        ii, jj, dist, sig = self._pairs()
        if ii.size == 0:
            return -1, -1, 0.0
        ov = 1.0 - dist / sig
        k = int(np.argmax(ov))
        return int(ii[k]), int(jj[k]), float(ov[k])

    def _call(self, times, sel, target_step, stop_i, init):
        if sel is None:
            sel = np.zeros(0, np.int64)
        fr = KP.frames(times.shape[0], sel.shape[0], self.periodic, self.rough)
        st = K.State(self.pos, self.vel, self.frc, self.vp, self.img, self.spin, self.trq, self.radius,
                     self.mass, self.imass, self.inertia, self.pcoll, self.wflag, self.wxi, self.fst,
                     self.ist, self._ids)
        lg = KP.ledger_for(self._ledger, times.shape[0])
        with C.interruptible():
            status, self.nb_start, self.nb_j, self.nb_flag, self.nb_xi = K.run(
                self._space, self._contact, self._heat, st, self.nb_start, self.nb_j, self.nb_flag,
                self.nb_xi, times, sel, fr, np.int64(target_step), np.int64(stop_i), bool(init), lg)
        self._last_ledger = lg
        if not init:
            self._check()
        return fr

    # ------------------------------------------------------------------ API
    @property
    def time(self) -> float:
        return float(self.ist[K.S_STEP] * self.dt)

    @property
    def steps(self) -> int:
        return int(self.ist[K.S_STEP])

    @property
    def events(self) -> int:
        return int(self.ist[K.S_STEP])

    @property
    def list_rebuilds(self) -> int:
        return int(self.ist[K.S_REBUILD])

    @property
    def particle_collisions(self) -> np.ndarray:
        return self.pcoll.copy()

    def run_until(self, t: float) -> None:
        """Advance to the last step boundary <= t."""
        t = float(t)
        if t < self.time - K.TOL_FRAC * self.dt:
            raise ValueError(f"cannot run backwards: t={t} < time={self.time}")
        target = int(math.floor(t / self.dt + K.TOL_FRAC))
        target = max(target, int(self.ist[K.S_STEP]))
        self._call(np.zeros(0), None, target, -1, False)

    def sample(self, times, particles=None, stop_on_wall_of=None) -> dict:
        times, sel, stop_i = C.sample_args(self.n, self.space, self.time, times, particles, stop_on_wall_of,
                                         slack=K.TOL_FRAC * self.dt)
        fr = self._call(times, sel, -1, stop_i, False)
        return C.sample_dict(times, fr, self.periodic, self.rough, float(self.fst[K.F_EXIT]) if stop_i >= 0 else None,
                             self._last_ledger)

    def _v_full(self):
        """Full-step velocity v_k = v_k-1/2 + F_k dt / 2m (the kernel stores the half-step one)."""
        return self.vel + (0.5 * self.dt) * self.frc * self.imass[:, None]

    def _w_full(self):
        return self.spin + (0.5 * self.dt) * self.trq / self.inertia

    def state(self) -> dict:
        out = {"position": self.pos.copy(), "velocity": self._v_full()}
        if self.periodic:
            out["image"] = self.img.astype(np.int32)
        if self.rough:
            out["spin"] = self._w_full()
        return out

    def set_state(self, position, velocity, spin=None) -> None:
        pos, vel, spin = C.set_state_args(self.n, position, velocity, spin, self.rough, self._w_full)
        self._set(pos, vel, np.zeros(self.n) if spin is None else spin)

    # ------------------------------------------------------------------ diagnostics
    def min_gap(self) -> float:
        """min over neighbouring pairs of distance/sigma - 1 (negative = overlap)."""
        ii, jj, dist, sig = self._pairs()
        return float(np.min(dist / sig - 1.0)) if ii.size else math.inf

    def kinetic_energy(self) -> float:
        e = 0.5 * float(np.sum(self.mass[:, None] * self._v_full() ** 2))
        if self.rough:
            e += 0.5 * float(np.sum(self.inertia * self._w_full() ** 2))
        return e

    def potential_energy(self) -> float:
        """Elastic energy in the contact springs (normal, tangential, walls)."""
        return float(K.potential_energy(self._space, self._contact, self.pos, self.radius, self.mass,
                                        self.inertia, self.nb_start, self.nb_j, self.nb_xi,
                                        self.wxi if self.rough else np.zeros((self.n, 0))))

    def energy(self) -> float:
        return self.kinetic_energy() + self.potential_energy()
