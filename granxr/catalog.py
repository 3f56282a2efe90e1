"""The Zarr catalog: one Zarr v3 store per run, written atomically, opened lazily.

Layout under the catalog root (argument, else ``$GRANXR_CATALOG``, else ``./catalog``)::

    runs/<key>.zarr          the run of each key (key = granxr.scene.run_key: the physics as the
                             simulator uses it, seed and simulator; not the name, not the version)
    outdated/<key>.v<version>[-<n>].zarr
                             superseded stores, kept with their attrs intact: runs of another
                             simulator version replaced by a recomputation, duplicates and
                             broken stores met while re-keying (``.broken`` instead of ``.v…``)
    .tmp/<key>-<uuid>.zarr   runs being written; renamed into runs/ only when complete
    .keys.json               the key scheme the names in runs/ follow (see "Re-keying")
    index.sqlite             the index of runs/ (see "The index"): a cache, rebuilt from the stores
    index.pkl                the index table as last assembled: a cache of index.sqlite
    list.cache               ``granxr catalog list`` of a large catalog as last printed
                             (granxr._listing): served while nothing it shows has changed

A run is written by a :class:`RunWriter` that buffers frames and appends them in chunks (memory
bounded by one chunk, whatever the run length), writes the attrs last (``complete = True``) and
renames the store into ``runs/``. A crashed or interrupted run therefore never appears in
:attr:`Catalog.index`, and a store that is somehow incomplete or unreadable is listed in
:attr:`Catalog.broken` instead of breaking the index. The attrs record how many chunk files
each array has (``chunk_files``): zarr reads a missing chunk as fill values without a word, so a
store with fewer is broken too (stores written before this attr are not checked).

Nothing is deleted to make room. When a store must go to ``runs/<key>.zarr`` and another is
already there, the better one stays the run (complete over broken, then the newer simulator
version; on a tie the one in place) and the other moves, by one atomic rename, to
``outdated/``; only a fresh run that exactly duplicates a current one (a concurrent twin) is
discarded. :attr:`Catalog.index` marks each run ``status`` = ``current`` / ``outdated`` (made by
another version than the installed simulator's) / ``unknown`` (simulator not installed);
:attr:`Catalog.outdated` lists the superseded stores.

Re-keying: :meth:`Catalog.reindex` reads every store's ``scene`` and ``simulator`` attrs,
computes its key with the current rule and renames the stores whose name is not their key (the
first scheme hashed the whole scene, name included), resolving clashes as above. It then writes
``.keys.json`` (the key scheme, each installed simulator's sections). A catalog whose
``.keys.json`` is missing or different is re-keyed once, automatically, the first time a
:class:`Catalog` reads it (``index``, ``is_current``, ``open``, …: so ``granxr.simulate``,
``granxr sweep`` and ``granxr run`` find old-keyed runs). Every step is one atomic rename (or an
atomic rewrite of a ``zarr.json``: the ``key`` attr follows the name, the old one is kept as
``previous_key``); an interrupted re-keying resumes at the next read, and incomplete stores are
never moved into place.

The index: the stores are the source of truth, ``index.sqlite`` (SQLite, WAL journal) a cache of
what :attr:`Catalog.index` and :attr:`Catalog.broken` need, so that reading them does not re-read
every store. It has one row per store in ``runs/``: its name, the fingerprint of its
``zarr.json`` (inode, size, mtime, ctime), and the flat index row as JSON or the reason the store
is broken. ``status`` depends on the simulators installed where the catalog is read, and
``path`` on how its root is spelt: both are computed at read time.

* Writers keep it in step: a commit, a store moved aside, :meth:`Catalog.remove`, re-keying.
  Each write is one short transaction that bumps a generation counter; SQLite's ``busy_timeout``
  lets many processes commit into one catalog at once. A write that fails (the index locked for
  longer than :data:`INDEX_TIMEOUT_S`, a read-only catalog) is skipped: the next read catches up.
* Every read lists ``runs/`` and, in a catalog of at most :data:`VERIFY_MAX_STORES` stores (or
  with ``Catalog(verify=True)``, ``granxr catalog list --verify``), stats each ``zarr.json``. It
  re-reads the stores that are new, or whose fingerprint changed (replaced or edited by hand:
  seen only when stat-ing), drops the rows of stores gone, and re-reads the broken stores and
  those whose ``zarr.json`` changed less than :data:`RACY_NS` before it was fingerprinted (a
  later edit could keep its timestamps). What it re-read goes back into the index. A read that
  cannot write the index still returns the stores' state, computed in memory; a catalog whose
  index cannot be opened at all is scanned. Above :data:`VERIFY_MAX_STORES` a read costs one
  directory listing, not one stat a store (10⁵ stats take ~0.4 s): a store edited in place by
  hand is then seen by :meth:`Catalog.open` (which records it), a verifying read or a reindex.
* An edit that leaves ``zarr.json`` alone (a chunk file deleted or replaced by hand) is not
  seen by reads: :meth:`Catalog.open` checks the chunk files and records a store it finds broken;
  :meth:`Catalog.reindex` (``granxr catalog reindex``) re-reads every store and rebuilds the index.
* A missing, corrupt or other-format ``index.sqlite`` is rebuilt silently from the stores;
  ``index.pkl`` holds the assembled table of one generation, which a reader patches with the
  rows changed since (each row records the generation of its last change; a store removed leaves
  an empty row). It is a pickle, trusted like the rest of the catalog: delete it if in doubt.

Chunking suits the analyses: time long (whole run when it fits ~4 MB a chunk), particles split
in blocks of :data:`PARTICLE_CHUNK`, escape trajectories in blocks of :data:`TRAJECTORY_CHUNK`.

:meth:`Catalog.open` gives a dask-backed Dataset; :meth:`Catalog.open_sweep` stacks runs along
the scene fields that vary (dims named after the flat field names, e.g. ``boundary``, ``box``,
``tracer_radius``), lazily; :meth:`Catalog.open_tree` gives an ``xarray.DataTree``.
"""

from __future__ import annotations

import datetime as _dt
import functools
import gc
import hashlib
import itertools
import json
import logging
import os
import pickle
import re
import shutil
import sqlite3
import sys
import time as _time
import uuid
import warnings
from collections.abc import Hashable, Iterable, Iterator
from contextlib import closing, contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import pandas as pd

from granxr import _listing, schema
from granxr._listing import default_root
from granxr.scene import KEY_LENGTH, PROTOCOL_FIELDS, Scene, run_key
from granxr.units import system_attrs

log = logging.getLogger(__name__)

if TYPE_CHECKING:
    import xarray as xr
    from tqdm import tqdm

PARTICLE_CHUNK = 128
TRAJECTORY_CHUNK = 64
#: target bytes of one stored chunk (time × PARTICLE_CHUNK particles × spatial)
BUFFER_BYTES = 4 * 2**20
#: the most the writer buffers (all variables, all particles) before appending a block
BUFFER_TOTAL_BYTES = 256 * 2**20
#: the key rule (granxr.scene.run_key); 1 was the hash of the whole canonical scene
KEY_SCHEME = 2
KEYS_FILE = ".keys.json"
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
#: the attr with each array's number of chunk files, written at commit
CHUNKS_ATTR = "chunk_files"


def store_encoding(ds: xr.Dataset, append_dim: str, chunk_len: int) -> dict[str, dict[str, Any]]:
    """Zarr encoding of a run as the catalog stores it: ``chunk_len`` along ``append_dim``,
    particles and trajectories in blocks of PARTICLE_CHUNK / TRAJECTORY_CHUNK, other dims whole;
    float trajectories uncompressed."""
    fixed: dict[Hashable, int] = {"particle": PARTICLE_CHUNK, "trajectory": TRAJECTORY_CHUNK}
    enc: dict[str, dict[str, Any]] = {}
    for name, var in ds.variables.items():
        if not var.dims:
            continue
        enc[str(name)] = {"chunks": tuple(
            chunk_len if d == append_dim else min(fixed.get(d, n), n)
            for d, n in zip(var.dims, var.shape))}
        if var.dtype.kind == "f" and var.ndim >= 2:
            # trajectories barely compress (~9 %) and decoding triples the read cost
            enc[str(name)]["compressors"] = None
    return enc


warnings.filterwarnings("ignore", message=".*Consolidated metadata is currently not part.*")


def versions() -> dict[str, str]:
    import numba
    import xarray as xr
    import zarr

    import granxr

    return {"granxr": granxr.__version__, "numpy": np.__version__, "numba": numba.__version__,
            "xarray": xr.__version__, "zarr": zarr.__version__}


def _labelled(name: str, data: Any) -> xr.Variable:
    import xarray as xr

    spec = schema.VARIABLES.get(name) or schema.COORDS.get(name)
    if spec is None:
        raise KeyError(f"{name!r} is not a schema variable")
    arr = np.asarray(data)
    if arr.dtype.kind in "UT":  # variable-length strings: in the zarr v3 spec, unlike fixed UTF-32
        arr = arr.astype(object)
    if arr.ndim != len(spec.dims):
        raise ValueError(f"{name!r}: expected {len(spec.dims)} dims {spec.dims}, got shape {arr.shape}")
    attrs = {} if name in ("spatial", "species", "type") else schema.attrs_for(name)
    return xr.Variable(spec.dims, arr, attrs)


class RunWriter:
    """Streams one run into a temporary Zarr store; :meth:`commit` makes it complete.

    Simulators call :meth:`write_static` once (coordinates and per-particle variables), then
    :meth:`append` repeatedly with blocks along one dimension (``time`` for stationary runs,
    ``trajectory`` for escape runs), named and labelled after :mod:`granxr.schema`. Extra run
    attributes go in :attr:`attrs`. Use it as a context manager (the catalog does): an exception
    aborts and deletes the temporary store.
    """

    def __init__(self, catalog: Catalog, scene: Scene, simulator: Any, progress: bool = False):
        self.catalog = catalog
        self.scene = scene
        self.simulator = simulator
        self.key = run_key(scene, simulator)
        self.path = catalog.tmp_dir / f"{self.key}-{uuid.uuid4().hex[:8]}.zarr"
        self.attrs: dict[str, Any] = {}
        self._static: dict[str, xr.Variable] = {}
        self._late: dict[str, xr.Variable] = {}
        self._buffer: list[dict[str, np.ndarray]] = []
        self._buffered = 0
        self._append_dim: str | None = None
        self._chunk_len: int | None = None
        self._created = False
        self._t0 = _time.perf_counter()
        self._bar: tqdm[Any] | None = None
        self._progress = progress
        self.n_appended = 0

    # ---------------------------------------------------------------- simulator side
    def write_static(self, **arrays: Any) -> None:
        """Coordinates and variables without the append dimension (radius, mass, species, …);
        after the first block was flushed (e.g. results known only at the end of the run, such
        as the online correlators), they are written at :meth:`commit`."""
        for name, data in arrays.items():
            (self._late if self._created else self._static)[name] = _labelled(name, data)

    def append(self, dim: str, **arrays: Any) -> None:
        """A block of frames along ``dim``: arrays whose first axis is ``dim`` (and ``dim`` itself
        as coordinate values when it is a coordinate, e.g. ``time=...``)."""
        if self._append_dim is None:
            self._append_dim = dim
        elif dim != self._append_dim:
            raise ValueError(f"append along {dim!r} after appending along {self._append_dim!r}")
        block = {k: np.asarray(v) for k, v in arrays.items()}
        lengths = {v.shape[0] for v in block.values()}
        if len(lengths) != 1:
            raise ValueError(f"append: inconsistent block lengths {sorted(lengths)}")
        n = lengths.pop()
        if n == 0:
            return
        if self._chunk_len is None:
            self._chunk_len = self._choose_chunk(dim, block)
        self._buffer.append(block)
        self._buffered += n
        while self._buffered >= self._chunk_len:
            self._flush(self._chunk_len)

    def progress(self, done: float, total: float) -> None:
        """Report progress (e.g. simulated time out of the total); a bar only if asked for."""
        if not self._progress:
            return
        if self._bar is None:
            from tqdm.auto import tqdm

            self._bar = tqdm(total=float(total), desc=self.scene.name, unit="t", leave=False,
                             bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.4g}/{total:.4g} "
                                        "[{elapsed}<{remaining}]")
        self._bar.n = min(float(done), float(total))
        self._bar.refresh()

    # ---------------------------------------------------------------- internals
    def _choose_chunk(self, dim: str, block: dict[str, np.ndarray]) -> int:
        if dim == "trajectory":
            return TRAJECTORY_CHUNK
        frame = max(v[0].nbytes for v in block.values())
        per_chunk_frame = max(frame * min(1.0, PARTICLE_CHUNK / max(1, self._n_particles(block))), 1)
        all_vars_frame = max(1, sum(v[0].nbytes for v in block.values()))
        total = self.scene.run.n_frames
        return int(max(16, min(total, BUFFER_BYTES // int(per_chunk_frame),
                               BUFFER_TOTAL_BYTES // all_vars_frame)))

    @staticmethod
    def _n_particles(block: dict[str, np.ndarray]) -> int:
        return max((v.shape[1] for v in block.values() if v.ndim >= 2), default=1)

    def _encoding(self, ds: xr.Dataset) -> dict[str, dict[str, Any]]:
        # only called when flushing appended data: the first append set both
        assert self._append_dim is not None and self._chunk_len is not None
        return store_encoding(ds, self._append_dim, self._chunk_len)

    def _flush(self, n: int | None = None) -> None:
        if not self._buffer:
            return
        merged = {k: np.concatenate([b[k] for b in self._buffer]) for k in self._buffer[0]}
        total = next(iter(merged.values())).shape[0]
        n = total if n is None else n
        head = {k: v[:n] for k, v in merged.items()}
        rest = {k: v[n:] for k, v in merged.items()}
        self._buffer = [rest] if total > n else []
        self._buffered = total - n
        variables = {k: _labelled(k, v) for k, v in head.items()}
        if not self._created:
            variables.update(self._static)
            ds = self._dataset(variables)
            ds.attrs.update(self._base_attrs(complete=False))
            self.catalog.tmp_dir.mkdir(parents=True, exist_ok=True)
            ds.to_zarr(self.path, mode="w-", zarr_format=3, consolidated=False,
                       encoding=self._encoding(ds))
            self._created = True
        else:
            ds = self._dataset(variables)
            ds.to_zarr(self.path, append_dim=self._append_dim, zarr_format=3, consolidated=False)
        self.n_appended += n

    @staticmethod
    def _dataset(variables: dict[str, xr.Variable]) -> xr.Dataset:
        import xarray as xr

        coords = {k: v for k, v in variables.items() if k in schema.COORDS}
        data = {k: v for k, v in variables.items() if k not in schema.COORDS}
        return xr.Dataset(data, coords=coords)

    def _base_attrs(self, complete: bool) -> dict[str, Any]:
        v = versions()
        return {
            "schema": schema.SCHEMA,
            "scene": self.scene.to_json(),
            "key": self.key,
            "simulator": self.simulator.name,
            "simulator_version": str(self.simulator.version),
            "granxr_version": v["granxr"],
            "versions": json.dumps(v, sort_keys=True),
            "seed": int(self.scene.seed),
            "protocol": self.scene.protocol.kind,
            "boundary": self.scene.boundary.kind,
            "box": float(self.scene.system.box),
            "effects": ",".join(sorted(self.scene.effects)),
            "wall_time_s": float(_time.perf_counter() - self._t0),
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "complete": bool(complete),
            "frames": self.scene.run.frames,
            "record_particles": int(self.scene.run.record_particles),
            **system_attrs(self.scene),
        }

    # ---------------------------------------------------------------- completion
    def commit(self) -> Path:
        """Flush, write the final attrs and move the store into ``runs/`` atomically (see the
        module docstring for a store already there); returns where the store went."""
        import zarr

        if self._buffer:
            self._flush()
        if not self._created:
            if not self._static:
                raise RuntimeError(f"simulator {self.simulator.name!r} wrote no data")
            ds = self._dataset(dict(self._static))
            ds.attrs.update(self._base_attrs(complete=False))
            self.catalog.tmp_dir.mkdir(parents=True, exist_ok=True)
            ds.to_zarr(self.path, mode="w-", zarr_format=3, consolidated=False,
                       encoding=self._encoding(ds))
            self._created = True
        if self._late:
            self._dataset(self._late).to_zarr(self.path, mode="a", zarr_format=3, consolidated=False)
        group = zarr.open_group(self.path, mode="r+")
        attrs = self._base_attrs(complete=True)
        attrs.update({k: _jsonable(v) for k, v in self.attrs.items()})
        attrs[CHUNKS_ATTR] = json.dumps(_chunk_counts(self.path), sort_keys=True)
        import xarray as xr

        schema.validate(xr.open_zarr(self.path, consolidated=False).assign_attrs(attrs))
        group.attrs.update(attrs)
        # an outdated (older simulator version) or broken run in place goes to outdated/;
        # a concurrent twin (complete, same version) already in place wins, this one is dropped
        final, _ = self.catalog._install(self.path, self.key, keep_equal=False)
        if self._bar is not None:
            self._bar.close()
        return final

    def abort(self) -> None:
        if self._bar is not None:
            self._bar.close()
        shutil.rmtree(self.path, ignore_errors=True)

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()


def _version_order(version: Any) -> tuple:
    """Sort key of a simulator version: numeric parts as numbers ("10" > "9"), then text."""
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p)
                 for p in re.split(r"[.\-+_]", str(version)))


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


def _with_unit_attrs(ds: xr.Dataset) -> xr.Dataset:
    """A store written before granxr.units (units such as ``"length/time"``) labelled as a new
    one is: CF units, ``dimensionality``, the dataset's unit system (nothing is rewritten on disk)."""
    if "units_system" in ds.attrs:
        return ds
    for name in ds.variables:
        if str(name) in schema.VARIABLES or str(name) in schema.COORDS:
            ds[name].attrs.update(schema.attrs_for(str(name)))
    try:
        ds.attrs.update(system_attrs(Scene.model_validate_json(ds.attrs["scene"])))
    except (KeyError, ValueError):
        pass
    return ds


class BrokenRun(ValueError, KeyError):
    """A store in ``runs/`` that cannot be read as a complete run (unreadable or incomplete
    attrs, chunk files missing); a KeyError too, as a run that is not there."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


# ---------------------------------------------------------------------- reading stores
def _read_attrs(path: Path) -> dict[str, Any]:
    meta = json.loads((path / "zarr.json").read_text())
    return meta.get("attributes", {})


def _count_files(folder: str, skip: str | None = None) -> int:
    """Files below ``folder`` (recursively), not counting ``skip`` at its top."""
    n, stack, top = 0, [folder], True
    while stack:
        with os.scandir(stack.pop()) as entries:
            for e in entries:
                if e.is_dir(follow_symlinks=False):
                    stack.append(e.path)
                elif not (top and e.name == skip):
                    n += 1
        top = False
    return n


def _chunk_counts(store: Path) -> dict[str, int]:
    """Array name -> number of chunk files (every file of the array but its zarr.json)."""
    with os.scandir(store) as entries:
        return {e.name: _count_files(e.path, skip="zarr.json")
                for e in entries if e.is_dir(follow_symlinks=False)}


def _check_chunks(path: Path, attrs: dict[str, Any]) -> None:
    """ValueError naming the arrays with fewer chunk files than the attrs record."""
    spec = attrs.get(CHUNKS_ATTR)
    if spec is None:  # written before the attr existed
        return
    want = json.loads(spec) if isinstance(spec, str) else spec
    base = os.fspath(path)
    missing = []
    for name, n in sorted(want.items()):
        try:
            have = _count_files(f"{base}/{name}", skip="zarr.json")
        except (FileNotFoundError, NotADirectoryError):
            missing.append(f"{name} (no array)")
            continue
        if have < int(n):
            missing.append(f"{name} ({int(n) - have} of {int(n)} chunk files missing)")
    if missing:
        raise ValueError(f"missing data: {', '.join(missing)}")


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
               collisions_total=attrs.get("collisions_total"))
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


#: index columns that describe a run's bookkeeping, not its physics
_NOT_PHYSICS = frozenset({"key", "name", "status", "path", "created", "wall_time_s", "collisions_total",
                          "simulator_version"})


def display_columns(df: pd.DataFrame) -> list[str]:
    """The index columns worth showing for these runs (``catalog list``, the notebook view): key,
    name, status and the fields that differ between the runs (a few identifying ones when there
    is only one run), then the wall time."""
    varying = [c for c in df.columns if c not in _NOT_PHYSICS and _varies(df[c])]
    if not varying:
        varying = [c for c in ("simulator", "protocol", "boundary", "box", "n_particles", "seed")
                   if c in df.columns]
    return [c for c in ("key", "name", "status") if c in df.columns] + varying + \
        [c for c in ("wall_time_s",) if c in df.columns]


def _varies(col: pd.Series) -> bool:
    """The column holds values that print differently (``astype(str)``, as shown), quickly."""
    kind = col.dtype.kind
    if kind in "iub" or isinstance(col.dtype, pd.StringDtype):  # equal values print alike
        return col.nunique(dropna=False) > 1
    if kind == "f":  # so do equal floats, but for 0.0 and -0.0
        n = col.nunique(dropna=False)
        if n != 1:
            return n > 1
        signs = np.signbit(col.to_numpy())
        return bool(signs.any() and not signs.all())
    return len({str(v) for v in pd.unique(col.to_numpy(dtype=object))}) > 1


def _is_range(v: Any) -> bool:
    """A search range: a 2-tuple of numbers or None (not a list of two values)."""
    return (isinstance(v, tuple) and len(v) == 2 and any(x is not None for x in v)
            and all(x is None or (isinstance(x, (int, float, np.number)) and not isinstance(x, bool))
                    for x in v))


class Catalog:
    """A folder of runs (see module docstring). Cheap to create; the index is read on demand.

    The first read of a catalog whose store names follow an older key scheme re-keys it
    (:meth:`reindex`), once per :class:`Catalog` object."""

    def __init__(self, root: str | os.PathLike | None = None, verify: bool | None = None):
        """``verify``: whether reads stat every store (True), list ``runs/`` only (False), or the
        first up to :data:`VERIFY_MAX_STORES` stores and the second above (None)."""
        self.root = Path(root) if root is not None else default_root()
        self.verify = verify
        self._keys_checked = False
        #: key -> store that could not be renamed to its key (read-only catalog), read in place
        self._aliases: dict[str, Path] = {}

    @property
    def _idx(self) -> _Index:
        idx = self.__dict__.get("_index")
        if idx is None:
            idx = self.__dict__["_index"] = _Index(self)
        return idx

    def __getstate__(self) -> dict[str, Any]:  # e.g. sent to dask workers: without the index table
        state = self.__dict__.copy()
        state.pop("_index", None)
        return state

    # ---------------------------------------------------------------- paths
    @property
    def runs_dir(self) -> Path:
        return self.root / "runs"

    @property
    def outdated_dir(self) -> Path:
        return self.root / "outdated"

    @property
    def tmp_dir(self) -> Path:
        return self.root / ".tmp"

    def path_of(self, key: str) -> Path:
        """Where the run of ``key`` lives (``runs/<key>.zarr``), whether or not it exists."""
        return self.runs_dir / f"{key}.zarr"

    def _run_path(self, key: str) -> Path:
        """The store to read for ``key`` (after re-keying the catalog if it needs it)."""
        self._ensure_keys()
        path = self.path_of(key)
        if key in self._aliases and not path.exists():
            return self._aliases[key]
        return path

    def _read_attrs(self, path: Path) -> dict[str, Any]:
        return _read_attrs(path)

    def _attrs_or_none(self, path: Path) -> dict[str, Any] | None:
        try:
            attrs = self._read_attrs(path)
        except (OSError, ValueError):
            return None
        return attrs if isinstance(attrs, dict) else None

    def is_complete(self, key: str) -> bool:
        a = self._attrs_or_none(self._run_path(key))
        return bool(a and a.get("complete"))

    def is_current(self, key: str, simulator: Any) -> bool:
        """Complete *and* made by this version of ``simulator``: a run of an older version
        (whose trajectories may differ) is re-run, never silently reused."""
        a = self._attrs_or_none(self._run_path(key))
        return (a is not None and bool(a.get("complete")) and a.get("simulator") == simulator.name
                and str(a.get("simulator_version")) == str(simulator.version))

    def writer(self, scene: Scene, simulator: Any, progress: bool = False) -> RunWriter:
        return RunWriter(self, scene, simulator, progress=progress)

    # ---------------------------------------------------------------- placing stores
    def _rank(self, path: Path) -> tuple:
        """Which of two stores for one key is the run: complete over not, then newer version."""
        a = self._attrs_or_none(path)
        if not (a and a.get("complete")):
            return (0, ())
        return (1, _version_order(a.get("simulator_version")))

    def _move_aside(self, path: Path, key: str) -> Path | None:
        """Rename ``path`` into ``outdated/<key>.v<version>[-n].zarr`` (``.broken`` when it is not
        complete); None if it was gone (moved by a concurrent process)."""
        a = self._attrs_or_none(path) or {}
        tag = (f"v{a['simulator_version']}" if a.get("complete") and "simulator_version" in a
               else "broken")
        tag = re.sub(r"[^\w.+-]", "_", tag)
        self.outdated_dir.mkdir(parents=True, exist_ok=True)
        for n in itertools.count(1):
            dest = self.outdated_dir / (f"{key}.{tag}.zarr" if n == 1 else f"{key}.{tag}-{n}.zarr")
            if dest.exists():
                continue
            try:
                os.rename(path, dest)
                log.info("moved %s aside to %s", path.name, dest)
                if path.parent == self.runs_dir:
                    self._idx.note([path.stem])
                return dest
            except OSError:
                if not path.exists():
                    return None
                if dest.exists():  # taken meanwhile
                    continue
                raise
        raise AssertionError("unreachable")  # pragma: no cover

    def _make_runs_dir(self) -> None:
        if self.runs_dir.is_dir():
            return
        self.root.mkdir(parents=True, exist_ok=True)
        try:
            self.runs_dir.mkdir()
        except FileExistsError:
            return
        self._write_keys_file()  # a new catalog: every name it gets follows this key scheme

    def _install(self, src: Path, key: str, keep_equal: bool) -> tuple[Path, list[Path]]:
        """Move the store ``src`` to ``runs/<key>.zarr`` by an atomic rename. If a store is
        already there, the better (:meth:`_rank`) stays the run, the other goes to outdated/;
        on a tie the store in place stays and ``src`` goes to outdated/ (``keep_equal``) or is
        deleted (a fresh twin of a current run). Returns (where ``src`` went, stores moved aside)."""
        try:
            return self._place(src, key, keep_equal)
        finally:  # the index follows runs/<key>.zarr and the name src had in runs/
            self._idx.note([key] + ([src.stem] if src.parent == self.runs_dir else []))

    def _place(self, src: Path, key: str, keep_equal: bool) -> tuple[Path, list[Path]]:
        final = self.path_of(key)
        self._make_runs_dir()
        aside: list[Path] = []
        error: OSError | None = None
        for _ in range(20):
            try:
                os.rename(src, final)
                return final, aside
            except OSError as exc:
                if not src.exists():
                    raise
                error = exc
            if not final.exists():
                continue  # moved away meanwhile: retry
            mine, theirs = self._rank(src), self._rank(final)
            if mine > theirs:
                moved = self._move_aside(final, key)
                if moved is not None:
                    aside.append(moved)
                continue
            if mine == theirs and not keep_equal:
                shutil.rmtree(src, ignore_errors=True)
                return final, aside
            moved = self._move_aside(src, key)
            if moved is None:
                raise FileNotFoundError(f"store {src} vanished while being placed")
            return moved, aside
        raise RuntimeError(f"could not move run {key} into {final}: {error}")

    # ---------------------------------------------------------------- re-keying
    @staticmethod
    def _key_rule() -> tuple[dict[str, Any], dict[str, list[str]]]:
        """What the names in runs/ depend on: (the key scheme, the default sections and the
        protocol fields each protocol reads; the sections each installed simulator reads)."""
        from granxr.plugins import Simulator, list_simulators

        rule = {"key_scheme": KEY_SCHEME, "default_sections": sorted(Simulator.sections),
                "protocol_fields": {k: sorted(v) for k, v in PROTOCOL_FIELDS.items()}}
        return rule, {name: sorted(cls.sections) for name, cls in list_simulators(warn=False).items()}

    def _read_keys_file(self) -> dict[str, Any]:
        try:
            data = json.loads((self.root / KEYS_FILE).read_text())
        except (OSError, ValueError):
            return {}
        return data if isinstance(data, dict) else {}

    def _write_keys_file(self) -> None:
        """Record the key rule the names follow; simulators recorded by another installation
        (not installed here) are kept, so environments with other plugins share a catalog."""
        rule, sims = self._key_rule()
        old = self._read_keys_file()
        if all(old.get(k) == v for k, v in rule.items()) and isinstance(old.get("simulators"), dict):
            sims = {**old["simulators"], **sims}
        tmp = self.root / f"{KEYS_FILE}.{uuid.uuid4().hex[:8]}"
        tmp.write_text(json.dumps({**rule, "simulators": sims}, sort_keys=True, indent=1))
        os.replace(tmp, self.root / KEYS_FILE)

    def _keys_file_current(self) -> bool:
        """The names follow the current rule for every simulator installed here."""
        rule, sims = self._key_rule()
        old = self._read_keys_file()
        recorded = old.get("simulators")
        if not isinstance(recorded, dict) or any(old.get(k) != v for k, v in rule.items()):
            return False
        return all(recorded.get(name, rule["default_sections"]) == sections
                   for name, sections in sims.items())

    def _ensure_keys(self) -> None:
        """Re-key the catalog once if its ``.keys.json`` is missing or out of date."""
        if self._keys_checked:
            return
        self._keys_checked = True
        if not self.runs_dir.is_dir() or self._keys_file_current():
            return
        log.info("re-keying %s to the current key scheme", self.root)
        try:
            self._reindex(rebuild=False)  # the index follows the renames; reads catch up the rest
        except OSError as exc:  # e.g. a read-only catalog: its runs are read where they are
            warnings.warn(f"granxr: could not re-key catalog {self.root} ({exc}); run "
                          f"`granxr catalog reindex` with write access", RuntimeWarning, stacklevel=3)

    def _set_attrs(self, path: Path, **attrs: Any) -> None:
        """Update a store's attrs by an atomic rewrite of its zarr.json."""
        meta_path = path / "zarr.json"
        meta = json.loads(meta_path.read_text())
        meta.setdefault("attributes", {}).update(attrs)
        self.tmp_dir.mkdir(parents=True, exist_ok=True)
        tmp = self.tmp_dir / f"zarr-json-{uuid.uuid4().hex[:8]}"
        try:
            tmp.write_text(json.dumps(meta, indent=2))
            os.replace(tmp, meta_path)
        finally:
            tmp.unlink(missing_ok=True)
        if path.parent == self.runs_dir:
            self._idx.note([path.stem])

    def reindex(self) -> list[dict[str, str]]:
        """Rename every complete store in ``runs/`` whose name is not its key (computed from its
        ``scene`` and ``simulator`` attrs by the current rule) to its key; nothing is deleted.

        A clash (the key's store exists: e.g. two old runs of scenes that differ only by name)
        keeps the better store as the run (complete, then newer simulator version, then the one
        in place) and moves the other to ``outdated/``. Incomplete or unreadable stores are left
        where they are (:attr:`broken`), and so are the runs of a simulator not installed here
        (the sections it reads are unknown). Stores an interrupted older granxr left in ``.tmp/``
        (``*.replaced-*``) are moved to ``outdated/``. Then writes ``.keys.json``.

        It also rebuilds the index (``index.sqlite``, see the module docstring) from the stores:
        the way to have it see stores edited in place by hand beyond their ``zarr.json`` (a chunk
        file deleted or replaced). With a progress bar on stderr when there are many stores
        (:data:`PROGRESS_MIN_STORES`).

        Returns one dict per store moved: ``store`` (its old name), ``key``, ``path`` (where it
        went) and ``action``: ``renamed`` | ``outdated`` or ``duplicate`` (kept in outdated/, the
        run of its key being of another or the same simulator version) | ``displaced`` (a store
        that was at the key, ranked lower and went to outdated/).
        """
        return self._reindex(rebuild=True)

    def _reindex(self, rebuild: bool) -> list[dict[str, str]]:
        """:meth:`reindex`; without ``rebuild`` only the renames (each noted in the index)."""
        from granxr.plugins import simulator_class

        moves: list[dict[str, str]] = []
        failed: list[str] = []
        if self.tmp_dir.is_dir():
            for old in sorted(self.tmp_dir.glob("*.replaced-*")):
                try:
                    dest = self._move_aside(old, old.name.split(".")[0])
                except OSError as exc:
                    failed.append(f"{old}: {exc}")
                    continue
                if dest is not None:
                    moves.append({"store": old.name, "key": dest.name.split(".")[0],
                                  "path": str(dest), "action": "outdated"})
        stores = sorted(self.runs_dir.glob("*.zarr")) if self.runs_dir.is_dir() else []
        entries: dict[str, Entry] = {}  # the index, read in the same pass
        touched: set[str] = set()       # names whose store a rename changed: read again after
        bar = _progress(len(stores), "reindex", always=True) if rebuild else None
        self._idx.deferred = rebuild
        try:
            for path in stores:
                if bar is not None:
                    bar.update()
                sig = _fingerprint(path) if rebuild else None
                try:
                    attrs = self._read_attrs(path)
                    if not attrs.get("complete"):
                        if rebuild:
                            entries[path.stem] = _store_entry(path, sig, attrs)
                        continue
                    scene = Scene.model_validate_json(attrs["scene"])
                    if rebuild:
                        entries[path.stem] = _store_entry(path, sig, attrs, scene)
                    cls = simulator_class(str(attrs.get("simulator") or scene.simulator))
                    if cls is None:  # its sections are unknown here: left under the name it has
                        continue
                    key = run_key(scene, cls)
                except Exception:  # noqa: BLE001 - broken (or moved meanwhile): left as it is
                    if rebuild:
                        entries.setdefault(path.stem, _store_entry(path, sig))
                    continue
                if path.stem == key:
                    continue
                touched |= {path.stem, key}
                self._rekey(path, key, attrs, moves, failed)
        finally:
            self._idx.deferred = False
            if bar is not None:
                bar.close()
        if rebuild:
            for name in touched:
                entries.pop(name, None)
                if self.path_of(name).exists():
                    entries[name] = _store_entry(self.path_of(name))
            if stores or self._idx.db_path.exists():
                self._idx.rebuild(entries)
        self._keys_checked = True
        if failed:  # .keys.json stays out of date: the next read tries again
            raise OSError(f"could not re-key {len(failed)} store(s): {'; '.join(failed[:3])}")
        if self.runs_dir.is_dir():
            self._write_keys_file()
        return moves

    def _rekey(self, path: Path, key: str, attrs: dict[str, Any], moves: list[dict[str, str]],
               failed: list[str]) -> None:
        """Rename the store ``path`` to ``key`` (see :meth:`reindex`), recording what moved."""
        try:
            self._set_attrs(path, key=key, previous_key=attrs.get("key", path.stem))
            dest, aside = self._install(path, key, keep_equal=True)
        except FileNotFoundError:  # re-keyed by a concurrent process
            return
        except (OSError, RuntimeError) as exc:  # e.g. read-only: read it where it is
            self._aliases.setdefault(key, path)
            failed.append(f"{path}: {exc}")
            return
        for a in aside:
            moves.append({"store": key, "key": key, "path": str(a), "action": "displaced"})
        if dest == self.path_of(key):
            action = "renamed"
        else:  # kept in outdated/: the same version as the run (a duplicate) or another
            run = self._attrs_or_none(self.path_of(key)) or {}
            same = str(run.get("simulator_version")) == str(attrs.get("simulator_version"))
            action = "duplicate" if same else "outdated"
        moves.append({"store": path.stem, "key": key, "path": str(dest), "action": action})

    # ---------------------------------------------------------------- index
    def _status(self, attrs: dict[str, Any]) -> str:
        from granxr.plugins import simulator_class

        cls = simulator_class(str(attrs.get("simulator")))
        if cls is None:
            return "unknown"
        return "current" if str(cls.version) == str(attrs.get("simulator_version")) else "outdated"

    def _runs_now(self) -> Snapshot:
        """The runs in ``runs/`` now, through the index (see "The index")."""
        self._ensure_keys()
        return self._idx.read()

    def _scan(self) -> Snapshot:
        """The runs in ``runs/`` now, every store read (what the index must agree with)."""
        self._ensure_keys()
        if not self.runs_dir.is_dir():
            return _snapshot({})
        return _snapshot(_read_stores(self.runs_dir, sorted(_list_runs(self.runs_dir))))

    def _statuses(self, frame: pd.DataFrame) -> np.ndarray:
        sims, sim_names = pd.factorize(frame["simulator"].to_numpy(dtype=object), use_na_sentinel=False)
        vers, ver_names = pd.factorize(frame["simulator_version"].to_numpy(dtype=object), use_na_sentinel=False)
        codes, pairs = pd.factorize(sims * len(ver_names) + vers)  # each (simulator, version) once
        status = [self._status({"simulator": sim_names[p // len(ver_names)],
                                "simulator_version": ver_names[p % len(ver_names)]}) for p in pairs.tolist()]
        return np.array(status, dtype=object)[codes]

    def _index_of(self, snap: Snapshot) -> pd.DataFrame:
        frame = snap["frame"]
        if frame.empty:
            return pd.DataFrame(columns=["key", "simulator", "name", "status", "wall_time_s", "created"])
        df = frame.assign(status=self._statuses(frame),
                          path=str(self.runs_dir) + os.sep + frame["key"] + ".zarr")
        first = ["key", "simulator", "name", "status", "protocol", "boundary", "box", "n_particles"]
        return df[first + [c for c in df.columns if c not in first]].set_index("key", drop=False)

    def _broken_of(self, snap: Snapshot) -> pd.DataFrame:
        rows = [{"key": name, "path": str(self.path_of(name)), "reason": reason}
                for name, reason in sorted(snap["broken"].items())]
        return pd.DataFrame(rows, columns=["key", "path", "reason"])

    def _listing_cacheable(self, snap: Snapshot) -> bool:
        """Whether ``catalog list`` of ``snap`` may be kept in ``list.cache`` (:mod:`granxr._listing`):
        a read of a large catalog that stat-ed nothing, in step with ``index.sqlite``, with every
        store's fingerprint trusted (a read re-reads the others)."""
        sigs = snap["sigs"]
        large = self.verify is False or (self.verify is None and len(sigs) > VERIFY_MAX_STORES)
        return (large and snap is self._idx.memory and snap["gen"] >= 0
                and all(sig is not None for sig in sigs.values()))

    def _save_listing(self, snap: Snapshot, text: str, sources: list[str]) -> None:
        """Keep ``text``, the ``catalog list`` of ``snap``, in ``list.cache`` if it may be."""
        if not self._listing_cacheable(snap):
            return
        from granxr.plugins import list_simulators

        files = sources + [str(getattr(sys.modules.get(cls.__module__), "__file__", None))
                           for cls in list_simulators(warn=False).values()]
        _listing.save(self.root, snap["sigs"], [str(snap["epoch"]), str(snap["gen"])], files, text)

    def _tables(self) -> tuple[pd.DataFrame, pd.DataFrame]:
        """(:attr:`index`, :attr:`broken`) of one read of the catalog."""
        snap = self._runs_now()
        return self._index_of(snap), self._broken_of(snap)

    @property
    def index(self) -> pd.DataFrame:
        """One row per complete run in ``runs/``: key, simulator, status (current | outdated |
        unknown), flat scene fields (name included), wall time, created."""
        return self._index_of(self._runs_now())

    @property
    def broken(self) -> pd.DataFrame:
        """The stores in ``runs/`` that are not complete runs: key, path, reason."""
        return self._broken_of(self._runs_now())

    @property
    def outdated(self) -> pd.DataFrame:
        """The superseded stores kept in ``outdated/``: key, name, simulator, simulator_version,
        status (``outdated``: another version than the key's run, or no run left | ``duplicate``:
        the same version as the key's run | ``broken``), created, path."""
        cols = ["key", "name", "simulator", "simulator_version", "status", "created", "path"]
        self._ensure_keys()
        rows = []
        for path in sorted(self.outdated_dir.glob("*.zarr")) if self.outdated_dir.is_dir() else []:
            a = self._attrs_or_none(path) or {}
            key = str(a.get("key") or path.name.split(".")[0])
            try:
                name = json.loads(a["scene"]).get("name")
            except (KeyError, TypeError, ValueError):
                name = None
            version = str(a["simulator_version"]) if "simulator_version" in a else None
            run = self._attrs_or_none(self.path_of(key))
            if not a.get("complete"):
                status = "broken"
            elif run and run.get("complete") and str(run.get("simulator_version")) == version:
                status = "duplicate"
            else:
                status = "outdated"
            rows.append({"key": key, "name": name, "simulator": a.get("simulator"),
                         "simulator_version": version, "status": status,
                         "created": a.get("created"), "path": str(path)})
        return pd.DataFrame(rows, columns=cols)

    def resolve(self, prefix: str) -> str:
        """The key of the one complete run whose key starts with ``prefix`` (like git's short
        hashes); ValueError naming the candidates when none or several match."""
        keys = [k for k in self.index.get("key", []) if str(k).startswith(prefix)] if prefix else []
        if len(keys) == 1:
            return str(keys[0])
        if not keys:
            raise ValueError(f"no complete run whose key starts with {prefix!r} in {self.root}")
        raise ValueError(f"key prefix {prefix!r} is ambiguous: {', '.join(sorted(map(str, keys))[:8])}")

    def search(self, query: str | None = None, **fields: Any) -> pd.DataFrame:
        """Rows of :attr:`index` matching every field, then the pandas ``query`` string if given
        (e.g. ``"box >= 30 and seed < 4"``). A field's value may be:

        * a value: equal (numbers to a relative 1e-12);
        * a list, set or array: any of its values;
        * a 2-tuple of numbers ``(lo, hi)``: the closed range lo <= value <= hi (``None`` leaves
          an end open), e.g. ``box=(20, 40)``;
        * ``None``: runs without the field (e.g. ``tracer_radius=None``: no tracer).
        """
        return self._search(self.index, query, fields)

    @staticmethod
    def _search(df: pd.DataFrame, query: str | None, fields: dict[str, Any]) -> pd.DataFrame:
        """:meth:`search` in the table ``df`` (an :attr:`index`)."""
        if df.empty:
            return df
        for name, want in fields.items():
            if name not in df.columns:
                raise ValueError(f"unknown catalog field {name!r}; known: {', '.join(sorted(df.columns))}")
            col = df[name]
            if _is_range(want):
                lo, hi = want
                num = pd.to_numeric(col, errors="coerce")
                mask = num.notna().to_numpy().copy()
                if lo is not None:
                    mask &= (num >= lo).to_numpy()
                if hi is not None:
                    mask &= (num <= hi).to_numpy()
                df = df[mask]
                continue
            values = list(want) if isinstance(want, (list, tuple, set, np.ndarray)) else [want]
            mask = np.zeros(len(df), bool)
            for v in values:
                if v is None:
                    mask |= col.isna().to_numpy()
                elif isinstance(v, (int, float)) and not isinstance(v, bool) and col.dtype.kind in "fi":
                    mask |= np.isclose(col.astype(float), float(v), rtol=1e-12, atol=0)
                else:
                    mask |= (col == v).to_numpy()
            df = df[mask]
        if query:
            try:
                df = df.query(query)
            except Exception as exc:  # pandas raises many kinds (syntax, undefined names)
                raise ValueError(f"catalog query {query!r} failed: {exc}") from None
        return df

    # ---------------------------------------------------------------- opening
    def open(self, key: str, chunks: dict[str, int] | Literal["auto"] | None = None) -> xr.Dataset:
        """The run's Dataset, dask-backed: by default the whole time axis in one chunk (what
        MSD and C(t) need, read straight from the stored chunks without a rechunk), particles
        and trajectories in blocks of the stored size; ``chunks`` overrides.

        ``key`` may be a unique prefix of the key, as on the command line (:meth:`resolve`).
        KeyError if there is no run of ``key``; :class:`BrokenRun` (a ValueError and KeyError
        naming the key and what is wrong) if its store is incomplete, unreadable or lacks chunk
        files, which also records it in the index (:attr:`broken`)."""
        import xarray as xr

        path = self._run_path(key)
        if not path.exists() and 0 < len(key) < KEY_LENGTH:
            try:
                key = self.resolve(key)
            except ValueError as exc:
                raise KeyError(str(exc)) from None
            path = self._run_path(key)
        if not path.exists():
            raise KeyError(f"no complete run {key!r} in catalog {self.root}")
        try:
            attrs = self._read_attrs(path)
            if not attrs.get("complete"):
                raise ValueError("not marked complete")
            _check_chunks(path, attrs)
        except Exception as exc:  # noqa: BLE001 - whatever it is, the store is broken
            raise self._broken_run(key, path, exc) from None
        default = chunks is None
        if chunks is None:
            chunks = {"time": -1, "particle": PARTICLE_CHUNK, "trajectory": TRAJECTORY_CHUNK}
        try:
            ds = xr.open_zarr(path, consolidated=False, chunks=chunks)
        except Exception as exc:  # noqa: BLE001 - with the default chunks, only the store can be wrong
            if not default:
                raise
            raise self._broken_run(key, path, exc) from exc
        return _with_unit_attrs(ds)

    def _broken_run(self, key: str, path: Path, exc: BaseException) -> BrokenRun:
        log.debug("run %s is broken (%s: %s): recorded in the index", key, type(exc).__name__, exc)
        if path.parent == self.runs_dir:
            self._idx.note([path.stem])
        return BrokenRun(f"run {key!r} in catalog {self.root} is broken: {type(exc).__name__}: {exc} "
                         f"(store {path})")

    def open_sweep(self, **fields: Any) -> xr.Dataset:
        """Runs stacked lazily along the fields given as lists (dims named after the fields).

        Scalar fields filter. Each combination of the listed values must match exactly one run
        (vary ``seed`` too, as a list, to stack replicas). Runs of different sizes are aligned by
        an outer join (missing particles are NaN, which the analyses mask).
        """
        import xarray as xr

        axes = {k: list(v) for k, v in fields.items() if isinstance(v, (list, tuple, np.ndarray))}
        if not axes:
            raise ValueError("open_sweep needs at least one field given as a list of values")
        fields = {k: (axes[k] if k in axes else v) for k, v in fields.items()}  # axes: any of their values
        df = self.search(**fields)
        grid: list[Any] = []
        keys: dict[tuple, str] = {}
        for combo in itertools.product(*axes.values()):  # in the rows found: one read of the index
            sub = self._search(df, None, {**{k: v for k, v in fields.items() if k not in axes},
                                          **dict(zip(axes, combo))}) if len(df) else df
            if len(sub) == 0:
                raise ValueError(f"no run in the catalog for {dict(zip(axes, combo))}")
            if len(sub) > 1:
                varying = [c for c in sub.columns if c not in ("key", "path", "created", "wall_time_s",
                                                                "collisions_total", "simulator_version",
                                                                "status")
                           and sub[c].astype(str).nunique() > 1]
                raise ValueError(f"{len(sub)} runs match {dict(zip(axes, combo))}; they differ in "
                                 f"{', '.join(varying) or 'nothing but key'} — add it to the sweep")
            keys[combo] = sub.index[0]
        dims = list(axes)

        def nested(level: int, prefix: tuple) -> Any:
            if level == len(dims):
                ds = self.open(keys[prefix])
                return ds.assign_coords(run_key=keys[prefix])
            return [nested(level + 1, prefix + (v,)) for v in axes[dims[level]]]

        grid = nested(0, ())
        # padding: NaN for floats, "" for species, 0 for image counts (ints stay ints)
        fill = {"species": "", "image": 0}
        out = xr.combine_nested(grid, concat_dim=dims, join="outer", combine_attrs="drop_conflicts",
                                data_vars="all", coords="different", compat="no_conflicts",
                                fill_value=fill)
        out = out.assign_coords({d: axes[d] for d in dims}).transpose(*dims, ...)
        out.attrs["sweep_dims"] = ",".join(dims)
        return out

    def open_tree(self) -> xr.DataTree:
        """All complete runs as a DataTree whose paths name the parameter values:
        ``/<protocol>/<boundary>/<field>=<value>/...``, one level per index field that differs
        between the runs (e.g. ``/stationary/reflecting/box=40/seed=1``); a run that these do not
        tell apart from another ends in its key; fields that follow from the ones already chosen
        (``phi`` from ``box`` at a fixed N) are left out. Each leaf's attrs hold the run's ``key``."""
        import xarray as xr

        df = self.index
        mapping: dict[str, xr.Dataset] = {"/": xr.Dataset(attrs={"catalog": str(self.root)})}
        skip = _NOT_PHYSICS | {"protocol", "boundary"}
        varying: list[str] = []  # the fields that tell runs apart, each one splitting them further
        groups = 1
        for c in df.columns:
            if c in skip:
                continue
            n = len(df[varying + [c]].astype(str).drop_duplicates())
            if n > groups:
                varying.append(c)
                groups = n

        def value(v: Any) -> str:
            return f"{v:g}" if isinstance(v, (float, np.floating)) else str(v).replace("/", "_")

        paths = {key: "/".join([f"/{row['protocol']}/{row['boundary']}"]
                               + [f"{c}={value(row[c])}" for c in varying])
                 for key, row in df.iterrows()}
        counts = pd.Series(list(paths.values())).value_counts()
        for key, path in paths.items():
            path = path if counts[path] == 1 else f"{path}/{key}"
            mapping[path] = self.open(str(key))
        return xr.DataTree.from_dict(mapping)

    def remove(self, key: str) -> None:
        """Delete the run of ``key`` (an explicit request: nothing else in granxr deletes runs)."""
        shutil.rmtree(self.path_of(key), ignore_errors=True)
        self._idx.note([key])

    def clean(self) -> int:
        """Delete leftovers of interrupted runs in ``.tmp/`` (never indexed); returns how many.
        Also deletes what an interrupted write of the index table left (not counted)."""
        for p in self.root.glob(f"{INDEX_CACHE}.*.tmp") if self.root.is_dir() else []:
            try:
                if _time.time() - p.stat().st_mtime > 60:  # not one being written now
                    p.unlink()
            except OSError:
                pass
        if not self.tmp_dir.is_dir():
            return 0
        stale = list(self.tmp_dir.glob("*.zarr")) + list(self.tmp_dir.glob("zarr-json-*"))
        for p in stale:
            if p.is_dir():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
        return len(stale)

    # ---------------------------------------------------------------- display
    def __len__(self) -> int:
        return len(self.index)

    def __repr__(self) -> str:
        index, broken = self._tables()
        n_broken, n_outdated = len(broken), len(self.outdated)
        return (f"<granxr.Catalog {self.root} · {len(index)} runs"
                + (f", {n_outdated} superseded in outdated/" if n_outdated else "")
                + (f", {n_broken} broken" if n_broken else "") + ">")

    def _repr_html_(self) -> str:
        df, broken = self._tables()
        cols = display_columns(df) + [c for c in ("created",) if c in df]  # what differs, not None columns
        head = f"<p><b>granxr catalog</b> <code>{self.root}</code>: {len(df)} complete runs"
        outdated = self.outdated
        if len(outdated):
            head += f", {len(outdated)} superseded (outdated/)"
        if len(broken):
            head += f", <span style='color:#b00'>{len(broken)} broken</span>"
        html = head + "</p>" + (df[cols].to_html(index=False) if len(df) else "")
        if len(outdated):
            html += "<p>superseded, kept in outdated/:</p>" + outdated.to_html(index=False)
        if len(broken):
            html += "<p>broken:</p>" + broken.to_html(index=False)
        return html


def open_catalog(root: str | os.PathLike | None = None) -> Catalog:
    """The catalog at ``root``, else ``$GRANXR_CATALOG``, else ``./catalog``."""
    return root if isinstance(root, Catalog) else Catalog(root)
