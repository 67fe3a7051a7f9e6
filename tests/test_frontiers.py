import numpy as np

from conftest import grid_from_rows
from explorekit.engine.frontiers import detect_frontiers, frontier_mask, snap_to_reachable, unseen_part
from explorekit.engine.grid import CellState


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


def test_an_arc_is_snapped_from_its_centroid_cell_not_from_its_mean():
    # A disc of known free space in unknown space, as after the first scan in an open hall: the ring's
    # mean is the disc's centre, where a goal would reveal nothing.
    size, radius = 41, 15
    rr, cc = np.mgrid[:size, :size]
    grid = grid_from_rows(["?" * size] * size)
    grid.data[(rr - 20) ** 2 + (cc - 20) ** 2 <= radius**2] = CellState.FREE
    (ring,) = detect_frontiers(grid)
    assert np.allclose(ring.cells.mean(axis=0), (20, 20), atol=0.5)
    goal = snap_to_reachable(ring, grid.free)
    assert goal == ring.centroid_cell
    assert np.hypot(goal[0] - 20, goal[1] - 20) > radius - 1.5


def test_unseen_part_holds_only_the_chain_cells_near_the_goal_that_still_border_unknown():
    grid = grid_from_rows([
        "????????????????????",
        "....................",
        "....................",
    ])
    (chain,) = detect_frontiers(grid)
    assert len(unseen_part(grid, chain.cells, (2, 3), radius_cells=2)) == 5  # row 1, columns 1 to 5
    grid.data[0, :10] = CellState.OCCUPIED  # the part near the goal has been seen, the far end has not
    assert len(unseen_part(grid, chain.cells, (2, 3), radius_cells=2)) == 0
    assert {tuple(c) for c in unseen_part(grid, chain.cells, (2, 16), radius_cells=2)} == {(1, c) for c in range(14, 19)}


def test_snap_equals_the_numpy_reference_on_every_frontier_of_a_real_partial_map(main_map):
    from benchmarks.baselines import numpy_snap
    from explorekit.engine.maps import traversable_mask
    from explorekit.engine.planning import distance_field

    known = main_map.grid.with_data(main_map.grid.data.copy())
    rng = np.random.default_rng(3)
    for _ in range(40):  # unknown blobs make frontiers of every shape, near walls and in the open
        r, c = rng.integers(0, known.shape[0]), rng.integers(0, known.shape[1])
        known.data[max(0, r - 30) : r + 30, max(0, c - 45) : c + 45] = CellState.UNKNOWN
    frontiers = detect_frontiers(known, 5)
    assert len(frontiers) > 30
    for reachable in (traversable_mask(known, 0.2), traversable_mask(known, 1.5)):
        for f in frontiers:
            assert snap_to_reachable(f, reachable) == numpy_snap(f, reachable)
    clear = traversable_mask(known, 0.2)
    start = tuple(np.argwhere(clear)[len(np.argwhere(clear)) // 2])
    distances = distance_field(clear, start, 0.1)
    searched = clear & np.isfinite(distances)
    assert 0 < searched.sum() < clear.sum()  # some clear cells lie out of the search's reach
    snapped = [snap_to_reachable(f, clear, distances) for f in frontiers]
    assert snapped == [numpy_snap(f, searched) for f in frontiers]
    assert snapped != [snap_to_reachable(f, clear) for f in frontiers]
