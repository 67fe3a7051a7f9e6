"""Issue 20: the Gymnasium environment over the episode stages, and the ``policy`` strategy that runs a
saved policy in ``explorekit run``, on bundled KTH maps, procedural plans and a map_server folder."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from explorekit.config import compose
from explorekit.gym import ENV_ID, FrontierExplorationEnv
from explorekit.nn.block_render import render_blocks
from explorekit.nn.render import render_grid
from explorekit.policy_file import PolicyFileError, load_policy
from explorekit.runner import INPUT_ERRORS, run_episode
from explorekit.testing import check_strategy
from explorekit_maps.sources import bundled_maps
from explorekit_strategies.policy import LearnedPolicy
from policies import Nearest, save_nearest

EXPLOREKIT = str(Path(sys.executable).with_name("explorekit"))
SMALL_PLAN = ["map=procedural", "map.seed=4", "map.max_side_m=25"]
SOURCES = {
    "bundled": ["map=kth_50052751"],
    "procedural": SMALL_PLAN,
    "map_server": ["map=map_server", f"map.path={bundled_maps()['kth_50052754']}"],
}


@pytest.fixture(scope="module")
def nearest_policy(tmp_path_factory) -> Path:
    return save_nearest(tmp_path_factory.mktemp("policy") / "nearest.pt")


def drive(env: FrontierExplorationEnv, seed: int) -> list[tuple[float, dict]]:
    """Run one episode with the configured strategy's choice; each step's reward and info."""
    env.reset(seed=seed)
    steps, done = [], False
    while not done:
        _, reward, terminated, truncated, info = env.step(env.core_action())
        steps.append((reward, info))
        done = terminated or truncated
    return steps


@pytest.mark.parametrize("source", SOURCES, ids=list(SOURCES))
def test_check_env_passes_on_every_map_source(source):
    env = gymnasium.make(ENV_ID, overrides=SOURCES[source])
    check_env(env.unwrapped)
    obs, info = env.reset(seed=0)
    if source == "bundled":
        known = env.unwrapped.view.observation.known
        assert np.array_equal(obs["map"][0], render_blocks(known, 128, 10.0).image), "the map is the block rendering by default"
        as_classifier = FrontierExplorationEnv(SOURCES[source], interpolation="walls")
        walls = render_grid(known, 128, margin_m=10.0, interpolation="walls").image
        assert np.array_equal(as_classifier.reset(seed=0)[0]["map"][0], walls), "walls: explorekit.nn.render's drawing"
    assert info["action_mask"].sum() == len(info["frontier_ids"]) > 0
    assert np.all(obs["frontiers"][info["action_mask"] == 0] == 0)
    distances = obs["frontiers"][info["action_mask"] == 1, 1]
    assert np.all(np.diff(distances) >= 0), "slots hold the nearest frontiers, nearest first"


def test_the_nf_driven_environment_writes_the_nf_run_byte_for_byte(tmp_path):
    overrides = ["map=kth_50052751", "seed=3", "tracking=none", "runner.overlay_every=0", "runner.progress=false"]
    run = run_episode(compose(overrides), tmp_path / "run")
    env = FrontierExplorationEnv(overrides, include_map=False)
    steps = drive(env, seed=3)
    env.save(tmp_path / "env")
    for name in ("curve.csv", "decisions.jsonl"):
        assert (tmp_path / "env" / name).read_bytes() == (tmp_path / "run" / name).read_bytes(), name
    assert len(steps) == run.decisions and steps[-1][1]["status"] == run.status == "frontiers_exhausted"


def test_the_reward_is_the_new_covered_area_minus_the_time_cost():
    env = FrontierExplorationEnv(SMALL_PLAN, include_map=False, time_cost_per_s=0.5)
    _, first = env.reset(seed=1)
    steps = drive(env, seed=1)
    reachable = env.episode.reachable_m2
    new_area = sum(info["new_area_m2"] for _, info in steps)
    assert new_area == pytest.approx((steps[-1][1]["coverage"] - first["coverage"]) * reachable)
    assert all(reward == pytest.approx(info["new_area_m2"] - 0.5 * info["elapsed_s"]) for reward, info in steps)
    assert sum(info["elapsed_s"] for _, info in steps) == pytest.approx(steps[-1][1]["time_s"] - first["time_s"])
    assert steps[-1][1]["coverage"] > 0.99


def test_the_time_budget_truncates_and_exhausted_frontiers_terminate():
    env = FrontierExplorationEnv([*SMALL_PLAN, "termination.time_budget.budget_s=60"], include_map=False)
    env.reset(seed=0)
    terminated = truncated = False
    while not (terminated or truncated):
        *_, terminated, truncated, info = env.step(0)
    assert truncated and not terminated and info["status"] == "time_budget"
    with pytest.raises(RuntimeError, match="the episode has ended .*call reset"):
        env.step(0)


def test_a_runner_guard_truncates_with_the_observation_after_the_last_travel():
    env = FrontierExplorationEnv([*SMALL_PLAN, "runner.max_decisions=3"], include_map=False)
    env.reset(seed=0)
    for _ in range(3):
        obs, _, terminated, truncated, info = env.step(0)
    assert truncated and not terminated and info["status"] == "truncated" and "runner.max_decisions=3" in info["reason"]
    pose = env.episode.obs.pose
    assert obs["pose"][:2].tolist() == pytest.approx([pose.x, pose.y]) and info["time_s"] == env.episode.obs.time_s
    assert not obs["frontiers"].any() and not info["action_mask"].any()


def test_actions_outside_the_mask_or_the_space_are_handled_as_documented():
    with pytest.raises(RuntimeError, match="reset"):
        FrontierExplorationEnv(SMALL_PLAN, include_map=False).step(0)
    env = FrontierExplorationEnv(SMALL_PLAN, include_map=False, max_frontiers=64)
    _, info = env.reset(seed=0)
    empty = int(info["action_mask"].sum())
    nearest = info["frontier_ids"][0]
    *_, step_info = env.step(empty)
    assert step_info["action_valid"] is False and env.episode.records[-1].goal_frontier == nearest
    for bad, message in [(64, "outside the action space"), (-1, "outside"), (1.5, "must be an integer"), (True, "integer")]:
        with pytest.raises(ValueError, match=message):
            env.step(bad)
    strict = FrontierExplorationEnv(SMALL_PLAN, include_map=False, max_frontiers=64, invalid_action="error")
    _, info = strict.reset(seed=0)
    with pytest.raises(ValueError, match=f"action {empty} names an empty slot: {empty} frontiers"):
        strict.step(empty)
    with pytest.raises(ValueError, match="invalid_action"):
        FrontierExplorationEnv(SMALL_PLAN, invalid_action="skip")


def test_the_policy_strategy_with_a_nearest_policy_reproduces_nf(tmp_path, nearest_policy):
    base = ["map=kth_50052751", "tracking=none", "runner.overlay_every=0", "runner.progress=false"]
    nf = run_episode(compose(base), tmp_path / "nf")
    learned = run_episode(compose([*base, "strategy=policy", f"strategy.path={nearest_policy}", "strategy.ig=nf"]), tmp_path / "policy")
    assert learned.status == nf.status == "frontiers_exhausted"
    assert (tmp_path / "policy" / "curve.csv").read_bytes() == (tmp_path / "nf" / "curve.csv").read_bytes()
    check_strategy(LearnedPolicy, LearnedPolicy.Config(path=str(nearest_policy)), decisions=3)


def test_the_policy_strategy_runs_in_a_multirun(tmp_path, nearest_policy):
    sweep = tmp_path / "sweep"
    proc = subprocess.run([EXPLOREKIT, "run", "-m", *SMALL_PLAN, "strategy=policy", f"strategy.path={nearest_policy}", "seed=0,1",
                           "tracking=none", f"hydra.sweep.dir={sweep}"], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = [json.loads(p.read_text()) for p in sorted(sweep.glob("*/result.json"))]
    assert [(r["config"]["strategy"]["name"], r["seed"], r["status"]) for r in results] == [
        ("policy", 0, "frontiers_exhausted"), ("policy", 1, "frontiers_exhausted")]
    assert all(r["final_coverage"] > 0.99 for r in results)


def test_bad_policy_files_are_refused_with_the_reason(tmp_path):
    with pytest.raises(PolicyFileError, match="does not exist"):
        load_policy(tmp_path / "missing.pt")
    torch.save(Nearest().state_dict(), tmp_path / "weights.pt")
    with pytest.raises(PolicyFileError, match="is not a TorchScript module"):
        load_policy(tmp_path / "weights.pt")
    torch.jit.save(torch.jit.script(Nearest()), str(tmp_path / "bare.pt"))
    with pytest.raises(PolicyFileError, match="has no explorekit_policy.json"):
        load_policy(tmp_path / "bare.pt")
    assert issubclass(PolicyFileError, INPUT_ERRORS), "explorekit run reports it as bad input, exit status 2"
    with pytest.raises(PolicyFileError, match="bare.pt has no explorekit_policy.json"):
        run_episode(compose([*SMALL_PLAN, "tracking=none", "strategy=policy", f"strategy.path={tmp_path / 'bare.pt'}"]), tmp_path / "o")
    assert not (tmp_path / "o").exists(), "refused before the run starts"
