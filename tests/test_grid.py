import math

import numpy as np
import pytest

from explorekit.engine.grid import OccupancyGrid, Pose2D


def test_world_cell_round_trip_respects_origin_and_row_flip():
    grid = OccupancyGrid(np.zeros((40, 60), dtype=np.int8), 0.1, Pose2D(-2.0, 3.0, 0.0))
    assert grid.world_to_cell(-2.0 + 0.05, 3.0 + 0.05) == (39, 0)  # lower-left corner is the last row
    assert grid.world_to_cell(-2.0 + 5.95, 3.0 + 3.95) == (0, 59)
    for row, col in [(0, 0), (39, 59), (12, 33)]:
        x, y = grid.cell_to_world(row, col)
        assert grid.world_to_cell(x, y) == (row, col)


def test_grid_rejects_bad_arrays_and_resolutions():
    with pytest.raises(ValueError, match="int8"):
        OccupancyGrid(np.zeros((3, 3), dtype=np.int32), 0.1)
    with pytest.raises(ValueError, match="resolution_m"):
        OccupancyGrid(np.zeros((3, 3), dtype=np.int8), 0.0)
    with pytest.raises(ValueError, match="resolution_m"):
        OccupancyGrid(np.zeros((3, 3), dtype=np.int8), math.nan)
