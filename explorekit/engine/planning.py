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
# Cell states of the search: blocked, passable and not yet settled, settled; the start is settled
# without being passable when the robot stands off the passable cells.
_BLOCKED, _OPEN, _SETTLED, _SETTLED_SOURCE = 0, 1, 2, 3
# The straight steps (bits 0–3: up, down, left, right) that each diagonal step (up-left, up-right,
# down-left, down-right) passes between.
_DIAGONAL_SIDES = np.array([0b0101, 0b1001, 0b0110, 0b1010], dtype=np.int64)


class PlanningError(RuntimeError):
    """A path that cannot be extracted: the goal is unreachable in the distance field."""


@numba.njit(cache=True, nogil=True, inline="always")
def _relax(state, dist, queue, sizes, count, node, d, steps):  # pragma: no cover - compiled
    # Straight steps first; they also tell which sides are passable, which a diagonal step needs
    # on both of its sides (bit k: straight neighbour k is passable). The bucket push is written
    # out in both loops: numba compiled a shared helper several times slower.
    sides = 0
    for k in range(4):
        nb = node + steps[k]
        s = state[nb]
        if s == _BLOCKED or s == _SETTLED_SOURCE:
            continue
        sides |= 1 << k
        if s != _OPEN:
            continue
        nd = d + 1.0
        old = dist[nb]
        if nd < old:
            dist[nb] = nd
            level = int(nd)
            # A cell sits in the bucket of its distance's integer part; it needs a new entry only
            # when that part changes, so each bucket holds at most one entry per cell.
            if old == np.inf or level != int(old):
                which = level % 3
                queue[which * count + sizes[which]] = nb
                sizes[which] += 1
    for k in range(4, 8):
        need = _DIAGONAL_SIDES[k - 4]
        if sides & need != need:
            continue
        nb = node + steps[k]
        if state[nb] != _OPEN:
            continue
        nd = d + SQRT2
        old = dist[nb]
        if nd < old:
            dist[nb] = nd
            level = int(nd)
            if old == np.inf or level != int(old):
                which = level % 3
                queue[which * count + sizes[which]] = nb
                sizes[which] += 1


@numba.njit(cache=True, nogil=True)
def _bucket_dijkstra(passable, start_r, start_c, r0, r1, c0, c1, scale):  # pragma: no cover - compiled
    # Dial's buckets of width 1, the smallest step cost: a cell settled from bucket k relaxes its
    # neighbours into bucket k+1 or k+2 (steps cost 1 or √2), so no cell of bucket k can improve
    # another of the same bucket and each bucket may be scanned in any order. Exact Dijkstra
    # distances, no heap, three rotating buckets. The search runs on the crop [r0:r1, c0:c1] that
    # holds every passable cell and the start, framed by one blocked cell so that no step needs a
    # bounds check. Distances are in cells; the output is scaled by ``scale`` (metres per cell).
    h, w = r1 - r0, c1 - c0
    pw = w + 2
    state = np.zeros((h + 2) * pw, dtype=np.uint8)
    count = 1
    for r in range(h):
        # Row views and two plain loops let LLVM vectorise the copy (passable is bool viewed as uint8; _OPEN is 1).
        source = passable[r0 + r, c0:c1]
        target = state[(r + 1) * pw + 1 : (r + 1) * pw + 1 + w]
        for c in range(w):
            target[c] = source[c]
        for c in range(w):
            count += source[c]
    dist = np.full((h + 2) * pw, np.inf)
    steps = np.array([-pw, pw, -1, 1, -pw - 1, -pw + 1, pw - 1, pw + 1])
    queue = np.empty(3 * count, dtype=np.int32)
    sizes = np.zeros(3, dtype=np.int64)
    source = (start_r - r0 + 1) * pw + start_c - c0 + 1
    dist[source] = 0.0
    state[source] = _SETTLED if state[source] == _OPEN else _SETTLED_SOURCE
    _relax(state, dist, queue, sizes, count, source, 0.0, steps)
    level = 0
    pending = sizes[1] + sizes[2]
    while pending:
        level += 1
        which = level % 3
        offset = which * count
        i = 0
        while i < sizes[which]:
            node = queue[offset + i]
            i += 1
            if state[node] != _OPEN:
                continue
            state[node] = _SETTLED
            _relax(state, dist, queue, sizes, count, node, dist[node], steps)
        sizes[which] = 0
        pending = sizes[(level + 1) % 3] + sizes[(level + 2) % 3]
    out = np.full(passable.shape, np.inf)
    for r in range(h):
        target = out[r0 + r, c0:c1]
        source = dist[(r + 1) * pw + 1 : (r + 1) * pw + 1 + w]
        for c in range(w):
            target[c] = source[c] * scale
    return out


def distance_field(passable: np.ndarray, start: tuple[int, int], resolution_m: float) -> np.ndarray:
    """Path distance in metres from ``start`` to every cell through ``passable`` cells (inf if unreachable).

    The start cell itself need not be passable, so a robot pushed near a wall by noise can still leave.
    """
    height, width = passable.shape
    r, c = start
    if not (0 <= r < height and 0 <= c < width):
        raise PlanningError(f"start cell {start} is outside the grid {passable.shape}")
    rows = np.flatnonzero(passable.any(axis=1))
    cols = np.flatnonzero(passable.any(axis=0))
    r0, r1 = (min(r, rows[0]), max(r, rows[-1]) + 1) if rows.size else (r, r + 1)
    c0, c1 = (min(c, cols[0]), max(c, cols[-1]) + 1) if cols.size else (c, c + 1)
    return _bucket_dijkstra(np.ascontiguousarray(passable, dtype=np.bool_).view(np.uint8), r, c, r0, r1, c0, c1, float(resolution_m))


@numba.njit(cache=True, nogil=True)
def _descend(dist_m, resolution_m, goal_r, goal_c, neighbours, costs, tolerance):  # pragma: no cover - compiled
    # Distances are compared in cells; each is divided when read, which gives the numbers a divided
    # copy of the whole field would hold, without making that copy for one path.
    height, width = dist_m.shape
    path = [(goal_r, goal_c)]
    r, c = goal_r, goal_c
    here = dist_m[r, c] / resolution_m
    while here > 0.0:
        best_r, best_c, best = -1, -1, here + tolerance
        for k in range(8):
            nr = r + neighbours[k, 0]
            nc = c + neighbours[k, 1]
            if 0 <= nr < height and 0 <= nc < width:
                if k >= 4 and not (dist_m[nr, c] < np.inf and dist_m[r, nc] < np.inf):
                    continue
                there = dist_m[nr, nc] / resolution_m
                value = there + costs[k]
                if there < here and value <= best:
                    best, best_r, best_c = value, nr, nc
        if best_r < 0:
            return path, False
        r, c = best_r, best_c
        here = dist_m[r, c] / resolution_m
        path.append((r, c))
    return path, True


def extract_path(distances_m: np.ndarray, goal: tuple[int, int], resolution_m: float) -> np.ndarray:
    """The cells of a shortest path from the distance field's source to ``goal``, as an (N, 2) int array."""
    r, c = goal
    if not np.isfinite(distances_m[r, c]):
        raise PlanningError(f"goal cell {goal} is unreachable")
    path, ok = _descend(distances_m, float(resolution_m), r, c, _NEIGHBOURS, _COSTS, 1e-6)
    if not ok:
        raise PlanningError(f"no descending path from goal {goal}: the distance field is inconsistent")
    return np.array(path[::-1], dtype=np.int64)
