"""Issue 19, item 1: a plugin package ships its Hydra configs, so ``strategy=NAME`` works after
``pip install -e``, and a typo or a missing config is an input error (exit 2) that lists what exists.

The package is built in a temporary folder outside the repository and installed, editable, into a
temporary environment layered over the project's (its site-packages read through a ``.pth``), so the
project's own environment is left as it was.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from explorekit.plugins import PluginError, make_manager, plugin_config_dirs

PYPROJECT = """\
[build-system]
requires = ["setuptools"]
build-backend = "setuptools.build_meta"

[project]
name = "my-strategies"
version = "0.1"

[project.entry-points.explorekit]
my_strategies = "my_strategies"
"""

PLUGIN = '''\
from dataclasses import dataclass

import numpy as np

from explorekit.hookspecs import hookimpl


class FrontierSize:
    """IG(f) = the frontier's cell count."""

    name = "frontier_size"

    @dataclass
    class Config:
        alpha: float = 0.5

    def __init__(self, config):
        self.config = config

    @property
    def alpha(self):
        return self.config.alpha

    def information_gain(self, ctx):
        return np.array([f.size for f in ctx.frontiers], dtype=float)


class Unconfigured(FrontierSize):
    """Registered, but the package ships no config for it."""

    name = "unconfigured"


@hookimpl
def explorekit_register_strategies():
    return [FrontierSize, Unconfigured]
'''


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory) -> Path:
    """The python of a fresh environment over the project's, with ``my_strategies`` installed editable."""
    root = tmp_path_factory.mktemp("plugin")
    package = root / "pkg" / "my_strategies"
    (package / "conf" / "strategy").mkdir(parents=True)
    (root / "pkg" / "pyproject.toml").write_text(PYPROJECT)
    (package / "__init__.py").write_text(PLUGIN)
    (package / "conf" / "strategy" / "frontier_size.yaml").write_text("name: frontier_size\nalpha: 0.5\n")
    base = Path(sys.base_prefix) / "bin" / "python3"
    subprocess.run([str(base), "-m", "venv", "--without-pip", str(root / "venv")], check=True)
    python = root / "venv" / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                          check=True, capture_output=True, text=True).stdout.strip()
    Path(site, "explorekit_env.pth").write_text(f"import site; site.addsitedir({sysconfig.get_path('purelib')!r})\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps", "--no-build-isolation",
                    "-e", str(root / "pkg")], check=True, capture_output=True)
    return python


def _explorekit(python: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "EXPLOREKIT_TORCH_THREADS": "1"}
    return subprocess.run([str(python), "-m", "explorekit.cli", "run", *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=300)


def test_an_installed_plugin_runs_by_the_name_of_the_config_it_ships(plugin_env, tmp_path):
    out = tmp_path / "run"
    done = _explorekit(plugin_env, tmp_path, "strategy=frontier_size", "strategy.alpha=0.7", "tracking=none",
                       "runner.max_decisions=3", f"output_dir={out}")
    assert done.returncode == 0, done.stderr
    result = json.loads((out / "result.json").read_text())
    assert result["config"]["strategy"] == {"name": "frontier_size", "alpha": 0.7}
    assert result["decisions"] == 3 and result["status"] == "truncated"


def test_a_registered_component_without_a_config_says_how_to_ship_one(plugin_env, tmp_path):
    done = _explorekit(plugin_env, tmp_path, "strategy=unconfigured", "tracking=none")
    assert done.returncode == 2
    assert "the strategy 'unconfigured' is registered by plugin 'my_strategies' (package my-strategies)" in done.stderr
    assert "conf/strategy/unconfigured.yaml (beside its __init__.py)" in done.stderr
    assert "configs in strategy/: frontier_size, ig, ig_star, nf" in done.stderr


def test_a_key_the_config_lacks_exits_2_listing_the_known_keys(plugin_env, tmp_path):
    done = _explorekit(plugin_env, tmp_path, "strategy=frontier_size", "strategy.radius=2", "tracking=none")
    assert done.returncode == 2
    assert "strategy.radius: unknown key 'radius' in strategy (frontier_size); known keys: alpha, name" in done.stderr
    assert "Traceback" not in done.stderr


def test_a_config_folder_returned_by_the_hook_joins_the_search_path(tmp_path):
    from explorekit.hookspecs import hookimpl

    (tmp_path / "strategy").mkdir()
    (tmp_path / "strategy" / "nf_far.yaml").write_text("name: nf\nalpha: 0.0\nig_beams: 90\n")

    class Folders:
        @hookimpl
        def explorekit_config_dirs(self):
            return [tmp_path]

    assert tmp_path.resolve() in plugin_config_dirs(make_manager(extra_plugins=(Folders(),), autoload=False))

    class Missing:
        @hookimpl
        def explorekit_config_dirs(self):
            return [tmp_path / "nowhere"]

    with pytest.raises(PluginError, match="explorekit_config_dirs names .*nowhere', which is not a folder"):
        plugin_config_dirs(make_manager(extra_plugins=(Missing(),), autoload=False))


def test_cli_unknown_group_option_lists_the_configs(capsys):
    from explorekit.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["run", "strategy=nearest", "tracking=none"])
    assert stop.value.code == 2
    assert "strategy=nearest: no config strategy/nearest.yaml on the search path (configs in strategy/: ig, ig_star, nf" \
        in capsys.readouterr().err
