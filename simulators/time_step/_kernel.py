"""Numba kernels of the time-step (soft-disk, spring-dashpot DEM) engine (private; see ``engine.py``).

Contract
--------
Pure functions on plain NumPy arrays; nothing is compiled at import time (``cache=True``, compiled
lazily on first call).  Time is kept on an absolute integer grid: t_k = k * dt with the step counter
k = ``ist[S_STEP]`` (no accumulated rounding).

Compile-time specialisation: the first four arguments of :func:`run` / :func:`forces`
(per, inel, rough, heat) are each ``None`` (effect absent) or ``True``.  Their *types* make every
effect combination a distinct compiled (and separately cached) specialisation; the branches of absent
effects are pruned, so an elastic smooth periodic run executes no wall, damping, spin/torque or
heating code.  :func:`effect_args` turns the bit flags below into these arguments.

    PERIODIC = 1   (else reflecting walls at x, y in {0, L})
    INELASTIC = 2  (normal dashpot, e_n < 1)
    ROUGH = 4      (Cundall-Strack tangential spring, spin, torques)
    HEATING = 8    (Gaussian velocity kicks every ``interval``)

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
    disp (N, 2) f8 unused (kept for the call signature)
    spin, trq, inertia (N,) f8 (rough; spin is the half-step w_k - T_k dt/2I; else dummies)
    rad, mass, imass (N,) f8;  pcoll (N,) i8 contacts begun per particle
    wflag (N,) i8  bit w set = touching wall w (0: x=0, 1: x=L, 2: y=0, 3: y=L); wxi (N, 8) f8
                   tangential springs of the 4 wall contacts (rough; else (0, 8))
    nb_start (N+1,) i8, nb_j (M,) i8  half Verlet list (j > i, distance < R_i + R_j + skin), rebuilt
                   when sum over steps of max_i |v_half,i| dt (fst[F_MAXDISP], a bound on the largest
                   displacement) exceeds skin / 2
    nb_flag (M,) i8  1 = pair in contact;  nb_xi (M, 2) f8 tangential springs (rough; else (0, 2))
    fpar f8 params, ipar i8 params, fst f8 state, ist i8 state (see the constants below)
"""
import math

import numpy as np
from granxr.simulators._jit import JitOptions, gauss_pair_h, kick_hash, wrap_periodic  # ziggurat normals
from numba import njit

PERIODIC = 1
INELASTIC = 2
ROUGH = 4
HEATING = 8

# fpar
P_L = 0
P_DT = 1
P_W2 = 2
P_G = 3
P_OT2 = 4
P_MU = 5
P_KICK_STD = 6
P_INTERVAL = 7
P_SKIN = 8
P_W = 9
NFPAR = 10
# ipar
I_N = 0
I_NC = 1
I_SEED = 2
I_ZEROMOM = 3
NIPAR = 4
# fst
F_VIRIAL = 0
F_EXIT = 1
F_MAXDISP = 2
NFST = 3
# ist
S_STEP = 0
S_COLL = 1
S_WALL = 2
S_KICK = 3
S_REBUILD = 4
NIST = 5

#: sample times within TOL_FRAC * dt of a step boundary are recorded at that boundary
TOL_FRAC = 1e-6


def effect_args(flags):
    """Bit flags -> the four specialisation arguments of :func:`run`."""
    return tuple(True if flags & b else None for b in (PERIODIC, INELASTIC, ROUGH, HEATING))


_JIT: JitOptions = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_JIT)
def tangential(nx, ny, gx, gy, xix, xiy, kt, fn, mu, dt):
    """Cundall-Strack spring update (scalars): rotate the spring xi into the tangent plane (keeping
    its length), add the tangential contact-point displacement g_t dt, force -k_t xi capped at
    mu fn (mu < 0: no cap; the spring is then shortened to the cap).  Returns (ftx, fty, xix, xiy)."""
    xn = xix * nx + xiy * ny
    old2 = xix * xix + xiy * xiy
    xix -= xn * nx
    xiy -= xn * ny
    new2 = xix * xix + xiy * xiy
    if new2 > 0.0:
        f = math.sqrt(old2 / new2)
        xix *= f
        xiy *= f
    gn = gx * nx + gy * ny
    xix += (gx - gn * nx) * dt
    xiy += (gy - gn * ny) * dt
    ftx = -kt * xix
    fty = -kt * xiy
    if mu >= 0.0:
        fmax = mu * fn
        ft2 = ftx * ftx + fty * fty
        if ft2 > fmax * fmax:
            s = fmax / math.sqrt(ft2)
            ftx *= s
            fty *= s
            if kt > 0.0:
                xix = -ftx / kt
                xiy = -fty / kt
    return ftx, fty, xix, xiy


@njit(**_JIT)
def build_list(per, pos, rad, L, nc, w, skin, ostart, oj, oflag, oxi, is_rough):
    """Half Verlet list (j > i, |r_ij| < R_i + R_j + skin) from a counting-sort cell list, carrying
    over the contact flags / tangential springs of the old list.  Returns (start, j, flag, xi)."""
    is_per = per is not None
    n = pos.shape[0]
    ncell = nc * nc
    cell = np.empty(n, np.int64)
    cstart = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        cx = int(math.floor(pos[i, 0] / w))
        cy = int(math.floor(pos[i, 1] / w))
        cx = min(max(cx, 0), nc - 1)
        cy = min(max(cy, 0), nc - 1)
        c = cy * nc + cx
        cell[i] = c
        cstart[c + 1] += 1
    for c in range(ncell):
        cstart[c + 1] += cstart[c]
    fill = cstart[:ncell].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        c = cell[i]
        order[fill[c]] = i
        fill[c] += 1
    hL = 0.5 * L
    start = np.empty(n + 1, np.int64)
    nbj = np.empty(0, np.int64)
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
            for ddy in range(-1, 2):
                ny_ = cy + ddy
                if ny_ < 0 or ny_ >= nc:
                    if not is_per:
                        continue
                    ny_ = (ny_ + nc) % nc
                for ddx in range(-1, 2):
                    nx_ = cx + ddx
                    if nx_ < 0 or nx_ >= nc:
                        if not is_per:
                            continue
                        nx_ = (nx_ + nc) % nc
                    cc = ny_ * nc + nx_
                    for q in range(cstart[cc], cstart[cc + 1]):
                        j = order[q]
                        if j <= i:
                            continue
                        dx = xi - pos[j, 0]
                        dy = yi - pos[j, 1]
                        if is_per:
                            if dx > hL:
                                dx -= L
                            elif dx < -hL:
                                dx += L
                            if dy > hL:
                                dy -= L
                            elif dy < -hL:
                                dy += L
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
def forces(per, inel, rough, pos, vel, vp, spin, frc, trq, rad, mass, inertia, pcoll, wflag, wxi,
           nb_start, nb_j, nb_flag, nb_xi, fpar, ist, count, stop_i):
    """Forces (and torques) at the current positions added to frc / trq; contact bookkeeping.
    ``count``: a time step (contacts that begin are counted, onset / separation corrections are
    applied to ``vel`` / ``spin``, and frc / trq were zeroed by the caller's drift loop); else
    (init / set_state) frc / trq are zeroed here and contacts present are only flagged.
    Returns (sum over pairs of r_ij . F_ij, wall overlap of particle stop_i or -inf)."""
    is_per = per is not None
    is_inel = inel is not None
    is_rough = rough is not None
    n = pos.shape[0]
    L = fpar[P_L]
    hL = 0.5 * L
    dt = fpar[P_DT]
    W2 = fpar[P_W2]
    G = fpar[P_G]
    OT2 = fpar[P_OT2]
    mu = fpar[P_MU]
    vir = 0.0
    stop_ov = -np.inf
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
            dx = xi - pos[j, 0]
            dy = yi - pos[j, 1]
            if is_per:
                if dx > hL:
                    dx -= L
                elif dx < -hL:
                    dx += L
                if dy > hL:
                    dy -= L
                elif dy < -hL:
                    dy += L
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
            fn = meff * W2 * (sig - d)
            vn = 0.0
            if is_inel:
                vn = (vp[i, 0] - vp[j, 0]) * nx + (vp[i, 1] - vp[j, 1]) * ny
                fn -= meff * G * vn
                if fn < 0.0:
                    fn = 0.0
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
                        jn = meff * G * (-vn) * (tau - 0.5 * dt)
                        if jn < -fn * 0.5 * dt:
                            jn = -fn * 0.5 * dt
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
                ftx, fty, xx, xy = tangential(nx, ny, gx, gy, nb_xi[e, 0], nb_xi[e, 1], mt * OT2,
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
    if not is_per:
        nwall = 0
        for ii in range(n):
            i = np.uintp(ii)
            ri = rad[i]
            x = pos[i, 0]
            y = pos[i, 1]
            fl = wflag[i]
            if fl == 0 and x > ri and x < L - ri and y > ri and y < L - ri:
                continue
            mi = mass[i]
            for wl in range(4):
                if wl == 0:
                    ov = ri - x
                    nx = 1.0
                    ny = 0.0
                elif wl == 1:
                    ov = x + ri - L
                    nx = -1.0
                    ny = 0.0
                elif wl == 2:
                    ov = ri - y
                    nx = 0.0
                    ny = 1.0
                else:
                    ov = y + ri - L
                    nx = 0.0
                    ny = -1.0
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
                fn = mi * W2 * ov
                vn = 0.0
                if is_inel:
                    vn = vp[i, 0] * nx + vp[i, 1] * ny
                    fn -= mi * G * vn
                    if fn < 0.0:
                        fn = 0.0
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
                            jn = mi * G * (-vn) * (tau - 0.5 * dt)
                            if jn < -fn * 0.5 * dt:
                                jn = -fn * 0.5 * dt
                            vel[i, 0] += jn * nx / mi
                            vel[i, 1] += jn * ny / mi
                fx = fn * nx
                fy = fn * ny
                if is_rough:
                    ai = ri - ov
                    s = ai * spin[i]
                    gx = vel[i, 0] + s * ny
                    gy = vel[i, 1] - s * nx
                    mt = 1.0 / (1.0 / mi + ri * ri / inertia[i])
                    ftx, fty, xx, xy = tangential(nx, ny, gx, gy, wxi[i, 2 * wl], wxi[i, 2 * wl + 1],
                                                  mt * OT2, fn, mu, tau)
                    wxi[i, 2 * wl] = xx
                    wxi[i, 2 * wl + 1] = xy
                    fx += ftx
                    fy += fty
                    trq[i] -= ai * (nx * fty - ny * ftx)
                frc[i, 0] += fx
                frc[i, 1] += fy
            wflag[i] = fl
        ist[S_WALL] += nwall
    elif stop_i >= 0:
        stop_ov = -np.inf
    return vir, stop_ov


@njit(**_JIT)
def _wall_gap(pos, rad, L, i):
    """Smallest distance of disk i's rim to a wall (<= 0: touching)."""
    r = rad[i]
    return min(pos[i, 0] - r, L - r - pos[i, 0], pos[i, 1] - r, L - r - pos[i, 1])


@njit(**_JIT)
def run(per, inel, rough, heat, pos, vel, frc, vp, disp, img, spin, trq, rad, mass, imass, inertia,
        pcoll, wflag, wxi, nb_start, nb_j, nb_flag, nb_xi, fpar, ipar, fst, ist, times, sel, o_pos,
        o_vel, o_img, o_spin, o_coll, o_pcoll, target_step, stop_i, init):
    """Advance the system.  ``init``: (re)build the neighbour list from scratch and compute the
    forces at the current positions (contacts present are flagged, not counted), then continue.
    Without frames (``times`` empty) the run stops at step ``target_step``; with frames it records
    every time of ``times`` (absolute, increasing, >= current time - tol) for the particles ``sel``
    into o_pos (k, m, 2), o_vel (k, m, 2), o_img (k, m, 2) [periodic], o_spin (k, m) [rough],
    o_coll (k,), o_pcoll (k, m), and stops at the first step boundary >= times[-1].  A time between
    two steps is *interpolated* inside the step: position x_k + (t - t_k) v_half (exact for the
    drift), velocity / spin linear between the step ends, counters as of t_k.  ``stop_i >= 0``
    (reflecting): stop after the step in which disk stop_i first touches a wall; fst[F_EXIT] is the
    linearly interpolated touching time; frames after it are NaN / -1.
    Returns (status, nb_start, nb_j, nb_flag, nb_xi) (the list arrays may have been reallocated)."""
    is_per = per is not None
    is_inel = inel is not None
    is_rough = rough is not None
    is_heat = heat is not None
    n = ipar[I_N]
    nc = ipar[I_NC]
    L = fpar[P_L]
    dt = fpar[P_DT]
    hdt = 0.5 * dt
    skin = fpar[P_SKIN]
    w = fpar[P_W]
    tol = TOL_FRAC * dt
    nframes = times.shape[0]
    nsel = sel.shape[0]
    fst[F_EXIT] = np.nan

    if init:
        nb_start, nb_j, nb_flag, nb_xi = build_list(per, pos, rad, L, nc, w, skin,
                                                    np.zeros(0, np.int64), nb_j, nb_flag, nb_xi,
                                                    is_rough)
        ist[S_REBUILD] += 1
        fst[F_MAXDISP] = 0.0
        for q in range(n):
            wflag[q] = 0
        if is_rough:
            wxi[:, :] = 0.0
        for q in range(n):
            vp[q, 0] = vel[q, 0]
            vp[q, 1] = vel[q, 1]
        forces(per, inel, rough, pos, vel, vp, spin, frc, trq, rad, mass, inertia, pcoll, wflag, wxi,
               nb_start, nb_j, nb_flag, nb_xi, fpar, ist, False, -1)
        # store the leapfrog velocity v_k - F_k dt / 2m (see the module docstring)
        for q in range(n):
            vel[q, 0] -= hdt * frc[q, 0] * imass[q]
            vel[q, 1] -= hdt * frc[q, 1] * imass[q]
            if is_rough:
                spin[q] -= hdt * trq[q] / inertia[q]

    # buffers for the pre-step state of the selected particles
    b_pos = np.empty((nsel, 2))
    b_img = np.zeros((nsel, 2), np.int64)
    b_vel = np.empty((nsel, 2))
    b_spin = np.empty(nsel)
    b_pc = np.empty(nsel, np.int64)
    frame = 0
    stopped = False
    touch0 = stop_i >= 0 and _wall_gap(pos, rad, L, stop_i) <= 0.0

    while True:
        step = ist[S_STEP]
        t = step * dt
        if stopped:
            break
        # ---------------- frames at this step boundary ----------------
        while frame < nframes and times[frame] <= t + tol:
            for q in range(nsel):
                p = np.uintp(sel[q])
                o_pos[frame, q, 0] = pos[p, 0]
                o_pos[frame, q, 1] = pos[p, 1]
                o_vel[frame, q, 0] = vel[p, 0] + hdt * frc[p, 0] * imass[p]
                o_vel[frame, q, 1] = vel[p, 1] + hdt * frc[p, 1] * imass[p]
                if is_per:
                    o_img[frame, q, 0] = img[p, 0]
                    o_img[frame, q, 1] = img[p, 1]
                if is_rough:
                    o_spin[frame, q] = spin[p] + hdt * trq[p] / inertia[p]
                o_pcoll[frame, q] = pcoll[p]
            o_coll[frame] = ist[S_COLL]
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
        if is_heat:
            interval = fpar[P_INTERVAL]
            while ist[S_KICK] * interval <= t + tol:
                std = fpar[P_KICK_STD]
                kk = ist[S_KICK]
                hk = kick_hash(ipar[I_SEED], kk)  # once per kick
                mx = 0.0
                my = 0.0
                mt_ = 0.0
                for q in range(n):
                    uq = np.uintp(q)
                    gx_, gy_ = gauss_pair_h(hk, q)
                    vel[uq, 0] += std * gx_
                    vel[uq, 1] += std * gy_
                    mx += gx_
                    my += gy_
                    mt_ += 1.0
                if ipar[I_ZEROMOM] != 0:
                    mx = std * mx / mt_
                    my = std * my / mt_
                    for q in range(n):
                        vel[q, 0] -= mx
                        vel[q, 1] -= my
                ist[S_KICK] += 1
        # ---------------- save pre-step state if a frame falls inside this step ----------------
        t1 = (step + 1) * dt
        inside = frame < nframes and times[frame] < t1 - tol
        if inside:
            for q in range(nsel):
                p = np.uintp(sel[q])
                b_pos[q, 0] = pos[p, 0]
                b_pos[q, 1] = pos[p, 1]
                b_vel[q, 0] = vel[p, 0] + hdt * frc[p, 0] * imass[p]
                b_vel[q, 1] = vel[p, 1] + hdt * frc[p, 1] * imass[p]
                if is_per:
                    b_img[q, 0] = img[p, 0]
                    b_img[q, 1] = img[p, 1]
                if is_rough:
                    b_spin[q] = spin[p] + hdt * trq[p] / inertia[p]
                b_pc[q] = pcoll[p]
        coll0 = ist[S_COLL]
        gap0 = 0.0
        if stop_i >= 0:
            gap0 = _wall_gap(pos, rad, L, stop_i)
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
                spin[uq] += dt * trq[uq] / inertia[uq]
                trq[uq] = 0.0
            if is_inel:
                vp[uq, 0] = vx + hdt * ax
                vp[uq, 1] = vy + hdt * ay
            x = pos[uq, 0] + vx * dt
            y = pos[uq, 1] + vy * dt
            if is_per:
                x, _w = wrap_periodic(x, img[uq, 0], L)
                img[uq, 0] = _w
                y, _w = wrap_periodic(y, img[uq, 1], L)
                img[uq, 1] = _w
            pos[uq, 0] = x
            pos[uq, 1] = y
            d2 = vx * vx + vy * vy
            if d2 > maxd2:
                maxd2 = d2
        # bound on the largest displacement since the last build: sum over steps of max |v| dt
        fst[F_MAXDISP] += math.sqrt(maxd2) * dt
        if fst[F_MAXDISP] > 0.5 * skin:
            nb_start, nb_j, nb_flag, nb_xi = build_list(per, pos, rad, L, nc, w, skin, nb_start, nb_j,
                                                        nb_flag, nb_xi, is_rough)
            ist[S_REBUILD] += 1
            fst[F_MAXDISP] = 0.0
        # ---------------- forces at t_k+1, second half kick ----------------
        vir, stop_ov = forces(per, inel, rough, pos, vel, vp, spin, frc, trq, rad, mass, inertia,
                              pcoll, wflag, wxi, nb_start, nb_j, nb_flag, nb_xi, fpar, ist, True,
                              stop_i)
        fst[F_VIRIAL] += vir * dt
        ist[S_STEP] = step + 1
        # ---------------- wall touch of the followed particle ----------------
        t_exit = np.inf
        if stop_i >= 0 and stop_ov >= 0.0:
            fr = gap0 / (gap0 + stop_ov) if gap0 + stop_ov > 0.0 else 0.0
            t_exit = t + fr * dt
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
                    if is_per:
                        ex += (img[p, 0] - b_img[q, 0]) * L
                        ey += (img[p, 1] - b_img[q, 1]) * L
                    x = b_pos[q, 0] + s * ex
                    y = b_pos[q, 1] + s * ey
                    if is_per:
                        ix = b_img[q, 0]
                        iy = b_img[q, 1]
                        x, ix = wrap_periodic(x, ix, L)
                        y, iy = wrap_periodic(y, iy, L)
                        o_img[frame, q, 0] = ix
                        o_img[frame, q, 1] = iy
                    o_pos[frame, q, 0] = x
                    o_pos[frame, q, 1] = y
                    v1x = vel[p, 0] + hdt * frc[p, 0] * imass[p]
                    v1y = vel[p, 1] + hdt * frc[p, 1] * imass[p]
                    o_vel[frame, q, 0] = b_vel[q, 0] + s * (v1x - b_vel[q, 0])
                    o_vel[frame, q, 1] = b_vel[q, 1] + s * (v1y - b_vel[q, 1])
                    if is_rough:
                        w1 = spin[p] + hdt * trq[p] / inertia[p]
                        o_spin[frame, q] = b_spin[q] + s * (w1 - b_spin[q])
                    o_pcoll[frame, q] = b_pc[q]
                o_coll[frame] = coll0
                frame += 1
    if stopped:
        while frame < nframes:
            for q in range(nsel):
                o_pos[frame, q, 0] = np.nan
                o_pos[frame, q, 1] = np.nan
                o_vel[frame, q, 0] = np.nan
                o_vel[frame, q, 1] = np.nan
                if is_per:
                    o_img[frame, q, 0] = -1
                    o_img[frame, q, 1] = -1
                if is_rough:
                    o_spin[frame, q] = np.nan
                o_pcoll[frame, q] = -1
            o_coll[frame] = -1
            frame += 1
    return 0, nb_start, nb_j, nb_flag, nb_xi


@njit(**_JIT)
def potential_energy(per, pos, rad, mass, inertia, nb_start, nb_j, nb_xi, wxi, fpar, is_rough):
    """Elastic energy stored in the normal springs (and tangential springs if rough), walls
    included.  Diagnostic (energy-conservation checks)."""
    is_per = per is not None
    n = pos.shape[0]
    L = fpar[P_L]
    hL = 0.5 * L
    W2 = fpar[P_W2]
    OT2 = fpar[P_OT2]
    e = 0.0
    for i in range(n):
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            dx = pos[i, 0] - pos[j, 0]
            dy = pos[i, 1] - pos[j, 1]
            if is_per:
                if dx > hL:
                    dx -= L
                elif dx < -hL:
                    dx += L
                if dy > hL:
                    dy -= L
                elif dy < -hL:
                    dy += L
            sig = rad[i] + rad[j]
            d = math.sqrt(dx * dx + dy * dy)
            if d < sig:
                meff = mass[i] * mass[j] / (mass[i] + mass[j])
                e += 0.5 * meff * W2 * (sig - d) ** 2
                if is_rough:
                    mt = 1.0 / (1.0 / mass[i] + 1.0 / mass[j] + rad[i] ** 2 / inertia[i]
                                + rad[j] ** 2 / inertia[j])
                    e += 0.5 * mt * OT2 * (nb_xi[k, 0] ** 2 + nb_xi[k, 1] ** 2)
        if not is_per:
            r = rad[i]
            for ov in (r - pos[i, 0], pos[i, 0] + r - L, r - pos[i, 1], pos[i, 1] + r - L):
                if ov > 0.0:
                    e += 0.5 * mass[i] * W2 * ov * ov
            if is_rough:
                mt = 1.0 / (1.0 / mass[i] + r * r / inertia[i])
                for wl in range(8):
                    e += 0.5 * mt * OT2 * wxi[i, wl] ** 2
    return e
