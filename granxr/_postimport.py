"""Run a function once a module has been imported (a post-import hook), without importing it.

``import granxr`` registers the ``ds.gran`` accessor, which needs xarray; importing xarray
costs ~0.1 s that ``granxr catalog list`` and other index-only work never use. So the accessor
is registered at once when xarray is already imported, else right after whoever imports xarray
first has imported it (granxr's own ``Catalog.open``, or the user's ``import xarray``).

:func:`when_imported` puts a finder first on :data:`sys.meta_path` that answers only for that
module name: it removes itself, finds the module's real spec, and wraps its loader so that
``then()`` runs after the module's code. The wrapper hands every other attribute (resource
readers, ``get_source``, …) to the real loader.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import sys
from collections.abc import Callable
from types import ModuleType
from typing import Any


class _Loader(importlib.abc.Loader):
    def __init__(self, loader: Any, then: Callable[[], None]):
        self._loader = loader
        self._then = then

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._loader.exec_module(module)
        module.__loader__ = self._loader
        if module.__spec__ is not None:
            module.__spec__.loader = self._loader
        self._then()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._loader, name)


class _Finder(importlib.abc.MetaPathFinder):
    def __init__(self, name: str, then: Callable[[], None]):
        self.name = name
        self.then = then

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> importlib.machinery.ModuleSpec | None:
        if fullname != self.name:
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None:
            return spec
        spec.loader = _Loader(spec.loader, self.then)
        return spec


def when_imported(name: str, then: Callable[[], None]) -> None:
    """``then()`` now if module ``name`` is imported, else right after it is first imported."""
    if name in sys.modules:
        then()
        return
    if not any(isinstance(f, _Finder) and f.name == name and f.then == then for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder(name, then))
