"""The core's utility u = α·IG − (1−α)·dist + β·S, applied to every strategy, with a test saliency provider."""

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from conftest import grid_from_rows
from explorekit.engine.frontiers import detect_frontiers
from explorekit.engine.grid import Pose2D
from explorekit.engine.planning import distance_field
from explorekit.engine.sensing import LidarConfig
from explorekit.engine.transform import ImageTransform
from explorekit.hookspecs import hookimpl
from explorekit.nn.saliency import make_saliency_map
from explorekit.protocols import DecisionContext
from explorekit.utility import choose, min_max, utilities
from explorekit.validation import ContractViolation
from explorekit_strategies.information_gain import GainConfig, InformationGain, NearestConfig, NearestFrontier


def test_min_max_normalises_and_maps_constants_to_zero():
    assert np.allclose(min_max(np.array([2.0, 4.0, 3.0])), [0.0, 1.0, 0.5])
    assert np.array_equal(min_max(np.array([5.0, 5.0])), [0.0, 0.0])
    terms = utilities(0.5, 2.0, np.array([10.0, 30.0]), np.array([1.0, 3.0]), np.array([0.1, 0.0]))
    assert np.allclose(terms["alpha_ig"], [0.0, 0.5])
    assert np.allclose(terms["dist"], [0.0, 0.5])
    assert np.allclose(terms["beta_s"], [0.2, 0.0])
    assert np.allclose(terms["u"], [0.2, 0.0])


class RightHalfSaliency:
    """A test provider: the right half of the map is one saliency area of value 0.2."""

    name: ClassVar[str] = "right_half"

    @dataclass
    class Config:
        value: float = 0.2

    def __init__(self, config, *, seed=0):
        self.config = config

    def compute(self, known):
        heat = np.zeros(known.shape, dtype=np.float32)
        heat[:, known.shape[1] // 2 :] = self.config.value
        return make_saliency_map(heat, ImageTransform.identity(known.shape), theta=0.1)


class TestProviderPlugin:
    @hookimpl
    def explorekit_register_saliency_providers(self):
        return [RightHalfSaliency]


def context() -> DecisionContext:
    # Robot in the middle-left; a near frontier on the left, a farther one on the right.
    known = grid_from_rows([
        "?.........................?",
        "?.........................?",
        "?.........................?",
        "?.........................?",
    ])
    frontiers = detect_frontiers(known)
    robot = (1, 8)
    dist = distance_field(known.free, robot, 0.1)
    saliency = RightHalfSaliency(RightHalfSaliency.Config()).compute(known)
    return DecisionContext(known, known, Pose2D(0, 0), robot, frontiers, dist, saliency, LidarConfig(),
                           0.0, 0, np.random.default_rng(0))


def chosen_column(beta: float) -> int:
    return choose(NearestFrontier(NearestConfig()), context(), beta).cell[1]


def test_nf_takes_the_nearest_frontier_without_saliency():
    assert chosen_column(0.0) == 1


def test_positive_beta_prefers_salient_frontiers_negative_beta_avoids_them():
    assert chosen_column(10.0) == 25  # the salient right frontier outweighs its distance
    assert chosen_column(-10.0) == 1
    goal = choose(NearestFrontier(NearestConfig()), context(), 10.0)
    assert goal.terms["s"] == pytest.approx(0.2)
    assert goal.terms["beta_s"] == pytest.approx(2.0)
    assert goal.terms["dist"] == pytest.approx(1.0)
    assert goal.utility == pytest.approx(2.0 - 1.0)


def test_small_beta_does_not_overturn_distance():
    assert chosen_column(1.0) == 1  # 0.2 of saliency < 1.0 of normalised distance


def test_ig_prefers_the_frontier_that_sees_more_unknown():
    known = grid_from_rows([
        "????????????????????",
        "????????????????????",
        "?.................##",
        "????????????????????",
        "????????????????????",
    ])
    frontiers = detect_frontiers(known)
    assert len(frontiers) == 1
    strategy = InformationGain(GainConfig(alpha=0.5))
    ctx = DecisionContext(known, known, Pose2D(0, 0), (2, 9), frontiers, distance_field(known.free, (2, 9), 0.1),
                          None, LidarConfig(), 0.0, 0, np.random.default_rng(0))
    gains = strategy.information_gain(ctx)
    assert gains[0] > 0


class FarthestFirst:
    """A strategy with a utility of its own: the path distance itself, so the farthest frontier wins."""

    name: ClassVar[str] = "farthest_first"

    @dataclass
    class Config:
        pass

    def __init__(self, config):
        self.config = config

    def utility(self, ctx):
        return np.array([ctx.distances_m[f.centroid_cell] for f in ctx.frontiers])


class Constant:
    """IG that does not depend on the frontier, with a configurable α (and a bad one on request)."""

    name: ClassVar[str] = "constant"

    def __init__(self, alpha, ig=None):
        self.alpha, self.ig = alpha, ig

    def information_gain(self, ctx):
        return np.ones(len(ctx.frontiers)) if self.ig is None else self.ig


def test_a_strategy_with_its_own_utility_still_gets_beta_s():
    ctx = context()
    far = choose(FarthestFirst(FarthestFirst.Config()), ctx, 0.0)
    assert far.cell[1] == 25 and set(far.terms) == {"utility", "beta_s", "dist_m", "s"}
    assert far.utility == pytest.approx(far.terms["dist_m"]) and far.terms["dist_m"] == pytest.approx(1.7)
    # beta * S = -2 on the salient right frontier outweighs its 1.0 m lead in distance.
    avoid = choose(FarthestFirst(FarthestFirst.Config()), ctx, -10.0)
    assert avoid.cell[1] == 1 and avoid.terms["beta_s"] == 0.0
    assert avoid.utility == pytest.approx(avoid.terms["utility"])


def test_ties_go_to_the_nearer_frontier():
    goal = choose(Constant(alpha=1.0), context(), 0.0)
    assert goal.cell[1] == 1 and goal.terms["alpha_ig"] == 0.0 and goal.terms["ig"] == 1.0


@pytest.mark.parametrize(("strategy", "rule", "message"), [
    (Constant(alpha=1.5), "strategy.alpha", "has alpha 1.5, expected a number in [0, 1]"),
    (Constant(alpha="high"), "strategy.alpha", "has alpha 'high' of type str"),
    (Constant(alpha=0.5, ig=np.ones(5)), "strategy.per_frontier", "returned information_gain of shape (5,) for 2 frontiers"),
    (Constant(alpha=0.5, ig=np.array([1.0, np.nan])), "strategy.finite", "returned a non-finite information_gain: [nan]"),
    (Constant(alpha=0.5, ig="lots"), "strategy.per_frontier", "returned information_gain of type str"),
])
def test_unusable_strategy_output_is_refused_with_the_rule_and_the_reason(strategy, rule, message):
    with pytest.raises(ContractViolation) as caught:
        choose(strategy, context(), 0.0)
    assert caught.value.rule == rule and message in str(caught.value)


def test_beta_runs_through_a_whole_episode_with_a_registered_test_provider(tmp_path):
    from explorekit.config import compose
    from explorekit.plugins import build_registry, make_manager
    from explorekit.results import read_decisions
    from explorekit.runner import run_episode

    registry = build_registry(make_manager(extra_plugins=(TestProviderPlugin(),)))
    cfg = compose(["map=kth_50052751", "tracking=none", "beta=-2", "+saliency.value=0.2", "saliency.name=right_half"])
    result = run_episode(cfg, tmp_path, registry=registry)
    assert result.status == "frontiers_exhausted"
    decisions = read_decisions(tmp_path / "decisions.jsonl")
    salient = [d for d in decisions if d["terms"]["s"] > 0]
    assert salient and all(d["terms"]["beta_s"] == pytest.approx(-2 * d["terms"]["s"]) for d in salient)
    assert sorted({round(v, 6) for v in result.saliency_values}) == [0.0, 0.2]
