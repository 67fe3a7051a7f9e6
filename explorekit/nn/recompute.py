"""When a learned reading of the known map is due again: the cadence the classifier's users share.

The ``cnn`` criterion and the classifier-based saliency providers read the same network on the same
map, and one forward pass serves both (the saliency map carries P(explored)). Each keeps its own
``RecomputeGate``; given the same options they open on the same decisions, so skipping a pass saves
it for both. A map that changed little since the last pass reads the same: ``fraction`` skips the
pass until more than that share of the known cells changed (0, the paper: every decision).
"""

from __future__ import annotations

import numpy as np

from explorekit.engine.grid import UNKNOWN, OccupancyGrid
from explorekit.validation import check_range


def check_pacing(who: str, every_k: int, fraction: float) -> None:
    """A named ``ConfigError`` for an ``every_k`` below 1 or a ``recompute_fraction`` outside [0, 1]."""
    check_range(f"{who}.every_k", every_k, low=1, integer=True)
    check_range(f"{who}.recompute_fraction", fraction, low=0.0, high=1.0)


class RecomputeGate:
    """Opens on the first call, then on every ``every_k``-th call that finds more than ``fraction`` of the map changed.

    ``who`` names the config section in errors (``saliency``, ``termination.cnn``).
    """

    def __init__(self, who: str, every_k: int = 1, fraction: float = 0.0) -> None:
        check_pacing(who, every_k, fraction)
        self.every_k = every_k
        self.fraction = fraction
        self._calls = 0
        self._reference: np.ndarray | None = None
        self._opened = False

    def due(self, known: OccupancyGrid) -> bool:
        """Whether ``known`` needs a fresh reading at this call; counts the call."""
        call, self._calls = self._calls, self._calls + 1
        if not self._opened:
            return True
        return call % self.every_k == 0 and (self.fraction == 0 or self.changed_fraction(known) > self.fraction)

    def mark(self, known: OccupancyGrid) -> None:
        """Record that ``known`` was read now: later changes are measured from it."""
        self._opened = True
        if self.fraction > 0:
            self._reference = known.data.copy()

    def changed_fraction(self, known: OccupancyGrid) -> float:
        """The share of known cells (then or now, whichever are more) whose state differs since the last reading.

        1 when there was no reading yet, or the grid changed shape.
        """
        reference = self._reference
        if reference is None or reference.shape != known.shape:
            return 1.0
        cells = max(int(np.count_nonzero(reference != UNKNOWN)), int(np.count_nonzero(known.data != UNKNOWN)), 1)
        return float(np.count_nonzero(known.data != reference)) / cells
