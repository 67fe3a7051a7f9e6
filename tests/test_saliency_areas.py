"""Saliency areas and S(f) on hand-made heatmaps (paper §III-C), independent of any provider."""

from __future__ import annotations

import numpy as np
import pytest

from explorekit.engine.transform import ImageTransform
from explorekit.nn.saliency import SaliencyError, area_structure, make_saliency_map, saliency_areas


def _heat() -> np.ndarray:
    heat = np.zeros((20, 20), dtype=np.float32)
    heat[2:5, 2:5] = 0.5  # area A: mean 0.5
    heat[10:12, 10:12] = [[0.2, 0.4], [0.6, 0.8]]  # area B: uneven values, mean 0.5
    heat[15, 15] = 0.3  # area C, touching D only diagonally
    heat[16, 16] = 0.1  # exactly θ: kept
    heat[0, 19] = 0.09  # below θ: dropped
    return heat


def test_threshold_drops_values_below_theta_and_keeps_theta() -> None:
    labels, values = saliency_areas(_heat(), theta=0.1)
    assert labels[0, 19] == 0
    assert labels[16, 16] > 0
    assert values[0] == 0.0


def test_components_are_eight_connected_and_carry_their_mean() -> None:
    labels, values = saliency_areas(_heat(), theta=0.1)
    assert labels.max() == 3
    assert labels[15, 15] == labels[16, 16]  # diagonal neighbours merge
    assert values[labels[3, 3]] == pytest.approx(0.5)
    assert values[labels[10, 10]] == pytest.approx((0.2 + 0.4 + 0.6 + 0.8) / 4)
    assert values[labels[15, 15]] == pytest.approx((0.3 + 0.1) / 2)


def test_higher_theta_splits_an_area_and_changes_its_mean() -> None:
    labels, values = saliency_areas(_heat(), theta=0.5)
    assert labels[10, 10] == 0 and labels[10, 11] == 0
    assert labels[11, 10] == labels[11, 11] > 0
    assert values[labels[11, 10]] == pytest.approx(0.7)


def test_s_of_a_frontier_is_its_area_value_and_zero_outside_every_area() -> None:
    transform = ImageTransform(row_offset=-10.0, col_offset=0.0, scale=2.0, size=(20, 20))
    saliency = make_saliency_map(_heat(), transform, theta=0.1)
    # Cell (row, col) → pixel floor((row + 0.5 + 10) · 2), floor((col + 0.5) · 2).
    assert transform.cell_to_pixel(-9, 1) == (3, 3)
    assert saliency.value_at_cell(-9, 1) == pytest.approx(0.5)
    assert saliency.value_at_cell(-5, 0) == 0.0  # pixel (11, 1): inside the image, outside every area
    assert saliency.value_at_cell(40, 40) == 0.0  # projects outside the image
    np.testing.assert_allclose(saliency.values[2:5, 2:5], 0.5)


@pytest.mark.parametrize(
    ("heat", "message"),
    [
        (np.full((4, 4), np.nan), "NaN"),
        (np.array([[0.0, np.inf], [0.0, 0.0]]), "NaN or infinite"),
        (np.full((4, 4), 1.5), r"\[0, 1\]"),
        (np.zeros((2, 2, 2)), "2-D"),
    ],
)
def test_bad_heatmaps_are_refused(heat: np.ndarray, message: str) -> None:
    with pytest.raises(SaliencyError, match=message):
        saliency_areas(heat)


def test_heatmap_must_match_the_image_size() -> None:
    with pytest.raises(SaliencyError, match="does not match the image size"):
        make_saliency_map(np.zeros((10, 10)), ImageTransform.identity((12, 12)))


def test_area_structure_counts_areas_and_their_share_of_the_known_pixels() -> None:
    heat = np.zeros((20, 20), dtype=np.float32)
    heat[2:6, 2:6] = 0.8  # 16 px, all known
    heat[10:14, 10:20] = 0.5  # 40 px, half of them over the unknown margin
    known = np.zeros((20, 20), dtype=bool)
    known[:, :15] = True  # 300 known pixels
    saliency = make_saliency_map(heat, ImageTransform.identity((20, 20)), theta=0.1)
    structure = area_structure(saliency, known)
    assert structure.areas == 2 and not structure.all_zero
    assert structure.area_fractions == pytest.approx([16 / 300, 20 / 300], abs=1e-6)
    empty = area_structure(make_saliency_map(np.zeros((20, 20)), ImageTransform.identity((20, 20))), known)
    assert empty.areas == 0 and empty.area_fractions == [] and empty.all_zero
    with pytest.raises(SaliencyError, match="does not match"):
        area_structure(saliency, known[:10])
