"""Bulk escapes (granxr.analyses.bulk): every disk in the centre of a stationary walled run as a
released tracer. Exact checks on synthetic walkers (exit frames, censoring, the MSD of known
D), then the paper's single-tracer escape protocol against the bulk estimator on a small box:
the same MSD within errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

import granxr
import granxr.analyses as A
from granxr import schema
from granxr.analyses import testing
from granxr.scene import Scene

# one worker runs this file: its module fixtures are made once (pytest-xdist, --dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_bulk")


def walkers(T=4000, N=400, L=40.0, D=0.5, dt=0.05, seed=3, boundary="reflecting"):
    """Independent Brownian walkers reflected at the walls [R, L − R], R = 0.5."""
    rng = np.random.default_rng(seed)
    x = np.empty((T, N, 2))
    x[0] = rng.uniform(0.5, L - 0.5, (N, 2))
    steps = rng.normal(scale=np.sqrt(2 * D * dt), size=(T - 1, N, 2))
    for k in range(1, T):
        y = x[k - 1] + steps[k - 1]
        y = np.where(y < 0.5, 1.0 - y, y)
        x[k] = np.where(y > L - 0.5, 2 * (L - 0.5) - y, y)
    return testing.stationary(x, dt=dt, box=L, boundary=boundary, seed=seed)


def test_walkers_give_their_msd_and_exact_exit_frames():
    ds = walkers(N=2000)  # ~1200 trajectories: the MSD to ~3 % a lag
    b = A.bulk_escapes(ds, region=4.0, margin=1.0, follow=20.0, origin_every=10.0)
    schema.validate(b)
    assert b.attrs["protocol"] == "escape" and b.sizes["trajectory"] > 1000
    x = ds.position.values
    L, dt = 40.0, 0.05
    for j in np.random.default_rng(0).choice(b.sizes["trajectory"], 40, replace=False):
        p, s = int(b.disk[j]), int(round(float(b.origin_time[j]) / dt))
        assert np.hypot(*(x[s, p] - L / 2)) < 4.0
        gap = np.minimum(x[s:s + 401, p], L - x[s:s + 401, p]).min(1) - 0.5
        out = np.flatnonzero(gap <= 1.0)
        e = float(b.exit_time[j])
        if out.size:
            assert e == pytest.approx(out[0] * dt)
            assert np.isnan(b.tracer_position.values[j, out[0]]).all()
            assert np.isfinite(b.tracer_position.values[j, out[0] - 1]).all()
        else:
            assert np.isnan(e) and np.isfinite(b.tracer_position.values[j]).all()
    msd = A.msd(b, all_data=True)
    t = msd["lag"].values
    early = (t > 0) & (t <= 5.0)  # far from the walls: 4 D t
    np.testing.assert_allclose(msd.values[early], 4 * 0.5 * t[early], rtol=0.1)
    D = A.diffusion(b, 1.0, 4.0)
    assert float(D["D"]) == pytest.approx(0.5, rel=0.1)


def test_periodic_runs_and_bad_windows_are_refused():
    with pytest.raises(ValueError, match="needs walls"):
        A.bulk_escapes(walkers(T=50, N=10, boundary="periodic"))
    with pytest.raises(ValueError, match="longer than the run"):
        A.bulk_escapes(walkers(T=50, N=10), follow=10.0)
    with pytest.raises(ValueError, match="no disk in the central disc"):
        A.bulk_escapes(walkers(T=50, N=1), region=0.01, follow=1.0)


def test_a_channel_escapes_only_through_its_walls():
    """The same walkers read as a channel (x periodic) and as a reflecting box: the channel's
    exits are those through the y walls only, a subset of the box's."""
    box = walkers(T=400, N=300, L=10.0)
    channel = box.assign_attrs(boundary="channel").assign(image=xr.zeros_like(box.position, dtype=np.int32))
    kw = dict(region=4.5, margin=0.3, follow=5.0)
    a, b = A.bulk_escapes(box, **kw), A.bulk_escapes(channel, **kw)
    assert b.sizes["trajectory"] >= a.sizes["trajectory"]  # near an x wall a disk starts out of the box only
    x = box.position.values
    ea = {(int(d), float(t)): e for d, t, e in zip(a.disk.values, a.origin_time.values, a.exit_time.values)}
    eb = b.exit_time.values
    shared = [(int(d), float(t)) in ea for d, t in zip(b.disk.values, b.origin_time.values)]
    out_a = sum(np.isfinite(e) for e in ea.values())
    assert 0 < np.isfinite(eb[shared]).sum() < out_a
    for d, t, e in zip(b.disk.values[shared], b.origin_time.values[shared], eb[shared]):
        if np.isfinite(e):
            assert np.isfinite(ea[(int(d), float(t))]) and ea[(int(d), float(t))] <= e
    for j in np.flatnonzero(np.isfinite(eb)):
        k = int(round((float(b.origin_time[j]) + eb[j]) / 0.05))
        y = x[k, int(b.disk[j]), 1]
        assert min(y, 10.0 - y) - 0.5 <= 0.3


@pytest.fixture(scope="module")
def small_box(tmp_path_factory):
    """Three seeds of a stationary reflecting gas and four of the escape protocol (1200
    releases) with a tracer of the bath's size and mass (the paper's elastic state, a box of 16
    diameters)."""
    cat = tmp_path_factory.mktemp("bulk")
    base = Scene.from_toml("catalog/scenes/reflecting-L60.toml").with_overrides(
        {"system.box": 16.0, "run.equilibrate": 5.0, "run.sample_every": 0.05})
    stat = [granxr.simulate(base.with_overrides({"seed": 10 + k, "run.duration": 120.0}), catalog=cat)
            for k in range(3)]
    esc = [granxr.simulate(base.with_overrides({
        "seed": 40 + k, "run.duration": 3.0, "tracer.radius": 0.5, "protocol.kind": "escape",
        "protocol.trajectories": 300, "protocol.decorrelate": 2.0}), catalog=cat) for k in range(4)]
    return stat, esc


def test_bulk_escapes_give_the_single_tracer_msd(small_box):
    """t = 1 .. 1.5, below (almost) every exit: the bulk MSD equals the escape protocol's (errors
    over its 1200 releases; |Δr|² is heavy-tailed, so a few hundred releases scatter by ~10 %)
    within 3 combined standard errors, and it gets there with far less simulated time.
    The bulk error is from 12 blocks of origins (4 per run, ~29 time units each): every disk in
    the region at one time shares the region's density fluctuation, so the disks are not
    independent samples, and a spread of 3 run means (2 degrees of freedom) is no error bar.
    (Measured: 6.47 ± 0.20 bulk against 6.76 ± 0.19 released, 1.0 σ, from 375 against 6000
    time units of simulation: per unit of simulated time the bulk error is 3.7x smaller.)"""
    stat, esc = small_box
    window = (1.0, 1.5)
    blocks = []
    for ds in stat:
        b = ds.gran.bulk_escapes(region=1.5, margin=0.0, follow=3.0, origin_every=1.0)
        assert not np.any(b.exit_time.values <= window[1])  # NaN: still in after follow
        o = b.origin_time.values
        edges = np.linspace(o.min(), o.max() + 1e-9, 5)
        for lo, hi in zip(edges[:-1], edges[1:]):
            part = b.isel(trajectory=np.flatnonzero((o >= lo) & (o < hi)))
            blocks.append(float(A.msd(part).sel(lag=slice(*window)).mean()))
    blocks = np.array(blocks)
    b_mean, b_err = blocks.mean(), blocks.std(ddof=1) / np.sqrt(blocks.size)
    per = []
    for ds in esc:
        d2 = ((ds.tracer_position - ds.tracer_position.isel(time=0)) ** 2).sum("spatial")
        per.append(d2.sel(time=slice(*window)).mean("time").values)
    per = np.concatenate(per)
    assert np.isfinite(per).mean() > 0.98  # releases that left before the window end are few
    per = per[np.isfinite(per)]
    e_mean, e_err = per.mean(), per.std(ddof=1) / np.sqrt(per.size)
    assert abs(b_mean - e_mean) < 3 * np.hypot(b_err, e_err), (b_mean, b_err, e_mean, e_err)
    # simulated time: equilibration + run per seed; decorrelation + flight per release
    sc = [json.loads(ds.attrs["scene"]) for ds in stat + esc]
    t_bulk = sum(s["run"]["equilibrate"] + s["run"]["duration"] for s in sc[:len(stat)])
    t_esc = sum(s["protocol"]["trajectories"] * (s["protocol"]["decorrelate"] + s["run"]["duration"])
                for s in sc[len(stat):])
    assert 2 * b_err * np.sqrt(t_bulk) < e_err * np.sqrt(t_esc), (b_err, t_bulk, e_err, t_esc)


def test_online_bulk_escapes_equal_the_frames(tmp_path):
    """``correlators.bulk_follow``: the kernel's online bulk escapes give, lag by lag, the MSD,
    the disks followed and the exits of :func:`bulk_escapes` on the same run's frames (taken at
    the correlator samples), with overlapping origins; and a few exits happen."""
    base = Scene.from_toml("catalog/scenes/reflecting-L60.toml").with_overrides(
        {"system.box": 12.0, "run.equilibrate": 2.0, "run.sample_every": 0.05, "run.duration": 30.0,
         "correlators.every": 0.05, "correlators.bulk_follow": 3.0, "correlators.bulk_region": 2.0,
         "correlators.bulk_margin": 0.5, "correlators.bulk_origin_every": 1.0})
    ds = granxr.simulate(base, catalog=tmp_path).load()
    schema.validate(ds)
    b = A.bulk_escapes(ds, region=2.0, margin=0.5, follow=3.0, origin_every=1.0)
    d2 = ((b.tracer_position - b.tracer_position.isel(time=0)) ** 2).sum("spatial", skipna=False).values  # (J, F)
    count = np.isfinite(d2).sum(0)
    online = ds.bulk_msd.sel(type="b").values
    np.testing.assert_array_equal(ds.bulk_count.sel(type="b").values, count)
    np.testing.assert_allclose(online, np.nanmean(d2, 0), rtol=1e-10, atol=1e-12)
    exits = np.bincount(np.rint(b.exit_time.values[np.isfinite(b.exit_time.values)] / 0.05).astype(int),
                        minlength=count.size)
    np.testing.assert_array_equal(ds.bulk_exits.sel(type="b").values, exits)
    assert exits.sum() > 0 and count[0] > 100
    assert ds.attrs["bulk_region"] == 2.0 and ds.attrs["bulk_origin_every"] == 1.0
    assert ds.attrs["bulk_origins"] == b.attrs["bulk_origins"] == 28
    on, fr = ds.gran.bulk_diffusion(1.0, 2.0), A.bulk_diffusion(b, 1.0, 2.0)
    assert float(on.D) == pytest.approx(float(fr.D), rel=1e-9)
    assert int(on.trajectories) == int(fr.trajectories) == count[0]
    assert float(on.exited_fraction) == pytest.approx(float(fr.exited_fraction))
    assert 0 < float(on.exited_fraction) < 0.2


def test_bulk_diffusion_of_walkers_with_known_D():
    """Walkers with D = 0.5: the line through the bulk MSD on [1, 4] gives D within 5 %; the
    exited fraction counts the trajectories at a wall by t_max; a window past the followed
    time is refused."""
    b = A.bulk_escapes(walkers(N=2000), region=4.0, margin=1.0, follow=20.0, origin_every=10.0)
    r = A.bulk_diffusion(b, 1.0, 4.0)
    assert float(r.D) == pytest.approx(0.5, rel=0.05)
    e = b.exit_time.values
    assert float(r.exited_fraction) == pytest.approx(np.mean(np.isfinite(e) & (e <= 4.0)))
    with pytest.raises(ValueError, match="past the followed time"):
        A.bulk_diffusion(b, 1.0, 30.0)


def test_bulk_fields_are_refused_where_nothing_reads_them():
    base = Scene.from_toml("catalog/scenes/reflecting-L60.toml")
    with pytest.raises(ValueError, match="correlators.bulk_region is read only with correlators.bulk_follow"):
        base.with_overrides({"correlators.bulk_region": 2.0})
    with pytest.raises(ValueError, match="correlators.bulk_follow is for walled boundaries"):
        base.with_overrides({"correlators.bulk_follow": 2.0, "boundary.kind": "periodic"})
    with pytest.raises(ValueError, match=r"correlators.bulk_region must be < system.box / 2"):
        base.with_overrides({"correlators.bulk_follow": 2.0, "correlators.bulk_region": 40.0})
