"""Which training images each step sees: a plain shuffle, or batches balanced within each episode.

Every episode of the data set holds early `not-explored` snapshots and late `explored` ones of one
building. With a plain shuffle the share of each label differs from building to building (a large
building gives many more `not-explored` snapshots), so anything that tells buildings apart, such as
the outline or the unknown padding of the centred square, also predicts the label, and a model can
learn the building instead of the exploration state. ``EpisodeBalancedSampler`` draws an episode, then
a label, then a snapshot of that episode with that label, so that every episode shows both labels
equally often and such cues carry no information about the label.

A data set combined from several sources (``training.combine``) has many more episodes of one source
than of another (184 published runs against 73 simulated episodes in ``datasets/mixed9c``), so drawing
episodes uniformly also fixes each source's share of the batches. ``source_weights`` sets those shares
instead.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping, Sequence

import numpy as np

from training.operating_point import row_sources


class EpisodeBalancedSampler:
    """Batches of indices drawn by episode, then by label within the episode, then by snapshot.

    ``late_weight`` > 0 tilts the draw among an episode's `not-explored` snapshots towards the last ones
    (weight ``exp(late_weight · coverage)``), where the two labels are hardest to tell apart.
    ``source_weights`` (source name → weight, every source of ``rows`` named) draws a source's episodes
    with that share of the batch, split equally among them; without it every episode is equally likely.
    """

    def __init__(self, rows: Sequence[dict[str, str]], labels: np.ndarray, late_weight: float = 0.0,
                 source_weights: Mapping[str, float] | None = None) -> None:
        if len(rows) != len(labels):
            raise ValueError(f"{len(rows)} manifest rows for {len(labels)} labels")
        if not len(rows):
            raise ValueError("no training image to sample from")
        groups: dict[tuple[str, str, str], dict[int, list[int]]] = defaultdict(lambda: defaultdict(list))
        for i, (row, source) in enumerate(zip(rows, row_sources(list(rows)), strict=True)):
            groups[(source, row["building"], row["run"])][int(labels[i])].append(i)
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
        self._cumulative = _episode_draws([source for source, _, _ in groups], source_weights)

    def batch(self, size: int, rng: np.random.Generator) -> np.ndarray:
        """``size`` image indices, drawn with replacement."""
        out = np.empty(size, dtype=np.int64)
        if self._cumulative is None:
            episodes = rng.integers(len(self._episodes), size=size)
        else:
            episodes = np.minimum(np.searchsorted(self._cumulative, rng.random(size), side="right"), len(self._episodes) - 1)
        for k, episode in enumerate(episodes):
            draws = self._episodes[episode]
            index, cumulative = draws[int(rng.integers(len(draws)))]
            out[k] = index[min(int(np.searchsorted(cumulative, rng.random(), side="right")), len(index) - 1)]
        return out


def _episode_draws(sources: list[str], source_weights: Mapping[str, float] | None) -> np.ndarray | None:
    """Cumulative draw probabilities of the episodes (``sources``: each one's source), None for uniform."""
    if source_weights is None:
        return None
    present = sorted(set(sources))
    unnamed = [name for name in present if name not in source_weights]
    absent = [name for name in source_weights if name not in present]
    if unnamed or absent:
        raise ValueError(f"source_weights={dict(source_weights)!r} must name exactly the training sources {present} "
                         f"(manifest column 'source'); unnamed: {unnamed}, not in the data: {absent}")
    if any(not np.isfinite(w) or w < 0 for w in source_weights.values()) or not sum(source_weights.values()) > 0:
        raise ValueError(f"source_weights={dict(source_weights)!r} must be finite, ≥ 0, and not all 0")
    counts = {name: sources.count(name) for name in present}
    weight = np.array([source_weights[name] / counts[name] for name in sources], dtype=np.float64)
    return np.cumsum(weight) / weight.sum()
