"""The final map of a run with the robot's trajectory drawn on it, as a PNG."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from explorekit.engine.grid import FREE, OCCUPIED, OccupancyGrid


def map_with_trajectory(known: OccupancyGrid, trajectory_xy: np.ndarray) -> np.ndarray:
    """A BGR image of ``known`` (unknown grey, free white, occupied black) with the path in blue and the start in green."""
    grey = np.full(known.shape, 205, dtype=np.uint8)
    grey[known.data == FREE] = 254
    grey[known.data == OCCUPIED] = 0
    image = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
    if len(trajectory_xy):
        cells = np.array([known.world_to_cell(x, y) for x, y in trajectory_xy], dtype=np.int32)
        points = cells[:, ::-1].reshape(-1, 1, 2)
        cv2.polylines(image, [points], isClosed=False, color=(200, 60, 0), thickness=1, lineType=cv2.LINE_AA)
        cv2.circle(image, tuple(int(v) for v in points[0, 0]), 4, (0, 160, 0), -1)
        cv2.circle(image, tuple(int(v) for v in points[-1, 0]), 4, (0, 0, 220), -1)
    return image


def save_final_map(known: OccupancyGrid, trajectory_xy: np.ndarray, path: Path) -> Path:
    """Write ``map_with_trajectory`` to ``path``."""
    cv2.imwrite(str(path), map_with_trajectory(known, trajectory_xy))
    return path
