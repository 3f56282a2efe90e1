"""Which index columns a listing shows, and what a search value means.

Contract::

    display_columns(df) -> [column]   # key, name, status, the fields that differ, the wall time
    _is_range(v) -> bool              # (lo, hi) with a None for an open end
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd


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


