"""Criteria that score maps (protocols.ScoringCriterion) give the decision log its scores and the run its T̄,
and an ``always_on`` criterion runs unconfigured, with no criterion named by the core."""

from dataclasses import dataclass
from typing import ClassVar

import pytest

from explorekit.config import compose, resolve
from explorekit.hookspecs import hookimpl
from explorekit.plugins import build_registry, make_manager
from explorekit.protocols import ScoringCriterion, TerminationCriterion
from explorekit.results import read_decisions
from explorekit.runner import run_episode


class HalfCovered:
    """Scores a map by its coverage; explored from ``threshold`` of the reachable area on (recorded, never stops)."""

    name: ClassVar[str] = "half_covered"

    @dataclass
    class Config:
        mode: str = "record"
        threshold: float = 0.25

    def __init__(self, config):
        self.config = config
        self.last_score = None

    def check(self, state):
        self.last_score = state.coverage
        return state.coverage >= self.config.threshold


class DecisionCap:
    """Always on: stops every run after 12 decisions, without a score."""

    name: ClassVar[str] = "decision_cap"
    always_on: ClassVar[bool] = True

    @dataclass
    class Config:
        mode: str = "stop"

    def __init__(self, config):
        self.config = config

    def check(self, state):
        return state.decision >= 12


class Plugin:
    @hookimpl
    def explorekit_register_termination_criteria(self):
        return [HalfCovered, DecisionCap]


@pytest.fixture(scope="module")
def registry():
    return build_registry(make_manager(extra_plugins=(Plugin(),)))


def test_the_protocols_tell_scoring_criteria_apart():
    assert isinstance(HalfCovered(HalfCovered.Config()), ScoringCriterion)
    assert not isinstance(DecisionCap(DecisionCap.Config()), ScoringCriterion)
    assert isinstance(DecisionCap(DecisionCap.Config()), TerminationCriterion)


def test_always_on_criteria_join_every_run_after_the_configured_ones(registry):
    spec = resolve(compose(["tracking=none", "termination=[time_budget]"]), registry)
    assert [c.name for c in spec.criteria] == ["time_budget", "decision_cap", "frontiers_exhausted"]


def test_a_scoring_criterion_of_a_plugin_gives_the_scores_and_t_bar(tmp_path, registry):
    cfg = compose(["map=kth_50052754", "tracking=none", "runner.progress=false", "+termination.half.name=half_covered"])
    result = run_episode(cfg, tmp_path, registry=registry)
    assert result.status == "decision_cap" and result.decisions == 12
    decisions = read_decisions(tmp_path / "decisions.jsonl")
    assert all(set(d["termination_scores"]) == {"half_covered"} for d in decisions)
    # The score is the coverage of the map the decision was taken on, the one before the decision's travel.
    assert [d["termination_scores"]["half_covered"] for d in decisions[1:]] == [d["coverage"] for d in decisions[:-1]]
    first = next(i for i, d in enumerate(decisions) if d["termination_scores"]["half_covered"] >= 0.25)
    assert first > 0  # T̄ is the time of the check, where the previous decision's travel ended
    assert result.t_bar == result.triggers["half_covered"] == decisions[first - 1]["time_s"]
    assert result.t_bar < result.triggers["decision_cap"] == decisions[-1]["time_s"]


def test_without_a_scoring_criterion_there_is_no_t_bar(tmp_path, registry):
    result = run_episode(compose(["map=kth_50052754", "tracking=none", "runner.progress=false"]), tmp_path, registry=registry)
    assert result.t_bar is None and result.triggers["decision_cap"] is not None
    assert all(d["termination_scores"] == {} for d in read_decisions(tmp_path / "decisions.jsonl"))
