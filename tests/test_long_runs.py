"""Long runs at the cost of short ones: log-spaced frames, the online multiple-tau correlators,
runs without particle frames. Exact checks of the correlator against direct sums over the same
time origins; real runs of both engines in a real catalog."""

from __future__ import annotations

import numpy as np
import pytest

import granxr
from granxr.multitau import MultiTau
from granxr.scene import Run

# one worker runs this file: its module fixtures are made once (pytest-xdist, --dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_long_runs")


def brute_msd(x, origins, k):
    o = origins[origins + k < x.shape[0]]
    return float(np.mean(np.sum((x[o + k] - x[o]) ** 2, -1))), o.size


def test_multitau_is_the_direct_sum_over_the_origins_each_level_holds():
    """Level 0: every origin; level l: positions sampled every m^l samples (the newest of each
    block), velocities averaged over the block: the correlator equals the direct sums over
    exactly those samples, to round-off."""
    rng = np.random.default_rng(7)
    T, N, p, m, dt = 3000, 12, 8, 2, 0.1
    v = rng.normal(size=(T, N, 2))
    for t in range(1, T):
        v[t] = 0.8 * v[t - 1] + 0.6 * v[t]
    x = np.cumsum(v, axis=0) * dt
    types = np.array([1] * 9 + [0] * 3)
    c = MultiTau(types, 2, dt, (T - 1) * dt, points=p, average=m)
    for s in range(0, T, 100):  # blocks of samples: the split does not matter
        c.push(x[s:s + 100], v[s:s + 100])
    lag, msd, vacf, pairs = c.result()
    assert np.all(np.diff(lag) > 0) and lag[0] == 0
    checked = 0
    for i, tau in enumerate(lag):
        steps = int(round(tau / dt))
        level = 0 if steps < p else int(np.floor(np.log(steps / (p // m) + 1e-9) / np.log(m)))
        while steps % m**level or steps // m**level >= p:
            level -= 1
        w = m**level
        k = steps // w
        xs = x[w - 1::w]                       # level-l positions: the newest of each block
        vs = v[: (T // w) * w].reshape(T // w, w, N, 2).mean(1)  # level-l velocities: block means
        for t, sel in ((0, types == 0), (1, types == 1)):
            want, n = brute_msd(xs[:, sel], np.arange(xs.shape[0]), k)
            assert n == pairs[i]
            assert msd[t, i] == pytest.approx(want, rel=1e-12, abs=1e-14)
            o = np.arange(vs.shape[0] - k)
            assert vacf[t, i] == pytest.approx(float(np.mean(np.sum(vs[o + k][:, sel] * vs[o][:, sel], -1))),
                                               rel=1e-10, abs=1e-13)
        checked += 1
    assert checked == lag.size and lag[-1] > 0.25 * (T - 1) * dt   # lags reach the run's length
    # the same samples fed as a kernel feeds them (slot, fill by column, settle), wrapped in a
    # periodic box with image counts: the same sums
    from granxr import multitau as mt

    box = 3.0
    img = np.floor(x / box)
    ck = MultiTau(types, 2, dt, (T - 1) * dt, points=p, average=m)
    ck.push(x - img * box, v, img.astype(np.int32), np.array([box, box]))
    for a, b in zip(ck.result(), (lag, msd, vacf, pairs)):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)
    assert ck.taken == T and mt.due(ck.state) == np.inf


def test_log_frames_are_on_the_sample_grid():
    r = Run(duration=1e4, sample_every=0.05, frames="log", linear_frames=10, frames_per_decade=10)
    k = r.frame_steps
    assert list(k[:11]) == list(range(11)) and k[-1] == 200_000 and np.all(np.diff(k) > 0)
    ratios = k[12:-1] / k[11:-2]
    assert np.allclose(ratios, 10 ** 0.1, rtol=0.06)             # ten a decade
    assert r.n_frames == k.size < 60
    assert Run(duration=1.0, sample_every=0.1).frame_steps.tolist() == list(range(11))


def base(**over):
    s = {"name": "long", "seed": 5, "system": {"box": 16.0, "packing_fraction": 0.3},
         "run": {"equilibrate": 2.0, "duration": 60.0, "sample_every": 0.05}}
    s.update(over)
    return granxr.Scene.model_validate(s)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("long")
    run = {"equilibrate": 2.0, "duration": 60.0, "sample_every": 0.05}
    return {
        "both": granxr.simulate(base(correlators={}), catalog=root),
        "plain": granxr.simulate(base(), catalog=root),
        "log": granxr.simulate(base(run={**run, "frames": "log"}), catalog=root),
        "bare": granxr.simulate(base(run={**run, "record_particles": False}, correlators={}), catalog=root),
        "kb": granxr.simulate(base(run={**run, "frames": "log", "record_particles": False}, correlators={}),
                              catalog=root),
        "ts": granxr.simulate(base(simulator="time-step", correlators={"every": 0.1},
                                   run={**run, "duration": 10.0}), catalog=root),
    }


def test_online_and_frame_estimators_agree(runs):
    ds = runs["both"]
    frames, online = ds.gran.msd(online=False).compute(), ds.gran.msd(online=True).compute()
    lag = online["lag"].values
    short = lag < 16 * 0.05                      # level 0: the same pairs of samples
    np.testing.assert_allclose(online.values[short], frames.sel(lag=lag[short]).values, rtol=1e-10)
    longer = (lag >= 1.0) & (lag <= 20.0)        # the origins each level keeps: statistics only
    rel = online.values[longer] / frames.sel(lag=lag[longer], method="nearest").values - 1
    assert np.max(np.abs(rel)) < 0.05, rel
    c_f, c_o = ds.gran.vacf(online=False).compute(), ds.gran.vacf(online=True).compute()
    np.testing.assert_allclose(c_o.values[short], c_f.sel(lag=lag[short]).values, atol=2e-3)
    # a run without particle frames (the same frame times, so the same trajectory): the same
    # online numbers; with log-spaced frames too, a few kilobytes
    bare = runs["bare"]
    assert "position" not in bare and "velocity" not in bare
    np.testing.assert_allclose(bare.gran.msd().values, online.values, rtol=1e-12)
    kb = runs["kb"]
    assert "position" not in kb and kb.sizes["time"] < 60
    stored = sum(v.nbytes for v in kb.variables.values())
    assert stored < 0.01 * sum(ds[v].nbytes for v in ("position", "velocity", "image"))
    np.testing.assert_allclose(kb.gran.msd().values[1:][short[1:]], online.values[1:][short[1:]], rtol=0.03)
    # D from the online correlators, of this run and of the one without frames: the frames' D on
    # the same window, within its error (24 disks: the estimators' other time origins)
    d_fr = ds.gran.diffusion(t_min=1.0, t_max=10.0, online=False).compute()
    for run in (ds, kb):
        d_on = run.gran.diffusion(t_min=1.0, t_max=10.0, online=True).compute()
        assert abs(float(d_on.D) - float(d_fr.D)) < 2 * float(d_fr.D_err) and np.isnan(float(d_on.D_err))
    assert kb.gran.diffusion().D.attrs["msd_estimator"].startswith("online")  # the default without frames
    assert float(bare.gran.diffusion().D) == pytest.approx(float(ds.gran.diffusion(online=True).D), rel=1e-12)
    with pytest.raises(ValueError, match="no particle frames"):
        kb.gran.v2()
    # the time-step engine feeds the same correlator
    ts = runs["ts"]
    m_ts = ts.gran.msd(online=True).compute()
    assert ts.attrs["correlator_every"] == 0.1 and np.all(np.diff(m_ts.values[1:8]) > 0)


def test_correlators_fed_inside_the_kernel_leave_the_trajectory_alone(runs):
    """The event-driven engine takes the correlator's samples inside its kernel without touching
    the state: the run with [correlators] is bit for bit the run without them."""
    both, plain = runs["both"], runs["plain"]
    assert "msd_online" in both and "msd_online" not in plain
    for name in ("position", "velocity", "image", "collisions"):
        np.testing.assert_array_equal(both[name].values, plain[name].values)
    assert both.attrs["correlator_every"] == 0.05 and int(both["online_pairs"][0]) == 1201


def test_kernel_fed_correlators_survive_the_large_system_resort(tmp_path):
    """N >= 4096: the event-driven engine re-sorts its particles into cell order between kernel
    calls (every 20 N iterations); the correlator's columns follow the particle ids through it."""
    def scene(correlators):
        spec = {"name": "big", "seed": 2, "system": {"box": 104.0, "packing_fraction": 0.3},
                "run": {"equilibrate": 0.5, "duration": 16.0, "sample_every": 0.1}}
        return granxr.Scene.model_validate({**spec, **({"correlators": {}} if correlators else {})})

    a = granxr.simulate(scene(True), catalog=tmp_path)
    b = granxr.simulate(scene(False), catalog=tmp_path)
    assert a.sizes["particle"] >= 4096 and a.attrs["events_total"] > 20 * a.sizes["particle"]  # at least one resort
    np.testing.assert_array_equal(a["position"].values, b["position"].values)
    on, fr = a.gran.msd(online=True).compute(), a.gran.msd(online=False).compute()
    lag = on["lag"].values
    short = (lag > 0) & (lag < 16 * 0.1)
    np.testing.assert_allclose(on.values[short], fr.sel(lag=lag[short]).values, rtol=1e-10)


def test_log_frames_msd_uses_every_pair_of_frames(runs):
    ds = runs["log"]
    t = ds["time"].values
    assert not np.allclose(np.diff(t), np.diff(t)[0]) and ds.sizes["time"] == base(
        run={"equilibrate": 2.0, "duration": 60.0, "sample_every": 0.05, "frames": "log"}).run.n_frames
    m = ds.gran.msd().compute()
    x = (ds["position"] + ds["image"] * ds.attrs["box"]).values
    steps = np.rint(t / 0.05).astype(int)
    for L in (1, 10, 37, 1200):
        i, j = np.nonzero(steps[None, :] - steps[:, None] == L)
        if i.size == 0:
            assert not np.any(np.isclose(m["lag"].values, L * 0.05))
            continue
        want = np.mean(np.sum((x[j] - x[i]) ** 2, -1))
        got = m.sel(lag=L * 0.05, method="nearest")
        assert float(got) == pytest.approx(want, rel=1e-12) and int(got["pairs"]) == i.size
    c = ds.gran.vacf().compute()
    assert float(c.isel(lag=0)) == pytest.approx(1.0) and c["lag"].size == m["lag"].size


@pytest.mark.parametrize("over, match", [
    ({"protocol": {"kind": "escape"}, "tracer": {"radius": 1.0}, "boundary": {"kind": "reflecting"},
      "run": {"duration": 5.0, "sample_every": 0.1, "frames": "log"}}, "run.frames is for protocol.kind = 'stationary'"),
    ({"correlators": {"points": 10, "average": 4}}, "correlators.points must be a multiple"),
    ({"correlators": {"every": 100.0}}, "correlators.every must be <= run.duration"),
])
def test_bad_long_run_options_are_refused(over, match):
    with pytest.raises(ValueError, match=match):
        base(**over)


LEDGER_CASES = {
    "smooth periodic": {},
    "rough, walls": {"collisions": {"normal_restitution": 0.9, "tangential_restitution": 0.4, "friction": 0.3},
                     "boundary": {"kind": "reflecting"}},
    "heated, tracer": {"collisions": {"normal_restitution": 0.8}, "heating": {"eta0_sq": 0.5, "interval": 0.01},
                       "tracer": {"radius": 1.0}},
    "heated rough channel": {"collisions": {"normal_restitution": 0.85, "tangential_restitution": 0.3,
                                            "friction": 0.25},
                             "heating": {"eta0_sq": 0.5, "interval": 0.05, "zero_momentum": False},
                             "boundary": {"kind": "channel"}},
}


@pytest.mark.parametrize("simulator", ["event-driven", "time-step"])
@pytest.mark.parametrize("case", sorted(LEDGER_CASES))
def test_energy_ledger_balances_per_type(case, simulator, tmp_path):
    """Per type: kinetic_energy(t) − kinetic_energy(0) = collision_energy(t) + injected_energy(t)
    to round-off; elastic hard-disk collisions exchange energy between types but conserve it
    (soft contacts hold some of it in their springs at a frame); cooling collisions lose what
    the kicks inject. Time-step frames at step boundaries (sample_every a multiple of dt)."""
    over = LEDGER_CASES[case]
    duration = 6.0 if simulator == "event-driven" else 2.0
    sc = granxr.Scene.model_validate({"name": "ledger", "seed": 2, "simulator": simulator,
                                      "system": {"box": 14.0, "packing_fraction": 0.3},
                                      "run": {"equilibrate": 0.5, "duration": duration, "sample_every": 0.1,
                                              "energy_ledger": True}, **over})
    ds = granxr.simulate(sc, catalog=tmp_path)
    ke, ce, ie = (ds[v].values for v in ("kinetic_energy", "collision_energy", "injected_energy"))
    assert ke.shape == (ds.sizes["time"], ds.sizes["type"]) and ce[0].tolist() == [0.0] * ds.sizes["type"]
    scale = ke.max()
    np.testing.assert_allclose((ke - ke[0]) - ce - ie, 0.0, atol=1e-12 * scale * ds.sizes["time"])
    if "collisions" not in over and simulator == "event-driven":
        assert abs(ce[-1].sum()) < 1e-12 * scale and not ie.any()          # elastic: conserved
    if "heating" in over:
        assert ie[-1].sum() > 0 and ce[-1].sum() < 0                        # kicks in, collisions out
    else:
        assert not ie.any()
    assert ds["kinetic_energy"].attrs["dimensionality"] == "mass*length^2/time^2"


def test_no_ledger_no_ledger_variables(tmp_path):
    ds = granxr.simulate(base(), catalog=tmp_path)
    assert not {"kinetic_energy", "collision_energy", "injected_energy", "msd_online", "type"} & set(ds.variables)


def test_a_correlators_section_with_defaults_is_its_own_run(tmp_path):
    """``[correlators]`` with every field at its default still asks for the correlators: another
    run key than the scene without it (a default-only ``[collisions]`` is elastic smooth disks,
    the same physics as none, and keeps the key)."""
    plain, corr = base(), base(correlators={})
    assert plain.key != corr.key and base(collisions={}).key == plain.key
    granxr.simulate(plain, catalog=tmp_path)
    assert "msd_online" in granxr.simulate(corr, catalog=tmp_path)
