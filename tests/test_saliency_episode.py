"""Issue 3 acceptance on a bundled map: termination=cnn with each saliency provider and β = −2.

The checkpoint is a freshly initialised B1 built in the test (see cnn_fixtures): it exercises the
whole path, render → CNN → CAM → areas → S(f) → utility, and its outputs are not results.
"""

import json

import pytest

from cnn_fixtures import make_checkpoint
from explorekit.config import compose
from explorekit.nn.saliency_stats import summarise_saliency
from explorekit.results import read_decisions
from explorekit.runner import run_episode


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    """A head that says `not-explored` (P(explored) = 0.27) for every map."""
    return make_checkpoint(tmp_path_factory.mktemp("ckpt") / "b1.pt", input_size=128, head_weight_scale=0.0,
                           head_bias=(1.0, 0.0))


@pytest.fixture(scope="module")
def explored_later_checkpoint(tmp_path_factory):
    """A head that says `explored` (P = 0.73) for every map: T̄ is the first decision."""
    return make_checkpoint(tmp_path_factory.mktemp("ckpt2") / "b1.pt", input_size=128, head_weight_scale=0.0,
                           head_bias=(0.0, 1.0))


@pytest.mark.parametrize("provider", ["gradcam", "gradcam_pp", "random"])
def test_cnn_termination_with_saliency_runs_to_the_end(tmp_path, checkpoint, provider):
    cfg = compose([
        "map=kth_50052754", "tracking=none", "strategy=nf", "beta=-2", f"saliency={provider}",
        f"classifier.checkpoint={checkpoint}", "termination=[frontiers_exhausted,time_budget,cnn]", "runner.overlay_every=25",
    ])
    result = run_episode(cfg, tmp_path)
    assert result.status == "frontiers_exhausted", result.reason
    assert result.final_coverage > 0.99
    assert result.triggers["cnn"] is None  # never explored, so T̄ is null, not 0
    values = result.saliency_values
    assert values and all(0.0 <= v <= 1.0 for v in values)
    decisions = read_decisions(tmp_path / "decisions.jsonl")
    assert all({"alpha_ig", "dist", "beta_s", "s", "ig", "dist_m"} <= set(d["terms"]) for d in decisions)
    assert all(d["terms"]["beta_s"] == pytest.approx(-2 * d["terms"]["s"]) for d in decisions)
    assert all(len(d["saliency_area_fractions"]) == d["saliency_areas"] >= 0 for d in decisions)
    assert all(0.0 < f <= 1.0 for d in decisions for f in d["saliency_area_fractions"])
    assert all(d["saliency_areas"] == 0 for d in decisions if d["saliency_all_zero"])
    assert result.saliency_structure == summarise_saliency(decisions) and result.saliency_structure["decisions"] > 0
    overlays = sorted((tmp_path / "overlays").glob("*.png"))
    assert len(overlays) >= 2
    assert json.loads((tmp_path / "result.json").read_text())["saliency_values"] == values


def test_t_bar_is_recorded_in_record_mode_and_saliency_is_reused(tmp_path, explored_later_checkpoint):
    ck = explored_later_checkpoint
    cfg = compose([
        "map=kth_50052754", "tracking=none", "strategy=nf", "beta=-2", "saliency=gradcam", f"classifier.checkpoint={ck}",
        "termination=[frontiers_exhausted,time_budget,cnn]",
    ])
    result = run_episode(cfg, tmp_path)
    assert result.t_bar == result.triggers["cnn"] == 0.0
    assert result.status == "frontiers_exhausted"  # record mode: the run went on to the end

    stop = compose([
        "map=kth_50052754", "tracking=none", "strategy=nf", "termination=[frontiers_exhausted,time_budget,cnn]",
        f"classifier.checkpoint={ck}", "termination.cnn.mode=stop",
    ])
    stopped = run_episode(stop, tmp_path / "stop")
    assert stopped.status == "cnn" and stopped.decisions == 0


def test_one_recompute_fraction_paces_the_saliency_and_the_criterion(tmp_path, checkpoint):
    cfg = compose([
        "map=kth_50052754", "tracking=none", "strategy=nf", "beta=-2", "saliency=gradcam", f"classifier.checkpoint={checkpoint}",
        "termination=[frontiers_exhausted,time_budget,cnn]", "classifier.recompute_fraction=0.05", "runner.overlay_every=0",
    ])
    assert cfg.saliency.recompute_fraction == cfg.termination.cnn.recompute_fraction == 0.05
    result = run_episode(cfg, tmp_path)
    assert result.status == "frontiers_exhausted" and result.final_coverage > 0.99
    assert result.triggers["cnn"] is None and len(read_decisions(tmp_path / "decisions.jsonl")) == result.decisions


def test_a_bad_recompute_fraction_is_named(tmp_path):
    from explorekit.config import ConfigError

    cfg = compose(["map=kth_50052754", "tracking=none", "classifier.recompute_fraction=1.5"])
    with pytest.raises(ConfigError, match=r"classifier\.recompute_fraction=1\.5 is outside"):
        run_episode(cfg, tmp_path)
