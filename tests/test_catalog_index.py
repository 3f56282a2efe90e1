"""The catalog's index (index.sqlite, index.pkl) against the stores it caches: kept in step by
commits and removals, stores added, deleted or edited by hand, a missing or corrupt index,
two processes committing at once, a run killed mid-write, damaged stores. Real event-driven runs
of tiny scenes in real Zarr stores; real processes."""

from __future__ import annotations

import json
import multiprocessing
import os
import pickle
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from contextlib import closing
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import granxr
import granxr.catalog.index as catalog_module  # the index's constants are read there
from granxr.catalog import INDEX_CACHE, INDEX_FILE, BrokenRun, Catalog
from granxr.scene import Scene

REPO = Path(__file__).resolve().parents[1]
QUICK = REPO / "catalog" / "scenes" / "quickstart.toml"


def tiny(seed: int = 0, box: float = 8.0) -> Scene:
    return Scene.model_validate({
        "name": "tiny", "seed": seed, "system": {"box": box, "packing_fraction": 0.2, "radius": 0.5},
        "boundary": {"kind": "periodic"},
        "run": {"equilibrate": 0.2, "duration": 0.5, "sample_every": 0.1}})


def run(root, seed: int = 0, box: float = 8.0) -> str:
    return granxr.simulate(tiny(seed, box), catalog=root).attrs["key"]


def names_in_runs(root) -> set[str]:
    return {p.stem for p in (Path(root) / "runs").glob("*.zarr")}


def db_rows(root) -> dict[str, tuple]:
    """name -> (row, broken) of the stores index.sqlite lists, read straight from SQLite."""
    with sqlite3.connect(Path(root) / INDEX_FILE) as con:
        rows = con.execute("SELECT name, row, broken FROM runs WHERE row IS NOT NULL OR broken IS NOT NULL")
        return {name: (row, broken) for name, row, broken in rows}


def generation(root) -> int:
    with sqlite3.connect(Path(root) / INDEX_FILE) as con:
        return int(con.execute("SELECT value FROM meta WHERE name = 'gen'").fetchone()[0])


def drop_index(root) -> None:
    for name in (INDEX_FILE, f"{INDEX_FILE}-wal", f"{INDEX_FILE}-shm", INDEX_CACHE):
        (Path(root) / name).unlink(missing_ok=True)


def assert_agrees(root, cat: Catalog | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The index read through index.sqlite equals a scan of every store, through this Catalog
    object (its table in memory), a new one (index.pkl) and one without index.pkl (the table
    assembled from index.sqlite); and it lists every store in runs/, each once."""
    scan = Catalog(root)._scan()
    want_index, want_broken = Catalog(root)._index_of(scan), Catalog(root)._broken_of(scan)
    catalogs = [cat] if cat is not None else []
    catalogs.append(Catalog(root))
    for c in catalogs:
        index, broken = c._tables()
        pd.testing.assert_frame_equal(index, want_index)
        pd.testing.assert_frame_equal(broken, want_broken)
    (Path(root) / INDEX_CACHE).unlink(missing_ok=True)
    index, broken = Catalog(root)._tables()
    pd.testing.assert_frame_equal(index, want_index)
    pd.testing.assert_frame_equal(broken, want_broken)
    listed = list(index["key"]) + list(broken["key"])
    assert len(listed) == len(set(listed)) and set(listed) == names_in_runs(root)
    return index, broken


def test_index_follows_commits_removals_and_hand_edits(tmp_path, monkeypatch):
    monkeypatch.setattr(catalog_module, "RACY_NS", 0)  # trust fingerprints at once: no re-reads
    root = tmp_path / "cat"
    keys = [run(root, seed) for seed in range(4)]
    cat = Catalog(root)
    assert set(db_rows(root)) == set(keys)                   # commits wrote the index
    index, _ = assert_agrees(root, cat)
    assert list(index["key"]) == sorted(keys) and set(index["status"]) == {"current"}
    gen = generation(root)
    Catalog(root).index, cat.index
    assert generation(root) == gen                           # a warm read writes nothing

    cat.remove(keys[0])                                      # removed through the API
    assert keys[0] not in db_rows(root)
    assert_agrees(root, cat)

    other = tmp_path / "other"                               # a store copied in by hand
    added = run(other, seed=9, box=9.0)
    shutil.copytree(Catalog(other).path_of(added), cat.path_of(added))
    shutil.rmtree(cat.path_of(keys[1]))                      # one deleted by hand
    index, _ = assert_agrees(root, cat)
    assert set(index["key"]) == {added, *keys[2:]}
    assert index.loc[added, "box"] == 9.0

    meta_path = cat.path_of(keys[2]) / "zarr.json"           # zarr.json edited in place by hand
    meta = json.loads(meta_path.read_text())
    meta["attributes"]["simulator_version"] = "0.9"
    meta_path.write_text(json.dumps(meta))
    index, _ = assert_agrees(root, cat)
    assert index.loc[keys[2], "status"] == "outdated" and index.loc[keys[2], "simulator_version"] == "0.9"

    (root / ".tmp").mkdir(exist_ok=True)                     # leftovers of a crash are not runs
    shutil.copytree(cat.path_of(keys[3]), root / ".tmp" / f"{keys[3]}-deadbeef.zarr")
    (cat.runs_dir / "notes.txt").write_text("not a store")
    index, broken = assert_agrees(root, cat)
    assert len(index) == 3 and broken.empty
    assert run(root, seed=3) == keys[3] and set(Catalog(root).index["key"]) == set(index["key"])

    # Catalog objects pickle without their table (e.g. sent to dask workers)
    assert "_index" in cat.__dict__ and "_index" not in pickle.loads(pickle.dumps(cat)).__dict__


def test_large_catalog_reads_list_runs_and_verify_on_demand(tmp_path, monkeypatch):
    """Above VERIFY_MAX_STORES a read only lists runs/: stores added or removed by hand are seen,
    one edited in place is not until a verifying read (catalog list --verify) or opening it."""
    monkeypatch.setattr(catalog_module, "RACY_NS", 0)
    root = tmp_path / "cat"
    keys = [run(root, seed) for seed in range(3)]
    monkeypatch.setattr(catalog_module, "VERIFY_MAX_STORES", 2)   # 3 stores: a large catalog
    cat = Catalog(root)
    assert set(cat.index["key"]) == set(keys)

    other = tmp_path / "other"
    added = run(other, seed=9, box=9.0)
    shutil.copytree(Catalog(other).path_of(added), cat.path_of(added))   # added by hand
    shutil.rmtree(cat.path_of(keys[0]))                                  # removed by hand
    assert set(cat.index["key"]) == {added, *keys[1:]}
    assert set(Catalog(root).index["key"]) == {added, *keys[1:]}

    meta_path = cat.path_of(keys[1]) / "zarr.json"                       # cut in place by hand
    meta_path.write_text(meta_path.read_text()[:40])
    assert keys[1] in set(Catalog(root).index["key"])                    # not seen by a listing
    assert keys[1] not in set(Catalog(root, verify=False).broken["key"])
    assert keys[1] in set(Catalog(root, verify=True).broken["key"])     # seen by a verifying read
    assert keys[1] in set(Catalog(root).broken["key"])                   # and recorded in the index
    assert keys[1] not in set(Catalog(root).index["key"])

    meta_path = cat.path_of(keys[2]) / "zarr.json"                       # another, seen by open()
    meta_path.write_text(meta_path.read_text()[:40])
    with pytest.raises(BrokenRun):
        Catalog(root).open(keys[2])
    assert keys[2] in set(Catalog(root).broken["key"])

    monkeypatch.setattr(catalog_module, "VERIFY_MAX_STORES", 20_000)     # small again: every read stats
    meta_path = cat.path_of(added) / "zarr.json"
    meta = json.loads(meta_path.read_text())
    meta["attributes"]["simulator_version"] = "0.9"
    meta_path.write_text(json.dumps(meta))
    assert Catalog(root).index.loc[added, "status"] == "outdated"
    out = subprocess.run([sys.executable, "-m", "granxr.cli", "catalog", "list", "--verify", "--catalog", str(root)],
                         capture_output=True, text=True, check=True).stdout
    assert f"BROKEN {keys[1]}" in out and f"BROKEN {keys[2]}" in out and "outdated" in out


def _list(root, *extra: str) -> tuple[str, bool]:
    """(what `granxr -v catalog list` prints, whether it came from list.cache), in process."""
    import io
    import logging
    from contextlib import redirect_stdout

    from granxr import cli

    records: list[str] = []
    handler = logging.Handler()
    handler.emit = lambda record: records.append(record.getMessage())  # type: ignore[method-assign]
    logging.getLogger("granxr.cli").addHandler(handler)
    try:
        out = io.StringIO()
        with redirect_stdout(out):
            assert cli.main(["-v", "catalog", "list", "--catalog", str(root), *extra]) == 0
    finally:
        logging.getLogger("granxr.cli").removeHandler(handler)
    return out.getvalue(), any("list.cache" in r for r in records)


def test_large_catalog_list_is_served_from_its_last_text_while_nothing_changed(tmp_path, monkeypatch):
    """Above VERIFY_MAX_STORES `catalog list` prints the text of the last list when the index's
    generation, the names in runs/ and outdated/, .keys.json and the sources are as they were;
    any change lists the slow way, and the text is always what the slow way prints."""
    from granxr import _listing

    monkeypatch.setattr(catalog_module, "RACY_NS", 0)
    root = tmp_path / "cat"
    keys = [run(root, seed) for seed in range(3)]
    assert _list(root) == (_list(root)[0], False) and not (root / _listing.CACHE_FILE).exists()  # small: never

    monkeypatch.setattr(catalog_module, "VERIFY_MAX_STORES", 2)   # 3 stores: a large catalog
    slow, hit = _list(root)
    assert not hit and (root / _listing.CACHE_FILE).exists() and all(k in slow for k in keys)
    assert _list(root) == (slow, True)
    for extra in (["--verify"], ["--where", "seed=1"], ["--json"], ["--csv"]):
        assert not _list(root, *extra)[1]
    assert _list(root) == (slow, True)

    def relisted() -> str:
        text, hit = _list(root)
        assert not hit
        assert _list(root) == (text, True)
        assert _list(root, "--verify") == (text, False)             # the slow way, stat-ing
        return text

    added = run(root, seed=7)                                    # a commit bumps the generation
    assert added in relisted()
    shutil.rmtree(Catalog(root).path_of(keys[0]))                # removed by hand
    assert keys[0] not in relisted()
    other = tmp_path / "other"                                   # added by hand
    by_hand = run(other, seed=9, box=9.0)
    shutil.copytree(Catalog(other).path_of(by_hand), Catalog(root).path_of(by_hand))
    assert by_hand in relisted()
    os.makedirs(root / "outdated" / f"{keys[1]}.v0.zarr")        # a store kept aside
    assert f"BROKEN {keys[1]}" in relisted()
    (root / ".keys.json").write_text("{}")                       # to re-key: the slow way re-keys
    assert relisted() == _list(root)[0] and json.loads((root / ".keys.json").read_text())
    (root / _listing.CACHE_FILE).write_text("{not json\n" + slow)   # a damaged cache is ignored
    assert relisted()

    text, _ = _list(root)
    assert _listing.cached(root) == text and _listing.cached(str(root) + "/.") is None  # spelt as given
    source = tmp_path / "renderer.py"
    source.write_text("x = 1\n")
    with closing(sqlite3.connect(root / INDEX_FILE)) as con:
        generation = [str(v) for (v,) in con.execute(
            "SELECT value FROM meta WHERE name IN ('epoch', 'gen') ORDER BY name").fetchall()]
    names = [p.stem for p in (root / "runs").glob("*.zarr")]
    _listing.save(root, names, generation, [str(source)], "listed\n")
    assert _listing.cached(root) == "listed\n"
    source.write_text("x = 22\n")                                # its code changed
    assert _listing.cached(root) is None
    _listing.save(root, names[1:], generation, [str(source)], "listed\n")
    assert _listing.cached(root) is None                         # other names
    _listing.save(root, names, [generation[0], "0"], [str(source)], "listed\n")
    assert _listing.cached(root) is None                         # another generation


def test_fresh_commits_are_reread_until_their_timestamps_can_be_trusted(tmp_path):
    root = tmp_path / "cat"
    key = run(root)
    assert db_rows(root)[key][0] is not None
    meta_path = Catalog(root).path_of(key) / "zarr.json"     # same size, within the same instant
    meta = json.loads(meta_path.read_text())
    meta["attributes"]["simulator_version"] = "0"
    meta_path.write_text(json.dumps(meta))
    assert Catalog(root).index.loc[key, "status"] == "outdated"
    assert_agrees(root)


def test_missing_or_corrupt_index_is_rebuilt_with_the_same_rows(tmp_path):
    root = tmp_path / "cat"
    for seed in range(3):
        run(root, seed)
    bad = root / "runs" / "0123456789abcdef.zarr"
    bad.mkdir()
    (bad / "zarr.json").write_text("{not json")
    index, broken = assert_agrees(root)
    assert len(index) == 3 and list(broken["key"]) == ["0123456789abcdef"]

    def same():
        i, b = Catalog(root)._tables()
        pd.testing.assert_frame_equal(i, index)
        pd.testing.assert_frame_equal(b, broken)
        assert len(db_rows(root)) == 4                       # and the index holds them again

    drop_index(root)                                         # deleted
    same()
    drop_index(root)
    (root / INDEX_FILE).write_bytes(b"this is not an SQLite database " * 200)  # garbage
    same()
    (root / INDEX_CACHE).write_bytes(b"\x80\x05garbage")     # a corrupt table cache
    same()
    Catalog(root).index
    data = (root / INDEX_FILE).read_bytes()                  # cut in half
    drop_index(root)
    (root / INDEX_FILE).write_bytes(data[: len(data) // 2])
    same()
    drop_index(root)                                         # a commit into a corrupt index
    (root / INDEX_FILE).write_bytes(b"\x00garbage" * 500)
    key = run(root, seed=7)
    i, _ = Catalog(root)._tables()
    assert set(i["key"]) == {*index["key"], key}
    assert_agrees(root)


def _commit_runs(root: str, seeds: list[int], barrier) -> None:
    barrier.wait()  # both processes start committing at the same moment
    for seed in seeds:
        granxr.simulate(tiny(seed), catalog=root)
        granxr.open_catalog(root).index  # reads between the other process's commits


def test_two_processes_committing_at_once(tmp_path):
    root = tmp_path / "cat"
    run(root, seed=100)  # the catalog and its index exist; numba's cache is warm
    ctx = multiprocessing.get_context("spawn")
    barrier = ctx.Barrier(2)
    seeds = [list(range(0, 8)), list(range(4, 12))]          # seeds 4..7 run by both
    procs = [ctx.Process(target=_commit_runs, args=(str(root), s, barrier)) for s in seeds]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=240)
    assert [p.exitcode for p in procs] == [0, 0]
    want = {tiny(seed).key for seed in [100, *range(12)]}
    assert set(db_rows(root)) == want                        # the writers kept the index in step
    assert not list((root / "runs").glob("*.tmp*")) and not list((root / ".tmp").glob("*"))
    cat = Catalog(root)
    index, broken = assert_agrees(root, cat)
    assert set(index["key"]) == want and len(index) == len(want) and broken.empty
    assert cat.outdated.empty                                # concurrent twins are dropped


def test_kill_9_mid_run_leaves_a_readable_catalog(tmp_path):
    root = tmp_path / "cat"
    other = run(root, seed=1)
    other_meta = Catalog(root).path_of(other) / "zarr.json"
    mtime = other_meta.stat().st_mtime_ns
    args = [sys.executable, "-m", "granxr.cli", "run", str(QUICK), "--catalog", str(root),
            "--set", "run.duration=600", "--no-progress"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None and not list((root / ".tmp").glob("*/zarr.json")):
        time.sleep(0.02)
    time.sleep(0.3)                                          # frames being appended
    assert proc.poll() is None, "the run ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert list((root / ".tmp").glob("*.zarr"))              # the half-written store is there
    index, broken = assert_agrees(root)
    assert list(index["key"]) == [other] and broken.empty    # and in neither table
    assert Catalog(root).outdated.empty

    rerun = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    key = rerun.stdout.split()[0]
    assert f"computed {key[:8]}" in rerun.stdout             # that run computed, to the end
    index, broken = assert_agrees(root)
    assert set(index["key"]) == {other, key} and broken.empty
    assert Catalog(root).open(key).sizes["time"] == 12001
    assert other_meta.stat().st_mtime_ns == mtime            # the other run untouched
    assert Catalog(root).clean() == 1 and not list((root / ".tmp").glob("*"))
    assert_agrees(root)


def test_damaged_stores_are_broken_and_do_not_open(tmp_path, monkeypatch):
    # fingerprints trusted at once: a store just written is not re-read (which would find the
    # missing chunk as soon as the next read)
    monkeypatch.setattr(catalog_module, "RACY_NS", 0)
    root = tmp_path / "cat"
    chunkless, cut, good = (run(root, seed) for seed in range(3))
    cat = Catalog(root)
    cat.index
    chunk = next(p for p in sorted((cat.path_of(chunkless) / "position").rglob("*"))
                 if p.is_file() and p.name != "zarr.json")
    chunk.unlink()                                           # a chunk file deleted
    meta = (cat.path_of(cut) / "zarr.json").read_bytes()
    (cat.path_of(cut) / "zarr.json").write_bytes(meta[: len(meta) // 2])  # zarr.json cut in half

    # the cut zarr.json is seen by any read; the missing chunk (zarr.json intact) by open()
    assert list(Catalog(root).broken["key"]) == [cut]
    with pytest.raises(ValueError, match=f"{cut}.*JSONDecodeError"):
        cat.open(cut)
    with pytest.raises(ValueError, match=f"{chunkless}.*position \\(1 of 1 chunk files missing\\)"):
        cat.open(chunkless)
    with pytest.raises(KeyError):                            # BrokenRun is a KeyError too
        Catalog(root).open(chunkless)
    assert issubclass(BrokenRun, ValueError) and issubclass(BrokenRun, KeyError)
    broken = Catalog(root).broken.set_index("key")           # open() recorded what it found
    assert set(broken.index) == {cut, chunkless}
    assert "JSONDecodeError" in broken.loc[cut, "reason"]
    assert "missing data: position" in broken.loc[chunkless, "reason"]
    assert broken.loc[cut, "path"] == str(cat.path_of(cut))
    # the other run is unaffected
    assert list(Catalog(root).index["key"]) == [good]
    assert np.isfinite(Catalog(root).open(good).position.values).all()
    # the CLI says which run and why, in one line
    out = subprocess.run([sys.executable, "-m", "granxr.cli", "catalog", "show", good, "--catalog", str(root)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "position" in out.stdout
    listing = subprocess.run([sys.executable, "-m", "granxr.cli", "catalog", "list", "--catalog", str(root)],
                             capture_output=True, text=True, timeout=120)
    assert listing.returncode == 0 and f"BROKEN {chunkless}: ValueError: missing data" in listing.stdout
    assert f"BROKEN {cut}: JSONDecodeError" in listing.stdout

    # an index rebuilt from the stores (silently, or by reindex) finds both, as a scan does
    drop_index(root)
    assert set(Catalog(root).broken["key"]) == {cut, chunkless}
    assert Catalog(root).reindex() == []
    index, broken = assert_agrees(root)
    assert list(index["key"]) == [good] and set(broken["key"]) == {cut, chunkless}
