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
``n >= 2T - 1`` (:func:`_nfft`: ``scipy.fft.next_fast_len``, or a 2^k, 3·2^k, 5·2^k length
up to 5 % longer, which pocketfft transforms faster). Correlations are linear in their inputs, so the
power spectra of all particles in a block are summed *before* the single inverse FFT of the
block. Fully valid particles take the fast path (``w = 1``: A + B from cumulative sums,
``den = T - k`` exactly, one real FFT per component); particles that are NaN at every frame are
skipped. Positions are centred per particle (the MSD is invariant under a constant shift),
which keeps the cancellation in A + B - 2C small. That cancellation still costs
~log10(<r^2>/MSD(k)) digits at the shortest lags of long, nearly ballistic runs (2e-10 at k = 1
for T = 2e4; tidynamics: 3e-9), so on the fast path lags k < SHORT_K (16) are summed directly
(numba, O(K T)), which brings the relative error below ~3e-12 at every lag for T = 2e4 (8e-11
at lag 16 for T = 2e5 x N = 10; SHORT_K = 8 would give 3e-10 there, hence 16).

Passes over the data (fast path, per batch of BATCH particles; numba kernels from ``_jit``)
------------------------------------------------------------------------------------------
1. ``load``: one pass over the input in its own (time, particle, spatial) order,
   unwrapping ``x + img * L`` on the fly, transposing into the zero-padded (b, D, n) buffer in
   tiles of TILE frames, and summing every row (mean, finiteness check);
2. ``center``: one pass per row while it is in cache: centre, accumulate ``sq_t``, and the
   direct short-lag sums (8 lags per sweep);
3. one real FFT per row (pocketfft, written into a preallocated spectrum buffer);
4. ``power``: sum of |F|^2 over the batch.
The padding of the buffer is never written. vacf uses 1, 3 and 4 (no centring).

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
``first_crossing(c, t, level)``: c (..., K), level (...) -> (...,) first time c <= level (interpolated)
``noise_cutoff(c, err, t, sigmas)``: c, err (..., K) -> (...,) first lag with c < sigmas err or c <= 0
``integral_to(c, t, t_end)``: c (..., K), t_end (...) -> (...,) int_{t_0}^{t_end} c dt (trapezoid)
``linfit_window(y, t, tmin, tmax)``: y (..., K) -> (..., 2) slope, intercept
``fit_window(msd, t, ...)``: msd (..., K) -> (..., 2) default window [t_min, t_max]
``window_slope(msd, t, tmin, tmax, slope_max)``: msd (..., K) -> (..., 2) [diffusive (1/0), mean slope]
``autocorr(x)``: x (..., K) -> (..., K) <x_t x_t+k> / <x^2> about zero, NaN samples masked
``gaussian_smooth(x, fwhm)``: x (..., K) -> (..., K) Gaussian moving average, NaN where it overhangs
``sign_runs(x, dt)``: x (..., K) -> (..., 2) [mean duration of the runs of constant sign, complete runs]
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import scipy.fft as sfft
from granxr._host import cores

#: particles transformed together: at most BATCH, and few enough that the reused work buffers
#: (zero-padded rows + spectra, ~16 n D bytes per particle) stay within BATCH_BYTES (long runs:
#: 32 particles x 2 rows of 4e5 points faulted in 200 MB of fresh pages per call)
BATCH = 32
BATCH_BYTES = 32 << 20


def _batch(P: int, D: int, n: int) -> int:
    return max(1, min(BATCH, P, BATCH_BYTES // (16 * D * n)))

#: frames per tile of the transposing loads (see _jit)
TILE = 128

#: ``workers``: the xarray layer passes -1 (all cores of the process's CPU affinity) for
#: in-memory inputs, where that many threads share the particles (:func:`_over_particles`, each
#: with its own work buffers, one FFT thread each), and 1 under dask, whose own threads/workers
#: already run blocks in parallel.


#: a length 2^k, 3·2^k or 5·2^k up to this much longer than scipy's next fast length is taken
#: instead: pocketfft transforms such lengths faster (T = 2e4: 40 960 points in ~15 % less
#: time than 40 000 = 2^6·5^4)
POW2_SLACK = 1.05


def _nfft(T: int) -> int:
    """Zero-padded FFT length for linear correlations of T samples (>= 2T - 1)."""
    m = max(2 * T - 1, 1)
    fast = sfft.next_fast_len(m, real=True)  # the smallest 5-smooth length
    best = fast
    for q in (1, 3, 5):
        n = q
        while n < m:
            n *= 2
        if n <= POW2_SLACK * fast:
            best = n if best == fast else min(best, n)
    return best


def _valid(x: np.ndarray) -> np.ndarray:
    """(..., T, D) -> (..., T) True where every component is finite (fast for small D)."""
    if x.shape[-1] == 2:
        return np.isfinite(x[..., 0] + x[..., 1])
    return np.isfinite(x.sum(axis=-1))


_JIT = None


def _jit():
    """Numba kernels of the fast paths (compiled at first use, ``cache=True``, GIL released)."""
    global _JIT
    if _JIT is None:
        import numba

        opts = dict(cache=True, nogil=True)
        fm = {"reassoc", "contract"}

        # The loads transpose (time, particle, spatial)-ordered input into (particle, spatial,
        # time) rows; tiles of TILE frames keep the strided reads and the row writes in cache
        # (3x faster than a frame-by-frame loop on (T, 1400, 2) input).
        tile = TILE

        @numba.njit(**opts)
        def load(x, img, L, s, b, out, sums):  # pragma: no cover - compiled
            # out[i, d, t] = x[s + i, t, d] (+ img * L, a NaN image counting as 0; img None:
            # no image, compiled away); sums[i, d] = sum_t (NaN/inf -> not finite)
            T, D = x.shape[1], x.shape[2]
            sums[:b] = 0.0
            for t0 in range(0, T, tile):
                t1 = min(T, t0 + tile)
                for i in range(b):
                    for d in range(D):
                        acc = 0.0
                        for t in range(t0, t1):
                            val = x[s + i, t, d]
                            if img is not None:
                                im = img[s + i, t, d]
                                if im == im:
                                    val = val + im * L
                            out[i, d, t] = val
                            acc += val
                        sums[i, d] += acc

        @numba.njit(fastmath=fm, **opts)
        def center(buf, b, T, sums, good, K, sq, short, lo, tail):  # pragma: no cover - compiled
            # centre the rows of good particles, sq[t] += sum_{i,d} x^2, short[k] += direct sums
            D = buf.shape[1]
            for i in range(b):
                for d in range(D):
                    row = buf[i, d]
                    if not good[i]:
                        row[:T] = 0.0
                        continue
                    m = sums[i, d] / T
                    for t in range(T):
                        val = row[t] - m
                        row[t] = val
                        sq[t] += val * val
                    # lags k..k+7 in one sweep (8 accumulators: ~2x fewer loads than lag by lag)
                    k = 1
                    while k < K:
                        a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = 0.0
                        m8 = max(T - k - 7, 0)
                        for t in range(m8):
                            c = row[t]
                            e0 = row[t + k] - c
                            e1 = row[t + k + 1] - c
                            e2 = row[t + k + 2] - c
                            e3 = row[t + k + 3] - c
                            e4 = row[t + k + 4] - c
                            e5 = row[t + k + 5] - c
                            e6 = row[t + k + 6] - c
                            e7 = row[t + k + 7] - c
                            a0 += e0 * e0
                            a1 += e1 * e1
                            a2 += e2 * e2
                            a3 += e3 * e3
                            a4 += e4 * e4
                            a5 += e5 * e5
                            a6 += e6 * e6
                            a7 += e7 * e7
                        acc8 = (a0, a1, a2, a3, a4, a5, a6, a7)
                        for j in range(8):
                            kk = k + j
                            if kk >= K:
                                break
                            acc = acc8[j]
                            for t in range(m8, T - kk):  # the last frames of lag kk
                                diff = row[t + kk] - row[t]
                                acc += diff * diff
                            short[kk] += acc
                        k += 8
                    # the last lags (T - k origins only) directly too: tail[k - lo], k >= lo
                    for kk in range(lo, T):
                        acc = 0.0
                        for t in range(T - kk):
                            diff = row[t + kk] - row[t]
                            acc += diff * diff
                        tail[kk - lo] += acc

        @numba.njit(**opts)
        def zero_bad(buf, b, T, good):  # pragma: no cover - compiled
            for i in range(b):
                if not good[i]:
                    buf[i, :, :T] = 0.0

        @numba.njit(fastmath=fm, **opts)
        def power(F, b, spec):  # pragma: no cover - compiled
            # spec[f] += sum_{i,d} |F[i, d, f]|^2
            D, nf = F.shape[1], F.shape[2]
            for i in range(b):
                for d in range(D):
                    for f in range(nf):
                        z = F[i, d, f]
                        spec[f] += z.real * z.real + z.imag * z.imag

        _JIT = {"load": load, "center": center, "zero_bad": zero_bad,
                "power": power}
    return _JIT


try:  # pocketfft's r2c with a preallocated output (no page faults on a fresh array per batch)
    from scipy.fft._pocketfft import pypocketfft as _pfft
except ImportError:  # pragma: no cover
    _pfft = None


def _nthreads(workers: int) -> int:
    if workers is None:
        return 1
    workers = int(workers)
    return workers if workers > 0 else max(1, cores() + 1 + workers)


def _rfft_into(a: np.ndarray, out: np.ndarray, workers: int) -> np.ndarray:
    """rfft of the C-contiguous a (..., n) along the last axis, written into out (..., n//2 + 1)."""
    global _pfft
    if _pfft is not None:
        try:
            return _pfft.r2c(a, (a.ndim - 1,), True, 0, out, _nthreads(workers))
        except (TypeError, AttributeError):  # pragma: no cover - private API changed
            _pfft = None
    out[...] = sfft.rfft(a, axis=-1, workers=workers)
    return out


class _Work(threading.local):
    key: tuple | None = None
    arrays: tuple | None = None


_WORK = _Work()


def _work_buffers(bmax: int, D: int, n: int, T: int):
    """(buf (bmax, D, n) zero-padded beyond T, F (bmax, D, n//2 + 1) complex, sums (bmax, D)): the
    fast paths' work buffers, kept per thread for the next call of the same sizes. The padding
    buf[..., T:] is never written (calloc'ed pages that are only read map the zero page: no
    memset), so a kept buffer is still zero there; keeping them saves faulting in and zeroing
    ~30 MiB of fresh pages per call (a dask task per particle block makes many calls)."""
    key = (bmax, D, n, T)
    if _WORK.key != key or _WORK.arrays is None:
        _WORK.arrays = None  # the old buffers go before the new ones are made
        _WORK.arrays = (np.zeros((bmax, D, n)), np.empty((bmax, D, n // 2 + 1), dtype=np.complex128),
                        np.empty((bmax, D)))
        _WORK.key = key
    return _WORK.arrays


#: lags k < SHORT_K are summed directly (the ``center`` kernel of _jit)
SHORT_K = 16

#: and so are the last TAIL_K lags, where few time origins amplify the FFT round-off
#: (eps T <r^2> / (T - k)): lazy and eager results then agree to ~1e-13 at every lag
TAIL_K = 16


def _img(img, L, idx):
    """image * L for particles idx (NaN image, as in stacked reflecting runs, counts as 0)."""
    im = img[idx]
    if im.dtype.kind == "f":
        im = np.where(np.isfinite(im), im, 0.0)
    return im * L


def _over_particles(block, arrays, workers: int):
    """``block(*arrays, workers)`` -> tuple of additive sums over particles (axis 0 of every
    array; None passes through), computed on ``workers`` contiguous particle ranges in as many
    threads (one FFT thread each) and added.  The kernels (numba ``nogil``, pocketfft) release
    the GIL, so load, centring, FFT and power sums all run in parallel, at the CPU cost of the
    serial computation (a multi-threaded FFT of a batch's few rows spends ~30 % more CPU for a
    ~10 % shorter wall time).  One range (or one particle): ``block`` gets ``workers`` itself."""
    P = arrays[0].shape[0]
    nt = min(_nthreads(workers), P)
    if nt <= 1:
        return block(*arrays, workers)
    edges = np.linspace(0, P, nt + 1).astype(int)

    def part(r):
        return block(*(None if a is None else a[r[0]:r[1]] for a in arrays), 1)

    with ThreadPoolExecutor(nt) as ex:
        parts = list(ex.map(part, zip(edges[:-1], edges[1:])))
    return tuple(sum(vals) for vals in zip(*parts))


def _msd_block(x: np.ndarray, img: np.ndarray | None = None, L: float = 0.0,
               workers: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """x (P, T, D) float64, NaN allowed -> num (T,), den (T,) summed over particles.

    With ``img`` (P, T, D) the positions are unwrapped on the fly: x + img * L.  ``workers``
    threads (-1: all cores) share the particles (:func:`_over_particles`).
    """
    return _over_particles(lambda xa, ia, w: _msd_serial(xa, ia, L, w), (x, img), workers)


def _msd_serial(x: np.ndarray, img: np.ndarray | None, L: float,
                workers: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_msd_block` in one thread (``workers`` FFT threads)."""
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
    short = np.zeros(max(K, 1))
    lo = max(K, T - TAIL_K)  # lags lo..T-1 summed directly as well (O(TAIL_K^2) per row)
    tail = np.zeros(max(T - lo, 1))
    nfull = 0
    bad: list[int] = []  # particles with a missing frame (masked path)
    J = _jit()
    bmax = _batch(P, D, n)
    buf, F, sums = _work_buffers(bmax, D, n, T)
    fimg = None
    if img is not None:
        fimg = img if img.dtype.kind in "iuf" and img.dtype.isnative else img.astype(np.float64)
    for s in range(0, P, bmax):
        b = min(bmax, P - s)
        # one pass over the input (its own memory order): unwrap, transpose, per-row sums
        J["load"](x, fimg, float(L), s, b, buf, sums)
        good = np.isfinite(sums[:b]).all(axis=-1)
        ngood = int(good.sum())
        if ngood < b:
            bad.extend((s + np.flatnonzero(~good)).tolist())
            if ngood == 0:
                continue
        nfull += ngood
        # one pass over the rows (in cache): centre, sum of squares, direct short-lag sums
        J["center"](buf, b, T, sums, good, K, sq, short, lo, tail)
        Fb = _rfft_into(buf[:b], F[:b], workers)
        J["power"](Fb, b, spec)
    if nfull:
        C = sfft.irfft(spec, n=n)[:T]
        cs = np.concatenate(([0.0], np.cumsum(sq)))  # cs[j] = sum_{t<j} sq_t
        A = cs[T - k]  # sum_{t=0}^{T-1-k} sq_t
        B = cs[T] - cs[k]  # sum_{t=k}^{T-1} sq_t
        block = A + B - 2.0 * C
        if K:
            block[:K] = short[:K]
        block[lo:] = tail[:T - lo]
        num += block
        den += nfull * (T - k)
    part = np.asarray(bad)
    if bad:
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
    """v (P, T, D) -> corr (T,), pairs (T,), vsum (D,), count (); ``workers`` threads share the
    particles (:func:`_over_particles`)."""
    return _over_particles(_vacf_serial, (v,), workers)


def _vacf_serial(v: np.ndarray, workers: int):
    """:func:`_vacf_block` in one thread (``workers`` FFT threads)."""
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
    bad: list[int] = []  # particles with a missing frame (masked path)
    J = _jit()
    bmax = _batch(P, D, n)
    buf, F, sums = _work_buffers(bmax, D, n, T)
    for s in range(0, P, bmax):  # optimistic fast path, as in _msd_block
        b = min(bmax, P - s)
        J["load"](v, None, 0.0, s, b, buf, sums)
        tot = sums[:b]
        good = np.isfinite(tot).all(axis=-1)
        ngood = int(good.sum())
        if ngood < b:
            bad.extend((s + np.flatnonzero(~good)).tolist())
            if ngood == 0:
                continue
            J["zero_bad"](buf, b, T, good)
        nfull += ngood
        vsum += tot[good].sum(axis=0)
        Fb = _rfft_into(buf[:b], F[:b], workers)
        J["power"](Fb, b, spec)
    pairs += nfull * (T - k)
    count += nfull * T
    part = np.asarray(bad)
    if bad:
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
    return first_crossing(c, t, 0.0)


def first_crossing(c: np.ndarray, t: np.ndarray, level=0.0) -> np.ndarray:
    """First time where c (..., K) falls to ``level`` (c <= level; level scalar or (...)), by linear
    interpolation between the bracketing samples; t[0] if c[0] <= level; NaN if it never does."""
    c = np.asarray(c, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    lev = np.asarray(level, dtype=np.float64)
    hit = c <= lev[..., None]
    any_hit = hit.any(axis=-1)
    j = np.argmax(hit, axis=-1)  # first index with c <= level
    jm = np.maximum(j - 1, 0)
    c1 = np.take_along_axis(c, j[..., None], -1)[..., 0]
    c0 = np.take_along_axis(c, jm[..., None], -1)[..., 0]
    t1, t0 = t[j], t[jm]
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(c0 != c1, (c0 - lev) / (c0 - c1), 0.0)
    out = np.where(j == 0, t1, t0 + frac * (t1 - t0))
    return np.where(any_hit, out, np.nan)


def noise_cutoff(c: np.ndarray, err: np.ndarray, t: np.ndarray, sigmas: float = 2.0) -> np.ndarray:
    """First lag t* where c (..., K) drops below its noise floor, c < ``sigmas`` x err (err
    (..., K), the standard error of c at each lag), or reaches c <= 0, whichever comes first.
    A lag (no interpolation); NaN where neither happens (a NaN err never counts as a floor)."""
    c = np.asarray(c, dtype=np.float64)
    err = np.broadcast_to(np.asarray(err, dtype=np.float64), c.shape)
    t = np.asarray(t, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        hit = (c <= 0.0) | (c < sigmas * err)
    j = np.argmax(hit, axis=-1)
    return np.where(hit.any(axis=-1), t[j], np.nan)


def integral_to(c: np.ndarray, t: np.ndarray, t_end) -> np.ndarray:
    """int_{t[0]}^{t_end} c dt of c (..., K) sampled at t (K,), trapezoid rule (exact for the
    piecewise-linear interpolant of c, so t_end need not be a sample); t_end scalar or (...).
    NaN where t_end is NaN or outside [t[0], t[-1]], or c is NaN before t_end."""
    c = np.asarray(c, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    te = np.broadcast_to(np.asarray(t_end, dtype=np.float64), c.shape[:-1])
    K = c.shape[-1]
    cum = np.zeros(c.shape)
    if K > 1:
        cum[..., 1:] = np.cumsum(0.5 * (c[..., 1:] + c[..., :-1]) * np.diff(t), axis=-1)
    ok = np.isfinite(te) & (te >= t[0]) & (te <= t[-1])
    tq = np.where(ok, te, t[0])
    j = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, K - 1)  # last sample <= t_end
    j1 = np.minimum(j + 1, K - 1)
    cj = np.take_along_axis(c, j[..., None], -1)[..., 0]
    cj1 = np.take_along_axis(c, j1[..., None], -1)[..., 0]
    h = tq - t[j]
    with np.errstate(invalid="ignore", divide="ignore"):
        ce = np.where(j1 > j, cj + (cj1 - cj) * h / (t[j1] - t[j]), cj)
    out = np.take_along_axis(cum, j[..., None], -1)[..., 0] + np.where(h > 0, 0.5 * h * (cj + ce), 0.0)
    return np.where(ok, out, np.nan)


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
    ``slope_max`` (end of the ballistic regime), at most t_max / 2; the first lag > 0 if the slope
    never gets there. Either way the window may still be ballistic (:func:`window_slope` tells).
    Given (finite) tmin/tmax win.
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
            _, slope = _local_loglog_slope(y, t)
            below = np.flatnonzero(slope < slope_max)
            lo = tv[below[0]] if below.size else tv[0]
            lo = min(lo, 0.5 * hi)
        flat_o[i] = (lo, hi)
    return out


def _local_loglog_slope(y: np.ndarray, t: np.ndarray):
    """(t_v, slope): lags t > 0 with finite y and d ln y / d ln t there (``np.gradient``), as
    used by :func:`fit_window` to find the end of the ballistic regime."""
    ok = np.isfinite(y) & (t > 0)
    tv, yv = t[ok], y[ok]
    if tv.size < 2:
        return tv, np.full(tv.size, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        return tv, np.gradient(np.log(np.maximum(yv, 1e-300)), np.log(tv))


def window_slope(msd: np.ndarray, t: np.ndarray, tmin, tmax, slope_max: float = 1.2) -> np.ndarray:
    """Is the fitting window of msd (..., K) past the ballistic regime? -> (..., 2):

    [0] diffusive: 1.0 if the local log-log slope d ln MSD / d ln t falls below ``slope_max`` at
        some lag <= tmax / 2 (the rule of :func:`fit_window`, which otherwise silently takes
        t_min = t_max / 2, or the first lag if the slope never falls), else 0.0 (also for NaN tmax);
    [1] the mean of the local slope over the lags of the window tmin <= t <= tmax (NaN if none).
    tmin, tmax: (...) window bounds (e.g. the output of :func:`fit_window`).
    """
    msd = np.asarray(msd, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    lead = msd.shape[:-1]
    flat = msd.reshape(-1, msd.shape[-1])
    lo = np.broadcast_to(np.asarray(tmin, dtype=np.float64), lead).reshape(-1)
    hi = np.broadcast_to(np.asarray(tmax, dtype=np.float64), lead).reshape(-1)
    out = np.full((flat.shape[0], 2), np.nan)
    out[:, 0] = 0.0
    for i in range(flat.shape[0]):
        tv, sl = _local_loglog_slope(flat[i], t)
        if tv.size < 3 or not np.isfinite(hi[i]):
            continue
        out[i, 0] = float(np.any((sl < slope_max) & (tv <= 0.5 * hi[i])))
        win = (tv >= lo[i]) & (tv <= hi[i]) & np.isfinite(sl)
        if win.any():
            out[i, 1] = sl[win].mean()
    return out.reshape(lead + (2,))


def autocorr(x: np.ndarray) -> np.ndarray:
    """Normalised autocorrelation about zero (not about the mean), time-origin average over the
    valid (finite) pairs: rho(k) = <x_t x_t+k> / <x_t^2>, x (..., K) -> (..., K); FFT, O(K log K).
    NaN where a lag has no valid pair or x is 0 / NaN everywhere."""
    x = np.asarray(x, dtype=np.float64)
    K = x.shape[-1]
    if K == 0:
        return x.copy()
    w = np.isfinite(x).astype(np.float64)
    xw = np.where(w > 0, x, 0.0)
    n = _nfft(K)
    num = sfft.irfft(np.abs(sfft.rfft(xw, n=n, axis=-1)) ** 2, n=n, axis=-1)[..., :K]
    den = np.rint(sfft.irfft(np.abs(sfft.rfft(w, n=n, axis=-1)) ** 2, n=n, axis=-1)[..., :K])
    with np.errstate(invalid="ignore", divide="ignore"):
        cov = num / np.where(den > 0, den, np.nan)
        return cov / cov[..., :1]


#: a Gaussian of full width at half maximum 1 has standard deviation FWHM_SIGMA
FWHM_SIGMA = 1.0 / (2.0 * np.sqrt(2.0 * np.log(2.0)))


def gaussian_smooth(x: np.ndarray, fwhm: float) -> np.ndarray:
    """Gaussian-weighted moving average of x (..., K) along the last axis; ``fwhm`` (samples) the
    full width at half maximum of the weights (sigma = fwhm / 2.3548, truncated at 4 sigma).
    Same shape; NaN within 4 sigma of either end (where the window would overhang the data) and
    wherever the window meets a NaN sample. fwhm <= 1 (or None): x unchanged."""
    x = np.asarray(x, dtype=np.float64)
    if fwhm is None or not fwhm > 1.0:
        return x.copy()
    sig = float(fwhm) * FWHM_SIGMA
    h = int(np.ceil(4.0 * sig))
    K = x.shape[-1]
    out = np.full(x.shape, np.nan)
    if K < 2 * h + 1:
        return out
    g = np.exp(-0.5 * (np.arange(-h, h + 1) / sig) ** 2)
    g /= g.sum()
    flat_x = x.reshape(-1, K)
    flat_o = out.reshape(-1, K)
    for i in range(flat_x.shape[0]):
        flat_o[i, h:K - h] = np.convolve(flat_x[i], g, mode="valid")  # NaN spreads over its window
    return out


def sign_runs(x: np.ndarray, dt: float = 1.0) -> np.ndarray:
    """Runs of constant sign of x (..., K) -> (..., 2): [mean run duration, complete runs].

    NaN samples are dropped; zeros continue the current run (leading zeros join the first
    signed run). A run lasting n samples lasts n dt. The mean is taken over the *complete*
    runs, bounded by a sign change at both ends; the first and last runs are cut by the ends
    of the record and are used only when there is no complete run (then the mean of all runs,
    a lower bound, and [1] = 0). NaN where x has no nonzero finite sample.
    """
    x = np.asarray(x, dtype=np.float64)
    lead = x.shape[:-1]
    flat = x.reshape(-1, x.shape[-1])
    out = np.full((flat.shape[0], 2), np.nan)
    for i in range(flat.shape[0]):
        s = np.sign(flat[i][np.isfinite(flat[i])])
        nz = np.flatnonzero(s)
        if nz.size == 0:
            continue
        # forward-fill zeros with the last sign (leading zeros: the first nonzero sign)
        idx = np.maximum.accumulate(np.where(s != 0, np.arange(s.size), 0))
        s = np.where(np.arange(s.size) < nz[0], s[nz[0]], s[idx])
        edges = np.concatenate(([0], np.flatnonzero(np.diff(s) != 0) + 1, [s.size]))
        runs = np.diff(edges) * float(dt)
        inner = runs[1:-1]
        out[i] = (inner.mean(), inner.size) if inner.size else (runs.mean(), 0.0)
    return out.reshape(lead + (2,))
