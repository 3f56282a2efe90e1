"""Theory: the paper's formulas and the kinetic-theory references they are compared with.

It lives below both the simulators (which size their soft contacts from the heated steady state)
and the analyses (which compare with it); ``granxr.analyses.theory`` names the same module.

Pure functions on floats or numpy arrays (broadcasting); 2D, k_B = 1, T per translational degree
of freedom (⟨v²⟩ = 2T/m). n is the bath number density φ/(πR_b²) (the paper's d), σ a contact
distance. References: Henrique, Batrouni & Bideau (the paper; equation labels in brackets),
Henderson, Mol. Phys. 30, 971 (1975) (hard-disk χ, Z); Chapman & Cowling, *The Mathematical
Theory of Non-uniform Gases* (Enskog rate and D); Jenkins & Mancini, J. Appl. Mech. 54, 27 (1987)
(2D mixture contact value); Haff, J. Fluid Mech. 134, 401 (1983) (cooling); van Noije & Ernst,
Granular Matter 1, 57 (1998) (Sonine a2, heated steady state).

Equilibrium hard disks
    :func:`chi_henderson` χ(φ) = (1 − 7φ/16)/(1 − φ)²; :func:`z_henderson` Z = (1 + φ²/8)/(1 − φ)²;
    :func:`chi_tracer` χ_sb = 1/(1−φ) + (9/8)·φ/(1−φ)²·R_s/(R_s+R_b);
    :func:`enskog_rate` ω_E = 2nσχ√(πT/m); :func:`enskog_diffusion` D_E = √(T/(πm))/(2nσχ);
    :func:`mean_free_path` ℓ = 1/(2√2 nσχ);
    :func:`enskog_viscosity` η = η0 [1/χ + 2φ + (1 + 8/π) φ² χ], η0 = √(mT/π)/(2σ) (Gass,
    J. Chem. Phys. 54, 1898 (1971); 2D shear viscosity, mass/time);
    :func:`enskog_kinematic_viscosity` ν = η/ρ, ρ = m n (length²/time). Measured hard-disk η
    exceeds Enskog's beyond φ ≈ 0.4 (García-Rojo, Luding & Brey, PRE 74, 061305 (2006)).
Hydrodynamic long-time tail and the finite box (Alder & Wainwright, Phys. Rev. A 1, 18 (1970);
Ernst, Hauge & van Leeuwen, Phys. Rev. Lett. 25, 1254 (1970))
    :func:`vacf_tail_amplitude` A = 1/(8π n (D + ν)): the normalised C(t) ≈ A/t for
    τ_c ≪ t ≪ τ_L (per component ⟨v_x(t)v_x(0)⟩ ≈ T/(8πρ(D + ν)t), ρ = m n);
    :func:`box_time` τ_L = L²/(4π²(D + ν)), the decay time of the box's smallest shear mode;
    :func:`vacf_tail_box` C_L(t) = (1/2N) Σ_{n≠0} exp(−|n|² t/τ_L): the same tail as the sum
    over the box's transverse modes (N = nL² disks; A/t for t ≪ τ_L, cut off beyond τ_L);
    :func:`finite_size_slope` s = T/(4πρ(D + ν)) = dD(L)/d ln L, the time integral of that sum.
Heated gases' transverse velocity field (van Noije, Ernst, Trizac & Pagonabarraga, PRE 59, 4326
(1999))
    :func:`heated_transverse_excess` S_⊥(k) − T/m = η0²/(2νk²) under white-noise kicks of
    variance η0² per unit time per component (an elastic gas: S_⊥ = T/m at every k).
Tracer relaxation (paper sec. III)
    :func:`collision_rate_tracer` ω_c = χ√π(R_s+R_b) n √(v_s² + v_b²)   [eq. wc];
    :func:`nu_theta` ν(θ) from ⟨v'_s(θ)·x⟩_φ   [eqs. v'sx, col, sol1, sol2];
    :func:`nu_tilde` ν̃ = mean of ν(θ) over the angles θ where a collision can happen
    (uniformly, as written, or flux-weighted as in kinetic theory);
    :func:`nu_per_collision` ⟨Δv_s·v_s⟩/⟨v_s²⟩ over the collisions of a Maxwellian tracer in a
    Maxwellian bath (molecular chaos): −4α/(2 + α), α = m_b/(m_s + m_b);
    :func:`gamma_paper` γ = −ν̃ ω_c   [eq. gamma]; :func:`gamma_enskog` γ_E = (2μ/m_s) ω_c;
    :func:`langevin_v2` v²(t)   [eq. lang4]; :func:`langevin_msd` ⟨(r(t) − r(0))²⟩   [eq. lang5];
    D = v²(∞)/(2γ)   (:func:`langevin_diffusion`).
Inelastic and heated gases (paper sec. IV)
    :func:`haff_temperature` T(t) = T0/(1 + t/t0)², t0 = 4/((1 − e_n²) ω_E(T0));
    :func:`sonine_a2` (cooling or heated, linearised van Noije–Ernst);
    :func:`heated_temperature` T_st ∝ (η0²)^(2/3);
    :func:`msd_between_collisions_heated` v²(0)t² + (2η0²/3)t³   [eq. r2-ine].
"""

from __future__ import annotations

import numpy as np
from scipy import integrate


# ---------------------------------------------------------------------- equilibrium hard disks
def chi_henderson(phi):
    """Henderson's contact value of the pair correlation of hard disks."""
    phi = np.asarray(phi, float)
    return (1 - 7 * phi / 16) / (1 - phi) ** 2


def z_henderson(phi):
    """Compressibility factor Z = p/(nT) = 1 + 2φχ = (1 + φ²/8)/(1 − φ)²."""
    phi = np.asarray(phi, float)
    return (1 + phi**2 / 8) / (1 - phi) ** 2


def chi_tracer(phi, r_s, r_b):
    """Tracer–bath contact value (tracer limit of the 2D mixture formula); Henderson at R_s = R_b."""
    phi = np.asarray(phi, float)
    return 1 / (1 - phi) + 9 / 8 * phi / (1 - phi) ** 2 * r_s / (r_s + r_b)


def number_density(phi, r_b):
    """Bath number density n = φ/(πR_b²) (the paper's d)."""
    return np.asarray(phi, float) / (np.pi * np.asarray(r_b, float) ** 2)


def enskog_rate(n, sigma, chi, T, m):
    """Collisions per particle per unit time ω_E = 2nσχ√(πT/m) (equal disks, diameter σ)."""
    return 2 * n * sigma * chi * np.sqrt(np.pi * T / m)


def enskog_diffusion(n, sigma, chi, T, m):
    """Enskog self-diffusion D_E = √(T/(πm)) / (2nσχ)."""
    return np.sqrt(T / (np.pi * m)) / (2 * n * sigma * chi)


def mean_free_path(n, sigma, chi):
    """Enskog mean free path of equal disks ℓ = 1/(2√2 nσχ) (mean speed / ω_E), in length units."""
    return 1 / (2 * np.sqrt(2) * np.asarray(n, float) * sigma * chi)


def boltzmann_viscosity(T, m, sigma):
    """Dilute-gas (first Sonine) shear viscosity of hard disks η0 = √(mT/π)/(2σ) (mass/time)."""
    return np.sqrt(np.asarray(m, float) * np.asarray(T, float) / np.pi) / (2 * np.asarray(sigma, float))


def enskog_viscosity(phi, T, m, sigma, chi=None):
    """2D Enskog shear viscosity of equal hard disks (Gass 1971), η = η0 [1/χ + 2φ + (1 + 8/π) φ²χ]
    with η0 = :func:`boltzmann_viscosity`, χ Henderson's contact value (:func:`chi_henderson`)
    unless given. Floats or arrays (broadcasting): packing fraction φ, temperature T (per
    degree of freedom, m⟨v²⟩/2), mass m, diameter σ; returns η in mass/time (2D: stress × time,
    stress = force/length)."""
    phi = np.asarray(phi, float)
    chi = chi_henderson(phi) if chi is None else np.asarray(chi, float)
    return boltzmann_viscosity(T, m, sigma) * (1 / chi + 2 * phi + (1 + 8 / np.pi) * phi**2 * chi)


def enskog_kinematic_viscosity(phi, T, m, sigma, chi=None):
    """Kinematic viscosity ν = η/ρ of :func:`enskog_viscosity`, ρ = m n with n = φ/(π(σ/2)²) the
    number density of disks of diameter σ (length²/time); same arguments, broadcasting."""
    rho = np.asarray(m, float) * number_density(phi, np.asarray(sigma, float) / 2)
    return enskog_viscosity(phi, T, m, sigma, chi) / rho


# ---------------------------------------------------------------------- long-time tail, finite box
def vacf_tail_amplitude(n, D, nu):
    """Amplitude A of the 2D hydrodynamic tail of the normalised VACF, C(t) = ⟨v(t)·v(0)⟩/⟨v²⟩
    ≈ A/t for τ_c ≪ t ≪ τ_L: A = 1/(8π n (D + ν)) (units: time), number density n
    (1/length²), self-diffusion D and kinematic shear viscosity ν (length²/time); broadcasting.
    Mode coupling: the tagged disk's velocity follows the transverse (shear) modes of the
    fluid, each of weight (T/m)/(2N) per component, decaying as exp(−(D + ν)k²t)."""
    return 1 / (8 * np.pi * np.asarray(n, float) * (np.asarray(D, float) + np.asarray(nu, float)))


def box_time(L, D, nu):
    """τ_L = L²/(4π²(D + ν)) (time): the decay time, in the tagged disk's frame, of the
    smallest shear modes |k| = 2π/L of a periodic box of side L (broadcasting)."""
    return np.asarray(L, float) ** 2 / (4 * np.pi**2 * (np.asarray(D, float) + np.asarray(nu, float)))


def _theta(a):
    """Σ_{m ∈ Z} exp(−a m²) for a > 0 (array): direct sum for a >= 1, Poisson's dual below."""
    a = np.asarray(a, float)
    m = np.arange(1, 12)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        big = 1 + 2 * np.exp(-np.multiply.outer(np.maximum(a, 1.0), m**2)).sum(-1)
        aa = np.minimum(np.where(a > 0, a, 1.0), 1.0)
        small = np.sqrt(np.pi / aa) * (1 + 2 * np.exp(-np.multiply.outer(np.pi**2 / aa, m**2)).sum(-1))
    return np.where(a >= 1, big, small)


def vacf_tail_box(t, L, n, D, nu):
    """Hydrodynamic part of the normalised VACF in a periodic box of side L (the sum over its
    transverse modes k = 2πn/L, n ≠ 0): C_L(t) = (1/2N) Σ_{n≠0} exp(−|n|² t/τ_L), N = nL²,
    τ_L = :func:`box_time`. For t ≪ τ_L it is A/t (:func:`vacf_tail_amplitude`) times
    (1 − t/(πτ_L)) (the k = 0 mode is missing: the total momentum is fixed); for t ≫ τ_L,
    2 exp(−t/τ_L)/N. t (time, array), L, n, D, ν floats; returns an array like t (t > 0)."""
    t = np.asarray(t, float)
    a = t / box_time(L, D, nu)
    N = np.asarray(n, float) * np.asarray(L, float) ** 2
    return (_theta(a) ** 2 - 1) / (2 * N)


def finite_size_slope(T, rho, D, nu):
    """dD/d ln L = T/(4πρ(D + ν)) (length²/time): the 2D finite-size law D(L) − D(L0) ≈
    s ln(L/L0) of a periodic box, from integrating :func:`vacf_tail_box` over t (the box's
    modes between 2π/L and 2π/L0, each contributing (T/m)/(2N(D + ν)k²)). T per degree of
    freedom (m⟨v²⟩/2), mass density ρ = m n (mass/length²), D and ν in length²/time;
    broadcasting. At φ = 0.3, R = 0.5 (sphere mass), ⟨v²⟩ = 25: s ≈ 0.40 (ν ≈ 4.5, D ≈ 2)."""
    T, rho = np.asarray(T, float), np.asarray(rho, float)
    return T / (4 * np.pi * rho * (np.asarray(D, float) + np.asarray(nu, float)))


def heated_transverse_excess(eta0_sq, nu, k):
    """S_⊥(k) − T/m = η0²/(2νk²) (length²/time²) of a gas heated by white-noise kicks (variance
    η0² per unit time per velocity component; van Noije, Ernst, Trizac & Pagonabarraga 1999):
    the kicks feed every transverse mode k ≠ 0 at η0² per particle, viscosity drains it at
    2νk²; S_⊥(k) = ⟨|Σ_i v_i⊥ e^{ik·r_i}|²⟩/N. η0² (length²/time³), ν (length²/time), k
    (1/length); broadcasting. An elastic, unheated gas has no excess."""
    return np.asarray(eta0_sq, float) / (2 * np.asarray(nu, float) * np.asarray(k, float) ** 2)


# ---------------------------------------------------------------------- tracer relaxation
def collision_rate_tracer(chi, r_s, r_b, n, v2_s, v2_b):
    """Paper eq. (wc): ω_c = χ√π(R_s + R_b) n √(v_s² + v_b²), mean square velocities v²."""
    return chi * np.sqrt(np.pi) * (r_s + r_b) * n * np.sqrt(v2_s + v2_b)


def mean_speed(v2):
    """Mean speed of a 2D Maxwellian with mean square velocity v²: √(π v²/4)."""
    return np.sqrt(np.pi * np.asarray(v2, float) / 4)


def mean_velocity_after(theta, v_s, v_b, m_s, m_b):
    """Paper eqs. (sol1)/(sol2): ⟨v'_s(θ)·x⟩_φ for a tracer moving at v_s along x hit by bath
    disks of speed v_b in uniformly distributed directions φ, collision angle θ ∈ [0, π].

    Returns NaN where no collision is possible (v_s > v_b and θ > π − θ_c).
    """
    theta = np.asarray(theta, float)
    M = m_s + m_b
    base = (m_s - m_b) / M * v_s * np.cos(theta) ** 2 + v_s * np.sin(theta) ** 2
    c = v_s * np.cos(theta) / v_b          # collision iff cos(θ − φ) < c
    inner = np.abs(c) <= 1
    theta_p = np.arccos(np.clip(c, -1, 1))
    with np.errstate(divide="ignore", invalid="ignore"):
        extra = -2 * m_b * v_b * np.cos(theta) * np.sin(theta_p) / ((np.pi - theta_p) * M)
    out = np.where(inner, base + extra, base)   # c > 1: every φ collides, ⟨cos(θ−φ)⟩ = 0
    return np.where(c < -1, np.nan, out)        # c < −1: no φ collides


def nu_theta(theta, v_s, v_b, m_s, m_b):
    """ν(θ) = (⟨v'_s(θ)·x⟩_φ − v_s)/v_s, the mean relative loss of velocity (paper Fig. nu-theta)."""
    return (mean_velocity_after(theta, v_s, v_b, m_s, m_b) - v_s) / v_s


def nu_tilde(v_s, v_b, m_s, m_b, weighting="uniform"):
    """ν̃: the mean of ν over collisions.

    ``weighting="uniform"`` (the paper as written): ν(θ) of eqs. (sol1)/(sol2) averaged uniformly
    over the angles θ ∈ [0, π] where a collision can happen. ``"flux"``: every (θ, φ) weighted by
    the approach speed (v_s − v_b)·n, i.e. the kinetic-theory collision measure; for a heavy tracer
    it tends to −2m_b/(m_s + m_b), the first-Sonine (Enskog) value. Limits of both: ν̃ → −1 for
    m_s → 0 (uniform) and ν̃ → 0 for m_s → ∞.
    """
    if weighting == "flux":
        return _nu_flux(v_s, v_b, m_s, m_b)
    if weighting != "uniform":
        raise ValueError(f"weighting must be 'uniform' or 'flux', got {weighting!r}")
    if v_s > v_b:
        hi = np.pi - np.arccos(v_b / v_s)
    else:
        hi = np.pi
    f = lambda t: float(nu_theta(t, v_s, v_b, m_s, m_b))  # noqa: E731
    pts = [np.arccos(min(1.0, v_b / v_s))] if v_s > v_b else None
    val, _ = integrate.quad(f, 0.0, hi, points=pts, limit=200)
    return val / hi


def nu_per_collision(m_s, m_b):
    """The tracer's mean relative velocity change per collision, ⟨Δv_s·v_s⟩ / ⟨v_s²⟩ with both
    averages over its collisions, for Maxwellian tracer and bath at one temperature and molecular
    chaos (Boltzmann/Enskog; the contact value χ cancels): −4α/(2 + α), α = m_b/(m_s + m_b).

    Derivation (2D, elastic smooth disks): Δv_s = −2α g_n n̂ with g_n = (v_s − v_b)·n̂ < 0 on
    approach; collisions are weighted by |g_n|, and with a = v_s·n̂ = α g_n + ε (ε independent of
    g_n) the collision averages are ⟨g_n a⟩ = 2T/m_s and ⟨v_s²⟩ = (2 + α) T/m_s. Equal disks:
    −0.8; R_s = R_b/2 with sphere masses (m_s = m_b/8): −16/13 = −1.231. Floats or arrays."""
    alpha = np.asarray(m_b, float) / (np.asarray(m_s, float) + np.asarray(m_b, float))
    return -4 * alpha / (2 + alpha)


def _nu_flux(v_s, v_b, m_s, m_b, k=1024):
    """Flux-weighted double average over θ, φ ∈ [0, 2π) (midpoint rule, spectrally accurate)."""
    ang = (np.arange(k) + 0.5) * 2 * np.pi / k
    T, P = np.meshgrid(ang, ang, indexing="ij")
    gn = v_s * np.cos(T) - v_b * np.cos(T - P)
    M = m_s + m_b
    vsx = (m_s - m_b) / M * v_s * np.cos(T) ** 2 + 2 * m_b / M * v_b * np.cos(T) * np.cos(T - P) \
        + v_s * np.sin(T) ** 2
    w = np.where(gn > 0, gn, 0.0)
    return float(((vsx - v_s) / v_s * w).sum() / w.sum())


def gamma_paper(chi, r_s, r_b, n, v2_s, v2_b, m_s, m_b, speed="mean", weighting="uniform"):
    """Paper eq. (gamma): γ = −ν̃ ω_c, with v_s, v_b the Maxwellian mean speeds (``speed="mean"``)
    or root mean square speeds (``"rms"``) inside ν̃ (see :func:`nu_tilde` for ``weighting``), and
    ω_c from eq. (wc)."""
    vs, vb = (mean_speed(v2_s), mean_speed(v2_b)) if speed == "mean" else (np.sqrt(v2_s), np.sqrt(v2_b))
    nu = nu_tilde(float(vs), float(vb), m_s, m_b, weighting=weighting)
    return -nu * collision_rate_tracer(chi, r_s, r_b, n, v2_s, v2_b)


def gamma_enskog(chi, r_s, r_b, n, v2_s, v2_b, m_s, m_b):
    """Kinetic-theory (first Sonine) friction γ_E = (2μ/m_s) ω_c, μ = m_s m_b/(m_s + m_b)."""
    return 2 * m_b / (m_s + m_b) * collision_rate_tracer(chi, r_s, r_b, n, v2_s, v2_b)


def langevin_v2(t, gamma, v2_0, v2_inf):
    """Paper eq. (lang4): v²(t) = v²(∞) + (v²(0) − v²(∞)) e^{−2γt} (numpy or xarray inputs)."""
    return v2_inf + (v2_0 - v2_inf) * np.exp(-2 * gamma * t)


def v2_from_vacf(c, v2_inf, v2_0=0.0):
    """⟨|v(t)|²⟩ of a tracer released with |v(0)|² = v2_0 when its velocity is a stationary
    Gaussian process with normalised VACF C(t): v²(t) = v²(∞) + (v²(0) − v²(∞)) C(t)².
    Eq. (lang4) is the case C = e^{−γt}; a VACF with a slow (hydrodynamic) tail gives the slow
    final approach to v²(∞) that one exponential cannot follow."""
    return v2_inf + (v2_0 - v2_inf) * c**2


def langevin_msd(t, gamma, v2_0, v2_inf):
    """Paper eq. (lang5) with q = γ v²(∞):
    ⟨(r(t) − r(0))²⟩ = (v0² − q/γ)(1 − e^{−γt})²/γ² + 2qt/γ² − 2q(1 − e^{−γt})/γ³
    (numpy or xarray inputs). Short times: v0² t²; long times: 4Dt, D = v²(∞)/(2γ)."""
    q = gamma * v2_inf
    e = -np.expm1(-gamma * t)
    return (v2_0 - q / gamma) * e**2 / gamma**2 + 2 * q * t / gamma**2 - 2 * q * e / gamma**3


def langevin_diffusion(gamma, v2_inf):
    """D = v²(∞)/(2γ) (large-time limit of eq. lang5 against eq. D)."""
    return v2_inf / (2 * gamma)


def equipartition_v2(v2_b, m_b, m_s, m_total=None):
    """Tracer ⟨v_s²⟩ from m_s⟨v_s²⟩ = m_b⟨v_b²⟩; with ``m_total`` the periodic-box correction for
    zero total momentum, ×(1 − m_s/M)."""
    v2 = v2_b * m_b / m_s
    return v2 if m_total is None else v2 * (1 - m_s / m_total)


# ---------------------------------------------------------------------- inelastic, heated
def haff_t0(e_n, omega0):
    """Haff time t0 = 4/((1 − e_n²) ω_E(T0)) in 2D."""
    return 4.0 / ((1 - e_n**2) * omega0)


def haff_temperature(t, T0, e_n, omega0):
    """Homogeneous cooling T(t) = T0/(1 + t/t0)² (before clustering)."""
    return T0 / (1 + np.asarray(t, float) / haff_t0(e_n, omega0)) ** 2


def sonine_a2(e_n, heated=False):
    """Linearised 2D Sonine coefficient a2 (van Noije & Ernst 1998), cooling or white-noise heated."""
    a = e_n
    num = 16 * (1 - a) * (1 - 2 * a**2)
    den = (185 - 153 * a if heated else 57 - 25 * a) + 30 * a**2 * (1 - a)
    return num / den


def heated_temperature(eta0_sq, e_n, n, sigma, chi, m, a2=None):
    """Steady temperature of a white-noise heated gas (van Noije & Ernst 1998):
    T_st = [m ξ0² / ((1 − e_n²) nσχ √(π/m) (1 + 3a2/16))]^(2/3), ξ0² = η0²."""
    if a2 is None:
        a2 = sonine_a2(e_n, heated=True)
    return (m * eta0_sq / ((1 - e_n**2) * n * sigma * chi * np.sqrt(np.pi / m) * (1 + 3 * a2 / 16))) ** (2 / 3)


def msd_between_collisions_heated(t, v2_0, eta0_sq):
    """Paper eq. (r2-ine): free flight under random acceleration, ⟨(r(t) − r(0))²⟩ = v²(0)t² + (2η0²/3)t³,
    with ⟨ξ_a(t)ξ_b(t')⟩ = η0² δ_ab δ(t − t') (numpy or xarray inputs)."""
    return v2_0 * t**2 + 2 * eta0_sq / 3 * t**3
