"""Whole episodes on the bundled KTH map kth_50052750: the engine's acceptance checks."""

import numpy as np
import pytest

from explorekit.config import compose
from explorekit.results import read_curve
from explorekit.runner import run_episode


def episode(tmp_path, *overrides):
    cfg = compose(["map=kth_50052750", "tracking=none", *overrides])
    return run_episode(cfg, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["nf", "ig", "ig_star"])
def test_strategy_covers_the_building_and_ends_when_frontiers_are_exhausted(tmp_path, strategy):
    result = episode(tmp_path, f"strategy={strategy}", "seed=0")
    assert result.status == "frontiers_exhausted", result.reason
    assert result.final_coverage >= 0.99
    times = [result.a_x[f"A_{x}"] for x in (30, 50, 70, 90, 95, 99)]
    assert all(t is not None and np.isfinite(t) for t in times)
    assert times == sorted(times) and len(set(times)) == len(times)
    assert result.unreachable_skipped >= 0 and result.decisions > 20


@pytest.mark.slow
def test_same_seed_gives_an_identical_curve_another_seed_a_different_one(tmp_path):
    a = episode(tmp_path / "a", "map=kth_50052754", "seed=5")
    b = episode(tmp_path / "b", "map=kth_50052754", "seed=5")
    c = episode(tmp_path / "c", "map=kth_50052754", "seed=6")
    assert (tmp_path / "a" / "curve.csv").read_bytes() == (tmp_path / "b" / "curve.csv").read_bytes()
    assert (tmp_path / "a" / "decisions.jsonl").read_bytes() == (tmp_path / "b" / "decisions.jsonl").read_bytes()
    assert (tmp_path / "a" / "curve.csv").read_bytes() != (tmp_path / "c" / "curve.csv").read_bytes()
    assert a.a_x == b.a_x
    curve = read_curve(tmp_path / "a" / "curve.csv")
    assert np.all(np.diff(curve.time_s) >= 0) and np.all(np.diff(curve.coverage) >= -1e-9)
    assert c.status == "frontiers_exhausted"


def test_time_budget_stops_a_run_and_cnn_free_runs_have_no_t_bar(tmp_path):
    result = episode(tmp_path, "map=kth_50052751", "termination.time_budget.budget_s=120")
    assert result.status == "time_budget"
    assert 120 <= result.sim_time_s < 400
    assert result.t_bar is None
    assert result.triggers["time_budget"] >= 120


def test_time_budget_in_record_mode_only_records(tmp_path):
    result = episode(tmp_path, "map=kth_50052751", "termination.time_budget.budget_s=120",
                     "termination.time_budget.mode=record")
    assert result.status == "frontiers_exhausted"
    assert result.triggers["time_budget"] >= 120 and result.sim_time_s > result.triggers["time_budget"]


@pytest.mark.slow
def test_a_large_plan_that_starts_in_an_open_hall_is_explored_to_the_end(tmp_path):
    # The first scan in the hall leaves one ring-shaped frontier at the edge of the sensor's range,
    # and the building has slots inside thick walls that the robot can see into but not enter.
    result = episode(tmp_path, "map=kth_50010535_PLAN2", "seed=0")
    assert result.status == "frontiers_exhausted", result.reason
    assert result.final_coverage >= 0.99
    assert result.decisions > 100
