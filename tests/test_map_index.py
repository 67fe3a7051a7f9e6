"""The incremental frontier and traversable masks equal a full recomputation, at every decision of real episodes."""

import numpy as np
import pytest

from conftest import grid_from_rows
from explorekit.config import compose
from explorekit.engine import map_index
from explorekit.engine.frontiers import detect_frontiers
from explorekit.engine.maps import traversable_mask
from explorekit.runner import run_episode


def _checked_frontiers(checks):
    incremental = map_index.MapIndex.frontiers

    def frontiers(self, min_size_cells=1):
        got = incremental(self, min_size_cells)
        expected = detect_frontiers(self.known, min_size_cells)
        assert np.array_equal(self.clear, traversable_mask(self.known, self.robot_radius_m))
        assert [(f.id, f.centroid_cell, f.size) for f in got] == [(f.id, f.centroid_cell, f.size) for f in expected]
        assert all(np.array_equal(a.cells, b.cells) for a, b in zip(got, expected))
        checks.append(len(got))
        return got

    return frontiers


@pytest.mark.parametrize("overrides", [
    ["map=kth_50052751", "simulator.lidar.noise_sigma_m=0.05", "simulator.lidar.dropout=0.1"],
    ["map=procedural", "map.seed=3", "strategy=ig", "simulator.max_time_s=600"],
])
def test_incremental_masks_and_chains_equal_full_recomputation_at_every_decision(overrides, tmp_path, monkeypatch):
    checks: list[int] = []
    monkeypatch.setattr(map_index.MapIndex, "frontiers", _checked_frontiers(checks))
    result = run_episode(compose([*overrides, "tracking=none", "runner.progress=false"]), tmp_path)
    assert result.status != "failed", result.reason
    assert len(checks) == result.decisions + (result.status == "frontiers_exhausted")
    assert max(checks) > 1


def test_chains_are_labelled_over_frontier_cells_like_detect_frontiers():
    grid = grid_from_rows([
        "??........",
        "??........",
        "..........",
        "......?...",
        "........#?",
        "..........",
    ])
    index = map_index.MapIndex(grid, 0.0)
    for min_size in (1, 3):
        got, expected = index.frontiers(min_size), detect_frontiers(grid, min_size)
        assert [(f.centroid_cell, f.size) for f in got] == [(f.centroid_cell, f.size) for f in expected]


def test_only_marked_windows_are_recomputed():
    grid = grid_from_rows(["??????", "......", "......"])
    index = map_index.MapIndex(grid, 0.0)
    grid.data[0, :3] = 0
    index.refresh()
    assert index.frontier[1, 0]
    index.mark((slice(0, 1), slice(0, 3)))
    index.refresh()
    assert np.array_equal(index.frontier, map_index.frontier_mask(grid))
    assert np.array_equal(index.clear, traversable_mask(grid, 0.0))
