"""2-D LiDAR ray casting, seeded noise, and the occupancy update from a scan.

Rays are traced through grid cells exactly (Amanatides–Woo voxel traversal) in continuous cell
coordinates (row, col), where cell (r, c) spans [r, r+1) × [c, c+1) and a world angle θ moves
by (−sin θ, cos θ) in (row, col). The kernels are compiled with numba: they run once per scan
and once per frontier per decision, the hottest loops of an episode. A simulated beam that reaches
an unknown cell of the ground truth ends there without a return (``beam_stops``): unknown cells are
outside the world. A scan can be written into the map from a pose off the true one (``scan_into``'s
``slam_sigma``), the registration error of a SLAM map.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from explorekit.engine.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from explorekit.validation import check_range

# How far past a boundary met in the world (cells) the misregistered write looks for it: far below a cell,
# far above the rounding of a traversal.
_SLACK = 1e-6
# Evidence of a misregistered map, counted per cell as gmapping counts it: a cell is occupied when more of the
# beams that reached it ended there than passed through (hits − passes > 0). gmapping's own threshold, a
# quarter of the beams, thickened walls enough to close 0.8 m passages behind the robot at σ_xy = 5 cm.
_HIT, _PASS = 1, -1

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


@numba.njit(cache=True, nogil=True, inline="always")
def _trace_stops(stops, r0, c0, angle, max_range):  # pragma: no cover - compiled
    """Where one beam stops in the world: (distance in cells, code), the code ``BEAM_RETURNS`` at a wall,
    ``BEAM_ENDS`` at an unknown cell and ``BEAM_PASSES`` where the range ran out or the beam left the grid."""
    height, width = stops.shape
    r, c, step_r, step_c, t_max_r, t_max_c, t_delta_r, t_delta_c = _start_ray(r0, c0, angle)
    t = 0.0
    while 0 <= r < height and 0 <= c < width:
        stop = stops[r, c]
        if stop != BEAM_PASSES:
            return t, stop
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
    return max_range, BEAM_PASSES


@numba.njit(cache=True, nogil=True, inline="always")
def _count(known, evidence, r, c, change, box):  # pragma: no cover - compiled
    """Add ``change`` to a cell's evidence and set its state from it (occupied above 0, else free)."""
    evidence[r, c] += change
    state = OCCUPIED if evidence[r, c] > 0 else FREE
    if known[r, c] != state:
        known[r, c] = state
        _grow(box, r, c)


@numba.njit(cache=True, nogil=True, inline="always")
def _write_beam(known, evidence, r0, c0, angle, measured, code, wall_t, box):  # pragma: no cover - compiled
    """Count one traced beam into ``evidence`` along the ray from (r0, c0) at ``angle``: a return is a hit of
    the cell at ``wall_t`` (where the beam met the wall in the world), every cell before it a pass; a beam
    that ended at an unknown cell passes only the cells it crossed completely. The cells it visits are
    written as ``_cast_and_integrate`` would write them, but by their counts."""
    height, width = known.shape
    r, c, step_r, step_c, t_max_r, t_max_c, t_delta_r, t_delta_c = _start_ray(r0, c0, angle)
    entry = 0.0
    while 0 <= r < height and 0 <= c < width:
        exit_t = min(t_max_r, t_max_c)
        if code == BEAM_ENDS and exit_t > measured:
            break
        if code == BEAM_RETURNS and ((entry <= wall_t < exit_t) or (exit_t > measured and measured < entry - 1.0)):
            _count(known, evidence, r, c, _HIT, box)
            break
        if exit_t <= measured or known[r, c] == UNKNOWN:
            _count(known, evidence, r, c, _PASS, box)
        if exit_t > measured and code == BEAM_PASSES:
            break
        entry = exit_t
        if t_max_r < t_max_c:
            t_max_r += t_delta_r
            r += step_r
        else:
            t_max_c += t_delta_c
            c += step_c


@numba.njit(cache=True, nogil=True)
def _cast_and_count_misregistered(known, evidence, stops, r0, c0, base, offsets, max_range, noise, valid,
                                  error_r, error_c, error_theta):  # pragma: no cover - compiled
    # Each beam is traced in the world from the true pose, then counted along the ray from the pose
    # off by the registration error. The wall distance and the end of an ended beam are moved on by
    # _SLACK cells, so that with an error of zero (up to rounding) the same cells are visited as by
    # _cast_and_integrate, whose traversal of the same ray meets those boundaries exactly.
    box = np.array([0, known.shape[0], 0, known.shape[1], 0], dtype=np.int64)
    for i in range(offsets.shape[0]):
        if valid.shape[0] and not valid[i]:
            continue
        t, code = _trace_stops(stops, r0, c0, base + offsets[i], max_range)
        measured = t
        if code == BEAM_RETURNS and noise.shape[0]:
            measured = min(max(t + noise[i], 0.0), max_range)
        elif code == BEAM_ENDS:
            measured = t + _SLACK
        _write_beam(known, evidence, r0 + error_r, c0 + error_c, base + offsets[i] + error_theta, measured, code,
                    t + _SLACK, box)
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
    slam_sigma: tuple[float, float] = (0.0, 0.0),
    evidence: np.ndarray | None = None,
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

    ``slam_sigma`` = (σ_xy in metres, σ_θ in radians) is the registration error of a SLAM map: the
    beams are traced in the world from the true pose and written into ``known`` from that pose moved
    by N(0, σ_xy) along each axis and turned by N(0, σ_θ) (``misregistration``, drawn after the beam
    noise). Scans written from different poses disagree, so each cell's state is then decided by its
    count of hits and passes over all scans, kept in ``evidence`` (``new_evidence``), as a SLAM map
    decides it: a last-write-wins map would let one stray beam cut a hole through a wall, which the
    planner then sends the robot through. (0, 0) draws nothing more, needs no ``evidence`` and writes
    from the true pose.
    """
    base = heading + lidar.draw_phase(rng)
    offsets = _beam_offsets(lidar.fov_deg, lidar.beams)[0]
    noise = rng.normal(0.0, lidar.noise_sigma_m / resolution_m, size=offsets.shape) if lidar.noise_sigma_m > 0 else _NO_NOISE
    valid = rng.random(offsets.shape) >= lidar.dropout if lidar.dropout > 0 else _NO_DROPOUT
    max_range = lidar.range_m / resolution_m
    codes = _as_stops(stops)
    if slam_sigma[0] == 0.0 and slam_sigma[1] == 0.0:
        return _cast_and_integrate(known, codes, position_rc[0], position_rc[1], base, offsets, max_range, noise, valid)
    if evidence is None or evidence.shape != known.shape or evidence.dtype != np.int32:
        got = "none" if evidence is None else f"{evidence.dtype} {evidence.shape}"
        raise ValueError(f"scan_into with slam_sigma={slam_sigma!r} needs int32 evidence of the map's shape {known.shape} "
                         f"(new_evidence), got {got}")
    error_r, error_c, error_theta = misregistration(rng, slam_sigma, resolution_m)
    return _cast_and_count_misregistered(known, evidence, codes, position_rc[0], position_rc[1], base, offsets, max_range,
                                         noise, valid, error_r, error_c, error_theta)


def new_evidence(shape: tuple[int, int]) -> np.ndarray:
    """The hit/pass evidence of a map that no scan has reached yet, for ``scan_into`` with a SLAM error."""
    return np.zeros(shape, dtype=np.int32)


def misregistration(rng: np.random.Generator, slam_sigma: tuple[float, float], resolution_m: float) -> tuple[float, float, float]:
    """One scan's registration error (rows, cols, radians): N(0, σ_xy) metres along each axis, in cells, and
    N(0, σ_θ) radians, for ``slam_sigma`` = (σ_xy, σ_θ); three draws from ``rng`` in that order.

    A row step is a step in −y, which a zero-mean isotropic error does not notice.
    """
    sigma_xy, sigma_theta = slam_sigma
    if sigma_xy < 0 or sigma_theta < 0:
        raise ValueError(f"slam_sigma={slam_sigma!r} must be two standard deviations >= 0")
    error_r, error_c, error_theta = rng.normal(0.0, 1.0, size=3) * (sigma_xy / resolution_m, sigma_xy / resolution_m, sigma_theta)
    return float(error_r), float(error_c), float(error_theta)
