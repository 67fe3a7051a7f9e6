"""The ``cnn`` termination criterion: threshold, every_k, T̄, and sharing P(explored) with the saliency provider."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from cnn_fixtures import kth_grid, make_checkpoint, partially_known
from explorekit.engine.frontiers import Frontier
from explorekit.engine.grid import Pose2D
from explorekit.nn.saliency import make_saliency_map
from explorekit.protocols import DecisionState
from explorekit_saliency import GradCamSaliency
from explorekit_termination.cnn import CnnTermination

SIZE = 128


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory) -> dict[str, str]:
    folder = tmp_path_factory.mktemp("cnn")
    return {
        name: str(make_checkpoint(folder / f"{name}.pt", input_size=SIZE, head_bias=bias, head_weight_scale=0.001))
        for name, bias in {"explored": (-6.0, 6.0), "not_explored": (6.0, -6.0)}.items()
    }


@pytest.fixture(scope="module")
def known():
    return partially_known(kth_grid(), radius_m=15.0)


# A frontier is left, so these are not the last map of a run (which the criterion always reads).
OPEN = [Frontier(0, np.array([[0, 0]]), (0, 0), 1)]


def _state(known, decision: int = 0, time_s: float = 0.0, saliency=None, frontiers=OPEN) -> DecisionState:
    return DecisionState(known, Pose2D(0.0, 0.0), frontiers, time_s, 0.0, 0.5, decision, saliency)


def _criterion(checkpoint: str, **options) -> CnnTermination:
    return CnnTermination(CnnTermination.Config(checkpoint=checkpoint, **options))


def test_explored_when_p_reaches_the_threshold_and_first_time_is_recorded(checkpoints, known) -> None:
    explored = _criterion(checkpoints["explored"])
    assert explored.check(_state(known, decision=0, time_s=12.5))
    assert explored.last_score > 0.99 and explored.last_source == "network"
    assert explored.check(_state(known, decision=1, time_s=20.0))
    assert (explored.first_explored_time_s, explored.first_explored_decision) == (12.5, 0)

    not_explored = _criterion(checkpoints["not_explored"])
    assert not not_explored.check(_state(known))
    assert not_explored.last_score < 0.01 and not_explored.first_explored_time_s is None


def test_threshold_bounds(checkpoints, known) -> None:
    assert _criterion(checkpoints["not_explored"], threshold=0.0).check(_state(known))
    assert not _criterion(checkpoints["explored"], threshold=1.0).check(_state(known))


def test_every_k_repeats_the_last_verdict_in_between(checkpoints, known) -> None:
    criterion = _criterion(checkpoints["not_explored"], every_k=2)
    head = criterion.classifier.module.classifier[-1]
    try:
        assert not criterion.check(_state(known, 0))
        with torch.no_grad():
            head.bias.copy_(torch.tensor([-6.0, 6.0]))
        assert not criterion.check(_state(known, 1))  # skipped: last verdict
        assert criterion.check(_state(known, 2, time_s=3.0))  # evaluated again
        assert criterion.first_explored_decision == 2
    finally:
        with torch.no_grad():
            head.bias.copy_(torch.tensor([6.0, -6.0]))


def test_the_last_map_of_a_run_is_always_read(checkpoints, known) -> None:
    criterion = _criterion(checkpoints["explored"], every_k=10)
    criterion.check(_state(known, 0, saliency=None))
    criterion.last_score = None
    assert criterion.check(_state(known, 1, time_s=7.0, frontiers=[]))
    assert criterion.last_score is not None and criterion.first_explored_time_s == 0.0


def test_every_s_bounds_how_long_a_verdict_stands(checkpoints, known) -> None:
    criterion = _criterion(checkpoints["not_explored"], every_k=1000, every_s=50.0)
    sources = []
    for time_s in (0.0, 30.0, 60.0, 90.0, 115.0):
        criterion.last_source = None
        criterion.check(_state(known, time_s=time_s))
        sources.append(criterion.last_source)
    assert sources == ["network", None, "network", None, "network"]


def test_a_fresh_saliency_map_is_read_even_when_the_gate_is_closed(checkpoints, known) -> None:
    provider = GradCamSaliency(GradCamSaliency.Config(checkpoint=checkpoints["explored"]))
    criterion = _criterion(checkpoints["explored"], every_k=1000)
    criterion.check(_state(known))
    other = partially_known(kth_grid(), radius_m=25.0)
    criterion.last_source = None
    assert criterion.check(_state(other, 1, saliency=provider.compute(other)))
    assert criterion.last_source == "saliency"


def test_recompute_fraction_skips_the_decisions_the_saliency_provider_skips(checkpoints) -> None:
    """With the same classifier.recompute_fraction both gates open together: the criterion keeps
    taking P from the provider's fresh map and never runs a pass of its own."""
    grids = [partially_known(kth_grid(), radius_m=r) for r in (15.0, 15.2, 25.0)]
    provider = GradCamSaliency(GradCamSaliency.Config(checkpoint=checkpoints["explored"], recompute_fraction=0.05))
    criterion = _criterion(checkpoints["explored"], recompute_fraction=0.05)
    sources = []
    for decision, grid in enumerate(grids):
        saliency = provider.compute(grid)
        criterion.last_source = None
        criterion.check(_state(grid, decision, saliency=saliency))
        sources.append(criterion.last_source)
    assert provider.gate.changed_fraction(grids[2]) == 0.0
    assert sources == ["saliency", None, "saliency"]


def test_takes_p_from_the_saliency_map_of_the_same_grid_and_weights(checkpoints, known) -> None:
    provider = GradCamSaliency(GradCamSaliency.Config(checkpoint=checkpoints["explored"]))
    saliency = provider.compute(known)
    criterion = _criterion(checkpoints["explored"])
    assert criterion.check(_state(known, saliency=saliency))
    assert criterion.last_source == "saliency" and criterion.last_score == saliency.p_explored

    # The criterion's own pass runs the same frozen TorchScript copy as the saliency's fast path
    # (explorekit.nn.frozen_features); the eager network agrees with both to float rounding.
    own = _criterion(checkpoints["explored"])
    own.check(_state(known))
    assert own.last_source == "network"
    assert own.last_score == pytest.approx(saliency.p_explored, abs=1e-9)
    eager = GradCamSaliency(GradCamSaliency.Config(checkpoint=checkpoints["explored"], torchscript=False)).compute(known)
    assert own.last_score == pytest.approx(eager.p_explored, abs=2e-5)


def test_runs_the_network_when_the_saliency_does_not_describe_this_map(checkpoints, known) -> None:
    saliency = GradCamSaliency(GradCamSaliency.Config(checkpoint=checkpoints["explored"])).compute(known)
    other_grid = partially_known(kth_grid(), radius_m=25.0)
    untagged = make_saliency_map(saliency.heat, saliency.transform, 0.1, p_explored=0.0)
    cases = {
        "another grid": (checkpoints["explored"], other_grid, saliency),
        "other weights": (checkpoints["not_explored"], known, saliency),
        "untagged map": (checkpoints["explored"], known, untagged),
        "no p_explored": (checkpoints["explored"], known, dataclasses.replace(saliency, p_explored=None)),
    }
    for case, (checkpoint, grid, sal) in cases.items():
        criterion = _criterion(checkpoint)
        criterion.check(_state(grid, saliency=sal))
        assert criterion.last_source == "network", case


def test_shares_the_cached_model_with_the_saliency_provider(checkpoints) -> None:
    provider = GradCamSaliency(GradCamSaliency.Config(checkpoint=checkpoints["explored"]))
    assert _criterion(checkpoints["explored"]).classifier is provider.classifier


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"threshold": 1.5}, r"termination\.cnn\.threshold=1\.5 is outside"),
        ({"mode": "pause"}, r"termination\.cnn\.mode='pause' must be one of 'record', 'stop'"),
        ({"every_k": 0}, r"termination\.cnn\.every_k=0 is outside"),
        ({"recompute_fraction": -0.1}, r"termination\.cnn\.recompute_fraction=-0\.1 is outside"),
        ({"every_s": -5.0}, r"termination\.cnn\.every_s=-5\.0 is outside"),
    ],
)
def test_bad_options_are_named(options, message) -> None:
    with pytest.raises(ValueError, match=message):
        CnnTermination.Config(**options)


def test_defaults_follow_the_paper() -> None:
    config = CnnTermination.Config()
    assert (config.checkpoint, config.threshold, config.mode, config.every_k, config.recompute_fraction, config.every_s) == (
        None, 0.5, "record", 1, 0.0, None)
