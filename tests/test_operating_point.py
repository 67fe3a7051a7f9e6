"""The operating point: the val threshold for a false-explored bound, folded into the head's bias."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cnn_fixtures import kth_grid, make_checkpoint, partially_known
from explorekit.nn.model import load_checkpoint
from explorekit.nn.render import render_grid
from training.operating_point import fold_margin, lowest_threshold, strictest_threshold


def test_lowest_threshold_keeps_the_false_explored_share_within_the_bound() -> None:
    labels = np.array([0] * 10 + [1] * 5)
    p = np.array([0.1, 0.2, 0.3, 0.35, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9] + [0.45, 0.65, 0.85, 0.95, 0.99])
    assert lowest_threshold(labels, p, 0.0) == pytest.approx(0.925)  # between 0.9 (not explored) and 0.95
    assert lowest_threshold(labels, p, 0.1) == pytest.approx(0.825)  # one of ten (0.9) may pass: between 0.8 and 0.85
    assert lowest_threshold(labels, p, 0.25) == pytest.approx(0.75)  # two of ten (0.8, 0.9) may pass; at 0.7 a third would
    assert lowest_threshold(labels, p, 1.0) < p.min()
    assert lowest_threshold(np.array([0, 0, 1]), np.array([2.0, 2.0, 2.0]), 0.0) == 3.0  # no score above: one unit up
    for bound in (0.0, 0.1, 0.2, 0.3, 0.5, 1.0):
        t = lowest_threshold(labels, p, bound)
        assert np.sum((p >= t) & (labels == 0)) <= bound * 10
        lower = p[p < t]
        if len(lower):
            assert np.sum((p >= lower.max()) & (labels == 0)) > bound * 10


def test_lowest_threshold_needs_both_classes() -> None:
    with pytest.raises(ValueError, match="both classes"):
        lowest_threshold(np.zeros(4, dtype=int), np.linspace(0, 1, 4), 0.05)


def test_strictest_threshold_holds_the_bound_on_every_source() -> None:
    # "sim" has a confident not-explored map (0.9) that the union's threshold would let through.
    labels = np.array([0, 0, 0, 1, 1] + [0] * 9 + [1] * 3)
    p = np.array([0.1, 0.5, 0.9, 0.95, 0.97] + [0.1] * 9 + [0.6, 0.7, 0.8])
    sources = ["sim"] * 5 + ["published"] * 12
    union = lowest_threshold(labels, p, 0.1)
    assert np.sum((p[:5] >= union) & (labels[:5] == 0)) == 1  # a third of sim's not-explored maps pass
    threshold, per_source = strictest_threshold(labels, p, sources, 0.1)
    assert per_source == {"sim": pytest.approx(0.925), "published": pytest.approx(0.35)}
    assert threshold == per_source["sim"]
    for name in ("sim", "published"):
        mask = np.array(sources) == name
        assert np.sum((p[mask] >= threshold) & (labels[mask] == 0)) <= 0.1 * np.sum(labels[mask] == 0)


def test_strictest_threshold_skips_a_one_class_source_and_needs_one_with_both() -> None:
    labels, p = np.array([0, 1, 0, 0]), np.array([0.2, 0.8, 0.99, 0.98])
    threshold, per_source = strictest_threshold(labels, p, ["a", "a", "b", "b"], 0.0)
    assert per_source == {"a": pytest.approx(0.5)} and threshold == pytest.approx(0.5)
    with pytest.raises(ValueError, match="at least one source"):
        strictest_threshold(np.zeros(3, dtype=int), np.ones(3), ["a", "b", "b"], 0.0)


def test_folded_margin_moves_the_decision_exactly_there(tmp_path) -> None:
    classifier = load_checkpoint(make_checkpoint(tmp_path / "b1.pt", input_size=128, head_weight_scale=0.01))
    grid = kth_grid()
    images = [render_grid(partially_known(grid, radius_m=r), 128).image for r in (8.0, 15.0, 25.0, 40.0, 80.0)]
    before = np.array([classifier.p_explored(image) for image in images])
    threshold = float(np.mean(np.sort(before)[2:4]))  # between two maps, clear of rounding
    margin = float(np.log(threshold / (1 - threshold)))
    fold_margin(classifier.module, margin)
    after = np.array([classifier.p_explored(image) for image in images])
    assert np.array_equal(after >= 0.5, before >= threshold)
    torch.testing.assert_close(torch.tensor(after), torch.sigmoid(torch.logit(torch.tensor(before)) - margin), atol=1e-5, rtol=0)
