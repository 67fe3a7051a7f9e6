"""Load a ``training/conf`` config with Hydra's Compose API, as a plain dict with ``${...}`` resolved.

The compose context is closed before returning, so the episodes that follow can compose
explorekit's own ``conf/`` in the same process.
"""

from __future__ import annotations

import sys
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


def parse_args(module: str, default: str, args: list[str]) -> tuple[str, list[str]] | None:
    """The config name (``--config-name=NAME``, else ``default``) and the overrides of ``python -m <module>``;
    ``None`` after printing the help (``--help``/``-h``): the usage, then the config file with its keys and comments."""
    name = default
    if args and args[0].startswith("--config-name="):
        name, args = args[0].split("=", 1)[1], args[1:]
    if not any(a in ("-h", "--help") for a in args):
        return name, list(args)
    configs = ", ".join(sorted(p.stem for p in CONF_DIR.glob("*.yaml")))
    if not (CONF_DIR / f"{name}.yaml").is_file():
        print(f"python -m {module}: no config {name!r} in training/conf (configs: {configs})", file=sys.stderr)
        return None
    print(f"usage: python -m {module} [--config-name=NAME] [key=value ...]\n\n"
          f"Hydra overrides of training/conf/{name}.yaml (configs: {configs}). Its keys, defaults and meaning:\n")
    print((CONF_DIR / f"{name}.yaml").read_text(), file=sys.stdout)
    return None
