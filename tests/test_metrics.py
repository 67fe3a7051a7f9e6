import numpy as np
import pytest

from explorekit.engine.grid import CellState
from explorekit.engine.maps import default_start, reachable_area
from explorekit.engine.metrics import CoverageCurve, CoverageTracker, coverage
from explorekit.engine.sensing import LidarConfig, scan_into


def curve(times, cov):
    return CoverageCurve(np.array(times, float), np.array(times, float) * 0.5, np.array(cov, float))


def test_a_x_is_the_first_time_coverage_reaches_x():
    c = curve([0, 10, 20, 30, 40], [0.1, 0.3, 0.5, 0.95, 1.0])
    assert c.a_x(30) == 10
    assert c.a_x(50) == 20
    assert c.a_x(70) == 30
    assert c.a_x(95) == 30
    assert c.a_x(99) == 40
    table = c.a_table()
    assert list(table) == ["A_30", "A_50", "A_70", "A_90", "A_95", "A_99"]


def test_a_x_is_none_when_never_reached_never_zero():
    c = curve([0, 5, 9], [0.0, 0.2, 0.4])
    assert c.a_x(50) is None
    assert c.a_table()["A_99"] is None
    assert c.a_x(0) == 0


def test_curve_rejects_time_going_backwards_and_ragged_arrays():
    with pytest.raises(ValueError, match="non-decreasing"):
        curve([0, 5, 4], [0, 0.1, 0.2])
    with pytest.raises(ValueError, match="equal lengths"):
        CoverageCurve(np.zeros(3), np.zeros(2), np.zeros(3))


def test_coverage_tracker_equals_a_full_recount_after_every_scan(main_map):
    start = default_start(main_map, 0.2)
    reachable = reachable_area(main_map, start, 0.2)
    tracker = CoverageTracker(reachable)
    known = np.full(main_map.grid.shape, CellState.UNKNOWN, dtype=np.int8)
    occupied = np.ascontiguousarray(main_map.grid.occupied)
    lidar = LidarConfig(noise_sigma_m=0.08, dropout=0.1)
    rng = np.random.default_rng(2)
    rows, cols = np.nonzero(reachable)
    previous = 0.0
    for k in np.random.default_rng(1).integers(len(rows), size=40):
        _, top, bottom, left, right = scan_into(known, occupied, (rows[k] + 0.5, cols[k] + 0.5), 0.0, lidar, 0.1, rng)
        got = tracker.update(known, (slice(top, bottom), slice(left, right)))
        assert got == coverage(known == CellState.FREE, reachable, int(reachable.sum()))
        previous = got
    assert tracker.covered_mask.sum() == tracker.covered
    assert 0.3 < previous < 1.0
