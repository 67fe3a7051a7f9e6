"""The frontier utility u(f) = α·IG(f) − (1−α)·dist(f) + β·S(f), applied by the core for every strategy.

A strategy gives what only it knows: its IG per frontier and its α (``protocols.Strategy``), or a
utility of its own that replaces α·IG − (1−α)·dist (``protocols.UtilityStrategy``). β·S(f) is
added here in both cases, so no strategy has to remember it. IG and dist are min-max normalised
over the current frontiers (all-equal values normalise to 0); S is used as the saliency provider
gives it. Ties go to the nearer frontier, then the lower id, so a choice never depends on
floating-point noise or list order.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from explorekit.protocols import DecisionContext, Goal, Strategy, UtilityStrategy
from explorekit.validation import ContractViolation

if TYPE_CHECKING:
    from explorekit.engine.frontiers import Frontier
    from explorekit.nn.saliency import SaliencyMap


def min_max(values: np.ndarray) -> np.ndarray:
    """Scale to [0, 1] over the given values; a constant vector maps to zeros."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return values
    low, high = float(values.min()), float(values.max())
    if high - low <= 1e-12 * max(1.0, abs(high)):
        return np.zeros_like(values)
    return (values - low) / (high - low)


def frontier_distances(frontiers: Sequence[Frontier], distances_m: np.ndarray) -> np.ndarray:
    """Path distance in metres from the robot to each frontier's centroid."""
    return np.array([distances_m[f.centroid_cell] for f in frontiers], dtype=np.float64)


def frontier_saliency(frontiers: Sequence[Frontier], saliency: SaliencyMap | None) -> np.ndarray:
    """S(f) at each frontier's centroid; zeros when there is no saliency map."""
    if saliency is None:
        return np.zeros(len(frontiers))
    return np.array([saliency.value_at_cell(*f.centroid_cell) for f in frontiers], dtype=np.float64)


def utilities(alpha: float, beta: float, ig: np.ndarray, dist: np.ndarray, s: np.ndarray) -> dict[str, np.ndarray]:
    """The weighted utility terms per frontier and their sum ``u``."""
    alpha_ig = alpha * min_max(ig)
    dist_term = (1.0 - alpha) * min_max(dist)
    beta_s = beta * np.asarray(s, dtype=np.float64)
    return {"alpha_ig": alpha_ig, "dist": dist_term, "beta_s": beta_s, "u": alpha_ig - dist_term + beta_s}


def own_utilities(own: np.ndarray, beta: float, s: np.ndarray) -> dict[str, np.ndarray]:
    """The terms of a strategy's own utility: itself, β·S and their sum ``u``."""
    beta_s = beta * np.asarray(s, dtype=np.float64)
    return {"utility": own, "beta_s": beta_s, "u": own + beta_s}


def is_scorable(strategy: object) -> bool:
    """Whether the core can score frontiers with ``strategy``: it has ``utility``, or ``information_gain`` and ``alpha``."""
    return isinstance(strategy, (UtilityStrategy, Strategy))


def per_frontier(values: Any, count: int, what: str) -> np.ndarray:
    """``values`` as a float64 vector of one finite number per frontier, or a ``ContractViolation`` saying why not."""
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ContractViolation("strategy.per_frontier",
                                f"returned {what} of type {type(values).__name__}, expected one number per frontier") from None
    if array.shape != (count,):
        raise ContractViolation("strategy.per_frontier",
                                f"returned {what} of shape {array.shape} for {count} frontiers, expected ({count},)")
    if not np.all(np.isfinite(array)):
        raise ContractViolation("strategy.finite", f"returned a non-finite {what}: {array[~np.isfinite(array)][:3].tolist()}")
    return array


def checked_alpha(alpha: Any) -> float:
    """A strategy's α as a float in [0, 1], or a ``ContractViolation``."""
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float, np.floating, np.integer)):
        raise ContractViolation("strategy.alpha", f"has alpha {alpha!r} of type {type(alpha).__name__}, expected a number in [0, 1]")
    if not (math.isfinite(alpha) and 0.0 <= alpha <= 1.0):
        raise ContractViolation("strategy.alpha", f"has alpha {alpha!r}, expected a number in [0, 1]")
    return float(alpha)


def utility_terms(strategy: Strategy | UtilityStrategy, ctx: DecisionContext, beta: float,
                  dist: np.ndarray, s: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The weighted terms (with their sum ``u``) and the raw values of every frontier's utility."""
    count = len(ctx.frontiers)
    if isinstance(strategy, UtilityStrategy):
        own = per_frontier(strategy.utility(ctx), count, "utility")
        return own_utilities(own, beta, s), {"dist_m": dist, "s": s}
    alpha = checked_alpha(strategy.alpha)
    ig = per_frontier(strategy.information_gain(ctx), count, "information_gain")
    return utilities(alpha, beta, ig, dist, s), {"ig": ig, "dist_m": dist, "s": s}


def best_index(u: np.ndarray, dist: np.ndarray) -> int:
    """The index of the highest utility; ties to the nearer frontier, then the lower index."""
    return int(np.lexsort((np.arange(len(u)), dist, -u))[0])


@dataclass(frozen=True)
class FrontierScores:
    """Every frontier's utility under a strategy and β: the sum ``u``, its weighted terms, the raw values
    and the path distances in metres (the tie-break), in the order of the frontiers."""

    u: np.ndarray
    weighted: dict[str, np.ndarray]
    raw: dict[str, np.ndarray]
    dist_m: np.ndarray

    @property
    def best(self) -> int:
        """The index the core chooses: the highest u(f), ties to the nearer frontier, then the lower index."""
        return best_index(self.u, self.dist_m)

    def goal(self, frontiers: Sequence[Frontier], index: int) -> Goal:
        """The goal of frontier ``index``, with every term of its utility kept for the decision log."""
        frontier = frontiers[index]
        terms = {key: float(values[index]) for key, values in (self.weighted | self.raw).items()}
        return Goal(frontier_id=frontier.id, cell=frontier.centroid_cell, utility=float(self.u[index]), terms=terms)


def score_frontiers(strategy: Strategy | UtilityStrategy, ctx: DecisionContext, beta: float) -> FrontierScores:
    """u(f) of every frontier of ``ctx`` under ``strategy`` and ``beta``, with its terms.

    Raises ``ContractViolation`` when the strategy's α, IG or utility cannot be used.
    """
    dist = frontier_distances(ctx.frontiers, ctx.distances_m)
    s = frontier_saliency(ctx.frontiers, ctx.saliency)
    weighted, raw = utility_terms(strategy, ctx, beta, dist, s)
    return FrontierScores(weighted.pop("u"), weighted, raw, dist)


def choose(strategy: Strategy | UtilityStrategy, ctx: DecisionContext, beta: float) -> Goal | None:
    """The frontier of highest u(f) under ``strategy`` and ``beta``, with every term of its utility kept
    for the decision log; ``None`` when there is no frontier.

    Raises ``ContractViolation`` when the strategy's α, IG or utility cannot be used.
    """
    if not ctx.frontiers:
        return None
    scores = score_frontiers(strategy, ctx, beta)
    return scores.goal(ctx.frontiers, scores.best)
