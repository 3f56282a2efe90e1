"""The :class:`Catalog`: a folder of runs (layout, re-keying and reads in :mod:`granxr.catalog`).

Contract::

    Catalog(root=None, verify=None)   # .index, .broken, .outdated, .open(key or prefix),
                                      # .open_sweep(**fields), .open_tree(), .search(**fields),
                                      # .resolve(prefix), .remove(key), .clean(), .reindex()
    open_catalog(root=None) -> Catalog
"""

from __future__ import annotations

import itertools
import json
import logging
import os
import re
import shutil
import sys
import time as _time
import uuid
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import pandas as pd

from granxr import _listing
from granxr._listing import default_root
from granxr.catalog import index as _ix
from granxr.catalog.index import INDEX_CACHE, Snapshot, _Index, _list_runs, _read_stores, _snapshot
from granxr.catalog.listing import _NOT_PHYSICS, _is_range, display_columns
from granxr.catalog.store import (PARTICLE_CHUNK, TRAJECTORY_CHUNK, BrokenRun, RunWriter, _check_chunks, _read_attrs,
                                  _version_order, _with_unit_attrs, dask_variables)
from granxr.catalog import fields as _fields
from granxr.catalog import keys as _keys
from granxr.catalog import rekey as _rekey
from granxr.catalog.keys import KEY_LENGTH

#: the name of the run created last, wherever a key or a prefix is taken
LATEST = "latest"
from granxr.scene import Scene

log = logging.getLogger(__name__)

if TYPE_CHECKING:
    import xarray as xr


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
        """Which of two stores for one key is the run: complete over not, simulated over imported
        (an imported copy, e.g. a granxr run read back from a GSD file, is float32 and not what
        the scene's simulator makes), then newer version."""
        a = self._attrs_or_none(path)
        if not (a and a.get("complete")):
            return (0, 0, ())
        version = a.get("simulator_version")
        return (1, int(str(version) != "imported"), _version_order(version))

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
        _keys.write_keys_file(self)  # a new catalog: every name it gets follows this key scheme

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

    # ---------------------------------------------------------------- re-keying (keys.py)
    def _ensure_keys(self) -> None:
        _rekey.ensure_keys(self)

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
        return _rekey.reindex(self, rebuild=True)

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
            return _fields.IndexFrame(columns=["key", "simulator", "name", "status", "wall_time_s", "created"])
        df = frame.assign(status=self._statuses(frame),
                          path=str(self.runs_dir) + os.sep + frame["key"] + ".zarr")
        first = ["key", "simulator", "name", "status", "protocol", "boundary", "box", "n_particles"]
        return _fields.IndexFrame(df[first + [c for c in df.columns if c not in first]].set_index("key", drop=False))

    def _broken_of(self, snap: Snapshot) -> pd.DataFrame:
        rows = [{"key": name, "path": str(self.path_of(name)), "reason": reason}
                for name, reason in sorted(snap["broken"].items())]
        return pd.DataFrame(rows, columns=["key", "path", "reason"])

    def _listing_cacheable(self, snap: Snapshot) -> bool:
        """Whether ``catalog list`` of ``snap`` may be kept in ``list.cache`` (:mod:`granxr._listing`):
        a read of a large catalog that stat-ed nothing, in step with ``index.sqlite``, with every
        store's fingerprint trusted (a read re-reads the others)."""
        sigs = snap["sigs"]
        large = self.verify is False or (self.verify is None and len(sigs) > _ix.VERIFY_MAX_STORES)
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
        unknown), flat scene fields (name included; a column is also selected by the field's dotted
        name, ``index["system.box"]``), wall time, created."""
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
        hashes), or of the run created last for ``"latest"``; ValueError naming the candidates
        when none or several match."""
        if prefix == LATEST:
            df = self.index
            if not len(df):
                raise ValueError(f"no complete run in {self.root}: 'latest' names none")
            last = df[df["created"].astype(str) == df["created"].astype(str).max()]  # to the second
            return str(max(zip(last["path"], last["key"]), key=lambda pk: (Path(pk[0]) / "zarr.json").stat().st_mtime_ns)[1])
        keys = [k for k in self.index.get("key", []) if str(k).startswith(prefix)] if prefix else []
        if len(keys) == 1:
            return str(keys[0])
        if not keys:
            broken = self.broken
            bad = broken[broken["key"].astype(str).str.startswith(prefix)] if prefix and len(broken) else broken[:0]
            if len(bad) == 1:
                row = bad.iloc[0]
                raise ValueError(f"run {row['key']} is broken ({row['reason']}): {row['path']}; "
                                 f"`granxr catalog rm {str(row['key'])[:8]}` removes it")
            raise ValueError(f"no complete run whose key starts with {prefix!r} in {self.root}")
        raise ValueError(f"key prefix {prefix!r} is ambiguous: {', '.join(sorted(map(str, keys))[:8])}")

    def search(self, query: str | None = None, **fields: Any) -> pd.DataFrame:
        """Rows of :attr:`index` matching every field, then the pandas ``query`` string if given
        (e.g. ``"box >= 30 and seed < 4"``). A field is named as in a scene (``boundary.kind``,
        ``system.box``: pass them as ``**{"system.box": 40}``) or by its index column (``box``);
        a value that can never match is a ValueError (:mod:`granxr.catalog.fields`). A value may be:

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
            _fields.check(name, want)
            col = df[_fields.column_of(name, df.columns)]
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
                if v is not None and col.name in _fields.LIST_COLUMNS:  # "a,b": has v
                    mask |= col.fillna("").map(lambda c, v=v: str(v) in str(c).split(",")).to_numpy(bool)
                elif v is not None and col.name in _fields.TEXT_COLUMNS:  # contains v
                    mask |= col.fillna("").str.contains(str(v), case=False, regex=False).to_numpy(bool)
                elif v is None:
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
        from dask.base import tokenize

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
            if isinstance(chunks, dict) and all(isinstance(v, int) for v in chunks.values()):
                lazy = xr.open_dataset(path, engine="zarr", consolidated=False, chunks=None, cache=False)
                token = f"{(path / 'zarr.json').stat().st_mtime_ns:x}-{tokenize(chunks)}"
                ds = dask_variables(lazy, key, chunks, token)
            else:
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

    def open_sweep(self, name: str | None = None, /, **fields: Any) -> xr.Dataset:
        """Runs stacked lazily along the fields given as lists (dims named after the fields).

        ``name``: a sweep run by ``granxr sweep`` (its file's ``name`` or stem): its own runs, on
        its grid's dims (the dotted fields of its ``[grid]``); ``fields`` then narrow it. Scalar
        fields filter (a scene's dotted name or an index column, :meth:`search`). Each combination
        of the listed values must match exactly one run (vary ``seed`` too, as a list, to stack
        replicas). Runs of different sizes are aligned by an outer join (missing particles are
        NaN, which the analyses mask).
        """
        import xarray as xr

        df = self.index
        if name is not None:
            df = self._of_sweep(df, name)
            spec = self._read_attrs(Path(df["path"].iloc[0])).get("sweeps", {}).get(name, {}).get("axes", {})
            given = {_fields.column_of(k, df.columns) for k in fields}
            fields = {**{k: list(v) for k, v in spec.items() if _fields.column_of(k, df.columns) not in given},
                      **fields}
        axes = {k: list(v) for k, v in fields.items() if isinstance(v, (list, tuple, np.ndarray))}
        if not axes:
            raise ValueError("open_sweep needs a sweep's name or at least one field given as a list of values")
        fields = {k: (axes[k] if k in axes else v) for k, v in fields.items()}  # axes: any of their values
        df = self._search(df, None, fields)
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
        # a dim named as in a scene ("system.box") also carries its index column's name ("box"):
        # what the analyses read a sweep's box and boundary from
        out = out.assign_coords({col: (d, axes[d]) for d in dims
                                 if (col := _fields.column_of(d, df.columns)) != d and col not in out.coords})
        out.attrs["sweep_dims"] = ",".join(dims)
        return out

    def note(self, key: str, text: str | None = None, tags: tuple[str, ...] | list[str] = ()) -> dict[str, Any]:
        """Add a free-form note and/or tags to a run (a key or a unique prefix), like a job
        document: kept in its attrs (``notes``: [{"at", "text"}], ``tags``: sorted names), shown
        and searchable in the index (``search(tags="good")``: runs with that tag;
        ``search(notes="drift")``: runs whose notes contain the text). Returns the run's
        ``notes`` and ``tags``."""
        import datetime

        key = self.resolve(key)
        path = self.path_of(key)
        attrs = self._read_attrs(path)
        notes = list(attrs.get("notes") or [])
        if text:
            notes.append({"at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                          "text": str(text)})
        clean = [str(t).strip() for t in tags]
        if any(not t or "," in t for t in clean):
            raise ValueError(f"tags must be non-empty names without commas, got {list(tags)!r}")
        tag_set = sorted(set(attrs.get("tags") or []) | set(clean))
        if not text and not clean:
            raise ValueError("catalog note: give a text, a tag or both")
        self._set_attrs(path, notes=notes, tags=tag_set)
        return {"notes": notes, "tags": tag_set}

    def check(self, deep: bool = False) -> pd.DataFrame:
        """Check every store in ``runs/``: the broken ones (:attr:`broken`) and, with ``deep``,
        every chunk of every complete run read back (a truncated or corrupt chunk file is only
        found so). One row per problem: key, variable, chunk (its grid index), error."""
        import zarr

        rows = [dict(key=r["key"], variable=None, chunk=None, error=r["reason"]) for _, r in self.broken.iterrows()]
        if deep:
            for key, path in zip(self.index.get("key", []), self.index.get("path", [])):
                group = zarr.open_group(str(path), mode="r")
                for name, arr in sorted(group.arrays()):
                    grid = [range(-(-n // c)) for n, c in zip(arr.shape, arr.chunks)]
                    for idx in itertools.product(*grid):
                        sel = tuple(slice(i * c, min((i + 1) * c, n)) for i, c, n in zip(idx, arr.chunks, arr.shape))
                        try:
                            arr[sel]
                        except Exception as exc:  # noqa: BLE001 - whatever the codec says, the chunk is bad
                            rows.append(dict(key=key, variable=name, chunk=idx, error=" ".join(str(exc).split())))
        return pd.DataFrame(rows, columns=["key", "variable", "chunk", "error"])

    def sweeps(self) -> list[str]:
        """The names of the sweeps whose runs are in the catalog (:meth:`open_sweep`)."""
        col = self.index.get("sweeps")
        return sorted({n for v in ([] if col is None else col.dropna()) for n in str(v).split(",") if n})

    def _of_sweep(self, df, name: str):
        """The rows of sweep ``name``; ValueError naming the sweeps there are."""
        col = df.get("sweeps")
        mask = np.zeros(len(df), bool) if col is None else \
            col.fillna("").map(lambda v: name in str(v).split(",")).to_numpy(bool)
        if not mask.any():
            known = self.sweeps()
            raise ValueError(f"no sweep {name!r} in the catalog; sweeps: {', '.join(known) or 'none'} "
                             f"(`granxr sweep FILE.toml` records its runs under the file's name)")
        return df[mask]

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

