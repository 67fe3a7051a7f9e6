"""The gradcam, gradcam_pp and random providers on a real partially explored map, and the paper's reuse rule."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from cnn_fixtures import REPO, kth_grid, make_checkpoint, partially_known
from explorekit.nn.cam import CamError, ClassifierSaliencyMap
from explorekit.nn.model import CheckpointError
from explorekit.nn.render import grid_digest, render_grid
from explorekit.validation import ConfigError
from explorekit_saliency import (
    GradCamPlusPlusSaliency,
    GradCamSaliency,
    NoSaliency,
    RandomSaliency,
    explorekit_register_saliency_providers,
)

SIZE = 128
NOT_EXPLORED_BIAS = (6.0, -6.0)
EXPLORED_BIAS = (-6.0, 6.0)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> str:
    return str(make_checkpoint(tmp_path_factory.mktemp("providers") / "b1.pt", input_size=SIZE, head_weight_scale=0.01))


@pytest.fixture(scope="module")
def grids():
    full = kth_grid()
    return partially_known(full, radius_m=10.0), partially_known(full, radius_m=20.0)


def _set_bias(provider, bias: tuple[float, float]) -> None:
    with torch.no_grad():
        provider.classifier.module.classifier[-1].bias.copy_(torch.tensor(bias))


def _assert_valid(saliency, known, theta: float = 0.1) -> None:
    assert saliency.heat.shape == (SIZE, SIZE) and saliency.heat.dtype == np.float32
    assert 0.0 <= saliency.heat.min() and saliency.heat.max() <= 1.0 and saliency.heat.std() > 0
    assert saliency.transform == render_grid(known, SIZE).transform
    assert saliency.theta == theta
    assert saliency.labels.max() >= 1 and np.all(saliency.area_values[1:] >= theta)
    cells = np.argwhere(known.free)[::500]
    assert all(0.0 <= saliency.value_at_cell(r, c) <= 1.0 for r, c in cells)


@pytest.mark.parametrize(
    ("cls", "options"),
    [
        (GradCamSaliency, {"impl": "auto"}),
        (GradCamSaliency, {"impl": "pytorch_grad_cam", "target_layer": "features.7"}),
        (GradCamPlusPlusSaliency, {}),
        (RandomSaliency, {"statistics": "match_gradcam"}),
    ],
)
def test_classifier_providers_give_valid_tagged_saliency(checkpoint, grids, cls, options) -> None:
    known = grids[0]
    provider = cls(cls.Config(checkpoint=checkpoint, **options), seed=0)
    saliency = provider.compute(known)
    _assert_valid(saliency, known)
    assert isinstance(saliency, ClassifierSaliencyMap)
    assert saliency.weights_sha256 == provider.classifier.weights_sha256
    assert saliency.grid_digest == grid_digest(known) and not saliency.reused
    assert 0.0 <= saliency.p_explored <= 1.0


@pytest.mark.parametrize("cls", [GradCamSaliency, GradCamPlusPlusSaliency])
def test_fast_and_library_paths_agree(checkpoint, grids, cls) -> None:
    fast = cls(cls.Config(checkpoint=checkpoint, impl="fast"))
    library = cls(cls.Config(checkpoint=checkpoint, impl="pytorch_grad_cam"))
    assert fast.uses_fast_path and not library.uses_fast_path
    assert cls(cls.Config(checkpoint=checkpoint)).uses_fast_path  # auto
    a, b = fast.compute(grids[0]), library.compute(grids[0])
    # an untrained network's CAM cancels terms of both signs: fp32 rounding reached 1.3e-4 of the
    # normalised heat on one CPU (the shipped checkpoint agrees to 2e-6); Grad-CAM++'s weights in place
    # of Grad-CAM's move this map's heat by 0.88
    assert np.abs(a.heat - b.heat).max() < 1e-3
    assert np.array_equal(a.labels, b.labels)
    # the fast path folds BatchNorm into the convolutions: the same network up to fp32 rounding
    assert a.p_explored == pytest.approx(b.p_explored, abs=1e-5)


def test_auto_falls_back_to_the_library_off_the_last_block_and_fast_refuses(checkpoint) -> None:
    auto = GradCamSaliency(GradCamSaliency.Config(checkpoint=checkpoint, target_layer="features.6"))
    assert not auto.uses_fast_path
    with pytest.raises(CamError, match="impl=fast is not exact"):
        GradCamSaliency(GradCamSaliency.Config(checkpoint=checkpoint, impl="fast", target_layer="features.6"))
    with pytest.raises(CamError, match="no submodule"):
        GradCamPlusPlusSaliency(GradCamPlusPlusSaliency.Config(checkpoint=checkpoint, target_layer="head.0"))
    assert not GradCamPlusPlusSaliency(GradCamPlusPlusSaliency.Config(checkpoint=checkpoint, target_layer="features.6")).uses_fast_path
    with pytest.raises(ConfigError, match="saliency.impl"):
        GradCamPlusPlusSaliency.Config(checkpoint=checkpoint, impl="backward")


def test_random_is_seeded_matches_gradcam_values_and_ignores_the_layout(checkpoint, grids) -> None:
    known = grids[0]
    config = RandomSaliency.Config(checkpoint=checkpoint)
    first, again, other = (RandomSaliency(config, seed=s) for s in (7, 7, 8))
    maps = [first.compute(known), first.compute(grids[1])]
    np.testing.assert_array_equal(again.compute(known).heat, maps[0].heat)
    np.testing.assert_array_equal(again.compute(grids[1]).heat, maps[1].heat)
    assert not np.array_equal(other.compute(known).heat, maps[0].heat)
    assert not np.array_equal(maps[0].heat, first.compute(known).heat)  # a new draw every call
    gradcam = GradCamSaliency(GradCamSaliency.Config(checkpoint=checkpoint)).compute(known)
    np.testing.assert_allclose(np.sort(maps[0].heat, axis=None), np.sort(gradcam.heat, axis=None), atol=1e-6)
    assert abs(np.corrcoef(maps[0].heat.ravel(), gradcam.heat.ravel())[0, 1]) < 0.5
    assert maps[0].p_explored == pytest.approx(gradcam.p_explored, abs=1e-6)


def test_random_relu_field_needs_no_checkpoint(grids, tmp_path) -> None:
    config = RandomSaliency.Config(checkpoint=str(tmp_path / "absent.pt"), statistics="relu_field", image_size=SIZE)
    provider = RandomSaliency(config, seed=1)
    assert provider.classifier is None
    saliency = provider.compute(grids[0])
    _assert_valid(saliency, grids[0])
    assert saliency.p_explored is None and saliency.heat.max() == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_array_equal(RandomSaliency(config, seed=1).compute(grids[0]).heat, saliency.heat)


def test_last_not_explored_map_is_reused_once_explored(checkpoint, grids) -> None:
    early, later = grids
    provider = GradCamSaliency(GradCamSaliency.Config(checkpoint=checkpoint))
    _set_bias(provider, NOT_EXPLORED_BIAS)
    try:
        not_explored = provider.compute(early)
        assert not_explored.p_explored < 0.5 and not not_explored.reused
        _set_bias(provider, EXPLORED_BIAS)
        reused = provider.compute(later)
        assert reused.reused and reused.p_explored > 0.5
        assert reused.heat is not_explored.heat and reused.labels is not_explored.labels
        assert reused.transform == not_explored.transform
        assert reused.grid_digest == grid_digest(later) != not_explored.grid_digest
        _set_bias(provider, NOT_EXPLORED_BIAS)
        fresh = provider.compute(later)
        assert not fresh.reused and not np.array_equal(fresh.heat, not_explored.heat)
    finally:
        _set_bias(provider, (0.0, 0.0))


def test_explored_at_the_first_call_gives_the_current_map(checkpoint, grids) -> None:
    provider = GradCamSaliency(GradCamSaliency.Config(checkpoint=checkpoint))
    _set_bias(provider, EXPLORED_BIAS)
    try:
        saliency = provider.compute(grids[0])
        assert saliency.p_explored > 0.5 and not saliency.reused
        _assert_valid(saliency, grids[0])
    finally:
        _set_bias(provider, (0.0, 0.0))


def test_every_k_recomputes_on_every_kth_call_only(checkpoint, grids) -> None:
    provider = GradCamSaliency(GradCamSaliency.Config(checkpoint=checkpoint, every_k=3))
    maps = [provider.compute(grids[i % 2]) for i in range(4)]
    assert maps[1] is maps[0] and maps[2] is maps[0]
    assert maps[3] is not maps[0] and maps[3].grid_digest == grid_digest(grids[1])


def test_recompute_fraction_reuses_the_map_until_enough_of_it_changed(checkpoint, grids) -> None:
    eager = GradCamSaliency(GradCamSaliency.Config(checkpoint=checkpoint, recompute_fraction=0.05))
    lazy = GradCamSaliency(GradCamSaliency.Config(checkpoint=checkpoint, recompute_fraction=0.9))
    first, kept = eager.compute(grids[0]), lazy.compute(grids[0])
    assert eager.compute(grids[0]) is first and eager.gate.changed_fraction(grids[0]) == 0.0
    assert 0.05 < eager.gate.changed_fraction(grids[1]) < 0.9
    fresh = eager.compute(grids[1])
    assert fresh is not first and fresh.grid_digest == grid_digest(grids[1])
    assert lazy.compute(grids[1]) is kept


@pytest.mark.parametrize(
    ("cls", "options", "message"),
    [
        (GradCamSaliency, {"recompute_fraction": 2.0}, r"saliency\.recompute_fraction=2\.0 is outside"),
        (GradCamSaliency, {"theta": 1.5}, r"saliency\.theta=1\.5 is outside"),
        (GradCamSaliency, {"threshold": -0.1}, r"saliency\.threshold=-0\.1 is outside"),
        (GradCamSaliency, {"every_k": 0}, r"saliency\.every_k=0 is outside"),
        (GradCamSaliency, {"impl": "cuda"}, r"saliency\.impl='cuda' must be one of"),
        (GradCamPlusPlusSaliency, {"image_size": 8}, r"saliency\.image_size=8 is outside"),
        (RandomSaliency, {"statistics": "uniform"}, r"saliency\.statistics='uniform'"),
        (RandomSaliency, {"blob_cells": 0}, r"saliency\.blob_cells=0"),
    ],
)
def test_bad_options_name_key_value_and_range(cls, options, message) -> None:
    with pytest.raises(ValueError, match=message):
        cls.Config(**options)


def test_missing_checkpoint_says_how_to_train(tmp_path) -> None:
    with pytest.raises(CheckpointError, match="python -m training.train"):
        GradCamSaliency(GradCamSaliency.Config(checkpoint=str(tmp_path / "none.pt")))


def test_plugin_registers_all_providers_without_importing_torch() -> None:
    names = {cls.name for cls in explorekit_register_saliency_providers()}
    assert names == {"none", "gradcam", "gradcam_pp", "random"}
    assert NoSaliency(NoSaliency.Config()).compute(kth_grid()) is None
    env = {**os.environ, "PYTHONPATH": f"{REPO}{os.pathsep}{REPO / 'plugins'}"}
    code = "import sys, explorekit_saliency; assert 'torch' not in sys.modules, 'torch imported'"
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
