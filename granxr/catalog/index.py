"""The catalog's index: ``index.sqlite``, a cache of every store's row (see :mod:`granxr.catalog`,
"The index"), kept in step by the writers and checked against ``runs/`` by every read.

Contract::

    _Index(catalog)                   # .read(...) -> Snapshot, .note(names), .apply(...)
    _fingerprint(path) -> Sig | None  # (inode, size, mtime, ctime) of a store's zarr.json
    _store_entry(path) -> Entry       # (fingerprint, flat row, reason it is broken)
    _list_runs(runs_dir) -> {name: Sig}

A Snapshot is one table of the index at one generation: its rows, broken stores and
fingerprints. The module's constants (:data:`RACY_NS`, :data:`VERIFY_MAX_STORES`, ...) are read
at call time, so that tests may change them.
"""

from __future__ import annotations

import functools
import gc
import hashlib
import json
import logging
import os
import pickle
import sqlite3
import sys
import time as _time
import uuid
import warnings
from collections.abc import Iterable, Iterator
from contextlib import closing, contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from granxr.catalog.store import _check_chunks, _read_attrs
from granxr.scene import Scene

log = logging.getLogger(__name__)

if TYPE_CHECKING:
    from granxr.catalog.core import Catalog

INDEX_FILE = "index.sqlite"
INDEX_CACHE = "index.pkl"
#: the layout of index.sqlite and index.pkl (with granxr's version and the index columns):
#: an index of another layout is rebuilt
INDEX_FORMAT = 1
#: how long a write waits for the index's lock before it is skipped (the next read catches up)
INDEX_TIMEOUT_S = 60.0
#: a zarr.json changed less than this before it was fingerprinted is re-read at the next read:
#: an edit within the file system's timestamp granularity could leave the fingerprint as it was
RACY_NS = 2_000_000_000
#: reads stat every store's zarr.json (catching stores edited in place by hand) when ``runs/``
#: holds at most this many stores, else only list ``runs/`` (stores added or removed): see
#: "The index" and ``Catalog(verify=...)``
VERIFY_MAX_STORES = 20_000
#: reading at least this many stores shows a progress bar (reindex: always; a read: on a terminal)
PROGRESS_MIN_STORES = 1000

Sig = tuple[int, int, int, int]
#: (fingerprint or None: re-read at the next read, flat row or None, reason it is broken or None)
Entry = tuple[Sig | None, dict[str, Any] | None, str | None]
_UNSET: Any = object()


def _fingerprint(path: Path) -> Sig | None:
    """Inode, size, mtime and ctime of the store's zarr.json; None if it is missing or changed
    too recently (:data:`RACY_NS`) for its timestamps to tell a later edit apart."""
    try:
        st = os.stat(path / "zarr.json")
    except OSError:
        return None
    if _time.time_ns() - max(st.st_mtime_ns, st.st_ctime_ns) < RACY_NS:
        return None
    return (st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


def _row(name: str, attrs: dict[str, Any], scene: Scene) -> dict[str, Any]:
    """The index row of a complete store, without ``status`` and ``path`` (see "The index")."""
    row = scene.flat()
    row.update(key=name, simulator=attrs.get("simulator"),
               simulator_version=str(attrs.get("simulator_version")),
               wall_time_s=attrs.get("wall_time_s"), created=attrs.get("created"),
               collisions_total=attrs.get("collisions_total"),
               sweeps=",".join(sorted(attrs.get("sweeps") or {})) or None,
               tags=",".join(attrs.get("tags") or []) or None,
               notes=" | ".join(str(n.get("text", "")) for n in attrs.get("notes") or []) or None)
    if attrs.get("packing_fraction") is not None:  # an imported run's own disks (polydisperse too)
        row["phi"] = float(attrs["packing_fraction"])
    return row


def _store_entry(path: Path, sig: Any = _UNSET, attrs: dict[str, Any] | None = None,
                 scene: Scene | None = None) -> Entry:
    """What the index holds for the store at ``path``; ``attrs`` and ``scene`` when already read
    (after ``sig``: a fingerprint taken after the read could hide a change made in between)."""
    if sig is _UNSET:
        sig = _fingerprint(path)
    try:
        if attrs is None:
            attrs = _read_attrs(path)
        if not attrs.get("complete"):
            raise ValueError("not marked complete")
        if scene is None:
            scene = Scene.model_validate_json(attrs["scene"])
        _check_chunks(path, attrs)
    except Exception as exc:  # noqa: BLE001 - a broken store is reported, not raised
        return None, None, f"{type(exc).__name__}: {exc}"
    return sig, _row(path.stem, attrs, scene), None


def _list_names(runs_dir: Path) -> set[str]:
    """The names (without ``.zarr``) of the stores in ``runs_dir``: one directory listing."""
    return {n[:-5] for n in os.listdir(runs_dir) if n.endswith(".zarr")}


def _fingerprints(runs_dir: Path, names: Iterable[str]) -> dict[str, Sig]:
    """Name -> fingerprint of the store's zarr.json ((0, 0, 0, 0) when it has none): one stat a
    store (relative to an open ``runs_dir`` where the platform allows)."""
    fd = os.open(runs_dir, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0)) if os.stat in os.supports_dir_fd else None
    out: dict[str, Sig] = {}
    try:
        for n in names:
            try:
                st = (os.stat(f"{n}.zarr/zarr.json", dir_fd=fd) if fd is not None
                      else os.stat(runs_dir / f"{n}.zarr" / "zarr.json"))
            except OSError:
                out[n] = (0, 0, 0, 0)
                continue
            out[n] = (st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
    finally:
        if fd is not None:
            os.close(fd)
    return out


def _list_runs(runs_dir: Path) -> dict[str, Sig]:
    """Name -> fingerprint of every store in ``runs_dir``."""
    return _fingerprints(runs_dir, _list_names(runs_dir))


def _progress(total: int, desc: str, always: bool) -> Any:
    """A progress bar on stderr for reading ``total`` stores (see :data:`PROGRESS_MIN_STORES`)."""
    tty = sys.stderr.isatty()
    if total < PROGRESS_MIN_STORES or not (always or tty):
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="store", file=sys.stderr, mininterval=0.1 if tty else 2.0)


def _read_stores(runs_dir: Path, names: Iterable[str], desc: str = "index",
                 always: bool = False) -> dict[str, Entry]:
    names = list(names)
    bar = _progress(len(names), desc, always)
    out = {}
    for name in names:
        out[name] = _store_entry(runs_dir / f"{name}.zarr")
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    return out


# ---------------------------------------------------------------------- the index
#: one table of the index: its rows, broken stores and fingerprints at one generation
Snapshot = dict[str, Any]


@functools.lru_cache(maxsize=1)
def _index_format() -> str:
    from granxr import __version__
    from granxr.scene import FLAT_NAMES

    columns = json.dumps(sorted(f"{s}.{f}={c}" for (s, f), c in FLAT_NAMES.items()))
    return f"{INDEX_FORMAT}/{__version__}/{hashlib.sha256(columns.encode()).hexdigest()[:12]}"


def _dumps(row: dict[str, Any]) -> str:
    return json.dumps(row, separators=(",", ":"))


def _frame(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """The table of these rows, in key order (columns and dtypes inferred by pandas)."""
    ordered: list[dict[str, Any]] = sorted(rows, key=lambda row: str(row["key"]))
    return pd.DataFrame(ordered)


def _merge(frame: pd.DataFrame, drop: set[str], rows: list[dict[str, Any]]) -> pd.DataFrame:
    """``frame`` without the rows of ``drop``, with ``rows``: the table (columns, order, dtypes)
    that :func:`_frame` makes of the same rows."""
    old = frame[~frame["key"].isin(list(drop)).to_numpy()] if len(frame) and drop else frame
    if not len(old):
        return _frame(rows)
    if not rows:
        return old.reset_index(drop=True)
    new = _frame(rows)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # dtypes are settled below
        out = pd.concat([old, new], ignore_index=True)
    for c in out.columns:
        if c in old.columns and c in new.columns and old[c].dtype == new[c].dtype:
            continue  # both parts infer one dtype: so do their rows together
        parts = [part[c].to_numpy(dtype=object) if c in part.columns else np.full(len(part), np.nan, object)
                 for part in (old, new)]
        values = np.concatenate(parts)  # the values as stored, then inferred as _frame infers them
        out[c] = pd.DataFrame([(v,) for v in values], columns=[c])[c]
    return out.sort_values("key", ignore_index=True, kind="stable")


def _apply(snap: Snapshot, entries: dict[str, Entry], removed: Iterable[str]) -> Snapshot:
    """A new snapshot: ``snap`` with ``entries`` (re)placed and ``removed`` gone."""
    drop = set(removed) | set(entries)
    if not drop:
        return snap
    sigs, broken = dict(snap["sigs"]), dict(snap["broken"])
    rows = []
    for name in drop:
        sigs.pop(name, None)
        broken.pop(name, None)
    for name, (sig, row, reason) in entries.items():
        sigs[name] = sig
        if row is None:
            broken[name] = reason
        else:
            rows.append(row)
    return {**snap, "sigs": sigs, "broken": broken, "frame": _merge(snap["frame"], drop, rows)}


def _snapshot(entries: dict[str, Entry], epoch: str = "", gen: int = -1) -> Snapshot:
    return {"format": _index_format(), "epoch": epoch, "gen": gen,
            "sigs": {n: e[0] for n, e in entries.items()},
            "broken": {n: e[2] for n, e in entries.items() if e[1] is None},
            "frame": _frame([e[1] for e in entries.values() if e[1] is not None])}


def _stale(listing: dict[str, Sig] | set[str], sigs: dict[str, Sig | None]) -> tuple[list[str], list[str]]:
    """(stores to re-read, names gone). ``listing``: name -> fingerprint (verified: new, changed,
    or with no trusted fingerprint), or the names only (new, or with no trusted fingerprint)."""
    if isinstance(listing, set):
        untrusted = {n for n, sig in sigs.items() if sig is None}
        return sorted((listing - sigs.keys()) | (untrusted & listing)), sorted(sigs.keys() - listing)
    if listing == sigs:
        return [], []
    absent = object()
    return (sorted(n for n, s in listing.items() if sigs.get(n, absent) != s),
            sorted(n for n in sigs if n not in listing))


#: what a damaged index raises (not a locked, read-only or unreachable one: OperationalError)
_CORRUPT = (sqlite3.DatabaseError, KeyError, ValueError, TypeError)


_COLUMNS = "name, ino, size, mtime_ns, ctime_ns, row, broken"


@contextmanager
def _no_gc() -> Iterator[None]:
    """The cyclic garbage collector paused: unpickling 10⁵ rows makes millions of objects, none
    of them cyclic garbage, and the collector's passes over them triple the time."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


class _Index:
    """``index.sqlite`` and ``index.pkl`` of one catalog (see "The index" in the module docstring)."""

    def __init__(self, catalog: Catalog):
        self.catalog = catalog
        self.memory: Snapshot | None = None  # the last snapshot this process read or wrote
        self.deferred = False                # re-keying: notes wait for the rebuild at its end

    @property
    def db_path(self) -> Path:
        return self.catalog.root / INDEX_FILE

    @property
    def cache_path(self) -> Path:
        return self.catalog.root / INDEX_CACHE

    # ------------------------------------------------------------ sqlite
    def _connect(self) -> sqlite3.Connection:
        con = sqlite3.connect(self.db_path, timeout=INDEX_TIMEOUT_S, isolation_level=None)
        try:
            con.execute(f"PRAGMA busy_timeout = {int(INDEX_TIMEOUT_S * 1000)}")
            if str(con.execute("PRAGMA journal_mode").fetchone()[0]).lower() != "wal":
                con.execute("PRAGMA journal_mode = WAL")
            con.execute("PRAGMA synchronous = NORMAL")
            self._check_format(con)
        except BaseException:
            con.close()
            raise
        return con

    @contextmanager
    def _transaction(self, con: sqlite3.Connection, write: bool) -> Iterator[None]:
        con.execute("BEGIN IMMEDIATE" if write else "BEGIN")
        try:
            yield
        except BaseException:
            if con.in_transaction:
                con.execute("ROLLBACK")
            raise
        con.execute("COMMIT")

    @staticmethod
    def _meta(con: sqlite3.Connection) -> dict[str, Any]:
        try:
            return dict(con.execute("SELECT name, value FROM meta").fetchall())
        except sqlite3.OperationalError as exc:
            if "no such table" in str(exc):
                return {}
            raise

    def _check_format(self, con: sqlite3.Connection) -> None:
        """Create the tables, or drop and re-create those of another layout."""
        fmt = _index_format()

        def current() -> bool:
            meta = self._meta(con)
            return meta.get("format") == fmt and {"epoch", "gen"} <= set(meta)

        if current():
            return
        with self._transaction(con, write=True):
            if current():  # made by a concurrent process
                return
            con.execute("DROP TABLE IF EXISTS runs")
            con.execute("DROP TABLE IF EXISTS meta")
            con.execute("CREATE TABLE meta (name TEXT PRIMARY KEY, value)")
            # a store removed keeps an empty row (row and broken NULL) until the next rebuild,
            # so that a reader can tell what changed since the generation it holds
            con.execute("CREATE TABLE runs (name TEXT PRIMARY KEY, ino INTEGER, size INTEGER, "
                        "mtime_ns INTEGER, ctime_ns INTEGER, row TEXT, broken TEXT, gen INTEGER NOT NULL)")
            con.execute("CREATE INDEX runs_gen ON runs (gen)")
            con.executemany("INSERT INTO meta VALUES (?, ?)",
                            [("format", fmt), ("epoch", uuid.uuid4().hex), ("gen", 0)])

    def _discard(self) -> None:
        """Delete a corrupt index (and its cache): the next read rebuilds it from the stores."""
        log.info("the index of %s is damaged: rebuilding it from the stores", self.catalog.root)
        for p in (self.db_path, Path(f"{self.db_path}-wal"), Path(f"{self.db_path}-shm"), self.cache_path):
            try:
                p.unlink(missing_ok=True)
            except OSError:
                pass
        self.memory = None

    @staticmethod
    def _decode(rows: list[tuple]) -> tuple[dict[str, Entry], list[str]]:
        entries, removed = {}, []
        for name, ino, size, mtime, ctime, row, broken in rows:
            if row is None and broken is None:
                removed.append(name)
                continue
            sig = None if ino is None else (ino, size, mtime, ctime)
            entries[name] = (sig, None if row is None else json.loads(row), broken)
        return entries, removed

    def _catch_up(self, con: sqlite3.Connection, snap: Snapshot | None) -> tuple[Snapshot, bool]:
        """``snap`` brought to the index's generation (inside a transaction); whether it changed."""
        meta = self._meta(con)
        epoch, gen = str(meta["epoch"]), int(meta["gen"])
        if snap is None or snap.get("epoch") != epoch or snap.get("gen", gen + 1) > gen:
            rows = con.execute(f"SELECT {_COLUMNS} FROM runs WHERE row IS NOT NULL OR broken IS NOT NULL "
                               "ORDER BY name").fetchall()
            return _snapshot(self._decode(rows)[0], epoch, gen), True
        if snap["gen"] == gen:
            return snap, False
        rows = con.execute(f"SELECT {_COLUMNS} FROM runs WHERE gen > ?", (snap["gen"],)).fetchall()
        entries, removed = self._decode(rows)
        return {**_apply(snap, entries, removed), "gen": gen}, True

    def _store(self, con: sqlite3.Connection, entries: dict[str, Entry], removed: Iterable[str],
               replace: bool = False) -> int | None:
        """Write (inside a write transaction) what differs from the index; the new generation,
        or None if nothing did. ``replace``: the index becomes ``entries`` (a new epoch)."""
        gen = int(self._meta(con)["gen"]) + 1
        values = []
        for name, (sig, row, reason) in entries.items():
            new = (*(sig or (None, None, None, None)), None if row is None else _dumps(row), reason)
            if not replace:
                cur = con.execute(f"SELECT {_COLUMNS} FROM runs WHERE name = ?", (name,)).fetchone()
                if cur is not None and cur[1:] == new:
                    continue
            values.append((name, *new, gen))
        dead = [] if replace else [
            (gen, name) for name in removed
            if con.execute("SELECT 1 FROM runs WHERE name = ? AND (row IS NOT NULL OR broken IS NOT NULL)",
                           (name,)).fetchone()]
        if not (values or dead or replace):
            return None
        if replace:
            con.execute("DELETE FROM runs")
            con.execute("UPDATE meta SET value = ? WHERE name = 'epoch'", (uuid.uuid4().hex,))
        con.executemany("INSERT OR REPLACE INTO runs VALUES (?, ?, ?, ?, ?, ?, ?, ?)", values)
        con.executemany("UPDATE runs SET ino = NULL, size = NULL, mtime_ns = NULL, ctime_ns = NULL, "
                        "row = NULL, broken = NULL, gen = ? WHERE name = ?", dead)
        con.execute("UPDATE meta SET value = ? WHERE name = 'gen'", (gen,))
        return gen

    # ------------------------------------------------------------ the pickled table
    def _load_cache(self) -> Snapshot | None:
        try:
            with open(self.cache_path, "rb") as f, _no_gc():
                snap = pickle.load(f)
        except Exception:  # noqa: BLE001 - missing, truncated, unpicklable: rebuilt from the index
            return None
        if not (isinstance(snap, dict) and snap.get("format") == _index_format()
                and {"epoch", "gen", "sigs", "broken", "frame"} <= set(snap)):
            return None
        return snap

    def _save_cache(self, snap: Snapshot) -> None:
        tmp = self.cache_path.with_name(f"{INDEX_CACHE}.{uuid.uuid4().hex[:8]}.tmp")
        try:
            with open(tmp, "wb") as f:
                pickle.dump(snap, f, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, self.cache_path)
        except OSError:
            tmp.unlink(missing_ok=True)

    # ------------------------------------------------------------ reading and writing
    def read(self) -> Snapshot:
        """The state of ``runs/`` now: index brought up to date with the stores."""
        runs = self.catalog.runs_dir
        try:
            names = _list_names(runs)
        except (FileNotFoundError, NotADirectoryError):
            return _snapshot({})
        verify = self.catalog.verify
        if verify is None:
            verify = len(names) <= VERIFY_MAX_STORES
        listing = _fingerprints(runs, names) if verify else names
        snap = self._retrying(lambda: self._read(listing))
        if snap is None:  # no usable index (e.g. a read-only catalog without one): read every store
            self.memory = None
            return _snapshot(_read_stores(runs, sorted(listing)))
        return snap

    def _retrying(self, work: Any) -> Any:
        """``work()``; a corrupt index is discarded and ``work`` tried once more (rebuilt from the
        stores); None when the index cannot be used (locked past the timeout, not writable)."""
        for attempt in (1, 2):
            try:
                return work()
            except sqlite3.OperationalError:
                return None
            except _CORRUPT:
                if attempt == 2:
                    return None
                self._discard()
            except OSError:
                return None
        return None

    def _read(self, listing: dict[str, Sig] | set[str]) -> Snapshot:
        with closing(self._connect()) as con:
            snap = self.memory
            if snap is None:
                snap = self._load_cache()
            with self._transaction(con, write=False):
                snap, changed = self._catch_up(con, snap)
            stale, gone = _stale(listing, snap["sigs"])
            log.debug("index of %s: %d stores listed (%s), %d to re-read, %d gone", self.catalog.root,
                      len(listing), "stat-ed" if isinstance(listing, dict) else "names only", len(stale), len(gone))
            if stale or gone:
                runs = self.catalog.runs_dir
                entries = _read_stores(runs, stale)
                removed = [n for n in gone if not (runs / f"{n}.zarr").exists()]
                try:
                    with self._transaction(con, write=True):
                        snap, caught_up = self._catch_up(con, snap)
                        gen = self._store(con, entries, removed)
                except sqlite3.OperationalError:  # locked or read-only: right all the same, in memory
                    self.memory = None
                    return _apply(snap, entries, removed)
                changed |= caught_up
                if gen is not None:  # else the index had it all (e.g. a store re-read, unchanged)
                    snap = {**_apply(snap, entries, removed), "gen": gen}
                    changed = True
            if changed:
                self._save_cache(snap)
            self.memory = snap
            return snap

    def note(self, names: Iterable[str]) -> None:
        """Re-read these stores of ``runs/`` (or drop them, gone) into the index; a failure is
        left for the next read to catch up."""
        names = sorted(set(names))
        runs = self.catalog.runs_dir
        if self.deferred or not names or not runs.is_dir():
            return
        entries: dict[str, Entry] = {}
        removed = []
        for name in names:
            path = runs / f"{name}.zarr"
            if path.exists():
                entries[name] = _store_entry(path)
            else:
                removed.append(name)
        for attempt in (1, 2):
            try:
                with closing(self._connect()) as con, self._transaction(con, write=True):
                    self._store(con, entries, removed)
                return
            except sqlite3.OperationalError:
                return
            except _CORRUPT:
                if attempt == 2:
                    return
                self._discard()
            except OSError:
                return

    def rebuild(self, entries: dict[str, Entry]) -> Snapshot:
        """Make the index ``entries`` (every store in ``runs/``), under a new epoch."""
        snap = _snapshot(entries)

        def write() -> Snapshot:
            with closing(self._connect()) as con:
                with self._transaction(con, write=True):
                    gen = self._store(con, entries, (), replace=True)
                    epoch = str(self._meta(con)["epoch"])
            done = {**snap, "epoch": epoch, "gen": gen}
            self._save_cache(done)
            return done

        self.memory = self._retrying(write)
        return snap if self.memory is None else self.memory


