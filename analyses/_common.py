"""Shared xarray plumbing for ``granxr.analyses``: selections, unwrapping, labels, blocking.

Contract
--------
Inputs are datasets following ``granxr.trajectory/1`` (see :mod:`granxr.schema`), possibly
stacked along extra leading sweep dimensions (``boundary``, ``box``, ``tracer_radius``...) and
possibly dask-backed. Nothing here loads bulk data; the only values read eagerly are index
coordinates (``time``) and the 1-D ``species`` label coordinate (N strings) when a species is
selected, which turns the selection into a cheap positional ``isel``.

* :func:`box_length` -- L as a scalar (``attrs["box"]``) or as the ``box`` sweep coordinate.
* :func:`positions` -- (..., time, particle, spatial) positions, unwrapped with
  ``position + image * L`` for periodic runs (NaN image of stacked reflecting runs counts as 0).
* :func:`lag_coord` -- lag values k * dt of a uniformly sampled ``time`` index.
* :func:`label` -- ``units`` (CF, in the dataset's unit system: :mod:`granxr.units`),
  ``dimensionality``, ``long_name`` plus the run's attrs carried over.
* :func:`blocked` -- reshape dim ``particle`` (or ``trajectory``) of size P into
  (``block``, ``member``) with NaN padding, aligned with dask chunks, for per-block reductions.
* :func:`map_parts` -- a kernel over blocks, its outputs packed along ``out`` (one dask task per
  block, fused with its own reads: :func:`fuse_inputs`); :func:`reduce_blocks` sums the packed
  partial sums over blocks and finishes them into the observable (one task per sweep member),
  with every linear chain of tasks fused under its top key (:func:`fuse_chains`).
"""

from __future__ import annotations

import math
from typing import cast

import numpy as np
import xarray as xr

from granxr.units import unit_attrs


def is_dask(obj) -> bool:
    data = obj.data if isinstance(obj, xr.DataArray) else obj
    return type(data).__module__.startswith("dask")


def protocol(ds: xr.Dataset) -> str:
    if "protocol" in ds.attrs:
        return str(ds.attrs["protocol"])
    return "escape" if "tracer_position" in ds else "stationary"


def is_escape(ds: xr.Dataset, species: str | None = None) -> bool:
    """True for escape datasets (tracer only), which accept ``species`` None or "s" only."""
    if protocol(ds) != "escape":
        return False
    if species not in (None, "s"):
        raise ValueError(f"species={species!r}: escape datasets record only the tracer (species 's')")
    return True


def require_stationary(ds: xr.Dataset, what: str) -> None:
    """Whole-system observables need every particle's positions (a stationary dataset)."""
    if protocol(ds) == "escape" or "position" not in ds:
        raise ValueError(f"{what}() needs every particle's positions (a stationary dataset); this "
                         f"{protocol(ds)} dataset records only the tracer: use msd(), vacf(), v2(), "
                         f"diffusion() or langevin_fit()")


def block_stderr(b: xr.DataArray, dim: str = "block") -> xr.DataArray:
    """Standard error of the mean of the estimates ``b`` along ``dim``, std / sqrt(n) over the
    non-NaN ones; NaN (and no warning) where fewer than 2 are finite."""
    n = b.notnull().sum(dim)
    dev2 = ((b - b.mean(dim, skipna=True)) ** 2).sum(dim, skipna=True)
    # np.sqrt of a DataArray is a DataArray (__array_ufunc__); numpy's stubs say ndarray
    return cast(xr.DataArray, np.sqrt(dev2 / (n * (n - 1)).where(n > 1)))


def box_length(ds: xr.Dataset):
    """Box side L: the ``box`` coordinate of a sweep if present, else ``attrs["box"]``."""
    if "box" in ds.coords:
        return ds["box"].astype(np.float64)
    if "box" not in ds.attrs:
        raise ValueError("this dataset has no attrs['box'] (the side L of the square box), which this "
                         "analysis needs; a dataset from elsewhere needs attrs box, boundary ('periodic', "
                         "'reflecting' or 'channel') and protocol ('stationary' or 'escape'), e.g. "
                         "ds.attrs.update(box=40.0, boundary='periodic', protocol='stationary')")
    return float(ds.attrs["box"])


def boundary_of(ds: xr.Dataset):
    """The boundary kind (a key of :data:`granxr.boundary.BOUNDARIES`): coordinate ``boundary`` of
    a sweep if present, else attrs."""
    if "boundary" in ds.coords:
        return ds["boundary"]
    return ds.attrs.get("boundary", "periodic")


def label(da: xr.DataArray, ds: xr.Dataset | None, units: str, long_name: str, name: str | None = None,
          **extra) -> xr.DataArray:
    """Attach units/long_name and the run attrs of ``ds`` (scene, seed, simulator, box...)."""
    if name is not None:
        da = da.rename(name)
    attrs = dict(ds.attrs) if ds is not None else {}
    attrs.update(extra)
    attrs.update(unit_attrs(units, attrs))  # units: a dimensionality, e.g. "length^2/time"
    attrs["long_name"] = long_name
    da.attrs = attrs
    return da


def select_species(ds: xr.Dataset, species: str | None) -> xr.Dataset:
    """Particles of one species ("s" tracer, "b" bath); the others are dropped (1-D labels) or
    masked to NaN (labels varying along sweep dims)."""
    if species is None:
        return ds
    if "species" not in ds.coords and "species" not in ds:
        raise ValueError("dataset has no 'species' coordinate to select from")
    sp = ds["species"]
    if sp.dims == ("particle",):
        # N short labels (metadata-sized): read them synchronously, never through a cluster
        labels = np.asarray(sp.data if not is_dask(sp) else sp.data.compute(scheduler="sync"))
        labels = labels.astype(object).astype(str)  # fixed, object or StringDType (zarr vlen)
        idx = np.flatnonzero(labels == species)
        if idx.size == 0:
            present = ", ".join(repr(str(x)) for x in sorted(set(labels)))
            raise ValueError(f"no particle of species {species!r}; present: {present}")
        return ds.isel(particle=idx)
    return ds.where(sp == species)


def positions(ds: xr.Dataset, unwrap: bool = True) -> xr.DataArray:
    """Positions (..., time, particle, spatial); unwrapped across periodic boundaries if asked."""
    if "position" not in ds:
        raise ValueError("this run has no particle frames (run.record_particles = false): msd() and vacf() "
                         "use its online correlators; the other analyses need frames")
    x = ds["position"].astype(np.float64, copy=False)
    if unwrap and "image" in ds:
        x = x + ds["image"].fillna(0) * box_length(ds)
    return x


def uniform(time: xr.DataArray) -> bool:
    """Whether ``time`` is a uniform grid (what the FFT estimators need)."""
    t = np.asarray(time.values, dtype=np.float64)
    return t.size < 3 or bool(np.allclose(np.diff(t), (t[-1] - t[0]) / (t.size - 1), rtol=1e-6, atol=0.0))


def lag_coord(time: xr.DataArray, name: str = "lag") -> xr.DataArray:
    """Lag k * dt, k = 0..T-1, for a uniformly sampled time index (checked)."""
    t = np.asarray(time.values, dtype=np.float64)
    T = t.size
    if T > 1:
        if not uniform(time):
            raise ValueError("time is not uniformly sampled; lag averages need a regular grid")
        lag = np.arange(T) * ((t[-1] - t[0]) / (T - 1))
    else:
        lag = np.zeros(T)
    units = unit_attrs("time")  # in the time coordinate's units (physical after granxr.units.with_units)
    units.update({k: time.attrs[k] for k in units if k in time.attrs})
    return xr.DataArray(lag, dims=name, attrs={**units, "long_name": "lag time"})


def frame_dt(time: xr.DataArray) -> float:
    t = np.asarray(time.values, dtype=np.float64)
    return float((t[-1] - t[0]) / (t.size - 1)) if t.size > 1 else float("nan")


def drop_dim_coords(da: xr.DataArray, dim: str) -> xr.DataArray:
    return da.drop_vars([c for c in da.coords if dim in da[c].dims])


def blocked(da: xr.DataArray, dim: str, n_blocks: int | None = None, core: tuple[str, ...] = (),
            fill=np.nan) -> xr.DataArray:
    """Split ``dim`` into (``block``, ``member``); member = core dim of the kernels.

    Block size: ceil(P / n_blocks) if given, else the dask chunk size along ``dim`` (one block
    per chunk), else P (one block). ``core`` dims are brought into single chunks.
    """
    P = da.sizes[dim]
    if n_blocks:
        bs = max(1, math.ceil(P / int(n_blocks)))
    elif is_dask(da):
        chunks = da.variable.chunks
        assert chunks is not None  # dask-backed, hence chunked
        bs = int(chunks[da.get_axis_num(dim)][0])
    else:
        bs = P
    bs = max(1, min(bs, P))
    da = drop_dim_coords(da, dim)
    if bs == P and not is_dask(da):  # one block: a new axis, no coarsen/reshape machinery
        return da.rename({dim: "member"}).expand_dims("block", axis=da.get_axis_num(dim))
    if is_dask(da):
        want = {d: -1 for d in core}
        want[dim] = bs
        da = da.chunk(want)  # a no-op when the chunks already match
    nb = math.ceil(P / bs)
    if nb * bs != P:
        da = da.pad({dim: (0, nb * bs - P)}, constant_values=fill)
        if is_dask(da):
            da = da.chunk({dim: bs})
    return da.coarsen({dim: bs}).construct({dim: ("block", "member")})


def _unlist(a):
    while isinstance(a, list):  # blockwise(concatenate=False): one block per contracted index
        a = a[0]
    return a


def pack(outs, out_sizes):
    """Kernel outputs (lead + (s,), or lead for s = None) -> one array lead + (sum s,)."""
    lead = np.shape(outs[0])[:np.ndim(outs[0]) - (out_sizes[0] is not None)]
    return np.concatenate([np.reshape(o, lead + (-1,)) for o in outs], axis=-1)


def unpack(p, out_sizes):
    """Inverse of :func:`pack` along the last axis (numpy or dask): a tuple of slices."""
    outs, start = [], 0
    for s in out_sizes:
        n = 1 if s is None else int(s)
        piece = p[..., start:start + n]
        outs.append(piece[..., 0] if s is None else piece)
        start += n
    return tuple(outs)


def _parts_task(*blocks, kernel, splits, kwargs):
    return pack(kernel(*(_unlist(b) for b in blocks), **kwargs), splits)


def reduce_blocks(packed: xr.DataArray, finish, n_lag: int, **kwargs) -> xr.DataArray:
    """Sum packed per-block partial sums (..., block, out) over ``block`` (one reduction for
    every output of the kernel) and ``finish(p (..., out), **kwargs) -> (..., n_lag)`` the sums
    into the observable: (..., lag).  The finishing step fuses with the reduction (one task per
    sweep member on dask)."""
    tot = packed.sum("block", skipna=False)  # the kernels' partial sums are finite by construction
    out = xr.apply_ufunc(finish, tot, input_core_dims=[["out"]], output_core_dims=[["lag"]],
                         kwargs=kwargs, dask="parallelized", output_dtypes=[np.float64],
                         dask_gufunc_kwargs={"output_sizes": {"lag": n_lag}})
    return out.copy(data=fuse_chains(out.data)) if is_dask(out.data) else out


def fuse_inputs(arr):
    """``arr`` (dask) with each of its output tasks fused with every upstream task that only it
    needs (its blocks' reads, reshapes, transposes) and with the small data nodes it shares
    (the stores' array handles, copied into each task): the tasks become roots, which the
    distributed scheduler spreads evenly over the workers.

    Why: a kernel task takes several inputs (positions and image counts are separate Zarr
    arrays). Unfused, their reads are separate tasks that ``dask.distributed`` may run on
    different workers, and the kernel's worker then fetches a whole block over the network
    (~20 % of the input in a sweep on 2 workers). dask's own ``fuse_roots`` covers this only
    when every layer in between is blockwise; a sweep's ``concat`` and the particle blocking
    (``coarsen.construct``) are not, and blockwise fusion stops at a contraction
    (``concatenate=False``).  Fused, the kernel reads its own blocks wherever it runs.
    """
    from dask.sizeof import sizeof

    graph = _task_graph(arr)
    if graph is None:  # older dask: the graph as it is (correct, unfused)
        return arr
    opt, dsk, deps, users, out_keys = graph
    from dask._task_spec import DataNode, GraphNode

    def small_data(node):  # e.g. a store's array handle: copied into every task that reads it
        return isinstance(node, DataNode) and sizeof(node.value) <= 2**16

    for key in out_keys:
        group, todo = {key}, list(deps[key])
        while todo:  # upstream tasks whose every user is in the group
            k = todo.pop()
            if k in group or k not in dsk or not (users[k] <= group or small_data(dsk[k])):
                continue
            group.add(k)
            todo.extend(deps[k])
        if len(group) > 1:
            dsk[key] = GraphNode.fuse(*(dsk[k] for k in group), key=key)
    return _rebuilt(opt, dsk, out_keys)


def fuse_chains(arr):
    """``arr`` (dask) with every linear chain of tasks (each link the single user of the one
    below, which is its only dependency) fused into one task under the chain's top key.

    Why: dask's own linear fusion renames the fused task and leaves an ``Alias`` task under the
    old key, which the distributed scheduler still schedules, runs and reports (~3 ms each);
    in a sweep's msd that was 40 of its 80 tasks (a per-block sum after each kernel, a
    transpose after each finish).
    """
    graph = _task_graph(arr)
    if graph is None:
        return arr
    opt, dsk, deps, users, out_keys = graph
    from dask._task_spec import GraphNode

    outs = set(out_keys)

    def below(k):  # k's one dependency if it is fused into k (k its single user, it k's only input)
        if len(deps[k]) != 1:
            return None
        (d,) = deps[k]
        return d if d in dsk and d not in outs and len(users[d]) == 1 else None

    tops = [k for k in dsk if not (len(users[k]) == 1 and below(next(iter(users[k]))) == k)]
    for key in tops:
        chain, k = [key], below(key)
        while k is not None:
            chain.append(k)
            k = below(k)
        if len(chain) > 1:
            dsk[key] = GraphNode.fuse(*(dsk[c] for c in chain), key=key)
    return _rebuilt(opt, dsk, out_keys)


def _task_graph(arr):
    """(opt, dsk, deps, users, out_keys) of the dask array ``arr``: ``opt`` optimised, its task
    dict, each key's dependencies and users (sets), its output keys; None on dask without task
    objects (< 2025), where the graph cannot be rewritten task by task."""
    import dask
    from dask.core import reverse_dict

    try:
        import dask._task_spec  # noqa: F401
    except ImportError:  # pragma: no cover - dask < 2025
        return None
    (opt,) = dask.optimize(arr)
    dsk = dict(opt.__dask_graph__())
    deps = {k: set(v.dependencies) for k, v in dsk.items()}
    return opt, dsk, deps, reverse_dict(deps), list(dask.core.flatten(opt.__dask_keys__()))


def _rebuilt(opt, dsk, out_keys):
    """The dask array ``opt`` (optimised) with its graph replaced by the task dict ``dsk``, less
    the tasks that were fused into others (culled from ``out_keys``)."""
    import dask.array as da
    from dask._task_spec import cull
    from dask.highlevelgraph import HighLevelGraph

    dsk = cull(dsk, out_keys)
    graph = HighLevelGraph.from_collections(opt.name, dsk, dependencies=())
    return da.Array(graph, opt.name, opt.chunks, meta=opt._meta)


def map_parts(func, *args, ncore, out_sizes, **kwargs):
    """``func(*args, **kwargs)`` -> tuple of arrays (lead + (s,)) or (lead) for s = None, for
    arguments with the same leading (loop) dims and ``ncore`` trailing core dims each, as
    :func:`xarray.apply_ufunc` with ``dask="allowed"`` hands them over; returned packed into one
    array lead + (sum s,) (:func:`pack`; :func:`unpack` splits it), so that the per-block partial
    sums of every output are reduced over blocks together, one task per sweep member.

    numpy in: a plain call. dask in: one task per block of the leading dims, through
    ``dask.array.blockwise(concatenate=False)``, so that the (single-chunk) core dims reach the
    kernel as the blocks themselves -- ``apply_gufunc`` contracts them with ``concatenate3``,
    which copies every input block once (~10 % of the CPU time and extra memory per task).
    Each task is fused with the tasks that only it needs (reading its blocks from the store,
    see :func:`fuse_inputs`).
    """
    if not any(is_dask(a) for a in args):
        return pack(func(*args, **kwargs), out_sizes)
    import dask.array as da

    arrays = [a if is_dask(a) else np.asarray(a) for a in args]
    nlead = max(np.ndim(a) - k for a, k in zip(arrays, ncore))
    lead_shape = np.broadcast_shapes(*(np.shape(a)[:np.ndim(a) - k] for a, k in zip(arrays, ncore)))
    ref = next(a for a, k in zip(arrays, ncore) if is_dask(a) and a.ndim - k == nlead)
    lead_chunks = ref.chunks[:nlead]
    lead_ind = tuple(f"l{i}" for i in range(nlead))
    bargs = []
    for j, (a, k) in enumerate(zip(arrays, ncore)):
        core_shape = np.shape(a)[np.ndim(a) - k:]
        a = da.broadcast_to(a, lead_shape + core_shape) if is_dask(a) else np.broadcast_to(a, lead_shape + core_shape)
        if not is_dask(a):
            a = da.from_array(np.ascontiguousarray(a), chunks=lead_chunks + tuple((s,) for s in core_shape))
        a = a.rechunk(lead_chunks + tuple((s,) for s in core_shape))  # no-op when aligned
        bargs += [a, lead_ind + tuple(f"c{j}_{i}" for i in range(k))]
    total = sum(1 if s is None else int(s) for s in out_sizes)
    packed = da.blockwise(_parts_task, lead_ind + ("out",), *bargs, concatenate=False,
                          new_axes={"out": total}, dtype=np.float64, meta=np.empty((0,) * (nlead + 1)),
                          kernel=func, splits=out_sizes, kwargs=kwargs)
    return fuse_inputs(packed)
