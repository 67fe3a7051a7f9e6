"""What SLURM says about a sweep's jobs: their state from ``sacct`` or, without accounting, from ``squeue``.

Without accounting ``sacct`` answers nothing, but ``squeue --states=all`` still lists a job for
``MinJobAge`` seconds (300 by default) after it ended, with its final state (``CANCELLED``, ``TIMEOUT``,
``OUT_OF_MEMORY``...). A job that neither lists is ``GONE``: the sweep then goes by the job's own files.
"""

from __future__ import annotations

import re
import subprocess

GONE = "GONE"
ACTIVE = frozenset({"PENDING", "CONFIGURING", "RUNNING", "COMPLETING", "SUSPENDED", "REQUEUED", "REQUEUE_FED",
                    "REQUEUE_HOLD", "RESIZING", "SIGNALING", "STAGE_OUT", "STOPPED", "RESV_DEL_HOLD"})
TIMEOUT_S = 30


class SchedulerUnreachable(RuntimeError):
    """Neither ``sacct`` nor ``squeue`` answered: the sweep cannot learn its jobs' states just now."""


def base_state(state: str) -> str:
    """``CANCELLED by 0`` → ``CANCELLED``: the state without the detail that ``sacct`` appends."""
    return state.split(" ", 1)[0].rstrip("+")


def is_active(state: str) -> bool:
    """Whether a job in ``state`` may still run (pending, running, requeued, finishing)."""
    return base_state(state) in ACTIVE


def job_states(job_ids: list[str]) -> dict[str, str]:
    """Each job's state (``RUNNING``, ``CANCELLED by 0``, ``TIMEOUT``...; ``GONE`` when the scheduler no
    longer lists it). ``sacct`` is asked first; jobs it does not know are asked of ``squeue``.

    Raises ``SchedulerUnreachable`` when ``squeue`` cannot reach the controller either.
    """
    states = _sacct(job_ids)
    missing = [job for job in job_ids if job not in states]
    if missing:
        states.update(_squeue(missing))
    return {job: states.get(job, GONE) for job in job_ids}


def _run(command: list[str]) -> subprocess.CompletedProcess[str] | None:
    try:
        return subprocess.run(command, capture_output=True, text=True, timeout=TIMEOUT_S, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None


def _sacct(job_ids: list[str]) -> dict[str, str]:
    """The states accounting holds (empty without accounting: ``sacct`` then fails)."""
    proc = _run(["sacct", "--allocations", "--noheader", "--parsable2", "--format=JobID,State", "--jobs", ",".join(job_ids)])
    if proc is None or proc.returncode != 0:
        return {}
    return _parse(proc.stdout)


def _squeue(job_ids: list[str]) -> dict[str, str]:
    arrays = sorted({job.split("_", 1)[0] for job in job_ids})
    proc = _run(["squeue", "--noheader", "--array", "--states=all", "--format=%i|%T", "--jobs", ",".join(arrays)])
    if proc is not None and proc.returncode != 0 and "Invalid job id" in proc.stderr:
        return {}  # every one of them has left the queue
    if proc is None or proc.returncode != 0:
        detail = proc.stderr.strip() if proc is not None else "squeue did not run"
        raise SchedulerUnreachable(f"cannot ask SLURM for the state of jobs {', '.join(job_ids)}: {detail}")
    return _parse(proc.stdout)


def _parse(text: str) -> dict[str, str]:
    """``JOBID|STATE`` lines → states by job id, a pending array range (``11_[2-4,7]``) expanded."""
    states = {}
    for line in text.splitlines():
        if "|" not in line:
            continue
        job, state = (part.strip() for part in line.split("|", 1))
        for one in _expand(job):
            states[one] = state
    return states


def _expand(job: str) -> list[str]:
    match = re.fullmatch(r"(\d+)_\[([\d,\-%]+)\]", job)
    if not match:
        return [job]
    base, spec = match.groups()
    ids = []
    for part in spec.split("%", 1)[0].split(","):
        first, _, last = part.partition("-")
        ids += [f"{base}_{i}" for i in range(int(first), int(last or first) + 1)]
    return ids
