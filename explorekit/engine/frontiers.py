"""Frontier detection: free cells 8-adjacent to unknown cells, grouped into chains (pure functions)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

from explorekit.engine.cell_queries import which_bordering
from explorekit.engine.grid import CellState, OccupancyGrid

_RING = np.ones((3, 3), dtype=np.uint8)
_SNAP_WINDOWS_ARRAY = np.array([2, 5, 10, 20, 40, 80], dtype=np.int64)
_NO_FIELD = np.zeros((1, 1))


@dataclass(frozen=True, eq=False)
class Frontier:
    """A chain of frontier cells; ``centroid_cell`` is where the robot is sent (row, col)."""

    id: int
    cells: np.ndarray
    centroid_cell: tuple[int, int]
    size: int


def frontier_mask(known: OccupancyGrid) -> np.ndarray:
    """Free cells with at least one unknown cell among their 8 neighbours."""
    unknown_near = cv2.dilate(known.unknown.astype(np.uint8), _RING, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return known.free & (unknown_near > 0)


def detect_frontiers(known: OccupancyGrid, min_size_cells: int = 1) -> list[Frontier]:
    """8-connected frontier chains of at least ``min_size_cells`` cells, in row-major order of their first cell.

    This is the full recomputation; the runner keeps the same chains current with ``map_index.MapIndex``.

    The centroid is the chain cell nearest to the chain's mean; ``snap_to_reachable`` then moves it to
    a cell the robot can reach.
    """
    mask = frontier_mask(known).astype(np.uint8)
    count, labels = cv2.connectedComponents(mask, connectivity=8, ltype=cv2.CV_32S)
    if count <= 1:
        return []
    rows, cols = np.nonzero(labels)
    ids = labels[rows, cols]
    order = np.argsort(ids, kind="stable")
    rows, cols, ids = rows[order], cols[order], ids[order]
    bounds = np.searchsorted(ids, np.arange(1, count + 1))
    first_cells = rows[bounds[:-1]].astype(np.int64) * mask.shape[1] + cols[bounds[:-1]]
    frontiers: list[Frontier] = []
    for k in np.argsort(first_cells, kind="stable"):
        lo, hi = bounds[k], bounds[k + 1]
        if hi - lo < min_size_cells:
            continue
        cells = np.stack([rows[lo:hi], cols[lo:hi]], axis=1).astype(np.int32)
        mean = cells.mean(axis=0)
        nearest = cells[int(np.argmin(((cells - mean) ** 2).sum(axis=1)))]
        frontiers.append(Frontier(len(frontiers), cells, (int(nearest[0]), int(nearest[1])), int(hi - lo)))
    return frontiers


def snap_to_reachable(
    frontier: Frontier, reachable: np.ndarray, distances: np.ndarray | None = None
) -> tuple[int, int] | None:
    """The reachable cell nearest (Euclidean) to the frontier's centroid cell, searched in growing windows;
    None if none.

    A cell is reachable where ``reachable`` holds and, when a distance field is given, its distance is
    finite. The runner passes the decision's field this way rather than building
    ``reachable & isfinite(distances)`` over the whole grid, which cost more than all the searches.
    It snaps the centroid cell, which lies on the chain, not the chain's mean: the mean of an arc at the
    edge of the sensor's range lies deep inside the known area, often under the robot, and a goal there
    would look at nothing new. Ties go to the first cell in raster order.
    """
    field = _NO_FIELD if distances is None else distances
    r, c = _snap(reachable, field, distances is not None, frontier.centroid_cell[0], frontier.centroid_cell[1], _SNAP_WINDOWS_ARRAY)
    return None if r < 0 else (int(r), int(c))


@numba.njit(cache=True, nogil=True)
def _snap(reachable, field, use_field, r0, c0, windows):  # pragma: no cover - compiled
    height, width = reachable.shape
    for half in windows:
        best, best_r, best_c = -1, -1, -1
        for r in range(max(0, r0 - half), min(height, r0 + half + 1)):
            for c in range(max(0, c0 - half), min(width, c0 + half + 1)):
                if reachable[r, c] and (not use_field or field[r, c] < np.inf):
                    d2 = (r - r0) * (r - r0) + (c - c0) * (c - c0)
                    if best < 0 or d2 < best:
                        best, best_r, best_c = d2, r, c
        if best >= 0 and best <= half * half:
            return best_r, best_c
    return -1, -1


def unseen_part(known: OccupancyGrid, cells: np.ndarray, goal_cell: tuple[int, int], radius_cells: float) -> np.ndarray:
    """The cells of chain ``cells`` near ``goal_cell`` that still border unknown space, as an (n, 2) array.

    "Near" is every chain cell within ``radius_cells`` of the chain cell closest to the goal. Called
    once the robot stands at the goal: cells it returns cannot be seen from there (they border the
    inside of a wall, or a slot too narrow to enter), so the target is worth banning. A long arc whose
    far ends are still out of range returns nothing: the part the robot was sent to has been seen,
    and the rest gets targets of its own.
    """
    if len(cells) == 0:
        return cells.reshape(0, 2)
    d = np.hypot(cells[:, 0] - goal_cell[0], cells[:, 1] - goal_cell[1])
    near = cells[d <= d.min() + radius_cells]
    return near[which_bordering(known.data, near, CellState.UNKNOWN)]
