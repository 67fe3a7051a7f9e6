"""The plugin manager and the by-name component registry built from it.

Discovery order: the built-in plugin packages, then the ``explorekit`` entry-point group (skipped
when ``EXPLOREKIT_DISABLE_PLUGIN_AUTOLOAD`` is set). Components are indexed by ``name``; two
components of one kind with the same name are an error naming both plugins.
"""

from __future__ import annotations

import functools
import importlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

import pluggy

from explorekit import hookspecs

BUILTIN_PLUGINS: tuple[str, ...] = (
    "explorekit_maps",
    "explorekit_grid2d",
    "explorekit_strategies",
    "explorekit_saliency",
    "explorekit_termination",
)

KIND_HOOKS: dict[str, str] = {
    "strategy": "explorekit_register_strategies",
    "saliency": "explorekit_register_saliency_providers",
    "termination": "explorekit_register_termination_criteria",
    "simulator": "explorekit_register_simulators",
    "map_source": "explorekit_register_map_sources",
}


class PluginError(LookupError):
    """A plugin problem: an unknown or duplicate component name, or a malformed component."""


@dataclass(frozen=True)
class ComponentInfo:
    """One registered component: its kind, name, class and the plugin (and distribution) providing it."""

    kind: str
    name: str
    cls: type
    plugin: str
    distribution: str


@dataclass
class Registry:
    """Components of every kind, by name, plus the plugin manager for the observer hooks."""

    manager: pluggy.PluginManager
    components: dict[str, dict[str, ComponentInfo]] = field(default_factory=dict)

    def get(self, kind: str, name: str) -> type:
        """The class registered as ``name`` for ``kind``; the error lists the known names."""
        if kind not in KIND_HOOKS:
            raise PluginError(f"unknown component kind {kind!r}; kinds are {sorted(KIND_HOOKS)}")
        known = self.components.get(kind, {})
        if name not in known:
            raise PluginError(f"unknown {kind} {name!r}; known {kind} names: {', '.join(sorted(known)) or '(none)'}")
        return known[name].cls

    def names(self, kind: str) -> list[str]:
        return sorted(self.components.get(kind, {}))

    def all(self) -> list[ComponentInfo]:
        return [info for kind in KIND_HOOKS for info in sorted(self.components.get(kind, {}).values(), key=lambda i: i.name)]


def _distribution_names(manager: pluggy.PluginManager) -> dict[int, str]:
    return {id(plugin): dist.project_name for plugin, dist in manager.list_plugin_distinfo()}


def _plugin_label(manager: pluggy.PluginManager, plugin: object) -> str:
    return manager.get_name(plugin) or getattr(plugin, "__name__", repr(plugin))


def build_registry(manager: pluggy.PluginManager) -> Registry:
    """Index every component that ``manager``'s plugins register, by kind and name."""
    registry = Registry(manager=manager)
    dists = _distribution_names(manager)
    for kind, hook_name in KIND_HOOKS.items():
        table: dict[str, ComponentInfo] = {}
        hook = getattr(manager.hook, hook_name)
        for impl in hook.get_hookimpls():
            plugin_label = _plugin_label(manager, impl.plugin)
            for cls in impl.function() or []:
                name = getattr(cls, "name", None)
                if not isinstance(name, str) or not name:
                    raise PluginError(f"plugin {plugin_label!r} registers a {kind} {cls!r} without a string 'name'")
                if not hasattr(cls, "Config"):
                    raise PluginError(f"plugin {plugin_label!r}: {kind} {name!r} has no 'Config' dataclass")
                if name in table:
                    raise PluginError(
                        f"duplicate {kind} name {name!r}: registered by plugin {table[name].plugin!r} "
                        f"and by plugin {plugin_label!r}"
                    )
                table[name] = ComponentInfo(kind, name, cls, plugin_label, dists.get(id(impl.plugin), "explorekit"))
        registry.components[kind] = table
    return registry


def plugin_config_dirs(manager: pluggy.PluginManager) -> list[Path]:
    """The Hydra config folders that ``manager``'s plugins ship: each package's ``conf/``, then those its
    ``explorekit_config_dirs`` hook returns. A folder a hook names that does not exist is a ``PluginError``."""
    dirs: list[Path] = []
    for plugin in manager.get_plugins():
        package_dir = Path(getattr(plugin, "__file__", None) or ".").parent
        if getattr(plugin, "__path__", None) is not None and (package_dir / "conf").is_dir():
            dirs.append((package_dir / "conf").resolve())
    for impl in manager.hook.explorekit_config_dirs.get_hookimpls():
        for folder in impl.function() or []:
            path = Path(folder).resolve()
            if not path.is_dir():
                raise PluginError(f"plugin {_plugin_label(manager, impl.plugin)!r}: explorekit_config_dirs names {str(folder)!r}, "
                                  "which is not a folder")
            dirs.append(path)
    return list(dict.fromkeys(dirs))


def make_manager(extra_plugins: tuple[ModuleType | object, ...] = (), autoload: bool | None = None) -> pluggy.PluginManager:
    """A fresh plugin manager: built-ins, then entry points, then ``extra_plugins``."""
    manager = pluggy.PluginManager("explorekit")
    manager.add_hookspecs(hookspecs)
    for module_name in BUILTIN_PLUGINS:
        manager.register(importlib.import_module(module_name), name=module_name)
    if autoload is None:
        autoload = not os.environ.get("EXPLOREKIT_DISABLE_PLUGIN_AUTOLOAD")
    if autoload:
        manager.load_setuptools_entrypoints("explorekit")
    for plugin in extra_plugins:
        manager.register(plugin)
    return manager


@functools.cache
def default_registry() -> Registry:
    """The process-wide registry of built-in and entry-point plugins, built on first use."""
    return build_registry(make_manager())
