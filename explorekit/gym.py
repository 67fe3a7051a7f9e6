"""``explorekit/FrontierExploration-v0``: a Gymnasium environment over the episode stages of
``explorekit.runner``, so learning code explores the same maps, with the same simulator, LiDAR,
saliency and termination criteria, as ``explorekit run``.

Importing this module registers the environment: ``gymnasium.make("explorekit/FrontierExploration-v0",
overrides=["map=procedural", "map.seed=3"])`` builds it from the same Hydra config and overrides as
``explorekit run`` (``config=`` takes a composed config instead).

- One step is one frontier decision. The action is a slot among ``max_frontiers`` candidates (the
  nearest reachable frontiers, nearest first); ``info["action_mask"]`` marks the filled slots. An
  action on an empty slot goes to the nearest frontier and sets ``info["action_valid"]`` False
  (``invalid_action="error"`` raises instead), so agents that do not mask still run.
- The observation is ``explorekit.frontier_observation``'s: the rendered map, per-frontier features
  (IG, path distance, S(f), length) and the pose. IG is the configured strategy's information gain
  (``strategy=ig`` gives the optimistic estimate, ``strategy=ig_star`` the oracle's; NF's is 0).
- The reward of a step is the reachable area it newly covered in m², minus ``time_cost_per_s`` times
  the simulated seconds it took.
- ``terminated``: the run ended ``frontiers_exhausted`` or by a stop-mode criterion other than the time
  budget; ``truncated``: the ``time_budget`` criterion, the simulator's time limit or the runner's
  guards (no progress, ``runner.max_decisions``). ``info["status"]`` and ``info["reason"]`` say which.
- ``reset(seed=s)`` runs the episode of ``explorekit run … seed=s``; ``reset()`` the config's seed
  first, then the next seed after the last one. Driven by ``core_action()`` (the configured strategy's
  choice through u(f)) the environment writes (``save``) the ``curve.csv`` and ``decisions.jsonl`` of
  that run byte for byte.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from omegaconf import DictConfig

from explorekit.config import compose, resolve
from explorekit.engine.map_image import map_with_trajectory
from explorekit.frontier_observation import (
    FEATURES,
    ObservationSettings,
    candidate_slots,
    feature_bounds,
    frontier_features,
    map_image,
    pose_array,
    pose_bounds,
)
from explorekit.plugins import Registry, default_registry
from explorekit.protocols import Observation, Strategy, UtilityStrategy
from explorekit.results import RunResult, write_result
from explorekit.runner import Episode, View, build_components
from explorekit.utility import FrontierScores, score_frontiers
from explorekit.validation import ConfigError, check_choice, check_range

ENV_ID = "explorekit/FrontierExploration-v0"
INVALID_ACTIONS: tuple[str, ...] = ("nearest", "error")
# Statuses that end an episode as a time limit would (Gymnasium's ``truncated``); any other end is ``terminated``.
TRUNCATING_STATUSES: frozenset[str] = frozenset({"time_budget", "truncated"})


def _config(overrides: Sequence[str], config: DictConfig | Mapping[str, Any] | None) -> DictConfig | dict[str, Any]:
    if config is not None and overrides:
        raise ConfigError("give the environment either a composed config or overrides, not both")
    if config is None:
        return compose(list(overrides))
    return config if isinstance(config, DictConfig) else dict(config)


class FrontierExplorationEnv(gymnasium.Env):
    """One exploration episode of ``explorekit run`` as a Gymnasium environment, one step per frontier decision."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        overrides: Sequence[str] = (),
        config: DictConfig | Mapping[str, Any] | None = None,
        *,
        max_frontiers: int = 32,
        image_size: int = 128,
        margin_m: float = 10.0,
        interpolation: str = "blocks",
        include_map: bool = True,
        time_cost_per_s: float = 0.1,
        invalid_action: str = "nearest",
        output_dir: str | Path | None = None,
        render_mode: str | None = None,
        registry: Registry | None = None,
    ) -> None:
        check_range("time_cost_per_s", time_cost_per_s, low=0.0)
        check_choice("invalid_action", invalid_action, INVALID_ACTIONS)
        if render_mode is not None:
            check_choice("render_mode", render_mode, self.metadata["render_modes"])
        self.settings = ObservationSettings(max_frontiers, image_size, margin_m, interpolation, include_map)
        self.time_cost_per_s, self.invalid_action, self.render_mode = float(time_cost_per_s), invalid_action, render_mode
        self.registry = registry or default_registry()
        self.spec_run = resolve(_config(overrides, config), self.registry)
        self.output_dir = Path(output_dir) if output_dir is not None else None
        if self.output_dir is None:
            self.spec_run = replace(self.spec_run, runner=replace(self.spec_run.runner, overlay_every=0))
        k, size = self.settings.max_frontiers, self.settings.image_size
        grid = self.spec_run.map_source.cls(self.spec_run.map_source.config).load().grid
        observed: dict[str, spaces.Space] = {"map": spaces.Box(0, 255, (1, size, size), np.uint8)} if include_map else {}
        self.observation_space = spaces.Dict(observed | {
            "frontiers": spaces.Box(*feature_bounds(grid, k), dtype=np.float32),
            "pose": spaces.Box(*pose_bounds(grid), dtype=np.float32),
        })
        self.action_space = spaces.Discrete(k)
        self.episode: Episode | None = None
        self.view: View | None = None
        self.now: Observation | None = None
        self.scores: FrontierScores | None = None
        self.termination_scores: dict[str, float] = {}
        self.slots = np.zeros(0, dtype=np.int64)
        self._next_seed: int | None = None
        self._wall0 = 0.0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start the episode of ``explorekit run … seed=<seed>`` and return its first decision's observation
        (``options`` are not read: the episode is the config's)."""
        super().reset(seed=seed)
        if seed is not None:
            check_range("seed", seed, low=0, integer=True)
        episode_seed = seed if seed is not None else (self.spec_run.seed if self._next_seed is None else self._next_seed)
        self._next_seed = episode_seed + 1
        spec = replace(self.spec_run, seed=episode_seed, raw={**self.spec_run.raw, "seed": episode_seed})
        self._wall0 = time.perf_counter()
        self.episode = Episode(spec, build_components(spec), self.registry, self.output_dir or Path("."))
        self.episode.start()
        self._advance()
        return self._observation(), self._info()

    def _advance(self) -> None:
        """Observe and score the next decision; end the episode when a criterion fires or no frontier is left."""
        episode = self._running()
        self.view = episode.observe()
        self.now = self.view.observation
        self.termination_scores = episode.score(self.view)
        self.scores, self.slots = None, np.zeros(0, dtype=np.int64)
        if episode.status != "running":
            return
        if not self.view.frontiers:
            episode.note_saliency(self.view)
            episode.end_exhausted()
            return
        self.scores = episode.frontier_scores(self.view)
        self.slots = candidate_slots(self.scores.dist_m, self.settings.max_frontiers)

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Send the robot to the frontier in slot ``action``; returns the next decision's observation."""
        episode, view, scores = self._running(), self.view, self.scores
        if episode.status != "running" or view is None or scores is None:
            raise RuntimeError(f"the episode has ended ({episode.status}: {episode.reason}); call reset()")
        index, valid = self._frontier_index(action)
        coverage0, time0 = episode.recorder.last_coverage, view.observation.time_s
        goal = scores.goal(view.frontiers, index)
        structure = episode.note_saliency(view)
        step = episode.travel(view, goal)
        episode.record(view, goal, step, self.termination_scores, structure)
        self.now, self.scores, self.slots = step.observation, None, np.zeros(0, dtype=np.int64)
        if episode.status == "running":
            self._advance()
        new_m2 = (episode.recorder.last_coverage - coverage0) * episode.reachable_m2
        elapsed = step.observation.time_s - time0
        info = self._info() | {"new_area_m2": new_m2, "elapsed_s": elapsed, "action_valid": valid}
        terminated, truncated = self._ended()
        return self._observation(), float(new_m2 - self.time_cost_per_s * elapsed), terminated, truncated, info

    def _running(self) -> Episode:
        if self.episode is None:
            raise RuntimeError("call reset() before step()")
        return self.episode

    def _frontier_index(self, action: Any) -> tuple[int, bool]:
        """The frontier index of slot ``action`` and whether the slot was filled."""
        if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer, np.ndarray)) \
                or np.ndim(action) != 0 or not np.issubdtype(np.asarray(action).dtype, np.integer):
            raise ValueError(f"action {action!r} must be an integer slot in [0, {self.settings.max_frontiers})")
        slot = int(action)
        if not self.action_space.contains(np.int64(slot)):
            raise ValueError(f"action {slot} is outside the action space Discrete({self.settings.max_frontiers})")
        if slot < len(self.slots):
            return int(self.slots[slot]), True
        if self.invalid_action == "error":
            raise ValueError(f"action {slot} names an empty slot: {len(self.slots)} frontiers at this decision (info['action_mask'])")
        return int(self.slots[0]), False

    def _ended(self) -> tuple[bool, bool]:
        status = self._running().status
        if status == "running":
            return False, False
        return status not in TRUNCATING_STATUSES, status in TRUNCATING_STATUSES

    def _observation(self) -> dict[str, np.ndarray]:
        assert self.view is not None and self.now is not None
        known = self.now.known
        if self.scores is None:
            features = np.zeros((self.settings.max_frontiers, len(FEATURES)), dtype=np.float32)
        else:
            raw = self.scores.raw
            ig = raw.get("ig", np.zeros(len(self.view.frontiers)))
            features, _ = frontier_features(self.view.frontiers, ig, self.scores.dist_m, raw["s"], known.resolution_m,
                                            self.slots, self.settings.max_frontiers)
        observation = {"frontiers": features, "pose": pose_array(self.now.pose)}
        return ({"map": map_image(known, self.settings)} | observation) if self.settings.include_map else observation

    def _info(self) -> dict[str, Any]:
        episode, view, now = self._running(), self.view, self.now
        assert view is not None and now is not None
        return {"action_mask": self.action_masks(), "frontier_ids": [view.frontiers[i].id for i in self.slots],
                "coverage": episode.recorder.last_coverage, "time_s": float(now.time_s),
                "decision": episode.decision, "status": episode.status, "reason": episode.reason}

    def action_masks(self) -> np.ndarray:
        """1 for each slot that holds a frontier at this decision, 0 for the empty ones."""
        mask = np.zeros(self.settings.max_frontiers, dtype=np.int8)
        mask[: len(self.slots)] = 1
        return mask

    def core_action(self, strategy: Strategy | UtilityStrategy | None = None) -> int | None:
        """The slot of the frontier the core would choose through u(f) with ``strategy`` (the configured one
        by default) and the run's β; ``None`` when the episode has ended or that frontier has no slot."""
        episode, view = self._running(), self.view
        if self.scores is None or view is None:
            return None
        scores = self.scores if strategy is None else score_frontiers(strategy, episode.context(view), episode.spec.beta)
        slot = np.flatnonzero(self.slots == scores.best)
        return int(slot[0]) if slot.size else None

    def result(self) -> RunResult:
        """The episode's result as it stands, as ``explorekit run`` would report it."""
        return self._running().result(time.perf_counter() - self._wall0)

    def save(self, output_dir: str | Path) -> Path:
        """Write the episode's ``result.json``, ``curve.csv`` and ``decisions.jsonl`` to ``output_dir``."""
        return write_result(self.result(), Path(output_dir), self._running().records)

    def render(self) -> np.ndarray | None:
        """``rgb_array``: the known map with the trajectory (as ``final_map.png``), RGB uint8."""
        if self.render_mode is None or self.now is None:
            return None
        trajectory = np.array(self._running().trajectory, dtype=np.float64).reshape(-1, 2)
        return np.ascontiguousarray(map_with_trajectory(self.now.known, trajectory)[:, :, ::-1])

    def close(self) -> None:
        """Drop the episode; the environment can be reset again."""
        self.episode, self.view, self.now, self.scores = None, None, None, None


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="explorekit.gym:FrontierExplorationEnv")
