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

The package's files: :mod:`~granxr.catalog.store` (one run's store: :class:`RunWriter`, chunking,
checks), :mod:`~granxr.catalog.index` (``index.sqlite``), :mod:`~granxr.catalog.listing` (what a
listing shows) and :mod:`~granxr.catalog.core` (:class:`Catalog`, re-keying, reads).
"""

from granxr.catalog.core import Catalog, open_catalog
from granxr.catalog.keys import KEY_SCHEME, KEYS_FILE, run_key
from granxr.catalog.index import (INDEX_CACHE, INDEX_FILE, INDEX_FORMAT, INDEX_TIMEOUT_S, PROGRESS_MIN_STORES, RACY_NS,
                                  VERIFY_MAX_STORES)
from granxr.catalog.listing import display_columns
from granxr.catalog.store import (BUFFER_BYTES, BUFFER_TOTAL_BYTES, CHUNKS_ATTR, PARTICLE_CHUNK, TRAJECTORY_CHUNK,
                                  BrokenRun, RunWriter, store_encoding, versions)

__all__ = ["Catalog", "open_catalog", "run_key", "RunWriter", "BrokenRun", "store_encoding", "versions", "display_columns",
           "KEY_SCHEME", "KEYS_FILE", "INDEX_FILE", "INDEX_CACHE", "INDEX_FORMAT", "INDEX_TIMEOUT_S", "RACY_NS",
           "VERIFY_MAX_STORES", "PROGRESS_MIN_STORES", "BUFFER_BYTES", "BUFFER_TOTAL_BYTES", "CHUNKS_ATTR",
           "PARTICLE_CHUNK", "TRAJECTORY_CHUNK"]
