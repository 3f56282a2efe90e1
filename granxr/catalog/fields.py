"""One vocabulary of field names: the scene's dotted names (``boundary.kind``, ``system.box``)
everywhere a run is looked up (``--where``, :meth:`Catalog.search`, ``open_sweep``), with the
index's short columns (``boundary``, ``box``) as aliases, and values read by the scene's types.

Contract::

    column_of(name) -> str               # "system.box" or "box" -> "box"; ValueError if unknown
    parse(name, text) -> value           # a command line's text by the field's type: booleans
                                         # (true/True/1), None (none/null), ranges "20..40"
                                         # -> (20.0, 40.0) ("20.." or "..40": an open end)
    check(name, value)                   # ValueError if the value can never match (a kind not
                                         # allowed, a word for a number, a number for a word)
    IndexFrame                           # the index table: index["system.box"] is its "box"
"""

from __future__ import annotations

import typing
from typing import Any

import pandas as pd

from granxr.scene import FLAT_NAMES, Scene, parse_value

#: dotted scene name → index column (the columns are the short aliases)
DOTTED: dict[str, str] = {(f"{s}.{f}" if s else f): col for (s, f), col in FLAT_NAMES.items()}
_FIELD_OF: dict[str, tuple[str, str]] = {col: key for key, col in FLAT_NAMES.items()}

#: index columns that hold comma-separated names: a value matches a row that has it
LIST_COLUMNS = frozenset({"sweeps", "tags"})
#: index columns of free text: a value matches a row whose text contains it (any case)
TEXT_COLUMNS = frozenset({"notes"})

_TRUE = {"true", "yes", "on", "1"}
_FALSE = {"false", "no", "off", "0"}
_NONE = {"none", "null", "~"}


class IndexFrame(pd.DataFrame):
    """The catalog's index, a DataFrame whose columns a scene's dotted name selects too:
    ``index["system.box"]`` is ``index["box"]``, ``index[["boundary.kind", "seed"]]`` two columns."""

    @property
    def _constructor(self):
        return IndexFrame

    def __getitem__(self, key):
        if isinstance(key, str) and key in DOTTED and key not in self.columns:
            key = DOTTED[key]
        elif isinstance(key, list) and all(isinstance(k, str) for k in key):
            key = [DOTTED[k] if k in DOTTED and k not in self.columns else k for k in key]
        return super().__getitem__(key)


def column_of(name: str, columns=None) -> str:
    """The index column a dotted scene name or a column name means."""
    col = DOTTED.get(name, name)
    known = set(DOTTED.values()) if columns is None else set(columns)
    if col not in known:
        names = sorted(set(DOTTED) | known)
        raise ValueError(f"unknown catalog field {name!r}; known: {', '.join(names)}")
    return col


def _info(col: str):
    """(python type, allowed values or None) of the scene field behind an index column."""
    key = _FIELD_OF.get(col)
    if key is None:
        return None, None
    section, field = key
    model: Any = Scene
    if section:
        ann = Scene.model_fields[section].annotation
        model = next((a for a in typing.get_args(ann) if hasattr(a, "model_fields")), ann)
    name = "from_" if field == "from" else field
    info = model.model_fields.get(name)
    if info is None:
        return None, None
    ann = info.annotation
    args = [a for a in typing.get_args(ann) if a is not type(None)] or [ann]
    if typing.get_origin(args[0]) is typing.Literal:
        return str, tuple(typing.get_args(args[0]))
    if (section, field) == ("boundary", "kind"):
        from granxr.boundary import BOUNDARIES

        return str, tuple(BOUNDARIES)
    if (section, field) == ("", "simulator"):
        return str, None
    return (args[0] if isinstance(args[0], type) else None), None


def parse(name: str, text: str) -> Any:
    """A command line's ``--where`` value of field ``name``, read by the field's type."""
    kind, _ = _info(DOTTED.get(name, name))
    t = text.strip()
    if t.lower() in _NONE:
        return None
    if ".." in t and kind in (int, float):
        lo, _, hi = t.partition("..")
        return (float(lo) if lo.strip() else None, float(hi) if hi.strip() else None)
    if kind is bool:
        if t.lower() in _TRUE:
            return True
        if t.lower() in _FALSE:
            return False
        raise ValueError(f"{name} = {text!r} can never match: {name} is true or false")
    if kind is str:
        return t.strip("\"'")
    return parse_value(t)


def check(name: str, value: Any) -> None:
    """ValueError if ``value`` (or any of a list's values) can never match field ``name`` (a
    column that is not a scene field, such as ``tags``, takes anything)."""
    kind, allowed = _info(DOTTED.get(name, name))
    values = list(value) if isinstance(value, (list, set)) else [value]
    for v in values:
        if v is None or isinstance(value, tuple):
            continue
        if allowed is not None and v not in allowed:
            raise ValueError(f"{name} = {v!r} can never match: allowed {', '.join(map(str, allowed))}")
        if kind in (int, float) and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise ValueError(f"{name} = {v!r} can never match: {name} is a number")
        if kind is bool and not isinstance(v, bool):
            raise ValueError(f"{name} = {v!r} can never match: {name} is true or false")
