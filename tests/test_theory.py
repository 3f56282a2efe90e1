"""The paper's formulas: limits, consistency with kinetic theory, and a Monte Carlo check of the
φ-average of binary collisions (eqs. v'sx, col, sol1, sol2)."""

from __future__ import annotations

import numpy as np
import pytest
from granxr import theory as th


def test_henderson_relations():
    phi = np.linspace(0.05, 0.6, 12)
    np.testing.assert_allclose(th.z_henderson(phi), 1 + 2 * phi * th.chi_henderson(phi), rtol=1e-14)
    np.testing.assert_allclose(th.chi_tracer(phi, 0.5, 0.5), th.chi_henderson(phi) + 0 * phi, rtol=0.02)


def test_paper_rate_equals_enskog_for_equal_disks():
    phi, R, m, v2 = 0.3, 0.5, 0.52, 25.0
    n = th.number_density(phi, R)
    chi = th.chi_henderson(phi)
    T = m * v2 / 2
    assert th.collision_rate_tracer(chi, R, R, n, v2, v2) == pytest.approx(th.enskog_rate(n, 2 * R, chi, T, m), rel=1e-14)


def _mc_mean_velocity(theta, v_s, v_b, m_s, m_b, rng, k=400_000):
    """Direct sampling: φ uniform, keep colliding configurations, apply the elastic rule."""
    phi = rng.random(k) * 2 * np.pi
    nx, ny = np.cos(theta), np.sin(theta)       # unit vector along r_s − r_b
    vs = np.array([v_s, 0.0])
    vb = v_b * np.stack([np.cos(phi), np.sin(phi)], -1)
    g = vs[None] - vb                           # relative velocity
    # n = (cosθ, sinθ) points from s to b here: approaching iff g·n = v_s cosθ − v_b cos(θ−φ) > 0 [eq. col]
    hit = (g[:, 0] * nx + g[:, 1] * ny) > 0
    vsx = vs[0] - 2 * m_b / (m_s + m_b) * (g[hit, 0] * nx + g[hit, 1] * ny) * nx
    return (vsx.mean() if hit.any() else np.nan), hit.mean()


@pytest.mark.parametrize("v_s,v_b,m_s,m_b", [(1.0, 2.0, 1.0, 0.3), (3.0, 1.0, 0.2, 1.0), (1.0, 1.0, 2.0, 1.0)])
def test_phi_average_matches_direct_sampling(v_s, v_b, m_s, m_b):
    rng = np.random.default_rng(0)
    for theta in (0.2, 0.9, 1.5, 2.0):
        want = th.mean_velocity_after(theta, v_s, v_b, m_s, m_b)
        got, frac = _mc_mean_velocity(theta, v_s, v_b, m_s, m_b, rng)
        if frac == 0:
            assert np.isnan(want)
            continue
        assert got == pytest.approx(float(want), abs=6e-3 * max(v_s, v_b))


def test_nu_tilde_limits():
    # light tracer (v_s >> v_b): nu -> -1 ; heavy tracer (v_s << v_b): nu -> 0
    assert th.nu_tilde(1000.0, 1.0, 1e-6, 1.0) == pytest.approx(-1.0, abs=2e-3)
    assert abs(th.nu_tilde(1e-3, 1.0, 1e6, 1.0)) < 1e-3
    # monotone in the mass ratio at equipartition
    vals = [th.nu_tilde(np.sqrt(1 / m), 1.0, m, 1.0) for m in (0.1, 1.0, 10.0, 100.0)]
    assert all(a < b for a, b in zip(vals, vals[1:]))


def test_gamma_paper_vs_enskog_orders():
    phi, Rb, Rs = 0.3, 0.5, 1.5
    mb, ms = 4 / 3 * np.pi * Rb**3, 4 / 3 * np.pi * Rs**3
    v2b = 25.0
    v2s = v2b * mb / ms
    n = th.number_density(phi, Rb)
    chi = th.chi_tracer(phi, Rs, Rb)
    gp = th.gamma_paper(chi, Rs, Rb, n, v2s, v2b, ms, mb)
    ge = th.gamma_enskog(chi, Rs, Rb, n, v2s, v2b, ms, mb)
    assert 0 < gp and 0 < ge and 0.1 < gp / ge < 2


def test_langevin_msd_limits():
    g, v20, v2inf = 0.7, 0.0, 3.0
    t = np.array([1e-4, 2e-4])
    # from rest the first contribution is ~ q t^3 ... ; from v0 the MSD is ballistic v0^2 t^2
    m = th.langevin_msd(t, g, 5.0, v2inf)
    np.testing.assert_allclose(m, 5.0 * t**2, rtol=2e-3)
    # long time slope 4D with D = v2inf/(2 gamma)
    T = np.array([200.0, 300.0])
    slope = np.diff(th.langevin_msd(T, g, v20, v2inf))[0] / 100.0
    assert slope == pytest.approx(4 * th.langevin_diffusion(g, v2inf), rel=1e-9)
    # consistent with v2(t): d²MSD/dt² = 2 <v(t)·v(0)>-type check at equilibrium start (v0² = v2inf):
    t = np.linspace(0, 5, 5001)
    msd = th.langevin_msd(t, g, v2inf, v2inf)
    vacf = np.gradient(np.gradient(msd, t), t) / 2
    np.testing.assert_allclose(vacf[10:-10], v2inf * np.exp(-g * t[10:-10]), rtol=1e-3)


def test_langevin_v2():
    t = np.linspace(0, 10, 11)
    v = th.langevin_v2(t, 0.3, 0.0, 4.0)
    assert v[0] == 0 and v[-1] == pytest.approx(4.0 * (1 - np.exp(-6.0)))


def test_haff_and_heated():
    T = th.haff_temperature([0.0, 1.0], 2.0, 0.9, 10.0)
    t0 = 4 / (0.19 * 10.0)
    assert T[0] == 2.0 and T[1] == pytest.approx(2.0 / (1 + 1 / t0) ** 2)
    assert th.sonine_a2(1.0) == 0 and th.sonine_a2(1.0, heated=True) == 0
    assert -0.05 < th.sonine_a2(0.9) < 0   # 1 − 2e² < 0 for e > 1/√2 (van Noije–Ernst)
    assert th.sonine_a2(0.5) > 0
    T1 = th.heated_temperature(1.0, 0.87, 1.0, 1.0, 1.5, 1.0)
    T8 = th.heated_temperature(8.0, 0.87, 1.0, 1.0, 1.5, 1.0)
    assert T8 / T1 == pytest.approx(8 ** (2 / 3), rel=1e-12)
    np.testing.assert_allclose(th.msd_between_collisions_heated(np.array([1.0, 2.0]), 1.0, 3.0), [3.0, 20.0])


def test_flux_weighted_nu_reaches_kinetic_theory_for_heavy_tracers():
    for ms in (30.0, 100.0):
        vs, vb = th.mean_speed(25.0 / ms), th.mean_speed(25.0)
        assert th.nu_tilde(float(vs), float(vb), ms, 1.0, weighting="flux") == pytest.approx(-2 / (ms + 1), rel=0.02)
    # uniform averaging (the paper as written) gives a smaller friction than the flux average
    vs, vb = th.mean_speed(25.0), th.mean_speed(25.0)
    assert th.nu_tilde(float(vs), float(vb), 1.0, 1.0) > th.nu_tilde(float(vs), float(vb), 1.0, 1.0, weighting="flux")
    with pytest.raises(ValueError, match="weighting"):
        th.nu_tilde(1.0, 1.0, 1.0, 1.0, weighting="nope")


# ---------------------------------------------------------------------- long-time tail, finite box
N_, D_, NU_ = 0.382, 2.0, 4.5   # the study's n (phi = 0.3, R = 0.5), a box D and the Enskog nu


def test_box_vacf_is_the_sum_over_the_box_shear_modes():
    """C_L(t) = (1/2N) sum_{n != 0} exp(-|n|^2 t / tau_L), summed directly, against the theta
    function (both branches, either side of t = tau_L)."""
    L = 12.0
    tau = th.box_time(L, D_, NU_)
    assert tau == pytest.approx(L**2 / (4 * np.pi**2 * (D_ + NU_)), rel=1e-14)
    m = np.arange(-60, 61)
    n2 = (m[:, None] ** 2 + m[None, :] ** 2).ravel()
    n2 = n2[n2 > 0]
    for t in (0.01 * tau, 0.3 * tau, 0.999 * tau, tau, 1.001 * tau, 4.0 * tau):
        direct = np.exp(-n2 * t / tau).sum() / (2 * N_ * L**2)
        assert th.vacf_tail_box(t, L, N_, D_, NU_) == pytest.approx(direct, rel=1e-10), t


def test_box_vacf_limits_are_the_tail_and_the_cut_off():
    """t << tau_L: A/t (1 - t/(pi tau_L)), A = 1/(8 pi n (D + nu)) (the k = 0 mode missing);
    t >> tau_L: the four smallest modes, 2 exp(-t/tau_L)/N."""
    L = 60.0
    tau, A = th.box_time(L, D_, NU_), th.vacf_tail_amplitude(N_, D_, NU_)
    assert A * 8 * np.pi * N_ * (D_ + NU_) == pytest.approx(1.0, rel=1e-14)
    t = np.array([1e-3, 0.05, 0.2]) * tau
    np.testing.assert_allclose(th.vacf_tail_box(t, L, N_, D_, NU_) * t / A, 1 - t / (np.pi * tau), rtol=1e-9)
    t = np.array([8.0, 12.0]) * tau
    np.testing.assert_allclose(th.vacf_tail_box(t, L, N_, D_, NU_), 2 * np.exp(-t / tau) / (N_ * L**2), rtol=1e-3)


@pytest.mark.parametrize("L1,L2", [(20.0, 60.0), (20.0, 240.0), (10.0, 12.0)])
def test_the_finite_size_slope_is_the_integral_of_the_box_tail(L1, L2):
    """D(L2) - D(L1) = (T/m) int_0^inf [C_L2 - C_L1] dt = s ln(L2/L1), s = T/(4 pi rho (D + nu)):
    the finite-size law and the tail are one result (exact for the Gaussian-regulated mode sum)."""
    from scipy import integrate

    def f(u):
        t = np.exp(u)
        return float(th.vacf_tail_box(t, L2, N_, D_, NU_) - th.vacf_tail_box(t, L1, N_, D_, NU_)) * t

    tau2 = float(th.box_time(L2, D_, NU_))
    val, _ = integrate.quad(f, np.log(1e-8), np.log(50 * tau2), limit=400)
    m = 4 / 3 * np.pi * 0.5**3
    T = m * 25.0 / 2
    want = th.finite_size_slope(T, m * N_, D_, NU_) * np.log(L2 / L1)
    assert (T / m) * val == pytest.approx(want, rel=1e-6)


def test_finite_size_slope_at_the_study_state():
    """phi = 0.3, R = 0.5, sphere mass, <v^2> = 25: T/(4 pi rho (D + nu)) ~ 0.40 with the 2D
    Enskog nu (4.52) and D = 2 (the periodic boxes' D); ~ 0.29 per ln 2 (L = 60 -> 120)."""
    m = 4 / 3 * np.pi * 0.5**3
    T, n = m * 25.0 / 2, th.number_density(0.3, 0.5)
    nu = th.enskog_kinematic_viscosity(0.3, T, m, 1.0)
    s = th.finite_size_slope(T, m * n, 2.0, nu)
    assert s == pytest.approx(0.3996, abs=5e-4) and s * np.log(2) == pytest.approx(0.277, abs=2e-3)
    assert th.vacf_tail_amplitude(n, 2.0, nu) == pytest.approx(0.01598, abs=1e-5)


def test_heated_transverse_excess_is_the_kick_over_the_viscous_drain():
    """eta0^2/(2 nu k^2): 50/(2 x 6 x 0.01) at k = 0.1; x 1/4 at twice k, x 2 at half nu."""
    assert th.heated_transverse_excess(50.0, 6.0, 0.1) == pytest.approx(50 / 0.12, rel=1e-14)
    k = np.array([0.1, 0.2])
    e = th.heated_transverse_excess(50.0, 6.0, k)
    assert e[0] / e[1] == pytest.approx(4.0) and th.heated_transverse_excess(50.0, 3.0, 0.1) == pytest.approx(2 * e[0])
