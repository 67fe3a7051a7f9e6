"""Old import paths of modules that moved into ``engine``, ``nn`` and ``experiments``, kept working.

``import explorekit.grid`` (and ``from explorekit.grid import OccupancyGrid``) still loads, as the very
module ``explorekit.engine.grid``, with a ``DeprecationWarning`` that names the new path, so plugins
and notebooks written against the flat layout keep running while they are updated.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings
from importlib.machinery import ModuleSpec
from types import ModuleType

GROUPS = {
    "engine": ("grid", "maps", "sensing", "frontiers", "map_index", "planning", "blacklist", "cell_queries", "metrics",
               "transform", "map_image"),
    "nn": ("model", "render", "cam", "input_encoding", "frozen_features", "saliency", "overlays",
           "saliency_stats"),
    "experiments": ("tracking", "jobs", "sync", "report", "comparison", "sweep_progress"),
}
MOVED = {f"explorekit.{name}": f"explorekit.{group}.{name}" for group, names in GROUPS.items() for name in names}


class _Alias(importlib.abc.Loader):
    def __init__(self, target: str) -> None:
        self.target = target

    def create_module(self, spec: ModuleSpec) -> ModuleType:
        warnings.warn(f"{spec.name} moved to {self.target}; import it from there", DeprecationWarning, stacklevel=2)
        return importlib.import_module(self.target)

    def exec_module(self, module: ModuleType) -> None:
        """Nothing to run: the target module is already loaded."""


class MovedModuleFinder(importlib.abc.MetaPathFinder):
    """Resolves an old module path of ``MOVED`` to the module at its new path."""

    def find_spec(self, fullname: str, path: object = None, target: object = None) -> ModuleSpec | None:
        if fullname not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, _Alias(MOVED[fullname]))


def install() -> None:
    """Put the finder on ``sys.meta_path`` once."""
    if not any(isinstance(finder, MovedModuleFinder) for finder in sys.meta_path):
        sys.meta_path.append(MovedModuleFinder())
