import numpy as np

from conftest import grid_from_rows
from explorekit.frontiers import detect_frontiers, frontier_mask, snap_to_reachable


def test_frontier_cells_are_free_cells_8_adjacent_to_unknown():
    grid = grid_from_rows([
        "?????",
        "?....",
        "?....",
        "#....",
    ])
    mask = frontier_mask(grid)
    expected = np.array([
        [0, 0, 0, 0, 0],
        [0, 1, 1, 1, 1],
        [0, 1, 0, 0, 0],
        [0, 1, 0, 0, 0],
    ], dtype=bool)
    assert np.array_equal(mask, expected)


def test_chains_are_8_connected_and_short_chains_dropped():
    grid = grid_from_rows([
        "??........",
        "??........",
        "..........",
        "..........",
        "........#?",
        "..........",
    ])
    chains = detect_frontiers(grid, min_size_cells=1)
    sizes = sorted(f.size for f in chains)
    # the 2x2 unknown block gives one chain; the wall splits the cells around the lone unknown cell in two
    assert sizes == [2, 2, 5]
    assert [f.size for f in detect_frontiers(grid, min_size_cells=3)] == [5]
    for f in chains:
        assert tuple(f.centroid_cell) in {tuple(c) for c in f.cells.tolist()}


def test_no_frontier_in_a_fully_known_map():
    grid = grid_from_rows(["#####", "#...#", "#####"])
    assert detect_frontiers(grid) == []


def test_snap_moves_the_centroid_to_the_nearest_reachable_cell():
    grid = grid_from_rows([
        "??????????",
        "..........",
        "..........",
        "..........",
    ])
    (frontier,) = detect_frontiers(grid)
    reachable = np.zeros(grid.shape, dtype=bool)
    reachable[3, 0] = True
    reachable[3, 6] = True
    assert snap_to_reachable(frontier, reachable) == (3, 6)
    assert snap_to_reachable(frontier, np.zeros(grid.shape, dtype=bool)) is None
