import numpy as np
import pytest

from explorekit.metrics import CoverageCurve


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
