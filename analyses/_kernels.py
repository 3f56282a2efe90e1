"""Array kernels (plain numpy / scipy.fft, core dims last) behind ``granxr.analyses``.

Nothing here knows about xarray; every function takes and returns ndarrays whose *last* axes
are the core dimensions, so that :func:`xarray.apply_ufunc` can map them over any leading
(sweep, block) dimensions, eagerly or block-by-block under dask.

Masked correlations
-------------------
A trajectory ``r_t`` (t = 0..T-1, D components) may contain NaN frames (escape data after exit,
sweeps padded to a common length or particle count). With weights ``w_t = 1`` where all D
components are finite and 0 otherwise, the time-origin sums at lag k are

    num(k) = sum_t w_t w_{t+k} |r_{t+k} - r_t|^2
           = A(k) + B(k) - 2 C(k),
      A(k) = sum_t a_t w_{t+k},  B(k) = sum_t w_t a_{t+k},  a_t = w_t |r_t|^2,
      C(k) = sum_t (w r)_t . (w r)_{t+k},
    den(k) = sum_t w_t w_{t+k}

and every term is a linear correlation, i.e. ``irfft(conj(F f) * F g)`` with zero padding to
``n >= 2T - 1`` (``scipy.fft.next_fast_len``). Correlations are linear in their inputs, so the
power spectra of all particles in a block are summed *before* the single inverse FFT of the
block. Fully valid particles take the fast path (``w = 1``: A + B from cumulative sums,
``den = T - k`` exactly, one real FFT per component); particles that are NaN at every frame are
skipped. Positions are centred per particle (the MSD is invariant under a constant shift),
which keeps the cancellation in A + B - 2C small.

The caller forms ``MSD(k) = sum num / sum den`` over blocks (and sweeps), which is the
pair-count weighted average over particles and time origins; with no missing data it equals the
per-particle average of the usual FFT MSD (Kneller et al. 1995; Calandrini et al. 2011,
"nMoldyn"; tidynamics ``msd``). Cost O(P T log T), memory O(batch * T) beyond the input.

Shapes
------
``msd_parts(x)``: x (..., P, T, D) -> num (..., T), den (..., T)             (summed over P)
``msd_parts_pp(x)``: x (..., T, D) -> num (..., T), den (..., T)             (no reduction)
``vacf_parts(v)``: v (..., P, T, D) -> corr (..., T), pairs (..., T), vsum (..., D), count (...)
``first_zero(c, t)``: c (..., K), t (K,) -> (...,) first zero crossing, linear interpolation
``linfit_window(y, t, tmin, tmax)``: y (..., K) -> (..., 2) slope, intercept
"""

from __future__ import annotations

import numpy as np
import scipy.fft as sfft

#: particles transformed together; bounds the FFT work buffers to ~BATCH * 2T * D complex
BATCH = 32


def _nfft(T: int) -> int:
    return sfft.next_fast_len(max(2 * T - 1, 1), real=True)


def _valid(x: np.ndarray) -> np.ndarray:
    """(..., T, D) -> (..., T) True where every component is finite (fast for small D)."""
    return np.isfinite(x.sum(axis=-1))


def _short_lags(xb: np.ndarray, K: int, S: int) -> np.ndarray:
    """Exact-ish sum_b,d sum_t (x_{t+k} - x_t)^2 for k < K from locally centred windows.

    xb (b, D, T) fully valid. Origins are split in segments of S frames; segment j uses the
    window of frames [jS, jS + S + K - 1) centred on its own mean, so the FFT round-off scales
    with the local spread (~ MSD(S)) instead of the whole-run spread. All windows' and
    particles' cross spectra are summed before one inverse FFT.
    """
    b, D, T = xb.shape
    W = S + K - 1
    nW = -(-T // S)
    L = nW * S + K - 1
    pad = np.zeros((b, D, L))
    pad[..., :T] = xb
    win = np.lib.stride_tricks.sliding_window_view(pad, W, axis=-1)[..., ::S, :]  # (b, D, nW, W)
    start = np.arange(nW) * S
    Wj = np.minimum(W, T - start)  # frames available per window
    Sj = np.minimum(S, T - start)  # origins per window
    inside = np.arange(W)[None, :] < Wj[:, None]  # (nW, W)
    mean = win.sum(axis=-1) / Wj
    y = np.where(inside, win - mean[..., None], 0.0)
    a = np.where(np.arange(W)[None, :] < Sj[:, None], y, 0.0)
    n = sfft.next_fast_len(W, real=True)
    FY = sfft.rfft(y, n=n, axis=-1)
    FA = sfft.rfft(a, n=n, axis=-1)
    cross = np.einsum("bdjf->f", FA.real * FY.real + FA.imag * FY.imag) \
        + 1j * np.einsum("bdjf->f", FA.real * FY.imag - FA.imag * FY.real)
    C = sfft.irfft(cross, n=n)[:K]
    q = np.einsum("bdju,bdju->ju", y, y)  # (nW, W)
    cq = np.concatenate([np.zeros((nW, 1)), np.cumsum(q, axis=-1)], axis=-1)
    k = np.arange(K)
    U = np.clip(np.minimum(Sj[:, None], Wj[:, None] - k[None, :]), 0, None)  # (nW, K)
    rows = np.arange(nW)[:, None]
    A = cq[rows, U]
    B = cq[rows, np.minimum(U + k[None, :], W)] - cq[rows, np.minimum(k[None, :], W)]
    B = np.where(U > 0, B, 0.0)
    return (A + B).sum(axis=0) - 2.0 * C


#: short lags (k < SHORT_K) are recomputed from windows of SHORT_S origins (see _short_lags)
SHORT_K = 64
SHORT_S = 256


def _msd_block(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x (P, T, D) float64, NaN allowed -> num (T,), den (T,) summed over particles."""
    P, T, D = x.shape
    num = np.zeros(T)
    den = np.zeros(T)
    if P == 0 or T == 0:
        return num, den
    n = _nfft(T)
    w_all = _valid(x)  # (P, T)
    nvalid = w_all.sum(axis=-1)
    full = np.flatnonzero(nvalid == T)
    part = np.flatnonzero((nvalid > 0) & (nvalid < T))
    k = np.arange(T)
    K = min(SHORT_K, T) if T > 2 * SHORT_S else 0
    # ---- fast path: every frame valid
    if full.size:
        spec = np.zeros(n // 2 + 1)
        sq = np.zeros(T)
        short = np.zeros(K)
        contiguous = full.size == P
        for s in range(0, full.size, BATCH):
            sel = x[s:s + BATCH] if contiguous else x[full[s:s + BATCH]]
            xb = np.ascontiguousarray(np.moveaxis(sel, -1, -2))  # (b, D, T)
            xb -= xb.mean(axis=-1, keepdims=True)
            sq += np.einsum("bdt,bdt->t", xb, xb)
            F = sfft.rfft(xb, n=n, axis=-1)
            Fv = F.view(np.float64)
            spec += np.einsum("bdf,bdf->f", Fv, Fv).reshape(-1, 2).sum(axis=-1)  # sum |F|^2
            if K:
                short += _short_lags(xb, K, SHORT_S)
        C = sfft.irfft(spec, n=n)[:T]
        cs = np.concatenate(([0.0], np.cumsum(sq)))  # cs[j] = sum_{t<j} sq_t
        A = cs[T - k]  # sum_{t=0}^{T-1-k} sq_t
        B = cs[T] - cs[k]  # sum_{t=k}^{T-1} sq_t
        block = A + B - 2.0 * C
        if K:
            block[:K] = short
        num += block
        den += full.size * (T - k)
    # ---- masked path: some frames missing
    if part.size:
        spec_num = np.zeros(n // 2 + 1)
        spec_den = np.zeros(n // 2 + 1)
        for s in range(0, part.size, BATCH):
            idx = part[s:s + BATCH]
            w = w_all[idx].astype(np.float64)  # (b, T)
            xb = np.ascontiguousarray(np.moveaxis(x[idx], -1, -2))  # (b, D, T)
            xb = np.where(w[:, None, :] > 0, xb, 0.0)
            mean = xb.sum(axis=-1, keepdims=True) / w.sum(axis=-1)[:, None, None]
            xb = (xb - mean) * w[:, None, :]
            a = np.einsum("bdt,bdt->bt", xb, xb)
            FX = sfft.rfft(xb, n=n, axis=-1)
            FW = sfft.rfft(w, n=n, axis=-1)
            FA = sfft.rfft(a, n=n, axis=-1)
            spec_num += np.einsum("bf->f", 2.0 * (FA.real * FW.real + FA.imag * FW.imag))
            spec_num -= 2.0 * np.einsum("bdf->f", FX.real ** 2 + FX.imag ** 2)
            spec_den += np.einsum("bf->f", FW.real ** 2 + FW.imag ** 2)
        num += sfft.irfft(spec_num, n=n)[:T]
        den += np.rint(sfft.irfft(spec_den, n=n)[:T])
    num[0] = 0.0  # exact: zero displacement at zero lag (removes FFT round-off)
    return num, den


def msd_parts(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Masked MSD sums over particles. x (..., P, T, D) -> num (..., T), den (..., T)."""
    x = np.asarray(x, dtype=np.float64)
    lead = x.shape[:-3]
    P, T, D = x.shape[-3:]
    flat = x.reshape((-1, P, T, D))
    num = np.empty((flat.shape[0], T))
    den = np.empty((flat.shape[0], T))
    for i in range(flat.shape[0]):
        num[i], den[i] = _msd_block(flat[i])
    return num.reshape(lead + (T,)), den.reshape(lead + (T,))


def msd_parts_pp(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-trajectory masked MSD sums. x (..., T, D) -> num (..., T), den (..., T)."""
    x = np.asarray(x, dtype=np.float64)
    lead = x.shape[:-2]
    T, D = x.shape[-2:]
    flat = x.reshape((-1, T, D))
    num = np.empty((flat.shape[0], T))
    den = np.empty((flat.shape[0], T))
    for i in range(flat.shape[0]):
        num[i], den[i] = _msd_block(flat[i:i + 1])
    return num.reshape(lead + (T,)), den.reshape(lead + (T,))


def _vacf_block(v: np.ndarray):
    """v (P, T, D) -> corr (T,), pairs (T,), vsum (D,), count ()."""
    P, T, D = v.shape
    corr = np.zeros(T)
    pairs = np.zeros(T)
    vsum = np.zeros(D)
    count = 0.0
    if P == 0 or T == 0:
        return corr, pairs, vsum, count
    n = _nfft(T)
    w_all = _valid(v)
    nvalid = w_all.sum(axis=-1)
    full = np.flatnonzero(nvalid == T)
    part = np.flatnonzero((nvalid > 0) & (nvalid < T))
    k = np.arange(T)
    spec = np.zeros(n // 2 + 1)
    if full.size:
        for s in range(0, full.size, BATCH):
            vb = np.moveaxis(v[full[s:s + BATCH]], -1, -2)  # (b, D, T)
            vsum += vb.sum(axis=(0, 2))
            F = sfft.rfft(vb, n=n, axis=-1)
            spec += np.einsum("bdf->f", F.real ** 2 + F.imag ** 2)
        pairs += full.size * (T - k)
        count += full.size * T
    if part.size:
        spec_den = np.zeros(n // 2 + 1)
        for s in range(0, part.size, BATCH):
            idx = part[s:s + BATCH]
            w = w_all[idx].astype(np.float64)
            vb = np.moveaxis(v[idx], -1, -2)
            vb = np.where(w[:, None, :] > 0, vb, 0.0)
            vsum += vb.sum(axis=(0, 2))
            count += w.sum()
            F = sfft.rfft(vb, n=n, axis=-1)
            FW = sfft.rfft(w, n=n, axis=-1)
            spec += np.einsum("bdf->f", F.real ** 2 + F.imag ** 2)
            spec_den += np.einsum("bf->f", FW.real ** 2 + FW.imag ** 2)
        pairs += np.rint(sfft.irfft(spec_den, n=n)[:T])
    corr += sfft.irfft(spec, n=n)[:T]
    return corr, pairs, vsum, count


def vacf_parts(v: np.ndarray):
    """Masked velocity autocorrelation sums over particles.

    v (..., P, T, D) -> corr (..., T) = sum_p sum_t w w v_t.v_{t+k}, pairs (..., T),
    vsum (..., D) = sum of valid velocities, count (...) = number of valid samples.
    """
    v = np.asarray(v, dtype=np.float64)
    lead = v.shape[:-3]
    P, T, D = v.shape[-3:]
    flat = v.reshape((-1, P, T, D))
    m = flat.shape[0]
    corr, pairs, vsum, count = np.empty((m, T)), np.empty((m, T)), np.empty((m, D)), np.empty(m)
    for i in range(m):
        corr[i], pairs[i], vsum[i], count[i] = _vacf_block(flat[i])
    return (corr.reshape(lead + (T,)), pairs.reshape(lead + (T,)),
            vsum.reshape(lead + (D,)), count.reshape(lead))


def first_zero(c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """First time where c (..., K) reaches zero, linear interpolation; NaN if it never does."""
    c = np.asarray(c, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    hit = c <= 0.0
    any_hit = hit.any(axis=-1)
    j = np.argmax(hit, axis=-1)  # first index with c <= 0
    jm = np.maximum(j - 1, 0)
    c1 = np.take_along_axis(c, j[..., None], -1)[..., 0]
    c0 = np.take_along_axis(c, jm[..., None], -1)[..., 0]
    t1, t0 = t[j], t[jm]
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(c0 != c1, c0 / (c0 - c1), 0.0)
    out = np.where(j == 0, t1, t0 + frac * (t1 - t0))
    return np.where(any_hit, out, np.nan)


def linfit_window(y: np.ndarray, t: np.ndarray, tmin: np.ndarray, tmax: np.ndarray) -> np.ndarray:
    """Least-squares line through y (..., K) on tmin <= t <= tmax -> (..., 2): slope, intercept."""
    y = np.asarray(y, dtype=np.float64)
    t = np.broadcast_to(np.asarray(t, dtype=np.float64), y.shape)
    tmin = np.asarray(tmin, dtype=np.float64)[..., None]
    tmax = np.asarray(tmax, dtype=np.float64)[..., None]
    sel = (t >= tmin) & (t <= tmax) & np.isfinite(y)
    n = sel.sum(axis=-1)
    w = sel.astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        tm = (w * t).sum(-1) / n
        ym = (w * np.where(sel, y, 0.0)).sum(-1) / n
        dt = np.where(sel, t - tm[..., None], 0.0)
        dy = np.where(sel, y - ym[..., None], 0.0)
        slope = (dt * dy).sum(-1) / (dt * dt).sum(-1)
        icpt = ym - slope * tm
    bad = n < 2
    slope = np.where(bad, np.nan, slope)
    icpt = np.where(bad, np.nan, icpt)
    return np.stack([slope, icpt], axis=-1)


def fit_window(msd: np.ndarray, t: np.ndarray, saturation: np.ndarray, tmin: np.ndarray,
               tmax: np.ndarray, slope_max: float = 1.2, frac_max: float = 0.25,
               sat_frac: float = 0.5) -> np.ndarray:
    """Default fitting window of a MSD curve msd (..., K) -> (..., 2) [t_min, t_max].

    t_max: the smallest of (i) ``frac_max`` x the longest lag with data, (ii) the first lag where
    the MSD exceeds ``sat_frac`` x ``saturation`` (reflecting plateau (L-2R)^2/3; inf disables).
    t_min: the first lag > 0 where the local log-log slope d ln MSD / d ln t falls below
    ``slope_max`` (end of the ballistic regime), at most t_max / 2. Given (finite) tmin/tmax win.
    """
    msd = np.asarray(msd, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    K = msd.shape[-1]
    out = np.full(msd.shape[:-1] + (2,), np.nan)
    flat_m = msd.reshape(-1, K)
    sat = np.broadcast_to(np.asarray(saturation, dtype=np.float64), msd.shape[:-1]).reshape(-1)
    tmin_in = np.broadcast_to(np.asarray(tmin, dtype=np.float64), msd.shape[:-1]).reshape(-1)
    tmax_in = np.broadcast_to(np.asarray(tmax, dtype=np.float64), msd.shape[:-1]).reshape(-1)
    flat_o = out.reshape(-1, 2)
    for i in range(flat_m.shape[0]):
        y = flat_m[i]
        ok = np.isfinite(y) & (t > 0)
        if ok.sum() < 3:
            continue
        tv, yv = t[ok], y[ok]
        hi = frac_max * tv[-1] if not np.isfinite(tmax_in[i]) else tmax_in[i]
        if not np.isfinite(tmax_in[i]) and np.isfinite(sat[i]):
            over = np.flatnonzero(yv >= sat_frac * sat[i])
            if over.size:
                hi = min(hi, tv[over[0]])
        if np.isfinite(tmin_in[i]):
            lo = tmin_in[i]
        else:
            with np.errstate(invalid="ignore", divide="ignore"):
                slope = np.gradient(np.log(np.maximum(yv, 1e-300)), np.log(tv))
            below = np.flatnonzero(slope < slope_max)
            lo = tv[below[0]] if below.size else tv[0]
            lo = min(lo, 0.5 * hi)
        flat_o[i] = (lo, hi)
    return out
