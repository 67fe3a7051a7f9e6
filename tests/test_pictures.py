"""Issue 19, item 3: a run's pictures explain themselves: saliency overlays at four times the model's input
with colour bars, a caption and the chosen frontier ringed; final_map.png with title, legend, scale bar
and coverage."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from explorekit.config import compose
from explorekit.engine.map_image import _scale_bar_m
from explorekit.nn.model import load_checkpoint
from explorekit.runner import run_episode


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pictures")
    cfg = compose(["map=kth_50052754", "saliency=gradcam", "beta=-2", "tracking=none", "runner.max_decisions=6",
                   "runner.overlay_every=5", "runner.progress=false"])
    run_episode(cfg, folder)
    return folder


def test_overlays_are_large_with_colour_bars_and_the_chosen_frontier(run_dir):
    size = load_checkpoint(None).metadata.input_size
    names = sorted(p.name for p in (run_dir / "overlays").glob("*.png"))
    assert names == ["saliency_0000.png", "saliency_0005.png"]
    picture = cv2.cvtColor(cv2.imread(str(run_dir / "overlays" / "saliency_0000.png")), cv2.COLOR_BGR2RGB)
    assert picture.shape == (44 + 4 * size, 2 * 4 * size + 2 * 86 + 8, 3)
    right = picture[44:, 4 * size + 86 + 8: 2 * 4 * size + 86 + 8]
    ring = np.all(np.abs(right.astype(int) - (230, 0, 0)) < 30, axis=2)
    assert ring.sum() > 50  # the chosen frontier's red ring
    caption = picture[:44]
    assert (caption < 128).any() and (caption == 255).mean() > 0.8  # a caption line of dark text on white


def test_final_map_has_a_title_a_legend_and_a_scale_bar(run_dir):
    picture = cv2.cvtColor(cv2.imread(str(run_dir / "final_map.png")), cv2.COLOR_BGR2RGB).astype(int)
    height, width = picture.shape[:2]
    assert width >= 900 and height > 200
    assert (picture[: height // 12] < 100).any()  # the title above the map
    legend = picture[-height // 8:]
    for colour in ((0, 160, 0), (220, 0, 0), (0, 60, 200)):  # start, end and path marks explained below it
        assert np.all(np.abs(legend - colour) < 40, axis=2).any(), colour
    assert _scale_bar_m(43.0) == 5.0 and _scale_bar_m(86.0) == 10.0 and _scale_bar_m(300.0) == 50.0
