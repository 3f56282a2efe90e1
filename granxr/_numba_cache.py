"""Numba's on-disk caches kept in step with every source they inline.

``@njit(cache=True)`` stamps a cached kernel with the modification time and size of the one file
that defines it. A kernel that calls numba functions of other modules (the event-driven loop
inlines :mod:`granxr.multitau` and :mod:`granxr.simulators._kernel_parts`) is then loaded from the
cache after one of those modules has changed, with the old code compiled in: an editable install
updated by ``git pull`` would run it silently. :func:`ensure_fresh` closes that hole: it digests
the stamps (path, size, mtime) of every ``.py`` file of the packages the kernels read, and where
a ``__pycache__`` holds numba cache files (``*.nbi``, ``*.nbc``) made under another digest, it
removes them (numba then compiles afresh) and records the new digest in ``granxr-numba.stamp``.
Only files that use numba enter the digest, so editing the rest recompiles nothing.

Contract::

    ensure_fresh()   # idempotent within a process; call before the first kernel call
    sources_digest() -> str   # hex digest of the numba sources' stamps

Caches under ``NUMBA_CACHE_DIR`` (when set) are not touched: that variable names a cache the
caller manages (the tests use fresh ones).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

STAMP = "granxr-numba.stamp"
_done = False


def _roots() -> list[Path]:
    """granxr/ and the folders of granxr.simulators and granxr.analyses (found, not imported)."""
    from importlib.util import find_spec

    dirs = {Path(__file__).resolve().parent}
    for name in ("granxr.simulators", "granxr.analyses"):
        spec = find_spec(name)
        if spec is not None and spec.submodule_search_locations:
            dirs.update(Path(p).resolve() for p in spec.submodule_search_locations)
    return sorted(dirs)


def sources_digest() -> str:
    h = hashlib.sha256()
    for root in _roots():
        for f in sorted(root.rglob("*.py")):
            if b"numba" not in f.read_bytes():
                continue
            st = f.stat()
            h.update(f"{f.relative_to(root.parent)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()[:16]


def ensure_fresh() -> None:
    global _done
    if _done or os.environ.get("NUMBA_CACHE_DIR"):
        _done = True
        return
    digest = sources_digest()
    for root in _roots():
        for cache in root.rglob("__pycache__"):
            stamp = cache / STAMP
            try:
                if stamp.read_text() == digest:
                    continue
            except OSError:
                pass
            files = list(cache.glob("*.nbi")) + list(cache.glob("*.nbc"))
            for f in files:
                try:
                    f.unlink()
                except OSError:
                    pass
            if files or not stamp.exists():
                try:
                    stamp.write_text(digest)
                except OSError:
                    pass
    _done = True
