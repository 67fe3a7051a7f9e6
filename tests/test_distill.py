"""Saliency distillation: the loss between our CAM and a reference heat, and reference heat drawn into the model frame."""

from __future__ import annotations

import csv

import cv2
import numpy as np
import pytest
import torch

from explorekit.nn.model import EXPLORED, NOT_EXPLORED
from explorekit.nn.render import FREE_GREY, UNKNOWN_GREY, frame_map_image
from training.data import augment, load_split
from training.distill import class_activation, distillation_loss, shape_loss


def test_the_loss_is_zero_for_the_same_layout_and_two_for_the_opposite_one() -> None:
    heat = np.zeros((2, 64, 64), dtype=np.uint8)
    heat[:, 8:24, 40:56] = 255
    same = torch.from_numpy(cv2.resize(heat[0], (16, 16), interpolation=cv2.INTER_AREA).astype(np.float32) * 3.0 + 1.0)
    cam = torch.stack([same, same.max() - same])
    labels = torch.tensor([NOT_EXPLORED, NOT_EXPLORED])
    assert float(distillation_loss(cam[:1], heat[:1], labels[:1])) == pytest.approx(0.0, abs=1e-5)
    assert float(distillation_loss(cam[1:], heat[1:], labels[1:])) == pytest.approx(2.0, abs=1e-5)
    assert float(distillation_loss(cam, heat, torch.tensor([EXPLORED, EXPLORED]))) == 0.0  # explored maps take no part
    flat = np.zeros_like(heat)
    assert float(distillation_loss(cam, flat, labels)) == 0.0  # no reference heat: no term


def test_the_shape_loss_sees_the_broad_heat_that_pearson_forgives() -> None:
    rows, cols = np.mgrid[0:64, 0:64]
    blob = np.exp(-((rows - 20.0) ** 2 + (cols - 44.0) ** 2) / (2 * 8.0**2))
    heat = np.stack([np.round(255 * blob).astype(np.uint8)] * 2)
    on_grid = torch.from_numpy(cv2.resize(heat[0].astype(np.float32), (16, 16), interpolation=cv2.INTER_AREA))
    labels = torch.tensor([NOT_EXPLORED])
    assert float(shape_loss((on_grid * 3.0 + 1.0)[None], heat[:1], labels)) == pytest.approx(0.0, abs=1e-6)
    broad = torch.sqrt(on_grid)[None]  # the same layout, its low values lifted above the threshold
    target = (on_grid - on_grid.min()) / (on_grid.max() - on_grid.min())
    lifted = (broad[0] - broad.min()) / (broad.max() - broad.min())
    assert float(distillation_loss(broad, heat[:1], labels)) < 0.1
    assert float(shape_loss(broad, heat[:1], labels)) == pytest.approx(float(((lifted - target) ** 2).mean()), rel=1e-3)
    assert int((lifted >= 0.1).sum()) > 1.5 * int((target >= 0.1).sum())  # larger saliency areas
    assert float(shape_loss(broad, heat[:1], labels)) > 0.01
    assert float(shape_loss(broad, heat[:1], torch.tensor([EXPLORED]))) == 0.0  # explored maps take no part
    assert float(shape_loss(broad, np.zeros_like(heat[:1]), labels)) == 0.0  # no reference heat: no term
    assert float(shape_loss(torch.ones_like(broad), heat[:1], labels)) == 0.0  # a flat CAM has no shape to compare


def test_class_activation_is_the_relu_of_the_weighted_feature_sum() -> None:
    features = torch.randn(3, 5, 4, 4)
    weight = torch.randn(2, 5)
    expected = torch.relu((features * weight[NOT_EXPLORED].view(1, 5, 1, 1)).sum(dim=1))
    torch.testing.assert_close(class_activation(features, weight), expected)


def test_reference_heat_is_drawn_into_the_frame_of_its_map_and_follows_augmentation(tmp_path) -> None:
    grey = np.full((500, 500), UNKNOWN_GREY, dtype=np.uint8)
    grey[150:350, 100:400] = FREE_GREY
    heat = np.zeros((125, 125), dtype=np.uint8)
    heat[40:50, 30:40] = 255  # source pixels 160..200 × 120..160, inside the free block
    cv2.imwrite(str(tmp_path / "map.png"), grey)
    cv2.imwrite(str(tmp_path / "heat.png"), heat)
    with (tmp_path / "manifest.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=["path", "split", "label", "saliency"])
        writer.writeheader()
        writer.writerow({"path": "map.png", "split": "train", "label": "not-explored", "saliency": "heat.png"})
    rows = list(csv.DictReader((tmp_path / "manifest.csv").open()))
    split = load_split(tmp_path, rows, "train", 128, heat=True)
    transform = frame_map_image(grey, 128).transform
    hot = np.argwhere(split.heat[0] > 128)
    (r0, c0), (r1, c1) = transform.cell_to_pixel(164, 124), transform.cell_to_pixel(196, 156)
    assert hot.min(axis=0).tolist() >= [r0 - 1, c0 - 1] and hot.max(axis=0).tolist() <= [r1 + 1, c1 + 1]
    images, heats = augment(split.images, np.random.default_rng(3), 1.0, (0.6, 0.6), True, True, split.heat)
    plain = augment(split.images, np.random.default_rng(3), 1.0, (0.6, 0.6), True, True)
    assert np.array_equal(images, plain)  # the heat does not change the draws
    free = images[0] == FREE_GREY
    assert heats[0][~free].max() < 128 <= heats[0][free].max()  # still over the free block after turning and zooming
