"""One run's Zarr store: how it is written (:class:`RunWriter`), chunked and checked.

A :class:`RunWriter` buffers frames and appends them in chunks (memory bounded by one chunk,
whatever the run length: :data:`BUFFER_BYTES` a chunk, :data:`BUFFER_TOTAL_BYTES` in all), writes
the attrs last (``complete = True``, with each array's number of chunk files, :data:`CHUNKS_ATTR`)
and hands the store to its :class:`granxr.catalog.Catalog` to be renamed into ``runs/``.
Chunking suits the analyses: time long (whole run when it fits ~4 MB a chunk), particles in
blocks of :data:`PARTICLE_CHUNK`, escape trajectories in blocks of :data:`TRAJECTORY_CHUNK`.

Contract::

    store_encoding(ds, append_dim, chunk_len) -> {name: zarr encoding}
    versions() -> {package: version}       # recorded in every run's attrs
    RunWriter(catalog, scene, simulator)   # .write_static(**vars), .append(dim, **frame),
                                           # .attrs, .progress(t, total), .commit() / .abort()
    _read_attrs(path) -> dict              # a store's attrs (zarr.json)
    _check_chunks(path, attrs)             # ValueError naming what is missing
    BrokenRun                              # a ValueError and KeyError naming the run and what is wrong
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import os
import re
import shutil
import time as _time
import uuid
import warnings
from collections.abc import Hashable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from granxr import schema
from granxr.catalog.keys import run_key
from granxr.scene import Scene
from granxr.units import system_attrs

log = logging.getLogger(__name__)

if TYPE_CHECKING:
    from granxr.catalog.core import Catalog
    import xarray as xr
    from tqdm import tqdm

PARTICLE_CHUNK = 128
TRAJECTORY_CHUNK = 64
#: target bytes of one stored chunk (time × PARTICLE_CHUNK particles × spatial)
BUFFER_BYTES = 4 * 2**20
#: the most the writer buffers (all variables, all particles) before appending a block
BUFFER_TOTAL_BYTES = 256 * 2**20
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
        """Remove the temporary store. A chunk write still in flight in zarr's I/O threads (an
        interrupt lands mid-append) can recreate files after the first removal: try again
        until the folder stays gone (at most about a second)."""
        if self._bar is not None:
            self._bar.close()
        for _ in range(20):
            shutil.rmtree(self.path, ignore_errors=True)
            _time.sleep(0.05)
            if not self.path.exists():
                break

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


class ChunkError(OSError):
    """A stored chunk that cannot be read back (truncated, corrupt): raised at compute time,
    naming the run, the variable and the chunk (its index range)."""


class _ReportedArray:
    """A lazily read variable of a run's store (``lazy_variable``: an ``xarray.Variable``, no dask)
    as dask reads it: ``self[k]`` reads the block ``k`` (a tuple of slices) and names the run and
    variable if the read fails. ``shape``, ``dtype`` and ``ndim`` are the variable's. The
    analyses read its chunk files themselves where they can (``granxr.analyses._zarr_direct``)."""

    def __init__(self, variable, key: str, name: str):
        self.lazy_variable, self.key, self.name = variable, key, name
        self.shape, self.dtype, self.ndim = variable.shape, variable.dtype, variable.ndim

    def __getitem__(self, k):
        try:
            return self.lazy_variable[k].to_numpy()
        except Exception as exc:  # noqa: BLE001 - whatever the codec raises, name what it read
            where = ", ".join(f"{d} {s.start or 0}:{s.stop if s.stop is not None else n}"
                              for d, s, n in zip(self.lazy_variable.dims, k, self.shape) if isinstance(s, slice))
            raise ChunkError(f"run {self.key} variable {self.name!r} ({where}) cannot be read: "
                             f"{type(exc).__name__}: {exc} (`granxr catalog verify --deep` checks every chunk)"
                             ) from exc


def dask_variables(lazy: xr.Dataset, key: str, chunks: dict[str, int], token: str) -> xr.Dataset:
    """``lazy`` (a run opened without dask) with every data variable a dask array of the
    given chunks (``-1``: the whole axis; a dim not given: its stored chunk), whose blocks
    name the run and variable when they cannot be read (:class:`ChunkError`)."""
    import dask.array as da

    out = {}
    for name, var in lazy.data_vars.items():
        stored = var.encoding.get("chunks") or var.shape
        want = [chunks.get(str(d), int(c)) for d, c in zip(var.dims, stored)]
        spec = tuple(n if w == -1 else min(int(w), max(n, 1)) for w, n in zip(want, var.shape))
        data = da.from_array(_ReportedArray(var.variable, key, str(name)), chunks=spec,
                             name=f"run-{key}-{name}-{token}", asarray=False)
        out[name] = var.copy(data=data)
    return lazy.assign(out)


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


