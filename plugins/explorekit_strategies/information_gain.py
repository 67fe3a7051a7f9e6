"""NF, IG and IG*: three ways to estimate the information gain of a frontier, and their α.

The core turns IG and α into the choice, u(f) = α·IG − (1−α)·dist + β·S (``explorekit.utility``).

- NF (α = 0): IG is not used, the nearest frontier wins (up to β·S).
- IG (α = 0.5): optimistic IG, the unknown cells a scan from the centroid would see if all
  unknown space were free (only known walls block it).
- IG* (α = 0.5): exact IG, the unknown cells a scan from the centroid would see on the ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from explorekit.engine.grid import OccupancyGrid
from explorekit.engine.sensing import count_visible_unknown
from explorekit.protocols import DecisionContext
from explorekit.validation import check_range


@dataclass
class GainConfig:
    """α weighs IG against distance; ``ig_beams`` is the beam count of the simulated IG scan."""

    alpha: float = 0.5
    ig_beams: int = 360

    def __post_init__(self) -> None:
        check_range("strategy.alpha", self.alpha, low=0.0, high=1.0)
        check_range("strategy.ig_beams", self.ig_beams, low=1, integer=True)


class VisibleUnknownGain:
    """IG = the unknown cells a simulated scan from the frontier centroid sees; subclasses say what blocks it."""

    name: ClassVar[str] = ""
    Config: ClassVar[type] = GainConfig

    def __init__(self, config: GainConfig) -> None:
        self.config = config
        self._stamp: np.ndarray | None = None
        self._stamp_id = 0

    @property
    def alpha(self) -> float:
        """The weight of IG against distance, from the strategy's config."""
        return self.config.alpha

    def blocking(self, ctx: DecisionContext) -> np.ndarray:
        """The cells that stop the simulated IG scan."""
        raise NotImplementedError

    def information_gain(self, ctx: DecisionContext) -> np.ndarray:
        """Unknown cells visible from each frontier centroid, with ``blocking`` cells stopping the beams
        (zeros when α = 0: the term does not count, so the scans are not cast)."""
        if self.config.alpha == 0.0:
            return np.zeros(len(ctx.frontiers))
        known: OccupancyGrid = ctx.known
        if self._stamp is None or self._stamp.shape != known.shape:
            self._stamp = np.zeros(known.shape, dtype=np.int64)
        blocking = self.blocking(ctx)
        unknown = known.unknown
        angles = np.linspace(-np.pi, np.pi, self.config.ig_beams, endpoint=False)
        max_range = ctx.lidar.range_m / known.resolution_m
        gains = np.empty(len(ctx.frontiers))
        for i, frontier in enumerate(ctx.frontiers):
            self._stamp_id += 1
            r, c = frontier.centroid_cell
            gains[i] = count_visible_unknown(blocking, unknown, r + 0.5, c + 0.5, angles, max_range, self._stamp, self._stamp_id)
        return gains


@dataclass
class NearestConfig(GainConfig):
    """NF's default: α = 0, distance alone (up to β·S)."""

    alpha: float = 0.0


class NearestFrontier(VisibleUnknownGain):
    """NF: the nearest frontier by path distance (α = 0)."""

    name: ClassVar[str] = "nf"
    Config: ClassVar[type] = NearestConfig

    def blocking(self, ctx: DecisionContext) -> np.ndarray:
        return ctx.known.occupied


class InformationGain(VisibleUnknownGain):
    """IG: optimistic information gain, unknown space assumed free (α = 0.5)."""

    name: ClassVar[str] = "ig"

    def blocking(self, ctx: DecisionContext) -> np.ndarray:
        return ctx.known.occupied


class OracleInformationGain(VisibleUnknownGain):
    """IG*: exact information gain on the ground-truth map, a perfect map predictor (α = 0.5)."""

    name: ClassVar[str] = "ig_star"

    def blocking(self, ctx: DecisionContext) -> np.ndarray:
        return ctx.ground_truth.occupied
