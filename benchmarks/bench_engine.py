"""Engine speed: each component against its straightforward reference, and whole episodes.

The component timings use a mid-exploration map of kth_50052750 (the known grid after an NF run
reached 50 % coverage), so they measure what a decision really costs. References, in the same run
on the same input: a per-beam numpy ray march (``baselines.numpy_ray_march``), the binary-heap
Dijkstra (``baselines.heap_dijkstra``) and the full-grid frontier detection and inflation that
``map_index.MapIndex`` replaces. The distance field also runs on the largest map, fully known (its
worst case). Whole episodes: NF (3 seeds), and NF+S(−2) with Grad-CAM saliency
and the cnn criterion, once as configured (``classifier.recompute_fraction``'s default) and once read
at every decision, after the classifier's frozen copy is built (the largest map's profile is in
``bench_scaling``).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.baselines import heap_dijkstra, numpy_ray_march
from benchmarks.machine import on_one_opencv_thread
from explorekit.config import compose
from explorekit.engine.frontiers import detect_frontiers
from explorekit.engine.grid import OccupancyGrid
from explorekit.engine.map_index import MapIndex
from explorekit.engine.maps import traversable_mask
from explorekit.engine.planning import distance_field
from explorekit.engine.sensing import LidarConfig, cast_rays, integrate_scan, simulate_scan
from explorekit.runner import run_episode

MAP = "kth_50052750"


def median_ms(action, repeats: int) -> float:
    action()
    samples = []
    for _ in range(repeats):
        t = time.perf_counter()
        action()
        samples.append((time.perf_counter() - t) * 1000)
    return statistics.median(samples)


def half_explored(folder: Path) -> tuple[OccupancyGrid, OccupancyGrid, tuple[int, int]]:
    """The known grid and robot cell of an NF run stopped when coverage first exceeds 50 %."""
    from explorekit.hookspecs import hookimpl

    captured: dict[str, Any] = {}

    class Snapshot:
        @hookimpl
        def explorekit_decision(self, record):
            if "known" not in captured and record.coverage >= 0.5:
                captured["decision"] = record.decision

    cfg = compose([f"map={MAP}", "tracking=none", "runner.progress=false"])
    import explorekit_grid2d.simulator as simulator

    original = simulator.Grid2DSimulator.step

    def step(self, goal):
        out = original(self, goal)
        if "decision" in captured and "known" not in captured:
            captured["known"] = self._known.with_data(self._known.data.copy())
            captured["truth"] = self.ground_truth.grid
            captured["cell"] = self._known.world_to_cell(self._pose.x, self._pose.y)
        return out

    simulator.Grid2DSimulator.step = step
    try:
        run_episode(cfg, folder, observers=(Snapshot(),))
    finally:
        simulator.Grid2DSimulator.step = original
    return captured["known"], captured["truth"], captured["cell"]


def run() -> dict[str, Any]:
    return on_one_opencv_thread(measure)


def measure() -> dict[str, Any]:
    """Everything here runs on one thread: numba kernels are serial and OpenCV is held to one thread."""
    with tempfile.TemporaryDirectory() as tmp:
        known, truth, cell = half_explored(Path(tmp) / "snapshot")
        lidar = LidarConfig()
        rng = np.random.default_rng(0)
        occupied = np.ascontiguousarray(truth.occupied)
        position = (cell[0] + 0.5, cell[1] + 0.5)
        angles = lidar.beam_angles(0.0)
        scratch = known.data.copy()

        def scan() -> None:
            ranges, hits, valid, cells = simulate_scan(occupied, position, angles, lidar, 0.1, rng)
            integrate_scan(scratch, position[0], position[1], angles, ranges, hits, valid, cells)

        passable = traversable_mask(known, 0.2)
        index = MapIndex(known, 0.2)
        row, col = position
        everything = (slice(0, known.shape[0]), slice(0, known.shape[1]))

        def incremental_decision() -> None:
            index.mark((slice(max(0, cell[0] - 101), cell[0] + 102), slice(max(0, cell[1] - 101), cell[1] + 102)))
            index.refresh()
            index.frontiers(5)

        results: dict[str, Any] = {
            "raycast_360_ms": median_ms(lambda: cast_rays(occupied, row, col, angles, 100.0), 500),
            "raycast_360_numpy_reference_ms": median_ms(lambda: numpy_ray_march(occupied, row, col, angles, 100.0), 50),
            "scan_and_update_ms": median_ms(scan, 500),
            "frontier_detection_ms": median_ms(lambda: detect_frontiers(known, 5), 50),
            "inflation_ms": median_ms(lambda: traversable_mask(known, 0.2), 50),
            "incremental_masks_and_chains_one_scan_window_ms": median_ms(incremental_decision, 50),
            "full_recomputation_ms": median_ms(lambda: (index.mark(everything), index.refresh(), index.frontiers(5)), 20),
            "distance_field_ms": median_ms(lambda: distance_field(passable, cell, 0.1), 30),
            "distance_field_heap_reference_ms": median_ms(lambda: heap_dijkstra(passable, *cell), 10),
            "snapshot_known_cells": int(np.count_nonzero(known.data != -1)),
        }
        results.update(largest_known_map())
        results["raycast_speedup_vs_numpy"] = results["raycast_360_numpy_reference_ms"] / results["raycast_360_ms"]
        results["distance_field_speedup_vs_heap"] = results["distance_field_heap_reference_ms"] / results["distance_field_ms"]
        episodes = []
        for seed in (0, 1, 2):
            cfg = compose([f"map={MAP}", "tracking=none", "runner.progress=false", f"seed={seed}"])
            result = run_episode(cfg, Path(tmp) / f"nf{seed}")
            episodes.append(_episode_row(result))
        results["nf_episodes"] = episodes
        results["nf_real_time_factor_median"] = statistics.median(e["speedup"] for e in episodes)
        warm_classifier()
        learned = [f"map={MAP}", "tracking=none", "runner.progress=false", "+variant=nf_sm2", "saliency=gradcam",
                   "termination=[frontiers_exhausted,time_budget,cnn]"]
        results["nf_s_minus2_gradcam"] = _episode_row(run_episode(compose(learned), Path(tmp) / "nf_s_minus2"))
        every = compose([*learned, "classifier.recompute_fraction=0"])
        results["nf_s_minus2_gradcam_every_decision"] = _episode_row(run_episode(every, Path(tmp) / "nf_s_minus2_every"))
    return results


def largest_known_map() -> dict[str, Any]:
    """The distance field's worst case: the largest bundled map, every cell known, from its default start."""
    from explorekit.engine.maps import default_start, load_map_server
    from explorekit_maps.sources import bundled_maps

    name = "kth_50015847"
    gt = load_map_server(bundled_maps()[name], name)
    passable = traversable_mask(gt.grid, 0.2)
    start = default_start(gt, 0.2)
    cell = gt.grid.world_to_cell(start.x, start.y)
    return {
        "largest_map": name,
        "largest_reachable_cells": int(np.isfinite(distance_field(passable, cell, 0.1)).sum()),
        "distance_field_largest_known_ms": median_ms(lambda: distance_field(passable, cell, 0.1), 10),
        "distance_field_largest_heap_ms": median_ms(lambda: heap_dijkstra(passable, *cell), 3),
    }


def warm_classifier() -> None:
    """Build the shipped classifier and its frozen copy (3–4 s, once per process), as a sweep worker has
    by its second episode, so that the NF+S(−2) episodes time the decisions alone."""
    from explorekit.nn.cam import fast_gradcam
    from explorekit.nn.model import get_classifier

    classifier = get_classifier(None)
    blank = np.full((classifier.input_size, classifier.input_size), 205, dtype=np.uint8)
    fast_gradcam(classifier, classifier.preprocess(blank))


def _episode_row(result: Any) -> dict[str, Any]:
    learned = result.timings_s.get("saliency", 0.0) + result.timings_s.get("termination", 0.0)
    return {"seed": result.seed, "recompute_fraction": result.config["classifier"]["recompute_fraction"],
            "sim_time_s": result.sim_time_s, "wall_time_s": result.wall_time_s,
            "speedup": result.sim_time_s / result.wall_time_s, "decisions": result.decisions,
            "status": result.status, "timings_s": result.timings_s, "peak_rss_mb": result.peak_rss_mb,
            "learned_share": learned / result.wall_time_s}
