"""The published auto-labelling rule: is a snapshot of a run already ``explored``, given the run's final map?

1. More than ``max_missing_fraction`` (2%) of the final map's free cells are not free in the
   snapshot → ``not-explored``.
2. No final free cell is missing (an identical map) → ``explored``.
3. Otherwise the mask of missing free cells is downscaled to ``scale`` (15%) and clustered with
   DBSCAN (``eps`` 10, ``min_samples`` 10, scikit-learn): a largest cluster of more than
   ``min_cluster_points`` (60) points means a whole room or corridor is missing → ``not-explored``;
   else ``explored``. ``downscale`` says which downscaled pixels are points:
   - ``any`` (the default): a pixel is set when any cell under it is missing;
   - ``linear``, as the published labelling code does it: the free/unknown difference (254 − 205 = 49
     grey levels) is resized bilinearly in 8 bits and a pixel is set where it reads the full 49, so
     a pixel counts only where the missing cells around its sample point fill it. Slivers along
     walls and scattered specks, which ``any`` grows into whole pixels, drop out.

Snapshot and final map are occupancy arrays of one run, so they share one frame cell for cell.
Generation passes the run's reachable area as ``region``: free cells outside it (free space seen
through windows, outside the building) are ignored. In simulation the robot can see much of the
margin around a building through its windows, late in a run; counting that would label complete
buildings ``not-explored``. The version string says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from sklearn.cluster import DBSCAN

from explorekit.engine.grid import CellState
from explorekit.nn.model import CLASS_NAMES, EXPLORED, NOT_EXPLORED
from explorekit.validation import ConfigError, check_choice, check_range

LABEL_RULE_VERSION = "luperto2024-dbscan-v1/reachable-area"
DOWNSCALES = ("any", "linear")
# The grey step between free (254) and unknown (205) in a map image: the published code's missing mark.
FREE_UNKNOWN_GREY_STEP = 49


@dataclass(frozen=True)
class LabelRule:
    """The rule's thresholds; the defaults are the published ones."""

    max_missing_fraction: float = 0.02
    scale: float = 0.15
    eps: float = 10.0
    min_samples: int = 10
    min_cluster_points: int = 60
    downscale: str = "any"

    def __post_init__(self) -> None:
        check_choice("labels.downscale", self.downscale, DOWNSCALES)
        check_range("labels.max_missing_fraction", self.max_missing_fraction, low=0.0, high=1.0)
        check_range("labels.scale", self.scale, low=0.0, high=1.0, low_open=True)
        check_range("labels.eps", self.eps, low=0.0, low_open=True)
        check_range("labels.min_samples", self.min_samples, low=1, integer=True)
        check_range("labels.min_cluster_points", self.min_cluster_points, low=0, integer=True)

    @property
    def version(self) -> str:
        """``LABEL_RULE_VERSION``, with the thresholds appended when they are not the published ones."""
        if self == LabelRule():
            return LABEL_RULE_VERSION
        if self == LabelRule(downscale=self.downscale):
            return f"{LABEL_RULE_VERSION}(downscale={self.downscale})"
        return (f"{LABEL_RULE_VERSION}(missing={self.max_missing_fraction},scale={self.scale},eps={self.eps},"
                f"min_samples={self.min_samples},cluster={self.min_cluster_points},downscale={self.downscale})")


@dataclass(frozen=True)
class LabelDecision:
    """A label with the evidence: the missing fraction, the largest cluster and which branch decided."""

    label: int
    missing_fraction: float
    largest_cluster: int
    branch: str

    @property
    def name(self) -> str:
        return CLASS_NAMES[self.label]


def label_snapshot(snapshot: np.ndarray, final: np.ndarray, rule: LabelRule = LabelRule(),
                   region: np.ndarray | None = None) -> LabelDecision:
    """Label the occupancy array ``snapshot`` against the ``final`` map of the same run (see the module docstring).

    ``region``: a boolean mask of the cells that count (the reachable area); ``None`` counts all.
    """
    snapshot, final = np.asarray(snapshot), np.asarray(final)
    if snapshot.shape != final.shape or snapshot.ndim != 2:
        raise ValueError(f"snapshot {snapshot.shape} and final map {final.shape} must be 2-D arrays of one shape")
    if region is not None and np.shape(region) != final.shape:
        raise ValueError(f"label region {np.shape(region)} must have the final map's shape {final.shape}")
    final_free = final == CellState.FREE
    if region is not None:
        final_free &= np.asarray(region, dtype=bool)
    total = int(final_free.sum())
    if total == 0:
        raise ValueError("the final map has no free cell: it cannot label snapshots")
    missing = final_free & (snapshot != CellState.FREE)
    count = int(missing.sum())
    fraction = count / total
    if fraction > rule.max_missing_fraction:
        return LabelDecision(NOT_EXPLORED, fraction, 0, "missing_fraction")
    if count == 0:
        return LabelDecision(EXPLORED, 0.0, 0, "identical")
    points = _downscaled_points(missing, rule)
    if len(points) == 0:
        return LabelDecision(EXPLORED, fraction, 0, "small_cluster")
    clusters = DBSCAN(eps=rule.eps, min_samples=rule.min_samples).fit_predict(points)
    sizes = np.bincount(clusters[clusters >= 0]) if np.any(clusters >= 0) else np.zeros(1, dtype=np.int64)
    largest = int(sizes.max())
    if largest > rule.min_cluster_points:
        return LabelDecision(NOT_EXPLORED, fraction, largest, "large_cluster")
    return LabelDecision(EXPLORED, fraction, largest, "small_cluster")


def _downscaled_points(missing: np.ndarray, rule: LabelRule) -> np.ndarray:
    """The (row, column) points of the boolean ``missing`` mask downscaled to ``rule.scale`` (``rule.downscale``)."""
    if rule.downscale == "any":
        small = cv2.resize(missing.astype(np.float32), None, fx=rule.scale, fy=rule.scale, interpolation=cv2.INTER_AREA)
        return np.argwhere(small > 0)
    size = (int(missing.shape[1] * rule.scale), int(missing.shape[0] * rule.scale))
    small = cv2.resize(missing.astype(np.uint8) * FREE_UNKNOWN_GREY_STEP, size, interpolation=cv2.INTER_LINEAR)
    return np.argwhere(small == FREE_UNKNOWN_GREY_STEP)


def rule_from_mapping(values: dict) -> LabelRule:
    """A ``LabelRule`` from a config mapping; an unknown key is a ``ConfigError`` naming it."""
    known = set(LabelRule.__dataclass_fields__)
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConfigError(f"labels.{unknown[0]} is not a label-rule option (known: {', '.join(sorted(known))})")
    return LabelRule(**values)
