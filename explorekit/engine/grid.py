"""Occupancy grids, poses and the world ⇄ cell transforms every module shares.

Cell values follow ROS ``nav_msgs/OccupancyGrid``: −1 unknown, 0 free, 100 occupied.
Arrays are indexed ``[row, col]`` with row 0 at the *top* of the image, as in a
map_server PNG; the world frame has y pointing up, so the transforms flip rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np


class CellState(IntEnum):
    """The three states of an occupancy cell, with ROS values."""

    UNKNOWN = -1
    FREE = 0
    OCCUPIED = 100


# numpy compares an array with an IntEnum member through int64, a converted copy of the whole array;
# these int8 scalars compare in place, about 5× faster on a map.
UNKNOWN, FREE, OCCUPIED = np.int8(CellState.UNKNOWN), np.int8(CellState.FREE), np.int8(CellState.OCCUPIED)


@dataclass(frozen=True)
class Pose2D:
    """A planar pose in the world frame: metres and radians."""

    x: float
    y: float
    theta: float = 0.0


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """An int8 occupancy grid with its resolution and the world pose of its lower-left corner."""

    data: np.ndarray
    resolution_m: float
    origin: Pose2D = Pose2D(0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.data.ndim != 2 or self.data.dtype != np.int8:
            raise ValueError(f"OccupancyGrid.data must be a 2-D int8 array, got {self.data.dtype} {self.data.shape}")
        if not (self.resolution_m > 0 and math.isfinite(self.resolution_m)):
            raise ValueError(f"OccupancyGrid.resolution_m must be finite and > 0, got {self.resolution_m}")

    @property
    def shape(self) -> tuple[int, int]:
        return self.data.shape  # type: ignore[return-value]

    @property
    def free(self) -> np.ndarray:
        return self.data == FREE

    @property
    def occupied(self) -> np.ndarray:
        return self.data == OCCUPIED

    @property
    def unknown(self) -> np.ndarray:
        return self.data == UNKNOWN

    def world_to_continuous(self, x: float, y: float) -> tuple[float, float]:
        """World metres → continuous (row, col); cell (r, c) spans [r, r+1) × [c, c+1)."""
        col = (x - self.origin.x) / self.resolution_m
        row = self.data.shape[0] - (y - self.origin.y) / self.resolution_m
        return row, col

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """World metres → the integer (row, col) of the cell that contains the point."""
        row, col = self.world_to_continuous(x, y)
        return int(math.floor(row)), int(math.floor(col))

    def cell_to_world(self, row: Any, col: Any) -> tuple[Any, Any]:
        """The world coordinates of a cell's centre (or of any continuous (row, col) + 0.5).

        ``row`` and ``col`` may be numbers or numpy arrays of equal shape (a whole path at once).
        """
        x = self.origin.x + (col + 0.5) * self.resolution_m
        y = self.origin.y + (self.data.shape[0] - row - 0.5) * self.resolution_m
        return x, y

    def in_bounds(self, row: int, col: int) -> bool:
        return 0 <= row < self.data.shape[0] and 0 <= col < self.data.shape[1]

    def with_data(self, data: np.ndarray) -> OccupancyGrid:
        """A grid with the same geometry and other cell values."""
        return OccupancyGrid(data, self.resolution_m, self.origin)


def unknown_like(grid: OccupancyGrid) -> OccupancyGrid:
    """An all-unknown grid with the geometry of ``grid``: the robot's map before the first scan."""
    return grid.with_data(np.full(grid.shape, CellState.UNKNOWN, dtype=np.int8))
