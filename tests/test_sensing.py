import math

import numpy as np
import pytest

from conftest import grid_from_rows
from explorekit.engine.grid import CellState
from explorekit.engine.sensing import LidarConfig, cast_rays, count_visible_unknown, integrate_scan, scan_into, simulate_scan
from explorekit.validation import ConfigError


def brute_force_range(occupied: np.ndarray, r0: float, c0: float, angle: float, max_range: float) -> float:
    """Entry distance of the ray into every occupied cell (slab test), minimum over cells; no traversal."""
    dr, dc = -math.sin(angle), math.cos(angle)
    best = max_range
    for r, c in zip(*np.nonzero(occupied)):
        t_lo, t_hi = 0.0, math.inf
        for origin, d, lo, hi in ((r0, dr, r, r + 1), (c0, dc, c, c + 1)):
            if abs(d) < 1e-15:
                if not lo <= origin < hi:
                    t_lo, t_hi = 1.0, 0.0
                continue
            a, b = (lo - origin) / d, (hi - origin) / d
            t_lo, t_hi = max(t_lo, min(a, b)), min(t_hi, max(a, b))
        if t_lo <= t_hi and t_lo < best:
            best = t_lo
    return best


def test_ray_casting_matches_brute_force_on_a_real_map_patch(main_map):
    occupied = np.ascontiguousarray(main_map.grid.occupied[300:380, 300:420])
    rng = np.random.default_rng(1)
    free_rows, free_cols = np.nonzero(~occupied)
    checked = 0
    for _ in range(12):
        k = rng.integers(len(free_rows))
        r0, c0 = free_rows[k] + rng.random(), free_cols[k] + rng.random()
        angles = rng.uniform(-math.pi, math.pi, 30)
        ranges, hits = cast_rays(occupied, r0, c0, angles, 60.0)
        for angle, got, hit in zip(angles, ranges, hits):
            expected = brute_force_range(occupied, r0, c0, angle, 60.0)
            if expected < 60.0:
                assert hit
                assert got == pytest.approx(expected, abs=1e-9)
            else:
                assert not hit
            checked += 1
    assert checked == 360


def test_integrate_scan_marks_free_space_and_the_wall():
    truth = grid_from_rows([
        "##########",
        "#........#",
        "#........#",
        "##########",
    ])
    known = np.full(truth.shape, CellState.UNKNOWN, dtype=np.int8)
    lidar = LidarConfig(range_m=10.0, beams=720, noise_sigma_m=0.0, random_phase=False)
    angles = lidar.beam_angles(0.0)
    ranges, hits, valid, cells = simulate_scan(truth.occupied, (2.0, 4.5), angles, lidar, 0.1, np.random.default_rng(0))
    integrate_scan(known, 2.0, 4.5, angles, ranges, hits, valid, cells)
    assert np.array_equal(known[1:3, 1:9], np.zeros((2, 8), np.int8))
    assert (known[0, 1:9] == CellState.OCCUPIED).all() and (known[3, 1:9] == CellState.OCCUPIED).all()
    assert known[1, 0] == CellState.OCCUPIED and known[2, 9] == CellState.OCCUPIED


def test_integrate_scan_reports_the_bounding_box_of_the_cells_it_changed(main_map):
    known = np.full(main_map.grid.shape, CellState.UNKNOWN, dtype=np.int8)
    lidar = LidarConfig(noise_sigma_m=0.03)
    rng = np.random.default_rng(1)
    for position in [(300.5, 400.5), (303.5, 401.5), (303.5, 401.5)]:
        before = known.copy()
        angles = lidar.beam_angles(0.3, rng)
        ranges, hits, valid, cells = simulate_scan(main_map.grid.occupied, position, angles, lidar, 0.1, rng)
        count, top, bottom, left, right = integrate_scan(known, *position, angles, ranges, hits, valid, cells)
        rows, cols = np.nonzero(known != before)
        assert count == rows.size
        if count:
            assert (top, bottom, left, right) == (rows.min(), rows.max() + 1, cols.min(), cols.max() + 1)
        else:
            assert (top, bottom, left, right) == (0, 0, 0, 0)


@pytest.mark.parametrize("lidar", [
    LidarConfig(),
    LidarConfig(noise_sigma_m=0.08, dropout=0.15, beams=720, range_m=6.0),
    LidarConfig(noise_sigma_m=0.0, fov_deg=270.0, beams=181, random_phase=False),
], ids=["default", "noisy-720", "noiseless-270deg"])
def test_fused_scan_equals_cast_then_integrate_on_a_real_map(main_map, lidar):
    occupied = np.ascontiguousarray(main_map.grid.occupied)
    fused_known = np.full(main_map.grid.shape, CellState.UNKNOWN, dtype=np.int8)
    reference_known = fused_known.copy()
    fused_rng, reference_rng = np.random.default_rng(5), np.random.default_rng(5)
    free_rows, free_cols = np.nonzero(main_map.grid.free)
    picks = np.random.default_rng(0).integers(len(free_rows), size=25)
    for k, heading in zip(picks, np.linspace(-3.0, 3.0, len(picks))):
        position = (free_rows[k] + 0.37, free_cols[k] + 0.61)
        got = scan_into(fused_known, occupied, position, heading, lidar, 0.1, fused_rng)
        angles = lidar.beam_angles(heading, reference_rng)
        ranges, hits, valid, cells = simulate_scan(occupied, position, angles, lidar, 0.1, reference_rng)
        expected = integrate_scan(reference_known, *position, angles, ranges, hits, valid, cells)
        assert got == expected
        assert np.array_equal(fused_known, reference_known)
    assert fused_rng.random() == reference_rng.random()
    assert np.count_nonzero(fused_known == CellState.FREE) > 10_000


def test_noise_is_seeded_and_dropout_drops_beams(main_map):
    occupied = np.ascontiguousarray(main_map.grid.occupied)
    lidar = LidarConfig(noise_sigma_m=0.05, dropout=0.3)
    angles = lidar.beam_angles(0.0)
    start = (100.5, 300.5)
    a = simulate_scan(occupied, start, angles, lidar, 0.1, np.random.default_rng(7))
    b = simulate_scan(occupied, start, angles, lidar, 0.1, np.random.default_rng(7))
    c = simulate_scan(occupied, start, angles, lidar, 0.1, np.random.default_rng(8))
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], c[0])
    assert 0.2 < 1 - a[2].mean() < 0.4


def test_visible_unknown_counts_each_cell_once_and_stops_at_walls():
    grid = grid_from_rows([
        "??????",
        "??????",
        "..#???",
        "??????",
    ])
    stamp = np.zeros(grid.shape, dtype=np.int64)
    angles = np.linspace(-math.pi, math.pi, 720, endpoint=False)
    blocking = grid.occupied
    count = count_visible_unknown(blocking, grid.unknown, 2.5, 0.5, angles, 1.4, stamp, 1)
    assert count == 4  # (1,0), (1,1), (3,0), (3,1) lie within 1.4 cells
    assert count_visible_unknown(blocking, grid.unknown, 2.5, 0.5, angles, 1.4, stamp, 2) == count
    far = count_visible_unknown(blocking, grid.unknown, 2.5, 0.5, angles, 3.0, stamp, 3)
    assert far > count
    assert stamp[2, 3] != 3  # behind the wall on the robot's own row: never seen


def test_lidar_config_ranges_are_validated():
    with pytest.raises(ConfigError, match=r"simulator.lidar.range_m=0 is outside the allowed range \(0"):
        LidarConfig(range_m=0)
    with pytest.raises(ConfigError, match="beams"):
        LidarConfig(beams=0)
    with pytest.raises(ConfigError, match="dropout"):
        LidarConfig(dropout=1.0)
