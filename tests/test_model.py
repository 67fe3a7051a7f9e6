"""Checkpoint round trip and the errors for missing, truncated, corrupted and foreign checkpoints."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torchvision

from cnn_fixtures import REAL_RUNS, calibrated_state_dict, kth_grid, make_checkpoint, partially_known
from explorekit.nn.model import (
    CHECKPOINT_FORMAT,
    CLASS_NAMES,
    DEFAULT_CHECKPOINT,
    CheckpointError,
    CheckpointMetadata,
    Classifier,
    build_model,
    configure_torch_threads,
    get_classifier,
    load_checkpoint,
    save_checkpoint,
    weights_sha256,
)
from explorekit.nn.render import frame_map_image, read_map_image, render_grid, render_options
from training.data import load_framed_split


def test_round_trip_keeps_weights_metadata_and_predictions(tmp_path) -> None:
    original = build_model()
    original.load_state_dict(calibrated_state_dict(128))
    original.eval()
    metadata = CheckpointMetadata(input_size=128, label_rule_version="test-untrained", metrics={"accuracy": 0.5})
    classifier = load_checkpoint(save_checkpoint(tmp_path / "b1.pt", original, metadata))
    loaded = classifier.module.state_dict()
    assert all(torch.equal(loaded[name], tensor) for name, tensor in original.state_dict().items())
    assert classifier.metadata.class_names == CLASS_NAMES
    assert classifier.metadata.input_size == 128
    assert classifier.metadata == metadata
    assert classifier.metadata.normalisation == {"mean": [0.485, 0.456, 0.406], "std": [0.229, 0.224, 0.225]}
    assert classifier.weights_sha256 == weights_sha256(original.state_dict())
    assert not classifier.module.training
    image = render_grid(partially_known(kth_grid()), 128).image
    with torch.inference_mode():
        expected = torch.softmax(original(classifier.preprocess(image)), dim=1)[0, 1].item()
    assert classifier.p_explored(image) == pytest.approx(expected, abs=1e-6)


def test_preprocessing_is_grey_to_three_channels_with_imagenet_normalisation(tmp_path) -> None:
    classifier = load_checkpoint(make_checkpoint(tmp_path / "b1.pt", input_size=128))
    image = np.full((128, 128), 254, dtype=np.uint8)
    x = classifier.preprocess(image)
    assert x.shape == (1, 3, 128, 128) and x.dtype == torch.float32
    expected = (254 / 255 - torch.tensor([0.485, 0.456, 0.406])) / torch.tensor([0.229, 0.224, 0.225])
    torch.testing.assert_close(x[0, :, 10, 10], expected)
    with pytest.raises(ValueError, match=r"shape \(128, 128\)"):
        classifier.preprocess(np.zeros((129, 128), dtype=np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        classifier.preprocess(np.zeros((128, 128), dtype=np.float32))


def test_missing_checkpoint_says_how_to_train_one(tmp_path) -> None:
    with pytest.raises(CheckpointError, match=r"does not exist.*python -m training\.train"):
        load_checkpoint(tmp_path / "nope.pt")
    with pytest.raises(CheckpointError, match="python -m training.train"):
        get_classifier(tmp_path / "nope.pt")
    assert DEFAULT_CHECKPOINT.name == "termination_b1.pt" and DEFAULT_CHECKPOINT.parent.name == "data"


def test_truncated_checkpoint(tmp_path) -> None:
    path = make_checkpoint(tmp_path / "b1.pt", input_size=128)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="truncated or corrupt"):
        load_checkpoint(path)


def test_flipped_weight_bytes_fail_the_hash(tmp_path) -> None:
    path = make_checkpoint(tmp_path / "b1.pt", input_size=128)
    payload = torch.load(path, weights_only=True)
    payload["state_dict"]["classifier.1.weight"][0, 0] += 1.0
    torch.save(payload, path)
    with pytest.raises(CheckpointError, match="corrupt: its weights hash"):
        load_checkpoint(path)


def test_other_architecture_and_other_classes_are_refused(tmp_path) -> None:
    resnet = torchvision.models.resnet18(weights=None, num_classes=2)
    bare = tmp_path / "bare.pt"
    torch.save(resnet.state_dict(), bare)
    with pytest.raises(CheckpointError, match="not an explorekit termination checkpoint"):
        load_checkpoint(bare)

    labelled = tmp_path / "resnet.pt"
    save_checkpoint(labelled, resnet, CheckpointMetadata(architecture="torchvision.resnet18", input_size=128))
    with pytest.raises(CheckpointError, match="'torchvision.resnet18' model; explorekit needs"):
        load_checkpoint(labelled)

    mislabelled = tmp_path / "lying.pt"
    save_checkpoint(mislabelled, resnet, CheckpointMetadata(input_size=128))
    with pytest.raises(CheckpointError, match="do not fit that network"):
        load_checkpoint(mislabelled)

    swapped = tmp_path / "swapped.pt"
    save_checkpoint(swapped, build_model(), CheckpointMetadata(input_size=128, class_names=("explored", "not-explored")))
    with pytest.raises(CheckpointError, match="in this order"):
        load_checkpoint(swapped)


def test_pickled_objects_beyond_plain_data_are_refused(tmp_path) -> None:
    path = make_checkpoint(tmp_path / "b1.pt", input_size=128)
    payload = torch.load(path, weights_only=True)
    payload["metadata"]["metrics"] = {"accuracy": np.float64(0.9)}
    torch.save(payload, path)
    with pytest.raises(CheckpointError, match="holds a Python object .*numpy"):
        load_checkpoint(path)


def test_a_file_of_another_format_version_is_refused(tmp_path) -> None:
    path = make_checkpoint(tmp_path / "b1.pt", input_size=128)
    payload = torch.load(path, weights_only=True)
    assert payload["format"] == CHECKPOINT_FORMAT
    payload["format_version"] = 99
    torch.save(payload, path)
    with pytest.raises(CheckpointError, match="format_version 99"):
        load_checkpoint(path)


def test_shared_loader_returns_one_model_per_file_and_reloads_a_rewritten_file(tmp_path) -> None:
    path = make_checkpoint(tmp_path / "b1.pt", input_size=128)
    first = get_classifier(path)
    assert get_classifier(str(path)) is first
    make_checkpoint(path, input_size=128, head_bias=(1.0, -1.0))
    second = get_classifier(path)
    assert second is not first and second.weights_sha256 != first.weights_sha256


def test_thread_count_is_explicit(monkeypatch) -> None:
    before = torch.get_num_threads()
    try:
        assert configure_torch_threads(1) == 1 and torch.get_num_threads() == 1
        monkeypatch.setenv("EXPLOREKIT_TORCH_THREADS", "2")
        assert configure_torch_threads() == 2
        monkeypatch.setenv("EXPLOREKIT_TORCH_THREADS", "many")
        with pytest.raises(ValueError, match="EXPLOREKIT_TORCH_THREADS"):
            configure_torch_threads()
        with pytest.raises(ValueError, match="outside"):
            configure_torch_threads(0)
    finally:
        torch.set_num_threads(before)


def test_a_render_that_names_no_interpolation_is_read_one_way_for_images_grids_and_training(tmp_path) -> None:
    snapshot = REAL_RUNS / "fr79" / "snapshot_15.png"
    render = {"margin_fraction": 0.1}
    classifier = Classifier(torch.nn.Identity(), CheckpointMetadata(input_size=128, render=render), "")
    grey = read_map_image(snapshot)
    nearest = frame_map_image(grey, 128, 0.1, "nearest").image
    assert not np.array_equal(nearest, frame_map_image(grey, 128, 0.1, "levels").image)
    np.testing.assert_array_equal(classifier.frame(grey).image, nearest)
    (tmp_path / "map.png").write_bytes(snapshot.read_bytes())
    rows = [{"path": "map.png", "split": "val", "label": "not-explored"}]
    np.testing.assert_array_equal(load_framed_split(tmp_path, rows, "val", 128, render).images[0], nearest)
    assert render_options(render)["interpolation"] == "nearest"
