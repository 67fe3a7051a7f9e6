"""2-D LiDAR ray casting, seeded noise, and the occupancy update from a scan.

Rays are traced through grid cells exactly (Amanatides–Woo voxel traversal) in continuous cell
coordinates (row, col), where cell (r, c) spans [r, r+1) × [c, c+1) and a world angle θ moves
by (−sin θ, cos θ) in (row, col). The kernels are compiled with numba: they run once per scan
and once per frontier per decision, the hottest loops of an episode. A simulated beam that reaches
an unknown cell of the ground truth ends there without a return (``beam_stops``): unknown cells are
outside the world.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from explorekit.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from explorekit.validation import check_range

# What a beam does at a ground-truth cell (``beam_stops``): a free cell lets it pass, an occupied one
# returns it, an unknown one (outside the world) ends it without a return.
BEAM_PASSES, BEAM_RETURNS, BEAM_ENDS = np.uint8(0), np.uint8(1), np.uint8(2)


@dataclass
class LidarConfig:
    """A 2-D LiDAR: range, field of view, beam count and its noise.

    ``random_phase`` turns the beam pattern by a random fraction of the beam spacing at every scan,
    as a spinning LiDAR unsynchronised with the robot's motion does; it is what makes two seeds
    see slightly different cells far away.
    """

    range_m: float = 10.0
    fov_deg: float = 360.0
    beams: int = 360
    noise_sigma_m: float = 0.01
    dropout: float = 0.0
    random_phase: bool = True

    def __post_init__(self) -> None:
        check_range("simulator.lidar.range_m", self.range_m, low=0.0, low_open=True)
        check_range("simulator.lidar.fov_deg", self.fov_deg, low=0.0, high=360.0, low_open=True)
        check_range("simulator.lidar.beams", self.beams, low=1, integer=True)
        check_range("simulator.lidar.noise_sigma_m", self.noise_sigma_m, low=0.0)
        check_range("simulator.lidar.dropout", self.dropout, low=0.0, high=1.0, high_open=True)

    def beam_angles(self, heading: float, rng: np.random.Generator | None = None) -> np.ndarray:
        """World angles of the beams of a scan taken at ``heading``, centred on it.

        With ``random_phase`` and an ``rng``, the pattern is turned by a random part of one beam spacing.
        """
        return heading + self.draw_phase(rng) + _beam_offsets(self.fov_deg, self.beams)[0]

    def draw_phase(self, rng: np.random.Generator | None) -> float:
        """The turn of the beam pattern for one scan: one draw from ``rng`` with ``random_phase``, else 0."""
        spacing = _beam_offsets(self.fov_deg, self.beams)[1]
        return float(rng.random()) * spacing if (self.random_phase and rng is not None) else 0.0


@functools.lru_cache(maxsize=16)
def _beam_offsets(fov_deg: float, beams: int) -> tuple[np.ndarray, float]:
    """Beam angles relative to the heading, and their spacing; read-only, shared by every scan."""
    fov = math.radians(fov_deg)
    if fov_deg >= 360.0:
        spacing = fov / beams
        offsets = np.arange(beams) * spacing - math.pi
    else:
        spacing = fov / max(1, beams - 1)
        offsets = np.linspace(-fov / 2, fov / 2, beams)
    offsets.flags.writeable = False
    return offsets, spacing


@numba.njit(cache=True, nogil=True, inline="always")
def _start_ray(r0, c0, angle):  # pragma: no cover - compiled
    """Traversal state of a ray from (r0, c0): cell, steps, next boundary distances and their spacing."""
    dr = -math.sin(angle)
    dc = math.cos(angle)
    r = int(math.floor(r0))
    c = int(math.floor(c0))
    inf = 1e30
    if dr > 0:
        t_max_r = (r + 1 - r0) / dr
    elif dr < 0:
        t_max_r = (r0 - r) / -dr
    else:
        t_max_r = inf
    if dc > 0:
        t_max_c = (c + 1 - c0) / dc
    elif dc < 0:
        t_max_c = (c0 - c) / -dc
    else:
        t_max_c = inf
    t_delta_r = 1.0 / abs(dr) if dr != 0 else inf
    t_delta_c = 1.0 / abs(dc) if dc != 0 else inf
    return r, c, 1 if dr > 0 else -1, 1 if dc > 0 else -1, t_max_r, t_max_c, t_delta_r, t_delta_c


@numba.njit(cache=True, nogil=True)
def _trace(blocking, r0, c0, angle, max_range):  # pragma: no cover - compiled
    """First blocking cell along one ray: (distance in cells, hit?, row, col of the hit)."""
    height, width = blocking.shape
    r, c, step_r, step_c, t_max_r, t_max_c, t_delta_r, t_delta_c = _start_ray(r0, c0, angle)
    if r < 0 or r >= height or c < 0 or c >= width:
        return 0.0, False, r, c
    t = 0.0
    while True:
        if blocking[r, c]:
            return t, True, r, c
        if t_max_r < t_max_c:
            t = t_max_r
            t_max_r += t_delta_r
            r += step_r
        else:
            t = t_max_c
            t_max_c += t_delta_c
            c += step_c
        if t > max_range or r < 0 or r >= height or c < 0 or c >= width:
            return max_range, False, r, c


@numba.njit(cache=True, nogil=True)
def cast_rays_cells(blocking, r0, c0, angles, max_range):  # pragma: no cover - compiled
    """``cast_rays`` plus the (row, col) of each ray's hit cell (meaningless where there is no hit)."""
    n = angles.shape[0]
    ranges = np.empty(n, dtype=np.float64)
    hits = np.zeros(n, dtype=np.bool_)
    cells = np.empty((n, 2), dtype=np.int64)
    for i in range(n):
        t, hit, r, c = _trace(blocking, r0, c0, angles[i], max_range)
        ranges[i] = t
        hits[i] = hit
        cells[i, 0] = r
        cells[i, 1] = c
    return ranges, hits, cells


@numba.njit(cache=True, nogil=True)
def cast_rays(blocking, r0, c0, angles, max_range):  # pragma: no cover - compiled
    """Distance in cells to the first blocking cell along each ray; ``max_range`` and False where none."""
    ranges, hits, _ = cast_rays_cells(blocking, r0, c0, angles, max_range)
    return ranges, hits


@numba.njit(cache=True, nogil=True, inline="always")
def _integrate_beam(known, r0, c0, angle, measured, hit, hit_r, hit_c, box):  # pragma: no cover - compiled
    """Apply one beam to ``known``; counts changed cells and grows their bounding box in
    ``box = [changed, top, bottom, left, right]``."""
    height, width = known.shape
    r, c, step_r, step_c, t_max_r, t_max_c, t_delta_r, t_delta_c = _start_ray(r0, c0, angle)
    entry = 0.0
    while 0 <= r < height and 0 <= c < width:
        exit_t = min(t_max_r, t_max_c)
        at_wall = hit and r == hit_r and c == hit_c
        if at_wall or (hit and exit_t > measured and measured < entry - 1.0):
            if known[r, c] != OCCUPIED:
                known[r, c] = OCCUPIED
                _grow(box, r, c)
            break
        if exit_t <= measured or known[r, c] == UNKNOWN:
            if known[r, c] != FREE:
                known[r, c] = FREE
                _grow(box, r, c)
        if exit_t > measured and not hit:
            break
        entry = exit_t
        if t_max_r < t_max_c:
            t_max_r += t_delta_r
            r += step_r
        else:
            t_max_c += t_delta_c
            c += step_c


@numba.njit(cache=True, nogil=True, inline="always")
def _grow(box, r, c):  # pragma: no cover - compiled
    box[0] += 1
    box[1] = min(box[1], r)
    box[2] = max(box[2], r + 1)
    box[3] = min(box[3], c)
    box[4] = max(box[4], c + 1)


@numba.njit(cache=True, nogil=True, inline="always")
def _box_result(box):  # pragma: no cover - compiled
    if box[0] == 0:
        return 0, 0, 0, 0, 0
    return box[0], box[1], box[2], box[3], box[4]


@numba.njit(cache=True, nogil=True)
def integrate_scan(known, r0, c0, angles, ranges, hits, valid, hit_cells):  # pragma: no cover - compiled
    """Update ``known`` in place from one scan; returns the number of cells whose state changed and
    the bounding box of those cells, ``(count, row_start, row_stop, col_start, col_stop)`` (all zero when
    none changed), so that what depends on the map need only look there.

    Cells a beam fully crosses before its measured range become free. A return marks the wall
    cell it came from (``hit_cells``) occupied; range noise that ends the beam more than a cell
    short of that wall moves the mark to where the beam ended. So noise below the cell size
    blurs the free space but leaves walls in place, as a scan-matching SLAM map does.
    """
    box = np.array([0, known.shape[0], 0, known.shape[1], 0], dtype=np.int64)
    for i in range(angles.shape[0]):
        if valid[i]:
            _integrate_beam(known, r0, c0, angles[i], ranges[i], hits[i], hit_cells[i, 0], hit_cells[i, 1], box)
    return _box_result(box)


@numba.njit(cache=True, nogil=True)
def _cast_and_integrate(known, stops, r0, c0, base, offsets, max_range, noise, valid):  # pragma: no cover - compiled
    # Each beam is traced once: the cells it crosses and their exit distances are kept, and the
    # update walks them again from that record. Integrating starts from the beam's origin and runs
    # the same traversal, so the record holds exactly the cells ``_integrate_beam`` would visit.
    # A beam that reaches a BEAM_ENDS cell stops before it, without a return: the cell is not
    # recorded, and every recorded cell was crossed completely before the range ran out.
    height, width = known.shape
    box = np.array([0, height, 0, width, 0], dtype=np.int64)
    # A ray crosses at most |Δrow| + |Δcol| + 2 ≤ √2·range + 2 cells before its entry passes the range.
    capacity = int(2.0 * max_range) + 8
    rows = np.empty(capacity, dtype=np.int64)
    cols = np.empty(capacity, dtype=np.int64)
    exits = np.empty(capacity, dtype=np.float64)
    for i in range(offsets.shape[0]):
        if valid.shape[0] and not valid[i]:
            continue
        r, c, step_r, step_c, t_max_r, t_max_c, t_delta_r, t_delta_c = _start_ray(r0, c0, base + offsets[i])
        n = 0
        hit = False
        t = 0.0
        while 0 <= r < height and 0 <= c < width:
            stop = stops[r, c]
            if stop == BEAM_ENDS:
                break
            rows[n], cols[n], exits[n] = r, c, min(t_max_r, t_max_c)
            n += 1
            if stop == BEAM_RETURNS:
                hit = True
                break
            if t_max_r < t_max_c:
                t = t_max_r
                t_max_r += t_delta_r
                r += step_r
            else:
                t = t_max_c
                t_max_c += t_delta_c
                c += step_c
            if t > max_range:
                break
        measured = t if hit else max_range
        if hit and noise.shape[0]:
            measured = min(max(t + noise[i], 0.0), max_range)
        entry = 0.0
        for k in range(n):
            r, c, exit_t = rows[k], cols[k], exits[k]
            if (hit and k == n - 1) or (hit and exit_t > measured and measured < entry - 1.0):
                if known[r, c] != OCCUPIED:
                    known[r, c] = OCCUPIED
                    _grow(box, r, c)
                break
            if exit_t <= measured or known[r, c] == UNKNOWN:
                if known[r, c] != FREE:
                    known[r, c] = FREE
                    _grow(box, r, c)
            if exit_t > measured and not hit:
                break
            entry = exit_t
    return _box_result(box)


@numba.njit(cache=True, nogil=True)
def count_visible_unknown(blocking, unknown, r0, c0, angles, max_range, stamp, stamp_id):  # pragma: no cover
    """How many distinct ``unknown`` cells a scan from (r0, c0) would see, walls in ``blocking`` stopping it.

    ``stamp`` is scratch of the grid's shape; cells equal to ``stamp_id`` were counted already.
    A blocking cell that is unknown counts too: the scan would reveal it as a wall.
    """
    height, width = blocking.shape
    count = 0
    for i in range(angles.shape[0]):
        r, c, step_r, step_c, t_max_r, t_max_c, t_delta_r, t_delta_c = _start_ray(r0, c0, angles[i])
        t = 0.0
        while 0 <= r < height and 0 <= c < width and t <= max_range:
            if unknown[r, c] and stamp[r, c] != stamp_id:
                stamp[r, c] = stamp_id
                count += 1
            if blocking[r, c]:
                break
            if t_max_r < t_max_c:
                t = t_max_r
                t_max_r += t_delta_r
                r += step_r
            else:
                t = t_max_c
                t_max_c += t_delta_c
                c += step_c
    return count


def simulate_scan(
    occupied: np.ndarray,
    position_rc: tuple[float, float],
    angles: np.ndarray,
    lidar: LidarConfig,
    resolution_m: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One noisy scan on the ground truth: measured ranges (cells), return flags, valid (not dropped) flags
    and the wall cell of each return."""
    max_range = lidar.range_m / resolution_m
    ranges, hits, cells = cast_rays_cells(occupied, position_rc[0], position_rc[1], angles, max_range)
    if lidar.noise_sigma_m > 0:
        noise = rng.normal(0.0, lidar.noise_sigma_m / resolution_m, size=ranges.shape)
        ranges = np.where(hits, np.clip(ranges + noise, 0.0, max_range), ranges)
    valid = rng.random(ranges.shape) >= lidar.dropout if lidar.dropout > 0 else np.ones(ranges.shape, dtype=bool)
    return ranges, hits, valid, cells


_NO_NOISE = np.empty(0)
_NO_DROPOUT = np.empty(0, dtype=np.bool_)


def beam_stops(world: OccupancyGrid) -> np.ndarray:
    """What a LiDAR beam does at each cell of a ground-truth world, for ``scan_into``: ``BEAM_PASSES``
    through free cells, ``BEAM_RETURNS`` from occupied ones and ``BEAM_ENDS`` at unknown ones.

    Unknown cells of a world are outside it: nothing was ever observed there, so a beam that reaches
    one gives no return and observes nothing beyond, and the cell stays unknown.
    """
    stops = np.full(world.shape, BEAM_PASSES, dtype=np.uint8)
    stops[world.occupied] = BEAM_RETURNS
    stops[world.unknown] = BEAM_ENDS
    return stops


def _as_stops(stops: np.ndarray) -> np.ndarray:
    """``stops`` as ``beam_stops`` codes: a bool occupied mask is read as a world without unknown cells."""
    if stops.ndim != 2:
        raise ValueError(f"scan_into needs a 2-D ground-truth array, got shape {stops.shape}")
    if stops.dtype == np.bool_:
        return stops.view(np.uint8)
    if stops.dtype != np.uint8:
        raise ValueError(f"scan_into needs beam_stops codes (uint8) or an occupied mask (bool), got {stops.dtype}")
    return stops


def scan_into(
    known: np.ndarray,
    stops: np.ndarray,
    position_rc: tuple[float, float],
    heading: float,
    lidar: LidarConfig,
    resolution_m: float,
    rng: np.random.Generator,
) -> tuple[int, int, int, int, int]:
    """One noisy scan of the ground truth from ``position_rc`` at ``heading``, integrated into ``known``
    in place; returns what ``integrate_scan`` returns.

    ``stops`` is the world as ``beam_stops`` gives it, or a bool occupied mask for a world without
    unknown cells. It draws from ``rng`` in the order of ``beam_angles`` then ``simulate_scan`` (beams
    that end at an unknown cell draw their noise too, so the stream does not depend on the world), and
    on a world without unknown cells it gives the very map that
    ``integrate_scan(known, *position_rc, angles, *simulate_scan(...))`` gives, in one compiled pass
    per beam instead of four passes and seven arrays per scan: the simulator scans every few
    decimetres, so this is the loop's hottest call.
    """
    base = heading + lidar.draw_phase(rng)
    offsets = _beam_offsets(lidar.fov_deg, lidar.beams)[0]
    noise = rng.normal(0.0, lidar.noise_sigma_m / resolution_m, size=offsets.shape) if lidar.noise_sigma_m > 0 else _NO_NOISE
    valid = rng.random(offsets.shape) >= lidar.dropout if lidar.dropout > 0 else _NO_DROPOUT
    max_range = lidar.range_m / resolution_m
    return _cast_and_integrate(known, _as_stops(stops), position_rc[0], position_rc[1], base, offsets, max_range, noise,
                               valid)
