"""Physics tests of the time-step (soft-disk spring-dashpot) engine
(granxr.simulators.time_step.engine).

Physical / contract assertions only (no timing).  Reference values are computed here, independently
of the engine, from the laws in the literature (linear spring-dashpot: Schäfer, Dippel & Wolf, J. Phys. I 6, 5
(1996)); the two-body contact law is checked against a
fine RK4 integration of the clamped spring-dashpot ODE.
"""
import math

import numpy as np
import pytest
from granxr.simulators.time_step.engine import Engine, clamped_collision, contact_law

from granxr.testing import cross, enskog_rate, haff_cooling, lattice_config, make_engine

R = 0.5
TAU = 0.002


# ----------------------------------------------------------------------------- helpers
def make(pos, vel, L, boundary="periodic", radius=R, mass=1.0, **kw):
    return make_engine(Engine, pos, vel, L, boundary=boundary, radius=radius, mass=mass, **kw)


def separation(r, v, sig):
    """Last instant s <= 0 (relative to now) at which two disks flying apart with relative position r
    and velocity v were at contact distance sig, and the unit normal then."""
    a = v @ v
    b = r @ v
    c = r @ r - sig * sig
    s = (-b + math.sqrt(b * b - a * c)) / a  # later root of a s^2 + 2 b s + c = 0 (both < 0)
    rc = r + v * s
    return s, rc / np.linalg.norm(rc)


def two_body(en=1.0, beta=None, mu=0.0, spin=(0.0, 0.0), b=0.0, Rj=R, mj=1.0, gap=0.3, spc=50):
    """Disk 0 hit by disk 1 with impact parameter b*sigma; contact at t = 1 + gap (gap shifts the
    phase of the touch relative to the step grid).  Returns the engine well after the collision and
    the pre-collision contact configuration."""
    L = 20.0
    Ri, mi = R, 1.0
    sig = Ri + Rj
    ri_c = np.array([10.0, 10.0])
    rj_c = ri_c + np.array([math.sqrt(sig ** 2 - (b * sig) ** 2), b * sig])
    vi = np.array([0.1, -0.05])
    vj = np.array([-1.0, 0.2])
    tcoll = 1.0 + gap
    pos = np.array([ri_c - vi * tcoll, rj_c - vj * tcoll])
    kw = dict(normal_restitution=en, steps_per_contact=spc, contact_time=TAU)
    Ii, Ij = 0.5 * mi * Ri ** 2, 0.4 * mj * Rj ** 2
    if beta is not None:
        kw.update(tangential_restitution=beta, friction=mu, inertia=np.array([Ii, Ij]),
                  spin=np.array(spin, float))
    e = Engine(position=pos, velocity=np.array([vi, vj]), radius=np.array([Ri, Rj]),
               mass=np.array([mi, mj]), box=L, boundary="periodic", **kw)
    e.run_until(tcoll + 0.2)
    pre = dict(r=np.array([ri_c, rj_c]), v=np.array([vi, vj]),
               w=np.array(spin, float), m=np.array([mi, mj]), I=np.array([Ii, Ij]),
               R=np.array([Ri, Rj]), t=tcoll, pos0=pos, sig=sig)
    return e, pre


def outcome(e, pre):
    """Normal / tangential restitution measured with the normals at touch and at separation, the
    overlap duration, and the conserved quantities before / after."""
    st = e.state()
    r, v = st["position"], st["velocity"]
    w = st.get("spin", np.zeros(2))
    sig = pre["sig"]
    n_in = (pre["r"][0] - pre["r"][1]) / sig
    s, n_out = separation(r[0] - r[1], v[0] - v[1], sig)
    t_sep = e.time + s
    Rr = pre["R"]

    def g(vv, ww, n):
        zxn = np.array([-n[1], n[0]])
        return vv[0] - vv[1] - (Rr[0] * ww[0] + Rr[1] * ww[1]) * zxn

    g0 = g(pre["v"], pre["w"], n_in)
    g1 = g(v, w, n_out)
    gt0 = g0 - (g0 @ n_in) * n_in
    gt1 = g1 - (g1 @ n_out) * n_out
    t_in = np.array([-n_in[1], n_in[0]])
    t_out = np.array([-n_out[1], n_out[0]])
    m, I = pre["m"], pre["I"]
    out = dict(en=-(g1 @ n_out) / (g0 @ n_in), duration=t_sep - pre["t"], v=v, w=w, r=r,
               beta=-(gt1 @ t_out) / (gt0 @ t_in) if abs(gt0 @ t_in) > 0 else np.nan,
               P0=(m[:, None] * pre["v"]).sum(0), P1=(m[:, None] * v).sum(0),
               L0=float(np.sum(m * cross(pre["pos0"], pre["v"])) + np.sum(I * pre["w"])),
               L1=float(np.sum(m * cross(r, v)) + np.sum(I * w)))
    return out


# ----------------------------------------------------------------------------- contact law
def rk4_clamped(W2, G, tau, nsteps=200000):
    """Independent fine RK4 integration of x'' = -max(0, W2 x + G x') from x=0, x'=1 until x < 0."""
    h = 3 * tau / nsteps
    x, u, t = 0.0, 1.0, 0.0

    def acc(x, u):
        return -max(0.0, W2 * x + G * u) if x > 0 else 0.0

    while True:
        k1x, k1u = u, acc(x, u)
        k2x, k2u = u + 0.5 * h * k1u, acc(x + 0.5 * h * k1x, u + 0.5 * h * k1u)
        k3x, k3u = u + 0.5 * h * k2u, acc(x + 0.5 * h * k2x, u + 0.5 * h * k2u)
        k4x, k4u = u + h * k3u, acc(x + h * k3x, u + h * k3u)
        xn = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        un = u + h / 6 * (k1u + 2 * k2u + 2 * k3u + k4u)
        if t > 0 and xn < 0:
            return -un, t + h * x / (x - xn)
        x, u, t = xn, un, t + h


@pytest.mark.parametrize("en", [0.9, 0.5, 0.2])
def test_contact_law_clamped(en):
    # the textbook inverse gives a clamped restitution above the target (0.9 -> 0.902, 0.5 -> 0.550)
    lam = -math.log(en)
    z_std = lam / math.sqrt(math.pi ** 2 + lam ** 2)
    e_std = clamped_collision(z_std)[0]
    assert e_std > en + 1e-3
    if en in (0.9, 0.5):
        assert e_std == pytest.approx({0.9: 0.902, 0.5: 0.550}[en], abs=1e-3)
    W2, G, OT2, zeta = contact_law(en, None, TAU)
    e_rk, dur = rk4_clamped(W2, G, TAU, nsteps=20000)
    assert e_rk == pytest.approx(en, abs=1e-4)
    assert dur == pytest.approx(TAU, rel=1e-4)
    with pytest.raises(ValueError):
        contact_law(0.1, None, TAU)


# ----------------------------------------------------------------------------- two-body laws
@pytest.mark.parametrize("en,tol", [(1.0, 1e-4), (0.9, 1e-3), (0.5, 1e-3), (0.2, 3e-3)])
def test_two_body_head_on(en, tol):
    for gap in (0.3, 0.30001, 0.300027, 0.300033):  # different phases of the touch in a step
        e, pre = two_body(en=en, b=0.0, gap=gap)
        o = outcome(e, pre)
        assert e.collisions == 1 and e.wall_collisions == 0
        assert o["en"] == pytest.approx(en, abs=tol)
        assert o["duration"] == pytest.approx(TAU, rel=0.02)
        np.testing.assert_allclose(o["P1"], o["P0"], atol=1e-13)
        # virial ~ r_ij . dp_i  (r_ij between sigma and sigma - max overlap)
        dp = pre["m"][0] * (o["v"][0] - pre["v"][0])
        assert e.virial == pytest.approx((pre["r"][0] - pre["r"][1]) @ dp, rel=2e-3)
        assert e.virial > 0


@pytest.mark.parametrize("Rj,mj", [(1.5, 27.0), (0.25, 0.125)])
def test_two_body_tracer_pair_type(Rj, mj):
    """A tracer-bath pair (its own m_eff) has the same e_n and contact duration."""
    for gap in (0.3, 0.300017):
        e, pre = two_body(en=0.9, b=0.3, Rj=Rj, mj=mj, gap=gap)
        o = outcome(e, pre)
        assert e.collisions == 1
        assert o["en"] == pytest.approx(0.9, abs=1e-3)
        assert o["duration"] == pytest.approx(TAU, rel=0.02)
        np.testing.assert_allclose(o["P1"], o["P0"], atol=1e-12)


def test_two_body_phase_error_shrinks():
    """e_n error over touch phases decreases with steps_per_contact (and is < 1e-3 at 50)."""
    errs = {}
    for spc in (10, 50):
        dev = []
        for gap in np.linspace(0.3, 0.3 + TAU / spc, 5, endpoint=False):
            o = outcome(*two_body(en=0.9, gap=gap, spc=spc))
            dev.append(abs(o["en"] - 0.9))
        errs[spc] = max(dev)
    assert errs[50] < 1e-3
    assert errs[50] < errs[10] / 5


@pytest.mark.parametrize("en", [1.0, 0.8])
def test_two_body_oblique_smooth(en):
    e, pre = two_body(en=en, b=0.6, Rj=0.8, mj=2.0)
    o = outcome(e, pre)
    assert e.collisions == 1
    assert o["en"] == pytest.approx(en, abs=1e-3)
    assert o["duration"] == pytest.approx(TAU, rel=0.02)
    np.testing.assert_allclose(o["P1"], o["P0"], atol=1e-13)
    # central forces: orbital angular momentum conserved (round-off accumulated over ~1e5 steps)
    assert o["L1"] == pytest.approx(o["L0"], abs=1e-10)
    # smooth: tangential relative velocity (along the rotating normal) essentially unchanged
    assert o["beta"] == pytest.approx(-1.0, abs=2e-3)


@pytest.mark.parametrize("beta", [1.0, 0.4, -0.5])
def test_two_body_rough_sticking(beta):
    e, pre = two_body(en=0.9, beta=beta, mu=np.inf, spin=(2.0, -1.0), b=0.5, Rj=0.8, mj=2.0)
    o = outcome(e, pre)
    assert e.collisions == 1
    assert o["en"] == pytest.approx(0.9, abs=2e-3)
    # achieved beta0 of the Cundall-Strack spring with k_t = m_t (arccos(-beta0)/tau_c)^2
    assert o["beta"] == pytest.approx(beta, abs=5e-3)
    np.testing.assert_allclose(o["P1"], o["P0"], atol=1e-13)
    assert o["L1"] == pytest.approx(o["L0"], abs=1e-9)  # orbital + spin


def test_two_body_rough_sliding():
    mu = 0.05
    e, pre = two_body(en=0.9, beta=0.4, mu=mu, spin=(2.0, -1.0), b=0.5, Rj=0.8, mj=2.0)
    o = outcome(e, pre)
    dp = pre["m"][0] * (o["v"][0] - pre["v"][0])
    n = (pre["r"][0] - pre["r"][1]) / pre["sig"]
    dpn = dp @ n
    dpt = dp - dpn * n
    assert np.linalg.norm(dpt) == pytest.approx(mu * abs(dpn), rel=0.03)
    assert o["L1"] == pytest.approx(o["L0"], abs=1e-9)
    # friction = 0 with a tangential law: no tangential force, spins untouched
    e, pre = two_body(en=0.9, beta=0.4, mu=0.0, spin=(2.0, -1.0), b=0.5, Rj=0.8, mj=2.0)
    np.testing.assert_array_equal(e.state()["spin"], [2.0, -1.0])


@pytest.mark.parametrize("en", [1.0, 0.9, 0.6])
def test_wall_collision(en):
    L, r = 10.0, 0.5
    for x0 in (L - r - 1.0, L - r - 1.000013):
        v0 = np.array([1.0, 0.3])
        e = Engine(position=[[x0, 5.0]], velocity=[v0], radius=[r], mass=[2.0], box=L,
                   boundary="reflecting", normal_restitution=en, contact_time=TAU)
        e.run_until(1.5)
        assert e.wall_collisions == 1 and e.collisions == 0
        v = e.state()["velocity"][0]
        assert -v[0] / v0[0] == pytest.approx(en, abs=1e-3)
        assert v[1] == pytest.approx(v0[1], abs=1e-14)


def test_wall_collision_rough_sticking():
    L, r, m = 10.0, 0.5, 1.0
    I = 0.5 * m * r * r
    for beta in (1.0, 0.4):
        v0, w0 = np.array([1.0, 0.3]), 3.0
        e = Engine(position=[[L - r - 1.0, 5.0]], velocity=[v0], radius=[r], mass=[m], box=L,
                   boundary="reflecting", normal_restitution=0.9, tangential_restitution=beta,
                   friction=np.inf, inertia=[I], spin=[w0],
                   heating=(1e-300, 1.0, False))  # kicks of 1e-150: reuse the heated variant
        e.run_until(1.5)
        st = e.state()
        v, w = st["velocity"][0], st["spin"][0]
        assert -v[0] / v0[0] == pytest.approx(0.9, abs=1e-3)
        # wall at x = L, n = (-1, 0) into the box, contact-point velocity g_t = v_y - R w (zxn)_y
        gt0, gt1 = v0[1] + r * w0, v[1] + r * w
        assert -gt1 / gt0 == pytest.approx(beta, abs=5e-3)
        # angular momentum about the contact point is conserved in a sticking wall collision
        assert m * r * v[1] * -1 + I * w == pytest.approx(m * r * v0[1] * -1 + I * w0, rel=5e-3)


def test_exit_time_and_sampling():
    L, r = 10.0, 0.5
    x0 = np.array([3.0, 5.0])
    v0 = np.array([1.0, 0.3])
    e = Engine(position=[x0, [8.0, 2.0]], velocity=[v0, [0.0, 0.0]], radius=[r, r], mass=[1.0, 1.0],
               box=L, boundary="reflecting")
    times = np.linspace(0.0, 8.0, 41) + 1e-7  # off the step grid
    s = e.sample(times, particles=[0], stop_on_wall_of=0)
    t_exit = (L - r - x0[0]) / v0[0]
    assert s["exit_time"] == pytest.approx(t_exit, abs=1e-9)  # round-off of ~1e5 drifts
    before = times <= t_exit
    np.testing.assert_allclose(s["position"][before, 0], x0 + np.outer(times[before], v0),
                               atol=1e-9)
    assert np.all(np.isnan(s["position"][~before])) and np.all(s["collisions"][~before] == -1)
    assert e.time >= t_exit and e.time - t_exit <= e.dt
    assert set(s) == {"time", "position", "velocity", "collisions", "particle_collisions",
                      "exit_time"}


def test_periodic_sampling_images_and_noninvasive():
    L = 10.0
    pos = np.array([[1.0, 1.0], [5.0, 5.0], [8.0, 2.0]])
    vel = np.array([[3.1, -2.3], [-1.7, 0.4], [0.0, 5.5]])
    times = np.sort(np.random.default_rng(1).uniform(0, 9.0, 60))
    e = make(pos, vel, L, radius=0.01)  # tiny disks: no contacts
    s = e.sample(times)
    unwrapped = s["position"] + s["image"] * L
    np.testing.assert_allclose(unwrapped, pos[None] + times[:, None, None] * vel[None], atol=1e-11)
    assert np.all((s["position"] >= 0) & (s["position"] < L))
    # sampling does not perturb the trajectory: same state as a plain run
    assert e.collisions == 0
    f = make(pos, vel, L, radius=0.01)
    f.run_until(e.time)
    assert e.time == f.time
    for k in ("position", "velocity", "image"):
        np.testing.assert_array_equal(e.state()[k], f.state()[k])


# ----------------------------------------------------------------------------- many-body
def _energy_increments(spc, n_side=20, t_eq=0.3, dt_meas=0.1, k=30):
    pos, vel, L = lattice_config(n_side, 0.3)
    e = make(pos, vel, L, steps_per_contact=spc)
    e.run_until(t_eq)
    E = [e.energy()]
    for i in range(k):
        e.run_until(t_eq + dt_meas * (i + 1))
        E.append(e.energy())
    E = np.array(E)
    return e, np.sqrt(np.mean(np.diff(E) ** 2)) / E[0], (E[-1] - E[0]) / E[0]


def test_elastic_gas_energy_order_andenskog_rate():
    e25, rms25, drift25 = _energy_increments(25)
    e50, rms50, drift50 = _energy_increments(50)
    # per-collision energy errors add like a random walk; their size is second order (or better)
    ratio = rms25 / rms50
    assert 2.5 < ratio < 16, ratio
    assert abs(drift50) < 1e-4
    # collision rate per particle vs Enskog (soft contacts, tau_c = 0.002 << mean free time 0.4:
    # rate within 5 %), measured after the lattice has relaxed
    n = e50.n
    T = e50.kinetic_energy() / n
    c0, t0 = e50.collisions, e50.time
    v0 = e50.virial
    ek = []
    for k in range(8):
        e50.run_until(t0 + 0.5 * (k + 1))
        ek.append(e50.kinetic_energy())
    rate = 2 * (e50.collisions - c0) / n / (e50.time - t0)
    assert rate == pytest.approx(enskog_rate(0.3, T), rel=0.05)
    # virial pressure vs Henderson's equation of state (same tolerance)
    Z = 1 + (e50.virial - v0) / (2 * np.mean(ek) * (e50.time - t0))
    assert Z == pytest.approx((1 + 0.3 ** 2 / 8) / (1 - 0.3) ** 2, rel=0.05)
    assert e50.list_rebuilds > 1


def test_haff_cooling():
    """Homogeneous cooling, e_n = 0.9, phi = 0.3, N = 400, up to t0/2 (before clustering), 4 seeds.
    Tolerance: 4 standard errors + 2 % (at phi = 0.3 the Enskog rate of this small system is a few %
    off: the event-driven engine, same initial states, gives T/T_Haff = 1.01 at t0/4, 1.05 at t0/2)."""
    m, se, cooled = haff_cooling(make, 0.3, 0.9, range(4), relax=2.0)
    assert np.all(np.abs(m - 1) < 4 * se + 0.02), (m, se)
    # the gas did cool: T(t0/2)/T(0) = 0.444 by Haff's law, 1 without dissipation
    assert cooled < 0.6, cooled


def test_determinism_and_chunking():
    pos, vel, L = lattice_config(8, 0.3, seed=5)
    n = len(pos)
    pos = R + (pos - pos.min()) * (L - 2 * R - 1e-3) / (pos.max() - pos.min())  # inside walls
    kw = dict(boundary="reflecting", normal_restitution=0.85, tangential_restitution=0.4,
              friction=0.3, inertia=np.full(n, 0.5 * R * R), spin=np.zeros(n),
              heating=(0.5, 0.01, True), seed=11, steps_per_contact=20)
    times = np.linspace(0.0, 2.0, 7) + 0.00123
    a = make(pos, vel, L, **kw).sample(times)
    b = make(pos, vel, L, **kw).sample(times)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    c = make(pos, vel, L, **kw)
    for t in np.linspace(0.1, 1.5, 5):
        c.run_until(t)
        c.sample(c.time + np.array([0.0, 1.234e-5, 0.0123]), particles=[0, 3])  # off-grid frames
    c.run_until(1.9)
    d = make(pos, vel, L, **kw)
    d.run_until(1.9)
    for k in ("position", "velocity", "spin"):
        np.testing.assert_array_equal(c.state()[k], d.state()[k])
    assert c.collisions == d.collisions and c.wall_collisions == d.wall_collisions > 0
    # another seed gives another trajectory
    kw["seed"] = 12
    e = make(pos, vel, L, **kw).sample(times)
    assert not np.array_equal(a["velocity"], e["velocity"])


def test_heating_zero_momentum_and_kick_variance():
    # 60 tiny disks far from each other and from the walls: kicks only (same compiled variant as the
    # determinism test: reflecting, inelastic, rough, heated)
    rng = np.random.default_rng(0)
    n, L, t = 60, 40.0, 0.5
    g = np.arange(10) * 3.0 + 6.0
    pos = np.c_[np.repeat(g, 6)[:n], np.tile(g[:6], 10)[:n]]
    m = rng.uniform(0.5, 4.0, n)
    kw = dict(radius=np.full(n, 0.01), mass=m, box=L, boundary="reflecting", normal_restitution=0.9,
              tangential_restitution=0.4, friction=0.3, inertia=0.5 * m * 1e-4, spin=np.zeros(n),
              seed=3)
    e = Engine(position=pos, velocity=np.zeros((n, 2)), heating=(2.0, 0.01, True), **kw)
    s = e.sample(np.linspace(0, t, 51))
    # the mean kick is removed with equal weight per particle: the mean velocity stays zero (not
    # the momentum: these masses differ), and every disk keeps the same acceleration noise
    np.testing.assert_allclose(s["velocity"].mean(1), 0.0, atol=1e-12)
    P = (m[None, :, None] * s["velocity"]).sum(1)
    assert np.abs(P[-1]).max() > 1e-3
    assert e.collisions == 0 and e.wall_collisions == 0
    # 50 kicks of variance eta0^2 * interval per component, mass independent: <v^2> = 2 eta0^2 t
    # (v^2 of each disk is exponential with that mean: 4-sigma bounds from 256 disks)
    g2 = np.arange(16) * 2.4 + 2.0
    pos2 = np.c_[np.repeat(g2, 16), np.tile(g2, 16)]
    m2 = rng.uniform(0.5, 4.0, len(pos2))
    kw2 = dict(kw, radius=np.full(len(pos2), 0.01), mass=m2, inertia=0.5 * m2 * 1e-4,
               spin=np.zeros(len(pos2)))
    f = Engine(position=pos2, velocity=np.zeros_like(pos2), heating=(2.0, 0.01, False), **kw2)
    f.run_until(t)
    assert f.collisions == 0 and f.wall_collisions == 0
    v2 = (f.state()["velocity"] ** 2).sum(1)
    mean = 2 * 2.0 * t
    assert abs(np.mean(v2) - mean) < 4 * mean / math.sqrt(v2.size)
    heavy = m2 > np.median(m2)
    a, b = v2[heavy], v2[~heavy]
    assert abs(a.mean() - b.mean()) < 4 * math.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size)


def test_api_contract():
    pos, vel, L = lattice_config(6, 0.2)
    e = make(pos, vel, L, steps_per_contact=40, contact_time=0.004, contact_duration=1e-3)
    assert e.dt == pytest.approx(1e-4)
    e.run_until(0.01234)
    assert e.time <= 0.01234 < e.time + e.dt
    assert e.events == e.steps == round(e.time / e.dt)
    s = e.sample([e.time, e.time + 0.5e-4, e.time + 0.3])
    assert set(s) == {"time", "position", "velocity", "image", "collisions", "particle_collisions"}
    assert s["position"].shape == (3, len(pos), 2) and s["image"].dtype == np.int32
    with pytest.raises(ValueError):
        e.sample([e.time - 0.1])
    with pytest.raises(ValueError):
        e.sample([e.time + 1], stop_on_wall_of=0)  # periodic
    st = e.state()
    e.set_state(st["position"], st["velocity"])
    assert set(e.state()) == {"position", "velocity", "image"}
    with pytest.raises(ValueError):
        make(pos, vel, L, normal_restitution=0.05)
    with pytest.raises(ValueError):
        make(pos[:2] * 0 + [[1.0, 1.0], [1.5, 1.0]], vel[:2], L)  # overlap 50 %


def test_exit_when_already_touching():
    L, r = 10.0, 0.5
    e = Engine(position=[[r * 0.999, 5.0]], velocity=[[-1.0, 0.0]], radius=[r], mass=[1.0], box=L,
               boundary="reflecting")
    t = e.time
    s = e.sample([t, t + 0.1], particles=[0], stop_on_wall_of=0)
    assert s["exit_time"] == t
    assert np.isfinite(s["position"][0]).all() and np.isnan(s["position"][1]).all()


def test_heated_steady_state_temperature():
    """Random heating balances collisional loss: T_st = [m xi0^2 / ((1 - e^2) n sigma chi sqrt(pi/m)
    (1 + 3 a2 / 16))]^(2/3) (van Noije & Ernst 1998); xi0^2 chosen for T_st = 1, start at T = 1.  Tolerance 8 %
    (Enskog rate at phi = 0.3 for N = 400, cf. the Haff test; statistical error ~2 %)."""
    phi, en = 0.3, 0.9
    pos, vel, L = lattice_config(20, phi, seed=0)
    el = make(pos, vel, L)
    el.run_until(2.0)
    st = el.state()
    v = st["velocity"] - st["velocity"].mean(0)
    v /= np.sqrt(np.mean(v ** 2))
    n_d = phi / (math.pi * R * R)
    chi = (1 - 7 * phi / 16) / (1 - phi) ** 2
    a = en
    a2 = 16 * (1 - a) * (1 - 2 * a * a) / (185 - 153 * a + 30 * a * a * (1 - a))
    xi2 = (1 - en ** 2) * n_d * 2 * R * chi * math.sqrt(math.pi) * (1 + 3 * a2 / 16)
    e = make(st["position"], v, L, normal_restitution=en, heating=(xi2, 0.01, True), seed=1)
    s = e.sample(e.time + np.linspace(5.0, 20.0, 61))
    T = np.mean(s["velocity"] ** 2, axis=(1, 2))
    assert np.mean(T) == pytest.approx(1.0, rel=0.08)
    # without heating the same system cools well below
    c = make(st["position"], v, L, normal_restitution=en)
    c.run_until(c.time + 20.0)
    assert np.mean(c.state()["velocity"] ** 2) < 0.5
