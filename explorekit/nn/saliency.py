"""Saliency areas and S(f), independent of where the heatmap came from (paper §III-C).

A heatmap in [0, 1] is thresholded at θ; the connected components of what remains are the
saliency areas, and each area carries the mean heatmap value over its pixels. S(f) is the value
of the area under the frontier centroid, projected into the image; outside every area it is 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from explorekit.engine.transform import ImageTransform
from explorekit.validation import ContractViolation


class SaliencyError(ValueError):
    """A heatmap that cannot give a meaningful S: wrong shape, NaN, or values outside [0, 1]."""


@dataclass(frozen=True, eq=False)
class SaliencyMap:
    """A heatmap, its saliency areas and the grid → image transform that aligns them with the map.

    ``labels[p]`` is 0 outside every area, else the area's index k ≥ 1; ``area_values[k]`` is that
    area's mean heat (``area_values[0] == 0``). ``p_explored`` is the classifier's output when the
    heatmap came from one.
    """

    heat: np.ndarray
    labels: np.ndarray
    area_values: np.ndarray
    transform: ImageTransform
    theta: float
    p_explored: float | None = None

    @property
    def values(self) -> np.ndarray:
        """The per-pixel saliency: every pixel takes its area's mean value."""
        return self.area_values[self.labels]

    def value_at_cell(self, row: float, col: float) -> float:
        """S for a grid cell: its area's value, or 0 where it projects outside the image or any area."""
        pr, pc = self.transform.cell_to_pixel(row, col)
        if not self.transform.contains_pixel(pr, pc):
            return 0.0
        return float(self.area_values[self.labels[pr, pc]])


def check_saliency_map(saliency: object) -> None:
    """A provider's output must be ``None`` or a ``SaliencyMap`` whose heatmap, labels and image size
    agree, with finite values and heat in [0, 1]; otherwise a ``ContractViolation`` naming the rule."""
    if saliency is None:
        return
    if not isinstance(saliency, SaliencyMap):
        raise ContractViolation("saliency.type", f"returned {type(saliency).__name__}, expected SaliencyMap or None")
    heat = np.asarray(saliency.heat)
    if heat.shape != tuple(saliency.transform.size) or saliency.labels.shape != heat.shape:
        raise ContractViolation("saliency.shape", f"returned a heatmap of shape {heat.shape}, labels of shape "
                                f"{saliency.labels.shape} and an image of size {tuple(saliency.transform.size)}; they must agree")
    if not (np.all(np.isfinite(heat)) and np.all(np.isfinite(np.asarray(saliency.area_values)))):
        raise ContractViolation("saliency.finite", "returned NaN or infinite saliency values")
    if heat.size and (heat.min() < 0 or heat.max() > 1):
        raise ContractViolation("saliency.range", f"returned heat outside [0, 1]: [{heat.min():.3g}, {heat.max():.3g}]")


def saliency_areas(heat: np.ndarray, theta: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Threshold ``heat`` at ``theta`` and label its 8-connected components.

    Returns ``(labels, area_values)`` where ``area_values[k]`` is the mean heat of component k.
    Raises ``SaliencyError`` for a heatmap that is not 2-D, holds NaN/inf, or leaves [0, 1].
    """
    heat = np.asarray(heat)
    if heat.ndim != 2:
        raise SaliencyError(f"heatmap must be 2-D, got shape {heat.shape}")
    if not np.all(np.isfinite(heat)):
        raise SaliencyError(f"heatmap holds {int(np.count_nonzero(~np.isfinite(heat)))} NaN or infinite values")
    if heat.size and (heat.min() < 0.0 or heat.max() > 1.0):
        raise SaliencyError(f"heatmap values must lie in [0, 1], got [{heat.min():.4g}, {heat.max():.4g}]")
    if not 0.0 <= theta <= 1.0:
        raise SaliencyError(f"theta must lie in [0, 1], got {theta}")
    mask = (heat >= theta) & (heat > 0)
    count, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8, ltype=cv2.CV_32S)
    sums = np.bincount(labels.ravel(), weights=heat.ravel().astype(np.float64), minlength=count)
    sizes = np.bincount(labels.ravel(), minlength=count)
    values = np.zeros(count, dtype=np.float64)
    values[1:] = sums[1:] / np.maximum(sizes[1:], 1)
    return labels, values


@dataclass(frozen=True)
class AreaStructure:
    """How a saliency map divides the known map: its areas, each area's share of the known cells, an all-zero CAM."""

    areas: int
    area_fractions: list[float]
    all_zero: bool


def area_structure(saliency: SaliencyMap, known_pixels: np.ndarray) -> AreaStructure:
    """The ``AreaStructure`` of ``saliency`` given the image pixels that show known cells (a boolean mask).

    An area's fraction counts its known pixels over all known pixels, so an area spread over the
    unknown margin does not look larger than the part of the building it marks.
    """
    known_pixels = np.asarray(known_pixels, dtype=bool)
    if known_pixels.shape != saliency.labels.shape:
        raise SaliencyError(f"known-pixel mask of shape {known_pixels.shape} does not match the saliency image {saliency.labels.shape}")
    areas = len(saliency.area_values) - 1
    counts = np.bincount(saliency.labels[known_pixels], minlength=areas + 1)
    total = max(1, int(np.count_nonzero(known_pixels)))
    return AreaStructure(areas, [round(float(c) / total, 6) for c in counts[1:]], not bool(np.any(saliency.heat > 0)))


def make_saliency_map(
    heat: np.ndarray, transform: ImageTransform, theta: float = 0.1, p_explored: float | None = None
) -> SaliencyMap:
    """Build a ``SaliencyMap`` from a heatmap aligned with ``transform``'s image."""
    heat = np.asarray(heat, dtype=np.float32)
    if heat.shape != tuple(transform.size):
        raise SaliencyError(f"heatmap shape {heat.shape} does not match the image size {tuple(transform.size)}")
    labels, values = saliency_areas(heat, theta)
    return SaliencyMap(heat=heat, labels=labels, area_values=values, transform=transform, theta=theta, p_explored=p_explored)
