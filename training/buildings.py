"""The buildings of the data set: which split each belongs to, and how each is put on disk and started in.

The KTH plans are split by building and never share a split. Floors of one building (``PLAN1``/``PLAN2``
of 50010535) and plans with consecutive ids and the same outline (50015847/50015848) stay together.
The held-out test buildings are never used for training or model selection.

The KTH plans of the train and val splits are large (up to 88 × 265 m), far larger than the held-out
ones. Besides whole-plan episodes, a split can run episodes on *tiles* of its own KTH plans: windows
of the plan closed by a wall frame, about the size of the test buildings. They carry the drawing style
of the real plans into training without ever touching a held-out building. A split can also run
episodes on *published worlds* (``training.published_worlds``): the free space of a published gmapping
map of one of its environments, walled in; only train-split environments of the published manifest.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from explorekit.engine.grid import CellState, OccupancyGrid, Pose2D
from explorekit.engine.maps import GroundTruthMap, clearance_m, default_start, load_map_server, reachable_area, traversable_mask
from explorekit_maps.procedural import ProceduralConfig, generate_plan, rotate_map, save_with_rooms
from explorekit_maps.sources import bundled_maps
from training.published_worlds import WORLD_RESOLUTION_M, WorldSource, load_world, world_sources

SPLITS = ("train", "val", "test")
TEST_KTH: tuple[str, ...] = ("kth_50052751", "kth_50052752", "kth_50052754", "kth_50052748", "kth_50052750")


class SplitError(ValueError):
    """A building assigned to two splits, or a building that does not exist."""


@dataclass(frozen=True)
class Building:
    """One building of the data set: its id, split and how to build it."""

    building_id: str
    split: str
    kind: str  # "kth", "kth_tile", "published" or "procedural"
    seed: int = 0
    rotation_deg: float = 0.0
    source: str = ""  # kth_tile: the bundled plan it is cut from; published: the map image it is made of
    # procedural: options over the generation config's ``procedural``; published: its ``longer_side_m``
    options: tuple[tuple[str, float], ...] = ()
    window: tuple[int, int, int, int] = (0, 0, 0, 0)  # kth_tile: row, col, height, width in cells

    def load(self, procedural: dict) -> GroundTruthMap:
        """The ground truth of this building (procedural options from the generation config)."""
        if self.kind == "kth":
            gt = load_map_server(bundled_maps()[self.building_id], self.building_id)
        elif self.kind == "kth_tile":
            gt = crop_map(load_map_server(bundled_maps()[self.source], self.source), self.window, self.building_id)
        elif self.kind == "published":
            source = WorldSource(self.building_id, Path(self.source), float(dict(self.options)["longer_side_m"]))
            gt = load_world(source, WORLD_RESOLUTION_M, self.building_id)
        else:
            gt = generate_plan(ProceduralConfig(seed=self.seed, **{**procedural, **dict(self.options)}))
        return rotate_map(gt, self.rotation_deg, self.building_id) if self.rotation_deg else gt

    def materialise(self, folder: Path, procedural: dict) -> Path:
        """Write this building as a map_server folder under ``folder`` (once) and return its YAML."""
        yaml_path = folder / self.building_id / f"{self.building_id}.yaml"
        if not yaml_path.exists():
            save_with_rooms(self.load(procedural), yaml_path.parent, self.building_id)
        return yaml_path


def crop_map(gt: GroundTruthMap, window: tuple[int, int, int, int], map_id: str) -> GroundTruthMap:
    """The ``(row, col, height, width)`` window of ``gt``, with its one-cell frame made a wall.

    The frame closes the corridors that the cut opens, so the tile is a closed building of its own.
    """
    row, col, height, width = window
    data = gt.grid.data[row : row + height, col : col + width].copy()
    data[[0, -1], :] = CellState.OCCUPIED
    data[:, [0, -1]] = CellState.OCCUPIED
    rooms = None
    if gt.rooms is not None:
        rooms = np.where(data == CellState.OCCUPIED, 0, gt.rooms[row : row + height, col : col + width]).astype(np.uint8)
    return GroundTruthMap(map_id, OccupancyGrid(data, gt.grid.resolution_m), rooms, gt.source)


def tile_windows(shape: tuple[int, int], size: int, stride: int) -> list[tuple[int, int, int, int]]:
    """Windows of at most ``size`` cells a side, spread evenly over a plan of ``shape``, about ``stride`` apart."""
    def starts(length: int) -> list[int]:
        if length <= size:
            return [0]
        count = max(1, round((length - size) / stride) + 1)
        return [round(i * (length - size) / max(1, count - 1)) for i in range(count)] if count > 1 else [(length - size) // 2]

    height, width = min(shape[0], size), min(shape[1], size)
    return [(r, c, height, width) for r in starts(shape[0]) for c in starts(shape[1])]


def kth_tiles(split: str, kth_ids: list[str], size: int, stride: int, rotated_fraction: float) -> list[Building]:
    """The tiles of a split's KTH plans (``<plan>__tile<k>``); a seed-derived share is turned by a random angle."""
    out = []
    plans = bundled_maps()
    for plan in kth_ids:
        image = cv2.imread(str(plans[plan].with_suffix(".png")), cv2.IMREAD_GRAYSCALE)
        for k, window in enumerate(tile_windows(image.shape, size, stride)):
            building_id = f"{plan}__tile{k}"
            angle = _turn(zlib.crc32(building_id.encode()), rotated_fraction)
            out.append(Building(building_id, split, "kth_tile", rotation_deg=angle, source=plan, window=window))
    return out


def outside_fraction(gt: GroundTruthMap, robot_radius_m: float) -> float:
    """The share of the area reachable from ``default_start`` that lies outside every room.

    Near 0 for a closed building; large when the robot can leave it (a leaking plan), whose runs
    then explore the free space around the building.
    """
    reachable = reachable_area(gt, default_start(gt, robot_radius_m), robot_radius_m)
    inside = gt.rooms > 0 if gt.rooms is not None else np.ones(gt.grid.shape, dtype=bool)
    return float((reachable & ~inside).sum() / max(1, reachable.sum()))


def check_splits(kth: dict[str, list[str]]) -> None:
    """Every KTH id exists and sits in exactly one split; the test buildings are in no other split."""
    known = bundled_maps()
    seen: dict[str, str] = {}
    for split, ids in kth.items():
        if split not in SPLITS:
            raise SplitError(f"splits.{split} is not a split; splits are {', '.join(SPLITS)}")
        for building in ids:
            if building not in known:
                raise SplitError(f"splits.{split}.kth: {building!r} is not a bundled map; known: {', '.join(sorted(known))}")
            if building in seen:
                raise SplitError(f"building {building!r} is in both split {seen[building]!r} and split {split!r}")
            seen[building] = split


def buildings_of(split: str, section: dict, seed_offset: int, rotated_fraction: float, tiles: dict | None = None) -> list[Building]:
    """The procedural, KTH and KTH-tile buildings of one split, from its config section.

    Tiles (``tiles``: ``size_cells``, ``stride_cells``) are cut from the split's own KTH plans when
    its ``kth_tile_runs`` is positive. ``procedural_sets`` adds named groups of procedural buildings
    with their own options (``procedural_<name>_<seed>``). ``published_worlds`` (``manifest``, ``count``,
    ``longer_side_m``) adds the worlds of that many train-split environments of a published manifest
    (``published_<environment>``); no other split may have them. Procedural seeds are
    ``seed_offset + [seed_start, seed_start + procedural)`` so that splits never share a seed; a
    deterministic ``rotated_fraction`` of them is turned by a seed-derived angle.
    """
    out = [Building(b, split, "kth") for b in section.get("kth", [])]
    if tiles and int(section.get("kth_tile_runs", 0)) > 0:
        out += kth_tiles(split, list(section.get("kth", [])), int(tiles["size_cells"]), int(tiles["stride_cells"]), rotated_fraction)
    start = int(section.get("seed_start", 0)) + seed_offset
    for seed in range(start, start + int(section.get("procedural", 0))):
        out.append(_procedural(f"procedural_{seed}", split, seed, rotated_fraction, ()))
    worlds = section.get("published_worlds")
    if worlds:
        if split != "train":
            raise SplitError(f"splits.{split}.published_worlds: only the train split runs published worlds "
                             "(the published val environments judge the classifier)")
        for source in world_sources(Path(worlds["manifest"]), int(worlds["count"]), tuple(worlds["longer_side_m"])):
            building_id = f"published_{source.environment}"
            angle = _turn(zlib.crc32(building_id.encode()), rotated_fraction)
            out.append(Building(building_id, split, "published", rotation_deg=angle, source=str(source.image),
                                options=(("longer_side_m", source.longer_side_m),)))
    for group in section.get("procedural_sets", []):
        first = int(group.get("seed_start", 0)) + seed_offset
        options = tuple(sorted(dict(group.get("options", {})).items()))
        for seed in range(first, first + int(group["count"])):
            out.append(_procedural(f"procedural_{group['name']}_{seed}", split, seed, rotated_fraction, options))
    return out


def _procedural(building_id: str, split: str, seed: int, rotated_fraction: float, options: tuple) -> Building:
    return Building(building_id, split, "procedural", seed, _turn(seed, rotated_fraction), options=options)


def _turn(key: int, rotated_fraction: float) -> float:
    """A building's turn in degrees (0.1° steps), drawn from ``key``: a random angle for a ``rotated_fraction`` share, else 0."""
    rng = np.random.default_rng([key, 7])
    return round(float(rng.uniform(-180, 180)), 1) if rng.random() < rotated_fraction else 0.0


def random_start(gt: GroundTruthMap, robot_radius_m: float, rng: np.random.Generator, extra_clearance_m: float = 0.3) -> Pose2D:
    """A random start inside the rooms, in the traversable region of ``default_start``, clear of walls."""
    anchor = default_start(gt, robot_radius_m)
    clear = (traversable_mask(gt.grid, robot_radius_m) & (clearance_m(gt.grid) > robot_radius_m + extra_clearance_m)).astype(np.uint8)
    _, labels = cv2.connectedComponents(traversable_mask(gt.grid, robot_radius_m).astype(np.uint8), connectivity=8)
    row, col = gt.grid.world_to_cell(anchor.x, anchor.y)
    inside = gt.rooms > 0 if gt.rooms is not None else np.ones(gt.grid.shape, dtype=bool)
    candidates = np.argwhere((labels == labels[row, col]) & clear.astype(bool) & inside)
    if len(candidates) == 0:
        return anchor
    r, c = candidates[int(rng.integers(len(candidates)))]
    x, y = gt.grid.cell_to_world(int(r), int(c))
    return Pose2D(round(float(x), 2), round(float(y), 2), round(float(rng.uniform(-np.pi, np.pi)), 3))
