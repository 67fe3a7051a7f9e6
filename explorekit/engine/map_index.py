"""Frontier and traversable masks of a growing known grid, updated only where the scans changed it.

A decision needs the frontier chains and the cells the robot may enter. Recomputing both over the
whole grid costs time proportional to the map; between two decisions the scans touch only a corridor
along the path. ``MapIndex`` marks the blocks that each scan window covers and, at the next decision,
recomputes the two masks on those blocks only (plus the margin that their values depend on). The
chains are then labelled over the frontier cells alone. Both results are equal to a full
recomputation with ``frontiers.frontier_mask``/``detect_frontiers`` and ``maps.traversable_mask``
(tested on whole episodes).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from explorekit.engine.frontiers import Frontier, frontier_mask
from explorekit.engine.grid import OccupancyGrid
from explorekit.engine.maps import traversable_mask

BLOCK = 32


class MapIndex:
    """The frontier mask and the traversable mask of ``known``, kept current from the scan windows.

    ``mark(window)`` after each scan; ``refresh()`` once per decision, before reading ``clear`` or
    calling ``frontiers``. ``known`` is updated in place by the simulator; the index holds it.
    """

    def __init__(self, known: OccupancyGrid, robot_radius_m: float) -> None:
        self.known = known
        self.robot_radius_m = robot_radius_m
        # A cell's frontier status depends on its 8 neighbours, its clearance on cells within the radius.
        self.margin = int(math.ceil(robot_radius_m / known.resolution_m)) + 2
        height, width = known.shape
        self._dirty = np.zeros((-(-height // BLOCK), -(-width // BLOCK)), dtype=bool)
        self.frontier = frontier_mask(known)
        self.clear = traversable_mask(known, robot_radius_m)
        self._labels = np.full(known.shape, -1, dtype=np.int32)
        # Blocks that hold a frontier cell: the chain labelling visits only these, in raster order.
        self._active = np.zeros_like(self._dirty)
        self._update_active(0, height, 0, width)

    def _update_active(self, r0: int, r1: int, c0: int, c1: int) -> None:
        b0, b1, d0, d1 = r0 // BLOCK, -(-r1 // BLOCK), c0 // BLOCK, -(-c1 // BLOCK)
        height, width = self.frontier.shape
        padded = np.zeros(((b1 - b0) * BLOCK, (d1 - d0) * BLOCK), dtype=bool)
        rows, cols = slice(b0 * BLOCK, min(height, b1 * BLOCK)), slice(d0 * BLOCK, min(width, d1 * BLOCK))
        padded[: rows.stop - rows.start, : cols.stop - cols.start] = self.frontier[rows, cols]
        self._active[b0:b1, d0:d1] = padded.reshape(b1 - b0, BLOCK, d1 - d0, BLOCK).any(axis=(1, 3))

    def mark(self, window: tuple[slice, slice]) -> None:
        """Note that the cells in ``window`` (row and column slices) may have changed."""
        rows, cols = window
        if rows.start >= rows.stop or cols.start >= cols.stop:
            return
        self._dirty[rows.start // BLOCK : (rows.stop - 1) // BLOCK + 1, cols.start // BLOCK : (cols.stop - 1) // BLOCK + 1] = True

    def refresh(self) -> None:
        """Recompute both masks on every marked block, one rectangle per band of blocks."""
        height, width = self.known.shape
        m = self.margin
        for band in np.flatnonzero(self._dirty.any(axis=1)):
            columns = np.flatnonzero(self._dirty[band])
            r0, r1 = max(0, band * BLOCK - m), min(height, (band + 1) * BLOCK + m)
            c0, c1 = max(0, columns[0] * BLOCK - m), min(width, (columns[-1] + 1) * BLOCK + m)
            pr0, pr1, pc0, pc1 = max(0, r0 - m), min(height, r1 + m), max(0, c0 - m), min(width, c1 + m)
            padded = self.known.with_data(self.known.data[pr0:pr1, pc0:pc1])
            inner = (slice(r0 - pr0, r1 - pr0), slice(c0 - pc0, c1 - pc0))
            self.frontier[r0:r1, c0:c1] = frontier_mask(padded)[inner]
            self.clear[r0:r1, c0:c1] = traversable_mask(padded, self.robot_radius_m)[inner]
            self._update_active(r0, r1, c0, c1)
        self._dirty[:] = False

    def frontiers(self, min_size_cells: int = 1) -> list[Frontier]:
        """The frontier chains, as ``detect_frontiers`` gives them, labelled over the frontier cells only."""
        cells, starts, centroids = _chains(self.frontier, self._labels, self._active, min_size_cells)
        return [
            Frontier(k, cells[starts[k] : starts[k + 1]], (int(centroids[k, 0]), int(centroids[k, 1])), int(starts[k + 1] - starts[k]))
            for k in range(len(starts) - 1)
        ]


@numba.njit(cache=True, nogil=True)
def _find(parent, i):  # pragma: no cover - compiled
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@numba.njit(cache=True, nogil=True)
def _row_spans(active, r, width, spans):  # pragma: no cover - compiled
    # Column ranges of the band of rows holding r covered by runs of active blocks, merged, left to
    # right; returns their count.
    band = r // BLOCK
    n = 0
    for b in range(active.shape[1]):
        if not active[band, b]:
            continue
        lo, hi = b * BLOCK, min(width, (b + 1) * BLOCK)
        if n and spans[n - 1, 1] == lo:
            spans[n - 1, 1] = hi
        else:
            spans[n, 0], spans[n, 1] = lo, hi
            n += 1
    return n


@numba.njit(cache=True, nogil=True)
def _chains(mask, labels, active, min_size):  # pragma: no cover - compiled
    # Union-find over the frontier cells in raster order; ``labels`` maps a cell to its index and is
    # reset before returning, so it stays all −1 between calls without a full-grid fill. Each row is
    # read only inside the blocks that ``active`` marks as holding frontier cells.
    height, width = mask.shape
    spans = np.empty((active.shape[1], 2), dtype=np.int64)
    count = 0
    n_spans = 0
    for r in range(height):
        if r % BLOCK == 0:
            n_spans = _row_spans(active, r, width, spans)
        for k in range(n_spans):
            for c in range(spans[k, 0], spans[k, 1]):
                if mask[r, c]:
                    count += 1
    rows = np.empty(count, dtype=np.int32)
    cols = np.empty(count, dtype=np.int32)
    parent = np.empty(count, dtype=np.int64)
    n = 0
    for r in range(height):
        if r % BLOCK == 0:
            n_spans = _row_spans(active, r, width, spans)
        for k in range(n_spans):
            for c in range(spans[k, 0], spans[k, 1]):
                if not mask[r, c]:
                    continue
                rows[n], cols[n], parent[n] = r, c, n
                labels[r, c] = n
                for dr, dc in ((-1, -1), (-1, 0), (-1, 1), (0, -1)):
                    nr, nc = r + dr, c + dc
                    if 0 <= nr and 0 <= nc < width and labels[nr, nc] >= 0:
                        a, b = _find(parent, n), _find(parent, labels[nr, nc])
                        if a != b:
                            parent[max(a, b)] = min(a, b)
                n += 1
    for i in range(count):
        labels[rows[i], cols[i]] = -1
    # Roots are each chain's first cell in raster order, which is the order of detect_frontiers.
    root = np.empty(count, dtype=np.int64)
    size = np.zeros(count, dtype=np.int64)
    for i in range(count):
        root[i] = _find(parent, i)
        size[root[i]] += 1
    slot = np.full(count, -1, dtype=np.int64)
    chains = 0
    for i in range(count):
        if root[i] == i and size[i] >= min_size:
            slot[i] = chains
            chains += 1
    starts = np.zeros(chains + 1, dtype=np.int64)
    for i in range(count):
        if slot[root[i]] >= 0:
            starts[slot[root[i]] + 1] += 1
    for k in range(chains):
        starts[k + 1] += starts[k]
    cells = np.empty((starts[chains], 2), dtype=np.int32)
    fill = starts[:-1].copy()
    sums = np.zeros((chains, 2))
    for i in range(count):
        k = slot[root[i]]
        if k >= 0:
            cells[fill[k], 0], cells[fill[k], 1] = rows[i], cols[i]
            fill[k] += 1
            sums[k, 0] += rows[i]
            sums[k, 1] += cols[i]
    centroids = np.empty((chains, 2), dtype=np.int32)
    for k in range(chains):
        lo, hi = starts[k], starts[k + 1]
        mr, mc = sums[k, 0] / (hi - lo), sums[k, 1] / (hi - lo)
        best, best_d = lo, np.inf
        for j in range(lo, hi):
            d = (cells[j, 0] - mr) ** 2 + (cells[j, 1] - mc) ** 2
            if d < best_d:
                best, best_d = j, d
        centroids[k, 0], centroids[k, 1] = cells[best, 0], cells[best, 1]
    return cells, starts, centroids
