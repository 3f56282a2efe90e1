"""Re-keying: a catalog whose store names follow another key rule (:mod:`granxr.catalog.keys`)
is renamed to the current one, once; nothing is deleted (:meth:`Catalog.reindex` says how).

Contract::

    ensure_keys(cat)                      # re-key once if .keys.json is missing or stale
    reindex(cat, rebuild) -> list[dict]   # Catalog.reindex (rebuild: the index too)
"""

from __future__ import annotations

import logging
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from granxr import plugins
from granxr.catalog.index import Entry, _fingerprint, _progress, _store_entry
from granxr.catalog.keys import keys_file_current, run_key, write_keys_file
from granxr.scene import Scene

if TYPE_CHECKING:
    from granxr.catalog.core import Catalog

log = logging.getLogger(__name__)


def ensure_keys(cat: Catalog) -> None:
    """Re-key the catalog once if its ``.keys.json`` is missing or out of date."""
    if cat._keys_checked:
        return
    cat._keys_checked = True
    if not cat.runs_dir.is_dir() or keys_file_current(cat):
        return
    log.info("re-keying %s to the current key scheme", cat.root)
    try:
        reindex(cat, rebuild=False)  # the index follows the renames; reads catch up the rest
    except OSError as exc:  # e.g. a read-only catalog: its runs are read where they are
        warnings.warn(f"granxr: could not re-key catalog {cat.root} ({exc}); run "
                      f"`granxr catalog reindex` with write access", RuntimeWarning, stacklevel=3)

def reindex(cat: Catalog, rebuild: bool) -> list[dict[str, str]]:
    """:meth:`Catalog.reindex`; without ``rebuild`` only the renames (each noted in the index)."""
    moves: list[dict[str, str]] = []
    failed: list[str] = []
    if cat.tmp_dir.is_dir():
        for old in sorted(cat.tmp_dir.glob("*.replaced-*")):
            try:
                dest = cat._move_aside(old, old.name.split(".")[0])
            except OSError as exc:
                failed.append(f"{old}: {exc}")
                continue
            if dest is not None:
                moves.append({"store": old.name, "key": dest.name.split(".")[0],
                              "path": str(dest), "action": "outdated"})
    stores = sorted(cat.runs_dir.glob("*.zarr")) if cat.runs_dir.is_dir() else []
    entries: dict[str, Entry] = {}  # the index, read in the same pass
    touched: set[str] = set()       # names whose store a rename changed: read again after
    bar = _progress(len(stores), "reindex", always=True) if rebuild else None
    cat._idx.deferred = rebuild
    try:
        for path in stores:
            if bar is not None:
                bar.update()
            sig = _fingerprint(path) if rebuild else None
            try:
                attrs = cat._read_attrs(path)
                if not attrs.get("complete"):
                    if rebuild:
                        entries[path.stem] = _store_entry(path, sig, attrs)
                    continue
                scene = Scene.model_validate_json(attrs["scene"])
                if rebuild:
                    entries[path.stem] = _store_entry(path, sig, attrs, scene)
                cls = plugins.simulator_class(str(attrs.get("simulator") or scene.simulator))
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
            _rekey(cat, path, key, attrs, moves, failed)
    finally:
        cat._idx.deferred = False
        if bar is not None:
            bar.close()
    if rebuild:
        for name in touched:
            entries.pop(name, None)
            if cat.path_of(name).exists():
                entries[name] = _store_entry(cat.path_of(name))
        if stores or cat._idx.db_path.exists():
            cat._idx.rebuild(entries)
    cat._keys_checked = True
    if failed:  # .keys.json stays out of date: the next read tries again
        raise OSError(f"could not re-key {len(failed)} store(s): {'; '.join(failed[:3])}")
    if cat.runs_dir.is_dir():
        write_keys_file(cat)
    return moves

def _rekey(cat: Catalog, path: Path, key: str, attrs: dict[str, Any], moves: list[dict[str, str]],
           failed: list[str]) -> None:
    """Rename the store ``path`` to ``key`` (see :meth:`Catalog.reindex`), recording what moved."""
    try:
        cat._set_attrs(path, key=key, previous_key=attrs.get("key", path.stem))
        dest, aside = cat._install(path, key, keep_equal=True)
    except FileNotFoundError:  # re-keyed by a concurrent process
        return
    except (OSError, RuntimeError) as exc:  # e.g. read-only: read it where it is
        cat._aliases.setdefault(key, path)
        failed.append(f"{path}: {exc}")
        return
    for a in aside:
        moves.append({"store": key, "key": key, "path": str(a), "action": "displaced"})
    if dest == cat.path_of(key):
        action = "renamed"
    else:  # kept in outdated/: the same version as the run (a duplicate) or another
        run = cat._attrs_or_none(cat.path_of(key)) or {}
        same = str(run.get("simulator_version")) == str(attrs.get("simulator_version"))
        action = "duplicate" if same else "outdated"
    moves.append({"store": path.stem, "key": key, "path": str(dest), "action": action})
