"""The published-format rendering and the realism statistics that compare generated snapshots with real ones."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from cnn_fixtures import REAL_RUNS
from explorekit.engine.grid import CellState, OccupancyGrid
from explorekit.nn.render import FREE_GREY, OCCUPIED_GREY, UNKNOWN_GREY, frame_map_image, known_box, published_format, snap_levels
from training.conf_io import load_config
from training.generate import generate
from training.realism import (
    REAL_METRES_PER_PIXEL,
    compare,
    generated_images,
    image_stats,
    published_metres_per_pixel,
    real_images,
    unknown_specks,
    wall_runs,
)

needs_real = pytest.mark.skipif(not REAL_RUNS.is_dir(), reason=f"the real snapshots are not at {REAL_RUNS} (shared/ beside the repository)")


def test_published_format_puts_the_whole_grid_in_a_wide_margin_with_every_grey_level(main_map):
    image = published_format(main_map.grid)
    assert image.shape == (500, 500) and image.dtype == np.uint8
    assert np.unique(image).size > 100  # anti-aliased: walls mix with free space at every level
    r0, r1, c0, c1 = known_box(snap_levels(image))
    height, width = main_map.grid.shape
    assert c1 - c0 == pytest.approx(500 * width / (1.5 * width), abs=3)  # the longer side, 0.25 of it each side
    assert (r0 + r1) / 2 == pytest.approx(250, abs=2) and (c0 + c1) / 2 == pytest.approx(250, abs=2)


def test_published_format_scales_the_grid_not_its_known_cells(main_map):
    """A map with a few known cells is drawn at the scale of the whole grid; a crop to its known cells would fill the image."""
    data = np.full(main_map.grid.shape, CellState.UNKNOWN, dtype=np.int8)
    data[300:360, 400:480] = CellState.FREE
    image = published_format(OccupancyGrid(data, 0.1), size=500)
    r0, r1, c0, c1 = known_box(snap_levels(image))
    scale = 500 / (1.5 * max(data.shape))
    assert c1 - c0 == pytest.approx(80 * scale, abs=2) and r1 - r0 == pytest.approx(60 * scale, abs=2)
    framed = frame_map_image(image, 256).image
    assert set(np.unique(framed)) <= {OCCUPIED_GREY, UNKNOWN_GREY, FREE_GREY}
    assert np.mean(framed == FREE_GREY) > 0.4  # framed back to the known cells for the model


def test_wall_runs_are_the_occupied_runs_along_rows_and_columns():
    levels = np.full((8, 10), FREE_GREY, dtype=np.uint8)
    levels[1, 2:7] = OCCUPIED_GREY  # a wall 5 long, 1 thick
    levels[4:6, 8:10] = OCCUPIED_GREY  # a 2 × 2 block at the edge
    assert sorted(wall_runs(levels).tolist()) == [1, 1, 1, 1, 1, 2, 2, 2, 2, 5]


def test_unknown_specks_are_small_enclosed_unknown_regions():
    levels = np.full((100, 100), FREE_GREY, dtype=np.uint8)
    levels[10:12, 10:12] = UNKNOWN_GREY  # a speck
    levels[20:22, 30:33] = UNKNOWN_GREY  # a speck
    levels[0:5, 50:60] = UNKNOWN_GREY  # open to the border: the unknown outside, not a speck
    levels[50:90, 40:80] = UNKNOWN_GREY  # 4 m² at 0.05 m per pixel: an unseen room, not a speck
    assert unknown_specks(levels, REAL_METRES_PER_PIXEL) == 2
    assert unknown_specks(levels, 0.01) == 3  # at 1 cm per pixel the room is 0.16 m²


@needs_real
def test_real_snapshots_have_three_levels_thin_walls_and_specks():
    images = real_images(REAL_RUNS)
    assert len(images) >= 40
    path = REAL_RUNS / "intel" / "snapshot_23.png"
    grey = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    stats = image_stats(grey, REAL_METRES_PER_PIXEL)
    assert stats["raw_grey_levels"] == 3 and stats["raw_intermediate_share"] == 0.0
    assert stats["raw_wall_run_median_m"] <= 0.15  # gmapping walls are one or two 5 cm pixels thick
    assert stats["specks_per_m2_free"] > 0.1
    assert stats["framed_occupied"] + stats["framed_free"] + stats["framed_unknown"] == pytest.approx(1.0)
    assert sum(stats["raw_histogram"]) == pytest.approx(1.0, abs=1e-4)


def test_realism_statistics_need_published_snapshots(tmp_path):
    (tmp_path / "generate_config.json").write_text(json.dumps({"image_format": "render", "image_size": 128}))
    with pytest.raises(ValueError, match="need image_format=published"):
        generated_images(tmp_path)


@needs_real
def test_a_published_data_set_with_slam_error_and_clutter_is_compared_with_the_real_snapshots(tmp_path):
    dataset = tmp_path / "dataset"
    generate(load_config("generate_tiny", [
        f"dataset_dir={dataset}", "image_format=published", "image_size=200", "max_time_s=300", "min_final_coverage=0.0",
        "realism.slam_sigma_xy_m=[0.03,0.04]", "realism.slam_sigma_theta_deg=[0.2,0.3]", "realism.clutter_per_100m2=[5.0,8.0]",
    ]))
    markers = [json.loads(p.read_text()) for p in sorted((dataset / "episodes").glob("*.json"))]
    assert markers and all(0.03 <= m["episode"]["slam"]["sigma_xy_m"] <= 0.04 for m in markers)
    assert [m["clutter_per_100m2"] > 0 for m in markers] == [m["episode"]["building"]["kind"] == "procedural" for m in markers]
    images = generated_images(dataset)
    first, mpp = images[0]
    assert np.unique(cv2.imread(str(first), cv2.IMREAD_GRAYSCALE)).size > 10
    building = first.name.split("__")[0]
    assert mpp == published_metres_per_pixel(dataset / "maps" / building / f"{building}.yaml", 200)
    stats = compare(REAL_RUNS, {"slam+clutter": dataset}, tmp_path / "out")
    assert stats["real"]["images"] >= 40 and stats["slam+clutter"]["images"] == len(images)
    table = (tmp_path / "out" / "realism.md").read_text()
    assert "| statistic | real | slam+clutter |" in table and "unknown specks per m² free" in table
    assert cv2.imread(str(tmp_path / "out" / "realism_slam.png")) is not None
