"""``run_episode``: one exploration run, from a validated config to result files on disk.

An ``Episode`` holds the state of a run between its stages, one method each, in the order of the
data flow (DESIGN.md §1): ``observe`` (frontiers, distance field, saliency), ``score`` (termination
criteria, T̄), ``decide`` (the strategy's IG and the core's utility), ``travel`` (the simulator
moves along the path and scans) and ``record`` (the decision log and the guards that end a run);
the coverage curve is recorded after every scan. Core code never reads Hydra state; ``output_dir``
is passed in. Results are written before the ``explorekit_run_end`` observers run.
"""

from __future__ import annotations

import math
import resource
import time
import traceback
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig

from explorekit.config import RunSpec, resolve
from explorekit.engine.blacklist import Blacklist
from explorekit.engine.frontiers import Frontier, snap_to_reachable, unseen_part
from explorekit.engine.grid import FREE, UNKNOWN, OccupancyGrid, Pose2D
from explorekit.engine.map_image import save_final_map
from explorekit.engine.map_index import MapIndex
from explorekit.engine.maps import GroundTruthMap, MapFormatError, StartPoseError, default_start, reachable_area, validate_start
from explorekit.engine.metrics import CoverageTracker, CurveRecorder
from explorekit.engine.planning import distance_field, extract_path
from explorekit.nn.render import known_pixels
from explorekit.nn.saliency import SaliencyMap, area_structure, check_saliency_map
from explorekit.nn.saliency_stats import summarise_saliency
from explorekit.plugins import PluginError, Registry, default_registry
from explorekit.protocols import (
    DecisionContext,
    DecisionState,
    Goal,
    Observation,
    SaliencyProvider,
    ScanEvent,
    ScoringCriterion,
    Simulator,
    StepResult,
    Strategy,
    TerminationCriterion,
    UtilityStrategy,
)
from explorekit.results import DecisionRecord, RunResult, write_result
from explorekit.utility import FrontierScores, frontier_saliency, is_scorable, score_frontiers
from explorekit.validation import ConfigError, ContractViolation


class PluginFailure(RuntimeError):
    """A plugin broke its contract during a run; the message names the plugin."""


# What ``run_episode`` raises for bad input, before any work: the CLI reports these without a traceback.
INPUT_ERRORS: tuple[type[Exception], ...] = (ConfigError, MapFormatError, StartPoseError, PluginError)


@dataclass(frozen=True)
class ActiveCriterion:
    """A termination criterion of the run, its name and its mode (``stop`` ends the run, ``record`` only notes the time)."""

    name: str
    criterion: TerminationCriterion
    mode: str

    @property
    def scores(self) -> bool:
        """Whether it scores maps (``protocols.ScoringCriterion``): its scores are logged and its time is a T̄."""
        return isinstance(self.criterion, ScoringCriterion)


@dataclass(frozen=True)
class Components:
    """The built parts of an episode: the ground truth, the simulator, the start and the plugins' instances."""

    gt: GroundTruthMap
    sim: Simulator
    start: Pose2D
    reachable: np.ndarray
    strategy: Strategy | UtilityStrategy | None
    provider: SaliencyProvider | None
    criteria: tuple[ActiveCriterion, ...]
    fault: PluginFailure | None = None


@dataclass(frozen=True)
class View:
    """What the robot knows at one decision: the output of ``Episode.observe``.

    ``frontiers`` are the reachable, non-blacklisted ones, each at its snapped goal cell;
    ``unreachable`` counts those skipped because no traversable cell reaches them.
    """

    decision: int
    observation: Observation
    robot_cell: tuple[int, int]
    coverage: float
    frontiers: list[Frontier]
    unreachable: int
    distances: np.ndarray
    saliency: SaliencyMap | None


def _with_footprint(clear: np.ndarray, known: OccupancyGrid, robot_cell: tuple[int, int], radius_m: float) -> np.ndarray:
    """The traversable cells ``clear``, plus the free cells under the robot's footprint if it stands off them.

    A robot stopped close to a wall that a noisy scan put too near may stand where it could not be
    sent; the footprint lets the search leave such a spot. Goals are only ever chosen among ``clear``
    cells, so the robot never creeps into space narrower than itself.
    """
    if clear[robot_cell]:
        return clear
    passable = clear.copy()
    reach = int(math.ceil(radius_m / known.resolution_m)) + 1
    r, c = robot_cell
    window = (slice(max(0, r - reach), r + reach + 1), slice(max(0, c - reach), c + reach + 1))
    passable[window] |= known.data[window] == FREE
    return passable


@dataclass(frozen=True)
class OverlayScene:
    """What one decision's overlay shows: its map, saliency, frontiers, the chosen one, and when it was taken."""

    decision: int
    known: OccupancyGrid
    saliency: SaliencyMap
    frontiers: list[Frontier]
    chosen: int | None
    time_s: float
    coverage: float


def _save_overlay(output_dir: Path, scene: OverlayScene) -> None:
    """The paper-style picture of one decision: heatmap, saliency areas, frontiers coloured by S(f), the choice."""
    from explorekit.nn.overlays import decision_overlay, save_png

    p = scene.saliency.p_explored
    caption = (f"decision {scene.decision}, t = {scene.time_s:.0f} s, coverage {100 * scene.coverage:.1f} %"
               + (f", P(explored) = {p:.2f}" if p is not None else ""))
    picture = decision_overlay(scene.known, scene.saliency, [f.centroid_cell for f in scene.frontiers], scene.chosen, caption)
    save_png(output_dir / "overlays" / f"saliency_{scene.decision:04d}.png", picture)


def _stall_reason(stalled: list[DecisionRecord]) -> str:
    """Why the last decisions observed nothing new: a robot that does not move, two goals taken in
    turn, or goals that lead nowhere new."""
    n = len(stalled)
    moved = stalled[-1].distance_m - stalled[0].distance_m
    goals = {tuple(r.goal_cell) for r in stalled if r.goal_cell is not None}
    if moved < 0.5:
        return f"no progress: the robot moved {moved:.2f} m in the last {n} decisions and observed no new cell"
    if len(goals) <= 2:
        return f"oscillation between {len(goals)} goals {sorted(goals)} for {n} decisions without a new cell observed"
    return f"no new cell observed in {n} decisions over {len(goals)} goals (unreachable or unobservable frontiers)"


def _start_pose(spec: RunSpec, gt: GroundTruthMap, robot_radius_m: float) -> Pose2D:
    if spec.start is None:
        return default_start(gt, robot_radius_m)
    return Pose2D(*spec.start)


def build_components(spec: RunSpec) -> Components:
    """Load the map, build the simulator and the plugins of ``spec`` and check the start.

    Raises the input errors (``MapFormatError``, ``StartPoseError``, ``PluginError``, ``ConfigError``) before any
    work. Any other exception from a strategy's, saliency provider's or criterion's constructor (a ``TypeError``
    from a signature the core does not call) is kept as ``fault``, a ``PluginFailure`` naming the plugin, and
    the episode ends ``failed`` at its start.
    """
    gt = spec.map_source.cls(spec.map_source.config).load()
    sim = spec.simulator.cls(spec.simulator.config, gt)
    radius = float(sim.robot_radius_m)
    start = _start_pose(spec, gt, radius)
    validate_start(gt, start, radius, spec.min_reachable_m2)
    parts = Components(gt=gt, sim=sim, start=start, reachable=reachable_area(gt, start, radius), strategy=None, provider=None,
                       criteria=())
    try:
        with _plugin_construction("strategy", spec.strategy.name):
            strategy = spec.strategy.cls(spec.strategy.config)
        if not is_scorable(strategy):
            raise PluginError(f"strategy {spec.strategy.name!r} has neither utility(ctx) nor information_gain(ctx) with alpha "
                              "(explorekit.protocols.Strategy, UtilityStrategy)")
        with _plugin_construction("saliency provider", spec.saliency.name):
            provider = spec.saliency.cls(spec.saliency.config, seed=spec.seed)
        criteria = []
        for sel in spec.criteria:
            with _plugin_construction("termination criterion", sel.name):
                criteria.append(ActiveCriterion(sel.name, sel.cls(sel.config), getattr(sel.config, "mode", "stop")))
    except PluginFailure as failure:
        return replace(parts, fault=failure)
    return replace(parts, strategy=strategy, provider=provider, criteria=tuple(criteria))


@contextmanager
def _plugin_construction(kind: str, name: str) -> Iterator[None]:
    """Input errors pass; anything else a plugin's constructor raises becomes a ``PluginFailure`` naming it."""
    try:
        yield
    except INPUT_ERRORS:
        raise
    except Exception as exc:
        raise PluginFailure(f"{kind} {name!r} could not be constructed: {type(exc).__name__}: {exc}") from exc


@contextmanager
def _plugin_call(kind: str, name: str) -> Iterator[None]:
    """Turn what a plugin raises, or a broken contract, into a ``PluginFailure`` that names the plugin."""
    try:
        yield
    except ContractViolation as exc:
        raise PluginFailure(f"{kind} {name!r} {exc}") from exc
    except Exception as exc:
        raise PluginFailure(f"{kind} {name!r} raised {type(exc).__name__}: {exc}") from exc


class Episode:
    """One run's state between its stages; ``run`` drives them until a criterion, a guard or a fault ends it."""

    def __init__(self, spec: RunSpec, parts: Components, registry: Registry, output_dir: Path) -> None:
        self.spec, self.parts, self.output_dir = spec, parts, output_dir
        self.hook = registry.manager.hook
        res = parts.gt.grid.resolution_m
        self.tracker = CoverageTracker(parts.reachable)
        self.recorder = CurveRecorder()
        self.trajectory: list[tuple[float, float]] = []
        self.timings: dict[str, float] = defaultdict(float)
        self.triggers: dict[str, float | None] = {c.name: None for c in parts.criteria}
        self.records: list[DecisionRecord] = []
        self.saliency_values: list[float] = []
        self.blacklist = Blacklist(parts.gt.grid.shape, spec.frontiers.blacklist_after, spec.frontiers.blacklist_radius_m / res)
        self.min_cells = max(1, int(math.ceil(spec.frontiers.min_size_m / res)))
        self.rng = np.random.default_rng(spec.seed)
        self.unreachable_total = 0
        self.status, self.reason, self.error = "running", "", None
        self.known_cells, self.stale, self.decision = -1, 0, 0
        self.last_overlay: OverlayScene | None = None
        self.index: MapIndex | None = None
        # Observers are registered before the run starts; a hook call with no implementation still
        # costs pluggy's dispatch, at every one of an episode's thousands of scans.
        self.scan_observed = bool(self.hook.explorekit_scan.get_hookimpls())
        self.obs: Observation | None = None

    @contextmanager
    def _timed(self, stage: str) -> Iterator[None]:
        t = time.perf_counter()
        yield
        self.timings[stage] += time.perf_counter() - t

    def _on_scan(self, event: ScanEvent) -> None:
        """After every scan: the map index, the coverage curve and the trajectory; then the scan observers."""
        if self.index is not None:
            self.index.mark(event.window)
        cov = self.tracker.update(event.known.data, event.window)
        self.recorder.record(event.time_s, event.distance_m, cov)
        self.trajectory.append((event.pose.x, event.pose.y))
        if self.scan_observed:
            self.hook.explorekit_scan(event=event)

    @property
    def reachable_m2(self) -> float:
        res = self.parts.gt.grid.resolution_m
        return self.tracker.total * res * res

    def start(self) -> Observation:
        """Announce the run to the observers and reset the simulator at the start pose (its first scan included)."""
        spec, start = self.spec, self.parts.start
        self.hook.explorekit_run_start(
            run_info={"map_id": self.parts.gt.map_id, "seed": spec.seed, "start": [start.x, start.y, start.theta],
                      "config": spec.raw, "reachable_m2": self.reachable_m2},
            output_dir=self.output_dir,
        )
        self.obs = self.parts.sim.reset(seed=spec.seed, start=start, on_scan=self._on_scan)
        self.index = MapIndex(self.obs.known, self.parts.sim.robot_radius_m)
        return self.obs

    def observe(self) -> View:
        """Frontiers, the distance field from the robot and the saliency map of the current known grid."""
        obs, sim, res = self.obs, self.parts.sim, self.parts.gt.grid.resolution_m
        assert obs is not None and self.index is not None, "Episode.start() comes first"
        known = obs.known
        robot_cell = known.world_to_cell(obs.pose.x, obs.pose.y)
        with self._timed("inflate"):
            if known is not self.index.known:
                self.index = MapIndex(known, sim.robot_radius_m)
            self.index.refresh()
            clear = self.index.clear
            passable = _with_footprint(clear, known, robot_cell, sim.robot_radius_m)
        with self._timed("frontiers"):
            raw_frontiers = self.index.frontiers(self.min_cells)
        with self._timed("distance"):
            distances = distance_field(passable, robot_cell, res)
        with self._timed("snap"):
            frontiers, unreachable = self._reachable_frontiers(raw_frontiers, clear, distances)
        with self._timed("saliency"), _plugin_call("saliency provider", self.spec.saliency.name):
            saliency = self.parts.provider.compute(known)
            check_saliency_map(saliency)
        return View(self.decision, obs, robot_cell, self.recorder.last_coverage, frontiers, unreachable, distances, saliency)

    def _reachable_frontiers(self, raw: list[Frontier], clear: np.ndarray, distances: np.ndarray) -> tuple[list[Frontier], int]:
        """The frontiers snapped to a reachable goal cell and not blacklisted, numbered anew; and how many were unreachable."""
        frontiers: list[Frontier] = []
        unreachable = 0
        for f in raw:
            cell = snap_to_reachable(f, clear, distances)
            if cell is None:
                unreachable += 1
            elif not self.blacklist.blocks(f.centroid_cell, cell):
                frontiers.append(Frontier(len(frontiers), f.cells, cell, f.size))
        self.unreachable_total += unreachable
        return frontiers, unreachable

    def state(self, view: View) -> DecisionState:
        """What the termination criteria see at this decision."""
        obs = view.observation
        return DecisionState(obs.known, obs.pose, view.frontiers, obs.time_s, obs.distance_m, view.coverage, view.decision,
                             view.saliency)

    def score(self, view: View) -> dict[str, float]:
        """Run every criterion: note the first time each fires (T̄ for the scoring ones), end the run at
        the first ``stop`` criterion that fires; returns the scoring criteria's scores of this map."""
        state, time_s = self.state(view), view.observation.time_s
        with self._timed("termination"):
            for active in self.parts.criteria:
                with _plugin_call("termination criterion", active.name):
                    fired = bool(active.criterion.check(state))
                if fired and self.triggers[active.name] is None:
                    self.triggers[active.name] = time_s
                if fired and active.mode == "stop" and self.status == "running":
                    self.status, self.reason = active.name, f"{active.name} triggered at {time_s:.1f} s"
        return {c.name: float(c.criterion.last_score) for c in self.parts.criteria
                if c.scores and c.criterion.last_score is not None}

    def context(self, view: View) -> DecisionContext:
        """What the strategy sees at this decision."""
        obs = view.observation
        return DecisionContext(obs.known, self.parts.gt.grid, obs.pose, view.robot_cell, view.frontiers, view.distances,
                               view.saliency, self.parts.sim.lidar, obs.time_s, view.decision, self.rng)

    def frontier_scores(self, view: View) -> FrontierScores:
        """u(f) of every frontier of ``view`` (at least one): the strategy's IG and α (or its own utility), plus β·S(f)."""
        with self._timed("strategy"), _plugin_call("strategy", self.spec.strategy.name):
            return score_frontiers(self.parts.strategy, self.context(view), self.spec.beta)

    def decide(self, view: View) -> Goal | None:
        """The frontier of highest u(f); ``None`` when there is none."""
        if not view.frontiers:
            return None
        scores = self.frontier_scores(view)
        return scores.goal(view.frontiers, scores.best)

    def travel(self, view: View, goal: Goal) -> StepResult:
        """Send the robot along the shortest path to ``goal``; blacklist a goal that keeps failing or
        whose frontier stays unseen from where the robot arrived."""
        path = extract_path(view.distances, goal.cell, self.parts.gt.grid.resolution_m)
        chosen_cells = next(f.cells for f in view.frontiers if f.id == goal.frontier_id)
        with self._timed("simulate"):
            step = self.parts.sim.step(replace(goal, path=path, frontier_cells=chosen_cells))
        self.obs = step.observation
        reached = bool(step.info.get("reached"))
        unseen = unseen_part(self.obs.known, chosen_cells, goal.cell, self.blacklist.radius_cells) if reached else None
        if unseen is not None and len(unseen):
            self.blacklist.ban(goal.cell, unseen)
        elif not reached and not step.info.get("goal_seen", False):
            self.blacklist.fail(goal.cell)
        return step

    def note_saliency(self, view: View, goal: Goal | None = None) -> tuple[Any, ...]:
        """Keep the decision's S(f) values and overlay (``goal``: the chosen frontier, ringed); returns its saliency
        structure for the decision log."""
        saliency = view.saliency
        if saliency is None:
            return ()
        values = frontier_saliency(view.frontiers, saliency).tolist()
        areas = area_structure(saliency, known_pixels(view.observation.known, saliency.transform))
        self.saliency_values.extend(values)
        chosen = next((k for k, f in enumerate(view.frontiers) if goal is not None and f.id == goal.frontier_id), None)
        scene = OverlayScene(view.decision, view.observation.known, saliency, view.frontiers, chosen,
                             float(view.observation.time_s), float(view.coverage))
        every = self.spec.runner.overlay_every
        if every and view.decision % every == 0:
            with self._timed("overlays"):
                _save_overlay(self.output_dir, scene)
        self.last_overlay = scene
        return (areas.areas, areas.area_fractions, areas.all_zero, len(set(values)))

    def record(self, view: View, goal: Goal, step: StepResult, scores: dict[str, float], structure: tuple[Any, ...]) -> None:
        """Log the decision, tell the observers, and end the run when the simulator or a guard says so."""
        obs, runner = step.observation, self.spec.runner
        record = DecisionRecord(view.decision, obs.time_s, obs.distance_m, self.recorder.last_coverage, len(view.frontiers),
                                view.unreachable, goal.frontier_id, goal.cell, goal.utility, dict(goal.terms),
                                bool(step.info.get("reached")), scores, *structure)
        self.records.append(record)
        self.hook.explorekit_decision(record=record)
        self.decision += 1
        now_known = int(np.count_nonzero(obs.known.data != UNKNOWN))
        self.stale = 0 if now_known > self.known_cells else self.stale + 1
        self.known_cells = max(self.known_cells, now_known)
        if step.terminated:
            self.status, self.reason = "terminated", "the simulator ended the episode"
        elif step.truncated:
            self.status, self.reason = "truncated", "the simulator reached its time limit"
        elif self.stale >= runner.no_progress_decisions:
            self.status, self.reason = "truncated", _stall_reason(self.records[-self.stale:])
        elif self.decision >= runner.max_decisions:
            self.status, self.reason = "truncated", f"reached the decision limit runner.max_decisions={runner.max_decisions}"

    def end_exhausted(self) -> None:
        """End the run: no reachable frontier is left."""
        self.status, self.reason = "frontiers_exhausted", "no frontier is left to choose"

    def step(self) -> None:
        """One decision: observe, score, decide, travel, record."""
        view = self.observe()
        scores = self.score(view)
        if self.status != "running":
            return
        goal = self.decide(view)
        structure = self.note_saliency(view, goal)
        if goal is None:
            self.end_exhausted()
            return
        step = self.travel(view, goal)
        self.record(view, goal, step, scores, structure)

    def result(self, wall_time_s: float) -> RunResult:
        """The run's result as it stands."""
        assert self.obs is not None
        curve = self.recorder.curve()
        t_bar = min((t for c in self.parts.criteria if c.scores and (t := self.triggers[c.name]) is not None), default=None)
        return RunResult(
            map_id=self.parts.gt.map_id, seed=self.spec.seed, status=self.status, reason=self.reason, curve=curve,
            a_x=curve.a_table(), t_bar=t_bar, triggers=self.triggers, path_length_m=float(self.obs.distance_m),
            sim_time_s=float(self.obs.time_s), wall_time_s=wall_time_s, decisions=self.decision,
            unreachable_skipped=self.unreachable_total, blacklisted=self.blacklist.count, timings_s=dict(self.timings),
            config=self.spec.raw, trajectory=np.array(self.trajectory, dtype=np.float64).reshape(-1, 2),
            saliency_values=self.saliency_values, error=self.error,
            peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, reachable_m2=self.reachable_m2,
            saliency_structure=summarise_saliency(self.records),
        )

    def run(self, extra: dict[str, Any]) -> RunResult:
        """Start, step until the run ends (a plugin fault ends it ``failed``, its traceback kept), then write
        the result files, the last overlay and the final map, and tell the observers."""
        wall0 = time.perf_counter()
        self.start()
        try:
            if self.parts.fault is not None:
                raise self.parts.fault
            while self.status == "running":
                self.step()
        except Exception as exc:  # noqa: BLE001 - any plugin fault must end the run with its result saved
            self.status, self.reason, self.error = "failed", str(exc), traceback.format_exc()
        result = self.result(time.perf_counter() - wall0)
        assert self.obs is not None
        if self.spec.runner.overlay_every and self.last_overlay is not None:
            _save_overlay(self.output_dir, replace(self.last_overlay, known=self.obs.known))
        write_result(result, self.output_dir, self.records, extra)
        label = self.spec.raw.get("label") or self.spec.strategy.name + (f"+S({self.spec.beta:g})" if self.spec.beta else "")
        title = f"{result.map_id} {label} seed {result.seed}: {result.status}"
        save_final_map(self.obs.known, result.trajectory, self.output_dir / "final_map.png", title, result.final_coverage)
        self.hook.explorekit_run_end(result=result, output_dir=self.output_dir)
        return result


def run_episode(
    cfg: DictConfig | dict[str, Any],
    output_dir: Path | str,
    registry: Registry | None = None,
    observers: tuple[object, ...] = (),
    extra: dict[str, Any] | None = None,
) -> RunResult:
    """Run one episode and write ``result.json``, ``curve.csv``, ``decisions.jsonl`` and ``final_map.png``.

    Bad configuration, maps and start poses raise before the run starts. A plugin that fails during
    the run ends it with status ``failed``; its traceback is saved with the partial result.
    ``observers`` are pluggy plugins implementing the observer hooks, attached for this run only;
    ``extra`` adds keys to ``result.json``.
    """
    registry = registry or default_registry()
    spec = resolve(cfg, registry)
    parts = build_components(spec)
    for plugin in observers:
        registry.manager.register(plugin)
    try:
        return Episode(spec, parts, registry, Path(output_dir)).run(extra or {})
    finally:
        for plugin in observers:
            registry.manager.unregister(plugin)
