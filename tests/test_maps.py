from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from explorekit.engine.grid import CellState, Pose2D
from explorekit.engine.maps import (
    MapFormatError,
    StartPoseError,
    default_start,
    load_map_server,
    reachable_area,
    save_map_server,
    validate_start,
)
from explorekit_maps.sources import bundled_maps


def write_map(folder: Path, pixels: np.ndarray, **meta) -> Path:
    cv2.imwrite(str(folder / "m.png"), pixels)
    doc = {"image": "m.png", "resolution": 0.05, "origin": [1.5, -2.0, 0.0], "negate": 0,
           "occupied_thresh": 0.65, "free_thresh": 0.196, **meta}
    path = folder / "m.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_trinary_thresholds_negate_and_origin(tmp_path):
    pixels = np.array([[0, 80, 100, 200, 210, 254]], dtype=np.uint8)
    gt = load_map_server(write_map(tmp_path, pixels))
    # p = (255 - v) / 255: 1.0, 0.69, 0.61, 0.22, 0.18, 0.004
    assert gt.grid.data.tolist() == [[100, 100, -1, -1, 0, 0]]
    assert gt.grid.resolution_m == 0.05
    assert gt.grid.origin == Pose2D(1.5, -2.0, 0.0)
    assert gt.grid.world_to_cell(1.5 + 0.01, -2.0 + 0.01) == (0, 0)

    negated = load_map_server(write_map(tmp_path, pixels, negate=1))
    # p = v / 255
    assert negated.grid.data.tolist() == [[0, -1, -1, 100, 100, 100]]


def test_pgm_images_and_round_trip_through_save(tmp_path, small_map):
    yaml_path = save_map_server(small_map.grid, tmp_path, "copy")
    again = load_map_server(yaml_path)
    assert np.array_equal(again.grid.data, small_map.grid.data)
    pgm = tmp_path / "p"
    pgm.mkdir()
    cv2.imwrite(str(pgm / "m.pgm"), np.full((4, 5), 254, np.uint8))
    (pgm / "m.yaml").write_text(yaml.safe_dump({"image": "m.pgm", "resolution": 0.1, "origin": [0, 0, 0]}))
    assert (load_map_server(pgm / "m.yaml").grid.data == CellState.FREE).all()


def test_all_ten_bundled_kth_maps_load_with_room_labels():
    maps = bundled_maps()
    assert len(maps) == 10
    for map_id, path in maps.items():
        gt = load_map_server(path, map_id)
        assert gt.rooms is not None and gt.rooms.shape == gt.grid.shape
        assert gt.grid.resolution_m == pytest.approx(0.1)
        assert gt.grid.free.sum() > 10_000


@pytest.mark.parametrize(
    ("meta", "field"),
    [
        ({"resolution": 0}, "resolution"),
        ({"resolution": -0.1}, "resolution"),
        ({"resolution": "fine"}, "resolution"),
        ({"origin": [0, 0]}, "origin"),
        ({"negate": 2}, "negate"),
        ({"free_thresh": 0.9}, "free_thresh"),
        ({"mode": "scale"}, "mode"),
        ({"image": "../outside.png"}, "image"),
        ({"image": "missing.png"}, "image"),
        ({"colour": "blue"}, "colour"),
    ],
)
def test_inconsistent_yaml_names_file_and_field(tmp_path, meta, field):
    path = write_map(tmp_path, np.full((3, 3), 254, np.uint8), **meta)
    with pytest.raises(MapFormatError) as info:
        load_map_server(path)
    assert info.value.field == field
    assert str(path) in str(info.value)


def test_missing_key_truncated_png_and_non_utf8_yaml(tmp_path):
    path = write_map(tmp_path, np.full((3, 3), 254, np.uint8))
    doc = yaml.safe_load(path.read_text())
    del doc["resolution"]
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(MapFormatError, match="'resolution': is required"):
        load_map_server(path)
    path = write_map(tmp_path, np.full((30, 30), 254, np.uint8))
    data = (tmp_path / "m.png").read_bytes()
    (tmp_path / "m.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(MapFormatError, match="truncated or corrupt"):
        load_map_server(path)
    path.write_bytes(b"image: \xff\xfe.png\n")
    with pytest.raises(MapFormatError, match="not UTF-8"):
        load_map_server(path)
    with pytest.raises(MapFormatError, match="cannot be read"):
        load_map_server(tmp_path / "nope.yaml")


def test_default_start_is_free_with_clearance_and_inside_the_building(main_map):
    start = default_start(main_map, 0.2)
    row, col = validate_start(main_map, start, 0.2)
    assert main_map.rooms[row, col] > 0


def test_start_in_obstacle_outside_or_boxed_in_is_refused(main_map, tmp_path):
    rows, cols = np.nonzero(main_map.grid.occupied)
    x, y = main_map.grid.cell_to_world(rows[0], cols[0])
    with pytest.raises(StartPoseError, match="in an obstacle"):
        validate_start(main_map, Pose2D(x, y), 0.2)
    with pytest.raises(StartPoseError, match="outside the map"):
        validate_start(main_map, Pose2D(-5.0, 1.0), 0.2)
    pixels = np.zeros((40, 40), np.uint8)
    pixels[19:22, 19:22] = 254  # a 3x3 free pocket: too small for any pose with clearance
    boxed = load_map_server(write_map(tmp_path, pixels, resolution=0.1, origin=[0, 0, 0]))
    with pytest.raises(StartPoseError, match="boxed in"):
        validate_start(boxed, Pose2D(2.05, 1.95), 0.05)


def test_reachable_area_is_the_component_connected_to_the_start(tmp_path):
    pixels = np.zeros((40, 80), np.uint8)
    pixels[5:35, 5:35] = 254
    pixels[5:35, 45:75] = 254  # a second room, walled off
    gt = load_map_server(write_map(tmp_path, pixels, resolution=0.1, origin=[0, 0, 0]))
    start = Pose2D(2.0, 2.0)
    area = reachable_area(gt, start, 0.2)
    assert area[20, 20] and not area[20, 60]
    assert area.sum() == 30 * 30  # the whole room, wall-side cells included
