"""``procedural``: seeded building floor plans for training the termination classifier.

A plan is laid out on a label image, one id per space (corridor, room or hall), then walls are drawn
on the boundaries between different ids and around the building:

1. the building footprint, a rectangle of ``min_side_m``–``max_side_m`` a side, sometimes with a
   corner notch (an L shape);
2. corridors along the long axis (one or two) and sometimes cross corridors, which split the
   footprint into blocks;
3. each block is either an open hall (with pillars) or split into rooms by a binary space partition;
4. doors along a spanning tree of the space-adjacency graph (corridor doors first), so every space
   is reachable, plus some extra doors that make loops;
5. walls 1–3 cells thick, like the KTH plans; exterior windows are dashed one-cell walls, which let
   LiDAR beams out (the radial streaks of real maps) but not the robot;
6. optional clutter in the rooms and halls (desks, cabinets, pillars: rectangles and discs of 0.2–1.2 m),
   kept away from the doors and leaving every space connected;
7. an optional rotation of the whole plan, so that walls are not always axis-aligned.

Everything outside the building is free, as in the KTH plans; it is unreachable from inside.
Every choice comes from ``numpy.random.default_rng(seed)``, so a seed is a building.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import cv2
import numpy as np

from explorekit.engine.grid import CellState, OccupancyGrid
from explorekit.engine.maps import GroundTruthMap, save_map_server
from explorekit.validation import ConfigError, check_range

OUTSIDE = 0
# Clutter (furniture): piece sides or disc diameters in metres; the clearance (m) that the space must keep
# connected around the pieces (passages at least as wide as the narrowest door); the distance (m) a piece
# keeps from every door; the random poses tried per piece.
CLUTTER_SIZE_M = (0.2, 1.2)
CLUTTER_PASSAGE_M = 0.45
CLUTTER_DOOR_KEEP_OUT_M = 1.0
CLUTTER_TRIES = 12
_CROSS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=np.uint8)


@dataclass
class ProceduralConfig:
    """Options of a procedural building. Lengths in metres; ``seed`` picks the building."""

    seed: int = 0
    min_side_m: float = 20.0
    max_side_m: float = 50.0
    resolution_m: float = 0.1
    margin_m: float = 5.0
    wall_cells_min: int = 1
    wall_cells_max: int = 3
    corridor_min_m: float = 1.6
    corridor_max_m: float = 3.0
    room_min_m: float = 3.0
    room_max_m: float = 9.0
    door_min_m: float = 0.9
    door_max_m: float = 1.6
    hall_probability: float = 0.15
    notch_probability: float = 0.4
    cross_corridor_probability: float = 0.5
    extra_door_probability: float = 0.25
    window_probability: float = 0.15
    max_rotation_deg: float = 0.0
    clutter_per_100m2: float = 0.0

    def __post_init__(self) -> None:
        check_range("map.seed", self.seed, low=0, integer=True)
        check_range("map.resolution_m", self.resolution_m, low=0.05, high=0.2)
        check_range("map.min_side_m", self.min_side_m, low=10.0, high=200.0)
        check_range("map.max_side_m", self.max_side_m, low=self.min_side_m, high=200.0)
        check_range("map.margin_m", self.margin_m, low=0.0, high=20.0)
        check_range("map.wall_cells_min", self.wall_cells_min, low=1, high=5, integer=True)
        check_range("map.wall_cells_max", self.wall_cells_max, low=self.wall_cells_min, high=5, integer=True)
        check_range("map.corridor_min_m", self.corridor_min_m, low=1.0, high=6.0)
        check_range("map.corridor_max_m", self.corridor_max_m, low=self.corridor_min_m, high=6.0)
        check_range("map.door_min_m", self.door_min_m, low=0.6, high=3.0)
        check_range("map.door_max_m", self.door_max_m, low=self.door_min_m, high=3.0)
        wall_m = self.wall_cells_max * self.resolution_m
        smallest_room = self.door_max_m + 2 * (wall_m + 3 * self.resolution_m)
        check_range("map.room_min_m", self.room_min_m, low=round(smallest_room, 2), high=20.0)
        check_range("map.room_max_m", self.room_max_m, low=self.room_min_m * 2, high=40.0)
        for key in ("hall_probability", "notch_probability", "cross_corridor_probability",
                    "extra_door_probability", "window_probability"):
            check_range(f"map.{key}", getattr(self, key), low=0.0, high=1.0)
        check_range("map.max_rotation_deg", self.max_rotation_deg, low=0.0, high=180.0)
        check_range("map.clutter_per_100m2", self.clutter_per_100m2, low=0.0, high=20.0)
        if self.min_side_m < 2 * self.room_min_m + self.corridor_max_m:
            raise ConfigError(
                f"map.min_side_m={self.min_side_m} is too small for two rooms and a corridor: "
                f"need ≥ 2·room_min_m + corridor_max_m = {2 * self.room_min_m + self.corridor_max_m}"
            )


@dataclass
class _Space:
    kind: str  # "corridor", "room" or "hall"


class _Plan:
    """The label image of a building being laid out, in cells, with its spaces."""

    def __init__(self, height: int, width: int) -> None:
        self.labels = np.zeros((height, width), dtype=np.int32)
        self.spaces: dict[int, _Space] = {}

    def add(self, r0: int, c0: int, r1: int, c1: int, kind: str) -> int:
        label = len(self.spaces) + 1
        self.spaces[label] = _Space(kind)
        self.labels[r0:r1, c0:c1] = label
        return label


def _cuts(rng: np.random.Generator, length: int, lo: int, hi: int) -> list[int]:
    """Split [0, length) into pieces of lo..hi cells (the last piece may reach hi + lo); returns inner cut positions."""
    cuts, pos = [], 0
    while length - pos > hi + lo:
        pos += int(rng.integers(lo, hi + 1))
        cuts.append(pos)
    return cuts


def _bsp(rng: np.random.Generator, rect: tuple[int, int, int, int], lo: int, hi: int) -> list[tuple[int, int, int, int]]:
    """Rooms from a block: split the longer side at random until each side is at most a random target ≤ ``hi``."""
    r0, c0, r1, c1 = rect
    target = int(rng.integers(max(lo * 2, (lo + hi) // 2), hi + 1))
    h, w = r1 - r0, c1 - c0
    if max(h, w) <= target or max(h, w) < 2 * lo:
        return [rect]
    if h >= w:
        cut = r0 + int(rng.integers(lo, h - lo + 1))
        return _bsp(rng, (r0, c0, cut, c1), lo, hi) + _bsp(rng, (cut, c0, r1, c1), lo, hi)
    cut = c0 + int(rng.integers(lo, w - lo + 1))
    return _bsp(rng, (r0, c0, r1, cut), lo, hi) + _bsp(rng, (r0, cut, r1, c1), lo, hi)


def _layout(cfg: ProceduralConfig, rng: np.random.Generator) -> tuple[_Plan, list[tuple[int, int, int, int]]]:
    """Footprint, corridors and rooms as a label image; also returns the halls (for pillars)."""
    cell = cfg.resolution_m
    long_side = int(rng.uniform(cfg.min_side_m, cfg.max_side_m) / cell)
    short_side = int(rng.uniform(cfg.min_side_m, min(cfg.max_side_m, long_side * cell)) / cell)
    room_lo, room_hi = int(cfg.room_min_m / cell), int(cfg.room_max_m / cell)
    corridor = lambda: int(rng.uniform(cfg.corridor_min_m, cfg.corridor_max_m) / cell)  # noqa: E731
    # Bands across the short axis: block, corridor, block [, corridor, block].
    n_corridors = 2 if short_side > 2.5 * (2 * room_hi) and rng.random() < 0.7 else 1
    widths = [corridor() for _ in range(n_corridors)]
    free_depth = short_side - sum(widths)
    weights = rng.uniform(0.6, 1.4, size=n_corridors + 1)
    depths = np.maximum(room_lo, (weights / weights.sum() * free_depth).astype(int))
    bands: list[tuple[int, int, str]] = []
    pos = 0
    for i, depth in enumerate(depths):
        bands.append((pos, pos + int(depth), "block"))
        pos += int(depth)
        if i < n_corridors:
            bands.append((pos, pos + widths[i], "corridor"))
            pos += widths[i]
    short_side = pos
    # Columns along the long axis: blocks separated by cross corridors.
    columns: list[tuple[int, int, str]] = []
    pos = 0
    spacing = int(rng.uniform(15.0, 30.0) / cell)
    while long_side - pos > spacing + room_lo * 2 and rng.random() < cfg.cross_corridor_probability:
        columns.append((pos, pos + spacing, "block"))
        width = corridor()
        columns.append((pos + spacing, pos + spacing + width, "corridor"))
        pos += spacing + width
    columns.append((pos, long_side, "block"))
    plan = _Plan(short_side, long_side)
    corridor_id = plan.add(0, 0, 0, 0, "corridor")
    halls = []
    for b0, b1, band_kind in bands:
        for k0, k1, column_kind in columns:
            if band_kind == "corridor" or column_kind == "corridor":
                plan.labels[b0:b1, k0:k1] = corridor_id
            elif rng.random() < cfg.hall_probability:
                plan.add(b0, k0, b1, k1, "hall")
                halls.append((b0, k0, b1, k1))
            else:
                for rect in _bsp(rng, (b0, k0, b1, k1), room_lo, room_hi):
                    plan.add(*rect, "room")
    if rng.random() < 0.5:
        plan.labels = np.ascontiguousarray(plan.labels.T)
        halls = [(c0, r0, c1, r1) for r0, c0, r1, c1 in halls]
    if rng.random() < cfg.notch_probability:
        _notch(plan, rng, room_lo // 2)
    return plan, halls


def _notch(plan: _Plan, rng: np.random.Generator, min_width: int) -> None:
    """Cut a corner rectangle out of the footprint; spaces it splits become one space per piece."""
    h, w = plan.labels.shape
    nh, nw = int(h * rng.uniform(0.2, 0.45)), int(w * rng.uniform(0.2, 0.45))
    rows = slice(0, nh) if rng.random() < 0.5 else slice(h - nh, h)
    cols = slice(0, nw) if rng.random() < 0.5 else slice(w - nw, w)
    plan.labels[rows, cols] = OUTSIDE
    for label in list(plan.spaces):
        count, pieces = cv2.connectedComponents((plan.labels == label).astype(np.uint8), connectivity=4)
        if count == 1:
            del plan.spaces[label]
        for piece in range(2, count):
            new = max(plan.spaces) + 1
            plan.spaces[new] = _Space(plan.spaces[label].kind)
            plan.labels[pieces == piece] = new
    for label in list(plan.spaces):
        rows, cols = np.nonzero(plan.labels == label)
        if min(rows.max() - rows.min(), cols.max() - cols.min()) + 1 < min_width:
            plan.labels[plan.labels == label] = OUTSIDE  # a sliver left by the cut
            del plan.spaces[label]


def _boundaries(labels: np.ndarray) -> dict[tuple[int, int], np.ndarray]:
    """For each pair of touching labels (a < b, outside included), the (row, col) cells on a's side of the boundary."""
    pairs: dict[tuple[int, int], list[np.ndarray]] = {}
    padded = np.pad(labels, 1, constant_values=OUTSIDE)
    for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
        here = padded[1:-1, 1:-1]
        there = padded[1 + dr : padded.shape[0] - 1 + dr, 1 + dc : padded.shape[1] - 1 + dc]
        rows, cols = np.nonzero((here != there) & (here != OUTSIDE))
        for a, b, r, c in zip(here[rows, cols], there[rows, cols], rows, cols):
            pairs.setdefault((int(a), int(b)), []).append(np.array([r, c]))
    return {key: np.unique(np.array(cells), axis=0) for key, cells in pairs.items()}


def _door_cells(cells: np.ndarray, width: int, margin: int, rng: np.random.Generator) -> np.ndarray | None:
    """A run of ``width`` boundary cells of one straight side, ``margin`` cells from its ends; None if it is too short."""
    for axis in (0, 1):
        values, counts = np.unique(cells[:, axis], return_counts=True)
        line = values[np.argmax(counts)]
        run = cells[cells[:, axis] == line]
        along = np.sort(run[:, 1 - axis])
        if len(along) < width + 2 * margin or along[-1] - along[0] + 1 != len(along):
            continue
        start = int(rng.integers(along[0] + margin, along[-1] - margin - width + 2))
        door = np.zeros((width, 2), dtype=np.int64)
        door[:, axis] = line
        door[:, 1 - axis] = np.arange(start, start + width)
        return door
    return None


def _doors(plan: _Plan, cfg: ProceduralConfig, rng: np.random.Generator, wall: int) -> list[np.ndarray]:
    """Door cells on a spanning tree of the adjacency graph (corridor edges preferred), plus extra doors."""
    cell = cfg.resolution_m
    sides = _boundaries(plan.labels)
    edges = {tuple(sorted(key)) for key in sides if OUTSIDE not in key}
    corridors = {k for k, s in plan.spaces.items() if s.kind == "corridor"}
    sizes = {k: int(np.count_nonzero(plan.labels == k)) for k in plan.spaces}
    root = max(corridors or plan.spaces, key=lambda k: sizes[k])
    connected, doors = {root}, []
    candidates = sorted(edges)
    rng.shuffle(candidates)
    while True:
        options = [e for e in candidates if (e[0] in connected) != (e[1] in connected)]
        options.sort(key=lambda e: 0 if (e[0] in corridors or e[1] in corridors) else 1)
        for a, b in options:
            width = int(round(rng.uniform(cfg.door_min_m, cfg.door_max_m) / cell))
            door = _door_cells(sides[(a, b)], width, wall + 3, rng)
            if door is not None:
                doors.append(door)
                connected |= {a, b}
                candidates.remove((a, b))
                break
        else:
            break
    for a, b in candidates:
        if rng.random() < cfg.extra_door_probability and not (a in corridors and b in corridors):
            door = _door_cells(sides[(a, b)], int(round(cfg.door_min_m / cell)), wall + 3, rng)
            if door is not None:
                doors.append(door)
    return doors


def _walls(plan: _Plan, cfg: ProceduralConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The wall mask (True = wall) with doors and windows cut in, and the mask of the door openings."""
    labels = plan.labels
    inner = int(rng.integers(cfg.wall_cells_min, cfg.wall_cells_max + 1))
    outer = int(rng.integers(inner, cfg.wall_cells_max + 1))
    sides = _boundaries(labels)
    interior = np.zeros(labels.shape, dtype=np.uint8)
    exterior = np.zeros(labels.shape, dtype=np.uint8)
    for (a, b), cells in sides.items():
        target = exterior if OUTSIDE in (a, b) else interior
        if OUTSIDE in (a, b) or a < b:
            target[cells[:, 0], cells[:, 1]] = 1
    inside = (labels != OUTSIDE).astype(np.uint8)
    shell = cv2.dilate(exterior, np.ones((outer, outer), np.uint8)) & inside
    walls = (cv2.dilate(interior, np.ones((inner, inner), np.uint8)) & inside) | shell
    doors = np.zeros_like(walls)
    for door in _doors(plan, cfg, rng, max(inner, outer)):
        mask = np.zeros_like(walls)
        mask[door[:, 0], door[:, 1]] = 1
        opening = cv2.dilate(mask, _CROSS, iterations=outer + 1) > 0
        walls[opening] = 0
        doors[opening] = 1
    walls |= shell  # a door next to the shell must not open it
    for (a, b), cells in sides.items():
        if OUTSIDE in (a, b) and rng.random() < cfg.window_probability:
            _window(walls, cells, outer, rng, int(round(0.6 / cfg.resolution_m)))
    return walls.astype(bool), (doors > 0) & ~walls.astype(bool)


def _window(walls: np.ndarray, cells: np.ndarray, thickness: int, rng: np.random.Generator, length: int) -> None:
    """Replace a stretch of an exterior wall by a dashed one-cell wall: one-cell gaps, too narrow to pass."""
    door = _door_cells(cells, length, thickness + 4, rng)
    if door is None:
        return
    mask = np.zeros_like(walls)
    mask[door[:, 0], door[:, 1]] = 1
    across = np.ones((1, 2 * thickness + 1) if door[0, 1] == door[-1, 1] else (2 * thickness + 1, 1), np.uint8)
    walls[cv2.dilate(mask, across) > 0] = 0
    posts = np.vstack([door[::2], door[-1:]])
    walls[posts[:, 0], posts[:, 1]] = 1


def _pillars(walls: np.ndarray, halls: list[tuple[int, int, int, int]], cfg: ProceduralConfig, rng: np.random.Generator) -> None:
    """Square pillars on a regular grid inside open halls, at least 2 m from the hall walls."""
    cell = cfg.resolution_m
    keep_out = int(2.0 / cell)
    for r0, c0, r1, c1 in halls:
        if rng.random() < 0.5:
            continue
        step = int(rng.uniform(3.5, 6.0) / cell)
        side = int(rng.integers(2, 6))
        for r in range(r0 + keep_out, r1 - keep_out, step):
            for c in range(c0 + keep_out, c1 - keep_out, step):
                walls[r : r + side, c : c + side] = True


def _clutter(walls: np.ndarray, plan: _Plan, doors: np.ndarray, cfg: ProceduralConfig) -> None:
    """Furniture in the rooms and halls: rectangles and discs of ``CLUTTER_SIZE_M``, Poisson(``clutter_per_100m2``)
    per 100 m² of each space, standing free or against a wall, drawn into ``walls``.

    A piece stays ``CLUTTER_DOOR_KEEP_OUT_M`` from every door and is kept only if the space's cells with
    ``CLUTTER_PASSAGE_M`` of clearance stay one connected region, so the robot can still go round it
    everywhere. It draws from its own generator (the seed's second stream), so a building with clutter
    is the same building as without, furnished.
    """
    rng = np.random.default_rng([cfg.seed, 1])
    cell = cfg.resolution_m
    away_from_doors = cv2.distanceTransform((~doors).astype(np.uint8), cv2.DIST_L2, 3) * cell >= CLUTTER_DOOR_KEEP_OUT_M
    for label in sorted(plan.spaces):
        if plan.spaces[label].kind == "corridor":
            continue
        rows, cols = np.nonzero(plan.labels == label)
        window = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
        space = (plan.labels[window] == label) & ~walls[window]
        expected = cfg.clutter_per_100m2 * np.count_nonzero(space) * cell * cell / 100.0
        for _ in range(int(rng.poisson(expected))):
            _place_piece(walls[window], space, away_from_doors[window], cell, rng)


def _place_piece(walls: np.ndarray, space: np.ndarray, allowed: np.ndarray, cell: float, rng: np.random.Generator) -> None:
    """Try ``CLUTTER_TRIES`` random poses of one random piece in ``space`` (a window of the plan) and draw the
    first that fits into ``walls``: inside the space, on ``allowed`` cells, leaving the space connected."""
    low, high = (max(1, int(round(size / cell))) for size in CLUTTER_SIZE_M)
    height, width = int(rng.integers(low, high + 1)), int(rng.integers(low, high + 1))
    disc = rng.random() < 0.4
    if disc:
        width = height
    piece = np.ones((height, width), dtype=bool)
    if disc:
        yy, xx = np.mgrid[:height, :width] + 0.5
        piece = (yy - height / 2) ** 2 + (xx - width / 2) ** 2 <= (height / 2) ** 2
    rows, cols = np.nonzero(space)
    if rows.max() - rows.min() + 1 < height or cols.max() - cols.min() + 1 < width:
        return
    for _ in range(CLUTTER_TRIES):
        r = int(rng.integers(rows.min(), rows.max() - height + 2))
        c = int(rng.integers(cols.min(), cols.max() - width + 2))
        if rng.random() < 0.5:  # against a wall: slide to the nearest side of the space
            r, c = _against_wall(space, r, c, height, width)
        target = (slice(r, r + height), slice(c, c + width))
        if space[target].shape != piece.shape or not (space[target][piece].all() and allowed[target][piece].all()):
            continue
        before = _passages(space & ~walls, cell)
        trial = walls.copy()
        trial[target] |= piece
        if _passages(space & ~trial, cell) <= before:
            walls[target] |= piece
            return


def _against_wall(space: np.ndarray, r: int, c: int, height: int, width: int) -> tuple[int, int]:
    """The pose (r, c) of a ``height`` × ``width`` piece moved straight to the nearest edge of ``space``."""
    rows, cols = np.nonzero(space)
    moves = [(rows.min() - r, 0), (rows.max() - height + 1 - r, 0), (0, cols.min() - c), (0, cols.max() - width + 1 - c)]
    dr, dc = min(moves, key=lambda m: abs(m[0]) + abs(m[1]))
    return r + dr, c + dc


def _passages(free: np.ndarray, cell: float) -> int:
    """How many separate regions the cells of ``free`` with ``CLUTTER_PASSAGE_M`` of clearance form."""
    clearance = cv2.distanceTransform(np.pad(free, 1).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    count, _ = cv2.connectedComponents((clearance * cell > CLUTTER_PASSAGE_M).astype(np.uint8), connectivity=8)
    return count - 1


def rotate_map(gt: GroundTruthMap, degrees: float, map_id: str | None = None) -> GroundTruthMap:
    """``gt`` turned by ``degrees`` about its centre on a canvas that holds it whole (new space is free, outside every room)."""
    occupied, rooms = _rotate(gt.grid.occupied, gt.rooms if gt.rooms is not None else np.ones(gt.grid.shape, np.int32), degrees)
    data = np.where(occupied, CellState.OCCUPIED, CellState.FREE).astype(np.int8)
    rooms_out = np.where(occupied, 0, rooms).astype(np.uint8)
    return GroundTruthMap(map_id or f"{gt.map_id}_rot{degrees:.0f}", OccupancyGrid(data, gt.grid.resolution_m), rooms_out, gt.source)


def _rotate(walls: np.ndarray, labels: np.ndarray, degrees: float) -> tuple[np.ndarray, np.ndarray]:
    """Rotate a plan about its centre on a canvas that holds it whole; walls stay closed to rays."""
    h, w = walls.shape
    theta = math.radians(degrees)
    new_w = int(math.ceil(abs(w * math.cos(theta)) + abs(h * math.sin(theta)))) + 2
    new_h = int(math.ceil(abs(w * math.sin(theta)) + abs(h * math.cos(theta)))) + 2
    matrix = cv2.getRotationMatrix2D((w / 2, h / 2), degrees, 1.0)
    matrix[:, 2] += ((new_w - w) / 2, (new_h - h) / 2)
    wall_f = cv2.warpAffine(walls.astype(np.float32), matrix, (new_w, new_h), flags=cv2.INTER_LINEAR, borderValue=0.0)
    rotated_labels = cv2.warpAffine(labels.astype(np.float32), matrix, (new_w, new_h), flags=cv2.INTER_NEAREST, borderValue=0.0)
    return wall_f > 0.2, rotated_labels.astype(np.int32)


def generate_plan(cfg: ProceduralConfig) -> GroundTruthMap:
    """The building of ``cfg.seed``: an occupancy grid (walls occupied, everything else free) and room labels."""
    rng = np.random.default_rng(cfg.seed)
    plan, halls = _layout(cfg, rng)
    if rng.random() < 0.5:
        halls = []
    walls, doors = _walls(plan, cfg, rng)
    _pillars(walls, halls, cfg, rng)
    if cfg.clutter_per_100m2 > 0:
        _clutter(walls, plan, doors, cfg)
    labels = plan.labels
    if cfg.max_rotation_deg > 0:
        walls, labels = _rotate(walls, labels, float(rng.uniform(-cfg.max_rotation_deg, cfg.max_rotation_deg)))
    margin = int(round(cfg.margin_m / cfg.resolution_m))
    walls = np.pad(walls, margin, constant_values=False)
    labels = np.pad(labels, margin, constant_values=OUTSIDE)
    data = np.where(walls, CellState.OCCUPIED, CellState.FREE).astype(np.int8)
    # Room ids wrap into 1..255 so they fit the 8-bit rooms image; only "> 0" (inside) is relied on.
    rooms = np.where((labels > 0) & ~walls, (labels - 1) % 255 + 1, 0).astype(np.uint8)
    grid = OccupancyGrid(data, cfg.resolution_m)
    return GroundTruthMap(f"procedural_{cfg.seed}", grid, rooms, source=f"procedural(seed={cfg.seed})")


def save_with_rooms(gt: GroundTruthMap, folder: Path | str, stem: str) -> Path:
    """Write ``gt`` as a map_server folder plus ``<stem>.rooms.png`` (read back by ``load_map_server``); returns the YAML."""
    yaml_path = save_map_server(gt.grid, folder, stem)
    if gt.rooms is not None:
        cv2.imwrite(str(Path(folder) / f"{stem}.rooms.png"), gt.rooms.astype(np.uint8))
    return yaml_path


class ProceduralMap:
    """A seeded procedural building floor plan (see the module docstring)."""

    name: ClassVar[str] = "procedural"
    Config: ClassVar[type] = ProceduralConfig

    def __init__(self, config: ProceduralConfig) -> None:
        self.config = config

    def load(self) -> GroundTruthMap:
        return generate_plan(self.config)
