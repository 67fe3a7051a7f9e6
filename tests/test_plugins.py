"""Registry behaviour, and a third-party plugin discovered through its entry point and run via the CLI."""

import json
import os
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

from explorekit.hookspecs import hookimpl
from explorekit.plugins import KIND_HOOKS, PluginError, build_registry, make_manager
from explorekit_strategies.information_gain import NearestFrontier

EXPLOREKIT = str(Path(sys.executable).with_name("explorekit"))


def test_every_builtin_kind_is_registered(registry):
    assert registry.names("strategy")[:3] == ["ig", "ig_star", "nf"]
    assert {"none"} <= set(registry.names("saliency"))
    assert {"frontiers_exhausted", "time_budget"} <= set(registry.names("termination"))
    assert registry.names("simulator") == ["grid2d"]
    assert {"bundled", "map_server"} <= set(registry.names("map_source"))


def test_unknown_name_lists_the_known_ones(registry):
    with pytest.raises(PluginError, match=r"unknown strategy 'frontier_magic'; known strategy names: ig, ig_star, nf"):
        registry.get("strategy", "frontier_magic")


def test_duplicate_name_names_both_plugins():
    class Clash:
        @hookimpl
        def explorekit_register_strategies(self):
            return [NearestFrontier]

    manager = make_manager(autoload=False)
    manager.register(Clash(), name="clashing_plugin")
    with pytest.raises(PluginError, match=r"duplicate strategy name 'nf'.*explorekit_strategies.*clashing_plugin"):
        build_registry(manager)


def test_a_component_without_name_or_config_is_refused():
    class Nameless:
        Config = dataclass(type("C", (), {}))

    class Bad:
        @hookimpl
        def explorekit_register_strategies(self):
            return [Nameless]

    manager = make_manager(autoload=False)
    manager.register(Bad(), name="bad_plugin")
    with pytest.raises(PluginError, match="bad_plugin.*without a string 'name'"):
        build_registry(manager)


def test_hookspecs_are_documented():
    from explorekit import hookspecs

    for name in [*KIND_HOOKS.values(), "explorekit_run_start", "explorekit_scan", "explorekit_decision",
                                         "explorekit_run_end"]:
        assert getattr(hookspecs, name).__doc__, name


def install_third_party(site: Path) -> None:
    """A plugin distribution outside explorekit: a module plus a dist-info with an entry point."""
    package = site / "ek_thirdparty"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text(textwrap.dedent('''
        from dataclasses import dataclass
        from typing import ClassVar

        from explorekit.hookspecs import hookimpl


        class FarthestFrontier:
            """Goes to the farthest reachable frontier: a deliberately poor strategy for the test."""

            name: ClassVar[str] = "farthest"

            @dataclass
            class Config:
                pass

            def __init__(self, config):
                self.config = config

            def utility(self, ctx):
                return [float(ctx.distances_m[f.centroid_cell]) for f in ctx.frontiers]


        @hookimpl
        def explorekit_register_strategies():
            return [FarthestFrontier]
    '''))
    dist = site / "ek_thirdparty-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: ek-thirdparty\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[explorekit]\nek_thirdparty = ek_thirdparty\n")
    conf = site / "ek_conf" / "strategy"
    conf.mkdir(parents=True)
    (conf / "farthest.yaml").write_text("name: farthest\n")


def test_third_party_strategy_is_discovered_and_runs_through_the_cli(tmp_path):
    site = tmp_path / "site"
    install_third_party(site)
    env = {**os.environ, "PYTHONPATH": f"{site}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    listing = subprocess.run([EXPLOREKIT, "plugins"], env=env, capture_output=True, text=True, check=True)
    assert any(line.split()[:4] == ["strategy", "farthest", "ek_thirdparty", "ek-thirdparty"] for line in listing.stdout.splitlines())
    out = tmp_path / "run"
    proc = subprocess.run(
        [EXPLOREKIT, "run", "strategy=farthest", "map=kth_50052752", "tracking=none", f"output_dir={out}",
         f"hydra.searchpath=[file://{site / 'ek_conf'}]", f"hydra.run.dir={tmp_path / 'hydra'}",
         "termination.time_budget.budget_s=600"],
        env=env, capture_output=True, text=True, cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads((out / "result.json").read_text())
    assert result["config"]["strategy"]["name"] == "farthest"
    assert result["decisions"] > 0 and result["final_coverage"] > 0.2

    disabled = subprocess.run([EXPLOREKIT, "plugins"], env={**env, "EXPLOREKIT_DISABLE_PLUGIN_AUTOLOAD": "1"},
                              capture_output=True, text=True, check=True)
    assert "farthest" not in disabled.stdout
