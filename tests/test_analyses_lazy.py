"""Lazy (dask, Zarr) analyses: nothing computed while building, results equal to eager ones."""

from __future__ import annotations

import dask
import granxr.analyses as A
import numpy as np
import pytest
import xarray as xr
from granxr.analyses import testing

# one worker runs this file: its module fixtures are made once (pytest-xdist, --dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_analyses_lazy")


def _no_compute(*args, **kwargs):
    raise AssertionError("an analysis computed dask data while building its result")


def _run(seed, L=8.0, T=120, N=30, boundary="periodic"):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(T, N, 2))
    u = rng.uniform(0, L, (1, N, 2)) + np.cumsum(v, 0) * 0.2
    image = np.floor(u / L).astype(np.int32)
    pos = u - image * L
    sp = ["s"] + ["b"] * (N - 1)
    ds = testing.stationary(pos, v, image=image if boundary == "periodic" else None, dt=0.1, box=L,
                            boundary=boundary, species=sp, collisions=np.arange(T) * 5, seed=seed)
    return ds


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("zarr") / "run.zarr"
    ds = _run(0)
    c = ds.chunk({"particle": 8, "time": 40})  # time chunked on disk: analyses rechunk
    c.assign_coords(species=ds["species"]).to_zarr(path, zarr_format=3, consolidated=False)
    return ds, path


ANALYSES = {
    "msd": lambda d: A.msd(d),
    "msd_s": lambda d: A.msd(d, species="s"),
    "msd_pp": lambda d: A.msd(d, per_particle=True),
    "vacf": lambda d: A.vacf(d),
    "vacf_integral": lambda d: A.vacf_integral(A.vacf(d)),
    "relaxation_time": lambda d: A.relaxation_time(d),
    "diffusion": lambda d: A.diffusion(d, n_blocks=3),
    "diffusion_s": lambda d: A.diffusion(d, species="s", n_blocks=4),  # one tracer: time blocks
    "v2": lambda d: A.v2(d, species="b"),
    "inertia": lambda d: A.inertia(d),
    "diffusion_tensor": lambda d: A.diffusion_tensor(d, dt=0.2),
    "angular_momentum": lambda d: A.angular_momentum(d),
    "collision_frequency": lambda d: A.collision_frequency(d),
}


def _assert_equal(lazy, eager, rtol=1e-12):
    if isinstance(eager, xr.Dataset):
        for k in eager.data_vars:
            _assert_equal(lazy[k], eager[k], rtol)
        return
    assert lazy.dims == eager.dims
    if np.all(np.isnan(eager.values)):
        assert np.all(np.isnan(lazy.values))
        return
    np.testing.assert_allclose(lazy.values, eager.values, rtol=rtol, atol=rtol * np.nanmax(np.abs(eager.values)))


@pytest.mark.parametrize("name", sorted(ANALYSES))
def test_zarr_lazy_equals_eager(store, name):
    eager_ds, path = store
    lazy_ds = xr.open_zarr(path, consolidated=False)
    assert lazy_ds["position"].chunks is not None
    f = ANALYSES[name]
    with dask.config.set(scheduler=_no_compute):
        lazy = f(lazy_ds)
    objs = lazy.data_vars.values() if isinstance(lazy, xr.Dataset) else [lazy]
    assert any(v.chunks is not None for v in objs), "result is not dask-backed"
    _assert_equal(lazy.compute(scheduler="sync"), f(eager_ds))


def _sweep():
    runs = [[_run(10 * i + j, L=L, boundary=b) for j, L in enumerate([6.0, 8.0, 10.0])]
            for i, b in enumerate(["periodic", "reflecting"])]
    # reflecting runs have no image: concat fills NaN, the unwrapping counts it as 0
    rows = [xr.concat(r, "box", coords="minimal", compat="override", join="outer")
            .assign_coords(box=[6.0, 8.0, 10.0]) for r in runs]
    sw = xr.concat(rows, "boundary", coords="minimal", compat="override", join="outer")
    return sw.assign_coords(boundary=["periodic", "reflecting"])


def test_sweep_msd_lazy_dims_and_values():
    sw = _sweep()
    lazy = sw.chunk({"boundary": 1, "box": 1, "particle": 10})
    with dask.config.set(scheduler=_no_compute):
        m = A.msd(lazy)
        d = A.diffusion(lazy)
    assert m.dims == ("boundary", "box", "lag") and m.chunks is not None
    assert d["D"].dims == ("boundary", "box")
    got = m.compute(scheduler="sync")
    for b in ["periodic", "reflecting"]:
        for L in [6.0, 8.0, 10.0]:
            one = sw.sel(boundary=b, box=L)
            if b == "reflecting":
                one = one.drop_vars("image")
            one.attrs["box"] = L
            np.testing.assert_allclose(got.sel(boundary=b, box=L).values, A.msd(one).values, rtol=1e-12, atol=1e-12)


def test_distributed_cluster_matches_eager(store):
    distributed = pytest.importorskip("distributed")
    eager_ds, path = store
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster):
        lazy_ds = xr.open_zarr(path, consolidated=False)
        m, c = dask.compute(A.msd(lazy_ds), A.vacf(lazy_ds))
    np.testing.assert_allclose(m.values, A.msd(eager_ds).values, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(c.values, A.vacf(eager_ds).values, rtol=1e-12, atol=1e-12)


def test_escape_lazy_equals_eager(tmp_path):
    rng = np.random.default_rng(5)
    J, T, dt, g = 60, 150, 0.05, 2.0
    a = np.exp(-g * dt)
    v = np.empty((J, T, 2))
    v[:, 0] = 3.0 * rng.normal(size=(J, 2))
    for t in range(1, T):
        v[:, t] = a * v[:, t - 1] + np.sqrt(0.5 * (1 - a * a)) * rng.normal(size=(J, 2))
    pos = 20.0 + np.concatenate([np.zeros((J, 1, 2)), np.cumsum(v[:, 1:] * dt, 1)], 1)
    ef = rng.integers(80, T + 1, J)
    for j, f in enumerate(ef):
        pos[j, f:] = np.nan
        v[j, f:] = np.nan
    ds = testing.escape(pos, v, np.where(ef < T, ef * dt, np.nan), dt=dt, box=40.0)
    ds.chunk({"trajectory": 16}).to_zarr(tmp_path / "esc.zarr", zarr_format=3, consolidated=False)
    lazy_ds = xr.open_zarr(tmp_path / "esc.zarr", consolidated=False)
    fs = {
        "msd": lambda d: A.msd(d), "msd_all": lambda d: A.msd(d, all_data=True),
        "vacf": lambda d: A.vacf(d), "v2": lambda d: A.v2(d),
        "fit": lambda d: A.langevin_fit(A.v2(d, all_data=True)),
        "diffusion": lambda d: A.diffusion(d, n_blocks=4),
        "collisions": lambda d: A.collision_frequency(d),
    }
    for name, f in fs.items():
        with dask.config.set(scheduler=_no_compute):
            lazy = f(lazy_ds)
        # a nonlinear least-squares fit amplifies the 1e-16 summation-order differences
        _assert_equal(lazy.compute(scheduler="sync"), f(ds), rtol=1e-7 if name == "fit" else 1e-12)


def test_catalog_like_sweep_with_different_particle_counts():
    """Runs of different N stacked like Catalog.open_sweep (outer join, image filled with 0,
    species with ""): the padded particles are masked, species selection works per run."""
    runs = [_run(40, L=6.0, N=20), _run(41, L=9.0, N=30)]
    grid = [r.assign_coords(run_key=f"k{i}") for i, r in enumerate(runs)]
    sw = xr.combine_nested(grid, concat_dim=["box"], join="outer", combine_attrs="drop_conflicts",
                           data_vars="all", coords="different", compat="no_conflicts",
                           fill_value={"species": "", "image": 0})
    sw = sw.assign_coords(box=[6.0, 9.0]).transpose("box", ...)
    assert "box" not in sw.attrs and sw["species"].dims == ("box", "particle")
    lazy = sw.chunk({"particle": 8})
    for f in (lambda d: A.msd(d), lambda d: A.msd(d, species="b"), lambda d: A.vacf(d, species="b"),
              lambda d: A.v2(d, species="b")):
        got = f(lazy).compute()
        for i, L in enumerate([6.0, 9.0]):
            np.testing.assert_allclose(got.sel(box=L).values, f(runs[i]).values, rtol=1e-11, atol=1e-12)
    I = A.inertia(lazy).compute()
    np.testing.assert_allclose(I["trace"].sel(box=9.0).values, A.inertia(runs[1])["trace"].values, rtol=1e-12)


def test_blocks_are_read_where_they_are_computed(tmp_path):
    """On a multi-process cluster each kernel task reads its own position and image blocks:
    no input block crosses between workers (fused reads, granxr.analyses._common.fuse_inputs),
    the graph holds one task per block and one per run (fuse_chains), and the results equal the
    eager ones."""
    from granxr.cluster import local_cluster

    runs, paths = [], []
    for i, L in enumerate((6.0, 8.0, 10.0, 12.0)):
        ds = _run(10 + i, L=L, T=400, N=64).drop_vars("species")
        p = tmp_path / f"r{i}.zarr"
        enc = {k: {"chunks": (100, 32, 2) if ds[k].ndim == 3 else (32,)}  # time chunked
               for k in ds.variables if "particle" in ds[k].dims and k != "particle"}
        ds.to_zarr(p, encoding=enc, zarr_format=3, consolidated=False)
        runs.append(ds)
        paths.append(p)

    def sweep():
        lazy = [xr.open_zarr(p, chunks={"time": -1, "particle": 32}, consolidated=False) for p in paths]
        return xr.concat(lazy, "box", coords="minimal", compat="override").assign_coords(
            box=[6.0, 8.0, 10.0, 12.0])

    from dask._task_spec import Alias

    graph = dict(dask.optimize(A.msd(sweep()).data)[0].__dask_graph__())
    assert not [k for k in graph if "open_dataset" in str(k)], "store reads left as separate tasks"
    n_blocks, n_runs = 4 * 2, 4
    roots = [k for k, t in graph.items() if not t.dependencies]
    assert len(roots) == n_blocks, "each kernel task (with its reads and block sum) is one root"
    # one finishing task per run, fused with its block reduction (fuse_chains): no alias left
    assert len(graph) == n_blocks + n_runs and not [t for t in graph.values() if isinstance(t, Alias)]

    def incoming(dask_worker):
        return sum(e.get("total", 0) for e in dask_worker.transfer_incoming_log)

    def setup(dask_worker):  # what local_cluster promises its workers
        import os

        import zarr
        return (dask_worker.state.nthreads, zarr.config.get("threading.max_workers"),
                os.environ.get("MALLOC_MMAP_THRESHOLD_"), os.environ.get("MALLOC_TRIM_THRESHOLD_"),
                dask.config.get("distributed.worker.profile.enabled"))

    with local_cluster(2) as client:
        assert list(client.run(setup).values()) == [(1, 1, str(32 << 20), str(256 << 20), False)] * 2
        before = sum(client.run(incoming).values())
        m, c = dask.compute(A.msd(sweep()), A.vacf(sweep()))
        moved = sum(client.run(incoming).values()) - before
    block_bytes = 400 * 32 * 2 * (8 + 4)  # one block of positions and image counts
    assert moved < block_bytes, f"{moved} bytes moved between workers"
    for i, ds in enumerate(runs):
        np.testing.assert_allclose(m.isel(box=i).values, A.msd(ds).values, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(c.isel(box=i).values, A.vacf(ds).values, rtol=1e-12, atol=1e-12)


@pytest.mark.filterwarnings("ignore:The specified chunks separate the stored chunks")
@pytest.mark.parametrize("compress", [False, True])
def test_direct_zarr_reads_equal_zarr_reads(tmp_path, compress):
    """analyses._zarr_direct reads every block (mapped whole chunks, partial chunks, edge chunks,
    zstd chunks, missing chunks) exactly as zarr does, and msd from the store is unchanged. The
    particle blocks of time-contiguous chunks, the last (4 of 8 particles) too, are mapped."""
    from granxr.analyses import _zarr_direct as Z
    from zarr.codecs import ZstdCodec

    ds = _run(3, T=150, N=44)
    ds["position"][:, 16:24] = np.nan  # a chunk of fill values: zarr writes no file for it
    path = tmp_path / "run.zarr"
    enc = {v: {"chunks": (64, 8, 2)} for v in ("position", "image")}
    for v in enc:
        enc[v]["compressors"] = (ZstdCodec(),) if compress else ()
    ds.to_zarr(path, zarr_format=3, consolidated=False, encoding=enc)
    for chunks in ({"time": -1, "particle": 8}, {"time": 64, "particle": 8}, {"time": 50, "particle": 12}, {}):
        lazy = xr.open_zarr(path, chunks=chunks, consolidated=False)
        for v in ("position", "image"):
            fast = Z.direct(lazy[v])
            graph = dict(fast.data.__dask_graph__())
            assert any(getattr(t, "func", None) is Z.read for t in graph.values()), (v, chunks)
            np.testing.assert_array_equal(fast.values, lazy[v].values)
            with dask.config.set(scheduler="sync"):
                np.testing.assert_array_equal(fast.data.compute(), ds[v].values)
            if chunks == {"time": -1, "particle": 8} and not compress:
                info = next(t.args[0].value for t in graph.values() if getattr(t, "func", None) is Z.read)
                for p0 in (8, 40):  # a whole block, then the array's last, partial one
                    key = (slice(0, 150), slice(p0, min(p0 + 8, 44)), slice(0, 2))
                    block = Z._read(info, key)
                    assert not block.flags.writeable, p0  # the mapped files, not a copy
                    np.testing.assert_array_equal(block, ds[v].values[key])
    lazy = xr.open_zarr(path, chunks={"time": -1, "particle": 8}, consolidated=False)
    ref = A.msd(ds.compute()).values
    np.testing.assert_allclose(A.msd(lazy).values, ref, rtol=1e-12, equal_nan=True)
