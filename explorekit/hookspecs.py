"""pluggy hook specifications of explorekit (project name ``explorekit``).

Register hooks return component *classes*; the registry indexes them by their ``name`` so that
selection never depends on hook call order. Observer hooks see each run as it happens.
Every hook is called with keyword arguments.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import pluggy

if TYPE_CHECKING:
    from explorekit.protocols import ScanEvent
    from explorekit.results import DecisionRecord, RunResult

hookspec = pluggy.HookspecMarker("explorekit")
hookimpl = pluggy.HookimplMarker("explorekit")


@hookspec
def explorekit_register_strategies() -> list[type]:
    """Return the ``Strategy`` classes this plugin provides. Called once when the registry is built."""


@hookspec
def explorekit_register_saliency_providers() -> list[type]:
    """Return the ``SaliencyProvider`` classes this plugin provides."""


@hookspec
def explorekit_register_termination_criteria() -> list[type]:
    """Return the ``TerminationCriterion`` classes this plugin provides."""


@hookspec
def explorekit_register_simulators() -> list[type]:
    """Return the ``Simulator`` classes this plugin provides."""


@hookspec
def explorekit_register_map_sources() -> list[type]:
    """Return the ``MapSource`` classes this plugin provides."""


@hookspec
def explorekit_config_dirs() -> list[str | Path]:
    """Return folders of Hydra config groups (``strategy/<name>.yaml``...) to add to explorekit's search path.

    Only needed for configs kept outside the plugin package: a ``conf/`` folder beside the package's
    ``__init__.py`` is found without it.
    """


@hookspec
def explorekit_run_start(run_info: dict[str, Any], output_dir: Path) -> None:
    """Called once before the first decision of an episode, with the map id, seed and resolved config."""


@hookspec
def explorekit_scan(event: ScanEvent) -> None:
    """Called after every integrated scan. ``event.known`` is the live grid: copy it to keep it."""


@hookspec
def explorekit_decision(record: DecisionRecord) -> None:
    """Called after every decision with its terms, the chosen goal and the coverage reached."""


@hookspec
def explorekit_run_end(result: RunResult, output_dir: Path) -> None:
    """Called once after an episode ended and its result files are on disk."""
