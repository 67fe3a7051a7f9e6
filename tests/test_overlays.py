"""Overlay pictures: shapes, colours where the areas and frontiers are, PNG and notebook output."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from matplotlib.figure import Figure

from cnn_fixtures import kth_grid, partially_known
from explorekit.nn.overlays import areas_overlay, frontiers_overlay, heatmap_overlay, saliency_panels, save_png, show_overlay
from explorekit.nn.render import render_grid
from explorekit.nn.saliency import make_saliency_map

SIZE = 200


@pytest.fixture(scope="module")
def scene():
    known = partially_known(kth_grid(), radius_m=12.0)
    image, transform = render_grid(known, SIZE)
    heat = np.zeros((SIZE, SIZE), dtype=np.float32)
    heat[40:80, 40:80] = 0.6
    heat[120:140, 150:170] = 0.2
    free = np.argwhere(known.free)
    inside = next(tuple(c) for c in free if 40 <= transform.cell_to_pixel(*c)[0] < 80 and 40 <= transform.cell_to_pixel(*c)[1] < 80)
    outside = next(tuple(c) for c in free if transform.cell_to_pixel(*c)[0] > 150)
    return known, image, make_saliency_map(heat, transform, 0.1), [inside, outside]


def test_overlays_are_rgb_and_colour_only_the_areas(scene) -> None:
    _, image, saliency, centroids = scene
    heat_rgb = heatmap_overlay(image, saliency)
    areas = areas_overlay(image, saliency)
    for picture in (heat_rgb, areas):
        assert picture.shape == (SIZE, SIZE, 3) and picture.dtype == np.uint8
    grey = np.repeat(image[..., None], 3, axis=2)
    np.testing.assert_array_equal(areas[150:, :100], grey[150:, :100])
    assert not np.array_equal(areas[60, 60], grey[60, 60])
    assert not np.array_equal(areas[60, 60], areas[130, 160])  # coloured by value
    with_frontiers = frontiers_overlay(areas, saliency, centroids)
    inside_px = saliency.transform.cell_to_pixel(*centroids[0])
    outside_px = saliency.transform.cell_to_pixel(*centroids[1])
    assert not np.array_equal(with_frontiers[inside_px], with_frontiers[outside_px])


def test_panels_png_and_figure(scene, tmp_path) -> None:
    known, _, saliency, centroids = scene
    panels = saliency_panels(known, saliency, centroids)
    assert panels.shape == (SIZE, 2 * SIZE + 8, 3)
    path = save_png(tmp_path / "sub" / "overlay.png", panels)
    np.testing.assert_array_equal(cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB), panels)
    figure = show_overlay(known, saliency, centroids, title="decision 3")
    assert isinstance(figure, Figure) and len(figure.axes) == 3
    figure.savefig(tmp_path / "figure.png")


def test_mismatched_inputs_are_refused(scene) -> None:
    _, image, saliency, _ = scene
    with pytest.raises(ValueError, match="differ in size"):
        heatmap_overlay(image[:100], saliency)
    with pytest.raises(ValueError, match="RGB uint8"):
        save_png("x.png", image)
