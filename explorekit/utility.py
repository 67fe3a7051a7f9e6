"""The frontier utility u(f) = α·IG(f) − (1−α)·dist(f) + β·S(f) shared by every strategy.

IG and dist are min-max normalised over the current frontiers (all-equal values normalise to 0);
S is used as the saliency provider gives it. Ties go to the nearer frontier, then the lower id,
so a choice never depends on floating-point noise or list order.
"""

from __future__ import annotations

import numpy as np

from explorekit.protocols import DecisionContext, Goal


def min_max(values: np.ndarray) -> np.ndarray:
    """Scale to [0, 1] over the given values; a constant vector maps to zeros."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return values
    low, high = float(values.min()), float(values.max())
    if high - low <= 1e-12 * max(1.0, abs(high)):
        return np.zeros_like(values)
    return (values - low) / (high - low)


def frontier_distances(ctx: DecisionContext) -> np.ndarray:
    """Path distance in metres from the robot to each frontier's centroid."""
    return np.array([ctx.distances_m[f.centroid_cell] for f in ctx.frontiers], dtype=np.float64)


def frontier_saliency(ctx: DecisionContext) -> np.ndarray:
    """S(f) at each frontier's centroid; zeros when there is no saliency map."""
    if ctx.saliency is None:
        return np.zeros(len(ctx.frontiers))
    return np.array([ctx.saliency.value_at_cell(*f.centroid_cell) for f in ctx.frontiers], dtype=np.float64)


def utilities(alpha: float, beta: float, ig: np.ndarray, dist: np.ndarray, s: np.ndarray) -> dict[str, np.ndarray]:
    """The weighted utility terms per frontier and their sum ``u``."""
    alpha_ig = alpha * min_max(ig)
    dist_term = (1.0 - alpha) * min_max(dist)
    beta_s = beta * np.asarray(s, dtype=np.float64)
    return {"alpha_ig": alpha_ig, "dist": dist_term, "beta_s": beta_s, "u": alpha_ig - dist_term + beta_s}


def select_by_utility(ctx: DecisionContext, alpha: float, beta: float, ig: np.ndarray) -> Goal | None:
    """The frontier of highest utility, with every term of its utility kept for the decision log."""
    if not ctx.frontiers:
        return None
    dist = frontier_distances(ctx)
    s = frontier_saliency(ctx)
    terms = utilities(alpha, beta, ig, dist, s)
    u = terms["u"]
    order = np.lexsort((np.arange(len(u)), dist, -u))
    best = int(order[0])
    frontier = ctx.frontiers[best]
    return Goal(
        frontier_id=frontier.id,
        cell=frontier.centroid_cell,
        utility=float(u[best]),
        terms={
            "alpha_ig": float(terms["alpha_ig"][best]),
            "dist": float(terms["dist"][best]),
            "beta_s": float(terms["beta_s"][best]),
            "ig": float(ig[best]),
            "dist_m": float(dist[best]),
            "s": float(s[best]),
        },
    )
