"""The final map of a run with the robot's trajectory drawn on it: as an image array, and as a captioned PNG
(title, legend, scale bar, coverage)."""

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


def save_final_map(known: OccupancyGrid, trajectory_xy: np.ndarray, path: Path, title: str = "", coverage: float | None = None) -> Path:
    """Write the map with its trajectory to ``path``: ``title`` and ``coverage`` above it, a legend of the path and
    its start and end marks, and a scale bar in metres."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    image = map_with_trajectory(known, trajectory_xy)[:, :, ::-1]
    height, width = image.shape[:2]
    dpi = 110
    inches = max(9.0 / max(height, width), 1.0 / dpi)  # at least one pixel per cell, at least 9 inches across
    figure = Figure(figsize=(max(4.5, width * inches), max(3.0, height * inches) + 0.9), layout="constrained")
    axis = figure.subplots()
    axis.imshow(image, interpolation="antialiased")
    axis.set_axis_off()
    bar_m = _scale_bar_m(width * known.resolution_m)
    bar_px = bar_m / known.resolution_m
    x0, y0 = width * 0.04, height * 0.96
    axis.plot([x0, x0 + bar_px], [y0, y0], color="black", lw=3, solid_capstyle="butt")
    axis.text(x0 + bar_px / 2, y0 - height * 0.015, f"{bar_m:g} m", ha="center", va="bottom", fontsize=9)
    handles = [Line2D([], [], color=(0, 60 / 255, 200 / 255), lw=1.5, label="path"),
               Line2D([], [], marker="o", ls="", color=(0, 160 / 255, 0), label="start"),
               Line2D([], [], marker="o", ls="", color=(220 / 255, 0, 0), label="end"),
               Line2D([], [], marker="s", ls="", mfc="white", mec="grey", label="free"),
               Line2D([], [], marker="s", ls="", color="black", label="occupied"),
               Line2D([], [], marker="s", ls="", color=(205 / 255,) * 3, label="unknown")]
    figure.legend(handles=handles, loc="outside lower center", ncols=6, fontsize=8, frameon=False)
    heading = title + (f" — coverage {100 * coverage:.1f} % of the reachable area" if coverage is not None else "")
    if heading:
        figure.suptitle(heading, fontsize=10)
    figure.savefig(path, dpi=dpi)
    return path


def _scale_bar_m(width_m: float) -> float:
    """A round length (1, 2 or 5 × 10^k m) near a fifth of the map's width."""
    target = max(width_m / 5, 1e-3)
    power = 10.0 ** np.floor(np.log10(target))
    return float(max(step * power for step in (1, 2, 5) if step * power <= target))
