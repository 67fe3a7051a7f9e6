"""The forward-only Grad-CAM equals pytorch-grad-cam's on a real EfficientNet-B1; Grad-CAM++ and refusals."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from cnn_fixtures import REAL_RUNS, kth_grid, make_checkpoint, partially_known
from explorekit.nn.cam import CamError, fast_gradcam, fast_path_problem, frozen_p_explored, library_cam, resolve_layer
from explorekit.nn.frozen_features import frozen_features
from explorekit.nn.model import DEFAULT_CHECKPOINT, load_checkpoint
from explorekit.nn.render import read_map_image, render_grid

SIZE = 224


@pytest.fixture(scope="module")
def classifier(tmp_path_factory):
    return load_checkpoint(make_checkpoint(tmp_path_factory.mktemp("cam") / "b1.pt", input_size=SIZE, seed=3))


@pytest.fixture(scope="module")
def map_input(classifier) -> torch.Tensor:
    return classifier.preprocess(render_grid(partially_known(kth_grid(), radius_m=15.0), SIZE).image)


def test_fast_path_equals_pytorch_grad_cam(classifier, map_input) -> None:
    fast = fast_gradcam(classifier, map_input)
    library = library_cam(classifier, map_input, "gradcam")
    assert fast.heat.shape == library.heat.shape == (SIZE, SIZE)
    assert np.abs(fast.heat - library.heat).max() < 1e-4
    assert fast.p_explored == pytest.approx(library.p_explored, abs=1e-6)
    # Not a degenerate comparison: the CAM ranks pixels, with a real spread of values.
    assert fast.heat.max() == pytest.approx(1.0, abs=1e-5) and fast.heat.min() == 0.0
    assert fast.heat.std() > 0.02 and len(np.unique(fast.heat.round(3))) > 100
    assert 0.0 < float(np.mean(fast.heat >= 0.1)) < 1.0


def test_frozen_copy_equals_the_eager_network_and_is_built_once(classifier, map_input) -> None:
    frozen = fast_gradcam(classifier, map_input)
    eager = fast_gradcam(classifier, map_input, frozen=False)
    assert np.abs(frozen.heat - eager.heat).max() < 1e-4
    assert frozen.logits == pytest.approx(eager.logits, abs=1e-4)
    assert frozen.p_explored == pytest.approx(eager.p_explored, abs=1e-5)
    assert frozen_features(classifier, map_input) is frozen_features(classifier, map_input)
    other = classifier.preprocess(render_grid(partially_known(kth_grid(), radius_m=40.0), SIZE).image)
    assert np.abs(fast_gradcam(classifier, other).heat - fast_gradcam(classifier, other, frozen=False).heat).max() < 1e-4


def test_fast_path_holds_for_the_explored_class_too(classifier, map_input) -> None:
    fast = fast_gradcam(classifier, map_input, target_class=1)
    library = library_cam(classifier, map_input, "gradcam", target_class=1)
    assert np.abs(fast.heat - library.heat).max() < 1e-4


def test_library_leaves_no_hooks_or_gradients_on_the_shared_model(classifier, map_input) -> None:
    library_cam(classifier, map_input, "gradcam_pp")
    layer = classifier.module.features[-1]
    assert not layer._forward_hooks
    assert all(p.grad is None for p in classifier.module.parameters())


def test_forward_only_grad_cam_plus_plus_equals_the_library_on_the_shipped_checkpoint_and_a_real_map() -> None:
    shipped = load_checkpoint(DEFAULT_CHECKPOINT)
    snapshot = shipped.preprocess(shipped.frame(read_map_image(REAL_RUNS / "fr79" / "snapshot_05.png")).image)
    fast, library = fast_gradcam(shipped, snapshot, method="gradcam_pp"), library_cam(shipped, snapshot, "gradcam_pp")
    assert np.abs(fast.heat - library.heat).max() < 1e-4
    assert fast.p_explored == pytest.approx(library.p_explored, abs=1e-5)
    eager = fast_gradcam(shipped, snapshot, method="gradcam_pp", frozen=False)
    assert np.abs(eager.heat - library.heat).max() < 1e-5
    # Grad-CAM++ is not Grad-CAM under another name: the pixel weights move the heat
    assert np.abs(fast.heat - fast_gradcam(shipped, snapshot).heat).max() > 0.05
    with pytest.raises(CamError, match="'scorecam' is not one of"):
        fast_gradcam(shipped, snapshot, method="scorecam")  # type: ignore[arg-type]


def test_grad_cam_plus_plus_gives_a_heatmap_in_unit_range(classifier, map_input) -> None:
    result = library_cam(classifier, map_input, "gradcam_pp")
    assert result.heat.shape == (SIZE, SIZE) and result.heat.dtype == np.float32
    assert result.heat.min() >= 0.0 and result.heat.max() <= 1.0 and result.heat.std() > 0.0
    assert 0.0 <= result.p_explored <= 1.0


def test_library_runs_on_another_target_layer(classifier, map_input) -> None:
    result = library_cam(classifier, map_input, "gradcam", target_layer="features.6")
    assert result.heat.shape == (SIZE, SIZE) and 0.0 <= result.heat.min() <= result.heat.max() <= 1.0


def test_fast_path_refuses_where_it_is_not_exact(classifier, map_input) -> None:
    model = classifier.module
    assert fast_path_problem(model, model.features[-1]) is None
    assert "last feature block" in fast_path_problem(model, resolve_layer(model, "features.6"))
    assert "not a torchvision EfficientNet" in fast_path_problem(torch.nn.Sequential(model.features), model.features[-1])
    training = copy.deepcopy(model).train()
    assert "training mode" in fast_path_problem(training, training.features[-1])
    with_hidden_layer = copy.deepcopy(model)
    with_hidden_layer.classifier = torch.nn.Sequential(torch.nn.Linear(1280, 16), torch.nn.ReLU(), torch.nn.Linear(16, 2))
    assert "not (dropout →) linear" in fast_path_problem(with_hidden_layer, with_hidden_layer.features[-1])
    with pytest.raises(CamError, match="not exact"):
        fast_gradcam(type(classifier)(with_hidden_layer.eval(), classifier.metadata, "x"), map_input)


def test_frozen_p_explored_is_the_fast_paths_and_falls_back_to_the_eager_network(classifier, map_input) -> None:
    assert frozen_p_explored(classifier, map_input) == pytest.approx(fast_gradcam(classifier, map_input).p_explored, abs=1e-12)
    with torch.inference_mode():
        eager = float(torch.softmax(classifier.module(map_input), dim=1)[0, 1])
    assert frozen_p_explored(classifier, map_input) == pytest.approx(eager, abs=2e-5)
    with_hidden_layer = copy.deepcopy(classifier.module)
    with_hidden_layer.classifier = torch.nn.Sequential(torch.nn.Linear(1280, 16), torch.nn.ReLU(), torch.nn.Linear(16, 2))
    other = type(classifier)(with_hidden_layer.eval(), classifier.metadata, "x")
    with torch.inference_mode():
        expected = float(torch.softmax(with_hidden_layer(map_input).double(), dim=1)[0, 1])
    assert frozen_p_explored(other, map_input) == expected


def test_unknown_layers_and_methods_are_named(classifier, map_input) -> None:
    with pytest.raises(CamError, match="no submodule 'decoder'"):
        resolve_layer(classifier.module, "decoder.1")
    with pytest.raises(CamError, match="no submodule '99'"):
        resolve_layer(classifier.module, "features.99")
    with pytest.raises(CamError, match="scorecam"):
        library_cam(classifier, map_input, "scorecam")  # type: ignore[arg-type]


def test_nan_weights_give_a_clear_error(classifier, map_input) -> None:
    broken = copy.deepcopy(classifier.module)
    with torch.no_grad():
        broken.features[-1][0].weight.fill_(float("nan"))
    with pytest.raises(CamError, match="NaN"):
        fast_gradcam(type(classifier)(broken, classifier.metadata, "x"), map_input)
