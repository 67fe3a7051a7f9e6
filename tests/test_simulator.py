"""The grid2d simulator's motion: it never drives the robot where the robot does not fit."""

import numpy as np

from conftest import grid_from_rows
from explorekit.engine.grid import CellState, Pose2D
from explorekit.engine.maps import GroundTruthMap, traversable_mask
from explorekit.protocols import Goal
from explorekit_grid2d.simulator import Grid2DConfig, Grid2DSimulator


def _slot_building() -> GroundTruthMap:
    """An open room with a slot two cells wide (the inside of a thick wall) leading off it."""
    rows = ["#" * 40] + ["#" + "." * 38 + "#" for _ in range(28)] + ["#" * 40]
    grid = grid_from_rows(rows)
    grid.data[10, 20:] = CellState.OCCUPIED
    grid.data[13, 20:] = CellState.OCCUPIED
    return GroundTruthMap("slot", grid)


def _drive_along_row(gt: GroundTruthMap, row: int, first: int, last: int):
    """Start the robot at (row, first) and step along the row to (row, last)."""
    sim = Grid2DSimulator(Grid2DConfig(), gt)
    x, y = gt.grid.cell_to_world(row, first)
    sim.reset(seed=0, start=Pose2D(x, y, 0.0))
    path = np.array([(row, c) for c in range(first, last + 1)])
    return sim, sim.step(Goal(0, (row, last), 0.0, {}, path=path))


def test_the_robot_stops_at_the_mouth_of_a_slot_too_narrow_for_it():
    gt = _slot_building()
    sim, step = _drive_along_row(gt, 11, 8, 35)
    assert step.info["blocked"] and not step.info["reached"]
    row, col = gt.grid.world_to_cell(step.observation.pose.x, step.observation.pose.y)
    assert traversable_mask(gt.grid, sim.robot_radius_m)[row, col]
    assert col < 20


def test_a_path_through_open_space_is_driven_to_its_end():
    _, step = _drive_along_row(_slot_building(), 20, 5, 29)
    assert step.info["reached"] and not step.info["blocked"]
