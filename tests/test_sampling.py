"""Episode-balanced sampling: each episode shows both labels equally often, whatever its own label ratio."""

import numpy as np
import pytest

from training.sampling import EpisodeBalancedSampler


def _episode(building: str, not_explored: int, explored: int) -> tuple[list[dict[str, str]], list[int]]:
    n = not_explored + explored
    rows = [{"building": building, "run": "0", "coverage": f"{(i + 1) / n:.4f}"} for i in range(n)]
    return rows, [0] * not_explored + [1] * explored


def _data(*episodes):
    rows, labels = [], []
    for building, not_explored, explored in episodes:
        r, lab = _episode(building, not_explored, explored)
        rows += r
        labels += lab
    return rows, np.array(labels)


def test_every_episode_gives_both_labels_equally_often():
    rows, labels = _data(("large", 90, 10), ("small", 5, 15))
    drawn = EpisodeBalancedSampler(rows, labels).batch(40_000, np.random.default_rng(0))
    buildings = np.array([rows[i]["building"] for i in drawn])
    for building in ("large", "small"):
        mine = labels[drawn[buildings == building]]
        assert abs(mine.mean() - 0.5) < 0.02, building
        assert abs(len(mine) / len(drawn) - 0.5) < 0.02


def test_late_weight_favours_the_last_not_explored_snapshots():
    rows, labels = _data(("a", 50, 10))
    coverage = np.array([float(r["coverage"]) for r in rows])

    def mean_not_explored_coverage(late_weight: float) -> float:
        drawn = EpisodeBalancedSampler(rows, labels, late_weight).batch(20_000, np.random.default_rng(1))
        return float(coverage[drawn[labels[drawn] == 0]].mean())

    plain, tilted = mean_not_explored_coverage(0.0), mean_not_explored_coverage(20.0)
    assert plain == pytest.approx(coverage[:50].mean(), abs=0.01)
    assert tilted > coverage[:50].max() - 0.1 > plain


def test_an_episode_with_one_label_is_drawn_with_it_and_batches_are_seeded():
    rows, labels = _data(("both", 3, 3), ("only_explored", 0, 4))
    sampler = EpisodeBalancedSampler(rows, labels)
    drawn = sampler.batch(1000, np.random.default_rng(2))
    assert set(labels[drawn[drawn >= 6]]) == {1}
    assert np.array_equal(drawn, sampler.batch(1000, np.random.default_rng(2)))
    with pytest.raises(ValueError, match="3 manifest rows for 2 labels"):
        EpisodeBalancedSampler(rows[:3], labels[:2])


def test_source_weights_set_each_sources_share_of_the_batches():
    rows, labels = _data(*((f"pub{i}", 4, 2) for i in range(9)), ("sim0", 5, 5))
    for row in rows:
        row["source"] = "sim9c" if row["building"].startswith("sim") else "published"
    sim = np.array([row["source"] == "sim9c" for row in rows])
    uniform = EpisodeBalancedSampler(rows, labels).batch(20_000, np.random.default_rng(3))
    weighted = EpisodeBalancedSampler(rows, labels, source_weights={"published": 1.0, "sim9c": 3.0}).batch(20_000, np.random.default_rng(3))
    assert sim[uniform].mean() == pytest.approx(0.1, abs=0.01)
    assert sim[weighted].mean() == pytest.approx(0.75, abs=0.01)
    assert abs(labels[weighted[sim[weighted]]].mean() - 0.5) < 0.02
    with pytest.raises(ValueError, match=r"unnamed: \['sim9c'\]"):
        EpisodeBalancedSampler(rows, labels, source_weights={"published": 1.0})
    with pytest.raises(ValueError, match=r"not in the data: \['kth'\]"):
        EpisodeBalancedSampler(rows, labels, source_weights={"published": 1.0, "sim9c": 1.0, "kth": 1.0})
    with pytest.raises(ValueError, match="not all 0"):
        EpisodeBalancedSampler(rows, labels, source_weights={"published": 0.0, "sim9c": 0.0})
