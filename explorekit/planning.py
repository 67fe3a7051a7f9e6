"""Path distances over known free space and path extraction.

The passable cells come from ``maps.traversable_mask`` (free, clear of walls by the robot
radius). One Dijkstra search per decision gives the distance from the robot to every reachable cell
(8-connected, diagonal steps cost √2 cells and may not cut corners), with Dial's buckets instead of a
heap. Paths follow the distance field back from the goal.
"""

from __future__ import annotations

import math

import numba
import numpy as np


SQRT2 = math.sqrt(2.0)
_NEIGHBOURS = np.array([(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)], dtype=np.int64)
_COSTS = np.array([1.0, 1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2, SQRT2])


class PlanningError(RuntimeError):
    """A path that cannot be extracted: the goal is unreachable in the distance field."""


@numba.njit(cache=True, nogil=True)
def _push(buckets, sizes, which, node):  # pragma: no cover - compiled
    if sizes[which] == buckets[which].shape[0]:
        grown = np.empty(2 * buckets[which].shape[0], dtype=np.int32)
        grown[: sizes[which]] = buckets[which][: sizes[which]]
        buckets[which] = grown
    buckets[which][sizes[which]] = node
    sizes[which] += 1


@numba.njit(cache=True, nogil=True)
def _bucket_dijkstra(passable, start_r, start_c):  # pragma: no cover - compiled
    # Dial's buckets of width 1, the smallest step cost: a cell settled from bucket k relaxes its
    # neighbours into bucket k+1 or k+2 (steps cost 1 or √2), so no cell of bucket k can improve
    # another of the same bucket and each bucket may be scanned in any order. Exact Dijkstra
    # distances, no heap, three rotating buckets.
    height, width = passable.shape
    pw = width + 2
    grid = np.zeros((height + 2) * pw, dtype=np.bool_)
    for r in range(height):
        for c in range(width):
            grid[(r + 1) * pw + c + 1] = passable[r, c]
    dist = np.full((height + 2) * pw, np.inf)
    settled = np.zeros((height + 2) * pw, dtype=np.bool_)
    steps = np.array([-pw, pw, -1, 1, -pw - 1, -pw + 1, pw - 1, pw + 1])
    sides_a = np.array([0, 0, 0, 0, -pw, -pw, pw, pw])
    sides_b = np.array([0, 0, 0, 0, -1, 1, -1, 1])
    costs = np.array([1.0, 1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2, SQRT2])
    buckets = [np.empty(1024, dtype=np.int32) for _ in range(3)]
    sizes = np.zeros(3, dtype=np.int64)
    source = (start_r + 1) * pw + start_c + 1
    dist[source] = 0.0
    _push(buckets, sizes, 0, source)
    level = 0
    pending = 1
    while pending:
        which = level % 3
        i = 0
        while i < sizes[which]:
            node = buckets[which][i]
            i += 1
            if settled[node] or int(dist[node]) != level:
                continue
            settled[node] = True
            d = dist[node]
            for k in range(8):
                nb = node + steps[k]
                if not grid[nb] or settled[nb]:
                    continue
                if k >= 4 and not (grid[node + sides_a[k]] and grid[node + sides_b[k]]):
                    continue
                nd = d + costs[k]
                if nd < dist[nb]:
                    dist[nb] = nd
                    _push(buckets, sizes, int(nd) % 3, nb)
        pending = sizes[(level + 1) % 3] + sizes[(level + 2) % 3]
        sizes[which] = 0
        level += 1
    out = np.empty((height, width))
    for r in range(height):
        for c in range(width):
            out[r, c] = dist[(r + 1) * pw + c + 1]
    return out


def distance_field(passable: np.ndarray, start: tuple[int, int], resolution_m: float) -> np.ndarray:
    """Path distance in metres from ``start`` to every cell through ``passable`` cells (inf if unreachable).

    The start cell itself need not be passable, so a robot pushed near a wall by noise can still leave.
    """
    height, width = passable.shape
    r, c = start
    if not (0 <= r < height and 0 <= c < width):
        raise PlanningError(f"start cell {start} is outside the grid {passable.shape}")
    return _bucket_dijkstra(np.ascontiguousarray(passable, dtype=np.bool_), r, c) * resolution_m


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
