"""Conformance checks for plugin authors, as Gymnasium's ``check_env`` is for environments.

Each check builds a component class the way the runner does, runs it through its contract
(``explorekit.protocols``) on a real bundled map, and raises a ``ConformanceError`` naming the first
rule it breaks (``RULES`` says what each rule asks). It returns nothing when every rule holds::

    from explorekit.testing import check_strategy

    def test_my_strategy_keeps_the_contract():
        check_strategy(MyStrategy)

Strategies, saliency providers, termination criteria and simulators are run inside the first
decisions of a real episode (``runner.Episode``, NF on ``map_id`` unless the strategy is the one
checked), next to a second instance built alike, so the checks see what a run would give them.
``config`` is an instance of the component's ``Config`` (default: ``Config()``).
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import math
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from explorekit.config import RunSpec, Selection, compose, resolve
from explorekit.engine.grid import CellState, OccupancyGrid, Pose2D, unknown_like
from explorekit.engine.maps import DEFAULT_MIN_REACHABLE_M2, GroundTruthMap, StartPoseError, default_start, validate_start
from explorekit.nn.saliency import SaliencyMap, check_saliency_map
from explorekit.plugins import default_registry
from explorekit.protocols import (
    DecisionContext,
    DecisionState,
    Goal,
    Observation,
    ScanEvent,
    ScoringCriterion,
    StepResult,
    UtilityStrategy,
)
from explorekit.runner import ActiveCriterion, Components, Episode, PluginFailure, build_components
from explorekit.utility import checked_alpha, is_scorable, per_frontier
from explorekit.validation import ContractViolation

DEFAULT_MAP = "kth_50052754"
DEFAULT_DECISIONS = 6

RULES: dict[str, str] = {
    "component.name": "the class has a non-empty string `name`",
    "component.config": "`Config` is a dataclass that builds with its defaults, and `config` is an instance of it",
    "component.build": "the class builds as its protocol says, from its config",
    "strategy.protocol": "the strategy has `utility(ctx)`, or `information_gain(ctx)` and `alpha`",
    "strategy.alpha": "`alpha` is a number in [0, 1]",
    "strategy.per_frontier": "`information_gain` / `utility` give one number per frontier, in the order of `ctx.frontiers`",
    "strategy.finite": "those numbers are finite",
    "strategy.read_only": "the strategy leaves the context unchanged (grids, distances, frontiers, saliency)",
    "strategy.deterministic": "two instances built alike give the same values on the same decisions (randomness from `ctx.rng`)",
    "strategy.raises": "the strategy does not raise on the decisions of a real episode",
    "saliency.type": "`compute` returns a SaliencyMap or None",
    "saliency.shape": "the heatmap, the area labels and the transform's image size agree",
    "saliency.finite": "heat and area values are finite",
    "saliency.range": "heat lies in [0, 1]",
    "saliency.read_only": "`compute` leaves the known grid unchanged",
    "saliency.deterministic": "two providers built alike with the same seed give the same map of the same grid",
    "saliency.raises": "`compute` does not raise on the known grids of a real episode",
    "termination.mode": "`config.mode`, where it exists, is 'stop' or 'record'",
    "termination.always_on": "`always_on`, where it exists, is a bool; an always-on criterion builds from `Config()`",
    "termination.bool": "`check(state)` returns a bool",
    "termination.score": "a scoring criterion's `last_score` is None or a finite number after each check",
    "termination.read_only": "`check` leaves the state unchanged",
    "termination.deterministic": "two criteria built alike give the same verdicts and scores on the same states",
    "termination.raises": "`check` does not raise on the states of a real episode, nor on one without frontiers",
    "map.type": "`load()` returns a GroundTruthMap whose grid is an OccupancyGrid",
    "map.id": "the map has a non-empty string `map_id`",
    "map.cells": "every cell is -1 (unknown), 0 (free) or 100 (occupied), and some are free",
    "map.rooms": "`rooms` is None or an integer array of the grid's shape",
    "map.deterministic": "two loads give the same map",
    "map.start": "a robot of radius 0.2 m has a default start with enough reachable free space",
    "simulator.attributes": "`robot_radius_m` is a finite number >= 0 and `lidar.range_m` a number > 0",
    "simulator.observation": "reset and step give an Observation: a known grid of the ground truth's shape and resolution, a finite pose",
    "simulator.first_scan": "`reset` calls `on_scan` for its first scan",
    "simulator.scan_window": "known cells change only inside each scan's window, in the grid the observation holds",
    "simulator.step": "`step` returns a StepResult with bool `terminated`/`truncated` and bool `reached`, `goal_seen`, `blocked` in `info`",
    "simulator.clock": "simulated time and distance are finite and never decrease",
    "simulator.deterministic": "two simulators built alike, reset with the same seed and given the same goals, observe the same",
    "simulator.raises": "`reset` and `step` do not raise on the goals of a real episode",
}


class ConformanceError(AssertionError):
    """A component breaks a rule of its contract; ``rule`` is the key of ``RULES`` it breaks."""

    def __init__(self, who: str, rule: str, detail: str) -> None:
        super().__init__(f"{who} breaks rule {rule!r} ({RULES[rule]}): {detail}")
        self.rule = rule
        self.who = who


def _require(condition: bool, who: str, rule: str, detail: str) -> None:
    if not condition:
        raise ConformanceError(who, rule, detail)


def _who(kind: str, cls: type) -> str:
    return f"{kind} {getattr(cls, 'name', None)!r} ({cls.__module__}.{cls.__qualname__})"


def _config(cls: type, config: Any, who: str) -> Any:
    """The component's config: ``config``, or ``Config()``; the class must have a name and a dataclass Config."""
    name = getattr(cls, "name", None)
    _require(isinstance(name, str) and bool(name), who, "component.name", f"name is {name!r}")
    config_cls = getattr(cls, "Config", None)
    _require(isinstance(config_cls, type) and dataclasses.is_dataclass(config_cls), who, "component.config",
             f"Config is {config_cls!r}, not a dataclass")
    if config is None:
        try:
            return config_cls()
        except Exception as exc:  # noqa: BLE001 - any failure to build the defaults breaks the rule
            raise ConformanceError(who, "component.config", f"Config() raised {type(exc).__name__}: {exc}") from exc
    _require(isinstance(config, config_cls), who, "component.config", f"config is a {type(config).__name__}, not a {config_cls.__name__}")
    return config


def _build(build: Callable[[], Any], who: str, how: str) -> Any:
    try:
        return build()
    except Exception as exc:  # noqa: BLE001 - any failure to build breaks the rule
        raise ConformanceError(who, "component.build", f"{how} raised {type(exc).__name__}: {exc}") from exc


def _digest(*arrays: Any) -> str:
    """A hash of arrays' shapes, types and bytes: equal digests mean equal contents."""
    digest = hashlib.sha256()
    for array in arrays:
        if array is not None:
            array = np.ascontiguousarray(array)
            digest.update(f"{array.dtype}{array.shape}".encode() + array.tobytes())
    return digest.hexdigest()


def _context_digest(ctx: DecisionContext) -> str:
    frontiers = [part for f in ctx.frontiers for part in (f.cells, np.array(f.centroid_cell), np.array([f.id, f.size]))]
    heat = None if ctx.saliency is None else ctx.saliency.heat
    return _digest(ctx.known.data, ctx.ground_truth.data, ctx.distances_m, heat, *frontiers)


def _state_digest(state: DecisionState) -> str:
    frontiers = [part for f in state.frontiers for part in (f.cells, np.array(f.centroid_cell))]
    heat = None if state.saliency is None else state.saliency.heat
    return _digest(state.known.data, np.array([state.time_s, state.distance_m, state.coverage, state.decision]), heat, *frontiers)


def _spec(map_id: str, **components: Selection) -> RunSpec:
    """The spec of a short NF episode on ``map_id`` without tracking, overlays or progress output."""
    cfg = compose([f"map={map_id}", "tracking=none", "runner.progress=false", "runner.overlay_every=0"])
    return replace(resolve(cfg, default_registry()), **components)


def _unwrap(failure: PluginFailure, who: str, kind: str) -> ConformanceError:
    """The rule behind a run's ``PluginFailure``: a probe's finding, a contract violation, or a raise."""
    cause = failure.__cause__
    if isinstance(cause, ConformanceError):
        return cause
    if isinstance(cause, ContractViolation):
        return ConformanceError(who, cause.rule, str(cause))
    return ConformanceError(who, f"{kind}.raises", f"raised {type(cause).__name__}: {cause}")


def _drive(episode: Episode, decisions: int, who: str, kind: str) -> Episode:
    """Run up to ``decisions`` decisions of ``episode``; a plugin failure becomes the rule it breaks."""
    episode.start()
    for _ in range(decisions):
        if episode.status != "running":
            break
        try:
            episode.step()
        except PluginFailure as failure:
            raise _unwrap(failure, who, kind) from failure
    return episode


def _components(spec: RunSpec, who: str) -> Components:
    """The parts of the episode of ``spec``, the checked component's own among them."""
    parts = _build(lambda: build_components(spec), who, "building an episode with it")
    if parts.fault is not None:
        cause = parts.fault.__cause__
        raise ConformanceError(who, "component.build", f"building an episode with it raised {type(cause).__name__}: {cause}") \
            from parts.fault
    return parts


def _run(spec: RunSpec, components: Components, decisions: int, who: str, kind: str) -> Episode:
    """Drive the first ``decisions`` decisions of an episode of ``components``, writing into a temporary folder."""
    with tempfile.TemporaryDirectory(prefix="explorekit-check-") as folder:
        return _drive(Episode(spec, components, default_registry(), Path(folder)), decisions, who, kind)


# Strategies -----------------------------------------------------------------------------------------


class _StrategyProbe:
    """Stands in for a strategy in the episode: calls it and a twin on the same decision and checks both."""

    def __init__(self, first: Any, second: Any, who: str) -> None:
        self.first, self.second, self.who = first, second, who
        self.name, self.Config = first.name, type(first).Config
        self.method = "utility" if isinstance(first, UtilityStrategy) else "information_gain"

    @property
    def alpha(self) -> float:
        alpha = checked_alpha(self.first.alpha)
        _require(checked_alpha(self.second.alpha) == alpha, self.who, "strategy.deterministic",
                 f"alpha {alpha} and {self.second.alpha} from two instances")
        return alpha

    def values(self, ctx: DecisionContext) -> np.ndarray:
        before, rng = _context_digest(ctx), copy.deepcopy(ctx.rng)
        first = per_frontier(getattr(self.first, self.method)(ctx), len(ctx.frontiers), self.method)
        _require(_context_digest(ctx) == before, self.who, "strategy.read_only", f"{self.method}(ctx) changed the context")
        second = per_frontier(getattr(self.second, self.method)(replace(ctx, rng=rng)), len(ctx.frontiers), self.method)
        _require(np.array_equal(first, second), self.who, "strategy.deterministic",
                 f"{self.method} gave {first[:4].tolist()} and {second[:4].tolist()} at decision {ctx.decision}")
        return first


class _UtilityProbe(_StrategyProbe):
    def utility(self, ctx: DecisionContext) -> np.ndarray:
        return self.values(ctx)


class _GainProbe(_StrategyProbe):
    def information_gain(self, ctx: DecisionContext) -> np.ndarray:
        return self.values(ctx)


def check_strategy(cls: type, config: Any = None, *, map_id: str = DEFAULT_MAP, decisions: int = DEFAULT_DECISIONS) -> None:
    """Check a strategy class: built as ``cls(config)``, it scores the frontiers of ``decisions`` decisions
    of its own episode on ``map_id`` through the core's utility (β = 0)."""
    who = _who("strategy", cls)
    config = _config(cls, config, who)
    first, second = (_build(lambda: cls(config), who, "cls(config)") for _ in range(2))
    public = sorted(a for a in dir(first) if not a.startswith("_"))
    _require(is_scorable(first), who, "strategy.protocol", f"{type(first).__name__} has {public}")
    probe = (_UtilityProbe if isinstance(first, UtilityStrategy) else _GainProbe)(first, second, who)
    spec = _spec(map_id, strategy=Selection(cls.name, cls, config))
    episode = _run(spec, replace(_components(spec, who), strategy=probe), decisions, who, "strategy")
    _require(bool(episode.records), who, "strategy.raises", "the episode ended before the strategy chose a frontier")


# Saliency providers ---------------------------------------------------------------------------------


def _same_saliency(a: SaliencyMap | None, b: SaliencyMap | None) -> bool:
    if a is None or b is None:
        return a is b
    p_a, p_b = a.p_explored, b.p_explored
    same_p = p_a == p_b or (p_a is not None and p_b is not None and math.isnan(p_a) and math.isnan(p_b))
    return same_p and all(np.array_equal(x, y) for x, y in ((a.heat, b.heat), (a.labels, b.labels), (a.area_values, b.area_values)))


class _SaliencyProbe:
    """Stands in for a provider in the episode: runs it and a twin on each known grid and checks both."""

    def __init__(self, first: Any, second: Any, who: str) -> None:
        self.first, self.second, self.who = first, second, who

    def compute(self, known: OccupancyGrid) -> SaliencyMap | None:
        before = _digest(known.data)
        first = self.first.compute(known)
        _require(_digest(known.data) == before, self.who, "saliency.read_only", "compute(known) changed the known grid")
        check_saliency_map(first)
        second = self.second.compute(known)
        _require(_same_saliency(first, second), self.who, "saliency.deterministic", "two providers built alike gave different maps")
        return first


def check_saliency_provider(cls: type, config: Any = None, *, seed: int = 0, map_id: str = DEFAULT_MAP,
                            decisions: int = DEFAULT_DECISIONS) -> None:
    """Check a saliency provider class: built as ``cls(config, seed=seed)``, it maps the known grid of
    each of ``decisions`` decisions of an NF episode on ``map_id``."""
    who = _who("saliency provider", cls)
    config = _config(cls, config, who)
    first, second = (_build(lambda: cls(config, seed=seed), who, "cls(config, seed=...)") for _ in range(2))
    spec = _spec(map_id, saliency=Selection(cls.name, cls, config))
    _run(spec, replace(_components(spec, who), provider=_SaliencyProbe(first, second, who)), decisions, who, "saliency")


# Termination criteria -------------------------------------------------------------------------------


class _CriterionProbe:
    """Stands in for a criterion in the episode: checks each state with it and a twin, and what both say."""

    def __init__(self, first: Any, second: Any, who: str) -> None:
        self.first, self.second, self.who = first, second, who
        self.name, self.Config = first.name, type(first).Config
        self.last_state: DecisionState | None = None
        if isinstance(first, ScoringCriterion):
            self.last_score: float | None = None

    def verdict(self, criterion: Any, state: DecisionState) -> tuple[bool, float | None]:
        fired = criterion.check(state)
        _require(isinstance(fired, (bool, np.bool_)), self.who, "termination.bool", f"check returned {fired!r}")
        score = getattr(criterion, "last_score", None) if isinstance(criterion, ScoringCriterion) else None
        _require(score is None or (isinstance(score, (int, float, np.floating)) and math.isfinite(score)), self.who,
                 "termination.score", f"last_score is {score!r}")
        return bool(fired), score

    def check(self, state: DecisionState) -> bool:
        before = _state_digest(state)
        first = self.verdict(self.first, state)
        _require(_state_digest(state) == before, self.who, "termination.read_only", "check(state) changed the state")
        second = self.verdict(self.second, state)
        _require(first == second, self.who, "termination.deterministic",
                 f"(verdict, score) {first} and {second} at decision {state.decision}")
        self.last_state = state
        if hasattr(self, "last_score"):
            self.last_score = first[1]
        return first[0]


def _check_criterion_class(cls: type, config: Any, who: str) -> None:
    mode = getattr(config, "mode", "stop")
    _require(mode in ("stop", "record"), who, "termination.mode", f"mode is {mode!r}")
    always_on = getattr(cls, "always_on", False)
    _require(isinstance(always_on, bool), who, "termination.always_on", f"always_on is {always_on!r}")
    if always_on:
        _build(lambda: cls(cls.Config()), who, "an always-on criterion's cls(Config())")


def check_termination_criterion(cls: type, config: Any = None, *, map_id: str = DEFAULT_MAP,
                                decisions: int = DEFAULT_DECISIONS) -> None:
    """Check a termination criterion class: built as ``cls(config)``, it checks the state of each of
    ``decisions`` decisions of an NF episode on ``map_id`` in its mode, then a state without frontiers."""
    who = _who("termination criterion", cls)
    config = _config(cls, config, who)
    _check_criterion_class(cls, config, who)
    first, second = (_build(lambda: cls(config), who, "cls(config)") for _ in range(2))
    probe = _CriterionProbe(first, second, who)
    spec = _spec(map_id)
    components = _components(spec, who)
    others = tuple(c for c in components.criteria if c.name != cls.name)
    active = (ActiveCriterion(cls.name, probe, getattr(config, "mode", "stop")), *others)
    _run(spec, replace(components, criteria=active), decisions, who, "termination")
    assert probe.last_state is not None, "the episode checks its criteria at its first decision"
    try:
        probe.check(replace(probe.last_state, frontiers=[]))
    except ConformanceError:
        raise
    except Exception as exc:  # noqa: BLE001 - what the criterion raises breaks the rule
        raise ConformanceError(who, "termination.raises", f"check of a state without frontiers raised {type(exc).__name__}: {exc}") from exc


# Map sources ----------------------------------------------------------------------------------------


def _check_map(gt: Any, who: str) -> None:
    _require(isinstance(gt, GroundTruthMap) and isinstance(gt.grid, OccupancyGrid), who, "map.type",
             f"load() returned {type(gt).__name__}")
    _require(isinstance(gt.map_id, str) and bool(gt.map_id), who, "map.id", f"map_id is {gt.map_id!r}")
    data = gt.grid.data
    states = np.unique(data)
    allowed = [CellState.UNKNOWN, CellState.FREE, CellState.OCCUPIED]
    _require(bool(np.isin(states, allowed).all()) and bool((data == CellState.FREE).any()), who, "map.cells",
             f"cell values {states[:8].tolist()}")
    rooms = gt.rooms
    _require(rooms is None or (isinstance(rooms, np.ndarray) and rooms.shape == data.shape and np.issubdtype(rooms.dtype, np.integer)),
             who, "map.rooms", f"rooms is {type(rooms).__name__} {getattr(rooms, 'shape', '')} {getattr(rooms, 'dtype', '')}")


def check_map_source(cls: type, config: Any = None) -> None:
    """Check a map source class: built as ``cls(config)``, ``load()`` gives a usable, repeatable map."""
    who = _who("map source", cls)
    config = _config(cls, config, who)
    source = _build(lambda: cls(config), who, "cls(config)")
    first, second = (_build(source.load, who, "load()") for _ in range(2))
    _check_map(first, who)
    same = (second.map_id == first.map_id and _digest(second.grid.data, second.rooms) == _digest(first.grid.data, first.rooms)
            and second.grid.resolution_m == first.grid.resolution_m and second.grid.origin == first.grid.origin)
    _require(same, who, "map.deterministic", "two loads gave different maps")
    try:
        validate_start(first, default_start(first, 0.2), 0.2, DEFAULT_MIN_REACHABLE_M2)
    except StartPoseError as exc:
        raise ConformanceError(who, "map.start", str(exc)) from exc


# Simulators -----------------------------------------------------------------------------------------


class _SimulatorProbe:
    """Stands in for a simulator in the episode: drives it and a twin through the same resets and goals."""

    def __init__(self, first: Any, second: Any, gt: GroundTruthMap, who: str) -> None:
        self.first, self.second, self.gt, self.who = first, second, gt, who
        self.robot_radius_m, self.lidar = first.robot_radius_m, first.lidar
        self.scans = 0
        self.last: Observation | None = None
        self._seen: np.ndarray = unknown_like(gt.grid).data

    def _scan(self, on_scan: Callable[[ScanEvent], None] | None) -> Callable[[ScanEvent], None]:
        def checked(event: ScanEvent) -> None:
            rows, cols = event.window
            changed = event.known.data != self._seen
            changed[rows, cols] = False
            _require(not changed.any(), self.who, "simulator.scan_window",
                     f"{int(changed.sum())} cells changed outside the window {event.window} at {event.time_s:.1f} s")
            self._seen = event.known.data.copy()
            self.scans += 1
            if on_scan is not None:
                on_scan(event)
        return checked

    def _observed(self, obs: Any, twin: Any, what: str) -> Observation:
        _require(isinstance(obs, Observation) and isinstance(obs.known, OccupancyGrid), self.who, "simulator.observation",
                 f"{what} gave {type(obs).__name__}")
        grid = obs.known
        _require(grid.shape == self.gt.grid.shape and grid.resolution_m == self.gt.grid.resolution_m
                 and isinstance(obs.pose, Pose2D) and all(map(math.isfinite, (obs.pose.x, obs.pose.y, obs.pose.theta))),
                 self.who, "simulator.observation", f"{what} gave a {grid.shape} grid at {grid.resolution_m} m and pose {obs.pose}")
        _require(np.array_equal(grid.data, self._seen), self.who, "simulator.scan_window", f"{what} changed known cells without a scan")
        last = self.last or Observation(grid, obs.pose, 0.0, 0.0)
        _require(math.isfinite(obs.time_s) and math.isfinite(obs.distance_m) and obs.time_s >= last.time_s
                 and obs.distance_m >= last.distance_m, self.who, "simulator.clock",
                 f"{what} went from {last.time_s} s, {last.distance_m} m to {obs.time_s} s, {obs.distance_m} m")
        same = (isinstance(twin, Observation) and np.array_equal(twin.known.data, grid.data) and twin.pose == obs.pose
                and (twin.time_s, twin.distance_m) == (obs.time_s, obs.distance_m))
        _require(same, self.who, "simulator.deterministic", f"two simulators observed differently after {what}")
        self.last = obs
        return obs

    def reset(self, *, seed: int, start: Pose2D, on_scan: Callable[[ScanEvent], None] | None = None) -> Observation:
        with _raising(self.who, "reset"):
            obs = self.first.reset(seed=seed, start=start, on_scan=self._scan(on_scan))
            twin = self.second.reset(seed=seed, start=start)
        _require(self.scans > 0, self.who, "simulator.first_scan", "reset did not call on_scan")
        return self._observed(obs, twin, "reset")

    def step(self, goal: Goal) -> StepResult:
        with _raising(self.who, "step"):
            result = self.first.step(goal)
            twin = self.second.step(goal)
        _require(isinstance(result, StepResult), self.who, "simulator.step", f"step returned {type(result).__name__}")
        flags = [result.terminated, result.truncated, *(result.info.get(k) for k in ("reached", "goal_seen", "blocked"))]
        _require(all(isinstance(f, (bool, np.bool_)) for f in flags), self.who, "simulator.step",
                 f"terminated, truncated, reached, goal_seen, blocked are {flags}")
        self._observed(result.observation, getattr(twin, "observation", None), f"step {goal.frontier_id}")
        return result


@contextmanager
def _raising(who: str, call: str) -> Iterator[None]:
    try:
        yield
    except ConformanceError:
        raise
    except Exception as exc:  # noqa: BLE001 - what the simulator raises breaks the rule
        raise ConformanceError(who, "simulator.raises", f"{call} raised {type(exc).__name__}: {exc}") from exc


def check_simulator(cls: type, config: Any = None, *, map_id: str = DEFAULT_MAP, decisions: int = DEFAULT_DECISIONS) -> None:
    """Check a simulator class: built as ``cls(config, ground_truth)`` on ``map_id``, it runs the resets,
    scans and goals of ``decisions`` decisions of an NF episode."""
    who = _who("simulator", cls)
    config = _config(cls, config, who)
    spec = _spec(map_id, simulator=Selection(cls.name, cls, config))
    components = _components(spec, who)
    gt = components.gt
    first, second = (_build(lambda: cls(config, gt), who, "cls(config, ground_truth)") for _ in range(2))
    radius, lidar_range = getattr(first, "robot_radius_m", None), getattr(getattr(first, "lidar", None), "range_m", None)
    _require(isinstance(radius, (int, float)) and math.isfinite(radius) and radius >= 0
             and isinstance(lidar_range, (int, float)) and lidar_range > 0, who, "simulator.attributes",
             f"robot_radius_m is {radius!r}, lidar.range_m is {lidar_range!r}")
    episode = _run(spec, replace(components, sim=_SimulatorProbe(first, second, gt, who)), decisions, who, "simulator")
    _require(bool(episode.records), who, "simulator.raises", "the episode ended before its first step")
