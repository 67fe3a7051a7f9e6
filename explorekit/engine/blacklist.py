"""The runner's blacklist: frontier targets that are not worth another trip."""

from __future__ import annotations

from collections import defaultdict

import cv2
import numpy as np


class Blacklist:
    """Places the runner no longer sends the robot to, painted as discs on a grid-sized mask.

    A goal cell joins after ``limit`` failed trips to it (counted per ``radius_cells`` square). A ban is
    immediate: the robot reached the goal and the part of the frontier next to it stayed unseen, so
    both the goal and that part of the chain are painted. A frontier is blocked when its centroid cell
    or its snapped goal lies on the mask. Painting the chain matters because one frontier that cannot
    be seen, say a slot inside a thick wall, keeps coming back as new chains with new centroids as the
    map grows around it.
    """

    def __init__(self, shape: tuple[int, int], limit: int, radius_cells: float) -> None:
        self.limit = limit
        self.radius_cells = radius_cells
        self.count = 0
        self._mask = np.zeros(shape, dtype=np.uint8)
        self._failures: dict[tuple[int, int], int] = defaultdict(int)

    def _paint(self, cells: np.ndarray) -> None:
        radius = int(round(self.radius_cells))
        for r, c in cells:
            cv2.circle(self._mask, (int(c), int(r)), radius, 1, thickness=-1)

    def fail(self, cell: tuple[int, int]) -> None:
        """Count one failed trip to ``cell``; the ``limit``-th one blacklists it."""
        size = max(1.0, self.radius_cells)
        key = int(cell[0] // size), int(cell[1] // size)
        self._failures[key] += 1
        if self._failures[key] == self.limit:
            self.count += 1
            self._paint(np.array([cell]))

    def ban(self, cell: tuple[int, int], unseen: np.ndarray) -> None:
        """Blacklist ``cell`` and the chain cells ``unseen`` that stayed unseen from it."""
        self.count += 1
        self._paint(np.vstack([np.array([cell]), unseen.reshape(-1, 2)]))

    def blocks(self, centroid: tuple[int, int], goal: tuple[int, int]) -> bool:
        """Whether a frontier with this centroid cell, snapped to this goal, is blacklisted."""
        return bool(self._mask[centroid] or self._mask[goal])
