"""How far a sweep has got, across its worker processes: one state file per job under ``<sweep>/.progress/``.

Jobs of a joblib, submitit or SLURM sweep run in separate processes, so the count lives on disk. Each
job records ``running`` when it starts and ``done``, ``failed`` or ``skipped`` when it ends, and prints
the sweep's counts both times; the ``SweepSummary`` Hydra callback prints them once the sweep ends.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

STATES = ("done", "running", "failed", "skipped")
FOLDER = ".progress"


def record(sweep_dir: Path, job_num: int, state: str) -> None:
    """Set job ``job_num``'s state (one of ``STATES``), atomically."""
    if state not in STATES:
        raise ValueError(f"job state {state!r} is not one of {', '.join(STATES)}")
    folder = sweep_dir / FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f".{job_num}.tmp"
    tmp.write_text(state)
    tmp.replace(folder / str(job_num))


def counts(sweep_dir: Path) -> dict[str, int]:
    """How many jobs of the sweep are in each state."""
    out = dict.fromkeys(STATES, 0)
    folder = sweep_dir / FOLDER
    for path in folder.iterdir() if folder.is_dir() else ():
        if not path.name.startswith("."):
            state = path.read_text().strip()
            out[state] = out.get(state, 0) + 1
    return out


def progress_line(sweep_dir: Path) -> str:
    """``sweep DIR: 12 done, 2 running, 1 failed, 3 skipped``."""
    c = counts(sweep_dir)
    return f"sweep {sweep_dir}: " + ", ".join(f"{c[state]} {state}" for state in STATES)


class SweepSummary(Callback):
    """Hydra callback: prints the sweep's final job counts when a multirun ends."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        if not sweep_dir.is_absolute():
            sweep_dir = Path(config.hydra.runtime.cwd) / sweep_dir
        print(progress_line(sweep_dir), flush=True)
