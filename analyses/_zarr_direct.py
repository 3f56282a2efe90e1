"""Direct reads of local Zarr arrays in the analyses' dask graphs (private).

Contract
--------
:func:`direct` (da) -> da: the xarray DataArray ``da`` with its dask graph rewritten by
:func:`rewrite` (the same array, values, chunks and name; ``da`` itself when nothing changes or
it is not dask-backed).

:func:`rewrite` (dsk) -> dsk: in a task dict (``dask._task_spec`` tasks), every read of a Zarr
array opened by xarray (``getter(adapter, slices)``, the tasks of ``xr.open_zarr(...,
chunks=...)``) that this module can do itself becomes a :func:`read` task that returns the same
array (the same values, dtype and shape; a read-only array when it maps the files); every other
task is left as it is. It can when

* the array is Zarr v3 in a ``LocalStore``, its codecs the ``bytes`` codec alone or followed by
  ``zstd`` (no other compressor, filters, sharding or transpose), its chunk grid regular, its
  data type a fixed-size native numpy one, its chunk keys the default encoding (``c/i/j/k``);
* xarray reads it as stored: the backend array under ``CopyOnWriteArray(LazilyIndexedArray(...))``
  with the whole-array key (no CF mask, scale or offset decoding in between), held by xarray's
  adapter or by the catalog's reader (``Catalog.open``: its ``lazy_variable``, whose reads name the
  run and variable of a chunk that cannot be read; a chunk that falls back reads through it);
* the task's key is a tuple of basic slices of step 1 and the task has no keyword arguments.

A chunk file that is missing is the array's fill value (as zarr reads it); an uncompressed chunk
file of another size than its chunk, or a zstd chunk that does not decode to it, makes that
task read through zarr after all (:func:`read` keeps the original reader as its fallback).

Why: zarr reads a (20000, 128, 2) float64 block of a catalog store (ten 4 MiB chunk files) at
~1.2 GB/s of CPU, ~8x a plain ``readinto`` of the same files: its event loop and codec pipeline,
a fresh buffer per chunk and a fresh output per block, whose pages the OS faults in and zeroes
on first touch; then the kernel reads that copy again. :func:`read` instead

* maps the chunk files of a block that is whole chunks along every axis but the first (the
  catalog's particle blocks) one after the other into one address range (Linux): the block is
  the OS's file cache itself, no copy, and the kernel's one pass over it costs what it costs in
  memory;
* otherwise reads each chunk file with ``readinto`` straight into the output where the chunk's
  part is contiguous there (else into a reused chunk buffer, then copied), and decodes zstd
  chunks the same way, into an output from a per-thread pool of arrays that nothing references
  any more (:class:`_Pool`), so a worker reading block after block reuses the same pages.
"""

from __future__ import annotations

import itertools
import os
import sys
import threading
from dataclasses import dataclass

import numpy as np

#: bytes of output arrays a thread keeps for reuse
POOL_BYTES = 256 << 20


@dataclass(frozen=True)
class ChunkedArray:
    """What :func:`read` needs of a Zarr array: its chunk files' directory, shape, chunk shape,
    numpy dtype (``str``), fill value, chunk key separator and compressor."""

    directory: str
    shape: tuple[int, ...]
    chunks: tuple[int, ...]
    dtype: str
    fill_value: object
    separator: str
    compressor: str = ""  # "" (uncompressed) or "zstd"

    def path(self, index: tuple[int, ...]) -> str:
        return os.path.join(self.directory, self.separator.join(("c",) + tuple(str(i) for i in index)))


class _Unsupported(Exception):
    """A chunk file this module does not read itself (the task falls back to zarr)."""


class _Pool(threading.local):
    """Per-thread byte buffers; one is handed out again once no array refers to it (every view
    of a buffer refers to it through ``base``)."""

    def __init__(self):
        self.buffers: list[np.ndarray] = []
        self.piece: np.ndarray | None = None

    def empty(self, shape, dtype) -> np.ndarray:
        dtype = np.dtype(dtype)
        nbytes = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
        for buf in self.buffers:
            # references: the list's, this loop's and getrefcount's argument; any other is a view
            if buf.nbytes >= nbytes and sys.getrefcount(buf) <= 3:
                return buf[:nbytes].view(dtype).reshape(shape)
        if sum(b.nbytes for b in self.buffers) + nbytes <= POOL_BYTES:
            buf = np.empty(nbytes, np.uint8)
            self.buffers.append(buf)
            return buf[:nbytes].view(dtype).reshape(shape)
        return np.empty(shape, dtype)

    def chunk(self, nbytes: int) -> np.ndarray:
        if self.piece is None or self.piece.nbytes < nbytes:
            self.piece = np.empty(nbytes, np.uint8)
        return self.piece[:nbytes]


_POOL = _Pool()


def _readinto(f, view: memoryview) -> None:
    done = 0
    while done < len(view):
        got = f.readinto(view[done:])
        if not got:
            raise _Unsupported("chunk file shorter than its chunk")
        done += got


class _Mapping:
    """``ctypes`` access to mmap/munmap (Linux), for :func:`_mapped`."""

    lib = None

    @classmethod
    def get(cls):
        if cls.lib is None:
            import ctypes

            lib = ctypes.CDLL(None, use_errno=True)
            lib.mmap.restype = ctypes.c_void_p
            lib.mmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int, ctypes.c_int, ctypes.c_int,
                                 ctypes.c_long]
            lib.munmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t]
            cls.lib = lib
        return cls.lib


_MAP_FIXED = 0x10
_MAP_FAILED = (1 << 64) - 1  # (void *) -1


def _mapped(info: ChunkedArray, lo, hi, chunk_bytes) -> np.ndarray | None:
    """The block lo..hi as a read-only view of its chunk files mapped one after the other into
    one address range (no copy: the pages are the OS's file cache), or None if the block is not
    one chunk along every axis but the first (a whole chunk, or the part of the array's last
    chunk that the array holds: a strided view), starting at a chunk boundary, or a chunk file is
    missing or of another size. Unmapped when the last view of it goes."""
    import ctypes
    import mmap
    import weakref

    cs = info.chunks
    if sys.platform != "linux" or chunk_bytes % mmap.PAGESIZE or lo[0] % cs[0]:
        return None
    # one chunk along every other axis: a whole one, or the array's last (its file is whole)
    if any(l % c or not (h - l == c or (h == n and h - l < c))
           for l, h, c, n in zip(lo[1:], hi[1:], cs[1:], info.shape[1:])):
        return None
    first, last = lo[0] // cs[0], (hi[0] - 1) // cs[0]
    rest = tuple(l // c for l, c in zip(lo[1:], cs[1:]))
    fds = []
    try:
        for t in range(first, last + 1):
            fd = os.open(info.path((t,) + rest), os.O_RDONLY)
            fds.append(fd)
            if os.fstat(fd).st_size != chunk_bytes:
                return None
        lib = _Mapping.get()
        total = chunk_bytes * len(fds)
        # reserve the range (PROT_NONE = 0), then map each file over its part of it
        addr = lib.mmap(None, total, 0, mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS, -1, 0)
        if addr is None or addr == _MAP_FAILED:
            return None
        buf = (ctypes.c_char * total).from_address(addr)
        weakref.finalize(buf, lib.munmap, addr, total)
        for k, fd in enumerate(fds):
            at = lib.mmap(addr + k * chunk_bytes, chunk_bytes, mmap.PROT_READ, mmap.MAP_SHARED | _MAP_FIXED, fd, 0)
            if at != addr + k * chunk_bytes:
                return None
    except FileNotFoundError:
        return None
    finally:
        for fd in fds:
            os.close(fd)
    arr = np.frombuffer(buf, dtype=info.dtype).reshape((-1,) + cs[1:])
    arr = arr[tuple(slice(0, h - l) for l, h in zip(lo, hi))]
    arr.flags.writeable = False
    return arr


def _read(info: ChunkedArray, key: tuple[slice, ...]) -> np.ndarray:
    lo = [s.start for s in key]
    hi = [s.stop for s in key]
    shape = tuple(h - l for l, h in zip(lo, hi))
    dtype = np.dtype(info.dtype)
    chunk_bytes = int(np.prod(info.chunks, dtype=np.int64)) * dtype.itemsize
    if all(n > 0 for n in shape) and not info.compressor:
        arr = _mapped(info, lo, hi, chunk_bytes)
        if arr is not None:
            return arr
    out = _POOL.empty(shape, info.dtype)
    if out.size == 0:
        return out
    cs = info.chunks
    row_bytes = chunk_bytes // cs[0]
    ranges = [range(l // c, (h - 1) // c + 1) for l, h, c in zip(lo, hi, cs)]
    for index in itertools.product(*ranges):
        a = [max(l, i * c) for l, i, c in zip(lo, index, cs)]  # this chunk's part, array coordinates
        b = [min(h, (i + 1) * c) for h, i, c in zip(hi, index, cs)]
        dst = out[tuple(slice(x - l, y - l) for x, y, l in zip(a, b, lo))]
        try:
            f = open(info.path(index), "rb", buffering=0)
        except FileNotFoundError:
            dst[...] = info.fill_value
            continue
        with f:
            whole = all(y - x == c == n for x, y, c, n in zip(a[1:], b[1:], cs[1:], shape[1:]))
            if info.compressor:
                raw = f.read()
                if whole and b[0] - a[0] == cs[0] and dst.flags.c_contiguous:  # the whole chunk
                    _decode(raw, dst)
                else:
                    part = _decode(raw, _POOL.chunk(chunk_bytes).view(dtype).reshape(cs))
                    dst[...] = part[tuple(slice(x - i * c, y - i * c) for x, y, i, c in zip(a, b, index, cs))]
                continue
            if os.fstat(f.fileno()).st_size != chunk_bytes:
                raise _Unsupported("chunk file of another size than its chunk")
            if whole and dst.flags.c_contiguous:  # rows a[0]..b[0] of the chunk, straight into out
                f.seek((a[0] - index[0] * cs[0]) * row_bytes)
                _readinto(f, dst.data.cast("B"))
            else:
                piece = _POOL.chunk(chunk_bytes)
                _readinto(f, piece.data)
                part = piece.view(dtype).reshape(cs)
                dst[...] = part[tuple(slice(x - i * c, y - i * c) for x, y, i, c in zip(a, b, index, cs))]
    return out


def _decode(raw: bytes, out: np.ndarray) -> np.ndarray:
    """A zstd-compressed chunk decoded into ``out`` (C-contiguous, the chunk's size)."""
    from numcodecs import Zstd  # type: ignore[import-untyped]

    try:
        Zstd().decode(raw, out=out)
    except (RuntimeError, ValueError) as exc:
        raise _Unsupported(f"zstd chunk: {exc}") from None
    return out


def read(info: ChunkedArray, original, key):
    """The block ``original[key]`` of the array ``info`` describes (see the module docstring)."""
    try:
        return _read(info, key)
    except _Unsupported:
        from dask.array.core import getter

        return getter(original, key)


def _describe(adapter) -> ChunkedArray | None:
    """The :class:`ChunkedArray` behind an xarray-opened Zarr variable, or None (see the contract)."""
    try:
        from xarray.backends.zarr import ZarrArrayWrapper
        from xarray.core.indexing import (BasicIndexer, CopyOnWriteArray, ImplicitToExplicitIndexingAdapter,
                                          LazilyIndexedArray)
        from zarr.codecs import BytesCodec
        from zarr.storage import LocalStore
    except ImportError:  # pragma: no cover - other xarray / zarr layouts
        return None
    if hasattr(adapter, "lazy_variable"):  # granxr.catalog's reader (it names a chunk it cannot read)
        cow = adapter.lazy_variable._data
    elif type(adapter) is ImplicitToExplicitIndexingAdapter:
        cow = adapter.array
    else:
        return None
    if type(cow) is not CopyOnWriteArray or type(cow.array) is not LazilyIndexedArray:
        return None
    lazy = cow.array
    if not isinstance(lazy.key, BasicIndexer) or any(k != slice(None) for k in lazy.key.tuple):
        return None
    wrapper = lazy.array
    if type(wrapper) is not ZarrArrayWrapper:
        return None
    z = getattr(wrapper, "_array", None)
    if z is None:
        return None
    try:
        meta = z.metadata
        codecs = meta.codecs
        if meta.zarr_format != 3 or not codecs or type(codecs[0]) is not BytesCodec or len(codecs) > 2:
            return None
        compressor = ""
        if len(codecs) == 2:
            from zarr.codecs import ZstdCodec

            if type(codecs[1]) is not ZstdCodec:
                return None
            compressor = "zstd"
        if meta.storage_transformers or type(meta.chunk_key_encoding).__name__ != "DefaultChunkKeyEncoding":
            return None
        store = z.store_path.store
        if type(store) is not LocalStore:
            return None
        dtype = np.dtype(z.dtype)
        if dtype.hasobject or not dtype.isnative or dtype.itemsize == 0:
            return None
        chunks = tuple(int(c) for c in meta.chunk_grid.chunk_shape)
        shape = tuple(int(s) for s in meta.shape)
        if type(meta.chunk_grid).__name__ != "RegularChunkGrid" or z.chunks != chunks or len(chunks) == 0:
            return None
        directory = os.path.join(str(store.root), z.store_path.path)
        fill = np.asarray(meta.fill_value, dtype=dtype)[()]
        return ChunkedArray(directory, shape, chunks, dtype.str, fill, meta.chunk_key_encoding.separator,
                            compressor)
    except (AttributeError, TypeError, ValueError):
        return None


def _basic_key(key, shape) -> tuple[slice, ...] | None:
    if not isinstance(key, tuple) or len(key) != len(shape):
        return None
    out = []
    for s, n in zip(key, shape):
        if not isinstance(s, slice) or s.step not in (None, 1):
            return None
        start, stop, _ = s.indices(n)
        out.append(slice(start, max(start, stop)))
    return tuple(out)


def rewrite(dsk: dict) -> dict:
    """``dsk`` with the Zarr reads it can do itself replaced by :func:`read` tasks (see the module
    docstring); a new dict, the others' tasks the same objects."""
    try:
        from dask._task_spec import DataNode, Task, TaskRef
        from dask.array.core import getter
    except ImportError:  # pragma: no cover - dask < 2025
        return dsk
    described: dict = {}
    out = dict(dsk)
    for k, node in dsk.items():
        if (not isinstance(node, Task) or node.func is not getter or len(node.args) != 2
                or any(v is not False for v in node.kwargs.values()) or set(node.kwargs) - {"asarray", "lock"}):
            continue  # a getter(adapter, slices), without a lock or with the array's own asarray
        ref, key = node.args
        if not isinstance(ref, TaskRef) or not isinstance(key, DataNode) or ref.key not in dsk:
            continue
        if ref.key not in described:
            src = dsk[ref.key]
            described[ref.key] = _describe(src.value if isinstance(src, DataNode) else src)
        info = described[ref.key]
        if info is None:
            continue
        basic = _basic_key(key.value, info.shape)
        if basic is None:
            continue
        out[k] = Task(k, read, DataNode(None, info), TaskRef(ref.key), DataNode(None, basic))
    return out


def direct(da):
    """``da`` (an xarray DataArray) reading its uncompressed local Zarr chunks itself (see the
    module docstring); ``da`` itself if it is not dask-backed or reads nothing this way."""
    data = da.data
    if not type(data).__module__.startswith("dask"):
        return da
    graph = dict(data.__dask_graph__())
    new = rewrite(graph)
    if all(new[k] is graph[k] for k in graph):
        return da
    import dask.array as dka
    from dask.highlevelgraph import HighLevelGraph

    hlg = HighLevelGraph.from_collections(data.name, new, dependencies=())
    return da.copy(data=dka.Array(hlg, data.name, data.chunks, meta=data._meta))
