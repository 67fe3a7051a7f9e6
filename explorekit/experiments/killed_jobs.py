"""The record of a job that the scheduler ended before the job could finish its own: cancelled, out of
time, out of memory, its node lost, or declared lost by the sweep.

It is a ``failed`` ``result.json`` in the job's folder that names the scheduler's state and holds the
last lines of the job's log; a partial record that the job wrote on the scheduler's SIGTERM keeps its
curve and decisions, and its own reason as ``job_reason``. The job's ``.progress`` entry becomes ``failed``, and its MLflow run ``KILLED``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from explorekit.experiments import sweep_progress
from explorekit.experiments.sweep_plan import JobPlan
from explorekit.results import RESULT_FILE, failed_result, rewrite_summary, write_result

LOG_LINES = 20


def log_tail(paths: list[Path], lines: int = LOG_LINES) -> str:
    """The last ``lines`` lines of each existing log file, each under its name."""
    parts = []
    for path in paths:
        if path.is_file():
            text = path.read_text(errors="replace").splitlines()[-lines:]
            parts.append(f"--- {path.name} ---\n" + "\n".join(text))
    return "\n".join(parts) or "(the job left no log)"


def _own_partial_record(plan: JobPlan, since_s: float) -> dict[str, Any] | None:
    """The ``failed`` record the job wrote itself during this sweep (on SIGTERM), if it wrote one."""
    path = plan.output_dir / RESULT_FILE
    if not path.is_file() or path.stat().st_mtime < since_s:
        return None
    summary = json.loads(path.read_text())
    return summary if summary.get("config_key") == plan.key and summary.get("status") == "failed" else None


def record_killed(plan: JobPlan, state: str, reason: str, log: str, since_s: float) -> dict[str, Any]:
    """Write job ``plan``'s ``failed`` record (``reason``, the scheduler's ``state``, the ``log`` tail), set its
    progress entry and MLflow run; returns the record. ``since_s`` is when the sweep submitted its jobs."""
    extra = {"config_key": plan.key, "scheduler_state": state, "log_tail": log}
    partial = _own_partial_record(plan, since_s)
    if partial is not None:
        summary = {**partial, **extra, "status": "failed", "reason": reason, "job_reason": partial["reason"]}
        rewrite_summary(plan.output_dir, summary)
    else:
        result = failed_result(plan.raw, reason, log)
        write_result(result, plan.output_dir, [], extra=extra)
        summary = {**result.summary(), **extra}
    sweep_progress.record(plan.context.sweep_dir, plan.num, "failed")
    if plan.tracking.uri:
        from explorekit.experiments.tracking import mark_killed

        try:
            mark_killed(plan.output_dir, plan.tracking.uri, plan.tracking.experiment, plan.tracking.tags, state, since_s)
        except Exception as exc:  # noqa: BLE001 - the record is on disk; tracking can be synced later
            print(f"explorekit: could not mark job {plan.num} killed in MLflow ({type(exc).__name__}: {exc}); "
                  "run `explorekit sync`", file=sys.stderr)
    return summary
