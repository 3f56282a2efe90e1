"""Numba kernels of the time-step (soft-disk, spring-dashpot DEM) engine (private; see ``engine.py``).

Contract
--------
Pure functions on plain NumPy arrays; nothing is compiled at import time (``cache=True``, compiled
lazily on first call).  Time is kept on an absolute integer grid: t_k = k * dt with the step counter
k = ``ist[S_STEP]`` (no accumulated rounding).

Parameter records (namedtuples; numba specialises on the types of their fields, and a field that
is ``None`` for an absent effect compiles that effect away: an elastic smooth periodic run
executes no wall, damping, spin/torque or heating code)

    space    ``_kernel_parts.Space``: box, cell side, nc, per axis periodic (True) or walls (None)
    contact  :data:`Contact`: ``dt``, ``spring`` W2, ``dashpot`` G (None: elastic),
             ``tangential_spring`` OT2 and ``friction`` mu (None: smooth disks; mu < 0: no cap),
             ``skin`` of the Verlet list, ``law``: the scene's collision law itself
             (``_kernel_parts.Law``, by field name), from which the spring-dashpot is derived
    heat     ``_kernel_parts.Heat`` or None (no heating)
    st       :data:`State`: the state arrays below

Integrator (one step t_k -> t_k+1): velocity Verlet in its leapfrog form.  ``vel`` / ``spin`` hold
the half-step values v_k-1/2 = v_k - F_k dt / 2m (w_k - T_k dt / 2I) between and inside calls:
    v += F_k dt / m  (-> v_k+1/2);  x += v dt;  F_k+1 = F(x_k+1, v*),
and the full-step velocity v_k = vel + F_k dt / 2m is only *computed* (frames, ``state()``), never
written back, so the trajectory is bit-identical however it is chunked or sampled.  Heating kicks at
t_k are added to vel (the same as kicking v_k).  The dashpot uses the *predicted* full-step velocity
v* = v_k+1/2 + F_k dt / 2m (second order for the damping force, explicit); the tangential spring
integrates the contact-point velocity at half step (exactly the displacement of the drift).  Elastic
forces are conservative (symplectic, 2nd order).

Contact law per pair (m_eff = m_i m_j / (m_i + m_j); walls: m_eff = m_i), overlap delta > 0:
    F_n = max(0, m_eff (W2 delta - G (v_i - v_j).n)),      n = (r_i - r_j)/|r_i - r_j|
    k_t = m_t OT2,  F_t = -k_t xi, |F_t| <= mu F_n (mu < 0: no cap),  torque_i = -a_i (n x F_t)_z
    with lever arms a_i = R_i d / (R_i + R_j) (walls: a_i = R_i - delta); spring onset / end
    inside a step are corrected to second order (see :func:`forces`).
W2, G, OT2 come from ``engine.contact_law`` (dimensionless clamped spring-dashpot solution).

Arrays (N particles, M neighbour-list entries, nc x nc cells)
    pos (N, 2) f8  positions (periodic: wrapped into [0, L) every step; img (N, 2) i8 image counts)
    vel (N, 2) f8  half-step velocities v_k - F_k dt/2m;  frc (N, 2) f8 forces F_k;  vp (N, 2) scratch
    spin, trq, inertia (N,) f8 (rough; spin is the half-step w_k - T_k dt/2I; else dummies)
    rad, mass, imass (N,) f8;  pcoll (N,) i8 contacts begun per particle
    wflag (N,) i8  bit w set = touching wall w of ``space.walls`` (a geometry record of
                   :mod:`granxr.boundary_kernels`: ``wall_range``, ``wall_gap``, ``wall_normal``);
                   wxi (N, 2 W) f8 the tangential springs of the W wall contacts (rough; else (0, 2 W))
    nb_start (N+1,) i8, nb_j (M,) i8  half Verlet list (j > i, distance < R_i + R_j + skin), rebuilt
                   when sum over steps of max_i |v_half,i| dt (fst[F_MAXDISP], a bound on the largest
                   displacement) exceeds skin / 2
    nb_flag (M,) i8  1 = pair in contact;  nb_xi (M, 2) f8 tangential springs (rough; else (0, 2))
    fst f8 state, ist i8 state (see the constants below); ids (N,) i8 particle ids (heating keys)
"""
import math
from collections import namedtuple

import numpy as np
from granxr import boundary_kernels as BK
from granxr.simulators import _kernel_parts as KP
from granxr.simulators import _laws as LW
from numba import njit

Contact = namedtuple("Contact", ["dt", "spring", "dashpot", "tangential_spring", "friction", "skin", "law"])
State = namedtuple("State", ["pos", "vel", "frc", "vp", "img", "spin", "trq", "rad", "mass", "imass",
                             "inertia", "pcoll", "wflag", "wxi", "fst", "ist", "ids"])

# fst
F_VIRIAL = 0
F_EXIT = 1
F_MAXDISP = 2
F_MAXOV = 3     # deepest overlap since the engine last looked (sigma - d; walls: 2 x overlap)
F_MAXOV_T = 4   # the time of that overlap
F_WALLP = 5     # the normal momentum the walls took (Σ over steps of the wall forces · dt)
NFST = 6
# ist
S_STEP = 0
S_COLL = 1
S_WALL = 2
S_KICK = 3
S_REBUILD = 4
NIST = 5

#: sample times within TOL_FRAC * dt of a step boundary are recorded at that boundary
TOL_FRAC = 1e-6


_JIT = KP.JIT


@njit(**_JIT)
def build_list(space, pos, rad, skin, ostart, oj, oflag, oxi, is_rough):
    """Half Verlet list (j > i, |r_ij| < R_i + R_j + skin) from a counting-sort cell list, carrying
    over the contact flags / tangential springs of the old list.  Returns (start, j, flag, xi)."""
    n = pos.shape[0]
    nc = space.nc
    w = space.cell
    L = space.box
    ncell = nc * nc
    cell = np.empty(n, np.int64)
    for i in range(n):
        cell[i] = KP.cell_of(pos[i, 1], w, nc) * nc + KP.cell_of(pos[i, 0], w, nc)
    cstart = np.empty(ncell + 1, np.int64)
    order = np.empty(n, np.int64)
    KP.count_sort(cell, cstart, order)
    start = np.empty(n + 1, np.int64)
    nbj = np.empty(0, np.int64)
    cells = np.empty(9, np.int64)
    for pas in range(2):
        m = 0
        for i in range(n):
            if pas == 1:
                start[i] = m
            c = cell[i]
            cx = c % nc
            cy = c // nc
            xi = pos[i, 0]
            yi = pos[i, 1]
            ri = rad[i]
            for k in range(KP.neighbour_cells(cx, cy, space, cells)):
                cc = cells[k]
                for q in range(cstart[cc], cstart[cc + 1]):
                    j = order[q]
                    if j <= i:
                        continue
                    dx = KP.min_image(xi - pos[j, 0], L, space.periodic_x)
                    dy = KP.min_image(yi - pos[j, 1], L, space.periodic_y)
                    cut = ri + rad[j] + skin
                    if dx * dx + dy * dy < cut * cut:
                        if pas == 1:
                            nbj[m] = j
                        m += 1
        if pas == 0:
            nbj = np.empty(m, np.int64)
    start[n] = m
    flag = np.zeros(m, np.int64)
    xi2 = np.zeros((m if is_rough else 0, 2))
    if ostart.shape[0] == n + 1:
        for i in range(n):
            for e in range(ostart[i], ostart[i + 1]):
                if oflag[e] != 0:
                    j = oj[e]
                    for e2 in range(start[i], start[i + 1]):
                        if nbj[e2] == j:
                            flag[e2] = oflag[e]
                            if is_rough:
                                xi2[e2, 0] = oxi[e, 0]
                                xi2[e2, 1] = oxi[e, 1]
                            break
    return start, nbj, flag, xi2


@njit(**_JIT)
def forces(space, contact, st, nb_start, nb_j, nb_flag, nb_xi, count, stop_i):
    """Forces (and torques) at the current positions added to frc / trq; contact bookkeeping.
    ``count``: a time step (contacts that begin are counted, onset / separation corrections are
    applied to ``vel`` / ``spin``, and frc / trq were zeroed by the caller's drift loop); else
    (init / set_state) frc / trq are zeroed here and contacts present are only flagged.
    Returns (sum over pairs of r_ij . F_ij, wall overlap of particle stop_i or -inf)."""
    is_inel = contact.dashpot is not None
    is_rough = contact.tangential_spring is not None
    pos, vel, frc, vp, img, spin, trq, rad, mass, imass, inertia, pcoll, wflag, wxi, fst, ist, ids = st
    n = pos.shape[0]
    L = space.box
    dt = contact.dt
    W2 = contact.spring
    G = KP.value(contact.dashpot, 0.0)
    OT2 = KP.value(contact.tangential_spring, 0.0)
    mu = KP.value(contact.friction, -1.0)
    vir = 0.0
    stop_ov = -np.inf
    deepest = 0.0  # the deepest overlap sigma - d of the contacts (walls: 2 x overlap, as if sigma = R)
    if not count:
        for q in range(n):
            frc[q, 0] = 0.0
            frc[q, 1] = 0.0
            if is_rough:
                trq[q] = 0.0
    ncoll = 0
    for ii in range(n):
        i = np.uintp(ii)
        e0 = nb_start[i]
        e1 = nb_start[i + 1]
        if e0 == e1:
            continue
        xi = pos[i, 0]
        yi = pos[i, 1]
        ri = rad[i]
        mi = mass[i]
        fxi = 0.0
        fyi = 0.0
        tqi = 0.0
        for ee in range(e0, e1):
            e = np.uintp(ee)
            j = np.uintp(nb_j[e])
            dx = KP.min_image(xi - pos[j, 0], L, space.periodic_x)
            dy = KP.min_image(yi - pos[j, 1], L, space.periodic_y)
            rj = rad[j]
            sig = ri + rj
            d2 = dx * dx + dy * dy
            if d2 >= sig * sig:
                if nb_flag[e] != 0:
                    nb_flag[e] = 0
                    if is_rough:
                        if count:
                            # separation correction: the spring force -k_t xi ended at t_sep inside
                            # the step; Verlet credited dt/2 of it to the step
                            d = math.sqrt(d2)
                            nx = dx / d
                            ny = dy / d
                            vs = (vel[i, 0] - vel[j, 0]) * nx + (vel[i, 1] - vel[j, 1]) * ny
                            tau = dt
                            if vs > 0.0:
                                tau = dt - (d - sig) / vs
                                if tau < 0.0:
                                    tau = 0.0
                            mj = mass[j]
                            mt = 1.0 / (1.0 / mi + 1.0 / mj + ri * ri / inertia[i]
                                        + rj * rj / inertia[j])
                            c = -mt * OT2 * (tau - 0.5 * dt)
                            jx = c * nb_xi[e, 0]
                            jy = c * nb_xi[e, 1]
                            vel[i, 0] += jx / mi
                            vel[i, 1] += jy / mi
                            vel[j, 0] -= jx / mj
                            vel[j, 1] -= jy / mj
                            tq = nx * jy - ny * jx
                            spin[i] -= ri * d / sig * tq / inertia[i]
                            spin[j] -= rj * d / sig * tq / inertia[j]
                            vir += (dx * jx + dy * jy) / dt
                        nb_xi[e, 0] = 0.0
                        nb_xi[e, 1] = 0.0
                continue
            d = math.sqrt(d2)
            nx = dx / d
            ny = dy / d
            mj = mass[j]
            meff = mi * mj / (mi + mj)
            deepest = max(deepest, sig - d)
            vn = 0.0
            if is_inel:
                vn = (vp[i, 0] - vp[j, 0]) * nx + (vp[i, 1] - vp[j, 1]) * ny
            fn = LW.normal_force(meff, W2, contact.dashpot, sig - d, vn)
            tau = dt
            if nb_flag[e] == 0:
                nb_flag[e] = 1
                if count:
                    ncoll += 1
                    pcoll[i] += 1
                    pcoll[j] += 1
                    if is_inel or is_rough:
                        # onset correction: the contact began at t_k+1 - tau (linear drift)
                        va = -((vel[i, 0] - vel[j, 0]) * nx + (vel[i, 1] - vel[j, 1]) * ny)
                        if va > 0.0:
                            tau = (sig - d) / va
                            if tau > dt:
                                tau = dt
                    if is_inel:
                        # the dashpot force jumps to gamma v_n at touch: impulse gamma v_n tau over
                        # the step instead of Verlet's (dt/2) gamma v_n
                        jn = LW.onset_impulse(meff, G, vn, tau, dt, fn)
                        jx = jn * nx
                        jy = jn * ny
                        vel[i, 0] += jx / mi
                        vel[i, 1] += jy / mi
                        vel[j, 0] -= jx / mj
                        vel[j, 1] -= jy / mj
                        vir += (dx * jx + dy * jy) / dt
            fx = fn * nx
            fy = fn * ny
            if is_rough:
                # lever arms from the centres to the contact point (sum = d: angular momentum
                # is conserved exactly)
                ai = ri * d / sig
                aj = rj * d / sig
                s = ai * spin[i] + aj * spin[j]
                gx = vel[i, 0] - vel[j, 0] + s * ny
                gy = vel[i, 1] - vel[j, 1] - s * nx
                mt = 1.0 / (1.0 / mi + 1.0 / mj + ri * ri / inertia[i] + rj * rj / inertia[j])
                ftx, fty, xx, xy = LW.tangential(nx, ny, gx, gy, nb_xi[e, 0], nb_xi[e, 1], mt * OT2,
                                              fn, mu, tau)
                nb_xi[e, 0] = xx
                nb_xi[e, 1] = xy
                fx += ftx
                fy += fty
                tq = nx * fty - ny * ftx
                tqi -= ai * tq
                trq[j] -= aj * tq
            fxi += fx
            fyi += fy
            frc[j, 0] -= fx
            frc[j, 1] -= fy
            vir += dx * fx + dy * fy
        frc[i, 0] += fxi
        frc[i, 1] += fyi
        if is_rough:
            trq[i] += tqi
    ist[S_COLL] += ncoll
    wlo, whi = BK.wall_range(space.walls)
    if whi > wlo:
        walls = space.walls
        nwall = 0
        for ii in range(n):
            i = np.uintp(ii)
            ri = rad[i]
            x = pos[i, 0]
            y = pos[i, 1]
            fl = wflag[i]
            if fl == 0 and BK.min_gap(walls, x, y, ri) > 0.0:
                continue
            mi = mass[i]
            for wl in range(wlo, whi):
                ov = -BK.wall_gap(walls, wl, x, y, ri)
                nx, ny = BK.wall_normal(walls, wl, x, y)
                if ii == stop_i and ov > stop_ov:
                    stop_ov = ov
                bit = np.int64(1) << wl
                if ov <= 0.0:
                    if fl & bit:
                        fl &= ~bit
                        if is_rough:
                            if count:
                                vs = vel[i, 0] * nx + vel[i, 1] * ny
                                tau = dt
                                if vs > 0.0:
                                    tau = dt + ov / vs
                                    if tau < 0.0:
                                        tau = 0.0
                                mt = 1.0 / (1.0 / mi + ri * ri / inertia[i])
                                c = -mt * OT2 * (tau - 0.5 * dt)
                                jx = c * wxi[i, 2 * wl]
                                jy = c * wxi[i, 2 * wl + 1]
                                vel[i, 0] += jx / mi
                                vel[i, 1] += jy / mi
                                spin[i] -= ri * (nx * jy - ny * jx) / inertia[i]
                            wxi[i, 2 * wl] = 0.0
                            wxi[i, 2 * wl + 1] = 0.0
                    continue
                deepest = max(deepest, ov + ov)
                vn = 0.0
                if is_inel:
                    vn = vp[i, 0] * nx + vp[i, 1] * ny
                fn = LW.normal_force(mi, W2, contact.dashpot, ov, vn)
                tau = dt
                if (fl & bit) == 0:
                    fl |= bit
                    if count:
                        nwall += 1
                        if is_inel or is_rough:
                            va = -(vel[i, 0] * nx + vel[i, 1] * ny)
                            if va > 0.0:
                                tau = ov / va
                                if tau > dt:
                                    tau = dt
                        if is_inel:
                            jn = LW.onset_impulse(mi, G, vn, tau, dt, fn)
                            vel[i, 0] += jn * nx / mi
                            vel[i, 1] += jn * ny / mi
                            fst[F_WALLP] += jn
                fx = fn * nx
                fy = fn * ny
                if is_rough:
                    ai = ri - ov
                    s = ai * spin[i]
                    gx = vel[i, 0] + s * ny
                    gy = vel[i, 1] - s * nx
                    mt = 1.0 / (1.0 / mi + ri * ri / inertia[i])
                    ftx, fty, xx, xy = LW.tangential(nx, ny, gx, gy, wxi[i, 2 * wl], wxi[i, 2 * wl + 1],
                                                  mt * OT2, fn, mu, tau)
                    wxi[i, 2 * wl] = xx
                    wxi[i, 2 * wl + 1] = xy
                    fx += ftx
                    fy += fty
                    trq[i] -= ai * (nx * fty - ny * ftx)
                frc[i, 0] += fx
                frc[i, 1] += fy
                fst[F_WALLP] += fn * dt
            wflag[i] = fl
        ist[S_WALL] += nwall
    elif stop_i >= 0:
        stop_ov = -np.inf
    if deepest > fst[F_MAXOV]:
        fst[F_MAXOV] = deepest
        fst[F_MAXOV_T] = ist[S_STEP] * dt
    return vir, stop_ov


@njit(**_JIT)
def _wall_gap(pos, rad, space, i):
    """Smallest distance of disk i's rim to a wall (<= 0: touching)."""
    return BK.min_gap(space.walls, pos[i, 0], pos[i, 1], rad[i])


@njit(**_JIT)
def sync_kinetic(vel, frc, imass, mass, spin, trq, inertia, hdt, ids, ptype, out, is_rough):
    """out[type] = Σ ½ m u² (+ ½ I ω² for rough disks) at the step boundary: u = v_half + F dt/2m,
    the velocity the frames record."""
    out[:] = 0.0
    for q in range(vel.shape[0]):
        uq = np.uintp(q)
        ux = vel[uq, 0] + hdt * frc[uq, 0] * imass[uq]
        uy = vel[uq, 1] + hdt * frc[uq, 1] * imass[uq]
        e = 0.5 * mass[uq] * (ux * ux + uy * uy)
        if is_rough:
            w = spin[uq] + hdt * trq[uq] / inertia[uq]
            e += 0.5 * inertia[uq] * w * w
        out[ptype[ids[uq]]] += e


@njit(inline="always", **_JIT)
def snapshot(st, sel, hdt, is_rough, o_xy, o_vel, o_img, o_spin, o_pc):
    """The step-boundary state of particles ``sel`` (nsel,) into (nsel, 2) o_xy, o_vel, o_img and
    (nsel,) o_spin (rough disks only), o_pc: position, velocity v_half + F dt/2m, image, spin
    w_half + T dt/2I, pair-collision count.  Inlined into :func:`run`."""
    pos, vel, frc, _vp, img, spin, trq, _rad, _mass, imass, inertia, pcoll = st[:12]
    for q in range(sel.shape[0]):
        p = np.uintp(sel[q])
        o_xy[q, 0] = pos[p, 0]
        o_xy[q, 1] = pos[p, 1]
        o_vel[q, 0] = vel[p, 0] + hdt * frc[p, 0] * imass[p]
        o_vel[q, 1] = vel[p, 1] + hdt * frc[p, 1] * imass[p]
        o_img[q, 0] = img[p, 0]
        o_img[q, 1] = img[p, 1]
        if is_rough:
            o_spin[q] = spin[p] + hdt * trq[p] / inertia[p]
        o_pc[q] = pcoll[p]


@njit(**_JIT)
def run(space, contact, heat, st, nb_start, nb_j, nb_flag, nb_xi, times, sel, fr, target_step, stop_i,
        init, ledger):
    """Advance the system ``st``.  ``init``: (re)build the neighbour list from scratch and compute
    the forces at the current positions (contacts present are flagged, not counted), then continue.
    Without frames (``times`` empty) the run stops at step ``target_step``; with frames it records
    every time of ``times`` (absolute, increasing, >= current time - tol) for the particles ``sel``
    into the ``Frames`` ``fr``, and stops at the first step boundary >= times[-1].  A time between
    two steps is *interpolated* inside the step: position x_k + (t - t_k) v_half (exact for the
    drift), velocity / spin linear between the step ends, counters as of t_k.  ``stop_i >= 0``
    (a box with walls): stop after the step in which disk stop_i first touches a wall; fst[F_EXIT]
    is the linearly interpolated touching time; frames after it are NaN / -1.
    ``ledger``: a ``KP.Ledger`` or None. Its energy rows are [gained in contacts (the change of the
    step-boundary kinetic energy over each step: the work of the contact and wall forces as the
    integrator applies it), injected by kicks, the current step-boundary kinetic energy]; a frame
    inside a step records them as of the step's start, like the counters.
    Returns (status, nb_start, nb_j, nb_flag, nb_xi) (the list arrays may have been reallocated)."""
    is_rough = contact.tangential_spring is not None
    is_inel = contact.dashpot is not None
    pos, vel, frc, vp, img, spin, trq, rad, mass, imass, inertia, pcoll, wflag, wxi, fst, ist, ids = st
    n = pos.shape[0]
    L = space.box
    dt = contact.dt
    hdt = 0.5 * dt
    skin = contact.skin
    tol = TOL_FRAC * dt
    nframes = times.shape[0]
    nsel = sel.shape[0]
    fst[F_EXIT] = np.nan

    if init:
        nb_start, nb_j, nb_flag, nb_xi = build_list(space, pos, rad, skin, np.zeros(0, np.int64), nb_j,
                                                    nb_flag, nb_xi, is_rough)
        ist[S_REBUILD] += 1
        fst[F_MAXDISP] = 0.0
        for q in range(n):
            wflag[q] = 0
        if is_rough:
            wxi[:, :] = 0.0
        for q in range(n):
            vp[q, 0] = vel[q, 0]
            vp[q, 1] = vel[q, 1]
        forces(space, contact, st, nb_start, nb_j, nb_flag, nb_xi, False, -1)
        # store the leapfrog velocity v_k - F_k dt / 2m (see the module docstring)
        for q in range(n):
            vel[q, 0] -= hdt * frc[q, 0] * imass[q]
            vel[q, 1] -= hdt * frc[q, 1] * imass[q]
            if is_rough:
                spin[q] -= hdt * trq[q] / inertia[q]
        if ledger is not None:
            sync_kinetic(vel, frc, imass, mass, spin, trq, inertia, hdt, ids, ledger.ptype, ledger.energy[2], is_rough)
    if ledger is not None:
        ke_new = np.zeros(ledger.energy.shape[1])
        e_start = np.zeros((2, ledger.energy.shape[1]))

    # buffers for the pre-step state of the selected particles
    b_pos = np.empty((nsel, 2))
    b_img = np.zeros((nsel, 2), np.int64)
    b_vel = np.empty((nsel, 2))
    b_spin = np.empty(nsel)
    b_pc = np.empty(nsel, np.int64)
    row = KP.frame_row(nsel)  # a frame of the selected particles, before store_frame
    f_xy, f_img, f_vel, f_spin, f_pc = row
    frame = 0
    stopped = False
    touch0 = stop_i >= 0 and _wall_gap(pos, rad, space, stop_i) <= 0.0

    while True:
        step = ist[S_STEP]
        t = step * dt
        if stopped:
            break
        # ---------------- frames at this step boundary ----------------
        while frame < nframes and times[frame] <= t + tol:
            snapshot(st, sel, hdt, is_rough, f_xy, f_vel, f_img, f_spin, f_pc)
            KP.store_frame(fr, frame, row, ist[S_COLL], L, space.periodic_x, space.periodic_y)
            if ledger is not None:
                ledger.frames[frame, 0] = ledger.energy[0]
                ledger.frames[frame, 1] = ledger.energy[1]
            frame += 1
        if touch0:
            # the followed disk already touches a wall: exit now (frames at this instant recorded)
            fst[F_EXIT] = t
            stopped = True
            break
        if nframes > 0:
            if frame == nframes:
                break
        elif step >= target_step:
            break
        # ---------------- heating kicks due at this boundary ----------------
        if heat is not None:
            while ist[S_KICK] * heat.interval <= t + tol:
                KP.kick(vel, ids, heat, ist[S_KICK])
                if ledger is not None:
                    sync_kinetic(vel, frc, imass, mass, spin, trq, inertia, hdt, ids, ledger.ptype, ke_new, is_rough)
                    for c in range(ke_new.size):
                        ledger.energy[1, c] += ke_new[c] - ledger.energy[2, c]
                        ledger.energy[2, c] = ke_new[c]
                ist[S_KICK] += 1
        # ---------------- save pre-step state if a frame falls inside this step ----------------
        t1 = (step + 1) * dt
        inside = frame < nframes and times[frame] < t1 - tol
        if inside:
            snapshot(st, sel, hdt, is_rough, b_pos, b_vel, b_img, b_spin, b_pc)
        coll0 = ist[S_COLL]
        if ledger is not None and inside:
            e_start[0] = ledger.energy[0]
            e_start[1] = ledger.energy[1]
        gap0 = 0.0
        if stop_i >= 0:
            gap0 = _wall_gap(pos, rad, space, stop_i)
        # ---------------- kick (v_k-1/2 -> v_k+1/2) + drift ----------------
        maxd2 = 0.0
        for q in range(n):
            uq = np.uintp(q)
            im = imass[uq]
            ax = frc[uq, 0] * im
            ay = frc[uq, 1] * im
            vx = vel[uq, 0] + dt * ax
            vy = vel[uq, 1] + dt * ay
            vel[uq, 0] = vx
            vel[uq, 1] = vy
            frc[uq, 0] = 0.0
            frc[uq, 1] = 0.0
            if is_rough:
                tq = trq[uq]
                if tq != 0.0:  # most disks touch nothing: skip the division
                    spin[uq] += dt * tq / inertia[uq]
                    trq[uq] = 0.0
            if is_inel:
                vp[uq, 0] = vx + hdt * ax
                vp[uq, 1] = vy + hdt * ay
            x = pos[uq, 0] + vx * dt
            y = pos[uq, 1] + vy * dt
            x, img[uq, 0] = KP.wrap(x, img[uq, 0], L, space.periodic_x)
            y, img[uq, 1] = KP.wrap(y, img[uq, 1], L, space.periodic_y)
            pos[uq, 0] = x
            pos[uq, 1] = y
            d2 = vx * vx + vy * vy
            if d2 > maxd2:
                maxd2 = d2
        # bound on the largest displacement since the last build: sum over steps of max |v| dt
        fst[F_MAXDISP] += math.sqrt(maxd2) * dt
        if fst[F_MAXDISP] > 0.5 * skin:
            nb_start, nb_j, nb_flag, nb_xi = build_list(space, pos, rad, skin, nb_start, nb_j, nb_flag,
                                                        nb_xi, is_rough)
            ist[S_REBUILD] += 1
            fst[F_MAXDISP] = 0.0
        # ---------------- forces at t_k+1, second half kick ----------------
        vir, stop_ov = forces(space, contact, st, nb_start, nb_j, nb_flag, nb_xi, True, stop_i)
        fst[F_VIRIAL] += vir * dt
        if ledger is not None:
            sync_kinetic(vel, frc, imass, mass, spin, trq, inertia, hdt, ids, ledger.ptype, ke_new, is_rough)
            for c in range(ke_new.size):
                ledger.energy[0, c] += ke_new[c] - ledger.energy[2, c]
                ledger.energy[2, c] = ke_new[c]
        ist[S_STEP] = step + 1
        # ---------------- wall touch of the followed particle ----------------
        t_exit = np.inf
        if stop_i >= 0 and stop_ov >= 0.0:
            frac = gap0 / (gap0 + stop_ov) if gap0 + stop_ov > 0.0 else 0.0
            t_exit = t + frac * dt
            fst[F_EXIT] = t_exit
            stopped = True
        # ---------------- frames inside the step (interpolated) ----------------
        if inside:
            while frame < nframes and times[frame] < t1 - tol:
                if times[frame] > t_exit:
                    break
                s = (times[frame] - t) / dt
                if s < 0.0:
                    s = 0.0
                for q in range(nsel):
                    p = np.uintp(sel[q])
                    ex = pos[p, 0] - b_pos[q, 0]
                    ey = pos[p, 1] - b_pos[q, 1]
                    if space.periodic_x is not None:
                        ex += (img[p, 0] - b_img[q, 0]) * L
                    if space.periodic_y is not None:
                        ey += (img[p, 1] - b_img[q, 1]) * L
                    f_xy[q, 0] = b_pos[q, 0] + s * ex
                    f_xy[q, 1] = b_pos[q, 1] + s * ey
                    f_img[q, 0] = b_img[q, 0]
                    f_img[q, 1] = b_img[q, 1]
                    v1x = vel[p, 0] + hdt * frc[p, 0] * imass[p]
                    v1y = vel[p, 1] + hdt * frc[p, 1] * imass[p]
                    f_vel[q, 0] = b_vel[q, 0] + s * (v1x - b_vel[q, 0])
                    f_vel[q, 1] = b_vel[q, 1] + s * (v1y - b_vel[q, 1])
                    if is_rough:
                        w1 = spin[p] + hdt * trq[p] / inertia[p]
                        f_spin[q] = b_spin[q] + s * (w1 - b_spin[q])
                    f_pc[q] = b_pc[q]
                KP.store_frame(fr, frame, row, coll0, L, space.periodic_x, space.periodic_y)
                if ledger is not None:
                    ledger.frames[frame, 0] = e_start[0]
                    ledger.frames[frame, 1] = e_start[1]
                frame += 1
    if stopped:
        KP.nan_fill(fr, frame)
    return 0, nb_start, nb_j, nb_flag, nb_xi


@njit(**_JIT)
def potential_energy(space, contact, pos, rad, mass, inertia, nb_start, nb_j, nb_xi, wxi):
    """Elastic energy stored in the normal springs (and tangential springs if rough), walls
    included.  Diagnostic (energy-conservation checks)."""
    is_rough = contact.tangential_spring is not None
    n = pos.shape[0]
    L = space.box
    W2 = contact.spring
    OT2 = KP.value(contact.tangential_spring, 0.0)
    e = 0.0
    for i in range(n):
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            dx = KP.min_image(pos[i, 0] - pos[j, 0], L, space.periodic_x)
            dy = KP.min_image(pos[i, 1] - pos[j, 1], L, space.periodic_y)
            sig = rad[i] + rad[j]
            d = math.sqrt(dx * dx + dy * dy)
            if d < sig:
                meff = mass[i] * mass[j] / (mass[i] + mass[j])
                e += 0.5 * meff * W2 * (sig - d) ** 2
                if is_rough:
                    mt = 1.0 / (1.0 / mass[i] + 1.0 / mass[j] + rad[i] ** 2 / inertia[i]
                                + rad[j] ** 2 / inertia[j])
                    e += 0.5 * mt * OT2 * (nb_xi[k, 0] ** 2 + nb_xi[k, 1] ** 2)
        r = rad[i]
        wlo, whi = BK.wall_range(space.walls)
        for wl in range(wlo, whi):
            ov = -BK.wall_gap(space.walls, wl, pos[i, 0], pos[i, 1], r)
            if ov > 0.0:
                e += 0.5 * mass[i] * W2 * ov * ov
        if is_rough and whi > wlo:
            mt = 1.0 / (1.0 / mass[i] + r * r / inertia[i])
            for wl in range(wxi.shape[1]):
                e += 0.5 * mt * OT2 * wxi[i, wl] ** 2
    return e
