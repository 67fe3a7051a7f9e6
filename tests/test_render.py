"""Rendering a known grid to the classifier image, the cell ⇄ pixel transform, and loading map images."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from cnn_fixtures import kth_grid, partially_known
from explorekit.engine.grid import CellState, OccupancyGrid
from explorekit.nn.render import (
    FREE_GREY,
    OCCUPIED_GREY,
    UNKNOWN_GREY,
    MapImageError,
    fit_transform,
    frame_map_image,
    grid_to_grey,
    load_map_image,
    read_map_image,
    render_grid,
    shrink,
    snap_levels,
)


def _sample_cells(grid: OccupancyGrid, n: int = 300, seed: int = 0) -> np.ndarray:
    known = np.argwhere(grid.data != CellState.UNKNOWN)
    return known[np.random.default_rng(seed).choice(len(known), size=min(n, len(known)), replace=False)]


@pytest.mark.parametrize("size", [500, 1024])
def test_enlarging_render_round_trips_every_sampled_cell(size: int) -> None:
    grid = partially_known(kth_grid(), radius_m=8.0)
    image, transform = render_grid(grid, size=size)
    assert image.shape == (size, size) and image.dtype == np.uint8
    assert transform.scale > 1.0
    grey = grid_to_grey(grid.data)
    for row, col in _sample_cells(grid):
        pr, pc = transform.cell_to_pixel(row, col)
        assert transform.contains_pixel(pr, pc)
        assert transform.pixel_to_cell(pr, pc) == (row, col)
        assert image[pr, pc] == grey[row, col]


def test_shrinking_render_round_trips_every_pixel() -> None:
    grid = kth_grid()
    image, transform = render_grid(grid, size=200)
    assert transform.scale < 1.0
    grey = grid_to_grey(grid.data)
    for pr in range(0, 200, 7):
        for pc in range(0, 200, 7):
            row, col = transform.pixel_to_cell(pr, pc)
            assert transform.cell_to_pixel(row, col) == (pr, pc)
            expected = grey[row, col] if grid.in_bounds(row, col) else UNKNOWN_GREY
            assert image[pr, pc] == expected


@pytest.mark.parametrize("size", [200, 1200])
def test_cells_to_pixels_is_cell_to_pixel_for_every_cell_of_a_row_and_column(size: int) -> None:
    grid = kth_grid()
    _, transform = render_grid(grid, size=size)
    rows, cols = np.arange(-3, grid.shape[0] + 3), np.arange(-3, grid.shape[1] + 3)
    prow, pcol = transform.cells_to_pixels(rows, cols)
    assert [int(p) for p in prow] == [transform.cell_to_pixel(r, 0)[0] for r in rows]
    assert [int(p) for p in pcol] == [transform.cell_to_pixel(0, c)[1] for c in cols]


def test_render_uses_the_published_palette_and_crops_to_known_cells_plus_margin() -> None:
    data = np.full((400, 300), CellState.UNKNOWN, dtype=np.int8)
    data[100:150, 50:70] = CellState.FREE
    data[100, 50:70] = CellState.OCCUPIED
    grid = OccupancyGrid(data, 0.1)
    image, transform = render_grid(grid, size=500, margin_m=2.0)
    assert set(np.unique(image)) == {UNKNOWN_GREY, FREE_GREY, OCCUPIED_GREY}
    # Bounding box rows 100..149, cols 50..69 plus 20 cells of margin: 90 × 60 cells, padded to 90².
    assert transform.scale == pytest.approx(500 / 90)
    assert (transform.row_offset, transform.col_offset) == (80.0, 30.0 - 15.0)
    # The padded square is centred: the known block sits in the middle columns.
    cols_with_free = np.nonzero((image == FREE_GREY).any(axis=0))[0]
    assert abs((cols_with_free.min() + cols_with_free.max()) / 2 - 250) < 3


def test_margin_reaches_beyond_the_grid_as_unknown() -> None:
    grid = kth_grid()
    known = np.argwhere(grid.data != CellState.UNKNOWN)
    (r0, c0), (r1, c1) = known.min(axis=0) - 100, known.max(axis=0) + 1 + 100
    transform = fit_transform(grid, 500, margin_m=10.0)
    side = max(r1 - r0, c1 - c0)
    assert c0 < 0 and transform.scale == pytest.approx(500 / side)
    assert (transform.row_offset, transform.col_offset) == (r0 - (side - (r1 - r0)) // 2, c0 - (side - (c1 - c0)) // 2)
    image = render_grid(grid, 500, margin_m=10.0, interpolation="area").image
    margin_px = int(100 * transform.scale)
    assert np.all(image[:, : margin_px - 1] == UNKNOWN_GREY) and np.all(image[:, -(margin_px - 1) :] == UNKNOWN_GREY)


def test_all_unknown_grid_renders_whole_and_unknown() -> None:
    grid = OccupancyGrid(np.full((50, 80), CellState.UNKNOWN, dtype=np.int8), 0.05)
    image, transform = render_grid(grid, size=64)
    assert np.all(image == UNKNOWN_GREY)
    assert transform.scale == pytest.approx(64 / 80)


def test_area_interpolation_keeps_thin_walls_when_shrinking() -> None:
    grid = kth_grid()
    nearest, _ = render_grid(grid, size=128)
    area, _ = render_grid(grid, size=128, interpolation="area")
    assert np.count_nonzero(area < 200) > np.count_nonzero(nearest == OCCUPIED_GREY)


def test_walls_interpolation_keeps_a_thin_wall_black_where_area_washes_it_out() -> None:
    data = np.full((400, 400), CellState.FREE, dtype=np.int8)
    data[:, 200] = CellState.OCCUPIED  # one 10 cm wall across a 40 m square
    data[:, 300:] = CellState.UNKNOWN
    grid = OccupancyGrid(data, 0.1)
    area, _ = render_grid(grid, size=64, margin_m=0.0, interpolation="area")
    walls, transform = render_grid(grid, size=64, margin_m=0.0, interpolation="walls")
    wall_col = int(transform.cell_to_pixel(200, 200)[1])
    assert area[:, wall_col].min() > 200  # lighter than a wall, close to unknown
    assert (walls[:, wall_col] == OCCUPIED_GREY).all()
    assert np.count_nonzero(walls == OCCUPIED_GREY) <= 2 * 64  # the wall, at most two pixels wide
    assert walls[10, 60] == UNKNOWN_GREY and walls[10, 10] == FREE_GREY


def test_walls_render_equals_shrinking_the_published_500_px_image(tmp_path) -> None:
    grid = partially_known(kth_grid(), radius_m=15.0)
    published, _ = render_grid(grid, size=500, interpolation="area")
    walls, _ = render_grid(grid, size=128, interpolation="walls")
    assert np.array_equal(walls, shrink(published, (128, 128), keep_walls=True))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"size": 0}, "render size"), ({"margin_m": -1.0}, "margin_m"), ({"interpolation": "cubic"}, "interpolation")],
)
def test_bad_render_options_are_named(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        render_grid(kth_grid(), **kwargs)


def test_a_map_image_is_cropped_to_its_known_pixels_plus_the_fractional_margin(tmp_path) -> None:
    grey = np.full((300, 400), UNKNOWN_GREY, dtype=np.uint8)
    grey[100:160, 50:250] = FREE_GREY  # a 60 × 200 known block
    grey[100, 50:250] = OCCUPIED_GREY
    grey[5, 5] = FREE_GREY  # a lone speck of noise does not stretch the frame
    path = tmp_path / "map.png"
    cv2.imwrite(str(path), grey)
    image, transform = frame_map_image(read_map_image(path), size=240, margin_fraction=0.1, interpolation="nearest")
    # Box rows 100..159, cols 50..249 plus 20 px (0.1 × 200) each side: 100 × 240, padded to 240².
    assert transform.scale == pytest.approx(1.0)
    assert (transform.row_offset, transform.col_offset) == (80.0 - 70.0, 30.0)
    np.testing.assert_array_equal(image[90:150, 20:220], grey[100:160, 50:250])
    assert np.all(image[:90] == UNKNOWN_GREY) and np.all(image[150:] == UNKNOWN_GREY)
    np.testing.assert_array_equal(load_map_image(path, 240, 0.1, "nearest"), image)


def test_anti_aliased_grey_levels_snap_to_the_three_states() -> None:
    grey = np.array([[0, 100, 199, 204, 205, 229, 230, 254]], dtype=np.uint8)
    np.testing.assert_array_equal(snap_levels(grey)[0], [0, 0, 0, 0, 205, 205, 254, 254])


def _published_format(grid: OccupancyGrid, size: int = 500, margin: float = 0.25) -> np.ndarray:
    """The whole grid resized (area) into ``size``² inside an unknown margin, as the published images were made."""
    grey = grid_to_grey(grid.data)
    side = int(round(max(grey.shape) * (1 + 2 * margin)))
    canvas = np.full((side, side), UNKNOWN_GREY, dtype=np.uint8)
    top, left = (side - grey.shape[0]) // 2, (side - grey.shape[1]) // 2
    canvas[top : top + grey.shape[0], left : left + grey.shape[1]] = grey
    return cv2.resize(canvas, (size, size), interpolation=cv2.INTER_AREA)


@pytest.mark.parametrize("radius_m", [None, 12.0])
def test_a_published_format_image_and_our_render_give_the_same_model_input(tmp_path, radius_m) -> None:
    grid = kth_grid() if radius_m is None else partially_known(kth_grid(), radius_m=radius_m)
    ours = render_grid(grid, 256, interpolation="levels", margin_fraction=0.1).image
    path = tmp_path / "published.png"
    cv2.imwrite(str(path), _published_format(grid))
    theirs = load_map_image(path, 256, margin_fraction=0.1, interpolation="levels")
    assert len(np.unique(_published_format(grid))) > 3  # anti-aliased, not three levels
    assert set(np.unique(theirs)) <= {UNKNOWN_GREY, FREE_GREY, OCCUPIED_GREY}
    assert np.mean(ours == theirs) >= 0.95


def test_rgb_and_rgba_png_give_the_grey_image(tmp_path) -> None:
    grey = grid_to_grey(partially_known(kth_grid()).data)
    cv2.imwrite(str(tmp_path / "grey.png"), grey)
    cv2.imwrite(str(tmp_path / "rgb.png"), cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR))
    cv2.imwrite(str(tmp_path / "rgba.png"), cv2.cvtColor(grey, cv2.COLOR_GRAY2BGRA))
    reference = load_map_image(tmp_path / "grey.png", 256)
    np.testing.assert_array_equal(load_map_image(tmp_path / "rgb.png", 256), reference)
    np.testing.assert_array_equal(load_map_image(tmp_path / "rgba.png", 256), reference)


def test_bad_images_get_errors_naming_the_file(tmp_path) -> None:
    sixteen = tmp_path / "deep.png"
    cv2.imwrite(str(sixteen), np.full((40, 40), 50000, dtype=np.uint16))
    colour = tmp_path / "colour.png"
    rgb = np.full((40, 40, 3), 205, dtype=np.uint8)
    rgb[..., 2] = 30
    cv2.imwrite(str(colour), rgb)
    transparent = tmp_path / "alpha.png"
    cv2.imwrite(str(transparent), np.zeros((40, 40, 4), dtype=np.uint8))
    garbage = tmp_path / "garbage.png"
    garbage.write_bytes(b"\x89PNG\r\n\x1a\n this is not a png")
    cases = {
        sixteen: "uint16",
        colour: "colour image",
        transparent: "transparent",
        garbage: "cannot be read",
        tmp_path / "missing.png": "does not exist",
    }
    for path, message in cases.items():
        with pytest.raises(MapImageError, match=message) as error:
            load_map_image(path, 128)
        assert str(path) in str(error.value)
