"""Shear viscosity from the transverse momentum current: ν(k) = 1/(k² ∫ C⊥/C⊥(0) dt).

Synthetic currents with a known ν first (exact exponentials, a lattice of fixed points carrying
a velocity field of Ornstein-Uhlenbeck transverse modes), then real elastic hard-disk runs
(event-driven, periodic) against the 2D Enskog viscosity (Gass 1971) at φ = 0.1 ... 0.4, the
k dependence of ν(k), and the currents the engines keep (``correlators.wavevectors``) against
the frame-based function.
"""

from __future__ import annotations

import math

import dask
import granxr
import granxr.analyses as A
import numpy as np
import pytest
import xarray as xr
from granxr import theory
from granxr.analyses import testing
from granxr.analyses.viscosity import TAIL_FROM, shells
from granxr.scene import Scene
from scipy.signal import lfilter

# one worker runs this file: its module fixtures are made once (pytest-xdist, --dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_analyses_viscosity")

QUICKSTART = "catalog/scenes/quickstart.toml"


def _no_compute(*args, **kwargs):
    raise AssertionError("computed dask data while building the result")


# ---------------------------------------------------------------------- synthetic currents
def hydro_lattice(T, dt, nu, L=10.0, G=8, n_shells=4, seed=0, sound=3.0, s_perp=None):
    """G×G fixed points on a lattice of the periodic box L carrying the velocity field

        u(r, t) = Σ_q 2 Re[a_q(t) e^{-i k_q·r}] ê⊥_q + Σ_q 2 Re[b_q(t) e^{-i k_q·r}] ê∥_q

    over the wavevectors of the ``n_shells`` smallest |k| shells: transverse amplitudes a_q
    complex OU processes decaying at ν k_q² (⟨a_q(t) a_q(0)*⟩ = e^{-νk²t} / N), longitudinal
    ones b_q damped sound waves (frequency ``sound`` k, a distraction the projection onto ê⊥
    must remove). On the lattice Σ_i e^{i(k − k')·r_i} = N δ_kk' for these k, so the transverse
    current is j⊥(k, t) = N a_k(t) exactly: C⊥(k, t) = e^{-νk²t} in expectation, C⊥(0) = 1.
    ``s_perp``: a function of |k| giving the transverse amplitudes' variance instead
    (⟨|a_q|²⟩ = s_perp(|k_q|)/N: S⊥(k) = C⊥(k, 0) = s_perp(|k|))."""
    rng = np.random.default_rng(seed)
    nvec, _, _ = shells(n_shells)
    k = 2 * np.pi * nvec / L
    kk = np.sqrt((k ** 2).sum(1))
    e_par = k / kk[:, None]
    e_perp = np.stack([-e_par[:, 1], e_par[:, 0]], -1)
    g = (np.arange(G) + 0.5) * L / G
    r = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    N, Q = r.shape[0], nvec.shape[0]
    a_rate = np.exp(-nu * kk ** 2 * dt)
    b_rate = np.exp((-0.5 * nu * kk ** 2 + 1j * sound * kk) * dt)

    def ou(rate, amp):  # x[t] = rate x[t-1] + sqrt(1 - |rate|^2) amp xi[t], stationary from t = 0
        xi = (rng.normal(size=(T, Q)) + 1j * rng.normal(size=(T, Q))) * amp / np.sqrt(2 * N)
        xi[1:] *= np.sqrt(1 - abs(rate) ** 2)
        out = np.empty((T, Q), complex)
        for q in range(Q):  # an AR(1) filter per mode
            out[:, q] = lfilter([1.0], [1.0, -rate[q]], xi[:, q])
        return out

    a, b = ou(a_rate, 1.0 if s_perp is None else np.sqrt(s_perp(kk))), ou(b_rate, 3.0)
    phase = np.exp(-1j * r @ k.T)                                      # (N, Q)
    v = np.stack([2 * (a @ (phase * e_perp[:, d]).T + b @ (phase * e_par[:, d]).T).real
                  for d in range(2)], -1)                              # (T, N, 2)
    pos = np.ascontiguousarray(np.broadcast_to(r, (T, N, 2)))
    return testing.stationary(pos, v, image=np.zeros((T, N, 2)), dt=dt, box=L, boundary="periodic",
                              seed=seed)


def test_shells_are_the_box_smallest_wavevectors():
    n, shell, n2 = shells(4)
    assert n2.tolist() == [1, 2, 4, 5]
    by = {int(s): sorted(map(tuple, n[shell == i].tolist())) for i, s in enumerate(n2)}
    assert by == {1: [(0, 1), (1, 0)], 2: [(-1, 1), (1, 1)], 4: [(0, 2), (2, 0)],
                  5: [(-2, 1), (-1, 2), (1, 2), (2, 1)]}
    # one of each ±n pair: no vector is the negative of another
    assert not (set(map(tuple, n.tolist())) & set(map(tuple, (-n).tolist())))


@pytest.mark.parametrize("dt_over_tau", [0.02, 0.3, 1.0])
@pytest.mark.parametrize("tail_from", [0.0, TAIL_FROM, 0.5])
def test_exact_exponential_gives_nu_exactly(dt_over_tau, tail_from):
    """c = e^{-νk²t}: the integral (log-linear between lags) plus the tail c(t*) τ is exact."""
    nu, L = 4.5, 20.0
    ds = testing.stationary(np.zeros((3, 4, 2)), dt=1.0, box=L, boundary="periodic")
    kv = 2 * np.pi * np.sqrt([1.0, 2.0, 4.0]) / L
    taus = 1 / (nu * kv ** 2)
    dt = dt_over_tau * taus.min()
    lag = np.arange(int(20 * taus.max() / dt) + 2) * dt
    c = xr.DataArray(np.exp(-lag[None, :] / taus[:, None]), dims=("k", "lag"),
                     coords={"k": kv, "lag": lag})
    out = A.viscosity(ds, c=c, c_err=c * 0.0, tail_from=tail_from)
    np.testing.assert_allclose(out["nu"].values, nu, rtol=1e-3)
    np.testing.assert_allclose(out["nu"].values, nu, rtol=1e-9)  # in fact to round-off
    np.testing.assert_allclose(out["nu_e"].values, nu, rtol=1e-9)
    np.testing.assert_allclose(out["tau"].values, taus, rtol=1e-9)
    # a noise floor: c_err = 0.01 cuts at c < 0.02, the tail keeps nu exact
    floor = A.viscosity(ds, c=c, c_err=c * 0 + 0.01, tail_from=0.0)
    assert np.all(floor["C_cut"].values < 0.02 + 1e-12)
    np.testing.assert_allclose(floor["nu"].values, nu, rtol=1e-9)


def test_a_slow_start_is_integrated_not_fitted():
    """c = (1 + t/τ) e^{-t/τ} (zero initial slope, like free streaming): ∫c = 2τ, so
    ν = 1/(2τk²); the 1/e time (2.146 τ) tells it from an exponential."""
    L, tau = 20.0, 3.0
    ds = testing.stationary(np.zeros((3, 4, 2)), dt=1.0, box=L, boundary="periodic")
    k = 2 * np.pi / L
    lag = np.arange(4000) * 0.01
    c = xr.DataArray(((1 + lag / tau) * np.exp(-lag / tau))[None], dims=("k", "lag"),
                     coords={"k": [k], "lag": lag})
    out = A.viscosity(ds, c=c, c_err=c * 0.0, tail_from=0.0)
    np.testing.assert_allclose(float(out["nu"][0]), 1 / (2 * tau * k * k), rtol=1e-4)
    # t_e solves (1 + x) e^{-x} = 1/e: x = 2.1462
    np.testing.assert_allclose(float(out["nu_e"][0]), 1 / (2.14619 * tau * k * k), rtol=1e-4)


def test_ou_transverse_modes_recover_nu_within_the_stated_error():
    """A velocity field of OU transverse modes (and sound waves) on a lattice: every shell
    decays at ν k²; 12 independent runs recover ν within their standard error, and each run's
    time-block error matches the scatter of the runs."""
    nu, T, dt, R = 0.8, 6000, 0.2, 12   # tau(k) = 3.2, 1.6, 0.8: T/tau = 380 at the smallest k
    runs = [hydro_lattice(T, dt, nu, seed=s) for s in range(R)]
    sw = xr.concat(runs, "seed", coords="minimal", compat="override").assign_coords(seed=np.arange(R))
    per = A.viscosity(sw, runs=None)  # every seed on its own: errors from its time blocks
    assert per["nu"].dims == ("seed", "k") and per["nu"].attrs["dimensionality"] == "length^2/time"
    one = A.viscosity(runs[1])
    xr.testing.assert_allclose(per.isel(seed=1, drop=True), one, rtol=1e-10)
    assert one["k"].attrs["dimensionality"] == "1/length"
    np.testing.assert_allclose(one["k"].values, 2 * np.pi * np.sqrt([1, 2, 4]) / 10.0)
    assert one["n_modes"].values.tolist() == [2, 2, 2]
    assert "time blocks" in one["nu_err"].attrs["error"]
    np.testing.assert_allclose(one["C0"].values, 1.0, rtol=0.1)
    nus, errs = per["nu"].values, per["nu_err"].values          # (R, k)
    scatter = nus.std(0, ddof=1)
    # the stated error is the scatter of the estimates over independent runs (chi-square with
    # 11 dof: +-30 % at 2 sigma; the median of 12 block errors is stable to ~10 %)
    ratio = np.median(errs, 0) / scatter
    assert np.all((ratio > 0.6) & (ratio < 1.6)), f"stated error / scatter = {ratio}"
    assert np.all(scatter / nu < 0.1), "each run measures nu to better than 10 %"
    # the runs stacked along seed: c averaged over runs, the error over runs
    out = A.viscosity(sw)
    assert out["nu"].dims == ("k",) and "12 runs along 'seed'" in out["nu_err"].attrs["error"]
    z = (out["nu"].values - nu) / out["nu_err"].values
    assert np.all(np.abs(z) < 3.5), f"nu = {out['nu'].values} +- {out['nu_err'].values}, true {nu}"
    np.testing.assert_allclose(out["nu_err"].values, scatter / np.sqrt(R), rtol=0.5)


def test_structure_factor_recovers_a_heated_spectrum_within_its_error():
    """Transverse modes whose variance rises as 1/k² (the white-noise heated gas' S⊥(k) = T/m +
    η0²/(2νk²), here 1 + 0.8/k²: 1.8, 1.4, 1.2 at the three shells of L = 2π): S⊥(k) of 10 runs
    stacked along seed within 3.5σ of it, the stated error the runs' scatter / √10, each run's
    time-block error that scatter, and S⊥/T_over_m the ratio of the two measured means."""
    amp, R = 0.8, 10
    spec = lambda k: 1 + amp / k ** 2  # noqa: E731
    runs = [hydro_lattice(3000, 0.2, 0.8, L=2 * np.pi, seed=20 + s, s_perp=spec) for s in range(R)]
    sw = xr.concat(runs, "seed", coords="minimal", compat="override").assign_coords(seed=np.arange(R))
    out = A.transverse_structure_factor(sw, kmax=3)
    k = out["k"].values
    np.testing.assert_allclose(k, np.sqrt([1.0, 2.0, 4.0]))
    want = spec(k)
    z = (out["S_perp"].values - want) / out["S_perp_err"].values
    assert np.all(np.abs(z) < 3.5), (out["S_perp"].values, out["S_perp_err"].values, want)
    assert out["S_perp"].attrs["dimensionality"] == "length^2/time^2" and "10 runs" in out["S_perp_err"].attrs["error"]
    per = A.transverse_structure_factor(sw, kmax=3, runs=None)   # every seed on its own: time blocks
    assert per["S_perp"].dims == ("seed", "k")
    scatter = per["S_perp"].values.std(0, ddof=1)
    np.testing.assert_allclose(out["S_perp_err"].values, scatter / np.sqrt(R), rtol=1e-9)
    ratio = np.median(per["S_perp_err"].values, 0) / scatter
    assert np.all((ratio > 0.5) & (ratio < 2.0)), f"time-block error / scatter over runs = {ratio}"
    # T/m over the frames: the lattice's <|v|^2>/2 = sum_q (s_perp(k_q) + 9) / N (transverse + sound)
    nvec, _, _ = shells(4)
    kq = np.sqrt((nvec ** 2).sum(1))
    np.testing.assert_allclose(float(out["T_over_m"]), (spec(kq) + 9).sum() / 64, rtol=0.05)
    np.testing.assert_allclose(out["S_rel"].values, (per["S_perp"] / per["T_over_m"]).mean("seed").values, rtol=1e-9)
    # the excess falls as 1/k^2: (S(k1) - 1) / (S(k3) - 1) = 4, here within its errors
    ex = out["S_perp"].values - 1
    assert abs(ex[0] / ex[2] - 4) < 4 * 4 * math.hypot(out["S_perp_err"][0] / ex[0], out["S_perp_err"][2] / ex[2])


def test_mixture_current_is_mass_weighted():
    """The momentum current over the mean mass: C⊥(k, 0) = Σ m_i² ⟨v⊥²⟩ / (m̄² N) = T/m̄ for a
    Maxwellian mixture (masses 1 and 4: T/2.5), not ⟨v⊥²⟩ = T⟨1/m⟩ (T/1.6); white velocities
    at random places do not correlate at lag > 0."""
    rng = np.random.default_rng(3)
    T_frames, N, L, temp = 8000, 40, 12.0, 2.0
    mass = np.where(np.arange(N) % 2 == 0, 1.0, 4.0)
    pos = rng.uniform(0, L, (T_frames, N, 2))
    v = rng.normal(size=(T_frames, N, 2)) * np.sqrt(temp / mass)[None, :, None]
    ds = testing.stationary(pos, v, image=np.zeros((T_frames, N, 2)), box=L, boundary="periodic",
                            mass=mass, dt=0.1)
    c = A.transverse_current_acf(ds, kmax=3)
    assert c.dims == ("k", "lag") and c.attrs["dimensionality"] == "length^2/time^2"
    np.testing.assert_allclose(c.isel(lag=0).values, temp / mass.mean(), rtol=0.04)  # 4 sigma
    assert np.all(np.abs(c.isel(lag=slice(1, 50)).values) < 0.05 * temp / mass.mean())
    # S⊥(k) = C⊥(k, 0) = T/m̄ against the frames' own T/m̄ (kinetic energy per particle / m̄)
    sk = A.transverse_structure_factor(ds, kmax=3)
    np.testing.assert_allclose(sk["S_perp"].values, c.isel(lag=0).values, rtol=1e-9)
    np.testing.assert_allclose(float(sk["T_over_m"]), temp / mass.mean(), rtol=0.01)
    assert np.all(np.abs(sk["S_rel"].values - 1) < 4 * sk["S_rel_err"].values)
    assert np.all(sk["S_rel_err"].values < 0.03) and "time blocks" in sk["S_rel_err"].attrs["error"]


def test_lazy_equals_eager_without_computing(tmp_path):
    ds = hydro_lattice(600, 0.05, 0.8, seed=4)
    path = tmp_path / "run.zarr"
    ds.chunk({"particle": 16, "time": 200}).assign_coords(species=ds["species"]).to_zarr(
        path, zarr_format=3, consolidated=False)
    lazy_ds = xr.open_zarr(path, consolidated=False)
    with dask.config.set(scheduler=_no_compute):
        c = A.transverse_current_acf(lazy_ds)
        out = A.viscosity(lazy_ds, n_blocks=4)
        sk = A.transverse_structure_factor(lazy_ds, n_blocks=4)
    assert c.chunks is not None and out["nu"].chunks is not None and sk["S_perp"].chunks is not None
    xr.testing.assert_allclose(sk.compute(scheduler="sync"), A.transverse_structure_factor(ds, n_blocks=4), rtol=1e-9)
    np.testing.assert_allclose(c.compute(scheduler="sync").values, A.transverse_current_acf(ds).values,
                               rtol=1e-10, atol=1e-12)
    eager = A.viscosity(ds, n_blocks=4)
    got = out.compute(scheduler="sync")
    for name in eager.data_vars:
        np.testing.assert_allclose(got[name].values, eager[name].values, rtol=1e-9, err_msg=name)


def test_box_sweep_labels_each_box_wavenumbers():
    """A sweep over the box side: |k| = 2π|n|/L differs per member (coordinate wavenumber)."""
    runs = [hydro_lattice(800, 0.05, 0.8, L=L, seed=5) for L in (8.0, 12.0)]
    sw = xr.concat(runs, "box", coords="minimal", compat="override").assign_coords(box=[8.0, 12.0])
    out = A.viscosity(sw)
    assert out["nu"].dims == ("box", "k") and "wavenumber" in out.coords
    for i, r in enumerate(runs):
        np.testing.assert_allclose(out["nu"].isel(box=i).values, A.viscosity(r)["nu"].values, rtol=1e-10)
        np.testing.assert_allclose(out["wavenumber"].isel(box=i).values, A.viscosity(r)["k"].values)


@pytest.mark.parametrize("boundary", ["reflecting", "channel"])
def test_walls_are_refused_in_one_line(boundary):
    ds = hydro_lattice(50, 0.05, 0.8, seed=6)
    ds.attrs["boundary"] = boundary
    for f in (A.viscosity, A.transverse_current_acf, A.transverse_structure_factor, lambda d: d.gran.viscosity()):
        with pytest.raises(ValueError, match=rf"periodic box.*'{boundary}'.*not transverse hydrodynamic modes") as e:
            f(ds)
        assert "\n" not in str(e.value)


def test_accessor_is_the_function():
    import granxr.accessor  # noqa: F401  (registers .gran)

    ds = hydro_lattice(400, 0.05, 0.8, seed=7)
    xr.testing.assert_identical(ds.gran.viscosity(n_blocks=4, kmax=2), A.viscosity(ds, n_blocks=4, kmax=2))
    xr.testing.assert_identical(ds.gran.transverse_current_acf(kmax=2), A.transverse_current_acf(ds, kmax=2))
    xr.testing.assert_identical(ds.gran.transverse_structure_factor(kmax=2, n_blocks=4),
                                A.transverse_structure_factor(ds, kmax=2, n_blocks=4))


# ---------------------------------------------------------------------- hard disks against Enskog
#: φ -> (box L, duration, sample_every). L puts the smallest k = 2π/L at kℓ <= 0.24 for
#: φ >= 0.2 (ℓ = 1/(2√2 nσχ), the Enskog mean free path) and kσ <= 0.31; the dilute gas
#: (ℓ = 2.35) at kℓ = 0.37, where finite k lowers ν by ~15 % (bgk_factor). Durations: ~1000 to
#: 1200 decay times 1/(νk²) of the smallest shell, ν to ~3-4 % (the integral's error over
#: T/τ decay times of its 2 wavevectors is ~1.2/√(T/τ)); frames every 1/4 to 1/6 of the decay
#: time of the third shell.
RUNS = {0.1: (40.0, 5500.0, 0.4), 0.2: (26.0, 4500.0, 0.25), 0.3: (20.0, 2800.0, 0.15),
        0.4: (20.0, 2400.0, 0.1)}
R_DISK, V2 = 0.5, 25.0
M_DISK = 4 / 3 * np.pi * R_DISK ** 3   # mass = "sphere", density 1
T_DISK = M_DISK * V2 / 2


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    cat = tmp_path_factory.mktemp("viscosity")
    out = {}
    for phi, (L, duration, every) in RUNS.items():
        s = Scene.from_toml(QUICKSTART).with_overrides(
            {"system.box": L, "system.packing_fraction": phi, "run.duration": duration,
             "run.sample_every": every, "run.equilibrate": 20.0, "seed": 11})
        ds = granxr.simulate(s, catalog=cat)
        out[phi] = (ds, A.viscosity(ds, n_blocks=16).compute())
    return out


def enskog(phi):
    """ν_E (Gass 1971), ℓ the Enskog mean free path."""
    chi = theory.chi_henderson(phi)
    ell = theory.mean_free_path(theory.number_density(phi, R_DISK), 2 * R_DISK, chi)
    return theory.enskog_kinematic_viscosity(phi, T_DISK, M_DISK, 2 * R_DISK), ell


def bgk_factor(k_ell):
    """ν(k)/ν = 1/(1 + (4/π)(kℓ)²), to O(k²), of the momentum-conserving BGK model (one
    relaxation time τ_c): its transverse current gives ∫c dt = R/(1 − R/τ_c) with
    R = ⟨τ_c/(1 + (k v_x τ_c)²)⟩, i.e. ν(k) = ν/(1 + 2k²ν²/v0²), v0² = T/m, ν = v0² τ_c; for
    dilute hard disks ν/v0 = √(2/π) ℓ. At φ >= 0.2 it is a <= 7 % correction (Enskog ℓ)."""
    return 1 / (1 + 4 / np.pi * k_ell ** 2)


def test_enskog_numbers():
    """The 2D Enskog shear viscosity at φ = 0.3, R = 0.5, sphere mass, ⟨v²⟩ = 25."""
    eta = theory.enskog_viscosity(0.3, T_DISK, M_DISK, 1.0)
    nu = theory.enskog_kinematic_viscosity(0.3, T_DISK, M_DISK, 1.0)
    assert eta == pytest.approx(0.903, abs=0.002) and nu == pytest.approx(4.517, abs=0.005)
    # dilute limit: η → η0 = √(mT/π)/(2σ) (the Boltzmann value)
    assert theory.enskog_viscosity(1e-9, T_DISK, M_DISK, 1.0) == pytest.approx(
        math.sqrt(M_DISK * T_DISK / math.pi) / 2, rel=1e-6)
    np.testing.assert_allclose(theory.enskog_viscosity(np.array([0.1, 0.4]), T_DISK, M_DISK, 1.0),
                               [0.5687, 1.3247], atol=2e-4)


@pytest.mark.slow
@pytest.mark.parametrize("phi", sorted(RUNS))
def test_measured_viscosity_is_enskog(runs, phi):
    """ν at the smallest k against Enskog: |ν/ν_pred − 1| < 7 % + 3σ, ν_pred = ν_E × (1 +
    (4/π)(kℓ)²)^-1 (the BGK finite-k factor: 0.85 at φ = 0.1, >= 0.93 at φ >= 0.2), and σ/ν
    < 6 % so the check means something. The 7 % covers Enskog itself at φ <= 0.4 (García-Rojo
    et al. 2006), the collisional-transfer k dependence at kσ ~ 0.3 and the model factor; a
    factor 2 in the normalisation, a wrong k or ν ∝ k (free streaming) fail by far."""
    ds, out = runs[phi]
    nu_E, ell = enskog(phi)
    k = float(out["k"][0])
    nu, err = float(out["nu"][0]), float(out["nu_err"][0])
    pred = nu_E * bgk_factor(k * ell)
    msg = (f"phi={phi}: nu(k={k:.3f}, k ell={k * ell:.2f}) = {nu:.3f} +- {err:.3f}; Enskog {nu_E:.3f}, "
           f"x BGK factor {pred:.3f} (ratio {nu / pred:.3f}); eta = {float(out['eta'][0]):.3f}; "
           f"C_cut {float(out['C_cut'][0]):.3f}")
    print(msg)
    assert err / nu < 0.06, msg
    assert abs(nu / pred - 1) < 0.07 + 3 * err / nu, msg
    # the normalisation: C⊥(k, 0) = T/m (equipartition; measured <v^2>/2 of the run). |j_k|^2
    # averaged over T/τ ~ 1000 decay times of 2 modes fluctuates by ~2.5 %: 10 % catches any
    # wrong factor (2, a mass, N) without flaking
    v2 = float((ds["velocity"] ** 2).sum("spatial").mean())
    np.testing.assert_allclose(out["C0"].values, v2 / 2, rtol=0.1, err_msg=msg)
    assert out["eta"].attrs["dimensionality"] == "mass/time"
    np.testing.assert_allclose(out["eta"].values, out["nu"].values * float(out["rho"]), rtol=1e-12)


@pytest.mark.slow
def test_viscosity_rises_toward_small_k(runs):
    """ν(k) approaches its hydrodynamic value from below as k → 0. Asserted on the three
    smallest shells (k, √2 k, 2k) of the dilute gas (kℓ = 0.37, 0.52, 0.74), where kinetic
    theory predicts the strongest k dependence:

    * a real trend: ν(k) − ν(2k) > 3σ (combined) -- fails if ν(k) were flat (no finite-k
      physics resolved) or rose with k (e.g. ν from a free-streaming or mis-scaled decay);
    * monotone within errors: ν(√2 k) < ν(k) + 2σ and ν(2k) < ν(√2 k) + 2σ;
    * the decay stays diffusive: Γ(2k)/Γ(k) = 4 ν(2k)/ν(k) > 2.5 (free streaming gives 2);
    * closer to Enskog at the smallest k, and every φ's ν(2k) below its ν(k) + 2σ.
    """
    lines = []
    for phi in sorted(RUNS):
        _, out = runs[phi]
        nu, err = out["nu"].values, out["nu_err"].values
        lines.append(f"phi={phi}: nu(k) = {np.round(nu, 3)} +- {np.round(err, 3)} "
                     f"at k = {np.round(out['k'].values, 3)}")
    msg = "; ".join(lines)
    print(msg)
    _, out = runs[0.1]
    nu, err = out["nu"].values, out["nu_err"].values
    nu_E, _ = enskog(0.1)
    assert nu[0] - nu[2] > 3 * math.hypot(err[0], err[2]), msg
    assert nu[1] < nu[0] + 2 * math.hypot(err[0], err[1]), msg
    assert nu[2] < nu[1] + 2 * math.hypot(err[1], err[2]), msg
    assert 4 * nu[2] / nu[0] > 2.5, msg
    assert abs(nu[0] - nu_E) < abs(nu[2] - nu_E), msg
    for phi in sorted(RUNS):
        _, o = runs[phi]
        n, e = o["nu"].values, o["nu_err"].values
        assert n[2] < n[0] + 2 * math.hypot(e[0], e[2]), msg


# ---------------------------------------------------------------------- currents kept by the engines
@pytest.mark.parametrize("simulator", ["event-driven", "time-step"])
def test_engines_keep_the_currents_of_their_frames(simulator, tmp_path):
    """correlators.wavevectors: the currents the engine sums at its correlator samples (the
    event-driven kernel; the time-step engine's pushed samples) are the frame sums to round-off,
    in both sign conventions of ±n; ν online is ν from the frames; the trajectory is the run's
    without them, and a run without them has no current variables."""
    s = Scene.from_toml(QUICKSTART).with_overrides(
        {"simulator": simulator, "system.box": 12.0, "run.equilibrate": 0.5, "run.duration": 2.0,
         "run.sample_every": 0.05, "seed": 5})
    plain = granxr.simulate(s, catalog=tmp_path)
    kept = granxr.simulate(s.with_overrides({"correlators.wavevectors": 3, "correlators.every": 0.05}),
                           catalog=tmp_path)
    granxr.validate(kept.load())
    for v in ("position", "velocity"):
        np.testing.assert_array_equal(kept[v].values, plain[v].values)
    assert "transverse_current" not in plain and kept.sizes["current_time"] == kept.sizes["time"]
    from granxr.analyses.viscosity import currents

    on, off = currents(kept, online=True), currents(kept, online=False)
    np.testing.assert_allclose(on.values, off.values, rtol=0, atol=1e-12 * float(np.abs(off).max()))
    von, voff = A.viscosity(kept, online=True), A.viscosity(kept, online=False)
    for name in ("nu", "nu_err", "C0"):
        np.testing.assert_allclose(von[name].values, voff[name].values, rtol=1e-9, err_msg=name)
    son, soff = A.transverse_structure_factor(kept, online=True), A.transverse_structure_factor(kept, online=False)
    for name in ("S_perp", "S_perp_err"):
        np.testing.assert_allclose(son[name].values, soff[name].values, rtol=1e-9, err_msg=name)
    # the kept currents' T/m is the run's mean over its frames, the frames' the same frames' mean
    np.testing.assert_allclose(float(son["T_over_m"]), float(soff["T_over_m"]), rtol=1e-9)


def test_without_frames_the_kept_currents_give_nu_and_equipartition(tmp_path):
    """A run without particle frames keeps only the currents (megabytes), and they still give
    ν(k) and S⊥(k) = ⟨|j⊥(k)|²⟩/N: in an elastic gas the transverse velocity field has no static
    correlations, so S⊥(k) = T/m at every k, within the error of the samples."""
    s = Scene.from_toml(QUICKSTART).with_overrides(
        {"system.box": 20.0, "run.equilibrate": 10.0, "run.duration": 400.0, "run.sample_every": 50.0,
         "run.record_particles": False, "correlators.wavevectors": 3, "correlators.every": 0.1, "seed": 2})
    ds = granxr.simulate(s, catalog=tmp_path)
    assert "velocity" not in ds and "transverse_current" in ds
    nu = A.viscosity(ds, kmax=2).compute()
    want, ell = enskog(0.3)
    k_ell = float(nu["k"][0]) * ell
    assert abs(float(nu["nu"][0]) / (want * bgk_factor(k_ell)) - 1) < 0.07 + 3 * float(nu["nu_err"][0] / nu["nu"][0])
    j = ds["transverse_current"].values
    T_over_m = ds.attrs["kinetic_energy_mean"] / ds.sizes["particle"] / float(ds["mass"].mean())
    s_perp = (np.abs(j) ** 2).mean(0) / ds.sizes["particle"]
    # samples decorrelate over 1/(ν k²) <= 2.3 time units: >= 170 independent ones per wavevector
    blocks = (np.abs(j[:j.shape[0] // 20 * 20]) ** 2).reshape(20, -1, j.shape[1]).mean(1) / ds.sizes["particle"]
    err = blocks.std(0, ddof=1) / np.sqrt(20)
    assert np.all(np.abs(s_perp / T_over_m - 1) < 4 * err / T_over_m), (s_perp / T_over_m, err / T_over_m)
    assert np.all(err / T_over_m < 0.12)  # a test that resolves 12 % per wavevector
    # the same from the function, per |k| shell, against the run's own T/m
    sk = A.transverse_structure_factor(ds, kmax=3, n_blocks=20).compute()
    np.testing.assert_allclose(float(sk["T_over_m"]), T_over_m, rtol=1e-12)
    assert np.all(np.abs(sk["S_rel"].values - 1) < 4 * sk["S_rel_err"].values), sk["S_rel"].values
    assert np.all(sk["S_rel_err"].values < 0.1)
    with pytest.raises(ValueError, match="neither|particle frames"):
        A.viscosity(ds, online=False)


def test_kept_currents_need_a_periodic_box():
    with pytest.raises(ValueError, match="correlators.wavevectors is for boundary.kind = 'periodic'"):
        Scene.from_toml(QUICKSTART).with_overrides({"boundary.kind": "channel", "correlators.wavevectors": 2})


def test_a_sweep_of_kept_currents_gives_each_runs_viscosity(tmp_path):
    """Stacked runs carry ``wavevector_n`` once per run; ν online of the sweep, each member on its
    own, is each run's ν."""
    s = Scene.from_toml(QUICKSTART).with_overrides(
        {"system.box": 12.0, "run.equilibrate": 0.5, "run.duration": 3.0, "run.sample_every": 0.5,
         "correlators.wavevectors": 2, "correlators.every": 0.05})
    for seed in (1, 2):
        granxr.simulate(s.with_overrides({"seed": seed}), catalog=tmp_path)
    cat = granxr.Catalog(tmp_path)
    sweep = cat.open_sweep(seed=[1, 2])
    assert sweep["wavevector_n"].dims[0] == "seed"
    both = A.viscosity(sweep, online=True, kmax=1, runs=None).compute()
    assert both["nu"].dims == ("seed", "k")
    pooled = A.viscosity(sweep, online=True, kmax=1).compute()  # averaged over the seeds
    assert pooled["nu"].dims == ("k",) and np.isfinite(pooled["nu_err"]).all()
    for seed in (1, 2):
        one = A.viscosity(cat.open(cat.search(seed=seed).index[0]), online=True, kmax=1).compute()
        np.testing.assert_allclose(both["nu"].sel(seed=seed).values, one["nu"].values, rtol=1e-12)
