"""How far a sweep has got, across its worker processes: one state file per job under ``<sweep>/.progress/``.

Jobs of a joblib, submitit or SLURM sweep run in separate processes, so the count lives on disk. Each
job records ``running`` when it starts and ``done``, ``failed`` or ``skipped`` when it ends, and prints
the sweep's counts both times; the ``SweepSummary`` Hydra callback prints them once the sweep ends, and
keeps them for the CLI's exit status. While a job runs it touches its heartbeat file
(``.progress/.<job>.alive``) every ``HEARTBEAT_S`` seconds, so that a sweep without SLURM accounting can
tell a job that still runs from one that vanished.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

STATES = ("done", "running", "failed", "skipped")
FOLDER = ".progress"
HEARTBEAT_S = 10.0
HEARTBEAT_STALE_S = 6 * HEARTBEAT_S
_finished_sweeps: list[dict[str, int]] = []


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


def _beat_file(sweep_dir: Path, job_num: int) -> Path:
    return sweep_dir / FOLDER / f".{job_num}.alive"


@contextmanager
def heartbeat(sweep_dir: Path, job_num: int, every_s: float = HEARTBEAT_S) -> Iterator[None]:
    """Touch job ``job_num``'s heartbeat file now and every ``every_s`` seconds (from a daemon thread,
    so a long computation does not delay it) until the block ends."""
    path = _beat_file(sweep_dir, job_num)
    path.parent.mkdir(parents=True, exist_ok=True)
    stop = threading.Event()

    def beat() -> None:
        while not stop.wait(every_s):
            path.touch()

    path.touch()
    thread = threading.Thread(target=beat, name=f"heartbeat-{job_num}", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def last_beat(sweep_dir: Path, job_num: int) -> float | None:
    """When job ``job_num`` last touched its heartbeat file (seconds since the epoch), or None if it never did."""
    try:
        return os.stat(_beat_file(sweep_dir, job_num)).st_mtime
    except FileNotFoundError:
        return None


def last_sweep_counts() -> dict[str, int] | None:
    """The final counts of the last sweep this process ran (what ``SweepSummary`` printed), or None."""
    return _finished_sweeps[-1] if _finished_sweeps else None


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
        _finished_sweeps.append(counts(sweep_dir))
        print(progress_line(sweep_dir), flush=True)
