"""Load a ``training/conf`` config with Hydra's Compose API, as a plain dict with ``${...}`` resolved.

The compose context is closed before returning, so the episodes that follow can compose
explorekit's own ``conf/`` in the same process.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

CONF_DIR = Path(__file__).resolve().parent / "conf"


def load_config(name: str, overrides: list[str]) -> dict[str, Any]:
    """Compose ``training/conf/<name>.yaml`` with Hydra ``overrides`` (``key=value``, ``+key=value``)."""
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name=name, overrides=list(overrides))
    container = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(container, dict)
    return container
