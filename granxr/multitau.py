"""Online multiple-tau correlators of the MSD and the velocity autocorrelation, per particle type.

The multiple-tau scheme of Ramírez, Sukumaran, Vorselaars and Likhtman, J. Chem. Phys. 133,
154103 (2010) (also LAMMPS's ``fix ave/correlate/long``): level 0 keeps the last ``p`` samples
(taken every δ) of every particle and correlates each new sample with them (lags 0 … p−1 δ);
every ``m`` samples of level l make one sample of level l+1, which correlates at lags
k·m^(l+1)·δ, k = p/m … p−1. Memory is O(N·p·L) for L = O(log T) levels, work O(N·p) per sample.

Contract::

    c = MultiTau(types (N,) int 0..n_types-1, n_types, dt, duration, points=16, average=2)
    c.push(x, v)        # x: unwrapped positions, v: velocities, both (B, N, 2): B samples, δ apart
    c.push(x, v, image, box, rows)   # x wrapped, image (B, N, 2) counts, box (2,); samples rows only
    lag, msd, vacf, pairs = c.result()
    # lag (K,) increasing, msd (n_types, K) <|r(t0+τ) - r(t0)|²>, vacf (n_types, K) <v(t0)·v(t0+τ)>,
    # both averaged over the type's particles and the time origins; pairs (K,) time origins

    c = MultiTau(..., shells=S, box=(Lx, Ly), masses=m (N,))   # and the transverse currents
    n, j = c.currents()
    # n (K, 2) int: the box's wavevectors k = 2π (n_x / Lx, n_y / Ly) of the S smallest |k|
    # (one of each ±k pair); j (n_samples, K) complex: at every sample
    # j_⊥(k, t) = Σ_i (m_i / m̄) v_i·ê_⊥ exp(i k·r_i), ê_⊥ = (−k_y, k_x) / |k|

    c = MultiTau(..., bulk=Bulk(follow, region, margin, origin_every, walls=boundary),
                 box=(Lx, Ly), radii=R (N,))                # and the bulk escapes
    lag, msd, count, exits = c.bulk_result()
    # lag (F,) = 0, δ, … (F − 1) δ; msd (n_types, F) <|r(t0+τ) − r(t0)|²> over the disks that
    # were in the central disc at the origin t0 and have not reached a wall by t0 + τ; count
    # (n_types, F) those disks; exits (n_types, F) the disks first found at a wall at lag τ

The bulk escapes are the paper's escape protocol read off a stationary walled gas online (the
frame-based version is :func:`granxr.analyses.bulk.bulk_escapes`, which gives the same numbers
on the same samples): at every origin (every ``origin_every``, rounded to samples) each disk
whose centre is within ``region`` of the box's centre (a periodic axis is wrapped first) and
whose surface is farther than ``margin`` from every wall is followed for ``follow`` (F samples;
an origin is taken only if the run lasts that long after it), until its surface is within ``margin`` of a wall (detected at the samples). Origins closer than
``follow`` overlap: ⌈F / origin step⌉ origin sets run staggered, each with its own origin
positions (S x 2 x N floats). Work O(N S) per sample.

The currents are the viscosity's raw data (:mod:`granxr.analyses.viscosity`): their series
is kept whole (n_samples x K complex numbers, megabytes for the longest runs) so that their
autocorrelation C_⊥(k, t) and structure factor S_⊥(k) come from it after the run, with no
particle frames. They cost 4 trigonometric functions and K complex products per particle and
sample; a correlator without them (``shells=0``) computes nothing for them.

Engines feed it from inside their kernels (no frames made for its samples): ``c.state`` is the
numba record :data:`Tau` of its arrays, with the sample clock (samples k = 0 … n−1 at the
absolute times ``t0 + k·dt``; ``c.start(t0)`` sets t0). A kernel, at :func:`due` (the next
sample time, ``inf`` when all are taken), writes each particle's unwrapped position and velocity
into row :func:`slot` of level 0 at column ``col[id]`` and calls :func:`settle`.

Positions and velocities move up the levels differently:

* velocities as the mean of the m samples (the averaged scheme of Ramírez et al.): the VACF at
  lag τ on level l is that of velocities averaged over windows w = m^l δ, which differs from the
  point VACF by O((w/τ)² τ² C''(τ)), small since τ ≥ (p/m) w (for a C(τ) ∝ 1/τ tail, a relative
  ~(w/τ)²/3 ≤ 1/(3 (p/m)²): 0.5 % at p = 16, m = 2);
* positions as the newest of the m samples (sampled, not averaged): the MSD at every lag is then
  the exact time-origin average over the origins the level holds (averaging would lower a
  diffusive MSD by 2dD·w/3, a relative w/(3τ): up to 4 % at p = 16, m = 2).

So both agree with the frame-based estimators within their statistical error (the MSD exactly
in expectation; the VACF within the bias above).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numba
import numpy as np

from granxr import boundary_kernels as BK

__all__ = ["Bulk", "MultiTau", "Tau", "due", "slot", "settle", "wavevectors"]

#: The correlator's arrays, as a kernel takes them: ``bx``, ``bv`` (L, p, 2, N) level buffers
#: (component planes; column q holds the particle ``order[q]``, types contiguous: ``starts``
#: (n_types + 1,)), ``sched`` (3, L) int64
#: the levels' head, filled and count (the same for every particle), ``msd``, ``vcf``
#: (n_types, L, p) sums, ``npair`` (L, p) origins, ``col`` (N,) the column of each particle id,
#: ``clock`` (3,) float64 (t0, dt, number of samples), ``tick`` (1,) int64 samples taken;
#: ``p``, ``m`` the points and the averaging; the transverse currents: ``kint`` (K, 2) int64
#: wavevector indices, ``kbox`` (2,) box sides, ``wm`` (N,) m_i / m̄ by column, ``jk``
#: (n_samples, K) complex128 (K = 0: none); the bulk escapes: ``bpar`` (6,) float64 (region,
#: margin, centre x, centre y, x walled, y walled), ``bstep`` (2,) int64 (origin step in
#: samples, origin sets S), ``brad`` (N,) radii by column, ``borig`` (S, 2, N) origin positions,
#: ``bact`` (S, N) uint8 followed, ``bsum`` (n_types, F) sums of |Δr|², ``bcnt``, ``bexit``
#: (n_types, F) int64 (F = 0: none), ``bwalls`` the walls' geometry record
#: (:mod:`granxr.boundary_kernels`; None without bulk escapes) that the gaps are measured to.
Tau = namedtuple("Tau", ["bx", "bv", "sched", "msd", "vcf", "npair", "starts", "col", "clock",
                         "tick", "p", "m", "kint", "kbox", "wm", "jk", "bpar", "bstep", "brad",
                         "borig", "bact", "bsum", "bcnt", "bexit", "bwalls"])

#: What the bulk escapes follow (module docstring): ``follow`` and ``origin_every`` in time,
#: ``region`` and ``margin`` in length, ``walls`` the box (a :class:`granxr.boundary.Boundary`
#: with walls).
Bulk = namedtuple("Bulk", ["follow", "region", "margin", "origin_every", "walls"])


def wavevectors(shells: int) -> np.ndarray:
    """(K, 2) int64: the integer vectors n of the ``shells`` smallest nonzero |n|² on the
    square lattice, one of each ±n pair (n_x > 0, or n_x = 0 < n_y), by |n|² then n."""
    if shells <= 0:
        return np.zeros((0, 2), np.int64)
    r = 1
    while True:
        ns = [(a, b) for a in range(0, r + 1) for b in range(-r, r + 1) if (a > 0 or b > 0)]
        norms = sorted({a * a + b * b for a, b in ns})
        if len(norms) >= shells and norms[shells - 1] <= r * r:
            keep = set(norms[:shells])
            out = sorted((a * a + b * b, a, b) for a, b in ns if a * a + b * b in keep)
            return np.array([(a, b) for _, a, b in out], np.int64)
        r += 1


@numba.njit(cache=True, fastmath=True, error_model="numpy")
def _currents(tau, h):
    """Add sample ``tick`` of level 0 row h to the transverse currents (``jk``)."""
    K = tau.kint.shape[0]
    if K == 0:
        return
    s = tau.tick[0]
    if s >= tau.jk.shape[0]:
        return
    nmax = 0
    for kk in range(K):
        nmax = max(nmax, abs(tau.kint[kk, 0]), abs(tau.kint[kk, 1]))
    px = np.empty(nmax + 1, np.complex128)
    py = np.empty(2 * nmax + 1, np.complex128)
    ex = np.empty(K)
    ey = np.empty(K)
    for kk in range(K):  # ê_⊥ = (−k_y, k_x) / |k|
        kx = 2.0 * np.pi * tau.kint[kk, 0] / tau.kbox[0]
        ky = 2.0 * np.pi * tau.kint[kk, 1] / tau.kbox[1]
        a = np.sqrt(kx * kx + ky * ky)
        ex[kk] = -ky / a
        ey[kk] = kx / a
    acc = np.zeros(K, np.complex128)
    wx = 2.0 * np.pi / tau.kbox[0]
    wy = 2.0 * np.pi / tau.kbox[1]
    uh = np.uintp(h)
    for q in range(tau.bx.shape[3]):
        uq = np.uintp(q)
        zx = complex(np.cos(wx * tau.bx[0, uh, 0, uq]), np.sin(wx * tau.bx[0, uh, 0, uq]))
        zy = complex(np.cos(wy * tau.bx[0, uh, 1, uq]), np.sin(wy * tau.bx[0, uh, 1, uq]))
        px[0] = 1.0
        py[nmax] = 1.0
        for r in range(1, nmax + 1):
            px[r] = px[r - 1] * zx
            py[nmax + r] = py[nmax + r - 1] * zy
            py[nmax - r] = py[nmax + r].conjugate()
        vx = tau.bv[0, uh, 0, uq]
        vy = tau.bv[0, uh, 1, uq]
        w = tau.wm[uq]
        for kk in range(K):
            acc[kk] += w * (ex[kk] * vx + ey[kk] * vy) * px[tau.kint[kk, 0]] * py[nmax + tau.kint[kk, 1]]
    for kk in range(K):
        tau.jk[s, kk] = acc[kk]


@numba.njit(cache=True, fastmath=True, error_model="numpy")
def _bulk(tau, h):
    """Add sample ``tick`` of level 0 row h to the bulk escapes (``bsum``, ``bcnt``, ``bexit``)."""
    F = tau.bsum.shape[1]
    if F == 0:
        return
    tick = tau.tick[0]
    step, sets = tau.bstep[0], tau.bstep[1]
    period = step * sets
    r2 = tau.bpar[0] * tau.bpar[0]
    margin, cx, cy = tau.bpar[1], tau.bpar[2], tau.bpar[3]
    wx, wy = tau.bpar[4] > 0, tau.bpar[5] > 0
    Lx, Ly = tau.kbox[0], tau.kbox[1]
    uh = np.uintp(h)
    for s in range(sets):
        lag = tick - s * step
        if lag < 0:
            continue
        lag = lag % period
        if lag >= F:
            continue
        us = np.uintp(s)
        if lag == 0 and tick + F > tau.clock[2]:  # only origins followed to the end
            for q in range(tau.bact.shape[1]):
                tau.bact[us, np.uintp(q)] = 0
            continue
        for t in range(tau.starts.size - 1):
            for q in range(tau.starts[t], tau.starts[t + 1]):
                uq = np.uintp(q)
                x = tau.bx[0, uh, 0, uq]
                y = tau.bx[0, uh, 1, uq]
                gap = BK.min_gap(tau.bwalls, x, y, tau.brad[uq])
                if lag == 0:
                    xr = x if wx else x - Lx * np.floor(x / Lx)
                    yr = y if wy else y - Ly * np.floor(y / Ly)
                    inside = (xr - cx) ** 2 + (yr - cy) ** 2 < r2 and gap > margin
                    tau.bact[us, uq] = 1 if inside else 0
                    if inside:
                        tau.borig[us, 0, uq] = x
                        tau.borig[us, 1, uq] = y
                        tau.bcnt[t, 0] += 1
                elif tau.bact[us, uq]:
                    if gap <= margin:
                        tau.bact[us, uq] = 0
                        tau.bexit[t, lag] += 1
                    else:
                        dx = x - tau.borig[us, 0, uq]
                        dy = y - tau.borig[us, 1, uq]
                        tau.bsum[t, lag] += dx * dx + dy * dy
                        tau.bcnt[t, lag] += 1


@numba.njit(cache=True, fastmath=True, error_model="numpy")
def due(tau):
    """The absolute time of the next sample; inf when every sample is taken."""
    k = tau.tick[0]
    if k >= tau.clock[2]:
        return np.inf
    return tau.clock[0] + k * tau.clock[1]


@numba.njit(cache=True, fastmath=True, error_model="numpy")
def slot(tau):
    """Advance level 0 by one sample and return the row the caller fills (bx[0, h], bv[0, h])."""
    h = tau.sched[0, 0] + 1
    if h == tau.p:
        h = 0
    tau.sched[0, 0] = h
    if tau.sched[1, 0] < tau.p:
        tau.sched[1, 0] += 1
    return h


@numba.njit(cache=True, fastmath=True, error_model="numpy")
def _correlate4(tau, level, h, k):
    """Add lags k … k+3 of row h of ``level`` to the sums: the MSD, then the VACF, each in one
    pass over the particles that loads the newest sample once for the four lags."""
    p = tau.p
    bx, bv, starts = tau.bx, tau.bv, tau.starts
    ul, uh = np.uintp(level), np.uintp(h)
    j0 = np.uintp((h - k) % p)
    j1 = np.uintp((h - k - 1) % p)
    j2 = np.uintp((h - k - 2) % p)
    j3 = np.uintp((h - k - 3) % p)
    for t in range(starts.size - 1):
        s0 = s1 = s2 = s3 = 0.0
        for q in range(starts[t], starts[t + 1]):  # indexed (unsigned: no wraparound checks)
            uq = np.uintp(q)
            x0 = bx[ul, uh, 0, uq]
            x1 = bx[ul, uh, 1, uq]
            d0 = x0 - bx[ul, j0, 0, uq]
            d1 = x1 - bx[ul, j0, 1, uq]
            s0 += d0 * d0 + d1 * d1
            d0 = x0 - bx[ul, j1, 0, uq]
            d1 = x1 - bx[ul, j1, 1, uq]
            s1 += d0 * d0 + d1 * d1
            d0 = x0 - bx[ul, j2, 0, uq]
            d1 = x1 - bx[ul, j2, 1, uq]
            s2 += d0 * d0 + d1 * d1
            d0 = x0 - bx[ul, j3, 0, uq]
            d1 = x1 - bx[ul, j3, 1, uq]
            s3 += d0 * d0 + d1 * d1
        tau.msd[t, level, k] += s0
        tau.msd[t, level, k + 1] += s1
        tau.msd[t, level, k + 2] += s2
        tau.msd[t, level, k + 3] += s3
        s0 = s1 = s2 = s3 = 0.0
        for q in range(starts[t], starts[t + 1]):
            uq = np.uintp(q)
            w0 = bv[ul, uh, 0, uq]
            w1 = bv[ul, uh, 1, uq]
            s0 += w0 * bv[ul, j0, 0, uq] + w1 * bv[ul, j0, 1, uq]
            s1 += w0 * bv[ul, j1, 0, uq] + w1 * bv[ul, j1, 1, uq]
            s2 += w0 * bv[ul, j2, 0, uq] + w1 * bv[ul, j2, 1, uq]
            s3 += w0 * bv[ul, j3, 0, uq] + w1 * bv[ul, j3, 1, uq]
        tau.vcf[t, level, k] += s0
        tau.vcf[t, level, k + 1] += s1
        tau.vcf[t, level, k + 2] += s2
        tau.vcf[t, level, k + 3] += s3
    return k + 4


@numba.njit(cache=True, fastmath=True, error_model="numpy")
def _correlate1(tau, level, h, k):
    """Add lag k of row h of ``level`` to the sums."""
    p = tau.p
    bx, bv, starts = tau.bx, tau.bv, tau.starts
    ul, uh = np.uintp(level), np.uintp(h)
    uj = np.uintp((h - k) % p)
    for t in range(starts.size - 1):
        sx = 0.0
        sv = 0.0
        for q in range(starts[t], starts[t + 1]):
            uq = np.uintp(q)
            d0 = bx[ul, uh, 0, uq] - bx[ul, uj, 0, uq]
            d1 = bx[ul, uh, 1, uq] - bx[ul, uj, 1, uq]
            sx += d0 * d0 + d1 * d1
            sv += bv[ul, uh, 0, uq] * bv[ul, uj, 0, uq] + bv[ul, uh, 1, uq] * bv[ul, uj, 1, uq]
        tau.msd[t, level, k] += sx
        tau.vcf[t, level, k] += sv
    return k + 1


@numba.njit(cache=True, fastmath=True, error_model="numpy")
def settle(tau, h):
    """Correlate row h of level 0 (just filled, after :func:`slot`) with the samples held, and
    move it up the levels: every m samples of a level make one sample of the next, the newest
    position and the mean of the m velocities. Counts the sample (``tick``)."""
    p, m = tau.p, tau.m
    bx, bv, sched = tau.bx, tau.bv, tau.sched
    L = bx.shape[0]
    N = bx.shape[3]
    _currents(tau, h)
    _bulk(tau, h)
    level = 0
    while True:
        k = 0 if level == 0 else p // m
        for j in range(k, sched[1, level]):
            tau.npair[level, j] += 1
        while k < sched[1, level]:  # four lags a pass while four are held, then one by one
            k = _correlate4(tau, level, h, k) if sched[1, level] - k >= 4 else _correlate1(tau, level, h, k)
        sched[2, level] += 1
        if sched[2, level] < m or level + 1 == L:
            break
        sched[2, level] = 0
        up = level + 1  # the newest position of this level, the mean of its m newest velocities
        hu = sched[0, up] + 1
        if hu == p:
            hu = 0
        sched[0, up] = hu
        if sched[1, up] < p:
            sched[1, up] += 1
        ul, uh, uu, uhu = np.uintp(level), np.uintp(h), np.uintp(up), np.uintp(hu)
        ua = np.uintp((h - m + 1) % p)   # the oldest of the m, summed first (then in order)
        for q in range(N):
            uq = np.uintp(q)
            bx[uu, uhu, 0, uq] = bx[ul, uh, 0, uq]
            bx[uu, uhu, 1, uq] = bx[ul, uh, 1, uq]
        if m == 2:
            for q in range(N):
                uq = np.uintp(q)
                bv[uu, uhu, 0, uq] = (bv[ul, ua, 0, uq] + bv[ul, uh, 0, uq]) / m
                bv[uu, uhu, 1, uq] = (bv[ul, ua, 1, uq] + bv[ul, uh, 1, uq]) / m
        else:
            for q in range(N):
                uq = np.uintp(q)
                a0 = 0.0
                a1 = 0.0
                for r in range(m):
                    ur = np.uintp((h - m + 1 + r) % p)
                    a0 += bv[ul, ur, 0, uq]
                    a1 += bv[ul, ur, 1, uq]
                bv[uu, uhu, 0, uq] = a0 / m
                bv[uu, uhu, 1, uq] = a1 / m
        level, h = up, hu
    tau.tick[0] += 1


@numba.njit(cache=True, fastmath=True, error_model="numpy")
def _push(tau, xs, img, box, vs, rows):
    """Samples b in ``rows`` of positions xs[b] + img[b] · box (N, 2) (``img`` None: xs is
    unwrapped) and velocities vs[b] (N, 2), particles by id, into ``tau``."""
    col = tau.col
    for b in rows:
        h = np.uintp(slot(tau))
        for i in range(vs.shape[1]):
            c = np.uintp(col[i])
            if img is None:
                tau.bx[0, h, 0, c] = xs[b, i, 0]
                tau.bx[0, h, 1, c] = xs[b, i, 1]
            else:
                tau.bx[0, h, 0, c] = xs[b, i, 0] + img[b, i, 0] * box[0]
                tau.bx[0, h, 1, c] = xs[b, i, 1] + img[b, i, 1] * box[1]
            tau.bv[0, h, 0, c] = vs[b, i, 0]
            tau.bv[0, h, 1, c] = vs[b, i, 1]
        settle(tau, h)


class MultiTau:
    """Per-type MSD and VACF accumulated over a run's samples (see module docstring)."""

    def __init__(self, types: np.ndarray, n_types: int, dt: float, duration: float,
                 points: int = 16, average: int = 2, shells: int = 0, box=None, masses=None,
                 bulk: Bulk | None = None, radii=None):
        types = np.asarray(types, dtype=np.int64)
        if points % average or points < 2 * average:
            raise ValueError(f"points must be a multiple of average and >= 2 average, got {points}, {average}")
        self.p, self.m, self.dt = int(points), int(average), float(dt)
        # particles stored type by type: each type's sums are one contiguous loop
        order = np.argsort(types, kind="stable")
        col = np.empty_like(order)
        col[order] = np.arange(order.size)
        self.counts = np.bincount(types, minlength=n_types)
        starts = np.concatenate([[0], np.cumsum(self.counts)]).astype(np.int64)
        self.n_samples = int(np.floor(duration / dt + 1e-9)) + 1
        # levels until the longest lag p m^l δ passes the duration
        L = 1 + max(0, math.ceil(math.log(max(self.n_samples / self.p, 1.0), self.m))) + 1
        N = types.size
        sched = np.zeros((3, L), np.int64)
        sched[0] = -1
        kint = wavevectors(int(shells))
        if (kint.shape[0] or bulk is not None) and box is None:
            raise ValueError("transverse currents and bulk escapes need the box sides (box=)")
        kbox = np.broadcast_to(np.asarray(1.0 if box is None else box, dtype=np.float64), (2,)).copy()
        mass = np.ones(N) if masses is None else np.asarray(masses, dtype=np.float64)
        wm = np.empty(N)
        wm[col] = mass / mass.mean()  # by column
        bpar, bstep, brad, F, sets = np.zeros(6), np.ones(2, np.int64), np.zeros(N), 0, 0
        bwalls = None
        if bulk is not None:
            F = int(round(bulk.follow / self.dt)) + 1
            step = max(1, int(round(bulk.origin_every / self.dt)))
            sets = -(-F // step)
            if not (F >= 2 and bulk.region > 0 and bulk.margin >= 0 and bulk.walls.walls):
                raise ValueError(f"bulk escapes need follow >= dt, region > 0, margin >= 0 and a wall, got {bulk}")
            if radii is None:
                raise ValueError("bulk escapes need the radii (radii=)")
            bpar = np.array([bulk.region, bulk.margin, kbox[0] / 2, kbox[1] / 2,
                             float(not bulk.walls.periodic[0]), float(not bulk.walls.periodic[1])])
            bwalls = bulk.walls.kernel_walls
            bstep = np.array([step, sets], np.int64)
            brad[col] = np.broadcast_to(np.asarray(radii, dtype=np.float64), (N,))
        self.state = Tau(np.zeros((L, self.p, 2, N)), np.zeros((L, self.p, 2, N)), sched, np.zeros((n_types, L, self.p)), np.zeros((n_types, L, self.p)),
                         np.zeros((L, self.p), np.int64), starts, col,
                         np.array([0.0, self.dt, float(self.n_samples)]), np.zeros(1, np.int64),
                         self.p, self.m, kint, kbox, wm,
                         np.zeros((self.n_samples if kint.shape[0] else 0, kint.shape[0]), np.complex128),
                         bpar, bstep, brad, np.zeros((sets, 2, N)), np.zeros((sets, N), np.uint8),
                         np.zeros((n_types, F)), np.zeros((n_types, F), np.int64), np.zeros((n_types, F), np.int64),
                         bwalls)

    def start(self, t0: float) -> None:
        """Take the samples at the absolute times t0 + k·dt, k = 0 … n_samples − 1 (kernels)."""
        self.state.clock[0] = float(t0)

    @property
    def taken(self) -> int:
        """Samples taken so far."""
        return int(self.state.tick[0])

    @property
    def nbytes(self) -> int:
        st = self.state
        return sum(a.nbytes for a in (st.bx, st.bv, st.msd, st.vcf, st.npair, st.jk, st.borig, st.bact,
                                      st.bsum, st.bcnt, st.bexit))

    def bulk_result(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lag (F,), msd (n_types, F), count (n_types, F), exits (n_types, F)): the bulk
        escapes (module docstring); msd is NaN where no disk is followed."""
        st = self.state
        F = st.bsum.shape[1]
        with np.errstate(invalid="ignore", divide="ignore"):
            msd = np.where(st.bcnt > 0, st.bsum / np.maximum(st.bcnt, 1), np.nan)
        return np.arange(F) * self.dt, msd, st.bcnt.copy(), st.bexit.copy()

    @property
    def bulk_origins(self) -> int:
        """The bulk escapes' origins taken (every origin step, while a whole follow fits)."""
        F = self.state.bsum.shape[1]
        return 0 if F == 0 or self.n_samples < F else (self.n_samples - F) // int(self.state.bstep[0]) + 1

    def currents(self) -> tuple[np.ndarray, np.ndarray]:
        """(n (K, 2) int, j (n_samples, K) complex): the transverse currents (module docstring)."""
        return self.state.kint.copy(), self.state.jk.copy()

    def push(self, x: np.ndarray, v: np.ndarray, image: np.ndarray | None = None,
             box: np.ndarray | None = None, rows: np.ndarray | None = None) -> None:
        """Samples (S, N, 2), consecutive, δ apart: positions ``x`` (unwrapped, or wrapped with
        their periodic ``image`` counts and the ``box`` sides) and velocities ``v``; of them only
        the samples ``rows`` (indices into S, increasing; default all)."""
        x = np.asarray(x, dtype=np.float64)
        rows = np.arange(x.shape[0]) if rows is None else np.asarray(rows, dtype=np.int64)
        sides = np.broadcast_to(np.asarray(0.0 if box is None else box, dtype=np.float64), (2,)).copy()
        _push(self.state, x, None if image is None else np.asarray(image), sides,
              np.asarray(v, dtype=np.float64), rows)

    def result(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lag (K,), msd (n_types, K), vacf (n_types, K), pairs (K,)): the lags with origins."""
        st = self.state
        lags, cols = [], []
        for level in range(st.npair.shape[0]):
            for k in range(0 if level == 0 else self.p // self.m, self.p):
                if st.npair[level, k] > 0:
                    lags.append(k * self.m ** level * self.dt)
                    cols.append((level, k))
        lv = np.array([c[0] for c in cols], dtype=np.int64)
        kv = np.array([c[1] for c in cols], dtype=np.int64)
        pairs = st.npair[lv, kv]
        denom = np.maximum(self.counts, 1)[:, None] * pairs[None, :]
        msd = st.msd[:, lv, kv] / denom
        vacf = st.vcf[:, lv, kv] / denom
        empty = self.counts == 0
        msd[empty] = np.nan
        vacf[empty] = np.nan
        return np.array(lags), msd, vacf, pairs
