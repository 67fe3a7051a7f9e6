"""Issue 15: unknown cells of a world are outside it: never entered, never seen through, never reachable.

Worlds with unknown cells: a synthetic room whose door opens onto unknown with a ray fan of free cells
beyond it, and the last snapshot of each real SLAM run in ``shared/maps/real_sequences`` (gmapping maps,
read at 0.05 m per pixel, gmapping's default resolution). Every bundled map is replayed against its
ground truth too.
"""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from conftest import grid_from_rows
from explorekit.config import compose, resolve
from explorekit.engine.grid import CellState, Pose2D
from explorekit.engine.maps import (
    GroundTruthMap,
    StartPoseError,
    clearance_m,
    default_start,
    load_map_server,
    reachable_area,
    traversable_mask,
    validate_start,
)
from explorekit.engine.sensing import LidarConfig, beam_stops, integrate_scan, scan_into, simulate_scan
from explorekit.protocols import Goal
from explorekit.runner import run_episode
from explorekit.validation import ConfigError
from explorekit_grid2d.simulator import Grid2DConfig, Grid2DSimulator
from explorekit_maps.sources import bundled_maps

SHARED = Path(__file__).resolve().parents[2] / "shared"
REAL = SHARED / "maps" / "real_sequences"
LAST_SNAPSHOTS = ("intel/snapshot_23.png", "fr79/snapshot_15.png", "maguayo/snapshot_73.png")
GMAPPING_RESOLUTION_M = 0.05
RADIUS = 0.2
EXPLOREKIT = str(Path(sys.executable).with_name("explorekit"))

# The synthetic world, in cells of 0.05 m: a 6.8 m room with 0.1 m walls, a 0.5 m door in its east wall,
# and a fan of one-cell rays of free space reaching 5 m from the door into the unknown around it.
ROOM, WALL, DOOR, MARGIN, RAY = 136, 2, 10, 120, 100


def write_world(folder: Path, pixels: np.ndarray, stem: str = "world") -> Path:
    """A map_server folder (PNG + YAML at 0.05 m per pixel) holding ``pixels``; returns the YAML."""
    folder.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(folder / f"{stem}.png"), pixels)
    yaml_path = folder / f"{stem}.yaml"
    yaml_path.write_text(f"image: {stem}.png\nresolution: {GMAPPING_RESOLUTION_M}\norigin: [0.0, 0.0, 0.0]\n")
    return yaml_path


def door_room() -> tuple[np.ndarray, tuple[slice, slice]]:
    """The synthetic world's pixels (0 occupied, 205 unknown, 254 free) and the room's interior."""
    size = ROOM + 2 * WALL + 2 * MARGIN
    pixels = np.full((size, size), 205, np.uint8)
    pixels[MARGIN : MARGIN + ROOM + 2 * WALL, MARGIN : MARGIN + ROOM + 2 * WALL] = 0
    inside = slice(MARGIN + WALL, MARGIN + WALL + ROOM)
    pixels[inside, inside] = 254
    middle = MARGIN + WALL + ROOM // 2
    east = MARGIN + WALL + ROOM
    pixels[middle - DOOR // 2 : middle + DOOR // 2, east : east + WALL] = 254
    for degrees in range(-30, 31, 6):
        angle = np.radians(degrees)
        tip = (int(round(east + WALL + RAY * np.cos(angle))), int(round(middle + RAY * np.sin(angle))))
        cv2.line(pixels, (east + WALL, middle), tip, 254, thickness=1)
    return pixels, (inside, inside)


def episode(yaml_path: Path, out: Path, *overrides: str):
    cfg = compose(["map=map_server", f"map.path={yaml_path}", "tracking=none", "runner.progress=false", *overrides])
    return run_episode(cfg, out)


def trajectory_cells(gt: GroundTruthMap, trajectory: np.ndarray) -> np.ndarray:
    """The (row, col) cell of every trajectory point."""
    rows, cols = gt.grid.world_to_continuous(trajectory[:, 0], trajectory[:, 1])
    return np.stack([np.floor(rows), np.floor(cols)], axis=1).astype(np.int64)


def assert_every_point_fits(gt: GroundTruthMap, trajectory: np.ndarray) -> None:
    """Every trajectory point lies in a free ground-truth cell where the robot fits."""
    cells = trajectory_cells(gt, trajectory)
    fits = traversable_mask(gt.grid, RADIUS)
    unfit = cells[~fits[cells[:, 0], cells[:, 1]]]
    assert len(cells) > 0 and len(unfit) == 0, f"{len(unfit)} of {len(cells)} points where the robot does not fit: {unfit[:3]}"


# Sensing: a beam ends at an unknown cell.

def test_a_beam_that_reaches_an_unknown_cell_ends_there_and_observes_nothing_beyond():
    world = grid_from_rows([
        "#############",
        "#.....?.....#",
        "#############",
    ])
    lidar = LidarConfig(beams=720, noise_sigma_m=0.0, random_phase=False)
    known = np.full(world.shape, CellState.UNKNOWN, dtype=np.int8)
    scan_into(known, beam_stops(world), (1.5, 1.5), 0.0, lidar, 0.1, np.random.default_rng(0))
    assert (known[1, 1:6] == CellState.FREE).all()
    assert (known[1, 6:] == CellState.UNKNOWN).all()  # the unknown cell, the free cells and the wall beyond it
    assert (known[0, 1:6] == CellState.OCCUPIED).all() and (known[2, 1:6] == CellState.OCCUPIED).all()
    assert known[1, 0] == CellState.OCCUPIED
    # The same world read as see-through (the occupied mask alone) shows what the rule changes.
    see_through = np.full(world.shape, CellState.UNKNOWN, dtype=np.int8)
    scan_into(see_through, world.occupied, (1.5, 1.5), 0.0, lidar, 0.1, np.random.default_rng(0))
    assert (see_through[1, 1:12] == CellState.FREE).all() and see_through[1, 12] == CellState.OCCUPIED


@pytest.mark.parametrize("lidar", [
    LidarConfig(noise_sigma_m=0.0),
    LidarConfig(noise_sigma_m=0.0, dropout=0.15, beams=720, range_m=6.0),
    LidarConfig(noise_sigma_m=0.0, fov_deg=270.0, beams=181, random_phase=False),
], ids=["default-noiseless", "dropout-720", "270deg"])
def test_a_scan_of_a_world_with_unknown_cells_is_the_scan_against_them_as_walls_without_their_marks(main_map, lidar):
    # Unknown blobs on the real plan. Casting against occupied-or-unknown and integrating marks each
    # unknown cell a beam reached as a wall; without noise, taking those marks back must give exactly
    # the map of the scan that ends such beams without a return.
    data = main_map.grid.data.copy()
    rng = np.random.default_rng(4)
    for _ in range(60):
        r, c = rng.integers(0, data.shape[0]), rng.integers(0, data.shape[1])
        data[r : r + rng.integers(1, 12), c : c + rng.integers(1, 12)] = CellState.UNKNOWN
    world = main_map.grid.with_data(data)
    stops, walls = beam_stops(world), np.ascontiguousarray(world.occupied | world.unknown)
    fused = np.full(world.shape, CellState.UNKNOWN, dtype=np.int8)
    reference = fused.copy()
    fused_rng, reference_rng = np.random.default_rng(5), np.random.default_rng(5)
    free_rows, free_cols = np.nonzero(world.free)
    for k, heading in zip(np.random.default_rng(0).integers(len(free_rows), size=25), np.linspace(-3.0, 3.0, 25)):
        position = (free_rows[k] + 0.37, free_cols[k] + 0.61)
        scan_into(fused, stops, position, heading, lidar, 0.1, fused_rng)
        angles = lidar.beam_angles(heading, reference_rng)
        integrate_scan(reference, *position, angles, *simulate_scan(walls, position, angles, lidar, 0.1, reference_rng))
        reference[world.unknown] = CellState.UNKNOWN
        assert np.array_equal(fused, reference)
    assert fused_rng.random() == reference_rng.random()
    assert (fused[world.unknown] == CellState.UNKNOWN).all()
    assert world.free[fused == CellState.FREE].all() and np.count_nonzero(fused == CellState.FREE) > 10_000


# Fit, start poses and the reachable area.

def test_the_robot_keeps_its_radius_from_unknown_cells_as_from_walls():
    world = grid_from_rows(["." * 21] * 21, resolution=0.05)
    world.data[10, 10] = CellState.UNKNOWN
    fits = traversable_mask(world, RADIUS)
    assert not fits[10, 14] and fits[10, 15]  # 0.20 m from the speck is too close, 0.25 m is not
    assert not fits[10, 10]
    assert clearance_m(world)[10, 14] > RADIUS  # no wall in sight: the unknown cell alone keeps the robot off
    gt = GroundTruthMap("speck", world)
    sim = Grid2DSimulator(Grid2DConfig(), gt)
    with pytest.raises(StartPoseError, match="does not fit"):
        sim.reset(seed=0, start=Pose2D(*world.cell_to_world(10, 13)))


def test_a_step_whose_first_cell_does_not_fit_leaves_the_robot_where_it_is():
    world = grid_from_rows(["." * 41] * 21, resolution=0.05)
    world.data[10, 30] = CellState.UNKNOWN
    sim = Grid2DSimulator(Grid2DConfig(), GroundTruthMap("speck", world))
    start = Pose2D(*world.cell_to_world(10, 25), 0.0)  # 0.25 m from the speck: the robot fits, one cell on it does not
    sim.reset(seed=0, start=start)
    step = sim.step(Goal(0, (10, 29), 0.0, {}, path=np.array([(10, c) for c in range(25, 30)])))
    assert step.info["blocked"] and not step.info["reached"]
    assert step.observation.pose == start and step.observation.distance_m == 0.0 and step.observation.time_s == 0.0


def test_the_default_start_keeps_off_ray_fans_and_the_reachable_area_is_the_room(tmp_path):
    pixels, interior = door_room()
    gt = load_map_server(write_world(tmp_path, pixels))
    start = default_start(gt, RADIUS)
    row, col = validate_start(gt, start, RADIUS)
    assert interior[0].start <= row < interior[0].stop and interior[1].start <= col < interior[1].stop
    # Counting occupied cells only, the tip of a 5 m ray is more open than the middle of the room.
    assert clearance_m(gt.grid)[gt.grid.free].max() > clearance_m(gt.grid)[row, col] + 1.0
    area = reachable_area(gt, start, RADIUS)
    room = np.zeros(gt.grid.shape, dtype=bool)
    room[interior] = True
    assert area[room].all() and not area[gt.grid.unknown].any()
    east = interior[1].stop
    # The rays are too thin for the robot: the area, grown by its radius from where it fits, stops at their roots.
    assert not area[:, east + WALL + 3 :].any()
    assert (area & ~room).sum() * GMAPPING_RESOLUTION_M**2 < 0.1
    tip = Pose2D(*gt.grid.cell_to_world(room.shape[0] // 2, east + WALL + RAY - 1))
    with pytest.raises(StartPoseError, match="from unknown space"):
        validate_start(gt, tip, RADIUS)


def pocket() -> np.ndarray:
    """A walled 1.3 × 2.0 m pocket of free space (2.6 m²) in unknown space."""
    pixels = np.full((80, 80), 205, np.uint8)
    pixels[18:62, 25:55] = 0
    pixels[20:60, 27:53] = 254
    return pixels


def test_a_start_in_a_pocket_below_the_minimum_area_is_refused_naming_the_area(tmp_path):
    yaml_path = write_world(tmp_path / "m", pocket())
    gt = load_map_server(yaml_path)
    start = Pose2D(2.0, 2.0)
    with pytest.raises(StartPoseError, match=r"only 2\.60 m² of free space is reachable .* map\.min_reachable_m2=10 m²"):
        validate_start(gt, start, RADIUS)
    proc = subprocess.run([EXPLOREKIT, "run", "tracking=none", f"hydra.run.dir={tmp_path / 'h'}", "map=map_server",
                           f"map.path={yaml_path}", "map.start=[2.0,2.0,0.0]"], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2 and "only 2.60 m²" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    result = episode(yaml_path, tmp_path / "o", "map.start=[2.0,2.0,0.0]", "map.min_reachable_m2=2.5")
    assert result.status == "frontiers_exhausted" and result.reachable_m2 == pytest.approx(2.6)


@pytest.mark.parametrize("value", [-1, "large", None])
def test_min_reachable_is_validated_like_the_other_map_keys(registry, value):
    cfg = compose(["map=kth_50052751", "tracking=none"])
    cfg.map.min_reachable_m2 = value
    with pytest.raises(ConfigError, match="map.min_reachable_m2="):
        resolve(cfg, registry)
    assert resolve(compose(["map=kth_50052751", "map.min_reachable_m2=3"]), registry).min_reachable_m2 == 3.0


# Whole episodes.

def test_a_room_whose_door_opens_onto_unknown_is_explored_as_the_room_alone(tmp_path):
    pixels, interior = door_room()
    yaml_path = write_world(tmp_path / "m", pixels)
    result = episode(yaml_path, tmp_path / "o")
    assert result.status == "frontiers_exhausted", result.reason
    assert result.reachable_m2 == pytest.approx(6.8 * 6.8, abs=0.1)
    assert result.final_coverage >= 0.95
    gt = load_map_server(yaml_path)
    cells = trajectory_cells(gt, result.trajectory)
    inside = ((cells[:, 0] >= interior[0].start) & (cells[:, 0] < interior[0].stop)
              & (cells[:, 1] >= interior[1].start) & (cells[:, 1] < interior[1].stop))
    assert inside.all(), cells[~inside][:5]
    assert_every_point_fits(gt, result.trajectory)


@pytest.mark.parametrize("map_id", sorted(bundled_maps()))
def test_every_trajectory_point_on_a_bundled_map_is_where_the_robot_fits(tmp_path, map_id):
    cfg = compose([f"map={map_id}", "tracking=none", "runner.progress=false", "termination.time_budget.budget_s=400"])
    result = run_episode(cfg, tmp_path)
    assert result.status == "time_budget", result.reason
    assert_every_point_fits(load_map_server(bundled_maps()[map_id], map_id), result.trajectory)


@pytest.mark.slow
@pytest.mark.skipif(not REAL.is_dir(), reason=f"the real SLAM snapshots are not there: no folder {REAL} "
                                               "(the shared folder beside the repository)")
@pytest.mark.parametrize("snapshot", LAST_SNAPSHOTS)
def test_the_last_snapshot_of_a_real_slam_run_is_explored_to_the_end(tmp_path, snapshot):
    source = REAL / snapshot
    if not source.is_file():
        pytest.skip(f"{source} is missing from the shared folder")
    folder = tmp_path / "m"
    folder.mkdir()
    stem = Path(snapshot).parent.name
    shutil.copy(source, folder / f"{stem}.png")
    yaml_path = folder / f"{stem}.yaml"
    yaml_path.write_text(f"image: {stem}.png\nresolution: {GMAPPING_RESOLUTION_M}\norigin: [0.0, 0.0, 0.0]\n")
    result = episode(yaml_path, tmp_path / "o")
    assert result.status == "frontiers_exhausted", result.reason
    assert result.final_coverage >= 0.95
    gt = load_map_server(yaml_path)
    free_m2 = gt.grid.free.sum() * GMAPPING_RESOLUTION_M**2
    assert 0.5 * free_m2 < result.reachable_m2 <= free_m2
    assert_every_point_fits(gt, result.trajectory)
    saved = json.loads((tmp_path / "o" / "result.json").read_text())
    assert saved["status"] == "frontiers_exhausted" and saved["reachable_m2"] == pytest.approx(result.reachable_m2)
