"""The straightforward implementations that the optimised kernels are measured against.

They are not used by explorekit itself: each is the obvious way to write the component, kept here so
that every benchmark reports its speed-up against it in the same run, on the same input.
"""

from __future__ import annotations

import heapq
import math

import numba
import numpy as np

SQRT2 = math.sqrt(2.0)
_NEIGHBOURS = np.array([(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)], dtype=np.int64)
_COSTS = np.array([1.0, 1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2, SQRT2])


def numpy_ray_march(occupied: np.ndarray, row: float, col: float, angles: np.ndarray, max_cells: float, step: float = 0.5) -> np.ndarray:
    """Range in cells of each beam: march along it in ``step``-cell increments until an occupied cell."""
    height, width = occupied.shape
    samples = np.arange(0.0, max_cells + step, step)
    ranges = np.full(len(angles), max_cells)
    for i, angle in enumerate(angles):
        rows = row - samples * math.sin(angle)
        cols = col + samples * math.cos(angle)
        r, c = np.floor(rows).astype(np.int64), np.floor(cols).astype(np.int64)
        inside = (r >= 0) & (r < height) & (c >= 0) & (c < width)
        hit = np.zeros(len(samples), dtype=bool)
        hit[inside] = occupied[r[inside], c[inside]]
        hit |= ~inside
        first = int(np.argmax(hit)) if hit.any() else -1
        if first >= 0:
            ranges[i] = min(max_cells, samples[first])
    return ranges


@numba.njit(cache=True, nogil=True)
def heap_dijkstra(passable, start_r, start_c):  # pragma: no cover - compiled
    """Textbook Dijkstra with a binary heap (numba ``heapq``): the solver before Dial's buckets."""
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
            nr = r + _NEIGHBOURS[k, 0]
            nc = c + _NEIGHBOURS[k, 1]
            if nr < 0 or nr >= height or nc < 0 or nc >= width or not passable[nr, nc]:
                continue
            if k >= 4 and not (passable[r + _NEIGHBOURS[k, 0], c] and passable[r, c + _NEIGHBOURS[k, 1]]):
                continue
            nd = d + _COSTS[k]
            if nd < dist[nr, nc]:
                dist[nr, nc] = nd
                heapq.heappush(heap, (nd, nr * width + nc))
    return dist


def numpy_snap(frontier, reachable: np.ndarray) -> tuple[int, int] | None:
    """``frontiers.snap_to_reachable`` with numpy windows: the nearest reachable cell to the centroid cell."""
    height, width = reachable.shape
    r0, c0 = frontier.centroid_cell
    mr, mc = float(r0), float(c0)
    for half in (2, 5, 10, 20, 40, 80):
        top, left = max(0, r0 - half), max(0, c0 - half)
        window = reachable[top : min(height, r0 + half + 1), left : min(width, c0 + half + 1)]
        rows, cols = np.nonzero(window)
        if rows.size:
            d2 = (rows + top - mr) ** 2 + (cols + left - mc) ** 2
            best = int(np.argmin(d2))
            if d2[best] <= half * half:
                return int(rows[best] + top), int(cols[best] + left)
    return None
