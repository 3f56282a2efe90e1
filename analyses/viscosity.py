"""Kinematic shear viscosity ν(k) from the transverse momentum current of a periodic run.

Definitions (2D, k_B = 1, T per translational degree of freedom)::

    k = 2π (n_x, n_y) / L,   ê⊥(k) = (−n_y, n_x) / |n|
    j⊥(k, t) = Σ_i (m_i / m̄) (v_i(t) · ê⊥) exp(i k · r_i(t))          (m̄ the mean mass)
    C⊥(k, t) = Re ⟨ j⊥(k, t0 + t) j⊥(k, t0)* ⟩_t0 / N

j⊥ is the transverse momentum density Σ m_i v_i⊥ e^{ik·r_i} divided by m̄, so that mixtures
are covered: C⊥(k, 0) = Σ_i m_i² ⟨v_i⊥²⟩ / (m̄² N) = T/m̄ in equilibrium (T/m for one mass). Its
hydrodynamic decay (kℓ ≪ 1, ℓ the mean free path) is C⊥(k, t) = C⊥(k, 0) exp(−ν k² t) with the
kinematic viscosity ν = η/ρ, ρ = N m̄ / L². Time origins: every pair of frames (FFT correlation
of the masked current, frames without a valid particle left out, :func:`_acf`); wavevectors:
every k of a |k| shell (one of each ±k pair: j⊥(−k) = −j⊥(k)*, the same correlation), averaged.
Shells, smallest first (``kmax`` of them): |n|² = 1 ((1,0), (0,1)), 2 ((1,1), (−1,1)),
4 ((2,0), (0,2)), 5 (four vectors), 8, 9, 10, ...

Estimator (primary): the generalised kinematic viscosity ν(k) = 1 / (k² τ(k)) with

    τ(k) = ∫_0^∞ c(t) dt,   c = C⊥ / C⊥(k, 0)

Why the integral: whatever the relaxation law, C̃⊥(k, s) = C⊥(k, 0) / (s + k² ν̃(k, s)) defines
the generalised viscosity ν̃ (generalised hydrodynamics; Hansen & McDonald, *Theory of Simple
Liquids*), so ∫c = 1/(k² ν̃(k, 0)) exactly and ν̃(k, 0) → ν as k → 0: the integral needs no fit
window and no model of the short-time, non-exponential (free-streaming, collisional) start of
c, which a fit of ln c must exclude by hand. Only its late part is modelled: the integral
runs to t*, the first lag where c <= ``tail_from`` (e^{-2}), c < ``floor_sigmas`` × c_err (the
noise floor, c_err its standard error) or c <= 0, among the lags where c_err is known (none:
the last of them), and the rest is the hydrodynamic exponential with the curve's own time,
∫_{t*}^∞ c = c(t*) τ, hence τ = I(t*) / (1 − c(t*)). Between lags c is interpolated
exponentially (log-linearly; linearly where a value is <= 0). On an exact exponential
c = e^{−νk²t} this returns ν to round-off, whatever the lag step and t*. Stopping at e^{-2}
rather than at the noise floor halves the variance: on OU mode amplitudes (2 wavevectors over
830 decay times) the relative scatter of τ is 6.6 % with the floor alone, 4.2 % with
``tail_from`` = e^{-2} (the integral still covers 86 % of the area), 3.3 % at 1/e. ``nu_e`` =
1/(k² t_e), t_e the 1/e time of c (log-linear interpolation), is the shape check: ν_e = ν for
an exponential decay, ν_e < ν when the start is slower (ballistic, kℓ not small).

Errors: independent estimates b of c (``runs``: the runs of a sweep stacked along a seed/run
dim, c = the run-averaged C⊥ normalised; otherwise ``n_blocks`` consecutive time segments of
each run, each correlated on its own, lags up to the segment length) give c_err = std_b/√n_b
at each lag, and the linearised pseudo-values of τ, τ_b = (I_b(t*) + τ c_b(t*)) / (1 − c(t*))
(each c_b integrated to the common t*), give τ_err = std_b(τ_b)/√n_b; ν_err = ν τ_err/τ.

Transverse velocity structure factor (the static, lag-0 counterpart)::

    S⊥(k) = ⟨|j⊥(k, t)|²⟩_t / N      (= C⊥(k, 0); T/m̄ at every k in an elastic gas)

averaged over the samples (frames with a valid particle) and the wavevectors of each shell,
against ``T_over_m`` = Σ_i m_i |v_i|² / (2 N m̄), the kinetic energy per particle over m̄ (T/m̄
in 2D; from the same frames, or ``attrs["kinetic_energy_mean"]`` / (N m̄) for kept currents,
the run's mean over its frames). A gas heated by white noise has S⊥(k) > T/m rising as 1/k² at
small k (:func:`granxr.theory.heated_transverse_excess`). Errors: the standard error
over the runs of ``runs`` (each run's S⊥ and S⊥/T an estimate), else over ``n_blocks``
consecutive time segments of each run (the segments must be longer than the decay time
1/(νk²) of the smallest shell for the error to hold: |j⊥|² is correlated over it).

Functions
---------
* :func:`transverse_structure_factor` -> Dataset on (..., k): ``S_perp`` (length²/time²),
  ``S_perp_err``, ``T_over_m`` (length²/time²), ``S_rel`` = S⊥ / T_over_m (1), ``S_rel_err``,
  ``n_samples`` (samples averaged per run), coordinates as for ``viscosity``.
* :func:`transverse_current_acf` -> DataArray (..., k, lag) C⊥ in length²/time², coordinates
  ``k`` (|k|, 1/length), ``shell`` (|n|²) and ``n_modes`` (wavevectors averaged) on ``k``.
* :func:`viscosity` -> Dataset on (..., k): ``nu`` (length²/time), ``nu_err``, ``eta`` = ν ρ
  (2D shear viscosity, mass/time), ``eta_err``, ``nu_e``, ``nu_e_err``, ``C0`` (C⊥(k, 0),
  length²/time²), ``t_star`` and ``C_cut`` (c(t*): the fraction extrapolated, ≲ 0.1 when the
  curve was followed into its noise), ``tau`` (τ(k), time), ``n_modes``, ``rho`` (mass/length²).
* :func:`currents` -> DataArray (..., time, mode) complex: j⊥ of every wavevector.
* :func:`shells` -> the integer wavevectors of the ``kmax`` smallest shells.

Sources (``online``): the particle frames (``position``, ``velocity``), or the currents the
engine kept at every correlator sample (``correlators.wavevectors``: ``transverse_current``
(current_time, wavevector), :mod:`granxr.multitau`), which need no particle frames. ``online``
None takes the frames when the run has them, else the kept currents; True / False force one.
The two are the same sums (to round-off when the samples coincide with frames).

Shapes: ``position`` / ``velocity`` (..., time, particle, spatial) -> (..., k, lag) or (..., k);
``mass`` (particle,) or with sweep dims; the run dim (``runs``) is averaged away by
:func:`viscosity`. When the box side is a sweep coordinate ``box`` the ``k`` dim has no index
and |k| is the coordinate ``wavenumber`` (box, k). Dask in, dask out: the currents are summed
over particle blocks (one task per block and time chunk), the time series (N_modes per frame)
is brought into one chunk for the FFT. Only periodic boundaries are accepted: with walls the
box's Fourier modes are not transverse hydrodynamic modes (no translational invariance, no-slip
or reflecting walls impose their own shear profiles).

References: 2D Enskog viscosity :func:`granxr.theory.enskog_viscosity` (Gass, J. Chem.
Phys. 54, 1898 (1971)); measured hard-disk transport against Enskog: García-Rojo, Luding & Brey,
Phys. Rev. E 74, 061305 (2006).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.fft as sfft
import xarray as xr
from granxr.analyses import _common as C

__all__ = ["shells", "currents", "transverse_current_acf", "viscosity", "transverse_structure_factor"]

#: c = C/C0 below which the integral stops and the exponential tail takes over (e^-2: the integral
#: covers 86 % of an exponential's area; beyond, where c is noisiest, the tail c(t*) tau)
TAIL_FROM = math.exp(-2.0)

#: sweep dims of independent runs that ``runs="auto"`` averages over
RUN_DIMS = ("seed", "run")


# ---------------------------------------------------------------------- wavevectors
def shells(kmax: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``kmax`` smallest |n| shells of integer wavevectors: (n (Q, 2) int, the shell index
    of each (Q,), |n|² of each shell (kmax,)); one vector of each ±n pair (n_y > 0, or n_y = 0
    and n_x > 0), shells in increasing |n|, vectors within a shell in increasing angle."""
    kmax = int(kmax)
    if kmax < 1:
        raise ValueError(f"kmax must be >= 1 (the number of |k| shells), got {kmax}")
    r = 1
    while True:  # a disc of radius r holds every |n|^2 <= r^2 : enough once kmax shells fit
        n = np.array([(x, y) for x in range(-r, r + 1) for y in range(0, r + 1)
                      if (y > 0 or x > 0) and x * x + y * y <= r * r])
        n2 = np.unique((n ** 2).sum(1))
        if n2.size >= kmax:
            break
        r += 1
    keep = n2[:kmax]
    n = n[np.isin((n ** 2).sum(1), keep)]
    order = np.lexsort((np.arctan2(n[:, 1], n[:, 0]), (n ** 2).sum(1)))
    n = n[order]
    shell = np.searchsorted(keep, (n ** 2).sum(1))
    return n.astype(np.int64), shell.astype(np.int64), keep.astype(np.int64)


# ---------------------------------------------------------------------- kernels (numpy)
def _current_kernel(x, mv, L, nvec):
    """x, mv (..., P, 2) positions and mass-weighted velocities, L (...) box sides, nvec (Q, 2)
    -> (..., Q + 1) complex: j⊥ of each wavevector and, last, the count of valid particles
    (finite x and mv). Rows are processed in batches of ~2^20 particle-modes."""
    x = np.asarray(x, dtype=np.float64)
    mv = np.asarray(mv, dtype=np.float64)
    P = x.shape[-2]
    lead = np.broadcast_shapes(x.shape[:-2], mv.shape[:-2], np.shape(L))
    x = np.broadcast_to(x, lead + (P, 2)).reshape(-1, P, 2)
    mv = np.broadcast_to(mv, lead + (P, 2)).reshape(-1, P, 2)
    Lr = np.broadcast_to(np.asarray(L, dtype=np.float64), lead).reshape(-1)
    nvec = np.asarray(nvec, dtype=np.float64)
    Q = nvec.shape[0]
    perp = np.stack([-nvec[:, 1], nvec[:, 0]], axis=-1) / np.sqrt((nvec ** 2).sum(1))[:, None]
    R = x.shape[0]
    out = np.zeros((R, Q + 1), dtype=np.complex128)
    batch = max(1, (1 << 20) // max(1, P * Q))
    for s in range(0, R, batch):
        xs, ms = x[s:s + batch], mv[s:s + batch]
        ok = np.isfinite(xs).all(-1) & np.isfinite(ms).all(-1)
        xs = np.where(ok[..., None], xs, 0.0)
        ms = np.where(ok[..., None], ms, 0.0)
        phase = (xs @ nvec.T) * (2 * np.pi / Lr[s:s + batch])[:, None, None]  # (b, P, Q)
        amp = ms @ perp.T                                                   # (b, P, Q)
        out[s:s + batch, :Q].real = (amp * np.cos(phase)).sum(1)
        out[s:s + batch, :Q].imag = (amp * np.sin(phase)).sum(1)
        out[s:s + batch, Q] = ok.sum(1)
    return out.reshape(lead + (Q + 1,))


def _autocorr(z: np.ndarray) -> np.ndarray:
    """Σ_t0 z(t0 + k) z(t0)* along axis -2 (time) of z (..., T, Q), k = 0..T−1 (FFT, zero-padded)."""
    T = z.shape[-2]
    n = sfft.next_fast_len(2 * T - 1)
    F = sfft.fft(z, n=n, axis=-2)
    return sfft.ifft(F * np.conj(F), axis=-2)[..., :T, :]


def _acf_one(j, cnt, shell, n_shells):
    """j (..., T, Q) complex currents, cnt (..., T) valid particles per frame -> C⊥ (..., S, T):
    the masked time-origin average, / N̄ (mean count over valid frames), averaged over the modes
    of each shell (S = n_shells)."""
    good = (cnt > 0).astype(np.float64)
    jz = np.where(good[..., None] > 0, j, 0.0)
    acf = _autocorr(jz).real
    pairs = np.rint(_autocorr(good[..., None].astype(np.complex128)).real[..., 0])  # (..., T)
    with np.errstate(invalid="ignore", divide="ignore"):
        nbar = (cnt * good).sum(-1) / good.sum(-1)
        acf = acf / np.where(pairs > 0, pairs, np.nan)[..., None] / nbar[..., None, None]
    out = np.stack([acf[..., shell == s].mean(-1) for s in range(n_shells)], axis=-2)
    return out  # (..., S, T)


def _acf(jc, shell, n_shells, n_blocks):
    """jc (..., T, Q + 1) (currents + counts) -> C (..., S, T) over the whole series and, for
    ``n_blocks`` >= 2, the C of each of n_blocks consecutive segments (..., B, S, T), NaN beyond
    a segment's length."""
    jc = np.asarray(jc)
    j, cnt = jc[..., :-1], jc[..., -1].real
    T = j.shape[-2]
    full = _acf_one(j, cnt, shell, n_shells)
    if not n_blocks:
        return full
    B = int(n_blocks)
    seg = T // B
    blocks = np.full(full.shape[:-2] + (B,) + full.shape[-2:], np.nan)
    if seg >= 2:
        for b in range(B):
            sl = slice(b * seg, (b + 1) * seg)
            blocks[..., b, :, :seg] = _acf_one(j[..., sl, :], cnt[..., sl], shell, n_shells)
    return full, blocks


def _sk(jc, tm, shell, n_shells, n_blocks):
    """jc (..., T, Q + 1) (currents + counts), tm (..., T) T/m̄ of each sample (NaN: unknown)
    -> (..., 1 + B, S + 2): per row (the whole series, then each of B = ``n_blocks``
    consecutive segments) S⊥ of each shell (⟨|j|²⟩ over the valid samples / N̄, averaged over
    the shell's modes), the mean T/m̄ and the number of valid samples."""
    jc = np.asarray(jc)
    j, cnt = jc[..., :-1], jc[..., -1].real
    tm = np.broadcast_to(np.asarray(tm, dtype=np.float64), cnt.shape)
    T = j.shape[-2]
    B = int(n_blocks) if n_blocks else 0
    seg = T // B if B else T
    rows = [slice(0, T)] + [slice(b * seg, (b + 1) * seg) for b in range(B)]
    out = np.full(cnt.shape[:-1] + (len(rows), n_shells + 2), np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        for r, sl in enumerate(rows):
            if sl.stop - sl.start < 1:
                continue
            good = cnt[..., sl] > 0
            ng = good.sum(-1)
            p2 = np.where(good[..., None], np.abs(j[..., sl, :]) ** 2, 0.0).sum(-2)      # (..., Q)
            nbar = np.where(good, cnt[..., sl], 0.0).sum(-1) / ng
            s = p2 / (ng * nbar)[..., None]
            for k in range(n_shells):
                out[..., r, k] = s[..., shell == k].mean(-1)
            tg = np.where(good & np.isfinite(tm[..., sl]), tm[..., sl], 0.0)
            nt = (good & np.isfinite(tm[..., sl])).sum(-1)
            out[..., r, n_shells] = np.where(nt > 0, tg.sum(-1) / np.maximum(nt, 1), np.nan)
            out[..., r, n_shells + 1] = ng
    return out


def _loglin_cum(c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Cumulative ∫_0^{t_k} c dt of c (..., K) on the lags t (K,), interpolating exponentially
    between samples (exact for exponentials) and linearly where a sample is <= 0."""
    a, b = c[..., :-1], c[..., 1:]
    h = np.diff(t)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        pos = (a > 0) & (b > 0)
        r = np.where(pos, b / np.where(pos, a, 1.0), 1.0)
        lr = np.log(r)
        small = np.abs(lr) < 1e-8
        # (b - a) / ln(b / a), the logarithmic mean; its series near a = b
        lm = np.where(small, a * (1 + lr / 2 + lr * lr / 6), (b - a) / np.where(small, 1.0, lr))
        seg = np.where(pos, lm, 0.5 * (a + b)) * h
    cum = np.zeros(c.shape)
    cum[..., 1:] = np.cumsum(seg, axis=-1)
    return cum


def _crossing(c: np.ndarray, t: np.ndarray, level: float) -> np.ndarray:
    """First time c (..., K) falls to ``level`` (> 0), log-linear interpolation between the
    bracketing samples (linear if one is <= 0); NaN if it never does."""
    hit = c <= level
    j = np.argmax(hit, axis=-1)
    jm = np.maximum(j - 1, 0)
    c1 = np.take_along_axis(c, j[..., None], -1)[..., 0]
    c0 = np.take_along_axis(c, jm[..., None], -1)[..., 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        loglin = (c0 > 0) & (c1 > 0) & (c0 != c1)
        frac_log = np.log(np.where(loglin, c0 / level, 1.0)) / np.log(np.where(loglin, c0 / c1, 2.0))
        frac_lin = np.where(c0 != c1, (c0 - level) / (c0 - c1), 0.0)
    frac = np.where(loglin, frac_log, frac_lin)
    out = np.where(j == 0, t[0], t[jm] + frac * (t[j] - t[jm]))
    return np.where(hit.any(-1), out, np.nan)


def _cut_index(c, err, sigmas, tail_from):
    """Index of t* in c, err (..., K): the first lag with a finite err where c <= tail_from,
    c <= 0 or c < sigmas · err; none: the last lag with a finite err; -1 where no err is finite."""
    K = c.shape[-1]
    fin = np.isfinite(err) & np.isfinite(c)
    with np.errstate(invalid="ignore"):
        hit = fin & ((c <= max(float(tail_from), 0.0)) | (c < sigmas * err))
    first = np.argmax(hit, axis=-1)
    last = K - 1 - np.argmax(fin[..., ::-1], axis=-1)
    idx = np.where(hit.any(-1), first, last)
    return np.where(fin.any(-1), idx, -1)


def _estimates(c, err, t, sigmas, tail_from):
    """c, err (..., K) normalised curve and its standard error, lags t (K,) -> (..., 5):
    t*, I = ∫_0^{t*} c, c(t*), t_e (the 1/e time, searched up to the noise floor) and the
    noise-floor lag itself; NaN where t* is undefined or at lag 0."""
    c = np.asarray(c, dtype=np.float64)
    err = np.broadcast_to(err, c.shape)
    idx = _cut_index(c, err, sigmas, tail_from)
    floor = _cut_index(c, err, sigmas, 0.0)
    ok = idx >= 1
    ii = np.where(ok, idx, 0)[..., None]
    cum = _loglin_cum(c, t)
    I = np.take_along_axis(cum, ii, -1)[..., 0]
    cs = np.take_along_axis(c, ii, -1)[..., 0]
    # the 1/e time, searched up to the noise floor (beyond: noise); NaN if c stays above 1/e
    lagmask = np.arange(c.shape[-1]) <= floor[..., None]
    te = _crossing(np.where(lagmask, c, np.inf), t, math.exp(-1.0))
    nan = np.nan
    tf = np.where(floor >= 0, t[np.maximum(floor, 0)], nan)
    return np.stack([np.where(ok, t[ii[..., 0]], nan), np.where(ok, I, nan), np.where(ok, cs, nan),
                     np.where(ok, te, nan), tf], axis=-1)


def _lag_index(t, times, shape):
    """Index of each of ``times`` (broadcast to ``shape``) on the lag grid t, and where finite."""
    ts = np.broadcast_to(np.asarray(times, dtype=np.float64), shape)
    ok = np.isfinite(ts)
    idx = np.searchsorted(t, np.where(ok, ts, t[0]) - 1e-9 * (t[-1] - t[0] + 1))
    return np.clip(idx, 0, t.size - 1), ok


def _block_estimates(cb, t, t_star, t_floor):
    """Per-estimate curves cb (..., K), common t* and noise-floor time (...) -> (..., 3):
    ∫_0^{t*} c_b, c_b(t*), the 1/e time of c_b (searched up to t_floor; NaN if it stays above)."""
    cb = np.asarray(cb, dtype=np.float64)
    idx, ok = _lag_index(t, t_star, cb.shape[:-1])
    jf, okf = _lag_index(t, t_floor, cb.shape[:-1])
    cum = _loglin_cum(cb, t)
    I = np.take_along_axis(cum, idx[..., None], -1)[..., 0]
    cs = np.take_along_axis(cb, idx[..., None], -1)[..., 0]
    lagmask = np.arange(cb.shape[-1]) <= np.where(okf, jf, -1)[..., None]
    te = _crossing(np.where(lagmask, cb, np.inf), t, math.exp(-1.0))
    return np.where(ok[..., None], np.stack([I, cs, te], axis=-1), np.nan)


# ---------------------------------------------------------------------- xarray plumbing
def _require_periodic(ds: xr.Dataset, what: str) -> None:
    b = C.boundary_of(ds)
    kinds = sorted({str(x) for x in np.atleast_1d(np.asarray(b.values if isinstance(b, xr.DataArray) else b))})
    bad = [k for k in kinds if k != "periodic"]
    if bad:
        raise ValueError(f"{what}() needs a periodic box, this run's boundary is {', '.join(map(repr, bad))}: "
                         f"with walls the box's Fourier modes exp(i k·r) are not transverse hydrodynamic modes "
                         f"(no translational invariance)")


def _use_online(ds: xr.Dataset, what: str, online: bool | None) -> bool:
    """Whether to read the kept currents (True) or the particle frames (False)."""
    if C.protocol(ds) == "escape":
        C.require_stationary(ds, what)  # the escape protocol's message
    kept, framed = "transverse_current" in ds, "velocity" in ds
    use = (not framed and kept) if online is None else bool(online)
    if use and not kept:
        raise ValueError(f"{what}(online=True) needs the run's transverse currents (correlators.wavevectors > 0): "
                         f"this run has none")
    if not use and not framed:
        raise ValueError(f"{what}() needs particle frames (position and velocity) or the run's transverse "
                         f"currents (correlators.wavevectors > 0): this run has neither")
    return use


def _kept(ds: xr.Dataset, nvec: np.ndarray) -> xr.DataArray:
    """(..., time, mode) complex from the kept currents: j⊥ of ``nvec`` (Q, 2) (a kept −n gives
    j⊥(n) = −j⊥(−n)*) and, as mode Q, the number of particles."""
    j = ds["transverse_current"]
    kept = np.asarray(ds["wavevector_n"].transpose(..., "wavevector", "spatial").values)
    if kept.ndim > 2:  # a sweep: one list per run, which must be the same
        runs = kept.reshape((-1,) + kept.shape[-2:])
        if not (runs == runs[:1]).all():
            raise ValueError("the kept currents' wavevector_n must be the same for every run of a sweep "
                             "(the same correlators.wavevectors); these runs kept different ones")
        kept = runs[0]
    cols, flip = [], []
    for n in nvec:
        same = np.flatnonzero((kept == n).all(1))
        opp = np.flatnonzero((kept == -n).all(1))
        if not same.size and not opp.size:
            n2 = int((kept ** 2).sum(1).max()) if kept.size else 0
            raise ValueError(f"the run kept the currents up to |n|^2 = {n2} (correlators.wavevectors = "
                             f"{len(np.unique((kept ** 2).sum(1)))} shells): kmax asks for n = {tuple(int(v) for v in n)}")
        cols.append(int(same[0]) if same.size else int(opp[0]))
        flip.append(not same.size)
    sel = j.isel(wavevector=xr.DataArray(cols, dims="mode")).drop_vars("wavevector", errors="ignore")
    if any(flip):
        sel = xr.where(xr.DataArray(flip, dims="mode"), -np.conj(sel), sel)
    count = xr.full_like(sel.isel(mode=slice(0, 1)), complex(ds.sizes["particle"]))
    return xr.concat([sel, count], dim="mode").rename(current_time="time").transpose(..., "time", "mode")


def _weights(ds: xr.Dataset):
    """m_i / m̄ (..., particle) over the particles with a finite mass (NaN for the others), and
    the total mass (...); without ``mass``: 1 and N."""
    if "mass" not in ds:
        w = xr.ones_like(ds["particle"], dtype=np.float64)
        return w, w.sum("particle")
    m = ds["mass"].astype(np.float64)
    return m / m.mean("particle", skipna=True), m.sum("particle", skipna=True)


def _k_coords(ds: xr.Dataset, n2: np.ndarray, n_modes: np.ndarray) -> dict:
    """Coordinates of the ``k`` dim: ``k`` = 2π|n|/L (or, L a sweep coordinate, ``wavenumber``
    (box, k)), ``shell`` = |n|², ``n_modes``."""
    from granxr.units import unit_attrs

    L = C.box_length(ds)
    kattrs = {**unit_attrs("1/length", ds.attrs), "long_name": "wavenumber |k| = 2 pi |n| / L"}
    one = unit_attrs("1")
    coords: dict[str, Any] = {"shell": ("k", n2, {**one, "long_name": "|n|^2 of the wavevectors k = 2 pi n / L"}),
              "n_modes": ("k", n_modes, {**one, "long_name": "wavevectors averaged in the |k| shell"})}
    kn = 2 * np.pi * np.sqrt(n2.astype(float))
    if isinstance(L, xr.DataArray):
        coords["wavenumber"] = (xr.DataArray(kn, dims="k") / L).assign_attrs(kattrs)
    else:
        coords["k"] = ("k", kn / L, kattrs)
    return coords


def _currents(ds: xr.Dataset, nvec: np.ndarray) -> xr.DataArray:
    """(..., time, mode) complex: j⊥ of the wavevectors ``nvec`` (Q, 2) and, as mode Q, the
    number of particles summed at each frame."""
    Q = nvec.shape[0]
    x = ds["position"].astype(np.float64, copy=False)  # wrapped or not: e^{ik.(r + nL)} = e^{ik.r}
    w, _ = _weights(ds)
    mv = (ds["velocity"].astype(np.float64, copy=False) * w).transpose(*x.dims)
    if C.is_dask(x) or C.is_dask(mv):  # the same particle blocks and time chunks for both
        ref = x if C.is_dask(x) else mv
        chunks = {**dict(zip(ref.dims, ref.variable.chunks or ())), "spatial": -1}
        x, mv = x.chunk(chunks), mv.chunk(chunks)
    xb = C.blocked(x, "particle", None, core=("spatial",))
    mvb = C.blocked(mv, "particle", None, core=("spatial",))
    return xr.apply_ufunc(
        _current_kernel, xb, mvb, C.box_length(ds),
        input_core_dims=[["member", "spatial"], ["member", "spatial"], []],
        output_core_dims=[["mode"]],
        kwargs={"nvec": nvec}, dask="parallelized", output_dtypes=[np.complex128],
        dask_gufunc_kwargs={"output_sizes": {"mode": Q + 1}},
    ).sum("block")


def _series(ds: xr.Dataset, nvec: np.ndarray, online: bool) -> xr.DataArray:
    return _kept(ds, nvec) if online else _currents(ds, nvec)


def _times(ds: xr.Dataset, online: bool) -> xr.DataArray:
    return ds["current_time"].rename(current_time="time") if online else ds["time"]


def currents(ds: xr.Dataset, kmax: int = 3, online: bool | None = None) -> xr.DataArray:
    """Transverse momentum currents j⊥(k, t) = Σ_i (m_i/m̄) v_i⊥ e^{ik·r_i} of every wavevector
    of the ``kmax`` smallest |k| shells, dims (..., time, mode) complex; coordinates ``nx``,
    ``ny``, ``shell`` (|n|²) on ``mode`` and ``count`` (..., time), the particles summed.
    ``online``: from the frames or the run's kept currents (module docstring)."""
    use = _use_online(ds, "currents", online)
    _require_periodic(ds, "currents")
    nvec, shell, n2 = shells(kmax)
    Q = nvec.shape[0]
    jc = _series(ds, nvec, use)
    j = jc.isel(mode=slice(0, Q)).assign_coords(
        nx=("mode", nvec[:, 0]), ny=("mode", nvec[:, 1]), shell=("mode", n2[shell]),
        count=jc.isel(mode=Q, drop=True).real)
    return C.label(j, ds, "length/time", "transverse current j_perp(k, t), mass-weighted by m_i / m_mean",
                   name="j_perp")


def _acf_parts(ds: xr.Dataset, kmax: int, n_blocks: int, online: bool = False):
    """C⊥ (..., k, lag) and, for n_blocks >= 2, the time-segment curves (..., block, k, lag)."""
    nvec, shell, n2 = shells(kmax)
    jc = _series(ds, nvec, online)
    if C.is_dask(jc):
        jc = jc.chunk({"time": -1, "mode": -1})
    T, S = jc.sizes["time"], n2.size
    nb = int(n_blocks) if n_blocks and n_blocks >= 2 else 0
    outs = [["k", "lag"]] + ([["block", "k", "lag"]] if nb else [])
    sizes = {"k": S, "lag": T, **({"block": nb} if nb else {})}
    nlead = jc.ndim - 2
    meta = tuple(np.empty((0,) * (nlead + len(o))) for o in outs)  # real outputs of a complex input
    res = xr.apply_ufunc(
        _acf, jc, input_core_dims=[["time", "mode"]], output_core_dims=outs,
        kwargs={"shell": shell, "n_shells": S, "n_blocks": nb},
        dask="parallelized",
        dask_gufunc_kwargs={"output_sizes": sizes, "meta": meta if nb else meta[0]},
    )
    full, blocks = res if nb else (res, None)
    coords = {**_k_coords(ds, n2, np.bincount(shell, minlength=S)), "lag": C.lag_coord(_times(ds, online))}
    full = full.assign_coords(coords)
    if blocks is not None:
        blocks = blocks.assign_coords(coords)
    return full, blocks


def transverse_current_acf(ds: xr.Dataset, kmax: int = 3, online: bool | None = None) -> xr.DataArray:
    """Transverse current autocorrelation C⊥(k, t) = Re⟨j⊥(k, t0 + t) j⊥(k, t0)*⟩ / N, averaged
    over time origins and the wavevectors of each of the ``kmax`` smallest |k| shells, dims
    (..., k, lag).

    Units length²/time² (C⊥(k, 0) = T/m̄ in equilibrium); ``k`` coordinate |k| (1/length), with
    ``shell`` (|n|²) and ``n_modes``. ``online``: from the frames or the run's kept currents.
    Periodic runs only (ValueError otherwise). See the module docstring for the definitions."""
    use = _use_online(ds, "transverse_current_acf", online)
    _require_periodic(ds, "transverse_current_acf")
    full, _ = _acf_parts(ds, kmax, 0, use)
    return C.label(full, ds, "length^2/time^2", "transverse current autocorrelation C_perp(k, t)",
                   name="C_perp", definition="Re<j(k, t0 + t) j(k, t0)*> / N, j = sum_i (m_i / m_mean) "
                   "v_i,perp exp(i k.r_i)")


def _run_dim(ds: xr.Dataset, runs):
    if runs == "auto":
        found = [d for d in RUN_DIMS if d in ds.dims]
        return found[0] if found else None
    if runs is not None and runs not in ds.dims:
        raise ValueError(f"runs={runs!r} is not a dimension of the dataset (dims: {', '.join(map(str, ds.dims))})")
    return runs


def _lag_ufunc(func, *args, n_out, core, kwargs=None):
    return xr.apply_ufunc(func, *args, input_core_dims=core, output_core_dims=[["q"]], kwargs=kwargs or {},
                          dask="parallelized", output_dtypes=[np.float64],
                          dask_gufunc_kwargs={"output_sizes": {"q": n_out}})


def viscosity(ds: xr.Dataset, kmax: int = 3, runs: str | None = "auto", n_blocks: int = 8,
              floor_sigmas: float = 2.0, tail_from: float = TAIL_FROM, c: xr.DataArray | None = None,
              c_err: xr.DataArray | None = None, online: bool | None = None) -> xr.Dataset:
    """Kinematic shear viscosity ν(k) = 1/(k² ∫_0^∞ C⊥(k, t)/C⊥(k, 0) dt) of the ``kmax``
    smallest |k| shells, a Dataset on (..., k).

    Variables ``nu``, ``nu_err``, ``eta`` (= ν ρ), ``eta_err``, ``nu_e`` (from the 1/e time),
    ``nu_e_err``, ``C0``, ``tau``, ``t_star``, ``C_cut``, ``rho``. ``runs``: a dim of
    independent runs (a sweep stacked along seeds) averaged over, the errors being standard
    errors over those runs; ``"auto"``: ``seed`` or ``run`` if the dataset has it; None: every
    sweep member on its own. Without a run dim the errors come from ``n_blocks`` consecutive
    time segments of each run (lags up to T/n_blocks). The integral stops at t*, the first lag
    where c <= ``tail_from``, c < ``floor_sigmas`` × c_err or c <= 0; beyond, the exponential
    tail c(t*) τ (``tail_from`` = 0: the noise floor alone). ``c`` / ``c_err``: a normalised
    curve c(k, lag) = C⊥/C⊥(k, 0) and its standard error to use instead of the run's (both
    given: the errors ``*_err`` and ``C0`` are NaN; one given: the other, and the errors, from
    the run). ``online``: from the frames or the run's kept currents (module docstring).
    Periodic runs only (ValueError otherwise). See the module docstring for the estimator and
    its errors.
    """
    use = _use_online(ds, "viscosity", online)
    _require_periodic(ds, "viscosity")
    rdim = _run_dim(ds, runs)
    _, mass_total = _weights(ds)
    rho = mass_total / C.box_length(ds) ** 2
    if c is not None and c_err is not None:
        cn, err, cb, C0 = c, c_err, None, c.isel(lag=0, drop=True) * np.nan
        how = "none: c and c_err given"
    elif rdim is not None:
        full, _ = _acf_parts(ds, kmax, 0, use)
        C0r = full.isel(lag=0, drop=True)
        C0 = C0r.mean(rdim)
        cn = full.mean(rdim) / C0
        cb = (full / C0r).rename({rdim: "block"}).drop_vars("block", errors="ignore")
        err = C.block_stderr(cb).transpose(*cn.dims)
        how = f"standard error over the {ds.sizes[rdim]} runs along {rdim!r}"
        rho = rho.mean(rdim) if rdim in getattr(rho, "dims", ()) else rho
    else:
        full, blocks = _acf_parts(ds, kmax, n_blocks, use)
        if blocks is None:
            raise ValueError(f"n_blocks must be >= 2 for errors from time blocks, got {n_blocks}")
        C0 = full.isel(lag=0, drop=True)
        cn = full / C0
        cb = blocks / blocks.isel(lag=0, drop=True)
        err = C.block_stderr(cb).transpose(*cn.dims)
        how = f"standard error over {int(n_blocks)} consecutive time blocks of each run"
    if c is not None:  # c alone: the run's errors and estimates b for it
        cn = c
    elif c_err is not None:
        err = c_err
    out = _estimate(cn, err, cb, C0, rho, how, ds, floor_sigmas, tail_from)
    lead = [d for d in ds["transverse_current" if use else "position"].dims if d in out.dims]
    return out.transpose(*lead, ..., "k")


def _t_over_m(ds: xr.Dataset, online: bool, like: xr.DataArray) -> xr.DataArray:
    """T/m̄ of each sample (..., time): Σ_i (m_i/m̄)|v_i|² / (2 N) from the frames; for the kept
    currents the run's mean kinetic energy per particle over m̄ (``kinetic_energy_mean``, a
    variable of a sweep or the dataset's attr, i.e. one value for every member of a stack that
    has no such variable), the same at every sample; NaN if unknown."""
    w, _ = _weights(ds)
    if not online:
        v2 = (ds["velocity"].astype(np.float64, copy=False) ** 2).sum("spatial", skipna=False)
        wv = (w * v2).where(np.isfinite(v2))
        return wv.sum("particle", skipna=True) / (2 * wv.notnull().sum("particle"))
    mbar = ds["mass"].astype(np.float64).mean("particle", skipna=True) if "mass" in ds else 1.0
    n = ds.sizes["particle"]
    ke: xr.DataArray | float = (ds["kinetic_energy_mean"].astype(np.float64) if "kinetic_energy_mean" in ds
                                else float(ds.attrs.get("kinetic_energy_mean", np.nan)))
    t = xr.zeros_like(like.real, dtype=np.float64)
    return t + ke / (n * mbar)


def transverse_structure_factor(ds: xr.Dataset, kmax: int = 3, runs: str | None = "auto", n_blocks: int = 8,
                                online: bool | None = None) -> xr.Dataset:
    """Transverse velocity structure factor S⊥(k) = ⟨|j⊥(k, t)|²⟩_t / N of the ``kmax``
    smallest |k| shells, a Dataset on (..., k).

    Variables ``S_perp`` (length²/time², T/m̄ at every k in an elastic gas), ``S_perp_err``,
    ``T_over_m`` (the kinetic energy per particle over m̄ of the same samples, T/m̄ in 2D),
    ``S_rel`` = S⊥ / T_over_m, ``S_rel_err`` and ``n_samples`` (samples per run). ``runs``: a
    dim of independent runs averaged over, the errors being standard errors over those runs
    (each run's S⊥ and S⊥/T_over_m one estimate); ``"auto"``: ``seed`` or ``run`` if the
    dataset has it; None: every sweep member on its own, the errors from ``n_blocks``
    consecutive time segments of each run. ``online``: from the frames or the run's kept
    currents (module docstring). Periodic runs only (ValueError otherwise)."""
    use = _use_online(ds, "transverse_structure_factor", online)
    _require_periodic(ds, "transverse_structure_factor")
    rdim = _run_dim(ds, runs)
    nvec, shell, n2 = shells(kmax)
    jc = _series(ds, nvec, use)
    if C.is_dask(jc):
        jc = jc.chunk({"time": -1, "mode": -1})
    tm = _t_over_m(ds, use, jc.isel(mode=0, drop=True)).transpose(*[d for d in jc.dims if d != "mode"])
    if C.is_dask(tm):
        tm = tm.chunk({"time": -1})
    S = n2.size
    nb = 0 if rdim is not None else int(n_blocks)
    if rdim is None and nb < 2:
        raise ValueError(f"n_blocks must be >= 2 for errors from time blocks, got {n_blocks}")
    res = xr.apply_ufunc(
        _sk, jc, tm, input_core_dims=[["time", "mode"], ["time"]], output_core_dims=[["row", "q"]],
        kwargs={"shell": shell, "n_shells": S, "n_blocks": nb}, dask="parallelized",
        dask_gufunc_kwargs={"output_sizes": {"row": 1 + nb, "q": S + 2},
                            "meta": np.empty((0,) * (jc.ndim - 2 + 2))})  # real output of a complex input
    sk = res.isel(q=slice(0, S)).rename(q="k")
    tmean = res.isel(q=S, drop=True)
    count = res.isel(q=S + 1, drop=True)
    rel = sk / tmean
    if rdim is not None:
        whole, twhole, relw = sk.isel(row=0, drop=True), tmean.isel(row=0, drop=True), rel.isel(row=0, drop=True)
        s_perp, t_m, s_rel = whole.mean(rdim), twhole.mean(rdim), relw.mean(rdim)
        s_err = C.block_stderr(whole, rdim)
        r_err = C.block_stderr(relw, rdim)
        n_samp = count.isel(row=0, drop=True).mean(rdim)
        how = f"standard error over the {ds.sizes[rdim]} runs along {rdim!r}"
        n_est = ds.sizes[rdim]
    else:
        s_perp, t_m, s_rel = sk.isel(row=0, drop=True), tmean.isel(row=0, drop=True), rel.isel(row=0, drop=True)
        blocks = {"row": "block"}
        s_err = C.block_stderr(sk.isel(row=slice(1, None)).rename(blocks))
        r_err = C.block_stderr(rel.isel(row=slice(1, None)).rename(blocks))
        n_samp = count.isel(row=0, drop=True)
        how = f"standard error over {nb} consecutive time blocks of each run"
        n_est = nb
    coords = _k_coords(ds, n2, np.bincount(shell, minlength=S))
    note: dict[str, Any] = {"error": how, "n_estimates": int(n_est)}
    out = xr.Dataset(attrs=dict(ds.attrs))
    out["S_perp"] = C.label(s_perp, ds, "length^2/time^2", "transverse velocity structure factor S_perp(k)",
                            definition="<|j(k, t)|^2>_t / N, j = sum_i (m_i / m_mean) v_i,perp exp(i k.r_i)")
    out["S_perp_err"] = C.label(s_err, ds, "length^2/time^2", "standard error of S_perp(k)", **note)
    out["T_over_m"] = C.label(t_m, ds, "length^2/time^2", "kinetic energy per particle / m_mean (T / m in 2D)",
                              source="the kept currents' run: attrs kinetic_energy_mean" if use else "the frames")
    out["S_rel"] = C.label(s_rel, ds, "1", "S_perp(k) / (T / m) (1 at every k in an elastic gas)")
    out["S_rel_err"] = C.label(r_err, ds, "1", "standard error of S_perp(k) / (T / m)", **note)
    out["n_samples"] = C.label(n_samp, ds, "1", "samples averaged (per run)")
    out = out.assign_coords(coords)
    lead = [d for d in ds["transverse_current" if use else "position"].dims if d in out.dims]
    return out.transpose(*lead, ..., "k")


def _estimate(cn, err, cb, C0, rho, how: str, like: xr.Dataset, floor_sigmas: float,
              tail_from: float) -> xr.Dataset:
    """The viscosity Dataset from the normalised curve cn (..., k, lag), its error, the
    independent estimates cb (..., block, k, lag) (None: no errors), C⊥(k, 0) and ρ; ``like``
    lends its attrs (run attrs, unit system)."""
    lag = cn["lag"]
    est = _lag_ufunc(_estimates, cn, err, lag, n_out=5, core=[["lag"], ["lag"], ["lag"]],
                     kwargs={"sigmas": float(floor_sigmas), "tail_from": float(tail_from)})
    t_star, I, c_cut, t_e, t_floor = (est.isel(q=i, drop=True) for i in range(5))
    tau = I / (1 - c_cut)
    kk = cn["k"] if "k" in cn.coords else cn["wavenumber"]
    nu = 1 / (kk ** 2 * tau)
    nu_e = 1 / (kk ** 2 * t_e)
    if cb is not None:
        be = _lag_ufunc(_block_estimates, cb, lag, t_star, t_floor, n_out=3, core=[["lag"], ["lag"], [], []])
        Ib, cbs, teb = (be.isel(q=i, drop=True) for i in range(3))
        tau_err = C.block_stderr((Ib + tau * cbs) / (1 - c_cut))
        nu_err = nu * tau_err / tau
        nu_e_err = nu_e * C.block_stderr(teb) / t_e
    else:
        nu_err = nu_e_err = nu * np.nan
    note: dict[str, Any] = {"error": how, "n_estimates": int(cb.sizes["block"]) if cb is not None else 0}
    cut = (f"first lag where C/C0 <= {tail_from:.4g}, C/C0 < {floor_sigmas:g} x its standard error or "
           f"C/C0 <= 0 (none: the last lag with a standard error)")
    out = xr.Dataset(attrs=dict(like.attrs))
    out["nu"] = C.label(nu, like, "length^2/time", "kinematic shear viscosity nu(k) = 1 / (k^2 int_0^inf C/C0 dt)",
                        estimator="integral of C/C0 to t* (log-linear between lags) plus the exponential "
                        "tail C/C0(t*) tau", cutoff=cut)
    out["nu_err"] = C.label(nu_err, like, "length^2/time", "standard error of nu(k)", **note)
    out["eta"] = C.label(nu * rho, like, "mass/time", "2D shear viscosity eta(k) = nu(k) rho")
    out["eta_err"] = C.label(nu_err * rho, like, "mass/time", "standard error of eta(k)", **note)
    out["nu_e"] = C.label(nu_e, like, "length^2/time", "nu_e(k) = 1 / (k^2 t_e), t_e where C/C0 = 1/e",
                          note="equals nu for an exponential decay, below nu when the start is slower")
    out["nu_e_err"] = C.label(nu_e_err, like, "length^2/time", "standard error of nu_e(k)", **note)
    out["C0"] = C.label(C0, like, "length^2/time^2", "C_perp(k, 0) (T / m_mean in equilibrium)")
    out["tau"] = C.label(tau, like, "time", "tau(k) = int_0^inf C/C0 dt = 1 / (nu k^2)")
    out["t_star"] = C.label(t_star, like, "time", "end t* of the integral of C/C0", definition=cut)
    out["C_cut"] = C.label(c_cut, like, "1", "C/C0 at t* (the fraction of tau added as the tail)")
    out["rho"] = C.label(rho, like, "mass/length^2", "mass density rho = sum_i m_i / L^2")
    return out
