"""The five component contracts that plugins implement, and the plain data passed between them.

A component is a class with a unique ``name``, a ``Config`` dataclass that validates its options
(ranges are checked in ``__post_init__``), and the methods of its protocol. The registry picks
components by name; the runner builds them from their config section.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Literal, Protocol, runtime_checkable

import numpy as np

from explorekit.engine.grid import OccupancyGrid, Pose2D

if TYPE_CHECKING:
    from explorekit.engine.frontiers import Frontier
    from explorekit.engine.maps import GroundTruthMap
    from explorekit.engine.sensing import LidarConfig
    from explorekit.nn.saliency import SaliencyMap

TerminationMode = Literal["stop", "record"]


@dataclass(frozen=True)
class Goal:
    """The core's choice among the frontiers (``explorekit.utility``): the frontier, the target cell and why it won.

    ``terms`` holds the weighted parts of the utility (``alpha_ig``, ``dist``, ``beta_s``; ``utility``
    instead of the first two for a strategy that gives its own) and the raw values (``ig``, ``dist_m``,
    ``s``), so every decision can be explained and logged.
    ``path`` and ``frontier_cells`` are filled in by the runner: the (row, col) cells from the robot
    to ``cell``, and the cells of the chosen frontier (so a simulator can stop once it is seen).
    """

    frontier_id: int
    cell: tuple[int, int]
    utility: float
    terms: dict[str, float] = field(default_factory=dict)
    path: np.ndarray | None = None
    frontier_cells: np.ndarray | None = None


@dataclass(frozen=True)
class DecisionContext:
    """Everything a strategy may look at when it scores the frontiers.

    ``ground_truth`` is there for oracle strategies such as IG*; a strategy meant for a real robot
    must not read it. ``distances_m`` is the path distance from the robot to every cell (inf where
    unreachable) and ``frontiers`` holds only the reachable, non-blacklisted ones.
    """

    known: OccupancyGrid
    ground_truth: OccupancyGrid
    pose: Pose2D
    robot_cell: tuple[int, int]
    frontiers: list[Frontier]
    distances_m: np.ndarray
    saliency: SaliencyMap | None
    lidar: LidarConfig
    time_s: float
    decision: int
    rng: np.random.Generator


@dataclass(frozen=True)
class DecisionState:
    """What termination criteria see at each decision."""

    known: OccupancyGrid
    pose: Pose2D
    frontiers: list[Frontier]
    time_s: float
    distance_m: float
    coverage: float
    decision: int
    saliency: SaliencyMap | None = None


@dataclass(frozen=True)
class Observation:
    """The simulator's output: the robot's map, its pose and the clock."""

    known: OccupancyGrid
    pose: Pose2D
    time_s: float
    distance_m: float


@dataclass(frozen=True)
class ScanEvent:
    """One integrated scan: the clock, the pose, the live known grid and the window it may have changed.

    The runner's incremental frontier and traversability updates (``map_index``) and its coverage
    count rely on it: a simulator changes known cells only inside ``window``, and keeps updating the
    same ``known`` grid in place. A tight window (``grid2d`` sends the bounding box of the cells the
    scan changed, empty when none did) keeps that work small.
    """

    time_s: float
    distance_m: float
    pose: Pose2D
    known: OccupancyGrid
    window: tuple[slice, slice]


@dataclass(frozen=True)
class StepResult:
    """Gymnasium-style step output.

    ``terminated``: the simulated world ended the episode (the embedded simulator never does).
    ``truncated``: the simulator hit its own limit (``max_time_s``).
    ``info`` holds at least ``reached`` (the goal cell was reached), ``goal_seen`` (the frontier
    no longer borders unknown space) and ``blocked`` (a wall appeared on the path), all bools.
    """

    observation: Observation
    terminated: bool
    truncated: bool
    info: dict[str, Any]


@runtime_checkable
class Strategy(Protocol):
    """Says how much each frontier would reveal; the core chooses. Built as ``cls(config)``.

    At every decision the core reads ``alpha`` (α in [0, 1]) and ``information_gain(ctx)``, then
    picks the frontier of highest u(f) = α·IG(f) − (1−α)·dist(f) + β·S(f) (``explorekit.utility``):
    IG and the path distance are min-max normalised over the frontiers, β is the run's top-level
    ``beta`` and S(f) the saliency at the frontier, so β·S(f) applies to every strategy.
    """

    name: ClassVar[str]
    Config: ClassVar[type]
    alpha: float

    def information_gain(self, ctx: DecisionContext) -> np.ndarray:
        """IG per frontier, in the order of ``ctx.frontiers``: finite numbers on any scale."""
        ...


@runtime_checkable
class UtilityStrategy(Protocol):
    """A strategy that replaces α·IG − (1−α)·dist by a utility of its own. Built as ``cls(config)``.

    ``utility(ctx)`` gives one finite value per frontier (in the order of ``ctx.frontiers``); the core
    adds β·S(f) and picks the highest, ties to the nearer frontier, then the lower id. A strategy
    with a ``utility`` method is scored by it alone: its ``information_gain`` and ``alpha``, if any,
    are not read.
    """

    name: ClassVar[str]
    Config: ClassVar[type]

    def utility(self, ctx: DecisionContext) -> np.ndarray:
        """The strategy's utility per frontier, higher is better, without the β·S(f) term."""
        ...


@runtime_checkable
class SaliencyProvider(Protocol):
    """Maps the known grid to a saliency map (or ``None`` for S = 0). Built as ``cls(config, seed=…)``."""

    name: ClassVar[str]
    Config: ClassVar[type]

    def compute(self, known: OccupancyGrid) -> SaliencyMap | None: ...


@runtime_checkable
class TerminationCriterion(Protocol):
    """Says whether exploration may end. Built as ``cls(config)``; ``config.mode`` is stop or record.

    A criterion class with ``always_on = True`` runs in every episode, whether the config lists it or
    not (``frontiers_exhausted`` and ``time_budget``: every run ends). A criterion that also scores
    the maps it checks implements ``ScoringCriterion``.
    """

    name: ClassVar[str]
    Config: ClassVar[type]

    def check(self, state: DecisionState) -> bool: ...


@runtime_checkable
class ScoringCriterion(Protocol):
    """A termination criterion that scores each map it checks, such as ``cnn``'s P(explored).

    ``last_score`` is its score of the last map it evaluated (``None`` before the first). The runner
    records it at every decision (``DecisionRecord.termination_scores``) and takes T̄, the learned
    termination time of the paper, as the earliest time a scoring criterion's ``check`` was True.
    """

    name: ClassVar[str]
    Config: ClassVar[type]
    last_score: float | None

    def check(self, state: DecisionState) -> bool: ...


@runtime_checkable
class Simulator(Protocol):
    """Moves the robot and senses. Built as ``cls(config, ground_truth)``; exposes ``robot_radius_m`` and ``lidar``."""

    name: ClassVar[str]
    Config: ClassVar[type]

    def reset(self, *, seed: int, start: Pose2D, on_scan: Callable[[ScanEvent], None] | None = None) -> Observation:
        """Start an episode; ``on_scan`` is called after every scan, the first one included."""
        ...

    def step(self, goal: Goal) -> StepResult: ...


@runtime_checkable
class MapSource(Protocol):
    """Loads a ground-truth map. Built as ``cls(config)``."""

    name: ClassVar[str]
    Config: ClassVar[type]

    def load(self) -> GroundTruthMap: ...
