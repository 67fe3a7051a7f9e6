"""Command-line overrides checked before Hydra starts a run, so that a typo is an input error (exit 2)
that lists what exists instead of Hydra's ``Key 'radius' is not in struct`` (exit 1).

Two mistakes are caught: a group option without a config (``strategy=my_strategy`` where no
``strategy/my_strategy.yaml`` is on the search path; when a plugin registers that component, the error
says how to ship its config) and a key that the composed config lacks (``strategy.radius=2``; the
error lists the keys of that section). Keys added with ``+`` or ``++`` are left to the component's
``Config`` check.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override, OverrideType, ValueType
from hydra.errors import ConfigCompositionException, MissingConfigException, OverrideParseException
from omegaconf import DictConfig, OmegaConf

from explorekit.config import compose, conf_dir, plugin_search_paths
from explorekit.plugins import Registry
from explorekit.validation import ConfigError

# Config groups whose options are plugin components, and the component kind each selects.
GROUP_KINDS: dict[str, str] = {"strategy": "strategy", "saliency": "saliency", "termination": "termination",
                               "simulator": "simulator"}

_CHOICE_SWEEPS = (ValueType.CHOICE_SWEEP, ValueType.SIMPLE_CHOICE_SWEEP)


def check_overrides(argv: list[str], registry: Registry) -> None:
    """Raise a ``ConfigError`` naming the first override of ``argv`` (``explorekit run``'s arguments) that
    selects a missing config or sets a key the config does not have."""
    overrides = _parse([a for a in argv if not a.startswith("-") and "=" in a])
    keys = [o for o in overrides if o.type == OverrideType.CHANGE and "." in o.key_or_group and not _is_hydra(o)]
    base = [o for o in overrides if o not in keys and (not _is_hydra(o) or o.key_or_group == "hydra.searchpath")]
    for cfg in _compositions(base, registry):
        for override in keys:
            _check_key(cfg, override.key_or_group)


def _parse(tokens: list[str]) -> list[Override]:
    try:
        return OverridesParser.create().parse_overrides(tokens)
    except OverrideParseException as exc:
        raise ConfigError(str(exc).splitlines()[0]) from None


def _is_hydra(override: Override) -> bool:
    return override.key_or_group == "hydra" or override.key_or_group.startswith(("hydra.", "hydra/"))


def _compositions(base: list[Override], registry: Registry) -> list[DictConfig]:
    """The config composed for every combination of the options swept over config groups; a sweep over a
    value (``seed=0,1``) is composed at its first value, or left out when it is a range or an interval."""
    options = []
    for o in base:
        if not o.is_sweep_override():
            options.append([o.input_line])
        elif o.value_type in _CHOICE_SWEEPS:
            values = [f"{_prefix(o)}{o.key_or_group}={v}" for v in o.sweep_string_iterator()]
            options.append(values if _is_group(o.key_or_group) else values[:1])
    return [_compose(list(choice), registry) for choice in itertools.product(*options)]


def _is_group(key: str) -> bool:
    """Whether ``key`` names a config group folder of explorekit's ``conf/`` or of a plugin's."""
    return any((Path(p.removeprefix("file://")) / key).is_dir() for p in [str(conf_dir()), *plugin_search_paths()])


def _prefix(override: Override) -> str:
    return {OverrideType.ADD: "+", OverrideType.FORCE_ADD: "++", OverrideType.DEL: "~"}.get(override.type, "")


def _compose(overrides: list[str], registry: Registry) -> DictConfig:
    try:
        return compose(overrides)
    except MissingConfigException as exc:
        raise ConfigError(_missing_config(exc, registry)) from None
    except ConfigCompositionException as exc:
        raise ConfigError(" ".join(str(exc).split())) from None


def _missing_config(exc: MissingConfigException, registry: Registry) -> str:
    """What is missing, what exists, and, for a registered component without a config, how to add one."""
    group, _, name = (exc.missing_cfg_file or "").rpartition("/")
    kind = GROUP_KINDS.get(group)
    if not group or not name:
        return " ".join(str(exc).split())
    found = f"configs in {group}/: {', '.join(exc.options or []) or '(none)'}"
    info = registry.components.get(kind or "", {}).get(name)
    if info is None:
        known = f"; registered {kind} components: {', '.join(registry.names(kind))}" if kind else ""
        return (f"{group}={name}: no config {group}/{name}.yaml on the search path ({found}{known}); a folder of your own "
                f"is added with hydra.searchpath=[file:///path/to/conf]")
    return (f"{group}={name}: the {kind} {name!r} is registered by plugin {info.plugin!r} (package {info.distribution}), "
            f"but no config {group}/{name}.yaml is on the search path ({found}). Ship it inside the plugin package as "
            f"conf/{group}/{name}.yaml (beside its __init__.py) with 'name: {name}' and its Config keys, or return its "
            "folder from the plugin's explorekit_config_dirs() hook")


def _check_key(cfg: DictConfig, dotted: str) -> None:
    """A ``ConfigError`` listing the known keys where ``dotted`` leaves the composed config."""
    node: Any = OmegaConf.to_container(cfg, resolve=False)
    parts = dotted.split(".")
    for depth, part in enumerate(parts):
        if not isinstance(node, dict):
            return
        if part not in node:
            where = ".".join(parts[:depth]) or "the top level"
            component = f" ({node['name']})" if depth and isinstance(node.get("name"), str) else ""
            raise ConfigError(f"{dotted}: unknown key {part!r} in {where}{component}; known keys: {', '.join(sorted(node))}")
        node = node[part]
