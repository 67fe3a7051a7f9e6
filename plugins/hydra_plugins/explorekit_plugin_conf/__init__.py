"""Adds the Hydra config folders that explorekit plugins ship to explorekit's search path.

A plugin package with ``conf/strategy/my_strategy.yaml`` beside its ``__init__.py`` (or a folder
returned by its ``explorekit_config_dirs`` hook) can then be chosen as ``strategy=my_strategy``
after ``pip install``, with no ``hydra.searchpath`` on the command line. Other Hydra apps (the
training pipeline's) are left alone: only a search path whose primary folder is explorekit's ``conf/``
is extended.
"""

from pathlib import Path

from hydra.core.config_search_path import ConfigSearchPath
from hydra.plugins.search_path_plugin import SearchPathPlugin


class ExplorekitPluginConf(SearchPathPlugin):
    """Appends every registered plugin's config folder after explorekit's own ``conf/``."""

    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        from explorekit.config import conf_dir, plugin_search_paths

        own = conf_dir().resolve()
        if not any(e.provider == "main" and _local(e.path) == own for e in search_path.get_path()):
            return
        for path in plugin_search_paths():
            search_path.append(provider="explorekit-plugin", path=path)


def _local(path: str) -> Path | None:
    """The folder of a ``file://`` (or scheme-less) search-path entry, else None."""
    if "://" in path and not path.startswith("file://"):
        return None
    return Path(path.removeprefix("file://")).resolve()
