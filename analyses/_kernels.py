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
which keeps the cancellation in A + B - 2C small. That cancellation still costs
~log10(<r^2>/MSD(k)) digits at the shortest lags of long, nearly ballistic runs (2e-10 at k = 1
for T = 2e4; tidynamics: 3e-9), so on the fast path lags k < SHORT_K (16) are summed directly
(numba, O(K T)), which brings the relative error below ~2e-12 at every lag.

The caller forms ``MSD(k) = sum num / sum den`` over blocks (and sweeps), which is the
pair-count weighted average over particles and time origins; with no missing data it equals the
per-particle average of the usual FFT MSD (Kneller et al. 1995; Calandrini et al. 2011,
"nMoldyn"; tidynamics ``msd``). Cost O(P T log T), memory O(batch * T) beyond the input.

Shapes
------
``msd_parts(x, img, L)``: x, img (..., T, P, D), L (...) -> num (..., T), den (..., T) (sum over P)
``msd_parts_pp(x)``: x (..., T, D) -> num (..., T), den (..., T)             (no reduction)
``vacf_parts(v)``: v (..., T, P, D) -> corr (..., T), pairs (..., T), vsum (..., D), count (...)
``first_zero(c, t)``: c (..., K), t (K,) -> (...,) first zero crossing, linear interpolation
``linfit_window(y, t, tmin, tmax)``: y (..., K) -> (..., 2) slope, intercept
"""

from __future__ import annotations

import numpy as np
import scipy.fft as sfft

#: particles transformed together; bounds the FFT work buffers to ~BATCH * 2T * D complex
BATCH = 32

#: ``workers`` (scipy.fft threads): the xarray layer passes -1 (all cores) for in-memory
#: inputs and 1 under dask, whose own threads/workers already run blocks in parallel.


def _nfft(T: int) -> int:
    return sfft.next_fast_len(max(2 * T - 1, 1), real=True)


def _valid(x: np.ndarray) -> np.ndarray:
    """(..., T, D) -> (..., T) True where every component is finite (fast for small D)."""
    if x.shape[-1] == 2:
        return np.isfinite(x[..., 0] + x[..., 1])
    return np.isfinite(x.sum(axis=-1))


_SHORT_JIT = None


def _short_lags_py(xb: np.ndarray, K: int, T: int) -> np.ndarray:
    xb = xb[..., :T]
    out = np.zeros(K)
    for k in range(1, K):
        d = xb[..., k:] - xb[..., :-k]
        out[k] = np.einsum("bdt,bdt->", d, d)
    return out


def _short_lags(xb: np.ndarray, K: int, T: int) -> np.ndarray:
    """Direct sums sum_b,d sum_{t < T-k} (x_{t+k} - x_t)^2, lags 1 <= k < K; xb (b, D, >= T).

    The global FFT formula A + B - 2C loses ~log10(<r^2>/MSD(k)) digits to cancellation, worst at
    the shortest lags of long, nearly ballistic runs; K direct passes (numba, compiled at first
    use with ``cache=True``, GIL released) make those lags exact to round-off for O(K T) work.
    """
    global _SHORT_JIT
    if _SHORT_JIT is None:
        try:
            import numba

            @numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})
            def _jit(xb, K, T):  # pragma: no cover - compiled
                b, D = xb.shape[0], xb.shape[1]
                out = np.zeros(K)
                for i in range(b):
                    for d in range(D):
                        for k in range(1, K):
                            acc = 0.0
                            for t in range(T - k):
                                diff = xb[i, d, t + k] - xb[i, d, t]
                                acc += diff * diff
                            out[k] += acc
                return out

            _SHORT_JIT = _jit
        except ImportError:  # pragma: no cover
            _SHORT_JIT = _short_lags_py
    return _SHORT_JIT(np.ascontiguousarray(xb), K, T)


#: lags k < SHORT_K are summed directly (see _short_lags)
SHORT_K = 16


def _img(img, L, idx):
    """image * L for particles idx (NaN image, as in stacked reflecting runs, counts as 0)."""
    im = img[idx]
    if im.dtype.kind == "f":
        im = np.where(np.isfinite(im), im, 0.0)
    return im * L


def _msd_block(x: np.ndarray, img: np.ndarray | None = None, L: float = 0.0,
               workers: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """x (P, T, D) float64, NaN allowed -> num (T,), den (T,) summed over particles.

    With ``img`` (P, T, D) the positions are unwrapped on the fly: x + img * L.
    """
    P, T, D = x.shape
    num = np.zeros(T)
    den = np.zeros(T)
    if P == 0 or T == 0:
        return num, den
    n = _nfft(T)
    k = np.arange(T)
    K = min(SHORT_K, T)
    # ---- fast path, optimistic: a particle whose per-component mean is not finite has a NaN
    # frame; it is zeroed out of the batch and handled by the masked path below
    spec = np.zeros(n // 2 + 1)
    sq = np.zeros(T)
    short = np.zeros(K)
    nfull = 0
    part = []
    buf = np.zeros((min(BATCH, P), D, n))  # zero-padded work buffer, reused
    for s in range(0, P, BATCH):
        sel = x[s:s + BATCH]
        if img is not None:  # elementwise in the input's memory order, then one transposing copy
            sel = sel + _img(img, L, slice(s, s + BATCH))
        b = sel.shape[0]
        xb = buf[:b, :, :T]
        xb[...] = np.moveaxis(sel, -1, -2)  # (b, D, T)
        mean = xb.mean(axis=-1)  # (b, D)
        bad = ~np.isfinite(mean).all(axis=-1)
        if bad.any():
            part.extend((s + np.flatnonzero(bad)).tolist())
            if bad.all():
                continue
            xb[bad] = 0.0
            mean[bad] = 0.0
        nfull += b - int(bad.sum())
        xb -= mean[..., None]
        sq += np.einsum("bdt,bdt->t", xb, xb)
        Fv = sfft.rfft(buf[:b], axis=-1, workers=workers).view(np.float64)
        spec += np.einsum("bdf,bdf->f", Fv, Fv).reshape(-1, 2).sum(axis=-1)  # sum |F|^2
        if K:
            short += _short_lags(buf[:b], K, T)
    if nfull:
        C = sfft.irfft(spec, n=n)[:T]
        cs = np.concatenate(([0.0], np.cumsum(sq)))  # cs[j] = sum_{t<j} sq_t
        A = cs[T - k]  # sum_{t=0}^{T-1-k} sq_t
        B = cs[T] - cs[k]  # sum_{t=k}^{T-1} sq_t
        block = A + B - 2.0 * C
        if K:
            block[:K] = short
        num += block
        den += nfull * (T - k)
    if part:
        part = np.asarray(part)
        w_all = np.zeros((P, T), dtype=bool)
        w_all[part] = _valid(x[part])
        part = part[w_all[part].any(axis=-1)]  # all-NaN (padding) particles contribute nothing
    # ---- masked path: some frames missing
    if len(part):
        spec_num = np.zeros(n // 2 + 1)
        spec_den = np.zeros(n // 2 + 1)
        for s in range(0, part.size, BATCH):
            idx = part[s:s + BATCH]
            w = w_all[idx].astype(np.float64)  # (b, T)
            xi = x[idx] if img is None else x[idx] + _img(img, L, idx)
            xb = np.ascontiguousarray(np.moveaxis(xi, -1, -2))  # (b, D, T)
            xb = np.where(w[:, None, :] > 0, xb, 0.0)
            mean = xb.sum(axis=-1, keepdims=True) / w.sum(axis=-1)[:, None, None]
            xb = (xb - mean) * w[:, None, :]
            a = np.einsum("bdt,bdt->bt", xb, xb)
            FX = sfft.rfft(xb, n=n, axis=-1, workers=workers)
            FW = sfft.rfft(w, n=n, axis=-1, workers=workers)
            FA = sfft.rfft(a, n=n, axis=-1, workers=workers)
            spec_num += np.einsum("bf->f", 2.0 * (FA.real * FW.real + FA.imag * FW.imag))
            spec_num -= 2.0 * np.einsum("bdf->f", FX.real ** 2 + FX.imag ** 2)
            spec_den += np.einsum("bf->f", FW.real ** 2 + FW.imag ** 2)
        num += sfft.irfft(spec_num, n=n)[:T]
        den += np.rint(sfft.irfft(spec_den, n=n)[:T])
    num[0] = 0.0  # exact: zero displacement at zero lag (removes FFT round-off)
    return num, den


def msd_parts(x: np.ndarray, img: np.ndarray | None = None, L=0.0,
              workers: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Masked MSD sums over particles. x (..., T, P, D) -> num (..., T), den (..., T).

    Time-major core layout (the layout of the stored data, so that dask hands over contiguous
    blocks). ``img`` (..., T, P, D) box crossings and ``L`` (...) box sides unwrap x + img * L
    in place of a separate pass.
    """
    x = np.asarray(x, dtype=np.float64)
    lead = x.shape[:-3]
    T, P, D = x.shape[-3:]
    flat = x.reshape((-1, T, P, D))
    fimg = None if img is None else np.broadcast_to(img, x.shape).reshape(flat.shape)
    fL = np.broadcast_to(np.asarray(L, dtype=np.float64), lead).reshape(-1)
    num = np.empty((flat.shape[0], T))
    den = np.empty((flat.shape[0], T))
    for i in range(flat.shape[0]):
        xi = np.swapaxes(flat[i], 0, 1)  # (P, T, D) view
        ii = None if fimg is None else np.swapaxes(fimg[i], 0, 1)
        num[i], den[i] = _msd_block(xi, ii, fL[i], workers)
    return num.reshape(lead + (T,)), den.reshape(lead + (T,))


def msd_parts_pp(x: np.ndarray, workers: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Per-trajectory masked MSD sums. x (..., T, D) -> num (..., T), den (..., T)."""
    x = np.asarray(x, dtype=np.float64)
    lead = x.shape[:-2]
    T, D = x.shape[-2:]
    flat = x.reshape((-1, T, D))
    num = np.empty((flat.shape[0], T))
    den = np.empty((flat.shape[0], T))
    for i in range(flat.shape[0]):
        num[i], den[i] = _msd_block(flat[i:i + 1], workers=workers)
    return num.reshape(lead + (T,)), den.reshape(lead + (T,))


def _vacf_block(v: np.ndarray, workers: int = 1):
    """v (P, T, D) -> corr (T,), pairs (T,), vsum (D,), count ()."""
    P, T, D = v.shape
    corr = np.zeros(T)
    pairs = np.zeros(T)
    vsum = np.zeros(D)
    count = 0.0
    if P == 0 or T == 0:
        return corr, pairs, vsum, count
    n = _nfft(T)
    k = np.arange(T)
    spec = np.zeros(n // 2 + 1)
    nfull = 0
    part = []
    buf = np.zeros((min(BATCH, P), D, n))  # zero-padded work buffer, reused
    for s in range(0, P, BATCH):  # optimistic fast path, as in _msd_block
        sel = v[s:s + BATCH]
        b = sel.shape[0]
        vb = buf[:b, :, :T]
        vb[...] = np.moveaxis(sel, -1, -2)  # (b, D, T)
        tot = vb.sum(axis=-1)  # (b, D)
        bad = ~np.isfinite(tot).all(axis=-1)
        if bad.any():
            part.extend((s + np.flatnonzero(bad)).tolist())
            if bad.all():
                continue
            vb[bad] = 0.0
            tot[bad] = 0.0
        nfull += b - int(bad.sum())
        vsum += tot.sum(axis=0)
        Fv = sfft.rfft(buf[:b], axis=-1, workers=workers).view(np.float64)
        spec += np.einsum("bdf,bdf->f", Fv, Fv).reshape(-1, 2).sum(axis=-1)
    pairs += nfull * (T - k)
    count += nfull * T
    if part:
        part = np.asarray(part)
        w_part = _valid(v[part])
        keep = w_part.any(axis=-1)
        part, w_part = part[keep], w_part[keep]
    if len(part):
        spec_den = np.zeros(n // 2 + 1)
        for s in range(0, part.size, BATCH):
            idx = part[s:s + BATCH]
            w = w_part[s:s + BATCH].astype(np.float64)
            vb = np.moveaxis(v[idx], -1, -2)
            vb = np.where(w[:, None, :] > 0, vb, 0.0)
            vsum += vb.sum(axis=(0, 2))
            count += w.sum()
            F = sfft.rfft(vb, n=n, axis=-1, workers=workers)
            FW = sfft.rfft(w, n=n, axis=-1, workers=workers)
            spec += np.einsum("bdf->f", F.real ** 2 + F.imag ** 2)
            spec_den += np.einsum("bf->f", FW.real ** 2 + FW.imag ** 2)
        pairs += np.rint(sfft.irfft(spec_den, n=n)[:T])
    corr += sfft.irfft(spec, n=n)[:T]
    return corr, pairs, vsum, count


def vacf_parts(v: np.ndarray, workers: int = 1):
    """Masked velocity autocorrelation sums over particles.

    v (..., T, P, D) (time-major) -> corr (..., T) = sum_p sum_t w w v_t.v_{t+k}, pairs (..., T),
    vsum (..., D) = sum of valid velocities, count (...) = number of valid samples.
    """
    v = np.asarray(v, dtype=np.float64)
    lead = v.shape[:-3]
    T, P, D = v.shape[-3:]
    flat = v.reshape((-1, T, P, D))
    m = flat.shape[0]
    corr, pairs, vsum, count = np.empty((m, T)), np.empty((m, T)), np.empty((m, D)), np.empty(m)
    for i in range(m):
        corr[i], pairs[i], vsum[i], count[i] = _vacf_block(np.swapaxes(flat[i], 0, 1), workers)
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
