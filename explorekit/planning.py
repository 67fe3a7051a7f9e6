"""Path distances over known free space and path extraction.

The passable cells come from ``maps.traversable_mask`` (free, clear of walls by the robot
radius). One Dijkstra search per decision gives the distance from the robot to every reachable cell
(8-connected, diagonal steps cost √2 cells and may not cut corners). Paths follow the distance
field back from the goal.
"""

from __future__ import annotations

import heapq
import math

import numba
import numpy as np


SQRT2 = math.sqrt(2.0)
_NEIGHBOURS = np.array([(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)], dtype=np.int64)
_COSTS = np.array([1.0, 1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2, SQRT2])


class PlanningError(RuntimeError):
    """A path that cannot be extracted: the goal is unreachable in the distance field."""


@numba.njit(cache=True, nogil=True)
def _dijkstra(passable, start_r, start_c, neighbours, costs):  # pragma: no cover - compiled
    height, width = passable.shape
    dist = np.full((height, width), np.inf, dtype=np.float64)
    dist[start_r, start_c] = 0.0
    heap = [(0.0, start_r * width + start_c)]
    while heap:
        d, index = heapq.heappop(heap)
        r = index // width
        c = index - r * width
        if d > dist[r, c]:
            continue
        for k in range(8):
            nr = r + neighbours[k, 0]
            nc = c + neighbours[k, 1]
            if nr < 0 or nr >= height or nc < 0 or nc >= width or not passable[nr, nc]:
                continue
            if k >= 4 and not (passable[r + neighbours[k, 0], c] and passable[r, c + neighbours[k, 1]]):
                continue
            nd = d + costs[k]
            if nd < dist[nr, nc]:
                dist[nr, nc] = nd
                heapq.heappush(heap, (nd, nr * width + nc))
    return dist


def distance_field(passable: np.ndarray, start: tuple[int, int], resolution_m: float) -> np.ndarray:
    """Path distance in metres from ``start`` to every cell through ``passable`` cells (inf if unreachable).

    The start cell itself need not be passable, so a robot pushed near a wall by noise can still leave.
    """
    height, width = passable.shape
    r, c = start
    if not (0 <= r < height and 0 <= c < width):
        raise PlanningError(f"start cell {start} is outside the grid {passable.shape}")
    return _dijkstra(np.ascontiguousarray(passable, dtype=np.bool_), r, c, _NEIGHBOURS, _COSTS) * resolution_m


@numba.njit(cache=True, nogil=True)
def _descend(dist, goal_r, goal_c, neighbours, costs, tolerance):  # pragma: no cover - compiled
    height, width = dist.shape
    path = [(goal_r, goal_c)]
    r, c = goal_r, goal_c
    while dist[r, c] > 0.0:
        best_r, best_c, best = -1, -1, dist[r, c] + tolerance
        for k in range(8):
            nr = r + neighbours[k, 0]
            nc = c + neighbours[k, 1]
            if 0 <= nr < height and 0 <= nc < width:
                if k >= 4 and not (dist[nr, c] < np.inf and dist[r, nc] < np.inf):
                    continue
                value = dist[nr, nc] + costs[k]
                if dist[nr, nc] < dist[r, c] and value <= best:
                    best, best_r, best_c = value, nr, nc
        if best_r < 0:
            return path, False
        r, c = best_r, best_c
        path.append((r, c))
    return path, True


def extract_path(distances_m: np.ndarray, goal: tuple[int, int], resolution_m: float) -> np.ndarray:
    """The cells of a shortest path from the distance field's source to ``goal``, as an (N, 2) int array."""
    r, c = goal
    if not np.isfinite(distances_m[r, c]):
        raise PlanningError(f"goal cell {goal} is unreachable")
    cells = distances_m / resolution_m
    path, ok = _descend(cells, r, c, _NEIGHBOURS, _COSTS, 1e-6)
    if not ok:
        raise PlanningError(f"no descending path from goal {goal}: the distance field is inconsistent")
    return np.array(path[::-1], dtype=np.int64)
