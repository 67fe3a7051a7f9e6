"""explorekit.testing: every built-in component keeps its contract on a real map, a broken component is
caught with the rule it breaks named, and the README's example strategy passes its check."""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from conftest import REPO
from explorekit import testing
from explorekit.engine.transform import ImageTransform
from explorekit.nn.saliency import SaliencyMap
from explorekit.plugins import BUILTIN_PLUGINS, default_registry
from explorekit.testing import RULES, ConformanceError
from explorekit_grid2d.simulator import Grid2DSimulator
from explorekit_maps.sources import BundledMap, MapServerFolder, bundled_maps
from explorekit_strategies.information_gain import InformationGain, NearestConfig, NearestFrontier
from policies import save_nearest

CHECKS = {
    "strategy": testing.check_strategy,
    "saliency": testing.check_saliency_provider,
    "termination": testing.check_termination_criterion,
    "simulator": testing.check_simulator,
    "map_source": testing.check_map_source,
}
# The network-backed components cost seconds per decision on a CPU: fewer decisions for them.
SHORT = {"gradcam", "gradcam_pp", "random", "cnn"}
BUILTINS = [info for info in default_registry().all() if info.plugin in BUILTIN_PLUGINS]


def config_for(name: str, cls: type, tmp_path: Path):
    """The config a built-in is checked with: its defaults, a folder for map_server, a saved policy for policy."""
    if name == "map_server":
        return MapServerFolder.Config(path=str(bundled_maps()["kth_50052754"]))
    if name == "policy":
        return cls.Config(path=str(save_nearest(tmp_path / "nearest.pt")))
    return None


def test_every_builtin_kind_has_a_check_and_every_rule_is_described():
    assert {info.kind for info in BUILTINS} == set(CHECKS)
    assert all(rule.split(".")[0] in {"component", "strategy", "saliency", "termination", "map", "simulator"} for rule in RULES)


@pytest.mark.parametrize("info", BUILTINS, ids=[f"{i.kind}-{i.name}" for i in BUILTINS])
def test_builtin_component_keeps_its_contract(info, tmp_path):
    options = {"decisions": 3} if info.name in SHORT else {}
    CHECKS[info.kind](info.cls, config_for(info.name, info.cls, tmp_path), **options)


def caught(check, cls, config=None, **options) -> ConformanceError:
    with pytest.raises(ConformanceError) as error:
        check(cls, config, **options)
    return error.value


class Nameless(NearestFrontier):
    name = ""


class AlphaTwo(NearestFrontier):
    name = "alpha_two"

    @property
    def alpha(self):
        return 2.0


class WritesTheMap(InformationGain):
    name = "writes_the_map"

    def information_gain(self, ctx):
        ctx.known.data[0, 0] = 100
        return super().information_gain(ctx)


class CoinFlip(InformationGain):
    """Draws from numpy's global generator instead of ``ctx.rng``."""

    name = "coin_flip"

    def information_gain(self, ctx):
        return np.random.random(len(ctx.frontiers))


class OneShort(InformationGain):
    name = "one_short"

    def utility(self, ctx):
        return np.zeros(len(ctx.frontiers) - 1)


class Hot:
    """Heat of 7 everywhere: outside [0, 1]."""

    name: ClassVar[str] = "hot"

    @dataclass
    class Config:
        pass

    def __init__(self, config, *, seed=0):
        pass

    def compute(self, known):
        heat = np.full(known.shape, 7.0, np.float32)
        return SaliencyMap(heat, np.zeros(known.shape, np.int32), np.zeros(1), ImageTransform.identity(known.shape), 0.1)


class SaysMaybe:
    """Answers with a string instead of a bool."""

    name: ClassVar[str] = "says_maybe"

    @dataclass
    class Config:
        mode: str = "record"

    def __init__(self, config):
        pass

    def check(self, state):
        return "maybe"


class Fickle:
    """A scoring criterion whose score drifts between instances."""

    name: ClassVar[str] = "fickle"
    built = 0

    @dataclass
    class Config:
        mode: str = "record"

    def __init__(self, config):
        Fickle.built += 1
        self.offset = Fickle.built
        self.last_score = None

    def check(self, state):
        self.last_score = state.coverage + self.offset
        return False


class PaintsOutside(Grid2DSimulator):
    """Marks a corner cell free at every step, outside any scan."""

    name = "paints_outside"

    def step(self, goal):
        self._known.data[0, 0] = 0
        return super().step(goal)


class SaysYes(Grid2DSimulator):
    """Reports ``reached`` as a string."""

    name = "says_yes"

    def step(self, goal):
        result = super().step(goal)
        return replace(result, info={**result.info, "reached": "yes"})


class HalfMap(BundledMap):
    """Cell values of 50 (neither free nor occupied) on a real map."""

    name = "half_map"

    def load(self):
        gt = super().load()
        data = gt.grid.data.copy()
        data[data == 100] = 50
        return replace(gt, grid=gt.grid.with_data(data))


@pytest.mark.parametrize(("check", "cls", "config", "rule"), [
    (testing.check_strategy, Nameless, NearestConfig(), "component.name"),
    (testing.check_strategy, AlphaTwo, NearestConfig(), "strategy.alpha"),
    (testing.check_strategy, WritesTheMap, None, "strategy.read_only"),
    (testing.check_strategy, CoinFlip, None, "strategy.deterministic"),
    (testing.check_strategy, OneShort, None, "strategy.per_frontier"),
    (testing.check_saliency_provider, Hot, None, "saliency.range"),
    (testing.check_termination_criterion, SaysMaybe, None, "termination.bool"),
    (testing.check_termination_criterion, Fickle, None, "termination.deterministic"),
    (testing.check_simulator, PaintsOutside, None, "simulator.scan_window"),
    (testing.check_simulator, SaysYes, None, "simulator.step"),
    (testing.check_map_source, HalfMap, None, "map.cells"),
], ids=lambda v: v if isinstance(v, str) else getattr(v, "__name__", None))
def test_a_broken_component_is_caught_with_the_rule_named(check, cls, config, rule):
    error = caught(check, cls, config)
    assert error.rule == rule
    assert f"breaks rule {rule!r}" in str(error) and RULES[rule] in str(error) and cls.__qualname__ in str(error)


def test_a_config_of_another_class_is_refused():
    error = caught(testing.check_strategy, InformationGain, BundledMap.Config())
    assert error.rule == "component.config" and "config is a Config, not a GainConfig" in str(error)


def test_the_readme_example_strategy_passes_its_check():
    readme = (REPO / "README.md").read_text()
    code = re.search(r"```python\n(# my_strategies/__init__\.py\n.*?)```", readme, re.S).group(1)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 - the README's own example
    testing.check_strategy(namespace["FrontierSize"])
    assert namespace["explorekit_register_strategies"]() == [namespace["FrontierSize"]]
