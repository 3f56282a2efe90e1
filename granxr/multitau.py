"""Online multiple-tau correlators of the MSD and the velocity autocorrelation, per particle type.

The multiple-tau scheme of Ramírez, Sukumaran, Vorselaars and Likhtman, J. Chem. Phys. 133,
154103 (2010) (also LAMMPS's ``fix ave/correlate/long``): level 0 keeps the last ``p`` samples
(taken every δ) of every particle and correlates each new sample with them (lags 0 … p−1 δ);
every ``m`` samples of level l make one sample of level l+1, which correlates at lags
k·m^(l+1)·δ, k = p/m … p−1. Memory is O(N·p·L) for L = O(log T) levels, work O(N·p) per sample.

Contract::

    c = MultiTau(types (N,) int 0..n_types-1, n_types, dt, duration, points=16, average=2)
    c.push(x, v)        # x: unwrapped positions, v: velocities, both (B, N, 2): B samples, δ apart
    lag, msd, vacf, pairs = c.result()
    # lag (K,) increasing, msd (n_types, K) <|r(t0+τ) - r(t0)|²>, vacf (n_types, K) <v(t0)·v(t0+τ)>,
    # both averaged over the type's particles and the time origins; pairs (K,) time origins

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

import numba
import numpy as np

__all__ = ["MultiTau"]

#: particles correlated together through a block of samples (their buffers, p · 4 · 8 bytes each,
#: stay in cache; below it one block: the work, not the memory, is the bound)
BLOCK = 4096


@numba.njit(cache=True, fastmath=True, error_model="numpy")
def _push(xs, vs, order, starts, bx, bv, acc_v, head, filled, count, msd, vcf, npair, p, m, block):
    """Push samples xs[b], vs[b] (N, 2), b = 0 … B-1, through the levels (see module docstring),
    particles taken in ``order`` (type by type). bx, bv (L, p, 2, N) level buffers (component
    planes); acc_v (L, 2, N) velocity sums for the next level; head, filled, count (L,) int64 the
    levels' schedule (the same for every particle); msd, vcf (n_types, L, p) sums; npair (L, p).

    Particles go ``block`` at a time through all B samples (the schedule replayed for each
    block): a block's buffers stay in cache, instead of every sample streaming all N particles'
    p-deep buffers through memory."""
    L = bx.shape[0]
    n_types = starts.size - 1
    N = xs.shape[1]
    head0 = head.copy()
    filled0 = filled.copy()
    count0 = count.copy()
    for q0 in range(0, N, block):
        q1 = min(q0 + block, N)
        head[:] = head0
        filled[:] = filled0
        count[:] = count0
        for b in range(xs.shape[0]):
            level = 0
            while level < L:
                h = (head[level] + 1) % p
                head[level] = h
                if filled[level] < p:
                    filled[level] += 1
                if level == 0:
                    for q in range(q0, q1):
                        i = order[q]
                        bx[0, h, 0, q] = xs[b, i, 0]
                        bx[0, h, 1, q] = xs[b, i, 1]
                        bv[0, h, 0, q] = vs[b, i, 0]
                        bv[0, h, 1, q] = vs[b, i, 1]
                else:  # the newest position of the level below, the mean of its m velocities
                    hb = head[level - 1]
                    for q in range(q0, q1):
                        bx[level, h, 0, q] = bx[level - 1, hb, 0, q]
                        bx[level, h, 1, q] = bx[level - 1, hb, 1, q]
                        bv[level, h, 0, q] = acc_v[level - 1, 0, q] / m
                        bv[level, h, 1, q] = acc_v[level - 1, 1, q] / m
                        acc_v[level - 1, 0, q] = 0.0
                        acc_v[level - 1, 1, q] = 0.0
                k0 = 0 if level == 0 else p // m
                ul, uh = np.uintp(level), np.uintp(h)
                for k in range(k0, filled[level]):
                    j = (h - k) % p
                    uj = np.uintp(j)
                    if q0 == 0:
                        npair[level, k] += 1
                    for t in range(n_types):
                        lo = max(starts[t], q0)
                        hi = min(starts[t + 1], q1)
                        sx = 0.0
                        sv = 0.0
                        for q in range(lo, hi):  # indexed (unsigned: no wraparound checks), not sliced
                            uq = np.uintp(q)
                            d0 = bx[ul, uh, 0, uq] - bx[ul, uj, 0, uq]
                            d1 = bx[ul, uh, 1, uq] - bx[ul, uj, 1, uq]
                            sx += d0 * d0 + d1 * d1
                            sv += bv[ul, uh, 0, uq] * bv[ul, uj, 0, uq] + bv[ul, uh, 1, uq] * bv[ul, uj, 1, uq]
                        msd[t, level, k] += sx
                        vcf[t, level, k] += sv
                for q in range(q0, q1):
                    acc_v[level, 0, q] += bv[level, h, 0, q]
                    acc_v[level, 1, q] += bv[level, h, 1, q]
                count[level] += 1
                if count[level] < m:
                    break
                count[level] = 0
                level += 1


class MultiTau:
    """Per-type MSD and VACF accumulated over a run's samples (see module docstring)."""

    def __init__(self, types: np.ndarray, n_types: int, dt: float, duration: float,
                 points: int = 16, average: int = 2):
        types = np.asarray(types, dtype=np.int64)
        if points % average or points < 2 * average:
            raise ValueError(f"points must be a multiple of average and >= 2 average, got {points}, {average}")
        self.p, self.m, self.dt = int(points), int(average), float(dt)
        # particles stored type by type: each type's sums are one contiguous loop
        self.order = np.argsort(types, kind="stable")
        counts = np.bincount(types, minlength=n_types)
        self.counts = counts
        self.starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        n_samples = max(1.0, duration / dt + 1)
        # levels until the longest lag p m^l δ passes the duration
        L = 1 + max(0, math.ceil(math.log(max(n_samples / self.p, 1.0), self.m))) + 1
        N = types.size
        self.bx = np.zeros((L, self.p, 2, N))
        self.bv = np.zeros((L, self.p, 2, N))
        self.acc_v = np.zeros((L, 2, N))
        self.head = np.full(L, -1, np.int64)
        self.filled = np.zeros(L, np.int64)
        self.count = np.zeros(L, np.int64)
        self.msd = np.zeros((n_types, L, self.p))
        self.vcf = np.zeros((n_types, L, self.p))
        self.npair = np.zeros((L, self.p), np.int64)

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.bx, self.bv, self.acc_v, self.msd, self.vcf, self.npair))

    def push(self, x: np.ndarray, v: np.ndarray) -> None:
        """Samples (B, N, 2), consecutive, δ apart (positions unwrapped)."""
        _push(np.asarray(x, dtype=np.float64), np.asarray(v, dtype=np.float64), self.order, self.starts,
              self.bx, self.bv, self.acc_v, self.head, self.filled, self.count, self.msd, self.vcf,
              self.npair, self.p, self.m, BLOCK)

    def result(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(lag (K,), msd (n_types, K), vacf (n_types, K), pairs (K,)): the lags with origins."""
        lags, cols = [], []
        for level in range(self.npair.shape[0]):
            for k in range(0 if level == 0 else self.p // self.m, self.p):
                if self.npair[level, k] > 0:
                    lags.append(k * self.m ** level * self.dt)
                    cols.append((level, k))
        lv = np.array([c[0] for c in cols], dtype=np.int64)
        kv = np.array([c[1] for c in cols], dtype=np.int64)
        pairs = self.npair[lv, kv]
        denom = np.maximum(self.counts, 1)[:, None] * pairs[None, :]
        msd = self.msd[:, lv, kv] / denom
        vacf = self.vcf[:, lv, kv] / denom
        empty = self.counts == 0
        msd[empty] = np.nan
        vacf[empty] = np.nan
        return np.array(lags), msd, vacf, pairs
