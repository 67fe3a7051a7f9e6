"""The block rendering of a policy's map observation, against a cell-by-cell reference on the KTH floor plan."""

from __future__ import annotations

import numpy as np
import pytest

from cnn_fixtures import kth_grid, partially_known
from explorekit.engine.grid import OCCUPIED, UNKNOWN, OccupancyGrid
from explorekit.nn.block_render import block_frame, render_blocks
from explorekit.nn.render import grid_to_grey


def _reference(known: OccupancyGrid, size: int, margin_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Each pixel's mean grey and whether its block holds a wall, block by block from the cells."""
    transform = block_frame(known, size, margin_m)
    k, r0, c0 = round(1 / transform.scale), int(transform.row_offset), int(transform.col_offset)
    padded = np.full((size * k, size * k), UNKNOWN, dtype=np.int8)
    rows, cols = np.arange(size * k) + r0, np.arange(size * k) + c0
    inside_r, inside_c = (rows >= 0) & (rows < known.shape[0]), (cols >= 0) & (cols < known.shape[1])
    padded[np.ix_(inside_r, inside_c)] = known.data[np.ix_(rows[inside_r], cols[inside_c])]
    blocks = grid_to_grey(padded).reshape(size, k, size, k).astype(np.float64)
    walls = (padded == OCCUPIED).reshape(size, k, size, k).any(axis=(1, 3))
    return blocks.mean(axis=(1, 3)), walls


@pytest.mark.parametrize(("radius_m", "size"), [(6.0, 128), (20.0, 128), (200.0, 128), (200.0, 64), (3.0, 500)])
def test_blocks_are_the_mean_grey_of_their_cells_with_every_wall_kept(radius_m: float, size: int) -> None:
    known = partially_known(kth_grid(), radius_m=radius_m)
    rendered = render_blocks(known, size, margin_m=10.0)
    mean, walls = _reference(known, size, 10.0)
    assert rendered.image.shape == (size, size) and rendered.image.dtype == np.uint8
    assert np.array_equal(rendered.image == 0, walls)
    assert np.abs(rendered.image[~walls].astype(np.float64) - mean[~walls]).max() <= 0.5 + 1e-9  # rounded mean
    for row, col in np.argwhere(known.data == OCCUPIED)[::97]:  # a wall cell projects onto a black pixel
        assert rendered.image[rendered.transform.cell_to_pixel(row, col)] == 0


def test_block_frame_holds_the_known_cells_and_margin_with_the_fewest_cells_per_pixel() -> None:
    grid = kth_grid()
    for radius_m in (6.0, 20.0, 200.0):
        known = partially_known(grid, radius_m=radius_m)
        transform = block_frame(known, 128, 10.0)
        k = round(1 / transform.scale)
        assert transform.scale == pytest.approx(1 / k)
        cells = np.argwhere(known.data != UNKNOWN)
        pixels = np.array([transform.cell_to_pixel(r, c) for r, c in cells[:: max(1, len(cells) // 500)]])
        margin_px = 10.0 / grid.resolution_m / k
        assert pixels.min() >= int(margin_px) - 1 and pixels.max() <= 128 - int(margin_px)
        extent = cells.max(axis=0) - cells.min(axis=0) + 1 + 2 * 100
        assert (k - 1) * 128 < extent.max() <= k * 128


def test_a_grid_without_known_cells_is_framed_whole_and_reads_unknown() -> None:
    blank = kth_grid().with_data(np.full(kth_grid().shape, UNKNOWN, dtype=np.int8))
    rendered = render_blocks(blank, 128)
    assert np.all(rendered.image == 205)
    assert round(1 / rendered.transform.scale) == int(np.ceil(max(blank.shape) / 128))


@pytest.mark.parametrize(("size", "margin_m", "match"), [(4, 10.0, "render size"), (128.0, 10.0, "render size"), (128, -1.0, "margin_m")])
def test_bad_render_settings_are_named(size, margin_m, match) -> None:
    with pytest.raises(ValueError, match=match):
        render_blocks(kth_grid(), size, margin_m)
