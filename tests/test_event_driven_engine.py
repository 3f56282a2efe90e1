"""Physics tests of the event-driven engine (granxr.simulators.event_driven.engine).

Everything here is a physical or contract assertion (no timing).  Analytic two-body results are
computed independently of the engine (in this file) from the laws in the literature (Walton's rough-disk rule, Mech. Mater. 16, 239 (1993);
Enskog rates, Chapman & Cowling; Haff cooling; van Noije & Ernst's heated state).
"""
import math

import numpy as np
import pytest
from granxr.boundary import make_boundary
from granxr.simulators.event_driven import _kernel as K
from granxr.simulators.event_driven.engine import Engine, InelasticCollapseError

from granxr.testing import cross, enskog_rate, haff_cooling, lattice_config, make_engine

# one worker runs this file: its module fixtures are made once (pytest-xdist, --dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_event_driven_engine")

R = 0.5


# ----------------------------------------------------------------------------- helpers
def make(pos, vel, L, boundary="periodic", radius=R, mass=1.0, **kw):
    return make_engine(Engine, pos, vel, L, boundary=boundary, radius=radius, mass=mass, **kw)


def analytic_pair(ri, rj, vi, vj, wi, wj, Ri, Rj, mi, mj, Ii, Ij, en, beta, mu):
    """Independent implementation of Walton's rule at contact (returns vi', vj', wi', wj')."""
    d = ri - rj
    n = d / np.linalg.norm(d)
    zxn = np.array([-n[1], n[0]])
    g = vi - vj - (Ri * wi + Rj * wj) * zxn
    gn = (g @ n) * n
    gt = g - gn
    meff = mi * mj / (mi + mj)
    dpn = -meff * (1 + en) * gn
    if beta is None:
        dpt = np.zeros(2)
    else:
        mt = 1 / (1 / mi + 1 / mj + Ri ** 2 / Ii + Rj ** 2 / Ij)
        dpt = -mt * (1 + beta) * gt
        if np.linalg.norm(dpt) > mu * np.linalg.norm(dpn):
            dpt = -mu * np.linalg.norm(dpn) * gt / np.linalg.norm(gt)
    dp = dpn + dpt
    return (vi + dp / mi, vj - dp / mj, wi - Ri / Ii * cross(n, dp), wj - Rj / Ij * cross(n, dp))


def two_body(en=1.0, beta=None, mu=0.0, spin=(0.0, 0.0), b=0.4, Rj=R, mj=1.0, boundary="periodic"):
    """Disk 0 at rest-ish hit by disk 1 with impact parameter b; returns engine (just after the
    collision), the pre-collision contact configuration and the analytic result."""
    L = 20.0
    Ri, mi = R, 1.0
    ri0 = np.array([10.0, 10.0])
    vi = np.array([0.1, -0.05])
    vj = np.array([-1.0, 0.2])
    sig = Ri + Rj
    # contact configuration at t_c = 2, then go back in time for the initial positions
    tcoll = 2.0
    rj_c = ri0 + np.array([math.sqrt(sig ** 2 - (b * sig) ** 2), b * sig])
    ri_c = ri0
    pos = np.array([ri_c - vi * tcoll, rj_c - vj * tcoll])
    kw = dict(normal_restitution=en)
    rough = beta is not None
    Ii, Ij = 0.5 * mi * Ri ** 2, 0.4 * mj * Rj ** 2
    if rough:
        kw.update(tangential_restitution=beta, friction=mu, inertia=np.array([Ii, Ij]),
                  spin=np.array(spin, float))
    e = Engine(position=pos, velocity=np.array([vi, vj]), radius=np.array([Ri, Rj]),
               mass=np.array([mi, mj]), box=L, boundary=boundary, **kw)
    e.run_until(tcoll + 0.1)
    wi, wj = spin if rough else (0.0, 0.0)
    ana = analytic_pair(ri_c, rj_c, vi, vj, wi, wj, Ri, Rj, mi, mj, Ii, Ij, en, beta, mu)
    pre = dict(r=np.array([ri_c, rj_c]), v=np.array([vi, vj]), w=np.array([wi, wj]),
               m=np.array([mi, mj]), I=np.array([Ii, Ij]), R=np.array([Ri, Rj]), t=tcoll)
    return e, pre, ana


# ----------------------------------------------------------------------------- two-body laws
@pytest.mark.parametrize("en", [1.0, 0.7, 0.0])
def test_two_body_smooth(en):
    e, pre, (vi, vj, _, _) = two_body(en=en)
    assert e.collisions == 1
    v = e.state()["velocity"]
    np.testing.assert_allclose(v, [vi, vj], rtol=0, atol=1e-12)
    m = pre["m"]
    # momentum
    np.testing.assert_allclose((m[:, None] * v).sum(0), (m[:, None] * pre["v"]).sum(0), atol=1e-13)
    n = (pre["r"][0] - pre["r"][1]) / np.linalg.norm(pre["r"][0] - pre["r"][1])
    gn0 = (pre["v"][0] - pre["v"][1]) @ n
    gn1 = (v[0] - v[1]) @ n
    assert gn0 < 0
    assert gn1 == pytest.approx(-en * gn0, abs=1e-12)
    # tangential relative velocity unchanged for smooth disks
    t = np.array([-n[1], n[0]])
    assert (v[0] - v[1]) @ t == pytest.approx((pre["v"][0] - pre["v"][1]) @ t, abs=1e-12)
    meff = m[0] * m[1] / m.sum()
    dE = 0.5 * (m[:, None] * v ** 2).sum() - 0.5 * (m[:, None] * pre["v"] ** 2).sum()
    assert dE == pytest.approx(-0.5 * meff * (1 - en ** 2) * gn0 ** 2, abs=1e-12)
    # virial: r_ij . dp_i > 0
    dp = m[0] * (v[0] - pre["v"][0])
    assert e.virial == pytest.approx((pre["r"][0] - pre["r"][1]) @ dp, rel=1e-10)
    assert e.virial > 0


def _angmom(r, v, w, m, I):
    return float(np.sum(m * cross(r, v)) + np.sum(I * w))


@pytest.mark.parametrize("en,beta,mu,sticking", [(0.9, 0.4, 10.0, True), (0.95, 1.0, np.inf, True),
                                                 (0.8, -0.5, 5.0, True), (0.9, 0.4, 0.05, False),
                                                 (0.7, 0.4, 0.0, False)])
def test_two_body_rough(en, beta, mu, sticking):
    e, pre, (vi, vj, wi, wj) = two_body(en=en, beta=beta, mu=mu, spin=(2.0, -1.0), b=0.5, Rj=0.8,
                                        mj=2.0)
    st = e.state()
    v, w = st["velocity"], st["spin"]
    np.testing.assert_allclose(v, [vi, vj], atol=1e-12)
    np.testing.assert_allclose(w, [wi, wj], atol=1e-12)
    m, I, Rr, r = pre["m"], pre["I"], pre["R"], pre["r"]
    np.testing.assert_allclose((m[:, None] * v).sum(0), (m[:, None] * pre["v"]).sum(0), atol=1e-12)
    # total angular momentum (orbital about origin at the contact instant + spin)
    assert _angmom(r, v, w, m, I) == pytest.approx(_angmom(r, pre["v"], pre["w"], m, I), abs=1e-11)
    n = (r[0] - r[1]) / np.linalg.norm(r[0] - r[1])
    zxn = np.array([-n[1], n[0]])

    def g(vv, ww):
        return vv[0] - vv[1] - (Rr[0] * ww[0] + Rr[1] * ww[1]) * zxn

    g0, g1 = g(pre["v"], pre["w"]), g(v, w)
    assert g1 @ n == pytest.approx(-en * (g0 @ n), abs=1e-12)
    gt0, gt1 = g0 - (g0 @ n) * n, g1 - (g1 @ n) * n
    meff = m[0] * m[1] / m.sum()
    mt = 1 / (1 / m[0] + 1 / m[1] + Rr[0] ** 2 / I[0] + Rr[1] ** 2 / I[1])
    E = lambda vv, ww: 0.5 * (m[:, None] * vv ** 2).sum() + 0.5 * (I * ww ** 2).sum()
    dE = E(v, w) - E(pre["v"], pre["w"])
    if sticking:
        np.testing.assert_allclose(gt1, -beta * gt0, atol=1e-12)
        expect = -0.5 * meff * (1 - en ** 2) * (g0 @ n) ** 2 - 0.5 * mt * (1 - beta ** 2) * (gt0 @ gt0)
        assert dE == pytest.approx(expect, abs=1e-12)
    else:
        # sliding: tangential impulse = mu |normal impulse|, opposite to g_t
        dp = m[0] * (v[0] - pre["v"][0])
        dpn = dp @ n
        dpt = dp - dpn * n
        assert np.linalg.norm(dpt) == pytest.approx(mu * abs(dpn), abs=1e-12)
        if mu > 0:
            assert dpt @ gt0 < 0
            # sliding leaves g_t in its direction, reduced less than in sticking
            assert gt1 @ gt0 > -beta * (gt0 @ gt0) - 1e-12
        assert dE <= 1e-12


@pytest.mark.parametrize("law", ["elastic", "inelastic", "rough_stick", "rough_slide"])
def test_wall_collision(law):
    L, r = 10.0, 0.5
    en = 1.0 if law == "elastic" else 0.8
    kw = dict(normal_restitution=en)
    beta, mu, w0, I = None, 0.0, 3.0, 0.5 * r * r
    if law.startswith("rough"):
        beta = 0.4
        mu = 10.0 if law == "rough_stick" else 0.05
        kw.update(tangential_restitution=beta, friction=mu, inertia=[I], spin=[w0])
    v0 = np.array([1.0, 0.3])
    # hit the wall x = L at t = 1
    x0 = np.array([L - r - 1.0, 5.0])
    e = Engine(position=[x0], velocity=[v0], radius=[r], mass=[1.0], box=L, boundary="reflecting",
               **kw)
    e.run_until(1.5)
    assert e.wall_collisions == 1 and e.collisions == 0
    st = e.state()
    v = st["velocity"][0]
    assert v[0] == pytest.approx(-en * v0[0], abs=1e-12)
    if beta is None:
        assert v[1] == pytest.approx(v0[1], abs=1e-12)
        np.testing.assert_allclose(st["position"][0], [L - r - 0.5 * en, 5.0 + 1.5 * 0.3], atol=1e-12)
    else:
        w = st["spin"][0]
        n = np.array([-1.0, 0.0])
        zxn = np.array([-n[1], n[0]])
        g0 = v0 - r * w0 * zxn
        g1 = v - r * w * zxn
        gt0, gt1 = g0[1], g1[1]
        # angular momentum about the contact point on the wall is conserved
        rc = np.array([L, x0[1] + v0[1]])
        rpos = np.array([L - r, x0[1] + v0[1]])
        Lz0 = cross(rpos - rc, v0) + I * w0
        Lz1 = cross(rpos - rc, v) + I * w
        assert Lz1 == pytest.approx(Lz0, abs=1e-12)
        if law == "rough_stick":
            assert gt1 == pytest.approx(-beta * gt0, abs=1e-12)
        else:
            assert abs(v[1] - v0[1]) == pytest.approx(mu * (1 + en) * v0[0], abs=1e-12)


def test_collision_time_and_position_analytic():
    e, pre, _ = two_body(en=1.0, b=0.0)
    # head-on: before the collision the engine is exactly at contact at t = 2
    e2 = Engine(position=pre["r"] - pre["v"] * 2.0, velocity=pre["v"], radius=[R, R],
                mass=[1.0, 1.0], box=20.0, boundary="periodic")
    s = e2.sample([1.999999, 2.000001])
    assert s["collisions"].tolist() == [0, 1]
    np.testing.assert_allclose(s["position"][0], pre["r"] - pre["v"] * 1e-6, atol=1e-12)


# ----------------------------------------------------------------------------- many-body elastic
@pytest.fixture(scope="module")
def elastic_run():
    pos, vel, L = lattice_config(37, 0.30, seed=3)
    n = len(pos)
    e = make(pos, vel, L)
    e.run_until(5.0)  # equilibrate the structure
    T = float(np.mean(e.state()["velocity"] ** 2))
    E0 = e.kinetic_energy()
    c0, vir0, t0 = e.collisions, e.virial, e.time
    gaps = []
    frames = None
    while e.collisions - c0 < 1_000_000:
        s = e.sample(e.time + np.linspace(25.0, 50.0, 3))
        frames = s
        gaps.append(e.min_gap())
    return dict(e=e, n=n, L=L, T=T, E0=E0, c=e.collisions - c0, vir=e.virial - vir0,
                t=e.time - t0, gaps=gaps, frames=frames)


def test_elastic_energy_conservation(elastic_run):
    r = elastic_run
    assert r["c"] >= 1_000_000
    assert abs(r["e"].kinetic_energy() / r["E0"] - 1) < 1e-10


def test_elastic_no_overlaps(elastic_run):
    r = elastic_run
    assert min(r["gaps"]) > -1e-10
    # also directly on sampled frames (brute force minimum image)
    pos = r["frames"]["position"][-1]
    L = r["L"]
    d = pos[:, None, :] - pos[None, :, :]
    d -= L * np.round(d / L)
    dist = np.sqrt((d ** 2).sum(-1)) + np.eye(len(pos)) * 10
    assert dist.min() > 2 * R * (1 - 1e-10)
    assert np.all((pos >= 0) & (pos < L))


def test_elastic_enskog_rate_and_pressure(elastic_run):
    r = elastic_run
    phi = 0.30
    omega = 2 * r["c"] / (r["n"] * r["t"])
    assert omega == pytest.approx(enskog_rate(phi, r["T"]), rel=0.02)
    Z = 1 + r["vir"] / (2 * r["n"] * r["T"] * r["t"])
    assert Z == pytest.approx((1 + phi ** 2 / 8) / (1 - phi) ** 2, rel=0.01)


def test_sample_contract_and_images(elastic_run):
    r = elastic_run
    e = r["e"]
    s0 = e.state()
    sel = [0, 5, 7]
    k = 201
    dt = 1.0 / (k - 1)
    s = e.sample(e.time + np.linspace(0.0, 1.0, k), particles=sel)
    assert s["position"].shape == (k, 3, 2) and s["velocity"].shape == (k, 3, 2)
    assert s["image"].dtype == np.int32 and s["collisions"].dtype == np.int64
    assert s["particle_collisions"].shape == (k, 3)
    np.testing.assert_array_equal(s["position"][0], s0["position"][sel])
    assert np.all(np.diff(s["collisions"]) >= 0)
    # unwrapped positions are continuous: between frames no disk moves farther than dt times the
    # largest speed energy conservation allows (an image error would jump by L)
    unw = s["position"] + s["image"] * r["L"]
    vbound = math.sqrt(2 * e.kinetic_energy() / 1.0)
    assert dt * vbound < 0.01 * r["L"]
    assert np.all(np.abs(np.diff(unw, axis=0)) <= dt * vbound)
    assert "spin" not in s
    assert np.array_equal(e.particle_collisions[sel], s["particle_collisions"][-1])
    assert e.particle_collisions.sum() == 2 * e.collisions


def test_mixed_radii_tracer():
    pos, vel, L = lattice_config(24, 0.25, seed=5)
    # big tracer (R_s = 3) in the middle: remove bath disks overlapping it
    c = np.array([L / 2, L / 2])
    keep = np.linalg.norm(pos - c, axis=1) > 3.0 + R + 0.05
    pos = np.vstack([c, pos[keep]])
    vel = np.vstack([[0.0, 0.0], vel[keep]])
    n = len(pos)
    radius = np.full(n, R)
    radius[0] = 3.0
    mass = np.ones(n)
    mass[0] = 36.0
    for boundary in ("periodic", "reflecting"):
        e = Engine(position=pos, velocity=vel, radius=radius, mass=mass, box=L, boundary=boundary)
        E0 = e.kinetic_energy()
        e.run_until(30.0)
        assert e.particle_collisions[0] > 50
        assert abs(e.kinetic_energy() / E0 - 1) < 1e-11
        assert e.min_gap() > -1e-10
        p = e.state()["position"]
        d = p[:, None] - p[None]
        if boundary == "periodic":
            d -= L * np.round(d / L)
        dist = np.sqrt((d ** 2).sum(-1)) + np.eye(n) * 100
        assert np.all(dist >= (radius[:, None] + radius[None]) * (1 - 1e-10))


# ----------------------------------------------------------------------------- walls
def test_reflecting_walls_contain_everything():
    pos, vel, L = lattice_config(16, 0.3, seed=7)
    n = len(pos)
    spin = np.zeros(n)
    e = make(pos, vel, L, boundary="reflecting", normal_restitution=0.8,
             tangential_restitution=0.4, friction=0.25, inertia=np.full(n, 0.5 * R * R), spin=spin,
             heating=(1.0, 0.05, True), contact_duration=1e-3, seed=3)
    s = e.sample(np.linspace(0, 20, 201))
    x = s["position"]
    assert np.all(x >= R - 1e-12) and np.all(x <= L - R + 1e-12)
    assert e.wall_collisions > 100
    assert "image" not in s and "spin" in s
    assert e.min_gap() > -1e-10


def test_stop_on_wall():
    L = 10.0
    pos = np.array([[5.0, 5.0], [2.0, 2.0]])
    vel = np.array([[1.0, 0.0], [0.0, 0.0]])
    e = Engine(position=pos, velocity=vel, radius=[0.5, 0.5], mass=[1, 1], box=L,
               boundary="reflecting")
    s = e.sample([1.0, 3.0, 4.0, 6.0, 8.0], stop_on_wall_of=0)
    assert s["exit_time"] == pytest.approx(4.5, abs=1e-12)
    assert e.time == pytest.approx(4.5, abs=1e-12)
    np.testing.assert_allclose(s["position"][:3, 0, 0], [6.0, 8.0, 9.0], atol=1e-12)
    assert np.all(np.isnan(s["position"][3:])) and np.all(s["collisions"][3:] == -1)
    assert np.all(s["particle_collisions"][3:] == -1)
    # no contact before the last time -> NaN exit time
    e.set_state(pos, -vel * 0.01)
    s2 = e.sample(e.time + np.array([1.0, 2.0]), stop_on_wall_of=0)
    assert math.isnan(s2["exit_time"]) and not np.isnan(s2["position"]).any()


# ----------------------------------------------------------------------------- inelastic
def test_haff_law():
    """Homogeneous cooling, e_n = 0.9, phi = 0.1, N = 400, up to t0/2 (before clustering)."""
    m, se, cooled = haff_cooling(make, 0.1, 0.9, range(12), relax=10.0)
    # statistical error (4 sigma) + 1 % for the Sonine / finite-size corrections
    assert np.all(np.abs(m - 1) < 4 * se + 0.01), (m, se)
    # the gas did cool: T(t0/2)/T(0) = 0.444 by Haff's law, 1 without dissipation
    assert cooled < 0.6, cooled


def test_collapse_raises_without_tc_and_tc_prevents_it():
    pos, vel, L = lattice_config(20, 0.6, seed=0, jitter=0.5)
    e = make(pos, vel, L, normal_restitution=0.3)
    with pytest.raises(InelasticCollapseError, match="collapse"):
        e.run_until(1e4)
    assert e.time < 1e4
    with pytest.raises(InelasticCollapseError):   # the engine refuses to continue
        e.run_until(1e4)
    e = make(pos, vel, L, normal_restitution=0.3, contact_duration=1e-4)
    e.run_until(50.0)
    assert e.time == 50.0 and e.collisions > 10_000
    assert e.min_gap() > -1e-8


def test_collapse_reflecting_walls():
    pos, vel, L = lattice_config(16, 0.6, seed=1, jitter=0.5)
    e = make(pos, vel, L, boundary="reflecting", normal_restitution=0.3)
    with pytest.raises(InelasticCollapseError):
        e.run_until(1e4)


# ----------------------------------------------------------------------------- heating
def test_heating_energy_balance_elastic():
    """Elastic gas with kicks: <E>/N grows by m eta0^2 (1 - 1/N) per unit time (zero momentum)."""
    eta0_sq, dt = 0.5, 0.01
    pos, vel, L = lattice_config(12, 0.2, seed=2)
    n = len(pos)
    incs = []
    for seed in range(8):
        e = make(pos, vel, L, heating=(eta0_sq, dt, True), seed=seed)
        E0 = e.kinetic_energy()
        e.run_until(10.0)
        incs.append((e.kinetic_energy() - E0) / n / 10.0)
        p = (e.state()["velocity"]).sum(0)
        np.testing.assert_allclose(p, 0, atol=1e-9)
        assert e.events > 1000
    expect = eta0_sq * (1 - 1 / n)
    incs = np.array(incs)
    se = incs.std(ddof=1) / math.sqrt(len(incs))
    assert abs(incs.mean() - expect) < 4 * se + 1e-3, (incs.mean(), expect, se)


def test_heavy_tracer_keeps_its_acceleration_noise():
    """The mean kick is removed with equal weight per particle: a disk 1000x heavier than the
    others gets <v^2> = 2 eta0^2 t (1 - 1/N) like every other disk (the paper's acceleration
    noise is mass independent); a mass-weighted removal would cut it by (1 - m_s/M)^2 ~ 1e-4."""
    n, L, eta0_sq, t = 9, 30.0, 1.0, 2.0
    g = np.arange(3) * 9.0 + 6.0
    pos = np.c_[np.repeat(g, 3), np.tile(g, 3)]
    mass = np.ones(n)
    mass[4] = 1000.0
    heavy, light = [], []
    for seed in range(40):
        e = make(pos, np.zeros((n, 2)), L, radius=0.01, mass=mass, heating=(eta0_sq, 0.01, True),
                 seed=seed)
        e.run_until(t)
        assert e.collisions == 0
        v2 = (e.state()["velocity"] ** 2).sum(1)
        heavy.append(v2[4])
        light.extend(np.delete(v2, 4))
        np.testing.assert_allclose(e.state()["velocity"].mean(0), 0.0, atol=1e-12)
    expect = 2 * eta0_sq * t * (1 - 1 / n)
    heavy, light = np.array(heavy), np.array(light)
    # |v|^2 of one disk is exponential (2D Gaussian): sd = mean
    assert abs(heavy.mean() - expect) < 4 * expect / math.sqrt(heavy.size)
    assert abs(light.mean() - expect) < 4 * expect / math.sqrt(light.size)


def test_heated_inelastic_steady_state():
    phi, en, eta0_sq = 0.3, 0.8, 1.0
    pos, vel, L = lattice_config(20, phi, seed=4)
    e = make(pos, vel, L, normal_restitution=en, heating=(eta0_sq, 0.01, True), seed=1)
    e.run_until(20.0)
    s = e.sample(np.linspace(e.time, e.time + 200.0, 201)[1:])
    T = np.mean(s["velocity"] ** 2)
    n = phi / (math.pi * R * R)
    chi = (1 - 7 * phi / 16) / (1 - phi) ** 2
    a = en
    a2 = 16 * (1 - a) * (1 - 2 * a * a) / (185 - 153 * a + 30 * a * a * (1 - a))
    Tst = (eta0_sq / ((1 - en ** 2) * n * 2 * R * chi * math.sqrt(math.pi) * (1 + 3 * a2 / 16))) ** (2 / 3)
    # kinetic theory of the heated state: 10 % (velocity correlations at phi = 0.3)
    assert T == pytest.approx(Tst, rel=0.10)
    # stationary: T(t) of a small heated box is correlated over ~5 time units (slow hydrodynamic
    # modes), so compare the two halves with errors from blocks of 20 time units
    blocks = np.mean(s["velocity"] ** 2, axis=(1, 2)).reshape(10, 20).mean(axis=1)
    h1, h2 = blocks[:5], blocks[5:]
    err = math.sqrt(h1.var(ddof=1) / h1.size + h2.var(ddof=1) / h2.size)
    assert abs(h1.mean() - h2.mean()) < 4 * err, (h1.mean(), h2.mean(), err)
    assert err < 0.05 * T


def test_heating_kick_times_absolute():
    pos, vel, L = lattice_config(6, 0.1, seed=0)
    e = make(pos, np.zeros_like(vel), L, heating=(1.0, 0.25, False), seed=0)
    s = e.sample([0.2, 0.3, 0.45, 0.55])
    v = s["velocity"]
    assert np.all(v[0] == 0)
    assert np.all(v[1] != 0)
    np.testing.assert_array_equal(v[1], v[2])   # no kick between 0.25 and 0.5 (no collisions yet)
    assert np.all(v[3] != v[2])
    assert e.events >= 2 + e.collisions   # two kicks are events


# ----------------------------------------------------------------------------- contract
def test_determinism_bit_identical():
    def go(seed):
        pos, vel, L = lattice_config(12, 0.3, seed=9)
        n = len(pos)
        e = make(pos, vel, L, boundary="reflecting", normal_restitution=0.9,
                 tangential_restitution=0.4, friction=0.3, inertia=np.full(n, 0.125),
                 spin=np.zeros(n), heating=(0.5, 0.02, True), contact_duration=1e-3, seed=seed)
        return e.sample(np.linspace(0, 10, 21))

    a, b, c = go(1), go(1), go(2)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert not np.array_equal(a["velocity"], c["velocity"])


def test_specialisation_distinct():
    pos, vel, L = lattice_config(6, 0.2, seed=0)
    make(pos, vel, L).run_until(1.0)
    make(pos, vel, L, boundary="reflecting", normal_restitution=0.9).run_until(1.0)
    # the records' field types select the specialisation: None-typed fields are absent effects
    # (space, law, heat, and the ledger, the correlator and the collision stats, None unless a
    # scene asks for them)
    import inspect

    names = list(inspect.signature(K.run.py_func).parameters)
    picked = [names.index(n) for n in ("space", "law", "heat", "ledger", "tau", "stats")]
    sigs = [tuple(str(s[i]) for i in picked) for s in K.run.signatures]
    elastic_periodic = ("Space(float64, float64, int64, bool, bool, none)", "Law(none x 5)", "none", "none",
                        "none", "none")
    assert elastic_periodic in sigs
    assert ("Space(float64, float64, int64, none, none, Planes(float64, bool, bool))",
            "Law(float64, none, none, none, none)", "none", "none", "none", "none") in sigs
    assert len(set(sigs)) == len(sigs) >= 2


def test_bad_arguments_and_overlaps():
    pos = np.array([[5.0, 5.0], [5.9, 5.0]])
    vel = np.zeros((2, 2))
    with pytest.raises(ValueError, match="overlap"):
        Engine(position=pos, velocity=vel, radius=[0.5, 0.5], mass=[1, 1], box=10.0,
               boundary="periodic")
    ok = dict(position=[[2.0, 2.0], [5.0, 5.0]], velocity=vel, radius=[0.5, 0.5], mass=[1, 1],
              box=10.0)
    with pytest.raises(ValueError):
        Engine(**ok, boundary="sticky")
    with pytest.raises(ValueError):
        Engine(**ok, boundary="periodic", normal_restitution=1.5)
    with pytest.raises(ValueError):
        Engine(**ok, boundary="periodic", tangential_restitution=0.4)  # no inertia/spin
    with pytest.raises(ValueError):
        Engine(**ok, boundary="periodic", friction=0.3)  # friction without beta0
    with pytest.raises(ValueError):
        Engine(**{**ok, "position": [[0.2, 2.0], [5.0, 5.0]]}, boundary="reflecting")
    e = Engine(**ok, boundary="periodic")
    with pytest.raises(ValueError):
        e.run_until(-1.0)
    with pytest.raises(ValueError):
        e.sample([1.0, 0.5])


def test_set_state_moves_tracer():
    pos, vel, L = lattice_config(10, 0.2, seed=1)
    e = make(pos, vel, L, boundary="reflecting")
    e.run_until(5.0)
    st = e.state()
    p = st["position"].copy()
    # swap particle 0 with the particle closest to the centre
    k = int(np.argmin(np.linalg.norm(p - L / 2, axis=1)))
    p[[0, k]] = p[[k, 0]]
    e.set_state(p, st["velocity"])
    np.testing.assert_array_equal(e.state()["position"], p)
    t = e.time
    E0 = e.kinetic_energy()
    e.run_until(t + 5.0)
    assert abs(e.kinetic_energy() / E0 - 1) < 1e-12
    assert e.min_gap() > -1e-10


@pytest.mark.parametrize("factor,sticking", [(1.05, True), (0.95, False)])
def test_walton_branch_threshold(factor, sticking):
    """mu just above / below the critical |dp_t|/|dp_n| of the sticking solution selects the branch."""
    _, pre, _ = two_body(en=0.9, beta=0.4, mu=np.inf, spin=(2.0, -1.0), b=0.5, Rj=0.8, mj=2.0)
    r, v, w = pre["r"], pre["v"], pre["w"]
    n = (r[0] - r[1]) / np.linalg.norm(r[0] - r[1])
    vi, _, _, _ = analytic_pair(r[0], r[1], v[0], v[1], w[0], w[1], *pre["R"], *pre["m"], *pre["I"],
                                0.9, 0.4, np.inf)
    dp = pre["m"][0] * (vi - v[0])
    mu_crit = np.linalg.norm(dp - (dp @ n) * n) / abs(dp @ n)
    e, pre, (vi2, vj2, wi2, wj2) = two_body(en=0.9, beta=0.4, mu=factor * mu_crit, spin=(2.0, -1.0),
                                            b=0.5, Rj=0.8, mj=2.0)
    st = e.state()
    np.testing.assert_allclose(st["velocity"], [vi2, vj2], atol=1e-12)
    np.testing.assert_allclose(st["spin"], [wi2, wj2], atol=1e-12)
    zxn = np.array([-n[1], n[0]])
    g0 = v[0] - v[1] - (pre["R"] @ w) * zxn
    g1 = st["velocity"][0] - st["velocity"][1] - (pre["R"] @ st["spin"]) * zxn
    gt0, gt1 = g0 @ zxn, g1 @ zxn
    if sticking:
        assert gt1 == pytest.approx(-0.4 * gt0, abs=1e-12)
    else:
        assert abs(gt1 + 0.4 * gt0) > 1e-3 * abs(gt0)


def test_cell_resort_is_transparent():
    """Internal re-sorting into cell order (used for large N) must not change the physics or the
    particle labelling: same trajectories (to round-off, at short times), same per-particle counts."""
    pos, vel, L = lattice_config(20, 0.3, seed=11)
    rng = np.random.default_rng(0)
    perm = rng.permutation(len(pos))     # scrambled input order: sorting really permutes
    pos, vel = pos[perm], vel[perm]
    n = len(pos)
    kw = dict(normal_restitution=0.95, tangential_restitution=0.3, friction=0.5,
              inertia=np.full(n, 0.125), spin=rng.normal(size=n), heating=(0.2, 0.05, True), seed=4)
    a = make(pos, vel, L, **kw)
    b = make(pos, vel, L, **kw)
    b._resort_every = 100                # re-sort every 100 loop iterations
    b._set(pos, vel, kw["spin"])         # (re-)initialise: sorts into cell order, rebuilds
    assert not np.array_equal(b.ids, np.arange(n))
    sa = a.sample(np.linspace(0, 0.6, 4), particles=[3, 17, 250])
    sb = b.sample(np.linspace(0, 0.6, 4), particles=[3, 17, 250])
    assert b.ist[K.S_ITER] > 500 and a.collisions > 150
    np.testing.assert_allclose(sb["position"], sa["position"], atol=1e-8)
    np.testing.assert_allclose(sb["velocity"], sa["velocity"], atol=1e-8)
    np.testing.assert_array_equal(sb["particle_collisions"], sa["particle_collisions"])
    np.testing.assert_array_equal(sb["image"], sa["image"])
    np.testing.assert_allclose(b.state()["spin"], a.state()["spin"], atol=1e-8)
    np.testing.assert_array_equal(b.particle_collisions, a.particle_collisions)
    assert b.collisions == a.collisions
    assert b.min_gap() > -1e-10


def _brute_candidates(pos, vel, rad, cells, nc, L, periodic):
    """Earliest collision time of every disk with any disk of a neighbouring cell (O(N^2));
    ``periodic`` (2,) bool: the periodic axes."""
    n = len(pos)
    best = np.full(n, np.inf)
    for i in range(n):
        d = np.abs(cells - cells[i])
        d = np.where(periodic, np.minimum(d, nc - d), d)
        near = np.all(d <= 1, axis=1)
        near[i] = False
        # the image of a neighbour is the one next to i's cell: across the periodic edge when
        # the cells are nc - 1 apart (with 3 cells per side both images are within 2 cells)
        dc = cells[i] - cells[near]
        r = pos[i] - pos[near] - np.where(periodic & (np.abs(dc) == nc - 1), L * np.sign(dc), 0.0)
        v = vel[i] - vel[near]
        b = (r * v).sum(1)
        c = (r * r).sum(1) - (rad[i] + rad[near]) ** 2
        a = (v * v).sum(1)
        disc = b * b - a * c
        ok = (b < 0) & (disc >= 0)
        t = np.where(ok, c / (np.sqrt(np.maximum(disc, 0)) - b), np.inf)
        if t.size:
            best[i] = t.min()
    return best


@pytest.mark.parametrize("boundary,n_side,tracer", [("periodic", 12, 0.0), ("periodic", 5, 0.0),
                                                    ("reflecting", 12, 0.0), ("periodic", 14, 2.0),
                                                    ("periodic", 8, 3.2), ("reflecting", 5, 2.7),
                                                    ("channel", 12, 0.0), ("channel", 8, 3.2)])
def test_symmetric_pair_pass_equals_brute_force(boundary, n_side, tracer):
    # (the last two: 3 x 3 periodic cells, where every half shell wraps; 2 x 2 cells with walls)
    # the half-shell pass that predicts every particle at once (start, kicks) finds, for each disk,
    # the earliest collision with a disk of a neighbouring cell -- exactly what N full scans find
    pos, vel, L = lattice_config(n_side, 0.3, seed=n_side)
    rad = np.full(len(pos), R)
    if tracer:
        keep = np.linalg.norm(pos - L / 2, axis=1) > tracer + R + 0.05
        pos, vel, rad = pos[keep], vel[keep], rad[keep]
        pos, vel, rad = np.r_[[[L / 2, L / 2]], pos], np.r_[[[0.3, -0.2]], vel], np.r_[tracer, rad]
    bnd = make_boundary(boundary, L)
    lo, hi = np.array([bnd.admissible_centre(r + 1e-3) for r in rad]).transpose(1, 0, 2)
    pos = np.clip(pos, lo, hi)
    e = Engine(position=pos, velocity=vel, radius=rad, mass=np.ones(len(pos)), box=L,
               boundary=boundary)
    n = e.n
    t, hb_j = np.empty(n), np.empty(n, np.int64)
    work = K.pair_work(n, e.nc)
    K.pair_candidates(e._space, e.ps, e.irec, *work, t, hb_j)
    ref = _brute_candidates(e.ps[:, :2], e.ps[:, 2:4], e.ps[:, 5], e.irec[:, 4:6], e.nc, e.box,
                            bnd.axes)
    assert np.isfinite(ref).sum() > n // 4
    np.testing.assert_allclose(t, ref, rtol=1e-12)
    fin = np.isfinite(ref)
    assert np.all(hb_j[fin] >= 0) and np.all(hb_j[~fin] == -1)


@pytest.mark.parametrize("phi", [0.3, 0.02, 1e-4])
def test_dilute_gases_get_fewer_larger_cells_and_the_same_physics(phi):
    """Cells are at least one contact distance wide and at most ~4 N in all: a dense gas keeps
    cells of one diameter, a dilute one larger cells (a heating kick sorts every cell, so 10⁶
    cells for 100 disks cost 10⁴× a kick's work). The elastic collision rate stays Enskog's."""
    from granxr.simulators.event_driven.engine import CELLS_PER_DISK

    pos, vel, L = lattice_config(10, phi, seed=3)
    n = len(pos)
    e = make(pos, vel, L)
    widest = int(L / (2 * R))  # cells one contact distance wide
    assert widest ** 2 < CELLS_PER_DISK * n if phi == 0.3 else widest ** 2 > 10 * n
    assert e.nc == min(widest, math.isqrt(CELLS_PER_DISK * n)) and e.w >= 2 * R
    if phi == 1e-4:
        return  # ~no collisions to count
    e.run_until(5.0)
    T = float(np.mean(e.state()["velocity"] ** 2))
    c0, t0 = e.collisions, e.time
    e.run_until(t0 + 4000.0 * (0.02 / phi))
    rate = 2 * (e.collisions - c0) / n / (e.time - t0)
    assert rate == pytest.approx(enskog_rate(phi, T), rel=0.05)
