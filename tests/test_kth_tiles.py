"""KTH tiles: closed windows of a split's own KTH plans, never of a held-out building."""

import numpy as np

from explorekit.engine.grid import CellState
from explorekit.engine.maps import default_start, load_map_server, reachable_area
from explorekit_maps.sources import bundled_maps
from training.buildings import TEST_KTH, crop_map, kth_tiles, tile_windows
from training.conf_io import load_config
from training.generate import plan_episodes


def test_windows_cover_the_plan_within_the_tile_size():
    windows = tile_windows((883, 2653), 800, 700)
    assert len(windows) == 4
    assert all(h == 800 and w == 800 for _, _, h, w in windows)
    assert windows[0][1] == 0 and windows[-1][1] + 800 == 2653
    assert tile_windows((256, 786), 800, 700) == [(0, 0, 256, 786)]


def test_a_tile_is_a_closed_building_cut_from_the_plan():
    gt = load_map_server(bundled_maps()["kth_50015847"])
    window = (41, 618, 800, 800)
    tile = crop_map(gt, window, "kth_50015847__tile1")
    assert tile.grid.shape == (800, 800)
    assert (tile.grid.data[[0, -1], :] == CellState.OCCUPIED).all() and (tile.grid.data[:, [0, -1]] == CellState.OCCUPIED).all()
    assert np.array_equal(tile.grid.data[1:-1, 1:-1], gt.grid.data[42:840, 619:1417])
    reachable = reachable_area(tile, default_start(tile, 0.2), 0.2)
    assert 10_000 < reachable.sum() < (tile.grid.data == CellState.FREE).sum()


def test_tiles_stay_in_the_split_of_their_plan_and_no_held_out_plan_is_tiled():
    cfg = load_config("generate", [])
    tiles = [e.building for e in plan_episodes(cfg) if e.building.kind == "kth_tile"]
    assert tiles
    for building in tiles:
        assert building.source not in TEST_KTH
        assert building.source in cfg["splits"][building.split]["kth"]
        assert building.building_id.startswith(building.source + "__tile")
    assert {b.split for b in tiles} == {"train", "val"}
    assert [b.building_id for b in kth_tiles("train", ["kth_50010535_PLAN1"], 800, 700, 0.0)] == [
        f"kth_50010535_PLAN1__tile{k}" for k in range(3)]
