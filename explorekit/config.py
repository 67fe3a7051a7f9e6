"""Structured configuration: the top-level schema in Hydra's ConfigStore, plugin-section validation
and a Compose-API wrapper for notebooks and tests.

Each plugin section (``simulator``, ``map``, ``strategy``, ``saliency``, ``termination.<name>``)
names its component and is checked against that component's ``Config`` dataclass: an unknown key,
a wrong type or an out-of-range value is a ``ConfigError`` naming the key, before any work starts.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from explorekit.engine.maps import DEFAULT_MIN_REACHABLE_M2
from explorekit.plugins import Registry, default_registry, plugin_config_dirs
from explorekit.validation import ConfigError, check_choice, check_range

# Keys of the map section that every map source shares; the engine reads them, not the source's Config.
ENGINE_MAP_KEYS: tuple[str, ...] = ("start", "min_reachable_m2")


def conf_dir() -> Path:
    """The ``conf/`` folder: packaged beside the code in a wheel, at the repository root in a checkout."""
    packaged = Path(__file__).parent / "conf"
    return packaged if packaged.is_dir() else Path(__file__).resolve().parent.parent / "conf"


def plugin_search_paths() -> list[str]:
    """Hydra search-path entries (``file://...``) of the config folders the registered plugins ship."""
    return [f"file://{folder}" for folder in plugin_config_dirs(default_registry().manager)]


@dataclass
class FrontierSettings:
    """Frontier filtering: minimum chain length and the blacklist for frontiers that keep failing."""

    min_size_m: float = 0.5
    blacklist_after: int = 3
    blacklist_radius_m: float = 0.5

    def __post_init__(self) -> None:
        check_range("frontiers.min_size_m", self.min_size_m, low=0.0)
        check_range("frontiers.blacklist_after", self.blacklist_after, low=1, integer=True)
        check_range("frontiers.blacklist_radius_m", self.blacklist_radius_m, low=0.0)


@dataclass
class RunnerSettings:
    """Loop guards and outputs.

    An episode is truncated after ``no_progress_decisions`` decisions without a newly observed cell.
    ``overlay_every`` > 0 saves a saliency overlay every that many decisions (and at the last one).
    ``max_decisions`` bounds an episode even when a simulator's clock stands still.
    """

    no_progress_decisions: int = 40
    progress: bool = True
    overlay_every: int = 0
    max_decisions: int = 20000

    def __post_init__(self) -> None:
        check_range("runner.no_progress_decisions", self.no_progress_decisions, low=1, integer=True)
        check_range("runner.overlay_every", self.overlay_every, low=0, integer=True)
        check_range("runner.max_decisions", self.max_decisions, low=1, integer=True)


@dataclass
class ClassifierSettings:
    """The termination classifier shared by the ``cnn`` criterion and the saliency providers.

    ``checkpoint``: its file (``None`` → the shipped one). The plugin sections read it through
    ``${classifier.checkpoint}``, so one key selects the network for both and a decision runs it once.
    ``recompute_fraction``: both read the map again only when more than this share of its known cells
    changed since their last reading (0, the paper: every decision; ``explorekit.nn.recompute``).
    """

    checkpoint: str | None = None
    recompute_fraction: float = 0.0

    def __post_init__(self) -> None:
        check_range("classifier.recompute_fraction", self.recompute_fraction, low=0.0, high=1.0)


@dataclass
class ExplorekitSchema:
    """The top level of ``conf/config.yaml``; plugin sections are validated by their components."""

    seed: int = 0
    beta: float = 0.0
    classifier: ClassifierSettings = field(default_factory=ClassifierSettings)
    simulator: Any = field(default_factory=dict)
    map: Any = field(default_factory=dict)
    strategy: Any = field(default_factory=dict)
    saliency: Any = field(default_factory=dict)
    termination: Any = field(default_factory=dict)
    tracking: Any = field(default_factory=dict)
    frontiers: FrontierSettings = field(default_factory=FrontierSettings)
    runner: RunnerSettings = field(default_factory=RunnerSettings)
    output_dir: str | None = None
    label: str | None = None


ConfigStore.instance().store(name="explorekit_schema", node=ExplorekitSchema)


def build_config(cls: type, section: dict[str, Any], key: str, drop: tuple[str, ...] = ("name",)) -> Any:
    """Validate ``section`` against the dataclass ``cls`` and return an instance; errors name ``key``."""
    values = {k: v for k, v in section.items() if k not in drop}
    if not dataclasses.is_dataclass(cls):
        raise ConfigError(f"{key}: component Config {cls!r} is not a dataclass")
    try:
        merged = OmegaConf.merge(OmegaConf.structured(cls), values)
        return OmegaConf.to_object(merged)
    except OmegaConfBaseException as exc:
        detail = str(exc).splitlines()[0]
        full_key = getattr(exc, "full_key", None)
        known = ", ".join(sorted([*drop, *(f.name for f in dataclasses.fields(cls))]))
        raise ConfigError(f"{key}{'.' + str(full_key) if full_key else ''}: {detail}; known keys of {key}: {known}") from None


@dataclass(frozen=True)
class Selection:
    """A validated component choice: its class and its config instance."""

    name: str
    cls: type
    config: Any


@dataclass(frozen=True)
class RunSpec:
    """A fully validated experiment: the components and the engine settings.

    ``min_reachable_m2`` is the least free area that must be reachable from the start (``map.min_reachable_m2``).
    """

    seed: int
    beta: float
    map_source: Selection
    start: tuple[float, float, float] | None
    simulator: Selection
    strategy: Selection
    saliency: Selection
    criteria: tuple[Selection, ...]
    frontiers: FrontierSettings
    runner: RunnerSettings
    raw: dict[str, Any]
    min_reachable_m2: float = DEFAULT_MIN_REACHABLE_M2


def _select(registry: Registry, kind: str, section: Any, key: str, name_key: str = "name") -> Selection:
    if not isinstance(section, dict):
        raise ConfigError(f"{key} must be a mapping, got {section!r}")
    name = section.get(name_key)
    if not isinstance(name, str):
        raise ConfigError(f"{key}.{name_key} must name a {kind}; known: {', '.join(registry.names(kind))}")
    cls = registry.get(kind, name)
    return Selection(name, cls, build_config(cls.Config, section, key, drop=(name_key,)))


def _start(map_section: dict[str, Any]) -> tuple[float, float, float] | None:
    start = map_section.get("start")
    if start is None:
        return None
    if not isinstance(start, (list, tuple)) or len(start) not in (2, 3):
        raise ConfigError(f"map.start={start!r} must be [x, y] or [x, y, theta] in metres and radians")
    values = [float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None for v in start]
    if None in values:
        raise ConfigError(f"map.start={start!r} must hold numbers")
    x, y, *rest = values
    return (x, y, rest[0] if rest else 0.0)  # type: ignore[return-value]


def _min_reachable_m2(map_section: dict[str, Any]) -> float:
    value = map_section.get("min_reachable_m2", DEFAULT_MIN_REACHABLE_M2)
    check_range("map.min_reachable_m2", value, low=0.0)
    return float(value)


def resolve(cfg: DictConfig | dict[str, Any], registry: Registry) -> RunSpec:
    """Check every section of ``cfg`` and build the run's component selections."""
    raw = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
    assert isinstance(raw, dict)
    check_range("seed", raw.get("seed", 0), low=0, integer=True)
    check_range("beta", raw.get("beta", 0.0))
    tracking = raw.get("tracking") or {}
    check_choice("tracking.backend", tracking.get("backend", "none"), ["mlflow", "none"])
    build_config(ClassifierSettings, raw.get("classifier") or {}, "classifier", drop=())
    map_section = dict(raw.get("map") or {})
    source_section = {k: v for k, v in map_section.items() if k not in ENGINE_MAP_KEYS}
    map_source = _select(registry, "map_source", source_section, "map", "source")
    termination = raw.get("termination") or {}
    if not isinstance(termination, dict):
        raise ConfigError(f"termination must be a mapping of criteria, got {termination!r}")
    criteria = []
    for key, section in termination.items():
        criteria.append(_select(registry, "termination", section, f"termination.{key}"))
    present = {c.name for c in criteria}
    for name in registry.names("termination"):
        cls = registry.get("termination", name)
        if getattr(cls, "always_on", False) and name not in present:
            criteria.append(Selection(name, cls, cls.Config()))
    return RunSpec(
        seed=int(raw.get("seed", 0)),
        beta=float(raw.get("beta", 0.0)),
        map_source=map_source,
        start=_start(map_section),
        simulator=_select(registry, "simulator", raw.get("simulator") or {}, "simulator"),
        strategy=_select(registry, "strategy", raw.get("strategy") or {}, "strategy"),
        saliency=_select(registry, "saliency", raw.get("saliency") or {"name": "none"}, "saliency"),
        criteria=tuple(criteria),
        frontiers=build_config(FrontierSettings, raw.get("frontiers") or {}, "frontiers", drop=()),
        runner=build_config(RunnerSettings, raw.get("runner") or {}, "runner", drop=()),
        raw=raw,
        min_reachable_m2=_min_reachable_m2(map_section),
    )


def compose(overrides: list[str] | None = None, config_name: str = "config") -> DictConfig:
    """Hydra's Compose API on explorekit's ``conf/``, for notebooks and tests (no working-dir change)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=list(overrides or []))
