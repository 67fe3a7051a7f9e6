"""The auto-labelling rule on hand-made snapshot/final pairs: every branch, and configurable thresholds."""

from __future__ import annotations

import numpy as np
import pytest

from explorekit.engine.grid import CellState
from explorekit.nn.model import EXPLORED, NOT_EXPLORED
from explorekit.validation import ConfigError
from training.labels import LABEL_RULE_VERSION, LabelRule, label_snapshot, rule_from_mapping

FREE, UNKNOWN, OCC = int(CellState.FREE), int(CellState.UNKNOWN), int(CellState.OCCUPIED)


@pytest.fixture()
def final() -> np.ndarray:
    """A 400×400 building: free inside a one-cell wall."""
    grid = np.full((400, 400), FREE, dtype=np.int8)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = OCC
    return grid


def test_identical_map_is_explored(final):
    decision = label_snapshot(final.copy(), final)
    assert (decision.label, decision.branch, decision.missing_fraction) == (EXPLORED, "identical", 0.0)


def test_more_than_two_percent_missing_is_not_explored(final):
    snapshot = final.copy()
    snapshot[1:120, 1:120] = UNKNOWN  # ~9% of the free cells
    decision = label_snapshot(snapshot, final)
    assert (decision.label, decision.branch) == (NOT_EXPLORED, "missing_fraction")
    assert decision.missing_fraction > 0.02


def test_scattered_small_gaps_are_explored(final):
    snapshot = final.copy()
    for r in range(20, 380, 60):  # six 8×8 corners and specks, far apart: < 2% and no big cluster
        snapshot[r : r + 8, 20:28] = UNKNOWN
    decision = label_snapshot(snapshot, final)
    assert (decision.label, decision.branch) == (EXPLORED, "small_cluster")
    assert decision.missing_fraction < 0.02
    assert decision.largest_cluster <= 60


def test_one_missing_room_under_two_percent_is_not_explored(final):
    snapshot = final.copy()
    snapshot[200:250, 200:250] = UNKNOWN  # 2500 cells = 1.6%, but one compact room
    decision = label_snapshot(snapshot, final)
    assert decision.missing_fraction < 0.02
    assert (decision.label, decision.branch) == (NOT_EXPLORED, "large_cluster")
    assert decision.largest_cluster > 60


def test_thresholds_are_configurable(final):
    snapshot = final.copy()
    snapshot[200:250, 200:250] = UNKNOWN
    loose = LabelRule(min_cluster_points=500)
    assert label_snapshot(snapshot, final, loose).label == EXPLORED
    strict = LabelRule(max_missing_fraction=0.01)
    assert label_snapshot(snapshot, final, strict).branch == "missing_fraction"
    assert LabelRule().version == LABEL_RULE_VERSION
    assert loose.version != LABEL_RULE_VERSION and "cluster=500" in loose.version


def test_bad_rules_and_inputs_name_the_problem(final):
    with pytest.raises(ConfigError, match="labels.scale"):
        LabelRule(scale=0.0)
    with pytest.raises(ConfigError, match="labels.radius"):
        rule_from_mapping({"radius": 3})
    with pytest.raises(ValueError, match="one shape"):
        label_snapshot(final[:10], final)
    with pytest.raises(ValueError, match="no free cell"):
        label_snapshot(final, np.full_like(final, UNKNOWN))


def test_free_space_outside_the_region_is_ignored(final):
    final_with_streak = final.copy()
    final_with_streak[:, 300:] = FREE  # seen only at the end, e.g. through a window
    snapshot = final.copy()
    snapshot[:, 300:] = UNKNOWN
    region = np.zeros(final.shape, dtype=bool)
    region[:, :300] = True
    assert label_snapshot(snapshot, final_with_streak).label == NOT_EXPLORED
    assert label_snapshot(snapshot, final_with_streak, region=region).branch == "identical"
    with pytest.raises(ValueError, match="label region"):
        label_snapshot(snapshot, final, region=region[:5])


def test_the_linear_downscale_counts_solid_gaps_and_drops_slivers(final):
    """Six unseen one-cell slivers (1.1 % of the free cells, within one DBSCAN reach): the `any`
    downscale grows each into a line of whole pixels and calls the map not-explored; the published code's
    bilinear read drops them. A compact unseen room is not-explored either way."""
    slivers = final.copy()
    for c in range(100, 214, 19):
        slivers[50:350, c] = UNKNOWN
    linear = LabelRule(downscale="linear")
    assert label_snapshot(slivers, final).missing_fraction < 0.02
    assert (label_snapshot(slivers, final).label, label_snapshot(slivers, final).branch) == (NOT_EXPLORED, "large_cluster")
    assert label_snapshot(slivers, final, linear).label == EXPLORED
    # a sampled pixel needs solid gaps: on an 800-cell floor a 100 × 100 room (1.6 %) is 15 × 15 points
    floor = np.pad(final[1:-1, 1:-1], 200, mode="edge")
    floor[0, :] = floor[-1, :] = floor[:, 0] = floor[:, -1] = OCC
    room = floor.copy()
    room[303:403, 303:403] = UNKNOWN
    decision = label_snapshot(room, floor, linear)
    assert decision.missing_fraction < 0.02
    assert (decision.label, decision.branch, decision.largest_cluster) == (NOT_EXPLORED, "large_cluster", 225)
    assert label_snapshot(room, floor).largest_cluster > 225
    assert linear.version == f"{LABEL_RULE_VERSION}(downscale=linear)"
    assert "downscale=linear" in LabelRule(downscale="linear", min_cluster_points=500).version
    with pytest.raises(ConfigError, match="labels.downscale='nearest' must be one of 'any', 'linear'"):
        LabelRule(downscale="nearest")
