"""Issue 6: plugins that break their contract end the episode as `failed`, naming the plugin, with the
partial result and the traceback saved."""

import json
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from explorekit.config import compose
from explorekit.engine.transform import ImageTransform
from explorekit.hookspecs import hookimpl
from explorekit.nn.saliency import SaliencyMap
from explorekit.plugins import PluginError, build_registry, make_manager
from explorekit.runner import run_episode


@dataclass
class Empty:
    pass


def strategy(name, gain, alpha=0.5):
    """A strategy class whose IG is ``gain(ctx)``."""
    return type(name, (), {"name": name, "Config": Empty, "__init__": lambda self, config: None, "alpha": alpha,
                           "information_gain": lambda self, ctx: gain(ctx)})


def raises(ctx):
    if ctx.decision == 3:
        raise RuntimeError("boom in my strategy")
    return np.ones(len(ctx.frontiers))


def wrong_length(ctx):
    return np.ones(len(ctx.frontiers) + 1)


def nan_gain(ctx):
    return np.full(len(ctx.frontiers), math.nan)


def wrong_type(ctx):
    return "a lot"


class OldStyle:
    """The protocol before the core applied the utility: a strategy that picks the goal itself."""

    name: ClassVar[str] = "old_style"
    Config = Empty

    def __init__(self, config):
        pass

    def select_goal(self, ctx):
        return None


class NoConfigArgument:
    """A strategy whose constructor does not take the config the core passes."""

    name: ClassVar[str] = "no_config_argument"
    Config = Empty
    alpha = 0.5

    def __init__(self):
        pass

    def information_gain(self, ctx):
        return np.ones(len(ctx.frontiers))


class NoSeedArgument:
    """A saliency provider whose constructor does not take the ``seed`` keyword."""

    name: ClassVar[str] = "no_seed_argument"
    Config = Empty

    def __init__(self, config):
        pass


class BadProvider:
    name: ClassVar[str] = "bad_provider"

    @dataclass
    class Config:
        kind: str = "nan"

    def __init__(self, config, seed=0):
        self.kind = config.kind

    def compute(self, known):
        transform = ImageTransform.identity(known.shape)
        heat = np.zeros(known.shape, np.float32)
        if self.kind == "nan":
            heat[0, 0] = np.nan
        elif self.kind == "shape":
            heat = np.zeros((3, 3), np.float32)
        elif self.kind == "range":
            heat[:] = 7.0
        else:
            return "not a saliency map"
        return SaliencyMap(heat, np.zeros(heat.shape, np.int32), np.zeros(1), transform, 0.1)


class Plugin:
    @hookimpl
    def explorekit_register_strategies(self):
        return [strategy("raises", raises), strategy("wrong_length", wrong_length), strategy("nan_gain", nan_gain),
                strategy("wrong_type", wrong_type), strategy("bad_alpha", raises, alpha=-1.0), OldStyle,
                NoConfigArgument]

    @hookimpl
    def explorekit_register_saliency_providers(self):
        return [BadProvider, NoSeedArgument]


# The test strategies take no options: the built-in strategy section's keys are dropped.
TEST_STRATEGY = ["~strategy.alpha", "~strategy.ig_beams"]


@pytest.fixture(scope="module")
def registry():
    return build_registry(make_manager(extra_plugins=(Plugin(),)))


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ([*TEST_STRATEGY, "strategy.name=raises"], "strategy 'raises' raised RuntimeError: boom in my strategy"),
        ([*TEST_STRATEGY, "strategy.name=wrong_length"], "strategy 'wrong_length' returned information_gain of shape"),
        ([*TEST_STRATEGY, "strategy.name=nan_gain"], "strategy 'nan_gain' returned a non-finite information_gain"),
        ([*TEST_STRATEGY, "strategy.name=wrong_type"], "strategy 'wrong_type' returned information_gain of type str"),
        ([*TEST_STRATEGY, "strategy.name=bad_alpha"], "strategy 'bad_alpha' has alpha -1.0, expected a number in [0, 1]"),
        (["saliency.name=bad_provider", "+saliency.kind=nan"], "saliency provider 'bad_provider' returned NaN"),
        (["saliency.name=bad_provider", "+saliency.kind=shape"], "saliency provider 'bad_provider' returned a heatmap of shape (3, 3)"),
        (["saliency.name=bad_provider", "+saliency.kind=range"], "saliency provider 'bad_provider' returned heat outside [0, 1]"),
        (["saliency.name=bad_provider", "+saliency.kind=type"], "saliency provider 'bad_provider' returned str"),
        ([*TEST_STRATEGY, "strategy.name=no_config_argument"],
         "strategy 'no_config_argument' could not be constructed: TypeError: NoConfigArgument.__init__() takes 1 positional"),
        (["saliency.name=no_seed_argument"],
         "saliency provider 'no_seed_argument' could not be constructed: TypeError: NoSeedArgument.__init__() got an unexpected"),
    ],
)
def test_misbehaving_plugin_fails_the_episode_with_its_name(tmp_path, registry, overrides, message):
    cfg = compose(["map=kth_50052754", "tracking=none", *overrides])
    result = run_episode(cfg, tmp_path, registry=registry)
    assert result.status == "failed"
    assert message in result.reason
    saved = json.loads((tmp_path / "result.json").read_text())
    assert saved["status"] == "failed" and message in saved["error"] and "Traceback" in saved["error"]
    assert (tmp_path / "curve.csv").exists() and (tmp_path / "final_map.png").exists()
    assert len(result.curve.time_s) >= 1  # the partial curve up to the failure is kept


def test_a_strategy_the_core_cannot_score_is_refused_before_the_run(tmp_path, registry):
    cfg = compose(["map=kth_50052754", "tracking=none", "strategy.name=old_style", "~strategy.alpha", "~strategy.ig_beams"])
    with pytest.raises(PluginError, match=r"strategy 'old_style' has neither utility\(ctx\) nor information_gain\(ctx\) with alpha"):
        run_episode(cfg, tmp_path, registry=registry)
    assert not (tmp_path / "result.json").exists()
