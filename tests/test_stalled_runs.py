"""Issue 6: runs that cannot finish end `truncated` with a reason, never in an endless loop."""

from dataclasses import dataclass, replace

import numpy as np
import pytest

from explorekit.config import compose
from explorekit.hookspecs import hookimpl
from explorekit.plugins import build_registry, make_manager
from explorekit.protocols import StepResult
from explorekit_grid2d.simulator import Grid2DSimulator


class StuckSimulator(Grid2DSimulator):
    """Wheels that never turn: every step leaves the robot where it is."""

    name = "stuck"

    def step(self, goal):
        return StepResult(self.observation, False, False, {"reached": False, "blocked": True, "goal_seen": False})


class BlindShuttle(Grid2DSimulator):
    """Drives to the goal without scanning and reports it blocked: nothing new is ever seen."""

    name = "blind_shuttle"

    def step(self, goal):
        start = self._pose
        x, y = self._known.cell_to_world(*goal.path[-1])
        length = ((x - start.x) ** 2 + (y - start.y) ** 2) ** 0.5
        self._distance += length
        self._time += length / self.config.speed_mps
        self._pose = replace(start, x=x, y=y)
        return StepResult(self.observation, False, False, {"reached": False, "blocked": True, "goal_seen": False})


class TwoGoals:
    """Alternates between the first two frontiers it ever saw, by position."""

    name = "two_goals"

    @dataclass
    class Config:
        pass

    def __init__(self, config):
        self.cells = None

    def utility(self, ctx):
        if self.cells is None:
            self.cells = [f.centroid_cell for f in ctx.frontiers[:2]]
        target = self.cells[ctx.decision % 2]
        return np.array([1.0 if f.centroid_cell == target else 0.0 for f in ctx.frontiers])


class Plugin:
    @hookimpl
    def explorekit_register_simulators(self):
        return [StuckSimulator, BlindShuttle]

    @hookimpl
    def explorekit_register_strategies(self):
        return [TwoGoals]


@pytest.fixture(scope="module")
def registry():
    return build_registry(make_manager(extra_plugins=(Plugin(),)))


def run(tmp_path, registry, *overrides):
    from explorekit.runner import run_episode

    cfg = compose(["map=kth_50052754", "tracking=none", "runner.no_progress_decisions=6", "frontiers.blacklist_after=1000",
                   *overrides])
    return run_episode(cfg, tmp_path, registry=registry)


def test_a_robot_that_makes_no_progress_is_truncated(tmp_path, registry):
    result = run(tmp_path, registry, "simulator.name=stuck")
    assert result.status == "truncated" and result.reason.startswith("no progress: the robot moved 0.00 m")
    assert result.decisions == 7  # the first decision, then 6 without a new cell


def test_oscillation_between_two_goals_is_truncated(tmp_path, registry):
    result = run(tmp_path, registry, "simulator.name=blind_shuttle", "strategy.name=two_goals", "~strategy.alpha",
                 "~strategy.ig_beams")
    assert result.status == "truncated" and result.reason.startswith("oscillation between 2 goals")


def test_unreachable_goals_are_blacklisted_and_the_run_still_ends(tmp_path, registry):
    result = run(tmp_path, registry, "simulator.name=blind_shuttle", "frontiers.blacklist_after=2",
                 "runner.no_progress_decisions=1000")
    assert result.status == "frontiers_exhausted"
    assert result.blacklisted > 0


def test_the_time_budget_bounds_every_run(tmp_path, registry):
    result = run(tmp_path, registry, "simulator.name=blind_shuttle", "strategy.name=two_goals", "~strategy.alpha",
                 "~strategy.ig_beams", "runner.no_progress_decisions=100000", "termination.time_budget.budget_s=300")
    assert result.status == "time_budget" and result.sim_time_s >= 300


def test_a_simulator_whose_clock_stands_still_is_bounded_by_the_decision_limit(tmp_path, registry):
    result = run(tmp_path, registry, "simulator.name=stuck", "runner.no_progress_decisions=100000", "runner.max_decisions=50")
    assert result.status == "truncated" and "decision limit" in result.reason and result.decisions == 50
