"""``granxr catalog list`` of a large catalog, served from the text it printed last.

Listing 10⁵ runs takes numpy, pandas and pydantic (~0.4 s to import) and the index table
(~0.2 s to unpickle) before one line is formatted. Yet a large catalog is listed far more often
than it changes. So the list of a catalog above :data:`granxr.catalog.VERIFY_MAX_STORES` stores
(where a read lists ``runs/`` and stats nothing) is kept in ``list.cache`` in the catalog root:
one JSON header line, then the text exactly as printed. :func:`cached` returns that text when
everything the list depends on is as it was, else None (and the CLI lists the slow way, then
:func:`save` writes the cache anew). It needs only the standard library, and costs one listing
of ``runs/`` and of ``outdated/`` and one query of ``index.sqlite``.

What the header records, and :func:`cached` compares:

* ``root``: the catalog root as spelt on the command line (the list prints paths under it);
* ``epoch`` and ``gen`` of ``index.sqlite`` (every commit, removal or re-keying bumps ``gen``;
  a rebuild changes ``epoch``);
* a digest of the names in ``runs/`` and in ``outdated/`` (stores added or removed by hand);
* a digest of ``.keys.json`` (a catalog to re-key is listed the slow way, which re-keys it);
* the environment the statuses and the format came from: granxr's version, the Python version,
  the modification times of the ``sys.path`` folders (installing or removing a package changes
  them) and of the source files of the simulator classes and of the list's own code.

A store edited in place by hand is not seen, exactly as the list without ``--verify`` does not
see it above that size; ``--verify``, ``--where``, ``--json`` and ``--csv`` always list the slow
way. A cache that cannot be read or written is ignored.
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import sys
import uuid
from collections.abc import Iterable
from pathlib import Path
from typing import Any

#: the layout of list.cache (header fields, text after the first line)
FORMAT = 1
CACHE_FILE = "list.cache"


def default_root() -> Path:
    """The catalog root when none is given: ``$GRANXR_CATALOG``, else ``./catalog``."""
    return Path(os.environ.get("GRANXR_CATALOG", "catalog"))


def _digest(names: Iterable[str]) -> str:
    return hashlib.sha1("\n".join(sorted(names)).encode()).hexdigest()


def _zarr_names(folder: Path) -> list[str]:
    try:
        return [n for n in os.listdir(folder) if n.endswith(".zarr")]
    except (FileNotFoundError, NotADirectoryError):
        return []


def _stamp(path: str | os.PathLike) -> list[int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return [st.st_mtime_ns, st.st_size]


def _environment(files: Iterable[str]) -> list[Any]:
    import granxr

    return [granxr.__version__, sys.version, [[p, _stamp(p or ".")] for p in sys.path],
            [[f, _stamp(f)] for f in sorted(files)]]


def _index_generation(root: Path) -> list[str] | None:
    """``[epoch, gen]`` of ``index.sqlite``, read-only; None when it cannot be read."""
    path = root / "index.sqlite"
    if not path.is_file():
        return None
    try:
        con = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True, timeout=5.0)
        try:
            meta = dict(con.execute("SELECT name, value FROM meta WHERE name IN ('epoch', 'gen')").fetchall())
        finally:
            con.close()
    except sqlite3.Error:
        return None
    if set(meta) != {"epoch", "gen"}:
        return None
    return [str(meta["epoch"]), str(meta["gen"])]


def _keys_digest(root: Path) -> str | None:
    try:
        return hashlib.sha1((root / ".keys.json").read_bytes()).hexdigest()
    except OSError:
        return None


def _header(root: Path, spelt: str, runs: Iterable[str], files: Iterable[str],
            generation: list[str] | None) -> dict[str, Any]:
    return {"format": FORMAT, "root": spelt, "generation": generation,
            "runs": _digest(runs), "outdated": _digest(_zarr_names(root / "outdated")),
            "keys": _keys_digest(root), "environment": _environment(files)}


def cached(root: str | os.PathLike) -> str | None:
    """The text ``granxr catalog list`` would print for ``root`` now, if ``list.cache`` holds it."""
    spelt = str(root)
    root = Path(root)
    try:
        with open(root / CACHE_FILE, encoding="utf-8") as f:
            head = json.loads(f.readline())
            if not (isinstance(head, dict) and head.get("format") == FORMAT and head.get("root") == spelt):
                return None
            generation = _index_generation(root)
            if generation is None or head.get("generation") != generation:
                return None
            files = head["environment"][3]
            now = _header(root, spelt, (n[:-5] for n in _zarr_names(root / "runs")),
                          [f for f, _ in files], generation)
            if now != head:
                return None
            return f.read()
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return None


def save(root: str | os.PathLike, runs: Iterable[str], generation: list[str], files: Iterable[str],
         text: str) -> None:
    """Write ``list.cache``: ``text``, the list of ``root`` whose ``runs/`` held ``runs`` (names
    without ``.zarr``) when ``index.sqlite`` was at ``generation``; ``files``: the source files
    the statuses and the text came from (their changes invalidate it). Atomic; failures ignored."""
    spelt = str(root)
    root = Path(root)
    tmp = root / f"{CACHE_FILE}.{uuid.uuid4().hex[:8]}.tmp"
    try:
        head = _header(root, spelt, runs, files, generation)
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(json.dumps(head) + "\n" + text)
        os.replace(tmp, root / CACHE_FILE)
    except OSError:
        tmp.unlink(missing_ok=True)


def drop(root: str | os.PathLike) -> None:
    """Delete ``list.cache`` (missing is fine)."""
    try:
        (Path(root) / CACHE_FILE).unlink()
    except OSError:
        pass
