"""Procedural floor plans: seeded, distinct, valid (reachable start, connected rooms), furnished on request, and
map_server round-trip."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from explorekit.config import compose, resolve
from explorekit.engine.maps import default_start, load_map_server, reachable_area, validate_start
from explorekit.validation import ConfigError
from explorekit_maps.procedural import ProceduralConfig, ProceduralMap, rotate_map, save_with_rooms

RADIUS = 0.2


def test_same_seed_same_building_other_seed_other_building():
    a = ProceduralMap(ProceduralConfig(seed=11)).load()
    b = ProceduralMap(ProceduralConfig(seed=11)).load()
    c = ProceduralMap(ProceduralConfig(seed=12)).load()
    assert np.array_equal(a.grid.data, b.grid.data) and np.array_equal(a.rooms, b.rooms)
    assert a.grid.shape != c.grid.shape or not np.array_equal(a.grid.data, c.grid.data)
    assert a.map_id == "procedural_11"


@pytest.mark.parametrize("seed", [0, 5, 23, 77])
@pytest.mark.parametrize("rotation", [0.0, 180.0])
def test_buildings_are_valid_and_connected(seed, rotation):
    cfg = ProceduralConfig(seed=seed, max_rotation_deg=rotation)
    gt = ProceduralMap(cfg).load()
    height_m, width_m = (s * cfg.resolution_m for s in gt.grid.shape)
    assert min(height_m, width_m) >= cfg.min_side_m
    start = default_start(gt, RADIUS)
    validate_start(gt, start, RADIUS)
    reachable = reachable_area(gt, start, RADIUS)
    inside = gt.rooms > 0
    # Nearly all of the inside is reachable from the start (doors connect every space), little of the outside.
    assert (reachable & inside).sum() / inside.sum() > 0.97
    assert (reachable & ~inside).sum() / reachable.sum() < 0.02
    walls = gt.grid.occupied.mean()
    assert 0.01 < walls < 0.2


def test_plans_vary_across_seeds():
    sizes = {ProceduralMap(ProceduralConfig(seed=s)).load().grid.shape for s in range(8)}
    assert len(sizes) == 8


def test_map_server_round_trip_and_config(tmp_path, registry):
    gt = ProceduralMap(ProceduralConfig(seed=3)).load()
    yaml_path = save_with_rooms(gt, tmp_path, "plan")
    back = load_map_server(yaml_path)
    assert np.array_equal(back.grid.data, gt.grid.data)
    assert np.array_equal(back.rooms, gt.rooms)
    spec = resolve(compose(["map=procedural", "map.seed=3", "tracking=none"]), registry)
    assert spec.map_source.name == "procedural" and spec.map_source.config.seed == 3


def test_rotate_map_keeps_the_building_closed(small_map):
    turned = rotate_map(small_map, 30.0)
    start = default_start(turned, RADIUS)
    area = reachable_area(turned, start, RADIUS).sum()
    assert area > 0.5 * reachable_area(small_map, default_start(small_map, RADIUS), RADIUS).sum()


@pytest.mark.parametrize("seed", [0, 5, 23])
@pytest.mark.parametrize("rotation", [0.0, 180.0])
def test_clutter_furnishes_the_same_building_and_keeps_every_room_reachable(seed, rotation):
    bare = ProceduralMap(ProceduralConfig(seed=seed, max_rotation_deg=rotation)).load()
    furnished = ProceduralMap(ProceduralConfig(seed=seed, max_rotation_deg=rotation, clutter_per_100m2=8.0)).load()
    assert furnished.grid.shape == bare.grid.shape
    added = furnished.grid.occupied & ~bare.grid.occupied
    assert not (bare.grid.occupied & ~furnished.grid.occupied).any()  # the walls, doors and windows stay as they were
    pieces, _ = cv2.connectedComponents(added.astype(np.uint8), connectivity=8)
    inside_m2 = np.count_nonzero(bare.rooms > 0) * 0.01
    assert pieces - 1 > 2.0 * inside_m2 / 100  # of the 8 per 100 m² asked for, most found room (halls and corridors hold fewer)
    start = default_start(furnished, RADIUS)
    reachable = reachable_area(furnished, start, RADIUS)
    inside = furnished.rooms > 0
    assert (reachable & inside).sum() / inside.sum() > 0.97
    assert set(np.unique(furnished.rooms[reachable & inside])) == set(np.unique(furnished.rooms[inside]))
    again = ProceduralMap(ProceduralConfig(seed=seed, max_rotation_deg=rotation, clutter_per_100m2=8.0)).load()
    assert np.array_equal(again.grid.data, furnished.grid.data)


def test_clutter_pieces_are_small_and_no_clutter_leaves_the_building_as_it_was():
    bare = ProceduralMap(ProceduralConfig(seed=7)).load()
    assert np.array_equal(ProceduralMap(ProceduralConfig(seed=7, clutter_per_100m2=0.0)).load().grid.data, bare.grid.data)
    furnished = ProceduralMap(ProceduralConfig(seed=7, clutter_per_100m2=10.0)).load()
    added = (furnished.grid.occupied & ~bare.grid.occupied).astype(np.uint8)
    count, _, stats, _ = cv2.connectedComponentsWithStats(added, connectivity=8)
    assert count > 5
    sides = np.maximum(stats[1:, cv2.CC_STAT_WIDTH], stats[1:, cv2.CC_STAT_HEIGHT])
    # A piece is 2–12 cells (0.2–1.2 m) a side; pieces that touch make one larger component, a group of desks.
    assert sides.min() >= 2 and np.mean(sides <= 12) > 0.8


def test_clutter_is_a_map_option(registry):
    spec = resolve(compose(["map=procedural", "map.seed=3", "map.clutter_per_100m2=4", "tracking=none"]), registry)
    assert spec.map_source.config.clutter_per_100m2 == 4.0
    assert compose(["map=procedural", "tracking=none"]).map.clutter_per_100m2 == 0.0


def test_bad_options_name_key_and_range():
    with pytest.raises(ConfigError, match=r"map.max_side_m=15.0 is outside the allowed range \[20.0"):
        ProceduralConfig(max_side_m=15.0)
    with pytest.raises(ConfigError, match="map.wall_cells_max"):
        ProceduralConfig(wall_cells_max=9)
    with pytest.raises(ConfigError, match="map.seed"):
        ProceduralConfig(seed=-1)
    with pytest.raises(ConfigError, match=r"map\.clutter_per_100m2=-1\.0 is outside"):
        ProceduralConfig(clutter_per_100m2=-1.0)
