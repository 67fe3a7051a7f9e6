"""Coverage curves and the paper's figures of merit: A_x, T̄ and path length."""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from explorekit.engine.grid import FREE

A_LEVELS: tuple[int, ...] = (30, 50, 70, 90, 95, 99)


@dataclass(frozen=True, eq=False)
class CoverageCurve:
    """Coverage A(t) sampled after every scan: simulated time, distance travelled and covered fraction."""

    time_s: np.ndarray
    distance_m: np.ndarray
    coverage: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.time_s)
        if len(self.distance_m) != n or len(self.coverage) != n:
            raise ValueError("CoverageCurve arrays must have equal lengths")
        if n and np.any(np.diff(self.time_s) < 0):
            raise ValueError("CoverageCurve.time_s must be non-decreasing")

    def a_x(self, x: float) -> float | None:
        """The first time at which coverage reaches ``x`` percent, or None if it never does."""
        reached = np.nonzero(self.coverage >= x / 100.0 - 1e-12)[0]
        return float(self.time_s[reached[0]]) if reached.size else None

    def a_table(self, levels: tuple[int, ...] = A_LEVELS) -> dict[str, float | None]:
        """``{"A_30": t, …}`` for the paper's levels."""
        return {f"A_{x}": self.a_x(x) for x in levels}

    @property
    def final_coverage(self) -> float:
        return float(self.coverage[-1]) if len(self.coverage) else 0.0


class CurveRecorder:
    """Collects curve samples during a run; ``curve()`` freezes them."""

    def __init__(self) -> None:
        self._time: list[float] = []
        self._distance: list[float] = []
        self._coverage: list[float] = []

    def record(self, time_s: float, distance_m: float, coverage: float) -> None:
        self._time.append(time_s)
        self._distance.append(distance_m)
        self._coverage.append(coverage)

    @property
    def last_coverage(self) -> float:
        return self._coverage[-1] if self._coverage else 0.0

    def curve(self) -> CoverageCurve:
        return CoverageCurve(np.array(self._time), np.array(self._distance), np.array(self._coverage))


def coverage(known_free: np.ndarray, reachable: np.ndarray, reachable_cells: int) -> float:
    """Known free ∩ reachable, as a fraction of the reachable area."""
    if reachable_cells == 0:
        return 0.0
    return float(np.count_nonzero(known_free & reachable)) / reachable_cells


class CoverageTracker:
    """Covered cells (known free ∩ reachable), updated over the window each scan may have changed.

    A noisy scan may turn a free cell occupied, so coverage can also go down.
    """

    def __init__(self, reachable: np.ndarray) -> None:
        self.reachable = np.asarray(reachable, dtype=bool)
        self.covered_mask = np.zeros_like(self.reachable)
        self.covered = 0
        self.total = int(self.reachable.sum())

    def update(self, known: np.ndarray, window: tuple[slice, slice]) -> float:
        """Recount the covered cells of ``known`` (the grid's cell states) inside ``window``; the fraction."""
        r0, r1, _ = window[0].indices(known.shape[0])
        c0, c1, _ = window[1].indices(known.shape[1])
        self.covered += _recount(known, self.reachable, self.covered_mask, r0, r1, c0, c1)
        return self.covered / self.total if self.total else 0.0


@numba.njit(cache=True, nogil=True)
def _recount(known, reachable, covered, r0, r1, c0, c1):  # pragma: no cover - compiled
    """Set ``covered`` to known free ∩ reachable on [r0:r1, c0:c1]; the change in its count."""
    delta = 0
    for r in range(r0, r1):
        for c in range(c0, c1):
            now = known[r, c] == FREE and reachable[r, c]
            if now != covered[r, c]:
                covered[r, c] = now
                delta += 1 if now else -1
    return delta
