"""``grid2d``: the embedded simulator, so that an experiment needs no ROS and no Stage.

The robot follows the planned path at a constant speed and turns at a constant rate; every
``scan_every_m`` of travel it takes a noisy 360° LiDAR scan of the ground truth and folds it into
its known grid. Simulated time is travel time plus turning time, so it is proportional to distance
as in the paper. Unknown cells of the ground truth are outside the world: the robot keeps its
radius away from them as from walls, and a beam that reaches one ends there without a return.
With ``slam`` errors each scan is written into the known grid from a pose off the true one, so the
map has the doubled, ragged walls of a SLAM map while the robot still moves in the true world.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from explorekit.engine.cell_queries import any_bordering, any_in_state
from explorekit.engine.grid import CellState, Pose2D, unknown_like
from explorekit.engine.maps import GroundTruthMap, StartPoseError, traversable_mask
from explorekit.engine.sensing import LidarConfig, beam_stops, new_evidence, scan_into
from explorekit.protocols import Goal, Observation, ScanEvent, StepResult
from explorekit.validation import check_range


@dataclass
class SlamConfig:
    """The registration error of the robot's map (as PseudoSLAM models it): every scan is written into the
    known grid from the true pose moved by N(0, ``sigma_xy_m``) in x and in y and turned by
    N(0, ``sigma_theta_deg``), drawn per scan; the robot moves and senses with its true pose.
    Both 0 (the default) is a perfectly registered map.
    """

    sigma_xy_m: float = 0.0
    sigma_theta_deg: float = 0.0

    def __post_init__(self) -> None:
        check_range("simulator.slam.sigma_xy_m", self.sigma_xy_m, low=0.0, high=1.0)
        check_range("simulator.slam.sigma_theta_deg", self.sigma_theta_deg, low=0.0, high=10.0)

    @property
    def enabled(self) -> bool:
        """Whether scans are misregistered at all."""
        return self.sigma_xy_m > 0.0 or self.sigma_theta_deg > 0.0

    @property
    def sigma(self) -> tuple[float, float]:
        """(σ_xy in metres, σ_θ in radians), as ``scan_into`` takes it."""
        return self.sigma_xy_m, math.radians(self.sigma_theta_deg)


@dataclass
class Grid2DConfig:
    """Robot and sensor parameters of the embedded simulator."""

    lidar: LidarConfig = field(default_factory=LidarConfig)
    slam: SlamConfig = field(default_factory=SlamConfig)
    robot_radius_m: float = 0.2
    speed_mps: float = 0.5
    turn_rate_dps: float = 90.0
    scan_every_m: float = 0.25
    max_time_s: float = 100000.0

    def __post_init__(self) -> None:
        if isinstance(self.lidar, dict):
            self.lidar = LidarConfig(**self.lidar)
        if isinstance(self.slam, dict):
            self.slam = SlamConfig(**self.slam)
        check_range("simulator.robot_radius_m", self.robot_radius_m, low=0.0)
        check_range("simulator.speed_mps", self.speed_mps, low=0.0, low_open=True)
        check_range("simulator.turn_rate_dps", self.turn_rate_dps, low=0.0, low_open=True)
        check_range("simulator.scan_every_m", self.scan_every_m, low=0.0, low_open=True)
        check_range("simulator.max_time_s", self.max_time_s, low=0.0, low_open=True)


def _angle_diff(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


class Grid2DSimulator:
    """A point robot with a 2-D LiDAR on a ground-truth occupancy grid (Gymnasium-style reset/step).

    ``step`` ends early, with ``goal_seen`` True, once none of ``goal.frontier_cells`` borders
    unknown space any more: the frontier has been seen, so driving on would waste time.
    It ends with ``blocked`` True when a scan reveals a wall on the rest of the path, or when the
    next cell of the path is one where the robot does not fit in the ground truth (closer than its
    radius to an occupied or unknown cell), from the first step on: the robot never stands in such
    a cell, and a real robot would stop there rather than squeeze in and get stuck. The runner plans
    only through cells where the robot fits in its own map, which are cells where it fits in the
    ground truth (``maps.traversable_mask``); the check guards the paths that leave a spot through the
    robot's footprint and any path planned otherwise. With a ``slam`` error that no longer holds: the
    map's walls are off by the registration error, so the check also stops paths that graze a wall of
    the world, and the robot scans again where it stands before the runner plans anew.
    """

    name: ClassVar[str] = "grid2d"
    Config: ClassVar[type] = Grid2DConfig

    def __init__(self, config: Grid2DConfig, ground_truth: GroundTruthMap) -> None:
        self.config = config
        self.ground_truth = ground_truth
        self.lidar = config.lidar
        self.robot_radius_m = config.robot_radius_m
        self._stops = beam_stops(ground_truth.grid)
        self._fits = traversable_mask(ground_truth.grid, config.robot_radius_m)
        self._known = unknown_like(ground_truth.grid)
        self._evidence: np.ndarray | None = None
        self._pose = Pose2D(0.0, 0.0, 0.0)
        self._time = 0.0
        self._distance = 0.0
        self._rng = np.random.default_rng(0)
        self._on_scan: Callable[[ScanEvent], None] | None = None

    @property
    def observation(self) -> Observation:
        return Observation(self._known, self._pose, self._time, self._distance)

    def reset(self, *, seed: int, start: Pose2D, on_scan: Callable[[ScanEvent], None] | None = None) -> Observation:
        """Start a new episode at ``start`` with an unknown map and take the first scan.

        A start in a cell where the robot does not fit is a ``StartPoseError``.
        """
        row, col = self.ground_truth.grid.world_to_cell(start.x, start.y)
        if not (self.ground_truth.grid.in_bounds(row, col) and self._fits[row, col]):
            raise StartPoseError(f"grid2d: start pose ({start.x:.2f}, {start.y:.2f}) m is in cell ({row}, {col}), where a "
                                 f"robot of radius {self.robot_radius_m} m does not fit on map {self.ground_truth.map_id!r}")
        self._rng = np.random.default_rng(seed)
        self._known = unknown_like(self.ground_truth.grid)
        self._evidence = new_evidence(self.ground_truth.grid.shape) if self.config.slam.enabled else None
        self._pose = start
        self._time = 0.0
        self._distance = 0.0
        self._on_scan = on_scan
        self._scan()
        return self.observation

    def _scan(self) -> None:
        grid = self._known
        row, col = grid.world_to_continuous(self._pose.x, self._pose.y)
        _, top, bottom, left, right = scan_into(grid.data, self._stops, (row, col), self._pose.theta, self.lidar,
                                                grid.resolution_m, self._rng, self.config.slam.sigma, self._evidence)
        window = (slice(top, bottom), slice(left, right))
        if self._on_scan is not None:
            self._on_scan(ScanEvent(self._time, self._distance, self._pose, grid, window))

    def _frontier_seen(self, cells: np.ndarray | None) -> bool:
        if cells is None or len(cells) == 0:
            return False
        return not any_bordering(self._known.data, cells, CellState.UNKNOWN)

    def _blocked(self, cells: np.ndarray) -> bool:
        return any_in_state(self._known.data, cells, CellState.OCCUPIED)

    def step(self, goal: Goal) -> StepResult:
        """Drive along ``goal.path`` (cells from the robot to the goal), scanning on the way."""
        if goal.path is None or len(goal.path) == 0:
            raise ValueError("grid2d.step needs a goal with a non-empty path")
        grid = self._known
        path = np.asarray(goal.path, dtype=np.int64)
        x_array, y_array = grid.cell_to_world(path[:, 0], path[:, 1])
        xs, ys = x_array.tolist(), y_array.tolist()
        xs[0], ys[0] = self._pose.x, self._pose.y
        speed = self.config.speed_mps
        turn_rate = math.radians(self.config.turn_rate_dps)
        lookahead = max(1, int(round(0.5 / grid.resolution_m)))
        since_scan = 0.0
        info: dict[str, Any] = {"reached": False, "blocked": False, "goal_seen": False}
        truncated = False
        fits = self._fits[path[:, 0], path[:, 1]].tolist()
        last = len(path) - 1
        for i in range(1, len(path)):
            if not fits[i]:
                # A misregistered map changes with every scan: scanning again where the world stops the
                # robot gives its map a chance to show the wall that the planner did not see.
                if since_scan > 0.0 or self.config.slam.enabled:
                    self._scan()
                info["blocked"] = True
                break
            length = math.hypot(xs[i] - xs[i - 1], ys[i] - ys[i - 1])
            if length == 0.0:
                continue
            ahead = min(last, i - 1 + lookahead)
            heading = math.atan2(ys[ahead] - ys[i - 1], xs[ahead] - xs[i - 1])
            self._time += _angle_diff(heading, self._pose.theta) / turn_rate + length / speed
            self._distance += length
            self._pose = Pose2D(xs[i], ys[i], heading)
            since_scan += length
            if since_scan + 1e-9 >= self.config.scan_every_m or i == last:
                since_scan = 0.0
                self._scan()
                if self._frontier_seen(goal.frontier_cells):
                    info["goal_seen"] = True
                    break
                if self._blocked(path[i:]):
                    info["blocked"] = True
                    break
            if self._time >= self.config.max_time_s:
                truncated = True
                break
        else:
            info["reached"] = True
            info["goal_seen"] = self._frontier_seen(goal.frontier_cells)
        return StepResult(self.observation, False, truncated, info)
