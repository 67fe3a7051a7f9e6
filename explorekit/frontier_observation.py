"""What a learned frontier-choice policy sees at one decision: the same arrays in the Gymnasium
environment (``explorekit.gym``) and in the ``policy`` strategy that runs a trained policy in
``explorekit run``, so a policy meets at run time exactly what it was trained on.

An observation holds
- ``map``: the known grid rendered as a grey image (uint8, 1 × S × S; 128 px, 10 m margin around the
  known cells). By default each pixel is a whole block of cells with its walls kept black
  (``explorekit.nn.block_render``, 0.8 ms on a 65 × 86 m floor); ``interpolation`` set to one of
  ``explorekit.nn.render``'s draws it that way instead (``walls``: the published 500 px image shrunk
  with its walls kept), at about six times the cost. ``include_map=False`` leaves it out for policies that read the features alone;
- ``frontiers``: one row per candidate slot, ``FEATURES`` = (IG in m², path distance in m, S(f),
  frontier length in m), zeros in empty slots;
- ``mask`` (``info["action_mask"]`` in the environment): 1 where a slot holds a frontier;
- ``pose``: the robot's x, y (m) and heading (rad).
The slots hold the ``max_frontiers`` nearest reachable frontiers by path distance, nearest first
(ties to the lower frontier id), so the action "slot i" names the same frontier in both places.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from explorekit.engine.grid import OccupancyGrid, Pose2D
from explorekit.nn.block_render import render_blocks
from explorekit.nn.render import INTERPOLATIONS, render_grid
from explorekit.validation import check_choice, check_range

if TYPE_CHECKING:
    from explorekit.engine.frontiers import Frontier

FEATURES: tuple[str, ...] = ("ig_m2", "dist_m", "s", "size_m")
MAP_RENDERS: tuple[str, ...] = ("blocks", *INTERPOLATIONS)


@dataclass(frozen=True)
class ObservationSettings:
    """How many frontier slots an observation has and how its map image is rendered."""

    max_frontiers: int = 32
    image_size: int = 128
    margin_m: float = 10.0
    interpolation: str = "blocks"
    include_map: bool = True

    def __post_init__(self) -> None:
        check_range("max_frontiers", self.max_frontiers, low=1, integer=True)
        check_range("image_size", self.image_size, low=8, high=1024, integer=True)
        check_range("margin_m", self.margin_m, low=0.0)
        check_choice("interpolation", self.interpolation, list(MAP_RENDERS))


def candidate_slots(dist_m: np.ndarray, max_frontiers: int) -> np.ndarray:
    """The frontier indices that fill the slots: the ``max_frontiers`` nearest, nearest first, ties to the lower index."""
    order = np.lexsort((np.arange(len(dist_m)), dist_m))
    return order[:max_frontiers]


def frontier_features(frontiers: list[Frontier], ig_cells: np.ndarray, dist_m: np.ndarray, s: np.ndarray,
                      resolution_m: float, slots: np.ndarray, max_frontiers: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``frontiers`` and ``mask`` arrays of an observation for the frontiers at ``slots``."""
    features = np.zeros((max_frontiers, len(FEATURES)), dtype=np.float32)
    mask = np.zeros(max_frontiers, dtype=np.int8)
    n = len(slots)
    if n:
        sizes = np.array([frontiers[i].size for i in slots], dtype=np.float64) * resolution_m
        features[:n] = np.column_stack([ig_cells[slots] * resolution_m ** 2, dist_m[slots], s[slots], sizes])
        mask[:n] = 1
    return features, mask


def map_image(known: OccupancyGrid, settings: ObservationSettings) -> np.ndarray:
    """The ``map`` array of an observation: ``known`` rendered by ``settings.interpolation``, 1 × S × S."""
    if settings.interpolation == "blocks":
        return render_blocks(known, settings.image_size, settings.margin_m).image[np.newaxis]
    rendered = render_grid(known, settings.image_size, margin_m=settings.margin_m, interpolation=settings.interpolation)  # type: ignore[arg-type]
    return rendered.image[np.newaxis].copy()


def pose_array(pose: Pose2D) -> np.ndarray:
    """The ``pose`` array of an observation, the heading wrapped to [−π, π]."""
    return np.array([pose.x, pose.y, math.remainder(pose.theta, math.tau)], dtype=np.float32)


def feature_bounds(grid: OccupancyGrid, max_frontiers: int) -> tuple[np.ndarray, np.ndarray]:
    """The least and greatest value of every feature on ``grid``: no IG above its area, no path or frontier
    longer than a walk through every cell, S in [0, 1] (``saliency.range``)."""
    rows, cols = grid.shape
    area = rows * cols * grid.resolution_m ** 2
    walk = rows * cols * grid.resolution_m * math.sqrt(2)
    high = np.array([area, walk, 1.0, walk], dtype=np.float32)
    return np.zeros((max_frontiers, len(FEATURES)), np.float32), np.tile(high, (max_frontiers, 1))


def pose_bounds(grid: OccupancyGrid) -> tuple[np.ndarray, np.ndarray]:
    """The least and greatest pose on ``grid``: x and y inside its extent, the heading in [−π, π]."""
    rows, cols = grid.shape
    x0, y0 = grid.origin.x, grid.origin.y
    low = np.array([x0, y0, -math.pi], dtype=np.float32)
    high = np.array([x0 + cols * grid.resolution_m, y0 + rows * grid.resolution_m, math.pi], dtype=np.float32)
    return low, high
