"""Shared fixtures: the real bundled maps, the default registry and small hand-made grids."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from explorekit.engine.grid import CellState, OccupancyGrid
from explorekit.engine.maps import GroundTruthMap, load_map_server
from explorekit.plugins import default_registry
from explorekit_maps.sources import bundled_maps

REPO = Path(__file__).resolve().parent.parent
SMALL_MAP = "kth_50052751"
MAIN_MAP = "kth_50052750"


@pytest.fixture(scope="session")
def registry():
    return default_registry()


@pytest.fixture(scope="session")
def small_map() -> GroundTruthMap:
    return load_map_server(bundled_maps()[SMALL_MAP], SMALL_MAP)


@pytest.fixture(scope="session")
def main_map() -> GroundTruthMap:
    return load_map_server(bundled_maps()[MAIN_MAP], MAIN_MAP)


def grid_from_rows(rows: list[str], resolution: float = 0.1) -> OccupancyGrid:
    """'#' occupied, '.' free, '?' unknown."""
    table = {"#": CellState.OCCUPIED, ".": CellState.FREE, "?": CellState.UNKNOWN}
    data = np.array([[table[ch] for ch in row] for row in rows], dtype=np.int8)
    return OccupancyGrid(data, resolution)
