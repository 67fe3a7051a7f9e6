"""Pictures of the saliency, as in the paper's figures: heatmap overlay, saliency areas, frontiers by S(f).

Every function takes the grey map image in the saliency map's frame (``render_in_frame(known,
saliency.transform)``) and returns an RGB uint8 array; ``save_png`` writes one, ``show_overlay``
returns a matplotlib ``Figure`` for notebooks (no pyplot state, works with the Agg backend).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from explorekit.engine.grid import OccupancyGrid
from explorekit.nn.render import render_in_frame
from explorekit.nn.saliency import SaliencyMap

HEAT_CMAP = "jet"
VALUE_CMAP = "viridis"


def _check_pair(image: np.ndarray, saliency: SaliencyMap) -> np.ndarray:
    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim != 2:
        raise ValueError(f"overlay background must be a grey uint8 image, got {image.dtype} {image.shape}")
    if image.shape != saliency.heat.shape:
        raise ValueError(f"overlay background {image.shape} and saliency heatmap {saliency.heat.shape} differ in size")
    return image


def _colours(values: np.ndarray, cmap: str, vmax: float) -> np.ndarray:
    scaled = np.clip(np.asarray(values, dtype=np.float64) / max(vmax, 1e-12), 0.0, 1.0)
    return (colormaps[cmap](scaled)[..., :3] * 255).round().astype(np.uint8)


def _grey_rgb(image: np.ndarray) -> np.ndarray:
    return np.repeat(image[..., None], 3, axis=2)


def shared_vmax(saliency: SaliencyMap, centroids: Sequence[tuple[float, float]] = ()) -> float:
    """The top of the S colour scale shared by areas and frontiers: the largest area or frontier value."""
    values = [saliency.value_at_cell(r, c) for r, c in centroids]
    return max([float(saliency.area_values.max()), *values, 1e-12])


def heatmap_overlay(image: np.ndarray, saliency: SaliencyMap, alpha: float = 0.5) -> np.ndarray:
    """The raw heatmap (jet colours) blended over the map, like pytorch-grad-cam's ``show_cam_on_image``."""
    image = _check_pair(image, saliency)
    blended = (1 - alpha) * _grey_rgb(image) + alpha * _colours(saliency.heat, HEAT_CMAP, 1.0)
    return blended.round().astype(np.uint8)


def areas_overlay(image: np.ndarray, saliency: SaliencyMap, alpha: float = 0.6, vmax: float | None = None) -> np.ndarray:
    """Each saliency area filled with the colour of its mean value (viridis on [0, vmax]), outlined in white."""
    image = _check_pair(image, saliency)
    vmax = float(saliency.area_values.max()) if vmax is None else vmax
    out = _grey_rgb(image).astype(np.float64)
    inside = saliency.labels > 0
    colours = _colours(saliency.area_values, VALUE_CMAP, vmax)[saliency.labels]
    out[inside] = (1 - alpha) * out[inside] + alpha * colours[inside]
    out = out.round().astype(np.uint8)
    edges = cv2.morphologyEx(inside.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
    out[edges] = 255
    return out


def frontiers_overlay(
    rgb: np.ndarray, saliency: SaliencyMap, centroids: Sequence[tuple[float, float]], vmax: float | None = None, radius: int = 5
) -> np.ndarray:
    """Frontier centroids (grid cells) drawn as discs coloured by S(f) (viridis on [0, vmax], black rim)."""
    if rgb.dtype != np.uint8 or rgb.shape != (*saliency.heat.shape, 3):
        raise ValueError(f"frontier overlay needs an RGB uint8 image of {saliency.heat.shape}, got {rgb.dtype} {rgb.shape}")
    values = np.array([saliency.value_at_cell(r, c) for r, c in centroids], dtype=np.float64)
    if vmax is None:
        vmax = float(values.max()) if values.size else 1.0
    colours = _colours(values, VALUE_CMAP, vmax)
    out = rgb.copy()
    for (row, col), colour in zip(centroids, colours):
        prow, pcol = saliency.transform.cell_to_pixel(row, col)
        cv2.circle(out, (pcol, prow), radius, tuple(int(v) for v in colour), -1, cv2.LINE_AA)
        cv2.circle(out, (pcol, prow), radius, (0, 0, 0), 1, cv2.LINE_AA)
    return out


def saliency_panels(
    known: OccupancyGrid, saliency: SaliencyMap, centroids: Sequence[tuple[float, float]] = ()
) -> np.ndarray:
    """The paper's pair of panels side by side — Grad-CAM output | saliency areas with frontiers by S(f)."""
    image = render_in_frame(known, saliency.transform)
    vmax = shared_vmax(saliency, centroids)
    right = frontiers_overlay(areas_overlay(image, saliency, vmax=vmax), saliency, centroids, vmax=vmax)
    gap = np.full((image.shape[0], 8, 3), 255, dtype=np.uint8)
    return np.concatenate([heatmap_overlay(image, saliency), gap, right], axis=1)


def save_png(path: str | Path, rgb: np.ndarray) -> Path:
    """Write an RGB uint8 image as PNG (creating the folder) and return the path."""
    path = Path(path)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"save_png needs an RGB uint8 image, got {rgb.dtype} {rgb.shape}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write PNG {path}")
    return path


def show_overlay(
    known: OccupancyGrid, saliency: SaliencyMap, centroids: Sequence[tuple[float, float]] = (), title: str | None = None
) -> Figure:
    """A matplotlib Figure with the two panels of ``saliency_panels`` and a colour bar of S(f), for notebooks."""
    image = render_in_frame(known, saliency.transform)
    vmax = shared_vmax(saliency, centroids)
    figure = Figure(figsize=(10, 5.2), layout="constrained")
    left, right = figure.subplots(1, 2)
    left.imshow(heatmap_overlay(image, saliency))
    left.set_title("Grad-CAM (not-explored)")
    right.imshow(frontiers_overlay(areas_overlay(image, saliency, vmax=vmax), saliency, centroids, vmax=vmax))
    right.set_title(f"saliency areas (θ = {saliency.theta:g}) and S(f)")
    for axis in (left, right):
        axis.set_axis_off()
    figure.colorbar(ScalarMappable(Normalize(0.0, vmax), VALUE_CMAP), ax=right, label="S(f)", shrink=0.8)
    if title:
        figure.suptitle(title)
    return figure


def _colourbar(height: int, cmap: str, vmax: float, label: str) -> np.ndarray:
    """A vertical colour bar (``cmap`` on [0, vmax], high at the top) with its label and end values, RGB uint8."""
    bar = np.full((height, 86, 3), 255, np.uint8)
    top, bottom = 24, height - 24
    ramp = _colours(np.linspace(vmax, 0.0, bottom - top)[:, None].repeat(16, axis=1), cmap, vmax)
    bar[top:bottom, 8:24] = ramp
    cv2.rectangle(bar, (8, top), (23, bottom - 1), (0, 0, 0), 1)
    for value, y in ((vmax, top + 4), (vmax / 2, (top + bottom) // 2 + 4), (0.0, bottom)):
        cv2.putText(bar, f"{value:.2f}", (28, y), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(bar, label, (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    return bar


def decision_overlay(
    known: OccupancyGrid, saliency: SaliencyMap, centroids: Sequence[tuple[float, float]], chosen: int | None, caption: str,
    scale: int = 4,
) -> np.ndarray:
    """The two panels of ``saliency_panels`` for one decision, each the model's whole input drawn ``scale`` times
    larger so that frontiers stay apart: Grad-CAM with its colour bar | areas and frontiers by S(f) with theirs,
    the chosen frontier ringed in red, under a ``caption`` line (decision, time, coverage, P(explored))."""
    image = render_in_frame(known, saliency.transform)
    vmax = shared_vmax(saliency, centroids)
    size = (image.shape[1] * scale, image.shape[0] * scale)
    left = cv2.resize(heatmap_overlay(image, saliency), size, interpolation=cv2.INTER_NEAREST)
    right = cv2.resize(areas_overlay(image, saliency, vmax=vmax), size, interpolation=cv2.INTER_NEAREST)
    values = _colours(np.array([saliency.value_at_cell(r, c) for r, c in centroids], dtype=np.float64), VALUE_CMAP, vmax)
    for k, ((row, col), colour) in enumerate(zip(centroids, values)):
        prow, pcol = saliency.transform.cell_to_pixel(row, col)
        centre = (pcol * scale + scale // 2, prow * scale + scale // 2)
        cv2.circle(right, centre, 6, tuple(int(v) for v in colour), -1, cv2.LINE_AA)
        cv2.circle(right, centre, 6, (0, 0, 0), 1, cv2.LINE_AA)
        if k == chosen:
            cv2.circle(right, centre, 12, (230, 0, 0), 3, cv2.LINE_AA)
    height = size[1]
    gap = np.full((height, 8, 3), 255, np.uint8)
    row = np.concatenate([left, _colourbar(height, HEAT_CMAP, 1.0, "heat"), gap, right,
                          _colourbar(height, VALUE_CMAP, vmax, "S(f)")], axis=1)
    band = np.full((44, row.shape[1], 3), 255, np.uint8)
    cv2.putText(band, caption, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    legend = (f"left: Grad-CAM (not-explored); right: saliency areas (theta = {saliency.theta:g}) by mean heat, "
              "frontiers by S(f), red ring: chosen frontier")
    cv2.putText(band, legend, (6, 37), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (70, 70, 70), 1, cv2.LINE_AA)
    return np.concatenate([band, row], axis=0)
