"""Catalog: streaming writes to real Zarr v3 stores, atomic completion, index/search, lazy
open and sweeps, DataTree browsing, broken stores, schema validation."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import dask.array as da
import numpy as np
import pytest
import xarray as xr

import granxr
from granxr import schema
from granxr.catalog import Catalog
from granxr.plugins import Simulator
from granxr.scene import Scene


class Ballistic(Simulator):
    """Free flight through a periodic or walled box, exactly: a real plugin for catalog tests."""

    name = "ballistic"
    description = "free particles (test plugin)"
    version = "1"
    supports = frozenset({"collisions", "periodic", "walls"})
    records = frozenset({"position", "velocity", "image", "radius", "mass", "collisions"})
    delay = 0.0

    def run(self, scene, writer):
        n = scene.n_particles
        rng = np.random.default_rng(scene.seed)
        L = scene.system.box
        r0 = rng.random((n, 2)) * L
        v = rng.standard_normal((n, 2))
        writer.write_static(particle=np.arange(n), spatial=np.array(["x", "y"]),
                            species=np.full(n, "b"), radius=np.full(n, scene.system.radius),
                            mass=np.full(n, scene.mass_of(scene.system.radius)))
        times = np.arange(scene.run.n_frames) * scene.run.sample_every
        for start in range(0, len(times), 7):
            t = times[start:start + 7]
            raw = r0[None] + v[None] * t[:, None, None]
            frame = dict(time=t, position=np.mod(raw, L), velocity=np.broadcast_to(v, raw.shape),
                         collisions=np.zeros(len(t), np.int64))
            if scene.boundary.kind == "periodic":
                frame["image"] = np.floor(raw / L).astype(np.int32)
            writer.append("time", **frame)
            if self.delay:
                time.sleep(self.delay)


def scene(**over):
    d = {"name": "t", "simulator": "ballistic",
         "system": {"box": 10.0, "n_particles": 40, "radius": 0.25},
         "run": {"duration": 5.0, "sample_every": 0.05}}
    s = Scene.model_validate(d)
    return s.with_overrides(over) if over else s


def write(cat, s, sim=None):
    sim = sim or Ballistic()
    with cat.writer(s, sim) as w:
        sim.run(s, w)
    return cat.open(s.key)


def test_write_open_lazy_and_valid(tmp_path):
    cat = Catalog(tmp_path)
    s = scene()
    ds = write(cat, s)
    schema.validate(ds)
    assert isinstance(ds.position.data, da.Array)           # lazy
    assert ds.sizes == {"time": 101, "particle": 40, "spatial": 2}
    assert ds.attrs["complete"] and ds.attrs["seed"] == s.seed
    assert json.loads(ds.attrs["scene"]) == s.canonical()
    assert {"numpy", "numba", "xarray", "zarr", "granxr"} <= set(json.loads(ds.attrs["versions"]))
    # exact content survives the chunked, appended write
    unwrapped = ds.position + ds.image * s.system.box
    v = ds.velocity.isel(time=0)
    np.testing.assert_allclose((unwrapped.isel(time=-1) - unwrapped.isel(time=0)).values,
                               (v * 5.0).values, rtol=1e-10, atol=1e-10)
    # a real zarr v3 store
    meta = json.loads((cat.path_of(s.key) / "zarr.json").read_text())
    assert meta["zarr_format"] == 3
    assert not list((tmp_path / ".tmp").glob("*"))


def test_chunks_suit_analyses(tmp_path, monkeypatch):
    import granxr.catalog.store as c  # the writer reads its chunk size there

    monkeypatch.setattr(c, "BUFFER_BYTES", 4096)  # force several appended chunks
    cat = Catalog(tmp_path)
    s = scene(**{"system.n_particles": 300})
    ds = write(cat, s)
    import zarr

    stored = zarr.open_group(cat.path_of(s.key), mode="r")["position"]
    assert stored.chunks[0] < 101 and stored.chunks[1] == c.PARTICLE_CHUNK      # appended in chunks
    assert stored.compressors == ()                                              # floats: no codec cost
    assert ds.position.chunksizes["time"] == (101,)                              # opened: time whole
    assert max(ds.position.chunksizes["particle"]) == c.PARTICLE_CHUNK
    full = xr.open_zarr(cat.path_of(s.key), consolidated=False).position.values
    assert np.isfinite(full).all() and full.shape == (101, 300, 2)


def test_index_search_and_broken(tmp_path):
    cat = Catalog(tmp_path)
    for L in (10.0, 12.0):
        for kind in ("periodic", "reflecting"):
            write(cat, scene(**{"system.box": L, "boundary.kind": kind}))
    idx = cat.index
    assert len(idx) == 4 and {"key", "simulator", "box", "boundary", "wall_time_s", "created"} <= set(idx.columns)
    assert len(cat.search(boundary="periodic")) == 2
    assert len(cat.search(boundary="periodic", box=12)) == 1
    assert len(cat.search(box=[10, 12])) == 4
    # ranges, missing fields, pandas queries
    assert len(cat.search(box=(11, 20))) == 2 and len(cat.search(box=(None, 10.5))) == 2
    assert len(cat.search(box=(10, 12), boundary="reflecting")) == 2
    assert len(cat.search(tracer_radius=None)) == 4 and len(cat.search(tracer_radius=1.0)) == 0
    assert len(cat.search(query="box > 11 and boundary == 'periodic'")) == 1
    with pytest.raises(ValueError, match="catalog query"):
        cat.search(query="nonsense_column > 1")
    with pytest.raises(ValueError, match="unknown catalog field"):
        cat.search(boxx=1)
    # a damaged store is listed as broken and does not break the index
    bad = cat.runs_dir / "deadbeefdeadbeef.zarr"
    bad.mkdir()
    (bad / "zarr.json").write_text("{not json")
    assert len(cat.index) == 4
    assert list(cat.broken["key"]) == ["deadbeefdeadbeef"]
    html = cat._repr_html_()
    assert "broken" in html and "<table" in html
    # the notebook view shows what differs between the runs, not columns of None
    head = html.split("<thead>")[1].split("</thead>")[0]
    assert "<th>box</th>" in head and "<th>boundary</th>" in head
    assert "tracer_radius" not in head and "normal_restitution" not in head


def test_failed_run_leaves_nothing(tmp_path):
    class Exploding(Ballistic):
        def run(self, scene, writer):
            super().run(scene, writer)
            raise RuntimeError("boom")

    cat = Catalog(tmp_path)
    s = scene()
    with pytest.raises(RuntimeError):
        write(cat, s, Exploding())
    assert len(cat.index) == 0 and not cat.is_complete(s.key)
    assert not list((tmp_path / ".tmp").glob("*"))


KILL_SCRIPT = textwrap.dedent("""
    import signal, sys, time
    signal.signal(signal.SIGINT, signal.default_int_handler)  # Ctrl-C, even when started in the background
    sys.path.insert(0, {tests!r})
    import granxr.catalog
    from granxr.catalog import Catalog
    granxr.catalog.store.BUFFER_BYTES = 4096   # append a chunk every few frames
    import importlib.util
    spec = importlib.util.spec_from_file_location("tc", {this!r})
    tc = importlib.util.module_from_spec(spec); spec.loader.exec_module(tc)
    sim = tc.Ballistic(); sim.delay = 0.2
    s = tc.scene(**{{"run.duration": 200.0}})
    cat = Catalog({root!r})
    print("START", flush=True)
    with cat.writer(s, sim) as w:
        sim.run(s, w)
""")


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["SIGKILL", "SIGINT"])
def test_interrupted_run_never_appears_complete(tmp_path, sig):
    cat = Catalog(tmp_path)
    other = write(cat, scene(seed=5))
    before = other.position.values.copy()
    script = KILL_SCRIPT.format(tests=str(Path(__file__).parent), this=__file__, root=str(tmp_path))
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "START"
    deadline = time.time() + 60
    while time.time() < deadline and not list((tmp_path / ".tmp").glob("*/zarr.json")):
        time.sleep(0.05)
    time.sleep(0.5)  # mid-write
    proc.send_signal(sig)
    proc.wait(timeout=60)
    assert proc.returncode != 0
    assert list(cat.index["key"]) == [scene(seed=5).key]       # only the other, complete run
    assert len(cat.broken) == 0
    np.testing.assert_array_equal(cat.open(scene(seed=5).key).position.values, before)
    if sig == signal.SIGINT:      # clean abort removes its temporary store
        assert not list((tmp_path / ".tmp").glob("*"))
    cat.clean()
    assert not list((tmp_path / ".tmp").glob("*"))


def test_open_sweep_stacks_lazily(tmp_path):
    cat = Catalog(tmp_path)
    boxes = [10.0, 12.0, 14.0]
    for L in boxes:
        for kind in ("periodic", "reflecting"):
            n = int(4 * L)  # runs of different sizes: outer join pads with NaN
            write(cat, scene(**{"system.box": L, "boundary.kind": kind, "system.n_particles": n}))
    sw = cat.open_sweep(boundary=["periodic", "reflecting"], box=boxes)
    assert sw.position.dims == ("boundary", "box", "time", "particle", "spatial")
    assert isinstance(sw.position.data, da.Array)
    assert list(sw.boundary.values) == ["periodic", "reflecting"] and list(sw.box.values) == boxes
    assert sw.sizes["particle"] == 56
    small = sw.position.sel(boundary="periodic", box=10.0)
    assert bool(np.isnan(small.isel(particle=slice(40, None))).all())
    assert bool(np.isfinite(small.isel(particle=slice(0, 40))).all())
    assert sw.run_key.dims == ("boundary", "box")
    with pytest.raises(ValueError, match="no run"):
        cat.open_sweep(box=[10.0, 99.0], boundary="periodic")
    write(cat, scene(**{"system.box": 10.0, "seed": 9}))
    with pytest.raises(ValueError, match="seed"):
        cat.open_sweep(box=[10.0], boundary="periodic")


def test_open_tree(tmp_path):
    cat = Catalog(tmp_path)
    a = scene()
    b = scene(**{"boundary.kind": "reflecting"})
    write(cat, a)
    write(cat, b)
    tree = cat.open_tree()
    assert isinstance(tree, xr.DataTree)
    assert set(tree.children) == {"stationary"}
    assert set(tree["stationary"].children) == {"periodic", "reflecting"}
    # nothing else differs between the two runs: the boundary names them
    assert tree["stationary/periodic"].dataset.attrs["key"] == a.key
    assert tree["stationary/periodic"].dataset.sizes["particle"] == 40
    # paths name the values of the fields that tell the runs apart (not those that follow from
    # them, like phi from box at a fixed N), e.g. /stationary/reflecting/box=12/seed=3
    write(cat, scene(**{"boundary.kind": "reflecting", "system.box": 12.0}))
    write(cat, scene(**{"boundary.kind": "reflecting", "system.box": 12.0, "seed": 3}))
    names = {node.path for node in cat.open_tree().subtree if not node.children}
    assert names == {"/stationary/periodic/box=10/seed=0", "/stationary/reflecting/box=10/seed=0",
                     "/stationary/reflecting/box=12/seed=0", "/stationary/reflecting/box=12/seed=3"}


def test_simulate_reuses_complete_run(tmp_path, monkeypatch):
    import granxr.plugins as plugins

    monkeypatch.setitem(plugins.BUILTINS, "ballistic", f"{__name__}:Ballistic")
    monkeypatch.setitem(sys.modules, __name__, sys.modules[Ballistic.__module__])
    s = scene()
    ds1 = granxr.simulate(s, catalog=tmp_path)
    created = ds1.attrs["created"]
    mtime = os.path.getmtime(Catalog(tmp_path).path_of(s.key) / "zarr.json")
    ds2 = granxr.simulate(s, catalog=tmp_path)
    assert ds2.attrs["created"] == created
    assert os.path.getmtime(Catalog(tmp_path).path_of(s.key) / "zarr.json") == mtime


def test_schema_rejects_malformed(tmp_path):
    ds = write(Catalog(tmp_path), scene()).load()
    schema.validate(ds)
    with pytest.raises(schema.SchemaError, match="image"):
        schema.validate(ds.drop_vars("image"))
    with pytest.raises(schema.SchemaError, match="velocity"):
        schema.validate(ds.drop_vars("velocity"))
    with pytest.raises(schema.SchemaError, match="dims"):
        schema.validate(ds.assign(position=ds.position.transpose("particle", "time", "spatial")))
    with pytest.raises(schema.SchemaError, match="attrs"):
        schema.validate(ds.drop_attrs())
    with pytest.raises(schema.SchemaError, match="protocol"):
        schema.validate(ds.assign_attrs(protocol="bogus"))
    with pytest.raises(schema.SchemaError, match="dtype"):
        schema.validate(ds.assign(collisions=ds.collisions.astype(float)))
    bad = ds.copy()
    bad["velocity"].attrs.pop("units")
    with pytest.raises(schema.SchemaError, match="units"):
        schema.validate(bad)
    with pytest.raises(schema.SchemaError, match="escape"):
        schema.validate(ds.assign_attrs(protocol="escape"))


def test_writer_memory_does_not_grow_with_run_length(tmp_path, monkeypatch):
    import tracemalloc

    import granxr.catalog.store as c  # the writer reads its budget there

    monkeypatch.setattr(c, "BUFFER_TOTAL_BYTES", 2**20)
    peaks = {}
    for duration in (20.0, 80.0):
        s = scene(**{"system.n_particles": 400, "run.duration": duration})
        sim = Ballistic()
        cat = Catalog(tmp_path / str(duration))
        tracemalloc.start()
        with cat.writer(s, sim) as w:
            sim.run(s, w)
        peaks[duration] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert cat.open(s.key).sizes["time"] == s.run.n_frames
    data_80 = 1601 * 400 * 2 * 8 * 2.5
    assert peaks[80.0] < 1.5 * peaks[20.0] and peaks[80.0] < 0.5 * data_80


def test_run_of_an_older_simulator_version_is_rerun_and_replaced(tmp_path):
    cat = Catalog(tmp_path)
    s = scene()
    old = type("BallisticV0", (Ballistic,), {"version": "0"})()
    write(cat, s, old)
    new = Ballistic()
    assert cat.is_complete(s.key) and cat.is_current(s.key, old) and not cat.is_current(s.key, new)
    with cat.writer(s, new) as w:  # what simulate() does for an outdated run
        new.run(s, w)
    assert cat.is_current(s.key, new)
    assert cat.open(s.key).attrs["simulator_version"] == "1"
    assert len(cat.index) == 1 and not list(cat.tmp_dir.glob("*"))
    # the old run is kept beside the new one, attrs intact, and listed as outdated
    (row,) = cat.outdated.itertuples()
    assert row.key == s.key and row.simulator_version == "0" and row.status == "outdated"
    assert Path(row.path) == cat.outdated_dir / f"{s.key}.v0.zarr"
    assert xr.open_zarr(row.path, consolidated=False).attrs["simulator_version"] == "0"


# ---------------------------------------------------------------------- keys and migration
def legacy_key(s):
    """The first key scheme: the whole canonical scene, name included."""
    text = json.dumps(s.canonical(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def old_scheme_store(root, s, sim=None):
    """A store as granxr with the first key scheme left it: named (and keyed) by legacy_key."""
    cat = Catalog(root)
    sim = sim or Ballistic()
    with cat.writer(s, sim) as w:  # no read of the catalog: that would re-key the others
        sim.run(s, w)
    old = cat.runs_dir / f"{legacy_key(s)}.zarr"
    os.rename(cat.path_of(s.key), old)
    meta = json.loads((old / "zarr.json").read_text())
    meta["attributes"]["key"] = legacy_key(s)
    (old / "zarr.json").write_text(json.dumps(meta))
    (Path(root) / ".keys.json").unlink(missing_ok=True)  # the first scheme wrote none
    return old


def _stores(root):
    return sorted(p.name for p in Path(root).rglob("*.zarr") if p.parent.name != ".tmp")


def _mtimes(path):
    return {str(f.relative_to(path)): f.stat().st_mtime_ns for f in Path(path).rglob("*") if f.is_file()}


@pytest.fixture
def ballistic_plugin(monkeypatch):
    """Register Ballistic as the simulator "ballistic" (so granxr.simulate can run it)."""
    import granxr.plugins as plugins

    monkeypatch.setitem(plugins.BUILTINS, "ballistic", f"{__name__}:Ballistic")
    monkeypatch.setitem(sys.modules, __name__, sys.modules[Ballistic.__module__])


def test_same_physics_reuses_the_run(tmp_path, ballistic_plugin):
    s = scene()
    ds = granxr.simulate(s, catalog=tmp_path)
    meta = Catalog(tmp_path).path_of(s.key) / "zarr.json"
    mtime = os.path.getmtime(meta)
    for same in (s.with_overrides({"name": "renamed"}),                  # another name
                 s.with_overrides({"time_step.contact_time": 0.001}),    # a section it ignores
                 s.with_overrides({"initial.v2": 1.0, "protocol.decorrelate": 5.0,
                                   "boundary.kind": "periodic"})):       # defaults written out
        again = granxr.simulate(same, catalog=tmp_path)
        assert again.attrs["created"] == ds.attrs["created"] and again.attrs["key"] == s.key
    assert os.path.getmtime(meta) == mtime
    idx = Catalog(tmp_path).index
    assert len(idx) == 1 and idx.iloc[0]["name"] == "t" and idx.iloc[0]["status"] == "current"
    assert json.loads(ds.attrs["scene"])["name"] == "t"        # the scene as written is stored
    other = granxr.simulate(s.with_overrides({"seed": 3}), catalog=tmp_path)
    assert other.attrs["key"] != s.key and len(Catalog(tmp_path).index) == 2


def test_reindex_renames_old_scheme_stores_and_simulate_reuses_them(tmp_path, ballistic_plugin):
    s = scene()
    old = old_scheme_store(tmp_path, s)
    assert legacy_key(s) != s.key
    before = Catalog(tmp_path)._read_attrs(old)
    data_mtimes = {k: v for k, v in _mtimes(old).items() if k != "zarr.json"}
    moves = Catalog(tmp_path).reindex()
    assert moves == [{"store": legacy_key(s), "key": s.key, "path": str(Catalog(tmp_path).path_of(s.key)),
                      "action": "renamed"}]
    cat = Catalog(tmp_path)
    assert not old.exists() and cat.is_complete(s.key)
    assert json.loads((tmp_path / ".keys.json").read_text())["key_scheme"] == 2
    after = cat._read_attrs(cat.path_of(s.key))
    assert after["key"] == s.key and after["previous_key"] == legacy_key(s)
    assert {k: v for k, v in after.items() if k not in ("key", "previous_key")} == \
        {k: v for k, v in before.items() if k != "key"}          # every other attr intact
    assert {k: v for k, v in _mtimes(cat.path_of(s.key)).items() if k != "zarr.json"} == data_mtimes
    mtime = os.path.getmtime(cat.path_of(s.key) / "zarr.json")
    ds = granxr.simulate(s, catalog=tmp_path)                    # reused, not recomputed
    assert ds.attrs["wall_time_s"] == before["wall_time_s"] and ds.attrs["created"] == before["created"]
    assert os.path.getmtime(cat.path_of(s.key) / "zarr.json") == mtime
    assert cat.reindex() == [] and _stores(tmp_path) == [f"{s.key}.zarr"]


def test_old_scheme_catalog_is_rekeyed_on_first_use(tmp_path, ballistic_plugin):
    s, r = scene(), scene(**{"boundary.kind": "reflecting"})
    old_scheme_store(tmp_path, s)
    old_scheme_store(tmp_path, r)
    before = Catalog(tmp_path)._read_attrs(tmp_path / "runs" / f"{legacy_key(s)}.zarr")
    ds = granxr.simulate(s, catalog=tmp_path)                    # no explicit reindex
    assert ds.attrs["created"] == before["created"] and ds.attrs["wall_time_s"] == before["wall_time_s"]
    assert _stores(tmp_path) == sorted([f"{s.key}.zarr", f"{r.key}.zarr"])
    cat = Catalog(tmp_path)
    assert set(cat.index["key"]) == {s.key, r.key} and cat.open(r.key).attrs["boundary"] == "reflecting"
    # and so does any reader of a catalog: open() by the new key
    old_scheme_store(tmp_path / "b", r)
    assert Catalog(tmp_path / "b").open(r.key).attrs["key"] == r.key


def test_reindex_clash_keeps_every_store(tmp_path, ballistic_plugin):
    # two runs of one physics under the old scheme (scenes that differed only by name) and one
    # of an older simulator version: one run of the newest version stays, the others are kept
    s = scene()
    v2 = type("BallisticV2", (Ballistic,), {"version": "2"})()
    v10 = type("BallisticV10", (Ballistic,), {"version": "10"})()
    old_scheme_store(tmp_path, s.with_overrides({"name": "a"}), v2)
    old_scheme_store(tmp_path, s.with_overrides({"name": "b"}), v10)
    old_scheme_store(tmp_path, s.with_overrides({"name": "c"}), v10)
    assert len(_stores(tmp_path)) == 3
    moves = Catalog(tmp_path).reindex()
    cat = Catalog(tmp_path)
    assert len(_stores(tmp_path)) == 3 and len(moves) >= 3     # nothing deleted
    (run,) = cat.index.itertuples()
    assert run.key == s.key and run.simulator_version == "10"  # "10" is newer than "2"
    out = cat.outdated.sort_values("simulator_version")
    assert list(out["simulator_version"]) == ["10", "2"]
    assert list(out["status"]) == ["duplicate", "outdated"] and set(out["key"]) == {s.key}
    assert {run.name, *out["name"]} == {"a", "b", "c"}
    assert cat.reindex() == []


def test_reindex_never_moves_an_incomplete_store_into_place(tmp_path, ballistic_plugin):
    s = scene()
    old = old_scheme_store(tmp_path, s)
    meta = json.loads((old / "zarr.json").read_text())
    meta["attributes"]["complete"] = False                   # as a crashed write would be
    (old / "zarr.json").write_text(json.dumps(meta))
    cat = Catalog(tmp_path)
    cat.reindex()
    assert old.exists() and not cat.path_of(s.key).exists() and not cat.is_complete(s.key)
    assert list(cat.broken["key"]) == [legacy_key(s)] and len(cat.index) == 0


def test_interrupted_reindex_resumes_and_keys_file_skips_the_scan(tmp_path, ballistic_plugin, monkeypatch):
    scenes = [scene(seed=k) for k in range(3)]
    for s in scenes:
        old_scheme_store(tmp_path, s)
    real, calls = Catalog._install, []

    def interrupted(self, src, key, keep_equal):
        calls.append(key)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(self, src, key, keep_equal)

    monkeypatch.setattr(Catalog, "_install", interrupted)
    with pytest.raises(KeyboardInterrupt):
        Catalog(tmp_path).reindex()
    monkeypatch.setattr(Catalog, "_install", real)
    assert not (tmp_path / ".keys.json").exists() and len(_stores(tmp_path)) == 3
    cat = Catalog(tmp_path)                      # the next reader finishes the job
    assert set(cat.index["key"]) == {s.key for s in scenes} and len(cat.broken) == 0
    assert (tmp_path / ".keys.json").exists()

    def boom(self):
        raise AssertionError("a catalog whose .keys.json is current is not scanned")

    monkeypatch.setattr(Catalog, "reindex", boom)
    assert len(Catalog(tmp_path).index) == 3
    write(Catalog(tmp_path / "new"), scenes[0])   # a new catalog is born with its .keys.json
    assert (tmp_path / "new" / ".keys.json").exists() and len(Catalog(tmp_path / "new").index) == 1


def test_reindex_leaves_runs_of_a_simulator_not_installed(tmp_path):
    s = scene()  # "ballistic" is not registered here: the sections it reads are unknown
    old = old_scheme_store(tmp_path, s)
    cat = Catalog(tmp_path)
    assert cat.reindex() == [] and old.exists()
    (row,) = cat.index.itertuples()
    assert row.key == legacy_key(s) and row.status == "unknown"
    assert cat.open(legacy_key(s)).attrs["simulator"] == "ballistic"


def test_broken_store_in_place_is_kept_when_recomputed(tmp_path):
    cat = Catalog(tmp_path)
    s = scene()
    bad = cat.path_of(s.key)
    bad.mkdir(parents=True)
    (bad / "zarr.json").write_text("{not json")
    write(cat, s)
    assert cat.is_complete(s.key)
    (row,) = cat.outdated.itertuples()
    assert row.status == "broken" and (Path(row.path) / "zarr.json").read_text() == "{not json"


def test_simulate_recomputes_an_older_version_and_keeps_the_old_store(tmp_path, ballistic_plugin):
    s = scene()
    granxr.simulate(s, catalog=tmp_path)
    meta_path = Catalog(tmp_path).path_of(s.key) / "zarr.json"
    meta = json.loads(meta_path.read_text())
    meta["attributes"]["simulator_version"] = "0"  # as if made by an older engine
    meta_path.write_text(json.dumps(meta))
    assert Catalog(tmp_path).index.iloc[0]["status"] == "outdated"
    ds = granxr.simulate(s, catalog=tmp_path)
    assert ds.attrs["simulator_version"] == "1" and ds.attrs["created"] >= meta["attributes"]["created"]
    cat = Catalog(tmp_path)
    assert list(cat.index["status"]) == ["current"]
    (row,) = cat.outdated.itertuples()
    assert row.status == "outdated" and row.simulator_version == "0" and row.name == "t"
    kept = json.loads((Path(row.path) / "zarr.json").read_text())["attributes"]
    assert kept == meta["attributes"]                           # attrs intact
    np.testing.assert_array_equal(xr.open_zarr(row.path, consolidated=False).position.values,
                                  ds.position.values)           # and its data
    assert "outdated" in repr(cat)


def test_open_takes_a_unique_key_prefix(tmp_path):
    """``cat.open`` accepts what the command line accepts: a unique prefix of the key."""
    cat = Catalog(tmp_path)
    a, b = scene(seed=1), scene(seed=2)
    write(cat, a)
    write(cat, b)
    n = next(k for k in range(1, 16) if a.key[:k] != b.key[:k])
    assert cat.open(a.key[:n]).attrs["seed"] == 1
    assert cat.open(b.key[:n]).attrs["seed"] == 2
    common = a.key[:n - 1]
    if common:
        with pytest.raises(KeyError, match="ambiguous"):
            cat.open(common)
    with pytest.raises(KeyError, match="no complete run"):
        cat.open("zz")
