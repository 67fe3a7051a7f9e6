"""Issue 6: plugins that break their contract end the episode as `failed`, naming the plugin, with the
partial result and the traceback saved."""

import json
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from explorekit.config import compose
from explorekit.hookspecs import hookimpl
from explorekit.plugins import build_registry, make_manager
from explorekit.protocols import Goal
from explorekit.runner import run_episode
from explorekit.saliency import SaliencyMap
from explorekit.transform import ImageTransform


@dataclass
class Empty:
    pass


def strategy(name, choose):
    cls = type(name, (), {"name": name, "Config": Empty, "__init__": lambda self, config, beta=0.0: None,
                          "select_goal": lambda self, ctx: choose(ctx)})
    return cls


def raises(ctx):
    if ctx.decision == 3:
        raise RuntimeError("boom in my strategy")
    f = ctx.frontiers[0]
    return Goal(f.id, f.centroid_cell, 0.0, {})


def unknown_frontier(ctx):
    return Goal(999, (0, 0), 0.0, {})


def nan_utility(ctx):
    f = ctx.frontiers[0]
    return Goal(f.id, f.centroid_cell, math.nan, {"u": math.nan})


def wrong_type(ctx):
    return ctx.frontiers[0].centroid_cell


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
        return [strategy("raises", raises), strategy("unknown_frontier", unknown_frontier),
                strategy("nan_utility", nan_utility), strategy("wrong_type", wrong_type)]

    @hookimpl
    def explorekit_register_saliency_providers(self):
        return [BadProvider]


@pytest.fixture(scope="module")
def registry():
    return build_registry(make_manager(extra_plugins=(Plugin(),)))


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["strategy.name=raises", "~strategy.alpha", "~strategy.ig_beams"], "strategy 'raises' raised RuntimeError: boom in my strategy"),
        (["strategy.name=unknown_frontier", "~strategy.alpha", "~strategy.ig_beams"], "strategy 'unknown_frontier' chose unknown frontier id 999"),
        (["strategy.name=nan_utility", "~strategy.alpha", "~strategy.ig_beams"], "strategy 'nan_utility' returned a non-finite utility"),
        (["strategy.name=wrong_type", "~strategy.alpha", "~strategy.ig_beams"], "strategy 'wrong_type' returned tuple, expected Goal"),
        (["saliency.name=bad_provider", "+saliency.kind=nan"], "saliency provider 'bad_provider' returned NaN"),
        (["saliency.name=bad_provider", "+saliency.kind=shape"], "saliency provider 'bad_provider' returned a heatmap of shape (3, 3)"),
        (["saliency.name=bad_provider", "+saliency.kind=range"], "saliency provider 'bad_provider' returned heat outside [0, 1]"),
        (["saliency.name=bad_provider", "+saliency.kind=type"], "saliency provider 'bad_provider' returned str"),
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
