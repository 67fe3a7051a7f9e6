"""The classifier's input channels: the grey copies of old checkpoints, and the frontier encodings."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from cnn_fixtures import REAL_RUNS, kth_grid, make_checkpoint, partially_known
from explorekit.engine.frontiers import frontier_mask
from explorekit.nn.input_encoding import encode
from explorekit.nn.model import CheckpointError, CheckpointMetadata, load_checkpoint
from explorekit.nn.render import FREE_GREY, OCCUPIED_GREY, UNKNOWN_GREY, load_map_image, render_grid


def test_frontier_channel_marks_free_pixels_beside_unknown_and_the_wall_channel_marks_walls() -> None:
    image = np.full((6, 8), FREE_GREY, dtype=np.uint8)
    image[:, 6:] = UNKNOWN_GREY
    image[0, :] = OCCUPIED_GREY
    channels = encode(torch.from_numpy(image).unsqueeze(0), "frontier")[0]
    assert channels.shape == (3, 6, 8)
    torch.testing.assert_close(channels[0], torch.from_numpy(image).float() / 255)
    frontier = channels[1].numpy().astype(bool)
    expected = np.zeros_like(frontier)
    expected[1:, 5] = True  # the free column that touches the unknown block; the wall row is not free
    assert np.array_equal(frontier, expected)
    assert np.array_equal(channels[2].numpy().astype(bool), image == OCCUPIED_GREY)


def test_long_frontier_channel_keeps_an_opening_and_drops_a_pinhole() -> None:
    image = np.full((256, 256), FREE_GREY, dtype=np.uint8)
    image[:, 200:] = UNKNOWN_GREY
    image[50, 40:60] = OCCUPIED_GREY
    image[51, 50] = UNKNOWN_GREY  # a pinhole under a wall: its 5 free neighbours are a frontier run under 256 / 32
    grey = torch.from_numpy(image).unsqueeze(0)
    every, long = encode(grey, "frontier")[0], encode(grey, "long_frontier")[0]
    assert every[1, 51:53, 49:52].sum() == 5 and long[1, 51:53, 49:52].sum() == 0
    assert torch.equal(long[1, :, 199], torch.ones(256)) and long[1].sum() == 256
    assert torch.equal(every[[0, 2]], long[[0, 2]])


def test_long_frontier_channel_drops_the_short_runs_of_a_complete_real_slam_map() -> None:
    image = load_map_image(sorted((REAL_RUNS / "fr79").glob("*.png"))[-1], 256)
    grey = torch.from_numpy(image).unsqueeze(0)
    every, long = encode(grey, "frontier")[0, 1].bool(), encode(grey, "long_frontier")[0, 1].bool()
    assert bool((long <= every).all())
    assert 0 < long.sum() < 0.8 * every.sum()


def test_grey_encoding_copies_the_grey_value_to_three_channels() -> None:
    image = np.array([[0, 205], [254, 128]], dtype=np.uint8)
    channels = encode(torch.from_numpy(image).unsqueeze(0), "grey")[0]
    for c in range(3):
        torch.testing.assert_close(channels[c], torch.from_numpy(image).float() / 255)


def test_frontier_pixels_of_a_rendered_kth_map_lie_on_its_frontiers() -> None:
    grid = kth_grid()
    known = partially_known(grid, radius_m=15.0)
    rendered = render_grid(known, 128, interpolation="walls")
    frontier = encode(torch.from_numpy(rendered.image).unsqueeze(0), "frontier")[0, 1].numpy().astype(bool)
    assert frontier.sum() > 20
    pixels = np.zeros((128, 128), dtype=bool)
    for row, col in np.argwhere(frontier_mask(known)):
        prow, pcol = rendered.transform.cell_to_pixel(row, col)
        if rendered.transform.contains_pixel(prow, pcol):
            pixels[prow, pcol] = True
    near = torch.nn.functional.max_pool2d(torch.from_numpy(pixels)[None, None].float(), 5, 1, 2)[0, 0].numpy() > 0
    assert np.mean(near[frontier]) > 0.95
    complete = render_grid(grid, 128, interpolation="walls").image
    assert encode(torch.from_numpy(complete).unsqueeze(0), "frontier")[0, 1].sum() < 0.5 * frontier.sum()


def test_checkpoint_keeps_its_encoding_and_inference_follows_it(tmp_path) -> None:
    path = make_checkpoint(tmp_path / "b1.pt", input_size=128)
    assert load_checkpoint(path).metadata.encoding == "grey"
    payload = torch.load(path, weights_only=True)
    payload["metadata"]["encoding"] = "frontier"
    torch.save(payload, path)
    classifier = load_checkpoint(path)
    image = render_grid(partially_known(kth_grid()), 128, interpolation="walls").image
    x = classifier.preprocess(image)
    expected = classifier.normalise(encode(torch.from_numpy(image).unsqueeze(0), "frontier"))
    assert torch.equal(x, expected)
    assert not torch.equal(x[0, 0], x[0, 1])
    payload["metadata"]["encoding"] = "long_frontier"
    torch.save(payload, path)
    assert torch.equal(load_checkpoint(path).preprocess(image),
                       classifier.normalise(encode(torch.from_numpy(image).unsqueeze(0), "long_frontier")))
    payload["metadata"]["encoding"] = "rgb"
    torch.save(payload, path)
    with pytest.raises(CheckpointError, match="encoding='rgb' is not one of"):
        load_checkpoint(path)
    with pytest.raises(CheckpointError, match="encoding"):
        CheckpointMetadata(encoding="one-hot")
