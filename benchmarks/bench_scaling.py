"""How each component's cost per decision grows with the building: one NF+S(−2) Grad-CAM episode per bundled map.

For every bundled map (256×786 up to 883×2653 cells) it runs seed 0 of NF+S(−2) with Grad-CAM
saliency at every decision, to the end of the episode, and divides each component's wall time by the
number of decisions. A least-squares line through log(ms per decision) against log(reachable cells)
gives each component's exponent: 1 is linear in the building's size. A second fit uses the cells
covered when the episode stopped. The plot is ``benchmarks/scaling.png``.
"""

from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.machine import on_one_opencv_thread
from explorekit.config import compose
from explorekit.runner import run_episode
from explorekit_maps.sources import bundled_maps

COMPONENTS = ("inflate", "frontiers", "distance", "snap", "saliency", "termination", "strategy", "simulate")
PLOT = Path(__file__).parent / "scaling.png"


def fit_exponent(cells: list[float], ms: list[float]) -> float | None:
    """Slope of log(ms) against log(cells); None with fewer than 3 usable points."""
    points = [(math.log(c), math.log(m)) for c, m in zip(cells, ms) if c > 0 and m > 0]
    if len(points) < 3:
        return None
    x, y = np.array(points).T
    return float(np.polyfit(x, y, 1)[0])


def run() -> dict[str, Any]:
    return on_one_opencv_thread(measure)


def measure() -> dict[str, Any]:
    maps = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in sorted(bundled_maps()):
            cfg = compose([f"map={name}", "tracking=none", "runner.progress=false", "+variant=nf_sm2", "saliency=gradcam",
                           "runner.overlay_every=0"])
            result = run_episode(cfg, Path(tmp) / name)
            records = [json.loads(line) for line in (Path(tmp) / name / "decisions.jsonl").read_text().splitlines()]
            maps.append({
                "map": name, "status": result.status, "decisions": result.decisions,
                "shape": list(_shape(name)), "reachable_cells": round(result.reachable_m2 / 0.01),
                "covered_cells": round(result.final_coverage * result.reachable_m2 / 0.01),
                "sim_time_s": result.sim_time_s, "wall_time_s": result.wall_time_s,
                "real_time_factor": result.sim_time_s / result.wall_time_s,
                "ms_per_decision": {k: 1000 * result.timings_s.get(k, 0.0) / max(1, result.decisions) for k in COMPONENTS},
                "peak_rss_mb": result.peak_rss_mb,
                "frontiers_per_decision": float(np.mean([r["frontiers"] for r in records])) if records else 0.0,
            })
    cells = [m["reachable_cells"] for m in maps]
    covered = [m["covered_cells"] for m in maps]
    exponents = {k: fit_exponent(cells, [m["ms_per_decision"][k] for m in maps]) for k in COMPONENTS}
    exponents_covered = {k: fit_exponent(covered, [m["ms_per_decision"][k] for m in maps]) for k in COMPONENTS}
    _plot(maps)
    return {"episodes": maps, "exponents": exponents, "exponents_vs_covered_cells": exponents_covered,
            "plot": PLOT.name}


def _shape(name: str) -> tuple[int, int]:
    import cv2

    image = cv2.imread(str(bundled_maps()[name].with_suffix(".png")), cv2.IMREAD_GRAYSCALE)
    return image.shape


def _plot(maps: list[dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    order = sorted(maps, key=lambda m: m["reachable_cells"])
    cells = [m["reachable_cells"] for m in order]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k in COMPONENTS:
        values = [m["ms_per_decision"][k] for m in order]
        if max(values) > 0.01:
            ax.loglog(cells, values, "o-", label=k)
    ax.set_xlabel("reachable cells (0.1 m)")
    ax.set_ylabel("wall ms per decision")
    ax.set_title("Cost per decision against building size (NF+S(−2), Grad-CAM, seed 0)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(PLOT, dpi=120)
    plt.close(fig)
