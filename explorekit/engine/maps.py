"""ROS map_server I/O, ground-truth maps, start poses and the reachable area.

The reader follows map_server's ``trinary`` mode: a pixel value v gives occupancy probability
p = (255 − v)/255 (or v/255 with ``negate: 1``); p > occupied_thresh is occupied, p < free_thresh
is free, anything between is unknown.

Unknown cells of a world (a ground-truth map) are outside the world: nothing was observed there, so
the robot never enters them nor comes closer to them than its radius, as with walls
(``traversable_mask``), a LiDAR beam that reaches one ends without a return
(``sensing.beam_stops``), and they are never part of the reachable area.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from explorekit.engine.grid import CellState, OccupancyGrid, Pose2D

REQUIRED_KEYS = ("image", "resolution", "origin")
KNOWN_KEYS = frozenset({"image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode"})
MAX_CELLS = 50_000_000
DEFAULT_MIN_REACHABLE_M2 = 10.0
_SQUARE = np.ones((3, 3), dtype=np.uint8)


class MapFormatError(ValueError):
    """A map file that cannot be read or is inconsistent; names the file and the field."""

    def __init__(self, path: Path | str, field: str, problem: str) -> None:
        self.path = str(path)
        self.field = field
        super().__init__(f"{path}: field '{field}': {problem}")


class StartPoseError(ValueError):
    """A start pose that is outside the map, in an obstacle or unknown space, too close to either, or boxed in."""


@dataclass(frozen=True, eq=False)
class GroundTruthMap:
    """The true building: its occupancy grid, optional room labels (0 = no room) and identity."""

    map_id: str
    grid: OccupancyGrid
    rooms: np.ndarray | None = None
    source: str = ""


def _number(path: Path, doc: dict[str, Any], key: str, default: float | None = None) -> float:
    value = doc.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MapFormatError(path, key, f"must be a number, got {value!r}")
    if not math.isfinite(value):
        raise MapFormatError(path, key, f"must be finite, got {value!r}")
    return float(value)


def read_map_yaml(path: Path | str) -> dict[str, Any]:
    """Parse and validate a map_server YAML file; returns its fields with defaults filled in."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise MapFormatError(path, "<file>", f"cannot be read ({exc.strerror or exc})") from None
    try:
        doc = yaml.safe_load(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise MapFormatError(path, "<file>", f"is not UTF-8 text (byte {exc.start})") from None
    except yaml.YAMLError as exc:
        raise MapFormatError(path, "<file>", f"is not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(doc, dict):
        raise MapFormatError(path, "<file>", f"must be a YAML mapping, got {type(doc).__name__}")
    for key in REQUIRED_KEYS:
        if key not in doc:
            raise MapFormatError(path, key, "is required but missing")
    extra = sorted(str(k) for k in doc if k not in KNOWN_KEYS)
    if extra:
        raise MapFormatError(path, extra[0], f"is not a map_server key (known: {', '.join(sorted(KNOWN_KEYS))})")
    image = doc["image"]
    if not isinstance(image, str) or not image:
        raise MapFormatError(path, "image", f"must be a file name, got {image!r}")
    if "\0" in image:
        raise MapFormatError(path, "image", f"must be a file name without NUL characters, got {image!r}")
    resolution = _number(path, doc, "resolution")
    if resolution <= 0:
        raise MapFormatError(path, "resolution", f"must be > 0 metres per cell, got {resolution}")
    origin = doc["origin"]
    if not isinstance(origin, (list, tuple)) or len(origin) != 3:
        raise MapFormatError(path, "origin", f"must be [x, y, yaw], got {origin!r}")
    for value in origin:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise MapFormatError(path, "origin", f"must hold three finite numbers, got {origin!r}")
    if origin[2] != 0:
        raise MapFormatError(path, "origin", f"a non-zero yaw ({origin[2]}) is not supported; rotate the image instead")
    negate = doc.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapFormatError(path, "negate", f"must be 0 or 1, got {negate!r}")
    occupied = _number(path, doc, "occupied_thresh", 0.65)
    free = _number(path, doc, "free_thresh", 0.196)
    if not 0.0 <= free < occupied <= 1.0:
        raise MapFormatError(path, "free_thresh", f"need 0 ≤ free_thresh < occupied_thresh ≤ 1, got {free} and {occupied}")
    mode = doc.get("mode", "trinary")
    if mode != "trinary":
        raise MapFormatError(path, "mode", f"only 'trinary' is supported, got {mode!r}")
    return {
        "image": image,
        "resolution": resolution,
        "origin": Pose2D(float(origin[0]), float(origin[1]), 0.0),
        "negate": int(negate),
        "occupied_thresh": occupied,
        "free_thresh": free,
    }


def _resolve_image(yaml_path: Path, image: str) -> Path:
    folder = yaml_path.resolve().parent
    target = (folder / image).resolve()
    if not target.is_relative_to(folder):
        raise MapFormatError(yaml_path, "image", f"{image!r} points outside the map folder {folder}")
    return target


def read_grey_image(path: Path, owner: Path | None = None, field: str = "image") -> np.ndarray:
    """Read an 8-bit image as a 2-D uint8 array (RGB is converted to grey); errors name ``owner``'s field."""
    owner = owner or path
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise MapFormatError(owner, field, f"cannot read {path} ({exc.strerror or exc})") from None
    buffer = np.frombuffer(data, dtype=np.uint8)
    if buffer.size == 0:
        raise MapFormatError(owner, field, f"{path} is empty")
    image = cv2.imdecode(buffer, cv2.IMREAD_UNCHANGED)
    if image is None:
        raise MapFormatError(owner, field, f"{path} is not a readable PNG/PGM image (truncated or corrupt)")
    if image.dtype != np.uint8:
        raise MapFormatError(owner, field, f"{path} must be 8-bit, got {image.dtype}")
    if image.ndim == 3:
        channels = image.shape[2]
        if channels == 4:
            image = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
        elif channels == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        else:
            raise MapFormatError(owner, field, f"{path} has {channels} channels; need grey, RGB or RGBA")
    if image.ndim != 2 or image.size == 0:
        raise MapFormatError(owner, field, f"{path} has an unusable shape {image.shape}")
    if image.size > MAX_CELLS:
        raise MapFormatError(owner, field, f"{path} has {image.size} pixels, more than the limit of {MAX_CELLS}")
    return image


def pixels_to_occupancy(pixels: np.ndarray, negate: int, occupied_thresh: float, free_thresh: float) -> np.ndarray:
    """map_server's trinary interpretation of grey pixel values, as an int8 occupancy array."""
    values = pixels.astype(np.float64)
    p = values / 255.0 if negate else (255.0 - values) / 255.0
    data = np.full(pixels.shape, CellState.UNKNOWN, dtype=np.int8)
    data[p > occupied_thresh] = CellState.OCCUPIED
    data[p < free_thresh] = CellState.FREE
    return data


def load_map_server(yaml_path: Path | str, map_id: str | None = None) -> GroundTruthMap:
    """Load a map_server folder's YAML + image (and ``<stem>.rooms.png`` room labels when present)."""
    yaml_path = Path(yaml_path)
    meta = read_map_yaml(yaml_path)
    image_path = _resolve_image(yaml_path, meta["image"])
    if image_path.suffix.lower() not in (".png", ".pgm"):
        raise MapFormatError(yaml_path, "image", f"{image_path.name} must be a .png or .pgm file")
    pixels = read_grey_image(image_path, yaml_path)
    data = pixels_to_occupancy(pixels, meta["negate"], meta["occupied_thresh"], meta["free_thresh"])
    grid = OccupancyGrid(data, meta["resolution"], meta["origin"])
    rooms_path = image_path.with_name(image_path.stem + ".rooms.png")
    rooms = read_grey_image(rooms_path, yaml_path, "rooms") if rooms_path.exists() else None
    if rooms is not None and rooms.shape != data.shape:
        raise MapFormatError(yaml_path, "rooms", f"{rooms_path.name} is {rooms.shape}, the map is {data.shape}")
    return GroundTruthMap(map_id or yaml_path.stem, grid, rooms, str(yaml_path))


def save_map_server(grid: OccupancyGrid, folder: Path | str, stem: str) -> Path:
    """Write ``grid`` as a map_server folder (PNG 254 free / 0 occupied / 205 unknown + YAML); returns the YAML."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    pixels = np.full(grid.shape, 205, dtype=np.uint8)
    pixels[grid.free] = 254
    pixels[grid.occupied] = 0
    cv2.imwrite(str(folder / f"{stem}.png"), pixels)
    doc = {
        "image": f"{stem}.png",
        "resolution": grid.resolution_m,
        "origin": [grid.origin.x, grid.origin.y, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    yaml_path = folder / f"{stem}.yaml"
    yaml_path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return yaml_path


def clearance_m(grid: OccupancyGrid) -> np.ndarray:
    """Distance in metres from every cell to the nearest occupied cell (the map's edge counts as open)."""
    not_occupied = (~grid.occupied).astype(np.uint8)
    return cv2.distanceTransform(not_occupied, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * grid.resolution_m


def free_clearance_m(grid: OccupancyGrid) -> np.ndarray:
    """Distance in metres from every cell to the nearest occupied or unknown cell (the map's edge counts
    as open, as in ``clearance_m``)."""
    return cv2.distanceTransform(grid.free.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * grid.resolution_m


def traversable_mask(grid: OccupancyGrid, robot_radius_m: float) -> np.ndarray:
    """Free cells where a disc of ``robot_radius_m`` touches no occupied and no unknown cell.

    In a world this is where the robot fits: its unknown cells are outside it. In the robot's own map
    it is where the planner may send the robot: an unknown cell there may be outside the world, so the
    robot keeps as clear of it as of a wall. A scan marks free only cells that are free in the world
    and never marks an occupied or unknown world cell free, so every cell traversable in the robot's
    map is one where the robot fits in the world.
    """
    return grid.free & (free_clearance_m(grid) > robot_radius_m)


def validate_start(
    gt: GroundTruthMap, start: Pose2D, robot_radius_m: float, min_reachable_m2: float = DEFAULT_MIN_REACHABLE_M2
) -> tuple[int, int]:
    """The start cell, after checking it is inside the map, free, clear of walls and of unknown space,
    and that at least ``min_reachable_m2`` of free space is reachable from it.

    A start in a small pocket (the tip of a ray fan, a speck of free space) would report full coverage
    after a few seconds; the minimum area makes that an error instead.
    """
    grid = gt.grid
    row, col = grid.world_to_cell(start.x, start.y)
    where = f"start pose ({start.x:.2f}, {start.y:.2f}) m on map {gt.map_id!r}"
    if not grid.in_bounds(row, col):
        width_m, height_m = grid.shape[1] * grid.resolution_m, grid.shape[0] * grid.resolution_m
        raise StartPoseError(f"{where} lies outside the map ({width_m:.1f} × {height_m:.1f} m)")
    if grid.data[row, col] == CellState.OCCUPIED:
        raise StartPoseError(f"{where} lies in an obstacle")
    if grid.data[row, col] != CellState.FREE:
        raise StartPoseError(f"{where} lies in unknown space, which is outside the world")
    wall = float(clearance_m(grid)[row, col])
    if wall <= robot_radius_m:
        raise StartPoseError(f"{where} is {wall:.2f} m from a wall, closer than the robot radius {robot_radius_m} m")
    outside = float(free_clearance_m(grid)[row, col])
    if outside <= robot_radius_m:
        raise StartPoseError(f"{where} is {outside:.2f} m from unknown space (outside the world), closer than the robot "
                             f"radius {robot_radius_m} m")
    area_m2 = float(reachable_area(gt, start, robot_radius_m).sum()) * grid.resolution_m**2
    if area_m2 < min_reachable_m2:
        raise StartPoseError(f"{where} is boxed in: only {area_m2:.2f} m² of free space is reachable from it, less than "
                             f"map.min_reachable_m2={min_reachable_m2:g} m²")
    return row, col


def reachable_area(gt: GroundTruthMap, start: Pose2D, robot_radius_m: float) -> np.ndarray:
    """Free cells that a robot starting at ``start`` can sense from reachable poses.

    The robot's centre moves through the cells where it fits (``traversable_mask``) connected to
    the start; the area is that component grown through free space (a geodesic dilation, so it never
    crosses a wall or enters unknown space) by the robot radius plus one cell, which takes in the cells
    along walls and in corners.
    """
    grid = gt.grid
    traversable = traversable_mask(grid, robot_radius_m).astype(np.uint8)
    row, col = grid.world_to_cell(start.x, start.y)
    if not grid.in_bounds(row, col) or not traversable[row, col]:
        return np.zeros(grid.shape, dtype=bool)
    _, labels = cv2.connectedComponents(traversable, connectivity=8, ltype=cv2.CV_32S)
    area = (labels == labels[row, col]).astype(np.uint8)
    free = grid.free.astype(np.uint8)
    for _ in range(int(math.ceil(robot_radius_m / grid.resolution_m)) + 1):
        area = cv2.dilate(area, _SQUARE) & free
    return area.astype(bool)


def default_start(gt: GroundTruthMap, robot_radius_m: float) -> Pose2D:
    """A deterministic start: the most open cell of the largest region where the robot fits, inside the rooms.

    Openness is the distance to the nearest occupied or unknown cell, so the start is never the tip of
    a ray fan of free space reaching into unknown. Room labels, when present, keep the start inside the
    building rather than in free space outside its walls.
    """
    grid = gt.grid
    clearance = free_clearance_m(grid)
    traversable = (grid.free & (clearance > robot_radius_m)).astype(np.uint8)
    if not traversable.any():
        raise StartPoseError(f"map {gt.map_id!r} has no free cell farther than the robot radius {robot_radius_m} m from "
                             "every occupied and unknown cell")
    count, labels, stats, _ = cv2.connectedComponentsWithStats(traversable, connectivity=8, ltype=cv2.CV_32S)
    inside = gt.rooms > 0 if gt.rooms is not None else np.ones(grid.shape, dtype=bool)
    sizes = np.bincount(labels[inside & (labels > 0)], minlength=count)
    if sizes.max() == 0:
        sizes = stats[:, cv2.CC_STAT_AREA].copy()
        sizes[0] = 0
    best = int(np.argmax(sizes))
    score = np.where((labels == best) & inside, clearance, -1.0)
    row, col = np.unravel_index(int(np.argmax(score)), score.shape)
    x, y = grid.cell_to_world(row, col)
    return Pose2D(round(float(x), 2), round(float(y), 2), 0.0)
