"""The Gymnasium environment against ``explorekit run``: wall time per decision of the same NF episode.

Both sides run the whole episode of kth_50052750 with NF, seeds 0–2, from the built config to the
result files: ``run_episode`` on one side; on the other ``reset``, one ``step`` per decision with the
core's choice (``core_action``) and ``save``. The environment also builds each decision's observation:
with the map image (the default, the classifier's 128 px input) and with the frontier features alone
(``include_map=False``). The sides alternate per seed so that machine load falls on both alike; the
figure is the median over seeds of the environment's time per decision over the run's. The load
average at the start is kept: on a busy machine both sides slow down, the ratio less so.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.machine import on_one_opencv_thread
from explorekit.config import compose
from explorekit.gym import FrontierExplorationEnv
from explorekit.runner import run_episode

MAP = "kth_50052750"
SEEDS = (0, 1, 2)
OVERRIDES = [f"map={MAP}", "tracking=none", "runner.progress=false", "runner.overlay_every=0"]


def run_ms_per_decision(seed: int, folder: Path) -> tuple[float, int]:
    start = time.perf_counter()
    result = run_episode(compose([*OVERRIDES, f"seed={seed}"]), folder)
    return (time.perf_counter() - start) * 1000 / result.decisions, result.decisions


def env_ms_per_decision(env: FrontierExplorationEnv, seed: int, folder: Path) -> tuple[float, int]:
    start = time.perf_counter()
    env.reset(seed=seed)
    steps, done = 0, False
    while not done:
        *_, terminated, truncated, _ = env.step(env.core_action())
        steps, done = steps + 1, terminated or truncated
    env.save(folder)
    return (time.perf_counter() - start) * 1000 / steps, steps


def measure() -> dict[str, Any]:
    load = round(os.getloadavg()[0], 2)
    envs = {"with_map": FrontierExplorationEnv(OVERRIDES), "features_only": FrontierExplorationEnv(OVERRIDES, include_map=False)}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        run_ms_per_decision(0, Path(tmp) / "warm")
        for seed in SEEDS:
            run_ms, decisions = run_ms_per_decision(seed, Path(tmp) / f"run{seed}")
            row = {"seed": seed, "decisions": decisions, "run_ms_per_decision": round(run_ms, 2)}
            for name, env in envs.items():
                env_ms, steps = env_ms_per_decision(env, seed, Path(tmp) / f"{name}{seed}")
                assert steps == decisions, f"the environment took {steps} decisions, the run {decisions}"
                row[f"env_{name}_ms_per_decision"] = round(env_ms, 2)
            rows.append(row)
    ratio = {name: statistics.median(r[f"env_{name}_ms_per_decision"] / r["run_ms_per_decision"] for r in rows) for name in envs}
    return {"map": MAP, "load_average_1min_at_start": load, "episodes": rows, "env_over_run_with_map": round(ratio["with_map"], 3),
            "env_over_run_features_only": round(ratio["features_only"], 3)}


def run() -> dict[str, Any]:
    return on_one_opencv_thread(measure)
