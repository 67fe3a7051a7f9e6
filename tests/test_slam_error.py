"""The SLAM registration error of the simulator's map: off, it is the map of before; on, a seeded map with
walls smeared across cells, drawn per episode by dataset generation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from explorekit.config import compose, resolve
from explorekit.engine.grid import CellState, OccupancyGrid, Pose2D
from explorekit.engine.maps import default_start, traversable_mask
from explorekit.engine.sensing import LidarConfig, beam_stops, new_evidence, scan_into
from explorekit.hookspecs import hookimpl
from explorekit.nn.render import grid_to_grey
from explorekit.protocols import Goal
from explorekit.runner import run_episode
from explorekit.validation import ConfigError
from explorekit_grid2d.simulator import Grid2DConfig, Grid2DSimulator, SlamConfig
from training.conf_io import load_config
from training.generate import plan_episodes
from training.realism import wall_runs


class LastMap:
    """Observer that keeps the known map of the last scan."""

    known: OccupancyGrid | None = None

    @hookimpl
    def explorekit_scan(self, event) -> None:
        self.known = event.known


def _final_map(tmp_path: Path, seed: int, sigma_xy_m: float, sigma_theta_deg: float) -> np.ndarray:
    """The known map at the end of a 300 s NF episode on the small KTH building."""
    last = LastMap()
    run_episode(compose(["map=kth_50052751", "tracking=none", "strategy=nf", f"seed={seed}", "runner.progress=false",
                         "simulator.max_time_s=300", f"simulator.slam.sigma_xy_m={sigma_xy_m}",
                         f"simulator.slam.sigma_theta_deg={sigma_theta_deg}"]),
                tmp_path / f"run_{seed}_{sigma_xy_m}_{sigma_theta_deg}", observers=(last,))
    assert last.known is not None
    return last.known.data.copy()


def _single_cell_run_share(known: np.ndarray) -> float:
    """The share of the occupied runs (along rows and columns) that are one cell long: 1 for walls drawn one cell thick."""
    return float(np.mean(wall_runs(grid_to_grey(known)) == 1))


def _occupied_per_free(known: np.ndarray) -> float:
    return np.count_nonzero(known == CellState.OCCUPIED) / np.count_nonzero(known == CellState.FREE)


def test_without_error_the_simulator_writes_exactly_the_scans_of_scan_into(small_map):
    """σ = 0 takes the plain scan: replaying the poses of a drive through ``scan_into`` without a SLAM error,
    on the same seed, gives the same map (an extra draw in one scan would turn every later scan's beams)."""
    config = Grid2DConfig(slam=SlamConfig(0.0, 0.0))
    sim = Grid2DSimulator(config, small_map)
    poses: list[Pose2D] = []
    start = default_start(small_map, config.robot_radius_m)
    sim.reset(seed=9, start=start, on_scan=lambda event: poses.append(event.pose))
    row, col = small_map.grid.world_to_cell(start.x, start.y)
    fits = traversable_mask(small_map.grid, config.robot_radius_m)
    path = [(row, c) for c in range(col, col + 40) if fits[row, c]]
    path = path[: next((i for i in range(1, len(path)) if path[i][1] != path[i - 1][1] + 1), len(path))]
    sim.step(Goal(0, path[-1], 0.0, {}, path=np.array(path)))
    assert len(poses) > 3
    replay = np.full(small_map.grid.shape, CellState.UNKNOWN, dtype=np.int8)
    rng = np.random.default_rng(9)
    stops = beam_stops(small_map.grid)
    for pose in poses:
        scan_into(replay, stops, small_map.grid.world_to_continuous(pose.x, pose.y), pose.theta, config.lidar, 0.1, rng)
    assert np.array_equal(replay, sim.observation.known.data)


def test_a_vanishing_error_writes_the_cells_of_the_plain_scan(main_map):
    """The misregistered path traces and counts the same cells as the fused scan when the error is ~0,
    also where the world's unknown cells end beams; walls, free space and ended beams included."""
    data = main_map.grid.data.copy()
    data[100:160, 250:330] = CellState.UNKNOWN
    stops = beam_stops(OccupancyGrid(data, 0.1))
    lidar = LidarConfig(noise_sigma_m=0.0, dropout=0.1)
    plain = np.full(data.shape, CellState.UNKNOWN, dtype=np.int8)
    counted, evidence = plain.copy(), new_evidence(data.shape)
    free_rows, free_cols = np.nonzero(data == CellState.FREE)
    picks = np.random.default_rng(0).integers(len(free_rows), size=30)
    for k, heading in zip(picks, np.linspace(-3.0, 3.0, len(picks))):
        position = (free_rows[k] + 0.37, free_cols[k] + 0.61)
        expected = scan_into(plain, stops, position, heading, lidar, 0.1, np.random.default_rng(int(k)))
        got = scan_into(counted, stops, position, heading, lidar, 0.1, np.random.default_rng(int(k)), (1e-12, 1e-12), evidence)
        assert got == expected
    assert np.array_equal(counted, plain)
    assert np.count_nonzero(plain == CellState.FREE) > 100_000 and np.count_nonzero(plain == CellState.OCCUPIED) > 1_000


def test_slam_error_is_seeded_and_smears_walls_across_cells(tmp_path):
    """On a KTH building the misregistered map is the same for the same seed, another for another seed,
    and its walls are bands several cells thick where the registered map draws them one cell thick."""
    clean = _final_map(tmp_path, 1, 0.0, 0.0)
    noisy = _final_map(tmp_path, 1, 0.05, 0.5)
    assert np.array_equal(noisy, _final_map(tmp_path / "again", 1, 0.05, 0.5))
    assert not np.array_equal(noisy, _final_map(tmp_path, 2, 0.05, 0.5))
    assert _single_cell_run_share(clean) > 0.9
    assert _single_cell_run_share(noisy) < 0.7
    assert _occupied_per_free(noisy) > 1.1 * _occupied_per_free(clean)


def test_a_misregistered_scan_needs_its_evidence(main_map):
    known = np.full(main_map.grid.shape, CellState.UNKNOWN, dtype=np.int8)
    with pytest.raises(ValueError, match="needs int32 evidence of the map's shape"):
        scan_into(known, beam_stops(main_map.grid), (100.5, 300.5), 0.0, LidarConfig(), 0.1, np.random.default_rng(0),
                  (0.05, 0.01))
    with pytest.raises(ValueError, match=r"must be two standard deviations >= 0"):
        scan_into(known, beam_stops(main_map.grid), (100.5, 300.5), 0.0, LidarConfig(), 0.1, np.random.default_rng(0),
                  (-0.05, 0.0), new_evidence(known.shape))


def test_slam_options_are_range_checked_and_name_their_key(registry):
    spec = resolve(compose(["map=kth_50052751", "tracking=none", "simulator.slam.sigma_theta_deg=0.3"]), registry)
    assert spec.simulator.config.slam == SlamConfig(0.0, 0.3)
    with pytest.raises(ConfigError, match=r"simulator\.slam\.sigma_xy_m=-0\.1 is outside the allowed range"):
        resolve(compose(["map=kth_50052751", "tracking=none", "simulator.slam.sigma_xy_m=-0.1"]), registry)
    with pytest.raises(ConfigError, match=r"simulator\.slam\.sigma_theta_deg"):
        SlamConfig(sigma_theta_deg=20.0)


def test_generation_draws_slam_error_per_noisy_episode_and_leaves_noise_and_seeds_as_they_were():
    off = load_config("generate", ["realism.slam_sigma_xy_m=[0.0,0.0]", "realism.slam_sigma_theta_deg=[0.0,0.0]"])
    on = load_config("generate", ["realism.slam_sigma_xy_m=[0.01,0.04]", "realism.slam_sigma_theta_deg=[0.1,0.4]"])
    plain, drawn = plan_episodes(off), plan_episodes(on)
    assert all(not e.slam for e in plain)
    assert [(e.episode_id, e.seed, e.lidar) for e in drawn] == [(e.episode_id, e.seed, e.lidar) for e in plain]
    noisy = [e for e in drawn if e.lidar]
    assert noisy and all(0.01 <= e.slam["sigma_xy_m"] <= 0.04 and 0.1 <= e.slam["sigma_theta_deg"] <= 0.4 for e in noisy)
    assert all(not e.slam for e in drawn if not e.lidar)  # clean runs: the simulator's own, perfect map
    assert len({e.slam["sigma_xy_m"] for e in noisy}) > len(noisy) // 2


def test_generation_rejects_a_slam_range_beyond_the_simulator():
    from training.generate import validate

    with pytest.raises(ConfigError, match=r"realism\.slam_sigma_xy_m"):
        validate(load_config("generate", ["realism.slam_sigma_xy_m=[0.0,2.0]"]))
