"""Which training images each step sees: a plain shuffle, or batches balanced within each episode.

Every episode of the data set holds early `not-explored` snapshots and late `explored` ones of one
building. With a plain shuffle the share of each label differs from building to building (a large
building gives many more `not-explored` snapshots), so anything that tells buildings apart, such as
the outline or the unknown padding of the centred square, also predicts the label, and a model can
learn the building instead of the exploration state. ``EpisodeBalancedSampler`` draws an episode, then
a label, then a snapshot of that episode with that label, so that every episode shows both labels
equally often and such cues carry no information about the label.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

import numpy as np


class EpisodeBalancedSampler:
    """Batches of indices drawn by episode, then by label within the episode, then by snapshot.

    ``late_weight`` > 0 tilts the draw among an episode's `not-explored` snapshots towards the last ones
    (weight ``exp(late_weight · coverage)``), where the two labels are hardest to tell apart.
    """

    def __init__(self, rows: Sequence[dict[str, str]], labels: np.ndarray, late_weight: float = 0.0) -> None:
        if len(rows) != len(labels):
            raise ValueError(f"{len(rows)} manifest rows for {len(labels)} labels")
        if not len(rows):
            raise ValueError("no training image to sample from")
        groups: dict[tuple[str, str], dict[int, list[int]]] = defaultdict(lambda: defaultdict(list))
        for i, row in enumerate(rows):
            groups[(row["building"], row["run"])][int(labels[i])].append(i)
        coverage = np.array([float(row["coverage"]) for row in rows])
        # per episode, per label present: (image indices, cumulative draw probabilities)
        self._episodes: list[list[tuple[np.ndarray, np.ndarray]]] = []
        for by_label in groups.values():
            draws = []
            for label, members in sorted(by_label.items()):
                index = np.array(members)
                weight = np.exp(late_weight * coverage[index]) if label == 0 else np.ones(len(index))
                draws.append((index, np.cumsum(weight) / weight.sum()))
            self._episodes.append(draws)

    def batch(self, size: int, rng: np.random.Generator) -> np.ndarray:
        """``size`` image indices, drawn with replacement."""
        out = np.empty(size, dtype=np.int64)
        for k, episode in enumerate(rng.integers(len(self._episodes), size=size)):
            draws = self._episodes[episode]
            index, cumulative = draws[int(rng.integers(len(draws)))]
            out[k] = index[min(int(np.searchsorted(cumulative, rng.random(), side="right")), len(index) - 1)]
        return out
