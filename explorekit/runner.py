"""``run_episode``: one exploration run, from a validated config to result files on disk.

The loop (DESIGN.md §1): detect frontiers → distance field → saliency → termination → strategy →
simulator step, recording the coverage curve after every scan. Core code never reads Hydra state;
``output_dir`` is passed in. Results are written before the ``explorekit_run_end`` observers run.
"""

from __future__ import annotations

import math
import resource
import time
import traceback
from collections import defaultdict
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig

from explorekit.config import RunSpec, resolve
from explorekit.blacklist import Blacklist
from explorekit.frontiers import Frontier, snap_to_reachable, unseen_part
from explorekit.grid import FREE, UNKNOWN, OccupancyGrid, Pose2D
from explorekit.map_image import save_final_map
from explorekit.maps import GroundTruthMap, default_start, reachable_area, validate_start
from explorekit.map_index import MapIndex
from explorekit.metrics import CoverageTracker, CurveRecorder
from explorekit.planning import distance_field, extract_path
from explorekit.plugins import PluginError, Registry, default_registry
from explorekit.protocols import DecisionContext, DecisionState, ScoringCriterion
from explorekit.results import DecisionRecord, RunResult, write_result
from explorekit.render import known_pixels
from explorekit.saliency import SaliencyMap, area_structure
from explorekit.saliency_stats import summarise_saliency
from explorekit.utility import StrategyOutputError, choose, is_scorable


class PluginFailure(RuntimeError):
    """A plugin broke its contract during a run; the message names the plugin."""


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


def _save_overlay(output_dir: Path, decision: int, known: OccupancyGrid, saliency: Any, frontiers: list[Frontier]) -> None:
    """The paper-style picture of one decision: heatmap, saliency areas, frontiers coloured by S(f)."""
    from explorekit.overlays import saliency_panels, save_png

    folder = output_dir / "overlays"
    folder.mkdir(parents=True, exist_ok=True)
    save_png(folder / f"saliency_{decision:04d}.png", saliency_panels(known, saliency, [f.centroid_cell for f in frontiers]))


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


def _check_saliency(saliency: Any, provider: str) -> None:
    """A provider's map must be a SaliencyMap with a finite heatmap in [0, 1] and areas of its shape."""
    if saliency is None:
        return
    if not isinstance(saliency, SaliencyMap):
        raise PluginFailure(f"saliency provider {provider!r} returned {type(saliency).__name__}, expected SaliencyMap or None")
    heat = np.asarray(saliency.heat)
    if heat.shape != tuple(saliency.transform.size) or saliency.labels.shape != heat.shape:
        raise PluginFailure(f"saliency provider {provider!r} returned a heatmap of shape {heat.shape}, labels of shape "
                            f"{saliency.labels.shape} and an image of size {tuple(saliency.transform.size)}; they must agree")
    values = np.asarray(saliency.area_values)
    if not (np.all(np.isfinite(heat)) and np.all(np.isfinite(values))):
        raise PluginFailure(f"saliency provider {provider!r} returned NaN or infinite saliency values")
    if heat.size and (heat.min() < 0 or heat.max() > 1):
        raise PluginFailure(f"saliency provider {provider!r} returned heat outside [0, 1]: [{heat.min():.3g}, {heat.max():.3g}]")


def _start_pose(spec: RunSpec, gt: GroundTruthMap, robot_radius_m: float) -> Pose2D:
    if spec.start is None:
        return default_start(gt, robot_radius_m)
    return Pose2D(*spec.start)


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
    output_dir = Path(output_dir)
    spec = resolve(cfg, registry)
    gt = spec.map_source.cls(spec.map_source.config).load()
    sim = spec.simulator.cls(spec.simulator.config, gt)
    radius = float(sim.robot_radius_m)
    start = _start_pose(spec, gt, radius)
    validate_start(gt, start, radius, spec.min_reachable_m2)
    reachable = reachable_area(gt, start, radius)
    strategy = spec.strategy.cls(spec.strategy.config)
    if not is_scorable(strategy):
        raise PluginError(f"strategy {spec.strategy.name!r} has neither utility(ctx) nor information_gain(ctx) with alpha "
                          "(explorekit.protocols.Strategy, UtilityStrategy)")
    provider = spec.saliency.cls(spec.saliency.config, seed=spec.seed)
    criteria = [(sel.name, sel.cls(sel.config), getattr(sel.config, "mode", "stop")) for sel in spec.criteria]
    for plugin in observers:
        registry.manager.register(plugin)
    try:
        return _loop(spec, gt, sim, start, reachable, strategy, provider, criteria, registry, output_dir, extra or {})
    finally:
        for plugin in observers:
            registry.manager.unregister(plugin)


def _loop(spec, gt, sim, start, reachable, strategy, provider, criteria, registry, output_dir, extra) -> RunResult:  # noqa: PLR0913, PLR0915
    hook = registry.manager.hook
    wall0 = time.perf_counter()
    res = gt.grid.resolution_m
    tracker = CoverageTracker(reachable)
    recorder = CurveRecorder()
    trajectory: list[tuple[float, float]] = []

    index: MapIndex | None = None
    # Observers are registered before the loop starts; a hook call with no implementation still
    # costs pluggy's dispatch, at every one of an episode's thousands of scans.
    scan_observed = bool(hook.explorekit_scan.get_hookimpls())

    def on_scan(event: Any) -> None:
        if index is not None:
            index.mark(event.window)
        cov = tracker.update(event.known.data, event.window)
        recorder.record(event.time_s, event.distance_m, cov)
        trajectory.append((event.pose.x, event.pose.y))
        if scan_observed:
            hook.explorekit_scan(event=event)

    hook.explorekit_run_start(
        run_info={"map_id": gt.map_id, "seed": spec.seed, "start": [start.x, start.y, start.theta], "config": spec.raw,
                  "reachable_m2": tracker.total * res * res},
        output_dir=output_dir,
    )
    timings: dict[str, float] = defaultdict(float)
    triggers: dict[str, float | None] = {name: None for name, _, _ in criteria}
    scorers = [(name, criterion) for name, criterion, _ in criteria if isinstance(criterion, ScoringCriterion)]
    records: list[DecisionRecord] = []
    saliency_values: list[float] = []
    blacklist = Blacklist(gt.grid.shape, spec.frontiers.blacklist_after, spec.frontiers.blacklist_radius_m / res)
    min_cells = max(1, int(math.ceil(spec.frontiers.min_size_m / res)))
    rng = np.random.default_rng(spec.seed)
    unreachable_total = 0
    status, reason, error = "running", "", None
    known_cells, stale = -1, 0
    last_overlay: tuple[Any, ...] | None = None
    obs = sim.reset(seed=spec.seed, start=start, on_scan=on_scan)
    index = MapIndex(obs.known, sim.robot_radius_m)
    decision = 0
    try:
        while status == "running":
            t = time.perf_counter()
            known = obs.known
            robot_cell = known.world_to_cell(obs.pose.x, obs.pose.y)
            if known is not index.known:
                index = MapIndex(known, sim.robot_radius_m)
            index.refresh()
            clear = index.clear
            passable = _with_footprint(clear, known, robot_cell, sim.robot_radius_m)
            timings["inflate"] += time.perf_counter() - t
            t = time.perf_counter()
            raw_frontiers = index.frontiers(min_cells)
            timings["frontiers"] += time.perf_counter() - t
            t = time.perf_counter()
            distances = distance_field(passable, robot_cell, res)
            timings["distance"] += time.perf_counter() - t
            t = time.perf_counter()
            frontiers: list[Frontier] = []
            unreachable = 0
            for f in raw_frontiers:
                cell = snap_to_reachable(f, clear, distances)
                if cell is None:
                    unreachable += 1
                elif not blacklist.blocks(f.centroid_cell, cell):
                    frontiers.append(Frontier(len(frontiers), f.cells, cell, f.size))
            unreachable_total += unreachable
            timings["snap"] += time.perf_counter() - t
            t = time.perf_counter()
            try:
                saliency = provider.compute(known)
            except Exception as exc:
                raise PluginFailure(f"saliency provider {spec.saliency.name!r} raised {type(exc).__name__}: {exc}") from exc
            _check_saliency(saliency, spec.saliency.name)
            timings["saliency"] += time.perf_counter() - t
            coverage_now = recorder.last_coverage
            state = DecisionState(known, obs.pose, frontiers, obs.time_s, obs.distance_m, coverage_now, decision, saliency)
            t = time.perf_counter()
            for name, criterion, mode in criteria:
                try:
                    fired = bool(criterion.check(state))
                except Exception as exc:
                    raise PluginFailure(f"termination criterion {name!r} raised {type(exc).__name__}: {exc}") from exc
                if fired and triggers[name] is None:
                    triggers[name] = obs.time_s
                if fired and mode == "stop" and status == "running":
                    status, reason = name, f"{name} triggered at {obs.time_s:.1f} s"
            timings["termination"] += time.perf_counter() - t
            scores = {name: float(criterion.last_score) for name, criterion in scorers if criterion.last_score is not None}
            if status != "running":
                break
            ctx = DecisionContext(known, gt.grid, obs.pose, robot_cell, frontiers, distances, saliency, sim.lidar,
                                  obs.time_s, decision, rng)
            t = time.perf_counter()
            try:
                goal = choose(strategy, ctx, spec.beta)
            except StrategyOutputError as exc:
                raise PluginFailure(f"strategy {spec.strategy.name!r} {exc}") from exc
            except Exception as exc:
                raise PluginFailure(f"strategy {spec.strategy.name!r} raised {type(exc).__name__}: {exc}") from exc
            timings["strategy"] += time.perf_counter() - t
            structure: tuple[Any, ...] = ()
            if saliency is not None:
                values = [saliency.value_at_cell(*f.centroid_cell) for f in frontiers]
                areas = area_structure(saliency, known_pixels(known, saliency.transform))
                structure = (areas.areas, areas.area_fractions, areas.all_zero, len(set(values)))
                saliency_values.extend(values)
                if spec.runner.overlay_every and decision % spec.runner.overlay_every == 0:
                    t = time.perf_counter()
                    _save_overlay(output_dir, decision, known, saliency, frontiers)
                    timings["overlays"] += time.perf_counter() - t
                last_overlay = (decision, saliency, frontiers)
            if goal is None:
                status, reason = "frontiers_exhausted", "no frontier is left to choose"
                break
            path = extract_path(distances, goal.cell, res)
            t = time.perf_counter()
            chosen_cells = next(f.cells for f in frontiers if f.id == goal.frontier_id)
            step = sim.step(replace(goal, path=path, frontier_cells=chosen_cells))
            timings["simulate"] += time.perf_counter() - t
            obs = step.observation
            reached = bool(step.info.get("reached"))
            unseen = unseen_part(obs.known, chosen_cells, goal.cell, blacklist.radius_cells) if reached else None
            if unseen is not None and len(unseen):
                blacklist.ban(goal.cell, unseen)
            elif not reached and not step.info.get("goal_seen", False):
                blacklist.fail(goal.cell)
            record = DecisionRecord(decision, obs.time_s, obs.distance_m, recorder.last_coverage, len(frontiers),
                                    unreachable, goal.frontier_id, goal.cell, goal.utility, dict(goal.terms), reached, scores,
                                    *structure)
            records.append(record)
            hook.explorekit_decision(record=record)
            decision += 1
            now_known = int(np.count_nonzero(obs.known.data != UNKNOWN))
            stale = 0 if now_known > known_cells else stale + 1
            known_cells = max(known_cells, now_known)
            if step.terminated:
                status, reason = "terminated", "the simulator ended the episode"
            elif step.truncated:
                status, reason = "truncated", "the simulator reached its time limit"
            elif stale >= spec.runner.no_progress_decisions:
                status, reason = "truncated", _stall_reason(records[-stale:])
            elif decision >= spec.runner.max_decisions:
                status, reason = "truncated", f"reached the decision limit runner.max_decisions={spec.runner.max_decisions}"
    except Exception as exc:  # noqa: BLE001 - any plugin fault must end the run with its result saved
        status = "failed"
        reason = str(exc)
        error = traceback.format_exc()
    curve = recorder.curve()
    result = RunResult(
        map_id=gt.map_id,
        seed=spec.seed,
        status=status,
        reason=reason,
        curve=curve,
        a_x=curve.a_table(),
        t_bar=min((t for name, _ in scorers if (t := triggers[name]) is not None), default=None),
        triggers=triggers,
        path_length_m=float(obs.distance_m),
        sim_time_s=float(obs.time_s),
        wall_time_s=time.perf_counter() - wall0,
        decisions=decision,
        unreachable_skipped=unreachable_total,
        blacklisted=blacklist.count,
        timings_s=dict(timings),
        config=spec.raw,
        trajectory=np.array(trajectory, dtype=np.float64).reshape(-1, 2),
        saliency_values=saliency_values,
        error=error,
        peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        reachable_m2=tracker.total * res * res,
        saliency_structure=summarise_saliency(records),
    )
    if spec.runner.overlay_every and last_overlay is not None:
        last_decision, last_saliency, last_frontiers = last_overlay
        _save_overlay(output_dir, last_decision, obs.known, last_saliency, last_frontiers)
    write_result(result, output_dir, records, extra)
    save_final_map(obs.known, result.trajectory, output_dir / "final_map.png")
    hook.explorekit_run_end(result=result, output_dir=output_dir)
    return result
