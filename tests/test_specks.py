"""Small unknown pockets drawn free before the classifier reads a map (``explorekit.nn.specks``)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from cnn_fixtures import REAL_RUNS, kth_grid, partially_known
from explorekit.engine.grid import CellState
from explorekit.nn.model import load_checkpoint
from explorekit.nn.render import FREE_GREY, UNKNOWN_GREY, frame_map_image, read_map_image, render_grid, snap_levels
from explorekit.nn.specks import fill_specks

SNAPSHOT = REAL_RUNS / "fr79" / "snapshot_15.png"


def _unknown_components(grey: np.ndarray) -> np.ndarray:
    """The areas of the 4-connected unknown components, largest last."""
    _, _, stats, _ = cv2.connectedComponentsWithStats((grey == UNKNOWN_GREY).astype(np.uint8), connectivity=4)
    return np.sort(stats[1:, cv2.CC_STAT_AREA])


def test_a_real_snapshot_loses_its_small_pockets_and_keeps_the_unknown_around_it() -> None:
    levels = snap_levels(read_map_image(SNAPSHOT))
    filled = fill_specks(levels, 100)
    before, after = _unknown_components(levels), _unknown_components(filled)
    assert len(before) > 300 and np.count_nonzero(before <= 100) > 300
    changed = filled != levels
    assert changed.any() and np.all(levels[changed] == UNKNOWN_GREY) and np.all(filled[changed] == FREE_GREY)
    # what stays: the unknown around the map (the largest component) and the pockets above the bound
    assert after[-1] == before[-1]
    assert np.all(after[:-1] > 100) and len(after) == np.count_nonzero(before > 100)


def test_a_pocket_on_the_border_or_above_the_bound_stays_unknown() -> None:
    grey = np.full((40, 40), FREE_GREY, dtype=np.uint8)
    grey[10:12, 10:12] = UNKNOWN_GREY  # 4 pixels inside: filled
    grey[20:25, 20:25] = UNKNOWN_GREY  # 25 pixels: above the bound
    grey[0:2, 30:32] = UNKNOWN_GREY  # 4 pixels on the border: open to what lies beyond
    filled = fill_specks(grey, 10)
    assert np.all(filled[10:12, 10:12] == FREE_GREY)
    assert np.all(filled[20:25, 20:25] == UNKNOWN_GREY) and np.all(filled[0:2, 30:32] == UNKNOWN_GREY)
    assert fill_specks(grey, 0) is grey and fill_specks(filled, 10) is filled


def test_framing_fills_the_pockets_in_the_source_and_in_the_model_input() -> None:
    grey = read_map_image(SNAPSHOT)
    plain = frame_map_image(grey, 256)
    filled = frame_map_image(grey, 256, speck_fraction=7e-5)
    assert np.array_equal(frame_map_image(grey, 256, speck_fraction=0.0).image, plain.image)
    assert filled.transform == plain.transform
    assert np.count_nonzero(filled.image == UNKNOWN_GREY) < np.count_nonzero(plain.image == UNKNOWN_GREY)
    inside = _unknown_components(filled.image)[:-1]
    assert np.all(inside > 7e-5 * 256 * 256)
    assert np.all(filled.image[0] == UNKNOWN_GREY) and np.all(filled.image[:, -1] == UNKNOWN_GREY)


@pytest.mark.parametrize("interpolation", ["levels", "nearest"])
def test_a_pocket_in_a_grid_s_free_space_renders_free(interpolation: str) -> None:
    grid = partially_known(kth_grid(), radius_m=8.0)
    open_space = cv2.erode((grid.data == CellState.FREE).astype(np.uint8), np.ones((5, 5), np.uint8))
    free = np.argwhere(open_space > 0)
    row, col = free[len(free) // 2]
    data = grid.data.copy()
    data[row - 1 : row + 2, col - 1 : col + 2] = CellState.UNKNOWN
    holed = grid.with_data(data)
    size = 500 if interpolation == "nearest" else 128
    kept = render_grid(holed, size, interpolation=interpolation, margin_fraction=0.1)
    filled = render_grid(holed, size, interpolation=interpolation, margin_fraction=0.1, speck_fraction=1e-3)
    assert np.array_equal(filled.image, render_grid(grid, size, interpolation=interpolation, margin_fraction=0.1,
                                                    speck_fraction=1e-3).image)
    if interpolation == "nearest":
        pr, pc = (int(v) for v in kept.transform.cell_to_pixel(row, col))
        assert kept.image[pr, pc] == UNKNOWN_GREY and filled.image[pr, pc] == FREE_GREY


def test_a_checkpoint_frames_and_renders_with_its_own_speck_fraction() -> None:
    classifier = load_checkpoint(None)
    grey = read_map_image(SNAPSHOT)
    grid = partially_known(kth_grid(), radius_m=12.0)
    assert classifier.metadata.render.get("speck_fraction", 0.0) == 0.0
    plain = classifier.frame(grey).image
    classifier.metadata.render["speck_fraction"] = 7e-5
    try:
        assert not np.array_equal(classifier.frame(grey).image, plain)
        assert np.array_equal(classifier.frame(grey).image, frame_map_image(grey, classifier.input_size, 0.1, "levels", 7e-5).image)
        rendered = render_grid(grid, classifier.input_size, interpolation="levels", margin_fraction=0.1, speck_fraction=7e-5)
        assert np.array_equal(classifier.render(grid).image, rendered.image)
    finally:
        classifier.metadata.render.pop("speck_fraction")


@pytest.mark.parametrize("fraction", [-1e-5, 0.01, float("nan")])
def test_a_speck_fraction_outside_its_bound_is_named(fraction: float) -> None:
    with pytest.raises(ValueError, match="speck_fraction"):
        frame_map_image(read_map_image(SNAPSHOT), 128, speck_fraction=fraction)
