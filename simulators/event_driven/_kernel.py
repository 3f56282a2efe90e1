"""Numba kernels of the event-driven hard-disk engine (private; used by ``engine.py``).

Contract
--------
Pure functions on plain NumPy arrays; nothing is compiled at import time (``cache=True``, lazily on
first call).  All times inside the kernels are *relative* to ``fst[F_BASE]`` (absolute time =
``fst[F_BASE] + fst[F_TNOW]``); the kernels re-base periodically and at the end of every call so that
relative times stay small (precision of long runs).

Parameter records (namedtuples; numba specialises on the types of their fields, and a field that
is ``None`` for an absent effect compiles that effect away: an elastic smooth periodic run
executes no wall, spin, restitution, heating or TC code)

    space  ``_kernel_parts.Space``: box, cell side, nc, and per axis periodic (True) or walls (None)
    law    ``_kernel_parts.Law`` (the scene's ``[collisions]`` names): ``normal_restitution``
           (None: elastic), ``tangential_restitution`` beta0 (None: smooth disks) and ``friction``
           mu (None: no Coulomb cap), ``contact_duration`` t_c of the TC model (None: off)
    heat   ``_kernel_parts.Heat`` or None (no heating)
    ctl    :data:`Control`: n, tree size P, collapse window (events), re-basing period (events),
           collapse rate, mean diameter
    st     :data:`State`: the state arrays below

Arrays (N particles, nc x nc cells, P = power of two >= max(N, 2))
    ps      (N, 8) float64  per-particle record, one cache line: x, y, vx, vy, tloc, radius, spin, tlast
                            (position at local clock tloc; tlast = time of previous collision, TC only)
    mass    (N,) float64, inertia (N,) float64 (ones if not rough)
    img     (N, 2) int64    periodic image counts (unwrapped = x + img * L)
    irec    (N, 8) int32    per-particle integer record (half a cache line): 0 ev_code, 1 cand (partner of
                            the collision candidate or -1), 2 cand_cnt (partner's counter at
                            prediction), 3 counter (incremented whenever the velocity changes),
                            4-5 cell coordinates cx, cy, 6-7 nxt/prv of the doubly linked cell list
    head    (nc*nc,) int32  first particle of each cell (-1 empty)
    ev_code (irec col 0)    >= 0: collision partner; -1/-2 cross x+/x-; -3/-4 cross y+/y-;
                            -5 - w: wall w of ``space.walls`` (a geometry record of
                            :mod:`granxr.boundary_kernels`: the prediction asks it ``wall_time``,
                            the collision ``wall_touch`` and ``wall_normal``)
    cand_t  (N,) float64    time of the collision candidate (irec cols 1-2: partner, its counter);
                            the event is min(candidate, cell crossing, wall).  After a crossing only
                            the 3 newly adjacent cells are scanned if the candidate is still valid
                            (or there is none).
    tree    (2P,) int32     tournament tree of particle indices (tree[1] = next particle event;
                            leaf P + i is particle i, leaves P + N … 2P - 1 hold N at time inf)
    tree_t  (2P,) float64   the event time of each node's particle (leaf P + i: particle i's
                            predicted event, the only copy); a node's sibling is compared without
                            an indirection, updated leaf-to-root with the winner carried in
                            registers (branch-free)
    pcoll   (N,) int64      per-particle pair-collision counts
    fst     float64 state   (F_*): tnow, base, virial, collapse-window start (absolute), exit time,
                            the normal momentum taken by the walls
    ist     int64 state     (S_*): collisions, wall collisions, events, next kick index, loop
                            iterations (particle events incl. invalidated ones), window start, frames
                            done by the last call
    ids     (N,) int64      original particle id of each internal slot (the engine may keep the
                            particles sorted by cell for memory locality); heating random numbers
                            are keyed by (seed, kick index, original id)

When every particle must be predicted (start, after re-sorting, after a heating kick),
:func:`predict_all` does it in one pass: the pair candidates from :func:`pair_pass`, one half-shell
pass that evaluates each pair once over the particles counting-sorted by cell (contiguous ranges
instead of linked cells), then every crossing, wall and event in cell order, and the tournament
tree built bottom-up in O(N) (no per-particle tree updates).

Event loop invariants: every particle holds exactly one predicted event (pair collision, cell
crossing, wall) in the tree; a pair prediction is valid iff the partner's counter is unchanged;
collision roots use the stable form t = c / (-b + sqrt(b^2 - a c)) (a = |v|^2, b = r.v, c = r^2 -
sigma^2) and are rejected unless approaching (b < 0) with a real root; overlapping approaching
pairs (c < 0, b < 0) collide immediately (t = 0), which resolves round-off overlaps.
"""
import math
from collections import namedtuple

import numpy as np
from granxr import multitau as MT
from granxr import boundary_kernels as BK
from granxr.simulators import _kernel_parts as KP
from granxr.simulators import _laws as LW
from numba import njit

Law = KP.Law
Control = namedtuple("Control", ["n", "tree_size", "window", "rebase", "collapse_rate", "sigma"])
State = namedtuple("State", ["ps", "mass", "inertia", "img", "irec", "head", "cand_t", "tree", "tree_t",
                             "pcoll", "fst", "ist", "ids"])
# fst
F_TNOW = 0
F_BASE = 1
F_VIRIAL = 2
F_WIN_T0 = 3
F_EXIT = 4
F_WALLP = 5   # the normal momentum the walls took (Σ over wall collisions, the wall pressure)
NFST = 6
# ist
S_COLL = 0
S_WALL = 1
S_EVENTS = 2
S_KICK = 3
S_ITER = 4
S_WIN_IT = 5
S_FRAME = 6
NIST = 7

_JIT = KP.JIT
_REJECT = np.array([np.inf, 0.0])  # added to c of a rejected pair (ok False), of a root
_STEP_X = np.array([1, -1, 0, 0])  # the cell steps of the crossing codes -1 … -4 (x+, x-, y+, y-)
_STEP_Y = np.array([0, 0, 1, -1])


@njit(inline="always", **_JIT)
def approach(rx, ry, vx, vy, sig):
    """Collision time of a pair at separation r, relative velocity v, contact distance sig, from
    the stable root c / (sqrt(b^2 - a c) - b) (c = r^2 - sig^2, b = r.v, a = |v|^2); inf unless
    approaching (b < 0) with a real root (negative for an overlapping approaching pair).
    Branch-free: a rejected pair's c is made infinite by :data:`_REJECT`, so callers keep the
    earliest with ``min`` and an integer mask (version 7; version 6 compared (c, den) pairs
    cross-multiplied, which picks the other partner only where two times agree to about an
    ulp).  Scalars only."""
    b = rx * vx + ry * vy
    c = rx * rx + ry * ry - sig * sig
    a = vx * vx + vy * vy
    disc = b * b - a * c
    den = math.sqrt(max(disc, 0.0)) - b
    return (c + _REJECT[np.intp((b < 0.0) & (disc >= 0.0))]) / abs(den)  # den > 0 for a root


@njit(inline="always", **_JIT)
def cell_pairs(j, i, pf, irf, tnow, xi, yi, vxi, vyi, ri, shx, shy, bt, cj):
    """The pairs of particle i (at xi, yi, velocity vxi, vyi, radius ri, at time tnow) with the
    cell list starting at j, whose positions are shifted by (shx, shy) (a periodic image): the
    earliest time bt and its partner cj, updated by ``min`` and an integer mask; i itself is
    skipped.  ``pf``, ``irf``: the flat views of ``ps`` and ``irec``.  Inlined into :func:`run`."""
    while j >= 0:
        uj = np.uintp(j)
        u8 = uj << np.uintp(3)
        if uj == i:
            j = irf[u8 + np.uintp(6)]
            continue
        dtj = tnow - pf[u8 + np.uintp(4)]
        tq = approach(
            xi - (pf[u8 + np.uintp(0)] + pf[u8 + np.uintp(2)] * dtj + shx),
            yi - (pf[u8 + np.uintp(1)] + pf[u8 + np.uintp(3)] * dtj + shy),
            vxi - pf[u8 + np.uintp(2)], vyi - pf[u8 + np.uintp(3)],
            ri + pf[u8 + np.uintp(5)])
        m_ = -np.int64(tq < bt)
        cj = cj ^ ((cj ^ j) & m_)
        bt = min(bt, tq)
        j = irf[u8 + np.uintp(6)]
    return bt, cj


@njit(inline="always", **_JIT)
def tree_update(tree, tree_t, P, i, t):
    """Leaf i of the tournament tree (``tree``, ``tree_t`` (2P,)) now holds event time t: its
    path to the root is replayed with the winner carried in registers (the siblings are
    independent loads, the selects an integer mask and ``min``).  Inlined into :func:`run`."""
    tw = t
    wn = i
    pp = P + i
    tree_t[np.uintp(pp)] = tw
    while pp > 1:
        sb = tree[np.uintp(pp ^ 1)]
        tsb = tree_t[np.uintp(pp ^ 1)]
        m_ = -np.int64(tsb < tw)
        wn = wn ^ ((wn ^ sb) & m_)
        tw = min(tw, tsb)
        pp >>= 1
        tree[np.uintp(pp)] = wn
        tree_t[np.uintp(pp)] = tw


@njit(inline="always", **_JIT)
def cell_step(cx, cy, code, nc):
    """Cell (cx, cy) of an nc x nc grid after crossing code -1..-4 (x+, x-, y+, y-): returns
    (cx, cy, wx, wy), the new cell and the image step (±1 through a periodic edge, where the cell
    wraps; always 0 on a walled axis, never crossed beyond its edge cells).  Integer arithmetic
    (the direction is unpredictable).  Inlined into :func:`run`."""
    cx += _STEP_X[np.uintp(-1 - code)]
    cy += _STEP_Y[np.uintp(-1 - code)]
    wx = np.int64(cx == nc) - np.int64(cx < 0)
    wy = np.int64(cy == nc) - np.int64(cy < 0)
    return cx - wx * nc, cy - wy * nc, wx, wy


@njit(inline="always", **_JIT)
def cell_move(i, c_old, c_new, irec, head):
    """Particle i leaves cell c_old's doubly linked list (``irec`` columns 6 and 7, ``head``)
    and is pushed onto cell c_new's.  Inlined into :func:`run`."""
    pv = irec[i, 7]
    nx = irec[i, 6]
    if pv >= 0:
        irec[np.uintp(pv), 6] = nx
    else:
        head[np.uintp(c_old)] = nx
    if nx >= 0:
        irec[np.uintp(nx), 7] = pv
    h = head[np.uintp(c_new)]
    irec[i, 6] = h
    irec[i, 7] = -1
    if h >= 0:
        irec[np.uintp(h), 7] = i
    head[np.uintp(c_new)] = i


@njit(**_JIT)
def shift_clock(ps, cand_t, tree_t, t, tc):
    """Re-base every relative time by t (the kernel's clock then reads t lower): local clocks,
    event, candidate and tree times, and the TC model's last-collision times if ``tc``."""
    for q in range(ps.shape[0]):
        uq = np.uintp(q)
        ps[uq, 4] -= t
        cand_t[uq] -= t
        if tc:
            ps[uq, 7] -= t
    for q in range(tree_t.shape[0]):
        tree_t[np.uintp(q)] -= t


@njit(inline="always", **_JIT)
def position(ps, i, t):
    """(x, y) of particle i at time t, by free flight from its local clock (``ps[i, 4]``).
    Inlined."""
    dt = t - ps[i, 4]
    return ps[i, 0] + ps[i, 2] * dt, ps[i, 1] + ps[i, 3] * dt


@njit(inline="always", **_JIT)
def advance(ps, i, t):
    """Particle i moved to its :func:`position` at time t, and its local clock set to t.
    Inlined."""
    ps[i, 0], ps[i, 1] = position(ps, i, t)
    ps[i, 4] = t


@njit(**_JIT)
def advance_all(ps, t):
    """Move every particle to its position at time t (free flight from its local clock)."""
    for q in range(ps.shape[0]):
        advance(ps, np.uintp(q), t)


@njit(**_JIT)
def wall_collide(i, w, tnow, ps, mass, inertia, walls, law, ledger, ids):
    """Collision of particle i with wall w of ``walls`` (infinite mass, at rest, no spin) at
    ``tnow``: the disk is synchronised and put on contact, then Walton's rule with the wall's
    inward normal; the energy change goes into ``ledger`` (or None).
    Returns the normal impulse the wall gave (≥ 0)."""
    rough = law.tangential_restitution is not None
    advance(ps, i, tnow)
    if ledger is not None:
        ei = kinetic(i, ps, mass, inertia, rough)
    r = ps[i, 5]
    x, y = BK.wall_touch(walls, w, ps[i, 0], ps[i, 1], r)
    ps[i, 0] = x
    ps[i, 1] = y
    nx, ny = BK.wall_normal(walls, w, x, y)
    soft = False
    if law.contact_duration is not None:
        t = ps[i, 4]
        soft = t - ps[i, 7] < KP.value(law.contact_duration, 0.0)
        ps[i, 7] = t
    mi = mass[i]
    dpx, dpy, tq = LW.wall_impulse(law, nx, ny, ps[i, 2], ps[i, 3], ps[i, 6], r, mi, inertia[i], soft)
    ps[i, 2] += dpx / mi
    ps[i, 3] += dpy / mi
    if rough:
        ps[i, 6] -= r / inertia[i] * tq
    if ledger is not None:
        ledger.energy[0, ledger.ptype[ids[i]]] += kinetic(i, ps, mass, inertia, rough) - ei
    return nx * dpx + ny * dpy


@njit(**_JIT)
def build_cells(ps, cxy, head, nxt, prv, w, nc):
    """Assign cells from positions (wrapping periodic positions into [0, L) is the caller's job)."""
    n = ps.shape[0]
    head[:] = -1
    for i in range(n):
        cx = KP.cell_of(ps[i, 0], w, nc)
        cy = KP.cell_of(ps[i, 1], w, nc)
        cxy[i, 0] = cx
        cxy[i, 1] = cy
        c = cy * nc + cx
        h = head[c]
        nxt[i] = h
        prv[i] = -1
        if h >= 0:
            prv[h] = i
        head[c] = i


@njit(**_JIT)
def closest_pair(ps, cxy, head, nxt, space, tol):
    """The neighbouring pair with the smallest gap (distance / sigma - 1, negative = overlap):
    (i, j, gap), or the first pair (i, j, gap) whose overlap sigma - distance exceeds tol * sigma
    (tol = inf: scan every pair). (-1, -1, inf) without pairs."""
    n = ps.shape[0]
    L = space.box
    best = np.inf
    bi = -1
    bj = -1
    cells = np.empty(9, np.int64)
    for i in range(n):
        for k in range(KP.neighbour_cells(cxy[i, 0], cxy[i, 1], space, cells)):
            j = head[cells[k]]
            while j >= 0:
                if j > i:
                    dx = KP.min_image(ps[i, 0] - ps[j, 0], L, space.periodic_x)
                    dy = KP.min_image(ps[i, 1] - ps[j, 1], L, space.periodic_y)
                    sig = ps[i, 5] + ps[j, 5]
                    d = math.sqrt(dx * dx + dy * dy)
                    g = d / sig - 1.0
                    if g < best:
                        best = g
                        bi = i
                        bj = j
                    if sig - d > tol * sig:
                        return i, j, g
                j = nxt[j]
    return bi, bj, best


@njit(**_JIT)
def pair_candidates(space, ps, irec, cell, start, order, rec, jb, hb_t, hb_j):
    """:func:`pair_pass`, its results by particle: hb_t (candidate time, inf: none) and hb_j
    (partner, or -1)."""
    pair_pass(space, ps, irec, cell, start, order, rec, jb)
    for k in range(ps.shape[0]):
        uk = np.uintp(k)
        i = np.uintp(order[uk])
        hb_t[i] = rec[uk, 5]
        m = jb[uk]
        hb_j[i] = order[np.uintp(m)] if m >= 0 else -1


@njit(**_JIT)
def pair_pass(space, ps, irec, cell, start, order, rec, jb):
    """Earliest collision candidate of every particle, all synchronised (one clock), each pair
    evaluated once: half shell of cells (own cell after i, then E, NW, N, NE).
    Leaves, by sorted position k, rec[k, 5] the candidate's time (inf: none) and jb[k] (the
    partner's sorted position, or -1).  Used when *every* particle is predicted (start,
    re-sorting, heating kicks): half the pair evaluations of N full scans.  Both disks' bests
    are updated by their times with ``min`` and integer masks (float selects compile to branches
    that mispredict on a gas).

    The particles are first counting-sorted by cell into ``rec`` (N, 8) float64 (x, y, vx, vy,
    radius, best time, unused (a row is 64 bytes), scratch; ``order`` (N,) int64 sorted
    position -> particle, ``start`` (nc*nc + 1,) int64 first sorted position of each cell,
    ``jb`` (N,) int64 partner's sorted position, ``cell`` (N,) int64 work array): a half shell
    is then at most 4 contiguous ranges
    (own cell + E, the 3 cells above, a wrapped E / NW / NE cell), scanned without per-cell
    branches on empty cells."""
    is_px = space.periodic_x is not None
    is_py = space.periodic_y is not None
    L = space.box
    nc = space.nc
    n = ps.shape[0]
    for i in range(n):
        cell[i] = irec[i, 5] * nc + irec[i, 4]
    KP.count_sort(cell, start, order)
    for k in range(n):
        uk = np.uintp(k)
        i = np.uintp(order[uk])
        rec[uk, 0] = ps[i, 0]
        rec[uk, 1] = ps[i, 1]
        rec[uk, 2] = ps[i, 2]
        rec[uk, 3] = ps[i, 3]
        rec[uk, 4] = ps[i, 5]
        rec[uk, 5] = np.inf
        jb[uk] = -1
    rf = rec.reshape(n * 8)
    seen = 0
    seg = np.empty((4, 2), np.int64)
    sh = np.empty((4, 2))
    for k in range(n):
        uk = np.uintp(k)
        i = np.uintp(order[uk])
        cx = irec[i, 4]
        cy = irec[i, 5]
        row = cy * nc
        # the ranges of the half shell (sorted positions, periodic image shift of the partners)
        seg[0, 0] = k + 1
        seg[0, 1] = start[np.uintp(row + cx + (2 if cx + 1 < nc else 1))]
        sh[0, 0] = 0.0
        sh[0, 1] = 0.0
        ns = 1
        if is_px and cx + 1 == nc:  # E wraps to cell (0, cy)
            seg[1, 0] = start[np.uintp(row)]
            seg[1, 1] = start[np.uintp(row + 1)]
            sh[1, 0] = L
            sh[1, 1] = 0.0
            ns = 2
        ry = cy + 1
        shy = 0.0
        if ry == nc:
            ry = 0 if is_py else -1
            shy = L
        if ry >= 0:
            ra = ry * nc
            seg[ns, 0] = start[np.uintp(ra + max(cx - 1, 0))]
            seg[ns, 1] = start[np.uintp(ra + min(cx + 1, nc - 1) + 1)]
            sh[ns, 0] = 0.0
            sh[ns, 1] = shy
            ns += 1
            if is_px and cx == 0:  # NW wraps to cell (nc - 1, ry)
                seg[ns, 0] = start[np.uintp(ra + nc - 1)]
                seg[ns, 1] = start[np.uintp(ra + nc)]
                sh[ns, 0] = -L
                sh[ns, 1] = shy
                ns += 1
            elif is_px and cx == nc - 1:  # NE wraps to cell (0, ry)
                seg[ns, 0] = start[np.uintp(ra)]
                seg[ns, 1] = start[np.uintp(ra + 1)]
                sh[ns, 0] = L
                sh[ns, 1] = shy
                ns += 1
        u8 = uk << np.uintp(3)
        xi = rf[u8]
        yi = rf[u8 + np.uintp(1)]
        vxi = rf[u8 + np.uintp(2)]
        vyi = rf[u8 + np.uintp(3)]
        ri = rf[u8 + np.uintp(4)]
        bti = rf[u8 + np.uintp(5)]
        cji = jb[uk]
        for q in range(ns):
            shx = sh[q, 0]
            shy = sh[q, 1]
            for m in range(seg[q, 0], seg[q, 1]):
                um = np.uintp(m)
                m8 = um << np.uintp(3)
                # the pair's time, then both bests by min and an integer mask (float selects
                # here compile to branches that mispredict on a gas)
                tq = approach(xi - (rf[m8] + shx), yi - (rf[m8 + np.uintp(1)] + shy),
                              vxi - rf[m8 + np.uintp(2)], vyi - rf[m8 + np.uintp(3)], ri + rf[m8 + np.uintp(4)])
                mi = -np.int64(tq < bti)
                cji = cji ^ ((cji ^ m) & mi)
                bti = min(bti, tq)
                htm = rf[m8 + np.uintp(5)]
                mj = -np.int64(tq < htm)
                rf[m8 + np.uintp(5)] = min(htm, tq)
                jm = jb[um]
                jb[um] = jm ^ ((jm ^ k) & mj)
                seen ^= jm
        rf[u8 + np.uintp(5)] = bti
        jb[uk] = cji
    # the partners read get a second use, so the compiler keeps their loads unconditional
    # instead of moving them into a branch on the comparison (a mispredicted one)
    rec[0, 7] = seen


@njit(**_JIT)
def predict_all(space, ps, irec, cand_t, tree, tree_t, tnow, cs_cell, cs_start, cs_order, cs_rec, cs_jb):
    """Predict every particle at ``tnow`` and rebuild the tournament tree bottom-up (start,
    re-sorting, heating kicks): all synchronised, the pair candidates from the symmetric pass
    (:func:`pair_pass`), then each particle's cell crossing or wall and its event, in one
    branch-light pass over the particles; the tree (``tree`` (2P,)) is built in O(P).
    The events are those :func:`run`'s per-particle prediction gives, up to the partner where two
    candidates' times are equal (scanned in another order).  The arithmetic is written out in
    both: the crossing as an inlined function shared with the loop cost the elastic engine
    5–7 %, ``python benchmarks/compare_builds.py --base HEAD --rounds 3``)."""
    is_px = space.periodic_x is not None
    is_py = space.periodic_y is not None
    n = ps.shape[0]
    nc = space.nc
    w = space.cell
    inf = np.inf
    P = tree.shape[0] // 2
    advance_all(ps, tnow)
    pair_pass(space, ps, irec, cs_cell, cs_start, cs_order, cs_rec, cs_jb)
    for k in range(n):  # in cell order: the pair pass's records are read in sequence
        uk = np.uintp(k)
        i = np.uintp(cs_order[uk])
        xi = cs_rec[uk, 0]
        yi = cs_rec[uk, 1]
        vxi = cs_rec[uk, 2]
        vyi = cs_rec[uk, 3]
        cx = irec[i, 4]
        cy = irec[i, 5]
        pxp = vxi > 0.0
        pyp = vyi > 0.0
        bx = (cx + 1) * w if pxp else cx * w
        by = (cy + 1) * w if pyp else cy * w
        tx = (bx - xi) / vxi
        ty = (by - yi) / vyi
        if not is_px:
            tx = inf if (cx == nc - 1 and pxp) or (cx == 0 and not pxp) else tx
        if not is_py:
            ty = inf if (cy == nc - 1 and pyp) or (cy == 0 and not pyp) else ty
        tx = inf if vxi == 0.0 else tx
        ty = inf if vyi == 0.0 else ty
        # the selects on the signs and on which time is first are arithmetic: as branches they
        # mispredict half the time on a gas (this loop then cost 3x more)
        xfirst = np.int64(tx <= ty)
        best = min(tx, ty)
        code = (np.int64(pyp) - 4) + (np.int64(pxp) - np.int64(pyp) + 2) * xfirst
        tw, ww = BK.wall_time(space.walls, xi, yi, vxi, vyi, cs_rec[uk, 4])
        if tw < best:
            best = tw
            code = -5 - ww
        best = max(best, 0.0)
        m = cs_jb[uk]
        mc = max(m, 0)
        cj = np.int64(cs_order[np.uintp(mc)]) * (m >= 0) - (m < 0)
        cbest = max(cs_rec[uk, 5], 0.0)
        irec[i, 1] = cj
        cand_t[i] = tnow + cbest
        irec[i, 2] = irec[np.uintp(max(cj, 0)), 3]  # read only with a partner (cj >= 0)
        cfirst = np.int64(cbest < best)
        best = min(cbest, best)
        code = code + (cj - code) * cfirst
        tree_t[np.uintp(P) + i] = tnow + best
        irec[i, 0] = code
    for q in range(P):
        tree[np.uintp(P + q)] = min(q, n)
    for q in range(n, P):  # the padding leaves: particle n, never due
        tree_t[np.uintp(P + q)] = inf
    for k in range(P - 1, 0, -1):
        a_ = tree[np.uintp(2 * k)]
        b_ = tree[np.uintp(2 * k + 1)]
        ta = tree_t[np.uintp(2 * k)]
        tb = tree_t[np.uintp(2 * k + 1)]
        tree[np.uintp(k)] = a_ if ta <= tb else b_
        tree_t[np.uintp(k)] = min(ta, tb)  # ta at a tie


@njit(inline="always", **_JIT)
def kinetic(i, ps, mass, inertia, rough):
    """½ m v² (+ ½ I ω² for rough disks) of particle i."""
    e = 0.5 * mass[i] * (ps[i, 2] * ps[i, 2] + ps[i, 3] * ps[i, 3])
    if rough:
        e += 0.5 * inertia[i] * ps[i, 6] * ps[i, 6]
    return e


@njit(inline="always", **_JIT)
def collide(i, j, tnow, ps, mass, inertia, law, space, ledger, ids, stats):
    """The pair collision of i and j at ``tnow``: both synchronised, Walton's rule applied (the TC
    model's collisions within t_c of a previous one are elastic and smooth); returns the virial
    r_ij . dp_i.  Inlined: one step of :func:`run`'s loop (the cell crossing and the prediction
    stay written out in the loop: as functions, inlined or not, they make the whole engine
    markedly slower, as ``python benchmarks/compare_builds.py`` shows; the crossing's list
    update, :func:`cell_move`, its step, :func:`cell_step`, a disk's free flight, :func:`advance`,
    and the tree's, :func:`tree_update`, inline without a cost)."""
    is_rough = law.tangential_restitution is not None
    is_tc = law.contact_duration is not None
    L = space.box
    advance(ps, i, tnow)
    advance(ps, j, tnow)
    dx = KP.min_image(ps[i, 0] - ps[j, 0], L, space.periodic_x)
    dy = KP.min_image(ps[i, 1] - ps[j, 1], L, space.periodic_y)
    soft = False
    if is_tc:
        tcd = KP.value(law.contact_duration, 0.0)
        soft = tnow - ps[i, 7] < tcd or tnow - ps[j, 7] < tcd
        ps[i, 7] = tnow
        ps[j, 7] = tnow
    mi = mass[i]
    mj = mass[j]
    if ledger is not None:
        ei = kinetic(i, ps, mass, inertia, is_rough)
        ej = kinetic(j, ps, mass, inertia, is_rough)
    if stats is not None:
        vxi, vyi, vxj, vyj = ps[i, 2], ps[i, 3], ps[j, 2], ps[j, 3]
    if is_rough:
        dpx, dpy, tq = LW.pair_impulse(law, dx, dy, ps[i, 2], ps[i, 3], ps[j, 2], ps[j, 3], ps[i, 6],
                                       ps[j, 6], ps[i, 5], ps[j, 5], mi, mj, inertia[i], inertia[j], soft)
        ps[i, 6] -= ps[i, 5] / inertia[i] * tq
        ps[j, 6] -= ps[j, 5] / inertia[j] * tq
    else:
        dpx, dpy, tq = LW.pair_impulse(law, dx, dy, ps[i, 2], ps[i, 3], ps[j, 2], ps[j, 3], 0.0, 0.0, 0.0,
                                       0.0, mi, mj, 1.0, 1.0, soft)
    ps[i, 2] += dpx / mi
    ps[i, 3] += dpy / mi
    ps[j, 2] -= dpx / mj
    ps[j, 3] -= dpy / mj
    if ledger is not None:
        ledger.energy[0, ledger.ptype[ids[i]]] += kinetic(i, ps, mass, inertia, is_rough) - ei
        ledger.energy[0, ledger.ptype[ids[j]]] += kinetic(j, ps, mass, inertia, is_rough) - ej
    if stats is not None:
        ti = stats.ptype[ids[i]]
        tj = stats.ptype[ids[j]]
        stats.sums[0, ti] += (dpx * vxi + dpy * vyi) / mi
        stats.sums[1, ti] += vxi * vxi + vyi * vyi
        stats.sums[2, ti] += 1.0
        stats.sums[0, tj] -= (dpx * vxj + dpy * vyj) / mj
        stats.sums[1, tj] += vxj * vxj + vyj * vyj
        stats.sums[2, tj] += 1.0
    return dx * dpx + dy * dpy


@njit(**_JIT)
def collapsed(ps, ctl, ist, fst, t_abs):
    """The inelastic-collapse guard at absolute time ``t_abs``, once a window of ``ctl.window``
    loop iterations has passed: True if the window's iterations per particle per unit time
    exceed ``ctl.collapse_rate`` times the rms speed over the mean diameter; else the next
    window starts (ist[S_WIN_IT], fst[F_WIN_T0]) and False."""
    n = ps.shape[0]
    el = t_abs - fst[F_WIN_T0]
    v2 = 0.0
    for q in range(n):
        v2 += ps[q, 2] * ps[q, 2] + ps[q, 3] * ps[q, 3]
    vr = math.sqrt(v2 / n)
    rate = (ist[S_ITER] - ist[S_WIN_IT]) / (n * el)
    if not (rate <= ctl.collapse_rate * vr / ctl.sigma):
        return True
    ist[S_WIN_IT] = ist[S_ITER]
    fst[F_WIN_T0] = t_abs
    return False


@njit(**_JIT)
def tau_sample(tau, ps, img, ids, L, tnow):
    """A correlator sample at ``tnow``: every particle's unwrapped position and velocity, by
    original id, into level 0 of ``tau`` (a ``granxr.multitau.Tau``)."""
    h = np.uintp(MT.slot(tau))
    for q in range(ps.shape[0]):
        uq = np.uintp(q)
        c = np.uintp(tau.col[ids[uq]])
        x, y = position(ps, uq, tnow)
        tau.bx[0, h, 0, c] = x + img[uq, 0] * L
        tau.bx[0, h, 1, c] = y + img[uq, 1] * L
        tau.bv[0, h, 0, c] = ps[uq, 2]
        tau.bv[0, h, 1, c] = ps[uq, 3]
    MT.settle(tau, h)


@njit(**_JIT)
def record_frame(fr, frame, row, ps, img, pcoll, sel, tnow, ncoll, space, ledger):
    """Frame ``frame`` of the particles ``sel`` at ``tnow`` into the ``Frames`` ``fr``, through
    the work row ``row`` (``KP.frame_row``); the ledger's energies too (or None)."""
    f_xy, f_img, f_vel, f_spin, f_pc = row
    for q in range(sel.shape[0]):
        p = np.uintp(sel[q])
        f_xy[q, 0], f_xy[q, 1] = position(ps, p, tnow)
        f_img[q, 0] = img[p, 0]
        f_img[q, 1] = img[p, 1]
        f_vel[q, 0] = ps[p, 2]
        f_vel[q, 1] = ps[p, 3]
        f_spin[q] = ps[p, 6]
        f_pc[q] = pcoll[p]
    KP.store_frame(fr, frame, row, ncoll, space.box, space.periodic_x, space.periodic_y)
    if ledger is not None:
        ledger.frames[frame, 0] = ledger.energy[0]
        ledger.frames[frame, 1] = ledger.energy[1]


@njit(**_JIT)
def heat_kick(ps, mass, irec, ids, heat, ist, tnow, ledger):
    """Heating kick number ``ist[S_KICK]`` at ``tnow``: every particle synchronised (positions
    move with the velocities before the kick), kicked (``KP.kick``), its counter incremented
    (every prediction is stale); the energy gained goes into ``ledger`` (or None).  The kick and
    event counters ``ist[S_KICK]``, ``ist[S_EVENTS]`` count it."""
    k = ist[S_KICK]
    advance_all(ps, tnow)
    if ledger is not None:
        KP.add_kinetic(ps[:, 2:4], mass, ids, ledger.ptype, ledger.energy[1], -1.0)
    KP.kick(ps[:, 2:4], ids, heat, k)
    if ledger is not None:
        KP.add_kinetic(ps[:, 2:4], mass, ids, ledger.ptype, ledger.energy[1], 1.0)
    for q in range(ps.shape[0]):
        irec[np.uintp(q), 3] += 1
    ist[S_KICK] += 1
    ist[S_EVENTS] += 1


@njit(**_JIT)
def pair_work(n, nc):
    """The work arrays of :func:`predict_all`'s pair pass for n particles in nc x nc cells:
    (cell (n,), start (nc*nc + 1,), order (n,), rec (n, 8), jb (n,))."""
    return (np.empty(n, np.int64), np.empty(nc * nc + 1, np.int64), np.empty(n, np.int64),
            np.empty((n, 8)), np.empty(n, np.int64))


@njit(**_JIT)
def finish(ps, cand_t, tree_t, fst, tnow, base, tc, resumable):
    """The end of :func:`run`: every particle synchronised at tnow and the clock re-based to it
    (unless the state is not ``resumable``, after a collapse); the clock and base stored in fst."""
    if resumable:
        advance_all(ps, tnow)  # every local clock is tnow, then 0 after the shift
        shift_clock(ps, cand_t, tree_t, tnow, tc)
        base += tnow
        tnow = 0.0
    fst[F_TNOW] = tnow
    fst[F_BASE] = base


@njit(**_JIT)
def run(space, law, heat, ctl, st, times, sel, fr, stop_i, rebuild, max_iter, ledger, tau, stats):
    """Advance the system ``st`` through ``times`` (absolute, increasing), recording frames of
    particles ``sel`` into the ``Frames`` ``fr`` (pass empty ``sel`` for no recording).
    ``stop_i >= 0`` (a box with walls): stop at the first wall event of particle stop_i (not
    performed); later rows are NaN / -1 and fst[F_EXIT] is set.
    ``rebuild``: predict every particle and rebuild the tree first (after init/set_state).
    ``max_iter``: return early (status 2) once ist[S_ITER] reaches it; ist[S_FRAME] = frames done.
    ``ledger``: a ``KP.Ledger`` (the energy gained per type in collisions and kicks, recorded at
    every frame) or None (no ledger arithmetic compiled in).
    ``tau``: a ``granxr.multitau.Tau`` (online correlators: every particle's unwrapped position and
    velocity pushed at each of its sample times up to the last of ``times``) or None.
    ``stats``: a ``KP.Stats`` (per type, over pair collisions: Σ Δv·v, Σ v² before, count) or
    None (none of its arithmetic compiled in).
    On return all particles are synchronised at the last time and the clock is re-based.
    Returns 0 (ok), 1 (inelastic collapse detected; state then is not resumable) or 2 (max_iter)."""
    is_px = space.periodic_x is not None
    is_py = space.periodic_y is not None
    is_tc = law.contact_duration is not None
    ps, mass, inertia, img, irec, head, cand_t, tree, tree_t, pcoll, fst, ist, ids = st

    n = ctl.n
    nc = space.nc
    P = ctl.tree_size
    L = space.box
    w = space.cell
    inf = np.inf
    nframes = times.shape[0]
    window = ctl.window
    rebase_every = ctl.rebase

    pending = np.empty(2, np.int64)  # the particles to predict after an event (1 or 2)
    pf = ps.reshape(n * 8)       # flat views: constant-stride addressing in the neighbour loop
    irf = irec.reshape(n * 8)
    npend = 0
    pmode = 0
    tnow = fst[F_TNOW]
    base = fst[F_BASE]
    status = 0
    frame = 0
    fst[F_EXIT] = np.nan
    next_rebase = ist[S_ITER] + rebase_every

    cs_cell, cs_start, cs_order, cs_rec, cs_jb = pair_work(n, nc)
    row = KP.frame_row(sel.shape[0])  # a frame of the selected particles, before store_frame
    while True:
        # ---------------- (re)predict pending particles ----------------
        if rebuild:
            # every particle: synchronise, all pair candidates in one symmetric pass, the tree in O(N)
            predict_all(space, ps, irec, cand_t, tree, tree_t, tnow, cs_cell, cs_start, cs_order, cs_rec, cs_jb)
            rebuild = False
            npend = 0
        for q in range(npend):
            ii = pending[np.uintp(q)]
            i = np.uintp(ii)
            advance(ps, i, tnow)
            xi = ps[i, 0]
            yi = ps[i, 1]
            vxi = ps[i, 2]
            vyi = ps[i, 3]
            ri = ps[i, 5]
            cx = irec[i, 4]
            cy = irec[i, 5]
            # cell crossing (branch-free selects)
            pxp = vxi > 0.0
            pyp = vyi > 0.0
            bx = (cx + 1) * w if pxp else cx * w
            by = (cy + 1) * w if pyp else cy * w
            tx = (bx - xi) / vxi
            ty = (by - yi) / vyi
            # no crossing out of the edge cells of a walled axis (walls come first)
            if not is_px:
                tx = inf if (cx == nc - 1 and pxp) or (cx == 0 and not pxp) else tx
            if not is_py:
                ty = inf if (cy == nc - 1 and pyp) or (cy == 0 and not pyp) else ty
            tx = inf if vxi == 0.0 else tx
            ty = inf if vyi == 0.0 else ty
            # arithmetic selects (as branches on the signs they mispredict half the time)
            xfirst = np.int64(tx <= ty)
            best = min(tx, ty)
            code = (np.int64(pyp) - 4) + (np.int64(pxp) - np.int64(pyp) + 2) * xfirst
            tw, ww = BK.wall_time(space.walls, xi, yi, vxi, vyi, ri)
            if tw < best:
                best = tw
                code = -5 - ww
            best = max(best, 0.0)
            tcross = best
            ccross = code
            # pair collisions: full 3x3 neighbourhood, or only the 3 cells that became adjacent after
            # a cell crossing (then the stored candidate is kept if its partner is unchanged)
            xlo = -1
            xhi = 1
            ylo = -1
            yhi = 1
            bt = inf
            cj = -1
            if pmode != 0:
                oj = irec[i, 1]
                if oj < 0 or irec[i, 2] == irec[np.uintp(oj), 3]:
                    # no candidate, or one whose partner is unchanged: every other pair with the
                    # old neighbours is already predicted (by i before, or by the partner since)
                    if oj >= 0:
                        bt = cand_t[i] - tnow
                        cj = oj
                    if pmode == -1:
                        xlo = 1
                    elif pmode == -2:
                        xhi = -1
                    elif pmode == -3:
                        ylo = 1
                    else:
                        yhi = -1
            if (cx > 0) & (cx < nc - 1) & (cy > 0) & (cy < nc - 1):
                # away from the box edge every neighbour cell exists and has no image shift:
                # row-major cell indices, no per-cell image arithmetic (the loop below is then empty)
                for ddy in range(ylo, yhi + 1):
                    rb = (cy + ddy) * nc + cx
                    for ddx in range(xlo, xhi + 1):
                        bt, cj = cell_pairs(head[np.uintp(rb + ddx)], i, pf, irf, tnow, xi, yi, vxi, vyi, ri,
                                            0.0, 0.0, bt, cj)
                ylo = 1
                yhi = 0
            for ddy in range(ylo, yhi + 1):
                ny_, shy, oky = KP.cell_image(cy + ddy, nc, L, space.periodic_y)
                if not oky:
                    continue
                for ddx in range(xlo, xhi + 1):
                    nx_, shx, okx = KP.cell_image(cx + ddx, nc, L, space.periodic_x)
                    if not okx:
                        continue
                    bt, cj = cell_pairs(head[np.uintp(ny_ * nc + nx_)], i, pf, irf, tnow, xi, yi, vxi, vyi, ri,
                                        shx, shy, bt, cj)
            cbest = max(bt, 0.0)
            irec[i, 1] = cj
            cand_t[i] = tnow + cbest
            irec[i, 2] = irec[np.uintp(max(cj, 0)), 3]  # read only with a partner (cj >= 0)
            cfirst = np.int64(cbest < tcross)
            best = min(cbest, tcross)
            code = ccross + (cj - ccross) * cfirst
            irec[i, 0] = code
            tree_update(tree, tree_t, P, ii, tnow + best)
        npend = 0
        if ist[S_ITER] >= max_iter:
            status = 2
            break

        # ---------------- collapse guard & re-basing ----------------
        if ist[S_ITER] - ist[S_WIN_IT] >= window and collapsed(ps, ctl, ist, fst, base + tnow):
            status = 1
            break
        if ist[S_ITER] >= next_rebase:
            next_rebase = ist[S_ITER] + rebase_every
            shift_clock(ps, cand_t, tree_t, tnow, is_tc)
            base += tnow
            tnow = 0.0

        # ---------------- next thing to do ----------------
        i = np.uintp(tree[1])
        tev = tree_t[1]
        ttar = times[frame] - base
        tkick = inf
        if heat is not None:
            tkick = ist[S_KICK] * heat.interval - base
        if tau is not None:
            ttau = MT.due(tau) - base
            if ttau <= ttar and ttau <= tev and ttau <= tkick:
                if ttau > tnow:
                    tnow = ttau
                tau_sample(tau, ps, img, ids, L, tnow)
                continue
        if ttar <= tev and ttar <= tkick:
            if ttar > tnow:
                tnow = ttar
            record_frame(fr, frame, row, ps, img, pcoll, sel, tnow, ist[S_COLL], space, ledger)
            frame += 1
            if frame == nframes:
                break
            continue
        if heat is not None:
            if tkick < tev:
                if tkick > tnow:
                    tnow = tkick
                heat_kick(ps, mass, irec, ids, heat, ist, tnow, ledger)
                rebuild = True  # every velocity changed: predict every particle
                continue

        # ---------------- particle event ----------------
        ist[S_ITER] += 1
        if tev > tnow:
            tnow = tev
        code = irec[i, 0]
        if code >= 0:
            j = np.uintp(code)
            if irec[i, 2] != irec[j, 3]:
                pending[0] = i
                npend = 1
                pmode = 0
                continue
            fst[F_VIRIAL] += collide(i, j, tnow, ps, mass, inertia, law, space, ledger, ids, stats)
            irec[i, 3] += 1
            irec[j, 3] += 1
            pcoll[i] += 1
            pcoll[j] += 1
            ist[S_COLL] += 1
            ist[S_EVENTS] += 1
            pending[0] = i
            pending[1] = j
            npend = 2
            pmode = 0
            continue
        if code >= -4:
            # cell crossing: synchronise, step (through a periodic edge: wrap, count the image;
            # integer arithmetic, the direction is unpredictable), relink the cell lists
            advance(ps, i, tnow)
            cx = irec[i, 4]
            cy = irec[i, 5]
            c_old = cy * nc + cx
            cx, cy, wx, wy = cell_step(cx, cy, code, nc)
            ps[i, 0] -= wx * L
            ps[i, 1] -= wy * L
            img[i, 0] += wx
            img[i, 1] += wy
            cell_move(i, c_old, cy * nc + cx, irec, head)
            irec[i, 4] = cx
            irec[i, 5] = cy
            ist[S_EVENTS] += 1
            pending[0] = i
            npend = 1
            pmode = code
            continue
        # wall collision
        if stop_i >= 0 and i == np.uintp(stop_i):
            fst[F_EXIT] = base + tnow
            KP.nan_fill(fr, frame)
            frame = nframes
            break
        fst[F_WALLP] += wall_collide(i, -5 - code, tnow, ps, mass, inertia, space.walls, law, ledger, ids)
        irec[i, 3] += 1
        ist[S_WALL] += 1
        ist[S_EVENTS] += 1
        pending[0] = i
        npend = 1
        pmode = 0

    ist[S_FRAME] = frame
    finish(ps, cand_t, tree_t, fst, tnow, base, is_tc, status != 1)
    return status
