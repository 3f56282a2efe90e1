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


@numba.njit(cache=True, fastmath=True)
def _push(xs, vs, starts, bx, bv, acc_v, head, filled, count, msd, vcf, npair, p, m):
    """Push samples xs[b], vs[b] (N, 2), b = 0 … B-1, through the levels (see module docstring).
    bx, bv (L, p, N, 2) level buffers; acc_v (L, N, 2) velocity sums for the next level;
    head, filled, count (L,) int64; msd, vcf (n_types, L, p) sums; npair (L, p) origins."""
    L = bx.shape[0]
    n_types = starts.size - 1
    N = xs.shape[1]
    x = np.empty((N, 2))
    v = np.empty((N, 2))
    for b in range(xs.shape[0]):
        for i in range(N):
            x[i, 0] = xs[b, i, 0]
            x[i, 1] = xs[b, i, 1]
            v[i, 0] = vs[b, i, 0]
            v[i, 1] = vs[b, i, 1]
        level = 0
        while level < L:
            h = (head[level] + 1) % p
            head[level] = h
            if filled[level] < p:
                filled[level] += 1
            for i in range(N):
                bx[level, h, i, 0] = x[i, 0]
                bx[level, h, i, 1] = x[i, 1]
                bv[level, h, i, 0] = v[i, 0]
                bv[level, h, i, 1] = v[i, 1]
            k0 = 0 if level == 0 else p // m
            for k in range(k0, filled[level]):
                j = (h - k) % p
                npair[level, k] += 1
                for t in range(n_types):
                    s_x = 0.0
                    s_v = 0.0
                    for i in range(starts[t], starts[t + 1]):
                        dx = bx[level, h, i, 0] - bx[level, j, i, 0]
                        dy = bx[level, h, i, 1] - bx[level, j, i, 1]
                        s_x += dx * dx + dy * dy
                        s_v += bv[level, h, i, 0] * bv[level, j, i, 0] + bv[level, h, i, 1] * bv[level, j, i, 1]
                    msd[t, level, k] += s_x
                    vcf[t, level, k] += s_v
            for i in range(N):
                acc_v[level, i, 0] += v[i, 0]
                acc_v[level, i, 1] += v[i, 1]
            count[level] += 1
            if count[level] < m:
                break
            count[level] = 0
            for i in range(N):  # the next level's sample: newest position, mean velocity
                v[i, 0] = acc_v[level, i, 0] / m
                v[i, 1] = acc_v[level, i, 1] / m
                acc_v[level, i, 0] = 0.0
                acc_v[level, i, 1] = 0.0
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
        self.bx = np.zeros((L, self.p, N, 2))
        self.bv = np.zeros((L, self.p, N, 2))
        self.acc_v = np.zeros((L, N, 2))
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
        o = self.order
        _push(np.ascontiguousarray(x[:, o]), np.ascontiguousarray(v[:, o]), self.starts, self.bx, self.bv,
              self.acc_v, self.head, self.filled, self.count, self.msd, self.vcf, self.npair, self.p, self.m)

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
