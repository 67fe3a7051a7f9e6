import heapq
import math

import numpy as np
import pytest

from conftest import grid_from_rows
from explorekit.engine.maps import traversable_mask
from explorekit.engine.planning import PlanningError, distance_field, extract_path


def reference_dijkstra(passable: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Plain-Python Dijkstra, 8-connected, no corner cutting: the reference for the compiled one."""
    h, w = passable.shape
    dist = np.full((h, w), np.inf)
    dist[start] = 0.0
    heap = [(0.0, start)]
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if d > dist[r, c]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                nr, nc = r + dr, c + dc
                if (dr, dc) == (0, 0) or not (0 <= nr < h and 0 <= nc < w) or not passable[nr, nc]:
                    continue
                if dr and dc and not (passable[r + dr, c] and passable[r, c + dc]):
                    continue
                nd = d + (math.sqrt(2) if dr and dc else 1.0)
                if nd < dist[nr, nc]:
                    dist[nr, nc] = nd
                    heapq.heappush(heap, (nd, (nr, nc)))
    return dist


def test_distances_match_reference_dijkstra_on_a_real_map_patch(main_map):
    passable = traversable_mask(main_map.grid, 0.2)[250:400, 250:450]
    start = tuple(int(v) for v in np.argwhere(passable)[len(np.argwhere(passable)) // 2])
    got = distance_field(passable, start, 0.1)
    expected = reference_dijkstra(passable, start) * 0.1
    assert np.array_equal(np.isinf(got), np.isinf(expected))
    assert np.allclose(got[np.isfinite(got)], expected[np.isfinite(expected)])


def test_open_grid_distances_are_octile():
    passable = np.ones((20, 20), dtype=bool)
    dist = distance_field(passable, (0, 0), 0.1)
    assert dist[0, 19] == pytest.approx(1.9)
    assert dist[19, 19] == pytest.approx(19 * math.sqrt(2) * 0.1)
    assert dist[5, 12] == pytest.approx((5 * math.sqrt(2) + 7) * 0.1)


def test_path_follows_free_cells_and_has_the_field_length():
    grid = grid_from_rows([
        "..........",
        "########..",
        "..........",
        "..#######.",
        "..........",
    ])
    passable = grid.free
    dist = distance_field(passable, (0, 0), 1.0)
    path = extract_path(dist, (4, 0), 1.0)
    assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (4, 0)
    assert passable[path[:, 0], path[:, 1]].all()
    steps = np.abs(np.diff(path, axis=0))
    assert steps.max() == 1
    length = sum(math.sqrt(2) if a and b else 1.0 for a, b in steps)
    assert length == pytest.approx(dist[4, 0])


def test_unreachable_goal_and_start_outside_grid_are_errors():
    passable = np.ones((5, 5), dtype=bool)
    passable[:, 2] = False
    dist = distance_field(passable, (0, 0), 0.1)
    assert np.isinf(dist[0, 4])
    with pytest.raises(PlanningError, match="unreachable"):
        extract_path(dist, (0, 4), 0.1)
    with pytest.raises(PlanningError, match="outside the grid"):
        distance_field(passable, (9, 9), 0.1)


def test_bucket_search_equals_the_heap_dijkstra_on_the_largest_bundled_map():
    from benchmarks.baselines import heap_dijkstra
    from explorekit.engine.maps import default_start, load_map_server, traversable_mask
    from explorekit_maps.sources import bundled_maps

    gt = load_map_server(bundled_maps()["kth_50015847"])
    passable = traversable_mask(gt.grid, 0.2)
    start = default_start(gt, 0.2)
    cell = gt.grid.world_to_cell(start.x, start.y)
    got = distance_field(passable, cell, 1.0)
    expected = heap_dijkstra(passable, *cell)
    assert np.isfinite(got).sum() > 1_000_000
    assert np.array_equal(got, expected)


def test_bucket_search_equals_the_heap_dijkstra_from_a_start_off_the_passable_cells(main_map):
    # The search runs on the crop that holds the passable cells and the start; the start, where a
    # noisy wall left the robot, is not passable and so blocks the diagonal steps past it.
    from benchmarks.baselines import heap_dijkstra

    passable = traversable_mask(main_map.grid, 0.2).copy()
    passable[:200, :] = False
    passable[:, 600:] = False
    rows, cols = np.nonzero(passable)
    start = (int(rows[len(rows) // 3]), int(cols[len(rows) // 3]))
    passable[start] = False
    got = distance_field(passable, start, 1.0)
    assert np.isfinite(got).sum() > 10_000
    assert np.array_equal(got, heap_dijkstra(passable, *start))
    assert np.isinf(distance_field(np.zeros((6, 6), dtype=bool), (2, 3), 1.0)[0]).all()
