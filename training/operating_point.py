"""The classifier's operating point: how sure it must be before it calls a map `explored`.

Calling an unexplored map `explored` stops a robot early; the opposite only costs travel. Episode-balanced
batches (``training.sampling``) also train the network under a 50/50 label prior that the maps it meets
do not have. So training picks, on the validation split, the lowest P(explored) threshold whose
false-explored rate there stays within a bound, and folds it into the head's bias. A validation split
drawn from several data sets (``training.combine``) must hold the bound on each of them: the union's
threshold would let the source with the most confident not-explored maps through. Every consumer
then keeps deciding at P(explored) ≥ 0.5 (the ``cnn`` criterion, the saliency providers, evaluation)
and agrees with the others.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from explorekit.nn.model import EXPLORED, NOT_EXPLORED


def lowest_threshold(labels: np.ndarray, scores: np.ndarray, max_false_explored: float) -> float:
    """The lowest threshold on ``scores`` (any increasing function of P(explored), e.g. logit margins) at
    which the share of not-explored maps scoring ≥ it is at most ``max_false_explored``.

    It lies midway between the highest not-explored score that must be excluded and the next higher
    score (one unit above it when there is none), so float rounding on either side cannot flip a map.
    """
    labels, scores = np.asarray(labels), np.asarray(scores, dtype=np.float64)
    negatives = np.sort(scores[labels == NOT_EXPLORED])[::-1]
    if len(negatives) == 0 or not np.any(labels == EXPLORED):
        raise ValueError("an operating point needs validation maps of both classes")
    allowed = int(math.floor(max_false_explored * len(negatives) + 1e-9))
    if allowed >= len(negatives):
        return float(scores.min()) - 1.0
    bound = negatives[allowed]
    above = scores[scores > bound]
    return float((bound + above.min()) / 2) if len(above) else float(bound) + 1.0


def row_sources(rows: list[dict[str, str]]) -> list[str]:
    """Each manifest row's source (``training.combine``'s ``source`` column; ``all`` for a data set without one)."""
    return [row.get("source") or "all" for row in rows]


def strictest_threshold(
    labels: np.ndarray, scores: np.ndarray, sources: list[str], max_false_explored: float
) -> tuple[float, dict[str, float]]:
    """The lowest threshold that keeps every source's false-explored share within ``max_false_explored``,
    and each source's own threshold.

    That is the highest of the per-source thresholds (``lowest_threshold``). A source without maps of
    both classes cannot set one and is left out; at least one source must have both.
    """
    labels, scores, groups = np.asarray(labels), np.asarray(scores, dtype=np.float64), np.asarray(sources)
    per_source = {}
    for source in dict.fromkeys(sources):
        mask = groups == source
        if len(set(labels[mask].tolist())) == 2:
            per_source[source] = lowest_threshold(labels[mask], scores[mask], max_false_explored)
    if not per_source:
        raise ValueError(f"an operating point needs validation maps of both classes in at least one source, "
                         f"sources: {sorted(set(sources))}")
    return max(per_source.values()), per_source


def fold_margin(model: torch.nn.Module, margin: float) -> None:
    """Shift the 2-class head's `explored` bias so that P(explored) ≥ 0.5 means the old z₁ − z₀ ≥ ``margin``.

    Softmax over two logits gives P(explored) = σ(z₁ − z₀), so subtracting ``margin`` from z₁ moves the
    decision boundary exactly there (a probability threshold t is the margin logit(t)). Working on
    logits keeps saturated probabilities (1.0 in float32) apart.
    """
    head = model.classifier[-1]
    with torch.no_grad():
        head.bias[EXPLORED] -= margin
